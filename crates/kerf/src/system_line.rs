//! grbl's `$` system lines inside a program file (`$H`, `$X`, `$$` ...),
//! and lines of realtime characters (`?` a status query, `!`, `~`):
//! grbl senders send them as lines, and programs written for them carry them.
//! `kerf check` and `kerf run` read them as kerfd does: `$H` homes (a rapid
//! to every axis' `home_mm`, or one axis'), `$X` and the reports (`$$ $# $G
//! $I $N $`) do nothing to a program, a setting (`$100=...`) is ignored with
//! warning W0008 (kerf's settings are its config); what only makes sense at a
//! sender's console (`$J=` jogging, `$SLP`, `$RST`, `$C`, startup lines) is an
//! error at the line.

use kerf_gcode::{Error, ErrorKind, Interpreter, Linear, Move, MoveKind, Warning, WarningKind};
use kerf_grbl::command::{LineKind, SystemCommand, classify};

/// The line starts (after blanks) with `$`, or holds only grbl's realtime
/// characters (`?` `!` `~`, a sender's status query, hold, resume) before a
/// comment.
pub fn is_system_line(text: &[u8]) -> bool {
    let first = text.iter().find(|b| !b.is_ascii_whitespace());
    if first == Some(&b'$') {
        return true;
    }
    let body = text
        .split(|b| *b == b';' || *b == b'(')
        .next()
        .unwrap_or(&[]);
    body.iter().any(|b| matches!(b, b'?' | b'!' | b'~'))
        && body
            .iter()
            .all(|b| b.is_ascii_whitespace() || matches!(b, b'?' | b'!' | b'~'))
}

/// What a `$` line does to the program: moves (for `$H`), a warning, or an
/// error. `home` is each axis' home position in kerf's X Y Z A B C order
/// (None for an axis the machine lacks).
pub fn system_line(
    text: &[u8],
    line: u32,
    interp: &mut Interpreter,
    home: &[Option<f64>; 6],
) -> Result<(Vec<Move>, Option<Warning>), Error> {
    let s = String::from_utf8_lossy(text);
    if !s.trim_start().starts_with('$') {
        // `?`, `!`, `~`: a sender's realtime commands; nothing to a program.
        return Ok((Vec::new(), None));
    }
    let column = text
        .iter()
        .position(|b| *b == b'$')
        .map_or(1, |k| k as u32 + 1);
    let refuse = |what: &str| {
        Err(Error::new(
            line,
            column,
            ErrorKind::Unsupported {
                what: format!("{what} in a program (it is for a sender's console)"),
            },
        ))
    };
    let cmd = match classify(&s) {
        LineKind::System(Ok(c)) => c,
        LineKind::System(Err(_)) => {
            return Err(Error::new(
                line,
                column,
                ErrorKind::Unsupported {
                    what: format!("the grbl system line {:?}", s.trim()),
                },
            ));
        }
        LineKind::Empty | LineKind::Gcode => return Ok((Vec::new(), None)),
    };
    match cmd {
        SystemCommand::Home(axis) => {
            let from = interp.position();
            let mut to = from;
            for (k, letter) in ['X', 'Y', 'Z', 'A', 'B', 'C'].iter().enumerate() {
                if axis.is_none_or(|a| a.eq_ignore_ascii_case(letter))
                    && let Some(h) = home[k]
                {
                    to.0[k] = h;
                }
            }
            interp.set_position(to);
            Ok((
                vec![Move {
                    line,
                    kind: MoveKind::Rapid(Linear { from, to }),
                }],
                None,
            ))
        }
        SystemCommand::Unlock
        | SystemCommand::Help
        | SystemCommand::Settings
        | SystemCommand::Parameters
        | SystemCommand::ParserState
        | SystemCommand::BuildInfo => Ok((Vec::new(), None)),
        SystemCommand::WriteSetting { .. } => Ok((
            Vec::new(),
            Some(Warning {
                line,
                column,
                kind: WarningKind::GrblLineIgnored {
                    text: s.trim().to_string(),
                },
            }),
        )),
        SystemCommand::Jog(_) => refuse("a $J= jog"),
        SystemCommand::Sleep => refuse("$SLP"),
        SystemCommand::Restore(_) => refuse("$RST"),
        SystemCommand::CheckMode => refuse("$C"),
        SystemCommand::SetBuildInfo(_)
        | SystemCommand::SetStartupLine { .. }
        | SystemCommand::StartupLines => refuse("a grbl build-info or startup line"),
    }
}

/// Runs a `$` line of a program into `sink` as the language layer's lines
/// go: its moves as a block, its warning, or its error.
pub fn run_into(
    text: &[u8],
    line: u32,
    interp: &mut Interpreter,
    home: &[Option<f64>; 6],
    sink: &mut dyn kerf_gcode::Sink,
) {
    match system_line(text, line, interp, home) {
        Ok((mut moves, warning)) => {
            if let Some(w) = warning {
                sink.warning(w);
            }
            sink.block(&kerf_gcode::Block::default(), &mut moves);
        }
        Err(e) => sink.error(e),
    }
}
