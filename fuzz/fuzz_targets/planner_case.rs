//! A planner case from bytes, and what must hold for it.
//!
//! The bytes choose a machine (per-axis velocity, acceleration and jerk over
//! decades, chord and corner tolerances, a sample period from 10 us to
//! 100 ms) and a program of canonical moves chained end to start: rapids,
//! lines (tiny and long), arcs and helices (radius from 0.1 um to 100 mm, any
//! sweep), NURBS of degree 1 to 5 with random knots and multiplicities and
//! weights over many decades, dwells, exact stops and blends with random
//! tolerances. The program runs through the planner and the exact
//! interpolator with the sample stream's checker on (`kerf_interp::verify`),
//! and must:
//!
//! - never break the checker (per-axis velocity, acceleration, jerk of the
//!   samples; chord error measured on the curve; distance to the programmed
//!   path; rest at both ends, exactly on the program's end);
//! - finish within a bound of periods: 20 times the time the program takes
//!   at its feeds (length over the lower of the feed and the slowest axis),
//!   plus a stop's worth for every move and every knot span, plus the dwells.
//!
//! Moves the converter refuses (a curve kerf does not accept, a feed below
//! the slowest it plans) are left out, as kerf refuses them before motion.
//!
//! Shared by the cargo-fuzz target `planner` and the fixed-seed replay
//! `crates/kerf-interp/tests/planner_fuzz.rs` (CI).

#![allow(dead_code)]

use kerf_config::{Config, Interpolator as InterpKind};
use kerf_gcode::canonical::{
    ArcMove, Linear, Move, MoveKind, NurbsDialect, NurbsMove, PathControl, Plane, Position,
};
use kerf_geom::{Nurbs, Path, Point};
use kerf_interp::{AnyInterpolator, MoveConverter, PlannedItem, PlannedSampler, SegmentKind};

type P3 = Point<3>;

/// Reads numbers from the bytes; past the end, zeros.
pub struct Bytes<'a> {
    data: &'a [u8],
    at: usize,
}

impl<'a> Bytes<'a> {
    pub fn new(data: &'a [u8]) -> Self {
        Self { data, at: 0 }
    }
    fn u8(&mut self) -> u8 {
        let b = self.data.get(self.at).copied().unwrap_or(0);
        self.at += 1;
        b
    }
    fn exhausted(&self) -> bool {
        self.at >= self.data.len()
    }
    /// Uniform in [0, 1].
    fn unit(&mut self) -> f64 {
        let v = u16::from_le_bytes([self.u8(), self.u8()]);
        f64::from(v) / 65535.0
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
    /// Log-uniform in [lo, hi] (clamped: exp(ln hi) may round above hi, and
    /// a period of 0.10000000000000006 s is refused as out of range).
    fn log(&mut self, lo: f64, hi: f64) -> f64 {
        (lo.ln() + (hi.ln() - lo.ln()) * self.unit())
            .exp()
            .clamp(lo, hi)
    }
    fn pick(&mut self, n: usize) -> usize {
        usize::from(self.u8()) % n.max(1)
    }
    /// True with probability about p.
    fn chance(&mut self, p: f64) -> bool {
        f64::from(self.u8()) < p * 256.0
    }
    fn sign(&mut self) -> f64 {
        if self.chance(0.5) { 1.0 } else { -1.0 }
    }
}

/// A case: the machine and the program.
#[derive(Debug, Clone)]
pub struct Case {
    pub config: Config,
    pub moves: Vec<Move>,
    /// The periods the bound allows.
    pub bound_periods: u64,
}

/// Generator steps a case may take before it is left out (it would make the
/// fuzzer slow, not find more).
const MAX_STEPS: f64 = 40_000.0;

fn machine(b: &mut Bytes) -> Config {
    let mut c = Config::builtin();
    c.period_s = if b.chance(0.5) {
        [1e-3, 2e-3, 5e-4, 1e-4, 4e-3, 1e-2, 0.05, 0.1][b.pick(8)]
    } else {
        b.log(1e-5, 0.1)
    };
    let same = b.chance(0.4);
    let (v0, a0, j0) = (b.log(1.0, 1000.0), b.log(10.0, 1e5), b.log(100.0, 1e8));
    for axis in &mut c.axes {
        if same {
            axis.max_velocity_mm_s = v0;
            axis.max_accel_mm_s2 = a0;
            axis.max_jerk_mm_s3 = j0;
        } else {
            axis.max_velocity_mm_s = b.log(1.0, 1000.0);
            axis.max_accel_mm_s2 = b.log(10.0, 1e5);
            axis.max_jerk_mm_s3 = b.log(100.0, 1e8);
        }
        axis.travel_mm = [-1e6, 1e6];
    }
    c.chord_tolerance_mm = if b.chance(0.5) {
        0.001
    } else {
        b.log(1e-5, 0.1)
    };
    c.corner_tolerance_mm = if b.chance(0.2) { 0.0 } else { b.log(1e-4, 1.0) };
    c.interpolator = InterpKind::Exact;
    c.lookahead_moves = [2000, 1, 2, 5][b.pick(4)];
    c
}

fn path_control(b: &mut Bytes) -> PathControl {
    match b.pick(8) {
        0 => PathControl::ExactStop,
        // G64 P (and Q): the smoother's tolerances over many decades.
        1 | 2 => PathControl::Blend {
            tolerance_mm: Some(b.log(1e-4, 1.0)),
            naive_cam_mm: b.chance(0.3).then(|| b.log(1e-4, 1.0)),
        },
        _ => PathControl::Blend {
            tolerance_mm: None,
            naive_cam_mm: None,
        },
    }
}

fn feed(b: &mut Bytes) -> f64 {
    if b.chance(0.05) {
        b.log(1e-5, 1e-2)
    } else {
        b.log(0.05, 1000.0)
    }
}

fn position(p: &P3) -> Position {
    let mut out = Position::default();
    out.0[..3].copy_from_slice(p.as_slice());
    out
}

fn offset(b: &mut Bytes, scale: f64) -> P3 {
    let mut d = P3::zeros();
    for i in 0..3 {
        if !b.chance(0.25) {
            d[i] = b.sign() * scale * b.unit();
        }
    }
    d
}

fn arc(b: &mut Bytes, from: &P3) -> (MoveKind, P3) {
    let (plane, axes) = match b.pick(3) {
        0 => (Plane::XY, [0usize, 1, 2]),
        1 => (Plane::ZX, [2, 0, 1]),
        _ => (Plane::YZ, [1, 2, 0]),
    };
    let r = b.log(1e-4, 100.0);
    let phi = b.range(0.0, std::f64::consts::TAU);
    let mut center = [from[0], from[1], from[2]];
    center[axes[0]] = from[axes[0]] - r * phi.cos();
    center[axes[1]] = from[axes[1]] - r * phi.sin();
    let sweep = if b.chance(0.1) {
        0.0
    } else {
        b.range(-std::f64::consts::TAU, std::f64::consts::TAU)
    };
    let mut to = *from;
    to[axes[0]] = center[axes[0]] + r * (phi + sweep).cos();
    to[axes[1]] = center[axes[1]] + r * (phi + sweep).sin();
    if b.chance(0.4) {
        to[axes[2]] += b.sign() * b.log(1e-4, 10.0);
    }
    let clockwise = sweep < 0.0;
    let geometry = ArcMove {
        from: position(from),
        to: position(&to),
        center,
        plane,
        clockwise,
        extra_turns: if b.chance(0.05) { 1 } else { 0 },
    };
    (
        MoveKind::Arc {
            geometry,
            feed_mm_s: feed(b),
            path: path_control(b),
        },
        to,
    )
}

fn nurbs(b: &mut Bytes, from: &P3) -> Option<(MoveKind, P3)> {
    let degree = 1 + b.pick(5);
    let n = degree + 1 + b.pick(7);
    let scale = b.log(1e-3, 50.0);
    let mut points = vec![*from];
    for _ in 1..n {
        let last = *points.last().unwrap_or(from);
        let step = if b.chance(0.08) {
            // A repeated or nearly repeated control point.
            offset(b, scale * 1e-9)
        } else {
            offset(b, scale)
        };
        points.push(last + step);
    }
    let extreme = b.chance(0.1);
    let weights = (0..n)
        .map(|_| {
            if extreme {
                b.log(1e-8, 1e14)
            } else if b.chance(0.5) {
                1.0
            } else {
                b.log(0.01, 100.0)
            }
        })
        .collect();
    let knot_scale = b.log(1e-3, 1e3);
    let knot_base = if b.chance(0.3) {
        b.range(-100.0, 100.0)
    } else {
        0.0
    };
    let mut knots = vec![knot_base; degree + 1];
    let mut k = knot_base;
    let mut run = 0;
    for _ in 0..n - degree - 1 {
        // Repeated knots up to the degree (a C0 joint at full multiplicity).
        if run + 1 < degree && b.chance(0.25) {
            run += 1;
        } else {
            k += knot_scale * b.log(1e-3, 1.0);
            run = 0;
        }
        knots.push(k);
    }
    k += knot_scale * b.log(1e-3, 1.0);
    knots.extend(std::iter::repeat_n(k, degree + 1));
    let curve = Nurbs::new(degree, points.clone(), weights, knots).ok()?;
    let to = curve.end();
    Some((
        MoveKind::Nurbs {
            geometry: Box::new(NurbsMove {
                from: position(from),
                to: position(&to),
                curve,
                dialect: NurbsDialect::FanucG062,
            }),
            feed_mm_s: feed(b),
            path: path_control(b),
        },
        to,
    ))
}

/// The case the bytes describe, or `None` if it would take too long to be
/// worth fuzzing.
pub fn case(data: &[u8]) -> Option<Case> {
    let mut b = Bytes::new(data);
    let config = machine(&mut b);
    let conv = MoveConverter::<3>::from_config(&config).ok()?;
    let count = 1 + b.pick(8);
    let mut moves = Vec::new();
    let mut at = P3::zeros();
    let v_min = config
        .axes
        .iter()
        .map(|a| a.max_velocity_mm_s)
        .fold(f64::INFINITY, f64::min);
    let a_min = config
        .axes
        .iter()
        .map(|a| a.max_accel_mm_s2)
        .fold(f64::INFINITY, f64::min);
    let j_min = config
        .axes
        .iter()
        .map(|a| a.max_jerk_mm_s3)
        .fold(f64::INFINITY, f64::min);
    // A stop from the slowest axis' top speed, jerk-limited, and back.
    let t_stop = 2.0 * (v_min / a_min + 2.0 * a_min / j_min + 2.0 * (v_min / j_min).sqrt());
    let mut time_s = 0.0;
    let mut stops = 0.0;
    for line in 1..=count as u32 {
        if b.exhausted() && !moves.is_empty() {
            break;
        }
        let (kind, to) = match b.pick(10) {
            0 => {
                let scale = b.log(1e-6, 100.0);
                let to = at + offset(&mut b, scale);
                (
                    MoveKind::Rapid(Linear {
                        from: position(&at),
                        to: position(&to),
                    }),
                    to,
                )
            }
            1 | 2 => {
                let scale = b.log(1e-6, 100.0);
                let to = at + offset(&mut b, scale);
                (
                    MoveKind::Line {
                        geometry: Linear {
                            from: position(&at),
                            to: position(&to),
                        },
                        feed_mm_s: feed(&mut b),
                        path: path_control(&mut b),
                    },
                    to,
                )
            }
            3 | 4 => arc(&mut b, &at),
            5 => (
                MoveKind::Dwell {
                    seconds: b.log(1e-5, 0.05),
                },
                at,
            ),
            _ => match nurbs(&mut b, &at) {
                Some(x) => x,
                None => continue,
            },
        };
        let mv = Move { line, kind };
        // What kerf refuses before motion is left out here.
        let Ok(segment) = conv.convert(&mv) else {
            continue;
        };
        match segment.map(|s| s.kind) {
            Some(SegmentKind::Motion(m)) => {
                let length = m.path.length();
                if !length.is_finite() {
                    continue;
                }
                time_s += length / m.feed_mm_s.min(v_min);
                stops += 1.0;
                if let kerf_geom::Geometry::Nurbs(c) = &m.path {
                    stops += (c.points().len() - c.degree()) as f64;
                }
            }
            Some(SegmentKind::Dwell { seconds }) => time_s += seconds,
            None => {}
        }
        moves.push(mv);
        at = to;
    }
    if moves.is_empty() {
        return None;
    }
    let ts = config.period_s;
    let step_s = ts.min(1e-3);
    let est_s = time_s + stops * t_stop;
    let steps = est_s / step_s;
    if steps.is_nan() || steps > MAX_STEPS {
        return None;
    }
    let bound_periods = (20.0 * est_s / ts).ceil() as u64 + 100 * (stops as u64 + 1) + 1000;
    Some(Case {
        config,
        moves,
        bound_periods,
    })
}

/// What a case did.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    pub periods: u64,
    pub bound_periods: u64,
}

/// Runs a case; `Err` describes what broke (the fuzz target panics with it).
pub fn run(case: &Case) -> Result<Outcome, String> {
    let config = &case.config;
    let mut s = PlannedSampler::<3, _>::new(
        config,
        P3::zeros(),
        AnyInterpolator::new(config.interpolator),
    )
    .map_err(|e| format!("the sampler: {e}"))?
    .with_verify(true);
    let mut periods = 0u64;
    let bound = case.bound_periods;
    let step =
        |s: &mut PlannedSampler<3, AnyInterpolator>, periods: &mut u64| -> Result<bool, String> {
            match s.next_item() {
                Ok(Some(PlannedItem::Sample(_))) => {
                    *periods += 1;
                    if *periods > bound {
                        return Err(format!(
                            "did not finish within {bound} periods (at s = {} mm, {:?})",
                            s.planner().generator().motion().s_mm,
                            s.planner().generator().stats()
                        ));
                    }
                    Ok(true)
                }
                Ok(Some(PlannedItem::Action { .. })) => Ok(true),
                Ok(None) => Ok(false),
                Err(e) => Err(e.to_string()),
            }
        };
    for mv in &case.moves {
        s.push(mv.clone()).map_err(|e| format!("push: {e}"))?;
        while s.planner().pieces_ahead() > config.lookahead_moves {
            if !step(&mut s, &mut periods)? {
                break;
            }
        }
    }
    s.flush();
    while step(&mut s, &mut periods)? {}
    Ok(Outcome {
        periods,
        bound_periods: bound,
    })
}
