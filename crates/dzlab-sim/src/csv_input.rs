//! # CSV input: every CSV file dzlab reads goes through the `csv` crate
//!
//! Logs for `dzlab identify` ([`crate::teleop::identify::read_log_delimited`]) and reference
//! tables (`[reference] kind = "table"`, `file = …`) are read by one configuration of
//! [`csv::ReaderBuilder`]: a header row, a UTF-8 byte-order mark skipped (by `csv-core`), RFC 4180
//! quoting (`"a,b"`, `""` for a quote; quoted header names match unquoted ones), spaces around
//! fields trimmed, blank lines skipped, rows of another length reported by the caller (flexible
//! reading, so the message can name the line and both counts). The delimiter is a parameter
//! (`,` by default; `dzlab identify --delimiter ';'`).

/// A reader over `text` with a header row and `delimiter` between fields (see the module doc).
pub fn reader(text: &str, delimiter: u8) -> csv::Reader<&[u8]> {
    csv::ReaderBuilder::new()
        .delimiter(delimiter)
        .has_headers(true)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes())
}

/// Line numbers of a text by byte offset. (`csv::Position` of a record is where the reader
/// started looking for it: its `line` does not count the blank lines skipped before the record,
/// its byte offset points at them; the first byte after them starts the record.)
#[derive(Debug, Clone)]
pub struct Lines<'a> {
    text: &'a [u8],
    starts: Vec<usize>,
}

impl<'a> Lines<'a> {
    /// Indexes the line starts of `text`.
    pub fn new(text: &'a str) -> Self {
        let starts = std::iter::once(0).chain(text.match_indices('\n').map(|(i, _)| i + 1)).collect();
        Self { text: text.as_bytes(), starts }
    }

    /// The line (1-based) of the record (or error) at `p`.
    pub fn of(&self, p: &csv::Position) -> usize {
        let mut b = p.byte() as usize;
        while b < self.text.len() && matches!(self.text[b], b'\n' | b'\r') {
            b += 1;
        }
        self.starts.partition_point(|&s| s <= b).max(1)
    }
}

/// The line (1-based) and a one-line description of a CSV reading error.
pub fn describe(e: &csv::Error, lines: &Lines) -> (usize, String) {
    let line = e.position().map_or(0, |p| lines.of(p));
    let message = match e.kind() {
        csv::ErrorKind::Utf8 { err, .. } => format!("field {}: invalid UTF-8", err.field() + 1),
        csv::ErrorKind::UnequalLengths { expected_len, len, .. } => {
            format!("{len} fields, the header has {expected_len}")
        }
        _ => e.to_string(),
    };
    (line, one_line(&message))
}

/// A cell as shown in an error: on one line, at most 40 characters.
pub fn shown(cell: &str) -> String {
    let s = one_line(cell);
    if s.chars().count() > 40 { s.chars().take(40).collect::<String>() + "…" } else { s }
}

/// `s` with line breaks (and other control characters) written as escapes, so that a message
/// that quotes it stays one line.
pub fn one_line(s: &str) -> String {
    s.chars().flat_map(|c| if c.is_control() { c.escape_default().collect::<Vec<_>>() } else { vec![c] }).collect()
}

/// A `--delimiter` value that is not one ASCII character (other than a quote or a line break),
/// `\t` or `tab`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--delimiter {given:?}: allowed one ASCII character other than a quote or a line break (or `tab`)")]
pub struct DelimiterError {
    /// The value given.
    pub given: String,
}

/// The delimiter byte of a `--delimiter` value: one ASCII character, or `\t` / `tab`.
pub fn parse_delimiter(s: &str) -> Result<u8, DelimiterError> {
    match s {
        "\\t" | "tab" | "\t" => Ok(b'\t'),
        _ if s.len() == 1 && s.is_ascii() && s != "\"" && s != "\n" && s != "\r" => Ok(s.as_bytes()[0]),
        _ => Err(DelimiterError { given: s.to_string() }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bom_quotes_and_delimiter() {
        // (A quote opens a quoted field only as its first character, RFC 4180.)
        let text = "\u{feff}\"t\";\"a;b\"\n1;\"2\"\n\n3 ; 4\n";
        let mut r = reader(text, b';');
        let h: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(h, ["t", "a;b"]);
        let rows: Vec<Vec<String>> = r.records().map(|x| x.unwrap().iter().map(String::from).collect()).collect();
        assert_eq!(rows, [["1", "2"], ["3", "4"]]);
        let mut r = reader(text, b';');
        let lines = Lines::new(text);
        let at: Vec<usize> = r.records().map(|x| lines.of(x.unwrap().position().unwrap())).collect();
        assert_eq!(at, [2, 4], "the blank line 3 counts");
    }

    #[test]
    fn delimiters() {
        assert_eq!(parse_delimiter(";"), Ok(b';'));
        assert_eq!(parse_delimiter("tab"), Ok(b'\t'));
        assert!(parse_delimiter(";;").is_err() && parse_delimiter("\"").is_err() && parse_delimiter("é").is_err());
    }
}
