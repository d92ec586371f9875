//! The producer falls behind (issue 11, item 5): the loop never stops dead
//! on the planned source. When its ring runs dry while the machine moves, it
//! brakes along the path within every limit on the braking tail the producer
//! left with the last batch, counts it, and the job ends as an underrun,
//! never "completed". Checked on the samples the backend executed.

use std::time::Duration;

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, parse_line_into};
use kerf_rt::testing::{self, Recorder};
use kerf_rt::{
    Commands, Control, Item, LoopConfig, MotionSource, Outcome, Pacing, Sample, planned, run_job,
};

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

/// A source that stops producing for `stall` once, after `after` samples
/// (a producer starved by a loaded machine), then goes on.
struct Stalling<S> {
    inner: S,
    after: u64,
    stall: Duration,
    samples: u64,
}

impl<S: MotionSource> MotionSource for Stalling<S> {
    type Error = S::Error;
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, S::Error> {
        let item = self.inner.next(cmd)?;
        if let Some(Item::Sample(_)) = item {
            self.samples += 1;
            if self.samples == self.after {
                std::thread::sleep(self.stall);
            }
        }
        Ok(item)
    }
    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        self.inner.braking_tail(max, tail)
    }
}

fn loop_config(config: &Config) -> LoopConfig {
    LoopConfig {
        fifo_priority: 0,
        lock_memory: false,
        ..LoopConfig::from_config(config)
    }
}

/// Runs `program` on a wall-clock recorder, the producer stalling after
/// `after` samples for `stall_ms`.
fn run(program: &str, after: u64, stall_ms: u64) -> (kerf_rt::Report, Vec<Sample>) {
    let config = Config::builtin();
    let (feeder, source) = planned::channel(&config, [0.0; 6]).unwrap();
    for mv in moves(program) {
        feeder.try_push(mv).unwrap();
    }
    feeder.finish();
    let mut source = Stalling {
        inner: source,
        after,
        stall: Duration::from_millis(stall_ms),
        samples: 0,
    };
    let control = Control::new();
    let mut rec = Recorder::new(Pacing::WallClock);
    let setup = testing::setup_xyz(config.period_s, [0.0; 3]);
    let report = run_job(
        &mut source,
        &mut rec,
        &setup,
        &loop_config(&config),
        &control,
    )
    .expect("the job starts");
    (report, rec.samples())
}

/// Every axis within its velocity, acceleration and jerk limit on the
/// executed samples (finite differences; the planner commands 99.5 % at
/// most, see tests/planned_source.rs).
fn assert_within_limits(samples: &[Sample]) {
    let config = Config::builtin();
    for (i, axis) in config.axes.iter().enumerate() {
        let (v, a, j) = testing::peaks(samples, i);
        assert!(v <= axis.max_velocity_mm_s * 1.002, "axis {i}: v {v}");
        assert!(a <= axis.max_accel_mm_s2 * 1.002, "axis {i}: a {a}");
        assert!(j <= axis.max_jerk_mm_s3 * 1.002, "axis {i}: j {j}");
    }
}

#[test]
fn a_producer_stall_at_speed_brakes_along_the_path_and_ends_as_an_underrun() {
    // 100 mm/s along X; the producer stalls 400 ms at 0.4 s, mid-cruise.
    let (report, samples) = run("G21 G90\nG1 X150 F6000\nM2\n", 400, 400);
    assert!(
        matches!(report.outcome, Outcome::Underrun { line: 2 }),
        "{}",
        report.outcome
    );
    assert!(
        report
            .outcome
            .to_string()
            .starts_with("stopped: underrun at line 2"),
        "{}",
        report.outcome
    );
    assert_eq!(report.counters.underrun_brakes, 1, "{:?}", report.counters);
    assert_eq!(report.counters.dead_stops, 0, "{:?}", report.counters);
    assert_within_limits(&samples);
    // It was at speed, and it came to rest before the end of the move.
    let (v, _, _) = testing::peaks(&samples, 0);
    assert!(v > 90.0, "peak {v} mm/s");
    let n = samples.len();
    let last_step = (samples[n - 1].pos_mm[0] - samples[n - 2].pos_mm[0]).abs();
    // A jerk-limited landing: the last period moves about J Ts^3 / 6.
    assert!(
        last_step < 1e-4,
        "at rest: the last period moved {last_step} mm"
    );
    assert!(samples[n - 1].pos_mm[0] < 150.0);
    // One period per sample throughout.
    for w in samples.windows(2) {
        assert!((w[1].t_s - w[0].t_s - 0.001).abs() < 1e-9, "{w:?}");
    }
    assert_eq!(report.last.map(|s| s.pos_mm), Some(samples[n - 1].pos_mm));
}

#[test]
fn a_stall_on_a_curve_brakes_on_the_curve() {
    // A circle at 60 mm/s: braking along the path, not along the tangent.
    let program = "G21 G90\nG0 X10 Y0\nG3 X10 Y0 I-10 J0 F3600\nM2\n";
    let (report, samples) = run(program, 600, 400);
    assert!(
        matches!(report.outcome, Outcome::Underrun { line: 3 }),
        "{}",
        report.outcome
    );
    assert_within_limits(&samples);
    let tail_from = samples.len().saturating_sub(200);
    for s in &samples[tail_from..] {
        let r = s.pos_mm[0].hypot(s.pos_mm[1]);
        assert!((r - 10.0).abs() < 2e-3, "off the circle: r = {r}");
    }
}

#[test]
fn a_stall_while_at_rest_holds_and_the_job_completes() {
    // A dwell: the machine stands still when the producer stalls.
    let program = "G21 G90\nG1 X5 F1200\nG4 P0.5\nG1 X0\nM2\n";
    // The first move takes about 0.3 s; the stall falls inside the dwell.
    let (report, samples) = run(program, 550, 150);
    assert!(report.outcome.is_completed(), "{}", report.outcome);
    // (How many periods it held depends on the machine's load: a loop that
    // is late itself slips its schedule instead; not a figure to test.)
    assert_eq!(report.counters.underrun_brakes, 0);
    assert_eq!(report.counters.dead_stops, 0);
    assert_within_limits(&samples);
    assert_eq!(samples.last().unwrap().pos_mm[0], 0.0);
}

/// A constant-feed stream (the `--profile constant` run: at its feed from
/// the first sample to the last) through `Retimed`.
fn constant_feed(v_mm_s: f64, duration_s: f64) -> Vec<Item> {
    let n = (duration_s / 0.001).round() as u64;
    (0..=n)
        .map(|k| {
            let t = k as f64 * 0.001;
            Item::Sample(Sample::new(t, &[v_mm_s * t, 0.0, 0.0]))
        })
        .collect()
}

fn retimed(
    items: Vec<Item>,
) -> kerf_rt::retime::Retimed<impl Iterator<Item = Result<Item, std::convert::Infallible>> + Send> {
    let config = Config::builtin();
    let peak: Vec<f64> = (0..3)
        .map(|i| testing::peaks(&testing::samples(&items), i).0)
        .collect();
    let v: Vec<f64> = config.axes.iter().map(|a| a.max_velocity_mm_s).collect();
    let a: Vec<f64> = config.axes.iter().map(|a| a.max_accel_mm_s2).collect();
    let j: Vec<f64> = config.axes.iter().map(|a| a.max_jerk_mm_s3).collect();
    let limits = kerf_rt::retime::RetimeLimits::for_axes(&peak, &v, &a, &j);
    kerf_rt::retime::Retimed::new(testing::VecSource::iter(items), 0.001, limits)
}

/// Issue 11, item 5, for a retimed source: a constant-feed run brakes on
/// underrun (σ to 0 within the retiming limits, along the stream) instead of
/// stopping dead.
#[test]
fn a_stall_in_a_constant_feed_run_brakes_instead_of_stopping_dead() {
    let config = Config::builtin();
    let mut source = Stalling {
        inner: retimed(constant_feed(100.0, 1.5)),
        after: 500,
        stall: Duration::from_millis(400),
        samples: 0,
    };
    let mut rec = Recorder::new(Pacing::WallClock);
    let report = run_job(
        &mut source,
        &mut rec,
        &testing::setup_xyz(0.001, [0.0; 3]),
        &loop_config(&config),
        &Control::new(),
    )
    .unwrap();
    let samples = rec.samples();
    assert!(
        matches!(report.outcome, Outcome::Underrun { .. }),
        "{}",
        report.outcome
    );
    assert_eq!(report.counters.underrun_brakes, 1, "{:?}", report.counters);
    assert_eq!(report.counters.dead_stops, 0, "{:?}", report.counters);
    // From cruise (the run starts at its feed by design) to rest within the limits.
    let cruise = samples
        .iter()
        .position(|s| s.t_s >= 0.1)
        .expect("it ran 0.1 s");
    assert_within_limits(&samples[cruise..]);
    let n = samples.len();
    assert!(samples[n - 1].pos_mm[0] < 150.0 - 1.0);
    let last_step = (samples[n - 1].pos_mm[0] - samples[n - 2].pos_mm[0]).abs();
    assert!(
        last_step < 1e-3,
        "at rest: the last period moved {last_step} mm"
    );
    for w in samples.windows(2) {
        assert!((w[1].t_s - w[0].t_s - 0.001).abs() < 1e-9, "{w:?}");
    }
}

/// Asking for the braking tail reads ahead but changes nothing `next`
/// yields, under a hold and a resume; the tail starts one period after the
/// last sample, stays on the path and ends at rest (or at the stream's end).
#[test]
fn the_retimed_braking_tail_changes_nothing_and_ends_at_rest() {
    let items = testing::chain(
        vec![
            testing::smooth_line(&[0.0; 3], &[30.0, 10.0, 0.0], 0.6, 0.001, 1),
            vec![Item::Event(kerf_rt::Event::Coolant {
                mist: true,
                flood: false,
            })],
            testing::smooth_line(&[30.0, 10.0, 0.0], &[30.0, 40.0, 0.0], 0.6, 0.001, 2),
        ],
        0.001,
    );
    let mut plain = retimed(items.clone());
    let mut asked = retimed(items);
    let mut cmd = Commands::default();
    let mut tail = Vec::new();
    let mut last: Option<Sample> = None;
    let mut tails = 0;
    for step in 0..5000 {
        cmd.hold = (300..900).contains(&step);
        let ok = asked.braking_tail(200_000, &mut tail);
        assert!(ok);
        if let (Some(l), Some(first)) = (last, tail.first()) {
            assert!((first.t_s - l.t_s - 0.001).abs() < 1e-9);
            let end = tail.last().unwrap();
            let before = tail[tail.len().saturating_sub(2)];
            assert!(
                (end.pos_mm[0] - before.pos_mm[0]).abs() < 1e-3
                    && (end.pos_mm[1] - before.pos_mm[1]).abs() < 1e-3,
                "the tail ends at rest"
            );
            tails += 1;
        }
        let a = plain.next(&cmd).unwrap();
        let b = asked.next(&cmd).unwrap();
        assert_eq!(a, b, "step {step}");
        match b {
            None => break,
            Some(Item::Sample(s)) => last = Some(s),
            _ => {}
        }
    }
    assert!(tails > 500, "{tails} tails checked");
}

/// The tail is the hold: what `next` yields under HOLD from the same point.
#[test]
fn the_retimed_braking_tail_is_the_hold_it_stands_for() {
    for at in [50usize, 320, 360, 400, 520, 700] {
        let items = testing::chain(
            vec![
                testing::smooth_line(&[0.0; 3], &[30.0, 10.0, 0.0], 0.6, 0.001, 1),
                testing::smooth_line(&[30.0, 10.0, 0.0], &[30.0, 40.0, 0.0], 0.6, 0.001, 2),
            ],
            0.001,
        );
        let mut held = retimed(items.clone());
        let mut asked = retimed(items);
        let mut cmd = Commands::default();
        let mut tail = Vec::new();
        // A hold and a resume first, so that some tails start while σ moves.
        for step in 0..at {
            cmd.hold = (100..300).contains(&step);
            assert_eq!(held.next(&cmd).unwrap(), asked.next(&cmd).unwrap());
        }
        assert!(asked.braking_tail(200_000, &mut tail));
        assert!(!tail.is_empty(), "moving at {at}");
        cmd.hold = true;
        let mut from_hold = Vec::new();
        while from_hold.len() < tail.len() + 5 {
            match held.next(&cmd).unwrap() {
                Some(Item::Sample(s)) => from_hold.push(s),
                Some(Item::Held) | None => break,
                Some(_) => {}
            }
        }
        assert_eq!(tail.len(), from_hold.len(), "at {at}");
        for (k, (a, b)) in tail.iter().zip(&from_hold).enumerate() {
            assert_eq!(a, b, "at {at}, tail sample {k}");
        }
    }
}
