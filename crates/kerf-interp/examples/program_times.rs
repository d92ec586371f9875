//! Program times of the planner's reference programs, measured on the samples
//! (number of periods), with the checker off so a breach does not stop the
//! run: the thesis NURBS at two jerk limits, the thesis curve as 673 G1 chords,
//! and the CAM fixtures of `tests/smoothing/` on the shipped machine. Peak
//! finite differences over the limits are printed beside (worst axis).
//! Used to compare planner changes (issue 11): not a timing, a plan's length.
//!
//! cargo run --release -p kerf-interp --example program_times [FILTER]

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, MoveKind, parse_line_into};
use kerf_geom::{Cursor, Path, Point};
use kerf_interp::{AnyInterpolator, PlannedItem, PlannedSampler, metrics};

type P3 = Point<3>;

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

fn machine() -> Config {
    let mut c = Config::builtin();
    for axis in &mut c.axes {
        axis.travel_mm = [-1000.0, 1000.0];
    }
    c
}

fn with_limits(v: f64, a: f64, j: f64) -> Config {
    let mut c = machine();
    for axis in &mut c.axes {
        axis.max_velocity_mm_s = v;
        axis.max_accel_mm_s2 = a;
        axis.max_jerk_mm_s3 = j;
    }
    c
}

fn run(config: &Config, program: Vec<Move>) -> Vec<P3> {
    let mut s = PlannedSampler::<3, _>::new(
        config,
        P3::zeros(),
        AnyInterpolator::new(config.interpolator),
    )
    .expect("config")
    .with_verify(false);
    let mut p = Vec::new();
    let mut take = |item: Option<PlannedItem<3>>| {
        if let Some(PlannedItem::Sample(x)) = item {
            p.push(x.position);
        }
    };
    for m in program {
        s.push(m).expect("plans");
        while s.planner().pieces_ahead() > config.lookahead_moves {
            take(s.next_item().expect("samples"));
        }
    }
    s.flush();
    while let Some(item) = s.next_item().expect("samples") {
        take(Some(item));
    }
    p
}

fn main() {
    let filter = std::env::args().nth(1).unwrap_or_default();
    let thesis = include_str!("../../../programs/thesis-nurbs.nc");
    let curve = moves(thesis)
        .into_iter()
        .find_map(|m| match m.kind {
            MoveKind::Nurbs { geometry, .. } => Some(geometry.curve),
            _ => None,
        })
        .expect("the thesis program has a NURBS");
    let chords = {
        let mut text = String::from("G21 G90 G17 G64\nG1 X0 Y0 F12000\n");
        let mut c = Cursor::default();
        for &u in &kerf_geom::chords::chord_params(&curve, 1e-3)[1..] {
            let p = curve.point(u, &mut c);
            text.push_str(&format!("X{:.6} Y{:.6}\n", p[0], p[1]));
        }
        text
    };
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/smoothing/");
    let fixture = |f: &str| std::fs::read_to_string(format!("{dir}{f}")).expect("fixture");
    let mut cases: Vec<(String, Config, String)> = vec![
        (
            "thesis NURBS, J 1e7".into(),
            with_limits(200.0, 2000.0, 1e7),
            thesis.to_string(),
        ),
        (
            "thesis NURBS, shipped".into(),
            machine(),
            thesis.to_string(),
        ),
        ("thesis as 673 G1, shipped".into(), machine(), chords),
    ];
    for f in [
        "spiral_chords.ngc",
        "random_short.ngc",
        "raster.ngc",
        "corners.ngc",
        "zigzag.ngc",
        "feeds.ngc",
    ] {
        cases.push((f.into(), machine(), fixture(f)));
    }
    println!("| program | time | peak v/V | peak a/A | peak j/J |");
    println!("|---|---|---|---|---|");
    for (name, c, text) in cases {
        if !name.contains(&filter) {
            continue;
        }
        let p = run(&c, moves(&text));
        let peaks = metrics::fd_peaks(&p, c.period_s);
        let worst = |q: usize| {
            peaks
                .iter()
                .zip(&c.axes)
                .map(|((pk, _), ax)| {
                    pk[q] / [ax.max_velocity_mm_s, ax.max_accel_mm_s2, ax.max_jerk_mm_s3][q]
                })
                .fold(0.0, f64::max)
        };
        println!(
            "| {name} | {:.3} s | {:.4} | {:.4} | {:.4} |",
            (p.len() - 1) as f64 * c.period_s,
            worst(0),
            worst(1),
            worst(2)
        );
    }
}
