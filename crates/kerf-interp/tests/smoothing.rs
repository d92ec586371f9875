//! The path smoother end to end: CAM-style part programs of short G1 moves
//! (fixtures in `tests/smoothing/`, the benchmark programs of
//! `kerf_geom::reference`, random polylines) through the interpreter, the
//! smoother, the planner and the exact interpolator, on the shipped machine,
//! checked on the samples themselves:
//!
//! - every axis' velocity, acceleration and jerk by finite differences
//!   within the limits plus 0.2% (as `tests/planned.rs` checks them);
//! - every period's chord error within the chord tolerance plus 1%;
//! - at rest at both ends, the last sample exactly the last programmed point;
//! - every sample within the path tolerance plus the chord tolerance of the
//!   programmed polyline (the corner tolerance where it is larger: real
//!   corners are blended by the planner);
//! - the source line of every sample names the programmed segment the
//!   sample is on, within twice the tolerance (or the one before it: a corner
//!   blend is named after the move it leads into), and lines never go
//!   backwards.

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, MoveKind, parse_line_into};
use kerf_geom::{Point, reference};
use kerf_interp::{AnyInterpolator, PlannedItem, PlannedSampler, metrics};

type P3 = Point<3>;

fn moves(text: &str) -> Vec<Move> {
    let mut interp = Interpreter::new(Default::default());
    let mut block = Block::default();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        parse_line_into((i + 1) as u32, line.as_bytes(), &mut block).unwrap();
        interp.block(&block, &mut out).unwrap();
    }
    interp.finish().unwrap();
    out
}

fn machine() -> Config {
    let mut c = Config::builtin();
    for axis in &mut c.axes {
        axis.travel_mm = [-1000.0, 1000.0];
    }
    c
}

struct Run {
    points: Vec<P3>,
    lines: Vec<u32>,
    stats: kerf_plan::SmoothStats,
}

fn run(config: &Config, program: &[Move]) -> Run {
    let mut s = PlannedSampler::<3, _>::new(
        config,
        P3::zeros(),
        AnyInterpolator::new(config.interpolator),
    )
    .unwrap();
    let mut points = Vec::new();
    let mut lines = Vec::new();
    let mut take = |item: Option<PlannedItem<3>>| {
        if let Some(PlannedItem::Sample(x)) = item {
            points.push(x.position);
            lines.push(x.line);
        }
        assert!(points.len() < 2_000_000, "runaway");
    };
    for mv in program {
        s.push(mv.clone()).unwrap();
        while s.planner().pieces_ahead() > config.lookahead_moves {
            take(s.next_item().expect("the samples keep every limit"));
        }
    }
    s.flush();
    while let Some(item) = s.next_item().expect("the samples keep every limit") {
        take(Some(item));
    }
    Run {
        points,
        lines,
        stats: s.planner().smoothing_stats(),
    }
}

fn point_segment(p: &P3, a: &P3, b: &P3) -> f64 {
    let ab = b - a;
    let l2 = ab.norm_squared();
    let t = if l2 > 0.0 {
        ((p - a).dot(&ab) / l2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + ab * t)).norm()
}

/// The programmed polyline: (line, from, to) of every straight move.
fn polyline(program: &[Move]) -> Vec<(u32, P3, P3)> {
    let p = |q: &kerf_gcode::Position| P3::from_column_slice(&q.0[..3]);
    program
        .iter()
        .filter_map(|m| match &m.kind {
            MoveKind::Rapid(l) => Some((m.line, p(&l.from), p(&l.to))),
            MoveKind::Line { geometry, .. } => Some((m.line, p(&geometry.from), p(&geometry.to))),
            _ => None,
        })
        .collect()
}

/// What [`check`] measured.
struct Checked {
    time_s: f64,
    stats: kerf_plan::SmoothStats,
    deviation_mm: f64,
}

/// The check helper: runs `program`, asserts every property of the module
/// comment with the polyline distance bound `bound_mm`.
fn check(name: &str, config: &Config, program: &[Move], bound_mm: f64) -> Checked {
    let r = run(config, program);
    let p = &r.points;
    let ts = config.period_s;
    let mut worst = [0.0f64; 3];
    for ((peak, _), axis) in metrics::fd_peaks(p, ts).iter().zip(&config.axes) {
        let lim = [
            axis.max_velocity_mm_s,
            axis.max_accel_mm_s2,
            axis.max_jerk_mm_s3,
        ];
        for q in 0..3 {
            worst[q] = worst[q].max(peak[q] / lim[q]);
        }
    }
    let chord = metrics::chord_error(p);
    let n = p.len();
    let at_rest = |k: usize| {
        (0..3).all(|i| {
            (p[k + 1][i] - p[k][i]).abs()
                <= 1.01 * config.axes[i].max_jerk_mm_s3 * ts.powi(3) / 6.0 + 1e-12
        })
    };
    let line = polyline(program);
    // Distance to the polyline, searching forward from where the last sample
    // was (the tool goes along the path in order); the line check below
    // looks at the sample's own segment.
    let mut at = 0usize;
    let mut deviation = 0.0f64;
    let mut line_error = 0.0f64;
    let segment_of = |l: u32| line.iter().position(|s| s.0 == l);
    for (k, q) in p.iter().enumerate() {
        let lo = at.saturating_sub(50);
        let hi = (at + 400).min(line.len());
        let (mut best, mut best_k) = (f64::INFINITY, at);
        for (j, s) in line.iter().enumerate().take(hi).skip(lo) {
            let d = point_segment(q, &s.1, &s.2);
            if d < best {
                best = d;
                best_k = j;
            }
        }
        at = best_k;
        deviation = deviation.max(best);
        // The named segment, or the one before it: a corner blend belongs to
        // the move it leads into while it leaves the one before.
        if let Some(j) = segment_of(r.lines[k]) {
            let d = [j.saturating_sub(1), j]
                .iter()
                .map(|&i| point_segment(q, &line[i].1, &line[i].2))
                .fold(f64::INFINITY, f64::min);
            line_error = line_error.max(d);
        }
    }
    let time_s = (n - 1) as f64 * ts;
    println!(
        "{name}: {time_s:.3} s; {:?}; v/a/j {worst:.4?}; chord {:.3} um; deviation {deviation:.5} mm; line error {line_error:.5} mm",
        r.stats,
        chord * 1e3
    );
    assert!(
        worst.iter().all(|&w| w <= 1.002),
        "{name}: finite differences exceed a limit: {worst:?}"
    );
    assert!(
        chord <= config.chord_tolerance_mm * 1.01,
        "{name}: chord error {chord}"
    );
    assert!(
        at_rest(0) && at_rest(n - 2),
        "{name}: not at rest at both ends"
    );
    assert_eq!(p[n - 1], line.last().unwrap().2, "{name}: ends exactly");
    assert!(
        deviation <= bound_mm,
        "{name}: {deviation} mm from the polyline (bound {bound_mm})"
    );
    assert!(
        line_error <= 2.0 * bound_mm,
        "{name}: a sample is {line_error} mm from the segment its line names"
    );
    assert!(
        r.lines.windows(2).all(|w| w[1] >= w[0]),
        "{name}: the line went backwards"
    );
    Checked {
        time_s,
        stats: r.stats,
        deviation_mm: deviation,
    }
}

fn fixture(file: &str) -> String {
    std::fs::read_to_string(format!(
        "{}/tests/smoothing/{file}",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap()
}

/// The shipped machine's bound: path tolerance (and corner tolerance) plus the
/// chord tolerance.
fn bound(c: &Config) -> f64 {
    c.smoothing.tolerance_mm.max(c.corner_tolerance_mm) + c.chord_tolerance_mm
}

#[test]
fn cam_fixtures_keep_every_limit_and_the_path_tolerance() {
    let c = machine();
    // (fixture, moves that must be smoothed at least)
    for (file, smoothed) in [
        ("spiral_chords.ngc", 3000),
        ("random_short.ngc", 700),
        ("raster.ngc", 600),
        ("corners.ngc", 250),
        ("zigzag.ngc", 0),
        ("feeds.ngc", 250),
    ] {
        let program = moves(&fixture(file));
        let r = check(file, &c, &program, bound(&c));
        assert!(r.stats.moves_smoothed >= smoothed, "{file}: {:?}", r.stats);
    }
}

#[test]
fn real_corners_stay_corners() {
    // The rounded rectangle: the two sharp corners end curves; the arcs
    // between the straight sides are smoothed through.
    let c = machine();
    let program = moves(&fixture("corners.ngc"));
    let r = check("corners", &c, &program, bound(&c));
    assert!(r.stats.curves >= 2, "{:?}", r.stats);
    // The zigzag's passes are straight: lines, corners blended as before.
    let zig = moves(&fixture("zigzag.ngc"));
    let r = check("zigzag", &c, &zig, bound(&c));
    assert_eq!(r.stats.pieces, 0, "{:?}", r.stats);
}

#[test]
fn a_chorded_circle_runs_as_fast_as_the_arc() {
    let c = machine();
    let g1 = moves(&reference::g1_program(
        &reference::circle_chords(20.0, 0.05),
        3000.0,
        4,
    ));
    let g3 = moves("G21 G90 G17 G94 G64\nG0 X20 Y0 Z0\nG3 X20 Y0 I-20 J0 F3000\nM2\n");
    let t1 = check("R20 as 2513 G1", &c, &g1, bound(&c));
    let t3 = run(&c, &g3).points.len() as f64 * c.period_s;
    assert!(
        t1.time_s <= 1.10 * t3,
        "{} s against {t3} s for the G3",
        t1.time_s
    );
    assert!(t1.deviation_mm <= c.smoothing.tolerance_mm + c.chord_tolerance_mm);
}

/// CAM output rounded to a few microns on segments not much longer (LinuxCNC's
/// trajectory-planner test `circle_small_segments_ncd.ngc` is this: a 1-inch
/// circle of 10 000 G1 moves printed to 4 decimals of an inch, 2.5 um on 16 um
/// segments): the curve follows the circle, not the rounding. Its knots once
/// followed every vertex's noisy turn: curvature up to 11/mm, 25.8 s and the
/// X jerk 1.12x its limit; now about 2.7 s within every limit.
#[test]
fn rounded_coordinates_on_tiny_segments_are_not_followed() {
    let c = machine();
    let mut text = String::from("G20 G90 G64\nG0 X0 Y0 Z0\nF9999\n");
    for i in 0..10_000 {
        let a = std::f64::consts::TAU * i as f64 / 10_000.0;
        text += &format!("G01 X{:.4} Y{:.4}\n", a.sin(), a.cos());
    }
    text += "M2\n";
    let r = check("1-inch circle, 10 000 G1", &c, &moves(&text), bound(&c));
    assert_eq!(r.stats.curves, 1, "{:?}", r.stats);
    assert!(r.time_s < 4.0, "{} s", r.time_s);
}

#[test]
fn the_thesis_curve_as_chords_runs_within_a_tenth_of_the_nurbs() {
    let c = machine();
    let nurbs = moves(include_str!("../../../programs/thesis-nurbs.nc"));
    let curve = nurbs
        .iter()
        .find_map(|m| match &m.kind {
            MoveKind::Nurbs { geometry, .. } => Some(geometry.curve.clone()),
            _ => None,
        })
        .unwrap();
    let mut cur = kerf_geom::Cursor::default();
    let points: Vec<P3> = kerf_geom::chords::chord_params(&curve, 1e-3)
        .iter()
        .map(|&u| kerf_geom::Path::point(&curve, u, &mut cur))
        .collect();
    assert_eq!(points.len(), 674, "673 chords");
    let chords = moves(&reference::g1_program(&points, 12000.0, 6));
    let t = check("thesis as 673 G1", &c, &chords, bound(&c));
    let t_nurbs = run(&c, &nurbs).points.len() as f64 * c.period_s;
    assert!(
        t.time_s <= 1.10 * t_nurbs,
        "{} s against {t_nurbs} s for the NURBS",
        t.time_s
    );
}

#[test]
fn g61_p0_and_a_zero_tolerance_plan_every_move_as_programmed() {
    let c = machine();
    let circle = reference::g1_program(&reference::circle_chords(5.0, 0.05), 3000.0, 4);
    let mut off = c.clone();
    off.smoothing.tolerance_mm = 0.0;
    let base = run(&off, &moves(&circle));
    assert_eq!(base.stats.moves_smoothed, 0);
    for (what, text) in [
        ("G61", circle.replace("G64", "G61")),
        ("G61.1", circle.replace("G64", "G61.1")),
        ("G64 P0", circle.replace("G64", "G64 P0")),
    ] {
        let r = run(&c, &moves(&text));
        assert_eq!(r.stats.moves_smoothed, 0, "{what}");
    }
    // G64 P sets the path tolerance: a tighter one still smooths, within it.
    let tight = circle.replace("G64", "G64 P0.002");
    let r = check(
        "G64 P0.002",
        &c,
        &moves(&tight),
        0.002 + c.chord_tolerance_mm,
    );
    assert!(r.stats.moves_smoothed > 600, "{:?}", r.stats);
    assert!(r.time_s < base.points.len() as f64 * c.period_s);
}

#[test]
fn first_motion_does_not_wait_for_the_end_and_memory_stays_bounded() {
    // 40 turns of the R20 circle, 100 000 moves, pushed one at a time as
    // kerfd pushes them: motion starts after at most the smoother's window,
    // and what the planner holds stays bounded by the look-ahead.
    let c = machine();
    let circle = reference::circle_chords(20.0, 0.05);
    let mut s =
        PlannedSampler::<3, _>::new(&c, P3::zeros(), AnyInterpolator::new(c.interpolator)).unwrap();
    let window = kerf_interp::planned::smoothing_window(c.lookahead_moves);
    let program = moves(&reference::g1_program(&circle, 3000.0, 4));
    let rapid = program
        .iter()
        .find(|m| matches!(m.kind, MoveKind::Rapid(_)))
        .unwrap();
    let feed_moves: Vec<&Move> = program
        .iter()
        .filter(|m| matches!(m.kind, MoveKind::Line { .. }))
        .collect();
    s.push(rapid.clone()).unwrap();
    let mut pushed = 0usize;
    let mut moving_after = None;
    let mut samples = 0u64;
    for _ in 0..40 {
        for m in &feed_moves {
            s.push((*m).clone()).unwrap();
            pushed += 1;
            // The daemon keeps at most the look-ahead queued.
            while s.planner().pieces_ahead() > 64 {
                if let Some(PlannedItem::Sample(_)) =
                    s.next_item().expect("the samples keep every limit")
                {
                    samples += 1;
                }
            }
            if moving_after.is_none() && s.planner().pieces_ahead() > 0 {
                moving_after = Some(pushed);
            }
        }
    }
    let moving_after = moving_after.unwrap();
    assert!(
        moving_after <= window + 1,
        "first piece after {moving_after} moves (window {window})"
    );
    assert!(samples > 0);
    s.flush();
    while s
        .next_item()
        .expect("the samples keep every limit")
        .is_some()
    {}
    let st = s.planner().smoothing_stats();
    assert!(
        st.moves_smoothed as usize >= 40 * feed_moves.len() - 2,
        "{st:?}"
    );
    assert_eq!(st.curves, 1, "{st:?}");
}

mod random_polylines {
    use super::*;
    use proptest::prelude::*;
    use proptest::test_runner::{Config as PtConfig, RngSeed};

    /// A random walk of short moves: step lengths, turns per step (in the
    /// plane and out of it) and a seed.
    fn walk(n: usize, step: f64, turn: f64, seed: u64) -> Vec<P3> {
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut pts = vec![P3::zeros()];
        let (mut a, mut b) = (0.0f64, 0.0f64);
        for _ in 0..n {
            a += (next() - 0.5) * turn;
            b = (b + (next() - 0.5) * turn * 0.2).clamp(-0.4, 0.4);
            let len = step * (0.3 + next());
            let d = P3::new(a.cos() * b.cos(), a.sin() * b.cos(), b.sin()) * len;
            let p = *pts.last().unwrap() + d;
            pts.push(p);
        }
        pts
    }

    proptest! {
        // A fixed seed and no regressions file: the same cases every run,
        // nothing written (a long randomised soak: PROPTEST_CASES by hand).
        #![proptest_config(PtConfig {
            cases: 8,
            rng_seed: RngSeed::Fixed(10),
            failure_persistence: None,
            .. PtConfig::default()
        })]

        /// Any polyline of short moves keeps every limit and the tolerance.
        #[test]
        fn random_polylines_keep_every_limit_and_the_tolerance(
            n in 100usize..600,
            step in 0.01f64..0.4,
            turn in 0.02f64..1.5,
            seed in any::<u64>(),
            feed in 600.0f64..9000.0,
        ) {
            let c = machine();
            let pts = walk(n, step, turn, seed);
            let program = moves(&reference::g1_program(&pts, feed, 5));
            check(&format!("walk n {n} step {step} turn {turn} seed {seed}"), &c, &program, bound(&c));
        }
    }
}
