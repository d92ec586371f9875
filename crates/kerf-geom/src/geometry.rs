//! The concrete paths as one enum, for static dispatch in hot loops.

use crate::{Aabb, Arc, Cursor, Line, Nurbs, Path, Point};

/// Any path kerf moves along. `Geometry` implements [`Path`] by a `match`, so a
/// sampler generic over `P: Path<D>` and instantiated with `Geometry<D>` has no
/// virtual calls.
#[derive(Debug, Clone, PartialEq)]
pub enum Geometry<const D: usize> {
    Line(Line<D>),
    Arc(Arc<D>),
    Nurbs(Nurbs<D>),
}

macro_rules! each {
    ($self:ident, $g:ident => $e:expr) => {
        match $self {
            Geometry::Line($g) => $e,
            Geometry::Arc($g) => $e,
            Geometry::Nurbs($g) => $e,
        }
    };
}

impl<const D: usize> Path<D> for Geometry<D> {
    #[inline]
    fn domain(&self) -> (f64, f64) {
        each!(self, g => g.domain())
    }
    #[inline]
    fn derivs<const N: usize>(&self, u: f64, cursor: &mut Cursor) -> [Point<D>; N] {
        each!(self, g => g.derivs::<N>(u, cursor))
    }
    #[inline]
    fn start(&self) -> Point<D> {
        each!(self, g => g.start())
    }
    #[inline]
    fn end(&self) -> Point<D> {
        each!(self, g => g.end())
    }
    fn arc_length(&self, u0: f64, u1: f64) -> f64 {
        each!(self, g => g.arc_length(u0, u1))
    }
    fn length(&self) -> f64 {
        each!(self, g => g.length())
    }
    fn bounding_box(&self) -> Aabb<D> {
        each!(self, g => Path::bounding_box(g))
    }
}

impl<const D: usize> From<Line<D>> for Geometry<D> {
    fn from(g: Line<D>) -> Self {
        Geometry::Line(g)
    }
}
impl<const D: usize> From<Arc<D>> for Geometry<D> {
    fn from(g: Arc<D>) -> Self {
        Geometry::Arc(g)
    }
}
impl<const D: usize> From<Nurbs<D>> for Geometry<D> {
    fn from(g: Nurbs<D>) -> Self {
        Geometry::Nurbs(g)
    }
}
