//! Interpolator and evaluation timings as the minimum over many repetitions:
//! a figure that other processes on a shared machine can only make larger,
//! so it is steadier than a mean when the machine is busy. The criterion
//! benches (`cargo bench -p kerf-interp --bench interp`, `cargo bench -p
//! kerf-geom --bench eval`) measure the same loops.
//!
//! `cargo run --release -p kerf-interp --example bench_min`

use std::hint::black_box;

use curvo::prelude::NurbsCurve3D;
use kerf_geom::{Cursor, Nurbs, Path, Point};
use kerf_interp::{Advance, Exact, FirstOrder, Interpolator, SecondOrder, SpeedControlled, State};
use nalgebra::Point4;

type P3 = Point<3>;

fn thesis() -> Nurbs<3> {
    let pts = [
        (0., 0.),
        (-150., -150.),
        (-150., 150.),
        (0., 0.),
        (150., -150.),
        (150., 150.),
        (0., 0.),
    ];
    let points = pts.iter().map(|&(x, y)| P3::new(x, y, 0.0)).collect();
    let weights = vec![1., 25., 25., 1., 25., 25., 1.];
    Nurbs::new(
        2,
        points,
        weights,
        vec![0.0, 0.0, 0.0, 0.25, 0.5, 0.5, 0.75, 1.0, 1.0, 1.0],
    )
    .unwrap()
}

/// Degree 3, 50 control points, non-uniform knots, weights 0.5 .. 2 (the
/// benches' curve).
fn spiral50() -> Nurbs<3> {
    let n = 50;
    let points = (0..n)
        .map(|i| {
            let t = i as f64 * 0.25;
            P3::new(
                100.0 * t.cos() + 10.0 * (3.0 * t).sin(),
                100.0 * t.sin(),
                5.0 * t,
            )
        })
        .collect();
    let weights = (0..n).map(|i| 0.5 + ((i * 37) % 11) as f64 / 7.0).collect();
    let mut knots = vec![0.0; 4];
    let m = n - 3;
    knots.extend((1..m).map(|j| (j as f64 + 0.3 * (j as f64).sin()) / m as f64));
    knots.extend([1.0; 4]);
    Nurbs::new(3, points, weights, knots).unwrap()
}

fn to_curvo(c: &Nurbs<3>) -> NurbsCurve3D<f64> {
    let pts = c
        .points()
        .iter()
        .zip(c.weights())
        .map(|(p, &w)| Point4::new(p.x * w, p.y * w, p.z * w, w))
        .collect();
    NurbsCurve3D::try_new(c.degree(), pts, c.knots().to_vec()).unwrap()
}

/// Nanoseconds per item: the fastest of `reps` runs of `f` over `n` items.
fn min_ns(n: usize, reps: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t = std::time::Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best / n as f64 * 1e9
}

fn walk<T: Interpolator>(c: &Nurbs<3>, mut interp: T, step_mm: f64) -> u64 {
    let mut at = State::at_start(c);
    let mut n = 0;
    loop {
        n += 1;
        if interp.advance(c, &mut at, black_box(step_mm)) == Advance::End {
            return n;
        }
        black_box(&at.point);
    }
}

fn main() {
    let reps = 400;
    println!(
        "| curve | kerf C,C',C'' walking | curvo walking | ratio | kerf search | curvo search | ratio |"
    );
    println!("|---|---|---|---|---|---|---|");
    let curves = [("thesis", thesis(), 0.4), ("spiral50", spiral50(), 0.2)];
    for (name, c, _) in &curves {
        let peer = to_curvo(c);
        let us: Vec<f64> = (0..1000).map(|i| (i as f64 + 0.5) / 1000.0).collect();
        let kw = min_ns(us.len(), reps, || {
            let mut cur = Cursor::new();
            for &u in &us {
                black_box(c.derivs::<3>(black_box(u), &mut cur));
            }
        });
        let cw = min_ns(us.len(), reps, || {
            let mut ev = peer.evaluator();
            for &u in &us {
                black_box(ev.rational_derivatives(black_box(u), 2));
            }
        });
        let ks = min_ns(us.len(), reps, || {
            for &u in &us {
                black_box(c.derivs::<3>(black_box(u), &mut Cursor::new()));
            }
        });
        let cs = min_ns(us.len(), reps, || {
            for &u in &us {
                black_box(peer.rational_derivatives(black_box(u), 2));
            }
        });
        println!(
            "| {name} | {kw:.1} ns | {cw:.1} ns | {:.2}x | {ks:.1} ns | {cs:.1} ns | {:.2}x |",
            cw / kw,
            cs / ks
        );
    }
    println!();
    println!("| curve | steps | first-order | second-order | speed-controlled | exact |");
    println!("|---|---|---|---|---|---|");
    for (name, c, step) in &curves {
        let n = walk(c, Exact::default(), *step) as usize;
        let fo = min_ns(n, reps / 4, || {
            black_box(walk(c, FirstOrder::default(), *step));
        });
        let so = min_ns(n, reps / 4, || {
            black_box(walk(c, SecondOrder::default(), *step));
        });
        let sc = min_ns(n, reps / 4, || {
            black_box(walk(c, SpeedControlled::default(), *step));
        });
        let ex = min_ns(n, reps / 4, || {
            black_box(walk(c, Exact::default(), *step));
        });
        println!("| {name} | {n} | {fo:.1} ns | {so:.1} ns | {sc:.1} ns | {ex:.1} ns |");
    }
}
