//! Canonical moves to segments.

use kerf_gcode::canonical::{
    ArcMove, Linear, Move, MoveKind, NurbsDialect, NurbsMove, PathControl, Plane, Position,
};
use kerf_geom::{Geometry, Nurbs, Path, Point};
use kerf_interp::{InterpError, MoveConverter, SegmentKind};

fn pos(x: f64, y: f64, z: f64, a: f64) -> Position {
    Position([x, y, z, a, 0.0, 0.0])
}

fn xyz() -> MoveConverter<3> {
    MoveConverter::new([0, 1, 2], [200.0, 200.0, 100.0]).unwrap()
}

fn motion<const D: usize>(c: &MoveConverter<D>, kind: MoveKind) -> (Geometry<D>, f64, bool) {
    match c.convert(&Move { line: 9, kind }).unwrap().unwrap().kind {
        SegmentKind::Motion(m) => (m.path, m.feed_mm_s, m.rapid),
        SegmentKind::Dwell { .. } => panic!("not a motion"),
    }
}

#[test]
fn rapid_runs_at_the_axis_limited_feed() {
    // 30 mm in X at 200 mm/s, 40 mm in Z at 100 mm/s: Z limits, 100 * 50 / 40.
    let (path, feed, rapid) = motion(
        &xyz(),
        MoveKind::Rapid(Linear {
            from: pos(0., 0., 0., 0.),
            to: pos(30., 0., 40., 0.),
        }),
    );
    assert!(rapid);
    assert_eq!(path.length(), 50.0);
    assert_eq!(feed, 125.0);
}

#[test]
fn line_keeps_its_programmed_feed_and_zero_length_lines_vanish() {
    let line = |to| MoveKind::Line {
        geometry: Linear {
            from: pos(1., 1., 1., 0.),
            to,
        },
        feed_mm_s: 20.0,
        path: PathControl::ExactStop,
    };
    let (_, feed, rapid) = motion(&xyz(), line(pos(2., 1., 1., 0.)));
    assert_eq!((feed, rapid), (20.0, false));
    assert_eq!(
        xyz()
            .convert(&Move {
                line: 1,
                kind: line(pos(1., 1., 1., 0.))
            })
            .unwrap(),
        None
    );
}

#[test]
fn arc_in_the_zx_plane() {
    let arc = ArcMove {
        from: pos(0., 0., 10., 0.),
        to: pos(10., 0., 0., 0.),
        center: [0.0; 3],
        plane: Plane::ZX,
        clockwise: false,
        extra_turns: 0,
    };
    let (path, _, _) = motion(
        &xyz(),
        MoveKind::Arc {
            geometry: arc,
            feed_mm_s: 5.0,
            path: PathControl::default(),
        },
    );
    assert!((path.length() - 5.0 * std::f64::consts::PI).abs() < 1e-12);
    assert_eq!(path.end(), Point::<3>::new(10.0, 0.0, 0.0));
}

#[test]
fn nurbs_gets_the_extra_axes_held_at_their_start() {
    let curve = Nurbs::new(
        1,
        vec![
            Point::<3>::new(0.0, 0.0, 0.0),
            Point::<3>::new(3.0, 4.0, 0.0),
        ],
        vec![1.0, 1.0],
        vec![0.0, 0.0, 1.0, 1.0],
    )
    .unwrap();
    let nm = NurbsMove {
        from: pos(0., 0., 0., 45.),
        to: pos(3., 4., 0., 45.),
        curve,
        dialect: NurbsDialect::FanucG062,
    };
    let c4 = MoveConverter::new([0, 1, 2, 3], [200.0, 200.0, 100.0, 360.0]).unwrap();
    let (path, feed, _) = motion(
        &c4,
        MoveKind::Nurbs {
            geometry: Box::new(nm),
            feed_mm_s: 7.0,
            path: PathControl::default(),
        },
    );
    assert_eq!(feed, 7.0);
    assert_eq!(path.end(), Point::<4>::new(3.0, 4.0, 0.0, 45.0));
    assert_eq!(path.length(), 5.0);
}

#[test]
fn bad_moves_are_refused_with_their_line() {
    let c = xyz();
    let zero_feed = MoveKind::Line {
        geometry: Linear {
            from: pos(0., 0., 0., 0.),
            to: pos(1., 0., 0., 0.),
        },
        feed_mm_s: 0.0,
        path: PathControl::default(),
    };
    assert_eq!(
        c.convert(&Move {
            line: 4,
            kind: zero_feed
        }),
        Err(InterpError::Feed {
            line: 4,
            feed_mm_s: 0.0
        })
    );
    let rotary = MoveKind::Rapid(Linear {
        from: pos(0., 0., 0., 0.),
        to: pos(0., 0., 0., 90.),
    });
    let err = c
        .convert(&Move {
            line: 5,
            kind: rotary,
        })
        .unwrap_err();
    assert_eq!(err, InterpError::AxisMissing { line: 5, axis: 'A' });
    assert_eq!(
        err.to_string(),
        "line 5: the move changes axis A, which the machine does not have"
    );
    let on_centre = ArcMove {
        from: pos(0., 0., 0., 0.),
        to: pos(1., 0., 0., 0.),
        center: [0.0; 3],
        plane: Plane::XY,
        clockwise: true,
        extra_turns: 0,
    };
    let err = c.convert(&Move {
        line: 6,
        kind: MoveKind::Arc {
            geometry: on_centre,
            feed_mm_s: 1.0,
            path: PathControl::default(),
        },
    });
    assert_eq!(err, Err(InterpError::Arc { line: 6 }));
}

#[test]
fn non_motion_moves_take_no_segment_but_dwell_does() {
    let c = xyz();
    assert_eq!(
        c.convert(&Move {
            line: 1,
            kind: MoveKind::End
        })
        .unwrap(),
        None
    );
    let dwell = c
        .convert(&Move {
            line: 2,
            kind: MoveKind::Dwell { seconds: 0.5 },
        })
        .unwrap()
        .unwrap();
    assert_eq!(dwell.kind, SegmentKind::Dwell { seconds: 0.5 });
}

#[test]
fn converter_from_the_builtin_config() {
    let config = kerf_config::Config::builtin();
    assert!(MoveConverter::<3>::from_config(&config).is_ok());
    assert_eq!(
        MoveConverter::<4>::from_config(&config),
        Err(InterpError::Axes { found: 3 })
    );
}
