//! Measurement CSV files: the radar's `t,x_meas,y_meas` samples, read with line-numbered errors
//! (replay input) and written in the same format (emulator recordings, exports for other tools);
//! [`radar_rows_from_truth`] makes the rows a radar would deliver from a truth.
//!
//! # Format
//!
//! - UTF-8 text, comma separated, a **header line is required**; the columns `t` \[s\], `x_meas` \[m\]
//!   and `y_meas` \[m\] are found by name, in any order; other columns are ignored. Lines starting
//!   with `#` are comments; blank lines are skipped; spaces around fields are trimmed.
//! - `t` must be finite and strictly increasing.
//! - `x_meas`/`y_meas` empty or `NaN` (any case) = a dropout: the row is kept with both
//!   coordinates NaN ([`RadarRow::is_dropout`]); if either coordinate is missing the whole sample
//!   is a dropout. Infinite values are errors.
//! - At least one data row.
//!
//! The writer emits the header `t,x_meas,y_meas` (plus any extra columns asked for), numbers in
//! Rust's shortest round-trip form (so a file read back gives the same bits), dropouts as `NaN`.

use std::fs::File;
use std::io::{Read, Write};
use std::path::Path;

use crate::bounded_read::{quote, LineLimited, MAX_LINE_BYTES};
use crate::csv_layout::{column_indices, field, CsvFault, LayoutError, RowWriter};
use crate::noise::RadarNoise;
use crate::scenario::{Scenario, Truth};

/// Name of the time column.
pub const COL_T: &str = "t";
/// Name of the measured X column.
pub const COL_X: &str = "x_meas";
/// Name of the measured Y column.
pub const COL_Y: &str = "y_meas";
/// The standard columns, in the order the writer emits them.
const COLUMNS: [&str; 3] = [COL_T, COL_X, COL_Y];

/// One radar sample; `x_m` and `y_m` are both NaN for a dropout.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct RadarRow {
    /// Sample time, s.
    pub t_s: f64,
    /// Measured X, m (NaN for a dropout).
    pub x_m: f64,
    /// Measured Y, m (NaN for a dropout).
    pub y_m: f64,
}

impl RadarRow {
    /// A sample at `t_s` measured at `(x_m, y_m)`.
    pub const fn new(t_s: f64, x_m: f64, y_m: f64) -> Self {
        Self { t_s, x_m, y_m }
    }

    /// A missing sample at `t_s`.
    pub const fn dropout(t_s: f64) -> Self {
        Self::new(t_s, f64::NAN, f64::NAN)
    }

    /// Whether the sample is a dropout (X or Y is NaN).
    pub fn is_dropout(&self) -> bool {
        self.x_m.is_nan() || self.y_m.is_nan()
    }

    /// `(x_m, y_m)` unless the sample is a dropout.
    pub fn position(&self) -> Option<(f64, f64)> {
        (!self.is_dropout()).then_some((self.x_m, self.y_m))
    }
}

/// Everything that can be wrong with a measurement CSV; each names the file, and the line and
/// column where there is one.
#[derive(Debug, thiserror::Error)]
pub enum RadarCsvError {
    /// The file could not be read.
    #[error("reading {file}")]
    Io {
        /// The file, as named in messages.
        file: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The file is empty.
    #[error("{file}: empty file (expected a header line `t,x_meas,y_meas`)")]
    Empty {
        /// The file, as named in messages.
        file: String,
    },
    /// The file has a header and no row.
    #[error("{file}: header only, no data rows")]
    NoRows {
        /// The file, as named in messages.
        file: String,
    },
    /// A missing or doubled column, a short row, malformed CSV.
    #[error(transparent)]
    Layout(#[from] LayoutError),
    /// A field that is not a number.
    #[error("{file}:{line}: column `{column}`: cannot parse '{text}' as a number")]
    Number {
        /// The file, as named in messages.
        file: String,
        /// The row's line (1-based).
        line: u64,
        /// The field's column.
        column: String,
        /// The field's text.
        text: String,
    },
    /// A time that is not finite.
    #[error("{file}:{line}: column `t`: time must be finite, got '{text}'")]
    NonFiniteTime {
        /// The file, as named in messages.
        file: String,
        /// The row's line (1-based).
        line: u64,
        /// The field's text.
        text: String,
    },
    #[error(
        "{file}:{line}: column `{column}`: value must be finite or NaN (dropout), got '{text}'"
    )]
    /// A position that is neither finite nor NaN (infinite).
    NonFiniteValue {
        /// The file, as named in messages.
        file: String,
        /// The row's line (1-based).
        line: u64,
        /// The field's column.
        column: String,
        /// The field's text.
        text: String,
    },
    #[error(
        "{file}:{line}: column `t`: time must increase: t = {t_s} s is not after t = {prev_t_s} s \
         on line {prev_line}"
    )]
    /// A time not after the previous row's.
    NonIncreasingTime {
        /// The file, as named in messages.
        file: String,
        /// The row's line (1-based).
        line: u64,
        /// The row's time, s.
        t_s: f64,
        /// The previous row's line (1-based).
        prev_line: u64,
        /// The previous row's time, s.
        prev_t_s: f64,
    },
    /// The file has more rows than replay reads.
    #[error("{file}:{line}: more than {max} rows (the longest measurement file replay reads)")]
    TooManyRows {
        /// The file, as named in messages.
        file: String,
        /// The first row's line beyond the limit (1-based).
        line: u64,
        /// The most rows read.
        max: usize,
    },
}

impl From<CsvFault> for RadarCsvError {
    fn from(fault: CsvFault) -> Self {
        match fault {
            CsvFault::Io { file, source } => RadarCsvError::Io { file, source },
            CsvFault::Malformed(e) => RadarCsvError::Layout(e),
        }
    }
}

fn csv_error(file: &str, e: csv::Error) -> RadarCsvError {
    CsvFault::of(file, e).into()
}

/// Most rows a measurement file may have (about 5.5 hours at 1 kHz; 480 MB of rows in memory).
pub const MAX_ROWS: usize = 20_000_000;

/// Reads a measurement CSV file.
pub fn read_radar_csv(path: impl AsRef<Path>) -> Result<Vec<RadarRow>, RadarCsvError> {
    let path = path.as_ref();
    let file = path.display().to_string();
    let f = File::open(path).map_err(|source| RadarCsvError::Io {
        file: file.clone(),
        source,
    })?;
    parse_radar_csv(f, &file)
}

/// Parses measurement CSV text; `origin` names it in errors.
pub fn parse_radar_csv_str(text: &str, origin: &str) -> Result<Vec<RadarRow>, RadarCsvError> {
    parse_radar_csv(text.as_bytes(), origin)
}

/// Parses measurement CSV from any reader; `origin` names it in errors.
///
/// Bounded: a physical line longer than [`MAX_LINE_BYTES`] or more than [`MAX_ROWS`] rows is an
/// error, quotes are not special (the format has only numbers, so a stray `"` is a bad number on
/// its line, not the start of a field that swallows the rest of the file), and errors quote at
/// most a short prefix of the offending text.
pub fn parse_radar_csv<R: Read>(reader: R, origin: &str) -> Result<Vec<RadarRow>, RadarCsvError> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .quoting(false)
        .from_reader(LineLimited::new(reader, MAX_LINE_BYTES));
    let mut records = rdr.records();

    let header = match records.next() {
        None => {
            return Err(RadarCsvError::Empty {
                file: origin.to_string(),
            })
        }
        Some(r) => r.map_err(|e| csv_error(origin, e))?,
    };
    let cols = column_indices(&header, &COLUMNS, origin, quote)?;
    let (it, ix, iy) = (cols[0], cols[1], cols[2]);

    let mut rows: Vec<RadarRow> = Vec::new();
    let mut prev: Option<(u64, f64)> = None;
    for rec in records {
        let rec = rec.map_err(|e| csv_error(origin, e))?;
        let line = rec.position().map_or(0, |p| p.line());
        if rows.len() >= MAX_ROWS {
            return Err(RadarCsvError::TooManyRows {
                file: origin.to_string(),
                line,
                max: MAX_ROWS,
            });
        }
        let field = |idx: usize, column: &str| -> Result<&str, RadarCsvError> {
            Ok(field(&rec, idx, column, origin, line)?)
        };
        let number = |text: &str, column: &str| -> Result<f64, RadarCsvError> {
            text.parse::<f64>().map_err(|_| RadarCsvError::Number {
                file: origin.to_string(),
                line,
                column: column.to_string(),
                text: quote(text),
            })
        };

        let t_text = field(it, COL_T)?;
        let t_s = number(t_text, COL_T)?;
        if !t_s.is_finite() {
            return Err(RadarCsvError::NonFiniteTime {
                file: origin.to_string(),
                line,
                text: quote(t_text),
            });
        }
        if let Some((prev_line, prev_t_s)) = prev {
            if t_s <= prev_t_s {
                return Err(RadarCsvError::NonIncreasingTime {
                    file: origin.to_string(),
                    line,
                    t_s,
                    prev_line,
                    prev_t_s,
                });
            }
        }
        prev = Some((line, t_s));

        let coord = |idx: usize, column: &str| -> Result<f64, RadarCsvError> {
            let text = field(idx, column)?;
            if text.is_empty() {
                return Ok(f64::NAN);
            }
            let v = number(text, column)?;
            if v.is_infinite() {
                return Err(RadarCsvError::NonFiniteValue {
                    file: origin.to_string(),
                    line,
                    column: column.to_string(),
                    text: quote(text),
                });
            }
            Ok(v)
        };
        let (x_m, y_m) = (coord(ix, COL_X)?, coord(iy, COL_Y)?);
        rows.push(if x_m.is_nan() || y_m.is_nan() {
            RadarRow::dropout(t_s)
        } else {
            RadarRow::new(t_s, x_m, y_m)
        });
    }
    if rows.is_empty() {
        return Err(RadarCsvError::NoRows {
            file: origin.to_string(),
        });
    }
    Ok(rows)
}

/// Writes radar rows as `t,x_meas,y_meas[,extra...]`.
pub struct RadarCsvWriter<W: Write> {
    w: RowWriter<W>,
}

impl RadarCsvWriter<File> {
    /// Creates (truncates) `path` and writes the header.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, RadarCsvError> {
        Self::create_with_extra_columns(path, &[])
    }

    /// Like [`RadarCsvWriter::create`] with extra columns after the three standard ones.
    pub fn create_with_extra_columns(
        path: impl AsRef<Path>,
        extra_columns: &[&str],
    ) -> Result<Self, RadarCsvError> {
        Ok(Self {
            w: RowWriter::create(path.as_ref(), &COLUMNS, extra_columns)?,
        })
    }
}

impl<W: Write> RadarCsvWriter<W> {
    /// A writer on `w`; `origin` names it in errors. Writes the header.
    pub fn new(w: W, origin: &str) -> Result<Self, RadarCsvError> {
        Self::with_extra_columns(w, origin, &[])
    }

    /// A writer with extra columns (for example `x_true,y_true`) after the standard three.
    pub fn with_extra_columns(
        w: W,
        origin: &str,
        extra_columns: &[&str],
    ) -> Result<Self, RadarCsvError> {
        Ok(Self {
            w: RowWriter::new(w, origin, &COLUMNS, extra_columns)?,
        })
    }

    /// Writes one row (no extra columns, or all extra columns NaN).
    pub fn write_row(&mut self, row: &RadarRow) -> Result<(), RadarCsvError> {
        self.write_row_with(row, &[])
    }

    /// Writes one row with values for the extra columns (missing ones are written as NaN;
    /// more values than extra columns is an error).
    pub fn write_row_with(&mut self, row: &RadarRow, extra: &[f64]) -> Result<(), RadarCsvError> {
        let (x, y) = row.position().unwrap_or((f64::NAN, f64::NAN));
        let fields = [format!("{:?}", row.t_s), format!("{x:?}"), format!("{y:?}")];
        Ok(self.w.write(fields, extra)?)
    }

    /// Flushes the rows written so far to the file.
    pub fn flush(&mut self) -> Result<(), RadarCsvError> {
        Ok(self.w.flush()?)
    }

    /// Flushes and returns the inner writer.
    pub fn into_inner(self) -> Result<W, RadarCsvError> {
        Ok(self.w.into_inner()?)
    }
}

/// The radar samples of a truth: every `stride`-th row (t = 0 first), noise from `noise`
/// ([`RadarNoise::measure`]: one draw per sample, dropouts included), dropouts from the
/// scenario's windows. This is what the emulator publishes and what a CSV export contains.
pub fn radar_rows_from_truth(
    scenario: &Scenario,
    truth: &Truth,
    stride: usize,
    noise: &mut RadarNoise,
) -> Vec<RadarRow> {
    let stride = stride.max(1);
    (0..truth.len())
        .step_by(stride)
        .map(|k| {
            let (t_s, s) = (truth.t_s[k], truth.states[k]);
            match noise.measure(s.x_m, s.y_m, scenario.is_dropout(t_s)) {
                Some((x_m, y_m)) => RadarRow::new(t_s, x_m, y_m),
                None => RadarRow::dropout(t_s),
            }
        })
        .collect()
}

/// Writes `rows` to `path` (header `t,x_meas,y_meas`).
pub fn write_radar_csv(path: impl AsRef<Path>, rows: &[RadarRow]) -> Result<(), RadarCsvError> {
    let mut w = RadarCsvWriter::create(path)?;
    for r in rows {
        w.write_row(r)?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_bit_exact_and_keeps_dropouts() {
        let rows = vec![
            RadarRow::new(0.0, 1.0 / 3.0, -2e-17),
            RadarRow::dropout(1e-4),
            RadarRow::new(2e-4, 1e16, 0.1),
        ];
        let mut w = RadarCsvWriter::new(Vec::new(), "mem").unwrap();
        for r in &rows {
            w.write_row(r).unwrap();
        }
        let bytes = w.into_inner().unwrap();
        let text = String::from_utf8(bytes).unwrap();
        assert!(text.starts_with("t,x_meas,y_meas\n"), "{text}");
        let back = parse_radar_csv_str(&text, "mem").unwrap();
        assert_eq!(back.len(), 3);
        assert_eq!(back[0], rows[0]);
        assert!(back[1].is_dropout() && back[1].t_s == 1e-4);
        assert_eq!(back[2], rows[2]);
    }
}
