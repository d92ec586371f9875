//! The deviation check of a smoothed curve against its programmed polyline,
//! both ways, made on the curve the planner will get (not assumed from how
//! it was fitted):
//!
//! - **curve to polyline**: every point of the curve lies within the
//!   tolerance of the polyline. The δ-neighbourhood of one segment (a
//!   capsule) is convex, and a polynomial piece lies in the convex hull of its
//!   Bézier control points; so a piece whose control points all lie within δ
//!   of one segment lies within δ of it everywhere. Each span's Bézier piece
//!   is tested against the segments near it, and split in two (at a polyline
//!   vertex when one falls inside, else at its middle) until every piece
//!   passes. This is a proof, not a sampling: no point of the curve between
//!   samples can escape it.
//! - **polyline to curve**: every programmed vertex (and every point the
//!   fit sampled on a long segment) lies within the tolerance of the curve:
//!   its distance to a curve point found by Newton's method from its own
//!   parameter. Any curve point bounds the distance from above, so the check
//!   can only be stricter than the true distance.

// `!(x > 0.0)` on purpose: a NaN must fail the test as a non-positive value does.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

use kerf_geom::Point;

use super::spline::{MAX_DEGREE, Spline};

/// The polyline: vertices with their parameters (arc length along the
/// polyline, in the same frame as the curve's parameter plus `offset`).
pub struct Polyline<'a, const D: usize> {
    pub points: &'a [Point<D>],
    pub params: &'a [f64],
}

/// Distance from `p` to the segment `a`-`b`.
pub fn point_segment<const D: usize>(p: &Point<D>, a: &Point<D>, b: &Point<D>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Most segments tested against one Bézier piece: a piece overlapping more
/// is split first (it is too long to lie near one segment anyway).
const MAX_CANDIDATES: usize = 6;

/// Deepest subdivision of one span.
const MAX_DEPTH: u32 = 24;

impl<const D: usize> Polyline<'_, D> {
    /// Index range of the segments `k` (from point k to k + 1) whose
    /// parameter range overlaps `[lo, hi]`.
    fn segments(&self, lo: f64, hi: f64) -> std::ops::Range<usize> {
        let n = self.points.len();
        if n < 2 {
            return 0..0;
        }
        // First segment whose end parameter reaches lo.
        let first = self.params[1..].partition_point(|&t| t < lo);
        let mut last = first;
        while last < n - 1 && self.params[last] <= hi {
            last += 1;
        }
        first.min(n - 1)..last
    }

    /// Whether every point of `spline` on `[u0, u1]` (spline parameters;
    /// polyline parameter = spline parameter + `offset`) lies within `tol`
    /// of the polyline. `Err(u)` names where a piece could not be shown to.
    pub fn covers(
        &self,
        spline: &Spline<D>,
        offset: f64,
        u0: f64,
        u1: f64,
        tol: f64,
    ) -> Result<(), f64> {
        let p = spline.degree;
        let n = spline.points.len();
        for s in p..n {
            let (a, b) = (spline.knots[s], spline.knots[s + 1]);
            if b <= a || b <= u0 || a >= u1 {
                continue;
            }
            let (a, b) = (a.max(u0), b.min(u1));
            let mut bez = [Point::<D>::zeros(); MAX_DEGREE + 1];
            spline.bezier(s, a, b, &mut bez);
            self.piece(&bez[..=p], a, b, offset, tol, 0)?;
        }
        Ok(())
    }

    /// The polynomial piece on `[a, b]` whose Bézier control points are
    /// `bez` lies within `tol` of the polyline (split by de Casteljau until
    /// each part lies near one segment).
    fn piece(
        &self,
        bez: &[Point<D>],
        a: f64,
        b: f64,
        offset: f64,
        tol: f64,
        depth: u32,
    ) -> Result<(), f64> {
        let margin = 2.0 * tol + 0.25 * (b - a);
        let range = self.segments(a + offset - margin, b + offset + margin);
        if range.len() <= MAX_CANDIDATES && !range.is_empty() {
            // The segment under the piece's middle first: it is usually the one.
            let mid = 0.5 * (a + b) + offset;
            let mut order: [usize; MAX_CANDIDATES] = [0; MAX_CANDIDATES];
            let mut m = 0;
            for k in range.clone() {
                order[m] = k;
                m += 1;
            }
            order[..m].sort_by(|&x, &y| {
                let dx = (0.5 * (self.params[x] + self.params[x + 1]) - mid).abs();
                let dy = (0.5 * (self.params[y] + self.params[y + 1]) - mid).abs();
                dx.total_cmp(&dy)
            });
            for &k in &order[..m] {
                let (sa, sb) = (&self.points[k], &self.points[k + 1]);
                if bez.iter().all(|q| point_segment(q, sa, sb) <= tol) {
                    return Ok(());
                }
            }
        }
        if depth >= MAX_DEPTH || b - a <= 1e-9 * (1.0 + b.abs()) {
            return Err(0.5 * (a + b));
        }
        // Split at a vertex well inside the piece (nearest its middle), so the
        // halves line up with segments; else at the middle.
        let (lo, hi) = (a + 0.1 * (b - a), b - 0.1 * (b - a));
        let inside = self.params.partition_point(|&t| t < lo + offset);
        let mut split = 0.5 * (a + b);
        let mut best = f64::INFINITY;
        let mut k = inside;
        while k < self.params.len() && self.params[k] - offset <= hi {
            let u = self.params[k] - offset;
            let d = (u - 0.5 * (a + b)).abs();
            if d < best {
                best = d;
                split = u;
            }
            k += 1;
        }
        let (left, right) = de_casteljau(bez, (split - a) / (b - a));
        let n = bez.len();
        self.piece(&left[..n], a, split, offset, tol, depth + 1)?;
        self.piece(&right[..n], split, b, offset, tol, depth + 1)
    }
}

/// The Bézier control points of the two parts of a Bézier piece cut at `t`
/// of its parameter range (de Casteljau's algorithm).
fn de_casteljau<const D: usize>(
    bez: &[Point<D>],
    t: f64,
) -> ([Point<D>; MAX_DEGREE + 1], [Point<D>; MAX_DEGREE + 1]) {
    let n = bez.len();
    let mut work = [Point::<D>::zeros(); MAX_DEGREE + 1];
    work[..n].copy_from_slice(bez);
    let mut left = [Point::<D>::zeros(); MAX_DEGREE + 1];
    let mut right = [Point::<D>::zeros(); MAX_DEGREE + 1];
    for r in 0..n {
        left[r] = work[0];
        right[n - 1 - r] = work[n - 1 - r];
        for i in 0..n - 1 - r {
            work[i] = work[i] * (1.0 - t) + work[i + 1] * t;
        }
    }
    (left, right)
}

/// Distance from `p` to the curve near parameter `u` (Newton's method on
/// (C - p)·C' = 0 within `[lo, hi]`, keeping the nearest point seen): an
/// upper bound of the true distance, and equal to it when the start is in
/// the nearest point's basin.
pub fn distance_near<const D: usize>(
    spline: &Spline<D>,
    p: &Point<D>,
    u: f64,
    lo: f64,
    hi: f64,
) -> f64 {
    let mut u = u.clamp(lo, hi);
    let mut best = f64::INFINITY;
    for _ in 0..6 {
        let [c, c1, c2] = spline.derivs::<3>(u);
        let r = c - p;
        let d = r.norm();
        best = best.min(d);
        let f = r.dot(&c1);
        let fp = c1.norm_squared() + r.dot(&c2);
        if !(fp > 0.0) {
            break;
        }
        let next = (u - f / fp).clamp(lo, hi);
        if (next - u).abs() <= 1e-12 * (1.0 + u.abs()) {
            break;
        }
        u = next;
    }
    best.min((spline.point(u) - p).norm())
}

#[cfg(test)]
mod tests {
    use super::super::spline::clamped;
    use super::*;

    type P2 = Point<2>;

    #[test]
    fn a_curve_bulging_past_the_tolerance_is_caught_between_vertices() {
        // Polyline along the x axis; a cubic that rises to about 0.0375 at
        // its middle and is on the axis at both ends and at every vertex
        // parameter but the middle one's neighbourhood.
        let pts = [P2::new(0.0, 0.0), P2::new(1.0, 0.0), P2::new(2.0, 0.0)];
        let params = [0.0, 1.0, 2.0];
        let poly = Polyline {
            points: &pts,
            params: &params,
        };
        let s = Spline {
            degree: 3,
            knots: clamped(3, 2.0, &[]),
            points: vec![
                P2::new(0.0, 0.0),
                P2::new(0.667, 0.05),
                P2::new(1.333, 0.05),
                P2::new(2.0, 0.0),
            ],
        };
        // Peak height 0.75 * 0.05 = 0.0375.
        assert!(poly.covers(&s, 0.0, 0.0, 2.0, 0.04).is_ok());
        assert!(poly.covers(&s, 0.0, 0.0, 2.0, 0.035).is_err());
        let d = distance_near(&s, &P2::new(1.0, 0.0), 1.0, 0.0, 2.0);
        assert!((d - 0.0375).abs() < 1e-3, "{d}");
    }

    #[test]
    fn the_corner_of_a_polyline_is_covered_by_a_curve_that_cuts_it() {
        // A right angle at (1, 0); the curve cuts it at distance about 0.01.
        let pts = [P2::new(0.0, 0.0), P2::new(1.0, 0.0), P2::new(1.0, 1.0)];
        let params = [0.0, 1.0, 2.0];
        let poly = Polyline {
            points: &pts,
            params: &params,
        };
        let s = Spline {
            degree: 3,
            knots: clamped(3, 2.0, &[0.95, 1.05]),
            points: vec![
                P2::new(0.0, 0.0),
                P2::new(0.5, 0.0),
                P2::new(0.95, 0.0),
                P2::new(1.0, 0.05),
                P2::new(1.0, 0.5),
                P2::new(1.0, 1.0),
            ],
        };
        let worst = (0..=2000)
            .map(|i| {
                let q = s.point(2.0 * i as f64 / 2000.0);
                point_segment(&q, &pts[0], &pts[1]).min(point_segment(&q, &pts[1], &pts[2]))
            })
            .fold(0.0, f64::max);
        assert!(
            poly.covers(&s, 0.0, 0.0, 2.0, worst * 1.01).is_ok(),
            "{worst}"
        );
        assert!(
            poly.covers(&s, 0.0, 0.0, 2.0, worst * 0.95).is_err(),
            "{worst}"
        );
    }
}
