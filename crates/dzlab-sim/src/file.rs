//! Reading the text files a user names (scenario files, the files they refer to, logs): whole,
//! UTF-8, and bounded, so that a path to an endless source (`/dev/zero`, a FIFO that never closes
//! its end of input with data flowing) stops with an error instead of reading forever.

use std::io::Read;
use std::path::Path;

/// Largest input text file read \[bytes\]: 256 MiB (a recorded reference of 10⁶ samples of 7
/// joints as CSV is about 100 MB; a scenario is a few kB).
pub const MAX_INPUT_BYTES: u64 = 256 << 20;

/// The whole text of `path`, at most [`MAX_INPUT_BYTES`]; the error says what is wrong (the
/// caller adds the file's name).
pub fn read_text(path: &Path) -> std::io::Result<String> {
    read_text_limited(path, MAX_INPUT_BYTES)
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
