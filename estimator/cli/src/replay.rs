//! `estimator replay`: runs one estimator over a measurement CSV (`t,x_meas,y_meas`, NaN =
//! dropout) and writes its estimate at every radar instant. The output appears only when the whole
//! run succeeded: a diverged estimator ends with an error naming the time and input line, and no
//! file.

use std::io::Write;
use std::path::PathBuf;

use anyhow::Context;
use cli_support::atomic_file::AtomicFile;
use estimator_core::blend::BlendKind;
use estimator_core::estimate::{Algo, EstimateStatus, Position, RadarHints};
use estimator_core::registry::{self, EstimatorConfig};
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

pub fn run(args: Args) -> anyhow::Result<()> {
    let algo = args.algo;
    if !(args.dt > 0.0 && args.dt <= 0.1) {
        return Err(BadInput(format!("--dt {} must be in (0, 0.1] seconds", args.dt)).into());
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
    let rows = read_radar_csv(&args.input)?;
    let radar_period_s = if rows.len() > 1 {
        (rows[rows.len() - 1].t_s - rows[0].t_s) / (rows.len() - 1) as f64
    } else {
        1e-3
    };
    let config = EstimatorConfig {
        dt_s: args.dt,
        blend: args.blend,
        hold: args.hold,
        radar: RadarHints::new(radar_period_s, args.meas_sigma),
        ..EstimatorConfig::default()
    };
    let estimator = registry::build(algo, &config).map_err(|e| BadInput(e.to_string()))?;
    let mut tracker = Tracker::new(estimator, policy).with_gate(Some(args.gate_m));

    let mut out = AtomicFile::create(&args.output)
        .with_context(|| format!("creating {}", args.output.display()))?;
    writeln!(out, "t,x,y,v,psi,delta_f,accel,w1,w2,w3,status")?;
    for (i, row) in rows.iter().enumerate() {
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
