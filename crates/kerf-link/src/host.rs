//! The host side of kerf-link, without IO: handshake, the sending window with
//! selective retransmission, lead-time flow control and the operator controls.
//!
//! A driver (the board backend's IO thread, a test) feeds received bytes to
//! [`HostLink::receive`], pushes samples while [`HostLink::room`] allows, and
//! writes what [`HostLink::poll`] appends. Time is microseconds of a monotonic
//! clock, passed in.
//!
//! Reliability: DATA, EVENT and END frames carry a sequence number. The board
//! acknowledges cumulatively (`next_seq`) with a 32-bit selective-ack bitmap of
//! frames it kept past a gap, and sends a NAK when it sees a gap or a damaged
//! frame. A frame is sent again when the evidence says it is missing (a NAK
//! for it, or a later frame acknowledged) and it has been out longer than the
//! smoothed round-trip time, or when its retransmission timeout (RFC 6298
//! estimator, doubled on each timeout) runs out.

use std::collections::VecDeque;

use crate::codec::Predictor;
use crate::error::LinkError;
use crate::frame::{FrameDecoder, MAX_BODY, encode_frame};
use crate::wire::{
    AckMsg, Axes, BoardEvent, BoardMsg, BoardState, Caps, ConfigMsg, Fault, HostMsg, InputsMsg,
    ProbeMsg, Refusal, StatusMsg, Units, VERSION, VERSION_MIN, VERSION_PROBE,
};
use kerf_rt::MAX_AXES;

/// Bytes of a DATA body before its residuals.
const DATA_HEADER: usize = 9;

/// The size of the first DATA bodies on a new link: a frame made long is
/// long for all its tries, so frames start short until the line has shown
/// how it treats them (32 acknowledged frames, `adapt_frames`). 190-byte
/// frames of exact positions on a line that damages 2 % of its bytes arrive
/// whole one time in 50.
const FIRST_FRAME_BODY: usize = 32;

/// The smallest DATA body the frame sizing makes for a board that keeps
/// frames past a gap (R > 0; a go-back-N board: `FIRST_FRAME_BODY`) (9 bytes of header, one
/// sample or a few): at 5 % damaged bytes the best frame is 26 bytes long,
/// and frames of 16 bytes of body instead of 32 take a 1.3 s job there from
/// 40 s to 22 s on average, and from 3 failures in 20 to 1
/// (`examples/link_faults.rs`).
const MIN_FRAME_BODY: usize = 16;

/// A handshake request whose answers come back damaged is asked again for
/// up to this many timeouts (a board is there; the line is noisy); a stream
/// whose board answers but acknowledges nothing is given as long.
const REQUEST_PATIENCE: f64 = 10.0;

/// How the host drives the link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkOptions {
    pub units: Units,
    /// Predictor order; `None`: 3 for quantised units, 4 for exact ones.
    pub order: Option<u8>,
    /// Samples in a full DATA frame.
    pub samples_per_frame: u8,
    /// Frames in flight at most (1..=32).
    pub window_frames: u8,
    /// A keyframe (absolute positions) at least this often, samples.
    pub keyframe_every: u32,
    /// Seconds of motion kept on the board ahead of execution.
    pub lead_s: f64,
    /// The board holds when it hears nothing from the host for this long.
    pub watchdog_s: f64,
    /// The host gives the board up after hearing nothing for this long.
    pub timeout_s: f64,
    /// Retransmission timeout before any round trip was measured.
    pub rto_initial_s: f64,
}

impl Default for LinkOptions {
    fn default() -> Self {
        Self {
            units: Units::Quantised { bits: 16 },
            order: None,
            samples_per_frame: 16,
            window_frames: 32,
            keyframe_every: 500,
            lead_s: 0.2,
            watchdog_s: 0.25,
            timeout_s: 1.0,
            rto_initial_s: 0.1,
        }
    }
}

impl LinkOptions {
    /// The predictor order a stream uses.
    pub fn order(&self) -> u8 {
        self.order.unwrap_or(match self.units {
            Units::Quantised { .. } => 3,
            Units::Exact => 4,
        })
    }
}

/// What a stream needs from the machine.
#[derive(Debug, Clone, PartialEq)]
pub struct StreamSetup {
    pub period_s: f64,
    /// Axis names in sample order ("x", "y", ...): for messages.
    pub axis_names: Vec<String>,
    /// Axis ids (0 = x .. 5 = c) in sample order.
    pub axis_ids: Vec<u8>,
    pub steps_per_mm: Vec<f64>,
    /// The machine position before the first sample, mm, sample order.
    pub start_mm: [f64; MAX_AXES],
}

/// Where the link is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// Nothing asked yet.
    Idle,
    /// A HELLO, CONFIG or START waits for its answer.
    Asking,
    /// The last request was answered; no stream runs.
    Ready,
    Streaming,
    /// The stream ran to its end (or was aborted) and the board is idle.
    Done,
    Failed,
}

/// The host's view of the board, from its acks and status reports.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardView {
    pub state: BoardState,
    pub fault: Fault,
    pub fault_axis: u8,
    pub free: u16,
    pub executed: u32,
    pub bad_frames: u32,
    pub soft_holds: u16,
    pub position: Axes<f64>,
}

/// Counters of the host side.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LinkStats {
    pub bytes_sent: u64,
    pub bytes_received: u64,
    pub frames_sent: u64,
    pub data_frames: u64,
    pub retransmits: u64,
    pub timeouts: u64,
    pub acks: u64,
    pub naks: u64,
    pub bad_frames_received: u64,
    pub samples: u64,
    pub auto_resumes: u64,
    pub srtt_s: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Request {
    Hello {
        nonce: u32,
    },
    Config(ConfigMsg),
    Start {
        nonce: u32,
        epoch: u8,
        prefill: u16,
        start: Axes<i64>,
    },
    /// ABORT whatever the board runs; answered by a report of an idle board.
    Reset,
    /// INPUT_REQ (version 2) -> INPUTS.
    Inputs {
        nonce: u32,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Control {
    Hold,
    Resume,
    Abort,
}

#[derive(Debug)]
struct Outgoing {
    seq: u8,
    bytes: Vec<u8>,
    /// When its latest copy was sent.
    sent_us: Option<u64>,
    /// When its first copy was sent.
    first_sent_us: u64,
    sends: u32,
    sacked: bool,
    /// An ack says the frame is missing.
    missing: bool,
    /// Lost for certain: the board acknowledged a frame whose first copy was
    /// sent after this frame's latest copy (the line is FIFO).
    lost: bool,
}

#[derive(Debug)]
struct HostStream {
    epoch: u8,
    units: Units,
    n: usize,
    target: u32,
    next_seq: u8,
    unsent: VecDeque<Outgoing>,
    outstanding: VecDeque<Outgoing>,
    predictor: Predictor,
    pending: Vec<u8>,
    pending_count: u8,
    pending_first: u32,
    pending_key: bool,
    next_index: u32,
    last_key: u32,
    executed: u32,
    end: Option<u32>,
    /// Sent samples from the last executed one on: the position of a job on hold.
    history: VecDeque<(u32, [i64; MAX_AXES])>,
    start_raw: [i64; MAX_AXES],
    operator_hold: bool,
    aborting: bool,
    control: Option<(Control, Option<u64>)>,
    /// The latest first send of a frame the board acknowledged: a frame
    /// whose latest copy went out before it and is not acknowledged is lost.
    delivered_horizon_us: u64,
    /// When the retransmission timer started; `None` while no frame waits.
    rto_since_us: Option<u64>,
    /// Timer expiries since a frame was last acknowledged, and the last.
    expiries: u32,
    last_expiry_us: u64,
    /// Since when frames wait with none acknowledged.
    stalled_since_us: Option<u64>,
    /// Nothing acknowledged for long enough to call it an outage.
    outage: bool,
    /// A probe was armed in this stream (version 2); its outcome once the
    /// board gave it; since when the host waits for it (the board is idle),
    /// and when it last asked.
    probe_armed: bool,
    probe: Option<ProbeMsg>,
    probe_wait_since_us: Option<u64>,
    probe_asked_us: Option<u64>,
}

/// The host end of one link.
pub struct HostLink {
    opts: LinkOptions,
    port: String,
    decoder: FrameDecoder,
    phase: Phase,
    request: Option<(Request, Option<u64>, u64)>,
    caps: Option<Caps>,
    config: Option<ConfigMsg>,
    setup: Option<StreamSetup>,
    stream: Option<HostStream>,
    board: BoardView,
    seen_board: bool,
    failure: Option<LinkError>,
    nonce: u32,
    epoch: u8,
    now_us: u64,
    last_rx_us: u64,
    last_tx_us: u64,
    /// When a frame was last acknowledged (or nothing was waiting for an
    /// acknowledgement): NAKs and duplicates prove the board is there, not
    /// that the stream moves, so they do not count.
    last_progress_us: u64,
    /// When the pending request was first asked, and the damaged frames
    /// received by then (damage during a request proves a board is there).
    request_since_us: u64,
    request_bad_frames: u64,
    srtt_us: Option<f64>,
    rttvar_us: f64,
    rto_us: f64,
    /// Where the board was before the stream's START set its position to the
    /// stream's start, when that was somewhere else.
    rebased_from: Option<Axes<f64>>,
    /// Body bytes a DATA frame may fill: long frames on a clean line, short
    /// ones where bytes get damaged (see `adapt_frames`).
    frame_budget: usize,
    /// Frames, transmissions and bytes of the data frames acknowledged since
    /// the frame budget was last set.
    window_frames: u32,
    window_sends: u32,
    window_bytes: u64,
    /// The protocol version of the session (CAPS).
    version: u8,
    /// The last INPUTS answer.
    inputs: Option<InputsMsg>,
    pub stats: LinkStats,
}

fn seq_before(a: u8, b: u8) -> bool {
    (b.wrapping_sub(a) as i8) > 0
}

impl HostLink {
    /// `port` names the device in messages; `seed` makes the nonces and the
    /// first epoch differ between runs.
    pub fn new(opts: LinkOptions, port: &str, seed: u32) -> Self {
        Self {
            opts,
            port: port.to_string(),
            decoder: FrameDecoder::new(),
            phase: Phase::Idle,
            request: None,
            caps: None,
            config: None,
            setup: None,
            stream: None,
            board: BoardView {
                state: BoardState::Idle,
                fault: Fault::None,
                fault_axis: 0xff,
                free: 0,
                executed: 0,
                bad_frames: 0,
                soft_holds: 0,
                position: Axes {
                    n: 0,
                    v: [0.0; MAX_AXES],
                },
            },
            seen_board: false,
            failure: None,
            nonce: seed.wrapping_mul(2_654_435_761) | 1,
            epoch: (seed >> 8) as u8,
            now_us: 0,
            last_rx_us: 0,
            last_tx_us: 0,
            last_progress_us: 0,
            request_since_us: 0,
            request_bad_frames: 0,
            srtt_us: None,
            rttvar_us: 0.0,
            rto_us: opts.rto_initial_s * 1e6,
            rebased_from: None,
            frame_budget: FIRST_FRAME_BODY,
            window_frames: 0,
            window_sends: 0,
            window_bytes: 0,
            version: VERSION,
            inputs: None,
            stats: LinkStats::default(),
        }
    }

    pub fn options(&self) -> &LinkOptions {
        &self.opts
    }
    pub fn phase(&self) -> Phase {
        self.phase
    }
    pub fn caps(&self) -> Option<&Caps> {
        self.caps.as_ref()
    }
    pub fn board(&self) -> &BoardView {
        &self.board
    }
    pub fn take_failure(&mut self) -> Option<LinkError> {
        self.failure.take()
    }
    /// The protocol version agreed with the board (once it answered HELLO).
    pub fn version(&self) -> u8 {
        self.version
    }
    /// Whether the board has the probe input and the input query
    /// (version 2); the error to report otherwise.
    pub fn check_inputs(&self, what: &str) -> Result<(), LinkError> {
        if self.version >= VERSION_PROBE {
            return Ok(());
        }
        let name = self.caps.as_ref().map_or("?", |c| c.name.as_str());
        Err(LinkError::Unsupported(format!(
            "{what} needs kerf-link version {VERSION_PROBE} (the probe input and the input \
             query); the board '{name}' on {} speaks version {}",
            self.port, self.version
        )))
    }
    /// The outcome of this stream's probe, once the board gave it.
    pub fn probe_outcome(&self) -> Option<&ProbeMsg> {
        self.stream.as_ref().and_then(|s| s.probe.as_ref())
    }
    /// The board's inputs, from the last INPUTS answer.
    pub fn inputs(&self) -> Option<&InputsMsg> {
        self.inputs.as_ref()
    }
    /// Asks the board for its inputs (INPUT_REQ -> INPUTS, version 2), outside
    /// a stream.
    pub fn ask_inputs(&mut self, now_us: u64) -> Result<(), LinkError> {
        self.check_inputs("reading the board's inputs (M66)")?;
        let nonce = self.next_nonce();
        self.inputs = None;
        self.ask(Request::Inputs { nonce }, now_us);
        Ok(())
    }
    /// Samples the board has executed in this stream.
    pub fn executed(&self) -> u32 {
        self.stream.as_ref().map_or(0, |s| s.executed)
    }
    /// Samples pushed into this stream.
    pub fn pushed(&self) -> u32 {
        self.stream.as_ref().map_or(0, |s| s.next_index)
    }

    fn next_nonce(&mut self) -> u32 {
        self.nonce = self
            .nonce
            .wrapping_mul(1_664_525)
            .wrapping_add(1_013_904_223);
        self.nonce
    }

    fn ask(&mut self, r: Request, now_us: u64) {
        let deadline = now_us + (self.opts.timeout_s * 1e6) as u64;
        self.request = Some((r, None, deadline));
        self.request_since_us = now_us;
        self.request_bad_frames = self.stats.bad_frames_received;
        self.phase = Phase::Asking;
        self.now_us = now_us;
    }

    /// Asks the board what it is (HELLO -> CAPS).
    pub fn hello(&mut self, now_us: u64) {
        let nonce = self.next_nonce();
        self.ask(Request::Hello { nonce }, now_us);
    }

    /// Ends whatever stream the board runs and clears a latched fault (ABORT,
    /// until the board reports itself idle).
    pub fn reset_board(&mut self, now_us: u64) {
        self.ask(Request::Reset, now_us);
    }

    /// Sends the session configuration (CONFIG -> CONFIG_ACK). Needs CAPS.
    pub fn configure(&mut self, setup: &StreamSetup, now_us: u64) -> Result<(), LinkError> {
        let caps = self
            .caps
            .as_ref()
            .ok_or_else(|| LinkError::Usage("configure before the board answered HELLO".into()))?;
        let n = setup.axis_ids.len();
        if n == 0 || n > MAX_AXES || setup.steps_per_mm.len() != n || setup.axis_names.len() != n {
            return Err(LinkError::Usage(format!("{n} axes: a stream has 1 to 6")));
        }
        if n > usize::from(caps.max_axes) {
            return Err(LinkError::Unsupported(format!(
                "the board '{}' drives {} axes, the machine has {n}",
                caps.name, caps.max_axes
            )));
        }
        let period_ns = setup.period_s * 1e9;
        if !(period_ns >= f64::from(caps.period_min_ns)
            && period_ns <= f64::from(caps.period_max_ns))
        {
            return Err(LinkError::Unsupported(format!(
                "period_s = {} is outside the board's {} .. {} s",
                setup.period_s,
                f64::from(caps.period_min_ns) * 1e-9,
                f64::from(caps.period_max_ns) * 1e-9
            )));
        }
        let units_ok = match self.opts.units {
            Units::Quantised { bits } => caps.units_mask & 1 != 0 && bits <= caps.max_quantum_bits,
            Units::Exact => caps.units_mask & 2 != 0,
        };
        if !units_ok || !self.opts.units.valid() {
            return Err(LinkError::Unsupported(format!(
                "the board does not take {}",
                self.opts.units
            )));
        }
        let order = self.opts.order().min(caps.max_order);
        let watchdog_ms = (self.opts.watchdog_s * 1e3)
            .round()
            .clamp(1.0, f64::from(u16::MAX)) as u16;
        let msg = ConfigMsg {
            nonce: self.next_nonce(),
            version: self.version,
            period_s: setup.period_s,
            units: self.opts.units,
            order,
            watchdog_ms,
            axis_ids: Axes::from_slice(&setup.axis_ids),
            steps_per_mm: Axes::from_slice(&setup.steps_per_mm),
        };
        self.setup = Some(setup.clone());
        self.ask(Request::Config(msg), now_us);
        Ok(())
    }

    /// Starts a stream at `setup.start_mm` (START -> START_ACK). Needs CONFIG.
    pub fn start(&mut self, now_us: u64) -> Result<(), LinkError> {
        let (Some(setup), Some(_)) = (&self.setup, &self.config) else {
            return Err(LinkError::Usage(
                "start before the board accepted a configuration".into(),
            ));
        };
        let mut start = [0i64; MAX_AXES];
        for (slot, x) in setup.start_mm.iter().enumerate().take(setup.axis_ids.len()) {
            start[slot] = self
                .opts
                .units
                .to_link(*x)
                .ok_or_else(|| LinkError::Position {
                    index: 0,
                    axis: setup.axis_names[slot].clone(),
                    value_mm: *x,
                    units: self.opts.units.to_string(),
                })?;
        }
        let n = setup.axis_ids.len();
        self.epoch = self.epoch.wrapping_add(1);
        let buffer = self.caps.as_ref().map_or(1, |c| c.buffer_samples);
        let lead = (self.opts.lead_s / setup.period_s)
            .ceil()
            .clamp(1.0, f64::from(buffer.max(1))) as u16;
        let nonce = self.next_nonce();
        let r = Request::Start {
            nonce,
            epoch: self.epoch,
            prefill: lead,
            start: Axes {
                n: n as u8,
                v: start,
            },
        };
        self.ask(r, now_us);
        Ok(())
    }

    // -----------------------------------------------------------------------
    // receiving

    pub fn receive(&mut self, bytes: &[u8], now_us: u64) {
        self.now_us = now_us;
        self.stats.bytes_received += bytes.len() as u64;
        let mut decoder = std::mem::take(&mut self.decoder);
        // A damaged frame is life too (the board is there, the line noisy):
        // silence means an unplugged board; noise is bounded by the stall
        // limit instead (`poll`), which only acknowledgements reset.
        decoder.push(bytes, |frame| match frame {
            Ok(body) => match BoardMsg::decode(body) {
                Ok(m) => self.on_msg(m),
                Err(_) => {
                    self.stats.bad_frames_received += 1;
                    self.last_rx_us = now_us;
                }
            },
            Err(_) => {
                self.stats.bad_frames_received += 1;
                self.last_rx_us = now_us;
            }
        });
        self.decoder = decoder;
    }

    fn fail(&mut self, e: LinkError) {
        if self.failure.is_none() && self.phase != Phase::Failed {
            self.failure = Some(e);
        }
        self.phase = Phase::Failed;
        self.request = None;
    }

    fn on_msg(&mut self, m: BoardMsg) {
        self.last_rx_us = self.now_us;
        self.seen_board = true;
        // Ending, with every frame acknowledged: what is waited for is the
        // board's word that it executed the rest, and any whole frame may
        // carry it.
        if self
            .stream
            .as_ref()
            .is_some_and(|st| st.end.is_some() && st.outstanding.is_empty())
        {
            self.last_progress_us = self.now_us;
        }
        if self.phase == Phase::Failed {
            return;
        }
        match m {
            BoardMsg::Caps(c) => {
                if let Some((Request::Hello { nonce }, ..)) = self.request
                    && nonce == c.nonce
                {
                    self.request_answered();
                    if !(VERSION_MIN..=VERSION).contains(&c.version) {
                        self.fail(LinkError::Version {
                            board: c.version,
                            host_min: VERSION_MIN,
                            host_max: VERSION,
                        });
                        return;
                    }
                    self.version = c.version;
                    self.caps = Some(c);
                    self.phase = Phase::Ready;
                }
            }
            BoardMsg::ConfigAck { nonce, result } => {
                if let Some((Request::Config(c), ..)) = self.request
                    && c.nonce == nonce
                {
                    self.request_answered();
                    if result == Refusal::Ok {
                        self.config = Some(c);
                        self.phase = Phase::Ready;
                    } else {
                        self.fail(LinkError::Refused {
                            what: "the configuration",
                            reason: result.describe(),
                        });
                    }
                }
            }
            BoardMsg::StartAck {
                nonce,
                epoch,
                result,
                had_position,
                position,
            } => {
                if let Some((
                    Request::Start {
                        nonce: n,
                        epoch: e,
                        start,
                        ..
                    },
                    ..,
                )) = self.request
                    && n == nonce
                    && e == epoch
                {
                    self.request_answered();
                    self.board.position = position;
                    if result == Refusal::Ok {
                        let n = usize::from(start.n).min(MAX_AXES);
                        let moved = (0..n).any(|i| {
                            position.v.get(i) != Some(&self.opts.units.from_link(start.v[i]))
                        });
                        self.rebased_from = (had_position && moved).then_some(position);
                        self.begin_stream(epoch, start);
                    } else {
                        let reason = if result == Refusal::Position {
                            format!(
                                "the board is at {} but the program starts at {}",
                                self.describe_mm(position.as_slice()),
                                self.describe_raw(&start.v)
                            )
                        } else {
                            result.describe()
                        };
                        self.fail(LinkError::Refused {
                            what: "the start of the stream",
                            reason,
                        });
                    }
                }
            }
            BoardMsg::Ack(a) => self.on_ack(a),
            BoardMsg::Status(s) => self.on_status(s),
            BoardMsg::Inputs(i) => {
                if let Some((Request::Inputs { nonce }, ..)) = self.request
                    && nonce == i.nonce
                {
                    self.request_answered();
                    self.inputs = Some(i);
                    self.phase = Phase::Ready;
                }
            }
            BoardMsg::Probe(p) => {
                if self.phase != Phase::Streaming {
                    return;
                }
                let idle = self.board.state == BoardState::Idle;
                if let Some(st) = self.stream.as_mut()
                    && st.probe_armed
                    && st.epoch == p.epoch
                    && p.outcome.is_final()
                {
                    st.probe = Some(p);
                    if idle && st.probe_wait_since_us.is_some() {
                        self.phase = Phase::Done;
                    }
                }
            }
        }
    }

    /// The pending request got its answer. (Its round trip is not a sample
    /// for the stream's timer: a small frame on an empty line says little
    /// about full frames behind others.)
    fn request_answered(&mut self) {
        self.request = None;
    }

    fn begin_stream(&mut self, epoch: u8, start: Axes<i64>) {
        let Some(setup) = &self.setup else { return };
        let buffer = self
            .caps
            .as_ref()
            .map_or(1, |c| u32::from(c.buffer_samples));
        let lead = (self.opts.lead_s / setup.period_s).ceil().max(1.0);
        let target = (lead as u32).clamp(1, buffer.max(1));
        let n = setup.axis_ids.len();
        let order = self.config.map_or(self.opts.order(), |c| c.order);
        self.stream = Some(HostStream {
            epoch,
            units: self.opts.units,
            n,
            target,
            next_seq: 0,
            unsent: VecDeque::new(),
            outstanding: VecDeque::new(),
            predictor: Predictor::new(order, n),
            pending: Vec::with_capacity(MAX_BODY),
            pending_count: 0,
            pending_first: 0,
            pending_key: false,
            next_index: 0,
            last_key: 0,
            executed: 0,
            end: None,
            history: VecDeque::new(),
            start_raw: start.v,
            operator_hold: false,
            aborting: false,
            control: None,
            delivered_horizon_us: 0,
            rto_since_us: None,
            expiries: 0,
            last_expiry_us: 0,
            stalled_since_us: None,
            outage: false,
            probe_armed: false,
            probe: None,
            probe_wait_since_us: None,
            probe_asked_us: None,
        });
        self.board.state = BoardState::Priming;
        self.board.fault = Fault::None;
        self.phase = Phase::Streaming;
        self.last_progress_us = self.now_us;
    }

    fn on_status(&mut self, s: StatusMsg) {
        self.board.fault_axis = s.fault_axis;
        self.board.bad_frames = s.bad_frames;
        self.board.soft_holds = s.soft_holds;
        self.board.position = s.position;
        let ack = AckMsg {
            nak: false,
            epoch: s.epoch,
            next_seq: 0,
            sack: 0,
            free: s.free,
            executed: s.executed,
            state: s.state,
            fault: s.fault,
        };
        self.on_board_state(&ack);
    }

    fn on_ack(&mut self, a: AckMsg) {
        if a.nak {
            self.stats.naks += 1;
        } else {
            self.stats.acks += 1;
        }
        let reorder = self.caps.as_ref().map_or(0, |c| c.reorder_frames);
        let now = self.now_us;
        // The round trip of the newest frame this ack covers first (sent once:
        // Karn), which is the frame whose arrival the board is answering.
        let mut newest: Option<u64> = None;
        let (mut frames, mut sends, mut bytes) = (0u32, 0u32, 0u64);
        if let Some(st) = self.stream.as_mut()
            && st.epoch == a.epoch
            && self.phase == Phase::Streaming
        {
            // The latest first send of a frame this ack covers anew: one of
            // its copies arrived, so (the line being FIFO) every copy sent
            // before that one arrived too, or never will.
            let mut horizon = st.delivered_horizon_us;
            let mut note = |o: &Outgoing| {
                frames += 1;
                sends += o.sends;
                bytes += o.bytes.len() as u64;
                horizon = horizon.max(o.first_sent_us);
                if o.sends == 1
                    && let Some(t) = o.sent_us
                {
                    newest = Some(newest.map_or(t, |n| n.max(t)));
                }
            };
            while st
                .outstanding
                .front()
                .is_some_and(|o| seq_before(o.seq, a.next_seq))
            {
                if let Some(o) = st.outstanding.pop_front()
                    && !o.sacked
                {
                    note(&o);
                }
            }
            let mut highest_sacked = None;
            for (i, o) in st.outstanding.iter_mut().enumerate() {
                let k = o.seq.wrapping_sub(a.next_seq).wrapping_sub(1);
                let sacked = k < 32 && a.sack & (1 << k) != 0;
                if sacked && !o.sacked {
                    note(o);
                }
                o.sacked = sacked;
                if sacked {
                    highest_sacked = Some(i);
                }
            }
            st.delivered_horizon_us = horizon;
            if frames > 0 {
                st.rto_since_us = (!st.outstanding.is_empty()).then_some(now);
                st.stalled_since_us = st.rto_since_us;
                st.expiries = 0;
                // The first acknowledgement after an outage: what was sent
                // before the last expiry went nowhere, or the timer would
                // not have run out again.
                if std::mem::take(&mut st.outage) {
                    let since = st.last_expiry_us;
                    for o in st.outstanding.iter_mut() {
                        if !o.sacked && o.sent_us.is_some_and(|t| t < since) {
                            o.lost = true;
                        }
                    }
                }
            }
            for (i, o) in st.outstanding.iter_mut().enumerate() {
                let gap_before_sack = highest_sacked.is_some_and(|h| i < h);
                let nakked = a.nak && (o.seq == a.next_seq || reorder == 0);
                if !o.sacked && (gap_before_sack || nakked) {
                    o.missing = true;
                }
                if !o.sacked && o.sent_us.is_some_and(|t| t < horizon) {
                    o.lost = true;
                }
            }
        }
        if let Some(t) = newest {
            self.rtt_sample(now.saturating_sub(t) as f64);
        }
        if frames > 0 {
            self.last_progress_us = now;
        }
        self.adapt_frames(frames, sends, bytes);
        self.on_board_state(&a);
    }

    /// State, fault and progress from an ACK or a STATUS.
    fn on_board_state(&mut self, a: &AckMsg) {
        self.board.state = a.state;
        self.board.fault = a.fault;
        self.board.free = a.free;
        self.board.executed = a.executed;
        if let Some((Request::Reset, ..)) = self.request {
            match a.state {
                BoardState::Idle => {
                    self.request = None;
                    self.phase = Phase::Ready;
                }
                BoardState::Faulted => {
                    let detail =
                        format!("it stays faulted after an abort; {}", self.fault_detail());
                    self.fail(LinkError::Board {
                        fault: a.fault,
                        detail,
                        last: "none".into(),
                    });
                }
                _ => {}
            }
            return;
        }
        if self.phase != Phase::Streaming {
            return;
        }
        let Some(st) = self.stream.as_mut() else {
            return;
        };
        if a.epoch != st.epoch {
            let reason = format!(
                "it answers for another stream ({}, {} executed): it restarted",
                a.state, a.executed
            );
            self.lost(reason);
            return;
        }
        st.executed = st.executed.max(a.executed.min(st.next_index));
        let executed = st.executed;
        while st.history.len() > 1 && st.history.front().is_some_and(|(i, _)| i + 1 < executed) {
            st.history.pop_front();
        }
        if let Some((c, _)) = st.control {
            let done = match c {
                Control::Hold => {
                    matches!(
                        a.state,
                        BoardState::Holding
                            | BoardState::Held
                            | BoardState::Idle
                            | BoardState::Faulted
                    )
                }
                Control::Resume => !matches!(a.state, BoardState::Held | BoardState::Holding),
                Control::Abort => matches!(a.state, BoardState::Idle | BoardState::Faulted),
            };
            if done {
                st.control = None;
            }
        }
        match a.state {
            BoardState::Faulted => {
                let fault = a.fault;
                let detail = self.fault_detail();
                let last = self.describe_last();
                self.fail(LinkError::Board {
                    fault,
                    detail,
                    last,
                });
            }
            BoardState::Idle if st.probe_armed && !st.aborting => {
                // A probe stream ends where the probe stopped the board (or
                // at its end): done once the board has said how.
                if st.probe.is_some() {
                    self.phase = Phase::Done;
                } else {
                    st.probe_wait_since_us.get_or_insert(self.now_us);
                }
            }
            BoardState::Idle => {
                let finished = st.end.is_some_and(|n| a.executed == n);
                if st.aborting || finished {
                    if st.aborting && !finished {
                        let last = self.describe_last();
                        self.fail(LinkError::Aborted { last });
                    } else {
                        self.phase = Phase::Done;
                    }
                } else {
                    let reason = format!(
                        "it went idle after {} of {} samples",
                        a.executed, st.next_index
                    );
                    self.lost(reason);
                }
            }
            _ => {}
        }
    }

    fn fault_detail(&self) -> String {
        let axis = self
            .setup
            .as_ref()
            .and_then(|s| s.axis_names.get(usize::from(self.board.fault_axis)))
            .map_or_else(String::new, |n| format!("axis {n}, "));
        format!(
            "{axis}board at {}",
            self.describe_mm(self.board.position.as_slice())
        )
    }

    fn lost(&mut self, reason: String) {
        let last = self.describe_last();
        let port = self.port.clone();
        self.fail(LinkError::Lost { port, reason, last });
    }

    /// Declares the link dead from outside (the device went away).
    pub fn io_failed(&mut self, reason: String) {
        if self.phase == Phase::Failed {
            return;
        }
        if self.phase == Phase::Streaming {
            self.lost(reason);
        } else {
            let port = self.port.clone();
            self.fail(LinkError::Lost {
                port,
                reason,
                last: "none (no stream was running)".into(),
            });
        }
    }

    /// Sizes DATA frames for the line's byte error rate `e`, estimated from the
    /// transmissions frames needed: a frame of L bytes with h bytes of
    /// overhead carries (L - h) / L of payload and arrives with probability
    /// (1 - e)^L; their product is largest at L = (h + sqrt(h^2 + 4h/e)) / 2
    /// (47 bytes at e = 1 %, the largest frame below 0.02 %).
    fn adapt_frames(&mut self, frames: u32, sends: u32, bytes: u64) {
        self.window_frames += frames;
        self.window_sends += sends;
        self.window_bytes += bytes;
        if self.window_frames < 32 {
            return;
        }
        let loss = 1.0 - f64::from(self.window_frames) / f64::from(self.window_sends.max(1));
        let mean_len = self.window_bytes as f64 / f64::from(self.window_frames);
        let h = (DATA_HEADER + crate::frame::OVERHEAD) as f64;
        // A go-back-N board (R = 0) loses every frame behind a damaged one:
        // more, shorter frames do not pay there.
        let min_body = if self.caps.as_ref().is_some_and(|c| c.reorder_frames > 0) {
            MIN_FRAME_BODY
        } else {
            FIRST_FRAME_BODY
        };
        self.frame_budget = if loss <= 0.0 {
            MAX_BODY
        } else {
            let e = 1.0 - (1.0 - loss).powf(1.0 / mean_len.max(1.0));
            let best = (h + (h * h + 4.0 * h / e.max(1e-9)).sqrt()) / 2.0;
            (best as usize)
                .saturating_sub(crate::frame::OVERHEAD)
                .clamp(min_body, MAX_BODY)
        };
        self.window_frames = 0;
        self.window_sends = 0;
        self.window_bytes = 0;
    }

    /// The retransmission timeout's ceiling: RFC 6298 allows any above 60 s;
    /// it is a share of the stall limit here, so a frame is tried a few
    /// times before the host gives the board up.
    fn rto_max_us(&self) -> f64 {
        (REQUEST_PATIENCE * self.opts.timeout_s * 1e6 / 4.0).max(1e6)
    }

    /// RFC 6298's timeout from the estimate, without backoff.
    fn rto_estimate_us(&self) -> f64 {
        match self.srtt_us {
            Some(s) => (s + (4.0 * self.rttvar_us).max(1000.0)).clamp(5000.0, self.rto_max_us()),
            None => self.opts.rto_initial_s * 1e6,
        }
    }

    fn rtt_sample(&mut self, r: f64) {
        // RFC 6298.
        match self.srtt_us {
            None => {
                self.srtt_us = Some(r);
                self.rttvar_us = r / 2.0;
            }
            Some(s) => {
                self.rttvar_us = 0.75 * self.rttvar_us + 0.25 * (s - r).abs();
                self.srtt_us = Some(0.875 * s + 0.125 * r);
            }
        }
        self.rto_us = self.rto_estimate_us();
        self.stats.srtt_s = self.srtt_us.unwrap_or(r) * 1e-6;
    }

    // -----------------------------------------------------------------------
    // positions for messages

    fn describe_mm(&self, v: &[f64]) -> String {
        let names = self
            .setup
            .as_ref()
            .map(|s| s.axis_names.clone())
            .unwrap_or_default();
        let parts: Vec<String> = v
            .iter()
            .enumerate()
            .map(|(i, x)| format!("{} = {x}", names.get(i).map_or("?", String::as_str)))
            .collect();
        format!("{} mm", parts.join(", "))
    }

    fn describe_raw(&self, raw: &[i64; MAX_AXES]) -> String {
        let n = self.setup.as_ref().map_or(0, |s| s.axis_ids.len());
        let v: Vec<f64> = raw[..n]
            .iter()
            .map(|r| self.opts.units.from_link(*r))
            .collect();
        self.describe_mm(&v)
    }

    /// The last sample the board executed: (index, position in sample order),
    /// or `None` if it executed none of this stream yet.
    pub fn last_executed(&self) -> Option<(u32, [f64; MAX_AXES])> {
        let st = self.stream.as_ref()?;
        let idx = st.executed.checked_sub(1)?;
        let (_, raw) = st.history.iter().find(|(i, _)| *i == idx)?;
        let mut p = [0.0; MAX_AXES];
        for slot in 0..st.n {
            p[slot] = st.units.from_link(raw[slot]);
        }
        Some((idx, p))
    }

    /// Where the board was before this stream set its position, if that was
    /// not the stream's start ("re-based": the host owns the position).
    pub fn rebased_from(&self) -> Option<String> {
        self.rebased_from.map(|p| self.describe_mm(p.as_slice()))
    }

    /// The position of the stream's start, sample order.
    pub fn start_position(&self) -> Option<[f64; MAX_AXES]> {
        let st = self.stream.as_ref()?;
        let mut p = [0.0; MAX_AXES];
        for slot in 0..st.n {
            p[slot] = st.units.from_link(st.start_raw[slot]);
        }
        Some(p)
    }

    fn describe_last(&self) -> String {
        let n = self.setup.as_ref().map_or(0, |s| s.axis_ids.len());
        let period = self.setup.as_ref().map_or(0.0, |s| s.period_s);
        match self.last_executed() {
            Some((i, p)) => format!(
                "{i} (t = {} s) at {}",
                f64::from(i) * period,
                self.describe_mm(&p[..n])
            ),
            None => match self.start_position() {
                Some(p) => format!(
                    "none: the board is at the start, {}",
                    self.describe_mm(&p[..n])
                ),
                None => "none".into(),
            },
        }
    }

    // -----------------------------------------------------------------------
    // sending samples

    /// How many more samples may be pushed now: the lead-time target less
    /// what the board holds or is on its way to it.
    pub fn room(&self) -> u32 {
        match &self.stream {
            Some(st) if self.phase == Phase::Streaming && st.end.is_none() && !st.aborting => {
                st.target.saturating_sub(st.next_index - st.executed)
            }
            _ => 0,
        }
    }

    /// Queues one sample (link integers, sample order).
    pub fn push_sample(&mut self, raw: &[i64; MAX_AXES]) -> Result<(), LinkError> {
        let every = self.opts.keyframe_every.max(1);
        let spf = self.opts.samples_per_frame.max(1);
        let st = self
            .stream
            .as_mut()
            .ok_or_else(|| LinkError::Usage("sample before the stream started".into()))?;
        if st.end.is_some() {
            return Err(LinkError::Usage(
                "sample after the end of the stream".into(),
            ));
        }
        if st.pending_count == 0 {
            st.pending_first = st.next_index;
            st.pending_key = st.next_index == 0 || st.next_index - st.last_key >= every;
            if st.pending_key {
                st.last_key = st.next_index;
            }
        }
        let key = st.pending_key && st.pending_count == 0;
        let before = st.pending.len();
        st.predictor.encode(raw, key, &mut st.pending);
        let last = st.pending.len() - before;
        st.pending_count += 1;
        st.history.push_back((st.next_index, *raw));
        st.next_index += 1;
        self.stats.samples += 1;
        // Full: the sample count, the line's frame budget for one more sample
        // like this one, or no room left for a worst-case sample.
        let full = st.pending_count >= spf
            || DATA_HEADER + st.pending.len() + last > self.frame_budget
            || DATA_HEADER + st.pending.len() + st.n * crate::codec::MAX_VARINT > MAX_BODY;
        if full {
            self.close_frame();
        }
        Ok(())
    }

    /// Queues an event before the next sample.
    pub fn push_event(&mut self, event: BoardEvent) -> Result<(), LinkError> {
        if matches!(event, BoardEvent::Probe { .. }) {
            self.check_inputs("probing (G38.x)")?;
        }
        self.close_frame();
        let st = self
            .stream
            .as_mut()
            .ok_or_else(|| LinkError::Usage("event before the stream started".into()))?;
        let msg = HostMsg::Event {
            epoch: st.epoch,
            seq: st.next_seq,
            before_index: st.next_index,
            event,
        };
        if matches!(event, BoardEvent::Probe { .. }) {
            st.probe_armed = true;
        }
        Self::queue(st, &msg);
        Ok(())
    }

    /// Ends the stream after the samples pushed so far.
    pub fn end(&mut self) -> Result<(), LinkError> {
        self.close_frame();
        let st = self
            .stream
            .as_mut()
            .ok_or_else(|| LinkError::Usage("end before the stream started".into()))?;
        if st.end.is_none() {
            let msg = HostMsg::End {
                epoch: st.epoch,
                seq: st.next_seq,
                total: st.next_index,
            };
            Self::queue(st, &msg);
            st.end = Some(st.next_index);
        }
        Ok(())
    }

    /// Sends a partly filled frame when the board's lead runs short: the
    /// fewer samples the board holds, the smaller the frame may be.
    pub fn flush_if_hungry(&mut self) {
        let spf = u32::from(self.opts.samples_per_frame.max(1));
        let room = self.room();
        let Some(st) = &self.stream else { return };
        if st.pending_count == 0 {
            return;
        }
        let lead = st.pending_first.saturating_sub(st.executed);
        let threshold = (spf * lead).div_ceil(st.target.max(1)).max(1);
        if u32::from(st.pending_count) >= threshold || room == 0 {
            self.close_frame();
        }
    }

    fn close_frame(&mut self) {
        let Some(st) = self.stream.as_mut() else {
            return;
        };
        if st.pending_count == 0 {
            return;
        }
        let residuals = std::mem::take(&mut st.pending);
        let msg = HostMsg::Data {
            epoch: st.epoch,
            seq: st.next_seq,
            first_index: st.pending_first,
            keyframe: st.pending_key,
            count: st.pending_count,
            residuals: &residuals,
        };
        Self::queue(st, &msg);
        st.pending = residuals;
        st.pending.clear();
        st.pending_count = 0;
        self.stats.data_frames += 1;
    }

    fn queue(st: &mut HostStream, msg: &HostMsg<'_>) {
        let mut body = Vec::with_capacity(MAX_BODY);
        msg.encode(&mut body);
        let mut bytes = Vec::with_capacity(body.len() + 8);
        // Bodies are built within MAX_BODY above.
        let _ = encode_frame(&body, &mut bytes);
        st.unsent.push_back(Outgoing {
            seq: st.next_seq,
            bytes,
            sent_us: None,
            first_sent_us: 0,
            sends: 0,
            sacked: false,
            missing: false,
            lost: false,
        });
        st.next_seq = st.next_seq.wrapping_add(1);
    }

    // -----------------------------------------------------------------------
    // operator controls

    pub fn hold(&mut self) {
        if let Some(st) = self.stream.as_mut() {
            st.operator_hold = true;
            st.control = Some((Control::Hold, None));
        }
    }

    pub fn resume(&mut self) {
        if let Some(st) = self.stream.as_mut() {
            st.operator_hold = false;
            st.control = Some((Control::Resume, None));
        }
    }

    pub fn abort(&mut self) {
        if let Some(st) = self.stream.as_mut() {
            st.aborting = true;
            st.control = Some((Control::Abort, None));
        }
    }

    /// Ends a stream that is over from the host's point of view (done or
    /// failed) so a new one can start.
    pub fn reset_stream(&mut self) {
        self.stream = None;
        if matches!(self.phase, Phase::Done | Phase::Streaming) {
            self.phase = Phase::Ready;
        }
    }

    // -----------------------------------------------------------------------
    // transmitting

    fn send_msg(&mut self, msg: &HostMsg<'_>, out: &mut Vec<u8>) {
        let mut body = Vec::with_capacity(64);
        msg.encode(&mut body);
        let before = out.len();
        let _ = encode_frame(&body, out);
        self.stats.bytes_sent += (out.len() - before) as u64;
        self.stats.frames_sent += 1;
        self.last_tx_us = self.now_us;
    }

    /// Appends the bytes due at `now_us` (requests, frames, retransmissions,
    /// controls, heartbeats) to `out`, and checks the timeouts.
    pub fn poll(&mut self, now_us: u64, out: &mut Vec<u8>) {
        self.now_us = now_us;
        if self.phase == Phase::Failed {
            return;
        }
        self.poll_request(now_us, out);
        if self.phase == Phase::Failed {
            return;
        }
        if self.phase == Phase::Streaming {
            let silent_us = now_us.saturating_sub(self.last_rx_us);
            if silent_us as f64 > self.opts.timeout_s * 1e6 {
                self.lost(format!(
                    "no frame from it for {:.1} s",
                    silent_us as f64 * 1e-6
                ));
                return;
            }
            // Frames wait for an acknowledgement, or the end for the board's
            // last word (not while the operator holds the job).
            let waiting = self.stream.as_ref().is_some_and(|st| {
                !st.outstanding.is_empty() || (st.end.is_some() && !st.operator_hold)
            });
            if !waiting {
                self.last_progress_us = now_us;
            }
            let stalled_us = now_us.saturating_sub(self.last_progress_us);
            // The board answers (silence is the check above), but nothing
            // gets through: a noisy or slow line is given a bounded number of
            // timeouts, however many NAKs keep coming.
            let limit_us = REQUEST_PATIENCE * self.opts.timeout_s * 1e6;
            if stalled_us as f64 > limit_us {
                let sends = self
                    .stream
                    .as_ref()
                    .and_then(|st| st.outstanding.front())
                    .map_or(0, |o| o.sends);
                self.lost(format!(
                    "no frame acknowledged for {:.1} s although it answers ({} NAKs, {} damaged frames received so far; the oldest frame was sent {sends} times): the line loses what it carries",
                    stalled_us as f64 * 1e-6,
                    self.stats.naks,
                    self.stats.bad_frames_received,
                ));
                return;
            }
            self.poll_probe(now_us, out);
            if self.phase != Phase::Streaming {
                return;
            }
            self.poll_stream(now_us, out);
        }
        let heartbeat_us = (self.opts.watchdog_s * 1e6 / 4.0) as u64;
        if matches!(self.phase, Phase::Streaming | Phase::Ready | Phase::Done)
            && now_us.saturating_sub(self.last_tx_us) >= heartbeat_us
        {
            self.send_msg(&HostMsg::StatusRequest, out);
        }
    }

    /// A probe stream the board ended: PROBE_REQ until its outcome comes
    /// (every 20 ms; given up after the request patience).
    fn poll_probe(&mut self, now_us: u64, out: &mut Vec<u8>) {
        let Some(st) = self.stream.as_ref() else {
            return;
        };
        let (Some(since), None) = (st.probe_wait_since_us, st.probe.as_ref()) else {
            return;
        };
        let epoch = st.epoch;
        let asked = st.probe_asked_us;
        let waited_us = now_us.saturating_sub(since) as f64;
        if waited_us > REQUEST_PATIENCE * self.opts.timeout_s * 1e6 {
            self.lost(format!(
                "it ended the probe stream but gave no probe outcome for {:.1} s",
                waited_us * 1e-6
            ));
            return;
        }
        if asked.is_some_and(|t| now_us.saturating_sub(t) < 20_000) {
            return;
        }
        self.send_msg(&HostMsg::ProbeRequest { epoch }, out);
        if let Some(st) = self.stream.as_mut() {
            st.probe_asked_us = Some(now_us);
        }
    }

    fn poll_request(&mut self, now_us: u64, out: &mut Vec<u8>) {
        let Some((r, sent, deadline)) = self.request else {
            return;
        };
        if now_us > deadline {
            let what = match r {
                Request::Hello { .. } => "HELLO",
                Request::Config(_) => "CONFIG",
                Request::Start { .. } => "START",
                Request::Reset => "ABORT",
                Request::Inputs { .. } => "INPUT_REQ",
            };
            let port = self.port.clone();
            let damaged = self.stats.bad_frames_received - self.request_bad_frames;
            let asked_us = now_us.saturating_sub(self.request_since_us);
            let timeout_us = self.opts.timeout_s * 1e6;
            // A board is there: it answered before, or something (a damaged
            // frame, a status) came from it since.
            let alive = self.seen_board || damaged > 0 || self.last_rx_us > self.request_since_us;
            if alive && (asked_us as f64) < REQUEST_PATIENCE * timeout_us {
                // Damaged answers: a board is there on a noisy line. Ask on,
                // a bounded number of timeouts.
                self.request = Some((r, sent, now_us + timeout_us as u64));
                return;
            }
            let after_s = asked_us as f64 * 1e-6;
            self.fail(if alive {
                LinkError::Noisy {
                    port,
                    what,
                    damaged,
                    after_s,
                }
            } else {
                LinkError::NoAnswer {
                    port,
                    what,
                    after_s: self.opts.timeout_s,
                }
            });
            return;
        }
        // Requests are small and idempotent: ask again soon (every 20 to
        // 50 ms), but not before an answer could be back once a round trip
        // was measured (a slow line would queue copy after copy).
        let retry_us = match self.srtt_us {
            Some(_) => self
                .rto_us
                .clamp(20_000.0, (self.opts.timeout_s * 0.25e6).max(50_000.0)),
            None => self.rto_us.clamp(20_000.0, 50_000.0),
        } as u64;
        if sent.is_some_and(|t| now_us.saturating_sub(t) < retry_us) {
            return;
        }
        let msg = match r {
            Request::Hello { nonce } => HostMsg::Hello {
                nonce,
                version_min: VERSION_MIN,
                version_max: VERSION,
            },
            Request::Config(c) => HostMsg::Config(c),
            Request::Start {
                nonce,
                epoch,
                prefill,
                start,
            } => HostMsg::Start {
                nonce,
                epoch,
                prefill,
                start,
            },
            Request::Reset => HostMsg::Abort { epoch: 0xff },
            Request::Inputs { nonce } => HostMsg::InputRequest { nonce },
        };
        if sent.is_none() {
            // A delimiter first: whatever half frame the board holds is ended.
            out.push(0);
            self.stats.bytes_sent += 1;
        }
        self.send_msg(&msg, out);
        self.request = Some((r, Some(now_us), deadline));
    }

    fn poll_stream(&mut self, now_us: u64, out: &mut Vec<u8>) {
        // A board that keeps frames past a gap keeps `reorder_frames` of them:
        // more in flight would be dropped there.
        let reorder = self.caps.as_ref().map_or(0, |c| c.reorder_frames);
        let window = if reorder > 0 {
            self.opts.window_frames.min(reorder.saturating_add(1))
        } else {
            self.opts.window_frames
        };
        let window = usize::from(window.clamp(1, 32));
        let rto = self.rto_us as u64;
        let gap = self.srtt_us.map_or(rto / 2, |s| (s * 1.25) as u64 + 500);
        let buffer = self
            .caps
            .as_ref()
            .map_or(0, |c| u32::from(c.buffer_samples));
        let board = self.board;
        let Some(st) = self.stream.as_mut() else {
            return;
        };
        let mut sent_bytes = 0u64;
        let mut frames = 0u64;
        let mut retransmits = 0u64;
        // One retransmission timer for the stream (RFC 6298, 5.1-5.7): it
        // runs from the last acknowledgement of a new frame (or the first
        // send after none was waiting), and when it expires the oldest frame
        // not acknowledged goes again, alone, and the timeout doubles. On a
        // slow line every frame in flight is older than any sensible
        // timeout: timing each frame on its own sent them all again, copies
        // queued behind the first ones. What else was lost shows once that
        // copy is acknowledged (`lost`).
        //
        // Two expiries in a row with nothing acknowledged for longer than
        // the board's watchdog and four round trips are an outage, not a
        // slow line: then every frame older than the timeout goes again. So
        // does a go-back-N board's (R = 0): it dropped whatever came after
        // the frame it missed.
        let mut timed_out = st
            .rto_since_us
            .is_some_and(|t| now_us.saturating_sub(t) >= rto);
        if timed_out {
            st.expiries += 1;
            st.last_expiry_us = now_us;
        }
        // Without a measured round trip nothing tells the two apart.
        st.outage = st.expiries >= 2
            && self.srtt_us.is_some_and(|srtt| {
                let outage_us = (self.opts.watchdog_s * 1e6).max(4.0 * srtt);
                st.stalled_since_us
                    .is_some_and(|t| now_us.saturating_sub(t) as f64 >= outage_us)
            });
        let go_back = timed_out && (reorder == 0 || st.outage);
        let mut timer_frame_due = timed_out;
        let mut damaged_often = false;
        for o in st.outstanding.iter_mut() {
            if o.sacked {
                continue;
            }
            let age = o.sent_us.map_or(u64::MAX, |t| now_us.saturating_sub(t));
            let evidence = o.lost || (o.missing && age >= gap);
            let timeout = std::mem::take(&mut timer_frame_due) || (go_back && age >= rto);
            if evidence || timeout {
                damaged_often |= o.sends >= 2;
                out.extend_from_slice(&o.bytes);
                sent_bytes += o.bytes.len() as u64;
                frames += 1;
                retransmits += 1;
                o.sent_us = Some(now_us);
                o.sends += 1;
                o.missing = false;
                o.lost = false;
            }
        }
        while st.outstanding.len() < window
            && let Some(mut o) = st.unsent.pop_front()
        {
            out.extend_from_slice(&o.bytes);
            sent_bytes += o.bytes.len() as u64;
            frames += 1;
            o.sent_us = Some(now_us);
            o.first_sent_us = now_us;
            o.sends = 1;
            st.outstanding.push_back(o);
        }
        if st.rto_since_us.is_none() && !st.outstanding.is_empty() {
            st.stalled_since_us = Some(now_us);
        }
        if timed_out || (st.rto_since_us.is_none() && !st.outstanding.is_empty()) {
            st.rto_since_us = Some(now_us);
        }
        timed_out &= !st.outstanding.is_empty();
        // Underrun and watchdog holds resume once the board has its lead again.
        let mut auto_resume = false;
        if !st.operator_hold
            && !st.aborting
            && st.control.is_none()
            && board.state == BoardState::Held
            && matches!(board.fault, Fault::Underrun | Fault::Watchdog)
        {
            let board_holds = buffer.saturating_sub(u32::from(board.free));
            let all_in = st.end.is_some() && st.unsent.is_empty() && st.outstanding.is_empty();
            if board_holds >= st.target.min(buffer) || all_in {
                st.control = Some((Control::Resume, None));
                auto_resume = true;
            }
        }
        let mut control_msg = None;
        if let Some((c, sent)) = st.control {
            let retry = (rto).max(20_000);
            if sent.is_none_or(|t| now_us.saturating_sub(t) >= retry) {
                let epoch = st.epoch;
                control_msg = Some(match c {
                    Control::Hold => HostMsg::Hold { epoch },
                    Control::Resume => HostMsg::Resume { epoch },
                    Control::Abort => HostMsg::Abort { epoch },
                });
                st.control = Some((c, Some(now_us)));
            }
        }
        if frames > 0 {
            self.last_tx_us = now_us;
        }
        self.stats.bytes_sent += sent_bytes;
        self.stats.frames_sent += frames;
        self.stats.retransmits += retransmits;
        if auto_resume {
            self.stats.auto_resumes += 1;
        }
        if timed_out {
            self.stats.timeouts += 1;
            self.rto_us = (self.rto_us * 2.0).min(self.rto_max_us());
        }
        if damaged_often {
            // Frames need a third try: the frames made from now on are
            // shorter at once (each byte is a chance to be damaged), not
            // only after `adapt_frames` has counted 32 of them.
            let min_body = if reorder > 0 {
                MIN_FRAME_BODY
            } else {
                FIRST_FRAME_BODY
            };
            self.frame_budget = (self.frame_budget / 2).max(min_body);
        }
        if let Some(m) = control_msg {
            self.send_msg(&m, out);
        }
    }

    /// When `poll` next has something to do, at the latest.
    pub fn next_wakeup_us(&self) -> u64 {
        let mut t = self.now_us + 5_000;
        if let Some(since) = self.stream.as_ref().and_then(|st| st.rto_since_us) {
            t = t.min(since + self.rto_us as u64);
        }
        t
    }
}
