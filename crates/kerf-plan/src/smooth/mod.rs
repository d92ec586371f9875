//! The path smoother: runs of consecutive short G1 moves (what a CAM system
//! sends for a curve) become one curvature-continuous curve within the path
//! tolerance of the programmed polyline, before the planner sees them.
//!
//! Why: every junction of a polyline is a corner. Blended one by one
//! (`blend.rs`), each tiny corner's curvature rises from zero and falls back
//! within a fraction of a segment, and the jerk limit on the rate of change
//! of curvature (v³ |dK/ds| <= J) caps the speed at a few mm/s however small
//! the corner. A curve through the whole run has the curvature of the shape
//! the polyline stands for, changing at the rate of that shape.
//!
//! How (`docs/planner.md`, "Smoothing", has the reasoning and the
//! literature):
//!
//! 1. **Runs.** A run is a maximal sequence of G1 moves at one feed, in one
//!    path mode (G64 with the same P and Q), each no longer than
//!    `max_segment_mm`, turning at each vertex by at most `corner_rad`. A
//!    vertex turning by more is a real corner: the run ends there and the
//!    planner blends the corner as it does any other. Anything else (a rapid,
//!    an arc, a NURBS, a dwell, an M code, a tool change, a stop, a change of
//!    feed or of G61/G64) ends the run.
//! 2. **Naive CAM (G64 Q).** With Q, consecutive moves whose vertices all lie
//!    within Q of the line from the first to the last are merged into that
//!    one line first (LinuxCNC's canon does the same), at most 100 at a time.
//! 3. **Fit.** Over a window of the run, a cubic B-spline in the polyline's
//!    arc length is fitted by least squares to the vertices (and points along
//!    long segments), with a small penalty on its third derivative. Knots
//!    start coarse; every span whose data lie further than 0.8 tolerance
//!    from the curve is split, and the fit repeated. The curve starts exactly
//!    on the run's first vertex and ends exactly on its last.
//! 4. **Check.** The part about to be emitted is checked both ways against
//!    the polyline (`hausdorff`): curve to polyline through the convex hulls
//!    of its Bézier pieces, vertices to curve by projection. A span that
//!    fails is split and the window refitted.
//! 5. **Stream.** A window holds at most `window_moves` moves (and 40 mm of
//!    polyline). When full, the first half of its curve (up to a knot) is
//!    emitted as a clamped NURBS and the rest refitted with the next moves;
//!    the next piece starts with the emitted one's position and first and
//!    second derivatives, so the curve is C2 (curvature-continuous) across
//!    the pieces. The planner sees a chain of tangent NURBS pieces.
//! 6. **When a fit cannot be made** within the tolerance (a feature sharper
//!    than the tolerance allows a curve to follow, below the corner
//!    threshold), the run is ended at the sharpest vertex near the failure,
//!    which becomes a corner; if even that fails, a straight line from where
//!    the curve stands to the next vertex (inside the tolerance: the
//!    neighbourhood of a segment is convex) and a new run from there.
//!
//! Line numbers: every emitted piece carries a [`LineMap`], where along it
//! each programmed move begins, so the machine's position names the source
//! line of the segment it is on.

// `!(x > 0.0)` on purpose: a NaN must fail the test as a non-positive value does.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Vertices are walked by index together with their neighbours.
#![allow(clippy::needless_range_loop)]

pub mod hausdorff;
pub mod spline;

use std::collections::VecDeque;
use std::sync::Arc;

use kerf_geom::{Geometry, Line, Nurbs, Point};

use hausdorff::{Polyline, distance_near};
use spline::{Datum, Fit, Spline, clamped, end_points, start_points};

/// Degree of the fitted curve: cubic, C2 (curvature-continuous) across knots
/// and across the pieces it is emitted in.
pub const DEGREE: usize = 3;

/// Longest window of polyline fitted at once, mm.
const WINDOW_MM: f64 = 40.0;

/// Longest knot span, mm.
const MAX_SPAN_MM: f64 = 5.0;

/// A new stretch of polyline starts with knots this many (mean) segments apart.
const SPAN_SEGMENTS: f64 = 24.0;

/// The polyline's direction at a vertex is taken over a chord of at least
/// this many tolerances (see `Run::fit`).
const DIRECTION_TOLERANCES: f64 = 10.0;

/// Refinement rounds of one fit.
const MAX_ROUNDS: usize = 16;

/// A new stretch of polyline gets a knot wherever it has turned by this much
/// since the last one, radians (about 10 degrees).
const SPAN_TURN: f64 = 0.17;

/// A span whose data lie further than this fraction of the tolerance from the
/// curve is split (the check itself holds the curve to the whole tolerance).
const FIT_TARGET: f64 = 0.8;

/// Smoothing length of the third-derivative penalty, in mean spacings of the
/// data: it keeps spans without data determined and irons out wiggles finer
/// than the data, nothing the data show.
const PENALTY_SPACING: f64 = 0.5;

/// A run shorter than this many tolerances stays as programmed: too short for
/// a curve to gain anything between the corners at its ends (and the
/// planner's blends into a curve that small are not worth the risk).
const MIN_RUN_TOLERANCES: f64 = 20.0;

/// A segment longer than this gets points along it for the fit, this far apart, mm.
const SAMPLE_MM: f64 = 0.25;

/// Fewest moves in a window (a smaller one waits for more moves or the run end).
const MIN_WINDOW_MOVES: usize = 8;

/// LinuxCNC merges at most this many moves into one line (G64 Q).
const NAIVE_CAM_MAX: usize = 100;

/// Where along a piece each source line begins: the machine's position on the
/// piece names the line of the programmed segment it is on.
#[derive(Debug, Clone, PartialEq)]
pub struct LineMap {
    marks: Vec<LineMark>,
}

/// A move beginning at parameter `u` of a piece.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineMark {
    pub u: f64,
    pub line: u32,
    /// The planner's sequence number of the move.
    pub seq: u64,
}

impl LineMap {
    /// A map of at least one mark, `u` non-decreasing.
    pub fn new(marks: Vec<LineMark>) -> Option<Self> {
        (!marks.is_empty()).then_some(Self { marks })
    }
    /// The move at parameter `u`: the last one beginning at or before it.
    pub fn at(&self, u: f64) -> &LineMark {
        let k = self.marks.partition_point(|m| m.u <= u);
        &self.marks[k.saturating_sub(1)]
    }
    pub fn marks(&self) -> &[LineMark] {
        &self.marks
    }
}

impl<const D: usize> crate::piece::Piece<D> {
    /// The source move at parameter `u`, for a piece the smoother made of
    /// several moves.
    pub fn mark_at(&self, u: f64) -> Option<&LineMark> {
        self.lines.as_deref().map(|m| m.at(u))
    }

    /// The same at arc length `s` of the program, the parameter taken in
    /// proportion to the arc length along the piece (the smoother's curves
    /// are parameterised by the polyline's arc length, nearly their own).
    pub fn mark_at_s(&self, s: f64) -> Option<&LineMark> {
        let m = self.lines.as_deref()?;
        let f = if self.length_mm > 0.0 {
            ((s - self.s0_mm) / self.length_mm).clamp(0.0, 1.0)
        } else {
            0.0
        };
        Some(m.at(self.u0 + f * (self.u1 - self.u0)))
    }
}

/// Smoothing in effect for the moves that follow (modal, like G64 P Q).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Smoothing {
    /// Path tolerance: the curve stays within this of the programmed
    /// polyline, and every vertex within this of the curve, mm.
    pub tolerance_mm: f64,
    /// G64 Q: moves collinear within this are merged into one line first, mm.
    pub naive_cam_mm: Option<f64>,
    /// A vertex turning by more than this is a real corner, radians.
    pub corner_rad: f64,
    /// Longest move that is smoothed, mm.
    pub max_segment_mm: f64,
}

impl Smoothing {
    /// From the machine configuration's `[smoothing]` table, with the path
    /// tolerance and Q of the program.
    pub fn from_config(
        c: &kerf_config::Smoothing,
        tolerance_mm: f64,
        naive_cam_mm: Option<f64>,
    ) -> Self {
        Self {
            tolerance_mm,
            naive_cam_mm,
            corner_rad: c.corner_deg.to_radians(),
            max_segment_mm: c.max_segment_mm,
        }
    }
}

/// A straight feed move for the smoother.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Input<const D: usize> {
    pub line: u32,
    pub seq: u64,
    pub from: Point<D>,
    pub to: Point<D>,
    pub feed_mm_s: f64,
    /// How the move's corners are blended (the planner's corner tolerance).
    pub blend_tolerance_mm: Option<f64>,
}

/// What the smoother emitted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OutputKind {
    /// A piece of a smoothed curve.
    Curve,
    /// A move as programmed (too long, alone, or after a real corner).
    Line,
    /// Moves merged into one line (G64 Q).
    Merged,
    /// A line where no curve could be fitted within the tolerance.
    Fallback,
}

/// A piece of path for the planner, with the source lines along it.
#[derive(Debug, Clone, PartialEq)]
pub struct Output<const D: usize> {
    pub geometry: Geometry<D>,
    pub feed_mm_s: f64,
    pub blend_tolerance_mm: Option<f64>,
    pub lines: Arc<LineMap>,
    pub kind: OutputKind,
}

/// What the smoother did so far.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SmoothStats {
    /// Moves that went into smoothed curves.
    pub moves_smoothed: u64,
    /// Curves made (one per run of moves; a curve may be planned as several pieces).
    pub curves: u64,
    /// NURBS pieces emitted for those curves.
    pub pieces: u64,
    /// Lines emitted where no curve fitted within the tolerance.
    pub fallback_lines: u64,
    /// Moves merged by G64 Q, and the lines they became.
    pub merged_moves: u64,
    pub merged_lines: u64,
}

/// What must match for moves to belong to one run.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Key {
    smoothing: Smoothing,
    feed_mm_s: f64,
    blend_tolerance_mm: Option<f64>,
}

/// A vertex of the run's polyline at parameter `t` (arc length along the
/// polyline from the run's start).
#[derive(Debug, Clone, Copy)]
struct Vert<const D: usize> {
    p: Point<D>,
    t: f64,
}

/// How the next piece of the curve starts.
#[derive(Debug, Clone)]
enum Start<const D: usize> {
    /// At a vertex, in any direction (a run's start).
    Free(Point<D>),
    /// Continuing the emitted curve: its position and derivatives there.
    Continue(Vec<Point<D>>),
}

impl<const D: usize> Start<D> {
    fn point(&self) -> Point<D> {
        match self {
            Start::Free(p) => *p,
            Start::Continue(d) => d[0],
        }
    }
}

/// The run being smoothed.
#[derive(Debug, Clone)]
struct Run<const D: usize> {
    key: Key,
    /// Vertices from one before the current start on.
    verts: Vec<Vert<D>>,
    /// Where each move begins (u = run parameter t).
    marks: VecDeque<LineMark>,
    start: Start<D>,
    /// Run parameter where the curve's next piece starts.
    t0: f64,
    /// Interior knots of the last fit beyond `t0` (run parameter), kept for
    /// the next window.
    knots: Vec<f64>,
    /// Moves whose end lies beyond `t0`.
    moves_ahead: usize,
    /// Whether a curve piece has been emitted since the last free start.
    curve: bool,
    /// Run parameter up to which moves are counted as smoothed.
    counted: f64,
    /// The tangent to leave the first vertex along (no corner there).
    entry: Option<Point<D>>,
    /// The tangent to reach the last vertex along (no corner there).
    exit: Option<Point<D>>,
}

/// The G64 Q chain being merged.
#[derive(Debug, Clone)]
struct Chain<const D: usize> {
    key: Key,
    start: Point<D>,
    /// End points of the chained moves, in order.
    points: Vec<Point<D>>,
    /// Line and sequence number of each chained move.
    moves: Vec<(u32, u64)>,
}

/// The smoother. Feed it with [`Smoother::push`], end a run with
/// [`Smoother::finish`]; what it emits goes to the planner in order.
#[derive(Debug, Clone)]
pub struct Smoother<const D: usize> {
    window_moves: usize,
    run: Option<Run<D>>,
    chain: Option<Chain<D>>,
    stats: SmoothStats,
    /// Scratch for the marks of one segment.
    marks: Vec<LineMark>,
    /// A vertex where the last run (or a long line) ended without a corner,
    /// and the tangent the curve had or the line has there: a run starting
    /// at that vertex leaves along it, with no curvature.
    entry: Option<(Point<D>, Point<D>)>,
}

impl<const D: usize> Smoother<D> {
    /// A smoother whose window holds at most `window_moves` moves (the
    /// planner's look-ahead bounds it: a streaming sender must never wait
    /// on moves the smoother holds).
    pub fn new(window_moves: usize) -> Self {
        Self {
            window_moves: window_moves.max(MIN_WINDOW_MOVES),
            run: None,
            chain: None,
            stats: SmoothStats::default(),
            marks: Vec::new(),
            entry: None,
        }
    }

    pub fn stats(&self) -> SmoothStats {
        self.stats
    }

    pub fn window_moves(&self) -> usize {
        self.window_moves
    }

    /// Changes the window (from the next window on).
    pub fn set_window_moves(&mut self, window_moves: usize) {
        self.window_moves = window_moves.max(MIN_WINDOW_MOVES);
    }

    /// Whether moves wait in the smoother.
    pub fn is_empty(&self) -> bool {
        self.run.is_none() && self.chain.is_none()
    }

    /// The lowest sequence number of a move not yet emitted in full.
    pub fn first_seq(&self) -> Option<u64> {
        let chain = self
            .chain
            .as_ref()
            .and_then(|c| c.moves.iter().map(|m| m.1).min());
        let run = self
            .run
            .as_ref()
            .and_then(|r| r.marks.front().map(|m| m.seq));
        match (chain, run) {
            (Some(a), Some(b)) => Some(a.min(b)),
            (a, b) => a.or(b),
        }
    }

    /// Forgets everything held (abort).
    pub fn clear(&mut self) {
        self.run = None;
        self.chain = None;
        self.entry = None;
    }

    /// Routes a move of the program: a straight feed move with smoothing on
    /// is taken (`true`); anything else ends the run (what the smoother held
    /// is emitted first) and is left to the caller (`false`).
    #[allow(clippy::too_many_arguments)]
    pub fn route(
        &mut self,
        line: u32,
        seq: u64,
        geometry: &Geometry<D>,
        feed_mm_s: f64,
        blend_tolerance_mm: Option<f64>,
        smoothing: Option<&Smoothing>,
        out: &mut Vec<Output<D>>,
    ) -> bool {
        if let (Some(sm), Geometry::Line(l)) = (smoothing, geometry)
            && sm.tolerance_mm > 0.0
            && feed_mm_s.is_finite()
        {
            let input = Input {
                line,
                seq,
                from: kerf_geom::Path::start(l),
                to: kerf_geom::Path::end(l),
                feed_mm_s,
                blend_tolerance_mm,
            };
            self.push(&input, sm, out);
            return true;
        }
        self.finish(out);
        false
    }

    /// Takes a straight feed move.
    pub fn push(&mut self, mv: &Input<D>, smoothing: &Smoothing, out: &mut Vec<Output<D>>) {
        let key = Key {
            smoothing: *smoothing,
            feed_mm_s: mv.feed_mm_s,
            blend_tolerance_mm: mv.blend_tolerance_mm,
        };
        if self.chain.as_ref().is_some_and(|c| c.key != key)
            || self.run.as_ref().is_some_and(|r| r.key != key)
        {
            // A change of feed or tolerance without a corner: the curves on
            // both sides meet along the bisector (or the next move, if it
            // stays a line), with no curvature.
            let long = (mv.to - mv.from).norm() > smoothing.max_segment_mm;
            if self.chain.is_none() {
                self.smooth_boundary(mv.from, mv.to - mv.from, long);
            }
            self.finish(out);
        }
        match smoothing.naive_cam_mm.filter(|q| *q > 0.0) {
            Some(q) => self.chain_push(mv, key, q, out),
            None => {
                self.marks.clear();
                self.marks.push(LineMark {
                    u: 0.0,
                    line: mv.line,
                    seq: mv.seq,
                });
                let marks = std::mem::take(&mut self.marks);
                self.segment(key, mv.from, mv.to, &marks, OutputKind::Line, out);
                self.marks = marks;
            }
        }
    }

    /// The run ends at `at`, where a move along `d_out` follows (a line if
    /// `line`): if the path turns there by no more than the corner angle, the
    /// curve ends along the tangent the next piece starts with.
    fn smooth_boundary(&mut self, at: Point<D>, d_out: Point<D>, line: bool) {
        let Some(run) = self.run.as_mut() else { return };
        let n = run.verts.len();
        let (prev, last) = (run.verts[n - 2], run.verts[n - 1]);
        if (last.p - at).norm() > 1e-9 {
            return;
        }
        let d_in = (last.p - prev.p) / (last.t - prev.t);
        let d_out = d_out / d_out.norm();
        let turn = d_in.dot(&d_out).clamp(-1.0, 1.0).acos();
        if !(turn <= run.key.smoothing.corner_rad) {
            return;
        }
        let t = if line {
            d_out
        } else {
            (d_in + d_out).normalize()
        };
        if t.iter().all(|x| x.is_finite()) {
            run.exit = Some(t);
            self.entry = Some((at, t));
        }
    }

    /// Ends the run (and any G64 Q chain): everything held is emitted.
    pub fn finish(&mut self, out: &mut Vec<Output<D>>) {
        if let Some(c) = self.chain.take() {
            self.chain_flush(c, out);
        }
        self.end_run(out);
    }

    fn chain_push(&mut self, mv: &Input<D>, key: Key, q: f64, out: &mut Vec<Output<D>>) {
        if let Some(c) = self.chain.as_mut() {
            let linkable = c.points.len() < NAIVE_CAM_MAX
                && mv.to != c.start
                && c.points
                    .iter()
                    .all(|p| hausdorff::point_segment(p, &c.start, &mv.to) <= q);
            if linkable {
                c.points.push(mv.to);
                c.moves.push((mv.line, mv.seq));
                return;
            }
            if let Some(c) = self.chain.take() {
                self.chain_flush(c, out);
            }
        }
        self.chain = Some(Chain {
            key,
            start: mv.from,
            points: vec![mv.to],
            moves: vec![(mv.line, mv.seq)],
        });
    }

    fn chain_flush(&mut self, c: Chain<D>, out: &mut Vec<Output<D>>) {
        let Some(&end) = c.points.last() else { return };
        let dir = end - c.start;
        let len = dir.norm();
        self.marks.clear();
        let mut from = c.start;
        let mut u_prev = 0.0f64;
        for (k, &(line, seq)) in c.moves.iter().enumerate() {
            // Each move begins where its start projects onto the merged line.
            let u = if len > 0.0 {
                ((from - c.start).dot(&dir) / (len * len)).clamp(0.0, 1.0) * len
            } else {
                0.0
            };
            u_prev = u_prev.max(u);
            self.marks.push(LineMark {
                u: u_prev,
                line,
                seq,
            });
            from = c.points[k];
        }
        let kind = if c.moves.len() > 1 {
            self.stats.merged_moves += c.moves.len() as u64;
            self.stats.merged_lines += 1;
            OutputKind::Merged
        } else {
            OutputKind::Line
        };
        let marks = std::mem::take(&mut self.marks);
        self.segment(c.key, c.start, end, &marks, kind, out);
        self.marks = marks;
    }

    /// One segment of polyline, `marks` at offsets (mm) from its start.
    fn segment(
        &mut self,
        key: Key,
        a: Point<D>,
        b: Point<D>,
        marks: &[LineMark],
        kind: OutputKind,
        out: &mut Vec<Output<D>>,
    ) {
        let len = (b - a).norm();
        if !(len > 1e-9) {
            return;
        }
        if len > key.smoothing.max_segment_mm {
            self.smooth_boundary(a, b - a, true);
            self.end_run(out);
            // A run that starts where this line ends may leave along it.
            self.entry = Some((b, (b - a) / len));
            let marks = marks
                .iter()
                .map(|m| LineMark { u: m.u / len, ..*m })
                .collect();
            emit_line(key, a, b, marks, kind, out);
            return;
        }
        if let Some(run) = &self.run {
            let n = run.verts.len();
            let last = run.verts[n - 1];
            let prev = run.verts[n - 2];
            let da = last.p - prev.p;
            let db = b - a;
            let cos = da.dot(&db) / (da.norm() * db.norm());
            let turn = cos.clamp(-1.0, 1.0).acos();
            if (last.p - a).norm() > 1e-6 || !(turn <= key.smoothing.corner_rad) {
                self.end_run(out);
            }
        }
        if self.run.is_none() {
            // Leave along the line (or curve) before, where it ended without
            // a corner.
            let entry = self.entry.take().and_then(|(p, t)| {
                let d = (b - a) / len;
                let ok = (p - a).norm() <= 1e-9
                    && t.dot(&d).clamp(-1.0, 1.0).acos() <= key.smoothing.corner_rad;
                ok.then_some(t)
            });
            self.run = Some(Run {
                key,
                verts: vec![Vert { p: a, t: 0.0 }],
                marks: VecDeque::new(),
                start: Start::Free(a),
                t0: 0.0,
                knots: Vec::new(),
                moves_ahead: 0,
                curve: false,
                counted: 0.0,
                entry,
                exit: None,
            });
        }
        let Some(run) = self.run.as_mut() else { return };
        let t_a = run.verts[run.verts.len() - 1].t;
        for m in marks {
            run.marks.push_back(LineMark { u: t_a + m.u, ..*m });
        }
        run.verts.push(Vert { p: b, t: t_a + len });
        run.moves_ahead += marks.len();
        let full = run.moves_ahead >= self.window_moves
            || (run.moves_ahead >= MIN_WINDOW_MOVES && t_a + len - run.t0 >= WINDOW_MM);
        if full {
            self.process(false, out);
        }
    }

    fn end_run(&mut self, out: &mut Vec<Output<D>>) {
        if self.run.is_some() {
            self.process(true, out);
        }
        // Only a boundary decided just now carries over to the next run.
        if self.run.take().is_some_and(|r| r.exit.is_none()) {
            self.entry = None;
        }
    }

    /// Fits the window and emits: all of it (`last`: the run ends), or its
    /// first half.
    fn process(&mut self, last: bool, out: &mut Vec<Output<D>>) {
        let Some(run) = self.run.as_mut() else { return };
        loop {
            let end = run.verts.len() - 1;
            let first = run.first_after_t0();
            if first > end {
                break;
            }
            if matches!(run.start, Start::Free(_)) {
                // A straight stretch is a line (its corners are then blended
                // as the planner blends two lines).
                if run.straight(first, end) {
                    let (a, b) = (run.verts[first - 1], run.verts[end]);
                    let marks = run.marks_between(a.t, b.t, 1.0 / (b.t - a.t));
                    emit_line(run.key, a.p, b.p, marks, OutputKind::Line, out);
                    run.restart_at(end);
                    break;
                }
                let short =
                    run.verts[end].t - run.t0 < MIN_RUN_TOLERANCES * run.key.smoothing.tolerance_mm;
                if first == end || short {
                    if last {
                        // As programmed, segment by segment.
                        for i in first..=end {
                            let (a, b) = (run.verts[i - 1], run.verts[i]);
                            let marks = run.marks_between(a.t, b.t, 1.0 / (b.t - a.t));
                            emit_line(run.key, a.p, b.p, marks, OutputKind::Line, out);
                        }
                        run.restart_at(end);
                    }
                    break;
                }
                run.begin_curve(first, out);
                continue;
            }
            match run.fit(end, last) {
                Ok((spline, split, close)) => {
                    let close_at = (split.is_none()).then_some((end, close));
                    run.emit_curve(&spline, split, close_at, out, &mut self.stats);
                    if split.is_none() {
                        run.finish_curve(&mut self.stats);
                    }
                    break;
                }
                Err(fail_u) => {
                    // End the curve at the sharpest vertex near the failure.
                    let sharp = run.sharpest_before(fail_u);
                    if let Some(v) = sharp
                        && let Ok((spline, None, close)) = run.fit(v, true)
                    {
                        run.emit_curve(&spline, None, Some((v, close)), out, &mut self.stats);
                        run.finish_curve(&mut self.stats);
                    } else {
                        // A line to the next vertex, and a new start there.
                        run.finish_curve(&mut self.stats);
                        run.emit_line_to(first, OutputKind::Fallback, out, &mut self.stats);
                        run.restart_at(first);
                    }
                    if !last && !run.is_full(self.window_moves) {
                        break;
                    }
                }
            }
        }
        if last {
            run.finish_curve(&mut self.stats);
        }
    }
}

/// How a fit that ends the curve ends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Close {
    /// In the middle of the last segment, along it, with no curvature: the
    /// rest of the segment is the programmed line (and the corner at its end
    /// is blended as two lines are).
    Middle,
    /// On the last vertex itself, in any direction (the middle is behind the
    /// curve's start).
    Vertex,
    /// On the last vertex along the tangent the next piece starts with
    /// (no corner there), with no curvature.
    Tangent,
}

fn emit_line<const D: usize>(
    key: Key,
    a: Point<D>,
    b: Point<D>,
    marks: Vec<LineMark>,
    kind: OutputKind,
    out: &mut Vec<Output<D>>,
) {
    let Some(lines) = LineMap::new(marks) else {
        return;
    };
    out.push(Output {
        geometry: Geometry::Line(Line::new(a, b)),
        feed_mm_s: key.feed_mm_s,
        blend_tolerance_mm: key.blend_tolerance_mm,
        lines: Arc::new(lines),
        kind,
    });
}

impl<const D: usize> Run<D> {
    /// Index of the first vertex beyond `t0`.
    fn first_after_t0(&self) -> usize {
        let eps = 1e-12 * (1.0 + self.t0.abs());
        self.verts.partition_point(|v| v.t <= self.t0 + eps)
    }

    fn is_full(&self, window_moves: usize) -> bool {
        let span = self.verts.last().map_or(0.0, |v| v.t) - self.t0;
        self.moves_ahead >= window_moves
            || (self.moves_ahead >= MIN_WINDOW_MOVES && span >= WINDOW_MM)
    }

    fn finish_curve(&mut self, stats: &mut SmoothStats) {
        if self.curve {
            stats.curves += 1;
            self.curve = false;
        }
    }

    /// The marks of the part of the run from `t0` to `t1`, as parameters of a
    /// piece: (t - t0) * scale.
    fn marks_between(&self, t0: f64, t1: f64, scale: f64) -> Vec<LineMark> {
        let mut out = Vec::new();
        let first = self.marks.partition_point(|m| m.u <= t0);
        if let Some(m) = self.marks.get(first.saturating_sub(1)) {
            out.push(LineMark { u: 0.0, ..*m });
        }
        for m in self.marks.iter().skip(first) {
            if m.u >= t1 {
                break;
            }
            out.push(LineMark {
                u: (m.u - t0) * scale,
                ..*m
            });
        }
        out
    }

    /// Drops what lies before `t0` (keeping the vertex before it and one
    /// more, whose segments the check near the start needs, and the mark
    /// in effect at `t0`).
    fn advance(&mut self, t0: f64) {
        self.t0 = t0;
        let first = self.first_after_t0();
        let keep = first.saturating_sub(2);
        if keep > 0 {
            self.verts.drain(..keep);
        }
        let m = self.marks.partition_point(|m| m.u <= t0);
        for _ in 0..m.saturating_sub(1) {
            self.marks.pop_front();
        }
        // Moves that end beyond t0: one per mark past the one in effect.
        self.moves_ahead = self.marks.len();
    }

    /// A free start at vertex `index`.
    fn restart_at(&mut self, index: usize) {
        let v = self.verts[index];
        self.entry = None;
        self.start = Start::Free(v.p);
        self.knots.clear();
        self.advance(v.t);
    }

    /// A line from the current start point to vertex `index`.
    fn emit_line_to(
        &mut self,
        index: usize,
        kind: OutputKind,
        out: &mut Vec<Output<D>>,
        stats: &mut SmoothStats,
    ) {
        let v = self.verts[index];
        let a = self.start.point();
        let len = v.t - self.t0;
        if len <= 0.0 {
            return;
        }
        let marks = self.marks_between(self.t0, v.t, 1.0 / len);
        if kind == OutputKind::Fallback {
            stats.fallback_lines += 1;
        }
        emit_line(self.key, a, v.p, marks, kind, out);
    }

    /// Whether the polyline from vertex `first - 1` to `end` is straight:
    /// every vertex within a hundredth of the tolerance of the chord, in order.
    fn straight(&self, first: usize, end: usize) -> bool {
        let a = self.verts[first - 1];
        let b = self.verts[end];
        let d = b.p - a.p;
        let len = d.norm();
        if !(len > 0.0) {
            return false;
        }
        let eps = 0.01 * self.key.smoothing.tolerance_mm;
        let mut along = 0.0;
        for v in &self.verts[first..end] {
            let r = v.p - a.p;
            let x = r.dot(&d) / len;
            if x < along || (r - d * (x / len)).norm() > eps {
                return false;
            }
            along = x;
        }
        true
    }

    /// Index of the vertex turning most among those after the start and
    /// up to a little past `fail_u` (window parameter), if any.
    fn sharpest_before(&self, fail_u: f64) -> Option<usize> {
        let first = self.first_after_t0();
        let limit = self.t0 + fail_u;
        let mut best: Option<(usize, f64)> = None;
        for i in first.max(1)..self.verts.len() - 1 {
            if self.verts[i].t > limit + MAX_SPAN_MM {
                break;
            }
            let da = self.verts[i].p - self.verts[i - 1].p;
            let db = self.verts[i + 1].p - self.verts[i].p;
            let cos = (da.dot(&db) / (da.norm() * db.norm())).clamp(-1.0, 1.0);
            if best.is_none_or(|(_, c)| cos < c) {
                best = Some((i, cos));
            }
        }
        best.map(|(i, _)| i)
    }

    /// Begins a curve in the middle of the segment ending at vertex `first`:
    /// the half before it is emitted as the programmed line, and the curve
    /// leaves its end along it with no curvature.
    fn begin_curve(&mut self, first: usize, out: &mut Vec<Output<D>>) {
        let (a, b) = (self.verts[first - 1], self.verts[first]);
        if let Some(t) = self.entry.take() {
            // No corner at the first vertex: leave it along the tangent of
            // what came before.
            self.start = Start::Continue(vec![a.p, t, Point::<D>::zeros()]);
            self.knots.clear();
            self.counted = a.t;
            self.advance(a.t);
            return;
        }
        let half = 0.5 * (b.t - a.t);
        let m = a.p + (b.p - a.p) * 0.5;
        let dir = (b.p - a.p) / (b.t - a.t);
        let marks = self.marks_between(a.t, a.t + half, 1.0 / half);
        emit_line(self.key, a.p, m, marks, OutputKind::Line, out);
        self.start = Start::Continue(vec![m, dir, Point::<D>::zeros()]);
        self.knots.clear();
        self.counted = a.t + half;
        self.advance(a.t + half);
    }

    /// The fit of the window from `t0` to vertex `end`. `last`: the curve ends
    /// there (in the middle of the last segment, see [`Close`]) and all of it
    /// is returned; else the curve up to `split`, a knot near the window's
    /// middle, is the part checked and to be emitted.
    #[allow(clippy::type_complexity)]
    fn fit(&mut self, end: usize, last: bool) -> Result<(Spline<D>, Option<f64>, Close), f64> {
        let p = DEGREE;
        let t0 = self.t0;
        let tol = self.key.smoothing.tolerance_mm;
        let h_min = 0.25 * tol;
        let first = self.first_after_t0();
        if first > end {
            return Err(0.0);
        }
        // Where the curve ends: the middle of the last segment if it lies
        // well beyond the start, else the last vertex.
        let (prev, last_v) = (self.verts[end - 1], self.verts[end]);
        let t_mid = 0.5 * (prev.t + last_v.t);
        let exit = self.exit.filter(|_| end + 1 == self.verts.len());
        let close = if exit.is_some() && last_v.t - t0 > 8.0 * h_min {
            Close::Tangent
        } else if t_mid - t0 > 8.0 * h_min {
            Close::Middle
        } else {
            Close::Vertex
        };
        let t_end = match (last, close) {
            (true, Close::Middle) => t_mid,
            _ => last_v.t,
        };
        let total = t_end - t0;
        if !(total > 0.0) {
            return Err(0.0);
        }
        // Data: every vertex after the start and before the end, and points
        // along long segments.
        let mut data: Vec<Datum<D>> = Vec::new();
        let mut checked: Vec<(f64, Point<D>)> = Vec::new();
        for j in first..=end {
            let a = self.verts[j - 1];
            let b = self.verts[j];
            let len = b.t - a.t;
            if len > 2.0 * SAMPLE_MM {
                let n = (len / SAMPLE_MM).floor() as usize;
                for i in 1..n {
                    let t = a.t + len * i as f64 / n as f64;
                    if t > t0 && t < t_end {
                        let q = a.p + (b.p - a.p) * ((t - a.t) / len);
                        data.push(Datum {
                            u: t - t0,
                            point: q,
                            weight: 0.0,
                        });
                        checked.push((t - t0, q));
                    }
                }
            }
            if b.t < t_end || !last {
                data.push(Datum {
                    u: b.t - t0,
                    point: b.p,
                    weight: 0.0,
                });
                checked.push((b.t - t0, b.p));
            }
        }
        // Weights: the length of polyline each datum stands for.
        for i in 0..data.len() {
            let lo = if i == 0 { 0.0 } else { data[i - 1].u };
            let hi = if i + 1 < data.len() {
                data[i + 1].u
            } else {
                total
            };
            data[i].weight = 0.5 * (hi - lo).max(0.0);
        }
        let segments = (end + 1 - first) as f64;
        let mean_seg = (last_v.t - t0) / segments;
        let mut h0 = (SPAN_SEGMENTS * mean_seg).max(8.0 * h_min).min(MAX_SPAN_MM);
        if !last {
            h0 = h0.min(0.25 * total);
        }
        // Knots: those of the last fit, then evenly spaced ones; at least
        // three spans when both ends are held (six fixed control points).
        let mut interior: Vec<f64> = self
            .knots
            .iter()
            .map(|k| k - t0)
            .filter(|&k| k > h_min && k < total - h_min)
            .collect();
        // New knots at vertices, a span wherever the polyline has turned by
        // SPAN_TURN or run on for h0 since the last knot.
        let from = interior.last().copied().unwrap_or(0.0);
        // The direction at a vertex is that of the chord from the vertex at
        // least DIRECTION_TOLERANCES tolerances behind it: CAM coordinates
        // rounded to a few microns make one short segment's direction noisy
        // (a 16 um segment printed to 2.5 um turns by up to 9 degrees at
        // every vertex), and a knot at each such vertex would make the fit
        // follow the rounding.
        let verts = &self.verts;
        let dir_len = DIRECTION_TOLERANCES * tol;
        let mut back = 0usize;
        let mut dir_at = |j: usize| -> Option<Point<D>> {
            while back + 1 < j && verts[j].t - verts[back + 1].t >= dir_len {
                back += 1;
            }
            let d = verts[j].p - verts[back].p;
            let n = d.norm();
            (n > 0.0).then(|| d / n)
        };
        let mut last_knot = from;
        let mut knot_dir: Option<Point<D>> = None;
        for j in first..end {
            let u = verts[j].t - t0;
            let Some(d) = dir_at(j) else { continue };
            if u <= from + h_min {
                knot_dir = Some(d);
                continue;
            }
            if u >= total - h_min {
                break;
            }
            let k = *knot_dir.get_or_insert(d);
            let turned = k.dot(&d).clamp(-1.0, 1.0).acos();
            if turned >= SPAN_TURN || u - last_knot >= h0 {
                interior.push(u);
                last_knot = u;
                knot_dir = Some(d);
            }
        }
        let rest = total - last_knot;
        let n_new = (rest / h0).round().max(1.0) as usize;
        for i in 1..n_new {
            interior.push(last_knot + rest * i as f64 / n_new as f64);
        }
        if last && close != Close::Vertex && interior.len() < 2 {
            interior = vec![total / 3.0, 2.0 * total / 3.0];
        }
        let spacing = total / (data.len() + 1) as f64;
        let lambda = (PENALTY_SPACING * spacing).powi(2 * p as i32);
        let accept = if last { total } else { 0.6 * total };
        let points: Vec<Point<D>> = self.verts.iter().map(|v| v.p).collect();
        let params: Vec<f64> = self.verts.iter().map(|v| v.t).collect();
        let poly = Polyline {
            points: &points,
            params: &params,
        };
        let end_derivs = match (close, exit) {
            (Close::Tangent, Some(t)) => [last_v.p, t, Point::<D>::zeros()],
            _ => [
                prev.p + (last_v.p - prev.p) * 0.5,
                (last_v.p - prev.p) / (last_v.t - prev.t),
                Point::<D>::zeros(),
            ],
        };
        let mut fail = 0.0;
        for _ in 0..MAX_ROUNDS {
            let knots = clamped(p, total, &interior);
            let start = match &self.start {
                Start::Free(q) => vec![*q],
                Start::Continue(d) => match start_points(p, &knots, d) {
                    Some(s) => s,
                    None => return Err(0.0),
                },
            };
            let fixed_end = match (last, close) {
                (false, _) => Vec::new(),
                (true, Close::Vertex) => vec![last_v.p],
                (true, Close::Middle | Close::Tangent) => {
                    match end_points(p, &knots, &end_derivs) {
                        Some(e) => e,
                        None => return Err(total),
                    }
                }
            };
            let Some(spline) = (Fit {
                degree: p,
                knots: &knots,
                data: &data,
                start: &start,
                end: &fixed_end,
                lambda,
            })
            .solve() else {
                return Err(fail);
            };
            // Spans to split: where a datum is far from the curve.
            let mut bad: Vec<usize> = Vec::new();
            let mark = |u: f64, bad: &mut Vec<usize>| {
                let s = spline.span(u);
                if !bad.contains(&s) {
                    bad.push(s);
                }
            };
            for d in &data {
                if d.u > accept {
                    break;
                }
                if (spline.point(d.u) - d.point).norm() > FIT_TARGET * tol {
                    mark(d.u, &mut bad);
                }
            }
            let mut split = None;
            if bad.is_empty() {
                // The part to emit: all of it, or up to the knot nearest the
                // middle of the window.
                let upto = if last {
                    total
                } else {
                    match interior
                        .iter()
                        .copied()
                        .filter(|&k| k <= accept)
                        .min_by(|a, b| (a - 0.5 * total).abs().total_cmp(&(b - 0.5 * total).abs()))
                    {
                        Some(k) => {
                            split = Some(k);
                            k
                        }
                        None => {
                            // No knot in reach: add one at the middle.
                            interior.push(0.5 * total);
                            interior.sort_by(f64::total_cmp);
                            continue;
                        }
                    }
                };
                for &(u, q) in &checked {
                    if u > upto {
                        break;
                    }
                    if distance_near(&spline, &q, u, 0.0, upto) > tol {
                        mark(u, &mut bad);
                    }
                }
                if let Err(u) = poly.covers(&spline, t0, 0.0, upto, tol) {
                    mark(u, &mut bad);
                }
                if bad.is_empty() {
                    self.knots = interior.iter().map(|k| k + t0).collect();
                    return Ok((spline, split, close));
                }
            }
            // Split the bad spans.
            let mut refined = false;
            for &s in &bad {
                let (a, b) = (spline.knots[s], spline.knots[s + 1]);
                fail = 0.5 * (a + b);
                if b - a >= 2.0 * h_min {
                    interior.push(0.5 * (a + b));
                    refined = true;
                }
            }
            if !refined {
                return Err(fail);
            }
            interior.sort_by(f64::total_cmp);
        }
        Err(fail)
    }

    /// Emits the curve up to `split`, and moves the start to where the
    /// emitted part ends; or all of it, closing at vertex `close_at.0` (with
    /// the programmed line from the middle of its segment, [`Close::Middle`]),
    /// and starts afresh at that vertex.
    fn emit_curve(
        &mut self,
        spline: &Spline<D>,
        split: Option<f64>,
        close_at: Option<(usize, Close)>,
        out: &mut Vec<Output<D>>,
        stats: &mut SmoothStats,
    ) {
        let part = match split {
            Some(u) => spline.left_of(u),
            None => spline.clone(),
        };
        let (_, u_end) = part.domain();
        let t1 = self.t0 + u_end;
        let n = part.points.len();
        let geometry = match Nurbs::new(
            DEGREE,
            part.points.clone(),
            vec![1.0; n],
            part.knots.clone(),
        ) {
            Ok(c) => Geometry::Nurbs(c),
            Err(_) => {
                // Not expected (the fit's knots are clamped and finite); a
                // line then keeps the program running within the tolerance
                // of the chord.
                Geometry::Line(Line::new(part.points[0], part.points[n - 1]))
            }
        };
        let marks = self.marks_between(self.t0, t1, 1.0);
        if let Some(lines) = LineMap::new(marks) {
            out.push(Output {
                geometry,
                feed_mm_s: self.key.feed_mm_s,
                blend_tolerance_mm: self.key.blend_tolerance_mm,
                lines: Arc::new(lines),
                kind: OutputKind::Curve,
            });
        }
        stats.pieces += 1;
        self.curve = true;
        // Moves counted as smoothed once the curve reaches them.
        let counted = self.counted;
        stats.moves_smoothed += self
            .marks
            .iter()
            .filter(|m| m.u >= counted && m.u < t1)
            .count() as u64;
        self.counted = t1;
        match (split, close_at) {
            (Some(u), _) => {
                let mut d = Vec::with_capacity(DEGREE);
                let all = part.derivs::<DEGREE>(u);
                d.extend_from_slice(&all);
                d[0] = part.points[n - 1];
                self.start = Start::Continue(d);
                let t0 = self.t0;
                self.knots.retain(|&k| k > t0 + u);
                self.advance(t1);
            }
            (None, close) => {
                let v = close.map_or(self.verts.len() - 1, |c| c.0);
                let end = self.verts[v];
                if matches!(close, Some((_, Close::Middle))) {
                    // The programmed line from the middle of the segment.
                    let len = end.t - t1;
                    if len > 0.0 {
                        let marks = self.marks_between(t1, end.t, 1.0 / len);
                        emit_line(
                            self.key,
                            part.points[n - 1],
                            end.p,
                            marks,
                            OutputKind::Line,
                            out,
                        );
                    }
                }
                self.start = Start::Free(end.p);
                self.knots.clear();
                self.counted = self.counted.max(end.t);
                self.advance(end.t);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kerf_geom::{Cursor, Path};

    type P3 = Point<3>;

    fn smoothing(tol: f64, q: Option<f64>) -> Smoothing {
        Smoothing {
            tolerance_mm: tol,
            naive_cam_mm: q,
            corner_rad: 30f64.to_radians(),
            max_segment_mm: 5.0,
        }
    }

    /// Runs `points` (a polyline) through the smoother; returns the outputs.
    fn smooth(points: &[P3], s: &Smoothing, window: usize) -> Vec<Output<3>> {
        let mut sm = Smoother::<3>::new(window);
        let mut out = Vec::new();
        for (i, w) in points.windows(2).enumerate() {
            sm.push(
                &Input {
                    line: i as u32 + 1,
                    seq: i as u64,
                    from: w[0],
                    to: w[1],
                    feed_mm_s: 50.0,
                    blend_tolerance_mm: Some(0.01),
                },
                s,
                &mut out,
            );
        }
        sm.finish(&mut out);
        out
    }

    fn point_segment(p: &P3, a: &P3, b: &P3) -> f64 {
        hausdorff::point_segment(p, a, b)
    }

    /// The outputs join end to end from the first point to the last, their
    /// line maps name every move in order, and every point of them (densely
    /// sampled) lies within `tol` of the polyline and every vertex within
    /// `tol` of them.
    fn assert_faithful(points: &[P3], outs: &[Output<3>], tol: f64) {
        let mut at = points[0];
        let mut seqs = Vec::new();
        let mut samples = Vec::new();
        let mut c = Cursor::default();
        for o in outs {
            assert!(
                (o.geometry.start() - at).norm() <= 1e-9,
                "gap of {} before a {:?}",
                (o.geometry.start() - at).norm(),
                o.kind
            );
            at = o.geometry.end();
            for m in o.lines.marks() {
                if seqs.last() != Some(&m.seq) {
                    seqs.push(m.seq);
                }
            }
            let (u0, u1) = o.geometry.domain();
            let n = (o.geometry.length() / 0.002).ceil().max(2.0) as usize;
            for i in 0..=n {
                samples.push(
                    o.geometry
                        .point(u0 + (u1 - u0) * i as f64 / n as f64, &mut c),
                );
            }
        }
        assert_eq!(
            at,
            *points.last().unwrap(),
            "ends exactly on the last point"
        );
        // Every point of a piece is near the segment its line map names.
        let mut worst_line = 0.0f64;
        for o in outs {
            let (u0, u1) = o.geometry.domain();
            for i in 0..=50 {
                let u = u0 + (u1 - u0) * i as f64 / 50.0;
                let q = o.geometry.point(u, &mut c);
                let seq = o.lines.at(u).seq as usize;
                worst_line = worst_line.max(point_segment(&q, &points[seq], &points[seq + 1]));
            }
        }
        assert!(
            worst_line <= 2.0 * tol,
            "a point is {worst_line} mm from the segment its line names"
        );
        let mut expect: Vec<u64> = Vec::new();
        for (i, w) in points.windows(2).enumerate() {
            if (w[1] - w[0]).norm() > 1e-9 {
                expect.push(i as u64);
            }
        }
        assert!(
            seqs.windows(2).all(|w| w[0] < w[1]),
            "moves in order: {seqs:?}"
        );
        for s in &expect {
            assert!(
                seqs.contains(s) || outs.iter().any(|o| o.kind == OutputKind::Merged),
                "move {s} named by no piece"
            );
        }
        let dist_poly = |q: &P3| {
            points
                .windows(2)
                .map(|w| point_segment(q, &w[0], &w[1]))
                .fold(f64::INFINITY, f64::min)
        };
        let worst = samples.iter().map(dist_poly).fold(0.0, f64::max);
        assert!(
            worst <= tol * (1.0 + 1e-9),
            "curve {worst} mm from the polyline"
        );
        let dist_curve = |q: &P3| {
            samples
                .windows(2)
                .map(|w| point_segment(q, &w[0], &w[1]))
                .fold(f64::INFINITY, f64::min)
        };
        let worst_v = points.iter().map(dist_curve).fold(0.0, f64::max);
        assert!(worst_v <= tol * 1.01, "vertex {worst_v} mm from the curve");
    }

    #[test]
    fn a_chorded_circle_becomes_one_curve_within_the_tolerance() {
        let pts = kerf_geom::reference::circle_chords(20.0, 0.05);
        let outs = smooth(&pts, &smoothing(0.01, None), 256);
        // Half a segment of line at each end, one curve between.
        let n = outs.len();
        assert!(outs[1..n - 1].iter().all(|o| o.kind == OutputKind::Curve));
        assert_eq!(
            (outs[0].kind, outs[n - 1].kind),
            (OutputKind::Line, OutputKind::Line)
        );
        assert!(outs.len() > 5, "streamed in pieces: {}", outs.len());
        assert_faithful(&pts, &outs, 0.01);
    }

    #[test]
    fn real_corners_end_the_curve() {
        // A square of 0.1 mm steps with arcs of 0.05 mm chords at two corners
        // and two sharp corners: the straight sides are lines, each rounded
        // corner one curve, begun and ended in the middle of a segment.
        let mut pts = vec![P3::zeros()];
        let step = |pts: &mut Vec<P3>, d: P3, n: usize| {
            for _ in 0..n {
                let p = *pts.last().unwrap() + d;
                pts.push(p);
            }
        };
        let arc = |pts: &mut Vec<P3>, c: P3, a0: f64| {
            for i in 1..=31 {
                let a = a0 + std::f64::consts::FRAC_PI_2 * i as f64 / 31.0;
                pts.push(c + P3::new(a.cos(), a.sin(), 0.0));
            }
        };
        step(&mut pts, P3::new(0.1, 0.0, 0.0), 50);
        arc(
            &mut pts,
            P3::new(5.0, 1.0, 0.0),
            -std::f64::consts::FRAC_PI_2,
        );
        step(&mut pts, P3::new(0.0, 0.1, 0.0), 50);
        step(&mut pts, P3::new(-0.1, 0.0, 0.0), 60);
        arc(&mut pts, P3::new(-1.0, 5.0, 0.0), 0.0);
        step(&mut pts, P3::new(0.0, -0.1, 0.0), 20);
        let mut sm = Smoother::<3>::new(256);
        let mut out = Vec::new();
        for (i, w) in pts.windows(2).enumerate() {
            let input = Input {
                line: i as u32 + 1,
                seq: i as u64,
                from: w[0],
                to: w[1],
                feed_mm_s: 50.0,
                blend_tolerance_mm: Some(0.01),
            };
            sm.push(&input, &smoothing(0.01, None), &mut out);
        }
        sm.finish(&mut out);
        assert_eq!(sm.stats().curves, 2, "{:?}", sm.stats());
        // A curve starts and ends along a programmed line, with no curvature.
        let mut c = Cursor::default();
        for w in out.windows(2) {
            let (a, b) = (&w[0].geometry, &w[1].geometry);
            let ta = a.geometric(a.domain().1, &mut c).tangent;
            let gb = b.geometric(b.domain().0, &mut c);
            if w[1].kind == OutputKind::Curve && w[0].kind == OutputKind::Line {
                assert!((ta - gb.tangent).norm() < 1e-9);
                assert!(gb.curvature.norm() < 1e-9, "{:?}", gb.curvature);
            }
        }
        assert_faithful(&pts, &out, 0.01);
    }

    fn random_walk(seed: u64, n: usize, step: f64, turn: f64) -> Vec<P3> {
        // A small xorshift: the walk is the same on every machine.
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pts = vec![P3::zeros()];
        let mut a = 0.0f64;
        let mut b = 0.0f64;
        for _ in 0..n {
            a += (next() - 0.5) * turn;
            b += (next() - 0.5) * turn * 0.3;
            let len = step * (0.2 + next());
            let d = P3::new(a.cos() * b.cos(), a.sin() * b.cos(), b.sin()) * len;
            let p = *pts.last().unwrap() + d;
            pts.push(p);
        }
        pts
    }

    #[test]
    fn random_walks_stay_within_the_tolerance() {
        for seed in 1..=12 {
            for (step, turn) in [(0.03, 0.3), (0.1, 1.2), (0.5, 0.5), (0.02, 2.5)] {
                let pts = random_walk(seed, 150, step, turn);
                for tol in [0.01, 0.002] {
                    let outs = smooth(&pts, &smoothing(tol, None), 64);
                    assert_faithful(&pts, &outs, tol);
                }
            }
        }
    }

    #[test]
    fn naive_cam_merges_collinear_moves() {
        // Points within 0.001 of a straight line, then a turn.
        let mut pts = vec![P3::zeros()];
        for i in 1..=40 {
            pts.push(P3::new(
                i as f64 * 0.2,
                if i % 2 == 0 { 0.0005 } else { -0.0005 },
                0.0,
            ));
        }
        for i in 1..=40 {
            pts.push(P3::new(8.0, i as f64 * 0.2, 0.0));
        }
        let outs = smooth(&pts, &smoothing(0.01, Some(0.001)), 256);
        assert!(outs.iter().any(|o| o.kind == OutputKind::Merged));
        // Merged within Q, then smoothed within P: P + Q of the programmed path.
        assert_faithful(&pts, &outs, 0.011);
    }
}
