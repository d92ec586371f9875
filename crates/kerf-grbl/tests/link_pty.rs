//! The grbl sender against the fake grbl board on a pseudo-terminal pair:
//! character counting, error and alarm stops, hold and resume, a reset and
//! an interrupt (Ctrl-C) in motion, what the board says at connect.

use std::sync::mpsc;
use std::time::Duration;

use fake_grbl::{FakeGrbl, FakeOptions, PtyBoard};
use kerf_grbl::link::{Command, Event, Link, LinkOptions, ProgramLine, open_serial};
use kerf_grbl::{Error, MachineState, Realtime};
use serialport::SerialPort;

/// A fake board on a pty at `speed` times real time.
struct Board(PtyBoard);

impl Board {
    fn start(options: FakeOptions, speed: f64) -> Self {
        Self(PtyBoard::start(options, speed).expect("a pty pair"))
    }

    fn finish(self) -> FakeGrbl {
        self.0.finish().expect("the board's thread")
    }

    fn path(&self) -> &str {
        &self.0.path
    }
}

fn program(lines: &[&str]) -> Vec<ProgramLine> {
    lines
        .iter()
        .enumerate()
        .map(|(i, t)| ProgramLine {
            text: t.to_string(),
            source_line: i as u32 + 1,
        })
        .collect()
}

/// A program of `n` short moves of varied line lengths.
fn zigzag(n: usize) -> Vec<ProgramLine> {
    let mut lines = vec![ProgramLine {
        text: "G21 G90 G94".into(),
        source_line: 1,
    }];
    for k in 0..n {
        let x = (k % 7) as f64 * 0.5;
        let y = (k % 5) as f64 * 0.25 + 0.125 * (k % 3) as f64;
        let text = if k % 4 == 0 {
            format!("G1 X{x:.3} Y{y:.4} F1200")
        } else {
            format!("G1X{x:.1}Y{y:.3}")
        };
        lines.push(ProgramLine {
            text,
            source_line: k as u32 + 2,
        });
    }
    lines
}

fn connect(board: &Board) -> Link<Box<dyn SerialPort>> {
    let port = open_serial(board.path(), 115_200).unwrap();
    let mut link = Link::new(
        port,
        LinkOptions {
            status_interval: Duration::from_millis(50),
            ..LinkOptions::default()
        },
    );
    link.connect().unwrap();
    link
}

#[test]
fn streaming_counts_characters_and_every_line_arrives_and_is_answered_once() {
    let board = Board::start(FakeOptions::default(), 40.0);
    let mut link = connect(&board);
    let lines = zigzag(300);
    let (_tx, rx) = mpsc::channel();
    let mut acked = Vec::new();
    let summary = link
        .stream(&lines, &rx, &mut |e| {
            if let Event::Acknowledged { index, .. } = e {
                acked.push(*index);
            }
        })
        .unwrap();
    drop(link);
    let fake = board.finish();
    let log = fake.log();
    assert_eq!(
        acked,
        (0..lines.len()).collect::<Vec<_>>(),
        "each line answered once, in order"
    );
    assert!(
        summary.peak_in_flight_bytes <= 128,
        "{}",
        summary.peak_in_flight_bytes
    );
    assert!(
        summary.peak_in_flight_bytes > 100,
        "the buffer was used: {}",
        summary.peak_in_flight_bytes
    );
    assert_eq!(
        log.overflowed_bytes, 0,
        "kerf never overflows the receive buffer"
    );
    assert!(log.peak_rx_bytes <= 128);
    // Every byte arrived: the non-realtime bytes are the lines and the sync dwell.
    let mut expected: Vec<u8> = Vec::new();
    for l in &lines {
        expected.extend_from_slice(l.text.as_bytes());
        expected.push(b'\n');
    }
    expected.extend_from_slice(b"G4P0.01\n");
    let line_bytes: Vec<u8> = log
        .received
        .iter()
        .copied()
        .filter(|b| Realtime::from_byte(*b).is_none())
        .collect();
    assert_eq!(
        String::from_utf8_lossy(&line_bytes),
        String::from_utf8_lossy(&expected)
    );
    assert_eq!(log.lines.len(), lines.len() + 1);
    assert!(log.lines.iter().all(|(_, answer)| answer == "ok\r\n"));
    assert_eq!(
        summary.final_status.map(|s| s.state),
        Some(MachineState::Idle)
    );
    assert_eq!(fake.state(), MachineState::Idle);
    // The last line, k = 299, is `G1X2.5Y1.250`.
    assert_eq!(lines.last().unwrap().text, "G1X2.5Y1.250");
    // grbl rounds targets to whole steps (250/mm): 1.25 mm is 312.5 steps,
    // rounded away from zero to 313, 1.252 mm.
    let p = fake.position();
    assert!(
        (p[0] - 2.5).abs() < 1e-6 && (p[1] - 1.252).abs() < 1e-6 && p[2] == 0.0,
        "{p:?}"
    );
}

#[test]
fn an_error_stops_the_stream_and_names_the_program_line() {
    let board = Board::start(FakeOptions::default(), 40.0);
    let mut link = connect(&board);
    let mut lines = zigzag(40);
    lines[20].text = "G5.2 X1 Y1 P1".into();
    let bad_line = lines[20].source_line;
    let (_tx, rx) = mpsc::channel();
    let err = link.stream(&lines, &rx, &mut |_| {}).unwrap_err();
    match &err {
        Error::BoardError {
            code,
            source_line,
            text,
        } => {
            assert_eq!(
                (*code, *source_line, text.as_str()),
                (20, bad_line, "G5.2 X1 Y1 P1")
            );
        }
        other => panic!("expected a board error, got {other}"),
    }
    assert!(err.to_string().contains("error:20"), "{err}");
    drop(link);
    let fake = board.finish();
    assert_eq!(
        fake.log().resets,
        1,
        "kerf flushed what the board still buffered"
    );
    assert_eq!(fake.log().overflowed_bytes, 0);
    let sent = fake.log().received.iter().filter(|&&b| b == b'\n').count();
    assert!(
        sent < lines.len() + 1,
        "the stream stopped: {sent} lines sent"
    );
}

#[test]
fn an_alarm_stops_the_stream_near_its_program_line() {
    let board = Board::start(
        FakeOptions {
            soft_limits_mm: Some([[-50.0, 50.0]; 3]),
            ..FakeOptions::default()
        },
        40.0,
    );
    let mut link = connect(&board);
    let lines = program(&[
        "G21 G90",
        "G0 X10",
        "G1 X20 F6000",
        "G0 X80",
        "G0 X0",
        "G0 Y1",
    ]);
    let (_tx, rx) = mpsc::channel();
    let err = link.stream(&lines, &rx, &mut |_| {}).unwrap_err();
    match err {
        Error::Alarm { code, source_line } => assert_eq!((code, source_line), (2, 4)),
        other => panic!("expected an alarm, got {other}"),
    }
    drop(link);
    let fake = board.finish();
    assert_eq!(fake.state(), MachineState::Alarm);
}

#[test]
fn hold_and_resume_pass_through_as_realtime_bytes() {
    let board = Board::start(FakeOptions::default(), 10.0);
    let mut link = connect(&board);
    let lines = program(&["G21 G91 G94", "G1 X20 F1200", "G1 X20", "G1 X-40"]);
    let (tx, rx) = mpsc::channel();
    let mut saw_hold = false;
    let mut sent_hold = false;
    let mut resumed = false;
    let summary = link
        .stream(&lines, &rx, &mut |e| {
            if let Event::Status(s) = e {
                if s.state == MachineState::Run && !sent_hold {
                    tx.send(Command::Realtime(Realtime::FeedHold)).unwrap();
                    sent_hold = true;
                }
                if s.state == (MachineState::Hold { complete: true }) && !resumed {
                    saw_hold = true;
                    tx.send(Command::Realtime(Realtime::FeedOvrCoarsePlus))
                        .unwrap();
                    tx.send(Command::Realtime(Realtime::CycleStart)).unwrap();
                    resumed = true;
                }
            }
        })
        .unwrap();
    drop(link);
    let fake = board.finish();
    assert!(saw_hold, "the board reported Hold:0");
    assert_eq!(
        summary.final_status.map(|s| s.state),
        Some(MachineState::Idle)
    );
    let rt = &fake.log().realtime;
    for r in [
        Realtime::FeedHold,
        Realtime::FeedOvrCoarsePlus,
        Realtime::CycleStart,
    ] {
        assert!(rt.contains(&r), "{r:?} reached the board");
    }
    assert_eq!(fake.position(), [0.0; 3]);
}

#[test]
fn a_board_in_alarm_is_refused_before_any_line_is_sent() {
    let board = Board::start(
        FakeOptions {
            soft_limits_mm: Some([[-5.0, 5.0]; 3]),
            ..FakeOptions::default()
        },
        10.0,
    );
    let mut link = connect(&board);
    let (_tx, rx) = mpsc::channel::<Command>();
    assert!(matches!(
        link.stream(&program(&["G0 X10"]), &rx, &mut |_| {}),
        Err(Error::Alarm { code: 2, .. })
    ));
    link.realtime(Realtime::SoftReset).unwrap();
    let err = link
        .stream(&program(&["G0 X1", "G0 X2"]), &rx, &mut |_| {})
        .unwrap_err();
    assert!(
        matches!(&err, Error::NotIdle { state } if state == "Alarm"),
        "{err}"
    );
    drop(link);
    let fake = board.finish();
    let lines_received = fake.log().received.iter().filter(|&&b| b == b'\n').count();
    assert_eq!(
        lines_received, 2,
        "only the first program (its line and the sync dwell) reached the board"
    );
}

/// Streams a long move and sends `command` once the board runs; returns the
/// error the job ends with and the board.
fn stop_in_motion(command: Command, stop_timeout: Duration) -> (Error, FakeGrbl) {
    let board = Board::start(
        FakeOptions {
            start_mm: [5.0, 5.0, 2.0],
            ..FakeOptions::default()
        },
        10.0,
    );
    let port = open_serial(board.path(), 115_200).unwrap();
    let mut link = Link::new(
        port,
        LinkOptions {
            status_interval: Duration::from_millis(50),
            stop_timeout,
            ..LinkOptions::default()
        },
    );
    link.connect().unwrap();
    let lines = program(&["G21 G90 G94", "G1 X150 F3000", "G1 Y100", "G1 X5"]);
    let (tx, rx) = mpsc::channel();
    let mut sent = false;
    let err = link
        .stream(&lines, &rx, &mut |e| {
            if let Event::Status(s) = e
                && s.state == MachineState::Run
                && !sent
            {
                tx.send(command).unwrap();
                sent = true;
            }
        })
        .unwrap_err();
    drop(link);
    (err, board.finish())
}

#[test]
fn an_interrupt_holds_the_board_then_resets_it_at_rest() {
    let (err, fake) = stop_in_motion(Command::Interrupt, Duration::from_secs(20));
    let Error::Interrupted { stopped, .. } = &err else {
        panic!("expected an interrupt, got {err}");
    };
    assert!(stopped.at_rest, "{err}");
    assert_eq!(stopped.alarm, None, "{err}");
    // The hold went out before the reset, and the reset found the board at
    // rest: no ALARM:3, the position kept, nothing more ran.
    let rt = &fake.log().realtime;
    let hold = rt.iter().position(|r| *r == Realtime::FeedHold).unwrap();
    let reset = rt.iter().position(|r| *r == Realtime::SoftReset).unwrap();
    assert!(hold < reset, "{rt:?}");
    assert_eq!(fake.state(), MachineState::Idle);
    let p = fake.position();
    assert!(p[0] > 5.0 && p[0] < 150.0 && p[1] == 5.0, "{p:?}");
    let reported = stopped.position_mm.unwrap();
    assert!((reported[0] - p[0]).abs() < 0.01, "{reported:?} vs {p:?}");
    assert!(err.to_string().contains("came to rest"), "{err}");
}

#[test]
fn a_reset_in_motion_is_a_hold_first_and_an_alarm_is_reported() {
    let (err, fake) = stop_in_motion(
        Command::Realtime(Realtime::SoftReset),
        Duration::from_secs(20),
    );
    let Error::ResetByOperator { stopped, .. } = &err else {
        panic!("expected a reset, got {err}");
    };
    assert!(stopped.at_rest && stopped.alarm.is_none(), "{err}");
    assert_eq!(fake.state(), MachineState::Idle);
    assert_eq!(fake.log().resets, 1);
    // A board that does not come to rest in time is reset anyway, and the
    // alarm it raises is said.
    let (err, fake) = stop_in_motion(
        Command::Realtime(Realtime::SoftReset),
        Duration::from_millis(1),
    );
    let Error::ResetByOperator { stopped, .. } = &err else {
        panic!("expected a reset, got {err}");
    };
    assert_eq!(stopped.alarm, Some(3), "{err}");
    assert!(err.to_string().contains("ALARM:3"), "{err}");
    assert_eq!(fake.state(), MachineState::Alarm);
}

#[test]
fn board_info_reads_settings_offsets_and_the_position() {
    let board = Board::start(
        FakeOptions {
            start_mm: [5.0, 5.0, 2.0],
            work_offset_mm: [1.0, 2.0, 0.0],
            settings: vec![(12, 0.004), (100, 80.0), (10, 0.0)],
            ..FakeOptions::default()
        },
        10.0,
    );
    let mut link = connect(&board);
    let info = link.board_info().unwrap();
    assert_eq!(info.state, MachineState::Idle);
    assert_eq!(info.settings.arcs().arc_tolerance_mm, 0.004);
    assert_eq!(info.settings.steps_per_mm()[0], 80.0);
    assert_eq!(
        (info.planner_blocks, info.rx_buffer_bytes),
        (Some(15), Some(128))
    );
    assert_eq!(info.wco_mm, [1.0, 2.0, 0.0]);
    // $10=0: the board reports WPos; the machine position is WPos + WCO.
    assert_eq!(info.mpos_mm, [5.0, 5.0, 2.0]);
    assert_eq!(info.wpos_mm(), [4.0, 3.0, 2.0]);
}
