//! Pieces of path: a geometry over a parameter sub-range, placed along the
//! program's arc length, and the nodes that describe it to the window.

use kerf_geom::{Cursor, Geometric, Geometry, Nurbs, Path, Point};

use crate::limits::Limits;
use crate::speed::{curvature_jump_speed, speed_limit};

/// Most the tangent turns between neighbouring nodes.
const MAX_TURN: f64 = 3.0 * std::f64::consts::PI / 180.0;
use crate::window::{Limit, Node};

/// What a piece is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PieceKind {
    /// (Part of) a programmed move.
    Move,
    /// A corner blend inserted by the planner between two moves.
    Blend,
}

/// A geometry used from `u0` to `u1`, starting at arc length `s0_mm` of the
/// program.
#[derive(Debug, Clone, PartialEq)]
pub struct Piece<const D: usize> {
    pub geometry: Geometry<D>,
    pub u0: f64,
    pub u1: f64,
    /// Arc length of the program at `u0`, mm.
    pub s0_mm: f64,
    pub length_mm: f64,
    /// Source line (for a blend: the line of the move it leads into).
    pub line: u32,
    /// Sequence number of the move the piece belongs to (for a blend: of the
    /// move it leads out of), counted from 0 in the order moves were pushed.
    pub seq: u64,
    pub kind: PieceKind,
    /// Programmed feed, mm/s (infinite for rapids: only the axis limits apply).
    pub feed_mm_s: f64,
    /// The exact start and end points: the programmed ones where untrimmed.
    pub start: Point<D>,
    pub end: Point<D>,
    /// For a blend: its largest curvature and largest |dK/ds|, which cap the
    /// speed at all its nodes (a peak between nodes is never missed).
    pub peaks: Option<(f64, f64)>,
    /// Largest distance of the piece from the programmed path, mm: 0 for a
    /// move (the piece is the programmed geometry), the corner tolerance it was
    /// built within for a blend.
    pub tolerance_mm: f64,
    /// For a piece the smoother made of several moves: where along it (in
    /// the geometry's parameter) each source line begins.
    pub lines: Option<std::sync::Arc<crate::smooth::LineMap>>,
}

impl<const D: usize> Piece<D> {
    /// The whole of a programmed move's geometry.
    pub fn whole(geometry: Geometry<D>, line: u32, feed_mm_s: f64) -> Self {
        let (u0, u1) = geometry.domain();
        let length_mm = geometry.length();
        let start = geometry.start();
        let end = geometry.end();
        Self {
            geometry,
            u0,
            u1,
            s0_mm: 0.0,
            length_mm,
            line,
            seq: 0,
            kind: PieceKind::Move,
            feed_mm_s,
            start,
            end,
            peaks: None,
            tolerance_mm: 0.0,
            lines: None,
        }
    }

    pub fn s1_mm(&self) -> f64 {
        self.s0_mm + self.length_mm
    }

    /// Differential geometry at parameter `u`.
    pub fn geometric(&self, u: f64, cursor: &mut Cursor) -> Geometric<D> {
        self.geometry.geometric(u, cursor)
    }

    /// Differential geometry at `u` approached from below: at an interior
    /// knot of a NURBS, the span before it (where the tangent may differ: a
    /// knot of full multiplicity). A stretch ending at a knot is the span
    /// before it; the one after is a corner for the knot's own nodes.
    fn geometric_before(&self, u: f64, cursor: &mut Cursor) -> Geometric<D> {
        match &self.geometry {
            Geometry::Nurbs(n) if n.knots().binary_search_by(|k| k.total_cmp(&u)).is_ok() => {
                Geometric::from_derivatives(&n.derivs_from_left::<4>(u))
            }
            _ => self.geometric(u, cursor),
        }
    }

    /// Unit tangent at the start and at the end.
    pub fn start_tangent(&self) -> Point<D> {
        self.geometric(self.u0, &mut Cursor::default()).tangent
    }
    pub fn end_tangent(&self) -> Point<D> {
        self.geometric(self.u1, &mut Cursor::default()).tangent
    }

    /// The parameter at arc length `d` from the start of the piece: Newton
    /// on the arc length inside a bracket that every iterate narrows, with a
    /// bisection whenever the Newton step leaves the bracket or does not at
    /// least halve the step before it (Numerical Recipes' `rtsafe`). Plain
    /// Newton safeguarded only by the bracket can oscillate between its ends
    /// without narrowing it: on a degree-1 rational span with weights 0.01 and
    /// 50 (the parametric speed varies 2e7-fold) it left 60 iterations 9e-4 mm
    /// off, and the sampler put the tool 1.7e-4 mm ahead of its plan (1.45x
    /// a jerk limit, fuzz case `jerk_1_45x_y_ci_find`). Bisection alone reaches
    /// adjacent doubles in ~1100 halvings at most; the cap is that.
    pub fn u_at_length(&self, d: f64) -> f64 {
        if d <= 0.0 {
            return self.u0;
        }
        if d >= self.length_mm {
            return self.u1;
        }
        if let Geometry::Line(_) = self.geometry {
            return self.u0 + (self.u1 - self.u0) * (d / self.length_mm);
        }
        let tolerance = 1e-12 * self.length_mm.max(1.0);
        let mut cursor = Cursor::default();
        let (mut lo, mut hi) = (self.u0, self.u1);
        let mut u = self.u0 + (self.u1 - self.u0) * d / self.length_mm;
        let mut step_before = hi - lo;
        let mut step = step_before;
        for _ in 0..1200 {
            let f = self.geometry.arc_length(self.u0, u) - d;
            if f.abs() <= tolerance {
                return u;
            }
            if f > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let [_, c1] = self.geometry.derivs::<2>(u, &mut cursor);
            let speed = c1.norm();
            let newton = u - f / speed;
            let useful = newton > lo
                && newton < hi
                && newton.is_finite()
                && (2.0 * f).abs() <= (step_before * speed).abs();
            step_before = step;
            if useful {
                step = f / speed;
                u = newton;
            } else {
                step = 0.5 * (hi - lo);
                u = lo + step;
                if u <= lo || u >= hi {
                    // The bracket is down to adjacent doubles.
                    return u.clamp(lo, hi);
                }
            }
        }
        u
    }

    /// This piece with `d_start` mm removed at its start and `d_end` at its end.
    pub fn trimmed(&self, d_start: f64, d_end: f64) -> Self {
        let mut p = self.clone();
        if d_start > 0.0 {
            p.u0 = self.u_at_length(d_start);
            p.start = self.geometry.point(p.u0, &mut Cursor::default());
        }
        if d_end > 0.0 {
            p.u1 = self.u_at_length(self.length_mm - d_end);
            p.end = self.geometry.point(p.u1, &mut Cursor::default());
        }
        p.length_mm = self.length_mm - d_start.max(0.0) - d_end.max(0.0);
        p
    }

    /// The nodes describing the piece along arc length, with their hard speed
    /// limits, including curvature extrema located between samples.
    pub fn nodes(&self, limits: &Limits<D>, out: &mut Vec<Node<D>>) {
        if let Geometry::Line(l) = &self.geometry {
            let t = l.delta().normalize();
            let g = Geometric {
                point: self.start,
                speed: self.length_mm,
                tangent: t,
                curvature: Point::zeros(),
                curvature_rate: Point::zeros(),
            };
            out.push(self.node(self.s0_mm, &g, limits));
            out.push(self.node(self.s1_mm(), &g, limits));
            return;
        }
        let first = out.len();
        if self.kind == PieceKind::Blend
            && let Geometry::Nurbs(n) = &self.geometry
            && let Ok(p) = <&[Point<D>; 6]>::try_from(n.points())
        {
            let (_, geo, s) = crate::bezier::nodes_with_extrema(p);
            let total = s.last().copied().unwrap_or(0.0);
            let scale = if total > 0.0 {
                self.length_mm / total
            } else {
                1.0
            };
            let cap = self
                .peaks
                .map(|(k, r)| crate::speed::peak_speed_limit(k, r, limits));
            for (g, s) in geo.iter().zip(s) {
                let mut node = self.node(self.s0_mm + s * scale, g, limits);
                if let Some((v, limit)) = cap
                    && v < node.v_limit_mm_s
                {
                    node.v_limit_mm_s = v;
                    node.limit = limit;
                }
                out.push(node);
            }
            if let Some(last) = out.last_mut() {
                last.s_mm = self.s1_mm();
            }
            self.in_path_order(&mut out[first..]);
            axis_speeds_between(&mut out[first..], limits);
            return;
        }
        let mut cursor = Cursor::default();
        let mut params = Vec::new();
        let mut cusps = Vec::new();
        self.sample_params(&mut params, &mut cusps, &mut cursor, limits);
        let jumps = match &self.geometry {
            Geometry::Nurbs(n) => self.knot_jumps(n, limits),
            _ => Vec::new(),
        };
        let mut s = self.s0_mm;
        let mut prev_u = self.u0;
        // Arc length between neighbouring nodes by one 16-point Gauss-Legendre
        // rule: the nodes are close enough (3 degrees of turn) that it is exact to
        // rounding on a smooth stretch. At every knot (and at the end) the arc
        // length is the curve's own (adaptive, to 1e-13) and the nodes since
        // the last knot are scaled onto it: a corner or a stop at a knot is
        // where the curve has it, whatever the weights do to the parametric
        // speed between the nodes.
        let speed = |u: f64, c: &mut Cursor| self.geometry.derivs::<2>(u, c)[1].norm();
        let knots: &[f64] = match &self.geometry {
            Geometry::Nurbs(n) => n.knots(),
            _ => &[],
        };
        let is_break = |u: f64| u >= self.u1 || knots.binary_search_by(|k| k.total_cmp(&u)).is_ok();
        let (mut span_first, mut span_s0) = (out.len(), self.s0_mm);
        // Knot jumps and cusps are sorted by parameter, as `params` is: walk
        // them alongside (a search per parameter is quadratic in the knots).
        cusps.sort_by(f64::total_cmp);
        let (mut next_jump, mut next_cusp) = (0usize, 0usize);
        for (i, &u) in params.iter().enumerate() {
            while next_jump < jumps.len() && jumps[next_jump].0 < u {
                next_jump += 1;
            }
            while next_cusp < cusps.len() && cusps[next_cusp] < u {
                next_cusp += 1;
            }
            let stop_here = jumps.get(next_jump).is_some_and(|j| j.0 == u && j.3 <= 0.0)
                || cusps.get(next_cusp) == Some(&u);
            if i > 0
                && stop_here
                && u > prev_u
                && out.len() > first
                && out.last().is_some_and(|n| n.is_stop())
            {
                // Two stops in a row with nothing between: a node between
                // them, or the machine could never leave the first (the
                // envelope between two stops is zero).
                let mid = 0.5 * (prev_u + u);
                let s_mid =
                    s + kerf_geom::quad::gauss16(&mut |x| speed(x, &mut cursor), prev_u, mid);
                let g = self.geometric(mid, &mut cursor);
                out.push(self.node(s_mid, &g, limits));
                s = s_mid;
                prev_u = mid;
            }
            if i > 0 {
                s += if matches!(self.geometry, Geometry::Line(_)) {
                    self.geometry.arc_length(prev_u, u)
                } else {
                    kerf_geom::quad::gauss16(&mut |x| speed(x, &mut cursor), prev_u, u)
                };
            }
            prev_u = u;
            let at_break = i > 0 && is_break(u);
            if at_break {
                let exact = (self.s0_mm + self.geometry.arc_length(self.u0, u)).min(self.s1_mm());
                let measured = s - span_s0;
                if measured > 0.0 {
                    let scale = (exact - span_s0) / measured;
                    for n in &mut out[span_first..] {
                        n.s_mm = span_s0 + (n.s_mm - span_s0) * scale;
                    }
                }
                s = exact;
            }
            // The nodes of this parameter (pushed below) are at their exact
            // arc length; at a knot the next span starts after them.
            let restart = |span_first: &mut usize, span_s0: &mut f64, out: &Vec<Node<D>>| {
                if at_break {
                    *span_first = out.len();
                    *span_s0 = s;
                }
            };
            if let Some((_, left, right, v_jump)) = jumps.get(next_jump).filter(|j| j.0 == u) {
                // The curvature steps at this knot: a node on each side, at the
                // same arc length, both at the step's speed limit.
                for g in [left, right] {
                    let mut node = self.node(s, g, limits);
                    if *v_jump < node.v_limit_mm_s {
                        node.v_limit_mm_s = *v_jump;
                        node.limit = Limit::Corner;
                    }
                    out.push(node);
                }
                restart(&mut span_first, &mut span_s0, out);
                continue;
            }
            if cusps.get(next_cusp) == Some(&u) {
                // A stop where the tangent reverses: a node on each side at the
                // same arc length, arriving along the tangent of the node before
                // and leaving along that of the node after. The curvature at
                // the cusp itself is singular and constrains nothing the
                // neighbours do not: the machine is at rest there.
                let before = params[i.saturating_sub(1)];
                let after = params[(i + 1).min(params.len() - 1)];
                for side in [before, after] {
                    let mut g = self.geometric(side, &mut cursor);
                    g.curvature = Point::zeros();
                    g.curvature_rate = Point::zeros();
                    let mut node = self.node(s, &g, limits);
                    node.v_limit_mm_s = 0.0;
                    node.limit = Limit::Corner;
                    out.push(node);
                }
                restart(&mut span_first, &mut span_s0, out);
                continue;
            }
            let g = self.geometric(u, &mut cursor);
            let node = self.node(s, &g, limits);
            out.push(node);
            restart(&mut span_first, &mut span_s0, out);
        }
        // Exact placement of the last node (the sum of the pieces' lengths may
        // differ from the whole length by rounding).
        if let Some(last) = out.last_mut() {
            last.s_mm = self.s1_mm();
        }
        self.in_path_order(&mut out[first..]);
        self.calm_singular_points(&mut out[first..], &mut cursor, limits);
    }

    /// The nodes' arc lengths in path order, within [s0, s1]: the scaling of
    /// a span's nodes onto its exact length (and of a blend's onto its
    /// length), and the exact placement of the last node, round, and a node
    /// next to a knot or an end could land an ulp past the next (the window
    /// requires non-decreasing arc length: a look-ahead of 1 on a NURBS with
    /// near-repeated points found it). Each node is moved to at least the
    /// previous one's arc length; the moves are of rounding size.
    fn in_path_order(&self, nodes: &mut [Node<D>]) {
        let (s0, s1) = (self.s0_mm, self.s1_mm());
        let mut prev = s0;
        for n in nodes {
            n.s_mm = n.s_mm.max(prev).min(s1);
            prev = n.s_mm;
        }
    }

    /// Near a point where the parametric speed vanishes (a cusp, or an end at
    /// repeated control points) the curvature and its rate computed from the
    /// derivatives are rounding noise (they divide by powers of a speed that
    /// goes to zero), and the speed limits they give, down to 1e-17 mm/s,
    /// would keep the machine there for ever. The machine is at rest at such
    /// a point (a cusp is a stop, and so is a junction with an undefined
    /// tangent), and leaving it jerk-limited its centripetal acceleration
    /// v² |K| vanishes with the distance (the curvature grows no faster than
    /// s^(-2/3) at repeated points, the speed from rest as s^(2/3)): within a
    /// millionth of the piece's length of such a point the nodes keep their
    /// tangent's limits only.
    fn calm_singular_points(&self, nodes: &mut [Node<D>], cursor: &mut Cursor, limits: &Limits<D>) {
        if nodes.is_empty() || matches!(self.geometry, Geometry::Line(_)) {
            return;
        }
        let typical = self.length_mm / (self.u1 - self.u0);
        let vanishes = |u: f64, c: &mut Cursor| {
            let v = self.geometry.derivs::<2>(u, c)[1].norm();
            v.partial_cmp(&(1e-9 * typical)) != Some(std::cmp::Ordering::Greater)
        };
        let mut spots: Vec<f64> = Vec::new();
        if vanishes(self.u0, cursor) {
            spots.push(self.s0_mm);
        }
        if vanishes(self.u1, cursor) {
            spots.push(self.s1_mm());
        }
        // The cusps' own nodes are the stop pairs at their arc length.
        spots.extend(
            nodes
                .windows(2)
                .filter(|w| w[0].is_stop() && w[1].is_stop() && w[0].s_mm == w[1].s_mm)
                .map(|w| w[0].s_mm),
        );
        if spots.is_empty() {
            return;
        }
        spots.sort_by(f64::total_cmp);
        let eps = 1e-6 * self.length_mm;
        let mut k = 0;
        for n in nodes.iter_mut() {
            // The spots are in order, as the nodes are: the nearest one ahead
            // or just behind.
            while k + 1 < spots.len() && spots[k + 1] <= n.s_mm {
                k += 1;
            }
            let near = (n.s_mm - spots[k]).abs() <= eps
                || spots.get(k + 1).is_some_and(|&s| (s - n.s_mm).abs() <= eps);
            if n.limit == Limit::Corner || !near {
                continue;
            }
            n.curvature = Point::zeros();
            n.curvature_rate = Point::zeros();
            let (v, limit) = if n.tangent.norm() > 0.0 {
                speed_limit(&n.tangent, &n.curvature, &n.curvature_rate, limits)
            } else {
                (0.0, Limit::Corner)
            };
            n.v_limit_mm_s = v;
            n.limit = limit;
        }
    }

    fn node(&self, s: f64, g: &Geometric<D>, limits: &Limits<D>) -> Node<D> {
        let (v, limit) = if g.tangent.iter().all(|t| t.is_finite()) {
            speed_limit(&g.tangent, &g.curvature, &g.curvature_rate, limits)
        } else {
            (0.0, Limit::Corner)
        };
        Node {
            s_mm: s,
            tangent: if g.tangent.iter().all(|t| t.is_finite()) {
                g.tangent
            } else {
                Point::zeros()
            },
            curvature: finite_or_zero(g.curvature),
            curvature_rate: finite_or_zero(g.curvature_rate),
            v_limit_mm_s: v,
            limit,
            feed_mm_s: self.feed_mm_s,
            envelope_mm_s: 0.0,
            braking_mm_s2: 0.0,
            hold: false,
        }
    }

    /// Parameters to place nodes at: both ends, every knot, and enough in
    /// between that the tangent turns at most 3 degrees and the arc length is at
    /// most 2 mm between neighbours; then the curvature maxima between them.
    fn sample_params(
        &self,
        params: &mut Vec<f64>,
        cusps: &mut Vec<f64>,
        cursor: &mut Cursor,
        limits: &Limits<D>,
    ) {
        const MAX_DS: f64 = 2.0;
        params.push(self.u0);
        let mut breaks = vec![self.u0];
        if let Geometry::Nurbs(n) = &self.geometry {
            for &k in n.knots() {
                if k > self.u0 && k < self.u1 && breaks.last() != Some(&k) {
                    breaks.push(k);
                }
            }
        }
        breaks.push(self.u1);
        if matches!(self.geometry, Geometry::Line(_)) {
            params.push(self.u1);
            return;
        }
        for w in breaks.windows(2) {
            let (a, b) = (w[0], w[1]);
            // Subdivide uniformly enough for turn and length, then refine.
            let len = kerf_geom::quad::gauss16(
                &mut |x| self.geometry.derivs::<2>(x, &mut Cursor::default())[1].norm(),
                a,
                b,
            );
            let ga = self.geometric(a, cursor);
            let gb = self.geometric_before(b, cursor);
            let kmax = ga
                .curvature
                .norm()
                .max(gb.curvature.norm())
                .max(self.geometric(0.5 * (a + b), cursor).curvature.norm());
            let n_turn = (len * kmax / MAX_TURN).ceil();
            let n_len = (len / MAX_DS).ceil();
            let n = (n_turn.max(n_len).max(4.0) as usize).min(100_000);
            let mut prev = a;
            for i in 1..=n {
                // Exactly `b` at the end: a knot must be found again by value.
                let u = if i == n {
                    b
                } else {
                    a + (b - a) * i as f64 / n as f64
                };
                self.refine(prev, u, params, cusps, cursor, limits, 0);
                params.push(u);
                prev = u;
            }
        }
        // Peaks and cusps were found inside their intervals, in order; sorting
        // keeps the order certain whatever the search returned at the edges.
        params.sort_by(f64::total_cmp);
        params.dedup();
    }

    /// Adds parameters between `a` and `b` where the tangent turns too much, and
    /// the curvature maximum where the curvature peaks between them.
    #[allow(clippy::too_many_arguments)]
    fn refine(
        &self,
        a: f64,
        b: f64,
        params: &mut Vec<f64>,
        cusps: &mut Vec<f64>,
        cursor: &mut Cursor,
        limits: &Limits<D>,
        depth: u32,
    ) {
        let ga = self.geometric(a, cursor);
        let gb = self.geometric_before(b, cursor);
        let m = 0.5 * (a + b);
        let gm = self.geometric(m, cursor);
        let turn = ga.tangent.dot(&gb.tangent).clamp(-1.0, 1.0).acos();
        // The tangent turns by more than a right angle within the chord
        // tolerance: a cusp for every purpose of the machine, which could only
        // sweep it within a period at a jerk far beyond its limits.
        let sharp = turn > std::f64::consts::FRAC_PI_2
            && kerf_geom::quad::gauss16(
                &mut |x| self.geometry.derivs::<2>(x, &mut Cursor::default())[1].norm(),
                a,
                b,
            ) < limits.chord_tolerance_mm;
        // The envelope is interpolated between nodes: where the speed limit
        // changes steeply (near a cusp, the rate of curvature change grows by
        // orders of magnitude), nodes close enough to follow it.
        let steep = || {
            let v = |g: &Geometric<D>| {
                if g.tangent.iter().all(|t| t.is_finite()) {
                    speed_limit(&g.tangent, &g.curvature, &g.curvature_rate, limits).0
                } else {
                    0.0
                }
            };
            let (va, vb) = (v(&ga), v(&gb));
            va.min(vb) < 0.5 * va.max(vb)
        };
        if depth < 12
            && ((turn > MAX_TURN && !sharp) || (turn <= std::f64::consts::FRAC_PI_2 && steep()))
        {
            self.refine(a, m, params, cusps, cursor, limits, depth + 1);
            params.push(m);
            self.refine(m, b, params, cusps, cursor, limits, depth + 1);
            return;
        }
        if turn > std::f64::consts::FRAC_PI_2 || !turn.is_finite() {
            // The tangent reverses within a 4096th of a span or within the
            // chord tolerance: a cusp, where the parametric speed vanishes or
            // nearly so. The machine must stop exactly there.
            let speed = |u: f64, c: &mut Cursor| self.geometry.derivs::<2>(u, c)[1].norm();
            let u = golden(a, b, |u| -speed(u, cursor));
            params.push(u);
            cusps.push(u);
            return;
        }
        // Peaks of the curvature and of its rate of change between samples.
        let norms = |g: &Geometric<D>| (g.curvature.norm(), g.curvature_rate.norm());
        let ((ka, ra), (kb, rb), (km, rm)) = (norms(&ga), norms(&gb), norms(&gm));
        let kappa_peak = km > ka && km > kb;
        let rate_peak = rm > ra && rm > rb;
        // The speed limit itself: its per-axis terms may dip where neither
        // norm peaks.
        let v_of =
            |g: &Geometric<D>| speed_limit(&g.tangent, &g.curvature, &g.curvature_rate, limits).0;
        let v_dip = v_of(&gm) < v_of(&ga).min(v_of(&gb));
        let mut peaks = [f64::NAN; 3];
        if kappa_peak {
            peaks[0] = golden(a, b, |u| self.geometric(u, cursor).curvature.norm());
        }
        if rate_peak {
            peaks[1] = golden(a, b, |u| self.geometric(u, cursor).curvature_rate.norm());
        }
        if v_dip {
            peaks[2] = golden(a, b, |u| -v_of(&self.geometric(u, cursor)));
        }
        params.extend(peaks.iter().filter(|u| u.is_finite()));
        // The extrema of each tangent component (dT/ds = K: where a component
        // of the curvature changes sign, at an arc's axis crossings): a node
        // there, so that no |T_i| peaks between nodes, where the node caps
        // miss it and the generator's axis check (the tangent interpolated
        // between nodes 3 degrees apart) under-estimates it. Within 3 degrees
        // of turn K_i changes sign at most once.
        for i in 0..D {
            let (ka, kb) = (ga.curvature[i], gb.curvature[i]);
            if !(ka.is_finite() && kb.is_finite())
                || ka == 0.0
                || kb == 0.0
                || ka.signum() == kb.signum()
            {
                continue;
            }
            let (mut lo, mut hi) = (a, b);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if mid <= lo || mid >= hi {
                    break;
                }
                let km = self.geometric(mid, cursor).curvature[i];
                if !km.is_finite() || km == 0.0 {
                    (lo, hi) = (mid, mid);
                    break;
                }
                if km.signum() == ka.signum() {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            params.push(0.5 * (lo + hi));
        }
    }

    /// At every interior knot inside the piece where the curvature vector
    /// steps, the node at the knot takes the left-hand geometry and a node
    /// at the same arc length on the right-hand one; both carry the speed limit of the
    /// step, 0 where the tangent turns (a corner: a knot of full
    /// multiplicity).
    fn knot_jumps(
        &self,
        n: &Nurbs<D>,
        limits: &Limits<D>,
    ) -> Vec<(f64, Geometric<D>, Geometric<D>, f64)> {
        let mut out = Vec::new();
        let mut cursor = Cursor::default();
        for w in n.knots().windows(2) {
            let k = w[1];
            if w[0] == k || k <= self.u0 || k >= self.u1 {
                continue;
            }
            // The geometry of the spans either side, at the knot itself.
            let left = Geometric::from_derivatives(&n.derivs_from_left::<4>(k));
            let right = self.geometric(k, &mut cursor);
            // A knot of full multiplicity may turn the tangent: a corner, where
            // the machine must stop (a tangent that jumps would be an
            // acceleration without bound).
            let turn = left.tangent.dot(&right.tangent).clamp(-1.0, 1.0).acos();
            if !turn.is_finite() || turn > crate::blend::TANGENT_ANGLE {
                out.push((k, left, right, 0.0));
                continue;
            }
            let dk = (right.curvature - left.curvature).amax();
            let threshold = 1e-9 * left.curvature.amax().max(right.curvature.amax()).max(1e-6);
            if dk.is_nan() || dk <= threshold {
                // The curvature is continuous here, but its rate d³C/ds³ may
                // step (a cubic is only C2 at a simple knot): a node on each
                // side too, or the interval before the knot is bounded by
                // the right-hand rate only and the jerk v³ K'_i of the
                // left-hand one goes unchecked. No speed cap of its own: each
                // side's node carries its own curvature-rate limit.
                let dr = (right.curvature_rate - left.curvature_rate).amax();
                let r_threshold = 1e-9
                    * left
                        .curvature_rate
                        .amax()
                        .max(right.curvature_rate.amax())
                        .max(1e-6);
                if dr.is_finite() && dr > r_threshold {
                    out.push((k, left, right, f64::INFINITY));
                }
                continue;
            }
            out.push((
                k,
                left,
                right,
                curvature_jump_speed(&left.curvature, &right.curvature, limits),
            ));
        }
        out
    }
}

/// A piece is a path: its geometry restricted to `u0..u1`, starting and ending
/// exactly on its start and end points (the programmed ones where untrimmed).
impl<const D: usize> Path<D> for Piece<D> {
    fn domain(&self) -> (f64, f64) {
        (self.u0, self.u1)
    }
    #[inline]
    fn derivs<const N: usize>(&self, u: f64, cursor: &mut Cursor) -> [Point<D>; N] {
        self.geometry.derivs::<N>(u, cursor)
    }
    fn start(&self) -> Point<D> {
        self.start
    }
    fn end(&self) -> Point<D> {
        self.end
    }
    fn arc_length(&self, u0: f64, u1: f64) -> f64 {
        self.geometry.arc_length(u0, u1)
    }
    fn length(&self) -> f64 {
        self.length_mm
    }
    fn bounding_box(&self) -> kerf_geom::Aabb<D> {
        self.geometry.bounding_box()
    }
}

/// Golden-section search for the maximum of `f` on (a, b).
/// Caps every node of a blend by each axis' velocity at the largest |T_i| of
/// the node and its neighbours. (A blend has few nodes, about 15 degrees of
/// turn apart, where the tangent interpolated between nodes by the
/// generator's axis check is no bound of the true one; other pieces' nodes
/// are 3 degrees apart, with one at every extremum of T_i, and that check
/// follows their tangent to well within the velocity share.) Between two nodes the envelope interpolates the
/// square of their caps (or takes one end's cap for the whole interval, next
/// to a corner); where no |T_i| peaks strictly between the nodes (a blend's
/// nodes include every extremum of every tangent component) the largest
/// |T_i| over the interval is at one of its ends, so both caps, and the
/// envelope in between, hold the axis within its velocity share all along
/// the interval, not only at the nodes. (The generator's own axis check
/// interpolates the tangent between nodes and is no bound of its peak.)
fn axis_speeds_between<const D: usize>(nodes: &mut [Node<D>], limits: &Limits<D>) {
    let tangents: Vec<Point<D>> = nodes.iter().map(|n| n.tangent.abs()).collect();
    for (j, n) in nodes.iter_mut().enumerate() {
        let lo = j.saturating_sub(1);
        let hi = (j + 1).min(tangents.len() - 1);
        let largest = tangents[lo..=hi]
            .iter()
            .fold(Point::<D>::zeros(), |m, t| m.sup(t));
        let mut v = f64::INFINITY;
        for (t, vel) in largest.iter().zip(limits.vel_mm_s.iter()) {
            if *t > 0.0 {
                v = v.min(limits.shares.velocity * vel / t);
            }
        }
        if v < n.v_limit_mm_s {
            n.v_limit_mm_s = v;
            n.limit = Limit::Velocity;
        }
    }
}

fn golden(a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let (mut lo, mut hi) = (a, b);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 > f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
        if hi - lo <= 1e-13 * (b - a).abs().max(1e-300) {
            break;
        }
    }
    0.5 * (lo + hi)
}

fn finite_or_zero<const D: usize>(p: Point<D>) -> Point<D> {
    if p.iter().all(|x| x.is_finite()) {
        p
    } else {
        Point::zeros()
    }
}
