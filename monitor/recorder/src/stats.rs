//! What the subscriber loop counts: samples received per stream, seqs missing between two
//! received ones (an overflowed subscriber buffer, or samples never published: an emulator's
//! injected silence or restart looks the same from here), and samples dropped because the
//! writer's channel was full (or, for scans, truth scans and track lists, its element budget
//! was spent). Printed at the end and written as the MCAP metadata record.

use std::collections::BTreeMap;

use crate::writer::KINDS;

/// Received samples and seq gaps of one stream (seqs should rise by 1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SeqCounter {
    /// Samples received.
    pub received: u64,
    /// Seqs skipped between two received samples.
    pub missing: u64,
    /// Samples whose seq is not above the previous one (duplicates, reordering).
    pub not_increasing: u64,
    /// First seq received.
    pub first_seq: Option<u64>,
    /// Last (highest) seq received.
    pub last_seq: Option<u64>,
}

impl SeqCounter {
    /// Counts the sample of `seq`.
    pub fn observe(&mut self, seq: u64) {
        self.received += 1;
        match self.last_seq {
            None => self.first_seq = Some(seq),
            Some(last) if seq > last => self.missing += seq - last - 1,
            Some(_) => {
                self.not_increasing += 1;
                return;
            }
        }
        self.last_seq = Some(seq);
    }
}

/// Everything the subscriber loop counted.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct IngestStats {
    /// The radar samples.
    pub radar: SeqCounter,
    /// The truth samples.
    pub truth: SeqCounter,
    /// Emulator status messages received.
    pub status_received: u64,
    /// Per estimator name.
    pub estimates: BTreeMap<String, SeqCounter>,
    /// Multi-target scans.
    pub scans: SeqCounter,
    /// Multi-target truth scans.
    pub truth_scans: SeqCounter,
    /// Per tracker name.
    pub tracks: BTreeMap<String, SeqCounter>,
    /// Track lists not recorded because their tracker name was one too many
    /// (`crate::taps::MAX_TRACKER_NAMES`).
    pub tracker_names_refused: u64,
    /// Samples not handed to the writer because its channel was full, per stream kind.
    pub dropped_queue_full: BTreeMap<&'static str, u64>,
}

impl IngestStats {
    /// Samples dropped for a full writer channel, every kind.
    pub fn dropped_total(&self) -> u64 {
        self.dropped_queue_full.values().sum()
    }

    /// Seqs missing, every stream.
    pub fn missing_total(&self) -> u64 {
        self.radar.missing
            + self.truth.missing
            + self.estimates.values().map(|c| c.missing).sum::<u64>()
            + self.scans.missing
            + self.truth_scans.missing
            + self.tracks.values().map(|c| c.missing).sum::<u64>()
    }

    /// Whether anything of a multi-target run came.
    pub fn saw_scans(&self) -> bool {
        self.scans.received > 0 || self.truth_scans.received > 0 || !self.tracks.is_empty()
    }

    /// The counts as flat `key = value` pairs (the MCAP metadata record).
    pub fn to_metadata(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        let mut put = |k: String, v: u64| {
            m.insert(k, v.to_string());
        };
        let fixed = [
            ("radar".to_string(), &self.radar),
            ("truth".to_string(), &self.truth),
        ];
        let scans = [
            ("scan".to_string(), &self.scans),
            ("truth_scan".to_string(), &self.truth_scans),
        ];
        let estimates = self
            .estimates
            .iter()
            .map(|(n, c)| (format!("estimate/{n}"), c));
        let tracks = self.tracks.iter().map(|(n, c)| (format!("tracks/{n}"), c));
        let multi = self.saw_scans();
        for (key, c) in fixed
            .into_iter()
            .chain(estimates)
            .chain(scans.into_iter().filter(|_| multi))
            .chain(tracks)
        {
            put(format!("received.{key}"), c.received);
            put(format!("missing_seqs.{key}"), c.missing);
            put(format!("not_increasing.{key}"), c.not_increasing);
        }
        put("received.status".into(), self.status_received);
        if self.tracker_names_refused > 0 {
            put("tracker_names_refused".into(), self.tracker_names_refused);
        }
        for kind in KINDS {
            put(
                format!("dropped_queue_full.{kind}"),
                self.dropped_queue_full.get(kind).copied().unwrap_or(0),
            );
        }
        m
    }

    /// A few lines for the end of the run.
    pub fn summary(&self) -> String {
        let est: Vec<String> = self
            .estimates
            .iter()
            .map(|(n, c)| format!("{n} {} (missing {})", c.received, c.missing))
            .collect();
        format!(
            "received: radar {} (missing seqs {}), truth {} (missing seqs {}), status {}, estimates: {}\n\
             dropped (writer queue full): {} (radar {}, truth {}, estimate {}, status {})\n",
            self.radar.received,
            self.radar.missing,
            self.truth.received,
            self.truth.missing,
            self.status_received,
            if est.is_empty() { "none".to_string() } else { est.join(", ") },
            self.dropped_total(),
            self.dropped_queue_full.get("radar").copied().unwrap_or(0),
            self.dropped_queue_full.get("truth").copied().unwrap_or(0),
            self.dropped_queue_full.get("estimate").copied().unwrap_or(0),
            self.dropped_queue_full.get("status").copied().unwrap_or(0),
        ) + &self.scan_summary()
    }

    /// The multi-target line of [`IngestStats::summary`] (empty without scans).
    fn scan_summary(&self) -> String {
        if !self.saw_scans() {
            return String::new();
        }
        let lists: Vec<String> = self
            .tracks
            .iter()
            .map(|(n, c)| format!("{n} {} (missing {})", c.received, c.missing))
            .collect();
        let dropped: u64 = ["scan", "truth_scan", "tracks"]
            .iter()
            .map(|k| self.dropped_queue_full.get(k).copied().unwrap_or(0))
            .sum();
        format!(
            "scans {} (missing seqs {}), truth scans {} (missing seqs {}), track lists: {}; dropped {dropped}\n",
            self.scans.received,
            self.scans.missing,
            self.truth_scans.received,
            self.truth_scans.missing,
            if lists.is_empty() { "none".to_string() } else { lists.join(", ") },
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_and_repeats_are_counted_apart() {
        let mut c = SeqCounter::default();
        for seq in [5, 6, 9, 9, 8, 10] {
            c.observe(seq);
        }
        assert_eq!(c.received, 6);
        assert_eq!(c.missing, 2);
        assert_eq!(c.not_increasing, 2);
        assert_eq!((c.first_seq, c.last_seq), (Some(5), Some(10)));
    }
}
