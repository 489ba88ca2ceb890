//! `fbi bench exchange`: the cost of one step's exchange.
//!
//! Problem: per time step the adapter sends the velocities of the coupled
//! cells and waits for kappa and su of the same cells. Measured here is that
//! round trip as the solver sees it — encode, send, the sidecar's decode,
//! scatter, split, encode, send back, decode — between two threads using
//! the real transports and framing ([`AdapterPeer`] mirrors the C++
//! adapter's frames). For 1e3, 1e4 and 1e5 coupled cells in pipe and file
//! mode; target: pipe mode below 2 ms for 1e4 cells.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use crate::report::{Check, Report};

use crate::sidecar::adapter_peer::AdapterPeer;
use crate::sidecar::exchange::{Exchange, ExchangeParams, Sources};
use crate::sidecar::link::Mode;

/// Round trips of one configuration, in seconds, sorted.
fn round_trips(mode: Mode, n: usize, steps: usize) -> anyhow::Result<Vec<f64>> {
    let dir = std::env::temp_dir().join(format!(
        "fbi-bench-exchange-{}-{mode}-{n}",
        std::process::id()
    ));
    let params = ExchangeParams {
        mode,
        dir: dir.clone(),
        timeout: Duration::from_secs(30),
    };
    Exchange::prepare(&params)?;
    const WARMUP: usize = 3;
    let adapter = {
        let dir: PathBuf = dir.clone();
        std::thread::spawn(move || -> anyhow::Result<Vec<f64>> {
            let mut peer =
                AdapterPeer::connect(mode, &dir, 0, 1, n, None, Duration::from_secs(30))?;
            let u: Vec<[f64; 3]> = (0..n).map(|c| [c as f64, 0.5, -1.0]).collect();
            let mut times = Vec::with_capacity(steps);
            for k in 0..WARMUP + steps {
                let t0 = Instant::now();
                let s = peer.step(k as u64 + 1, (k + 1) as f64 * 1e-3, 1e-3, &u)?;
                let dt = t0.elapsed().as_secs_f64();
                anyhow::ensure!(
                    s.cells.len() == n,
                    "sources for {} cells, expected {n}",
                    s.cells.len()
                );
                if k >= WARMUP {
                    times.push(dt);
                }
            }
            peer.goodbye((WARMUP + steps) as f64 * 1e-3, &u)?;
            Ok(times)
        })
    };
    let mut ex = Exchange::connect(&params)?;
    let cells: Vec<usize> = (0..n).collect();
    ex.send_cell_request(&cells)?;
    let sources = Sources {
        cells: cells.clone(),
        kappa: vec![1e3; n],
        su: vec![[1.0, 0.0, 0.0]; n],
    };
    while let Some(v) = ex.recv_velocities()? {
        anyhow::ensure!(
            v.u.len() == n && v.u[n - 1][0] == (n - 1) as f64,
            "velocities garbled"
        );
        ex.send_sources(&sources)?;
    }
    let mut times = adapter
        .join()
        .map_err(|_| anyhow::anyhow!("adapter thread panicked"))??;
    let _ = std::fs::remove_dir_all(&dir);
    times.sort_by(f64::total_cmp);
    Ok(times)
}

/// Runs the sweep and reports median/p90/min round trips in milliseconds.
pub fn exchange() -> anyhow::Result<Report> {
    let mut report = Report::new("exchange");
    let mut rows = Vec::new();
    for mode in [Mode::Pipe, Mode::File] {
        for n in [1_000usize, 10_000, 100_000] {
            let steps = if n >= 100_000 { 20 } else { 50 };
            let t = round_trips(mode, n, steps)?;
            let q = |f: f64| t[((t.len() - 1) as f64 * f).round() as usize] * 1e3;
            let (median, p90, min) = (q(0.5), q(0.9), t[0] * 1e3);
            let bytes = 32 + 24 * n + 16 + 36 * n;
            rows.push(serde_json::json!({
                "mode": mode.to_string(), "cells": n, "steps": steps,
                "median_ms": median, "p90_ms": p90, "min_ms": min,
                "bytes_per_step": bytes, "mb_per_s": bytes as f64 / (median * 1e-3) / 1e6,
            }));
            if mode == Mode::Pipe && n == 10_000 {
                report.check(Check::at_most(
                    "pipe round trip, 1e4 cells, median [ms]",
                    median,
                    2.0,
                ));
            }
        }
    }
    report.detail("round_trips", rows);
    // Round trips are scheduling-bound on a busy machine: say how busy.
    report.detail(
        "loadavg",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .trim(),
    );
    report.detail("what", "one step's exchange as the adapter sees it (velocities out, sources back), two threads, real transports and framing");
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The benchmark's machinery on a small exchange (no timing asserted).
    #[test]
    fn round_trips_run_in_both_modes() {
        for mode in [Mode::Pipe, Mode::File] {
            let t = round_trips(mode, 100, 4).unwrap();
            assert_eq!(t.len(), 4);
            assert!(t.windows(2).all(|w| w[0] <= w[1]) && t[0] > 0.0);
        }
    }
}
