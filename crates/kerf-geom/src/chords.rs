//! Chord approximation: the polyline a CAM system would send instead of the
//! curve, each chord as long as its tolerance allows.

use crate::{Cursor, Path, Point};

/// Parameters of a polyline through the path, from start to end, whose every
/// chord stays within `tolerance_mm` of the path between its ends (checked at
/// 16 points per chord; each chord the longest that passes, by bisection on the
/// parameter). The first and last parameters are the domain's ends.
pub fn chord_params<const D: usize, P: Path<D>>(path: &P, tolerance_mm: f64) -> Vec<f64> {
    let (u0, u1) = path.domain();
    let mut cursor = Cursor::default();
    let mut out = vec![u0];
    let mut u = u0;
    let sagitta = |a: f64, b: f64, c: &mut Cursor| {
        let pa = path.point(a, c);
        let pb = path.point(b, c);
        let ab = pb - pa;
        let l2 = ab.norm_squared();
        (1..16)
            .map(|k| {
                let q: Point<D> = path.point(a + (b - a) * k as f64 / 16.0, c) - pa;
                let t = if l2 > 0.0 {
                    (q.dot(&ab) / l2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                (q - ab * t).norm()
            })
            .fold(0.0, f64::max)
    };
    while u < u1 {
        let next = if sagitta(u, u1, &mut cursor) <= tolerance_mm {
            u1
        } else {
            let (mut lo, mut hi) = (u, u1);
            for _ in 0..60 {
                let m = 0.5 * (lo + hi);
                if sagitta(u, m, &mut cursor) <= tolerance_mm {
                    lo = m;
                } else {
                    hi = m;
                }
            }
            if lo > u { lo } else { hi }
        };
        out.push(next);
        u = next;
    }
    out
}
