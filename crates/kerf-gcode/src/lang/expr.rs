//! Expressions: `[ ... ]` with LinuxCNC's binary operators, their precedence
//! and its unary functions, parameter references `#n`, `##n`, `#[expr]`,
//! `#<name>`; parsed once into an [`Expr`] tree, evaluated against a
//! [`Lookup`] each time the line executes.
//!
//! The grammar is LinuxCNC's (`read_real_value`, `read_real_expression`,
//! `read_operation`, `read_unary` in `src/emc/rs274ngc/interp_read.cc`),
//! read over the line as LinuxCNC reads it: lower case, without white space
//! outside comments (see [`super::line`]):
//!
//! ```text
//! value     = "[" expr "]" | "#" param | sign value | function | number
//! sign      = "+" | "-"          (a sign before a digit or "." is the number's own)
//! param     = "<" name ">" | value           (a value close to a whole number)
//! function  = name "[" expr "]"  |  "atan" "[" expr "]" "/" "[" expr "]"
//!           | "exists" "[" "#" param "]"
//! expr      = value ( binop value )*
//! binop     = "**"  >  "*" "/" "mod"  >  "+" "-"  >  "eq" "ne" "gt" "ge" "lt" "le"
//!           >  "and" "or" "xor"                (each level left-associative)
//! ```
//!
//! Evaluation follows `execute_binary1`, `execute_binary2` and
//! `execute_unary` (`interp_execute.cc`): angles in degrees, `EQ NE LE GE`
//! within 1e-6, `MOD` always non-negative, logical operators give 1 or 0,
//! `ROUND` half away from zero, `FIX` floor, `FUP` ceiling. Every result must
//! be a finite number; what LinuxCNC refuses (division by zero, the square
//! root of a negative number, `ACOS` of 2, a negative number to a fractional
//! power) is an error at the operator's column.

use crate::error::ErrorKind;
use crate::parse::scan_number;

/// Two values closer than this compare equal (LinuxCNC's TOLERANCE_EQUAL).
pub const TOLERANCE_EQUAL: f64 = 1e-6;

/// Brackets, signs and `#` may nest this deep (keeps parsing and evaluation off
/// the end of the stack on hostile input; LinuxCNC's lines are 256 bytes).
pub const MAX_DEPTH: u32 = 256;

/// Highest parameter number plus one (LinuxCNC's RS274NGC_MAX_PARAMETERS).
pub const PARAMETER_COUNT: usize = 5602;

/// A binary operator, by precedence group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Pow,
    Mul,
    Div,
    Mod,
    Add,
    Sub,
    Eq,
    Ne,
    Gt,
    Ge,
    Lt,
    Le,
    And,
    Or,
    Xor,
}

impl BinOp {
    /// Binding strength: 6 binds tightest (`**`), 2 loosest (`AND OR XOR`).
    pub fn precedence(self) -> u8 {
        use BinOp::*;
        match self {
            Pow => 6,
            Mul | Div | Mod => 5,
            Add | Sub => 4,
            Eq | Ne | Gt | Ge | Lt | Le => 3,
            And | Or | Xor => 2,
        }
    }

    /// As written in G-code.
    pub fn symbol(self) -> &'static str {
        use BinOp::*;
        match self {
            Pow => "**",
            Mul => "*",
            Div => "/",
            Mod => "MOD",
            Add => "+",
            Sub => "-",
            Eq => "EQ",
            Ne => "NE",
            Gt => "GT",
            Ge => "GE",
            Lt => "LT",
            Le => "LE",
            And => "AND",
            Or => "OR",
            Xor => "XOR",
        }
    }

    pub const ALL: [BinOp; 15] = [
        BinOp::Pow,
        BinOp::Mul,
        BinOp::Div,
        BinOp::Mod,
        BinOp::Add,
        BinOp::Sub,
        BinOp::Eq,
        BinOp::Ne,
        BinOp::Gt,
        BinOp::Ge,
        BinOp::Lt,
        BinOp::Le,
        BinOp::And,
        BinOp::Or,
        BinOp::Xor,
    ];
}

/// A unary function `NAME[arg]` (ATAN and EXISTS have their own forms).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    Abs,
    Acos,
    Asin,
    Cos,
    Exp,
    Fix,
    Fup,
    Ln,
    Round,
    Sin,
    Sqrt,
    Tan,
}

impl Func {
    pub const ALL: [Func; 12] = [
        Func::Abs,
        Func::Acos,
        Func::Asin,
        Func::Cos,
        Func::Exp,
        Func::Fix,
        Func::Fup,
        Func::Ln,
        Func::Round,
        Func::Sin,
        Func::Sqrt,
        Func::Tan,
    ];

    pub fn name(self) -> &'static str {
        use Func::*;
        match self {
            Abs => "ABS",
            Acos => "ACOS",
            Asin => "ASIN",
            Cos => "COS",
            Exp => "EXP",
            Fix => "FIX",
            Fup => "FUP",
            Ln => "LN",
            Round => "ROUND",
            Sin => "SIN",
            Sqrt => "SQRT",
            Tan => "TAN",
        }
    }

    /// The function's value, or why there is none.
    pub fn apply(self, x: f64) -> Result<f64, &'static str> {
        use Func::*;
        Ok(match self {
            Abs => x.abs(),
            Acos => {
                if !(-1.0..=1.0).contains(&x) {
                    return Err("the argument of ACOS must be from -1 to 1");
                }
                to_degrees(x.acos())
            }
            Asin => {
                if !(-1.0..=1.0).contains(&x) {
                    return Err("the argument of ASIN must be from -1 to 1");
                }
                to_degrees(x.asin())
            }
            Cos => to_radians(x).cos(),
            Exp => x.exp(),
            Fix => x.floor(),
            Fup => x.ceil(),
            Ln => {
                if x <= 0.0 {
                    return Err("the argument of LN must be positive");
                }
                x.ln()
            }
            // LinuxCNC: (int)(x + 0.5) or (int)(x - 0.5); trunc avoids the
            // int overflow and keeps the addition's rounding.
            Round => (x + if x < 0.0 { -0.5 } else { 0.5 }).trunc(),
            Sin => to_radians(x).sin(),
            Sqrt => {
                if x < 0.0 {
                    return Err("the argument of SQRT must not be negative");
                }
                x.sqrt()
            }
            Tan => to_radians(x).tan(),
        })
    }
}

/// π as a double-double (hi + lo), for degree conversions as exact as
/// LinuxCNC's long double `M_PIl`.
const PI_HI: f64 = std::f64::consts::PI;
const PI_LO: f64 = 1.224_646_799_147_353_2e-16;

/// `x·π/180`, rounded once (LinuxCNC computes it in long double).
pub fn to_radians(x: f64) -> f64 {
    let hi = x * PI_HI;
    let lo = x.mul_add(PI_HI, -hi) + x * PI_LO;
    let q = hi / 180.0;
    let r = (-q).mul_add(180.0, hi) + lo;
    q + r / 180.0
}

/// `x·180/π`, rounded once.
pub fn to_degrees(x: f64) -> f64 {
    let n = x * 180.0; // exact but for the last bit
    let n_lo = x.mul_add(180.0, -n);
    let q = n / PI_HI;
    // remainder of (n + n_lo) - q·(PI_HI + PI_LO)
    let r = (-q).mul_add(PI_HI, n) + n_lo - q * PI_LO;
    q + r / PI_HI
}

/// What a `#` refers to.
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    /// `#n`, `##n`, `#[expr]`: the number is evaluated, then must be close
    /// to a whole number.
    Numbered(Box<Expr>),
    /// `#<name>` (normalised: lower case, no white space). A leading `_`
    /// makes it global.
    Named(Box<str>),
}

/// An expression tree. Columns are 1-based byte columns in the source line.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    Num(f64),
    Param {
        param: Param,
        column: u32,
    },
    Neg(Box<Expr>),
    Unary {
        func: Func,
        arg: Box<Expr>,
        column: u32,
    },
    /// `ATAN[y]/[x]`, four-quadrant, in degrees.
    Atan {
        y: Box<Expr>,
        x: Box<Expr>,
    },
    /// `EXISTS[#<name>]` (1 or 0).
    Exists {
        param: Param,
        column: u32,
    },
    Binary {
        op: BinOp,
        left: Box<Expr>,
        right: Box<Expr>,
        column: u32,
    },
}

/// Where an expression reads parameters.
pub trait Lookup {
    /// Value of numbered parameter `n` (1 ..= 5601, already checked).
    fn numbered(&self, n: usize) -> f64;
    /// Value of a named parameter, None when it does not exist.
    fn named(&self, name: &str) -> Option<f64>;
}

/// An evaluation failure at a column of the line.
#[derive(Debug, Clone, PartialEq)]
pub struct EvalError {
    pub column: u32,
    pub kind: ErrorKind,
}

fn arith(column: u32, reason: impl Into<String>) -> EvalError {
    EvalError {
        column,
        kind: ErrorKind::Arithmetic {
            reason: reason.into(),
        },
    }
}

/// The whole number a parameter index or O-word number stands for
/// (LinuxCNC's `read_integer_value`: within 0.0001 of it).
pub fn close_to_integer(v: f64) -> Option<i64> {
    if !v.is_finite() || v.abs() > 1e12 {
        return None;
    }
    let floor = v.floor();
    let d = v - floor;
    if d > 0.9999 {
        Some(v.ceil() as i64)
    } else if d > 0.0001 {
        None
    } else {
        Some(floor as i64)
    }
}

/// The parameter number an index expression evaluates to, checked against
/// 1 ..= 5601.
pub fn parameter_number(value: f64, column: u32) -> Result<usize, EvalError> {
    match close_to_integer(value) {
        Some(n) if n >= 1 && (n as usize) < PARAMETER_COUNT => Ok(n as usize),
        _ => Err(EvalError {
            column,
            kind: ErrorKind::BadParameterNumber { value },
        }),
    }
}

impl Expr {
    /// Evaluates the expression.
    pub fn eval(&self, env: &dyn Lookup) -> Result<f64, EvalError> {
        let v = match self {
            Expr::Num(v) => *v,
            Expr::Param { param, column } => match param {
                Param::Numbered(index) => {
                    let n = parameter_number(index.eval(env)?, *column)?;
                    env.numbered(n)
                }
                Param::Named(name) => env.named(name).ok_or_else(|| EvalError {
                    column: *column,
                    kind: ErrorKind::UndefinedParameter {
                        name: name.to_string(),
                    },
                })?,
            },
            Expr::Neg(e) => -e.eval(env)?,
            Expr::Unary { func, arg, column } => {
                let x = arg.eval(env)?;
                func.apply(x).map_err(|r| arith(*column, r))?
            }
            Expr::Atan { y, x } => to_degrees(y.eval(env)?.atan2(x.eval(env)?)),
            Expr::Exists { param, .. } => match param {
                Param::Numbered(index) => {
                    let v = index.eval(env)?;
                    let ok = close_to_integer(v)
                        .is_some_and(|n| n >= 1 && (n as usize) < PARAMETER_COUNT);
                    f64::from(u8::from(ok))
                }
                Param::Named(name) => f64::from(u8::from(env.named(name).is_some())),
            },
            Expr::Binary {
                op,
                left,
                right,
                column,
            } => {
                let a = left.eval(env)?;
                let b = right.eval(env)?;
                binary(*op, a, b).map_err(|r| arith(*column, r))?
            }
        };
        if v.is_finite() {
            Ok(v)
        } else {
            Err(arith(self.column(), "the result is not a finite number"))
        }
    }

    /// A column to report an error of this node at.
    pub fn column(&self) -> u32 {
        match self {
            Expr::Num(_) => 0,
            Expr::Param { column, .. }
            | Expr::Unary { column, .. }
            | Expr::Exists { column, .. }
            | Expr::Binary { column, .. } => *column,
            Expr::Neg(e) => e.column(),
            Expr::Atan { y, .. } => y.column(),
        }
    }

    /// True when the expression reads no parameter (its value never changes).
    pub fn is_constant(&self) -> bool {
        match self {
            Expr::Num(_) => true,
            Expr::Param { .. } | Expr::Exists { .. } => false,
            Expr::Neg(e) => e.is_constant(),
            Expr::Unary { arg, .. } => arg.is_constant(),
            Expr::Atan { y, x } => y.is_constant() && x.is_constant(),
            Expr::Binary { left, right, .. } => left.is_constant() && right.is_constant(),
        }
    }
}

/// One binary operation, as LinuxCNC's `execute_binary1` / `execute_binary2`.
pub fn binary(op: BinOp, a: f64, b: f64) -> Result<f64, &'static str> {
    let truth = |c: bool| if c { 1.0 } else { 0.0 };
    Ok(match op {
        BinOp::Pow => {
            if a < 0.0 && b.floor() != b {
                return Err("a negative number cannot be raised to a fractional power");
            }
            a.powf(b)
        }
        BinOp::Mul => a * b,
        BinOp::Div => {
            if b == 0.0 {
                return Err("division by zero");
            }
            a / b
        }
        BinOp::Mod => {
            if b == 0.0 {
                return Err("MOD by zero");
            }
            let r = a % b;
            if r < 0.0 { r + b.abs() } else { r }
        }
        BinOp::Add => a + b,
        BinOp::Sub => a - b,
        BinOp::Eq => truth((a - b).abs() < TOLERANCE_EQUAL),
        BinOp::Ne => truth((a - b).abs() >= TOLERANCE_EQUAL),
        BinOp::Gt => truth(a > b),
        BinOp::Ge => truth((a - b).abs() < TOLERANCE_EQUAL || a >= b),
        BinOp::Lt => truth(a < b),
        BinOp::Le => truth((a - b).abs() < TOLERANCE_EQUAL || a <= b),
        BinOp::And => truth(a != 0.0 && b != 0.0),
        BinOp::Or => truth(a != 0.0 || b != 0.0),
        BinOp::Xor => truth((a != 0.0) != (b != 0.0)),
    })
}

/// A parse failure at an index of the normalised text.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Fail {
    pub at: usize,
    pub kind: ErrorKind,
}

pub(crate) type PResult<T> = Result<T, Fail>;

fn syntax(at: usize, expected: &'static str, found: Option<u8>) -> Fail {
    Fail {
        at,
        kind: ErrorKind::ExpressionSyntax {
            expected,
            found: found_text(found),
        },
    }
}

fn found_text(found: Option<u8>) -> String {
    match found {
        None => "the end of the line".into(),
        Some(b) if b.is_ascii_graphic() => format!("'{}'", b as char),
        Some(_) => "a character that is not printable ASCII".into(),
    }
}

/// A cursor over a normalised line (lower case, no white space outside
/// comments), with the original column of every byte.
pub(crate) struct Cursor<'a> {
    pub s: &'a [u8],
    pub cols: &'a [u32],
    pub pos: usize,
    /// The word letter the value belongs to ('#' for a parameter setting),
    /// for out-of-range messages.
    pub letter: char,
    depth: u32,
}

impl<'a> Cursor<'a> {
    pub fn new(s: &'a [u8], cols: &'a [u32]) -> Self {
        debug_assert_eq!(s.len() + 1, cols.len());
        Self {
            s,
            cols,
            pos: 0,
            letter: '[',
            depth: 0,
        }
    }

    pub fn peek(&self) -> Option<u8> {
        self.s.get(self.pos).copied()
    }

    pub fn peek_at(&self, k: usize) -> Option<u8> {
        self.s.get(self.pos + k).copied()
    }

    pub fn rest(&self) -> &'a [u8] {
        &self.s[self.pos.min(self.s.len())..]
    }

    pub fn column(&self) -> u32 {
        self.col_at(self.pos)
    }

    pub fn col_at(&self, at: usize) -> u32 {
        self.cols[at.min(self.s.len())]
    }

    pub fn eat(&mut self, b: u8) -> bool {
        if self.peek() == Some(b) {
            self.pos += 1;
            true
        } else {
            false
        }
    }

    fn deeper(&mut self) -> PResult<()> {
        self.depth += 1;
        if self.depth > MAX_DEPTH {
            return Err(Fail {
                at: self.pos,
                kind: ErrorKind::ExpressionTooDeep { max: MAX_DEPTH },
            });
        }
        Ok(())
    }

    /// `value`: a number, a parameter, a bracketed expression, a function or
    /// a signed value.
    pub fn value(&mut self) -> PResult<Expr> {
        let at = self.pos;
        match self.peek() {
            None => Err(syntax(at, "a number, '#', '[' or a function", None)),
            Some(b'[') => self.bracketed(),
            Some(b'#') => {
                let column = self.column();
                self.pos += 1;
                self.deeper()?;
                let param = self.param()?;
                self.depth -= 1;
                Ok(Expr::Param { param, column })
            }
            Some(s @ (b'+' | b'-'))
                if !matches!(self.peek_at(1), Some(b'0'..=b'9' | b'.') | None) =>
            {
                self.pos += 1;
                self.deeper()?;
                let v = self.value()?;
                self.depth -= 1;
                Ok(if s == b'-' { Expr::Neg(Box::new(v)) } else { v })
            }
            Some(b'a'..=b'z') => self.function(),
            Some(b'0'..=b'9' | b'.' | b'+' | b'-') => self.number(),
            Some(c) => Err(syntax(at, "a number, '#', '[' or a function", Some(c))),
        }
    }

    /// A literal number with an optional sign, correctly rounded.
    pub fn number(&mut self) -> PResult<Expr> {
        let at = self.pos;
        let mut negative = false;
        if let Some(s @ (b'+' | b'-')) = self.peek() {
            negative = s == b'-';
            self.pos += 1;
        }
        match scan_number(self.rest()) {
            Some((magnitude, len)) => {
                if magnitude >= crate::parse::MAX_MAGNITUDE {
                    return Err(Fail {
                        at,
                        kind: ErrorKind::NumberOutOfRange {
                            letter: self.letter,
                        },
                    });
                }
                self.pos += len;
                Ok(Expr::Num(if negative { -magnitude } else { magnitude }))
            }
            None => Err(syntax(self.pos, "digits", self.peek())),
        }
    }

    /// After `#`: `<name>` or a value that is a parameter number.
    pub fn param(&mut self) -> PResult<Param> {
        if self.peek() == Some(b'<') {
            return Ok(Param::Named(self.name()?));
        }
        Ok(Param::Numbered(Box::new(self.value()?)))
    }

    /// `<name>`: the name, normalised (the line is already lower case and
    /// without white space).
    pub fn name(&mut self) -> PResult<Box<str>> {
        let at = self.pos;
        self.pos += 1; // '<'
        let start = self.pos;
        while let Some(b) = self.peek() {
            if b == b'>' {
                let raw = &self.s[start..self.pos];
                self.pos += 1;
                if raw.is_empty() {
                    return Err(Fail {
                        at,
                        kind: ErrorKind::BadName {
                            reason: "a name between '<' and '>' is empty",
                        },
                    });
                }
                return match std::str::from_utf8(raw) {
                    Ok(t) => Ok(t.into()),
                    Err(_) => Err(Fail {
                        at,
                        kind: ErrorKind::BadName {
                            reason: "a name must be UTF-8",
                        },
                    }),
                };
            }
            if matches!(b, b'<' | b'[' | b']' | b'(' | b')' | b';' | b'#' | b'=') {
                break;
            }
            self.pos += 1;
        }
        Err(Fail {
            at,
            kind: ErrorKind::BadName {
                reason: "a name started with '<' is not closed by '>'",
            },
        })
    }

    /// `[ expr ]`.
    pub fn bracketed(&mut self) -> PResult<Expr> {
        let open = self.pos;
        if !self.eat(b'[') {
            return Err(syntax(self.pos, "'['", self.peek()));
        }
        self.deeper()?;
        let e = self.binary(2)?;
        self.depth -= 1;
        match self.peek() {
            Some(b']') => {
                self.pos += 1;
                Ok(e)
            }
            None => Err(Fail {
                at: open,
                kind: ErrorKind::UnclosedExpression,
            }),
            Some(c) => Err(Fail {
                at: self.pos,
                kind: ErrorKind::UnknownOperator {
                    found: operator_text(&self.s[self.pos..], c),
                },
            }),
        }
    }

    /// Precedence climbing: values joined by operators binding at least
    /// `min` (all left-associative, as LinuxCNC's operator stack).
    fn binary(&mut self, min: u8) -> PResult<Expr> {
        // `depth` counts every edge of the tree being built (nesting and the
        // chain of left operands), so the tree is never deeper than
        // MAX_DEPTH and evaluating or dropping it cannot exhaust the stack.
        let mut chain = 0;
        let r = self.binary_chain(min, &mut chain);
        self.depth -= chain;
        r
    }

    fn binary_chain(&mut self, min: u8, chain: &mut u32) -> PResult<Expr> {
        let mut left = self.value()?;
        loop {
            let at = self.pos;
            let Some((op, len)) = peek_operator(self.rest()) else {
                return Ok(left);
            };
            if op.precedence() < min {
                return Ok(left);
            }
            self.pos += len;
            let column = self.col_at(at);
            self.deeper()?;
            *chain += 1;
            let right = self.binary(op.precedence() + 1)?;
            left = Expr::Binary {
                op,
                left: Box::new(left),
                right: Box::new(right),
                column,
            };
        }
    }

    /// `name[expr]`, `atan[y]/[x]`, `exists[#param]`.
    fn function(&mut self) -> PResult<Expr> {
        let at = self.pos;
        let column = self.column();
        let n = self
            .rest()
            .iter()
            .take_while(|b| b.is_ascii_lowercase())
            .count();
        let name = &self.s[self.pos..self.pos + n];
        let func = match name {
            b"abs" => Some(Func::Abs),
            b"acos" => Some(Func::Acos),
            b"asin" => Some(Func::Asin),
            b"cos" => Some(Func::Cos),
            b"exp" => Some(Func::Exp),
            b"fix" => Some(Func::Fix),
            b"fup" => Some(Func::Fup),
            b"ln" => Some(Func::Ln),
            b"round" => Some(Func::Round),
            b"sin" => Some(Func::Sin),
            b"sqrt" => Some(Func::Sqrt),
            b"tan" => Some(Func::Tan),
            b"atan" | b"exists" => None,
            _ => {
                return Err(Fail {
                    at,
                    kind: ErrorKind::UnknownFunction {
                        name: String::from_utf8_lossy(name).to_uppercase(),
                    },
                });
            }
        };
        let is_atan = name == b"atan";
        let is_exists = name == b"exists";
        self.pos += n;
        if self.peek() != Some(b'[') {
            return Err(syntax(self.pos, "'[' after the function name", self.peek()));
        }
        if is_exists {
            self.pos += 1;
            if !self.eat(b'#') {
                return Err(syntax(
                    self.pos,
                    "a parameter '#' inside EXISTS[...]",
                    self.peek(),
                ));
            }
            let param = self.param()?;
            if !self.eat(b']') {
                return Err(syntax(self.pos, "']' closing EXISTS[", self.peek()));
            }
            return Ok(Expr::Exists { param, column });
        }
        let arg = self.bracketed()?;
        if is_atan {
            if !self.eat(b'/') {
                return Err(syntax(
                    self.pos,
                    "'/' and the second argument of ATAN[y]/[x]",
                    self.peek(),
                ));
            }
            if self.peek() != Some(b'[') {
                return Err(syntax(
                    self.pos,
                    "'[' for the second argument of ATAN[y]/[x]",
                    self.peek(),
                ));
            }
            let x = self.bracketed()?;
            return Ok(Expr::Atan {
                y: Box::new(arg),
                x: Box::new(x),
            });
        }
        Ok(Expr::Unary {
            func: func.unwrap_or(Func::Abs),
            arg: Box::new(arg),
            column,
        })
    }
}

/// The operator at the start of `s` and its length in bytes.
fn peek_operator(s: &[u8]) -> Option<(BinOp, usize)> {
    let op = |o, n| Some((o, n));
    match s {
        [b'*', b'*', ..] => op(BinOp::Pow, 2),
        [b'*', ..] => op(BinOp::Mul, 1),
        [b'/', ..] => op(BinOp::Div, 1),
        [b'+', ..] => op(BinOp::Add, 1),
        [b'-', ..] => op(BinOp::Sub, 1),
        [b'm', b'o', b'd', ..] => op(BinOp::Mod, 3),
        [b'a', b'n', b'd', ..] => op(BinOp::And, 3),
        [b'x', b'o', b'r', ..] => op(BinOp::Xor, 3),
        [b'o', b'r', ..] => op(BinOp::Or, 2),
        [b'e', b'q', ..] => op(BinOp::Eq, 2),
        [b'n', b'e', ..] => op(BinOp::Ne, 2),
        [b'g', b't', ..] => op(BinOp::Gt, 2),
        [b'g', b'e', ..] => op(BinOp::Ge, 2),
        [b'l', b't', ..] => op(BinOp::Lt, 2),
        [b'l', b'e', ..] => op(BinOp::Le, 2),
        _ => None,
    }
}

fn operator_text(s: &[u8], c: u8) -> String {
    if c.is_ascii_alphabetic() {
        let n = s.iter().take_while(|b| b.is_ascii_alphabetic()).count();
        format!("'{}'", String::from_utf8_lossy(&s[..n]).to_uppercase())
    } else {
        found_text(Some(c))
    }
}

/// Writes an expression back as G-code (brackets around every operation, so
/// it reads back to the same tree).
pub fn write_expr(e: &Expr, out: &mut String) {
    use std::fmt::Write as _;
    match e {
        Expr::Num(v) => {
            let _ = write!(out, "{v}");
        }
        Expr::Param { param, .. } => {
            out.push('#');
            write_param(param, out);
        }
        Expr::Neg(e) => {
            out.push('-');
            if matches!(**e, Expr::Num(_)) {
                out.push('[');
                write_expr(e, out);
                out.push(']');
            } else {
                write_expr(e, out);
            }
        }
        Expr::Unary { func, arg, .. } => {
            out.push_str(func.name());
            out.push('[');
            write_expr(arg, out);
            out.push(']');
        }
        Expr::Atan { y, x } => {
            out.push_str("ATAN[");
            write_expr(y, out);
            out.push_str("]/[");
            write_expr(x, out);
            out.push(']');
        }
        Expr::Exists { param, .. } => {
            out.push_str("EXISTS[#");
            write_param(param, out);
            out.push(']');
        }
        Expr::Binary {
            op, left, right, ..
        } => {
            out.push('[');
            write_expr(left, out);
            out.push(' ');
            out.push_str(op.symbol());
            out.push(' ');
            write_expr(right, out);
            out.push(']');
        }
    }
}

fn write_param(p: &Param, out: &mut String) {
    match p {
        Param::Named(n) => {
            out.push('<');
            out.push_str(n);
            out.push('>');
        }
        Param::Numbered(e) => match **e {
            Expr::Num(_) | Expr::Param { .. } => write_expr(e, out),
            _ => {
                out.push('[');
                write_expr(e, out);
                out.push(']');
            }
        },
    }
}
