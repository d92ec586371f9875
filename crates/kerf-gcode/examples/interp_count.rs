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
    Block, Error, Interpreter, Message, Move, NoSubroutines, Options, Parameters, Program, Sink,
    Warning, lines, parse_line_into,
};

/// Counts what the language layer produces, as `kerf check` does.
#[derive(Default)]
struct CountSink {
    moves: usize,
    errors: usize,
}

impl Sink for CountSink {
    fn block(&mut self, _: &Block, moves: &mut Vec<Move>) {
        self.moves += moves.len();
        moves.clear();
    }
    fn message(&mut self, _: Message) {}
    fn warning(&mut self, _: Warning) {}
    fn error(&mut self, _: Error) {
        self.errors += 1;
    }
}

fn cam_program(bytes: usize) -> String {
    let mut s = String::with_capacity(bytes + 100);
    s.push_str("%\n(generated CAM-style program)\nG21 G90 G94 G17\nG0 X0 Y0 Z5\n");
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    let mut n = 0u64;
    while s.len() < bytes {
        let x = (next() % 200_000) as f64 / 1000.0;
        let y = (next() % 200_000) as f64 / 1000.0 - 100.0;
        let z = -((next() % 5_000) as f64) / 1000.0;
        let f = 600 + next() % 1200;
        if n.is_multiple_of(4) {
            s.push_str(&format!(
                "G1 X{x:.3} Y{y:.3} Z{z:.3} F{f} (pass {})\n",
                n / 4
            ));
        } else {
            s.push_str(&format!("G1 X{x:.3} Y{y:.3} Z{z:.3} F{f}\n"));
        }
        n += 1;
    }
    s.push_str("M30\n%\n");
    s
}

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
