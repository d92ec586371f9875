//! The parser (nom 8): one line of text in, one [`Block`] out.
//!
//! Grammar of a line (RS274NGC, Fanuc and LinuxCNC as CAM systems write them):
//!
//! ```text
//! line      = ws [ "/" ] ws ( "%" rest | "O" number rest | [ "N" number ] item* ) [ checksum ]
//! item      = word | paren_comment | semicolon_comment
//! word      = letter ws number            (letter: A..Z but N O, any case)
//! number    = [ "+" | "-" ] ws digits-with-optional-point   (spaces and tabs allowed anywhere)
//! paren_comment = "(" text-without-parens ")"
//! semicolon_comment = ";" rest-of-line
//! checksum  = "*" ws digits ws [ semicolon_comment ]   (XOR of the line's bytes before '*')
//! rest      = ( ws | paren_comment | semicolon_comment )*
//! ```
//!
//! Whitespace is allowed inside a word, as RS274NGC allows it: `X - 1 . 5` is
//! `X-1.5` and `G0 1` is `G01`. Numbers are correctly rounded to f64.

use nom::IResult;
use nom::bytes::complete::take_till;

use crate::block::{Block, CommentKind, checksum};
use crate::error::{Error, ErrorKind};

/// Longest line the parser accepts (LinuxCNC's limit is 256; CAM comments run long).
pub const MAX_LINE_BYTES: usize = 64 * 1024;

/// Largest magnitude of a number (above it f64 integers lose unit precision).
pub const MAX_MAGNITUDE: f64 = 1e15;

/// A parse failure at the input that remained when it happened.
#[derive(Debug)]
struct Fail {
    remaining: usize,
    kind: ErrorKind,
}

impl<'a> nom::error::ParseError<&'a [u8]> for Fail {
    fn from_error_kind(input: &'a [u8], _: nom::error::ErrorKind) -> Self {
        Fail {
            remaining: input.len(),
            kind: unexpected(input),
        }
    }
    fn append(_: &'a [u8], _: nom::error::ErrorKind, other: Self) -> Self {
        other
    }
}

type PResult<'a, T> = IResult<&'a [u8], T, Fail>;

fn fail<T>(at: &[u8], kind: ErrorKind) -> PResult<'_, T> {
    Err(nom::Err::Failure(Fail {
        remaining: at.len(),
        kind,
    }))
}

fn unexpected(at: &[u8]) -> ErrorKind {
    let head = &at[..at.len().min(4)];
    let found = match std::str::from_utf8(head) {
        Ok(s) => s.chars().next().unwrap_or('\u{FFFD}'),
        Err(e) => std::str::from_utf8(&head[..e.valid_up_to()])
            .ok()
            .and_then(|s| s.chars().next())
            .unwrap_or('\u{FFFD}'),
    };
    ErrorKind::UnexpectedChar { found }
}

fn is_ws(b: u8) -> bool {
    b == b' ' || b == b'\t' || b == b'\r'
}

fn ws(i: &[u8]) -> &[u8] {
    let n = i.iter().take_while(|&&b| is_ws(b)).count();
    &i[n..]
}

const POW10: [f64; 23] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22,
];

/// `number = [sign] ws digits [ "." digits ]`, whitespace allowed anywhere.
///
/// Fast path (Clinger): when the digits form an integer m <= 2^53 and at most
/// 22 of them follow the point, m / 10^f is one correctly rounded division of
/// two exact doubles. Otherwise the digits go to `str::parse::<f64>`, which is
/// correctly rounded too.
fn number(letter: char) -> impl Fn(&[u8]) -> PResult<'_, f64> {
    move |input: &[u8]| {
        let mut i = ws(input);
        let mut negative = false;
        if let Some(&s @ (b'+' | b'-')) = i.first() {
            negative = s == b'-';
            i = ws(&i[1..]);
        }
        let mut mantissa: u64 = 0;
        let mut exact = true;
        let mut digits = 0usize;
        let mut frac_digits = 0usize;
        let mut point = false;
        let mut end = 0;
        for (k, &b) in i.iter().enumerate() {
            match b {
                b'0'..=b'9' => {
                    digits += 1;
                    if point {
                        frac_digits += 1;
                    }
                    if exact {
                        mantissa = mantissa * 10 + u64::from(b - b'0');
                        exact = mantissa <= (1u64 << 53);
                    }
                }
                b'.' if !point => point = true,
                b' ' | b'\t' => {}
                _ => break,
            }
            end = k + 1;
        }
        if digits == 0 {
            return fail(input, ErrorKind::ExpectedNumber { letter });
        }
        let (body, rest) = i.split_at(end);
        let magnitude = if exact && frac_digits < POW10.len() {
            mantissa as f64 / POW10[frac_digits]
        } else {
            slow_number(body)
        };
        if !magnitude.is_finite() || magnitude >= MAX_MAGNITUDE {
            return fail(input, ErrorKind::NumberOutOfRange { letter });
        }
        Ok((rest, if negative { -magnitude } else { magnitude }))
    }
}

/// An unsigned number without white space (`12`, `1.5`, `.5`, `1.`) at the
/// start of `i`: its correctly rounded value and its length in bytes. The
/// language layer reads numbers inside expressions with it.
pub(crate) fn scan_number(i: &[u8]) -> Option<(f64, usize)> {
    let mut mantissa: u64 = 0;
    let mut exact = true;
    let mut digits = 0usize;
    let mut frac_digits = 0usize;
    let mut point = false;
    let mut end = 0;
    for &b in i {
        match b {
            b'0'..=b'9' => {
                digits += 1;
                if point {
                    frac_digits += 1;
                }
                if exact {
                    mantissa = mantissa * 10 + u64::from(b - b'0');
                    exact = mantissa <= (1u64 << 53);
                }
            }
            b'.' if !point => point = true,
            _ => break,
        }
        end += 1;
    }
    if digits == 0 {
        return None;
    }
    let value = if exact && frac_digits < POW10.len() {
        mantissa as f64 / POW10[frac_digits]
    } else {
        slow_number(&i[..end])
    };
    Some((value, end))
}

/// The digits and point of `body` (no sign, no spaces) through the standard
/// library's correctly rounded parser.
fn slow_number(body: &[u8]) -> f64 {
    let mut text = String::with_capacity(body.len() + 1);
    for &b in body {
        if b.is_ascii_digit() || b == b'.' {
            text.push(b as char);
        }
    }
    if text.starts_with('.') {
        text.insert(0, '0');
    }
    if text.ends_with('.') {
        text.pop();
    }
    text.parse::<f64>().unwrap_or(f64::INFINITY)
}

/// `"(" text ")"`: returns the text.
fn paren_comment(input: &[u8]) -> PResult<'_, &str> {
    let i = &input[1..];
    let (rest, text) = take_till(|b| b == b'(' || b == b')')(i)?;
    match rest.first() {
        Some(b')') => match std::str::from_utf8(text) {
            Ok(t) => Ok((&rest[1..], t)),
            Err(_) => fail(input, ErrorKind::CommentNotUtf8),
        },
        Some(_) => fail(rest, ErrorKind::NestedComment),
        // Not closed before the end of the line: the comment runs to the end
        // (grbl accepts it, and senders send such lines).
        None => match std::str::from_utf8(text) {
            Ok(t) => Ok((rest, t)),
            Err(_) => fail(input, ErrorKind::CommentNotUtf8),
        },
    }
}

/// `";" rest-of-line`: returns the text after `;`.
fn semicolon_comment(input: &[u8]) -> PResult<'_, &str> {
    match std::str::from_utf8(&input[1..]) {
        Ok(t) => Ok((&[], t)),
        Err(_) => fail(input, ErrorKind::CommentNotUtf8),
    }
}

/// A whole number for N and O.
fn whole(letter: char, input: &[u8]) -> Result<(&[u8], u32), Fail> {
    let (rest, value) = number(letter)(input).map_err(nom_fail)?;
    if value < 0.0 || value.fract() != 0.0 || value > f64::from(u32::MAX) {
        return Err(Fail {
            remaining: input.len() + 1,
            kind: ErrorKind::BadLineNumber,
        });
    }
    Ok((rest, value as u32))
}

fn nom_fail(e: nom::Err<Fail>) -> Fail {
    match e {
        nom::Err::Error(f) | nom::Err::Failure(f) => f,
        nom::Err::Incomplete(_) => Fail {
            remaining: 0,
            kind: ErrorKind::UnclosedComment,
        },
    }
}

/// Parses one line (without its line terminator) into `block`, reusing its
/// buffers. `line` is the 1-based source line stored in the block and errors.
pub fn parse_line_into(line: u32, text: &[u8], block: &mut Block) -> Result<(), Error> {
    block.clear(line);
    let at = |remaining: usize| (text.len() - remaining.min(text.len()) + 1) as u32;
    if text.len() > MAX_LINE_BYTES {
        return Err(Error::new(
            line,
            1,
            ErrorKind::LineTooLong {
                max: MAX_LINE_BYTES,
            },
        ));
    }
    parse_items(text, block).map_err(|f| Error::new(line, at(f.remaining), f.kind))
}

/// What may follow on the line.
#[derive(Clone, Copy, PartialEq)]
enum Expect {
    /// N, O, words, comments.
    Anything,
    /// Comments only (after `%` or `O`).
    CommentsOnly(ErrorKind2),
}

#[derive(Clone, Copy, PartialEq)]
enum ErrorKind2 {
    Percent,
    OWord,
}

fn parse_items(text: &[u8], block: &mut Block) -> Result<(), Fail> {
    let column = |rest: &[u8]| (text.len() - rest.len() + 1) as u32;
    let mut i = ws(text);
    if let Some(b'/') = i.first() {
        block.block_delete = true;
        i = ws(&i[1..]);
    }
    let mut expect = Expect::Anything;
    if let Some(b'%') = i.first() {
        block.percent = true;
        expect = Expect::CommentsOnly(ErrorKind2::Percent);
        i = &i[1..];
    }
    let mut first_item = true;
    loop {
        i = ws(i);
        let Some(&b) = i.first() else { return Ok(()) };
        match b {
            b'(' => {
                let (rest, t) = paren_comment(i).map_err(nom_fail)?;
                block.push_comment(CommentKind::Paren, t, column(i));
                i = rest;
            }
            b';' => {
                let (_, t) = semicolon_comment(i).map_err(nom_fail)?;
                block.push_comment(CommentKind::Semicolon, t, column(i));
                return Ok(());
            }
            b'*' => return parse_checksum(text, i, block),
            b'#' => {
                return Err(Fail {
                    remaining: i.len(),
                    kind: ErrorKind::ParametersUnsupported,
                });
            }
            b'[' => {
                return Err(Fail {
                    remaining: i.len(),
                    kind: ErrorKind::ExpressionsUnsupported,
                });
            }
            b'a'..=b'z' | b'A'..=b'Z' => {
                if let Expect::CommentsOnly(why) = expect {
                    let kind = match why {
                        ErrorKind2::Percent => ErrorKind::PercentNotAlone,
                        ErrorKind2::OWord => ErrorKind::OWordUnsupported,
                    };
                    return Err(Fail {
                        remaining: i.len(),
                        kind,
                    });
                }
                let letter = b.to_ascii_uppercase() as char;
                let col = column(i);
                let after = &i[1..];
                match letter {
                    'N' => {
                        if !first_item {
                            return Err(Fail {
                                remaining: i.len(),
                                kind: ErrorKind::BadLineNumber,
                            });
                        }
                        let (rest, n) = whole('N', after)?;
                        block.line_number = Some(n);
                        i = rest;
                    }
                    'O' => {
                        let starts_number =
                            matches!(ws(after).first(), Some(b'0'..=b'9' | b'.' | b'+' | b'-'));
                        if !first_item || !starts_number {
                            return Err(Fail {
                                remaining: i.len(),
                                kind: ErrorKind::OWordUnsupported,
                            });
                        }
                        let (rest, n) = whole('O', after).map_err(|_| Fail {
                            remaining: i.len(),
                            kind: ErrorKind::OWordUnsupported,
                        })?;
                        block.program_number = Some(n);
                        expect = Expect::CommentsOnly(ErrorKind2::OWord);
                        i = rest;
                    }
                    _ => {
                        let rest_after_ws = ws(after);
                        if let Some(&c @ (b'#' | b'[')) = rest_after_ws.first() {
                            let kind = if c == b'#' {
                                ErrorKind::ParametersUnsupported
                            } else {
                                ErrorKind::ExpressionsUnsupported
                            };
                            return Err(Fail {
                                remaining: rest_after_ws.len(),
                                kind,
                            });
                        }
                        let (rest, value) =
                            number(letter)(after).map_err(nom_fail).map_err(|mut f| {
                                if matches!(f.kind, ErrorKind::ExpectedNumber { .. }) {
                                    f.remaining = after.len();
                                }
                                f
                            })?;
                        block.push_word(letter, value, col);
                        i = rest;
                    }
                }
            }
            _ => {
                return Err(Fail {
                    remaining: i.len(),
                    kind: unexpected(i),
                });
            }
        }
        first_item = false;
    }
}

/// `"*" digits`, then only whitespace or a `;` comment.
fn parse_checksum(text: &[u8], star: &[u8], block: &mut Block) -> Result<(), Fail> {
    let malformed = Fail {
        remaining: star.len(),
        kind: ErrorKind::MalformedChecksum,
    };
    let after = ws(&star[1..]);
    let n = after.iter().take_while(|b| b.is_ascii_digit()).count();
    if n == 0 || n > 3 {
        return Err(malformed);
    }
    let given: u32 = after[..n]
        .iter()
        .fold(0, |acc, &d| acc * 10 + u32::from(d - b'0'));
    let rest = ws(&after[n..]);
    match rest.first() {
        None => {}
        Some(b';') => {
            let (_, t) = semicolon_comment(rest).map_err(nom_fail)?;
            let col = (text.len() - rest.len() + 1) as u32;
            block.push_comment(CommentKind::Semicolon, t, col);
        }
        Some(_) => return Err(malformed),
    }
    if given > 255 {
        return Err(malformed);
    }
    let computed = checksum(&text[..text.len() - star.len()]);
    if given != u32::from(computed) {
        return Err(Fail {
            remaining: star.len(),
            kind: ErrorKind::ChecksumMismatch { given, computed },
        });
    }
    block.checksum = Some(computed);
    Ok(())
}

/// Reads and verifies the `*NN` checksum at byte `star` of `text` into
/// `block` (the language layer's lines end the same way as plain ones).
pub(crate) fn checksum_at(
    line: u32,
    text: &[u8],
    star: usize,
    block: &mut Block,
) -> Result<(), Error> {
    let at = |remaining: usize| (text.len() - remaining.min(text.len()) + 1) as u32;
    parse_checksum(text, &text[star..], block)
        .map_err(|f| Error::new(line, at(f.remaining), f.kind))
}

/// True when [`parse_line_into`] refused `text` for something only the
/// language layer reads: `#`, `[`, an O-word, a function name as a value.
pub(crate) fn needs_language(e: &Error, text: &[u8]) -> bool {
    match e.kind {
        ErrorKind::ParametersUnsupported
        | ErrorKind::ExpressionsUnsupported
        | ErrorKind::OWordUnsupported => true,
        ErrorKind::ExpectedNumber { .. } => {
            // `X sin[30]`, `X-#1`, `X--1`: the plain parser stops at the
            // function name or the second sign.
            let at = (e.column as usize).saturating_sub(1);
            let rest: Vec<u8> = text
                .get(at..)
                .unwrap_or(&[])
                .iter()
                .filter(|b| !matches!(b, b' ' | b'\t' | b'\r'))
                .map(u8::to_ascii_lowercase)
                .take(8)
                .collect();
            const FUNCTIONS: [&[u8]; 14] = [
                b"abs[", b"acos[", b"asin[", b"atan[", b"cos[", b"exp[", b"exists[", b"fix[",
                b"fup[", b"ln[", b"round[", b"sin[", b"sqrt[", b"tan[",
            ];
            matches!(rest.first(), Some(b'+' | b'-'))
                || FUNCTIONS.iter().any(|f| rest.starts_with(f))
        }
        _ => false,
    }
}

/// Parses one line into a new block.
pub fn parse_line(line: u32, text: &str) -> Result<Block, Error> {
    let mut block = Block::new(line);
    parse_line_into(line, text.as_bytes(), &mut block)?;
    Ok(block)
}

/// The lines of a program: 1-based line number and the line's bytes without
/// `\n` or `\r\n`.
pub fn lines(program: &[u8]) -> impl Iterator<Item = (u32, &[u8])> {
    let mut rest = program;
    let mut line = 0u32;
    std::iter::from_fn(move || {
        if rest.is_empty() {
            return None;
        }
        line = line.saturating_add(1);
        let (text, next) = match memchr_newline(rest) {
            Some(k) => (&rest[..k], &rest[k + 1..]),
            None => (rest, &rest[rest.len()..]),
        };
        rest = next;
        let text = text.strip_suffix(b"\r").unwrap_or(text);
        Some((line, text))
    })
}

fn memchr_newline(b: &[u8]) -> Option<usize> {
    b.iter().position(|&c| c == b'\n')
}

/// Parses a whole program; stops at the first error.
pub fn parse(program: &str) -> Result<Vec<Block>, Error> {
    lines(program.as_bytes())
        .map(|(n, text)| {
            let mut block = Block::new(n);
            parse_line_into(n, text, &mut block).map(|()| block)
        })
        .collect()
}
