//! Measures of a sample stream, from the samples alone (what the servo sees):
//! per-axis velocity, acceleration and jerk by finite differences, and the
//! chord error of every period. Used by the planner's tests and figures.

use kerf_geom::Point;

/// Largest |first, second, third difference| of each axis over Ts, Ts², Ts³:
/// `[velocity, acceleration, jerk]` per axis, with the index of the sample
/// where each peaks.
pub fn fd_peaks<const D: usize>(points: &[Point<D>], period_s: f64) -> [([f64; 3], [usize; 3]); D] {
    let ts = period_s;
    let mut out = [([0.0f64; 3], [0usize; 3]); D];
    for (k, w) in points.windows(4).enumerate() {
        for (i, (peak, at)) in out.iter_mut().enumerate() {
            let d1 = (w[1][i] - w[0][i]) / ts;
            let d2 = (w[2][i] - 2.0 * w[1][i] + w[0][i]) / (ts * ts);
            let d3 = (w[3][i] - 3.0 * w[2][i] + 3.0 * w[1][i] - w[0][i]) / (ts * ts * ts);
            for (q, v) in [d1.abs(), d2.abs(), d3.abs()].into_iter().enumerate() {
                if v > peak[q] {
                    peak[q] = v;
                    at[q] = k;
                }
            }
        }
    }
    out
}

/// Largest chord error of the stream: for each chord, the sagitta of the
/// circle through it and the previous sample (the path's local curvature
/// seen by the samples themselves).
pub fn chord_error<const D: usize>(points: &[Point<D>]) -> f64 {
    let mut worst = 0.0f64;
    for w in points.windows(3) {
        let (a, b, c) = (w[1] - w[0], w[2] - w[1], w[2] - w[0]);
        let cross = (a.norm_squared() * b.norm_squared() - a.dot(&b).powi(2))
            .max(0.0)
            .sqrt();
        if cross > 0.0 {
            let r = a.norm() * b.norm() * c.norm() / (2.0 * cross);
            let half = 0.5 * b.norm();
            if r > half {
                worst = worst.max(r - (r * r - half * half).sqrt());
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;

    type P1 = Point<1>;

    #[test]
    fn differences_of_a_cubic_are_its_derivatives() {
        // x = t³: v = 3t², a = 6t, j = 6; the third difference is exact.
        let ts = 0.01;
        let p: Vec<P1> = (0..=100)
            .map(|k| P1::new((k as f64 * ts).powi(3)))
            .collect();
        let [(peak, _)] = fd_peaks(&p, ts);
        assert!((peak[2] - 6.0).abs() < 1e-6, "{peak:?}");
        assert!((peak[1] - 6.0 * 0.98).abs() < 1e-6, "{peak:?}");
    }

    #[test]
    fn chord_error_of_a_sampled_circle_is_its_sagitta() {
        type P2 = Point<2>;
        let r = 10.0;
        let step: f64 = 0.01;
        let p: Vec<P2> = (0..200)
            .map(|k| P2::new(r * (k as f64 * step).cos(), r * (k as f64 * step).sin()))
            .collect();
        let expect = r * (1.0 - (step / 2.0).cos());
        assert!((chord_error(&p) - expect).abs() < 1e-12 * r);
    }
}
