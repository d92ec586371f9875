//! Circular and helical arcs.

use std::f64::consts::{FRAC_PI_2, TAU};

use crate::{Aabb, Cursor, DerivCount, Path, Point, quad};

/// An arc turning in the plane of two axes about a centre, while every other
/// axis (the helix axis, and any further linear or rotary axis) moves linearly
/// from start to end. `u` in [0, 1].
///
/// In the plane, with θ(u) = θ0 + u·sweep and r(u) = r0 + u·(r1 - r0):
/// C(u) = centre + r(u) (cos θ, sin θ). `r1` is the end point's radius, so the
/// arc ends exactly where programmed even when the end radius differs slightly
/// from the start radius (the interpreter decides how much difference is
/// acceptable; the path then is a spiral, as in LinuxCNC).
#[derive(Debug, Clone, PartialEq)]
pub struct Arc<const D: usize> {
    from: Point<D>,
    to: Point<D>,
    /// The plane axes: the arc turns from the first towards the second.
    axes: [usize; 2],
    center: [f64; 2],
    r0: f64,
    /// r1 - r0.
    dr: f64,
    theta0: f64,
    /// Signed angle swept, radians: positive turns from the first plane axis
    /// towards the second (counter-clockwise, G3).
    sweep: f64,
    /// `to - from` off the plane (plane components zero).
    linear: Point<D>,
    length: f64,
}

impl<const D: usize> Arc<D> {
    /// The arc from `from` to `to` about `center` (its coordinates on the two
    /// `plane` axes), clockwise (G2) or not (G3), with `extra_turns` full turns
    /// beyond the first. If `to` is at the same angle as `from` the arc is a
    /// full turn (plus the extra ones).
    ///
    /// `None` if a plane axis is not below `D` or both are the same, a number
    /// is not finite, or the start or end lies on the centre.
    pub fn new(
        from: Point<D>,
        to: Point<D>,
        plane: [usize; 2],
        center: [f64; 2],
        clockwise: bool,
        extra_turns: u32,
    ) -> Option<Self> {
        let [a, b] = plane;
        if a >= D || b >= D || a == b {
            return None;
        }
        let finite = from
            .iter()
            .chain(to.iter())
            .chain(center.iter())
            .all(|v| v.is_finite());
        if !finite {
            return None;
        }
        let (x0, y0) = (from[a] - center[0], from[b] - center[1]);
        let (x1, y1) = (to[a] - center[0], to[b] - center[1]);
        let r0 = x0.hypot(y0);
        let r1 = x1.hypot(y1);
        if r0 == 0.0 || r1 == 0.0 {
            return None;
        }
        let theta0 = y0.atan2(x0);
        let theta1 = y1.atan2(x1);
        let turns = TAU * f64::from(extra_turns);
        let mut sweep = theta1 - theta0;
        if clockwise {
            if sweep >= 0.0 {
                sweep -= TAU;
            }
            sweep -= turns;
        } else {
            if sweep <= 0.0 {
                sweep += TAU;
            }
            sweep += turns;
        }
        let mut linear = to - from;
        linear[a] = 0.0;
        linear[b] = 0.0;
        let mut arc = Self {
            from,
            to,
            axes: plane,
            center,
            r0,
            dr: r1 - r0,
            theta0,
            sweep,
            linear,
            length: 0.0,
        };
        arc.length = arc.arc_length(0.0, 1.0);
        Some(arc)
    }

    /// Signed angle swept, radians (positive: counter-clockwise in the plane).
    pub fn sweep(&self) -> f64 {
        self.sweep
    }
    /// Radius at the start and at the end, mm.
    pub fn radii(&self) -> (f64, f64) {
        (self.r0, self.r0 + self.dr)
    }
    pub fn center(&self) -> [f64; 2] {
        self.center
    }
    pub fn plane_axes(&self) -> [usize; 2] {
        self.axes
    }

    fn speed(&self, u: f64) -> f64 {
        let r = self.r0 + self.dr * u;
        ((r * self.sweep).powi(2) + self.dr * self.dr + self.linear.norm_squared()).sqrt()
    }
}

impl<const D: usize> Path<D> for Arc<D> {
    fn domain(&self) -> (f64, f64) {
        (0.0, 1.0)
    }

    #[inline]
    fn derivs<const N: usize>(&self, u: f64, _cursor: &mut Cursor) -> [Point<D>; N] {
        let () = DerivCount::<N>::OK;
        let [a, b] = self.axes;
        let (s, q) = (self.sweep, self.dr);
        let r = self.r0 + q * u;
        let (sin, cos) = (self.theta0 + s * u).sin_cos();
        let mut out = [Point::<D>::zeros(); N];
        out[0] = self.from + self.linear * u;
        out[0][a] = self.center[0] + r * cos;
        out[0][b] = self.center[1] + r * sin;
        if N > 1 {
            out[1] = self.linear;
            out[1][a] = q * cos - r * s * sin;
            out[1][b] = q * sin + r * s * cos;
        }
        if N > 2 {
            out[2][a] = -2.0 * q * s * sin - r * s * s * cos;
            out[2][b] = 2.0 * q * s * cos - r * s * s * sin;
        }
        if N > 3 {
            let s2 = s * s;
            out[3][a] = -3.0 * q * s2 * cos + r * s2 * s * sin;
            out[3][b] = -3.0 * q * s2 * sin - r * s2 * s * cos;
        }
        out
    }

    fn start(&self) -> Point<D> {
        self.from
    }

    fn end(&self) -> Point<D> {
        self.to
    }

    fn arc_length(&self, u0: f64, u1: f64) -> f64 {
        if self.dr == 0.0 {
            (u1 - u0) * self.speed(0.0)
        } else {
            quad::integrate(|u| self.speed(u), u0, u1)
        }
    }

    fn length(&self) -> f64 {
        self.length
    }

    /// End points and the points where the angle crosses a multiple of 90°.
    fn bounding_box(&self) -> Aabb<D> {
        let mut b = Aabb::point(self.from);
        b.include(&self.to);
        let (lo, hi) = if self.sweep > 0.0 {
            (self.theta0, self.theta0 + self.sweep)
        } else {
            (self.theta0 + self.sweep, self.theta0)
        };
        let mut k = (lo / FRAC_PI_2).ceil();
        let mut cursor = Cursor::default();
        // At most 4 crossings per turn; a sweep of many turns adds nothing new
        // after the first 4.
        for _ in 0..5 {
            let angle = k * FRAC_PI_2;
            if angle > hi {
                break;
            }
            let u = (angle - self.theta0) / self.sweep;
            b.include(&self.point(u, &mut cursor));
            k += 1.0;
        }
        b
    }
}
