//! The board backend against the reference board on real pseudo-terminals:
//! noisy lines lose nothing, a board that vanishes leaves the job on hold with
//! its last position, and the link reopens.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use kerf_link::board::{Board, BoardSpec};
use kerf_link::inject::Faults;
use kerf_link::serve::{MemoryRecorder, Pty, ServeOptions, ServeReport, serve};
use kerf_link::testing::{circle, thesis_curve};
use kerf_link::{BoardBackend, LinkError, Units, link_options};
use kerf_rt::testing::VecSource;
use kerf_rt::{Backend, Control, Item, LoopConfig, Sample, Setup, run_job};

const PERIOD_S: f64 = 0.001;

// The realtime contract's allocation probe (`realtime_conformance`) counts
// with it; the other tests do not notice it.
#[global_allocator]
static ALLOC: kerf_rt::testing::CountingAllocator = kerf_rt::testing::CountingAllocator;

type BoardThread = JoinHandle<(Result<ServeReport, LinkError>, MemoryRecorder)>;

/// A reference board on a fresh pty, on a thread, at `speed` times real time.
fn board_on_pty(opts: ServeOptions) -> (String, Arc<AtomicBool>, BoardThread) {
    let mut pty = Pty::open().unwrap();
    let path = pty.path.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let s = Arc::clone(&stop);
    let spec = BoardSpec::from_config(&kerf_config::Config::builtin());
    let h = std::thread::spawn(move || {
        let mut board = Board::new(spec);
        let mut rec = MemoryRecorder::default();
        let r = serve(&mut pty.master, &mut board, &opts, &mut rec, &s);
        (r, rec)
    });
    (path, stop, h)
}

fn config_with(positions: kerf_config::Positions) -> kerf_config::Config {
    let mut c = kerf_config::Config::builtin();
    c.board.positions = positions;
    c
}

fn setup(start: &Sample) -> Setup {
    Setup {
        axes: vec!["x".into(), "y".into(), "z".into()],
        period_s: PERIOD_S,
        start_mm: start.pos_mm,
    }
}

fn noisy() -> Faults {
    Faults {
        corrupt: 0.01,
        drop_frame: 0.01,
        ..Faults::default()
    }
}

/// The board executed exactly `samples`, as the link's units carry them.
fn check_executed(rec: &MemoryRecorder, samples: &[Sample], units: Units) {
    assert_eq!(
        rec.executed.len(),
        samples.len(),
        "none lost, none duplicated"
    );
    for (k, (e, s)) in rec.executed.iter().zip(samples).enumerate() {
        assert_eq!(e.index as usize, k, "in order");
        assert_eq!(e.t_s.to_bits(), s.t_s.to_bits(), "t of sample {k}");
        for a in 0..3 {
            let want = units.quantise(s.pos_mm[a]).unwrap();
            assert_eq!(e.pos_mm[a].to_bits(), want.to_bits(), "sample {k} axis {a}");
        }
    }
}

fn stream(backend: &mut BoardBackend, samples: &[Sample]) -> Result<String, kerf_rt::BackendError> {
    backend.start(&setup(&samples[0]))?;
    for s in samples {
        backend.execute(s)?;
    }
    backend.finish()
}

#[test]
fn noisy_pty_both_ways_executes_the_quantised_circle_bit_for_bit() {
    let opts = ServeOptions {
        speed: 10.0,
        rx: noisy(),
        tx: noisy(),
        seed: 21,
        ..ServeOptions::default()
    };
    let (path, stop, board) = board_on_pty(opts);
    let config = config_with(kerf_config::Positions::Quantised);
    let samples = circle(20.0, 200.0, 2000.0, 3.0, PERIOD_S);
    let mut backend = BoardBackend::open(&path, &config).unwrap();
    let summary = stream(&mut backend, &samples).unwrap();
    assert!(
        summary.contains(&format!("{} samples executed", samples.len())),
        "{summary}"
    );
    let stats = backend.stats();
    stop.store(true, Ordering::Release);
    let (report, rec) = board.join().unwrap();
    let report = report.unwrap();
    // Some hundreds of frames each way: bytes were damaged both ways, and
    // frames dropped (each way with 1 % odds per frame).
    assert!(
        report.rx.corrupted > 0 && report.tx.corrupted > 0,
        "both ways: {report:?}"
    );
    assert!(
        report.rx.frames_dropped + report.tx.frames_dropped > 0,
        "{report:?}"
    );
    assert!(stats.retransmits > 0, "{stats:?}");
    check_executed(&rec, &samples, link_options(&config).unwrap().units);
}

#[test]
fn noisy_pty_both_ways_executes_the_exact_thesis_curve_through_the_realtime_loop() {
    let opts = ServeOptions {
        speed: 10.0,
        rx: noisy(),
        tx: noisy(),
        seed: 22,
        ..ServeOptions::default()
    };
    let (path, stop, board) = board_on_pty(opts);
    let config = config_with(kerf_config::Positions::Exact);
    let samples = thesis_curve(100.0, PERIOD_S);
    let mut items = vec![Item::Event(kerf_rt::Event::Spindle { rpm: 12000.0 })];
    items.extend(samples.iter().map(|s| Item::Sample(*s)));
    items.push(Item::Event(kerf_rt::Event::Spindle { rpm: 0.0 }));
    let mut backend = BoardBackend::open(&path, &config).unwrap();
    let control = Control::new();
    let report = run_job(
        &mut VecSource::new(items),
        &mut backend,
        &setup(&samples[0]),
        &LoopConfig::from_config(&config),
        &control,
    )
    .unwrap();
    assert!(report.outcome.is_completed(), "{:?}", report.outcome);
    stop.store(true, Ordering::Release);
    let (_, rec) = board.join().unwrap();
    // Exact units: the board's samples are the host's f64s themselves.
    check_executed(&rec, &samples, Units::Exact);
    let want = vec![
        (0, kerf_link::BoardEvent::Spindle { rpm: 12000.0 }),
        (
            samples.len() as u32,
            kerf_link::BoardEvent::Spindle { rpm: 0.0 },
        ),
    ];
    assert_eq!(rec.events, want);
}

#[test]
fn the_board_backend_passes_the_backend_conformance_checks() {
    let (path, stop, board) = board_on_pty(ServeOptions {
        speed: 20.0,
        ..ServeOptions::default()
    });
    let config = kerf_config::Config::builtin();
    let r = kerf_rt::testing::conformance(|| BoardBackend::open(&path, &config).unwrap());
    stop.store(true, Ordering::Release);
    let _ = board.join();
    r.unwrap();
}

/// The realtime contract: the board backend's `execute` and `event` do not
/// allocate, through a hold, a resume and stalls of the source long enough
/// for the board (at real time) to hold for underrun and resume.
#[test]
fn the_board_backend_allocates_nothing_per_sample() {
    // At real time, so that the source's stalls (0.3 s, longer than the
    // 0.2 s lead) run the board's buffer dry.
    let (path, stop, board) = board_on_pty(ServeOptions {
        speed: 1.0,
        ..ServeOptions::default()
    });
    let config = kerf_config::Config::builtin();
    let r = kerf_rt::testing::realtime_conformance(BoardBackend::open(&path, &config).unwrap());
    stop.store(true, Ordering::Release);
    let (report, rec) = board.join().unwrap();
    eprintln!("{r:?}");
    r.unwrap();
    assert!(rec.executed.len() > 500);
    let report = report.unwrap();
    assert!(
        report.counters.soft_holds > 0,
        "the board held for underrun: {:?}",
        report.counters
    );
}

#[test]
fn samples_off_the_period_grid_are_refused_before_they_are_sent() {
    let (path, stop, board) = board_on_pty(ServeOptions {
        speed: 20.0,
        ..ServeOptions::default()
    });
    let mut backend = BoardBackend::open(&path, &kerf_config::Config::builtin()).unwrap();
    let s0 = Sample::new(0.0, &[0.0, 0.0, 0.0]);
    backend.start(&setup(&s0)).unwrap();
    backend.execute(&s0).unwrap();
    let err = backend
        .execute(&Sample::new(0.003, &[0.0, 0.0, 0.0]))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("sample 1 has t = 0.003 s, expected 0.001 s"),
        "{err}"
    );
    let err = backend
        .execute(&Sample::new(0.001, &[f64::NAN, 0.0, 0.0]))
        .unwrap_err()
        .to_string();
    assert!(err.contains("axis x = NaN mm cannot be sent"), "{err}");
    backend.finish().unwrap();
    stop.store(true, Ordering::Release);
    let _ = board.join();
}

#[test]
fn a_limit_switch_on_the_board_stops_the_job_with_the_axis_and_the_last_sample() {
    let opts = ServeOptions {
        speed: 10.0,
        scheduled: vec![kerf_link::serve::ScheduledFault::parse("limit:y@700").unwrap()],
        ..ServeOptions::default()
    };
    let (path, stop, board) = board_on_pty(opts);
    let samples = circle(20.0, 200.0, 2000.0, 2.0, PERIOD_S);
    let mut backend = BoardBackend::open(&path, &kerf_config::Config::builtin()).unwrap();
    let err = stream(&mut backend, &samples).unwrap_err().to_string();
    assert!(err.contains("board fault: limit switch (axis y"), "{err}");
    let last: u32 = err
        .split("last executed sample ")
        .nth(1)
        .and_then(|r| r.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{err}"));
    assert!(
        (699..720).contains(&last),
        "the fault came at sample 700: {err}"
    );
    stop.store(true, Ordering::Release);
    let _ = board.join();
    // The next job clears the latched fault and runs.
    let (path, stop, board) = board_on_pty(ServeOptions {
        speed: 20.0,
        ..ServeOptions::default()
    });
    let mut backend = BoardBackend::open(&path, &kerf_config::Config::builtin()).unwrap();
    stream(&mut backend, &samples[..200]).unwrap();
    stop.store(true, Ordering::Release);
    let _ = board.join();
}

// ---------------------------------------------------------------------------
// the kerf-board binary

struct BoardProcess {
    child: Child,
}

impl BoardProcess {
    /// `kerf-board --pty LINK ...`, once the link exists.
    fn spawn(link: &Path, csv: &Path, extra: &[&str]) -> Self {
        let _ = std::fs::remove_file(link);
        let child = Command::new(env!("CARGO_BIN_EXE_kerf-board"))
            .arg("--pty")
            .arg(link)
            .arg("--csv")
            .arg(csv)
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let t = Instant::now();
        while std::fs::symlink_metadata(link).is_err() {
            assert!(
                t.elapsed() < Duration::from_secs(10),
                "kerf-board did not create {}",
                link.display()
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        Self { child }
    }
}

impl Drop for BoardProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("kerf-link-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The rows of a kerf-board CSV, as (t, x, y, z) bit patterns.
fn read_csv(path: &Path) -> Vec<[u64; 4]> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("t,x,y,z"));
    lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|f| f.parse().unwrap()).collect();
            [
                v[0].to_bits(),
                v[1].to_bits(),
                v[2].to_bits(),
                v[3].to_bits(),
            ]
        })
        .collect()
}

fn rows(samples: &[Sample], units: Units) -> Vec<[u64; 4]> {
    samples
        .iter()
        .map(|s| {
            let q = |a: usize| units.quantise(s.pos_mm[a]).unwrap().to_bits();
            [s.t_s.to_bits(), q(0), q(1), q(2)]
        })
        .collect()
}

#[test]
fn a_board_that_vanishes_leaves_the_job_on_hold_and_the_link_reopens() {
    let dir = scratch("vanish");
    let link = dir.join("board");
    let config = config_with(kerf_config::Positions::Exact);
    let samples = circle(20.0, 200.0, 2000.0, 4.0, PERIOD_S);
    let board = BoardProcess::spawn(&link, &dir.join("first.csv"), &["--speed", "5"]);
    let link_s = link.to_str().unwrap();
    let mut backend = BoardBackend::open(link_s, &config).unwrap();
    backend.start(&setup(&samples[0])).unwrap();
    let control = backend.control();
    let mut board = Some(board);
    let mut failure = None;
    let t = Instant::now();
    for s in &samples {
        if board.is_some() && control.snapshot().executed >= 400 {
            // Pull the cable: the board process dies mid-program.
            drop(board.take());
        }
        if let Err(e) = backend.execute(s) {
            failure = Some(e.to_string());
            break;
        }
    }
    let err = match failure {
        Some(e) => {
            // The loop still calls finish: it gets the same error.
            assert_eq!(backend.finish().unwrap_err().to_string(), e);
            e
        }
        None => backend.finish().unwrap_err().to_string(),
    };
    assert!(t.elapsed() < Duration::from_secs(10));
    assert!(err.contains(&format!("board on {link_s} lost")), "{err}");
    assert!(
        err.contains("the job is on hold, last executed sample"),
        "{err}"
    );
    let (index, pos) = backend
        .last_executed()
        .expect("the board executed samples before it vanished");
    assert!(index >= 399, "{index}");
    assert!(
        err.contains(&format!("last executed sample {index} (t = ")),
        "{err}"
    );
    let expected = samples[index as usize].pos_mm;
    assert_eq!(
        &pos[..3],
        &expected[..3],
        "the host knows the exact last position"
    );
    assert!(err.contains(&format!("x = {}", expected[0])), "{err}");
    // Nothing to talk to: reopening says so.
    assert!(backend.reopen().is_err());

    // Plug a board in again at the same path: the job goes on from where it stopped.
    let _board = BoardProcess::spawn(&link, &dir.join("second.csv"), &["--speed", "20", "--once"]);
    backend.reopen().unwrap();
    let rest: Vec<Sample> = samples[index as usize..]
        .iter()
        .enumerate()
        .map(|(k, s)| Sample {
            t_s: k as f64 * PERIOD_S,
            pos_mm: s.pos_mm,
        })
        .collect();
    let summary = stream(&mut backend, &rest).unwrap();
    assert!(
        summary.contains(&format!("{} samples executed", rest.len())),
        "{summary}"
    );
    drop(backend);
    let t = Instant::now();
    let mut csv = Vec::new();
    while t.elapsed() < Duration::from_secs(5) {
        csv = read_csv(&dir.join("second.csv"));
        if csv.len() == rest.len() {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(
        csv,
        rows(&rest, Units::Exact),
        "the second board executed the rest bit for bit"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 15: `kerf-board --csv FILE` is complete while the board still runs,
/// not only once it exits: the recorder flushes what each pass of the serve
/// loop executed.
#[test]
fn the_csv_is_complete_while_the_board_runs() {
    let dir = scratch("csv-live");
    let link = dir.join("board");
    let csv_path = dir.join("live.csv");
    let config = config_with(kerf_config::Positions::Exact);
    let samples = circle(10.0, 100.0, 2000.0, 4.0, PERIOD_S);
    let mut board = BoardProcess::spawn(&link, &csv_path, &["--speed", "20"]);
    let mut backend = BoardBackend::open(link.to_str().unwrap(), &config).unwrap();
    stream(&mut backend, &samples).unwrap();
    let want = rows(&samples, Units::Exact);
    let t = Instant::now();
    // Complete lines: the header and one row per sample.
    let complete = || {
        let text = std::fs::read_to_string(&csv_path).unwrap_or_default();
        text.rfind('\n').map_or(0, |k| text[..k].lines().count())
    };
    while complete() < want.len() + 1 && t.elapsed() < Duration::from_secs(3) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(
        board.child.try_wait().unwrap().is_none(),
        "the board is still running"
    );
    assert_eq!(
        complete(),
        want.len() + 1,
        "rows in the CSV while the board runs"
    );
    assert_eq!(read_csv(&csv_path), want);
    drop(backend);
    let _ = std::fs::remove_dir_all(&dir);
}
