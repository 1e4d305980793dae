//! `estimator tradeoff`: the robust YCOO's position / psi / V RMS against its bandwidth
//! multiplier, both Youla designs, for two cells of the evaluation matrix, beside the best
//! filter's. Prints a table, optionally writes the JSON and the figure.

use std::path::PathBuf;

use anyhow::Context;
use cli_support::exit::BadInput;
use estimator_lab::matrix::builtin_scenarios;
use estimator_lab::tradeoff::{
    default_scales, render_text, run_tradeoff, tradeoff_figure, TradeoffCellSpec, TradeoffConfig,
};

use crate::matrix::parse_noise;
use crate::report_out::{progress_bar, write_json};

fn parse_cell(text: &str) -> Result<TradeoffCellSpec, BadInput> {
    let parts: Vec<&str> = text.trim().split(':').collect();
    let [rate, noise, scenario] = parts[..] else {
        return Err(BadInput(format!(
            "--cells: '{text}' is not RATE_HZ:NOISE:SCENARIO"
        )));
    };
    let rate_hz: f64 = rate
        .parse()
        .map_err(|_| BadInput(format!("--cells: '{rate}' is not a rate in Hz")))?;
    if !(rate_hz > 0.0 && rate_hz <= 1e4) {
        return Err(BadInput(format!(
            "--cells: {rate_hz} Hz is outside (0, 10000] (the truth step is 1e-4 s)"
        )));
    }
    builtin_scenarios(&[scenario]).map_err(|e| BadInput(format!("--cells: {e}")))?;
    Ok(TradeoffCellSpec {
        rate_hz,
        noise: parse_noise(noise)?,
        scenario: scenario.to_string(),
    })
}

#[derive(clap::Args)]
pub struct Args {
    /// Monte Carlo runs per point.
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Base seed (as for `estimator matrix`).
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Bandwidth multipliers, comma-separated (default 2^(k/3), k = -6..6: 0.25 to 4).
    #[arg(long, value_delimiter = ',')]
    scales: Option<Vec<f64>>,
    /// Cells as RATE_HZ:NOISE:SCENARIO, comma-separated (NOISE is "paper" or a sigma in metres;
    /// default 10:0.1:lane_change,100:0.1:double_lane_change).
    #[arg(long, value_delimiter = ',')]
    cells: Option<Vec<String>>,
    /// Cut every scenario to at most this many seconds.
    #[arg(long)]
    max_duration_s: Option<f64>,
    /// Write the report as JSON.
    #[arg(long)]
    json: Option<PathBuf>,
    /// Draw the figure (PNG).
    #[arg(long)]
    plot: Option<PathBuf>,
}

fn config(args: &Args) -> Result<TradeoffConfig, BadInput> {
    if args.runs == 0 {
        return Err(BadInput("--runs must be at least 1".into()));
    }
    let mut cfg = TradeoffConfig::new(args.runs);
    cfg.seed = args.seed;
    let mut scales = args.scales.clone().unwrap_or_else(default_scales);
    if scales.is_empty() || !scales.iter().all(|s| *s > 0.0 && s.is_finite()) {
        return Err(BadInput("--scales must be positive numbers".into()));
    }
    scales.sort_by(f64::total_cmp);
    scales.dedup();
    cfg.scales = scales;
    if let Some(cells) = &args.cells {
        cfg.cells = cells
            .iter()
            .map(|c| parse_cell(c))
            .collect::<Result<_, _>>()?;
        if cfg.cells.is_empty() {
            return Err(BadInput("--cells names no cell".into()));
        }
    }
    if let Some(d) = args.max_duration_s {
        if !(d > 0.0 && d.is_finite()) {
            return Err(BadInput(format!("--max-duration-s {d} must be > 0")));
        }
        cfg.max_duration_s = Some(d);
    }
    Ok(cfg)
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let cfg = config(&args)?;
    let bar = progress_bar(cfg.cells.len() * (1 + 2 * cfg.scales.len()), "points");
    let report = run_tradeoff(&cfg, &|| bar.inc(1)).context("running the trade-off study")?;
    bar.finish_and_clear();
    println!("{}", render_text(&report));
    if let Some(path) = &args.json {
        write_json(path, &report)?;
    }
    if let Some(path) = &args.plot {
        tradeoff_figure(&report, path).with_context(|| format!("drawing {}", path.display()))?;
        eprintln!("wrote {}", path.display());
    }
    Ok(())
}
