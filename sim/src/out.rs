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
//! A run killed outright (SIGKILL) cannot remove its temporary file; the
//! next write of the same destination does ([`clean_stale`]).

use std::fs::{File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

fn temp_path(dest: &Path, attempt: u32) -> PathBuf {
    let name = dest.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "out".into());
    let tmp = format!(".{name}.{}.{attempt}.partial", std::process::id());
    dest.with_file_name(tmp)
}

/// The pid in a temporary file name of `dest` (`.<name>.<pid>.<n>.partial`), if it is one.
fn temp_pid(dest_name: &str, entry: &str) -> Option<u32> {
    let rest = entry.strip_prefix('.')?.strip_prefix(dest_name)?.strip_prefix('.')?.strip_suffix(".partial")?;
    let (pid, n) = rest.split_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    (digits(pid) && digits(n)).then(|| pid.parse().ok()).flatten()
}

/// Issue 20: removes the temporary files of `dest` that a killed run left
/// (SIGKILL gives a run no chance to remove its own). Only names of this
/// module's form for this destination, only regular files of this user
/// (never a symlink: `lstat`, and `unlink` removes a name, never follows
/// it), and only when their writer is no longer running (`/proc/<pid>`).
/// Returns how many were removed.
pub fn clean_stale(dest: &Path) -> usize {
    use std::os::unix::fs::MetadataExt;
    let (Some(dir), Some(name)) = (dest.parent(), dest.file_name().and_then(|n| n.to_str())) else { return 0 };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    // Without /proc no writer can be told alive: leave every file alone.
    if !Path::new("/proc/self").exists() {
        return 0;
    }
    let me = std::fs::metadata("/proc/self").map(|m| m.uid()).ok();
    let Ok(entries) = std::fs::read_dir(dir) else { return 0 };
    let mut removed = 0;
    for e in entries.flatten() {
        let entry = e.file_name();
        let Some(pid) = entry.to_str().and_then(|n| temp_pid(name, n)) else { continue };
        if pid == std::process::id() || Path::new("/proc").join(pid.to_string()).exists() {
            continue;
        }
        let path = dir.join(&entry);
        let stale = std::fs::symlink_metadata(&path).is_ok_and(|m| m.file_type().is_file() && Some(m.uid()) == me);
        if stale && std::fs::remove_file(&path).is_ok() {
            removed += 1;
        }
    }
    removed
}

fn create_new(dest: &Path) -> io::Result<(File, PathBuf)> {
    clean_stale(dest);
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
    fn only_this_modules_names_of_dead_writers_are_cleaned() {
        assert_eq!(temp_pid("trajectory.csv", ".trajectory.csv.123.0.partial"), Some(123));
        for other in [
            "trajectory.csv.123.0.partial",
            ".trajectory.csv.12a.0.partial",
            ".trajectory.csv.123.partial",
            ".metrics.json.123.0.partial",
            ".trajectory.csv.123.0.partial~",
        ] {
            assert_eq!(temp_pid("trajectory.csv", other), None, "{other}");
        }
        let d = dir("stale");
        let dest = d.join("trajectory.csv");
        // pid_max is at most 2^22: this pid runs nowhere.
        let dead = d.join(".trajectory.csv.4194305.0.partial");
        std::fs::write(&dead, b"t,eta0\n0,").unwrap();
        let mine = temp_path(&dest, 7);
        std::fs::write(&mine, b"live").unwrap();
        let victim = d.join("victim");
        std::fs::write(&victim, b"precious").unwrap();
        let link = d.join(".trajectory.csv.4194306.0.partial");
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        let foreign = d.join("notes.4194305.0.partial");
        std::fs::write(&foreign, b"x").unwrap();
        assert_eq!(clean_stale(&dest), 1);
        assert!(!dead.exists());
        assert!(mine.exists(), "a live writer's file (this process) is left alone");
        assert!(std::fs::symlink_metadata(&link).is_ok() && std::fs::read(&victim).unwrap() == b"precious", "a symlink is neither followed nor removed");
        assert!(foreign.exists());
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
