//! The language layer's cost on a straight program: plain parse + interpret
//! against `Program::line` (what `kerf check` runs) on the same generated
//! 10 MiB CAM-style program (the `parse` bench's), interleaved pass by pass
//! so both see the same load on a shared machine. Prints each path's best
//! and median throughput and the ratios, in wall time and in the time the
//! thread was on a CPU (Linux `/proc/thread-self/schedstat`: a loaded
//! machine's waits for a core left out).
//!
//! `cargo run --release -p kerf-gcode --example lang_overhead -- [passes]`
//! (`-- passes plain` or `-- passes language` runs one path only, to
//! profile it).

use std::hint::black_box;
use std::time::Instant;

use kerf_gcode::{
    Block, Interpreter, NoSubroutines, Options, Parameters, Program, lines, parse_line_into,
};

#[path = "../benches/support/mod.rs"]
mod support;

use support::{CountSink, cam_program};

fn plain(text: &str) -> usize {
    let mut block = Block::default();
    let mut interp = Interpreter::default();
    let mut moves = Vec::with_capacity(8);
    let mut count = 0;
    for (n, line) in lines(text.as_bytes()) {
        parse_line_into(n, line, &mut block).expect("generated program parses");
        moves.clear();
        interp
            .block(&block, &mut moves)
            .expect("generated program interprets");
        count += moves.len();
    }
    count
}

fn language(text: &str) -> usize {
    let mut program = Program::new(
        Interpreter::default(),
        Parameters::new(),
        Options::default(),
    );
    let mut sink = CountSink::default();
    for (n, line) in lines(text.as_bytes()) {
        program.line(n, line, &mut NoSubroutines, &mut sink);
    }
    program.finish(&mut NoSubroutines, &mut sink);
    assert_eq!(sink.errors, 0, "the program runs clean");
    sink.moves
}

/// Nanoseconds this thread has run on a CPU (0 where Linux's schedstat is
/// not available).
fn cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

fn main() {
    let passes: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(30);
    let only = std::env::args().nth(2);
    let text = cam_program(10 * 1024 * 1024);
    if let Some(only) = only {
        for _ in 0..passes {
            black_box(match only.as_str() {
                "plain" => plain(black_box(&text)),
                _ => language(black_box(&text)),
            });
        }
        return;
    }
    assert_eq!(plain(&text), language(&text));
    let mib = text.len() as f64 / (1024.0 * 1024.0);
    // Wall and CPU seconds per pass, plain and language.
    let (mut a, mut b) = (Vec::new(), Vec::new());
    let (mut a_cpu, mut b_cpu) = (Vec::new(), Vec::new());
    for i in 0..passes {
        // Alternate which goes first, so neither always follows the other.
        for k in 0..2 {
            let c = cpu_ns();
            let t = Instant::now();
            if (i + k) % 2 == 0 {
                black_box(plain(black_box(&text)));
                a.push(t.elapsed().as_secs_f64());
                a_cpu.push((cpu_ns() - c) as f64 * 1e-9);
            } else {
                black_box(language(black_box(&text)));
                b.push(t.elapsed().as_secs_f64());
                b_cpu.push((cpu_ns() - c) as f64 * 1e-9);
            }
        }
    }
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 2])
    };
    println!("{passes} passes of each, interleaved, {mib:.1} MiB");
    for (what, a, b) in [("wall", &mut a, &mut b), ("cpu", &mut a_cpu, &mut b_cpu)] {
        let (a_min, a_med) = stats(a);
        let (b_min, b_med) = stats(b);
        println!(
            "{what}: plain parse + interpret best {:.1} MiB/s, median {:.1} MiB/s; \
             language layer best {:.1} MiB/s, median {:.1} MiB/s; \
             language / plain best {:.3}x, median {:.3}x",
            mib / a_min,
            mib / a_med,
            mib / b_min,
            mib / b_med,
            a_min / b_min,
            a_med / b_med
        );
    }
}
