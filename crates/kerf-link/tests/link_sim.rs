//! Host and board over simulated faulty lines: every sample arrives, once, in
//! order, bit for bit, whatever the lines do.

use kerf_link::board::BoardSpec;
use kerf_link::host::LinkOptions;
use kerf_link::inject::Faults;
use kerf_link::testing::{SimLink, circle, random_walk, setup_for, thesis_curve};
use kerf_link::{Units, wire::BoardState};
use kerf_rt::Sample;

const PERIOD_S: f64 = 0.001;

fn spec() -> BoardSpec {
    let mut s = BoardSpec::from_config(&kerf_config::Config::builtin());
    // The random walk uses six axes.
    let x = s.axes[0];
    for a in s.axes.iter_mut() {
        if a.is_none() {
            *a = x;
        }
    }
    s
}

fn noisy() -> Faults {
    Faults {
        corrupt: 0.01,
        drop_frame: 0.01,
        ..Faults::default()
    }
}

/// Streams `samples` and checks the board executed exactly what the units make of them.
fn check(samples: &[Sample], axes: usize, units: Units, line: Faults, seed: u64) -> SimLink {
    let opts = LinkOptions {
        units,
        ..LinkOptions::default()
    };
    let mut sim = SimLink::new(spec(), opts, line, line, seed);
    sim.connect(&setup_for(samples, axes, PERIOD_S)).unwrap();
    // Simulated time: underrun holds on the worst lines stretch the job.
    let budget_s = samples.len() as f64 * PERIOD_S * 10.0 + 5.0;
    sim.stream(samples, axes, budget_s).unwrap();
    assert_eq!(sim.executed.len(), samples.len(), "samples executed");
    for (k, (e, s)) in sim.executed.iter().zip(samples).enumerate() {
        assert_eq!(e.index as usize, k, "sample order");
        assert_eq!(e.t_s.to_bits(), s.t_s.to_bits(), "t of sample {k}");
        for a in 0..axes {
            let want = units.quantise(s.pos_mm[a]).unwrap();
            assert_eq!(
                e.pos_mm[a].to_bits(),
                want.to_bits(),
                "sample {k} axis {a}: {} vs {want}",
                e.pos_mm[a]
            );
        }
    }
    assert_eq!(sim.board.state(), BoardState::Idle);
    eprintln!(
        "soft holds {} retransmits {} of {} frames",
        sim.board.counters.soft_holds, sim.host.stats.retransmits, sim.host.stats.frames_sent
    );
    sim
}

#[test]
fn a_clean_line_executes_the_quantised_circle() {
    let s = circle(20.0, 200.0, 2000.0, 2.0, PERIOD_S);
    let sim = check(&s, 3, Units::Quantised { bits: 16 }, Faults::default(), 1);
    assert_eq!(sim.host.stats.retransmits, 0);
    assert_eq!(
        sim.board.counters.soft_holds, 0,
        "no underrun on a clean line"
    );
}

#[test]
fn one_percent_corrupted_bytes_and_dropped_frames_both_ways_lose_nothing_quantised() {
    let s = circle(20.0, 200.0, 2000.0, 3.0, PERIOD_S);
    let sim = check(&s, 3, Units::Quantised { bits: 16 }, noisy(), 2);
    assert!(
        sim.host.stats.retransmits > 10,
        "faults did happen: {:?}",
        sim.host.stats
    );
    assert!(sim.fwd.stats.corrupted > 0 && sim.back.stats.frames_dropped > 0);
}

#[test]
fn one_percent_corrupted_bytes_and_dropped_frames_both_ways_lose_nothing_exact() {
    // 100 mm/s: at 200 the curve's 5.6 mm radius needs more than the 2000 mm/s^2 of the axes.
    let s = thesis_curve(100.0, PERIOD_S);
    let sim = check(&s, 3, Units::Exact, noisy(), 3);
    assert!(sim.host.stats.retransmits > 10);
}

#[test]
fn six_axes_of_random_walk_survive_dropped_and_delayed_bytes() {
    let s = random_walk(5000, 6, 9, 150.0, 1500.0, 80.0, PERIOD_S);
    let line = Faults {
        drop: 0.005,
        delay: 0.002,
        delay_s: 0.003,
        corrupt: 0.005,
        ..Faults::default()
    };
    check(&s, 6, Units::Quantised { bits: 20 }, line, 4);
    check(&s, 6, Units::Exact, line, 5);
}

/// Issue 11, item 8: a line noisy enough that every frame needs many tries
/// still completes while frames keep getting through (2 % of the bytes
/// damaged both ways, exact positions: a full frame arrives whole about one
/// time in 150).
#[test]
fn two_percent_damaged_bytes_with_exact_positions_completes() {
    let s = circle(20.0, 100.0, 2000.0, 1.0, PERIOD_S);
    let line = Faults {
        corrupt: 0.02,
        ..Faults::default()
    };
    check(&s, 3, Units::Exact, line, 11);
}

/// Issue 11, item 8: 5 % of the bytes held back 20 ms both ways (a slow,
/// bursty line that carries about a byte a millisecond, a quarter of what the
/// stream needs): slower than real time, the board holding for underrun and
/// resuming many times, but complete and exact. It used to stall after 75
/// samples: the host timed every frame on its own with a timeout shorter than
/// the queue on the line, so it sent each frame again behind its first copy,
/// and the board queued an ack every 10 ms behind a line slower than that,
/// telling the host an ever older state (docs/kerf-link.md, "Timers").
#[test]
fn five_percent_of_bytes_delayed_20_ms_completes() {
    let s = circle(20.0, 100.0, 2000.0, 0.5, PERIOD_S);
    let line = Faults {
        delay: 0.05,
        delay_s: 0.02,
        ..Faults::default()
    };
    let opts = LinkOptions {
        units: Units::Quantised { bits: 16 },
        ..LinkOptions::default()
    };
    for seed in [12, 13, 14] {
        let mut sim = SimLink::new(spec(), opts, line, line, seed);
        sim.connect(&setup_for(&s, 3, PERIOD_S)).unwrap();
        sim.stream(&s, 3, 120.0).unwrap();
        assert_eq!(sim.executed.len(), s.len());
        for (e, want) in sim.executed.iter().zip(&s) {
            assert_eq!(e.t_s.to_bits(), want.t_s.to_bits());
            for a in 0..3 {
                let q = opts.units.quantise(want.pos_mm[a]).unwrap();
                assert_eq!(e.pos_mm[a].to_bits(), q.to_bits());
            }
        }
        assert!(
            sim.board.counters.soft_holds > 0,
            "the line is slower than the stream"
        );
    }
}

/// The worst lines of issue 11, item 8, several seeds each, both position
/// units: a job either completes exactly or fails with a reason that names
/// the line (`Noisy`, or `Lost` with nothing acknowledged), by the host's own
/// bounds; never "no answer" from a board that answers, never a stream that
/// goes on without end.
#[test]
fn faulty_lines_complete_exactly_or_fail_honestly() {
    let s = circle(20.0, 100.0, 2000.0, 0.5, PERIOD_S);
    let f = |corrupt: f64, drop_frame: f64, delay: f64| Faults {
        corrupt,
        drop_frame,
        delay,
        delay_s: 0.02,
        ..Faults::default()
    };
    let lines = [
        // (name, line, must complete)
        ("3 % corrupt", f(0.03, 0.0, 0.0), true),
        ("5 % corrupt", f(0.05, 0.0, 0.0), true),
        ("10 % frames dropped", f(0.0, 0.10, 0.0), true),
        ("5 % delayed, 2 % corrupt", f(0.02, 0.0, 0.05), true),
        // A CAPS answer (44 bytes) arrives whole 1 time in 100 at 10 %, 1 in
        // 20 000 at 20 %: the handshake gives up after 10 s, naming the noise.
        ("10 % corrupt", f(0.10, 0.0, 0.0), false),
        ("20 % corrupt", f(0.20, 0.0, 0.0), false),
    ];
    for (name, line, must_complete) in lines {
        for units in [Units::Quantised { bits: 16 }, Units::Exact] {
            for seed in 40..43 {
                let opts = LinkOptions {
                    units,
                    ..LinkOptions::default()
                };
                let mut sim = SimLink::new(spec(), opts, line, line, seed);
                let r = sim
                    .connect(&setup_for(&s, 3, PERIOD_S))
                    .and_then(|()| sim.stream(&s, 3, 1000.0));
                let at_s = sim.now_us as f64 * 1e-6;
                match r {
                    Ok(()) => {
                        assert_eq!(sim.executed.len(), s.len(), "{name} {units:?} {seed}");
                        let (e, want) = (sim.executed.last().unwrap(), s.last().unwrap());
                        for a in 0..3 {
                            let q = units.quantise(want.pos_mm[a]).unwrap();
                            assert_eq!(e.pos_mm[a].to_bits(), q.to_bits(), "{name} end");
                        }
                    }
                    Err(
                        e
                        @ (kerf_link::LinkError::Noisy { .. } | kerf_link::LinkError::Lost { .. }),
                    ) if !must_complete => {
                        // The host's own bounds: 10 s of patience for a request,
                        // 10 s without an acknowledgement in a stream.
                        assert!(at_s < 100.0, "{name}: failed only after {at_s} s");
                        eprintln!("{name} {units:?} seed {seed}: failed at {at_s:.1} s: {e}");
                    }
                    Err(e) => panic!("{name} {units:?} seed {seed}: at {at_s:.1} s: {e}"),
                }
            }
        }
    }
}

/// Issue 11, item 8: a board that answers every frame with a NAK (the line
/// to it damages everything) is given up after the link timeout, with a
/// reason that says so; its NAKs are not progress.
#[test]
fn naks_alone_do_not_keep_a_stream_alive() {
    let s = circle(20.0, 100.0, 2000.0, 2.0, PERIOD_S);
    let opts = LinkOptions {
        units: Units::Quantised { bits: 16 },
        ..LinkOptions::default()
    };
    let mut sim = SimLink::new(spec(), opts, Faults::default(), Faults::default(), 13);
    sim.connect(&setup_for(&s, 3, PERIOD_S)).unwrap();
    let mut next = 0;
    sim.feed(&s, 3, &mut next, 300).unwrap();
    sim.run_until(0.1, |_| false);
    // From now on every byte to the board is damaged.
    sim.fwd = kerf_link::inject::Injector::new(
        Faults {
            corrupt: 1.0,
            ..Faults::default()
        },
        99,
    );
    let started = sim.now_us;
    let err = sim.stream(&s, 3, 30.0).expect_err("the link fails");
    let after_s = (sim.now_us - started) as f64 * 1e-6;
    let text = err.to_string();
    assert!(text.contains("no frame acknowledged"), "{text}");
    assert!(
        sim.host.stats.naks > 0,
        "the board did answer: {:?}",
        sim.host.stats
    );
    // Ten timeouts of 1 s: bounded, though the NAKs never stop.
    assert!(
        (9.0..=11.5).contains(&after_s),
        "given up after {after_s} s (timeout 1 s)"
    );
}

/// Issue 11, item 8: a handshake on a line that damages most frames is
/// asked again (for a bounded time) and, if no answer ever arrives whole,
/// says the line is noisy rather than "no answer".
#[test]
fn a_noisy_handshake_is_retried_and_named_as_noise() {
    let s = circle(20.0, 100.0, 2000.0, 0.2, PERIOD_S);
    let setup = setup_for(&s, 3, PERIOD_S);
    // 5 %: many answers damaged, enough whole: it connects.
    let line = Faults {
        corrupt: 0.05,
        ..Faults::default()
    };
    for seed in 20..24 {
        let mut sim = SimLink::new(spec(), LinkOptions::default(), line, line, seed);
        sim.connect(&setup)
            .unwrap_or_else(|e| panic!("seed {seed}: {e}"));
    }
    // 20 %: hardly a frame of the answer's length arrives whole: "noisy",
    // after the bounded patience, never "no answer".
    let all = Faults {
        corrupt: 0.2,
        ..Faults::default()
    };
    let mut sim = SimLink::new(spec(), LinkOptions::default(), Faults::default(), all, 30);
    sim.host.hello(sim.now_us);
    let started = sim.now_us;
    sim.run_until(60.0, |s| s.host.phase() == kerf_link::host::Phase::Failed);
    let err = sim.host.take_failure().expect("fails").to_string();
    assert!(err.contains("damaged") && err.contains("noisy"), "{err}");
    let after_s = (sim.now_us - started) as f64 * 1e-6;
    assert!((5.0..=12.0).contains(&after_s), "gave up after {after_s} s");
}
