//! Arbitrary bytes through the parser and the interpreter: nothing may panic,
//! and every block the parser accepts prints as text that parses back to the
//! same block.
#![no_main]

use kerf_gcode::{Block, Interpreter, lines, parse_line, parse_line_into};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut interp = Interpreter::default();
    let mut block = Block::default();
    let mut moves = Vec::new();
    for (n, line) in lines(data) {
        if parse_line_into(n, line, &mut block).is_err() {
            continue;
        }
        let printed = block.to_string();
        match parse_line(n, &printed) {
            Ok(back) => assert!(
                block.same_content(&back),
                "{printed:?} reparsed differently"
            ),
            Err(e) => panic!("printed block {printed:?} does not parse: {e}"),
        }
        moves.clear();
        let _ = interp.block(&block, &mut moves);
        let _ = interp.take_warnings().count();
    }
    let _ = interp.finish();
});
