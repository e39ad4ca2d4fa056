//! Output files that are whole or absent, and never written through a
//! planted symlink.
//!
//! Every output (`trajectory.csv`, `metrics.json`, figures, reports) is
//! written to a new temporary file beside its destination — created with
//! `O_CREAT | O_EXCL | O_NOFOLLOW`, so a name planted in the directory is
//! never followed or reused — then synced and renamed into place. `rename`
//! replaces a symlink at the destination instead of writing through it. A
//! write that fails (a full disk) removes the temporary file and leaves the
//! destination as it was: no file cut mid-row, no empty `metrics.json`.

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

fn temp_path(dest: &Path, attempt: u32) -> PathBuf {
    let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let tmp = format!(".{name}.{}.{attempt}.partial", std::process::id());
    dest.with_file_name(tmp)
}

fn create_new(dest: &Path) -> io::Result<(File, PathBuf)> {
    let mut attempt = 0;
    loop {
        let tmp = temp_path(dest, attempt);
        match OpenOptions::new().write(true).create_new(true).mode(0o644).custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC).open(&tmp) {
            Ok(f) => return Ok((f, tmp)),
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && attempt < 100 => attempt += 1,
            Err(e) => return Err(e),
        }
    }
}

/// Writes `bytes` to `dest` atomically (temporary file, fsync, rename).
pub fn write_atomic(dest: &Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(dest)?;
    f.write_all(bytes)?;
    f.commit()
}

/// A file being written that appears at its destination only when
/// [`AtomicFile::commit`] succeeds; dropped uncommitted, it leaves nothing.
pub struct AtomicFile {
    w: Option<BufWriter<File>>,
    tmp: PathBuf,
    dest: PathBuf,
}

impl AtomicFile {
    /// Starts writing `dest` (through a new temporary file beside it).
    pub fn create(dest: &Path) -> io::Result<Self> {
        let (f, tmp) = create_new(dest)?;
        Ok(Self { w: Some(BufWriter::with_capacity(1 << 16, f)), tmp, dest: dest.to_path_buf() })
    }

    /// The destination.
    pub fn dest(&self) -> &Path {
        &self.dest
    }

    /// Flushes, syncs and renames the file into place.
    pub fn commit(mut self) -> io::Result<()> {
        let w = self.w.take().expect("not yet committed");
        let r = (|| {
            let f = w.into_inner().map_err(|e| e.into_error())?;
            f.sync_all()?;
            std::fs::rename(&self.tmp, &self.dest)
        })();
        if r.is_err() {
            let _ = std::fs::remove_file(&self.tmp);
        }
        r
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.w.as_mut().expect("not yet committed").write(buf)
    }
    fn flush(&mut self) -> io::Result<()> {
        self.w.as_mut().expect("not yet committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.w.take().is_some() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("odin-out-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn planted_symlink_is_replaced_not_followed() {
        let d = dir("symlink");
        let victim = d.join("victim");
        std::fs::write(&victim, b"precious").unwrap();
        let dest = d.join("metrics.json");
        std::os::unix::fs::symlink(&victim, &dest).unwrap();
        write_atomic(&dest, b"{}\n").unwrap();
        assert_eq!(std::fs::read(&victim).unwrap(), b"precious");
        assert!(!std::fs::symlink_metadata(&dest).unwrap().file_type().is_symlink());
        assert_eq!(std::fs::read(&dest).unwrap(), b"{}\n");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn uncommitted_leaves_nothing() {
        let d = dir("drop");
        let dest = d.join("trajectory.csv");
        {
            let mut f = AtomicFile::create(&dest).unwrap();
            f.write_all(b"t,eta0\n0,1").unwrap();
        }
        assert!(!dest.exists());
        assert_eq!(std::fs::read_dir(&d).unwrap().count(), 0, "temporary file left behind");
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(target_os = "linux")]
    #[test]
    fn full_disk_leaves_destination_untouched() {
        // /dev/full fails every write with ENOSPC; a directory cannot be
        // made full here, so check the error path on the writer itself.
        let d = dir("full");
        let dest = d.join("metrics.json");
        std::fs::write(&dest, b"old").unwrap();
        let mut f = AtomicFile::create(&dest).unwrap();
        let full = OpenOptions::new().write(true).open("/dev/full").unwrap();
        f.w = Some(BufWriter::with_capacity(1 << 16, full));
        f.write_all(&[b'x'; 100]).unwrap();
        assert!(f.commit().is_err());
        assert_eq!(std::fs::read(&dest).unwrap(), b"old");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
