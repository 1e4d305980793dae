//! What the subcommands that run one algorithm over a CSV (`replay`, `track`) share: the
//! `--input` and `--output` flags, the output file that appears only when the whole run
//! succeeded, and the radar period found in the input's times.

use std::path::PathBuf;

use anyhow::Context;
use cli_support::atomic_file::{check_output, AtomicFile};

/// `--input`, `--output`.
#[derive(clap::Args)]
pub struct CsvRun {
    /// Input CSV with a header naming t, x_meas, y_meas (`replay`: measurements, extra columns
    /// ignored, or a recording: FILE.mcap, by its magic bytes or extension; `track`: detections,
    /// NaN or empty: no detection).
    #[arg(long)]
    pub input: PathBuf,
    /// Where to write the output CSV (`replay`: the estimates; `track`: t,track_id,x,y,v,psi of
    /// the confirmed tracks).
    #[arg(long)]
    pub output: PathBuf,
}

impl CsvRun {
    /// Refuses an output that is a directory or the input (checked before the long part).
    pub fn check_output(&self) -> anyhow::Result<()> {
        check_output(&self.output, &[&self.input])?;
        Ok(())
    }

    /// The output file; nothing appears under its name before [`CsvRun::commit`].
    pub fn create_output(&self) -> anyhow::Result<AtomicFile> {
        AtomicFile::create_checked(&self.output, &[&self.input])
            .with_context(|| format!("creating {}", self.output.display()))
    }

    /// Renames the written output into place.
    pub fn commit(&self, file: AtomicFile) -> anyhow::Result<()> {
        file.commit()
            .with_context(|| format!("writing {}", self.output.display()))
    }
}

/// The median time between consecutive times: the radar period a run is tuned for (one
/// definition, the multi-target CSV loop's).
pub use multi_target::track_csv::median_step_s;
