//! Reading a part program line by line, as every subcommand does.
//!
//! A line ends at LF, at CR, or at CR LF (one line end): files from old Mac
//! tools and some CAM post-processors end lines with a bare CR, and taking
//! them as one line would run the whole file as a single block (`G0 X10\rM3`
//! would start the spindle before the move). kerfd's input splitter counts
//! line ends the same way (`docs/protocol.md`, "Framing").

use std::io::{self, BufRead, BufReader, Read};

use kerf_gcode::MAX_LINE_BYTES;

/// Reads lines of at most [`MAX_LINE_BYTES`] into a reused buffer, without
/// their line end; a longer line is skipped to its end and reported as too
/// long, so memory stays bounded whatever the input.
pub struct LineReader<R> {
    inner: BufReader<R>,
    /// Lines read so far (the number of the last one).
    pub line: u32,
    /// The last line ended with a CR: a LF right after it belongs to it.
    after_cr: bool,
}

/// What [`LineReader::next`] read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Line {
    Text,
    TooLong,
    Eof,
}

impl<R: Read> LineReader<R> {
    pub fn new(inner: R) -> Self {
        Self::with_capacity(8 * 1024, inner)
    }

    pub fn with_capacity(capacity: usize, inner: R) -> Self {
        Self {
            inner: BufReader::with_capacity(capacity, inner),
            line: 0,
            after_cr: false,
        }
    }

    /// The next line into `buf` (cleared first).
    pub fn next(&mut self, buf: &mut Vec<u8>) -> io::Result<Line> {
        buf.clear();
        let mut too_long = false;
        let mut any = false;
        loop {
            let chunk = self.inner.fill_buf()?;
            if chunk.is_empty() {
                break;
            }
            if self.after_cr {
                self.after_cr = false;
                if chunk[0] == b'\n' {
                    self.inner.consume(1);
                    continue;
                }
            }
            any = true;
            let (take, end) = match chunk.iter().position(|&b| b == b'\n' || b == b'\r') {
                Some(k) => (k, Some(chunk[k])),
                None => (chunk.len(), None),
            };
            if !too_long {
                if buf.len() + take > MAX_LINE_BYTES {
                    too_long = true;
                    buf.clear();
                } else {
                    buf.extend_from_slice(&chunk[..take]);
                }
            }
            match end {
                Some(b) => {
                    self.inner.consume(take + 1);
                    self.after_cr = b == b'\r';
                    break;
                }
                None => self.inner.consume(take),
            }
        }
        if !any {
            return Ok(Line::Eof);
        }
        self.line = self.line.saturating_add(1);
        Ok(if too_long { Line::TooLong } else { Line::Text })
    }
}

/// The lines of a whole text, split as [`LineReader`] splits them (for
/// programs read at once: `kerf send`). A line end at the very end makes no
/// empty last line.
pub fn split(text: &str) -> impl Iterator<Item = &str> {
    let mut rest = Some(text);
    std::iter::from_fn(move || {
        let r = rest?;
        if r.is_empty() {
            rest = None;
            return None;
        }
        match r.find(['\n', '\r']) {
            Some(k) => {
                let end = if r[k..].starts_with("\r\n") {
                    k + 2
                } else {
                    k + 1
                };
                rest = Some(&r[end..]);
                Some(&r[..k])
            }
            None => {
                rest = None;
                Some(r)
            }
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read_all(bytes: &[u8], capacity: usize) -> Vec<(Line, String)> {
        let mut r = LineReader::with_capacity(capacity, bytes);
        let mut buf = Vec::new();
        let mut out = Vec::new();
        loop {
            let l = r.next(&mut buf).unwrap();
            if l == Line::Eof {
                return out;
            }
            out.push((l, String::from_utf8_lossy(&buf).into_owned()));
        }
    }

    #[test]
    fn cr_lf_and_crlf_each_end_a_line() {
        let text = b"G0 X10\rM3\nG1 X1\r\nG1 X2\r\r\nM5";
        let expected = ["G0 X10", "M3", "G1 X1", "G1 X2", "", "M5"];
        // Every buffer size, so a CR LF split across two reads counts once.
        for capacity in 1..=text.len() + 1 {
            let lines = read_all(text, capacity);
            let got: Vec<&str> = lines.iter().map(|(_, s)| s.as_str()).collect();
            assert_eq!(got, expected, "buffer of {capacity} bytes");
        }
        let split: Vec<&str> = split(std::str::from_utf8(text).unwrap()).collect();
        assert_eq!(split, expected);
    }

    #[test]
    fn a_final_line_end_makes_no_empty_line() {
        for text in ["G0\n", "G0\r", "G0\r\n", "G0"] {
            let lines = read_all(text.as_bytes(), 2);
            assert_eq!(lines, vec![(Line::Text, "G0".to_string())], "{text:?}");
            assert_eq!(split(text).collect::<Vec<_>>(), vec!["G0"], "{text:?}");
        }
        assert!(read_all(b"", 4).is_empty());
        assert_eq!(split("").count(), 0);
    }

    #[test]
    fn a_long_line_is_skipped_to_its_end() {
        let mut text = vec![b'X'; MAX_LINE_BYTES + 1];
        text.extend_from_slice(b"\rG0\n");
        let lines = read_all(&text, 100);
        assert_eq!(lines[0].0, Line::TooLong);
        assert_eq!(lines[1], (Line::Text, "G0".to_string()));
        let mut fits = vec![b'X'; MAX_LINE_BYTES];
        fits.push(b'\r');
        assert_eq!(read_all(&fits, 100)[0].0, Line::Text);
    }
}
