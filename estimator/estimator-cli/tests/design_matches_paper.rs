//! The Youla design computed from the vehicle model reproduces the paper's observers (eqs 72, 74,
//! 76, with the corrections of docs/errata.md), the rotated designs equal the psi0 = 0 design composed
//! with the rotation, `estimator design --json` prints the same numbers, and the discrete observer
//! closes a stable loop around the discretised linear plant (except for the two expected
//! eigenvalues at z = 1).
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::process::Command;

use estimator_core::lti::{zoh_matrices, DiscreteObserver};
use estimator_core::poly::C64;
use estimator_core::rational::Rational;
use estimator_core::youla::{design, plant_state_space, YoulaDesign, YoulaSpec};
use nalgebra::DMatrix;

/// A printed transfer function: gain, real zeros, real poles, and quadratic pole factors
/// `s^2 + b s + c` as `(b, c)`.
struct Printed {
    output: &'static str,
    input: &'static str,
    gain: f64,
    zeros: &'static [f64],
    real_poles: &'static [f64],
    quadratics: &'static [(f64, f64)],
}

const REL: f64 = 1e-3; // 0.1 %

fn rel_close(a: f64, b: f64) -> bool {
    (a - b).abs() <= REL * b.abs()
}

/// Compares computed (gain, zeros, poles) with a printed entry.
fn check_entry(what: &str, gain: f64, zeros: &[C64], poles: &[C64], p: &Printed) {
    assert!(
        rel_close(gain, p.gain),
        "{what}: gain {gain} vs printed {}",
        p.gain
    );
    let mut z: Vec<f64> = zeros
        .iter()
        .map(|z| {
            assert_eq!(z.im, 0.0, "{what}: complex zero {z}");
            z.re
        })
        .collect();
    z.sort_by(|a, b| b.total_cmp(a));
    assert_eq!(z.len(), p.zeros.len(), "{what}: zeros {z:?}");
    for (c, e) in z.iter().zip(p.zeros) {
        if *e == 0.0 {
            assert!(c.abs() < 1e-6, "{what}: zero {c} should be at s = 0");
        } else {
            assert!(rel_close(*c, *e), "{what}: zero {c} vs printed {e}");
        }
    }
    let mut real: Vec<f64> = poles.iter().filter(|p| p.im == 0.0).map(|p| p.re).collect();
    real.sort_by(|a, b| b.total_cmp(a));
    assert_eq!(
        real.len(),
        p.real_poles.len(),
        "{what}: real poles {real:?}"
    );
    for (c, e) in real.iter().zip(p.real_poles) {
        assert!(rel_close(*c, *e), "{what}: pole {c} vs printed {e}");
    }
    let quads: Vec<(f64, f64)> = poles
        .iter()
        .filter(|p| p.im > 0.0)
        .map(|p| (-2.0 * p.re, p.norm_sqr()))
        .collect();
    assert_eq!(quads.len(), p.quadratics.len(), "{what}: pairs {quads:?}");
    for ((b, c), (eb, ec)) in quads.iter().zip(p.quadratics) {
        assert!(
            rel_close(*b, *eb) && rel_close(*c, *ec),
            "{what}: s^2 + {b} s + {c} vs printed s^2 + {eb} s + {ec}"
        );
    }
}

/// Eq 72 (pole -6.897, printed 6.87, per NOTES).
const OBSERVER_1: &[Printed] = &[
    Printed {
        output: "delta",
        input: "e_y",
        gain: 1.4483e8,
        zeros: &[0.0, -166.67],
        real_poles: &[-6.897, -59.38],
        quadratics: &[(2440.6, 2.105e6)],
    },
    Printed {
        output: "a",
        input: "e_x",
        gain: 2.7e6,
        zeros: &[0.0, -10.0],
        real_poles: &[-0.2923, -92.65, -997.1],
        quadratics: &[],
    },
];

/// Eq 74 read transposed, first zero 116.7 (NOTES).
const OBSERVER_2: &[Printed] = &[
    Printed {
        output: "delta",
        input: "e_y",
        gain: -3.5483e7,
        zeros: &[0.0, -116.67],
        real_poles: &[-6.897, -31.68],
        quadratics: &[(2018.0, 1.354e6)],
    },
    Printed {
        output: "delta",
        input: "e_x",
        gain: -6.1458e7,
        zeros: &[0.0, -116.67],
        real_poles: &[-6.897, -31.68],
        quadratics: &[(2018.0, 1.354e6)],
    },
    Printed {
        output: "a",
        input: "e_y",
        gain: 1.6238e12,
        zeros: &[0.0, -8.333],
        real_poles: &[-0.5863, -80.99, -860.0],
        quadratics: &[(2133.0, 1.148e6)],
    },
    Printed {
        output: "a",
        input: "e_x",
        gain: -9.375e11,
        zeros: &[0.0, -8.333],
        real_poles: &[-0.5863, -80.99, -860.0],
        quadratics: &[(2133.0, 1.148e6)],
    },
];

/// Eq 76 read by columns.
const OBSERVER_3: &[Printed] = &[
    Printed {
        output: "delta",
        input: "e_y",
        gain: -3.5483e7,
        zeros: &[0.0, -116.67],
        real_poles: &[-6.897, -31.68],
        quadratics: &[(2018.0, 1.354e6)],
    },
    Printed {
        output: "delta",
        input: "e_x",
        gain: 6.1458e7,
        zeros: &[0.0, -116.67],
        real_poles: &[-6.897, -31.68],
        quadratics: &[(2018.0, 1.354e6)],
    },
    Printed {
        output: "a",
        input: "e_y",
        gain: -1.6238e12,
        zeros: &[0.0, -8.333],
        real_poles: &[-0.5863, -80.99, -860.0],
        quadratics: &[(2133.0, 1.148e6)],
    },
    Printed {
        output: "a",
        input: "e_x",
        gain: -9.375e11,
        zeros: &[0.0, -8.333],
        real_poles: &[-0.5863, -80.99, -860.0],
        quadratics: &[(2133.0, 1.148e6)],
    },
];

fn printed(n: usize) -> &'static [Printed] {
    match n {
        1 => OBSERVER_1,
        2 => OBSERVER_2,
        _ => OBSERVER_3,
    }
}

fn index(name: &str) -> usize {
    match name {
        "delta" | "e_y" => 0,
        _ => 1,
    }
}

fn paper_design(n: usize) -> YoulaDesign {
    design(&YoulaSpec::paper_observer(n).unwrap()).unwrap()
}

#[test]
fn observers_reproduce_eqs_72_74_76() {
    for n in 1..=3 {
        let d = paper_design(n);
        let expected = printed(n);
        let mut live = 0;
        for r in 0..2 {
            for c in 0..2 {
                if !d.g_c.is_negligible(r, c) {
                    live += 1;
                }
            }
        }
        assert_eq!(
            live,
            expected.len(),
            "observer {n}: number of nonzero entries"
        );
        for p in expected {
            let g = d.g_c.get(index(p.output), index(p.input));
            let what = format!("observer {n} {}/{}", p.output, p.input);
            check_entry(&what, g.gain(), g.zeros(), g.poles(), p);
        }
    }
}

#[test]
fn smith_mcmillan_and_u_l_are_eqs_55_and_57() {
    let d = paper_design(1);
    let zero = C64::new(0.0, 0.0);
    assert_eq!(d.m_p.get(0, 0).poles(), &[zero, zero]);
    assert!(d.m_p.get(0, 0).zeros().is_empty());
    assert!((d.m_p.get(1, 1).zeros()[0].re + 6.897).abs() < 1e-3);
    assert!((d.u_l.get(0, 0).gain() - 0.1931).abs() < 1e-4);
    assert!((d.u_l.get(1, 1).zeros()[0].re + 6.897).abs() < 1e-3);
    assert_eq!(d.u_r, estimator_core::rational::RMat2::identity());
    // T_y is the desired closed loop at psi0 = 0
    for i in 0..2 {
        let s = C64::new(0.0, 77.0);
        let a = d.t_y.get(i, i).eval(s);
        let b = d.m_t.get(i, i).eval(s);
        assert!((a - b).norm() < 1e-12 * b.norm());
    }
}

/// G_c(psi0) = G_c(0) R(psi0)^T with `R = [[c, s], [-s, c]]` in the output order [Y, X].
#[test]
fn full_recipe_equals_psi0_zero_design_composed_with_the_rotation() {
    let cases: Vec<YoulaSpec> = vec![
        YoulaSpec::paper_observer(2).unwrap(),
        YoulaSpec::paper_observer(3).unwrap(),
        YoulaSpec {
            psi0_rad: 37f64.to_radians(),
            ..YoulaSpec::paper_observer(1).unwrap()
        },
        YoulaSpec {
            psi0_rad: -100f64.to_radians(),
            v0_mps: 4.0,
            ..YoulaSpec::paper_observer(2).unwrap()
        },
    ];
    for spec in cases {
        let rotated = design(&spec).unwrap();
        let base = design(&YoulaSpec {
            psi0_rad: 0.0,
            ..spec
        })
        .unwrap();
        let (c, s) = (spec.psi0_rad.cos(), spec.psi0_rad.sin());
        let rt = [[c, -s], [s, c]];
        for w in [0.3, 3.0, 30.0, 300.0, 3000.0] {
            let sv = C64::new(0.0, w);
            for i in 0..2 {
                for j in 0..2 {
                    let composed: C64 = rt
                        .iter()
                        .enumerate()
                        .map(|(k, rt_k)| base.g_c.get(i, k).eval(sv) * rt_k[j])
                        .sum();
                    let full = rotated.g_c.get(i, j).eval(sv);
                    let scale = base.g_c.get(i, i).eval(sv).norm();
                    assert!(
                        (full - composed).norm() <= 1e-9 * scale,
                        "psi0 {} deg, ({i},{j}) at {w} rad/s: {full} vs {composed}",
                        spec.psi0_rad.to_degrees()
                    );
                }
            }
        }
    }
}

/// The linear YCOO loop: model `x_m` driven by the observer's output, error `e = -C x_m`
/// (zero measurement), everything discretised at `dt`. Returns its eigenvalues.
fn closed_loop_eigenvalues(observer: &YoulaSpec, plant_psi_rad: f64, dt: f64) -> Vec<C64> {
    let d = design(observer).unwrap();
    let o = DiscreteObserver::new(&d.g_c, dt).unwrap().to_dense();
    let p = plant_state_space(&YoulaSpec {
        psi0_rad: plant_psi_rad,
        ..*observer
    });
    let a = DMatrix::from_fn(4, 4, |i, j| p.a[i][j]);
    let b = DMatrix::from_fn(4, 2, |i, j| p.b[i][j]);
    let c = DMatrix::from_fn(2, 4, |i, j| p.c[i][j]);
    let (phi, gamma) = zoh_matrices(&a, &b, dt).unwrap();
    let no = o.ad.nrows();
    let mut m = DMatrix::<f64>::zeros(4 + no, 4 + no);
    m.view_mut((0, 0), (4, 4))
        .copy_from(&(&phi - &gamma * &o.d * &c));
    m.view_mut((0, 4), (4, no)).copy_from(&(&gamma * &o.c));
    m.view_mut((4, 0), (no, 4)).copy_from(&(-(&o.bd * &c)));
    m.view_mut((4, 4), (no, no)).copy_from(&o.ad);
    let mut e: Vec<C64> = m.complex_eigenvalues().iter().copied().collect();
    e.sort_by(|x, y| y.norm().total_cmp(&x.norm()));
    e
}

/// At its own operating point each observer closes a loop whose eigenvalues are all strictly
/// inside the unit circle except exactly two at z = 1: the zero of every G_c entry at s = 0
/// (the roll-off makes eq 59 only approximate) cancels two of the plant's integrators. The next
/// slowest mode is the observer pole placed at the plant zero s = -V0/l_r = -6.897 (hidden by the
/// cancellation), at z = exp(-6.897 dt).
#[test]
fn discrete_loop_is_stable_except_two_eigenvalues_at_one() {
    let dt = 1e-4;
    for n in 1..=3 {
        let spec = YoulaSpec::paper_observer(n).unwrap();
        let e = closed_loop_eigenvalues(&spec, spec.psi0_rad, dt);
        for z in &e[..2] {
            assert!((z - 1.0).norm() < 1e-9, "observer {n}: {z} should be 1");
        }
        let zero_mode = (-spec.v0_mps / spec.model.lr_m * dt).exp();
        assert!(
            (e[2] - zero_mode).norm() < 1e-6,
            "observer {n}: third eigenvalue {} vs exp(-V0/l_r dt) = {zero_mode}",
            e[2]
        );
        assert!(e[2..].iter().all(|z| z.norm() < 1.0 - 1e-4));
    }
}

/// docs/errata.md: linear stability range about +-74 deg (observer 1) and +-72 deg (2 and 3) around
/// psi0 at V = 10 m/s, consistent with Table I's +-70 deg.
#[test]
fn linear_stability_range_covers_table_i() {
    let dt = 1e-4;
    for n in 1..=3 {
        let spec = YoulaSpec::paper_observer(n).unwrap();
        for offset_deg in [-70.0, 70.0, -80.0, 80.0] {
            let e = closed_loop_eigenvalues(&spec, spec.psi0_rad + f64::to_radians(offset_deg), dt);
            let stable = e[2..].iter().all(|z| z.norm() < 1.0);
            assert_eq!(
                stable,
                f64::abs(offset_deg) < 75.0,
                "observer {n} at psi0 {offset_deg:+} deg: largest non-unit |z| = {}",
                e[2].norm()
            );
        }
    }
}

fn run_design(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_estimator"))
        .arg("design")
        .args(args)
        .output()
        .unwrap()
}

fn roots_from_json(v: &serde_json::Value) -> Vec<C64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| C64::new(p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect()
}

#[test]
fn design_json_command_prints_the_library_design() {
    for n in 1..=3 {
        let out = run_design(&["--observer", &n.to_string(), "--json"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(
            text.starts_with(&format!("{{\"observer\":{n},\"psi0_deg\":")),
            "{text}"
        );
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        let expected_psi0 = [0.0, 120.0, 240.0][n - 1];
        assert_eq!(v["psi0_deg"].as_f64().unwrap(), expected_psi0);
        let d = paper_design(n);
        let entries = v["entries"].as_array().unwrap();
        assert_eq!(entries.len(), printed(n).len());
        for (entry, p) in entries.iter().zip(printed(n)) {
            assert_eq!(entry["output"], p.output);
            assert_eq!(entry["input"], p.input);
            let gain = entry["gain"].as_f64().unwrap();
            let zeros = roots_from_json(&entry["zeros"]);
            let poles = roots_from_json(&entry["poles"]);
            let g: &Rational = d.g_c.get(index(p.output), index(p.input));
            // serde_json's default float parser may be off by an ulp or two
            let same = |a: C64, b: C64| (a - b).norm() <= 1e-14 * b.norm();
            assert!(same(C64::new(gain, 0.0), C64::new(g.gain(), 0.0)));
            assert_eq!(zeros.len(), g.zeros().len());
            assert!(zeros.iter().zip(g.zeros()).all(|(a, b)| same(*a, *b)));
            assert_eq!(poles.len(), g.poles().len());
            assert!(poles.iter().zip(g.poles()).all(|(a, b)| same(*a, *b)));
            check_entry(&format!("json observer {n}"), gain, &zeros, &poles, p);
        }
    }
}

#[test]
fn design_command_accepts_overrides_and_rejects_bad_input_with_exit_code_2() {
    let out = run_design(&["--observer", "1", "--w-lat", "400", "--json"]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // lateral zero at -w/3
    let z = roots_from_json(&v["entries"][0]["zeros"]);
    assert!(z.iter().any(|z| (z.re + 400.0 / 3.0).abs() < 1e-6));
    for bad in [
        vec!["--observer", "4"],
        vec!["--observer", "1", "--w-lat", "-5"],
        vec!["--observer", "2", "--w-lon", "0"],
        vec!["--observer", "1", "--v0", "0"],
        vec!["--observer", "1", "--bode", "x.csv", "--bode-points", "1"],
    ] {
        let out = run_design(&bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert!(String::from_utf8_lossy(&out.stderr).contains("error"));
    }
}

#[test]
fn design_command_writes_bode_csv_and_text() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("bode.csv");
    let out = run_design(&[
        "--observer",
        "2",
        "--bode",
        csv.to_str().unwrap(),
        "--bode-points",
        "50",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("G_c (observer):"));
    assert!(
        text.contains("delta/e_y = -3.5483e7 s(s + 116.67)"),
        "{text}"
    );
    let body = std::fs::read_to_string(&csv).unwrap();
    assert_eq!(body.lines().count(), 51);
    let header = body.lines().next().unwrap();
    assert!(header.starts_with("freq_rad_s,"));
    assert_eq!(header.split(',').count(), 1 + 2 * 16);
}

/// The recipe is generic: at any heading and speed the design exists, `T_y(0) = I`, and the
/// discrete loop at the design point has exactly two eigenvalues at 1 and the rest inside.
#[test]
fn design_is_valid_at_any_heading_and_speed() {
    let dt = 1e-4;
    for v0_mps in [2.0, 10.0, 20.0] {
        for k in 0..12 {
            let spec = YoulaSpec {
                psi0_rad: f64::to_radians(15.0 + 30.0 * k as f64),
                v0_mps,
                ..YoulaSpec::paper_observer(1 + k % 3).unwrap()
            };
            let d = design(&spec).unwrap();
            let t0 = d.t_y.eval(C64::new(0.0, 1e-6));
            for (i, row) in t0.iter().enumerate() {
                for (j, t) in row.iter().enumerate() {
                    let target = if i == j { 1.0 } else { 0.0 };
                    assert!((t - target).norm() < 1e-6, "T_y({i},{j})(0) = {t}");
                }
            }
            let e = closed_loop_eigenvalues(&spec, spec.psi0_rad, dt);
            assert!((e[0] - 1.0).norm() < 1e-9 && (e[1] - 1.0).norm() < 1e-9);
            assert!(
                e[2..].iter().all(|z| z.norm() < 1.0),
                "V0 {v0_mps}, psi0 {}: |z| = {}",
                spec.psi0_rad.to_degrees(),
                e[2].norm()
            );
        }
    }
}

#[test]
fn design_command_writes_a_png_with_the_embedded_font() {
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("fig3.png");
    let out = run_design(&["--observer", "1", "--bode", png.to_str().unwrap(), "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    // only the target is left in the directory: no partial files
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}
