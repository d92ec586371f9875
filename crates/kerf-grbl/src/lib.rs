//! kerf-grbl: the grbl 1.1 side of kerf.
//!
//! The protocol layer is pure (no IO, no threads): the daemon `kerfd` wraps it
//! for its sockets, the grbl backend and `kerf send` for a serial port or a
//! socket.
//!
//! Modules:
//! - [`error`]: the crate's error type.
//! - [`codes`]: grbl's `error:N` and `ALARM:N` numbers.
//! - [`realtime`]: the realtime command bytes and the override arithmetic.
//! - [`splitter`]: server side, bytes in, realtime commands and lines out;
//!   receive-buffer accounting for `Bf:`.
//! - [`command`]: a line classified: empty, `$` system command (parsed, with
//!   grbl's state rules), or G-code; grbl's pre-parse.
//! - [`response`]: `ok`, `error:N`, `ALARM:N`, the banner, `[MSG:]`, `$G`,
//!   `$#`, `$I`, `$N` as grbl writes them.
//! - [`status`]: status reports, written with grbl's field schedule and read
//!   back.
//! - [`settings`]: the `$$` table mapped from the machine configuration,
//!   `$N=V` writes.
//! - [`number`]: grbl's number printing and reading.
//! - [`board`]: what a board says at connect (settings, offsets, position).
//! - [`client`]: board messages and the character-counting streamer.
//! - [`words`]: grbl's G-code word reader.
//! - [`convert`]: kerf programs to grbl G-code; NURBS to checked biarcs.
//! - [`link`]: IO: streaming to a board over a serial port or a socket.
//!
//! The fake grbl board that tests run against is its own crate, `fake-grbl`
//! (crates/fake-grbl), so this library ships none.

pub mod board;
pub mod client;
pub mod codes;
pub mod command;
pub mod convert;
pub mod error;
pub mod link;
pub mod number;
pub mod realtime;
pub mod response;
pub mod settings;
pub mod splitter;
pub mod status;
pub mod words;

pub use client::{Answered, BoardMessage, LineReader, Streamer};
pub use codes::{AlarmCode, ErrorCode};
pub use command::{LineKind, SystemCommand, classify};
pub use error::{Error, Result};
pub use realtime::{Overrides, Realtime};
pub use settings::Settings;
pub use splitter::{Input, InputSplitter, LineError, RxBuffer, SplitMode, SplitterConfig};
pub use status::{MachineState, Snapshot, StatusReport, StatusReporter};
