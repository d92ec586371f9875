//! The client side: what a grbl board says, and grbl's character-counting
//! streaming protocol (`interface.md`, `stream.py`).
//!
//! [`Streamer`] keeps the sum of the lengths of the lines sent and not yet
//! answered at or below the board's receive buffer, matches every `ok` /
//! `error:N` to its line in order, and tells what may be sent next. It does no
//! IO: [`crate::link`] drives it over a serial port or a socket.

use std::collections::VecDeque;

use crate::codes::{AlarmCode, ErrorCode};
use crate::error::Error;
use crate::status::StatusReport;

/// One line a grbl board sent, classified.
#[derive(Debug, Clone, PartialEq)]
pub enum BoardMessage {
    /// `ok`: answers the oldest unanswered line.
    Ok,
    /// `error:N`: answers the oldest unanswered line. The number is kept raw
    /// (boards other than grbl 1.1h have more codes).
    Error(u8),
    /// `ALARM:N`
    Alarm(u8),
    /// `<...>`
    Status(Box<StatusReport>),
    /// `Grbl 1.1h ['$' for help]`: the board has (re)started.
    Welcome { version: String },
    /// `[MSG:...]`
    Message(String),
    /// `[GC:...]`, `[VER:...]`, `[G54:...]`, ...: `[TAG:body]`.
    Feedback { tag: String, body: String },
    /// `$N=value` from `$$`.
    Setting { id: u16, value: String },
    /// `>line:ok` after a startup line.
    StartupLine(String),
    /// Anything else (an empty line, noise).
    Other(String),
}

impl BoardMessage {
    /// Classifies one line (its line end may be present). Never fails.
    pub fn parse(line: &str) -> Self {
        let line = line.trim_end_matches(['\r', '\n']);
        if line == "ok" {
            return BoardMessage::Ok;
        }
        if let Some(Ok(n)) = line.strip_prefix("error:").map(|n| n.trim().parse::<u8>()) {
            return BoardMessage::Error(n);
        }
        if let Some(Ok(n)) = line.strip_prefix("ALARM:").map(|n| n.trim().parse::<u8>()) {
            return BoardMessage::Alarm(n);
        }
        if line.starts_with('<') {
            if let Ok(r) = StatusReport::parse(line) {
                return BoardMessage::Status(Box::new(r));
            }
            return BoardMessage::Other(line.into());
        }
        if let Some(rest) = line.strip_prefix("Grbl ") {
            let version = rest.split_whitespace().next().unwrap_or("").to_string();
            return BoardMessage::Welcome { version };
        }
        if let Some(inner) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            let (tag, body) = inner.split_once(':').unwrap_or((inner, ""));
            if tag == "MSG" {
                return BoardMessage::Message(body.into());
            }
            return BoardMessage::Feedback {
                tag: tag.into(),
                body: body.into(),
            };
        }
        if let Some((id, value)) = line.strip_prefix('$').and_then(|r| r.split_once('='))
            && let Ok(id) = id.parse::<u16>()
        {
            return BoardMessage::Setting {
                id,
                value: value.into(),
            };
        }
        if let Some(rest) = line.strip_prefix('>') {
            return BoardMessage::StartupLine(rest.into());
        }
        BoardMessage::Other(line.into())
    }

    /// True for `ok` and `error:N`, the responses character counting counts.
    pub fn is_response(&self) -> bool {
        matches!(self, BoardMessage::Ok | BoardMessage::Error(_))
    }

    /// The grbl error code, when the number is one of grbl 1.1's.
    pub fn error_code(&self) -> Option<ErrorCode> {
        match self {
            BoardMessage::Error(n) => ErrorCode::from_number(*n),
            _ => None,
        }
    }

    pub fn alarm_code(&self) -> Option<AlarmCode> {
        match self {
            BoardMessage::Alarm(n) => AlarmCode::from_number(*n),
            _ => None,
        }
    }
}

/// Splits the board's byte stream into lines (grbl ends them with CR LF).
#[derive(Debug, Clone, Default)]
pub struct LineReader {
    partial: Vec<u8>,
}

/// Longest line kept from a board; anything longer is cut (a board never
/// sends one, noise might).
pub const MAX_BOARD_LINE: usize = 4096;

impl LineReader {
    /// Feeds bytes, appending complete non-empty lines (lossy UTF-8) to `out`.
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<String>) {
        for &b in bytes {
            if b == b'\n' || b == b'\r' {
                if !self.partial.is_empty() {
                    out.push(String::from_utf8_lossy(&self.partial).into_owned());
                    self.partial.clear();
                }
            } else if self.partial.len() < MAX_BOARD_LINE {
                self.partial.push(b);
            }
        }
    }
}

/// A line the streamer sent and the answer it got.
#[derive(Debug, Clone, PartialEq)]
pub struct Answered<T> {
    pub tag: T,
    /// `Ok(())` for `ok`, `Err(n)` for `error:n`.
    pub result: Result<(), u8>,
}

/// Character counting over a queue of lines, each with a tag (the caller's:
/// a source line number, an index).
#[derive(Debug, Clone)]
pub struct Streamer<T> {
    /// The board's receive buffer, bytes (grbl: 128).
    capacity: usize,
    /// Lines not yet sent, with the line end already appended.
    pending: VecDeque<(Vec<u8>, T)>,
    /// Lines sent and not yet answered: (bytes, tag).
    in_flight: VecDeque<(usize, T)>,
    /// Sum of `in_flight` bytes.
    in_flight_bytes: usize,
    /// Highest `in_flight_bytes` seen.
    peak_bytes: usize,
    sent_lines: usize,
    answered_lines: usize,
    /// Send a line longer than the buffer when nothing is in flight.
    allow_oversize: bool,
}

impl<T: Clone> Streamer<T> {
    /// `capacity` is the board's receive buffer in bytes.
    pub fn new(capacity: usize) -> Self {
        Self {
            capacity,
            pending: VecDeque::new(),
            in_flight: VecDeque::new(),
            in_flight_bytes: 0,
            peak_bytes: 0,
            sent_lines: 0,
            answered_lines: 0,
            allow_oversize: false,
        }
    }

    /// Lets a line longer than the buffer go out alone, once everything
    /// before it has been answered (what most senders do; kerfd accepts it).
    /// Off by default: against a real grbl it could overflow the buffer.
    pub fn allow_oversize_lines(mut self, allow: bool) -> Self {
        self.allow_oversize = allow;
        self
    }

    /// Queues a line (without line end; `\n` is appended).
    pub fn push(&mut self, line: &str, tag: T) {
        let mut bytes = Vec::with_capacity(line.len() + 1);
        bytes.extend_from_slice(line.as_bytes());
        bytes.push(b'\n');
        self.pending.push_back((bytes, tag));
    }

    /// The next line to write, if it fits now. Call [`Streamer::sent`] after
    /// writing it. An oversize line is an error unless allowed.
    pub fn next_to_send(&self) -> Result<Option<&[u8]>, Error> {
        let Some((bytes, _)) = self.pending.front() else {
            return Ok(None);
        };
        let n = bytes.len();
        if n > self.capacity {
            if !self.allow_oversize {
                return Err(Error::LineTooLong {
                    index: self.sent_lines,
                    bytes: n,
                    capacity: self.capacity,
                });
            }
            return Ok(self.in_flight.is_empty().then_some(bytes.as_slice()));
        }
        Ok((self.in_flight_bytes + n <= self.capacity).then_some(bytes.as_slice()))
    }

    /// The line from [`Streamer::next_to_send`] has been written.
    pub fn sent(&mut self) {
        if let Some((bytes, tag)) = self.pending.pop_front() {
            self.in_flight_bytes += bytes.len();
            self.peak_bytes = self.peak_bytes.max(self.in_flight_bytes);
            self.in_flight.push_back((bytes.len(), tag));
            self.sent_lines += 1;
        }
    }

    /// Feeds one board message; returns the line it answered, if it was a
    /// response.
    pub fn on_message(&mut self, msg: &BoardMessage) -> Result<Option<Answered<T>>, Error> {
        let result = match msg {
            BoardMessage::Ok => Ok(()),
            BoardMessage::Error(n) => Err(*n),
            _ => return Ok(None),
        };
        let Some((bytes, tag)) = self.in_flight.pop_front() else {
            return Err(Error::UnexpectedResponse(match msg {
                BoardMessage::Ok => "ok".into(),
                _ => "error".into(),
            }));
        };
        self.in_flight_bytes -= bytes;
        self.answered_lines += 1;
        Ok(Some(Answered { tag, result }))
    }

    /// The tag of the line [`Streamer::next_to_send`] returns.
    pub fn pending_tag(&self) -> Option<&T> {
        self.pending.front().map(|(_, t)| t)
    }

    /// Forgets everything in flight and pending (after a board reset).
    pub fn clear(&mut self) {
        self.pending.clear();
        self.in_flight.clear();
        self.in_flight_bytes = 0;
    }

    /// Tags of lines sent and not yet answered, oldest first.
    pub fn in_flight(&self) -> impl Iterator<Item = &T> {
        self.in_flight.iter().map(|(_, t)| t)
    }

    pub fn in_flight_bytes(&self) -> usize {
        self.in_flight_bytes
    }
    pub fn peak_in_flight_bytes(&self) -> usize {
        self.peak_bytes
    }
    pub fn pending_lines(&self) -> usize {
        self.pending.len()
    }
    pub fn sent_lines(&self) -> usize {
        self.sent_lines
    }
    pub fn answered_lines(&self) -> usize {
        self.answered_lines
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Nothing pending and nothing in flight.
    pub fn is_done(&self) -> bool {
        self.pending.is_empty() && self.in_flight.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn board_lines_are_classified() {
        use BoardMessage as M;
        assert_eq!(M::parse("ok\r\n"), M::Ok);
        assert_eq!(M::parse("error:20"), M::Error(20));
        assert_eq!(M::parse("error:x"), M::Other("error:x".into()));
        assert_eq!(M::parse("ALARM:3"), M::Alarm(3));
        assert_eq!(
            M::parse("Grbl 1.1h ['$' for help]"),
            M::Welcome {
                version: "1.1h".into()
            }
        );
        assert_eq!(
            M::parse("[MSG:Caution: Unlocked]"),
            M::Message("Caution: Unlocked".into())
        );
        assert_eq!(
            M::parse("[GC:G0 G54]"),
            M::Feedback {
                tag: "GC".into(),
                body: "G0 G54".into()
            }
        );
        assert_eq!(
            M::parse("$110=500.000"),
            M::Setting {
                id: 110,
                value: "500.000".into()
            }
        );
        assert_eq!(M::parse(">G54:ok"), M::StartupLine("G54:ok".into()));
        assert!(matches!(
            M::parse("<Idle|MPos:0.000,0.000,0.000|FS:0,0>"),
            M::Status(_)
        ));
        assert_eq!(M::parse("<broken"), M::Other("<broken".into()));
        assert!(M::Ok.is_response() && M::Error(1).is_response() && !M::Alarm(1).is_response());
    }

    #[test]
    fn line_reader_splits_crlf_and_keeps_partial_lines() {
        let mut r = LineReader::default();
        let mut out = Vec::new();
        r.feed(b"ok\r\nerr", &mut out);
        r.feed(b"or:1\r\n\r\n", &mut out);
        assert_eq!(out, ["ok", "error:1"]);
    }

    #[test]
    fn character_counting_follows_the_interface_example() {
        // interface.md: lines of 25, 40, 31, 58 and 20 characters (line end
        // included) against 128 bytes.
        let mut s = Streamer::new(128);
        for (i, n) in [25, 40, 31, 58, 20].into_iter().enumerate() {
            s.push(&"x".repeat(n - 1), i);
        }
        let mut sent = Vec::new();
        let pump = |s: &mut Streamer<usize>, sent: &mut Vec<usize>| {
            while s.next_to_send().unwrap().is_some() {
                sent.push(s.in_flight_bytes());
                s.sent();
            }
        };
        pump(&mut s, &mut sent);
        assert_eq!(s.in_flight_bytes(), 96);
        assert_eq!(
            s.on_message(&BoardMessage::Ok).unwrap(),
            Some(Answered {
                tag: 0,
                result: Ok(())
            })
        );
        pump(&mut s, &mut sent);
        assert_eq!(s.in_flight_bytes(), 71, "58 does not fit beside 71");
        s.on_message(&BoardMessage::Ok).unwrap();
        pump(&mut s, &mut sent);
        assert_eq!(s.in_flight_bytes(), 31 + 58 + 20);
        assert_eq!(
            s.on_message(&BoardMessage::Error(20)).unwrap(),
            Some(Answered {
                tag: 2,
                result: Err(20)
            })
        );
        assert!(
            s.on_message(&BoardMessage::Message("x".into()))
                .unwrap()
                .is_none()
        );
        s.on_message(&BoardMessage::Ok).unwrap();
        s.on_message(&BoardMessage::Ok).unwrap();
        assert!(s.is_done());
        assert!(s.peak_in_flight_bytes() <= 128);
        assert!(s.on_message(&BoardMessage::Ok).is_err());
    }

    #[test]
    fn oversize_lines_are_refused_or_sent_alone() {
        let mut s = Streamer::new(16);
        s.push("short", 0);
        s.push(&"y".repeat(40), 1);
        assert!(s.next_to_send().unwrap().is_some());
        s.sent();
        assert!(s.next_to_send().is_err());
        let mut s = s.allow_oversize_lines(true);
        assert!(s.next_to_send().unwrap().is_none());
        s.on_message(&BoardMessage::Ok).unwrap();
        assert!(s.next_to_send().unwrap().is_some());
    }
}
