//! The planner fuzz target's property on random inputs, without cargo-fuzz:
//! `cargo run --release -p kerf-interp --example planner_soak [CASES] [SEED]`.
//! Every failing input is written to `target/planner-soak/` (replay one with
//! `cargo fuzz run -s none planner FILE`, or drop it in `fuzz/corpus/planner/`
//! for the fixed replay in CI); the last line counts them.

#[path = "../../../fuzz/fuzz_targets/planner_case.rs"]
mod planner_case;

/// One line per move of a case, and its machine.
fn describe(case: &planner_case::Case) {
    let c = &case.config;
    println!(
        "period {} s, chord {} mm, corner {} mm, lookahead {}",
        c.period_s, c.chord_tolerance_mm, c.corner_tolerance_mm, c.lookahead_moves
    );
    for a in &c.axes {
        println!(
            "  axis {}: v {} a {} j {}",
            a.name, a.max_velocity_mm_s, a.max_accel_mm_s2, a.max_jerk_mm_s3
        );
    }
    use kerf_gcode::canonical::MoveKind;
    for m in &case.moves {
        let p = |p: &kerf_gcode::canonical::Position| {
            format!("({:.6}, {:.6}, {:.6})", p.0[0], p.0[1], p.0[2])
        };
        match &m.kind {
            MoveKind::Rapid(g) => println!("{}: G0 {} -> {}", m.line, p(&g.from), p(&g.to)),
            MoveKind::Line {
                geometry: g,
                feed_mm_s,
                path,
            } => {
                println!(
                    "{}: G1 {} -> {} F{feed_mm_s} mm/s {path:?}",
                    m.line,
                    p(&g.from),
                    p(&g.to)
                )
            }
            MoveKind::Arc {
                geometry: g,
                feed_mm_s,
                path,
            } => println!(
                "{}: arc {:?} cw {} {} -> {} centre {:?} turns {} F{feed_mm_s} {path:?}",
                m.line,
                g.plane,
                g.clockwise,
                p(&g.from),
                p(&g.to),
                g.center,
                g.extra_turns
            ),
            MoveKind::Nurbs {
                geometry: g,
                feed_mm_s,
                path,
            } => println!(
                "{}: NURBS degree {} points {:?} weights {:?} knots {:?} F{feed_mm_s} {path:?}",
                m.line,
                g.curve.degree(),
                g.curve
                    .points()
                    .iter()
                    .map(|q| [q[0], q[1], q[2]])
                    .collect::<Vec<_>>(),
                g.curve.weights(),
                g.curve.knots()
            ),
            k => println!("{}: {k:?}", m.line),
        }
    }
}

fn main() {
    let mut args = std::env::args().skip(1);
    if let Some(file) = std::env::args()
        .nth(2)
        .filter(|_| std::env::args().nth(1).as_deref() == Some("replay"))
    {
        let data = std::fs::read(&file).expect("the case file");
        let case = planner_case::case(&data).expect("a case");
        describe(&case);
        if std::env::var_os("SOAK_PRINT").is_some() {
            let c = &case.config;
            let mut s = kerf_interp::PlannedSampler::<3, _>::new(
                c,
                kerf_geom::Point::zeros(),
                kerf_interp::AnyInterpolator::new(c.interpolator),
            )
            .unwrap()
            .with_verify(false);
            for m in &case.moves {
                s.push(m.clone()).unwrap();
            }
            s.flush();
            if std::env::var_os("SOAK_NODES").is_some() {
                s.planner_mut().refresh();
                for n in s.planner().window().iter() {
                    println!(
                        "node s={:.3e} vlim={:.3e} {:?} env={:.3e} k={:.3e}",
                        n.s_mm,
                        n.v_limit_mm_s,
                        n.limit,
                        n.envelope_mm_s,
                        n.curvature.norm()
                    );
                }
            }
            let mut k = 0;
            while let Ok(Some(item)) = s.next_item() {
                if let kerf_interp::PlannedItem::Sample(x) = item {
                    let p = s.last_plan();
                    println!(
                        "{k} line {} pos {:?} plan {:?}",
                        x.line,
                        x.position.as_slice(),
                        p.map(|p| (p.motion, p.piece, p.limit))
                    );
                    k += 1;
                    if k > 400 {
                        break;
                    }
                }
            }
        }
        match planner_case::run(&case) {
            Ok(o) => println!("ok: {o:?}"),
            Err(e) => println!("FAILED: {e}"),
        }
        return;
    }
    let cases: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(1000);
    let mut x: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(1) | 1;
    let mut next = || {
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/planner-soak");
    std::fs::create_dir_all(&dir).expect("target/planner-soak");
    let (mut run, mut failed, mut periods) = (0u64, 0u64, 0u64);
    let mut worst = 0.0f64;
    for k in 0..cases {
        let len = 32 + (next() % 224) as usize;
        let data: Vec<u8> = (0..len).map(|_| (next() >> 56) as u8).collect();
        let Some(case) = planner_case::case(&data) else {
            continue;
        };
        run += 1;
        match planner_case::run(&case) {
            Ok(o) => {
                periods += o.periods;
                worst = worst.max(o.periods as f64 / o.bound_periods as f64);
            }
            Err(e) => {
                failed += 1;
                let path = dir.join(format!("case-{k}"));
                std::fs::write(&path, &data).expect("write the case");
                println!("case {k} ({}): {e}", path.display());
            }
        }
    }
    println!(
        "{cases} inputs, {run} cases run, {failed} failed; {periods} periods; at most {worst:.3} of the period bound"
    );
}
