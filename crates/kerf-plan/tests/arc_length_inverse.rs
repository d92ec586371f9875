//! `Piece::u_at_length`, the inverse of the arc length, against the curve's
//! own arc length: on a curve whose parametric speed varies 2e7-fold inside a
//! span (the fuzz find `jerk_1_45x_y_ci_find`: plain safeguarded Newton left
//! it 9e-4 mm off) and on the thesis curve.

use kerf_geom::{Geometry, Nurbs, Path, Point};
use kerf_plan::piece::Piece;

fn check(piece: &Piece<3>, fractions: &[f64]) {
    for &f in fractions {
        let d = piece.length_mm * f;
        let u = piece.u_at_length(d);
        let back = piece.geometry.arc_length(piece.u0, u);
        // Or as close as doubles of u get (two ulps of u at the curve's
        // parametric speed there), and the arc length's own rounding where
        // that speed peaks (measured 1e-11 mm on the 0.0275 mm curve: f64
        // has 1e-14 of u = 68.6 to place a point moving 5e4 mm per unit u).
        let [_, c1] = piece.geometry.derivs::<2>(u, &mut Default::default());
        let floor = 2.0 * f64::EPSILON * u.abs() * c1.norm() + 1e-9 * piece.length_mm;
        assert!(
            (back - d).abs() <= 1e-12 * piece.length_mm.max(1.0) + floor,
            "u_at_length({d:e}) = {u}: its arc length is {back:e} ({:e} off)",
            back - d
        );
    }
}

fn fractions() -> Vec<f64> {
    let mut out = vec![
        1e-9,
        1e-6,
        1e-3,
        0.01,
        0.1,
        0.25,
        0.5,
        0.75,
        0.9,
        0.999,
        1.0 - 1e-9,
    ];
    // Densely around the corners of the degree-1 curve (arc lengths of its
    // control points, as fractions).
    for i in 0..50 {
        out.push(0.45 + 0.5 * i as f64 / 50.0);
    }
    out
}

#[test]
fn the_inverse_holds_where_the_parametric_speed_varies_2e7_fold() {
    let p = |x: f64, y: f64, z: f64| Point::<3>::new(x, y, z);
    let nurbs = Nurbs::new(
        1,
        vec![
            p(0.0, 0.0, 0.0),
            p(
                -0.008784890468100352,
                -0.008893694241977366,
                0.0042654767623309855,
            ),
            p(
                -0.014121623370179746,
                -0.008893694241977366,
                -0.005933862766170519,
            ),
            p(
                -0.012154488021118586,
                -0.0068341678917087775,
                -0.005933862766170519,
            ),
            p(
                -0.012154488021118586,
                0.00498892965202508,
                -0.014421479194457748,
            ),
        ],
        vec![
            87.4523677618287,
            0.022995286187624586,
            0.010628932817613342,
            50.807535585112745,
            1.0,
        ],
        vec![
            68.62745098039215,
            68.62745098039215,
            68.62749100991445,
            68.62773533082132,
            68.62785012561162,
            68.6281458958367,
            68.6281458958367,
        ],
    )
    .unwrap();
    let piece = Piece::whole(Geometry::Nurbs(nurbs), 1, 10.0);
    check(&piece, &fractions());
    // The point the sampler fell back to in the find: 2.009e-5 mm past the
    // third control point along the span, not 1.9e-4. To 1e-9 mm, not to
    // rounding: with knots near 68.6 and spans 1e-4 wide, a double places u
    // to 1e-10 of the span, and near a weight of 0.01 beside one of 50 the
    // speed changes 5800-fold per unit of the span's parameter, so the speed
    // the arc length integrates and the points agree to about 1e-6 relative.
    let corner = piece.geometry.arc_length(piece.u0, 68.62773533082132);
    let u = piece.u_at_length(corner + 2.009e-5);
    let past = piece.geometry.point(u, &mut Default::default())
        - Point::<3>::new(
            -0.014121623370179746,
            -0.008893694241977366,
            -0.005933862766170519,
        );
    assert!((past.norm() - 2.009e-5).abs() < 1e-9, "{:e}", past.norm());
}

#[test]
fn the_inverse_holds_on_the_thesis_curve() {
    let curve = kerf_geom::reference::thesis::<3>([1.0; 7]);
    let piece = Piece::whole(Geometry::Nurbs(curve), 1, 10.0);
    check(&piece, &fractions());
}
