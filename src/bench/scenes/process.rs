//! A benchmark's run as a child process: wall time and peak memory of the
//! child and of every process it starts.
//!
//! How the memory is measured: while the child runs, every
//! [`SAMPLE_INTERVAL`] the child and its descendants are listed
//! (`/proc/PID/task/TID/children`, recursively) and their VmHWM (peak
//! resident set) and VmRSS are read from `/proc/PID/status`. VmHWM only
//! grows within one program, so the last reading of a process is its
//! peak, missing at most a rise in its last sampling interval. A reading
//! taken between fork and exec shows the parent's address space (and the
//! parent's thread name); exec starts a new one, and the later readings
//! replace it. Reported per process, and summed:
//! the sum of the per-process peaks bounds the tree's simultaneous peak
//! from above, the largest sampled sum of VmRSS bounds it from below.
//!
//! The child is reaped with `wait4`; its `ru_maxrss` is reported too, but
//! it is not the child's own peak: Linux carries the high-water mark of the
//! address space a process had before `exec` (the parent's, forked or
//! shared by vfork) into `ru_maxrss`. After a 3.7 GB native solve in the
//! benchmark process, every child reported 3.7 GB. The parent's peak is
//! reset (`/proc/self/clear_refs`) before each spawn, so `ru_maxrss` is the
//! larger of the parent's resident size at the spawn and the largest
//! process of the tree: at least the largest per-process sample, a check.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::Context;
use serde::Serialize;

/// Time between two readings of the process tree.
pub const SAMPLE_INTERVAL: Duration = Duration::from_millis(20);

/// The peak of one process of the tree.
#[derive(Clone, Debug, Serialize)]
pub struct ProcessPeak {
    pub pid: i32,
    /// `Name` of `/proc/PID/status` (the executable, 15 characters at most).
    pub name: String,
    /// Last VmHWM read (bytes).
    pub peak_bytes: u64,
}

/// What a child run did and used.
#[derive(Clone, Debug, Serialize)]
pub struct ChildRun {
    pub command: String,
    pub wall_seconds: f64,
    /// User + system CPU time of the child and of the descendants it
    /// waited for (`wait4`'s rusage), s.
    pub cpu_seconds: f64,
    /// Exit code; None when a signal ended it.
    pub exit_code: Option<i32>,
    /// Every process of the tree seen while sampling, by pid.
    pub processes: Vec<ProcessPeak>,
    /// Sum of the per-process peaks (bytes).
    pub peak_sum_bytes: u64,
    /// Largest sampled sum of VmRSS over the tree (bytes).
    pub peak_concurrent_rss_bytes: u64,
    /// `ru_maxrss` of `wait4` (bytes): max(the largest process of the tree,
    /// this process's resident size when it spawned the child).
    pub maxrss_bytes: u64,
    /// Readings of the tree taken.
    pub samples: usize,
    /// The child's stdout and stderr files.
    pub stdout: PathBuf,
    pub stderr: PathBuf,
}

impl ChildRun {
    /// The peak memory of the run: the per-process peaks summed.
    pub fn peak_bytes(&self) -> u64 {
        self.peak_sum_bytes
    }

    /// An error naming the command, its exit and the last lines of its
    /// stderr unless it exited 0.
    pub fn ensure_success(&self) -> anyhow::Result<()> {
        anyhow::ensure!(
            self.exit_code == Some(0),
            "{} failed ({:?}); last lines of {}:\n{}",
            self.command,
            self.exit_code,
            self.stderr.display(),
            tail(&self.stderr, 20)
        );
        Ok(())
    }
}

/// Runs `cmd` to its end with stdout and stderr in `log.out` / `log.err`
/// next to `log`, sampling the memory of its process tree.
pub fn run_child(cmd: &mut Command, log: &Path) -> anyhow::Result<ChildRun> {
    let stdout = log.with_extension("out");
    let stderr = log.with_extension("err");
    let open = |p: &Path| {
        std::fs::File::create(p).with_context(|| format!("cannot create {}", p.display()))
    };
    cmd.stdin(Stdio::null())
        .stdout(open(&stdout)?)
        .stderr(open(&stderr)?);
    let command = format!("{cmd:?}");
    // ru_maxrss starts from this process's high-water mark (module doc).
    crate::run::reset_peak_memory();
    let wall = Instant::now();
    let child = cmd
        .spawn()
        .with_context(|| format!("cannot start {command}"))?;
    let pid = i32::try_from(child.id()).context("child pid out of range")?;
    let mut peaks: BTreeMap<i32, ProcessPeak> = BTreeMap::new();
    let (mut concurrent, mut samples) = (0u64, 0usize);
    let (status, usage) = loop {
        let mut rss_sum = 0;
        for p in tree(pid) {
            if let Some((name, hwm, rss)) = status_of(p) {
                rss_sum += rss;
                // The latest reading, not the largest (module doc: exec).
                peaks.insert(
                    p,
                    ProcessPeak {
                        pid: p,
                        name,
                        peak_bytes: hwm,
                    },
                );
            }
        }
        concurrent = concurrent.max(rss_sum);
        samples += 1;
        let mut status = 0;
        // SAFETY: an all-zero rusage is a valid value of the plain C struct.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        // SAFETY: wait4 on our own child writes status and usage through
        // valid pointers; WNOHANG returns 0 while it runs.
        let r = unsafe { libc::wait4(pid, &mut status, libc::WNOHANG, &mut usage) };
        if r == pid {
            break (status, usage);
        }
        if r < 0 {
            let e = std::io::Error::last_os_error();
            if e.kind() != std::io::ErrorKind::Interrupted {
                return Err(e).with_context(|| format!("wait4 on {command}"));
            }
        }
        std::thread::sleep(SAMPLE_INTERVAL);
    };
    // The child is reaped: std must not wait for it again.
    std::mem::forget(child);
    let processes: Vec<ProcessPeak> = peaks.into_values().collect();
    Ok(ChildRun {
        command,
        wall_seconds: wall.elapsed().as_secs_f64(),
        cpu_seconds: seconds(usage.ru_utime) + seconds(usage.ru_stime),
        exit_code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
        peak_sum_bytes: processes.iter().map(|p| p.peak_bytes).sum(),
        processes,
        peak_concurrent_rss_bytes: concurrent,
        // Linux reports ru_maxrss in KiB.
        maxrss_bytes: u64::try_from(usage.ru_maxrss).unwrap_or(0) * 1024,
        samples,
        stdout,
        stderr,
    })
}

fn seconds(t: libc::timeval) -> f64 {
    t.tv_sec as f64 + 1e-6 * t.tv_usec as f64
}

/// `pid` and its descendants now alive.
fn tree(pid: i32) -> Vec<i32> {
    let mut out = vec![pid];
    let mut k = 0;
    while k < out.len() {
        let p = out[k];
        k += 1;
        let Ok(tasks) = std::fs::read_dir(format!("/proc/{p}/task")) else {
            continue;
        };
        for t in tasks.flatten() {
            let Ok(s) = std::fs::read_to_string(t.path().join("children")) else {
                continue;
            };
            out.extend(s.split_whitespace().filter_map(|c| c.parse::<i32>().ok()));
        }
    }
    out
}

/// (Name, VmHWM, VmRSS) of a process (bytes); None once it has exited.
fn status_of(pid: i32) -> Option<(String, u64, u64)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |key: &str| {
        s.lines()
            .find_map(|l| l.strip_prefix(key))
            .map(|v| v.trim().to_string())
    };
    let kb = |key: &str| -> Option<u64> {
        field(key)?
            .split_whitespace()
            .next()?
            .parse::<u64>()
            .ok()
            .map(|k| k * 1024)
    };
    Some((field("Name:")?, kb("VmHWM:")?, kb("VmRSS:")?))
}

/// The last `n` lines of a file, for error messages.
pub fn tail(path: &Path, n: usize) -> String {
    crate::sidecar::launch::tail(path, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shell that holds 64 MB in a variable and starts a `sleep`: both
    /// are seen, the shell's peak covers the 64 MB, wait4's figure (which
    /// may include this test process) is not below it.
    #[test]
    fn peaks_of_a_child_and_its_grandchild_are_measured() {
        let dir = tempfile::tempdir().unwrap();
        let mut c = Command::new("sh");
        c.args([
            "-c",
            "x=$(head -c 67108864 /dev/zero | tr '\\0' a); sleep 0.3; echo ${#x}",
        ]);
        let r = run_child(&mut c, &dir.path().join("log")).unwrap();
        assert_eq!(r.exit_code, Some(0));
        assert!(r.processes.len() >= 2, "{:?}", r.processes);
        let big = r.processes.iter().map(|p| p.peak_bytes).max().unwrap();
        assert!(big >= 64 << 20, "{:?}", r.processes);
        // Both are the kernel's high-water mark of the shell (one read at a
        // sample, one at its exit, a few pages apart).
        assert!(big <= r.maxrss_bytes + (4 << 20), "{r:?}");
        assert!(r.peak_sum_bytes > big && r.peak_concurrent_rss_bytes >= 64 << 20);
        // Making 64 MB of 'a' through a pipe takes CPU; the sleep does not.
        assert!(
            r.cpu_seconds > 0.0 && r.cpu_seconds < r.wall_seconds * 2.0 + 0.1,
            "{r:?}"
        );
    }
}
