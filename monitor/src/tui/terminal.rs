//! The terminal of `monitor --tui`: raw mode and the alternate screen on stdout, a drawing thread
//! that redraws the newest [`Snapshot`] (handed over by `TerminalDashboard::publish`, which never
//! blocks: it replaces the one not yet drawn), and the keys `q` and Ctrl-C, which end the
//! monitor the way SIGINT does (the drawing thread sends the process a SIGINT once iceoryx2's
//! handler is installed, so the report is still written).
//!
//! The terminal is restored (raw mode off, alternate screen left, cursor shown) on every exit
//! path: `TerminalDashboard`'s drop (the analysis owns it, so a normal end, an error and an
//! unwinding panic of the analysis all drop it), the drawing thread's own guard, and a panic
//! hook (a panic anywhere restores the terminal before its message is printed). A drawing
//! thread stuck on a blocked terminal is waited for at most `CLOSE_WAIT`.
//!
//! Log lines: with stderr on the same terminal they would tear the dashboard, so
//! `init_ring_logging` sends them to a `LogRing` instead; the dashboard shows the newest, and
//! when it closes every kept line is printed to stderr and later ones go straight there.

use std::collections::VecDeque;
use std::io::{self, IsTerminal, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, Once, OnceLock};
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::{bounded, Receiver, RecvTimeoutError};
use crossterm::event::{self, Event as TermEvent, KeyCode, KeyEventKind, KeyModifiers};
use crossterm::terminal::{
    disable_raw_mode, enable_raw_mode, EnterAlternateScreen, LeaveAlternateScreen,
};
use crossterm::{cursor, execute};
use ratatui::backend::CrosstermBackend;
use ratatui::Terminal;
use tracing_subscriber::EnvFilter;

use super::{Dashboard, Snapshot, LOG_LINES};

/// Longest wait for the drawing thread to restore the terminal and end.
pub const CLOSE_WAIT: Duration = Duration::from_secs(1);
/// Log lines a `LogRing` keeps (older ones are counted, then dropped).
pub const RING_LINES: usize = 2000;
/// How often the drawing thread looks at keys, the next snapshot and the close request.
const POLL: Duration = Duration::from_millis(100);
/// The footer once `q` or Ctrl-C was pressed.
const STOPPING: &str = "stopping: finishing the report (as on SIGINT)";

/// Why the dashboard could not start.
#[derive(Debug, thiserror::Error)]
pub enum TuiError {
    /// Standard output is not a terminal.
    #[error("stdout is not a terminal")]
    NotATerminal,
    /// Raw mode or the alternate screen could not be set up.
    #[error("setting up the terminal: {0}")]
    Setup(#[source] io::Error),
    /// The drawing thread could not be started.
    #[error("starting the dashboard thread: {0}")]
    Thread(#[source] io::Error),
}

/// True while raw mode and the alternate screen are on.
static ACTIVE: AtomicBool = AtomicBool::new(false);
static PANIC_HOOK: Once = Once::new();
static RING: OnceLock<LogRing> = OnceLock::new();

/// Leaves raw mode and the alternate screen and shows the cursor (once; later calls do
/// nothing).
pub fn restore_terminal() {
    if ACTIVE.swap(false, Ordering::AcqRel) {
        let _ = disable_raw_mode();
        let _ = execute!(io::stdout(), LeaveAlternateScreen, cursor::Show);
    }
}

/// Restores the terminal when dropped (the drawing thread's guard, also while unwinding).
struct RestoreOnDrop;

impl Drop for RestoreOnDrop {
    fn drop(&mut self) {
        restore_terminal();
    }
}

fn install_panic_hook() {
    PANIC_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            restore_terminal();
            if let Some(ring) = RING.get() {
                ring.release_if_free();
            }
            previous(info);
        }));
    });
}

/// The newest log lines, kept while the dashboard owns the terminal.
#[derive(Debug, Clone, Default)]
pub struct LogRing(Arc<Mutex<RingState>>);

#[derive(Debug, Default)]
struct RingState {
    lines: VecDeque<String>,
    dropped: u64,
    /// Lines go straight to stderr.
    released: bool,
    /// The start of a line not yet ended by '\n'.
    partial: Vec<u8>,
}

impl LogRing {
    fn state(&self) -> MutexGuard<'_, RingState> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The newest `n` lines, oldest first.
    pub fn tail(&self, n: usize) -> Vec<String> {
        let st = self.state();
        st.lines
            .iter()
            .skip(st.lines.len().saturating_sub(n))
            .cloned()
            .collect()
    }

    /// Prints every kept line to stderr (with a count of those dropped) and sends later lines
    /// straight there.
    pub fn release(&self) {
        let mut st = self.state();
        flush_to_stderr(&mut st);
    }

    /// [`LogRing::release`] unless the ring is locked (the panic hook must not wait).
    fn release_if_free(&self) {
        if let Ok(mut st) = self.0.try_lock() {
            flush_to_stderr(&mut st);
        }
    }

    fn write_bytes(&self, buf: &[u8]) -> io::Result<()> {
        let mut st = self.state();
        if st.released {
            drop(st);
            return io::stderr().write_all(buf);
        }
        st.partial.extend_from_slice(buf);
        while let Some(end) = st.partial.iter().position(|&b| b == b'\n') {
            let line: Vec<u8> = st.partial.drain(..=end).collect();
            let text = String::from_utf8_lossy(&line[..line.len() - 1]).into_owned();
            st.lines.push_back(text);
            if st.lines.len() > RING_LINES {
                st.lines.pop_front();
                st.dropped += 1;
            }
        }
        Ok(())
    }
}

fn flush_to_stderr(st: &mut RingState) {
    if st.released {
        return;
    }
    st.released = true;
    let mut err = io::stderr().lock();
    if st.dropped > 0 {
        let _ = writeln!(err, "({} earlier log lines dropped)", st.dropped);
    }
    for line in st.lines.drain(..) {
        let _ = writeln!(err, "{line}");
    }
    if !st.partial.is_empty() {
        let _ = err.write_all(&st.partial);
        st.partial.clear();
    }
}

/// A writer of one log event into a `LogRing`.
pub struct RingWriter(LogRing);

impl Write for RingWriter {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.0.write_bytes(buf)?;
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// Installs the process's log subscriber like `cli_support::logging::init` (`RUST_LOG`, default
/// `info`, no target, no time) but writing into the returned ring (plain text, no colours).
pub fn init_ring_logging(program: &'static str) -> LogRing {
    let ring = RING.get_or_init(LogRing::default).clone();
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let writer = ring.clone();
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(move || RingWriter(writer.clone()))
        .with_ansi(false)
        .with_target(false)
        .without_time()
        .try_init();
    tracing::debug!(program, "logging initialised (into the dashboard's log)");
    ring
}

/// What the analysis and the drawing thread share.
#[derive(Debug, Default)]
struct Shared {
    latest: Mutex<Option<Snapshot>>,
    closing: AtomicBool,
}

/// The dashboard on this process's terminal; dropping it restores the terminal.
#[derive(Debug)]
pub struct TerminalDashboard {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
    done: Receiver<()>,
    ring: Option<LogRing>,
}

impl TerminalDashboard {
    /// Takes the terminal (stdout) and starts the drawing thread. `ring` holds the log lines
    /// while the dashboard is up (released when it closes, also when this fails).
    pub fn start(run_id: &str, ring: Option<LogRing>) -> Result<Self, TuiError> {
        let fail = |e: TuiError, ring: &Option<LogRing>| {
            restore_terminal();
            if let Some(r) = ring {
                r.release();
            }
            e
        };
        if !io::stdout().is_terminal() {
            return Err(fail(TuiError::NotATerminal, &ring));
        }
        install_panic_hook();
        enable_raw_mode().map_err(|e| fail(TuiError::Setup(e), &ring))?;
        ACTIVE.store(true, Ordering::Release);
        execute!(io::stdout(), EnterAlternateScreen, cursor::Hide)
            .map_err(|e| fail(TuiError::Setup(e), &ring))?;
        let terminal = Terminal::new(CrosstermBackend::new(io::stdout()))
            .map_err(|e| fail(TuiError::Setup(e), &ring))?;
        let shared = Arc::new(Shared::default());
        let (done_tx, done) = bounded::<()>(1);
        let thread = {
            let shared = Arc::clone(&shared);
            let thread_ring = ring.clone();
            let run_id = run_id.to_string();
            std::thread::Builder::new()
                .name("dashboard".into())
                .spawn(move || {
                    let guard = RestoreOnDrop;
                    draw_loop(terminal, &shared, thread_ring.as_ref(), run_id);
                    drop(guard);
                    let _ = done_tx.send(());
                })
                .map_err(|e| fail(TuiError::Thread(e), &ring))?
        };
        Ok(Self {
            shared,
            thread: Some(thread),
            done,
            ring,
        })
    }

    /// Hands `snapshot` to the drawing thread (replacing one it has not drawn yet); never
    /// blocks beyond the mutex the drawing thread holds for a pointer swap.
    pub fn publish(&self, snapshot: Snapshot) {
        let mut slot = self.shared.latest.lock().unwrap_or_else(|e| e.into_inner());
        *slot = Some(snapshot);
    }
}

impl Drop for TerminalDashboard {
    fn drop(&mut self) {
        self.shared.closing.store(true, Ordering::Release);
        match self.done.recv_timeout(CLOSE_WAIT) {
            // Ended (or panicked: its guard restored the terminal while unwinding).
            Ok(()) | Err(RecvTimeoutError::Disconnected) => {
                if let Some(t) = self.thread.take() {
                    let _ = t.join();
                }
            }
            Err(RecvTimeoutError::Timeout) => {
                // A terminal that blocks writes: leave the thread; the report must not wait.
                tracing::warn!(
                    "the dashboard did not stop within {CLOSE_WAIT:?} (a blocked terminal?)"
                );
            }
        }
        if let Some(r) = &self.ring {
            r.release();
        }
    }
}

/// Whether SIGINT has a handler (iceoryx2 installs one with the monitor's node): before that, a
/// SIGINT would kill the process with the terminal still raw.
fn sigint_has_a_handler() -> bool {
    // SAFETY: a query only (no new action); `old` is a plain C struct written by the call.
    unsafe {
        let mut old: libc::sigaction = std::mem::zeroed();
        libc::sigaction(libc::SIGINT, std::ptr::null(), &mut old) == 0
            && old.sa_sigaction != libc::SIG_DFL
            && old.sa_sigaction != libc::SIG_IGN
    }
}

/// Ends the monitor the way SIGINT does: sends it one.
fn request_stop() {
    // SAFETY: kill(2) on our own pid with a signal the process handles.
    unsafe {
        libc::kill(libc::getpid(), libc::SIGINT);
    }
}

/// Whether a key asks to stop: `q`, `Q` or Ctrl-C (raw mode turns Ctrl-C into a key).
fn is_quit(code: KeyCode, modifiers: KeyModifiers) -> bool {
    matches!(code, KeyCode::Char('q') | KeyCode::Char('Q'))
        || (code == KeyCode::Char('c') && modifiers.contains(KeyModifiers::CONTROL))
}

fn draw_loop(
    mut terminal: Terminal<CrosstermBackend<io::Stdout>>,
    shared: &Shared,
    ring: Option<&LogRing>,
    run_id: String,
) {
    let mut snap = Snapshot {
        run_id,
        note: Some("waiting for the first second of the run".into()),
        ..Snapshot::default()
    };
    let mut dirty = true;
    let mut stopping = false;
    let mut signal_pending = false;
    while !shared.closing.load(Ordering::Acquire) && ACTIVE.load(Ordering::Acquire) {
        let next = shared
            .latest
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .take();
        if let Some(s) = next {
            snap = s;
            if stopping {
                snap.note = Some(STOPPING.into());
            }
            dirty = true;
        }
        if dirty {
            snap.log = match ring {
                Some(r) => r.tail(LOG_LINES),
                None => vec!["(log lines go to stderr)".into()],
            };
            if terminal
                .draw(|f| f.render_widget(Dashboard(&snap), f.area()))
                .is_err()
            {
                return; // the terminal is gone: the monitor goes on without its dashboard
            }
            dirty = false;
        }
        if signal_pending && sigint_has_a_handler() {
            request_stop();
            signal_pending = false;
        }
        match event::poll(POLL) {
            Ok(true) => match event::read() {
                Ok(TermEvent::Key(k)) if k.kind != KeyEventKind::Release => {
                    if is_quit(k.code, k.modifiers) && !stopping {
                        stopping = true;
                        signal_pending = true;
                        snap.note = Some(STOPPING.into());
                        dirty = true;
                    }
                }
                Ok(TermEvent::Resize(..)) => dirty = true,
                Ok(_) => {}
                Err(_) => std::thread::sleep(POLL),
            },
            Ok(false) => {}
            Err(_) => std::thread::sleep(POLL),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ring_keeps_whole_lines_and_bounds_them() {
        let ring = LogRing::default();
        let mut w = RingWriter(ring.clone());
        w.write_all(b"one\ntw").expect("written");
        w.write_all(b"o\n").expect("written");
        assert_eq!(ring.tail(5), vec!["one".to_string(), "two".to_string()]);
        for i in 0..RING_LINES + 3 {
            w.write_all(format!("line {i}\n").as_bytes())
                .expect("written");
        }
        let st = ring.state();
        assert_eq!(st.lines.len(), RING_LINES);
        assert_eq!(st.dropped, 5);
        drop(st);
        assert_eq!(ring.tail(1), vec![format!("line {}", RING_LINES + 2)]);
    }

    #[test]
    fn quit_keys() {
        assert!(is_quit(KeyCode::Char('q'), KeyModifiers::NONE));
        assert!(is_quit(KeyCode::Char('c'), KeyModifiers::CONTROL));
        assert!(!is_quit(KeyCode::Char('c'), KeyModifiers::NONE));
        assert!(!is_quit(KeyCode::Enter, KeyModifiers::NONE));
    }

    #[test]
    fn without_a_terminal_start_refuses_and_leaves_nothing_raw() {
        if io::stdout().is_terminal() {
            return; // a developer's terminal: this test is about CI's pipes
        }
        let ring = LogRing::default();
        let err = TerminalDashboard::start("t", Some(ring.clone())).expect_err("no terminal");
        assert!(matches!(err, TuiError::NotATerminal), "{err}");
        assert!(!ACTIVE.load(Ordering::Acquire));
        assert!(ring.state().released);
    }
}
