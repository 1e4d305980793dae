//! The multi-target CSV formats, read scan by scan (streaming, bounded memory) and written with
//! the csv crate.
//!
//! | file | header (columns by name, any order, extra columns ignored) | rows |
//! |---|---|---|
//! | detections | `t,x_meas,y_meas` | one per detection; a scan with no detection is one row with `x_meas`, `y_meas` empty or `NaN` |
//! | polar detections (v2) | `t,sensor,range_m,azimuth_rad,range_rate_mps` | one per detection of a radar of a sensors file ([`crate::sensors`]; azimuth in the radar's frame); a scan is the rows with the same `t` and `sensor`, and a radar's scan with no detection is one row with the three values empty or `NaN` |
//! | truth | `t,id,x,y,v,psi` | one per vehicle inside the field of view at each scan (`psi` in rad) |
//! | tracks | `t,track_id,x,y,v,psi` (writers may add columns after these) | one per confirmed track at each scan (`psi` in rad) |
//!
//! Rules common to the three readers:
//! - UTF-8, comma separated, a **header line is required**; lines starting with `#` are
//!   comments, blank lines are skipped, spaces around fields are trimmed.
//! - Rows are sorted by `t`; consecutive rows with the same `t` are one scan. `t` must be finite
//!   and must not go backwards (an error names both lines), except in polar detections, whose
//!   radars' scans may arrive out of order (their reader's consumer puts them in order).
//! - A line longer than [`MAX_LINE_BYTES`] and a scan of more than [`MAX_ROWS_PER_SCAN`] rows are
//!   errors (a malformed or hostile file cannot make the reader allocate without bound).
//! - Every error names the file, the line and, for a value, the column.
//! - detections: a row whose `x_meas` or `y_meas` is empty or NaN (any case) is skipped and
//!   counted ([`ScanReader::nan_rows`]); a time whose rows are all such is a scan with no
//!   detection. Infinite coordinates are errors.
//! - truth and tracks: every value must be finite, `id`/`track_id` unsigned integers, unique
//!   within a scan. A time with no vehicle (or no confirmed track) has no row, so the readers
//!   return only the times that have rows.
//!
//! Writers emit the header, numbers in Rust's shortest round-trip form (a file read back gives
//! the same bits) and, for an empty detection scan, `t,NaN,NaN`.

use std::collections::HashSet;
use std::fs::File;
use std::io::{self, BufReader, Read, Write};
use std::marker::PhantomData;
use std::path::Path;

use vehicle::bounded_read::{LineLimited, LineTooLong};
use vehicle::csv_layout::{column_indices, field, CsvFault, LayoutError, RowWriter};
use vehicle::State;

use crate::sensors::PolarMeasurement;
use crate::simulate::{Detection, TruthRow};

/// Longest line accepted by the readers, bytes.
pub const MAX_LINE_BYTES: usize = 4096;
/// Most rows in one scan accepted by the readers.
pub const MAX_ROWS_PER_SCAN: usize = 1_000_000;

/// Everything that can be wrong with a detections, truth or tracks CSV.
#[derive(Debug, thiserror::Error)]
pub enum CsvError {
    /// The file could not be read or written.
    #[error("{file}: {source}")]
    Io {
        /// The file, as named in messages.
        file: String,
        /// The I/O error.
        #[source]
        source: io::Error,
    },
    /// The file has no header.
    #[error("{file}: empty file (expected a header line `{expected}`)")]
    Empty {
        /// The file, as named in messages.
        file: String,
        /// The header expected.
        expected: String,
    },
    /// A line longer than the limit.
    #[error("{file}:{line}: line longer than {limit} bytes")]
    LineTooLong {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The longest line allowed, bytes.
        limit: usize,
    },
    /// More rows of one time than a scan may hold.
    #[error("{file}:{line}: more than {limit} rows with the same t")]
    ScanTooLarge {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The most rows of one time.
        limit: usize,
    },
    /// A missing or doubled column, a short row, malformed CSV.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// A field that does not parse or is out of range.
    #[error("{file}:{line}: column `{column}`: {message}: '{text}'")]
    Value {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The field's column.
        column: String,
        /// The field's text.
        text: String,
        /// What is wrong with it.
        message: String,
    },
    #[error(
        "{file}:{line}: column `t`: time goes backwards: t = {t_s} s after t = {prev_t_s} s on \
         line {prev_line}"
    )]
    /// A time before the previous row's (in a format whose rows are sorted).
    TimeBackwards {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The row's time, s.
        t_s: f64,
        /// The previous row's line (1-based).
        prev_line: u64,
        /// The previous row's time, s.
        prev_t_s: f64,
    },
    /// An id twice at one time.
    #[error("{file}:{line}: column `{column}`: id {id} appears twice at t = {t_s} s")]
    DuplicateId {
        /// The file, as named in messages.
        file: String,
        /// The line (1-based).
        line: u64,
        /// The id column.
        column: String,
        /// The id.
        id: u64,
        /// The time, s.
        t_s: f64,
    },
}

impl From<CsvFault> for CsvError {
    fn from(fault: CsvFault) -> Self {
        match fault {
            CsvFault::Io { file, source } => {
                // The csv crate keeps the reader's error; `LineLimited` puts the line in it.
                match source
                    .get_ref()
                    .and_then(|r| r.downcast_ref::<LineTooLong>())
                {
                    Some(too_long) => CsvError::LineTooLong {
                        file,
                        line: too_long.line,
                        limit: too_long.limit,
                    },
                    None => CsvError::Io { file, source },
                }
            }
            CsvFault::Malformed(e) => CsvError::Layout(e),
        }
    }
}

fn csv_error(file: &str, e: csv::Error) -> CsvError {
    CsvFault::of(file, e).into()
}

// ---------------------------------------------------------------------------------------------
// One record with its location, and the field helpers.

/// A data record being parsed: its fields, its line and the file, for errors.
pub struct Record<'a> {
    rec: &'a csv::StringRecord,
    line: u64,
    file: &'a str,
}

impl Record<'_> {
    fn field(&self, idx: usize, column: &str) -> Result<&str, CsvError> {
        Ok(field(self.rec, idx, column, self.file, self.line)?)
    }

    fn value_error(&self, column: &str, text: &str, message: &str) -> CsvError {
        CsvError::Value {
            file: self.file.to_string(),
            line: self.line,
            column: column.to_string(),
            text: text.to_string(),
            message: message.to_string(),
        }
    }

    /// A number; empty or NaN gives NaN, infinity is an error.
    fn number_or_nan(&self, idx: usize, column: &str) -> Result<f64, CsvError> {
        let text = self.field(idx, column)?;
        if text.is_empty() {
            return Ok(f64::NAN);
        }
        let v: f64 = text
            .parse()
            .map_err(|_| self.value_error(column, text, "not a number"))?;
        if v.is_infinite() {
            return Err(self.value_error(column, text, "must be finite or NaN"));
        }
        Ok(v)
    }

    /// A finite number.
    fn finite(&self, idx: usize, column: &str) -> Result<f64, CsvError> {
        let text = self.field(idx, column)?;
        match text.parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            Ok(_) => Err(self.value_error(column, text, "must be finite")),
            Err(_) => Err(self.value_error(column, text, "not a number")),
        }
    }

    fn unsigned(&self, idx: usize, column: &str) -> Result<u64, CsvError> {
        let text = self.field(idx, column)?;
        text.parse()
            .map_err(|_| self.value_error(column, text, "not an unsigned integer"))
    }
}

// ---------------------------------------------------------------------------------------------
// The three row formats.

/// A row format: its columns, how one record becomes a row, and the row's id (for the
/// uniqueness check), if it has one.
pub trait RowFormat {
    /// The row a record becomes.
    type Row: Clone;
    /// The required columns; the first is `t`.
    const COLUMNS: &'static [&'static str];
    /// The id column, if rows have ids.
    const ID_COLUMN: Option<&'static str>;
    /// Whether `t` must not go backwards (the polar detections' scans may come out of order:
    /// their consumer puts them in order).
    const SORTED: bool = true;
    /// The row of a record given the column indices (in [`RowFormat::COLUMNS`] order), or
    /// `None` for a row to skip and count (a NaN detection).
    fn parse(rec: &Record<'_>, cols: &[usize]) -> Result<Option<Self::Row>, CsvError>;
    /// The row's id, if the format has ids.
    fn id(row: &Self::Row) -> Option<u64>;
}

/// `t,x_meas,y_meas`.
pub struct DetectionsFormat;
/// `t,sensor,range_m,azimuth_rad,range_rate_mps`.
pub struct PolarDetectionsFormat;
/// `t,id,x,y,v,psi`.
pub struct TruthFormat;
/// `t,track_id,x,y,v,psi`.
pub struct TracksFormat;

/// One row of a polar detections file: the radar's id and what it measured (`None`: the
/// radar's scan had no detection, or a value was NaN).
#[derive(Debug, Clone, PartialEq)]
pub struct SensorDetection {
    /// The radar's id (the sensors file's).
    pub sensor: String,
    /// What it measured.
    pub measurement: Option<PolarMeasurement>,
}

/// One row of a tracks file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackRow {
    /// The track's id.
    pub track_id: u64,
    /// Position, speed and heading (psi in radians).
    pub state: State,
}

fn state_of(rec: &Record<'_>, cols: &[usize], names: &[&str]) -> Result<State, CsvError> {
    Ok(State::new(
        rec.finite(cols[0], names[0])?,
        rec.finite(cols[1], names[1])?,
        rec.finite(cols[2], names[2])?,
        rec.finite(cols[3], names[3])?,
    ))
}

impl RowFormat for DetectionsFormat {
    type Row = Detection;
    const COLUMNS: &'static [&'static str] = &["t", "x_meas", "y_meas"];
    const ID_COLUMN: Option<&'static str> = None;
    fn parse(rec: &Record<'_>, cols: &[usize]) -> Result<Option<Detection>, CsvError> {
        let x_m = rec.number_or_nan(cols[1], "x_meas")?;
        let y_m = rec.number_or_nan(cols[2], "y_meas")?;
        Ok((!(x_m.is_nan() || y_m.is_nan())).then_some(Detection { x_m, y_m }))
    }
    fn id(_: &Detection) -> Option<u64> {
        None
    }
}

impl RowFormat for PolarDetectionsFormat {
    type Row = SensorDetection;
    const COLUMNS: &'static [&'static str] =
        &["t", "sensor", "range_m", "azimuth_rad", "range_rate_mps"];
    const ID_COLUMN: Option<&'static str> = None;
    const SORTED: bool = false;
    fn parse(rec: &Record<'_>, cols: &[usize]) -> Result<Option<SensorDetection>, CsvError> {
        let sensor = rec.field(cols[1], "sensor")?;
        if sensor.is_empty() {
            return Err(rec.value_error("sensor", sensor, "must name a radar"));
        }
        let m = PolarMeasurement {
            range_m: rec.number_or_nan(cols[2], "range_m")?,
            azimuth_rad: rec.number_or_nan(cols[3], "azimuth_rad")?,
            range_rate_mps: rec.number_or_nan(cols[4], "range_rate_mps")?,
        };
        Ok(Some(SensorDetection {
            sensor: sensor.to_string(),
            measurement: m.is_finite().then_some(m),
        }))
    }
    fn id(_: &SensorDetection) -> Option<u64> {
        None
    }
}

impl RowFormat for TruthFormat {
    type Row = TruthRow;
    const COLUMNS: &'static [&'static str] = &["t", "id", "x", "y", "v", "psi"];
    const ID_COLUMN: Option<&'static str> = Some("id");
    fn parse(rec: &Record<'_>, cols: &[usize]) -> Result<Option<TruthRow>, CsvError> {
        Ok(Some(TruthRow {
            id: rec.unsigned(cols[1], "id")?,
            state: state_of(rec, &cols[2..], &Self::COLUMNS[2..])?,
        }))
    }
    fn id(row: &TruthRow) -> Option<u64> {
        Some(row.id)
    }
}

impl RowFormat for TracksFormat {
    type Row = TrackRow;
    const COLUMNS: &'static [&'static str] = &["t", "track_id", "x", "y", "v", "psi"];
    const ID_COLUMN: Option<&'static str> = Some("track_id");
    fn parse(rec: &Record<'_>, cols: &[usize]) -> Result<Option<TrackRow>, CsvError> {
        Ok(Some(TrackRow {
            track_id: rec.unsigned(cols[1], "track_id")?,
            state: state_of(rec, &cols[2..], &Self::COLUMNS[2..])?,
        }))
    }
    fn id(row: &TrackRow) -> Option<u64> {
        Some(row.track_id)
    }
}

// ---------------------------------------------------------------------------------------------
// The grouped reader.

/// The rows of one time.
#[derive(Debug, Clone, PartialEq)]
pub struct CsvScan<T> {
    /// The rows' time, s.
    pub t_s: f64,
    /// The rows of that time, in file order.
    pub rows: Vec<T>,
}

/// One record read: (line, t, the row or `None` for a skipped NaN detection).
type RawRow<T> = (u64, f64, Option<T>);

/// Reads a CSV of format `F` scan by scan (module docs for the rules).
pub struct ScanReader<R: Read, F: RowFormat> {
    records: csv::StringRecordsIntoIter<LineLimited<R>>,
    file: String,
    cols: Vec<usize>,
    /// The first record of the next scan, already read: (line, t, row).
    pending: Option<RawRow<F::Row>>,
    prev: Option<(u64, f64)>,
    nan_rows: u64,
    failed: bool,
    _format: PhantomData<F>,
}

/// Reads a detections CSV.
pub type DetectionsReader<R> = ScanReader<R, DetectionsFormat>;
/// Reads a polar detections CSV (v2): the rows of one `t`, of every radar that scanned then.
pub type PolarDetectionsReader<R> = ScanReader<R, PolarDetectionsFormat>;
/// Reads a truth CSV.
pub type TruthReader<R> = ScanReader<R, TruthFormat>;
/// Reads a tracks CSV.
pub type TracksReader<R> = ScanReader<R, TracksFormat>;

impl<F: RowFormat> ScanReader<BufReader<File>, F> {
    /// Opens `path` and reads its header.
    pub fn open(path: impl AsRef<Path>) -> Result<Self, CsvError> {
        let path = path.as_ref();
        let file = path.display().to_string();
        let f = File::open(path).map_err(|source| CsvError::Io {
            file: file.clone(),
            source,
        })?;
        Self::new(BufReader::new(f), &file)
    }
}

impl<R: Read, F: RowFormat> ScanReader<R, F> {
    /// A reader on `reader`; `origin` names it in errors. Reads the header.
    pub fn new(reader: R, origin: &str) -> Result<Self, CsvError> {
        let limited = LineLimited::new(reader, MAX_LINE_BYTES);
        let rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .trim(csv::Trim::All)
            .comment(Some(b'#'))
            .from_reader(limited);
        let mut records = rdr.into_records();
        let expected = F::COLUMNS.join(",");
        let header = match records.next() {
            None => {
                return Err(CsvError::Empty {
                    file: origin.to_string(),
                    expected,
                })
            }
            Some(r) => r.map_err(|e| csv_error(origin, e))?,
        };
        let cols = column_indices(&header, F::COLUMNS, origin, str::to_string)?;
        Ok(Self {
            records,
            file: origin.to_string(),
            cols,
            pending: None,
            prev: None,
            nan_rows: 0,
            failed: false,
            _format: PhantomData,
        })
    }

    /// Rows skipped so far because a coordinate was empty or NaN (detections only).
    pub fn nan_rows(&self) -> u64 {
        self.nan_rows
    }

    /// The next record as (line, t, row), or `None` at the end.
    fn next_record(&mut self) -> Result<Option<RawRow<F::Row>>, CsvError> {
        let Some(rec) = self.records.next() else {
            return Ok(None);
        };
        let rec = rec.map_err(|e| csv_error(&self.file, e))?;
        let line = rec.position().map_or(0, |p| p.line());
        let r = Record {
            rec: &rec,
            line,
            file: &self.file,
        };
        let t_s = r.finite(self.cols[0], "t")?;
        if let Some((prev_line, prev_t_s)) = self.prev.filter(|_| F::SORTED) {
            if t_s < prev_t_s {
                return Err(CsvError::TimeBackwards {
                    file: self.file.clone(),
                    line,
                    t_s,
                    prev_line,
                    prev_t_s,
                });
            }
        }
        self.prev = Some((line, t_s));
        let row = F::parse(&r, &self.cols)?;
        if row.is_none() {
            self.nan_rows += 1;
        }
        Ok(Some((line, t_s, row)))
    }

    /// The next scan, or `None` at the end of the file.
    pub fn next_scan(&mut self) -> Result<Option<CsvScan<F::Row>>, CsvError> {
        let first = match self.pending.take() {
            Some(p) => p,
            None => match self.next_record()? {
                Some(p) => p,
                None => return Ok(None),
            },
        };
        let (_, t_s, row) = first;
        let mut rows: Vec<F::Row> = row.into_iter().collect();
        let mut ids: HashSet<u64> = rows.first().and_then(F::id).into_iter().collect();
        let mut n = 1usize;
        while let Some((line, t, row)) = self.next_record()? {
            if t != t_s {
                self.pending = Some((line, t, row));
                break;
            }
            n += 1;
            if n > MAX_ROWS_PER_SCAN {
                return Err(CsvError::ScanTooLarge {
                    file: self.file.clone(),
                    line,
                    limit: MAX_ROWS_PER_SCAN,
                });
            }
            if let Some(row) = row {
                if let (Some(id), Some(column)) = (F::id(&row), F::ID_COLUMN) {
                    if !ids.insert(id) {
                        return Err(CsvError::DuplicateId {
                            file: self.file.clone(),
                            line,
                            column: column.to_string(),
                            id,
                            t_s,
                        });
                    }
                }
                rows.push(row);
            }
        }
        Ok(Some(CsvScan { t_s, rows }))
    }
}

impl<R: Read, F: RowFormat> Iterator for ScanReader<R, F> {
    type Item = Result<CsvScan<F::Row>, CsvError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let r = self.next_scan().transpose();
        if matches!(r, Some(Err(_))) {
            self.failed = true;
        }
        r
    }
}

// ---------------------------------------------------------------------------------------------
// Writers.

/// Writes rows of format `F` (header first).
pub struct ScanWriter<W: Write> {
    w: RowWriter<W>,
}

impl ScanWriter<File> {
    /// Creates (truncates) `path` with the header `columns` and then `extra_columns` (see the
    /// typed constructors).
    fn create(
        path: impl AsRef<Path>,
        columns: &[&str],
        extra_columns: &[&str],
    ) -> Result<Self, CsvError> {
        Ok(Self {
            w: RowWriter::create(path.as_ref(), columns, extra_columns)?,
        })
    }

    /// A detections file at `path`.
    pub fn create_detections(path: impl AsRef<Path>) -> Result<Self, CsvError> {
        Self::create(path, DetectionsFormat::COLUMNS, &[])
    }

    /// A truth file at `path`.
    pub fn create_truth(path: impl AsRef<Path>) -> Result<Self, CsvError> {
        Self::create(path, TruthFormat::COLUMNS, &[])
    }

    /// A tracks file at `path` with extra columns after the six standard ones.
    pub fn create_tracks(path: impl AsRef<Path>, extra_columns: &[&str]) -> Result<Self, CsvError> {
        Self::create(path, TracksFormat::COLUMNS, extra_columns)
    }
}

/// Writes detections CSV.
pub type DetectionsWriter<W> = ScanWriter<W>;
/// Writes truth CSV.
pub type TruthWriter<W> = ScanWriter<W>;
/// Writes tracks CSV.
pub type TracksWriter<W> = ScanWriter<W>;

impl<W: Write> ScanWriter<W> {
    fn new(w: W, origin: &str, columns: &[&str], extra_columns: &[&str]) -> Result<Self, CsvError> {
        Ok(Self {
            w: RowWriter::new(w, origin, columns, extra_columns)?,
        })
    }

    /// A polar detections (v2) writer on `w`; `origin` names it in errors.
    pub fn polar_detections(w: W, origin: &str) -> Result<Self, CsvError> {
        Self::new(w, origin, PolarDetectionsFormat::COLUMNS, &[])
    }

    /// A detections writer on `w`; `origin` names it in errors.
    pub fn detections(w: W, origin: &str) -> Result<Self, CsvError> {
        Self::new(w, origin, DetectionsFormat::COLUMNS, &[])
    }

    /// A truth writer on `w`.
    pub fn truth(w: W, origin: &str) -> Result<Self, CsvError> {
        Self::new(w, origin, TruthFormat::COLUMNS, &[])
    }

    /// A tracks writer on `w` with extra columns after the six standard ones.
    pub fn tracks(w: W, origin: &str, extra_columns: &[&str]) -> Result<Self, CsvError> {
        Self::new(w, origin, TracksFormat::COLUMNS, extra_columns)
    }

    /// One scan of detections (an empty scan is one `t,NaN,NaN` row).
    pub fn write_detections(&mut self, t_s: f64, detections: &[Detection]) -> Result<(), CsvError> {
        if detections.is_empty() {
            return Ok(self
                .w
                .write([format!("{t_s:?}"), "NaN".into(), "NaN".into()], &[])?);
        }
        for d in detections {
            let fields = [
                format!("{t_s:?}"),
                format!("{:?}", d.x_m),
                format!("{:?}", d.y_m),
            ];
            self.w.write(fields, &[])?;
        }
        Ok(())
    }

    /// One radar's scan of polar detections (an empty scan is one `t,sensor,NaN,NaN,NaN` row).
    pub fn write_polar_detections(
        &mut self,
        t_s: f64,
        sensor: &str,
        detections: &[PolarMeasurement],
    ) -> Result<(), CsvError> {
        if detections.is_empty() {
            let nan = || "NaN".to_string();
            return Ok(self.w.write(
                [format!("{t_s:?}"), sensor.to_string(), nan(), nan(), nan()],
                &[],
            )?);
        }
        for d in detections {
            let fields = [
                format!("{t_s:?}"),
                sensor.to_string(),
                format!("{:?}", d.range_m),
                format!("{:?}", d.azimuth_rad),
                format!("{:?}", d.range_rate_mps),
            ];
            self.w.write(fields, &[])?;
        }
        Ok(())
    }

    /// One scan of truth rows.
    pub fn write_truth(&mut self, t_s: f64, rows: &[TruthRow]) -> Result<(), CsvError> {
        for r in rows {
            self.w.write(state_fields(t_s, r.id, &r.state), &[])?;
        }
        Ok(())
    }

    /// One track row with values for the extra columns (missing ones are written as NaN;
    /// more values than extra columns is an error).
    pub fn write_track(&mut self, t_s: f64, row: &TrackRow, extra: &[f64]) -> Result<(), CsvError> {
        Ok(self
            .w
            .write(state_fields(t_s, row.track_id, &row.state), extra)?)
    }

    /// Flushes the rows written so far to the file.
    pub fn flush(&mut self) -> Result<(), CsvError> {
        Ok(self.w.flush()?)
    }

    /// Flushes and returns the inner writer.
    pub fn into_inner(self) -> Result<W, CsvError> {
        Ok(self.w.into_inner()?)
    }
}

/// `t,id,x,y,v,psi` of one truth or track row.
fn state_fields(t_s: f64, id: u64, s: &State) -> [String; 6] {
    [
        format!("{t_s:?}"),
        id.to_string(),
        format!("{:?}", s.x_m),
        format!("{:?}", s.y_m),
        format!("{:?}", s.v_mps),
        format!("{:?}", s.psi_rad),
    ]
}
