//! Smoothing + planning throughput: CAM-style G1 moves per second through
//! the smoother (runs of short moves fitted, checked both ways against the
//! polyline, emitted as NURBS pieces) and the planner (pieces, corner blends,
//! nodes, envelope), with the window kept at the configured look-ahead as
//! the generator would keep it. The peer in the same run: the same moves
//! planned without smoothing (one piece and one blend per move).
//!
//! cargo bench -p kerf-plan --bench smooth

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kerf_geom::{Geometry, Line, Point, reference};
use kerf_plan::{Limits, PlanMove, Planner, Smoothing};

type P3 = Point<3>;

fn moves(points: &[P3], feed_mm_s: f64) -> Vec<PlanMove<3>> {
    points
        .windows(2)
        .enumerate()
        .map(|(i, w)| PlanMove {
            line: i as u32 + 1,
            geometry: Geometry::Line(Line::new(w[0], w[1])),
            feed_mm_s,
            blend_tolerance_mm: Some(0.01),
        })
        .collect()
}

/// The benches' wavy spiral (as benches/plan.rs): segments of about 0.2 mm
/// turning a degree or two each.
fn wavy_spiral(n: usize) -> Vec<P3> {
    (0..=n)
        .map(|i| {
            let t = i as f64 * 0.002;
            let r = 20.0 + 5.0 * (t * 0.37).sin();
            P3::new(r * t.cos(), r * t.sin(), 0.1 * (t * 3.0).sin())
        })
        .collect()
}

/// The shipped machine's limits (config/kerf.toml).
fn limits() -> Limits<3> {
    Limits::<3>::from_config(&kerf_config::Config::builtin()).expect("3 axes")
}

fn plan(moves: &[PlanMove<3>], smoothing: Option<Smoothing>, lookahead: usize) -> u64 {
    let mut planner = Planner::new(limits());
    planner.set_smoothing(smoothing);
    for m in moves {
        planner.push(m.clone()).expect("plans");
        if planner.pieces_ahead() > lookahead {
            planner.forget_behind(lookahead);
        }
    }
    planner.flush();
    planner.smoothing_stats().moves_smoothed
}

fn bench(c: &mut Criterion) {
    let config = kerf_config::Config::builtin();
    let smoothing = Smoothing::from_config(&config.smoothing, config.smoothing.tolerance_mm, None);
    let cases = [
        ("sine_raster_16800", moves(&reference::sine_raster(), 50.0)),
        (
            "circle_r20_0.05mm_x8",
            (0..8)
                .flat_map(|_| moves(&reference::circle_chords(20.0, 0.05), 50.0))
                .collect(),
        ),
        ("wavy_spiral_100k", moves(&wavy_spiral(100_000), 150.0)),
    ];
    let mut g = c.benchmark_group("smooth");
    g.sample_size(10);
    for (name, m) in &cases {
        let smoothed = plan(m, Some(smoothing), 2000);
        println!("{name}: {} moves, {smoothed} smoothed", m.len());
        g.throughput(Throughput::Elements(m.len() as u64));
        g.bench_function(format!("{name}/smoothed"), |b| {
            b.iter(|| plan(m, Some(smoothing), 2000))
        });
        g.bench_function(format!("{name}/as_programmed"), |b| {
            b.iter(|| plan(m, None, 2000))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
