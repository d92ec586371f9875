//! A fake grbl 1.1h board, for tests and for users without hardware.
//!
//! [`FakeGrbl`] is a pure state machine: [`FakeGrbl::receive`] plays grbl's
//! serial interrupt (realtime bytes acted on at once, everything else into a
//! receive buffer of 128 bytes by default, bytes beyond it lost, exactly as
//! grbl loses them), [`FakeGrbl::poll`] plays grbl's main loop at a given
//! simulated time (reads the buffer one byte at a time as grbl does, runs
//! lines, stops reading while a motion waits for planner room or a dwell
//! waits for the planner to empty, moves the machine at the programmed feed).
//! [`run`] drives it over a serial device or a pseudo-terminal.
//!
//! It answers like grbl 1.1h: the banner after every reset, `ok`/`error:N`,
//! status reports, `ALARM:N`, `$` commands. Its G-code is grbl's subset
//! (G0-G3, G4, G10 L2/L20, G17-G19, G20/G21, G28/G30, G53, G54-G59, G80,
//! G90/G91, G91.1, G92, G93/G94, G40, G43.1/G49, G61; M0-M2, M30, M3-M5,
//! M8/M9; F S T N; G38.2-G38.5 probing against [`FakeOptions::probe`]) with
//! grbl's error numbers for what grbl refuses (`G5.2`,
//! `G6.2`, `G64`, `M7` without ENABLE_M7 ... are `error:20`). Arcs are split
//! into segments by `$12` as grbl's `mc_arc` splits them; acceleration is not
//! simulated except for the deceleration of a feed hold.

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use kerf_grbl::codes::{AlarmCode, ErrorCode};
use kerf_grbl::command::{GRBL_LINE_BUFFER_SIZE, SystemCommand};
use kerf_grbl::number::MM_PER_INCH;
use kerf_grbl::realtime::{Overrides, Realtime};
use kerf_grbl::response::{self, BANNER, Message, OK, Parameters, ParserState};
use kerf_grbl::settings::Settings;
use kerf_grbl::status::{MachineState, ReportOptions, Snapshot, StatusReporter};
use kerf_grbl::words::{Jog, Word, code_parts};

/// How the fake board is built.
#[derive(Debug, Clone, PartialEq)]
pub struct FakeOptions {
    /// grbl's `RX_BUFFER_SIZE`.
    pub rx_buffer_bytes: usize,
    /// Usable planner blocks (grbl: 16 - 1).
    pub planner_blocks: usize,
    /// Machine travel box for soft limits; a target outside it raises
    /// `ALARM:2` as grbl's soft limits do. None: no soft limits.
    pub soft_limits_mm: Option<[[f64; 2]; 3]>,
    /// `$10` at start (grbl's default is 1; 3 adds `Bf:`).
    pub report_mask: u8,
    /// Machine position at power-up, mm (rounded to whole steps, as grbl
    /// keeps it): a board is rarely at the origin when a sender connects.
    pub start_mm: [f64; 3],
    /// G54's offset at power-up (grbl keeps it in EEPROM), mm.
    pub work_offset_mm: [f64; 3],
    /// `$N=V` values at power-up over grbl's defaults, written with grbl's
    /// checks (`$$` prints them; `$12` splits arcs, `$100`-`$102` round
    /// positions to steps, `$110`-`$112` cap rates, `$120` sets the hold's
    /// deceleration). An invalid one is left at its default:
    /// [`FakeOptions::check_settings`] says which.
    pub settings: Vec<(u16, f64)>,
    /// What the probe touches, in machine coordinates (a plane or a box, as
    /// the simulated machine's `[probe]`); None: the probe never trips.
    /// G38.x runs as grbl's `mc_probe_cycle`: the move stops at contact
    /// (decelerating at `$120` past it, as grbl's motion cancel does),
    /// `[PRB:x,y,z:1]` reports the position latched at the trip, and a
    /// G38.2/G38.4 without contact raises ALARM:5 (ALARM:4 if the probe
    /// already is where the move is going).
    pub probe: Option<kerf_config::ProbeSurface>,
}

impl Default for FakeOptions {
    fn default() -> Self {
        Self {
            rx_buffer_bytes: 128,
            planner_blocks: 15,
            soft_limits_mm: None,
            report_mask: 1,
            start_mm: [0.0; 3],
            work_offset_mm: [0.0; 3],
            settings: Vec::new(),
            probe: None,
        }
    }
}

impl FakeOptions {
    /// The settings grbl would refuse, with its error.
    pub fn check_settings(&self) -> Result<(), (u16, ErrorCode)> {
        let mut s = Settings::default();
        for &(id, value) in &self.settings {
            s.write(id, value).map_err(|e| (id, e))?;
        }
        Ok(())
    }
}

/// What the fake board saw: every byte, the lines it ran and what it
/// answered, and what it lost.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FakeLog {
    /// Every byte received, realtime bytes included, in order.
    pub received: Vec<u8>,
    /// Bytes that went into the receive buffer (not realtime, not dropped
    /// high bytes).
    pub buffered_bytes: usize,
    /// Bytes lost because the receive buffer was full (a sender that counts
    /// characters never causes one).
    pub overflowed_bytes: usize,
    /// Most bytes ever waiting in the receive buffer.
    pub peak_rx_bytes: usize,
    /// Lines as grbl pre-parsed them, with the response each got.
    pub lines: Vec<(String, String)>,
    pub realtime: Vec<Realtime>,
    pub resets: usize,
    /// The path the machine executed: the start, then the end of every
    /// planner block as it completes, on whole steps (and where motion
    /// stopped, if between two ends).
    pub path: Vec<[f64; 3]>,
}

/// One straight piece of motion in the planner.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    start: [f64; 3],
    end: [f64; 3],
    length_mm: f64,
    /// Programmed rate, mm/min, before overrides.
    rate_mm_min: f64,
    rapid: bool,
    jog: bool,
    line_number: u32,
    done_mm: f64,
}

impl Segment {
    fn position(&self) -> [f64; 3] {
        if self.length_mm <= 0.0 {
            return self.end;
        }
        let f = (self.done_mm / self.length_mm).clamp(0.0, 1.0);
        std::array::from_fn(|i| self.start[i] + (self.end[i] - self.start[i]) * f)
    }
}

/// One `mc_line` call: a target for the planner (grbl's `plan_buffer_line`
/// rounds it to whole steps; a target on the same steps is no block at all).
#[derive(Debug, Clone, PartialEq)]
struct Request {
    target: [f64; 3],
    /// Programmed rate, mm/min, before overrides.
    rate_mm_min: f64,
    rapid: bool,
    jog: bool,
    line_number: u32,
}

/// A G38.x block.
#[derive(Debug, Clone, PartialEq)]
struct ProbeRequest {
    request: Request,
    /// G38.2/G38.3: towards contact; G38.4/G38.5: away from it.
    toward: bool,
    /// G38.3/G38.5: no alarm without contact.
    no_error: bool,
}

/// The probe move in motion (grbl's `sys_probe_state == PROBE_ACTIVE`).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Probing {
    /// Distance along the probe's planner block where the input changes.
    trip_mm: Option<f64>,
    tripped: bool,
}

/// A line that has been read and waits for something before it is answered.
#[derive(Debug, Clone, PartialEq)]
enum Pending {
    /// Segments still to go into the planner.
    Plan {
        segments: VecDeque<Request>,
        line: String,
    },
    /// G4: wait for the planner to empty, then `seconds`.
    Dwell {
        seconds: f64,
        started_at: Option<f64>,
        line: String,
    },
    /// `$H`: done at the given time.
    Homing { done_at: f64, line: String },
    /// M0: answered, but reading stops until cycle start.
    ProgramPause,
    /// G38.x: waits for the planner to empty, then moves until contact;
    /// answered (after `[PRB:]`) once at rest.
    Probe {
        probe: ProbeRequest,
        started: bool,
        line: String,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct HoldDecel {
    total_s: f64,
    left_s: f64,
}

/// grbl's modal state (`gc_state`).
#[derive(Debug, Clone, PartialEq)]
struct Modal {
    motion: u8,
    plane: u8,
    inches: bool,
    incremental: bool,
    inverse_time: bool,
    coord: usize,
    feed_mm_min: f64,
    spindle: u8,
    spindle_rpm: f64,
    flood: bool,
    tool: u32,
    program_flow: Option<u8>,
    g92: [f64; 3],
    tlo: f64,
}

impl Default for Modal {
    fn default() -> Self {
        Self {
            motion: 0,
            plane: 17,
            inches: false,
            incremental: false,
            inverse_time: false,
            coord: 0,
            feed_mm_min: 0.0,
            spindle: 5,
            spindle_rpm: 0.0,
            flood: false,
            tool: 0,
            program_flow: None,
            g92: [0.0; 3],
            tlo: 0.0,
        }
    }
}

/// The fake board. See the module documentation.
#[derive(Debug, Clone)]
pub struct FakeGrbl {
    options: FakeOptions,
    settings: Settings,
    rx: VecDeque<u8>,
    /// The line grbl's main loop is assembling, pre-parsed.
    line: Vec<u8>,
    in_paren: bool,
    in_semicolon: bool,
    overflow: bool,
    out: Vec<u8>,
    log: FakeLog,
    state: MachineState,
    /// A limit alarm: nothing but a reset is heard.
    critical: bool,
    modal: Modal,
    coord_systems: [[f64; 3]; 6],
    position: [f64; 3],
    /// Where the parser's last block ended (grbl's `gc_state.position`):
    /// the start of the next block, ahead of the machine.
    parser_position: [f64; 3],
    /// Where the last planned block ends, on whole steps (grbl's
    /// `pl.position`).
    plan_end: [f64; 3],
    planner: VecDeque<Segment>,
    pending: Option<Pending>,
    hold: Option<HoldDecel>,
    /// The hold in progress cancels a jog (ends in Idle, planner flushed).
    jog_hold: bool,
    /// The hold in progress is a probe's motion cancel (ends in Idle,
    /// planner flushed).
    cancel_hold: bool,
    probing: Option<Probing>,
    /// grbl's `sys_probe_position` (machine, on steps) and
    /// `sys.probe_succeeded`, as `[PRB:]` and `$#` report them.
    probe_position: [f64; 3],
    probe_succeeded: bool,
    overrides: Overrides,
    reporter: StatusReporter,
    status_requested: bool,
    reset_requested: bool,
    now_s: f64,
    startup_lines: [String; 2],
    build_user: String,
}

impl FakeGrbl {
    /// A board just powered up: its banner is already in the output.
    pub fn new(options: FakeOptions) -> Self {
        let mut settings = Settings::default();
        let _ = settings.write(10, f64::from(options.report_mask));
        for &(id, value) in &options.settings {
            let _ = settings.write(id, value);
        }
        let start = options.start_mm;
        let g54 = options.work_offset_mm;
        let mut board = Self {
            options,
            settings,
            rx: VecDeque::new(),
            line: Vec::new(),
            in_paren: false,
            in_semicolon: false,
            overflow: false,
            out: Vec::new(),
            log: FakeLog::default(),
            state: MachineState::Idle,
            critical: false,
            modal: Modal::default(),
            coord_systems: [g54, [0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]],
            position: [0.0; 3],
            parser_position: [0.0; 3],
            plan_end: [0.0; 3],
            planner: VecDeque::new(),
            pending: None,
            hold: None,
            jog_hold: false,
            cancel_hold: false,
            probing: None,
            probe_position: [0.0; 3],
            probe_succeeded: false,
            overrides: Overrides::default(),
            reporter: StatusReporter::new(),
            status_requested: false,
            reset_requested: false,
            now_s: 0.0,
            startup_lines: [String::new(), String::new()],
            build_user: String::new(),
        };
        let start = board.on_steps(start);
        board.position = start;
        board.parser_position = start;
        board.plan_end = start;
        board.log.path.push(start);
        board.out.extend_from_slice(BANNER.as_bytes());
        board
    }

    /// The machine now rests where it is: the parser and the planner start
    /// from the position on whole steps (grbl's `gc_sync_position`,
    /// `plan_sync_position`); a stop between two blocks joins the path.
    fn sync_position(&mut self) {
        let p = self.on_steps(self.position());
        if self.log.path.last() != Some(&p) {
            self.log.path.push(p);
        }
        self.position = p;
        self.parser_position = p;
        self.plan_end = p;
        self.planner.clear();
    }

    pub fn log(&self) -> &FakeLog {
        &self.log
    }

    pub fn state(&self) -> MachineState {
        self.state
    }

    /// Machine position, mm.
    pub fn position(&self) -> [f64; 3] {
        self.planner
            .front()
            .map(Segment::position)
            .unwrap_or(self.position)
    }

    /// Bytes the board has written since the last call.
    pub fn take_output(&mut self) -> Vec<u8> {
        std::mem::take(&mut self.out)
    }

    /// grbl's serial receive interrupt.
    pub fn receive(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.log.received.push(b);
            if let Some(rt) = Realtime::from_byte(b) {
                self.log.realtime.push(rt);
                self.realtime(rt);
            } else if b >= 0x80 {
                // grbl throws unknown extended bytes away.
            } else if self.rx.len() < self.options.rx_buffer_bytes {
                self.rx.push_back(b);
                self.log.buffered_bytes += 1;
                self.log.peak_rx_bytes = self.log.peak_rx_bytes.max(self.rx.len());
            } else {
                self.log.overflowed_bytes += 1;
            }
        }
    }

    fn in_motion(&self) -> bool {
        matches!(
            self.state,
            MachineState::Run | MachineState::Jog | MachineState::Home
        ) || self.hold.is_some()
    }

    fn realtime(&mut self, rt: Realtime) {
        use Realtime::*;
        match rt {
            SoftReset => self.reset_requested = true,
            StatusReport => self.status_requested = true,
            CycleStart => {
                if self.state == (MachineState::Hold { complete: true }) {
                    self.state = if self.planner.is_empty() {
                        MachineState::Idle
                    } else {
                        MachineState::Run
                    };
                }
                if self.pending == Some(Pending::ProgramPause) {
                    self.pending = None;
                    self.modal.program_flow = None;
                }
            }
            FeedHold | JogCancel => {
                let jog_only = rt == JogCancel;
                match self.state {
                    MachineState::Jog | MachineState::Run
                        if !jog_only || self.state == MachineState::Jog =>
                    {
                        let v = self
                            .planner
                            .front()
                            .map(|s| self.speed_mm_s(s))
                            .unwrap_or(0.0);
                        let accel = self.settings.get(120).unwrap_or(10.0).max(1e-3);
                        let total_s = (v / accel).max(1e-3);
                        self.hold = Some(HoldDecel {
                            total_s,
                            left_s: total_s,
                        });
                        self.jog_hold = self.state == MachineState::Jog;
                        self.state = MachineState::Hold { complete: false };
                    }
                    MachineState::Idle if !jog_only => {
                        self.state = MachineState::Hold { complete: true }
                    }
                    _ => {}
                }
            }
            _ => {
                self.overrides.apply(rt);
            }
        }
    }

    fn speed_mm_s(&self, s: &Segment) -> f64 {
        let pct = if s.rapid {
            self.overrides.rapid_pct
        } else if s.jog {
            100
        } else {
            self.overrides.feed_pct
        };
        (s.rate_mm_min * f64::from(pct) / 100.0 / 60.0).max(1e-6)
    }

    /// grbl's main loop, at simulated time `now_s` (seconds, non-decreasing).
    pub fn poll(&mut self, now_s: f64) {
        let dt = (now_s - self.now_s).max(0.0);
        self.now_s = now_s.max(self.now_s);
        if self.reset_requested {
            self.reset();
        }
        self.advance(dt);
        if self.status_requested {
            self.status_requested = false;
            if !self.critical {
                self.write_status();
            }
        }
        if self.critical || self.state == MachineState::Sleep {
            return;
        }
        if let Some(p) = self.pending.take() {
            self.pending = self.resume(p);
        }
        while self.pending.is_none() && !self.critical && self.state != MachineState::Sleep {
            let Some(b) = self.rx.pop_front() else { break };
            if let Some(line) = self.assemble(b) {
                let (text, overflow) = line;
                self.execute(text, overflow);
            }
        }
    }

    /// grbl's line assembly (`protocol_main_loop`): returns the pre-parsed
    /// line at a line end.
    fn assemble(&mut self, c: u8) -> Option<(String, bool)> {
        if c == b'\n' || c == b'\r' {
            let text = String::from_utf8_lossy(&self.line).into_owned();
            let overflow = self.overflow;
            self.line.clear();
            self.in_paren = false;
            self.in_semicolon = false;
            self.overflow = false;
            return Some((text, overflow));
        }
        if self.in_paren || self.in_semicolon || self.overflow {
            if c == b')' {
                self.in_paren = false;
            }
            return None;
        }
        match c {
            0..=b' ' | b'/' => {}
            b'(' => self.in_paren = true,
            b';' => self.in_semicolon = true,
            _ if self.line.len() >= GRBL_LINE_BUFFER_SIZE - 1 => self.overflow = true,
            _ => self.line.push(c.to_ascii_uppercase()),
        }
        None
    }

    fn respond(&mut self, line: String, response: String) {
        self.out.extend_from_slice(response.as_bytes());
        self.log.lines.push((line, response));
    }

    fn execute(&mut self, line: String, overflow: bool) {
        if overflow {
            return self.respond(line, response::error(ErrorCode::Overflow));
        }
        if line.is_empty() {
            return self.respond(line, OK.into());
        }
        if line.starts_with('$') {
            return self.system(line);
        }
        if matches!(self.state, MachineState::Alarm | MachineState::Jog) {
            return self.respond(line, response::error(ErrorCode::SystemGcLock));
        }
        match self.gcode(&line, false) {
            Ok(Action::Done) => self.respond(line, OK.into()),
            Ok(Action::Plan(segments)) => {
                self.pending = self.resume(Pending::Plan {
                    segments: segments.into(),
                    line,
                });
            }
            Ok(Action::Dwell(seconds)) => {
                self.pending = self.resume(Pending::Dwell {
                    seconds,
                    started_at: None,
                    line,
                });
            }
            Ok(Action::Pause) => {
                self.respond(line, OK.into());
                self.pending = Some(Pending::ProgramPause);
            }
            Ok(Action::Probe(probe)) => {
                self.pending = self.resume(Pending::Probe {
                    probe,
                    started: false,
                    line,
                });
            }
            Ok(Action::SoftLimit) => {
                self.sync_position();
                self.state = MachineState::Alarm;
                self.critical = true;
                self.out
                    .extend_from_slice(response::alarm(AlarmCode::SoftLimit).as_bytes());
                self.out
                    .extend_from_slice(Message::ResetToContinue.line().as_bytes());
                self.log.lines.push((line, "ALARM:2".into()));
            }
            Err(e) => self.respond(line, response::error(e)),
        }
    }

    /// Continues a waiting line; returns it again while it still waits.
    fn resume(&mut self, p: Pending) -> Option<Pending> {
        match p {
            Pending::Plan { mut segments, line } => {
                while self.planner.len() < self.options.planner_blocks {
                    let Some(r) = segments.pop_front() else { break };
                    // Check mode: mc_line returns before the planner; the
                    // machine does not move.
                    if self.state == MachineState::Check {
                        continue;
                    }
                    let Some(s) = self.plan_block(&r) else {
                        continue;
                    };
                    if self.state == MachineState::Idle {
                        self.state = if s.jog {
                            MachineState::Jog
                        } else {
                            MachineState::Run
                        };
                    }
                    self.planner.push_back(s);
                }
                if segments.is_empty() {
                    self.respond(line, OK.into());
                    None
                } else {
                    Some(Pending::Plan { segments, line })
                }
            }
            Pending::Dwell {
                seconds,
                started_at,
                line,
            } => {
                if self.state == MachineState::Check {
                    self.respond(line, OK.into());
                    return None;
                }
                if !self.planner.is_empty() || self.hold.is_some() {
                    return Some(Pending::Dwell {
                        seconds,
                        started_at,
                        line,
                    });
                }
                let start = started_at.unwrap_or(self.now_s);
                if self.now_s - start >= seconds {
                    self.respond(line, OK.into());
                    None
                } else {
                    Some(Pending::Dwell {
                        seconds,
                        started_at: Some(start),
                        line,
                    })
                }
            }
            Pending::Homing { done_at, line } => {
                if self.now_s >= done_at {
                    self.position = [0.0; 3];
                    self.sync_position();
                    self.state = MachineState::Idle;
                    self.respond(line, OK.into());
                    None
                } else {
                    Some(Pending::Homing { done_at, line })
                }
            }
            Pending::ProgramPause => Some(Pending::ProgramPause),
            Pending::Probe {
                probe,
                started,
                line,
            } => self.probe_cycle(probe, started, line),
        }
    }

    /// grbl's `mc_probe_cycle`, one poll at a time.
    fn probe_cycle(&mut self, probe: ProbeRequest, started: bool, line: String) -> Option<Pending> {
        let busy = !self.planner.is_empty()
            || self.hold.is_some()
            || !matches!(self.state, MachineState::Idle | MachineState::Check);
        if self.state == MachineState::Check {
            // GC_PROBE_CHECK_MODE: the parser goes on from the target.
            self.respond(line, OK.into());
            return None;
        }
        if busy {
            return Some(Pending::Probe {
                probe,
                started,
                line,
            });
        }
        if !started {
            // protocol_buffer_synchronize() is done: the probe's start.
            self.probe_succeeded = false;
            let from = self.position;
            let touching = self.options.probe.is_some_and(|s| s.inside(from));
            if touching == probe.toward {
                self.out
                    .extend_from_slice(response::alarm(AlarmCode::ProbeFailInitial).as_bytes());
                self.state = MachineState::Alarm;
                self.sync_position();
                self.respond(line, OK.into());
                return None;
            }
            let Some(seg) = self.plan_block(&probe.request) else {
                self.respond(line, OK.into());
                return None;
            };
            let trip_mm = self
                .options
                .probe
                .and_then(|s| s.contact(seg.start, seg.end, probe.toward))
                .map(|t| t * seg.length_mm);
            self.probing = Some(Probing {
                trip_mm,
                tripped: false,
            });
            self.planner.push_back(seg);
            self.state = MachineState::Run;
            return Some(Pending::Probe {
                probe,
                started: true,
                line,
            });
        }
        // At rest: the cycle is over.
        let tripped = self.probing.take().is_some_and(|p| p.tripped);
        if tripped {
            self.probe_succeeded = true;
        } else if probe.no_error {
            self.probe_position = self.on_steps(self.position);
        } else {
            self.out
                .extend_from_slice(response::alarm(AlarmCode::ProbeFailContact).as_bytes());
            self.state = MachineState::Alarm;
        }
        self.sync_position();
        let prb = format!(
            "[PRB:{}:{}]\r\n",
            self.probe_position
                .iter()
                .map(|v| format!("{v:.3}"))
                .collect::<Vec<_>>()
                .join(","),
            u8::from(self.probe_succeeded)
        );
        self.out.extend_from_slice(prb.as_bytes());
        self.respond(line, OK.into());
        None
    }

    /// How far the front block still goes before the probe trips, while a
    /// probe move runs and has not tripped.
    fn trip_left(&self) -> Option<f64> {
        let p = self.probing.filter(|p| !p.tripped)?;
        let seg = self.planner.front()?;
        Some((p.trip_mm? - seg.done_mm).max(0.0))
    }

    /// The probe input changed here: latch the position and cancel the
    /// motion (a deceleration at `$120` to rest, ending Idle).
    fn trip(&mut self) {
        self.probe_position = self.on_steps(self.position());
        if let Some(p) = self.probing.as_mut() {
            p.tripped = true;
        }
        self.cancel_hold = true;
        if self.hold.is_none() {
            let v = self
                .planner
                .front()
                .map(|s| self.speed_mm_s(s))
                .unwrap_or(0.0);
            let accel = self.settings.get(120).unwrap_or(10.0).max(1e-3);
            let total_s = (v / accel).max(1e-3);
            self.hold = Some(HoldDecel {
                total_s,
                left_s: total_s,
            });
            self.state = MachineState::Hold { complete: false };
        }
    }

    fn advance(&mut self, mut dt: f64) {
        while dt > 0.0 {
            if !matches!(self.state, MachineState::Run | MachineState::Jog) && self.hold.is_none() {
                return;
            }
            let Some(seg) = self.planner.front() else {
                if self.hold.take().is_some() {
                    // The motion ended while decelerating: the hold is complete.
                    let jog = self.state == MachineState::Jog || self.jog_hold || self.cancel_hold;
                    if self.cancel_hold {
                        self.sync_position();
                    }
                    self.cancel_hold = false;
                    self.state = if jog {
                        MachineState::Idle
                    } else {
                        MachineState::Hold { complete: true }
                    };
                    self.jog_hold = false;
                }
                break;
            };
            let v = self.speed_mm_s(seg);
            let remaining = (seg.length_mm - seg.done_mm).max(0.0);
            if let Some(mut h) = self.hold {
                let step = dt.min(0.001).min(h.left_s);
                let dist = (v * (h.left_s / h.total_s) * step).min(remaining);
                match self.trip_left() {
                    Some(left) if left <= dist => {
                        self.move_front(left);
                        self.trip();
                        self.move_front(dist - left);
                    }
                    _ => self.move_front(dist),
                }
                h.left_s -= step;
                dt -= step;
                self.hold = Some(h);
                if h.left_s <= 1e-12 {
                    self.hold = None;
                    self.state = MachineState::Hold { complete: true };
                    self.jog_hold = false;
                    if self.cancel_hold || self.planner.front().is_some_and(|s| s.jog) {
                        self.cancel_hold = false;
                        self.sync_position();
                        self.state = MachineState::Idle;
                    }
                    return;
                }
                continue;
            }
            if let Some(left) = self.trip_left()
                && left <= remaining
                && left / v <= dt
            {
                self.move_front(left);
                dt -= left / v;
                self.trip();
                continue;
            }
            let need = remaining / v;
            if need <= dt {
                self.move_front(remaining);
                dt -= need;
            } else {
                self.move_front(v * dt);
                dt = 0.0;
            }
        }
        if self.planner.is_empty()
            && self.hold.is_none()
            && matches!(self.state, MachineState::Run | MachineState::Jog)
        {
            self.state = MachineState::Idle;
        }
    }

    fn move_front(&mut self, dist: f64) {
        if let Some(seg) = self.planner.front_mut() {
            seg.done_mm += dist;
            if seg.done_mm >= seg.length_mm - 1e-12 {
                self.position = seg.end;
                self.log.path.push(seg.end);
                self.planner.pop_front();
            }
        }
    }

    fn wco(&self) -> [f64; 3] {
        let c = self.coord_systems[self.modal.coord];
        let mut w: [f64; 3] = std::array::from_fn(|i| c[i] + self.modal.g92[i]);
        w[2] += self.modal.tlo;
        w
    }

    fn write_status(&mut self) {
        let current = self.planner.front();
        let snap = Snapshot {
            state: self.state,
            mpos_mm: self.on_steps(self.position()),
            wco_mm: self.wco(),
            planner_blocks_free: self
                .options
                .planner_blocks
                .saturating_sub(self.planner.len()),
            rx_bytes_free: self.options.rx_buffer_bytes.saturating_sub(self.rx.len()),
            line_number: current.map(|s| s.line_number).filter(|&n| n > 0),
            feed_mm_min: match (current, self.state) {
                (Some(s), MachineState::Run | MachineState::Jog) => self.speed_mm_s(s) * 60.0,
                _ => 0.0,
            },
            spindle_rpm: if self.modal.spindle == 5 {
                0.0
            } else {
                self.modal.spindle_rpm
            },
            overrides: self.overrides,
            accessories: kerf_grbl::status::Accessories {
                spindle_cw: match self.modal.spindle {
                    3 => Some(true),
                    4 => Some(false),
                    _ => None,
                },
                flood: self.modal.flood,
                mist: false,
            },
            pins: Default::default(),
        };
        let options =
            ReportOptions::from_mask(self.settings.report_mask(), self.settings.report_inches());
        let text = self.reporter.report(&snap, options);
        self.out.extend_from_slice(text.as_bytes());
    }

    fn reset(&mut self) {
        self.reset_requested = false;
        self.log.resets += 1;
        if self.in_motion() {
            self.out
                .extend_from_slice(response::alarm(AlarmCode::AbortCycle).as_bytes());
            self.state = MachineState::Alarm;
        }
        self.sync_position();
        self.pending = None;
        self.hold = None;
        self.jog_hold = false;
        self.cancel_hold = false;
        self.probing = None;
        self.rx.clear();
        self.line.clear();
        self.in_paren = false;
        self.in_semicolon = false;
        self.overflow = false;
        self.critical = false;
        self.overrides = Overrides::default();
        let coord = self.modal.coord;
        self.modal = Modal {
            coord,
            ..Modal::default()
        };
        self.reporter.reset();
        self.out.extend_from_slice(BANNER.as_bytes());
        if matches!(self.state, MachineState::Alarm | MachineState::Sleep) {
            self.state = MachineState::Alarm;
            self.out
                .extend_from_slice(Message::AlarmLock.line().as_bytes());
        } else {
            self.state = MachineState::Idle;
            for i in 0..self.startup_lines.len() {
                let line = self.startup_lines[i].clone();
                if !line.is_empty() {
                    let r = self.gcode(&line, false).map(|_| ());
                    self.out
                        .extend_from_slice(response::startup_line_result(&line, r).as_bytes());
                }
            }
        }
    }

    fn system(&mut self, line: String) {
        let cmd = match SystemCommand::parse(&line) {
            Ok(c) => c,
            Err(e) => return self.respond(line, response::error(e)),
        };
        if let Err(e) = cmd.check_state(self.state) {
            return self.respond(line, response::error(e));
        }
        let inches = self.settings.report_inches();
        let text = match cmd {
            SystemCommand::Help => response::HELP.to_string(),
            SystemCommand::Settings => self.settings.format(),
            SystemCommand::ParserState => self.parser_state().format(inches),
            SystemCommand::Parameters => Parameters {
                coord_systems: self.coord_systems,
                g92: self.modal.g92,
                tlo: self.modal.tlo,
                probe: self.probe_position,
                probe_succeeded: self.probe_succeeded,
                ..Parameters::default()
            }
            .format(inches),
            SystemCommand::BuildInfo => format!(
                "[VER:1.1h.20190830:{}]\r\n[OPT:V,{},{}]\r\n",
                self.build_user, self.options.planner_blocks, self.options.rx_buffer_bytes
            ),
            SystemCommand::SetBuildInfo(s) => {
                self.build_user = s;
                String::new()
            }
            SystemCommand::StartupLines => response::startup_lines(&self.startup_lines),
            SystemCommand::SetStartupLine { index, line: l } => {
                if !l.is_empty()
                    && let Err(e) = self.gcode(&l, true)
                {
                    return self.respond(line, response::error(e));
                }
                if let Some(slot) = self.startup_lines.get_mut(usize::from(index)) {
                    *slot = l;
                }
                String::new()
            }
            SystemCommand::CheckMode => {
                if self.state == MachineState::Check {
                    self.reset_requested = true;
                    Message::Disabled.line()
                } else {
                    self.state = MachineState::Check;
                    Message::Enabled.line()
                }
            }
            SystemCommand::Unlock => {
                if self.state == MachineState::Alarm {
                    self.state = MachineState::Idle;
                    Message::CautionUnlocked.line()
                } else {
                    String::new()
                }
            }
            SystemCommand::Home(_) => {
                if self.settings.get(22) == Some(0.0) {
                    return self.respond(line, response::error(ErrorCode::SettingDisabled));
                }
                self.state = MachineState::Home;
                self.pending = Some(Pending::Homing {
                    done_at: self.now_s + 0.5,
                    line,
                });
                return;
            }
            SystemCommand::Jog(words) => match self.jog(&words) {
                Ok(seg) => {
                    self.pending = self.resume(Pending::Plan {
                        segments: VecDeque::from([seg]),
                        line,
                    });
                    return;
                }
                Err(e) => return self.respond(line, response::error(e)),
            },
            SystemCommand::Sleep => {
                self.respond(line, OK.into());
                self.out
                    .extend_from_slice(Message::Sleeping.line().as_bytes());
                self.state = MachineState::Sleep;
                return;
            }
            SystemCommand::Restore(_) => {
                self.settings = Settings::default();
                self.reset_requested = true;
                Message::RestoringDefaults.line()
            }
            SystemCommand::WriteSetting { id, value } => match self.settings.write(id, value) {
                Ok(_) => String::new(),
                Err(e) => return self.respond(line, response::error(e)),
            },
        };
        self.out.extend_from_slice(text.as_bytes());
        self.respond(line, OK.into());
    }

    fn parser_state(&self) -> ParserState {
        ParserState {
            motion: match self.modal.motion {
                1 => "1",
                2 => "2",
                3 => "3",
                80 => "80",
                102 => "38.2",
                103 => "38.3",
                104 => "38.4",
                105 => "38.5",
                _ => "0",
            },
            coord_system: 54 + self.modal.coord as u8,
            plane: self.modal.plane,
            inches: self.modal.inches,
            incremental: self.modal.incremental,
            inverse_time: self.modal.inverse_time,
            program_flow: self.modal.program_flow,
            spindle: self.modal.spindle,
            mist: false,
            flood: self.modal.flood,
            tool: self.modal.tool,
            feed_mm_min: self.modal.feed_mm_min,
            spindle_rpm: self.modal.spindle_rpm,
        }
    }

    fn jog(&mut self, text: &str) -> Result<Request, ErrorCode> {
        let jog = Jog::parse(text, self.modal.inches, self.modal.incremental)?;
        let start = self.parser_position;
        let target = jog.target(start, self.wco());
        if self.outside_limits(&target) {
            return Err(ErrorCode::TravelExceeded);
        }
        self.parser_position = target;
        Ok(request(target, jog.feed_mm_min, false, true, 0))
    }

    fn outside_limits(&self, t: &[f64; 3]) -> bool {
        self.options
            .soft_limits_mm
            .is_some_and(|b| (0..3).any(|i| t[i] < b[i][0] - 1e-9 || t[i] > b[i][1] + 1e-9))
    }

    /// grbl's steps per mm ($100-$102), in its `float`.
    fn steps_per_mm(&self) -> [f32; 3] {
        std::array::from_fn(|i| {
            self.settings
                .get(100 + i as u16)
                .filter(|v| *v > 0.0)
                .unwrap_or(250.0) as f32
        })
    }

    /// A position rounded to whole steps (`lround(target * steps_per_mm)`),
    /// back in mm as grbl reports it (`steps / steps_per_mm`).
    fn on_steps(&self, p: [f64; 3]) -> [f64; 3] {
        let spm = self.steps_per_mm();
        std::array::from_fn(|i| {
            let steps = (p[i] as f32 * spm[i]).round();
            f64::from(steps / spm[i])
        })
    }

    /// grbl's `plan_buffer_line`: the block from the end of the last one to
    /// the request's target on whole steps; None when no step moves.
    fn plan_block(&mut self, r: &Request) -> Option<Segment> {
        let start = self.plan_end;
        let end = self.on_steps(r.target);
        if end == start {
            return None;
        }
        self.plan_end = end;
        Some(self.segment(start, end, r.rate_mm_min, r.rapid, r.jog, r.line_number))
    }

    fn segment(
        &self,
        start: [f64; 3],
        end: [f64; 3],
        rate: f64,
        rapid: bool,
        jog: bool,
        line: u32,
    ) -> Segment {
        let d: [f64; 3] = std::array::from_fn(|i| end[i] - start[i]);
        let length = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        // Each axis keeps to its own maximum rate ($110-$112).
        let mut limit = f64::INFINITY;
        for (i, di) in d.iter().enumerate() {
            if di.abs() > 1e-12 {
                let max = self.settings.get(110 + i as u16).unwrap_or(500.0);
                limit = limit.min(max * length / di.abs());
            }
        }
        let rate = if rapid { limit } else { rate.min(limit) };
        Segment {
            start,
            end,
            length_mm: length,
            rate_mm_min: if rate.is_finite() { rate } else { 500.0 },
            rapid,
            jog,
            line_number: line,
            done_mm: 0.0,
        }
    }

    /// Runs one G-code block (grbl's `gc_execute_line`, its subset).
    /// `dry` checks without changing anything (for `$N=` lines).
    fn gcode(&mut self, line: &str, dry: bool) -> Result<Action, ErrorCode> {
        let ws = words_f32(line)?;
        let mut b = BlockWords::default();
        for w in &ws {
            b.add(*w)?;
        }
        if dry {
            return Ok(Action::Done);
        }
        self.run_block(&b)
    }

    fn run_block(&mut self, b: &BlockWords) -> Result<Action, ErrorCode> {
        let get = |l: u8| b.value(l);
        if let Some(n) = get(b'N')
            && !(0.0..=9_999_999.0).contains(&n)
        {
            return Err(ErrorCode::InvalidLineNumber);
        }
        for l in [b'F', b'S', b'T', b'P', b'N'] {
            if get(l).is_some_and(|v| v < 0.0) {
                return Err(ErrorCode::NegativeValue);
            }
        }
        if get(b'T').is_some_and(|t| t > 255.0) {
            return Err(ErrorCode::MaxValueExceeded);
        }
        let mut m = self.modal.clone();
        if let Some(u) = b.units {
            m.inches = u == 20;
        }
        let unit = if m.inches { MM_PER_INCH } else { 1.0 };
        if let Some(p) = b.plane {
            m.plane = p;
        }
        if let Some(d) = b.distance {
            m.incremental = d == 91;
        }
        if let Some(f) = b.feed_mode {
            m.inverse_time = f == 93;
        }
        if let Some(c) = b.coord {
            m.coord = c;
        }
        if let Some(mo) = b.motion {
            m.motion = mo;
        }
        if let Some(f) = get(b'F') {
            m.feed_mm_min = if m.inverse_time { f } else { f * unit };
        } else if b.feed_mode == Some(93) {
            m.feed_mm_min = 0.0;
        }
        if let Some(s) = get(b'S') {
            m.spindle_rpm = s;
        }
        if let Some(t) = get(b'T') {
            m.tool = t as u32;
        }
        if let Some(sp) = b.spindle {
            m.spindle = sp;
        }
        if let Some(c) = b.coolant {
            m.flood = c == 8;
        }
        let mut used = vec![b'N', b'F', b'S', b'T'];
        let axis_words = [get(b'X'), get(b'Y'), get(b'Z')];
        let has_axes = axis_words.iter().any(Option::is_some);
        let wco_of = |m: &Modal, cs: &[[f64; 3]; 6]| -> [f64; 3] {
            let c = cs[m.coord];
            let mut w: [f64; 3] = std::array::from_fn(|i| c[i] + m.g92[i]);
            w[2] += m.tlo;
            w
        };
        let start = self.parser_position;
        let line_number = get(b'N').map(|n| n as u32).unwrap_or(0);
        let mut action = Action::Done;
        // Non-modal commands first, as grbl orders them.
        match b.non_modal {
            Some(NonModal::Dwell) => {
                let p = get(b'P').ok_or(ErrorCode::ValueWordMissing)?;
                used.push(b'P');
                action = Action::Dwell(p);
            }
            Some(NonModal::SetCoord { l20 }) => {
                let p = get(b'P').ok_or(ErrorCode::ValueWordMissing)?;
                let l = get(b'L').ok_or(ErrorCode::ValueWordMissing)?;
                used.extend([b'P', b'L', b'X', b'Y', b'Z']);
                if (l == 20.0) != l20 || !(l == 2.0 || l == 20.0) {
                    return Err(ErrorCode::UnsupportedCommand);
                }
                let idx = if p == 0.0 {
                    m.coord
                } else {
                    (p as usize).saturating_sub(1)
                };
                if idx > 5 || p.fract() != 0.0 {
                    return Err(ErrorCode::UnsupportedCoordSys);
                }
                for (i, v) in axis_words.iter().enumerate() {
                    if let Some(v) = v {
                        self.coord_systems[idx][i] = if l20 {
                            start[i] - v * unit - m.g92[i]
                        } else {
                            v * unit
                        };
                    }
                }
            }
            Some(NonModal::SetOffset) => {
                if !has_axes {
                    return Err(ErrorCode::NoAxisWords);
                }
                used.extend([b'X', b'Y', b'Z']);
                let c = self.coord_systems[m.coord];
                for (i, v) in axis_words.iter().enumerate() {
                    if let Some(v) = v {
                        m.g92[i] = start[i] - c[i] - v * unit;
                    }
                }
            }
            Some(NonModal::ClearOffset) => m.g92 = [0.0; 3],
            Some(NonModal::GoHome) => {
                used.extend([b'X', b'Y', b'Z']);
                self.parser_position = [0.0; 3];
                action = Action::Plan(vec![request([0.0; 3], 0.0, true, false, line_number)]);
            }
            Some(NonModal::Machine) | None => {}
        }
        if let Some(t) = b.tool_length {
            if t == 49 {
                m.tlo = 0.0;
            } else {
                m.tlo = get(b'Z').ok_or(ErrorCode::G43DynamicAxisError)? * unit;
                used.push(b'Z');
            }
        }
        let motion_words = !matches!(
            b.non_modal,
            Some(NonModal::SetOffset | NonModal::SetCoord { .. } | NonModal::GoHome)
        ) && b.tool_length != Some(43);
        if motion_words && has_axes {
            if m.motion == 80 {
                return Err(ErrorCode::AxisWordsExist);
            }
            let machine = b.non_modal == Some(NonModal::Machine);
            if machine && m.motion > 1 {
                return Err(ErrorCode::G53InvalidMotionMode);
            }
            used.extend([b'X', b'Y', b'Z']);
            let wco = wco_of(&m, &self.coord_systems);
            // gc_execute_line's target, in its `float`.
            let target: [f64; 3] = std::array::from_fn(|i| match axis_words[i] {
                None => start[i],
                Some(v) => {
                    let v = if m.inches {
                        v as f32 * MM_PER_INCH as f32
                    } else {
                        v as f32
                    };
                    f64::from(if machine {
                        v
                    } else if m.incremental {
                        start[i] as f32 + v
                    } else {
                        v + wco[i] as f32
                    })
                }
            });
            let feed_rate = |len: f64| -> Result<f64, ErrorCode> {
                if m.inverse_time {
                    let f = get(b'F').ok_or(ErrorCode::UndefinedFeedRate)?;
                    Ok(if f > 0.0 { len * f } else { 0.0 })
                } else if m.feed_mm_min > 0.0 {
                    Ok(m.feed_mm_min)
                } else {
                    Err(ErrorCode::UndefinedFeedRate)
                }
            };
            let segments = match m.motion {
                0 => vec![request(target, 0.0, true, false, line_number)],
                1 => {
                    let len = dist(&start, &target);
                    vec![request(target, feed_rate(len)?, false, false, line_number)]
                }
                2 | 3 => {
                    used.extend([b'I', b'J', b'K', b'R']);
                    let arc = self.arc(b, &m, start, target, unit)?;
                    let mut len = 0.0;
                    let mut at = start;
                    for p in &arc {
                        len += dist(&at, p);
                        at = *p;
                    }
                    let rate = feed_rate(len)?;
                    arc.into_iter()
                        .map(|p| request(p, rate, false, false, line_number))
                        .collect()
                }
                102..=105 => {
                    // gc_execute_line: a probe needs a feed, in G94, and a
                    // target other than where it is.
                    if m.inverse_time {
                        return Err(ErrorCode::UnsupportedCommand);
                    }
                    if (0..3).all(|i| (target[i] - start[i]).abs() < 1e-9) {
                        return Err(ErrorCode::InvalidTarget);
                    }
                    let r = request(target, feed_rate(0.0)?, false, false, line_number);
                    if self.outside_limits(&target) {
                        return Ok(Action::SoftLimit);
                    }
                    // Where the probe stops is known once it has.
                    self.parser_position = target;
                    self.modal = m;
                    return Ok(Action::Probe(ProbeRequest {
                        request: r,
                        toward: m_probe_toward(self.modal.motion),
                        no_error: matches!(self.modal.motion, 103 | 105),
                    }));
                }
                _ => return Err(ErrorCode::UnsupportedCommand),
            };
            if self.outside_limits(&target) {
                return Ok(Action::SoftLimit);
            }
            self.parser_position = target;
            if matches!(action, Action::Done) {
                action = Action::Plan(segments);
            }
        } else if (m.motion == 2 || m.motion == 3) && b.motion.is_some() {
            return Err(ErrorCode::NoAxisWordsInPlane);
        } else if (102..=105).contains(&m.motion) && b.motion.is_some() {
            return Err(ErrorCode::NoAxisWords);
        }
        for w in b.seen.iter() {
            if !used.contains(w) {
                return Err(ErrorCode::UnusedWords);
            }
        }
        if let Some(flow) = b.stop {
            match flow {
                0 => action = Action::Pause,
                2 | 30 => {
                    // grbl: program end restores modal defaults after the queue empties.
                    let coord = 0;
                    m = Modal {
                        coord,
                        tool: m.tool,
                        program_flow: None,
                        ..Modal::default()
                    };
                    self.out
                        .extend_from_slice(Message::ProgramEnd.line().as_bytes());
                }
                _ => {}
            }
        }
        self.modal = m;
        Ok(action)
    }

    /// The points of an arc as grbl computes them: `gc_execute_line`'s
    /// checks and centre, then `mc_arc`'s segments, all in single precision
    /// as on the AVR (where `double` is `float`).
    fn arc(
        &self,
        b: &BlockWords,
        m: &Modal,
        start: [f64; 3],
        target: [f64; 3],
        unit: f64,
    ) -> Result<Vec<[f64; 3]>, ErrorCode> {
        let (a0, a1, a2) = match m.plane {
            18 => (2, 0, 1),
            19 => (1, 2, 0),
            _ => (0, 1, 2),
        };
        let in_plane = [b.value(b"XYZ"[a0]), b.value(b"XYZ"[a1])];
        if in_plane.iter().all(Option::is_none) {
            return Err(ErrorCode::NoAxisWordsInPlane);
        }
        let position: [f32; 3] = start.map(|v| v as f32);
        let target32: [f32; 3] = target.map(|v| v as f32);
        let unit = unit as f32;
        let x = target32[a0] - position[a0];
        let y = target32[a1] - position[a1];
        let clockwise = m.motion == 2;
        let mut offset = [0f32; 3];
        let radius = if let Some(r) = b.value(b'R') {
            if position == target32 {
                return Err(ErrorCode::InvalidTarget);
            }
            let mut r = r as f32;
            if unit != 1.0 {
                r *= unit;
            }
            let mut h = 4.0 * r * r - x * x - y * y;
            if h < 0.0 {
                return Err(ErrorCode::ArcRadiusError);
            }
            h = -h.sqrt() / hypot_f(x, y);
            if !clockwise {
                h = -h;
            }
            if r < 0.0 {
                h = -h;
                r = -r;
            }
            offset[a0] = 0.5 * (x - y * h);
            offset[a1] = 0.5 * (y + x * h);
            r
        } else {
            let ijk = [b.value(b'I'), b.value(b'J'), b.value(b'K')];
            if ijk[a0].is_none() && ijk[a1].is_none() {
                return Err(ErrorCode::NoOffsetsInPlane);
            }
            for i in 0..3 {
                offset[i] = ijk[i].map_or(0.0, |v| v as f32);
                if unit != 1.0 {
                    offset[i] *= unit;
                }
            }
            let target_r = hypot_f(x - offset[a0], y - offset[a1]);
            let r = hypot_f(offset[a0], offset[a1]);
            let delta_r = (target_r - r).abs();
            if delta_r > 0.005 && (delta_r > 0.5 || delta_r > 0.001 * r) {
                return Err(ErrorCode::InvalidTarget);
            }
            r
        };
        let tolerance = self.settings.get(12).unwrap_or(0.002) as f32;
        let points = mc_arc(
            position,
            target32,
            offset,
            radius,
            (a0, a1, a2),
            clockwise,
            tolerance,
        );
        Ok(points.into_iter().map(|p| p.map(f64::from)).collect())
    }
}

/// grbl's `hypot_f` (nuts_bolts.c).
fn hypot_f(x: f32, y: f32) -> f32 {
    (x * x + y * y).sqrt()
}

/// grbl's `N_ARC_CORRECTION` (config.h): exact trigonometry every 12 segments.
const N_ARC_CORRECTION: u8 = 12;

/// grbl's `ARC_ANGULAR_TRAVEL_EPSILON` (config.h), radians.
const ARC_ANGULAR_TRAVEL_EPSILON: f32 = 5e-7;

/// grbl 1.1h's `mc_arc` (motion_control.c), line for line, in `float`: the
/// segment count rounded down, the small-angle rotation with its exact
/// correction every [`N_ARC_CORRECTION`] segments. Returns the target of
/// every `mc_line` it makes, the arc's own target last.
fn mc_arc(
    mut position: [f32; 3],
    target: [f32; 3],
    offset: [f32; 3],
    radius: f32,
    (axis_0, axis_1, axis_linear): (usize, usize, usize),
    is_clockwise_arc: bool,
    arc_tolerance: f32,
) -> Vec<[f32; 3]> {
    use std::f32::consts::PI;
    let center_axis0 = position[axis_0] + offset[axis_0];
    let center_axis1 = position[axis_1] + offset[axis_1];
    let mut r_axis0 = -offset[axis_0];
    let mut r_axis1 = -offset[axis_1];
    let rt_axis0 = target[axis_0] - center_axis0;
    let rt_axis1 = target[axis_1] - center_axis1;
    let mut angular_travel =
        (r_axis0 * rt_axis1 - r_axis1 * rt_axis0).atan2(r_axis0 * rt_axis0 + r_axis1 * rt_axis1);
    if is_clockwise_arc {
        if angular_travel >= -ARC_ANGULAR_TRAVEL_EPSILON {
            angular_travel -= 2.0 * PI;
        }
    } else if angular_travel <= ARC_ANGULAR_TRAVEL_EPSILON {
        angular_travel += 2.0 * PI;
    }
    // uint16_t segments = floor(...): the float is truncated into 16 bits.
    let segments = ((0.5 * angular_travel * radius).abs()
        / (arc_tolerance * (2.0 * radius - arc_tolerance)).sqrt())
    .floor();
    let segments: u16 = if segments.is_finite() && segments > 0.0 {
        segments.min(f32::from(u16::MAX)) as u16
    } else {
        0
    };
    let mut out = Vec::with_capacity(usize::from(segments) + 1);
    if segments > 0 {
        let theta_per_segment = angular_travel / f32::from(segments);
        let linear_per_segment =
            (target[axis_linear] - position[axis_linear]) / f32::from(segments);
        let mut cos_t = 2.0 - theta_per_segment * theta_per_segment;
        let sin_t = theta_per_segment * 0.166_666_67 * (cos_t + 4.0);
        cos_t *= 0.5;
        let mut count: u8 = 0;
        for i in 1..segments {
            if count < N_ARC_CORRECTION {
                let r_axisi = r_axis0 * sin_t + r_axis1 * cos_t;
                r_axis0 = r_axis0 * cos_t - r_axis1 * sin_t;
                r_axis1 = r_axisi;
                count += 1;
            } else {
                let angle = f32::from(i) * theta_per_segment;
                let (sin_ti, cos_ti) = angle.sin_cos();
                r_axis0 = -offset[axis_0] * cos_ti + offset[axis_1] * sin_ti;
                r_axis1 = -offset[axis_0] * sin_ti - offset[axis_1] * cos_ti;
                count = 0;
            }
            position[axis_0] = center_axis0 + r_axis0;
            position[axis_1] = center_axis1 + r_axis1;
            position[axis_linear] += linear_per_segment;
            out.push(position);
        }
    }
    out.push(target);
    out
}

/// grbl's `read_float` (nuts_bolts.c) in its `float`: at most 8 digits kept
/// in an integer, then scaled by 0.01 and 0.1 steps. Returns the value and
/// the bytes read.
fn read_float_f32(text: &[u8]) -> Option<(f32, usize)> {
    let mut i = 0;
    let mut negative = false;
    match text.first() {
        Some(b'-') => {
            negative = true;
            i = 1;
        }
        Some(b'+') => i = 1,
        _ => {}
    }
    let mut intval: u32 = 0;
    let mut exp: i32 = 0;
    let mut ndigit = 0u32;
    let mut decimal = false;
    while let Some(&c) = text.get(i) {
        if c.is_ascii_digit() {
            ndigit += 1;
            if ndigit <= 8 {
                if decimal {
                    exp -= 1;
                }
                intval = intval * 10 + u32::from(c - b'0');
            } else if !decimal {
                exp += 1;
            }
        } else if c == b'.' && !decimal {
            decimal = true;
        } else {
            break;
        }
        i += 1;
    }
    if ndigit == 0 {
        return None;
    }
    let mut value = intval as f32;
    if value != 0.0 {
        while exp <= -2 {
            value *= 0.01;
            exp += 2;
        }
        if exp < 0 {
            value *= 0.1;
        } else {
            while exp > 0 {
                value *= 10.0;
                exp -= 1;
            }
        }
    }
    Some((if negative { -value } else { value }, i))
}

/// The words of a pre-parsed line with grbl's single-precision numbers.
fn words_f32(pre: &str) -> Result<Vec<Word>, ErrorCode> {
    let b = pre.as_bytes();
    let mut i = 0;
    let mut out = Vec::new();
    while i < b.len() {
        let letter = b[i];
        if !letter.is_ascii_uppercase() {
            return Err(ErrorCode::ExpectedCommandLetter);
        }
        i += 1;
        let (value, used) = read_float_f32(&b[i..]).ok_or(ErrorCode::BadNumberFormat)?;
        i += used;
        out.push(Word {
            letter,
            value: f64::from(value),
        });
    }
    Ok(out)
}

fn request(target: [f64; 3], rate_mm_min: f64, rapid: bool, jog: bool, line: u32) -> Request {
    Request {
        target,
        rate_mm_min,
        rapid,
        jog,
        line_number: line,
    }
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

#[derive(Debug, Clone, PartialEq)]
enum Action {
    Done,
    Plan(Vec<Request>),
    Dwell(f64),
    Pause,
    SoftLimit,
    Probe(ProbeRequest),
}

/// G38.2/G38.3 (motion 102/103) move towards contact.
fn m_probe_toward(motion: u8) -> bool {
    matches!(motion, 102 | 103)
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum NonModal {
    Dwell,
    SetCoord { l20: bool },
    GoHome,
    Machine,
    SetOffset,
    ClearOffset,
}

/// The words of one block, sorted into grbl's modal groups.
#[derive(Debug, Clone, Default)]
struct BlockWords {
    motion: Option<u8>,
    plane: Option<u8>,
    distance: Option<u8>,
    units: Option<u8>,
    feed_mode: Option<u8>,
    coord: Option<usize>,
    non_modal: Option<NonModal>,
    tool_length: Option<u8>,
    stop: Option<u8>,
    spindle: Option<u8>,
    coolant: Option<u8>,
    values: [Option<f64>; 26],
    /// Value letters present, in order.
    seen: Vec<u8>,
    groups: u32,
}

impl BlockWords {
    fn value(&self, letter: u8) -> Option<f64> {
        self.values
            .get(usize::from(letter.wrapping_sub(b'A')))
            .copied()
            .flatten()
    }

    fn group(&mut self, g: u32) -> Result<(), ErrorCode> {
        if self.groups & (1 << g) != 0 {
            return Err(ErrorCode::ModalGroupViolation);
        }
        self.groups |= 1 << g;
        Ok(())
    }

    fn add(&mut self, w: Word) -> Result<(), ErrorCode> {
        match w.letter {
            b'G' => {
                let (int, mantissa) = code_parts(w.value);
                let plain = |v: u8| {
                    if mantissa == 0 {
                        Ok(v)
                    } else {
                        Err(ErrorCode::CommandValueNotInteger)
                    }
                };
                match int {
                    0..=3 | 80 => {
                        self.group(1)?;
                        self.motion = Some(plain(int as u8)?);
                    }
                    38 => {
                        self.group(1)?;
                        self.motion = Some(match mantissa {
                            20 => 102,
                            30 => 103,
                            40 => 104,
                            50 => 105,
                            _ => return Err(ErrorCode::UnsupportedCommand),
                        });
                    }
                    4 | 53 => {
                        self.group(0)?;
                        plain(0)?;
                        self.non_modal = Some(if int == 4 {
                            NonModal::Dwell
                        } else {
                            NonModal::Machine
                        });
                    }
                    10 => {
                        self.group(0)?;
                        plain(0)?;
                        self.non_modal = Some(NonModal::SetCoord {
                            l20: self.value(b'L') == Some(20.0),
                        });
                    }
                    28 | 30 => {
                        self.group(0)?;
                        match mantissa {
                            0 => self.non_modal = Some(NonModal::GoHome),
                            10 => {}
                            _ => return Err(ErrorCode::UnsupportedCommand),
                        }
                    }
                    92 => {
                        self.group(0)?;
                        self.non_modal = Some(match mantissa {
                            0 => NonModal::SetOffset,
                            10 => NonModal::ClearOffset,
                            _ => return Err(ErrorCode::UnsupportedCommand),
                        });
                    }
                    17..=19 => {
                        self.group(2)?;
                        self.plane = Some(plain(int as u8)?);
                    }
                    90 | 91 => match mantissa {
                        0 => {
                            self.group(3)?;
                            self.distance = Some(int as u8);
                        }
                        10 if int == 91 => self.group(4)?,
                        _ => return Err(ErrorCode::UnsupportedCommand),
                    },
                    93 | 94 => {
                        self.group(5)?;
                        self.feed_mode = Some(plain(int as u8)?);
                    }
                    20 | 21 => {
                        self.group(6)?;
                        self.units = Some(plain(int as u8)?);
                    }
                    40 => {
                        self.group(7)?;
                        plain(0)?;
                    }
                    43 | 49 => {
                        self.group(8)?;
                        if (int == 43 && mantissa != 10) || (int == 49 && mantissa != 0) {
                            return Err(ErrorCode::UnsupportedCommand);
                        }
                        self.tool_length = Some(int as u8);
                    }
                    54..=59 => {
                        self.group(12)?;
                        if mantissa != 0 {
                            return Err(ErrorCode::UnsupportedCoordSys);
                        }
                        self.coord = Some((int - 54) as usize);
                    }
                    61 => {
                        self.group(13)?;
                        plain(0)?;
                    }
                    _ => return Err(ErrorCode::UnsupportedCommand),
                }
            }
            b'M' => {
                let (int, mantissa) = code_parts(w.value);
                if mantissa != 0 {
                    return Err(ErrorCode::CommandValueNotInteger);
                }
                match int {
                    0 | 1 | 2 | 30 => {
                        self.group(14)?;
                        self.stop = Some(int as u8);
                    }
                    3..=5 => {
                        self.group(15)?;
                        self.spindle = Some(int as u8);
                    }
                    8 | 9 => {
                        self.group(16)?;
                        self.coolant = Some(int as u8);
                    }
                    _ => return Err(ErrorCode::UnsupportedCommand),
                }
            }
            l @ (b'F' | b'I' | b'J' | b'K' | b'L' | b'N' | b'P' | b'R' | b'S' | b'T' | b'X'
            | b'Y' | b'Z') => {
                let slot = &mut self.values[usize::from(l - b'A')];
                if slot.is_some() {
                    return Err(ErrorCode::WordRepeated);
                }
                *slot = Some(w.value);
                if !matches!(l, b'N' | b'F' | b'S' | b'T') {
                    self.seen.push(l);
                }
                if l == b'L'
                    && let Some(NonModal::SetCoord { .. }) = self.non_modal
                {
                    self.non_modal = Some(NonModal::SetCoord {
                        l20: w.value == 20.0,
                    });
                }
            }
            _ => return Err(ErrorCode::UnsupportedCommand),
        }
        Ok(())
    }
}

/// How [`run`] paces the simulation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunOptions {
    /// Simulated seconds per wall-clock second (1: real time).
    pub speed: f64,
    /// How long one read waits for bytes.
    pub poll: Duration,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            speed: 1.0,
            poll: Duration::from_millis(1),
        }
    }
}

/// Runs the fake board on a serial device or pseudo-terminal until `stop`
/// is set; returns what it logged. The port's read timeout should be short
/// (a millisecond): the board polls between reads. A read error other than
/// a timeout (the other end gone for good) ends the run.
pub fn run<P: Read + Write>(
    port: &mut P,
    board: &mut FakeGrbl,
    options: RunOptions,
    stop: &Arc<AtomicBool>,
) -> std::io::Result<()> {
    let start = Instant::now();
    let mut buf = [0u8; 512];
    let mut hangups = 0u32;
    while !stop.load(Ordering::Relaxed) {
        let out = board.take_output();
        if !out.is_empty() {
            port.write_all(&out)?;
        }
        match port.read(&mut buf) {
            Ok(0) => std::thread::sleep(options.poll),
            Ok(n) => {
                hangups = 0;
                board.receive(&buf[..n]);
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                ) => {}
            // A pty master reads EIO while no one holds the slave open.
            Err(e) if e.raw_os_error() == Some(5) && hangups < 100_000 => {
                hangups += 1;
                std::thread::sleep(options.poll);
            }
            Err(e) => return Err(e),
        }
        board.poll(start.elapsed().as_secs_f64() * options.speed);
    }
    Ok(())
}

/// A fake board on its own thread, on the master side of a pseudo-terminal
/// pair, at `speed` times real time: open [`PtyBoard::path`] as its serial
/// port. For tests of everything that drives a grbl board.
pub struct PtyBoard {
    /// The slave side's device path.
    pub path: String,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<FakeGrbl>>,
}

impl PtyBoard {
    pub fn start(options: FakeOptions, speed: f64) -> std::io::Result<Self> {
        use serialport::SerialPort;
        let (mut master, slave) = serialport::TTYPort::pair().map_err(std::io::Error::other)?;
        master
            .set_timeout(Duration::from_millis(1))
            .map_err(std::io::Error::other)?;
        let path = slave
            .name()
            .ok_or_else(|| std::io::Error::other("the pty has no name"))?;
        let stop = Arc::new(AtomicBool::new(false));
        let running = stop.clone();
        let thread = std::thread::Builder::new()
            .name("fake-grbl".into())
            .spawn(move || {
                // Holding the slave open keeps the master readable between opens.
                let _slave = slave;
                let mut board = FakeGrbl::new(options);
                let _ = run(
                    &mut master,
                    &mut board,
                    RunOptions {
                        speed,
                        ..RunOptions::default()
                    },
                    &running,
                );
                board
            })?;
        Ok(Self {
            path,
            stop,
            thread: Some(thread),
        })
    }

    /// Stops the board and gives it back (its log, state and position);
    /// None if its thread panicked.
    pub fn finish(mut self) -> Option<FakeGrbl> {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.take()?.join().ok()
    }
}

impl Drop for PtyBoard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Sends `input`, runs the board for `seconds` of simulated time in 1 ms
    /// steps, returns its output.
    fn exchange(board: &mut FakeGrbl, input: &[u8], seconds: f64) -> String {
        board.receive(input);
        let steps = (seconds * 1000.0) as usize;
        let t0 = board.now_s;
        for k in 0..=steps {
            board.poll(t0 + k as f64 * 0.001);
        }
        String::from_utf8_lossy(&board.take_output()).into_owned()
    }

    fn fresh() -> FakeGrbl {
        let mut b = FakeGrbl::new(FakeOptions::default());
        b.take_output();
        b
    }

    #[test]
    fn starts_with_the_banner() {
        let mut b = FakeGrbl::new(FakeOptions::default());
        assert_eq!(
            String::from_utf8(b.take_output()).unwrap(),
            "\r\nGrbl 1.1h ['$' for help]\r\n"
        );
    }

    #[test]
    fn answers_each_line_once_and_crlf_twice_as_grbl_does() {
        let mut b = fresh();
        assert_eq!(
            exchange(&mut b, b"G21 G90\n\nG17\r\n", 0.01),
            "ok\r\nok\r\nok\r\nok\r\n"
        );
    }

    #[test]
    fn refuses_what_grbl_refuses() {
        let mut b = fresh();
        for (line, code) in [
            ("G5.2 X1 Y1 P1", 20),
            ("G06.2 P3 K0 X0 Y0 R1", 20),
            ("G64", 20),
            ("M7", 20),
            ("G1 X10", 22),
            ("G0 G1 X1", 21),
            ("G0 X1 X2", 25),
            ("G2 X1 Y1", 35),
            ("G1.5 X1", 23),
            ("X", 2),
            ("#1=2", 1),
            ("G0 X1 P2", 36),
            ("G4", 28),
            ("G59.1", 29),
            ("$Q", 2),
            ("$$x", 3),
            ("$H", 5),
        ] {
            let out = exchange(&mut b, format!("{line}\n").as_bytes(), 0.01);
            assert_eq!(out, format!("error:{code}\r\n"), "{line}");
        }
        let long = format!("G0 X{}\n", "1".repeat(90));
        assert_eq!(exchange(&mut b, long.as_bytes(), 0.01), "error:11\r\n");
    }

    #[test]
    fn moves_at_the_programmed_feed() {
        let mut b = fresh();
        // 10 mm at 300 mm/min takes two seconds.
        let out = exchange(&mut b, b"G1 X10 F300\n", 1.0);
        assert_eq!(out, "ok\r\n");
        assert_eq!(b.state(), MachineState::Run);
        assert!((b.position()[0] - 5.0).abs() < 0.05, "{:?}", b.position());
        exchange(&mut b, b"", 1.1);
        assert_eq!(b.state(), MachineState::Idle);
        assert_eq!(b.position(), [10.0, 0.0, 0.0]);
    }

    #[test]
    fn a_full_planner_stops_reading_and_a_flood_overflows_the_buffer() {
        let mut b = fresh();
        let mut out = String::new();
        // A sender that ignores character counting, one line per millisecond.
        for k in 1..=40 {
            out += &exchange(&mut b, format!("G1 X{k} F60\n").as_bytes(), 0.001);
        }
        // 15 blocks fill the planner and the 16th waits: 15 answers.
        assert_eq!(out.matches("ok").count(), 15);
        assert_eq!(b.log().peak_rx_bytes, 128);
        assert!(
            b.log().overflowed_bytes > 0,
            "25 waiting lines of 10 bytes cannot fit in 128"
        );
        assert_eq!(
            b.log().buffered_bytes + b.log().overflowed_bytes,
            b.log().received.len()
        );
    }

    #[test]
    fn status_reports_and_hold_resume() {
        let mut b = fresh();
        exchange(&mut b, b"G1 X100 F6000\n", 0.1);
        let out = exchange(&mut b, b"?", 0.001);
        assert!(out.starts_with("<Run|MPos:"), "{out}");
        assert!(out.contains("|WCO:0.000,0.000,0.000>"), "{out}");
        exchange(&mut b, b"!", 0.001);
        assert_eq!(b.state(), MachineState::Hold { complete: false });
        exchange(&mut b, b"", 20.0);
        assert_eq!(b.state(), MachineState::Hold { complete: true });
        let x = b.position()[0];
        exchange(&mut b, b"", 1.0);
        assert_eq!(b.position()[0], x, "no motion in hold");
        let out = exchange(&mut b, b"?", 0.001);
        assert!(out.starts_with("<Hold:0|"), "{out}");
        exchange(&mut b, b"~", 0.01);
        assert_eq!(b.state(), MachineState::Run);
    }

    #[test]
    fn reset_in_motion_raises_alarm_3_and_x_unlocks() {
        let mut b = fresh();
        exchange(&mut b, b"G1 X100 F600\n", 0.1);
        let out = exchange(&mut b, b"\x18", 0.001);
        assert_eq!(
            out,
            "ALARM:3\r\n\r\nGrbl 1.1h ['$' for help]\r\n[MSG:'$H'|'$X' to unlock]\r\n"
        );
        assert_eq!(exchange(&mut b, b"G0 X0\n", 0.001), "error:9\r\n");
        assert_eq!(
            exchange(&mut b, b"$X\n", 0.001),
            "[MSG:Caution: Unlocked]\r\nok\r\n"
        );
        let out = exchange(&mut b, b"\x18", 0.001);
        assert_eq!(
            out, "\r\nGrbl 1.1h ['$' for help]\r\n",
            "reset while idle raises no alarm"
        );
    }

    #[test]
    fn reset_at_rest_in_a_hold_raises_no_alarm() {
        // grbl clears STEP_CONTROL_EXECUTE_HOLD once the hold is complete:
        // mc_reset then sees no motion (protocol.c, motion_control.c).
        let mut b = fresh();
        exchange(&mut b, b"G1 X100 F600\n", 0.1);
        exchange(&mut b, b"!", 3.0);
        assert_eq!(b.state(), MachineState::Hold { complete: true });
        let x = b.position()[0];
        let out = exchange(&mut b, b"\x18", 0.001);
        assert_eq!(out, "\r\nGrbl 1.1h ['$' for help]\r\n");
        assert_eq!(b.state(), MachineState::Idle);
        assert!((b.position()[0] - x).abs() <= 0.004, "the position is kept");
    }

    #[test]
    fn starts_where_it_is_told_with_its_settings() {
        let mut b = FakeGrbl::new(FakeOptions {
            start_mm: [5.0, 5.0, 2.0],
            work_offset_mm: [1.0, 0.0, 0.0],
            settings: vec![(12, 0.01), (100, 80.0)],
            ..FakeOptions::default()
        });
        b.take_output();
        let out = exchange(&mut b, b"?", 0.001);
        assert!(
            out.starts_with("<Idle|MPos:5.000,5.000,2.000|FS:0,0|WCO:1.000,0.000,0.000>"),
            "{out}"
        );
        let out = exchange(&mut b, b"$$\n", 0.001);
        assert!(out.contains("$12=0.010\r\n"), "{out}");
        assert!(out.contains("$100=80.000\r\n"), "{out}");
        // A move in work coordinates from where the board stands.
        exchange(&mut b, b"G1 Y0 F6000\n", 1.0);
        assert_eq!(b.position(), [5.0, 0.0, 2.0]);
        assert_eq!(b.log().path, [[5.0, 5.0, 2.0], [5.0, 0.0, 2.0]]);
        let bad = FakeOptions {
            settings: vec![(100, 0.0)],
            ..FakeOptions::default()
        };
        assert_eq!(
            bad.check_settings(),
            Err((100, ErrorCode::InvalidStatement))
        );
    }

    #[test]
    fn targets_are_rounded_to_whole_steps() {
        // 250 steps/mm: 0.0013 mm is 0.325 step, no block at all; 0.003 mm
        // is one step, 0.004 mm.
        let mut b = fresh();
        assert_eq!(exchange(&mut b, b"G1 X0.0013 F600\n", 0.1), "ok\r\n");
        assert_eq!(b.state(), MachineState::Idle);
        assert_eq!(b.log().path.len(), 1);
        exchange(&mut b, b"X0.003\n", 0.1);
        assert!((b.position()[0] - 0.004).abs() < 1e-9, "{:?}", b.position());
        let out = exchange(&mut b, b"?", 0.001);
        assert!(out.starts_with("<Idle|MPos:0.004,0.000,0.000|"), "{out}");
    }

    #[test]
    fn arcs_are_cut_into_chords_as_mc_arc_cuts_them() {
        // A half circle of radius 5 at $12 = 0.01: mc_arc's segment count is
        // floor(0.5 * pi * 5 / sqrt(0.01 * (10 - 0.01))) = floor(24.85) = 24,
        // so each chord spans pi/24 and bulges 5 (1 - cos(pi/48)) = 10.7 um
        // from the circle: more than $12, the cost of rounding down.
        let mut b = FakeGrbl::new(FakeOptions {
            settings: vec![(12, 0.01), (100, 10_000.0), (101, 10_000.0)],
            ..FakeOptions::default()
        });
        b.take_output();
        let out = exchange(&mut b, b"G2 X10 Y0 I5 J0 F3000\n", 1.0);
        assert_eq!(out, "ok\r\n");
        exchange(&mut b, b"", 1.0);
        let path = &b.log().path;
        assert_eq!(path.len(), 25, "the start and 24 chords");
        // The small-angle rotation (cos 1 - t^2/2, sin t - t^3/6) shrinks
        // the radius by t^4/24 a segment until the exact correction every
        // 12: up to 12 t^4 / 24 r = 0.73 um here, inwards.
        let theta = std::f64::consts::PI / 24.0;
        let shrink = |k: usize| 5.0 * k as f64 * theta.powi(4) / 24.0;
        let mut worst: f64 = 0.0;
        for (i, w) in path.windows(2).enumerate() {
            let r = (w[0][0] - 5.0).hypot(w[0][1]);
            let k = i % 13;
            assert!(
                (5.0 - shrink(k) - r).abs() < 1e-4,
                "point {i} at radius {r}, expected {}",
                5.0 - shrink(k)
            );
            let mid = [(w[0][0] + w[1][0]) / 2.0, (w[0][1] + w[1][1]) / 2.0];
            worst = worst.max(5.0 - (mid[0] - 5.0).hypot(mid[1]));
        }
        let sagitta = 5.0 * (1.0 - (theta / 2.0).cos());
        assert!(
            worst > sagitta && worst < sagitta + shrink(12) + 1e-4,
            "{worst} vs {sagitta}"
        );
        assert!(worst > 0.01);
        assert_eq!(path[24], [10.0, 0.0, 0.0]);
    }

    #[test]
    fn grbls_float_reader_is_single_precision() {
        assert_eq!(read_float_f32(b"1.5"), Some((1.5, 3)));
        assert_eq!(read_float_f32(b"-.25X"), Some((-0.25, 4)));
        // 0.1 mm steps of 0.01 then 0.1: not the nearest float to 12.3456.
        let (v, n) = read_float_f32(b"12.3456").unwrap();
        assert_eq!(n, 7);
        assert!((f64::from(v) - 12.3456).abs() < 2e-6);
        // More than 8 digits: the rest is dropped.
        let (v, _) = read_float_f32(b"123456789").unwrap();
        assert_eq!(v, 123_456_780.0);
        assert_eq!(read_float_f32(b"."), None);
    }

    #[test]
    fn soft_limits_raise_alarm_2_and_wait_for_reset() {
        let mut b = FakeGrbl::new(FakeOptions {
            soft_limits_mm: Some([[-10.0, 10.0]; 3]),
            ..FakeOptions::default()
        });
        b.take_output();
        let out = exchange(&mut b, b"G0 X20\nG0 X1\n", 0.01);
        assert_eq!(out, "ALARM:2\r\n[MSG:Reset to continue]\r\n");
        assert_eq!(
            exchange(&mut b, b"?", 0.01),
            "",
            "no status in a critical alarm"
        );
        let out = exchange(&mut b, b"\x18", 0.01);
        assert_eq!(
            out,
            "\r\nGrbl 1.1h ['$' for help]\r\n[MSG:'$H'|'$X' to unlock]\r\n"
        );
    }

    fn probing_board(z: f64, start_z: f64) -> FakeGrbl {
        let mut b = FakeGrbl::new(FakeOptions {
            probe: Some(kerf_config::ProbeSurface {
                plane_z_mm: Some(z),
                box_mm: None,
            }),
            start_mm: [0.0, 0.0, start_z],
            ..FakeOptions::default()
        });
        b.take_output();
        b
    }

    #[test]
    fn a_probe_stops_at_contact_and_reports_where_it_tripped() {
        let mut b = probing_board(-3.0, 0.0);
        // 2 mm/s: contact after 1.5 s.
        let out = exchange(&mut b, b"G38.2 Z-10 F120\n", 1.0);
        assert_eq!(out, "", "answered once the probe is over");
        assert_eq!(b.state(), MachineState::Run);
        let out = exchange(&mut b, b"", 1.0);
        assert_eq!(out, "[PRB:0.000,0.000,-3.000:1]\r\nok\r\n");
        assert_eq!(b.state(), MachineState::Idle);
        // It came to rest past the contact (decelerating at $120 = 10
        // mm/s^2 from 2 mm/s: 0.2 mm), far from the programmed end.
        let z = b.position()[2];
        assert!((-3.25..-3.1).contains(&z), "{z}");
        let out = exchange(&mut b, b"$#\n", 0.01);
        assert!(out.contains("[PRB:0.000,0.000,-3.000:1]"), "{out}");
        // The parser goes on from where the machine stopped.
        let out = exchange(&mut b, b"G91 G0 Z1\n", 1.0);
        assert_eq!(out, "ok\r\n");
        assert!((b.position()[2] - (z + 1.0)).abs() < 0.01);
    }

    #[test]
    fn a_probe_without_contact_alarms_only_for_g38_2_and_g38_4() {
        let mut b = probing_board(-3.0, 0.0);
        let out = exchange(&mut b, b"G38.2 Z-2 F600\n", 1.0);
        assert_eq!(
            out, "ALARM:5\r\n[PRB:0.000,0.000,0.000:0]\r\nok\r\n",
            "grbl reports the last probe's position, unchanged"
        );
        assert_eq!(b.state(), MachineState::Alarm);
        assert_eq!(exchange(&mut b, b"G0 Z0\n", 0.1), "error:9\r\n");
        exchange(&mut b, b"$X\n", 0.01);
        let out = exchange(&mut b, b"G38.3 Z-2.5 F600\n", 1.0);
        assert_eq!(out, "[PRB:0.000,0.000,-2.500:0]\r\nok\r\n");
        assert_eq!(b.state(), MachineState::Idle);
    }

    #[test]
    fn probing_away_and_the_initial_state() {
        // In the material: G38.2 cannot start, G38.4 leaves it.
        let mut b = probing_board(-3.0, -5.0);
        let out = exchange(&mut b, b"G38.2 Z-6 F600\n", 0.5);
        assert_eq!(out, "ALARM:4\r\nok\r\n");
        assert_eq!(b.position()[2], -5.0, "nothing moved");
        exchange(&mut b, b"$X\n", 0.01);
        let out = exchange(&mut b, b"G38.4 Z0 F120\n", 2.0);
        assert_eq!(out, "[PRB:0.000,0.000,-3.000:1]\r\nok\r\n");
        let out = exchange(&mut b, b"G38.5 Z1 F600\n", 1.0);
        assert_eq!(out, "ALARM:4\r\nok\r\n", "already out of contact");
    }

    #[test]
    fn probe_words_are_checked_as_grbl_checks_them() {
        let mut b = probing_board(-3.0, 0.0);
        assert_eq!(exchange(&mut b, b"G38.2 F100\n", 0.01), "error:26\r\n");
        assert_eq!(exchange(&mut b, b"G38.2 Z-1\n", 0.01), "error:22\r\n");
        assert_eq!(exchange(&mut b, b"G38.2 Z0 F100\n", 0.01), "error:33\r\n");
        assert_eq!(exchange(&mut b, b"G38.6 Z-1 F100\n", 0.01), "error:20\r\n");
        let out = exchange(&mut b, b"G38.2 Z-4 F6000\n$G\n", 0.5);
        assert!(out.contains("[GC:G38.2 "), "{out}");
    }

    #[test]
    fn dwell_answers_after_the_motion_and_the_dwell() {
        let mut b = fresh();
        let out = exchange(&mut b, b"G1 X1 F60\nG4 P0.5\n", 0.9);
        assert_eq!(out, "ok\r\n", "the dwell waits for the 1 s move");
        let out = exchange(&mut b, b"", 0.7);
        assert_eq!(out, "ok\r\n");
    }

    #[test]
    fn arcs_are_split_like_mc_arc_and_check_their_radius() {
        let mut b = fresh();
        // 55 segments: the answer waits until the last is in the planner.
        let out = exchange(&mut b, b"G2 X10 Y0 I5 J0 F6000\n", 0.01);
        assert_eq!(out, "");
        let out = exchange(&mut b, b"", 2.0);
        assert_eq!(out, "ok\r\n");
        let out = exchange(&mut b, b"G2 X0 Y1 I-5 J0\n", 0.01);
        assert_eq!(
            out, "error:33\r\n",
            "the end point is 0.1 mm off the circle"
        );
        let out = exchange(&mut b, b"G2 X0 Y0.02 I-5 J0\n", 3.0);
        assert_eq!(out, "ok\r\n", "within grbl's 0.005 mm the arc is taken");
    }

    #[test]
    fn system_commands_answer_like_grbl() {
        let mut b = fresh();
        let out = exchange(&mut b, b"$G\n", 0.001);
        assert_eq!(out, "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]\r\nok\r\n");
        let out = exchange(&mut b, b"$$\n", 0.001);
        assert!(out.starts_with("$0=10\r\n") && out.ends_with("$132=200.000\r\nok\r\n"));
        let out = exchange(&mut b, b"$C\n", 0.001);
        assert_eq!(out, "[MSG:Enabled]\r\nok\r\n");
        assert_eq!(exchange(&mut b, b"G1 X10 F100\n", 0.01), "ok\r\n");
        let out = exchange(&mut b, b"$C\n", 0.01);
        assert_eq!(
            out,
            "[MSG:Disabled]\r\nok\r\n\r\nGrbl 1.1h ['$' for help]\r\n"
        );
        assert_eq!(exchange(&mut b, b"$J=G91 X1 F600\n", 0.01), "ok\r\n");
        assert_eq!(b.state(), MachineState::Jog);
        exchange(&mut b, &[0x85], 1.0);
        assert_eq!(b.state(), MachineState::Idle);
        assert_eq!(exchange(&mut b, b"$J=G1 X1 F600\n", 0.01), "error:16\r\n");
    }
}
