//! The speed limit at a point of the path from the hard limits alone: every
//! axis' velocity, the chord tolerance at the sample period, the centripetal
//! acceleration and the change of curvature (jerk), each within its share.

use kerf_geom::Point;

use crate::limits::Limits;
use crate::window::Limit;

/// Highest speed at a point with unit tangent `t`, curvature vector `k` and its
/// arc-length derivative `kp`, and which limit sets it.
pub fn speed_limit<const D: usize>(
    t: &Point<D>,
    k: &Point<D>,
    kp: &Point<D>,
    limits: &Limits<D>,
) -> (f64, Limit) {
    let sh = limits.shares;
    let mut v = f64::INFINITY;
    let mut limit = Limit::Commanded;
    let take = |cand: f64, l: Limit, v: &mut f64, limit: &mut Limit| {
        if cand < *v {
            *v = cand;
            *limit = l;
        }
    };
    for i in 0..D {
        if t[i].abs() > 0.0 {
            take(
                sh.velocity * limits.vel_mm_s[i] / t[i].abs(),
                Limit::Velocity,
                &mut v,
                &mut limit,
            );
        }
        if k[i].abs() > 0.0 {
            take(
                (sh.centripetal * sh.accel_envelope * limits.accel_mm_s2[i] / k[i].abs()).sqrt(),
                Limit::Acceleration,
                &mut v,
                &mut limit,
            );
        }
        // Only take the cube root where it can win.
        let x = sh.jerk_curvature * limits.jerk_mm_s3[i] / kp[i].abs();
        if kp[i].abs() > 0.0 && (!v.is_finite() || x < v * v * v) {
            take(x.cbrt(), Limit::Jerk, &mut v, &mut limit);
        }
    }
    let kappa = k.norm();
    if kappa > 0.0 {
        take(
            chord_speed(1.0 / kappa, limits.chord_tolerance_mm, limits.period_s),
            Limit::Chord,
            &mut v,
            &mut limit,
        );
    }
    (v, limit)
}

/// Highest speed on a stretch whose largest curvature is `kappa` and largest
/// |dK/ds| is `rate`, in any direction (the axis with the smallest limit taking
/// it all): the centripetal, change-of-curvature and chord limits.
pub fn peak_speed_limit<const D: usize>(kappa: f64, rate: f64, limits: &Limits<D>) -> (f64, Limit) {
    let sh = limits.shares;
    let mut v = f64::INFINITY;
    let mut limit = Limit::Commanded;
    if kappa > 0.0 {
        let a = (sh.centripetal * sh.accel_envelope * limits.min_accel() / kappa).sqrt();
        if a < v {
            (v, limit) = (a, Limit::Acceleration);
        }
        let c = chord_speed(1.0 / kappa, limits.chord_tolerance_mm, limits.period_s);
        if c < v {
            (v, limit) = (c, Limit::Chord);
        }
    }
    if rate > 0.0 {
        let j = (sh.jerk_curvature * limits.min_jerk() / rate).cbrt();
        if j < v {
            (v, limit) = (j, Limit::Jerk);
        }
    }
    (v, limit)
}

/// Highest speed at which one period's chord on a circle of radius `rho`
/// stays within `tol` of the arc: v <= (2/Ts) sqrt(2 rho tol - tol²); and
/// never below 2 tol / Ts, whatever the curvature: every point of a path of
/// length L lies within L / 2 of one of its ends, so a period of at most
/// 2 tol of travel is within the tolerance on any curve (the bound takes over
/// where rho < tol: at a corner finer than the tolerance, or where the
/// curvature grows without bound, near a point where a curve's parametric
/// speed vanishes).
pub fn chord_speed(rho: f64, tol: f64, period_s: f64) -> f64 {
    if tol >= rho {
        2.0 * tol / period_s
    } else {
        2.0 / period_s * (2.0 * rho * tol - tol * tol).sqrt()
    }
}

/// Highest speed through a step in curvature (from `k_before` to `k_after`)
/// such that the step in each axis' centripetal acceleration, executed within
/// one period, fits that axis' jerk share: v² |ΔK_i| <= share J_i Ts / 0.75. (A
/// step of Δa between samples shows in the third difference of positions as at
/// most 0.75 Δa / Ts: the second-degree B-spline weight of a step.)
pub fn curvature_jump_speed<const D: usize>(
    k_before: &Point<D>,
    k_after: &Point<D>,
    limits: &Limits<D>,
) -> f64 {
    let mut v = f64::INFINITY;
    for i in 0..D {
        let dk = (k_after[i] - k_before[i]).abs();
        if dk > 0.0 {
            let budget =
                limits.shares.curvature_jump * limits.jerk_mm_s3[i] * limits.period_s / 0.75;
            v = v.min((budget / dk).sqrt());
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chord_speed_matches_the_reference_figures() {
        // reference-results.md: a 1 um tolerance caps the feed at the tightest
        // point (radius 5.64479 mm) to 106.25 mm/s at 2 ms and 212.50 at 1 ms.
        assert!((chord_speed(5.64479, 0.001, 0.002) - 106.25).abs() < 0.01);
        assert!((chord_speed(5.64479, 0.001, 0.001) - 212.50).abs() < 0.01);
    }
}
