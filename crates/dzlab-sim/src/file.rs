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
        let _ = std::fs::remove_dir_all(&dir);
    }
}
