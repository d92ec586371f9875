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
