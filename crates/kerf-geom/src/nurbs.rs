//! Non-uniform rational B-splines.

// The Piegl & Tiller algorithms index several arrays with one loop variable;
// written as in the book they are easier to check against it.
#![allow(clippy::needless_range_loop)]

use crate::{Aabb, Cursor, DerivCount, Path, Point, quad};

/// Why a NURBS definition was refused. The interpreter passes these on with the
/// source line of the block that defined the curve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NurbsError {
    #[error("degree {degree} is not supported (1 to {max})")]
    Degree { degree: usize, max: usize },
    #[error("a degree {degree} curve needs at least {needed} control points, found {found}")]
    TooFewPoints {
        degree: usize,
        needed: usize,
        found: usize,
    },
    #[error("{points} control points of degree {degree} need {expected} knots, found {found}")]
    KnotCount {
        points: usize,
        degree: usize,
        expected: usize,
        found: usize,
    },
    #[error("{weights} weights for {points} control points")]
    WeightCount { points: usize, weights: usize },
    #[error("knot {index} ({value}) is less than the knot before it ({previous})")]
    KnotsDecreasing {
        index: usize,
        value: f64,
        previous: f64,
    },
    #[error(
        "the first {multiplicity} knots must be equal (clamped start); knot {index} is {value}, not {first}"
    )]
    NotClampedStart {
        multiplicity: usize,
        index: usize,
        value: f64,
        first: f64,
    },
    #[error(
        "the last {multiplicity} knots must be equal (clamped end); knot {index} is {value}, not {last}"
    )]
    NotClampedEnd {
        multiplicity: usize,
        index: usize,
        value: f64,
        last: f64,
    },
    #[error("the knot vector spans no parameter range (all knots equal {value})")]
    EmptyDomain { value: f64 },
    #[error("knot {index} has multiplicity {multiplicity}; at most {max} allowed there")]
    KnotMultiplicity {
        index: usize,
        multiplicity: usize,
        max: usize,
    },
    #[error("weight {index} is {value}; weights must be positive")]
    WeightNotPositive { index: usize, value: f64 },
    #[error(
        "weight {index} is {value}, {ratio:.3e} times weight {other} ({other_value}) of the same span; at most {max:e} allowed (beyond it the curve is a corner the arithmetic cannot follow)",
        ratio = value / other_value,
        max = MAX_WEIGHT_RATIO
    )]
    WeightRatio {
        index: usize,
        value: f64,
        other: usize,
        other_value: f64,
    },
    #[error("{what} {index} is not a finite number")]
    NonFinite { what: &'static str, index: usize },
}

/// Largest ratio between two weights of one knot span (the degree + 1
/// consecutive weights that shape it). A span's weights set how unevenly its
/// parameter runs along it: at a ratio of 1e6 the curve turns within a
/// millionth of its parameter range, the arithmetic of its derivatives
/// (curvature, its rate of change) cancels to noise there, and the planner
/// could not follow the corner it makes (weights `1, 1e14, 1` ran at 13x the
/// velocity limit). CAM output and LinuxCNC's examples stay under 500.
pub const MAX_WEIGHT_RATIO: f64 = 1e4;

/// Highest degree kerf evaluates. Fanuc allows rank 2..4 (degree 1..3); LinuxCNC
/// programs use order 5 (degree 4); kerf goes to 7.
pub const MAX_DEGREE: usize = 7;

/// A clamped NURBS curve in `D` dimensions, validated at construction.
///
/// Besides the definition it keeps the weighted control points `w_i P_i` (the
/// homogeneous numerators, so evaluation does not multiply them again) and the
/// arc length at the start of every knot span (so a length query integrates at
/// most two partial spans). Both are functions of the definition.
#[derive(Debug, Clone, PartialEq)]
pub struct Nurbs<const D: usize> {
    degree: usize,
    points: Vec<Point<D>>,
    weights: Vec<f64>,
    knots: Vec<f64>,
    /// `w_i P_i`.
    weighted: Vec<Point<D>>,
    /// Per knot span `k` (from `degree`), the reciprocals of the knot
    /// differences `knots[k + r + 1] - knots[k + 1 - j + r]` (`1 <= j <= degree`,
    /// `r < j`) that A2.3 divides by: they do not depend on `u`, and a division
    /// costs as much as the rest of an evaluation. `degree (degree + 1) / 2`
    /// entries per span.
    inv_knot_diff: Vec<f64>,
    /// Per knot span `k` (from `degree`), the Taylor coefficients of the
    /// homogeneous curve (w C, w) about the span's midpoint m in
    /// t = (u - m) / (h / 2), h the span's length: `degree + 1` entries per
    /// span, coefficient j = A^(j)(m) (h/2)^j / j!, computed with A2.3 when the
    /// curve is built. Evaluation is then Horner's rule (see
    /// [`Nurbs::derivs_by_basis`] for the A2.3 evaluation itself).
    taylor_points: Vec<Point<D>>,
    taylor_weights: Vec<f64>,
    /// Per knot span: (m, 2 / h); (0, 0) for an empty span.
    span_frame: Vec<(f64, f64)>,
    /// Arc length from the domain start to `knots[degree + j]`, for
    /// `j` in `0..=points.len() - degree`; the last entry is the total length.
    span_length: Vec<f64>,
}

impl<const D: usize> Nurbs<D> {
    /// Validates and builds a curve: `knots.len() == points.len() + degree + 1`,
    /// knots non-decreasing, the first and last `degree + 1` knots equal
    /// (clamped), no interior knot of multiplicity above `degree`, weights
    /// positive, every number finite.
    pub fn new(
        degree: usize,
        points: Vec<Point<D>>,
        weights: Vec<f64>,
        knots: Vec<f64>,
    ) -> Result<Self, NurbsError> {
        Self::build(degree, points, weights, knots, None)
    }

    fn build(
        degree: usize,
        points: Vec<Point<D>>,
        weights: Vec<f64>,
        knots: Vec<f64>,
        known_length: Option<f64>,
    ) -> Result<Self, NurbsError> {
        if degree == 0 || degree > MAX_DEGREE {
            return Err(NurbsError::Degree {
                degree,
                max: MAX_DEGREE,
            });
        }
        let n = points.len();
        if n < degree + 1 {
            return Err(NurbsError::TooFewPoints {
                degree,
                needed: degree + 1,
                found: n,
            });
        }
        if weights.len() != n {
            return Err(NurbsError::WeightCount {
                points: n,
                weights: weights.len(),
            });
        }
        let expected = n + degree + 1;
        if knots.len() != expected {
            return Err(NurbsError::KnotCount {
                points: n,
                degree,
                expected,
                found: knots.len(),
            });
        }
        for (index, p) in points.iter().enumerate() {
            if p.iter().any(|c| !c.is_finite()) {
                return Err(NurbsError::NonFinite {
                    what: "control point",
                    index,
                });
            }
        }
        for (index, &w) in weights.iter().enumerate() {
            if !w.is_finite() {
                return Err(NurbsError::NonFinite {
                    what: "weight",
                    index,
                });
            }
            if w <= 0.0 {
                return Err(NurbsError::WeightNotPositive { index, value: w });
            }
        }
        for (index, &k) in knots.iter().enumerate() {
            if !k.is_finite() {
                return Err(NurbsError::NonFinite {
                    what: "knot",
                    index,
                });
            }
            if index > 0 && k < knots[index - 1] {
                return Err(NurbsError::KnotsDecreasing {
                    index,
                    value: k,
                    previous: knots[index - 1],
                });
            }
        }
        // The weights of each span within MAX_WEIGHT_RATIO of each other.
        for (start, w) in weights.windows(degree + 1).enumerate() {
            let (mut lo, mut hi) = (0, 0);
            for (i, &v) in w.iter().enumerate() {
                if v < w[lo] {
                    lo = i;
                }
                if v > w[hi] {
                    hi = i;
                }
            }
            if w[hi] > MAX_WEIGHT_RATIO * w[lo] {
                // Name the weight that stands out: the one further from 1.
                let (index, other) = if w[hi].ln().abs() >= w[lo].ln().abs() {
                    (start + hi, start + lo)
                } else {
                    (start + lo, start + hi)
                };
                return Err(NurbsError::WeightRatio {
                    index,
                    value: weights[index],
                    other,
                    other_value: weights[other],
                });
            }
        }
        let first = knots[0];
        let last = knots[expected - 1];
        if first == last {
            return Err(NurbsError::EmptyDomain { value: first });
        }
        for (index, &value) in knots.iter().enumerate().take(degree + 1) {
            if value != first {
                return Err(NurbsError::NotClampedStart {
                    multiplicity: degree + 1,
                    index,
                    value,
                    first,
                });
            }
        }
        for (index, &value) in knots.iter().enumerate().skip(expected - degree - 1) {
            if value != last {
                return Err(NurbsError::NotClampedEnd {
                    multiplicity: degree + 1,
                    index,
                    value,
                    last,
                });
            }
        }
        // An interior knot may repeat up to `degree` times (the curve is then only C0
        // there); more would let it jump. An end knot repeats exactly degree + 1 times.
        let mut start = 0;
        while start < expected {
            let mut end = start;
            while end + 1 < expected && knots[end + 1] == knots[start] {
                end += 1;
            }
            let multiplicity = end - start + 1;
            let at_end = start == 0 || end == expected - 1;
            let max = if at_end { degree + 1 } else { degree };
            if multiplicity > max {
                return Err(NurbsError::KnotMultiplicity {
                    index: start,
                    multiplicity,
                    max,
                });
            }
            start = end + 1;
        }
        let weighted = points.iter().zip(&weights).map(|(p, &w)| p * w).collect();
        let per_span = degree * (degree + 1) / 2;
        let mut inv_knot_diff = Vec::with_capacity((n - degree) * per_span);
        for k in degree..n {
            for j in 1..=degree {
                for r in 0..j {
                    inv_knot_diff.push(1.0 / (knots[k + r + 1] - knots[k + 1 + r - j]));
                }
            }
        }
        let mut curve = Self {
            degree,
            points,
            weights,
            knots,
            weighted,
            inv_knot_diff,
            taylor_points: Vec::new(),
            taylor_weights: Vec::new(),
            span_frame: Vec::new(),
            span_length: Vec::new(),
        };
        curve.taylor();
        curve.span_length = match known_length {
            Some(length) => vec![0.0, length],
            None => curve.span_lengths(),
        };
        Ok(curve)
    }

    /// A polynomial Bézier curve (weights 1, one span, `u` in [0, 1]) whose arc
    /// length the caller has measured already: the planner's corner blends, built
    /// by the hundred thousand, measure theirs while placing their nodes (to
    /// rounding, with Gauss-Legendre on short sub-intervals). Validated as
    /// [`Nurbs::new`]; `length_mm` must be finite and positive.
    pub fn bezier_with_length(points: Vec<Point<D>>, length_mm: f64) -> Result<Self, NurbsError> {
        if !(length_mm.is_finite() && length_mm > 0.0) {
            return Err(NurbsError::NonFinite {
                what: "length",
                index: 0,
            });
        }
        let degree = points.len().saturating_sub(1);
        let n = points.len();
        let mut knots = vec![0.0; n];
        knots.extend(std::iter::repeat_n(1.0, n));
        Self::build(degree, points, vec![1.0; n], knots, Some(length_mm))
    }

    pub fn degree(&self) -> usize {
        self.degree
    }
    pub fn points(&self) -> &[Point<D>] {
        &self.points
    }
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }
    /// The parameter range `[u_min, u_max]`.
    pub fn domain(&self) -> (f64, f64) {
        (self.knots[self.degree], self.knots[self.points.len()])
    }
}

/// Binomial coefficients C(k, i) for k < 4 (rational derivatives up to third order).
const BINOMIAL: [[f64; 4]; 4] = [
    [1.0, 0.0, 0.0, 0.0],
    [1.0, 1.0, 0.0, 0.0],
    [1.0, 2.0, 1.0, 0.0],
    [1.0, 3.0, 3.0, 1.0],
];

/// Sub-intervals per knot span and coordinate searched for sign changes of the
/// derivative in [`Nurbs::bounding_box`], per unit of degree.
pub const BOX_SAMPLES_PER_DEGREE: usize = 8;

impl<const D: usize> Nurbs<D> {
    /// The knot span `k` (`knots[k] <= u < knots[k + 1]`, `degree <= k < n`)
    /// holding `u`; Piegl & Tiller A2.1, started from the cursor's span.
    ///
    /// The hinted span and the next three are tried first (forward walking
    /// crosses one knot at a time), then a binary search. `u` at or past the
    /// domain end gives the last non-empty span, below the start the first; a
    /// NaN gives the first span.
    #[inline]
    pub fn find_span(&self, u: f64, cursor: &mut Cursor) -> usize {
        let p = self.degree;
        let n = self.points.len();
        let k = &self.knots;
        let h = cursor.span;
        if h >= p && h < n && k[h] <= u {
            if u < k[h + 1] {
                return h;
            }
            // Clamped: knots[n - 1] < knots[n], so span n - 1 is never empty and
            // u >= knots[n] belongs to it.
            if u >= k[n] {
                cursor.span = n - 1;
                return n - 1;
            }
            for j in h + 1..(h + 4).min(n) {
                if u < k[j + 1] {
                    cursor.span = j;
                    return j;
                }
            }
        }
        // The number of knots in knots[p..=n] that are <= u, minus one.
        let below = k[p..=n].partition_point(|&x| x <= u);
        let span = (p + below).saturating_sub(1).clamp(p, n - 1);
        cursor.span = span;
        span
    }

    /// The basis functions of span `span` at `u` and their first `N - 1`
    /// derivatives (Piegl & Tiller A2.3), `K = degree + 1`. Rows past the
    /// degree are zero. The book's lower triangle `ndu[j][r]` (knot
    /// differences, only ever divided by) is replaced by the precomputed
    /// reciprocals `inv(j, r)`.
    #[inline(always)]
    fn basis_derivs<const K: usize, const N: usize>(&self, span: usize, u: f64) -> [[f64; K]; N] {
        let p = K - 1;
        // knots[span + 1 - p ..= span + p], as a slice of known length
        // (knots[span + i] is kn[p - 1 + i]): the indices below need no checks.
        let kn = &self.knots[span + 1 - p..span + p + 1];
        let per_span = p * (p + 1) / 2;
        // A slice of known length: the constant indices below need no checks.
        let table = &self.inv_knot_diff[(span - p) * per_span..(span - p + 1) * per_span];
        let inv = |j: usize, r: usize| table[j * (j - 1) / 2 + r];
        // Upper triangle and diagonal: ndu[r][j] = N_{span-j+r, j}(u).
        let mut ndu = [[0.0; K]; K];
        let mut left = [0.0; K];
        let mut right = [0.0; K];
        ndu[0][0] = 1.0;
        for j in 1..=p {
            left[j] = u - kn[p - j];
            right[j] = kn[p - 1 + j] - u;
            let mut saved = 0.0;
            for r in 0..j {
                let temp = ndu[r][j - 1] * inv(j, r);
                ndu[r][j] = saved + right[r + 1] * temp;
                saved = left[j - r] * temp;
            }
            ndu[j][j] = saved;
        }
        let mut ders = [[0.0; K]; N];
        for j in 0..=p {
            ders[0][j] = ndu[j][p];
        }
        let nd = (N - 1).min(p);
        if nd == 0 {
            return ders;
        }
        if nd == 1 {
            // The book's loop for k = 1 alone (the interpolators' hot path):
            // a_{1,0} = inv(p, r - 1), a_{1,1} = -inv(p, r).
            for r in 0..=p {
                let mut d = 0.0;
                if r >= 1 {
                    d = inv(p, r - 1) * ndu[r - 1][p - 1];
                }
                if r < p {
                    d -= inv(p, r) * ndu[r][p - 1];
                }
                ders[1][r] = d * p as f64;
            }
            return ders;
        }
        // The book's a[s1] / a[s2] rows, as two arrays swapped by value (a
        // row index chosen at run time would keep them out of registers).
        for r in 0..=p {
            let mut prev = [0.0; K];
            let mut cur = [0.0; K];
            prev[0] = 1.0;
            for k in 1..=nd {
                let mut d = 0.0;
                let pk = p - k;
                if r >= k {
                    let rk = r - k;
                    cur[0] = prev[0] * inv(pk + 1, rk);
                    d = cur[0] * ndu[rk][pk];
                }
                // j1 = 1 if r - k >= -1 else k - r;  j2 = k - 1 if r - 1 <= p - k else p - r.
                let j1 = if r + 1 >= k { 1 } else { k - r };
                let j2 = if r <= pk + 1 { k - 1 } else { p - r };
                for j in j1..=j2 {
                    // r - k + j >= 0 because j >= j1.
                    let rkj = r + j - k;
                    cur[j] = (prev[j] - prev[j - 1]) * inv(pk + 1, rkj);
                    d += cur[j] * ndu[rkj][pk];
                }
                if r <= pk {
                    cur[k] = -prev[k - 1] * inv(pk + 1, r);
                    d += cur[k] * ndu[r][pk];
                }
                ders[k][r] = d;
                std::mem::swap(&mut prev, &mut cur);
            }
        }
        let mut factor = p as f64;
        for (k, row) in ders.iter_mut().enumerate().take(nd + 1).skip(1) {
            for v in row.iter_mut() {
                *v *= factor;
            }
            factor *= (p - k) as f64;
        }
        ders
    }

    /// Fills the Taylor coefficients of every span (A2.3 at its midpoint).
    fn taylor(&mut self) {
        match self.degree {
            1 => self.taylor_k::<2>(),
            2 => self.taylor_k::<3>(),
            3 => self.taylor_k::<4>(),
            4 => self.taylor_k::<5>(),
            5 => self.taylor_k::<6>(),
            6 => self.taylor_k::<7>(),
            7 => self.taylor_k::<8>(),
            _ => unreachable!("Nurbs::new admits degrees 1..=MAX_DEGREE only"),
        }
    }

    fn taylor_k<const K: usize>(&mut self) {
        let p = K - 1;
        let n = self.points.len();
        let spans = n - p;
        let mut points = vec![Point::<D>::zeros(); spans * K];
        let mut weights = vec![0.0; spans * K];
        let mut frame = vec![(0.0, 0.0); spans];
        for span in p..n {
            let (a, b) = (self.knots[span], self.knots[span + 1]);
            if b <= a {
                continue;
            }
            let (m, half) = (0.5 * (a + b), 0.5 * (b - a));
            let ders = self.basis_derivs::<K, K>(span, m);
            let base = span - p;
            frame[base] = (m, 1.0 / half);
            // A^(j)(m) (h/2)^j / j!
            let mut scale = 1.0;
            for (j, row) in ders.iter().enumerate() {
                if j > 0 {
                    scale *= half / j as f64;
                }
                let mut pw = Point::<D>::zeros();
                let mut w = 0.0;
                for (i, &nij) in row.iter().enumerate() {
                    pw += self.weighted[base + i] * nij;
                    w += self.weights[base + i] * nij;
                }
                points[base * K + j] = pw * scale;
                weights[base * K + j] = w * scale;
            }
        }
        self.taylor_points = points;
        self.taylor_weights = weights;
        self.span_frame = frame;
    }

    /// [C, C', ...] at `u` from the span's Taylor coefficients: Horner's rule
    /// for the homogeneous curve and its first N - 1 derivatives, then the
    /// quotient rule of A4.2.
    #[inline(always)]
    fn derivs_taylor_k<const K: usize, const N: usize>(
        &self,
        span: usize,
        u: f64,
    ) -> [Point<D>; N] {
        let p = K - 1;
        let base = span - p;
        let (m, inv_half) = self.span_frame[base];
        let t = (u - m) * inv_half;
        let cp = &self.taylor_points[base * K..base * K + K];
        let cw = &self.taylor_weights[base * K..base * K + K];
        // d[k] = P^(k)(t) / k! (Horner with derivatives).
        let mut dp = [Point::<D>::zeros(); N];
        let mut dw = [0.0; N];
        dp[0] = cp[p];
        dw[0] = cw[p];
        for j in (0..p).rev() {
            for k in (1..N).rev() {
                dp[k] = dp[k] * t + dp[k - 1];
                dw[k] = dw[k] * t + dw[k - 1];
            }
            dp[0] = dp[0] * t + cp[j];
            dw[0] = dw[0] * t + cw[j];
        }
        // d^k/du^k = k! (2/h)^k d[k].
        let mut factor = 1.0;
        for k in 1..N {
            factor *= k as f64 * inv_half;
            dp[k] *= factor;
            dw[k] *= factor;
        }
        let inv = 1.0 / dw[0];
        let mut ck = [Point::<D>::zeros(); N];
        for k in 0..N {
            let mut v = dp[k];
            for i in 1..=k {
                v -= ck[k - i] * (BINOMIAL[k][i] * dw[i]);
            }
            ck[k] = v * inv;
        }
        ck
    }

    /// `[C, C', ...]` at `u` by A2.3 and A4.2 directly (what the Taylor
    /// coefficients are built from): the reference the fast path is tested
    /// against. `N` in 1..=4.
    pub fn derivs_by_basis<const N: usize>(&self, u: f64, cursor: &mut Cursor) -> [Point<D>; N] {
        let () = DerivCount::<N>::OK;
        let span = self.find_span(u, cursor);
        match self.degree {
            1 => self.derivs_in_span_k::<2, N>(span, u),
            2 => self.derivs_in_span_k::<3, N>(span, u),
            3 => self.derivs_in_span_k::<4, N>(span, u),
            4 => self.derivs_in_span_k::<5, N>(span, u),
            5 => self.derivs_in_span_k::<6, N>(span, u),
            6 => self.derivs_in_span_k::<7, N>(span, u),
            7 => self.derivs_in_span_k::<8, N>(span, u),
            _ => unreachable!("Nurbs::new admits degrees 1..=MAX_DEGREE only"),
        }
    }

    /// Rational derivatives in a known span (Piegl & Tiller A4.2).
    #[inline(always)]
    fn derivs_in_span_k<const K: usize, const N: usize>(
        &self,
        span: usize,
        u: f64,
    ) -> [Point<D>; N] {
        let ders = self.basis_derivs::<K, N>(span, u);
        let base = span + 1 - K;
        let weighted = &self.weighted[base..base + K];
        let weights = &self.weights[base..base + K];
        let mut aw = [Point::<D>::zeros(); N];
        let mut w = [0.0; N];
        for j in 0..K {
            let pw = &weighted[j];
            let wj = weights[j];
            for k in 0..N {
                aw[k] += pw * ders[k][j];
                w[k] += wj * ders[k][j];
            }
        }
        let inv = 1.0 / w[0];
        let mut ck = [Point::<D>::zeros(); N];
        for k in 0..N {
            let mut v = aw[k];
            for i in 1..=k {
                v -= ck[k - i] * (BINOMIAL[k][i] * w[i]);
            }
            ck[k] = v * inv;
        }
        ck
    }

    /// `[C, C', ...]` at `u` in span `span` (which must hold `u`, or be the
    /// first or last span for `u` outside the domain).
    #[inline]
    fn derivs_in_span<const N: usize>(&self, span: usize, u: f64) -> [Point<D>; N] {
        match self.degree {
            1 => self.derivs_taylor_k::<2, N>(span, u),
            2 => self.derivs_taylor_k::<3, N>(span, u),
            3 => self.derivs_taylor_k::<4, N>(span, u),
            4 => self.derivs_taylor_k::<5, N>(span, u),
            5 => self.derivs_taylor_k::<6, N>(span, u),
            6 => self.derivs_taylor_k::<7, N>(span, u),
            7 => self.derivs_taylor_k::<8, N>(span, u),
            _ => unreachable!("Nurbs::new admits degrees 1..=MAX_DEGREE only"),
        }
    }

    /// `[C, C', ...]` at `u` from the left: in the last non-empty knot span
    /// ending at or after `u` (at an interior knot, the polynomial of the span
    /// before it, where [`Path::derivs`] takes the one after). At a knot of
    /// full multiplicity the two differ in the tangent, elsewhere at most in
    /// the derivatives the knot's continuity does not fix. `N` in 1..=4.
    pub fn derivs_from_left<const N: usize>(&self, u: f64) -> [Point<D>; N] {
        let () = DerivCount::<N>::OK;
        let p = self.degree;
        let n = self.points.len();
        // The first span k (p <= k < n) with knots[k + 1] >= u and a length.
        let below = self.knots[p + 1..=n].partition_point(|&x| x < u);
        let mut span = (p + below).min(n - 1);
        while span > p && self.knots[span + 1] <= self.knots[span] {
            span -= 1;
        }
        self.derivs_in_span::<N>(span, u)
    }

    /// Arc length from `a` to `b`, within the span. A cusp inside (C' = 0:
    /// the curve reverses) is a kink of the speed |C'|, which the adaptive
    /// Gauss rule can misjudge: a kink closer to an interval's end than its
    /// outermost node is invisible to both halves and to the whole, which
    /// then agree on the wrong value (a degree-2 curve reversing in a span
    /// measured 8 nm too long across the next knot, and the sampler's
    /// position jumped by as much: 1.06x the jerk limit). So the integral
    /// is split at the cusp.
    fn length_in_span(&self, span: usize, a: f64, b: f64) -> f64 {
        let speed = |u: f64| self.derivs_in_span::<2>(span, u)[1].norm();
        match self.speed_dip(span, a, b) {
            Some(m) => quad::integrate(speed, a, m) + quad::integrate(speed, m, b),
            None => quad::integrate(speed, a, b),
        }
    }

    /// Where the speed dips towards zero inside (a, b) within a span (a
    /// cusp), if it does. The speed is sampled at 9 evenly spaced points: at a
    /// V-shaped zero (C' linear through 0) the sample nearest it is within
    /// 1/16 of the interval and an end is at least 1/2 away, so the lowest
    /// interior sample is at most 1/8 of the highest, below the threshold of
    /// 1/2; the minimum is then found by golden-section search between its
    /// neighbours.
    fn speed_dip(&self, span: usize, a: f64, b: f64) -> Option<f64> {
        const N: usize = 8;
        if b.partial_cmp(&a) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        let speed = |u: f64| self.derivs_in_span::<2>(span, u)[1].norm();
        let at = |i: usize| {
            if i == N {
                b
            } else {
                a + (b - a) * (i as f64 / N as f64)
            }
        };
        let mut v = [0.0f64; N + 1];
        for (i, x) in v.iter_mut().enumerate() {
            *x = speed(at(i));
        }
        let vmax = v.iter().copied().fold(0.0, f64::max);
        let k = (1..N).min_by(|&i, &j| v[i].total_cmp(&v[j]))?;
        if !(v[k] < 0.5 * vmax && v[k] <= v[k - 1] && v[k] <= v[k + 1]) {
            return None;
        }
        // Golden-section search for the minimum on [at(k-1), at(k+1)].
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut lo, mut hi) = (at(k - 1), at(k + 1));
        let mut x1 = hi - g * (hi - lo);
        let mut x2 = lo + g * (hi - lo);
        let (mut f1, mut f2) = (speed(x1), speed(x2));
        for _ in 0..80 {
            if hi - lo <= 4.0 * f64::EPSILON * hi.abs().max(lo.abs()) {
                break;
            }
            if f1 <= f2 {
                hi = x2;
                x2 = x1;
                f2 = f1;
                x1 = hi - g * (hi - lo);
                f1 = speed(x1);
            } else {
                lo = x1;
                x1 = x2;
                f1 = f2;
                x2 = lo + g * (hi - lo);
                f2 = speed(x2);
            }
        }
        let m = 0.5 * (lo + hi);
        (m > a && m < b).then_some(m)
    }

    /// Arc length at the start of every span, cumulative (see `span_length`).
    fn span_lengths(&self) -> Vec<f64> {
        let p = self.degree;
        let n = self.points.len();
        let mut out = Vec::with_capacity(n - p + 1);
        let mut total = 0.0;
        out.push(0.0);
        for k in p..n {
            let (a, b) = (self.knots[k], self.knots[k + 1]);
            if b > a {
                total += self.length_in_span(k, a, b);
            }
            out.push(total);
        }
        out
    }

    /// Arc length from the domain start to `u` (extrapolating outside it).
    fn length_to(&self, u: f64, cursor: &mut Cursor) -> f64 {
        let span = self.find_span(u, cursor);
        let p = self.degree;
        self.span_length[span - p] + self.length_in_span(span, self.knots[span], u)
    }

    /// The control points' box: holds the curve (convex hull property), but may
    /// be much larger than it where weights are large.
    pub fn control_box(&self) -> Aabb<D> {
        let mut b = Aabb::point(self.points[0]);
        for p in &self.points[1..] {
            b.include(p);
        }
        b
    }

    /// The smallest box holding the curve: end points, knots, and every
    /// extremum of each coordinate, found where the coordinate's derivative
    /// changes sign ([`BOX_SAMPLES_PER_DEGREE`] x degree sub-intervals per
    /// span, then bisection to the last bit). An extremum pair closer together
    /// than a sub-interval can be missed; the result is then still within the
    /// [`control_box`](Self::control_box).
    pub fn bounding_box(&self) -> Aabb<D> {
        let p = self.degree;
        let n = self.points.len();
        let mut b = Aabb::point(self.points[0]);
        b.include(&self.points[n - 1]);
        let m = BOX_SAMPLES_PER_DEGREE * p;
        for span in p..n {
            let (a, z) = (self.knots[span], self.knots[span + 1]);
            if z <= a {
                continue;
            }
            let mut prev = self.derivs_in_span::<2>(span, a);
            b.include(&prev[0]);
            for s in 1..=m {
                let u = if s == m {
                    z
                } else {
                    a + (z - a) * (s as f64 / m as f64)
                };
                let u_prev = a + (z - a) * ((s - 1) as f64 / m as f64);
                let cur = self.derivs_in_span::<2>(span, u);
                b.include(&cur[0]);
                for axis in 0..D {
                    let (g0, g1) = (prev[1][axis], cur[1][axis]);
                    if (g0 < 0.0 && g1 > 0.0) || (g0 > 0.0 && g1 < 0.0) {
                        let root = self.bisect_derivative(span, axis, u_prev, u, g0);
                        b.include(&self.derivs_in_span::<1>(span, root)[0]);
                    }
                }
                prev = cur;
            }
        }
        b
    }

    /// A zero of C'_axis in [lo, hi] where it changes sign (g_lo = C'_axis(lo)).
    fn bisect_derivative(
        &self,
        span: usize,
        axis: usize,
        mut lo: f64,
        mut hi: f64,
        g_lo: f64,
    ) -> f64 {
        let positive_at_lo = g_lo > 0.0;
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            let g = self.derivs_in_span::<2>(span, mid)[1][axis];
            if g == 0.0 {
                return mid;
            }
            if (g > 0.0) == positive_at_lo {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }
}

impl<const D: usize> Path<D> for Nurbs<D> {
    fn domain(&self) -> (f64, f64) {
        Nurbs::domain(self)
    }

    #[inline]
    fn derivs<const N: usize>(&self, u: f64, cursor: &mut Cursor) -> [Point<D>; N] {
        let () = DerivCount::<N>::OK;
        let span = self.find_span(u, cursor);
        self.derivs_in_span::<N>(span, u)
    }

    fn start(&self) -> Point<D> {
        self.points[0]
    }

    fn end(&self) -> Point<D> {
        self.points[self.points.len() - 1]
    }

    fn arc_length(&self, u0: f64, u1: f64) -> f64 {
        if u1 < u0 {
            return -self.arc_length(u1, u0);
        }
        let mut cursor = Cursor::default();
        let s0 = self.find_span(u0, &mut cursor);
        let s1 = self.find_span(u1, &mut cursor);
        if s0 == s1 {
            // Directly, without the difference of two long lengths.
            return self.length_in_span(s0, u0, u1);
        }
        let mut c = Cursor { span: s1 };
        let mut c0 = Cursor { span: s0 };
        self.length_to(u1, &mut c) - self.length_to(u0, &mut c0)
    }

    fn length(&self) -> f64 {
        self.span_length[self.span_length.len() - 1]
    }

    fn bounding_box(&self) -> Aabb<D> {
        Nurbs::bounding_box(self)
    }
}

#[cfg(test)]
mod bezier_tests {
    use super::*;
    use crate::Path;

    #[test]
    fn bezier_with_its_length_evaluates_as_the_general_constructor() {
        type P3 = Point<3>;
        let pts = vec![
            P3::new(0.0, 0.0, 0.0),
            P3::new(1.0, 0.0, 0.0),
            P3::new(2.0, 0.0, 0.0),
            P3::new(2.5, 0.5, 0.1),
            P3::new(3.0, 1.0, 0.1),
            P3::new(3.0, 2.0, 0.2),
        ];
        let mut knots = vec![0.0; 6];
        knots.extend([1.0; 6]);
        let general = Nurbs::new(5, pts.clone(), vec![1.0; 6], knots).unwrap();
        let fast = Nurbs::bezier_with_length(pts, general.length()).unwrap();
        assert_eq!(fast.length(), general.length());
        let mut c = Cursor::default();
        for u in [0.0, 0.3, 0.77, 1.0] {
            assert_eq!(fast.derivs::<4>(u, &mut c), general.derivs::<4>(u, &mut c));
            assert_eq!(fast.arc_length(0.0, u), general.arc_length(0.0, u));
        }
        assert!(Nurbs::bezier_with_length(vec![P3::zeros(); 3], f64::NAN).is_err());
    }
}
