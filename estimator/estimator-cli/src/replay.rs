//! `estimator replay`: runs one estimator over a measurement CSV (`t,x_meas,y_meas`, NaN =
//! dropout) or a recording (`--input FILE.mcap`, the `recorder`'s file: its `/radar` samples, see
//! [`crate::mcap_input`] for how they are taken) and writes its estimate at every radar instant,
//! the same columns for both. The output appears only when the whole run succeeded: a diverged
//! estimator ends with an error naming the time and input line (or radar message), and no file.

use std::io::Write;

use cli_support::shutdown;
use estimator_core::blend::BlendKind;
use estimator_core::estimate::{Algo, EstimateStatus, Position, RadarHints, StateEstimate};
use estimator_core::intake::{
    InitPolicy, SampleIntake, DEFAULT_ACQUISITION_SPAN_S, DEFAULT_GATE_M,
};
use estimator_core::registry::{self, EstimatorConfig, MAX_DT_S, MIN_DT_S};
use estimator_core::substep::MeasurementHold;
use estimator_core::ycoo_robust::RobustDesign;
use vehicle::radar_csv::read_radar_csv;
use vehicle::State;

use cli_support::exit::BadInput;

use crate::csv_run::{median_step_s, CsvRun};
use crate::mcap_input::{self, RecordedSample};

#[derive(clap::Args)]
pub struct Args {
    /// The estimator to run.
    #[arg(long, value_enum)]
    algo: Algo,
    #[command(flatten)]
    files: CsvRun,
    /// Internal observer step in seconds.
    #[arg(long, default_value_t = 1e-4)]
    dt: f64,
    /// Initial state "X,Y,V,PSI" (m, m, m/s, rad). Without it the estimator acquires from the
    /// first measurements (see --acquire-s).
    #[arg(long)]
    init: Option<String>,
    /// Without --init: seconds of measurements fitted by a straight line for heading and speed.
    #[arg(long, default_value_t = DEFAULT_ACQUISITION_SPAN_S)]
    acquire_s: f64,
    /// YCOO blend weights.
    #[arg(long, value_enum, default_value_t = BlendKind::Paper)]
    blend: BlendKind,
    /// Measurement hold between radar samples (the continuous-time observers).
    #[arg(long, value_enum, default_value_t = MeasurementHold::Linear)]
    hold: MeasurementHold,
    /// Per-sample measurement sigma in metres (filters' tuning).
    #[arg(long, default_value_t = 0.1)]
    meas_sigma: f64,
    /// Input gate: a measurement farther than this from the predicted position is not used
    /// (flagged GATED; after 100 in a row the gate reopens). 0 turns it off.
    #[arg(long, default_value_t = DEFAULT_GATE_M)]
    gate_m: f64,
    /// Nominal radar rate the filters are tuned for (their period is 1 / rate), as
    /// `estimator-run --rate-hz`; default: the recorded run's (MCAP) or the median step of the
    /// input's times (CSV, or a recording without it).
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Youla design of ycoo-robust (as `estimator matrix --robust-design`): discrete (the
    /// default) or continuous.
    #[arg(long, value_enum, default_value_t = RobustDesign::default())]
    robust_design: RobustDesign,
}

/// The replay's input: the rows of a CSV or the radar samples of a recording.
enum Input {
    Csv(Vec<vehicle::radar_csv::RadarRow>),
    Mcap(mcap_input::McapInput),
}

impl Input {
    fn len(&self) -> usize {
        match self {
            Input::Csv(rows) => rows.len(),
            Input::Mcap(m) => m.samples.len(),
        }
    }

    fn times_s(&self) -> impl Iterator<Item = f64> + '_ {
        let (csv, mcap) = match self {
            Input::Csv(rows) => (Some(rows.iter().map(|r| r.t_s)), None),
            Input::Mcap(m) => (None, Some(m.samples.iter().map(|s| s.t_s))),
        };
        csv.into_iter().flatten().chain(mcap.into_iter().flatten())
    }

    /// How an error names sample `i` (0-based).
    fn locate(&self, path: &std::path::Path, i: usize) -> String {
        match self {
            Input::Csv(_) => format!("data row {} of {}", i + 1, path.display()),
            Input::Mcap(_) => format!("/radar message {i} of {}", path.display()),
        }
    }
}

/// What the recording's intake skipped (MCAP input only; see [`crate::mcap_input`]).
#[derive(Default)]
struct Skipped {
    unknown_flags: u64,
    refused: u64,
    non_finite: u64,
}

/// Rows (the first) whose times give the radar period the filters are tuned for.
const PERIOD_PROBE_ROWS: usize = 10_001;

/// Runs the replay (module docs): checks the flags and the output, reads the input, builds the
/// tracker for the input's radar period, writes an estimate per sample (an error at the first
/// diverged one), then commits the file and reports what was skipped.
pub fn run(args: Args) -> anyhow::Result<()> {
    let files = &args.files;
    let algo = args.algo;
    let policy = checked_flags(&args)?;
    // The output is checked before the long part: not a directory, not the input.
    files.check_output()?;
    let input = if mcap_input::is_mcap(&files.input) {
        Input::Mcap(mcap_input::read(&files.input)?)
    } else {
        Input::Csv(read_radar_csv(&files.input)?)
    };
    let recorded_rate_hz = match &input {
        Input::Mcap(m) => m.rate_hz,
        Input::Csv(_) => None,
    };
    let radar_period_s = match args.rate_hz.or(recorded_rate_hz) {
        Some(rate_hz) => 1.0 / rate_hz,
        None => median_step_s(input.times_s().take(PERIOD_PROBE_ROWS)).unwrap_or(1e-3),
    };
    let config = EstimatorConfig {
        dt_s: args.dt,
        blend: args.blend,
        hold: args.hold,
        radar: RadarHints::new(radar_period_s, args.meas_sigma),
        robust_design: args.robust_design,
        ..EstimatorConfig::default()
    };
    let estimator = registry::build(algo, &config).map_err(|e| BadInput(e.to_string()))?;
    let mut tracker = SampleIntake::new(estimator, policy).with_gate(Some(args.gate_m));

    let mut out = files.create_output()?;
    writeln!(out, "t,x,y,v,psi,delta_f,accel,w1,w2,w3,status")?;
    let mut skipped = Skipped::default();
    for i in 0..input.len() {
        if i % 1024 == 0 {
            shutdown::check()?;
        }
        let Some((t_s, est)) = step_sample(&input, i, &mut tracker, &mut skipped, files)? else {
            continue;
        };
        if est.status.has(EstimateStatus::DIVERGED) {
            anyhow::bail!(
                "{algo} diverged at t = {} s ({}): state {:?}; no output written",
                t_s,
                input.locate(&files.input, i),
                est.state
            );
        }
        write_estimate(&mut out, t_s, &est)?;
    }
    files.commit(out)?;
    eprintln!(
        "{algo}: {} samples from {} -> {} ({} refused by the {} m gate)",
        input.len(),
        files.input.display(),
        files.output.display(),
        tracker.gated_total(),
        args.gate_m
    );
    if let Input::Mcap(_) = input {
        eprintln!(
            "{algo}: radar period {radar_period_s} s; skipped as live: {} refused by the intake, {} with unknown flag bits; {} valid samples without a finite position coasted",
            skipped.refused, skipped.unknown_flags, skipped.non_finite
        );
    }
    Ok(())
}

/// Checks the numbers of the flags (bad input naming the flag, in flag order) and returns how
/// the estimator gets its initial state (`--init`, else acquired over `--acquire-s`).
fn checked_flags(args: &Args) -> anyhow::Result<InitPolicy> {
    if !(MIN_DT_S..=MAX_DT_S).contains(&args.dt) {
        return Err(BadInput(format!(
            "--dt {} must be in [{MIN_DT_S}, {MAX_DT_S}] s",
            args.dt
        ))
        .into());
    }
    if !(args.meas_sigma > 0.0 && args.meas_sigma.is_finite()) {
        return Err(BadInput(format!("--meas-sigma {} must be positive", args.meas_sigma)).into());
    }
    if !(args.acquire_s >= 0.0 && args.acquire_s.is_finite()) {
        return Err(BadInput(format!("--acquire-s {} must be >= 0", args.acquire_s)).into());
    }
    if !(args.gate_m >= 0.0 && args.gate_m.is_finite()) {
        return Err(BadInput(format!("--gate-m {} must be >= 0", args.gate_m)).into());
    }
    let policy = match &args.init {
        Some(text) => InitPolicy::Given(
            State::parse_init(text).map_err(|e| BadInput(format!("--init '{text}': {e}")))?,
        ),
        None => InitPolicy::FromMeasurements {
            span_s: args.acquire_s,
        },
    };
    if let Some(r) = args.rate_hz {
        if !(r.is_finite() && r > 0.0 && r <= 100_000.0) {
            return Err(BadInput(format!("--rate-hz {r} must be in (0, 100000]")).into());
        }
    }
    Ok(policy)
}

/// Feeds sample `i` of `input` to `tracker`: its time and estimate, or `None` for a recorded
/// sample skipped as live (counted in `skipped`). A CSV row the tracker refuses is bad input
/// naming the row of `files.input`.
fn step_sample(
    input: &Input,
    i: usize,
    tracker: &mut SampleIntake,
    skipped: &mut Skipped,
    files: &CsvRun,
) -> anyhow::Result<Option<(f64, StateEstimate)>> {
    match input {
        Input::Csv(rows) => {
            let row = &rows[i];
            let m = row.position().map(|(x, y)| Position::new(x, y));
            let est = tracker.on_sample(row.t_s, m).map_err(|e| {
                BadInput(format!(
                    "{}: data row {}: {e}",
                    files.input.display(),
                    i + 1
                ))
            })?;
            Ok(Some((row.t_s, est)))
        }
        Input::Mcap(m) => {
            let s: &RecordedSample = &m.samples[i];
            if s.unknown_flags {
                skipped.unknown_flags += 1;
                return Ok(None);
            }
            skipped.non_finite += u64::from(s.non_finite);
            match tracker.on_radar(s.seq, s.t_s, s.measurement) {
                Ok(est) => Ok(Some((s.t_s, est))),
                Err(_) => {
                    skipped.refused += 1;
                    Ok(None)
                }
            }
        }
    }
}

/// One line of the output: the estimate `est` at `t_s`.
fn write_estimate(out: &mut impl Write, t_s: f64, est: &StateEstimate) -> std::io::Result<()> {
    let s = est.state;
    writeln!(
        out,
        "{},{},{},{},{},{},{},{},{},{},{}",
        t_s,
        s.x_m,
        s.y_m,
        s.v_mps,
        s.psi_rad,
        est.inputs.delta_f_rad,
        est.inputs.accel_mps2,
        est.weights[0],
        est.weights[1],
        est.weights[2],
        est.status.0
    )
}
