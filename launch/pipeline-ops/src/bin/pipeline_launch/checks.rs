//! The checks of `pipeline-launch`'s flags that clap's own parsers do not make: value parsers
//! for numbers in a range, run ids, CPU indices, an initial state and output paths (each error
//! names its flag, exit 2), and [`check_args`], the rules between flags and the input files,
//! checked after the pipeline file is expanded and before anything is created or started.
//! `launch/run.sh` and the other scripts pass their flags on unchecked: these are the checks.

use std::path::{Path, PathBuf};

use cli_support::exit::BadInput;
use pipeline_ipc::services::MAX_ESTIMATORS;
use pipeline_ipc::RunId;
use pipeline_ops::launcher::check_source;

use super::Args;

/// A finite decimal number in `lo..=hi` (`(lo, hi]` when `lo_open`): the value parser of the
/// numeric flags. Rust's float syntax; `nan`, `inf` and overflow to infinity are refused.
pub fn f64_in(
    lo: f64,
    lo_open: bool,
    hi: f64,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |s: &str| {
        let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
        let above = if lo_open { v > lo } else { v >= lo };
        if v.is_finite() && above && v <= hi {
            Ok(v)
        } else {
            let open = if lo_open { '(' } else { '[' };
            Err(format!("{s} is out of range {open}{lo}, {hi}]"))
        }
    }
}

/// `--run-id`: 1-32 of `[A-Za-z0-9_-]` ([`RunId::new`]).
pub fn run_id(s: &str) -> Result<String, String> {
    RunId::new(s)
        .map(|_| s.to_string())
        .map_err(|e| e.to_string())
}

/// A CPU index of this machine (`0..available_parallelism`), as a pipeline file's `cpu_*` keys.
pub fn cpu(s: &str) -> Result<usize, String> {
    let n = std::thread::available_parallelism().map_or(1, |n| n.get());
    let c: usize = s
        .parse()
        .map_err(|_| format!("'{s}' is not a CPU index (0..={})", n - 1))?;
    if c < n {
        Ok(c)
    } else {
        Err(format!(
            "CPU {c} does not exist on this machine (0..={})",
            n - 1
        ))
    }
}

/// `--init X,Y,V,PSI_RAD`: four finite numbers of magnitude at most 1e9 (kept as given, for
/// `estimator-run --init`).
pub fn init(s: &str) -> Result<String, String> {
    let parts: Vec<&str> = s.split(',').collect();
    if parts.len() != 4 {
        return Err(format!("'{s}' must be X,Y,V,PSI_RAD (four numbers)"));
    }
    let number = f64_in(-1e9, false, 1e9);
    for p in parts {
        number(p).map_err(|e| format!("'{s}': {e}"))?;
    }
    Ok(s.to_string())
}

/// `--out`: a directory, created by the run; it must not be an existing file.
pub fn out_dir(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if s.is_empty() {
        return Err("an empty path".into());
    }
    if p.exists() && !p.is_dir() {
        return Err(format!("'{s}' exists and is not a directory"));
    }
    Ok(p)
}

/// An output file (`--histogram`): not a directory, in a directory that exists.
pub fn output_file(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    if s.is_empty() || p.is_dir() {
        return Err(format!("'{s}' is a directory"));
    }
    let dir = match p.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if !dir.is_dir() {
        return Err(format!(
            "'{s}': directory '{}' does not exist",
            dir.display()
        ));
    }
    Ok(p)
}

fn bad(message: String) -> anyhow::Error {
    BadInput(message).into()
}

/// The rules between flags that name the flag at fault (names given twice, the number of
/// estimators), and the input files read as the run will read them (the scenario, or the
/// measurement CSV), before anything is created; the other rules follow in `spec_of` and
/// `scene_spec`, which rely on these.
pub fn check_args(args: &Args) -> anyhow::Result<()> {
    let names: Vec<&str> = args.estimators.iter().map(|e| e.name.as_str()).collect();
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(bad(format!(
                "--estimators: the name '{n}' is given twice (use NAME=ALGO)"
            )));
        }
    }
    if let Some(peer) = args.peer_name.as_deref().filter(|p| names.contains(p)) {
        return Err(bad(format!(
            "--estimators: the name '{peer}' is the --peer-name peer's"
        )));
    }
    if args.scene.is_none() {
        let count = args.estimators.len() + usize::from(args.peer_name.is_some());
        if count > MAX_ESTIMATORS {
            return Err(bad(format!(
                "--estimators: at most {MAX_ESTIMATORS} estimators per run (got {count}{})",
                if args.peer_name.is_some() {
                    ", the --peer-name peer included"
                } else {
                    ""
                }
            )));
        }
        // The scenario or the CSV, read once here as the run will read it.
        match &args.csv {
            Some(csv) if args.init.is_some() => check_source(&args.scenario, Some(csv))
                .map_err(|e| bad(format!("--csv {}: {e}", csv.display())))?,
            // spec_of refuses a CSV without --init.
            Some(_) => {}
            None => check_source(&args.scenario, None)
                .map_err(|e| bad(format!("--scenario {}: {e}", args.scenario)))?,
        }
    }
    let trackers: Vec<&str> = args.trackers.iter().map(|t| t.name.as_str()).collect();
    for (i, n) in trackers.iter().enumerate() {
        if trackers[..i].contains(n) {
            return Err(bad(format!(
                "--trackers: the name '{n}' is given twice (use NAME=ALGO)"
            )));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_are_finite_and_in_range() {
        let rate = f64_in(1.0, false, 10_000.0);
        for good in ["1", "1e3", "10000", ".5e1", "+2"] {
            assert!(rate(good).is_ok(), "{good}");
        }
        for bad in [
            "0", "-5", "abc", "nan", "inf", "1e999", "100Hz", "0x10", "10001", "1 000", "",
        ] {
            assert!(rate(bad).is_err(), "{bad}");
        }
        let duration = f64_in(0.0, true, 86_400.0);
        assert!(duration("0").is_err());
        assert!(duration("1e-9").is_ok());
    }

    #[test]
    fn init_needs_four_finite_numbers() {
        assert!(init("0,-1.5,10,1e-3").is_ok());
        for bad in ["1,2,3", "1,2,3,nan", "1,2,3,4,5", "1,,3,4", "1,2,3,2e9"] {
            assert!(init(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn run_ids_follow_the_wire() {
        assert!(run_id("Run_1-x").is_ok());
        for bad in ["", ".", "..", "a.b", "a/b", "a b", &"a".repeat(33)] {
            assert!(run_id(bad).is_err(), "{bad}");
        }
    }
}
