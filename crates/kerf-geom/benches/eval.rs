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
use kerf_geom::{Cursor, Nurbs, Path};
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

fn bench(c: &mut Criterion) {
    const N: usize = 1000;
    for (name, curve) in [
        (
            "thesis",
            kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS),
        ),
        ("spiral50", kerf_geom::reference::spiral50()),
    ] {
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
