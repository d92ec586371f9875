//! Issue 11, 7: absurd values are refused with a clear error before anything
//! is planned, so no loop waits on them: a feed of 1e-6 mm/min (10 mm in 19
//! years), a dwell of 1e14 s, coordinates of 1e14 mm, machine limits of 1e-300.

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, Move, parse_line_into};
use kerf_geom::Point;
use kerf_interp::{AnyInterpolator, InterpError, MoveConverter, PlannedSampler};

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

/// The converter's verdict on the last move of `text`.
fn convert_last(text: &str) -> Result<(), InterpError> {
    let conv = MoveConverter::<3>::from_config(&Config::builtin()).unwrap();
    for m in moves(text) {
        conv.convert(&m)?;
    }
    Ok(())
}

#[test]
fn a_feed_below_the_slowest_planned_is_refused_with_its_line() {
    let e = convert_last("G21 G90\nG1 X10 F0.000001\n").unwrap_err();
    assert!(matches!(e, InterpError::FeedTooLow { line: 2, .. }), "{e}");
    assert!(
        e.to_string().contains("below the slowest kerf plans"),
        "{e}"
    );
    // 0.06 mm/min is the slowest accepted.
    convert_last("G21 G90\nG1 X10 F0.06\n").unwrap();
}

#[test]
fn a_dwell_beyond_a_day_is_refused_with_its_line() {
    let e = convert_last("G21 G90\nG4 P100000000000000\n").unwrap_err();
    assert!(
        matches!(e, InterpError::DwellTooLong { line: 2, .. }),
        "{e}"
    );
    convert_last("G21 G90\nG4 P86400\n").unwrap();
}

#[test]
fn coordinates_beyond_a_kilometre_are_refused_with_their_line() {
    for text in [
        "G21 G90\nG1 X100000000000000 F600\n",
        "G21 G90\nG0 Y-2000000\n",
        "G21 G90\nG2 X100000000000000 Y0 I50000000000000 J0 F600\n",
        "G21 G90\nG06.2 P3 K0 X0 Y0 R1 F600\nK0 X100000000000000 Y0 R1\nK0 X10 Y10 R1\nK1\nK1\nK1\n",
    ] {
        let e = convert_last(text).unwrap_err();
        assert!(matches!(e, InterpError::Coordinate { .. }), "{text}: {e}");
        assert!(e.to_string().contains("1 km"), "{e}");
    }
    convert_last("G21 G90\nG1 X999999 F600\n").unwrap();
}

#[test]
fn machine_limits_the_planner_cannot_plan_for_are_refused() {
    let start = Point::<3>::zeros();
    let sampler = |c: &Config| {
        PlannedSampler::<3, _>::new(
            c,
            start,
            AnyInterpolator::new(kerf_config::Interpolator::Exact),
        )
    };
    for (what, set) in [
        (
            "max_velocity_mm_s",
            (|c: &mut Config| c.axes[1].max_velocity_mm_s = 1e-300) as fn(&mut Config),
        ),
        ("max_accel_mm_s2", |c: &mut Config| {
            c.axes[0].max_accel_mm_s2 = 1e-300
        }),
        ("max_jerk_mm_s3", |c: &mut Config| {
            c.axes[2].max_jerk_mm_s3 = 1e-300
        }),
        ("max_jerk_mm_s3", |c: &mut Config| {
            c.axes[2].max_jerk_mm_s3 = 1e300
        }),
        ("chord_tolerance_mm", |c: &mut Config| {
            c.chord_tolerance_mm = 1e-300
        }),
        ("corner_tolerance_mm", |c: &mut Config| {
            c.corner_tolerance_mm = f64::NAN
        }),
    ] {
        let mut c = Config::builtin();
        set(&mut c);
        let e = sampler(&c)
            .err()
            .unwrap_or_else(|| panic!("{what} accepted"));
        assert!(e.to_string().contains(what), "{what}: {e}");
    }
    // And a period outside 10 us .. 100 ms given to the sampler.
    let e = sampler(&Config::builtin())
        .unwrap()
        .with_period(1.0)
        .err()
        .unwrap();
    assert!(e.to_string().contains("period_s"), "{e}");
    assert!(
        sampler(&Config::builtin())
            .unwrap()
            .with_period(0.1)
            .is_ok()
    );
}
