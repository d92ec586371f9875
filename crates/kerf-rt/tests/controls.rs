//! Hold, resume, override, abort and emergency stop, through `run_job`.
//!
//! The source is the time-scaling `Retimed` over a smooth straight move (the
//! planner's own source gets the same tests along a NURBS once it obeys the
//! commands). Most tests run as fast as possible with a scripted operator, so
//! they are exact and deterministic; the last ones run in real time with the
//! operator on another thread.

use std::time::Duration;

use kerf_rt::retime::{RetimeLimits, Retimed};
use kerf_rt::testing::{self, Action, Recorder, Scripted, VecSource};
use kerf_rt::{
    AlarmCause, BackendError, Control, LoopConfig, Outcome, Pacing, Report, Sample, State, run_job,
};

const PERIOD_S: f64 = 0.001;
/// The built-in machine's limits for x, y, z.
const V_MAX: [f64; 3] = [200.0, 200.0, 100.0];
const A_MAX: [f64; 3] = [2000.0, 2000.0, 1000.0];
const J_MAX: [f64; 3] = [50000.0, 50000.0, 50000.0];
const FROM: [f64; 3] = [0.0, 0.0, 0.0];
const TO: [f64; 3] = [40.0, 30.0, 5.0];

fn cfg() -> LoopConfig {
    LoopConfig {
        period_s: PERIOD_S,
        lead_s: 0.05,
        fifo_priority: 0,
        lock_memory: false,
        spin_s: 0.0,
        producer_fifo: true,
    }
}

/// A 2 s rest-to-rest move, time-scaled under the operator's commands.
fn program() -> Retimed<impl Iterator<Item = Result<kerf_rt::Item, std::convert::Infallible>> + Send>
{
    let items = testing::smooth_line(&FROM, &TO, 2.0, PERIOD_S, 7);
    let peak: Vec<f64> = (0..3)
        .map(|i| testing::peaks(&testing::samples(&items), i).0)
        .collect();
    let limits = RetimeLimits::for_axes(&peak, &V_MAX, &A_MAX, &J_MAX);
    Retimed::new(VecSource::iter(items), PERIOD_S, limits)
}

fn act(f: impl FnMut(&Control) + Send + 'static) -> Action {
    Box::new(f)
}

struct Run {
    report: Report,
    samples: Vec<Sample>,
    states: Vec<(u64, State)>,
    control: Control,
}

/// Runs the program with `script` as fast as possible.
fn check(script: Vec<(u64, Action)>) -> Run {
    let control = Control::new();
    let mut source = Scripted::new(program(), &control, script);
    let mut rec = Recorder::new(Pacing::AsFastAsPossible);
    let setup = testing::setup_xyz(PERIOD_S, FROM);
    let report = run_job(&mut source, &mut rec, &setup, &cfg(), &control).expect("the job starts");
    Run {
        report,
        samples: rec.samples(),
        states: source.states,
        control,
    }
}

/// Every axis within its velocity, acceleration and jerk limit; no jump.
fn assert_within_limits(samples: &[Sample]) {
    for i in 0..3 {
        let (v, a, j) = testing::peaks(samples, i);
        assert!(v <= V_MAX[i] * 1.0001, "axis {i}: velocity {v}");
        assert!(a <= A_MAX[i] * 1.0001, "axis {i}: acceleration {a}");
        assert!(j <= J_MAX[i] * 1.0001, "axis {i}: jerk {j}");
    }
}

/// Every sample on the segment FROM..TO, never going back along it.
fn assert_on_path_forward(samples: &[Sample]) {
    let len2: f64 = (0..3).map(|i| (TO[i] - FROM[i]).powi(2)).sum();
    let mut prev = -1e-12;
    for s in samples {
        let u = (0..3)
            .map(|i| (s.pos_mm[i] - FROM[i]) * (TO[i] - FROM[i]))
            .sum::<f64>()
            / len2;
        let off: f64 = (0..3)
            .map(|i| (FROM[i] + u * (TO[i] - FROM[i]) - s.pos_mm[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        assert!(off < 1e-9, "t = {}: {off} mm off the path", s.t_s);
        assert!(
            u >= prev - 1e-12,
            "t = {}: went back from {prev} to {u}",
            s.t_s
        );
        prev = u;
    }
}

fn assert_one_period_apart(samples: &[Sample]) {
    for w in samples.windows(2) {
        assert!(
            (w[1].t_s - w[0].t_s - PERIOD_S).abs() < 1e-9,
            "{} -> {}",
            w[0].t_s,
            w[1].t_s
        );
    }
}

#[test]
fn untouched_program_runs_its_samples_exactly() {
    let run = check(vec![]);
    let expected = testing::samples(&testing::smooth_line(&FROM, &TO, 2.0, PERIOD_S, 7));
    assert_eq!(run.samples.len(), expected.len());
    for (a, b) in run.samples.iter().zip(&expected) {
        assert_eq!(a.pos_mm, b.pos_mm, "t = {}", b.t_s);
    }
    assert!(run.report.outcome.is_completed());
    assert_eq!(run.report.line, 7);
    assert_eq!(run.control.status().state, State::Idle);
}

#[test]
fn hold_then_resume_is_continuous_within_limits_and_completes_exactly() {
    let run = check(vec![(800, act(|c| c.hold())), (1400, act(|c| c.resume()))]);
    assert!(
        run.report.outcome.is_completed(),
        "{:?}",
        run.report.outcome
    );
    assert_within_limits(&run.samples);
    assert_on_path_forward(&run.samples);
    assert_one_period_apart(&run.samples);
    let last = run.samples.last().unwrap();
    assert_eq!(
        &last.pos_mm[..3],
        &TO,
        "the program ends on its end point exactly"
    );
    // It came to rest, said so, and stayed still until the resume.
    let at_rest = run
        .states
        .iter()
        .find(|(_, s)| *s == State::Hold { at_rest: true })
        .expect("hold completed");
    let held = run.samples[at_rest.0 as usize];
    assert!(
        run.samples[at_rest.0 as usize..1400]
            .iter()
            .all(|s| s.pos_mm == held.pos_mm),
        "still while held"
    );
    assert!(
        held.pos_mm[0] > 0.0 && held.pos_mm[0] < TO[0],
        "held mid-move at {:?}",
        held.pos_mm
    );
    assert!(
        run.states
            .iter()
            .any(|(n, s)| *s == State::Run && *n >= 1400),
        "running again after resume"
    );
    // The hold cost time: the program took longer than its 2 s.
    assert!(
        run.report.program_time_s > 2.5,
        "{}",
        run.report.program_time_s
    );
}

#[test]
fn hold_near_the_end_still_ends_on_the_end_point() {
    let run = check(vec![(1990, act(|c| c.hold())), (2300, act(|c| c.resume()))]);
    assert!(run.report.outcome.is_completed());
    assert_within_limits(&run.samples);
    assert_eq!(&run.samples.last().unwrap().pos_mm[..3], &TO);
}

#[test]
fn override_changes_mid_program_respect_every_limit() {
    let run = check(vec![
        (300, act(|c| assert_eq!(c.set_feed_override(200), 200))),
        (600, act(|c| assert_eq!(c.set_feed_override(10), 10))),
        (900, act(|c| assert_eq!(c.adjust_feed_override(40), 50))),
        (1200, act(|c| assert_eq!(c.set_feed_override(150), 150))),
    ]);
    assert!(run.report.outcome.is_completed());
    assert_within_limits(&run.samples);
    assert_on_path_forward(&run.samples);
    assert_eq!(&run.samples.last().unwrap().pos_mm[..3], &TO);
    assert_eq!(run.control.status().feed_override_pct, 150);
}

#[test]
fn override_above_100_percent_shortens_the_program() {
    let slow = check(vec![(
        0,
        act(|c| {
            c.set_feed_override(50);
        }),
    )]);
    let fast = check(vec![(
        0,
        act(|c| {
            c.set_feed_override(200);
        }),
    )]);
    assert!(
        fast.report.program_time_s < 1.1,
        "{}",
        fast.report.program_time_s
    );
    assert!(
        slow.report.program_time_s > 3.9,
        "{}",
        slow.report.program_time_s
    );
    assert_within_limits(&fast.samples);
}

#[test]
fn abort_mid_move_stops_within_limits_where_the_report_says() {
    let run = check(vec![(700, act(|c| c.abort()))]);
    assert!(
        matches!(run.report.outcome, Outcome::Aborted),
        "{:?}",
        run.report.outcome
    );
    assert_within_limits(&run.samples);
    assert_on_path_forward(&run.samples);
    let last = *run.samples.last().unwrap();
    assert_eq!(
        run.report.last,
        Some(last),
        "reported position is the last sample"
    );
    assert_eq!(run.control.status().pos_mm, last.pos_mm);
    assert!(last.pos_mm[0] < TO[0], "stopped before the end");
    // It came to rest, it did not just end.
    let n = run.samples.len();
    let speed = (run.samples[n - 2].pos_mm[0] - last.pos_mm[0]).abs() / PERIOD_S;
    assert!(speed < 0.01, "still moving at {speed} mm/s");
}

#[test]
fn after_abort_motion_is_refused_until_reset() {
    let run = check(vec![(100, act(|c| c.abort()))]);
    let c = run.control;
    assert_eq!(c.status().state, State::Alarm);
    assert_eq!(c.status().alarm, Some(AlarmCause::Abort));
    let setup = testing::setup_xyz(PERIOD_S, FROM);
    let mut rec = Recorder::new(Pacing::AsFastAsPossible);
    let refused = run_job(&mut program(), &mut rec, &setup, &cfg(), &c);
    assert!(
        matches!(refused, Err(BackendError::Alarm(AlarmCause::Abort))),
        "{refused:?}"
    );
    assert!(rec.seen.is_empty(), "nothing moved");
    assert!(c.reset());
    let again = run_job(&mut program(), &mut rec, &setup, &cfg(), &c).unwrap();
    assert!(again.outcome.is_completed());
}

#[test]
fn a_backend_fault_stops_at_the_last_executed_sample_in_alarm() {
    let control = Control::new();
    let mut rec = Recorder::new(Pacing::AsFastAsPossible);
    rec.fail_at = Some(500);
    let setup = testing::setup_xyz(PERIOD_S, FROM);
    let report = run_job(&mut program(), &mut rec, &setup, &cfg(), &control).unwrap();
    assert!(
        matches!(report.outcome, Outcome::Fault(BackendError::Other(_))),
        "{:?}",
        report.outcome
    );
    assert_eq!(rec.samples().len(), 500);
    assert_eq!(report.last, rec.samples().last().copied());
    assert_eq!(control.status().alarm, Some(AlarmCause::Backend));
    assert!(rec.finished, "finish is called after a fault too");
}

fn realtime_job(control: &Control) -> (Report, Vec<Sample>) {
    let setup = testing::setup_xyz(PERIOD_S, FROM);
    let mut rec = Recorder::new(Pacing::WallClock);
    let report = run_job(&mut program(), &mut rec, &setup, &cfg(), control).unwrap();
    (report, rec.samples())
}

fn wait_for(control: &Control, what: impl Fn(State) -> bool) -> State {
    for _ in 0..2000 {
        let s = control.status().state;
        if what(s) {
            return s;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    panic!("state never reached; now {:?}", control.status().state);
}

#[test]
fn realtime_hold_and_resume_from_another_thread() {
    let control = Control::new();
    let operator = {
        let c = control.clone();
        std::thread::spawn(move || {
            wait_for(&c, |s| s == State::Run);
            std::thread::sleep(Duration::from_millis(600));
            c.hold();
            assert_eq!(c.status().state, State::Hold { at_rest: false });
            wait_for(&c, |s| s == State::Hold { at_rest: true });
            let p = c.status().pos_mm;
            std::thread::sleep(Duration::from_millis(100));
            assert_eq!(c.status().pos_mm, p, "still while held");
            c.resume();
            p
        })
    };
    let (report, samples) = realtime_job(&control);
    let held_at = operator.join().unwrap();
    assert!(report.outcome.is_completed(), "{:?}", report.outcome);
    assert_within_limits(&samples);
    assert_on_path_forward(&samples);
    assert!(samples.iter().any(|s| s.pos_mm == held_at));
    assert_eq!(&samples.last().unwrap().pos_mm[..3], &TO);
    assert_eq!(control.status().state, State::Idle);
    assert_eq!(control.status().pos_mm, samples.last().unwrap().pos_mm);
}

#[test]
fn realtime_emergency_stop_stops_at_once_at_the_reported_position() {
    let control = Control::new();
    let operator = {
        let c = control.clone();
        std::thread::spawn(move || {
            wait_for(&c, |s| s == State::Run);
            std::thread::sleep(Duration::from_millis(500));
            c.emergency_stop();
        })
    };
    let (report, samples) = realtime_job(&control);
    operator.join().unwrap();
    assert!(
        matches!(report.outcome, Outcome::EmergencyStop),
        "{:?}",
        report.outcome
    );
    let last = *samples.last().unwrap();
    assert_eq!(report.last, Some(last));
    assert_eq!(control.status().pos_mm, last.pos_mm);
    assert_eq!(control.status().alarm, Some(AlarmCause::EmergencyStop));
    assert!(
        samples.len() < 1500,
        "stopped long before the end: {}",
        samples.len()
    );
}
