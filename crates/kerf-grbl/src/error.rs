//! The crate's error type.

use crate::codes::{AlarmCode, ErrorCode};

/// Everything that can go wrong in kerf-grbl: reading the board, streaming,
/// converting a program.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("the board answered '{0}' but no line is waiting for an answer")]
    UnexpectedResponse(String),
    #[error("line {index} has {bytes} bytes, more than the board's {capacity}-byte receive buffer")]
    LineTooLong {
        index: usize,
        bytes: usize,
        capacity: usize,
    },
    #[error("status report: {0}")]
    Status(String),
    #[error("serial port {port}: {source}")]
    Port {
        port: String,
        source: serialport::Error,
    },
    #[error("{0}")]
    Io(#[from] std::io::Error),
    #[error(
        "no grbl banner within {seconds:.1} s, even after a soft reset: is this a grbl board at the right baud rate?"
    )]
    NoBanner { seconds: f64 },
    #[error("the board said nothing for {seconds:.1} s (cable pulled, board hung?)")]
    Silent { seconds: f64 },
    #[error(
        "the board is in state {state}; clear it first (an alarm: '$X' or '$H'; a hold: resume or reset)"
    )]
    NotIdle { state: String },
    #[error("the board answered {} to program line {source_line} `{text}`: {}", format_error(*code), describe_error(*code))]
    BoardError {
        code: u8,
        source_line: u32,
        text: String,
    },
    #[error("the board raised ALARM:{code} near program line {source_line}: {}", describe_alarm(*code))]
    Alarm { code: u8, source_line: u32 },
    #[error("the board reset itself during the job (after program line {last_answered_line})")]
    BoardReset { last_answered_line: u32 },
    #[error("soft reset by the operator after program line {last_answered_line}: {stopped}")]
    ResetByOperator {
        last_answered_line: u32,
        stopped: crate::link::Stopped,
    },
    #[error("interrupted after program line {last_answered_line}: {stopped}")]
    Interrupted {
        last_answered_line: u32,
        stopped: crate::link::Stopped,
    },
    #[error("{file}:{line}: {message}")]
    Convert {
        file: String,
        line: u32,
        message: String,
    },
}

fn format_error(code: u8) -> String {
    format!("error:{code}")
}

fn describe_error(code: u8) -> &'static str {
    ErrorCode::from_number(code)
        .map(ErrorCode::description)
        .unwrap_or("an error code grbl 1.1h does not define")
}

fn describe_alarm(code: u8) -> &'static str {
    AlarmCode::from_number(code)
        .map(AlarmCode::description)
        .unwrap_or("an alarm code grbl 1.1h does not define")
}

pub type Result<T, E = Error> = std::result::Result<T, E>;
