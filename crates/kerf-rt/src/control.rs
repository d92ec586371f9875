//! The operator's controls and the machine's status, shared between threads.
//!
//! [`Control`] is a cloneable handle to one machine. Any thread (a key reader,
//! a signal handler's thread, a socket handler) calls [`Control::hold`],
//! [`Control::resume`], [`Control::set_feed_override`], [`Control::abort`],
//! [`Control::emergency_stop`], [`Control::reset`] and reads
//! [`Control::status`]. Everything is atomics: the realtime loop never waits
//! for a reader or a writer. The position snapshot is a seqlock (the loop is its
//! only writer; a reader retries if the loop wrote meanwhile).
//!
//! How a command reaches the motion: the producer thread reads [`Commands`]
//! before each call of [`crate::MotionSource::next`]; the source obeys it within
//! the machine's limits. Samples already queued for the loop (at most
//! `realtime.lead_s` of motion) run first, so a hold, an override or an abort
//! takes effect after at most the lead time. An emergency stop does not wait:
//! the loop stops at its next period, at the last executed position.

use std::sync::Arc;
use std::sync::atomic::{
    AtomicBool, AtomicU8, AtomicU16, AtomicU32, AtomicU64, Ordering::AcqRel, Ordering::Acquire,
    Ordering::Relaxed, Ordering::Release, fence,
};

use crate::backend::{BackendError, MAX_AXES};
use crate::stats::{Histogram, HistogramSnapshot};

/// Lowest and highest feed override, percent.
pub const FEED_OVERRIDE_PCT: std::ops::RangeInclusive<u16> = 10..=200;

/// What the operator asks for right now, as the motion source sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Commands {
    /// Feed hold: decelerate along the path to a stop within every limit, emit
    /// [`crate::Item::Held`] once at rest, then stay (samples at the same
    /// position) until `hold` goes false again, and continue from that point.
    pub hold: bool,
    /// Resumes (cycle starts) so far, counting up: a program pause (M0, M1)
    /// ends when this changes.
    pub resumes: u32,
    /// Feed override, percent, always within [`FEED_OVERRIDE_PCT`]: change the
    /// feed smoothly towards `programmed * pct / 100`, capped by the limits.
    pub feed_override_pct: u16,
    /// Abort: stop as fast as the limits allow, then end (return `Ok(None)`).
    pub abort: bool,
    /// Emergency stop: the loop has already stopped; return `Ok(None)` at once.
    pub emergency_stop: bool,
}

impl Default for Commands {
    fn default() -> Self {
        Self {
            hold: false,
            resumes: 0,
            feed_override_pct: 100,
            abort: false,
            emergency_stop: false,
        }
    }
}

impl Commands {
    /// The override as a factor (0.1 ..= 2.0).
    pub fn feed_scale(&self) -> f64 {
        f64::from(self.feed_override_pct) / 100.0
    }

    /// True when the source should bring the machine to rest: hold or abort.
    pub fn wants_rest(&self) -> bool {
        self.hold || self.abort || self.emergency_stop
    }
}

/// What the machine is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    /// No job running; motion is accepted.
    Idle,
    /// A job is running.
    Run,
    /// A job is in feed hold: decelerating (`at_rest: false`, grbl's Hold:1) or
    /// stopped and ready to resume (`at_rest: true`, grbl's Hold:0).
    Hold { at_rest: bool },
    /// Motion is refused until [`Control::reset`]; see [`Status::alarm`].
    Alarm,
}

/// Why the machine is in alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AlarmCause {
    /// The operator aborted a running job.
    Abort,
    EmergencyStop,
    /// A streamed sample would have left the travel.
    Travel,
    /// The backend failed (its error is in the job's report).
    Backend,
    /// The motion source failed (its error is in the job's report).
    Source,
    /// The motion was not computed in time: the loop braked to rest.
    Underrun,
}

impl AlarmCause {
    fn code(self) -> u8 {
        match self {
            AlarmCause::Abort => 1,
            AlarmCause::EmergencyStop => 2,
            AlarmCause::Travel => 3,
            AlarmCause::Backend => 4,
            AlarmCause::Source => 5,
            AlarmCause::Underrun => 6,
        }
    }

    fn from_code(c: u8) -> Option<Self> {
        Some(match c {
            1 => AlarmCause::Abort,
            2 => AlarmCause::EmergencyStop,
            3 => AlarmCause::Travel,
            4 => AlarmCause::Backend,
            5 => AlarmCause::Source,
            6 => AlarmCause::Underrun,
            _ => return None,
        })
    }
}

impl std::fmt::Display for AlarmCause {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AlarmCause::Abort => "aborted",
            AlarmCause::EmergencyStop => "emergency stop",
            AlarmCause::Travel => "travel limit",
            AlarmCause::Backend => "backend fault",
            AlarmCause::Source => "motion source fault",
            AlarmCause::Underrun => "underrun (braked to rest)",
        })
    }
}

/// The loop's counters at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Counters {
    /// Samples executed by the backend (underrun holds included).
    pub samples: u64,
    /// Periods whose sample was not executed before the next deadline.
    pub deadline_misses: u64,
    /// Largest delay from a deadline to the loop's wake-up, seconds.
    pub worst_lateness_s: f64,
    /// Periods in which the ring was empty: at rest the machine held its
    /// position; moving, it braked on the source's tail.
    pub underruns: u64,
    /// Times the ring ran dry with the machine moving and it braked along
    /// the path on the braking tail (the job then ends, `Outcome::Underrun`).
    pub underrun_brakes: u64,
    /// Times the ring ran dry with the machine moving and no tail to brake
    /// on (a source without `braking_tail`): the machine stopped at once,
    /// beyond every limit. Should stay 0.
    pub dead_stops: u64,
}

/// A snapshot of the machine.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Status {
    pub state: State,
    pub alarm: Option<AlarmCause>,
    /// Time of the last executed sample, seconds since the job's first sample.
    pub t_s: f64,
    /// Position of the last executed sample, per axis in sample order.
    pub pos_mm: [f64; MAX_AXES],
    /// Velocity over the last period, per axis.
    pub vel_mm_s: [f64; MAX_AXES],
    /// Path speed over the last period (all axes), mm/s.
    pub feed_mm_s: f64,
    pub feed_override_pct: u16,
    /// Source line of the motion executing now (0 before any).
    pub line: u32,
    pub spindle_rpm: f64,
    pub mist: bool,
    pub flood: bool,
    pub tool: u32,
    /// Digital outputs 0 to 55 (M62-M65), bit per output.
    pub digital_outputs: u64,
    pub counters: Counters,
}

/// The machine state the loop publishes after every sample (or an
/// [`ExternalJob`] after every report of its board).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Snapshot {
    pub t_s: f64,
    pub pos_mm: [f64; MAX_AXES],
    pub vel_mm_s: [f64; MAX_AXES],
    pub feed_mm_s: f64,
    pub line: u32,
    pub spindle_rpm: f64,
    pub mist: bool,
    pub flood: bool,
    pub tool: u32,
    /// Digital outputs 0 to 55, bit per output.
    pub digital_outputs: u64,
}

/// Digital outputs beyond this index are not reported in [`Status`].
pub const REPORTED_DIGITAL_OUTPUTS: u32 = 56;

const WORDS: usize = 4 + 2 * MAX_AXES + 1;

/// A single-writer seqlock over a [`Snapshot`], every word an atomic so that a
/// torn read is detected, never undefined.
struct SeqLock {
    seq: AtomicU32,
    words: [AtomicU64; WORDS],
}

impl SeqLock {
    fn new() -> Self {
        Self {
            seq: AtomicU32::new(0),
            words: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }

    fn encode(s: &Snapshot) -> [u64; WORDS] {
        let mut w = [0u64; WORDS];
        w[0] = s.t_s.to_bits();
        w[1] = s.feed_mm_s.to_bits();
        w[2] = s.spindle_rpm.to_bits();
        w[3] = u64::from(s.line) | (u64::from(s.tool) << 32);
        for i in 0..MAX_AXES {
            w[4 + i] = s.pos_mm[i].to_bits();
            w[4 + MAX_AXES + i] = s.vel_mm_s[i].to_bits();
        }
        w[WORDS - 1] = u64::from(s.mist) | (u64::from(s.flood) << 1) | (s.digital_outputs << 8);
        w
    }

    fn decode(w: &[u64; WORDS]) -> Snapshot {
        Snapshot {
            t_s: f64::from_bits(w[0]),
            feed_mm_s: f64::from_bits(w[1]),
            spindle_rpm: f64::from_bits(w[2]),
            line: w[3] as u32,
            tool: (w[3] >> 32) as u32,
            pos_mm: std::array::from_fn(|i| f64::from_bits(w[4 + i])),
            vel_mm_s: std::array::from_fn(|i| f64::from_bits(w[4 + MAX_AXES + i])),
            mist: w[WORDS - 1] & 1 != 0,
            flood: w[WORDS - 1] & 2 != 0,
            digital_outputs: w[WORDS - 1] >> 8,
        }
    }

    /// Only one thread at a time may write (the loop, or the job's caller before
    /// and after the loop runs).
    fn write(&self, s: &Snapshot) {
        let w = Self::encode(s);
        let seq = self.seq.load(Relaxed);
        self.seq.store(seq.wrapping_add(1), Relaxed);
        fence(Release);
        for (a, v) in self.words.iter().zip(w) {
            a.store(v, Relaxed);
        }
        self.seq.store(seq.wrapping_add(2), Release);
    }

    fn read(&self) -> Snapshot {
        loop {
            let before = self.seq.load(Acquire);
            if before & 1 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let w: [u64; WORDS] = std::array::from_fn(|i| self.words[i].load(Relaxed));
            fence(Acquire);
            if self.seq.load(Relaxed) == before {
                return Self::decode(&w);
            }
        }
    }
}

pub(crate) struct Shared {
    hold: AtomicBool,
    /// Resumes (cycle starts) so far: a source paused by the program itself
    /// (M0, M1) goes on at the next one.
    resumes: AtomicU32,
    feed_override_pct: AtomicU16,
    abort: AtomicBool,
    estop: AtomicBool,
    /// A job holds the machine (set by `begin_job`, cleared by `end_job`).
    running: AtomicBool,
    /// The loop has executed the source's `Held` mark and the machine is still.
    at_rest: AtomicBool,
    /// 0: no alarm; else an `AlarmCause` code.
    alarm: AtomicU8,
    snapshot: SeqLock,
    pub(crate) samples: AtomicU64,
    pub(crate) deadline_misses: AtomicU64,
    pub(crate) underruns: AtomicU64,
    pub(crate) underrun_brakes: AtomicU64,
    pub(crate) dead_stops: AtomicU64,
    pub(crate) lateness: Histogram,
    pub(crate) compute: Histogram,
}

/// A handle to one machine's controls and status. Clone it freely; every clone
/// controls the same machine.
#[derive(Clone)]
pub struct Control {
    shared: Arc<Shared>,
}

impl Default for Control {
    fn default() -> Self {
        Self::new()
    }
}

impl std::fmt::Debug for Control {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Control")
            .field("state", &self.status().state)
            .finish()
    }
}

impl Control {
    /// A machine at rest at the origin, idle, override 100 %.
    pub fn new() -> Self {
        Self {
            shared: Arc::new(Shared {
                hold: AtomicBool::new(false),
                resumes: AtomicU32::new(0),
                feed_override_pct: AtomicU16::new(100),
                abort: AtomicBool::new(false),
                estop: AtomicBool::new(false),
                running: AtomicBool::new(false),
                at_rest: AtomicBool::new(false),
                alarm: AtomicU8::new(0),
                snapshot: SeqLock::new(),
                samples: AtomicU64::new(0),
                deadline_misses: AtomicU64::new(0),
                underruns: AtomicU64::new(0),
                underrun_brakes: AtomicU64::new(0),
                dead_stops: AtomicU64::new(0),
                lateness: Histogram::default(),
                compute: Histogram::default(),
            }),
        }
    }

    /// Feed hold. Acts on a running job only (a hold while idle does nothing,
    /// as in grbl).
    pub fn hold(&self) {
        if self.shared.running.load(Acquire) {
            self.shared.at_rest.store(false, Relaxed);
            self.shared.hold.store(true, Release);
        }
    }

    /// Continues a held job from where it stopped.
    pub fn resume(&self) {
        self.shared.hold.store(false, Release);
        self.shared.at_rest.store(false, Relaxed);
        self.shared.resumes.fetch_add(1, AcqRel);
    }

    /// Sets the feed override, clamped to [`FEED_OVERRIDE_PCT`]; returns the value set.
    pub fn set_feed_override(&self, pct: u16) -> u16 {
        let pct = pct.clamp(*FEED_OVERRIDE_PCT.start(), *FEED_OVERRIDE_PCT.end());
        self.shared.feed_override_pct.store(pct, Release);
        pct
    }

    /// Changes the feed override by `delta_pct` (clamped); returns the value set.
    pub fn adjust_feed_override(&self, delta_pct: i32) -> u16 {
        let now = i32::from(self.shared.feed_override_pct.load(Acquire));
        let want = (now + delta_pct).clamp(
            i32::from(*FEED_OVERRIDE_PCT.start()),
            i32::from(*FEED_OVERRIDE_PCT.end()),
        );
        self.set_feed_override(want as u16)
    }

    /// Stops a running job as fast as the limits allow; the machine is then in
    /// alarm until [`Control::reset`]. Does nothing while idle.
    pub fn abort(&self) {
        if self.shared.running.load(Acquire) {
            self.shared.abort.store(true, Release);
        }
    }

    /// Stops at once, wherever the machine is (the loop executes no further
    /// sample), and puts it in alarm, running or not.
    pub fn emergency_stop(&self) {
        self.shared.estop.store(true, Release);
        self.raise(AlarmCause::EmergencyStop);
    }

    /// Clears an alarm and every command (hold off, override back to 100 %) so
    /// that motion is accepted again. Refused, returning false, while a job runs:
    /// abort it first.
    pub fn reset(&self) -> bool {
        if self.shared.running.load(Acquire) {
            return false;
        }
        self.shared.hold.store(false, Relaxed);
        self.shared.abort.store(false, Relaxed);
        self.shared.estop.store(false, Relaxed);
        self.shared.at_rest.store(false, Relaxed);
        self.shared.feed_override_pct.store(100, Relaxed);
        self.shared.alarm.store(0, Release);
        true
    }

    /// What the motion source is asked for right now.
    pub fn commands(&self) -> Commands {
        Commands {
            hold: self.shared.hold.load(Acquire),
            resumes: self.shared.resumes.load(Acquire),
            feed_override_pct: self.shared.feed_override_pct.load(Acquire),
            abort: self.shared.abort.load(Acquire),
            emergency_stop: self.shared.estop.load(Acquire),
        }
    }

    pub fn is_running(&self) -> bool {
        self.shared.running.load(Acquire)
    }

    pub fn alarm(&self) -> Option<AlarmCause> {
        AlarmCause::from_code(self.shared.alarm.load(Acquire))
    }

    /// The machine now: state, position, velocity, feed, line, counters.
    pub fn status(&self) -> Status {
        let s = self.shared.snapshot.read();
        let alarm = self.alarm();
        let running = self.shared.running.load(Acquire);
        let state = if alarm.is_some() {
            State::Alarm
        } else if !running {
            State::Idle
        } else if self.shared.hold.load(Acquire) {
            State::Hold {
                at_rest: self.shared.at_rest.load(Acquire),
            }
        } else {
            State::Run
        };
        Status {
            state,
            alarm,
            t_s: s.t_s,
            pos_mm: s.pos_mm,
            vel_mm_s: s.vel_mm_s,
            feed_mm_s: s.feed_mm_s,
            feed_override_pct: self.shared.feed_override_pct.load(Acquire),
            line: s.line,
            spindle_rpm: s.spindle_rpm,
            mist: s.mist,
            flood: s.flood,
            tool: s.tool,
            digital_outputs: s.digital_outputs,
            counters: self.counters(),
        }
    }

    /// The counters of the current (or last) job.
    pub fn counters(&self) -> Counters {
        Counters {
            samples: self.shared.samples.load(Relaxed),
            deadline_misses: self.shared.deadline_misses.load(Relaxed),
            worst_lateness_s: self.shared.lateness.max_s(),
            underruns: self.shared.underruns.load(Relaxed),
            underrun_brakes: self.shared.underrun_brakes.load(Relaxed),
            dead_stops: self.shared.dead_stops.load(Relaxed),
        }
    }

    /// Lateness of the loop's wake-ups (deadline to wake) in the current or last
    /// real-time job. Allocates.
    pub fn lateness_histogram(&self) -> HistogramSnapshot {
        self.shared.lateness.snapshot()
    }

    /// Time spent in each `MotionSource::next` call in the current or last job.
    /// Allocates.
    pub fn compute_histogram(&self) -> HistogramSnapshot {
        self.shared.compute.snapshot()
    }

    pub(crate) fn shared(&self) -> &Shared {
        &self.shared
    }

    /// Takes the machine for a job starting at `start`: refused in alarm or
    /// while another job runs. Clears the counters and publishes the start.
    pub(crate) fn begin_job(&self, start: &Snapshot) -> Result<(), BackendError> {
        if let Some(cause) = self.alarm() {
            return Err(BackendError::Alarm(cause));
        }
        if self
            .shared
            .running
            .compare_exchange(false, true, AcqRel, Acquire)
            .is_err()
        {
            return Err(BackendError::Busy);
        }
        // An alarm raised between the check and the exchange still refuses.
        if let Some(cause) = self.alarm() {
            self.shared.running.store(false, Release);
            return Err(BackendError::Alarm(cause));
        }
        let sh = &self.shared;
        sh.hold.store(false, Relaxed);
        sh.abort.store(false, Relaxed);
        sh.at_rest.store(false, Relaxed);
        sh.samples.store(0, Relaxed);
        sh.deadline_misses.store(0, Relaxed);
        sh.underruns.store(0, Relaxed);
        sh.underrun_brakes.store(0, Relaxed);
        sh.dead_stops.store(0, Relaxed);
        sh.lateness.clear();
        sh.compute.clear();
        sh.snapshot.write(start);
        Ok(())
    }

    /// Releases the machine after a job; `alarm` is raised if given.
    pub(crate) fn end_job(&self, alarm: Option<AlarmCause>) {
        if let Some(cause) = alarm {
            self.raise(cause);
        }
        let sh = &self.shared;
        sh.hold.store(false, Relaxed);
        sh.abort.store(false, Relaxed);
        sh.at_rest.store(false, Relaxed);
        sh.running.store(false, Release);
    }

    /// Raises an alarm unless one is already raised (the first cause stays).
    pub(crate) fn raise(&self, cause: AlarmCause) {
        let _ = self
            .shared
            .alarm
            .compare_exchange(0, cause.code(), AcqRel, Acquire);
    }

    pub(crate) fn publish(&self, s: &Snapshot) {
        self.shared.snapshot.write(s);
    }

    pub(crate) fn set_at_rest(&self, at_rest: bool) {
        self.shared.at_rest.store(at_rest, Release);
    }

    pub(crate) fn estop_requested(&self) -> bool {
        self.shared.estop.load(Acquire)
    }

    /// Takes the machine for a job that a board plans and executes itself
    /// (a grbl board takes G-code, not samples): instead of [`crate::run_job`]'s
    /// loop, the caller drives the board, obeys [`Commands`] and publishes
    /// what the board reports. Refused in alarm or while a job runs, as
    /// [`crate::run_job`] is.
    pub fn begin_external(&self, start: &Snapshot) -> Result<ExternalJob, BackendError> {
        self.begin_job(start)?;
        Ok(ExternalJob {
            control: self.clone(),
            ended: false,
        })
    }

    /// Publishes the machine's state while no job runs (a board that
    /// reports its position between jobs). Refused, returning false, while a
    /// job runs: the job is the only writer then.
    pub fn publish_idle(&self, s: &Snapshot) -> bool {
        if self.shared.running.load(Acquire) {
            return false;
        }
        self.shared.snapshot.write(s);
        true
    }
}

/// A job driven outside the realtime loop; see [`Control::begin_external`].
/// Only its holder publishes while it lives. Dropping it ends the job
/// without an alarm.
#[derive(Debug)]
pub struct ExternalJob {
    control: Control,
    ended: bool,
}

impl ExternalJob {
    /// What the operator asks for now.
    pub fn commands(&self) -> Commands {
        self.control.commands()
    }

    /// The board's state now (position, feed, line...).
    pub fn publish(&self, s: &Snapshot) {
        self.control.publish(s);
    }

    /// The board is at rest in a feed hold (grbl's `Hold:0`).
    pub fn set_at_rest(&self, at_rest: bool) {
        self.control.set_at_rest(at_rest);
    }

    /// Ends the job; `alarm` is raised if given.
    pub fn end(mut self, alarm: Option<AlarmCause>) {
        self.ended = true;
        self.control.end_job(alarm);
    }
}

impl Drop for ExternalJob {
    fn drop(&mut self) {
        if !self.ended {
            self.control.end_job(None);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_external_job_holds_the_machine_and_publishes_for_it() {
        let c = Control::new();
        let at = |x: f64| Snapshot {
            pos_mm: [x, 0.0, 0.0, 0.0, 0.0, 0.0],
            ..Snapshot::default()
        };
        assert!(c.publish_idle(&at(5.0)));
        assert_eq!(c.status().pos_mm[0], 5.0);
        let job = c.begin_external(&at(5.0)).unwrap();
        assert!(c.is_running());
        assert!(matches!(
            c.begin_external(&at(0.0)),
            Err(BackendError::Busy)
        ));
        assert!(!c.publish_idle(&at(9.0)), "the job is the only writer");
        c.hold();
        assert!(job.commands().hold);
        assert_eq!(c.status().state, State::Hold { at_rest: false });
        job.publish(&at(6.0));
        job.set_at_rest(true);
        assert_eq!(c.status().state, State::Hold { at_rest: true });
        assert_eq!(c.status().pos_mm[0], 6.0);
        job.end(Some(AlarmCause::Abort));
        assert!(!c.is_running());
        assert_eq!(c.status().alarm, Some(AlarmCause::Abort));
        assert!(c.reset());
        drop(c.begin_external(&at(6.0)).unwrap());
        assert!(!c.is_running(), "dropping ends the job");
        assert_eq!(c.status().alarm, None);
    }

    #[test]
    fn snapshot_round_trips_through_the_seqlock() {
        let l = SeqLock::new();
        let s = Snapshot {
            t_s: 1.25,
            pos_mm: [1.0, -2.0, 3.5, 0.0, 0.0, 6.0],
            vel_mm_s: [0.5; MAX_AXES],
            feed_mm_s: 12.0,
            line: 42,
            spindle_rpm: -1200.0,
            mist: false,
            flood: true,
            tool: 7,
            digital_outputs: (1 << 55) | 5,
        };
        l.write(&s);
        assert_eq!(l.read(), s);
    }

    #[test]
    fn seqlock_reader_never_sees_a_torn_snapshot() {
        let l = Arc::new(SeqLock::new());
        let w = l.clone();
        let writer = std::thread::spawn(move || {
            for i in 0..200_000u32 {
                let v = f64::from(i);
                w.write(&Snapshot {
                    t_s: v,
                    pos_mm: [v; MAX_AXES],
                    vel_mm_s: [v; MAX_AXES],
                    line: i,
                    ..Default::default()
                });
            }
        });
        while !writer.is_finished() {
            let s = l.read();
            assert!(
                s.pos_mm.iter().chain(&s.vel_mm_s).all(|p| *p == s.t_s),
                "{s:?}"
            );
            assert_eq!(f64::from(s.line), s.t_s);
        }
        writer.join().unwrap();
    }

    #[test]
    fn hold_while_idle_does_nothing() {
        let c = Control::new();
        c.hold();
        assert!(!c.commands().hold);
        assert_eq!(c.status().state, State::Idle);
    }

    #[test]
    fn override_is_clamped_to_10_and_200_percent() {
        let c = Control::new();
        assert_eq!(c.set_feed_override(5), 10);
        assert_eq!(c.set_feed_override(250), 200);
        assert_eq!(c.adjust_feed_override(-500), 10);
        assert_eq!(c.adjust_feed_override(15), 25);
        assert_eq!(c.commands().feed_override_pct, 25);
    }

    #[test]
    fn emergency_stop_while_idle_refuses_motion_until_reset() {
        let c = Control::new();
        c.emergency_stop();
        assert_eq!(c.status().state, State::Alarm);
        assert!(matches!(
            c.begin_job(&Snapshot::default()),
            Err(BackendError::Alarm(AlarmCause::EmergencyStop))
        ));
        assert!(c.reset());
        assert_eq!(c.status().state, State::Idle);
        assert!(c.begin_job(&Snapshot::default()).is_ok());
    }

    #[test]
    fn a_second_job_is_refused_while_one_runs_and_reset_is_refused_too() {
        let c = Control::new();
        c.begin_job(&Snapshot::default()).unwrap();
        assert!(matches!(
            c.begin_job(&Snapshot::default()),
            Err(BackendError::Busy)
        ));
        assert!(!c.reset());
        c.hold();
        assert_eq!(c.status().state, State::Hold { at_rest: false });
        c.resume();
        assert_eq!(c.status().state, State::Run);
        c.end_job(None);
        assert_eq!(c.status().state, State::Idle);
    }
}
