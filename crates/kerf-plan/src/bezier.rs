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
