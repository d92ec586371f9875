//! The planned profile end to end: part programs through the interpreter, the
//! planner and the exact interpolator, checked on the sample stream itself by
//! the library's checker (`kerf_interp::verify`, the one every backend's input
//! goes through in debug builds and with `kerf run --verify`):
//! - every axis' velocity, acceleration and jerk by finite differences
//!   (first, second, third differences over Ts, Ts², Ts³), with the virtual
//!   rest before the first sample and after the last: here within 0.2% of the
//!   limits (stricter than the checker's own allowances). The generator keeps
//!   its own commands at 99.5% of every acceleration and jerk limit; the third
//!   difference is a weighted average of the jerk over three periods plus the
//!   curvature's change across them (a second-order term, below 0.1% at these
//!   speeds), so 0.2% covers it with room and would still catch a real breach;
//! - the chord error of every period measured on the curve (the largest
//!   distance of the path between two samples from their segment) within the
//!   chord tolerance;
//! - every sample on the programmed path, or on a corner blend within its
//!   tolerance of the moves it joins; the last sample the program's end point
//!   exactly;
//! - independently of the planner's pieces, no sample further from a dense
//!   polyline of the programmed path than the corner tolerance.

#[path = "support/proptest_ci.rs"]
mod proptest_ci;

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
    peaks: kerf_interp::verify::Peaks<3>,
}

/// Runs `program` with the checker on; a breach fails the test with its line.
fn run(config: &Config, program: Vec<Move>) -> Run {
    let mut s = PlannedSampler::<3, _>::new(
        config,
        P3::zeros(),
        AnyInterpolator::new(config.interpolator),
    )
    .unwrap()
    .with_verify(true);
    let next = |s: &mut PlannedSampler<3, AnyInterpolator>| match s.next_item() {
        Ok(item) => item,
        Err(e) => panic!("{e}"),
    };
    for mv in program {
        s.push(mv).unwrap();
        // Keep the look-ahead bounded, as a streaming caller would.
        while s.planner().pieces_ahead() > config.lookahead_moves {
            next(&mut s);
        }
    }
    s.flush();
    let mut points = Vec::new();
    while let Some(item) = next(&mut s) {
        if let PlannedItem::Sample(sample) = item {
            points.push(sample.position);
        }
        assert!(
            points.len() <= 2_000_000,
            "runaway: at {:?} stats {:?}",
            s.planner().generator().motion(),
            s.planner().generator().stats()
        );
    }
    let peaks = *s.verifier().unwrap().peaks();
    Run { points, peaks }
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
        let mut last = g.point(u, &mut c);
        out.push(last);
        while u < u1 {
            // A step of 5 um by the local parametric speed, halved while the
            // point it reaches is further than 10 um (the speed may change
            // fast: a curve with uneven weights).
            let [_, d1] = g.derivs::<2>(u, &mut c);
            let mut du = (0.005 / d1.norm().max(1e-300)).min(u1 - u0);
            let next = loop {
                let v = (u + du).min(u1);
                let q = g.point(v, &mut c);
                if (q - last).norm() <= 0.01 || du <= 1e-15 * (u1 - u0) {
                    break (v, q);
                }
                du *= 0.5;
            };
            (u, last) = next;
            out.push(last);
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
/// previous sample was found (the tool goes along the path in order). Where
/// that finds nothing within `near_mm` (a path that runs back over itself can
/// send the forward search to the wrong pass), the whole polyline is searched:
/// the result is the distance to the path either way.
fn deviation(line: &[P3], samples: &[P3], near_mm: f64) -> f64 {
    let seg = |p: &P3, k: usize| point_segment(p, &line[k], &line[(k + 1).min(line.len() - 1)]);
    let mut at = 0usize;
    let mut worst = 0.0f64;
    for p in samples {
        let lo = at.saturating_sub(2000);
        let hi = (at + 20_000).min(line.len() - 1);
        let (mut best, mut best_k) = (f64::INFINITY, at);
        for k in lo..hi.max(lo + 1) {
            let d = seg(p, k);
            if d < best {
                best = d;
                best_k = k;
            }
        }
        if best > near_mm {
            for k in 0..line.len() {
                let d = seg(p, k);
                if d < best {
                    best = d;
                    best_k = k;
                }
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
    let peaks = &run.peaks;
    let worst = peaks.worst();
    let deviation = deviation(&polyline(&path), p, corner_tolerance_mm);
    let n = p.len();
    let time = (n - 1) as f64 * ts;
    println!(
        "{name}: {time:.3} s, {n} samples; v/a/j {worst:.4?} of the limits (samples {:?}); chord {:.3} um; deviation {:.4} mm",
        peaks.at,
        peaks.chord_mm * 1e3,
        deviation
    );
    assert!(
        worst.iter().all(|&r| r <= 1.002),
        "{name}: finite differences exceed a limit: {worst:?}"
    );
    assert!(
        peaks.chord_mm <= config.chord_tolerance_mm * 1.001,
        "{name}: chord error {} mm",
        peaks.chord_mm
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
fn rapids_into_dwells_stop_within_the_jerk_limit() {
    let mut c = Config::builtin();
    for axis in &mut c.axes {
        axis.travel_mm = [-1000.0, 1000.0];
    }
    check("rapids into dwells", &c, program("rapids_into_dwells.ngc"));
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

/// The shipped machine with room to move.
fn builtin_wide() -> Config {
    let mut c = Config::builtin();
    for axis in &mut c.axes {
        axis.travel_mm = [-1000.0, 1000.0];
    }
    c
}

/// Issue 11, 1: after a rapid, a semicircle programmed at 10 mm/s ran at a
/// 50 ms period in four samples at about 197 mm/s, chords across the arc,
/// 4250 mm/s² on a 2000 limit. At every period the arc now keeps the chord
/// tolerance, so it takes at least its length over the chord speed.
#[test]
fn a_rapid_into_an_arc_keeps_every_limit_at_long_periods() {
    let mut c = builtin_wide();
    for period in [0.015, 0.05, 0.1] {
        c.period_s = period;
        let t = check(
            &format!("rapid into an arc at {period} s"),
            &c,
            program("rapid_into_arc.ngc"),
        );
        let v = kerf_plan::speed::chord_speed(10.0, c.chord_tolerance_mm, period).min(10.0);
        let least = std::f64::consts::PI * 10.0 / v;
        assert!(
            t > least,
            "{period} s: {t} s, the arc alone takes {least} s"
        );
    }
    // The exact circle of radius 10 took 0.65 s at 50 ms (7.6 s at 1 ms).
    c.period_s = 0.05;
    let t = check(
        "G06.2 circle at 50 ms",
        &c,
        moves(include_str!("../../../programs/fanuc_g062_circle_r10.nc")),
    );
    assert!(t > 7.6, "{t} s");
}

/// Issue 11, 4: 1.027 um on a 1 um chord tolerance at 2 ms and 500 mm/s on the
/// thesis curve: the chord limit of a node's own curvature is no bound where
/// the curvature grows along the chord. Measured on the curve, it now holds.
#[test]
fn the_chord_tolerance_is_a_bound_where_the_curvature_varies() {
    let thesis = include_str!("../../../programs/thesis-nurbs.nc").replace("F12000.", "F30000.");
    for j in [1e7, 50_000.0] {
        let c = config(500.0, 5000.0, j, 0.002);
        check(
            &format!("thesis at 500 mm/s, 2 ms, j={j}"),
            &c,
            moves(&thesis),
        );
    }
}

/// Issue 11, 6: CamBam output (UGS's test files, GPL-3.0, see the README
/// beside it): a 1.3 um G3 arc right after a helix, where the planner stopped
/// for ever 1.3 um before the arc's end. It ends, within every limit, at every
/// period.
#[test]
fn a_tiny_arc_after_a_helix_ends() {
    let mut c = builtin_wide();
    for period in [0.001, 0.002, 0.01, 0.05] {
        c.period_s = period;
        check_within(
            &format!("1.3 um arc after a helix at {period} s"),
            &c,
            program("ugs-gpl-3.0/enclosure_tiny_arc.nc"),
            c.corner_tolerance_mm,
        );
    }
}

/// Issue 11, 3: weights of 1e14 or 1e6 against 1 are refused, with the line
/// and column of the weight (the curve they make is a corner finer than the
/// arithmetic can follow: it ran at 13x the velocity limit); what is accepted
/// (here 1e4 against 1, the largest ratio within a span) runs within every
/// limit.
#[test]
fn extreme_weights_are_refused_and_the_largest_accepted_run_right() {
    let curve = |w: &str| {
        format!(
            "G21 G90 G17\nG0 X0 Y0\nG06.2 P3 K0 X0 Y0 R1 F600\nK0 X10 Y0 R{w}\nK0 X10 Y10 R1\nK1 X20 Y10 R1\nK2 X20 Y20 R1\nK3\nK3\nK3\nM2\n"
        )
    };
    for w in ["100000000000000", "1000000", "10001"] {
        let text = curve(w);
        let mut interp = Interpreter::new(Default::default());
        let mut block = Block::default();
        let mut out = Vec::new();
        let mut err = None;
        for (i, line) in text.lines().enumerate() {
            parse_line_into((i + 1) as u32, line.as_bytes(), &mut block).unwrap();
            if let Err(e) = interp.block(&block, &mut out) {
                err = Some(e);
                break;
            }
        }
        let e = err.unwrap_or_else(|| panic!("weight {w} accepted"));
        assert_eq!((e.line, e.column), (4, 4), "{e}");
        assert!(e.to_string().contains("times weight"), "{e}");
    }
    let c = config(200.0, 2000.0, 50_000.0, 0.001);
    for w in ["10000", "0.0001", "1000", "75.2"] {
        check(&format!("weight {w}"), &c, moves(&curve(w)));
    }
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
        #![proptest_config(crate::proptest_ci::config(12))]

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

/// The curves `planned.proptest-regressions` records (its `shrinks to`
/// comments), as programs. proptest replays the file's seeds through the
/// strategy, which has changed since they were found (a seed no longer gives
/// the curve it shrank to), so the curves themselves are kept here.
fn recorded_curves() -> Vec<Vec<Move>> {
    let text = include_str!("planned.proptest-regressions");
    fn numbers(s: &str) -> Vec<f64> {
        s.split(|c: char| !(c.is_ascii_digit() || c == '.' || c == '-' || c == 'e'))
            .filter(|t| !t.is_empty())
            .map(|t| t.parse().unwrap())
            .collect()
    }
    fn between<'a>(s: &'a str, from: &str, to: &str) -> &'a str {
        let a = s.find(from).unwrap() + from.len();
        &s[a..a + s[a..].find(to).unwrap()]
    }
    let mut out = Vec::new();
    for line in text.lines().filter(|l| l.starts_with("cc ")) {
        let degree: usize = between(line, "degree: ", ",").parse().unwrap();
        let flat = numbers(between(line, "points: ", ", weights:"));
        let points: Vec<P3> = flat.chunks(3).map(|p| P3::new(p[0], p[1], p[2])).collect();
        let weights = numbers(between(line, "weights: ", "]"));
        let knots = numbers(between(line, "knots: ", "]"));
        let curve = kerf_geom::Nurbs::new(degree, points, weights, knots).unwrap();
        let end = curve.end();
        let mut to = kerf_gcode::Position::default();
        to.0[..3].copy_from_slice(end.as_slice());
        out.push(vec![Move {
            line: 1,
            kind: MoveKind::Nurbs {
                geometry: Box::new(kerf_gcode::NurbsMove {
                    from: kerf_gcode::Position::default(),
                    to,
                    curve,
                    dialect: kerf_gcode::NurbsDialect::FanucG062,
                }),
                feed_mm_s: 150.0,
                path: kerf_gcode::PathControl::default(),
            },
        }]);
    }
    assert_eq!(out.len(), 8);
    out
}

/// Issue 11, 2: a random NURBS of the proptest below (degree 2, uneven knots)
/// broke the jerk limit 6.6x on Y and 2.6x on Z. Every curve the proptest has
/// recorded keeps every limit and ends on its end point. (Case 1 was about 1%
/// over the jerk limit until the planner put a node pair at every knot where
/// d³C/ds³ steps; case 7, a degree-2 curve that reverses inside its spans,
/// 1.06x until the arc length was split at its cusp, and 1.16x with a stop
/// approach that took the jerk a heuristic said the path left it.)
#[test]
fn the_curves_proptest_once_found_keep_every_limit() {
    let c = config(200.0, 2000.0, 50_000.0, 0.001);
    for (k, program) in recorded_curves().into_iter().enumerate() {
        check(&format!("recorded case {k}"), &c, program);
    }
}
