//! The one helper library of the integration tests in `tests/pipeline-tests/tests/`: building and locating the
//! real binaries, a run id per test, and [`TestRun`] / [`TestPipeline`], thin wrappers of
//! `pipeline_ops::launcher` (the same launcher as `launch/run.sh`) whose guard stops every process
//! and removes the run's iceoryx2 resources (`/dev/shm/iox2_*`, `/tmp/iceoryx2`) even when a test
//! fails; plus the offline reference run of an estimator over the same truth and noise as the
//! emulator.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::ops::{Deref, DerefMut};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;
use std::time::Duration;

use estimator_core::estimate::{Algo, Position};
use estimator_core::registry::{self, EstimatorConfig};
use pipeline_ipc::RunId;
use pipeline_ops::launcher::{services_left, EstimatorSpec, Outcome, Pipeline, PipelineSpec};
use vehicle::angle::wrap_pi_rad;
use vehicle::noise::{NoiseSpec, RadarNoise};
use vehicle::scenario::{Scenario, TruthStepper};

pub use pipeline_ops::launcher::{estimator_label, RunCleanup, EMULATOR, MONITOR};
pub use pipeline_ops::process::Signal;

/// Long enough for any process of these short runs on a loaded 2-core VM.
pub const LONG: Duration = Duration::from_secs(120);

/// The target profile directory the test binary lives in (`target/release` under
/// `cargo test --release`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test>  ->  target/<profile>
    exe.parent()
        .and_then(Path::parent)
        .expect("target profile dir")
        .to_path_buf()
}

/// The workspace root.
pub fn workspace() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .ancestors()
        .nth(2)
        .expect("tests/pipeline-tests/ is inside the workspace")
}

/// The workspace's own packages as `cargo metadata --no-deps --offline` reports them (JSON).
pub fn cargo_metadata() -> serde_json::Value {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args([
            "metadata",
            "--no-deps",
            "--offline",
            "--format-version",
            "1",
        ])
        .current_dir(workspace())
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "cargo metadata failed");
    serde_json::from_slice(&out.stdout).expect("cargo metadata JSON")
}

/// Builds the pipeline binaries once per test process (same profile as the tests) and returns
/// the directory holding them.
pub fn binaries() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let dir = bin_dir();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        // Every binary of the workspace, with `--tests`: cargo resolves features over what it is
        // asked to build, so a `-p` subset, or the bins without the test targets'
        // dev-dependencies, resolve some dependencies (zerocopy, rand, zenoh) differently from the
        // `cargo test --workspace` that runs this and recompile them. Measured after the test
        // build of a cold CI run: 287 s with a `-p` list, 233 s with `--bins` alone, 55 s with
        // `--bins --tests` (only the binaries `cargo test` does not build itself; nothing when
        // they are fresh).
        cmd.current_dir(workspace()).args([
            "build",
            "--workspace",
            "--bins",
            "--tests",
            "--locked",
        ]);
        if dir.file_name().is_some_and(|n| n == "release") {
            cmd.arg("--release");
        }
        let status = cmd.status().expect("running cargo build");
        assert!(status.success(), "building the pipeline binaries failed");
        for b in [
            "estimator-run",
            "sensor-emulator",
            "monitor",
            "pipeline-tool",
            "pipeline-launch",
            "soak",
            "tracker-run",
            "recorder",
            "gateway",
            "estimator",
        ] {
            assert!(dir.join(b).exists(), "{} missing", dir.join(b).display());
        }
        dir
    })
}

pub fn bin(name: &str) -> PathBuf {
    binaries().join(name)
}

/// A run id of its own for one test (the tag names the test; the pid the test process).
pub fn run_id(tag: &str) -> RunId {
    RunId::new(&format!("t{}-{tag}", std::process::id())).expect("a valid run id")
}

/// The services of the run that still exist.
pub fn services_of(run: &RunId) -> Vec<String> {
    services_left(run)
}

/// `env CARGO_TARGET_DIR=.. bash launch/SCRIPT --no-build --profile P` as the arguments of
/// `env`: a launch script run on the binaries [`binaries`] built, without rebuilding.
pub fn script_argv(script: &str) -> Vec<String> {
    let bins = binaries();
    let profile = bins.file_name().expect("profile dir").to_string_lossy();
    let target = bins.parent().expect("target dir");
    vec![
        format!("CARGO_TARGET_DIR={}", target.display()),
        "bash".into(),
        workspace()
            .join("launch")
            .join(script)
            .display()
            .to_string(),
        "--no-build".into(),
        "--profile".into(),
        profile.into_owned(),
    ]
}

/// `&str`s as owned arguments.
pub fn strings(args: &[&str]) -> Vec<String> {
    args.iter().map(|a| a.to_string()).collect()
}

/// A pipeline being specified: a spec with its own run id, a temporary out directory and the
/// freshly built binaries, the monitor told to give up after 100 s.
pub struct TestRun {
    pub spec: PipelineSpec,
    out: tempfile::TempDir,
}

impl TestRun {
    pub fn new(tag: &str) -> Self {
        let out = tempfile::tempdir().expect("temp dir");
        let mut spec = PipelineSpec::new(run_id(tag), out.path(), binaries());
        spec.monitor_args = ["--quiet", "--timeout-s", "100"].map(String::from).to_vec();
        spec.timeouts.emulator = Some(LONG);
        spec.timeouts.monitor = LONG;
        Self { spec, out }
    }

    pub fn out_dir(&self) -> &Path {
        self.out.path()
    }

    /// Adds an estimator, expected to answer every radar sample (set `expected` to false for
    /// one that will not).
    pub fn estimator(&mut self, name: &str, algo: Algo) -> &mut EstimatorSpec {
        self.spec.estimators.push(EstimatorSpec::new(name, algo));
        self.spec.estimators.last_mut().expect("just pushed")
    }

    /// Sets the arguments of every estimator (the launcher adds algo, name and run id).
    pub fn estimator_args(&mut self, args: &[&str]) {
        self.spec.estimator_args = strings(args);
    }

    /// Sets the emulator's arguments (the launcher adds run id and subscriber count).
    pub fn emulator(&mut self, args: &[&str]) {
        self.spec.emulator_args = strings(args);
    }

    /// Starts monitor, estimators and emulator in the launcher's order.
    pub fn start(self) -> TestPipeline {
        let pipeline = Pipeline::start(self.spec).expect("starting the pipeline");
        TestPipeline {
            pipeline,
            _out: self.out,
        }
    }

    /// No process yet (the test spawns its own through the launcher).
    pub fn bare(self) -> TestPipeline {
        let pipeline = Pipeline::new(self.spec).expect("creating the pipeline");
        TestPipeline {
            pipeline,
            _out: self.out,
        }
    }
}

/// A running pipeline of a test: the launcher's guard (dereferences to it), then its out
/// directory, removed after the processes are stopped and the run is cleaned.
pub struct TestPipeline {
    pipeline: Pipeline,
    _out: tempfile::TempDir,
}

impl Deref for TestPipeline {
    type Target = Pipeline;
    fn deref(&self) -> &Pipeline {
        &self.pipeline
    }
}

impl DerefMut for TestPipeline {
    fn deref_mut(&mut self) -> &mut Pipeline {
        &mut self.pipeline
    }
}

impl TestPipeline {
    /// Runs the launcher's stop order and panics, with every failure and the logs, unless every
    /// process ended cleanly and the monitor judged the report complete.
    pub fn finish_ok(&mut self) -> Outcome {
        let outcome = self.pipeline.finish();
        if !outcome.ok() {
            let logs: Vec<String> = [MONITOR, EMULATOR]
                .into_iter()
                .map(String::from)
                .chain(outcome.estimators.iter().map(|(l, _)| l.clone()))
                .map(|l| format!("--- {l}:\n{}", self.pipeline.log(&l)))
                .collect();
            panic!("{:?}\n{}", outcome.failures(), logs.join("\n"));
        }
        outcome
    }

    /// Waits for `label` to exit by itself; its exit code (panics after [`LONG`]).
    pub fn wait_code(&mut self, label: &str) -> i32 {
        let status = self
            .pipeline
            .wait(label, LONG)
            .unwrap_or_else(|e| panic!("{e}"));
        status.code().unwrap_or(-1)
    }

    /// SIGTERM to `label`; its exit code.
    pub fn stop_code(&mut self, label: &str) -> i32 {
        let status = self.pipeline.stop(label).unwrap_or_else(|e| panic!("{e}"));
        status.code().unwrap_or(-1)
    }

    pub fn report(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.out_dir().join("report.json"))
            .expect("report.json written");
        serde_json::from_str(&text).expect("report.json is JSON")
    }
}

/// RMS and max of the errors of an offline run (same definitions as the monitor).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OfflineErrors {
    pub samples: u64,
    pub rms_pos_m: f64,
    pub rms_v_mps: f64,
    pub rms_psi_deg: f64,
    pub max_pos_m: f64,
}

/// Runs `algo` offline over exactly what the emulator publishes for `scenario` (truth at 1e-4 s
/// sampled at `rate_hz`, `noise` with `seed`, `samples` radar instants from t = 0), with the
/// configuration `estimator-run` uses, and returns its errors.
pub fn offline_errors(
    algo: Algo,
    scenario: &str,
    rate_hz: f64,
    samples: u64,
    noise: NoiseSpec,
    seed: u64,
) -> OfflineErrors {
    let scenario = Scenario::builtin(scenario).expect("scenario");
    let period_s = 1.0 / rate_hz;
    let cfg = EstimatorConfig {
        dt_s: 1e-4,
        radar: estimator_core::estimate::RadarHints::new(period_s, 0.1),
        ..EstimatorConfig::default()
    };
    let mut est = registry::build(algo, &cfg).expect("estimator available");
    est.reset(&scenario.init_state(), 0.0);
    let mut stepper = TruthStepper::new(&scenario, 1e-4, 1.0).unwrap();
    let mut rng = RadarNoise::new(noise, period_s, seed).unwrap();
    let per = (period_s / 1e-4).round() as u64;
    let (mut sp, mut sv, mut spsi, mut maxp) = (0.0, 0.0, 0.0, 0.0f64);
    let mut truth = stepper.next_sample();
    for k in 0..samples {
        if k > 0 {
            for _ in 0..per {
                truth = stepper.next_sample();
            }
        }
        let meas = rng
            .measure(truth.state.x_m, truth.state.y_m, truth.dropout)
            .map(|(x, y)| Position::new(x, y));
        let e = est.step_to(truth.t_s, meas);
        let dp = (e.state.x_m - truth.state.x_m).hypot(e.state.y_m - truth.state.y_m);
        let dv = e.state.v_mps - truth.state.v_mps;
        let dpsi = wrap_pi_rad(e.state.psi_rad - truth.state.psi_rad).to_degrees();
        sp += dp * dp;
        sv += dv * dv;
        spsi += dpsi * dpsi;
        maxp = maxp.max(dp);
    }
    let n = samples as f64;
    OfflineErrors {
        samples,
        rms_pos_m: (sp / n).sqrt(),
        rms_v_mps: (sv / n).sqrt(),
        rms_psi_deg: (spsi / n).sqrt(),
        max_pos_m: maxp,
    }
}
