//! Clamped polynomial B-splines for the smoother: evaluation (Piegl & Tiller
//! A2.2 and A2.3), blossoms (the Bézier control points of a span), knot
//! insertion (Boehm, A5.1) and the constrained least-squares fit with a
//! smoothing penalty.
//!
//! The smoother works in the polyline's own parameter: the arc length along
//! the programmed polyline, so a parameter is (nearly) an arc length of the
//! curve too, and a knot spacing is a length.

// The Piegl & Tiller algorithms index several arrays with one loop variable;
// written as in the book they are easier to check against it.
#![allow(clippy::needless_range_loop)]

use kerf_geom::Point;

/// Highest degree the smoother fits.
pub const MAX_DEGREE: usize = 5;

const W: usize = MAX_DEGREE + 1;

/// A clamped polynomial B-spline: `knots.len() == points.len() + degree + 1`,
/// the first and last `degree + 1` knots equal.
#[derive(Debug, Clone, PartialEq)]
pub struct Spline<const D: usize> {
    pub degree: usize,
    pub knots: Vec<f64>,
    pub points: Vec<Point<D>>,
}

impl<const D: usize> Spline<D> {
    /// `(u_start, u_end)`.
    pub fn domain(&self) -> (f64, f64) {
        (self.knots[self.degree], self.knots[self.points.len()])
    }

    /// The non-empty span `k` (`knots[k] <= u < knots[k + 1]`) holding `u`;
    /// the first one below the domain, the last one at or past its end.
    pub fn span(&self, u: f64) -> usize {
        let p = self.degree;
        let n = self.points.len();
        let k = &self.knots;
        if u >= k[n] {
            let mut s = n - 1;
            while s > p && k[s] == k[s + 1] {
                s -= 1;
            }
            return s;
        }
        if u <= k[p] {
            let mut s = p;
            while s + 1 < n && k[s + 1] == k[p] {
                s += 1;
            }
            return s;
        }
        // Largest s in [p, n) with k[s] <= u (then k[s] < k[s + 1] since u < k[s + 1]).
        let (mut lo, mut hi) = (p, n);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if u < k[mid] {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        lo
    }

    /// The `degree + 1` basis functions non-zero on span `span` at `u`
    /// (A2.2): `out[j] = N_{span - degree + j}(u)`.
    pub fn basis(&self, span: usize, u: f64, out: &mut [f64; W]) {
        let p = self.degree;
        let k = &self.knots;
        let mut left = [0.0; W];
        let mut right = [0.0; W];
        out[0] = 1.0;
        for j in 1..=p {
            left[j] = u - k[span + 1 - j];
            right[j] = k[span + j] - u;
            let mut saved = 0.0;
            for r in 0..j {
                let temp = out[r] / (right[r + 1] + left[j - r]);
                out[r] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            out[j] = saved;
        }
    }

    /// Basis functions and their derivatives up to order `nd <= degree`
    /// (A2.3): `out[d][j] = N^(d)_{span - degree + j}(u)`.
    pub fn ders_basis(&self, span: usize, u: f64, nd: usize, out: &mut [[f64; W]; W]) {
        let p = self.degree;
        let nd = nd.min(p);
        let k = &self.knots;
        let mut ndu = [[0.0; W]; W];
        let mut left = [0.0; W];
        let mut right = [0.0; W];
        ndu[0][0] = 1.0;
        for j in 1..=p {
            left[j] = u - k[span + 1 - j];
            right[j] = k[span + j] - u;
            let mut saved = 0.0;
            for r in 0..j {
                ndu[j][r] = right[r + 1] + left[j - r];
                let temp = ndu[r][j - 1] / ndu[j][r];
                ndu[r][j] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[j][j] = saved;
        }
        for j in 0..=p {
            out[0][j] = ndu[j][p];
        }
        let mut a = [[0.0; W]; 2];
        for r in 0..=p {
            let (mut s1, mut s2) = (0usize, 1usize);
            a[0][0] = 1.0;
            for kk in 1..=nd {
                let mut d = 0.0;
                let rk = r as isize - kk as isize;
                let pk = p - kk;
                if rk >= 0 {
                    a[s2][0] = a[s1][0] / ndu[pk + 1][rk as usize];
                    d = a[s2][0] * ndu[rk as usize][pk];
                }
                let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
                let j2 = if r as isize - 1 <= pk as isize {
                    kk - 1
                } else {
                    p - r
                };
                for j in j1..=j2 {
                    let idx = (rk + j as isize) as usize;
                    a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][idx];
                    d += a[s2][j] * ndu[idx][pk];
                }
                if r <= pk {
                    a[s2][kk] = -a[s1][kk - 1] / ndu[pk + 1][r];
                    d += a[s2][kk] * ndu[r][pk];
                }
                out[kk][r] = d;
                std::mem::swap(&mut s1, &mut s2);
            }
        }
        let mut f = p as f64;
        for kk in 1..=nd {
            for j in 0..=p {
                out[kk][j] *= f;
            }
            f *= (p - kk) as f64;
        }
        for row in out.iter_mut().skip(nd + 1) {
            *row = [0.0; W];
        }
    }

    /// C(u).
    pub fn point(&self, u: f64) -> Point<D> {
        let span = self.span(u);
        let mut n = [0.0; W];
        self.basis(span, u, &mut n);
        let p = self.degree;
        let mut c = Point::<D>::zeros();
        for j in 0..=p {
            c += self.points[span - p + j] * n[j];
        }
        c
    }

    /// `[C(u), C'(u), ..., C^(N-1)(u)]`.
    pub fn derivs<const N: usize>(&self, u: f64) -> [Point<D>; N] {
        let span = self.span(u);
        let mut d = [[0.0; W]; W];
        self.ders_basis(span, u, N - 1, &mut d);
        let p = self.degree;
        let mut out = [Point::<D>::zeros(); N];
        for (k, o) in out.iter_mut().enumerate() {
            for j in 0..=p {
                *o += self.points[span - p + j] * d[k][j];
            }
        }
        out
    }

    /// The blossom f(t_1, ..., t_degree) of the polynomial of span `span`
    /// (de Boor's triangle with one argument per level).
    pub fn blossom(&self, span: usize, args: &[f64]) -> Point<D> {
        let p = self.degree;
        let k = &self.knots;
        let mut d = [Point::<D>::zeros(); W];
        for j in 0..=p {
            d[j] = self.points[span - p + j];
        }
        for (r, &t) in args.iter().enumerate().take(p) {
            let r = r + 1;
            for j in (r..=p).rev() {
                let i = span - p + j;
                let denom = k[i + p + 1 - r] - k[i];
                let alpha = if denom > 0.0 { (t - k[i]) / denom } else { 0.0 };
                d[j] = d[j - 1] * (1.0 - alpha) + d[j] * alpha;
            }
        }
        d[p]
    }

    /// The Bézier control points of span `span` between parameters `a` and
    /// `b` (inside or equal to the span's ends): the curve there lies in their
    /// convex hull.
    pub fn bezier(&self, span: usize, a: f64, b: f64, out: &mut [Point<D>; W]) {
        let p = self.degree;
        let mut args = [0.0; W];
        for j in 0..=p {
            for (i, x) in args.iter_mut().enumerate().take(p) {
                *x = if i < p - j { a } else { b };
            }
            out[j] = self.blossom(span, &args[..p]);
        }
    }

    /// Inserts the knot `u` once (Boehm; Piegl & Tiller A5.1 with r = 1).
    /// `u` must lie inside the domain and have multiplicity below `degree`.
    pub fn insert(&mut self, u: f64) {
        let p = self.degree;
        let n = self.points.len();
        let k = {
            // Last index with knots[k] <= u, within [p, n - 1].
            let mut s = self.span(u);
            while s + 1 < n && self.knots[s + 1] <= u {
                s += 1;
            }
            s
        };
        let mut pts = Vec::with_capacity(n + 1);
        pts.extend_from_slice(&self.points[..=k - p]);
        for i in k - p + 1..=k {
            let denom = self.knots[i + p] - self.knots[i];
            let a = if denom > 0.0 {
                (u - self.knots[i]) / denom
            } else {
                0.0
            };
            pts.push(self.points[i - 1] * (1.0 - a) + self.points[i] * a);
        }
        pts.extend_from_slice(&self.points[k..]);
        self.points = pts;
        self.knots.insert(k + 1, u);
    }

    /// The part of the curve on `[domain start, u]`, `u` an interior knot:
    /// the knot is raised to multiplicity `degree` and the curve cut there.
    pub fn left_of(&self, u: f64) -> Spline<D> {
        let p = self.degree;
        let mut s = self.clone();
        let mult = s.knots.iter().filter(|&&k| k == u).count();
        for _ in mult..p {
            s.insert(u);
        }
        // `u` now occupies knots[r - p + 1..=r].
        let r = s.knots.iter().rposition(|&k| k == u).unwrap_or(p);
        let mut knots = s.knots[..=r].to_vec();
        knots.push(u);
        let points = s.points[..=r - p].to_vec();
        Spline {
            degree: p,
            knots,
            points,
        }
    }
}

/// A datum of the fit: the point the curve should pass near at parameter `u`,
/// with its weight (the length of polyline it stands for).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datum<const D: usize> {
    pub u: f64,
    pub point: Point<D>,
    pub weight: f64,
}

/// The fixed control points at the start that give the curve the
/// derivatives `derivs` (C, C', ..., C^(m-1), m <= degree) at the domain
/// start, for the knot vector `knots`: a triangular system, since only the
/// first k + 1 basis functions have a k-th derivative there.
pub fn start_points<const D: usize>(
    degree: usize,
    knots: &[f64],
    derivs: &[Point<D>],
) -> Option<Vec<Point<D>>> {
    let m = derivs.len().min(degree);
    let n = knots.len() - degree - 1;
    let probe = Spline {
        degree,
        knots: knots.to_vec(),
        points: vec![Point::<D>::zeros(); n],
    };
    let u = knots[degree];
    let span = probe.span(u);
    if span != degree {
        return None;
    }
    let mut d = [[0.0; W]; W];
    probe.ders_basis(span, u, m.saturating_sub(1), &mut d);
    let mut out: Vec<Point<D>> = Vec::with_capacity(m);
    for k in 0..m {
        let mut rhs = derivs[k];
        for (i, q) in out.iter().enumerate() {
            rhs -= q * d[k][i];
        }
        let diag = d[k][k];
        if !(diag.is_finite() && diag.abs() > 0.0) {
            return None;
        }
        out.push(rhs / diag);
    }
    Some(out)
}

/// The fixed control points at the end that give the curve the derivatives
/// `derivs` at the domain end: [`start_points`] of the reversed curve.
pub fn end_points<const D: usize>(
    degree: usize,
    knots: &[f64],
    derivs: &[Point<D>],
) -> Option<Vec<Point<D>>> {
    let (a, b) = (knots[degree], knots[knots.len() - 1 - degree]);
    let reversed: Vec<f64> = knots.iter().rev().map(|k| a + b - k).collect();
    let flipped: Vec<Point<D>> = derivs
        .iter()
        .enumerate()
        .map(|(k, d)| if k % 2 == 1 { -d } else { *d })
        .collect();
    let mut points = start_points(degree, &reversed, &flipped)?;
    points.reverse();
    Some(points)
}

/// The least-squares problem of one window.
pub struct Fit<'a, const D: usize> {
    pub degree: usize,
    /// The full clamped knot vector.
    pub knots: &'a [f64],
    /// Data, `u` non-decreasing, inside the domain.
    pub data: &'a [Datum<D>],
    /// Control points fixed at the start (1: the position; `degree`: every
    /// derivative below the degree).
    pub start: &'a [Point<D>],
    /// Control points fixed at the end (1: the position, the curve ends
    /// exactly there; `degree`: every derivative below the degree too).
    pub end: &'a [Point<D>],
    /// Weight of the penalty on the degree-th derivative, `∫ |C^(p)|² du`
    /// (mm^(2 degree)): a smoothing length to the power 2 degree.
    pub lambda: f64,
}

impl<const D: usize> Fit<'_, D> {
    /// Solves for the control points: minimises Σ w |C(u) - P|² + λ ∫|C^(p)|²
    /// over the free control points (banded normal equations, Cholesky).
    /// `None` if the system is singular.
    pub fn solve(&self) -> Option<Spline<D>> {
        let p = self.degree;
        let n = self.knots.len() - p - 1;
        let fixed_start = self.start.len();
        let fixed_end = self.end.len();
        if fixed_start + fixed_end > n || fixed_start == 0 {
            return None;
        }
        let mut spline = Spline {
            degree: p,
            knots: self.knots.to_vec(),
            points: vec![Point::<D>::zeros(); n],
        };
        spline.points[..fixed_start].copy_from_slice(self.start);
        spline.points[n - fixed_end..].copy_from_slice(self.end);
        let free0 = fixed_start;
        let free1 = n - fixed_end;
        if free1 <= free0 {
            return Some(spline);
        }
        // Lower band of the normal matrix over all n points: band[i][j] is
        // M[i][i - j], j <= p.
        let mut band = vec![[0.0f64; W]; n];
        let mut rhs = vec![Point::<D>::zeros(); n];
        let mut basis = [0.0; W];
        let add = |band: &mut Vec<[f64; W]>,
                   rhs: &mut Vec<Point<D>>,
                   span: usize,
                   nb: &[f64; W],
                   w: f64,
                   target: Option<&Point<D>>| {
            let first = span - p;
            for a in 0..=p {
                if nb[a] == 0.0 {
                    continue;
                }
                let wa = w * nb[a];
                for b in 0..=a {
                    band[first + a][a - b] += wa * nb[b];
                }
                if let Some(t) = target {
                    rhs[first + a] += t * wa;
                }
            }
        };
        let mut span = p;
        for d in self.data {
            // Data come in order: walk the span forward.
            while span + 1 < n && self.knots[span + 1] <= d.u {
                span += 1;
            }
            while span > p && self.knots[span] > d.u {
                span -= 1;
            }
            spline.basis(span, d.u, &mut basis);
            add(&mut band, &mut rhs, span, &basis, d.weight, Some(&d.point));
        }
        if self.lambda > 0.0 {
            let mut ders = [[0.0; W]; W];
            for s in p..n {
                let h = self.knots[s + 1] - self.knots[s];
                if h <= 0.0 {
                    continue;
                }
                spline.ders_basis(s, self.knots[s] + 0.5 * h, p, &mut ders);
                let row = ders[p];
                add(&mut band, &mut rhs, s, &row, self.lambda * h, None);
            }
        }
        // Move the fixed points to the right-hand side.
        let get = |band: &Vec<[f64; W]>, i: usize, j: usize| -> f64 {
            let (r, c) = if i >= j { (i, j) } else { (j, i) };
            if r - c > p { 0.0 } else { band[r][r - c] }
        };
        for i in free0..free1 {
            let lo = i.saturating_sub(p);
            let hi = (i + p).min(n - 1);
            for j in lo..=hi {
                if (j < free0 || j >= free1) && j != i {
                    let m = get(&band, i, j);
                    if m != 0.0 {
                        rhs[i] -= spline.points[j] * m;
                    }
                }
            }
        }
        // Banded Cholesky of the free block, in place.
        let m = free1 - free0;
        let mut l = vec![[0.0f64; W]; m];
        for i in 0..m {
            for j in i.saturating_sub(p)..=i {
                let mut sum = get(&band, free0 + i, free0 + j);
                for k in i.saturating_sub(p).max(j.saturating_sub(p))..j {
                    sum -= l[i][i - k] * l[j][j - k];
                }
                if i == j {
                    if !(sum > 0.0 && sum.is_finite()) {
                        return None;
                    }
                    l[i][0] = sum.sqrt();
                } else {
                    l[i][i - j] = sum / l[j][0];
                }
            }
        }
        // Forward and back substitution.
        let mut y = vec![Point::<D>::zeros(); m];
        for i in 0..m {
            let mut s = rhs[free0 + i];
            for k in i.saturating_sub(p)..i {
                s -= y[k] * l[i][i - k];
            }
            y[i] = s / l[i][0];
        }
        for i in (0..m).rev() {
            let mut s = y[i];
            for k in i + 1..=(i + p).min(m - 1) {
                s -= spline.points[free0 + k] * l[k][k - i];
            }
            spline.points[free0 + i] = s / l[i][0];
        }
        if spline
            .points
            .iter()
            .any(|q| q.iter().any(|x| !x.is_finite()))
        {
            return None;
        }
        Some(spline)
    }
}

/// A clamped knot vector of degree `p` over `[0, end]` with `interior` knots.
pub fn clamped(p: usize, end: f64, interior: &[f64]) -> Vec<f64> {
    let mut k = vec![0.0; p + 1];
    k.extend_from_slice(interior);
    k.extend(std::iter::repeat_n(end, p + 1));
    k
}

#[cfg(test)]
mod tests {
    use super::*;

    type P2 = Point<2>;

    fn sample_spline() -> Spline<2> {
        Spline {
            degree: 3,
            knots: clamped(3, 4.0, &[1.0, 2.5, 3.0]),
            points: vec![
                P2::new(0.0, 0.0),
                P2::new(1.0, 2.0),
                P2::new(2.0, -1.0),
                P2::new(3.0, 3.0),
                P2::new(4.0, 0.5),
                P2::new(5.0, 1.0),
                P2::new(6.0, 0.0),
            ],
        }
    }

    #[test]
    fn matches_kerf_geom_evaluation() {
        let s = sample_spline();
        let n = kerf_geom::Nurbs::new(
            3,
            s.points.clone(),
            vec![1.0; s.points.len()],
            s.knots.clone(),
        )
        .unwrap();
        let mut c = kerf_geom::Cursor::default();
        for i in 0..=40 {
            let u = 4.0 * i as f64 / 40.0;
            let a = s.derivs::<4>(u);
            let b = kerf_geom::Path::derivs::<4>(&n, u, &mut c);
            for k in 0..4 {
                assert!(
                    (a[k] - b[k]).norm() < 1e-9 * (1.0 + b[k].norm()),
                    "u {u} k {k}"
                );
            }
        }
    }

    #[test]
    fn bezier_pieces_and_insertion_keep_the_curve() {
        let s = sample_spline();
        let mut b = [P2::zeros(); W];
        // Span [1, 2.5], sub-piece [1.5, 2.0]: its end points are on the curve.
        let span = s.span(1.7);
        s.bezier(span, 1.5, 2.0, &mut b);
        assert!((b[0] - s.point(1.5)).norm() < 1e-12);
        assert!((b[3] - s.point(2.0)).norm() < 1e-12);
        let mut t = s.clone();
        t.insert(1.7);
        t.insert(1.7);
        for i in 0..=40 {
            let u = 4.0 * i as f64 / 40.0;
            assert!((t.point(u) - s.point(u)).norm() < 1e-12);
        }
        let left = s.left_of(2.5);
        assert_eq!(left.domain(), (0.0, 2.5));
        for i in 0..=20 {
            let u = 2.5 * i as f64 / 20.0;
            assert!((left.point(u) - s.point(u)).norm() < 1e-12, "{u}");
        }
        assert!((left.points.last().unwrap() - s.point(2.5)).norm() < 1e-12);
    }

    #[test]
    fn fixed_start_points_reproduce_the_derivatives() {
        let s = sample_spline();
        let d = s.derivs::<3>(2.5);
        let knots = clamped(3, 3.0, &[0.7, 1.9]);
        let q = start_points(3, &knots, &d).unwrap();
        let mut t = Spline {
            degree: 3,
            knots: knots.clone(),
            points: vec![P2::zeros(); knots.len() - 4],
        };
        t.points[..3].copy_from_slice(&q);
        t.points[3] = P2::new(9.0, 9.0);
        let e = t.derivs::<3>(0.0);
        for k in 0..3 {
            assert!((e[k] - d[k]).norm() < 1e-9, "{k}: {:?} {:?}", e[k], d[k]);
        }
    }

    #[test]
    fn fixed_end_points_reproduce_the_derivatives() {
        let s = sample_spline();
        let d = s.derivs::<3>(1.7);
        let knots = clamped(3, 2.0, &[0.4, 1.1, 1.5]);
        let q = end_points(3, &knots, &d).unwrap();
        let mut t = Spline {
            degree: 3,
            knots: knots.clone(),
            points: vec![P2::new(-3.0, 1.0); knots.len() - 4],
        };
        let n = t.points.len();
        t.points[n - 3..].copy_from_slice(&q);
        let e = t.derivs::<3>(2.0);
        for k in 0..3 {
            assert!((e[k] - d[k]).norm() < 1e-9, "{k}: {:?} {:?}", e[k], d[k]);
        }
    }

    #[test]
    fn least_squares_reproduces_a_cubic_exactly() {
        let s = sample_spline();
        let data: Vec<Datum<2>> = (0..=200)
            .map(|i| {
                let u = 4.0 * i as f64 / 200.0;
                Datum {
                    u,
                    point: s.point(u),
                    weight: 0.02,
                }
            })
            .collect();
        let fit = Fit {
            degree: 3,
            knots: &s.knots,
            data: &data,
            start: &s.points[..1],
            end: &s.points[s.points.len() - 1..],
            lambda: 0.0,
        }
        .solve()
        .unwrap();
        for (a, b) in fit.points.iter().zip(&s.points) {
            assert!((a - b).norm() < 1e-9);
        }
    }
}
