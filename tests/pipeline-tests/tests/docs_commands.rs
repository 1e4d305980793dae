//! Every shell command that README.md and `docs/*.md` show is checked here, so that the docs
//! cannot go stale. A fenced block's info string says how:
//!
//! * ```` ```sh ````: every command in it is checked. Its program must exist (a script of the
//!   repository, a binary of the workspace, `cargo` on a workspace package and its test or bench
//!   targets, `pip install` of a path of the repository), and every `--flag` it shows must be one
//!   its program's `--help` names. A concrete `launch/run.sh` line (no `[...]`, `a|b` or
//!   placeholder) is run with `--check-only --no-build`: the launcher checks its flags and files.
//! * ```` ```sh run ````: checked as above, and the block runs, line by line, in a temporary
//!   directory where `launch/`, `scenarios/` and `bench/` of the repository are visible and the
//!   workspace's binaries are on `PATH`; every line must exit 0.
//! * ```` ```sh illustrative ````: shown, not checked (a command for another machine, a long
//!   measurement, a program of another project); any other info string (`text`, `json`,
//!   `python`) is not a command.
//!
//! An unmarked fenced block is refused: every block says what it is.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use pipeline_tests::{binaries, workspace};

/// One fenced block of a chapter.
struct Block {
    /// `FILE:LINE` of its opening fence.
    at: String,
    /// The words of its info string (`sh`, `run`, ...).
    info: Vec<String>,
    /// Its logical lines (continuations joined), each with its line number.
    lines: Vec<(usize, String)>,
}

/// The chapters: README.md and every `docs/*.md`.
fn chapters() -> Vec<PathBuf> {
    let root = workspace();
    let mut files = vec![root.join("README.md")];
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    docs.sort();
    files.extend(docs);
    files
}

/// The fenced blocks of `file`.
fn blocks_of(file: &Path) -> Vec<Block> {
    let text = std::fs::read_to_string(file).expect("a readable chapter");
    let name = file
        .strip_prefix(workspace())
        .unwrap_or(file)
        .display()
        .to_string();
    let mut blocks = Vec::new();
    let mut open: Option<Block> = None;
    let mut pending = String::new();
    for (i, line) in text.lines().enumerate() {
        let number = i + 1;
        if let Some(info) = line.strip_prefix("```") {
            match open.take() {
                None => {
                    open = Some(Block {
                        at: format!("{name}:{number}"),
                        info: info.split_whitespace().map(str::to_string).collect(),
                        lines: Vec::new(),
                    })
                }
                Some(b) => blocks.push(b),
            }
            continue;
        }
        if let Some(b) = open.as_mut() {
            let code = strip_comment(line);
            if let Some(head) = code.trim_end().strip_suffix('\\') {
                pending.push_str(head);
                pending.push(' ');
                continue;
            }
            pending.push_str(&code);
            let logical = std::mem::take(&mut pending);
            if !logical.trim().is_empty() {
                b.lines.push((number, logical.trim().to_string()));
            }
        }
    }
    blocks
}

/// The line without its shell comment (a `#` at the start or after a space, outside quotes).
fn strip_comment(line: &str) -> String {
    let mut out = String::new();
    let mut quote: Option<char> = None;
    let mut previous = ' ';
    for c in line.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => {}
            None if c == '\'' || c == '"' => quote = Some(c),
            None if c == '#' && previous.is_whitespace() => break,
            None => {}
        }
        out.push(c);
        previous = c;
    }
    out
}

/// The words of a command line (single and double quotes group; no other shell syntax).
fn words(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut word = String::new();
    let mut quote: Option<char> = None;
    for c in line.chars() {
        match quote {
            Some(q) if c == q => quote = None,
            Some(_) => word.push(c),
            None if c == '\'' || c == '"' => quote = Some(c),
            None if c.is_whitespace() => {
                if !word.is_empty() {
                    out.push(std::mem::take(&mut word));
                }
            }
            None => word.push(c),
        }
    }
    if !word.is_empty() {
        out.push(word);
    }
    out
}

/// The long flags a command shows (also inside `[--flag X]` and `--a|--b`).
fn long_flags(args: &[String]) -> BTreeSet<String> {
    args.iter()
        .flat_map(|a| a.split(['[', ']', '|', '=', ',']))
        .filter(|w| w.starts_with("--") && w.len() > 2)
        .map(str::to_string)
        .collect()
}

/// Whether `text` names `flag` as a word.
fn names_flag(text: &str, flag: &str) -> bool {
    text.match_indices(flag).any(|(i, _)| {
        let before = text[..i].chars().next_back();
        let after = text[i + flag.len()..].chars().next();
        let edge = |c: Option<char>| c.is_none_or(|c| !(c.is_alphanumeric() || c == '-'));
        edge(before) && edge(after)
    })
}

/// A synopsis line (alternatives, optional parts, placeholders) is checked, never run.
fn is_synopsis(args: &[String]) -> bool {
    args.iter().any(|a| {
        a.contains('[')
            || a.contains('|')
            || a.contains("...")
            || (a.len() > 1
                && a.chars()
                    .all(|c| c.is_ascii_uppercase() || "_,.0123456789".contains(c))
                && a.chars().any(|c| c.is_ascii_uppercase()))
    })
}

/// The workspace's packages: name -> (binary names, test and bench target names).
struct Packages(BTreeMap<String, (Vec<String>, Vec<String>)>);

fn packages() -> &'static Packages {
    static P: OnceLock<Packages> = OnceLock::new();
    P.get_or_init(|| {
        let m = pipeline_tests::cargo_metadata();
        let mut map = BTreeMap::new();
        for p in m["packages"].as_array().expect("packages") {
            let mut bins = Vec::new();
            let mut others = Vec::new();
            for t in p["targets"].as_array().expect("targets") {
                let name = t["name"].as_str().unwrap_or_default().to_string();
                let kinds: Vec<&str> = t["kind"]
                    .as_array()
                    .map(|k| k.iter().filter_map(|k| k.as_str()).collect())
                    .unwrap_or_default();
                if kinds.contains(&"bin") {
                    bins.push(name);
                } else if kinds.contains(&"test") || kinds.contains(&"bench") {
                    others.push(name);
                }
            }
            map.insert(
                p["name"].as_str().unwrap_or_default().to_string(),
                (bins, others),
            );
        }
        Packages(map)
    })
}

/// What a command line runs, resolved against the repository.
enum Program {
    /// A script of the repository; `--help` prints its header.
    Script(PathBuf),
    /// A workspace binary.
    Binary(PathBuf),
    /// A cargo command, already judged.
    Cargo,
    /// `pip install` of a path of the repository, already judged.
    Pip,
}

/// Resolves the program of `args`, judging cargo and pip commands on the way; `Err` names what
/// is wrong.
fn program(args: &[String]) -> Result<(Program, Vec<String>), String> {
    let first = args.first().ok_or("an empty command")?;
    let rest = args[1..].to_vec();
    let root = workspace();
    if first.ends_with(".sh") {
        let path = root.join(first);
        return if path.is_file() {
            Ok((Program::Script(path), rest))
        } else {
            Err(format!("no script {first}"))
        };
    }
    if first == "cargo" {
        return cargo(&rest).map(|bin_args| match bin_args {
            Some((bin, args)) => (Program::Binary(binaries().join(bin)), args),
            None => (Program::Cargo, Vec::new()),
        });
    }
    if first == "pip" {
        let path = rest
            .iter()
            .find(|a| !a.starts_with('-') && *a != "install")
            .ok_or("pip install of nothing")?;
        let path = path.split('[').next().unwrap_or(path);
        return if root.join(path).exists() {
            Ok((Program::Pip, Vec::new()))
        } else {
            Err(format!("pip installs {path}, which does not exist"))
        };
    }
    let name = first.strip_prefix("target/release/").unwrap_or(first);
    let known = packages()
        .0
        .values()
        .any(|(bins, _)| bins.iter().any(|b| b == name));
    if !known {
        return Err(format!(
            "{first} is not a script or binary of the repository (mark the block `sh illustrative`)"
        ));
    }
    Ok((Program::Binary(binaries().join(name)), rest))
}

/// Judges `cargo SUBCOMMAND ARGS`: its `-p` packages exist, and so do its `--test` and `--bench`
/// targets. For `cargo run -p PKG -- ARGS`: the binary of PKG and ARGS.
fn cargo(args: &[String]) -> Result<Option<(String, Vec<String>)>, String> {
    let (own, passed) = match args.iter().position(|a| a == "--") {
        Some(i) => (&args[..i], args[i + 1..].to_vec()),
        None => (args, Vec::new()),
    };
    let value_of = |flag: &str| -> Vec<&String> {
        own.windows(2)
            .filter(|w| w[0] == flag)
            .map(|w| &w[1])
            .collect()
    };
    let pkgs = value_of("-p");
    for p in &pkgs {
        if !packages().0.contains_key(p.as_str()) {
            return Err(format!("cargo -p {p}: no such workspace package"));
        }
    }
    for flag in ["--test", "--bench"] {
        for t in value_of(flag) {
            let found = pkgs.iter().any(|p| {
                packages()
                    .0
                    .get(p.as_str())
                    .is_some_and(|(_, targets)| targets.contains(t))
            });
            if !found {
                return Err(format!("cargo {flag} {t}: no such target in {pkgs:?}"));
            }
        }
    }
    if own.first().is_some_and(|s| s == "run") {
        let pkg = pkgs.first().ok_or("cargo run without -p")?;
        let (bins, _) = &packages().0[pkg.as_str()];
        let bin = value_of("--bin")
            .first()
            .map(|b| b.to_string())
            .or_else(|| bins.first().cloned())
            .ok_or(format!("cargo run -p {pkg}: the package has no binary"))?;
        return Ok(Some((bin, passed)));
    }
    Ok(None)
}

/// The `--help` text of a program (with its subcommands), cached.
fn help_of(program: &Path, subcommands: &[String]) -> String {
    static CACHE: OnceLock<std::sync::Mutex<BTreeMap<String, String>>> = OnceLock::new();
    let key = format!("{} {}", program.display(), subcommands.join(" "));
    let cache = CACHE.get_or_init(Default::default);
    if let Some(text) = cache.lock().expect("cache").get(&key) {
        return text.clone();
    }
    let mut cmd = if program.extension().is_some_and(|x| x == "sh") {
        let mut c = Command::new("bash");
        c.arg(program);
        c
    } else {
        Command::new(program)
    };
    let out = cmd
        .args(subcommands)
        .arg("--help")
        .current_dir(workspace())
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", program.display()));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    cache.lock().expect("cache").insert(key, text.clone());
    text
}

/// The subcommands at the head of `args` that `program` has (each one's `--help` succeeds and
/// names it in its usage line).
fn subcommands_of(program: &Path, args: &[String]) -> Vec<String> {
    let mut subs: Vec<String> = Vec::new();
    for a in args {
        if a.starts_with('-') || a.contains(['/', '.', '=', '[', '|']) {
            break;
        }
        let mut trial = subs.clone();
        trial.push(a.clone());
        let help = help_of(program, &trial);
        let usage = help.lines().find(|l| l.starts_with("Usage:")).unwrap_or("");
        if !usage.split_whitespace().any(|w| w == a) {
            break;
        }
        subs = trial;
    }
    subs
}

/// Checks one command line; `Err` says what is stale.
fn check_line(line: &str) -> Result<(), String> {
    let args = words(line);
    let (program, rest) = program(&args)?;
    let (path, subs) = match program {
        Program::Cargo | Program::Pip => return Ok(()),
        Program::Script(p) => (p, Vec::new()),
        Program::Binary(p) => {
            let subs = subcommands_of(&p, &rest);
            (p, subs)
        }
    };
    let help = help_of(&path, &subs);
    let unknown: Vec<String> = long_flags(&rest)
        .into_iter()
        .filter(|f| f != "--help" && !names_flag(&help, f))
        .collect();
    if !unknown.is_empty() {
        return Err(format!(
            "{} {} has no {}",
            path.file_name().unwrap_or_default().to_string_lossy(),
            subs.join(" "),
            unknown.join(", ")
        ));
    }
    if path.ends_with("launch/run.sh") && !is_synopsis(&rest) {
        check_run_sh(&rest)?;
    }
    Ok(())
}

/// `launch/run.sh ARGS --check-only --no-build` exits 0: the launcher accepts the line's flags
/// and files.
fn check_run_sh(args: &[String]) -> Result<(), String> {
    let dir = binaries();
    let target = dir.parent().expect("the target directory");
    let out = Command::new("bash")
        .arg(workspace().join("launch/run.sh"))
        .args(args.iter().filter(|a| *a != "--tui"))
        .args(["--check-only", "--no-build", "--profile", "release"])
        .env("CARGO_TARGET_DIR", target)
        .current_dir(workspace())
        .output()
        .map_err(|e| format!("running run.sh: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "run.sh --check-only refused it: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Runs a `sh run` block in a temporary directory; `Err` names the failing line.
fn run_block(block: &Block) -> Result<(), String> {
    let tmp = tempfile::tempdir().map_err(|e| e.to_string())?;
    for dir in ["launch", "scenarios", "bench"] {
        std::os::unix::fs::symlink(workspace().join(dir), tmp.path().join(dir))
            .map_err(|e| e.to_string())?;
    }
    let path = format!(
        "{}:{}",
        binaries().display(),
        std::env::var("PATH").unwrap_or_default()
    );
    for (number, line) in &block.lines {
        let out = Command::new("bash")
            .args(["-c", line])
            .env("PATH", &path)
            .current_dir(tmp.path())
            .output()
            .map_err(|e| e.to_string())?;
        if !out.status.success() {
            return Err(format!(
                "line {number} `{line}` failed: {}",
                String::from_utf8_lossy(&out.stderr).trim()
            ));
        }
    }
    Ok(())
}

/// Every block of every chapter, judged by its info string.
fn judge_all() -> (Vec<String>, usize, usize) {
    let mut wrong = Vec::new();
    let (mut checked, mut ran) = (0, 0);
    for file in chapters() {
        for block in blocks_of(&file) {
            let kind = block.info.first().map(String::as_str).unwrap_or("");
            let mode = block.info.get(1).map(String::as_str).unwrap_or("");
            match (kind, mode) {
                ("", _) => wrong.push(format!(
                    "{}: an unmarked block (say sh, sh run, sh illustrative or text)",
                    block.at
                )),
                ("sh", "illustrative") => {}
                ("sh", "" | "run") => {
                    for (number, line) in &block.lines {
                        checked += 1;
                        if let Err(e) = check_line(line) {
                            wrong.push(format!("{} (line {number}): {e}", block.at));
                        }
                    }
                    if mode == "run" {
                        ran += 1;
                        if let Err(e) = run_block(&block) {
                            wrong.push(format!("{}: {e}", block.at));
                        }
                    }
                }
                ("sh", other) => wrong.push(format!("{}: unknown mode `{other}`", block.at)),
                _ => {}
            }
        }
    }
    (wrong, checked, ran)
}

#[test]
fn every_command_in_the_docs_is_current() {
    let (wrong, checked, ran) = judge_all();
    assert!(
        wrong.is_empty(),
        "stale commands in the docs:\n{}",
        wrong.join("\n")
    );
    assert!(checked >= 40, "only {checked} command lines found");
    assert!(ran >= 2, "only {ran} blocks ran");
}

#[test]
fn the_checker_catches_a_stale_flag_and_a_missing_program() {
    assert!(check_line("estimator track --input a.csv --no-such-flag").is_err());
    assert!(check_line("launch/no-such-script.sh --duration 1").is_err());
    assert!(check_line("cargo test -p no-such-package").is_err());
    assert!(check_line("cargo bench -p estimator-core --bench no_such_bench").is_err());
    assert!(check_line("estimator track --input a.csv --meas-sigma-m 0.5").is_ok());
    assert_eq!(
        words("a 'b c' \"d\" # e"),
        ["a", "b c", "d", "#", "e"].map(String::from).to_vec()
    );
    assert_eq!(strip_comment("x --y 1   # note"), "x --y 1   ");
}
