//! samples.csv: one row per estimate, written through the `csv` crate (so that an estimator name
//! from the wire with a comma, a quote or a newline is quoted, not a broken row) into an
//! [`AtomicFile`]: the rows stream to a temporary file beside the target, and the file appears
//! whole, under its name, only when the run ends ([`CsvSink::commit`]).
//!
//! Every output file of the monitor is written with `cli_support::atomic_file` (temporary file,
//! fsync, rename, directory fsync); [`write_atomic`] and [`AtomicFile`] are re-exported here for
//! the binaries that take them from this crate.

use std::path::{Path, PathBuf};

pub use cli_support::atomic_file::{write_atomic, AtomicFile, AtomicFileError};

use crate::pairing::PairedRow;

/// The columns of samples.csv.
pub const CSV_HEADER: [&str; 19] = [
    "estimator",
    "algo",
    "seq",
    "t_sim_s",
    "status",
    "x_true_m",
    "y_true_m",
    "v_true_mps",
    "psi_true_rad",
    "x_m",
    "y_m",
    "v_mps",
    "psi_rad",
    "err_pos_m",
    "err_v_mps",
    "err_psi_deg",
    "latency_publish_us",
    "latency_receipt_us",
    "compute_ns",
];

/// Why samples.csv could not be written.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be created or committed.
    #[error(transparent)]
    File(#[from] AtomicFileError),
    /// A row could not be written.
    #[error("cannot write {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The csv crate's error.
        source: csv::Error,
    },
}

/// The fields of one samples.csv row, in [`CSV_HEADER`] order (NaN written as `NaN`).
pub fn csv_record(estimator: &str, algo: &str, r: &PairedRow) -> [String; 19] {
    [
        estimator.to_string(),
        algo.to_string(),
        r.seq.to_string(),
        format!("{:.6}", r.t_sim_s),
        r.status.to_string(),
        format!("{:.6}", r.truth.state.x_m),
        format!("{:.6}", r.truth.state.y_m),
        format!("{:.6}", r.truth.state.v_mps),
        format!("{:.8}", r.truth.state.psi_rad),
        format!("{:.6}", r.state.x_m),
        format!("{:.6}", r.state.y_m),
        format!("{:.6}", r.state.v_mps),
        format!("{:.8}", r.state.psi_rad),
        format!("{:.6e}", r.err_pos_m),
        format!("{:.6e}", r.err_v_mps),
        format!("{:.6e}", r.err_psi_deg),
        format!("{:.3}", r.latency_publish_us),
        format!("{:.3}", r.latency_receipt_us),
        r.compute_ns.to_string(),
    ]
}

/// samples.csv, one row per estimate, committed at the end of the run.
pub struct CsvSink {
    path: PathBuf,
    writer: csv::Writer<AtomicFile>,
}

impl CsvSink {
    /// Starts `target` (nothing appears under its name before [`Self::commit`]).
    pub fn create(target: &Path) -> Result<Self, CsvError> {
        Self::with_header(target, &CSV_HEADER)
    }

    /// Starts `target` with another header (the multi-target `scans.csv`).
    pub fn with_header(target: &Path, header: &[&str]) -> Result<Self, CsvError> {
        let file = AtomicFile::create(target)?;
        let mut sink = Self {
            path: target.to_path_buf(),
            writer: csv::Writer::from_writer(file),
        };
        sink.write(header)?;
        Ok(sink)
    }

    /// Writes one row of fields (quoted by the `csv` crate where needed).
    pub fn write_fields<I, T>(&mut self, record: I) -> Result<(), CsvError>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.write(record)
    }

    fn write<I, T>(&mut self, record: I) -> Result<(), CsvError>
    where
        I: IntoIterator<Item = T>,
        T: AsRef<[u8]>,
    {
        self.writer
            .write_record(record)
            .map_err(|source| CsvError::Write {
                path: self.path.clone(),
                source,
            })
    }

    /// Writes the row of one paired estimate.
    pub fn write_row(
        &mut self,
        estimator: &str,
        algo: &str,
        row: &PairedRow,
    ) -> Result<(), CsvError> {
        self.write(csv_record(estimator, algo, row))
    }

    /// Flushes the rows and renames the file into place (fsynced).
    pub fn commit(self) -> Result<(), CsvError> {
        let path = self.path;
        let file = self.writer.into_inner().map_err(|e| CsvError::Write {
            path: path.clone(),
            source: csv::Error::from(e.into_error()),
        })?;
        Ok(file.commit()?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pairing::tests::{estimate, truth};
    use crate::pairing::{unpaired_row, EstimatorTrack};

    fn read_back(path: &Path) -> (csv::StringRecord, Vec<csv::StringRecord>) {
        let mut rd = csv::Reader::from_path(path).expect("samples.csv readable");
        let header = rd.headers().expect("a header").clone();
        let rows = rd
            .records()
            .collect::<Result<_, _>>()
            .expect("well-formed rows");
        (header, rows)
    }

    #[test]
    fn samples_csv_appears_only_on_commit_and_nothing_is_left_on_failure() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("samples.csv");
        let e = estimate("a", 1, 0.5, 0.0);
        {
            let mut sink = CsvSink::create(&target).expect("create");
            sink.write_row("a", "luenberger", &unpaired_row(&e, 0))
                .expect("row");
        }
        assert!(!target.exists());
        assert_eq!(
            std::fs::read_dir(dir.path()).map(|d| d.count()).ok(),
            Some(0)
        );
        // A target that is a directory is refused and leaves no temporary file behind.
        let sub = dir.path().join("report.json");
        std::fs::create_dir(&sub).expect("mkdir");
        assert!(write_atomic(&sub, b"{}").is_err());
        assert!(CsvSink::create(&sub).is_err());
        assert_eq!(
            std::fs::read_dir(dir.path()).map(|d| d.count()).ok(),
            Some(1)
        );
    }

    #[test]
    fn a_hostile_estimator_name_is_quoted_and_reads_back() {
        let dir = tempfile::tempdir().expect("tempdir");
        let target = dir.path().join("samples.csv");
        let e = estimate("a", 1, 0.5, 0.0);
        let mut t = EstimatorTrack::new(&e);
        let row = t.pair(&e, &truth(1, 0.0, 0.0), 1_100_000);
        let hostile = "a,\"b\"\nc";
        let mut sink = CsvSink::create(&target).expect("create");
        sink.write_row(hostile, "luenberger", &row).expect("row");
        sink.write_row("plain", "ekf", &row).expect("row");
        sink.commit().expect("commit");
        let (header, rows) = read_back(&target);
        assert_eq!(header.iter().collect::<Vec<_>>(), CSV_HEADER);
        assert_eq!(rows.len(), 2);
        assert!(rows.iter().all(|r| r.len() == CSV_HEADER.len()));
        assert_eq!(
            (&rows[0][0], &rows[0][1], &rows[0][2]),
            (hostile, "luenberger", "1")
        );
        assert_eq!(&rows[1][0], "plain");
        assert_eq!(&rows[0][13], "5.000000e-1");
    }
}
