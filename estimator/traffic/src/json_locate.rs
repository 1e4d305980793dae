//! Finds the line where the value at a field path (`vehicles[3].init.X`) starts in JSON text
//! already known to parse: serde_json reports positions only for its own errors, this gives them
//! to validation errors.

/// One step of a field path.
#[derive(Debug, Clone, PartialEq)]
enum Seg {
    Key(String),
    Index(usize),
}

/// `vehicles[3].init.X` -> \[Key(vehicles), Index(3), Key(init), Key(X)\].
fn parse_path(field: &str) -> Vec<Seg> {
    let mut out = Vec::new();
    for part in field.split('.') {
        let mut pieces = part.split('[');
        if let Some(key) = pieces.next() {
            if !key.is_empty() {
                out.push(Seg::Key(key.to_string()));
            }
        }
        for idx in pieces {
            if let Ok(i) = idx.trim_end_matches(']').parse::<usize>() {
                out.push(Seg::Index(i));
            }
        }
    }
    out
}

struct Scan<'a> {
    b: &'a [u8],
    pos: usize,
    target: &'a [Seg],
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

    fn value(&mut self, path: &mut Vec<Seg>) -> Option<()> {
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
                    path.push(Seg::Key(key));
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
                    path.push(Seg::Index(i));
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

/// 1-based line of the value at `field`, or of its deepest enclosing value present in the text
/// (a defaulted field is not in the text; its object is).
pub(crate) fn line_of(text: &str, field: &str) -> Option<usize> {
    let target = parse_path(field);
    let mut scan = Scan {
        b: text.as_bytes(),
        pos: 0,
        target: &target,
        found: None,
        best: (0, 0),
    };
    scan.value(&mut Vec::new());
    let at = scan.found.unwrap_or(scan.best.1);
    Some(
        text.as_bytes()[..at.min(text.len())]
            .iter()
            .filter(|&&c| c == b'\n')
            .count()
            + 1,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_nested_fields_and_falls_back_to_the_enclosing_object() {
        let text = "{\n \"a\": 1,\n \"v\": [\n  {\"id\": 1},\n  {\"id\": 2,\n   \"x\": 5}\n ]\n}";
        assert_eq!(line_of(text, "a"), Some(2));
        assert_eq!(line_of(text, "v[1].id"), Some(5));
        assert_eq!(line_of(text, "v[1].x"), Some(6));
        assert_eq!(line_of(text, "v[0].missing"), Some(4));
    }
}
