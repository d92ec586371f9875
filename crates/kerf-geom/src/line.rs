//! Straight segments.

use crate::{Aabb, Cursor, DerivCount, Path, Point};

/// A straight segment from `from` to `to` over all `D` axes, `u` in [0, 1]:
/// C(u) = from + u (to - from). A zero-length line is allowed (its length is 0
/// and its tangent undefined); the sampler skips it.
#[derive(Debug, Clone, PartialEq)]
pub struct Line<const D: usize> {
    from: Point<D>,
    to: Point<D>,
    delta: Point<D>,
    length: f64,
}

impl<const D: usize> Line<D> {
    pub fn new(from: Point<D>, to: Point<D>) -> Self {
        let delta = to - from;
        Self {
            from,
            to,
            delta,
            length: delta.norm(),
        }
    }
    /// `to - from`.
    pub fn delta(&self) -> &Point<D> {
        &self.delta
    }
}

impl<const D: usize> Path<D> for Line<D> {
    fn domain(&self) -> (f64, f64) {
        (0.0, 1.0)
    }

    #[inline]
    fn derivs<const N: usize>(&self, u: f64, _cursor: &mut Cursor) -> [Point<D>; N] {
        let () = DerivCount::<N>::OK;
        let mut out = [Point::<D>::zeros(); N];
        out[0] = self.from + self.delta * u;
        if N > 1 {
            out[1] = self.delta;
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
        (u1 - u0) * self.length
    }

    fn length(&self) -> f64 {
        self.length
    }

    fn bounding_box(&self) -> Aabb<D> {
        let mut b = Aabb::point(self.from);
        b.include(&self.to);
        b
    }
}
