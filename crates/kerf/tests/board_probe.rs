//! Probing (G38.2-G38.5) and M66 through `kerf run --backend board`, against
//! the reference kerf-link board on a pty, in process: its probe touches the
//! config's `[probe]` surface, its inputs are set by the test. What the board
//! executed (its recorder) is checked, not only what kerf says.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

use kerf_link::board::{Board, BoardSpec};
use kerf_link::serve::{MemoryRecorder, Pty, ServeOptions, serve};

const MACHINE: &str = include_str!("../../../config/kerf.toml");

struct PtyBoard {
    path: String,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<MemoryRecorder>>,
}

impl PtyBoard {
    /// A board for `config` at ten times real time, with `setup` applied.
    fn start(
        config: &kerf_config::Config,
        setup: impl FnOnce(&mut Board) + Send + 'static,
    ) -> Self {
        let mut pty = Pty::open().unwrap();
        let path = pty.path.clone();
        let stop = Arc::new(AtomicBool::new(false));
        let s = Arc::clone(&stop);
        let spec = BoardSpec::from_config(config);
        let thread = std::thread::spawn(move || {
            let mut board = Board::new(spec);
            setup(&mut board);
            let mut rec = MemoryRecorder::default();
            let opts = ServeOptions {
                speed: 10.0,
                ..ServeOptions::default()
            };
            serve(&mut pty.master, &mut board, &opts, &mut rec, &s).unwrap();
            rec
        });
        Self {
            path,
            stop,
            thread: Some(thread),
        }
    }

    /// Stops the board: the Z of every sample it executed, in order.
    fn finish(mut self) -> Vec<[f64; 3]> {
        self.stop.store(true, Ordering::Release);
        let rec = self.thread.take().unwrap().join().unwrap();
        rec.executed
            .iter()
            .map(|e| [e.pos_mm[0], e.pos_mm[1], e.pos_mm[2]])
            .collect()
    }
}

impl Drop for PtyBoard {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kerf-board-probe-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The shipped machine with a probe surface, written next to the program.
fn machine(dir: &Path, probe: &str) -> (PathBuf, kerf_config::Config) {
    let text = format!("{MACHINE}\n[probe]\n{probe}\n");
    let path = dir.join("kerf.toml");
    std::fs::write(&path, &text).unwrap();
    (path, kerf_config::Config::parse(&text).unwrap())
}

fn run(dir: &Path, config: &Path, program: &str, port: &str) -> (Output, String, String) {
    let file = dir.join("probe.nc");
    std::fs::write(&file, program).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_kerf"))
        .arg("run")
        .arg(&file)
        .arg("--config")
        .arg(config)
        .args(["--backend", "board", "--port", port])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    (out, stdout, stderr)
}

/// The value a `(DEBUG, name #n)` line printed.
fn debug(stderr: &str, name: &str) -> f64 {
    let key = format!("DEBUG: {name} ");
    let line = stderr
        .lines()
        .rfind(|l| l.contains(&key))
        .unwrap_or_else(|| panic!("no {name} in {stderr}"));
    line.rsplit(' ').next().unwrap().parse().unwrap()
}

#[test]
fn g38_2_stops_on_the_plane_and_the_program_goes_on_from_there() {
    let dir = scratch("plane");
    let (config, cfg) = machine(&dir, "plane_z_mm = -3.0");
    let board = PtyBoard::start(&cfg, |_| {});
    let program = "G21 G90 G17\nG1 X10 Y10 Z5 F3000\nG38.2 Z-10 F120\n\
                   (DEBUG, z #5063)\n(DEBUG, ok #5070)\nG91 G1 Z2 F3000\nG90 G1 X20 F3000\nM2\n";
    let (out, stdout, stderr) = run(&dir, &config, program, &board.path);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let z = debug(&stderr, "z");
    assert_eq!(debug(&stderr, "ok"), 1.0);
    // Latched at the first sample in contact: within a sample's travel at
    // 2 mm/s (and the 2^-16 mm quantum) below the plane.
    assert!((-3.0021..=-3.0).contains(&z), "#5063 = {z}\n{stderr}");
    assert!(stderr.contains("G38.2: the probe tripped"), "{stderr}");
    assert!(stdout.contains("jobs (cut at the probes"), "{stdout}");
    let path = board.finish();
    // The board never went further down than its stop after the trip (its
    // own ramp: v^2 / 2a is 1 um here), and the moves after the probe
    // start where it stopped: 2 mm up from there, then X20.
    let lowest = path.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    assert!(
        lowest > z - 0.004 && lowest <= z,
        "lowest {lowest}, trip {z}"
    );
    let last = path.last().unwrap();
    assert_eq!(last[0], 20.0);
    assert!((last[2] - (lowest + 2.0)).abs() < 1e-4, "{last:?} {lowest}");
}

#[test]
fn g38_2_without_contact_stops_the_run_with_an_error() {
    let dir = scratch("miss");
    let (config, cfg) = machine(&dir, "plane_z_mm = -30.0");
    let board = PtyBoard::start(&cfg, |_| {});
    let program = "G21 G90\nG1 X10 Y10 Z5 F3000\nG38.2 Z-2 F300\nG1 X40 F3000\nM2\n";
    let (out, stdout, stderr) = run(&dir, &config, program, &board.path);
    assert_eq!(out.status.code(), Some(1), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("probe.nc:3: G38.2 failed: the move ended without the probe touching"),
        "{stderr}"
    );
    let path = board.finish();
    // The probe ran to its end; nothing after it ran.
    let last = path.last().unwrap();
    assert_eq!((last[0], last[2]), (10.0, -2.0), "{last:?}");
    assert!(path.iter().all(|p| p[0] <= 10.0));
}

#[test]
fn g38_3_without_contact_records_it_and_goes_on() {
    let dir = scratch("g38_3");
    let (config, cfg) = machine(&dir, "plane_z_mm = -30.0");
    let board = PtyBoard::start(&cfg, |_| {});
    let program = "G21 G90\nG1 X10 Y10 Z5 F3000\nG38.3 Z-2 F300\n(DEBUG, ok #5070)\n\
                   G1 X40 F3000\nM2\n";
    let (out, stdout, stderr) = run(&dir, &config, program, &board.path);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert_eq!(debug(&stderr, "ok"), 0.0);
    let last = *board.finish().last().unwrap();
    assert_eq!((last[0], last[2]), (40.0, -2.0), "{last:?}");
}

#[test]
fn g38_4_leaves_a_box_and_g38_5_reports_its_trip_in_work_coordinates() {
    let dir = scratch("box");
    let (config, cfg) = machine(&dir, "box_mm = [[0.0, 0.0, -20.0], [50.0, 50.0, 0.0]]");
    let board = PtyBoard::start(&cfg, |_| {});
    // Inside the box at Z-1, G38.4 up: trips on leaving at Z0. Then in work
    // coordinates (G54 Z offset 5) G38.5 again from inside.
    let program = "G21 G90\nG1 X10 Y10 Z-1 F3000\nG38.4 Z3 F60\n(DEBUG, z4 #5063)\n\
                   G10 L2 P1 Z5\nG1 Z-6 F3000\nG38.5 Z-2 F60\n(DEBUG, z5 #5063)\n(DEBUG, ok #5070)\nM2\n";
    let (out, stdout, stderr) = run(&dir, &config, program, &board.path);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    let z4 = debug(&stderr, "z4");
    assert!((0.0..=0.0011).contains(&z4), "{z4}");
    let z5 = debug(&stderr, "z5");
    assert!((-5.0..=-4.9989).contains(&z5), "{z5}");
    assert_eq!(debug(&stderr, "ok"), 1.0);
    drop(board.finish());
}

#[test]
fn m66_reads_the_board_inputs_and_times_out() {
    let dir = scratch("m66");
    let (config, cfg) = machine(&dir, "plane_z_mm = -30.0");
    let board = PtyBoard::start(&cfg, |b| {
        b.set_digital_input(2, true);
        b.set_analog_input(1, 3.25);
    });
    let program = "G21 G90\nM66 P2 L3 Q5\n(DEBUG, high #5399)\nM66 P2 L0\n(DEBUG, now #5399)\n\
                   M66 P0 L3 Q0.2\n(DEBUG, timeout #5399)\nM66 P0 L4 Q5\n(DEBUG, low #5399)\n\
                   M66 E1 L0\n(DEBUG, analog #5399)\nG1 X5 F3000\nM2\n";
    let t = std::time::Instant::now();
    let (out, stdout, stderr) = run(&dir, &config, program, &board.path);
    assert!(out.status.success(), "{stdout}\n{stderr}");
    assert_eq!(debug(&stderr, "high"), 1.0);
    assert_eq!(debug(&stderr, "now"), 1.0);
    assert_eq!(debug(&stderr, "timeout"), -1.0);
    assert_eq!(debug(&stderr, "low"), 0.0);
    assert_eq!(debug(&stderr, "analog"), 3.25);
    assert!(stderr.contains("probe.nc:6: M66: timed out"), "{stderr}");
    assert!(t.elapsed().as_secs_f64() >= 0.2);
    assert_eq!(board.finish().last().unwrap()[0], 5.0);
}

#[test]
fn an_m66_input_the_board_lacks_is_an_error_at_its_line() {
    let dir = scratch("m66_missing");
    let (config, cfg) = machine(&dir, "plane_z_mm = -30.0");
    let board = PtyBoard::start(&cfg, |_| {});
    let (out, stdout, stderr) = run(
        &dir,
        &config,
        "G21\nM66 P9 L3 Q1\nG1 X5 F3000\nM2\n",
        &board.path,
    );
    assert_eq!(out.status.code(), Some(3), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("probe.nc:2: M66: the board has 4 digital inputs"),
        "{stderr}"
    );
    assert!(board.finish().iter().all(|p| p[0] != 5.0));
}

#[test]
fn a_version_1_board_refuses_probing_clearly() {
    let dir = scratch("v1");
    let (config, cfg) = machine(&dir, "plane_z_mm = -3.0");
    let mut pty = Pty::open().unwrap();
    let path = pty.path.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let mut spec = BoardSpec::from_config(&cfg);
    spec.version = 1;
    let h = std::thread::spawn(move || {
        let mut board = Board::new(spec);
        let mut rec = MemoryRecorder::default();
        let opts = ServeOptions {
            speed: 10.0,
            ..ServeOptions::default()
        };
        serve(&mut pty.master, &mut board, &opts, &mut rec, &s).unwrap();
    });
    let program = "G21 G90\nG1 X10 Y10 Z5 F3000\nG38.2 Z-10 F120\nG1 X20\nM2\n";
    let t = std::time::Instant::now();
    let (out, stdout, stderr) = run(&dir, &config, program, &path);
    stop.store(true, Ordering::Release);
    h.join().unwrap();
    assert_ne!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(
        stderr.contains("probing (G38.x) needs kerf-link version 2")
            && stderr.contains("speaks version 1"),
        "{stderr}"
    );
    assert!(t.elapsed().as_secs() < 60);
}
