//! Frames of the fbi exchange protocol, version [`VERSION`]
//! (docs/exchange-protocol.md; the C++ twin is
//! adapters/openfoam/src/fbiExchange.C).
//!
//! A frame is a 16-byte header — magic `"FBIX"`, version u16, kind u16,
//! payload length u64 — then the payload. Everything is little-endian, with
//! no padding. Decoding checks every length before it allocates, so a corrupt
//! or hostile frame is an error, never a panic or a huge allocation.

use thiserror::Error;

/// `"FBIX"` read as a little-endian u32.
pub const MAGIC: u32 = u32::from_le_bytes(*b"FBIX");
/// Protocol version spoken by this build (and by the adapter it ships with).
pub const VERSION: u16 = 1;
/// Bytes in a frame header.
pub const HEADER_BYTES: usize = 16;
/// Largest payload accepted (16 GiB): a corrupt length must not allocate the machine.
pub const MAX_PAYLOAD: u64 = 1 << 34;

/// Frame kinds (the header's `kind` field).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u16)]
pub enum Kind {
    Hello = 1,
    CellRequest = 2,
    Velocities = 3,
    Sources = 4,
    Error = 5,
    Goodbye = 6,
}

impl Kind {
    fn from_u16(k: u16) -> Option<Kind> {
        Some(match k {
            1 => Kind::Hello,
            2 => Kind::CellRequest,
            3 => Kind::Velocities,
            4 => Kind::Sources,
            5 => Kind::Error,
            6 => Kind::Goodbye,
            _ => return None,
        })
    }

    pub fn name(self) -> &'static str {
        match self {
            Kind::Hello => "hello",
            Kind::CellRequest => "cell request",
            Kind::Velocities => "velocities",
            Kind::Sources => "sources",
            Kind::Error => "error",
            Kind::Goodbye => "goodbye",
        }
    }
}

/// Which end of a link a hello comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum Role {
    /// The fvOption inside one OpenFOAM rank.
    Adapter = 1,
    /// The fbi beam sidecar.
    Sidecar = 2,
}

/// The first frame each side sends on a link.
#[derive(Clone, Debug, PartialEq)]
pub struct Hello {
    pub role: Role,
    /// MPI rank of the adapter this link serves (0 in serial runs).
    pub rank: u32,
    /// Number of MPI ranks of the solver run (1 in serial runs).
    pub n_ranks: u32,
    /// Process id of the sender, for liveness checks on the same host.
    pub pid: u32,
    /// Cells of this rank's mesh (the sidecar sends 0).
    pub n_cells: u64,
    /// Solver start time [s] (the sidecar sends 0).
    pub time: f64,
    /// Host name of the sender: pids are only compared on the same host.
    pub host: String,
    /// Global (undecomposed) cell index of each local cell; `None` means the
    /// identity, as in serial runs.
    pub cell_map: Option<Vec<u32>>,
}

/// Cell velocities of one time step, in the order of the active request.
#[derive(Clone, Debug, PartialEq)]
pub struct VelocitiesFrame {
    /// OpenFOAM's time index of the step being solved.
    pub time_index: u64,
    /// Time [s] at the end of the step being solved.
    pub time: f64,
    /// Time step [s].
    pub dt: f64,
    /// Cell velocities [m/s] at the start of the step.
    pub u: Vec<[f64; 3]>,
}

/// Penalty terms of one time step for a list of local cells.
#[derive(Clone, Debug, PartialEq)]
pub struct SourcesFrame {
    /// Must match the velocities this answers.
    pub time_index: u64,
    /// Local cell indices; a cell listed twice accumulates.
    pub cells: Vec<u32>,
    /// Implicit coefficients kappa_c >= 0 [1/s].
    pub kappa: Vec<f64>,
    /// Explicit sources su_c [m/s^2].
    pub su: Vec<[f64; 3]>,
}

/// One decoded frame.
#[derive(Clone, Debug, PartialEq)]
pub enum Message {
    Hello(Hello),
    /// Local cells whose velocities the adapter sends from now on.
    CellRequest(Vec<u32>),
    Velocities(VelocitiesFrame),
    Sources(SourcesFrame),
    /// The sender gives up; the text says why.
    Error(String),
    /// Orderly end; the adapter sends its final time and U of the
    /// requested cells at that time (in request order; empty from the
    /// sidecar, and from adapters older than this field).
    Goodbye {
        time: f64,
        u: Vec<[f64; 3]>,
    },
}

/// A frame that cannot be decoded.
#[derive(Debug, Error, PartialEq)]
pub enum ProtocolError {
    #[error("not an fbi exchange frame (magic {found:#010x}, expected {MAGIC:#010x})")]
    BadMagic { found: u32 },
    #[error("protocol version mismatch: this side speaks {ours}, the peer {theirs}; rebuild the adapter (adapters/openfoam/install.sh) or the sidecar")]
    Version { ours: u16, theirs: u16 },
    #[error("unknown frame kind {0}")]
    UnknownKind(u16),
    #[error("frame payload of {0} bytes exceeds the limit of {MAX_PAYLOAD}")]
    TooLong(u64),
    #[error("truncated {kind} frame: {needed} bytes needed at offset {offset}, {left} left")]
    Truncated {
        kind: &'static str,
        offset: usize,
        needed: u64,
        left: usize,
    },
    #[error("{kind} frame has {extra} trailing bytes")]
    Trailing { kind: &'static str, extra: usize },
    #[error("{kind} frame: {what}")]
    Invalid { kind: &'static str, what: String },
}

/// A checked frame header.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    pub kind: Kind,
    pub len: u64,
}

/// Checks magic, version, kind and length of a header.
pub fn parse_header(h: &[u8; HEADER_BYTES]) -> Result<Header, ProtocolError> {
    let magic = u32::from_le_bytes([h[0], h[1], h[2], h[3]]);
    if magic != MAGIC {
        return Err(ProtocolError::BadMagic { found: magic });
    }
    let version = u16::from_le_bytes([h[4], h[5]]);
    if version != VERSION {
        return Err(ProtocolError::Version {
            ours: VERSION,
            theirs: version,
        });
    }
    let k = u16::from_le_bytes([h[6], h[7]]);
    let kind = Kind::from_u16(k).ok_or(ProtocolError::UnknownKind(k))?;
    let len = u64::from_le_bytes(h[8..16].try_into().expect("8 bytes"));
    if len > MAX_PAYLOAD {
        return Err(ProtocolError::TooLong(len));
    }
    Ok(Header { kind, len })
}

/// Appends little-endian values to a frame being built.
struct Put(Vec<u8>);

impl Put {
    fn new(kind: Kind, payload: usize) -> Put {
        let mut b = Vec::with_capacity(HEADER_BYTES + payload);
        b.extend_from_slice(&MAGIC.to_le_bytes());
        b.extend_from_slice(&VERSION.to_le_bytes());
        b.extend_from_slice(&(kind as u16).to_le_bytes());
        b.extend_from_slice(&0u64.to_le_bytes());
        Put(b)
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32);
        self.0.extend_from_slice(s.as_bytes());
    }
    /// Appends `v` as `W`-byte little-endian items: one resize, then plain
    /// copies the compiler turns into a memcpy on little-endian machines.
    fn items<T: Copy, const W: usize>(&mut self, v: &[T], le: impl Fn(T) -> [u8; W]) {
        let start = self.0.len();
        self.0.resize(start + W * v.len(), 0);
        for (dst, &x) in self.0[start..].chunks_exact_mut(W).zip(v) {
            dst.copy_from_slice(&le(x));
        }
    }
    fn u32s(&mut self, v: &[u32]) {
        self.items(v, u32::to_le_bytes);
    }
    fn f64s(&mut self, v: &[f64]) {
        self.items(v, f64::to_le_bytes);
    }
    fn vecs(&mut self, v: &[[f64; 3]]) {
        self.f64s(v.as_flattened());
    }
    fn finish(mut self) -> Vec<u8> {
        let len = (self.0.len() - HEADER_BYTES) as u64;
        self.0[8..16].copy_from_slice(&len.to_le_bytes());
        self.0
    }
}

/// Reads little-endian values from a payload, checking each length.
struct Get<'a> {
    kind: &'static str,
    b: &'a [u8],
    at: usize,
}

impl<'a> Get<'a> {
    fn take(&mut self, n: u64) -> Result<&'a [u8], ProtocolError> {
        let left = self.b.len() - self.at;
        if n > left as u64 {
            return Err(ProtocolError::Truncated {
                kind: self.kind,
                offset: self.at,
                needed: n,
                left,
            });
        }
        let s = &self.b[self.at..self.at + n as usize];
        self.at += n as usize;
        Ok(s)
    }
    fn u32(&mut self) -> Result<u32, ProtocolError> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().expect("4 bytes"),
        ))
    }
    fn u64(&mut self) -> Result<u64, ProtocolError> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn f64(&mut self) -> Result<f64, ProtocolError> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn string(&mut self) -> Result<String, ProtocolError> {
        let n = self.u32()?;
        let bytes = self.take(n as u64)?;
        String::from_utf8(bytes.to_vec()).map_err(|_| ProtocolError::Invalid {
            kind: self.kind,
            what: "string is not UTF-8".into(),
        })
    }
    /// A u64 count of items of `item` bytes each that must fit in what is left.
    fn count(&mut self, item: u64) -> Result<usize, ProtocolError> {
        let n = self.u64()?;
        let left = (self.b.len() - self.at) as u64;
        if n > left / item {
            return Err(ProtocolError::Truncated {
                kind: self.kind,
                offset: self.at,
                needed: n.saturating_mul(item),
                left: left as usize,
            });
        }
        Ok(n as usize)
    }
    fn u32s(&mut self, n: usize) -> Result<Vec<u32>, ProtocolError> {
        let s = self.take(4 * n as u64)?;
        Ok(s.chunks_exact(4)
            .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
            .collect())
    }
    fn f64s(&mut self, n: usize) -> Result<Vec<f64>, ProtocolError> {
        let s = self.take(8 * n as u64)?;
        Ok(s.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }
    fn vecs(&mut self, n: usize) -> Result<Vec<[f64; 3]>, ProtocolError> {
        let s = self.take(24 * n as u64)?;
        Ok(s.chunks_exact(24)
            .map(|c| {
                let f =
                    |i: usize| f64::from_le_bytes(c[8 * i..8 * i + 8].try_into().expect("8 bytes"));
                [f(0), f(1), f(2)]
            })
            .collect())
    }
    fn end(&self) -> Result<(), ProtocolError> {
        let extra = self.b.len() - self.at;
        if extra != 0 {
            return Err(ProtocolError::Trailing {
                kind: self.kind,
                extra,
            });
        }
        Ok(())
    }
}

impl Message {
    pub fn kind(&self) -> Kind {
        match self {
            Message::Hello(_) => Kind::Hello,
            Message::CellRequest(_) => Kind::CellRequest,
            Message::Velocities(_) => Kind::Velocities,
            Message::Sources(_) => Kind::Sources,
            Message::Error(_) => Kind::Error,
            Message::Goodbye { .. } => Kind::Goodbye,
        }
    }

    /// The complete frame: header and payload.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            Message::Hello(h) => {
                let map = h.cell_map.as_deref().unwrap_or(&[]);
                let mut p = Put::new(Kind::Hello, 44 + h.host.len() + 4 * map.len());
                p.u32(h.role as u32);
                p.u32(h.rank);
                p.u32(h.n_ranks);
                p.u32(h.pid);
                p.u64(h.n_cells);
                p.f64(h.time);
                p.string(&h.host);
                p.u32(u32::from(h.cell_map.is_some()));
                p.u32s(map);
                p.finish()
            }
            Message::CellRequest(cells) => {
                let mut p = Put::new(Kind::CellRequest, 8 + 4 * cells.len());
                p.u64(cells.len() as u64);
                p.u32s(cells);
                p.finish()
            }
            Message::Velocities(v) => {
                let mut p = Put::new(Kind::Velocities, 32 + 24 * v.u.len());
                p.u64(v.time_index);
                p.f64(v.time);
                p.f64(v.dt);
                p.u64(v.u.len() as u64);
                p.vecs(&v.u);
                p.finish()
            }
            Message::Sources(s) => {
                let mut p = Put::new(Kind::Sources, 16 + 36 * s.cells.len());
                p.u64(s.time_index);
                p.u64(s.cells.len() as u64);
                p.u32s(&s.cells);
                p.f64s(&s.kappa);
                p.vecs(&s.su);
                p.finish()
            }
            Message::Error(text) => {
                let mut p = Put::new(Kind::Error, 4 + text.len());
                p.string(text);
                p.finish()
            }
            Message::Goodbye { time, u } => {
                let mut p = Put::new(Kind::Goodbye, 8 + if u.is_empty() { 0 } else { 8 + 24 * u.len() });
                p.f64(*time);
                if !u.is_empty() {
                    p.u64(u.len() as u64);
                    p.vecs(u);
                }
                p.finish()
            }
        }
    }

    /// Decodes a payload of the kind named by its (already checked) header.
    pub fn decode(kind: Kind, payload: &[u8]) -> Result<Message, ProtocolError> {
        let mut g = Get {
            kind: kind.name(),
            b: payload,
            at: 0,
        };
        let m = match kind {
            Kind::Hello => {
                let role = match g.u32()? {
                    1 => Role::Adapter,
                    2 => Role::Sidecar,
                    r => {
                        return Err(ProtocolError::Invalid {
                            kind: "hello",
                            what: format!("unknown role {r}"),
                        })
                    }
                };
                let rank = g.u32()?;
                let n_ranks = g.u32()?;
                let pid = g.u32()?;
                let n_cells = g.u64()?;
                let time = g.f64()?;
                let host = g.string()?;
                let cell_map = match g.u32()? {
                    0 => None,
                    1 => {
                        let n = usize::try_from(n_cells)
                            .map_err(|_| ProtocolError::TooLong(n_cells))?;
                        Some(g.u32s(n)?)
                    }
                    k => {
                        return Err(ProtocolError::Invalid {
                            kind: "hello",
                            what: format!("unknown cell map kind {k}"),
                        })
                    }
                };
                Message::Hello(Hello {
                    role,
                    rank,
                    n_ranks,
                    pid,
                    n_cells,
                    time,
                    host,
                    cell_map,
                })
            }
            Kind::CellRequest => {
                let n = g.count(4)?;
                Message::CellRequest(g.u32s(n)?)
            }
            Kind::Velocities => {
                let time_index = g.u64()?;
                let time = g.f64()?;
                let dt = g.f64()?;
                let n = g.count(24)?;
                Message::Velocities(VelocitiesFrame {
                    time_index,
                    time,
                    dt,
                    u: g.vecs(n)?,
                })
            }
            Kind::Sources => {
                let time_index = g.u64()?;
                let n = g.count(36)?;
                let cells = g.u32s(n)?;
                let kappa = g.f64s(n)?;
                let su = g.vecs(n)?;
                Message::Sources(SourcesFrame {
                    time_index,
                    cells,
                    kappa,
                    su,
                })
            }
            Kind::Error => Message::Error(g.string()?),
            Kind::Goodbye => {
                let time = g.f64()?;
                let u = if g.at == g.b.len() {
                    Vec::new()
                } else {
                    let n = g.count(24)?;
                    g.vecs(n)?
                };
                Message::Goodbye { time, u }
            }
        };
        g.end()?;
        Ok(m)
    }

    /// Decodes a complete frame (header and payload), as stored in file mode.
    pub fn decode_frame(frame: &[u8]) -> Result<Message, ProtocolError> {
        let head: &[u8; HEADER_BYTES] = frame
            .get(..HEADER_BYTES)
            .and_then(|h| h.try_into().ok())
            .ok_or(ProtocolError::Truncated {
            kind: "frame header",
            offset: 0,
            needed: HEADER_BYTES as u64,
            left: frame.len(),
        })?;
        let h = parse_header(head)?;
        let payload = &frame[HEADER_BYTES..];
        if payload.len() as u64 != h.len {
            return Err(ProtocolError::Invalid {
                kind: h.kind.name(),
                what: format!(
                    "header announces {} payload bytes, the frame holds {}",
                    h.len,
                    payload.len()
                ),
            });
        }
        Message::decode(h.kind, payload)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn roundtrip(m: Message) {
        let bytes = m.encode();
        assert_eq!(Message::decode_frame(&bytes).unwrap(), m);
    }

    #[test]
    fn every_kind_roundtrips() {
        roundtrip(Message::Hello(Hello {
            role: Role::Adapter,
            rank: 1,
            n_ranks: 2,
            pid: 4242,
            n_cells: 3,
            time: 0.25,
            host: "node-ä".into(),
            cell_map: Some(vec![7, 3, 5]),
        }));
        roundtrip(Message::Hello(Hello {
            role: Role::Sidecar,
            rank: 0,
            n_ranks: 1,
            pid: 1,
            n_cells: 0,
            time: 0.0,
            host: String::new(),
            cell_map: None,
        }));
        roundtrip(Message::CellRequest(vec![0, 9, 4_000_000_000]));
        roundtrip(Message::CellRequest(vec![]));
        roundtrip(Message::Velocities(VelocitiesFrame {
            time_index: 12,
            time: 0.12,
            dt: 0.01,
            u: vec![[1.0, -2.0, 3.5], [f64::MIN_POSITIVE, 0.0, -0.0]],
        }));
        roundtrip(Message::Sources(SourcesFrame {
            time_index: 12,
            cells: vec![4, 4],
            kappa: vec![1e4, 0.0],
            su: vec![[1.0, 2.0, 3.0], [0.0, 0.0, 1e-300]],
        }));
        roundtrip(Message::Error("sidecar: beam solver diverged".into()));
        roundtrip(Message::Goodbye { time: 2.5, u: Vec::new() });
        roundtrip(Message::Goodbye {
            time: 2.5,
            u: vec![[1.0, 0.5, -2.0], [0.0, 1e-300, 3.0]],
        });
    }

    /// The layout in docs/exchange-protocol.md, byte for byte.
    #[test]
    fn goodbye_layout_matches_the_spec() {
        let b = Message::Goodbye { time: 1.0, u: Vec::new() }.encode();
        let mut want = b"FBIX".to_vec();
        want.extend_from_slice(&[1, 0, 6, 0, 8, 0, 0, 0, 0, 0, 0, 0]);
        want.extend_from_slice(&1.0f64.to_le_bytes());
        assert_eq!(b, want);
        let r = Message::CellRequest(vec![5]).encode();
        assert_eq!(&r[16..], &[1, 0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0]);
    }

    #[test]
    fn bad_headers_are_named() {
        let mut b = Message::Goodbye { time: 1.0, u: Vec::new() }.encode();
        b[4] = 2;
        assert_eq!(
            Message::decode_frame(&b),
            Err(ProtocolError::Version { ours: 1, theirs: 2 })
        );
        b[4] = 1;
        b[0] = b'G';
        assert!(matches!(
            Message::decode_frame(&b),
            Err(ProtocolError::BadMagic { .. })
        ));
        b[0] = b'F';
        b[6] = 99;
        assert_eq!(
            Message::decode_frame(&b),
            Err(ProtocolError::UnknownKind(99))
        );
        b[6] = 6;
        b[15] = 0xff;
        assert!(matches!(
            Message::decode_frame(&b),
            Err(ProtocolError::TooLong(_))
        ));
    }

    #[test]
    fn corrupt_counts_do_not_allocate_or_panic() {
        // A velocities frame announcing 2^60 cells in a 40-byte payload.
        let mut b = Message::Velocities(VelocitiesFrame {
            time_index: 0,
            time: 0.0,
            dt: 0.0,
            u: vec![[0.0; 3]],
        })
        .encode();
        b[16 + 24..16 + 32].copy_from_slice(&(1u64 << 60).to_le_bytes());
        assert!(matches!(
            Message::decode_frame(&b),
            Err(ProtocolError::Truncated {
                kind: "velocities",
                ..
            })
        ));
        // Truncated everywhere: never a panic.
        let full = Message::Sources(SourcesFrame {
            time_index: 3,
            cells: vec![1, 2],
            kappa: vec![1.0, 2.0],
            su: vec![[0.0; 3]; 2],
        })
        .encode();
        for cut in 0..full.len() {
            let mut f = full[..cut].to_vec();
            if f.len() >= HEADER_BYTES {
                let len = (f.len() - HEADER_BYTES) as u64;
                f[8..16].copy_from_slice(&len.to_le_bytes());
            }
            assert!(Message::decode_frame(&f).is_err(), "cut at {cut}");
        }
        let mut extra = full.clone();
        extra.push(0);
        extra[8..16].copy_from_slice(&((full.len() - HEADER_BYTES + 1) as u64).to_le_bytes());
        assert_eq!(
            Message::decode_frame(&extra),
            Err(ProtocolError::Trailing {
                kind: "sources",
                extra: 1
            })
        );
    }
}
