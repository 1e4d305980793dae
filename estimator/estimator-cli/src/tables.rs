//! `estimator tables`: the paper's Monte Carlo experiments (Tables V-IX), printed with the paper's
//! value beside each of ours, optionally as JSON and as figures.

use std::path::PathBuf;

use anyhow::Context;
use estimator_core::blend::BlendKind;
use estimator_core::luenberger::LuenbergerInputs;
use estimator_core::registry::EstimatorConfig;
use estimator_core::substep::MeasurementHold;
use estimator_lab::plots;
use estimator_lab::tables::{render_text, run_tables, TablesConfig, TablesReport};
use vehicle::noise::NoiseSpec;
use vehicle::scenario::ScenarioSet;

use cli_support::exit::BadInput;

use crate::report_out::{progress_bar, write_json};

#[derive(clap::Args)]
pub struct Args {
    /// Monte Carlo runs per scenario and estimator (the paper: 30).
    #[arg(long, default_value_t = 30)]
    runs: usize,
    /// Base seed; run j of scenario i uses vehicle::noise::seed_for_run(seed, i, j).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Noise preset (default paper: intensity 1e-9 m^2 s, per-sample variance q/Ts).
    #[arg(long, value_enum, conflicts_with = "noise_std")]
    noise: Option<NoisePreset>,
    /// Per-sample noise sigma in metres on X and Y.
    #[arg(long)]
    noise_std: Option<f64>,
    /// What the Luenberger observer's model is fed: zero (a real tracker) or known (the true
    /// inputs, which reproduces the paper's numbers).
    #[arg(long, value_enum, default_value_t = LuenbergerInputs::Zero)]
    luenberger_inputs: LuenbergerInputs,
    /// YCOO blend: paper (eqs 78-80 as printed) or smooth.
    #[arg(long, value_enum, default_value_t = BlendKind::Paper)]
    blend: BlendKind,
    /// Measurement hold between radar samples for the observers.
    #[arg(long, value_enum, default_value_t = MeasurementHold::Linear)]
    hold: MeasurementHold,
    /// A scenario file to use instead of the paper's five (same format as scenarios/paper.json).
    #[arg(long)]
    scenarios: Option<PathBuf>,
    /// Write the full report as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Write figures (PNG) into this directory.
    #[arg(long)]
    plots: Option<PathBuf>,
}

/// A noise preset by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum NoisePreset {
    /// White noise of intensity 1e-9 m^2 s (per-sample variance q / Ts).
    Paper,
    /// No noise.
    None,
}

impl NoisePreset {
    fn spec(self) -> NoiseSpec {
        match self {
            NoisePreset::Paper => NoiseSpec::paper(),
            NoisePreset::None => NoiseSpec::None,
        }
    }
}

pub fn run(args: Args) -> anyhow::Result<()> {
    if args.runs < 2 {
        return Err(BadInput(format!(
            "--runs {} is too few: the t-tests need at least 2 runs",
            args.runs
        ))
        .into());
    }
    let noise = match (args.noise, args.noise_std) {
        (_, Some(sigma_m)) => NoiseSpec::from_cli(None, Some(sigma_m)),
        (preset, None) => Ok(preset.unwrap_or(NoisePreset::Paper).spec()),
    }
    .map_err(|e| BadInput(format!("noise: {e}")))?;
    let set = match &args.scenarios {
        Some(path) => ScenarioSet::load(path)?,
        None => ScenarioSet::paper(),
    };
    if set.is_empty() {
        return Err(BadInput(format!(
            "--scenarios {}: the file holds no scenario",
            args.scenarios
                .as_deref()
                .map_or_else(String::new, |p| p.display().to_string())
        ))
        .into());
    }
    let hold = args.hold;
    let cfg = TablesConfig {
        runs: args.runs,
        seed: args.seed,
        noise,
        luenberger_inputs: args.luenberger_inputs,
        blend: args.blend,
        estimator: EstimatorConfig {
            hold,
            ..EstimatorConfig::default()
        },
        scenarios: set.iter().cloned().collect(),
        keep_traces: args.plots.is_some(),
        dt_truth_s: 1e-4,
    };
    if let Some(dir) = &args.plots {
        plots::ensure_font().context("--plots")?;
        std::fs::create_dir_all(dir)
            .with_context(|| format!("creating the plots directory {}", dir.display()))?;
    }

    let bar = progress_bar(cfg.scenarios.len() * cfg.runs * 2, "runs");
    let report = run_tables(&cfg, &|| bar.inc(1)).context("running the experiments")?;
    bar.finish_and_clear();

    println!("{}", render_text(&report));
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if let Some(dir) = &args.plots {
        write_figures(dir, &cfg, &report)?;
        eprintln!("wrote figures to {}", dir.display());
    }
    Ok(())
}

fn write_figures(
    dir: &std::path::Path,
    cfg: &TablesConfig,
    report: &TablesReport,
) -> anyhow::Result<()> {
    for (i, scenario) in cfg.scenarios.iter().enumerate() {
        let truth = scenario.truth(cfg.dt_truth_s, 1.0)?;
        let traces: Vec<(&str, &[estimator_core::StateEstimate])> = ["ycoo", "luenberger"]
            .iter()
            .filter_map(|&a| {
                report
                    .traces
                    .get(&(scenario.name.clone(), a.to_string()))
                    .map(|t| (a, t.as_slice()))
            })
            .collect();
        let path = dir.join(format!("fig{:02}_{}.png", 7 + i, scenario.name));
        plots::scenario_figure(&path, &scenario.name, &truth, &traces)
            .with_context(|| format!("drawing {}", path.display()))?;
    }
    let mut cells = Vec::new();
    for algo in ["ycoo", "luenberger"] {
        for (scale, per_algo) in &report.robustness {
            if let Some(cell) = per_algo.get(algo) {
                let scale: f64 = scale.parse().unwrap_or(f64::NAN);
                cells.push((algo, scale, cell.errors.as_slice()));
            }
        }
    }
    let path = dir.join("fig12_13_robustness.png");
    plots::robustness_figure(&path, &cells)
        .with_context(|| format!("drawing {}", path.display()))?;
    Ok(())
}
