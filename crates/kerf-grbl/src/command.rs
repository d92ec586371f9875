//! What a line asks for: nothing (empty), a `$` system command, or G-code.
//!
//! `$` lines are read as grbl reads them (`system.c`): after grbl's
//! pre-parse (spaces, control characters and comments removed, letters
//! upper-cased), with grbl's error numbers for malformed commands, and with
//! grbl's rules for the states each command may run in
//! ([`SystemCommand::check_state`]).

use crate::codes::ErrorCode;
use crate::number::read_float;
use crate::status::MachineState;

/// grbl's `LINE_BUFFER_SIZE`: a line keeps at most 79 characters after the
/// pre-parse.
pub const GRBL_LINE_BUFFER_SIZE: usize = 80;

/// grbl's line pre-parse (`protocol.c`): drops spaces and control
/// characters, `/` (block delete), `(...)` and `;` comments; upper-cases
/// letters. `max_chars` is the longest result accepted (grbl: 79, kerf: no
/// limit beyond the line length); a longer one is `error:11`.
pub fn preparse(line: &str, max_chars: usize) -> Result<String, ErrorCode> {
    let mut out = String::with_capacity(line.len());
    let mut in_paren = false;
    for c in line.chars() {
        if in_paren {
            if c == ')' {
                in_paren = false;
            }
            continue;
        }
        match c {
            c if (c as u32) <= 0x20 => {}
            '/' => {}
            '(' => in_paren = true,
            ';' => break,
            c => {
                if out.len() >= max_chars {
                    return Err(ErrorCode::Overflow);
                }
                out.push(c.to_ascii_uppercase());
            }
        }
    }
    Ok(out)
}

/// What grbl's `$RST=` restores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Restore {
    /// `$RST=$`: settings.
    Settings,
    /// `$RST=#`: coordinate offsets.
    Parameters,
    /// `$RST=*`: everything.
    All,
}

/// A `$` system command.
#[derive(Debug, Clone, PartialEq)]
pub enum SystemCommand {
    /// `$`
    Help,
    /// `$$`
    Settings,
    /// `$#`
    Parameters,
    /// `$G`
    ParserState,
    /// `$I`
    BuildInfo,
    /// `$I=text`
    SetBuildInfo(String),
    /// `$N`
    StartupLines,
    /// `$Nn=line` (the line as pre-parsed, possibly empty: clears it).
    SetStartupLine { index: u8, line: String },
    /// `$C`
    CheckMode,
    /// `$X`
    Unlock,
    /// `$H`, or `$HX` / `$HY` / `$HZ` for one axis.
    Home(Option<char>),
    /// `$J=words` (the words after `=`, pre-parsed).
    Jog(String),
    /// `$SLP`
    Sleep,
    /// `$RST=$`, `$RST=#`, `$RST=*`
    Restore(Restore),
    /// `$n=value`
    WriteSetting { id: u16, value: f64 },
}

/// grbl's `N_STARTUP_LINE`.
pub const STARTUP_LINES: u8 = 2;

/// A line, classified.
#[derive(Debug, Clone, PartialEq)]
pub enum LineKind {
    /// Nothing after the pre-parse (empty, spaces, a comment): answer `ok`.
    Empty,
    /// A `$` command, or the `error:N` its syntax earns.
    System(Result<SystemCommand, ErrorCode>),
    /// Everything else is G-code for the G-code parser (the raw line).
    Gcode,
}

/// Classifies a raw line (without its line end).
pub fn classify(line: &str) -> LineKind {
    let pre = match preparse(line, usize::MAX) {
        Ok(p) => p,
        Err(e) => return LineKind::System(Err(e)),
    };
    if pre.is_empty() {
        LineKind::Empty
    } else if pre.starts_with('$') {
        LineKind::System(SystemCommand::parse(&pre))
    } else {
        LineKind::Gcode
    }
}

impl SystemCommand {
    /// Parses a pre-parsed line that starts with `$`.
    pub fn parse(pre: &str) -> Result<Self, ErrorCode> {
        let b = pre.as_bytes();
        let rest = pre.get(1..).unwrap_or("");
        let at = |i: usize| b.get(i).copied();
        let only = |n: usize, cmd: SystemCommand| {
            if b.len() == n {
                Ok(cmd)
            } else {
                Err(ErrorCode::InvalidStatement)
            }
        };
        match at(1) {
            None => Ok(SystemCommand::Help),
            Some(b'J') => {
                if at(2) != Some(b'=') {
                    return Err(ErrorCode::InvalidStatement);
                }
                Ok(SystemCommand::Jog(pre[3..].to_string()))
            }
            Some(b'$') => only(2, SystemCommand::Settings),
            Some(b'G') => only(2, SystemCommand::ParserState),
            Some(b'C') => only(2, SystemCommand::CheckMode),
            Some(b'X') => only(2, SystemCommand::Unlock),
            Some(b'#') => only(2, SystemCommand::Parameters),
            Some(b'H') => match (at(2), at(3)) {
                (None, _) => Ok(SystemCommand::Home(None)),
                (Some(axis @ (b'X' | b'Y' | b'Z')), None) => {
                    Ok(SystemCommand::Home(Some(char::from(axis))))
                }
                _ => Err(ErrorCode::InvalidStatement),
            },
            Some(b'S') => {
                if rest == "SLP" {
                    Ok(SystemCommand::Sleep)
                } else {
                    Err(ErrorCode::InvalidStatement)
                }
            }
            Some(b'I') => match at(2) {
                None => Ok(SystemCommand::BuildInfo),
                Some(b'=') => Ok(SystemCommand::SetBuildInfo(pre[3..].to_string())),
                Some(_) => Err(ErrorCode::InvalidStatement),
            },
            Some(b'R') => match rest {
                "RST=$" => Ok(SystemCommand::Restore(Restore::Settings)),
                "RST=#" => Ok(SystemCommand::Restore(Restore::Parameters)),
                "RST=*" => Ok(SystemCommand::Restore(Restore::All)),
                _ => Err(ErrorCode::InvalidStatement),
            },
            Some(b'N') => {
                if b.len() == 2 {
                    return Ok(SystemCommand::StartupLines);
                }
                let (index, used) = read_float(&b[2..]).ok_or(ErrorCode::BadNumberFormat)?;
                if at(2 + used) != Some(b'=') {
                    return Err(ErrorCode::InvalidStatement);
                }
                let index = index.trunc();
                if !(0.0..f64::from(STARTUP_LINES)).contains(&index) {
                    return Err(ErrorCode::InvalidStatement);
                }
                Ok(SystemCommand::SetStartupLine {
                    index: index as u8,
                    line: pre[3 + used..].to_string(),
                })
            }
            Some(_) => {
                let (id, used) = read_float(&b[1..]).ok_or(ErrorCode::BadNumberFormat)?;
                if at(1 + used) != Some(b'=') {
                    return Err(ErrorCode::InvalidStatement);
                }
                let (value, used_v) =
                    read_float(&b[2 + used..]).ok_or(ErrorCode::BadNumberFormat)?;
                if 2 + used + used_v != b.len() || !(0.0..=255.0).contains(&id) {
                    return Err(ErrorCode::InvalidStatement);
                }
                Ok(SystemCommand::WriteSetting {
                    id: id.trunc() as u16,
                    value,
                })
            }
        }
    }

    /// grbl's state rules (`system.c`): `$J=` only in Idle or Jog; `$$` not
    /// while running or holding; `$C` only from Idle (or to leave Check);
    /// `$G`, `$X`, `$` anywhere; everything else only in Idle or Alarm,
    /// and `$Nn=` only in Idle. Refusals are `error:8`.
    pub fn check_state(&self, state: MachineState) -> Result<(), ErrorCode> {
        use MachineState as S;
        let ok = match self {
            SystemCommand::Help | SystemCommand::ParserState | SystemCommand::Unlock => true,
            SystemCommand::Jog(_) => matches!(state, S::Idle | S::Jog),
            SystemCommand::Settings => !matches!(state, S::Run | S::Hold { .. }),
            SystemCommand::CheckMode => matches!(state, S::Idle | S::Check),
            SystemCommand::SetStartupLine { .. } => state == S::Idle,
            _ => matches!(state, S::Idle | S::Alarm),
        };
        if ok {
            Ok(())
        } else {
            Err(ErrorCode::IdleError)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(line: &str, expected: Result<SystemCommand, ErrorCode>) {
        assert_eq!(classify(line), LineKind::System(expected), "{line:?}");
    }

    #[test]
    fn system_commands_parse_as_grbl_parses_them() {
        use SystemCommand::*;
        check("$", Ok(Help));
        check("$$", Ok(Settings));
        check("$ $", Ok(Settings));
        check("$#", Ok(Parameters));
        check("$g", Ok(ParserState));
        check("$I", Ok(BuildInfo));
        check("$I=my mill", Ok(SetBuildInfo("MYMILL".into())));
        check("$N", Ok(StartupLines));
        check(
            "$N0=G20 G54",
            Ok(SetStartupLine {
                index: 0,
                line: "G20G54".into(),
            }),
        );
        check(
            "$N1=",
            Ok(SetStartupLine {
                index: 1,
                line: String::new(),
            }),
        );
        check("$C", Ok(CheckMode));
        check("$X", Ok(Unlock));
        check("$H", Ok(Home(None)));
        check("$HZ", Ok(Home(Some('Z'))));
        check("$J=G91 X10 F500", Ok(Jog("G91X10F500".into())));
        check("$SLP", Ok(Sleep));
        check("$RST=*", Ok(Restore(super::Restore::All)));
        check(
            "$110=6000",
            Ok(WriteSetting {
                id: 110,
                value: 6000.0,
            }),
        );
        check(
            "$11 = 0.02 (junction)",
            Ok(WriteSetting {
                id: 11,
                value: 0.02,
            }),
        );
    }

    #[test]
    fn malformed_system_commands_get_grbls_errors() {
        let e3 = Err(ErrorCode::InvalidStatement);
        let e2 = Err(ErrorCode::BadNumberFormat);
        check("$$x", e3.clone());
        check("$GX", e3.clone());
        check("$J", e3.clone());
        check("$JX10", e3.clone());
        check("$SLEEP", e3.clone());
        check("$HA", e3.clone());
        check("$RST=x", e3.clone());
        check("$N2=G0", e3.clone());
        check("$1x", e3.clone());
        check("$1=5x", e3.clone());
        check("$300=1", e3.clone());
        check("$abc", e2.clone());
        check("$1=", e2.clone());
        check("$N=G0", e2);
    }

    #[test]
    fn empty_comment_and_gcode_lines_are_told_apart() {
        assert_eq!(classify(""), LineKind::Empty);
        assert_eq!(classify("   (just a comment)"), LineKind::Empty);
        assert_eq!(classify("; rest of line"), LineKind::Empty);
        assert_eq!(classify("G1 X1 ($ not a command)"), LineKind::Gcode);
        assert_eq!(classify("g1x1"), LineKind::Gcode);
    }

    #[test]
    fn preparse_strips_like_grbl_and_caps_at_79_characters() {
        assert_eq!(
            preparse("g1 x1.5 (move) y2 ; done", 79),
            Ok("G1X1.5Y2".into())
        );
        assert_eq!(preparse("/G0\tX1", 79), Ok("G0X1".into()));
        let long = "X1".repeat(40);
        assert_eq!(
            preparse(&long, GRBL_LINE_BUFFER_SIZE - 1),
            Err(ErrorCode::Overflow)
        );
        assert!(preparse(&long[..79], GRBL_LINE_BUFFER_SIZE - 1).is_ok());
    }

    #[test]
    fn states_gate_commands_as_in_grbl() {
        use MachineState as S;
        let jog = SystemCommand::Jog("X1F100".into());
        assert!(jog.check_state(S::Idle).is_ok());
        assert_eq!(jog.check_state(S::Run), Err(ErrorCode::IdleError));
        assert_eq!(
            SystemCommand::Settings.check_state(S::Run),
            Err(ErrorCode::IdleError)
        );
        assert!(SystemCommand::Settings.check_state(S::Alarm).is_ok());
        assert!(SystemCommand::ParserState.check_state(S::Run).is_ok());
        assert_eq!(
            SystemCommand::Parameters.check_state(S::Check),
            Err(ErrorCode::IdleError)
        );
        assert!(SystemCommand::Home(None).check_state(S::Alarm).is_ok());
        assert_eq!(
            SystemCommand::CheckMode.check_state(S::Alarm),
            Err(ErrorCode::IdleError)
        );
        let startup = SystemCommand::SetStartupLine {
            index: 0,
            line: String::new(),
        };
        assert_eq!(startup.check_state(S::Alarm), Err(ErrorCode::IdleError));
    }
}
