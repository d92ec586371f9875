//! Arbitrary bytes from a grbl board: line reading, message classification,
//! status report parsing, and the character-counting streamer fed with them.
//! Nothing may panic; a status report that parses formats to a report that
//! parses to the same text again.
#![no_main]

use kerf_grbl::{BoardMessage, LineReader, StatusReport, Streamer};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut reader = LineReader::default();
    let mut lines = Vec::new();
    reader.feed(data, &mut lines);
    let mut streamer: Streamer<usize> = Streamer::new(128);
    for i in 0..8 {
        streamer.push("G1 X1 Y2 F300", i);
    }
    while let Ok(Some(_)) = streamer.next_to_send() {
        streamer.sent();
    }
    for line in &lines {
        let msg = BoardMessage::parse(line);
        let _ = msg.error_code();
        let _ = msg.alarm_code();
        let _ = streamer.on_message(&msg);
        assert!(streamer.in_flight_bytes() <= 128);
        if let Ok(report) = StatusReport::parse(line) {
            let text = report.format(false);
            let again = StatusReport::parse(&text).expect("a formatted report parses");
            assert_eq!(again.format(false), text);
        }
    }
});
