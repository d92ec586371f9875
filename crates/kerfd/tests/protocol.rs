//! kerfd against raw bytes on 127.0.0.1: the protocol behaviours grbl
//! senders rely on (issue 6).

mod common;

use std::time::{Duration, Instant};

use common::{BANNER, Client, mpos, near, options, program, start, stream, wait_past_x};
use kerf_grbl::status::MachineState;
use kerfd::server::Background;

const PROGRAM: &str = include_str!("fixtures/lines_arc_nurbs.nc");

#[test]
fn a_whole_program_with_character_counting_gets_one_ok_per_line_and_ends_where_it_says() {
    let d = start();
    let mut c = Client::connect(d.addr);
    let lines = program(PROGRAM);
    let (answers, peak) = stream(&mut c, &lines, 128);
    assert_eq!(answers.len(), lines.len());
    assert!(answers.iter().all(|a| a == "ok"), "{answers:?}");
    assert!(peak <= 128);
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [-10.0, -5.0, 5.0]), "{end:?}");
    // Idle with a steady position: the job is over.
    std::thread::sleep(Duration::from_millis(50));
    let again = c.status();
    assert_eq!(again.state, MachineState::Idle);
    assert_eq!(mpos(&again), mpos(&end));
    // M30 said so; nothing but the banner and the messages besides the answers.
    assert!(c.log.iter().any(|l| l == "[MSG:Pgm End]"), "{:?}", c.log);
    assert_eq!(c.log.iter().filter(|l| l.contains("Grbl")).count(), 1);
}

#[test]
fn realtime_bytes_inside_a_line_are_acted_on_and_not_counted() {
    let d = start();
    let mut c = Client::connect(d.addr);
    // A status request in the middle of a line: a report, and the line is intact.
    c.send(b"G1 X?2 F600\n");
    assert_eq!(c.line(), "ok");
    let r = c.status();
    assert!(matches!(r.state, MachineState::Run | MachineState::Idle));
    // A feed hold inside the next line stops the motion of the first.
    c.send(b"G1 X3!0 F600\n");
    assert_eq!(c.line(), "ok");
    let held = c.wait_state(MachineState::Hold { complete: true });
    let x = mpos(&held)[0];
    assert!(x < 30.0 - 1e-3, "held at {x}");
    c.send(b"~");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [30.0, 0.0, 0.0]), "{end:?}");
}

#[test]
fn hold_and_resume_mid_program_stop_on_the_path_and_continue_to_the_end() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("G1 X40 F1200").1, "ok");
    assert_eq!(wait_past_x(&mut c, 1.0).state, MachineState::Run);
    c.send(b"!");
    let held = c.wait_state(MachineState::Hold { complete: true });
    std::thread::sleep(Duration::from_millis(100));
    let still = c.status();
    assert_eq!(mpos(&still), mpos(&held), "the position moved in hold");
    assert!(mpos(&held)[0] > 0.0 && mpos(&held)[0] < 40.0);
    assert_eq!(mpos(&held)[1], 0.0);
    c.send(b"~");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [40.0, 0.0, 0.0]), "{end:?}");
}

#[test]
fn soft_reset_while_idle_sends_the_banner_and_raises_no_alarm() {
    let d = start();
    let mut c = Client::connect(d.addr);
    c.send(b"!");
    assert_eq!(
        c.status().state,
        MachineState::Idle,
        "! while idle is harmless"
    );
    c.send(&[0x18]);
    assert_eq!(c.line(), "");
    assert_eq!(c.line(), BANNER);
    assert_eq!(c.status().state, MachineState::Idle);
    assert_eq!(c.command("G0 X1").1, "ok");
    assert!(!c.log.iter().any(|l| l.starts_with("ALARM")), "{:?}", c.log);
}

#[test]
fn soft_reset_in_motion_stops_in_alarm_3_until_unlocked() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("G1 X50 F1200").1, "ok");
    wait_past_x(&mut c, 1.0);
    c.send(&[0x18]);
    assert_eq!(c.line(), "ALARM:3");
    assert_eq!(c.line(), "");
    assert_eq!(c.line(), BANNER);
    assert_eq!(c.line(), "[MSG:'$H'|'$X' to unlock]");
    let r = c.wait_state(MachineState::Alarm);
    assert_eq!(c.command("G0 X1").1, "error:9");
    // The machine stopped short of the target and stays there.
    std::thread::sleep(Duration::from_millis(100));
    let x = mpos(&c.status())[0];
    assert!(x < 50.0 && x >= mpos(&r)[0], "{x}");
    let (msgs, ok) = c.command("$X");
    assert_eq!(
        (msgs, ok.as_str()),
        (vec!["[MSG:Caution: Unlocked]".to_string()], "ok")
    );
    assert_eq!(c.status().state, MachineState::Idle);
    assert_eq!(c.command("G0 X0").1, "ok");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [0.0; 3]));
}

#[test]
fn a_second_client_gets_status_and_realtime_commands_but_does_not_stream() {
    let d = start();
    let mut a = Client::connect(d.addr);
    assert_eq!(a.command("G1 X40 F1200").1, "ok");
    wait_past_x(&mut a, 1.0);
    let mut b = Client::connect(d.addr);
    assert_eq!(b.status().state, MachineState::Run);
    let (msgs, answer) = b.command("G0 Y5");
    assert_eq!(answer, "error:8");
    assert_eq!(msgs, vec!["[MSG:another client is streaming]".to_string()]);
    assert_eq!(b.command("$G").1, "ok", "queries work for everyone");
    b.send(b"!");
    a.wait_state(MachineState::Hold { complete: true });
    b.send(b"~");
    let end = a.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [40.0, 0.0, 0.0]));
    // Once the machine is idle, the other client may stream.
    assert_eq!(b.command("G0 Y5").1, "ok");
    let end = b.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [40.0, 5.0, 0.0]));
}

#[test]
fn a_streaming_client_that_vanishes_leaves_the_machine_held_for_the_next_to_resume() {
    let d = Background::start(options(0.3, |_| {})).unwrap();
    let mut a = Client::connect(d.addr);
    assert_eq!(a.command("G1 X60 F1200").1, "ok");
    wait_past_x(&mut a, 1.0);
    // `a` goes silent without closing: no FIN, no RST.
    let mut b = Client::connect(d.addr);
    let held = b.wait_state(MachineState::Hold { complete: true });
    let x = mpos(&held)[0];
    assert!(x > 0.0 && x < 60.0, "{x}");
    assert!(
        a.closed(Duration::from_secs(2)),
        "the vanished client is dropped"
    );
    b.send(b"~");
    let end = b.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [60.0, 0.0, 0.0]), "{end:?}");
}

#[test]
fn invalid_utf8_nul_and_over_long_lines_get_an_error_and_the_connection_keeps_working() {
    let d = start();
    let mut c = Client::connect(d.addr);
    c.send(b"G0 X\xff1\n");
    assert_eq!(c.line(), "error:1");
    c.send(b"G0 \0X1\n");
    assert_eq!(c.line(), "error:1");
    let long = format!("G0 X1 ({})\n", "a".repeat(1100));
    c.send(long.as_bytes());
    assert_eq!(c.line(), "error:11");
    assert_eq!(c.command("G0 X2").1, "ok");
    // 300 characters are fine: CAM NURBS blocks are long.
    let wide = format!("G0 X3 ({})", "b".repeat(300));
    assert_eq!(c.command(&wide).1, "ok");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [3.0, 0.0, 0.0]));
}

#[test]
fn check_mode_answers_an_error_line_and_moves_nothing() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("$C"), (vec!["[MSG:Enabled]".into()], "ok".into()));
    assert_eq!(c.status().state, MachineState::Check);
    let lines = program("G0 X10\nG1 X20\nG1 X30 F100\nG4 P5\nG0 Y5");
    let (answers, _) = stream(&mut c, &lines, 128);
    assert_eq!(answers, ["ok", "error:22", "ok", "ok", "ok"]);
    let r = c.status();
    assert_eq!(r.state, MachineState::Check);
    assert_eq!(mpos(&r), [0.0; 3], "check mode moves nothing");
    assert_eq!(
        c.command("$C"),
        (vec!["[MSG:Disabled]".into()], "ok".into())
    );
    assert_eq!(c.line(), "");
    assert_eq!(c.line(), BANNER);
    assert_eq!(c.status().state, MachineState::Idle);
}

#[test]
fn g4_is_answered_once_the_motion_is_done_and_the_dwell_has_elapsed() {
    let d = start();
    let mut c = Client::connect(d.addr);
    c.send(b"G1 X20 F2400\nG4 P1\n");
    assert_eq!(c.line(), "ok");
    let t0 = Instant::now();
    assert_eq!(c.line(), "ok");
    let r = c.status();
    assert_eq!(r.state, MachineState::Idle);
    assert!(near(mpos(&r), [20.0, 0.0, 0.0]), "{r:?}");
    // 1 s at five times real time.
    assert!(
        t0.elapsed() >= Duration::from_millis(190),
        "{:?}",
        t0.elapsed()
    );
}

#[test]
fn the_queue_full_holds_the_lines_back_but_never_a_realtime_byte() {
    let d = Background::start(options(30.0, |c| c.lookahead_moves = 16)).unwrap();
    let mut c = Client::connect(d.addr);
    // 400 lines at once, no character counting: the queue takes 16.
    let mut text = String::new();
    for i in 0..400 {
        text.push_str(&format!("G1 X{} F6000\n", (i % 20) as f64 * 0.5));
    }
    c.send(text.as_bytes());
    std::thread::sleep(Duration::from_millis(30));
    let r = c.status();
    let (blocks, bytes) = r.buffer.unwrap();
    assert_eq!(blocks, 0, "the planner queue is full");
    assert!(bytes < kerfd::RX_BUFFER_BYTES);
    assert_eq!(r.state, MachineState::Run);
    c.send(b"!");
    c.wait_state(MachineState::Hold { complete: true });
    c.send(b"~");
    let mut answers = 0;
    while answers < 400 {
        let l = c.line();
        assert_eq!(l, "ok");
        answers += 1;
    }
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [9.5, 0.0, 0.0]));
}

#[test]
fn status_reports_follow_grbls_format_and_field_schedule() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(
        c.status_text(),
        "<Idle|MPos:0.000,0.000,0.000|Bf:2000,1024|FS:0,0|WCO:0.000,0.000,0.000>"
    );
    assert_eq!(
        c.status_text(),
        "<Idle|MPos:0.000,0.000,0.000|Bf:2000,1024|FS:0,0|Ov:100,100,100>"
    );
    c.send(&[0x91]);
    let r = c.status_text();
    assert!(r.ends_with("|Ov:110,100,100>"), "{r}");
    assert_eq!(c.command("$10=0").1, "ok");
    assert!(
        c.status_text()
            .starts_with("<Idle|WPos:0.000,0.000,0.000|FS:0,0")
    );
}

#[test]
fn dollar_commands_answer_as_grbl_and_say_what_a_write_changes() {
    let d = start();
    let mut c = Client::connect(d.addr);
    let (settings, ok) = c.command("$$");
    assert_eq!(ok, "ok");
    assert!(
        settings.contains(&"$110=12000.000".to_string()),
        "{settings:?}"
    );
    assert!(settings.contains(&"$130=400.000".to_string()));
    let (gc, _) = c.command("$G");
    assert_eq!(gc, ["[GC:G80 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]"]);
    assert_eq!(c.command("G91 G1 F600").1, "ok");
    let (gc, _) = c.command("$G");
    assert_eq!(gc, ["[GC:G1 G54 G17 G21 G91 G94 M5 M9 T0 F600 S0]"]);
    let (info, _) = c.command("$I");
    assert!(info[0].starts_with("[VER:1.1h.kerf-"), "{info:?}");
    assert_eq!(info[1], "[OPT:VNM,2000,1024]");
    let (params, _) = c.command("$#");
    assert_eq!(params[0], "[G54:0.000,0.000,0.000]");
    let (msg, ok) = c.command("$110=6000");
    assert_eq!(ok, "ok");
    assert!(msg[0].starts_with("[MSG:$110 set to 6000"), "{msg:?}");
    assert!(c.command("$$").0.contains(&"$110=6000.000".to_string()));
    assert_eq!(c.command("$110=-1").1, "error:4");
    assert_eq!(c.command("$N0=G20").1, "ok");
    assert_eq!(c.command("$N").0, ["$N0=G20", "$N1="]);
    assert_eq!(c.command("$X").1, "ok");
    assert_eq!(c.command("$SLEEP").1, "error:3");
    assert!(!c.log.iter().any(|l| l.contains("Grbl") && l != BANNER));
}

#[test]
fn homing_on_the_simulated_machine_goes_to_the_home_position() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("G0 X5 Y-5 Z2").1, "ok");
    c.wait_state(MachineState::Idle);
    let t0 = Instant::now();
    assert_eq!(c.command("$H").1, "ok");
    assert!(t0.elapsed() > Duration::from_millis(5));
    let r = c.status();
    assert_eq!(r.state, MachineState::Idle);
    assert!(near(mpos(&r), [0.0; 3]), "{r:?}");
    // The parser knows where the machine is.
    assert_eq!(c.command("G91 G0 X1").1, "ok");
    let r = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&r), [1.0, 0.0, 0.0]), "{r:?}");
}

#[test]
fn a_jog_runs_in_jog_state_and_jog_cancel_stops_it_without_alarm() {
    let d = start();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("$J=G91 X50 F1200").1, "ok");
    assert_eq!(wait_past_x(&mut c, 1.0).state, MachineState::Jog);
    assert_eq!(
        c.command("G0 Y1").1,
        "error:9",
        "G-code is locked out while jogging"
    );
    c.send(&[0x85]);
    let r = c.wait_state(MachineState::Idle);
    let x = mpos(&r)[0];
    assert!(x > 0.0 && x < 50.0, "{x}");
    assert_eq!(c.command("$J=X500 F1200").1, "error:15");
    assert_eq!(c.command("$J=G91 X1").1, "error:22");
    assert_eq!(c.command("$J=G91 X1 M3 F100").1, "error:16");
    assert!(!c.log.iter().any(|l| l.starts_with("ALARM")));
}

#[test]
fn a_target_outside_the_travel_raises_the_soft_limit_alarm() {
    let d = start();
    let mut c = Client::connect(d.addr);
    c.send(b"G0 X500\n");
    assert_eq!(c.line(), "ALARM:2");
    assert_eq!(c.line(), "[MSG:Reset to continue]");
    assert_eq!(c.status().state, MachineState::Alarm);
    assert_eq!(mpos(&c.status()), [0.0; 3]);
    c.send(&[0x18]);
    assert_eq!(c.line(), "");
    assert_eq!(c.line(), BANNER);
    assert_eq!(c.line(), "[MSG:'$H'|'$X' to unlock]");
    assert_eq!(c.command("$X").1, "ok");
    assert_eq!(c.status().state, MachineState::Idle);
}

#[test]
fn connections_beyond_the_limit_are_told_and_closed() {
    let d = Background::start(options(30.0, |c| c.daemon.max_connections = 2)).unwrap();
    let _a = Client::connect(d.addr);
    let _b = Client::connect(d.addr);
    let mut s = std::net::TcpStream::connect(d.addr).unwrap();
    let mut text = String::new();
    // Beyond the limit: the banner, the message, realtime commands for a
    // while (see tests/robustness.rs), then closed.
    std::io::Read::read_to_string(&mut s, &mut text).unwrap();
    assert!(text.starts_with(&format!("\r\n{BANNER}\r\n")), "{text:?}");
    assert!(
        text.contains("[MSG:kerfd serves at most 2 connections: "),
        "{text:?}"
    );
}

#[test]
fn a_nurbs_streamed_line_by_line_is_answered_per_block_and_run_once_complete() {
    let d = start();
    let mut c = Client::connect(d.addr);
    let curve = include_str!("../../../programs/fanuc_g062_circle_r10.nc");
    let (answers, _) = stream(&mut c, &program(curve), 128);
    assert!(answers.iter().all(|a| a == "ok"), "{answers:?}");
    let end = c.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [10.0, 0.0, 5.0]), "{end:?}");
}

#[test]
fn the_machine_state_outlives_the_connection() {
    let d = start();
    {
        let mut c = Client::connect(d.addr);
        assert_eq!(c.command("G0 X7 Y3").1, "ok");
        assert_eq!(c.command("G91").1, "ok");
        c.wait_state(MachineState::Idle);
    }
    let mut c = Client::connect(d.addr);
    assert!(near(mpos(&c.status()), [7.0, 3.0, 0.0]));
    assert_eq!(
        c.command("$G").0[0],
        "[GC:G0 G54 G17 G21 G91 G94 M5 M9 T0 F0 S0]"
    );
}

/// `daemon.pty_link`: a sender that only opens serial ports gets the same
/// protocol on the linked pseudo-terminal, in raw mode (no echo, no CR/LF
/// translation), as one more connection.
#[test]
fn the_pty_link_serves_the_protocol_in_raw_mode() {
    use std::io::{Read, Write};
    let link = std::env::temp_dir().join(format!("kerfd-pty-{}", std::process::id()));
    let _ = std::fs::remove_file(&link);
    let path = link.display().to_string();
    let d =
        Background::start(options(30.0, |c| c.daemon.pty_link = Some(path))).expect("kerfd starts");
    // The server links it once it runs.
    let deadline = Instant::now() + Duration::from_secs(10);
    while std::fs::symlink_metadata(&link).is_err() {
        assert!(Instant::now() < deadline, "no link at {}", link.display());
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(
        std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink()
    );
    let mut port = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(&link)
        .expect("the pty opens");
    port.write_all(b"G0 X1\n?").unwrap();
    // Raw mode: no echo of what was written, `ok` and the report as sent.
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut got = Vec::new();
    let mut buf = [0u8; 256];
    let head = |got: &[u8]| String::from_utf8_lossy(&got[..got.len().min(300)]).into_owned();
    while !(got.windows(4).any(|w| w == b"ok\r\n") && got.contains(&b'>')) {
        assert!(
            Instant::now() < deadline && got.len() < 65_536,
            "{:?}",
            head(&got)
        );
        let n = port.read(&mut buf).unwrap();
        got.extend_from_slice(&buf[..n]);
    }
    let text = String::from_utf8_lossy(&got);
    assert!(!text.contains("G0 X1"), "echoed: {:?}", head(&got));
    assert!(text.contains('<'), "{text:?}");
    drop(d);
    let _ = std::fs::remove_file(&link);
}
