//! Shell completions (bash, zsh, fish) and a man page for every binary, generated from its clap
//! definition so that they never drift from the flags. A binary calls [`generate_if_asked`]
//! first thing in `main`: `BINARY --generate-docs DIR` writes `DIR/BINARY.bash`, `_BINARY`
//! (zsh), `BINARY.fish` and `BINARY.1` and exits. `launch/gen-docs.sh` regenerates the copies
//! committed in `docs/cli/`.

use std::path::Path;
use std::process::ExitCode;

use clap_complete::Shell;

use crate::atomic_file::write_atomic;

/// The flag that asks for the files.
pub const GENERATE_FLAG: &str = "--generate-docs";

/// If the first argument is [`GENERATE_FLAG`], writes the completions and the man page of `cmd`
/// into the directory given as the second argument and returns the exit code to end with.
pub fn generate_if_asked(cmd: clap::Command) -> Option<ExitCode> {
    let mut args = std::env::args_os().skip(1);
    if args.next()? != GENERATE_FLAG {
        return None;
    }
    let Some(dir) = args.next() else {
        eprintln!("{GENERATE_FLAG} needs a directory");
        return Some(ExitCode::from(crate::exit::EXIT_BAD_INPUT));
    };
    match generate(cmd, Path::new(&dir)) {
        Ok(()) => Some(ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("{GENERATE_FLAG}: {}", crate::exit::chain_text(&e));
            Some(ExitCode::FAILURE)
        }
    }
}

/// Writes the completions and the man page of `cmd` into `dir`.
pub fn generate(mut cmd: clap::Command, dir: &Path) -> anyhow::Result<()> {
    use anyhow::Context;
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let name = cmd.get_name().to_string();
    cmd.build();
    for shell in [Shell::Bash, Shell::Zsh, Shell::Fish] {
        let mut bytes = Vec::new();
        clap_complete::generate(shell, &mut cmd, name.clone(), &mut bytes);
        let file = match shell {
            Shell::Zsh => format!("_{name}"),
            Shell::Fish => format!("{name}.fish"),
            _ => format!("{name}.bash"),
        };
        write_atomic(dir.join(file), &bytes)?;
    }
    let mut man = Vec::new();
    clap_mangen::Man::new(cmd.clone())
        .render(&mut man)
        .context("rendering the man page")?;
    write_atomic(dir.join(format!("{name}.1")), &man)?;
    Ok(())
}

/// The flags of `cmd` and of its subcommands that have no help line (a binary's test asserts
/// that there are none).
pub fn undocumented_flags(cmd: &clap::Command) -> Vec<String> {
    let mut missing = Vec::new();
    for arg in cmd.get_arguments() {
        let builtin = matches!(arg.get_id().as_str(), "help" | "version");
        if !builtin && arg.get_help().is_none() && arg.get_long_help().is_none() {
            missing.push(format!("{} --{}", cmd.get_name(), arg.get_id()));
        }
    }
    for sub in cmd.get_subcommands() {
        missing.extend(undocumented_flags(sub));
    }
    missing
}

/// The flag test of every binary: panics, naming them, if flags of `A` have no help line, or
/// if clap finds `A`'s definition inconsistent (`Command::debug_assert`).
pub fn assert_flags_documented<A: clap::CommandFactory>() {
    let cmd = A::command();
    let missing = undocumented_flags(&cmd);
    assert!(missing.is_empty(), "flags without a help line: {missing:?}");
    cmd.debug_assert();
}

/// The flag test of a binary whose clap definition is `$args`, as a `#[test]` in a `flag_tests`
/// module: `cli_support::flag_test!(Args);` at the end of its `main.rs`.
#[macro_export]
macro_rules! flag_test {
    ($args:ident) => {
        #[cfg(test)]
        mod flag_tests {
            #[test]
            fn every_flag_has_a_help_line() {
                $crate::docs::assert_flags_documented::<super::$args>();
            }
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_three_completions_and_a_man_page() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let cmd = clap::Command::new("demo").arg(clap::Arg::new("rate").long("rate-hz"));
        generate(cmd.clone(), dir.path())?;
        assert_eq!(undocumented_flags(&cmd), vec!["demo --rate".to_string()]);
        for f in ["demo.bash", "_demo", "demo.fish", "demo.1"] {
            let text = std::fs::read_to_string(dir.path().join(f))?;
            assert!(text.contains("rate"), "{f}");
        }
        Ok(())
    }
}
