//! The RS274NGC language as LinuxCNC defines it: parameters, expressions,
//! O-word control flow and subroutines, Fanuc M98/M99, active comments.
//!
//! ```text
//! text --line::parse_line--> Line --Program (evaluate, control flow)--> Block --Machine--> Move
//! ```
//!
//! LinuxCNC evaluates a line's expressions while it reads the line, then
//! executes a numeric block; kerf does the same: [`Program`] turns each line
//! into a concrete [`Block`] and hands it to the [`Machine`] (the modal
//! [`Interpreter`](crate::Interpreter)), which never sees an expression.
//!
//! - [`expr`]: the expression tree, its parser and evaluation.
//! - [`line`]: one line read with the language (words with expressions,
//!   parameter settings, O-word statements, M98/M99).
//! - [`params`]: the parameter store and the parameter file.
//! - [`program`]: the executor (streaming, control flow, calls, messages).
//! - [`machine`]: what the executor needs from the interpreter, and its
//!   implementation for [`Interpreter`](crate::Interpreter).

pub mod expr;
pub mod line;
pub mod machine;
pub mod params;
pub mod program;

pub use expr::{BinOp, Expr, Func, Lookup, Param};
pub use line::{Control, Item, Keyword, Label, Line, Target};
pub use machine::Machine;
pub use params::{Parameters, read_parameter_file, write_parameter_file};
pub use program::{Options, Program};

use crate::block::Block;
use crate::canonical::Move;
use crate::error::{Error, Warning};

/// What an active comment says.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum MessageKind {
    /// `(MSG, ...)`: for the operator's display.
    Msg,
    /// `(DEBUG, ...)`, with parameters substituted (shown while #5599 is 1).
    Debug,
    /// `(PRINT, ...)`, with parameters substituted (LinuxCNC prints it on
    /// standard output).
    Print,
}

impl MessageKind {
    pub fn name(self) -> &'static str {
        match self {
            MessageKind::Msg => "MSG",
            MessageKind::Debug => "DEBUG",
            MessageKind::Print => "PRINT",
        }
    }
}

/// A message from the program, in execution order with its moves.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Message {
    pub kind: MessageKind,
    /// The text after the comma, as written (DEBUG and PRINT with `#`
    /// parameters replaced by their values).
    pub text: String,
    /// Source line of the comment.
    pub line: u32,
    /// The subroutine file it is in (None: the program itself).
    pub file: Option<String>,
}

/// Where a program's output goes, block by block.
pub trait Sink {
    /// An executed block (concrete numbers) and the moves it produced; the
    /// sink may take the moves.
    fn block(&mut self, block: &Block, moves: &mut Vec<Move>);
    fn message(&mut self, message: Message);
    fn warning(&mut self, warning: Warning);
    fn error(&mut self, error: Error);
}

/// A sink that keeps everything, in order.
#[derive(Debug, Default)]
pub struct Collect {
    pub blocks: usize,
    pub moves: Vec<Move>,
    pub messages: Vec<Message>,
    pub warnings: Vec<Warning>,
    pub errors: Vec<Error>,
    /// Moves, messages, warnings and errors interleaved as they came.
    pub events: Vec<Event>,
}

/// One output of a program, for sinks that keep the order.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    Move(Box<Move>),
    Message(Message),
    Warning(Warning),
    Error(Error),
}

impl Sink for Collect {
    fn block(&mut self, _: &Block, moves: &mut Vec<Move>) {
        self.blocks += 1;
        for m in moves.iter() {
            self.events.push(Event::Move(Box::new(m.clone())));
        }
        self.moves.append(moves);
    }
    fn message(&mut self, message: Message) {
        self.events.push(Event::Message(message.clone()));
        self.messages.push(message);
    }
    fn warning(&mut self, warning: Warning) {
        self.events.push(Event::Warning(warning.clone()));
        self.warnings.push(warning);
    }
    fn error(&mut self, error: Error) {
        self.events.push(Event::Error(error.clone()));
        self.errors.push(error);
    }
}

/// A subroutine file found on the subroutine path.
#[derive(Debug, Clone)]
pub struct SubroutineFile {
    /// How to name the file in messages.
    pub path: String,
    pub text: Vec<u8>,
}

/// Finds the file that defines a subroutine (`o<name> call` looks for
/// `name.ngc`, `o123 call` for `123.ngc`). The CLI and kerfd implement it
/// over `[gcode] subroutine_path`; the library does no IO.
pub trait Subroutines {
    /// The file for subroutine `name` (lower case), None when there is none;
    /// `Err` when one exists but cannot be read.
    fn find(&mut self, name: &str) -> Option<Result<SubroutineFile, String>>;
}

/// No subroutine files.
pub struct NoSubroutines;

impl Subroutines for NoSubroutines {
    fn find(&mut self, _: &str) -> Option<Result<SubroutineFile, String>> {
        None
    }
}

/// Subroutine files held in memory (tests, fuzzing).
#[derive(Debug, Default, Clone)]
pub struct MemorySubroutines {
    pub files: Vec<(String, String)>,
}

impl Subroutines for MemorySubroutines {
    fn find(&mut self, name: &str) -> Option<Result<SubroutineFile, String>> {
        self.files
            .iter()
            .find(|(n, _)| n.as_str() == name)
            .map(|(n, text)| {
                Ok(SubroutineFile {
                    path: format!("{n}.ngc"),
                    text: text.as_bytes().to_vec(),
                })
            })
    }
}
