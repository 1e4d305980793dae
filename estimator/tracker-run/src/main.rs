//! `tracker-run`: the live multi-target tracker process. For each radar scan of the run (service
//! `scan`: a `ScanHeader` and its detections) it steps one multi-target tracker
//! ([`multi_target::Tracker`], built by [`multi_target::adapter::build_tracker`], the same
//! constructor as `estimator track`) and publishes the confirmed tracks (service `tracks`: a
//! `TrackListHeader` with the scan's seq, its timestamps and the compute time, and the tracks).
//!
//! The intake of the untrusted scan stream is [`worker`]'s (seq and time judged by
//! `estimator_core::intake::StreamIntake`, refusals counted by kind, NaN detections skipped and
//! counted). Waiting is [`serve`]'s: the WaitSet on the scan event (default) or `--wait
//! predictive` (sleep to a learned margin before the next scan, poll briefly, fall back to the
//! WaitSet). SIGINT/SIGTERM end it cleanly (the node and ports are dropped); its counters are
//! printed at exit as one `stats {..}` JSON line on stderr.
//!
//! Sharded (`--shard I/K --shard-x-range XMIN,XMAX`, [`shard`]): the process is one of K that
//! each own a vertical stripe of the x range ([`tracker_shard`]): it tracks the detections of its
//! stripe plus a margin (`--shard-margin-m`, default from the fastest vehicle and the scan
//! period), publishes its track lists as `NAME.IofK` with the tracks of its stripe (plus a band of
//! the hand-over gate) and ids of its own space (`local * K + I`), and hands its tracks near the
//! borders to its neighbours over the run's `handover` service, whose ids they adopt for the same
//! vehicles. The monitor reports the union of the K lists of each scan under `NAME`.
//!
//! Lean like `estimator-run`: no plotting, rayon or statistics crates (`cargo tree -e normal -p
//! tracker-run`); the tracker's threads (`--threads`) are `std::thread::scope`.
//!
//! Exit codes: 0 success, 1 failure, 2 bad input.

mod serve;
mod shard;
mod worker;

use std::process::ExitCode;

use cli_support::exit::BadInput;
use multi_target::adapter::{TrackAlgo, TrackerChoice};
use multi_target::tracker::RadarModel;
use multi_target::{Association, Fov};
use pipeline_ipc::IpcError;

/// How to wait for the next scan: the modes of `pipeline_ipc::wait::WaitMode` but `spin`, which
/// tracker-run does not offer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WaitMode {
    /// Sleep in an iceoryx2 WaitSet until the scan event fires (low CPU).
    Waitset,
    /// Sleep until shortly before the next scan is due (learned from the scans' publish times
    /// and this process's wake-up lateness), poll briefly, fall back to the WaitSet.
    Predictive,
}

impl From<WaitMode> for pipeline_ipc::wait::WaitMode {
    fn from(mode: WaitMode) -> Self {
        match mode {
            WaitMode::Waitset => Self::Waitset,
            WaitMode::Predictive => Self::Predictive,
        }
    }
}

/// The live multi-target tracker process of the pipeline.
#[derive(clap::Parser, Debug)]
#[command(name = "tracker-run", version)]
pub struct Args {
    /// The filter of each track: traffic-imm, ekf, imm or ycoo-robust (ycoo and luenberger
    /// cannot start tracks and are refused).
    #[arg(long, default_value_t = TrackAlgo::DEFAULT)]
    pub algo: TrackAlgo,
    /// How tracks take the detections: pmbm, gnn, jpda or mht (default: pmbm with the
    /// traffic IMM, jpda with the estimators).
    #[arg(long)]
    pub association: Option<Association>,
    /// The radar's field of view XMIN,XMAX,YMIN,YMAX in metres (the clutter density is then
    /// exact).
    #[arg(long, allow_hyphen_values = true)]
    pub fov: Option<Fov>,
    #[command(flatten)]
    pub process: cli_support::process::ProcessArgs,
    /// Nominal radar scan rate (the filters' tuning, the deletion rule's time scale).
    #[arg(long, default_value_t = 10.0)]
    pub rate_hz: f64,
    /// Per-axis position noise sigma of one detection, metres.
    #[arg(long, default_value_t = 0.5)]
    pub meas_sigma_m: f64,
    /// Probability that a vehicle in view is detected in a scan (sets the deletion rule).
    #[arg(long, default_value_t = 0.9)]
    pub p_detect: f64,
    /// Mean number of false detections per scan.
    #[arg(long, default_value_t = 0.0)]
    pub clutter_per_scan: f64,
    /// Threads for prediction, gating and update (1: this thread only).
    #[arg(long, default_value_t = 1)]
    pub threads: usize,
    /// How to wait for the next scan.
    #[arg(long, value_enum, default_value_t = WaitMode::Waitset)]
    pub wait: WaitMode,
    /// Be shard I of K (I in 0..K): track the stripe I of --shard-x-range's K vertical stripes
    /// (plus --shard-margin-m), report the tracks of the stripe, hand tracks over at its borders.
    #[arg(long, value_name = "I/K")]
    pub shard: Option<tracker_shard::ShardSpec>,
    /// With --shard: the x range XMIN,XMAX in metres cut into the K stripes (the scene's).
    #[arg(long, value_name = "XMIN,XMAX", allow_hyphen_values = true, value_parser = shard::parse_x_range)]
    pub shard_x_range: Option<(f64, f64)>,
    /// With --shard: detections tracked beyond the stripe on each side, metres [default: the
    /// fastest start speed times 10 scan periods plus the hand-over gate].
    #[arg(long)]
    pub shard_margin_m: Option<f64>,
}

fn main() -> ExitCode {
    cli_support::process::main("tracker-run", &is_input_error, run)
}

/// The input errors of the libraries (exit code 2).
fn is_input_error(cause: &(dyn std::error::Error + 'static)) -> bool {
    cause.is::<multi_target::adapter::AdapterError>()
        || cause.is::<multi_target::TrackerError>()
        || cause.is::<tracker_shard::ShardError>()
        || IpcError::is_input_error(cause)
}

/// The radar model of the flags, checked.
fn radar_model(args: &Args) -> Result<RadarModel, BadInput> {
    let pos = |v: f64| v.is_finite() && v > 0.0;
    if !(pos(args.rate_hz) && args.rate_hz <= 10_000.0) {
        return Err(BadInput(format!(
            "--rate-hz {} must be in (0, 10000]",
            args.rate_hz
        )));
    }
    if !(pos(args.meas_sigma_m) && args.meas_sigma_m <= 100.0) {
        return Err(BadInput(format!(
            "--meas-sigma-m {} must be in (0, 100] m",
            args.meas_sigma_m
        )));
    }
    if !(args.p_detect > 0.0 && args.p_detect <= 1.0) {
        return Err(BadInput(format!(
            "--p-detect {} must be in (0, 1]",
            args.p_detect
        )));
    }
    if !(args.clutter_per_scan.is_finite() && args.clutter_per_scan >= 0.0) {
        return Err(BadInput(format!(
            "--clutter-per-scan {} must be finite and >= 0",
            args.clutter_per_scan
        )));
    }
    if !(1..=256).contains(&args.threads) {
        return Err(BadInput(format!(
            "--threads {} must be in 1..=256",
            args.threads
        )));
    }
    Ok(RadarModel {
        period_s: 1.0 / args.rate_hz,
        meas_sigma_m: args.meas_sigma_m,
        p_detect: args.p_detect,
        clutter_per_scan: args.clutter_per_scan,
    })
}

fn run(args: Args) -> anyhow::Result<()> {
    let mut radar = radar_model(&args)?;
    let sharding = shard::sharding(&args, &radar)?;
    if let Some(s) = &sharding {
        // This shard sees only its stripe's share of the scan's clutter.
        radar.clutter_per_scan *= s.layout().detection_share();
    }
    let (algo, threads) = (args.algo, args.threads);
    let choice = TrackerChoice {
        algo,
        association: args
            .association
            .unwrap_or_else(|| algo.default_association()),
        fov: args.fov,
    };
    let make: worker::MakeTracker =
        Box::new(move || multi_target::adapter::build_tracker(&choice, &radar, threads));
    let group = args
        .process
        .name
        .clone()
        .unwrap_or_else(|| algo.name().to_string());
    let name = match &sharding {
        Some(s) => tracker_shard::shard_name(&group, s.layout().spec),
        None => group,
    };
    serve::serve(serve::Settings {
        run_id: args.process.run_id.clone(),
        name,
        algo_code: wire::payload::algo_code(algo.name()),
        threads,
        wait: args.wait,
        cpu: args.process.cpu,
        rt_priority: args.process.rt_priority,
        make,
        sharding,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn every_flag_has_a_help_line() {
        cli_support::docs::assert_flags_documented::<Args>();
    }

    #[test]
    fn algorithm_codes_match_the_wire() {
        for algo in TrackAlgo::ALL {
            assert_eq!(
                wire::payload::algo_name(wire::payload::algo_code(algo.name())),
                algo.name()
            );
        }
    }

    #[test]
    fn bad_radar_flags_are_refused_and_ycoo_cannot_start_tracks() {
        let args = |extra: &[&str]| {
            let mut v = vec!["tracker-run", "--algo", "ekf", "--run-id", "r"];
            v.extend_from_slice(extra);
            Args::try_parse_from(v).unwrap()
        };
        assert!(radar_model(&args(&[])).is_ok());
        for bad in [
            &["--rate-hz", "0"][..],
            &["--meas-sigma-m=-1"],
            &["--p-detect", "0"],
            &["--clutter-per-scan", "nan"],
            &["--threads", "0"],
        ] {
            assert!(radar_model(&args(bad)).is_err(), "{bad:?}");
        }
        let radar = radar_model(&args(&[])).unwrap();
        assert!(multi_target::adapter::build_tracker(&TrackerChoice::default(), &radar, 1).is_ok());
        let Err(err) = Args::try_parse_from(["tracker-run", "--algo", "ycoo", "--run-id", "r"])
        else {
            panic!("ycoo refused");
        };
        assert!(err.to_string().contains("cannot start tracks"), "{err}");
        for bad in [&["--fov", "0,0,0,1"][..], &["--association", "phd"]] {
            let mut v = vec!["tracker-run", "--run-id", "r"];
            v.extend_from_slice(bad);
            assert!(Args::try_parse_from(v).is_err(), "{bad:?}");
        }
    }
}
