//! The backend contract.
//!
//! A backend executes samples: one commanded position per axis per period, in
//! order, with the machine events (spindle, coolant, ...) that fall between them.
//!
//! The realtime contract (no allocation, no lock, no logging, bounded time
//! in the per-sample calls) is written on the [`Backend`] trait, and checked
//! by `kerf_rt::testing::realtime_conformance` (feature `testing`).

/// Most axes a sample carries (X Y Z A B C); [`Setup::axes`] says how many are used.
pub const MAX_AXES: usize = 6;

/// One commanded position per axis at time `t_s` (seconds since the program's
/// first sample). Only the first `Setup::axes.len()` entries of `pos_mm` are used.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub t_s: f64,
    pub pos_mm: [f64; MAX_AXES],
}

impl Sample {
    /// A sample at `t_s` with the given leading axes (the rest are 0).
    pub fn new(t_s: f64, pos_mm: &[f64]) -> Self {
        let mut p = [0.0; MAX_AXES];
        for (d, s) in p.iter_mut().zip(pos_mm) {
            *d = *s;
        }
        Self { t_s, pos_mm: p }
    }
}

/// A machine event that takes effect between two samples, in program order.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// The source line whose motion the following samples execute.
    Line(u32),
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
    /// M62-M65 (digital: `value` 0 or 1) and M67/M68 (analog): output `index`.
    Output {
        index: u32,
        value: f64,
        analog: bool,
    },
}

/// What a backend learns before the first sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// Axis names in sample order ("x", "y", "z", ...).
    pub axes: Vec<String>,
    pub period_s: f64,
    /// Machine position before the first sample.
    pub start_mm: [f64; MAX_AXES],
}

/// How samples reach a backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Pacing {
    /// One sample per period on the wall clock, from the realtime loop.
    WallClock,
    /// As fast as the backend takes them (dry run, trace files).
    AsFastAsPossible,
    /// The backend runs its own clock (a serial board) and takes samples as
    /// its buffer frees; `execute` may wait for room.
    OwnClock,
}

/// Why a backend stopped, or why the loop refused or ended a run (kerf-rt's one
/// error type).
#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// A streamed sample would leave the travel: the machine stops in alarm.
    #[error("axis {axis} would leave its travel: {pos_mm} mm is outside [{min_mm}, {max_mm}]")]
    Travel {
        axis: String,
        pos_mm: f64,
        min_mm: f64,
        max_mm: f64,
    },
    /// A program would leave the travel: refused before it moves.
    #[error(
        "line {line}: axis {axis} would leave its travel: {pos_mm} mm is outside [{min_mm}, {max_mm}]"
    )]
    TravelRefused {
        line: u32,
        axis: String,
        pos_mm: f64,
        min_mm: f64,
        max_mm: f64,
    },
    #[error("axis {axis} needs {rate_hz:.0} steps/s, more than its maximum {max_hz:.0}")]
    StepRate {
        axis: String,
        rate_hz: f64,
        max_hz: f64,
    },
    /// The machine is in alarm (after an abort, an emergency stop or a fault);
    /// [`crate::Control::reset`] clears it.
    #[error("the machine is in alarm ({0}): reset it before moving")]
    Alarm(crate::AlarmCause),
    /// A job is already running on this machine.
    #[error("a job is already running on this machine")]
    Busy,
    /// The planned motion source failed (a move the interpreter or the
    /// planner refused, the sample stream's checker): the interpreter's
    /// error, to match on (`InterpError::Verify` is a breach of the
    /// contract).
    #[error("motion source: {0}")]
    Interp(#[from] kerf_interp::InterpError),
    /// Another motion source failed (one outside kerf's libraries whose
    /// errors are text: a binary's, a test's); its message.
    #[error("motion source: {0}")]
    Source(String),
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// A backend's or the loop's setting out of range: refused before
    /// anything moves.
    #[error("{key} = {value} must be {expected}")]
    Setting {
        key: &'static str,
        value: f64,
        expected: &'static str,
    },
    /// More axes than the backend carries.
    #[error("{backend}: {count} axes, at most {max}")]
    TooManyAxes {
        backend: &'static str,
        count: usize,
        max: usize,
    },
    #[error("axis {axis}: steps_per_mm must be positive")]
    StepsPerMm { axis: String },
    #[error(
        "axis {axis}: max_step_rate_hz = {rate_hz} but pulses of stepdir.min_pulse_s = {min_pulse_s} s allow at most {fastest_hz:.0}"
    )]
    PulseRate {
        axis: String,
        rate_hz: f64,
        min_pulse_s: f64,
        fastest_hz: f64,
    },
    /// The job's axes are not the backend's.
    #[error("{backend}: the job's axes {job:?} are not the machine's {machine:?}")]
    Axes {
        backend: &'static str,
        job: Vec<String>,
        machine: Vec<String>,
    },
    #[error("the job's period {job_s} s is not the loop's {loop_s} s")]
    Period { job_s: f64, loop_s: f64 },
    /// A sample the backend cannot take: a caller broke the stream's
    /// contract (the realtime loop never hands one on).
    #[error("{backend}: sample at t = {t_s} s {problem}")]
    Sample {
        backend: &'static str,
        t_s: f64,
        problem: SampleProblem,
    },
    #[error("stepdir: the start position of {axis}, {pos_mm} mm, is not a step count")]
    StartNotSteps { axis: String, pos_mm: f64 },
    /// The step generator cannot place an axis' pulses within a period.
    #[error(
        "stepdir: axis {axis} cannot fit its step pulses before t = {t_s} s (pulse {pulse_ns} ns, dir setup {dir_setup_ns} ns)"
    )]
    Pulses {
        axis: String,
        t_s: f64,
        pulse_ns: i64,
        dir_setup_ns: i64,
    },
    #[error(
        "stepdir: more than {capacity} edges between two samples (samples further apart than the period?)"
    )]
    Edges { capacity: usize },
    /// The step generator's trace file writer lost edges or died.
    #[error("stepdir: {0}")]
    Trace(TraceProblem),
    /// A failure of a backend outside kerf-rt whose errors are text (a
    /// board link's, a test fake's); its message.
    #[error("{0}")]
    Other(String),
}

/// What is wrong with a sample ([`BackendError::Sample`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SampleProblem {
    #[error("has a non-finite coordinate")]
    NonFinite,
    #[error("has no usable time")]
    Time,
    #[error("goes back in time")]
    BackInTime,
    #[error("puts {axis} at {pos_mm} mm, not a step count")]
    NotAStepCount { axis: String, pos_mm: f64 },
}

/// What happened to the step trace ([`BackendError::Trace`]).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TraceProblem {
    #[error("the trace writer fell behind; {lost} edges lost, trace incomplete")]
    Lost { lost: u64 },
    #[error("the trace writer panicked")]
    Panicked,
}

impl BackendError {
    /// The motion source ended the job ([`BackendError::Interp`] or
    /// [`BackendError::Source`]), not the backend or the loop.
    pub fn is_source(&self) -> bool {
        matches!(self, BackendError::Interp(_) | BackendError::Source(_))
    }
}

/// A source that cannot fail ([`crate::testing::VecSource`]).
impl From<std::convert::Infallible> for BackendError {
    fn from(never: std::convert::Infallible) -> Self {
        match never {}
    }
}

/// An executor of samples. One small trait, as in ramp-maker: set up, take the
/// next sample, finish.
///
/// # The realtime contract
///
/// [`execute`](Backend::execute) and [`event`](Backend::event) are the hot
/// path. For a [`Pacing::WallClock`] backend they run on the realtime loop's
/// thread, once per period, between two absolute deadlines; there they:
///
/// - **allocate nothing**: buffers, files, tables and names are made in
///   [`start`](Backend::start) (a `Vec` pushed within the capacity reserved
///   there, a `BufWriter` flushed into a preopened file are fine);
/// - **take no lock** and make no call that may wait on another thread
///   (no `Mutex`, no channel that can block; share state through atomics or
///   a lock-free ring such as rtrb);
/// - **log nothing** (no `tracing`, no `eprintln!`): count instead, and
///   report in [`finish`](Backend::finish);
/// - **take bounded time**, far below the period: no waiting for a device
///   whose answer may not come, no loop without a fixed bound;
/// - return errors as values, never panic. Building the error that ends the
///   run is the one place the loop thread may allocate.
///
/// The loop keeps the same rules between the calls, so it holds for the
/// whole period: feed hold (samples repeating the stop position), resume,
/// an underrun at rest (the last position again, time going on) and at speed
/// (the source's braking tail, then the end of the job).
///
/// A [`Pacing::OwnClock`] backend (a board with its own clock) is called
/// from the job's thread as its buffer frees: `execute` may wait for room,
/// but only without a lock (sleeping, or spinning on an atomic) and only for
/// a bounded time (the link's timeout), and it allocates nothing per sample
/// either. [`Pacing::AsFastAsPossible`] backends keep the no-allocation rule
/// per sample too, so that a dry run measures what a real one costs.
///
/// `kerf_rt::testing::realtime_conformance` (feature `testing`) checks this for a backend with a
/// counting allocator through hold, resume and underrun; every backend in
/// the workspace runs it.
pub trait Backend: Send {
    /// A short name for messages ("dry-run", "sim", "stepdir", "board", "grbl").
    fn name(&self) -> &'static str;
    fn pacing(&self) -> Pacing;
    /// Called once before the first sample; may allocate, open files, handshake.
    fn start(&mut self, setup: &Setup) -> Result<(), BackendError>;
    /// Executes the next sample (the hot path: see the realtime contract).
    fn execute(&mut self, sample: &Sample) -> Result<(), BackendError>;
    /// Applies an event that falls before the next sample (the hot path too).
    fn event(&mut self, event: &Event) -> Result<(), BackendError>;
    /// Called once after the last sample (or after a stop); flushes and reports.
    fn finish(&mut self) -> Result<String, BackendError>;
}
