//! The monitor's analysis, kept apart from its iceoryx2 ingest so that it can be unit-tested:
//!
//! | module | owns |
//! |---|---|
//! | [`events`] | what the ingest thread hands to the analysis thread |
//! | [`stats`] | HDR histograms and their percentile summaries, RMS/max accumulators |
//! | [`pairing`] | per-estimator bookkeeping: pairing with truth by seq, missing/duplicate/late seqs |
//! | [`procstat`] | CPU load of processes and cores from /proc |
//! | [`analysis`] | the analysis thread's state machine: consumes events, knows when the run is over |
//! | [`report`] | report.json, the human summary table |
//! | [`output`] | atomic files and the samples.csv writer |
//! | [`slots`] | logical estimator slots across processes: gaps, swap transients, radar faults; the judgement of every sample against the stream |
//! | [`intake`] | the bounds of that judgement, drop kinds, the per-publisher account |
//! | [`seqset`] | seq sets as ranges (memory by fragmentation, never by seq value) |
//! | [`seqring`] | the newest values by seq in a fixed ring allocated once (the truth window) |
//! | [`multi`] | multi-target: scans, truth scans and track lists paired by seq, GOSPA, id switches, latency per tracker |
//! | [`shards`] | sharded trackers (`tracker-run --shard`): the K shards' lists of a scan merged into one, judged as one tracker |
//! | [`export`] | `--histogram` (cyclictest text, HdrHistogram `.hgrm`) and `--per-second` CSV |
//! | [`tui`] | `--tui`: the dashboard's snapshot and its drawing (pure), and the terminal it draws on |

#![warn(missing_docs)]

pub mod analysis;
pub mod events;
pub mod export;
pub mod intake;
pub mod multi;
pub mod output;
pub mod pairing;
pub mod procstat;
pub mod report;
pub mod seqring;
pub mod seqset;
pub mod shards;
pub mod slots;
pub mod stats;
pub mod tui;
