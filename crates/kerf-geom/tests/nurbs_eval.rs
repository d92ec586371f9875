//! NURBS evaluation against the Cox-de Boor definition, on the thesis curve
//! and on random curves; arc length, curvature, bounding box and cursor.

#[path = "../../kerf-interp/tests/support/proptest_ci.rs"]
mod proptest_ci;

mod common;

use common::{THESIS_WEIGHTS, reference, thesis};
use kerf_geom::{Cursor, Nurbs, Path, Point};
use proptest::prelude::*;

/// Largest error of each derivative order of `curve` against the definition,
/// relative to the largest norm of that order over the parameters.
fn check<const D: usize>(curve: &Nurbs<D>, us: &[f64], tol: f64) {
    let mut cursor = Cursor::new();
    let mut err = [0.0f64; 4];
    let mut scale = [0.0f64; 4];
    for &u in us {
        let ours = curve.derivs::<4>(u, &mut cursor);
        let theirs = reference(curve, u);
        for k in 0..4 {
            err[k] = err[k].max((ours[k] - theirs[k]).norm());
            scale[k] = scale[k].max(theirs[k].norm());
        }
    }
    // A derivative that vanishes (the third of a polynomial curve of degree
    // 2) is rounding noise in both evaluations (1e-15 of the derivative below
    // it): measure it against 1% of the next lower derivative's size per unit
    // of parameter when that is larger than its own.
    let width = curve.domain().1 - curve.domain().0;
    for k in 1..4 {
        scale[k] = scale[k].max(1e-2 * scale[k - 1] / width);
    }
    for k in 0..4 {
        if scale[k] > 0.0 {
            assert!(
                err[k] <= tol * scale[k],
                "derivative {k}: error {} relative to {}",
                err[k] / scale[k],
                scale[k]
            );
        } else {
            assert!(
                err[k] == 0.0,
                "derivative {k} should vanish, error {}",
                err[k]
            );
        }
    }
}

fn grid(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect()
}

#[test]
fn thesis_curve_matches_the_definition_to_1e_12() {
    let mut us = grid(0.0, 1.0, 2000);
    us.extend([0.25, 0.5, 0.75, 0.04945, 0.45055, 0.54945, 0.95055]);
    check(&thesis(THESIS_WEIGHTS), &us, 1e-12);
    check(&thesis([1.0; 7]), &us, 1e-12);
}

#[test]
fn thesis_curve_figures_match_the_reference() {
    let c = thesis(THESIS_WEIGHTS);
    let length = c.length();
    assert!((length - 1264.18287470).abs() < 1e-8, "length {length}");
    // |C'| ranges from 273.25 to 42426.4 mm per unit u.
    let mut cursor = Cursor::new();
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    let mut min_radius = (f64::INFINITY, 0.0);
    for u in grid(0.0, 1.0, 200_000) {
        let [_, d1, _] = c.derivs::<3>(u, &mut cursor);
        lo = lo.min(d1.norm());
        hi = hi.max(d1.norm());
        let r = 1.0 / c.curvature(u, &mut cursor);
        if r < min_radius.0 {
            min_radius = (r, u);
        }
    }
    assert!(
        (lo - 273.25).abs() < 0.01 && (hi - 42426.4).abs() < 0.1,
        "|C'| in {lo} .. {hi}"
    );
    // Minimum radius of curvature 5.64479 mm (the grid finds it to ~1e-9 mm).
    assert!((min_radius.0 - 5.64479).abs() < 1e-5, "{min_radius:?}");
    let u_min = min_radius.1;
    let near = [0.04945, 0.45055, 0.54945, 0.95055]
        .iter()
        .any(|v| (v - u_min).abs() < 1e-5);
    assert!(near, "minimum radius at u = {u_min}");
    // With all weights 1 it is a different curve: 924.17857 mm.
    assert!((thesis([1.0; 7]).length() - 924.17857).abs() < 1e-5);
}

/// A very fine composite 16-point Gauss-Legendre rule: 4000 panels per span.
fn fine_length<const D: usize>(c: &Nurbs<D>, u0: f64, u1: f64) -> f64 {
    let mut knots: Vec<f64> = c
        .knots()
        .iter()
        .copied()
        .filter(|&k| k > u0 && k < u1)
        .collect();
    knots.insert(0, u0);
    knots.push(u1);
    knots.dedup();
    let mut cursor = Cursor::new();
    let mut total = 0.0;
    for w in knots.windows(2) {
        let panels = 4000;
        for i in 0..panels {
            let a = w[0] + (w[1] - w[0]) * i as f64 / panels as f64;
            let b = w[0] + (w[1] - w[0]) * (i + 1) as f64 / panels as f64;
            // Nudge inside the panel so the span search picks the right span.
            let mut f = |u: f64| c.derivs::<2>(u, &mut cursor)[1].norm();
            total += kerf_geom::quad::gauss16(&mut f, a, b);
        }
    }
    total
}

#[test]
fn arc_length_is_accurate_to_1e_12_relative() {
    let c = thesis(THESIS_WEIGHTS);
    for (u0, u1) in [
        (0.0, 1.0),
        (0.0, 0.25),
        (0.1, 0.2),
        (0.04, 0.06),
        (0.3, 0.9),
        (0.49, 0.51),
        (0.999, 1.0),
    ] {
        let ours = c.arc_length(u0, u1);
        let fine = fine_length(&c, u0, u1);
        assert!(
            ((ours - fine) / fine).abs() < 1e-12,
            "[{u0}, {u1}]: {ours} vs {fine}"
        );
        assert_eq!(c.arc_length(u1, u0), -ours);
    }
    let total = c.length();
    let parts = c.arc_length(0.0, 0.3) + c.arc_length(0.3, 0.6) + c.arc_length(0.6, 1.0);
    assert!(((parts - total) / total).abs() < 1e-13);
}

#[test]
fn cursor_state_never_changes_a_result() {
    let c = thesis(THESIS_WEIGHTS);
    let us = grid(0.0, 1.0, 997);
    let fresh: Vec<_> = us
        .iter()
        .map(|&u| c.derivs::<3>(u, &mut Cursor::new()))
        .collect();
    let mut walking = Cursor::new();
    let forward: Vec<_> = us.iter().map(|&u| c.derivs::<3>(u, &mut walking)).collect();
    let backward: Vec<_> = us
        .iter()
        .rev()
        .map(|&u| c.derivs::<3>(u, &mut walking))
        .collect();
    assert_eq!(fresh, forward);
    assert_eq!(fresh.iter().rev().cloned().collect::<Vec<_>>(), backward);
    // A cursor used on a bigger curve is only a bad hint.
    let mut foreign = Cursor::new();
    let big = random_like_curve();
    big.derivs::<1>(0.99, &mut foreign);
    assert_eq!(
        c.derivs::<3>(0.3, &mut foreign),
        c.derivs::<3>(0.3, &mut Cursor::new())
    );
}

fn random_like_curve() -> Nurbs<3> {
    let n = 40;
    let points = (0..n)
        .map(|i| Point::<3>::new(i as f64, (i * i % 7) as f64, 0.0))
        .collect();
    let mut knots = vec![0.0; 4];
    knots.extend((1..n - 3).map(|i| i as f64 / (n - 3) as f64));
    knots.extend([1.0; 4]);
    Nurbs::new(3, points, vec![1.0; n], knots).unwrap()
}

#[test]
fn ends_are_the_first_and_last_control_points() {
    let c = thesis(THESIS_WEIGHTS);
    assert_eq!(c.start(), Point::<3>::zeros());
    assert_eq!(c.end(), Point::<3>::zeros());
    let at_end = c.point(1.0, &mut Cursor::new());
    assert!(at_end.norm() < 1e-12, "{at_end}");
}

#[test]
fn bounding_box_is_tight() {
    let c = thesis(THESIS_WEIGHTS);
    let b = c.bounding_box();
    let mut cursor = Cursor::new();
    let (mut lo, mut hi) = (
        Point::<3>::repeat(f64::INFINITY),
        Point::<3>::repeat(f64::NEG_INFINITY),
    );
    for u in grid(0.0, 1.0, 400_000) {
        let p = c.point(u, &mut cursor);
        lo = lo.inf(&p);
        hi = hi.sup(&p);
    }
    for axis in 0..2 {
        // The box holds every sample, and a dense grid comes within 1e-6 mm of it.
        assert!(b.min[axis] <= lo[axis] && b.max[axis] >= hi[axis]);
        assert!(
            lo[axis] - b.min[axis] < 1e-6 && b.max[axis] - hi[axis] < 1e-6,
            "{b:?} vs {lo} {hi}"
        );
    }
    // The curve touches x = +-150 (at the knots 0.25 and 0.75 it lies on the
    // control polygon's vertical edges) but reaches only y = +-125.
    let cb = c.control_box();
    assert_eq!((cb.min[1], cb.max[1]), (-150.0, 150.0));
    assert!(
        (b.max[1] - 125.0).abs() < 1e-12 && (b.min[1] + 125.0).abs() < 1e-12,
        "{b:?}"
    );
}

/// Central differences of a function of u.
fn central<const D: usize>(f: impl Fn(f64) -> Point<D>, u: f64, h: f64) -> Point<D> {
    (f(u + h) - f(u - h)) / (2.0 * h)
}

#[test]
fn geometric_derivatives_match_finite_differences() {
    let c = thesis(THESIS_WEIGHTS);
    for u in [0.03, 0.04945, 0.1, 0.2, 0.3, 0.45, 0.52, 0.6, 0.8, 0.97] {
        let g = c.geometric(u, &mut Cursor::new());
        let h = 1e-6;
        let tangent = |v: f64| c.geometric(v, &mut Cursor::new()).tangent;
        let kappa = |v: f64| c.geometric(v, &mut Cursor::new()).curvature;
        // d/ds = (d/du) / speed.
        let dt_ds = central(tangent, u, h) / g.speed;
        let dk_ds = central(kappa, u, h) / g.speed;
        assert!((g.tangent.norm() - 1.0).abs() < 1e-14);
        assert!(
            (dt_ds - g.curvature).norm() <= 1e-7 * g.curvature.norm().max(1e-3),
            "u={u}: {dt_ds} vs {}",
            g.curvature
        );
        assert!(
            (dk_ds - g.curvature_rate).norm() <= 1e-6 * g.curvature_rate.norm().max(1e-3),
            "u={u}: {dk_ds} vs {}",
            g.curvature_rate
        );
        // The curvature vector is normal to the tangent, and its norm is the curvature.
        assert!(g.curvature.dot(&g.tangent).abs() < 1e-12 * g.curvature.norm());
        let k = c.curvature(u, &mut Cursor::new());
        assert!((g.curvature.norm() - k).abs() < 1e-12 * k);
    }
}

/// A random clamped curve: degree, control points, weights, interior knots.
fn arb_curve() -> impl Strategy<Value = Nurbs<3>> {
    (1usize..=7).prop_flat_map(|p| {
        (p + 1..p + 14).prop_flat_map(move |n| {
            let points = prop::collection::vec(prop::array::uniform3(-100.0f64..100.0), n);
            let weights = prop::collection::vec(0.2f64..5.0, n);
            let gaps = prop::collection::vec(0.05f64..1.0, n - p);
            let mult = prop::collection::vec(1usize..=p, n - p - 1);
            (points, weights, gaps, mult).prop_map(move |(points, weights, gaps, mult)| {
                // Interior knots from cumulative gaps, some repeated (up to p times
                // in all), counted until there are n - p - 1 of them.
                let total: f64 = gaps.iter().sum();
                let mut interior = Vec::new();
                let mut acc = 0.0;
                for (g, m) in gaps.iter().zip(&mult) {
                    acc += g;
                    for _ in 0..*m {
                        interior.push(acc / total * 3.0);
                    }
                }
                interior.truncate(n - p - 1);
                let mut knots = vec![0.0; p + 1];
                knots.extend(&interior);
                knots.extend(vec![3.0; p + 1]);
                let points = points.iter().map(|a| Point::<3>::from(*a)).collect();
                Nurbs::new(p, points, weights, knots).unwrap()
            })
        })
    })
}

proptest! {
    #![proptest_config(crate::proptest_ci::config(96))]

    #[test]
    fn random_curves_match_the_definition_to_1e_12(curve in arb_curve(), offsets in prop::collection::vec(0.0f64..1.0, 40)) {
        let (lo, hi) = curve.domain();
        let mut us: Vec<f64> = offsets.iter().map(|t| lo + (hi - lo) * t).collect();
        us.extend(curve.knots().iter().copied());
        us.sort_by(f64::total_cmp);
        check(&curve, &us, 1e-12);
    }

    /// The evaluation kerf uses (Horner on per-span Taylor coefficients built
    /// with A2.3) against A2.3 + A4.2 evaluated directly.
    #[test]
    fn taylor_evaluation_matches_the_basis_functions(curve in arb_curve(), offsets in prop::collection::vec(0.0f64..1.0, 30)) {
        let (lo, hi) = curve.domain();
        let mut scale = [0.0f64; 4];
        let mut err = [0.0f64; 4];
        let mut c = Cursor::new();
        for t in &offsets {
            let u = lo + (hi - lo) * t;
            let fast = curve.derivs::<4>(u, &mut c);
            let basis = curve.derivs_by_basis::<4>(u, &mut c);
            for k in 0..4 {
                scale[k] = scale[k].max(basis[k].norm());
                err[k] = err[k].max((fast[k] - basis[k]).norm());
            }
        }
        for k in 0..4 {
            let floor = if k > 0 { 1e-2 * scale[k - 1] / (hi - lo) } else { 0.0 };
            prop_assert!(err[k] <= 1e-12 * scale[k].max(floor), "derivative {}: {} vs {}", k, err[k], scale[k]);
        }
    }

    #[test]
    fn random_curve_lengths_add_up(curve in arb_curve(), t in 0.0f64..1.0) {
        let (lo, hi) = curve.domain();
        let m = lo + (hi - lo) * t;
        let total = curve.length();
        let parts = curve.arc_length(lo, m) + curve.arc_length(m, hi);
        prop_assert!(((parts - total) / total).abs() < 1e-12, "{parts} vs {total}");
        let fine = fine_length(&curve, lo, hi);
        prop_assert!(((total - fine) / fine).abs() < 1e-11, "{total} vs {fine}");
    }
}
