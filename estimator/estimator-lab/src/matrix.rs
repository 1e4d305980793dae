//! The evaluation matrix (`estimator matrix`): every estimator of the registry on every
//! (radar rate, noise, scenario), a few Monte Carlo runs per cell, RMS of position, heading and
//! speed, diverged runs, and the time the estimator takes per radar sample.
//!
//! Method (the same for every cell):
//! * truth at the scenario step (1e-4 s, [`Scenario::paper_truth`]), computed once per scenario;
//! * radar samples every `stride = round(1e4 / rate_hz)` truth rows from t = 0, with the noise of
//!   [`vehicle::radar_csv::radar_rows_from_truth`] (one draw per instant, dropouts included, seed
//!   [`seed_for_run`]`(seed, scenario_index, run)`), the rows that `--export-csv` writes, so a
//!   peer (FilterPy) sees exactly the same data;
//! * the estimator's configuration gets the nominal radar period and the true per-sample sigma;
//! * **initial state** ([`InitMode`]): the paper's algorithms (`ycoo`, `luenberger`) cannot
//!   acquire, so they start from the true initial state (the paper's setting); the filters and
//!   `ycoo-robust` go through [`SampleIntake`] with [`InitPolicy::FromMeasurements`] (a line fit of the
//!   first [`DEFAULT_ACQUISITION_SPAN_S`] of samples: position, heading and speed from the data
//!   only). [`InitMode::TrueForAll`] / [`InitMode::FitForAll`] put everyone on one footing;
//! * errors at the radar instants with `t >= settle_s` (1 s by default, so that acquisition is
//!   not scored): position = Euclidean distance, psi wrapped to [-180, 180) deg, V;
//! * a run is **diverged** if an estimate is flagged `DIVERGED`, is not finite, or is more than
//!   [`DIVERGED_POSITION_M`] from the truth at a scored instant; its RMS is left out (the cell's
//!   RMS is the mean over the runs that did not diverge, NaN if none);
//! * time per radar sample: `std::time::Instant` around `SampleIntake::on_sample` only, summed over
//!   every sample of every run of the cell, divided by the number of samples stepped (a diverged
//!   run stops at its divergence). Cells run in
//!   parallel (rayon), so this is a reported number, never asserted, and depends on the load.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;
use vehicle::noise::{seed_for_run, NoiseSpec, RadarNoise};
use vehicle::radar_csv::{radar_rows_from_truth, RadarCsvWriter, RadarRow};
use vehicle::scenario::{Scenario, Truth, PAPER_DT_TRUTH_S};
use vehicle::StateError;

use crate::metrics;
use crate::{LabError, PerState};
use estimator_core::estimate::RadarHints;
use estimator_core::estimate::{Algo, EstimateStatus, Position};
use estimator_core::intake::{InitPolicy, SampleIntake, DEFAULT_ACQUISITION_SPAN_S};
use estimator_core::registry::{self, BuildError, EstimatorConfig};
use estimator_core::ycoo_robust::RobustDesign;

/// Position error beyond which a run counts as diverged.
pub const DIVERGED_POSITION_M: f64 = 20.0;
/// The matrix's radar rates.
pub const RATES_HZ: [f64; 4] = [10.0, 20.0, 100.0, 1000.0];
/// The matrix's scenarios: the paper's five, then the extra four.
pub const SCENARIOS: [&str; 9] = [
    "straight_line",
    "lane_change",
    "double_lane_change",
    "cross_traffic",
    "left_turn",
    "full_loop",
    "speed_sweep",
    "dropouts",
    "dynamic_lane_change",
];

/// The matrix's noise levels: the paper preset and per-sample sigmas of 0.05, 0.1, 0.3 m.
pub fn default_noises() -> Vec<NoiseSpec> {
    vec![
        NoiseSpec::paper(),
        NoiseSpec::Sigma { sigma_m: 0.05 },
        NoiseSpec::Sigma { sigma_m: 0.1 },
        NoiseSpec::Sigma { sigma_m: 0.3 },
    ]
}

/// How each estimator gets its initial state (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[serde(rename_all = "snake_case")]
pub enum InitMode {
    /// Paper algorithms from the truth, filters and ycoo-robust from a line fit.
    #[default]
    ByAlgorithm,
    /// Every estimator from the true initial state.
    #[cfg_attr(feature = "clap", value(name = "true"))]
    TrueForAll,
    /// Every estimator from a line fit of its first measurements.
    #[cfg_attr(feature = "clap", value(name = "fit"))]
    FitForAll,
}

impl InitMode {
    /// Whether `algo` starts from the true initial state.
    pub fn starts_from_truth(self, algo: Algo) -> bool {
        match self {
            InitMode::TrueForAll => true,
            InitMode::FitForAll => false,
            InitMode::ByAlgorithm => !algo.acquires(),
        }
    }
}

impl std::str::FromStr for InitMode {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "by-algorithm" => Ok(InitMode::ByAlgorithm),
            "true" => Ok(InitMode::TrueForAll),
            "fit" => Ok(InitMode::FitForAll),
            other => Err(format!(
                "unknown init mode '{other}' (by-algorithm, true, fit)"
            )),
        }
    }
}

/// What to run.
#[derive(Debug, Clone)]
pub struct MatrixConfig {
    /// Radar rates, Hz.
    pub rates_hz: Vec<f64>,
    /// Radar noises.
    pub noises: Vec<NoiseSpec>,
    /// Scenarios.
    pub scenarios: Vec<Scenario>,
    /// Algorithms.
    pub algos: Vec<Algo>,
    /// Monte Carlo runs per cell.
    pub runs: usize,
    /// Base seed (each run's seed is derived from it).
    pub seed: u64,
    /// How each estimator starts.
    pub init: InitMode,
    /// Errors before this time are not scored.
    pub settle_s: f64,
    /// Scenarios longer than this are cut (None: full length).
    pub max_duration_s: Option<f64>,
    /// The Youla design of `ycoo-robust` ([`RobustDesign`]).
    pub robust_design: RobustDesign,
    /// `ycoo-robust`'s bandwidth multiplier (1 = its own choice; the trade-off study varies it).
    pub robust_bandwidth_scale: f64,
}

impl MatrixConfig {
    /// The full matrix: 4 rates x 4 noises x 9 scenarios x every algorithm, `runs` runs.
    pub fn full(runs: usize) -> Result<Self, LabError> {
        Ok(Self {
            rates_hz: RATES_HZ.to_vec(),
            noises: default_noises(),
            scenarios: builtin_scenarios(&SCENARIOS)?,
            algos: Algo::ALL.to_vec(),
            runs,
            seed: 1,
            init: InitMode::default(),
            settle_s: 1.0,
            max_duration_s: None,
            robust_design: RobustDesign::default(),
            robust_bandwidth_scale: 1.0,
        })
    }

    /// A CI-sized subset: 10 and 100 Hz, paper noise and sigma 0.1 m, three scenarios (a paper
    /// manoeuvre, the 360 deg loop, the dropouts), one run each, scenarios cut to 6 s.
    pub fn quick() -> Result<Self, LabError> {
        Ok(Self {
            rates_hz: vec![10.0, 100.0],
            noises: vec![NoiseSpec::paper(), NoiseSpec::Sigma { sigma_m: 0.1 }],
            scenarios: builtin_scenarios(&["lane_change", "full_loop", "dropouts"])?,
            algos: Algo::ALL.to_vec(),
            runs: 1,
            seed: 1,
            init: InitMode::default(),
            settle_s: 1.0,
            max_duration_s: Some(6.0),
            robust_design: RobustDesign::default(),
            robust_bandwidth_scale: 1.0,
        })
    }
}

/// Built-in scenarios by name.
pub fn builtin_scenarios(names: &[&str]) -> Result<Vec<Scenario>, LabError> {
    names
        .iter()
        .map(|n| Scenario::builtin(n).map_err(|e| LabError::Scenario(e.to_string())))
        .collect()
}

/// The three RMS numbers of a cell.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CellRms {
    /// Position RMS, m.
    pub pos_m: f64,
    /// Heading RMS, deg.
    pub psi_deg: f64,
    /// Speed RMS, m/s.
    pub v_mps: f64,
}

/// One (rate, noise, scenario, algorithm) cell.
#[derive(Debug, Clone, Serialize)]
pub struct Cell {
    /// Radar rate, Hz.
    pub rate_hz: f64,
    /// The noise, as named in reports.
    pub noise: String,
    /// Its per-sample sigma, m.
    pub noise_sigma_m: f64,
    /// The scenario's name.
    pub scenario: String,
    /// The algorithm's name.
    pub algo: String,
    /// How the estimator started (`true` or `fit`).
    pub init: &'static str,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Runs that diverged (not in the RMS).
    pub diverged_runs: usize,
    /// Mean RMS over the runs that did not diverge.
    pub rms: CellRms,
    /// Step time per radar sample, us.
    pub us_per_sample: f64,
    /// ycoo-robust cells only: its RMS over the best filter's (ekf, imm) of the same
    /// (rate, noise, scenario), per state (inf if it diverged); filled by [`run_matrix`].
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_to_best_filter: Option<CellRms>,
}

/// The whole matrix.
#[derive(Debug, Clone, Serialize)]
pub struct MatrixReport {
    /// Monte Carlo runs per cell.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// How each estimator started.
    pub init: InitMode,
    /// Errors before this time were not scored, s.
    pub settle_s: f64,
    /// Scenarios were cut to this, s (None: full length).
    pub max_duration_s: Option<f64>,
    /// The Youla design the ycoo-robust cells ran with (`continuous` or `discrete`).
    pub robust_design: &'static str,
    /// Their bandwidth multiplier (1 = the design's own choice).
    pub robust_bandwidth_scale: f64,
    /// Worker threads.
    pub threads: usize,
    /// Wall time of the whole matrix, s.
    pub elapsed_s: f64,
    /// Every cell.
    pub cells: Vec<Cell>,
}

/// What one run of one cell produced.
struct RunResult {
    rms: Option<PerState>,
    estimator_ns: u128,
    samples: usize,
}

/// The truth of a scenario (cut to `max_duration_s`) and its radar rows at each stride.
struct Prepared {
    scenario: Scenario,
    truth: Truth,
}

fn prepare(scenario: &Scenario, max_duration_s: Option<f64>) -> Result<Prepared, LabError> {
    let mut scenario = scenario.clone();
    if let Some(d) = max_duration_s {
        if d > 0.0 && d < scenario.duration_s {
            scenario.duration_s = d;
        }
    }
    let truth = scenario
        .paper_truth()
        .map_err(|e| LabError::Scenario(e.to_string()))?;
    if truth.is_empty() {
        return Err(LabError::EmptyTruth(scenario.name.clone()));
    }
    Ok(Prepared { scenario, truth })
}

/// Truth rows per radar sample at `rate_hz`.
pub fn stride_for_rate(rate_hz: f64) -> Result<usize, LabError> {
    let stride = (1.0 / (rate_hz * PAPER_DT_TRUTH_S)).round();
    if !(stride.is_finite() && stride >= 1.0) {
        return Err(LabError::BadStride);
    }
    Ok(stride as usize)
}

/// The radar rows of run `run` of scenario `scenario_index` at `stride` with `noise`.
pub fn radar_rows(
    scenario: &Scenario,
    truth: &Truth,
    scenario_index: usize,
    run: usize,
    stride: usize,
    noise: NoiseSpec,
    base_seed: u64,
) -> Result<Vec<RadarRow>, LabError> {
    let period = PAPER_DT_TRUTH_S * stride as f64;
    let seed = seed_for_run(base_seed, scenario_index as u64, run as u64);
    let mut rng = RadarNoise::new(noise, period, seed)?;
    Ok(radar_rows_from_truth(scenario, truth, stride, &mut rng))
}

fn one_run(
    prepared: &Prepared,
    rows: &[RadarRow],
    stride: usize,
    algo: Algo,
    config: &EstimatorConfig,
    from_truth: bool,
    settle_s: f64,
) -> Result<RunResult, BuildError> {
    let estimator = registry::build(algo, config)?;
    let policy = if from_truth {
        InitPolicy::Given(prepared.truth.states[0])
    } else {
        InitPolicy::FromMeasurements {
            span_s: DEFAULT_ACQUISITION_SPAN_S,
        }
    };
    let mut tracker = SampleIntake::new(estimator, policy);
    let (mut e_pos, mut e_psi, mut e_v) = (Vec::new(), Vec::new(), Vec::new());
    let mut ns: u128 = 0;
    let mut stepped = 0usize;
    let mut diverged = false;
    for (j, row) in rows.iter().enumerate() {
        let truth_row = j * stride;
        let Some(s) = prepared.truth.states.get(truth_row) else {
            break;
        };
        let m = row.position().map(|(x, y)| Position::new(x, y));
        let start = Instant::now();
        let est = tracker.on_sample(row.t_s, m);
        ns += start.elapsed().as_nanos();
        stepped += 1;
        let Ok(est) = est else {
            diverged = true;
            break;
        };
        if !tracker.started() || row.t_s < settle_s {
            continue;
        }
        let e = StateError::between(&est.state, s);
        let pos = e.pos_m;
        if est.status.has(EstimateStatus::DIVERGED)
            || !est.state.is_finite()
            || pos > DIVERGED_POSITION_M
        {
            diverged = true;
            break;
        }
        e_pos.push(pos);
        e_psi.push(e.psi_deg);
        e_v.push(e.v_mps);
    }
    let rms = (!diverged && !e_pos.is_empty()).then(|| PerState {
        pos_m: metrics::rms(&e_pos),
        psi_deg: metrics::rms(&e_psi),
        v_mps: metrics::rms(&e_v),
    });
    Ok(RunResult {
        rms,
        estimator_ns: ns,
        samples: stepped,
    })
}

struct CellKey {
    rate_index: usize,
    noise_index: usize,
    scenario_index: usize,
    algo: Algo,
}

/// Runs the matrix; `progress` is called once per finished cell.
pub fn run_matrix(
    cfg: &MatrixConfig,
    progress: &(dyn Fn() + Sync),
) -> Result<MatrixReport, LabError> {
    let started = Instant::now();
    let prepared: Vec<Prepared> = cfg
        .scenarios
        .par_iter()
        .map(|s| prepare(s, cfg.max_duration_s))
        .collect::<Result<_, _>>()?;
    let strides: Vec<usize> = cfg
        .rates_hz
        .iter()
        .map(|&r| stride_for_rate(r))
        .collect::<Result<_, _>>()?;
    let mut keys = Vec::new();
    for rate_index in 0..cfg.rates_hz.len() {
        for noise_index in 0..cfg.noises.len() {
            for scenario_index in 0..cfg.scenarios.len() {
                for &algo in &cfg.algos {
                    keys.push(CellKey {
                        rate_index,
                        noise_index,
                        scenario_index,
                        algo,
                    });
                }
            }
        }
    }
    let mut cells: Vec<Cell> = keys
        .par_iter()
        .map(|k| {
            let cell = run_cell(cfg, &prepared, &strides, k);
            progress();
            cell
        })
        .collect::<Result<_, _>>()?;
    fill_ratios(&mut cells);
    Ok(MatrixReport {
        runs: cfg.runs,
        seed: cfg.seed,
        init: cfg.init,
        settle_s: cfg.settle_s,
        max_duration_s: cfg.max_duration_s,
        robust_design: cfg.robust_design.name(),
        robust_bandwidth_scale: cfg.robust_bandwidth_scale,
        threads: rayon::current_num_threads(),
        elapsed_s: started.elapsed().as_secs_f64(),
        cells,
    })
}

fn run_cell(
    cfg: &MatrixConfig,
    prepared: &[Prepared],
    strides: &[usize],
    k: &CellKey,
) -> Result<Cell, LabError> {
    let p = &prepared[k.scenario_index];
    let stride = strides[k.rate_index];
    let noise = cfg.noises[k.noise_index];
    let period = PAPER_DT_TRUTH_S * stride as f64;
    let sigma = noise.per_sample_sigma_m(period)?;
    let from_truth = cfg.init.starts_from_truth(k.algo);
    let config = EstimatorConfig {
        radar: RadarHints::new(period, sigma),
        model: p.scenario.vehicle,
        robust_design: cfg.robust_design,
        robust_bandwidth_scale: cfg.robust_bandwidth_scale,
        ..EstimatorConfig::default()
    };
    let mut cell = Cell {
        rate_hz: cfg.rates_hz[k.rate_index],
        noise: noise.label(),
        noise_sigma_m: sigma,
        scenario: p.scenario.name.clone(),
        algo: k.algo.name().to_string(),
        init: if from_truth { "true" } else { "fit" },
        runs: cfg.runs,
        diverged_runs: 0,
        rms: CellRms {
            pos_m: f64::NAN,
            psi_deg: f64::NAN,
            v_mps: f64::NAN,
        },
        us_per_sample: f64::NAN,
        ratio_to_best_filter: None,
    };
    let (mut sum, mut ok) = (PerState::default(), 0usize);
    let (mut ns, mut samples) = (0u128, 0usize);
    for run in 0..cfg.runs {
        let rows = radar_rows(
            &p.scenario,
            &p.truth,
            k.scenario_index,
            run,
            stride,
            noise,
            cfg.seed,
        )?;
        let r = one_run(p, &rows, stride, k.algo, &config, from_truth, cfg.settle_s)?;
        ns += r.estimator_ns;
        samples += r.samples;
        match r.rms {
            Some(rms) => {
                sum.pos_m += rms.pos_m;
                sum.psi_deg += rms.psi_deg;
                sum.v_mps += rms.v_mps;
                ok += 1;
            }
            None => cell.diverged_runs += 1,
        }
    }
    if ok > 0 {
        let n = ok as f64;
        cell.rms = CellRms {
            pos_m: sum.pos_m / n,
            psi_deg: sum.psi_deg / n,
            v_mps: sum.v_mps / n,
        };
    }
    if samples > 0 {
        cell.us_per_sample = ns as f64 / samples as f64 / 1e3;
    }
    Ok(cell)
}

/// Writes the radar CSVs of every (rate, noise, scenario, run) of `cfg` into `dir`
/// (`t,x_meas,y_meas,x_true,y_true,v_true,psi_true`) and a `manifest.json` naming them.
/// Returns the number of files.
pub fn export_csv(cfg: &MatrixConfig, dir: &Path) -> Result<usize, ExportError> {
    std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut manifest = Vec::new();
    for (si, scenario) in cfg.scenarios.iter().enumerate() {
        let p = prepare(scenario, cfg.max_duration_s)?;
        for &rate in &cfg.rates_hz {
            let stride = stride_for_rate(rate)?;
            let period = PAPER_DT_TRUTH_S * stride as f64;
            for &noise in &cfg.noises {
                let sigma = noise.per_sample_sigma_m(period).map_err(LabError::from)?;
                for run in 0..cfg.runs {
                    let rows = radar_rows(&p.scenario, &p.truth, si, run, stride, noise, cfg.seed)?;
                    let file = format!(
                        "{}_{}hz_{}_run{}.csv",
                        p.scenario.name,
                        rate,
                        noise.label().replace('=', ""),
                        run
                    );
                    let path = dir.join(&file);
                    let mut w = RadarCsvWriter::create_with_extra_columns(
                        &path,
                        &["x_true", "y_true", "v_true", "psi_true"],
                    )?;
                    for (j, row) in rows.iter().enumerate() {
                        let s = p.truth.states[j * stride];
                        w.write_row_with(row, &[s.x_m, s.y_m, s.v_mps, s.psi_rad])?;
                    }
                    w.flush()?;
                    manifest.push(ManifestEntry {
                        file,
                        rate_hz: rate,
                        noise: noise.label(),
                        noise_sigma_m: sigma,
                        scenario: p.scenario.name.clone(),
                        run,
                    });
                }
            }
        }
    }
    let n = manifest.len();
    let text = serde_json::to_string_pretty(&Manifest {
        settle_s: cfg.settle_s,
        files: manifest,
    })
    .map_err(|e| ExportError::Json(e.to_string()))?;
    let path = dir.join("manifest.json");
    std::fs::write(&path, text).map_err(|source| ExportError::Io { path, source })?;
    Ok(n)
}

#[derive(Serialize)]
struct Manifest {
    settle_s: f64,
    files: Vec<ManifestEntry>,
}

#[derive(Serialize)]
struct ManifestEntry {
    file: String,
    rate_hz: f64,
    noise: String,
    noise_sigma_m: f64,
    scenario: String,
    run: usize,
}

/// Why an export failed.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// A run could not be set up.
    #[error(transparent)]
    Lab(#[from] LabError),
    /// Writing a measurement CSV failed.
    #[error(transparent)]
    Csv(#[from] vehicle::radar_csv::RadarCsvError),
    /// Writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The manifest could not be encoded.
    #[error("manifest: {0}")]
    Json(String),
}

fn fmt_num(x: f64, digits: usize) -> String {
    if x.is_nan() {
        "-".into()
    } else if x != 0.0 && (x.abs() < 10f64.powi(-(digits as i32)) || x.abs() >= 1e4) {
        format!("{x:.1e}")
    } else {
        format!("{x:.digits$}")
    }
}

/// The text report: one block per (rate, noise), one row per scenario, per estimator
/// `pos m / psi deg / V m/s` (`*` marks the best position RMS of the row, `DIV k/n` diverged
/// runs), then per estimator the cells it won, the cells it diverged in, its median time per
/// sample, and where ycoo-robust is within 1.5x of the best filter.
pub fn render_text(r: &MatrixReport) -> String {
    let mut o = String::new();
    write_heading(&mut o, r);
    let algos = algos_in_order(r);
    for cells in blocks_in_order(r) {
        write_block(&mut o, &cells, &algos);
    }
    write_estimator_summary(&mut o, r, &algos);
    write_robust_ratios(&mut o, r);
    o
}

/// The report's first lines: how the matrix was run, and how to read a cell.
fn write_heading(o: &mut String, r: &MatrixReport) {
    use std::fmt::Write;
    let _ = writeln!(
        o,
        "Evaluation matrix: {} run(s) per cell, seed {}, init {:?}, ycoo-robust design {}{}, \
         errors scored from t = {} s{}, {:.1} s on {} threads.",
        r.runs,
        r.seed,
        r.init,
        r.robust_design,
        if r.robust_bandwidth_scale == 1.0 {
            String::new()
        } else {
            format!(" (bandwidth x{})", r.robust_bandwidth_scale)
        },
        r.settle_s,
        r.max_duration_s
            .map(|d| format!(", scenarios cut to {d} s"))
            .unwrap_or_default(),
        r.elapsed_s,
        r.threads
    );
    let _ = writeln!(
        o,
        "Each cell: RMS position [m] / psi [deg] / V [m/s]; * = best position RMS of the row; \
         DIV k/n = k of n runs diverged."
    );
}

/// The estimators of the report, in the order their first cell appears.
fn algos_in_order(r: &MatrixReport) -> Vec<String> {
    let mut algos: Vec<String> = Vec::new();
    for c in &r.cells {
        if !algos.contains(&c.algo) {
            algos.push(c.algo.clone());
        }
    }
    algos
}

/// The cells of each (rate, noise), the blocks in the order their first cell appears.
fn blocks_in_order(r: &MatrixReport) -> Vec<Vec<&Cell>> {
    let mut blocks: BTreeMap<(u64, String), Vec<&Cell>> = BTreeMap::new();
    let mut order: Vec<(u64, String)> = Vec::new();
    for c in &r.cells {
        let key = (c.rate_hz.to_bits(), c.noise.clone());
        if !blocks.contains_key(&key) {
            order.push(key.clone());
        }
        blocks.entry(key).or_default().push(c);
    }
    order.iter().filter_map(|key| blocks.remove(key)).collect()
}

/// Width of an estimator's column in a block.
const CELL_WIDTH: usize = 24;

/// One (rate, noise) block of `cells`: its title, a column per estimator of `algos`, a row per
/// scenario in the order its first cell appears.
fn write_block(o: &mut String, cells: &[&Cell], algos: &[String]) {
    use std::fmt::Write;
    let width = CELL_WIDTH;
    let first = cells[0];
    let _ = writeln!(
        o,
        "\n== {} Hz, noise {} (sigma {:.2e} m) ==",
        first.rate_hz, first.noise, first.noise_sigma_m
    );
    let _ = write!(o, "{:<20}", "scenario");
    for a in algos {
        let _ = write!(o, " {a:>width$}");
    }
    let _ = writeln!(o);
    let mut scenarios: Vec<&str> = Vec::new();
    for c in cells {
        if !scenarios.contains(&c.scenario.as_str()) {
            scenarios.push(&c.scenario);
        }
    }
    for s in scenarios {
        let row: Vec<&Cell> = cells.iter().copied().filter(|c| c.scenario == s).collect();
        let best_pos_m = row
            .iter()
            .filter(|c| c.diverged_runs == 0)
            .map(|c| c.rms.pos_m)
            .filter(|x| x.is_finite())
            .fold(f64::INFINITY, f64::min);
        let _ = write!(o, "{s:<20}");
        for a in algos {
            let text = row
                .iter()
                .find(|c| &c.algo == a)
                .map_or_else(String::new, |c| cell_text(c, best_pos_m));
            let _ = write!(o, " {text:>width$}");
        }
        let _ = writeln!(o);
    }
}

/// One cell of a block: `DIV k/n` if every run diverged, else its RMS, `*` first if it is the
/// row's best position RMS `best_pos_m`, ` Dk` after if k runs diverged.
fn cell_text(c: &Cell, best_pos_m: f64) -> String {
    if c.diverged_runs == c.runs {
        return format!("DIV {}/{}", c.diverged_runs, c.runs);
    }
    let mark = if c.rms.pos_m == best_pos_m && c.diverged_runs == 0 {
        "*"
    } else {
        ""
    };
    let div = if c.diverged_runs > 0 {
        format!(" D{}", c.diverged_runs)
    } else {
        String::new()
    };
    format!(
        "{mark}{}/{}/{}{div}",
        fmt_num(c.rms.pos_m, 3),
        fmt_num(c.rms.psi_deg, 2),
        fmt_num(c.rms.v_mps, 2)
    )
}

/// Per estimator of `algos`: its cells, the cells it won and diverged in, its median time per
/// sample.
fn write_estimator_summary(o: &mut String, r: &MatrixReport, algos: &[String]) {
    use std::fmt::Write;
    let _ = writeln!(o, "\n== Summary per estimator ==");
    let _ = writeln!(
        o,
        "{:<12} {:>6} {:>10} {:>10} {:>14}",
        "algo", "cells", "best pos", "diverged", "us/sample(med)"
    );
    for a in algos {
        let mine: Vec<&Cell> = r.cells.iter().filter(|c| &c.algo == a).collect();
        let wins = mine.iter().filter(|c| is_best(r, c)).count();
        let div = mine.iter().filter(|c| c.diverged_runs > 0).count();
        let mut us: Vec<f64> = mine
            .iter()
            .map(|c| c.us_per_sample)
            .filter(|x| x.is_finite())
            .collect();
        us.sort_by(f64::total_cmp);
        let med = us.get(us.len() / 2).copied().unwrap_or(f64::NAN);
        let _ = writeln!(
            o,
            "{a:<12} {:>6} {wins:>10} {div:>10} {:>14}",
            mine.len(),
            fmt_num(med, 2)
        );
    }
}

/// Where ycoo-robust stands against the best filter: how many cells are within 1.5x and 1.2x
/// per state, then the ratios of every cell (nothing without such cells).
fn write_robust_ratios(o: &mut String, r: &MatrixReport) {
    use std::fmt::Write;
    let within = robust_vs_filters(r);
    if within.is_empty() {
        return;
    }
    let counts = ratio_counts(&within);
    let _ = writeln!(
        o,
        "\nycoo-robust RMS / best filter (ekf, imm) RMS, {} cells:",
        within.len()
    );
    for (name, c) in ["position", "psi", "V"].iter().zip(counts) {
        let _ = writeln!(
            o,
            "  {name:<9} within 1.5x: {:>4}   within 1.2x: {:>4}",
            c[0], c[1]
        );
    }
    let _ = writeln!(
        o,
        "Per cell (pos / psi / V ratio; ! marks a state above 1.5x):"
    );
    for w in &within {
        let mark = |x: f64| if x <= 1.5 { " " } else { "!" };
        let _ = writeln!(
            o,
            "  {:>6} Hz {:<12} {:<20} {:>8}{} {:>8}{} {:>8}{}",
            w.rate_hz,
            w.noise,
            w.scenario,
            fmt_num(w.ratio.pos_m, 2),
            mark(w.ratio.pos_m),
            fmt_num(w.ratio.psi_deg, 2),
            mark(w.ratio.psi_deg),
            fmt_num(w.ratio.v_mps, 2),
            mark(w.ratio.v_mps),
        );
    }
}

fn is_best(r: &MatrixReport, c: &Cell) -> bool {
    if c.diverged_runs > 0 || !c.rms.pos_m.is_finite() {
        return false;
    }
    r.cells
        .iter()
        .filter(|o| o.rate_hz == c.rate_hz && o.noise == c.noise && o.scenario == c.scenario)
        .filter(|o| o.diverged_runs == 0 && o.rms.pos_m.is_finite())
        .all(|o| o.rms.pos_m >= c.rms.pos_m)
}

/// Bounds the summary counts ycoo-robust against.
pub const RATIO_BOUNDS: [f64; 2] = [1.5, 1.2];

/// ycoo-robust against the best filter of one (rate, noise, scenario).
#[derive(Debug, Clone, Serialize)]
pub struct RobustVsFilter {
    /// Radar rate, Hz.
    pub rate_hz: f64,
    /// The noise, as named in reports.
    pub noise: String,
    /// The scenario's name.
    pub scenario: String,
    /// ycoo-robust RMS / best filter RMS per state (inf if ycoo-robust diverged).
    pub ratio: CellRms,
}

impl RobustVsFilter {
    /// Whether every state is within `bound`.
    pub fn within(&self, bound: f64) -> bool {
        self.ratio.pos_m <= bound && self.ratio.psi_deg <= bound && self.ratio.v_mps <= bound
    }
}

/// The best (smallest) RMS of the filters (ekf, imm) that did not diverge, per state, among
/// `cells` of one (rate, noise, scenario).
pub fn best_filter<'a>(cells: impl Iterator<Item = &'a Cell>) -> CellRms {
    let mut best = CellRms {
        pos_m: f64::INFINITY,
        psi_deg: f64::INFINITY,
        v_mps: f64::INFINITY,
    };
    for o in cells
        .filter(|o| o.algo == Algo::Ekf.name() || o.algo == Algo::Imm.name())
        .filter(|o| o.diverged_runs == 0)
    {
        if o.rms.pos_m.is_finite() {
            best.pos_m = best.pos_m.min(o.rms.pos_m);
        }
        if o.rms.psi_deg.is_finite() {
            best.psi_deg = best.psi_deg.min(o.rms.psi_deg);
        }
        if o.rms.v_mps.is_finite() {
            best.v_mps = best.v_mps.min(o.rms.v_mps);
        }
    }
    best
}

fn ratio_of(c: &Cell, best: &CellRms) -> Option<CellRms> {
    if !best.pos_m.is_finite() {
        return None;
    }
    let r = |mine: f64, b: f64| {
        if c.diverged_runs > 0 || !mine.is_finite() {
            f64::INFINITY
        } else if b > 0.0 {
            mine / b
        } else if mine == 0.0 {
            1.0
        } else {
            f64::INFINITY
        }
    };
    Some(CellRms {
        pos_m: r(c.rms.pos_m, best.pos_m),
        psi_deg: r(c.rms.psi_deg, best.psi_deg),
        v_mps: r(c.rms.v_mps, best.v_mps),
    })
}

/// Fills [`Cell::ratio_to_best_filter`] of every ycoo-robust cell.
fn fill_ratios(cells: &mut [Cell]) {
    let ratios: Vec<Option<CellRms>> = cells
        .iter()
        .map(|c| {
            if c.algo != Algo::YcooRobust.name() {
                return None;
            }
            let best = best_filter(cells.iter().filter(|o| {
                o.rate_hz == c.rate_hz && o.noise == c.noise && o.scenario == c.scenario
            }));
            ratio_of(c, &best)
        })
        .collect();
    for (c, r) in cells.iter_mut().zip(ratios) {
        c.ratio_to_best_filter = r;
    }
}

/// For every cell where ycoo-robust and at least one filter ran: the RMS ratios per state.
pub fn robust_vs_filters(r: &MatrixReport) -> Vec<RobustVsFilter> {
    r.cells
        .iter()
        .filter(|c| c.algo == Algo::YcooRobust.name())
        .filter_map(|c| {
            let best = best_filter(r.cells.iter().filter(|o| {
                o.rate_hz == c.rate_hz && o.noise == c.noise && o.scenario == c.scenario
            }));
            ratio_of(c, &best).map(|ratio| RobustVsFilter {
                rate_hz: c.rate_hz,
                noise: c.noise.clone(),
                scenario: c.scenario.clone(),
                ratio,
            })
        })
        .collect()
}

/// Per state (position, psi, V) and bound of [`RATIO_BOUNDS`]: how many of `within` are inside.
pub fn ratio_counts(within: &[RobustVsFilter]) -> [[usize; 2]; 3] {
    let mut out = [[0; 2]; 3];
    for w in within {
        let r = [w.ratio.pos_m, w.ratio.psi_deg, w.ratio.v_mps];
        for (state, &x) in r.iter().enumerate() {
            for (b, &bound) in RATIO_BOUNDS.iter().enumerate() {
                if x <= bound {
                    out[state][b] += 1;
                }
            }
        }
    }
    out
}
