//! The motion source: what feeds the loop.
//!
//! A [`MotionSource`] runs on the producer thread, ahead of the realtime loop
//! by `realtime.lead_s`. Before each call the producer reads the operator's
//! [`Commands`]; the source obeys them within the machine's limits (the planner
//! decelerates along the path on hold and abort, changes the feed smoothly on
//! override). It yields samples at the machine's period, the events that fall
//! between them, and a [`Item::Held`] mark when a hold has brought it to rest.
//!
//! Contract:
//! - Samples are one period apart, `t_s` increasing from the first sample (the
//!   start point, normally at `t_s = 0`); positions never jump.
//! - While `hold` stays true after the stop, keep yielding samples at the stop
//!   position (time goes on; the loop needs one sample per period).
//! - `abort`: bring the machine to rest within the limits, then return `Ok(None)`.
//! - `emergency_stop`: return `Ok(None)` at once (the loop already stopped).
//! - `Ok(None)` ends the job; `Err` ends it with an alarm, the error kept as
//!   the job's fault (`Outcome::Fault`).
//!
//! `next` is timed by the producer (the compute-time histogram); it may
//! allocate, but the lead is all the slack it has.

use crate::backend::{BackendError, Event, Sample};
use crate::control::Commands;

/// One thing a motion source yields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Item {
    Sample(Sample),
    /// Applies before the next sample (line numbers, spindle, coolant, tool).
    Event(Event),
    /// The hold asked for by [`Commands::hold`] is complete: the machine is at
    /// rest; the status reads `Hold { at_rest: true }` from here.
    Held,
}

/// What produces the sample stream on the producer thread.
///
/// # The realtime contract, from the source's side
///
/// [`next`](MotionSource::next) and
/// [`braking_tail`](MotionSource::braking_tail) run on the producer thread,
/// not the realtime loop: they may allocate and take locks (the planner
/// does), and the loop never waits for them. What binds them is time: a
/// batch of `realtime.lead_s` of samples must be ready before the loop
/// reaches its end, so each call takes bounded time (no wait without a
/// timeout, no unbounded search; the planner's progress has a minimum step),
/// and every stop the source makes stays within the machine's limits, the
/// braking tail included: when the producer falls behind anyway, the loop
/// plays that tail, and a source without one makes the machine stop dead
/// (counted as a dead stop, which no limit allows). Logging belongs here or
/// later, never in the loop.
///
/// For an [`crate::Pacing::OwnClock`] or
/// [`crate::Pacing::AsFastAsPossible`] backend there is no producer thread:
/// `next` runs on the job's thread, between the backend's calls, under the
/// same rules.
pub trait MotionSource: Send {
    /// Why the source failed: the job ends with it as its fault, typed
    /// (`InterpError` for the planned source becomes
    /// [`BackendError::Interp`]), so a caller can match on the kind.
    type Error: Into<BackendError>;

    /// The next item, obeying `cmd`; `Ok(None)` when the job is over.
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, Self::Error>;

    /// The stop the machine must make if nothing after the last sample
    /// yielded ever comes: the samples of a feed hold begun there (along the
    /// path, within every limit, one period apart, `t_s` continuing from the
    /// last sample, ending at rest), into `tail` (cleared first); empty when
    /// at rest. The realtime loop plays it if its ring runs dry while the
    /// machine moves (the producer fell behind), then ends the job
    /// (`Outcome::Underrun`). Must not change what `next` yields. Called on
    /// the producer thread after each batch; it may allocate.
    ///
    /// False when the source cannot tell, or the stop takes more than `max`
    /// periods: the loop then stops dead, which no limit allows (the
    /// default, for test sources).
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        let _ = max;
        tail.clear();
        false
    }
}

impl<S: MotionSource + ?Sized> MotionSource for &mut S {
    type Error = S::Error;
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, Self::Error> {
        (**self).next(cmd)
    }
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        (**self).braking_tail(max, tail)
    }
}

impl<S: MotionSource + ?Sized> MotionSource for Box<S> {
    type Error = S::Error;
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, Self::Error> {
        (**self).next(cmd)
    }
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        (**self).braking_tail(max, tail)
    }
}
