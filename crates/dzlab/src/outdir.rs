//! # Output folders: dzlab deletes or replaces only what it wrote itself
//!
//! The contract of every command that takes `--out DIR`:
//!
//! - **The manifest lists what dzlab wrote, recorded as it wrote it.** Every file a command writes
//!   goes through [`record`] (called by [`crate::stream::write_atomic`], the trace sink, the plots,
//!   the report page, …) at the moment it is complete: its path, size and modification time go into
//!   the command's [`OutDir`], which writes them into `manifest.json` at the end. The folder is
//!   never scanned to decide what dzlab wrote.
//! - **Cleaning removes only dzlab's unchanged files.** A file the earlier manifest listed that this
//!   command did not write again is removed only when its size and modification time are still the
//!   recorded ones; anything else stays and is named once, on stderr ("kept 2 files dzlab did not
//!   write: …"). A file dzlab never listed is never replaced either: writing over it is refused
//!   (`--force` allows it).
//! - **Refusals before anything is written.** `--out` at a filesystem root, at the home folder, or at
//!   a folder holding `.git` (a checkout) is refused outright; a non-empty folder without a dzlab
//!   manifest is refused unless `--force` (naming the first foreign file); an existing file is
//!   refused.
//! - **One command at a time per folder.** The folder's `.dzlab.lock` is locked (an advisory lock,
//!   `std::fs::File::try_lock`) for the whole command; a second command names the holder's PID and
//!   exits 2, or waits with `--wait`.
//! - **A killed command never leaves an old result looking current.** When a command starts in a
//!   folder with an earlier manifest, that manifest is rewritten first with `"complete": false` and
//!   `"in_progress": PID` (its file list kept, so nothing becomes unknown); the new manifest replaces
//!   it at the end. A command that stops on an error still writes the manifest (complete: false) of
//!   what it wrote, and removes its temporary files.

use anyhow::{Context, Result, bail};
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::fs::File;
use std::io::{Read, Seek, Write};
use std::path::{Component, Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::UNIX_EPOCH;

/// The manifest file name.
pub const MANIFEST: &str = "manifest.json";

/// The advisory lock file of an output folder (kept; its content is the holder's PID).
pub const LOCK: &str = ".dzlab.lock";

/// The marker file of earlier dzlab versions (ignored when a folder is checked).
const OLD_MARKER: &str = ".dzlab-writing";

/// Most entries a folder check looks at before it stops (a folder that large is not an output
/// folder; it is refused without `--force`).
const SCAN_LIMIT: usize = 20_000;

static FORCE: AtomicBool = AtomicBool::new(false);
static WAIT: AtomicBool = AtomicBool::new(false);

/// `--force`: write into a non-empty folder without a dzlab manifest, and replace files dzlab did
/// not write.
pub fn set_force(on: bool) {
    FORCE.store(on, Ordering::Relaxed);
}

/// `--wait`: wait for another command holding the folder's lock instead of exiting 2.
pub fn set_wait(on: bool) {
    WAIT.store(on, Ordering::Relaxed);
}

/// What the manifest records of one file: its size \[bytes\] and modification time \[ns since the
/// Unix epoch\], read right after dzlab wrote it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// Size in bytes.
    pub bytes: u64,
    /// Modification time, ns since the Unix epoch.
    pub mtime_ns: u64,
}

impl Stamp {
    fn of(path: &Path) -> Option<Self> {
        let m = std::fs::symlink_metadata(path).ok()?;
        if !m.is_file() {
            return None;
        }
        let mtime_ns = m.modified().ok()?.duration_since(UNIX_EPOCH).ok()?.as_nanos();
        Some(Self { bytes: m.len(), mtime_ns: u64::try_from(mtime_ns).unwrap_or(u64::MAX) })
    }

    fn json(self) -> Value {
        json!({ "bytes": self.bytes, "mtime_ns": self.mtime_ns })
    }
}

/// A command's writes in progress, under one root.
struct Active {
    id: u64,
    root: PathBuf,
    written: BTreeMap<String, Stamp>,
    /// Files found in the folder at the start that dzlab did not write (relative paths).
    foreign: BTreeSet<String>,
}

static ACTIVE: Mutex<Vec<Active>> = Mutex::new(Vec::new());

fn active() -> std::sync::MutexGuard<'static, Vec<Active>> {
    ACTIVE.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The absolute form of `path` with its parent resolved (the file itself need not exist).
fn resolve(path: &Path) -> Option<PathBuf> {
    let name = path.file_name()?;
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(std::fs::canonicalize(parent).ok()?.join(name))
}

fn rel_of(root: &Path, abs: &Path) -> Option<String> {
    let r = abs.strip_prefix(root).ok()?;
    let s = r.to_string_lossy().replace('\\', "/");
    (!s.is_empty()).then_some(s)
}

/// Finds the innermost active command whose folder holds `abs`.
fn owner<'a>(list: &'a mut [Active], abs: &Path) -> Option<(&'a mut Active, String)> {
    let a = list.iter_mut().filter(|a| abs.starts_with(&a.root)).max_by_key(|a| a.root.as_os_str().len())?;
    let rel = rel_of(&a.root, abs)?;
    Some((a, rel))
}

/// Records that dzlab has just written `path` (complete): the command whose output folder holds it
/// lists it in its manifest with the size and modification time it has now. A path under no
/// command's folder (a library call without an [`OutDir`]) is not recorded.
pub fn record(path: &Path) {
    let Some(abs) = resolve(path) else { return };
    let mut list = active();
    if let Some((a, rel)) = owner(&mut list, &abs)
        && let Some(st) = Stamp::of(&abs)
    {
        a.foreign.remove(&rel);
        a.written.insert(rel, st);
    }
}

/// Refuses to write `path` when it is a file dzlab did not write (found in the folder when the
/// command started) and `--force` was not given.
pub fn guard(path: &Path) -> Result<()> {
    if FORCE.load(Ordering::Relaxed) {
        return Ok(());
    }
    let Some(abs) = resolve(path) else { return Ok(()) };
    let mut list = active();
    if let Some((a, rel)) = owner(&mut list, &abs)
        && a.foreign.contains(&rel)
    {
        bail!(
            "{}: not written by dzlab (not in the folder's manifest, or changed since): refusing to replace it; move it away, or pass --force",
            path.display()
        );
    }
    Ok(())
}

/// Whether `path` was written by the running command: `Some(true/false)` when a command's output
/// folder holds it, `None` otherwise.
pub fn written_now(path: &Path) -> Option<bool> {
    let abs = resolve(path)?;
    let mut list = active();
    let (a, rel) = owner(&mut list, &abs)?;
    Some(a.written.contains_key(&rel))
}

/// An earlier manifest: each listed file with its stamp when recorded (manifests of older dzlab
/// versions have none).
#[derive(Debug, Default, Clone)]
struct Manifest {
    files: BTreeMap<String, Option<Stamp>>,
}

fn read_manifest(path: &Path) -> Option<Manifest> {
    let v: Value = serde_json::from_slice(&std::fs::read(path).ok()?).ok()?;
    if v.get("written_by")?.as_str()? != "dzlab" {
        return None;
    }
    let stamps = v.get("stamps").and_then(Value::as_object);
    let mut files = BTreeMap::new();
    for f in v.get("files")?.as_array()?.iter().filter_map(Value::as_str) {
        if !is_plain_relative(f) {
            continue;
        }
        let st = stamps
            .and_then(|s| s.get(f))
            .and_then(|s| Some(Stamp { bytes: s.get("bytes")?.as_u64()?, mtime_ns: s.get("mtime_ns")?.as_u64()? }));
        files.insert(f.to_string(), st);
    }
    Some(Manifest { files })
}

fn is_plain_relative(f: &str) -> bool {
    !f.is_empty() && Path::new(f).components().all(|c| matches!(c, Component::Normal(_)))
}

/// Whether `name` (a file name in an output folder) is one of dzlab's own bookkeeping files.
fn is_bookkeeping(name: &str, top: bool) -> bool {
    name == LOCK || name == OLD_MARKER || (top && name == MANIFEST) || (name.starts_with('.') && name.ends_with(".tmp"))
}

/// The files under `dir` (relative paths, at most [`SCAN_LIMIT`] entries looked at; `true` when
/// it stopped there), bookkeeping files excluded. Symbolic links count as files (never followed).
fn scan(dir: &Path) -> (Vec<String>, bool) {
    let mut out = Vec::new();
    let mut seen = 0usize;
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        let mut entries: Vec<_> = entries.flatten().collect();
        entries.sort_by_key(std::fs::DirEntry::file_name);
        for e in entries {
            seen += 1;
            if seen > SCAN_LIMIT {
                return (out, true);
            }
            let p = e.path();
            let Ok(ft) = e.file_type() else { continue };
            if ft.is_dir() {
                stack.push(p);
                continue;
            }
            let name = e.file_name().to_string_lossy().into_owned();
            if is_bookkeeping(&name, d == dir) {
                continue;
            }
            if let Some(rel) = rel_of(dir, &p) {
                out.push(rel);
            }
        }
    }
    out.sort();
    (out, false)
}

/// Refuses a folder that must never be an output folder: a filesystem root, the home folder, a
/// checkout (it holds `.git`), or an existing file.
fn refuse_outright(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        bail!("--out {}: a file, not a folder", dir.display());
    }
    // The folder as it will be: an existing one resolved, a new one under its resolved parent.
    let abs = if dir.exists() { std::fs::canonicalize(dir).ok() } else { resolve(dir) };
    let Some(abs) = abs else { return Ok(()) };
    if abs.parent().is_none() {
        bail!(
            "--out {}: a filesystem root; dzlab writes only into a folder of its own (e.g. --out out/run)",
            dir.display()
        );
    }
    if let Some(home) = std::env::var_os("HOME").filter(|h| !h.is_empty())
        && std::fs::canonicalize(&home).is_ok_and(|h| h == abs)
    {
        bail!(
            "--out {}: the home folder; dzlab writes only into a folder of its own (e.g. --out out/run)",
            dir.display()
        );
    }
    if abs.join(".git").exists() {
        bail!(
            "--out {}: a checkout (it holds .git); dzlab writes only into a folder of its own (e.g. --out {}/out)",
            dir.display(),
            dir.display()
        );
    }
    Ok(())
}

/// Takes the folder's advisory lock (`.dzlab.lock`), waiting with `--wait`; else one line naming
/// the process that holds it.
fn lock(dir: &Path) -> Result<File> {
    let path = dir.join(LOCK);
    let mut f = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .open(&path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    match f.try_lock() {
        Ok(()) => {}
        Err(std::fs::TryLockError::WouldBlock) => {
            let mut holder = String::new();
            let _ = f.read_to_string(&mut holder);
            let holder = holder.trim();
            let who = if holder.is_empty() { "another process".to_string() } else { format!("process {holder}") };
            if WAIT.load(Ordering::Relaxed) {
                if !crate::stream::progress::quiet() {
                    eprintln!("{}: in use by dzlab ({who}); waiting (--wait)", dir.display());
                }
                f.lock().with_context(|| format!("cannot lock {}", path.display()))?;
            } else {
                bail!(
                    "{}: in use by another dzlab command ({who}); wait for it to end, pass --wait, or choose another --out",
                    dir.display()
                );
            }
        }
        Err(std::fs::TryLockError::Error(e)) => {
            return Err(e).with_context(|| format!("cannot lock {}", path.display()));
        }
    }
    f.set_len(0)?;
    f.rewind()?;
    write!(f, "{}", std::process::id())?;
    f.flush()?;
    Ok(f)
}

/// An output folder of one command (see the module docs): [`begin`](Self::begin) checks and
/// locks it, [`record`] lists what the command writes, [`finish`](Self::finish) writes the
/// manifest and removes the earlier manifest's files that are unchanged and not written again.
/// Dropped without `finish` (an error), it still writes the manifest, `complete: false`, and
/// removes nothing.
pub struct OutDir {
    id: u64,
    dir: PathBuf,
    old: Manifest,
    carry: BTreeMap<String, Stamp>,
    /// The earlier manifest's bytes (restored by [`abandon`](Self::abandon)).
    old_text: Option<Vec<u8>>,
    /// Whether this command created the folder.
    created: bool,
    _lock: File,
    finished: bool,
}

impl OutDir {
    /// Checks the folder (refusals), creates it if needed, locks it and marks any earlier result
    /// in it stale.
    pub fn begin(dir: &Path) -> Result<Self> {
        Self::open(dir, false)
    }

    /// As [`begin`](Self::begin), continuing the command whose manifest is in `dir` (`--resume`):
    /// the files it listed that are unchanged count as written by this command.
    pub fn resume(dir: &Path) -> Result<Self> {
        Self::open(dir, true)
    }

    fn open(dir: &Path, resume: bool) -> Result<Self> {
        refuse_outright(dir)?;
        let created = !dir.exists();
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let root = std::fs::canonicalize(dir).with_context(|| format!("cannot read {}", dir.display()))?;
        let lock_existed = root.join(LOCK).exists();
        let undo = |e: anyhow::Error| {
            // A refusal leaves the folder as it was: no lock file, no folder it created.
            if !lock_existed {
                let _ = std::fs::remove_file(root.join(LOCK));
            }
            if created {
                let _ = std::fs::remove_dir(&root);
            }
            e
        };
        let lock = lock(&root).inspect_err(|_e| {
            // Another command's lock file is not ours to remove.
            if created {
                let _ = std::fs::remove_dir(&root);
            }
        })?;
        Self::checked(dir, root.clone(), resume, lock, created).map_err(undo)
    }

    fn checked(dir: &Path, root: PathBuf, resume: bool, lock: File, created: bool) -> Result<Self> {
        static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let manifest_path = root.join(MANIFEST);
        let old = read_manifest(&manifest_path);
        let old_text = old.as_ref().and_then(|_| std::fs::read(&manifest_path).ok());
        let (files, truncated) = scan(&root);
        let force = FORCE.load(Ordering::Relaxed);
        let mut foreign = BTreeSet::new();
        let mut carry = BTreeMap::new();
        for f in files {
            let ours = old.as_ref().and_then(|m| m.files.get(&f)).map(|st| match st {
                Some(st) => Stamp::of(&root.join(&f)) == Some(*st),
                // An older manifest without stamps: dzlab's name, but not known to be unchanged.
                None => false,
            });
            match ours {
                Some(true) => {
                    if resume && let Some(Some(st)) = old.as_ref().map(|m| m.files[&f]) {
                        carry.insert(f, st);
                    }
                }
                Some(false) | None => {
                    if old.is_none() && !force {
                        bail!(
                            "--out {}: not empty and not a dzlab output folder (no {MANIFEST}; first file: {f}); choose an empty or new folder, or pass --force",
                            dir.display()
                        );
                    }
                    if ours.is_none() {
                        foreign.insert(f);
                    }
                }
            }
        }
        if truncated && old.is_none() && !force {
            bail!(
                "--out {}: a large folder (over {SCAN_LIMIT} entries) and not a dzlab output folder; pass --force",
                dir.display()
            );
        }
        let old = old.unwrap_or_default();
        if !old.files.is_empty() {
            // Mark the earlier result stale before anything of it changes.
            let m = manifest_json(&old_stamped(&old), false, Some(std::process::id()));
            crate::stream::write_atomic_unrecorded(&manifest_path, m)?;
        }
        let id = NEXT.fetch_add(1, Ordering::Relaxed);
        active().push(Active { id, root: root.clone(), written: BTreeMap::new(), foreign });
        Ok(Self { id, dir: root, old, carry, old_text, created, _lock: lock, finished: false })
    }

    /// The folder (resolved).
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Gives up a command that failed: as dropping it (`existed` is known to the folder already).
    pub fn abandon(self, _existed: bool) {}

    /// Leaves the folder as it was when the command wrote nothing: the earlier manifest restored,
    /// and a folder this command created removed with its lock file when it holds nothing else.
    /// Returns false (and does nothing) when something was written.
    fn restore_if_untouched(&mut self) -> bool {
        let nothing = {
            let list = active();
            list.iter().find(|a| a.id == self.id).is_none_or(|a| a.written.is_empty())
        };
        if !nothing || !self.carry.is_empty() {
            return false;
        }
        let _ = self.take();
        match &self.old_text {
            Some(t) => {
                let _ = crate::stream::write_atomic_unrecorded(&self.dir.join(MANIFEST), t);
            }
            None => {
                let _ = std::fs::remove_file(self.dir.join(MANIFEST));
            }
        }
        if self.created {
            let _ = std::fs::remove_file(self.dir.join(LOCK));
            let _ = std::fs::remove_dir(&self.dir);
        }
        true
    }

    fn take(&self) -> (BTreeMap<String, Stamp>, BTreeSet<String>) {
        let mut list = active();
        let Some(i) = list.iter().position(|a| a.id == self.id) else { return Default::default() };
        let a = list.swap_remove(i);
        (a.written, a.foreign)
    }

    /// Writes the manifest (`complete`: the command ran to its end) and removes the files of the
    /// earlier manifest that this command did not write and that are unchanged since; names the
    /// files it keeps that dzlab did not write. Returns the files written (relative).
    pub fn finish(mut self, complete: bool) -> Result<Vec<String>> {
        self.finished = true;
        self.close(complete, true)
    }

    fn close(&mut self, complete: bool, clean: bool) -> Result<Vec<String>> {
        let (written, foreign) = self.take();
        let mut files: BTreeMap<String, Stamp> = self.carry.clone();
        files.extend(written);
        // A file written then removed by the command (a finished journal) is not listed.
        files.retain(|f, _| self.dir.join(f).is_file());
        let mut kept: BTreeSet<String> = foreign;
        let mut listed_stale = BTreeMap::new();
        for (f, st) in &self.old.files {
            if files.contains_key(f) {
                continue;
            }
            let p = self.dir.join(f);
            let now = Stamp::of(&p);
            if now.is_none() {
                continue; // gone already
            }
            match st {
                Some(st) if now == Some(*st) => {
                    if clean {
                        let _ = std::fs::remove_file(&p);
                        remove_empty_parents(&self.dir, &p);
                    } else {
                        // Not cleaned (the command stopped early): still dzlab's.
                        listed_stale.insert(f.clone(), *st);
                    }
                }
                _ => {
                    kept.insert(f.clone());
                }
            }
        }
        kept.retain(|f| !files.contains_key(f) && self.dir.join(f).exists());
        if !kept.is_empty() && !crate::stream::progress::quiet() {
            let n = kept.len();
            let names: Vec<&str> = kept.iter().take(5).map(String::as_str).collect();
            let more = if n > 5 { format!(", and {} more", n - 5) } else { String::new() };
            eprintln!(
                "kept {n} file{} dzlab did not write (or that changed since it wrote {}) in {}: {}{more}",
                if n == 1 { "" } else { "s" },
                if n == 1 { "it" } else { "them" },
                self.dir.display(),
                names.join(", ")
            );
        }
        let names: Vec<String> = files.keys().cloned().collect();
        files.extend(listed_stale);
        let m = manifest_json(&files, complete, None);
        crate::stream::write_atomic_unrecorded(&self.dir.join(MANIFEST), m)?;
        Ok(names)
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !self.finished && !self.restore_if_untouched() {
            let _ = self.close(false, false);
        }
    }
}

fn old_stamped(m: &Manifest) -> BTreeMap<String, Stamp> {
    // Files of an older manifest without stamps are listed with a stamp that matches nothing (so
    // they are never removed as unchanged).
    m.files.iter().map(|(f, st)| (f.clone(), st.unwrap_or(Stamp { bytes: u64::MAX, mtime_ns: 0 }))).collect()
}

fn manifest_json(files: &BTreeMap<String, Stamp>, complete: bool, in_progress: Option<u32>) -> String {
    let stamps: serde_json::Map<String, Value> = files.iter().map(|(f, st)| (f.clone(), st.json())).collect();
    let mut m = json!({
        "written_by": "dzlab",
        "version": env!("CARGO_PKG_VERSION"),
        "complete": complete,
        "files": files.keys().collect::<Vec<_>>(),
        "stamps": stamps,
    });
    if let Some(pid) = in_progress {
        m["in_progress"] = json!(pid);
    }
    serde_json::to_string_pretty(&m).unwrap_or_default() + "\n"
}

/// Removes the folders that removing `p` left empty, up to `root` (excluded).
fn remove_empty_parents(root: &Path, p: &Path) {
    let mut parent = p.parent();
    while let Some(d) = parent {
        if d == root || !d.starts_with(root) || std::fs::remove_dir(d).is_err() {
            break;
        }
        parent = d.parent();
    }
}

/// Writes `bytes` to `path` through a temporary file beside it, renamed when complete; the
/// temporary file is removed if the write fails (a full disk). Not recorded.
pub(crate) fn write_via_temp(path: &Path, tmp: &Path, bytes: &[u8]) -> Result<()> {
    if let Err(e) = std::fs::write(tmp, bytes) {
        let _ = std::fs::remove_file(tmp);
        return Err(e).with_context(|| format!("cannot write {}", path.display()));
    }
    std::fs::rename(tmp, path).with_context(|| {
        let _ = std::fs::remove_file(tmp);
        format!("cannot write {}", path.display())
    })
}
