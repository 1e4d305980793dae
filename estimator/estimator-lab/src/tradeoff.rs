//! The robust YCOO's accuracy against its bandwidth (`estimator tradeoff`): for
//! a few (rate, noise, scenario) cells, `ycoo-robust` with both Youla designs at a grid of
//! bandwidth multipliers ([`estimator_core::ycoo_robust::RobustTuning::bandwidth_scale`]; 1 = the
//! design's own choice), position / psi / V RMS of each against the best filter's (ekf, imm) on
//! the same samples, as data ([`TradeoffReport`], serialisable) and as a figure
//! ([`tradeoff_figure`]).
//!
//! Every point is one evaluation-matrix cell ([`crate::matrix::run_matrix`] with the cell's rate,
//! noise and scenario alone): the same truth, radar samples, seeds, acquisition from the
//! measurements and scoring. The seeds depend on the scenario's position in the configuration
//! (one here), so the numbers are of the same kind as the matrix's, not the same draws.

use std::path::Path;
use std::time::Instant;

use plotters::prelude::*;
use rayon::prelude::*;
use serde::Serialize;
use vehicle::noise::NoiseSpec;

use crate::figure::FigureError;
use crate::matrix::{self, builtin_scenarios, CellRms, InitMode, MatrixConfig};
use crate::LabError;
use estimator_core::estimate::Algo;
use estimator_core::ycoo_robust::RobustDesign;

/// Why the study could not run.
#[derive(Debug, thiserror::Error)]
pub enum TradeoffError {
    /// A configuration value out of range.
    #[error("invalid trade-off configuration: {0}")]
    Config(&'static str),
    /// A run could not be set up.
    #[error(transparent)]
    Lab(#[from] LabError),
}

/// One (rate, noise, scenario) cell of the study.
#[derive(Debug, Clone, PartialEq)]
pub struct TradeoffCellSpec {
    /// Radar rate, Hz.
    pub rate_hz: f64,
    /// The radar's noise.
    pub noise: NoiseSpec,
    /// The scenario's name.
    pub scenario: String,
}

/// What to run.
#[derive(Debug, Clone)]
pub struct TradeoffConfig {
    /// The cells.
    pub cells: Vec<TradeoffCellSpec>,
    /// Bandwidth multipliers, ascending.
    pub scales: Vec<f64>,
    /// Monte Carlo runs per point.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// Errors before this time are not scored, s.
    pub settle_s: f64,
    /// Scenarios longer than this are cut, s (None: full length).
    pub max_duration_s: Option<f64>,
}

/// The default grid: `2^(k/3)`, k = -6..=6 (0.25 to 4, 13 points, 1 included exactly).
pub fn default_scales() -> Vec<f64> {
    (-6..=6).map(|k| 2f64.powf(k as f64 / 3.0)).collect()
}

/// The two default cells: 10 Hz, sigma 0.1 m on `lane_change` (a low rate) and 100 Hz, sigma
/// 0.1 m on `double_lane_change` (a sharper manoeuvre). Not the paper's noise: its 1e-4 m at
/// 10 Hz leaves position at the noise floor at every bandwidth, so there is no trade-off to see.
pub fn default_cells() -> Vec<TradeoffCellSpec> {
    vec![
        TradeoffCellSpec {
            rate_hz: 10.0,
            noise: NoiseSpec::Sigma { sigma_m: 0.1 },
            scenario: "lane_change".into(),
        },
        TradeoffCellSpec {
            rate_hz: 100.0,
            noise: NoiseSpec::Sigma { sigma_m: 0.1 },
            scenario: "double_lane_change".into(),
        },
    ]
}

impl TradeoffConfig {
    /// The default study: [`default_cells`], [`default_scales`], `runs` runs per point.
    pub fn new(runs: usize) -> Self {
        Self {
            cells: default_cells(),
            scales: default_scales(),
            runs,
            seed: 1,
            settle_s: 1.0,
            max_duration_s: None,
        }
    }
}

/// One point of a curve.
#[derive(Debug, Clone, Serialize)]
pub struct TradeoffPoint {
    /// The bandwidth multiplier.
    pub bandwidth_scale: f64,
    /// Mean RMS over the runs that did not diverge (NaN if none).
    pub rms: CellRms,
    /// Runs that diverged.
    pub diverged_runs: usize,
}

/// One design's curve in one cell.
#[derive(Debug, Clone, Serialize)]
pub struct TradeoffCurve {
    /// The design (`continuous` or `discrete`).
    pub design: &'static str,
    /// One point per bandwidth multiplier.
    pub points: Vec<TradeoffPoint>,
}

/// One cell: the curves of both designs and the best filter's RMS.
#[derive(Debug, Clone, Serialize)]
pub struct TradeoffCell {
    /// Radar rate, Hz.
    pub rate_hz: f64,
    /// The noise, as named in reports.
    pub noise: String,
    /// Its per-sample sigma, m.
    pub noise_sigma_m: f64,
    /// The scenario's name.
    pub scenario: String,
    /// Per state, the smaller RMS of ekf and imm (those that did not diverge).
    pub best_filter: CellRms,
    /// One curve per design.
    pub curves: Vec<TradeoffCurve>,
}

/// The whole study.
#[derive(Debug, Clone, Serialize)]
pub struct TradeoffReport {
    /// Monte Carlo runs per point.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// Errors before this time were not scored, s.
    pub settle_s: f64,
    /// Scenarios were cut to this, s (None: full length).
    pub max_duration_s: Option<f64>,
    /// The bandwidth multipliers.
    pub scales: Vec<f64>,
    /// Worker threads.
    pub threads: usize,
    /// Wall time, s.
    pub elapsed_s: f64,
    /// Every cell.
    pub cells: Vec<TradeoffCell>,
}

/// What one job of the study runs: the filters of a cell, or ycoo-robust at one design and scale.
#[derive(Clone, Copy)]
enum Job {
    Filters,
    Robust(RobustDesign, f64),
}

fn matrix_config(
    cfg: &TradeoffConfig,
    cell: &TradeoffCellSpec,
    job: Job,
) -> Result<MatrixConfig, LabError> {
    let (algos, design, scale) = match job {
        Job::Filters => (vec![Algo::Ekf, Algo::Imm], RobustDesign::default(), 1.0),
        Job::Robust(d, s) => (vec![Algo::YcooRobust], d, s),
    };
    Ok(MatrixConfig {
        rates_hz: vec![cell.rate_hz],
        noises: vec![cell.noise],
        scenarios: builtin_scenarios(&[cell.scenario.as_str()])?,
        algos,
        runs: cfg.runs,
        seed: cfg.seed,
        init: InitMode::ByAlgorithm,
        settle_s: cfg.settle_s,
        max_duration_s: cfg.max_duration_s,
        robust_design: design,
        robust_bandwidth_scale: scale,
    })
}

/// Runs the study; `progress` is called once per finished point (filters included).
pub fn run_tradeoff(
    cfg: &TradeoffConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<TradeoffReport, TradeoffError> {
    if cfg.runs == 0 {
        return Err(TradeoffError::Config("at least one run per point"));
    }
    if cfg.cells.is_empty() {
        return Err(TradeoffError::Config("at least one cell"));
    }
    if cfg.scales.is_empty() || !cfg.scales.iter().all(|s| *s > 0.0 && s.is_finite()) {
        return Err(TradeoffError::Config(
            "bandwidth scales must be positive and finite",
        ));
    }
    let started = Instant::now();
    let mut jobs = Vec::new();
    for ci in 0..cfg.cells.len() {
        jobs.push((ci, Job::Filters));
        for design in RobustDesign::ALL {
            for &s in &cfg.scales {
                jobs.push((ci, Job::Robust(design, s)));
            }
        }
    }
    let silent = || {};
    let results: Vec<(usize, Job, matrix::MatrixReport)> = jobs
        .par_iter()
        .map(|&(ci, job)| {
            let m = matrix_config(cfg, &cfg.cells[ci], job)?;
            let r = matrix::run_matrix(&m, &silent)?;
            progress();
            Ok((ci, job, r))
        })
        .collect::<Result<_, LabError>>()?;
    let mut cells = Vec::new();
    for (ci, spec) in cfg.cells.iter().enumerate() {
        let mine = results.iter().filter(|(c, _, _)| *c == ci);
        let filters = mine
            .clone()
            .find(|(_, j, _)| matches!(j, Job::Filters))
            .map(|(_, _, r)| r)
            .ok_or(TradeoffError::Config("no filter run"))?;
        let best_filter = matrix::best_filter(filters.cells.iter());
        let first = filters
            .cells
            .first()
            .ok_or(TradeoffError::Config("no filter cell"))?;
        let curves = RobustDesign::ALL
            .iter()
            .map(|&design| TradeoffCurve {
                design: design.name(),
                points: mine
                    .clone()
                    .filter_map(|(_, j, r)| match j {
                        Job::Robust(d, s) if *d == design => {
                            r.cells.first().map(|c| TradeoffPoint {
                                bandwidth_scale: *s,
                                rms: c.rms,
                                diverged_runs: c.diverged_runs,
                            })
                        }
                        _ => None,
                    })
                    .collect(),
            })
            .collect();
        cells.push(TradeoffCell {
            rate_hz: spec.rate_hz,
            noise: first.noise.clone(),
            noise_sigma_m: first.noise_sigma_m,
            scenario: spec.scenario.clone(),
            best_filter,
            curves,
        });
    }
    Ok(TradeoffReport {
        runs: cfg.runs,
        seed: cfg.seed,
        settle_s: cfg.settle_s,
        max_duration_s: cfg.max_duration_s,
        scales: cfg.scales.clone(),
        threads: rayon::current_num_threads(),
        elapsed_s: started.elapsed().as_secs_f64(),
        cells,
    })
}

/// The text summary: per cell and design, the RMS at each scale and the best filter's.
pub fn render_text(r: &TradeoffReport) -> String {
    use std::fmt::Write;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "ycoo-robust RMS against its bandwidth multiplier: {} run(s) per point, seed {}, errors \
         scored from t = {} s, {:.1} s on {} threads.",
        r.runs, r.seed, r.settle_s, r.elapsed_s, r.threads
    );
    for c in &r.cells {
        let _ = writeln!(
            o,
            "\n== {} Hz, noise {} (sigma {:.2e} m), {} ==",
            c.rate_hz, c.noise, c.noise_sigma_m, c.scenario
        );
        let _ = writeln!(
            o,
            "{:<12} {:>8} {:>10} {:>10} {:>10} {:>5}",
            "design", "scale", "pos m", "psi deg", "V m/s", "div"
        );
        let b = c.best_filter;
        let _ = writeln!(
            o,
            "{:<12} {:>8} {:>10.4} {:>10.3} {:>10.4} {:>5}",
            "best filter", "-", b.pos_m, b.psi_deg, b.v_mps, "-"
        );
        for curve in &c.curves {
            for p in &curve.points {
                let _ = writeln!(
                    o,
                    "{:<12} {:>8.3} {:>10.4} {:>10.3} {:>10.4} {:>5}",
                    curve.design,
                    p.bandwidth_scale,
                    p.rms.pos_m,
                    p.rms.psi_deg,
                    p.rms.v_mps,
                    p.diverged_runs
                );
            }
        }
    }
    o
}

const DESIGN_COLORS: [RGBColor; 2] = [RGBColor(30, 90, 200), RGBColor(200, 30, 30)];

fn state_of(r: &CellRms, state: usize) -> f64 {
    match state {
        0 => r.pos_m,
        1 => r.psi_deg,
        _ => r.v_mps,
    }
}

/// The figure: one row per cell, columns position / psi / V RMS against the bandwidth multiplier
/// (both axes logarithmic), one curve per design, a filled circle at each design's own choice
/// (scale 1), the best filter's RMS as a dashed horizontal line. Points of diverged runs and
/// points above 30x the best filter are left out. A failure leaves no file.
pub fn tradeoff_figure(r: &TradeoffReport, path: &Path) -> Result<(), FigureError> {
    crate::figure::write_png(path, |temp| draw(r, temp))
}

/// An axis label with two or three significant digits.
fn significant(y: f64) -> String {
    let digits = if y >= 10.0 {
        0
    } else if y >= 1.0 {
        1
    } else {
        (1.0 - y.log10().floor()).clamp(1.0, 6.0) as usize
    };
    format!("{y:.digits$}")
}

/// The titles of a cell's three panels, by state.
const PANEL_NAMES: [&str; 3] = ["position RMS (m)", "psi RMS (deg)", "V RMS (m/s)"];

/// Draws [`tradeoff_figure`]'s figure into `path`: the title, then a row of three panels per
/// cell.
fn draw(r: &TradeoffReport, path: &Path) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let rows = r.cells.len().max(1);
    let root = BitMapBackend::new(path, (1500, 420 * rows as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let root = root
        .titled(
            "ycoo-robust: RMS against bandwidth multiplier (1 = the design's choice)",
            ("sans-serif", 24),
        )
        .map_err(|e| err(&e))?;
    let panels = root.split_evenly((rows, 3));
    let x_range = r
        .scales
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &s| {
            (a.min(s), b.max(s))
        });
    if !(x_range.0.is_finite() && x_range.1 > x_range.0) {
        return Err("the grid needs at least two scales".into());
    }
    for (ci, c) in r.cells.iter().enumerate() {
        for (state, name) in PANEL_NAMES.iter().enumerate() {
            draw_panel(&panels[ci * 3 + state], c, state, name, x_range)?;
        }
    }
    root.present().map_err(|e| err(&e))
}

/// The points of each design's curve for `state` of cell `c` (by design index): those of runs
/// that did not diverge, positive and at most 30x the best filter's `best`.
fn design_curves(c: &TradeoffCell, state: usize, best: f64) -> Vec<(usize, Vec<(f64, f64)>)> {
    let cap = if best.is_finite() && best > 0.0 {
        30.0 * best
    } else {
        f64::INFINITY
    };
    c.curves
        .iter()
        .enumerate()
        .map(|(di, curve)| {
            let pts = curve
                .points
                .iter()
                .filter(|p| p.diverged_runs == 0)
                .map(|p| (p.bandwidth_scale, state_of(&p.rms, state)))
                .filter(|&(_, y)| y.is_finite() && y > 0.0 && y <= cap)
                .collect();
            (di, pts)
        })
        .collect()
}

/// The y range of a panel: every point of `curves` and the best filter's `best`, with a margin
/// (0.1..1 if there is nothing to show).
fn y_range(curves: &[(usize, Vec<(f64, f64)>)], best: f64) -> (f64, f64) {
    let mut ys: Vec<f64> = curves
        .iter()
        .flat_map(|(_, p)| p.iter().map(|&(_, y)| y))
        .collect();
    if best.is_finite() && best > 0.0 {
        ys.push(best);
    }
    let (mut y_lo, mut y_hi) = ys
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &y| {
            (a.min(y), b.max(y))
        });
    if !(y_lo.is_finite() && y_hi.is_finite()) {
        (y_lo, y_hi) = (0.1, 1.0);
    }
    (y_lo / 1.15, y_hi * 1.15)
}

/// One panel of the figure: the RMS of `state` (titled `name`) of cell `c` per design against
/// the bandwidth multiplier over `x_lo..x_hi`, the designs' own choices marked, the best filter
/// dashed.
fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    c: &TradeoffCell,
    state: usize,
    name: &str,
    (x_lo, x_hi): (f64, f64),
) -> Result<(), String> {
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let best = state_of(&c.best_filter, state);
    let curves = design_curves(c, state, best);
    let (y_lo, y_hi) = y_range(&curves, best);
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!("{} Hz, {}, {}: {}", c.rate_hz, c.noise, c.scenario, name),
            ("sans-serif", 15),
        )
        .margin(10)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d((x_lo..x_hi).log_scale(), (y_lo..y_hi).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("bandwidth multiplier")
        .max_light_lines(1)
        .x_label_formatter(&|x| format!("{x:.2}"))
        .y_label_formatter(&|y| significant(*y))
        .label_style(("sans-serif", 12))
        .draw()
        .map_err(|e| err(&e))?;
    for (di, pts) in &curves {
        let color = DESIGN_COLORS[di % DESIGN_COLORS.len()];
        let label = c.curves[*di].design;
        chart
            .draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(label)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
        chart
            .draw_series(pts.iter().map(|&p| Circle::new(p, 2, color.filled())))
            .map_err(|e| err(&e))?;
        chart
            .draw_series(
                pts.iter()
                    .filter(|(s, _)| (*s - 1.0).abs() < 1e-12)
                    .map(|&p| Circle::new(p, 7, color.filled())),
            )
            .map_err(|e| err(&e))?;
    }
    if best.is_finite() && best > 0.0 {
        let black = BLACK;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x_lo, best), (x_hi, best)],
                8,
                5,
                black.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label("best filter (ekf, imm)")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], black.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> TradeoffConfig {
        TradeoffConfig {
            cells: vec![TradeoffCellSpec {
                rate_hz: 20.0,
                noise: NoiseSpec::Sigma { sigma_m: 0.1 },
                scenario: "lane_change".into(),
            }],
            scales: vec![0.5, 1.0, 2.0],
            runs: 1,
            seed: 1,
            settle_s: 1.0,
            max_duration_s: Some(3.0),
        }
    }

    #[test]
    fn the_default_grid_spans_a_quarter_to_four_and_contains_one() {
        let s = default_scales();
        assert_eq!(s.len(), 13);
        assert!((s[0] - 0.25).abs() < 1e-12 && (s[12] - 4.0).abs() < 1e-12);
        assert_eq!(s[6], 1.0);
        assert!(s.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn every_design_has_a_point_per_scale_and_the_figure_is_written() -> anyhow::Result<()> {
        let r = run_tradeoff(&small(), &|| {})?;
        assert_eq!(r.cells.len(), 1);
        let c = &r.cells[0];
        assert!(c.best_filter.pos_m.is_finite() && c.best_filter.pos_m > 0.0);
        let designs: Vec<&str> = c.curves.iter().map(|k| k.design).collect();
        assert_eq!(designs, ["continuous", "discrete"]);
        for curve in &c.curves {
            let scales: Vec<f64> = curve.points.iter().map(|p| p.bandwidth_scale).collect();
            assert_eq!(scales, [0.5, 1.0, 2.0]);
        }
        let dir = tempfile::tempdir()?;
        let png = dir.path().join("t.png");
        tradeoff_figure(&r, &png)?;
        assert_eq!(&std::fs::read(&png)?[1..4], b"PNG");
        Ok(())
    }

    #[test]
    fn a_bad_grid_is_refused() {
        let mut c = small();
        c.scales = vec![0.0, 1.0];
        assert!(run_tradeoff(&c, &|| {}).is_err());
        c.scales = vec![1.0];
        c.runs = 0;
        assert!(run_tradeoff(&c, &|| {}).is_err());
    }
}
