//! One child process of a pipeline: started with its output in log files, signalled by pid while
//! it is ours (not yet reaped), stopped with SIGTERM then SIGKILL after a grace period. Every
//! launcher of the project (`pipeline-launch`, the soak supervisor, the tests) starts its
//! children through [`Process`].

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use crate::LaunchError;

/// How often a wait polls the child.
const POLL: Duration = Duration::from_millis(10);

/// The signals a launcher sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    Term,
    Kill,
    Stop,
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
    Split { stdout: PathBuf, log: PathBuf },
    /// Both into one log file.
    Combined(PathBuf),
}

impl Logs {
    /// `<dir>/<label>.stdout` and `<dir>/<label>.log`.
    pub fn split_in(dir: &Path, label: &str) -> Self {
        Logs::Split {
            stdout: dir.join(format!("{label}.stdout")),
            log: dir.join(format!("{label}.log")),
        }
    }

    /// The file that holds stderr.
    pub fn log(&self) -> &Path {
        match self {
            Logs::Split { log, .. } | Logs::Combined(log) => log,
        }
    }

    /// The file that holds stdout.
    pub fn stdout(&self) -> &Path {
        match self {
            Logs::Split { stdout, .. } => stdout,
            Logs::Combined(log) => log,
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
    /// Starts `program args...` with stdin closed and its output in `logs`.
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
        let (stdout, stderr) = match &logs {
            Logs::Split { stdout, log } => (create(stdout)?, create(log)?),
            Logs::Combined(log) => {
                let file = create(log)?;
                let copy = file.try_clone().map_err(|source| LaunchError::Log {
                    path: log.clone(),
                    source,
                })?;
                (file, copy)
            }
        };
        let child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::from(stdout))
            .stderr(Stdio::from(stderr))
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

    pub fn label(&self) -> &str {
        &self.label
    }

    pub fn pid(&self) -> u32 {
        self.pid
    }

    pub fn logs(&self) -> &Logs {
        &self.logs
    }

    /// The log's text so far (empty if unreadable).
    pub fn log_text(&self) -> String {
        std::fs::read_to_string(self.logs.log()).unwrap_or_default()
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
