//! Lines, arcs and the Geometry enum: derivatives, ends, lengths, boxes; and
//! the validated NURBS constructor.

use std::f64::consts::PI;

use kerf_geom::{Arc, Cursor, Geometry, Line, Nurbs, NurbsError, Path, Point};

type P3 = Point<3>;

/// Checks derivatives 1..3 of `path` against central differences of the one
/// below, over the domain.
fn check_derivatives<const D: usize, G: Path<D>>(path: &G) {
    let (lo, hi) = path.domain();
    let h = 1e-5 * (hi - lo);
    for i in 1..20 {
        let u = lo + (hi - lo) * i as f64 / 20.0;
        let d = path.derivs::<4>(u, &mut Cursor::new());
        for k in 1..4 {
            let plus = path.derivs::<4>(u + h, &mut Cursor::new())[k - 1];
            let minus = path.derivs::<4>(u - h, &mut Cursor::new())[k - 1];
            let fd = (plus - minus) / (2.0 * h);
            let scale = d[k].norm().max(d[1].norm());
            assert!(
                (fd - d[k]).norm() < 1e-6 * scale,
                "u={u} k={k}: {fd} vs {}",
                d[k]
            );
        }
    }
}

#[test]
fn line_is_linear_in_all_axes() {
    let line = Line::<4>::new(
        Point::<4>::new(1.0, 2.0, 3.0, 0.0),
        Point::<4>::new(4.0, 6.0, 3.0, 90.0),
    );
    check_derivatives(&line);
    assert_eq!(line.length(), (9.0f64 + 16.0 + 8100.0).sqrt());
    assert_eq!(line.end(), Point::<4>::new(4.0, 6.0, 3.0, 90.0));
    assert_eq!(line.curvature(0.5, &mut Cursor::new()), 0.0);
    assert_eq!(line.arc_length(0.25, 0.75), 0.5 * line.length());
}

#[test]
fn counter_clockwise_quarter_circle() {
    let arc = Arc::new(
        P3::new(10.0, 0.0, 0.0),
        P3::new(0.0, 10.0, 0.0),
        [0, 1],
        [0.0, 0.0],
        false,
        0,
    )
    .unwrap();
    assert!((arc.sweep() - PI / 2.0).abs() < 1e-15);
    assert!((arc.length() - 5.0 * PI).abs() < 1e-13);
    let mid = arc.point(0.5, &mut Cursor::new());
    assert!((mid - P3::new(10.0 / 2f64.sqrt(), 10.0 / 2f64.sqrt(), 0.0)).norm() < 1e-13);
    assert!((arc.curvature(0.3, &mut Cursor::new()) - 0.1).abs() < 1e-14);
    check_derivatives(&arc);
}

#[test]
fn clockwise_arc_goes_the_other_way_round() {
    let arc = Arc::new(
        P3::new(10.0, 0.0, 0.0),
        P3::new(0.0, 10.0, 0.0),
        [0, 1],
        [0.0, 0.0],
        true,
        0,
    )
    .unwrap();
    assert!((arc.sweep() + 1.5 * PI).abs() < 1e-15);
    let mid = arc.point(0.5, &mut Cursor::new());
    assert!((mid - P3::new(-10.0 / 2f64.sqrt(), -10.0 / 2f64.sqrt(), 0.0)).norm() < 1e-13);
    let b = Path::bounding_box(&arc);
    assert!(
        (b.min - P3::new(-10.0, -10.0, 0.0)).norm() < 1e-13
            && (b.max - P3::new(10.0, 10.0, 0.0)).norm() < 1e-13
    );
}

#[test]
fn same_start_and_end_is_a_full_circle_plus_extra_turns() {
    let p = P3::new(5.0, 0.0, 0.0);
    let full = Arc::new(p, p, [0, 1], [0.0, 0.0], false, 0).unwrap();
    assert!((full.sweep() - 2.0 * PI).abs() < 1e-15);
    let three = Arc::new(p, p, [0, 1], [0.0, 0.0], true, 2).unwrap();
    assert!((three.sweep() + 6.0 * PI).abs() < 1e-14);
    assert!((three.length() - 30.0 * PI).abs() < 1e-12);
}

#[test]
fn helix_rises_linearly_in_the_zx_plane() {
    // G18: the arc turns from Z towards X; the helix rises along Y.
    let from = P3::new(0.0, 0.0, 10.0);
    let to = P3::new(10.0, 5.0, 0.0);
    let arc = Arc::new(from, to, [2, 0], [0.0, 0.0], false, 0).unwrap();
    assert!((arc.sweep() - PI / 2.0).abs() < 1e-15);
    let q = arc.point(0.5, &mut Cursor::new());
    assert!((q[1] - 2.5).abs() < 1e-15);
    let expected = ((10.0 * PI / 2.0).powi(2) + 25.0f64).sqrt();
    assert!((arc.length() - expected).abs() < 1e-12);
    assert_eq!(arc.end(), to);
    check_derivatives(&arc);
}

#[test]
fn radius_mismatch_makes_a_spiral_that_ends_where_programmed() {
    let arc = Arc::new(
        P3::new(10.0, 0.0, 0.0),
        P3::new(-10.1, 0.0, 1.0),
        [0, 1],
        [0.0, 0.0],
        false,
        0,
    )
    .unwrap();
    assert_eq!(arc.radii(), (10.0, 10.1));
    let end = arc.point(1.0, &mut Cursor::new());
    assert!((end - arc.end()).norm() < 1e-13);
    check_derivatives(&arc);
    // Length against a composite rule.
    let n = 20000;
    let mut cursor = Cursor::new();
    let fine: f64 = (0..n)
        .map(|i| {
            let a = arc.point(i as f64 / n as f64, &mut cursor);
            let b = arc.point((i + 1) as f64 / n as f64, &mut cursor);
            (b - a).norm()
        })
        .sum();
    assert!(
        (arc.length() - fine).abs() < 1e-6,
        "{} vs {fine}",
        arc.length()
    );
}

#[test]
fn degenerate_arcs_are_refused() {
    let o = P3::zeros();
    let p = P3::new(1.0, 0.0, 0.0);
    assert!(
        Arc::new(o, p, [0, 1], [0.0, 0.0], false, 0).is_none(),
        "start on the centre"
    );
    assert!(
        Arc::new(p, o, [0, 1], [0.0, 0.0], false, 0).is_none(),
        "end on the centre"
    );
    assert!(
        Arc::new(p, p, [0, 0], [0.0, 0.0], false, 0).is_none(),
        "one axis twice"
    );
    assert!(
        Arc::new(p, p, [0, 3], [0.0, 0.0], false, 0).is_none(),
        "axis out of range"
    );
    assert!(
        Arc::new(p, p, [0, 1], [f64::NAN, 0.0], false, 0).is_none(),
        "not finite"
    );
}

#[test]
fn geometry_enum_dispatches_to_each_path() {
    let line: Geometry<3> = Line::new(P3::zeros(), P3::new(3.0, 4.0, 0.0)).into();
    assert_eq!(line.length(), 5.0);
    let arc: Geometry<3> = Arc::new(
        P3::new(1.0, 0.0, 0.0),
        P3::new(-1.0, 0.0, 0.0),
        [0, 1],
        [0.0, 0.0],
        false,
        0,
    )
    .unwrap()
    .into();
    assert!((arc.length() - PI).abs() < 1e-15);
    let nurbs: Geometry<3> = Nurbs::new(
        1,
        vec![P3::zeros(), P3::new(1.0, 1.0, 1.0)],
        vec![1.0, 1.0],
        vec![0.0, 0.0, 1.0, 1.0],
    )
    .unwrap()
    .into();
    assert!((nurbs.length() - 3f64.sqrt()).abs() < 1e-15);
    assert_eq!(nurbs.end(), P3::new(1.0, 1.0, 1.0));
}

/// Builds a curve from a compact description: degree, number of points,
/// weights (None: all 1) and knots.
fn build(
    degree: usize,
    n: usize,
    weights: Option<Vec<f64>>,
    knots: &[f64],
) -> Result<Nurbs<3>, NurbsError> {
    let points = (0..n).map(|i| P3::new(i as f64, 0.0, 0.0)).collect();
    Nurbs::new(
        degree,
        points,
        weights.unwrap_or(vec![1.0; n]),
        knots.to_vec(),
    )
}

type Built = Result<Nurbs<3>, NurbsError>;
type Expect = fn(&NurbsError) -> bool;

#[test]
fn constructor_refuses_each_kind_of_bad_definition() {
    use NurbsError as E;
    let cases: Vec<(Built, Expect)> = vec![
        (build(0, 3, None, &[0., 0., 0., 1.]), |e| {
            matches!(e, E::Degree { degree: 0, .. })
        }),
        (build(8, 9, None, &[0.; 18]), |e| {
            matches!(e, E::Degree { degree: 8, .. })
        }),
        (build(2, 2, None, &[0., 0., 0., 1., 1.]), |e| {
            matches!(
                e,
                E::TooFewPoints {
                    needed: 3,
                    found: 2,
                    ..
                }
            )
        }),
        (build(2, 3, None, &[0., 0., 0., 1., 1.]), |e| {
            matches!(
                e,
                E::KnotCount {
                    expected: 6,
                    found: 5,
                    ..
                }
            )
        }),
        (
            build(2, 3, Some(vec![1., 1.]), &[0., 0., 0., 1., 1., 1.]),
            |e| matches!(e, E::WeightCount { .. }),
        ),
        (build(2, 4, None, &[0., 0., 0., 0.6, 0.5, 1., 1.]), |e| {
            matches!(e, E::KnotsDecreasing { index: 4, .. })
        }),
        (build(2, 4, None, &[0., 0., 0., 1.2, 1., 1., 1.]), |e| {
            matches!(e, E::KnotsDecreasing { index: 4, .. })
        }),
        (build(2, 4, None, &[0., 0., 0.1, 0.5, 1., 1., 1.]), |e| {
            matches!(e, E::NotClampedStart { index: 2, .. })
        }),
        (build(2, 4, None, &[0., 0., 0., 0.5, 0.9, 1., 1.]), |e| {
            matches!(e, E::NotClampedEnd { index: 4, .. })
        }),
        (build(1, 2, None, &[1., 1., 1., 1.]), |e| {
            matches!(e, E::EmptyDomain { .. })
        }),
        (
            build(2, 6, None, &[0., 0., 0., 0.5, 0.5, 0.5, 1., 1., 1.]),
            |e| {
                matches!(
                    e,
                    E::KnotMultiplicity {
                        multiplicity: 3,
                        ..
                    }
                )
            },
        ),
        (
            build(2, 3, Some(vec![1., 0., 1.]), &[0., 0., 0., 1., 1., 1.]),
            |e| matches!(e, E::WeightNotPositive { index: 1, .. }),
        ),
        (
            build(
                2,
                3,
                Some(vec![1., f64::NAN, 1.]),
                &[0., 0., 0., 1., 1., 1.],
            ),
            |e| matches!(e, E::NonFinite { what: "weight", .. }),
        ),
    ];
    for (i, (result, expected)) in cases.into_iter().enumerate() {
        match result {
            Err(e) => assert!(expected(&e), "case {i}: unexpected error {e}"),
            Ok(_) => panic!("case {i}: accepted"),
        }
    }
    // Rank 3 (degree 2) needs n + 3 knots; the shortest valid curve.
    assert!(build(2, 3, None, &[0., 0., 0., 1., 1., 1.]).is_ok());
}
