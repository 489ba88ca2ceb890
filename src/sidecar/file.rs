//! File mode: each frame is one file `<dir>/rank<r>/<dir>.<seq>` (`a2s` from
//! the adapter, `s2a` from the sidecar, `seq` counting that direction's
//! frames from 0, eight digits).
//!
//! The writer writes `.<name>.tmp` and renames it, so a visible name is
//! always a complete frame. The reader claims the next name by renaming it
//! to `<name>.read`, reads and deletes it. It polls with a back-off from
//! 20 µs to 1 ms (never OpenFOAM's 1 s lock handshake) and checks the
//! peer's pid every 50 ms.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::link::{io_err, LinkError, Side, Wait};
use super::protocol::Message;

const FIRST_PAUSE: Duration = Duration::from_micros(20);
const MAX_PAUSE: Duration = Duration::from_millis(1);
const LIVENESS_EVERY: Duration = Duration::from_millis(50);

pub(crate) struct FileLink {
    dir: PathBuf,
    out: &'static str,
    inn: &'static str,
    seq_out: u64,
    seq_in: u64,
}

/// Removes frames left in a rank directory by an earlier session.
pub(crate) fn clear_leftovers(rank_dir: &Path) -> Result<(), LinkError> {
    let entries = match std::fs::read_dir(rank_dir) {
        Ok(e) => e,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => {
            return Err(LinkError::Io {
                path: rank_dir.to_path_buf(),
                source: e,
            })
        }
    };
    for e in entries {
        let e = e.map_err(io_err(rank_dir))?;
        let name = e.file_name();
        let name = name.to_string_lossy();
        let stale = ["a2s.", "s2a.", ".a2s.", ".s2a."]
            .iter()
            .any(|p| name.starts_with(p))
            && !name.ends_with(".fifo");
        if stale {
            let p = e.path();
            std::fs::remove_file(&p).map_err(io_err(&p))?;
        }
    }
    Ok(())
}

impl FileLink {
    pub(crate) fn open(rank_dir: &Path, side: Side) -> Result<FileLink, LinkError> {
        // As the C++ adapter does: the sidecar writes nothing before it read
        // this session's hello, so whatever an adapter finds is stale.
        if side == Side::Adapter {
            clear_leftovers(rank_dir)?;
        }
        let (out, inn) = side.out_in();
        Ok(FileLink {
            dir: rank_dir.to_path_buf(),
            out,
            inn,
            seq_out: 0,
            seq_in: 0,
        })
    }

    pub(crate) fn send(&mut self, frame: &[u8]) -> Result<(), LinkError> {
        let name = format!("{}.{:08}", self.out, self.seq_out);
        let tmp = self.dir.join(format!(".{name}.tmp"));
        let path = self.dir.join(name);
        // 0600: frames are for the peer only.
        let write = || -> std::io::Result<()> {
            use std::io::Write;
            use std::os::unix::fs::OpenOptionsExt;
            let _ = std::fs::remove_file(&tmp);
            let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(&tmp)?;
            f.write_all(frame)
        };
        write().map_err(io_err(&tmp))?;
        std::fs::rename(&tmp, &path).map_err(io_err(&path))?;
        self.seq_out += 1;
        Ok(())
    }

    pub(crate) fn recv(&mut self, wait: &Wait) -> Result<Message, LinkError> {
        let path = self.dir.join(format!("{}.{:08}", self.inn, self.seq_in));
        let mut taken = path.clone().into_os_string();
        taken.push(".read");
        let taken = PathBuf::from(taken);
        let mut pause = FIRST_PAUSE;
        let mut last_check = Instant::now();
        loop {
            match std::fs::rename(&path, &taken) {
                Ok(()) => break,
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                    let now = Instant::now();
                    if now >= wait.deadline || now.duration_since(last_check) >= LIVENESS_EVERY {
                        wait.check(&path)?;
                        last_check = now;
                    }
                    std::thread::sleep(pause);
                    pause = (pause * 2).min(MAX_PAUSE);
                }
                Err(e) => return Err(LinkError::Io { path, source: e }),
            }
        }
        let meta = std::fs::symlink_metadata(&taken).map_err(io_err(&taken))?;
        super::link::check_owner(&meta).map_err(io_err(&taken))?;
        let frame = std::fs::read(&taken).map_err(io_err(&taken))?;
        std::fs::remove_file(&taken).map_err(io_err(&taken))?;
        self.seq_in += 1;
        Message::decode_frame(&frame).map_err(|source| LinkError::Protocol { path, source })
    }
}
