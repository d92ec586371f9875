//! Planning throughput: moves per second turned into the look-ahead window
//! (pieces, corner blends, nodes, envelope), with the window kept at the
//! configured look-ahead as the generator would keep it.
//!
//! cargo bench -p kerf-plan --bench plan

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kerf_geom::{Geometry, Line, Nurbs, Path, Point};
use kerf_plan::{Limits, PlanMove, Planner};

type P3 = Point<3>;

/// A CAM-style program: `n` short G1 segments along a wavy spiral (segments of
/// about 0.2 mm turning a degree or two each, like a 1 um chord approximation).
fn cam_lines(n: usize) -> Vec<PlanMove<3>> {
    let mut moves = Vec::with_capacity(n);
    let mut prev = P3::new(0.0, 0.0, 0.0);
    for i in 1..=n {
        let t = i as f64 * 0.002;
        let r = 20.0 + 5.0 * (t * 0.37).sin();
        let p = P3::new(r * t.cos(), r * t.sin(), 0.1 * (t * 3.0).sin());
        moves.push(PlanMove {
            line: i as u32,
            geometry: Geometry::Line(Line::new(prev, p)),
            feed_mm_s: 150.0,
            blend_tolerance_mm: Some(0.01),
        });
        prev = p;
    }
    moves
}

fn thesis_nurbs(n: usize) -> Vec<PlanMove<3>> {
    let curve: Nurbs<3> = kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS);
    (0..n)
        .map(|i| PlanMove {
            line: i as u32,
            geometry: Geometry::Nurbs(curve.clone()),
            feed_mm_s: 200.0,
            blend_tolerance_mm: Some(0.01),
        })
        .collect()
}

/// Pushes every move, dropping what lies more than `lookahead` pieces behind
/// the newest (as the generator's progress would).
fn plan(moves: &[PlanMove<3>], lookahead: usize) -> usize {
    let limits = Limits::<3>::uniform(0.001, 200.0, 2000.0, 50_000.0);
    let mut planner = Planner::new(limits);
    for m in moves {
        planner.push(m.clone()).unwrap();
        if planner.pieces_ahead() > lookahead {
            planner.forget_behind(lookahead);
        }
    }
    planner.flush();
    planner.pieces_ahead()
}

fn bench(c: &mut Criterion) {
    let lines = cam_lines(100_000);
    let mut g = c.benchmark_group("plan");
    g.sample_size(10);
    g.throughput(Throughput::Elements(lines.len() as u64));
    g.bench_function("cam_g1_100k", |b| b.iter(|| plan(&lines, 2000)));
    let nurbs = thesis_nurbs(100);
    g.throughput(Throughput::Elements(nurbs.len() as u64));
    g.bench_function("thesis_nurbs_x100", |b| b.iter(|| plan(&nurbs, 2000)));
    let length: f64 = lines.iter().map(|m| m.geometry.length()).sum();
    println!("cam program: {} segments, {:.1} mm", lines.len(), length);
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
