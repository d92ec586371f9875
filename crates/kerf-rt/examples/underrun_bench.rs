//! Underruns of the planned source on a loaded machine (issue 11, item 5),
//! a benchmark, not a test. Runs a program of lines and arcs at 100 mm/s
//! (rounded squares, about 3 s a lap) through the planner and the exact
//! interpolator on the simulated machine in real time, and prints the
//! outcome, the underruns, the brakes on the braking tail, the dead stops,
//! deadline misses, the loop's lateness and the producer's compute time per
//! call (its worst is the longest the producer was away: a stall). Peer in
//! the same run (`--peer`): the same job with the producer at normal
//! priority, as before issue 11. Load the machine yourself (a parallel
//! `cargo build`) and say so next to the figures.
//!
//! cargo run --release -p kerf-rt --example underrun_bench -- [--seconds 60] [--peer] [--lead 0.05]

use kerf_config::Config;
use kerf_gcode::{Block, Interpreter, parse_line_into};
use kerf_rt::sim::Sim;
use kerf_rt::{Control, HistogramSnapshot, LoopConfig, MAX_AXES, Setup, planned, run_job};

fn program(laps: usize) -> String {
    let mut p = String::from("G21 G90 G64\nG0 X10 Y0\n");
    for _ in 0..laps {
        p.push_str(
            "G1 X70 Y0 F6000\nG3 X80 Y10 I0 J10\nG1 X80 Y70\nG3 X70 Y80 I-10 J0\n\
             G1 X10 Y80\nG3 X0 Y70 I0 J-10\nG1 X0 Y10\nG3 X10 Y0 I10 J0\n",
        );
    }
    p.push_str("M2\n");
    p
}

fn us(s: f64) -> String {
    format!("{:.1} us", s * 1e6)
}

fn line(h: &HistogramSnapshot) -> String {
    format!(
        "median {}, p99 {}, p99.9 {}, worst {}",
        us(h.quantile_s(0.5)),
        us(h.quantile_s(0.99)),
        us(h.quantile_s(0.999)),
        us(h.max_s()),
    )
}

fn bench(config: &Config, seconds: f64, producer_fifo: bool) {
    let laps = (seconds / 3.0).ceil().max(1.0) as usize;
    let (feeder, source) = planned::channel(config, [0.0; MAX_AXES]).expect("a 3-axis machine");
    let mut interp = Interpreter::new(Default::default());
    let mut block = Block::default();
    let mut moves = Vec::new();
    for (i, l) in program(laps).lines().enumerate() {
        parse_line_into((i + 1) as u32, l.as_bytes(), &mut block).expect("the program parses");
        interp
            .block(&block, &mut moves)
            .expect("the program is valid");
    }
    // The reader side, as `kerf run` has it: moves pushed as the queue allows.
    let reader = std::thread::spawn(move || {
        for m in moves {
            if !feeder.push_waiting(m) {
                return;
            }
        }
        feeder.finish();
    });
    let mut source = source;
    let mut sim = Sim::new(config);
    let setup = Setup {
        axes: config.axes.iter().map(|a| a.name.clone()).collect(),
        period_s: config.period_s,
        start_mm: [0.0; MAX_AXES],
    };
    let cfg = LoopConfig {
        producer_fifo,
        ..LoopConfig::from_config(config)
    };
    let control = Control::new();
    let report = run_job(&mut source, &mut sim, &setup, &cfg, &control).expect("the job starts");
    let _ = reader.join();
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "producer {}, lead {} ms, period {} ms, loop SCHED_FIFO {}; load average {}",
        if producer_fifo {
            format!("SCHED_FIFO {}", cfg.fifo_priority - 1)
        } else {
            "normal priority (peer)".into()
        },
        cfg.lead_s * 1e3,
        cfg.period_s * 1e3,
        cfg.fifo_priority,
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    for w in &report.warnings {
        println!("  warning: {w}");
    }
    println!(
        "  outcome: {}; {:.1} s of motion in {:.1} s",
        report.outcome, report.program_time_s, report.wall_time_s
    );
    let c = &report.counters;
    println!(
        "  samples {}, underruns {}, brakes on the tail {}, dead stops {}, deadline misses {}",
        c.samples, c.underruns, c.underrun_brakes, c.dead_stops, c.deadline_misses
    );
    println!("  loop lateness: {}", line(&report.lateness));
    println!("  producer compute per call: {}", line(&report.compute));
}

fn main() {
    let mut seconds = 60.0;
    let mut peer = false;
    let mut lead = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seconds" => seconds = args.next().and_then(|v| v.parse().ok()).unwrap_or(60.0),
            "--lead" => lead = args.next().and_then(|v| v.parse().ok()),
            "--peer" => peer = true,
            other => {
                eprintln!("underrun_bench: unknown argument {other}");
                std::process::exit(2);
            }
        }
    }
    let mut config = Config::builtin();
    if let Some(l) = lead {
        config.realtime.lead_s = l;
    }
    bench(&config, seconds, true);
    if peer {
        bench(&config, seconds, false);
    }
}
