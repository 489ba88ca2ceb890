//! The memory a native run will take, estimated from the mesh size and the
//! linear solver before anything is allocated, and checked against the
//! memory available (`MemAvailable` in `/proc/meminfo`, or the cgroup's
//! limit when lower).
//!
//! The size comes from `system/blockMeshDict` without building the mesh
//! ([`BlockMeshSpec::size`](crate::foam::blockmesh::BlockMeshSpec::size),
//! which also refuses counts past 32-bit labels), else from the `note`
//! OpenFOAM writes into `constant/polyMesh/owner` (`nPoints:.. nCells:..`).
//! The model is linear in the unknowns (4 per point) with the solver the
//! native fluid picks for that size
//! ([`AUTO_DIRECT_MAX_UNKNOWNS`](crate::fluid::linear::AUTO_DIRECT_MAX_UNKNOWNS)),
//! fitted above the peaks measured on the obstacle scene (README): 45 MB at
//! 8.1k unknowns, 256 MB at 56.6k, 1.87 GB at 422.5k (2.2–2.7 GB for the
//! steady solve); the estimate is an upper bound, not a prediction.

use std::path::Path;

use anyhow::Context;

/// Bytes per unknown of the block-preconditioned FGMRES path (the
/// Jacobian, its f32 copy, the preconditioner, 60 Krylov vectors, history).
const FGMRES_BYTES_PER_UNKNOWN: u64 = 6 * 1024;
/// Bytes per unknown of the direct LU (fill-in) below the direct limit.
const DIRECT_BYTES_PER_UNKNOWN: u64 = 20 * 1024;
/// The process without a fluid (binary, beams, buffers).
const BASE_BYTES: u64 = 16 << 20;

/// A run's estimated memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Estimate {
    pub cells: u64,
    pub unknowns: u64,
    /// The linear solver the fluid will use at this size.
    pub solver: &'static str,
    pub bytes: u64,
}

impl Estimate {
    /// The estimate for a mesh of `cells` cells and `points` points.
    pub fn of_mesh(cells: u64, points: u64) -> Estimate {
        let unknowns = points.saturating_mul(4);
        let (solver, per) = if unknowns <= crate::fluid::linear::AUTO_DIRECT_MAX_UNKNOWNS as u64 {
            ("direct LU", DIRECT_BYTES_PER_UNKNOWN)
        } else {
            ("block FGMRES", FGMRES_BYTES_PER_UNKNOWN)
        };
        Estimate {
            cells,
            unknowns,
            solver,
            bytes: BASE_BYTES.saturating_add(unknowns.saturating_mul(per)),
        }
    }
}

impl std::fmt::Display for Estimate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "about {} for {} cells ({} unknowns, {})",
            bytes(self.bytes),
            self.cells,
            self.unknowns,
            self.solver
        )
    }
}

/// `1.9 GB`, `45 MB`, `24 PB`: decimal units, two significant digits.
pub fn bytes(b: u64) -> String {
    let units = ["B", "kB", "MB", "GB", "TB", "PB", "EB"];
    let mut x = b as f64;
    let mut k = 0;
    while x >= 1000.0 && k + 1 < units.len() {
        x /= 1000.0;
        k += 1;
    }
    if x >= 10.0 || k == 0 {
        format!("{x:.0} {}", units[k])
    } else {
        format!("{x:.1} {}", units[k])
    }
}

/// The memory a new allocation can take, in bytes: `MemAvailable` of
/// `/proc/meminfo`, or less when the process' cgroup (v2) has a limit
/// (`memory.max` minus `memory.current`: a container sees the host's
/// MemAvailable); None where neither is known.
pub fn available() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|text| {
            let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
            let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
            Some(kb * 1024)
        });
    let read = |f: &str| -> Option<u64> {
        std::fs::read_to_string(format!("/sys/fs/cgroup/{f}"))
            .ok()?
            .trim()
            .parse()
            .ok()
    };
    let cgroup =
        read("memory.max").map(|max| max.saturating_sub(read("memory.current").unwrap_or(0)));
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// The fluid mesh size of a case (cells, points) without building it; None
/// for a case without a mesh or a polyMesh without OpenFOAM's size note.
pub fn case_mesh_size(case: &Path) -> anyhow::Result<Option<(u64, u64)>> {
    if let Some(dict) = crate::foam::blockmesh::find_block_mesh_dict(case) {
        let s = crate::foam::blockmesh::BlockMeshSpec::read(&dict)?.size()?;
        return Ok(Some((s.cells, s.points)));
    }
    let owner = case.join("constant/polyMesh/owner");
    let Ok(head) = std::fs::read(&owner)
        .map(|b| String::from_utf8_lossy(&b[..b.len().min(4096)]).into_owned())
    else {
        return Ok(None);
    };
    let count = |key: &str| -> Option<u64> {
        let k = head.find(key)? + key.len();
        head[k..]
            .split(|c: char| !c.is_ascii_digit())
            .next()?
            .parse()
            .ok()
    };
    Ok(count("nCells:").zip(count("nPoints:")))
}

/// Estimates a case's memory, prints the estimate (stderr) and, when
/// `check`, refuses a run whose estimate exceeds the available memory.
pub fn check_case(case: &Path, check: bool) -> anyhow::Result<Option<Estimate>> {
    let Some((cells, points)) =
        case_mesh_size(case).with_context(|| format!("{}: mesh size", case.display()))?
    else {
        return Ok(None);
    };
    let e = Estimate::of_mesh(cells, points);
    let avail = available();
    let avail_text = avail.map_or("available memory unknown".to_string(), |a| {
        format!("{} available", bytes(a))
    });
    eprintln!("fbi: memory: {e}; {avail_text}");
    if let (true, Some(a)) = (check, avail) {
        anyhow::ensure!(
            e.bytes <= a,
            "{}: the native run needs {e}, more than the {} available (MemAvailable in /proc/meminfo, or the cgroup's memory.max); \
             coarsen the mesh, or pass --no-memory-check to run anyway",
            case.display(),
            bytes(a)
        );
    }
    Ok(Some(e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn estimate_bounds_the_measured_peaks() {
        // Obstacle (README): points, measured peak.
        for (points, peak) in [
            (25 * 9 * 9, 45e6),
            (49 * 17 * 17, 256e6),
            (97 * 33 * 33, 1.87e9),
        ] {
            let e = Estimate::of_mesh(0, points);
            assert_eq!(e.solver, "block FGMRES");
            let r = e.bytes as f64 / peak;
            assert!(
                (1.0..1.6).contains(&r),
                "{points} points: {} vs {peak}",
                e.bytes
            );
        }
        assert_eq!(Estimate::of_mesh(24, 7 * 3 * 3).solver, "direct LU");
        // Never an overflow, however large.
        let e = Estimate::of_mesh(u64::MAX, u64::MAX);
        assert_eq!(e.bytes, u64::MAX);
    }

    #[test]
    fn bytes_read_as_people_write_them() {
        assert_eq!(bytes(512), "512 B");
        assert_eq!(bytes(45_000_000), "45 MB");
        assert_eq!(bytes(1_870_000_000), "1.9 GB");
        assert_eq!(bytes(24_000_000_000_000_000), "24 PB");
    }
}
