//! TOML files whose every error has a place: `FILE:LINE:COLUMN: key: message`.
//!
//! A file is read with serde (`deny_unknown_fields` on every table, typed fields) through
//! `serde_path_to_error` (the dotted key of a serde error, [`key_of`]), and the values a reader
//! checks further are [`toml::Spanned`], whose byte span [`line_column`] turns into a place. The
//! pipeline files (`pipeline-ops`) and the sensors files ([`crate::sensors`]) are read this way.

use std::ops::Range;
use std::path::Path;

use serde::de::DeserializeOwned;

/// A TOML file refused at a place.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}:{column}: {key}: {message}")]
pub struct PlacedError {
    /// The file, as named in messages.
    pub file: String,
    /// 1-based.
    pub line: usize,
    /// 1-based, in characters.
    pub column: usize,
    /// Dotted path of the key (`radar[1].rate_hz`), `(syntax)` or `(top level)`.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

/// A TOML text and the file it came from, for errors at places in it.
#[derive(Debug, Clone, Copy)]
pub struct TomlText<'a> {
    /// The text.
    pub text: &'a str,
    /// The file it came from.
    pub path: &'a Path,
}

impl TomlText<'_> {
    /// The text as a `T`: a syntax error, an unknown or missing key or a wrong type is an error
    /// at its place.
    pub fn deserialize<T: DeserializeOwned>(&self) -> Result<T, PlacedError> {
        let de =
            toml::Deserializer::parse(self.text).map_err(|e| self.toml_error(&e, "(syntax)"))?;
        serde_path_to_error::deserialize(de).map_err(|e| {
            let key = key_of(e.path(), e.inner().message());
            self.toml_error(e.inner(), &key)
        })
    }

    /// An error at byte `span` of the text.
    pub fn error(&self, span: Range<usize>, key: &str, message: impl Into<String>) -> PlacedError {
        let (line, column) = line_column(self.text, span.start);
        PlacedError {
            file: self.path.display().to_string(),
            line,
            column,
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// A `toml` error at its place (the start of the file where it has none).
    pub fn toml_error(&self, e: &toml::de::Error, key: &str) -> PlacedError {
        let message = e.message().trim().replace('\n', " ");
        self.error(e.span().unwrap_or(0..0), key, message)
    }
}

/// The dotted key of a serde error: its path without the private segments of `Spanned`, plus
/// the field an "unknown field" / "missing field" message names.
pub fn key_of(path: &serde_path_to_error::Path, message: &str) -> String {
    let mut key = String::new();
    for seg in path.iter() {
        let text = seg.to_string();
        if text.starts_with("$__") || text == "?" {
            continue;
        }
        if !key.is_empty() && !text.starts_with('[') {
            key.push('.');
        }
        key.push_str(&text);
    }
    for prefix in ["unknown field `", "missing field `"] {
        if let Some(field) = message
            .strip_prefix(prefix)
            .and_then(|rest| rest.split('`').next())
        {
            if !key.ends_with(field) {
                if !key.is_empty() {
                    key.push('.');
                }
                key.push_str(field);
            }
        }
    }
    if key.is_empty() {
        key.push_str("(top level)");
    }
    key
}

/// 1-based line and column (in characters) of byte `offset` of `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut end = offset.min(text.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let before = &text[..end];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn places_count_lines_and_characters() {
        assert_eq!(line_column("ab\ncd", 0), (1, 1));
        assert_eq!(line_column("ab\ncd", 4), (2, 2));
        assert_eq!(line_column("é\nx", 1), (1, 1));
        assert_eq!(line_column("é\nx", 99), (2, 2));
    }
}
