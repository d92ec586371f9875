//! Shared by the geometry tests: the thesis curve and an independent NURBS
//! evaluation straight from the Cox-de Boor definition.
#![allow(dead_code)]

use kerf_geom::{Nurbs, Point};

/// The thesis' section 6.2 curve (degree 2, 7 control points), in 3 axes.
pub fn thesis(weights: [f64; 7]) -> Nurbs<3> {
    kerf_geom::reference::thesis(weights)
}

pub use kerf_geom::reference::THESIS_WEIGHTS;

/// Cox-de Boor: N_{i,p}(u), half-open spans, the last non-empty span closed at
/// the domain end.
fn basis(knots: &[f64], n: usize, i: usize, p: usize, u: f64) -> f64 {
    if p == 0 {
        let (a, b) = (knots[i], knots[i + 1]);
        let end = knots[n];
        let last = i + 1 == n; // knots[n-1] < knots[n] for a clamped curve
        return if (a <= u && u < b) || (last && u >= end && a < b) {
            1.0
        } else {
            0.0
        };
    }
    let mut v = 0.0;
    let d1 = knots[i + p] - knots[i];
    if d1 > 0.0 {
        v += (u - knots[i]) / d1 * basis(knots, n, i, p - 1, u);
    }
    let d2 = knots[i + p + 1] - knots[i + 1];
    if d2 > 0.0 {
        v += (knots[i + p + 1] - u) / d2 * basis(knots, n, i + 1, p - 1, u);
    }
    v
}

/// k-th derivative of N_{i,p}: p (N^(k-1)_{i,p-1}/(u_{i+p}-u_i) - N^(k-1)_{i+1,p-1}/(u_{i+p+1}-u_{i+1})).
fn basis_deriv(knots: &[f64], n: usize, i: usize, p: usize, k: usize, u: f64) -> f64 {
    if k == 0 {
        return basis(knots, n, i, p, u);
    }
    if p == 0 {
        return 0.0;
    }
    let mut v = 0.0;
    let d1 = knots[i + p] - knots[i];
    if d1 > 0.0 {
        v += basis_deriv(knots, n, i, p - 1, k - 1, u) / d1;
    }
    let d2 = knots[i + p + 1] - knots[i + 1];
    if d2 > 0.0 {
        v -= basis_deriv(knots, n, i + 1, p - 1, k - 1, u) / d2;
    }
    p as f64 * v
}

/// [C, C', C'', C'''] at u by the definition and the quotient rule.
pub fn reference<const D: usize>(c: &Nurbs<D>, u: f64) -> [Point<D>; 4] {
    let (p, knots, pts, w) = (c.degree(), c.knots(), c.points(), c.weights());
    let n = pts.len();
    let mut a = [Point::<D>::zeros(); 4];
    let mut wd = [0.0; 4];
    for i in 0..n {
        for k in 0..4 {
            let b = basis_deriv(knots, n, i, p, k, u);
            a[k] += pts[i] * (w[i] * b);
            wd[k] += w[i] * b;
        }
    }
    let c0 = a[0] / wd[0];
    let c1 = (a[1] - c0 * wd[1]) / wd[0];
    let c2 = (a[2] - c1 * (2.0 * wd[1]) - c0 * wd[2]) / wd[0];
    let c3 = (a[3] - c2 * (3.0 * wd[1]) - c1 * (3.0 * wd[2]) - c0 * wd[3]) / wd[0];
    [c0, c1, c2, c3]
}
