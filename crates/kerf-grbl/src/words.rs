//! grbl's word reader (`gcode.c`): a pre-parsed line is a sequence of
//! `letter value` words; a non-letter where a letter belongs is `error:1`, a
//! letter without a number `error:2`.

use crate::codes::ErrorCode;
use crate::number::{MM_PER_INCH, read_float};

/// One word of a pre-parsed line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Word {
    pub letter: u8,
    pub value: f64,
}

/// Reads every word of a pre-parsed (upper-case, no spaces) line.
pub fn words(pre: &str) -> Result<Vec<Word>, ErrorCode> {
    let b = pre.as_bytes();
    let mut i = 0;
    let mut out = Vec::new();
    while i < b.len() {
        let letter = b[i];
        if !letter.is_ascii_uppercase() {
            return Err(ErrorCode::ExpectedCommandLetter);
        }
        i += 1;
        let (value, used) = read_float(&b[i..]).ok_or(ErrorCode::BadNumberFormat)?;
        i += used;
        out.push(Word { letter, value });
    }
    Ok(out)
}

/// A G or M number as grbl splits it: integer part and the mantissa in
/// hundredths (G38.2 is (38, 20)).
pub fn code_parts(value: f64) -> (i64, i64) {
    let int = value.trunc();
    (int as i64, ((value - int) * 100.0).round() as i64)
}

/// A `$J=` line read by grbl's jog rules: only G20/G21, G90/G91, G53, X Y Z
/// and a required positive F; at least one axis. Lengths are in mm, the feed
/// in mm/min.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Jog {
    pub axes_mm: [Option<f64>; 3],
    pub incremental: bool,
    /// G53: the targets are machine coordinates.
    pub machine: bool,
    pub feed_mm_min: f64,
}

impl Jog {
    /// Reads the words of a `$J=` line (without the `$J=`); `inches` and
    /// `incremental` are the parser's modes, which the line may override for
    /// itself.
    pub fn parse(text: &str, inches: bool, incremental: bool) -> Result<Self, ErrorCode> {
        let mut inches = inches;
        let mut incremental = incremental;
        let mut machine = false;
        let mut axes = [None; 3];
        let mut feed = None;
        for w in &words(text)? {
            match (w.letter, code_parts(w.value)) {
                (b'G', (20, 0)) => inches = true,
                (b'G', (21, 0)) => inches = false,
                (b'G', (90, 0)) => incremental = false,
                (b'G', (91, 0)) => incremental = true,
                (b'G', (53, 0)) => machine = true,
                (b'X', _) => axes[0] = Some(w.value),
                (b'Y', _) => axes[1] = Some(w.value),
                (b'Z', _) => axes[2] = Some(w.value),
                (b'F', _) => feed = Some(w.value),
                _ => return Err(ErrorCode::InvalidJogCommand),
            }
        }
        let unit = if inches { MM_PER_INCH } else { 1.0 };
        let feed = feed.ok_or(ErrorCode::UndefinedFeedRate)?;
        if feed.is_nan() || feed <= 0.0 {
            return Err(ErrorCode::UndefinedFeedRate);
        }
        if axes.iter().all(Option::is_none) {
            return Err(ErrorCode::NoAxisWords);
        }
        Ok(Self {
            axes_mm: axes.map(|a| a.map(|v| v * unit)),
            incremental,
            machine,
            feed_mm_min: feed * unit,
        })
    }

    /// The target in machine coordinates from `start` (machine coordinates)
    /// with the work coordinate offset `wco` (work = machine - wco).
    pub fn target(&self, start: [f64; 3], wco: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| match self.axes_mm[i] {
            None => start[i],
            Some(v) if self.incremental => start[i] + v,
            Some(v) if self.machine => v,
            Some(v) => v + wco[i],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_are_letter_value_pairs() {
        let w = words("G1X-1.5F300").unwrap();
        assert_eq!(w.len(), 3);
        assert_eq!((w[1].letter, w[1].value), (b'X', -1.5));
        assert_eq!(words("G1X"), Err(ErrorCode::BadNumberFormat));
        assert_eq!(words("1X2"), Err(ErrorCode::ExpectedCommandLetter));
        assert_eq!(words("G1#"), Err(ErrorCode::ExpectedCommandLetter));
        assert_eq!(code_parts(38.2), (38, 20));
        assert_eq!(code_parts(6.2), (6, 20));
        assert_eq!(code_parts(91.1), (91, 10));
    }

    #[test]
    fn jog_words_follow_grbls_rules() {
        let j = Jog::parse("G20G91X1F10", false, false).unwrap();
        assert_eq!(j.axes_mm, [Some(25.4), None, None]);
        assert_eq!(j.feed_mm_min, 254.0);
        assert_eq!(j.target([1.0, 2.0, 3.0], [5.0; 3]), [26.4, 2.0, 3.0]);
        let work = Jog::parse("X1Z-2F100", false, false).unwrap();
        assert_eq!(work.target([0.0; 3], [5.0, 5.0, 5.0]), [6.0, 0.0, 3.0]);
        let machine = Jog::parse("G53X1F100", false, false).unwrap();
        assert_eq!(machine.target([0.0; 3], [5.0; 3]), [1.0, 0.0, 0.0]);
        assert_eq!(
            Jog::parse("X1", false, false),
            Err(ErrorCode::UndefinedFeedRate)
        );
        assert_eq!(
            Jog::parse("X1F0", false, false),
            Err(ErrorCode::UndefinedFeedRate)
        );
        assert_eq!(
            Jog::parse("F100", false, false),
            Err(ErrorCode::NoAxisWords)
        );
        assert_eq!(
            Jog::parse("G1X1F100", false, false),
            Err(ErrorCode::InvalidJogCommand)
        );
    }
}
