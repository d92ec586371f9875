//! Running a job: a motion source, a backend, and (for wall-clock backends) the
//! realtime loop between them.
//!
//! [`run_job`] dispatches on [`Backend::pacing`]:
//!
//! - [`Pacing::WallClock`]: two threads. The producer (SCHED_FIFO one below
//!   the loop where the loop has a priority, so a loaded machine cannot
//!   starve it) calls the source and hands its items to a lock-free ring
//!   (rtrb) a batch at a time, keeping at most `lead_s / period_s` samples
//!   queued; before each batch it publishes the batch's braking tail
//!   ([`MotionSource::braking_tail`]: the stop along the path from the
//!   batch's last sample) on a second ring, so the ring only ever runs dry
//!   where a tail begins. The loop thread sleeps to absolute deadlines
//!   (`start + k * period`, CLOCK_MONOTONIC, TIMER_ABSTIME), so a late
//!   wake-up never delays the following ones, pops the events up to the next
//!   sample and executes that sample, and wakes the producer when the ring
//!   runs low. An empty ring while the source runs is an underrun: at rest
//!   the loop executes the last position again and goes on; in motion it
//!   plays the tail (braking within every limit), counts it and ends the job
//!   as [`Outcome::Underrun`] (a source without a tail stops dead there,
//!   counted as a dead stop). A loop that is itself late (the machine stalled
//!   it) and finds the ring empty while catching up slips its schedule to now
//!   instead. In its hot path the loop allocates nothing, takes no lock and
//!   logs nothing; it publishes counters and the status through atomics
//!   ([`Control`]).
//! - [`Pacing::AsFastAsPossible`] and [`Pacing::OwnClock`]: one thread calls the
//!   source and the backend in turn (the backend paces itself, or not at all).
//!
//! A job is refused before it moves when the machine is in alarm or busy, or
//! the backend does not start. Once moving, it ends with a [`Report`] whose
//! [`Outcome`] says how.

use std::sync::atomic::{
    AtomicBool, AtomicU64, Ordering::Acquire, Ordering::Relaxed, Ordering::Release,
};
use std::time::{Duration, Instant};

use rtrb::RingBuffer;

use crate::backend::{Backend, BackendError, Event, MAX_AXES, Pacing, Sample, Setup};
use crate::control::{AlarmCause, Control, Counters, Snapshot};
use crate::os;
use crate::source::{Item, MotionSource};
use crate::stats::HistogramSnapshot;

/// Ring slots kept beyond the lead for the events between samples.
const EVENT_SLACK: usize = 256;

/// The realtime loop's settings (`period_s` and `[realtime]` in the config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    pub period_s: f64,
    /// Seconds of motion the producer keeps queued ahead of the loop.
    pub lead_s: f64,
    /// SCHED_FIFO priority for the loop thread; 0 leaves the scheduler alone.
    pub fifo_priority: i32,
    pub lock_memory: bool,
    /// The loop sleeps until this long before each deadline, then spins on the
    /// clock: wake-up latency traded for CPU time. 0 sleeps all the way.
    pub spin_s: f64,
    /// The producer asks for SCHED_FIFO one below the loop (when the loop has
    /// a priority). Off only to measure what it buys (`underrun_bench`).
    pub producer_fifo: bool,
}

impl LoopConfig {
    pub fn from_config(c: &kerf_config::Config) -> Self {
        Self {
            period_s: c.period_s,
            lead_s: c.realtime.lead_s,
            fifo_priority: c.realtime.fifo_priority,
            lock_memory: c.realtime.lock_memory,
            spin_s: 0.0,
            producer_fifo: true,
        }
    }

    fn period_ns(&self) -> u64 {
        ((self.period_s * 1e9).round() as u64).max(1)
    }

    fn lead_samples(&self) -> u64 {
        ((self.lead_s / self.period_s).ceil() as u64).max(1)
    }
}

/// How a job ended.
#[derive(Debug)]
pub enum Outcome {
    /// The source ended normally; every sample was executed.
    Completed,
    /// The operator aborted; the source brought the machine to rest. Alarm.
    Aborted,
    /// Stopped at once by [`Control::emergency_stop`]. Alarm.
    EmergencyStop,
    /// The backend or the source failed; the machine stopped at the last
    /// executed sample (braked along the path first when the source failed
    /// at speed and could say how). Alarm.
    Fault(BackendError),
    /// The producer fell behind and the ring ran dry with the machine moving
    /// at `line`: the loop braked along the path on the source's braking
    /// tail (or, for a source without one, stopped dead; see
    /// [`Counters::dead_stops`]). Alarm.
    Underrun { line: u32 },
}

impl Outcome {
    pub fn is_completed(&self) -> bool {
        matches!(self, Outcome::Completed)
    }
}

impl std::fmt::Display for Outcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Outcome::Completed => f.write_str("completed"),
            Outcome::Aborted => f.write_str("aborted"),
            Outcome::EmergencyStop => f.write_str("emergency stop"),
            Outcome::Fault(e) => write!(f, "fault: {e}"),
            Outcome::Underrun { line } => write!(
                f,
                "stopped: underrun at line {line} (the motion was not computed in time; \
                 the machine braked to rest)"
            ),
        }
    }
}

/// What a job did.
#[derive(Debug)]
pub struct Report {
    pub outcome: Outcome,
    /// The last sample the backend executed: where the machine stopped.
    pub last: Option<Sample>,
    /// The source line executing at the end (0 if none).
    pub line: u32,
    /// Time of the motion executed: the last sample's `t_s`, seconds.
    pub program_time_s: f64,
    /// Wall-clock time from the first sample to the end, seconds.
    pub wall_time_s: f64,
    pub counters: Counters,
    /// Lateness of the loop's wake-ups (empty unless the loop ran).
    pub lateness: HistogramSnapshot,
    /// Time spent in each `MotionSource::next` call.
    pub compute: HistogramSnapshot,
    /// What the system refused (SCHED_FIFO, mlockall); the job ran anyway.
    pub warnings: Vec<String>,
    /// The backend's closing summary ([`Backend::finish`]).
    pub backend_summary: String,
}

/// Runs `source` into `backend` on the machine `control`, from `setup.start_mm`.
///
/// Errors before motion (alarm, busy, backend start) are `Err`; anything after
/// the first sample is in the report's outcome. The backend's `finish` is
/// called once the backend has started, whatever the outcome.
pub fn run_job<S, B>(
    source: &mut S,
    backend: &mut B,
    setup: &Setup,
    cfg: &LoopConfig,
    control: &Control,
) -> Result<Report, BackendError>
where
    S: MotionSource + ?Sized,
    B: Backend + ?Sized,
{
    for (key, value) in [("loop period_s", cfg.period_s), ("loop lead_s", cfg.lead_s)] {
        if !(value.is_finite() && value > 0.0) {
            return Err(BackendError::Setting {
                key,
                value,
                expected: "positive",
            });
        }
    }
    if (setup.period_s - cfg.period_s).abs() > 1e-12 * cfg.period_s {
        return Err(BackendError::Period {
            job_s: setup.period_s,
            loop_s: cfg.period_s,
        });
    }
    control.begin_job(&Snapshot {
        pos_mm: setup.start_mm,
        ..Snapshot::default()
    })?;
    let mut guard = EndJob {
        control,
        alarm: None,
    };
    backend.start(setup)?;
    let mut end = match backend.pacing() {
        Pacing::WallClock => realtime(source, backend, setup, cfg, control),
        Pacing::AsFastAsPossible | Pacing::OwnClock => inline(source, backend, setup, control),
    };
    match backend.finish() {
        Ok(summary) => end.backend_summary = summary,
        Err(e) => {
            if end.outcome.is_completed() {
                end.outcome = Outcome::Fault(e);
            }
        }
    }
    guard.alarm = alarm_of(&end.outcome);
    drop(guard);
    let counters = control.counters();
    Ok(Report {
        outcome: end.outcome,
        last: end.last,
        line: end.line,
        program_time_s: end.last.map_or(0.0, |s| s.t_s),
        wall_time_s: end.wall_time_s,
        counters,
        lateness: control.lateness_histogram(),
        compute: control.compute_histogram(),
        warnings: end.warnings,
        backend_summary: end.backend_summary,
    })
}

/// Releases the machine even if a backend or a source panics.
struct EndJob<'a> {
    control: &'a Control,
    alarm: Option<AlarmCause>,
}

impl Drop for EndJob<'_> {
    fn drop(&mut self) {
        let alarm = if std::thread::panicking() {
            Some(AlarmCause::Backend)
        } else {
            self.alarm
        };
        self.control.end_job(alarm);
    }
}

fn alarm_of(o: &Outcome) -> Option<AlarmCause> {
    match o {
        Outcome::Completed => None,
        Outcome::Aborted => Some(AlarmCause::Abort),
        Outcome::EmergencyStop => Some(AlarmCause::EmergencyStop),
        Outcome::Fault(BackendError::Travel { .. }) => Some(AlarmCause::Travel),
        Outcome::Fault(e) if e.is_source() => Some(AlarmCause::Source),
        Outcome::Fault(_) => Some(AlarmCause::Backend),
        Outcome::Underrun { .. } => Some(AlarmCause::Underrun),
    }
}

struct End {
    outcome: Outcome,
    last: Option<Sample>,
    line: u32,
    wall_time_s: f64,
    warnings: Vec<String>,
    backend_summary: String,
}

/// The executing side, shared by both pacings: applies items to the backend and
/// keeps the status.
struct Executor<'a, B: ?Sized> {
    backend: &'a mut B,
    control: &'a Control,
    axes: usize,
    snap: Snapshot,
    /// The last executed sample (the start position before the first).
    last: Sample,
    executed_any: bool,
    /// The source's `Held` mark was executed since the last sample that moved.
    held: bool,
}

impl<'a, B: Backend + ?Sized> Executor<'a, B> {
    fn new(backend: &'a mut B, control: &'a Control, setup: &Setup) -> Self {
        Self {
            backend,
            control,
            axes: setup.axes.len().min(MAX_AXES),
            snap: Snapshot {
                pos_mm: setup.start_mm,
                ..Snapshot::default()
            },
            last: Sample {
                t_s: -setup.period_s,
                pos_mm: setup.start_mm,
            },
            executed_any: false,
            held: false,
        }
    }

    fn event(&mut self, e: &Event) -> Result<(), BackendError> {
        self.backend.event(e)?;
        match *e {
            Event::Line(n) => self.snap.line = n,
            Event::Spindle { rpm } => self.snap.spindle_rpm = rpm,
            Event::Coolant { mist, flood } => {
                self.snap.mist = mist;
                self.snap.flood = flood;
            }
            Event::ToolChange { tool } => self.snap.tool = tool,
            Event::Output {
                index,
                value,
                analog: false,
            } if index < crate::control::REPORTED_DIGITAL_OUTPUTS => {
                let bit = 1u64 << index;
                if value != 0.0 {
                    self.snap.digital_outputs |= bit;
                } else {
                    self.snap.digital_outputs &= !bit;
                }
            }
            Event::Output { .. } => {}
        }
        Ok(())
    }

    fn held_mark(&mut self) {
        self.held = true;
    }

    fn sample(&mut self, s: &Sample) -> Result<(), BackendError> {
        self.backend.execute(s)?;
        let dt = s.t_s - self.last.t_s;
        let inv_dt = if dt > 0.0 { 1.0 / dt } else { 0.0 };
        let mut speed2 = 0.0;
        let mut moved = false;
        for i in 0..self.axes {
            let d = s.pos_mm[i] - self.last.pos_mm[i];
            moved |= d != 0.0;
            let v = d * inv_dt;
            self.snap.vel_mm_s[i] = v;
            speed2 += v * v;
        }
        self.snap.feed_mm_s = speed2.sqrt();
        self.snap.pos_mm = s.pos_mm;
        self.snap.t_s = s.t_s;
        if moved {
            self.held = false;
        }
        self.control.set_at_rest(self.held && !moved);
        self.control.publish(&self.snap);
        self.last = *s;
        self.executed_any = true;
        self.control.shared().samples.fetch_add(1, Relaxed);
        Ok(())
    }

    fn last(&self) -> Option<Sample> {
        self.executed_any.then_some(self.last)
    }

    fn end(&self, outcome: Outcome, started: Option<Instant>, warnings: Vec<String>) -> End {
        End {
            outcome,
            last: self.last(),
            line: self.snap.line,
            wall_time_s: started.map_or(0.0, |s| s.elapsed().as_secs_f64()),
            warnings,
            backend_summary: String::new(),
        }
    }
}

fn inline<S, B>(source: &mut S, backend: &mut B, setup: &Setup, control: &Control) -> End
where
    S: MotionSource + ?Sized,
    B: Backend + ?Sized,
{
    let started = Instant::now();
    let mut ex = Executor::new(backend, control, setup);
    let compute = &control.shared().compute;
    let outcome = loop {
        if control.estop_requested() {
            break Outcome::EmergencyStop;
        }
        let cmd = control.commands();
        let t0 = os::now_ns();
        let item = source.next(&cmd);
        compute.record(os::now_ns().saturating_sub(t0));
        let r = match item {
            Ok(Some(Item::Sample(s))) => ex.sample(&s),
            Ok(Some(Item::Event(e))) => ex.event(&e),
            Ok(Some(Item::Held)) => {
                ex.held_mark();
                Ok(())
            }
            Ok(None) if cmd.emergency_stop => break Outcome::EmergencyStop,
            Ok(None) if cmd.abort => break Outcome::Aborted,
            Ok(None) => break Outcome::Completed,
            Err(e) => Err(e.into()),
        };
        if let Err(e) = r {
            break Outcome::Fault(e);
        }
    };
    ex.end(outcome, Some(started), Vec::new())
}

/// What the two threads of a real-time job share besides the rings.
struct JobShared {
    /// Source samples the loop has taken from the ring (the producer keeps
    /// `pushed - consumed` below the lead).
    consumed: AtomicU64,
    /// The producer has queued the lead (or finished): the loop may start its clock.
    primed: AtomicBool,
    /// The producer will push nothing more (set after its last push).
    producer_done: AtomicBool,
    /// The loop has stopped: the producer should stop too.
    loop_done: AtomicBool,
    /// The source failed (set before `producer_done`): the stream may end
    /// in motion, and the loop brakes on the tail.
    source_failed: AtomicBool,
}

/// The stop the loop makes if the ring runs dry after source sample
/// `after` (the count of source samples before it): the source's samples of
/// a feed hold begun there ([`MotionSource::braking_tail`]).
struct Tail {
    after: u64,
    /// False when the source could not tell (the loop then stops dead).
    valid: bool,
    samples: Vec<Sample>,
}

/// Tails in flight from the producer to the loop, and back for reuse (the
/// loop frees nothing). The producer makes a new one only when none has come
/// back, so at most `TAILS + 2` exist and the way back never fills.
const TAILS: usize = 16;

/// Longest braking tail, periods (the source says it cannot brake within it).
const MAX_TAIL: usize = 200_000;

/// How the producer ended.
enum ProducerEnd {
    /// The source returned `Ok(None)` under these commands.
    Finished { aborted: bool, estop: bool },
    /// The source failed with this.
    SourceError(BackendError),
    /// The loop stopped first.
    LoopStopped,
}

fn realtime<S, B>(
    source: &mut S,
    backend: &mut B,
    setup: &Setup,
    cfg: &LoopConfig,
    control: &Control,
) -> End
where
    S: MotionSource + ?Sized,
    B: Backend + ?Sized,
{
    let lead = cfg.lead_samples();
    let (producer, consumer) = RingBuffer::<Item>::new(lead as usize + EVENT_SLACK);
    let (tails_tx, tails_rx) = RingBuffer::<Tail>::new(TAILS);
    let (spent_tx, spent_rx) = RingBuffer::<Tail>::new(TAILS + 4);
    let shared = JobShared {
        consumed: AtomicU64::new(0),
        primed: AtomicBool::new(false),
        producer_done: AtomicBool::new(false),
        loop_done: AtomicBool::new(false),
        source_failed: AtomicBool::new(false),
    };
    // The producer naps between fills (a quarter of the lead, at most 10 ms)
    // unless the loop wakes it because the ring runs low.
    let nap = Duration::from_secs_f64((cfg.lead_s / 4.0).clamp(cfg.period_s.min(0.001), 0.01));
    let failed = |e: std::io::Error| End {
        outcome: Outcome::Fault(BackendError::Io(e)),
        last: None,
        line: 0,
        wall_time_s: 0.0,
        warnings: Vec::new(),
        backend_summary: String::new(),
    };
    std::thread::scope(|scope| {
        let sh = &shared;
        let prod = std::thread::Builder::new()
            .name("kerf-producer".into())
            .spawn_scoped(scope, move || {
                let mut p = Producer {
                    ring: producer,
                    tails: tails_tx,
                    spent: spent_rx,
                    control,
                    sh,
                    lead,
                    nap,
                    staged: Vec::with_capacity(lead as usize + EVENT_SLACK),
                    carry: Vec::new(),
                    pushed: 0,
                };
                let warnings = producer_priority(cfg);
                (p.run(source), warnings)
            });
        let prod = match prod {
            Ok(p) => p,
            Err(e) => return failed(e),
        };
        let wake = prod.thread().clone();
        let looped = std::thread::Builder::new()
            .name("kerf-rt".into())
            .spawn_scoped(scope, move || {
                let rings = LoopRings {
                    ring: consumer,
                    tails: tails_rx,
                    spent: spent_tx,
                    wake,
                };
                rt_loop(rings, backend, setup, cfg, control, sh)
            });
        let mut end = match looped {
            Ok(h) => match h.join() {
                Ok(end) => end,
                Err(p) => std::panic::resume_unwind(p),
            },
            Err(e) => {
                shared.loop_done.store(true, Release);
                prod.thread().unpark();
                failed(e)
            }
        };
        prod.thread().unpark();
        let (produced, warnings) = match prod.join() {
            Ok(p) => p,
            Err(p) => std::panic::resume_unwind(p),
        };
        end.warnings.extend(warnings);
        // The loop reports `Completed` when it drained the ring; the producer says why it ended.
        if end.outcome.is_completed() {
            end.outcome = match produced {
                ProducerEnd::Finished { estop: true, .. } => Outcome::EmergencyStop,
                ProducerEnd::Finished { aborted: true, .. } => Outcome::Aborted,
                ProducerEnd::Finished { .. } | ProducerEnd::LoopStopped => Outcome::Completed,
                ProducerEnd::SourceError(e) => Outcome::Fault(e),
            };
        } else if let (Outcome::Underrun { .. }, ProducerEnd::SourceError(e)) =
            (&end.outcome, produced)
        {
            // The source failed while moving; the loop braked on its tail.
            end.outcome = Outcome::Fault(e);
        }
        end
    })
}

/// SCHED_FIFO for the producer one step below the loop, so that a busy
/// machine (a build, other jobs) cannot starve it while the loop waits;
/// nothing when the loop runs at normal priority.
fn producer_priority(cfg: &LoopConfig) -> Vec<String> {
    if cfg.fifo_priority <= 1 || !cfg.producer_fifo {
        return Vec::new();
    }
    let priority = cfg.fifo_priority - 1;
    match os::set_fifo(priority) {
        Ok(()) => Vec::new(),
        Err(e) => vec![format!(
            "SCHED_FIFO at priority {priority} refused for the producer ({e}): under load it may fall behind the loop"
        )],
    }
}

/// Sets a flag however a thread ends (a panicking source or backend included).
struct Done<'a>(&'a AtomicBool);

impl Drop for Done<'_> {
    fn drop(&mut self) {
        self.0.store(true, Release);
    }
}

/// The producer thread: calls the source, and hands its items to the loop a
/// chunk at a time, each chunk after the braking tail from its end.
struct Producer<'a> {
    ring: rtrb::Producer<Item>,
    tails: rtrb::Producer<Tail>,
    spent: rtrb::Consumer<Tail>,
    control: &'a Control,
    sh: &'a JobShared,
    lead: u64,
    nap: Duration,
    /// The chunk being made.
    staged: Vec<Item>,
    /// Items staged after a chunk's last sample, for the next chunk.
    carry: Vec<Item>,
    /// Source samples pushed into the ring.
    pushed: u64,
}

impl Producer<'_> {
    fn run<S: MotionSource + ?Sized>(&mut self, source: &mut S) -> ProducerEnd {
        let _done = Done(&self.sh.producer_done);
        loop {
            if self.sh.loop_done.load(Acquire) {
                return ProducerEnd::LoopStopped;
            }
            let queued = self.pushed.saturating_sub(self.sh.consumed.load(Acquire));
            let room = self.lead.saturating_sub(queued);
            if room > 0 && !self.tails.is_full() {
                let end = self.chunk(source, room);
                if let Some(ProducerEnd::SourceError(_)) = end {
                    self.sh.source_failed.store(true, Release);
                }
                self.commit();
                if let Some(end) = end {
                    return end;
                }
            }
            self.sh.primed.store(true, Release);
            if self.sh.loop_done.load(Acquire) {
                return ProducerEnd::LoopStopped;
            }
            std::thread::park_timeout(self.nap);
        }
    }

    /// Stages up to `room` samples (and the items between them), ending on a
    /// sample, then publishes the braking tail from that sample; `Some` when
    /// the source ended (what was staged before still goes to the loop).
    fn chunk<S: MotionSource + ?Sized>(
        &mut self,
        source: &mut S,
        room: u64,
    ) -> Option<ProducerEnd> {
        let compute = &self.control.shared().compute;
        let slots = self.ring.slots();
        self.staged.clear();
        self.staged.append(&mut self.carry);
        let mut samples = 0;
        let mut end = None;
        while samples < room && self.staged.len() < slots {
            let cmd = self.control.commands();
            let t0 = os::now_ns();
            let item = source.next(&cmd);
            compute.record(os::now_ns().saturating_sub(t0));
            match item {
                Ok(Some(item)) => {
                    if matches!(item, Item::Sample(_)) {
                        samples += 1;
                    }
                    self.staged.push(item);
                }
                Ok(None) => {
                    end = Some(ProducerEnd::Finished {
                        aborted: cmd.abort,
                        estop: cmd.emergency_stop,
                    });
                    break;
                }
                Err(e) => {
                    end = Some(ProducerEnd::SourceError(e.into()));
                    break;
                }
            }
        }
        // Items after the last sample wait for the next chunk (the ring ran
        // out of slots for events): a chunk ends where its tail begins.
        if end.is_none()
            && let Some(k) = self
                .staged
                .iter()
                .rposition(|i| matches!(i, Item::Sample(_)))
        {
            self.carry.extend(self.staged.drain(k + 1..));
        }
        if samples > 0 {
            let mut tail = self.spent.pop().unwrap_or_else(|_| Tail {
                after: 0,
                valid: false,
                samples: Vec::new(),
            });
            tail.after = self.pushed + samples;
            tail.valid = source.braking_tail(MAX_TAIL, &mut tail.samples);
            // Cannot fail: `run` checked there is room, and this is the only producer.
            let _ = self.tails.push(tail);
        }
        end
    }

    /// Hands the staged items to the loop at once: the loop never sees part
    /// of a chunk, so the ring only runs dry where a tail begins.
    fn commit(&mut self) {
        let n = self.staged.len();
        if n == 0 {
            return;
        }
        let samples = self
            .staged
            .iter()
            .filter(|i| matches!(i, Item::Sample(_)))
            .count() as u64;
        match self.ring.write_chunk_uninit(n) {
            Ok(chunk) => {
                chunk.fill_from_iter(self.staged.drain(..));
            }
            // Cannot happen: the chunk was sized to the free slots.
            Err(_) => {
                for item in self.staged.drain(..) {
                    let _ = self.ring.push(item);
                }
            }
        }
        self.pushed += samples;
    }
}

/// The loop's ends of the rings, and the producer to wake.
struct LoopRings {
    ring: rtrb::Consumer<Item>,
    tails: rtrb::Consumer<Tail>,
    spent: rtrb::Producer<Tail>,
    wake: std::thread::Thread,
}

fn rt_loop<B: Backend + ?Sized>(
    mut rings: LoopRings,
    backend: &mut B,
    setup: &Setup,
    cfg: &LoopConfig,
    control: &Control,
    sh: &JobShared,
) -> End {
    // However the loop ends (a panicking backend included), the producer stops.
    let _done = Done(&sh.loop_done);
    let warnings = os::make_realtime(cfg.fifo_priority, cfg.lock_memory);
    os::prefault_stack();
    let mut ex = Executor::new(backend, control, setup);
    // Start the clock once the lead is queued, so the first periods do not underrun.
    while !sh.primed.load(Acquire) && !sh.producer_done.load(Acquire) {
        if control.estop_requested() {
            return ex.end(Outcome::EmergencyStop, None, warnings);
        }
        std::thread::sleep(Duration::from_micros(200));
    }

    let shared = control.shared();
    let period_ns = cfg.period_ns();
    let period_s = period_ns as f64 * 1e-9;
    let spin_ns = ((cfg.spin_s.max(0.0) * 1e9) as u64).min(period_ns);
    let lead = cfg.lead_samples();
    let started = Instant::now();
    let mut start_ns = os::now_ns();
    // Underrun holds shift the source's timestamps so that time stays one period per sample.
    let mut t_shift_s = 0.0;
    let mut k: u64 = 0;
    let mut consumed: u64 = 0;
    // The tail that begins after the last sample taken, if it has come.
    let mut current: Option<Tail> = None;
    // Playing a tail: (index of its next sample, the line of the underrun).
    let mut braking: Option<(usize, u32)> = None;
    // The position before the last executed sample: at rest when equal.
    let mut before_last = ex.last.pos_mm;
    let mut woken = false;
    let outcome = 'periods: loop {
        let deadline = start_ns + k * period_ns;
        let woke = if spin_ns > 0 {
            os::sleep_until_ns(deadline.saturating_sub(spin_ns));
            let mut now = os::now_ns();
            while now < deadline {
                std::hint::spin_loop();
                now = os::now_ns();
            }
            now
        } else {
            os::sleep_until_ns(deadline);
            os::now_ns()
        };
        if control.estop_requested() {
            break Outcome::EmergencyStop;
        }
        // Tails the loop has passed go back; the one beginning here stays.
        while braking.is_none()
            && let Ok(t) = rings.tails.peek()
        {
            if t.after > consumed {
                break;
            }
            if let Ok(t) = rings.tails.pop()
                && let Some(old) = current.replace(t)
            {
                // Cannot fail: the way back holds every tail there is.
                let _ = rings.spent.push(old);
            }
        }
        let sample = if let Some((i, line)) = braking {
            match current.as_ref().and_then(|t| t.samples.get(i)) {
                Some(s) => {
                    braking = Some((i + 1, line));
                    shared.underruns.fetch_add(1, Relaxed);
                    Sample {
                        t_s: s.t_s + t_shift_s,
                        pos_mm: s.pos_mm,
                    }
                }
                None => break 'periods Outcome::Underrun { line },
            }
        } else {
            loop {
                match rings.ring.pop() {
                    Ok(Item::Sample(mut s)) => {
                        consumed += 1;
                        sh.consumed.store(consumed, Release);
                        s.t_s += t_shift_s;
                        break s;
                    }
                    Ok(Item::Event(e)) => {
                        if let Err(err) = ex.event(&e) {
                            break 'periods Outcome::Fault(err);
                        }
                    }
                    Ok(Item::Held) => ex.held_mark(),
                    Err(_) => {
                        let done = sh.producer_done.load(Acquire);
                        // Everything pushed before `producer_done` is visible now.
                        if done && !rings.ring.is_empty() {
                            continue;
                        }
                        let at_rest = ex.last.pos_mm == before_last;
                        // A source that ended brought the machine to rest
                        // (its contract); one that failed may not have.
                        if done && (at_rest || !sh.source_failed.load(Acquire)) {
                            break 'periods Outcome::Completed;
                        }
                        if !done && woke > deadline + period_ns {
                            // The loop itself is late (the machine stalled it)
                            // and caught up faster than the producer refills:
                            // the schedule slips to now instead of running dry.
                            start_ns = woke + period_ns - k * period_ns;
                            rings.wake.unpark();
                            continue 'periods;
                        }
                        shared.underruns.fetch_add(1, Relaxed);
                        if at_rest && !done {
                            // Holding still is no jump: wait for the producer.
                            t_shift_s += period_s;
                            break Sample {
                                t_s: ex.last.t_s + period_s,
                                pos_mm: ex.last.pos_mm,
                            };
                        }
                        // Dry at speed: stop along the path on the tail from here.
                        let line = ex.snap.line;
                        let first = match current.as_ref() {
                            Some(t) if t.valid && t.after == consumed => t.samples.first(),
                            _ => {
                                // No stop to make along the path: the machine
                                // stops where it is, which no limit allows.
                                shared.dead_stops.fetch_add(1, Relaxed);
                                break 'periods Outcome::Underrun { line };
                            }
                        };
                        shared.underrun_brakes.fetch_add(1, Relaxed);
                        let Some(first) = first else {
                            break 'periods Outcome::Underrun { line };
                        };
                        t_shift_s = ex.last.t_s + period_s - first.t_s;
                        braking = Some((1, line));
                        break Sample {
                            t_s: first.t_s + t_shift_s,
                            pos_mm: first.pos_mm,
                        };
                    }
                }
            }
        };
        before_last = ex.last.pos_mm;
        if let Err(err) = ex.sample(&sample) {
            break Outcome::Fault(err);
        }
        k += 1;
        // The ring runs low: wake the producer rather than wait for its nap.
        let queued = sh_queued(&rings.ring);
        if (queued as u64) < lead / 2 {
            if !woken {
                woken = true;
                rings.wake.unpark();
            }
        } else {
            woken = false;
        }
        let done = os::now_ns();
        shared.lateness.record(woke.saturating_sub(deadline));
        if done > deadline + period_ns {
            shared.deadline_misses.fetch_add(1, Relaxed);
        }
    };
    ex.end(outcome, Some(started), warnings)
}

/// Items waiting in the ring (samples and events: a bound, not a count of samples).
fn sh_queued(ring: &rtrb::Consumer<Item>) -> usize {
    ring.slots()
}
