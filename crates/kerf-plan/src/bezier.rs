//! Quintic Bézier corner blends, evaluated directly from their control points:
//! the planner builds one for every corner of a CAM program and needs their
//! nodes fast. (The sampler evaluates the same curve as a `kerf_geom::Nurbs`.)

use kerf_geom::{Geometric, Point};

/// Position and the first three derivatives of the quintic with control points
/// `p` at `t` in [0, 1]: B = Σ b5_k P_k, B' = 5 Σ b4_k Δ¹_k, B'' = 20 Σ b3_k Δ²_k,
/// B''' = 60 Σ b2_k Δ³_k (Bernstein polynomials b, forward differences Δ).
pub fn derivs<const D: usize>(p: &[Point<D>; 6], t: f64) -> [Point<D>; 4] {
    let s = 1.0 - t;
    let d1: [Point<D>; 5] = std::array::from_fn(|k| p[k + 1] - p[k]);
    let d2: [Point<D>; 4] = std::array::from_fn(|k| d1[k + 1] - d1[k]);
    let d3: [Point<D>; 3] = std::array::from_fn(|k| d2[k + 1] - d2[k]);
    let (t2, s2) = (t * t, s * s);
    let b2 = [s2, 2.0 * s * t, t2];
    let b3 = [s2 * s, 3.0 * s2 * t, 3.0 * s * t2, t2 * t];
    let b4 = [
        s2 * s2,
        4.0 * s2 * s * t,
        6.0 * s2 * t2,
        4.0 * s * t2 * t,
        t2 * t2,
    ];
    let b5 = [
        s2 * s2 * s,
        5.0 * s2 * s2 * t,
        10.0 * s2 * s * t2,
        10.0 * s2 * t2 * t,
        5.0 * s * t2 * t2,
        t2 * t2 * t,
    ];
    let mut out = [Point::<D>::zeros(); 4];
    for k in 0..6 {
        out[0] += p[k] * b5[k];
    }
    for k in 0..5 {
        out[1] += d1[k] * (5.0 * b4[k]);
    }
    for k in 0..4 {
        out[2] += d2[k] * (20.0 * b3[k]);
    }
    for k in 0..3 {
        out[3] += d3[k] * (60.0 * b2[k]);
    }
    out
}

/// Nodes per blend.
pub const NODES: usize = 9;

/// Parameters of a blend's nodes, every 1/8: the curvature of the symmetric
/// blend of two lines peaks at t = 1/2, the magnitude of its derivative near
/// t = 0.37 and 0.63 (see [`peaks`]); the tangent turns an eighth of the corner
/// or less between neighbours.
const NODE_T: [f64; NODES] = [0.0, 0.125, 0.25, 0.375, 0.5, 0.625, 0.75, 0.875, 1.0];

/// 8-point Gauss-Legendre on [-1, 1] (positive half).
const GL8: [(f64, f64); 4] = [
    (0.183_434_642_495_649_8, 0.362_683_783_378_362),
    (0.525_532_409_916_329, 0.313_706_645_877_887_3),
    (0.796_666_477_413_626_7, 0.222_381_034_453_374_5),
    (0.960_289_856_497_536_3, 0.101_228_536_290_376_3),
];

fn b4(t: f64) -> [f64; 5] {
    let s = 1.0 - t;
    let (t2, s2) = (t * t, s * s);
    [
        s2 * s2,
        4.0 * s2 * s * t,
        6.0 * s2 * t2,
        4.0 * s * t2 * t,
        t2 * t2,
    ]
}

/// Degree-4 Bernstein polynomials at the 8 Gauss-Legendre points of every
/// interval between nodes, computed once.
fn table() -> &'static [[f64; 5]] {
    static T: std::sync::OnceLock<Vec<[f64; 5]>> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let mut out = Vec::new();
        for w in NODE_T.windows(2) {
            let (mid, half) = (0.5 * (w[0] + w[1]), 0.5 * (w[1] - w[0]));
            for &(x, _) in &GL8 {
                out.push(b4(mid - half * x));
                out.push(b4(mid + half * x));
            }
        }
        out
    })
}

/// Arc length of the interval between nodes `i - 1` and `i` (8-point
/// Gauss-Legendre: the speed of a quintic is smooth and this agrees with
/// adaptive quadrature to about 1e-15).
fn interval_length<const D: usize>(d1: &[Point<D>; 5], i: usize) -> f64 {
    let table = table();
    let half = 0.5 * (NODE_T[i] - NODE_T[i - 1]);
    let mut sum = 0.0;
    for (q, &(_, w)) in GL8.iter().enumerate() {
        let row = 8 * (i - 1) + 2 * q;
        sum += w * (speed(d1, &table[row]) + speed(d1, &table[row + 1]));
    }
    sum * half
}

/// The blend's nodes: the differential geometry at each node parameter and the
/// arc length from t = 0 to it, the last being the blend's length.
pub fn nodes<const D: usize>(p: &[Point<D>; 6]) -> ([Geometric<D>; NODES], [f64; NODES]) {
    let d1: [Point<D>; 5] = std::array::from_fn(|k| (p[k + 1] - p[k]) * 5.0);
    let geo = std::array::from_fn(|i| Geometric::from_derivatives(&derivs(p, NODE_T[i])));
    let mut s = [0.0; NODES];
    for i in 1..NODES {
        s[i] = s[i - 1] + interval_length(&d1, i);
    }
    (geo, s)
}

/// The blend's nodes with, besides those of [`nodes`], one at every
/// parameter where a component of the unit tangent has an extremum (see
/// [`tangent_extrema`]): between two neighbouring nodes every |T_i| then lies
/// within its values at the two nodes. Parameters, geometry and arc lengths
/// from t = 0, in order; the last arc length is the blend's length.
pub fn nodes_with_extrema<const D: usize>(
    p: &[Point<D>; 6],
) -> (Vec<f64>, Vec<Geometric<D>>, Vec<f64>) {
    let (geo, s) = nodes(p);
    let extra = tangent_extrema(p);
    let n = NODES + extra.len();
    let (mut ts, mut gs, mut ss) = (
        Vec::with_capacity(n),
        Vec::with_capacity(n),
        Vec::with_capacity(n),
    );
    let speed = |t: f64| derivs(p, t)[1].norm();
    let mut e = extra.iter().copied().peekable();
    for i in 0..NODES {
        if i > 0 {
            while let Some(t) = e.next_if(|&t| t < NODE_T[i]) {
                if t <= NODE_T[i - 1] {
                    continue;
                }
                ts.push(t);
                gs.push(Geometric::from_derivatives(&derivs(p, t)));
                let part = kerf_geom::quad::gauss16(&mut |x| speed(x), NODE_T[i - 1], t);
                ss.push((s[i - 1] + part).min(s[i]));
            }
        }
        ts.push(NODE_T[i]);
        gs.push(geo[i]);
        ss.push(s[i]);
    }
    (ts, gs, ss)
}

/// The parameters in (0, 1), ascending, where a component T_i of the unit
/// tangent B' / |B'| is stationary: the roots of
/// dT_i/dt |B'|³ = B''_i |B'|² - B'_i (B'·B''), a polynomial of degree 11
/// (B' is of degree 4), solved exactly (to rounding) on the power basis by
/// isolating each root between the stationary points of the polynomial, found
/// the same way. The velocity limit of an axis is set by |T_i|, and a peak of
/// it between nodes escapes the nodes' limits.
pub fn tangent_extrema<const D: usize>(p: &[Point<D>; 6]) -> Vec<f64> {
    // B'(t) = 5 Σ b4_k Δ_k in the power basis, per axis.
    let d1: [Point<D>; 5] = std::array::from_fn(|k| (p[k + 1] - p[k]) * 5.0);
    let first: [[f64; 5]; D] = std::array::from_fn(|i| bernstein_to_power(&d1.map(|d| d[i])));
    let second: [Vec<f64>; D] = std::array::from_fn(|i| derivative(&first[i]));
    let mut sq = vec![0.0; 9];
    let mut dot = vec![0.0; 8];
    for i in 0..D {
        add(&mut sq, &mul(&first[i], &first[i]));
        add(&mut dot, &mul(&first[i], &second[i]));
    }
    let mut out = Vec::new();
    for i in 0..D {
        let mut n = mul(&second[i], &sq);
        let b = mul(&first[i], &dot);
        for (x, y) in n.iter_mut().zip(&b) {
            *x -= y;
        }
        // T_i constant (an axis the blend does not move, a straight blend):
        // nothing to find.
        if n.iter().all(|&c| c == 0.0) {
            continue;
        }
        out.extend(roots_in_unit(&n));
    }
    out.retain(|t| *t > 0.0 && *t < 1.0);
    out.sort_by(f64::total_cmp);
    out.dedup();
    out
}

/// Power-basis coefficients (ascending) of Σ c_k b4_k(t).
fn bernstein_to_power(c: &[f64; 5]) -> [f64; 5] {
    // b_{k,4}(t) = Σ_{j>=k} (-1)^(j-k) C(4,j) C(j,k) t^j.
    const BINOM: [[f64; 5]; 5] = [
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [1.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 2.0, 1.0, 0.0, 0.0],
        [1.0, 3.0, 3.0, 1.0, 0.0],
        [1.0, 4.0, 6.0, 4.0, 1.0],
    ];
    let mut out = [0.0; 5];
    for (k, &ck) in c.iter().enumerate() {
        for j in k..5 {
            let sign = if (j - k) % 2 == 0 { 1.0 } else { -1.0 };
            out[j] += sign * BINOM[4][j] * BINOM[j][k] * ck;
        }
    }
    out
}

fn derivative(c: &[f64]) -> Vec<f64> {
    c.iter()
        .enumerate()
        .skip(1)
        .map(|(j, &x)| j as f64 * x)
        .collect()
}

fn mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

fn add(a: &mut [f64], b: &[f64]) {
    for (x, y) in a.iter_mut().zip(b) {
        *x += y;
    }
}

fn horner(c: &[f64], t: f64) -> f64 {
    c.iter().rev().fold(0.0, |acc, &x| acc * t + x)
}

/// The roots of the polynomial `c` (power basis, ascending) in [0, 1] where
/// it changes sign: between neighbouring stationary points (the roots of its
/// derivative, found recursively) it is monotonic and has at most one, found
/// by bisection to rounding. (A root of even multiplicity, where the sign
/// does not change, is not an extremum of what `c` is the derivative of.)
fn roots_in_unit(c: &[f64]) -> Vec<f64> {
    let mut c = c.to_vec();
    while c.len() > 1 && c.last() == Some(&0.0) {
        c.pop();
    }
    if c.len() < 2 {
        return Vec::new();
    }
    let mut edges = vec![0.0];
    edges.extend(roots_in_unit(&derivative(&c)));
    edges.push(1.0);
    let mut out = Vec::new();
    for w in edges.windows(2) {
        let (mut lo, mut hi) = (w[0], w[1]);
        let (flo, fhi) = (horner(&c, lo), horner(&c, hi));
        if flo == 0.0 {
            out.push(lo);
            continue;
        }
        if fhi == 0.0 || flo.signum() == fhi.signum() {
            continue;
        }
        // Bounded: a double halves the interval at most ~1100 times before
        // the midpoint equals an end.
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if mid <= lo || mid >= hi {
                break;
            }
            let fm = horner(&c, mid);
            if fm == 0.0 {
                (lo, hi) = (mid, mid);
                break;
            }
            if fm.signum() == flo.signum() {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        out.push(0.5 * (lo + hi));
    }
    if horner(&c, 1.0) == 0.0 {
        out.push(1.0);
    }
    out.dedup();
    out
}

/// The blend's length, measured as [`nodes`] measures it.
pub fn length<const D: usize>(p: &[Point<D>; 6]) -> f64 {
    let d1: [Point<D>; 5] = std::array::from_fn(|k| (p[k + 1] - p[k]) * 5.0);
    (1..NODES).map(|i| interval_length(&d1, i)).sum()
}

/// The largest curvature and the largest magnitude of the curvature's
/// arc-length derivative along the blend, from 65 evaluations (the speed
/// limit of a blend uses these, so a peak between its nodes is never missed).
pub fn peaks<const D: usize>(p: &[Point<D>; 6]) -> (f64, f64) {
    let mut kappa = 0.0f64;
    let mut rate = 0.0f64;
    for i in 0..=64 {
        let g = Geometric::from_derivatives(&derivs(p, i as f64 / 64.0));
        kappa = kappa.max(g.curvature.norm());
        rate = rate.max(g.curvature_rate.norm());
    }
    // Between two of 65 evaluations of these smooth profiles a peak rises by
    // well under 1%.
    (kappa * 1.01, rate * 1.01)
}

/// |B'| from the scaled differences 5 (P_{k+1} - P_k) and degree-4 Bernstein values.
#[inline]
fn speed<const D: usize>(d1: &[Point<D>; 5], b: &[f64; 5]) -> f64 {
    let mut v = Point::<D>::zeros();
    for k in 0..5 {
        v += d1[k] * b[k];
    }
    v.norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use kerf_geom::{Cursor, Nurbs, Path};

    type P3 = Point<3>;

    fn sample() -> [P3; 6] {
        [
            P3::new(0.0, 0.0, 0.0),
            P3::new(1.0, 0.0, 0.0),
            P3::new(2.0, 0.0, 0.0),
            P3::new(2.0, 0.0, 0.0),
            P3::new(2.5, 0.8, 0.0),
            P3::new(3.0, 1.6, 0.1),
        ]
    }

    /// A 3-D blend whose tangent components turn through extrema between the
    /// fixed nodes (a line into a ZX circle, as the fuzz target found).
    fn twisted() -> [P3; 6] {
        [
            P3::new(0.0, 0.0, 0.0),
            P3::new(0.1, -0.1, 0.1),
            P3::new(0.2, -0.2, 0.2),
            P3::new(0.35, -0.2, 0.45),
            P3::new(0.35, -0.2, 0.6),
            P3::new(0.3, -0.2, 0.75),
        ]
    }

    #[test]
    fn tangent_extrema_are_where_a_dense_scan_finds_them() {
        for p in [sample(), twisted()] {
            let ext = tangent_extrema(&p);
            let tangent = |t: f64| Geometric::from_derivatives(&derivs(&p, t)).tangent;
            // Every sign change of dT_i (a local extremum on a fine grid) has a
            // root of the polynomial next to it.
            let n = 4000;
            for i in 0..3 {
                for k in 1..n {
                    let (a, b, c) = (
                        tangent((k - 1) as f64 / n as f64)[i],
                        tangent(k as f64 / n as f64)[i],
                        tangent((k + 1) as f64 / n as f64)[i],
                    );
                    if (b - a) * (c - b) < 0.0 && (b - a).abs() > 1e-12 && (c - b).abs() > 1e-12 {
                        let t = k as f64 / n as f64;
                        assert!(
                            ext.iter().any(|&e| (e - t).abs() <= 1.0 / n as f64),
                            "axis {i}: an extremum near {t} missed ({ext:?})"
                        );
                    }
                }
            }
            // And between neighbouring nodes every |T_i| is within its values
            // at the two ends.
            let (ts, geo, s) = nodes_with_extrema(&p);
            assert!(ts.windows(2).all(|w| w[0] < w[1]), "{ts:?}");
            assert!(s.windows(2).all(|w| w[0] <= w[1]), "{s:?}");
            assert!((s[s.len() - 1] - length(&p)).abs() <= 1e-15);
            for k in 1..ts.len() {
                for q in 1..64 {
                    let t = ts[k - 1] + (ts[k] - ts[k - 1]) * q as f64 / 64.0;
                    let here = tangent(t);
                    for i in 0..3 {
                        let bound = geo[k - 1].tangent[i].abs().max(geo[k].tangent[i].abs());
                        assert!(
                            here[i].abs() <= bound + 1e-12,
                            "axis {i} at t {t}: {} over {bound}",
                            here[i].abs()
                        );
                    }
                }
            }
            // The arc lengths of the added nodes agree with the NURBS's.
            let mut knots = vec![0.0; 6];
            knots.extend([1.0; 6]);
            let nurbs = Nurbs::new(5, p.to_vec(), vec![1.0; 6], knots).unwrap();
            for (t, s) in ts.iter().zip(&s) {
                let exact = nurbs.arc_length(0.0, *t);
                assert!(
                    (exact - s).abs() <= 1e-12 * nurbs.length(),
                    "t {t}: {s} vs {exact}"
                );
            }
        }
        assert!(!tangent_extrema(&twisted()).is_empty());
    }

    #[test]
    fn direct_evaluation_matches_the_nurbs_evaluator() {
        let p = sample();
        let mut knots = vec![0.0; 6];
        knots.extend([1.0; 6]);
        let n = Nurbs::new(5, p.to_vec(), vec![1.0; 6], knots).unwrap();
        let mut c = Cursor::default();
        for t in [0.0, 0.1, 0.5, 0.93, 1.0] {
            let a = derivs(&p, t);
            let b = n.derivs::<4>(t, &mut c);
            for k in 0..4 {
                assert!(
                    (a[k] - b[k]).norm() <= 1e-12 * b[k].norm().max(1.0),
                    "t {t} d{k}: {} vs {}",
                    a[k],
                    b[k]
                );
            }
        }
        let l = length(&p);
        assert!(
            (l - n.length()).abs() <= 1e-13 * n.length(),
            "{l} vs {}",
            n.length()
        );
    }
}
