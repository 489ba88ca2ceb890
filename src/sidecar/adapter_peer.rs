//! The adapter's half of the protocol in Rust: a stand-in for the C++
//! fvOption (adapters/openfoam/src/fbiMomentumSource.C), step for step the
//! same frames in the same order. `fbi bench exchange` and the tests use it
//! to drive an [`Exchange`](super::Exchange) without OpenFOAM.

use std::path::Path;
use std::time::Duration;

use super::exchange::{host_name, ExchangeError};
use super::link::{Link, Mode, Side};
use super::protocol::{Hello, Message, Role, SourcesFrame, VelocitiesFrame};

/// One rank's adapter.
pub struct AdapterPeer {
    link: Link,
    rank: u32,
    request: Vec<u32>,
}

impl AdapterPeer {
    /// Connects rank `rank` of `n_ranks` with `n_cells` local cells (global
    /// ids in `cell_map`, `None` = identity) and waits for the sidecar's
    /// hello and first cell request.
    pub fn connect(
        mode: Mode,
        dir: &Path,
        rank: u32,
        n_ranks: u32,
        n_cells: usize,
        cell_map: Option<Vec<u32>>,
        timeout: Duration,
    ) -> Result<AdapterPeer, ExchangeError> {
        let err = |source| ExchangeError::Link { rank, source };
        let mut link = Link::open(mode, dir, rank, Side::Adapter, timeout).map_err(err)?;
        link.send(&Message::Hello(Hello {
            role: Role::Adapter,
            rank,
            n_ranks,
            pid: std::process::id(),
            n_cells: n_cells as u64,
            time: 0.0,
            host: host_name(),
            cell_map,
        }))
        .map_err(err)?;
        match link.recv("the sidecar's hello").map_err(err)? {
            Message::Hello(h) if h.role == Role::Sidecar => {
                link.set_peer_pid((h.host == host_name()).then_some(h.pid))
            }
            m => {
                return Err(ExchangeError::Unexpected {
                    rank,
                    expected: "the sidecar's hello",
                    got: m.kind().name(),
                })
            }
        }
        let request = match link.recv("the sidecar's first cell request").map_err(err)? {
            Message::CellRequest(c) => c,
            Message::Error(message) => return Err(ExchangeError::PeerError { rank, message }),
            m => {
                return Err(ExchangeError::Unexpected {
                    rank,
                    expected: "a cell request",
                    got: m.kind().name(),
                })
            }
        };
        Ok(AdapterPeer {
            link,
            rank,
            request,
        })
    }

    /// Local cells whose velocities the next step sends.
    pub fn request(&self) -> &[u32] {
        &self.request
    }

    /// One step: sends the requested cells' velocities taken from `u` (all
    /// local cells), returns the sources; a cell request that came first
    /// takes effect from the next step.
    pub fn step(
        &mut self,
        time_index: u64,
        time: f64,
        dt: f64,
        u: &[[f64; 3]],
    ) -> Result<SourcesFrame, ExchangeError> {
        let rank = self.rank;
        let err = |source| ExchangeError::Link { rank, source };
        let v = VelocitiesFrame {
            time_index,
            time,
            dt,
            u: self.request.iter().map(|&c| u[c as usize]).collect(),
        };
        self.link.send(&Message::Velocities(v)).map_err(err)?;
        let mut next = None;
        loop {
            match self
                .link
                .recv("the sources of this time step")
                .map_err(err)?
            {
                Message::Sources(s) => {
                    if s.time_index != time_index {
                        return Err(ExchangeError::Inconsistent {
                            rank,
                            what: format!("sources for step {} at step {time_index}", s.time_index),
                        });
                    }
                    if let Some(n) = next {
                        self.request = n;
                    }
                    return Ok(s);
                }
                Message::CellRequest(c) => next = Some(c),
                Message::Error(message) => return Err(ExchangeError::PeerError { rank, message }),
                m => {
                    return Err(ExchangeError::Unexpected {
                        rank,
                        expected: "sources",
                        got: m.kind().name(),
                    })
                }
            }
        }
    }

    #[cfg(test)]
    pub(crate) fn link_for_tests(&mut self) -> &mut Link {
        &mut self.link
    }

    /// The normal end of a run, with U at `time` of the requested cells
    /// taken from `u` (all local cells), as the adapter sends it; an empty
    /// `u` sends none, as adapters before that field did.
    pub fn goodbye(mut self, time: f64, u: &[[f64; 3]]) -> Result<(), ExchangeError> {
        let rank = self.rank;
        let u = if u.is_empty() {
            Vec::new()
        } else {
            self.request.iter().map(|&c| u[c as usize]).collect()
        };
        self.link
            .send(&Message::Goodbye { time, u })
            .map_err(|source| ExchangeError::Link { rank, source })
    }
}
