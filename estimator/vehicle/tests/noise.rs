//! Radar noise: presets, reproducibility, independence of runs, statistics.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use vehicle::noise::{seed_for_run, NoiseSpec, RadarNoise};

#[test]
fn presets_give_the_documented_per_sample_sigma() {
    // docs/errata.md: q = 1e-9 m^2 s, per-sample variance q / Ts = 1e-5 m^2 at Ts = 1e-4 s.
    let paper = NoiseSpec::from_cli(Some("paper"), None).unwrap();
    assert!((paper.per_sample_sigma_m(1e-4).unwrap() - 1e-5f64.sqrt()).abs() < 1e-15);
    let sigma = NoiseSpec::from_cli(None, Some(0.1)).unwrap();
    assert_eq!(sigma.per_sample_sigma_m(1e-4).unwrap(), 0.1);
    assert_eq!(sigma.per_sample_sigma_m(1e-2).unwrap(), 0.1);
    assert_eq!(NoiseSpec::None.per_sample_sigma_m(1e-4).unwrap(), 0.0);
    assert!(paper.per_sample_sigma_m(0.0).is_err());
    assert_eq!(paper.label(), "paper");
    assert_eq!(sigma.label(), "sigma=0.1m");
}

#[test]
fn same_seed_same_numbers_different_runs_differ() {
    let spec = NoiseSpec::Sigma { sigma_m: 0.1 };
    let draw = |seed: u64| {
        let mut n = RadarNoise::new(spec, 1e-2, seed).unwrap();
        (0..1000).map(|_| n.sample()).collect::<Vec<_>>()
    };
    let a = draw(seed_for_run(7, 2, 11));
    assert_eq!(a, draw(seed_for_run(7, 2, 11)));
    assert_ne!(a, draw(seed_for_run(7, 2, 12)));
    assert_ne!(a, draw(seed_for_run(7, 3, 11)));
    assert_ne!(a, draw(seed_for_run(8, 2, 11)));
    // dx and dy are different draws
    assert!(a.iter().all(|(x, y)| x != y));
}

#[test]
fn samples_have_the_requested_statistics() {
    let sigma = 1e-5f64.sqrt();
    let mut n = RadarNoise::new(NoiseSpec::paper(), 1e-4, seed_for_run(1, 0, 0)).unwrap();
    let count = 200_000;
    let (mut sx, mut sy, mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for _ in 0..count {
        let (x, y) = n.sample();
        sx += x;
        sy += y;
        sxx += x * x;
        syy += y * y;
        sxy += x * y;
    }
    let c = count as f64;
    let (vx, vy) = (sxx / c, syy / c);
    // Standard error of a variance estimate is sigma^2 sqrt(2/n) = 0.32 %; allow 5 of them.
    assert!((vx / (sigma * sigma) - 1.0).abs() < 0.016, "var x {vx}");
    assert!((vy / (sigma * sigma) - 1.0).abs() < 0.016, "var y {vy}");
    // Means and the x-y correlation within 5 standard errors (sigma / sqrt(n), 1 / sqrt(n)).
    assert!((sx / c).abs() < 5.0 * sigma / c.sqrt());
    assert!((sy / c).abs() < 5.0 * sigma / c.sqrt());
    assert!((sxy / c / (sigma * sigma)).abs() < 5.0 / c.sqrt());
}

#[test]
fn no_noise_is_exactly_zero() {
    let mut n = RadarNoise::new(NoiseSpec::None, 1e-4, 3).unwrap();
    assert!((0..100).all(|_| n.sample() == (0.0, 0.0)));
    assert!(RadarNoise::with_sigma(-1.0, 0).is_err());
}
