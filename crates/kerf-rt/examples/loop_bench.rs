//! The realtime loop's benchmark (not a test): the simulated machine in real
//! time for 60 s at 1 ms and at 250 us, fed by a time-scaled stream of smooth
//! moves. Prints the lateness of the loop's wake-ups (median, p99, p99.9,
//! worst), deadline misses, underruns, and the time of each
//! `MotionSource::next` call on the producer thread (the per-sample compute).
//! As a peer in the same run, a loop that sleeps one period relative to its
//! last wake-up (`thread::sleep(Ts)`), to show what absolute deadlines save.
//!
//! cargo run --release -p kerf-rt --example loop_bench [-- --seconds 60] [--period 0.001,0.00025]

use std::convert::Infallible;
use std::time::{Duration, Instant};

use kerf_rt::retime::{RetimeLimits, Retimed};
use kerf_rt::sim::Sim;
use kerf_rt::{
    Control, Event, HistogramSnapshot, Item, LoopConfig, MAX_AXES, Sample, Setup, run_job,
};

/// An endless-until-`seconds` stream of smooth 3-axis moves between corners of
/// a 100 mm square, one sample per period, computed as it is pulled.
struct Moves {
    period_s: f64,
    samples_left: u64,
    k: u64,
    per_move: u64,
    corner: usize,
    line: u32,
    pending_line: bool,
}

const CORNERS: [[f64; 3]; 4] = [
    [0.0, 0.0, 0.0],
    [100.0, 0.0, -5.0],
    [100.0, 100.0, 0.0],
    [0.0, 100.0, -5.0],
];

impl Iterator for Moves {
    type Item = Result<Item, Infallible>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.pending_line {
            self.pending_line = false;
            return Some(Ok(Item::Event(Event::Line(self.line))));
        }
        if self.samples_left == 0 {
            return None;
        }
        self.samples_left -= 1;
        let step = self.k % self.per_move;
        let (a, b) = (CORNERS[self.corner % 4], CORNERS[(self.corner + 1) % 4]);
        let tau = step as f64 / self.per_move as f64;
        let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
        let mut pos = [0.0; MAX_AXES];
        for i in 0..3 {
            pos[i] = a[i] + s * (b[i] - a[i]);
        }
        let sample = Sample {
            t_s: self.k as f64 * self.period_s,
            pos_mm: pos,
        };
        self.k += 1;
        if self.k.is_multiple_of(self.per_move) {
            self.corner += 1;
            self.line += 1;
            self.pending_line = true;
        }
        Some(Ok(Item::Sample(sample)))
    }
}

fn us(s: f64) -> String {
    format!("{:.1} us", s * 1e6)
}

fn line(h: &HistogramSnapshot) -> String {
    format!(
        "median {}, p99 {}, p99.9 {}, worst {} ({} records)",
        us(h.quantile_s(0.5)),
        us(h.quantile_s(0.99)),
        us(h.quantile_s(0.999)),
        us(h.max_s()),
        h.count()
    )
}

fn bench(period_s: f64, seconds: f64, spin_s: f64, config: &kerf_config::Config) {
    let samples = (seconds / period_s).round() as u64 + 1;
    let moves = Moves {
        period_s,
        samples_left: samples,
        k: 0,
        per_move: (1.0 / period_s).round() as u64,
        corner: 0,
        line: 1,
        pending_line: true,
    };
    let v_max: Vec<f64> = config.axes.iter().map(|a| a.max_velocity_mm_s).collect();
    let a_max: Vec<f64> = config.axes.iter().map(|a| a.max_accel_mm_s2).collect();
    let j_max: Vec<f64> = config.axes.iter().map(|a| a.max_jerk_mm_s3).collect();
    // The quintic over 100 mm in 1 s peaks at 187.5 mm/s; z at 9.4 mm/s.
    let limits = RetimeLimits::for_axes(&[187.5, 187.5, 9.375], &v_max, &a_max, &j_max);
    let mut source = Retimed::new(moves, period_s, limits);
    let mut sim = Sim::new(config);
    let setup = Setup {
        axes: config.axes.iter().map(|a| a.name.clone()).collect(),
        period_s,
        start_mm: [0.0; MAX_AXES],
    };
    let cfg = LoopConfig {
        period_s,
        spin_s,
        ..LoopConfig::from_config(config)
    };
    let control = Control::new();
    let report = match run_job(&mut source, &mut sim, &setup, &cfg, &control) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("loop_bench: {e}");
            std::process::exit(1);
        }
    };
    println!(
        "period {} us, {:.0} s of motion, sim backend, lead {} ms, SCHED_FIFO {}, mlockall {}",
        period_s * 1e6,
        report.program_time_s,
        cfg.lead_s * 1e3,
        if report.warnings.iter().any(|w| w.contains("SCHED_FIFO")) {
            "refused".to_string()
        } else {
            format!("priority {}", cfg.fifo_priority)
        },
        if report.warnings.iter().any(|w| w.contains("memory")) {
            "refused"
        } else {
            "on"
        },
    );
    for w in &report.warnings {
        println!("  warning: {w}");
    }
    println!(
        "  outcome {:?}, wall time {:.3} s",
        report.outcome, report.wall_time_s
    );
    println!(
        "  samples {}, deadline misses {}, underruns {}",
        report.counters.samples, report.counters.deadline_misses, report.counters.underruns
    );
    println!(
        "  lateness (deadline to wake-up): {}",
        line(&report.lateness)
    );
    println!(
        "  late by more than: 50 us {}, 100 us {}, 250 us {}",
        report.lateness.count_above_s(50e-6),
        report.lateness.count_above_s(100e-6),
        report.lateness.count_above_s(250e-6)
    );
    println!(
        "  compute per MotionSource::next: {}",
        line(&report.compute)
    );
}

/// The peer: sleep one period after each wake-up. Returns (periods, drift s).
fn relative_sleep_peer(period_s: f64, seconds: f64) -> (u64, f64) {
    let n = (seconds / period_s) as u64;
    let start = Instant::now();
    for _ in 0..n {
        std::thread::sleep(Duration::from_secs_f64(period_s));
    }
    (n, start.elapsed().as_secs_f64() - n as f64 * period_s)
}

fn number(v: &str) -> f64 {
    match v.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => x,
        _ => {
            eprintln!("loop_bench: expected a positive number of seconds, got '{v}'");
            std::process::exit(2);
        }
    }
}

fn main() {
    let mut seconds = 60.0;
    let mut periods = vec![0.001, 0.00025];
    let mut spin_s = 0.0;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match (a.as_str(), it.next()) {
            ("--seconds", Some(v)) => seconds = number(v),
            ("--period", Some(v)) => periods = v.split(',').map(number).collect(),
            ("--spin-us", Some(v)) => spin_s = number(v) * 1e-6,
            _ => {
                eprintln!("usage: loop_bench [--seconds S] [--period S[,S...]]");
                std::process::exit(2);
            }
        }
    }
    let config = kerf_config::Config::builtin();
    println!(
        "kerf-rt loop benchmark: {} cores",
        std::thread::available_parallelism().map_or(0, |n| n.get())
    );
    for p in &periods {
        bench(*p, seconds, spin_s, &config);
    }
    let peer_s = seconds.min(10.0);
    for p in &periods {
        let (n, drift) = relative_sleep_peer(*p, peer_s);
        println!(
            "peer, relative sleep at {} us: {n} periods took {:.3} s more than {:.0} s ({} per period accumulated)",
            p * 1e6,
            drift,
            n as f64 * p,
            us(drift / n as f64)
        );
    }
}
