//! The sidecar's end of the exchange with every OpenFOAM rank, on the
//! undecomposed mesh.
//!
//! Each rank has its own [`Link`]; the ranks' hellos carry the global index
//! of every local cell (decomposePar's cellProcAddressing), so callers speak
//! of global cells only: a request is split by owner rank and the
//! velocities come back in request order; sources are split the same way.
//!
//! Per time step: [`Exchange::recv_velocities`] then
//! [`Exchange::send_sources`]; [`Exchange::send_cell_request`] must come
//! once before the first step and may come again between the two calls of
//! a step, taking effect from the next step.

use std::path::PathBuf;
use std::time::Duration;

use thiserror::Error;

use super::file::clear_leftovers;
use super::link::{rank_dir, Link, LinkError, Mode, Peer, Side};
use super::protocol::{Hello, Message, Role, SourcesFrame};

/// Where and how to exchange; what the fvOption's dictionary says too.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExchangeParams {
    /// `pipe` (default) or `file`.
    pub mode: Mode,
    /// Exchange directory, shared with the adapter (its `dir` entry, which
    /// is relative to the case directory). Default `fbi-exchange`.
    pub dir: PathBuf,
    /// Longest wait for the adapter's next frame [s]. Default 60.
    #[serde(deserialize_with = "seconds::deserialize")]
    pub timeout: Duration,
}

mod seconds {
    use std::time::Duration;
    pub fn deserialize<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Duration, D::Error> {
        let s: f64 = serde::Deserialize::deserialize(d)?;
        match Duration::try_from_secs_f64(s) {
            Ok(t) if !t.is_zero() => Ok(t),
            _ => Err(serde::de::Error::custom(format!(
                "timeout must be a positive number of seconds, got {s}"
            ))),
        }
    }
}

impl Default for ExchangeParams {
    fn default() -> Self {
        ExchangeParams {
            mode: Mode::Pipe,
            dir: PathBuf::from("fbi-exchange"),
            timeout: Duration::from_secs(60),
        }
    }
}

/// What went wrong, with the rank whose link failed.
#[derive(Debug, Error)]
pub enum ExchangeError {
    #[error("exchange directory {path}: {source}")]
    Dir {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("rank {rank}: {source}")]
    Link { rank: u32, source: LinkError },
    #[error("rank {rank}: the adapter reported: {message}")]
    PeerError { rank: u32, message: String },
    #[error("rank {rank}: expected {expected}, got a {got} frame")]
    Unexpected {
        rank: u32,
        expected: &'static str,
        got: &'static str,
    },
    #[error("rank {rank}: {what}")]
    Inconsistent { rank: u32, what: String },
    #[error("{what} entry {index}: cell {cell} is outside the mesh of {n_cells} cells")]
    CellOutOfRange {
        what: &'static str,
        index: usize,
        cell: usize,
        n_cells: usize,
    },
    #[error("sources entry {index} (cell {cell}): {what}")]
    BadSource {
        index: usize,
        cell: usize,
        what: String,
    },
    #[error("exchange used out of order: {0}")]
    Order(&'static str),
}

/// The mesh as the adapters describe it.
#[derive(Clone, Debug, PartialEq)]
pub struct MeshInfo {
    /// Cells of the undecomposed mesh.
    pub n_cells: usize,
    /// MPI ranks of the solver (1 in serial runs).
    pub n_ranks: usize,
    /// Solver start time [s].
    pub start_time: f64,
}

/// Velocities of one step, in the order of the active request.
#[derive(Clone, Debug, PartialEq)]
pub struct Velocities {
    pub time_index: u64,
    /// Time [s] at the end of the step being solved.
    pub time: f64,
    /// Time step [s].
    pub dt: f64,
    /// Cell velocities [m/s] at the start of the step.
    pub u: Vec<[f64; 3]>,
}

/// Penalty terms per global cell (per unit volume of the kinematic momentum
/// equation): the adapter adds `fvm::Sp(-kappa, U) + su`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sources {
    /// Global cell indices; a cell listed twice accumulates.
    pub cells: Vec<usize>,
    /// kappa_c = eps L_c / (rho V_c) >= 0 [1/s].
    pub kappa: Vec<f64>,
    /// su_c = eps b_c / (rho V_c) [m/s^2].
    pub su: Vec<[f64; 3]>,
}

/// A global cell list split by owner rank.
struct Split {
    /// Local cell indices per rank.
    local: Vec<Vec<u32>>,
    /// Position in the global list of each rank's entries.
    position: Vec<Vec<usize>>,
    len: usize,
}

/// The sidecar's connection to all ranks of one solver run.
pub struct Exchange {
    links: Vec<Link>,
    /// Owner (rank, local cell) of each global cell.
    owner: Vec<(u32, u32)>,
    mesh: MeshInfo,
    active: Option<Split>,
    next: Option<Split>,
    /// Time index of the step whose sources are due.
    step: Option<u64>,
    finished: bool,
    /// U of the active request at the final time, from the goodbyes (None:
    /// not every rank sent it).
    final_u: Option<Vec<[f64; 3]>>,
}

impl Exchange {
    /// Readies the exchange directory before OpenFOAM starts: creates it and
    /// removes frames an earlier session left behind (file mode). Do not call
    /// it while an adapter is already connecting.
    pub fn prepare(params: &ExchangeParams) -> Result<(), ExchangeError> {
        let dir = &params.dir;
        let io = |source| ExchangeError::Dir {
            path: dir.clone(),
            source,
        };
        super::link::private_dir(dir, false).map_err(io)?;
        for e in std::fs::read_dir(dir).map_err(io)? {
            let Ok(e) = e else { continue };
            let name = e.file_name();
            if let Some(r) = name
                .to_str()
                .and_then(|n| n.strip_prefix("rank"))
                .and_then(|n| n.parse::<u32>().ok())
            {
                clear_leftovers(&e.path())
                    .map_err(|source| ExchangeError::Link { rank: r, source })?;
            }
        }
        Ok(())
    }

    /// Waits for rank 0's hello, then for every other rank's, answers each
    /// with the sidecar's hello and builds the global cell map.
    pub fn connect(params: &ExchangeParams) -> Result<Exchange, ExchangeError> {
        let mut links = Vec::new();
        let mut hellos: Vec<Hello> = Vec::new();
        let mut n_ranks = 1;
        let mut rank = 0;
        while rank < n_ranks {
            let link_err = |source| ExchangeError::Link { rank, source };
            let (mut link, hello) = loop {
                let mut link = Link::open(
                    params.mode,
                    &params.dir,
                    rank,
                    Side::Sidecar,
                    params.timeout,
                )
                .map_err(link_err)?;
                match link.recv("the adapter's hello").map_err(link_err)? {
                    // A hello whose sender is dead was left by an earlier run
                    // (file mode): wait for this run's, from sequence 0 again.
                    Message::Hello(h)
                        if params.mode == Mode::File
                            && h.host == host_name()
                            && !Peer::new(Some(h.pid)).alive() =>
                    {
                        continue
                    }
                    Message::Hello(h) => break (link, h),
                    m => {
                        return Err(ExchangeError::Unexpected {
                            rank,
                            expected: "the adapter's hello",
                            got: m.kind().name(),
                        })
                    }
                }
            };
            let bad = |what: String| ExchangeError::Inconsistent { rank, what };
            if hello.role != Role::Adapter {
                return Err(bad("the hello does not come from an adapter".into()));
            }
            if hello.rank != rank {
                return Err(bad(format!(
                    "hello on {} names rank {}",
                    rank_dir(&params.dir, rank).display(),
                    hello.rank
                )));
            }
            if rank == 0 {
                n_ranks = hello.n_ranks.max(1);
            } else if hello.n_ranks != n_ranks {
                return Err(bad(format!(
                    "announces {} ranks, rank 0 announced {n_ranks}",
                    hello.n_ranks
                )));
            }
            link.set_peer_pid((hello.host == host_name()).then_some(hello.pid));
            link.send(&Message::Hello(Hello {
                role: Role::Sidecar,
                rank,
                n_ranks,
                pid: std::process::id(),
                n_cells: 0,
                time: 0.0,
                host: host_name(),
                cell_map: None,
            }))
            .map_err(link_err)?;
            links.push(link);
            hellos.push(hello);
            rank += 1;
        }
        let owner = global_owners(&hellos)?;
        let mesh = MeshInfo {
            n_cells: owner.len(),
            n_ranks: n_ranks as usize,
            start_time: hellos[0].time,
        };
        Ok(Exchange {
            links,
            owner,
            mesh,
            active: None,
            next: None,
            step: None,
            finished: false,
            final_u: None,
        })
    }

    pub fn mesh(&self) -> &MeshInfo {
        &self.mesh
    }

    fn split(&self, what: &'static str, cells: &[usize]) -> Result<Split, ExchangeError> {
        let n = self.links.len();
        let mut s = Split {
            local: vec![Vec::new(); n],
            position: vec![Vec::new(); n],
            len: cells.len(),
        };
        for (i, &c) in cells.iter().enumerate() {
            let &(r, l) = self.owner.get(c).ok_or(ExchangeError::CellOutOfRange {
                what,
                index: i,
                cell: c,
                n_cells: self.owner.len(),
            })?;
            s.local[r as usize].push(l);
            s.position[r as usize].push(i);
        }
        Ok(s)
    }

    /// Asks for the velocities of these global cells, in this order. Before
    /// the first step it sets the first request; between
    /// [`recv_velocities`](Self::recv_velocities) and
    /// [`send_sources`](Self::send_sources) it sets the next step's.
    pub fn send_cell_request(&mut self, cells: &[usize]) -> Result<(), ExchangeError> {
        if self.finished {
            return Err(ExchangeError::Order(
                "cell request after the adapters said goodbye",
            ));
        }
        if self.active.is_some() && self.step.is_none() {
            return Err(ExchangeError::Order(
                "a new cell request goes between recv_velocities and send_sources",
            ));
        }
        let split = self.split("cell request", cells)?;
        for (r, link) in self.links.iter_mut().enumerate() {
            link.send(&Message::CellRequest(split.local[r].clone()))
                .map_err(|source| ExchangeError::Link {
                    rank: r as u32,
                    source,
                })?;
        }
        if self.active.is_none() {
            self.active = Some(split);
        } else {
            self.next = Some(split);
        }
        Ok(())
    }

    /// The velocities of the next time step from all ranks, or `None` once
    /// every rank said goodbye (the solver ended normally).
    pub fn recv_velocities(&mut self) -> Result<Option<Velocities>, ExchangeError> {
        if self.finished {
            return Ok(None);
        }
        if self.step.is_some() {
            return Err(ExchangeError::Order(
                "send_sources must answer the previous velocities first",
            ));
        }
        let Some(active) = &self.active else {
            return Err(ExchangeError::Order(
                "send_cell_request must come before the first recv_velocities",
            ));
        };
        let single = self.links.len() == 1;
        let mut out = Velocities {
            time_index: 0,
            time: 0.0,
            dt: 0.0,
            u: vec![[0.0; 3]; if single { 0 } else { active.len }],
        };
        let mut goodbyes = 0;
        let mut final_u = Some(vec![[0.0; 3]; active.len]);
        for (r, link) in self.links.iter_mut().enumerate() {
            let rank = r as u32;
            match link
                .recv("the velocities of the next time step")
                .map_err(|source| ExchangeError::Link { rank, source })?
            {
                Message::Velocities(v) => {
                    if v.u.len() != active.local[r].len() {
                        return Err(ExchangeError::Inconsistent {
                            rank,
                            what: format!(
                                "sent {} velocities for a request of {}",
                                v.u.len(),
                                active.local[r].len()
                            ),
                        });
                    }
                    if r == 0 {
                        (out.time_index, out.time, out.dt) = (v.time_index, v.time, v.dt);
                    } else if v.time_index != out.time_index {
                        return Err(ExchangeError::Inconsistent {
                            rank,
                            what: format!(
                                "is at time step {}, rank 0 at {}",
                                v.time_index, out.time_index
                            ),
                        });
                    }
                    if single {
                        // One rank keeps the request's order: no scatter.
                        out.u = v.u;
                    } else {
                        for (u, &i) in v.u.iter().zip(&active.position[r]) {
                            out.u[i] = *u;
                        }
                    }
                }
                Message::Goodbye { u, .. } => {
                    goodbyes += 1;
                    let want = active.local[r].len();
                    if u.len() == want {
                        if let Some(f) = final_u.as_mut() {
                            for (v, &i) in u.iter().zip(&active.position[r]) {
                                f[i] = *v;
                            }
                        }
                    } else if u.is_empty() {
                        // An adapter that does not send its final velocities.
                        final_u = None;
                    } else {
                        return Err(ExchangeError::Inconsistent {
                            rank,
                            what: format!(
                                "said goodbye with {} velocities for a request of {want}",
                                u.len()
                            ),
                        });
                    }
                }
                Message::Error(message) => return Err(ExchangeError::PeerError { rank, message }),
                m => {
                    return Err(ExchangeError::Unexpected {
                        rank,
                        expected: "velocities",
                        got: m.kind().name(),
                    })
                }
            }
        }
        if goodbyes == self.links.len() {
            self.finished = true;
            self.final_u = final_u;
            return Ok(None);
        }
        if goodbyes > 0 {
            return Err(ExchangeError::Inconsistent {
                rank: 0,
                what: format!(
                    "{goodbyes} of {} ranks said goodbye, the others sent velocities",
                    self.links.len()
                ),
            });
        }
        self.step = Some(out.time_index);
        Ok(Some(out))
    }

    /// Answers the last velocities with this step's penalty terms; cells not
    /// listed get none.
    pub fn send_sources(&mut self, s: &Sources) -> Result<(), ExchangeError> {
        let Some(time_index) = self.step else {
            return Err(ExchangeError::Order("send_sources answers recv_velocities"));
        };
        if s.kappa.len() != s.cells.len() || s.su.len() != s.cells.len() {
            return Err(ExchangeError::Order(
                "Sources needs one kappa and one su per cell",
            ));
        }
        for (i, (&k, su)) in s.kappa.iter().zip(&s.su).enumerate() {
            if !(k >= 0.0 && k.is_finite()) {
                return Err(ExchangeError::BadSource {
                    index: i,
                    cell: s.cells[i],
                    what: format!("kappa = {k} must be finite and >= 0"),
                });
            }
            if !su.iter().all(|x| x.is_finite()) {
                return Err(ExchangeError::BadSource {
                    index: i,
                    cell: s.cells[i],
                    what: format!("su = {su:?} is not finite"),
                });
            }
        }
        let split = self.split("sources", &s.cells)?;
        for (r, link) in self.links.iter_mut().enumerate() {
            let pos = &split.position[r];
            let frame = SourcesFrame {
                time_index,
                cells: split.local[r].clone(),
                kappa: pos.iter().map(|&i| s.kappa[i]).collect(),
                su: pos.iter().map(|&i| s.su[i]).collect(),
            };
            link.send(&Message::Sources(frame))
                .map_err(|source| ExchangeError::Link {
                    rank: r as u32,
                    source,
                })?;
        }
        self.step = None;
        if let Some(next) = self.next.take() {
            self.active = Some(next);
        }
        Ok(())
    }

    /// Tells every rank why the sidecar gives up (best effort); the adapters
    /// stop the solver with this message.
    pub fn send_error(&mut self, message: &str) {
        for link in &mut self.links {
            let _ = link.send(&Message::Error(message.to_string()));
        }
    }

    /// U of the requested cells at the final time (in request order), once
    /// every rank said goodbye with them.
    pub fn final_velocities(&self) -> Option<&[[f64; 3]]> {
        self.final_u.as_deref()
    }

    /// Ends the exchange. Before the adapters said goodbye this tells them
    /// the sidecar stopped, which ends the solver with an error.
    pub fn close(mut self) {
        if !self.finished {
            for link in &mut self.links {
                let _ = link.send(&Message::Goodbye {
                    time: 0.0,
                    u: Vec::new(),
                });
            }
        }
    }
}

/// Owner of each global cell from the ranks' cell maps; every global cell
/// must be owned exactly once.
fn global_owners(hellos: &[Hello]) -> Result<Vec<(u32, u32)>, ExchangeError> {
    let n: u64 = hellos.iter().map(|h| h.n_cells).sum();
    let n = usize::try_from(n).map_err(|_| ExchangeError::Inconsistent {
        rank: 0,
        what: format!("{n} cells do not fit in memory"),
    })?;
    if hellos.len() == 1 && hellos[0].cell_map.is_none() {
        return Ok((0..n as u32).map(|c| (0, c)).collect());
    }
    const NONE: (u32, u32) = (u32::MAX, u32::MAX);
    let mut owner = vec![NONE; n];
    for (r, h) in hellos.iter().enumerate() {
        let rank = r as u32;
        let Some(map) = &h.cell_map else {
            return Err(ExchangeError::Inconsistent {
                rank,
                what: "a decomposed run must send its cellProcAddressing in the hello".into(),
            });
        };
        for (l, &g) in map.iter().enumerate() {
            let slot = owner
                .get_mut(g as usize)
                .ok_or_else(|| ExchangeError::Inconsistent {
                    rank,
                    what: format!(
                        "local cell {l} maps to global cell {g}, but the mesh has {n} cells"
                    ),
                })?;
            if *slot != NONE {
                return Err(ExchangeError::Inconsistent {
                    rank,
                    what: format!("global cell {g} is also owned by rank {}", slot.0),
                });
            }
            *slot = (rank, l as u32);
        }
    }
    Ok(owner)
}

/// This machine's host name, as the adapter reports its own.
pub(crate) fn host_name() -> String {
    let mut buf = [0u8; 256];
    // SAFETY: gethostname writes at most buf.len() bytes.
    if unsafe { libc::gethostname(buf.as_mut_ptr().cast(), buf.len()) } != 0 {
        return String::new();
    }
    let end = buf.iter().position(|&b| b == 0).unwrap_or(buf.len());
    String::from_utf8_lossy(&buf[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sidecar::adapter_peer::AdapterPeer;
    use crate::sidecar::protocol::SourcesFrame;
    use std::path::Path;

    fn params(mode: Mode, dir: &Path, timeout_ms: u64) -> ExchangeParams {
        ExchangeParams {
            mode,
            dir: dir.to_path_buf(),
            timeout: Duration::from_millis(timeout_ms),
        }
    }

    /// Two ranks owning the even and the odd cells of a 6-cell mesh: the
    /// sidecar sees global cells only, in its own order.
    fn two_ranks(mode: Mode) {
        let tmp = tempfile::tempdir().unwrap();
        let p = params(mode, tmp.path(), 10_000);
        Exchange::prepare(&p).unwrap();
        let ranks: Vec<_> = (0..2u32)
            .map(|r| {
                let dir = tmp.path().to_path_buf();
                std::thread::spawn(move || -> Vec<SourcesFrame> {
                    let map: Vec<u32> = (0..3).map(|l| 2 * l + r).collect();
                    // Velocity of a cell = (global id, rank, step).
                    let mut peer = AdapterPeer::connect(
                        mode,
                        &dir,
                        r,
                        2,
                        3,
                        Some(map.clone()),
                        Duration::from_secs(10),
                    )
                    .unwrap();
                    let mut got = Vec::new();
                    for step in 1..=2u64 {
                        let u: Vec<[f64; 3]> = map
                            .iter()
                            .map(|&g| [g as f64, r as f64, step as f64])
                            .collect();
                        got.push(peer.step(step, step as f64 * 0.1, 0.1, &u).unwrap());
                    }
                    let u: Vec<[f64; 3]> = map.iter().map(|&g| [g as f64, r as f64, 3.0]).collect();
                    peer.goodbye(0.2, &u).unwrap();
                    got
                })
            })
            .collect();
        let mut ex = Exchange::connect(&p).unwrap();
        assert_eq!(
            ex.mesh(),
            &MeshInfo {
                n_cells: 6,
                n_ranks: 2,
                start_time: 0.0
            }
        );
        ex.send_cell_request(&[5, 0, 3]).unwrap();
        let v = ex.recv_velocities().unwrap().unwrap();
        assert_eq!((v.time_index, v.dt), (1, 0.1));
        assert_eq!(v.u, vec![[5.0, 1.0, 1.0], [0.0, 0.0, 1.0], [3.0, 1.0, 1.0]]);
        // The next request (cell 2 only) applies from step 2 on.
        ex.send_cell_request(&[2]).unwrap();
        ex.send_sources(&Sources {
            cells: vec![1, 4],
            kappa: vec![1.0, 2.0],
            su: vec![[0.5, 0.0, 0.0], [0.0, 0.0, 3.0]],
        })
        .unwrap();
        let v = ex.recv_velocities().unwrap().unwrap();
        assert_eq!(v.u, vec![[2.0, 0.0, 2.0]]);
        ex.send_sources(&Sources::default()).unwrap();
        assert_eq!(ex.recv_velocities().unwrap(), None);
        // The goodbyes carry U of the active request at the final time.
        assert_eq!(ex.final_velocities(), Some(&[[2.0, 0.0, 3.0]][..]));
        ex.close();
        let r: Vec<Vec<SourcesFrame>> = ranks.into_iter().map(|h| h.join().unwrap()).collect();
        // Global 4 is rank 0's local 2; global 1 is rank 1's local 0.
        assert_eq!(
            r[0][0],
            SourcesFrame {
                time_index: 1,
                cells: vec![2],
                kappa: vec![2.0],
                su: vec![[0.0, 0.0, 3.0]]
            }
        );
        assert_eq!(
            r[1][0],
            SourcesFrame {
                time_index: 1,
                cells: vec![0],
                kappa: vec![1.0],
                su: vec![[0.5, 0.0, 0.0]]
            }
        );
        assert!(r[0][1].cells.is_empty() && r[1][1].cells.is_empty());
    }

    #[test]
    fn two_ranks_pipe() {
        two_ranks(Mode::Pipe);
    }

    #[test]
    fn two_ranks_file() {
        two_ranks(Mode::File);
    }

    /// Runs a sidecar against one adapter thread doing `adapter`.
    fn against(
        mode: Mode,
        timeout_ms: u64,
        adapter: impl FnOnce(AdapterPeer) + Send + 'static,
    ) -> Result<Option<Velocities>, ExchangeError> {
        let tmp = tempfile::tempdir().unwrap();
        let p = params(mode, tmp.path(), timeout_ms);
        let dir = tmp.path().to_path_buf();
        let h = std::thread::spawn(move || {
            adapter(
                AdapterPeer::connect(mode, &dir, 0, 1, 4, None, Duration::from_secs(10)).unwrap(),
            )
        });
        let mut ex = Exchange::connect(&p).unwrap();
        ex.send_cell_request(&[0, 1]).unwrap();
        let r = ex.recv_velocities();
        h.join().unwrap();
        r
    }

    #[test]
    fn a_vanished_adapter_is_an_error_not_a_hang() {
        // Pipe: closing the FIFO is seen at once (a crash closes it too).
        let e = against(Mode::Pipe, 60_000, drop).unwrap_err();
        assert!(
            matches!(
                e,
                ExchangeError::Link {
                    rank: 0,
                    source: LinkError::Closed { .. }
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string().contains("closed") && e.to_string().contains("a2s.fifo"),
            "{e}"
        );
        // File mode: the same process is still alive, so the timeout ends it.
        let e = against(Mode::File, 300, drop).unwrap_err();
        assert!(
            matches!(
                e,
                ExchangeError::Link {
                    source: LinkError::Timeout { .. },
                    ..
                }
            ),
            "{e}"
        );
        assert!(
            e.to_string()
                .contains("timed out after 300ms waiting for the velocities"),
            "{e}"
        );
    }

    #[test]
    fn the_adapters_error_text_reaches_the_sidecar() {
        let e = against(Mode::Pipe, 10_000, |mut p| {
            p.link_for_tests()
                .send(&Message::Error("U has no cell 9".into()))
                .unwrap();
        })
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            "rank 0: the adapter reported: U has no cell 9"
        );
    }

    #[test]
    fn misuse_and_bad_input_are_refused_before_sending() {
        let tmp = tempfile::tempdir().unwrap();
        let p = params(Mode::Pipe, tmp.path(), 10_000);
        let dir = tmp.path().to_path_buf();
        let h = std::thread::spawn(move || {
            let mut peer =
                AdapterPeer::connect(Mode::Pipe, &dir, 0, 1, 4, None, Duration::from_secs(10))
                    .unwrap();
            let s = peer.step(1, 0.1, 0.1, &[[1.0; 3]; 4]).unwrap();
            assert_eq!(s.kappa, vec![3.0]);
            peer.goodbye(0.1, &[]).unwrap();
        });
        let mut ex = Exchange::connect(&p).unwrap();
        assert!(matches!(ex.recv_velocities(), Err(ExchangeError::Order(_))));
        let e = ex.send_cell_request(&[1, 4]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "cell request entry 1: cell 4 is outside the mesh of 4 cells"
        );
        ex.send_cell_request(&[3]).unwrap();
        assert!(matches!(
            ex.send_sources(&Sources::default()),
            Err(ExchangeError::Order(_))
        ));
        ex.recv_velocities().unwrap().unwrap();
        let bad = |kappa: f64, su: f64| Sources {
            cells: vec![2],
            kappa: vec![kappa],
            su: vec![[su, 0.0, 0.0]],
        };
        assert!(matches!(
            ex.send_sources(&bad(-1.0, 0.0)),
            Err(ExchangeError::BadSource {
                index: 0,
                cell: 2,
                ..
            })
        ));
        assert!(matches!(
            ex.send_sources(&bad(f64::NAN, 0.0)),
            Err(ExchangeError::BadSource { .. })
        ));
        assert!(matches!(
            ex.send_sources(&bad(1.0, f64::INFINITY)),
            Err(ExchangeError::BadSource { .. })
        ));
        ex.send_sources(&bad(3.0, 0.0)).unwrap();
        assert_eq!(ex.recv_velocities().unwrap(), None);
        h.join().unwrap();
    }

    #[test]
    fn cell_maps_must_partition_the_mesh() {
        let hello = |rank: u32, map: Vec<u32>| Hello {
            role: Role::Adapter,
            rank,
            n_ranks: 2,
            pid: 1,
            n_cells: map.len() as u64,
            time: 0.0,
            host: String::new(),
            cell_map: Some(map),
        };
        assert_eq!(
            global_owners(&[hello(0, vec![1, 3]), hello(1, vec![2, 0])]).unwrap(),
            vec![(1, 1), (0, 0), (1, 0), (0, 1)]
        );
        let e = global_owners(&[hello(0, vec![1, 3]), hello(1, vec![3, 0])]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "rank 1: global cell 3 is also owned by rank 0"
        );
        let e = global_owners(&[hello(0, vec![1, 4]), hello(1, vec![2, 0])]).unwrap_err();
        assert!(
            e.to_string()
                .contains("maps to global cell 4, but the mesh has 4 cells"),
            "{e}"
        );
    }

    /// A file-mode hello left by a dead adapter is skipped, and this run's
    /// hello (sequence 0 again) is taken.
    #[test]
    fn stale_file_hello_of_a_dead_adapter_is_skipped() {
        let tmp = tempfile::tempdir().unwrap();
        let rank0 = rank_dir(tmp.path(), 0);
        std::fs::create_dir_all(&rank0).unwrap();
        let mut dead = std::process::Command::new("true").spawn().unwrap();
        let dead_pid = dead.id();
        dead.wait().unwrap();
        let stale = Message::Hello(Hello {
            role: Role::Adapter,
            rank: 0,
            n_ranks: 1,
            pid: dead_pid,
            n_cells: 99,
            time: 0.0,
            host: host_name(),
            cell_map: None,
        });
        std::fs::write(rank0.join("a2s.00000000"), stale.encode()).unwrap();
        let p = params(Mode::File, tmp.path(), 10_000);
        let sidecar = std::thread::spawn(move || Exchange::connect(&p).map(|e| e.mesh().n_cells));
        // Let the sidecar find and drop the stale hello first.
        while rank0.join("a2s.00000000").exists() {
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(Duration::from_millis(20));
        let dir = tmp.path().to_path_buf();
        let adapter = std::thread::spawn(move || {
            AdapterPeer::connect(Mode::File, &dir, 0, 1, 7, None, Duration::from_millis(300))
                .map(|_| ())
        });
        assert_eq!(sidecar.join().unwrap().unwrap(), 7);
        // The adapter then waits for a cell request that never comes: the
        // sidecar's Exchange was dropped, its pid lives on, so it times out.
        assert!(adapter.join().unwrap().is_err());
    }

    #[test]
    fn params_from_json_refuse_typos_and_bad_timeouts() {
        let p: ExchangeParams =
            serde_json::from_str(r#"{"mode": "file", "timeout": 2.5}"#).unwrap();
        assert_eq!(
            p,
            ExchangeParams {
                mode: Mode::File,
                dir: PathBuf::from("fbi-exchange"),
                timeout: Duration::from_millis(2500)
            }
        );
        let e = serde_json::from_str::<ExchangeParams>(r#"{"timout": 2}"#).unwrap_err();
        assert!(e.to_string().contains("unknown field `timout`"), "{e}");
        for t in ["0", "-1"] {
            let e = serde_json::from_str::<ExchangeParams>(&format!(r#"{{"timeout": {t}}}"#))
                .unwrap_err();
            assert!(
                e.to_string()
                    .contains("timeout must be a positive number of seconds"),
                "{e}"
            );
        }
    }
}
