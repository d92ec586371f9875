//! One way to print a part program's error or warning, rustc's:
//!
//! ```text
//! bad.ngc:2:4: error[E0201]: G0 and G1 are in the same modal group (motion); a block may hold only one
//!   |
//! 2 | G0 G1 X1
//!   |    ^
//!   = in o<sub> called at bad.ngc:7:1
//! ```
//!
//! `kerf check`, `run`, `send`, `convert`, `plot` and kerfd's log all print
//! through [`Diagnostic::render`]. Text only, no IO: the caller reads the
//! source line back when the error does not carry it.

use crate::error::{Error, Warning};

/// An error or a warning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

impl Severity {
    pub fn name(self) -> &'static str {
        match self {
            Severity::Error => "error",
            Severity::Warning => "warning",
        }
    }
}

/// What is printed of an error or a warning, at its place.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    /// `E0201`, `W0005`.
    pub code: &'static str,
    /// The subroutine file the line is in (None: the program itself).
    pub file: Option<String>,
    pub line: u32,
    /// 1-based byte column (printed as a character column).
    pub byte_column: u32,
    pub message: String,
    /// The source line, for the caret.
    pub source: Option<String>,
    /// The calls that led there, innermost first (`in o<sub> called at f:12:1`).
    pub calls: Vec<String>,
}

impl Diagnostic {
    /// An error; `program` names the program's file (for the call frames).
    /// The source line is the error's own, if it carries one.
    pub fn error(e: &Error, program: &str) -> Self {
        Self {
            severity: Severity::Error,
            code: e.code(),
            file: e.file().map(str::to_string),
            line: e.line,
            byte_column: e.column,
            message: e.kind.to_string(),
            source: e.source().map(str::to_string),
            calls: e.call_frames(program),
        }
    }

    pub fn warning(w: &Warning) -> Self {
        Self {
            severity: Severity::Warning,
            code: w.kind.code(),
            file: None,
            line: w.line,
            byte_column: w.column,
            message: w.kind.to_string(),
            source: None,
            calls: Vec::new(),
        }
    }

    /// The 1-based character column (the byte column without a source line).
    pub fn column(&self) -> u32 {
        char_column(self.source.as_deref(), self.byte_column)
    }

    /// `file:line:col: severity[code]: message`, one line, no newline.
    pub fn header(&self, program: &str) -> String {
        format!(
            "{}:{}:{}: {}[{}]: {}",
            self.file.as_deref().unwrap_or(program),
            self.line,
            self.column(),
            self.severity.name(),
            self.code,
            self.message
        )
    }

    /// The header, the source line with a caret under the column, the call
    /// frames; every line ends in a newline.
    pub fn render(&self, program: &str) -> String {
        let mut s = self.header(program);
        s.push('\n');
        if let Some(src) = &self.source {
            let num = self.line.to_string();
            let pad = " ".repeat(num.len());
            let upto = (self.byte_column as usize).saturating_sub(1).min(src.len());
            // Tabs stay tabs, so the caret lines up in any terminal.
            let under: String = String::from_utf8_lossy(&src.as_bytes()[..upto])
                .chars()
                .map(|c| if c == '\t' { '\t' } else { ' ' })
                .collect();
            s.push_str(&format!("{pad} |\n{num} | {src}\n{pad} | {under}^\n"));
        }
        for c in &self.calls {
            s.push_str(&format!("  = {c}\n"));
        }
        s
    }
}

/// The 1-based character column of a 1-based byte column in `source`.
pub fn char_column(source: Option<&str>, byte_column: u32) -> u32 {
    match source {
        Some(s) => {
            let upto = (byte_column as usize).saturating_sub(1).min(s.len());
            String::from_utf8_lossy(&s.as_bytes()[..upto])
                .chars()
                .count() as u32
                + 1
        }
        None => byte_column,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::ErrorKind;

    #[test]
    fn renders_like_rustc_with_a_caret_under_the_character_column() {
        let e = Error::new(1, 6, ErrorKind::ExpectedNumber { letter: 'X' });
        let d = Diagnostic {
            source: Some("(é) X".into()),
            ..Diagnostic::error(&e, "f.nc")
        };
        assert_eq!(d.column(), 5);
        assert_eq!(
            d.render("f.nc"),
            "f.nc:1:5: error[E0102]: expected a number after 'X'\n  |\n1 | (é) X\n  |     ^\n"
        );
        let bare = Diagnostic::error(&e, "f.nc");
        assert_eq!(
            bare.render("f.nc"),
            "f.nc:1:6: error[E0102]: expected a number after 'X'\n"
        );
    }
}
