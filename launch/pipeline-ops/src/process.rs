//! One child process of a pipeline: started with its output in log files (or, for the monitor's
//! dashboard, on the launcher's terminal), signalled by pid while it is ours (not yet reaped),
//! stopped with SIGTERM then SIGKILL after a grace period. Every launcher of the project
//! (`pipeline-launch`, the soak supervisor, the tests) starts its children through [`Process`].
//!
//! [`StderrToFile`] moves the launcher's own stderr into a file while a child owns the terminal
//! (`pipeline-launch --tui`: the launcher's log lines would tear the dashboard).

use std::fs::File;
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::LaunchError;

/// How often a wait polls the child.
const POLL: Duration = Duration::from_millis(10);

/// The signals a launcher sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    /// SIGTERM.
    Term,
    /// SIGKILL.
    Kill,
    /// SIGSTOP.
    Stop,
    /// SIGCONT.
    Cont,
}

impl Signal {
    fn raw(self) -> libc::c_int {
        match self {
            Signal::Term => libc::SIGTERM,
            Signal::Kill => libc::SIGKILL,
            Signal::Stop => libc::SIGSTOP,
            Signal::Cont => libc::SIGCONT,
        }
    }
}

/// Where a child's stdout and stderr go.
#[derive(Debug, Clone)]
pub enum Logs {
    /// stdout into one file (a summary), stderr into another (the log).
    Split {
        /// The file of stdout.
        stdout: PathBuf,
        /// The file of stderr.
        log: PathBuf,
    },
    /// Both into one log file.
    Combined(PathBuf),
    /// The launcher's own stdin, stdout and stderr, inherited: the child owns the terminal
    /// (`monitor --tui`). No file holds its output.
    Terminal,
}

/// What [`Logs::log`] and [`Logs::stdout`] name for [`Logs::Terminal`] (not a file to read).
const TERMINAL: &str = "/dev/tty";

impl Logs {
    /// `<dir>/<label>.stdout` and `<dir>/<label>.log`.
    pub fn split_in(dir: &Path, label: &str) -> Self {
        Logs::Split {
            stdout: dir.join(format!("{label}.stdout")),
            log: dir.join(format!("{label}.log")),
        }
    }

    /// The file that holds stderr (`/dev/tty` for [`Logs::Terminal`]: see [`Logs::log_file`]).
    pub fn log(&self) -> &Path {
        self.log_file().unwrap_or(Path::new(TERMINAL))
    }

    /// The file that holds stdout (`/dev/tty` for [`Logs::Terminal`]).
    pub fn stdout(&self) -> &Path {
        self.stdout_file().unwrap_or(Path::new(TERMINAL))
    }

    /// The file that holds stderr; `None` on the terminal.
    pub fn log_file(&self) -> Option<&Path> {
        match self {
            Logs::Split { log, .. } | Logs::Combined(log) => Some(log),
            Logs::Terminal => None,
        }
    }

    /// The file that holds stdout; `None` on the terminal.
    pub fn stdout_file(&self) -> Option<&Path> {
        match self {
            Logs::Split { stdout, .. } => Some(stdout),
            Logs::Combined(log) => Some(log),
            Logs::Terminal => None,
        }
    }
}

/// The exit code of a status, -1 when the process ended by a signal.
pub fn code_of(status: ExitStatus) -> i32 {
    status.code().unwrap_or(-1)
}

/// A started child. Dropped while still running, it is SIGKILLed and reaped (the last resort;
/// launchers stop their children with [`Process::stop`] first).
#[derive(Debug)]
pub struct Process {
    label: String,
    child: Child,
    pid: u32,
    logs: Logs,
    exit: Option<ExitStatus>,
}

impl Process {
    /// Starts `program args...` with its output in `logs`; stdin is closed, except on the
    /// terminal ([`Logs::Terminal`]: all three inherited).
    pub fn spawn(
        label: &str,
        program: &Path,
        args: &[String],
        logs: Logs,
    ) -> Result<Self, LaunchError> {
        let create = |path: &Path| {
            File::create(path).map_err(|source| LaunchError::Log {
                path: path.to_path_buf(),
                source,
            })
        };
        let (stdin, stdout, stderr) = match &logs {
            Logs::Split { stdout, log } => (
                Stdio::null(),
                Stdio::from(create(stdout)?),
                Stdio::from(create(log)?),
            ),
            Logs::Combined(log) => {
                let file = create(log)?;
                let copy = file.try_clone().map_err(|source| LaunchError::Log {
                    path: log.clone(),
                    source,
                })?;
                (Stdio::null(), Stdio::from(file), Stdio::from(copy))
            }
            Logs::Terminal => (Stdio::inherit(), Stdio::inherit(), Stdio::inherit()),
        };
        let child = Command::new(program)
            .args(args)
            .stdin(stdin)
            .stdout(stdout)
            .stderr(stderr)
            .spawn()
            .map_err(|source| LaunchError::Spawn {
                label: label.to_string(),
                program: program.to_path_buf(),
                source,
            })?;
        tracing::debug!(label, pid = child.id(), program = %program.display(), "started");
        Ok(Self {
            label: label.to_string(),
            pid: child.id(),
            child,
            logs,
            exit: None,
        })
    }

    /// The label it was started under (its log's name).
    pub fn label(&self) -> &str {
        &self.label
    }

    /// Its process id.
    pub fn pid(&self) -> u32 {
        self.pid
    }

    /// Its captured logs.
    pub fn logs(&self) -> &Logs {
        &self.logs
    }

    /// The log's text so far (empty if unreadable, or on the terminal).
    pub fn log_text(&self) -> String {
        self.logs
            .log_file()
            .and_then(|f| std::fs::read_to_string(f).ok())
            .unwrap_or_default()
    }

    /// The exit status, once the process has ended and been reaped.
    pub fn exit(&self) -> Option<ExitStatus> {
        self.exit
    }

    /// True while the process runs (reaps it when it has ended).
    pub fn alive(&mut self) -> bool {
        if self.exit.is_some() {
            return false;
        }
        match self.child.try_wait() {
            Ok(Some(status)) => {
                self.exit = Some(status);
                false
            }
            Ok(None) => true,
            Err(_) => false,
        }
    }

    /// Sends `signal` if the process still runs (a reaped pid could belong to someone else).
    pub fn signal(&mut self, signal: Signal) {
        if self.alive() {
            // SAFETY: kill(2) on the pid of our own child, which is not reaped yet (alive() just
            // said so), so the pid cannot have been reused.
            unsafe {
                libc::kill(self.pid as libc::pid_t, signal.raw());
            }
        }
    }

    /// Waits up to `timeout` for the process to end by itself.
    pub fn wait_timeout(&mut self, timeout: Duration) -> Option<ExitStatus> {
        // A timeout too large for an Instant (Duration::MAX) means no limit.
        let until = Instant::now().checked_add(timeout);
        while self.alive() {
            if until.is_some_and(|u| Instant::now() >= u) {
                return None;
            }
            std::thread::sleep(POLL);
        }
        self.exit
    }

    /// Waits up to `timeout`; a process still running then is an error naming it (with its log).
    pub fn wait(&mut self, timeout: Duration) -> Result<ExitStatus, LaunchError> {
        self.wait_timeout(timeout)
            .ok_or_else(|| LaunchError::Timeout {
                label: self.label.clone(),
                after: timeout,
                log: self.log_text(),
            })
    }

    /// SIGTERM, up to `grace` for the exit, then SIGKILL; returns the exit status.
    pub fn stop(&mut self, grace: Duration) -> ExitStatus {
        self.signal(Signal::Term);
        match self.wait_timeout(grace) {
            Some(status) => status,
            None => {
                tracing::warn!(label = %self.label, pid = self.pid, "no exit {grace:?} after SIGTERM: SIGKILL");
                self.kill()
            }
        }
    }

    /// SIGKILL and reap.
    pub fn kill(&mut self) -> ExitStatus {
        if let Some(status) = self.exit {
            return status;
        }
        let _ = self.child.kill();
        let status = match self.child.wait() {
            Ok(status) => status,
            // Only if the child was reaped elsewhere: report it as killed.
            Err(_) => std::os::unix::process::ExitStatusExt::from_raw(libc::SIGKILL),
        };
        self.exit = Some(status);
        status
    }
}

impl Drop for Process {
    fn drop(&mut self) {
        if self.alive() {
            tracing::warn!(label = %self.label, pid = self.pid, "still running when dropped: SIGKILL");
            self.kill();
        }
    }
}

/// This process's stderr (fd 2) sent into a file until dropped, when the stderr it had is put
/// back: while a child owns the terminal (started with [`Logs::Terminal`] before this), the
/// launcher's log lines go to the file instead of across the child's screen. fd 2 becomes a pipe
/// whose reader thread writes the file without the terminal's colour codes (the log subscriber
/// chose them for the terminal it started on); dropping this restores fd 2 and waits for the
/// reader to write the rest.
#[derive(Debug)]
pub struct StderrToFile {
    /// The stderr before (a duplicate of fd 2).
    saved: OwnedFd,
    path: PathBuf,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl StderrToFile {
    /// Creates (truncates) `path` and sends fd 2 there.
    pub fn start(path: &Path) -> Result<Self, LaunchError> {
        let err = |source| LaunchError::Log {
            path: path.to_path_buf(),
            source,
        };
        let last = || err(std::io::Error::last_os_error());
        let file = File::create(path).map_err(err)?;
        let mut fds = [0 as libc::c_int; 2];
        // SAFETY: pipe2(2) fills two fresh descriptors (close-on-exec: no child inherits them).
        if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } < 0 {
            return Err(last());
        }
        // SAFETY: both are fresh descriptors owned by nobody else.
        let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
        // SAFETY: dup(2) of fd 2 returns a new descriptor (or -1), owned by us alone.
        let saved = unsafe { libc::fcntl(libc::STDERR_FILENO, libc::F_DUPFD_CLOEXEC, 0) };
        if saved < 0 {
            return Err(last());
        }
        // SAFETY: `saved` is a fresh descriptor nobody else owns.
        let saved = unsafe { OwnedFd::from_raw_fd(saved) };
        let reader = std::thread::Builder::new()
            .name("stderr-to-file".into())
            .spawn(move || copy_without_colours(File::from(read), file))
            .map_err(err)?;
        // SAFETY: dup2 of the pipe's write end onto fd 2 (atomically replaced: no thread sees
        // fd 2 closed). `write` is closed at the end of this function; fd 2 is then the only
        // write end, so restoring fd 2 ends the reader.
        if unsafe { libc::dup2(write.as_raw_fd(), libc::STDERR_FILENO) } < 0 {
            return Err(last());
        }
        Ok(Self {
            saved,
            path: path.to_path_buf(),
            reader: Some(reader),
        })
    }

    /// The file fd 2 goes to.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for StderrToFile {
    fn drop(&mut self) {
        // SAFETY: dup2 of our own open descriptor onto fd 2 (atomic replacement); this closes
        // the pipe's last write end.
        unsafe {
            libc::dup2(self.saved.as_raw_fd(), libc::STDERR_FILENO);
        }
        if let Some(reader) = self.reader.take() {
            let _ = reader.join();
        }
    }
}

/// Copies `from` into `to` until end of file, leaving out ANSI escape sequences (ESC `[` ...
/// final byte, the colours of a log line).
fn copy_without_colours(mut from: File, mut to: File) {
    use std::io::{Read, Write};
    #[derive(Clone, Copy, PartialEq)]
    enum State {
        Text,
        Escape,
        Sequence,
    }
    let mut state = State::Text;
    let mut buf = [0u8; 4096];
    loop {
        let n = match from.read(&mut buf) {
            Ok(0) => return,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(_) => return,
        };
        let mut out = Vec::with_capacity(n);
        for &b in &buf[..n] {
            state = match (state, b) {
                (State::Text, 0x1b) => State::Escape,
                (State::Text, _) => {
                    out.push(b);
                    State::Text
                }
                (State::Escape, b'[') => State::Sequence,
                (State::Escape, _) => State::Text,
                (State::Sequence, 0x40..=0x7e) => State::Text,
                (State::Sequence, _) => State::Sequence,
            };
        }
        if to.write_all(&out).is_err() {
            return;
        }
    }
}

/// Stops several processes together: SIGTERM to all, up to `grace` for them all, then SIGKILL
/// to the stragglers.
pub fn stop_all<'a>(procs: impl IntoIterator<Item = &'a mut Process>, grace: Duration) {
    let mut procs: Vec<&mut Process> = procs.into_iter().collect();
    for p in procs.iter_mut() {
        p.signal(Signal::Term);
    }
    let until = Instant::now() + grace;
    while procs.iter_mut().any(|p| p.alive()) && Instant::now() < until {
        std::thread::sleep(POLL);
    }
    for p in procs.iter_mut() {
        if p.alive() {
            tracing::warn!(label = %p.label, pid = p.pid, "no exit {grace:?} after SIGTERM: SIGKILL");
            p.kill();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_copy_leaves_out_colour_codes() {
        let dir = tempfile::tempdir().expect("tempdir");
        let (src, dst) = (dir.path().join("in"), dir.path().join("out"));
        std::fs::write(&src, "\x1b[32m INFO\x1b[0m started \x1b[3mrun\x1b[0m=x\n").expect("in");
        copy_without_colours(
            File::open(&src).expect("open"),
            File::create(&dst).expect("create"),
        );
        let text = std::fs::read_to_string(&dst).expect("out");
        assert_eq!(text, " INFO started run=x\n");
    }
}
