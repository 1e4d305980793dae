//! Counting every sample: what each side forwarded and what it could not, and the link latency.
//!
//! The import is the exact accountant of a single-stream service (radar, truth, scans): every
//! hole in the payload seq of what arrives is a sample lost somewhere upstream, and the envelope
//! says where: growth of `export_dropped` (the export saw an iceoryx2 overflow as a seq gap, a
//! zenoh put failed, or no remote subscriber matched), a hole in `link_seq` (lost on the link),
//! or a change of `epoch` (the export restarted: everything between the old instance's last
//! delivered sample and the new one's first). Samples that arrive but are not republished are
//! counted after that (stale, queue full, republish failure). What the seq holes do not explain
//! is reported as `unattributed` (0 when the bookkeeping is consistent).

use std::collections::BTreeSet;

use hdrhistogram::Histogram;
use serde::Serialize;

use crate::envelope::Envelope;
use crate::service::{Carried, SeqStep, SeqTracker, Service};

/// Highest latency the histograms hold (larger values are clamped): 60 s.
pub const HIST_MAX_NS: u64 = 60_000_000_000;

/// A latency histogram in ns, 3 significant digits.
pub fn new_histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, HIST_MAX_NS, 3).expect("static histogram bounds are valid")
}

/// p50 / p99 / max in us of a histogram (`None` when empty).
#[derive(Debug, Clone, Copy, Serialize, PartialEq)]
pub struct LatencyUs {
    pub count: u64,
    pub p50: Option<f64>,
    pub p99: Option<f64>,
    pub max: Option<f64>,
}

impl LatencyUs {
    pub fn of(h: &Histogram<u64>) -> Self {
        let us = |ns: u64| Some(ns as f64 / 1e3);
        if h.is_empty() {
            return Self {
                count: 0,
                p50: None,
                p99: None,
                max: None,
            };
        }
        Self {
            count: h.len(),
            p50: us(h.value_at_quantile(0.5)),
            p99: us(h.value_at_quantile(0.99)),
            max: us(h.max()),
        }
    }
}

/// Records `ns` (clamped into the histogram's range).
pub fn record(h: &mut Histogram<u64>, ns: u64) {
    let _ = h.record(ns.clamp(1, HIST_MAX_NS));
}

/// Counts of one service at the export.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq, Eq)]
pub struct ExportCounts {
    /// Samples put on zenoh.
    pub forwarded: u64,
    /// Samples this export could not forward (the sum of the next three).
    pub dropped_by_gateway: u64,
    /// Seqs missing in what iceoryx2 delivered (its buffer overflowed: safe overflow drops the
    /// oldest).
    pub iceoryx_gaps: u64,
    /// zenoh puts that failed.
    pub put_errors: u64,
    /// Samples not put because no remote subscriber matched the key.
    pub no_remote_subscriber: u64,
    /// Bytes put (envelope included).
    pub bytes: u64,
}

/// Counts of one service at the import.
#[derive(Debug, Clone, Copy, Default, Serialize, PartialEq, Eq)]
pub struct ImportCounts {
    /// Samples republished into iceoryx2.
    pub forwarded: u64,
    /// Samples the gateway pair could not forward (single-stream services: every seq missing
    /// from 0 to the emulator's last, plus those refused here; others: the sum of the known
    /// causes).
    pub dropped_by_gateway: u64,
    /// Messages received from zenoh.
    pub received: u64,
    /// Reported by the export instances through the envelope (iceoryx2 gaps, put errors, no
    /// remote subscriber).
    pub export_side: u64,
    /// Messages missing in an export instance's `link_seq`.
    pub link_lost: u64,
    /// Seqs missing across a restart of the export (not explained by the new instance).
    pub restart_gap: u64,
    /// Seqs before the first one received (single streams start at 0).
    pub head_gap: u64,
    /// Seqs after the last one received, up to the emulator's final `last_seq`.
    pub tail_gap: u64,
    /// Arrived later than `--max-age-ms` after the export stamped them; not republished.
    pub stale: u64,
    /// The queue to the republishing thread was full.
    pub queue_full: u64,
    /// iceoryx2 refused the republish (or the payload did not decode).
    pub republish_failed: u64,
    /// Seq holes not explained by the causes above (signed; 0 when consistent).
    pub unattributed: i64,
    /// Messages that were not gateway messages of this service (not samples; not counted above).
    pub bad_messages: u64,
    /// Export instances seen.
    pub epochs: u64,
    /// Bytes received (envelope included).
    pub bytes: u64,
}

/// What the import does with one message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Forward,
    Stale,
}

/// The import's bookkeeping of one service (behind a mutex: zenoh calls back on its threads).
#[derive(Debug)]
pub struct ImportAccount {
    pub service: Service,
    pub counts: ImportCounts,
    /// Current export instance: (epoch, last link_seq, export_dropped seen).
    epoch: Option<(u64, u64, u64)>,
    /// `export_dropped` of the instances seen before the current one.
    export_dropped_closed: u64,
    seqs: SeqTracker,
    /// Seqs of a single stream missing from 0 up to the last received one.
    payload_gaps: u64,
    /// Link latency of republished samples / of every received sample.
    pub latency_fresh: Histogram<u64>,
    pub latency_all: Histogram<u64>,
    /// Import realtime earlier than the export's stamp (clocks not in sync).
    pub negative_latency: u64,
    pub peer_hosts: BTreeSet<u64>,
}

impl ImportAccount {
    pub fn new(service: Service) -> Self {
        Self {
            service,
            counts: ImportCounts::default(),
            epoch: None,
            export_dropped_closed: 0,
            seqs: SeqTracker::default(),
            payload_gaps: 0,
            latency_fresh: new_histogram(),
            latency_all: new_histogram(),
            negative_latency: 0,
            peer_hosts: BTreeSet::new(),
        }
    }

    /// Books one valid message received at `now_realtime_ns`; `max_age_ns` 0 = no age limit.
    pub fn on_message(
        &mut self,
        env: &Envelope,
        payload: &[u8],
        message_len: usize,
        now_realtime_ns: u64,
        max_age_ns: u64,
    ) -> Verdict {
        let c = &mut self.counts;
        c.received += 1;
        c.bytes += message_len as u64;
        self.peer_hosts.insert(env.export_host);
        let new_epoch = self.epoch.is_none_or(|(e, _, _)| e != env.epoch);
        // Samples the envelope accounts for before this one (drops reported by the export plus
        // messages missing on the link).
        let export_delta = match self.epoch {
            Some((e, last_link, seen)) if e == env.epoch => {
                if env.link_seq > last_link {
                    c.link_lost += env.link_seq - last_link - 1;
                }
                let delta = env.export_dropped.saturating_sub(seen);
                self.epoch = Some((e, env.link_seq.max(last_link), env.export_dropped.max(seen)));
                delta + env.link_seq.saturating_sub(last_link + 1)
            }
            old => {
                if let Some((_, _, seen)) = old {
                    self.export_dropped_closed += seen;
                }
                c.epochs += 1;
                // The instance's first messages (link_seq 0..) that never arrived.
                c.link_lost += env.link_seq;
                self.epoch = Some((env.epoch, env.link_seq, env.export_dropped));
                env.export_dropped + env.link_seq
            }
        };
        if let Some((key, seq)) = self.service.seq_of(payload) {
            let explained_before = export_delta;
            match self.seqs.observe(key, seq) {
                SeqStep::First if self.service.single_stream() => {
                    // Missing from seq 0: lost by this instance (counted above) or before it.
                    self.payload_gaps += seq;
                    c.head_gap += seq.saturating_sub(explained_before);
                }
                SeqStep::Gap(n) if self.service.single_stream() => {
                    self.payload_gaps += n;
                    if new_epoch {
                        c.restart_gap += n.saturating_sub(export_delta);
                    }
                }
                _ => {}
            }
        }
        let latency = i128::from(now_realtime_ns) - i128::from(env.export_realtime_ns);
        if latency < 0 {
            self.negative_latency += 1;
        }
        let latency_ns = u64::try_from(latency.max(0)).unwrap_or(u64::MAX);
        record(&mut self.latency_all, latency_ns);
        if max_age_ns > 0 && latency_ns > max_age_ns {
            c.stale += 1;
            return Verdict::Stale;
        }
        record(&mut self.latency_fresh, latency_ns);
        Verdict::Forward
    }

    /// The counts with the totals filled in, given what the republishing thread did and the
    /// emulator's final last seq (closes radar and truth).
    pub fn finish(
        &self,
        forwarded: u64,
        republish_failed: u64,
        emulator_last_seq: Option<u64>,
    ) -> ImportCounts {
        let mut c = self.counts;
        c.forwarded = forwarded;
        c.republish_failed = republish_failed;
        c.export_side = self.export_dropped_closed + self.epoch.map_or(0, |(_, _, seen)| seen);
        let refused = c.stale + c.queue_full + c.republish_failed;
        if self.service.single_stream() {
            if matches!(self.service, Service::Radar | Service::Truth) {
                match (emulator_last_seq, self.seqs.last_single()) {
                    (Some(end), Some(last)) if end > last => c.tail_gap = end - last,
                    (Some(end), None) => c.tail_gap = end + 1,
                    _ => {}
                }
            }
            c.dropped_by_gateway = self.payload_gaps + c.tail_gap + refused;
            let explained = c.export_side + c.link_lost + c.restart_gap + c.head_gap + c.tail_gap;
            c.unattributed = i64::try_from(self.payload_gaps + c.tail_gap).unwrap_or(i64::MAX)
                - i64::try_from(explained).unwrap_or(i64::MAX);
        } else {
            c.dropped_by_gateway = c.export_side + c.link_lost + refused;
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bytes::radar_bytes;
    use crate::envelope::{MAGIC, VERSION};

    fn env(epoch: u64, link_seq: u64, dropped: u64, t: u64) -> Envelope {
        Envelope {
            magic: MAGIC,
            version: VERSION,
            service: Service::Radar.code(),
            header_len: 0,
            count: 1,
            epoch,
            link_seq,
            export_realtime_ns: t,
            export_host: 1,
            export_dropped: dropped,
        }
    }

    #[test]
    fn every_missing_seq_is_attributed_to_its_cause() {
        let mut a = ImportAccount::new(Service::Radar);
        let ms = 1_000_000;
        let mut push = |e: Envelope, seq: u64, now: u64| {
            a.on_message(&e, &radar_bytes(seq), 104, now, 50 * ms)
        };
        // seq 0..=2 on time; seq 3 overflowed at the export; seq 5 lost on the link.
        assert_eq!(push(env(1, 0, 0, 0), 0, ms), Verdict::Forward);
        push(env(1, 1, 0, ms), 1, 2 * ms);
        push(env(1, 2, 0, 2 * ms), 2, 3 * ms);
        push(env(1, 3, 1, 4 * ms), 4, 5 * ms);
        push(env(1, 5, 1, 6 * ms), 6, 7 * ms);
        // seq 7 arrives a second late.
        assert_eq!(push(env(1, 6, 1, 7 * ms), 7, 1007 * ms), Verdict::Stale);
        // The export restarts: 8..=11 never seen; the new one starts at 12.
        push(env(2, 0, 0, 1012 * ms), 12, 1013 * ms);
        let c = a.finish(6, 0, Some(14));
        assert_eq!(c.export_side, 1);
        assert_eq!(c.link_lost, 1);
        assert_eq!(c.stale, 1);
        assert_eq!(c.restart_gap, 4);
        assert_eq!(c.tail_gap, 2);
        assert_eq!(c.epochs, 2);
        // 15 published (0..=14): 6 forwarded, 9 dropped (8 seqs missing, 1 stale).
        assert_eq!(c.dropped_by_gateway, 1 + 1 + 1 + 4 + 2);
        assert_eq!(c.forwarded + c.dropped_by_gateway, 15);
        assert_eq!(c.unattributed, 0);
        assert_eq!(LatencyUs::of(&a.latency_fresh).count, 6);
        // 3 significant digits: the 1 s outlier within 0.1 %.
        let max_us = LatencyUs::of(&a.latency_all).max.unwrap_or(0.0);
        assert!((max_us - 1e6).abs() < 1e3, "{max_us}");
    }
}
