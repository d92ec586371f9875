//! fake-grbl: a fake grbl 1.1h board, for tests and for users without
//! hardware, in its own crate so that kerf-grbl's library ships no fake.
//!
//! - [`machine`]: the board itself ([`FakeGrbl`], a pure state machine that
//!   answers as grbl 1.1h does), [`run`] to drive it over a serial device
//!   or a pseudo-terminal, and [`PtyBoard`], one on its own thread on a pty,
//!   for tests of everything that drives a grbl board.
//! - [`executed`]: the path a board executed against the program it was
//!   sent (the one check of the tests that run programs on it).
//! - the `fake-grbl` binary: the board on a pty, for a sender or `kerf`.

pub mod executed;
pub mod machine;

pub use machine::{FakeGrbl, FakeLog, FakeOptions, PtyBoard, RunOptions, run};
