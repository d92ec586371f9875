//! What the parse bench and the examples that measure the same thing share:
//! the generated CAM-style program and the sink that counts what the
//! language layer produces. Each user takes part of it.
#![allow(dead_code)]

use kerf_gcode::{Block, Error, Message, Move, Sink, Warning};

/// G1 X Y Z F lines with a comment every few lines, like CAM output.
pub fn cam_program(bytes: usize) -> String {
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

/// Counts the moves of the language layer, as `kerf check` does.
#[derive(Default)]
pub struct CountSink {
    pub blocks: usize,
    pub moves: usize,
    pub errors: usize,
}

impl Sink for CountSink {
    fn block(&mut self, _: &Block, moves: &mut Vec<Move>) {
        self.blocks += 1;
        self.moves += moves.len();
        moves.clear();
    }
    fn message(&mut self, _: Message) {}
    fn warning(&mut self, _: Warning) {}
    fn error(&mut self, _: Error) {
        self.errors += 1;
    }
}
