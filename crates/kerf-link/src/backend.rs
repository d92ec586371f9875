//! The `board` backend: streams samples over kerf-link to a board on a serial
//! device (a firmware, or `kerf-board` on a pseudo-terminal).
//!
//! [`BoardBackend::open`] opens the port and checks a board answers (HELLO);
//! [`Backend::start`] clears whatever stream the board had (ABORT), sends the
//! session (CONFIG) and starts a stream (START), then hands the port to an IO
//! thread. `execute` checks and converts a sample and passes it to that thread
//! through a lock-free ring (rtrb): it waits (sleeping 200 us at a time, no
//! lock, no allocation) when the ring is full because the board's lead is,
//! which is what [`Pacing::OwnClock`] allows; the wait ends when the IO
//! thread takes an item or gives the board up (`timeout_s`). The IO thread reads acks, retransmits,
//! keeps the lead, and answers [`BoardControl`] commands.
//!
//! When the board disappears (the device closes, reads fail, or nothing comes
//! back for `timeout_s`), the next `execute` or `finish` returns an error that
//! says so and names the last sample the board executed; nothing panics, and
//! [`BoardBackend::reopen`] (or the next `start`) opens the device again.

use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use kerf_config::Positions;
use kerf_rt::{Backend, BackendError, Event, MAX_AXES, Pacing, Sample, Setup};
use serialport::SerialPort;

use crate::error::LinkError;
use crate::host::{BoardView, HostLink, LinkOptions, LinkStats, Phase, StreamSetup};
use crate::wire::{BoardEvent, InputsMsg, ProbeMode, ProbeMsg, Units};

/// Axis ids in kerf's order.
const AXIS_NAMES: [&str; MAX_AXES] = ["x", "y", "z", "a", "b", "c"];

/// A monotonic clock in microseconds, shared by the backend and its thread.
#[derive(Debug, Clone, Copy)]
struct Clock(Instant);

impl Clock {
    fn now_us(&self) -> u64 {
        self.0.elapsed().as_micros() as u64
    }
}

/// The link settings of a machine configuration's `[board]` table.
pub fn link_options(config: &kerf_config::Config) -> Result<LinkOptions, LinkError> {
    let b = &config.board;
    let units = match b.positions {
        Positions::Exact => Units::Exact,
        Positions::Quantised => Units::Quantised {
            bits: b.quantum_bits,
        },
    };
    if !units.valid() {
        return Err(LinkError::Unsupported(format!(
            "board.quantum_bits = {}: expected 0..=30",
            b.quantum_bits
        )));
    }
    for (key, v) in [
        ("lead_s", b.lead_s),
        ("watchdog_s", b.watchdog_s),
        ("timeout_s", b.timeout_s),
    ] {
        if !(v.is_finite() && v > 0.0) {
            return Err(LinkError::Unsupported(format!(
                "board.{key} = {v}: expected a positive number of seconds"
            )));
        }
    }
    if b.timeout_s <= b.watchdog_s {
        return Err(LinkError::Unsupported(format!(
            "board.timeout_s = {} must exceed board.watchdog_s = {} (the board holds before the host gives it up)",
            b.timeout_s, b.watchdog_s
        )));
    }
    Ok(LinkOptions {
        units,
        lead_s: b.lead_s,
        watchdog_s: b.watchdog_s,
        timeout_s: b.timeout_s,
        ..LinkOptions::default()
    })
}

/// What the backend's IO thread publishes while a stream runs.
#[derive(Debug, Clone, Default)]
pub struct LinkSnapshot {
    pub board: Option<BoardView>,
    pub stats: LinkStats,
    /// Samples executed by the board in this stream.
    pub executed: u32,
    /// Samples handed to the link in this stream.
    pub pushed: u32,
    /// The last sample the board executed: (index, position in sample order).
    pub last_executed: Option<(u32, [f64; MAX_AXES])>,
}

const CTL_NONE: u8 = 0;
const CTL_HOLD: u8 = 1;
const CTL_RESUME: u8 = 2;
const CTL_ABORT: u8 = 3;

#[derive(Debug, Default)]
struct Shared {
    /// The operator command waiting for the IO thread (CTL_*).
    control: AtomicU8,
    snapshot: Mutex<LinkSnapshot>,
    /// The board ended the stream at its probe's outcome (lock-free: the
    /// motion source reads it per sample).
    probe_done: AtomicBool,
}

/// Hold, resume and abort the board itself, from any thread. (The realtime
/// loop's feed hold acts on the sample stream; this acts at the board, at once,
/// decelerating along the buffered path.)
#[derive(Debug, Clone)]
pub struct BoardControl {
    shared: Arc<Shared>,
}

impl BoardControl {
    pub fn hold(&self) {
        self.shared.control.store(CTL_HOLD, Ordering::Release);
    }
    pub fn resume(&self) {
        self.shared.control.store(CTL_RESUME, Ordering::Release);
    }
    pub fn abort(&self) {
        self.shared.control.store(CTL_ABORT, Ordering::Release);
    }
    /// The board has given the outcome of the stream's probe (it stopped
    /// the probe move, or ran it to the end): the rest of the move's samples
    /// are not needed. Lock-free.
    pub fn probe_done(&self) -> bool {
        self.shared.probe_done.load(Ordering::Acquire)
    }

    pub fn snapshot(&self) -> LinkSnapshot {
        self.shared
            .snapshot
            .lock()
            .map(|s| s.clone())
            .unwrap_or_default()
    }
}

enum Item {
    Sample([i64; MAX_AXES]),
    Event(BoardEvent),
    End,
}

struct IoDone {
    port: Option<Box<dyn SerialPort>>,
    link: HostLink,
}

struct Io {
    tx: rtrb::Producer<Item>,
    handle: JoinHandle<IoDone>,
}

/// The `board` backend.
pub struct BoardBackend {
    port_name: String,
    baud: u32,
    opts: LinkOptions,
    /// (name, steps per mm) of every configured axis.
    machine_axes: Vec<(String, f64)>,
    clock: Clock,
    seed: u32,
    port: Option<Box<dyn SerialPort>>,
    link: Option<HostLink>,
    io: Option<Io>,
    shared: Arc<Shared>,
    /// The stream being fed: period, axes, units.
    period_s: f64,
    axis_names: Vec<String>,
    /// Samples accepted by `execute` in this stream, and sample 0's time.
    index: u32,
    t0_s: f64,
    started_at: Option<Instant>,
    /// The error that ended the current stream, for calls after it.
    failure: Option<String>,
    /// The probe to arm at the start of the next stream (version 2).
    probe_next: Option<ProbeMode>,
    /// The board ended this stream at its probe's trip: the samples still
    /// coming are not sent (the move was cut short there).
    probe_ended: bool,
}

impl BoardBackend {
    /// Opens `port` with the machine's `[board]` settings and checks that a
    /// kerf-link board answers.
    pub fn open(port: &str, config: &kerf_config::Config) -> Result<Self, LinkError> {
        Self::open_with(port, config, link_options(config)?)
    }

    /// As [`BoardBackend::open`], with explicit link options.
    pub fn open_with(
        port: &str,
        config: &kerf_config::Config,
        opts: LinkOptions,
    ) -> Result<Self, LinkError> {
        let seed =
            std::process::id() ^ (Instant::now().elapsed().subsec_nanos() << 7) ^ 0x9e37_79b9;
        let mut b = Self {
            port_name: port.to_string(),
            baud: config.board.baud,
            opts,
            machine_axes: config
                .axes
                .iter()
                .map(|a| (a.name.clone(), a.steps_per_mm))
                .collect(),
            clock: Clock(Instant::now()),
            seed,
            port: None,
            link: None,
            io: None,
            shared: Arc::new(Shared::default()),
            period_s: config.period_s,
            axis_names: Vec::new(),
            index: 0,
            t0_s: 0.0,
            started_at: None,
            failure: None,
            probe_next: None,
            probe_ended: false,
        };
        b.reopen()?;
        Ok(b)
    }

    /// Opens the device again and greets the board (after it disappeared, or
    /// to check it is there). Ends a stream the host still had.
    pub fn reopen(&mut self) -> Result<(), LinkError> {
        let _ = self.collect(true);
        self.port = None;
        self.link = None;
        let mut port = serialport::new(&self.port_name, self.baud)
            .timeout(Duration::from_millis(1))
            .open()
            .map_err(|e| LinkError::Open {
                port: self.port_name.clone(),
                reason: e.to_string(),
            })?;
        let _ = port.clear(serialport::ClearBuffer::Input);
        self.seed = self.seed.wrapping_add(0x6d2b_79f5);
        let mut link = HostLink::new(self.opts, &self.port_name, self.seed);
        link.hello(self.clock.now_us());
        pump_until(&mut *port, &mut link, self.clock, |l| {
            l.phase() == Phase::Ready
        })?;
        self.port = Some(port);
        self.link = Some(link);
        Ok(())
    }

    /// The board's name and capabilities, from its CAPS answer.
    pub fn caps(&self) -> Option<&crate::wire::Caps> {
        self.link.as_ref().and_then(|l| l.caps())
    }

    /// A handle for hold, resume, abort and the status, usable from any thread.
    pub fn control(&self) -> BoardControl {
        BoardControl {
            shared: Arc::clone(&self.shared),
        }
    }

    /// The last sample the board executed in the current or last stream.
    pub fn last_executed(&self) -> Option<(u32, [f64; MAX_AXES])> {
        match &self.link {
            Some(l) => l.last_executed(),
            None => self.control().snapshot().last_executed,
        }
    }

    /// The host side's counters of the current or last stream.
    pub fn stats(&self) -> LinkStats {
        match &self.link {
            Some(l) => l.stats,
            None => self.control().snapshot().stats,
        }
    }

    /// Arms the board's probe for the whole of the next stream (a probe move,
    /// G38.x, streamed as a job of its own): the board stops it where the
    /// input trips, and [`BoardBackend::probe_outcome`] says where. Refused
    /// at `start` by a board older than kerf-link version 2.
    pub fn arm_probe_next(&mut self, mode: ProbeMode) {
        self.probe_next = Some(mode);
    }

    /// The probe outcome of the last stream, once it ended (armed with
    /// [`BoardBackend::arm_probe_next`]).
    pub fn probe_outcome(&self) -> Option<ProbeMsg> {
        self.link.as_ref().and_then(|l| l.probe_outcome()).copied()
    }

    /// Reads the board's inputs (INPUT_REQ -> INPUTS, kerf-link version 2),
    /// between streams. Bounded by the link's request timeouts.
    pub fn read_inputs(&mut self) -> Result<InputsMsg, LinkError> {
        if self.io.is_some() {
            return Err(LinkError::Usage(
                "reading the inputs while a stream runs".into(),
            ));
        }
        if self.port.is_none() || self.link.is_none() {
            self.reopen()?;
        }
        let (Some(port), Some(link)) = (self.port.as_mut(), self.link.as_mut()) else {
            return Err(LinkError::Usage("no link".into()));
        };
        link.ask_inputs(self.clock.now_us())?;
        pump_until(&mut **port, link, self.clock, |l| l.phase() == Phase::Ready)?;
        link.inputs()
            .copied()
            .ok_or_else(|| LinkError::Usage("no INPUTS answer".into()))
    }

    /// What the board executes for `pos_mm` in this link's units.
    pub fn quantise(&self, pos_mm: f64) -> Option<f64> {
        self.opts.units.quantise(pos_mm)
    }

    fn begin(&mut self, setup: &Setup) -> Result<(), LinkError> {
        if self.io.is_some() {
            return Err(LinkError::Usage(
                "start while a stream is running: finish it first".into(),
            ));
        }
        if self.port.is_none() || self.link.is_none() {
            self.reopen()?;
        }
        let (Some(port), Some(link)) = (self.port.as_mut(), self.link.as_mut()) else {
            return Err(LinkError::Usage("no link".into()));
        };
        let n = setup.axes.len();
        if n == 0 || n > MAX_AXES {
            return Err(LinkError::Unsupported(format!(
                "{n} axes: the board link carries 1 to 6"
            )));
        }
        let mut ids = Vec::with_capacity(n);
        let mut steps = Vec::with_capacity(n);
        for name in &setup.axes {
            let id = AXIS_NAMES.iter().position(|a| a == name).ok_or_else(|| {
                LinkError::Unsupported(format!("axis '{name}' is not one of x y z a b c"))
            })?;
            let s = self
                .machine_axes
                .iter()
                .find(|(a, _)| a == name)
                .map(|(_, s)| *s)
                .ok_or_else(|| {
                    LinkError::Unsupported(format!(
                        "axis '{name}' is not in the machine configuration"
                    ))
                })?;
            ids.push(id as u8);
            steps.push(s);
        }
        let probe = self.probe_next.take();
        if probe.is_some() {
            link.check_inputs("probing (G38.x)")?;
        }
        let stream = StreamSetup {
            period_s: setup.period_s,
            axis_names: setup.axes.clone(),
            axis_ids: ids,
            steps_per_mm: steps,
            start_mm: setup.start_mm,
        };
        link.reset_stream();
        // Whatever the board still runs or is latched in ends here.
        link.reset_board(self.clock.now_us());
        pump_until(&mut **port, link, self.clock, |l| l.phase() == Phase::Ready)?;
        link.configure(&stream, self.clock.now_us())?;
        pump_until(&mut **port, link, self.clock, |l| l.phase() == Phase::Ready)?;
        link.start(self.clock.now_us())?;
        pump_until(&mut **port, link, self.clock, |l| {
            l.phase() == Phase::Streaming
        })?;

        let (Some(port), Some(link)) = (self.port.take(), self.link.take()) else {
            return Err(LinkError::Usage("no link".into()));
        };
        let channel = (link.room() as usize).clamp(16, 4096);
        let (tx, rx) = rtrb::RingBuffer::new(channel);
        let shared = Arc::clone(&self.shared);
        shared.control.store(CTL_NONE, Ordering::Release);
        shared.probe_done.store(false, Ordering::Release);
        let clock = self.clock;
        let handle = std::thread::Builder::new()
            .name("kerf-link".into())
            .spawn(move || io_loop(port, link, rx, &shared, clock))
            .map_err(|e| LinkError::io(&self.port_name, e))?;
        self.io = Some(Io { tx, handle });
        self.period_s = setup.period_s;
        self.axis_names = setup.axes.clone();
        self.index = 0;
        self.t0_s = 0.0;
        self.started_at = Some(Instant::now());
        self.failure = None;
        self.probe_ended = false;
        if let Some(mode) = probe {
            self.send(Item::Event(BoardEvent::Probe { mode }))?;
        }
        Ok(())
    }

    /// Stops the IO thread and takes the port and link back; the stream's
    /// error, if any. `abort`: the stream did not end, stop the board.
    fn collect(&mut self, abort: bool) -> Option<LinkError> {
        let io = self.io.take()?;
        if abort {
            self.shared.control.store(CTL_ABORT, Ordering::Release);
        }
        drop(io.tx);
        match io.handle.join() {
            Ok(IoDone { port, mut link }) => {
                let err = link.take_failure();
                // A device that failed is closed; `start` or `reopen` opens it again.
                self.port = if matches!(err, Some(LinkError::Lost { .. })) {
                    None
                } else {
                    port
                };
                self.link = Some(link);
                err
            }
            Err(_) => {
                self.port = None;
                Some(LinkError::Lost {
                    port: self.port_name.clone(),
                    reason: "the link thread panicked".into(),
                    last: "unknown".into(),
                })
            }
        }
    }

    fn send(&mut self, item: Item) -> Result<(), LinkError> {
        if self.probe_ended {
            return Ok(());
        }
        let Some(io) = &mut self.io else {
            return Err(match &self.failure {
                Some(f) => LinkError::Stopped(f.clone()),
                None => LinkError::Usage(
                    "the board backend was not started (or its stream ended)".into(),
                ),
            });
        };
        let mut item = item;
        loop {
            match io.tx.push(item) {
                Ok(()) => return Ok(()),
                Err(rtrb::PushError::Full(back)) if !io.tx.is_abandoned() => {
                    item = back;
                    // The IO thread takes items as the board's lead frees;
                    // it ends (abandoning the ring) when it gives up.
                    std::thread::sleep(Duration::from_micros(200));
                }
                Err(_) => break,
            }
        }
        let e = match self.collect(false) {
            // The probe tripped: the board stopped the stream there.
            None if self.probe_outcome().is_some() => {
                self.probe_ended = true;
                return Ok(());
            }
            e => e.unwrap_or_else(|| LinkError::Usage("the link thread ended".into())),
        };
        self.failure = Some(e.to_string());
        Err(e)
    }

    fn push_sample(&mut self, s: &Sample) -> Result<(), LinkError> {
        if self.index == 0 {
            self.t0_s = s.t_s;
            if s.t_s != 0.0 && s.t_s.is_finite() {
                self.send(Item::Event(BoardEvent::TimeOrigin { t0_s: s.t_s }))?;
            }
        }
        let expected_s = self.t0_s + f64::from(self.index) * self.period_s;
        if (s.t_s - expected_s).abs().is_nan() || (s.t_s - expected_s).abs() > 1e-3 * self.period_s
        {
            return Err(LinkError::Time {
                index: self.index,
                t_s: s.t_s,
                expected_s,
            });
        }
        let units = self.opts.units;
        let mut raw = [0i64; MAX_AXES];
        for (slot, name) in self.axis_names.iter().enumerate() {
            let x = s.pos_mm[slot];
            raw[slot] = units.to_link(x).ok_or_else(|| LinkError::Position {
                index: self.index,
                axis: name.clone(),
                value_mm: x,
                units: units.to_string(),
            })?;
        }
        self.send(Item::Sample(raw))?;
        self.index += 1;
        Ok(())
    }

    fn end(&mut self) -> Result<String, LinkError> {
        if self.io.is_none() && !self.probe_ended {
            return Err(match self.failure.take() {
                Some(f) => LinkError::Stopped(f),
                None => LinkError::Usage("finish without a stream".into()),
            });
        }
        self.send(Item::End)?;
        if let Some(e) = self.collect(false).filter(|_| !self.probe_ended) {
            self.failure = Some(e.to_string());
            return Err(e);
        }
        let link = self
            .link
            .as_ref()
            .ok_or_else(|| LinkError::Usage("no link".into()))?;
        let s = &link.stats;
        let elapsed = self.started_at.map_or(0.0, |t| t.elapsed().as_secs_f64());
        let name = link.caps().map_or("board", |c| c.name.as_str());
        let per = |v: u64| {
            if s.samples > 0 {
                v as f64 / s.samples as f64
            } else {
                0.0
            }
        };
        let rebased = link.rebased_from().map_or_else(String::new, |p| {
            format!(
                "; the board was at {p} before the job and took the job's start as its position"
            )
        });
        let summary = format!(
            "board '{name}' on {}: {} samples executed in {elapsed:.2} s; {:.2} bytes/sample to the board, \
             {:.2} from it; {} frames sent ({} again), {} NAKs, {} damaged frames from the board, \
             {} resumes after underrun or watchdog holds{rebased}",
            self.port_name,
            link.executed(),
            per(s.bytes_sent),
            per(s.bytes_received),
            s.frames_sent,
            s.retransmits,
            s.naks,
            s.bad_frames_received,
            s.auto_resumes,
        );
        // The port is free between jobs; the next `start` opens it again.
        self.port = None;
        Ok(summary)
    }
}

impl Drop for BoardBackend {
    fn drop(&mut self) {
        let _ = self.collect(true);
    }
}

fn to_backend(e: LinkError) -> BackendError {
    BackendError::Other(e.to_string())
}

impl Backend for BoardBackend {
    fn name(&self) -> &'static str {
        "board"
    }
    fn pacing(&self) -> Pacing {
        Pacing::OwnClock
    }
    fn start(&mut self, setup: &Setup) -> Result<(), BackendError> {
        self.begin(setup).map_err(to_backend)
    }
    fn execute(&mut self, sample: &Sample) -> Result<(), BackendError> {
        self.push_sample(sample).map_err(to_backend)
    }
    fn event(&mut self, event: &Event) -> Result<(), BackendError> {
        let e = match *event {
            // Lines stay on the host: the board needs no source positions.
            Event::Line(_) => return Ok(()),
            Event::Spindle { rpm } => BoardEvent::Spindle { rpm },
            Event::Coolant { mist, flood } => BoardEvent::Coolant { mist, flood },
            Event::ToolChange { tool } => BoardEvent::ToolChange { tool },
            Event::Output {
                index,
                value,
                analog,
            } => BoardEvent::Output {
                index,
                value,
                analog,
            },
        };
        self.send(Item::Event(e)).map_err(to_backend)
    }
    fn finish(&mut self) -> Result<String, BackendError> {
        self.end().map_err(to_backend)
    }
}

/// A probe job's motion source: ends once the board has given the probe's
/// outcome (it stopped the probe move where its input tripped): the rest of
/// the move's samples would only be thrown away. Lock-free per sample.
pub struct UntilProbeDone<S> {
    pub inner: S,
    pub board: BoardControl,
}

impl<S: kerf_rt::MotionSource> kerf_rt::MotionSource for UntilProbeDone<S> {
    type Error = S::Error;
    fn next(&mut self, cmd: &kerf_rt::Commands) -> Result<Option<kerf_rt::Item>, S::Error> {
        if self.board.probe_done() {
            return Ok(None);
        }
        self.inner.next(cmd)
    }
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        self.inner.braking_tail(max, tail)
    }
}

// ---------------------------------------------------------------------------
// driving a link over a port

/// One round: read what arrived (waiting at most `wait`), let the link act,
/// write what it produced. Device errors go to the link as a lost board.
fn pump(
    port: &mut dyn SerialPort,
    link: &mut HostLink,
    clock: Clock,
    wait: Duration,
    out: &mut Vec<u8>,
) {
    let mut buf = [0u8; 4096];
    let _ = port.set_timeout(wait.max(Duration::from_micros(100)));
    match port.read(&mut buf) {
        Ok(0) => link.io_failed("the device closed".into()),
        Ok(n) => link.receive(&buf[..n], clock.now_us()),
        Err(e)
            if matches!(
                e.kind(),
                std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
            ) => {}
        Err(e) => link.io_failed(format!("reading the device failed: {e}")),
    }
    link.poll(clock.now_us(), out);
    write_out(port, link, out);
}

fn write_out(port: &mut dyn SerialPort, link: &mut HostLink, out: &mut Vec<u8>) {
    let _ = port.set_timeout(Duration::from_millis(2));
    while !out.is_empty() {
        match port.write(out) {
            Ok(0) => break,
            Ok(n) => {
                out.drain(..n);
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                ) =>
            {
                break;
            }
            Err(e) => {
                link.io_failed(format!("writing to the device failed: {e}"));
                out.clear();
                break;
            }
        }
    }
}

fn pump_until(
    port: &mut dyn SerialPort,
    link: &mut HostLink,
    clock: Clock,
    done: impl Fn(&HostLink) -> bool,
) -> Result<(), LinkError> {
    let mut out = Vec::new();
    loop {
        if link.phase() == Phase::Failed {
            return Err(link
                .take_failure()
                .unwrap_or_else(|| LinkError::Usage("the link failed".into())));
        }
        if done(link) {
            return Ok(());
        }
        pump(port, link, clock, Duration::from_millis(2), &mut out);
    }
}

fn io_loop(
    mut port: Box<dyn SerialPort>,
    mut link: HostLink,
    mut rx: rtrb::Consumer<Item>,
    shared: &Shared,
    clock: Clock,
) -> IoDone {
    let mut out = Vec::with_capacity(4096);
    let mut closed = false;
    let mut last_publish = 0u64;
    loop {
        let now = clock.now_us();
        let wait = if out.is_empty() {
            link.next_wakeup_us().saturating_sub(now).clamp(100, 1000)
        } else {
            100
        };
        pump(
            &mut *port,
            &mut link,
            clock,
            Duration::from_micros(wait),
            &mut out,
        );
        match shared.control.swap(CTL_NONE, Ordering::AcqRel) {
            CTL_HOLD => link.hold(),
            CTL_RESUME => link.resume(),
            CTL_ABORT => link.abort(),
            _ => {}
        }
        while !closed && link.room() > 0 {
            match rx.pop() {
                Ok(Item::Sample(raw)) => {
                    if let Err(e) = link.push_sample(&raw) {
                        link.io_failed(e.to_string());
                        break;
                    }
                }
                Ok(Item::Event(e)) => {
                    let _ = link.push_event(e);
                }
                Ok(Item::End) => {
                    let _ = link.end();
                }
                // Everything pushed before the backend let go is read first.
                Err(_) if !rx.is_abandoned() => break,
                Err(_) if !rx.is_empty() => continue,
                Err(_) => {
                    // The backend went away before the end: stop the board.
                    closed = true;
                    link.abort();
                }
            }
        }
        link.flush_if_hungry();
        if link.probe_outcome().is_some() {
            shared.probe_done.store(true, Ordering::Release);
        }
        let now = clock.now_us();
        link.poll(now, &mut out);
        write_out(&mut *port, &mut link, &mut out);
        if now.saturating_sub(last_publish) >= 5_000
            || matches!(link.phase(), Phase::Done | Phase::Failed)
        {
            last_publish = now;
            if let Ok(mut s) = shared.snapshot.lock() {
                s.board = Some(*link.board());
                s.stats = link.stats;
                s.executed = link.executed();
                s.pushed = link.pushed();
                s.last_executed = link.last_executed();
            }
        }
        if matches!(link.phase(), Phase::Done | Phase::Failed) {
            break;
        }
    }
    IoDone {
        port: Some(port),
        link,
    }
}
