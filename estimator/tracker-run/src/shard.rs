//! `--shard I/K`: the flags checked into one shard's [`Labeller`] (its stripe, margin, report
//! band and hand-over gate; [`tracker_shard`] has the scheme), before any port exists.

use cli_support::exit::BadInput;
use multi_target::tracker::RadarModel;
use multi_target::TrackerConfig;
use tracker_shard::{default_margin_m, HandoverParams, Labeller, Layout};

use crate::Args;

/// `--shard-x-range XMIN,XMAX`: two finite numbers, the first below the second.
pub fn parse_x_range(s: &str) -> Result<(f64, f64), String> {
    let bad = || format!("'{s}': expected XMIN,XMAX in metres, two finite numbers, XMIN < XMAX");
    let (a, b) = s.split_once(',').ok_or_else(bad)?;
    let (a, b): (f64, f64) = (
        a.trim().parse().map_err(|_| bad())?,
        b.trim().parse().map_err(|_| bad())?,
    );
    if !(a.is_finite() && b.is_finite() && a < b) {
        return Err(bad());
    }
    Ok((a, b))
}

/// The shard of the flags (`None` without `--shard`); the shard flags without `--shard`, or
/// `--shard` without its x range, are refused (exit code 2).
pub fn sharding(args: &Args, radar: &RadarModel) -> anyhow::Result<Option<Labeller>> {
    let Some(spec) = args.shard else {
        if args.shard_x_range.is_some() || args.shard_margin_m.is_some() {
            return Err(
                BadInput("--shard-x-range and --shard-margin-m need --shard I/K".into()).into(),
            );
        }
        return Ok(None);
    };
    let Some(x_range) = args.shard_x_range else {
        return Err(BadInput(format!(
            "--shard {spec} needs --shard-x-range XMIN,XMAX (the x range cut into {} stripes)",
            spec.count
        ))
        .into());
    };
    let params = HandoverParams::for_radar(radar.meas_sigma_m, radar.period_s);
    let max_speed_mps = TrackerConfig::for_radar(radar).max_speed_mps;
    let margin_m = args
        .shard_margin_m
        .unwrap_or_else(|| default_margin_m(max_speed_mps, radar.period_s, params.gate_m));
    let band_m = params.gate_m.min(margin_m);
    let layout = Layout::new(spec, x_range, margin_m, band_m)?;
    Ok(Some(Labeller::new(layout, params)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn radar() -> RadarModel {
        RadarModel {
            period_s: 0.1,
            meas_sigma_m: 0.5,
            p_detect: 0.9,
            clutter_per_scan: 0.0,
        }
    }

    fn sharding_of(extra: &[&str]) -> anyhow::Result<Option<Labeller>> {
        let mut v = vec!["tracker-run", "--run-id", "r"];
        v.extend_from_slice(extra);
        sharding(&Args::try_parse_from(v)?, &radar())
    }

    #[test]
    fn shard_flags_are_checked_and_the_default_margin_is_physical() {
        assert!(sharding_of(&[]).unwrap().is_none());
        let l = sharding_of(&["--shard", "1/2", "--shard-x-range=-100,1000"])
            .unwrap()
            .unwrap();
        // 50 m/s * 10 scans * 0.1 s + a gate of 3 m.
        assert!(
            (l.layout().margin_m - 53.0).abs() < 1e-9,
            "{:?}",
            l.layout()
        );
        assert_eq!(l.layout().band_m, 3.0);
        for bad in [
            &["--shard", "1/2"][..],
            &["--shard-x-range", "0,10"],
            &["--shard-margin-m", "5"],
            &["--shard", "2/2", "--shard-x-range", "0,100"],
            &["--shard", "0/2", "--shard-x-range", "10,0"],
            &[
                "--shard",
                "0/2",
                "--shard-x-range",
                "0,100",
                "--shard-margin-m",
                "60",
            ],
        ] {
            let err = sharding_of(bad).expect_err("refused");
            assert!(err.to_string().contains("--shard"), "{bad:?}: {err}");
        }
    }
}
