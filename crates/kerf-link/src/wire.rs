//! Frame bodies: the byte layout of every kerf-link message.
//!
//! A body is a type byte followed by the message's fields, little-endian,
//! with unsigned LEB128 varints where `docs/kerf-link.md` says so. The frame
//! layer (`frame`) adds the CRC and the COBS delimiting. Decoding checks every
//! length and refuses trailing bytes: a body that passed its CRC but does not
//! parse means a broken sender, and is reported as [`LinkError::Malformed`].

use crate::error::LinkError;
use kerf_rt::MAX_AXES;

/// The newest protocol version this crate speaks: 2 added the probe input
/// (EVENT kind 6, PROBE_REQ / PROBE) and the input query (INPUT_REQ /
/// INPUTS).
pub const VERSION: u8 = 2;

/// The oldest version this crate still speaks (a board of version 1 streams
/// as before; probing and input reads are refused on it).
pub const VERSION_MIN: u8 = 1;

/// The version that brought the probe input and the input query.
pub const VERSION_PROBE: u8 = 2;

/// Digital inputs an INPUTS answer carries at most (a u32 bit mask).
pub const MAX_DIGITAL_INPUTS: u8 = 32;

/// Analog inputs an INPUTS answer carries at most.
pub const MAX_ANALOG_INPUTS: u8 = 8;

/// Message type bytes, host to board.
pub mod host_type {
    pub const HELLO: u8 = 0x01;
    pub const CONFIG: u8 = 0x02;
    pub const START: u8 = 0x03;
    pub const DATA: u8 = 0x10;
    pub const EVENT: u8 = 0x11;
    pub const END: u8 = 0x12;
    pub const HOLD: u8 = 0x20;
    pub const RESUME: u8 = 0x21;
    pub const ABORT: u8 = 0x22;
    pub const STATUS_REQ: u8 = 0x23;
    /// Version 2.
    pub const PROBE_REQ: u8 = 0x24;
    /// Version 2.
    pub const INPUT_REQ: u8 = 0x25;
}

/// Message type bytes, board to host.
pub mod board_type {
    pub const CAPS: u8 = 0x81;
    pub const CONFIG_ACK: u8 = 0x82;
    pub const START_ACK: u8 = 0x83;
    pub const ACK: u8 = 0x90;
    pub const NAK: u8 = 0x91;
    pub const STATUS: u8 = 0xA0;
    /// Version 2.
    pub const INPUTS: u8 = 0x84;
    /// Version 2.
    pub const PROBE: u8 = 0xA1;
}

/// Bytes of a board name in CAPS, at most.
pub const MAX_NAME: usize = 32;

// ---------------------------------------------------------------------------
// primitive readers and writers

/// Appends little-endian fields and varints to a body.
pub(crate) trait Put {
    fn u8(&mut self, v: u8);
    fn u16(&mut self, v: u16);
    fn u32(&mut self, v: u32);
    fn i64(&mut self, v: i64);
    fn f64(&mut self, v: f64);
    fn varint(&mut self, v: u64);
}

impl Put for Vec<u8> {
    fn u8(&mut self, v: u8) {
        self.push(v);
    }
    fn u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn i64(&mut self, v: i64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    fn varint(&mut self, mut v: u64) {
        while v >= 0x80 {
            self.push((v as u8) | 0x80);
            v >>= 7;
        }
        self.push(v as u8);
    }
}

/// Zigzag: small magnitudes of either sign become small unsigned numbers.
pub fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

pub fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

/// A bounds-checked cursor over a body.
pub(crate) struct Reader<'a> {
    bytes: &'a [u8],
    what: &'static str,
}

impl<'a> Reader<'a> {
    pub(crate) fn new(bytes: &'a [u8], what: &'static str) -> Self {
        Self { bytes, what }
    }
    fn short(&self) -> LinkError {
        LinkError::Malformed { what: self.what }
    }
    pub(crate) fn take(&mut self, n: usize) -> Result<&'a [u8], LinkError> {
        if self.bytes.len() < n {
            return Err(self.short());
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }
    fn array<const N: usize>(&mut self) -> Result<[u8; N], LinkError> {
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N)?);
        Ok(a)
    }
    pub(crate) fn u8(&mut self) -> Result<u8, LinkError> {
        Ok(self.array::<1>()?[0])
    }
    pub(crate) fn u16(&mut self) -> Result<u16, LinkError> {
        Ok(u16::from_le_bytes(self.array()?))
    }
    pub(crate) fn u32(&mut self) -> Result<u32, LinkError> {
        Ok(u32::from_le_bytes(self.array()?))
    }
    pub(crate) fn i64(&mut self) -> Result<i64, LinkError> {
        Ok(i64::from_le_bytes(self.array()?))
    }
    pub(crate) fn f64(&mut self) -> Result<f64, LinkError> {
        Ok(f64::from_bits(u64::from_le_bytes(self.array()?)))
    }
    /// An unsigned LEB128 of at most 10 bytes whose value fits 64 bits.
    pub(crate) fn varint(&mut self) -> Result<u64, LinkError> {
        let mut v = 0u64;
        for i in 0..10 {
            let b = self.u8()?;
            if i == 9 && b > 1 {
                return Err(self.short());
            }
            v |= u64::from(b & 0x7f) << (7 * i);
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(self.short())
    }
    pub(crate) fn rest(&mut self) -> &'a [u8] {
        std::mem::take(&mut self.bytes)
    }
    pub(crate) fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
    pub(crate) fn end(self) -> Result<(), LinkError> {
        if self.bytes.is_empty() {
            Ok(())
        } else {
            Err(self.short())
        }
    }
}

// ---------------------------------------------------------------------------
// enumerations carried in messages

/// What the board's executor is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BoardState {
    /// No stream, or the stream ran to its end.
    Idle,
    /// A stream started; waiting until the buffer holds its prefill.
    Priming,
    /// Executing one sample per period.
    Running,
    /// Slowing down along the path (hold, underrun or watchdog).
    Holding,
    /// Stopped on the path; RESUME continues, ABORT ends the stream.
    Held,
    /// Slowing down along the path to end the stream (abort).
    Stopping,
    /// Stopped by a hard fault; the stream is gone; ABORT clears the fault.
    Faulted,
    /// A state this host does not know (a newer board).
    Other(u8),
}

impl BoardState {
    pub fn code(self) -> u8 {
        match self {
            BoardState::Idle => 0,
            BoardState::Priming => 1,
            BoardState::Running => 2,
            BoardState::Holding => 3,
            BoardState::Held => 4,
            BoardState::Stopping => 5,
            BoardState::Faulted => 6,
            BoardState::Other(c) => c,
        }
    }
    pub fn from_code(c: u8) -> Self {
        match c {
            0 => BoardState::Idle,
            1 => BoardState::Priming,
            2 => BoardState::Running,
            3 => BoardState::Holding,
            4 => BoardState::Held,
            5 => BoardState::Stopping,
            6 => BoardState::Faulted,
            c => BoardState::Other(c),
        }
    }
    pub fn name(self) -> &'static str {
        match self {
            BoardState::Idle => "idle",
            BoardState::Priming => "priming",
            BoardState::Running => "running",
            BoardState::Holding => "holding",
            BoardState::Held => "held",
            BoardState::Stopping => "stopping",
            BoardState::Faulted => "faulted",
            BoardState::Other(_) => "unknown",
        }
    }
}

impl std::fmt::Display for BoardState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// Fault codes. Soft faults (underrun, watchdog) hold the board on the path;
/// hard faults stop it at once and drop the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fault {
    None,
    /// A limit switch tripped (the reference board: a sample outside the axis travel).
    LimitSwitch,
    /// A motor driver reported a fault.
    DriverFault,
    /// The buffer ran low before the stream's end: the board held on the path.
    Underrun,
    /// No valid frame from the host for the watchdog time: the board held on the path.
    Watchdog,
    /// A sample needs a higher step rate than the drive takes.
    StepRate,
    /// The stream broke the protocol (index gap, undecodable samples, non-finite position).
    Stream,
    /// The emergency stop input.
    EStop,
    /// A code this host does not know.
    Other(u8),
}

impl Fault {
    pub fn code(self) -> u8 {
        match self {
            Fault::None => 0,
            Fault::LimitSwitch => 1,
            Fault::DriverFault => 2,
            Fault::Underrun => 3,
            Fault::Watchdog => 4,
            Fault::StepRate => 5,
            Fault::Stream => 6,
            Fault::EStop => 7,
            Fault::Other(c) => c,
        }
    }
    pub fn from_code(c: u8) -> Self {
        match c {
            0 => Fault::None,
            1 => Fault::LimitSwitch,
            2 => Fault::DriverFault,
            3 => Fault::Underrun,
            4 => Fault::Watchdog,
            5 => Fault::StepRate,
            6 => Fault::Stream,
            7 => Fault::EStop,
            c => Fault::Other(c),
        }
    }
    /// Soft faults leave the board held on the path, resumable.
    pub fn is_soft(self) -> bool {
        matches!(self, Fault::None | Fault::Underrun | Fault::Watchdog)
    }
    pub fn name(self) -> &'static str {
        match self {
            Fault::None => "none",
            Fault::LimitSwitch => "limit switch",
            Fault::DriverFault => "driver fault",
            Fault::Underrun => "buffer underrun",
            Fault::Watchdog => "host watchdog",
            Fault::StepRate => "step rate exceeded",
            Fault::Stream => "stream error",
            Fault::EStop => "emergency stop",
            Fault::Other(_) => "unknown fault",
        }
    }
}

impl std::fmt::Display for Fault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Fault::Other(c) => write!(f, "unknown fault code {c}"),
            _ => f.write_str(self.name()),
        }
    }
}

/// Result codes of CONFIG_ACK and START_ACK.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    Ok,
    Version,
    Period,
    Axes,
    Units,
    /// A stream is active (or the board is faulted): abort it first.
    Busy,
    /// START before a CONFIG.
    NoSession,
    /// The stream's start position is not where the board is.
    Position,
    /// A field out of range.
    Invalid,
    Other(u8),
}

impl Refusal {
    pub fn code(self) -> u8 {
        match self {
            Refusal::Ok => 0,
            Refusal::Version => 1,
            Refusal::Period => 2,
            Refusal::Axes => 3,
            Refusal::Units => 4,
            Refusal::Busy => 5,
            Refusal::NoSession => 6,
            Refusal::Position => 7,
            Refusal::Invalid => 8,
            Refusal::Other(c) => c,
        }
    }
    pub fn from_code(c: u8) -> Self {
        match c {
            0 => Refusal::Ok,
            1 => Refusal::Version,
            2 => Refusal::Period,
            3 => Refusal::Axes,
            4 => Refusal::Units,
            5 => Refusal::Busy,
            6 => Refusal::NoSession,
            7 => Refusal::Position,
            8 => Refusal::Invalid,
            c => Refusal::Other(c),
        }
    }
    pub fn describe(self) -> String {
        match self {
            Refusal::Ok => "accepted".into(),
            Refusal::Version => "unsupported protocol version".into(),
            Refusal::Period => "sample period outside the board's range".into(),
            Refusal::Axes => "axes the board does not have".into(),
            Refusal::Units => "position units the board does not support".into(),
            Refusal::Busy => "a stream is active or the board is faulted".into(),
            Refusal::NoSession => "no configuration yet".into(),
            Refusal::Position => "the start position is not where the board is".into(),
            Refusal::Invalid => "a field out of range".into(),
            Refusal::Other(c) => format!("unknown refusal code {c}"),
        }
    }
}

/// Machine events the board applies between two samples.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BoardEvent {
    /// Spindle off (0), clockwise (> 0) or counter-clockwise (< 0) at |rpm|.
    Spindle {
        rpm: f64,
    },
    Coolant {
        mist: bool,
        flood: bool,
    },
    ToolChange {
        tool: u32,
    },
    /// Output `index`: digital (`value` 0 or 1, M62-M65) or analog (M67/M68).
    Output {
        index: u32,
        value: f64,
        analog: bool,
    },
    /// Sample `i` of the stream is at program time `t0_s + i * period_s`; sent
    /// before sample 0 when `t0_s` is not 0 (a board that reports or records
    /// program time needs it; motion does not).
    TimeOrigin {
        t0_s: f64,
    },
    /// Version 2: arms (or disarms) the probe input from the next sample on.
    Probe {
        mode: ProbeMode,
    },
}

/// What stops a probe move (EVENT kind 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbeMode {
    /// Disarmed.
    Off,
    /// Trip when the input becomes active (G38.2, G38.3: contact).
    Contact,
    /// Trip when the input becomes inactive (G38.4, G38.5: loss of contact).
    Loss,
}

impl ProbeMode {
    pub fn code(self) -> u8 {
        match self {
            ProbeMode::Off => 0,
            ProbeMode::Contact => 1,
            ProbeMode::Loss => 2,
        }
    }
    pub fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(ProbeMode::Off),
            1 => Some(ProbeMode::Contact),
            2 => Some(ProbeMode::Loss),
            _ => None,
        }
    }
    /// The input state that trips it.
    pub fn trips_on(self, active: bool) -> bool {
        match self {
            ProbeMode::Off => false,
            ProbeMode::Contact => active,
            ProbeMode::Loss => !active,
        }
    }
}

/// The outcome of a stream's probe (PROBE).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ProbeOutcome {
    /// No probe was armed in that stream (or the board knows no such stream).
    None,
    /// Armed; the stream has not ended yet.
    Running,
    /// The stream ended without the input tripping.
    NotTripped,
    /// The input tripped at `trip_index`.
    Tripped,
    /// The input was already in the tripping state when the probe was armed.
    AlreadyTripped,
    Other(u8),
}

impl ProbeOutcome {
    pub fn code(self) -> u8 {
        match self {
            ProbeOutcome::None => 0,
            ProbeOutcome::Running => 1,
            ProbeOutcome::NotTripped => 2,
            ProbeOutcome::Tripped => 3,
            ProbeOutcome::AlreadyTripped => 4,
            ProbeOutcome::Other(c) => c,
        }
    }
    pub fn from_code(c: u8) -> Self {
        match c {
            0 => ProbeOutcome::None,
            1 => ProbeOutcome::Running,
            2 => ProbeOutcome::NotTripped,
            3 => ProbeOutcome::Tripped,
            4 => ProbeOutcome::AlreadyTripped,
            c => ProbeOutcome::Other(c),
        }
    }
    /// The stream is over and this is its final word.
    pub fn is_final(self) -> bool {
        matches!(
            self,
            ProbeOutcome::NotTripped | ProbeOutcome::Tripped | ProbeOutcome::AlreadyTripped
        )
    }
}

/// PROBE: a stream's probe outcome, positions in mm, sample order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeMsg {
    pub epoch: u8,
    pub outcome: ProbeOutcome,
    /// The sample being executed when the input tripped (0 otherwise).
    pub trip_index: u32,
    /// The commanded position at the tick the input was seen tripped.
    pub trip: Axes<f64>,
    /// Where the board came to rest (the stream's end without a trip).
    pub rest: Axes<f64>,
}

/// INPUTS: the board's inputs when it answered.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InputsMsg {
    pub nonce: u32,
    /// The probe input: active (1) or not (0).
    pub probe: bool,
    /// Digital inputs the board has (0..=32) and their levels, bit k input k.
    pub digital_count: u8,
    pub digital: u32,
    /// Analog inputs the board has (0..=8) and their values.
    pub analog: Axes8,
}

/// Up to eight analog values.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Axes8 {
    pub n: u8,
    pub v: [f64; MAX_ANALOG_INPUTS as usize],
}

/// Position units: how an f64 millimetre value becomes the link's i64.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Units {
    /// Integers of 2^-bits mm (bits 0..=30): round half to even on the host,
    /// n * 2^-bits (exact in f64) on the board.
    Quantised { bits: u8 },
    /// Every bit of the f64, as an order-preserving integer.
    Exact,
}

impl std::fmt::Display for Units {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Units::Quantised { bits } => write!(f, "2^-{bits} mm units"),
            Units::Exact => f.write_str("exact f64 units"),
        }
    }
}

/// Fixed-capacity per-axis values: the first `n` of `v` are used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Axes<T> {
    pub n: u8,
    pub v: [T; MAX_AXES],
}

impl<T: Copy + Default> Axes<T> {
    pub fn from_slice(values: &[T]) -> Self {
        let mut v = [T::default(); MAX_AXES];
        let n = values.len().min(MAX_AXES);
        v[..n].copy_from_slice(&values[..n]);
        Self { n: n as u8, v }
    }
    /// `n` axes, every value the default.
    pub fn default_n(n: u8) -> Self
    where
        T: Default,
    {
        Self {
            n: n.min(MAX_AXES as u8),
            v: [T::default(); MAX_AXES],
        }
    }

    pub fn as_slice(&self) -> &[T] {
        &self.v[..usize::from(self.n).min(MAX_AXES)]
    }
}

fn read_axes<T: Copy + Default>(
    r: &mut Reader<'_>,
    mut f: impl FnMut(&mut Reader<'_>) -> Result<T, LinkError>,
) -> Result<Axes<T>, LinkError> {
    let n = r.u8()?;
    if usize::from(n) > MAX_AXES {
        return Err(LinkError::Malformed {
            what: "axis count above 6",
        });
    }
    let mut v = [T::default(); MAX_AXES];
    for slot in v.iter_mut().take(usize::from(n)) {
        *slot = f(r)?;
    }
    Ok(Axes { n, v })
}

// ---------------------------------------------------------------------------
// host to board

/// CONFIG: the session the host wants.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConfigMsg {
    pub nonce: u32,
    pub version: u8,
    /// The sample period, exactly as the host's samples use it (t = index * period_s).
    pub period_s: f64,
    pub units: Units,
    /// Predictor order of the sample residuals (0..=4).
    pub order: u8,
    /// The board holds when no valid frame came for this long.
    pub watchdog_ms: u16,
    /// Axis ids (0 = x .. 5 = c) in sample order.
    pub axis_ids: Axes<u8>,
    /// Steps per mm of each axis, in sample order.
    pub steps_per_mm: Axes<f64>,
}

/// One host message; `Data` borrows its residual bytes from the body.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum HostMsg<'a> {
    Hello {
        nonce: u32,
        version_min: u8,
        version_max: u8,
    },
    Config(ConfigMsg),
    /// Starts stream `epoch` at `start` (link units, sample order).
    Start {
        nonce: u32,
        epoch: u8,
        prefill: u16,
        start: Axes<i64>,
    },
    Data {
        epoch: u8,
        seq: u8,
        first_index: u32,
        keyframe: bool,
        count: u8,
        residuals: &'a [u8],
    },
    Event {
        epoch: u8,
        seq: u8,
        before_index: u32,
        event: BoardEvent,
    },
    End {
        epoch: u8,
        seq: u8,
        total: u32,
    },
    Hold {
        epoch: u8,
    },
    Resume {
        epoch: u8,
    },
    Abort {
        epoch: u8,
    },
    StatusRequest,
    /// Version 2: asks for the probe outcome of stream `epoch`.
    ProbeRequest {
        epoch: u8,
    },
    /// Version 2: asks for the inputs' levels.
    InputRequest {
        nonce: u32,
    },
}

impl HostMsg<'_> {
    pub fn encode(&self, out: &mut Vec<u8>) {
        use host_type as t;
        match *self {
            HostMsg::Hello {
                nonce,
                version_min,
                version_max,
            } => {
                out.u8(t::HELLO);
                out.u32(nonce);
                out.u8(version_min);
                out.u8(version_max);
            }
            HostMsg::Config(c) => {
                out.u8(t::CONFIG);
                out.u32(c.nonce);
                out.u8(c.version);
                out.f64(c.period_s);
                match c.units {
                    Units::Quantised { bits } => {
                        out.u8(0);
                        out.u8(bits);
                    }
                    Units::Exact => {
                        out.u8(1);
                        out.u8(0);
                    }
                }
                out.u8(c.order);
                out.u16(c.watchdog_ms);
                out.u8(c.axis_ids.n);
                for (id, steps) in c.axis_ids.as_slice().iter().zip(c.steps_per_mm.as_slice()) {
                    out.u8(*id);
                    out.f64(*steps);
                }
            }
            HostMsg::Start {
                nonce,
                epoch,
                prefill,
                start,
            } => {
                out.u8(t::START);
                out.u32(nonce);
                out.u8(epoch);
                out.u16(prefill);
                out.u8(start.n);
                for v in start.as_slice() {
                    out.i64(*v);
                }
            }
            HostMsg::Data {
                epoch,
                seq,
                first_index,
                keyframe,
                count,
                residuals,
            } => {
                out.u8(t::DATA);
                out.u8(epoch);
                out.u8(seq);
                out.u32(first_index);
                out.u8(u8::from(keyframe));
                out.u8(count);
                out.extend_from_slice(residuals);
            }
            HostMsg::Event {
                epoch,
                seq,
                before_index,
                event,
            } => {
                out.u8(t::EVENT);
                out.u8(epoch);
                out.u8(seq);
                out.u32(before_index);
                match event {
                    BoardEvent::Spindle { rpm } => {
                        out.u8(1);
                        out.f64(rpm);
                    }
                    BoardEvent::Coolant { mist, flood } => {
                        out.u8(2);
                        out.u8(u8::from(mist) | (u8::from(flood) << 1));
                    }
                    BoardEvent::ToolChange { tool } => {
                        out.u8(3);
                        out.u32(tool);
                    }
                    BoardEvent::TimeOrigin { t0_s } => {
                        out.u8(4);
                        out.f64(t0_s);
                    }
                    BoardEvent::Output {
                        index,
                        value,
                        analog,
                    } => {
                        out.u8(5);
                        out.u8(u8::from(analog));
                        out.u32(index);
                        out.f64(value);
                    }
                    BoardEvent::Probe { mode } => {
                        out.u8(6);
                        out.u8(mode.code());
                    }
                }
            }
            HostMsg::End { epoch, seq, total } => {
                out.u8(t::END);
                out.u8(epoch);
                out.u8(seq);
                out.u32(total);
            }
            HostMsg::Hold { epoch } => {
                out.u8(t::HOLD);
                out.u8(epoch);
            }
            HostMsg::Resume { epoch } => {
                out.u8(t::RESUME);
                out.u8(epoch);
            }
            HostMsg::Abort { epoch } => {
                out.u8(t::ABORT);
                out.u8(epoch);
            }
            HostMsg::StatusRequest => out.u8(t::STATUS_REQ),
            HostMsg::ProbeRequest { epoch } => {
                out.u8(t::PROBE_REQ);
                out.u8(epoch);
            }
            HostMsg::InputRequest { nonce } => {
                out.u8(t::INPUT_REQ);
                out.u32(nonce);
            }
        }
    }

    pub fn decode(body: &[u8]) -> Result<HostMsg<'_>, LinkError> {
        use host_type as t;
        let mut r = Reader::new(body, "host frame: empty body");
        let ty = r.u8()?;
        let msg = match ty {
            t::HELLO => {
                r.what = "HELLO frame";
                HostMsg::Hello {
                    nonce: r.u32()?,
                    version_min: r.u8()?,
                    version_max: r.u8()?,
                }
            }
            t::CONFIG => {
                r.what = "CONFIG frame";
                let nonce = r.u32()?;
                let version = r.u8()?;
                let period_s = r.f64()?;
                let units = match (r.u8()?, r.u8()?) {
                    (0, bits) => Units::Quantised { bits },
                    (1, 0) => Units::Exact,
                    _ => {
                        return Err(LinkError::Malformed {
                            what: "CONFIG frame: units code",
                        });
                    }
                };
                let order = r.u8()?;
                let watchdog_ms = r.u16()?;
                let pairs = read_axes(&mut r, |r| Ok((r.u8()?, r.f64()?)))?;
                let mut ids = [0u8; MAX_AXES];
                let mut steps = [0f64; MAX_AXES];
                for (i, (id, s)) in pairs.as_slice().iter().enumerate() {
                    ids[i] = *id;
                    steps[i] = *s;
                }
                HostMsg::Config(ConfigMsg {
                    nonce,
                    version,
                    period_s,
                    units,
                    order,
                    watchdog_ms,
                    axis_ids: Axes { n: pairs.n, v: ids },
                    steps_per_mm: Axes {
                        n: pairs.n,
                        v: steps,
                    },
                })
            }
            t::START => {
                r.what = "START frame";
                let nonce = r.u32()?;
                let epoch = r.u8()?;
                let prefill = r.u16()?;
                let start = read_axes(&mut r, |r| r.i64())?;
                HostMsg::Start {
                    nonce,
                    epoch,
                    prefill,
                    start,
                }
            }
            t::DATA => {
                r.what = "DATA frame";
                let epoch = r.u8()?;
                let seq = r.u8()?;
                let first_index = r.u32()?;
                let flags = r.u8()?;
                if flags > 1 {
                    return Err(LinkError::Malformed {
                        what: "DATA frame: flags",
                    });
                }
                let count = r.u8()?;
                if count == 0 {
                    return Err(LinkError::Malformed {
                        what: "DATA frame: zero samples",
                    });
                }
                HostMsg::Data {
                    epoch,
                    seq,
                    first_index,
                    keyframe: flags == 1,
                    count,
                    residuals: r.rest(),
                }
            }
            t::EVENT => {
                r.what = "EVENT frame";
                let epoch = r.u8()?;
                let seq = r.u8()?;
                let before_index = r.u32()?;
                let event = match r.u8()? {
                    1 => BoardEvent::Spindle { rpm: r.f64()? },
                    2 => {
                        let bits = r.u8()?;
                        if bits > 3 {
                            return Err(LinkError::Malformed {
                                what: "EVENT frame: coolant bits",
                            });
                        }
                        BoardEvent::Coolant {
                            mist: bits & 1 != 0,
                            flood: bits & 2 != 0,
                        }
                    }
                    3 => BoardEvent::ToolChange { tool: r.u32()? },
                    4 => BoardEvent::TimeOrigin { t0_s: r.f64()? },
                    5 => {
                        let analog = match r.u8()? {
                            0 => false,
                            1 => true,
                            _ => {
                                return Err(LinkError::Malformed {
                                    what: "EVENT frame: output kind",
                                });
                            }
                        };
                        BoardEvent::Output {
                            analog,
                            index: r.u32()?,
                            value: r.f64()?,
                        }
                    }
                    6 => BoardEvent::Probe {
                        mode: ProbeMode::from_code(r.u8()?).ok_or(LinkError::Malformed {
                            what: "EVENT frame: probe mode",
                        })?,
                    },
                    _ => {
                        return Err(LinkError::Malformed {
                            what: "EVENT frame: event kind",
                        });
                    }
                };
                HostMsg::Event {
                    epoch,
                    seq,
                    before_index,
                    event,
                }
            }
            t::END => {
                r.what = "END frame";
                HostMsg::End {
                    epoch: r.u8()?,
                    seq: r.u8()?,
                    total: r.u32()?,
                }
            }
            t::HOLD => {
                r.what = "HOLD frame";
                HostMsg::Hold { epoch: r.u8()? }
            }
            t::RESUME => {
                r.what = "RESUME frame";
                HostMsg::Resume { epoch: r.u8()? }
            }
            t::ABORT => {
                r.what = "ABORT frame";
                HostMsg::Abort { epoch: r.u8()? }
            }
            t::STATUS_REQ => {
                r.what = "STATUS_REQ frame";
                HostMsg::StatusRequest
            }
            t::PROBE_REQ => {
                r.what = "PROBE_REQ frame";
                HostMsg::ProbeRequest { epoch: r.u8()? }
            }
            t::INPUT_REQ => {
                r.what = "INPUT_REQ frame";
                HostMsg::InputRequest { nonce: r.u32()? }
            }
            _ => {
                return Err(LinkError::Malformed {
                    what: "host frame: unknown type",
                });
            }
        };
        r.end()?;
        Ok(msg)
    }

    /// The sequence number of a sequenced message (DATA, EVENT, END).
    pub fn seq(&self) -> Option<(u8, u8)> {
        match *self {
            HostMsg::Data { epoch, seq, .. }
            | HostMsg::Event { epoch, seq, .. }
            | HostMsg::End { epoch, seq, .. } => Some((epoch, seq)),
            _ => None,
        }
    }
}

// ---------------------------------------------------------------------------
// board to host

/// CAPS: what the board is and can do.
#[derive(Debug, Clone, PartialEq)]
pub struct Caps {
    pub nonce: u32,
    pub version: u8,
    pub max_axes: u8,
    /// Samples the board buffers ahead of execution.
    pub buffer_samples: u16,
    pub period_min_ns: u32,
    pub period_max_ns: u32,
    /// Frames past a gap the board keeps (0: it drops them, go-back-N).
    pub reorder_frames: u8,
    /// Bit 0: quantised units; bit 1: exact units.
    pub units_mask: u8,
    pub max_quantum_bits: u8,
    pub max_order: u8,
    pub name: String,
}

/// ACK and NAK: the board's receive window and progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AckMsg {
    /// NAK: a gap or a damaged frame was seen; `next_seq` is missing.
    pub nak: bool,
    pub epoch: u8,
    /// The next sequence number the board needs (all before it are in).
    pub next_seq: u8,
    /// Bit k: frame next_seq + 1 + k is in (kept past the gap).
    pub sack: u32,
    /// Free buffer space, samples.
    pub free: u16,
    /// Samples executed so far in this stream (the last executed index + 1).
    pub executed: u32,
    pub state: BoardState,
    pub fault: Fault,
}

/// STATUS: everything about the board.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusMsg {
    pub epoch: u8,
    pub state: BoardState,
    pub fault: Fault,
    /// Sample-order slot of the faulting axis, 0xff for none.
    pub fault_axis: u8,
    pub executed: u32,
    pub buffered: u16,
    pub free: u16,
    /// Frames that failed their CRC, or COBS, or were too long.
    pub bad_frames: u32,
    /// Holds caused by underrun or watchdog so far.
    pub soft_holds: u16,
    /// The commanded position, mm, sample order.
    pub position: Axes<f64>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum BoardMsg {
    Caps(Caps),
    ConfigAck {
        nonce: u32,
        result: Refusal,
    },
    /// `position`: where the board was before this START (sample order);
    /// `had_position`: false for a board that never had one (just powered up).
    StartAck {
        nonce: u32,
        epoch: u8,
        result: Refusal,
        had_position: bool,
        position: Axes<f64>,
    },
    Ack(AckMsg),
    Status(StatusMsg),
    /// Version 2.
    Probe(ProbeMsg),
    /// Version 2.
    Inputs(InputsMsg),
}

impl BoardMsg {
    pub fn encode(&self, out: &mut Vec<u8>) {
        use board_type as t;
        match self {
            BoardMsg::Caps(c) => {
                out.u8(t::CAPS);
                out.u32(c.nonce);
                out.u8(c.version);
                out.u8(c.max_axes);
                out.u16(c.buffer_samples);
                out.u32(c.period_min_ns);
                out.u32(c.period_max_ns);
                out.u8(c.reorder_frames);
                out.u8(c.units_mask);
                out.u8(c.max_quantum_bits);
                out.u8(c.max_order);
                let mut cut = c.name.len().min(MAX_NAME);
                while !c.name.is_char_boundary(cut) {
                    cut -= 1;
                }
                let name = &c.name.as_bytes()[..cut];
                out.u8(name.len() as u8);
                out.extend_from_slice(name);
            }
            BoardMsg::ConfigAck { nonce, result } => {
                out.u8(t::CONFIG_ACK);
                out.u32(*nonce);
                out.u8(result.code());
            }
            BoardMsg::StartAck {
                nonce,
                epoch,
                result,
                had_position,
                position,
            } => {
                out.u8(t::START_ACK);
                out.u32(*nonce);
                out.u8(*epoch);
                out.u8(result.code());
                out.u8(u8::from(*had_position));
                out.u8(position.n);
                for v in position.as_slice() {
                    out.f64(*v);
                }
            }
            BoardMsg::Ack(a) => {
                out.u8(if a.nak { t::NAK } else { t::ACK });
                out.u8(a.epoch);
                out.u8(a.next_seq);
                out.u32(a.sack);
                out.u16(a.free);
                out.u32(a.executed);
                out.u8(a.state.code());
                out.u8(a.fault.code());
            }
            BoardMsg::Status(s) => {
                out.u8(t::STATUS);
                out.u8(s.epoch);
                out.u8(s.state.code());
                out.u8(s.fault.code());
                out.u8(s.fault_axis);
                out.u32(s.executed);
                out.u16(s.buffered);
                out.u16(s.free);
                out.u32(s.bad_frames);
                out.u16(s.soft_holds);
                out.u8(s.position.n);
                for v in s.position.as_slice() {
                    out.f64(*v);
                }
            }
            BoardMsg::Probe(p) => {
                out.u8(t::PROBE);
                out.u8(p.epoch);
                out.u8(p.outcome.code());
                out.u32(p.trip_index);
                // One axis count for both positions.
                let n = p.trip.n.min(p.rest.n);
                out.u8(n);
                for v in &p.trip.v[..usize::from(n).min(MAX_AXES)] {
                    out.f64(*v);
                }
                for v in &p.rest.v[..usize::from(n).min(MAX_AXES)] {
                    out.f64(*v);
                }
            }
            BoardMsg::Inputs(i) => {
                out.u8(t::INPUTS);
                out.u32(i.nonce);
                out.u8(u8::from(i.probe));
                out.u8(i.digital_count);
                out.u32(i.digital);
                let n = i.analog.n.min(MAX_ANALOG_INPUTS);
                out.u8(n);
                for v in &i.analog.v[..usize::from(n)] {
                    out.f64(*v);
                }
            }
        }
    }

    pub fn decode(body: &[u8]) -> Result<BoardMsg, LinkError> {
        use board_type as t;
        let mut r = Reader::new(body, "board frame: empty body");
        let ty = r.u8()?;
        let msg = match ty {
            t::CAPS => {
                r.what = "CAPS frame";
                let nonce = r.u32()?;
                let version = r.u8()?;
                let max_axes = r.u8()?;
                let buffer_samples = r.u16()?;
                let period_min_ns = r.u32()?;
                let period_max_ns = r.u32()?;
                let reorder_frames = r.u8()?;
                let units_mask = r.u8()?;
                let max_quantum_bits = r.u8()?;
                let max_order = r.u8()?;
                let len = usize::from(r.u8()?);
                if len > MAX_NAME {
                    return Err(LinkError::Malformed {
                        what: "CAPS frame: name longer than 32 bytes",
                    });
                }
                let name = std::str::from_utf8(r.take(len)?)
                    .map_err(|_| LinkError::Malformed {
                        what: "CAPS frame: name is not UTF-8",
                    })?
                    .to_string();
                BoardMsg::Caps(Caps {
                    nonce,
                    version,
                    max_axes,
                    buffer_samples,
                    period_min_ns,
                    period_max_ns,
                    reorder_frames,
                    units_mask,
                    max_quantum_bits,
                    max_order,
                    name,
                })
            }
            t::CONFIG_ACK => {
                r.what = "CONFIG_ACK frame";
                BoardMsg::ConfigAck {
                    nonce: r.u32()?,
                    result: Refusal::from_code(r.u8()?),
                }
            }
            t::START_ACK => {
                r.what = "START_ACK frame";
                let nonce = r.u32()?;
                let epoch = r.u8()?;
                let result = Refusal::from_code(r.u8()?);
                let had_position = match r.u8()? {
                    0 => false,
                    1 => true,
                    _ => {
                        return Err(LinkError::Malformed {
                            what: "START_ACK frame: flags",
                        });
                    }
                };
                let position = read_axes(&mut r, |r| r.f64())?;
                BoardMsg::StartAck {
                    nonce,
                    epoch,
                    result,
                    had_position,
                    position,
                }
            }
            t::ACK | t::NAK => {
                r.what = "ACK frame";
                BoardMsg::Ack(AckMsg {
                    nak: ty == t::NAK,
                    epoch: r.u8()?,
                    next_seq: r.u8()?,
                    sack: r.u32()?,
                    free: r.u16()?,
                    executed: r.u32()?,
                    state: BoardState::from_code(r.u8()?),
                    fault: Fault::from_code(r.u8()?),
                })
            }
            t::STATUS => {
                r.what = "STATUS frame";
                let epoch = r.u8()?;
                let state = BoardState::from_code(r.u8()?);
                let fault = Fault::from_code(r.u8()?);
                let fault_axis = r.u8()?;
                let executed = r.u32()?;
                let buffered = r.u16()?;
                let free = r.u16()?;
                let bad_frames = r.u32()?;
                let soft_holds = r.u16()?;
                let position = read_axes(&mut r, |r| r.f64())?;
                BoardMsg::Status(StatusMsg {
                    epoch,
                    state,
                    fault,
                    fault_axis,
                    executed,
                    buffered,
                    free,
                    bad_frames,
                    soft_holds,
                    position,
                })
            }
            t::PROBE => {
                r.what = "PROBE frame";
                let epoch = r.u8()?;
                let outcome = ProbeOutcome::from_code(r.u8()?);
                let trip_index = r.u32()?;
                let trip = read_axes(&mut r, |r| r.f64())?;
                let mut rest = trip;
                for v in rest.v.iter_mut().take(usize::from(trip.n)) {
                    *v = r.f64()?;
                }
                BoardMsg::Probe(ProbeMsg {
                    epoch,
                    outcome,
                    trip_index,
                    trip,
                    rest,
                })
            }
            t::INPUTS => {
                r.what = "INPUTS frame";
                let nonce = r.u32()?;
                let probe = match r.u8()? {
                    0 => false,
                    1 => true,
                    _ => {
                        return Err(LinkError::Malformed {
                            what: "INPUTS frame: probe level",
                        });
                    }
                };
                let digital_count = r.u8()?;
                let digital = r.u32()?;
                if digital_count > MAX_DIGITAL_INPUTS
                    || (digital_count < 32 && digital >> digital_count != 0)
                {
                    return Err(LinkError::Malformed {
                        what: "INPUTS frame: digital inputs",
                    });
                }
                let n = r.u8()?;
                if n > MAX_ANALOG_INPUTS {
                    return Err(LinkError::Malformed {
                        what: "INPUTS frame: more than 8 analog inputs",
                    });
                }
                let mut analog = Axes8 {
                    n,
                    ..Axes8::default()
                };
                for v in analog.v.iter_mut().take(usize::from(n)) {
                    *v = r.f64()?;
                }
                BoardMsg::Inputs(InputsMsg {
                    nonce,
                    probe,
                    digital_count,
                    digital,
                    analog,
                })
            }
            _ => {
                return Err(LinkError::Malformed {
                    what: "board frame: unknown type",
                });
            }
        };
        r.end()?;
        Ok(msg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn axes<T: Copy + Default + std::fmt::Debug>(
        s: impl Strategy<Value = T>,
    ) -> impl Strategy<Value = Axes<T>> {
        prop::collection::vec(s, 0..=MAX_AXES).prop_map(|v| Axes::from_slice(&v))
    }

    fn event() -> impl Strategy<Value = BoardEvent> {
        prop_oneof![
            any::<f64>()
                .prop_filter("NaN != NaN", |x| !x.is_nan())
                .prop_map(|rpm| BoardEvent::Spindle { rpm }),
            (any::<bool>(), any::<bool>())
                .prop_map(|(mist, flood)| BoardEvent::Coolant { mist, flood }),
            any::<u32>().prop_map(|tool| BoardEvent::ToolChange { tool }),
            (-1e9f64..1e9).prop_map(|t0_s| BoardEvent::TimeOrigin { t0_s }),
            (any::<u32>(), -1e9f64..1e9, any::<bool>()).prop_map(|(index, value, analog)| {
                BoardEvent::Output {
                    index,
                    value,
                    analog,
                }
            }),
            (0u8..3).prop_map(|c| BoardEvent::Probe {
                mode: ProbeMode::from_code(c).unwrap_or(ProbeMode::Off)
            }),
        ]
    }

    fn units() -> impl Strategy<Value = Units> {
        prop_oneof![
            any::<u8>().prop_map(|bits| Units::Quantised { bits }),
            Just(Units::Exact)
        ]
    }

    /// Host messages other than DATA (whose residuals borrow), and DATA's fields.
    fn host_msg() -> impl Strategy<Value = (HostMsg<'static>, Vec<u8>)> {
        let fixed =
            prop_oneof![
                (any::<u32>(), any::<u8>(), any::<u8>()).prop_map(|(nonce, a, b)| HostMsg::Hello {
                    nonce,
                    version_min: a,
                    version_max: b
                }),
                (
                    any::<u32>(),
                    any::<u8>(),
                    1e-6f64..1.0,
                    units(),
                    any::<u8>(),
                    any::<u16>(),
                    prop::collection::vec((any::<u8>(), 0.1f64..1e5), 0..=MAX_AXES)
                )
                    .prop_map(
                        |(nonce, version, period_s, units, order, watchdog_ms, ax)| {
                            let ids: Vec<u8> = ax.iter().map(|a| a.0).collect();
                            let steps: Vec<f64> = ax.iter().map(|a| a.1).collect();
                            HostMsg::Config(ConfigMsg {
                                nonce,
                                version,
                                period_s,
                                units,
                                order,
                                watchdog_ms,
                                axis_ids: Axes::from_slice(&ids),
                                steps_per_mm: Axes::from_slice(&steps),
                            })
                        }
                    ),
                (any::<u32>(), any::<u8>(), any::<u16>(), axes(any::<i64>())).prop_map(
                    |(nonce, epoch, prefill, start)| HostMsg::Start {
                        nonce,
                        epoch,
                        prefill,
                        start
                    }
                ),
                (any::<u8>(), any::<u8>(), any::<u32>(), event()).prop_map(
                    |(epoch, seq, before_index, event)| HostMsg::Event {
                        epoch,
                        seq,
                        before_index,
                        event
                    }
                ),
                (any::<u8>(), any::<u8>(), any::<u32>())
                    .prop_map(|(epoch, seq, total)| HostMsg::End { epoch, seq, total }),
                any::<u8>().prop_map(|epoch| HostMsg::Hold { epoch }),
                any::<u8>().prop_map(|epoch| HostMsg::Resume { epoch }),
                any::<u8>().prop_map(|epoch| HostMsg::Abort { epoch }),
                Just(HostMsg::StatusRequest),
                any::<u8>().prop_map(|epoch| HostMsg::ProbeRequest { epoch }),
                any::<u32>().prop_map(|nonce| HostMsg::InputRequest { nonce }),
            ];
        prop_oneof![
            fixed.prop_map(|m| (m, Vec::new())),
            prop::collection::vec(any::<u8>(), 0..200).prop_map(|r| (HostMsg::StatusRequest, r))
        ]
    }

    fn board_msg() -> impl Strategy<Value = BoardMsg> {
        let state = any::<u8>().prop_map(BoardState::from_code);
        let fault = any::<u8>().prop_map(Fault::from_code);
        let f64s = || axes(any::<f64>().prop_filter("NaN != NaN", |x| !x.is_nan()));
        let finite = || any::<f64>().prop_filter("NaN != NaN", |x| !x.is_nan());
        let probe = (
            any::<u8>(),
            any::<u8>(),
            any::<u32>(),
            prop::collection::vec((finite(), finite()), 0..=MAX_AXES),
        )
            .prop_map(|(epoch, outcome, trip_index, ps)| {
                let trip: Vec<f64> = ps.iter().map(|p| p.0).collect();
                let rest: Vec<f64> = ps.iter().map(|p| p.1).collect();
                BoardMsg::Probe(ProbeMsg {
                    epoch,
                    outcome: ProbeOutcome::from_code(outcome),
                    trip_index,
                    trip: Axes::from_slice(&trip),
                    rest: Axes::from_slice(&rest),
                })
            });
        let inputs = (
            any::<u32>(),
            any::<bool>(),
            0u8..=32,
            any::<u32>(),
            prop::collection::vec(finite(), 0..=8),
        )
            .prop_map(|(nonce, probe, digital_count, bits, a)| {
                let digital = if digital_count >= 32 {
                    bits
                } else {
                    bits & ((1u32 << digital_count) - 1)
                };
                let mut analog = Axes8 {
                    n: a.len() as u8,
                    ..Axes8::default()
                };
                analog.v[..a.len()].copy_from_slice(&a);
                BoardMsg::Inputs(InputsMsg {
                    nonce,
                    probe,
                    digital_count,
                    digital,
                    analog,
                })
            });
        prop_oneof![
            probe,
            inputs,
            (
                any::<u32>(),
                any::<u8>(),
                any::<u8>(),
                any::<u16>(),
                any::<u32>(),
                any::<u32>(),
                any::<u8>(),
                any::<u8>(),
                "[a-z0-9 -]{0,32}"
            )
                .prop_map(
                    |(
                        nonce,
                        version,
                        max_axes,
                        buffer_samples,
                        lo,
                        hi,
                        reorder_frames,
                        units_mask,
                        name,
                    )| {
                        BoardMsg::Caps(Caps {
                            nonce,
                            version,
                            max_axes,
                            buffer_samples,
                            period_min_ns: lo,
                            period_max_ns: hi,
                            reorder_frames,
                            units_mask,
                            max_quantum_bits: 30,
                            max_order: 4,
                            name,
                        })
                    }
                ),
            (any::<u32>(), any::<u8>()).prop_map(|(nonce, r)| BoardMsg::ConfigAck {
                nonce,
                result: Refusal::from_code(r)
            }),
            (
                any::<u32>(),
                any::<u8>(),
                any::<u8>(),
                any::<bool>(),
                f64s()
            )
                .prop_map(|(nonce, epoch, r, had_position, position)| {
                    BoardMsg::StartAck {
                        nonce,
                        epoch,
                        result: Refusal::from_code(r),
                        had_position,
                        position,
                    }
                }),
            (
                any::<bool>(),
                any::<u8>(),
                any::<u8>(),
                any::<u32>(),
                any::<u16>(),
                any::<u32>(),
                state.clone(),
                fault.clone()
            )
                .prop_map(
                    |(nak, epoch, next_seq, sack, free, executed, state, fault)| {
                        BoardMsg::Ack(AckMsg {
                            nak,
                            epoch,
                            next_seq,
                            sack,
                            free,
                            executed,
                            state,
                            fault,
                        })
                    }
                ),
            (
                any::<u8>(),
                state,
                fault,
                any::<u8>(),
                any::<u32>(),
                any::<u16>(),
                any::<u16>(),
                any::<u32>(),
                any::<u16>(),
                f64s()
            )
                .prop_map(
                    |(
                        epoch,
                        state,
                        fault,
                        fault_axis,
                        executed,
                        buffered,
                        free,
                        bad_frames,
                        soft_holds,
                        position,
                    )| {
                        BoardMsg::Status(StatusMsg {
                            epoch,
                            state,
                            fault,
                            fault_axis,
                            executed,
                            buffered,
                            free,
                            bad_frames,
                            soft_holds,
                            position,
                        })
                    }
                ),
        ]
    }

    proptest! {
        #[test]
        fn host_messages_round_trip((msg, residuals) in host_msg(), epoch in any::<u8>(), seq in any::<u8>(), first in any::<u32>(), key in any::<bool>(), count in 1u8..=255) {
            let msg = if residuals.is_empty() {
                msg
            } else {
                HostMsg::Data { epoch, seq, first_index: first, keyframe: key, count, residuals: &residuals }
            };
            let mut body = Vec::new();
            msg.encode(&mut body);
            prop_assert_eq!(HostMsg::decode(&body).unwrap(), msg);
            // A byte more or less is refused, never misread (DATA's residuals take the rest).
            if !matches!(msg, HostMsg::Data { .. }) {
                let mut longer = body.clone();
                longer.push(0);
                prop_assert!(HostMsg::decode(&longer).is_err());
                prop_assert!(HostMsg::decode(&body[..body.len() - 1]).is_err());
            }
        }

        #[test]
        fn board_messages_round_trip(msg in board_msg()) {
            let mut body = Vec::new();
            msg.encode(&mut body);
            prop_assert_eq!(BoardMsg::decode(&body).unwrap(), msg);
            let mut longer = body.clone();
            longer.push(0);
            prop_assert!(BoardMsg::decode(&longer).is_err());
            prop_assert!(BoardMsg::decode(&body[..body.len() - 1]).is_err());
        }

        #[test]
        fn any_body_decodes_or_is_refused(body in prop::collection::vec(any::<u8>(), 0..300)) {
            let _ = HostMsg::decode(&body);
            let _ = BoardMsg::decode(&body);
        }
    }

    #[test]
    fn zigzag_maps_small_magnitudes_to_small_numbers() {
        assert_eq!([0, -1, 1, -2, 2].map(zigzag), [0, 1, 2, 3, 4]);
        for v in [i64::MIN, i64::MAX, 0, -77, 12345] {
            assert_eq!(unzigzag(zigzag(v)), v);
        }
    }

    #[test]
    fn a_varint_of_more_than_64_bits_is_refused() {
        let mut r = Reader::new(&[0xff; 10], "test");
        assert!(r.varint().is_err());
        let mut r = Reader::new(
            &[0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0xff, 0x01],
            "test",
        );
        assert_eq!(r.varint().unwrap(), u64::MAX);
    }
}
