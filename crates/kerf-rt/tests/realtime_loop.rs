//! The realtime loop itself: pacing on the wall clock, the ring, underruns,
//! counters read while it runs. Bounds on timing are generous on purpose: the
//! figures belong in the benchmark (`examples/loop_bench.rs`), not here.

use std::time::{Duration, Instant};

use kerf_rt::sim::Sim;
use kerf_rt::testing::{self, FnSource, Recorder, VecSource};
use kerf_rt::{Control, Item, LoopConfig, Pacing, Sample, run_job};

fn cfg(period_s: f64) -> LoopConfig {
    LoopConfig {
        period_s,
        lead_s: 0.05,
        fifo_priority: 80,
        lock_memory: false,
        spin_s: 0.0,
        producer_fifo: true,
    }
}

/// Runs a smooth back-and-forth of `seconds` on the simulated machine in real
/// time; checks the run took about that long and missed little.
fn check(period_s: f64, seconds: f64) {
    let moves = vec![
        testing::smooth_line(&[0.0; 3], &[20.0, 10.0, 0.0], seconds / 2.0, period_s, 1),
        testing::smooth_line(&[20.0, 10.0, 0.0], &[0.0; 3], seconds / 2.0, period_s, 2),
    ];
    let items = testing::chain(moves, period_s);
    let n = testing::samples(&items).len() as u64;
    let control = Control::new();
    let mut sim = Sim::new(&kerf_config::Config::builtin());
    let setup = testing::setup_xyz(period_s, [0.0; 3]);
    let watcher = {
        let c = control.clone();
        std::thread::spawn(move || {
            // Counters and status are readable while the loop runs.
            let mut seen_running = 0u64;
            while !c.is_running() {
                std::thread::sleep(Duration::from_millis(1));
            }
            while c.is_running() {
                seen_running = seen_running.max(c.counters().samples);
                std::thread::sleep(Duration::from_millis(20));
            }
            seen_running
        })
    };
    let t = Instant::now();
    let report = run_job(
        &mut VecSource::new(items),
        &mut sim,
        &setup,
        &cfg(period_s),
        &control,
    )
    .unwrap();
    let wall = t.elapsed().as_secs_f64();
    let seen = watcher.join().unwrap();
    assert!(report.outcome.is_completed(), "{:?}", report.outcome);
    assert_eq!(report.counters.samples, n + report.counters.underruns);
    assert!(seen > 0 && seen < n, "counters read mid-run: {seen} of {n}");
    let program_s = (n - 1) as f64 * period_s;
    assert!(
        wall >= program_s,
        "ran in real time: {wall} s for {program_s} s of motion"
    );
    assert!(
        wall < program_s + 1.0,
        "{wall} s for {program_s} s of motion"
    );
    assert!(
        report.counters.deadline_misses <= n / 20,
        "misses: {:?}",
        report.counters
    );
    assert!(
        report.counters.underruns <= n / 100,
        "underruns: {:?}",
        report.counters
    );
    assert_eq!(report.lateness.count(), report.counters.samples);
    assert!(report.compute.count() >= n);
    assert_eq!(sim.state().pos_mm, [0.0; 6], "back at the origin");
    assert!(!sim.state().alarm);
}

#[test]
fn three_seconds_at_1_ms_in_real_time_with_few_misses() {
    check(0.001, 3.0);
}

#[test]
fn one_second_at_250_us_in_real_time_with_few_misses() {
    check(250e-6, 1.0);
}

#[test]
fn an_underrun_in_motion_without_a_tail_ends_the_job_never_completed() {
    let period_s = 0.001;
    let items = testing::smooth_line(&[0.0; 3], &[10.0, 0.0, 0.0], 0.4, period_s, 1);
    let mut it = items.into_iter();
    let mut yielded = 0;
    // The producer stalls for 150 ms (three times the lead) after 200
    // samples, mid-move; this source has no braking tail.
    let mut source = FnSource(move |_cmd: &kerf_rt::Commands| {
        let item = it.next();
        if let Some(Item::Sample(_)) = item {
            yielded += 1;
            if yielded == 200 {
                std::thread::sleep(Duration::from_millis(150));
            }
        }
        Ok(item)
    });
    let control = Control::new();
    let mut rec = Recorder::new(Pacing::WallClock);
    let setup = testing::setup_xyz(period_s, [0.0; 3]);
    let report = run_job(&mut source, &mut rec, &setup, &cfg(period_s), &control).unwrap();
    assert!(
        matches!(report.outcome, kerf_rt::Outcome::Underrun { line: 1 }),
        "{}",
        report.outcome
    );
    assert_eq!(report.counters.dead_stops, 1, "{:?}", report.counters);
    assert_eq!(control.status().alarm, Some(kerf_rt::AlarmCause::Underrun));
    let samples = rec.samples();
    assert!(
        (100..=200).contains(&samples.len()),
        "the samples before the stall, no more: {}",
        samples.len()
    );
    let max_step = samples
        .windows(2)
        .map(|w| (w[1].pos_mm[0] - w[0].pos_mm[0]).abs())
        .fold(0.0, f64::max);
    assert!(max_step < 0.05, "never a jump: largest step {max_step} mm");
}

#[test]
fn an_underrun_at_rest_holds_position_counts_and_keeps_time() {
    let period_s = 0.001;
    let mut items = testing::smooth_line(&[0.0; 3], &[10.0, 0.0, 0.0], 0.2, period_s, 1);
    let n_move = testing::samples(&items).len();
    // Then 300 periods at rest, then back.
    for k in 0..300 {
        items.push(Item::Sample(Sample::new(
            (n_move + k) as f64 * period_s,
            &[10.0, 0.0, 0.0],
        )));
    }
    // Then back (its first sample is where the rest stands).
    let t0 = (n_move + 299) as f64 * period_s;
    for it in testing::smooth_line(&[10.0, 0.0, 0.0], &[0.0; 3], 0.2, period_s, 2) {
        match it {
            Item::Sample(s) if s.t_s == 0.0 => {}
            Item::Sample(mut s) => {
                s.t_s += t0;
                items.push(Item::Sample(s));
            }
            other => items.push(other),
        }
    }
    let total = testing::samples(&items).len() as u64;
    let mut it = items.into_iter();
    let mut yielded = 0;
    let stall_at = n_move + 150;
    let mut source = FnSource(move |_cmd: &kerf_rt::Commands| {
        let item = it.next();
        if let Some(Item::Sample(_)) = item {
            yielded += 1;
            if yielded == stall_at {
                std::thread::sleep(Duration::from_millis(150));
            }
        }
        Ok(item)
    });
    let control = Control::new();
    let mut rec = Recorder::new(Pacing::WallClock);
    let setup = testing::setup_xyz(period_s, [0.0; 3]);
    let report = run_job(&mut source, &mut rec, &setup, &cfg(period_s), &control).unwrap();
    assert!(report.outcome.is_completed(), "{}", report.outcome);
    let samples = rec.samples();
    let under = report.counters.underruns;
    // At least one period held (how many depends on the load: a loop late
    // itself slips its schedule instead).
    assert!(under >= 1, "underruns {under}");
    assert_eq!(report.counters.dead_stops, 0);
    assert_eq!(samples.len() as u64, total + under);
    // Time stays one period per sample; an underrun repeats the position.
    for w in samples.windows(2) {
        assert!((w[1].t_s - w[0].t_s - period_s).abs() < 1e-9, "{w:?}");
    }
    assert_eq!(samples.last().unwrap().pos_mm[0], 0.0);
}

#[test]
fn the_loop_starts_once_the_lead_is_queued_and_ends_when_the_source_does() {
    // A source slower than real time at first: the loop waits for the lead.
    let period_s = 0.001;
    let mut k = 0u64;
    let mut source = FnSource(move |_cmd: &kerf_rt::Commands| {
        k += 1;
        if k <= 3 {
            std::thread::sleep(Duration::from_millis(10));
        }
        Ok((k <= 100)
            .then(|| Item::Sample(Sample::new((k - 1) as f64 * period_s, &[0.0, 0.0, 0.0]))))
    });
    let control = Control::new();
    let mut rec = Recorder::new(Pacing::WallClock);
    let setup = testing::setup_xyz(period_s, [0.0; 3]);
    let report = run_job(&mut source, &mut rec, &setup, &cfg(period_s), &control).unwrap();
    assert!(report.outcome.is_completed());
    assert_eq!(report.counters.underruns, 0);
    assert_eq!(rec.samples().len(), 100);
}

/// A job whose source yields 30 samples, then fails with `error`.
fn failing_after_30(error: kerf_rt::BackendError) -> (kerf_rt::Report, usize, Control) {
    let period_s = 0.001;
    let mut k = 0u64;
    let mut error = Some(error);
    let mut source = FnSource(move |_cmd: &kerf_rt::Commands| {
        k += 1;
        if k > 30 {
            return Err(error.take().expect("the job ends at the first error"));
        }
        Ok(Some(Item::Sample(Sample::new(
            (k - 1) as f64 * period_s,
            &[0.0, 0.0, 0.0],
        ))))
    });
    let control = Control::new();
    let mut rec = Recorder::new(Pacing::WallClock);
    let setup = testing::setup_xyz(period_s, [0.0; 3]);
    let report = run_job(&mut source, &mut rec, &setup, &cfg(period_s), &control).unwrap();
    (report, rec.samples().len(), control)
}

#[test]
fn a_source_error_ends_the_job_in_alarm_after_the_samples_before_it() {
    let (report, samples, control) = failing_after_30(kerf_rt::BackendError::Source(
        "line 12: the planner gave up".to_string(),
    ));
    match &report.outcome {
        kerf_rt::Outcome::Fault(kerf_rt::BackendError::Source(m)) => {
            assert!(m.contains("line 12"), "{m}")
        }
        o => panic!("{o:?}"),
    }
    assert_eq!(samples, 30);
    assert_eq!(control.status().alarm, Some(kerf_rt::AlarmCause::Source));
}

#[test]
fn the_planned_sources_error_reaches_the_report_typed_with_its_chain() {
    use kerf_interp::InterpError;
    use std::error::Error as _;
    let refused = InterpError::Plan {
        line: 12,
        source: kerf_plan::PlanError::Feed {
            line: 12,
            feed_mm_s: -1.0,
        },
    };
    let (report, samples, control) = failing_after_30(refused.clone().into());
    let kerf_rt::Outcome::Fault(e) = &report.outcome else {
        panic!("{:?}", report.outcome)
    };
    // The kind to match on, the same message as before, and the chain down
    // to the planner's own error.
    assert!(
        matches!(e, kerf_rt::BackendError::Interp(i) if *i == refused),
        "{e:?}"
    );
    assert_eq!(e.to_string(), format!("motion source: {refused}"));
    assert!(
        e.to_string()
            .starts_with("motion source: line 12: feed -1 mm/s"),
        "the line said once: {e}"
    );
    let planner = e
        .source()
        .and_then(|s| s.source())
        .expect("a chain of three");
    assert!(
        planner
            .downcast_ref::<kerf_plan::PlanError>()
            .is_some_and(|p| matches!(p, kerf_plan::PlanError::Feed { line: 12, .. })),
        "{planner:?}"
    );
    assert_eq!(samples, 30);
    assert_eq!(control.status().alarm, Some(kerf_rt::AlarmCause::Source));
}

/// A backend that panics mid-run.
struct Panics(u32);

impl kerf_rt::Backend for Panics {
    fn name(&self) -> &'static str {
        "panics"
    }
    fn pacing(&self) -> Pacing {
        Pacing::WallClock
    }
    fn start(&mut self, _: &kerf_rt::Setup) -> Result<(), kerf_rt::BackendError> {
        Ok(())
    }
    fn execute(&mut self, _: &Sample) -> Result<(), kerf_rt::BackendError> {
        self.0 += 1;
        assert!(self.0 < 20, "backend bug");
        Ok(())
    }
    fn event(&mut self, _: &kerf_rt::Event) -> Result<(), kerf_rt::BackendError> {
        Ok(())
    }
    fn finish(&mut self) -> Result<String, kerf_rt::BackendError> {
        Ok(String::new())
    }
}

#[test]
fn a_panicking_backend_does_not_hang_the_job_and_leaves_the_machine_in_alarm() {
    let period_s = 0.001;
    let items = testing::smooth_line(&[0.0; 3], &[1.0, 0.0, 0.0], 0.2, period_s, 1);
    let control = Control::new();
    let c = control.clone();
    let job = std::thread::spawn(move || {
        let setup = testing::setup_xyz(period_s, [0.0; 3]);
        run_job(
            &mut VecSource::new(items),
            &mut Panics(0),
            &setup,
            &cfg(period_s),
            &c,
        )
        .map(|_| ())
    });
    assert!(job.join().is_err(), "the panic reaches the caller");
    assert_eq!(control.alarm(), Some(kerf_rt::AlarmCause::Backend));
    assert!(!control.is_running());
}
