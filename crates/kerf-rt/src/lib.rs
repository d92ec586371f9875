//! kerf-rt: the end of the pipeline. Samples in, motion out.
//!
//! Modules:
//! - [`backend`]: the `Backend` trait every executor of samples implements, the
//!   `Sample` and `Event` types that travel to it.
//! - [`source`]: the `MotionSource` trait (what feeds the loop) and its `Item`s.
//! - [`control`]: the operator's controls (`Control`: hold, resume, override,
//!   abort, emergency stop, reset) and the machine's `Status`, lock-free.
//! - [`job`]: `run_job`, the realtime loop (absolute deadlines, rtrb ring,
//!   producer thread) and the as-fast-as-possible path; the `Report`.
//! - [`stats`]: lock-free counters and latency histograms.
//! - [`dryrun`]: the `dry-run` backend (CSV or JSON lines, as fast as possible).
//! - [`sim`]: the simulated machine and the travel check of a whole program.
//! - [`stepdir`]: step and direction signals, the VCD trace, the step-rate pre-pass.
//! - [`planned`]: the planned motion source: canonical moves fed from any
//!   thread through the planner and the interpolator, obeying the operator.
//! - [`retime`]: hold, resume, override and abort on a finished sample stream
//!   by time scaling (for sources without a planner: tests, benchmarks).
//! - `testing` (feature `testing`, for tests only): sources, a recording
//!   backend, the backend conformance suite, the counting allocator.

pub mod backend;
pub mod control;
pub mod dryrun;
pub mod job;
mod os;
pub mod planned;
pub mod retime;
pub mod sim;
pub mod source;
pub mod stats;
pub mod stepdir;
#[cfg(any(test, feature = "testing"))]
pub mod testing;

pub use backend::{
    Backend, BackendError, Event, MAX_AXES, Pacing, Sample, SampleProblem, Setup, TraceProblem,
};
pub use control::{
    AlarmCause, Commands, Control, Counters, ExternalJob, FEED_OVERRIDE_PCT, Snapshot, State,
    Status,
};
pub use job::{LoopConfig, Outcome, Report, run_job};
pub use source::{Item, MotionSource};
pub use stats::{Histogram, HistogramSnapshot};
