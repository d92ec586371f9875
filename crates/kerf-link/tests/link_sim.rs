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
