//! Invariants of the interpolators and the sampler, over random curves,
//! random feeds and random programs.

#[path = "support/proptest_ci.rs"]
mod proptest_ci;

use kerf_config::Interpolator as Kind;
use kerf_geom::{Arc, Cursor, Geometry, Line, Nurbs, Path, Point};
use kerf_interp::{
    Advance, AnyInterpolator, ConstantFeed, FeedSource, Interpolator, Motion, Sample, Sampler,
    Segment, SegmentKind, State, StepReport,
};
use proptest::prelude::*;

type P3 = Point<3>;

/// A random clamped NURBS of degree 1..=5 starting at `start`.
fn arb_nurbs(start: P3) -> impl Strategy<Value = Nurbs<3>> {
    (1usize..=5).prop_flat_map(move |p| {
        (p + 1..p + 9).prop_flat_map(move |n| {
            let points = prop::collection::vec(prop::array::uniform3(-50.0f64..50.0), n - 1);
            let weights = prop::collection::vec(0.3f64..4.0, n);
            let gaps = prop::collection::vec(0.1f64..1.0, n - p);
            (points, weights, gaps).prop_map(move |(points, weights, gaps)| {
                let mut pts = vec![start];
                pts.extend(points.iter().map(|a| start + P3::from(*a)));
                let total: f64 = gaps.iter().sum();
                let mut knots = vec![0.0; p + 1];
                let mut acc = 0.0;
                for g in &gaps[..n - p - 1] {
                    acc += g;
                    knots.push(acc / total);
                }
                knots.extend(vec![1.0; p + 1]);
                Nurbs::new(p, pts, weights, knots).unwrap()
            })
        })
    })
}

fn kinds() -> impl Strategy<Value = Kind> {
    prop::sample::select(Kind::ALL.to_vec())
}

/// A feed source whose step changes every sample (cycling through `steps`).
struct Varying {
    steps: Vec<f64>,
    i: usize,
    reports: Vec<StepReport<3>>,
}

impl FeedSource<3> for Varying {
    fn begin(&mut self, _line: u32, _motion: &Motion<3>) {}
    fn step_mm(&mut self, _motion: &Motion<3>, _at: &State<3>) -> f64 {
        self.i += 1;
        self.steps[self.i % self.steps.len()]
    }
    fn advanced(&mut self, _motion: &Motion<3>, report: &StepReport<3>) {
        self.reports.push(*report);
    }
}

proptest! {
    #![proptest_config(crate::proptest_ci::config(64))]

    /// Every state an interpolator reaches is on the curve at its parameter,
    /// the parameter only grows, and the last state is the end point.
    #[test]
    fn interpolators_never_leave_the_curve(
        curve in arb_nurbs(P3::zeros()),
        kind in kinds(),
        steps in prop::collection::vec(0.05f64..3.0, 1..8),
    ) {
        let mut interp = AnyInterpolator::new(kind);
        let mut at = State::at_start(&curve);
        let mut check = Cursor::new();
        let scale = curve.control_box().max.abs().max() + 1.0;
        for i in 0..200_000usize {
            let u = at.u;
            let r = interp.advance(&curve, &mut at, steps[i % steps.len()]);
            prop_assert!(at.u > u, "u went from {u} to {}", at.u);
            if r == Advance::End {
                prop_assert_eq!(at.u, curve.domain().1);
                prop_assert_eq!(at.point, curve.end());
                return Ok(());
            }
            prop_assert!(at.u < curve.domain().1);
            let on = curve.point(at.u, &mut check);
            prop_assert!((on - at.point).norm() <= 1e-12 * scale, "{} vs {}", on, at.point);
        }
        prop_assert!(false, "never reached the end");
    }

    /// The exact interpolator's chords have the asked length, to rounding,
    /// with a feed that changes every step; the last is not longer.
    #[test]
    fn exact_chords_have_the_asked_length(curve in arb_nurbs(P3::zeros()), steps in prop::collection::vec(0.05f64..2.0, 1..8)) {
        let segment = Segment { line: 1, kind: SegmentKind::Motion(Motion { path: curve.clone().into(), feed_mm_s: 1.0, rapid: false }) };
        let feed = Varying { steps: steps.clone(), i: 0, reports: Vec::new() };
        let mut s = Sampler::new(curve.start(), std::iter::once(segment), AnyInterpolator::new(Kind::Exact), feed, 0.001);
        let n = s.by_ref().count();
        let reports = &s.feed_source().reports;
        prop_assert_eq!(reports.len(), n - 1);
        for (i, r) in reports.iter().enumerate() {
            let asked = steps[(i + 1) % steps.len()];
            if r.reached_end {
                prop_assert_eq!(i, reports.len() - 1);
                prop_assert!(r.chord_mm <= asked * (1.0 + 1e-9));
            } else {
                prop_assert!((r.chord_mm - asked).abs() <= 1e-9 * asked.max(1.0), "step {i}: {} vs {asked}", r.chord_mm);
            }
        }
    }
}

/// A random program: connected lines, arcs, NURBS and dwells.
fn arb_program() -> impl Strategy<Value = Vec<Segment<3>>> {
    let piece = prop_oneof![
        prop::array::uniform3(-20.0f64..20.0).prop_map(|d| (0u8, d, 0.0)),
        (prop::array::uniform3(-20.0f64..20.0), 0.1f64..3.0).prop_map(|(d, c)| (1u8, d, c)),
        Just((2u8, [0.0; 3], 0.0)),
        (0.0f64..0.01).prop_map(|s| (3u8, [0.0; 3], s)),
    ];
    (
        prop::collection::vec(piece, 1..8),
        prop::collection::vec(any::<u64>(), 8),
        prop::collection::vec(1.0f64..400.0, 8),
    )
        .prop_map(|(pieces, seeds, feeds)| {
            let mut at = P3::zeros();
            let mut out = Vec::new();
            for (i, (kind, d, c)) in pieces.into_iter().enumerate() {
                let line = i as u32 + 1;
                let feed_mm_s = feeds[i];
                let to = at + P3::from(d);
                let path: Geometry<3> = match kind {
                    0 => Line::new(at, to).into(),
                    1 => {
                        let centre = [at.x + c, at.y - c];
                        match Arc::new(at, to, [0, 1], centre, seeds[i] % 2 == 0, 0) {
                            Some(a) => a.into(),
                            None => Line::new(at, to).into(),
                        }
                    }
                    2 => {
                        let s = seeds[i];
                        let f = |k: u64| ((s >> k) % 17) as f64 - 8.0;
                        let pts = vec![
                            at,
                            at + P3::new(f(0), f(8), f(16)),
                            at + P3::new(f(24), f(32), 1.0),
                            at + P3::new(f(40), f(48), 2.0),
                        ];
                        Nurbs::new(
                            2,
                            pts,
                            vec![1.0, 2.0, 0.5, 1.0],
                            vec![0., 0., 0., 0.5, 1., 1., 1.],
                        )
                        .unwrap()
                        .into()
                    }
                    _ => {
                        out.push(Segment {
                            line,
                            kind: SegmentKind::Dwell { seconds: c },
                        });
                        continue;
                    }
                };
                at = path.end();
                out.push(Segment {
                    line,
                    kind: SegmentKind::Motion(Motion {
                        path,
                        feed_mm_s,
                        rapid: false,
                    }),
                });
            }
            out
        })
}

fn run(program: Vec<Segment<3>>, kind: Kind, period_s: f64) -> Vec<Sample<3>> {
    Sampler::new(
        P3::zeros(),
        program.into_iter(),
        AnyInterpolator::new(kind),
        ConstantFeed::new(period_s),
        period_s,
    )
    .collect()
}

proptest! {
    #![proptest_config(crate::proptest_ci::config(64))]

    /// The stream ends exactly (bit for bit) on the programmed end point.
    #[test]
    fn sample_stream_ends_on_the_programmed_end_point(program in arb_program(), kind in kinds(), period_ms in 0.5f64..4.0) {
        let end = program.iter().rev().find_map(|s| match &s.kind {
            SegmentKind::Motion(m) => Some(m.path.end()),
            SegmentKind::Dwell { .. } => None,
        }).unwrap_or(P3::zeros());
        let samples = run(program, kind, period_ms * 1e-3);
        prop_assert_eq!(samples.last().unwrap().position, end);
    }

    /// Samples are numbered 0, 1, 2, ... at t = k Ts; every motion segment's
    /// end point is emitted exactly once, as its last sample; outside dwells no
    /// two consecutive samples are the same point; no step is longer than the
    /// feed allows (exact interpolator: no sample is missing).
    #[test]
    fn samples_are_never_duplicated_or_missing(program in arb_program(), kind in kinds(), period_ms in 0.5f64..4.0) {
        let period_s = period_ms * 1e-3;
        // Zero-length motions take no sample.
        let motions: Vec<(u32, P3, f64)> = program.iter().filter_map(|s| match &s.kind {
            SegmentKind::Motion(m) if m.path.length() > 0.0 => Some((s.line, m.path.end(), m.feed_mm_s * period_s)),
            SegmentKind::Motion(_) => None,
            SegmentKind::Dwell { .. } => None,
        }).collect();
        let dwell_lines: Vec<u32> = program.iter().filter(|s| matches!(s.kind, SegmentKind::Dwell { .. })).map(|s| s.line).collect();
        let samples = run(program, kind, period_s);
        for (k, s) in samples.iter().enumerate() {
            prop_assert_eq!(s.index, k as u64);
            prop_assert_eq!(s.t_s, k as f64 * period_s);
        }
        for w in samples.windows(2) {
            if !dwell_lines.contains(&w[1].line) {
                let chord = (w[1].position - w[0].position).norm();
                prop_assert!(chord > 0.0, "sample {} repeats sample {}", w[1].index, w[0].index);
                let (_, _, step) = motions.iter().find(|m| m.0 == w[1].line).copied().unwrap();
                // The Taylor steps' length is only approximate (far off where a
                // radius is near the step length); the exact one's is not.
                if kind == Kind::Exact {
                    prop_assert!(chord <= step * (1.0 + 1e-9), "a step of {chord} mm at {step} mm per step");
                }
            }
        }
        for (line, end, _) in &motions {
            let of_line: Vec<&Sample<3>> = samples.iter().filter(|s| s.line == *line).collect();
            prop_assert!(!of_line.is_empty());
            prop_assert_eq!(of_line.last().unwrap().position, *end);
            prop_assert_eq!(of_line.iter().filter(|s| s.position == *end).count(), 1);
        }
    }
}

#[test]
fn dwell_holds_for_its_samples() {
    let line = Line::new(P3::zeros(), P3::new(1.0, 0.0, 0.0));
    let program = vec![
        Segment {
            line: 1,
            kind: SegmentKind::Motion(Motion {
                path: line.into(),
                feed_mm_s: 100.0,
                rapid: false,
            }),
        },
        Segment {
            line: 2,
            kind: SegmentKind::Dwell { seconds: 0.3 },
        },
    ];
    let samples = run(program, Kind::Exact, 0.001);
    // 0 (start), 10 steps of 0.1 mm, then 300 holding samples.
    assert_eq!(samples.len(), 1 + 10 + 300);
    assert!(
        samples[11..]
            .iter()
            .all(|s| s.position == P3::new(1.0, 0.0, 0.0) && s.line == 2)
    );
}

#[test]
fn zero_length_moves_take_no_sample() {
    let program = vec![
        Segment {
            line: 1,
            kind: SegmentKind::Motion(Motion {
                path: Line::new(P3::zeros(), P3::zeros()).into(),
                feed_mm_s: 10.0,
                rapid: true,
            }),
        },
        Segment {
            line: 2,
            kind: SegmentKind::Motion(Motion {
                path: Line::new(P3::zeros(), P3::new(0.5, 0.0, 0.0)).into(),
                feed_mm_s: 100.0,
                rapid: false,
            }),
        },
    ];
    let samples = run(program, Kind::FirstOrder, 0.001);
    assert_eq!(samples.len(), 6);
    assert!(samples[1..].iter().all(|s| s.line == 2));
}

/// A curve whose first two control points coincide has C'(0) = 0: the Taylor
/// steps are infinite there. Every interpolator still walks the whole curve,
/// and the exact one keeps every chord at the asked length.
#[test]
fn a_cusp_at_the_start_is_crossed() {
    let c = Nurbs::new(
        2,
        vec![
            P3::zeros(),
            P3::zeros(),
            P3::new(0.0, 7.0, 1.0),
            P3::new(-5.0, 2.0, 2.0),
        ],
        vec![1.0, 2.0, 0.5, 1.0],
        vec![0., 0., 0., 0.5, 1., 1., 1.],
    )
    .unwrap();
    let step = 1.3158;
    for kind in Kind::ALL {
        let mut interp = AnyInterpolator::new(kind);
        let mut at = State::at_start(&c);
        let mut chords = Vec::new();
        loop {
            let p0 = at.point;
            let r = interp.advance(&c, &mut at, step);
            chords.push((at.point - p0).norm());
            if r == Advance::End {
                break;
            }
        }
        assert_eq!(at.point, c.end(), "{kind:?}");
        assert!(
            interp.stats().fallbacks <= 1,
            "{kind:?}: {:?}",
            interp.stats()
        );
        if kind == Kind::Exact {
            let full = &chords[..chords.len() - 1];
            assert!(full.iter().all(|l| (l - step).abs() < 1e-12), "{chords:?}");
        }
    }
}

/// Records every step report.
struct Recorder {
    step_mm: f64,
    reports: Vec<StepReport<3>>,
}

impl FeedSource<3> for Recorder {
    fn begin(&mut self, _line: u32, _motion: &Motion<3>) {}
    fn step_mm(&mut self, _motion: &Motion<3>, _at: &State<3>) -> f64 {
        self.step_mm
    }
    fn advanced(&mut self, _motion: &Motion<3>, report: &StepReport<3>) {
        self.reports.push(*report);
    }
}

/// The cheap arc length of a step (chord and end tangents) against the
/// adaptive quadrature, on the thesis curve at 0.4 mm per step; and their
/// sums against the curve's length.
#[test]
fn step_arc_estimate_tracks_the_true_arc_length() {
    let curve: Nurbs<3> = kerf_geom::reference::thesis(kerf_geom::reference::THESIS_WEIGHTS);
    let path: Geometry<3> = curve.into();
    let segment = Segment {
        line: 1,
        kind: SegmentKind::Motion(Motion {
            path: path.clone(),
            feed_mm_s: 200.0,
            rapid: false,
        }),
    };
    let feed = Recorder {
        step_mm: 0.4,
        reports: Vec::new(),
    };
    let mut s = Sampler::new(
        P3::zeros(),
        std::iter::once(segment),
        AnyInterpolator::new(Kind::Exact),
        feed,
        0.002,
    );
    s.by_ref().for_each(drop);
    let reports = &s.feed_source().reports;
    let (mut worst, mut sum) = (0.0f64, 0.0);
    for r in reports {
        let exact = path.arc_length(r.u_from, r.u_to);
        worst = worst.max((r.arc_mm() - exact).abs());
        sum += r.arc_mm();
        assert!(r.arc_mm() >= r.chord_mm);
    }
    // 4.9e-8 mm at worst (where the curvature changes fastest), 1.2e-6 mm
    // over the 1264 mm.
    assert!(worst < 1e-7, "worst step error {worst:e} mm");
    assert!(
        (sum - path.length()).abs() < 1e-5,
        "{sum} vs {}",
        path.length()
    );
}
