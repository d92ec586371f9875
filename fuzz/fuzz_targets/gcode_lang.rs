//! Arbitrary bytes through the language layer (expressions, parameters,
//! O-word control flow, subroutines, M98/M99, messages) and the interpreter:
//! nothing may panic and every run ends (the executed-block limit is small
//! here). Input up to the first 0xFF byte is the program; after it, the file
//! of subroutine `o<f>`. The first byte's low bit picks kerfd's interactive
//! mode.
#![no_main]

use kerf_gcode::{Collect, Interpreter, MemorySubroutines, Options, Parameters, Program, lines};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let (program, file) = match data.iter().position(|&b| b == 0xff) {
        Some(k) => (&data[..k], &data[k + 1..]),
        None => (data, &[][..]),
    };
    let interactive = data.first().is_some_and(|b| b & 1 == 1);
    let mut subs = MemorySubroutines::default();
    subs.files
        .push(("f".into(), String::from_utf8_lossy(file).into_owned()));
    let options = Options {
        max_blocks: 2_000,
        interactive,
        ..Options::default()
    };
    let mut p = Program::new(Interpreter::default(), Parameters::new(), options);
    let mut sink = Collect::default();
    for (n, line) in lines(program) {
        p.line(n, line, &mut subs, &mut sink);
        // Keep memory flat: what the sink holds is not under test.
        sink.moves.clear();
        sink.events.clear();
        sink.messages.clear();
        sink.errors.clear();
        sink.warnings.clear();
    }
    p.finish(&mut subs, &mut sink);
});
