//! One rank's connection between the sidecar and an adapter: frames over a
//! FIFO pair ([`super::pipe`]) or an exchange directory ([`super::file`]).
//!
//! Every wait has a deadline and, once the peer's hello named its pid on the
//! same host, checks that the peer process still lives (and is not a
//! zombie), so a crash on either side ends the other's wait with an error
//! naming the path instead of a hang.

use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;
use std::time::{Duration, Instant};

use thiserror::Error;

use super::file::FileLink;
use super::pipe::PipeLink;
use super::protocol::{Message, ProtocolError};

/// How frames travel.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// Named pipes `<dir>/rank<r>/{a2s,s2a}.fifo` (default: fastest).
    #[default]
    Pipe,
    /// Files `<dir>/rank<r>/{a2s,s2a}.<seq>`, written to a temporary name
    /// and renamed; for file systems or setups where FIFOs are unavailable.
    File,
}

impl FromStr for Mode {
    type Err = String;
    fn from_str(s: &str) -> Result<Mode, String> {
        match s {
            "pipe" => Ok(Mode::Pipe),
            "file" => Ok(Mode::File),
            _ => Err(format!(
                "unknown exchange mode '{s}'; expected 'pipe' or 'file'"
            )),
        }
    }
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Mode::Pipe => "pipe",
            Mode::File => "file",
        })
    }
}

/// Which end of the link this process is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The fbi sidecar (reads `a2s`, writes `s2a`).
    Sidecar,
    /// The adapter, or a Rust stand-in for it (reads `s2a`, writes `a2s`).
    Adapter,
}

impl Side {
    /// File-name stem of the direction this side writes and reads.
    pub(crate) fn out_in(self) -> (&'static str, &'static str) {
        match self {
            Side::Sidecar => ("s2a", "a2s"),
            Side::Adapter => ("a2s", "s2a"),
        }
    }
    pub(crate) fn peer_name(self) -> &'static str {
        match self {
            Side::Sidecar => "adapter",
            Side::Adapter => "sidecar",
        }
    }
}

/// A transport failure, naming the path and what was awaited.
#[derive(Debug, Error)]
pub enum LinkError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} exists but is not a named pipe; remove it or choose another exchange dir")]
    NotFifo { path: PathBuf },
    #[error("the {peer} closed {path} while this side waited for {what} (did it exit or crash?)")]
    Closed {
        peer: &'static str,
        path: PathBuf,
        what: String,
    },
    #[error("the {peer} process {pid} died while this side waited for {what} ({path})")]
    PeerDied {
        peer: &'static str,
        pid: u32,
        path: PathBuf,
        what: String,
    },
    #[error("timed out after {timeout:?} waiting for {what} from the {peer} on {path}; raise the timeout if the {peer} is slow")]
    Timeout {
        peer: &'static str,
        timeout: Duration,
        path: PathBuf,
        what: String,
    },
    #[error("{path}: {source}")]
    Protocol {
        path: PathBuf,
        source: ProtocolError,
    },
    #[error("the link on {path} failed earlier; no further frames")]
    Broken { path: PathBuf },
}

/// Refuses what another user owns in the exchange: a FIFO, frame file or
/// directory planted by someone else could read or forge the frames.
pub(crate) fn check_owner(meta: &std::fs::Metadata) -> std::io::Result<()> {
    use std::os::unix::fs::MetadataExt;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    if meta.uid() != me {
        return Err(std::io::Error::new(
            std::io::ErrorKind::PermissionDenied,
            format!(
                "owned by user {}, not by this user ({me}): another user could read or forge the exchange's frames; \
                 remove it or choose another exchange directory",
                meta.uid()
            ),
        ));
    }
    Ok(())
}

/// Creates `dir` (its parents as usual) as a directory only its owner can
/// enter (0700). An existing one must be this user's and not writable by
/// others; with `narrow` (the rank directories, fbi's own) it is made 0700,
/// else (a directory the case names, which may be shared) it is left as it is.
pub(crate) fn private_dir(dir: &Path, narrow: bool) -> std::io::Result<()> {
    use std::io::ErrorKind;
    use std::os::unix::fs::{DirBuilderExt, PermissionsExt};
    if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)?;
    }
    match std::fs::DirBuilder::new().mode(0o700).create(dir) {
        Ok(()) => return Ok(()),
        Err(e) if e.kind() == ErrorKind::AlreadyExists => {}
        Err(e) => return Err(e),
    }
    let meta = std::fs::symlink_metadata(dir)?;
    if !meta.is_dir() {
        return Err(std::io::Error::new(ErrorKind::AlreadyExists, "exists and is not a directory"));
    }
    check_owner(&meta)?;
    let mode = meta.permissions().mode() & 0o7777;
    if narrow && mode & 0o077 != 0 {
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
    } else if mode & 0o022 != 0 {
        return Err(std::io::Error::new(
            ErrorKind::PermissionDenied,
            format!("writable by other users (mode {mode:o}): choose an exchange directory of your own"),
        ));
    }
    Ok(())
}

pub(crate) fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> LinkError + '_ {
    move |source| LinkError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// The peer process, once its hello named it.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Peer {
    pid: Option<u32>,
}

impl Peer {
    pub(crate) fn new(pid: Option<u32>) -> Peer {
        Peer { pid }
    }

    /// Alive = signal 0 is deliverable and /proc does not show a zombie.
    /// An unknown pid counts as alive: only the deadline applies then.
    pub(crate) fn alive(&self) -> bool {
        let Some(pid) = self.pid else { return true };
        // SAFETY: kill with signal 0 only checks for existence/permission.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        if r != 0 && std::io::Error::last_os_error().raw_os_error() == Some(libc::ESRCH) {
            return false;
        }
        match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
            Ok(s) => !matches!(
                s.rfind(')').and_then(|i| s.as_bytes().get(i + 2)),
                Some(b'Z' | b'X')
            ),
            Err(_) => true,
        }
    }
}

/// Wait context shared by the transports: deadline, peer and naming.
pub(crate) struct Wait<'a> {
    pub deadline: Instant,
    pub timeout: Duration,
    pub peer: Peer,
    pub side: Side,
    pub what: &'a str,
}

impl Wait<'_> {
    pub(crate) fn check(&self, path: &Path) -> Result<(), LinkError> {
        if !self.peer.alive() {
            return Err(LinkError::PeerDied {
                peer: self.side.peer_name(),
                pid: self.peer.pid.unwrap_or(0),
                path: path.to_path_buf(),
                what: self.what.to_string(),
            });
        }
        if Instant::now() >= self.deadline {
            return Err(LinkError::Timeout {
                peer: self.side.peer_name(),
                timeout: self.timeout,
                path: path.to_path_buf(),
                what: self.what.to_string(),
            });
        }
        Ok(())
    }
    pub(crate) fn closed(&self, path: &Path) -> LinkError {
        LinkError::Closed {
            peer: self.side.peer_name(),
            path: path.to_path_buf(),
            what: self.what.to_string(),
        }
    }
    /// Time left, at most `cap`.
    pub(crate) fn slice(&self, cap: Duration) -> Duration {
        self.deadline
            .saturating_duration_since(Instant::now())
            .min(cap)
    }
}

enum Transport {
    Pipe(PipeLink),
    File(FileLink),
}

/// One rank's link, either side.
pub struct Link {
    transport: Transport,
    side: Side,
    rank_dir: PathBuf,
    timeout: Duration,
    peer: Peer,
    broken: bool,
}

/// `<dir>/rank<r>`: one rank's part of the exchange directory.
pub fn rank_dir(dir: &Path, rank: u32) -> PathBuf {
    dir.join(format!("rank{rank}"))
}

impl Link {
    /// Creates `<dir>/rank<rank>` (and the FIFOs) when missing and opens this
    /// side's ends. The adapter side also waits (up to `timeout`) for the
    /// sidecar to open its read end; the sidecar side opens its write end
    /// on the first send, when the adapter has shown up.
    pub fn open(
        mode: Mode,
        dir: &Path,
        rank: u32,
        side: Side,
        timeout: Duration,
    ) -> Result<Link, LinkError> {
        let rank_dir = rank_dir(dir, rank);
        private_dir(dir, false).map_err(io_err(dir))?;
        private_dir(&rank_dir, true).map_err(io_err(&rank_dir))?;
        let wait = Wait {
            deadline: Instant::now() + timeout,
            timeout,
            peer: Peer::default(),
            side,
            what: "the peer to open its end",
        };
        let transport = match mode {
            Mode::Pipe => Transport::Pipe(PipeLink::open(&rank_dir, side, &wait)?),
            Mode::File => Transport::File(FileLink::open(&rank_dir, side)?),
        };
        Ok(Link {
            transport,
            side,
            rank_dir,
            timeout,
            peer: Peer::default(),
            broken: false,
        })
    }

    /// The peer's pid from its hello, checked while waiting. Pass `None` when
    /// the peer runs on another host.
    pub fn set_peer_pid(&mut self, pid: Option<u32>) {
        self.peer = Peer { pid };
    }

    pub fn rank_dir(&self) -> &Path {
        &self.rank_dir
    }

    fn wait<'a>(&self, what: &'a str) -> Wait<'a> {
        Wait {
            deadline: Instant::now() + self.timeout,
            timeout: self.timeout,
            peer: self.peer,
            side: self.side,
            what,
        }
    }

    /// Sends one encoded frame.
    pub fn send_frame(&mut self, frame: &[u8]) -> Result<(), LinkError> {
        if self.broken {
            return Err(LinkError::Broken {
                path: self.rank_dir.clone(),
            });
        }
        let wait = self.wait("the pipe to drain");
        let r = match &mut self.transport {
            Transport::Pipe(p) => p.send(frame, &wait),
            Transport::File(f) => f.send(frame),
        };
        self.broken = r.is_err();
        r
    }

    pub fn send(&mut self, m: &Message) -> Result<(), LinkError> {
        self.send_frame(&m.encode())
    }

    /// Waits up to the timeout for one frame; `what` names it in errors.
    pub fn recv(&mut self, what: &str) -> Result<Message, LinkError> {
        if self.broken {
            return Err(LinkError::Broken {
                path: self.rank_dir.clone(),
            });
        }
        let wait = self.wait(what);
        let r = match &mut self.transport {
            Transport::Pipe(p) => p.recv(&wait),
            Transport::File(f) => f.recv(&wait),
        };
        self.broken = r.is_err();
        r
    }
}

#[cfg(test)]
mod tests {
    use std::os::unix::fs::PermissionsExt;

    use super::*;

    fn mode(p: &Path) -> u32 {
        std::fs::symlink_metadata(p).unwrap().permissions().mode() & 0o7777
    }

    /// Hands `p` to user `nobody`; false where this process may not (not root).
    fn give_away(p: &Path) -> bool {
        let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        unsafe { libc::lchown(c.as_ptr(), 65534, 65534) == 0 }
    }

    fn hello() -> Message {
        Message::Hello(super::super::protocol::Hello {
            role: super::super::protocol::Role::Adapter,
            rank: 0,
            n_ranks: 1,
            pid: std::process::id(),
            n_cells: 0,
            time: 0.0,
            host: String::new(),
            cell_map: None,
        })
    }

    /// Regression (issue 17): the FIFOs were created 0666 (0644 after the
    /// umask) in a directory anyone could enter.
    #[test]
    fn the_exchange_is_private_to_its_user() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("fbi-exchange");
        let _l = Link::open(Mode::Pipe, &dir, 0, Side::Sidecar, Duration::from_secs(5)).unwrap();
        assert_eq!(mode(&dir), 0o700);
        assert_eq!(mode(&dir.join("rank0")), 0o700);
        for f in ["a2s.fifo", "s2a.fifo"] {
            assert_eq!(mode(&dir.join("rank0").join(f)), 0o600, "{f}");
        }
        let fd = d.path().join("files");
        let mut a = Link::open(Mode::File, &fd, 0, Side::Adapter, Duration::from_secs(5)).unwrap();
        a.send(&hello()).unwrap();
        assert_eq!(mode(&fd.join("rank0/a2s.00000000")), 0o600);
        // An older exchange of this user (0755 / 0644) is narrowed.
        let old = d.path().join("old");
        std::fs::create_dir_all(old.join("rank0")).unwrap();
        std::fs::set_permissions(old.join("rank0"), std::fs::Permissions::from_mode(0o755)).unwrap();
        let _l = Link::open(Mode::Pipe, &old, 0, Side::Sidecar, Duration::from_secs(5)).unwrap();
        assert_eq!(mode(&old.join("rank0")), 0o700);
        // A directory others may write to is refused, not changed.
        let shared = d.path().join("shared");
        std::fs::create_dir(&shared).unwrap();
        std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o777)).unwrap();
        let e = Link::open(Mode::Pipe, &shared, 0, Side::Sidecar, Duration::from_secs(5))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("writable by other users (mode 777)"), "{e}");
        assert_eq!(mode(&shared), 0o777);
    }

    /// Regression (issue 17): an existing FIFO was accepted whoever owned
    /// it, so another user could plant it and read the frames.
    #[test]
    fn another_users_fifo_or_frame_is_refused() {
        let d = tempfile::tempdir().unwrap();
        let dir = d.path().join("x");
        let rank = dir.join("rank0");
        std::fs::create_dir_all(&rank).unwrap();
        let fifo = rank.join("a2s.fifo");
        let c = std::ffi::CString::new(fifo.as_os_str().as_encoded_bytes()).unwrap();
        // SAFETY: a valid NUL-terminated path.
        assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
        if !give_away(&fifo) {
            // Planting a foreign file needs root (tests/run and CI run as root).
            assert_ne!(unsafe { libc::geteuid() }, 0, "root could not chown");
            eprintln!("another_users_fifo_or_frame_is_refused: not root, cannot plant a foreign FIFO");
            return;
        }
        let e = Link::open(Mode::Pipe, &dir, 0, Side::Sidecar, Duration::from_secs(5))
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("a2s.fifo: owned by user 65534, not by this user"), "{e}");
        // A frame file planted by another user is not read.
        let fd = d.path().join("files");
        let mut a = Link::open(Mode::File, &fd, 0, Side::Adapter, Duration::from_secs(5)).unwrap();
        a.send(&hello()).unwrap();
        assert!(give_away(&fd.join("rank0/a2s.00000000")));
        let mut s = Link::open(Mode::File, &fd, 0, Side::Sidecar, Duration::from_secs(5)).unwrap();
        let e = s.recv("hello").err().unwrap().to_string();
        assert!(e.contains("owned by user 65534, not by this user"), "{e}");
    }
}
