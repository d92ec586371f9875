//! kerfd driving a kerf-link board (`daemon.backend = "board"`): the reference
//! board on a pseudo-terminal executes what a grbl client streams, and a board
//! that is not there raises an alarm with the reason instead of moving.

mod common;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use common::{Client, mpos, near, options, program, stream};
use kerf_grbl::status::MachineState;
use kerf_link::board::{Board, BoardSpec};
use kerf_link::serve::{MemoryRecorder, Pty, ServeOptions, serve};
use kerfd::server::Background;

fn board_options(port: &str) -> kerfd::Options {
    let mut o = options(30.0, |c| {
        c.daemon.backend = kerf_config::DaemonBackend::Board;
        c.board.port = Some(port.into());
    });
    // The board keeps its own clock: real time on both sides.
    o.time_scale = 1.0;
    o
}

#[test]
fn a_streamed_program_is_executed_by_the_board() {
    let mut pty = Pty::open().unwrap();
    let path = pty.path.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let spec = BoardSpec::from_config(&kerf_config::Config::builtin());
    let board = std::thread::spawn(move || {
        let mut board = Board::new(spec);
        let mut rec = MemoryRecorder::default();
        let opts = ServeOptions {
            speed: 1.0,
            ..ServeOptions::default()
        };
        let r = serve(&mut pty.master, &mut board, &opts, &mut rec, &s);
        (r, rec)
    });

    let d = Background::start(board_options(&path)).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    let lines = program("G21 G90 G94\nG1 X5 Y2 F1200\nG1 X0 Y4\n");
    let (answers, _) = stream(&mut c, &lines, 128);
    assert!(answers.iter().all(|a| a == "ok"), "{answers:?}");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [0.0, 4.0, 0.0]), "{end:?}");
    drop(c);
    drop(d);
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let (served, rec) = board.join().unwrap();
    served.expect("the board served the link without error");
    assert!(rec.executed.len() > 100, "{} samples", rec.executed.len());
    let last = rec.executed.last().unwrap();
    assert!(
        (last.pos_mm[0] - 0.0).abs() < 1e-3 && (last.pos_mm[1] - 4.0).abs() < 1e-3,
        "the board ended at {:?}",
        &last.pos_mm[..3]
    );
    // Every executed sample lies on the programmed path, within the corner
    // tolerance where the corner is blended.
    let seg = |p: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / (dx * dx + dy * dy)).clamp(0.0, 1.0);
        (p[0] - a[0] - t * dx).hypot(p[1] - a[1] - t * dy)
    };
    let worst = rec
        .executed
        .iter()
        .map(|e| {
            let p = [e.pos_mm[0], e.pos_mm[1]];
            seg(p, [0.0, 0.0], [5.0, 2.0]).min(seg(p, [5.0, 2.0], [0.0, 4.0]))
        })
        .fold(0.0, f64::max);
    assert!(worst < 0.0101, "{worst} mm off the path");
}

#[test]
fn a_board_that_is_not_there_raises_an_alarm_and_nothing_moves() {
    let d = Background::start(board_options("/nonexistent/kerf-board")).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    c.send(b"G1 X5 F1200\n");
    // The job thread finds no board at once: the line is answered "ok" if it
    // was queued before the job failed, "error:9" (locked by the alarm)
    // otherwise; either way exactly once.
    let answer = loop {
        let l = c.line();
        if l == "ok" || l.starts_with("error:") {
            break l;
        }
    };
    assert!(answer == "ok" || answer == "error:9", "{answer}");
    let r = c.wait_state(MachineState::Alarm);
    assert_eq!(mpos(&r), [0.0, 0.0, 0.0]);
    assert!(
        c.log.iter().any(|l| l.contains("/nonexistent/kerf-board")),
        "the reason names the port: {:?}",
        c.log
    );
}

/// A board that vanishes mid-program while lines wait behind a full planner
/// queue: the job ends in alarm, and the waiting line is refused (error:9)
/// instead of starting a job of its own; one alarm, one answer per line.
#[test]
fn lines_waiting_when_the_board_vanishes_are_refused_not_run() {
    let mut pty = Pty::open().unwrap();
    let path = pty.path.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let spec = BoardSpec::from_config(&kerf_config::Config::builtin());
    let board = std::thread::spawn(move || {
        let mut board = Board::new(spec);
        let mut rec = MemoryRecorder::default();
        let opts = ServeOptions {
            speed: 1.0,
            vanish_after: Some(200),
            ..ServeOptions::default()
        };
        serve(&mut pty.master, &mut board, &opts, &mut rec, &s)
    });
    let mut o = board_options(&path);
    o.config.lookahead_moves = 2;
    let d = Background::start(o).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    let lines: Vec<String> = (1..=6).map(|i| format!("G1 X{} F600", 2 * i)).collect();
    for l in &lines {
        c.send(format!("{l}\n").as_bytes());
    }
    let mut answers = Vec::new();
    while answers.len() < lines.len() {
        let l = c.line();
        if l == "ok" || l.starts_with("error:") {
            answers.push(l);
        }
    }
    // The queue holds two moves: the rest waited, and were refused once the
    // board had gone.
    assert!(answers.iter().any(|a| a == "error:9"), "{:?}", c.log);
    let first_refused = answers.iter().position(|a| a != "ok").unwrap();
    assert!(
        answers[first_refused..].iter().all(|a| a == "error:9"),
        "{answers:?}"
    );
    let r = c.wait_state(MachineState::Alarm);
    assert!(mpos(&r)[0] < 12.0, "the program did not run on: {r:?}");
    std::thread::sleep(Duration::from_millis(200));
    c.status();
    let alarms = c.log.iter().filter(|l| l.starts_with("ALARM:")).count();
    assert_eq!(alarms, 1, "one failed job, one alarm: {:?}", c.log);
    stop.store(true, Ordering::Relaxed);
    let _ = board.join();
}

#[test]
fn board_without_a_port_is_refused_at_start() {
    let o = options(30.0, |c| {
        c.daemon.backend = kerf_config::DaemonBackend::Board;
        c.board.port = None;
    });
    let e = Background::start(o).err().expect("refused");
    assert!(e.to_string().contains("[board] port"), "{e}");
}

/// The reference board with a probe plane at machine Z `plane_z_mm`, at
/// real time; what it executed, once stopped.
fn probing_board(
    plane_z_mm: f64,
) -> (
    String,
    Arc<AtomicBool>,
    std::thread::JoinHandle<MemoryRecorder>,
) {
    let mut pty = Pty::open().unwrap();
    let path = pty.path.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let mut spec = BoardSpec::from_config(&kerf_config::Config::builtin());
    spec.probe = Some(kerf_config::ProbeSurface {
        plane_z_mm: Some(plane_z_mm),
        box_mm: None,
    });
    let h = std::thread::spawn(move || {
        let mut board = Board::new(spec);
        let mut rec = MemoryRecorder::default();
        let opts = ServeOptions {
            speed: 1.0,
            ..ServeOptions::default()
        };
        serve(&mut pty.master, &mut board, &opts, &mut rec, &s).unwrap();
        rec
    });
    (path, stop, h)
}

#[test]
fn a_probe_on_the_board_sets_its_parameters_before_the_next_line_is_read() {
    let (path, stop, board) = probing_board(-3.0);
    let d = Background::start(board_options(&path)).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    // The sender streams ahead (character counting): the line after the
    // probe waits in kerfd's buffer until the probe has reported, and uses
    // the trip height (work Z: machine -3 less G54's -1).
    let (answers, _) = stream(
        &mut c,
        &program(
            "G21 G90 G10 L2 P1 Z-1\nG38.2 Z-10 F300\nG1 Z[#5063 + 1] F1200\nG1 X[#5070 * 4]\n",
        ),
        128,
    );
    assert_eq!(answers, ["ok"; 4], "{:?}", c.log);
    let r = c.wait_state(MachineState::Idle);
    let (params, _) = c.command("$#");
    let prb = params
        .iter()
        .find(|l| l.starts_with("[PRB:"))
        .unwrap_or_else(|| panic!("{params:?}"));
    // Latched within one sample (5 mm/s x 1 ms) below the plane.
    assert!(
        prb.starts_with("[PRB:0.000,0.000,-3.00") && prb.ends_with(":1]"),
        "{prb}"
    );
    drop(c);
    drop(d);
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let rec = board.join().unwrap();
    let lowest = rec
        .executed
        .iter()
        .map(|e| e.pos_mm[2])
        .fold(f64::INFINITY, f64::min);
    // The board stopped a few um past the contact; nothing went further.
    assert!((-3.02..=-3.0).contains(&lowest), "{lowest}");
    // Then up to the trip height + 1 (work Z -1 less a few um: machine
    // -2), and X to #5070 * 4.
    let last = rec.executed.last().unwrap();
    assert_eq!((last.pos_mm[0], last.pos_mm[1]), (4.0, 0.0));
    assert!(
        (-2.0051..=-2.0).contains(&last.pos_mm[2]),
        "{:?}",
        &last.pos_mm[..3]
    );
    // The trip is latched before the board's stop ramp ends below it.
    assert!(
        last.pos_mm[2] - 1.0 >= lowest && last.pos_mm[2] - 1.0 - lowest < 0.02,
        "{lowest}"
    );
    let m = mpos(&r);
    assert!(
        near([m[0], m[1], -2.0], [4.0, 0.0, -2.0]) && (m[2] - last.pos_mm[2]).abs() < 1e-3,
        "{r:?}"
    );
}

#[test]
fn a_probe_without_contact_on_the_board_raises_alarm_5_and_nothing_after_it_runs() {
    let (path, stop, board) = probing_board(-30.0);
    let d = Background::start(board_options(&path)).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    let (answers, _) = stream(
        &mut c,
        &program("G21 G90\nG38.2 Z-2 F600\nG1 X10 F1200\nG1 Y10\n"),
        128,
    );
    assert_eq!(answers[..2], ["ok", "ok"], "{:?}", c.log);
    assert!(answers[2..].iter().all(|a| a == "error:9"), "{answers:?}");
    assert!(c.log.iter().any(|l| l == "ALARM:5"), "{:?}", c.log);
    assert!(
        c.log.iter().any(|l| l.contains("G38.2 at line 2 failed")),
        "{:?}",
        c.log
    );
    drop(c);
    drop(d);
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let rec = board.join().unwrap();
    assert!(rec.executed.iter().all(|e| e.pos_mm[0] == 0.0));
    let last = rec.executed.last().unwrap();
    assert_eq!(last.pos_mm[2], -2.0);
}

#[test]
fn m66_reads_the_board_inputs_before_the_next_line() {
    let (path, stop, board) = probing_board(-30.0);
    let d = Background::start(board_options(&path)).expect("kerfd starts");
    let mut c = Client::connect(d.addr);
    // The board's inputs are all off: a wait for high times out (-1), a
    // wait for low is met at once (0); the lines after them use #5399.
    let t = std::time::Instant::now();
    let (answers, _) = stream(
        &mut c,
        &program("G21 G90\nM66 P0 L3 Q0.3\nG1 X[#5399 + 2] F1200\nM66 P1 L4 Q5\nG1 Y[#5399 + 3]\n"),
        128,
    );
    assert_eq!(answers, ["ok"; 5], "{:?}", c.log);
    assert!(t.elapsed() >= Duration::from_millis(300));
    let r = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&r), [1.0, 3.0, 0.0]), "{r:?}");
    // An input the board does not have: error:20 with the reason.
    let (msgs, answer) = c.command("M66 P9 L0");
    assert_eq!(answer, "error:20", "{msgs:?}");
    assert!(
        c.log
            .iter()
            .any(|l| l.contains("M66 at line") && l.contains("4 digital inputs")),
        "{:?}",
        c.log
    );
    drop(c);
    drop(d);
    std::thread::sleep(Duration::from_millis(100));
    stop.store(true, Ordering::Relaxed);
    let rec = board.join().unwrap();
    let last = rec.executed.last().unwrap();
    assert_eq!((last.pos_mm[0], last.pos_mm[1]), (1.0, 3.0));
}
