//! A run's output directory (`CASE/fbi/native`, `CASE/fbi/openfoam`): one
//! run at a time, and either fresh or an explicit continuation.
//!
//! - [`RunLock`]: a lock file next to the directory (`native.lock`) holding
//!   the PID and the start time of the process that writes it. It is
//!   created with its content in one step (a hard link of a written
//!   temporary file, which fails when the lock exists), so a second run
//!   either gets the lock or reads a complete one. A lock whose process is
//!   gone (killed, crashed) or whose PID now belongs to another process
//!   (another start time) is stale and taken over, with a note.
//! - [`start_fresh`]: a run that does not continue moves the previous
//!   run's output to `native.previous` (replacing an older one), so that a
//!   later `--restart latest` can never pick up a restart file, a monitor
//!   row or a VTU file of another run.
//!
//! Invariant: while a [`RunLock`] lives, no other process holding one
//! writes the directory; dropping it removes the lock file.

use std::path::{Path, PathBuf};

use super::OutputError;

/// The lock of an output directory, released (its file removed) on drop.
#[derive(Debug)]
pub struct RunLock {
    path: PathBuf,
}

/// A lock taken: the lock and, when it replaced a stale one, what that was.
#[derive(Debug)]
pub struct Locked {
    pub lock: RunLock,
    /// A one-line note when a stale lock (of a process that no longer
    /// runs) was taken over.
    pub note: Option<String>,
}

/// The lock file of output directory `out`: `out` with `.lock` appended.
pub fn lock_path(out: &Path) -> PathBuf {
    sibling(out, "lock")
}

/// Where [`start_fresh`] moves a previous run's output: `out.previous`.
pub fn previous_path(out: &Path) -> PathBuf {
    sibling(out, "previous")
}

fn sibling(out: &Path, ext: &str) -> PathBuf {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    out.with_file_name(format!("{name}.{ext}"))
}

/// The start time of process `pid` (clock ticks after boot, field 22 of
/// `/proc/PID/stat`); None when there is no such process.
fn start_ticks(pid: u32) -> Option<u64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // The command name (field 2) is in parentheses and may hold spaces.
    let rest = &stat[stat.rfind(')')? + 1..];
    rest.split_whitespace().nth(19)?.parse().ok()
}

/// The owner of a lock file: (pid, start ticks), None when unreadable.
fn read_owner(path: &Path) -> Option<(u32, u64)> {
    let text = std::fs::read_to_string(path).ok()?;
    let mut it = text.split_whitespace();
    let pid = it.next()?.parse().ok()?;
    let ticks = it.next()?.parse().ok()?;
    Some((pid, ticks))
}

impl RunLock {
    /// Takes the lock of `out` (creating `out`'s parent when missing).
    /// Refuses with [`OutputError::Locked`] naming the PID of a running
    /// holder; takes over a stale lock.
    pub fn acquire(out: &Path) -> Result<Locked, OutputError> {
        let path = lock_path(out);
        let io_err = |p: &Path| {
            let p = p.to_path_buf();
            move |source| OutputError::Io { path: p, source }
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        }
        let me = std::process::id();
        let ticks = start_ticks(me).unwrap_or(0);
        let tmp = super::temp_sibling(&path);
        std::fs::write(&tmp, format!("{me} {ticks}\n")).map_err(io_err(&tmp))?;
        let mut note = None;
        // Twice at most: once more after removing a stale lock.
        let result = (|| {
            for _ in 0..2 {
                match std::fs::hard_link(&tmp, &path) {
                    Ok(()) => return Ok(()),
                    Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                    Err(e) => return Err(io_err(&path)(e)),
                }
                match read_owner(&path) {
                    Some((pid, t)) if start_ticks(pid) == Some(t) => {
                        return Err(OutputError::Locked {
                            path: path.clone(),
                            pid,
                        })
                    }
                    owner => {
                        note = Some(match owner {
                            Some((pid, _)) => format!(
                                "{}: took over the lock of process {pid}, which no longer runs (a killed or crashed run)",
                                path.display()
                            ),
                            None => format!("{}: took over an unreadable lock", path.display()),
                        });
                        match std::fs::remove_file(&path) {
                            Ok(()) => {}
                            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                            Err(e) => return Err(io_err(&path)(e)),
                        }
                    }
                }
            }
            // Another run took the stale lock between our two attempts.
            match read_owner(&path) {
                Some((pid, _)) => Err(OutputError::Locked {
                    path: path.clone(),
                    pid,
                }),
                None => Err(OutputError::Io {
                    path: path.clone(),
                    source: std::io::Error::other("lock held by another run"),
                }),
            }
        })();
        let _ = std::fs::remove_file(&tmp);
        result.map(|()| Locked {
            lock: RunLock { path },
            note,
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Only our own lock (a lock file replaced by hand is left alone).
        if read_owner(&self.path).is_some_and(|(pid, _)| pid == std::process::id()) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// Prepares `out` for a fresh run: a previous run's output (a non-empty
/// `out`) moves to [`previous_path`], replacing what was there. Returns
/// the one-line note that says so, None when `out` was empty or missing.
pub fn start_fresh(out: &Path) -> Result<Option<String>, OutputError> {
    let io_err = |p: &Path| {
        let p = p.to_path_buf();
        move |source| OutputError::Io { path: p, source }
    };
    let entries = match std::fs::read_dir(out) {
        Ok(rd) => rd.count(),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_err(out)(e)),
    };
    if entries == 0 {
        return Ok(None);
    }
    let prev = previous_path(out);
    match std::fs::remove_dir_all(&prev) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io_err(&prev)(e)),
    }
    std::fs::rename(out, &prev).map_err(io_err(out))?;
    Ok(Some(format!(
        "a fresh run: the previous run's output ({entries} entries) moved from {} to {} (--restart continues a run instead)",
        out.display(),
        prev.display()
    )))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn second_lock_is_refused_naming_the_holder() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("fbi/native");
        let a = RunLock::acquire(&out).unwrap();
        assert!(a.note.is_none());
        assert!(lock_path(&out).is_file());
        let e = RunLock::acquire(&out).unwrap_err().to_string();
        assert!(e.contains(&format!("PID {}", std::process::id())), "{e}");
        drop(a);
        assert!(!lock_path(&out).exists());
        RunLock::acquire(&out).unwrap();
    }

    #[test]
    fn stale_lock_is_taken_over_with_a_note() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("native");
        // PID 1 runs, but did not start at that tick: a reused PID; a PID
        // above the kernel's limit; an unreadable lock.
        for stale in ["1 18446744073709551615\n", "4194305 7\n", "garbage"] {
            std::fs::write(lock_path(&out), stale).unwrap();
            let l = RunLock::acquire(&out).unwrap();
            let note = l.note.clone().unwrap_or_default();
            assert!(note.contains("took over"), "{stale}: {note}");
            let (pid, _) = read_owner(&lock_path(&out)).unwrap();
            assert_eq!(pid, std::process::id());
        }
    }

    #[test]
    fn fresh_moves_previous_output_aside() {
        let d = tempfile::tempdir().unwrap();
        let out = d.path().join("native");
        assert!(start_fresh(&out).unwrap().is_none());
        std::fs::create_dir_all(out.join("restart")).unwrap();
        std::fs::write(out.join("monitor.csv"), "time\n").unwrap();
        let note = start_fresh(&out).unwrap().unwrap();
        assert!(note.contains("native.previous"), "{note}");
        assert!(!out.exists());
        assert!(previous_path(&out).join("monitor.csv").is_file());
        // A second fresh run replaces the older previous output.
        std::fs::create_dir_all(&out).unwrap();
        std::fs::write(out.join("run.pvd"), "x").unwrap();
        start_fresh(&out).unwrap().unwrap();
        assert!(previous_path(&out).join("run.pvd").is_file());
        assert!(!previous_path(&out).join("monitor.csv").exists());
    }
}
