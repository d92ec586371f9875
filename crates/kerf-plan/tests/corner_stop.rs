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
