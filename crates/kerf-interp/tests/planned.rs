//! The planned profile end to end: part programs through the interpreter, the
//! planner and the exact interpolator, checked on the sample stream itself.
//!
//! What is checked, from the samples alone:
//! - every axis' velocity, acceleration and jerk by finite differences
//!   (first, second, third differences over Ts, Ts², Ts³) within the configured
//!   limits. Allowance: 0.2% of the limit. The generator keeps its own
//!   commands at 99.5% of every acceleration and jerk limit; the third
//!   difference is a weighted average of the jerk over three periods plus the
//!   curvature's change across them (a second-order term, below 0.1% at these
//!   speeds), so 0.2% covers it with room and would still catch a real breach;
//! - the chord error of every period (the sagitta of the circle through three
//!   consecutive samples, for the middle chord) within the chord tolerance plus
//!   1%;
//! - start and end at rest: from rest the first step of an axis under its jerk
//!   limit is at most J Ts³ / 6, and so is the last step into rest (allowance
//!   1%); the last sample is the program's end point exactly;
//! - no sample further from the programmed path than the corner tolerance.

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, MoveKind, parse_line_into};
use kerf_geom::{Cursor, Path, Point};
use kerf_interp::{AnyInterpolator, MoveConverter, PlannedItem, PlannedSampler, SegmentKind};

type P3 = Point<3>;

fn config(v: f64, a: f64, j: f64, period_s: f64) -> Config {
    let mut c = Config::builtin();
    c.period_s = period_s;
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
        parse_line_into((i + 1) as u32, line.as_bytes(), &mut block).unwrap();
        interp.block(&block, &mut out).unwrap();
    }
    interp.finish().unwrap();
    out
}

struct Run {
    points: Vec<P3>,
}

fn run(config: &Config, program: Vec<Move>) -> Run {
    let mut s = PlannedSampler::<3, _>::new(
        config,
        P3::zeros(),
        AnyInterpolator::new(config.interpolator),
    )
    .unwrap();
    for mv in program {
        s.push(mv).unwrap();
        // Keep the look-ahead bounded, as a streaming caller would.
        while s.planner().pieces_ahead() > config.lookahead_moves {
            s.next_item().unwrap();
        }
    }
    s.flush();
    let mut points = Vec::new();
    while let Some(item) = s.next_item() {
        if let PlannedItem::Sample(sample) = item {
            points.push(sample.position);
        }
        if points.len() > 200_000 {
            let g = s.planner().generator();
            for node in s.planner().window().iter().take(12) {
                eprintln!(
                    "node s={} v_limit={} env={} brk={} t={:?} feed={}",
                    node.s_mm,
                    node.v_limit_mm_s,
                    node.envelope_mm_s,
                    node.braking_mm_s2,
                    node.tangent.as_slice(),
                    node.feed_mm_s
                );
            }
            panic!(
                "runaway: at {:?} line {} {:?} held {} window last {:?} stats {:?}",
                g.motion(),
                points.len(),
                points.last(),
                s.planner().is_held(),
                s.planner().window().last().map(|n| n.s_mm),
                g.stats()
            );
        }
    }
    Run { points }
}

/// The programmed geometry, for the distance check.
fn geometry(config: &Config, program: &[Move]) -> Vec<kerf_geom::Geometry<3>> {
    let conv = MoveConverter::<3>::from_config(config).unwrap();
    program
        .iter()
        .filter_map(|m| conv.convert(m).unwrap())
        .filter_map(|s| match s.kind {
            SegmentKind::Motion(m) => Some(m.path),
            SegmentKind::Dwell { .. } => None,
        })
        .collect()
}

/// The programmed path as a dense polyline (points about 5 um apart along the
/// arc length), in program order.
fn polyline(path: &[kerf_geom::Geometry<3>]) -> Vec<P3> {
    let mut out = Vec::new();
    let mut c = Cursor::default();
    for g in path {
        let (u0, u1) = g.domain();
        let mut u = u0;
        out.push(g.point(u, &mut c));
        while u < u1 {
            let [_, d1] = g.derivs::<2>(u, &mut c);
            u = (u + 0.005 / d1.norm().max(1e-9)).min(u1);
            out.push(g.point(u, &mut c));
        }
    }
    out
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

/// Distance of every sample to the polyline, searching forward from where the
/// previous sample was found (the tool goes along the path in order).
fn deviation(line: &[P3], samples: &[P3]) -> f64 {
    let mut at = 0usize;
    let mut worst = 0.0f64;
    for p in samples {
        let lo = at.saturating_sub(2000);
        let hi = (at + 20_000).min(line.len() - 1);
        let (mut best, mut best_k) = (f64::INFINITY, at);
        for k in lo..hi.max(lo + 1) {
            let d = point_segment(p, &line[k], &line[(k + 1).min(line.len() - 1)]);
            if d < best {
                best = d;
                best_k = k;
            }
        }
        at = best_k;
        worst = worst.max(best);
    }
    worst
}

/// The check helper: runs `program` and asserts every property of the module
/// comment; returns the cycle time.
fn check(name: &str, config: &Config, program: Vec<Move>) -> f64 {
    check_within(name, config, program, config.corner_tolerance_mm)
}

/// As [`check`], with the program's own corner tolerance (G64 P).
fn check_within(name: &str, config: &Config, program: Vec<Move>, corner_tolerance_mm: f64) -> f64 {
    let path = geometry(config, &program);
    let end = path.last().map(|g| g.end()).unwrap();
    let run = run(config, program);
    let p = &run.points;
    let ts = config.period_s;
    let mut worst = [0.0f64; 3];
    let mut worst_at = [0usize; 3];
    for ((peak, at), axis) in kerf_interp::metrics::fd_peaks(p, ts)
        .iter()
        .zip(&config.axes)
    {
        let limits = [
            axis.max_velocity_mm_s,
            axis.max_accel_mm_s2,
            axis.max_jerk_mm_s3,
        ];
        for q in 0..3 {
            if peak[q] / limits[q] > worst[q] {
                worst[q] = peak[q] / limits[q];
                worst_at[q] = at[q];
            }
        }
    }
    let chord = kerf_interp::metrics::chord_error(p);
    let n = p.len();
    let at_rest = |k: usize| {
        (0..3).all(|i| {
            (p[k + 1][i] - p[k][i]).abs()
                <= 1.01 * config.axes[i].max_jerk_mm_s3 * ts.powi(3) / 6.0 + 1e-12
        })
    };
    let deviation = deviation(&polyline(&path), p);
    let time = (n - 1) as f64 * ts;
    println!(
        "{name}: {time:.3} s, {n} samples; v/a/j {worst:.4?} of the limits (at samples {worst_at:?}, jerk near {:?}); chord {:.3} um; deviation {:.4} mm",
        p[worst_at[2] + 1].as_slice(),
        chord * 1e3,
        deviation
    );
    assert!(
        worst.iter().all(|&r| r <= 1.002),
        "{name}: finite differences exceed a limit: {worst:?}"
    );
    assert!(
        chord <= config.chord_tolerance_mm * 1.01,
        "{name}: chord error {chord} mm"
    );
    assert!(
        at_rest(0) && at_rest(n - 2),
        "{name}: not at rest at both ends"
    );
    assert_eq!(
        p[n - 1],
        end,
        "{name}: the last sample is the end point exactly"
    );
    assert!(
        deviation <= corner_tolerance_mm * 1.001,
        "{name}: {deviation} mm off the path"
    );
    time
}

fn program(file: &str) -> Vec<Move> {
    moves(
        &std::fs::read_to_string(format!(
            "{}/tests/planned/{file}",
            env!("CARGO_MANIFEST_DIR")
        ))
        .unwrap(),
    )
}

#[test]
fn thesis_curve_keeps_every_limit_at_both_jerks() {
    let text = include_str!("../../../programs/thesis-nurbs.nc");
    for j in [1e7, 50_000.0] {
        let c = config(200.0, 2000.0, j, 0.001);
        let t = check(&format!("thesis j={j}"), &c, moves(text));
        assert!(t < 8.0);
    }
}

#[test]
fn sharp_corners_are_blended_within_the_tolerance_and_every_limit() {
    check(
        "zigzag",
        &config(200.0, 2000.0, 50_000.0, 0.001),
        program("zigzag.ngc"),
    );
}

#[test]
fn short_moves_on_unequal_axes_land_at_rest_and_end() {
    // The shipped machine: Z has half the speed and acceleration of X and Y.
    let mut c = Config::builtin();
    for axis in &mut c.axes {
        axis.travel_mm = [-1000.0, 1000.0];
    }
    check("short moves", &c, program("short_moves.ngc"));
    // At a long period the same program still ends.
    c.period_s = 0.01;
    check("short moves at 10 ms", &c, program("short_moves.ngc"));
}

#[test]
fn a_move_into_a_dwell_holds_its_feed_until_it_must_brake() {
    let c = config(200.0, 2000.0, 50_000.0, 0.001);
    let t = check("dwell", &c, program("dwell.ngc"));
    // 10 mm at 100 mm/min is 6 s, the dwell 0.5 s; the rapid, the last move
    // and the ramps take well under a second more.
    assert!(t > 6.5 && t < 7.5, "{t} s");
}

/// Every shipped part program, on the shipped machine (Z slower than X and Y).
/// The distance to the path is not checked here: these paths cross and run
/// back over themselves, which the forward search of [`deviation`] is not
/// made for (the fixtures above check it).
#[test]
fn shipped_programs_keep_every_limit() {
    let mut c = Config::builtin();
    for axis in &mut c.axes {
        axis.travel_mm = [-1000.0, 1000.0];
    }
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../programs");
    let mut files: Vec<_> = ["", "linuxcnc-gpl-2.0"]
        .iter()
        .flat_map(|d| std::fs::read_dir(format!("{root}/{d}")).unwrap())
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "nc" || x == "ngc"))
        .collect();
    files.sort();
    assert!(files.len() >= 10, "{files:?}");
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        let name = f.file_name().unwrap().to_string_lossy().into_owned();
        check_within(&name, &c, moves(&text), f64::INFINITY);
    }
}

#[test]
fn arcs_and_helices_keep_every_limit() {
    check(
        "helix",
        &config(200.0, 2000.0, 50_000.0, 0.001),
        program("helix.ngc"),
    );
}

#[test]
fn exact_stops_and_g64_p() {
    let c = config(200.0, 2000.0, 50_000.0, 0.001);
    let t = check_within("exact stop", &c, program("exact_stop.ngc"), 0.05);
    assert!(t > 0.5);
}

#[test]
fn cam_polyline_of_the_thesis_curve_is_slower_than_the_nurbs() {
    // G1 segments with at most 1 um chord error along the thesis curve.
    let c = config(200.0, 2000.0, 50_000.0, 0.001);
    let nurbs = moves(include_str!("../../../programs/thesis-nurbs.nc"));
    let curve = nurbs.iter().find_map(|m| match &m.kind {
        MoveKind::Nurbs { geometry, .. } => Some(geometry.curve.clone()),
        _ => None,
    });
    let curve = curve.unwrap();
    let mut text = String::from("G21 G90 G17 G64\nG1 X0 Y0 F12000\n");
    let mut cur = Cursor::default();
    let params = kerf_geom::chords::chord_params(&curve, 1e-3);
    let segments = params.len() - 1;
    for &u in &params[1..] {
        let p = curve.point(u, &mut cur);
        text.push_str(&format!("X{:.6} Y{:.6}\n", p[0], p[1]));
    }
    text.push_str("M2\n");
    let t_lines = check(&format!("thesis as {segments} G1"), &c, moves(&text));
    let t_nurbs = check("thesis as NURBS", &c, nurbs);
    // As many as a chord approximation at 1 um needs (673, docs/performance.md).
    assert!(segments > 600);
    assert!(t_nurbs < t_lines, "NURBS {t_nurbs} s vs G1 {t_lines} s");
}

mod random_curves {
    use super::*;
    use kerf_gcode::{NurbsDialect, NurbsMove, PathControl, Position};
    use kerf_geom::Nurbs;
    use proptest::prelude::*;

    fn arb_nurbs() -> impl Strategy<Value = Nurbs<3>> {
        (2usize..=5, 0usize..=4).prop_flat_map(|(degree, extra)| {
            let n = degree + 1 + extra;
            (
                proptest::collection::vec((-40.0f64..40.0, -40.0f64..40.0, -5.0f64..5.0), n),
                proptest::collection::vec(0.5f64..3.0, n),
                proptest::collection::vec(0.2f64..1.0, n - degree),
            )
                .prop_filter_map(
                    "a curve kerf accepts",
                    move |(pts, weights, gaps)| {
                        let mut knots = vec![0.0; degree + 1];
                        let mut k = 0.0;
                        for g in &gaps[..gaps.len() - 1] {
                            k += g;
                            knots.push(k);
                        }
                        k += gaps[gaps.len() - 1];
                        knots.extend(std::iter::repeat_n(k, degree + 1));
                        let mut points: Vec<P3> =
                            pts.iter().map(|&(x, y, z)| P3::new(x, y, z)).collect();
                        points[0] = P3::zeros();
                        // Distinct neighbours: repeated control points are a case of their
                        // own (a span of zero length), tested apart.
                        if points.windows(2).any(|w| (w[1] - w[0]).norm() < 1.0) {
                            return None;
                        }
                        Nurbs::new(degree, points, weights, knots).ok()
                    },
                )
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 12, .. ProptestConfig::default() })]

        /// Any curve, run from rest to rest, keeps every axis within its limits
        /// and ends exactly on its end point.
        #[test]
        fn random_nurbs_keep_every_limit(curve in arb_nurbs()) {
            prop_assume!(curve.length() > 5.0);
            let c = config(200.0, 2000.0, 50_000.0, 0.001);
            let name = format!("random degree {} points {:?} weights {:?} knots {:?}", curve.degree(), curve.points().iter().map(|p| [p[0], p[1], p[2]]).collect::<Vec<_>>(), curve.weights(), curve.knots());
            let end = curve.end();
            let mut to = Position::default();
            to.0[..3].copy_from_slice(end.as_slice());
            let program = vec![Move {
                line: 1,
                kind: MoveKind::Nurbs {
                    geometry: Box::new(NurbsMove { from: Position::default(), to, curve, dialect: NurbsDialect::FanucG062 }),
                    feed_mm_s: 150.0,
                    path: PathControl::default(),
                },
            }];
            check(&name, &c, program);
        }
    }
}
