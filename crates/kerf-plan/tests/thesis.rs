//! The planner on the thesis curve: cycle time against the time-optimal bound,
//! and every axis' limits by finite differences of the sample positions.

use kerf_geom::{Cursor, Geometry, Path, Point};
mod common;
use common::fd_ratios;
use kerf_plan::{Limits, Output, PlanMove, Planner};

type P3 = Point<3>;

fn thesis(weights: [f64; 7]) -> Geometry<3> {
    Geometry::Nurbs(kerf_geom::reference::thesis(weights))
}

/// Runs one move through the planner; returns the positions of every sample.
fn run(geometry: Geometry<3>, feed: f64, limits: Limits<3>) -> (Vec<P3>, Planner<3>) {
    let mut planner = Planner::new(limits);
    let start = geometry.start();
    planner
        .push(PlanMove {
            line: 1,
            geometry,
            feed_mm_s: feed,
            blend_tolerance_mm: Some(0.01),
        })
        .unwrap();
    planner.flush();
    let mut points = vec![start];
    let mut cursor = Cursor::default();
    while let Some(out) = planner.next_output() {
        let Output::Sample(s) = out else { continue };
        let piece = planner.piece(s.piece).unwrap();
        let u = piece.u_at_length(s.motion.s_mm - piece.s0_mm);
        points.push(piece.geometry.point(u, &mut cursor));
        assert!(points.len() < 1_000_000);
    }
    (points, planner)
}

#[test]
fn thesis_curve_within_three_percent_of_the_time_optimal_bound() {
    // reference-results.md: TOPP-RA bound with the path speed capped at F.
    for (v, a, bound) in [(200.0, 2000.0, 6.5522), (500.0, 5000.0, 2.8502)] {
        let mut limits = Limits::<3>::uniform(0.001, v, a, 1e7);
        limits.chord_tolerance_mm = 0.001;
        let (p, planner) = run(
            thesis(kerf_geom::reference::THESIS_WEIGHTS),
            v,
            limits.clone(),
        );
        let time = (p.len() - 1) as f64 * limits.period_s;
        let r = fd_ratios(&p, &limits);
        let stats = planner.generator().stats();
        println!(
            "v {v} a {a}: {time:.4} s = {:.4} x bound; fd ratios {r:?}; {stats:?}",
            time / bound
        );
        assert!(time <= 1.03 * bound, "{time} vs bound {bound}");
        assert!(
            r[0] <= 1.0 && r[1] <= 1.0 + 1e-3 && r[2] <= 1.0 + 1e-3,
            "{r:?}"
        );
        assert!(p.last().unwrap().norm() < 1e-9, "ends on the end point");
    }
}

#[test]
fn thesis_curve_with_a_realistic_jerk_keeps_every_limit() {
    for (v, a) in [(200.0, 2000.0), (500.0, 5000.0)] {
        let limits = Limits::<3>::uniform(0.001, v, a, 50_000.0);
        let (p, planner) = run(
            thesis(kerf_geom::reference::THESIS_WEIGHTS),
            v,
            limits.clone(),
        );
        let time = (p.len() - 1) as f64 * limits.period_s;
        let r = fd_ratios(&p, &limits);
        println!(
            "jerk 5e4, v {v} a {a}: {time:.4} s; fd ratios {r:?}; {:?}",
            planner.generator().stats()
        );
        assert!(
            r[0] <= 1.0 && r[1] <= 1.0 + 1e-3 && r[2] <= 1.0 + 1e-3,
            "{r:?}"
        );
        assert_eq!(planner.generator().stats().overshoots, 0);
    }
}
