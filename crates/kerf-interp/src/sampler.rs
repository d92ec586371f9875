//! The sampler: segments in, one sample per period out.
//!
//! Sample k is at t = k·Ts. Sample 0 is the start position. Each motion
//! segment advances one step per sample, the step length coming from the
//! [`FeedSource`] and the parameter from the [`Interpolator`]; its last step
//! is partial and ends exactly on the segment's programmed end point. The next
//! segment's first sample is its first full step: the joint is sampled once,
//! never twice, and no period is skipped. Lines, arcs and NURBS go through the
//! same code. A dwell holds the position for ceil(seconds / Ts) samples.
//!
//! The sampler pulls segments lazily from any iterator, so a program of any
//! length runs in bounded memory; `next` does not allocate.

use kerf_geom::Point;

use crate::segment::has_length;
use crate::{Advance, FeedSource, Interpolator, Motion, Segment, SegmentKind, State, StepReport};

/// One commanded position.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample<const D: usize> {
    /// k: the sample's number, from 0.
    pub index: u64,
    /// k·Ts, seconds.
    pub t_s: f64,
    pub position: Point<D>,
    /// Source line of the segment this sample belongs to (0 for the start
    /// sample).
    pub line: u32,
}

/// The motion segment being sampled.
struct Current<const D: usize> {
    line: u32,
    motion: Motion<D>,
    state: State<D>,
}

/// An iterator of [`Sample`]s over segments `I`, stepped by interpolator `T`
/// at the step lengths of feed source `F`.
pub struct Sampler<const D: usize, I, T, F> {
    segments: I,
    interp: T,
    feed: F,
    period_s: f64,
    next_index: u64,
    position: Point<D>,
    line: u32,
    current: Option<Current<D>>,
    hold_samples: u64,
    started: bool,
}

impl<const D: usize, I, T, F> Sampler<D, I, T, F>
where
    I: Iterator<Item = Segment<D>>,
    T: Interpolator,
    F: FeedSource<D>,
{
    /// Starts at `start` (the machine position before the first segment)
    /// with period `period_s` (> 0).
    pub fn new(start: Point<D>, segments: I, interp: T, feed: F, period_s: f64) -> Self {
        Self {
            segments,
            interp,
            feed,
            period_s,
            next_index: 0,
            position: start,
            line: 0,
            current: None,
            hold_samples: 0,
            started: false,
        }
    }

    pub fn interpolator(&self) -> &T {
        &self.interp
    }
    pub fn feed_source(&self) -> &F {
        &self.feed
    }
    /// The position of the last sample.
    pub fn position(&self) -> Point<D> {
        self.position
    }

    fn emit(&mut self) -> Sample<D> {
        let index = self.next_index;
        self.next_index += 1;
        Sample {
            index,
            t_s: index as f64 * self.period_s,
            position: self.position,
            line: self.line,
        }
    }

    /// The next step of the current segment, if any.
    fn step(&mut self) -> Option<Sample<D>> {
        let cur = self.current.as_mut()?;
        let step_mm = self.feed.step_mm(&cur.motion, &cur.state);
        if step_mm.is_nan() || step_mm <= 0.0 {
            return Some(self.emit());
        }
        let (u_from, before, tangent_from) = (cur.state.u, cur.state.point, cur.state.d1);
        let advance = self
            .interp
            .advance(&cur.motion.path, &mut cur.state, step_mm);
        let reached_end = advance == Advance::End;
        let chord_mm = (cur.state.point - before).norm();
        let report = StepReport {
            u_from,
            u_to: cur.state.u,
            chord_mm,
            d1_from: tangent_from,
            d1_to: cur.state.d1,
            reached_end,
        };
        self.feed.advanced(&cur.motion, &report);
        self.position = cur.state.point;
        self.line = cur.line;
        if reached_end {
            self.current = None;
        }
        Some(self.emit())
    }
}

impl<const D: usize, I, T, F> Iterator for Sampler<D, I, T, F>
where
    I: Iterator<Item = Segment<D>>,
    T: Interpolator,
    F: FeedSource<D>,
{
    type Item = Sample<D>;

    fn next(&mut self) -> Option<Sample<D>> {
        if !self.started {
            self.started = true;
            return Some(self.emit());
        }
        loop {
            if self.hold_samples > 0 {
                self.hold_samples -= 1;
                return Some(self.emit());
            }
            if let Some(sample) = self.step() {
                return Some(sample);
            }
            let segment = self.segments.next()?;
            match segment.kind {
                SegmentKind::Motion(motion) => {
                    if !has_length(&motion) {
                        continue;
                    }
                    self.feed.begin(segment.line, &motion);
                    let state = State::at_start(&motion.path);
                    self.current = Some(Current {
                        line: segment.line,
                        motion,
                        state,
                    });
                }
                SegmentKind::Dwell { seconds } => {
                    self.line = segment.line;
                    // 1e-9 absorbs the rounding of seconds / period (0.3 / 0.001
                    // is 299.99999999999994).
                    let n = (seconds / self.period_s - 1e-9).ceil();
                    self.hold_samples = if n > 0.0 { n as u64 } else { 0 };
                }
            }
        }
    }
}

/// The arc length of a step from its chord and the tangents at its ends: the
/// length of the circular arc with that chord whose end tangents turn by the
/// same angle phi, chord * (phi/2) / sin(phi/2). Exact on lines and circles;
/// elsewhere its error is of the order of chord * phi² * (the relative change
/// of curvature over the step). The chord where a tangent is undefined.
pub fn arc_from_chord<const D: usize>(chord_mm: f64, t0: &Point<D>, t1: &Point<D>) -> f64 {
    let (a, b) = (t0 / t0.norm(), t1 / t1.norm());
    // Half the angle between the unit tangents, accurate at every angle.
    let half = (a - b).norm().atan2((a + b).norm());
    if !half.is_finite() {
        return chord_mm;
    }
    if half < 1e-4 {
        // (x / sin x) = 1 + x²/6 + 7x⁴/360 + ...
        chord_mm * (1.0 + half * half / 6.0)
    } else {
        chord_mm * half / half.sin()
    }
}
