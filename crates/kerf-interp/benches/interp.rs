//! Nanoseconds per sample of each interpolator, on the thesis curve (2 ms,
//! 200 mm/s: 3161 steps) and on a degree-3, 3-axis NURBS with 50 control
//! points (1 ms, 200 mm/s).
//!
//! `cargo bench -p kerf-interp --bench interp`
//!
//! One iteration walks the whole curve with [`Interpolator::advance`] (what
//! the sampler calls per sample); criterion's time per element is the time per
//! sample. The full sampler (with the feed source and the sample struct) is
//! measured too, for the exact interpolator.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use kerf_config::Interpolator as Kind;
use kerf_geom::{Geometry, Nurbs, Path};
use kerf_interp::{
    Advance, AnyInterpolator, ConstantFeed, Exact, FirstOrder, Interpolator, Motion, Sampler,
    SecondOrder, Segment, SegmentKind, SpeedControlled, State,
};

/// Steps along the whole curve; returns the number of steps.
fn walk<T: Interpolator>(curve: &Nurbs<3>, mut interp: T, step_mm: f64) -> u64 {
    let mut at = State::at_start(curve);
    let mut n = 0;
    loop {
        n += 1;
        if interp.advance(curve, &mut at, black_box(step_mm)) == Advance::End {
            return n;
        }
        black_box(&at.point);
    }
}

fn bench(c: &mut Criterion) {
    for (name, curve, step_mm) in [
        (
            "thesis",
            kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS),
            200.0 * 0.002,
        ),
        ("spiral50", kerf_geom::reference::spiral50(), 200.0 * 0.001),
    ] {
        let steps = walk(&curve, Exact::default(), step_mm);
        let mut g = c.benchmark_group(format!("ns_per_sample/{name}"));
        g.throughput(Throughput::Elements(steps));
        g.bench_function("first-order", |b| {
            b.iter(|| walk(&curve, FirstOrder::default(), step_mm))
        });
        g.bench_function("second-order", |b| {
            b.iter(|| walk(&curve, SecondOrder::default(), step_mm))
        });
        g.bench_function("speed-controlled", |b| {
            b.iter(|| walk(&curve, SpeedControlled::default(), step_mm))
        });
        g.bench_function("exact", |b| {
            b.iter(|| walk(&curve, Exact::default(), step_mm))
        });
        g.bench_function("sampler exact", |b| {
            b.iter(|| {
                let motion = Motion {
                    path: Geometry::Nurbs(curve.clone()),
                    feed_mm_s: step_mm,
                    rapid: false,
                };
                let segment = Segment {
                    line: 1,
                    kind: SegmentKind::Motion(motion),
                };
                let s = Sampler::new(
                    curve.start(),
                    std::iter::once(segment),
                    AnyInterpolator::new(Kind::Exact),
                    ConstantFeed::new(1.0),
                    1.0,
                );
                s.fold(0.0, |acc, x| acc + black_box(x.position.x))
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
