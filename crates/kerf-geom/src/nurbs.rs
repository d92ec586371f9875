//! Non-uniform rational B-splines.

use crate::Point;

/// Why a NURBS definition was refused. The interpreter passes these on with the
/// source line of the block that defined the curve.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum NurbsError {
    #[error("degree {degree} is not supported (1 to {max})")]
    Degree { degree: usize, max: usize },
    #[error("a degree {degree} curve needs at least {needed} control points, found {found}")]
    TooFewPoints { degree: usize, needed: usize, found: usize },
    #[error("{points} control points of degree {degree} need {expected} knots, found {found}")]
    KnotCount { points: usize, degree: usize, expected: usize, found: usize },
    #[error("{weights} weights for {points} control points")]
    WeightCount { points: usize, weights: usize },
    #[error("knot {index} ({value}) is less than the knot before it ({previous})")]
    KnotsDecreasing { index: usize, value: f64, previous: f64 },
    #[error("the first {multiplicity} knots must be equal (clamped start); knot {index} is {value}, not {first}")]
    NotClampedStart { multiplicity: usize, index: usize, value: f64, first: f64 },
    #[error("the last {multiplicity} knots must be equal (clamped end); knot {index} is {value}, not {last}")]
    NotClampedEnd { multiplicity: usize, index: usize, value: f64, last: f64 },
    #[error("the knot vector spans no parameter range (all knots equal {value})")]
    EmptyDomain { value: f64 },
    #[error("knot {index} has multiplicity {multiplicity}; at most {max} allowed there")]
    KnotMultiplicity { index: usize, multiplicity: usize, max: usize },
    #[error("weight {index} is {value}; weights must be positive")]
    WeightNotPositive { index: usize, value: f64 },
    #[error("{what} {index} is not a finite number")]
    NonFinite { what: &'static str, index: usize },
}

/// Highest degree kerf evaluates. Fanuc allows rank 2..4 (degree 1..3); LinuxCNC
/// programs use order 5 (degree 4); kerf goes to 7.
pub const MAX_DEGREE: usize = 7;

/// A clamped NURBS curve in `D` dimensions, validated at construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Nurbs<const D: usize> {
    degree: usize,
    points: Vec<Point<D>>,
    weights: Vec<f64>,
    knots: Vec<f64>,
}

impl<const D: usize> Nurbs<D> {
    /// Validates and builds a curve: `knots.len() == points.len() + degree + 1`,
    /// knots non-decreasing, the first and last `degree + 1` knots equal
    /// (clamped), no interior knot of multiplicity above `degree`, weights
    /// positive, every number finite.
    pub fn new(
        degree: usize,
        points: Vec<Point<D>>,
        weights: Vec<f64>,
        knots: Vec<f64>,
    ) -> Result<Self, NurbsError> {
        if degree == 0 || degree > MAX_DEGREE {
            return Err(NurbsError::Degree { degree, max: MAX_DEGREE });
        }
        let n = points.len();
        if n < degree + 1 {
            return Err(NurbsError::TooFewPoints { degree, needed: degree + 1, found: n });
        }
        if weights.len() != n {
            return Err(NurbsError::WeightCount { points: n, weights: weights.len() });
        }
        let expected = n + degree + 1;
        if knots.len() != expected {
            return Err(NurbsError::KnotCount { points: n, degree, expected, found: knots.len() });
        }
        for (index, p) in points.iter().enumerate() {
            if p.iter().any(|c| !c.is_finite()) {
                return Err(NurbsError::NonFinite { what: "control point", index });
            }
        }
        for (index, &w) in weights.iter().enumerate() {
            if !w.is_finite() {
                return Err(NurbsError::NonFinite { what: "weight", index });
            }
            if w <= 0.0 {
                return Err(NurbsError::WeightNotPositive { index, value: w });
            }
        }
        for (index, &k) in knots.iter().enumerate() {
            if !k.is_finite() {
                return Err(NurbsError::NonFinite { what: "knot", index });
            }
            if index > 0 && k < knots[index - 1] {
                return Err(NurbsError::KnotsDecreasing { index, value: k, previous: knots[index - 1] });
            }
        }
        let first = knots[0];
        let last = knots[expected - 1];
        if first == last {
            return Err(NurbsError::EmptyDomain { value: first });
        }
        for (index, &value) in knots.iter().enumerate().take(degree + 1) {
            if value != first {
                return Err(NurbsError::NotClampedStart { multiplicity: degree + 1, index, value, first });
            }
        }
        for (index, &value) in knots.iter().enumerate().skip(expected - degree - 1) {
            if value != last {
                return Err(NurbsError::NotClampedEnd { multiplicity: degree + 1, index, value, last });
            }
        }
        // An interior knot may repeat up to `degree` times (the curve is then only C0
        // there); more would let it jump. An end knot repeats exactly degree + 1 times.
        let mut start = 0;
        while start < expected {
            let mut end = start;
            while end + 1 < expected && knots[end + 1] == knots[start] {
                end += 1;
            }
            let multiplicity = end - start + 1;
            let at_end = start == 0 || end == expected - 1;
            let max = if at_end { degree + 1 } else { degree };
            if multiplicity > max {
                return Err(NurbsError::KnotMultiplicity { index: start, multiplicity, max });
            }
            start = end + 1;
        }
        Ok(Self { degree, points, weights, knots })
    }

    pub fn degree(&self) -> usize {
        self.degree
    }
    pub fn points(&self) -> &[Point<D>] {
        &self.points
    }
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }
    /// The parameter range `[u_min, u_max]`.
    pub fn domain(&self) -> (f64, f64) {
        (self.knots[self.degree], self.knots[self.points.len()])
    }
}
