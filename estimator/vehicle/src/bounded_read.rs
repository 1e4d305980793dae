//! Input that cannot exhaust memory: a reader that refuses a physical line longer than a limit
//! (so `/dev/zero`, a binary file or a line without end fails at once instead of growing a
//! buffer), and the one way error messages quote input text (cut to a short prefix, so one bad
//! field of a 250 MB line does not put 250 MB on stderr).

use std::io::{self, Read};

/// Longest physical line any text input of the project may have.
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// Longest quotation of input text in an error message, in characters.
pub const MAX_QUOTE_CHARS: usize = 60;

/// `text` as an error message quotes it: at most [`MAX_QUOTE_CHARS`] characters, with `...` and
/// the full length when cut.
pub fn quote(text: &str) -> String {
    let mut chars = text.chars();
    let head: String = chars.by_ref().take(MAX_QUOTE_CHARS).collect();
    if chars.next().is_none() {
        head
    } else {
        format!("{head}... ({} bytes)", text.len())
    }
}

/// The error inside the `InvalidData` I/O error of [`LineLimited`] (a reader that wraps it, like
/// the csv crate, can find it with `downcast_ref`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("line {line} is longer than {limit} bytes")]
pub struct LineTooLong {
    /// 1-based.
    pub line: u64,
    /// The longest line allowed, bytes.
    pub limit: usize,
}

/// A reader that fails with `InvalidData` ([`LineTooLong`]) once a line (bytes between two
/// `\n`) exceeds `limit` bytes. The error says which line.
pub struct LineLimited<R> {
    inner: R,
    limit: usize,
    line_bytes: usize,
    line: u64,
}

impl<R: Read> LineLimited<R> {
    /// Wraps `inner`, allowing lines of at most `limit` bytes.
    pub fn new(inner: R, limit: usize) -> Self {
        Self {
            inner,
            limit,
            line_bytes: 0,
            line: 1,
        }
    }
}

impl<R: Read> Read for LineLimited<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            if b == b'\n' {
                self.line += 1;
                self.line_bytes = 0;
            } else {
                self.line_bytes += 1;
                if self.line_bytes > self.limit {
                    return Err(io::Error::new(
                        io::ErrorKind::InvalidData,
                        LineTooLong {
                            line: self.line,
                            limit: self.limit,
                        },
                    ));
                }
            }
        }
        Ok(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endless_line_fails_without_growing() {
        let endless = io::repeat(0u8).take(10 * MAX_LINE_BYTES as u64);
        let mut r = LineLimited::new(endless, MAX_LINE_BYTES);
        let mut sink = Vec::new();
        let err = r.read_to_end(&mut sink).err().map(|e| e.to_string());
        assert!(err.is_some_and(|e| e.contains("line 1")));
        assert!(sink.len() <= 2 * MAX_LINE_BYTES);
    }

    #[test]
    fn short_lines_pass_unchanged() -> io::Result<()> {
        let text = "t,x\n1,2\n".repeat(1000);
        let mut out = String::new();
        LineLimited::new(text.as_bytes(), 16).read_to_string(&mut out)?;
        assert_eq!(out, text);
        Ok(())
    }

    #[test]
    fn quotes_are_short() {
        assert_eq!(quote("12x"), "12x");
        let long = "9".repeat(10_000);
        let q = quote(&long);
        assert!(q.len() < 100 && q.contains("10000 bytes"));
    }
}
