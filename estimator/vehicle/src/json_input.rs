//! What the JSON input formats share (the scenario files of [`crate::scenario`], the scene files
//! of the `traffic` crate): field paths (`vehicles[3].init.X`), finding the line where the value
//! at a path starts in text already known to parse (serde_json reports positions only for its
//! own errors; this gives them to validation errors), the parts of a serde_json error, and the
//! `file:line` prefix and default name of messages and files.

use std::path::Path;

/// One step of a field path.
#[derive(Debug, Clone, PartialEq)]
pub enum PathSeg {
    /// An object key.
    Key(String),
    /// An array index (0-based).
    Index(usize),
}

/// `vehicles[3].init.X` -> \[Key(vehicles), Index(3), Key(init), Key(X)\]; the empty path is the
/// whole document.
pub fn field_path(field: &str) -> Vec<PathSeg> {
    let mut out = Vec::new();
    for part in field.split('.') {
        let mut pieces = part.split('[');
        if let Some(key) = pieces.next() {
            if !key.is_empty() {
                out.push(PathSeg::Key(key.to_string()));
            }
        }
        for idx in pieces {
            if let Ok(i) = idx.trim_end_matches(']').parse::<usize>() {
                out.push(PathSeg::Index(i));
            }
        }
    }
    out
}

/// Where the value at a path starts: exactly, or failing that, the deepest enclosing value that
/// is present in the text (a defaulted field is not in the text; its object is).
struct Located {
    exact: Option<usize>,
    enclosing: usize,
}

struct Scan<'a> {
    b: &'a [u8],
    pos: usize,
    target: &'a [PathSeg],
    found: Option<usize>,
    /// Deepest prefix of the target matched so far, and where.
    best: (usize, usize),
}

impl Scan<'_> {
    fn ws(&mut self) {
        while self.pos < self.b.len() && self.b[self.pos].is_ascii_whitespace() {
            self.pos += 1;
        }
    }

    /// Skips a string starting at `pos` (on the quote); returns its raw content.
    fn string(&mut self) -> Option<String> {
        if self.b.get(self.pos) != Some(&b'"') {
            return None;
        }
        let start = self.pos + 1;
        self.pos += 1;
        while self.pos < self.b.len() {
            match self.b[self.pos] {
                b'\\' => self.pos += 2,
                b'"' => {
                    let raw = String::from_utf8_lossy(&self.b[start..self.pos]).into_owned();
                    self.pos += 1;
                    return Some(raw);
                }
                _ => self.pos += 1,
            }
        }
        None
    }

    /// Scans one value; stops as soon as the target is found.
    fn value(&mut self, path: &mut Vec<PathSeg>) -> Option<()> {
        self.ws();
        if self.found.is_some() {
            return Some(());
        }
        if path.len() > self.best.0 && self.target.starts_with(path) {
            self.best = (path.len(), self.pos);
        }
        if path.as_slice() == self.target {
            self.found = Some(self.pos);
            return Some(());
        }
        match *self.b.get(self.pos)? {
            b'{' => {
                self.pos += 1;
                loop {
                    self.ws();
                    if self.b.get(self.pos) == Some(&b'}') {
                        self.pos += 1;
                        return Some(());
                    }
                    let key = self.string()?;
                    self.ws();
                    if self.b.get(self.pos) != Some(&b':') {
                        return None;
                    }
                    self.pos += 1;
                    path.push(PathSeg::Key(key));
                    self.value(path)?;
                    path.pop();
                    if self.found.is_some() {
                        return Some(());
                    }
                    self.ws();
                    match self.b.get(self.pos)? {
                        b',' => self.pos += 1,
                        b'}' => {
                            self.pos += 1;
                            return Some(());
                        }
                        _ => return None,
                    }
                }
            }
            b'[' => {
                self.pos += 1;
                let mut i = 0;
                loop {
                    self.ws();
                    if self.b.get(self.pos) == Some(&b']') {
                        self.pos += 1;
                        return Some(());
                    }
                    path.push(PathSeg::Index(i));
                    self.value(path)?;
                    path.pop();
                    if self.found.is_some() {
                        return Some(());
                    }
                    i += 1;
                    self.ws();
                    match self.b.get(self.pos)? {
                        b',' => self.pos += 1,
                        b']' => {
                            self.pos += 1;
                            return Some(());
                        }
                        _ => return None,
                    }
                }
            }
            b'"' => self.string().map(|_| ()),
            _ => {
                while self.pos < self.b.len()
                    && !matches!(self.b[self.pos], b',' | b']' | b'}')
                    && !self.b[self.pos].is_ascii_whitespace()
                {
                    self.pos += 1;
                }
                Some(())
            }
        }
    }
}

fn locate(text: &str, target: &[PathSeg]) -> Located {
    let mut scan = Scan {
        b: text.as_bytes(),
        pos: 0,
        target,
        found: None,
        best: (0, 0),
    };
    scan.value(&mut Vec::new());
    Located {
        exact: scan.found,
        enclosing: scan.found.unwrap_or(scan.best.1),
    }
}

/// 1-based line of byte offset `at`.
fn line_at(text: &str, at: usize) -> usize {
    text.as_bytes()[..at.min(text.len())]
        .iter()
        .filter(|&&c| c == b'\n')
        .count()
        + 1
}

/// 1-based line of the value at `target`, if it is in the text (an empty path means the whole
/// document).
pub fn line_of(text: &str, target: &[PathSeg]) -> Option<usize> {
    locate(text, target).exact.map(|at| line_at(text, at))
}

/// 1-based line of the value at `field` (a path like `vehicles[3].init.X`), or of its deepest
/// enclosing value present in the text (a defaulted field is not in the text; its object is).
pub fn line_of_or_enclosing(text: &str, field: &str) -> usize {
    line_at(text, locate(text, &field_path(field)).enclosing)
}

/// What a serde_json error (through serde_path_to_error) says, for a located error message.
#[derive(Debug, Clone, PartialEq)]
pub struct JsonErrorParts {
    /// Line of the error (1-based).
    pub line: usize,
    /// Column of the error (1-based).
    pub column: usize,
    /// Dotted path of the field, or `(top level)`.
    pub path: String,
    /// serde_json's message without its ` at line L column C` suffix.
    pub message: String,
}

impl JsonErrorParts {
    /// The parts of `err`.
    pub fn new(err: serde_path_to_error::Error<serde_json::Error>) -> Self {
        let path = err.path().to_string();
        let inner = err.into_inner();
        let (line, column) = (inner.line(), inner.column());
        let full = inner.to_string();
        let suffix = format!(" at line {line} column {column}");
        let message = full.strip_suffix(&suffix).unwrap_or(&full).to_string();
        JsonErrorParts {
            line,
            column,
            path: if path.is_empty() || path == "." {
                "(top level)".into()
            } else {
                path
            },
            message,
        }
    }
}

/// `file:line`, or `file` when the line is unknown.
pub fn file_line(file: &str, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("{file}:{l}"),
        None => file.to_string(),
    }
}

/// The file stem of `path` (a file's default name), or `default` when it has none.
pub fn stem_or(path: &Path, default: &str) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| default.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_fields_and_falls_back_to_the_enclosing_object() {
        let text = "{\n \"a\": 1,\n \"v\": [\n  {\"id\": 1},\n  {\"id\": 2,\n   \"x\": 5}\n ]\n}";
        assert_eq!(line_of_or_enclosing(text, "a"), 2);
        assert_eq!(line_of_or_enclosing(text, "v[1].id"), 5);
        assert_eq!(line_of_or_enclosing(text, "v[1].x"), 6);
        assert_eq!(line_of_or_enclosing(text, "v[0].missing"), 4);
        assert_eq!(line_of(text, &field_path("v[1].x")), Some(6));
        assert_eq!(line_of(text, &field_path("v[0].missing")), None);
        assert_eq!(line_of(text, &[]), Some(1));
    }

    #[test]
    fn paths_split_into_keys_and_indices() {
        assert_eq!(
            field_path("delta_deg.knots[3]"),
            vec![
                PathSeg::Key("delta_deg".into()),
                PathSeg::Key("knots".into()),
                PathSeg::Index(3)
            ]
        );
        assert!(field_path("").is_empty());
    }
}
