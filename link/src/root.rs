//! The project's private root directory, per user (feature `ipc`, host only).
//!
//! Everything a run keeps on the file system — iceoryx2's management files,
//! the run-id locks, the per-run key files — lives under one directory that
//! only its user can enter:
//!
//! | where | when |
//! |---|---|
//! | `$ODIN_FTC_ROOT` | set (tests, a deployment that wants another place) |
//! | `$XDG_RUNTIME_DIR/odin-ftc` | `XDG_RUNTIME_DIR` set to an absolute path (a login session: a per-user tmpfs) |
//! | `/tmp/odin-ftc-<uid>` | otherwise |
//!
//! The directory is created with mode 0700 and then checked with `lstat`
//! (never following a symlink): it is **refused** when it is a symlink, not a
//! directory, owned by another user, or accessible to group or others. In a
//! sticky `/tmp` another user can pre-create the name but cannot remove or
//! rename a directory we own, so a directory that passed the check stays ours
//! for the whole run.
//!
//! iceoryx2's shared-memory segments cannot be placed under the root (POSIX
//! shared memory lives in `/dev/shm`), so their names carry a per-user prefix
//! ([`iox_prefix`]), and [`secure_shm`] refuses segments of that prefix
//! owned by someone else and takes group/world access away from ours
//! (iceoryx2 0.10 creates its global management segment 0666).

use std::fmt;
use std::fs;
use std::io;
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// Name of the directory under `$XDG_RUNTIME_DIR`.
pub const XDG_LEAF: &str = "odin-ftc";
/// Environment variable that overrides the root.
pub const ENV_ROOT: &str = "ODIN_FTC_ROOT";
/// Where POSIX shared memory lives on Linux.
pub const SHM_DIR: &str = "/dev/shm";

/// Why the private root (or a file in it) was refused.
#[derive(Debug)]
#[non_exhaustive]
pub enum RootError {
    /// The path is a symbolic link (it is never followed).
    Symlink(PathBuf),
    /// The path exists and is not a directory.
    NotDirectory(PathBuf),
    /// The path is owned by another user.
    ForeignOwner {
        /// The path.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This process's user.
        me: u32,
    },
    /// A `/dev/shm` file that iceoryx2 opens by its name (its global
    /// management segment) is owned by another user.
    ForeignSegment {
        /// The path.
        path: PathBuf,
        /// Its owner.
        owner: u32,
        /// This process's user.
        me: u32,
    },
    /// Group or others have access to it.
    Accessible {
        /// The path.
        path: PathBuf,
        /// Its permission bits.
        mode: u32,
    },
    /// A system call failed.
    Io {
        /// The path.
        path: PathBuf,
        /// What was being done.
        op: &'static str,
        /// The error.
        source: io::Error,
    },
}

impl fmt::Display for RootError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RootError::Symlink(p) => write!(f, "{}: is a symbolic link; refusing to use it (remove it, or set {ENV_ROOT})", p.display()),
            RootError::NotDirectory(p) => write!(f, "{}: exists and is not a directory; refusing to use it", p.display()),
            RootError::ForeignOwner { path, owner, me } => {
                write!(
                    f,
                    "{}: owned by uid {owner}, not by this user (uid {me}); refusing to use it (set {ENV_ROOT} to a directory of your own)",
                    path.display()
                )
            }
            RootError::ForeignSegment { path, owner, me } => write!(
                f,
                "{}: owned by uid {owner}, not by this user (uid {me}), and iceoryx2 would open it (its global management segment); refusing to use it. \
                 Set {ENV_ROOT} to a directory of your own for the plant and the controller alike: the iceoryx2 names in /dev/shm then carry that root's tag and this file is not used",
                path.display()
            ),
            RootError::Accessible { path, mode } => {
                let fix = if mode & 0o170000 == 0o040000 { "chmod 700" } else { "chmod 600" };
                write!(f, "{}: mode {:04o} gives group/others access; refusing to use it ({fix} it, or remove it)", path.display(), mode & 0o7777)
            }
            RootError::Io { path, op, source } => write!(f, "{}: {op}: {source}", path.display()),
        }
    }
}

impl std::error::Error for RootError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            RootError::Io { source, .. } => Some(source),
            _ => None,
        }
    }
}

fn io_err<'a>(path: &'a Path, op: &'static str) -> impl FnOnce(io::Error) -> RootError + 'a {
    move |source| RootError::Io { path: path.to_path_buf(), op, source }
}

/// This process's real user id.
pub fn uid() -> u32 {
    #[allow(unsafe_code)]
    // SAFETY: getuid has no preconditions and cannot fail.
    unsafe {
        libc::getuid()
    }
}

/// The root this process would use, from the environment (not yet checked).
pub fn default_path() -> PathBuf {
    if let Some(p) = std::env::var_os(ENV_ROOT).filter(|p| !p.is_empty()) {
        return PathBuf::from(p);
    }
    if let Some(x) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from).filter(|p| p.is_absolute()) {
        return x.join(XDG_LEAF);
    }
    PathBuf::from(format!("/tmp/odin-ftc-{}", uid()))
}

/// Checks an existing path (by `lstat`) is a directory of this user with no
/// group/other access.
pub fn check_private_dir(path: &Path) -> Result<(), RootError> {
    let m = fs::symlink_metadata(path).map_err(io_err(path, "lstat"))?;
    let ft = m.file_type();
    if ft.is_symlink() {
        return Err(RootError::Symlink(path.to_path_buf()));
    }
    if !ft.is_dir() {
        return Err(RootError::NotDirectory(path.to_path_buf()));
    }
    let me = uid();
    if m.uid() != me {
        return Err(RootError::ForeignOwner { path: path.to_path_buf(), owner: m.uid(), me });
    }
    if m.mode() & 0o077 != 0 {
        return Err(RootError::Accessible { path: path.to_path_buf(), mode: m.mode() });
    }
    Ok(())
}

/// Creates `path` with mode 0700 if it is absent (its parent must exist),
/// then checks it ([`check_private_dir`]).
pub fn ensure_private_dir(path: &Path) -> Result<(), RootError> {
    match fs::DirBuilder::new().mode(0o700).create(path) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(io_err(path, "creating the directory")(e)),
    }
    check_private_dir(path)
}

/// The checked private root of this user.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Root {
    path: PathBuf,
}

impl Root {
    /// Opens (creating if needed) the root at [`default_path`].
    pub fn open_default() -> Result<Self, RootError> {
        Self::open(&default_path())
    }

    /// Opens (creating if needed) a private root at `path`.
    pub fn open(path: &Path) -> Result<Self, RootError> {
        ensure_private_dir(path)?;
        Ok(Self { path: path.to_path_buf() })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// A private sub-directory (created 0700, checked like the root).
    pub fn subdir(&self, name: &str) -> Result<PathBuf, RootError> {
        let p = self.path.join(name);
        ensure_private_dir(&p)?;
        Ok(p)
    }

    /// The directory iceoryx2 uses as its root (management files, sockets).
    pub fn iceoryx2(&self) -> Result<PathBuf, RootError> {
        self.subdir("iceoryx2")
    }
}

/// iceoryx2's resource prefix for this user: `odinftc_<uid>_` (the
/// `/dev/shm` names of two users never collide).
///
/// A root chosen in the environment (`ODIN_FTC_ROOT`, `ODIN_FTC_IOX_ROOT`)
/// adds a tag of it: `odinftc_<uid>_<tag>_`, 8 hex digits of a hash of the
/// iceoryx2 root path. So another root is another set of `/dev/shm` names
/// too, which is what the advice of [`RootError::ForeignSegment`] relies on
/// (plant and controller inherit the same environment; an external
/// controller needs the same root anyway).
pub fn iox_prefix() -> String {
    let base = format!("odinftc_{}_", uid());
    match root_tag() {
        Some(t) => format!("{base}{t}_"),
        None => base,
    }
}

/// The iceoryx2 root the environment chooses, if it chooses one: the
/// `ODIN_FTC_IOX_ROOT` path, else `<ODIN_FTC_ROOT>/iceoryx2`.
fn root_tag() -> Option<String> {
    use std::os::unix::ffi::OsStrExt;
    let iox = std::env::var_os("ODIN_FTC_IOX_ROOT").filter(|p| !p.is_empty());
    let root = std::env::var_os(ENV_ROOT).filter(|p| !p.is_empty());
    let path = match (iox, root) {
        (Some(p), _) => PathBuf::from(p),
        (None, Some(r)) => PathBuf::from(r).join("iceoryx2"),
        (None, None) => return None,
    };
    let b = path.as_os_str().as_bytes();
    let b = b.strip_suffix(b"/").unwrap_or(b);
    // FNV-1a, 32 bits: a name tag, not a secret.
    let h = b.iter().fold(0x811c_9dc5u32, |h, &c| (h ^ c as u32).wrapping_mul(0x0100_0193));
    Some(format!("{h:08x}"))
}

/// What [`secure_shm`] found in `/dev/shm`.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct ShmReport {
    /// Segments with the prefix that are ours.
    pub segments: usize,
    /// Of those, how many had group/other access taken away.
    pub tightened: usize,
    /// Files with the prefix owned by another user that iceoryx2 never
    /// opens (ignored: see [`iceoryx2_opens_by_name`]).
    pub ignored: usize,
}

/// Checks the shared-memory segments whose names start with `prefix` in
/// `dir` (normally [`SHM_DIR`]). Ours lose group/other access (iceoryx2
/// creates its global management segment 0666). One owned by another user
/// is refused only where iceoryx2 would open it by its name whatever the run
/// (the global management segment, [`iceoryx2_opens_by_name`]): it could
/// have been planted to corrupt our runs. Any other file of another user
/// under the prefix is ignored and counted: iceoryx2 never opens it (in a
/// sticky `/dev/shm` we could not remove it either, so refusing it would let
/// any local user stop our runs with one `touch`).
pub fn secure_shm(dir: &Path, prefix: &str) -> Result<ShmReport, RootError> {
    let me = uid();
    let mut rep = ShmReport::default();
    let rd = match fs::read_dir(dir) {
        Ok(r) => r,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(rep),
        Err(e) => return Err(io_err(dir, "listing")(e)),
    };
    for ent in rd {
        let ent = ent.map_err(io_err(dir, "listing"))?;
        if !ent.file_name().to_string_lossy().starts_with(prefix) {
            continue;
        }
        let p = ent.path();
        let m = match fs::symlink_metadata(&p) {
            Ok(m) => m,
            Err(e) if e.kind() == io::ErrorKind::NotFound => continue, // removed meanwhile
            Err(e) => return Err(io_err(&p, "lstat")(e)),
        };
        if m.file_type().is_symlink() {
            return Err(RootError::Symlink(p));
        }
        if m.uid() != me {
            if iceoryx2_opens_by_name(&ent.file_name().to_string_lossy(), prefix) {
                return Err(RootError::ForeignSegment { path: p, owner: m.uid(), me });
            }
            rep.ignored += 1;
            continue;
        }
        rep.segments += 1;
        if m.mode() & 0o077 != 0 && m.file_type().is_file() {
            // Opened without following links; fchmod on what we opened.
            let f = match fs::OpenOptions::new().read(true).custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC).open(&p) {
                Ok(f) => f,
                Err(e) if e.kind() == io::ErrorKind::NotFound => continue,
                Err(e) => return Err(io_err(&p, "opening to restrict its mode")(e)),
            };
            f.set_permissions(fs::Permissions::from_mode(m.mode() & 0o700)).map_err(io_err(&p, "chmod"))?;
            rep.tightened += 1;
        }
    }
    Ok(rep)
}

/// Whether `name` (a file in `/dev/shm`) is one iceoryx2 would open under
/// `prefix` whatever the run: its global management segment,
/// `<prefix><hash>_node.<version>.global_mgmt` (one per user and iceoryx2
/// version, opened by every node). Every other name of the prefix is
/// either made by the port that uses it (random port ids: created
/// exclusively, never opened when someone else made it) or found through a
/// static configuration in the private root, which only this user can
/// write: another user's file there is never used, so it is ignored.
pub fn iceoryx2_opens_by_name(name: &str, prefix: &str) -> bool {
    let Some(rest) = name.strip_prefix(prefix) else { return false };
    match rest.split_once("_node.") {
        Some((hash, tail)) => !hash.is_empty() && !hash.contains('_') && tail.ends_with(".global_mgmt"),
        None => false,
    }
}

/// `/dev/shm` has too little room for what a run needs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ShmFull {
    /// The directory (normally [`SHM_DIR`]).
    pub dir: PathBuf,
    /// Bytes this step needs.
    pub need: u64,
    /// Bytes free there.
    pub free: u64,
    /// What needed them.
    pub what: String,
}

impl fmt::Display for ShmFull {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}: no room for {}: {} bytes needed, {} bytes free (a full {} would end the run with SIGBUS; free space there or make it larger)",
            self.dir.display(),
            self.what,
            self.need,
            self.free,
            self.dir.display()
        )
    }
}

/// Bytes free to this process on the file system of `dir` (`statvfs`:
/// available blocks × fragment size).
#[allow(unsafe_code)]
pub fn free_bytes(dir: &Path) -> io::Result<u64> {
    use std::os::unix::ffi::OsStrExt;
    let c = std::ffi::CString::new(dir.as_os_str().as_bytes()).map_err(|_| io::Error::from(io::ErrorKind::InvalidInput))?;
    // SAFETY: statvfs is plain old data; zero is a valid value.
    let mut s: libc::statvfs = unsafe { core::mem::zeroed() };
    // SAFETY: a valid C string and a statvfs to fill.
    if unsafe { libc::statvfs(c.as_ptr(), &mut s) } != 0 {
        return Err(io::Error::last_os_error());
    }
    Ok((s.f_bavail as u64).saturating_mul(s.f_frsize as u64))
}

/// Refuses (naming `dir` and the bytes) when fewer than `need` bytes are
/// free in `dir`.
pub fn check_free(dir: &Path, need: u64, what: &str) -> Result<(), ShmFull> {
    let free = free_bytes(dir).unwrap_or(u64::MAX);
    if free < need {
        return Err(ShmFull { dir: dir.to_path_buf(), need, free, what: what.to_string() });
    }
    Ok(())
}

/// Backs every page of this user's segments of `prefix` in `dir` with
/// memory now (`posix_fallocate` over each file's length), so that a later
/// write into a mapped page can never meet a full `/dev/shm` (SIGBUS): a
/// page that cannot be had is an error here, naming the directory and the
/// bytes. Segments of other users are not touched.
#[allow(unsafe_code)]
pub fn reserve_shm(dir: &Path, prefix: &str) -> Result<u64, ShmFull> {
    let me = uid();
    let mut reserved = 0u64;
    let Ok(rd) = fs::read_dir(dir) else { return Ok(0) };
    for ent in rd.flatten() {
        if !ent.file_name().to_string_lossy().starts_with(prefix) {
            continue;
        }
        let p = ent.path();
        let Ok(m) = fs::symlink_metadata(&p) else { continue };
        if !m.file_type().is_file() || m.uid() != me || m.len() == 0 {
            continue;
        }
        let Ok(f) = fs::OpenOptions::new().read(true).write(true).custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC | libc::O_NONBLOCK).open(&p) else {
            continue;
        };
        use std::os::fd::AsRawFd;
        let len = f.metadata().map(|m| m.len()).unwrap_or(0);
        let held = m.blocks().saturating_mul(512);
        // SAFETY: a descriptor we own; the range is the file's own length.
        let r = unsafe { libc::posix_fallocate(f.as_raw_fd(), 0, len as libc::off_t) };
        if r == libc::ENOSPC {
            let free = free_bytes(dir).unwrap_or(0);
            return Err(ShmFull { dir: dir.to_path_buf(), need: len.saturating_sub(held), free, what: format!("the pages of {}", p.display()) });
        }
        reserved += len.saturating_sub(held);
    }
    Ok(reserved)
}

/// Writes a new file readable by this user only (0600), refusing to follow
/// or reuse anything already at `path` (`O_CREAT | O_EXCL | O_NOFOLLOW`).
pub fn write_private_file(path: &Path, bytes: &[u8]) -> Result<(), RootError> {
    use std::io::Write;
    let mut f = fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .mode(0o600)
        .custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC)
        .open(path)
        .map_err(io_err(path, "creating"))?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(io_err(path, "writing"))
}

/// Reads a file that must be a regular file of this user with no
/// group/other access (a key file): not followed if it is a symlink.
pub fn read_private_file(path: &Path, max: usize) -> Result<Vec<u8>, RootError> {
    use std::io::Read;
    // Non-blocking: opening a FIFO must not wait for a writer (issue 20).
    let f = fs::OpenOptions::new().read(true).custom_flags(libc::O_NOFOLLOW | libc::O_CLOEXEC | libc::O_NONBLOCK).open(path).map_err(|e| {
        if e.raw_os_error() == Some(libc::ELOOP) {
            RootError::Symlink(path.to_path_buf())
        } else {
            io_err(path, "opening")(e)
        }
    })?;
    let m = f.metadata().map_err(io_err(path, "fstat"))?;
    if !m.file_type().is_file() {
        let what = file_kind(&m);
        return Err(RootError::Io {
            path: path.to_path_buf(),
            op: "opening",
            source: io::Error::new(io::ErrorKind::InvalidInput, format!("not a regular file but {what}")),
        });
    }
    let me = uid();
    if m.uid() != me {
        return Err(RootError::ForeignOwner { path: path.to_path_buf(), owner: m.uid(), me });
    }
    if m.mode() & 0o077 != 0 {
        return Err(RootError::Accessible { path: path.to_path_buf(), mode: m.mode() });
    }
    let mut v = Vec::new();
    f.take(max as u64 + 1).read_to_end(&mut v).map_err(io_err(path, "reading"))?;
    if v.len() > max {
        return Err(RootError::Io {
            path: path.to_path_buf(),
            op: "reading",
            source: io::Error::new(io::ErrorKind::InvalidData, format!("longer than {max} bytes")),
        });
    }
    Ok(v)
}

fn file_kind(m: &fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let t = m.file_type();
    if t.is_dir() {
        "a directory"
    } else if t.is_fifo() {
        "a FIFO"
    } else if t.is_socket() {
        "a socket"
    } else if t.is_char_device() || t.is_block_device() {
        "a device"
    } else {
        "not a file"
    }
}

/// Key files of a run: generation from the OS, a 0600 file, `--key-file`.
pub mod key {
    use super::*;
    use shared::auth::{Key, KEY_BYTES, KEY_HEX_LEN};
    use std::io::Read;

    /// A fresh key from the operating system's CSPRNG (`/dev/urandom`).
    pub fn generate() -> io::Result<Key> {
        let mut k = [0u8; KEY_BYTES];
        fs::File::open("/dev/urandom")?.read_exact(&mut k)?;
        Ok(Key(k))
    }

    /// Writes `key` as hex to a new 0600 file at `path` (never through a planted name).
    pub fn write(path: &Path, key: &Key) -> Result<(), RootError> {
        let mut b = key.to_hex().to_vec();
        b.push(b'\n');
        write_private_file(path, &b)
    }

    /// Why a key file was refused.
    #[derive(Debug)]
    #[non_exhaustive]
    pub enum KeyFileError {
        /// The file itself (symlink, owner, mode, I/O).
        File(RootError),
        /// Its contents.
        Parse {
            /// The file.
            path: PathBuf,
            /// Why.
            reason: shared::auth::KeyParseError,
        },
        /// A degenerate key ([`Key::is_degenerate`]).
        Degenerate(PathBuf),
    }

    impl fmt::Display for KeyFileError {
        fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
            match self {
                KeyFileError::File(e) => write!(f, "key file {e}"),
                KeyFileError::Parse { path, reason } => write!(f, "key file {}: line 1: {reason}", path.display()),
                KeyFileError::Degenerate(path) => write!(f, "key file {}: line 1: {DEGENERATE}", path.display()),
            }
        }
    }

    impl std::error::Error for KeyFileError {}

    /// The handover file of run `name`'s key: `<root>/keys/<name>.key`,
    /// written only by `serve` for a controller started by hand, and removed
    /// once the handshake is done (issue 20). A controller never looks for it.
    pub fn default_file(root: &Root, name: &str) -> Result<PathBuf, RootError> {
        Ok(root.subdir("keys")?.join(format!("{name}.key")))
    }

    /// A run's key on the plant's side: fresh from the OS, or a user's own
    /// `--key-file` (read once, never written or removed). It is never at
    /// rest in a file unless `serve` hands it to an external controller
    /// ([`Handover`]); a spawned controller gets it through an inherited pipe
    /// ([`KeyPipe`]).
    #[derive(Debug)]
    pub struct RunKey {
        key: Key,
        file: Option<PathBuf>,
    }

    impl RunKey {
        /// A fresh key from the OS (`/dev/urandom`), in memory only.
        pub fn generate(_name: &str) -> Result<Self, String> {
            let key = generate().map_err(|e| format!("run key: /dev/urandom: {e}"))?;
            Ok(Self { key, file: None })
        }

        /// The key of `--key-file PATH` (checked by [`read`]; the file is left in place).
        pub fn from_file(path: &Path) -> Result<Self, KeyFileError> {
            Ok(Self { key: read(path)?, file: Some(path.to_path_buf()) })
        }

        /// The key.
        pub fn key(&self) -> &Key {
            &self.key
        }

        /// The user's own key file, if the key came from one.
        pub fn user_file(&self) -> Option<&Path> {
            self.file.as_deref()
        }
    }

    /// The key file `serve` writes for a controller started by hand
    /// (`<root>/keys/<run>.key`, a new 0600 file): removed by
    /// [`Handover::remove`] once the handshake is done, and on drop (every
    /// exit path); a file left by a killed run is removed by the next run's
    /// [`sweep_stale`].
    #[derive(Debug)]
    pub struct Handover {
        file: PathBuf,
        removed: bool,
    }

    impl Handover {
        /// Writes `key` for run `run` in the private root.
        pub fn write(root: &Root, run: &str, key: &Key) -> Result<Self, String> {
            let file = default_file(root, run).map_err(|e| format!("private root: {e}"))?;
            match fs::remove_file(&file) {
                Ok(()) => {}
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(format!("run key: removing the stale {}: {e}", file.display())),
            }
            write(&file, key).map_err(|e| format!("run key: {e}"))?;
            Ok(Self { file, removed: false })
        }
        /// The file (for the hint `serve` prints).
        pub fn path(&self) -> &Path {
            &self.file
        }
        /// Removes the file (the controller has read it and completed the handshake).
        pub fn remove(&mut self) {
            if !self.removed {
                let _ = fs::remove_file(&self.file);
                self.removed = true;
            }
        }
    }

    impl Drop for Handover {
        fn drop(&mut self) {
            self.remove();
        }
    }

    /// Removes key files in `<root>/keys/` whose run is over: no process
    /// holds the run id's claim (`<root>/runs/<id>.lock`, [`crate::runid`]).
    /// A killed `serve` cannot remove its file; the next run does. Returns
    /// how many were removed.
    pub fn sweep_stale(root: &Root) -> usize {
        let Ok(dir) = root.subdir("keys") else { return 0 };
        let Ok(rd) = fs::read_dir(&dir) else { return 0 };
        let mut n = 0;
        for e in rd.flatten() {
            let name = e.file_name();
            let Some(run) = name.to_str().and_then(|s| s.strip_suffix(".key")) else { continue };
            // Only regular files of ours, never through a link.
            let Ok(m) = fs::symlink_metadata(e.path()) else { continue };
            if !m.file_type().is_file() || m.uid() != uid() {
                continue;
            }
            if crate::runid::is_free(root, run) && fs::remove_file(e.path()).is_ok() {
                n += 1;
            }
        }
        n
    }

    /// The pipe that hands a spawned controller its key: the hex key is
    /// written into a pipe whose read end the child inherits (`--key-fd N`);
    /// the parent's write end is closed at once, the read end after the
    /// spawn ([`KeyPipe::close`]). The key is never in a file.
    #[derive(Debug)]
    pub struct KeyPipe {
        read: std::os::fd::OwnedFd,
    }

    impl KeyPipe {
        /// A pipe holding `key` (33 bytes: hex and a newline; a pipe holds
        /// at least 4 KiB, so the write never blocks).
        pub fn new(key: &Key) -> io::Result<Self> {
            use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
            let mut fds = [0i32; 2];
            // SAFETY: `fds` is a valid 2-element array for pipe2 to fill.
            if unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) } != 0 {
                return Err(io::Error::last_os_error());
            }
            // SAFETY: pipe2 returned two fresh descriptors we now own.
            let (read, write) = unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
            let mut b = key.to_hex().to_vec();
            b.push(b'\n');
            use std::io::Write;
            fs::File::from(write).write_all(&b)?;
            // The child inherits the read end: clear its close-on-exec flag.
            // SAFETY: fcntl on a descriptor we own.
            if unsafe { libc::fcntl(read.as_raw_fd(), libc::F_SETFD, 0) } != 0 {
                return Err(io::Error::last_os_error());
            }
            Ok(Self { read })
        }
        /// The descriptor number the child inherits (for `--key-fd`).
        pub fn fd(&self) -> i32 {
            use std::os::fd::AsRawFd;
            self.read.as_raw_fd()
        }
        /// `["--key-fd", N]` for the controller's command line.
        pub fn args(&self) -> [String; 2] {
            ["--key-fd".into(), self.fd().to_string()]
        }
        /// Closes the parent's copy (after the spawn).
        pub fn close(self) {}
    }

    /// A memory-only file holding `bytes` (a key-store image for QEMU's
    /// loader): `memfd_create`, no name in any file system, inherited by a
    /// child (no close-on-exec), which opens it as `/proc/self/fd/N`
    /// ([`MemImage::child_path`]). Closed when dropped.
    #[derive(Debug)]
    pub struct MemImage {
        fd: std::os::fd::OwnedFd,
    }

    impl MemImage {
        /// A new memory file with `bytes`.
        pub fn new(bytes: &[u8]) -> io::Result<Self> {
            use std::io::{Seek, Write};
            use std::os::fd::{FromRawFd, OwnedFd};
            // SAFETY: a NUL-terminated name and a flags word; returns a new descriptor or -1.
            let fd = unsafe { libc::memfd_create(c"odin-ftc-keystore".as_ptr(), 0) };
            if fd < 0 {
                return Err(io::Error::last_os_error());
            }
            // SAFETY: memfd_create returned a fresh descriptor we now own.
            let mut f = fs::File::from(unsafe { OwnedFd::from_raw_fd(fd) });
            f.write_all(bytes)?;
            f.rewind()?;
            Ok(Self { fd: f.into() })
        }
        /// The path a child process opens it by.
        pub fn child_path(&self) -> PathBuf {
            use std::os::fd::AsRawFd;
            PathBuf::from(format!("/proc/self/fd/{}", self.fd.as_raw_fd()))
        }
    }

    /// Reads a key from an inherited descriptor (`controller run --key-fd N`):
    /// one line of hex digits, then end of file; the descriptor is closed.
    /// Refused when it is not a pipe, a socket or a regular file, or holds
    /// a degenerate key.
    pub fn read_fd(fd: i32) -> Result<Key, String> {
        use std::os::fd::{FromRawFd, OwnedFd};
        if fd < 3 {
            return Err(format!("--key-fd {fd}: descriptors 0-2 are stdin, stdout and stderr"));
        }
        // SAFETY: fcntl F_GETFD only queries whether `fd` is open.
        if unsafe { libc::fcntl(fd, libc::F_GETFD) } < 0 {
            return Err(format!("--key-fd {fd}: not an open descriptor ({})", io::Error::last_os_error()));
        }
        // SAFETY: the descriptor is open and handed to this process to own (it is closed after reading).
        let f = fs::File::from(unsafe { OwnedFd::from_raw_fd(fd) });
        let m = f.metadata().map_err(|e| format!("--key-fd {fd}: fstat: {e}"))?;
        use std::os::unix::fs::FileTypeExt;
        let t = m.file_type();
        if !(t.is_fifo() || t.is_file() || t.is_socket()) {
            return Err(format!("--key-fd {fd}: not a pipe or a file"));
        }
        let mut v = Vec::new();
        f.take(4 * KEY_HEX_LEN as u64 + 1).read_to_end(&mut v).map_err(|e| format!("--key-fd {fd}: reading: {e}"))?;
        let k = Key::from_hex(&v).map_err(|e| format!("--key-fd {fd}: {e}"))?;
        if k.is_degenerate() {
            return Err(format!("--key-fd {fd}: {DEGENERATE}"));
        }
        Ok(k)
    }

    const DEGENERATE: &str =
        "the key is degenerate (fewer than 5 distinct byte values, e.g. all zeros or all f); make one with `head -c16 /dev/urandom | xxd -p`";

    /// Reads a key file: a regular file of this user (opened non-blocking,
    /// never through a symlink: a FIFO, device, directory or socket is
    /// refused at once), mode 0600 or stricter, one line of [`KEY_HEX_LEN`]
    /// hex digits, not degenerate ([`Key::is_degenerate`]).
    pub fn read(path: &Path) -> Result<Key, KeyFileError> {
        let b = read_private_file(path, 4 * KEY_HEX_LEN).map_err(KeyFileError::File)?;
        let k = Key::from_hex(&b).map_err(|reason| KeyFileError::Parse { path: path.to_path_buf(), reason })?;
        if k.is_degenerate() {
            return Err(KeyFileError::Degenerate(path.to_path_buf()));
        }
        Ok(k)
    }

    /// A fresh 64-bit nonce from the OS (never 0): the plant's per run, the
    /// controller's per configuration (issue 20, [`Key::run_session`]).
    pub fn nonce() -> io::Result<u64> {
        loop {
            let mut b = [0u8; 8];
            fs::File::open("/dev/urandom")?.read_exact(&mut b)?;
            let n = u64::from_le_bytes(b);
            if n != 0 {
                return Ok(n);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("odin-root-{tag}-{}-{}", std::process::id(), crate::rt::now_ns()));
        fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn creates_0700_and_reopens() {
        let d = scratch("create");
        let r = d.join("odin-ftc");
        let root = Root::open(&r).unwrap();
        assert_eq!(fs::metadata(&r).unwrap().mode() & 0o777, 0o700);
        assert_eq!(Root::open(&r).unwrap(), root);
        let iox = root.iceoryx2().unwrap();
        assert_eq!(fs::metadata(&iox).unwrap().mode() & 0o777, 0o700);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn planted_symlink_is_refused_not_followed() {
        let d = scratch("symlink");
        let target = d.join("attacker");
        fs::create_dir(&target).unwrap();
        fs::set_permissions(&target, fs::Permissions::from_mode(0o700)).unwrap();
        let r = d.join("odin-ftc");
        std::os::unix::fs::symlink(&target, &r).unwrap();
        let e = Root::open(&r).unwrap_err();
        assert!(matches!(e, RootError::Symlink(_)), "{e}");
        assert!(e.to_string().contains("symbolic link"), "{e}");
        assert_eq!(fs::read_dir(&target).unwrap().count(), 0);
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_file_is_refused() {
        let d = scratch("file");
        let r = d.join("odin-ftc");
        fs::write(&r, b"x").unwrap();
        assert!(matches!(Root::open(&r).unwrap_err(), RootError::NotDirectory(_)));
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn world_accessible_is_refused() {
        let d = scratch("mode");
        let r = d.join("odin-ftc");
        fs::create_dir(&r).unwrap();
        fs::set_permissions(&r, fs::Permissions::from_mode(0o777)).unwrap();
        let e = Root::open(&r).unwrap_err();
        assert!(matches!(e, RootError::Accessible { mode, .. } if mode & 0o777 == 0o777), "{e}");
        assert!(e.to_string().contains("0777"), "{e}");
        fs::set_permissions(&r, fs::Permissions::from_mode(0o750)).unwrap();
        assert!(matches!(Root::open(&r).unwrap_err(), RootError::Accessible { .. }));
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn foreign_owner_is_refused() {
        if uid() != 0 {
            eprintln!("skipped: chown to another user needs root");
            return;
        }
        let d = scratch("owner");
        let r = d.join("odin-ftc");
        fs::create_dir(&r).unwrap();
        fs::set_permissions(&r, fs::Permissions::from_mode(0o700)).unwrap();
        std::os::unix::fs::lchown(&r, Some(65534), Some(65534)).unwrap();
        let e = Root::open(&r).unwrap_err();
        assert!(matches!(e, RootError::ForeignOwner { owner: 65534, me: 0, .. }), "{e}");
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn default_path_follows_the_environment_rules() {
        // Only reads the environment; the three rules are checked on the value.
        let p = default_path();
        if let Some(r) = std::env::var_os(ENV_ROOT).filter(|p| !p.is_empty()) {
            assert_eq!(p, PathBuf::from(r));
        } else if let Some(x) = std::env::var_os("XDG_RUNTIME_DIR").map(PathBuf::from).filter(|p| p.is_absolute()) {
            assert_eq!(p, x.join("odin-ftc"));
        } else {
            assert_eq!(p, PathBuf::from(format!("/tmp/odin-ftc-{}", uid())));
        }
    }

    #[test]
    fn the_names_iceoryx2_opens_whatever_the_run() {
        let p = "odinftc_0_";
        assert!(iceoryx2_opens_by_name("odinftc_0_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt", p));
        assert!(!iceoryx2_opens_by_name("odinftc_0_x", p));
        assert!(!iceoryx2_opens_by_name("odinftc_0_ab12cd34_9204dd_node.0_10_0.global_mgmt", p), "another root's tag");
        assert!(!iceoryx2_opens_by_name("odinftc_0_9204dd_1234.data", p));
        assert!(!iceoryx2_opens_by_name("odinftc_1001_9204dd_node.0_10_0.global_mgmt", p));
    }

    #[test]
    fn shm_check_tightens_ours_and_refuses_foreign() {
        let d = scratch("shm");
        let prefix = "odinftc_test_";
        let ours = d.join(format!("{prefix}abc_node.0_10_0.global_mgmt"));
        fs::write(&ours, [0u8; 16]).unwrap();
        fs::set_permissions(&ours, fs::Permissions::from_mode(0o666)).unwrap();
        fs::write(d.join("iox2_other"), b"").unwrap();
        fs::set_permissions(d.join("iox2_other"), fs::Permissions::from_mode(0o666)).unwrap();
        let rep = secure_shm(&d, prefix).unwrap();
        assert_eq!(rep, ShmReport { segments: 1, tightened: 1, ignored: 0 });
        assert_eq!(fs::metadata(&ours).unwrap().mode() & 0o777, 0o600);
        assert_eq!(fs::metadata(d.join("iox2_other")).unwrap().mode() & 0o777, 0o666, "other prefixes are not touched");
        assert_eq!(secure_shm(&d, prefix).unwrap(), ShmReport { segments: 1, tightened: 0, ignored: 0 });
        if uid() == 0 {
            // Another user's file iceoryx2 never opens: ignored.
            let x = d.join(format!("{prefix}x"));
            fs::write(&x, b"").unwrap();
            std::os::unix::fs::lchown(&x, Some(65534), None).unwrap();
            assert_eq!(secure_shm(&d, prefix).unwrap(), ShmReport { segments: 1, tightened: 0, ignored: 1 });
            // Another user's global management segment: refused.
            std::os::unix::fs::lchown(&ours, Some(65534), None).unwrap();
            assert!(matches!(secure_shm(&d, prefix).unwrap_err(), RootError::ForeignSegment { owner: 65534, .. }));
        }
        fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn key_file_round_trip_and_refusals() {
        let d = scratch("key");
        let root = Root::open(&d.join("r")).unwrap();
        let k = key::generate().unwrap();
        assert_ne!(k, key::generate().unwrap(), "two keys from the OS were equal");
        let p = root.path().join("run.key");
        key::write(&p, &k).unwrap();
        assert_eq!(fs::metadata(&p).unwrap().mode() & 0o777, 0o600);
        assert_eq!(key::read(&p).unwrap(), k);
        // Never written over or through something already there.
        assert!(key::write(&p, &k).is_err());
        let victim = d.join("victim");
        fs::write(&victim, b"precious").unwrap();
        let link = root.path().join("planted.key");
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        assert!(key::write(&link, &k).is_err());
        assert_eq!(fs::read(&victim).unwrap(), b"precious");
        // A symlink, a readable file, bad contents: refused, naming the file.
        assert!(matches!(key::read(&link).unwrap_err(), key::KeyFileError::File(RootError::Symlink(_))));
        let loose = root.path().join("loose.key");
        fs::write(&loose, k.to_hex()).unwrap();
        fs::set_permissions(&loose, fs::Permissions::from_mode(0o644)).unwrap();
        let e = key::read(&loose).unwrap_err();
        assert!(matches!(e, key::KeyFileError::File(RootError::Accessible { .. })), "{e}");
        assert!(e.to_string().contains("loose.key"), "{e}");
        let bad = root.path().join("bad.key");
        write_private_file(&bad, b"xyz\n").unwrap();
        let e = key::read(&bad).unwrap_err();
        assert!(e.to_string().contains("bad.key") && e.to_string().contains("32 hex digits"), "{e}");
        fs::remove_dir_all(&d).unwrap();
    }
}
