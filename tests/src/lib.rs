//! Helpers of the integration tests in `tests/tests/`: building and locating the real binaries,
//! a [`Pipeline`] guard that starts processes and always stops them and removes the run's iceoryx2
//! resources (even when a test fails), and the offline reference run of an estimator over the
//! same truth and noise as the emulator.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use estimator_core::estimate::{Algo, Position};
use estimator_core::registry::{self, EstimatorConfig};
use vehicle::angle::wrap_pi_rad;
use vehicle::noise::{NoiseSpec, RadarNoise};
use vehicle::scenario::{Scenario, TruthStepper};

/// The target profile directory the test binary lives in (`target/debug` under `cargo test`).
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    // target/<profile>/deps/<test>  ->  target/<profile>
    exe.parent()
        .and_then(Path::parent)
        .expect("target profile dir")
        .to_path_buf()
}

/// Builds the pipeline binaries once per test process (same profile as the tests) and returns
/// the directory holding them.
pub fn binaries() -> &'static Path {
    static BUILT: OnceLock<PathBuf> = OnceLock::new();
    BUILT.get_or_init(|| {
        let dir = bin_dir();
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let workspace = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
        let mut cmd = Command::new(cargo);
        cmd.current_dir(workspace).args([
            "build",
            "-p",
            "estimator-run",
            "-p",
            "sensor-emulator",
            "-p",
            "monitor",
            "-p",
            "pipeline-ops",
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
            "soak",
        ] {
            assert!(dir.join(b).exists(), "{} missing", dir.join(b).display());
        }
        dir
    })
}

pub fn bin(name: &str) -> PathBuf {
    binaries().join(name)
}

/// A unique run id for one test.
pub fn run_id(tag: &str) -> String {
    format!("t{}-{tag}", std::process::id())
}

/// The services of the run that still exist (via `pipeline-tool services`).
pub fn services_of(run_id: &str) -> Vec<String> {
    let out = Command::new(bin("pipeline-tool"))
        .args(["services", "--run-id", run_id])
        .output()
        .expect("pipeline-tool services");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(str::to_string)
        .collect()
}

/// Processes of one run. Dropping it stops every process still alive (SIGTERM, then SIGKILL)
/// and removes the run's stale iceoryx2 resources.
pub struct Pipeline {
    pub run_id: String,
    pub out: tempfile::TempDir,
    children: Vec<(String, Child)>,
}

impl Pipeline {
    pub fn new(tag: &str) -> Self {
        let run_id = run_id(tag);
        let _ = Command::new(bin("pipeline-tool"))
            .args(["clean", "--run-id", &run_id])
            .output();
        Self {
            run_id,
            out: tempfile::tempdir().expect("temp dir"),
            children: Vec::new(),
        }
    }

    pub fn out_dir(&self) -> &Path {
        self.out.path()
    }

    /// Starts `binary args...` with stdout/stderr into `<out>/<label>.stdout|.log`.
    pub fn spawn(&mut self, label: &str, binary: &str, args: &[&str]) {
        let stdout = std::fs::File::create(self.out_dir().join(format!("{label}.stdout"))).unwrap();
        let stderr = std::fs::File::create(self.out_dir().join(format!("{label}.log"))).unwrap();
        let child = Command::new(bin(binary))
            .args(args)
            .stdout(Stdio::from(stdout))
            .stderr(Stdio::from(stderr))
            .spawn()
            .unwrap_or_else(|e| panic!("starting {binary}: {e}"));
        self.children.push((label.to_string(), child));
    }

    pub fn log(&self, label: &str) -> String {
        std::fs::read_to_string(self.out_dir().join(format!("{label}.log"))).unwrap_or_default()
    }

    fn child(&mut self, label: &str) -> &mut Child {
        &mut self
            .children
            .iter_mut()
            .find(|(l, _)| l == label)
            .unwrap_or_else(|| panic!("no process '{label}'"))
            .1
    }

    /// Waits for `label` to exit by itself; returns its exit code (panics after `timeout`).
    pub fn wait(&mut self, label: &str, timeout: Duration) -> i32 {
        let since = Instant::now();
        loop {
            if let Some(status) = self.child(label).try_wait().unwrap() {
                return status.code().unwrap_or(-1);
            }
            assert!(
                since.elapsed() < timeout,
                "'{label}' did not exit within {timeout:?}; log:\n{}",
                self.log(label)
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Sends `signal` to `label`.
    pub fn signal(&mut self, label: &str, signal: i32) {
        let pid = self.child(label).id() as i32;
        // SAFETY: kill() with a pid we started and still own (not yet reaped).
        unsafe {
            libc::kill(pid, signal);
        }
    }

    /// SIGTERM, then waits for the exit code.
    pub fn stop(&mut self, label: &str) -> i32 {
        self.signal(label, libc::SIGTERM);
        self.wait(label, Duration::from_secs(10))
    }

    pub fn report(&self) -> serde_json::Value {
        let text = std::fs::read_to_string(self.out_dir().join("report.json"))
            .expect("report.json written");
        serde_json::from_str(&text).expect("report.json is JSON")
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        for (_, child) in &mut self.children {
            if child.try_wait().ok().flatten().is_none() {
                // SAFETY: as in `signal`.
                unsafe {
                    libc::kill(child.id() as i32, libc::SIGTERM);
                }
            }
        }
        for (_, child) in &mut self.children {
            let since = Instant::now();
            while child.try_wait().ok().flatten().is_none() {
                if since.elapsed() > Duration::from_secs(3) {
                    let _ = child.kill();
                    let _ = child.wait();
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
        }
        let _ = Command::new(bin("pipeline-tool"))
            .args(["clean", "--run-id", &self.run_id])
            .output();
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
