//! Prints the reproduced reference table and the two findings about the
//! thesis (docs/accuracy.md quotes this output):
//!
//! 1. eq. (13) copied literally, with (DY X' + DX Y')² under the root where
//!    the cross product (DX Y' - DY X')² belongs;
//! 2. the +-5e-12 mm/s of section 6.6, which is the speed of the linearised
//!    point C(u') + C'(u') eps, not of the curve point C(u' + eps).
//!
//! `cargo run --release -p kerf-interp --example thesis_findings`
//! (tests/thesis_findings.rs checks the same figures).

use kerf_config::Interpolator as Kind;
use kerf_geom::{Cursor, Geometry, Nurbs, Path, Point};
use kerf_interp::{
    Advance, AnyInterpolator, ConstantFeed, Interpolator, Motion, Sampler, Segment, SegmentKind,
    State, Stats,
};

type P3 = Point<3>;

pub fn thesis(weights: [f64; 7]) -> Nurbs<3> {
    kerf_geom::reference::thesis(weights)
}

pub const WEIGHTS: [f64; 7] = [1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0];

/// Speeds of every interval but the last, and the sample count.
pub fn speeds<T: Interpolator>(
    curve: &Nurbs<3>,
    interp: T,
    period_s: f64,
    feed: f64,
) -> (Vec<f64>, usize, Stats) {
    let motion = Motion {
        path: Geometry::Nurbs(curve.clone()),
        feed_mm_s: feed,
        rapid: false,
    };
    let segment = Segment {
        line: 1,
        kind: SegmentKind::Motion(motion),
    };
    let mut s = Sampler::new(
        P3::zeros(),
        std::iter::once(segment),
        interp,
        ConstantFeed::new(period_s),
        period_s,
    );
    let pts: Vec<_> = s.by_ref().map(|x| x.position).collect();
    let v = pts
        .windows(2)
        .take(pts.len() - 2)
        .map(|w| (w[1] - w[0]).norm() / period_s)
        .collect();
    (v, pts.len(), s.interpolator().stats())
}

pub fn max_dev(v: &[f64], feed: f64) -> f64 {
    v.iter().map(|x| (x - feed).abs()).fold(0.0, f64::max)
}

/// Thesis eq. (13) as printed: (DY X' + DX Y')² under the root.
#[derive(Default)]
pub struct Eq13Literal {
    stats: Stats,
}

impl Interpolator for Eq13Literal {
    fn advance<const D: usize, P: Path<D>>(
        &mut self,
        path: &P,
        at: &mut State<D>,
        step_mm: f64,
    ) -> Advance {
        self.stats.steps += 1;
        let u1 = at.u + step_mm / at.d1.norm();
        let [c, c1] = path.derivs::<2>(u1, &mut at.cursor);
        let d = c - at.point;
        let (dx, dy, xp, yp) = (d[0], d[1], c1[0], c1[1]);
        let cc = xp * xp + yp * yp;
        let disc = cc * step_mm * step_mm - (dy * xp + dx * yp).powi(2);
        let eps = if disc < 0.0 {
            self.stats.negative_discriminants += 1;
            0.0
        } else {
            (-(dx * xp + dy * yp) + disc.sqrt()) / cc
        };
        let u = u1 + eps;
        let end = path.domain().1;
        if u >= end {
            at.u = end;
            at.point = path.end();
            return Advance::End;
        }
        let [p, d1] = path.derivs::<2>(u, &mut at.cursor);
        (at.u, at.point, at.d1) = (u, p, d1);
        Advance::Moved
    }
    fn stats(&self) -> Stats {
        self.stats
    }
    fn name(&self) -> &'static str {
        "eq13-literal"
    }
}

/// Speed-controlled steps, measuring the linearised point C(u') + C'(u') eps
/// against the previous one (what the thesis' +-5e-12 measures).
pub fn linearised_speed_dev(curve: &Nurbs<3>, period_s: f64, feed: f64) -> f64 {
    let l = feed * period_s;
    let mut cursor = Cursor::new();
    let (mut u, mut p) = (0.0, curve.start());
    let mut dev = 0.0f64;
    loop {
        let [_, d1] = curve.derivs::<2>(u, &mut cursor);
        let u1 = u + l / d1.norm();
        let [c, c1] = curve.derivs::<2>(u1, &mut cursor);
        let d = c - p;
        let cc = c1.norm_squared();
        let disc = cc * l * l - (cc * d.norm_squared() - d.dot(&c1).powi(2));
        let eps = (-d.dot(&c1) + disc.max(0.0).sqrt()) / cc;
        if u1 + eps >= 1.0 {
            return dev;
        }
        let linear = c + c1 * eps;
        dev = dev.max(((linear - p).norm() / period_s - feed).abs());
        u = u1 + eps;
        p = curve.derivs::<1>(u, &mut cursor)[0];
    }
}

/// Second-order steps at 2 ms, 200 mm/s: max |v - F| over all steps and over
/// the steps that do not straddle a knot (C'' jumps at the knots of this
/// degree-2 curve, and a Taylor step across one uses the wrong span's C'').
pub fn second_order_off_knots(curve: &Nurbs<3>) -> (f64, f64) {
    let (period_s, feed) = (0.002, 200.0);
    let mut interp = kerf_interp::SecondOrder::default();
    let mut at = State::at_start(curve);
    let (mut all, mut off) = (0.0f64, 0.0f64);
    loop {
        let (u0, p0) = (at.u, at.point);
        if interp.advance(curve, &mut at, feed * period_s) == Advance::End {
            return (all, off);
        }
        let dev = ((at.point - p0).norm() / period_s - feed).abs();
        all = all.max(dev);
        if ![0.25, 0.5, 0.75].iter().any(|&k| u0 < k && k <= at.u) {
            off = off.max(dev);
        }
    }
}

fn main() {
    println!("max |v - F| (mm/s), chord speed, last partial step left out\n");
    println!("| Ts, F | samples | first | second | speed-controlled | exact |");
    println!("|---|---|---|---|---|---|");
    for (period_s, feed, uniform) in [
        (0.002, 200.0, false),
        (0.003, 200.0, false),
        (0.001, 200.0, false),
        (0.002, 100.0, false),
        (0.002, 400.0, false),
        (0.002, 200.0, true),
    ] {
        let curve = thesis(if uniform { [1.0; 7] } else { WEIGHTS });
        let label = format!(
            "{} ms, {feed}{}",
            period_s * 1e3,
            if uniform { ", weights all 1" } else { "" }
        );
        let mut cells = Vec::new();
        let mut count = 0;
        for kind in Kind::ALL {
            let (v, n, stats) = speeds(&curve, AnyInterpolator::new(kind), period_s, feed);
            count = n;
            let neg = if stats.negative_discriminants > 0 {
                format!(" ({} neg. disc.)", stats.negative_discriminants)
            } else {
                String::new()
            };
            cells.push(format!("{:.4e}{neg}", max_dev(&v, feed)));
        }
        println!("| {label} | {count} | {} |", cells.join(" | "));
    }
    let curve = thesis(WEIGHTS);
    println!("\nThesis eq. (13) copied literally, 2 ms:");
    for feed in [200.0, 400.0] {
        let (v, _, stats) = speeds(&curve, Eq13Literal::default(), 0.002, feed);
        let min = v.iter().copied().fold(f64::INFINITY, f64::min);
        println!(
            "  F = {feed}: {} negative discriminants in {} steps, speed {:.3} .. {:.3} mm/s, max |v - F| {:.3}",
            stats.negative_discriminants,
            stats.steps,
            min,
            v.iter().copied().fold(0.0, f64::max),
            max_dev(&v, feed)
        );
    }
    println!("With the cross product (kerf's speed-controlled):");
    for feed in [200.0, 1000.0, 5000.0] {
        let (_, _, stats) = speeds(
            &curve,
            AnyInterpolator::new(Kind::SpeedControlled),
            0.002,
            feed,
        );
        println!(
            "  F = {feed}: {} negative discriminants in {} steps",
            stats.negative_discriminants, stats.steps
        );
    }
    let (all, off) = second_order_off_knots(&curve);
    println!(
        "\nSecond-order, 2 ms, 200 mm/s: max |v - F| = {all:.4} mm/s over all steps, {off:.4} mm/s off the knot-straddling steps"
    );
    println!("\nSpeed-controlled, 2 ms, 200 mm/s:");
    println!(
        "  speed of the linearised points C(u') + C'(u') eps: max |v - F| = {:.3e} mm/s",
        linearised_speed_dev(&curve, 0.002, 200.0)
    );
    let (v, _, _) = speeds(
        &curve,
        AnyInterpolator::new(Kind::SpeedControlled),
        0.002,
        200.0,
    );
    println!(
        "  speed of the curve points C(u' + eps):              max |v - F| = {:.3e} mm/s",
        max_dev(&v, 200.0)
    );
}
