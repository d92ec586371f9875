//! `daemon.backend = "grbl"`: kerfd in front of a grbl 1.1 board on
//! `[grbl] port`.
//!
//! Senders talk to kerfd's own grbl server as with the simulated machine:
//! kerfd validates every line with its interpreter (NURBS included), checks
//! the travel, answers `ok`/`error:N`, and its jobs go to the board instead
//! of the realtime loop. Between the two:
//!
//! - [`Board`] owns the one connection to the board, on a thread of its own
//!   (the only thread that touches the port and the only one that publishes
//!   the machine's status): it opens the port (and again, every second, after
//!   the board went away: the last position it knew stays on show), reads
//!   `$$`, `$I`, `$G`, `$#` and the position at connect, polls `?` at 5 Hz
//!   and publishes the board's machine position, state, feed and spindle, and
//!   hands kerfd the board's alarms and `[MSG:]` lines ([`Board::events`]).
//! - A job ([`spawn_job`]) is a thread that takes the moves kerfd queues
//!   ([`GrblFeed`]), converts them for the board (`kerf_grbl::convert`'s
//!   streaming writer: NURBS to checked biarcs within
//!   `grbl.convert_tolerance_mm` as the board executes them with its own
//!   `$12`; kerf's machine coordinates are the board's, written in its work
//!   coordinates), and hands the lines to the board thread, which streams them
//!   with character counting and obeys the job's commands: a hold is `!`, a
//!   resume `~`, an abort (a reset in motion, a travel alarm, kerfd stopping)
//!   a feed hold and, once the board is at rest, a soft reset (a bare reset
//!   in motion is grbl's ALARM:3), a jog's cancel `0x85`, an emergency stop a
//!   reset at once. The job ends when the board has answered every line and
//!   reports Idle (after a `G4 P0.01`, grbl's synchronisation), with the
//!   board's `error:N`, `ALARM:N`, a reset of its own or its loss as the
//!   job's fault.
//! - Overrides reach the board as grbl's own bytes, kept at what kerfd's
//!   senders asked for ([`Board::set_overrides`]), also after the board
//!   reset. Jogs go out as `$J=G53 ...` (grbl's jog, cancelled by 0x85),
//!   homing as `$H`, an unlock as `$X`.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use kerf_config::Config;
use kerf_gcode::{Move, MoveKind};
use kerf_grbl::board::{BoardInfo, ProbeReport};
use kerf_grbl::convert::{ConvertOptions, Writer};
use kerf_grbl::link::{Link, LinkOptions, ProgramLine, SerialLink, open_serial};
use kerf_grbl::{AlarmCode, BoardMessage, MachineState, Overrides, Realtime, Streamer};
use kerf_rt::{
    AlarmCause, BackendError, Control, ExternalJob, HistogramSnapshot, MAX_AXES, Outcome, Report,
    Snapshot,
};
use tracing::{info, warn};

use crate::motion::Feed;

/// How often the board is asked for its status (grbl suggests 5 Hz at most).
const STATUS_INTERVAL: Duration = Duration::from_millis(200);

/// How long the board may say nothing (it answers `?` at once) before it is
/// taken as gone.
const SILENCE: Duration = Duration::from_secs(3);

/// Time between attempts to open a board that is not there.
const REOPEN: Duration = Duration::from_secs(1);

/// Longest wait for a held board to come to rest before it is reset anyway.
const STOP_TIMEOUT: Duration = Duration::from_secs(20);

/// Longest wait for the banner after a reset.
const BANNER_TIMEOUT: Duration = Duration::from_secs(3);

/// Converted lines kept ready for the board thread.
const LINES_AHEAD: usize = 256;

/// What the board said that kerfd's clients should hear.
#[derive(Debug, Clone, PartialEq)]
pub enum BoardEvent {
    /// Connected (again): the board's machine position and state.
    Connected {
        mpos_mm: [f64; 3],
        state: MachineState,
    },
    /// The board went away; the last position it reported.
    Lost {
        why: String,
        last_mpos_mm: Option<[f64; 3]>,
    },
    /// `ALARM:N` outside a job (a job's alarm is its fault).
    Alarm(u8),
    /// The board reports Alarm (locked: homing required at power-up) with
    /// no `ALARM:N` said.
    Locked,
    /// `[MSG:...]`
    Message(String),
    /// A line kerfd sent for itself (`$X`, `$n=v`) was refused.
    Refused { line: String, code: u8 },
}

/// What a job's board thread side reports when it ends.
type JobResult = Result<Report, BackendError>;

/// The board thread's side of a job.
struct JobLink {
    kind: JobKind,
    /// Lines converted and not yet taken by the board thread, each with
    /// whether it ends its move.
    lines: Mutex<VecDeque<(ProgramLine, bool)>>,
    /// The job thread has converted its last move.
    converted: AtomicBool,
    /// Moves whose last line the board has answered.
    acked_moves: AtomicUsize,
    /// The board is busy with this job's motion (not Idle).
    busy: AtomicBool,
    /// The job is over (the board thread has said how).
    over: AtomicBool,
    /// Why converting failed, if it did (the board thread stops the board
    /// for it).
    convert_error: Mutex<Option<String>>,
    result: Mutex<Option<JobResult>>,
    ext: Mutex<Option<ExternalJob>>,
}

/// What a job does on the board.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum JobKind {
    Program,
    Jog,
    /// `$H` or `$H<axis>`.
    Home(Option<char>),
}

struct Shared {
    port: String,
    baud: u32,
    rx_buffer_bytes: usize,
    control: Control,
    stop: AtomicBool,
    state: Mutex<State>,
}

#[derive(Default)]
struct State {
    connected: bool,
    info: Option<BoardInfo>,
    events: VecDeque<BoardEvent>,
    /// Lines kerfd sends for itself when no job runs.
    requests: VecDeque<String>,
    overrides: Overrides,
    job: Option<Arc<JobLink>>,
    /// `[PRB:]` reports so far, and the last.
    probes: u64,
    last_probe: Option<ProbeReport>,
    /// The `ALARM:N` that ended the last job, if one did.
    job_alarm: Option<u8>,
}

/// The grbl board and the thread that owns its port. See the module
/// documentation.
pub struct Board {
    shared: Arc<Shared>,
    thread: Option<JoinHandle<()>>,
}

impl std::fmt::Debug for Board {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Board")
            .field("port", &self.shared.port)
            .finish()
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Board {
    /// Starts the board thread on `[grbl] port` (which must be set); the
    /// board is opened at once, and again whenever it goes away.
    pub fn start(config: &Config, control: Control) -> Result<Self, String> {
        let Some(port) = config.grbl.port.clone() else {
            return Err("daemon.backend = \"grbl\" needs [grbl] port = \"DEVICE\"".into());
        };
        let shared = Arc::new(Shared {
            port,
            baud: config.grbl.baud,
            rx_buffer_bytes: config.grbl.rx_buffer_bytes,
            control,
            stop: AtomicBool::new(false),
            state: Mutex::new(State::default()),
        });
        let run = shared.clone();
        let thread = std::thread::Builder::new()
            .name("kerfd-grbl".into())
            .spawn(move || board_thread(&run))
            .map_err(|e| format!("cannot start the grbl board thread: {e}"))?;
        Ok(Self {
            shared,
            thread: Some(thread),
        })
    }

    pub fn port(&self) -> &str {
        &self.shared.port
    }

    /// True while the board is connected.
    pub fn is_connected(&self) -> bool {
        lock(&self.shared.state).connected
    }

    /// Waits (at most `timeout`) for the board to be connected and read:
    /// kerfd starts from where it stands.
    pub fn wait_connected(&self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if self.is_connected() {
                return true;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        self.is_connected()
    }

    /// What the board said at its last connect (settings, offsets), if it
    /// ever connected.
    pub fn info(&self) -> Option<BoardInfo> {
        lock(&self.shared.state).info.clone()
    }

    /// The board's events since the last call.
    pub fn events(&self) -> Vec<BoardEvent> {
        lock(&self.shared.state).events.drain(..).collect()
    }

    /// Keeps the board's overrides at these (feed, rapid, spindle).
    pub fn set_overrides(&self, overrides: Overrides) {
        lock(&self.shared.state).overrides = overrides;
    }

    /// How many `[PRB:]` reports the board has sent since kerfd started,
    /// and the last one.
    pub fn probe_reports(&self) -> (u64, Option<ProbeReport>) {
        let st = lock(&self.shared.state);
        (st.probes, st.last_probe)
    }

    /// The `ALARM:N` the board raised in the last job (taken).
    pub fn take_job_alarm(&self) -> Option<u8> {
        lock(&self.shared.state).job_alarm.take()
    }

    /// Sends a line of kerfd's own (`$X`, `$n=v`) once no job runs; a
    /// refusal comes back as [`BoardEvent::Refused`].
    pub fn request(&self, line: &str) {
        lock(&self.shared.state)
            .requests
            .push_back(line.to_string());
    }
}

impl Drop for Board {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The daemon's side of a grbl job's move queue.
pub struct GrblFeed {
    moves: Arc<Mutex<VecDeque<Move>>>,
    pushed: AtomicUsize,
    capacity: usize,
    flushed: Arc<AtomicBool>,
    finished: Arc<AtomicBool>,
    link: Arc<JobLink>,
}

impl Feed for GrblFeed {
    fn try_push(&self, mv: Move) -> Result<(), Box<Move>> {
        let mut q = lock(&self.moves);
        if q.len() >= self.capacity {
            return Err(Box::new(mv));
        }
        q.push_back(mv);
        self.pushed.fetch_add(1, Ordering::Relaxed);
        Ok(())
    }
    fn flush(&self) {
        // grbl plans to rest at the end of what it has: nothing to do.
        self.flushed.store(true, Ordering::Relaxed);
    }
    fn finish(&self) {
        self.finished.store(true, Ordering::Release);
    }
    fn queued(&self) -> usize {
        let pushed = self.pushed.load(Ordering::Relaxed);
        let acked = self.link.acked_moves.load(Ordering::Relaxed);
        let busy = usize::from(self.link.busy.load(Ordering::Relaxed));
        pushed.saturating_sub(acked) + busy
    }
    fn capacity(&self) -> usize {
        self.capacity
    }
}

/// Starts a job on the board: its feed (the moves kerfd queues) and the
/// thread that converts them and ends with the job's report. A board that
/// is not connected fails the job at once (kerfd raises its alarm).
pub fn spawn_job(
    board: &Board,
    config: &Config,
    kind: JobKind,
) -> Result<(Box<dyn Feed>, JoinHandle<JobResult>), String> {
    let link = Arc::new(JobLink {
        kind: kind.clone(),
        lines: Mutex::new(VecDeque::new()),
        converted: AtomicBool::new(false),
        acked_moves: AtomicUsize::new(0),
        busy: AtomicBool::new(true),
        over: AtomicBool::new(false),
        convert_error: Mutex::new(None),
        result: Mutex::new(None),
        ext: Mutex::new(None),
    });
    let moves = Arc::new(Mutex::new(VecDeque::new()));
    let finished = Arc::new(AtomicBool::new(false));
    let feed = GrblFeed {
        moves: moves.clone(),
        pushed: AtomicUsize::new(0),
        capacity: config.lookahead_moves.max(2),
        flushed: Arc::new(AtomicBool::new(false)),
        finished: finished.clone(),
        link: link.clone(),
    };
    let shared = board.shared.clone();
    let tolerance_mm = config.grbl.convert_tolerance_mm;
    let thread = std::thread::Builder::new()
        .name("kerfd-grbl-job".into())
        .spawn(move || job_thread(&shared, &link, &moves, &finished, tolerance_mm))
        .map_err(|e| format!("cannot start the job thread: {e}"))?;
    Ok((Box::new(feed), thread))
}

fn job_thread(
    shared: &Shared,
    link: &Arc<JobLink>,
    moves: &Mutex<VecDeque<Move>>,
    finished: &AtomicBool,
    tolerance_mm: f64,
) -> JobResult {
    let started = Instant::now();
    let (info, connected) = {
        let st = lock(&shared.state);
        (st.info.clone(), st.connected)
    };
    let Some(info) = info.filter(|_| connected) else {
        return Err(BackendError::Other(format!(
            "the grbl board on {} is not connected",
            shared.port
        )));
    };
    let status = shared.control.status();
    let ext = shared.control.begin_external(&Snapshot {
        pos_mm: status.pos_mm,
        ..Snapshot::default()
    })?;
    *lock(&link.ext) = Some(ext);
    {
        let mut st = lock(&shared.state);
        if st.job.is_some() || !st.connected {
            drop(st);
            if let Some(ext) = lock(&link.ext).take() {
                ext.end(None);
            }
            return Err(BackendError::Other(format!(
                "the grbl board on {} is not connected",
                shared.port
            )));
        }
        st.job = Some(link.clone());
        st.job_alarm = None;
    }
    let mpos = [status.pos_mm[0], status.pos_mm[1], status.pos_mm[2]];
    let wco = info.wco_mm;
    let options = ConvertOptions {
        tolerance_mm,
        arcs: info.settings.arcs(),
        start_mm: Some(std::array::from_fn(|i| mpos[i] - wco[i])),
        offset_mm: wco,
        tool_change_pause: false,
        ..ConvertOptions::default()
    };
    let mut writer = match Writer::new(&options, "kerfd") {
        Ok(w) => Some(w),
        Err(e) => {
            fail(link, e.to_string());
            None
        }
    };
    let mut out = Vec::new();
    let mut feed_mm_min: Option<f64> = None;
    // Convert until the feed is finished (or the job is over).
    while !link.over.load(Ordering::Acquire) {
        if lock(&link.lines).len() >= LINES_AHEAD {
            std::thread::sleep(Duration::from_millis(2));
            continue;
        }
        let next = lock(moves).pop_front();
        let Some(mv) = next else {
            if finished.load(Ordering::Acquire) && lock(moves).is_empty() {
                break;
            }
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        out.clear();
        let converted = match (&link.kind, writer.as_mut()) {
            (JobKind::Program, Some(w)) => w.push(&mv, &mut out).map_err(|e| e.to_string()),
            (JobKind::Jog, _) => jog_line(&mv, &mut feed_mm_min, &mut out),
            (JobKind::Home(axis), _) => {
                out.push(ProgramLine {
                    text: match axis {
                        Some(a) => format!("$H{a}"),
                        None => "$H".into(),
                    },
                    source_line: 0,
                });
                Ok(())
            }
            (JobKind::Program, None) => Ok(()),
        };
        if let Err(e) = converted {
            fail(link, format!("line {}: {e}", mv.line));
            break;
        }
        let mut lines = lock(&link.lines);
        if out.is_empty() {
            drop(lines);
            link.acked_moves.fetch_add(1, Ordering::Relaxed);
            continue;
        }
        let last = out.len() - 1;
        for (i, l) in out.drain(..).enumerate() {
            lines.push_back((l, i == last));
        }
    }
    link.converted.store(true, Ordering::Release);
    // The board thread ends the job; wait for it (bounded by the board
    // thread's own timeouts: it ends every job when the board goes away).
    loop {
        if let Some(r) = lock(&link.result).take() {
            return r.map(|mut report| {
                report.wall_time_s = started.elapsed().as_secs_f64();
                report
            });
        }
        if shared.stop.load(Ordering::Relaxed) {
            return Err(BackendError::Other("kerfd stopped".into()));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// A jog move as grbl's jog: `$J=G53 G90 X.. Y.. Z.. F..` in machine
/// coordinates.
fn jog_line(mv: &Move, _feed: &mut Option<f64>, out: &mut Vec<ProgramLine>) -> Result<(), String> {
    let MoveKind::Line {
        geometry,
        feed_mm_s,
        ..
    } = &mv.kind
    else {
        return Ok(());
    };
    let to = geometry.to.xyz();
    out.push(ProgramLine {
        text: format!(
            "$J=G53G90X{}Y{}Z{}F{}",
            kerf_grbl::convert::num(to[0], 4),
            kerf_grbl::convert::num(to[1], 4),
            kerf_grbl::convert::num(to[2], 4),
            kerf_grbl::convert::num(feed_mm_s * 60.0, 3)
        ),
        source_line: 0,
    });
    Ok(())
}

/// Ends a job from the converting side (the board thread stops the board).
fn fail(link: &JobLink, why: String) {
    lock(&link.convert_error).get_or_insert(why);
}

/// What a streamed line is.
#[derive(Debug, Clone, PartialEq)]
enum Tag {
    /// A job line: its program line, whether it ends its move, its text.
    Job {
        source_line: u32,
        ends_move: bool,
        text: String,
    },
    /// kerfd's `G4P0.01` at a job's end.
    Sync,
    /// A line kerfd sent for itself.
    Request(String),
}

/// How the board thread is stopping a job.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Stopping {
    /// Feed hold sent; waiting for rest until the deadline.
    Holding { until: Instant },
    /// Reset sent; waiting for the banner until the deadline.
    Resetting { until: Instant },
    /// Jog cancel sent; waiting for Idle.
    Cancelling { until: Instant },
}

/// A job on the board thread.
struct Active {
    link: Arc<JobLink>,
    started: Instant,
    /// A feed hold is out (`!` sent, no `~` since).
    held: bool,
    /// The cycle starts kerfd has seen (each one is a `~`).
    resumes: Option<u32>,
    stopping: Option<Stopping>,
    /// Why the job ends, once known (the board is being stopped for it).
    end: Option<Outcome>,
    sync_sent: bool,
    sync_acked: bool,
    /// Idle reports since everything was answered.
    idle_reports: u32,
    line: u32,
}

/// The board's connection on the board thread.
struct Conn {
    link: SerialLink,
    streamer: Streamer<Tag>,
    next_poll: Instant,
    /// The overrides the board has, as kerfd set them.
    overrides: Overrides,
    /// Re-read `$$`, `$#` once idle (after a reset of the board, a setting).
    stale_info: bool,
    state: MachineState,
    mpos: [f64; 3],
    feed_mm_min: f64,
    spindle_rpm: f64,
    /// An ALARM:N was said since the last connect or unlock.
    alarm_said: bool,
}

fn board_thread(shared: &Shared) {
    let mut conn: Option<Conn> = None;
    let mut next_attempt = Instant::now();
    let mut job: Option<Active> = None;
    let mut last_mpos: Option<[f64; 3]> = None;
    while !shared.stop.load(Ordering::Relaxed) {
        let Some(c) = conn.as_mut() else {
            // No board: every job fails at once; try to open it again.
            if let Some(j) = job.take() {
                finish(
                    shared,
                    j,
                    Outcome::Fault(lost(shared, "not connected")),
                    None,
                );
            }
            if let Some(link) = lock(&shared.state).job.take() {
                end_link(
                    &link,
                    Err(BackendError::Other(format!(
                        "the grbl board on {} is not connected",
                        shared.port
                    ))),
                );
            }
            if Instant::now() >= next_attempt {
                next_attempt = Instant::now() + REOPEN;
                match open(shared) {
                    Ok(c) => {
                        info!(
                            port = %shared.port,
                            "grbl board connected at {:?} ({})",
                            c.mpos,
                            c.state.name()
                        );
                        last_mpos = Some(c.mpos);
                        conn = Some(c);
                    }
                    Err(e) => {
                        if lock(&shared.state).connected {
                            lock(&shared.state).connected = false;
                        }
                        tracing::debug!(port = %shared.port, "grbl board not opened: {e}");
                    }
                }
            } else {
                std::thread::sleep(Duration::from_millis(20));
            }
            continue;
        };
        // A job waits for kerfd's own lines sent before it (an `$X` the
        // board must hear before the job's G-code) to be answered.
        let next_job = || {
            let st = lock(&shared.state);
            if st.requests.is_empty() {
                st.job.clone()
            } else {
                None
            }
        };
        if job.is_none()
            && c.streamer.is_done()
            && let Some(link) = next_job()
        {
            job = Some(Active {
                link,
                started: Instant::now(),
                held: false,
                resumes: None,
                stopping: None,
                end: None,
                sync_sent: false,
                sync_acked: false,
                idle_reports: 0,
                line: 0,
            });
        }
        match serve(shared, c, &mut job) {
            Ok(()) => last_mpos = Some(c.mpos),
            Err(why) => {
                warn!(port = %shared.port, "grbl board lost: {why}");
                {
                    let mut st = lock(&shared.state);
                    st.connected = false;
                    st.events.push_back(BoardEvent::Lost {
                        why: why.clone(),
                        last_mpos_mm: last_mpos,
                    });
                }
                if let Some(j) = job.take() {
                    finish(shared, j, Outcome::Fault(lost(shared, &why)), None);
                }
                conn = None;
                next_attempt = Instant::now() + REOPEN;
            }
        }
    }
    if let Some(j) = job.take() {
        finish(
            shared,
            j,
            Outcome::Fault(BackendError::Other("kerfd stopped".into())),
            None,
        );
    }
}

fn lost(shared: &Shared, why: &str) -> BackendError {
    BackendError::Other(format!(
        "the grbl board on {} went away: {why}",
        shared.port
    ))
}

/// Opens, connects and reads the board; publishes its position.
fn open(shared: &Shared) -> Result<Conn, String> {
    let port = open_serial(&shared.port, shared.baud).map_err(|e| e.to_string())?;
    let mut link = Link::new(
        port,
        LinkOptions {
            banner_timeout: Duration::from_millis(1500),
            stop_timeout: STOP_TIMEOUT,
            ..LinkOptions::default()
        },
    );
    link.connect().map_err(|e| e.to_string())?;
    let info = link.board_info().map_err(|e| e.to_string())?;
    let rx = info
        .rx_buffer_bytes
        .map_or(shared.rx_buffer_bytes, |b| b.min(shared.rx_buffer_bytes));
    let c = Conn {
        link,
        streamer: Streamer::new(rx.max(16)),
        next_poll: Instant::now(),
        overrides: Overrides::default(),
        stale_info: false,
        state: info.state,
        mpos: info.mpos_mm,
        feed_mm_min: 0.0,
        spindle_rpm: 0.0,
        alarm_said: false,
    };
    let mut st = lock(&shared.state);
    st.connected = true;
    st.events.push_back(BoardEvent::Connected {
        mpos_mm: info.mpos_mm,
        state: info.state,
    });
    if info.state == MachineState::Alarm {
        st.events.push_back(BoardEvent::Locked);
    }
    st.info = Some(info);
    drop(st);
    publish(shared, None, &c, 0);
    Ok(c)
}

/// The board's state as the machine's status.
fn publish(shared: &Shared, ext: Option<&ExternalJob>, c: &Conn, line: u32) {
    let mut pos = [0.0; MAX_AXES];
    pos[..3].copy_from_slice(&c.mpos);
    let moving = matches!(
        c.state,
        MachineState::Run | MachineState::Jog | MachineState::Home
    ) || c.state == MachineState::Hold { complete: false };
    let snap = Snapshot {
        pos_mm: pos,
        feed_mm_s: if moving { c.feed_mm_min / 60.0 } else { 0.0 },
        line,
        spindle_rpm: c.spindle_rpm,
        ..Snapshot::default()
    };
    match ext {
        Some(e) => {
            e.publish(&snap);
            e.set_at_rest(matches!(
                c.state,
                MachineState::Hold { complete: true } | MachineState::Door(0)
            ));
        }
        None => {
            shared.control.publish_idle(&snap);
        }
    }
}

/// One pass of the connected board: commands, lines, status, answers.
fn serve(shared: &Shared, c: &mut Conn, job: &mut Option<Active>) -> Result<(), String> {
    let io = |e: kerf_grbl::Error| e.to_string();
    if let Some(j) = job.as_mut() {
        control_job(c, j).map_err(io)?;
    }
    // Overrides, kept where kerfd's senders put them (not while a job is
    // being stopped: the board's reset sets them back itself).
    let want = lock(&shared.state).overrides;
    let stopping = job
        .as_ref()
        .is_some_and(|j| j.stopping.is_some() || j.end.is_some());
    if want != c.overrides && !stopping {
        let bytes = override_bytes(c.overrides, want);
        c.link.write_bytes(&bytes).map_err(io)?;
        c.overrides = want;
    }
    if let Some(j) = job.as_mut() {
        feed_lines(c, j);
    } else if c.streamer.is_done() {
        if c.stale_info && c.state == MachineState::Idle {
            refresh_info(shared, c).map_err(io)?;
        }
        let request = lock(&shared.state).requests.pop_front();
        if let Some(r) = request {
            if r == "$X" {
                c.alarm_said = false;
            }
            if r.starts_with("$1") || r.starts_with('$') && r.contains('=') {
                c.stale_info = true;
            }
            c.streamer.push(&r, Tag::Request(r.clone()));
        }
    }
    while let Some(bytes) = c.streamer.next_to_send().map_err(io)? {
        let bytes = bytes.to_vec();
        c.link.write_bytes(&bytes).map_err(io)?;
        c.streamer.sent();
    }
    if Instant::now() >= c.next_poll {
        c.link.write_bytes(b"?").map_err(io)?;
        c.next_poll = Instant::now() + STATUS_INTERVAL;
    }
    if c.link.silent_for() > SILENCE {
        return Err(format!(
            "it said nothing for {:.1} s",
            SILENCE.as_secs_f64()
        ));
    }
    for _ in 0..64 {
        let Some(msg) = c.link.next_message_or_read().map_err(io)? else {
            break;
        };
        handle(shared, c, job, msg)?;
    }
    if let Some(j) = job.as_mut() {
        let line = j.line;
        let ext = lock(&j.link.ext);
        publish(shared, ext.as_ref(), c, line);
        drop(ext);
        if let Some(outcome) = done(c, j) {
            let j = job.take().expect("the job");
            finish(shared, j, outcome, Some(c));
        }
    } else {
        publish(shared, None, c, 0);
    }
    Ok(())
}

/// Hold, resume, abort, emergency stop: the job's commands on the board.
fn control_job(c: &mut Conn, j: &mut Active) -> kerf_grbl::Result<()> {
    let commands = match lock(&j.link.ext).as_ref() {
        Some(e) => e.commands(),
        None => return Ok(()),
    };
    if j.end.is_none()
        && let Some(why) = lock(&j.link.convert_error).clone()
    {
        // The converting side failed: stop the board for it.
        j.end = Some(Outcome::Fault(BackendError::Other(why)));
    }
    let now = Instant::now();
    if commands.emergency_stop && !matches!(j.stopping, Some(Stopping::Resetting { .. })) {
        c.link.realtime(Realtime::SoftReset)?;
        j.end.get_or_insert(Outcome::EmergencyStop);
        j.stopping = Some(Stopping::Resetting {
            until: now + BANNER_TIMEOUT,
        });
        return Ok(());
    }
    if (commands.abort || j.end.is_some()) && j.stopping.is_none() {
        j.end.get_or_insert(Outcome::Aborted);
        if j.link.kind == JobKind::Jog && c.state == MachineState::Jog {
            c.link.realtime(Realtime::JogCancel)?;
            j.stopping = Some(Stopping::Cancelling {
                until: now + STOP_TIMEOUT,
            });
        } else if matches!(c.state, MachineState::Idle | MachineState::Alarm)
            && c.streamer.in_flight().next().is_none()
        {
            // Nothing moves and nothing is buffered: nothing to stop.
            j.stopping = Some(Stopping::Resetting { until: now });
        } else {
            c.link.realtime(Realtime::FeedHold)?;
            j.held = true;
            j.stopping = Some(Stopping::Holding {
                until: now + STOP_TIMEOUT,
            });
        }
        // Nothing more goes out.
        lock(&j.link.lines).clear();
        return Ok(());
    }
    if j.stopping.is_some() {
        return Ok(());
    }
    let resumed = j.resumes.is_some_and(|r| r != commands.resumes);
    j.resumes = Some(commands.resumes);
    if commands.hold && !j.held {
        c.link.realtime(Realtime::FeedHold)?;
        j.held = true;
    } else if (!commands.hold && j.held) || resumed {
        // A cycle start also ends a pause of the board's own.
        c.link.realtime(Realtime::CycleStart)?;
        j.held = false;
    }
    Ok(())
}

/// Moves converted lines into the streamer (a few ahead of what fits).
fn feed_lines(c: &mut Conn, j: &mut Active) {
    if j.stopping.is_some() || j.end.is_some() {
        return;
    }
    while c.streamer.pending_lines() < 8 {
        let next = lock(&j.link.lines).pop_front();
        let Some((line, ends_move)) = next else { break };
        c.streamer.push(
            &line.text,
            Tag::Job {
                source_line: line.source_line,
                ends_move,
                text: line.text.clone(),
            },
        );
    }
    let converted = j.link.converted.load(Ordering::Acquire) && lock(&j.link.lines).is_empty();
    if converted && !j.sync_sent && c.streamer.is_done() {
        if j.link.kind == JobKind::Jog {
            // grbl refuses G-code while it jogs: the end is Idle.
            j.sync_sent = true;
            j.sync_acked = true;
        } else {
            c.streamer.push("G4P0.01", Tag::Sync);
            j.sync_sent = true;
        }
    }
}

/// One line from the board.
fn handle(
    shared: &Shared,
    c: &mut Conn,
    job: &mut Option<Active>,
    msg: BoardMessage,
) -> Result<(), String> {
    match &msg {
        BoardMessage::Ok | BoardMessage::Error(_) => {
            let answered = match c.streamer.on_message(&msg) {
                Ok(Some(a)) => a,
                Ok(None) => return Ok(()),
                Err(e) => {
                    warn!("grbl board: {e}");
                    return Ok(());
                }
            };
            match (answered.tag, answered.result) {
                (
                    Tag::Job {
                        source_line,
                        ends_move,
                        ..
                    },
                    Ok(()),
                ) => {
                    if let Some(j) = job.as_mut() {
                        if source_line > 0 {
                            j.line = source_line;
                        }
                        if ends_move {
                            j.link.acked_moves.fetch_add(1, Ordering::Relaxed);
                        }
                    }
                }
                (
                    Tag::Job {
                        source_line, text, ..
                    },
                    Err(code),
                ) => {
                    if let Some(j) = job.as_mut()
                        && j.end.is_none()
                    {
                        let what = kerf_grbl::ErrorCode::from_number(code)
                            .map_or("an error grbl 1.1h does not define", |e| e.description());
                        j.end = Some(Outcome::Fault(BackendError::Other(format!(
                            "the grbl board answered error:{code} ({what}) to `{text}` (line {source_line})"
                        ))));
                    }
                }
                (Tag::Sync, Ok(())) => {
                    if let Some(j) = job.as_mut() {
                        j.sync_acked = true;
                        j.idle_reports = 0;
                        c.next_poll = Instant::now();
                    }
                }
                (Tag::Sync, Err(code)) => {
                    if let Some(j) = job.as_mut() {
                        j.end
                            .get_or_insert(Outcome::Fault(BackendError::Other(format!(
                                "the grbl board answered error:{code} to kerfd's G4 P0.01"
                            ))));
                    }
                }
                (Tag::Request(_), Ok(())) => {}
                (Tag::Request(line), Err(code)) => {
                    lock(&shared.state)
                        .events
                        .push_back(BoardEvent::Refused { line, code });
                }
            }
        }
        BoardMessage::Status(r) => {
            let wco = c.link.last_wco();
            c.mpos = kerf_grbl::board::machine_position(r, wco, c.link.reports_inches());
            let scale = if c.link.reports_inches() { 25.4 } else { 1.0 };
            c.feed_mm_min = r.feed_mm_min * scale;
            c.spindle_rpm = r.spindle_rpm.unwrap_or(0.0);
            let was = c.state;
            c.state = r.state;
            if let Some(w) = r.wco_mm
                && let Some(info) = lock(&shared.state).info.as_mut()
            {
                info.wco_mm = w.map(|v| v * scale);
            }
            if let Some(j) = job.as_mut() {
                j.link.busy.store(
                    !matches!(r.state, MachineState::Idle | MachineState::Alarm),
                    Ordering::Relaxed,
                );
                if r.state == MachineState::Idle && c.streamer.is_done() && j.sync_acked {
                    j.idle_reports += 1;
                }
                if let Some(Stopping::Holding { .. }) = j.stopping
                    && matches!(
                        r.state,
                        MachineState::Hold { complete: true }
                            | MachineState::Idle
                            | MachineState::Alarm
                            | MachineState::Door(0)
                    )
                {
                    reset(c, j).map_err(|e| e.to_string())?;
                }
                if let Some(Stopping::Cancelling { .. }) = j.stopping
                    && r.state == MachineState::Idle
                {
                    // The jog is cancelled and its buffer flushed.
                    c.streamer.clear();
                    j.stopping = None;
                    j.sync_sent = true;
                    j.sync_acked = true;
                    j.idle_reports = 2;
                }
            } else if r.state == MachineState::Alarm && was != MachineState::Alarm && !c.alarm_said
            {
                lock(&shared.state).events.push_back(BoardEvent::Locked);
            }
        }
        BoardMessage::Alarm(n) => {
            c.alarm_said = true;
            c.state = MachineState::Alarm;
            match job.as_mut() {
                Some(j) => {
                    if !matches!(j.stopping, Some(Stopping::Resetting { .. })) {
                        let code = AlarmCode::from_number(*n);
                        let what =
                            code.map_or("an alarm grbl 1.1h does not define", |a| a.description());
                        let fault = if *n == 2 {
                            BackendError::Other(format!(
                                "the grbl board raised ALARM:2 ({what}): a target outside its soft limits"
                            ))
                        } else {
                            BackendError::Other(format!("the grbl board raised ALARM:{n} ({what})"))
                        };
                        if j.end.is_none() {
                            lock(&shared.state).job_alarm = Some(*n);
                        }
                        j.end.get_or_insert(Outcome::Fault(fault));
                        // grbl flushes its buffers in an alarm: nothing will be answered.
                        c.streamer.clear();
                        j.stopping = Some(Stopping::Resetting {
                            until: Instant::now(),
                        });
                    }
                }
                None => lock(&shared.state).events.push_back(BoardEvent::Alarm(*n)),
            }
        }
        BoardMessage::Welcome { .. } => {
            // The board reset: its buffers are empty, its overrides at 100 %,
            // its offsets perhaps changed.
            c.streamer.clear();
            c.overrides = Overrides::default();
            c.stale_info = true;
            if let Some(j) = job.as_mut() {
                match j.stopping {
                    Some(Stopping::Resetting { .. }) => {
                        j.stopping = None;
                        j.sync_sent = true;
                        j.sync_acked = true;
                        j.idle_reports = 2;
                    }
                    _ => {
                        j.end.get_or_insert(Outcome::Fault(BackendError::Other(
                            "the grbl board reset itself during the job".into(),
                        )));
                        j.stopping = None;
                        j.sync_sent = true;
                        j.sync_acked = true;
                        j.idle_reports = 2;
                    }
                }
            }
        }
        BoardMessage::Feedback { tag, body } if tag == "PRB" => {
            match ProbeReport::parse(body, c.link.reports_inches()) {
                Some(p) => {
                    let mut st = lock(&shared.state);
                    st.probes += 1;
                    st.last_probe = Some(p);
                }
                None => warn!("grbl board: unreadable probe report [PRB:{body}]"),
            }
        }
        BoardMessage::Message(m) => {
            lock(&shared.state)
                .events
                .push_back(BoardEvent::Message(m.clone()));
        }
        _ => {}
    }
    Ok(())
}

/// The stop's second half: the reset, once the board is at rest (or the
/// wait is over).
fn reset(c: &mut Conn, j: &mut Active) -> kerf_grbl::Result<()> {
    c.link.realtime(Realtime::SoftReset)?;
    j.stopping = Some(Stopping::Resetting {
        until: Instant::now() + BANNER_TIMEOUT,
    });
    Ok(())
}

/// Whether the job is over, and how.
fn done(c: &mut Conn, j: &mut Active) -> Option<Outcome> {
    let now = Instant::now();
    match j.stopping {
        Some(Stopping::Holding { until }) if now >= until => {
            warn!("the grbl board did not come to rest in a hold: resetting it in motion");
            if reset(c, j).is_err() {
                return j.end.take();
            }
            None
        }
        Some(Stopping::Resetting { until }) if now >= until => {
            j.stopping = None;
            j.end.take().or(Some(Outcome::Aborted))
        }
        Some(Stopping::Cancelling { until }) if now >= until => {
            j.stopping = None;
            j.end.take().or(Some(Outcome::Aborted))
        }
        Some(_) => None,
        None if j.idle_reports >= 2 && c.streamer.is_done() => {
            Some(j.end.take().unwrap_or(Outcome::Completed))
        }
        None => None,
    }
}

/// Ends a job: publishes where the board is, releases the machine, hands
/// the report to the job thread.
fn finish(shared: &Shared, j: Active, outcome: Outcome, c: Option<&Conn>) {
    j.link.over.store(true, Ordering::Release);
    j.link.busy.store(false, Ordering::Relaxed);
    lock(&j.link.lines).clear();
    let ext = lock(&j.link.ext).take();
    if let (Some(e), Some(c)) = (&ext, c) {
        publish(shared, Some(e), c, j.line);
    }
    let alarm = match &outcome {
        Outcome::Completed => None,
        Outcome::Aborted => Some(AlarmCause::Abort),
        Outcome::EmergencyStop => Some(AlarmCause::EmergencyStop),
        Outcome::Fault(_) | Outcome::Underrun { .. } => Some(AlarmCause::Backend),
    };
    if let Some(e) = ext {
        e.end(alarm);
    }
    {
        let mut st = lock(&shared.state);
        if st.job.as_ref().is_some_and(|l| Arc::ptr_eq(l, &j.link)) {
            st.job = None;
        }
    }
    let status = shared.control.status();
    let elapsed = j.started.elapsed().as_secs_f64();
    end_link(
        &j.link,
        Ok(report(outcome, j.line, elapsed, status.counters)),
    );
}

/// Gives the job thread its result; a job the board thread never took
/// gets its machine back too.
fn end_link(link: &JobLink, result: JobResult) {
    link.over.store(true, Ordering::Release);
    if let Some(ext) = lock(&link.ext).take() {
        ext.end(Some(AlarmCause::Backend));
    }
    *lock(&link.result) = Some(result);
}

fn report(outcome: Outcome, line: u32, elapsed_s: f64, counters: kerf_rt::Counters) -> Report {
    Report {
        outcome,
        last: None,
        line,
        program_time_s: elapsed_s,
        wall_time_s: elapsed_s,
        counters,
        lateness: HistogramSnapshot::default(),
        compute: HistogramSnapshot::default(),
        warnings: Vec::new(),
        backend_summary: String::new(),
    }
}

/// Reads the board's settings and offsets again (after its reset, a
/// setting written).
fn refresh_info(shared: &Shared, c: &mut Conn) -> kerf_grbl::Result<()> {
    c.stale_info = false;
    let info = c.link.board_info()?;
    c.mpos = info.mpos_mm;
    c.state = info.state;
    lock(&shared.state).info = Some(info);
    Ok(())
}

/// grbl's override bytes that take the board from `have` to `want`.
fn override_bytes(have: Overrides, want: Overrides) -> Vec<u8> {
    let mut out = Vec::new();
    if have.feed_pct != want.feed_pct {
        out.push(Realtime::FeedOvrReset.byte());
        steps(
            &mut out,
            i32::from(want.feed_pct) - 100,
            [
                Realtime::FeedOvrCoarsePlus,
                Realtime::FeedOvrCoarseMinus,
                Realtime::FeedOvrFinePlus,
                Realtime::FeedOvrFineMinus,
            ],
        );
    }
    if have.rapid_pct != want.rapid_pct {
        out.push(
            match want.rapid_pct {
                p if p <= 25 => Realtime::RapidOvrLow,
                p if p <= 50 => Realtime::RapidOvrMedium,
                _ => Realtime::RapidOvrReset,
            }
            .byte(),
        );
    }
    if have.spindle_pct != want.spindle_pct {
        out.push(Realtime::SpindleOvrReset.byte());
        steps(
            &mut out,
            i32::from(want.spindle_pct) - 100,
            [
                Realtime::SpindleOvrCoarsePlus,
                Realtime::SpindleOvrCoarseMinus,
                Realtime::SpindleOvrFinePlus,
                Realtime::SpindleOvrFineMinus,
            ],
        );
    }
    out
}

/// `delta` percent in steps of 10, then 1: [+10, -10, +1, -1].
fn steps(out: &mut Vec<u8>, delta: i32, bytes: [Realtime; 4]) {
    let (coarse, fine) = (delta / 10, delta % 10);
    for _ in 0..coarse.unsigned_abs() {
        out.push(bytes[if coarse > 0 { 0 } else { 1 }].byte());
    }
    for _ in 0..fine.unsigned_abs() {
        out.push(bytes[if fine > 0 { 2 } else { 3 }].byte());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_go_out_as_grbls_own_bytes() {
        let have = Overrides::default();
        let want = Overrides {
            feed_pct: 137,
            rapid_pct: 25,
            spindle_pct: 80,
        };
        let bytes = override_bytes(have, want);
        let mut board = Overrides::default();
        for b in &bytes {
            board.apply(Realtime::from_byte(*b).unwrap());
        }
        assert_eq!(board, want);
        assert!(override_bytes(want, want).is_empty());
    }
}
