//! The board side of kerf-link, without IO: the protocol receiver and the
//! executor that plays samples on the board's own clock.
//!
//! A driver (the `kerf-board` binary, a test, a firmware main loop) feeds it
//! received bytes with [`Board::receive`], calls [`Board::tick`] once per sample
//! period, and sends what [`Board::take_output`] returns. Time comes in as
//! microseconds of a monotonic clock; nothing here reads a clock or a port.
//!
//! Execution keeps a playback position `tau` in sample indices (an integer
//! segment `seg` and a fraction `frac`) and a rate `rate` in samples per tick.
//! Running at rate 1 with `frac = 0` commands exactly one host sample per tick.
//! Hold, underrun, watchdog and abort lower the rate to 0 (the board stops
//! *on the path*, between or at samples), resume raises it back to 1; the rate
//! changes per tick by at most what keeps every axis within its acceleration
//! limit. After a resume an alignment phase runs slightly slower than 1 until
//! `frac` is back to 0, so the board again commands exact samples.

use std::collections::VecDeque;

use crate::codec::{self, MAX_ORDER, MAX_QUANTUM_BITS, Predictor};
use crate::frame::{FrameDecoder, FrameError, encode_frame};
use crate::wire::{
    AckMsg, Axes, Axes8, BoardEvent, BoardMsg, BoardState, Caps, ConfigMsg, Fault, HostMsg,
    InputsMsg, MAX_ANALOG_INPUTS, MAX_DIGITAL_INPUTS, ProbeMode, ProbeMsg, ProbeOutcome, Refusal,
    StatusMsg, Units, VERSION, VERSION_MIN, VERSION_PROBE,
};
use kerf_rt::MAX_AXES;

/// Frames past a gap a board may keep: the SACK bitmap has 32 bits.
pub const MAX_REORDER: u8 = 32;

/// Bytes of answers kept for a transmitter that does not take them (a
/// UART's transmit buffer); answers beyond are dropped. Requests are asked
/// again, so nothing is lost that matters.
const MAX_OUTPUT: usize = 4096;

/// The board's own limits for one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisLimits {
    /// Travel; a commanded position outside it trips the (simulated) limit switch.
    pub travel_mm: [f64; 2],
    /// Acceleration the board uses to stop or restart along the path.
    pub max_accel_mm_s2: f64,
    /// Highest step rate of the drive.
    pub max_step_rate_hz: f64,
}

/// What a board is: its capabilities and limits.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardSpec {
    pub name: String,
    /// Samples buffered ahead of execution.
    pub buffer_samples: u16,
    pub period_min_s: f64,
    pub period_max_s: f64,
    /// Frames past a gap the board keeps (0..=32; 0 is go-back-N).
    pub reorder_frames: u8,
    /// Limits by axis id (0 = x .. 5 = c); `None`: the board lacks that axis.
    pub axes: [Option<AxisLimits>; MAX_AXES],
    /// How often a streaming board acknowledges without being asked, seconds.
    pub ack_interval_s: f64,
    /// The newest protocol version the board speaks (1 or 2; a version-1
    /// board has no probe input and answers no input query).
    pub version: u8,
    /// What the (simulated) probe touches, in the machine coordinates the
    /// board executes (X Y Z by axis id); `None`: the probe input stays
    /// inactive unless a driver sets it ([`Board::set_probe_input`]).
    pub probe: Option<kerf_config::ProbeSurface>,
    /// Digital and analog inputs the board has (M66 P / E).
    pub digital_inputs: u8,
    pub analog_inputs: u8,
}

impl BoardSpec {
    /// A board for the machine of `config`: its axes, travel, acceleration and
    /// step rate limits.
    pub fn from_config(config: &kerf_config::Config) -> Self {
        let mut axes = [None; MAX_AXES];
        for (axis, id) in config.axes.iter().zip(config.axis_indices()) {
            if let Some(slot) = axes.get_mut(id) {
                *slot = Some(AxisLimits {
                    travel_mm: axis.travel_mm,
                    max_accel_mm_s2: axis.max_accel_mm_s2,
                    max_step_rate_hz: axis.max_step_rate_hz,
                });
            }
        }
        Self {
            name: "kerf-board".into(),
            buffer_samples: 1024,
            period_min_s: 1e-4,
            period_max_s: 0.1,
            reorder_frames: 31,
            axes,
            ack_interval_s: 0.01,
            version: VERSION,
            probe: config.probe,
            digital_inputs: 4,
            analog_inputs: 2,
        }
    }

    /// The CAPS answer to a HELLO.
    pub fn caps(&self, nonce: u32) -> Caps {
        self.caps_for(nonce, VERSION_MIN, self.version)
    }

    /// The CAPS answer to a HELLO asking for `min..=max`: the newest version
    /// both speak, or the board's own when they share none (the host then
    /// refuses it).
    pub fn caps_for(&self, nonce: u32, min: u8, max: u8) -> Caps {
        let own = self.version.clamp(VERSION_MIN, VERSION);
        let version = if max >= VERSION_MIN && min <= own {
            own.min(max)
        } else {
            own
        };
        Caps {
            nonce,
            version,
            max_axes: self.axes.iter().filter(|a| a.is_some()).count() as u8,
            buffer_samples: self.buffer_samples,
            period_min_ns: (self.period_min_s * 1e9).round() as u32,
            period_max_ns: (self.period_max_s * 1e9).round() as u32,
            reorder_frames: self.reorder_frames.min(MAX_REORDER),
            units_mask: 0b11,
            max_quantum_bits: MAX_QUANTUM_BITS,
            max_order: MAX_ORDER,
            name: self.name.clone(),
        }
    }
}

/// The configuration the host set with CONFIG.
#[derive(Debug, Clone, Copy)]
struct Session {
    nonce: u32,
    period_s: f64,
    units: Units,
    order: u8,
    watchdog_us: u64,
    n: usize,
    /// Axis id of each sample slot.
    ids: [u8; MAX_AXES],
    steps_per_mm: [f64; MAX_AXES],
    version: u8,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Target {
    Run,
    Hold,
    Stop,
}

/// One stream: receive window, decoded samples, playback.
#[derive(Debug)]
struct Stream {
    epoch: u8,
    start_nonce: u32,
    expected_seq: u8,
    /// Frames received past a gap, by sequence number.
    stash: Vec<(u8, Vec<u8>)>,
    predictor: Predictor,
    /// Index of the next sample to decode.
    next_index: u32,
    /// Decoded samples, sample order; `samples[0]` has index `base`.
    samples: VecDeque<[f64; MAX_AXES]>,
    /// Index of `samples[0]`; the start position is index -1.
    base: i64,
    events: VecDeque<(u32, BoardEvent)>,
    /// Total samples, once END came.
    end: Option<u32>,
    prefill: u32,
    /// Program time of sample 0 (TimeOrigin event).
    t0_s: f64,
    started: bool,
    seg: i64,
    frac: f64,
    rate: f64,
    target: Target,
    /// The armed probe (EVENT kind 6), whether one was armed in this stream,
    /// and its trip: outcome, sample index, commanded position.
    probe: ProbeMode,
    probe_armed: bool,
    probe_trip: Option<(ProbeOutcome, u32, [f64; MAX_AXES])>,
}

impl Stream {
    fn last_index(&self) -> i64 {
        self.base + self.samples.len() as i64 - 1
    }
    fn sample(&self, index: i64) -> Option<&[f64; MAX_AXES]> {
        usize::try_from(index - self.base)
            .ok()
            .and_then(|i| self.samples.get(i))
    }
    fn executed(&self) -> u32 {
        (self.seg + 1).max(0) as u32
    }
    fn buffered(&self) -> u32 {
        self.next_index.saturating_sub(self.executed())
    }
}

/// A host sample the playback reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Executed {
    pub index: u32,
    /// Program time: `t0_s + index * period_s`.
    pub t_s: f64,
    /// Position, sample order; exactly the decoded host sample.
    pub pos_mm: [f64; MAX_AXES],
}

/// What one tick did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Tick {
    /// The host sample the playback reached this tick.
    pub passed: Option<Executed>,
    /// The position commanded this tick, sample order (`None` when no stream runs).
    pub commanded: Option<[f64; MAX_AXES]>,
    /// The playback rate after this tick (1: one sample per tick).
    pub rate: f64,
}

/// Counters a board keeps.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BoardCounters {
    pub frames: u64,
    pub bad_frames: u64,
    pub malformed: u64,
    pub duplicates: u64,
    pub out_of_order: u64,
    pub beyond_window: u64,
    pub acks_sent: u64,
    pub naks_sent: u64,
    pub soft_holds: u64,
    /// Answers dropped because the transmit buffer was full (a host that
    /// asks and does not read).
    pub replies_dropped: u64,
}

/// The board: protocol state machine and executor.
pub struct Board {
    spec: BoardSpec,
    decoder: FrameDecoder,
    out: Vec<u8>,
    /// Answers to requests not yet handed to the transmitter.
    answers: Vec<BoardMsg>,
    session: Option<Session>,
    stream: Option<Stream>,
    state: BoardState,
    fault: Fault,
    /// Sample slot of the faulting axis, 0xff for none.
    fault_axis: u8,
    /// Commanded position by axis id.
    position: [f64; MAX_AXES],
    /// False until a START gave the board a position (a board without encoders).
    has_position: bool,
    /// Whether the board had a position before the last accepted START, and which.
    previous: (bool, Axes<f64>),
    /// The last stream's epoch, sequence and progress, kept after it ends for acks.
    last_epoch: u8,
    last_next_seq: u8,
    last_executed: u32,
    now_us: u64,
    last_rx_us: u64,
    last_ack_us: u64,
    /// The executed count the last ack carried.
    acked_executed: u32,
    last_nak_us: Option<u64>,
    ack_due: bool,
    nak_due: bool,
    status_due: bool,
    applied: Vec<(u32, BoardEvent)>,
    /// The probe input as a driver sets it (a firmware's pin); `None`: from
    /// the spec's surface.
    probe_input: Option<bool>,
    digital: u32,
    analog: [f64; MAX_ANALOG_INPUTS as usize],
    /// The outcome of the last stream that armed the probe, and whether it
    /// is still to be sent.
    last_probe: Option<ProbeMsg>,
    probe_due: bool,
    pub counters: BoardCounters,
}

impl Board {
    pub fn new(spec: BoardSpec) -> Self {
        Self {
            spec,
            decoder: FrameDecoder::new(),
            out: Vec::new(),
            answers: Vec::new(),
            session: None,
            stream: None,
            state: BoardState::Idle,
            fault: Fault::None,
            fault_axis: 0xff,
            position: [0.0; MAX_AXES],
            has_position: false,
            previous: (
                false,
                Axes {
                    n: 0,
                    v: [0.0; MAX_AXES],
                },
            ),
            last_epoch: 0,
            last_next_seq: 0,
            last_executed: 0,
            now_us: 0,
            last_rx_us: 0,
            last_ack_us: 0,
            acked_executed: 0,
            last_nak_us: None,
            ack_due: false,
            nak_due: false,
            status_due: false,
            applied: Vec::new(),
            probe_input: None,
            digital: 0,
            analog: [0.0; MAX_ANALOG_INPUTS as usize],
            last_probe: None,
            probe_due: false,
            counters: BoardCounters::default(),
        }
    }

    pub fn spec(&self) -> &BoardSpec {
        &self.spec
    }

    /// Sets the probe input (a firmware reads its pin; `None`: the spec's
    /// simulated surface decides).
    pub fn set_probe_input(&mut self, active: Option<bool>) {
        self.probe_input = active;
    }

    /// Sets digital input `index` (beyond the board's inputs: ignored).
    pub fn set_digital_input(&mut self, index: u8, level: bool) {
        if index < self.spec.digital_inputs.min(MAX_DIGITAL_INPUTS) {
            if level {
                self.digital |= 1 << index;
            } else {
                self.digital &= !(1 << index);
            }
        }
    }

    /// Sets analog input `index` (beyond the board's inputs, or not finite:
    /// ignored).
    pub fn set_analog_input(&mut self, index: u8, value: f64) {
        if index < self.spec.analog_inputs.min(MAX_ANALOG_INPUTS) && value.is_finite() {
            self.analog[usize::from(index)] = value;
        }
    }

    /// The probe input now: active when the commanded X Y Z is inside the
    /// spec's surface (or as a driver set it).
    pub fn probe_active(&self) -> bool {
        probe_level(self.probe_input, self.spec.probe.as_ref(), &self.position)
    }

    /// The outcome of the last stream that armed the probe.
    pub fn last_probe(&self) -> Option<&ProbeMsg> {
        self.last_probe.as_ref()
    }

    fn inputs(&self, nonce: u32) -> InputsMsg {
        let n = self.spec.analog_inputs.min(MAX_ANALOG_INPUTS);
        let mut analog = Axes8 {
            n,
            ..Axes8::default()
        };
        analog.v[..usize::from(n)].copy_from_slice(&self.analog[..usize::from(n)]);
        InputsMsg {
            nonce,
            probe: self.probe_active(),
            digital_count: self.spec.digital_inputs.min(MAX_DIGITAL_INPUTS),
            digital: self.digital,
            analog,
        }
    }

    fn probe_answer(&self, epoch: u8) -> ProbeMsg {
        if let Some(st) = &self.stream
            && st.epoch == epoch
        {
            let p = self.slot_position();
            return ProbeMsg {
                epoch,
                outcome: if st.probe_armed {
                    ProbeOutcome::Running
                } else {
                    ProbeOutcome::None
                },
                trip_index: 0,
                trip: p,
                rest: p,
            };
        }
        match self.last_probe {
            Some(m) if m.epoch == epoch => m,
            _ => ProbeMsg {
                epoch,
                outcome: ProbeOutcome::None,
                trip_index: 0,
                trip: Axes::default_n(0),
                rest: Axes::default_n(0),
            },
        }
    }
    pub fn state(&self) -> BoardState {
        self.state
    }
    pub fn fault(&self) -> Fault {
        self.fault
    }
    /// Samples executed in the current (or last) stream.
    pub fn executed(&self) -> u32 {
        self.stream
            .as_ref()
            .map_or(self.last_executed, Stream::executed)
    }
    /// The sample period of the session, once configured.
    pub fn period_s(&self) -> Option<f64> {
        self.session.map(|s| s.period_s)
    }
    /// Axis ids of the session's sample slots.
    pub fn axis_ids(&self) -> Vec<u8> {
        self.session
            .map_or_else(Vec::new, |s| s.ids[..s.n].to_vec())
    }
    /// The commanded position by axis id.
    pub fn position_by_id(&self) -> [f64; MAX_AXES] {
        self.position
    }
    /// A stream is buffered or playing.
    pub fn streaming(&self) -> bool {
        self.stream.is_some()
    }
    /// Samples the board could execute now without running low: what a driver
    /// without a clock (as fast as possible) checks before ticking.
    pub fn can_run_ahead(&self) -> bool {
        let Some(st) = &self.stream else { return false };
        match self.state {
            BoardState::Priming => st.end.is_some() || st.buffered() >= st.prefill,
            BoardState::Running => {
                st.end.is_some()
                    || (st.last_index() - st.seg) as f64 > 1.25 * self.stop_need(st) + 3.0
            }
            BoardState::Holding | BoardState::Stopping => true,
            _ => false,
        }
    }
    /// Events applied since the last call, with the sample index they preceded.
    pub fn take_applied(&mut self) -> Vec<(u32, BoardEvent)> {
        std::mem::take(&mut self.applied)
    }
    /// Bytes to send to the host: the answers to requests, then the status
    /// and acknowledgement that are due, made now with the board's latest
    /// state.
    ///
    /// Call it when the transmitter can take them, not before: acks and
    /// status reports are state, not events, so the ones that fell due while
    /// the transmitter was busy go out as one, current, ack. A board that
    /// queued an ack every 10 ms behind a line slower than that would tell the
    /// host an ever older state (seconds old after a while: the host waits on
    /// executed counts from the past and gives the board up).
    pub fn take_output(&mut self) -> Vec<u8> {
        for m in std::mem::take(&mut self.answers) {
            self.send(&m);
        }
        self.flush_replies();
        std::mem::take(&mut self.out)
    }

    /// Queues the answer to a request, once: a host that asked again while
    /// the answer waited for the transmitter gets one copy.
    fn answer(&mut self, m: BoardMsg) {
        if !self.answers.contains(&m) {
            self.answers.push(m);
        }
    }

    /// A hard fault from outside (a driver alarm, a limit switch input, the
    /// emergency stop): the board stops at once and drops the stream.
    pub fn inject_fault(&mut self, fault: Fault, slot: Option<usize>) {
        self.hard_fault(fault, slot.map_or(0xff, |s| s as u8));
    }

    // -----------------------------------------------------------------------
    // receiving

    /// Feeds bytes received from the host at `now_us`.
    pub fn receive(&mut self, bytes: &[u8], now_us: u64) {
        self.now_us = now_us;
        let mut decoder = std::mem::take(&mut self.decoder);
        decoder.push(bytes, |frame| match frame {
            Ok(body) => self.on_frame(body),
            Err(e) => self.on_bad_frame(e),
        });
        self.decoder = decoder;
    }

    fn on_bad_frame(&mut self, _e: FrameError) {
        self.counters.bad_frames += 1;
        if self.stream.is_some() {
            self.nak_due = true;
        } else {
            // Outside a stream there is nothing to NAK, but the host should
            // know a board is there and its line is noisy (not "no answer"):
            // a STATUS, one per transmission however many frames came damaged.
            self.status_due = true;
        }
    }

    fn on_frame(&mut self, body: &[u8]) {
        let msg = match HostMsg::decode(body) {
            Ok(m) => m,
            Err(_) => {
                self.counters.malformed += 1;
                return;
            }
        };
        self.counters.frames += 1;
        self.last_rx_us = self.now_us;
        match msg {
            HostMsg::Hello {
                nonce,
                version_min,
                version_max,
            } => {
                let caps = self.spec.caps_for(nonce, version_min, version_max);
                self.answer(BoardMsg::Caps(caps));
            }
            HostMsg::Config(c) => {
                let result = self.configure(&c);
                self.answer(BoardMsg::ConfigAck {
                    nonce: c.nonce,
                    result,
                });
            }
            HostMsg::Start {
                nonce,
                epoch,
                prefill,
                start,
            } => {
                let result = self.start(nonce, epoch, prefill, &start);
                let (had_position, position) = if result == Refusal::Ok {
                    self.previous
                } else {
                    (self.has_position, self.slot_position())
                };
                self.answer(BoardMsg::StartAck {
                    nonce,
                    epoch,
                    result,
                    had_position,
                    position,
                });
            }
            HostMsg::Data { .. } | HostMsg::Event { .. } | HostMsg::End { .. } => {
                self.on_sequenced(&msg, body)
            }
            HostMsg::Hold { epoch } => {
                if self.stream.as_ref().is_some_and(|s| s.epoch == epoch) {
                    self.hold(Fault::None);
                }
                self.status_due = true;
            }
            HostMsg::Resume { epoch } => {
                if self.stream.as_ref().is_some_and(|s| s.epoch == epoch) {
                    self.resume();
                }
                self.status_due = true;
            }
            HostMsg::Abort { .. } => {
                self.abort();
                self.status_due = true;
            }
            HostMsg::StatusRequest => self.status_due = true,
            // Version 2 (a version-1 board does not know them: no answer).
            HostMsg::ProbeRequest { epoch } if self.spec.version >= VERSION_PROBE => {
                let m = self.probe_answer(epoch);
                self.answer(BoardMsg::Probe(m));
            }
            HostMsg::InputRequest { nonce } if self.spec.version >= VERSION_PROBE => {
                let m = self.inputs(nonce);
                self.answer(BoardMsg::Inputs(m));
            }
            HostMsg::ProbeRequest { .. } | HostMsg::InputRequest { .. } => {
                self.counters.malformed += 1;
            }
        }
    }

    fn configure(&mut self, c: &ConfigMsg) -> Refusal {
        if self.session.is_some_and(|s| s.nonce == c.nonce) {
            return Refusal::Ok;
        }
        if c.version < VERSION_MIN || c.version > self.spec.version.min(VERSION) {
            return Refusal::Version;
        }
        if self.stream.is_some() {
            return Refusal::Busy;
        }
        if !(c.period_s.is_finite()
            && c.period_s >= self.spec.period_min_s
            && c.period_s <= self.spec.period_max_s)
        {
            return Refusal::Period;
        }
        if !c.units.valid() || c.order > MAX_ORDER {
            return Refusal::Units;
        }
        if c.watchdog_ms == 0 {
            return Refusal::Invalid;
        }
        let ids = c.axis_ids.as_slice();
        let steps = c.steps_per_mm.as_slice();
        if ids.is_empty() || ids.len() != steps.len() {
            return Refusal::Axes;
        }
        for (i, &id) in ids.iter().enumerate() {
            let known = self
                .spec
                .axes
                .get(usize::from(id))
                .is_some_and(|a| a.is_some());
            if !known || ids[..i].contains(&id) || !(steps[i].is_finite() && steps[i] > 0.0) {
                return Refusal::Axes;
            }
        }
        self.session = Some(Session {
            nonce: c.nonce,
            period_s: c.period_s,
            units: c.units,
            order: c.order,
            watchdog_us: u64::from(c.watchdog_ms) * 1000,
            n: ids.len(),
            ids: c.axis_ids.v,
            steps_per_mm: c.steps_per_mm.v,
            version: c.version,
        });
        Refusal::Ok
    }

    fn start(&mut self, nonce: u32, epoch: u8, prefill: u16, start: &Axes<i64>) -> Refusal {
        let Some(ses) = self.session else {
            return Refusal::NoSession;
        };
        if let Some(st) = &self.stream {
            return if st.epoch == epoch && st.start_nonce == nonce {
                Refusal::Ok
            } else {
                Refusal::Busy
            };
        }
        if self.state == BoardState::Faulted {
            return Refusal::Busy;
        }
        if usize::from(start.n) != ses.n {
            return Refusal::Axes;
        }
        let mut pos = [0.0; MAX_AXES];
        for (slot, &raw) in start.as_slice().iter().enumerate() {
            let x = ses.units.from_link(raw);
            if !x.is_finite() {
                return Refusal::Invalid;
            }
            pos[slot] = x;
        }
        // The host owns the position (this board has no encoders): the
        // stream's start becomes the board's position, without motion. The
        // answer says where the board was.
        self.previous = (self.has_position, self.slot_position());
        for slot in 0..ses.n {
            self.position[usize::from(ses.ids[slot])] = pos[slot];
        }
        self.has_position = true;
        let mut samples = VecDeque::with_capacity(usize::from(self.spec.buffer_samples) + 4);
        samples.push_back(pos);
        self.stream = Some(Stream {
            epoch,
            start_nonce: nonce,
            expected_seq: 0,
            stash: Vec::new(),
            predictor: Predictor::new(ses.order, ses.n),
            next_index: 0,
            samples,
            base: -1,
            events: VecDeque::new(),
            end: None,
            prefill: u32::from(prefill.clamp(1, self.spec.buffer_samples.max(1))),
            t0_s: 0.0,
            started: false,
            seg: -1,
            frac: 0.0,
            rate: 0.0,
            target: Target::Run,
            probe: ProbeMode::Off,
            probe_armed: false,
            probe_trip: None,
        });
        self.last_epoch = epoch;
        self.last_next_seq = 0;
        self.last_executed = 0;
        self.fault = Fault::None;
        self.fault_axis = 0xff;
        self.set_state(BoardState::Priming);
        Refusal::Ok
    }

    fn on_sequenced(&mut self, msg: &HostMsg<'_>, body: &[u8]) {
        let Some((epoch, seq)) = msg.seq() else {
            return;
        };
        let reorder = self.spec.reorder_frames.min(MAX_REORDER);
        let Some(st) = self.stream.as_mut() else {
            self.ack_due = true;
            return;
        };
        if st.epoch != epoch {
            self.ack_due = true;
            return;
        }
        let d = seq.wrapping_sub(st.expected_seq) as i8;
        if d < 0 {
            self.counters.duplicates += 1;
            self.ack_due = true;
            return;
        }
        if d > 0 {
            self.counters.out_of_order += 1;
            if d as u8 <= reorder {
                if !st.stash.iter().any(|(s, _)| *s == seq) {
                    st.stash.push((seq, body.to_vec()));
                }
            } else {
                self.counters.beyond_window += 1;
            }
            self.nak_due = true;
            return;
        }
        if !self.apply_sequenced(msg) {
            self.ack_due = true;
            return;
        }
        // Frames kept past the gap, now in order.
        while let Some(st) = self.stream.as_mut() {
            let next = st.expected_seq;
            let Some(i) = st.stash.iter().position(|(s, _)| *s == next) else {
                break;
            };
            let (_, kept) = st.stash.swap_remove(i);
            let Ok(m) = HostMsg::decode(&kept) else { break };
            if !self.apply_sequenced(&m) {
                if let Some(st) = self.stream.as_mut() {
                    st.stash.push((next, kept));
                }
                break;
            }
        }
        self.ack_due = true;
    }

    /// Applies the frame the window expects; false if it does not fit yet.
    fn apply_sequenced(&mut self, msg: &HostMsg<'_>) -> bool {
        let Some(ses) = self.session else {
            return false;
        };
        let capacity = u32::from(self.spec.buffer_samples);
        let Some(st) = self.stream.as_mut() else {
            return false;
        };
        match *msg {
            HostMsg::Data {
                first_index,
                keyframe,
                count,
                residuals,
                ..
            } => {
                if st.buffered() + u32::from(count) > capacity {
                    return false;
                }
                if first_index != st.next_index || st.end.is_some() {
                    self.hard_fault(Fault::Stream, 0xff);
                    return true;
                }
                let mut decoded = [[0.0; MAX_AXES]; 256];
                let mut k = 0usize;
                let mut finite = true;
                let res =
                    codec::decode_samples(&mut st.predictor, residuals, count, keyframe, |raw| {
                        for slot in 0..ses.n {
                            let x = ses.units.from_link(raw[slot]);
                            finite &= x.is_finite();
                            decoded[k][slot] = x;
                        }
                        k += 1;
                    });
                if res.is_err() || !finite {
                    self.hard_fault(Fault::Stream, 0xff);
                    return true;
                }
                st.samples.extend(decoded[..k].iter().copied());
                st.next_index += u32::from(count);
            }
            HostMsg::Event {
                before_index,
                event,
                ..
            } => {
                // A probe in a version-1 session is a protocol violation.
                let unknown =
                    matches!(event, BoardEvent::Probe { .. }) && ses.version < VERSION_PROBE;
                if before_index != st.next_index || unknown {
                    self.hard_fault(Fault::Stream, 0xff);
                    return true;
                }
                st.events.push_back((before_index, event));
            }
            HostMsg::End { total, .. } => {
                if total != st.next_index {
                    self.hard_fault(Fault::Stream, 0xff);
                    return true;
                }
                st.end = Some(total);
            }
            _ => return false,
        }
        st.expected_seq = st.expected_seq.wrapping_add(1);
        self.last_next_seq = st.expected_seq;
        true
    }

    // -----------------------------------------------------------------------
    // state changes

    fn set_state(&mut self, s: BoardState) {
        if self.state != s {
            self.state = s;
            self.status_due = true;
            self.ack_due = true;
        }
    }

    fn hold(&mut self, why: Fault) {
        let Some(st) = self.stream.as_mut() else {
            return;
        };
        match self.state {
            BoardState::Running => {
                st.target = Target::Hold;
                self.set_state(BoardState::Holding);
            }
            BoardState::Priming => {
                st.target = Target::Hold;
                st.rate = 0.0;
                self.set_state(BoardState::Held);
            }
            _ => return,
        }
        if why != Fault::None {
            self.fault = why;
            self.counters.soft_holds += 1;
        }
    }

    fn resume(&mut self) {
        if !self.fault.is_soft() {
            return;
        }
        let Some(st) = self.stream.as_mut() else {
            return;
        };
        if matches!(self.state, BoardState::Holding | BoardState::Held) {
            st.target = Target::Run;
            self.fault = Fault::None;
            let next = if st.started {
                BoardState::Running
            } else {
                BoardState::Priming
            };
            self.set_state(next);
        }
    }

    fn abort(&mut self) {
        if self.state == BoardState::Faulted {
            self.fault = Fault::None;
            self.fault_axis = 0xff;
            self.set_state(BoardState::Idle);
            return;
        }
        let Some(st) = self.stream.as_mut() else {
            return;
        };
        if st.rate > 0.0 {
            st.target = Target::Stop;
            self.set_state(BoardState::Stopping);
        } else {
            self.end_stream();
        }
    }

    fn end_stream(&mut self) {
        let rest = self.slot_position();
        if let Some(st) = self.stream.take() {
            self.last_executed = st.executed();
            self.last_next_seq = st.expected_seq;
            if st.probe_armed {
                let (outcome, trip_index, at) =
                    st.probe_trip
                        .unwrap_or((ProbeOutcome::NotTripped, 0, rest.v));
                self.last_probe = Some(ProbeMsg {
                    epoch: st.epoch,
                    outcome,
                    trip_index,
                    trip: Axes { n: rest.n, v: at },
                    rest,
                });
                self.probe_due = true;
            }
        }
        self.fault = Fault::None;
        self.set_state(BoardState::Idle);
    }

    fn hard_fault(&mut self, fault: Fault, slot: u8) {
        if let Some(st) = self.stream.take() {
            self.last_executed = st.executed();
            self.last_next_seq = st.expected_seq;
        }
        self.fault = fault;
        self.fault_axis = slot;
        self.set_state(BoardState::Faulted);
    }

    // -----------------------------------------------------------------------
    // executing

    /// Per axis of the current segment: speed (mm per sample), its share of
    /// the program's own acceleration `c` (0..=0.98) and the axis limit, mm/s^2.
    fn segment(&self, st: &Stream) -> [(f64, f64, f64); MAX_AXES] {
        let mut out = [(0.0, 0.0, 1.0); MAX_AXES];
        let Some(ses) = self.session else { return out };
        let (Some(a), Some(b)) = (st.sample(st.seg), st.sample(st.seg + 1)) else {
            return out;
        };
        let p = st.sample(st.seg - 1).unwrap_or(a);
        let t = ses.period_s;
        for slot in 0..ses.n {
            let Some(lim) = self
                .spec
                .axes
                .get(usize::from(ses.ids[slot]))
                .copied()
                .flatten()
            else {
                continue;
            };
            let v = (b[slot] - a[slot]).abs();
            let acc = (b[slot] - 2.0 * a[slot] + p[slot]).abs() / (t * t);
            out[slot] = (
                v,
                (acc / lim.max_accel_mm_s2).clamp(0.0, 0.98),
                lim.max_accel_mm_s2,
            );
        }
        out
    }

    /// Rate change per tick that keeps every axis within its acceleration
    /// limit on the current segment. Changing the rate by `dr` per tick adds
    /// `dr * v / T` to an axis' acceleration; between samples the board moves
    /// on chords, which carries the program's own acceleration `acc` scaled by
    /// the rate, so the ramp gets `a - rate * acc` (at least 2 % of `a`, so a
    /// stop always progresses).
    fn rate_step(&self, st: &Stream) -> f64 {
        let Some(ses) = self.session else { return 1.0 };
        let t = ses.period_s;
        let mut dr = f64::INFINITY;
        for (v, c, a) in self.segment(st).iter().take(ses.n) {
            if *v > 0.0 {
                dr = dr.min(a * (1.0 - st.rate * c) * t * t / v);
            }
        }
        if dr.is_finite() { dr.min(1.0) } else { 1.0 }
    }

    /// Samples a stop from the current rate covers: per axis the integral of
    /// the rate over the ramp, (v / (a T^2)) * int_0^r x / (1 - c x) dx, plus a
    /// margin of the rate and two samples.
    fn stop_need(&self, st: &Stream) -> f64 {
        let Some(ses) = self.session else { return 0.0 };
        let t = ses.period_s;
        let r = st.rate;
        let mut need = 0.0f64;
        for (v, c, a) in self.segment(st).iter().take(ses.n) {
            if *v <= 0.0 {
                continue;
            }
            let g = if *c < 1e-3 {
                r * r / 2.0 + c * r * r * r / 3.0
            } else {
                -r / c - (1.0 - c * r).ln() / (c * c)
            };
            need = need.max(v / (a * t * t) * g);
        }
        need + r + 2.0
    }

    /// Executes one period at `now_us`.
    pub fn tick(&mut self, now_us: u64) -> Tick {
        self.now_us = now_us;
        let mut tick = Tick::default();
        self.watchdog();
        if self.state == BoardState::Priming
            && let Some(st) = self.stream.as_mut()
            && (st.end.is_some() || st.buffered() >= st.prefill)
        {
            st.started = true;
            st.rate = 1.0;
            self.set_state(BoardState::Running);
        }
        if matches!(
            self.state,
            BoardState::Running | BoardState::Holding | BoardState::Stopping
        ) {
            self.play(&mut tick);
        }
        if let (Some(st), Some(ses)) = (&self.stream, self.session)
            && tick.commanded.is_none()
        {
            tick.rate = st.rate;
            let mut c = [0.0; MAX_AXES];
            for slot in 0..ses.n {
                c[slot] = self.position[usize::from(ses.ids[slot])];
            }
            tick.commanded = Some(c);
        }
        self.periodic_ack();
        tick
    }

    /// A streaming board acknowledges every `ack_interval_s`, and whenever it
    /// executed a frame's worth of samples since its last ack: the host's
    /// flow control runs on the executed count the acks carry.
    fn periodic_ack(&mut self) {
        let Some(st) = &self.stream else { return };
        let interval_us = (self.spec.ack_interval_s * 1e6) as u64;
        if self.now_us.saturating_sub(self.last_ack_us) >= interval_us
            || st.executed().saturating_sub(self.acked_executed) >= 32
        {
            self.ack_due = true;
        }
    }

    /// Between ticks (a driver without a clock): the watchdog and the periodic ack.
    pub fn poll(&mut self, now_us: u64) {
        self.now_us = now_us;
        self.watchdog();
        self.periodic_ack();
    }

    fn watchdog(&mut self) {
        let Some(ses) = self.session else { return };
        if self.stream.is_none() || self.now_us.saturating_sub(self.last_rx_us) <= ses.watchdog_us {
            return;
        }
        if matches!(self.state, BoardState::Running | BoardState::Priming) {
            self.hold(Fault::Watchdog);
        }
    }

    fn play(&mut self, tick: &mut Tick) {
        let Some(ses) = self.session else { return };
        let dr = match &self.stream {
            Some(st) => self.rate_step(st),
            None => return,
        };
        // Run low before the end of the stream: hold on the path while samples remain.
        if self.state == BoardState::Running
            && let Some(st) = &self.stream
            && st.end.is_none()
        {
            let ahead = (st.last_index() - st.seg) as f64 - st.frac;
            if ahead < 1.25 * self.stop_need(st) + 2.0 {
                self.hold(Fault::Underrun);
            }
        }
        let Some(st) = self.stream.as_mut() else {
            return;
        };
        let target_rate = if st.target == Target::Run { 1.0 } else { 0.0 };
        if st.rate < target_rate {
            st.rate = (st.rate + dr).min(1.0);
        } else if st.rate > target_rate {
            st.rate = (st.rate - dr).max(0.0);
        }
        tick.rate = st.rate;
        let mut step = st.rate;
        let mut aligned = false;
        if st.target == Target::Run && st.rate >= 1.0 && st.frac > 0.0 {
            let d = dr.min(st.frac);
            step = 1.0 - d;
            aligned = d == st.frac;
        }
        let last = st.last_index();
        let mut passed = None;
        if step > 0.0 {
            if st.seg >= last {
                passed = None;
                st.frac = 0.0;
                st.rate = 0.0;
                if st.end.is_none() {
                    // Nothing left to play and the anticipation did not catch it.
                    self.fault = Fault::Underrun;
                    self.counters.soft_holds += 1;
                    st.target = Target::Hold;
                }
            } else if aligned {
                st.seg += 1;
                st.frac = 0.0;
                passed = Some(st.seg);
            } else {
                let f = st.frac + step;
                if f >= 1.0 {
                    st.seg += 1;
                    st.frac = f - 1.0;
                    passed = Some(st.seg);
                } else {
                    st.frac = f;
                }
                if st.frac > 0.0 && st.seg >= last {
                    st.frac = 0.0;
                }
            }
        }
        // The commanded position: a sample, or a point on the chord to the next one.
        let Some(a) = st.sample(st.seg).copied() else {
            return;
        };
        let mut commanded = a;
        if st.frac > 0.0
            && let Some(b) = st.sample(st.seg + 1)
        {
            for slot in 0..ses.n {
                commanded[slot] = a[slot] + (b[slot] - a[slot]) * st.frac;
            }
        }
        if let Some(k) = passed
            && k >= 0
        {
            let k = k as u32;
            while st.events.front().is_some_and(|(i, _)| *i <= k) {
                if let Some(e) = st.events.pop_front() {
                    if let (_, BoardEvent::TimeOrigin { t0_s }) = e {
                        st.t0_s = t0_s;
                    }
                    if let (_, BoardEvent::Probe { mode }) = e {
                        st.probe = mode;
                        if mode != ProbeMode::Off && st.probe_trip.is_none() {
                            st.probe_armed = true;
                            // Armed where the board stands (before this
                            // tick's motion): already in the state that trips it?
                            let now = probe_level(
                                self.probe_input,
                                self.spec.probe.as_ref(),
                                &self.position,
                            );
                            if mode.trips_on(now) {
                                let mut at = [0.0; MAX_AXES];
                                for slot in 0..ses.n {
                                    at[slot] = self.position[usize::from(ses.ids[slot])];
                                }
                                st.probe_trip = Some((ProbeOutcome::AlreadyTripped, k, at));
                                st.probe = ProbeMode::Off;
                            }
                        }
                    }
                    self.applied.push(e);
                }
            }
            tick.passed = Some(Executed {
                index: k,
                t_s: st.t0_s + f64::from(k) * ses.period_s,
                pos_mm: a,
            });
        }
        // Keep the sample before the segment for the acceleration estimate.
        while st.base < st.seg - 1 && st.samples.len() > 2 {
            st.samples.pop_front();
            st.base += 1;
        }
        let done = st
            .end
            .is_some_and(|n| st.seg + 1 >= i64::from(n) && st.frac == 0.0);
        let stopped = st.rate == 0.0;
        let target = st.target;
        if done {
            while let Some(e) = st.events.pop_front() {
                self.applied.push(e);
            }
        }
        tick.commanded = Some(commanded);
        if self.check_limits(&ses, &commanded).is_some() {
            return;
        }
        for slot in 0..ses.n {
            self.position[usize::from(ses.ids[slot])] = commanded[slot];
        }
        // The probe: the input read at the position commanded this tick. On
        // a trip the position is latched and the board stops on the path as
        // for an abort (its own ramp), then ends the stream.
        if let Some(st) = self.stream.as_mut() {
            let mut stop = matches!(st.probe_trip, Some((ProbeOutcome::AlreadyTripped, ..)))
                && st.target != Target::Stop;
            if st.probe != ProbeMode::Off
                && st.probe_trip.is_none()
                && st.probe.trips_on(probe_level(
                    self.probe_input,
                    self.spec.probe.as_ref(),
                    &self.position,
                ))
            {
                st.probe_trip = Some((ProbeOutcome::Tripped, st.executed(), commanded));
                st.probe = ProbeMode::Off;
                stop = true;
            }
            if stop && !done {
                st.target = Target::Stop;
                if st.rate == 0.0 {
                    self.end_stream();
                    return;
                }
                self.set_state(BoardState::Stopping);
                return;
            }
        }
        if done {
            self.end_stream();
        } else if stopped {
            match target {
                Target::Stop => self.end_stream(),
                _ => self.set_state(BoardState::Held),
            }
        }
    }

    /// Travel and step-rate limits of a commanded position; trips a hard fault.
    fn check_limits(&mut self, ses: &Session, commanded: &[f64; MAX_AXES]) -> Option<usize> {
        for slot in 0..ses.n {
            let id = usize::from(ses.ids[slot]);
            let Some(lim) = self.spec.axes.get(id).copied().flatten() else {
                continue;
            };
            let x = commanded[slot];
            if x < lim.travel_mm[0] || x > lim.travel_mm[1] {
                self.hard_fault(Fault::LimitSwitch, slot as u8);
                return Some(slot);
            }
            let rate_hz = (x - self.position[id]).abs() * ses.steps_per_mm[slot] / ses.period_s;
            if rate_hz > lim.max_step_rate_hz * (1.0 + 1e-9) {
                self.hard_fault(Fault::StepRate, slot as u8);
                return Some(slot);
            }
        }
        None
    }

    // -----------------------------------------------------------------------
    // replies

    fn slot_position(&self) -> Axes<f64> {
        let mut p = Axes {
            n: 0,
            v: [0.0; MAX_AXES],
        };
        if let Some(ses) = self.session {
            p.n = ses.n as u8;
            for slot in 0..ses.n {
                p.v[slot] = self.position[usize::from(ses.ids[slot])];
            }
        }
        p
    }

    fn ack(&self, nak: bool) -> AckMsg {
        let (epoch, next_seq, sack, free, executed) = match &self.stream {
            Some(st) => {
                let mut sack = 0u32;
                for (s, _) in &st.stash {
                    let k = s.wrapping_sub(st.expected_seq).wrapping_sub(1);
                    if k < 32 {
                        sack |= 1 << k;
                    }
                }
                let free = u32::from(self.spec.buffer_samples).saturating_sub(st.buffered());
                (st.epoch, st.expected_seq, sack, free as u16, st.executed())
            }
            None => (
                self.last_epoch,
                self.last_next_seq,
                0,
                self.spec.buffer_samples,
                self.last_executed,
            ),
        };
        AckMsg {
            nak,
            epoch,
            next_seq,
            sack,
            free,
            executed,
            state: self.state,
            fault: self.fault,
        }
    }

    fn status(&self) -> StatusMsg {
        let a = self.ack(false);
        StatusMsg {
            epoch: a.epoch,
            state: self.state,
            fault: self.fault,
            fault_axis: self.fault_axis,
            executed: a.executed,
            buffered: self
                .stream
                .as_ref()
                .map_or(0, |s| s.buffered().min(u32::from(u16::MAX)) as u16),
            free: a.free,
            bad_frames: self.counters.bad_frames.min(u64::from(u32::MAX)) as u32,
            soft_holds: self.counters.soft_holds.min(u64::from(u16::MAX)) as u16,
            position: self.slot_position(),
        }
    }

    fn send(&mut self, msg: &BoardMsg) {
        if self.out.len() >= MAX_OUTPUT {
            self.counters.replies_dropped += 1;
            return;
        }
        let mut body = Vec::with_capacity(64);
        msg.encode(&mut body);
        // Board messages are all far below the frame limit.
        let _ = encode_frame(&body, &mut self.out);
    }

    fn flush_replies(&mut self) {
        // A probe's outcome before the status that says the stream ended.
        if self.probe_due {
            if let Some(m) = self.last_probe {
                self.send(&BoardMsg::Probe(m));
            }
            self.probe_due = false;
        }
        // The status first: a host that stops at a fault in the ack has the
        // fault's axis and position already.
        if self.status_due {
            let s = self.status();
            self.send(&BoardMsg::Status(s));
            self.status_due = false;
        }
        if self.nak_due {
            let recent = self
                .last_nak_us
                .is_some_and(|t| self.now_us.saturating_sub(t) < 1000);
            if recent {
                // NAKs are rate limited; the selective ack still goes out.
                self.ack_due = true;
            } else {
                let m = self.ack(true);
                self.acked_executed = m.executed;
                self.send(&BoardMsg::Ack(m));
                self.counters.naks_sent += 1;
                self.last_nak_us = Some(self.now_us);
                self.last_ack_us = self.now_us;
                self.ack_due = false;
            }
            self.nak_due = false;
        }
        if self.ack_due {
            let m = self.ack(false);
            self.acked_executed = m.executed;
            self.send(&BoardMsg::Ack(m));
            self.counters.acks_sent += 1;
            self.last_ack_us = self.now_us;
            self.ack_due = false;
        }
    }
}

/// The probe input's level: as a driver set it, else whether the X Y Z
/// (by axis id) is inside the surface.
fn probe_level(
    set: Option<bool>,
    surface: Option<&kerf_config::ProbeSurface>,
    position: &[f64; MAX_AXES],
) -> bool {
    set.unwrap_or_else(|| {
        surface.is_some_and(|s| s.inside([position[0], position[1], position[2]]))
    })
}
