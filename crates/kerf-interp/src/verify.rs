//! The sample stream's checker: what the machine receives, measured against
//! what it was allowed to receive.
//!
//! The planner's guarantees (`docs/planner.md`) are promises about the
//! samples, so they are checked on the samples, one period at a time, as the
//! samples leave the motion source for a backend ([`crate::PlannedSampler`]
//! runs a [`Verifier`] on every sample it emits when verification is on: in
//! debug builds always, in release builds with `kerf run --verify`):
//!
//! - **per-axis velocity, acceleration and jerk** by the first, second and
//!   third differences of the positions over Ts, Ts², Ts³ (what a servo
//!   sees), within each axis' limit times 1 + [`Tolerances`], plus the
//!   rounding floor of the differences themselves (2^k · 16 ε |x| / Ts^k: at
//!   10 µs a third difference cannot resolve less). Before the first sample
//!   and after the last the machine is at rest: the differences are taken
//!   over three virtual samples at the start and at the end position, so a
//!   stream that starts or ends moving is caught;
//! - **the chord error of every period, measured on the curve**: the largest
//!   distance from the segment between two consecutive samples to the path
//!   the machine follows between them (every piece crossed; golden-section
//!   search on each stretch after 16 samples of it), within the chord
//!   tolerance;
//! - **the distance to the programmed path**: a sample on a programmed move
//!   lies on it (to rounding); a sample on a corner blend lies on the blend
//!   and within its corner tolerance of the two moves it joins (the closest
//!   point of the part of each the blend replaced).
//!
//! The sampler's own claim of where a sample is (piece and parameter) is
//! what the measurements start from, and it is itself checked: the sample
//! must lie on its piece at that parameter.
//!
//! A breach is a [`Violation`]: a bug report naming the source line, the
//! sample and what was exceeded by how much. It ends the run; it never says
//! "completed".

use kerf_geom::{Cursor, Geometry, Path, Point};
use kerf_plan::{Limits, Piece, PieceKind, Planner};

/// Relative allowances over the limits, for what the differences add to the
/// motion itself.
///
/// The planner commands at most 99.9% of each velocity and 99.5% of each
/// acceleration and jerk limit; between the bounds it checks (every
/// generator step, at most 1 ms apart) the axis jerk T j + 3 K v a + K' v³
/// moves with the curvature, and a third difference is a weighted average of
/// the jerk over three periods. The allowances cover that second-order
/// remainder and still catch a real breach (the breaches this checker was
/// written for were 3.5x to 20x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tolerances {
    pub velocity: f64,
    pub acceleration: f64,
    pub jerk: f64,
    /// On the chord tolerance (the chord error is measured, not estimated).
    pub chord: f64,
    /// On the corner tolerance.
    pub path: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Self {
            velocity: 2e-3,
            acceleration: 5e-3,
            jerk: 1e-2,
            chord: 1e-3,
            path: 1e-3,
        }
    }
}

/// Which derivative of an axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Velocity,
    Acceleration,
    Jerk,
}

impl Quantity {
    pub fn name(self) -> &'static str {
        match self {
            Quantity::Velocity => "velocity",
            Quantity::Acceleration => "acceleration",
            Quantity::Jerk => "jerk",
        }
    }
    fn unit(self) -> &'static str {
        match self {
            Quantity::Velocity => "mm/s",
            Quantity::Acceleration => "mm/s²",
            Quantity::Jerk => "mm/s³",
        }
    }
}

/// What a sample broke.
#[derive(Debug, Clone, PartialEq)]
pub enum Breach {
    /// An axis' velocity, acceleration or jerk over its limit.
    Axis {
        axis: String,
        quantity: Quantity,
        value: f64,
        limit: f64,
    },
    /// The chord of the period leaves the path by more than the tolerance.
    Chord { error_mm: f64, tolerance_mm: f64 },
    /// The sample is further from the programmed path than allowed.
    OffPath { distance_mm: f64, tolerance_mm: f64 },
    /// The stream ended (or paused) elsewhere than where the program did.
    EndPoint { distance_mm: f64 },
}

impl std::fmt::Display for Breach {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Breach::Axis {
                axis,
                quantity,
                value,
                limit,
            } => write!(
                f,
                "axis {axis} {} {:.6} {u} over its limit {limit} {u} ({:.2}x)",
                quantity.name(),
                value,
                value / limit,
                u = quantity.unit()
            ),
            Breach::Chord {
                error_mm,
                tolerance_mm,
            } => write!(
                f,
                "the chord of the period leaves the path by {:.6} um, over the chord tolerance {:.6} um",
                error_mm * 1e3,
                tolerance_mm * 1e3
            ),
            Breach::OffPath {
                distance_mm,
                tolerance_mm,
            } => write!(
                f,
                "the sample is {distance_mm:.9} mm from the programmed path, over the {tolerance_mm} mm allowed"
            ),
            Breach::EndPoint { distance_mm } => write!(
                f,
                "the motion came to rest {distance_mm:.9} mm from the end of the program"
            ),
        }
    }
}

/// A breach of the sample stream's contract: a bug in kerf.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// The source line of the sample.
    pub line: u32,
    /// The sample's index (0: the start position) and time.
    pub sample: u64,
    pub t_s: f64,
    pub breach: Breach,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "line {}: sample {} (t = {} s): {}",
            self.line, self.sample, self.t_s, self.breach
        )
    }
}

/// The worst of everything measured so far.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peaks<const D: usize> {
    /// Samples checked (virtual rest samples not counted).
    pub samples: u64,
    /// Per axis, the largest |difference| over its limit: velocity,
    /// acceleration, jerk.
    pub ratio: [[f64; 3]; D],
    /// Per axis and quantity, the sample where it peaked.
    pub at: [[u64; 3]; D],
    /// Largest chord error, mm.
    pub chord_mm: f64,
    /// Largest distance of a sample to the programmed path, mm.
    pub deviation_mm: f64,
}

impl<const D: usize> Default for Peaks<D> {
    fn default() -> Self {
        Self {
            samples: 0,
            ratio: [[0.0; 3]; D],
            at: [[0; 3]; D],
            chord_mm: 0.0,
            deviation_mm: 0.0,
        }
    }
}

impl<const D: usize> Peaks<D> {
    /// The largest ratio of any axis for each quantity.
    pub fn worst(&self) -> [f64; 3] {
        let mut w = [0.0f64; 3];
        for r in &self.ratio {
            for q in 0..3 {
                w[q] = w[q].max(r[q]);
            }
        }
        w
    }
}

/// Checks a sample stream one period at a time. See the module comment.
#[derive(Debug, Clone)]
pub struct Verifier<const D: usize> {
    period_s: f64,
    limits: [[f64; 3]; D],
    chord_tolerance_mm: f64,
    tol: Tolerances,
    names: Vec<String>,
    /// The last four positions, oldest first.
    hist: [Point<D>; 4],
    /// Index of the newest sample in `hist`.
    index: u64,
    peaks: Peaks<D>,
}

impl<const D: usize> Verifier<D> {
    /// A checker for a machine with `limits` whose axes are called `names`, at
    /// rest at `start` (the sample with index 0).
    pub fn new(limits: &Limits<D>, names: &[String], start: Point<D>) -> Self {
        Self {
            period_s: limits.period_s,
            limits: std::array::from_fn(|i| {
                [
                    limits.vel_mm_s[i],
                    limits.accel_mm_s2[i],
                    limits.jerk_mm_s3[i],
                ]
            }),
            chord_tolerance_mm: limits.chord_tolerance_mm,
            tol: Tolerances::default(),
            names: (0..D)
                .map(|i| names.get(i).cloned().unwrap_or_else(|| format!("{i}")))
                .collect(),
            hist: [start; 4],
            index: 0,
            peaks: Peaks {
                samples: 1,
                ..Peaks::default()
            },
        }
    }

    pub fn with_tolerances(mut self, tol: Tolerances) -> Self {
        self.tol = tol;
        self
    }

    pub fn tolerances(&self) -> Tolerances {
        self.tol
    }

    pub fn peaks(&self) -> &Peaks<D> {
        &self.peaks
    }

    /// Index of the last sample checked.
    pub fn index(&self) -> u64 {
        self.index
    }

    /// The position of the last sample.
    pub fn position(&self) -> Point<D> {
        self.hist[3]
    }

    fn violation(&self, line: u32, breach: Breach) -> Violation {
        Violation {
            line,
            sample: self.index,
            t_s: self.index as f64 * self.period_s,
            breach,
        }
    }

    /// The next sample (one period after the last): its finite differences.
    pub fn sample(&mut self, pos: Point<D>, line: u32) -> Result<(), Violation> {
        self.hist = [self.hist[1], self.hist[2], self.hist[3], pos];
        self.index += 1;
        self.peaks.samples += 1;
        let hist = self.hist;
        self.differences(&hist, line, true)
    }

    /// The machine stays at rest from the last sample on (the stream ended or
    /// waits): the differences of three more samples there. Does not advance.
    pub fn at_rest(&mut self, line: u32) -> Result<(), Violation> {
        let mut h = self.hist;
        for _ in 0..3 {
            h = [h[1], h[2], h[3], h[3]];
            self.differences(&h, line, false)?;
        }
        Ok(())
    }

    // Axis i indexes the four positions, the limits and the peaks alike.
    #[allow(clippy::needless_range_loop)]
    fn differences(&mut self, h: &[Point<D>; 4], line: u32, record: bool) -> Result<(), Violation> {
        let ts = self.period_s;
        let inv = [1.0 / ts, 1.0 / (ts * ts), 1.0 / (ts * ts * ts)];
        let allowance = [self.tol.velocity, self.tol.acceleration, self.tol.jerk];
        for i in 0..D {
            let x = [h[0][i], h[1][i], h[2][i], h[3][i]];
            let d = [
                x[3] - x[2],
                x[3] - 2.0 * x[2] + x[1],
                x[3] - 3.0 * x[2] + 3.0 * x[1] - x[0],
            ];
            // Each position carries its rounding (and the interpolator's,
            // which solves to the last bit): the k-th difference of such
            // noise is up to 2^k times it.
            let scale = x.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            let noise = 16.0 * f64::EPSILON * scale;
            for q in 0..3 {
                let value = d[q].abs() * inv[q];
                let limit = self.limits[i][q];
                let floor = (2u32 << q) as f64 * noise * inv[q];
                if record && limit > 0.0 && value / limit > self.peaks.ratio[i][q] {
                    self.peaks.ratio[i][q] = value / limit;
                    self.peaks.at[i][q] = self.index;
                }
                if value > limit * (1.0 + allowance[q]) + floor {
                    let quantity = [Quantity::Velocity, Quantity::Acceleration, Quantity::Jerk][q];
                    return Err(self.violation(
                        line,
                        Breach::Axis {
                            axis: self.names[i].clone(),
                            quantity,
                            value,
                            limit,
                        },
                    ));
                }
            }
        }
        Ok(())
    }

    /// The chord error of the last period, measured by [`chord_error`].
    pub fn chord(&mut self, error_mm: f64, line: u32) -> Result<(), Violation> {
        self.peaks.chord_mm = self.peaks.chord_mm.max(error_mm);
        let tol = self.chord_tolerance_mm;
        if tol > 0.0 && error_mm > tol * (1.0 + self.tol.chord) + 1e-12 {
            return Err(self.violation(
                line,
                Breach::Chord {
                    error_mm,
                    tolerance_mm: tol,
                },
            ));
        }
        Ok(())
    }

    /// The last sample's distance to the programmed path, allowed up to
    /// `tolerance_mm` (0 on a programmed move: rounding only).
    pub fn deviation(
        &mut self,
        distance_mm: f64,
        tolerance_mm: f64,
        line: u32,
    ) -> Result<(), Violation> {
        self.peaks.deviation_mm = self.peaks.deviation_mm.max(distance_mm);
        let scale = self.hist[3].amax().max(1.0);
        let rounding = 1e-9 + 1e-12 * scale;
        let allowed = tolerance_mm * (1.0 + self.tol.path) + rounding;
        // A NaN on either side is a breach.
        if distance_mm
            .partial_cmp(&allowed)
            .is_none_or(|o| o == std::cmp::Ordering::Greater)
        {
            return Err(self.violation(
                line,
                Breach::OffPath {
                    distance_mm,
                    tolerance_mm,
                },
            ));
        }
        Ok(())
    }

    /// The machine came to rest where the program ends: exactly there.
    pub fn end_point(&mut self, end: Point<D>, line: u32) -> Result<(), Violation> {
        let d = (self.hist[3] - end).norm();
        if d > 0.0 {
            return Err(self.violation(line, Breach::EndPoint { distance_mm: d }));
        }
        Ok(())
    }
}

/// Distance from `p` to the segment from `a` to `b`.
pub fn point_segment<const D: usize>(p: &Point<D>, a: &Point<D>, b: &Point<D>) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// Points sampled per stretch before the golden-section search.
const SAMPLES: usize = 16;

/// The largest of `f` over `u0..=u1`: the best of `SAMPLES` + 1 evenly
/// spaced points, refined by golden-section search between its neighbours.
fn max_over(u0: f64, u1: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    if u1.partial_cmp(&u0) != Some(std::cmp::Ordering::Greater) {
        return f(u0);
    }
    let h = (u1 - u0) / SAMPLES as f64;
    let (mut best, mut best_k) = (f64::NEG_INFINITY, 0);
    for k in 0..=SAMPLES {
        let u = if k == SAMPLES { u1 } else { u0 + h * k as f64 };
        let v = f(u);
        if v > best {
            (best, best_k) = (v, k);
        }
    }
    let g = 0.5 * (5f64.sqrt() - 1.0);
    let mut lo = u0 + h * best_k.saturating_sub(1) as f64;
    let mut hi = (u0 + h * (best_k + 1) as f64).min(u1);
    let mut x1 = hi - g * (hi - lo);
    let mut x2 = lo + g * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..48 {
        if f1 > f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - g * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + g * (hi - lo);
            f2 = f(x2);
        }
        if hi - lo <= 1e-15 * (u1 - u0) {
            break;
        }
    }
    best.max(f1).max(f2)
}

/// The smallest of `f` over `u0..=u1` (as [`max_over`]).
fn min_over(u0: f64, u1: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
    -max_over(u0, u1, |u| -f(u))
}

/// The largest distance from the segment `a`-`b` to `geometry` over the
/// parameters `u0..=u1`, measured on the curve.
pub fn chord_error_on<const D: usize>(
    geometry: &Geometry<D>,
    u0: f64,
    u1: f64,
    a: &Point<D>,
    b: &Point<D>,
) -> f64 {
    let mut cursor = Cursor::default();
    let mut d = |u: f64| point_segment(&geometry.point(u, &mut cursor), a, b);
    if let Geometry::Line(_) = geometry {
        // Distance to a segment is convex along a line: the ends bound it.
        return d(u0).max(d(u1));
    }
    max_over(u0, u1, d)
}

/// The smallest distance from `p` to `geometry` over `u0..=u1`.
pub fn distance_on<const D: usize>(geometry: &Geometry<D>, u0: f64, u1: f64, p: &Point<D>) -> f64 {
    let mut cursor = Cursor::default();
    min_over(u0, u1, |u| (geometry.point(u, &mut cursor) - p).norm())
}

/// Where a sample is on the planned path: the global index of its piece and
/// the parameter on it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct At {
    pub piece: u64,
    pub u: f64,
}

/// The chord error of the period from the sample at `from` (position `a`) to
/// the one at `to` (position `b`): the path between them runs over every
/// piece from `from.piece` to `to.piece`. `None` if a piece is no longer held
/// by the planner (it keeps the ones a period can span).
pub fn period_chord_error<const D: usize>(
    planner: &Planner<D>,
    from: At,
    to: At,
    a: &Point<D>,
    b: &Point<D>,
) -> Option<f64> {
    let mut worst = 0.0f64;
    let mut k = from.piece;
    while k <= to.piece {
        let p = planner.piece(k)?;
        let u0 = if k == from.piece { from.u } else { p.u0 };
        let u1 = if k == to.piece { to.u } else { p.u1 };
        if u1 > u0 {
            worst = worst.max(chord_error_on(&p.geometry, u0, u1, a, b));
        }
        k += 1;
    }
    Some(worst)
}

/// The distance of the sample at `at` (position `p`) to the programmed path,
/// and the distance allowed there: on a programmed move, the distance to the
/// move at the sample's parameter (allowed: 0); on a corner blend, the larger
/// of its distance to the blend and its distance to the nearer of the two
/// moves it joins, over the part of each the blend replaced (allowed: the
/// blend's corner tolerance). `None` if a piece needed is no longer held.
pub fn path_deviation<const D: usize>(
    planner: &Planner<D>,
    at: At,
    p: &Point<D>,
) -> Option<(f64, f64)> {
    let piece = planner.piece(at.piece)?;
    let on = (piece_point(piece, at.u) - p).norm();
    match piece.kind {
        PieceKind::Move => Some((on, 0.0)),
        PieceKind::Blend => {
            let before = at
                .piece
                .checked_sub(1)
                .and_then(|k| planner.piece(k))
                .map(|a| {
                    let end = a.geometry.domain().1;
                    distance_on(&a.geometry, a.u1, end, p)
                });
            let after = planner
                .piece(at.piece + 1)
                .or_else(|| planner.pending_piece())
                .map(|b| {
                    let start = b.geometry.domain().0;
                    distance_on(&b.geometry, start, b.u0, p)
                });
            let to_moves = match (before, after) {
                (Some(x), Some(y)) => x.min(y),
                (Some(x), None) | (None, Some(x)) => x,
                (None, None) => return None,
            };
            Some((on.max(to_moves), piece.tolerance_mm))
        }
    }
}

/// The point of a piece at `u`: its exact ends at its ends.
fn piece_point<const D: usize>(piece: &Piece<D>, u: f64) -> Point<D> {
    if u <= piece.u0 {
        piece.start
    } else if u >= piece.u1 {
        piece.end
    } else {
        piece.geometry.point(u, &mut Cursor::default())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    type P2 = Point<2>;

    fn limits() -> Limits<2> {
        Limits::uniform(0.001, 100.0, 1000.0, 10_000.0)
    }

    #[test]
    fn a_smooth_stream_within_the_limits_passes_and_a_jump_does_not() {
        let names = ["x".to_string(), "y".to_string()];
        let mut v = Verifier::new(&limits(), &names, P2::zeros());
        // x = J t³ / 6 for 10 ms at 5000 mm/s³: well within every limit.
        for k in 1..=10 {
            let t = k as f64 * 0.001;
            v.sample(P2::new(5000.0 * t * t * t / 6.0, 0.0), 1).unwrap();
        }
        let jerk = v.peaks().ratio[0][2];
        assert!((jerk - 0.5).abs() < 1e-6, "{jerk}");
        // Then a step of 1 mm in one period: 1000 mm/s on a 100 limit.
        let last = v.position();
        let e = v.sample(last + P2::new(1.0, 0.0), 7).unwrap_err();
        assert_eq!(e.line, 7);
        assert_eq!(e.sample, 11);
        assert!(
            matches!(&e.breach, Breach::Axis { axis, quantity: Quantity::Velocity, .. } if axis == "x"),
            "{e}"
        );
    }

    #[test]
    fn a_stream_that_stops_dead_is_caught_at_rest() {
        let names = ["x".to_string(), "y".to_string()];
        let mut v = Verifier::new(&limits(), &names, P2::zeros());
        let mut x = 0.0;
        // Creep up to 0.05 mm/s within the limits...
        for k in 1..=20 {
            x += 5e-5 * (k as f64 / 20.0).powi(3);
            v.sample(P2::new(x, 0.0), 3).unwrap();
        }
        // ...and stop: the virtual rest after the last sample breaks jerk.
        let e = v.at_rest(3).unwrap_err();
        assert!(matches!(e.breach, Breach::Axis { .. }), "{e}");
    }

    #[test]
    fn the_chord_error_is_measured_on_the_curve() {
        // A quarter circle of radius 10, chord from its start to its end.
        let arc = kerf_geom::Arc::<2>::new(
            P2::new(10.0, 0.0),
            P2::new(0.0, 10.0),
            [0, 1],
            [0.0, 0.0],
            false,
            0,
        )
        .unwrap();
        let g = Geometry::Arc(arc);
        let (u0, u1) = g.domain();
        let a = g.start();
        let b = g.end();
        let e = chord_error_on(&g, u0, u1, &a, &b);
        let expect = 10.0 * (1.0 - (std::f64::consts::FRAC_PI_4).cos());
        assert!((e - expect).abs() < 1e-12, "{e} vs {expect}");
    }
}
