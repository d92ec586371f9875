//! grbl's word reader (`gcode.c`): a pre-parsed line is a sequence of
//! `letter value` words; a non-letter where a letter belongs is `error:1`, a
//! letter without a number `error:2`.

use crate::codes::ErrorCode;
use crate::number::read_float;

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
}
