//! The board's executor and the host's reactions, on a simulated line: hold,
//! resume, underrun, watchdog, abort and the faults, within the axis limits.

#![allow(clippy::needless_range_loop)]

use kerf_link::board::BoardSpec;
use kerf_link::host::{LinkOptions, Phase};
use kerf_link::inject::Faults;
use kerf_link::testing::{SimLink, circle, setup_for};
use kerf_link::wire::{BoardEvent, BoardState, Fault};
use kerf_link::{LinkError, Units};
use kerf_rt::{MAX_AXES, Sample};
use proptest::prelude::*;

const PERIOD_S: f64 = 0.001;
const ACCEL_MM_S2: f64 = 2000.0;
/// A helix within the axes' 2000 mm/s^2: 1000 mm/s^2 centripetal at 200 mm/s
/// and 1000 along the path on the ramps.
const R_MM: f64 = 40.0;
const RAMP_MM_S2: f64 = 1000.0;

fn sim(opts: LinkOptions, line: Faults) -> SimLink {
    let mut s = SimLink::new(
        BoardSpec::from_config(&kerf_config::Config::builtin()),
        opts,
        line,
        line,
        7,
    );
    s.trace = Some(Vec::new());
    s
}

fn units() -> Units {
    LinkOptions::default().units
}

/// Runs until `done`, feeding `samples` up to `upto` (ending the stream when
/// everything is in and `end` is set).
fn run(
    sim: &mut SimLink,
    samples: &[Sample],
    next: &mut usize,
    upto: usize,
    end: bool,
    max_s: f64,
    done: impl Fn(&SimLink) -> bool,
) {
    let t_end = sim.now_us + (max_s * 1e6) as u64;
    let mut ended = false;
    while sim.now_us < t_end && !done(sim) {
        sim.feed(samples, 3, next, upto).unwrap();
        if end && !ended && *next == samples.len() && sim.host.phase() == Phase::Streaming {
            sim.host.end().unwrap();
            ended = true;
        }
        sim.step();
    }
    assert!(
        done(sim),
        "not done within {max_s} s: board {:?} {:?}, host {:?}",
        sim.board.state(),
        sim.board.fault(),
        sim.host.phase()
    );
}

/// Largest per-axis acceleration of the commanded positions from tick `from` on.
fn peak_accel(sim: &SimLink, from: usize) -> f64 {
    let tr = sim.trace.as_ref().unwrap();
    tr[from.saturating_sub(2)..]
        .windows(3)
        .flat_map(|w| {
            (0..3).map(move |a| {
                ((w[2].0[a] - 2.0 * w[1].0[a] + w[0].0[a]) / (PERIOD_S * PERIOD_S)).abs()
            })
        })
        .fold(0.0, f64::max)
}

/// Distance of `p` from the chord between two consecutive samples.
fn off_path(p: &[f64; MAX_AXES], samples: &[Sample]) -> f64 {
    let q = |x: f64| units().quantise(x).unwrap();
    samples
        .windows(2)
        .map(|w| {
            let a: Vec<f64> = (0..3).map(|i| q(w[0].pos_mm[i])).collect();
            let b: Vec<f64> = (0..3).map(|i| q(w[1].pos_mm[i])).collect();
            let ab: Vec<f64> = (0..3).map(|i| b[i] - a[i]).collect();
            let ap: Vec<f64> = (0..3).map(|i| p[i] - a[i]).collect();
            let len2: f64 = ab.iter().map(|v| v * v).sum();
            let t = if len2 > 0.0 {
                (ap.iter().zip(&ab).map(|(x, y)| x * y).sum::<f64>() / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (0..3)
                .map(|i| (ap[i] - t * ab[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(f64::INFINITY, f64::min)
}

fn check_all_executed(sim: &SimLink, samples: &[Sample]) {
    assert_eq!(sim.executed.len(), samples.len());
    for (k, (e, s)) in sim.executed.iter().zip(samples).enumerate() {
        assert_eq!(e.index as usize, k);
        for a in 0..3 {
            assert_eq!(
                e.pos_mm[a].to_bits(),
                units().quantise(s.pos_mm[a]).unwrap().to_bits(),
                "sample {k}"
            );
        }
    }
}

fn connected(samples: &[Sample], opts: LinkOptions) -> SimLink {
    let mut s = sim(opts, Faults::default());
    s.connect(&setup_for(samples, 3, PERIOD_S)).unwrap();
    s
}

#[test]
fn hold_stops_on_the_path_within_the_limits_and_resume_returns_to_exact_samples() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 3.0, PERIOD_S);
    let mut s = connected(&samples, LinkOptions::default());
    let mut next = 0;
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        2.0,
        |s| s.executed.len() >= 500,
    );
    let from = s.trace.as_ref().unwrap().len();
    s.host.hold();
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        1.0,
        |s| s.board.state() == BoardState::Held,
    );
    let peak = peak_accel(&s, from);
    assert!(
        peak <= ACCEL_MM_S2 * 1.03,
        "the stop stays within the axis limit: {peak} mm/s^2"
    );
    let held = s.trace.as_ref().unwrap().last().unwrap().0;
    assert!(off_path(&held, &samples) < 1e-9, "held on the path");
    let stopped_after = s.executed.len();
    assert!(
        stopped_after > 500 && stopped_after < 500 + 120,
        "{stopped_after}"
    );
    // Held: time passes, nothing moves, the host keeps the board from its watchdog.
    let ticks = s.trace.as_ref().unwrap().len();
    s.run_until(0.5, |_| false);
    let tr = s.trace.as_ref().unwrap();
    assert!(tr[ticks..].iter().all(|(p, _)| *p == held));
    assert_eq!(s.board.state(), BoardState::Held);
    let from = tr.len();
    s.host.resume();
    run(&mut s, &samples, &mut next, samples.len(), true, 5.0, |s| {
        s.host.phase() == Phase::Done
    });
    assert!(peak_accel(&s, from) <= ACCEL_MM_S2 * 1.03);
    check_all_executed(&s, &samples);
    // Aligned again after the resume: the last ticks command the samples themselves.
    let tr = s.trace.as_ref().unwrap();
    let tail = &tr[tr.len() - 300..];
    let want = &samples[samples.len() - 300..];
    for ((p, rate), w) in tail.iter().zip(want) {
        assert_eq!(*rate, 1.0);
        for a in 0..3 {
            assert_eq!(
                p[a].to_bits(),
                units().quantise(w.pos_mm[a]).unwrap().to_bits()
            );
        }
    }
}

#[test]
fn underrun_holds_on_the_path_before_the_buffer_runs_dry_and_the_host_resumes() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 2.0, PERIOD_S);
    let mut s = connected(&samples, LinkOptions::default());
    let mut next = 0;
    // The host's samples stop coming at 600 (a slow planner), without an end.
    run(&mut s, &samples, &mut next, 600, false, 2.0, |s| {
        s.board.state() == BoardState::Held
    });
    assert_eq!(s.board.fault(), Fault::Underrun);
    assert!(
        s.executed.len() < 600,
        "samples were left when it held: {}",
        s.executed.len()
    );
    let held = s.trace.as_ref().unwrap().last().unwrap().0;
    assert!(off_path(&held, &samples) < 1e-9, "on the path");
    assert!(peak_accel(&s, 0) <= ACCEL_MM_S2 * 1.03);
    assert_eq!(s.host.board().fault, Fault::Underrun);
    run(&mut s, &samples, &mut next, samples.len(), true, 5.0, |s| {
        s.host.phase() == Phase::Done
    });
    assert!(s.host.stats.auto_resumes >= 1);
    check_all_executed(&s, &samples);
}

#[test]
fn a_silent_host_trips_the_watchdog_and_the_board_holds_on_the_path() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 2.0, PERIOD_S);
    let opts = LinkOptions {
        watchdog_s: 0.05,
        ..LinkOptions::default()
    };
    let mut s = connected(&samples, opts);
    let mut next = 0;
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        2.0,
        |s| s.executed.len() >= 300,
    );
    s.host_silent = true;
    let t0 = s.now_us;
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        1.0,
        |s| s.board.state() == BoardState::Held,
    );
    assert_eq!(s.board.fault(), Fault::Watchdog);
    let held_after_s = (s.now_us - t0) as f64 * 1e-6;
    assert!(
        held_after_s > 0.05 && held_after_s < 0.05 + 0.2,
        "{held_after_s} s"
    );
    assert!(peak_accel(&s, 0) <= ACCEL_MM_S2 * 1.03);
    // The host speaks again: it resumes the hold and the job completes.
    s.host_silent = false;
    run(&mut s, &samples, &mut next, samples.len(), true, 5.0, |s| {
        s.host.phase() == Phase::Done
    });
    check_all_executed(&s, &samples);
}

#[test]
fn abort_slows_down_on_the_path_and_ends_the_job_with_its_last_sample() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 2.0, PERIOD_S);
    let mut s = connected(&samples, LinkOptions::default());
    let mut next = 0;
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        2.0,
        |s| s.executed.len() >= 400,
    );
    let from = s.trace.as_ref().unwrap().len();
    s.host.abort();
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        1.0,
        |s| s.host.phase() == Phase::Failed,
    );
    let err = s.host.take_failure().unwrap().to_string();
    let last = s.executed.len() - 1;
    assert!(
        err.starts_with(&format!("job aborted; last executed sample {last} (t = ")),
        "{err}"
    );
    assert_eq!(s.board.state(), BoardState::Idle);
    assert!(peak_accel(&s, from) <= ACCEL_MM_S2 * 1.03);
}

fn fails_with(samples: &[Sample], mut act: impl FnMut(&mut SimLink)) -> String {
    let mut s = connected(samples, LinkOptions::default());
    let mut next = 0;
    let t_end = s.now_us + 5_000_000;
    while s.now_us < t_end && s.host.phase() != Phase::Failed {
        s.feed(samples, 3, &mut next, samples.len()).unwrap();
        act(&mut s);
        s.step();
    }
    assert_eq!(s.board.state(), BoardState::Faulted);
    s.host
        .take_failure()
        .map(|e| e.to_string())
        .unwrap_or_default()
}

#[test]
fn a_driver_fault_stops_the_board_at_once_and_names_the_axis() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 2.0, PERIOD_S);
    let err = fails_with(&samples, |s| {
        if s.executed.len() == 300 && s.board.state() == BoardState::Running {
            s.board.inject_fault(Fault::DriverFault, Some(2));
        }
    });
    assert!(
        err.starts_with("board fault: driver fault (axis z, board at x = "),
        "{err}"
    );
    assert!(
        err.contains("last executed sample 299 (t = 0.299 s)"),
        "{err}"
    );
}

#[test]
fn leaving_the_travel_trips_the_limit_switch_on_that_axis() {
    // Centred at x = 190, radius 20: the circle reaches x = 210, beyond the 200 mm of travel.
    let samples: Vec<Sample> = circle(20.0, 200.0, RAMP_MM_S2, 1.0, PERIOD_S)
        .into_iter()
        .map(|s| Sample::new(s.t_s, &[s.pos_mm[0] + 190.0, s.pos_mm[1], s.pos_mm[2]]))
        .collect();
    let err = fails_with(&samples, |_| {});
    assert!(
        err.starts_with("board fault: limit switch (axis x, board at x = 2"),
        "{err}"
    );
}

#[test]
fn a_jump_faster_than_the_drive_steps_is_a_step_rate_fault() {
    // 1 mm in one period: 800 steps/mm * 1 mm / 1 ms = 800 kHz > 250 kHz.
    let samples: Vec<Sample> = (0..400)
        .map(|k| {
            Sample::new(
                k as f64 * PERIOD_S,
                &[if k < 250 { 0.0 } else { 1.0 }, 0.0, 0.0],
            )
        })
        .collect();
    let err = fails_with(&samples, |_| {});
    assert!(
        err.starts_with("board fault: step rate exceeded (axis x"),
        "{err}"
    );
    assert!(err.contains("last executed sample 249"), "{err}");
}

#[test]
fn events_apply_before_their_sample_and_times_follow_the_origin() {
    let t0 = 2.5;
    let samples: Vec<Sample> = (0..300)
        .map(|k| Sample::new(t0 + k as f64 * PERIOD_S, &[k as f64 * 0.01, 0.0, 0.0]))
        .collect();
    let mut s = connected(&samples, LinkOptions::default());
    s.host
        .push_event(BoardEvent::TimeOrigin { t0_s: t0 })
        .unwrap();
    let mut next = 0;
    let events = [
        (0usize, BoardEvent::Spindle { rpm: 9000.0 }),
        (
            120,
            BoardEvent::Coolant {
                mist: false,
                flood: true,
            },
        ),
        (300, BoardEvent::Spindle { rpm: 0.0 }),
    ];
    let mut applied = Vec::new();
    let t_end = s.now_us + 5_000_000;
    let mut ev = 0;
    while s.now_us < t_end && s.host.phase() != Phase::Done {
        while ev < events.len() && events[ev].0 == next {
            s.host.push_event(events[ev].1).unwrap();
            ev += 1;
        }
        let upto = events.get(ev).map_or(samples.len(), |e| e.0);
        s.feed(&samples, 3, &mut next, upto).unwrap();
        if next == samples.len() && ev == events.len() && s.host.room() > 0 {
            s.host.end().unwrap();
        }
        s.step();
        applied.extend(s.board.take_applied());
    }
    assert_eq!(s.host.phase(), Phase::Done);
    let want: Vec<(u32, BoardEvent)> = std::iter::once((0, BoardEvent::TimeOrigin { t0_s: t0 }))
        .chain(events.iter().map(|(i, e)| (*i as u32, *e)))
        .collect();
    assert_eq!(applied, want);
    for (e, smp) in s.executed.iter().zip(&samples) {
        assert_eq!(e.t_s.to_bits(), smp.t_s.to_bits());
    }
}

#[test]
fn a_stream_from_elsewhere_takes_its_start_as_the_board_position_and_says_so() {
    let first: Vec<Sample> = (0..50)
        .map(|k| Sample::new(k as f64 * PERIOD_S, &[k as f64 * 0.01, 0.0, 0.0]))
        .collect();
    let mut s = connected(&first, LinkOptions::default());
    s.stream(&first, 3, 5.0).unwrap();
    assert_eq!(
        s.host.rebased_from(),
        None,
        "a fresh board has no position to keep"
    );
    let second: Vec<Sample> = (0..50)
        .map(|k| Sample::new(k as f64 * PERIOD_S, &[5.0, k as f64 * 0.01, 0.0]))
        .collect();
    s.host.reset_stream();
    s.host
        .configure(&setup_for(&second, 3, PERIOD_S), s.now_us)
        .unwrap();
    s.run_until(1.0, |s| s.host.phase() == Phase::Ready);
    s.host.start(s.now_us).unwrap();
    s.run_until(1.0, |s| s.host.phase() == Phase::Streaming);
    let was = s
        .host
        .rebased_from()
        .expect("the board was at the first stream's end");
    assert_eq!(
        was,
        format!("x = {}, y = 0, z = 0 mm", units().quantise(0.49).unwrap())
    );
    s.executed.clear();
    s.stream(&second, 3, 5.0).unwrap();
    assert_eq!(s.executed.len(), 50);
}

#[test]
fn the_board_refuses_axes_it_does_not_have() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 0.2, PERIOD_S);
    let mut s = sim(LinkOptions::default(), Faults::default());
    let mut setup = setup_for(&samples, 3, PERIOD_S);
    setup.axis_ids[2] = 3;
    setup.axis_names[2] = "a".into();
    let err = s.connect(&setup).unwrap_err();
    assert!(matches!(err, LinkError::Refused { .. }), "{err}");
    assert_eq!(
        err.to_string(),
        "the board refused the configuration: axes the board does not have"
    );
}

#[test]
fn a_period_outside_the_board_range_is_refused_by_the_host() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 0.2, PERIOD_S);
    let mut s = sim(LinkOptions::default(), Faults::default());
    let err = s
        .connect(&setup_for(&samples, 3, 0.5))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("period_s = 0.5 is outside the board's 0.0001 .. 0.1 s"),
        "{err}"
    );
}

#[test]
fn a_go_back_n_board_loses_nothing_on_a_noisy_line() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 2.0, PERIOD_S);
    let mut spec = BoardSpec::from_config(&kerf_config::Config::builtin());
    spec.reorder_frames = 0;
    let line = Faults {
        corrupt: 0.01,
        drop_frame: 0.01,
        ..Faults::default()
    };
    let mut s = SimLink::new(spec, LinkOptions::default(), line, line, 3);
    s.connect(&setup_for(&samples, 3, PERIOD_S)).unwrap();
    s.stream(&samples, 3, 30.0).unwrap();
    check_all_executed(&s, &samples);
    assert_eq!(
        s.board.counters.beyond_window, s.board.counters.out_of_order,
        "it kept nothing past a gap"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Whatever arrives, in the middle of a stream, neither side panics.
    #[test]
    fn garbage_on_the_line_never_panics_either_side(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..300), 1..20)) {
        let samples = circle(R_MM, 200.0, RAMP_MM_S2, 0.3, PERIOD_S);
        let mut s = connected(&samples, LinkOptions::default());
        let mut next = 0;
        for c in &chunks {
            s.feed(&samples, 3, &mut next, samples.len()).unwrap();
            let now = s.now_us;
            s.board.receive(c, now);
            s.host.receive(c, now);
            for _ in 0..20 {
                s.step();
            }
        }
    }
}

#[test]
fn a_board_that_falls_silent_is_given_up_after_the_timeout_with_its_last_sample() {
    let samples = circle(R_MM, 200.0, RAMP_MM_S2, 2.0, PERIOD_S);
    let mut s = connected(&samples, LinkOptions::default());
    let mut next = 0;
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        2.0,
        |s| s.executed.len() >= 300,
    );
    // The cable is pulled: nothing from the board reaches the host any more.
    s.back = kerf_link::inject::Injector::new(
        Faults {
            drop: 1.0,
            ..Faults::default()
        },
        1,
    );
    let t0 = s.now_us;
    run(
        &mut s,
        &samples,
        &mut next,
        samples.len(),
        false,
        3.0,
        |s| s.host.phase() == Phase::Failed,
    );
    let after_s = (s.now_us - t0) as f64 * 1e-6;
    assert!(
        (0.95..1.1).contains(&after_s),
        "given up after timeout_s: {after_s} s"
    );
    let err = s.host.take_failure().unwrap().to_string();
    assert!(err.starts_with("board on sim lost: no frame from it for 1.0 s; the job is on hold, last executed sample "), "{err}");
    let (idx, pos) = s.host.last_executed().unwrap();
    assert!(
        (280..330).contains(&idx),
        "the acks the host heard reach about 300: {idx}"
    );
    assert_eq!(
        pos[0].to_bits(),
        units()
            .quantise(samples[idx as usize].pos_mm[0])
            .unwrap()
            .to_bits()
    );
}
