//! How checking and planning one NURBS scale with its control points (issue
//! 11: a curve of 100 000 points took 101 s to check, quadratic).
//!
//! `cargo run --release -p kerf-interp --example scaling [MAX_POINTS]`
//!
//! For a degree-2 Fanuc G06.2 curve of n control points (a wave, 0.5 mm
//! between points), and as the peer in the same run the same points as n G1
//! lines: the time to parse and interpret the program (what `kerf check` and
//! the validation of `kerf run` do), and for the curve the time to describe it
//! to the planner (its nodes and the envelope), per control point. Linear
//! work shows as a flat time per point.

use std::time::Instant;

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, parse_line_into};
use kerf_geom::Point;
use kerf_interp::{AnyInterpolator, PlannedSampler};

fn points(n: usize) -> impl Iterator<Item = (f64, f64)> {
    (0..n).map(|i| {
        let x = i as f64 * 0.5;
        (x, 5.0 * (x * 0.05).sin())
    })
}

fn nurbs_program(n: usize) -> String {
    let mut t = String::from("G21 G90 G17\nG0 X0 Y0\n");
    let knot = |i: usize| i.saturating_sub(2).min(n - 2);
    for (i, (x, y)) in points(n).enumerate() {
        if i == 0 {
            t.push_str(&format!("G06.2 P3 K0 X{x:.4} Y{y:.4} R1 F600\n"));
        } else {
            t.push_str(&format!("K{} X{x:.4} Y{y:.4} R1\n", knot(i)));
        }
    }
    for _ in 0..3 {
        t.push_str(&format!("K{}\n", n - 2));
    }
    t.push_str("M2\n");
    t
}

fn lines_program(n: usize) -> String {
    let mut t = String::from("G21 G90 G17\nG0 X0 Y0\nG1 F600\n");
    for (x, y) in points(n) {
        t.push_str(&format!("X{x:.4} Y{y:.4}\n"));
    }
    t.push_str("M2\n");
    t
}

/// Parses and interprets `text`; the moves and the seconds it took.
fn interpret(text: &str) -> (Vec<Move>, f64) {
    let start = Instant::now();
    let mut interp = Interpreter::new(Default::default());
    let mut block = Block::default();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        parse_line_into((i + 1) as u32, line.as_bytes(), &mut block).expect("parses");
        interp.block(&block, &mut out).expect("interprets");
    }
    interp.finish().expect("complete");
    (out, start.elapsed().as_secs_f64())
}

fn main() {
    let max: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1_000_000);
    let config = Config::builtin();
    println!(
        "| control points | check NURBS | check as G1 (peer) | plan NURBS (nodes, envelope) |"
    );
    println!("|---|---|---|---|");
    let mut n = 10_000;
    while n <= max {
        let (moves, t_check) = interpret(&nurbs_program(n));
        let (_, t_lines) = interpret(&lines_program(n));
        let start = Instant::now();
        let mut s = PlannedSampler::<3, _>::new(
            &config,
            Point::zeros(),
            AnyInterpolator::new(config.interpolator),
        )
        .expect("config");
        for m in moves {
            s.push(m).expect("plans");
        }
        s.flush();
        s.planner_mut().refresh();
        let t_plan = start.elapsed().as_secs_f64();
        let us = |t: f64| t * 1e6 / n as f64;
        println!(
            "| {n} | {t_check:.3} s ({:.2} us/point) | {t_lines:.3} s ({:.2} us/point) | {t_plan:.3} s ({:.2} us/point) |",
            us(t_check),
            us(t_lines),
            us(t_plan)
        );
        n *= 10;
    }
}
