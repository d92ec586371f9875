//! `kerf-board bench`: link throughput, measured end to end.
//!
//! Each case runs a reference board on a pseudo-terminal (on a thread, as fast
//! as samples arrive: speed 0) and streams a helix through the real `board`
//! backend opening the pty by path. "115200 baud" limits both directions of
//! the board's line to 11520 bytes/s (8N1); faults are injected at the board on
//! both directions. Every case checks that the board executed exactly the
//! samples sent (in the link's units).

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use kerf_link::board::{Board, BoardSpec};
use kerf_link::host::LinkOptions;
use kerf_link::inject::Faults;
use kerf_link::serve::{MemoryRecorder, Pty, ServeOptions, serve};
use kerf_link::testing::circle;
use kerf_link::{BoardBackend, Units, link_options};
use kerf_rt::{Backend, Sample, Setup};

#[derive(clap::Args, Debug)]
pub struct BenchArgs {
    /// Samples per case over the pty at full speed.
    #[arg(long, default_value_t = 50_000)]
    samples: usize,
    /// Samples per case at 115200 baud.
    #[arg(long, default_value_t = 10_000)]
    slow_samples: usize,
}

struct CaseResult {
    samples: usize,
    secs: f64,
    to_board: u64,
    from_board: u64,
    frames: u64,
    retransmits: u64,
    soft_holds: u64,
    exact: bool,
}

const PERIOD_S: f64 = 0.001;

fn helix(n: usize) -> Vec<Sample> {
    let turns = (n as f64 * PERIOD_S * 200.0) / (std::f64::consts::TAU * 20.0);
    let mut s = circle(20.0, 200.0, 2000.0, turns, PERIOD_S);
    s.truncate(n);
    s
}

fn run_case(
    samples: &[Sample],
    units: Units,
    line: Faults,
    seed: u64,
) -> Result<CaseResult, Box<dyn std::error::Error>> {
    let config = kerf_config::Config::builtin();
    let mut pty = Pty::open()?;
    let path = pty.path.clone();
    let stop = Arc::new(AtomicBool::new(false));
    let board_stop = Arc::clone(&stop);
    let spec = BoardSpec::from_config(&config);
    let opts = ServeOptions {
        speed: 0.0,
        rx: line,
        tx: line,
        seed,
        ..ServeOptions::default()
    };
    let board = std::thread::spawn(move || {
        let mut board = Board::new(spec);
        let mut rec = MemoryRecorder::default();
        let r = serve(&mut pty.master, &mut board, &opts, &mut rec, &board_stop);
        (r, rec)
    });
    let link = LinkOptions {
        units,
        ..link_options(&config)?
    };
    let mut backend = BoardBackend::open_with(&path, &config, link)?;
    let setup = Setup {
        axes: vec!["x".into(), "y".into(), "z".into()],
        period_s: PERIOD_S,
        start_mm: samples[0].pos_mm,
    };
    let t0 = Instant::now();
    backend.start(&setup)?;
    for s in samples {
        backend.execute(s)?;
    }
    backend.finish()?;
    let secs = t0.elapsed().as_secs_f64();
    let stats = backend.stats();
    drop(backend);
    stop.store(true, Ordering::Release);
    let (report, rec) = board.join().map_err(|_| "the board thread panicked")?;
    let report = report?;
    let exact = rec.executed.len() == samples.len()
        && rec.executed.iter().zip(samples).all(|(e, s)| {
            (0..3).all(|a| {
                units
                    .quantise(s.pos_mm[a])
                    .is_some_and(|q| q.to_bits() == e.pos_mm[a].to_bits())
            })
        });
    Ok(CaseResult {
        samples: samples.len(),
        secs,
        to_board: stats.bytes_sent,
        from_board: stats.bytes_received,
        frames: stats.frames_sent,
        retransmits: stats.retransmits,
        soft_holds: report.counters.soft_holds,
        exact,
    })
}

pub fn run(args: &BenchArgs) -> Result<(), Box<dyn std::error::Error>> {
    let noisy = Faults {
        corrupt: 0.01,
        drop_frame: 0.01,
        ..Faults::default()
    };
    let baud = Faults {
        bytes_per_s: 11_520.0,
        ..Faults::default()
    };
    let noisy_baud = Faults {
        bytes_per_s: 11_520.0,
        ..noisy
    };
    let lines = [
        ("pty, full speed", "none", Faults::default(), args.samples),
        (
            "pty, full speed",
            "1% bytes corrupted + 1% frames dropped, both ways",
            noisy,
            args.samples,
        ),
        ("115200 baud", "none", baud, args.slow_samples),
        (
            "115200 baud",
            "1% bytes corrupted + 1% frames dropped, both ways",
            noisy_baud,
            args.slow_samples,
        ),
    ];
    println!(
        "kerf-link throughput: a 3-axis helix (r 20 mm, 200 mm/s, 1 ms samples), board executing as fast as samples arrive"
    );
    println!();
    println!(
        "| line | faults | positions | samples | samples/s | x real time at 1 ms | bytes/sample to board | bytes/sample from board | frames sent again | board underrun holds | bit for bit |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for (i, (line, faults, f, n)) in lines.iter().enumerate() {
        let samples = helix(*n);
        for (j, (units, name)) in [
            (Units::Quantised { bits: 16 }, "2^-16 mm"),
            (Units::Exact, "exact f64"),
        ]
        .into_iter()
        .enumerate()
        {
            let r = run_case(&samples, units, *f, 11 + (i * 2 + j) as u64)?;
            let rate = r.samples as f64 / r.secs;
            println!(
                "| {line} | {faults} | {name} | {} | {:.0} | {:.1} | {:.2} | {:.2} | {:.1} % | {} | {} |",
                r.samples,
                rate,
                rate * PERIOD_S,
                r.to_board as f64 / r.samples as f64,
                r.from_board as f64 / r.samples as f64,
                100.0 * r.retransmits as f64 / r.frames.max(1) as f64,
                r.soft_holds,
                if r.exact { "yes" } else { "NO" },
            );
        }
    }
    Ok(())
}
