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
    /// Marks `message` as the user's fault.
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

/// The error and its causes, joined by `: `, each cause left out when the text before it already
/// contains it (many error types, the standard library's and ours, print their source in their
/// own message too, and a chain would otherwise print it twice).
pub fn chain_text(err: &anyhow::Error) -> String {
    let mut text = String::new();
    for cause in err.chain() {
        let part = cause.to_string();
        if text.is_empty() {
            text = part;
        } else if !text.contains(&part) {
            text.push_str(": ");
            text.push_str(&part);
        }
    }
    text
}

/// Prints `PROGRAM: error: ...` with the cause chain ([`chain_text`]) and returns the exit code
/// for `err`.
pub fn exit_code_for(
    program: &str,
    err: &anyhow::Error,
    is_input_error: &dyn Fn(&(dyn Error + 'static)) -> bool,
) -> ExitCode {
    eprintln!("{program}: error: {}", chain_text(err));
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

    #[derive(Debug, thiserror::Error)]
    #[error("{file}: cannot read: {source}")]
    struct ReadError {
        file: String,
        #[source]
        source: std::io::Error,
    }

    #[test]
    fn a_cause_already_in_the_message_is_printed_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let err = anyhow::Error::new(ReadError {
            file: "x.json".into(),
            source: io,
        })
        .context("loading the scene");
        assert_eq!(
            chain_text(&err),
            "loading the scene: x.json: cannot read: no such file"
        );
        // A cause not in the message is still printed.
        let err: anyhow::Error = Err::<(), _>(std::io::Error::other("disk full"))
            .context("writing out.csv")
            .unwrap_err();
        assert_eq!(chain_text(&err), "writing out.csv: disk full");
    }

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
