//! Reading input files: the one function through which springbench reads every file a
//! user gives it (scene and sweep TOML, OBJ meshes, the CSV tables of `chart` and
//! `report`, a sweep's `sweep-cells.jsonl`), from the command line and from Python.
//!
//! Why one function: a parser must never see an unbounded input. A 212 MB TOML used to
//! abort inside the parser and `/dev/zero` given as a CSV never ended; a FIFO without a
//! writer blocked `open` for ever. Here the file's kind and size are checked before a
//! byte is read, and the read itself stops at the limit (a file that grows while it is
//! read is refused too).

use std::io::Read;
use std::path::Path;

use crate::error::Error;

/// The largest input file springbench reads: 64 MiB. Far above any scene, mesh or table
/// it can simulate within its memory limits (a 64 MiB OBJ holds about two million
/// vertices; a sweep table of 64 MiB, some 60 000 rows), far below what would exhaust
/// memory while parsing.
pub const MAX_INPUT_BYTES: u64 = 64 * 1024 * 1024;

fn refuse(what: &str, path: &Path, reason: impl Into<String>) -> Error {
    Error::Input { what: what.to_string(), path: path.display().to_string(), reason: reason.into() }
}

/// What a non-regular file is, for the message.
fn kind_name(t: std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_fifo() {
            return "a FIFO (named pipe)";
        }
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() { "a folder" } else { "not a regular file" }
}

/// Reads the regular file at `path` whole, refusing (with [`Error::Input`], naming `what`
/// — e.g. `"scene file"` —, the path and the reason) a missing or unreadable file, a
/// folder, FIFO, socket or device (checked before opening, so a FIFO without a writer
/// does not block), and a file larger than `limit` bytes (checked before reading, and
/// again while reading).
pub fn read_bytes_limited(path: &Path, what: &str, limit: u64) -> Result<Vec<u8>, Error> {
    let meta = std::fs::metadata(path).map_err(|e| refuse(what, path, format!("cannot read it: {e}")))?;
    if !meta.is_file() {
        return Err(refuse(what, path, format!("is {}, not a regular file", kind_name(meta.file_type()))));
    }
    let too_large = |size: u64| {
        refuse(
            what,
            path,
            format!(
                "{size} bytes ({:.1} MiB), above the limit of {limit} bytes ({:.0} MiB) for input files",
                size as f64 / 1048576.0,
                limit as f64 / 1048576.0
            ),
        )
    };
    if meta.len() > limit {
        return Err(too_large(meta.len()));
    }
    let mut options = std::fs::OpenOptions::new();
    options.read(true);
    // Non-blocking open: had the file been replaced by a FIFO since the check above,
    // opening it does not wait for a writer (the check below then refuses it).
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NONBLOCK);
    }
    let file = options.open(path).map_err(|e| refuse(what, path, format!("cannot read it: {e}")))?;
    let meta = file.metadata().map_err(|e| refuse(what, path, format!("cannot read it: {e}")))?;
    if !meta.is_file() {
        return Err(refuse(what, path, format!("is {}, not a regular file", kind_name(meta.file_type()))));
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(|e| refuse(what, path, format!("cannot read it: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(too_large(bytes.len() as u64));
    }
    Ok(bytes)
}

/// [`read_bytes_limited`] at [`MAX_INPUT_BYTES`], as UTF-8 text (refused, with the byte
/// offset, if it is not).
pub fn read_text(path: &Path, what: &str) -> Result<String, Error> {
    let bytes = read_bytes_limited(path, what, MAX_INPUT_BYTES)?;
    String::from_utf8(bytes).map_err(|e| {
        refuse(what, path, format!("is not UTF-8 text (invalid byte at offset {})", e.utf8_error().valid_up_to()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("springbench-input-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn a_file_over_the_limit_is_refused_with_its_size_and_the_limit() {
        let dir = temp("size");
        let path = dir.join("big.toml");
        std::fs::write(&path, vec![b'#'; 101]).unwrap();
        let e = read_bytes_limited(&path, "scene file", 100).unwrap_err().to_string();
        assert!(e.contains("big.toml") && e.contains("101 bytes") && e.contains("limit of 100 bytes"), "{e}");
        assert_eq!(read_bytes_limited(&path, "scene file", 101).unwrap().len(), 101);
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn folders_devices_and_binary_are_refused() {
        let dir = temp("kinds");
        let e = read_text(&dir, "scene file").unwrap_err().to_string();
        assert!(e.contains("is a folder"), "{e}");
        #[cfg(unix)]
        {
            let e = read_text(Path::new("/dev/zero"), "sweep table").unwrap_err().to_string();
            assert!(e.contains("/dev/zero") && e.contains("character device"), "{e}");
        }
        let bin = dir.join("x.csv");
        std::fs::write(&bin, [b'a', 0xff, b'b']).unwrap();
        let e = read_text(&bin, "sweep table").unwrap_err().to_string();
        assert!(e.contains("not UTF-8") && e.contains("offset 1"), "{e}");
        std::fs::remove_dir_all(dir).unwrap();
    }
}
