//! # Trace: one row per control sample
//!
//! Columns (SPEC contract): `t`, then per joint `q_j`, `dq_j`, `qref_j`, `u_j` (the command that
//! enters the actuator) and `tau_j` (actuator output), then the controller's diagnostic channels
//! `name_j`. Joints are numbered from 1. Storage is row-major and preallocated for the whole run.

use std::io::{self, Write};

/// A recorded run.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    names: Vec<String>,
    data: Vec<f64>,
}

impl Trace {
    /// Empty trace with the given column names and room for `rows` rows.
    pub fn with_capacity(names: Vec<String>, rows: usize) -> Self {
        let n = names.len();
        Self { names, data: Vec::with_capacity(rows * n) }
    }

    /// A trace from its column names and its row-major values (`data.len()` must be a multiple
    /// of `names.len()`): the inverse of [`into_parts`](Self::into_parts).
    pub fn from_parts(names: Vec<String>, data: Vec<f64>) -> Self {
        assert!(
            data.len().is_multiple_of(names.len().max(1)),
            "{} values do not fill rows of {} columns",
            data.len(),
            names.len()
        );
        Self { names, data }
    }

    /// The column names and the row-major values (`len() * width()` numbers, row `k` at
    /// `k * width()`), moved out without a copy (the Python package hands them to NumPy so).
    pub fn into_parts(self) -> (Vec<String>, Vec<f64>) {
        (self.names, self.data)
    }

    /// Column names.
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        self.names.len()
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.data.len() / self.names.len().max(1)
    }

    /// True when no row was recorded.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Appends a row (`row.len()` must equal the width). Does not allocate within capacity.
    #[inline]
    pub fn push(&mut self, row: &[f64]) {
        debug_assert_eq!(row.len(), self.names.len());
        self.data.extend_from_slice(row);
    }

    /// Appends a row of zeros and returns it for filling in place (no allocation within
    /// capacity).
    #[inline]
    pub fn push_zeroed(&mut self) -> &mut [f64] {
        let start = self.data.len();
        self.data.resize(start + self.names.len(), 0.0);
        &mut self.data[start..]
    }

    /// Row `k`.
    pub fn row(&self, k: usize) -> &[f64] {
        let w = self.width();
        &self.data[k * w..(k + 1) * w]
    }

    /// Index of column `name`.
    pub fn index(&self, name: &str) -> Option<usize> {
        self.names.iter().position(|n| n == name)
    }

    /// Values of column `name` (empty if absent).
    pub fn column(&self, name: &str) -> Vec<f64> {
        match self.index(name) {
            Some(i) => self.data.iter().skip(i).step_by(self.width()).copied().collect(),
            None => Vec::new(),
        }
    }

    /// Writes the trace as CSV with a header line. Numbers use Rust's shortest round-trip
    /// formatting, so the file is bit-exact and deterministic.
    pub fn write_csv<W: Write>(&self, w: W) -> io::Result<()> {
        let mut w = CsvRows::new(io::BufWriter::new(w), &self.names)?;
        for k in 0..self.len() {
            w.row(self.row(k))?;
        }
        w.into_inner()?.flush()
    }
}

/// Writes trace rows as CSV one at a time, exactly as [`Trace::write_csv`] does (the header, then
/// per row the values in Rust's shortest round-trip form, comma-separated): the streaming
/// writer of long runs. A row allocates nothing once the formatting buffer has grown (the
/// writer `W` is usually a `BufWriter`, whose flushes are the only system calls).
#[derive(Debug)]
pub struct CsvRows<W: Write> {
    w: W,
    buf: ryu_like::Buffer,
}

impl<W: Write> CsvRows<W> {
    /// Writes the header line `names` joined by commas.
    pub fn new(mut w: W, names: &[String]) -> io::Result<Self> {
        writeln!(w, "{}", names.join(","))?;
        Ok(Self { w, buf: ryu_like::Buffer::with_capacity(64) })
    }

    /// Writes one row.
    #[inline]
    pub fn row(&mut self, row: &[f64]) -> io::Result<()> {
        for (i, v) in row.iter().enumerate() {
            if i > 0 {
                self.w.write_all(b",")?;
            }
            self.w.write_all(self.buf.format(*v).as_bytes())?;
        }
        self.w.write_all(b"\n")
    }

    /// The underlying writer (not flushed).
    pub fn into_inner(self) -> io::Result<W> {
        Ok(self.w)
    }

    /// The underlying writer, by reference.
    pub fn get_mut(&mut self) -> &mut W {
        &mut self.w
    }
}

mod ryu_like {
    //! Shortest round-trip float formatting into a reusable buffer (std's `Display` for f64 is
    //! shortest-round-trip; this only avoids a fresh `String` per cell).
    use std::fmt::Write;

    #[derive(Debug, Default)]
    pub struct Buffer(String);

    impl Buffer {
        pub fn with_capacity(n: usize) -> Self {
            Self(String::with_capacity(n))
        }

        pub fn format(&mut self, v: f64) -> &str {
            self.0.clear();
            let _ = write!(self.0, "{v}");
            &self.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_and_csv() {
        let mut t = Trace::with_capacity(vec!["t".into(), "q_1".into()], 2);
        t.push(&[0.0, 1.5]);
        t.push(&[0.001, -0.1]);
        assert_eq!(t.len(), 2);
        assert_eq!(t.column("q_1"), vec![1.5, -0.1]);
        let mut out = Vec::new();
        t.write_csv(&mut out).unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), "t,q_1\n0,1.5\n0.001,-0.1\n");
        let (names, data) = t.clone().into_parts();
        assert_eq!(data, [0.0, 1.5, 0.001, -0.1]);
        assert_eq!(Trace::from_parts(names, data), t);
    }
}
