//! The probe input and the input query (kerf-link version 2), on a simulated
//! line: a probe stream stops where the board's input trips and reports the
//! latched position; a version-1 board is refused clearly.

use kerf_link::board::BoardSpec;
use kerf_link::host::{LinkOptions, Phase};
use kerf_link::inject::Faults;
use kerf_link::testing::{SimLink, setup_for};
use kerf_link::wire::{BoardEvent, ProbeMode, ProbeOutcome};
use kerf_rt::Sample;

const PERIOD_S: f64 = 0.001;

fn spec(plane_z_mm: f64, version: u8) -> BoardSpec {
    let mut spec = BoardSpec::from_config(&kerf_config::Config::builtin());
    spec.probe = Some(kerf_config::ProbeSurface {
        plane_z_mm: Some(plane_z_mm),
        box_mm: None,
    });
    spec.version = version;
    spec
}

/// A straight Z move from `z0` to `z1` at `v` mm/s, one sample a period.
fn z_move(z0: f64, z1: f64, v: f64) -> Vec<Sample> {
    let n = ((z1 - z0).abs() / (v * PERIOD_S)).ceil() as usize;
    (1..=n)
        .map(|k| {
            let z = z0 + (z1 - z0) * k as f64 / n as f64;
            Sample::new(k as f64 * PERIOD_S, &[1.0, 2.0, z])
        })
        .collect()
}

fn probe(spec: BoardSpec, z0: f64, z1: f64, mode: ProbeMode) -> (SimLink, usize) {
    let samples = z_move(z0, z1, 2.0);
    let mut setup = setup_for(&samples, 3, PERIOD_S);
    setup.start_mm[2] = z0;
    let mut s = SimLink::new(
        spec,
        LinkOptions::default(),
        Faults::default(),
        Faults::default(),
        3,
    );
    s.connect(&setup).unwrap();
    assert_eq!(s.host.version(), 2);
    s.host.push_event(BoardEvent::Probe { mode }).unwrap();
    s.stream(&samples, 3, 30.0).unwrap();
    assert_eq!(s.host.phase(), Phase::Done);
    (s, samples.len())
}

#[test]
fn a_probe_stops_at_the_contact_and_reports_the_latched_sample() {
    let (s, total) = probe(spec(-3.0, 2), 0.0, -10.0, ProbeMode::Contact);
    let p = *s.host.probe_outcome().expect("an outcome");
    assert_eq!(p.outcome, ProbeOutcome::Tripped);
    // Latched at the first commanded position in contact: within one
    // sample's travel (2 um at 2 mm/s and 1 ms) below the plane.
    let z = p.trip.v[2];
    assert!((-3.002..=-3.0).contains(&z), "trip at z {z}");
    assert_eq!((p.trip.v[0], p.trip.v[1]), (1.0, 2.0));
    // Stopped on its own ramp, further along the move, within v^2 / 2a
    // (+ a sample) of the trip; nothing after the probe was executed.
    let past = z - p.rest.v[2];
    assert!(
        (0.0..0.004).contains(&past),
        "rest {} trip {z}",
        p.rest.v[2]
    );
    assert!(
        s.host.executed() < total as u32 / 2,
        "{}",
        s.host.executed()
    );
    assert!(
        p.trip_index > 1400 && p.trip_index < 1510,
        "{}",
        p.trip_index
    );
    assert_eq!(s.board.last_probe(), Some(&p));
}

#[test]
fn a_probe_without_contact_runs_to_its_end_and_says_so() {
    let (s, total) = probe(spec(-30.0, 2), 0.0, -4.0, ProbeMode::Contact);
    let p = s.host.probe_outcome().unwrap();
    assert_eq!(p.outcome, ProbeOutcome::NotTripped);
    assert_eq!(s.host.executed(), total as u32);
    assert_eq!(p.rest.v[2], -4.0);
}

#[test]
fn a_probe_away_from_the_surface_trips_on_loss_of_contact() {
    let (s, _) = probe(spec(-3.0, 2), -5.0, 0.0, ProbeMode::Loss);
    let p = s.host.probe_outcome().unwrap();
    assert_eq!(p.outcome, ProbeOutcome::Tripped);
    assert!((-3.0..=-2.998).contains(&p.trip.v[2]), "{}", p.trip.v[2]);
}

#[test]
fn a_probe_armed_in_contact_is_already_tripped() {
    let (s, _) = probe(spec(-3.0, 2), -5.0, -8.0, ProbeMode::Contact);
    let p = s.host.probe_outcome().unwrap();
    assert_eq!(p.outcome, ProbeOutcome::AlreadyTripped);
    assert_eq!(p.trip.v[2], -5.0);
}

#[test]
fn the_inputs_are_read_on_request() {
    let mut s = SimLink::new(
        spec(-3.0, 2),
        LinkOptions::default(),
        Faults::default(),
        Faults::default(),
        5,
    );
    s.board.set_digital_input(1, true);
    s.board.set_digital_input(3, true);
    s.board.set_digital_input(3, false);
    s.board.set_analog_input(0, 2.5);
    s.host.hello(s.now_us);
    assert!(s.run_until(5.0, |s| s.host.phase() == Phase::Ready));
    s.host.ask_inputs(s.now_us).unwrap();
    assert!(s.run_until(5.0, |s| s.host.phase() == Phase::Ready));
    let i = s.host.inputs().unwrap();
    assert_eq!((i.digital_count, i.digital, i.probe), (4, 0b10, false));
    assert_eq!((i.analog.n, i.analog.v[0]), (2, 2.5));
}

#[test]
fn a_version_1_board_streams_but_is_refused_probing_and_inputs() {
    let samples = z_move(0.0, -1.0, 2.0);
    let mut s = SimLink::new(
        spec(-3.0, 1),
        LinkOptions::default(),
        Faults::default(),
        Faults::default(),
        9,
    );
    s.connect(&setup_for(&samples, 3, PERIOD_S)).unwrap();
    assert_eq!(s.host.version(), 1);
    let e = s
        .host
        .push_event(BoardEvent::Probe {
            mode: ProbeMode::Contact,
        })
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("needs kerf-link version 2") && e.contains("speaks version 1"),
        "{e}"
    );
    s.stream(&samples, 3, 10.0).unwrap();
    let e = s.host.ask_inputs(s.now_us).unwrap_err().to_string();
    assert!(e.contains("M66"), "{e}");
}

#[test]
fn the_version_2_messages_match_the_documented_bytes() {
    use kerf_link::wire::HostMsg;
    let body = |m: HostMsg<'_>| {
        let mut b = Vec::new();
        m.encode(&mut b);
        b
    };
    assert_eq!(
        body(HostMsg::Event {
            epoch: 1,
            seq: 0,
            before_index: 0,
            event: BoardEvent::Probe {
                mode: ProbeMode::Contact
            },
        }),
        [0x11, 1, 0, 0, 0, 0, 0, 6, 1]
    );
    assert_eq!(body(HostMsg::ProbeRequest { epoch: 1 }), [0x24, 1]);
    assert_eq!(body(HostMsg::InputRequest { nonce: 1 }), [0x25, 1, 0, 0, 0]);
    // A probe mode that does not exist does not decode.
    assert!(HostMsg::decode(&[0x11, 1, 0, 0, 0, 0, 0, 6, 3]).is_err());
}

/// Trip error and overshoot against the feed, on the simulated line (the
/// builtin machine: 1 ms, quantised 2^-16 mm). The trip is the first
/// commanded position in contact: at most one sample's travel past the
/// plane; the overshoot is the board's stop ramp, v^2 / 2a plus a sample.
/// `cargo test -p kerf-link --test probe -- --nocapture trip_error` prints
/// the table in docs/kerf-link.md, section 19.
#[test]
fn trip_error_and_overshoot_stay_within_a_sample_and_the_stop_ramp() {
    // Off the samples' grid.
    const PLANE: f64 = -3.000_37;
    let a = BoardSpec::from_config(&kerf_config::Config::builtin()).axes[2]
        .unwrap()
        .max_accel_mm_s2;
    println!(
        "| feed mm/min | trip past the plane, um | bound (feed x T), um | overshoot past the trip, um | v^2/2a, um |"
    );
    println!("|---|---|---|---|---|");
    for feed_mm_min in [30.0, 120.0, 600.0, 1200.0, 3000.0] {
        let v = feed_mm_min / 60.0;
        let samples = z_move(0.0, -10.0, v);
        let mut setup = setup_for(&samples, 3, PERIOD_S);
        setup.start_mm[2] = 0.0;
        let mut s = SimLink::new(
            spec(PLANE, 2),
            LinkOptions::default(),
            Faults::default(),
            Faults::default(),
            11,
        );
        s.connect(&setup).unwrap();
        s.host
            .push_event(BoardEvent::Probe {
                mode: ProbeMode::Contact,
            })
            .unwrap();
        s.stream(&samples, 3, 60.0).unwrap();
        let p = *s.host.probe_outcome().unwrap();
        assert_eq!(p.outcome, ProbeOutcome::Tripped);
        let past_um = (PLANE - p.trip.v[2]) * 1e3;
        let over_um = (p.trip.v[2] - p.rest.v[2]) * 1e3;
        let bound_um = v * PERIOD_S * 1e3 + 0.016;
        let ramp_um = v * v / (2.0 * a) * 1e3;
        println!("| {feed_mm_min} | {past_um:.3} | {bound_um:.3} | {over_um:.3} | {ramp_um:.3} |");
        assert!(
            (0.0..=bound_um).contains(&past_um),
            "{feed_mm_min}: {past_um}"
        );
        assert!(
            over_um >= 0.0 && over_um <= 1.1 * ramp_um + 2.0 * bound_um,
            "{feed_mm_min}: {over_um} vs {ramp_um}"
        );
    }
}

/// On a line that damages and drops what it carries both ways, the probe's
/// outcome still arrives (PROBE is asked for again until it does) and is
/// the same as on a clean line.
#[test]
fn the_outcome_survives_a_noisy_line() {
    let noisy = Faults::parse("corrupt=0.01,drop-frame=0.05").unwrap();
    for seed in 0..8u64 {
        let samples = z_move(0.0, -10.0, 2.0);
        let mut setup = setup_for(&samples, 3, PERIOD_S);
        setup.start_mm[2] = 0.0;
        let mut s = SimLink::new(spec(-3.0, 2), LinkOptions::default(), noisy, noisy, seed);
        s.connect(&setup).unwrap();
        s.host
            .push_event(BoardEvent::Probe {
                mode: ProbeMode::Contact,
            })
            .unwrap();
        s.stream(&samples, 3, 60.0).unwrap();
        let p = s.host.probe_outcome().unwrap();
        assert_eq!(p.outcome, ProbeOutcome::Tripped, "seed {seed}");
        assert!(
            (-3.002..=-3.0).contains(&p.trip.v[2]),
            "seed {seed}: {:?}",
            p.trip
        );
        assert_eq!(Some(p), s.board.last_probe(), "seed {seed}");
    }
}
