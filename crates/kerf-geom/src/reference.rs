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

/// A circle of `radius` about the origin in the XY plane, counter-clockwise
/// from (radius, 0), as the closed polyline of chords about `step_mm` long a
/// CAM system would send (the first point is the start, the last equals it).
/// R20 at 0.05 mm: 2513 chords, the smoother's benchmark circle.
pub fn circle_chords(radius: f64, step_mm: f64) -> Vec<Point<3>> {
    let n = (std::f64::consts::TAU * radius / step_mm).round().max(3.0) as usize;
    (0..=n)
        .map(|i| {
            let a = std::f64::consts::TAU * (i % n) as f64 / n as f64;
            Point::<3>::new(radius * a.cos(), radius * a.sin(), 0.0)
        })
        .collect()
}

/// The sine-surface finishing raster of the smoother's benchmark: 40 x 40 mm,
/// Z = 2 sin(x/5) cos(y/5), rows along X in 0.1 mm steps, 1 mm stepover (also
/// in 0.1 mm steps), back and forth: 41 rows, 16 800 moves, 16 801 points
/// from (0, 0, 0).
pub fn sine_raster() -> Vec<Point<3>> {
    let z = |x: f64, y: f64| 2.0 * (x / 5.0).sin() * (y / 5.0).cos();
    let mut out = vec![Point::<3>::zeros()];
    for row in 0..=40 {
        let y = row as f64;
        let x_at = |i: usize| {
            if row % 2 == 0 {
                i as f64 * 0.1
            } else {
                40.0 - i as f64 * 0.1
            }
        };
        if row > 0 {
            let x = x_at(0);
            for k in 1..=10 {
                let yy = (row - 1) as f64 + k as f64 * 0.1;
                out.push(Point::<3>::new(x, yy, z(x, yy)));
            }
        }
        for i in 1..=400 {
            let x = x_at(i);
            out.push(Point::<3>::new(x, y, z(x, y)));
        }
    }
    out
}

/// A part program of G1 moves through `points` (from the first, reached by a
/// rapid) at `feed_mm_min`, coordinates printed with `decimals` digits as a
/// CAM post-processor would, in G64 (the smoother's default tolerance).
pub fn g1_program(points: &[Point<3>], feed_mm_min: f64, decimals: usize) -> String {
    let mut text = String::from("G21 G90 G17 G94 G64\n");
    if let Some(p) = points.first() {
        text += &format!(
            "G0 X{:.*} Y{:.*} Z{:.*}\nG1 F{feed_mm_min}\n",
            decimals, p[0], decimals, p[1], decimals, p[2]
        );
    }
    for p in points.iter().skip(1) {
        text += &format!(
            "X{:.*} Y{:.*} Z{:.*}\n",
            decimals, p[0], decimals, p[1], decimals, p[2]
        );
    }
    text += "M2\n";
    text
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
        assert_eq!(circle_chords(20.0, 0.05).len(), 2514);
        let r = sine_raster();
        assert_eq!(r.len(), 16_801);
        assert!(
            (r[16_800] - Point::<3>::new(40.0, 40.0, 2.0 * 8f64.sin() * 8f64.cos())).norm() < 1e-12
        );
        let text = g1_program(&r[..3], 3000.0, 4);
        assert!(text.contains("X0.1000 Y0.0000 Z0.0400"), "{text}");
    }
}
