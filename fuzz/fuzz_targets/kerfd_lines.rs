//! Arbitrary bytes from a client into kerfd's machine, in check mode (every
//! line parsed and interpreted, `$` commands and realtime commands acted on,
//! nothing moves), and every line's words as a `$J=` jog. Nothing may panic;
//! each line gets exactly one answer.
#![no_main]

use std::sync::Arc;
use std::sync::atomic::AtomicUsize;

use kerf_grbl::{Input, InputSplitter, MachineState, Realtime, StatusReporter};
use kerfd::machine::{Machine, Outbox, Step, jog_move};
use kerfd::Options;
use libfuzzer_sys::fuzz_target;
use tokio::sync::{Notify, mpsc};

fuzz_target!(|data: &[u8]| {
    let mut config = kerf_config::Config::builtin();
    config.realtime.fifo_priority = 0;
    config.realtime.lock_memory = false;
    let machine = Machine::new(Options::new(config)).unwrap();
    let (tx, mut rx) = mpsc::unbounded_channel();
    let outbox = Outbox { tx, queued: Arc::new(AtomicUsize::new(0)), close: Arc::new(Notify::new()) };
    machine.connect(1, outbox);
    let check = |m: &Machine| {
        if m.machine_state() != MachineState::Check {
            assert!(matches!(m.line(1, "$C"), Step::Done));
        }
    };
    check(&machine);
    let mut splitter = InputSplitter::default();
    let mut reporter = StatusReporter::new();
    let interp = kerf_gcode::Interpreter::default();
    for input in splitter.split(data) {
        match input {
            Input::Realtime(Realtime::StatusReport) => {
                let r = machine.status_report(&mut reporter, 100);
                assert!(r.starts_with('<') && r.ends_with(">\r\n"));
            }
            Input::Realtime(rt) => machine.realtime(rt),
            Input::Line { text, .. } => {
                check(&machine);
                let _ = jog_move(&interp, &kerf_grbl::command::preparse(&text, 4096).unwrap_or_default());
                match machine.line(1, &text) {
                    Step::Done | Step::Retry => {}
                    // Check mode never waits, except $SLP and soft-limit states it refuses.
                    Step::Wait(_) => {}
                }
            }
            Input::BadLine { error, .. } => machine.refuse(1, error.code()),
        }
        check(&machine);
        while let Ok(text) = rx.try_recv() {
            assert!(!text.is_empty());
        }
    }
});
