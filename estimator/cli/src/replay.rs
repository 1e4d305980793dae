//! `estimator replay`: runs one estimator over a measurement CSV (`t,x_meas,y_meas`, NaN =
//! dropout) and writes its estimate at every radar instant. The output appears only when the whole
//! run succeeded: a diverged estimator ends with an error naming the time and input line, and no
//! file.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use cli_support::atomic_file::{check_output, AtomicFile};
use cli_support::shutdown;
use estimator_core::blend::BlendKind;
use estimator_core::estimate::{Algo, EstimateStatus, Position, RadarHints};
use estimator_core::registry::{self, EstimatorConfig, MAX_DT_S, MIN_DT_S};
use estimator_core::substep::MeasurementHold;
use estimator_core::tracker::{InitPolicy, Tracker, DEFAULT_ACQUISITION_SPAN_S, DEFAULT_GATE_M};
use vehicle::radar_csv::read_radar_csv;
use vehicle::State;

use cli_support::exit::BadInput;

#[derive(clap::Args)]
pub struct Args {
    /// The estimator to run.
    #[arg(long, value_enum)]
    algo: Algo,
    /// Measurement CSV with a header naming t, x_meas, y_meas (extra columns ignored).
    #[arg(long)]
    input: PathBuf,
    /// Where to write the estimates (CSV).
    #[arg(long)]
    output: PathBuf,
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
}

/// The median time between rows (of the first 10 001): the radar period the filters are tuned
/// for, robust to a few long gaps.
fn median_period_s(rows: &[vehicle::radar_csv::RadarRow]) -> Option<f64> {
    let head = &rows[..rows.len().min(10_001)];
    let mut dts: Vec<f64> = head.windows(2).map(|w| w[1].t_s - w[0].t_s).collect();
    if dts.is_empty() {
        return None;
    }
    dts.sort_by(f64::total_cmp);
    Some(dts[dts.len() / 2])
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let algo = args.algo;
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
    // The output is checked before the long part: not a directory, not the input.
    check_output(&args.output, &[&args.input])?;
    let rows = read_radar_csv(&args.input)?;
    let radar_period_s = median_period_s(&rows).unwrap_or(1e-3);
    let config = EstimatorConfig {
        dt_s: args.dt,
        blend: args.blend,
        hold: args.hold,
        radar: RadarHints::new(radar_period_s, args.meas_sigma),
        ..EstimatorConfig::default()
    };
    let estimator = registry::build(algo, &config).map_err(|e| BadInput(e.to_string()))?;
    let mut tracker = Tracker::new(estimator, policy).with_gate(Some(args.gate_m));

    let mut out = AtomicFile::create_checked(&args.output, &[&args.input])
        .with_context(|| format!("creating {}", args.output.display()))?;
    writeln!(out, "t,x,y,v,psi,delta_f,accel,w1,w2,w3,status")?;
    for (i, row) in rows.iter().enumerate() {
        if i % 1024 == 0 {
            shutdown::check()?;
        }
        let m = row.position().map(|(x, y)| Position::new(x, y));
        let est = tracker
            .on_sample(row.t_s, m)
            .map_err(|e| BadInput(format!("{}: data row {}: {e}", args.input.display(), i + 1)))?;
        if est.status.has(EstimateStatus::DIVERGED) {
            anyhow::bail!(
                "{algo} diverged at t = {} s (data row {} of {}): state {:?}; no output written",
                row.t_s,
                i + 1,
                args.input.display(),
                est.state
            );
        }
        let s = est.state;
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{}",
            row.t_s,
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
        )?;
    }
    out.commit()
        .with_context(|| format!("writing {}", args.output.display()))?;
    eprintln!(
        "{algo}: {} samples from {} -> {} ({} refused by the {} m gate)",
        rows.len(),
        args.input.display(),
        args.output.display(),
        tracker.gated_total(),
        args.gate_m
    );
    Ok(())
}
