//! The `main` of every binary, written once ([`main`]): `--generate-docs DIR` ([`crate::docs`]),
//! parsing the flags, logging to stderr ([`crate::logging`]), running, and the exit code of the
//! result ([`crate::exit`]: 0 success, 2 bad input, 1 any other failure); and the flags every
//! pipeline process that publishes under a name takes ([`ProcessArgs`]).

use std::error::Error;
use std::process::ExitCode;

/// The flags of a pipeline process that publishes under a name: which run, which name, and
/// where and how it is scheduled (`#[command(flatten)]` into the binary's own flags).
#[derive(clap::Args, Debug, Clone)]
pub struct ProcessArgs {
    /// Instance name on the wire (1-31 bytes of [A-Za-z0-9_.-]); default: the algorithm name.
    #[arg(long)]
    pub name: Option<String>,
    /// Run id of the pipeline.
    #[arg(long)]
    pub run_id: String,
    /// Pin to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority (with mlockall); a refusal is a warning. Do not combine with a
    /// busy-polling wait (the kernel throttles a spinning SCHED_FIFO thread).
    #[arg(long)]
    pub rt_priority: Option<i32>,
}

/// What a binary's `run` returns when it did not fail: `()` is success (exit 0); a `bool` says
/// whether the run reached its goal (exit 0, or 1 without an error message); an [`ExitCode`] is
/// the binary's own.
pub trait Outcome {
    /// The exit code of this outcome.
    fn exit_code(self) -> ExitCode;
}

impl Outcome for () {
    fn exit_code(self) -> ExitCode {
        ExitCode::SUCCESS
    }
}

impl Outcome for bool {
    fn exit_code(self) -> ExitCode {
        if self {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        }
    }
}

impl Outcome for ExitCode {
    fn exit_code(self) -> ExitCode {
        self
    }
}

/// Lets the kernel end the process quietly when the reader of its stdout goes away, as it ends
/// every C tool (`estimator track-eval ... | head -1`). Rust ignores SIGPIPE, so a write to the
/// closed pipe fails and `println!` panics with a backtrace. For the offline tools (`estimator`,
/// `recorder-export`, `pipeline-tool`), whose output files are written atomically (a killed run
/// leaves none half-written); a pipeline process, which must clean up its shared memory, keeps
/// Rust's default.
pub fn default_sigpipe() {
    // SAFETY: setting a signal's disposition to SIG_DFL installs no handler; it is called
    // first thing in `main`, before any thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// Runs a binary: answers `--generate-docs DIR` from `A`'s clap definition, else parses `A`,
/// installs logging under `program`, calls `run`, and maps its result to the exit code (an error
/// is printed as `PROGRAM: error: ...`; exit 2 when a cause is a [`crate::exit::BadInput`], a bad
/// output path or satisfies `is_input_error`, the binary's list of its libraries' input errors).
pub fn main<A, O>(
    program: &'static str,
    is_input_error: &dyn Fn(&(dyn Error + 'static)) -> bool,
    run: impl FnOnce(A) -> anyhow::Result<O>,
) -> ExitCode
where
    A: clap::Parser,
    O: Outcome,
{
    if let Some(code) = crate::docs::generate_if_asked(A::command()) {
        return code;
    }
    let args = A::parse();
    crate::logging::init(program);
    match run(args) {
        Ok(outcome) => outcome.exit_code(),
        Err(err) => crate::exit::exit_code_for(program, &err, is_input_error),
    }
}
