//! `estimator track-eval`: scores a tracks CSV against a truth CSV ([`traffic::csv_io`]) with
//! GOSPA ([`multi_target::gospa()`]: `p = 1`, cut-off `c` (default 5 m), `alpha = 2`) and the
//! identity metrics ([`multi_target::identity`]: ID switches, fragmentations).
//!
//! The two files are read in step, scan by scan. A *scan* is a time that appears in either file
//! (the files hold only the times that have rows): a time with truth rows and no track rows
//! scores every truth as missed, a time with only track rows every track as false. Two times are
//! the same scan when they differ by at most 1e-9 s (both files normally carry the detections
//! file's times bit for bit). The mean GOSPA and its parts are averages over those scans; the
//! parts (localisation, missed, false) add up to the mean (with `p = 1`).

use std::path::PathBuf;

use anyhow::Context;
use cli_support::exit::BadInput;
use cli_support::shutdown;
use multi_target::identity::ScanIdentity;
use multi_target::{GospaParams, IdentityMetrics};
use serde::Serialize;
use traffic::csv_io::{TracksReader, TruthReader};

#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    scored: Scored,
    /// Print the result as JSON on stdout instead of text.
    #[arg(long)]
    json: bool,
}

/// The files a scoring reads and its cut-off (`track-eval`, `plot`).
#[derive(clap::Args)]
pub struct Scored {
    /// Tracks CSV (t,track_id,x,y,v,psi), as written by `estimator track`.
    #[arg(long)]
    pub tracks: PathBuf,
    /// Truth CSV (t,id,x,y,v,psi), as written by `estimator traffic export`.
    #[arg(long)]
    pub truth: PathBuf,
    /// GOSPA cut-off distance c, metres.
    #[arg(long, default_value_t = 5.0)]
    pub gospa_c_m: f64,
}

impl Scored {
    /// The GOSPA parameters (`p = 1`, `c = --gospa-c-m`), refused unless `c` is finite and > 0.
    pub fn params(&self) -> Result<GospaParams, BadInput> {
        if !(self.gospa_c_m.is_finite() && self.gospa_c_m > 0.0) {
            return Err(BadInput(format!(
                "--gospa-c-m {} must be finite and > 0",
                self.gospa_c_m
            )));
        }
        Ok(GospaParams {
            c_m: self.gospa_c_m,
            p: 1.0,
        })
    }

    /// Scores the tracks against the truth ([`evaluate_with`]), the error naming both files.
    pub fn evaluate_with(&self, on_scan: impl FnMut(ScanView<'_>)) -> anyhow::Result<Evaluation> {
        let params = self.params()?;
        evaluate_with(&self.tracks, &self.truth, params, on_scan).with_context(|| {
            format!(
                "scoring {} against {}",
                self.tracks.display(),
                self.truth.display()
            )
        })
    }
}

/// What `track-eval` reports.
#[derive(Debug, Clone, Serialize)]
pub struct Evaluation {
    pub gospa_c_m: f64,
    pub gospa_p: f64,
    pub gospa_alpha: f64,
    pub scans: u64,
    pub mean_gospa_m: f64,
    pub mean_localisation_m: f64,
    pub mean_missed_m: f64,
    pub mean_false_m: f64,
    pub id_switches: u64,
    pub fragmentations: u64,
    pub truth_rows: u64,
    pub track_rows: u64,
}

/// Times closer than this are one scan.
const SAME_SCAN_S: f64 = 1e-9;

/// One scan as [`evaluate_with`] sees it: its time, the truth and track positions `(id, [x, y])`
/// at that time, and what the scan scored.
pub struct ScanView<'a> {
    pub t_s: f64,
    pub truth: &'a [(u64, [f64; 2])],
    pub tracks: &'a [(u64, [f64; 2])],
    pub scored: &'a ScanIdentity,
}

/// Scores `tracks` against `truth` (module docs), calling `on_scan` with every scan in time
/// order (`estimator plot` draws them).
pub fn evaluate_with(
    tracks: &std::path::Path,
    truth: &std::path::Path,
    params: GospaParams,
    mut on_scan: impl FnMut(ScanView<'_>),
) -> anyhow::Result<Evaluation> {
    let mut tr = TracksReader::open(tracks)?;
    let mut gt = TruthReader::open(truth)?;
    let mut m = IdentityMetrics::new(params);
    let (mut next_tr, mut next_gt) = (tr.next_scan()?, gt.next_scan()?);
    let (mut truth_rows, mut track_rows) = (0u64, 0u64);
    let mut truth_now: Vec<(u64, [f64; 2])> = Vec::new();
    let mut tracks_now: Vec<(u64, [f64; 2])> = Vec::new();
    loop {
        let t_s = match (&next_tr, &next_gt) {
            (None, None) => break,
            (Some(a), None) => a.t_s,
            (None, Some(b)) => b.t_s,
            (Some(a), Some(b)) => a.t_s.min(b.t_s),
        };
        if m.scans.is_multiple_of(256) {
            shutdown::check()?;
        }
        truth_now.clear();
        tracks_now.clear();
        if next_gt.as_ref().is_some_and(|s| s.t_s - t_s <= SAME_SCAN_S) {
            if let Some(s) = next_gt.take() {
                truth_now.extend(s.rows.iter().map(|r| (r.id, [r.state.x_m, r.state.y_m])));
            }
            next_gt = gt.next_scan()?;
        }
        if next_tr.as_ref().is_some_and(|s| s.t_s - t_s <= SAME_SCAN_S) {
            if let Some(s) = next_tr.take() {
                tracks_now.extend(
                    s.rows
                        .iter()
                        .map(|r| (r.track_id, [r.state.x_m, r.state.y_m])),
                );
            }
            next_tr = tr.next_scan()?;
        }
        truth_rows += truth_now.len() as u64;
        track_rows += tracks_now.len() as u64;
        let scored = m.add_scan(&truth_now, &tracks_now);
        on_scan(ScanView {
            t_s,
            truth: &truth_now,
            tracks: &tracks_now,
            scored: &scored,
        });
    }
    let per = |x: f64| {
        if m.scans == 0 {
            0.0
        } else {
            x / m.scans as f64
        }
    };
    Ok(Evaluation {
        gospa_c_m: params.c_m,
        gospa_p: params.p,
        gospa_alpha: 2.0,
        scans: m.scans,
        mean_gospa_m: m.mean_gospa_m(),
        mean_localisation_m: per(m.localisation_sum),
        mean_missed_m: per(m.missed_sum),
        mean_false_m: per(m.false_sum),
        id_switches: m.id_switches,
        fragmentations: m.fragmentations,
        truth_rows,
        track_rows,
    })
}

pub fn run(args: Args) -> anyhow::Result<()> {
    let e = args.scored.evaluate_with(|_| {})?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&e)?);
    } else {
        println!(
            "GOSPA (p = 1, c = {} m, alpha = 2) over {} scans: mean {:.4} m = localisation {:.4} + missed {:.4} + false {:.4}",
            e.gospa_c_m,
            e.scans,
            e.mean_gospa_m,
            e.mean_localisation_m,
            e.mean_missed_m,
            e.mean_false_m
        );
        println!(
            "identity: {} id switches, {} fragmentations ({} truth rows, {} track rows)",
            e.id_switches, e.fragmentations, e.truth_rows, e.track_rows
        );
    }
    Ok(())
}
