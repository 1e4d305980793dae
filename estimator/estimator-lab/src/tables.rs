//! The paper's experiments (section 4): Monte Carlo runs of the YCOO and the Luenberger observer
//! on the five scenarios (Tables V, VI, VIII), the t-tests (Table VII) and the wheelbase
//! robustness runs (Table IX), computed in parallel on every core, plus a plain-text rendering with
//! the paper's printed value beside each of ours. Where the time goes: docs/lab-profile.md.

use std::collections::BTreeMap;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;
use vehicle::noise::{seed_for_run, NoiseSpec};
use vehicle::scenario::{Scenario, Truth};

use crate::bump::{self, BumpReport};
use crate::metrics::{self, welch_t_test, welch_t_test_from_stats};
use crate::overlap::{overlap_tables, OverlapRow};
use crate::paper_values as paper;
use crate::run::{input_oracle, run_one_with, MeanFreqMetric};
use crate::{run_one, LabError, PerState, RunOutcome, RunSetup};
use estimator_core::blend::BlendKind;
use estimator_core::estimate::{Algo, StateEstimate};
use estimator_core::luenberger::LuenbergerInputs;
use estimator_core::registry::EstimatorConfig;

/// The two estimators the paper compares, in table order.
pub const PAPER_ALGOS: [Algo; 2] = [Algo::Ycoo, Algo::Luenberger];

/// Wheelbase scales of Table IX.
pub const ROBUSTNESS_SCALES: [f64; 3] = [0.8, 1.0, 1.2];

/// What to run.
#[derive(Clone)]
pub struct TablesConfig {
    /// Monte Carlo runs per scenario.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// The radar's noise.
    pub noise: NoiseSpec,
    /// What the Luenberger observer is told of the inputs.
    pub luenberger_inputs: LuenbergerInputs,
    /// The YCOO's blend.
    pub blend: BlendKind,
    /// How the estimators are built.
    pub estimator: EstimatorConfig,
    /// Scenarios.
    pub scenarios: Vec<Scenario>,
    /// Keep the estimates of run 0 of every scenario (for figures).
    pub keep_traces: bool,
    /// Truth step (and radar period) in seconds: the paper's 1e-4.
    pub dt_truth_s: f64,
}

/// Statistics of one estimator on one scenario over all runs.
#[derive(Debug, Clone, Serialize)]
pub struct AlgoSummary {
    /// Mean over runs of the per-run RMS (Table V).
    pub rms: PerState,
    /// Mean over runs of the per-run standard deviation of the error (Table VI).
    pub std: PerState,
    /// Mean over runs of the error's mean frequency at the radar rate (Table VIII).
    pub mean_freq_hz: PerState,
    /// The same scaled by 1 kHz / radar rate: what MATLAB reports when fs = 1 kHz is passed for
    /// (here 10 kHz) data, which is what the paper's Table VIII matches (docs/errata.md).
    pub mean_freq_hz_if_1khz_passed: PerState,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Runs that diverged.
    pub diverged_runs: usize,
    /// Per-run RMS values (for the t-test on samples).
    pub rms_per_run: Vec<PerState>,
}

/// p-values of the YCOO-vs-Luenberger comparison for one scenario.
#[derive(Debug, Clone, Serialize)]
pub struct PValues {
    /// Welch t-test on the per-run RMS values.
    pub welch_on_runs: PerState,
    /// The paper's way: Welch t-test from the mean RMS, the mean error STD and n.
    pub paper_way: PerState,
}

/// One row of Table IX.
#[derive(Debug, Clone, Serialize)]
pub struct RobustnessCell {
    /// RMS errors against the scaled truth.
    pub rms: PerState,
    /// Whether the run diverged.
    pub diverged: bool,
    /// Errors against the scaled truth at every radar instant: `(t_s, psi_deg, v_mps)` (figures;
    /// not serialised).
    #[serde(skip)]
    pub errors: Vec<(f64, f64, f64)>,
}

/// Everything `estimator tables` computes.
#[derive(Debug, Clone, Serialize)]
pub struct TablesReport {
    /// Monte Carlo runs per scenario.
    pub runs: usize,
    /// Base seed.
    pub seed: u64,
    /// The noise, as named in reports.
    pub noise: String,
    /// Its per-sample sigma, m.
    pub noise_sigma_m: f64,
    /// What the Luenberger observer was told of the inputs.
    pub luenberger_inputs: String,
    /// The YCOO's blend.
    pub blend: String,
    /// Internal observer step, s.
    pub dt_s: f64,
    /// Radar rate, Hz.
    pub radar_rate_hz: f64,
    /// Per scenario and algorithm, the statistics (Tables V, VI, VIII).
    pub scenarios: BTreeMap<String, BTreeMap<String, AlgoSummary>>,
    /// Per scenario, the p-values of YCOO against Luenberger.
    pub p_values: BTreeMap<String, PValues>,
    /// Per wheelbase scale and algorithm, Table IX.
    pub robustness: BTreeMap<String, BTreeMap<String, RobustnessCell>>,
    /// The blend's bumps.
    pub bump: Vec<BumpReport>,
    /// Tables II-IV: each observer alone in the overlaps.
    pub overlaps: Vec<OverlapRow>,
    /// Wall time, s.
    pub elapsed_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Estimates of run 0 per scenario and algorithm (not serialised).
    #[serde(skip)]
    pub traces: BTreeMap<(String, String), Vec<StateEstimate>>,
}

fn algo_config(cfg: &TablesConfig) -> EstimatorConfig {
    let mut e = cfg.estimator.clone();
    e.blend = cfg.blend;
    e.luenberger_inputs = cfg.luenberger_inputs;
    e.dt_s = cfg.dt_truth_s.min(e.dt_s);
    e
}

/// Runs every experiment; `tick` is called once per finished run (for a progress bar).
///
/// The four experiments (the Monte Carlo runs of Tables V-VIII, the robustness runs of Table IX,
/// the blend transients and the overlaps of Tables II-IV) are independent, so they run side by
/// side in one rayon pool instead of one after the other: no core waits at the end of one
/// experiment for the last job of it. Every run is seeded by its own indices and every
/// aggregate is summed in a fixed order, so the numbers do not depend on the schedule.
pub fn run_tables(cfg: &TablesConfig, tick: &(dyn Fn() + Sync)) -> Result<TablesReport, LabError> {
    let started = Instant::now();
    let estimator_cfg = algo_config(cfg);
    let ((monte_carlo, robustness), (bump, overlaps)) = rayon::join(
        || {
            rayon::join(
                || run_monte_carlo(cfg, &estimator_cfg, tick),
                || run_robustness(cfg, &estimator_cfg),
            )
        },
        || {
            rayon::join(
                || bump::measure_both(&estimator_cfg),
                || overlap_tables(&estimator_cfg, cfg.noise, cfg.seed, cfg.runs.min(3)),
            )
        },
    );
    let (scenarios, p_values, traces) = monte_carlo?;
    let (robustness, bump, overlaps) = (robustness?, bump?, overlaps?);

    let noise_sigma_m = cfg.noise.per_sample_sigma_m(cfg.dt_truth_s)?;
    Ok(TablesReport {
        runs: cfg.runs,
        seed: cfg.seed,
        noise: cfg.noise.label(),
        noise_sigma_m,
        luenberger_inputs: match cfg.luenberger_inputs {
            LuenbergerInputs::Zero => "zero".into(),
            LuenbergerInputs::Known => "known".into(),
        },
        blend: match cfg.blend {
            BlendKind::Paper => "paper".into(),
            BlendKind::Smooth => "smooth".into(),
        },
        dt_s: estimator_cfg.dt_s,
        radar_rate_hz: 1.0 / cfg.dt_truth_s,
        scenarios,
        p_values,
        robustness,
        bump,
        overlaps,
        elapsed_s: started.elapsed().as_secs_f64(),
        threads: rayon::current_num_threads(),
        traces,
    })
}

/// What the Monte Carlo runs give: the summaries per scenario and algorithm, the p-values per
/// scenario and the traces of run 0.
type MonteCarlo = (
    BTreeMap<String, BTreeMap<String, AlgoSummary>>,
    BTreeMap<String, PValues>,
    BTreeMap<(String, String), Vec<StateEstimate>>,
);

/// Tables V-VIII: `cfg.runs` noisy runs of both estimators on every scenario, on one truth per
/// scenario (integrated once, shared by all its runs) and one input oracle per scenario.
fn run_monte_carlo(
    cfg: &TablesConfig,
    estimator_cfg: &EstimatorConfig,
    tick: &(dyn Fn() + Sync),
) -> Result<MonteCarlo, LabError> {
    let truths: Vec<Truth> = cfg
        .scenarios
        .par_iter()
        .map(|s| s.truth(cfg.dt_truth_s, 1.0))
        .collect::<Result<_, _>>()
        .map_err(|e| LabError::Scenario(e.to_string()))?;
    let needs_oracle = estimator_cfg.luenberger_inputs == LuenbergerInputs::Known
        && estimator_cfg.known_inputs.is_none();
    let configs: Vec<EstimatorConfig> = cfg
        .scenarios
        .iter()
        .map(|scenario| {
            let mut config = estimator_cfg.clone();
            if needs_oracle {
                config.known_inputs = Some(input_oracle(scenario));
            }
            config
        })
        .collect();

    let jobs: Vec<(usize, usize, Algo)> = (0..cfg.scenarios.len())
        .flat_map(|s| (0..cfg.runs).flat_map(move |r| PAPER_ALGOS.map(|a| (s, r, a))))
        .collect();
    let mut outcomes: Vec<((usize, usize, Algo), RunOutcome)> = jobs
        .par_iter()
        .map(|&(s, r, algo)| {
            let scenario = &cfg.scenarios[s];
            let setup = RunSetup {
                scenario,
                truth: &truths[s],
                algo,
                config: configs[s].clone(),
                noise: cfg.noise,
                seed: seed_for_run(cfg.seed, s as u64, r as u64),
                radar_stride: 1,
                init: scenario.init_state(),
                keep_trace: cfg.keep_traces && r == 0,
            };
            let out = run_one(&setup);
            tick();
            out.map(|o| ((s, r, algo), o))
        })
        .collect::<Result<_, _>>()?;

    let mut scenarios = BTreeMap::new();
    let mut p_values = BTreeMap::new();
    let mut traces = BTreeMap::new();
    for (si, scenario) in cfg.scenarios.iter().enumerate() {
        let mut per_algo = BTreeMap::new();
        for algo in PAPER_ALGOS {
            if cfg.keep_traces {
                if let Some((_, o)) = outcomes
                    .iter_mut()
                    .find(|((s, r, a), _)| *s == si && *r == 0 && *a == algo)
                {
                    traces.insert(
                        (scenario.name.clone(), algo.name().to_string()),
                        std::mem::take(&mut o.trace),
                    );
                }
            }
            let runs: Vec<&RunOutcome> = outcomes
                .iter()
                .filter(|((s, _, a), _)| *s == si && *a == algo)
                .map(|(_, o)| o)
                .collect();
            per_algo.insert(algo.name().to_string(), summarise(&runs));
        }
        let p = compare(
            &per_algo[Algo::Ycoo.name()],
            &per_algo[Algo::Luenberger.name()],
        );
        p_values.insert(scenario.name.clone(), p);
        scenarios.insert(scenario.name.clone(), per_algo);
    }
    Ok((scenarios, p_values, traces))
}

fn mean_over<'a>(runs: impl Iterator<Item = &'a PerState> + Clone) -> PerState {
    let col = |i: usize| metrics::mean(&runs.clone().map(|p| p.get(i)).collect::<Vec<_>>());
    PerState {
        pos_m: col(0),
        psi_deg: col(1),
        v_mps: col(2),
    }
}

fn summarise(runs: &[&RunOutcome]) -> AlgoSummary {
    let ok: Vec<&RunOutcome> = runs
        .iter()
        .copied()
        .filter(|o| o.diverged_at_s.is_none())
        .collect();
    let rms = mean_over(ok.iter().map(|o| &o.rms));
    let std = mean_over(ok.iter().map(|o| &o.std));
    let mean_freq_hz = mean_over(ok.iter().map(|o| &o.mean_freq_hz));
    AlgoSummary {
        rms,
        std,
        mean_freq_hz,
        mean_freq_hz_if_1khz_passed: mean_over(
            ok.iter()
                .map(|o| o.mean_freq_hz.map(|f| f * 1000.0 / o.radar_rate_hz))
                .collect::<Vec<_>>()
                .iter(),
        ),
        runs: runs.len(),
        diverged_runs: runs.len() - ok.len(),
        rms_per_run: ok.iter().map(|o| o.rms).collect(),
    }
}

fn compare(ycoo: &AlgoSummary, luen: &AlgoSummary) -> PValues {
    let p_runs = |i: usize| {
        let a: Vec<f64> = ycoo.rms_per_run.iter().map(|p| p.get(i)).collect();
        let b: Vec<f64> = luen.rms_per_run.iter().map(|p| p.get(i)).collect();
        welch_t_test(&a, &b).map_or(f64::NAN, |t| t.p_two_sided)
    };
    let p_paper = |i: usize| {
        welch_t_test_from_stats(
            ycoo.rms.get(i),
            ycoo.std.get(i),
            ycoo.rms_per_run.len(),
            luen.rms.get(i),
            luen.std.get(i),
            luen.rms_per_run.len(),
        )
        .map_or(f64::NAN, |t| t.p_two_sided)
    };
    PValues {
        welch_on_runs: PerState {
            pos_m: p_runs(0),
            psi_deg: p_runs(1),
            v_mps: p_runs(2),
        },
        paper_way: PerState {
            pos_m: p_paper(0),
            psi_deg: p_paper(1),
            v_mps: p_paper(2),
        },
    }
}

/// Table IX: both estimators, noise-free, on the double lane change driven by a vehicle whose
/// wheelbase is scaled; one truth per scale, shared by the two estimators.
fn run_robustness(
    cfg: &TablesConfig,
    estimator_cfg: &EstimatorConfig,
) -> Result<BTreeMap<String, BTreeMap<String, RobustnessCell>>, LabError> {
    let dlc =
        Scenario::paper("double_lane_change").map_err(|e| LabError::Scenario(e.to_string()))?;
    let truths: Vec<Truth> = ROBUSTNESS_SCALES
        .par_iter()
        .map(|&scale| dlc.truth(cfg.dt_truth_s, scale))
        .collect::<Result<_, _>>()
        .map_err(|e| LabError::Scenario(e.to_string()))?;
    let cells: Vec<(f64, Algo, RobustnessCell)> = ROBUSTNESS_SCALES
        .par_iter()
        .zip(truths.par_iter())
        .flat_map(|(&scale, truth)| PAPER_ALGOS.par_iter().map(move |&a| (scale, truth, a)))
        .map(|(scale, truth, algo)| {
            let setup = RunSetup {
                scenario: &dlc,
                truth,
                algo,
                config: estimator_cfg.clone(),
                noise: NoiseSpec::None,
                seed: 0,
                radar_stride: 1,
                init: dlc.init_state(),
                keep_trace: cfg.keep_traces,
            };
            let o = run_one_with(&setup, MeanFreqMetric::Skip)?;
            let errors = o
                .trace
                .iter()
                .enumerate()
                .map(|(k, e)| {
                    let s = &truth.states[k];
                    (
                        e.t_sim_s,
                        vehicle::angle::wrap_180_deg((e.state.psi_rad - s.psi_rad).to_degrees()),
                        e.state.v_mps - s.v_mps,
                    )
                })
                .collect();
            Ok((
                scale,
                algo,
                RobustnessCell {
                    rms: o.rms,
                    diverged: o.diverged_at_s.is_some(),
                    errors,
                },
            ))
        })
        .collect::<Result<_, LabError>>()?;
    let mut out: BTreeMap<String, BTreeMap<String, RobustnessCell>> = BTreeMap::new();
    for (scale, algo, cell) in cells {
        out.entry(format!("{scale:.1}"))
            .or_default()
            .insert(algo.name().to_string(), cell);
    }
    Ok(out)
}

fn fmt_num(x: f64) -> String {
    if x.is_nan() {
        "diverged".to_string()
    } else if x == 0.0 {
        "0".to_string()
    } else if x.abs() >= 0.01 && x.abs() < 1000.0 {
        format!("{x:.4}")
    } else {
        format!("{x:.2e}")
    }
}

fn cell(ours: f64, printed: Option<f64>) -> String {
    let printed = printed.map_or_else(|| "-".to_string(), fmt_num);
    format!("{:>9} ({:>7})", fmt_num(ours), printed)
}

/// The scenarios of the report in print order: the paper's five in the paper's order, then any
/// others (a user's scenario file) by name.
fn print_order(r: &TablesReport) -> Vec<&str> {
    let mut names: Vec<&str> = paper::SCENARIOS
        .iter()
        .copied()
        .filter(|n| r.scenarios.contains_key(*n))
        .collect();
    names.extend(
        r.scenarios
            .keys()
            .map(String::as_str)
            .filter(|n| paper::scenario_index(n).is_none()),
    );
    names
}

/// One summary value per state of an estimator's summary (its RMS, STD or mean frequency).
type Getter = dyn Fn(&AlgoSummary) -> PerState;

/// The report as plain-text tables, ours first and the paper's printed value in parentheses.
pub fn render_text(r: &TablesReport) -> String {
    let mut o = String::new();
    write_heading(&mut o, r);
    let tables: [(&str, &Getter, &[paper::PerState; 5]); 3] = [
        ("Table V: mean RMS (position m, psi deg, V m/s)", &|a| a.rms, &paper::TABLE_V_RMS),
        (
            "Table VI: mean STD of the error (position m, psi deg, V m/s)",
            &|a| a.std,
            &paper::TABLE_VI_STD,
        ),
        (
            "Table VIII: mean error frequency [Hz], MATLAB meanfreq given fs = 1 kHz for the 10 kHz error signals \
             (docs/errata.md: what the printed values match; the true mean frequencies are 10x these, in the JSON)",
            &|a| a.mean_freq_hz_if_1khz_passed,
            &paper::TABLE_VIII_FREQ,
        ),
    ];
    for (title, get, printed) in tables {
        write_state_table(&mut o, r, title, get, printed);
    }
    write_p_values(&mut o, r);
    write_robustness(&mut o, r);
    write_overlaps(&mut o, r);
    write_bumps(&mut o, r);
    o
}

/// The report's first lines: how the runs were made, and how to read a cell.
fn write_heading(o: &mut String, r: &TablesReport) {
    use std::fmt::Write;
    let _ = writeln!(
        o,
        "Runs: {} per scenario and estimator, seed {}, noise {} (per-sample sigma {:.3e} m), \
         Luenberger inputs {}, blend {}, step {:.0e} s, radar {:.0} Hz. {:.1} s on {} threads.",
        r.runs,
        r.seed,
        r.noise,
        r.noise_sigma_m,
        r.luenberger_inputs,
        r.blend,
        r.dt_s,
        r.radar_rate_hz,
        r.elapsed_s,
        r.threads
    );
    let _ = writeln!(o, "Each cell: ours (paper's printed value).\n");
}

/// A table of one value per state (`get`) of YCOO and Luenberger, a row per scenario, beside
/// the paper's `printed` values (Tables V, VI, VIII).
fn write_state_table(
    o: &mut String,
    r: &TablesReport,
    title: &str,
    get: &Getter,
    printed: &[paper::PerState; 5],
) {
    use std::fmt::Write;
    let _ = writeln!(o, "{title}");
    let _ = writeln!(
        o,
        "{:<20} | {:^39} | {:^39} | {:^39}",
        "scenario", "position", "psi", "V"
    );
    let _ = writeln!(
        o,
        "{:<20} | {:^19} {:^19} | {:^19} {:^19} | {:^19} {:^19}",
        "", "YCOO", "Luenberger", "YCOO", "Luenberger", "YCOO", "Luenberger"
    );
    for name in print_order(r) {
        let Some(per_algo) = r.scenarios.get(name) else {
            continue;
        };
        let (Some(y), Some(l)) = (per_algo.get("ycoo"), per_algo.get("luenberger")) else {
            continue;
        };
        let idx = paper::scenario_index(name);
        let (gy, gl) = (get(y), get(l));
        let mut line = format!("{name:<20} |");
        let printed_row = idx.map(|i| &printed[i]);
        for st in 0..3 {
            let printed_state = printed_row.map(|row| row[st]);
            let _ = write!(
                line,
                " {} {} |",
                cell(gy.get(st), printed_state.map(|p| p[0])),
                cell(gl.get(st), printed_state.map(|p| p[1]))
            );
        }
        if y.diverged_runs + l.diverged_runs > 0 {
            let _ = write!(
                line,
                " diverged runs: ycoo {}, luenberger {}",
                y.diverged_runs, l.diverged_runs
            );
        }
        let _ = writeln!(o, "{}", line.trim_end_matches('|').trim_end());
    }
    let _ = writeln!(o);
}

/// Table VII: the p-values of YCOO vs Luenberger per scenario and state, both ways, beside the
/// paper's.
fn write_p_values(o: &mut String, r: &TablesReport) {
    use std::fmt::Write;
    let _ = writeln!(o, "Table VII: p-values, YCOO vs Luenberger: Welch on the per-run RMS values / the paper's way (from mean RMS, mean STD, n) (paper)");
    let _ = writeln!(
        o,
        "{:<20} | {:^36} | {:^36} | {:^36}",
        "scenario", "position", "psi", "V"
    );
    for name in print_order(r) {
        let Some(p) = r.p_values.get(name) else {
            continue;
        };
        let idx = paper::scenario_index(name);
        let mut line = format!("{name:<20} |");
        for st in 0..3 {
            let printed =
                idx.map_or_else(|| "-".to_string(), |i| fmt_num(paper::TABLE_VII_P[i][st]));
            let _ = write!(
                line,
                " {:>9} / {:>9} ({:>8}) |",
                fmt_num(p.welch_on_runs.get(st)),
                fmt_num(p.paper_way.get(st)),
                printed
            );
        }
        let _ = writeln!(o, "{}", line.trim_end_matches('|').trim_end());
    }
    let _ = writeln!(o);
}

/// Table IX: psi and V RMS of YCOO and Luenberger per wheelbase scale, beside the paper's.
fn write_robustness(o: &mut String, r: &TablesReport) {
    use std::fmt::Write;
    let _ = writeln!(
        o,
        "Table IX: wheelbase robustness, double lane change, no noise: RMS"
    );
    let _ = writeln!(
        o,
        "{:<10} | {:^39} | {:^39}",
        "l_t scale", "psi [deg]", "V [m/s]"
    );
    let _ = writeln!(
        o,
        "{:<10} | {:^19} {:^19} | {:^19} {:^19}",
        "", "YCOO", "Luenberger", "YCOO", "Luenberger"
    );
    for (scale, printed) in paper::TABLE_IX {
        let Some(cells) = r.robustness.get(&format!("{scale:.1}")) else {
            continue;
        };
        let (Some(y), Some(l)) = (cells.get("ycoo"), cells.get("luenberger")) else {
            continue;
        };
        let _ = writeln!(
            o,
            "{:<10} | {} {} | {} {}",
            format!("{scale:.1}"),
            cell(y.rms.psi_deg, Some(printed[0][0])),
            cell(l.rms.psi_deg, Some(printed[0][1])),
            cell(y.rms.v_mps, Some(printed[1][0])),
            cell(l.rms.v_mps, Some(printed[1][1]))
        );
    }
    let _ = writeln!(o);
}

/// Tables II-IV: psi RMS of each observer alone per heading, beside the paper's.
fn write_overlaps(o: &mut String, r: &TablesReport) {
    use std::fmt::Write;
    let _ = writeln!(
        o,
        "Tables II-IV: psi RMS [deg] with one observer alone, straight drive at heading psi, 10 m/s, 10 s (paper)"
    );
    for row in &r.overlaps {
        let _ = writeln!(
            o,
            "  psi {:>5.1}: observer {} {}   observer {} {}",
            row.psi_deg,
            row.observer_i,
            cell(row.rms_i_deg, Some(row.paper_i_deg)),
            row.observer_j,
            cell(row.rms_j_deg, Some(row.paper_j_deg))
        );
    }
    let _ = writeln!(o);
}

/// The blend transients: one line per blend measured.
fn write_bumps(o: &mut String, r: &TablesReport) {
    use std::fmt::Write;
    let _ = writeln!(o, "Blend transients (YCOO, full_loop scenario, no noise): largest one-step change of the input estimate at an overlap edge vs elsewhere");
    for b in &r.bump {
        let _ = writeln!(o, "{}", b.summary_line());
    }
}
