//! Real-time helpers of a pipeline process: clocks in nanoseconds ([`clock`]), the host id
//! ([`host`]), CPU pinning
//! (sched_setaffinity), SCHED_FIFO with mlockall, and absolute-deadline sleeping on
//! CLOCK_MONOTONIC, when to wake for the next sample of a periodic stream ([`predictive`]), and
//! the /proc readers of process and core CPU load ([`procstat`]).
//! Each refusal by the OS is returned as a warning string, so a process can
//! print it and go on; [`prepare_thread`] is the start-up of every real-time process.

#![warn(missing_docs)]

pub mod clock;
pub mod host;
pub mod predictive;
pub mod procstat;

/// Pins the calling thread (and the threads it creates afterwards) to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> Result<(), String> {
    if cpu >= libc::CPU_SETSIZE as usize {
        return Err(format!("cpu {cpu} is out of range"));
    }
    // SAFETY: cpu_set_t is plain data; zeroed is the empty set, CPU_SET writes inside it (the
    // index is checked above), and sched_setaffinity only reads it.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "sched_setaffinity(cpu {cpu}) refused: {}",
            std::io::Error::last_os_error()
        ))
    }
}

/// Switches the calling thread to SCHED_FIFO at `priority` (1-99) and locks the process's memory
/// ([`lock_memory`]). Returns the warnings for the parts the OS refused (typically: not root).
pub fn make_realtime(priority: i32) -> Vec<String> {
    let mut warnings: Vec<String> = lock_memory().err().into_iter().collect();
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `param` is a valid sched_param for the duration of the call.
    if unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } != 0 {
        warnings.push(format!(
            "SCHED_FIFO priority {priority} refused: {}",
            std::io::Error::last_os_error()
        ));
    }
    warnings
}

/// Locks the process's pages in RAM as they are first touched, and keeps freed heap memory for
/// reuse, so that a real-time loop neither waits for a page to come back from swap nor faults
/// in fresh pages for the buffers it allocates at every step:
///
/// * `mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT)`. Without `MCL_ONFAULT` the kernel faults
///   in and pins every page of every mapping when it is made: each shared-memory segment a
///   process maps (all of a publisher's sample slots), every thread stack and every large
///   allocation, whole, at once. At 20 000 vehicles that made the tracker's RSS 563 MiB against
///   35 MiB without locking, and every `malloc` above glibc's mmap threshold (a scan's
///   detection and track buffers) a fresh, fully populated mapping, freed again after the scan.
///   With it only the pages the process touches are locked, as they are touched. Kernels before
///   4.4 refuse the flag; then the classic `MCL_CURRENT | MCL_FUTURE` is used.
/// * glibc's `mallopt`: no allocation is served by its own mapping (`M_MMAP_THRESHOLD` at its
///   maximum, 32 MiB, so every smaller block comes from the heap) and freed heap memory is not
///   given back to the kernel (`M_TRIM_THRESHOLD` at its maximum), so a step's buffers reuse
///   pages that are already resident and locked.
pub fn lock_memory() -> Result<(), String> {
    // SAFETY: mlockall takes only flags.
    let locked = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE | libc::MCL_ONFAULT) }
        == 0
        // SAFETY: as above.
        || unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    if !locked {
        return Err(format!(
            "mlockall refused: {}",
            std::io::Error::last_os_error()
        ));
    }
    // SAFETY: mallopt takes two integers and only changes the allocator's thresholds; called
    // at start-up, it races with nothing (glibc serialises it with its own lock anyway).
    #[cfg(target_env = "gnu")]
    unsafe {
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
        libc::mallopt(libc::M_TRIM_THRESHOLD, libc::c_int::MAX);
    }
    Ok(())
}

/// Sets the calling thread's timer slack (Linux merges wake-ups within the slack; the default
/// 50 us shows up directly as wake-up lateness). Returns a warning on refusal.
pub fn set_timer_slack_ns(slack_ns: u64) -> Result<(), String> {
    // SAFETY: PR_SET_TIMERSLACK takes one integer argument.
    let rc = unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, slack_ns as libc::c_ulong, 0, 0, 0) };
    if rc == 0 {
        Ok(())
    } else {
        Err(format!(
            "PR_SET_TIMERSLACK refused: {}",
            std::io::Error::last_os_error()
        ))
    }
}

/// The start-up of a real-time process's thread: a 1 ns timer slack, the CPU `cpu` (if given)
/// and SCHED_FIFO at `rt_priority` with mlockall (if given). Returns a warning for each part the
/// OS refused; the process goes on without it.
pub fn prepare_thread(cpu: Option<usize>, rt_priority: Option<i32>) -> Vec<String> {
    let mut warnings: Vec<String> = set_timer_slack_ns(1).err().into_iter().collect();
    if let Some(cpu) = cpu {
        warnings.extend(pin_to_cpu(cpu).err());
    }
    if let Some(priority) = rt_priority {
        warnings.extend(
            make_realtime(priority)
                .into_iter()
                .map(|w| format!("{w} (continuing without it)")),
        );
    }
    warnings
}

/// Sleeps until CLOCK_MONOTONIC reaches `deadline_ns` (clock_nanosleep with TIMER_ABSTIME,
/// restarted after signals unless `stop()` says to stop, so it never drifts). Returns immediately
/// if the deadline has passed.
pub fn sleep_until_ns(deadline_ns: u64, stop: impl Fn() -> bool) {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    loop {
        // SAFETY: `ts` is a valid timespec; the remaining-time pointer may be null for
        // TIMER_ABSTIME.
        let rc = unsafe {
            libc::clock_nanosleep(
                libc::CLOCK_MONOTONIC,
                libc::TIMER_ABSTIME,
                &ts,
                std::ptr::null_mut(),
            )
        };
        // EINTR: a signal arrived; the caller polls for termination after we return, so only
        // restart if it was not a termination request.
        if rc != libc::EINTR || stop() {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clock::monotonic_ns;

    #[test]
    fn absolute_sleep_never_wakes_early() {
        for _ in 0..5 {
            let deadline = monotonic_ns() + 200_000;
            sleep_until_ns(deadline, || false);
            assert!(monotonic_ns() >= deadline);
        }
        // A past deadline returns at once (and does not hang).
        sleep_until_ns(0, || false);
    }

    #[test]
    fn pinning_to_an_impossible_cpu_is_an_error() {
        assert!(pin_to_cpu(100_000).is_err());
        assert!(pin_to_cpu(0).is_ok());
    }
}
