//! Driving a [`Board`] on a serial device: the reference board's main loop.
//!
//! [`serve`] reads the port, passes the bytes through the receive-side
//! [`Injector`] to the board, ticks the board once per sample period on the
//! wall clock (scaled by `speed`, or as fast as the link feeds it with speed
//! 0), sends the board's output through the transmit-side injector, and hands
//! what the board executed to a [`Recorder`]. The `kerf-board` binary is this
//! loop plus argument parsing; tests and the bench run it on a thread.

use std::io::Write;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serialport::SerialPort;

use crate::board::{Board, BoardCounters, Executed, Tick};
use crate::error::LinkError;
use crate::inject::{Faults, InjectStats, Injector};
use crate::wire::{BoardEvent, Fault};

const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "a", "b", "c"];

/// A hard fault the board raises when it reaches a sample index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledFault {
    pub at_index: u32,
    pub fault: Fault,
    /// Sample slot of the axis, if the fault has one.
    pub slot: Option<usize>,
}

impl ScheduledFault {
    /// Parses `KIND[:AXIS]@INDEX`: `limit:x@2000`, `driver:y@500`, `estop@100`.
    pub fn parse(spec: &str) -> Result<Self, String> {
        let (what, at) = spec.split_once('@').ok_or_else(|| {
            format!("fault '{spec}': expected KIND[:AXIS]@SAMPLE, e.g. limit:x@2000")
        })?;
        let at_index: u32 = at
            .trim()
            .parse()
            .map_err(|_| format!("fault '{spec}': '{at}' is not a sample index"))?;
        let (kind, axis) = match what.split_once(':') {
            Some((k, a)) => (k.trim(), Some(a.trim())),
            None => (what.trim(), None),
        };
        let fault = match kind {
            "limit" => Fault::LimitSwitch,
            "driver" => Fault::DriverFault,
            "estop" => Fault::EStop,
            other => {
                return Err(format!(
                    "fault '{spec}': kind '{other}' is not limit, driver or estop"
                ));
            }
        };
        let slot =
            match axis {
                Some(a) => Some(AXIS_NAMES.iter().position(|n| *n == a).ok_or_else(|| {
                    format!("fault '{spec}': axis '{a}' is not one of x y z a b c")
                })?),
                None => None,
            };
        Ok(Self {
            at_index,
            fault,
            slot,
        })
    }
}

/// How [`serve`] runs the board.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ServeOptions {
    /// Ticks per sample period of wall time: 1 is real time, 10 ten times
    /// faster; 0 runs samples as fast as the link brings them.
    pub speed: f64,
    /// Faults on what the board receives, and on what it sends.
    pub rx: Faults,
    pub tx: Faults,
    pub seed: u64,
    pub scheduled: Vec<ScheduledFault>,
    /// Return once a stream has ended and the host has gone quiet.
    pub once: bool,
    /// Return (as if unplugged) when this many samples of a stream were executed.
    pub vanish_after: Option<u32>,
}

/// What a board run did, for a recorder.
pub trait Recorder {
    /// A stream started with these axes (sample order).
    fn stream_started(&mut self, _axes: &[&str]) {}
    /// The playback reached a host sample.
    fn executed(&mut self, _e: &Executed, _axes: usize) {}
    /// An event was applied before sample `index`.
    fn event(&mut self, _index: u32, _e: &BoardEvent) {}
    /// One tick: board time, commanded position, playback rate.
    fn tick(&mut self, _t_s: f64, _commanded: &[f64], _rate: f64) {}
    /// The ticks of one pass of the serve loop are recorded: what was
    /// written goes out now (a file being read while the board runs is
    /// complete up to the last executed sample).
    fn flush(&mut self) {}
}

/// Keeps executed samples in memory (tests, the bench).
#[derive(Debug, Default)]
pub struct MemoryRecorder {
    pub executed: Vec<Executed>,
    pub events: Vec<(u32, BoardEvent)>,
    pub ticks: u64,
    pub streams: u32,
}

impl Recorder for MemoryRecorder {
    fn stream_started(&mut self, _axes: &[&str]) {
        self.streams += 1;
    }
    fn executed(&mut self, e: &Executed, _axes: usize) {
        self.executed.push(*e);
    }
    fn event(&mut self, index: u32, e: &BoardEvent) {
        self.events.push((index, *e));
    }
    fn tick(&mut self, _t_s: f64, _commanded: &[f64], _rate: f64) {
        self.ticks += 1;
    }
}

/// Writes executed samples as CSV with the dry run's columns (`t,x,y,z`,
/// shortest round-trip numbers), and optionally every tick and the events.
pub struct CsvRecorder {
    csv: Option<Box<dyn Write + Send>>,
    trace: Option<Box<dyn Write + Send>>,
    events: Option<Box<dyn Write + Send>>,
    header_written: bool,
    trace_header_written: bool,
    line: String,
    /// The first write error: recording stops, the board goes on.
    pub error: Option<std::io::Error>,
}

impl CsvRecorder {
    pub fn new(
        csv: Option<Box<dyn Write + Send>>,
        trace: Option<Box<dyn Write + Send>>,
        events: Option<Box<dyn Write + Send>>,
    ) -> Self {
        Self {
            csv,
            trace,
            events,
            header_written: false,
            trace_header_written: false,
            line: String::with_capacity(256),
            error: None,
        }
    }

    fn write(
        w: &mut Option<Box<dyn Write + Send>>,
        line: &str,
        error: &mut Option<std::io::Error>,
    ) {
        if let Some(out) = w
            && let Err(e) = out.write_all(line.as_bytes())
        {
            error.get_or_insert(e);
            *w = None;
        }
    }
}

fn push_num(line: &mut String, v: f64) {
    let mut b = ryu::Buffer::new();
    line.push_str(b.format(v));
}

impl Recorder for CsvRecorder {
    fn stream_started(&mut self, axes: &[&str]) {
        if !self.header_written {
            self.header_written = true;
            let line = format!("t,{}\n", axes.join(","));
            Self::write(&mut self.csv, &line, &mut self.error);
        }
        if !self.trace_header_written {
            self.trace_header_written = true;
            let line = format!("board_t,{},rate\n", axes.join(","));
            Self::write(&mut self.trace, &line, &mut self.error);
        }
    }
    fn executed(&mut self, e: &Executed, axes: usize) {
        if self.csv.is_none() {
            return;
        }
        self.line.clear();
        push_num(&mut self.line, e.t_s);
        for p in &e.pos_mm[..axes.min(6)] {
            self.line.push(',');
            push_num(&mut self.line, *p);
        }
        self.line.push('\n');
        let line = std::mem::take(&mut self.line);
        Self::write(&mut self.csv, &line, &mut self.error);
        self.line = line;
    }
    fn event(&mut self, index: u32, e: &BoardEvent) {
        let line = format!("before sample {index}: {e:?}\n");
        Self::write(&mut self.events, &line, &mut self.error);
    }
    fn flush(&mut self) {
        for w in [&mut self.csv, &mut self.trace, &mut self.events]
            .into_iter()
            .flatten()
        {
            if let Err(e) = w.flush() {
                self.error.get_or_insert(e);
            }
        }
    }
    fn tick(&mut self, t_s: f64, commanded: &[f64], rate: f64) {
        if self.trace.is_none() {
            return;
        }
        self.line.clear();
        push_num(&mut self.line, t_s);
        for p in commanded {
            self.line.push(',');
            push_num(&mut self.line, *p);
        }
        self.line.push(',');
        push_num(&mut self.line, rate);
        self.line.push('\n');
        let line = std::mem::take(&mut self.line);
        Self::write(&mut self.trace, &line, &mut self.error);
        self.line = line;
    }
}

/// What [`serve`] did.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ServeReport {
    pub streams: u32,
    pub executed: u64,
    pub ticks: u64,
    pub counters: BoardCounters,
    pub rx: InjectStats,
    pub tx: InjectStats,
    /// The run ended by `vanish_after`.
    pub vanished: bool,
    /// Reads that failed (no host on a pty, a device error); the board kept serving.
    pub read_errors: u64,
}

/// Bytes kept for a host that does not read; older ones are dropped (a UART
/// sends whether anyone listens or not).
const MAX_TX_BACKLOG: usize = 1 << 16;

/// Runs `board` on `port` until `stop` is set (or `once`/`vanish_after` say so).
pub fn serve(
    port: &mut dyn SerialPort,
    board: &mut Board,
    opts: &ServeOptions,
    rec: &mut dyn Recorder,
    stop: &AtomicBool,
) -> Result<ServeReport, LinkError> {
    let clock = Instant::now();
    let now_us = || clock.elapsed().as_micros() as u64;
    let mut rx = Injector::new(opts.rx, opts.seed);
    let mut tx = Injector::new(opts.tx, opts.seed ^ 0x5bd1_e995);
    let mut report = ServeReport::default();
    let mut buf = [0u8; 4096];
    let mut incoming = Vec::with_capacity(4096);
    let mut backlog: Vec<u8> = Vec::new();
    let mut next_tick_us = 0.0f64;
    let mut was_streaming = false;
    let mut stream_ended_at: Option<u64> = None;
    let mut last_rx_us = 0u64;
    let mut scheduled = opts.scheduled.clone();
    let mut board_time_ticks = 0u64;
    loop {
        if stop.load(Ordering::Acquire) {
            break;
        }
        let now = now_us();
        let period_s = board.period_s().unwrap_or(0.001);
        let tick_us = if opts.speed > 0.0 {
            period_s * 1e6 / opts.speed
        } else {
            0.0
        };
        let mut wait_us = 1000.0f64;
        if opts.speed > 0.0 {
            wait_us = wait_us.min(next_tick_us - now as f64);
        }
        if let Some(t) = rx.next_due_us().into_iter().chain(tx.next_due_us()).min() {
            wait_us = wait_us.min(t as f64 - now as f64);
        }
        let _ = port.set_timeout(Duration::from_micros(wait_us.clamp(50.0, 1000.0) as u64));
        match port.read(&mut buf) {
            Ok(0) => std::thread::sleep(Duration::from_millis(2)),
            Ok(n) => {
                rx.push(&buf[..n], now_us());
                last_rx_us = now_us();
            }
            Err(e)
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                ) => {}
            Err(_) => {
                // No host on the pty (EIO), or a device hiccup: keep serving.
                report.read_errors += 1;
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        let now = now_us();
        rx.pop_ready(now, &mut incoming);
        if !incoming.is_empty() {
            board.receive(&incoming, now);
            incoming.clear();
        }
        let mut ticks_now = 0u32;
        if opts.speed > 0.0 {
            if board.streaming() {
                while (now as f64) >= next_tick_us && ticks_now < 1000 {
                    let t = board.tick(now);
                    record(
                        board,
                        &t,
                        rec,
                        &mut report,
                        board_time_ticks as f64 * period_s,
                    );
                    board_time_ticks += 1;
                    next_tick_us += tick_us;
                    ticks_now += 1;
                    fire_scheduled(board, &mut scheduled);
                }
                if (now as f64) - next_tick_us > 100_000.0 {
                    next_tick_us = now as f64;
                }
            } else {
                next_tick_us = now as f64;
                board.poll(now);
            }
        } else {
            while board.can_run_ahead() && ticks_now < 4096 {
                let t = board.tick(now);
                record(
                    board,
                    &t,
                    rec,
                    &mut report,
                    board_time_ticks as f64 * period_s,
                );
                board_time_ticks += 1;
                ticks_now += 1;
                fire_scheduled(board, &mut scheduled);
            }
            board.poll(now);
        }
        if ticks_now > 0 {
            rec.flush();
        }
        if board.streaming() && !was_streaming {
            let names: Vec<&str> = board
                .axis_ids()
                .iter()
                .map(|&id| AXIS_NAMES.get(usize::from(id)).copied().unwrap_or("?"))
                .collect();
            rec.stream_started(&names);
            report.streams += 1;
            stream_ended_at = None;
        }
        if was_streaming && !board.streaming() {
            stream_ended_at = Some(now);
        }
        was_streaming = board.streaming();
        // The board's transmitter takes new bytes once the last ones are
        // out (a UART's transmit buffer): acks that fell due meanwhile go
        // out as one, current, ack.
        if tx.is_empty() && backlog.is_empty() {
            let out = board.take_output();
            if !out.is_empty() {
                tx.push(&out, now);
            }
        }
        tx.pop_ready(now, &mut backlog);
        if !backlog.is_empty() {
            let _ = port.set_timeout(Duration::from_micros(200));
            match port.write(&backlog) {
                Ok(n) => {
                    backlog.drain(..n);
                }
                Err(_) => {
                    if backlog.len() > MAX_TX_BACKLOG {
                        let excess = backlog.len() - MAX_TX_BACKLOG;
                        backlog.drain(..excess);
                    }
                }
            }
        }
        if let Some(n) = opts.vanish_after
            && board.streaming()
            && board.executed() >= n
        {
            report.vanished = true;
            break;
        }
        // Once: the stream ended and the host went quiet; what is still on
        // its way out is given a second (an ended stream's acks keep coming
        // on a delaying line, and nobody may read the pty any more).
        if opts.once
            && let Some(t) = stream_ended_at
            && let quiet_us = now.saturating_sub(t.max(last_rx_us))
            && quiet_us > 300_000
            && ((backlog.is_empty() && tx.is_empty()) || quiet_us > 1_300_000)
        {
            break;
        }
    }
    report.counters = board.counters;
    report.rx = rx.stats;
    report.tx = tx.stats;
    Ok(report)
}

/// Raises the scheduled faults whose sample the board reached: checked after
/// every tick, so a fault at sample N stops the board at N even when a late
/// loop runs many ticks at once.
fn fire_scheduled(board: &mut Board, scheduled: &mut Vec<ScheduledFault>) {
    scheduled.retain(|f| {
        if board.streaming() && board.executed() >= f.at_index {
            board.inject_fault(f.fault, f.slot);
            false
        } else {
            true
        }
    });
}

fn record(
    board: &mut Board,
    t: &Tick,
    rec: &mut dyn Recorder,
    report: &mut ServeReport,
    board_t_s: f64,
) {
    let axes = board.axis_ids().len();
    for (i, e) in board.take_applied() {
        rec.event(i, &e);
    }
    if let Some(e) = &t.passed {
        rec.executed(e, axes);
        report.executed += 1;
    }
    if let Some(c) = &t.commanded {
        rec.tick(board_t_s, &c[..axes.min(6)], t.rate);
    }
    report.ticks += 1;
}

/// A pseudo-terminal for a board: the board serves the master side; hosts open
/// [`Pty::path`] (or the link made to it).
pub struct Pty {
    pub master: serialport::TTYPort,
    pub path: String,
}

impl Pty {
    /// Opens a pty pair and closes the host side, so a host can open it by path.
    pub fn open() -> Result<Self, LinkError> {
        let (master, slave) = serialport::TTYPort::pair().map_err(|e| LinkError::Open {
            port: "a pseudo-terminal pair".into(),
            reason: e.to_string(),
        })?;
        let path = slave.name().ok_or_else(|| LinkError::Open {
            port: "a pseudo-terminal pair".into(),
            reason: "the host side has no name".into(),
        })?;
        drop(slave);
        Ok(Self { master, path })
    }

    /// Makes `link` a symbolic link to the host side (replacing an old link).
    pub fn link_at(&self, link: &std::path::Path) -> Result<(), LinkError> {
        let io = |e: std::io::Error| LinkError::Io {
            port: link.display().to_string(),
            source: e,
        };
        match std::fs::symlink_metadata(link) {
            Ok(m) if m.file_type().is_symlink() => std::fs::remove_file(link).map_err(io)?,
            Ok(_) => {
                return Err(LinkError::Open {
                    port: link.display().to_string(),
                    reason: "exists and is not a symbolic link; refusing to replace it".into(),
                });
            }
            Err(_) => {}
        }
        std::os::unix::fs::symlink(&self.path, link).map_err(io)
    }
}
