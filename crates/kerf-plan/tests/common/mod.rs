//! Shared by the planner's tests: finite differences of a sample stream.

use kerf_geom::Point;
use kerf_plan::Limits;

/// Largest per-axis |v|, |a|, |j| by finite differences (first, second and
/// third differences over Ts, Ts², Ts³), as fractions of the limits.
#[allow(clippy::needless_range_loop)] // one index over four samples and the limits
pub fn fd_ratios<const D: usize>(p: &[Point<D>], limits: &Limits<D>) -> [f64; 3] {
    let ts = limits.period_s;
    let mut r = [0.0f64; 3];
    for w in p.windows(4) {
        for i in 0..D {
            let v = (w[1][i] - w[0][i]) / ts;
            let a = (w[2][i] - 2.0 * w[1][i] + w[0][i]) / (ts * ts);
            let j = (w[3][i] - 3.0 * w[2][i] + 3.0 * w[1][i] - w[0][i]) / (ts * ts * ts);
            r[0] = r[0].max(v.abs() / limits.vel_mm_s[i]);
            r[1] = r[1].max(a.abs() / limits.accel_mm_s2[i]);
            r[2] = r[2].max(j.abs() / limits.jerk_mm_s3[i]);
        }
    }
    r
}
