//! kerf-gcode: G-code text in, canonical moves out. No IO.
//!
//! ```text
//! text --parse_line_into--> Block --Interpreter::block--> Vec<Move>
//! ```
//!
//! Modules:
//! - [`canonical`]: the canonical moves the interpreter emits, the spine of the
//!   whole pipeline (every later stage consumes these types).
//! - [`block`]: [`Block`] (the words of one line, as written) and its printer
//!   (`Display`), which writes G-code that parses back to the same block.
//! - [`parse`]: the nom parser, one line at a time or a whole program.
//! - [`interp`]: the RS274NGC modal interpreter ([`Interpreter`], [`Config`]),
//!   Fanuc G06.2, LinuxCNC G6.2 and G5.2/G5.3 NURBS included; its G and M
//!   codes by name ([`interp::codes`]) and the machine state that outlives a
//!   program ([`MachineState`]: work offsets, G92, G28/G30, tools, probe).
//! - [`lang`]: the RS274NGC language (parameters, expressions, O-word
//!   control flow, subroutines, messages): [`Program`] evaluates each line
//!   into a concrete [`Block`] for the interpreter.
//! - [`error`]: the one error type ([`Error`], [`ErrorKind`] with stable codes)
//!   and the warnings.

pub mod block;
pub mod canonical;
pub mod diagnostic;
pub mod error;
pub mod interp;
pub mod lang;
pub mod parse;

pub use block::{Block, Comment, CommentKind, Word};
pub use canonical::{
    ArcMove, Axis, Input, IoCommand, Linear, Move, MoveKind, NurbsDialect, NurbsMove, PathControl,
    Plane, Position, ProbeMode, Spindle, WaitMode,
};
pub use error::{
    CallSite, Context, ERROR_CODES, Error, ErrorKind, WARNING_CODES, Warning, WarningKind,
};
pub use interp::codes::{GCode, MCode};
pub use interp::machine::{
    COORDINATE_SYSTEMS, MachineState, ParameterError, ProbeResult, Tool, ToolTable,
};
pub use interp::state_file::{STATE_FILE_VERSION, StateFile};
pub use interp::{
    CompSide, Config, FeedMode, Interpreter, ModalState, Motion, RetractMode, SpindleMode,
    linuxcnc_g52_knots,
};
pub use lang::{
    Collect, Event, Machine, MemorySubroutines, Message, MessageKind, NoSubroutines, Options,
    Parameters, Program, Sink, SubroutineFile, Subroutines,
};
pub use parse::{MAX_LINE_BYTES, lines, parse, parse_line, parse_line_into};
