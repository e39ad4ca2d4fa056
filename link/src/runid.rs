//! Run ids: their form is `shared::runid` (no_std, re-exported here); the
//! exclusive claim of an id by `flock` on a file in the private root is
//! [`RunLock`].

use crate::root::{Root, RootError};
pub use shared::runid::{validate, RunIdError, FIXED_PART, MAX_LEN};
use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{self, Read, Seek, Write};
use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};

// The id and its fixed parts fit iceoryx2's names (checked when iceoryx2 is built in).
const _: () = assert!(MAX_LEN + FIXED_PART <= iceoryx2::constants::MAX_NODE_NAME_LENGTH);
const _: () = assert!(MAX_LEN + FIXED_PART <= iceoryx2::constants::MAX_SERVICE_NAME_LENGTH);

/// Why a run lock was not taken.
#[derive(Debug)]
#[non_exhaustive]
pub enum LockError {
    /// The id is malformed.
    Invalid(RunIdError),
    /// Another live process holds the id.
    InUse {
        /// The run id.
        id: String,
        /// The pid recorded by the holder, when readable.
        holder: Option<u32>,
        /// The lock file.
        path: PathBuf,
    },
    /// The private root was refused.
    Root(RootError),
    /// A system call failed.
    Io {
        /// The lock file.
        path: PathBuf,
        /// The error.
        source: io::Error,
    },
}

impl core::fmt::Display for LockError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LockError::Invalid(e) => write!(f, "--run-id: {e}"),
            LockError::InUse { id, holder: Some(p), path } => {
                write!(f, "run id `{id}` is in use by another run (pid {p}, lock {}); pick another --run-id", path.display())
            }
            LockError::InUse { id, holder: None, path } => {
                write!(f, "run id `{id}` is in use by another run (lock {}); pick another --run-id", path.display())
            }
            LockError::Root(e) => write!(f, "private root: {e}"),
            LockError::Io { path, source } => write!(f, "{}: {source}", path.display()),
        }
    }
}

impl std::error::Error for LockError {}

/// An exclusive claim on a run id, held until dropped (or the process dies).
#[derive(Debug)]
pub struct RunLock {
    file: File,
    path: PathBuf,
    id: String,
}

fn holder_of(path: &Path) -> Option<u32> {
    let mut s = String::new();
    File::open(path).ok()?.read_to_string(&mut s).ok()?;
    s.trim().parse().ok()
}

/// Whether no running process claims run `id` (no lock file, or its
/// holder's pid is gone): what is left of it (a killed run's key file) may
/// be removed. Takes no lock, so it never disturbs a claimant.
pub fn is_free(root: &Root, id: &str) -> bool {
    if validate(id).is_err() {
        return false;
    }
    let Ok(dir) = root.subdir("runs") else { return false };
    let path = dir.join(format!("{id}.lock"));
    match fs::symlink_metadata(&path) {
        Err(e) if e.kind() == io::ErrorKind::NotFound => true,
        Err(_) => false,
        Ok(_) => match holder_of(&path) {
            Some(pid) => !std::path::Path::new(&format!("/proc/{pid}")).exists(),
            // Being written by a claimant right now.
            None => false,
        },
    }
}

impl RunLock {
    /// Claims `id` under `root` (`<root>/runs/<id>.lock`).
    pub fn acquire(root: &Root, id: &str) -> Result<Self, LockError> {
        validate(id).map_err(LockError::Invalid)?;
        let dir = root.subdir("runs").map_err(LockError::Root)?;
        let path = dir.join(format!("{id}.lock"));
        let io = |source| LockError::Io { path: path.clone(), source };
        // The holder removes its file when it ends; a claimant that locked
        // a file just unlinked retries on the new one (inode check).
        for _ in 0..100 {
            let file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .mode(0o600)
                .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
                .open(&path)
                .map_err(io)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => return Err(LockError::InUse { id: id.to_string(), holder: holder_of(&path), path }),
                Err(TryLockError::Error(e)) => return Err(io(e)),
            }
            let ours = file.metadata().map_err(io)?;
            match fs::symlink_metadata(&path) {
                Ok(m) if m.ino() == ours.ino() && m.dev() == ours.dev() => {}
                _ => continue, // unlinked or replaced meanwhile
            }
            let mut file = file;
            file.set_len(0).map_err(io)?;
            file.rewind().map_err(io)?;
            writeln!(file, "{}", std::process::id()).map_err(io)?;
            return Ok(Self { file, path, id: id.to_string() });
        }
        Err(io(io::Error::other("the lock file kept changing")))
    }

    /// The run id.
    pub fn id(&self) -> &str {
        &self.id
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Unlink while still holding the lock (see the inode check above).
        let _ = fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_fits_iceoryx2s_names() {
        let longest = "x".repeat(MAX_LEN);
        let node: Result<iceoryx2::prelude::NodeName, _> = std::format!("odin-ftc/{longest}/controller").as_str().try_into();
        assert!(node.is_ok());
        let svc: Result<iceoryx2::prelude::ServiceName, _> = std::format!("odin-ftc/{longest}/command.ev").as_str().try_into();
        assert!(svc.is_ok());
    }

    #[test]
    fn second_claim_is_refused_until_the_first_ends() {
        use crate::root::Root;
        let d = std::env::temp_dir().join(std::format!("odin-runid-{}-{}", std::process::id(), crate::rt::now_ns()));
        std::fs::create_dir_all(&d).unwrap();
        let root = Root::open(&d.join("root")).unwrap();
        let a = RunLock::acquire(&root, "case1").unwrap();
        let held = std::fs::read_to_string(a.path()).unwrap();
        assert_eq!(held.trim(), std::process::id().to_string());
        match RunLock::acquire(&root, "case1") {
            Err(LockError::InUse { id, holder, .. }) => {
                assert_eq!(id, "case1");
                assert_eq!(holder, Some(std::process::id()));
            }
            other => panic!("{other:?}"),
        }
        // The refused claim did not disturb the holder's file.
        assert_eq!(std::fs::read_to_string(a.path()).unwrap(), held);
        let b = RunLock::acquire(&root, "case2").unwrap();
        drop(a);
        let a2 = RunLock::acquire(&root, "case1").unwrap();
        assert!(matches!(RunLock::acquire(&root, "bad id"), Err(LockError::Invalid(RunIdError::BadChar { index: 3, .. }))));
        drop((a2, b));
        std::fs::remove_dir_all(&d).unwrap();
    }
}
