//! The one wait loop of a pipeline reader ([`serve`]): how a process waits for the samples of one
//! [`Receiver`] and hands them to its `drain` callback, in one of three [`WaitMode`]s:
//!
//! * `waitset`: sleep in a WaitSet on the service's event, woken also every [`RESCUE_INTERVAL`]
//!   (a lost wake-up costs at most that delay, see there);
//! * `spin`: busy-poll the receiver (a whole core), looking for a termination request every
//!   [`SPIN_CHECK_EVERY`] empty polls;
//! * `predictive`: `pipeline_rt::predictive::PredictiveWaiter` learns the stream's period from the
//!   publish times `drain` reports; sleep (absolute deadline) to its margin before the next
//!   sample, poll until its window after it, then fall back to one WaitSet wait (notification or
//!   the rescue interval), so a stopped publisher costs no CPU.
//!
//! Every mode ends on SIGINT/SIGTERM (iceoryx2 swallows them: the latched
//! [`termination_requested`] is checked), when `drain` says [`Drained::Finished`], or on the first
//! error.

use std::cell::Cell;
use std::fmt::Debug;
use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::waitset::WaitSetRunResult;
use pipeline_rt::clock::monotonic_ns;
use pipeline_rt::predictive::PredictiveWaiter;

use crate::housekeeping::{latch_termination, run_waitset, termination_requested};
use crate::ports::Receiver;
use crate::IpcError;

/// Safety-net wake-up of the WaitSet. Reading iceoryx2-cal 0.10 (`event/common.rs`), a listener
/// sets its "notified" state back to idle *before* it empties its socket, so a notification that
/// lands in between has its datagram swallowed while the state says "notified", and the following
/// notifies then skip the socket: a lost wake-up (cf. upstream issue #1811). Every interval the
/// receiver is cleared and drained anyway, so such a loss costs at most this delay (and shows as
/// deadline misses), for 100 extra wake-ups a second.
pub const RESCUE_INTERVAL: Duration = Duration::from_millis(10);

/// `--wait spin`: empty polls between two looks for a termination request.
pub const SPIN_CHECK_EVERY: u32 = 4096;

/// How a reader waits for the next sample (`--wait` of `estimator-run`, `tracker-run`,
/// `pipeline-launch` and `pipeline-tool bench-hop`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
#[cfg_attr(
    feature = "serde",
    derive(serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum WaitMode {
    /// Sleep in an iceoryx2 WaitSet until the service's event fires (low CPU).
    Waitset,
    /// Busy-poll the subscriber (lowest latency, one full core).
    Spin,
    /// Sleep until shortly before the next sample is due (learned from the stream's publish
    /// times and this process's wake-up lateness), poll briefly, fall back to the WaitSet.
    Predictive,
}

impl WaitMode {
    /// The flag value (`waitset`, `spin`, `predictive`).
    pub fn name(self) -> &'static str {
        match self {
            WaitMode::Waitset => "waitset",
            WaitMode::Spin => "spin",
            WaitMode::Predictive => "predictive",
        }
    }
}

/// What the predictive mode does between two empty polls of its window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PollPause {
    /// `sched_yield`: readers sharing a core poll in the same window, and a yield lets the other
    /// one look too instead of waiting for the next tick.
    Yield,
    /// A spin-loop hint only (the reader keeps its core).
    Spin,
}

impl PollPause {
    fn pause(self) {
        match self {
            PollPause::Yield => std::thread::yield_now(),
            PollPause::Spin => std::hint::spin_loop(),
        }
    }
}

/// What one call of the `drain` callback of [`serve`] found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Drained {
    /// No sample was pending.
    Nothing,
    /// Every pending sample was handled; the newest was published at `publish_ns`
    /// (CLOCK_MONOTONIC, what the predictive mode learns from).
    Newest {
        /// When the newest handled sample was published, ns CLOCK_MONOTONIC.
        publish_ns: u64,
    },
    /// The reader is done (e.g. it saw the run's last sample): the loop ends.
    Finished,
}

impl From<Option<u64>> for Drained {
    /// The publish time of the newest handled sample, if any.
    fn from(newest_publish_ns: Option<u64>) -> Self {
        match newest_publish_ns {
            Some(publish_ns) => Drained::Newest { publish_ns },
            None => Drained::Nothing,
        }
    }
}

/// Waits for the samples of `receiver` in `mode` and calls `drain` to handle every pending one,
/// until SIGINT/SIGTERM, [`Drained::Finished`] or the first error (of `drain`, or of iceoryx2,
/// converted into `E`). `poll` is the pause between two empty polls of the predictive window.
/// Before each `drain` of a WaitSet wake-up the receiver's notifications are consumed.
///
/// # Example
///
/// A reader in one process with its publisher: three radar samples, the last flagged
/// `RADAR_LAST`, are waited for in each mode and drained until the last one ends the loop:
///
/// ```
/// use pipeline_ipc::housekeeping::{list_services, quiet_iceoryx_logs};
/// use pipeline_ipc::ports::{Receiver, Sender};
/// use pipeline_ipc::services::{self, RunId};
/// use pipeline_ipc::wait::{serve, Drained, PollPause, WaitMode};
/// use pipeline_ipc::IpcError;
/// use wire::payload::{RadarSample, RADAR_LAST, RADAR_VALID};
///
/// # fn main() -> Result<(), IpcError> {
/// quiet_iceoryx_logs();
/// let run = RunId::new(&format!("doc-serve-{}", std::process::id()))?;
/// {
///     let node = services::create_node(&run, "doc")?;
///     let radar = services::radar_service(&node, &run)?;
///     let events = services::event_service(&node, &run, services::RADAR)?;
///     let rx = Receiver::new(&radar, &events)?;
///     let tx = Sender::new(&radar, &events)?;
///     for mode in [WaitMode::Waitset, WaitMode::Spin, WaitMode::Predictive] {
///         for seq in 0..3u64 {
///             tx.send(RadarSample {
///                 seq,
///                 t_sim_s: seq as f64 * 1e-3,
///                 publish_ns: pipeline_rt::clock::monotonic_ns(),
///                 flags: RADAR_VALID | if seq == 2 { RADAR_LAST } else { 0 },
///                 ..RadarSample::default()
///             })?;
///         }
///         let mut seen = Vec::new();
///         serve(&rx, mode, PollPause::Yield, || {
///             let mut newest = None;
///             while let Some(s) = rx.receive()? {
///                 seen.push(s.seq);
///                 if s.is_last() {
///                     return Ok(Drained::Finished);
///                 }
///                 newest = Some(s.publish_ns);
///             }
///             Ok::<_, IpcError>(Drained::from(newest))
///         })?;
///         assert_eq!(seen, [0, 1, 2], "{}", mode.name());
///     }
/// }
/// assert!(list_services(&run)?.is_empty());
/// # Ok(())
/// # }
/// ```
pub fn serve<P, H, E>(
    receiver: &Receiver<P, H>,
    mode: WaitMode,
    poll: PollPause,
    drain: impl FnMut() -> Result<Drained, E>,
) -> Result<(), E>
where
    P: IceoryxSend + Debug + ?Sized + 'static,
    H: ZeroCopySend + Debug + 'static,
    E: From<IpcError>,
{
    if mode == WaitMode::Spin {
        return serve_spin(drain);
    }
    let waitset = WaitSetBuilder::new()
        .create::<ipc::Service>()
        .map_err(|e| IpcError::ipc("create", "waitset", e))?;
    let notified = waitset
        .attach_notification(receiver)
        .map_err(|e| IpcError::ipc("attach listener to", "waitset", e))?;
    let sleeper = Sleeper {
        receiver,
        waitset: &waitset,
        notified,
    };
    if mode == WaitMode::Predictive {
        sleeper.serve_predictive(poll, drain)
    } else {
        sleeper.serve_waitset(drain)
    }
}

/// A receiver attached to a WaitSet: the modes that sleep.
struct Sleeper<'w, 'r, P, H>
where
    P: IceoryxSend + Debug + ?Sized + 'static,
    H: ZeroCopySend + Debug + 'static,
{
    receiver: &'r Receiver<P, H>,
    waitset: &'w WaitSet<ipc::Service>,
    notified: WaitSetGuard<'w, 'r, ipc::Service>,
}

impl<P, H> Sleeper<'_, '_, P, H>
where
    P: IceoryxSend + Debug + ?Sized + 'static,
    H: ZeroCopySend + Debug + 'static,
{
    /// `waitset`: every notification and every [`RESCUE_INTERVAL`] clears and drains the
    /// receiver.
    fn serve_waitset<E: From<IpcError>>(
        self,
        mut drain: impl FnMut() -> Result<Drained, E>,
    ) -> Result<(), E> {
        let rescue = self
            .waitset
            .attach_interval(RESCUE_INTERVAL)
            .map_err(|e| IpcError::ipc("attach rescue interval to", "waitset", e))?;
        let failure: Cell<Option<E>> = Cell::new(None);
        let on_event = |id: WaitSetAttachmentId<ipc::Service>| {
            if id.has_event_from(&self.notified) || id.has_event_from(&rescue) {
                let drained = self
                    .receiver
                    .clear_events()
                    .map_err(E::from)
                    .and_then(|()| drain());
                match drained {
                    Ok(Drained::Finished) => return CallbackProgression::Stop,
                    Ok(_) => {}
                    Err(e) => {
                        failure.set(Some(e));
                        return CallbackProgression::Stop;
                    }
                }
            }
            CallbackProgression::Continue
        };
        // Returns on SIGINT/SIGTERM or when the callback stops it (not on SIGSTOP/SIGCONT).
        run_waitset(self.waitset, on_event)?;
        match failure.into_inner() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }

    /// `predictive`: sleep to the waiter's margin, poll its window, else one WaitSet wait (a
    /// notification or [`RESCUE_INTERVAL`]).
    fn serve_predictive<E: From<IpcError>>(
        self,
        poll: PollPause,
        mut drain: impl FnMut() -> Result<Drained, E>,
    ) -> Result<(), E> {
        let mut waiter = PredictiveWaiter::new();
        loop {
            if termination_requested() {
                return Ok(());
            }
            if let Some((wake_ns, until_ns)) = waiter.plan() {
                if wake_ns > monotonic_ns() {
                    pipeline_rt::sleep_until_ns(wake_ns, termination_requested);
                    waiter.on_wake(wake_ns, monotonic_ns());
                }
                let mut newest = None;
                loop {
                    match drain()? {
                        Drained::Finished => return Ok(()),
                        Drained::Newest { publish_ns } => {
                            newest = Some(publish_ns);
                            break;
                        }
                        Drained::Nothing => {}
                    }
                    if monotonic_ns() > until_ns {
                        break;
                    }
                    poll.pause();
                }
                match newest {
                    Some(publish_ns) => {
                        // the notifications of what was polled are not needed
                        self.receiver.clear_events()?;
                        waiter.on_sample(publish_ns);
                        continue;
                    }
                    None => waiter.on_miss(),
                }
            }
            // Fallback: wait for a notification (or the rescue interval), then take what is there.
            let mut failure = None;
            let result = self
                .waitset
                .wait_and_process_once_with_timeout(
                    |id| {
                        if id.has_event_from(&self.notified) {
                            if let Err(e) = self.receiver.clear_events() {
                                failure = Some(e);
                                return CallbackProgression::Stop;
                            }
                        }
                        CallbackProgression::Continue
                    },
                    RESCUE_INTERVAL,
                )
                .map_err(|e| IpcError::ipc("wait", "waitset", e))?;
            if let Some(e) = failure {
                return Err(e.into());
            }
            match drain()? {
                Drained::Finished => return Ok(()),
                Drained::Newest { publish_ns } => waiter.on_sample(publish_ns),
                Drained::Nothing => {}
            }
            if matches!(result, WaitSetRunResult::TerminationRequest) {
                // The WaitSet consumed the signal: remember it for the other loops.
                latch_termination();
                return Ok(());
            }
        }
    }
}

/// `spin`: drain without pause, looking for a termination request every [`SPIN_CHECK_EVERY`]
/// empty drains.
fn serve_spin<E>(mut drain: impl FnMut() -> Result<Drained, E>) -> Result<(), E> {
    let mut idle = 0u32;
    loop {
        match drain()? {
            Drained::Finished => return Ok(()),
            Drained::Newest { .. } => idle = 0,
            Drained::Nothing => {
                idle = idle.wrapping_add(1);
                if idle.is_multiple_of(SPIN_CHECK_EVERY) && termination_requested() {
                    return Ok(());
                }
                std::hint::spin_loop();
            }
        }
    }
}
