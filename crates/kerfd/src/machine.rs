//! The one machine kerfd owns, and what grbl's protocol does to it.
//!
//! [`Machine`] holds everything that outlives a connection: the running
//! configuration and `$` settings, the modal interpreter (position, units,
//! offsets, an open NURBS), the job on the machine (its [`Feed`] and the
//! thread that runs `kerf_rt::run_job`), the mode (check, sleep), the alarm,
//! the overrides, and the outboxes of the connected clients. Connections hand
//! it lines ([`Machine::line`], [`Machine::resume`]) and realtime commands
//! ([`Machine::realtime`]); the server's supervisor calls [`Machine::tick`]
//! every few milliseconds to end jobs, reap them and raise their alarms.
//!
//! Everything is behind one `std::sync::Mutex`, held for microseconds and
//! never across an await or a wait: a line that cannot go on (the planner
//! queue is full, a dwell waits for the machine to stop, homing runs) comes
//! back as [`Step::Wait`] and the connection asks again later.
//!
//! A job lives from the first motion of a stream to the moment the stream
//! stops feeding it and the machine is at rest at its end; then it is
//! finished, the status reads Idle, and the next motion starts a new job from
//! where the machine stands.

use kerf_interp::sim_world::{Inputs, WorldInterpreter};
use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use kerf_config::{Config, DaemonBackend};
use kerf_gcode::{
    Block, Interpreter, Linear, Move, MoveKind, PathControl, Position, Program, Spindle,
};
use kerf_grbl::command::{Restore, SystemCommand};
use kerf_grbl::response::{self, BANNER, BuildInfo, HELP, Message, OK, Parameters, ParserState};
use kerf_grbl::status::{Accessories, ReportOptions, Snapshot};
use kerf_grbl::words::Jog;
use kerf_grbl::{
    AlarmCode, ErrorCode, LineKind, MachineState, Overrides, Realtime, Settings, StatusReporter,
    classify,
};
use kerf_rt::sim::{Sim, TRAVEL_SLACK_MM};
use kerf_rt::{
    Backend, BackendError, Control, LoopConfig, MAX_AXES, Outcome, Report, Setup, State, run_job,
};
use tokio::sync::{Notify, mpsc};
use tracing::{error, info, warn};

use crate::codes::grbl_error;
use crate::grbl;
use crate::motion::{self, Feed};

/// Identifies a connection (TCP client or the pseudo-terminal).
pub type ConnId = u64;

/// The receive buffer kerfd announces (`$I`'s `[OPT:]`, `Bf:`), bytes. It
/// holds at least this much without loss; see [`crate::connection`].
pub const RX_BUFFER_BYTES: usize = 1024;

/// Outgoing text of one connection, written by its writer task.
#[derive(Clone)]
pub struct Outbox {
    pub tx: mpsc::UnboundedSender<String>,
    /// Bytes queued and not yet written: a client that stops reading is
    /// dropped instead of growing this without end.
    pub queued: Arc<AtomicUsize>,
    /// Told when the connection must close (it stopped reading).
    pub close: Arc<Notify>,
}

/// A stream that has not fed the machine for this long has paused: the job
/// runs to rest at the end of what was sent (a shorter gap between lines
/// would cost a needless stop).
pub const STREAM_PAUSE: Duration = Duration::from_millis(20);

/// Most bytes queued for a client before kerfd gives it up.
const OUTBOX_LIMIT_BYTES: usize = 4 << 20;

impl Outbox {
    fn send(&self, text: &str) {
        if self.queued.load(Ordering::Relaxed) > OUTBOX_LIMIT_BYTES {
            self.close.notify_one();
            return;
        }
        self.queued.fetch_add(text.len(), Ordering::Relaxed);
        let _ = self.tx.send(text.to_string());
    }
}

/// How kerfd runs its machine.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    pub config: Config,
    /// The config's file: the state file and tool table are beside it, and
    /// relative `[gcode] subroutine_path` entries are relative to its
    /// directory (None: the built-in machine, which keeps no state, and the
    /// current directory).
    pub config_path: Option<std::path::PathBuf>,
    /// The simulated machine runs this many times faster than real time
    /// (tests and benchmarks; 1 for a machine).
    pub time_scale: f64,
}

impl Options {
    pub fn new(config: Config) -> Self {
        Self {
            config,
            config_path: None,
            time_scale: 1.0,
        }
    }
}

/// The answer to a line, or what it waits for.
pub enum Step {
    /// Answered (the answer is in the connection's outbox).
    Done,
    /// Not answered yet: call [`Machine::resume`] with it later.
    Wait(Work),
    /// Not looked at: give the same line again later (the machine is busy
    /// homing, paused by M0, or an alarm's job is still stopping).
    Retry,
}

/// What a line still has to do before it is answered.
pub struct Work {
    actions: VecDeque<Action>,
    /// Appended to the answer (`ok`) when the actions are done.
    answer: String,
    /// Where the interpreter stands once the moves queued so far have run:
    /// the line's start before any is queued. A line dropped with its
    /// connection puts the interpreter back there (it never runs ahead of
    /// the queue). None for lines that move nothing.
    queued_to: Option<Position>,
}

impl Work {
    /// True while the work pushes moves into the queue (the stream is
    /// feeding the machine), false while it waits for the machine to stop.
    pub fn is_feeding(&self) -> bool {
        matches!(
            self.actions.front(),
            Some(Action::Push(_, _) | Action::Probe(_) | Action::BoardProbe(_))
        )
    }
}

enum Action {
    /// Queue a move on a job of this kind.
    Push(Move, JobKind),
    /// Queue a probe move on a grbl board's job (its outcome is read when
    /// the job ends).
    Probe(Move),
    /// A probe move on a kerf-link board: a job of its own, the board's
    /// probe armed (`board_probe`; its outcome is read when the job ends).
    BoardProbe(Move),
    /// M66 on a kerf-link board: once the machine has stopped, its inputs
    /// read until the condition or the timeout.
    WaitInput(Box<crate::board_probe::InputWait>),
    /// G4: once the machine has stopped, this many seconds.
    Dwell(f64),
    DwellUntil(Instant),
    /// M0: once stopped, pause reading until cycle start.
    Pause,
    /// M6: once stopped, ask for the tool (`[MSG:...]`) and pause until
    /// cycle start, as M0.
    ToolChange(u32),
    /// M2/M30: once stopped, the program's modal state ends.
    End,
    /// Wait for the job to end (homing).
    AwaitJobEnd,
    /// Never done: a critical alarm or sleep holds the line until a reset.
    Forever,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum JobKind {
    Program,
    Jog,
    Home,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Abort {
    /// Soft reset in motion: ALARM:3.
    Reset,
    /// Jog cancel: no alarm.
    JogCancel,
    /// A target outside the travel: ALARM:2.
    SoftLimit,
    /// kerfd is stopping.
    Shutdown,
    /// A grbl board's probe move took longer than it can.
    ProbeTimeout,
}

struct Job {
    feed: Box<dyn Feed>,
    thread: JoinHandle<Result<Report, BackendError>>,
    kind: JobKind,
    /// `finish` was called: the job ends once at rest; nothing more is pushed.
    finishing: bool,
    /// `flush` was called since the last push.
    flushed: bool,
    aborting: Option<Abort>,
    /// A kerf-link board's probe job: its outcome.
    board_probe: Option<crate::board_probe::BoardProbe>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Normal,
    Check,
    Sleep,
}

struct Inner {
    /// The running configuration (`$N=` writes applied).
    config: Config,
    /// The configuration kerfd started with (`$RST=$`).
    base: Config,
    settings: Settings,
    /// The language layer over the interpreter: parameters, subroutines,
    /// structures being streamed (their body runs when its end arrives).
    program: Program<WorldInterpreter>,
    /// `[gcode] subroutine_path`.
    subs: kerf_files::SubroutineDirs,
    /// Lines of G-code since the program began (the language layer's line
    /// numbers; `Ln:` is still the N number).
    program_line: u32,
    mode: Mode,
    /// The daemon's alarm (soft limit, reset in motion, sleep); the loop's
    /// own alarm is in `Control`.
    alarm: Option<AlarmCode>,
    /// After a soft-limit alarm only a reset is heard (grbl's critical event).
    critical: bool,
    job: Option<Job>,
    /// Moves per job queue, for `Bf:` while idle.
    capacity: usize,
    /// The connection that streams (one at a time).
    streamer: Option<ConnId>,
    /// The streamer is pushing moves (a job must not be finished).
    feeding: bool,
    /// The streamer has lines it has not answered.
    busy: bool,
    /// When the stream last fed the machine: a pause of [`STREAM_PAUSE`]
    /// lets the job run to rest at the end of what was sent.
    fed_at: Instant,
    /// Soft resets so far: lines received before the latest are dropped.
    epoch: u64,
    overrides: Overrides,
    /// A hold asked for before the job's loop was running; applied by `tick`.
    hold_requested: bool,
    /// M0 paused the program until cycle start.
    paused: bool,
    /// The safety door was opened (0x84) until cycle start.
    door: bool,
    clients: BTreeMap<ConnId, Outbox>,
    /// The state file and tool table, written when a line changes them.
    files: kerf_files::MachineFiles,
    build_user: String,
    startup_lines: [String; 2],
    /// kerfd is shutting down: no line is taken in any more.
    stopping: bool,
    /// How the last job ended, and its counters (logs, tests).
    last_job: Option<(String, kerf_rt::Counters)>,
    /// The axis `$H` asked for (a grbl board homes itself).
    home_axis: Option<char>,
    /// A grbl board's probe move in its job: its outcome is read when the
    /// job ends (the line after it is interpreted only then).
    probe: Option<ProbeWait>,
    /// The probe the next job on a kerf-link board arms.
    board_probe_next: Option<crate::board_probe::BoardProbe>,
}

/// A probe move on a grbl board, until its job ends.
#[derive(Debug, Clone, Copy)]
struct ProbeWait {
    line: u32,
    code: &'static str,
    /// The board's `[PRB:]` count before the move.
    reports_before: u64,
    /// The move's own time at its feed, s.
    move_s: f64,
    /// Time spent moving, scaled by the feed override (held time does not
    /// count), s.
    progress_s: f64,
    last: Instant,
}

impl ProbeWait {
    /// Longest wait for a probe move beyond its own time (grbl's
    /// acceleration at both ends, the report).
    const MARGIN_S: f64 = 5.0;
}

/// The machine. See the module documentation.
pub struct Machine {
    inner: Mutex<Inner>,
    control: Control,
    time_scale: f64,
    /// `daemon.backend = "grbl"`: the board kerfd drives ([`crate::grbl`]).
    grbl: Option<grbl::Board>,
}

/// An interpreter at `pos_mm` with the machine state `machine` (offsets,
/// tools). The travel is kerfd's own check (grbl's soft limit: ALARM:2).
fn interpreter_at(
    config: &Config,
    pos_mm: &[f64; MAX_AXES],
    machine: &kerf_gcode::MachineState,
) -> Interpreter {
    let mut position = Position::default();
    for (k, &i) in config.axis_indices().iter().enumerate() {
        if let (Some(p), Some(v)) = (position.0.get_mut(i), pos_mm.get(k)) {
            *p = *v;
        }
    }
    Interpreter::new(kerf_gcode::Config {
        initial_position: position,
        machine: machine.clone(),
        ..kerf_gcode::Config::default()
    })
}

/// The language layer for streamed lines: interactive (a statement runs
/// when its end arrives, a failed one is undone), parameters kept.
fn new_program(
    config: &Config,
    pos_mm: &[f64; MAX_AXES],
    machine: &kerf_gcode::MachineState,
) -> Program<WorldInterpreter> {
    let options = kerf_gcode::Options {
        max_blocks: config.gcode.max_blocks,
        interactive: true,
        ..kerf_gcode::Options::default()
    };
    Program::new(
        world(config, interpreter_at(config, pos_mm, machine)),
        kerf_gcode::Parameters::new(),
        options,
    )
}

/// The interpreter with what answers its probe moves and input waits: the
/// simulated machine's `[probe]` surface; a board reports no inputs yet.
fn world(config: &Config, interp: Interpreter) -> WorldInterpreter {
    let inputs = match config.daemon.backend {
        DaemonBackend::Sim => Inputs::Sim(config.probe),
        DaemonBackend::Grbl => Inputs::External,
        DaemonBackend::Board => Inputs::Board { waits: true },
    };
    WorldInterpreter::new(interp, inputs)
}

fn position_of(config: &Config, pos_mm: &[f64; MAX_AXES]) -> Position {
    let mut position = Position::default();
    for (k, &i) in config.axis_indices().iter().enumerate() {
        if let (Some(p), Some(v)) = (position.0.get_mut(i), pos_mm.get(k)) {
            *p = *v;
        }
    }
    position
}

impl Inner {
    fn send(&self, conn: ConnId, text: &str) {
        if text.is_empty() {
            return;
        }
        if let Some(o) = self.clients.get(&conn) {
            o.send(text);
        }
    }

    fn broadcast(&self, text: &str) {
        for o in self.clients.values() {
            o.send(text);
        }
    }

    fn message(&self, conn: ConnId, text: &str) {
        if let Some(m) = response::custom_message(&message_text(text)) {
            self.send(conn, &m);
        }
    }

    fn broadcast_message(&self, text: &str) {
        if let Some(m) = response::custom_message(&message_text(text)) {
            self.broadcast(&m);
        }
    }
}

/// kerf's text as a `[MSG:]` a sender cannot mistake for a response: the
/// words senders scan for (`error`, `ok`, `ALARM`, `Grbl`) said otherwise.
fn message_text(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        out.push_str(match word.as_str() {
            "error" => "fault",
            "errors" => "faults",
            "ok" => "OK",
            "ALARM" => "alarm",
            "Grbl" => "grbl",
            w => w,
        });
        word.clear();
    };
    for c in text.chars() {
        if c.is_alphanumeric() {
            word.push(c);
        } else {
            flush(&mut word, &mut out);
            out.push(c);
        }
    }
    flush(&mut word, &mut out);
    out
}

impl Machine {
    /// A machine at rest at the origin (or the nearest point of the travel).
    pub fn new(options: Options) -> Result<Self, crate::Error> {
        let config = options.config;
        if !(options.time_scale.is_finite() && options.time_scale > 0.0) {
            return Err(crate::Error::Config(format!(
                "time scale {} must be a positive number",
                options.time_scale
            )));
        }
        match config.daemon.backend {
            DaemonBackend::Sim => {}
            DaemonBackend::Board if config.board.port.is_some() => {}
            DaemonBackend::Board => {
                return Err(crate::Error::Config(
                    "daemon.backend = \"board\" needs [board] port = \"DEVICE\"".into(),
                ));
            }
            DaemonBackend::Grbl if config.grbl.port.is_some() => {}
            DaemonBackend::Grbl => {
                return Err(crate::Error::Config(
                    "daemon.backend = \"grbl\" needs [grbl] port = \"DEVICE\"".into(),
                ));
            }
        }
        let control = Control::new();
        let grbl = match config.daemon.backend {
            DaemonBackend::Grbl => {
                let board =
                    grbl::Board::start(&config, control.clone()).map_err(crate::Error::Config)?;
                // Start from where the board stands (a board that resets when
                // its port opens takes a second or two to say so).
                if !board.wait_connected(Duration::from_secs(8)) {
                    warn!(
                        port = board.port(),
                        "the grbl board is not there yet; kerfd keeps trying every second"
                    );
                }
                Some(board)
            }
            _ => None,
        };
        let start = control.status().pos_mm;
        let files = kerf_files::MachineFiles::load(options.config_path.as_deref())
            .map_err(|e| crate::Error::Config(e.to_string()))?;
        let inner = Inner {
            settings: Settings::from_config(&config),
            program: new_program(&config, &start, files.machine()),
            files,
            subs: kerf_files::SubroutineDirs::new(&config, options.config_path.as_deref()),
            program_line: 0,
            capacity: motion::capacity(&config),
            base: config.clone(),
            config,
            mode: Mode::Normal,
            alarm: None,
            critical: false,
            job: None,
            streamer: None,
            feeding: false,
            busy: false,
            fed_at: Instant::now(),
            epoch: 0,
            overrides: Overrides::default(),
            hold_requested: false,
            paused: false,
            door: false,
            clients: BTreeMap::new(),
            build_user: String::new(),
            startup_lines: [String::new(), String::new()],
            stopping: false,
            last_job: None,
            home_axis: None,
            probe: None,
            board_probe_next: None,
        };
        Ok(Self {
            inner: Mutex::new(inner),
            control,
            time_scale: options.time_scale,
            grbl,
        })
    }

    fn lock(&self) -> MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The machine's controls and status (hold, resume, position, counters).
    pub fn control(&self) -> &Control {
        &self.control
    }

    /// The `[daemon]` table of the running configuration.
    pub fn daemon_config(&self) -> kerf_config::Daemon {
        self.lock().config.daemon.clone()
    }

    /// Writes to one client (status reports).
    pub fn send_to(&self, conn: ConnId, text: &str) {
        self.lock().send(conn, text);
    }

    /// Soft resets so far.
    pub fn epoch(&self) -> u64 {
        self.lock().epoch
    }

    /// A new connection: its outbox, then the banner, as a board that resets
    /// when its port opens.
    pub fn connect(&self, conn: ConnId, outbox: Outbox) {
        let mut g = self.lock();
        outbox.send(BANNER);
        if self.in_alarm(&g) {
            outbox.send(&Message::AlarmLock.line());
        }
        g.clients.insert(conn, outbox);
    }

    /// A connection closed normally (its received lines were answered).
    pub fn disconnect(&self, conn: ConnId) {
        let mut g = self.lock();
        g.clients.remove(&conn);
        if g.streamer == Some(conn) {
            g.streamer = None;
            g.feeding = false;
            g.busy = false;
        }
    }

    /// The streaming client vanished (read timeout, keepalive, a reset
    /// connection): feed hold, position kept; the next client resumes or resets.
    pub fn client_lost(&self, conn: ConnId, why: &str) {
        let mut g = self.lock();
        g.clients.remove(&conn);
        if g.streamer == Some(conn) {
            g.streamer = None;
            g.feeding = false;
            g.busy = false;
            if let Some(job) = &g.job
                && job.aborting.is_none()
            {
                if job.kind == JobKind::Jog {
                    self.cancel_jog(&mut g);
                } else {
                    g.hold_requested = true;
                    self.control.hold();
                }
                warn!(conn, "streaming client lost ({why}): feed hold");
                g.broadcast_message(&format!(
                    "the streaming client was lost ({why}): feed hold, cycle start resumes"
                ));
            }
        }
    }

    /// A line that waited is dropped with its connection: whatever it had
    /// not queued never runs, and the interpreter goes back to where the
    /// queue ends (its modal changes stay: they were the line's first
    /// effect, as in grbl).
    pub fn abandon(&self, conn: ConnId, work: Work) {
        let mut g = self.lock();
        let unqueued = work.actions.iter().any(|a| {
            matches!(
                a,
                Action::Push(..) | Action::Probe(_) | Action::BoardProbe(_)
            )
        });
        if unqueued && let Some(p) = work.queued_to {
            warn!(
                conn,
                "a line waiting for the queue was dropped with its connection"
            );
            g.program.machine_mut().interp.set_position(p);
            g.program.machine_mut().probe_forgotten(p);
        }
        // An M66 that never read: the next line is not held up by it.
        if work
            .actions
            .iter()
            .any(|a| matches!(a, Action::WaitInput(_)))
        {
            g.program.machine_mut().assume_pending();
        }
    }

    /// How the last job ended and its loop's counters.
    pub fn last_job(&self) -> Option<(String, kerf_rt::Counters)> {
        self.lock().last_job.clone()
    }

    /// The connection that streams, if any.
    pub fn streamer(&self) -> Option<ConnId> {
        self.lock().streamer
    }

    /// True while `conn` streams and the machine runs its motion.
    pub fn is_streaming(&self, conn: ConnId) -> bool {
        let g = self.lock();
        g.streamer == Some(conn) && g.job.is_some()
    }

    /// What the connection is doing, for the job's end: `feeding` while it
    /// pushes moves, `busy` while it has lines not answered.
    pub fn activity(&self, conn: ConnId, feeding: bool, busy: bool) {
        let mut g = self.lock();
        if g.streamer == Some(conn) {
            g.feeding = feeding;
            g.busy = busy;
            if feeding {
                g.fed_at = Instant::now();
            }
        }
    }

    fn in_alarm(&self, g: &Inner) -> bool {
        g.alarm.is_some() || g.critical || self.control.alarm().is_some()
    }

    fn state(&self, g: &Inner) -> MachineState {
        if g.mode == Mode::Sleep {
            return MachineState::Sleep;
        }
        if self.in_alarm(g) {
            return MachineState::Alarm;
        }
        if let Some(job) = &g.job {
            if job.aborting == Some(Abort::JogCancel) {
                return MachineState::Jog;
            }
            let st = self.control.status().state;
            return match job.kind {
                JobKind::Home => MachineState::Home,
                JobKind::Jog => MachineState::Jog,
                JobKind::Program if g.door => {
                    MachineState::Door(if st == (State::Hold { at_rest: true }) {
                        0
                    } else {
                        2
                    })
                }
                JobKind::Program => match st {
                    State::Hold { at_rest } => MachineState::Hold { complete: at_rest },
                    State::Alarm => MachineState::Alarm,
                    State::Idle | State::Run => MachineState::Run,
                },
            };
        }
        if g.mode == Mode::Check {
            MachineState::Check
        } else if g.paused {
            MachineState::Hold { complete: true }
        } else if g.door {
            MachineState::Door(0)
        } else {
            MachineState::Idle
        }
    }

    /// The state a status report would show now.
    pub fn machine_state(&self) -> MachineState {
        let g = self.lock();
        self.state(&g)
    }

    /// A status report for `conn` (its receive buffer has `rx_free` bytes).
    pub fn status_report(&self, reporter: &mut StatusReporter, rx_free: usize) -> String {
        let g = self.lock();
        let st = self.control.status();
        let offsets = g.program.machine().interp.machine().offsets();
        let wco = [offsets.0[0], offsets.0[1], offsets.0[2]];
        let blocks_free = match &g.job {
            Some(j) => j.feed.capacity().saturating_sub(j.feed.queued()),
            None => g.capacity,
        };
        let rpm = st.spindle_rpm;
        let snap = Snapshot {
            state: self.state(&g),
            mpos_mm: [st.pos_mm[0], st.pos_mm[1], st.pos_mm[2]],
            wco_mm: wco,
            planner_blocks_free: blocks_free,
            rx_bytes_free: rx_free,
            line_number: (g.job.is_some() && st.line > 0).then_some(st.line),
            feed_mm_min: st.feed_mm_s * 60.0,
            spindle_rpm: rpm.abs(),
            overrides: g.overrides,
            accessories: Accessories {
                spindle_cw: (rpm != 0.0).then_some(rpm > 0.0),
                flood: st.flood,
                mist: st.mist,
            },
            pins: Default::default(),
        };
        let options =
            ReportOptions::from_mask(g.settings.report_mask(), g.settings.report_inches());
        reporter.report(&snap, options)
    }

    /// A realtime command other than the status report (the connection
    /// answers `?` with [`Machine::status_report`]).
    pub fn realtime(&self, rt: Realtime) {
        let mut g = self.lock();
        match rt {
            Realtime::SoftReset => self.soft_reset(&mut g),
            Realtime::FeedHold => match g.job.as_ref().map(|j| j.kind) {
                Some(JobKind::Jog) => self.cancel_jog(&mut g),
                Some(_) => {
                    g.hold_requested = true;
                    self.control.hold();
                }
                None => {}
            },
            Realtime::SafetyDoor => {
                g.door = true;
                match g.job.as_ref().map(|j| j.kind) {
                    Some(JobKind::Jog) => self.cancel_jog(&mut g),
                    Some(_) => {
                        g.hold_requested = true;
                        self.control.hold();
                    }
                    None => {}
                }
            }
            Realtime::CycleStart => {
                g.paused = false;
                g.door = false;
                g.hold_requested = false;
                self.control.resume();
            }
            Realtime::JogCancel if g.job.as_ref().is_some_and(|j| j.kind == JobKind::Jog) => {
                self.cancel_jog(&mut g);
            }
            other if other.is_override() && g.overrides.apply(other) => {
                self.control
                    .set_feed_override(u16::from(g.overrides.feed_pct));
                if let Some(board) = &self.grbl {
                    board.set_overrides(g.overrides);
                }
            }
            _ => {}
        }
    }

    fn cancel_jog(&self, g: &mut Inner) {
        if let Some(job) = &mut g.job
            && job.aborting.is_none()
        {
            job.aborting = Some(Abort::JogCancel);
            self.control.abort();
        }
    }

    /// True when a job is in motion (or held mid-path): a reset stops it in alarm.
    fn in_motion(&self, job: &Job) -> bool {
        let st = self.control.status();
        job.kind != JobKind::Program
            || job.feed.queued() > 0
            || st.feed_mm_s != 0.0
            || self.control.commands().hold
    }

    fn soft_reset(&self, g: &mut Inner) {
        g.epoch += 1;
        let mut alarm_now = false;
        let moving = g.job.as_ref().is_some_and(|j| self.in_motion(j));
        if let Some(job) = &mut g.job {
            if moving {
                if job.aborting.is_none() || job.aborting == Some(Abort::JogCancel) {
                    job.aborting = Some(Abort::Reset);
                    alarm_now = true;
                }
                self.control.abort();
            } else if !job.finishing {
                job.feed.finish();
                job.finishing = true;
            }
        }
        if alarm_now {
            g.alarm = Some(AlarmCode::AbortCycle);
            warn!("soft reset in motion: ALARM:3");
            g.broadcast(&response::alarm(AlarmCode::AbortCycle));
        }
        if g.mode == Mode::Sleep && g.alarm.is_none() {
            g.alarm = Some(AlarmCode::AbortCycle);
        }
        g.mode = Mode::Normal;
        g.critical = false;
        g.paused = false;
        g.door = false;
        g.hold_requested = false;
        g.overrides = Overrides::default();
        self.control.set_feed_override(100);
        if let Some(board) = &self.grbl {
            board.set_overrides(g.overrides);
        }
        g.streamer = None;
        g.feeding = false;
        g.busy = false;
        let pos = self.control.status().pos_mm;
        let machine = g.program.machine().interp.machine().clone();
        let interp = interpreter_at(&g.config, &pos, &machine);
        g.program.reset(world(&g.config, interp));
        g.program_line = 0;
        g.broadcast(BANNER);
        if self.in_alarm(g) {
            g.broadcast(&Message::AlarmLock.line());
        } else {
            for i in 0..g.startup_lines.len() {
                let line = g.startup_lines[i].clone();
                if line.is_empty() {
                    continue;
                }
                let r = modal_only(&mut g.program.machine_mut().interp, &line).map(|_| ());
                g.broadcast(&response::startup_line_result(&line, r));
            }
        }
    }

    /// Handles one received line (without its line end). `line_no` counts
    /// the connection's lines, for logs.
    pub fn line(&self, conn: ConnId, text: &str) -> Step {
        let mut g = self.lock();
        if g.stopping {
            return Step::Retry;
        }
        if g.critical || g.mode == Mode::Sleep {
            return Step::Wait(Work {
                actions: VecDeque::from([Action::Forever]),
                answer: String::new(),
                queued_to: None,
            });
        }
        match classify(text) {
            // A comment-only line is empty to grbl, but the language layer
            // may need it: inside a structure being streamed, or an active
            // comment (MSG, DEBUG, PRINT, ABORT).
            LineKind::Empty if g.program.is_reading() || active_comment(text) => {
                self.gcode(&mut g, conn, text)
            }
            LineKind::Empty => {
                g.send(conn, OK);
                Step::Done
            }
            LineKind::System(Err(e)) => {
                g.send(conn, &response::error(e));
                Step::Done
            }
            LineKind::System(Ok(cmd)) => self.system(&mut g, conn, cmd),
            LineKind::Gcode => self.gcode(&mut g, conn, text),
        }
    }

    /// A line refused before parsing (too long, NUL, not UTF-8).
    pub fn refuse(&self, conn: ConnId, code: ErrorCode) {
        self.lock().send(conn, &response::error(code));
    }

    fn other_streams(&self, g: &Inner, conn: ConnId) -> bool {
        g.streamer.is_some_and(|s| s != conn)
    }

    fn gcode(&self, g: &mut Inner, conn: ConnId, text: &str) -> Step {
        // A grbl board's news first: a line is interpreted from where the
        // board stands now (it may have just come back elsewhere).
        if let Some(board) = &self.grbl {
            self.board_events(g, board);
        }
        let state = self.state(g);
        match state {
            MachineState::Alarm | MachineState::Jog => {
                g.send(conn, &response::error(ErrorCode::SystemGcLock));
                return Step::Done;
            }
            MachineState::Home => return Step::Retry,
            _ if g.paused => return Step::Retry,
            _ => {}
        }
        if self.other_streams(g, conn) {
            g.message(conn, "another client is streaming");
            g.send(conn, &response::error(ErrorCode::IdleError));
            return Step::Done;
        }
        let mut block = Block::new(0);
        if kerf_gcode::parse_line_into(0, text.as_bytes(), &mut block).is_ok() && block.percent {
            // A program delimiter: kerfd streams programs one after another,
            // so it neither opens nor closes anything here.
            g.send(conn, OK);
            return Step::Done;
        }
        if g.mode != Mode::Check
            && g.job.as_ref().is_some_and(|j| {
                j.finishing
                    || j.aborting.is_some()
                    || j.kind != JobKind::Program
                    || j.feed.queued() >= j.feed.capacity()
            })
        {
            // No room for its moves now: the line is not taken in (not
            // interpreted) until there is, so a line is interpreted only
            // when its moves can be queued at once. The stream still feeds
            // the job (no pause, no stop at the queue's end).
            g.fed_at = Instant::now();
            return Step::Retry;
        }
        let queued_to = g.program.machine().interp.state().position;
        g.program_line = g.program_line.saturating_add(1);
        let line = g.program_line;
        let mut sink = LineSink::default();
        g.program
            .line(line, text.as_bytes(), &mut g.subs, &mut sink);
        for m in &sink.messages {
            g.message(conn, m);
        }
        if let Some(e) = sink.errors.first() {
            // The log says it as `kerf check` does (line of the stream,
            // caret); the sender gets grbl's error:N.
            let mut d = kerf_gcode::diagnostic::Diagnostic::error(e, &format!("connection {conn}"));
            if d.source.is_none() && d.file.is_none() && e.line == line {
                d.source = Some(text.to_string());
            }
            info!(
                conn,
                "line refused: {}",
                d.render(&format!("connection {conn}")).trim_end()
            );
            // The language's own errors have no grbl wording, nor does what
            // kerf does not support on this machine: say it.
            if e.code().starts_with("E05")
                || matches!(e.kind, kerf_gcode::ErrorKind::Unsupported { .. })
            {
                g.message(conn, &e.kind.to_string());
            }
            g.send(conn, &response::error(grbl_error(&e.kind)));
            return Step::Done;
        }
        let machine = g.program.machine().interp.machine().clone();
        // A write that fails is logged and tried again at the next change.
        match g.files.save(&machine) {
            Ok(written) => {
                for path in written {
                    info!("machine state written to {}", path.display());
                }
            }
            Err(e) => warn!("machine state not saved: {e}"),
        }
        for w in &sink.warnings {
            g.message(conn, w);
        }
        let moves = sink.moves;
        if g.mode == Mode::Check {
            // Check mode probes nothing (grbl's GC_PROBE_CHECK_MODE): the
            // program goes on from the probe's end point.
            let at = g.program.machine().interp.state().position;
            g.program.machine_mut().probe_forgotten(at);
            // Nor does it read inputs: an M66 leaves #5399 as it was.
            g.program.machine_mut().assume_pending();
            if moves.iter().any(|m| matches!(m.kind, MoveKind::End)) {
                self.end_program(g, conn);
            }
            g.send(conn, OK);
            return Step::Done;
        }
        if let Some(axis) = moves.iter().find_map(|m| outside_travel(&g.config, m)) {
            self.soft_limit(g, &axis);
            return Step::Wait(Work {
                actions: VecDeque::from([Action::Forever]),
                answer: String::new(),
                queued_to: None,
            });
        }
        g.streamer = Some(conn);
        let mut actions = VecDeque::with_capacity(moves.len() + 1);
        for m in moves {
            match m.kind {
                MoveKind::Dwell { seconds } => actions.push_back(Action::Dwell(seconds)),
                MoveKind::Pause { optional: false } => actions.push_back(Action::Pause),
                // M1: kerf has no optional-stop switch; it is off.
                MoveKind::Pause { optional: true } => {}
                MoveKind::End => actions.push_back(Action::End),
                MoveKind::ToolChange { tool } => actions.push_back(Action::ToolChange(tool)),
                MoveKind::Io(kerf_gcode::IoCommand::Wait {
                    input,
                    mode,
                    timeout_s,
                }) if g.config.daemon.backend == DaemonBackend::Board => {
                    actions.push_back(Action::AwaitJobEnd);
                    actions.push_back(Action::WaitInput(Box::new(
                        crate::board_probe::InputWait::new(g.program_line, input, mode, timeout_s),
                    )));
                }
                MoveKind::Probe { .. } if self.grbl.is_none() => {
                    // A kerf-link board probes by itself, in a job of its
                    // own; the line is answered (and the next one read)
                    // once that job has ended and the outcome is in.
                    actions.push_back(Action::AwaitJobEnd);
                    actions.push_back(Action::BoardProbe(m));
                    actions.push_back(Action::AwaitJobEnd);
                }
                MoveKind::Probe { .. } => {
                    // A grbl board probes by itself: the move is its job's
                    // last; the line is answered (and the next one read)
                    // once the job has ended and the outcome is in.
                    actions.push_back(Action::Probe(m));
                    actions.push_back(Action::AwaitJobEnd);
                }
                _ => actions.push_back(Action::Push(m, JobKind::Program)),
            }
        }
        self.work(
            g,
            conn,
            Work {
                actions,
                answer: OK.into(),
                queued_to: Some(queued_to),
            },
        )
    }

    fn soft_limit(&self, g: &mut Inner, axis: &str) {
        error!("target outside the travel of axis {axis}: ALARM:2");
        g.critical = true;
        g.alarm = Some(AlarmCode::SoftLimit);
        if let Some(job) = &mut g.job
            && job.aborting.is_none()
        {
            job.aborting = Some(Abort::SoftLimit);
            self.control.abort();
        }
        g.broadcast(&response::alarm(AlarmCode::SoftLimit));
        g.broadcast(&Message::ResetToContinue.line());
    }

    fn end_program(&self, g: &mut Inner, conn: ConnId) {
        let pos = self.control.status().pos_mm;
        let machine = g.program.machine().interp.machine().clone();
        let interp = interpreter_at(&g.config, &pos, &machine);
        g.program.reset(world(&g.config, interp));
        g.program_line = 0;
        g.send(conn, &Message::ProgramEnd.line());
    }

    /// Continues a line that waited.
    pub fn resume(&self, conn: ConnId, work: Work) -> Step {
        let mut g = self.lock();
        self.work(&mut g, conn, work)
    }

    fn work(&self, g: &mut Inner, conn: ConnId, mut work: Work) -> Step {
        while let Some(action) = work.actions.pop_front() {
            match action {
                Action::Push(mv, kind) => {
                    if kind == JobKind::Program && self.in_alarm(g) {
                        // An alarm came while the line waited (the job it
                        // waited for failed): refused as grbl refuses G-code
                        // in alarm, never started as a new job.
                        g.send(conn, &response::error(ErrorCode::SystemGcLock));
                        return Step::Done;
                    }
                    let end = move_end(&mv);
                    if let Err(mv) = self.push(g, mv, kind) {
                        work.actions.push_front(Action::Push(*mv, kind));
                        return Step::Wait(work);
                    }
                    if let (Some(q), Some(end)) = (work.queued_to.as_mut(), end) {
                        *q = end;
                    }
                }
                Action::Probe(mv) => {
                    if self.in_alarm(g) {
                        g.send(conn, &response::error(ErrorCode::SystemGcLock));
                        return Step::Done;
                    }
                    let line = g.program_line;
                    let wait = self
                        .grbl
                        .as_ref()
                        .and_then(|board| probe_wait(&mv, line, board));
                    let end = move_end(&mv);
                    if let Err(mv) = self.push(g, mv, JobKind::Program) {
                        work.actions.push_front(Action::Probe(*mv));
                        return Step::Wait(work);
                    }
                    g.probe = wait;
                    if let (Some(q), Some(end)) = (work.queued_to.as_mut(), end) {
                        *q = end;
                    }
                }
                Action::BoardProbe(mv) => {
                    if self.in_alarm(g) {
                        g.send(conn, &response::error(ErrorCode::SystemGcLock));
                        return Step::Done;
                    }
                    let MoveKind::Probe { mode, .. } = &mv.kind else {
                        continue;
                    };
                    g.board_probe_next =
                        Some(crate::board_probe::BoardProbe::new(g.program_line, *mode));
                    let end = move_end(&mv);
                    let pushed = self.push(g, mv, JobKind::Program);
                    g.board_probe_next = None;
                    if let Err(mv) = pushed {
                        work.actions.push_front(Action::BoardProbe(*mv));
                        return Step::Wait(work);
                    }
                    if let (Some(q), Some(end)) = (work.queued_to.as_mut(), end) {
                        *q = end;
                    }
                }
                Action::WaitInput(mut w) => {
                    use crate::board_probe::WaitPoll;
                    if g.job.is_some() {
                        work.actions.push_front(Action::WaitInput(w));
                        return Step::Wait(work);
                    }
                    if self.in_alarm(g) {
                        g.send(conn, &response::error(ErrorCode::SystemGcLock));
                        return Step::Done;
                    }
                    match w.poll(&g.config) {
                        WaitPoll::Pending => {
                            work.actions.push_front(Action::WaitInput(w));
                            return Step::Wait(work);
                        }
                        WaitPoll::Done(v) => {
                            info!(line = w.line, "M66: #5399 = {v}");
                            g.program.machine_mut().wait_done(v);
                        }
                        WaitPoll::Failed(e) => {
                            g.program.machine_mut().wait_done(-1.0);
                            g.broadcast_message(&format!("M66 at line {} failed: {e}", w.line));
                            g.send(conn, &response::error(ErrorCode::UnsupportedCommand));
                            return Step::Done;
                        }
                    }
                }
                Action::Dwell(seconds) => {
                    if g.job.is_some() {
                        work.actions.push_front(Action::Dwell(seconds));
                        return Step::Wait(work);
                    }
                    let until = Instant::now() + Duration::from_secs_f64(seconds / self.time_scale);
                    work.actions.push_front(Action::DwellUntil(until));
                }
                Action::DwellUntil(t) => {
                    if Instant::now() < t {
                        work.actions.push_front(Action::DwellUntil(t));
                        return Step::Wait(work);
                    }
                }
                Action::Pause => {
                    if g.job.is_some() {
                        work.actions.push_front(Action::Pause);
                        return Step::Wait(work);
                    }
                    g.paused = true;
                }
                Action::ToolChange(tool) => {
                    if g.job.is_some() {
                        work.actions.push_front(Action::ToolChange(tool));
                        return Step::Wait(work);
                    }
                    if let Some(m) = response::custom_message(&format!(
                        "Change to tool {tool}, then cycle start"
                    )) {
                        g.broadcast(&m);
                    }
                    g.paused = true;
                }
                Action::End => {
                    if g.job.is_some() {
                        work.actions.push_front(Action::End);
                        return Step::Wait(work);
                    }
                    self.end_program(g, conn);
                }
                Action::AwaitJobEnd => {
                    if g.job.is_some() {
                        work.actions.push_front(Action::AwaitJobEnd);
                        return Step::Wait(work);
                    }
                }
                Action::Forever => {
                    work.actions.push_front(Action::Forever);
                    return Step::Wait(work);
                }
            }
        }
        g.send(conn, &work.answer);
        Step::Done
    }

    /// Queues a move, starting a job when none runs; gives the move back when
    /// it has to wait (queue full, or the last job still ending).
    fn push(&self, g: &mut Inner, mv: Move, kind: JobKind) -> Result<(), Box<Move>> {
        if g.job
            .as_ref()
            .is_some_and(|j| j.finishing || j.kind != kind || j.aborting.is_some())
        {
            return Err(Box::new(mv));
        }
        if g.job.is_none() {
            match self.start_job(g, kind) {
                Ok(job) => g.job = Some(job),
                Err(e) => {
                    error!("job not started: {e}");
                    g.broadcast_message(&format!("job not started: {e}"));
                    return Err(Box::new(mv));
                }
            }
        }
        let Some(job) = g.job.as_mut() else {
            return Err(Box::new(mv));
        };
        job.feed.try_push(mv)?;
        job.flushed = false;
        g.fed_at = Instant::now();
        Ok(())
    }

    fn start_job(&self, g: &mut Inner, kind: JobKind) -> Result<Job, String> {
        if let Some(board) = &self.grbl {
            let on_board = match kind {
                JobKind::Program => grbl::JobKind::Program,
                JobKind::Jog => grbl::JobKind::Jog,
                JobKind::Home => grbl::JobKind::Home(g.home_axis),
            };
            let (feed, thread) = grbl::spawn_job(board, &g.config, on_board)?;
            g.capacity = feed.capacity();
            return Ok(Job {
                feed,
                thread,
                kind,
                finishing: false,
                flushed: false,
                aborting: None,
                board_probe: None,
            });
        }
        let config = g.config.clone();
        let start = self.control.status().pos_mm;
        let (feed, mut source) = motion::channel(&config, start)?;
        g.capacity = feed.capacity();
        let period_s = config.period_s / self.time_scale;
        let loop_config = LoopConfig {
            period_s,
            ..LoopConfig::from_config(&config)
        };
        let setup = Setup {
            axes: config.axes.iter().map(|a| a.name.clone()).collect(),
            period_s,
            start_mm: start,
        };
        let control = self.control.clone();
        let board_probe = g.board_probe_next.take();
        let probe = board_probe.clone();
        let thread = std::thread::Builder::new()
            .name("kerfd-job".into())
            .spawn(move || match (config.daemon.backend, &config.board.port) {
                (DaemonBackend::Board, Some(port)) => {
                    // Opened for each job: a board that went away is
                    // found again once it is back.
                    let mut cfg = config.clone();
                    cfg.period_s = period_s;
                    crate::board_probe::run_board_job(
                        port,
                        &cfg,
                        source,
                        &setup,
                        &loop_config,
                        &control,
                        probe.as_ref(),
                    )
                }
                _ => {
                    let mut backend: Box<dyn Backend> = Box::new(Sim::new(&config));
                    run_job(&mut source, &mut *backend, &setup, &loop_config, &control)
                }
            })
            .map_err(|e| format!("cannot start the job thread: {e}"))?;
        Ok(Job {
            feed,
            thread,
            kind,
            finishing: false,
            flushed: false,
            aborting: None,
            board_probe,
        })
    }

    fn system(&self, g: &mut Inner, conn: ConnId, cmd: SystemCommand) -> Step {
        let state = self.state(g);
        if let Err(e) = cmd.check_state(state) {
            g.send(conn, &response::error(e));
            return Step::Done;
        }
        let motion = matches!(
            cmd,
            SystemCommand::Jog(_) | SystemCommand::Home(_) | SystemCommand::CheckMode
        );
        if motion && self.other_streams(g, conn) {
            g.message(conn, "another client is streaming");
            g.send(conn, &response::error(ErrorCode::IdleError));
            return Step::Done;
        }
        let inches = g.settings.report_inches();
        let text = match cmd {
            SystemCommand::Help => HELP.to_string(),
            SystemCommand::Settings => g.settings.format(),
            SystemCommand::ParserState => parser_state(&g.program.machine().interp).format(inches),
            SystemCommand::Parameters => parameters(&g.program.machine().interp).format(inches),
            SystemCommand::BuildInfo => BuildInfo {
                user: g.build_user.clone(),
                ..BuildInfo::kerf(g.capacity, RX_BUFFER_BYTES)
            }
            .format(),
            SystemCommand::SetBuildInfo(s) => {
                g.build_user = s;
                String::new()
            }
            SystemCommand::StartupLines => response::startup_lines(&g.startup_lines),
            SystemCommand::SetStartupLine { index, line } => {
                if !line.is_empty() {
                    let mut scratch = g.program.machine().clone();
                    if let Err(e) = modal_only(&mut scratch.interp, &line) {
                        g.send(conn, &response::error(e));
                        return Step::Done;
                    }
                }
                if let Some(slot) = g.startup_lines.get_mut(usize::from(index)) {
                    *slot = line;
                }
                String::new()
            }
            SystemCommand::CheckMode => {
                if g.mode == Mode::Check {
                    g.send(conn, &Message::Disabled.line());
                    g.send(conn, OK);
                    self.soft_reset(g);
                    return Step::Done;
                }
                if g.job.is_some() {
                    return Step::Retry;
                }
                g.mode = Mode::Check;
                Message::Enabled.line()
            }
            SystemCommand::Unlock => {
                if g.job.is_some() {
                    return Step::Retry;
                }
                if let Some(board) = &self.grbl {
                    // The board may be in alarm of its own (a reset in motion).
                    board.request("$X");
                    // A job that ended in an alarm left the interpreter at
                    // the board's last report before it stopped: go on from
                    // where it stands now.
                    let pos = self.control.status().pos_mm;
                    g.program
                        .machine_mut()
                        .interp
                        .set_position(position_of(&g.config, &pos));
                }
                if self.in_alarm(g) {
                    self.control.reset();
                    g.alarm = None;
                    g.critical = false;
                    info!("alarm cleared ($X)");
                    Message::CautionUnlocked.line()
                } else {
                    String::new()
                }
            }
            SystemCommand::Home(axis) => {
                if g.settings.get(22) == Some(0.0) {
                    g.send(conn, &response::error(ErrorCode::SettingDisabled));
                    return Step::Done;
                }
                if g.job.is_some() {
                    return Step::Retry;
                }
                return self.home(g, conn, axis);
            }
            SystemCommand::Jog(words) => return self.jog(g, conn, &words),
            SystemCommand::Sleep => {
                g.send(conn, OK);
                g.broadcast(&Message::Sleeping.line());
                g.mode = Mode::Sleep;
                return Step::Done;
            }
            SystemCommand::Restore(what) => {
                if matches!(what, Restore::Settings | Restore::All) {
                    g.settings = Settings::from_config(&g.base);
                    g.config = g.base.clone();
                }
                g.send(conn, &Message::RestoringDefaults.line());
                g.send(conn, OK);
                self.soft_reset(g);
                return Step::Done;
            }
            SystemCommand::WriteSetting { id, value } => match g.settings.write(id, value) {
                Ok(change) if self.grbl.is_some() => {
                    // The table is the board's: the write goes to it.
                    if let Some(board) = &self.grbl {
                        board.request(&format!("${id}={value}"));
                    }
                    g.message(
                        conn,
                        &format!(
                            "${id} set to {} (was {}) on the grbl board",
                            change.new, change.old
                        ),
                    );
                    String::new()
                }
                Ok(change) => {
                    if change.machine {
                        let mut config = g.config.clone();
                        g.settings.apply_to(&mut config);
                        g.config = config;
                    }
                    let note = if change.machine {
                        "the machine takes it from its next motion"
                    } else {
                        "reported only"
                    };
                    g.message(
                        conn,
                        &format!("${id} set to {} (was {}): {note}", change.new, change.old),
                    );
                    String::new()
                }
                Err(e) => {
                    g.send(conn, &response::error(e));
                    return Step::Done;
                }
            },
        };
        g.send(conn, &text);
        g.send(conn, OK);
        Step::Done
    }

    fn home(&self, g: &mut Inner, conn: ConnId, axis: Option<char>) -> Step {
        let pos = self.control.status().pos_mm;
        let from = position_of(&g.config, &pos);
        let mut to = from;
        for (k, a) in g.config.axes.iter().enumerate() {
            let letter = a.name.to_ascii_uppercase().chars().next();
            if axis.is_none() || axis == letter {
                let i = g
                    .config
                    .axis_indices()
                    .get(k)
                    .copied()
                    .unwrap_or(usize::MAX);
                if let Some(p) = to.0.get_mut(i) {
                    *p = a.home_mm.clamp(a.travel_mm[0], a.travel_mm[1]);
                }
            }
        }
        // Homing clears the alarm, as grbl's does.
        self.control.reset();
        g.alarm = None;
        g.home_axis = axis;
        g.streamer = Some(conn);
        g.program.machine_mut().interp.set_position(to);
        info!("homing to {:?}", &to.0[..3]);
        let mv = Move {
            line: 0,
            kind: MoveKind::Rapid(Linear { from, to }),
        };
        self.work(
            g,
            conn,
            Work {
                actions: VecDeque::from([Action::Push(mv, JobKind::Home), Action::AwaitJobEnd]),
                answer: OK.into(),
                queued_to: Some(from),
            },
        )
    }

    fn jog(&self, g: &mut Inner, conn: ConnId, words: &str) -> Step {
        let mv = match jog_move(&g.program.machine().interp, words) {
            Ok(m) => m,
            Err(e) => {
                g.send(conn, &response::error(e));
                return Step::Done;
            }
        };
        if outside_travel(&g.config, &mv).is_some() {
            g.send(conn, &response::error(ErrorCode::TravelExceeded));
            return Step::Done;
        }
        let from = g.program.machine().interp.state().position;
        if let MoveKind::Line { geometry, .. } = &mv.kind {
            g.program.machine_mut().interp.set_position(geometry.to);
        }
        g.streamer = Some(conn);
        self.work(
            g,
            conn,
            Work {
                actions: VecDeque::from([Action::Push(mv, JobKind::Jog)]),
                answer: OK.into(),
                queued_to: Some(from),
            },
        )
    }

    /// The supervisor's step: ends the job once the stream stopped feeding
    /// it and the machine is at rest at its end; reaps a finished job and
    /// raises its alarm; re-applies commands the loop was not running for.
    pub fn tick(&self) {
        let mut g = self.lock();
        if let Some(board) = &self.grbl {
            self.board_events(&mut g, board);
        }
        let done = g.job.as_ref().is_some_and(|j| j.thread.is_finished());
        if done && let Some(job) = g.job.take() {
            self.reap(&mut g, job);
        }
        if g.job.is_none() && !g.busy {
            g.streamer = None;
        }
        let feeding = g.streamer.is_some() && g.feeding || g.fed_at.elapsed() < STREAM_PAUSE;
        let running = self.control.is_running();
        let commands = self.control.commands();
        let hold_requested = g.hold_requested;
        let probe_late = self.probe_late(&mut g, hold_requested || commands.hold);
        let Some(job) = g.job.as_mut() else { return };
        if let Some(w) = probe_late
            && job.aborting.is_none()
        {
            error!(
                line = w.line,
                "{} took {:.1} s, its move {:.1} s: stopping the board",
                w.code,
                w.progress_s,
                w.move_s
            );
            job.aborting = Some(Abort::ProbeTimeout);
            self.control.abort();
            return;
        }
        if job.aborting.is_some() {
            if running && !commands.abort {
                self.control.abort();
            }
            return;
        }
        if hold_requested && running && !commands.hold {
            self.control.hold();
        }
        if feeding || job.finishing {
            return;
        }
        if !job.flushed {
            job.feed.flush();
            job.flushed = true;
        }
        let st = self.control.status();
        if running && job.feed.queued() == 0 && st.feed_mm_s == 0.0 && !commands.hold {
            job.feed.finish();
            job.finishing = true;
        }
    }

    /// What the grbl board said, for kerfd's clients: its connection, its
    /// alarms outside a job, its messages.
    fn board_events(&self, g: &mut Inner, board: &grbl::Board) {
        for event in board.events() {
            match event {
                grbl::BoardEvent::Connected { mpos_mm, state } => {
                    info!(
                        port = board.port(),
                        "grbl board at {mpos_mm:?} ({})",
                        state.name()
                    );
                    if let Some(info) = board.info() {
                        g.settings = Settings::from_board(&info.settings);
                    }
                    if g.job.is_none() {
                        // Where the board says it stands (its status may
                        // not be published yet).
                        let mut pos = [0.0; MAX_AXES];
                        pos[..3].copy_from_slice(&mpos_mm);
                        g.program
                            .machine_mut()
                            .interp
                            .set_position(position_of(&g.config, &pos));
                    }
                    g.broadcast_message(&format!(
                        "grbl board on {} at X{:.3} Y{:.3} Z{:.3} ({})",
                        board.port(),
                        mpos_mm[0],
                        mpos_mm[1],
                        mpos_mm[2],
                        state.name()
                    ));
                }
                grbl::BoardEvent::Lost { why, last_mpos_mm } => {
                    let at = last_mpos_mm.map_or(String::new(), |p| {
                        format!(
                            "; last known position X{:.3} Y{:.3} Z{:.3}",
                            p[0], p[1], p[2]
                        )
                    });
                    g.broadcast_message(&format!(
                        "grbl board on {} gone ({why}){at}; opening it again every second",
                        board.port()
                    ));
                }
                grbl::BoardEvent::Alarm(n) => {
                    let code = AlarmCode::from_number(n).unwrap_or(AlarmCode::HardLimit);
                    warn!("the grbl board raised ALARM:{n}");
                    if g.job.is_none() {
                        g.alarm.get_or_insert(code);
                        g.broadcast(&response::alarm(code));
                    }
                }
                grbl::BoardEvent::Locked => {
                    if g.job.is_none() && g.alarm.is_none() {
                        g.alarm = Some(AlarmCode::AbortCycle);
                        g.broadcast(&Message::AlarmLock.line());
                    }
                }
                grbl::BoardEvent::Message(m) => g.broadcast_message(&format!("grbl: {m}")),
                grbl::BoardEvent::Refused { line, code } => {
                    g.broadcast_message(&format!("the grbl board refused {line}: error:{code}"));
                }
            }
        }
    }

    /// A grbl board's probe move: its time goes on while the board moves
    /// (scaled by the feed override, not while held); the wait if it is
    /// over.
    fn probe_late(&self, g: &mut Inner, held: bool) -> Option<ProbeWait> {
        let feed = f64::from(g.overrides.feed_pct) / 100.0;
        let held = held || g.door;
        let running = g.job.is_some();
        let w = g.probe.as_mut()?;
        let now = Instant::now();
        if running && !held {
            w.progress_s += (now - w.last).as_secs_f64() * feed;
        }
        w.last = now;
        (running && w.progress_s > w.move_s + ProbeWait::MARGIN_S).then_some(*w)
    }

    fn reap(&self, g: &mut Inner, mut job: Job) {
        let probe = g.probe.take();
        let board_probe = job.board_probe.take();
        let aborting = job.aborting;
        let completed = self.reap_job(g, job);
        if let Some(w) = probe {
            self.probe_outcome(g, w, completed, aborting);
        }
        if let Some(p) = board_probe {
            self.board_probe_outcome(g, &p, completed);
        }
    }

    /// The outcome of a kerf-link board's probe job: `#5061`-`#5070` from
    /// the board's report, the interpreter where the board stopped; a probe
    /// that failed leaves the machine in alarm (ALARM:5 without contact,
    /// ALARM:4 already in contact, as grbl), the line answered after it.
    fn board_probe_outcome(
        &self,
        g: &mut Inner,
        p: &crate::board_probe::BoardProbe,
        completed: bool,
    ) {
        use kerf_link::ProbeOutcome;
        if g.program.machine().probe_pending().is_none() {
            // A reset meanwhile: the interpreter started again.
            return;
        }
        let end = self.control.status().pos_mm;
        let rest = position_of(&g.config, &end);
        let msg = p.outcome();
        if !completed {
            g.program.machine_mut().probe_forgotten(rest);
            g.broadcast_message(&format!(
                "{} at line {} failed: the probe parameters are unchanged",
                p.code, p.line
            ));
            return;
        }
        let fail = |g: &mut Inner, code: AlarmCode, why: &str| {
            g.alarm.get_or_insert(code);
            g.broadcast(&response::alarm(code));
            g.broadcast_message(&format!("{} at line {} failed: {why}", p.code, p.line));
        };
        match msg {
            Some(m) if m.outcome == ProbeOutcome::Tripped => {
                let mut trip_mm = [0.0; MAX_AXES];
                trip_mm[..usize::from(m.trip.n).min(MAX_AXES)].copy_from_slice(m.trip.as_slice());
                let trip = position_of(&g.config, &trip_mm);
                info!(
                    line = p.line,
                    "{}: tripped at {:?}, at rest at {:?}",
                    p.code,
                    m.trip.as_slice(),
                    m.rest.as_slice()
                );
                g.program.machine_mut().probe_done(Some(trip), rest);
            }
            Some(m) if m.outcome == ProbeOutcome::NotTripped => {
                g.program.machine_mut().probe_done(None, rest);
                if p.mode.error_if_no_contact {
                    fail(
                        g,
                        AlarmCode::ProbeFailContact,
                        "the move ended without the probe changing state",
                    );
                }
            }
            Some(m) if m.outcome == ProbeOutcome::AlreadyTripped => {
                g.program.machine_mut().probe_forgotten(rest);
                fail(
                    g,
                    AlarmCode::ProbeFailInitial,
                    "the probe was already in the state the move looks for",
                );
            }
            _ => {
                g.program.machine_mut().probe_forgotten(rest);
                fail(
                    g,
                    AlarmCode::ProbeFailContact,
                    "the board gave no probe outcome",
                );
            }
        }
    }

    /// The outcome of a grbl board's probe move once its job has ended:
    /// `#5061`-`#5070` from the board's `[PRB:]` and the interpreter where
    /// the board came to rest; a probe that failed or took too long leaves
    /// the machine in alarm (the line's answer comes after).
    fn probe_outcome(&self, g: &mut Inner, w: ProbeWait, completed: bool, aborting: Option<Abort>) {
        if g.program.machine().probe_pending().is_none() {
            // A reset meanwhile: the interpreter started again.
            return;
        }
        let end = self.control.status().pos_mm;
        let rest = position_of(&g.config, &end);
        let report = self.grbl.as_ref().and_then(|b| {
            let (count, last) = b.probe_reports();
            last.filter(|_| count > w.reports_before)
        });
        if !completed {
            g.program.machine_mut().probe_forgotten(rest);
            if aborting == Some(Abort::ProbeTimeout) {
                g.alarm.get_or_insert(AlarmCode::ProbeFailContact);
                g.broadcast(&response::alarm(AlarmCode::ProbeFailContact));
                g.broadcast_message(&format!(
                    "{} at line {}: no outcome after {:.1} s of a {:.1} s move; the board was stopped",
                    w.code, w.line, w.progress_s, w.move_s
                ));
            } else {
                g.broadcast_message(&format!(
                    "{} at line {} failed: the probe parameters are unchanged",
                    w.code, w.line
                ));
            }
            return;
        }
        match report {
            Some(r) => {
                let mut trip = rest;
                trip.0[..3].copy_from_slice(&r.mpos_mm);
                info!(
                    line = w.line,
                    "{}: tripped {} at {:?}, at rest at {:?}",
                    w.code,
                    r.tripped,
                    r.mpos_mm,
                    &end[..3]
                );
                g.program
                    .machine_mut()
                    .probe_done(r.tripped.then_some(trip), rest);
            }
            None => {
                g.program.machine_mut().probe_forgotten(rest);
                g.alarm.get_or_insert(AlarmCode::ProbeFailContact);
                g.broadcast(&response::alarm(AlarmCode::ProbeFailContact));
                g.broadcast_message(&format!(
                    "{} at line {}: the grbl board sent no [PRB:] report (grbl built without \
                     MESSAGE_PROBE_COORDINATES?), so where it tripped is unknown",
                    w.code, w.line
                ));
            }
        }
    }

    /// Ends a finished job; true if it completed.
    fn reap_job(&self, g: &mut Inner, job: Job) -> bool {
        let result = job.thread.join();
        g.hold_requested = false;
        let end = self.control.status().pos_mm;
        let report = match result {
            Ok(Ok(report)) => report,
            Ok(Err(e)) => {
                error!("job refused: {e}");
                g.alarm.get_or_insert(AlarmCode::HardLimit);
                g.broadcast(&response::alarm(AlarmCode::HardLimit));
                g.broadcast_message(&format!("job refused: {e}"));
                g.program
                    .machine_mut()
                    .interp
                    .set_position(position_of(&g.config, &end));
                return false;
            }
            Err(_) => {
                error!("the job thread panicked");
                g.alarm.get_or_insert(AlarmCode::HardLimit);
                g.broadcast(&response::alarm(AlarmCode::HardLimit));
                g.program
                    .machine_mut()
                    .interp
                    .set_position(position_of(&g.config, &end));
                return false;
            }
        };
        if report.counters.deadline_misses > 0 {
            warn!(
                misses = report.counters.deadline_misses,
                "job ended with deadline misses"
            );
        }
        g.last_job = Some((report.outcome.to_string(), report.counters));
        if report.counters.underrun_brakes > 0 || report.counters.dead_stops > 0 {
            warn!(
                brakes = report.counters.underrun_brakes,
                dead_stops = report.counters.dead_stops,
                "the loop ran dry in motion"
            );
        }
        let completed = report.outcome.is_completed();
        if !completed || job.kind != JobKind::Program {
            g.program
                .machine_mut()
                .interp
                .set_position(position_of(&g.config, &end));
        }
        match (&report.outcome, job.aborting) {
            (Outcome::Completed, _) => {}
            (Outcome::Aborted, Some(Abort::JogCancel)) => {
                self.control.reset();
            }
            (Outcome::Aborted, Some(_)) => {}
            (outcome, _) => {
                // A grbl board's own alarm is said as it said it (ALARM:5
                // for a probe without contact).
                let board_alarm = self
                    .grbl
                    .as_ref()
                    .and_then(|b| b.take_job_alarm())
                    .and_then(AlarmCode::from_number);
                let code = match outcome {
                    Outcome::Fault(BackendError::Travel { .. }) => AlarmCode::SoftLimit,
                    Outcome::Aborted => AlarmCode::AbortCycle,
                    _ => board_alarm.unwrap_or(AlarmCode::HardLimit),
                };
                error!("job stopped: {outcome}: ALARM:{}", code.number());
                g.alarm.get_or_insert(code);
                g.broadcast(&response::alarm(code));
                let line = if report.line > 0 {
                    format!(" at line {}", report.line)
                } else {
                    String::new()
                };
                g.broadcast_message(&format!("job stopped{line}: {outcome}"));
            }
        }
        completed
    }

    /// kerfd stops: the job is brought to rest within the limits.
    pub fn stop(&self) {
        let mut g = self.lock();
        g.stopping = true;
        if let Some(job) = &mut g.job
            && job.aborting.is_none()
        {
            if self.in_motion(job) {
                job.aborting = Some(Abort::Shutdown);
                self.control.abort();
            } else if !job.finishing {
                job.feed.finish();
                job.finishing = true;
            }
        }
    }

    /// No job on the machine.
    pub fn is_idle(&self) -> bool {
        self.lock().job.is_none()
    }
}

/// The wait for a probe move on a grbl board.
/// `line` counts the lines of the program (the move's own number may be
/// its N word).
fn probe_wait(mv: &Move, line: u32, board: &grbl::Board) -> Option<ProbeWait> {
    let MoveKind::Probe {
        geometry,
        feed_mm_s,
        mode,
    } = &mv.kind
    else {
        return None;
    };
    let d: f64 = (0..3)
        .map(|k| (geometry.to.0[k] - geometry.from.0[k]).powi(2))
        .sum::<f64>()
        .sqrt();
    Some(ProbeWait {
        line,
        code: match (mode.toward, mode.error_if_no_contact) {
            (true, true) => "G38.2",
            (true, false) => "G38.3",
            (false, true) => "G38.4",
            (false, false) => "G38.5",
        },
        reports_before: board.probe_reports().0,
        move_s: d / feed_mm_s.max(1e-9),
        progress_s: 0.0,
        last: Instant::now(),
    })
}

/// Where a move leaves the tool (None for moves that do not move it).
fn move_end(m: &Move) -> Option<Position> {
    match &m.kind {
        MoveKind::Rapid(g) | MoveKind::Line { geometry: g, .. } => Some(g.to),
        MoveKind::Arc { geometry, .. } => Some(geometry.to),
        MoveKind::Nurbs { geometry, .. } => Some(geometry.to),
        _ => None,
    }
}

/// A parenthesis comment LinuxCNC acts on.
fn active_comment(text: &str) -> bool {
    text.split('(').skip(1).any(|c| {
        let c = c.trim_start().to_ascii_lowercase();
        ["msg,", "debug,", "print,", "abort,"]
            .iter()
            .any(|p| c.starts_with(p))
    })
}

/// What one streamed line did: its moves (their line is the block's N
/// number, grbl's `Ln:`), messages and warnings for `[MSG:...]`, errors.
#[derive(Default)]
struct LineSink {
    moves: Vec<Move>,
    messages: Vec<String>,
    warnings: Vec<String>,
    errors: Vec<kerf_gcode::Error>,
}

impl kerf_gcode::Sink for LineSink {
    fn block(&mut self, block: &Block, moves: &mut Vec<Move>) {
        let n = block.line_number.unwrap_or(0);
        for mut m in moves.drain(..) {
            m.line = n;
            self.moves.push(m);
        }
    }
    fn message(&mut self, m: kerf_gcode::Message) {
        self.messages.push(m.text.trim().to_string());
    }
    fn warning(&mut self, w: kerf_gcode::Warning) {
        self.warnings.push(w.to_string());
    }
    fn error(&mut self, e: kerf_gcode::Error) {
        self.errors.push(e);
    }
}

/// Runs a line for its modal effect only (startup lines): motion is refused.
fn modal_only(interp: &mut Interpreter, line: &str) -> Result<(), ErrorCode> {
    let block = kerf_gcode::parse_line(0, line).map_err(|e| grbl_error(&e.kind))?;
    let mut scratch = interp.clone();
    let mut moves = Vec::new();
    scratch
        .block(&block, &mut moves)
        .map_err(|e| grbl_error(&e.kind))?;
    if moves.iter().any(|m| {
        matches!(
            m.kind,
            MoveKind::Rapid(_)
                | MoveKind::Line { .. }
                | MoveKind::Arc { .. }
                | MoveKind::Nurbs { .. }
                | MoveKind::Dwell { .. }
        )
    }) {
        return Err(ErrorCode::InvalidStatement);
    }
    *interp = scratch;
    Ok(())
}

fn parser_state(interp: &Interpreter) -> ParserState {
    use kerf_gcode::{Motion, Plane};
    let s = interp.state();
    ParserState {
        motion: match s.motion {
            Motion::None => "80",
            Motion::Rapid => "0",
            Motion::Linear => "1",
            Motion::ArcCw => "2",
            Motion::ArcCcw => "3",
            Motion::NurbsG62 => "6.2",
            Motion::NurbsG52 => "5.2",
            Motion::Probe(c) | Motion::Cycle(c) => match c.x10() {
                382 => "38.2",
                383 => "38.3",
                384 => "38.4",
                385 => "38.5",
                730 => "73",
                740 => "74",
                810 => "81",
                820 => "82",
                830 => "83",
                840 => "84",
                850 => "85",
                860 => "86",
                880 => "88",
                _ => "89",
            },
        },
        coord_system: 54 + interp.machine().coordinate_system.min(5) as u8,
        plane: match s.plane {
            Plane::XY => 17,
            Plane::ZX => 18,
            Plane::YZ => 19,
        },
        inches: s.inches,
        incremental: !s.absolute,
        inverse_time: s.feed_mode == kerf_gcode::FeedMode::InverseTime,
        program_flow: None,
        spindle: match s.spindle {
            Spindle::Off => 5,
            Spindle::Clockwise { .. } => 3,
            Spindle::CounterClockwise { .. } => 4,
        },
        mist: s.mist,
        flood: s.flood,
        tool: interp.machine().tool_in_spindle,
        feed_mm_min: s.feed.map_or(0.0, |f| if s.inches { f * 25.4 } else { f }),
        spindle_rpm: s.speed_rpm,
    }
}

fn parameters(interp: &Interpreter) -> Parameters {
    let m = interp.machine();
    let mut p = Parameters::default();
    for (i, w) in m.coordinate_systems.iter().take(6).enumerate() {
        p.coord_systems[i] = w.xyz();
    }
    p.g28 = m.g28.xyz();
    p.g30 = m.g30.xyz();
    p.g92 = m.g92_in_effect().xyz();
    p.tlo = m.tool_offset.0[2];
    p.probe = m.probe.machine.xyz();
    p.probe_succeeded = m.probe.tripped;
    p
}

/// `$J=` words as a move from the parser's position (grbl's jog rules).
pub fn jog_move(interp: &Interpreter, text: &str) -> Result<Move, ErrorCode> {
    let s = interp.state();
    let jog = Jog::parse(text, s.inches, !s.absolute)?;
    let from = s.position;
    let wco = interp.machine().offsets().xyz();
    let target = jog.target([from.0[0], from.0[1], from.0[2]], wco);
    let mut to = from;
    to.0[..3].copy_from_slice(&target);
    Ok(Move {
        line: 0,
        kind: MoveKind::Line {
            geometry: Linear { from, to },
            feed_mm_s: jog.feed_mm_min / 60.0,
            path: PathControl::ExactStop,
        },
    })
}

/// The name of the axis a move would leave the travel on, if any.
fn outside_travel(config: &Config, m: &Move) -> Option<String> {
    let (lo, hi) = move_box(m)?;
    for (k, &i) in config.axis_indices().iter().enumerate() {
        let Some(axis) = config.axes.get(k) else {
            continue;
        };
        let [min, max] = axis.travel_mm;
        let (Some(l), Some(h)) = (lo.get(i), hi.get(i)) else {
            continue;
        };
        if !(l.is_finite() && h.is_finite())
            || *l < min - TRAVEL_SLACK_MM
            || *h > max + TRAVEL_SLACK_MM
        {
            return Some(axis.name.clone());
        }
    }
    None
}

/// The box (X Y Z A B C) a motion move stays within; None for other moves.
fn move_box(m: &Move) -> Option<([f64; 6], [f64; 6])> {
    let mut lo = [f64::INFINITY; 6];
    let mut hi = [f64::NEG_INFINITY; 6];
    let mut add = |p: &[f64]| {
        for i in 0..6.min(p.len()) {
            lo[i] = lo[i].min(p[i]);
            hi[i] = hi[i].max(p[i]);
            if p[i].is_nan() {
                lo[i] = f64::NAN;
            }
        }
    };
    match &m.kind {
        MoveKind::Rapid(g)
        | MoveKind::Line { geometry: g, .. }
        | MoveKind::Probe { geometry: g, .. }
        | MoveKind::Tap { geometry: g, .. } => {
            add(&g.from.0);
            add(&g.to.0);
        }
        MoveKind::Arc { geometry, .. } => {
            add(&geometry.from.0);
            add(&geometry.to.0);
            for p in arc_extremes(geometry) {
                add(&p);
            }
        }
        MoveKind::Nurbs { geometry, .. } => {
            add(&geometry.from.0);
            add(&geometry.to.0);
            let b = geometry.curve.bounding_box();
            let mut pmin = geometry.from.0;
            let mut pmax = geometry.from.0;
            for i in 0..3 {
                pmin[i] = b.min[i];
                pmax[i] = b.max[i];
            }
            add(&pmin);
            add(&pmax);
        }
        _ => return None,
    }
    Some((lo, hi))
}

/// The points where an arc crosses its plane's axis directions.
fn arc_extremes(arc: &kerf_gcode::ArcMove) -> Vec<[f64; 6]> {
    let (a, b, _) = arc.plane.axes();
    let c = arc.center;
    let radius = |p: &Position| (p.0[a] - c[a]).hypot(p.0[b] - c[b]);
    let r = radius(&arc.from).max(radius(&arc.to));
    let angle = |p: &Position| (p.0[b] - c[b]).atan2(p.0[a] - c[a]);
    let tau = std::f64::consts::TAU;
    let (ts, te) = (angle(&arc.from), angle(&arc.to));
    let (lo, mut sweep) = if arc.clockwise {
        (te, ts - te)
    } else {
        (ts, te - ts)
    };
    let mut guard = 0;
    while sweep <= 0.0 && guard < 4 {
        sweep += tau;
        guard += 1;
    }
    let full =
        arc.extra_turns > 0 || (arc.from.0[a] == arc.to.0[a] && arc.from.0[b] == arc.to.0[b]);
    let mut out = Vec::new();
    for k in 0..4 {
        let theta = f64::from(k) * tau / 4.0;
        let mut d = (theta - lo) % tau;
        if d < 0.0 {
            d += tau;
        }
        if full || d <= sweep {
            let mut p = arc.from.0;
            p[a] = c[a] + r * theta.cos();
            p[b] = c[b] + r * theta.sin();
            out.push(p);
        }
    }
    // The helix rises along the normal axis between the two ends.
    out.push(arc.to.0);
    out
}
