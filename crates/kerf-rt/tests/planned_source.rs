//! The planned source through `run_job`: a NURBS program under hold, resume,
//! override and abort, checked on the executed samples (every axis' velocity,
//! acceleration and jerk by finite differences within 0.2% of its limit: the
//! planner commands 99.5% at most, the rest is the finite-difference error, see
//! kerf-interp's tests/planned.rs).

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, parse_line_into};
use kerf_rt::testing::{self, Action, Recorder, Scripted};
use kerf_rt::{Control, LoopConfig, Pacing, Report, Sample, State, planned, run_job};

fn moves(text: &str) -> Vec<Move> {
    let mut interp = Interpreter::new(Default::default());
    let mut block = Block::default();
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        parse_line_into((i + 1) as u32, line.as_bytes(), &mut block).unwrap();
        interp.block(&block, &mut out).unwrap();
    }
    out
}

const THESIS: &str = include_str!("../../../programs/thesis-nurbs.nc");

struct Run {
    report: Report,
    samples: Vec<Sample>,
    states: Vec<(u64, State)>,
}

fn run(script: Vec<(u64, Action)>) -> Run {
    let config = Config::builtin();
    let (feeder, source) = planned::channel(&config, [0.0; 6]).unwrap();
    for mv in moves(THESIS) {
        feeder.try_push(mv).unwrap();
    }
    feeder.finish();
    let control = Control::new();
    let mut source = Scripted::new(source, &control, script);
    let mut rec = Recorder::new(Pacing::AsFastAsPossible);
    let setup = testing::setup_xyz(config.period_s, [0.0; 3]);
    let cfg = LoopConfig::from_config(&config);
    let report = run_job(&mut source, &mut rec, &setup, &cfg, &control).expect("the job starts");
    if report.outcome.is_completed() {
        assert_eq!(feeder.queued(), 0, "every move executed");
    }
    Run {
        report,
        samples: rec.samples(),
        states: source.states,
    }
}

fn assert_within_limits(samples: &[Sample]) {
    let config = Config::builtin();
    if std::env::var("KERF_DEBUG").is_ok() {
        let ts = config.period_s;
        for (k, w) in samples.windows(4).enumerate() {
            for i in 0..3 {
                let j = (w[3].pos_mm[i] - 3.0 * w[2].pos_mm[i] + 3.0 * w[1].pos_mm[i]
                    - w[0].pos_mm[i])
                    / ts.powi(3);
                if j.abs() > config.axes[i].max_jerk_mm_s3 {
                    eprintln!("k={k} axis {i} jerk {j} at {:?}", &w[1].pos_mm[..3]);
                }
            }
        }
    }
    for (i, axis) in config.axes.iter().enumerate() {
        let (v, a, j) = testing::peaks(samples, i);
        assert!(
            v <= axis.max_velocity_mm_s * 1.002,
            "axis {i}: velocity {v}"
        );
        assert!(
            a <= axis.max_accel_mm_s2 * 1.002,
            "axis {i}: acceleration {a}"
        );
        assert!(j <= axis.max_jerk_mm_s3 * 1.002, "axis {i}: jerk {j}");
    }
}

fn act(f: impl FnMut(&Control) + Send + 'static) -> Action {
    Box::new(f)
}

#[test]
fn the_thesis_program_runs_within_every_limit_and_ends_on_its_end_point() {
    let r = run(vec![]);
    assert!(r.report.outcome.is_completed(), "{:?}", r.report.outcome);
    assert_within_limits(&r.samples);
    assert_eq!(&r.samples.last().unwrap().pos_mm[..3], &[0.0, 0.0, 0.0]);
}

#[test]
fn hold_then_resume_along_the_nurbs_is_continuous_and_completes_exactly() {
    let r = run(vec![(2000, act(|c| c.hold())), (3500, act(|c| c.resume()))]);
    assert!(r.report.outcome.is_completed(), "{:?}", r.report.outcome);
    assert_within_limits(&r.samples);
    assert_eq!(&r.samples.last().unwrap().pos_mm[..3], &[0.0, 0.0, 0.0]);
    let at_rest = r
        .states
        .iter()
        .find(|(_, s)| *s == State::Hold { at_rest: true })
        .expect("the hold completed");
    let held = r.samples[at_rest.0 as usize];
    assert!(
        r.samples[at_rest.0 as usize..3500]
            .iter()
            .all(|s| s.pos_mm == held.pos_mm),
        "still while held"
    );
    let plain = run(vec![]);
    assert!(r.report.program_time_s > plain.report.program_time_s + 1.0);
}

#[test]
fn override_changes_mid_program_respect_every_limit() {
    let r = run(vec![
        (500, act(|c| assert_eq!(c.set_feed_override(200), 200))),
        (1500, act(|c| assert_eq!(c.set_feed_override(10), 10))),
        (2500, act(|c| assert_eq!(c.set_feed_override(150), 150))),
        (4000, act(|c| assert_eq!(c.set_feed_override(60), 60))),
    ]);
    assert!(r.report.outcome.is_completed());
    assert_within_limits(&r.samples);
    assert_eq!(&r.samples.last().unwrap().pos_mm[..3], &[0.0, 0.0, 0.0]);
}

#[test]
fn abort_mid_move_stops_within_the_limits_where_it_reports() {
    let r = run(vec![(3000, act(|c| c.abort()))]);
    assert!(!r.report.outcome.is_completed());
    assert_within_limits(&r.samples);
    let last = r.samples.last().unwrap();
    assert_eq!(r.report.last.map(|s| s.pos_mm), Some(last.pos_mm));
    // At rest: the last step into rest is at most J Ts³ / 6 on every axis.
    let n = r.samples.len();
    let config = Config::builtin();
    for (i, axis) in config.axes.iter().enumerate() {
        let step = (last.pos_mm[i] - r.samples[n - 2].pos_mm[i]).abs();
        assert!(
            step <= 1.01 * axis.max_jerk_mm_s3 * config.period_s.powi(3) / 6.0,
            "axis {i}: last step {step}"
        );
    }
}
