//! kerf-link: the checked serial protocol that streams samples to a motion
//! board, the `board` backend, and the reference board `kerf-board`.
//!
//! `docs/kerf-link.md` is the protocol's specification; the modules follow it:
//!
//! - [`frame`]: COBS framing with a CRC-32C on every frame.
//! - [`wire`]: the byte layout of every message, both directions.
//! - [`codec`]: position units (quantised or exact) and the predicted,
//!   varint-coded samples.
//! - [`host`]: the host end without IO: handshake, window, selective
//!   retransmission, lead-time flow control, hold/resume/abort.
//! - [`board`]: the board end without IO: receiver and the executor that plays
//!   samples on the board's clock, stopping on the path on hold, underrun and
//!   watchdog, hard-stopping on faults.
//! - [`backend`]: [`BoardBackend`], the `kerf_rt::Backend` over a serial port.
//! - [`serve`]: the reference board's main loop on a serial device or pty.
//! - [`inject`]: fault injection (drop, corrupt, delay bytes, drop frames, baud limit).
//! - [`testing`]: sample streams (circle, thesis curve, random walk) and an
//!   in-memory link on a simulated clock, for tests and the bench.
//! - [`error`]: [`LinkError`], the crate's one error type.

// Per-axis loops index several arrays by the same sample slot.
#![allow(clippy::needless_range_loop)]

pub mod backend;
pub mod board;
pub mod codec;
pub mod error;
pub mod frame;
pub mod host;
pub mod inject;
pub mod serve;
pub mod testing;
pub mod wire;

pub use backend::{BoardBackend, BoardControl, LinkSnapshot, UntilProbeDone, link_options};
pub use board::{AxisLimits, Board, BoardSpec, Executed};
pub use error::LinkError;
pub use host::{HostLink, LinkOptions, StreamSetup};
pub use wire::{BoardEvent, BoardState, Fault, ProbeMode, ProbeOutcome, Units};
