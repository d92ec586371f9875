//! The interpolators: from the curve at u_i and a step length L = V(u_i)·Ts,
//! the next parameter u_{i+1}.
//!
//! Every step rule works in `D` dimensions and takes a fresh `L` on every call
//! (the feed may change from one step to the next). The state carried from
//! step to step, [`State`], holds the curve at u_i, so an interpolator pays
//! only for the evaluations at new parameters.
//!
//! When the proposed u_{i+1} reaches or passes the end of the domain the step
//! ends exactly on the path's programmed end point ([`Advance::End`]).

use kerf_geom::{Cursor, Path, Point};

/// The curve at the current parameter u_i.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<const D: usize> {
    pub u: f64,
    /// C(u): at the domain's ends the programmed start / end point exactly.
    pub point: Point<D>,
    /// C'(u).
    pub d1: Point<D>,
    /// C''(u), kept up to date only by interpolators that use it
    /// ([`SecondOrder`]); zero otherwise except at the segment's start.
    pub d2: Point<D>,
    /// The span hint of the last evaluation.
    pub cursor: Cursor,
}

impl<const D: usize> State<D> {
    /// At the start of `path`: its programmed start point and derivatives 1, 2.
    pub fn at_start<P: Path<D>>(path: &P) -> Self {
        let mut cursor = Cursor::new();
        let u = path.domain().0;
        let [_, d1, d2] = path.derivs::<3>(u, &mut cursor);
        Self {
            u,
            point: path.start(),
            d1,
            d2,
            cursor,
        }
    }

    /// Moves to `u` (inside the domain), evaluating `N - 1` derivatives.
    #[inline]
    fn move_to<const N: usize, P: Path<D>>(&mut self, path: &P, u: f64) {
        let d = path.derivs::<N>(u, &mut self.cursor);
        self.u = u;
        self.point = d[0];
        self.d1 = d[1];
        if N > 2 {
            self.d2 = d[2];
        }
    }

    /// Moves to the end of `path`: u_end, the programmed end point.
    fn move_to_end<P: Path<D>>(&mut self, path: &P) {
        let u = path.domain().1;
        let [_, d1, d2] = path.derivs::<3>(u, &mut self.cursor);
        *self = Self {
            u,
            point: path.end(),
            d1,
            d2,
            cursor: self.cursor,
        };
    }

    /// Moves to `u` unless it is at or past the end (or not a number), where
    /// it moves to the end.
    #[inline]
    fn step_to<const N: usize, P: Path<D>>(&mut self, path: &P, u: f64) -> Advance {
        let end = path.domain().1;
        if u < end {
            self.move_to::<N, P>(path, u);
            Advance::Moved
        } else {
            self.move_to_end(path);
            Advance::End
        }
    }
}

/// What a step did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Advance {
    /// Moved to a new u_{i+1} inside the domain.
    Moved,
    /// Reached the end: the state is at u_end on the programmed end point.
    End,
}

/// Counters of one interpolator's work, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Stats {
    pub steps: u64,
    /// Speed-controlled: steps whose discriminant was negative, so the
    /// compensation was set to 0 (the plain first-order step was taken).
    pub negative_discriminants: u64,
    /// Exact: Newton iterations in all (evaluations beyond the predictor).
    pub newton_iterations: u64,
    /// Exact: iterations that fell back to bisection or bracket expansion.
    pub safeguarded_iterations: u64,
    /// Exact: steps that hit the iteration limit (the best bracketed value
    /// was taken). Never seen in practice; counted so it would show.
    pub unconverged: u64,
    /// Steps solved by the exact method instead: Taylor steps that were not a
    /// positive finite number (C' = 0 at u_i), and speed-controlled steps whose
    /// compensation would have gone back past u_i (u' beyond a corner).
    pub fallbacks: u64,
}

/// One interface, four step rules.
pub trait Interpolator {
    /// Moves `at` from u_i to u_{i+1} for a chord of `step_mm` (> 0) along
    /// `path`; returns [`Advance::End`] when the step reaches the end (the state
    /// is then on the programmed end point).
    fn advance<const D: usize, P: Path<D>>(
        &mut self,
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
    ) -> Advance;

    /// What it has done so far.
    fn stats(&self) -> Stats;

    /// The name used on the command line and in the config.
    fn name(&self) -> &'static str;
}

/// A Taylor step that is not usable (C' = 0 makes it infinite or NaN).
fn usable(du: f64) -> bool {
    du.is_finite() && du > 0.0
}

/// Thesis eq. (8): u_{i+1} = u_i + L / |C'(u_i)|.
#[derive(Debug, Clone, Default)]
pub struct FirstOrder {
    stats: Stats,
    fallback: Exact,
}

impl Interpolator for FirstOrder {
    #[inline]
    fn advance<const D: usize, P: Path<D>>(
        &mut self,
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
    ) -> Advance {
        self.stats.steps += 1;
        let du = step_mm / at.d1.norm();
        if !usable(du) {
            self.stats.fallbacks += 1;
            return self.fallback.advance(path, at, step_mm);
        }
        at.step_to::<2, P>(path, at.u + du)
    }
    fn stats(&self) -> Stats {
        self.stats
    }
    fn name(&self) -> &'static str {
        "first-order"
    }
}

/// Thesis eq. (9): u_{i+1} = u_i + L/|C'| - L² (C'·C'') / (2 |C'|⁴).
#[derive(Debug, Clone, Default)]
pub struct SecondOrder {
    stats: Stats,
    fallback: Exact,
}

impl Interpolator for SecondOrder {
    #[inline]
    fn advance<const D: usize, P: Path<D>>(
        &mut self,
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
    ) -> Advance {
        self.stats.steps += 1;
        let s2 = at.d1.norm_squared();
        let du = step_mm / s2.sqrt() - step_mm * step_mm * at.d1.dot(&at.d2) / (2.0 * s2 * s2);
        if !usable(du) {
            self.stats.fallbacks += 1;
            let r = self.fallback.advance(path, at, step_mm);
            // The next step needs C'' where the fallback left off.
            at.d2 = path.derivs::<3>(at.u, &mut at.cursor)[2];
            return r;
        }
        at.step_to::<3, P>(path, at.u + du)
    }
    fn stats(&self) -> Stats {
        self.stats
    }
    fn name(&self) -> &'static str {
        "second-order"
    }
}

/// Yeh & Hsu's speed-controlled interpolator (thesis section 5.6): the
/// first-order step u' = u_i + L/|C'(u_i)|, compensated by ε so that the
/// linearised chord C(u') + C'(u') ε - C(u_i) has length L.
///
/// With D = C(u') - C(u_i) and C = C'(u'), ε is the small root of
/// |C|² ε² + 2 (D·C) ε + |D|² - L² = 0:
/// ε = (-(D·C) + sqrt(|C|² L² - |C x D|²)) / |C|², where in `D` dimensions
/// |C x D|² = |C|²|D|² - (C·D)². (Thesis eq. (13) prints (DY X' + DX Y')²
/// under the root, a sign typo; eq. (14) has the cross product.) When the
/// discriminant is negative ε is set to 0 and the step is counted in
/// [`Stats::negative_discriminants`].
///
/// ε is computed as (L² - |D|²) / ((D·C) + sqrt(disc)), the same root without
/// the cancellation of -(D·C) + sqrt(disc).
#[derive(Debug, Clone, Default)]
pub struct SpeedControlled {
    stats: Stats,
    fallback: Exact,
}

impl SpeedControlled {
    /// The compensated parameter u' + ε, and whether the discriminant was
    /// negative; evaluates the curve once, at u'.
    #[inline]
    fn compensated<const D: usize, P: Path<D>>(
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
        u1: f64,
    ) -> (f64, bool) {
        let [c, c1] = path.derivs::<2>(u1, &mut at.cursor);
        let d = c - at.point;
        let cc = c1.norm_squared();
        let dc = d.dot(&c1);
        let dd = d.norm_squared();
        let l2 = step_mm * step_mm;
        let cross2 = (cc * dd - dc * dc).max(0.0);
        let disc = cc * l2 - cross2;
        if disc < 0.0 {
            return (u1, true);
        }
        let denom = dc + disc.sqrt();
        let eps = if denom > 0.0 {
            (l2 - dd) / denom
        } else {
            (-dc + disc.sqrt()) / cc
        };
        (u1 + if eps.is_finite() { eps } else { 0.0 }, false)
    }
}

impl Interpolator for SpeedControlled {
    #[inline]
    fn advance<const D: usize, P: Path<D>>(
        &mut self,
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
    ) -> Advance {
        self.stats.steps += 1;
        let du = step_mm / at.d1.norm();
        if !usable(du) {
            self.stats.fallbacks += 1;
            return self.fallback.advance(path, at, step_mm);
        }
        let (u, negative) = Self::compensated(path, at, step_mm, at.u + du);
        if negative {
            self.stats.negative_discriminants += 1;
        }
        if u.is_nan() || u <= at.u {
            // The linearisation at u' does not hold: u' crossed a corner (a
            // C0 knot, as every knot of a degree-1 curve is) and the tangent
            // there points elsewhere, so the root lies behind u_i. Solve the
            // chord exactly for this step instead.
            self.stats.fallbacks += 1;
            return self.fallback.advance(path, at, step_mm);
        }
        at.step_to::<2, P>(path, u)
    }
    fn stats(&self) -> Stats {
        self.stats
    }
    fn name(&self) -> &'static str {
        "speed-controlled"
    }
}

/// Solves |C(u_{i+1}) - C(u_i)| = L for the first u_{i+1} past u_i, to
/// machine precision.
///
/// f(u) = |C(u) - C(u_i)|² - L², f' = 2 (C(u) - C(u_i))·C'(u). Newton inside
/// a bracket [lo, hi] with f(lo) < 0 <= f(hi) (lo starts at u_i; hi is unknown
/// until an iterate overshoots; bisection takes over whenever Newton leaves the
/// bracket or stalls, and the bracket doubles while hi is unknown, so a cusp
/// with C' = 0 is crossed too). The start is the first-order step, corrected
/// by the ratio the previous step found between its solution and its own
/// first-order step (scaled by the step length): where the curve changes
/// slowly from step to step this is within about 1e-6 of the root. Newton
/// converges quadratically: after a correction delta the error is about
/// delta² / (2 h) (h the step in u), so once that is below 1/200 of an ulp of
/// u the corrected value is taken, with one last evaluation (which the next
/// step needs anyway). Two Newton evaluations per step on the thesis curve.
/// If the path's end is within L (f(u_end) <= 0) the step ends on the end
/// point.
#[derive(Debug, Clone, Default)]
pub struct Exact {
    stats: Stats,
    /// Where the last step ended, and how its step in u compared with the
    /// first-order step (ratio - 1, per mm of step length): when the next
    /// step starts there, the first-order step corrected by the same ratio is
    /// a far better start for Newton. Any other start resets it.
    last: Option<(f64, f64)>,
}

/// Iteration limit of [`Exact`]; quadratic convergence needs 2 to 4.
const MAX_ITERATIONS: u32 = 100;

impl Interpolator for Exact {
    #[inline]
    fn advance<const D: usize, P: Path<D>>(
        &mut self,
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
    ) -> Advance {
        self.stats.steps += 1;
        let (u0, end) = (at.u, path.domain().1);
        let p0 = at.point;
        let l2 = step_mm * step_mm;
        let mut cursor = at.cursor;
        let f_of = |u: f64, cursor: &mut Cursor| {
            let [c, c1] = path.derivs::<2>(u, cursor);
            let d = c - p0;
            (d.norm_squared() - l2, 2.0 * d.dot(&c1))
        };
        // f(lo) < 0 <= f(hi); hi = NaN while no iterate has overshot.
        let mut lo = u0;
        let mut hi = f64::NAN;
        let mut end_checked = false;
        let first_order = step_mm / at.d1.norm();
        let corrected = match self.last {
            Some((u_end, excess_per_mm)) if u_end == u0 => {
                first_order * (1.0 + excess_per_mm * step_mm)
            }
            _ => first_order,
        };
        // A cusp (C' = 0) makes the Taylor steps useless: start small and let
        // the bracket grow.
        let mut h = if usable(corrected) {
            corrected
        } else if usable(first_order) {
            first_order
        } else {
            (end - u0) * 1e-6
        };
        let mut u = u0 + h;
        let mut converged = false;
        for _ in 0..MAX_ITERATIONS {
            if u.is_nan() || u >= end {
                if !end_checked {
                    end_checked = true;
                    let (f_end, _) = f_of(end, &mut cursor);
                    if f_end.is_nan() || f_end <= 0.0 {
                        // The end point is within L: the last, partial step.
                        at.cursor = cursor;
                        at.move_to_end(path);
                        return Advance::End;
                    }
                    hi = end;
                }
                self.stats.safeguarded_iterations += 1;
                u = 0.5 * (lo + hi);
            }
            self.stats.newton_iterations += 1;
            h = u - u0;
            let (f, fp) = f_of(u, &mut cursor);
            if f < 0.0 {
                lo = u;
            } else {
                hi = u;
            }
            let next = u - f / fp;
            let within = next >= lo && (hi.is_nan() || next <= hi);
            // After this correction the error is about delta^2 / (2 h):
            // accept it once that is a small fraction of an ulp of u.
            let delta = next - u;
            if f == 0.0 || (within && delta * delta <= 0.005 * f64::EPSILON * u.abs() * h) {
                u = if f == 0.0 { u } else { next };
                converged = true;
                break;
            }
            if within && next > lo && (hi.is_nan() || next < hi) {
                u = next;
            } else {
                self.stats.safeguarded_iterations += 1;
                if hi.is_nan() {
                    // Newton points backwards or nowhere: widen the step.
                    u = u0 + 2.0 * (lo - u0).max(h).max((end - u0) * 1e-12);
                } else {
                    u = 0.5 * (lo + hi);
                    if u <= lo || u >= hi {
                        // The bracket is down to adjacent doubles.
                        u = hi;
                        converged = true;
                        break;
                    }
                }
            }
        }
        if !converged {
            self.stats.unconverged += 1;
            u = if hi.is_nan() { lo } else { hi };
        }
        at.cursor = cursor;
        if u.is_nan() || u <= u0 {
            // Nothing usable (a path that does not move): finish it.
            self.last = None;
            at.move_to_end(path);
            return Advance::End;
        }
        let excess = (u - u0) / first_order - 1.0;
        // Only a sane ratio is worth keeping (not across a cusp).
        self.last = if usable(first_order) && excess.abs() < 0.5 {
            Some((u, excess / step_mm))
        } else {
            None
        };
        at.step_to::<2, P>(path, u)
    }
    fn stats(&self) -> Stats {
        self.stats
    }
    fn name(&self) -> &'static str {
        "exact"
    }
}

/// The four interpolators behind one type, chosen at run time (by the
/// configuration or `--interp`) and still dispatched statically per step.
#[derive(Debug, Clone)]
pub enum AnyInterpolator {
    FirstOrder(FirstOrder),
    SecondOrder(SecondOrder),
    SpeedControlled(SpeedControlled),
    Exact(Exact),
}

impl AnyInterpolator {
    pub fn new(kind: kerf_config::Interpolator) -> Self {
        use kerf_config::Interpolator as K;
        match kind {
            K::FirstOrder => Self::FirstOrder(FirstOrder::default()),
            K::SecondOrder => Self::SecondOrder(SecondOrder::default()),
            K::SpeedControlled => Self::SpeedControlled(SpeedControlled::default()),
            K::Exact => Self::Exact(Exact::default()),
        }
    }
}

impl Interpolator for AnyInterpolator {
    #[inline]
    fn advance<const D: usize, P: Path<D>>(
        &mut self,
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
    ) -> Advance {
        match self {
            Self::FirstOrder(i) => i.advance(path, at, step_mm),
            Self::SecondOrder(i) => i.advance(path, at, step_mm),
            Self::SpeedControlled(i) => i.advance(path, at, step_mm),
            Self::Exact(i) => i.advance(path, at, step_mm),
        }
    }
    fn stats(&self) -> Stats {
        match self {
            Self::FirstOrder(i) => i.stats(),
            Self::SecondOrder(i) => i.stats(),
            Self::SpeedControlled(i) => i.stats(),
            Self::Exact(i) => i.stats(),
        }
    }
    fn name(&self) -> &'static str {
        match self {
            Self::FirstOrder(i) => i.name(),
            Self::SecondOrder(i) => i.name(),
            Self::SpeedControlled(i) => i.name(),
            Self::Exact(i) => i.name(),
        }
    }
}
