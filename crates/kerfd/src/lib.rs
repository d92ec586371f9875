//! kerfd: the daemon that speaks grbl 1.1 over TCP and drives one machine.
//!
//! Every grbl sender (cncjs, bCNC, Universal G-code Sender, `kerf send`)
//! drives kerf through it unmodified; kerf's NURBS blocks arrive as more
//! lines. Only this crate knows tokio and sockets; the protocol itself is
//! `kerf-grbl`'s pure layer, the motion `kerf-rt`'s loop.
//!
//! Modules:
//! - [`server`]: `bind` (loopback unless `allow_remote`), `run(listener,
//!   options, shutdown)`: the accept loop (bounded connections, keepalive),
//!   the pty, the supervisor, the controlled stop on shutdown.
//! - [`connection`]: one client: bytes in, realtime commands at once, lines
//!   answered in order, TCP backpressure, the vanished-client timeout.
//! - [`machine`]: the one machine: configuration, `$` settings, modal
//!   interpreter, jobs on `kerf_rt::run_job`, modes and alarms, what each
//!   line and realtime command does, status reports.
//! - [`grbl`]: `daemon.backend = "grbl"`: the grbl board's connection and
//!   jobs (conversion, character counting, hold/reset, status relay).
//! - [`motion`]: the seam to the motion pipeline (feeder and source of a job:
//!   `kerf_rt::planned`).
//! - [`codes`]: kerf's G-code errors as grbl's `error:N`.
//! - the machine's state file, tool table and subroutine files are
//!   `kerf_files`' (shared with the command line): read at start, written
//!   atomically when a line changes them.
//! - [`pty`]: the pseudo-terminal (openpty, raw mode, the link).
//! - [`error`]: the crate's error type.
//!
//! The wire protocol, message by message, is in docs/protocol.md.

mod board_probe;
pub mod codes;
pub mod connection;
pub mod error;
pub mod grbl;
pub mod machine;
pub mod motion;
pub mod pty;
pub mod server;

pub use error::Error;
pub use machine::{Machine, Options, RX_BUFFER_BYTES};
