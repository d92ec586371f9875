//! Corner blends: where two moves meet at an angle, the planner replaces the
//! corner by a quintic Bézier curve that leaves the first move tangentially
//! with zero curvature and joins the second the same way, staying within the
//! corner tolerance of the programmed path.
//!
//! With the trimmed end point P_a and unit tangent t_a of the incoming move, the
//! trimmed start P_b and tangent t_b of the outgoing one, and the trim length
//! d (arc length removed from each), the control points are
//! P_a, P_a + d/2 t_a, P_a + d t_a, P_b - d t_b, P_b - d/2 t_b, P_b. The first
//! three are collinear, so the curvature is zero where the blend leaves the
//! first move (and symmetrically at the second): between two lines the path is
//! curvature-continuous. Between two lines the middle control points coincide
//! at the corner, and the largest distance to the corner's two lines is a fixed
//! multiple of d for each turning angle (tabulated once).

use std::sync::OnceLock;

use kerf_geom::{Cursor, Geometry, Nurbs, Path, Point};

use crate::piece::{Piece, PieceKind};

/// How two consecutive pieces join.
#[derive(Debug, Clone, PartialEq)]
pub enum Join<const D: usize> {
    /// Tangent: no corner (the curvature may still step).
    Tangent,
    /// A corner the machine must stop at (no blend fits, or blending is off).
    Stop,
    /// A corner blended: trim `trim_mm` off the end of the first piece and the
    /// start of the second, and insert `blend`.
    Blend { trim_mm: f64, blend: Box<Piece<D>> },
}

/// Tangents closer than this (radians) make no corner.
pub const TANGENT_ANGLE: f64 = 1e-6;

/// Decides how `a` (ending) joins `b` (starting). `max_trim_a` / `max_trim_b`
/// are how much of each piece a blend may take; `tolerance_mm` is the corner
/// tolerance (None: exact stop).
pub fn join<const D: usize>(
    a: &Piece<D>,
    b: &Piece<D>,
    tolerance_mm: Option<f64>,
    max_trim_a: f64,
    max_trim_b: f64,
) -> Join<D> {
    let ta = a.end_tangent();
    let tb = b.start_tangent();
    if !(ta.iter().all(|x| x.is_finite()) && tb.iter().all(|x| x.is_finite())) {
        return Join::Stop;
    }
    let angle = ta.dot(&tb).clamp(-1.0, 1.0).acos();
    if angle <= TANGENT_ANGLE {
        return Join::Tangent;
    }
    let Some(tol) = tolerance_mm.filter(|t| *t > 0.0) else {
        return Join::Stop;
    };
    // Reversals (and nearly so) are not blended: the blend would be a hairpin.
    if angle > 0.95 * std::f64::consts::PI {
        return Join::Stop;
    }
    let shape = line_shape(angle);
    let per_d = shape.deviation_per_trim;
    let mut trim = (tol / per_d).min(max_trim_a).min(max_trim_b);
    let lines = matches!(a.geometry, Geometry::Line(_)) && matches!(b.geometry, Geometry::Line(_));
    for _ in 0..12 {
        if trim.is_nan() || trim <= 1e-9 {
            return Join::Stop;
        }
        let ea = a.trimmed(0.0, trim);
        let eb = b.trimmed(trim, 0.0);
        let blend = quintic(
            &ea.end,
            &a.geometric(ea.u1, &mut Cursor::default()).tangent,
            &eb.start,
            &b.geometric(eb.u0, &mut Cursor::default()).tangent,
            trim,
        );
        let Some(blend) = blend else {
            return Join::Stop;
        };
        if lines || deviation(&blend, a, ea.u1, b, eb.u0) <= tol {
            let mut piece =
                Piece::whole(Geometry::Nurbs(blend), b.line, a.feed_mm_s.min(b.feed_mm_s));
            piece.kind = PieceKind::Blend;
            piece.tolerance_mm = tol;
            piece.seq = a.seq;
            piece.start = ea.end;
            piece.end = eb.start;
            piece.peaks = Some(if lines {
                (
                    shape.curvature_times_trim / trim,
                    shape.rate_times_trim2 / (trim * trim),
                )
            } else {
                match <&[Point<D>; 6]>::try_from(match &piece.geometry {
                    Geometry::Nurbs(n) => n.points(),
                    _ => &[],
                }) {
                    Ok(p) => crate::bezier::peaks(p),
                    Err(_) => (f64::INFINITY, f64::INFINITY),
                }
            });
            return Join::Blend {
                trim_mm: trim,
                blend: Box::new(piece),
            };
        }
        trim *= 0.6;
    }
    Join::Stop
}

/// The blend's control points (see the module comment).
fn control_points<const D: usize>(
    pa: &Point<D>,
    ta: &Point<D>,
    pb: &Point<D>,
    tb: &Point<D>,
    trim: f64,
) -> [Point<D>; 6] {
    [
        *pa,
        pa + ta * (0.5 * trim),
        pa + ta * trim,
        pb - tb * trim,
        pb - tb * (0.5 * trim),
        *pb,
    ]
}

/// The blend as a degree-5 curve, with its length.
fn quintic<const D: usize>(
    pa: &Point<D>,
    ta: &Point<D>,
    pb: &Point<D>,
    tb: &Point<D>,
    trim: f64,
) -> Option<Nurbs<D>> {
    let pts = control_points(pa, ta, pb, tb, trim);
    let length = crate::bezier::length(&pts);
    Nurbs::bezier_with_length(pts.to_vec(), length).ok()
}

/// Largest distance from the blend to the part of the path it replaces
/// (`a` from `ua` to its end, `b` from its start to `ub`), from dense samples.
fn deviation<const D: usize>(
    blend: &Nurbs<D>,
    a: &Piece<D>,
    ua: f64,
    b: &Piece<D>,
    ub: f64,
) -> f64 {
    const N_TAIL: usize = 64;
    let mut c = Cursor::default();
    let mut poly = Vec::with_capacity(2 * N_TAIL + 2);
    for i in 0..=N_TAIL {
        poly.push(
            a.geometry
                .point(ua + (a.u1 - ua) * i as f64 / N_TAIL as f64, &mut c),
        );
    }
    for i in 0..=N_TAIL {
        poly.push(
            b.geometry
                .point(b.u0 + (ub - b.u0) * i as f64 / N_TAIL as f64, &mut c),
        );
    }
    let mut dist = |u: f64| {
        let p = blend.point(u, &mut c);
        poly.windows(2)
            .map(|w| point_segment(&p, &w[0], &w[1]))
            .fold(f64::INFINITY, f64::min)
    };
    // The distance is the smaller of those to the two moves: its peak is a
    // kink where they cross, which coarse samples step over. Coarse samples
    // find it, fine ones around the coarse peak resolve it.
    const COARSE: usize = 32;
    const FINE: usize = 64;
    let (mut worst, mut at) = (0.0f64, 0usize);
    for i in 0..=COARSE {
        let d = dist(i as f64 / COARSE as f64);
        if d > worst {
            (worst, at) = (d, i);
        }
    }
    let lo = at.saturating_sub(1) as f64 / COARSE as f64;
    let hi = (at + 1).min(COARSE) as f64 / COARSE as f64;
    for i in 0..=FINE {
        worst = worst.max(dist(lo + (hi - lo) * i as f64 / FINE as f64));
    }
    worst
}

fn point_segment<const D: usize>(p: &Point<D>, a: &Point<D>, b: &Point<D>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

const TABLE_N: usize = 512;

/// The blend of two lines meeting at a turning angle, per mm of trim: its
/// largest distance to the two lines, its largest curvature (times the trim)
/// and the largest magnitude of the curvature's derivative (times the trim
/// squared). The blend is the same shape at every scale, so one table serves
/// every corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineShape {
    pub deviation_per_trim: f64,
    pub curvature_times_trim: f64,
    pub rate_times_trim2: f64,
}

/// [`LineShape`] at `angle` (interpolated in a table of 513 angles, the larger
/// neighbour taken and 1% added for the interpolation).
pub fn line_shape(angle: f64) -> LineShape {
    static TABLE: OnceLock<Vec<LineShape>> = OnceLock::new();
    let table = TABLE.get_or_init(|| {
        (0..=TABLE_N)
            .map(|i| unit_line_shape(std::f64::consts::PI * i as f64 / TABLE_N as f64))
            .collect()
    });
    let x = (angle / std::f64::consts::PI).clamp(0.0, 1.0) * TABLE_N as f64;
    let i = (x.floor() as usize).min(TABLE_N - 1);
    let (a, b) = (table[i], table[i + 1]);
    LineShape {
        deviation_per_trim: (a.deviation_per_trim.max(b.deviation_per_trim) * 1.01).max(1e-12),
        curvature_times_trim: a.curvature_times_trim.max(b.curvature_times_trim) * 1.01,
        rate_times_trim2: a.rate_times_trim2.max(b.rate_times_trim2) * 1.01,
    }
}

/// The deviation of the unit-trim blend between two lines at turning angle
/// `angle` (exact up to the sampling of the blend, which is dense).
pub fn line_deviation_per_trim(angle: f64) -> f64 {
    line_shape(angle).deviation_per_trim
}

fn unit_line_shape(angle: f64) -> LineShape {
    type P2 = Point<2>;
    let u1 = P2::new(1.0, 0.0);
    let u2 = P2::new(angle.cos(), angle.sin());
    let corner = P2::zeros();
    let pts = control_points(&(corner - u1), &u1, &(corner + u2), &u2, 1.0);
    let far_a = corner - u1 * 10.0;
    let far_b = corner + u2 * 10.0;
    let mut worst = 0.0f64;
    for i in 0..=512 {
        let [p, ..] = crate::bezier::derivs(&pts, i as f64 / 512.0);
        let d = point_segment(&p, &far_a, &corner).min(point_segment(&p, &corner, &far_b));
        worst = worst.max(d);
    }
    let (kappa, rate) = crate::bezier::peaks(&pts);
    LineShape {
        deviation_per_trim: worst,
        curvature_times_trim: kappa,
        rate_times_trim2: rate,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use kerf_geom::Line;

    type P2 = Point<2>;

    fn line(a: [f64; 2], b: [f64; 2]) -> Piece<2> {
        Piece::whole(
            Geometry::Line(Line::new(P2::new(a[0], a[1]), P2::new(b[0], b[1]))),
            1,
            100.0,
        )
    }

    #[test]
    fn a_right_angle_is_blended_within_the_tolerance() {
        let a = line([0.0, 0.0], [10.0, 0.0]);
        let b = line([10.0, 0.0], [10.0, 10.0]);
        let Join::Blend { trim_mm, blend } = join(&a, &b, Some(0.01), 5.0, 5.0) else {
            panic!("no blend")
        };
        let dev = deviation(
            match &blend.geometry {
                Geometry::Nurbs(n) => n,
                _ => unreachable!(),
            },
            &a,
            a.trimmed(0.0, trim_mm).u1,
            &b,
            b.trimmed(trim_mm, 0.0).u0,
        );
        assert!(dev <= 0.01 && dev > 0.009, "{dev}");
        assert!((blend.start - P2::new(10.0 - trim_mm, 0.0)).norm() < 1e-12);
        assert!((blend.end - P2::new(10.0, trim_mm)).norm() < 1e-12);
    }

    /// The deviation to the programmed arc and line, measured apart from the
    /// blend's own check: densely, against the exact circle.
    #[test]
    fn an_arc_into_a_line_is_blended_within_the_tolerance() {
        use kerf_geom::Arc;
        for r in [1.0, 0.3, 5.0] {
            // A full clockwise circle ending at (r, 0) going -Y, then +X.
            let from = P2::new(r, 0.0);
            let arc = Arc::new(from, from, [0, 1], [0.0, 0.0], true, 0).unwrap();
            let a = Piece::whole(Geometry::Arc(arc), 1, 100.0);
            let b = line([r, 0.0], [20.0, 0.0]);
            let Join::Blend { blend, .. } = join(&a, &b, Some(0.01), 5.0, 5.0) else {
                panic!("no blend")
            };
            let mut c = Cursor::default();
            let mut worst = 0.0f64;
            for i in 0..=2000 {
                let p = blend.geometry.point(i as f64 / 2000.0, &mut c);
                let to_circle = (p.norm() - r).abs();
                let to_line = if p[0] >= r {
                    p[1].abs()
                } else {
                    (p - from).norm()
                };
                worst = worst.max(to_circle.min(to_line));
            }
            assert!(
                worst <= 0.01 * (1.0 + 1e-6),
                "r {r}: {worst} mm off the path"
            );
        }
    }

    #[test]
    fn collinear_moves_join_tangentially_and_reversals_stop() {
        let a = line([0.0, 0.0], [10.0, 0.0]);
        assert_eq!(
            join(&a, &line([10.0, 0.0], [20.0, 0.0]), Some(0.01), 5.0, 5.0),
            Join::Tangent
        );
        assert_eq!(
            join(&a, &line([10.0, 0.0], [0.0, 0.0]), Some(0.01), 5.0, 5.0),
            Join::Stop
        );
        assert_eq!(
            join(&a, &line([10.0, 0.0], [10.0, 5.0]), None, 5.0, 5.0),
            Join::Stop
        );
    }

    #[test]
    fn the_blend_has_zero_curvature_at_both_ends() {
        let a = line([0.0, 0.0], [10.0, 0.0]);
        let b = line([10.0, 0.0], [12.0, 3.0]);
        let Join::Blend { blend, .. } = join(&a, &b, Some(0.05), 5.0, 1.5) else {
            panic!()
        };
        let mut c = Cursor::default();
        for u in [0.0, 1.0] {
            assert!(blend.geometry.curvature(u, &mut c) < 1e-9);
        }
    }
}
