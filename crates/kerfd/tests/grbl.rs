//! kerfd in front of a grbl board (`daemon.backend = "grbl"`): a
//! character-counting grbl sender drives kerfd, kerfd drives the fake grbl
//! board on a pseudo-terminal. Every shipped program ends on its end point
//! to one step with the executed path within the tolerance; hold, resume,
//! overrides, jog and reset pass through (a reset as a hold, then the
//! reset); a vanished sender holds the board; a board that went away is
//! opened again and the last position it reported stays on show.

mod common;

use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use common::{Client, mpos, near, options, program, stream};
use fake_grbl::executed::{compare, part_programs};
use fake_grbl::{FakeGrbl, FakeOptions, PtyBoard};
use kerf_grbl::link::{Command, Link, LinkOptions, ProgramLine};
use kerf_grbl::status::MachineState;
use kerf_grbl::{Overrides, Realtime};
use kerfd::server::Background;

type P3 = [f64; 3];

/// A grbl board away from the origin, with G54 set, 1000 steps/mm and fast
/// axes.
fn board_options() -> FakeOptions {
    FakeOptions {
        start_mm: [7.0, -3.0, 12.0],
        work_offset_mm: [2.0, 1.0, 10.0],
        settings: vec![
            (12, 0.002),
            (100, 1000.0),
            (101, 1000.0),
            (102, 1000.0),
            (110, 30_000.0),
            (111, 30_000.0),
            (112, 30_000.0),
            (120, 2000.0),
        ],
        ..FakeOptions::default()
    }
}

const STEP_MM: f64 = 0.001;

/// kerfd driving the grbl board on `port`.
fn kerfd(port: &str, timeout_s: f64) -> Background {
    let mut o = options(timeout_s, |c| {
        c.daemon.backend = kerf_config::DaemonBackend::Grbl;
        c.grbl.port = Some(port.into());
    });
    o.time_scale = 1.0;
    Background::start(o).expect("kerfd starts")
}

/// Waits (10 s at most) for kerfd to report the board's position.
fn wait_connected(c: &mut Client, at: P3) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let r = c.status();
        let p = mpos(&r);
        if (0..3).all(|i| (p[i] - at[i]).abs() < 1e-3) {
            return;
        }
        assert!(
            Instant::now() < deadline,
            "kerfd never showed {at:?}: {r:?}"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn programs() -> Vec<PathBuf> {
    part_programs(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../programs"))
}

/// A character-counting grbl sender on kerfd: streams the program's own
/// lines (kerfd plans the NURBS), then waits for Idle.
fn send(addr: std::net::SocketAddr, text: &str) {
    let stream = TcpStream::connect(addr).unwrap();
    stream
        .set_read_timeout(Some(Duration::from_millis(5)))
        .unwrap();
    let mut link = Link::new(
        stream,
        LinkOptions {
            allow_oversize_lines: true,
            silence_timeout: Duration::from_secs(60),
            ..LinkOptions::default()
        },
    );
    link.connect().unwrap();
    let lines: Vec<ProgramLine> = text
        .lines()
        .enumerate()
        .map(|(i, t)| ProgramLine {
            text: t.trim_end_matches('\r').to_string(),
            source_line: i as u32 + 1,
        })
        .collect();
    let (_tx, rx) = mpsc::channel::<Command>();
    link.stream(&lines, &rx, &mut |_| {}).unwrap();
}

#[test]
fn every_shipped_program_through_kerfd_to_a_grbl_board() {
    let files = programs();
    assert!(files.len() >= 9, "{files:?}");
    let start = board_options().start_mm;
    for file in &files {
        let board = PtyBoard::start(board_options(), 50.0).unwrap();
        let d = kerfd(&board.path, 30.0);
        let mut c = Client::connect(d.addr);
        wait_connected(&mut c, start);
        drop(c);
        let text = std::fs::read_to_string(file).unwrap();
        send(d.addr, &text);
        let mut c = Client::connect(d.addr);
        let end_report = c.wait_state(MachineState::Idle);
        drop(c);
        drop(d);
        let fake: FakeGrbl = board.finish().unwrap();
        let name = file.display();
        // kerfd's machine coordinates are the board's: the program starts
        // at the board's machine position, in kerfd's (zero) work offsets.
        let path = &fake.log().path;
        let c = compare(&text, &name.to_string(), path, start, [0.0; 3]).unwrap();
        c.check(0.005, STEP_MM)
            .unwrap_or_else(|e| panic!("{name}: {e}"));
        for i in 0..3 {
            assert!(
                (mpos(&end_report)[i] - c.board_end_mm[i]).abs() < 1e-3,
                "{name}: kerfd reports {end_report:?}, the board is at {:?}",
                c.board_end_mm
            );
        }
        assert_eq!(fake.log().overflowed_bytes, 0, "{name}");
        eprintln!(
            "{name}: {} blocks, executed path within {:.2} / {:.2} um",
            c.blocks,
            c.executed_off_mm * 1e3,
            c.program_off_mm * 1e3
        );
    }
}

/// A board running, kerfd in front, a raw client streaming a long program.
fn running(timeout_s: f64) -> (PtyBoard, Background, Client) {
    let board = PtyBoard::start(
        FakeOptions {
            start_mm: [5.0, 5.0, 2.0],
            ..FakeOptions::default()
        },
        1.0,
    )
    .unwrap();
    let d = kerfd(&board.path, timeout_s);
    let mut c = Client::connect(d.addr);
    wait_connected(&mut c, [5.0, 5.0, 2.0]);
    let (answers, _) = stream(
        &mut c,
        &program("G21 G90\nG1 X150 F3000\nG1 Y150\nG1 X5\nG1 Y5\n"),
        128,
    );
    assert!(answers.iter().all(|a| a == "ok"), "{answers:?}");
    common::wait_past_x(&mut c, 8.0);
    (board, d, c)
}

#[test]
fn hold_resume_overrides_and_reset_pass_through() {
    let (board, d, mut c) = running(30.0);
    c.send(b"!");
    let held = c.wait_state(MachineState::Hold { complete: true });
    let x = mpos(&held)[0];
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(mpos(&c.status())[0], x, "the board holds");
    c.send(&[0x91, 0x91, 0x94]);
    c.send(b"~");
    common::wait_past_x(&mut c, x + 1.0);
    // A reset in motion: kerfd's sender hears ALARM:3 as from grbl, but the
    // board is held first and reset at rest: no alarm on the board, its
    // position kept.
    c.send(&[0x18]);
    let mut saw_alarm = false;
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        match c.try_line(Duration::from_millis(100)) {
            Some(l) if l == "ALARM:3" => saw_alarm = true,
            Some(l) if l == common::BANNER => break,
            _ => {}
        }
    }
    assert!(saw_alarm, "{:?}", c.log);
    c.wait_state(MachineState::Alarm);
    // $X waits for the stop to end: then the board is at rest.
    let (_, ok) = c.command("$X");
    assert_eq!(ok, "ok");
    let r = c.wait_state(MachineState::Idle);
    let stopped = mpos(&r);
    assert!(stopped[0] > x + 1.0 && stopped[0] < 150.0, "{r:?}");
    std::thread::sleep(Duration::from_millis(500));
    drop(c);
    drop(d);
    let fake = board.finish().unwrap();
    let rt = &fake.log().realtime;
    let hold = rt.iter().position(|r| *r == Realtime::FeedHold).unwrap();
    let resume = rt.iter().position(|r| *r == Realtime::CycleStart).unwrap();
    let last_hold = rt.iter().rposition(|r| *r == Realtime::FeedHold).unwrap();
    let reset = rt.iter().position(|r| *r == Realtime::SoftReset).unwrap();
    assert!(
        hold < resume && resume < last_hold && last_hold < reset,
        "{rt:?}"
    );
    // The overrides as kerfd's sender set them: 100 + 10 + 10 - 1.
    let mut ov = Overrides::default();
    for r in &rt[..reset] {
        ov.apply(*r);
    }
    assert_eq!(ov.feed_pct, 119, "{rt:?}");
    assert!(
        fake.log()
            .lines
            .iter()
            .any(|(l, a)| l == "$X" && a.starts_with("ok")),
        "the unlock reached the board"
    );
    assert_eq!(fake.state(), MachineState::Idle);
    assert!((fake.position()[0] - stopped[0]).abs() < 0.01);
}

#[test]
fn a_vanished_sender_holds_the_board() {
    let (board, d, c) = running(0.5);
    // The streaming client says nothing more: after 0.5 s kerfd holds.
    std::mem::forget(c);
    let mut other = Client::connect(d.addr);
    let r = other.wait_state(MachineState::Hold { complete: true });
    let x = mpos(&r)[0];
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(mpos(&other.status())[0], x);
    other.send(&[0x18]);
    std::thread::sleep(Duration::from_millis(500));
    drop(other);
    drop(d);
    let fake = board.finish().unwrap();
    assert!(fake.log().realtime.contains(&Realtime::FeedHold));
    assert!(x > 8.0 && x < 150.0, "{x}");
}

#[test]
fn jogs_go_to_the_board_as_grbl_jogs_and_cancel_without_alarm() {
    let board = PtyBoard::start(FakeOptions::default(), 1.0).unwrap();
    let d = kerfd(&board.path, 30.0);
    let mut c = Client::connect(d.addr);
    wait_connected(&mut c, [0.0; 3]);
    let (_, ok) = c.command("$J=G91 X100 F1200");
    assert_eq!(ok, "ok");
    c.wait_state(MachineState::Jog);
    common::wait_past_x(&mut c, 1.0);
    c.send(&[0x85]);
    let r = c.wait_state(MachineState::Idle);
    let x = mpos(&r)[0];
    assert!(x > 1.0 && x < 100.0, "{r:?}");
    let (_, ok) = c.command("G0 X0");
    assert_eq!(ok, "ok", "no alarm after a jog cancel");
    c.wait_state(MachineState::Idle);
    drop(c);
    drop(d);
    let fake = board.finish().unwrap();
    assert!(
        fake.log()
            .lines
            .iter()
            .any(|(l, a)| l.starts_with("$J=G53G90X100") && a.starts_with("ok")),
        "{:?}",
        fake.log().lines
    );
    assert!(fake.log().realtime.contains(&Realtime::JogCancel));
    assert_eq!(fake.position(), [0.0; 3]);
}

#[test]
fn a_board_that_went_away_is_opened_again() {
    let dir = std::env::temp_dir().join(format!("kerfd-grbl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let port = dir.join("ttyGRBL");
    let link = |target: &str| {
        let _ = std::fs::remove_file(&port);
        std::os::unix::fs::symlink(target, &port).unwrap();
    };
    let first = PtyBoard::start(
        FakeOptions {
            start_mm: [3.0, 4.0, 5.0],
            ..FakeOptions::default()
        },
        1.0,
    )
    .unwrap();
    link(&first.path);
    let d = kerfd(port.to_str().unwrap(), 30.0);
    let mut c = Client::connect(d.addr);
    wait_connected(&mut c, [3.0, 4.0, 5.0]);
    // The board goes away: kerfd says so and keeps showing where it was.
    first.finish().unwrap();
    let _ = std::fs::remove_file(&port);
    let deadline = Instant::now() + Duration::from_secs(10);
    let gone = loop {
        if let Some(l) = c.try_line(Duration::from_millis(100))
            && l.contains("gone")
        {
            break l;
        }
        assert!(Instant::now() < deadline, "{:?}", c.log);
    };
    assert!(
        gone.contains("last known position X3.000 Y4.000 Z5.000"),
        "{gone}"
    );
    assert_eq!(mpos(&c.status()), [3.0, 4.0, 5.0]);
    // Motion while it is gone is refused with an alarm that names the port.
    c.send(b"G0 X1\n");
    let deadline = Instant::now() + Duration::from_secs(10);
    while !c.log.iter().any(|l| l.starts_with("ALARM:")) {
        assert!(Instant::now() < deadline, "{:?}", c.log);
        let _ = c.try_line(Duration::from_millis(100));
    }
    // It comes back (another power-up, at another position): kerfd opens
    // it again and shows where it is.
    let second = PtyBoard::start(
        FakeOptions {
            start_mm: [1.0, 1.0, 1.0],
            ..FakeOptions::default()
        },
        1.0,
    )
    .unwrap();
    link(&second.path);
    wait_connected(&mut c, [1.0, 1.0, 1.0]);
    let (_, ok) = c.command("$X");
    assert_eq!(ok, "ok");
    let (_, ok) = c.command("G0 X2");
    assert_eq!(ok, "ok");
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let r = c.status();
        if r.state == MachineState::Idle && (mpos(&r)[0] - 2.0).abs() < 1e-3 {
            break;
        }
        assert!(Instant::now() < deadline, "{r:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    drop(c);
    drop(d);
    let fake = second.finish().unwrap();
    assert_eq!(fake.position(), [2.0, 1.0, 1.0]);
    let _ = std::fs::remove_dir_all(&dir);
}

/// A board at the origin whose probe touches the material at machine
/// Z = `plane_z`.
fn probing_board(plane_z: f64) -> PtyBoard {
    PtyBoard::start(
        FakeOptions {
            probe: Some(kerf_config::ProbeSurface {
                plane_z_mm: Some(plane_z),
                box_mm: None,
            }),
            ..FakeOptions::default()
        },
        1.0,
    )
    .unwrap()
}

#[test]
fn a_probe_on_the_board_sets_its_parameters_before_the_next_line_is_read() {
    let board = probing_board(-3.0);
    let d = kerfd(&board.path, 30.0);
    let mut c = Client::connect(d.addr);
    wait_connected(&mut c, [0.0; 3]);
    // The sender streams ahead (character counting): the line after the
    // probe is in kerfd's buffer long before the probe trips, and it uses
    // the trip height (work Z: machine -3 less G54's -1).
    let (answers, _) = stream(
        &mut c,
        &program("G21 G90 G10 L2 P1 Z-1\nG38.2 Z-10 F300\nG0 Z[#5063 + 1]\nG0 X[#5070 * 4]\n"),
        128,
    );
    assert_eq!(answers, ["ok"; 4], "{:?}", c.log);
    let r = c.wait_state(MachineState::Idle);
    let (params, _) = c.command("$#");
    assert!(
        params.iter().any(|l| l == "[PRB:0.000,0.000,-3.000:1]"),
        "{params:?}"
    );
    drop(c);
    drop(d);
    let fake = board.finish().unwrap();
    // Work Z -1 is machine -2; #5070 = 1.
    assert!(
        near(fake.position(), [4.0, 0.0, -2.0]),
        "{:?}",
        fake.position()
    );
    assert!(near(mpos(&r), [4.0, 0.0, -2.0]), "{r:?}");
    let lines: Vec<&str> = fake.log().lines.iter().map(|(l, _)| l.as_str()).collect();
    let probe = lines.iter().position(|l| l.starts_with("G38.2")).unwrap();
    let after = lines
        .iter()
        .position(|l| l.starts_with("G0") && l.contains("Z-2"))
        .unwrap_or_else(|| panic!("{lines:?}"));
    assert!(probe < after, "{lines:?}");
    // The probe came to rest below the contact; the line after it starts
    // from there (all its axes written).
    assert!(fake.log().lines[probe].1.starts_with("ok"));
}

#[test]
fn a_probe_without_contact_stops_the_program_at_its_line() {
    let board = probing_board(-30.0);
    let d = kerfd(&board.path, 30.0);
    let mut c = Client::connect(d.addr);
    wait_connected(&mut c, [0.0; 3]);
    let (answers, _) = stream(
        &mut c,
        &program("G21 G90\nG38.2 Z-2 F600\nG0 Z[#5063 + 5]\nG0 X10\n"),
        128,
    );
    assert_eq!(answers[..2], ["ok", "ok"], "{:?}", c.log);
    assert!(
        answers[2..].iter().all(|a| a == "error:9"),
        "nothing after the failed probe runs: {answers:?}"
    );
    assert!(c.log.iter().any(|l| l == "ALARM:5"), "{:?}", c.log);
    assert!(
        c.log.iter().any(|l| l.contains("G38.2 at line 2 failed")),
        "{:?}",
        c.log
    );
    c.wait_state(MachineState::Alarm);
    // kerfd shows where the board stopped: the probe's end.
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let r = c.status();
        if near(mpos(&r), [0.0, 0.0, -2.0]) {
            break;
        }
        assert!(Instant::now() < deadline, "{r:?}");
        std::thread::sleep(Duration::from_millis(50));
    }
    // Unlocked, the program goes on from there.
    let (_, ok) = c.command("$X");
    assert_eq!(ok, "ok");
    let (_, ok) = c.command("G91 G0 Z1");
    assert_eq!(ok, "ok");
    let r = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&r), [0.0, 0.0, -1.0]), "{r:?}");
    drop(c);
    drop(d);
    let fake = board.finish().unwrap();
    let lines: Vec<&str> = fake.log().lines.iter().map(|(l, _)| l.as_str()).collect();
    assert!(
        lines
            .iter()
            .all(|l| !l.contains("X10") && !l.contains("Z5")),
        "{lines:?}"
    );
    assert_eq!(fake.state(), MachineState::Idle);
}

#[test]
fn m66_on_a_grbl_board_is_refused_at_its_line() {
    let board = probing_board(-3.0);
    let d = kerfd(&board.path, 30.0);
    let mut c = Client::connect(d.addr);
    wait_connected(&mut c, [0.0; 3]);
    let (answers, _) = stream(&mut c, &program("M66 P0 L3 Q1\nG0 X1\n"), 128);
    assert_eq!(answers[1], "ok", "{answers:?}");
    assert!(answers[0].starts_with("error:"), "{answers:?}");
    assert!(
        c.log.iter().any(|l| l.contains("grbl has no inputs")),
        "{:?}",
        c.log
    );
    drop(c);
    drop(d);
    board.finish().unwrap();
}
