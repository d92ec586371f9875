//! Adaptive Gauss-Legendre quadrature, for arc lengths.
//!
//! 16-point Gauss-Legendre (exact for polynomials of degree 31) on an interval
//! and on its two halves; where the two estimates differ by more than the
//! tolerance the halves are refined in turn. The difference measures the error
//! of the coarser estimate, so the returned sum is far more accurate than the
//! tolerance: speed functions of NURBS spans are analytic, and a few levels
//! give results at the double-precision floor.

/// Relative tolerance of [`integrate`] on the difference between levels.
pub const REL_TOL: f64 = 1e-14;

/// Deepest refinement (2^-MAX_DEPTH of the interval).
pub const MAX_DEPTH: u32 = 30;

/// Nodes (positive half) and weights of the 16-point Gauss-Legendre rule on
/// [-1, 1], correctly rounded (computed with 40 digits).
const GL16: [(f64, f64); 8] = [
    (0.09501250983763744, 0.1894506104550685),
    (0.2816035507792589, 0.18260341504492358),
    (0.45801677765722737, 0.16915651939500254),
    (0.6178762444026438, 0.14959598881657674),
    (0.755404408355003, 0.12462897125553388),
    (0.8656312023878318, 0.09515851168249279),
    (0.9445750230732326, 0.062253523938647894),
    (0.9894009349916499, 0.027152459411754096),
];

/// The 16-point Gauss-Legendre estimate of the integral of `f` over [a, b].
pub fn gauss16<F: FnMut(f64) -> f64>(f: &mut F, a: f64, b: f64) -> f64 {
    let mid = 0.5 * (a + b);
    let half = 0.5 * (b - a);
    let mut sum = 0.0;
    for &(x, w) in &GL16 {
        let dx = half * x;
        sum += w * (f(mid - dx) + f(mid + dx));
    }
    sum * half
}

/// The integral of `f` over [a, b] (negative if b < a), adaptive to
/// [`REL_TOL`] of the whole.
///
/// The tolerance halves with every level of refinement but never drops below
/// 1e-15 of the whole integral: below that the two estimates of an interval
/// differ by rounding alone (a peaked integrand, such as the speed of a NURBS
/// with large weights, rounds at its peak's magnitude, not at the interval's),
/// and chasing rounding would recurse to [`MAX_DEPTH`] on every interval. At
/// most [`MAX_EVALUATIONS`] evaluations are spent.
pub fn integrate<F: FnMut(f64) -> f64>(mut f: F, a: f64, b: f64) -> f64 {
    if a == b || !a.is_finite() || !b.is_finite() {
        return if a == b { 0.0 } else { f64::NAN };
    }
    let whole = gauss16(&mut f, a, b);
    let scale = whole.abs().max(f64::MIN_POSITIVE);
    let mut budget = Budget {
        tol_floor: 1e-15 * scale,
        left: MAX_EVALUATIONS,
    };
    refine(&mut f, a, b, whole, REL_TOL * scale, MAX_DEPTH, &mut budget)
}

/// Most evaluations [`integrate`] spends (a few thousand suffice for any span
/// kerf meets; the cap only bounds pathological input).
pub const MAX_EVALUATIONS: u64 = 1 << 20;

struct Budget {
    tol_floor: f64,
    left: u64,
}

fn refine<F: FnMut(f64) -> f64>(
    f: &mut F,
    a: f64,
    b: f64,
    whole: f64,
    tol: f64,
    depth: u32,
    budget: &mut Budget,
) -> f64 {
    let m = 0.5 * (a + b);
    let left = gauss16(f, a, m);
    let right = gauss16(f, m, b);
    budget.left = budget.left.saturating_sub(32);
    let sum = left + right;
    let err = (sum - whole).abs();
    // A NaN stops the refinement instead of recursing to the depth limit.
    if depth == 0
        || budget.left == 0
        || err <= tol.max(budget.tol_floor)
        || err.is_nan()
        || m == a
        || m == b
    {
        return sum;
    }
    refine(f, a, m, left, 0.5 * tol, depth - 1, budget)
        + refine(f, m, b, right, 0.5 * tol, depth - 1, budget)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss16_is_exact_for_degree_31() {
        let f = |x: f64| 32.0 * x.powi(31) + 1.0;
        assert!((integrate(f, 0.0, 1.0) - 2.0).abs() < 1e-15);
        assert!((gauss16(&mut { f }, -1.0, 1.0) - 2.0).abs() < 1e-15);
    }

    #[test]
    fn reversed_interval_is_negative() {
        let v = integrate(|x| x.exp(), 1.0, 0.0);
        assert!((v + (1f64.exp() - 1.0)).abs() < 1e-15, "{v}");
    }

    #[test]
    fn peaked_integrand_reaches_full_precision() {
        // A narrow bump like the speed of a NURBS with large weights.
        let f = |x: f64| 1.0 / (1e-4 + (x - 0.3).powi(2));
        let exact = (0.7f64 / 1e-2).atan() / 1e-2 + (0.3f64 / 1e-2).atan() / 1e-2;
        let v = integrate(f, 0.0, 1.0);
        assert!(((v - exact) / exact).abs() < 1e-13, "{v} vs {exact}");
    }

    #[test]
    fn near_pole_of_a_rational_span_reaches_full_precision() {
        // The parametric speed of a degree-1 rational span with weights 87
        // and 0.023: |C'| ~ 1 / (w0 (1 - t) + w1 t)^2, whose integral is
        // 1 / (w0 w1).
        let (w0, w1) = (87.4523677618287, 0.022995286187624586);
        let f = |t: f64| 1.0 / (w0 * (1.0 - t) + w1 * t).powi(2);
        let exact = 1.0 / (w0 * w1);
        for (a, b) in [(0.0, 1.0), (0.5, 1.0), (0.999, 1.0), (0.0, 0.9999)] {
            let exact = if (a, b) == (0.0, 1.0) {
                exact
            } else {
                let g = |t: f64| 1.0 / ((w0 - w1) * (w0 * (1.0 - t) + w1 * t));
                g(b) - g(a)
            };
            let v = integrate(f, a, b);
            assert!(
                ((v - exact) / exact).abs() < 1e-13,
                "[{a}, {b}]: {v} vs {exact}"
            );
        }
    }

    #[test]
    fn rounding_noise_does_not_recurse_to_the_depth_limit() {
        // An integrand whose halves' estimates only agree to rounding: counts
        // the evaluations; 2^30 of them would never finish.
        let mut calls = 0u64;
        let v = integrate(
            |x: f64| {
                calls += 1;
                1e6 * (1.0 + 1e-3 * (50.0 * x).sin())
            },
            0.0,
            1.0,
        );
        assert!(v.is_finite());
        assert!(calls < 100_000, "{calls} evaluations");
    }

    #[test]
    fn nan_integrand_terminates() {
        assert!(integrate(|_| f64::NAN, 0.0, 1.0).is_nan());
    }
}
