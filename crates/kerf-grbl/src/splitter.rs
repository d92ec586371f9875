//! The server side of the wire: bytes in, realtime commands and complete
//! lines out.
//!
//! Realtime bytes (`?` `!` `~` 0x18 and grbl 1.1's 0x84..0xA1 set) are taken
//! out wherever they occur, even inside a line, and never count as line bytes.
//! Lines end at CR, LF or CRLF. A line that is too long, holds a NUL byte or is
//! not UTF-8 comes out as [`Input::BadLine`] with the `error:N` it earns, and
//! the splitter is at the start of the next line again: one bad line never
//! costs the stream its sync.
//!
//! Pure: no IO, no allocation per byte beyond the line being built. The daemon
//! feeds it whatever its socket read returned, in any chunking.

use crate::codes::ErrorCode;
use crate::realtime::Realtime;

/// Longest line kerf accepts by default, in bytes between the line ends (grbl
/// itself stops at 79 characters after stripping spaces and comments).
pub const KERF_MAX_LINE_BYTES: usize = 1024;

/// How the splitter reads the stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SplitMode {
    /// kerf's server: CRLF ends one line (a LF right after a CR is part of
    /// the same line end, so a sender that ends lines with CRLF gets one
    /// answer per line); bytes 0x80..0xFF that are not grbl commands stay in
    /// the line, where they must form UTF-8; NUL is refused.
    Kerf,
    /// grbl 1.1 exactly (`serial.c`, `protocol.c`): CR and LF each end a line
    /// (so CRLF is a line and an empty line, answered `ok` twice); every byte
    /// 0x80..0xFF is taken out of the stream, the unknown ones thrown away.
    Grbl,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SplitterConfig {
    pub mode: SplitMode,
    /// Lines with more bytes than this (line end excluded) are refused with
    /// `error:11`.
    pub max_line_bytes: usize,
}

impl Default for SplitterConfig {
    fn default() -> Self {
        Self {
            mode: SplitMode::Kerf,
            max_line_bytes: KERF_MAX_LINE_BYTES,
        }
    }
}

/// Why a line was refused before anything parsed it.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    #[error("line of {found} bytes is longer than the {max} bytes accepted")]
    TooLong { max: usize, found: usize },
    #[error("NUL byte at column {column}")]
    Nul { column: usize },
    #[error("byte {byte:#04x} at column {column} is not UTF-8")]
    InvalidUtf8 { column: usize, byte: u8 },
}

impl LineError {
    /// The `error:N` answered for the line: 11 (line overflow) for a long
    /// line; 1 (expected a command letter) for a NUL or a byte that is not
    /// UTF-8, the answer grbl gives for any character that cannot start a word.
    pub fn code(&self) -> ErrorCode {
        match self {
            LineError::TooLong { .. } => ErrorCode::Overflow,
            LineError::Nul { .. } | LineError::InvalidUtf8 { .. } => {
                ErrorCode::ExpectedCommandLetter
            }
        }
    }
}

/// One thing the splitter found in the stream.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Input {
    /// Act on it now; it never gets an `ok`.
    Realtime(Realtime),
    /// A complete line, without its line end. `wire_bytes` is what it took
    /// in the receive buffer: its bytes plus the line-end byte.
    Line { text: String, wire_bytes: usize },
    /// A line refused whole; answer `error:{error.code()}`.
    BadLine { error: LineError, wire_bytes: usize },
}

impl Input {
    /// Bytes of the receive buffer the input held (0 for realtime commands).
    pub fn wire_bytes(&self) -> usize {
        match self {
            Input::Realtime(_) => 0,
            Input::Line { wire_bytes, .. } | Input::BadLine { wire_bytes, .. } => *wire_bytes,
        }
    }
}

/// Splits a byte stream into realtime commands and lines. See the module
/// documentation.
#[derive(Debug, Clone)]
pub struct InputSplitter {
    config: SplitterConfig,
    /// Bytes of the line being built, up to `max_line_bytes`.
    line: Vec<u8>,
    /// Bytes the line being built has taken from the stream so far.
    partial_wire: usize,
    /// A LF now would end a CRLF pair (Kerf mode only).
    after_cr: bool,
    /// Bytes that were neither realtime nor part of a line: the LF of a CRLF
    /// pair, unknown high bytes in Grbl mode.
    discarded: u64,
}

impl Default for InputSplitter {
    fn default() -> Self {
        Self::new(SplitterConfig::default())
    }
}

impl InputSplitter {
    pub fn new(config: SplitterConfig) -> Self {
        Self {
            config,
            line: Vec::new(),
            partial_wire: 0,
            after_cr: false,
            discarded: 0,
        }
    }

    pub fn config(&self) -> SplitterConfig {
        self.config
    }

    /// Feeds bytes; appends what they complete to `out`, in stream order.
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<Input>) {
        for &b in bytes {
            self.feed_byte(b, out);
        }
    }

    /// Convenience for tests and one-shot use.
    pub fn split(&mut self, bytes: &[u8]) -> Vec<Input> {
        let mut out = Vec::new();
        self.feed(bytes, &mut out);
        out
    }

    fn feed_byte(&mut self, b: u8, out: &mut Vec<Input>) {
        if let Some(rt) = Realtime::from_byte(b) {
            out.push(Input::Realtime(rt));
            return;
        }
        let kerf = self.config.mode == SplitMode::Kerf;
        if b >= 0x80 && !kerf {
            self.discarded += 1;
            return;
        }
        match b {
            b'\n' if self.after_cr => {
                self.after_cr = false;
                self.discarded += 1;
            }
            b'\r' | b'\n' => {
                out.push(self.finish_line());
                self.after_cr = kerf && b == b'\r';
            }
            _ => {
                self.after_cr = false;
                self.partial_wire += 1;
                if self.line.len() < self.config.max_line_bytes {
                    self.line.push(b);
                }
            }
        }
    }

    fn finish_line(&mut self) -> Input {
        let found = self.partial_wire;
        let wire_bytes = found + 1;
        self.partial_wire = 0;
        let bytes = std::mem::take(&mut self.line);
        if found > self.config.max_line_bytes {
            return Input::BadLine {
                error: LineError::TooLong {
                    max: self.config.max_line_bytes,
                    found,
                },
                wire_bytes,
            };
        }
        if self.config.mode == SplitMode::Kerf
            && let Some(i) = bytes.iter().position(|&c| c == 0)
        {
            return Input::BadLine {
                error: LineError::Nul { column: i + 1 },
                wire_bytes,
            };
        }
        match String::from_utf8(bytes) {
            Ok(text) => Input::Line { text, wire_bytes },
            Err(e) => {
                let at = e.utf8_error().valid_up_to();
                let byte = e.as_bytes().get(at).copied().unwrap_or(0);
                Input::BadLine {
                    error: LineError::InvalidUtf8 {
                        column: at + 1,
                        byte,
                    },
                    wire_bytes,
                }
            }
        }
    }

    /// Bytes of the line not yet ended: they hold receive-buffer space.
    pub fn partial_line_bytes(&self) -> usize {
        self.partial_wire
    }

    /// Bytes that were neither realtime nor line bytes (see [`SplitMode`]).
    pub fn discarded_bytes(&self) -> u64 {
        self.discarded
    }

    /// Forgets the partial line (soft reset flushes grbl's receive buffer).
    pub fn clear(&mut self) {
        self.line.clear();
        self.partial_wire = 0;
        self.after_cr = false;
    }
}

/// Receive-buffer accounting for the `Bf:` field: bytes arrive with the
/// stream and leave when their line has been taken (answered).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RxBuffer {
    capacity: usize,
    used: usize,
}

impl RxBuffer {
    pub fn new(capacity: usize) -> Self {
        Self { capacity, used: 0 }
    }
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// Line bytes received (partial lines included).
    pub fn received(&mut self, bytes: usize) {
        self.used = self.used.saturating_add(bytes);
    }
    /// A line of `bytes` wire bytes was taken from the buffer.
    pub fn consumed(&mut self, bytes: usize) {
        self.used = self.used.saturating_sub(bytes);
    }
    pub fn used(&self) -> usize {
        self.used
    }
    /// Free bytes, as `Bf:` reports them (never below zero).
    pub fn free(&self) -> usize {
        self.capacity.saturating_sub(self.used)
    }
    pub fn clear(&mut self) {
        self.used = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(text: &str, wire_bytes: usize) -> Input {
        Input::Line {
            text: text.into(),
            wire_bytes,
        }
    }

    fn check(config: SplitterConfig, bytes: &[u8], expected: &[Input]) {
        let mut s = InputSplitter::new(config);
        assert_eq!(
            s.split(bytes),
            expected,
            "{:?}",
            String::from_utf8_lossy(bytes)
        );
        // The same stream fed one byte at a time gives the same inputs.
        let mut s = InputSplitter::new(config);
        let mut out = Vec::new();
        for b in bytes {
            s.feed(std::slice::from_ref(b), &mut out);
        }
        assert_eq!(out, expected);
    }

    fn kerf() -> SplitterConfig {
        SplitterConfig::default()
    }

    fn grbl() -> SplitterConfig {
        SplitterConfig {
            mode: SplitMode::Grbl,
            max_line_bytes: 4096,
        }
    }

    #[test]
    fn lines_end_at_cr_lf_and_crlf() {
        check(
            kerf(),
            b"G0 X1\nG1 Y2\rG2\r\n\n",
            &[
                line("G0 X1", 6),
                line("G1 Y2", 6),
                line("G2", 3),
                line("", 1),
            ],
        );
    }

    #[test]
    fn grbl_mode_answers_crlf_as_a_line_and_an_empty_line() {
        check(grbl(), b"G0\r\n", &[line("G0", 3), line("", 1)]);
    }

    #[test]
    fn realtime_bytes_inside_a_line_are_taken_out_and_not_counted() {
        check(
            kerf(),
            b"G1 ?X1!0~\x18 F\x91100\n",
            &[
                Input::Realtime(Realtime::StatusReport),
                Input::Realtime(Realtime::FeedHold),
                Input::Realtime(Realtime::CycleStart),
                Input::Realtime(Realtime::SoftReset),
                Input::Realtime(Realtime::FeedOvrCoarsePlus),
                line("G1 X10 F100", 12),
            ],
        );
    }

    #[test]
    fn a_realtime_byte_between_cr_and_lf_keeps_the_pair() {
        check(
            kerf(),
            b"G0\r?\nG1\n",
            &[
                line("G0", 3),
                Input::Realtime(Realtime::StatusReport),
                line("G1", 3),
            ],
        );
    }

    #[test]
    fn unknown_high_bytes_stay_in_kerf_lines_and_leave_grbl_lines() {
        check(kerf(), "(Fräser)\n".as_bytes(), &[line("(Fräser)", 10)]);
        check(grbl(), "(Fräser)\n".as_bytes(), &[line("(Frser)", 8)]);
    }

    #[test]
    fn invalid_utf8_is_error_1_and_the_next_line_is_intact() {
        check(
            kerf(),
            b"G0 X\xff1\nG1 X2\n",
            &[
                Input::BadLine {
                    error: LineError::InvalidUtf8 {
                        column: 5,
                        byte: 0xff,
                    },
                    wire_bytes: 7,
                },
                line("G1 X2", 6),
            ],
        );
        assert_eq!(
            LineError::InvalidUtf8 {
                column: 1,
                byte: 0xff
            }
            .code()
            .number(),
            1
        );
    }

    #[test]
    fn nul_is_error_1_and_the_next_line_is_intact() {
        check(
            kerf(),
            b"G0\0X1\nG1\n",
            &[
                Input::BadLine {
                    error: LineError::Nul { column: 3 },
                    wire_bytes: 6,
                },
                line("G1", 3),
            ],
        );
    }

    #[test]
    fn over_long_line_is_error_11_and_keeps_sync() {
        let config = SplitterConfig {
            mode: SplitMode::Kerf,
            max_line_bytes: 8,
        };
        check(
            config,
            b"G1 X123456789\nG0\n",
            &[
                Input::BadLine {
                    error: LineError::TooLong { max: 8, found: 13 },
                    wire_bytes: 14,
                },
                line("G0", 3),
            ],
        );
        assert_eq!(LineError::TooLong { max: 8, found: 9 }.code().number(), 11);
    }

    #[test]
    fn kerf_accepts_lines_of_256_characters_and_more() {
        let long = format!("G1 X1 ({})", "a".repeat(300));
        let mut s = InputSplitter::default();
        let out = s.split(format!("{long}\n").as_bytes());
        assert_eq!(out, vec![line(&long, long.len() + 1)]);
    }

    #[test]
    fn partial_lines_hold_buffer_bytes() {
        let mut s = InputSplitter::default();
        assert!(s.split(b"G1 X").is_empty());
        assert_eq!(s.partial_line_bytes(), 4);
        s.split(b"1\n");
        assert_eq!(s.partial_line_bytes(), 0);
    }

    #[test]
    fn rx_buffer_reports_free_bytes() {
        let mut rx = RxBuffer::new(128);
        rx.received(100);
        assert_eq!(rx.free(), 28);
        rx.received(50);
        assert_eq!(rx.free(), 0);
        rx.consumed(150);
        assert_eq!(rx.free(), 128);
        rx.consumed(5);
        assert_eq!(rx.used(), 0);
    }
}
