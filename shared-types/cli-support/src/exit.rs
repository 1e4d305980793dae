//! The one mapping of a binary's result to its exit code: 0 for success, 2 when the user's input
//! (a flag, a file, a line of a file) is at fault, 1 for everything else. Each binary says which
//! of its libraries' error types are input errors; [`BadInput`] marks the rest.

use std::error::Error;
use std::process::ExitCode;

/// Marks an error as caused by the user's input (exit code 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

impl BadInput {
    pub fn new(message: impl Into<String>) -> Self {
        BadInput(message.into())
    }
}

/// Exit code 2 for bad input.
pub const EXIT_BAD_INPUT: u8 = 2;

/// True if any cause in the chain is a [`BadInput`], a bad output path, or satisfies
/// `is_input_error` (the binary's own list of input error types).
pub fn is_bad_input(
    err: &anyhow::Error,
    is_input_error: &dyn Fn(&(dyn Error + 'static)) -> bool,
) -> bool {
    err.chain().any(|cause| {
        cause.is::<BadInput>()
            || cause
                .downcast_ref::<crate::atomic_file::AtomicFileError>()
                .is_some_and(|e| e.is_bad_path())
            || is_input_error(cause)
    })
}

/// Prints `PROGRAM: error: ...` with the cause chain and returns the exit code for `err`.
pub fn exit_code_for(
    program: &str,
    err: &anyhow::Error,
    is_input_error: &dyn Fn(&(dyn Error + 'static)) -> bool,
) -> ExitCode {
    eprintln!("{program}: error: {err:#}");
    if is_bad_input(err, is_input_error) {
        ExitCode::from(EXIT_BAD_INPUT)
    } else {
        ExitCode::FAILURE
    }
}

/// No error type besides [`BadInput`] is an input error.
pub fn no_other_input_errors(_: &(dyn Error + 'static)) -> bool {
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[derive(Debug, thiserror::Error)]
    #[error("bad line")]
    struct LineError;

    #[test]
    fn bad_input_anywhere_in_the_chain_is_exit_2() {
        let err = anyhow::Error::new(BadInput::new("--rate-hz 0")).context("parsing flags");
        assert!(is_bad_input(&err, &no_other_input_errors));
        let err: anyhow::Error = Err::<(), _>(LineError)
            .context("reading f.csv")
            .unwrap_err();
        assert!(!is_bad_input(&err, &no_other_input_errors));
        assert!(is_bad_input(&err, &|e| e.is::<LineError>()));
        let io = anyhow::Error::new(std::io::Error::other("disk full"));
        assert!(!is_bad_input(&io, &|e| e.is::<LineError>()));
    }
}
