//! What the CSV formats share (the measurement CSV of [`crate::radar_csv`], the detections,
//! truth and tracks CSVs of the `traffic` crate): the errors of a file's layout, each naming the
//! file and the line (a header without a required column or with one twice, a row too short for
//! a column, malformed CSV), finding the required columns by name, a row's field by column, and
//! the writer of rows with optional extra columns ([`RowWriter`]).

use std::fs::File;
use std::io::{self, Write};
use std::path::Path;

/// A CSV whose layout is wrong; each names the file and the line.
#[derive(Debug, thiserror::Error)]
pub enum LayoutError {
    /// The header lacks a required column.
    #[error("{file}:{line}: header has no column `{column}` (found: {found})")]
    MissingColumn {
        /// The file, as named in messages.
        file: String,
        /// The header's line (1-based).
        line: u64,
        /// The column required.
        column: String,
        /// The header's columns, comma-separated.
        found: String,
    },
    /// The header names a column twice.
    #[error("{file}:{line}: header has column `{column}` twice")]
    DuplicateColumn {
        /// The file, as named in messages.
        file: String,
        /// The header's line (1-based).
        line: u64,
        /// The column named twice.
        column: String,
    },
    /// A row too short to hold a required column.
    #[error("{file}:{line}: column `{column}`: row has only {fields} fields")]
    MissingField {
        /// The file, as named in messages.
        file: String,
        /// The row's line (1-based).
        line: u64,
        /// The column the row lacks.
        column: String,
        /// Fields the row has.
        fields: usize,
    },
    /// The csv crate could not read the text.
    #[error("{file}:{line}: malformed CSV: {message}")]
    Csv {
        /// The file, as named in messages.
        file: String,
        /// The line where it failed (1-based; 0 when unknown).
        line: u64,
        /// The csv crate's message.
        message: String,
    },
}

/// A csv crate error, sorted: reading or writing `file` failed (each format's error type names
/// that its own way, `From<CsvFault>`), or the text is malformed.
#[derive(Debug)]
pub enum CsvFault {
    /// Reading or writing the file failed.
    Io {
        /// The file, as named in messages.
        file: String,
        /// The I/O error.
        source: io::Error,
    },
    /// The text is malformed.
    Malformed(LayoutError),
}

impl CsvFault {
    /// Sorts `e`, read from or written to `file`.
    pub fn of(file: &str, e: csv::Error) -> Self {
        let line = e.position().map_or(0, |p| p.line());
        let message = e.to_string();
        match e.into_kind() {
            csv::ErrorKind::Io(source) => CsvFault::Io {
                file: file.to_string(),
                source,
            },
            _ => CsvFault::Malformed(LayoutError::Csv {
                file: file.to_string(),
                line,
                message,
            }),
        }
    }
}

/// Writes rows of a CSV format: the header (the format's columns, then any extra columns), then
/// records of the format's fields followed by one value per extra column (missing ones written
/// as NaN, numbers in Rust's shortest round-trip form).
pub struct RowWriter<W: Write> {
    w: csv::Writer<W>,
    origin: String,
    extra: usize,
    buf: Vec<String>,
}

impl RowWriter<File> {
    /// Creates (truncates) `path` and writes the header.
    pub fn create(path: &Path, columns: &[&str], extra_columns: &[&str]) -> Result<Self, CsvFault> {
        let file = path.display().to_string();
        let f = File::create(path).map_err(|source| CsvFault::Io {
            file: file.clone(),
            source,
        })?;
        RowWriter::new(f, &file, columns, extra_columns)
    }
}

impl<W: Write> RowWriter<W> {
    /// A writer on `w`; `origin` names it in errors. Writes the header.
    pub fn new(
        w: W,
        origin: &str,
        columns: &[&str],
        extra_columns: &[&str],
    ) -> Result<Self, CsvFault> {
        let mut w = csv::WriterBuilder::new().has_headers(false).from_writer(w);
        let header: Vec<&str> = columns.iter().chain(extra_columns).copied().collect();
        w.write_record(&header)
            .map_err(|e| CsvFault::of(origin, e))?;
        Ok(Self {
            w,
            origin: origin.to_string(),
            extra: extra_columns.len(),
            buf: Vec::with_capacity(header.len()),
        })
    }

    /// Writes one record: `fields`, then `extra` (more values than extra columns is an error,
    /// missing ones are NaN).
    pub fn write(
        &mut self,
        fields: impl IntoIterator<Item = String>,
        extra: &[f64],
    ) -> Result<(), CsvFault> {
        if extra.len() > self.extra {
            return Err(CsvFault::Malformed(LayoutError::Csv {
                file: self.origin.clone(),
                line: 0,
                message: format!(
                    "{} extra values for {} extra columns",
                    extra.len(),
                    self.extra
                ),
            }));
        }
        self.buf.clear();
        self.buf.extend(fields);
        for i in 0..self.extra {
            self.buf
                .push(format!("{:?}", extra.get(i).copied().unwrap_or(f64::NAN)));
        }
        self.w
            .write_record(&self.buf)
            .map_err(|e| CsvFault::of(&self.origin, e))
    }

    /// Flushes the rows written so far to the file.
    pub fn flush(&mut self) -> Result<(), CsvFault> {
        self.w.flush().map_err(|source| CsvFault::Io {
            file: self.origin.clone(),
            source,
        })
    }

    /// Flushes and returns the inner writer.
    pub fn into_inner(self) -> Result<W, CsvFault> {
        let file = self.origin;
        self.w.into_inner().map_err(|e| CsvFault::Io {
            file,
            source: io::Error::other(e.to_string()),
        })
    }
}

/// The index of each of `names` in the header `header` of `file` (a leading byte-order mark is
/// ignored); `show_found` renders the header's text in a missing-column error.
pub fn column_indices(
    header: &csv::StringRecord,
    names: &[&str],
    file: &str,
    show_found: fn(&str) -> String,
) -> Result<Vec<usize>, LayoutError> {
    let line = header.position().map_or(1, |p| p.line());
    names
        .iter()
        .map(|&name| {
            let mut hits = header
                .iter()
                .enumerate()
                .filter(|(_, h)| h.trim_start_matches('\u{feff}') == name);
            let first = hits.next().map(|(i, _)| i);
            if hits.next().is_some() {
                return Err(LayoutError::DuplicateColumn {
                    file: file.to_string(),
                    line,
                    column: name.to_string(),
                });
            }
            first.ok_or_else(|| LayoutError::MissingColumn {
                file: file.to_string(),
                line,
                column: name.to_string(),
                found: show_found(&header.iter().collect::<Vec<_>>().join(",")),
            })
        })
        .collect()
}

/// The field of `column` (at `idx`) of the record `rec` on `line` of `file`.
pub fn field<'r>(
    rec: &'r csv::StringRecord,
    idx: usize,
    column: &str,
    file: &str,
    line: u64,
) -> Result<&'r str, LayoutError> {
    rec.get(idx).ok_or_else(|| LayoutError::MissingField {
        file: file.to_string(),
        line,
        column: column.to_string(),
        fields: rec.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_are_found_by_name_once() {
        let header = csv::StringRecord::from(vec!["\u{feff}t", "y", "x"]);
        let cols = column_indices(&header, &["t", "x"], "f.csv", str::to_string);
        assert_eq!(cols.ok(), Some(vec![0, 2]));
        let e = column_indices(&header, &["z"], "f.csv", str::to_string)
            .err()
            .map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("f.csv:1: header has no column `z` (found: \u{feff}t,y,x)")
        );
        let twice = csv::StringRecord::from(vec!["t", "t"]);
        assert!(matches!(
            column_indices(&twice, &["t"], "f.csv", str::to_string),
            Err(LayoutError::DuplicateColumn { line: 1, .. })
        ));
    }

    #[test]
    fn rows_are_written_with_their_extra_columns() {
        let mut w = RowWriter::new(Vec::new(), "w.csv", &["t", "x"], &["e"]).unwrap();
        w.write(["0.5".to_string(), "1.0".to_string()], &[])
            .unwrap();
        w.write(["1.5".to_string(), "2.0".to_string()], &[3.0])
            .unwrap();
        let e = w.write(["2.5".to_string(), "2.0".to_string()], &[3.0, 4.0]);
        assert!(matches!(
            e,
            Err(CsvFault::Malformed(LayoutError::Csv { line: 0, .. }))
        ));
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text, "t,x,e\n0.5,1.0,NaN\n1.5,2.0,3.0\n");
    }

    #[test]
    fn a_short_row_names_the_column() {
        let rec = csv::StringRecord::from(vec!["0"]);
        assert_eq!(field(&rec, 0, "t", "f.csv", 3).ok(), Some("0"));
        let e = field(&rec, 1, "x", "f.csv", 3).err().map(|e| e.to_string());
        assert_eq!(
            e.as_deref(),
            Some("f.csv:3: column `x`: row has only 1 fields")
        );
    }
}
