//! Parse, parse + interpret, or run through the language layer a generated
//! CAM-style program once, for instruction counts (the machine is shared, so
//! `perf stat -e instructions:u` is steadier than time):
//!
//! ```sh
//! cargo build --release -p kerf-gcode --example interp_count
//! for m in none parse interpret program; do
//!   perf stat -e instructions:u target/release/examples/interp_count $m
//! done
//! ```
//!
//! `none` only generates the program (subtract it from the others).
use kerf_gcode::{
    Block, Interpreter, NoSubroutines, Options, Parameters, Program, lines, parse_line_into,
};

#[path = "../benches/support/mod.rs"]
mod support;

use support::{CountSink, cam_program};

fn main() {
    let text = cam_program(2 << 20);
    let mode = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "interpret".into());
    if mode == "none" {
        println!("{}", text.len());
        return;
    }
    if mode == "program" {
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
        assert_eq!(sink.errors, 0);
        println!("{}", sink.moves);
        return;
    }
    let interpret = mode != "parse";
    let mut block = Block::default();
    let mut interp = Interpreter::default();
    let mut moves = Vec::with_capacity(8);
    let mut count = 0;
    for (n, line) in lines(text.as_bytes()) {
        parse_line_into(n, line, &mut block).unwrap();
        if interpret {
            moves.clear();
            interp.block(&block, &mut moves).unwrap();
            count += moves.len();
        }
    }
    println!("{count}");
}
