//! Feed sources: the step length of every sample.
//!
//! The sampler asks its feed source, before each step, how far (mm of chord)
//! the next period moves, and tells it afterwards what the step did. The
//! constant profile of issue 3 answers "feed x period" for the whole segment;
//! the planner's jerk-limited profile (issue 4) plugs in behind the same
//! trait, reading the travelled distances to close its loop.
//!
//! Call order per motion segment: `begin` once, then for every step
//! `step_mm` followed by `advanced`, the last `advanced` having
//! `reached_end == true`. Dwells and zero-length moves do not reach the feed
//! source.

use kerf_geom::{Path, Point};

use crate::{Motion, State};

/// What one step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepReport<const D: usize> {
    /// Parameters before and after the step.
    pub u_from: f64,
    pub u_to: f64,
    /// Length of the chord actually travelled, mm (= the step length asked
    /// for, except for the last, partial step of a segment and for the
    /// approximation error of the Taylor interpolators).
    pub chord_mm: f64,
    /// C'(u) at both ends of the step (for [`StepReport::arc_mm`]).
    pub d1_from: Point<D>,
    pub d1_to: Point<D>,
    /// The step ended on the segment's end point.
    pub reached_end: bool,
}

impl<const D: usize> StepReport<D> {
    /// Arc length of the path travelled, mm, estimated from the chord and the
    /// tangents at both ends ([`crate::sampler::arc_from_chord`]: a few flops
    /// and an atan2, computed only when asked; on the thesis curve at 0.4 mm
    /// per step within 4.9e-8 mm of the true arc, and within 1.2e-6 mm over
    /// the whole 1264 mm). For the exact arc length call
    /// `motion.path.arc_length(u_from, u_to)` (adaptive quadrature: some 50
    /// evaluations).
    pub fn arc_mm(&self) -> f64 {
        crate::sampler::arc_from_chord(self.chord_mm, &self.d1_from, &self.d1_to)
    }
}

/// Gives the step length L = V·Ts of every sample; may change it every step.
pub trait FeedSource<const D: usize> {
    /// A motion segment begins (its start point is the current position).
    fn begin(&mut self, line: u32, motion: &Motion<D>);
    /// The length (mm) of the next step along `motion`, from `at`. A value
    /// that is not positive holds the position for one period.
    fn step_mm(&mut self, motion: &Motion<D>, at: &State<D>) -> f64;
    /// What the step asked for by the last `step_mm` did.
    fn advanced(&mut self, motion: &Motion<D>, report: &StepReport<D>);
}

/// The thesis' setting: every segment at its own feed from its first sample
/// to its last, no acceleration (rapids at their axis-limited feed).
#[derive(Debug, Clone, PartialEq)]
pub struct ConstantFeed {
    period_s: f64,
    step_mm: f64,
    /// Total chord length travelled, mm.
    travelled_mm: f64,
}

impl ConstantFeed {
    pub fn new(period_s: f64) -> Self {
        Self {
            period_s,
            step_mm: 0.0,
            travelled_mm: 0.0,
        }
    }
    /// Sum of the chords travelled so far, mm.
    pub fn travelled_mm(&self) -> f64 {
        self.travelled_mm
    }
}

impl<const D: usize> FeedSource<D> for ConstantFeed {
    fn begin(&mut self, _line: u32, motion: &Motion<D>) {
        // A rapid faster than the path's length per period still takes one
        // period: the step simply ends on the end point.
        self.step_mm = motion.feed_mm_s * self.period_s;
        debug_assert!(motion.path.length() > 0.0);
    }
    fn step_mm(&mut self, _motion: &Motion<D>, _at: &State<D>) -> f64 {
        self.step_mm
    }
    fn advanced(&mut self, _motion: &Motion<D>, report: &StepReport<D>) {
        self.travelled_mm += report.chord_mm;
    }
}
