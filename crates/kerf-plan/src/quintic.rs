//! Quintic stops: the last stretch into a point where the machine must be at
//! rest, landing exactly on it with zero velocity and acceleration at a sample.

/// Tangential motion state: arc length, speed, acceleration, jerk.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Motion {
    pub s_mm: f64,
    pub v_mm_s: f64,
    pub a_mm_s2: f64,
    pub j_mm_s3: f64,
}

/// s(t) = s0 + v0 t + a0 t²/2 + c3 t³ + c4 t⁴ + c5 t⁵ on [0, T], with
/// s(T) = s0 + d, v(T) = 0, a(T) = 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quintic {
    pub s0: f64,
    pub v0: f64,
    pub a0: f64,
    pub c3: f64,
    pub c4: f64,
    pub c5: f64,
    pub duration_s: f64,
    pub distance_mm: f64,
}

impl Quintic {
    /// The quintic from (s0, v0, a0) to rest `d` further on after `t` seconds.
    pub fn stop(start: Motion, d: f64, t: f64) -> Self {
        let (v0, a0) = (start.v_mm_s, start.a_mm_s2);
        // With α = c3 T³, β = c4 T⁴, γ = c5 T⁵ the end conditions are
        //   α + β + γ = P,  3α + 4β + 5γ = Q,  6α + 12β + 20γ = R.
        let p = d - v0 * t - 0.5 * a0 * t * t;
        let q = (-v0 - a0 * t) * t;
        let r = -a0 * t * t;
        let alpha = 10.0 * p - 4.0 * q + 0.5 * r;
        let beta = -15.0 * p + 7.0 * q - r;
        let gamma = 6.0 * p - 3.0 * q + 0.5 * r;
        let t2 = t * t;
        let t3 = t2 * t;
        Self {
            s0: start.s_mm,
            v0,
            a0,
            c3: alpha / t3,
            c4: beta / (t3 * t),
            c5: gamma / (t3 * t2),
            duration_s: t,
            distance_mm: d,
        }
    }

    /// The state at time `t` after the start.
    pub fn at(&self, t: f64) -> Motion {
        let (c3, c4, c5) = (self.c3, self.c4, self.c5);
        Motion {
            s_mm: self.s0 + t * (self.v0 + t * (0.5 * self.a0 + t * (c3 + t * (c4 + t * c5)))),
            v_mm_s: self.v0 + t * (self.a0 + t * (3.0 * c3 + t * (4.0 * c4 + t * 5.0 * c5))),
            a_mm_s2: self.a0 + t * (6.0 * c3 + t * (12.0 * c4 + t * 20.0 * c5)),
            j_mm_s3: 6.0 * c3 + t * (24.0 * c4 + t * 60.0 * c5),
        }
    }

    fn accel(&self, t: f64) -> f64 {
        self.at(t).a_mm_s2
    }

    /// Largest |jerk| on [0, T]: the jerk is a quadratic.
    pub fn max_abs_jerk(&self) -> f64 {
        let t_end = self.duration_s;
        let mut m = self.at(0.0).j_mm_s3.abs().max(self.at(t_end).j_mm_s3.abs());
        if self.c5 != 0.0 {
            let tv = -24.0 * self.c4 / (120.0 * self.c5);
            if tv > 0.0 && tv < t_end {
                m = m.max(self.at(tv).j_mm_s3.abs());
            }
        }
        m
    }

    /// Largest |acceleration| on [0, T]: at the ends or where the jerk is zero.
    pub fn max_abs_accel(&self) -> f64 {
        let t_end = self.duration_s;
        let mut m = self.a0.abs().max(self.accel(t_end).abs());
        for t in quadratic_roots(60.0 * self.c5, 24.0 * self.c4, 6.0 * self.c3) {
            if t > 0.0 && t < t_end {
                m = m.max(self.accel(t).abs());
            }
        }
        m
    }

    /// Smallest and largest speed on [0, T]: at the ends or where the
    /// acceleration (a cubic) is zero.
    pub fn speed_range(&self) -> (f64, f64) {
        let t_end = self.duration_s;
        let v_end = self.at(t_end).v_mm_s;
        let (mut lo, mut hi) = (self.v0.min(v_end), self.v0.max(v_end));
        const N: usize = 32;
        let mut prev_t = 0.0;
        let mut prev_a = self.a0;
        for i in 1..=N {
            let t = t_end * i as f64 / N as f64;
            let a = self.accel(t);
            if (prev_a < 0.0) != (a < 0.0) || a == 0.0 {
                let (mut x0, mut x1) = (prev_t, t);
                for _ in 0..40 {
                    let xm = 0.5 * (x0 + x1);
                    if (self.accel(xm) < 0.0) == (prev_a < 0.0) {
                        x0 = xm;
                    } else {
                        x1 = xm;
                    }
                }
                let v = self.at(0.5 * (x0 + x1)).v_mm_s;
                lo = lo.min(v);
                hi = hi.max(v);
            }
            prev_t = t;
            prev_a = a;
        }
        (lo, hi)
    }
}

/// Real roots of a x² + b x + c.
fn quadratic_roots(a: f64, b: f64, c: f64) -> impl Iterator<Item = f64> {
    let mut roots = [f64::NAN; 2];
    if a.abs() < 1e-300 {
        if b != 0.0 {
            roots[0] = -c / b;
        }
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc >= 0.0 {
            let sq = disc.sqrt();
            let q = -0.5 * (b + b.signum() * sq);
            roots[0] = q / a;
            if q != 0.0 {
                roots[1] = c / q;
            }
        }
    }
    roots.into_iter().filter(|r| r.is_finite())
}

/// The shortest quintic stop, in whole periods, from `start` to rest exactly
/// `d` mm ahead, whose acceleration stays within ±`a_max`, jerk within ±`j_max`,
/// and speed within [0, max(v0, v_cap)]. `None` if there is none within a
/// sensible number of periods (the stop is too close to brake for, or too far
/// to reach without speeding up beyond `v_cap`).
pub fn shortest_stop(
    start: Motion,
    d: f64,
    period_s: f64,
    a_max: f64,
    j_max: f64,
    v_cap: f64,
) -> Option<(Quintic, u32)> {
    if d.is_nan() || d < 0.0 || start.v_mm_s.is_nan() || start.v_mm_s < 0.0 {
        return None;
    }
    if d == 0.0 && start.v_mm_s == 0.0 && start.a_mm_s2 == 0.0 {
        return None;
    }
    let v0 = start.v_mm_s;
    let smooth = |n: u32| {
        let q = Quintic::stop(start, d, n as f64 * period_s);
        q.max_abs_accel() <= a_max && q.max_abs_jerk() <= j_max
    };
    // An upper bound on the useful duration: the time at a quarter of the speed
    // it takes to cover d, or a rest-to-rest move's duration.
    let t_rest = (5.8 * d / a_max).sqrt().max((60.0 * d / j_max).cbrt());
    let t_hi = (4.0 * d / v0.max(1e-9)).min(1e3).max(t_rest) + 8.0 * period_s;
    let n_hi = ((t_hi / period_s).ceil() as u32).clamp(2, 1_000_000);
    if !smooth(n_hi) {
        return None;
    }
    let (mut lo, mut hi) = (1u32, n_hi);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if smooth(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    let top = v0.max(v_cap);
    for n in hi..(hi + 4).min(n_hi + 1) {
        let q = Quintic::stop(start, d, n as f64 * period_s);
        let (v_lo, v_hi) = q.speed_range();
        if v_lo >= -1e-9
            && v_hi <= top + 1e-9
            && q.max_abs_accel() <= a_max
            && q.max_abs_jerk() <= j_max
        {
            return Some((q, n));
        }
    }
    None
}

/// The shortest stop, in whole periods, from `start` to rest anywhere ahead:
/// for each duration T the minimum-jerk profile with a free end position, a
/// quartic, reaching rest after v0 T / 2 + a0 T² / 12 (the end condition
/// s^(5)(T) = 0 of a free end); its acceleration within ±`a_max`, jerk within
/// ±`j_max`, speed within [0, v0 + a0 T / 2] (no faster than the
/// acceleration already under way takes it).
pub fn shortest_free_stop(
    start: Motion,
    period_s: f64,
    a_max: f64,
    j_max: f64,
) -> Option<(Quintic, u32)> {
    let (v0, a0) = (start.v_mm_s, start.a_mm_s2);
    if v0.is_nan() || v0 < 0.0 {
        return None;
    }
    let ok = |n: u32| {
        let t = n as f64 * period_s;
        // No faster than the acceleration already under way takes it.
        let top = v0 + a0.max(0.0) * t * 0.5 + 1e-9;
        let d = v0 * t / 2.0 + a0 * t * t / 12.0;
        if d.is_nan() || d < 0.0 {
            return None;
        }
        let q = Quintic::stop(start, d, t);
        let (lo, hi) = q.speed_range();
        (q.max_abs_accel() <= a_max && q.max_abs_jerk() <= j_max && lo >= -1e-9 && hi <= top)
            .then_some(q)
    };
    // Feasible durations form a range (too short breaks a limit; too long ends
    // behind the start or goes backwards): scan for one, then search down.
    let t_hi =
        4.0 * (v0 / a_max + (a0.abs() + a_max) / j_max) + (v0 / j_max).sqrt() + 8.0 * period_s;
    let n_hi = ((t_hi / period_s).ceil() as u32).clamp(1, 10_000_000);
    let step = (n_hi / 64).max(1) as usize;
    let mut n_ok = (1..=n_hi).step_by(step).find(|&n| ok(n).is_some())?;
    let mut lo = n_ok.saturating_sub(step as u32);
    while n_ok - lo > 1 {
        let mid = lo + (n_ok - lo) / 2;
        if ok(mid).is_some() {
            n_ok = mid;
        } else {
            lo = mid;
        }
    }
    ok(n_ok).map(|q| (q, n_ok))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quintic_stop_meets_its_end_conditions() {
        let start = Motion {
            s_mm: 10.0,
            v_mm_s: 50.0,
            a_mm_s2: -300.0,
            j_mm_s3: 0.0,
        };
        let q = Quintic::stop(start, 4.0, 0.2);
        let e = q.at(0.2);
        assert!((e.s_mm - 14.0).abs() < 1e-12);
        assert!(e.v_mm_s.abs() < 1e-10 && e.a_mm_s2.abs() < 1e-8);
        let b = q.at(0.0);
        assert_eq!((b.s_mm, b.v_mm_s, b.a_mm_s2), (10.0, 50.0, -300.0));
    }

    #[test]
    fn shortest_stop_respects_its_limits_and_is_short() {
        let start = Motion {
            s_mm: 0.0,
            v_mm_s: 100.0,
            a_mm_s2: 0.0,
            j_mm_s3: 0.0,
        };
        let (q, n) = shortest_stop(start, 10.0, 0.001, 1000.0, 1e6, 100.0).unwrap();
        assert!(q.max_abs_accel() <= 1000.0 && q.max_abs_jerk() <= 1e6);
        let (lo, hi) = q.speed_range();
        assert!(lo >= -1e-9 && hi <= 100.0 + 1e-9);
        // One period less breaks a limit.
        let shorter = Quintic::stop(start, 10.0, (n - 1) as f64 * 0.001);
        assert!(shorter.max_abs_accel() > 1000.0 || shorter.speed_range().0 < 0.0);
        // A trapezoid at the same acceleration needs 0.1 s; the quintic is slower
        // but not absurdly so.
        assert!((100..=250).contains(&n), "{n}");
    }

    #[test]
    fn a_free_stop_reaches_rest_within_its_limits() {
        for (v, a) in [
            (100.0, 0.0),
            (50.0, -800.0),
            (1e-14, 0.86),
            (0.6, -102.0),
            (0.0, 0.0),
        ] {
            let start = Motion {
                s_mm: 5.0,
                v_mm_s: v,
                a_mm_s2: a,
                j_mm_s3: 0.0,
            };
            let Some((q, n)) = shortest_free_stop(start, 0.001, 1000.0, 20_000.0) else {
                panic!("no stop from {v} {a}")
            };
            let end = q.at(n as f64 * 0.001);
            assert!(
                end.v_mm_s.abs() < 1e-9 && end.a_mm_s2.abs() < 1e-6,
                "{v} {a}: {end:?}"
            );
            assert!(q.max_abs_accel() <= 1000.0 && q.max_abs_jerk() <= 20_000.0);
            assert!(q.speed_range().0 >= -1e-9);
        }
    }

    #[test]
    fn a_stop_too_close_to_brake_for_has_no_quintic() {
        let start = Motion {
            s_mm: 0.0,
            v_mm_s: 200.0,
            a_mm_s2: 0.0,
            j_mm_s3: 0.0,
        };
        assert!(shortest_stop(start, 1.0, 0.001, 2000.0, 50_000.0, 200.0).is_none());
    }
}
