//! `kerf run --backend grbl` against the fake grbl board on a pty: every
//! shipped program from a board that does not stand at the origin, ending
//! on its end point to one step with the executed path within the
//! tolerance; the issue-14 square; Ctrl-C while the board moves.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use fake_grbl::executed::{Comparison, compare, part_programs};
use fake_grbl::{FakeGrbl, FakeOptions, PtyBoard};
use kerf_grbl::{MachineState, Realtime};

fn programs() -> Vec<PathBuf> {
    part_programs(&Path::new(env!("CARGO_MANIFEST_DIR")).join("../../programs"))
}

/// A board away from the origin, with G54 set, a fine step (1 um) and
/// fast axes, so that what is measured is kerf's conversion.
fn options() -> FakeOptions {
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
        ],
        ..FakeOptions::default()
    }
}

const STEP_MM: f64 = 0.001;

/// `kerf run PROGRAM --backend grbl --port PATH` (a fast, quiet board link).
fn run_kerf(program: &Path, port: &str) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_kerf"))
        .args([
            "run",
            program.to_str().unwrap(),
            "--backend",
            "grbl",
            "--port",
            port,
        ])
        .output()
        .expect("kerf runs")
}

/// The board's executed path against the program's: kerf's coordinates
/// are the board's work coordinates, starting where it stands.
fn check_run(program: &Path, board: FakeGrbl, tolerance_mm: f64) -> Comparison {
    let o = options();
    let name = program.display();
    assert_eq!(board.state(), MachineState::Idle, "{name}");
    let text = std::fs::read_to_string(program).unwrap();
    let c = compare(
        &text,
        &name.to_string(),
        &board.log().path,
        o.start_mm,
        o.work_offset_mm,
    )
    .unwrap();
    c.check(tolerance_mm, STEP_MM)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    c
}

#[test]
fn every_shipped_program_runs_on_a_grbl_board_away_from_the_origin() {
    let files = programs();
    assert!(files.len() >= 9, "{files:?}");
    for file in &files {
        let board = PtyBoard::start(options(), 50.0).unwrap();
        let out = run_kerf(file, &board.path);
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert!(out.status.success(), "{}: {stderr}", file.display());
        assert!(stderr.contains("X5.000 Y-4.000 Z2.000 (work)"), "{stderr}");
        let fake = board.finish().unwrap();
        assert_eq!(fake.log().overflowed_bytes, 0);
        let c = check_run(file, fake, 0.005);
        eprintln!(
            "{}: executed path within {:.2} um / {:.2} um",
            file.display(),
            c.executed_off_mm * 1e3,
            c.program_off_mm * 1e3
        );
    }
}

#[test]
fn the_square_is_cut_where_the_program_says() {
    // Issue 14: from a board at X5 Y5 Z2, `G0 X0 Y0 Z0` then a square at Z0
    // was cut at Z2 from X5 Y5 (the words equal to an assumed 0 dropped).
    let dir = std::env::temp_dir().join(format!("kerf-grbl-backend-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("square.nc");
    std::fs::write(
        &file,
        "G21 G90\nG0 X0 Y0 Z0\nG1 X10 F3000\nY10\nX0\nY0\nM2\n",
    )
    .unwrap();
    let board = PtyBoard::start(
        FakeOptions {
            start_mm: [5.0, 5.0, 2.0],
            ..FakeOptions::default()
        },
        20.0,
    )
    .unwrap();
    let out = run_kerf(&file, &board.path);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fake = board.finish().unwrap();
    assert_eq!(
        fake.log().path,
        [
            [5.0, 5.0, 2.0],
            [0.0, 0.0, 0.0],
            [10.0, 0.0, 0.0],
            [10.0, 10.0, 0.0],
            [0.0, 10.0, 0.0],
            [0.0, 0.0, 0.0]
        ]
    );
    let received = String::from_utf8_lossy(&fake.log().received).into_owned();
    let g1 = received.lines().filter(|l| l.starts_with("G1 ")).count();
    assert_eq!(g1, 1, "G1 once: {received}");
    assert!(received.contains("\nY10\nX0\nY0\n"), "{received}");
}

#[test]
fn ctrl_c_holds_the_board_then_resets_it_and_says_where_it_stopped() {
    let dir = std::env::temp_dir().join(format!("kerf-grbl-ctrl-c-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("long.nc");
    std::fs::write(&file, "G21 G90\nG1 X150 F3000\nG1 Y150\nG1 X0\nG1 Y0\nM2\n").unwrap();
    let board = PtyBoard::start(FakeOptions::default(), 1.0).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_kerf"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--backend",
            "grbl",
            "--port",
            &board.path,
        ])
        .stderr(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // Once kerf says where the board is, it streams: let it move a while.
    let mut stderr = BufReader::new(child.stderr.take().unwrap());
    let mut first = String::new();
    stderr.read_line(&mut first).unwrap();
    assert!(first.contains("the program starts there"), "{first}");
    std::thread::sleep(Duration::from_millis(1500));
    // SAFETY: signalling the child this test started, by its id.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGINT) };
    let deadline = Instant::now() + Duration::from_secs(30);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(Instant::now() < deadline, "kerf did not stop");
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut rest = String::new();
    std::io::Read::read_to_string(&mut stderr, &mut rest).unwrap();
    assert_eq!(status.code(), Some(130), "{rest}");
    assert!(rest.contains("interrupted"), "{rest}");
    assert!(rest.contains("came to rest at X"), "{rest}");
    let fake = board.finish().unwrap();
    let rt = &fake.log().realtime;
    let hold = rt.iter().position(|r| *r == Realtime::FeedHold);
    let reset = rt.iter().position(|r| *r == Realtime::SoftReset);
    assert!(hold.is_some() && hold < reset, "hold, then reset: {rt:?}");
    assert_eq!(fake.state(), MachineState::Idle, "no ALARM:3");
    let p = fake.position();
    assert!(
        p[0] > 1.0 && p[0] < 150.0 && p[1] == 0.0,
        "stopped on the first line: {p:?}"
    );
}

/// Issue 15: the way out of Alarm with kerf's own commands. A board in
/// Alarm refuses a program with the command that clears it; `kerf unlock
/// --port` clears it and prints the state after; the program then runs.
#[test]
fn a_board_in_alarm_is_unlocked_with_kerf_unlock() {
    let dir = std::env::temp_dir().join(format!("kerf-grbl-unlock-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let outside = dir.join("outside.nc");
    std::fs::write(&outside, "G21 G90\nG0 X50\nM2\n").unwrap();
    let inside = dir.join("inside.nc");
    std::fs::write(&inside, "G21 G90\nG0 X1\n$X\nG1 X2 F3000\nM2\n").unwrap();
    let board = PtyBoard::start(
        FakeOptions {
            soft_limits_mm: Some([[-10.0, 10.0]; 3]),
            ..FakeOptions::default()
        },
        20.0,
    )
    .unwrap();
    let out = run_kerf(&outside, &board.path);
    assert!(!out.status.success(), "a soft limit stops the job");
    let out = run_kerf(&inside, &board.path);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("in state Alarm")
            && stderr.contains(&format!("kerf unlock --port {}", board.path)),
        "{stderr}"
    );
    let unlock = Command::new(env!("CARGO_BIN_EXE_kerf"))
        .args(["unlock", "--port", &board.path])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&unlock.stdout).into_owned();
    assert!(
        unlock.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&unlock.stderr)
    );
    assert!(stdout.starts_with("<Idle|"), "the state after: {stdout}");
    // A program with `$X` in it runs (the line does nothing to its motion).
    let out = run_kerf(&inside, &board.path);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let fake = board.finish().unwrap();
    assert_eq!(fake.state(), MachineState::Idle);
    assert_eq!(fake.log().path.last(), Some(&[2.0, 0.0, 0.0]));
}

/// Issue 15: "cannot open the machine" is exit status 2 on every backend
/// and in `kerf send` / `kerf unlock`.
#[test]
fn a_missing_port_exits_2_on_every_backend() {
    let program =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../programs/fanuc_g062_quarter_r10.nc");
    let program = program.to_str().unwrap();
    let port = "/dev/kerf-no-such-port";
    for args in [
        vec!["run", program, "--backend", "grbl", "--port", port],
        vec!["run", program, "--backend", "board", "--port", port],
        vec!["send", program, "--port", port],
        vec!["unlock", "--port", port],
    ] {
        let out = Command::new(env!("CARGO_BIN_EXE_kerf"))
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
        assert_eq!(out.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(port), "{args:?}: {stderr}");
    }
}

/// A board whose probe touches the material at machine Z `plane_z`, with
/// G54 at Z-1 on the board (kerf's coordinates are its work coordinates).
fn probing_board(plane_z: f64) -> PtyBoard {
    PtyBoard::start(
        FakeOptions {
            work_offset_mm: [0.0, 0.0, -1.0],
            probe: Some(kerf_config::ProbeSurface {
                plane_z_mm: Some(plane_z),
                box_mm: None,
            }),
            ..FakeOptions::default()
        },
        5.0,
    )
    .unwrap()
}

fn program_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("kerf-grbl-probe-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join(name);
    std::fs::write(&file, text).unwrap();
    file
}

#[test]
fn a_probe_sets_5063_from_the_boards_report_before_the_next_line() {
    // Machine Z -3 is work Z -2: the line after the probe goes 1 mm above
    // the contact, and X by the success flag.
    let file = program_file(
        "probe.nc",
        "G21 G90\nG38.2 Z-10 F300\nG0 Z[#5063 + 1]\nG0 X[#5070 * 4]\nM2\n",
    );
    let board = probing_board(-3.0);
    let out = run_kerf(&file, &board.path);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    assert!(stderr.contains("the probe tripped"), "{stderr}");
    let fake = board.finish().unwrap();
    let p = fake.position();
    assert!(
        (p[0] - 4.0).abs() < 1e-3 && (p[2] + 2.0).abs() < 1e-3,
        "{p:?}: {:?}",
        fake.log().lines
    );
}

#[test]
fn a_probe_without_contact_stops_the_run_and_sends_nothing_after_it() {
    let file = program_file("miss.nc", "G21 G90\nG38.2 Z-2 F600\nG0 Z5\nG0 X10\nM2\n");
    let board = probing_board(-30.0);
    let out = run_kerf(&file, &board.path);
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("ALARM:5"), "{stderr}");
    let fake = board.finish().unwrap();
    let received = String::from_utf8_lossy(&fake.log().received).into_owned();
    assert!(
        !received.contains("X10") && !received.contains("Z5"),
        "{received}"
    );
    assert_eq!(fake.state(), MachineState::Alarm);
}
