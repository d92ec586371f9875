//! The faulty-line matrix, by hand: host and reference board over simulated
//! lines (kerf-link's `SimLink`, simulated time), 20 seeds per line and per
//! position units, a full circle of r = 20 mm at 100 mm/s. Prints how many
//! runs failed, and the mean and worst simulated time of the ones that
//! completed (the job itself takes 1.3 s). Figures: docs/kerf-link.md.
//!
//! `cargo run -p kerf-link --release --example link_faults [SEEDS [LINE]]`
//! (LINE: only the lines whose name contains it)

use kerf_link::Units;
use kerf_link::board::BoardSpec;
use kerf_link::host::LinkOptions;
use kerf_link::inject::Faults;
use kerf_link::testing::{SimLink, circle, setup_for};

fn run(line: Faults, units: Units, seed: u64) -> Result<(f64, u64), String> {
    let s = circle(20.0, 100.0, 2000.0, 1.0, 0.001);
    let opts = LinkOptions {
        units,
        ..LinkOptions::default()
    };
    let spec = BoardSpec::from_config(&kerf_config::Config::builtin());
    let mut sim = SimLink::new(spec, opts, line, line, seed);
    sim.connect(&setup_for(&s, 3, 0.001))
        .map_err(|e| format!("connect: {e}"))?;
    let t0 = sim.now_us;
    sim.stream(&s, 3, 600.0).map_err(|e| e.to_string())?;
    if sim.executed.len() != s.len() {
        return Err(format!("{} of {} samples", sim.executed.len(), s.len()));
    }
    Ok(((sim.now_us - t0) as f64 * 1e-6, sim.host.stats.retransmits))
}

fn main() {
    let seeds: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20);
    let f = |corrupt: f64, drop_frame: f64, delay: f64, bytes_per_s: f64| Faults {
        corrupt,
        drop_frame,
        delay,
        delay_s: 0.02,
        bytes_per_s,
        ..Faults::default()
    };
    let cases = [
        ("clean", f(0.0, 0.0, 0.0, 0.0)),
        ("5% delayed 20 ms", f(0.0, 0.0, 0.05, 0.0)),
        ("10% delayed 20 ms", f(0.0, 0.0, 0.10, 0.0)),
        ("5% delayed + 2% corrupt", f(0.02, 0.0, 0.05, 0.0)),
        ("2% corrupt", f(0.02, 0.0, 0.0, 0.0)),
        ("5% corrupt", f(0.05, 0.0, 0.0, 0.0)),
        ("1% corrupt + 1% frames", f(0.01, 0.01, 0.0, 0.0)),
        ("10% frames dropped", f(0.0, 0.10, 0.0, 0.0)),
        ("9600 baud", f(0.0, 0.0, 0.0, 960.0)),
    ];
    println!(
        "{:<26} {:<10} {:>6} {:>8} {:>8} {:>8}",
        "line (both ways)", "units", "failed", "mean s", "worst s", "resent"
    );
    let only = std::env::args().nth(2).unwrap_or_default();
    for (name, line) in cases {
        if !name.contains(only.as_str()) {
            continue;
        }
        for units in [Units::Quantised { bits: 16 }, Units::Exact] {
            let (mut fails, mut worst, mut total, mut resent) = (0, 0.0f64, 0.0, 0);
            for seed in 0..seeds {
                match run(line, units, seed) {
                    Ok((t, r)) => {
                        worst = worst.max(t);
                        total += t;
                        resent += r;
                    }
                    Err(e) => {
                        fails += 1;
                        eprintln!("{name} {units:?} seed {seed}: {e}");
                    }
                }
            }
            let units = if matches!(units, Units::Exact) {
                "exact"
            } else {
                "quantised"
            };
            let ok = (seeds - fails).max(1) as f64;
            println!(
                "{name:<26} {units:<10} {fails:>6} {:>8.2} {worst:>8.2} {resent:>8}",
                total / ok
            );
        }
    }
}
