//! One NURBS evaluation with two derivatives (C, C', C''): kerf against the
//! curvo crate's rational derivatives, on the same curves in the same run.
//!
//! `cargo bench -p kerf-geom --bench eval`
//!
//! Each iteration evaluates 1000 parameters walking forward along the curve,
//! so criterion's time per element is the time of one evaluation. "walking"
//! keeps the span hint between calls (kerf's Cursor, curvo's CurveEvaluator);
//! "search" pays a full span search per call (kerf with a fresh Cursor,
//! curvo's NurbsCurve::rational_derivatives).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use curvo::prelude::NurbsCurve3D;
use kerf_geom::{Cursor, Nurbs, Path, Point};
use nalgebra::Point4;

/// The thesis' section 6.2 curve: degree 2, 7 control points, weights up to 25.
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
    let points = pts
        .iter()
        .map(|&(x, y)| Point::<3>::new(x, y, 0.0))
        .collect();
    let weights = vec![1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0];
    Nurbs::new(
        2,
        points,
        weights,
        vec![0.0, 0.0, 0.0, 0.25, 0.5, 0.5, 0.75, 1.0, 1.0, 1.0],
    )
    .unwrap()
}

/// A degree-3, 3-axis NURBS with 50 control points, non-uniform knots and
/// weights from 0.5 to 2 (a wobbly rising spiral).
fn spiral50() -> Nurbs<3> {
    let n = 50;
    let points = (0..n)
        .map(|i| {
            let t = i as f64 * 0.25;
            Point::<3>::new(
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

fn bench(c: &mut Criterion) {
    const N: usize = 1000;
    for (name, curve) in [("thesis", thesis()), ("spiral50", spiral50())] {
        let peer = to_curvo(&curve);
        let (lo, hi) = curve.domain();
        let us: Vec<f64> = (0..N)
            .map(|i| lo + (hi - lo) * (i as f64 + 0.5) / N as f64)
            .collect();
        // Same numbers from both (to rounding).
        for &u in &us {
            let ours = curve.derivs::<3>(u, &mut Cursor::new());
            let theirs = peer.rational_derivatives(u, 2);
            for k in 0..3 {
                let diff = (ours[k] - theirs[k]).norm();
                assert!(diff <= 1e-9 * ours[k].norm().max(1.0), "{name} u={u} k={k}");
            }
        }
        let mut g = c.benchmark_group(format!("eval_c_c1_c2/{name}"));
        g.throughput(Throughput::Elements(N as u64));
        g.bench_function("kerf walking", |b| {
            b.iter(|| {
                let mut cursor = Cursor::new();
                for &u in &us {
                    black_box(curve.derivs::<3>(black_box(u), &mut cursor));
                }
            })
        });
        g.bench_function("curvo walking", |b| {
            b.iter(|| {
                let mut ev = peer.evaluator();
                for &u in &us {
                    black_box(ev.rational_derivatives(black_box(u), 2));
                }
            })
        });
        g.bench_function("kerf search", |b| {
            b.iter(|| {
                for &u in &us {
                    black_box(curve.derivs::<3>(black_box(u), &mut Cursor::new()));
                }
            })
        });
        g.bench_function("curvo search", |b| {
            b.iter(|| {
                for &u in &us {
                    black_box(peer.rational_derivatives(black_box(u), 2));
                }
            })
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(2)).warm_up_time(std::time::Duration::from_millis(500));
    targets = bench
}
criterion_main!(benches);
