//! The language layer's reader of one line: words whose values are
//! expressions, parameter settings, O-word statements, Fanuc M98/M99.
//!
//! A line is first normalised as LinuxCNC normalises it
//! (`close_and_downcase`): lower case, white space removed, except inside
//! comments, which are kept as written. Every byte of the normalised text
//! remembers its column in the source line, so errors point at the source.
//!
//! ```text
//! line     = [ "/" ] [ "n" number ] ( o-line | m98 | m99 | item* ) [ checksum ]
//! item     = letter value | "#" target "=" value | comment
//! target   = "<" name ">" | value                  (a parameter number)
//! o-line   = "o" label keyword [ arguments ] comment*
//! label    = number | "<" name ">" | "[" expr "]" | "#" param   (computed: call only)
//! keyword  = sub | endsub ["[" expr "]"] | call ("[" expr "]")* | do
//!          | while "[" expr "]" | endwhile | repeat "[" expr "]" | endrepeat
//!          | if "[" expr "]" | elseif "[" expr "]" | else | endif
//!          | break | continue | return ["[" expr "]"]
//! m98      = "m98" ( "p" value | "l" value | comment )*
//! m99      = "m99" comment*
//! ```
//!
//! Values are [`Expr`]s, evaluated when the line executes; a plain number
//! goes straight into the line's [`Block`].

use crate::block::{Block, CommentKind};
use crate::error::{Error, ErrorKind};
use crate::lang::expr::{Cursor, Expr, Fail, Param};
use crate::parse::{MAX_LINE_BYTES, checksum_at};

/// Which name an O-word statement refers to.
#[derive(Debug, Clone, PartialEq)]
pub enum Label {
    /// `o100` (kept as its digits, "100") or `o<name>` (normalised).
    Name(Box<str>),
    /// `o[#1 + 2]`, `o#5`: evaluated when a `call` executes.
    Computed(Expr),
}

impl Label {
    pub fn name(&self) -> Option<&str> {
        match self {
            Label::Name(n) => Some(n),
            Label::Computed(_) => None,
        }
    }
}

/// The keyword of an O-word statement, with its expressions.
#[derive(Debug, Clone, PartialEq)]
pub enum Keyword {
    Sub,
    EndSub(Option<Expr>),
    Call(Vec<Expr>),
    Do,
    While(Expr),
    EndWhile,
    Repeat(Expr),
    EndRepeat,
    If(Expr),
    ElseIf(Expr),
    Else,
    EndIf,
    Break,
    Continue,
    Return(Option<Expr>),
}

impl Keyword {
    pub fn word(&self) -> &'static str {
        match self {
            Keyword::Sub => "sub",
            Keyword::EndSub(_) => "endsub",
            Keyword::Call(_) => "call",
            Keyword::Do => "do",
            Keyword::While(_) => "while",
            Keyword::EndWhile => "endwhile",
            Keyword::Repeat(_) => "repeat",
            Keyword::EndRepeat => "endrepeat",
            Keyword::If(_) => "if",
            Keyword::ElseIf(_) => "elseif",
            Keyword::Else => "else",
            Keyword::EndIf => "endif",
            Keyword::Break => "break",
            Keyword::Continue => "continue",
            Keyword::Return(_) => "return",
        }
    }
}

/// The control part of a line, when it has one.
#[derive(Debug, Clone, PartialEq)]
pub enum Control {
    /// `o<label> keyword ...`
    OWord {
        label: Label,
        keyword: Keyword,
        /// Column of the `o`.
        column: u32,
    },
    /// Fanuc `M98 P<program> [L<repeats>]`.
    M98 {
        program: Expr,
        repeats: Option<Expr>,
        column: u32,
    },
    /// Fanuc `M99`: return from a subprogram.
    M99 { column: u32 },
}

impl Control {
    pub fn column(&self) -> u32 {
        match self {
            Control::OWord { column, .. }
            | Control::M98 { column, .. }
            | Control::M99 { column } => *column,
        }
    }
}

/// Where a parameter setting stores its value.
#[derive(Debug, Clone, PartialEq)]
pub enum Target {
    /// `#n = ...`, `#[expr] = ...`: the number, evaluated.
    Numbered(Expr),
    /// `#<name> = ...` (normalised).
    Named(Box<str>),
}

/// What the line evaluates, left to right, when it executes.
#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    /// The value of `block.words[index]`.
    Word { index: usize, value: Expr },
    /// A parameter setting; it takes effect after the whole line is read.
    Assign {
        target: Target,
        value: Expr,
        /// Column of the `#`.
        column: u32,
    },
}

/// One line as the language layer reads it.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Line {
    /// Words with literal values as they are, words with expressions as 0
    /// (filled in from `items` when the line executes), comments, N, `/`.
    pub block: Block,
    pub items: Vec<Item>,
    pub control: Option<Control>,
}

impl Line {
    /// A plain block (read by the parser's fast path) as a line.
    pub fn plain(block: Block) -> Self {
        Self {
            block,
            items: Vec::new(),
            control: None,
        }
    }

    pub fn line(&self) -> u32 {
        self.block.line
    }

    /// The O-word statement's label and keyword.
    pub fn oword(&self) -> Option<(&Label, &Keyword, u32)> {
        match &self.control {
            Some(Control::OWord {
                label,
                keyword,
                column,
            }) => Some((label, keyword, *column)),
            _ => None,
        }
    }
}

/// `text` as LinuxCNC reads it: lower case and without white space outside
/// comments. `cols[i]` is the source column of `norm[i]`; `cols[norm.len()]`
/// is the column just past the line.
pub(crate) fn normalise(text: &[u8], norm: &mut Vec<u8>, cols: &mut Vec<u32>) -> Result<(), Fail> {
    norm.clear();
    cols.clear();
    let mut i = 0;
    while i < text.len() {
        let b = text[i];
        match b {
            b' ' | b'\t' | b'\r' => {}
            b'(' => {
                let start = i;
                let mut j = i + 1;
                loop {
                    match text.get(j) {
                        None => {
                            return Err(Fail {
                                at: norm.len(),
                                kind: ErrorKind::UnclosedComment,
                            });
                        }
                        Some(b')') => break,
                        Some(b'(') => {
                            // Report at the inner '(' as the plain parser does.
                            for (k, &c) in text[start..j].iter().enumerate() {
                                norm.push(c);
                                cols.push((start + k + 1) as u32);
                            }
                            return Err(Fail {
                                at: norm.len(),
                                kind: ErrorKind::NestedComment,
                            });
                        }
                        Some(_) => j += 1,
                    }
                }
                if std::str::from_utf8(&text[start + 1..j]).is_err() {
                    return Err(Fail {
                        at: norm.len(),
                        kind: ErrorKind::CommentNotUtf8,
                    });
                }
                for (k, &c) in text.iter().enumerate().take(j + 1).skip(start) {
                    norm.push(c);
                    cols.push((k + 1) as u32);
                }
                i = j + 1;
                continue;
            }
            b';' => {
                if std::str::from_utf8(&text[i + 1..]).is_err() {
                    return Err(Fail {
                        at: norm.len(),
                        kind: ErrorKind::CommentNotUtf8,
                    });
                }
                for (k, &c) in text[i..].iter().enumerate() {
                    norm.push(c);
                    cols.push((i + k + 1) as u32);
                }
                break;
            }
            _ => {
                norm.push(b.to_ascii_lowercase());
                cols.push((i + 1) as u32);
            }
        }
        i += 1;
    }
    cols.push((text.len() + 1) as u32);
    Ok(())
}

/// Reads one line (without its line end) with the language layer.
pub fn parse_line(line: u32, text: &[u8]) -> Result<Line, Error> {
    let mut out = Line::default();
    parse_line_into(line, text, &mut out)?;
    Ok(out)
}

/// Reads one line into `out`, reusing its buffers.
pub fn parse_line_into(line: u32, text: &[u8], out: &mut Line) -> Result<(), Error> {
    out.block.clear(line);
    out.items.clear();
    out.control = None;
    if text.len() > MAX_LINE_BYTES {
        return Err(Error::new(
            line,
            1,
            ErrorKind::LineTooLong {
                max: MAX_LINE_BYTES,
            },
        ));
    }
    let mut norm = Vec::with_capacity(text.len());
    let mut cols = Vec::with_capacity(text.len() + 1);
    if let Err(f) = normalise(text, &mut norm, &mut cols) {
        let col = cols.get(f.at).copied().unwrap_or(text.len() as u32 + 1);
        // An unclosed comment points at its '(' as the plain parser does.
        let col = match f.kind {
            ErrorKind::UnclosedComment | ErrorKind::CommentNotUtf8 => {
                comment_start(text, col).unwrap_or(col)
            }
            _ => col,
        };
        return Err(Error::new(line, col, f.kind));
    }
    let mut cur = Cursor::new(&norm, &cols);
    let r = read(&mut cur, text, out);
    r.map_err(|f| match f {
        Stop::Fail(f) => Error::new(line, cur.col_at(f.at), f.kind),
        Stop::Error(e) => e,
    })
}

/// The column of the '(' or ';' opening the comment around `col`.
fn comment_start(text: &[u8], col: u32) -> Option<u32> {
    let from = (col as usize).saturating_sub(1).min(text.len());
    text[from..]
        .iter()
        .position(|&b| b == b'(' || b == b';')
        .map(|k| (from + k + 1) as u32)
}

enum Stop {
    Fail(Fail),
    Error(Error),
}

impl From<Fail> for Stop {
    fn from(f: Fail) -> Self {
        Stop::Fail(f)
    }
}

fn fail<T>(at: usize, kind: ErrorKind) -> Result<T, Stop> {
    Err(Stop::Fail(Fail { at, kind }))
}

fn read(cur: &mut Cursor<'_>, text: &[u8], out: &mut Line) -> Result<(), Stop> {
    if cur.eat(b'/') {
        out.block.block_delete = true;
    }
    if cur.peek() == Some(b'%') {
        out.block.percent = true;
        cur.pos += 1;
        comments_only(cur, text, out, ErrorKind::PercentNotAlone)?;
        return Ok(());
    }
    if cur.peek() == Some(b'n') {
        let at = cur.pos;
        cur.pos += 1;
        match cur.number() {
            Ok(Expr::Num(v)) if v >= 0.0 && v.fract() == 0.0 && v <= f64::from(u32::MAX) => {
                out.block.line_number = Some(v as u32);
            }
            _ => return fail(at, ErrorKind::BadLineNumber),
        }
    }
    if cur.peek() == Some(b'o') {
        return oword(cur, text, out);
    }
    if cur.peek() == Some(b'm') && fanuc(cur, text, out)? {
        return Ok(());
    }
    items(cur, text, out)
}

/// Words, parameter settings and comments to the end of the line.
fn items(cur: &mut Cursor<'_>, text: &[u8], out: &mut Line) -> Result<(), Stop> {
    loop {
        let Some(b) = cur.peek() else { return Ok(()) };
        let at = cur.pos;
        let column = cur.column();
        match b {
            b'(' | b';' => comment(cur, out),
            b'*' => {
                let star = column as usize - 1;
                return checksum_at(out.block.line, text, star, &mut out.block)
                    .map_err(Stop::Error);
            }
            b'#' => {
                cur.pos += 1;
                cur.letter = '#';
                let target = if cur.peek() == Some(b'<') {
                    Target::Named(cur.name()?)
                } else {
                    match cur.param()? {
                        Param::Numbered(e) => Target::Numbered(*e),
                        Param::Named(n) => Target::Named(n),
                    }
                };
                if !cur.eat(b'=') {
                    return fail(
                        cur.pos,
                        ErrorKind::ExpressionSyntax {
                            expected: "'=' in the parameter setting",
                            found: found(cur.peek()),
                        },
                    );
                }
                let value = cur.value()?;
                out.items.push(Item::Assign {
                    target,
                    value,
                    column,
                });
            }
            b'n' => return fail(at, ErrorKind::BadLineNumber),
            b'o' => return fail(at, ErrorKind::OWordNotFirst),
            b'a'..=b'z' => {
                let letter = b.to_ascii_uppercase() as char;
                cur.pos += 1;
                cur.letter = letter;
                let starts = |b: Option<u8>| {
                    matches!(
                        b,
                        Some(b'0'..=b'9' | b'.' | b'+' | b'-' | b'#' | b'[' | b'a'..=b'z')
                    )
                };
                let signed = matches!(cur.peek(), Some(b'+' | b'-'));
                if !starts(cur.peek()) || (signed && !starts(cur.peek_at(1))) {
                    return fail(cur.pos, ErrorKind::ExpectedNumber { letter });
                }
                // Letters after a word's letter must be a function: `X sin[30]`.
                if matches!(cur.peek(), Some(b'a'..=b'z')) {
                    let name_len = cur
                        .rest()
                        .iter()
                        .take_while(|b| b.is_ascii_lowercase())
                        .count();
                    let name = &cur.rest()[..name_len];
                    const NAMES: [&[u8]; 14] = [
                        b"abs", b"acos", b"asin", b"atan", b"cos", b"exp", b"exists", b"fix",
                        b"fup", b"ln", b"round", b"sin", b"sqrt", b"tan",
                    ];
                    if !NAMES.contains(&name) {
                        return fail(cur.pos, ErrorKind::ExpectedNumber { letter });
                    }
                }
                let value = cur.value()?;
                match value {
                    Expr::Num(v) => out.block.push_word(letter, v, column),
                    value => {
                        out.items.push(Item::Word {
                            index: out.block.words.len(),
                            value,
                        });
                        out.block.push_word(letter, 0.0, column);
                    }
                }
            }
            _ => {
                let found = std::str::from_utf8(&text[column as usize - 1..])
                    .ok()
                    .and_then(|s| s.chars().next())
                    .unwrap_or(b as char);
                let found = if b.is_ascii() { b as char } else { found };
                return fail(at, ErrorKind::UnexpectedChar { found });
            }
        }
    }
}

fn found(b: Option<u8>) -> String {
    match b {
        None => "the end of the line".into(),
        Some(b) if b.is_ascii_graphic() => format!("'{}'", b as char),
        Some(_) => "a character that is not printable ASCII".into(),
    }
}

/// A comment at the cursor (the normalised text keeps it verbatim).
fn comment(cur: &mut Cursor<'_>, out: &mut Line) {
    let column = cur.column();
    let rest = cur.rest();
    if rest[0] == b';' {
        let t = std::str::from_utf8(&rest[1..]).unwrap_or("");
        out.block.push_comment(CommentKind::Semicolon, t, column);
        cur.pos = cur.s.len();
    } else {
        let end = rest
            .iter()
            .position(|&b| b == b')')
            .unwrap_or(rest.len() - 1);
        let t = std::str::from_utf8(&rest[1..end]).unwrap_or("");
        out.block.push_comment(CommentKind::Paren, t, column);
        cur.pos += end + 1;
    }
}

/// Only comments (or a checksum) may follow.
fn comments_only(
    cur: &mut Cursor<'_>,
    text: &[u8],
    out: &mut Line,
    kind: ErrorKind,
) -> Result<(), Stop> {
    loop {
        match cur.peek() {
            None => return Ok(()),
            Some(b'(' | b';') => comment(cur, out),
            Some(b'*') => {
                let star = cur.column() as usize - 1;
                return checksum_at(out.block.line, text, star, &mut out.block)
                    .map_err(Stop::Error);
            }
            Some(_) => return fail(cur.pos, kind),
        }
    }
}

const KEYWORDS: [&str; 15] = [
    "sub",
    "endsub",
    "call",
    "do",
    "while",
    "repeat",
    "if",
    "elseif",
    "else",
    "endif",
    "break",
    "continue",
    "endwhile",
    "endrepeat",
    "return",
];

/// `o<label> keyword ...` (LinuxCNC's `read_o`).
fn oword(cur: &mut Cursor<'_>, text: &[u8], out: &mut Line) -> Result<(), Stop> {
    let column = cur.column();
    let at = cur.pos;
    cur.pos += 1;
    cur.letter = 'O';
    let label = match cur.peek() {
        Some(b'<') => Label::Name(cur.name()?),
        Some(b'0'..=b'9' | b'.' | b'+') => {
            let start = cur.pos;
            let v = match cur.number()? {
                Expr::Num(v) => v,
                _ => f64::NAN,
            };
            match crate::lang::expr::close_to_integer(v) {
                Some(n) if n >= 0 => Label::Name(n.to_string().into()),
                _ => return fail(start, ErrorKind::BadOWordNumber { value: v }),
            }
        }
        Some(b'[' | b'#' | b'-') => Label::Computed(cur.value()?),
        _ => {
            return fail(
                cur.pos,
                ErrorKind::OWordSyntax {
                    reason: "expected a number, '<name>' or '[' after 'o'".into(),
                },
            );
        }
    };
    let kw_at = cur.pos;
    // The longest keyword that starts here (`elseif` rather than `else`),
    // as LinuxCNC's ordered prefix tests find it.
    let word = KEYWORDS
        .iter()
        .filter(|k| cur.rest().starts_with(k.as_bytes()))
        .max_by_key(|k| k.len())
        .copied();
    let Some(word) = word else {
        if matches!(cur.peek(), None | Some(b'(' | b';')) {
            if let Label::Name(n) = &label
                && n.bytes().all(|b| b.is_ascii_digit())
            {
                // A Fanuc program number `O100` with a comment after it.
                if let Ok(num) = n.parse::<u32>() {
                    out.block.program_number = Some(num);
                    comments_only(cur, text, out, ErrorKind::OWordUnsupported)?;
                    return Ok(());
                }
            }
            return fail(
                kw_at,
                ErrorKind::OWordSyntax {
                    reason: "expected a keyword after the O-word label: sub, endsub, call, do, while, endwhile, repeat, endrepeat, if, elseif, else, endif, break, continue or return".into(),
                },
            );
        }
        let n = cur
            .rest()
            .iter()
            .take_while(|b| b.is_ascii_alphabetic())
            .count();
        let found = String::from_utf8_lossy(&cur.rest()[..n.max(1)]).into_owned();
        return fail(
            kw_at,
            ErrorKind::OWordSyntax {
                reason: format!(
                    "unknown O-word keyword '{found}' (expected sub, endsub, call, do, while, endwhile, repeat, endrepeat, if, elseif, else, endif, break, continue or return)"
                ),
            },
        );
    };
    cur.pos += word.len();
    let condition = |cur: &mut Cursor<'_>| -> Result<Expr, Stop> {
        if cur.peek() != Some(b'[') {
            return fail(
                cur.pos,
                ErrorKind::OWordSyntax {
                    reason: format!("'{word}' needs a condition in brackets: o... {word} [...]"),
                },
            );
        }
        cur.letter = '[';
        Ok(cur.bracketed()?)
    };
    let optional = |cur: &mut Cursor<'_>| -> Result<Option<Expr>, Stop> {
        if cur.peek() == Some(b'[') {
            cur.letter = '[';
            Ok(Some(cur.bracketed()?))
        } else {
            Ok(None)
        }
    };
    let keyword = match word {
        "sub" => Keyword::Sub,
        "endsub" => Keyword::EndSub(optional(cur)?),
        "return" => Keyword::Return(optional(cur)?),
        "call" => {
            let mut args = Vec::new();
            loop {
                match cur.peek() {
                    Some(b'[') => {
                        if args.len() == MAX_ARGUMENTS {
                            return fail(
                                cur.pos,
                                ErrorKind::TooManyArguments { max: MAX_ARGUMENTS },
                            );
                        }
                        cur.letter = '[';
                        args.push(cur.bracketed()?);
                    }
                    Some(b'(') => comment(cur, out),
                    _ => break,
                }
            }
            Keyword::Call(args)
        }
        "do" => Keyword::Do,
        "while" => Keyword::While(condition(cur)?),
        "endwhile" => Keyword::EndWhile,
        "repeat" => Keyword::Repeat(condition(cur)?),
        "endrepeat" => Keyword::EndRepeat,
        "if" => Keyword::If(condition(cur)?),
        "elseif" => Keyword::ElseIf(condition(cur)?),
        "else" => Keyword::Else,
        "endif" => Keyword::EndIf,
        "break" => Keyword::Break,
        _ => Keyword::Continue,
    };
    if matches!(label, Label::Computed(_)) && !matches!(keyword, Keyword::Call(_)) {
        return fail(
            at + 1,
            ErrorKind::OWordSyntax {
                reason: format!(
                    "only 'call' may compute its label; '{word}' needs a number or a <name>"
                ),
            },
        );
    }
    out.control = Some(Control::OWord {
        label,
        keyword,
        column,
    });
    comments_only(
        cur,
        text,
        out,
        ErrorKind::OWordSyntax {
            reason: "only comments may follow an O-word statement".into(),
        },
    )
}

/// Most arguments of a call (`#1` ... `#30`).
pub const MAX_ARGUMENTS: usize = 30;

/// `m98 ...` or `m99` at the start of the line; false (cursor unmoved)
/// for any other M code.
fn fanuc(cur: &mut Cursor<'_>, text: &[u8], out: &mut Line) -> Result<bool, Stop> {
    let start = cur.pos;
    let column = cur.column();
    cur.pos += 1;
    cur.letter = 'M';
    let code = match cur.value() {
        Ok(Expr::Num(v)) if v == 98.0 || v == 99.0 => v,
        _ => {
            cur.pos = start;
            return Ok(false);
        }
    };
    if code == 99.0 {
        out.control = Some(Control::M99 { column });
        comments_only(
            cur,
            text,
            out,
            ErrorKind::OWordSyntax {
                reason: "M99 must stand alone on its line".into(),
            },
        )?;
        return Ok(true);
    }
    let mut program = None;
    let mut repeats = None;
    loop {
        match cur.peek() {
            None => break,
            Some(b'(' | b';') => comment(cur, out),
            Some(b'*') => {
                let star = cur.column() as usize - 1;
                checksum_at(out.block.line, text, star, &mut out.block).map_err(Stop::Error)?;
                break;
            }
            Some(b @ (b'p' | b'l')) => {
                let at = cur.pos;
                cur.pos += 1;
                let letter = b.to_ascii_uppercase() as char;
                cur.letter = letter;
                let slot = if b == b'p' {
                    &mut program
                } else {
                    &mut repeats
                };
                if slot.is_some() {
                    return fail(at, ErrorKind::RepeatedWord { letter });
                }
                *slot = Some(cur.value()?);
            }
            Some(_) => {
                return fail(
                    cur.pos,
                    ErrorKind::OWordSyntax {
                        reason: "M98 takes only P (the program number) and L (repeats)".into(),
                    },
                );
            }
        }
    }
    let Some(program) = program else {
        return fail(
            start,
            ErrorKind::OWordSyntax {
                reason: "M98 needs P, the number of the program to call".into(),
            },
        );
    };
    out.control = Some(Control::M98 {
        program,
        repeats,
        column,
    });
    Ok(true)
}
