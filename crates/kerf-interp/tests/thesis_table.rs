//! The reference table, reproduced from geometry constructed directly (the
//! end-to-end run through G-code is in crates/kerf/tests) and graded by an
//! independent grader.

mod grader;

use grader::{Curve, REFERENCE, check_row, grade};
use kerf_config::Interpolator as Kind;
use kerf_geom::{Geometry, Nurbs, Point};
use kerf_interp::{
    AnyInterpolator, ConstantFeed, Interpolator, Motion, Sampler, Segment, SegmentKind,
};

fn thesis_geometry(uniform: bool) -> Geometry<3> {
    let c = Curve::thesis(if uniform {
        [1.0; 7]
    } else {
        [1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0]
    });
    let points = c.points.iter().map(|p| Point::<3>::from(*p)).collect();
    Nurbs::new(c.degree, points, c.weights.clone(), c.knots.clone())
        .unwrap()
        .into()
}

/// Runs the sampler on the thesis curve; samples as (t, xyz), and the stats.
fn run(
    kind: Kind,
    period_s: f64,
    feed: f64,
    uniform: bool,
) -> (Vec<(f64, [f64; 3])>, kerf_interp::Stats) {
    let motion = Motion {
        path: thesis_geometry(uniform),
        feed_mm_s: feed,
        rapid: false,
    };
    let segment = Segment {
        line: 7,
        kind: SegmentKind::Motion(motion),
    };
    let mut sampler = Sampler::new(
        Point::<3>::zeros(),
        std::iter::once(segment),
        AnyInterpolator::new(kind),
        ConstantFeed::new(period_s),
        period_s,
    );
    let samples = sampler
        .by_ref()
        .map(|s| (s.t_s, [s.position.x, s.position.y, s.position.z]))
        .collect();
    (samples, sampler.interpolator().stats())
}

#[test]
fn thesis_case_has_3162_samples_ending_on_the_end_point() {
    for kind in Kind::ALL {
        let (samples, stats) = run(kind, 0.002, 200.0, false);
        assert_eq!(samples.len(), 3162, "{kind:?}");
        assert_eq!(samples[0], (0.0, [0.0, 0.0, 0.0]));
        assert_eq!(
            samples.last().unwrap().1,
            [0.0, 0.0, 0.0],
            "{kind:?}: last sample is the end point exactly"
        );
        assert_eq!(stats.steps, 3161);
        assert_eq!(
            stats.negative_discriminants, 0,
            "the right cross product never goes negative here"
        );
        assert_eq!(stats.unconverged + stats.fallbacks, 0);
    }
}

#[test]
fn reference_table_reproduces_within_one_percent() {
    for (period_s, feed, uniform, reference) in REFERENCE {
        let curve = Curve::thesis(if uniform {
            [1.0; 7]
        } else {
            [1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0]
        });
        for (which, kind) in Kind::ALL.into_iter().enumerate() {
            let (samples, _) = run(kind, period_s, feed, uniform);
            let report = grade(&samples, &curve, feed);
            check_row(&report, period_s, feed, which, reference[which]);
        }
    }
}

#[test]
fn chord_errors_match_the_reference() {
    // 3.62 / 3.55 / 3.54 / 3.54 um at 2 ms and 200 mm/s.
    let curve = Curve::thesis([1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0]);
    for (kind, expected_um) in Kind::ALL.into_iter().zip([3.62, 3.55, 3.54, 3.54]) {
        let (samples, _) = run(kind, 0.002, 200.0, false);
        let report = grade(&samples, &curve, 200.0);
        let um = report.chord_max * 1e3;
        assert!(
            (um - expected_um).abs() <= 0.01,
            "{kind:?}: chord error {um} um"
        );
    }
}

#[test]
fn speed_ranges_match_the_reference() {
    let curve = Curve::thesis([1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0]);
    let expected = [
        (195.140, 205.167),
        (199.598, 200.151),
        (199.99699, 200.00328),
    ];
    for (kind, (lo, hi)) in Kind::ALL.into_iter().zip(expected) {
        let report = grade(&run(kind, 0.002, 200.0, false).0, &curve, 200.0);
        assert!(
            (report.speed_min - lo).abs() < 1e-3 && (report.speed_max - hi).abs() < 1e-3,
            "{kind:?}: {report:?}"
        );
    }
}

/// The grader is not a rubber stamp: a sample moved 1e-6 mm off the curve,
/// a skipped sample and a missing end point all show.
#[test]
fn grader_catches_faults() {
    let curve = Curve::thesis([1.0, 25.0, 25.0, 1.0, 25.0, 25.0, 1.0]);
    let (good, _) = run(Kind::Exact, 0.002, 200.0, false);
    let mut off = good.clone();
    off[1000].1[0] += 1e-6;
    assert!(grade(&off, &curve, 200.0).radial_max > 9e-7);
    let mut skipped = good.clone();
    skipped.remove(1500);
    for s in skipped.iter_mut().skip(1500) {
        s.0 -= 0.002;
    }
    assert!(grade(&skipped, &curve, 200.0).max_speed_dev > 100.0);
    let short = &good[..good.len() - 1];
    assert!(grade(short, &curve, 200.0).last_to_end > 0.01);
    let name = AnyInterpolator::new(Kind::Exact).name();
    assert_eq!(name, "exact");
}
