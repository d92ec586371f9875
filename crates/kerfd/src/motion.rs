//! The seam between kerfd and the motion pipeline.
//!
//! A job on the machine is a pair: a [`Feed`], kept by the daemon, into which
//! the streamed moves go one by one, and a motion source, which
//! `kerf_rt::run_job` runs on its producer thread. [`channel`] makes the pair
//! for a machine configuration and a start position: `kerf_rt::planned`'s
//! feeder and source (the planner and the interpolator, obeying hold,
//! override and abort within the machine's limits).

use kerf_config::Config;
use kerf_gcode::Move;
use kerf_rt::planned::{self, Feeder, Full};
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

impl Feed for Feeder {
    fn try_push(&self, mv: Move) -> Result<(), Box<Move>> {
        Feeder::try_push(self, mv).map_err(|Full(mv)| mv)
    }
    fn flush(&self) {
        Feeder::flush(self)
    }
    fn finish(&self) {
        Feeder::finish(self)
    }
    fn queued(&self) -> usize {
        Feeder::queued(self)
    }
    fn capacity(&self) -> usize {
        Feeder::capacity(self)
    }
}

/// A job's motion source: the planned source, its error the interpreter's
/// (the job's fault is `BackendError::Interp`, to match on).
pub type Source = Box<dyn MotionSource<Error = kerf_interp::InterpError>>;

/// The feeder and the source of a new job starting at `start_mm` (sample
/// order, the configured axes first).
pub fn channel(
    config: &Config,
    start_mm: [f64; MAX_AXES],
) -> Result<(Box<dyn Feed>, Source), String> {
    let (feeder, source) = planned::channel(config, start_mm).map_err(|e| e.to_string())?;
    Ok((Box::new(feeder), Box::new(source)))
}

/// The queue size a job of this machine will have (`$I`, `Bf:` while idle).
pub fn capacity(config: &Config) -> usize {
    config.lookahead_moves
}
