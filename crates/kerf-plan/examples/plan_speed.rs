//! Quick timing of planning alone:
//! cargo run --release -p kerf-plan --example plan_speed [N] [refresh every K moves]
use kerf_geom::{Geometry, Line, Point};
use kerf_plan::{Limits, PlanMove, Planner};
type P3 = Point<3>;
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10_000);
    let every: usize = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1);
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
    let limits = Limits::<3>::uniform(0.001, 200.0, 2000.0, 50_000.0);
    let mut planner = Planner::new(limits);
    let t0 = std::time::Instant::now();
    for (i, m) in moves.into_iter().enumerate() {
        planner.push(m).unwrap();
        if i % every == 0 {
            planner.refresh();
        }
        if planner.pieces_ahead() > 2000 {
            planner.forget_behind(2000);
        }
        if i % (n / 10).max(1) == 0 {
            eprintln!("{i} {:?} window {}", t0.elapsed(), planner.window().len());
        }
    }
    planner.flush();
    planner.refresh();
    let dt = t0.elapsed().as_secs_f64();
    println!(
        "{n} moves in {dt:.3} s: {:.0} moves/s; window {} nodes; backward pass visited {} nodes",
        n as f64 / dt,
        planner.window().len(),
        planner.window().visited()
    );
}
