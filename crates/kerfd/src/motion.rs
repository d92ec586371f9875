//! The seam between kerfd and the motion pipeline.
//!
//! A job on the machine is a pair: a [`Feed`], kept by the daemon, into which
//! the streamed moves go one by one, and a motion source, which
//! `kerf_rt::run_job` runs on its producer thread. [`channel`] makes the pair
//! for a machine configuration and a start position. The contract is
//! `kerf_rt::planned`'s (the planner and interpolator behind `MotionSource`);
//! until that lands, [`crate::standin`] implements it.

use kerf_config::Config;
use kerf_gcode::Move;
use kerf_rt::{MAX_AXES, MotionSource};

/// The daemon's side of a job's motion queue. Never blocks.
pub trait Feed: Send {
    /// Queues a move; gives it back when the queue is full (the daemon then
    /// stops reading the client until there is room).
    fn try_push(&self, mv: Move) -> Result<(), Box<Move>>;
    /// The stream paused: run to rest at the end of what was sent.
    fn flush(&self);
    /// No more moves: the source ends (`Ok(None)`) once at rest at the end.
    fn finish(&self);
    /// Moves accepted and not yet executed (`Bf:` reports the free rest).
    fn queued(&self) -> usize;
    /// The queue's size in moves.
    fn capacity(&self) -> usize;
}

/// A job's motion source, its error made text.
pub type Source = Box<dyn MotionSource<Error = String>>;

/// Why a job's motion could not be set up.
pub type SetupError = String;

/// The feeder and the source of a new job starting at `start_mm` (sample
/// order, the configured axes first).
pub fn channel(
    config: &Config,
    start_mm: [f64; MAX_AXES],
) -> Result<(Box<dyn Feed>, Source), SetupError> {
    crate::standin::channel(config, start_mm)
}

/// The queue size a job of this machine will have (`$I`, `Bf:` while idle).
pub fn capacity(config: &Config) -> usize {
    crate::standin::capacity(config)
}
