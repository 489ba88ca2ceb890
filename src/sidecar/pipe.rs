//! Pipe mode: frames over a FIFO pair `<dir>/rank<r>/a2s.fifo` (adapter to
//! sidecar) and `s2a.fifo` (sidecar to adapter).
//!
//! Both ends are opened non-blocking and every read/write waits in `poll`
//! slices of at most 100 ms, so the deadline and the peer's liveness are
//! checked while waiting. A writer that vanished shows as EOF/POLLHUP, a
//! reader that vanished as EPIPE (Rust ignores SIGPIPE; the adapter does too).

use std::ffi::CString;
use std::fs::{File, OpenOptions};
use std::io::{ErrorKind, Read, Write};
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::os::unix::io::AsRawFd;
use std::path::{Path, PathBuf};
use std::time::Duration;

use super::link::{io_err, LinkError, Side, Wait};
use super::protocol::{parse_header, Message, HEADER_BYTES};

/// Poll slice: how often a wait looks at the deadline and the peer.
const SLICE: Duration = Duration::from_millis(100);
/// Pipe buffer asked for (Linux' default limit for unprivileged users).
const PIPE_BYTES: libc::c_int = 1 << 20;

pub(crate) struct PipeLink {
    rx: File,
    rx_path: PathBuf,
    tx: Option<File>,
    tx_path: PathBuf,
}

/// `mkfifo` with mode 0600, accepting an existing FIFO of this user (made
/// 0600) and refusing anything else: another user's FIFO (planted to read
/// or forge frames) or a file that is no FIFO.
fn make_fifo(path: &Path) -> Result<(), LinkError> {
    let c = CString::new(path.as_os_str().as_bytes()).map_err(|_| LinkError::NotFifo {
        path: path.to_path_buf(),
    })?;
    // SAFETY: `c` is a valid NUL-terminated path.
    if unsafe { libc::mkfifo(c.as_ptr(), 0o600) } != 0 {
        let e = std::io::Error::last_os_error();
        if e.kind() != ErrorKind::AlreadyExists {
            return Err(LinkError::Io {
                path: path.to_path_buf(),
                source: e,
            });
        }
    }
    let meta = std::fs::symlink_metadata(path).map_err(io_err(path))?;
    if !meta.file_type().is_fifo() {
        return Err(LinkError::NotFifo {
            path: path.to_path_buf(),
        });
    }
    super::link::check_owner(&meta).map_err(io_err(path))?;
    // The umask may have narrowed the mode, never widened it; an older
    // FIFO of this user (0666 before) is narrowed here.
    if std::os::unix::fs::PermissionsExt::mode(&meta.permissions()) & 0o077 != 0 {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600)).map_err(io_err(path))?;
    }
    Ok(())
}

/// Polls one descriptor for `events` for at most `timeout`; returns revents.
fn poll_fd(f: &File, events: libc::c_short, timeout: Duration) -> std::io::Result<libc::c_short> {
    let mut p = libc::pollfd {
        fd: f.as_raw_fd(),
        events,
        revents: 0,
    };
    let ms = timeout.as_millis().min(i32::MAX as u128) as libc::c_int + 1;
    // SAFETY: one valid pollfd.
    let r = unsafe { libc::poll(&mut p, 1, ms) };
    if r < 0 {
        let e = std::io::Error::last_os_error();
        return if e.kind() == ErrorKind::Interrupted {
            Ok(0)
        } else {
            Err(e)
        };
    }
    Ok(p.revents)
}

impl PipeLink {
    pub(crate) fn open(rank_dir: &Path, side: Side, wait: &Wait) -> Result<PipeLink, LinkError> {
        let (out, inn) = side.out_in();
        let tx_path = rank_dir.join(format!("{out}.fifo"));
        let rx_path = rank_dir.join(format!("{inn}.fifo"));
        make_fifo(&tx_path)?;
        make_fifo(&rx_path)?;
        // The read end never blocks on open; opening it first lets the peer
        // open its write end as soon as it wants to.
        let rx = OpenOptions::new()
            .read(true)
            .custom_flags(libc::O_NONBLOCK)
            .open(&rx_path)
            .map_err(io_err(&rx_path))?;
        let mut link = PipeLink {
            rx,
            rx_path,
            tx: None,
            tx_path,
        };
        if side == Side::Adapter {
            link.open_writer(wait)?;
        }
        Ok(link)
    }

    /// Opens the write end, waiting for the peer to open its read end
    /// (ENXIO until then).
    fn open_writer(&mut self, wait: &Wait) -> Result<&mut File, LinkError> {
        if self.tx.is_none() {
            let mut pause = Duration::from_micros(100);
            let f = loop {
                match OpenOptions::new()
                    .write(true)
                    .custom_flags(libc::O_NONBLOCK)
                    .open(&self.tx_path)
                {
                    Ok(f) => break f,
                    Err(e) if e.raw_os_error() == Some(libc::ENXIO) => {
                        wait.check(&self.tx_path)?;
                        std::thread::sleep(pause.min(wait.slice(SLICE)));
                        pause = (pause * 2).min(Duration::from_millis(10));
                    }
                    Err(e) => {
                        return Err(LinkError::Io {
                            path: self.tx_path.clone(),
                            source: e,
                        })
                    }
                }
            };
            // SAFETY: fcntl on an owned descriptor; failure only keeps the default size.
            unsafe { libc::fcntl(f.as_raw_fd(), libc::F_SETPIPE_SZ, PIPE_BYTES) };
            self.tx = Some(f);
        }
        Ok(self.tx.as_mut().expect("opened above"))
    }

    pub(crate) fn send(&mut self, frame: &[u8], wait: &Wait) -> Result<(), LinkError> {
        let path = self.tx_path.clone();
        let tx = self.open_writer(wait)?;
        let mut done = 0;
        while done < frame.len() {
            match tx.write(&frame[done..]) {
                Ok(n) => done += n,
                Err(e)
                    if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted =>
                {
                    let rev =
                        poll_fd(tx, libc::POLLOUT, wait.slice(SLICE)).map_err(io_err(&path))?;
                    if rev & libc::POLLERR != 0 {
                        return Err(wait.closed(&path));
                    }
                    if rev == 0 {
                        wait.check(&path)?;
                    }
                }
                Err(e) if e.kind() == ErrorKind::BrokenPipe => return Err(wait.closed(&path)),
                Err(e) => return Err(LinkError::Io { path, source: e }),
            }
        }
        Ok(())
    }

    fn read_exact(&mut self, dst: &mut [u8], wait: &Wait) -> Result<(), LinkError> {
        let mut got = 0;
        while got < dst.len() {
            match self.rx.read(&mut dst[got..]) {
                Ok(0) => {
                    // No writer. Before the peer first opened its end, Linux
                    // reports EOF too: wait for it then, fail afterwards.
                    let rev = poll_fd(&self.rx, libc::POLLIN, wait.slice(SLICE))
                        .map_err(io_err(&self.rx_path))?;
                    if rev & libc::POLLHUP != 0 && rev & libc::POLLIN == 0 {
                        return Err(wait.closed(&self.rx_path));
                    }
                    if rev == 0 {
                        wait.check(&self.rx_path)?;
                    }
                }
                Ok(n) => got += n,
                Err(e)
                    if e.kind() == ErrorKind::WouldBlock || e.kind() == ErrorKind::Interrupted =>
                {
                    let rev = poll_fd(&self.rx, libc::POLLIN, wait.slice(SLICE))
                        .map_err(io_err(&self.rx_path))?;
                    if rev == 0 {
                        wait.check(&self.rx_path)?;
                    }
                }
                Err(e) => {
                    return Err(LinkError::Io {
                        path: self.rx_path.clone(),
                        source: e,
                    })
                }
            }
        }
        Ok(())
    }

    pub(crate) fn recv(&mut self, wait: &Wait) -> Result<Message, LinkError> {
        let mut head = [0u8; HEADER_BYTES];
        self.read_exact(&mut head, wait)?;
        let protocol = |source| LinkError::Protocol {
            path: self.rx_path.clone(),
            source,
        };
        let h = parse_header(&head).map_err(protocol)?;
        let mut payload = vec![0u8; h.len as usize];
        self.read_exact(&mut payload, wait)?;
        Message::decode(h.kind, &payload).map_err(|source| LinkError::Protocol {
            path: self.rx_path.clone(),
            source,
        })
    }
}
