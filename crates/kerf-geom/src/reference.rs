//! The project's reference curves, shared by benches, examples and tests so
//! each is defined once.

use crate::{Nurbs, Point};

/// The thesis' weights (section 6.2): the curve of `programs/thesis-nurbs.nc`.
pub const THESIS_WEIGHTS: [f64; 7] = [1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0];

/// The thesis' section 6.2 curve: degree 2, 7 control points in the XY plane
/// (further axes 0), knots 0 0 0 0.25 0.5 0.5 0.75 1 1 1, with `weights`
/// ([`THESIS_WEIGHTS`], or all 1 for the uniform variant).
pub fn thesis<const D: usize>(weights: [f64; 7]) -> Nurbs<D> {
    let xy = [
        (0.0, 0.0),
        (-150.0, -150.0),
        (-150.0, 150.0),
        (0.0, 0.0),
        (150.0, -150.0),
        (150.0, 150.0),
        (0.0, 0.0),
    ];
    let points = xy
        .iter()
        .map(|&(x, y)| {
            let mut p = Point::<D>::zeros();
            p[0] = x;
            p[1] = y;
            p
        })
        .collect();
    let knots = vec![0.0, 0.0, 0.0, 0.25, 0.5, 0.5, 0.75, 1.0, 1.0, 1.0];
    Nurbs::new(2, points, weights.to_vec(), knots).expect("the thesis curve is valid")
}

/// A degree-3, 3-axis NURBS with 50 control points, non-uniform knots and
/// weights from 0.5 to 2 (a wobbly rising spiral): the benches' second curve.
pub fn spiral50() -> Nurbs<3> {
    let n = 50;
    let points = (0..n)
        .map(|i| {
            let t = i as f64 * 0.25;
            Point::<3>::new(
                100.0 * t.cos() + 10.0 * (3.0 * t).sin(),
                100.0 * t.sin(),
                5.0 * t,
            )
        })
        .collect();
    let weights = (0..n).map(|i| 0.5 + ((i * 37) % 11) as f64 / 7.0).collect();
    let mut knots = vec![0.0; 4];
    let m = n - 3;
    knots.extend((1..m).map(|j| (j as f64 + 0.3 * (j as f64).sin()) / m as f64));
    knots.extend([1.0; 4]);
    Nurbs::new(3, points, weights, knots).expect("spiral50 is valid")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Path;

    #[test]
    fn the_reference_curves_are_what_their_documents_say() {
        let c = thesis::<3>(THESIS_WEIGHTS);
        assert!((c.length() - 1264.18287470).abs() < 1e-6);
        assert_eq!(c.end(), Point::<3>::zeros());
        assert_eq!(spiral50().points().len(), 50);
    }
}
