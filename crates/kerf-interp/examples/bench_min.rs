//! Interpolator and evaluation timings as the minimum over many repetitions:
//! a figure that other processes on a shared machine can only make larger,
//! so it is steadier than a mean when the machine is busy. The criterion
//! benches (`cargo bench -p kerf-interp --bench interp`, `cargo bench -p
//! kerf-geom --bench eval`) measure the same loops.
//!
//! `cargo run --release -p kerf-interp --example bench_min`

use std::hint::black_box;

use curvo::prelude::NurbsCurve3D;
use kerf_geom::{Cursor, Nurbs, Path};
use kerf_interp::{Advance, Exact, FirstOrder, Interpolator, SecondOrder, SpeedControlled, State};
use nalgebra::Point4;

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
    let curves = [
        (
            "thesis",
            kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS),
            0.4,
        ),
        ("spiral50", kerf_geom::reference::spiral50(), 0.2),
    ];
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
