//! The one error type of kerf-link.

use crate::wire::Fault;

/// Why the link, the board backend or the reference board stopped.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    /// The serial device could not be opened or configured.
    #[error("cannot open serial port {port}: {reason}")]
    Open { port: String, reason: String },
    /// A read or write on the serial device failed.
    #[error("serial port {port}: {source}")]
    Io {
        port: String,
        #[source]
        source: std::io::Error,
    },
    /// A frame body that does not parse (it passed its CRC, so the sender is wrong).
    #[error("malformed {what}")]
    Malformed { what: &'static str },
    /// A position the link's units cannot carry.
    #[error("sample {index}: axis {axis} = {value_mm} mm cannot be sent in {units}")]
    Position {
        index: u32,
        axis: String,
        value_mm: f64,
        units: String,
    },
    /// Samples must come one period apart, starting at t = 0.
    #[error(
        "sample {index} has t = {t_s} s, expected {expected_s} s (index * period_s): the board runs its own clock"
    )]
    Time {
        index: u32,
        t_s: f64,
        expected_s: f64,
    },
    /// The board never answered a handshake request.
    #[error(
        "no answer from the board on {port} to {what} within {after_s} s (is kerf-board or the firmware running, at the right baud rate?)"
    )]
    NoAnswer {
        port: String,
        what: &'static str,
        after_s: f64,
    },
    /// The board is there (damaged frames or other messages came from it),
    /// but no answer to a handshake request arrived whole (a noisy line, or
    /// the wrong baud rate).
    #[error(
        "the board on {port} is there, but no answer to {what} arrived whole within {after_s:.1} s ({damaged} damaged frames received): the line is too noisy (check the cable, the baud rate, the ground)"
    )]
    Noisy {
        port: String,
        what: &'static str,
        damaged: u64,
        after_s: f64,
    },
    /// Host and board share no protocol version.
    #[error("the board speaks kerf-link version {board}, this host speaks {host_min}..={host_max}")]
    Version {
        board: u8,
        host_min: u8,
        host_max: u8,
    },
    /// The board refused the configuration or the start of a stream.
    #[error("the board refused {what}: {reason}")]
    Refused { what: &'static str, reason: String },
    /// The host's machine does not fit the board.
    #[error("{0}")]
    Unsupported(String),
    /// The board stopped answering (or its device went away) in the middle of a job.
    #[error(
        "board on {port} lost: {reason}; the job is on hold, last executed sample {last}; reopen the link to continue"
    )]
    Lost {
        port: String,
        reason: String,
        last: String,
    },
    /// The board reported a fault and stopped.
    #[error("board fault: {fault} ({detail}); the job is on hold, last executed sample {last}")]
    Board {
        fault: Fault,
        detail: String,
        last: String,
    },
    /// The operator aborted the job.
    #[error("job aborted; last executed sample {last}")]
    Aborted { last: String },
    /// The stream already stopped with this error; start a new one.
    #[error("{0}")]
    Stopped(String),
    /// The backend was used out of order (execute before start, ...).
    #[error("{0}")]
    Usage(String),
}

impl LinkError {
    pub(crate) fn io(port: &str, source: std::io::Error) -> Self {
        LinkError::Io {
            port: port.to_string(),
            source,
        }
    }
}
