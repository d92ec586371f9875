use kerf_geom::{Geometry, Line, Point};
use kerf_plan::{Limits, Output, PlanMove, Planner};
type P3 = Point<3>;
#[test]
fn an_exact_stop_corner_is_left_again() {
    let limits = Limits::<3>::uniform(0.001, 200.0, 2000.0, 50_000.0);
    let mut p = Planner::new(limits);
    let a = P3::new(0.0, 0.0, 0.0);
    let b = P3::new(10.0, 0.0, 0.0);
    let c = P3::new(10.0, 10.0, 0.0);
    p.push(PlanMove {
        line: 1,
        geometry: Geometry::Line(Line::new(a, b)),
        feed_mm_s: 100.0,
        blend_tolerance_mm: None,
    })
    .unwrap();
    p.push(PlanMove {
        line: 2,
        geometry: Geometry::Line(Line::new(b, c)),
        feed_mm_s: 100.0,
        blend_tolerance_mm: None,
    })
    .unwrap();
    p.flush();
    let mut n = 0;
    let mut last = 0.0;
    while let Some(out) = p.next_output() {
        if let Output::Sample(s) = out {
            n += 1;
            last = s.motion.s_mm;
            if n > 100_000 {
                let w = p.window();
                for node in w.iter() {
                    eprintln!(
                        "node s={} v_limit={} env={} brk={} t={:?}",
                        node.s_mm,
                        node.v_limit_mm_s,
                        node.envelope_mm_s,
                        node.braking_mm_s2,
                        node.tangent.as_slice()
                    );
                }
                panic!("stuck at {:?} {:?}", s.motion, p.generator().stats());
            }
        }
    }
    assert_eq!(last, 20.0);
}

#[test]
fn a_hold_comes_to_rest_and_resumes() {
    let limits = Limits::<3>::uniform(0.001, 200.0, 2000.0, 50_000.0);
    let mut p = Planner::new(limits);
    let a = P3::new(0.0, 0.0, 0.0);
    let b = P3::new(100.0, 0.0, 0.0);
    p.push(PlanMove {
        line: 1,
        geometry: Geometry::Line(Line::new(a, b)),
        feed_mm_s: 150.0,
        blend_tolerance_mm: None,
    })
    .unwrap();
    p.flush();
    let mut n = 0;
    while let Some(out) = p.next_output() {
        if let Output::Sample(s) = out {
            n += 1;
            if n == 300 {
                p.hold();
            }
            if n > 300 && n % 20 == 0 {
                eprintln!("{n} {:?} held {}", s.motion, p.is_held());
            }
            assert!(n < 5000, "never came to rest");
        }
    }
    assert!(p.is_held());
    let held_at = p.generator().motion().s_mm;
    assert!(held_at > 10.0 && held_at < 100.0, "{held_at}");
    p.resume();
    let mut last = held_at;
    while let Some(out) = p.next_output() {
        if let Output::Sample(s) = out {
            last = s.motion.s_mm;
        }
    }
    assert_eq!(last, 100.0);
}

#[test]
fn dwell_samples_carry_the_dwell_line_at_rest() {
    use kerf_plan::{Action, Limit};
    let limits = Limits::<3>::uniform(0.001, 200.0, 2000.0, 50_000.0);
    let mut p = Planner::new(limits);
    let a = P3::new(0.0, 0.0, 0.0);
    let b = P3::new(5.0, 0.0, 0.0);
    p.push(PlanMove {
        line: 1,
        geometry: Geometry::Line(Line::new(a, b)),
        feed_mm_s: 50.0,
        blend_tolerance_mm: Some(0.01),
    })
    .unwrap();
    p.push_action(2, Action::Dwell { seconds: 0.1 });
    p.flush();
    let mut dwell = Vec::new();
    let mut after_action = false;
    while let Some(out) = p.next_output() {
        match out {
            Output::Action { line: 2, .. } => after_action = true,
            Output::Sample(s) if after_action => dwell.push(s),
            _ => {}
        }
    }
    assert_eq!(dwell.len(), 100, "0.1 s at 1 ms");
    for s in &dwell {
        assert_eq!(s.line, 2);
        assert_eq!(s.limit, Limit::End);
        assert_eq!(s.motion.s_mm, 5.0);
        assert_eq!(s.motion.v_mm_s, 0.0);
    }
}

/// Runs G1 moves through `points` at 50 mm/s (shipped limits) with the given
/// corner tolerance; returns the sample count and how many samples inside
/// the path are at rest.
fn polyline_run(points: &[P3], tolerance_mm: Option<f64>) -> (usize, usize) {
    let limits = Limits::<3>::uniform(0.001, 200.0, 2000.0, 50_000.0);
    let mut p = Planner::new(limits);
    for (i, w) in points.windows(2).enumerate() {
        p.push(PlanMove {
            line: i as u32 + 1,
            geometry: Geometry::Line(Line::new(w[0], w[1])),
            feed_mm_s: 50.0,
            blend_tolerance_mm: tolerance_mm,
        })
        .unwrap();
    }
    p.flush();
    let mut v = Vec::new();
    while let Some(out) = p.next_output() {
        if let Output::Sample(s) = out {
            v.push(s.motion.v_mm_s);
            assert!(v.len() < 1_000_000, "stuck");
        }
    }
    let interior = &v[1..v.len() - 1];
    (v.len(), interior.iter().filter(|&&x| x == 0.0).count())
}

#[test]
fn a_right_angle_within_a_tight_tolerance_is_a_stop_not_a_crawl() {
    // A raster's row ends: the blend of a 90 deg corner within 0.01 mm is
    // 0.046 mm long and its change of curvature caps it at 0.74 mm/s (62 ms
    // per corner, on top of slowing down to it); stopping on the corner is
    // quicker.
    let zigzag = [
        P3::new(0.0, 0.0, 0.0),
        P3::new(10.0, 0.0, 0.0),
        P3::new(10.0, 1.0, 0.0),
        P3::new(0.0, 1.0, 0.0),
        P3::new(0.0, 2.0, 0.0),
    ];
    let (blended, rests) = polyline_run(&zigzag, Some(0.01));
    let (exact, exact_rests) = polyline_run(&zigzag, None);
    assert_eq!(exact_rests, 3);
    assert_eq!(rests, 3, "each right angle is a stop");
    assert!(
        blended <= exact,
        "{blended} samples against {exact} stopping"
    );
}

#[test]
fn blending_a_corner_never_takes_longer_than_stopping_at_it() {
    // Every deflection and tolerance: the planner picks the quicker of the
    // blend and the stop, and a slight corner is still crossed moving.
    for deg in [2.0, 5.0, 20.0, 45.0, 90.0, 135.0, 160.0] {
        let t = f64::to_radians(deg);
        let path = [
            P3::new(0.0, 0.0, 0.0),
            P3::new(10.0, 0.0, 0.0),
            P3::new(10.0 + 10.0 * t.cos(), 10.0 * t.sin(), 0.0),
        ];
        let (exact, _) = polyline_run(&path, None);
        for tol in [0.001, 0.01, 0.05, 0.2] {
            let (blended, rests) = polyline_run(&path, Some(tol));
            // A period either way: the blend and the stop land on samples
            // differently.
            assert!(
                blended <= exact + 1,
                "{deg} deg within {tol} mm: {blended} samples, {exact} stopping"
            );
            if deg <= 5.0 && tol >= 0.01 {
                assert_eq!(rests, 0, "{deg} deg within {tol} mm is crossed moving");
            }
        }
    }
}
