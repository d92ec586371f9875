//! kerf-geom: the geometry of a tool path, over every programmed axis.
//!
//! A path is a map from a parameter `u` in [`Path::domain`] to a point in `D`
//! dimensions (the machine's axes, X Y Z first). Every path gives its position
//! and first three derivatives with respect to `u`, its arc length, its
//! curvature and the arc-length derivatives the planner needs
//! ([`Path::geometric`]). This crate does no IO and never panics on a value that
//! passed its validated constructors.
//!
//! Hot loops use static dispatch: [`Geometry`] is an enum over the concrete
//! paths and implements [`Path`] by a `match`; nothing is boxed.
//!
//! Walking forward along a NURBS, the caller passes a [`Cursor`] (`&mut`) that
//! remembers the knot span of the previous evaluation, so the next one starts
//! its span search there instead of bisecting the whole knot vector.
//!
//! Modules:
//! - [`nurbs`]: rational B-splines of degree 1 to 7, the validated
//!   constructor and its errors, arc length, bounding box. Piegl & Tiller A2.1
//!   finds the span (from the cursor's hint); A2.3 gives the basis function
//!   derivatives, from which the constructor builds each span's Taylor
//!   coefficients of the homogeneous curve; an evaluation is Horner's rule on
//!   those and A4.2's quotient rule (`Nurbs::derivs_by_basis` evaluates A2.3 +
//!   A4.2 directly, the reference the fast path is tested against).
//! - [`line`](mod@line): straight segments over all axes.
//! - [`arc`]: circular and helical arcs (plane axes turn, every other axis
//!   moves linearly), with a radius that may change linearly from start to end.
//! - [`geometry`]: the [`Geometry`] enum.
//! - [`chords`]: the polyline a CAM system would send, within a tolerance.
//! - [`quad`]: adaptive Gauss-Legendre quadrature (arc length).
//! - [`reference`]: the thesis curve and the benches' 50-point spiral, defined
//!   once for benches, examples and tests.

pub mod arc;
pub mod chords;
pub mod geometry;
pub mod line;
pub mod nurbs;
pub mod quad;
pub mod reference;

pub use arc::Arc;
pub use geometry::Geometry;
pub use line::Line;
pub use nurbs::{MAX_DEGREE, MAX_WEIGHT_RATIO, Nurbs, NurbsError};

/// A point or vector over `D` machine axes, in mm (degrees for rotary axes).
pub type Point<const D: usize> = nalgebra::SVector<f64, D>;

/// Where the previous evaluation of a path was: for a NURBS, the knot span.
///
/// A cursor makes evaluation walking forward (or backward) along a curve cost a
/// comparison or two instead of a binary search. It is only a hint: any cursor
/// (a fresh one, or one used on another path) gives the same results, only
/// slower the first time. Lines and arcs ignore it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Cursor {
    pub(crate) span: usize,
}

impl Cursor {
    pub fn new() -> Self {
        Self::default()
    }
}

/// An axis-aligned box: `min[i] <= max[i]` on every axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Aabb<const D: usize> {
    pub min: Point<D>,
    pub max: Point<D>,
}

impl<const D: usize> Aabb<D> {
    /// The box holding exactly `p`.
    pub fn point(p: Point<D>) -> Self {
        Self { min: p, max: p }
    }
    /// Grows the box to hold `p`.
    pub fn include(&mut self, p: &Point<D>) {
        self.min = self.min.inf(p);
        self.max = self.max.sup(p);
    }
    /// The smallest box holding both.
    pub fn union(&self, other: &Self) -> Self {
        Self {
            min: self.min.inf(&other.min),
            max: self.max.sup(&other.max),
        }
    }
}

/// The differential geometry of a path at one parameter, with respect to arc
/// length `s` (what the planner works in).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometric<const D: usize> {
    /// C(u).
    pub point: Point<D>,
    /// |dC/du|, mm per unit of parameter (ds/du).
    pub speed: f64,
    /// Unit tangent dC/ds.
    pub tangent: Point<D>,
    /// Curvature vector d²C/ds² (1/mm): points to the centre of curvature, its
    /// norm is the curvature. Per axis, the second derivative with respect to s.
    pub curvature: Point<D>,
    /// d³C/ds³ (1/mm²): the arc-length derivative of the curvature vector. Per
    /// axis, the third derivative with respect to s.
    pub curvature_rate: Point<D>,
}

impl<const D: usize> Geometric<D> {
    /// From the parameter derivatives [C, C', C'', C'''].
    ///
    /// With σ = |C'| and σ' = C'·C''/σ, σ'' = (|C''|² + C'·C''' - σ'²)/σ:
    /// dC/ds = C'/σ, d²C/ds² = C''/σ² - C'σ'/σ³,
    /// d³C/ds³ = (C'''/σ² - 3C''σ'/σ³ - C'σ''/σ³ + 3C'σ'²/σ⁴)/σ.
    /// Where C' = 0 (a cusp) the tangent is undefined and the fields are not finite.
    pub fn from_derivatives(d: &[Point<D>; 4]) -> Self {
        let [c, c1, c2, c3] = d;
        let sigma = c1.norm();
        let s1 = c1.dot(c2) / sigma;
        let s2 = (c2.norm_squared() + c1.dot(c3) - s1 * s1) / sigma;
        let inv = 1.0 / sigma;
        let inv2 = inv * inv;
        let inv3 = inv2 * inv;
        let tangent = c1 * inv;
        let curvature = c2 * inv2 - c1 * (s1 * inv3);
        let curvature_rate = (c3 * inv2 - c2 * (3.0 * s1 * inv3) - c1 * (s2 * inv3)
            + c1 * (3.0 * s1 * s1 * inv2 * inv2))
            * inv;
        Self {
            point: *c,
            speed: sigma,
            tangent,
            curvature,
            curvature_rate,
        }
    }
}

/// Curvature (1/mm) from C' and C'': sqrt(|C'|²|C''|² - (C'·C'')²) / |C'|³, the
/// D-dimensional form of |C' x C''| / |C'|³.
pub fn curvature_of<const D: usize>(c1: &Point<D>, c2: &Point<D>) -> f64 {
    let a = c1.norm_squared();
    let cross2 = (a * c2.norm_squared() - c1.dot(c2).powi(2)).max(0.0);
    cross2.sqrt() / (a * a.sqrt())
}

/// A path over `D` axes, parameterised by `u` in [`Path::domain`].
///
/// Implementations: [`Line`], [`Arc`], [`Nurbs`], and the enum [`Geometry`]
/// over them. Parameters outside the domain are not clamped: lines and arcs
/// extrapolate, a NURBS evaluates the polynomial of its first or last span.
pub trait Path<const D: usize> {
    /// The parameter range `(u_start, u_end)`, `u_start < u_end`.
    fn domain(&self) -> (f64, f64);

    /// `[C(u), C'(u), ..., C^(N-1)(u)]`: position and the first `N - 1`
    /// derivatives with respect to `u`, for `N` in 1..=4 (a compile-time error
    /// otherwise). Ask only for what you use: fewer derivatives cost less.
    fn derivs<const N: usize>(&self, u: f64, cursor: &mut Cursor) -> [Point<D>; N];

    /// The programmed start point, exactly (not an evaluation at `u_start`).
    fn start(&self) -> Point<D>;

    /// The programmed end point, exactly (not an evaluation at `u_end`): the
    /// last sample of a move is this point.
    fn end(&self) -> Point<D>;

    /// Arc length (mm) from `u0` to `u1` (negative if `u1 < u0`), within
    /// about 1e-13 relative.
    fn arc_length(&self, u0: f64, u1: f64) -> f64;

    /// Total arc length of the domain, mm.
    fn length(&self) -> f64;

    /// The smallest axis-aligned box holding the path (NURBS: found from the
    /// extrema of each coordinate, see [`Nurbs::bounding_box`]).
    fn bounding_box(&self) -> Aabb<D>;

    /// C(u).
    fn point(&self, u: f64, cursor: &mut Cursor) -> Point<D> {
        let [c] = self.derivs::<1>(u, cursor);
        c
    }

    /// Curvature at `u`, 1/mm.
    fn curvature(&self, u: f64, cursor: &mut Cursor) -> f64 {
        let [_, c1, c2] = self.derivs::<3>(u, cursor);
        curvature_of(&c1, &c2)
    }

    /// Unit tangent, curvature vector and its arc-length derivative at `u`.
    fn geometric(&self, u: f64, cursor: &mut Cursor) -> Geometric<D> {
        Geometric::from_derivatives(&self.derivs::<4>(u, cursor))
    }
}

/// Compile-time check of the derivative count of [`Path::derivs`].
pub(crate) struct DerivCount<const N: usize>;
impl<const N: usize> DerivCount<N> {
    pub(crate) const OK: () = assert!(N >= 1 && N <= 4, "Path::derivs gives 1 to 4 rows");
}
