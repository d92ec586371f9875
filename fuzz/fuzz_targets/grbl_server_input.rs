//! Arbitrary bytes from a grbl sender: the input splitter (kerf's and grbl's
//! modes), the line classifier and `$` parser, settings writes, and the fake
//! grbl board that plays grbl's serial interrupt and main loop. Nothing may
//! panic; every non-realtime byte is accounted for; no line holds a line end.
#![no_main]

use fake_grbl::{FakeGrbl, FakeOptions};
use kerf_grbl::{
    Input, InputSplitter, LineKind, MachineState, Settings, SplitMode, SplitterConfig, classify,
};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    for mode in [SplitMode::Kerf, SplitMode::Grbl] {
        let mut splitter = InputSplitter::new(SplitterConfig { mode, max_line_bytes: 256 });
        let mut out = Vec::new();
        // Feed in uneven pieces: the result may not depend on the chunking.
        for piece in data.chunks(7) {
            splitter.feed(piece, &mut out);
        }
        let mut whole = InputSplitter::new(splitter.config());
        assert_eq!(whole.split(data), out);
        let non_realtime = data.iter().filter(|b| kerf_grbl::Realtime::from_byte(**b).is_none()).count();
        let accounted: usize = out.iter().map(Input::wire_bytes).sum::<usize>()
            + splitter.partial_line_bytes()
            + splitter.discarded_bytes() as usize;
        assert_eq!(accounted, non_realtime);
        let mut settings = Settings::default();
        for input in &out {
            if let Input::Line { text, .. } = input {
                assert!(!text.contains(['\r', '\n']));
                if let LineKind::System(Ok(cmd)) = classify(text) {
                    for state in [MachineState::Idle, MachineState::Run, MachineState::Alarm, MachineState::Check] {
                        let _ = cmd.check_state(state);
                    }
                    if let kerf_grbl::SystemCommand::WriteSetting { id, value } = cmd {
                        let _ = settings.write(id, value);
                    }
                }
            }
        }
        let _ = settings.format();
    }
    let mut board = FakeGrbl::new(FakeOptions { soft_limits_mm: Some([[-100.0, 100.0]; 3]), ..FakeOptions::default() });
    let mut t = 0.0;
    for piece in data.chunks(16) {
        board.receive(piece);
        t += 0.05;
        board.poll(t);
        let _ = board.take_output();
    }
    board.poll(t + 10.0);
    assert_eq!(board.log().buffered_bytes + board.log().overflowed_bytes
        + board.log().received.iter().filter(|b| **b >= 0x80 || kerf_grbl::Realtime::from_byte(**b).is_some()).count(),
        board.log().received.len());
});
