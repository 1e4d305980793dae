//! Clocks in integer nanoseconds: CLOCK_MONOTONIC (shared by all processes of the machine, used
//! for every `*_ns` timestamp on the wire), CLOCK_REALTIME (the wire's `*_realtime_ns`, which
//! another host can compare with its own as well as the two clocks are synchronised) and the
//! calling thread's CPU time.

fn read(clock: libc::clockid_t) -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; both clock ids are supported by Linux, so the
    // call cannot fail (it would leave `ts` zero, which we return).
    unsafe {
        libc::clock_gettime(clock, &mut ts);
    }
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

/// CLOCK_MONOTONIC in nanoseconds.
pub fn monotonic_ns() -> u64 {
    read(libc::CLOCK_MONOTONIC)
}

/// CLOCK_REALTIME in nanoseconds since the Unix epoch.
pub fn realtime_ns() -> u64 {
    read(libc::CLOCK_REALTIME)
}

/// CLOCK_MONOTONIC and CLOCK_REALTIME read back to back: a publish stamp (`publish_ns`,
/// `publish_realtime_ns`) that another host can relate to its own clock.
pub fn publish_stamp_ns() -> (u64, u64) {
    (monotonic_ns(), realtime_ns())
}

/// CPU time consumed by the calling thread (CLOCK_THREAD_CPUTIME_ID) in nanoseconds.
pub fn thread_cpu_ns() -> u64 {
    read(libc::CLOCK_THREAD_CPUTIME_ID)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clocks_do_not_go_backwards() {
        let a = monotonic_ns();
        let c = thread_cpu_ns();
        let mut x = 0u64;
        for i in 0..10_000u64 {
            x = x.wrapping_add(i * i);
        }
        assert!(x > 0);
        assert!(monotonic_ns() >= a);
        assert!(thread_cpu_ns() >= c);
        assert!(a > 0);
        assert!(realtime_ns() > 1_600_000_000_000_000_000, "after 2020");
    }
}
