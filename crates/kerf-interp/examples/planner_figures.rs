//! The planner's figures for docs/planner.md: cycle time of the thesis curve
//! against the time-optimal bound, and the margin on every limit, as NURBS and
//! as a 1 um chord approximation in G1 segments, measured on the samples.
//!
//! cargo run --release -p kerf-interp --example planner_figures

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, MoveKind, parse_line_into};
use kerf_geom::{Cursor, Path, Point};
use kerf_interp::{AnyInterpolator, PlannedItem, PlannedSampler, metrics};

type P3 = Point<3>;

fn config(v: f64, a: f64, j: f64) -> Config {
    let mut c = Config::builtin();
    for axis in &mut c.axes {
        axis.max_velocity_mm_s = v;
        axis.max_accel_mm_s2 = a;
        axis.max_jerk_mm_s3 = j;
        axis.travel_mm = [-1000.0, 1000.0];
    }
    c
}

fn moves(text: &str) -> Vec<Move> {
    let mut interp = Interpreter::new(Default::default());
    let mut block = Block::default();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        parse_line_into((i + 1) as u32, line.as_bytes(), &mut block).expect("parses");
        interp.block(&block, &mut out).expect("interprets");
    }
    out
}

fn run(config: &Config, program: Vec<Move>) -> (Vec<P3>, f64) {
    let mut s = PlannedSampler::<3, _>::new(
        config,
        P3::zeros(),
        AnyInterpolator::new(config.interpolator),
    )
    .expect("config")
    // The figures are measured on the samples below; the checker runs too.
    .with_verify(true);
    for m in program {
        s.push(m).expect("plans");
    }
    s.flush();
    let mut p = Vec::new();
    while let Some(item) = s.next_item().expect("the samples keep every limit") {
        if let PlannedItem::Sample(x) = item {
            p.push(x.position);
        }
    }
    // The chord error measured on the curve by the checker.
    let chord = s.verifier().map_or(f64::NAN, |v| v.peaks().chord_mm);
    (p, chord)
}

fn main() {
    let thesis = include_str!("../../../programs/thesis-nurbs.nc");
    let curve = moves(thesis)
        .into_iter()
        .find_map(|m| match m.kind {
            MoveKind::Nurbs { geometry, .. } => Some(geometry.curve),
            _ => None,
        })
        .expect("the thesis program has a NURBS");
    let polyline = |feed_mm_min: f64| {
        let mut text = format!("G21 G90 G17 G64\nG1 X0 Y0 F{feed_mm_min}\n");
        let mut c = Cursor::default();
        let params = kerf_geom::chords::chord_params(&curve, 1e-3);
        for &u in &params[1..] {
            let p = curve.point(u, &mut c);
            text.push_str(&format!("X{:.6} Y{:.6}\n", p[0], p[1]));
        }
        (text, params.len() - 1)
    };
    println!(
        "| program | per-axis V, A, J | F | cycle time | / TOPP-RA bound | peak v / V | peak a / A | peak j / J | chord error |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for (v, a, bound) in [(200.0, 2000.0, 6.5522), (500.0, 5000.0, 2.8502)] {
        for j in [1e7, 50_000.0] {
            let c = config(v, a, j);
            let feed = format!("F{}", v * 60.0);
            let nurbs = thesis.replace("F12000.", &feed);
            let (g1, segments) = polyline(v * 60.0);
            for (name, program) in [
                ("thesis NURBS".to_string(), nurbs),
                (format!("thesis as {segments} G1 (1 um)"), g1),
            ] {
                let (p, chord) = run(&c, moves(&program));
                let time = (p.len() - 1) as f64 * c.period_s;
                let peaks = metrics::fd_peaks(&p, c.period_s);
                let worst = |q: usize, lim: f64| {
                    peaks.iter().map(|(pk, _)| pk[q] / lim).fold(0.0, f64::max)
                };
                println!(
                    "| {name} | {v}, {a}, {j} | {v} | {time:.3} s | {:.4} | {:.4} | {:.4} | {:.4} | {:.3} um |",
                    time / bound,
                    worst(0, v),
                    worst(1, a),
                    worst(2, j),
                    chord * 1e3
                );
            }
        }
    }
}
