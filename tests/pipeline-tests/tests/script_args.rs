//! Every shell script of `launch/` and `bench/peers/` has its arguments checked first: a bad
//! argument list exits with code 2 and a message on stderr naming the flag, before any directory
//! is created or any process of a run starts. A script checks what is its own (its loop counts,
//! its files); what the Rust binaries own (the estimators, algorithm names, wait modes, scenarios,
//! scenes, every `pipeline-launch` flag of `run.sh`) is checked by the real binaries:
//! `pipeline-launch` (run.sh execs it; the other scripts call `pipeline-launch --check-only`) and
//! the `soak` supervisor.
//!
//! The scripts are copied into a temporary project root (`launch/*.sh`, `launch/lib/*.sh`,
//! `bench/peers/*.sh`), so the `out/` and venv directories they would create land there and a
//! snapshot of the whole tree before and after shows that nothing was created. The root's
//! `target/release` and `target/debug` (the scripts' `CARGO_TARGET_DIR`) hold wrappers of the
//! workspace's real binaries ([`pipeline_tests::binaries`]) that leave a mark, so every binary
//! that starts is seen: a refused argument list may start the one binary that checks it, never a
//! process of the run. `cargo` and `python3` are replaced on PATH by stubs that leave a mark and
//! fail (the cargo stub succeeds, doing nothing, under `STUB_CARGO_OK=1`: a script's build step),
//! so a build, a venv or a pip install that starts is seen too.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::BTreeSet;
use std::fs;
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// A copy of the project's scripts in a temporary root, with wrappers of the real binaries (or
/// none), plus stubs for cargo and python3.
struct Sandbox {
    root: tempfile::TempDir,
    stubs: tempfile::TempDir,
}

const STUBBED: [&str; 3] = ["cargo", "python3", "pip"];

/// The workspace binaries the scripts start.
const WRAPPED: [&str; 10] = [
    "estimator-run",
    "tracker-run",
    "sensor-emulator",
    "monitor",
    "pipeline-tool",
    "pipeline-launch",
    "soak",
    "recorder",
    "gateway",
    "estimator",
];

fn write_script(path: &Path, text: &str) {
    fs::write(path, text).unwrap();
    fs::set_permissions(path, fs::Permissions::from_mode(0o755)).unwrap();
}

impl Sandbox {
    /// The scripts with the real binaries behind marking wrappers.
    fn new() -> Self {
        Self::with(true)
    }

    /// The scripts without any binary (a script with good arguments stops at the missing one).
    fn without_binaries() -> Self {
        Self::with(false)
    }

    fn with(binaries: bool) -> Self {
        let src = Path::new(env!("CARGO_MANIFEST_DIR"))
            .ancestors()
            .nth(2)
            .unwrap();
        let root = tempfile::tempdir().unwrap();
        for dir in ["launch", "launch/lib", "bench/peers"] {
            fs::create_dir_all(root.path().join(dir)).unwrap();
            for entry in fs::read_dir(src.join(dir)).unwrap() {
                let path = entry.unwrap().path();
                if path.extension().is_some_and(|e| e == "sh") {
                    fs::copy(&path, root.path().join(dir).join(path.file_name().unwrap())).unwrap();
                }
            }
        }
        let stubs = tempfile::tempdir().unwrap();
        fs::create_dir(stubs.path().join("bin")).unwrap();
        fs::create_dir(stubs.path().join("marks")).unwrap();
        fs::create_dir(stubs.path().join("tmp")).unwrap();
        let marks = stubs.path().join("marks");
        for name in STUBBED {
            let ok = if name == "cargo" {
                "[ \"$STUB_CARGO_OK\" = 1 ] && exit 0\n"
            } else {
                ""
            };
            write_script(
                &stubs.path().join("bin").join(name),
                &format!(
                    "#!/bin/sh\ntouch '{}/{name}'\n{ok}echo 'stub {name}: refusing to run' >&2\nexit 1\n",
                    marks.display()
                ),
            );
        }
        if binaries {
            let real = pipeline_tests::binaries();
            for profile in ["release", "debug"] {
                let dir = root.path().join("target").join(profile);
                fs::create_dir_all(&dir).unwrap();
                for name in WRAPPED {
                    write_script(
                        &dir.join(name),
                        &format!(
                            "#!/bin/sh\ntouch '{}/{name}'\nexec '{}' \"$@\"\n",
                            marks.display(),
                            real.join(name).display()
                        ),
                    );
                }
            }
        }
        Sandbox { root, stubs }
    }

    fn root(&self) -> &Path {
        self.root.path()
    }

    /// Runs `bash ROOT/SCRIPT ARGS` with cwd ROOT, the stubs first on PATH, the cargo target
    /// directory inside ROOT (so a real one is never touched) and TMPDIR outside it (a build
    /// log).
    fn run(&self, script: &str, args: &[&str], env: &[(&str, &str)]) -> Output {
        let path = format!(
            "{}:{}",
            self.stubs.path().join("bin").display(),
            std::env::var("PATH").unwrap_or_default()
        );
        let mut cmd = Command::new("bash");
        cmd.arg(self.root().join(script))
            .args(args)
            .current_dir(self.root())
            .env("PATH", path)
            .env("CARGO_TARGET_DIR", self.root().join("target"))
            .env("TMPDIR", self.stubs.path().join("tmp"))
            .env_remove("STUB_CARGO_OK")
            .env_remove("PEERS_VENV")
            .env_remove("PEER_RATES")
            .env_remove("PEER_RUNS");
        for (k, v) in env {
            cmd.env(k, v);
        }
        cmd.output().unwrap()
    }

    /// Every path under ROOT (files and directories).
    fn snapshot(&self) -> BTreeSet<PathBuf> {
        fn walk(dir: &Path, base: &Path, out: &mut BTreeSet<PathBuf>) {
            for entry in fs::read_dir(dir).unwrap() {
                let path = entry.unwrap().path();
                out.insert(path.strip_prefix(base).unwrap().to_path_buf());
                if path.is_dir() && !path.is_symlink() {
                    walk(&path, base, out);
                }
            }
        }
        let mut out = BTreeSet::new();
        walk(self.root(), self.root(), &mut out);
        out
    }

    /// Which stubs and binaries were started.
    fn marks(&self) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(self.stubs.path().join("marks"))
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    fn clear_marks(&self) {
        for name in STUBBED.iter().chain(&WRAPPED) {
            let _ = fs::remove_file(self.stubs.path().join("marks").join(name));
        }
    }
}

/// A bad argument list: the flag the message must name, and who says it when not the
/// [`Check`]'s speaker.
struct Bad<'a> {
    args: Vec<String>,
    env: Vec<(&'a str, &'a str)>,
    names: &'a str,
    by: Option<&'a str>,
}

fn bad<'a>(args: &[&str], names: &'a str) -> Bad<'a> {
    Bad {
        args: args.iter().map(|s| s.to_string()).collect(),
        env: vec![],
        names,
        by: None,
    }
}

impl<'a> Bad<'a> {
    /// The message comes from `who` (e.g. the script itself for one of its own flags).
    fn by(mut self, who: &'a str) -> Self {
        self.by = Some(who);
        self
    }
}

/// How a script is run for [`check_all`]: the arguments before every case's, who speaks the
/// refusal (the stderr must contain it: `SCRIPT:`, or the binary the script execs), and which
/// stubs and binaries may start (a build's stub, the binary that checks).
struct Check<'a> {
    script: &'a str,
    prefix: &'a [&'a str],
    env: &'a [(&'a str, &'a str)],
    speaker: &'a str,
    may_start: &'a [&'a str],
}

impl<'a> Check<'a> {
    fn new(
        script: &'a str,
        prefix: &'a [&'a str],
        speaker: &'a str,
        may_start: &'a [&'a str],
    ) -> Self {
        Check {
            script,
            prefix,
            env: &[],
            speaker,
            may_start,
        }
    }

    /// The same with the build step run (the cargo stub succeeds) and allowed.
    fn building(mut self, may_start: &'a [&'a str]) -> Self {
        self.env = &[("STUB_CARGO_OK", "1")];
        self.may_start = may_start;
        self
    }
}

fn long(n: usize) -> String {
    "a".repeat(n)
}

/// Runs every case and collects the failures (all of them, not just the first).
fn check_all(sb: &Sandbox, check: &Check, cases: &[Bad]) {
    let script = check.script;
    let mut failures = Vec::new();
    for case in cases {
        let mut args: Vec<&str> = check.prefix.to_vec();
        args.extend(case.args.iter().map(String::as_str));
        let mut env = case.env.clone();
        env.extend_from_slice(check.env);
        let label = case.by.unwrap_or(check.speaker);
        let before = sb.snapshot();
        sb.clear_marks();
        let out = sb.run(script, &args, &env);
        let stderr = String::from_utf8_lossy(&out.stderr);
        let after = sb.snapshot();
        let what = format!("{script} {args:?} env {env:?}");
        if out.status.code() != Some(2) {
            failures.push(format!(
                "{what}: exit {:?}, stderr:\n{stderr}",
                out.status.code()
            ));
        }
        if !stderr.contains(case.names) {
            failures.push(format!(
                "{what}: stderr does not name '{}':\n{stderr}",
                case.names
            ));
        }
        if !stderr.contains(label) {
            failures.push(format!(
                "{what}: stderr does not come from '{label}':\n{stderr}"
            ));
        }
        let created: Vec<_> = after.difference(&before).collect();
        if !created.is_empty() {
            failures.push(format!("{what}: created {created:?}"));
        }
        let started: Vec<String> = sb
            .marks()
            .into_iter()
            .filter(|m| !check.may_start.contains(&m.as_str()))
            .collect();
        if !started.is_empty() {
            failures.push(format!("{what}: started {started:?}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}

/// Cases every pipeline script shares: run ids, numbers, names.
fn run_id_cases<'a>() -> Vec<Bad<'a>> {
    let l300 = long(300);
    let l33 = long(33);
    vec![
        bad(&["--run-id"], "--run-id"),
        bad(&["--run-id", "../../../x"], "--run-id"),
        bad(&["--run-id", "a/b"], "--run-id"),
        bad(&["--run-id", "a b"], "--run-id"),
        bad(&["--run-id", ".."], "--run-id"),
        bad(&["--run-id", "."], "--run-id"),
        bad(&["--run-id", "a..b"], "--run-id"),
        bad(&["--run-id", "a.b"], "--run-id"),
        bad(&["--run-id", ""], "--run-id"),
        bad(&["--run-id", &l300], "--run-id"),
        bad(&["--run-id", &l33], "--run-id"),
    ]
}

fn estimator_cases<'a>() -> Vec<Bad<'a>> {
    let name40 = format!("{}=ekf", long(40));
    let name32 = format!("{}=ekf", long(32));
    vec![
        bad(&["--estimators"], "--estimators"),
        bad(&["--estimators", "nosuch"], "--estimators"),
        bad(&["--estimators", "x="], "--estimators"),
        bad(&["--estimators", "=ekf"], "--estimators"),
        bad(&["--estimators", &name40], "--estimators"),
        bad(&["--estimators", &name32], "--estimators"),
        bad(&["--estimators", "ekf,ekf"], "--estimators"),
        bad(&["--estimators", "a=ekf,a=imm"], "--estimators"),
        bad(&["--estimators", "ekf,"], "--estimators"),
        bad(&["--estimators", ",ekf"], "--estimators"),
        bad(&["--estimators", "ekf,,imm"], "--estimators"),
        bad(&["--estimators", "a/b=ekf"], "--estimators"),
        bad(&["--estimators", "..=ekf"], "--estimators"),
        bad(&["--estimators", "a b=ekf"], "--estimators"),
        bad(&["--estimators", "a=b=ekf"], "--estimators"),
        bad(&["--estimators", "EKF"], "--estimators"),
    ]
}

fn rate_cases<'a>() -> Vec<Bad<'a>> {
    vec![
        bad(&["--rate-hz"], "--rate-hz"),
        bad(&["--rate-hz", "0"], "--rate-hz"),
        bad(&["--rate-hz", "-5"], "--rate-hz"),
        bad(&["--rate-hz", "abc"], "--rate-hz"),
        bad(&["--rate-hz", "nan"], "--rate-hz"),
        bad(&["--rate-hz", "inf"], "--rate-hz"),
        bad(&["--rate-hz", "1e999"], "--rate-hz"),
        bad(&["--rate-hz", "100Hz"], "--rate-hz"),
        bad(&["--rate-hz", "0x10"], "--rate-hz"),
        bad(&["--rate-hz", "10001"], "--rate-hz"),
        bad(&["--rate-hz", "1 000"], "--rate-hz"),
    ]
}

#[test]
fn run_sh_refuses_bad_arguments_before_doing_anything() {
    let sb = Sandbox::new();
    let csv = sb.root().join("launch/run.sh"); // an existing file, as a stand-in CSV
    let csv = csv.to_str().unwrap();
    let out_given = sb.root().join("given-out");
    let out_given = out_given.to_str().unwrap();
    let mut cases = vec![
        bad(&["--scenario"], "--scenario"),
        bad(&["--scenario", "nosuch"], "--scenario"),
        bad(
            &["--scenario", "/no/such/file.json#lane_change"],
            "--scenario",
        ),
        bad(&["--scenario", "--duration", "1"], "--scenario"),
        bad(&["--duration"], "--duration"),
        bad(&["--duration", "-1"], "--duration"),
        bad(&["--duration", "0"], "--duration"),
        bad(&["--duration", "86401"], "--duration"),
        bad(&["--duration", "1s"], "--duration"),
        bad(&["--dt", "1"], "--dt"),
        bad(&["--dt", "1e-7"], "--dt"),
        bad(&["--seed", "-1"], "--seed"),
        bad(&["--seed", "1.5"], "--seed"),
        bad(&["--seed", "99999999999999999999"], "--seed"),
        bad(&["--noise", "loud"], "--noise"),
        bad(&["--noise-std", "-0.1"], "--noise-std"),
        bad(&["--noise-std", "101"], "--noise-std"),
        bad(&["--wait", "busy"], "--wait"),
        bad(&["--cpu-estimators", "100000"], "--cpu-estimators"),
        bad(&["--cpu-monitor", "-1"], "--cpu-monitor"),
        bad(&["--cpu-emulator", "x"], "--cpu-emulator"),
        bad(&["--rt-priority", "0"], "--rt-priority"),
        bad(&["--rt-priority", "100"], "--rt-priority"),
        bad(&["--rt-priority"], "--rt-priority"),
        bad(&["--profile", "fast"], "--profile").by("run.sh:"),
        bad(&["--profile"], "--profile").by("run.sh:"),
        bad(&["--csv", "/no/such.csv", "--init", "0,0,10,0"], "--csv"),
        bad(&["--csv", csv], "--csv"),
        bad(&["--init", "1,2,3"], "--init"),
        bad(&["--init", "1,2,3,nan"], "--init"),
        bad(&["--out"], "--out"),
        bad(&["--out", csv], "--out"),
        bad(&["--out", out_given, "--rate-hz", "0"], "--rate-hz"),
        bad(
            &["--out", out_given, "--estimators", "ekf,ekf"],
            "--estimators",
        ),
        bad(&["--bogus"], "--bogus"),
        bad(&["stray"], "stray"),
        // stdout is a pipe here: no terminal for the dashboard.
        bad(&["--tui"], "--tui"),
        bad(&["--duration", "1", "--tui"], "--tui"),
        bad(&["--tui", "--rate-hz", "0"], "--rate-hz"),
        bad(&["--tui=yes"], "--tui"),
        bad(&["--check-only", "--duration", "0"], "--duration"),
        // scale-N: N = 100..10000 at the scene's own rate, 1..100000 with --scene-rate-hz.
        bad(&["--scene", "scale-1"], "scale-N"),
        bad(&["--scene", "scale-10001"], "scale-N"),
        bad(&["--check-only", "--scene", "scale-100001"], "scale-N"),
        bad(
            &["--scene", "scale-100001", "--scene-rate-hz", "10"],
            "scale-N",
        ),
        // The rules between flags.
        bad(
            &["--scene", "crossing", "--csv", csv, "--init", "0,0,10,0"],
            "--csv",
        ),
        bad(&["--scene", "crossing", "--wait", "spin"], "--wait"),
        bad(&["--scene-rate-hz", "10"], "--scene-rate-hz"),
        bad(
            &["--scene", "crossing", "--scene-rate-hz", "0"],
            "--scene-rate-hz",
        ),
        bad(
            &["--scene", "crossing", "--scene-rate-hz", "1001"],
            "--scene-rate-hz",
        ),
        bad(&["--scene", "nosuch"], "--scene"),
        bad(
            &["--scene", "crossing", "--tracker-algo", "nosuch"],
            "--trackers", // --tracker-algo is its alias: clap names the flag
        ),
        bad(
            &["--scene", "crossing", "--trackers", "a=imm,a=ekf"],
            "--trackers",
        ),
        bad(&["--tracker-threads", "0"], "--tracker-threads"),
        bad(&["--tracker-threads", "257"], "--tracker-threads"),
        bad(&["--foxglove-port", "8765"], "--foxglove-port"),
        bad(&["--foxglove", "--foxglove-port", "0"], "--foxglove-port"),
        bad(&["--histogram", "/no/such/dir/h.txt"], "--histogram"),
        bad(&["--histogram", "/"], "--histogram"),
        bad(&["--record", "/no/such/dir/r.mcap"], "--record"),
        bad(
            &["--config", "/no/such/pipeline.toml"],
            "/no/such/pipeline.toml",
        ),
    ];
    cases.extend(run_id_cases());
    cases.extend(estimator_cases());
    cases.extend(rate_cases());
    // pipeline-launch refuses them (run.sh execs it, so the message is its own: clap's
    // "error: ..." or "pipeline-launch: error: ..."); with --no-build and after the (stubbed)
    // build.
    let check = Check::new(
        "launch/run.sh",
        &["--no-build"],
        "error:",
        &["pipeline-launch"],
    );
    check_all(&sb, &check, &cases);
    let check =
        Check::new("launch/run.sh", &[], "error:", &[]).building(&["cargo", "pipeline-launch"]);
    check_all(&sb, &check, &cases);
}

#[test]
fn bench_latency_sh_refuses_bad_arguments_before_doing_anything() {
    let sb = Sandbox::new();
    let mut cases = vec![
        bad(&["--samples"], "--samples"),
        bad(&["--samples", "1"], "--samples"),
        bad(&["--samples", "1e4"], "--samples"),
        bad(&["--samples", "x"], "--samples"),
        bad(&["--samples", "1000000", "--rate-hz", "1"], "--samples"),
        bad(&["--scenario"], "--scenario"),
        bad(&["--scenario", "nosuch"], "--scenario"),
        bad(&["--wait", "x"], "--wait"),
        bad(&["--cpu-a", "100000"], "--cpu-a"),
        bad(&["--cpu-b", "-1"], "--cpu-b"),
        bad(&["--json", "/no/such/dir/x.json"], "--json"),
        bad(&["--json"], "--json"),
        bad(&["--out"], "--out"),
        bad(&["--rt-priority", "0"], "--rt-priority"),
        bad(&["--run-id", "x"], "--run-id"), // not an option of this script
    ];
    cases.extend(estimator_cases());
    cases.extend(rate_cases());
    // The script's own flags by itself; --scenario, --estimators, --wait by
    // pipeline-launch --check-only (the script says so).
    let speaker = "bench-latency.sh:";
    let check = Check::new(
        "launch/bench-latency.sh",
        &["--no-build"],
        speaker,
        &["pipeline-launch"],
    );
    check_all(&sb, &check, &cases);
    let check = Check::new("launch/bench-latency.sh", &[], speaker, &[])
        .building(&["cargo", "pipeline-launch"]);
    check_all(&sb, &check, &cases);
}

#[test]
fn soak_sh_refuses_bad_arguments_before_doing_anything() {
    let sb = Sandbox::new();
    let mut cases = vec![
        bad(&["--minutes"], "--minutes"),
        bad(&["--minutes", "0"], "--minutes"),
        bad(&["--minutes", "x"], "--minutes"),
        bad(&["--minutes", "1441"], "--minutes"),
        bad(&["--swap-every", "-1"], "--swap-every"),
        bad(&["--estimators"], "--estimators"),
        bad(&["--estimators", "nosuch"], "--estimators"),
        bad(&["--estimators", "a=ekf"], "--estimators"),
        bad(&["--estimators", "ekf,"], "--estimators"),
        bad(&["--faults", "-1"], "--faults"),
        bad(&["--faults", "2.5"], "--faults"),
        bad(&["--inject", "boom@1"], "--inject"),
        bad(&["--inject", "nan@x"], "--inject"),
        bad(&["--inject", "silence@5-1"], "--inject"),
        bad(&["--inject", "silence@5"], "--inject"),
        bad(&["--crash-monitor-at", "1,x"], "--crash-monitor-at"),
        bad(&["--crash-estimator-at", "-3"], "--crash-estimator-at"),
        bad(&["--rss-growth-limit-kib", "x"], "--rss-growth-limit-kib"),
        bad(&["--seed", "-1"], "--seed"),
        bad(&["--rt-priority", "100"], "--rt-priority"),
        bad(&["--profile", "x"], "--profile"),
        bad(&["--json", "/no/such/dir/x.json"], "--json"),
        bad(&["--slot", "a b"], "--slot"),
        bad(&["--scenario", "nosuch"], "--scenario"),
        bad(&["--noise", "x"], "--noise"),
        bad(&["--out"], "--out"),
        bad(&["--no-such-flag", "1"], "--no-such-flag"),
    ];
    cases.extend(run_id_cases());
    cases.extend(rate_cases());
    // --estimators, --scenario and --noise by the soak supervisor (the script says so).
    let check = Check::new("launch/soak.sh", &["--no-build"], "soak.sh:", &["soak"]);
    check_all(&sb, &check, &cases);
    let check = Check::new("launch/soak.sh", &[], "soak.sh:", &[]).building(&["cargo", "soak"]);
    check_all(&sb, &check, &cases);
}

#[test]
fn live_sh_refuses_bad_arguments_before_doing_anything() {
    let sb = Sandbox::new();
    let mut cases = vec![
        bad(&["--scenario"], "--scenario"),
        bad(&["--scenario", "nosuch"], "--scenario"),
        bad(&["--noise-std", "-1"], "--noise-std"),
        bad(&["--noise-std"], "--noise-std"),
        bad(&["--kind", "ukf"], "--kind"),
        bad(&["--duration", "0"], "--duration"),
        bad(&["--duration", "-1"], "--duration"),
        bad(&["--estimators", "filterpy-ekf=ekf"], "--estimators"),
        bad(&["--run-id", "x"], "--run-id"), // not an option of this script
    ];
    cases.extend(estimator_cases());
    cases.extend(rate_cases());
    // It always builds (the stub), then pipeline-launch --check-only, before the venv.
    let check = Check::new("bench/peers/live.sh", &[], "live.sh:", &[])
        .building(&["cargo", "pipeline-launch"]);
    check_all(&sb, &check, &cases);
}

#[test]
fn peers_run_sh_refuses_bad_arguments_before_doing_anything() {
    let sb = Sandbox::without_binaries();
    let mut env_runs = bad(&[], "PEER_RUNS");
    env_runs.env = vec![("PEER_RUNS", "abc")];
    let mut env_rates = bad(&[], "PEER_RATES");
    env_rates.env = vec![("PEER_RATES", "10,nan")];
    let cases = vec![
        bad(&["--runs"], "--runs"),
        bad(&["--runs", "0"], "--runs"),
        bad(&["--runs", "x"], "--runs"),
        bad(&["--rates"], "--rates"),
        bad(&["--rates", "0"], "--rates"),
        bad(&["--rates", "10,,20"], "--rates"),
        bad(&["--rates", "10,inf"], "--rates"),
        bad(&["--bogus"], "--bogus"),
        env_runs,
        env_rates,
    ];
    check_all(
        &sb,
        &Check::new("bench/peers/run.sh", &[], "run.sh:", &[]),
        &cases,
    );
}

/// tui-demo.sh checks its own flags and has `run.sh --check-only` (pipeline-launch) check the
/// rest (pipeline-launch's message, then its own), all before tmux or a directory.
#[test]
fn tui_demo_and_gen_docs_refuse_bad_arguments() {
    let sb = Sandbox::new();
    let mut cases = vec![
        bad(&["--end"], "--end"),
        bad(&["--end", "later"], "--end"),
        bad(&["--cols", "5"], "--cols"),
        bad(&["--rows", "x"], "--rows"),
        bad(&["--capture-after", "0"], "--capture-after"),
        bad(&["--duration", "-1"], "--duration"),
        bad(&["--run-id", "../x"], "--run-id"),
        bad(&["--run-id"], "--run-id"),
        bad(&["--out"], "--out"),
        bad(&["--rate-hz", "0"], "--rate-hz"),
        bad(&["--bogus"], "--bogus"),
        bad(&["--duration", "1", "stray"], "stray"),
    ];
    cases.extend(estimator_cases());
    let speaker = "tui-demo.sh:";
    let check = Check::new(
        "launch/tui-demo.sh",
        &["--no-build"],
        speaker,
        &["pipeline-launch"],
    );
    check_all(&sb, &check, &cases);
    let check =
        Check::new("launch/tui-demo.sh", &[], speaker, &[]).building(&["cargo", "pipeline-launch"]);
    check_all(&sb, &check, &cases);
    check_all(
        &sb,
        &Check::new("launch/gen-docs.sh", &[], "gen-docs.sh:", &[]),
        &[bad(&["--bogus"], "--bogus")],
    );
}

#[test]
fn test_sh_refuses_an_empty_argument() {
    let sb = Sandbox::without_binaries();
    check_all(
        &sb,
        &Check::new("launch/test.sh", &[], "test.sh:", &[]),
        &[bad(&["--release", ""], "empty")],
    );
}

/// Good arguments pass the checks: run.sh --check-only exits 0 with nothing created and only
/// pipeline-launch started; the other scripts go on to the first thing that needs the real
/// binaries (missing in a sandbox without them: exit 1, nothing created), or to the (stubbed)
/// build or venv.
#[test]
fn good_arguments_pass_the_checks() {
    let sb = Sandbox::new();
    // A scenarios-v1 file of the project, picked by name.
    let scen = sb.root().join("scen.json");
    fs::copy(
        pipeline_tests::workspace().join("scenarios/extra.json"),
        &scen,
    )
    .unwrap();
    let scen_pick = format!("{}#full_loop", scen.display());
    let run_args: Vec<&str> = vec![
        "--no-build",
        "--check-only",
        "--scenario",
        &scen_pick,
        "--estimators",
        "ycoo,copy.1=ycoo,luenberger,ekf,imm,r_2=ycoo-robust",
        "--duration",
        "0.5",
        "--run-id",
        "Run_1-x",
        "--rate-hz",
        "1e3",
        "--noise-std",
        "0",
        "--seed",
        "9223372036854775807",
        "--dt",
        ".0001",
        "--cpu-emulator",
        "0",
        "--rt-priority",
        "99",
        "--wait",
        "spin",
        "--profile",
        "debug",
        "--init",
        "0,-1.5,10,1e-3",
    ];
    let scene_args: Vec<&str> = vec![
        "--no-build",
        "--check-only",
        "--scene",
        // N = 5 only at a rate of its own.
        "scale-5",
        "--scene-rate-hz",
        "0.5",
        "--tracker-algo",
        "imm",
        "--tracker-threads",
        "256",
        "--wait",
        "predictive",
    ];
    let before = sb.snapshot();
    for args in [
        run_args,
        scene_args,
        // With --tui: the terminal is not checked.
        vec![
            "--check-only",
            "--no-build",
            "--duration",
            "2",
            "--tui",
            "--estimators",
            "a=ekf",
        ],
        vec!["--tui", "--run-id", "x", "--check-only", "--no-build"],
    ] {
        sb.clear_marks();
        let out = sb.run("launch/run.sh", &args, &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "run.sh {args:?}: {stderr}");
        assert_eq!(sb.marks(), ["pipeline-launch"], "run.sh {args:?}");
    }
    assert_eq!(
        sb.snapshot(),
        before,
        "run.sh --check-only created something"
    );

    // Without binaries: the script's own checks pass, then the binaries are missing.
    let bare = Sandbox::without_binaries();
    let cases: Vec<(&str, Vec<&str>)> = vec![
        (
            "launch/soak.sh",
            vec![
                "--no-build",
                "--minutes",
                "0.5",
                "--estimators",
                "ekf,ycoo,ekf",
                "--inject",
                "nan@1,silence@2-2.2",
                "--crash-monitor-at",
                "5,10.5",
                "--no-crashes",
                "--swap-every",
                "0",
            ],
        ),
        (
            "launch/bench-latency.sh",
            vec!["--no-build", "--samples", "100", "--rate-hz", "100"],
        ),
        ("launch/run.sh", vec!["--no-build", "--duration", "1"]),
    ];
    for (script, args) in cases {
        let before = bare.snapshot();
        let out = bare.run(script, &args, &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{script} {args:?}: {stderr}");
        assert!(stderr.contains("is missing"), "{script}: {stderr}");
        assert_eq!(bare.snapshot(), before, "{script} created something");
        assert!(
            bare.marks().is_empty(),
            "{script} started {:?}",
            bare.marks()
        );
    }

    // Without --no-build the build starts (the stub cargo fails it) and says so first.
    sb.clear_marks();
    let out_dir = tempfile::tempdir().unwrap();
    let out = sb.run(
        "launch/run.sh",
        &["--duration", "1", "--out", out_dir.path().to_str().unwrap()],
        &[],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("building release binaries"), "{stderr}");
    assert!(stderr.contains("build failed"), "{stderr}");
    // The build log is a temporary file (the out directory is pipeline-launch's to create),
    // kept when the build fails.
    assert!(!out_dir.path().join("build.log").exists());
    let log = stderr
        .split("full log: ")
        .nth(1)
        .and_then(|rest| rest.split("):").next())
        .expect("the build log's path");
    assert!(std::path::Path::new(log).is_file(), "{stderr}");
    let _ = std::fs::remove_file(log);
    assert_eq!(sb.marks(), ["cargo"]);
    sb.clear_marks();

    // The peers' scripts go on to the (stubbed) python3 venv; live.sh after the (stubbed) build
    // and pipeline-launch's check.
    for (script, args, started) in [
        (
            "bench/peers/live.sh",
            vec![
                "--estimators",
                "ekf,b=imm",
                "--kind",
                "imm",
                "--rate-hz",
                "50",
            ],
            vec!["cargo", "pipeline-launch", "python3"],
        ),
        (
            "bench/peers/run.sh",
            vec!["--rates", "10,1e3", "--runs", "2"],
            vec!["python3"],
        ),
    ] {
        let out = sb.run(script, &args, &[("STUB_CARGO_OK", "1")]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{script}: {stderr}");
        assert_eq!(sb.marks(), started, "{script}: {stderr}");
        sb.clear_marks();
    }

    // --help prints the usage header and exits 0; run.sh's then pipeline-launch's flags.
    for script in [
        "launch/run.sh",
        "launch/bench-latency.sh",
        "launch/soak.sh",
        "launch/test.sh",
        "bench/peers/live.sh",
        "bench/peers/run.sh",
        "launch/tui-demo.sh",
        "launch/gen-docs.sh",
    ] {
        let out = sb.run(script, &["--help"], &[]);
        assert_eq!(out.status.code(), Some(0), "{script}");
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(
            stdout.contains(Path::new(script).file_name().unwrap().to_str().unwrap()),
            "{script}: {stdout}"
        );
        if script == "launch/run.sh" {
            for flag in [
                "--check-only",
                "--estimators",
                "--tracker-algo",
                "--no-build",
            ] {
                assert!(
                    stdout.contains(flag),
                    "run.sh --help lacks {flag}: {stdout}"
                );
            }
            assert_eq!(sb.marks(), ["pipeline-launch"]);
            sb.clear_marks();
        }
    }
    assert!(sb.marks().is_empty());
}
