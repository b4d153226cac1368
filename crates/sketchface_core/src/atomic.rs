//! Atomic file output: write to a temporary file beside the target, then
//! rename, so that a failed or interrupted write never leaves a half-written
//! file (and an earlier good output stays in place). A new file gets the
//! permissions a plain one would (0666 less the umask); a replaced one keeps
//! its own.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

/// Writes `path` atomically: `write` fills a temporary file in the same
/// folder, which is renamed over `path` only when `write` succeeded.
///
/// # Errors
/// [`Error::Io`] if the folder cannot be written, or whatever `write` returns.
pub fn write_atomic(path: &Path, write: impl FnOnce(&mut dyn Write) -> Result<()>) -> Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let mut builder = tempfile::Builder::new();
    builder.prefix(".sketchface-").suffix(".tmp");
    // As a plain new file would be: 0666 less the umask (0644 under 022),
    // not the temporary file's private 0600.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir).map_err(|e| Error::io(dir, "cannot create a temporary file in this folder", e))?;
    {
        let mut buf = std::io::BufWriter::new(tmp.as_file_mut());
        write(&mut buf)?;
        buf.flush().map_err(|e| Error::io(path, "cannot write", e))?;
    }
    // A file replaced keeps its permissions.
    if let Ok(meta) = std::fs::metadata(path) {
        tmp.as_file().set_permissions(meta.permissions()).map_err(|e| Error::io(path, "cannot keep the permissions of", e))?;
    }
    tmp.as_file().sync_all().map_err(|e| Error::io(path, "cannot write", e))?;
    tmp.persist(path).map_err(|e| Error::io(path, "cannot replace", e.error))?;
    Ok(())
}

/// Writes bytes to `path` atomically.
///
/// # Errors
/// [`Error::Io`] if the file cannot be written.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic(path, |w| w.write_all(bytes).map_err(|e| Error::io(path, "cannot write", e)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_keeps_the_old_file_and_leaves_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        write_bytes_atomic(&path, b"good").unwrap();
        let err = write_atomic(&path, |w| {
            w.write_all(b"half").unwrap();
            Err(Error::Cancelled)
        });
        assert!(matches!(err, Err(Error::Cancelled)));
        assert_eq!(std::fs::read(&path).unwrap(), b"good");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names.len(), 1, "temporary file left behind: {names:?}");
    }

    #[cfg(unix)]
    #[test]
    fn new_files_follow_the_umask_and_replaced_ones_keep_their_permissions() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        // What the umask makes of a plain new file (0644 under 022).
        let plain = dir.path().join("plain.txt");
        std::fs::write(&plain, b"x").unwrap();
        let path = dir.path().join("out.txt");
        write_bytes_atomic(&path, b"new").unwrap();
        assert_eq!(mode(&path), mode(&plain));
        if mode(&plain) != 0o600 {
            assert_ne!(mode(&path), 0o600, "a temporary file's private mode leaked");
        }
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o640)).unwrap();
        write_bytes_atomic(&path, b"again").unwrap();
        assert_eq!(mode(&path), 0o640);
        assert_eq!(std::fs::read(&path).unwrap(), b"again");
    }
}
