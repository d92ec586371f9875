//! The planned profile: canonical moves through the planner (`kerf-plan`),
//! sampled by an interpolator.
//!
//! Every period the planner gives the arc length the tool must be at; the
//! sampler steps the interpolator along the current piece by the arc length
//! still to go (the chord it asks for), then measures the arc length actually
//! travelled (16-point Gauss-Legendre over the step), so whatever the step
//! rule's error, the next step closes the loop and nothing drifts. A step that
//! passes the end of a piece continues on the next one; a piece's end is
//! reached exactly where the planner stops on it. The first sample is the
//! start position at t = 0.
//!
//! Every sample leaves through the checker of [`crate::verify`] when
//! verification is on (always in debug builds; [`PlannedSampler::with_verify`]
//! in release builds, `kerf run --verify`): the samples are the contract, and
//! a sample that breaks it is not given out, the sampler fails with
//! [`InterpError::Verify`] naming the line instead.

use kerf_config::Config;
use kerf_gcode::canonical::{IoCommand, Move, MoveKind, PathControl, Spindle};
use kerf_geom::{Cursor, Path, Point};
use kerf_plan::{Action, Limits, Output, PlanMove, Planner, Smoothing};

use crate::verify::{self, At, Verifier, Violation};
use crate::{InterpError, Interpolator, MoveConverter, Sample, SegmentKind, State};

/// Below this look-ahead the smoother's window would not fit: smoothing is off.
pub const MIN_LOOKAHEAD_FOR_SMOOTHING: usize = 16;

/// The smoother's window for a look-ahead of `lookahead_moves`: at most half
/// of it (a streaming sender may queue that many moves; the smoother must
/// emit before the queue is full).
pub fn smoothing_window(lookahead_moves: usize) -> usize {
    (lookahead_moves / 2).min(kerf_plan::planner::SMOOTHING_WINDOW_MOVES)
}

/// The smoothing a move asks for: G64 (P, Q) on a G1 move, with the
/// machine's `[smoothing]` settings (G64 without P: its tolerance); `None`
/// for G61 and anything but a G1.
pub fn smoothing_for(mv: &Move, config: &kerf_config::Smoothing) -> Option<Smoothing> {
    match &mv.kind {
        MoveKind::Line {
            path:
                PathControl::Blend {
                    tolerance_mm,
                    naive_cam_mm,
                },
            ..
        } => {
            let tol = tolerance_mm.unwrap_or(config.tolerance_mm);
            Some(Smoothing::from_config(config, tol, *naive_cam_mm))
        }
        _ => None,
    }
}

/// What the planned sampler gives each period (or between periods).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PlannedItem<const D: usize> {
    Sample(Sample<D>),
    /// A non-motion action reached, with the machine at rest; takes no time.
    Action {
        line: u32,
        action: Action,
    },
}

/// Moves in, samples out, through the planner. See the module comment.
pub struct PlannedSampler<const D: usize, T> {
    planner: Planner<D>,
    converter: MoveConverter<D>,
    corner_tolerance_mm: f64,
    smoothing: kerf_config::Smoothing,
    /// Smoothing is off: the look-ahead is too short to hold a window.
    smoothing_off: bool,
    interp: T,
    period_s: f64,
    next_index: u64,
    /// Global index of the piece `state` is on.
    piece: u64,
    state: Option<State<D>>,
    /// Arc length of the program at `state.u`, as travelled.
    s_actual: f64,
    position: Point<D>,
    line: u32,
    started: bool,
    cursor: Cursor,
    /// The planner's state at the last sample.
    last_plan: Option<kerf_plan::PlannedSample>,
    /// Scratch of [`PlannedSampler::braking_tail`].
    tail_plan: Vec<(u64, f64)>,
    /// Check every sample ([`crate::verify`]).
    verify: bool,
    verifier: Option<Verifier<D>>,
    names: Vec<String>,
    /// The first breach found: the sampler gives nothing out after it.
    failed: Option<Box<Violation>>,
}

impl<const D: usize, T: Interpolator> PlannedSampler<D, T> {
    /// A sampler at rest at `start`, planning with the machine `config`.
    pub fn new(config: &Config, start: Point<D>, interp: T) -> Result<Self, InterpError> {
        if config.axes.len() != D {
            return Err(InterpError::Axes {
                found: config.axes.len(),
            });
        }
        let limits = Limits::<D>::from_config(config)?;
        let mut planner = Planner::new(limits);
        planner.set_smoothing_window(smoothing_window(config.lookahead_moves));
        Ok(Self {
            planner,
            converter: MoveConverter::from_config(config)?,
            corner_tolerance_mm: config.corner_tolerance_mm,
            smoothing: config.smoothing.clone(),
            smoothing_off: config.lookahead_moves < MIN_LOOKAHEAD_FOR_SMOOTHING,
            interp,
            period_s: config.period_s,
            next_index: 0,
            piece: 0,
            state: None,
            s_actual: 0.0,
            position: start,
            line: 0,
            started: false,
            cursor: Cursor::default(),
            last_plan: None,
            tail_plan: Vec::new(),
            verify: cfg!(debug_assertions),
            verifier: None,
            names: config.axes.iter().map(|a| a.name.clone()).collect(),
            failed: None,
        })
    }

    /// With another sample period than the configuration's (`kerf run
    /// --period`): refused outside the range the planner plans for.
    pub fn with_period(mut self, period_s: f64) -> Result<Self, InterpError> {
        let mut limits = self.planner.limits().clone();
        limits.period_s = period_s;
        let names: Vec<&str> = self.names.iter().map(String::as_str).collect();
        limits.validate(&names)?;
        self.period_s = period_s;
        let window = self.planner.smoothing_window();
        self.planner = Planner::new(limits);
        self.planner.set_smoothing_window(window);
        Ok(self)
    }

    /// Checks every sample (on by default in debug builds): see
    /// [`crate::verify`].
    pub fn with_verify(mut self, on: bool) -> Self {
        self.set_verify(on);
        self
    }

    /// As [`Self::with_verify`]; takes effect from the first sample (a
    /// stream already started keeps its setting).
    pub fn set_verify(&mut self, on: bool) {
        if !self.started {
            self.verify = on;
        }
    }

    /// Whether every sample is checked.
    pub fn verifies(&self) -> bool {
        self.verify
    }

    /// The checker, once the first sample is out (with verification on): the
    /// worst of everything it measured.
    pub fn verifier(&self) -> Option<&Verifier<D>> {
        self.verifier.as_ref()
    }

    pub fn planner(&self) -> &Planner<D> {
        &self.planner
    }
    pub fn planner_mut(&mut self) -> &mut Planner<D> {
        &mut self.planner
    }
    pub fn interpolator(&self) -> &T {
        &self.interp
    }
    /// The position of the last sample.
    pub fn position(&self) -> Point<D> {
        self.position
    }

    /// Feeds one canonical move.
    pub fn push(&mut self, mv: Move) -> Result<(), InterpError> {
        let line = mv.line;
        // G64 P Q, G61: smoothing of the G1 moves that follow (modal).
        let smoothing = if self.smoothing_off {
            None
        } else {
            smoothing_for(&mv, &self.smoothing)
        };
        self.planner.set_smoothing(smoothing);
        let tolerance = match &mv.kind {
            MoveKind::Rapid(_) => Some(self.corner_tolerance_mm),
            MoveKind::Line { path, .. }
            | MoveKind::Arc { path, .. }
            | MoveKind::Nurbs { path, .. } => match path {
                PathControl::ExactStop => None,
                PathControl::Blend { tolerance_mm, .. } => {
                    Some(tolerance_mm.unwrap_or(self.corner_tolerance_mm))
                }
            },
            MoveKind::Spindle(s) => {
                let rpm = match *s {
                    Spindle::Off => 0.0,
                    Spindle::Clockwise { rpm } => rpm,
                    Spindle::CounterClockwise { rpm } => -rpm,
                };
                self.planner.push_action(line, Action::Spindle { rpm });
                return Ok(());
            }
            MoveKind::Coolant { mist, flood } => {
                self.planner.push_action(
                    line,
                    Action::Coolant {
                        mist: *mist,
                        flood: *flood,
                    },
                );
                return Ok(());
            }
            MoveKind::ToolChange { tool } => {
                self.planner
                    .push_action(line, Action::ToolChange { tool: *tool });
                return Ok(());
            }
            MoveKind::Pause { optional } => {
                self.planner.push_action(
                    line,
                    Action::Pause {
                        optional: *optional,
                    },
                );
                return Ok(());
            }
            MoveKind::End => {
                self.planner.push_action(line, Action::End);
                return Ok(());
            }
            MoveKind::Dwell { .. } => None,
            // A probe move not resolved against the machine before (kerf run
            // and kerfd resolve it) runs to its end; taps stop exactly.
            MoveKind::Probe { .. } | MoveKind::Tap { .. } => None,
            MoveKind::Io(IoCommand::Digital { index, on, .. }) => {
                self.planner.push_action(
                    line,
                    Action::Output {
                        index: *index,
                        value: f64::from(u8::from(*on)),
                        analog: false,
                    },
                );
                return Ok(());
            }
            MoveKind::Io(IoCommand::Analog { index, value, .. }) => {
                self.planner.push_action(
                    line,
                    Action::Output {
                        index: *index,
                        value: *value,
                        analog: true,
                    },
                );
                return Ok(());
            }
            // M66 on a machine without inputs: the condition never comes, the
            // wait lasts its timeout (L0 reads at once).
            MoveKind::Io(IoCommand::Wait { timeout_s, .. }) => {
                self.planner.push_action(
                    line,
                    Action::Dwell {
                        seconds: *timeout_s,
                    },
                );
                return Ok(());
            }
        };
        match self.converter.convert_owned(mv)? {
            None => Ok(()),
            Some(seg) => match seg.kind {
                SegmentKind::Dwell { seconds } => {
                    self.planner.push_action(line, Action::Dwell { seconds });
                    Ok(())
                }
                SegmentKind::Motion(m) => {
                    let feed_mm_s = if m.rapid { f64::INFINITY } else { m.feed_mm_s };
                    self.planner
                        .push(PlanMove {
                            line,
                            geometry: m.path,
                            feed_mm_s,
                            blend_tolerance_mm: tolerance,
                        })
                        .map_err(|source| InterpError::Plan { line, source })
                }
            },
        }
    }

    /// Commits the last move (end of program, or a pause in the stream).
    pub fn flush(&mut self) {
        self.planner.flush();
    }

    /// The next item; `None` when at rest with nothing ahead (the program is
    /// done, a hold or pause is in effect, or the stream waits for moves).
    /// With verification on, a sample that breaks the contract is not given
    /// out: the error names it (and every later call gives the same error).
    pub fn next_item(&mut self) -> Result<Option<PlannedItem<D>>, InterpError> {
        if let Some(v) = &self.failed {
            return Err(InterpError::Verify(v.clone()));
        }
        if !self.started {
            self.started = true;
            if self.verify {
                self.verifier = Some(Verifier::new(
                    self.planner.limits(),
                    &self.names,
                    self.position,
                ));
            }
            return Ok(Some(PlannedItem::Sample(self.emit())));
        }
        let Some(out) = self.planner.next_output() else {
            let line = self.line;
            self.checked(|me| me.check_rest(line))?;
            return Ok(None);
        };
        match out {
            Output::Action { line, action } => {
                self.line = line;
                Ok(Some(PlannedItem::Action { line, action }))
            }
            Output::Sample(ps) => {
                self.line = ps.line;
                self.last_plan = Some(ps);
                let from = self.at();
                self.follow(ps.piece, ps.motion.s_mm);
                // A piece the smoother made of several moves: the line of the
                // programmed segment the tool is on.
                if let (Some(p), Some(state)) = (self.planner.piece(self.piece), &self.state)
                    && let Some(m) = p.mark_at(state.u)
                {
                    self.line = m.line;
                }
                let sample = self.emit();
                self.checked(|me| me.check(from, &sample))?;
                Ok(Some(PlannedItem::Sample(sample)))
            }
        }
    }

    /// Runs a check; a breach is kept (the sampler is done) and returned.
    fn checked(
        &mut self,
        f: impl FnOnce(&mut Self) -> Result<(), Violation>,
    ) -> Result<(), InterpError> {
        if self.verifier.is_none() {
            return Ok(());
        }
        f(self).map_err(|v| {
            let v = Box::new(v);
            self.failed = Some(v.clone());
            InterpError::Verify(v)
        })
    }

    /// Where the current state is on the planned path.
    fn at(&self) -> Option<At> {
        self.state.as_ref().map(|s| At {
            piece: self.piece,
            u: s.u,
        })
    }

    /// Checks the sample just emitted, which follows the one at `from`.
    fn check(&mut self, from: Option<At>, sample: &Sample<D>) -> Result<(), Violation> {
        let Some(v) = self.verifier.as_mut() else {
            return Ok(());
        };
        let before = v.position();
        v.sample(sample.position, sample.line)?;
        let Some(to) = self.state.as_ref().map(|s| At {
            piece: self.piece,
            u: s.u,
        }) else {
            return Ok(());
        };
        // The first motion: from the start of the first piece held.
        let from = from.unwrap_or_else(|| {
            let mut k = to.piece;
            while k > 0 && self.planner.piece(k - 1).is_some() {
                k -= 1;
            }
            At {
                piece: k,
                u: self.planner.piece(k).map_or(to.u, |p| p.u0),
            }
        });
        if before != sample.position
            && let Some(e) =
                verify::period_chord_error(&self.planner, from, to, &before, &sample.position)
        {
            v.chord(e, sample.line)?;
        }
        if let Some((d, tol)) = verify::path_deviation(&self.planner, to, &sample.position) {
            v.deviation(d, tol, sample.line)?;
        }
        Ok(())
    }

    /// At rest with nothing to do now: the stream stays at rest, and unless
    /// held (or aborted) it rests where the committed motion ends.
    fn check_rest(&mut self, line: u32) -> Result<(), Violation> {
        let Some(v) = self.verifier.as_mut() else {
            return Ok(());
        };
        v.at_rest(line)?;
        if !self.planner.is_held()
            && !self.planner.is_aborted()
            && let Some(last) = self.planner.last_piece()
        {
            v.end_point(last.end, line)?;
        }
        Ok(())
    }

    /// The planner's tangential state and active limit at the last sample
    /// (`None` before the first planned one).
    pub fn last_plan(&self) -> Option<kerf_plan::PlannedSample> {
        self.last_plan
    }

    /// A sample at the current position now (the machine held at rest).
    pub fn rest_sample(&mut self) -> Result<Sample<D>, InterpError> {
        if let Some(v) = &self.failed {
            return Err(InterpError::Verify(v.clone()));
        }
        let sample = self.emit();
        self.checked(|me| match me.verifier.as_mut() {
            Some(v) => v.sample(sample.position, sample.line),
            None => Ok(()),
        })?;
        Ok(sample)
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

    /// The samples of a feed hold begun after the last sample, without
    /// changing what comes next ([`Planner::brake_preview`] followed by the
    /// interpolator on copies of its state): what the machine must do if the
    /// samples after the last one never come (the realtime loop's braking
    /// tail). Empty when at rest. False when the stop takes more than `max`
    /// periods.
    pub fn braking_tail(&mut self, max: usize, out: &mut Vec<Sample<D>>) -> bool
    where
        T: Clone,
    {
        out.clear();
        if !self.started {
            return true;
        }
        let mut plan = std::mem::take(&mut self.tail_plan);
        let complete = self.planner.brake_preview(max, &mut plan);
        let saved = (
            self.piece,
            self.state,
            self.s_actual,
            self.position,
            self.cursor,
            self.interp.clone(),
            self.next_index,
        );
        for &(piece, s) in &plan {
            self.follow(piece, s);
            out.push(self.emit());
        }
        (
            self.piece,
            self.state,
            self.s_actual,
            self.position,
            self.cursor,
            self.interp,
            self.next_index,
        ) = saved;
        self.tail_plan = plan;
        complete
    }

    /// Moves the tool to arc length `s` of the program, on piece `piece`
    /// (pieces are numbered consecutively; the ones passed over ended exactly
    /// where the next begins).
    fn follow(&mut self, piece: u64, s: f64) {
        if self.state.is_none() || self.piece != piece {
            let Some(p) = self.planner.piece(piece) else {
                return;
            };
            self.piece = piece;
            self.state = Some(State::at_start(p));
            self.s_actual = p.s0_mm;
        }
        let Some(p) = self.planner.piece(piece) else {
            return;
        };
        let Some(state) = self.state.as_mut() else {
            return;
        };
        if s >= p.s1_mm() {
            self.s_actual = p.s1_mm();
            state.u = p.u1;
            state.point = p.end;
            self.position = p.end;
            return;
        }
        let ds = s - self.s_actual;
        if ds <= 0.0 {
            return;
        }
        let u_from = state.u;
        self.interp.advance(p, state, ds);
        let u_to = state.u;
        // One Gauss-Legendre rule over the step, exact to rounding on a
        // smooth stretch; across a knot (where the parametric speed may jump)
        // the curve's own arc length, span by span.
        let crosses_knot = match &p.geometry {
            kerf_geom::Geometry::Nurbs(n) => {
                let k = n.knots();
                let i = k.partition_point(|&x| x <= u_from);
                k.get(i).is_some_and(|&x| x < u_to)
            }
            _ => false,
        };
        let travelled = if crosses_knot {
            p.geometry.arc_length(u_from, u_to)
        } else {
            kerf_geom::quad::gauss16(
                &mut |u| p.geometry.derivs::<2>(u, &mut self.cursor)[1].norm(),
                u_from,
                u_to,
            )
        };
        // A chord of length ds spans an arc longer by about ds³κ²/24, a
        // thousandth of ds where a step turns by 6 degrees. A step that went
        // much further found a second root of the chord equation, beyond a
        // corner of the path (where the distance from the last point comes
        // back to ds): the point at the planned arc length instead.
        if travelled > ds * (1.0 + 1e-3) + 1e-12 {
            let u = p.u_at_length(s - p.s0_mm);
            let [point, d1, d2] = p.geometry.derivs::<3>(u, &mut self.cursor);
            (state.u, state.point, state.d1, state.d2) = (u, point, d1, d2);
            self.s_actual = s;
        } else {
            self.s_actual += travelled;
        }
        self.position = state.point;
    }
}
