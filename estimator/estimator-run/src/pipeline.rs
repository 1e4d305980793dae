//! The iceoryx2 shell of `estimator-run`: ports, the wait (`pipeline_ipc::wait`), timestamps and
//! the per-sample compute time (thread CPU clock); input sanity (counted, see [`Counters`]), the
//! innovation gate, and the make-before-break start-up of a replacement process:
//!
//! * `--seed-from-slot`: radar samples are buffered (the radar history of this process) while it
//!   listens to the estimates published under its own slot name by *another* pid; the newest one
//!   becomes the initial state at its own time, and the buffered samples after its seq are
//!   replayed (a process-level bumpless transfer). Without a seed within `--seed-timeout-s`, the
//!   configured start-up (`--acquire`, `--scenario`, `--init`) runs over the buffer instead.
//! * standby (any of `--seed-from-slot`, `--warmup-s`, `--ready-file`): nothing is published
//!   until the tracker has started and stepped `--warmup-s` of simulated time; then the process
//!   announces `ready` (stderr line, and the ready file written atomically) and publishes.

use std::collections::VecDeque;
use std::path::PathBuf;

use anyhow::Context;
use cli_support::atomic_file::write_atomic;
use cli_support::exit::BadInput;
use estimator_core::estimate::Position;
use pipeline_ipc::housekeeping::quiet_iceoryx_logs;
use pipeline_ipc::ports::{Poller, Receiver, Sender};
use pipeline_ipc::wait::{self, Drained, PollPause, WaitMode};
use pipeline_ipc::{services, RunId};
use pipeline_rt as rt;
use pipeline_rt::clock::{monotonic_ns, publish_stamp_ns, thread_cpu_ns};
use pipeline_rt::host::this_host_id;
use wire::payload::decode_name;
use wire::payload::{
    encode_instance_name, AnswerTimes, Estimate, RadarSample, VehicleState, NAME_LEN,
    RADAR_DROPOUT, RADAR_LAST, RADAR_VALID,
};

use estimator_core::intake::{Refusal, SampleIntake};

pub struct Settings {
    pub run_id: String,
    pub name: String,
    pub algo_code: u32,
    pub wait: WaitMode,
    pub cpu: Option<usize>,
    pub rt_priority: Option<i32>,
    pub startup: Startup,
}

/// Builds a stepper for a start-up policy (`None` = the configured one).
pub type MakeTracker =
    Box<dyn Fn(Option<estimator_core::intake::InitPolicy>) -> anyhow::Result<SampleIntake>>;

/// How a replacement process starts (see the module docs).
pub struct Startup {
    pub seed_from_slot: bool,
    pub seed_timeout_s: f64,
    pub warmup_s: f64,
    pub ready_file: Option<PathBuf>,
    /// Builds the stepper for a start-up policy (`None` = the configured one).
    pub make: MakeTracker,
}

/// Every flag bit the radar ABI defines; a sample with any other bit set is refused.
const RADAR_KNOWN_FLAGS: u32 = RADAR_VALID | RADAR_DROPOUT | RADAR_LAST;

/// Radar samples kept while waiting for a seed (4 s at 1 kHz).
const SEED_BUFFER: usize = 4096;

/// Per-process counters printed at exit (one JSON line, `stats {..}`).
#[derive(Default, serde::Serialize)]
struct Counters {
    answered: u64,
    /// Radar samples with the seq of the previous one (a duplicate on the wire): skipped.
    duplicate_seq: u64,
    /// Radar samples with a seq below the previous one (reordered): skipped.
    out_of_order_seq: u64,
    /// Radar samples whose time is before the previous one's: skipped.
    time_backwards: u64,
    /// Radar samples whose time is NaN or infinite: skipped.
    non_finite_time: u64,
    /// Radar samples whose seq or time jumps implausibly far (see the library `SampleIntake`):
    /// skipped, never the new reference.
    implausible: u64,
    /// Radar samples with a position beyond any road: skipped.
    implausible_position: u64,
    /// Radar samples with flag bits the ABI does not define: skipped.
    unknown_flags: u64,
    /// Samples flagged valid with a NaN/infinite position: coasted through.
    non_finite: u64,
    /// Measurements farther than the gate from the estimate: coasted through.
    gated: u64,
    /// Samples stepped before the process was ready (warm-up, seed replay), not published.
    warmup_steps: u64,
    seeded_from_pid: u32,
    seeded_at_seq: Option<u64>,
}

struct Seeding {
    since_ns: u64,
    buffer: VecDeque<RadarSample>,
    best: Option<Estimate>,
    estimates: Poller<Estimate>,
}

struct Worker {
    stepper: Option<SampleIntake>,
    name: [u8; NAME_LEN],
    slot: String,
    tag: String,
    algo: u32,
    pid: u32,
    /// This process's host id (`pipeline_rt::host`), read before the loop.
    host_id: u64,
    counters: Counters,
    estimates: Sender<Estimate>,
    startup: Startup,
    seeding: Option<Seeding>,
    standby: bool,
    ready: bool,
    start_t_s: Option<f64>,
}

impl Worker {
    fn handle(&mut self, radar: &RadarSample) -> anyhow::Result<()> {
        if let Some(seeding) = self.seeding.as_mut() {
            if seeding.buffer.len() == SEED_BUFFER {
                seeding.buffer.pop_front();
            }
            seeding.buffer.push_back(*radar);
            while let Some(e) = seeding.estimates.receive()? {
                if e.pid != self.pid
                    && decode_name(&e.name) == self.slot
                    && seeding.best.is_none_or(|b| e.seq > b.seq)
                {
                    seeding.best = Some(e);
                }
            }
            let waited_s = monotonic_ns().saturating_sub(seeding.since_ns) as f64 * 1e-9;
            if seeding.best.is_none() && waited_s < self.startup.seed_timeout_s {
                return Ok(());
            }
            let Some(seeding) = self.seeding.take() else {
                return Ok(());
            };
            let mut replay: Vec<RadarSample> = seeding.buffer.into_iter().collect();
            match seeding.best {
                Some(e) => {
                    let state = vehicle::State::new(
                        e.state.x_m,
                        e.state.y_m,
                        e.state.v_mps,
                        e.state.psi_rad,
                    );
                    let mut stepper = (self.startup.make)(Some(
                        estimator_core::intake::InitPolicy::Given(state),
                    ))?;
                    // The seed's own instant starts the tracker at the seed's state.
                    stepper
                        .on_radar(e.seq, e.t_sim_s, None)
                        .map_err(|err| anyhow::anyhow!("seeding at t = {}: {err}", e.t_sim_s))?;
                    self.stepper = Some(stepper);
                    self.start_t_s = Some(e.t_sim_s);
                    self.counters.seeded_from_pid = e.pid;
                    self.counters.seeded_at_seq = Some(e.seq);
                    replay.retain(|r| r.seq > e.seq);
                    tracing::info!(
                        "{}: seeded from pid {} at seq {} (t = {:.3} s), replaying {} buffered radar samples",
                        self.tag, e.pid, e.seq, e.t_sim_s, replay.len()
                    );
                }
                None => {
                    self.stepper = Some((self.startup.make)(None)?);
                    tracing::info!(
                        "{}: no estimate of slot '{}' within {} s: configured start-up over {} buffered samples",
                        self.tag, self.slot, self.startup.seed_timeout_s, replay.len()
                    );
                }
            }
            for r in &replay {
                self.step(r)?;
            }
            return Ok(());
        }
        self.step(radar)
    }

    fn step(&mut self, radar: &RadarSample) -> anyhow::Result<()> {
        let receive_ns = monotonic_ns();
        if radar.flags & !RADAR_KNOWN_FLAGS != 0 {
            self.counters.unknown_flags += 1;
            return Ok(());
        }
        let mut measurement = None;
        if radar.is_valid() {
            if radar.x_m.is_finite() && radar.y_m.is_finite() {
                measurement = Some(Position::new(radar.x_m, radar.y_m));
            } else {
                self.counters.non_finite += 1;
            }
        }
        let Some(stepper) = self.stepper.as_mut() else {
            return Ok(());
        };
        // The tracker judges seq and time (duplicates, reordering, implausible jumps) and bounds
        // the work of one sample; what it refuses is counted here and not answered.
        let cpu0 = thread_cpu_ns();
        let stepped = stepper.on_radar(radar.seq, radar.t_sim_s, measurement);
        let compute_ns = thread_cpu_ns().saturating_sub(cpu0);
        let est = match stepped {
            Ok(est) => est,
            Err(refused) => {
                let c = &mut self.counters;
                match refused.refusal() {
                    Refusal::DuplicateSeq => c.duplicate_seq += 1,
                    Refusal::OutOfOrderSeq => c.out_of_order_seq += 1,
                    Refusal::TimeBackwards => c.time_backwards += 1,
                    Refusal::NonFiniteTime => c.non_finite_time += 1,
                    Refusal::Implausible => c.implausible += 1,
                    Refusal::ImplausiblePosition => c.implausible_position += 1,
                }
                return Ok(());
            }
        };
        let acquiring = est
            .status
            .has(estimator_core::estimate::EstimateStatus::ACQUIRING);
        if est
            .status
            .has(estimator_core::estimate::EstimateStatus::GATED)
        {
            // The tracker's input gate (estimator_core::intake::SampleIntake::with_gate) refused it.
            self.counters.gated += 1;
        }
        if !self.ready {
            let started = stepper.started() && !acquiring;
            let t0 = *self.start_t_s.get_or_insert(est.t_sim_s);
            if !(started && est.t_sim_s - t0 >= self.startup.warmup_s) {
                self.counters.warmup_steps += 1;
                return Ok(());
            }
            self.ready = true;
            if self.standby {
                self.announce_ready(radar.seq)?;
            }
        }
        let (publish_ns, publish_realtime_ns) = publish_stamp_ns();
        self.estimates.send(Estimate {
            seq: radar.seq,
            name: self.name,
            algo: self.algo,
            status: est.status.0,
            t_sim_s: est.t_sim_s,
            times: AnswerTimes {
                radar_publish_ns: radar.publish_ns,
                radar_publish_realtime_ns: radar.publish_realtime_ns,
                radar_host_id: radar.host_id,
                receive_ns,
                publish_ns,
                publish_realtime_ns,
                host_id: self.host_id,
            },
            compute_ns,
            state: VehicleState {
                x_m: est.state.x_m,
                y_m: est.state.y_m,
                v_mps: est.state.v_mps,
                psi_rad: est.state.psi_rad,
                delta_f_rad: est.inputs.delta_f_rad,
                accel_mps2: est.inputs.accel_mps2,
            },
            weights: est.weights,
            variance: est.variance,
            pid: self.pid,
            _pad: 0,
        })?;
        self.counters.answered += 1;
        Ok(())
    }

    fn announce_ready(&self, seq: u64) -> anyhow::Result<()> {
        tracing::info!("{}: ready at seq {seq} (pid {})", self.tag, self.pid);
        if let Some(path) = &self.startup.ready_file {
            let text = format!("{{\"pid\":{},\"seq\":{seq}}}\n", self.pid);
            write_atomic(path, text.as_bytes())
                .with_context(|| format!("writing the ready file {}", path.display()))?;
        }
        Ok(())
    }
}

pub fn serve(settings: Settings) -> anyhow::Result<()> {
    quiet_iceoryx_logs();
    let run_id = RunId::new(&settings.run_id).map_err(|e| BadInput(e.to_string()))?;
    let name =
        encode_instance_name(&settings.name).map_err(|e| BadInput(format!("--name: {e}")))?;
    let tag = format!("estimator[{}]", settings.name);
    if settings.rt_priority.is_some() && settings.wait == WaitMode::Spin {
        tracing::warn!("{tag}: SCHED_FIFO with --wait spin gets throttled by the kernel");
    }
    for w in rt::prepare_thread(settings.cpu, settings.rt_priority) {
        tracing::warn!("{tag}: {w}");
    }

    let node = services::create_node(&run_id, &format!("estimator/{}", settings.name))?;
    // The estimate publisher exists before the radar subscriber: once the emulator sees this
    // process subscribed, the monitor can already receive its estimates.
    let estimates = Sender::new(
        &services::estimate_service(&node, &run_id)?,
        &services::event_service(&node, &run_id, services::ESTIMATE)?,
    )?;
    let startup = settings.startup;
    let seeding = if startup.seed_from_slot {
        Some(Seeding {
            since_ns: monotonic_ns(),
            buffer: VecDeque::new(),
            best: None,
            estimates: Poller::new(&services::estimate_service(&node, &run_id)?)?,
        })
    } else {
        None
    };
    let stepper = match startup.seed_from_slot {
        true => None,
        false => Some((startup.make)(None)?),
    };
    let standby = startup.seed_from_slot || startup.warmup_s > 0.0 || startup.ready_file.is_some();
    let radar = Receiver::<RadarSample>::new(
        &services::radar_service(&node, &run_id)?,
        &services::event_service(&node, &run_id, services::RADAR)?,
    )?;
    let mut worker = Worker {
        stepper,
        name,
        slot: settings.name.clone(),
        tag: tag.clone(),
        algo: settings.algo_code,
        pid: std::process::id(),
        host_id: this_host_id(),
        counters: Counters::default(),
        estimates,
        startup,
        seeding,
        standby,
        ready: !standby,
        start_t_s: None,
    };
    tracing::info!(
        "{tag}: run '{run_id}', algo code {}, waiting ({:?})",
        settings.algo_code,
        settings.wait
    );

    // sched_yield between the polls of the predictive window: estimators sharing a core poll in
    // the same window, and a yield lets the other one look too.
    wait::serve(&radar, settings.wait, PollPause::Yield, || {
        drain(&radar, &mut worker)
            .map(Drained::from)
            .context("handling a radar sample")
    })?;
    let c = &worker.counters;
    eprintln!(
        "{tag}: stopping: {} estimates published, {} refused samples skipped",
        c.answered,
        c.duplicate_seq
            + c.out_of_order_seq
            + c.time_backwards
            + c.non_finite_time
            + c.implausible
            + c.implausible_position
            + c.unknown_flags
    );
    eprintln!("{tag}: stats {}", serde_json::to_string(c)?);
    Ok(())
}

/// Handles every pending sample; returns the publish time of the newest, if any.
fn drain(radar: &Receiver<RadarSample>, worker: &mut Worker) -> anyhow::Result<Option<u64>> {
    let mut newest = None;
    while let Some(sample) = radar.receive()? {
        worker.handle(&sample)?;
        newest = Some(sample.publish_ns);
    }
    Ok(newest)
}
