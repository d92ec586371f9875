//! The program executor: lines in, concrete blocks to the [`Machine`] out,
//! with parameters, O-word control flow, subroutines and messages.
//!
//! Execution model:
//!
//! - **Straight lines stream.** A line outside any O-word structure is
//!   evaluated and executed when it arrives and then forgotten, so a
//!   straight-line program runs in bounded memory. Plain lines (no `#`, `[`
//!   or O-word) take the parser's fast path and never see the language
//!   layer.
//! - **Structures run when complete.** An `if`, `while`, `do` or `repeat` at
//!   the top level is read (parsed and checked) up to its end and then
//!   executed as a whole, as LinuxCNC's MDI does; a `sub` is stored. Bodies
//!   are parsed once and executed from memory, never re-read.
//! - **Subroutines** are looked up when called: defined earlier, in a file
//!   on the subroutine path ([`Subroutines`]), or, in file mode, defined
//!   later in the program (Fanuc `M98` calls a program that follows it): the
//!   executor then reads ahead, keeping the lines it passes, until the
//!   definition is complete, runs the call and goes on with the kept lines.
//! - **Every loop ends**: blocks executed inside structures and calls are
//!   counted per top-level statement; past [`Options::max_blocks`] the
//!   statement stops with an error at the innermost loop's line.
//! - **Errors** keep the line and column of the source, inside subroutines
//!   too, with the file and the chain of calls ([`crate::error::Context`]).
//!   A statement that fails stops; in interactive mode (kerfd) the machine
//!   and the parameters are put back as they were before it, so nothing of
//!   it is half-executed.

use std::collections::{HashMap, HashSet, VecDeque};
use std::sync::Arc;

use crate::block::Block;
use crate::canonical::Move;
use crate::error::{CallSite, Context, Error, ErrorKind, Warning, WarningKind};
use crate::lang::expr::{EvalError, Expr, Lookup, close_to_integer, parameter_number};
use crate::lang::line::{self, Control, Item, Keyword, Label, Line, Target};
use crate::lang::machine::Machine;
use crate::lang::params::{DEBUG_SWITCH, Parameters, is_read_only};
use crate::lang::{Message, MessageKind, Sink, SubroutineFile, Subroutines};
use crate::parse;

/// How the executor runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Most blocks one top-level statement may execute inside loops and
    /// subroutine calls (an endless loop stops here with an error).
    pub max_blocks: u64,
    /// Interactive (kerfd): no reading ahead for subroutines defined later,
    /// a failed statement is undone, a subroutine may be redefined. File
    /// mode (`kerf check`, `kerf run`): the program is read to its end.
    pub interactive: bool,
    /// Deepest subroutine nesting (LinuxCNC: 10 call levels, the main
    /// program being the first).
    pub max_call_depth: usize,
    /// `#<_task>`: 1 when the program drives a machine, 0 when it is only
    /// checked (LinuxCNC's preview).
    pub task: bool,
}

/// Default of [`Options::max_blocks`].
pub const DEFAULT_MAX_BLOCKS: u64 = 10_000_000;

impl Default for Options {
    fn default() -> Self {
        Self {
            max_blocks: DEFAULT_MAX_BLOCKS,
            interactive: false,
            max_call_depth: 10,
            task: true,
        }
    }
}

/// A line kept in memory: in a structure, a subroutine, or read ahead.
#[derive(Debug, Clone)]
struct Stored {
    file: u32,
    text: Box<str>,
    line: Line,
    /// It did not parse (the error has been reported).
    bad: bool,
}

/// A structure or subroutine body, compiled.
#[derive(Debug)]
struct Body {
    lines: Vec<Stored>,
    stmts: Vec<Stmt>,
    /// Subroutines it calls by a constant name.
    calls: Vec<Box<str>>,
}

#[derive(Debug)]
enum Stmt {
    Line(usize),
    If {
        arms: Vec<(usize, Vec<Stmt>)>,
        otherwise: Option<Vec<Stmt>>,
    },
    While {
        head: usize,
        body: Vec<Stmt>,
    },
    Do {
        head: usize,
        body: Vec<Stmt>,
        tail: usize,
    },
    Repeat {
        head: usize,
        body: Vec<Stmt>,
    },
}

#[derive(Debug)]
struct Sub {
    fanuc: bool,
    file: u32,
    line: u32,
    body: Arc<Body>,
    /// Index of the `endsub` / `M99` line in `body.lines`.
    end: usize,
    /// First line with an error (file, line): calling it is an error.
    bad: Option<u32>,
}

/// What ends the execution of a list of statements early.
#[derive(Debug, Clone, PartialEq)]
enum Flow {
    Next,
    Break(Box<str>),
    Continue(Box<str>),
    Return,
    /// M2, M30 or `%`: the program has ended.
    End,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum OpenKind {
    If { has_else: bool },
    While,
    Do,
    Repeat,
}

#[derive(Debug, Clone)]
struct Open {
    kind: OpenKind,
    label: Box<str>,
    line: u32,
    column: u32,
}

#[derive(Debug, Clone, PartialEq)]
enum Recording {
    /// `o<name> sub` ... `endsub`, or Fanuc `O<n>` ... `M99`.
    Sub { name: Box<str>, fanuc: bool },
    /// A top-level if / while / do / repeat.
    Control,
}

/// A structure being read up to its end.
#[derive(Debug)]
struct Recorder {
    what: Recording,
    file: u32,
    lines: Vec<Stored>,
    open: Vec<Open>,
    /// Line of the first error inside.
    bad: Option<u32>,
}

enum Progress {
    More,
    Complete,
}

impl Recorder {
    fn start(what: Recording, first: Stored) -> Self {
        let mut r = Recorder {
            what,
            file: first.file,
            lines: Vec::new(),
            open: Vec::new(),
            bad: None,
        };
        if let Recording::Control = r.what
            && let Some((Label::Name(label), kw, column)) = first.line.oword()
        {
            let kind = match kw {
                Keyword::If(_) => OpenKind::If { has_else: false },
                Keyword::While(_) => OpenKind::While,
                Keyword::Do => OpenKind::Do,
                _ => OpenKind::Repeat,
            };
            r.open.push(Open {
                kind,
                label: label.clone(),
                line: first.line.line(),
                column,
            });
        }
        if first.bad {
            r.bad = Some(first.line.line());
        }
        r.lines.push(first);
        r
    }

    fn first_line(&self) -> u32 {
        self.lines.first().map_or(0, |s| s.line.line())
    }

    fn first_column(&self) -> u32 {
        self.lines
            .first()
            .and_then(|s| s.line.control.as_ref().map(Control::column))
            .unwrap_or(1)
    }

    /// Adds a line; errors in the structure go to `errors`.
    fn push(&mut self, s: Stored, errors: &mut Vec<Error>) -> Progress {
        let line = s.line.line();
        if s.bad {
            self.bad.get_or_insert(line);
            self.lines.push(s);
            return Progress::More;
        }
        let mut problem: Option<(u32, String)> = None;
        let mut complete = false;
        let in_sub = matches!(self.what, Recording::Sub { .. });
        let fanuc = matches!(self.what, Recording::Sub { fanuc: true, .. });
        match &s.line.control {
            Some(Control::OWord {
                label,
                keyword,
                column,
            }) => {
                let column = *column;
                let name = label.name().unwrap_or("");
                let here = |open: &Open| open.label.as_ref() == name;
                match keyword {
                    Keyword::Sub => {
                        problem = Some((
                            column,
                            format!(
                                "o{} sub inside {}: subroutine definitions do not nest",
                                show(name),
                                self.describe()
                            ),
                        ));
                    }
                    Keyword::EndSub(_) => match &self.what {
                        Recording::Sub {
                            name: sub,
                            fanuc: false,
                        } if sub.as_ref() == name => {
                            if let Some(o) = self.open.last() {
                                problem = Some((
                                    column,
                                    format!(
                                        "o{} endsub inside o{} {} (line {}), which is not closed",
                                        show(name),
                                        show(&o.label),
                                        kind_word(o.kind),
                                        o.line
                                    ),
                                ));
                            }
                            complete = true;
                        }
                        _ => {
                            problem = Some((
                                column,
                                format!("o{} endsub does not end {}", show(name), self.describe()),
                            ));
                        }
                    },
                    Keyword::Return(_) => {
                        if !in_sub {
                            problem = Some((
                                column,
                                format!("o{} return outside a subroutine", show(name)),
                            ));
                        } else if fanuc {
                            problem = Some((
                                column,
                                "a Fanuc subprogram (O... M99) returns with M99, not o... return"
                                    .into(),
                            ));
                        }
                    }
                    Keyword::If(_) => self.open.push(Open {
                        kind: OpenKind::If { has_else: false },
                        label: name.into(),
                        line,
                        column,
                    }),
                    Keyword::ElseIf(_) | Keyword::Else => {
                        let is_else = matches!(keyword, Keyword::Else);
                        match self.open.last_mut() {
                            Some(Open {
                                kind: OpenKind::If { has_else },
                                label: l,
                                ..
                            }) if l.as_ref() == name => {
                                if *has_else {
                                    problem = Some((
                                        column,
                                        format!(
                                            "o{} {} after o{} else",
                                            show(name),
                                            keyword.word(),
                                            show(name)
                                        ),
                                    ));
                                }
                                if is_else {
                                    *has_else = true;
                                }
                            }
                            _ => {
                                problem = Some((
                                    column,
                                    format!(
                                        "o{} {} without o{} if{}",
                                        show(name),
                                        keyword.word(),
                                        show(name),
                                        self.innermost()
                                    ),
                                ));
                            }
                        }
                    }
                    Keyword::EndIf => {
                        problem =
                            self.close(name, column, keyword, |k| matches!(k, OpenKind::If { .. }));
                    }
                    Keyword::Do => self.open.push(Open {
                        kind: OpenKind::Do,
                        label: name.into(),
                        line,
                        column,
                    }),
                    Keyword::While(_) => {
                        if self
                            .open
                            .last()
                            .is_some_and(|o| o.kind == OpenKind::Do && here(o))
                        {
                            self.open.pop();
                        } else {
                            self.open.push(Open {
                                kind: OpenKind::While,
                                label: name.into(),
                                line,
                                column,
                            });
                        }
                    }
                    Keyword::EndWhile => {
                        problem = self.close(name, column, keyword, |k| k == OpenKind::While);
                    }
                    Keyword::Repeat(_) => self.open.push(Open {
                        kind: OpenKind::Repeat,
                        label: name.into(),
                        line,
                        column,
                    }),
                    Keyword::EndRepeat => {
                        problem = self.close(name, column, keyword, |k| k == OpenKind::Repeat);
                    }
                    Keyword::Break | Keyword::Continue => {
                        let ok = self
                            .open
                            .iter()
                            .any(|o| matches!(o.kind, OpenKind::While | OpenKind::Do) && here(o));
                        if !ok {
                            problem = Some((
                                column,
                                format!(
                                    "o{} {} is not inside an o{} while or o{} do loop",
                                    show(name),
                                    keyword.word(),
                                    show(name),
                                    show(name)
                                ),
                            ));
                        }
                    }
                    Keyword::Call(_) => {}
                }
            }
            Some(Control::M99 { column }) => {
                if fanuc {
                    complete = self.open.is_empty();
                } else if in_sub {
                    problem = Some((
                        *column,
                        "M99 inside an o... sub: O-word subroutines end with o... endsub or return"
                            .into(),
                    ));
                } else {
                    problem = Some((*column, "M99 outside a subprogram".into()));
                }
            }
            _ => {}
        }
        if let Some((column, reason)) = problem {
            self.bad.get_or_insert(line);
            errors.push(located(
                Error::new(line, column, ErrorKind::Structure { reason }),
                &s,
                &[],
                None,
            ));
        }
        self.lines.push(s);
        if complete || (self.what == Recording::Control && self.open.is_empty()) {
            Progress::Complete
        } else {
            Progress::More
        }
    }

    /// Closes the innermost structure if it is `name` of the right kind.
    fn close(
        &mut self,
        name: &str,
        column: u32,
        keyword: &Keyword,
        fits: impl Fn(OpenKind) -> bool,
    ) -> Option<(u32, String)> {
        match self.open.last() {
            Some(o) if fits(o.kind) && o.label.as_ref() == name => {
                self.open.pop();
                None
            }
            _ => {
                let msg = format!(
                    "o{} {} does not close{}",
                    show(name),
                    keyword.word(),
                    match self.open.last() {
                        Some(o) => format!(
                            " the innermost open structure, o{} {} (line {})",
                            show(&o.label),
                            kind_word(o.kind),
                            o.line
                        ),
                        None => " anything: no structure is open".into(),
                    }
                );
                // Recover: close the matching structure if there is one.
                if let Some(k) = self
                    .open
                    .iter()
                    .rposition(|o| fits(o.kind) && o.label.as_ref() == name)
                {
                    self.open.truncate(k);
                }
                let _ = column;
                Some((column, msg))
            }
        }
    }

    fn innermost(&self) -> String {
        match self.open.last() {
            Some(o) => format!(
                " (the innermost open structure is o{} {}, line {})",
                show(&o.label),
                kind_word(o.kind),
                o.line
            ),
            None => String::new(),
        }
    }

    fn describe(&self) -> String {
        match &self.what {
            Recording::Sub { name, fanuc: false } => {
                format!("o{} sub (line {})", show(name), self.first_line())
            }
            Recording::Sub { name, fanuc: true } => {
                format!("subprogram O{name} (line {})", self.first_line())
            }
            Recording::Control => match self.lines.first().and_then(|s| s.line.oword()) {
                Some((l, k, _)) => format!(
                    "o{} {} (line {})",
                    show(l.name().unwrap_or("")),
                    k.word(),
                    self.first_line()
                ),
                None => "a structure".into(),
            },
        }
    }
}

fn kind_word(k: OpenKind) -> &'static str {
    match k {
        OpenKind::If { .. } => "if",
        OpenKind::While => "while",
        OpenKind::Do => "do",
        OpenKind::Repeat => "repeat",
    }
}

/// `100` stays `100`, a name becomes `<name>`.
fn show(name: &str) -> String {
    if !name.is_empty() && name.bytes().all(|b| b.is_ascii_digit()) {
        name.to_string()
    } else {
        format!("<{name}>")
    }
}

/// Adds the file, the source text and the call chain to an error raised on
/// a stored line (unless a deeper call already did).
fn located(mut e: Error, s: &Stored, calls: &[CallSite], file: Option<&str>) -> Error {
    if e.context.is_none() {
        e.context = Some(Box::new(Context {
            file: file.map(str::to_string),
            source: Some(s.text.to_string()),
            calls: calls.to_vec(),
        }));
    }
    e
}

/// Compiles lines `from..to` of a checked structure into statements.
fn compile(lines: &[Stored], from: usize, to: usize) -> Vec<Stmt> {
    let mut i = from;
    compile_block(lines, &mut i, to, None)
}

fn label_of(s: &Stored) -> &str {
    s.line.oword().and_then(|(l, _, _)| l.name()).unwrap_or("")
}

/// Statements until a line that closes the enclosing structure `inner`.
fn compile_block(
    lines: &[Stored],
    i: &mut usize,
    to: usize,
    inner: Option<(OpenKind, &str)>,
) -> Vec<Stmt> {
    let mut out = Vec::new();
    while *i < to {
        let s = &lines[*i];
        let kw = s.line.oword().map(|(_, k, _)| k);
        let name = label_of(s);
        match kw {
            Some(Keyword::If(_)) => {
                let mut arms = vec![(*i, Vec::new())];
                let mut otherwise = None;
                *i += 1;
                let inner_if = Some((OpenKind::If { has_else: false }, name));
                arms[0].1 = compile_block(lines, i, to, inner_if);
                while *i < to {
                    let t = &lines[*i];
                    match t.line.oword().map(|(_, k, _)| k) {
                        Some(Keyword::ElseIf(_)) => {
                            let head = *i;
                            *i += 1;
                            let body = compile_block(lines, i, to, inner_if);
                            arms.push((head, body));
                        }
                        Some(Keyword::Else) => {
                            *i += 1;
                            otherwise = Some(compile_block(lines, i, to, inner_if));
                        }
                        _ => {
                            // endif
                            *i += 1;
                            break;
                        }
                    }
                }
                out.push(Stmt::If { arms, otherwise });
            }
            Some(Keyword::While(_)) if !matches!(inner, Some((OpenKind::Do, l)) if l == name) => {
                let head = *i;
                *i += 1;
                let body = compile_block(lines, i, to, Some((OpenKind::While, name)));
                *i += 1; // endwhile
                out.push(Stmt::While { head, body });
            }
            Some(Keyword::Do) => {
                let head = *i;
                *i += 1;
                let body = compile_block(lines, i, to, Some((OpenKind::Do, name)));
                let tail = (*i).min(to.saturating_sub(1));
                *i += 1; // while
                out.push(Stmt::Do { head, body, tail });
            }
            Some(Keyword::Repeat(_)) => {
                let head = *i;
                *i += 1;
                let body = compile_block(lines, i, to, Some((OpenKind::Repeat, name)));
                *i += 1; // endrepeat
                out.push(Stmt::Repeat { head, body });
            }
            Some(
                Keyword::ElseIf(_)
                | Keyword::Else
                | Keyword::EndIf
                | Keyword::EndWhile
                | Keyword::EndRepeat
                | Keyword::While(_),
            ) => return out,
            _ => {
                out.push(Stmt::Line(*i));
                *i += 1;
            }
        }
    }
    out
}

/// Subroutines a body calls by a constant name.
fn constant_calls(lines: &[Stored]) -> Vec<Box<str>> {
    let mut out: Vec<Box<str>> = Vec::new();
    for s in lines {
        let name = match &s.line.control {
            Some(Control::OWord {
                label: Label::Name(n),
                keyword: Keyword::Call(_),
                ..
            }) => Some(n.clone()),
            Some(Control::M98 {
                program: Expr::Num(p),
                ..
            }) => close_to_integer(*p).map(|n| n.to_string().into()),
            _ => None,
        };
        if let Some(n) = name
            && !out.contains(&n)
        {
            out.push(n);
        }
    }
    out
}

fn build_body(lines: Vec<Stored>, from: usize, to: usize) -> Body {
    let stmts = compile(&lines, from, to);
    let calls = constant_calls(&lines[from.min(lines.len())..to.min(lines.len())]);
    Body {
        lines,
        stmts,
        calls,
    }
}

#[derive(Debug)]
// Nearly every entry is a line: boxing them would cost an allocation each.
#[allow(clippy::large_enum_variant)]
enum Pending {
    Line(Stored),
    /// Taken by a definition found while reading ahead.
    Taken,
}

/// A top-level statement waiting for subroutines defined later.
#[derive(Debug)]
struct Waiting {
    body: Arc<Body>,
}

/// The loops and calls being executed, for the block limit's message.
#[derive(Debug, Clone)]
struct Site {
    /// Calls active when the loop or call began.
    depth: usize,
    file: u32,
    line: u32,
    column: u32,
    what: String,
    text: Box<str>,
}

struct Env<'a> {
    subs: &'a mut dyn Subroutines,
    sink: &'a mut dyn Sink,
}

/// The executor. See the module documentation.
#[derive(Debug, Clone)]
pub struct Program<M: Machine> {
    machine: M,
    params: Parameters,
    options: Options,
    /// Names of the files lines come from; 0 is the program itself.
    files: Vec<Option<Arc<str>>>,
    subs: HashMap<Box<str>, Arc<Sub>>,
    /// Subroutine files tried and not usable: None when there is none,
    /// else why it could not be used.
    no_file: HashMap<Box<str>, Option<ErrorKind>>,
    state: State,
    // Reused buffers.
    block: Block,
    numeric: Block,
    moves: Vec<Move>,
    warnings: Vec<Warning>,
    warned_comment: bool,
    // Execution of the current top-level statement.
    executed: u64,
    loops: Vec<Site>,
    calls: Vec<CallSite>,
    call_sites: Vec<Site>,
}

#[derive(Debug, Default)]
struct State {
    recording: Option<Recorder>,
    waiting: Option<Waiting>,
    pending: VecDeque<Pending>,
    /// The definition being read ahead, and where its lines start in
    /// `pending`.
    scan: Option<(Recorder, usize, Vec<Error>)>,
    /// The end of the program has been read: nothing waits any more.
    eof: bool,
}

impl Clone for State {
    fn clone(&self) -> Self {
        // The executor is cloned only between statements (kerfd's snapshot
        // of the whole machine); what is being read is not part of it.
        State::default()
    }
}

impl<M: Machine> Program<M> {
    pub fn new(machine: M, params: Parameters, options: Options) -> Self {
        Self {
            machine,
            params,
            options,
            files: vec![None],
            subs: HashMap::new(),
            no_file: HashMap::new(),
            state: State::default(),
            block: Block::default(),
            numeric: Block::default(),
            moves: Vec::new(),
            warnings: Vec::new(),
            warned_comment: false,
            executed: 0,
            loops: Vec::new(),
            calls: Vec::new(),
            call_sites: Vec::new(),
        }
    }

    pub fn machine(&self) -> &M {
        &self.machine
    }

    pub fn machine_mut(&mut self) -> &mut M {
        &mut self.machine
    }

    pub fn params(&self) -> &Parameters {
        &self.params
    }

    pub fn params_mut(&mut self) -> &mut Parameters {
        &mut self.params
    }

    pub fn options(&self) -> &Options {
        &self.options
    }

    /// The machine and the parameters, the executor dropped.
    pub fn into_parts(self) -> (M, Parameters) {
        (self.machine, self.params)
    }

    /// True while lines are being kept: a structure is open, or the program
    /// is read ahead for a subroutine.
    pub fn is_reading(&self) -> bool {
        self.state.recording.is_some() || self.state.waiting.is_some()
    }

    /// Forgets what is being read and every subroutine (a new program
    /// begins); parameters stay, as LinuxCNC keeps them between programs.
    pub fn reset(&mut self, machine: M) {
        self.machine = machine;
        self.state = State::default();
        self.subs.clear();
        self.no_file.clear();
        self.files.truncate(1);
        self.params.unwind();
        self.warned_comment = false;
    }

    /// Executes one line of the program (without its line end). `line` is
    /// its 1-based number. Moves, messages, warnings and errors go to
    /// `sink` in order.
    pub fn line(
        &mut self,
        line: u32,
        text: &[u8],
        subs: &mut dyn Subroutines,
        sink: &mut dyn Sink,
    ) {
        if self.machine.skip_deleted() && starts_with_slash(text) {
            return;
        }
        if self.state.recording.is_none() && self.state.waiting.is_none() {
            // The fast path: the plain parser reads the line into the kept
            // block; one that parses is plain G-code (no `#`, `[`, O-word:
            // the plain parser refuses those) and goes straight to the
            // machine, with nothing copied and no parameter work. What the
            // language reads of the machine (#5420-#5428, the modal
            // parameters) is asked of it when an expression reads it.
            match parse::parse_line_into(line, text, &mut self.block) {
                Ok(()) if !is_m98_m99(&self.block) => {
                    if self.machine.ended() || !may_be_active(&self.block) {
                        self.exec_plain(sink);
                    } else {
                        self.exec_kept_block(subs, sink);
                    }
                    return;
                }
                Ok(()) => {}
                Err(e) => {
                    if plain_error(e, text, sink) {
                        return;
                    }
                }
            }
        }
        self.language_line(line, text, subs, sink);
    }

    /// A line the plain parser could not read, or M98/M99, or any line
    /// while a structure is read: the language reads it.
    #[inline(never)]
    fn language_line(
        &mut self,
        line: u32,
        text: &[u8],
        subs: &mut dyn Subroutines,
        sink: &mut dyn Sink,
    ) {
        let mut env = Env { subs, sink };
        let stored = self.read(0, line, text, &mut env);
        if self.state.waiting.is_some() {
            self.read_ahead(stored, &mut env);
        } else {
            self.process(stored, &mut env);
        }
    }

    /// The fast path's block with a comment that may be MSG, DEBUG, PRINT
    /// or ABORT.
    #[inline(never)]
    fn exec_kept_block(&mut self, subs: &mut dyn Subroutines, sink: &mut dyn Sink) {
        let block = std::mem::take(&mut self.block);
        let mut env = Env { subs, sink };
        if let Err(e) = self.exec_block_top(&block, 0, &mut env) {
            env.sink.error(e);
        }
        self.block = block;
    }

    /// A line the caller could not read (too long, not text): the error is
    /// reported, and a structure being read counts it as a line with an
    /// error (so it does not run without it).
    pub fn line_error(&mut self, error: Error, subs: &mut dyn Subroutines, sink: &mut dyn Sink) {
        let line = error.line;
        sink.error(error);
        if self.state.recording.is_some() || self.state.waiting.is_some() {
            let mut env = Env { subs, sink };
            let s = Stored {
                file: 0,
                text: "".into(),
                line: Line::plain(Block::new(line)),
                bad: true,
            };
            if self.state.waiting.is_some() {
                self.read_ahead(s, &mut env);
            } else {
                self.process(s, &mut env);
            }
        }
    }

    /// The end of the program: what waits runs, what is open is an error,
    /// then the machine's own end.
    pub fn finish(&mut self, subs: &mut dyn Subroutines, sink: &mut dyn Sink) {
        let mut env = Env { subs, sink };
        // Nothing waits any more: a definition read ahead that never ended
        // is read again as the program's lines (and reported open), a call
        // still missing its subroutine runs and fails there.
        self.state.scan = None;
        self.state.eof = true;
        if let Some(w) = self.state.waiting.take() {
            self.run_top(w.body, &mut env);
        }
        self.replay(&mut env);
        if let Some(rec) = self.state.recording.take() {
            let first = rec.lines.first();
            let (what, end) = match &rec.what {
                Recording::Sub { name, fanuc: false } => (
                    format!("o{} sub", show(name)),
                    format!("o{} endsub", show(name)),
                ),
                Recording::Sub { name, fanuc: true } => (format!("O{name}"), "M99".into()),
                Recording::Control => match rec.open.last() {
                    Some(o) => (
                        format!(
                            "o{} {} at line {}",
                            show(&o.label),
                            kind_word(o.kind),
                            o.line
                        ),
                        match o.kind {
                            OpenKind::If { .. } => format!("o{} endif", show(&o.label)),
                            OpenKind::While => format!("o{} endwhile", show(&o.label)),
                            OpenKind::Do => format!("o{} while [...]", show(&o.label)),
                            OpenKind::Repeat => format!("o{} endrepeat", show(&o.label)),
                        },
                    ),
                    None => ("a structure".into(), "its end".into()),
                },
            };
            let (line, column) = match (rec.open.last(), &rec.what) {
                (Some(o), Recording::Control) => (o.line, o.column),
                _ => (rec.first_line(), rec.first_column()),
            };
            let mut e = Error::new(line, column, ErrorKind::Unterminated { what, end });
            if let Some(first) = first
                && first.file != 0
            {
                e = located(e, first, &[], self.file_name(first.file).as_deref());
            }
            env.sink.error(e);
        }
        if let Err(e) = self.machine.finish() {
            env.sink.error(e);
        }
        self.flush_warnings(&mut env);
    }

    fn file_name(&self, file: u32) -> Option<String> {
        self.files
            .get(file as usize)
            .and_then(|f| f.as_ref().map(|s| s.to_string()))
    }

    /// Reads a line into a stored line, reporting a parse error.
    fn read(&mut self, file: u32, line: u32, text: &[u8], env: &mut Env<'_>) -> Stored {
        let mut bad = false;
        let parsed = match parse::parse_line_into(line, text, &mut self.block) {
            Ok(()) if !is_m98_m99(&self.block) => Line::plain(self.block.clone()),
            Err(e) if !parse::needs_language(&e, text) => {
                bad = true;
                self.report_parse_error(e, file, text, env);
                Line::plain(Block::new(line))
            }
            _ => match line::parse_line(line, text) {
                Ok(l) => l,
                Err(e) => {
                    bad = true;
                    self.report_parse_error(e, file, text, env);
                    Line::plain(Block::new(line))
                }
            },
        };
        Stored {
            file,
            text: String::from_utf8_lossy(text).into(),
            line: parsed,
            bad,
        }
    }

    fn report_parse_error(&self, e: Error, file: u32, text: &[u8], env: &mut Env<'_>) {
        let e = if file == 0 {
            e
        } else {
            let s = Stored {
                file,
                text: String::from_utf8_lossy(text).into(),
                line: Line::default(),
                bad: true,
            };
            located(e, &s, &[], self.file_name(file).as_deref())
        };
        env.sink.error(e);
    }

    /// A line at the top level of the program (or replayed after reading
    /// ahead).
    fn process(&mut self, s: Stored, env: &mut Env<'_>) {
        if let Some(rec) = &mut self.state.recording {
            let mut errors = Vec::new();
            let progress = rec.push(s, &mut errors);
            for e in errors {
                env.sink.error(e);
            }
            if let Progress::Complete = progress
                && let Some(rec) = self.state.recording.take()
            {
                self.finish_recording(rec, env);
            }
            return;
        }
        if s.bad {
            return;
        }
        let line = s.line.line();
        match &s.line.control {
            Some(Control::OWord {
                label,
                keyword,
                column,
            }) => {
                let column = *column;
                match keyword {
                    Keyword::Sub => {
                        let name = label.name().unwrap_or("").into();
                        self.state.recording =
                            Some(Recorder::start(Recording::Sub { name, fanuc: false }, s));
                    }
                    Keyword::If(_) | Keyword::While(_) | Keyword::Do | Keyword::Repeat(_) => {
                        self.state.recording = Some(Recorder::start(Recording::Control, s));
                    }
                    Keyword::Call(_) => {
                        let body = Arc::new(build_body(vec![s], 0, 1));
                        self.run_statement(body, line, column, env);
                    }
                    _ => {
                        if self.machine.ended() {
                            self.machine.skipped_after_end(line, column);
                            self.flush_warnings(env);
                            return;
                        }
                        let name = label.name().unwrap_or("");
                        let reason = match keyword {
                            Keyword::EndSub(_) | Keyword::Return(_) => format!(
                                "o{} {} outside a subroutine definition",
                                show(name),
                                keyword.word()
                            ),
                            Keyword::Break | Keyword::Continue => format!(
                                "o{} {} outside a while or do loop",
                                show(name),
                                keyword.word()
                            ),
                            _ => format!(
                                "o{} {} without o{} {}",
                                show(name),
                                keyword.word(),
                                show(name),
                                match keyword {
                                    Keyword::EndWhile => "while",
                                    Keyword::EndRepeat => "repeat",
                                    _ => "if",
                                }
                            ),
                        };
                        let e = Error::new(line, column, ErrorKind::Structure { reason });
                        env.sink.error(self.top_error(e, &s));
                    }
                }
            }
            Some(Control::M98 { column, .. }) => {
                let column = *column;
                let body = Arc::new(build_body(vec![s], 0, 1));
                self.run_statement(body, line, column, env);
            }
            Some(Control::M99 { column }) => {
                if self.machine.ended() {
                    self.machine.skipped_after_end(line, *column);
                    self.flush_warnings(env);
                    return;
                }
                let e = Error::new(
                    line,
                    *column,
                    ErrorKind::Fanuc {
                        reason: "M99 in the main program: kerf does not run endless programs (M99 returns from a subprogram called with M98)".into(),
                    },
                );
                env.sink.error(self.top_error(e, &s));
            }
            None => {
                if s.line.items.is_empty() {
                    if let Err(e) = self.exec_block_top(&s.line.block, s.file, env) {
                        env.sink.error(self.top_error(e, &s));
                    }
                } else if self.machine.ended() {
                    // The machine warns about the words (once).
                    let _ = self.machine.execute(&s.line.block, &mut self.moves);
                    self.moves.clear();
                    self.flush_warnings(env);
                } else {
                    let snapshot = self.snapshot_for(&s.line);
                    match self.exec_words(&s, env) {
                        Ok(_) => {}
                        Err(e) => {
                            self.restore(snapshot);
                            env.sink.error(self.top_error(e, &s));
                        }
                    }
                }
            }
        }
    }

    /// An error on a stored top-level line, with its source.
    fn top_error(&self, e: Error, s: &Stored) -> Error {
        located(e, s, &[], self.file_name(s.file).as_deref())
    }

    fn snapshot_for(&self, line: &Line) -> Option<(M, Parameters)> {
        let assigns = line.items.iter().any(|i| matches!(i, Item::Assign { .. }));
        (self.options.interactive && assigns).then(|| (self.machine.clone(), self.params.clone()))
    }

    fn restore(&mut self, snapshot: Option<(M, Parameters)>) {
        if let Some((m, p)) = snapshot {
            self.machine = m;
            self.params = p;
        }
    }

    fn finish_recording(&mut self, rec: Recorder, env: &mut Env<'_>) {
        match rec.what.clone() {
            Recording::Sub { name, fanuc } => self.define(name, fanuc, rec, env),
            Recording::Control => {
                let line = rec.first_line();
                let column = rec.first_column();
                if let Some(bad) = rec.bad {
                    let last = rec.lines.last();
                    let (l, c) = last.map_or((line, column), |s| {
                        (
                            s.line.line(),
                            s.line.control.as_ref().map_or(1, Control::column),
                        )
                    });
                    let e = Error::new(
                        l,
                        c,
                        ErrorKind::NotExecuted {
                            what: rec.describe(),
                            line: bad,
                        },
                    );
                    let e = match last {
                        Some(s) => located(e, s, &[], self.file_name(s.file).as_deref()),
                        None => e,
                    };
                    env.sink.error(e);
                    return;
                }
                let n = rec.lines.len();
                let body = Arc::new(build_body(rec.lines, 0, n));
                self.run_statement(body, line, column, env);
            }
        }
    }

    /// Stores a subroutine.
    fn define(&mut self, name: Box<str>, fanuc: bool, rec: Recorder, env: &mut Env<'_>) {
        let line = rec.first_line();
        let column = rec.first_column();
        let file = rec.file;
        if let Some(old) = self.subs.get(&name)
            && !self.options.interactive
        {
            let e = Error::new(
                line,
                column,
                ErrorKind::Redefined {
                    name: show(&name),
                    line: old.line,
                    file: self.file_name(old.file),
                },
            );
            let e = match rec.lines.first() {
                Some(s) if s.file != 0 => located(e, s, &[], self.file_name(s.file).as_deref()),
                _ => e,
            };
            env.sink.error(e);
            return;
        }
        let n = rec.lines.len();
        let end = n.saturating_sub(1);
        let body = Arc::new(build_body(rec.lines, 1.min(n), end));
        self.subs.insert(
            name,
            Arc::new(Sub {
                fanuc,
                file,
                line,
                body,
                end,
                bad: rec.bad,
            }),
        );
    }

    /// A top-level statement with calls: resolves its subroutines first
    /// (reading ahead for those defined later), then runs it.
    fn run_statement(&mut self, body: Arc<Body>, line: u32, column: u32, env: &mut Env<'_>) {
        if self.machine.ended() {
            self.machine.skipped_after_end(line, column);
            self.flush_warnings(env);
            return;
        }
        let missing = self.missing(&body, env);
        if !missing.is_empty() && !self.options.interactive && !self.state.eof {
            self.state.waiting = Some(Waiting { body });
            return;
        }
        self.run_top(body, env);
    }

    /// Subroutines reachable from `body` by constant names that are not
    /// defined (after looking for their files).
    fn missing(&mut self, body: &Body, env: &mut Env<'_>) -> Vec<Box<str>> {
        let mut work: Vec<Box<str>> = body.calls.clone();
        let mut seen: HashSet<Box<str>> = HashSet::new();
        let mut missing = Vec::new();
        while let Some(n) = work.pop() {
            if !seen.insert(n.clone()) {
                continue;
            }
            if let Some(sub) = self.subs.get(&n) {
                work.extend(sub.body.calls.iter().cloned());
                continue;
            }
            if self.load_file(&n, env)
                && let Some(sub) = self.subs.get(&n)
            {
                work.extend(sub.body.calls.iter().cloned());
                continue;
            }
            missing.push(n);
        }
        missing
    }

    /// Looks for `name`'s file on the subroutine path and defines the
    /// subroutine from it. True when it is now defined.
    fn load_file(&mut self, name: &str, env: &mut Env<'_>) -> bool {
        if self.no_file.contains_key(name) {
            return false;
        }
        let file = match env.subs.find(name) {
            None => {
                self.no_file.insert(name.into(), None);
                return false;
            }
            Some(Err(reason)) => {
                let kind = ErrorKind::SubroutineFile {
                    reason: format!("o{}: {reason}", show(name)),
                };
                self.no_file.insert(name.into(), Some(kind));
                return false;
            }
            Some(Ok(f)) => f,
        };
        self.define_from_file(name, file, env)
    }

    fn define_from_file(&mut self, name: &str, file: SubroutineFile, env: &mut Env<'_>) -> bool {
        let id = self.files.len() as u32;
        self.files.push(Some(file.path.clone().into()));
        let mut rec: Option<Recorder> = None;
        let mut done = false;
        for (n, text) in parse::lines(&file.text) {
            if done {
                break;
            }
            if self.machine.skip_deleted() && starts_with_slash(text) {
                continue;
            }
            let s = self.read(id, n, text, env);
            match &mut rec {
                None => {
                    // Lines before the definition are skipped, as LinuxCNC
                    // skips to the sub.
                    if let Some((Label::Name(l), Keyword::Sub, _)) = s.line.oword()
                        && l.as_ref() == name
                    {
                        rec = Some(Recorder::start(
                            Recording::Sub {
                                name: name.into(),
                                fanuc: false,
                            },
                            s,
                        ));
                    }
                }
                Some(r) => {
                    let mut errors = Vec::new();
                    let p = r.push(s, &mut errors);
                    let fname = self.file_name(id);
                    for mut e in errors {
                        if let Some(c) = e.context.as_mut() {
                            c.file = fname.clone();
                        }
                        env.sink.error(e);
                    }
                    if let Progress::Complete = p {
                        done = true;
                    }
                }
            }
        }
        match rec {
            Some(r) if done => {
                self.define(name.into(), false, r, env);
                self.subs.contains_key(name)
            }
            Some(r) => {
                let kind = ErrorKind::SubroutineFile {
                    reason: format!(
                        "{}: o{} sub at line {} has no o{} endsub",
                        file.path,
                        show(name),
                        r.first_line(),
                        show(name)
                    ),
                };
                self.no_file.insert(name.into(), Some(kind));
                false
            }
            None => {
                let kind = ErrorKind::SubroutineFile {
                    reason: format!("{} does not define o{} sub", file.path, show(name)),
                };
                self.no_file.insert(name.into(), Some(kind));
                false
            }
        }
    }
}

impl<M: Machine> Program<M> {
    /// A line arriving while the program is read ahead for a subroutine.
    fn read_ahead(&mut self, s: Stored, env: &mut Env<'_>) {
        let index = self.state.pending.len();
        // Definitions are taken out of the lines read ahead.
        let scanned = s.clone();
        self.state.pending.push_back(Pending::Line(s));
        match &mut self.state.scan {
            None => {
                let start = match (&scanned.line.control, &scanned.line.block) {
                    (
                        Some(Control::OWord {
                            label: Label::Name(n),
                            keyword: Keyword::Sub,
                            ..
                        }),
                        _,
                    ) => Some(Recording::Sub {
                        name: n.clone(),
                        fanuc: false,
                    }),
                    (None, b) if b.words.is_empty() && b.program_number.is_some() => {
                        b.program_number.map(|n| Recording::Sub {
                            name: n.to_string().into(),
                            fanuc: true,
                        })
                    }
                    _ => None,
                };
                if let Some(what) = start {
                    self.state.scan = Some((Recorder::start(what, scanned), index, Vec::new()));
                }
            }
            Some((rec, _, errors)) => {
                if let Progress::Complete = rec.push(scanned, errors)
                    && let Some((rec, start, errors)) = self.state.scan.take()
                {
                    for e in errors {
                        env.sink.error(e);
                    }
                    for k in start..self.state.pending.len() {
                        self.state.pending[k] = Pending::Taken;
                    }
                    let (name, fanuc) = match &rec.what {
                        Recording::Sub { name, fanuc } => (name.clone(), *fanuc),
                        Recording::Control => return,
                    };
                    self.define(name, fanuc, rec, env);
                    self.try_resume(env);
                }
            }
        }
    }

    /// Runs the waiting statement once every subroutine it needs is
    /// defined, then the lines read ahead.
    fn try_resume(&mut self, env: &mut Env<'_>) {
        let Some(w) = self.state.waiting.take() else {
            return;
        };
        let body = w.body.clone();
        let missing = self.missing(&body, env);
        if !missing.is_empty() {
            self.state.waiting = Some(Waiting { body });
            return;
        }
        self.run_top(body, env);
        self.replay(env);
    }

    /// Processes the lines read ahead, until one of them waits again.
    fn replay(&mut self, env: &mut Env<'_>) {
        while self.state.waiting.is_none() {
            let Some(p) = self.state.pending.pop_front() else {
                break;
            };
            if let Pending::Line(s) = p {
                self.process(s, env);
            }
        }
        if self.state.waiting.is_some() {
            // The rest has been read already: scan it again for definitions.
            let rest: Vec<Pending> = self.state.pending.drain(..).collect();
            for p in rest {
                if let Pending::Line(s) = p {
                    if self.state.waiting.is_some() {
                        self.read_ahead(s, env);
                    } else {
                        self.process(s, env);
                    }
                }
            }
        }
    }

    /// Runs a top-level statement: counts its blocks, undoes it on error in
    /// interactive mode.
    fn run_top(&mut self, body: Arc<Body>, env: &mut Env<'_>) {
        let snapshot = self
            .options
            .interactive
            .then(|| (self.machine.clone(), self.params.clone()));
        self.executed = 0;
        let r = self.run(&body, &body.stmts, env);
        while !self.calls.is_empty() {
            self.calls.pop();
            let _ = self.machine.leave_call(0, &mut Vec::new());
        }
        self.params.unwind();
        self.loops.clear();
        self.call_sites.clear();
        if let Err(e) = r {
            self.restore(snapshot);
            env.sink.error(e);
        }
        self.flush_warnings(env);
    }

    fn flush_warnings(&mut self, env: &mut Env<'_>) {
        self.machine.take_warnings(&mut self.warnings);
        if !self.warnings.is_empty() {
            for w in self.warnings.drain(..) {
                env.sink.warning(w);
            }
        }
    }

    fn here(&self, s: &Stored) -> Option<String> {
        self.file_name(s.file)
    }

    /// An error raised on stored line `s`, with its place.
    fn at(&self, s: &Stored, e: Error) -> Error {
        located(e, s, &self.calls, self.here(s).as_deref())
    }

    fn eval_at(&self, s: &Stored, e: &Expr) -> Result<f64, Error> {
        let scope = Scope {
            prog: self,
            declared: &[],
            line: s.line.line(),
        };
        e.eval(&scope).map_err(|EvalError { column, kind }| {
            self.at(s, Error::new(s.line.line(), column, kind))
        })
    }

    /// Counts one executed block; past the limit, the innermost loop (or
    /// call) is reported.
    fn tick(&mut self, s: &Stored) -> Result<(), Error> {
        self.executed += 1;
        if self.executed <= self.options.max_blocks {
            return Ok(());
        }
        let site = self
            .loops
            .last()
            .or(self.call_sites.last())
            .cloned()
            .unwrap_or_else(|| Site {
                depth: self.calls.len(),
                file: s.file,
                line: s.line.line(),
                column: 1,
                what: "this statement".into(),
                text: s.text.clone(),
            });
        let e = Error::new(
            site.line,
            site.column,
            ErrorKind::BlockLimit {
                max: self.options.max_blocks,
                what: site.what.clone(),
            },
        );
        let calls = self.calls[..site.depth.min(self.calls.len())].to_vec();
        let stored = Stored {
            file: site.file,
            text: site.text,
            line: Line::default(),
            bad: false,
        };
        Err(located(
            e,
            &stored,
            &calls,
            self.file_name(site.file).as_deref(),
        ))
    }

    fn run(&mut self, body: &Body, stmts: &[Stmt], env: &mut Env<'_>) -> Result<Flow, Error> {
        for stmt in stmts {
            let flow = match stmt {
                Stmt::Line(i) => {
                    let s = &body.lines[*i];
                    self.tick(s)?;
                    self.exec_line(s, env)?
                }
                Stmt::If { arms, otherwise } => {
                    let mut taken = None;
                    for (head, arm) in arms {
                        let s = &body.lines[*head];
                        self.tick(s)?;
                        let cond = match s.line.oword() {
                            Some((_, Keyword::If(c) | Keyword::ElseIf(c), _)) => c,
                            _ => continue,
                        };
                        if self.eval_at(s, cond)? != 0.0 {
                            taken = Some(arm);
                            break;
                        }
                    }
                    match taken.or(otherwise.as_ref()) {
                        Some(stmts) => self.run(body, stmts, env)?,
                        None => Flow::Next,
                    }
                }
                Stmt::While { head, body: inner } => {
                    let s = &body.lines[*head];
                    let label: Box<str> = label_of(s).into();
                    let cond = match s.line.oword() {
                        Some((_, Keyword::While(c), _)) => c,
                        _ => continue,
                    };
                    self.enter_loop(s, "while");
                    let flow = loop {
                        self.tick(s)?;
                        if self.eval_at(s, cond)? == 0.0 {
                            break Flow::Next;
                        }
                        match self.run(body, inner, env)? {
                            Flow::Next => {}
                            Flow::Continue(l) if l == label => {}
                            Flow::Break(l) if l == label => break Flow::Next,
                            other => break other,
                        }
                    };
                    self.loops.pop();
                    flow
                }
                Stmt::Do {
                    head,
                    body: inner,
                    tail,
                } => {
                    let s = &body.lines[*head];
                    let t = &body.lines[*tail];
                    let label: Box<str> = label_of(s).into();
                    let cond = match t.line.oword() {
                        Some((_, Keyword::While(c), _)) => c,
                        _ => continue,
                    };
                    self.enter_loop(s, "do");
                    let flow = loop {
                        self.tick(s)?;
                        match self.run(body, inner, env)? {
                            Flow::Next => {}
                            Flow::Continue(l) if l == label => {}
                            Flow::Break(l) if l == label => break Flow::Next,
                            other => break other,
                        }
                        self.tick(t)?;
                        if self.eval_at(t, cond)? == 0.0 {
                            break Flow::Next;
                        }
                    };
                    self.loops.pop();
                    flow
                }
                Stmt::Repeat { head, body: inner } => {
                    let s = &body.lines[*head];
                    let count = match s.line.oword() {
                        Some((_, Keyword::Repeat(c), _)) => self.eval_at(s, c)?,
                        _ => continue,
                    };
                    // LinuxCNC's round_to_int.
                    let count = (count + if count < 0.0 { -0.5 } else { 0.5 }).trunc();
                    self.enter_loop(s, "repeat");
                    let mut flow = Flow::Next;
                    let mut k = 0.0;
                    while k < count {
                        self.tick(s)?;
                        match self.run(body, inner, env)? {
                            Flow::Next => {}
                            other => {
                                flow = other;
                                break;
                            }
                        }
                        k += 1.0;
                    }
                    self.loops.pop();
                    flow
                }
            };
            if flow != Flow::Next {
                return Ok(flow);
            }
        }
        Ok(Flow::Next)
    }

    fn enter_loop(&mut self, s: &Stored, kind: &str) {
        let column = s.line.control.as_ref().map_or(1, Control::column);
        self.loops.push(Site {
            depth: self.calls.len(),
            file: s.file,
            line: s.line.line(),
            column,
            what: format!("the o{} {kind} loop", show(label_of(s))),
            text: s.text.clone(),
        });
    }

    /// One stored line: a call, a return, a break, or words.
    fn exec_line(&mut self, s: &Stored, env: &mut Env<'_>) -> Result<Flow, Error> {
        if s.bad {
            return Ok(Flow::Next);
        }
        match &s.line.control {
            Some(Control::OWord {
                label,
                keyword,
                column,
            }) => match keyword {
                Keyword::Call(args) => {
                    let name: Box<str> = match label {
                        Label::Name(n) => n.clone(),
                        Label::Computed(e) => {
                            let v = self.eval_at(s, e)?;
                            match close_to_integer(v) {
                                Some(n) if n >= 0 => n.to_string().into(),
                                _ => {
                                    return Err(self.at(
                                        s,
                                        Error::new(
                                            s.line.line(),
                                            column + 1,
                                            ErrorKind::BadOWordNumber { value: v },
                                        ),
                                    ));
                                }
                            }
                        }
                    };
                    let mut values = Vec::with_capacity(args.len());
                    for a in args {
                        values.push(self.eval_at(s, a)?);
                    }
                    self.call(&name, Some(&values), s, *column, env)
                }
                Keyword::Return(value) => {
                    self.set_return(s, value.as_ref())?;
                    Ok(Flow::Return)
                }
                Keyword::Break => Ok(Flow::Break(label_of(s).into())),
                Keyword::Continue => Ok(Flow::Continue(label_of(s).into())),
                _ => Ok(Flow::Next),
            },
            Some(Control::M98 {
                program,
                repeats,
                column,
            }) => {
                let p = self.eval_at(s, program)?;
                let name: Box<str> = match close_to_integer(p) {
                    Some(n) if n >= 0 => n.to_string().into(),
                    _ => {
                        return Err(self.at(
                            s,
                            Error::new(
                                s.line.line(),
                                *column,
                                ErrorKind::Fanuc {
                                    reason: format!("M98 P must be a program number (found {p})"),
                                },
                            ),
                        ));
                    }
                };
                let times = match repeats {
                    None => 1,
                    Some(l) => {
                        let v = self.eval_at(s, l)?;
                        match close_to_integer(v) {
                            Some(n) if n >= 0 => n,
                            _ => {
                                return Err(self.at(
                                    s,
                                    Error::new(
                                        s.line.line(),
                                        *column,
                                        ErrorKind::Fanuc {
                                            reason: format!(
                                                "M98 L (repeats) must be a whole number, 0 or more (found {v})"
                                            ),
                                        },
                                    ),
                                ));
                            }
                        }
                    }
                };
                for _ in 0..times {
                    if self.call(&name, None, s, *column, env)? == Flow::End {
                        return Ok(Flow::End);
                    }
                    self.tick(s)?;
                }
                Ok(Flow::Next)
            }
            Some(Control::M99 { .. }) => {
                self.params.value = 0.0;
                self.params.value_returned = false;
                Ok(Flow::Return)
            }
            None => self.exec_words(s, env).map_err(|e| self.at(s, e)),
        }
    }

    fn set_return(&mut self, s: &Stored, value: Option<&Expr>) -> Result<(), Error> {
        match value {
            Some(e) => {
                let v = self.eval_at(s, e)?;
                self.params.value = v;
                self.params.value_returned = true;
            }
            None => {
                self.params.value = 0.0;
                self.params.value_returned = false;
            }
        }
        Ok(())
    }

    /// Calls subroutine `name`: `args` for `o... call`, None for M98.
    fn call(
        &mut self,
        name: &str,
        args: Option<&[f64]>,
        s: &Stored,
        column: u32,
        env: &mut Env<'_>,
    ) -> Result<Flow, Error> {
        let line = s.line.line();
        let fail = |p: &Self, kind| Err(p.at(s, Error::new(line, column, kind)));
        if !self.subs.contains_key(name) {
            self.load_file(name, env);
        }
        let Some(sub) = self.subs.get(name).cloned() else {
            if let Some(Some(kind)) = self.no_file.get(name) {
                return fail(self, kind.clone());
            }
            return fail(
                self,
                ErrorKind::NotDefined {
                    name: show(name),
                    file: format!("{name}.ngc"),
                },
            );
        };
        match (args.is_some(), sub.fanuc) {
            (true, true) => {
                return fail(
                    self,
                    ErrorKind::Fanuc {
                        reason: format!(
                            "O{name} (line {}) is a Fanuc subprogram ending in M99: call it with M98 P{name}",
                            sub.line
                        ),
                    },
                );
            }
            (false, false) => {
                return fail(
                    self,
                    ErrorKind::Fanuc {
                        reason: format!(
                            "o{} sub (line {}) is an O-word subroutine: call it with o{} call",
                            show(name),
                            sub.line,
                            show(name)
                        ),
                    },
                );
            }
            _ => {}
        }
        if let Some(bad) = sub.bad {
            return fail(
                self,
                ErrorKind::SubroutineHasErrors {
                    name: show(name),
                    line: bad,
                    file: self.file_name(sub.file),
                },
            );
        }
        if self.params.call_level() + 1 >= self.options.max_call_depth {
            return fail(
                self,
                ErrorKind::CallDepth {
                    // The main program is the first of LinuxCNC's levels.
                    max: self.options.max_call_depth.saturating_sub(1),
                },
            );
        }
        self.params.enter(args);
        self.machine.enter_call();
        self.calls.push(CallSite {
            name: if sub.fanuc {
                format!("O{name}")
            } else {
                format!("o{}", show(name))
            },
            file: self.file_name(s.file),
            line,
            column,
        });
        self.call_sites.push(Site {
            // The call line belongs to the caller.
            depth: self.calls.len().saturating_sub(1),
            file: s.file,
            line,
            column,
            what: format!(
                "the calls of {}",
                if sub.fanuc {
                    format!("O{name}")
                } else {
                    format!("o{}", show(name))
                }
            ),
            text: s.text.clone(),
        });
        let r = self.run(&sub.body, &sub.body.stmts, env);
        let r = match r {
            Ok(Flow::Next) => {
                // Fell through to endsub (its value) or M99.
                let end = &sub.body.lines[sub.end.min(sub.body.lines.len().saturating_sub(1))];
                match end.line.oword() {
                    Some((_, Keyword::EndSub(v), _)) => {
                        let v = v.clone();
                        self.set_return(end, v.as_ref()).map(|()| Flow::Next)
                    }
                    _ => {
                        self.params.value = 0.0;
                        self.params.value_returned = false;
                        Ok(Flow::Next)
                    }
                }
            }
            Ok(Flow::Return) => Ok(Flow::Next),
            other => other,
        };
        self.call_sites.pop();
        self.calls.pop();
        self.params.leave();
        // M73's state comes back on return, with its spindle and coolant.
        let mut restored = std::mem::take(&mut self.moves);
        restored.clear();
        let left = self.machine.leave_call(line, &mut restored);
        if !restored.is_empty() {
            env.sink.block(&Block::new(line), &mut restored);
        }
        restored.clear();
        self.moves = restored;
        if let Err(kind) = left {
            return Err(self.at(s, Error::new(line, column, kind)));
        }
        r
    }

    /// The block just read into `self.block` by the fast path, with no
    /// active comment: what [`exec_block_top`](Self::exec_block_top) does
    /// for it, without moving the block out.
    #[inline]
    fn exec_plain(&mut self, sink: &mut dyn Sink) {
        match self.machine.execute(&self.block, &mut self.moves) {
            Ok(()) => {
                if !self.block.words.is_empty() {
                    sink.block(&self.block, &mut self.moves);
                }
                self.moves.clear();
                self.machine.take_warnings(&mut self.warnings);
                if !self.warnings.is_empty() {
                    for w in self.warnings.drain(..) {
                        sink.warning(w);
                    }
                }
            }
            Err(e) => report(e, sink),
        }
    }

    /// A top-level plain block (no expression, no parameter setting).
    fn exec_block_top(&mut self, block: &Block, file: u32, env: &mut Env<'_>) -> Result<(), Error> {
        if !self.machine.ended()
            && may_be_active(block)
            && let Some(e) = self.active_comment(block, file, env)
        {
            return Err(e);
        }
        self.machine.execute(block, &mut self.moves)?;
        if !block.words.is_empty() {
            env.sink.block(block, &mut self.moves);
        }
        self.moves.clear();
        self.flush_warnings(env);
        Ok(())
    }

    /// Words and parameter settings: evaluated left to right with the
    /// parameters as they were, settings applied, the comment, then the
    /// block.
    fn exec_words(&mut self, s: &Stored, env: &mut Env<'_>) -> Result<Flow, Error> {
        // The concrete block is built in a buffer kept between lines.
        let mut numeric = std::mem::take(&mut self.numeric);
        numeric.copy_from(&s.line.block);
        let r = self.exec_words_into(s, &mut numeric, env);
        self.numeric = numeric;
        r
    }

    fn exec_words_into(
        &mut self,
        s: &Stored,
        numeric: &mut Block,
        env: &mut Env<'_>,
    ) -> Result<Flow, Error> {
        let line = &s.line;
        let n = line.line();
        let err = |EvalError { column, kind }| Error::new(n, column, kind);
        let mut sets: Vec<(SetTarget, f64, u32)> = Vec::new();
        let mut declared: Vec<Box<str>> = Vec::new();
        for item in &line.items {
            match item {
                Item::Word { index, value } => {
                    let scope = self.scope(&declared, n);
                    let v = value.eval(&scope).map_err(err)?;
                    if let Some(w) = numeric.words.get_mut(*index) {
                        if v.abs() >= parse::MAX_MAGNITUDE {
                            return Err(Error::new(
                                n,
                                w.column,
                                ErrorKind::NumberOutOfRange { letter: w.letter },
                            ));
                        }
                        w.value = v + 0.0;
                    }
                }
                Item::Assign {
                    target,
                    value,
                    column,
                } => {
                    let target = match target {
                        Target::Numbered(index) => {
                            let scope = self.scope(&declared, n);
                            let v = index.eval(&scope).map_err(err)?;
                            let k = parameter_number(v, column + 1).map_err(err)?;
                            if is_read_only(k) {
                                return Err(Error::new(
                                    n,
                                    *column,
                                    ErrorKind::ReadOnlyParameter {
                                        name: format!("#{k}"),
                                    },
                                ));
                            }
                            SetTarget::Numbered(k)
                        }
                        Target::Named(name) => {
                            if self.is_predefined(name) {
                                return Err(Error::new(
                                    n,
                                    *column,
                                    ErrorKind::ReadOnlyParameter {
                                        name: format!("#<{name}>"),
                                    },
                                ));
                            }
                            // LinuxCNC creates the name as it reads the
                            // setting: later reads on the line see 0.
                            let known = self.scope(&declared, n).named(name).is_some();
                            if !known {
                                declared.push(name.clone());
                            }
                            SetTarget::Named(name.clone())
                        }
                    };
                    let scope = self.scope(&declared, n);
                    let v = value.eval(&scope).map_err(err)?;
                    sets.push((target, v, *column));
                }
            }
        }
        // Settings take effect after the whole line is read.
        for (target, v, column) in sets {
            match target {
                SetTarget::Numbered(k) => match self.machine.set_parameter(k, v) {
                    Ok(true) => {}
                    Ok(false) => self.params.set(k, v),
                    Err(kind) => return Err(Error::new(n, column, kind)),
                },
                SetTarget::Named(name) => self.params.set_named(&name, v),
            }
        }
        self.exec_block_top(numeric, s.file, env)?;
        Ok(if self.machine.ended() {
            Flow::End
        } else {
            Flow::Next
        })
    }

    fn scope<'a>(&'a self, declared: &'a [Box<str>], line: u32) -> Scope<'a, M> {
        Scope {
            prog: self,
            declared,
            line,
        }
    }

    fn is_predefined(&self, name: &str) -> bool {
        name.starts_with('_')
            && (PREDEFINED.contains(&name) || self.machine.named_parameter(name).is_some())
    }

    /// MSG, DEBUG, PRINT, ABORT: the last parenthesis comment of the block,
    /// as LinuxCNC reads it (`convert_comment`).
    fn active_comment(&mut self, block: &Block, file: u32, env: &mut Env<'_>) -> Option<Error> {
        let (c, text) = block.last_paren_comment()?;
        let trimmed = text.trim_start();
        // Case-insensitive, without a copy: most comments are not active.
        let starts = |prefix: &str| {
            trimmed
                .as_bytes()
                .get(..prefix.len())
                .is_some_and(|b| b.eq_ignore_ascii_case(prefix.as_bytes()))
        };
        let after = |prefix: &str| &trimmed[prefix.len()..];
        let message = |kind, text: String| Message {
            kind,
            text,
            line: block.line,
            file: self.file_name(file),
        };
        if starts("msg,") {
            env.sink
                .message(message(MessageKind::Msg, after("msg,").to_string()));
        } else if starts("debug,") {
            if self.params.get(DEBUG_SWITCH) > 0.0 {
                let t = self.expand(after("debug,"), block.line);
                env.sink.message(message(MessageKind::Debug, t));
            }
        } else if starts("print,") {
            let t = self.expand(after("print,"), block.line);
            env.sink.message(message(MessageKind::Print, t));
        } else if starts("abort,") {
            let t = self.expand(after("abort,"), block.line);
            return Some(Error::new(
                block.line,
                c.column,
                ErrorKind::Abort { message: t },
            ));
        } else if [
            "log,",
            "logopen,",
            "logappend,",
            "logclose",
            "probeopen",
            "probeclose",
            "py,",
            "pyrun,",
            "pyreload",
        ]
        .iter()
        .any(|p| starts(p))
            && !self.warned_comment
        {
            self.warned_comment = true;
            let head: String = trimmed
                .chars()
                .take(10)
                .collect::<String>()
                .to_ascii_lowercase();
            let what = head
                .split([',', ' '])
                .next()
                .unwrap_or("")
                .to_ascii_uppercase();
            env.sink.warning(Warning {
                line: block.line,
                column: c.column,
                kind: WarningKind::ActiveCommentIgnored { what },
            });
        }
        None
    }

    /// `#123`, `#<name>` and `%d %f %.Nf %lf` in DEBUG, PRINT and ABORT
    /// text (LinuxCNC's `convert_param_comment`).
    fn expand(&self, text: &str, line: u32) -> String {
        let scope = Scope {
            prog: self,
            declared: &[],
            line,
        };
        let b = text.as_bytes();
        let mut out = String::with_capacity(text.len() + 16);
        let mut decimals: usize = 6;
        let mut i = 0;
        while i < b.len() {
            match b[i] {
                b'%' => {
                    i += 1;
                    match b.get(i) {
                        Some(b'd') => {
                            decimals = 0;
                            i += 1;
                        }
                        Some(b'f') => {
                            decimals = 4;
                            i += 1;
                        }
                        Some(b'.') => {
                            i += 1;
                            match (b.get(i), b.get(i + 1)) {
                                (Some(d @ b'0'..=b'9'), Some(b'f')) => {
                                    decimals = usize::from(d - b'0');
                                    i += 2;
                                }
                                _ => out.push('.'),
                            }
                        }
                        _ => out.push('%'),
                    }
                }
                b'#' => {
                    i += 1;
                    let value = match b.get(i) {
                        Some(b'0'..=b'9') => {
                            let start = i;
                            while i < b.len() && b[i].is_ascii_digit() {
                                i += 1;
                            }
                            text[start..i]
                                .parse::<usize>()
                                .ok()
                                .filter(|&n| n < crate::lang::expr::PARAMETER_COUNT)
                                .map(|n| {
                                    if n == 0 {
                                        self.params.get(0)
                                    } else {
                                        scope.numbered(n)
                                    }
                                })
                        }
                        Some(b'<') => {
                            i += 1;
                            let mut name = String::new();
                            while i < b.len() && b[i] != b'>' && b[i] != b')' {
                                if !b[i].is_ascii_whitespace() {
                                    name.push(b[i].to_ascii_lowercase() as char);
                                }
                                i += 1;
                            }
                            if i < b.len() && b[i] == b'>' {
                                i += 1;
                            }
                            scope.named(&name)
                        }
                        _ => {
                            out.push('#');
                            continue;
                        }
                    };
                    match value {
                        Some(v) => {
                            let v = if v.abs() < crate::lang::expr::TOLERANCE_EQUAL {
                                0.0
                            } else {
                                v
                            };
                            let s = format!("{v:.decimals$}");
                            if s.len() >= 30 {
                                out.push_str("######");
                            } else {
                                out.push_str(&s);
                            }
                        }
                        None => out.push_str("######"),
                    }
                }
                _ => {
                    // Copy one UTF-8 character.
                    let ch = text[i..].chars().next().unwrap_or('\u{FFFD}');
                    out.push(ch);
                    i += ch.len_utf8().max(1);
                }
            }
        }
        out
    }
}

/// Where a parameter setting stores its value.
enum SetTarget {
    Numbered(usize),
    Named(Box<str>),
}

/// The executor's own read-only named parameters.
const PREDEFINED: [&str; 8] = [
    "_value",
    "_value_returned",
    "_call_level",
    "_remap_level",
    "_line",
    "_vmajor",
    "_vminor",
    "_task",
];

/// What expressions of a line see.
struct Scope<'a, M: Machine> {
    prog: &'a Program<M>,
    /// Names set earlier on this line that did not exist (read as 0).
    declared: &'a [Box<str>],
    line: u32,
}

impl<M: Machine> Lookup for Scope<'_, M> {
    fn numbered(&self, n: usize) -> f64 {
        self.prog
            .machine
            .parameter(n)
            .unwrap_or_else(|| self.prog.params.get(n))
    }

    fn named(&self, name: &str) -> Option<f64> {
        let p = &self.prog.params;
        if name.starts_with('_') {
            let own = match name {
                "_value" => Some(p.value),
                "_value_returned" => Some(f64::from(u8::from(p.value_returned))),
                "_call_level" => Some(p.call_level() as f64),
                "_remap_level" => Some(0.0),
                "_line" => Some(f64::from(self.line)),
                // The LinuxCNC language version kerf reads.
                "_vmajor" => Some(2.9),
                "_vminor" => Some(0.0),
                "_task" => Some(f64::from(u8::from(self.prog.options.task))),
                _ => None,
            };
            if own.is_some() {
                return own;
            }
            if let Some(v) = self.prog.machine.named_parameter(name) {
                return Some(v);
            }
        }
        p.named(name).or_else(|| {
            self.declared
                .iter()
                .any(|d| d.as_ref() == name)
                .then_some(0.0)
        })
    }
}

#[inline]
fn starts_with_slash(text: &[u8]) -> bool {
    text.iter()
        .find(|b| !matches!(b, b' ' | b'\t'))
        .is_some_and(|&b| b == b'/')
}

/// The plain parser's error on a line of the fast path: reported (true)
/// unless the language reads the line (`#`, `[`, an O-word...).
#[cold]
#[inline(never)]
fn plain_error(e: Error, text: &[u8], sink: &mut dyn Sink) -> bool {
    let plain = !parse::needs_language(&e, text);
    if plain {
        sink.error(e);
    }
    plain
}

#[cold]
#[inline(never)]
fn report(e: Error, sink: &mut dyn Sink) {
    sink.error(e);
}

/// The block's last parenthesis comment may be an active one (MSG, DEBUG,
/// PRINT, ABORT, or one kerf warns about): it starts, after blanks, with the
/// first two letters of one (see [`Program::active_comment`]). Two bytes
/// looked at; most comments are not active.
#[inline]
fn may_be_active(block: &Block) -> bool {
    let Some((_, text)) = block.last_paren_comment() else {
        return false;
    };
    // `str::trim_start` on ASCII; a byte beyond ASCII may start a Unicode
    // blank, so that comment is left to `active_comment`.
    let b = text.as_bytes();
    let start = b
        .iter()
        .position(|c| !matches!(c, b' ' | b'\t' | b'\n' | b'\r' | b'\x0b' | b'\x0c'))
        .unwrap_or(b.len());
    match &b[start..] {
        [a, ..] if !a.is_ascii() => true,
        [a, b, ..] => matches!(
            [a.to_ascii_lowercase(), b.to_ascii_lowercase()],
            [b'm', b's'] | [b'd', b'e'] | [b'p', b'r' | b'y'] | [b'a', b'b'] | [b'l', b'o']
        ),
        _ => false,
    }
}

/// A block whose first word is M98 or M99 (the language layer reads it).
#[inline]
fn is_m98_m99(b: &Block) -> bool {
    b.words
        .first()
        .is_some_and(|w| w.letter == 'M' && (w.value == 98.0 || w.value == 99.0))
}

#[cfg(test)]
mod tests {
    use super::may_be_active;
    use crate::block::{Block, CommentKind};

    fn with_comments(comments: &[(CommentKind, &str)]) -> Block {
        let mut b = Block::new(1);
        b.push_word('G', 1.0, 1);
        for (kind, text) in comments {
            b.push_comment(*kind, text, 4);
        }
        b
    }

    /// The fast path's filter lets through every comment that
    /// `active_comment` acts on, whatever its case and leading blanks.
    #[test]
    fn every_active_comment_passes_the_filter() {
        let prefixes = [
            "msg,",
            "debug,",
            "print,",
            "abort,",
            "log,",
            "logopen,",
            "logappend,",
            "logclose",
            "probeopen",
            "probeclose",
            "py,",
            "pyrun,",
            "pyreload",
        ];
        for p in prefixes {
            for lead in ["", " ", "\t  ", "\u{a0}", "\u{2003} "] {
                for text in [p.to_string(), p.to_ascii_uppercase(), {
                    let mut c = p.chars();
                    c.next().map_or(String::new(), |f| {
                        f.to_ascii_uppercase().to_string() + c.as_str()
                    })
                }] {
                    let t = format!("{lead}{text} words");
                    let b = with_comments(&[(CommentKind::Paren, &t)]);
                    assert!(may_be_active(&b), "({t}) must reach active_comment");
                    // The last parenthesis comment counts, not a semicolon one.
                    let b = with_comments(&[
                        (CommentKind::Paren, "pass 1"),
                        (CommentKind::Paren, &t),
                        (CommentKind::Semicolon, "pass 2"),
                    ]);
                    assert!(may_be_active(&b), "({t}) last must reach active_comment");
                }
            }
        }
    }

    #[test]
    fn plain_comments_stay_on_the_fast_path() {
        for t in ["pass 12", "", " ", "m", "tool change", "  (nested", "x"] {
            let b = with_comments(&[(CommentKind::Paren, t)]);
            assert!(!may_be_active(&b), "({t})");
        }
        // Only the last parenthesis comment is read (LinuxCNC's rule).
        let b = with_comments(&[
            (CommentKind::Paren, "MSG, first"),
            (CommentKind::Paren, "last"),
        ]);
        assert!(!may_be_active(&b));
        let b = with_comments(&[(CommentKind::Semicolon, "MSG, not a paren comment")]);
        assert!(!may_be_active(&b));
        assert!(!may_be_active(&with_comments(&[])));
    }
}
