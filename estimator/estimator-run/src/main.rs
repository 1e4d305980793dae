//! `estimator-run`: the live estimator process. For each radar sample of the run it steps one
//! estimator up to the sample's time (internal step `--dt`, 1e-4 s by default), publishes one
//! estimate with its timestamps and compute time, and goes back to sleep (WaitSet on the radar
//! event, default) or busy-polls (`--wait spin`, burns a core). SIGINT/SIGTERM end it cleanly: the
//! iceoryx2 node and ports are dropped, so no stale files stay behind.
//!
//! The estimator runs inside the library's [`estimator_core::intake::SampleIntake`] (the same start-up and
//! input checks as `estimator replay`). The paper's observers assume a known initial state: pass it
//! with `--init X,Y,V,PSI_RAD` or take it from the scenario with `--scenario NAME` (the estimator
//! starts from it at the first radar sample's time, t = 0 when it is there from the start); or let
//! it acquire position, heading and speed from the first `--acquire SPAN_S` seconds of
//! measurements (for estimators that do not need the exact initial state).

mod pipeline;

use std::process::ExitCode;

use anyhow::Context;
use estimator_core::estimate::{Algo, RadarHints};
use estimator_core::intake::{InitPolicy, SampleIntake};
use estimator_core::registry::{self, EstimatorConfig};
use estimator_core::substep::MeasurementHold;
use estimator_core::ycoo_robust::RobustDesign;
use pipeline_ipc::wait::WaitMode;
use pipeline_ipc::IpcError;
use vehicle::State;

use cli_support::exit::BadInput;

/// The live estimator process of the pipeline.
#[derive(clap::Parser, Debug)]
#[command(name = "estimator-run", version)]
pub struct Args {
    /// The estimator to run.
    #[arg(long, value_enum)]
    pub algo: Algo,
    #[command(flatten)]
    pub process: cli_support::process::ProcessArgs,
    /// Initial state X,Y,V,PSI_RAD.
    #[arg(long, conflicts_with_all = ["scenario", "acquire"])]
    pub init: Option<String>,
    /// Take the initial state from this scenario (built-in name or FILE#NAME).
    #[arg(long, conflicts_with = "acquire")]
    pub scenario: Option<String>,
    /// Acquire the initial state from the measurements of the first SPAN_S seconds
    /// (least-squares line: position, heading, speed).
    #[arg(long, value_name = "SPAN_S")]
    pub acquire: Option<f64>,
    /// Internal observer step.
    #[arg(long, default_value_t = 1e-4)]
    pub dt: f64,
    /// Nominal radar rate (filters and the robust YCOO use the period).
    #[arg(long, default_value_t = 1000.0)]
    pub rate_hz: f64,
    /// Nominal per-sample position noise sigma (filters and the robust YCOO).
    #[arg(long, default_value_t = 0.1)]
    pub meas_sigma: f64,
    /// Measurement hold between radar instants (the continuous-time observers).
    #[arg(long, value_enum, default_value_t = MeasurementHold::Linear)]
    pub hold: MeasurementHold,
    /// How to wait for the next radar sample.
    #[arg(long, value_enum, default_value_t = WaitMode::Waitset)]
    pub wait: WaitMode,
    /// Start from the newest estimate another process published under this `--name` (a planned
    /// swap), warmed on the radar samples buffered meanwhile; falls back to the configured
    /// start-up after `--seed-timeout-s`.
    #[arg(long)]
    pub seed_from_slot: bool,
    /// With --seed-from-slot: how long to wait for the slot's newest estimate before falling
    /// back to the configured start-up.
    #[arg(long, default_value_t = 0.5)]
    pub seed_timeout_s: f64,
    /// Step this many simulated seconds after the start before publishing (standby).
    #[arg(long, default_value_t = 0.0)]
    pub warmup_s: f64,
    /// Once ready (started and warmed up), write `{"pid":..,"seq":..}` here (atomically).
    #[arg(long)]
    pub ready_file: Option<std::path::PathBuf>,
    /// Input gate (the library `SampleIntake`'s, as in replay): a measurement farther than this from
    /// the position the last estimate predicts is not used (counted as gated; after 100 in a row
    /// the gate reopens). 0 turns it off.
    #[arg(long, default_value_t = estimator_core::intake::DEFAULT_GATE_M)]
    pub gate_m: f64,
    /// Youla design of ycoo-robust (as `estimator matrix --robust-design`): discrete (the
    /// default) or continuous.
    #[arg(long, value_enum, default_value_t = RobustDesign::default())]
    pub robust_design: RobustDesign,
}

fn main() -> ExitCode {
    cli_support::process::main("estimator-run", &is_input_error, run)
}

/// The input errors of the libraries (exit code 2).
fn is_input_error(cause: &(dyn std::error::Error + 'static)) -> bool {
    cause.is::<vehicle::scenario::ScenarioError>() || IpcError::is_input_error(cause)
}

fn run(args: Args) -> anyhow::Result<()> {
    let policy = init_policy(&args)?;
    let hold = args.hold;
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0 && args.rate_hz <= 10_000.0) {
        return Err(BadInput(format!("--rate-hz {} must be in (0, 10000]", args.rate_hz)).into());
    }
    if !(args.seed_timeout_s.is_finite() && args.seed_timeout_s >= 0.0) {
        return Err(BadInput(format!(
            "--seed-timeout-s {} must be >= 0",
            args.seed_timeout_s
        ))
        .into());
    }
    if !(args.warmup_s.is_finite() && args.warmup_s >= 0.0) {
        return Err(BadInput(format!("--warmup-s {} must be >= 0", args.warmup_s)).into());
    }
    if !(args.meas_sigma.is_finite() && args.meas_sigma > 0.0 && args.meas_sigma <= 100.0) {
        return Err(BadInput(format!(
            "--meas-sigma {} must be in (0, 100] m",
            args.meas_sigma
        ))
        .into());
    }
    if !(args.gate_m.is_finite() && args.gate_m >= 0.0) {
        return Err(BadInput(format!("--gate-m {} must be >= 0", args.gate_m)).into());
    }
    let (make, algo_code, algo_name): (pipeline::MakeTracker, u32, String) = {
        let algo: Algo = args.algo;
        let cfg = EstimatorConfig {
            dt_s: args.dt,
            radar: RadarHints::new(1.0 / args.rate_hz, args.meas_sigma),
            hold,
            robust_design: args.robust_design,
            ..EstimatorConfig::default()
        };
        let gate_m = args.gate_m;
        // Built once here so that a bad configuration is refused at start, not at seeding.
        registry::build(algo, &cfg).map_err(|e| BadInput(format!("--algo {}: {e}", args.algo)))?;
        let make = move |p: Option<InitPolicy>| {
            let est = registry::build(algo, &cfg).map_err(|e| anyhow::anyhow!("{e}"))?;
            Ok(SampleIntake::new(est, p.unwrap_or(policy)).with_gate(Some(gate_m)))
        };
        (
            Box::new(make),
            wire::payload::algo_code(algo.name()),
            algo.name().to_string(),
        )
    };
    let name = args
        .process
        .name
        .clone()
        .unwrap_or_else(|| algo_name.clone());
    let settings = pipeline::Settings {
        run_id: args.process.run_id.clone(),
        name,
        algo_code,
        wait: args.wait,
        cpu: args.process.cpu,
        rt_priority: args.process.rt_priority,
        startup: pipeline::Startup {
            seed_from_slot: args.seed_from_slot,
            seed_timeout_s: args.seed_timeout_s,
            warmup_s: args.warmup_s,
            ready_file: args.ready_file.clone(),
            make,
        },
    };
    pipeline::serve(settings)
}

fn init_policy(args: &Args) -> anyhow::Result<InitPolicy> {
    if let Some(span_s) = args.acquire {
        if !(span_s.is_finite() && span_s > 0.0) {
            return Err(
                BadInput(format!("--acquire {span_s} must be a positive span in s")).into(),
            );
        }
        return Ok(InitPolicy::FromMeasurements { span_s });
    }
    initial_state(args).map(InitPolicy::Given)
}

fn initial_state(args: &Args) -> anyhow::Result<State> {
    if let Some(text) = &args.init {
        return State::parse_init(text)
            .map_err(|e| BadInput(format!("--init '{text}': {e}")).into());
    }
    if let Some(arg) = &args.scenario {
        let scenario = vehicle::scenario::ScenarioSet::one_from_cli(arg)
            .with_context(|| format!("--scenario '{arg}'"))?;
        return Ok(scenario.init_state());
    }
    Err(
        BadInput("the initial state is needed: --init X,Y,V,PSI_RAD or --scenario NAME".into())
            .into(),
    )
}

#[cfg(test)]
mod wire_tests {
    use estimator_core::estimate::{Algo, EstimateStatus};
    use wire::payload;

    /// The status bits the estimators set are the bits the wire documents.
    #[test]
    fn status_bits_and_algorithm_codes_match_the_wire() {
        assert_eq!(
            EstimateStatus::MEASUREMENT_USED,
            payload::STATUS_MEASUREMENT_USED
        );
        assert_eq!(EstimateStatus::COASTING, payload::STATUS_COASTING);
        assert_eq!(EstimateStatus::DIVERGED, payload::STATUS_DIVERGED);
        assert_eq!(EstimateStatus::GATED, payload::STATUS_GATED);
        assert_eq!(EstimateStatus::REACQUIRED, payload::STATUS_REACQUIRED);
        assert_eq!(EstimateStatus::ACQUIRING, payload::STATUS_ACQUIRING);
        for algo in Algo::ALL {
            assert_eq!(
                payload::algo_name(payload::algo_code(algo.name())),
                algo.name()
            );
        }
    }
}

cli_support::flag_test!(Args);
