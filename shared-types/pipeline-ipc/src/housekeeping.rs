//! Termination requests, cleanup after killed processes and a listing of a run's services and
//! nodes (for `launch/`, the tests and the monitor's process discovery).

use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;

use crate::services::RunId;
use crate::IpcError;

use std::sync::atomic::{AtomicBool, Ordering};

static TERMINATION: AtomicBool = AtomicBool::new(false);

/// True once SIGINT or SIGTERM was received (and forever after). iceoryx2's default signal
/// handling (active once a node exists) swallows both, so every hand-written loop must poll this.
/// iceoryx2's own `SignalHandler::termination_requested()` *consumes* the signal (a second call
/// says false), so the answer is latched here.
pub fn termination_requested() -> bool {
    if TERMINATION.load(Ordering::Relaxed) {
        return true;
    }
    if iceoryx2_bb_posix::signal::SignalHandler::termination_requested() {
        TERMINATION.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// Remembers a termination request that iceoryx2 consumed (a WaitSet run that returned
/// `TerminationRequest`), so that [`termination_requested`] says true from now on.
pub(crate) fn latch_termination() {
    TERMINATION.store(true, Ordering::Relaxed);
}

/// Runs `waitset` with `on_event` until SIGINT/SIGTERM or until the callback stops it.
/// iceoryx2 0.10 returns `Interrupt` for *any* EINTR of its epoll (SIGCONT after a SIGSTOP, a
/// debugger, SIGWINCH...): those are resumed here, only real termination requests end the loop.
pub fn run_waitset<F>(waitset: &WaitSet<ipc::Service>, mut on_event: F) -> Result<(), IpcError>
where
    F: FnMut(WaitSetAttachmentId<ipc::Service>) -> CallbackProgression,
{
    use iceoryx2::waitset::WaitSetRunResult;
    loop {
        let result = waitset
            .wait_and_process(&mut on_event)
            .map_err(|e| IpcError::ipc("wait", "waitset", e))?;
        match result {
            WaitSetRunResult::TerminationRequest => {
                // The WaitSet consumed the signal: remember it for the other loops.
                latch_termination();
                return Ok(());
            }
            WaitSetRunResult::Interrupt if termination_requested() => return Ok(()),
            WaitSetRunResult::StopRequest => return Ok(()),
            WaitSetRunResult::Interrupt | WaitSetRunResult::AllEventsHandled => continue,
        }
    }
}

/// iceoryx2 logs at error level and above unless `IOX2_LOG_LEVEL` says otherwise (it warns
/// about the missing config file otherwise, on every start).
pub fn quiet_iceoryx_logs() {
    set_log_level_from_env_or(LogLevel::Error);
}

/// One iceoryx2 node of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NodeEntry {
    /// The node's name (`ycoo/<run>/<role>`).
    pub name: String,
    /// The process id that created it.
    pub pid: i32,
    /// Whether that process is alive.
    pub alive: bool,
}

/// Every node whose name starts with the run's prefix (alive or dead).
pub fn list_nodes(run: &RunId) -> Result<Vec<NodeEntry>, IpcError> {
    let prefix = run.prefix();
    let mut out = Vec::new();
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        let entry = match &state {
            NodeState::Alive(view) => view.details().as_ref().map(|d| (d, true)),
            NodeState::Dead(view) => view.details().as_ref().map(|d| (d, false)),
            _ => None,
        };
        if let Some((details, alive)) = entry {
            let name = details.name().as_str().to_string();
            if name.starts_with(&prefix) {
                out.push(NodeEntry {
                    name,
                    pid: details.process_id().value(),
                    alive,
                });
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::ipc("list nodes", run.as_str(), e))?;
    Ok(out)
}

/// What [`remove_stale`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CleanupReport {
    /// Dead nodes whose resources are gone.
    pub removed: usize,
    /// Dead nodes still there after the retries.
    pub failed: usize,
}

/// Removes the resources of every dead node of the run (a killed process leaves its shared
/// memory in /dev/shm/iox2_* and its metadata in /tmp/iceoryx2). Another process may clean the
/// same node at the same time (iceoryx2 also cleans dead nodes when a node is created): a node
/// that is gone afterwards counts as removed, only one still dead counts as failed.
///
/// A removal that races with another cleaner can find the node's cleanup lock taken and leave
/// it for the moment, so the removal is retried a few times (up to about a second) before a node
/// still dead counts as failed.
pub fn remove_stale(run: &RunId) -> Result<CleanupReport, IpcError> {
    const ATTEMPTS: usize = 20;
    const PAUSE: std::time::Duration = std::time::Duration::from_millis(50);
    let found = dead_nodes(run)?.len();
    let mut failed = found;
    for attempt in 0..ATTEMPTS {
        let dead = dead_nodes(run)?;
        failed = dead.len();
        if failed == 0 {
            break;
        }
        for view in dead {
            let _ = view.try_remove_stale_resources();
        }
        failed = dead_nodes(run)?.len();
        if failed == 0 {
            break;
        }
        if attempt + 1 < ATTEMPTS {
            std::thread::sleep(PAUSE);
        }
    }
    Ok(CleanupReport {
        removed: found.saturating_sub(failed),
        failed,
    })
}

type DeadNode = iceoryx2::node::DeadNodeView<ipc::Service>;

/// The dead nodes whose details (`None`: unreadable) satisfy `wanted`; `what` names the listing
/// in an error.
fn dead_nodes_where(
    what: &str,
    wanted: impl Fn(Option<&iceoryx2::node::NodeDetails>) -> bool,
) -> Result<Vec<DeadNode>, IpcError> {
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::Dead(view) = state {
            if wanted(view.details().as_ref()) {
                dead.push(view);
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::ipc("list nodes", what, e))?;
    Ok(dead)
}

/// The run's dead nodes: those named under its prefix (one without readable details is an
/// orphan, [`orphan_nodes`]).
fn dead_nodes(run: &RunId) -> Result<Vec<DeadNode>, IpcError> {
    let prefix = run.prefix();
    dead_nodes_where(run.as_str(), |d| {
        d.is_some_and(|d| d.name().as_str().starts_with(&prefix))
    })
}

/// The ids of the dead nodes whose details (name, process) cannot be read: orphans of a process
/// that died while its node was being created or removed. No run can claim them, and they are
/// dead, so nobody uses them; iceoryx2's own clean-up can fail on them and leave them for good.
pub fn orphan_nodes() -> Result<Vec<u128>, IpcError> {
    Ok(orphan_views()?.iter().map(|v| v.id().value()).collect())
}

fn orphan_views() -> Result<Vec<DeadNode>, IpcError> {
    dead_nodes_where("orphans", |d| d.is_none())
}

/// Removes every orphan node ([`orphan_nodes`]): through iceoryx2 first; what that leaves (a node
/// whose tags name services that are gone) by removing the node's files, its directory
/// `NODE_DIR/<id>/` and its monitor files `NODE_DIR/iox2_<id>.node_monitor*`, which only a dead
/// node (its monitor lock not held, as iceoryx2 just said) may lose.
pub fn remove_orphans() -> Result<CleanupReport, IpcError> {
    let orphans = orphan_views()?;
    let node_dir = Config::global_config().global.node_dir().to_string();
    let node_dir = std::path::Path::new(&node_dir);
    let mut report = CleanupReport::default();
    for view in orphans {
        let id = view.id().value();
        let _ = view.try_remove_stale_resources();
        if !orphan_nodes()?.contains(&id) {
            report.removed += 1;
            continue;
        }
        let dir = node_dir.join(id.to_string());
        let monitor_prefix = format!("iox2_{id}.node_monitor");
        let mut ok = match std::fs::remove_dir_all(&dir) {
            Ok(()) => true,
            Err(e) => e.kind() == std::io::ErrorKind::NotFound,
        };
        if let Ok(entries) = std::fs::read_dir(node_dir) {
            for entry in entries.flatten() {
                if entry
                    .file_name()
                    .to_string_lossy()
                    .starts_with(&monitor_prefix)
                {
                    ok &= std::fs::remove_file(entry.path()).is_ok();
                }
            }
        }
        if ok && !orphan_nodes()?.contains(&id) {
            report.removed += 1;
        } else {
            report.failed += 1;
        }
    }
    Ok(report)
}

/// Names of the services of the run that still exist.
pub fn list_services(run: &RunId) -> Result<Vec<String>, IpcError> {
    use iceoryx2::service::Service;
    let prefix = run.prefix();
    let mut out = Vec::new();
    ipc::Service::list(Config::global_config(), |details| {
        let name = details.static_details.name().as_str();
        if name.starts_with(&prefix) {
            out.push(name.to_string());
        }
        CallbackProgression::Continue
    })
    .map_err(|e| IpcError::ipc("list services", run.as_str(), e))?;
    out.sort();
    out.dedup();
    Ok(out)
}
