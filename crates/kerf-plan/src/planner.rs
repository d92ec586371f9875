//! The planner: moves in, one tangential motion state per sample period out.
//!
//! Moves arrive one at a time ([`Planner::push`]). The newest motion stays
//! pending until the next one arrives, because its end may still be blended
//! into the next move's start; [`Planner::flush`] commits it (end of program,
//! or a pause in the stream: the machine then comes to rest at its end).
//! Committed pieces are described to the window as nodes; the generator walks
//! the window one period at a time ([`Planner::next`]).
//!
//! Non-motion actions (spindle, coolant, tool change, pause, dwell, end) take
//! effect with the machine at rest at the point of the program where they
//! stand: the path comes to a stop there, the action is emitted, and motion
//! resumes (a dwell holds position for its duration).

use std::collections::VecDeque;
use std::sync::Arc;

use kerf_geom::{Geometry, Path, Point};

use crate::blend::{Join, join};
use crate::generator::Generator;
use crate::limits::Limits;
use crate::piece::Piece;
use crate::quintic::Motion;
use crate::smooth::{self, LineMap, SmoothStats, Smoother, Smoothing};
use crate::speed::{curvature_jump_speed, peak_speed_limit};
use crate::window::{Limit, Node, Window};

/// A motion for the planner.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanMove<const D: usize> {
    pub line: u32,
    pub geometry: Geometry<D>,
    /// Programmed feed, mm/s; `f64::INFINITY` for a rapid.
    pub feed_mm_s: f64,
    /// How the move joins the next: `None` stops exactly at its end (G61),
    /// `Some(t)` blends within `t` mm (G64 P, or the configured tolerance).
    pub blend_tolerance_mm: Option<f64>,
}

/// A non-motion action, executed at rest.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Spindle off (0), clockwise (> 0) or counter-clockwise (< 0) at |rpm|.
    Spindle {
        rpm: f64,
    },
    Coolant {
        mist: bool,
        flood: bool,
    },
    /// M6, a manual tool change: the planner holds (as a feed hold) until
    /// resumed, once the operator has changed the tool.
    ToolChange {
        tool: u32,
    },
    /// M62-M65, M67, M68: output `index` (digital: 0 or 1; analog: the value).
    Output {
        index: u32,
        value: f64,
        analog: bool,
    },
    /// M0 / M1: the planner holds (as a feed hold) until resumed.
    Pause {
        optional: bool,
    },
    /// G4: the position is held for this long.
    Dwell {
        seconds: f64,
    },
    /// M2 / M30.
    End,
}

/// One period of the plan.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannedSample {
    /// Tangential state at the end of the period (arc length of the program).
    pub motion: Motion,
    /// Global index of the piece holding `motion.s_mm`.
    pub piece: u64,
    /// What limited the speed.
    pub limit: Limit,
    /// Source line being executed.
    pub line: u32,
}

/// What the planner gives each call to [`Planner::next`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Output {
    Sample(PlannedSample),
    /// An action reached (the machine is at rest); takes no time.
    Action {
        line: u32,
        action: Action,
    },
}

/// Why a move was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error(
        "line {line}: the move does not start where the previous one ended ({gap_mm:.6} mm apart)"
    )]
    Discontinuous { line: u32, gap_mm: f64 },
    #[error(
        "line {line}: feed {feed_mm_s} mm/s is not a number of at least {min} mm/s (the slowest the planner plans)",
        min = crate::limits::MIN_FEED_MM_S
    )]
    Feed { line: u32, feed_mm_s: f64 },
    #[error("the machine was aborted: reset it before new motion")]
    Aborted,
}

#[derive(Debug, Clone)]
struct Pending<const D: usize> {
    piece: Piece<D>,
    /// Length before any trim, mm: each end may give a blend half of it.
    original_mm: f64,
    tolerance_mm: Option<f64>,
    /// Speed cap for the first node (a curvature step from the previous piece).
    start_cap: f64,
    start_stop: bool,
}

/// The planner. See the module comment.
#[derive(Debug, Clone)]
pub struct Planner<const D: usize> {
    /// The machine's limits, as given (what the samples are checked against).
    given: Limits<D>,
    /// What the planner plans with: the given limits, each axis' jerk at most
    /// what changes its acceleration from nothing to the limit over four
    /// generator steps (see [`Planner::new`]).
    limits: Limits<D>,
    window: Window<D>,
    generator: Generator<D>,
    pieces: VecDeque<Piece<D>>,
    /// Global index of `pieces[0]`.
    first_piece: u64,
    /// Index into `pieces` of the piece at the generator's position.
    piece_at: usize,
    /// Global index of the piece of the last sample.
    sample_piece: u64,
    pending: Option<Pending<D>>,
    /// Arc length where committed motion ends, mm.
    s_end: f64,
    /// Sequence number the next pushed move gets.
    next_seq: u64,
    /// Actions waiting for the machine to reach their arc length at rest.
    actions: VecDeque<(f64, u32, Action, u64)>,
    /// Periods of dwell left to hold.
    dwell_periods: u64,
    /// Sequence number of the dwell being held.
    dwell_seq: u64,
    nodes: Vec<Node<D>>,
    moves_committed: u64,
    aborted: bool,
    line: u32,
    /// Smoothing in effect for the next moves (None: every move as programmed).
    smoothing: Option<Smoothing>,
    smoother: Smoother<D>,
    smoothed: Vec<smooth::Output<D>>,
    /// Where the last move taken ends (the next must start there).
    last_end: Option<Point<D>>,
}

/// Moves the smoother holds at most unless told otherwise.
pub const SMOOTHING_WINDOW_MOVES: usize = 256;

impl<const D: usize> Planner<D> {
    /// A planner for a machine with `limits`.
    ///
    /// A jerk limit that lets an axis' acceleration go from nothing to its
    /// limit in less than a few generator steps is more than the planner can
    /// use: its look-ahead assumes acceleration ramps it can follow step by
    /// step, and a ramp shorter than a step is followed by overshooting it
    /// (the acceleration swinging from limit to limit every period, the speed
    /// over its limit between samples). The planner plans with each axis'
    /// jerk at most A / (4 Ts) for its step Ts; less jerk is always within the
    /// limit.
    pub fn new(limits: Limits<D>) -> Self {
        let given = limits.clone();
        let mut limits = limits;
        let step = crate::generator::step_s(limits.period_s);
        for (j, a) in limits.jerk_mm_s3.iter_mut().zip(&limits.accel_mm_s2) {
            *j = j.min(a / (4.0 * step));
        }
        Self {
            given,
            limits,
            window: Window::new(),
            generator: Generator::at_rest(0.0),
            pieces: VecDeque::new(),
            first_piece: 0,
            piece_at: 0,
            sample_piece: 0,
            pending: None,
            s_end: 0.0,
            next_seq: 0,
            actions: VecDeque::new(),
            dwell_periods: 0,
            dwell_seq: 0,
            nodes: Vec::new(),
            moves_committed: 0,
            aborted: false,
            line: 0,
            smoothing: None,
            smoother: Smoother::new(SMOOTHING_WINDOW_MOVES),
            smoothed: Vec::new(),
            last_end: None,
        }
    }

    /// Smoothing for the moves pushed from now on (modal, as G64 P Q sets
    /// it): runs of short straight feed moves become curves within its
    /// tolerance (`smooth`). `None` plans every move as programmed. A change
    /// ends the run being smoothed.
    pub fn set_smoothing(&mut self, smoothing: Option<Smoothing>) {
        self.smoothing = smoothing.filter(|s| s.tolerance_mm > 0.0);
    }

    /// The most moves the smoother holds before it emits a piece of curve
    /// (keep it well below what a streaming sender may queue).
    pub fn set_smoothing_window(&mut self, moves: usize) {
        self.smoother.set_window_moves(moves);
    }

    /// The smoother's window, moves.
    pub fn smoothing_window(&self) -> usize {
        self.smoother.window_moves()
    }

    /// What the smoother did so far.
    pub fn smoothing_stats(&self) -> SmoothStats {
        self.smoother.stats()
    }

    /// The machine's limits as given (what the samples are checked against),
    /// not the tightened ones it plans with.
    #[allow(clippy::misnamed_getters)]
    pub fn limits(&self) -> &Limits<D> {
        &self.given
    }

    pub fn window(&self) -> &Window<D> {
        &self.window
    }

    pub fn generator(&self) -> &Generator<D> {
        &self.generator
    }

    /// The piece with global index `index`, if still held.
    pub fn piece(&self, index: u64) -> Option<&Piece<D>> {
        index
            .checked_sub(self.first_piece)
            .and_then(|i| self.pieces.get(i as usize))
    }

    /// Pieces committed and not yet passed (look-ahead depth).
    pub fn pieces_ahead(&self) -> usize {
        self.pieces.len().saturating_sub(self.piece_at)
    }

    /// Brings the look-ahead envelope up to date (done before every period; a
    /// caller that pushes many moves between periods may call it to spread the
    /// work).
    pub fn refresh(&mut self) {
        self.window
            .refresh_after(&self.limits, self.generator.motion().s_mm);
    }

    /// Drops everything but the newest `keep` pieces, as if the machine had
    /// executed them (benchmarks of planning alone). The generator is moved to
    /// rest at the start of what is kept.
    pub fn forget_behind(&mut self, keep: usize) {
        let drop = self.pieces.len().saturating_sub(keep);
        if drop == 0 {
            return;
        }
        for _ in 0..drop {
            self.pieces.pop_front();
        }
        self.first_piece += drop as u64;
        self.piece_at = 0;
        let s = self.pieces.front().map_or(self.s_end, |p| p.s0_mm);
        let mut k = self.window.first_index();
        while self.window.get(k + 1).is_some_and(|n| n.s_mm <= s) {
            k += 1;
        }
        self.window.drop_before(k);
        self.generator = Generator::at_rest(s);
    }

    /// Whether a motion is waiting for its successor before it is committed.
    pub fn has_pending(&self) -> bool {
        self.pending.is_some() || !self.smoother.is_empty()
    }

    /// The motion waiting for its successor, as it stands (its start may
    /// already be trimmed for a blend into it).
    pub fn pending_piece(&self) -> Option<&Piece<D>> {
        self.pending.as_ref().map(|p| &p.piece)
    }

    /// The last committed piece: where committed motion ends.
    pub fn last_piece(&self) -> Option<&Piece<D>> {
        self.pieces.back()
    }

    /// Adds a motion.
    pub fn push(&mut self, mv: PlanMove<D>) -> Result<(), PlanError> {
        if self.aborted {
            return Err(PlanError::Aborted);
        }
        if mv.feed_mm_s.is_nan() || mv.feed_mm_s < crate::limits::MIN_FEED_MM_S {
            return Err(PlanError::Feed {
                line: mv.line,
                feed_mm_s: mv.feed_mm_s,
            });
        }
        let length = mv.geometry.length();
        if length.is_nan() || length <= 0.0 {
            self.next_seq += 1;
            return Ok(());
        }
        if let Some(end) = self.last_end {
            let gap = (end - mv.geometry.start()).norm();
            if gap > 1e-6 {
                return Err(PlanError::Discontinuous {
                    line: mv.line,
                    gap_mm: gap,
                });
            }
        }
        let seq = self.next_seq;
        self.next_seq += 1;
        self.last_end = Some(mv.geometry.end());
        let mut out = std::mem::take(&mut self.smoothed);
        let taken = self.smoother.route(
            mv.line,
            seq,
            &mv.geometry,
            mv.feed_mm_s,
            mv.blend_tolerance_mm,
            self.smoothing.as_ref(),
            &mut out,
        );
        self.take_smoothed(out);
        if taken {
            return Ok(());
        }
        self.push_piece(
            mv.geometry,
            mv.line,
            mv.feed_mm_s,
            mv.blend_tolerance_mm,
            seq,
            None,
        )
    }

    /// Ends the run being smoothed: what the smoother holds is planned.
    fn finish_smoothing(&mut self) {
        if self.smoother.is_empty() {
            return;
        }
        let mut out = std::mem::take(&mut self.smoothed);
        self.smoother.finish(&mut out);
        self.take_smoothed(out);
    }

    /// Plans the smoother's output (it joins exactly: no error can come of it).
    fn take_smoothed(&mut self, mut out: Vec<smooth::Output<D>>) {
        for o in out.drain(..) {
            let first = o.lines.marks()[0];
            let r = self.push_piece(
                o.geometry,
                first.line,
                o.feed_mm_s,
                o.blend_tolerance_mm,
                first.seq,
                Some(o.lines),
            );
            debug_assert!(r.is_ok(), "smoothed piece refused: {r:?}");
        }
        self.smoothed = out;
    }

    /// A piece of path (a move, or what the smoother made of several).
    fn push_piece(
        &mut self,
        geometry: Geometry<D>,
        line: u32,
        feed_mm_s: f64,
        blend_tolerance_mm: Option<f64>,
        seq: u64,
        lines: Option<Arc<LineMap>>,
    ) -> Result<(), PlanError> {
        let length = geometry.length();
        if length.is_nan() || length <= 0.0 {
            return Ok(());
        }
        let mut piece = Piece::whole(geometry, line, feed_mm_s);
        piece.seq = seq;
        piece.lines = lines;
        let mut next = Pending {
            original_mm: piece.length_mm,
            piece,
            tolerance_mm: blend_tolerance_mm,
            start_cap: f64::INFINITY,
            start_stop: false,
        };
        match self.pending.take() {
            Some(mut prev) => {
                let gap = (prev.piece.end - next.piece.start).norm();
                if gap > 1e-6 {
                    self.pending = Some(prev);
                    return Err(PlanError::Discontinuous {
                        line: next.piece.line,
                        gap_mm: gap,
                    });
                }
                let max_a = (0.5 * prev.original_mm).min(prev.piece.length_mm * 0.999);
                let max_b = 0.5 * next.original_mm;
                match join(&prev.piece, &next.piece, prev.tolerance_mm, max_a, max_b) {
                    Join::Tangent => {
                        let ka = prev
                            .piece
                            .geometric(prev.piece.u1, &mut Default::default())
                            .curvature;
                        let kb = next
                            .piece
                            .geometric(next.piece.u0, &mut Default::default())
                            .curvature;
                        let cap = curvature_jump_speed(&ka, &kb, &self.limits);
                        next.start_cap = cap;
                        self.commit(prev, cap, false);
                    }
                    Join::Stop => {
                        next.start_stop = true;
                        self.commit(prev, 0.0, true);
                    }
                    Join::Blend { trim_mm, blend }
                        if stop_beats_blend(
                            &blend,
                            prev.piece.feed_mm_s.min(next.piece.feed_mm_s),
                            trim_mm,
                            max_a.min(max_b),
                            &self.limits,
                        ) =>
                    {
                        next.start_stop = true;
                        self.commit(prev, 0.0, true);
                    }
                    Join::Blend { trim_mm, blend } => {
                        prev.piece = prev.piece.trimmed(0.0, trim_mm);
                        let ka = prev
                            .piece
                            .geometric(prev.piece.u1, &mut Default::default())
                            .curvature;
                        let cap_a =
                            curvature_jump_speed(&ka, &kerf_geom::Point::zeros(), &self.limits);
                        self.commit(prev, cap_a, false);
                        let blend = Pending {
                            original_mm: blend.length_mm,
                            piece: *blend,
                            tolerance_mm: None,
                            start_cap: f64::INFINITY,
                            start_stop: false,
                        };
                        self.commit(blend, f64::INFINITY, false);
                        next.piece = next.piece.trimmed(trim_mm, 0.0);
                        let kb = next
                            .piece
                            .geometric(next.piece.u0, &mut Default::default())
                            .curvature;
                        next.start_cap =
                            curvature_jump_speed(&kerf_geom::Point::zeros(), &kb, &self.limits);
                    }
                }
            }
            None => {
                if let Some(last) = self.pieces.back() {
                    let gap = (last.end - next.piece.start).norm();
                    if gap > 1e-6 {
                        return Err(PlanError::Discontinuous {
                            line: next.piece.line,
                            gap_mm: gap,
                        });
                    }
                    // The previous motion was flushed: join it exactly.
                    next.start_stop = true;
                    self.window
                        .refresh_after(&self.limits, self.generator.motion().s_mm);
                    self.window.stop_at_last(&self.limits);
                }
            }
        }
        self.pending = Some(next);
        Ok(())
    }

    /// Adds an action: the path stops where it stands. Returns the action's
    /// sequence number (moves and actions share one count).
    pub fn push_action(&mut self, line: u32, action: Action) -> u64 {
        self.flush();
        let seq = self.next_seq;
        self.next_seq += 1;
        self.actions.push_back((self.s_end, line, action, seq));
        seq
    }

    /// Every move and action with a sequence number below this is executed:
    /// the machine has passed the end of the move, or emitted the action.
    pub fn done_seq(&self) -> u64 {
        let mut done = self.next_seq;
        if let Some(p) = &self.pending {
            done = done.min(p.piece.seq);
        }
        if let Some(&(_, _, _, seq)) = self.actions.front() {
            done = done.min(seq);
        }
        if let Some(seq) = self.smoother.first_seq() {
            done = done.min(seq);
        }
        if self.dwell_periods > 0 {
            // The dwell's action was emitted, but it is not over.
            done = done.min(self.dwell_seq);
        }
        let s = self.generator.motion().s_mm;
        for p in self.pieces.iter().skip(self.piece_at) {
            if p.s1_mm() > s || !self.generator.is_at_rest() {
                done = done.min(p.mark_at_s(s).map_or(p.seq, |m| m.seq));
                break;
            }
        }
        done
    }

    /// Sequence number the next move or action will get.
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// Commits the pending motion: the machine comes to rest at its end unless
    /// more motion arrives before it gets there (then it stops there anyway, a
    /// corner decided after the fact cannot be blended).
    pub fn flush(&mut self) {
        self.finish_smoothing();
        if let Some(p) = self.pending.take() {
            self.commit(p, f64::INFINITY, false);
        }
    }

    fn commit(&mut self, p: Pending<D>, end_cap: f64, end_stop: bool) {
        let mut piece = p.piece;
        piece.s0_mm = self.s_end;
        self.nodes.clear();
        piece.nodes(&self.limits, &mut self.nodes);
        // A stop or a speed cap at a piece's end holds at that point only: it
        // goes on a node of its own at the same arc length, so the speed limits
        // of the piece's inside stay those of its geometry.
        let point_limit = |n: &Node<D>, v: f64| {
            let mut c = n.clone();
            c.v_limit_mm_s = v;
            c.limit = Limit::Corner;
            c
        };
        let start_limit = if p.start_stop { 0.0 } else { p.start_cap };
        if let Some(first) = self.nodes.first()
            && start_limit < first.v_limit_mm_s
        {
            let c = point_limit(first, start_limit);
            self.nodes.insert(0, c);
        }
        let end_limit = if end_stop { 0.0 } else { end_cap };
        if let Some(last) = self.nodes.last()
            && end_limit < last.v_limit_mm_s
        {
            let c = point_limit(last, end_limit);
            self.nodes.push(c);
        }
        self.s_end = piece.s1_mm();
        self.pieces.push_back(piece);
        self.moves_committed += 1;
        self.window.extend_lazy(self.nodes.drain(..));
        self.generator.revise(&self.window);
    }

    /// The next period (or action). `None` when at rest with nothing committed
    /// ahead: the program is done, or the stream waits for more moves.
    pub fn next_output(&mut self) -> Option<Output> {
        let s = self.generator.motion().s_mm;
        if self.generator.is_at_rest()
            && let Some(&(at, line, action, seq)) = self.actions.front()
            && at <= s + 1e-9
        {
            self.actions.pop_front();
            if let Action::Dwell { seconds } = action {
                // 1e-9 absorbs the rounding of seconds / period.
                self.dwell_periods = (seconds / self.limits.period_s - 1e-9).ceil().max(0.0) as u64;
                self.dwell_seq = seq;
            }
            if let Action::Pause { .. } | Action::ToolChange { .. } = action {
                self.generator.set_hold(true);
            }
            self.line = line;
            return Some(Output::Action { line, action });
        }
        if self.dwell_periods > 0 {
            // At rest for the dwell: its own line, and nothing but the
            // program holding the machine (not the last move's limit).
            self.dwell_periods -= 1;
            return Some(Output::Sample(PlannedSample {
                motion: self.generator.motion(),
                piece: self.first_piece + self.piece_at as u64,
                limit: Limit::End,
                line: self.line,
            }));
        }
        if self.generator.is_idle(&self.window)
            || (self.generator.is_held() && self.generator.is_at_rest())
        {
            return None;
        }
        // A long period is generated in steps (see `generator::step_s`). Come
        // to rest (at a stop, a corner, where an action waits), the period
        // ends there: the sample is the stop itself, and the machine leaves it
        // in a period of its own (a period that passed through a corner would
        // cut it, and an action must take effect before the machine moves on).
        self.generator.begin_period();
        for _ in 0..crate::generator::steps_per_period(self.limits.period_s) {
            self.window
                .refresh_after(&self.limits, self.generator.motion().s_mm);
            self.generator.step(&self.window, &self.limits);
            if self.generator.is_at_rest() {
                break;
            }
        }
        let out = self.sample_here();
        // Keep the nodes a curvature step behind the state could still be felt
        // from (the generator reserves jerk for it), drop the rest.
        let keep_s = self.generator.motion().s_mm - self.generator.keep_behind_mm(&self.limits);
        let mut k = self.window.first_index();
        let current = self.generator.node_index();
        while k < current && self.window.get(k + 1).is_some_and(|n| n.s_mm <= keep_s) {
            k += 1;
        }
        self.window.drop_before(k);
        // Pieces passed are dropped, but the one before the previous sample's
        // stays: a sample's path back to the previous one (every piece it
        // crossed, and the move a blend leaves) can still be looked at, by the
        // sample stream's checker (`kerf_interp::verify`).
        let here = self.first_piece + self.piece_at as u64;
        let keep_from = self.sample_piece.min(here).saturating_sub(1);
        while self.piece_at > 0 && self.first_piece < keep_from {
            self.pieces.pop_front();
            self.first_piece += 1;
            self.piece_at -= 1;
        }
        self.sample_piece = here;
        Some(out)
    }

    fn sample_here(&mut self) -> Output {
        let m = self.generator.motion();
        // The piece holding s (the first one, at a junction).
        while self.piece_at + 1 < self.pieces.len() && self.pieces[self.piece_at].s1_mm() < m.s_mm {
            self.piece_at += 1;
        }
        let piece = self.first_piece + self.piece_at as u64;
        if let Some(p) = self.pieces.get(self.piece_at) {
            self.line = p.mark_at_s(m.s_mm).map_or(p.line, |m| m.line);
        }
        Output::Sample(PlannedSample {
            motion: m,
            piece,
            limit: self.generator.limit(),
            line: self.line,
        })
    }

    /// Feed hold: decelerate along the path within every limit and stay at rest.
    pub fn hold(&mut self) {
        self.generator.set_hold(true);
    }

    /// Resume after a hold or a pause.
    pub fn resume(&mut self) {
        if !self.aborted {
            self.generator.set_hold(false);
        }
    }

    /// Whether a hold (or pause) is in effect.
    pub fn is_held(&self) -> bool {
        self.generator.is_held()
    }

    /// Feed override, 0.1 ..= 2.0 (10% to 200%); hard limits still apply.
    pub fn set_feed_override(&mut self, scale: f64) {
        let scale = scale.clamp(0.1, 2.0);
        if scale != self.window.feed_scale() {
            self.window.set_feed_scale(scale, &self.limits);
            self.generator.revise(&self.window);
        }
    }

    pub fn feed_override(&self) -> f64 {
        self.window.feed_scale()
    }

    /// Abort: stop as fast as the limits allow; refuse new motion until reset.
    /// Everything not yet executed is discarded once at rest.
    pub fn abort(&mut self) {
        self.aborted = true;
        self.generator.set_hold(true);
        self.pending = None;
        self.smoother.clear();
        self.actions.clear();
        self.dwell_periods = 0;
    }

    pub fn is_aborted(&self) -> bool {
        self.aborted
    }

    /// The periods of a feed hold begun now, without changing the plan: the
    /// stop the machine would make along the path within every limit if
    /// nothing more were computed (the realtime loop's braking tail for an
    /// underrun, `kerf_rt::job`). Into `out`, one `(piece, arc length)` per
    /// period until at rest; empty when at rest already. False when the stop
    /// takes more than `max` periods (`out` then holds the first `max`).
    pub fn brake_preview(&mut self, max: usize, out: &mut Vec<(u64, f64)>) -> bool {
        out.clear();
        if self.dwell_periods > 0 || self.generator.is_at_rest() {
            return true;
        }
        self.window.refresh(&self.limits);
        let mut g = self.generator.clone();
        g.set_hold(true);
        let mut piece_at = self.piece_at;
        while !g.is_at_rest() {
            if out.len() >= max {
                return false;
            }
            let m = g.step(&self.window, &self.limits);
            while piece_at + 1 < self.pieces.len() && self.pieces[piece_at].s1_mm() < m.s_mm {
                piece_at += 1;
            }
            out.push((self.first_piece + piece_at as u64, m.s_mm));
        }
        true
    }

    /// Clears an abort once at rest, discarding the rest of the program.
    pub fn reset(&mut self) {
        let s = self.generator.motion().s_mm;
        self.first_piece += self.pieces.len() as u64;
        self.window = Window::new();
        self.generator = Generator::at_rest(s);
        self.pieces.clear();
        self.piece_at = 0;
        self.pending = None;
        self.smoother.clear();
        self.last_end = None;
        self.actions.clear();
        self.dwell_periods = 0;
        self.s_end = s;
        self.aborted = false;
    }
}

/// Whether stopping exactly at a corner is quicker than crossing its blend.
/// A sharp corner within a tight tolerance gets a short blend whose change of
/// curvature caps its speed at a crawl (a 90° corner within 0.01 mm: 0.74
/// mm/s over 0.046 mm, 62 ms); slowing down to that speed costs nearly what a
/// stop costs, and the crawl comes on top. Both are estimated as the time
/// lost against running at the feed F: a jerk-limited change of speed by dv
/// (jerk j, acceleration A) lasts T = 2 sqrt(dv / j), or dv / A + A / j where
/// the acceleration saturates, and loses T dv / (2 F). The blend loses two
/// changes by F - v_b and its length at v_b instead of F; the stop loses two
/// changes by F and runs the legs the blend cuts (2 trim - L) at F. F is at
/// most the speed reachable on the legs (half of each move). The jerk
/// and acceleration are the shares the planner brakes and starts with (the
/// estimate only compares the two; `corner_stop.rs` checks the choice on a
/// sweep of deflections and tolerances).
fn stop_beats_blend<const D: usize>(
    blend: &Piece<D>,
    feed_mm_s: f64,
    trim_mm: f64,
    leg_mm: f64,
    limits: &Limits<D>,
) -> bool {
    let Some((kappa, rate)) = blend.peaks else {
        return false;
    };
    let s = limits.shares;
    let j = (1.0 - s.jerk_curvature - s.jerk_coupling).max(0.1) * limits.min_jerk();
    // The speed the machine can have on the legs: at most what it reaches
    // from rest over `leg_mm` (jerk-limited, s = v^(3/2) / sqrt(j)). On a
    // chain of tiny segments it never gets near the feed, and a stop at
    // every one of their corners would cost far more than crawling them.
    let reach = (leg_mm * leg_mm * j).cbrt();
    let f = feed_mm_s
        .min(
            limits
                .vel_mm_s
                .iter()
                .copied()
                .fold(f64::INFINITY, f64::min),
        )
        .min(reach);
    let (v_cap, _) = peak_speed_limit(kappa, rate, limits);
    let v_b = v_cap.min(f);
    if v_b.is_nan() || v_b <= 0.0 || !f.is_finite() || v_b >= f {
        return false;
    }
    let a = s.accel_envelope * limits.min_accel();
    let loss_at = |dv: f64, j: f64| {
        let t = if dv <= a * a / j {
            2.0 * (dv / j).sqrt()
        } else {
            dv / a + a / j
        };
        t * dv / (2.0 * f)
    };
    let l = blend.length_mm;
    let blend_s = 2.0 * loss_at(f - v_b, j) + l / v_b - l / f;
    // The stop itself is landed by a quintic with most of the jerk where
    // the way in is straight (`Generator::approach_limits`): about 0.6 J
    // for a bang-bang stop's time.
    let j_stop = (0.6 * limits.min_jerk()).max(j);
    let stop_s = loss_at(f, j_stop) + loss_at(f, j) + (2.0 * trim_mm - l).max(0.0) / f;
    stop_s < blend_s
}
