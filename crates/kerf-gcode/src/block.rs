//! A block: the words of one source line, as written, and its printer.

use std::fmt::{self, Write as _};

/// One word: an upper-case letter and its value (`G6.2` is `G` and 6.2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Word {
    /// Upper-case ASCII letter, never `N` or `O` (those are [`Block::line_number`]
    /// and [`Block::program_number`]).
    pub letter: char,
    /// Correctly rounded, finite, magnitude below 1e15.
    pub value: f64,
    /// 1-based byte column of the letter.
    pub column: u32,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommentKind {
    /// `( ... )`
    Paren,
    /// `; ...` to the end of the line.
    Semicolon,
}

/// A comment; its text lives in the block (see [`Block::comments`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Comment {
    pub kind: CommentKind,
    /// 1-based byte column of `(` or `;`.
    pub column: u32,
    start: u32,
    end: u32,
}

/// The words of one line. Reused across lines by
/// [`parse_line_into`](crate::parse_line_into) so parsing a program does not
/// allocate per line once the buffers have grown.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Block {
    /// 1-based source line.
    pub line: u32,
    /// The line starts with `/`.
    pub block_delete: bool,
    /// The line is a `%` program delimiter.
    pub percent: bool,
    /// `O` program number (Fanuc style, alone on its line).
    pub program_number: Option<u32>,
    /// `N` line number.
    pub line_number: Option<u32>,
    /// Words in source order.
    pub words: Vec<Word>,
    comments: Vec<Comment>,
    /// Text of every comment, concatenated (one buffer, reused).
    comment_text: String,
    /// `*NN` checksum, verified by the parser. The printer writes a fresh one.
    pub checksum: Option<u8>,
}

impl Block {
    pub fn new(line: u32) -> Self {
        Self {
            line,
            ..Self::default()
        }
    }

    /// Empties the block for reuse, keeping its buffers.
    pub fn clear(&mut self, line: u32) {
        self.line = line;
        self.block_delete = false;
        self.percent = false;
        self.program_number = None;
        self.line_number = None;
        self.words.clear();
        self.comments.clear();
        self.comment_text.clear();
        self.checksum = None;
    }

    /// Makes this block a copy of `other`, reusing its buffers (the language
    /// layer fills a kept block from each line it executes).
    pub fn copy_from(&mut self, other: &Block) {
        self.line = other.line;
        self.block_delete = other.block_delete;
        self.percent = other.percent;
        self.program_number = other.program_number;
        self.line_number = other.line_number;
        self.words.clear();
        self.words.extend_from_slice(&other.words);
        self.comments.clear();
        self.comments.extend_from_slice(&other.comments);
        self.comment_text.clear();
        self.comment_text.push_str(&other.comment_text);
        self.checksum = other.checksum;
    }

    pub fn push_word(&mut self, letter: char, value: f64, column: u32) {
        self.words.push(Word {
            letter,
            value,
            column,
        });
    }

    /// Adds a comment. `text` must not hold a newline; a `Paren` comment's text
    /// must not hold `(` or `)` (the printer could not write it back otherwise).
    pub fn push_comment(&mut self, kind: CommentKind, text: &str, column: u32) {
        let start = self.comment_text.len() as u32;
        self.comment_text.push_str(text);
        let end = self.comment_text.len() as u32;
        self.comments.push(Comment {
            kind,
            column,
            start,
            end,
        });
    }

    /// Comments in source order, with their text.
    pub fn comments(&self) -> impl Iterator<Item = (Comment, &str)> + '_ {
        self.comments.iter().map(|c| {
            let text = self
                .comment_text
                .get(c.start as usize..c.end as usize)
                .unwrap_or("");
            (*c, text)
        })
    }

    /// The last parenthesis comment and its text (the one LinuxCNC reads for
    /// MSG, DEBUG, PRINT and ABORT).
    #[inline]
    pub fn last_paren_comment(&self) -> Option<(Comment, &str)> {
        let c = self
            .comments
            .iter()
            .rev()
            .find(|c| c.kind == CommentKind::Paren)?;
        let text = self
            .comment_text
            .get(c.start as usize..c.end as usize)
            .unwrap_or("");
        Some((*c, text))
    }

    /// No words, no N, no O: only comments, `%` or nothing.
    pub fn is_empty(&self) -> bool {
        self.words.is_empty() && self.line_number.is_none() && self.program_number.is_none()
    }

    /// Same words, comments and flags, ignoring columns, the source line and the
    /// checksum's value (the printer writes a fresh checksum). This is what
    /// `parse(print(block))` preserves.
    pub fn same_content(&self, other: &Block) -> bool {
        self.block_delete == other.block_delete
            && self.percent == other.percent
            && self.program_number == other.program_number
            && self.line_number == other.line_number
            && self.checksum.is_some() == other.checksum.is_some()
            && self.words.len() == other.words.len()
            && self
                .words
                .iter()
                .zip(&other.words)
                .all(|(a, b)| a.letter == b.letter && a.value == b.value)
            && self
                .comments()
                .map(|(c, t)| (c.kind, t))
                .eq(other.comments().map(|(c, t)| (c.kind, t)))
    }
}

/// XOR of the bytes, the RepRap/Marlin `*NN` checksum.
pub fn checksum(bytes: &[u8]) -> u8 {
    bytes.iter().fold(0, |acc, b| acc ^ b)
}

/// Prints G-code that parses back to a block with the same content
/// ([`Block::same_content`]). Numbers are written in full (shortest
/// round-trip form, never with an exponent); parenthesis comments come after
/// the words, a semicolon comment last.
impl fmt::Display for Block {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut out = String::with_capacity(16 + self.words.len() * 10 + self.comment_text.len());
        if self.block_delete {
            out.push('/');
        }
        if self.percent {
            out.push('%');
        }
        if let Some(o) = self.program_number {
            let _ = write!(out, "O{o}");
        }
        if let Some(n) = self.line_number {
            let _ = write!(out, "N{n}");
        }
        for w in &self.words {
            if !out.is_empty() && !out.ends_with('/') {
                out.push(' ');
            }
            let _ = write!(out, "{}{}", w.letter, w.value);
        }
        let mut semicolon = None;
        for (c, text) in self.comments() {
            match c.kind {
                CommentKind::Paren => {
                    let _ = write!(out, "({text})");
                }
                CommentKind::Semicolon => semicolon = Some(text),
            }
        }
        if self.checksum.is_some() {
            let sum = checksum(out.as_bytes());
            let _ = write!(out, "*{sum}");
        }
        if let Some(text) = semicolon {
            let _ = write!(out, ";{text}");
        }
        f.write_str(&out)
    }
}
