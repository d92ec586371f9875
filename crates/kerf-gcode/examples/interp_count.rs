//! Parse + interpret a generated CAM-style program once (for instruction counts).
use kerf_gcode::{Block, Interpreter, lines, parse_line_into};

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
    let interpret = std::env::args().nth(1).as_deref() != Some("parse");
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
