//! Scenario files (the inputs a target vehicle receives, its start, its truth model, radar
//! dropouts) and truth generation from them.
//!
//! # File format (`scenarios-v1`, JSON)
//!
//! A file is either a **set** (an object with a `"scenarios"` key, like `scenarios/paper.json`)
//! or a **single scenario** (an object without that key, holding the scenario fields below at the
//! top level). Unknown fields are errors everywhere, numbers must be finite (JSON has no NaN or
//! infinity; a literal that overflows, like `1e999`, is refused), and every error names the
//! file, the line (and column for JSON syntax/type errors), the scenario and the field, e.g.
//!
//! ```text
//! my.json:12: scenario 'lane_change', field `delta_deg.knots[3]`: knot times must increase strictly: t = 2.4 s after t = 2.5 s
//! ```
//!
//! Set file, top level:
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `format` | string, optional | must be `"scenarios-v1"` if present |
//! | `notes` | string, optional | free text |
//! | `vehicle` | object, optional | `{"L": wheelbase [m], "lr": rear axle to centre of mass [m]}`, default the paper's `{"L": 2.8, "lr": 1.45}`; `L > 0`, `0 <= lr <= L` |
//! | `radar` | object, optional | `{"csv_columns": string}`, documentation only |
//! | `scenarios` | object | scenario name -> scenario object; file order is kept |
//!
//! Scenario object (in a set, or at the top level of a single-scenario file):
//!
//! | field | type | meaning |
//! |---|---|---|
//! | `duration` | number \[s\] | length of the scenario, `0 < duration <=` [`MAX_DURATION_S`] (the lab integrates the whole truth at 1e-4 s: 600 s is 6 M rows, about 0.4 GB) |
//! | `model` | string, optional | `"kinematic"` (default; paper eqs 1-5) or `"dynamic"` (linear-tyre dynamic bicycle, [`crate::dynamic`]) |
//! | `init` | object | `{"X": [m], "Y": [m], "V": [m/s], "psi_deg": [deg]}`, all four required |
//! | `a` | input profile | longitudinal acceleration \[m/s^2\] |
//! | `delta_deg` | input profile | front steering angle \[deg\] |
//! | `dropouts` | array, optional | `[[t0, t1], ...]` \[s\]: radar samples with `t0 <= t < t1` are missing (NaN); `t0 < t1` |
//! | `dynamic` | object, optional | only with `"model": "dynamic"`: `{"mass_kg", "yaw_inertia_kgm2", "cf_n_per_rad", "cr_n_per_rad"}`, each optional, defaults in [`DynamicParams`] (1500 kg, 2500 kg m^2, 80 000 N/rad, 100 000 N/rad), each `> 0` |
//! | `description` | string, optional | free text |
//! | `name` | string, optional | single-scenario files only: the scenario's name (default: the file stem) |
//! | `vehicle` | object, optional | as in a set; in a set it overrides the set's `vehicle` for this scenario |
//! | `format` | string, optional | single-scenario files only: `"scenarios-v1"` |
//!
//! Input profile: `{"interp": "zoh" | "linear", "knots": [[t_s, value], ...]}` with at least one
//! knot and strictly increasing knot times.
//! - `zoh`: the value of the last knot with `t_knot <= t`; **0 before the first knot**.
//! - `linear`: linear between knots, **constant beyond the ends** (first value before the first
//!   knot, last value after the last).
//!
//! # Loading
//!
//! - [`Scenario::paper`]`(name)`, [`Scenario::extra`]`(name)`, [`ScenarioSet::paper`],
//!   [`ScenarioSet::extra`], [`ScenarioSet::builtin`]: the sets in `scenarios/`, embedded at
//!   compile time (`paper.json`: `straight_line, lane_change, double_lane_change, cross_traffic,
//!   left_turn`; `extra.json`: `full_loop, speed_sweep, dropouts, dynamic_lane_change`).
//! - [`ScenarioSet::load`]`(path)` / [`ScenarioSet::from_json_str`]`(text, origin)`: a user's file.
//! - [`ScenarioSet::from_cli`]`(arg)`: `paper`, `extra`, `builtin`, a built-in scenario name, or
//!   a path, optionally `path#name` to pick one scenario of a set;
//!   [`ScenarioSet::one_from_cli`]`(arg)`: the same, for a run that plays exactly one.
//!
//! # Truth
//!
//! [`Scenario::truth`] integrates with classical RK4 at the given step (1e-4 s in the paper), the
//! inputs evaluated at the RK4 stage times (t, t+h/2, t+h), from `init` at t = 0, with
//! `L = vehicle.L * lt_scale`, `lr = vehicle.lr * lt_scale`. It returns one row per step,
//! `t = k dt` for `k = 0..=N`, `N = round(duration / dt)`. [`TruthStepper`] produces the same
//! numbers one sample at a time for a real-time emulator, for any length of time (see
//! [`EndBehavior`] for what happens past `duration`). With `"model": "dynamic"` the rows hold
//! `V = hypot(vx, vy)` and `psi` = yaw of the dynamic bicycle ([`crate::dynamic`]).

use std::fmt;
use std::path::Path;

use serde::de::{self, Deserializer, MapAccess, Visitor};
use serde::Deserialize;

use crate::dynamic::{DynState, DynamicBicycle, DynamicParams};
use crate::json_input::{self, field_path, file_line, stem_or, JsonErrorParts, PathSeg};
use crate::model::{InputTerms, Inputs, KinematicBicycle, State};

/// Longest scenario a file may describe, in seconds: the lab holds the whole truth at the
/// paper's 1e-4 s step in memory, so the duration bounds its memory (a live emulator loops or
/// holds the last inputs past the end instead).
pub const MAX_DURATION_S: f64 = 600.0;

/// The paper's five scenarios, embedded (`scenarios/paper.json`).
pub const PAPER_JSON: &str = include_str!("../../../scenarios/paper.json");
/// The extra evaluation scenarios, embedded (`scenarios/extra.json`).
pub const EXTRA_JSON: &str = include_str!("../../../scenarios/extra.json");
/// Origin string of the embedded paper set in error messages.
pub const PAPER_ORIGIN: &str = "builtin:scenarios/paper.json";
/// Origin string of the embedded extra set in error messages.
pub const EXTRA_ORIGIN: &str = "builtin:scenarios/extra.json";
/// The only format tag accepted.
pub const FORMAT_TAG: &str = "scenarios-v1";
/// The paper's truth step.
pub const PAPER_DT_TRUTH_S: f64 = 1e-4;

/// Everything that can be wrong with a scenario file or a truth request.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read scenario file: {source}")]
    Io {
        /// The file, as named in messages.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The JSON does not parse or does not match the format (serde_json gives the position).
    #[error(
        "{file}:{line}:{column}: {}field `{path}`: {message}",
        scenario_prefix(scenario)
    )]
    Json {
        /// The file, as named in messages.
        file: String,
        /// Line of the error (1-based).
        line: usize,
        /// Column of the error (1-based).
        column: usize,
        /// Scenario name when the error is inside one.
        scenario: Option<String>,
        /// Dotted path of the field, e.g. `scenarios.lane_change.init`.
        path: String,
        /// serde_json's message.
        message: String,
    },
    /// A value that parses but is not allowed (`line`: where the field's value starts, when it
    /// is found in the text).
    #[error("{}: scenario '{scenario}', field `{field}`: {message}", file_line(file, *line))]
    Invalid {
        /// The file, as named in messages.
        file: String,
        /// Line where the field's value starts (1-based), when it is found.
        line: Option<usize>,
        /// The scenario's name.
        scenario: String,
        /// The field's dotted path.
        field: String,
        /// What is wrong with the value.
        message: String,
    },
    /// The file has no scenario of that name.
    #[error("{file}: no scenario named '{name}' (available: {available})")]
    UnknownScenario {
        /// The file, as named in messages.
        file: String,
        /// The name asked for.
        name: String,
        /// The names the file has, comma-separated.
        available: String,
    },
    /// A bad truth request (step, scale) or a truth that left the finite numbers.
    #[error("scenario '{scenario}': {message}")]
    Truth {
        /// The scenario's name.
        scenario: String,
        /// What is wrong.
        message: String,
    },
    /// A run needs one scenario; the argument names a file with none or several.
    #[error("'{arg}' names {count} scenarios ({names}); pick one with FILE#NAME")]
    NotOne {
        /// The argument (`FILE` or `FILE#NAME`).
        arg: String,
        /// Scenarios the file holds.
        count: usize,
        /// Their names, comma-separated.
        names: String,
    },
}

fn scenario_prefix(s: &Option<String>) -> String {
    match s {
        Some(name) => format!("scenario '{name}', "),
        None => String::new(),
    }
}

/// How an input profile interpolates between its knots.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Interp {
    /// Value of the last knot with `t_knot <= t`; 0 before the first knot.
    Zoh,
    /// Linear between knots, constant beyond the ends.
    Linear,
}

/// One input signal as a function of time.
#[derive(Debug, Clone, PartialEq, serde::Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputProfile {
    /// How the value is interpolated between knots.
    pub interp: Interp,
    /// `[t_s, value]`, strictly increasing in `t_s`, at least one.
    pub knots: Vec<[f64; 2]>,
}

impl InputProfile {
    /// A profile that is `value` for every t >= 0 (zoh with one knot at 0).
    pub fn constant(value: f64) -> Self {
        Self {
            interp: Interp::Zoh,
            knots: vec![[0.0, value]],
        }
    }

    /// The value at `t_s` (module docs for the two interpolations).
    #[inline]
    pub fn value_at(&self, t_s: f64) -> f64 {
        // Number of knots with t_knot <= t.
        let idx = self.knots.partition_point(|knot| knot[0] <= t_s);
        self.value_with_count(t_s, idx)
    }

    /// The value given `idx`, the number of knots with `t_knot <= t_s`.
    #[inline]
    fn value_with_count(&self, t_s: f64, idx: usize) -> f64 {
        let k = &self.knots;
        match self.interp {
            Interp::Zoh => {
                if idx == 0 {
                    0.0
                } else {
                    k[idx - 1][1]
                }
            }
            Interp::Linear => {
                if idx == 0 {
                    k.first().map_or(0.0, |knot| knot[1])
                } else if idx == k.len() {
                    k[idx - 1][1]
                } else {
                    let [t0, v0] = k[idx - 1];
                    let [t1, v1] = k[idx];
                    v0 + (v1 - v0) * (t_s - t0) / (t1 - t0)
                }
            }
        }
    }

    /// Time of the last knot (the profile is constant after it, for both interpolations).
    pub fn last_knot_s(&self) -> f64 {
        self.knots.last().map_or(0.0, |k| k[0])
    }

    fn validate(&self, field: &str) -> Result<(), (String, String)> {
        if self.knots.is_empty() {
            return Err((
                format!("{field}.knots"),
                "needs at least one knot [t_s, value]".into(),
            ));
        }
        for (i, [t, v]) in self.knots.iter().enumerate() {
            if !t.is_finite() || !v.is_finite() {
                return Err((
                    format!("{field}.knots[{i}]"),
                    format!("non-finite number in knot [{t}, {v}]"),
                ));
            }
            if i > 0 {
                let t_prev = self.knots[i - 1][0];
                if *t <= t_prev {
                    return Err((
                        format!("{field}.knots[{i}]"),
                        format!(
                            "knot times must increase strictly: t = {t} s after t = {t_prev} s"
                        ),
                    ));
                }
            }
        }
        Ok(())
    }
}

/// A window `[t0_s, t1_s)` in which the radar delivers no sample.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Dropout {
    /// Start of the window, s.
    pub t0_s: f64,
    /// End of the window (excluded), s.
    pub t1_s: f64,
}

impl Dropout {
    /// Whether `t_s` falls into the window.
    pub fn contains(&self, t_s: f64) -> bool {
        self.t0_s <= t_s && t_s < self.t1_s
    }
}

/// Which truth model integrates the scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TruthModel {
    /// Paper eqs 1-5.
    Kinematic,
    /// Linear-tyre dynamic bicycle ([`crate::dynamic`]).
    Dynamic(DynamicParams),
}

/// One validated scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The scenario's name (its key in the file).
    pub name: String,
    /// The file it came from (or `builtin:...`), for messages.
    pub origin: String,
    /// What the scenario shows, if the file says.
    pub description: Option<String>,
    /// Duration, s.
    pub duration_s: f64,
    /// How the truth is integrated (kinematic or dynamic bicycle).
    pub model: TruthModel,
    /// Unscaled geometry (`vehicle.L`, `vehicle.lr`).
    pub vehicle: KinematicBicycle,
    /// Initial state (psi in radians).
    pub init: State,
    /// Longitudinal acceleration \[m/s^2\].
    pub accel_mps2: InputProfile,
    /// Front steering angle \[deg\] (as in the file).
    pub delta_deg: InputProfile,
    /// Windows without radar samples.
    pub dropouts: Vec<Dropout>,
}

impl Scenario {
    /// One of the paper's five scenarios (embedded `scenarios/paper.json`): `straight_line`,
    /// `lane_change`, `double_lane_change`, `cross_traffic`, `left_turn`.
    pub fn paper(name: &str) -> Result<Scenario, ScenarioError> {
        ScenarioSet::paper().get(name).cloned()
    }

    /// One of the extra scenarios (embedded `scenarios/extra.json`): `full_loop`,
    /// `speed_sweep`, `dropouts`, `dynamic_lane_change`.
    pub fn extra(name: &str) -> Result<Scenario, ScenarioError> {
        ScenarioSet::extra().get(name).cloned()
    }

    /// A scenario from either embedded set (paper first).
    pub fn builtin(name: &str) -> Result<Scenario, ScenarioError> {
        ScenarioSet::builtin().get(name).cloned()
    }

    /// The initial state (psi in radians).
    pub fn init_state(&self) -> State {
        self.init
    }

    /// The inputs at scenario time `t_s` (steering converted to radians).
    #[inline]
    pub fn inputs_at(&self, t_s: f64) -> Inputs {
        Inputs::new(
            self.delta_deg.value_at(t_s).to_radians(),
            self.accel_mps2.value_at(t_s),
        )
    }

    /// Whether a radar sample taken at `t_s` falls into a dropout window.
    pub fn is_dropout(&self, t_s: f64) -> bool {
        self.dropouts.iter().any(|d| d.contains(t_s))
    }

    /// Time after which both input profiles are constant.
    pub fn inputs_constant_after_s(&self) -> f64 {
        self.accel_mps2
            .last_knot_s()
            .max(self.delta_deg.last_knot_s())
    }

    /// The whole truth, `t = k dt` for `k = 0..=round(duration / dt)`.
    pub fn truth(&self, dt_s: f64, lt_scale: f64) -> Result<Truth, ScenarioError> {
        let mut stepper = TruthStepper::new(self, dt_s, lt_scale)?;
        let n = stepper.steps_per_lap();
        let rows = n as usize + 1;
        let mut truth = Truth {
            t_s: Vec::with_capacity(rows),
            states: Vec::with_capacity(rows),
            inputs: Vec::with_capacity(rows),
        };
        for _ in 0..rows {
            let s = stepper.next_sample();
            if !s.state.is_finite() {
                return Err(ScenarioError::Truth {
                    scenario: self.name.clone(),
                    message: format!("truth is not finite at t = {} s: {:?}", s.t_s, s.state),
                });
            }
            truth.t_s.push(s.t_s);
            truth.states.push(s.state);
            truth.inputs.push(s.inputs);
        }
        Ok(truth)
    }

    /// The truth at the paper's step (1e-4 s) and nominal geometry.
    pub fn paper_truth(&self) -> Result<Truth, ScenarioError> {
        self.truth(PAPER_DT_TRUTH_S, 1.0)
    }
}

/// Truth rows: one per step, `t_s[k] = k * dt`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Truth {
    /// Time of each row, s.
    pub t_s: Vec<f64>,
    /// The state of each row.
    pub states: Vec<State>,
    /// The inputs at `t_s[k]` (steering in radians).
    pub inputs: Vec<Inputs>,
}

impl Truth {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    /// Whether there is no row.
    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    /// The last state.
    pub fn last(&self) -> Option<&State> {
        self.states.last()
    }
}

/// What a [`TruthStepper`] does after the scenario's `duration`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum EndBehavior {
    /// Keep integrating: the inputs hold the values they have beyond their last knot (zoh: the
    /// last knot's value; linear: the last knot's value), so the car carries on with its final
    /// steering and acceleration. Sample `k` is at `t = k dt` forever; the first `N + 1`
    /// samples equal [`Scenario::truth`].
    #[default]
    Continue,
    /// Loop: every `N = round(duration / dt)` steps the state jumps back to `init` and the
    /// scenario time restarts at 0 (the end state at `t = duration` is not emitted; lap `n + 1`
    /// starts with the initial state). `t_s` keeps increasing; `lap` and `t_scenario_s` say where
    /// in the scenario a sample is. Lap 0 equals [`Scenario::truth`] except its last row.
    Restart,
}

/// One truth sample from a [`TruthStepper`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TruthSample {
    /// Global step index, `t_s = k * dt`.
    pub k: u64,
    /// Time, s (`k * dt`).
    pub t_s: f64,
    /// Time inside the scenario (equals `t_s` except with [`EndBehavior::Restart`]).
    pub t_scenario_s: f64,
    /// Number of completed laps ([`EndBehavior::Restart`]; always 0 with `Continue`).
    pub lap: u64,
    /// The true state.
    pub state: State,
    /// Inputs at `t_scenario_s` (steering in radians).
    pub inputs: Inputs,
    /// Whether a radar sample at this instant is dropped (by the scenario's dropout windows).
    pub dropout: bool,
}

#[derive(Debug, Clone, Copy)]
enum Plant {
    Kinematic(KinematicBicycle, State),
    Dynamic(DynamicBicycle, DynState),
}

/// The inputs (and, for the kinematic model, their trigonometry) at one time, kept so that the
/// value at the end of one step is reused at the start of the next (only when the times are
/// bitwise equal, so the numbers are exactly those of evaluating at every stage time).
#[derive(Debug, Clone, Copy)]
struct InputSample {
    t_s: f64,
    inputs: Inputs,
    terms: InputTerms,
}

/// An input profile prepared for evaluation along a trajectory: knot values in the output unit
/// (steering in radians), per-segment slopes precomputed, and the position of the last lookup
/// kept so that successive lookups cost O(1). Same semantics as [`InputProfile::value_at`]
/// (values agree to round-off: the degree-to-radian conversion is applied to the knots).
#[derive(Debug, Clone)]
struct FastProfile {
    interp: Interp,
    t_s: Vec<f64>,
    value: Vec<f64>,
    slope: Vec<f64>,
    /// Number of knots with `t_knot <= t` at the last lookup.
    hint: usize,
}

impl FastProfile {
    fn new(p: &InputProfile, to_unit: impl Fn(f64) -> f64) -> Self {
        let t_s: Vec<f64> = p.knots.iter().map(|k| k[0]).collect();
        let value: Vec<f64> = p.knots.iter().map(|k| to_unit(k[1])).collect();
        let slope = (1..t_s.len())
            .map(|i| (value[i] - value[i - 1]) / (t_s[i] - t_s[i - 1]))
            .collect();
        Self {
            interp: p.interp,
            t_s,
            value,
            slope,
            hint: 0,
        }
    }

    #[inline]
    fn at(&mut self, t: f64) -> f64 {
        let n = self.t_s.len();
        let mut idx = self.hint.min(n);
        while idx < n && self.t_s[idx] <= t {
            idx += 1;
        }
        while idx > 0 && self.t_s[idx - 1] > t {
            idx -= 1;
        }
        self.hint = idx;
        match (self.interp, idx) {
            (Interp::Zoh, 0) => 0.0,
            (Interp::Zoh, i) => self.value[i - 1],
            (Interp::Linear, 0) => self.value.first().copied().unwrap_or(0.0),
            (Interp::Linear, i) if i == n => self.value[n - 1],
            (Interp::Linear, i) => self.value[i - 1] + self.slope[i - 1] * (t - self.t_s[i - 1]),
        }
    }
}

/// Both input profiles of a scenario, prepared ([`FastProfile`]).
#[derive(Debug, Clone)]
struct FastInputs {
    accel: FastProfile,
    delta: FastProfile,
}

impl FastInputs {
    fn new(s: &Scenario) -> Self {
        Self {
            accel: FastProfile::new(&s.accel_mps2, |v| v),
            delta: FastProfile::new(&s.delta_deg, f64::to_radians),
        }
    }

    #[inline]
    fn at(&mut self, t_s: f64) -> Inputs {
        Inputs::new(self.delta.at(t_s), self.accel.at(t_s))
    }
}

/// Streaming truth: each [`TruthStepper::next_sample`] returns the next sample, the first one
/// being the initial state at t = 0. Same numbers as [`Scenario::truth`] (which uses it).
///
/// Kinematic steps are the classical RK4 of [`KinematicBicycle::rk4_step_with`] with the inputs
/// at the stage times (t, t+h/2, t+h). To be fast (about 50-60 ns a step in release on the
/// project's 2-core VM, i.e. about 10 ms for the 200 000 steps of `left_turn`) the stepper
/// precomputes the profiles' slopes, reuses the inputs' trigonometry when the steering did not
/// change, and gets the heading's sine and cosine at the stages from the step's start by a Taylor
/// rotation. All of this is round-off level: the states stay within 1e-10 of `rk4_step_with`
/// over whole paper scenarios (tested). Dynamic steps cost about 250 ns.
///
/// Past `duration` see [`EndBehavior`].
#[derive(Debug, Clone)]
pub struct TruthStepper {
    scenario: Scenario,
    dt_s: f64,
    steps_per_lap: u64,
    end: EndBehavior,
    initial: Plant,
    plant: Plant,
    /// Index of the sample `plant` holds.
    k: u64,
    started: bool,
    inputs: FastInputs,
    last_input: Option<InputSample>,
}

impl TruthStepper {
    /// A stepper with [`EndBehavior::Continue`]. `dt_s` and `lt_scale` must be finite and
    /// positive, and `dt_s` no longer than the scenario.
    pub fn new(scenario: &Scenario, dt_s: f64, lt_scale: f64) -> Result<Self, ScenarioError> {
        let bad = |message: String| ScenarioError::Truth {
            scenario: scenario.name.clone(),
            message,
        };
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(bad(format!(
                "truth step must be finite and > 0, got {dt_s} s"
            )));
        }
        if !(lt_scale.is_finite() && lt_scale > 0.0) {
            return Err(bad(format!(
                "lt_scale must be finite and > 0, got {lt_scale}"
            )));
        }
        let n = (scenario.duration_s / dt_s).round();
        if !(1.0..=1e15).contains(&n) {
            return Err(bad(format!(
                "truth step {dt_s} s does not fit the duration {} s",
                scenario.duration_s
            )));
        }
        let geom = scenario.vehicle.scaled(lt_scale);
        let initial = match scenario.model {
            TruthModel::Kinematic => Plant::Kinematic(geom, scenario.init),
            TruthModel::Dynamic(params) => Plant::Dynamic(
                DynamicBicycle::new(geom.wheelbase_m, geom.lr_m, params),
                DynState::from_initial(&scenario.init),
            ),
        };
        Ok(Self {
            scenario: scenario.clone(),
            dt_s,
            steps_per_lap: n as u64,
            end: EndBehavior::Continue,
            initial,
            plant: initial,
            k: 0,
            started: false,
            inputs: FastInputs::new(scenario),
            last_input: None,
        })
    }

    /// Choose what happens after `duration` (call before the first sample).
    pub fn with_end_behavior(mut self, end: EndBehavior) -> Self {
        self.end = end;
        self
    }

    /// `N = round(duration / dt)`.
    pub fn steps_per_lap(&self) -> u64 {
        self.steps_per_lap
    }

    /// The integration step, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// The scenario it integrates.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    fn lap_and_k(&self, k: u64) -> (u64, u64) {
        match self.end {
            EndBehavior::Continue => (0, k),
            EndBehavior::Restart => (k / self.steps_per_lap, k % self.steps_per_lap),
        }
    }

    /// The next truth sample (the first call returns the initial state at t = 0).
    pub fn next_sample(&mut self) -> TruthSample {
        if self.started {
            self.advance();
        }
        self.started = true;
        self.current()
    }

    /// The inputs at `t_s`, reusing the last evaluation when the time is bitwise the same and
    /// the steering trigonometry when the steering is.
    #[inline]
    fn input_sample(&mut self, m: &KinematicBicycle, t_s: f64) -> InputSample {
        if let Some(last) = self.last_input {
            if last.t_s.to_bits() == t_s.to_bits() {
                return last;
            }
        }
        let inputs = self.inputs.at(t_s);
        let terms = match self.last_input {
            Some(last) if last.inputs.delta_f_rad.to_bits() == inputs.delta_f_rad.to_bits() => {
                InputTerms {
                    accel_mps2: inputs.accel_mps2,
                    ..last.terms
                }
            }
            _ => m.input_terms(&inputs),
        };
        let sample = InputSample { t_s, inputs, terms };
        self.last_input = Some(sample);
        sample
    }

    #[inline]
    fn kinematic_step(&mut self, m: &KinematicBicycle, s: &State, t_s: f64) -> State {
        let h = self.dt_s;
        let u1 = self.input_sample(m, t_s).terms;
        let u2 = self.input_sample(m, t_s + 0.5 * h).terms;
        let u4 = self.input_sample(m, t_s + h).terms;
        m.rk4_step_terms(s, h, [&u1, &u2, &u4], |_, _| State::default())
    }

    fn advance(&mut self) {
        let (_, k_lap) = self.lap_and_k(self.k);
        let t_scn = k_lap as f64 * self.dt_s;
        let next_k = self.k + 1;
        let (_, next_k_lap) = self.lap_and_k(next_k);
        if next_k_lap == 0 && self.end == EndBehavior::Restart {
            self.plant = self.initial;
        } else {
            self.plant = match self.plant {
                Plant::Kinematic(m, s) => Plant::Kinematic(m, self.kinematic_step(&m, &s, t_scn)),
                Plant::Dynamic(m, s) => {
                    let inputs = &mut self.inputs;
                    Plant::Dynamic(m, m.rk4_step_with(&s, self.dt_s, |t| inputs.at(t), t_scn))
                }
            };
        }
        self.k = next_k;
    }

    fn current(&mut self) -> TruthSample {
        let (lap, k_lap) = self.lap_and_k(self.k);
        let t_scenario_s = k_lap as f64 * self.dt_s;
        let state = match &self.plant {
            Plant::Kinematic(_, s) => *s,
            Plant::Dynamic(_, s) => s.to_state(),
        };
        let inputs = match self.last_input {
            Some(last) if last.t_s.to_bits() == t_scenario_s.to_bits() => last.inputs,
            _ => self.inputs.at(t_scenario_s),
        };
        TruthSample {
            k: self.k,
            t_s: self.k as f64 * self.dt_s,
            t_scenario_s,
            lap,
            state,
            inputs,
            dropout: self.scenario.is_dropout(t_scenario_s),
        }
    }

    /// The full dynamic state (vx, vy, r), for a dynamic-model scenario, of the sample last
    /// returned.
    pub fn dynamic_state(&self) -> Option<DynState> {
        match self.plant {
            Plant::Dynamic(_, s) => Some(s),
            Plant::Kinematic(..) => None,
        }
    }
}

impl Iterator for TruthStepper {
    type Item = TruthSample;
    fn next(&mut self) -> Option<TruthSample> {
        Some(self.next_sample())
    }
}

/// A list of scenarios loaded from one file, in file order.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioSet {
    /// The file it came from (or `builtin:...`), for messages.
    pub origin: String,
    /// The scenarios, in file order.
    pub scenarios: Vec<Scenario>,
}

impl ScenarioSet {
    /// The embedded paper set.
    pub fn paper() -> ScenarioSet {
        // The embedded file is fixed at compile time and parsed by the crate's tests.
        Self::from_json_str(PAPER_JSON, PAPER_ORIGIN).expect("embedded paper.json is valid")
    }

    /// The embedded extra set.
    pub fn extra() -> ScenarioSet {
        Self::from_json_str(EXTRA_JSON, EXTRA_ORIGIN).expect("embedded extra.json is valid")
    }

    /// Paper scenarios followed by the extra ones.
    pub fn builtin() -> ScenarioSet {
        let mut set = Self::paper();
        set.scenarios.extend(Self::extra().scenarios);
        set.origin = format!("{PAPER_ORIGIN} + {EXTRA_ORIGIN}");
        set
    }

    /// Reads a set file or a single-scenario file.
    pub fn load(path: impl AsRef<Path>) -> Result<ScenarioSet, ScenarioError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        parse(&text, &file, &stem_or(path, "scenario"))
    }

    /// Parses a set or a single scenario from text; `origin` names it in errors (and is the
    /// default name of a single scenario without `name`).
    pub fn from_json_str(text: &str, origin: &str) -> Result<ScenarioSet, ScenarioError> {
        parse(text, origin, &stem_or(Path::new(origin), origin))
    }

    /// Resolves a command-line argument: `paper`, `extra` or `builtin` (both sets), a built-in
    /// scenario name, or a file path, optionally followed by `#NAME` to pick one scenario.
    pub fn from_cli(arg: &str) -> Result<ScenarioSet, ScenarioError> {
        match arg {
            "paper" => return Ok(Self::paper()),
            "extra" => return Ok(Self::extra()),
            "builtin" => return Ok(Self::builtin()),
            _ => {}
        }
        let builtin = Self::builtin();
        if let Ok(s) = builtin.get(arg) {
            return Ok(ScenarioSet {
                origin: s.origin.clone(),
                scenarios: vec![s.clone()],
            });
        }
        let (path, pick) = match arg.rsplit_once('#') {
            Some((p, n)) if !n.is_empty() => (p, Some(n)),
            _ => (arg, None),
        };
        let p = Path::new(path);
        if !p.exists() && !arg.contains('/') && !arg.ends_with(".json") {
            return Err(ScenarioError::UnknownScenario {
                file: builtin.origin.clone(),
                name: arg.to_string(),
                available: format!(
                    "{} (or a path to a scenario file)",
                    builtin.names().join(", ")
                ),
            });
        }
        let set = Self::load(p)?;
        match pick {
            None => Ok(set),
            Some(name) => {
                let s = set.get(name)?.clone();
                Ok(ScenarioSet {
                    origin: set.origin,
                    scenarios: vec![s],
                })
            }
        }
    }

    /// The one scenario a run plays: [`ScenarioSet::from_cli`] of `arg`, which must name
    /// exactly one (a built-in name, a single-scenario file or FILE#NAME).
    pub fn one_from_cli(arg: &str) -> Result<Scenario, ScenarioError> {
        let mut set = Self::from_cli(arg)?;
        if set.len() != 1 {
            return Err(ScenarioError::NotOne {
                arg: arg.to_string(),
                count: set.len(),
                names: set.names().join(", "),
            });
        }
        Ok(set.scenarios.remove(0))
    }

    /// The scenario named `name`, or an error listing the names there are.
    pub fn get(&self, name: &str) -> Result<&Scenario, ScenarioError> {
        self.scenarios
            .iter()
            .find(|s| s.name == name)
            .ok_or_else(|| ScenarioError::UnknownScenario {
                file: self.origin.clone(),
                name: name.to_string(),
                available: self.names().join(", "),
            })
    }

    /// The scenarios' names, in file order.
    pub fn names(&self) -> Vec<&str> {
        self.scenarios.iter().map(|s| s.name.as_str()).collect()
    }

    /// Number of scenarios.
    pub fn len(&self) -> usize {
        self.scenarios.len()
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.scenarios.is_empty()
    }

    /// The scenarios, in file order.
    pub fn iter(&self) -> std::slice::Iter<'_, Scenario> {
        self.scenarios.iter()
    }
}

impl<'a> IntoIterator for &'a ScenarioSet {
    type Item = &'a Scenario;
    type IntoIter = std::slice::Iter<'a, Scenario>;
    fn into_iter(self) -> Self::IntoIter {
        self.scenarios.iter()
    }
}

// ---------------------------------------------------------------------------------------------
// Raw file types (what serde reads) and their validation.

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawVehicle {
    #[serde(rename = "L")]
    wheelbase_m: f64,
    lr: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // documentation-only block
struct RawRadar {
    csv_columns: Option<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawInit {
    X: f64,
    Y: f64,
    V: f64,
    psi_deg: f64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
enum RawModel {
    #[default]
    Kinematic,
    Dynamic,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    format: Option<String>,
    name: Option<String>,
    description: Option<String>,
    vehicle: Option<RawVehicle>,
    duration: f64,
    #[serde(default)]
    model: RawModel,
    init: RawInit,
    a: InputProfile,
    delta_deg: InputProfile,
    #[serde(default)]
    dropouts: Vec<[f64; 2]>,
    dynamic: Option<DynamicParams>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(dead_code)] // notes and radar are documentation
struct RawSet {
    format: Option<String>,
    notes: Option<String>,
    vehicle: Option<RawVehicle>,
    radar: Option<RawRadar>,
    scenarios: OrderedScenarios,
}

/// The `scenarios` object, keeping file order and rejecting duplicate names.
#[derive(Debug)]
struct OrderedScenarios(Vec<(String, RawScenario)>);

impl<'de> Deserialize<'de> for OrderedScenarios {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = OrderedScenarios;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object mapping scenario names to scenarios")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out: Vec<(String, RawScenario)> = Vec::new();
                while let Some(name) = map.next_key::<String>()? {
                    if out.iter().any(|(n, _)| *n == name) {
                        return Err(de::Error::custom(format!("duplicate scenario '{name}'")));
                    }
                    let sc = map.next_value::<RawScenario>()?;
                    out.push((name, sc));
                }
                Ok(OrderedScenarios(out))
            }
        }
        d.deserialize_map(V)
    }
}

fn json_error(file: &str, err: serde_path_to_error::Error<serde_json::Error>) -> ScenarioError {
    let parts = JsonErrorParts::new(err);
    let mut segs = parts.path.split('.');
    let scenario = match (segs.next(), segs.next()) {
        (Some("scenarios"), Some(name)) if !name.is_empty() && name != "?" => {
            Some(name.to_string())
        }
        _ => None,
    };
    ScenarioError::Json {
        file: file.to_string(),
        line: parts.line,
        column: parts.column,
        scenario,
        path: parts.path,
        message: parts.message,
    }
}

fn parse(text: &str, file: &str, default_name: &str) -> Result<ScenarioSet, ScenarioError> {
    parse_unlocated(text, file, default_name).map_err(|e| match e {
        ScenarioError::Invalid {
            file,
            line: None,
            scenario,
            field,
            message,
        } => {
            let segs = field_path(&field);
            let in_set = [
                PathSeg::Key("scenarios".into()),
                PathSeg::Key(scenario.clone()),
            ];
            let line = json_input::line_of(text, &[&in_set[..], &segs].concat())
                .or_else(|| json_input::line_of(text, &segs));
            ScenarioError::Invalid {
                file,
                line,
                scenario,
                field,
                message,
            }
        }
        other => other,
    })
}

fn parse_unlocated(
    text: &str,
    file: &str,
    default_name: &str,
) -> Result<ScenarioSet, ScenarioError> {
    // First pass only decides between a set and a single scenario. If the text is not valid
    // JSON, guess from the text and let the typed pass report the error with its field path.
    let is_set = match serde_json::from_str::<serde_json::Value>(text) {
        Ok(serde_json::Value::Object(obj)) => obj.contains_key("scenarios"),
        Ok(_) => {
            return Err(ScenarioError::Json {
                file: file.to_string(),
                line: 1,
                column: 1,
                scenario: None,
                path: "(top level)".into(),
                message: "a scenario file must be a JSON object".into(),
            })
        }
        Err(_) => text.contains("\"scenarios\""),
    };
    let mut de = serde_json::Deserializer::from_str(text);
    if is_set {
        let raw: RawSet =
            serde_path_to_error::deserialize(&mut de).map_err(|e| json_error(file, e))?;
        check_format(raw.format.as_deref(), file, "(set)")?;
        let set_vehicle = match &raw.vehicle {
            Some(v) => vehicle_of(v, file, "(set)", "vehicle")?,
            None => KinematicBicycle::paper(),
        };
        let mut scenarios = Vec::with_capacity(raw.scenarios.0.len());
        for (name, rs) in raw.scenarios.0 {
            if rs.name.is_some() || rs.format.is_some() {
                let field = if rs.name.is_some() { "name" } else { "format" };
                return Err(invalid(
                    file,
                    &name,
                    field,
                    "only allowed in a single-scenario file (in a set the key is the name)",
                ));
            }
            scenarios.push(validate(rs, name, file, set_vehicle)?);
        }
        Ok(ScenarioSet {
            origin: file.to_string(),
            scenarios,
        })
    } else {
        let rs: RawScenario =
            serde_path_to_error::deserialize(&mut de).map_err(|e| json_error(file, e))?;
        let name = rs.name.clone().unwrap_or_else(|| default_name.to_string());
        check_format(rs.format.as_deref(), file, &name)?;
        let sc = validate(rs, name, file, KinematicBicycle::paper())?;
        Ok(ScenarioSet {
            origin: file.to_string(),
            scenarios: vec![sc],
        })
    }
}

fn invalid(file: &str, scenario: &str, field: &str, message: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        file: file.to_string(),
        line: None,
        scenario: scenario.to_string(),
        field: field.to_string(),
        message: message.into(),
    }
}

fn check_format(format: Option<&str>, file: &str, scenario: &str) -> Result<(), ScenarioError> {
    match format {
        None => Ok(()),
        Some(f) if f == FORMAT_TAG => Ok(()),
        Some(f) => Err(invalid(
            file,
            scenario,
            "format",
            format!("unsupported format '{f}' (expected '{FORMAT_TAG}')"),
        )),
    }
}

fn vehicle_of(
    v: &RawVehicle,
    file: &str,
    scenario: &str,
    field: &str,
) -> Result<KinematicBicycle, ScenarioError> {
    if !(v.wheelbase_m.is_finite() && v.wheelbase_m > 0.0) {
        return Err(invalid(
            file,
            scenario,
            &format!("{field}.L"),
            format!("wheelbase must be finite and > 0 m, got {}", v.wheelbase_m),
        ));
    }
    if !(v.lr.is_finite() && v.lr >= 0.0 && v.lr <= v.wheelbase_m) {
        return Err(invalid(
            file,
            scenario,
            &format!("{field}.lr"),
            format!(
                "lr must be finite and within [0, L = {}] m, got {}",
                v.wheelbase_m, v.lr
            ),
        ));
    }
    Ok(KinematicBicycle {
        wheelbase_m: v.wheelbase_m,
        lr_m: v.lr,
    })
}

fn validate(
    rs: RawScenario,
    name: String,
    file: &str,
    default_vehicle: KinematicBicycle,
) -> Result<Scenario, ScenarioError> {
    let err = |field: &str, msg: String| invalid(file, &name, field, msg);
    if !(rs.duration.is_finite() && rs.duration > 0.0 && rs.duration <= MAX_DURATION_S) {
        return Err(err(
            "duration",
            format!(
                "must be finite, > 0 and <= {MAX_DURATION_S} s, got {}",
                rs.duration
            ),
        ));
    }
    let vehicle = match &rs.vehicle {
        Some(v) => vehicle_of(v, file, &name, "vehicle")?,
        None => default_vehicle,
    };
    let i = &rs.init;
    for (field, v) in [
        ("init.X", i.X),
        ("init.Y", i.Y),
        ("init.V", i.V),
        ("init.psi_deg", i.psi_deg),
    ] {
        if !v.is_finite() {
            return Err(err(field, format!("must be finite, got {v}")));
        }
    }
    rs.a.validate("a").map_err(|(f, m)| err(&f, m))?;
    rs.delta_deg
        .validate("delta_deg")
        .map_err(|(f, m)| err(&f, m))?;
    let mut dropouts = Vec::with_capacity(rs.dropouts.len());
    for (k, [t0, t1]) in rs.dropouts.iter().copied().enumerate() {
        let field = format!("dropouts[{k}]");
        if !t0.is_finite() || !t1.is_finite() {
            return Err(err(&field, format!("non-finite time in [{t0}, {t1}]")));
        }
        if t0 >= t1 {
            return Err(err(
                &field,
                format!("window [{t0}, {t1}) is empty: t0 must be < t1"),
            ));
        }
        dropouts.push(Dropout { t0_s: t0, t1_s: t1 });
    }
    let model = match (rs.model, rs.dynamic) {
        (RawModel::Kinematic, None) => TruthModel::Kinematic,
        (RawModel::Kinematic, Some(_)) => {
            return Err(err(
                "dynamic",
                "a `dynamic` block needs \"model\": \"dynamic\"".into(),
            ))
        }
        (RawModel::Dynamic, params) => {
            let p = params.unwrap_or_default();
            if let Some((f, v)) = p.first_invalid() {
                return Err(err(
                    &format!("dynamic.{f}"),
                    format!("must be finite and > 0, got {v}"),
                ));
            }
            TruthModel::Dynamic(p)
        }
    };
    Ok(Scenario {
        name,
        origin: file.to_string(),
        description: rs.description,
        duration_s: rs.duration,
        model,
        vehicle,
        init: State::new(i.X, i.Y, i.V, i.psi_deg.to_radians()),
        accel_mps2: rs.a,
        delta_deg: rs.delta_deg,
        dropouts,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn zoh(knots: &[[f64; 2]]) -> InputProfile {
        InputProfile {
            interp: Interp::Zoh,
            knots: knots.to_vec(),
        }
    }

    #[test]
    fn zoh_is_zero_before_the_first_knot_and_holds_the_last_knot_at_or_before_t() {
        let p = zoh(&[[1.0, 5.0], [2.0, -3.0]]);
        assert_eq!(p.value_at(0.999), 0.0);
        assert_eq!(p.value_at(1.0), 5.0);
        assert_eq!(p.value_at(1.999), 5.0);
        assert_eq!(p.value_at(2.0), -3.0);
        assert_eq!(p.value_at(1e6), -3.0);
    }

    #[test]
    fn linear_interpolates_and_is_constant_beyond_the_ends() {
        let p = InputProfile {
            interp: Interp::Linear,
            knots: vec![[1.0, 2.0], [3.0, 6.0]],
        };
        assert_eq!(p.value_at(-5.0), 2.0);
        assert_eq!(p.value_at(1.0), 2.0);
        assert!((p.value_at(2.5) - 5.0).abs() < 1e-15);
        assert_eq!(p.value_at(3.0), 6.0);
        assert_eq!(p.value_at(100.0), 6.0);
    }

    #[test]
    fn dropout_windows_are_half_open() {
        let d = Dropout {
            t0_s: 3.0,
            t1_s: 3.5,
        };
        assert!(!d.contains(2.9999));
        assert!(d.contains(3.0));
        assert!(d.contains(3.4999));
        assert!(!d.contains(3.5));
    }
}
