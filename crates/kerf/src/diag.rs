//! A program's errors and warnings, printed one way by every subcommand
//! (`kerf_gcode::diagnostic`: `file:line:col: error[E....]: message`, the
//! line, a caret under the column), and the validation of a program held in
//! memory (`kerf send`, `kerf convert`) with the same front end as `kerf
//! check`: the language layer, the interpreter and grbl's `$` lines.

use kerf_gcode::diagnostic::Diagnostic;
use kerf_gcode::{Interpreter, Parameters, Program};
use kerf_grbl::command::{LineKind, SystemCommand, classify};

/// Errors listed before the rest are only counted.
const MAX_ERRORS: usize = 100;

/// The line being read, for the caret of an error on it.
pub struct Current<'a> {
    pub line: u32,
    pub text: &'a [u8],
}

/// An error as rendered; the source line is the error's own, or `current`
/// when the error is on it.
pub fn error(e: &kerf_gcode::Error, program: &str, current: Option<&Current>) -> String {
    let mut d = Diagnostic::error(e, program);
    if d.source.is_none() && d.file.is_none() {
        d.source = source_of(current, e.line);
    }
    d.render(program)
}

/// A warning as rendered, with the caret when `current` is its line.
pub fn warning(w: &kerf_gcode::Warning, program: &str, current: Option<&Current>) -> String {
    let mut d = Diagnostic::warning(w);
    d.source = source_of(current, w.line);
    d.render(program)
}

fn source_of(current: Option<&Current>, line: u32) -> Option<String> {
    current
        .filter(|c| c.line == line)
        .map(|c| String::from_utf8_lossy(c.text).into_owned())
}

/// Every error of a program in memory, rendered (one text, each error
/// ending in a newline); Ok if there is none. Subroutine files are not
/// looked up (as the conversion, which reads the text alone).
pub fn validate_text(
    text: &str,
    name: &str,
    interp: kerf_gcode::Config,
    home: &[Option<f64>; 6],
) -> Result<(), String> {
    struct Collect<'a> {
        name: &'a str,
        current: Current<'a>,
        errors: String,
        count: usize,
    }
    impl kerf_gcode::Sink for Collect<'_> {
        fn block(&mut self, _: &kerf_gcode::Block, moves: &mut Vec<kerf_gcode::Move>) {
            moves.clear();
        }
        fn message(&mut self, _: kerf_gcode::Message) {}
        fn warning(&mut self, _: kerf_gcode::Warning) {}
        fn error(&mut self, e: kerf_gcode::Error) {
            self.count += 1;
            if self.count <= MAX_ERRORS {
                self.errors
                    .push_str(&error(&e, self.name, Some(&self.current)));
            }
        }
    }
    let mut program = Program::new(
        Interpreter::new(interp),
        Parameters::new(),
        kerf_gcode::Options::default(),
    );
    let mut subs = kerf_gcode::NoSubroutines;
    let mut sink = Collect {
        name,
        current: Current { line: 0, text: &[] },
        errors: String::new(),
        count: 0,
    };
    for (i, line) in crate::lines::split(text).enumerate() {
        let n = i as u32 + 1;
        sink.current = Current {
            line: n,
            text: line.as_bytes(),
        };
        if !program.is_reading() && crate::system_line::is_system_line(line.as_bytes()) {
            crate::system_line::run_into(
                line.as_bytes(),
                n,
                program.machine_mut(),
                home,
                &mut sink,
            );
        } else {
            program.line(n, line.as_bytes(), &mut subs, &mut sink);
        }
    }
    sink.current = Current { line: 0, text: &[] };
    program.finish(&mut subs, &mut sink);
    if sink.count > MAX_ERRORS {
        sink.errors.push_str(&format!(
            "{name}: {} more errors not shown\n",
            sink.count - MAX_ERRORS
        ));
    }
    if sink.count == 0 {
        Ok(())
    } else {
        Err(sink.errors.trim_end().to_string())
    }
}

/// The program for a grbl board's converter: grbl's `$` lines that do
/// nothing to a program's motion (`$X`, the reports, a setting, realtime
/// characters) become blank lines, so the line numbers stay; `$H` and the
/// console-only lines are refused with their place (a program converted for
/// a board cannot know where the board's homing leaves it: home it first,
/// `kerf unlock` clears an alarm).
pub fn for_grbl_board(text: &str, name: &str) -> Result<String, String> {
    let mut out = String::with_capacity(text.len());
    let mut errors = String::new();
    for (i, line) in crate::lines::split(text).enumerate() {
        let n = i as u32 + 1;
        if crate::system_line::is_system_line(line.as_bytes()) {
            let harmless = match classify(line) {
                LineKind::System(Ok(c)) => matches!(
                    c,
                    SystemCommand::Unlock
                        | SystemCommand::Help
                        | SystemCommand::Settings
                        | SystemCommand::Parameters
                        | SystemCommand::ParserState
                        | SystemCommand::BuildInfo
                        | SystemCommand::WriteSetting { .. }
                ),
                LineKind::System(Err(_)) => false,
                LineKind::Empty | LineKind::Gcode => true,
            };
            if !harmless {
                let column = line.find('$').map_or(1, |k| k as u32 + 1);
                let e = kerf_gcode::Error::new(
                    n,
                    column,
                    kerf_gcode::ErrorKind::Unsupported {
                        what: format!(
                            "{:?} in a program converted for a grbl board (home the board before the program; `kerf unlock` clears an alarm)",
                            line.trim()
                        ),
                    },
                );
                let current = Current {
                    line: n,
                    text: line.as_bytes(),
                };
                errors.push_str(&error(&e, name, Some(&current)));
            }
            out.push('\n');
        } else {
            out.push_str(line);
            out.push('\n');
        }
    }
    if errors.is_empty() {
        Ok(out)
    } else {
        Err(errors.trim_end().to_string())
    }
}
