//! The simulated machine (state, travel), the dry run (its text), and the
//! conformance checks every backend passes.

use kerf_rt::dryrun::{DryRun, Format};
use kerf_rt::sim::{self, Bounds, Sim};
use kerf_rt::testing::{self, Recorder, VecSource};
use kerf_rt::{
    AlarmCause, Backend, BackendError, Control, Event, Item, LoopConfig, Outcome, Pacing, Sample,
    State, run_job,
};

const PERIOD_S: f64 = 0.001;

fn machine() -> kerf_config::Config {
    kerf_config::Config::builtin()
}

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

/// Checks a program's bounds against the built-in machine's travel
/// (x, y: -200..200, z: -100..100): `Ok` or the line and axis refused.
fn check(moves: &[(u32, [f64; 3], [f64; 3])]) -> Result<(), (u32, String)> {
    let mut b = Bounds::new();
    for (line, lo, hi) in moves {
        b.include_box(*line, lo, hi);
    }
    match sim::check_travel(&b, &sim::machine_axes(&machine())) {
        Ok(()) => Ok(()),
        Err(BackendError::TravelRefused { line, axis, .. }) => Err((line, axis)),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn a_program_inside_the_travel_is_accepted() {
    assert_eq!(
        check(&[
            (1, [0.0; 3], [10.0, 10.0, 0.0]),
            (2, [-200.0, -200.0, -100.0], [200.0, 200.0, 100.0])
        ]),
        Ok(())
    );
}

#[test]
fn a_program_outside_the_travel_is_refused_with_its_line() {
    let moves = [
        (3, [0.0; 3], [10.0, 10.0, 0.0]),
        (9, [0.0, 0.0, -100.5], [0.0, 0.0, 0.0]),
        (12, [0.0; 3], [250.0, 0.0, 0.0]),
    ];
    assert_eq!(check(&moves), Err((9, "z".to_string())));
    assert_eq!(check(&moves[2..]), Err((12, "x".to_string())));
}

#[test]
fn a_program_with_a_nan_coordinate_is_refused() {
    assert_eq!(
        check(&[(4, [f64::NAN, 0.0, 0.0], [0.0; 3])]),
        Err((4, "x".to_string()))
    );
}

#[test]
fn the_refusal_message_names_line_axis_and_travel() {
    let mut b = Bounds::new();
    b.include_point(17, &[0.0, 201.0, 0.0]);
    let e = sim::check_travel(&b, &sim::machine_axes(&machine()))
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "line 17: axis y would leave its travel: 201 mm is outside [-200, 200]"
    );
}

#[test]
fn a_streamed_move_leaving_the_travel_raises_an_alarm_and_stops_inside() {
    let items = testing::smooth_line(&[190.0, 0.0, 0.0], &[210.0, 0.0, 0.0], 0.5, PERIOD_S, 5);
    let control = Control::new();
    let mut sim = Sim::new(&machine()).as_fast_as_possible();
    let setup = testing::setup_xyz(PERIOD_S, [190.0, 0.0, 0.0]);
    let report = run_job(
        &mut VecSource::new(items),
        &mut sim,
        &setup,
        &cfg(),
        &control,
    )
    .unwrap();
    assert!(
        matches!(report.outcome, Outcome::Fault(BackendError::Travel { .. })),
        "{:?}",
        report.outcome
    );
    let last = report.last.unwrap();
    assert!(
        last.pos_mm[0] <= 200.0 && last.pos_mm[0] > 199.0,
        "{:?}",
        last.pos_mm
    );
    assert_eq!(
        sim.state().pos_mm,
        last.pos_mm,
        "the sample outside was not executed"
    );
    assert!(sim.state().alarm);
    assert_eq!(control.status().state, State::Alarm);
    assert_eq!(control.status().alarm, Some(AlarmCause::Travel));
    assert_eq!(control.status().line, 5);
}

#[test]
fn sim_keeps_spindle_coolant_tool_and_peaks() {
    let mut items = vec![
        Item::Event(Event::Spindle { rpm: 12000.0 }),
        Item::Event(Event::Coolant {
            mist: false,
            flood: true,
        }),
        Item::Event(Event::ToolChange { tool: 3 }),
    ];
    items.extend(testing::smooth_line(
        &[0.0; 3],
        &[10.0, 0.0, 0.0],
        1.0,
        PERIOD_S,
        2,
    ));
    let control = Control::new();
    let mut sim = Sim::new(&machine()).as_fast_as_possible();
    let report = run_job(
        &mut VecSource::new(items),
        &mut sim,
        &testing::setup_xyz(PERIOD_S, [0.0; 3]),
        &cfg(),
        &control,
    )
    .unwrap();
    assert!(report.outcome.is_completed());
    let st = sim.state();
    assert_eq!(
        (st.spindle_rpm, st.mist, st.flood, st.tool),
        (12000.0, false, true, 3)
    );
    let status = control.status();
    assert_eq!(
        (status.spindle_rpm, status.flood, status.tool),
        (12000.0, true, 3)
    );
    // Peak speed of the quintic: 1.875 L / T.
    assert!(
        (st.peak_vel_mm_s[0] - 18.75).abs() < 0.01,
        "{}",
        st.peak_vel_mm_s[0]
    );
    assert!(
        (st.peak_accel_mm_s2[0] - 57.735).abs() < 0.5,
        "{}",
        st.peak_accel_mm_s2[0]
    );
    assert!(
        (st.peak_jerk_mm_s3[0] - 600.0).abs() < 10.0,
        "{}",
        st.peak_jerk_mm_s3[0]
    );
    assert!(
        report
            .backend_summary
            .starts_with("sim: 1001 samples, end x=10 y=0 z=0"),
        "{}",
        report.backend_summary
    );
}

#[test]
fn sim_refuses_to_start_outside_the_travel() {
    let mut sim = Sim::new(&machine());
    let err = sim
        .start(&testing::setup_xyz(PERIOD_S, [0.0, 0.0, 150.0]))
        .unwrap_err();
    assert!(
        matches!(err, BackendError::Travel { ref axis, .. } if axis == "z"),
        "{err:?}"
    );
}

/// A `Write` that can be read back.
#[derive(Clone, Default)]
struct Shared(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl std::io::Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0.lock().unwrap().extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

fn dry_run(format: Format, samples: &[Sample]) -> Result<String, BackendError> {
    let out = Shared::default();
    let mut d = DryRun::new(Box::new(out.clone()), format);
    let items = samples.iter().map(|s| Item::Sample(*s)).collect();
    let report = run_job(
        &mut VecSource::new(items),
        &mut d,
        &testing::setup_xyz(PERIOD_S, [0.0; 3]),
        &cfg(),
        &Control::new(),
    )?;
    if let Outcome::Fault(e) = report.outcome {
        return Err(e);
    }
    Ok(String::from_utf8(out.0.lock().unwrap().clone()).unwrap())
}

#[test]
fn dry_run_prints_csv_in_shortest_round_trip_form() {
    let s = [
        Sample::new(0.0, &[0.0, 0.0, 0.0]),
        Sample::new(0.001, &[0.1 + 0.2, -1e-7, 12.0]),
    ];
    assert_eq!(
        dry_run(Format::Csv, &s).unwrap(),
        "t,x,y,z\n0.0,0.0,0.0,0.0\n0.001,0.30000000000000004,-1e-7,12.0\n"
    );
}

#[test]
fn dry_run_prints_json_lines() {
    let s = [Sample::new(0.002, &[1.5, 2.0, -3.25])];
    assert_eq!(
        dry_run(Format::Jsonl, &s).unwrap(),
        "{\"t\":0.002,\"x\":1.5,\"y\":2.0,\"z\":-3.25}\n"
    );
}

#[test]
fn dry_run_refuses_a_non_finite_coordinate() {
    let e = dry_run(Format::Csv, &[Sample::new(0.0, &[f64::INFINITY, 0.0, 0.0])]).unwrap_err();
    assert!(e.to_string().contains("non-finite"), "{e}");
}

#[test]
fn every_backend_passes_the_conformance_checks() {
    testing::conformance(|| Sim::new(&machine())).unwrap();
    testing::conformance(|| DryRun::new(Box::new(std::io::sink()), Format::Csv)).unwrap();
    testing::conformance(|| Recorder::new(Pacing::AsFastAsPossible)).unwrap();
}
