//! Reading the text files a user names (scenario files, the files they refer to, logs): whole,
//! UTF-8, and bounded, so that a path to an endless source (`/dev/zero`, a FIFO that never closes
//! its end of input with data flowing) stops with an error instead of reading forever.
//!
//! Two hooks let a scenario run where its files are not (a Dask worker on another machine):
//! [`record`] lists the files a piece of work read (the path as it was asked for and the text),
//! and [`Overlay`] makes such texts stand in for the files at those paths, process-wide, while it
//! lives: every read of the scenario's files ([`read_text`], the stage-1 parameters file) sees
//! them, on any thread, so a run on the worker reads what it read on the client and names the
//! files as the client names them.

use std::cell::RefCell;
use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

/// Path → (text, how many live overlays hold it).
type Stand = HashMap<PathBuf, (Arc<str>, usize)>;

/// Registered stand-ins.
static OVERLAID: Mutex<Option<Stand>> = Mutex::new(None);
/// Number of paths in [`OVERLAID`] (a read skips the lock while it is 0).
static OVERLAID_PATHS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static RECORDING: RefCell<Option<Vec<(PathBuf, String)>>> = const { RefCell::new(None) };
}

/// Texts standing in for files while this value lives (see the module docs). Two overlays may
/// hold the same path with the same text (concurrent tasks of one study); a path held with a
/// different text is refused.
#[derive(Debug)]
pub struct Overlay {
    paths: Vec<PathBuf>,
}

impl Overlay {
    /// Registers `files` (path as a scenario names it → text).
    pub fn new(files: impl IntoIterator<Item = (PathBuf, String)>) -> Result<Self, String> {
        let mut guard = OVERLAID.lock().unwrap_or_else(PoisonError::into_inner);
        let map = guard.get_or_insert_with(HashMap::new);
        let files: Vec<(PathBuf, String)> = files.into_iter().collect();
        for (p, text) in &files {
            if let Some((held, _)) = map.get(p)
                && **held != **text
            {
                return Err(format!(
                    "{}: another task in this process holds a different text for this file",
                    p.display()
                ));
            }
        }
        let mut paths = Vec::with_capacity(files.len());
        for (p, text) in files {
            map.entry(p.clone()).or_insert_with(|| (Arc::from(text), 0)).1 += 1;
            paths.push(p);
        }
        OVERLAID_PATHS.store(map.len(), Ordering::Relaxed);
        Ok(Self { paths })
    }
}

impl Drop for Overlay {
    fn drop(&mut self) {
        let mut guard = OVERLAID.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some(map) = guard.as_mut() {
            for p in &self.paths {
                if let Some(e) = map.get_mut(p) {
                    e.1 -= 1;
                    if e.1 == 0 {
                        map.remove(p);
                    }
                }
            }
            OVERLAID_PATHS.store(map.len(), Ordering::Relaxed);
        }
    }
}

/// The text an [`Overlay`] holds for `path`, if any (noted by [`record`] as a read).
pub fn overlaid(path: &Path) -> Option<String> {
    if OVERLAID_PATHS.load(Ordering::Relaxed) == 0 {
        return None;
    }
    let guard = OVERLAID.lock().unwrap_or_else(PoisonError::into_inner);
    let text = guard.as_ref()?.get(path)?.0.to_string();
    note(path, &text);
    Some(text)
}

/// Notes a read for [`record`] (on this thread).
pub fn note(path: &Path, text: &str) {
    RECORDING.with(|r| {
        if let Some(v) = r.borrow_mut().as_mut()
            && !v.iter().any(|(p, _)| p == path)
        {
            v.push((path.to_path_buf(), text.to_string()));
        }
    });
}

/// Runs `f` and returns, beside its value, every file it read on this thread through
/// [`read_text`] or [`overlaid`] (each once, in order of first read, under the path it was asked
/// for).
pub fn record<T>(f: impl FnOnce() -> T) -> (T, Vec<(PathBuf, String)>) {
    let outer = RECORDING.with(|r| r.borrow_mut().replace(Vec::new()));
    let v = f();
    let files = RECORDING.with(|r| std::mem::replace(&mut *r.borrow_mut(), outer)).unwrap_or_default();
    (v, files)
}

/// Largest input text file read \[bytes\]: 256 MiB (a recorded reference of 10⁶ samples of 7
/// joints as CSV is about 100 MB; a scenario is a few kB).
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// The whole text of `path`, at most [`MAX_INPUT_BYTES`]; the error says what is wrong (the
/// caller adds the file's name).
pub fn read_text(path: &Path) -> std::io::Result<String> {
    if let Some(text) = overlaid(path) {
        return Ok(text);
    }
    let text = read_text_limited(path, MAX_INPUT_BYTES)?;
    note(path, &text);
    Ok(text)
}

/// [`read_text`] with the limit `max` \[bytes\].
pub fn read_text_limited(path: &Path, max: u64) -> std::io::Result<String> {
    let f = std::fs::File::open(path)?;
    if f.metadata()?.is_dir() {
        return Err(std::io::Error::other("is a folder, not a file"));
    }
    let mut bytes = Vec::new();
    f.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(std::io::Error::other(format!(
            "more than {} MiB: not a text input dzlab reads (a device or an endless stream?)",
            max >> 20
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
        )
    })
}

/// Default limit on a scenario file \[bytes\]: 16 MiB (a scenario is a few kB; its long data live
/// in the CSV and model files it names). `DZLAB_MAX_SCENARIO_MIB` sets another.
pub const MAX_SCENARIO_BYTES: u64 = 16 << 20;

/// Most values one TOML array of a scenario may hold: 65 536 (a per-joint array holds one value
/// a joint, at most 2 048; longer data belong in a CSV file). Checked on the text before it is
/// parsed, so a huge array costs no memory.
pub const MAX_ARRAY_VALUES: usize = 65_536;

/// The scenario-file limit in force \[bytes\]: `DZLAB_MAX_SCENARIO_MIB` (a positive number of
/// MiB) or [`MAX_SCENARIO_BYTES`].
pub fn max_scenario_bytes() -> u64 {
    std::env::var("DZLAB_MAX_SCENARIO_MIB")
        .ok()
        .and_then(|v| v.trim().parse::<f64>().ok())
        .filter(|m| m.is_finite() && *m > 0.0)
        .map_or(MAX_SCENARIO_BYTES, |m| (m * 1048576.0).min(MAX_INPUT_BYTES as f64) as u64)
}

/// A scenario file's text, at most [`max_scenario_bytes`] (the error names the limit and how to
/// raise it).
pub fn read_scenario(path: &Path) -> std::io::Result<String> {
    let max = max_scenario_bytes();
    if let Ok(m) = std::fs::metadata(path)
        && m.is_file()
        && m.len() > max
    {
        return Err(std::io::Error::other(format!(
            "{:.1} MiB, over the scenario-file limit of {:.1} MiB (long data belong in the CSV files a scenario names; DZLAB_MAX_SCENARIO_MIB raises the limit)",
            m.len() as f64 / 1048576.0,
            max as f64 / 1048576.0
        )));
    }
    read_text_limited(path, max)
}

/// The first TOML array in `text` holding more than `max` values: the byte offset of its `[`.
/// A scan of the text (strings and comments skipped, inline tables not counted), before any
/// parsing.
pub fn oversized_array(text: &str, max: usize) -> Option<usize> {
    let b = text.as_bytes();
    // (offset of `[`, values so far) for arrays; `None` for an inline table.
    let mut stack: Vec<Option<(usize, usize)>> = Vec::new();
    let mut last = b'\n'; // last significant byte outside strings and comments
    let mut i = 0;
    let find = |from: usize, pat: &[u8]| -> usize {
        b[from..].windows(pat.len()).position(|w| w == pat).map_or(b.len(), |p| from + p + pat.len())
    };
    while i < b.len() {
        let c = b[i];
        match c {
            b'#' => {
                i = find(i, b"\n");
                last = b'\n';
                continue;
            }
            b'"' if b[i..].starts_with(b"\"\"\"") => {
                let mut j = i + 3;
                loop {
                    j = find(j, b"\"\"\"");
                    // An escaped quote before the closing run (`\"""`) does not close it.
                    if j >= b.len() || b[j - 4] != b'\\' {
                        break;
                    }
                }
                i = j;
            }
            b'"' => {
                let mut j = i + 1;
                while j < b.len() && b[j] != b'"' && b[j] != b'\n' {
                    j += if b[j] == b'\\' { 2 } else { 1 };
                }
                i = j + 1;
            }
            b'\'' if b[i..].starts_with(b"\'\'\'") => i = find(i + 3, b"\'\'\'"),
            b'\'' => i = find(i + 1, b"\'").min(find(i + 1, b"\n")),
            b'[' if !stack.is_empty() || last == b'=' => {
                stack.push(Some((i, 0)));
                i += 1;
            }
            b'{' => {
                stack.push(None);
                i += 1;
            }
            b']' | b'}' => {
                stack.pop();
                i += 1;
            }
            b',' => {
                if let Some(Some((at, n))) = stack.last_mut() {
                    *n += 1;
                    if *n >= max {
                        return Some(*at);
                    }
                }
                i += 1;
            }
            _ => i += 1,
        }
        if !c.is_ascii_whitespace() || c == b'\n' {
            last = if c == b'\n' && stack.is_empty() { b'\n' } else { c };
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_overlay_stands_in_for_a_file_and_record_lists_the_reads() {
        let p = PathBuf::from("no/such/dir/dzlab-overlay-test.urdf");
        assert!(read_text(&p).is_err());
        let o = Overlay::new([(p.clone(), "<robot/>".to_string())]).unwrap();
        // The same text again is shared; another text for the path is refused.
        let o2 = Overlay::new([(p.clone(), "<robot/>".to_string())]).unwrap();
        assert!(Overlay::new([(p.clone(), "<other/>".to_string())]).unwrap_err().contains("different text"));
        let (text, files) = record(|| read_text(&p).unwrap());
        assert_eq!(text, "<robot/>");
        assert_eq!(files, vec![(p.clone(), "<robot/>".to_string())]);
        drop(o);
        assert_eq!(read_text(&p).unwrap(), "<robot/>");
        drop(o2);
        assert!(read_text(&p).is_err());
    }

    #[test]
    fn endless_and_binary_sources_stop_with_an_error() {
        #[cfg(unix)]
        {
            let e = read_text_limited(Path::new("/dev/zero"), 1 << 20).unwrap_err();
            assert!(e.to_string().contains("more than 1 MiB"), "{e}");
        }
        let dir = std::env::temp_dir().join(format!("dzlab-file-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bin = dir.join("bin.toml");
        std::fs::write(&bin, [b'a', 0xff, 0xfe]).unwrap();
        assert!(read_text(&bin).unwrap_err().to_string().contains("not UTF-8 text (byte 1)"));
        assert!(read_text(&dir).unwrap_err().to_string().contains("is a folder"));
        let ok = dir.join("ok.toml");
        std::fs::write(&ok, "name = \"x\"\n").unwrap();
        assert_eq!(read_text(&ok).unwrap(), "name = \"x\"\n");
        let big = dir.join("big.toml");
        std::fs::write(&big, vec![b'#'; (MAX_SCENARIO_BYTES + 1) as usize]).unwrap();
        let e = read_scenario(&big).unwrap_err().to_string();
        assert!(e.contains("over the scenario-file limit of 16.0 MiB"), "{e}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_huge_array_is_found_on_the_text() {
        let long = format!("[a]\nx = [{}]\n", vec!["1"; 100].join(", "));
        assert_eq!(oversized_array(&long, 100), None, "100 values are allowed at 100");
        assert_eq!(oversized_array(&long, 99), Some(8));
        // Strings, comments, table headers and inline tables are not arrays of values.
        let t = "[[joint]]\n# [1,2,3,4]\nname = \"[1,2,3,4]\"\nlit = '[1,2,3]'\nm = \"\"\"\n[1,2,3]\"\"\"\nk = [{a = 1, b = 2, c = 3}]\nq = [[1, 2], [3, 4]]\n";
        assert_eq!(oversized_array(t, 3), None);
        assert_eq!(oversized_array("x = [1, 2, 3, 4]", 3), Some(4));
        assert_eq!(oversized_array("x = [\n 1,\n 2,\n 3,\n 4,\n]", 3), Some(4));
    }
}
