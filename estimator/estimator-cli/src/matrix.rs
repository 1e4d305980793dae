//! `estimator matrix`: the evaluation matrix (radar rate x noise x scenario x estimator), printed
//! as a text table grouped by (rate, noise), optionally as JSON, and optionally the radar CSVs of
//! every run for a peer implementation (FilterPy, `bench/peers/`).

use std::path::PathBuf;

use anyhow::Context;
use estimator_core::estimate::Algo;
use estimator_core::ycoo_robust::RobustDesign;
use estimator_lab::matrix::{
    builtin_scenarios, export_csv, render_text, run_matrix, InitMode, MatrixConfig,
};
use vehicle::noise::NoiseSpec;

use cli_support::exit::BadInput;

use crate::report_out::{progress_bar, write_json};

#[derive(clap::Args)]
pub struct Args {
    /// Monte Carlo runs per cell.
    #[arg(long, default_value_t = 3)]
    runs: usize,
    /// CI-sized subset: 10 and 100 Hz, paper noise and sigma 0.1 m, lane_change, full_loop and
    /// dropouts cut to 6 s, one run (unless --runs is given).
    #[arg(long)]
    quick: bool,
    /// Base seed; run j of scenario i uses vehicle::noise::seed_for_run(seed, i, j).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Radar rates in Hz, comma-separated (default 10,20,100,1000).
    #[arg(long, value_delimiter = ',')]
    rates: Option<Vec<f64>>,
    /// Noise levels, comma-separated: "paper" or a per-sample sigma in metres (default
    /// paper,0.05,0.1,0.3).
    #[arg(long, value_delimiter = ',')]
    noises: Option<Vec<String>>,
    /// Built-in scenario names, comma-separated (default: the paper's five and the extra four).
    #[arg(long, value_delimiter = ',')]
    scenarios: Option<Vec<String>>,
    /// Estimators, comma-separated (default: every one in the registry).
    #[arg(long, value_enum, value_delimiter = ',')]
    algos: Option<Vec<Algo>>,
    /// Youla design of ycoo-robust: discrete (G_c(z) H2-optimal at the radar period, with a
    /// covariance and the MMSE estimate of the loop's error; the default) or continuous (G_c(s)
    /// discretised at the radar period).
    #[arg(long, value_enum, default_value_t = RobustDesign::default())]
    robust_design: RobustDesign,
    /// Initial state of each estimator.
    #[arg(long, value_enum, default_value_t = InitMode::ByAlgorithm)]
    init: InitMode,
    /// Errors before this simulated time are not scored.
    #[arg(long, default_value_t = 1.0)]
    settle_s: f64,
    /// Cut every scenario to at most this many seconds.
    #[arg(long)]
    max_duration_s: Option<f64>,
    /// Write the report as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write the radar CSVs (t,x_meas,y_meas,x_true,y_true,v_true,psi_true) of every
    /// (rate, noise, scenario, run) and a manifest.json into this directory, then exit.
    #[arg(long)]
    export_csv: Option<PathBuf>,
}

pub(crate) fn parse_noise(text: &str) -> Result<NoiseSpec, BadInput> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("paper") {
        return Ok(NoiseSpec::paper());
    }
    let sigma: f64 = t.parse().map_err(|_| {
        BadInput(format!(
            "--noises: '{t}' is neither 'paper' nor a sigma in metres"
        ))
    })?;
    let spec = NoiseSpec::Sigma { sigma_m: sigma };
    spec.validate()
        .map_err(|e| BadInput(format!("--noises: {e}")))?;
    Ok(spec)
}

fn config(args: &Args, runs_given: bool) -> anyhow::Result<MatrixConfig> {
    let mut cfg = if args.quick {
        MatrixConfig::quick()?
    } else {
        MatrixConfig::full(args.runs)?
    };
    if runs_given || !args.quick {
        cfg.runs = args.runs;
    }
    if cfg.runs == 0 {
        return Err(BadInput("--runs must be at least 1".into()).into());
    }
    cfg.seed = args.seed;
    if let Some(rates) = &args.rates {
        for &r in rates {
            if !(r > 0.0 && r <= 1e4 && r.is_finite()) {
                return Err(BadInput(format!(
                    "--rates: {r} Hz is outside (0, 10000] (the truth step is 1e-4 s)"
                ))
                .into());
            }
        }
        cfg.rates_hz = rates.clone();
    }
    if let Some(noises) = &args.noises {
        cfg.noises = noises
            .iter()
            .map(|n| parse_noise(n))
            .collect::<Result<_, _>>()?;
    }
    if let Some(names) = &args.scenarios {
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        cfg.scenarios =
            builtin_scenarios(&names).map_err(|e| BadInput(format!("--scenarios: {e}")))?;
    }
    if let Some(algos) = &args.algos {
        cfg.algos = algos.clone();
    }
    cfg.init = args.init;
    cfg.robust_design = args.robust_design;
    if !(args.settle_s >= 0.0 && args.settle_s.is_finite()) {
        return Err(BadInput(format!("--settle-s {} must be >= 0", args.settle_s)).into());
    }
    cfg.settle_s = args.settle_s;
    if let Some(d) = args.max_duration_s {
        if !(d > 0.0 && d.is_finite()) {
            return Err(BadInput(format!("--max-duration-s {d} must be > 0")).into());
        }
        cfg.max_duration_s = Some(d);
    }
    Ok(cfg)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let runs_given = std::env::args().any(|a| a == "--runs" || a.starts_with("--runs="));
    let cfg = config(&args, runs_given)?;
    if let Some(dir) = &args.export_csv {
        let n = export_csv(&cfg, dir)
            .with_context(|| format!("exporting radar CSVs to {}", dir.display()))?;
        eprintln!("wrote {n} CSV files and manifest.json to {}", dir.display());
        return Ok(());
    }
    let total = cfg.rates_hz.len() * cfg.noises.len() * cfg.scenarios.len() * cfg.algos.len();
    let bar = progress_bar(total, "cells");
    let report = run_matrix(&cfg, &|| bar.inc(1)).context("running the matrix")?;
    bar.finish_and_clear();
    println!("{}", render_text(&report));
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    Ok(())
}
