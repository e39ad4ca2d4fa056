//! Run ids: well-formed, and exclusive while a run uses one.
//!
//! A run id names every service, node and socket of one run
//! (`odin-ftc/<run>/state`, `odin-ftc/<run>/controller`, `@odin-ftc/<run>/plant`).
//!
//! ## Form ([`validate`], no_std)
//! 1 to [`MAX_LEN`] characters from `A–Z a–z 0–9 . _ -`, starting with a
//! letter or a digit (so it is never read as an option and never hidden).
//! [`MAX_LEN`] is the tightest of the limits the id is embedded in:
//!
//! | name | limit | longest fixed part | room for the id |
//! |---|---:|---|---:|
//! | iceoryx2 node name (`MAX_NODE_NAME_LENGTH`) | 128 | `odin-ftc/` + `/controller` (20) | 108 |
//! | iceoryx2 service name (`MAX_SERVICE_NAME_LENGTH`) | 255 | `odin-ftc/` + `/command.ev` (20) | 235 |
//! | Linux abstract socket name (`sun_path` 108 − leading NUL) | 107 | `odin-ftc/` + `/controller` (20) | **87** |
//!
//! ## Exclusivity ([`RunLock`], feature `ipc`)
//! A run takes an exclusive `flock` on `<root>/runs/<id>.lock` in the
//! private root before it opens anything. A second run with the same id is
//! refused at once and touches nothing of the first. The kernel drops the
//! lock when its process dies, so a crash never leaves an id taken.

/// Longest run id (see the table in the module documentation).
pub const MAX_LEN: usize = 87;
/// The longest fixed part around the id in any name (`odin-ftc/` + `/controller`).
pub const FIXED_PART: usize = "odin-ftc/".len() + "/controller".len();

/// Why a run id is malformed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum RunIdError {
    /// The id is empty.
    Empty,
    /// Longer than [`MAX_LEN`] bytes; its length.
    TooLong(usize),
    /// A character outside `A–Z a–z 0–9 . _ -` at this character index.
    BadChar {
        /// Character index (0-based).
        index: usize,
        /// The character.
        ch: char,
    },
    /// The first character is not a letter or a digit.
    BadStart(char),
}

impl core::fmt::Display for RunIdError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunIdError::Empty => write!(f, "the run id is empty"),
            RunIdError::TooLong(n) => write!(f, "the run id is {n} bytes long; at most {MAX_LEN}"),
            RunIdError::BadChar { index, ch } => {
                write!(f, "character {} ({:?}) is not allowed; use A-Z a-z 0-9 . _ -", index + 1, ch)
            }
            RunIdError::BadStart(c) => write!(f, "the run id starts with {c:?}; it must start with a letter or a digit"),
        }
    }
}

/// Checks the form of a run id.
pub fn validate(id: &str) -> Result<(), RunIdError> {
    let Some(first) = id.chars().next() else { return Err(RunIdError::Empty) };
    for (index, ch) in id.chars().enumerate() {
        if !(ch.is_ascii_alphanumeric() || matches!(ch, '.' | '_' | '-')) {
            return Err(RunIdError::BadChar { index, ch });
        }
    }
    if !first.is_ascii_alphanumeric() {
        return Err(RunIdError::BadStart(first));
    }
    if id.len() > MAX_LEN {
        return Err(RunIdError::TooLong(id.len()));
    }
    Ok(())
}

#[cfg(feature = "ipc")]
pub use lock::{LockError, RunLock};

#[cfg(feature = "ipc")]
mod lock {
    use super::{validate, RunIdError};
    use crate::root::{Root, RootError};
    use std::fs::{self, File, OpenOptions, TryLockError};
    use std::io::{self, Read, Seek, Write};
    use std::os::unix::fs::{MetadataExt, OpenOptionsExt};
    use std::path::{Path, PathBuf};

    // The id and its fixed parts fit iceoryx2's names (checked when iceoryx2 is built in).
    const _: () = assert!(super::MAX_LEN + super::FIXED_PART <= iceoryx2::constants::MAX_NODE_NAME_LENGTH);
    const _: () = assert!(super::MAX_LEN + super::FIXED_PART <= iceoryx2::constants::MAX_SERVICE_NAME_LENGTH);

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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn good_ids() {
        for id in ["r1", "case1-run_7.b", "A", "0", &"x".repeat(MAX_LEN)] {
            assert_eq!(validate(id), Ok(()), "{id}");
        }
    }

    #[test]
    fn bad_ids_name_the_reason() {
        assert_eq!(validate(""), Err(RunIdError::Empty));
        assert_eq!(validate(&"x".repeat(MAX_LEN + 1)), Err(RunIdError::TooLong(MAX_LEN + 1)));
        assert_eq!(validate(&"x".repeat(300)), Err(RunIdError::TooLong(300)));
        assert_eq!(validate("a b"), Err(RunIdError::BadChar { index: 1, ch: ' ' }));
        assert_eq!(validate("ab\n"), Err(RunIdError::BadChar { index: 2, ch: '\n' }));
        assert_eq!(validate("a/b"), Err(RunIdError::BadChar { index: 1, ch: '/' }));
        assert_eq!(validate("rün"), Err(RunIdError::BadChar { index: 1, ch: 'ü' }));
        assert_eq!(validate("-x"), Err(RunIdError::BadStart('-')));
        assert_eq!(validate(".x"), Err(RunIdError::BadStart('.')));
        extern crate std;
        use std::string::ToString;
        assert!(RunIdError::TooLong(300).to_string().contains("at most 87"));
        assert!(RunIdError::BadChar { index: 1, ch: ' ' }.to_string().contains("character 2"));
    }

    #[test]
    fn limit_is_the_abstract_socket_name() {
        // sun_path is 108 bytes; an abstract name starts with a NUL.
        assert_eq!(MAX_LEN, 108 - 1 - FIXED_PART);
    }

    #[cfg(feature = "ipc")]
    #[test]
    fn limit_fits_iceoryx2s_names() {
        let longest = "x".repeat(MAX_LEN);
        let node: Result<iceoryx2::prelude::NodeName, _> = std::format!("odin-ftc/{longest}/controller").as_str().try_into();
        assert!(node.is_ok());
        let svc: Result<iceoryx2::prelude::ServiceName, _> = std::format!("odin-ftc/{longest}/command.ev").as_str().try_into();
        assert!(svc.is_ok());
    }

    #[cfg(feature = "ipc")]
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
