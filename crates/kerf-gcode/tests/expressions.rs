//! Expression evaluation against an independent evaluator (proptest, fixed
//! seed unless `PROPTEST_RNG_SEED` is set; `PROPTEST_CASES` for a longer run).
//!
//! Random expression trees are printed as G-code with the fewest brackets
//! LinuxCNC's precedence allows (sometimes more), in random case, with
//! spaces anywhere (LinuxCNC removes them), and numbers in every form
//! (`.5`, `1.`, `007`, `+3`, `-2`); kerf reads and evaluates the line
//! `#100 = ...` and the value must be what this file's own evaluator,
//! written from LinuxCNC's manual and `execute_binary`/`execute_unary`,
//! computes from the tree. Trees without trigonometry must agree to the bit
//! (the same IEEE operations in the same order), with trigonometry within
//! a forward error bound (degree conversions may round differently).

use kerf_gcode::{Collect, Interpreter, NoSubroutines, Options, Parameters, Program};
use proptest::prelude::*;
use proptest::test_runner::{Config as ProptestConfig, RngSeed};

#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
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

const OPS: [Op; 15] = [
    Op::Pow,
    Op::Mul,
    Op::Div,
    Op::Mod,
    Op::Add,
    Op::Sub,
    Op::Eq,
    Op::Ne,
    Op::Gt,
    Op::Ge,
    Op::Lt,
    Op::Le,
    Op::And,
    Op::Or,
    Op::Xor,
];

impl Op {
    /// The manual's table: ** highest, then * / MOD, + -, comparisons, logic.
    fn level(self) -> u8 {
        match self {
            Op::Pow => 5,
            Op::Mul | Op::Div | Op::Mod => 4,
            Op::Add | Op::Sub => 3,
            Op::Eq | Op::Ne | Op::Gt | Op::Ge | Op::Lt | Op::Le => 2,
            Op::And | Op::Or | Op::Xor => 1,
        }
    }
    fn text(self) -> &'static str {
        match self {
            Op::Pow => "**",
            Op::Mul => "*",
            Op::Div => "/",
            Op::Mod => "MOD",
            Op::Add => "+",
            Op::Sub => "-",
            Op::Eq => "EQ",
            Op::Ne => "NE",
            Op::Gt => "GT",
            Op::Ge => "GE",
            Op::Lt => "LT",
            Op::Le => "LE",
            Op::And => "AND",
            Op::Or => "OR",
            Op::Xor => "XOR",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum F {
    Abs,
    Fix,
    Fup,
    Round,
    Sqrt,
    Exp,
    Ln,
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
}

impl F {
    fn text(self) -> &'static str {
        match self {
            F::Abs => "ABS",
            F::Fix => "FIX",
            F::Fup => "FUP",
            F::Round => "ROUND",
            F::Sqrt => "SQRT",
            F::Exp => "EXP",
            F::Ln => "LN",
            F::Sin => "SIN",
            F::Cos => "COS",
            F::Tan => "TAN",
            F::Asin => "ASIN",
            F::Acos => "ACOS",
        }
    }
}

#[derive(Debug, Clone)]
enum T {
    /// A literal as written and the value it stands for.
    Num(String, f64),
    /// `#n` (n in 1..=9, preset below).
    Param(usize),
    /// `#<_gN>` / `#<lN>`, preset below.
    Named(&'static str),
    Neg(Box<T>),
    Bin(Op, Box<T>, Box<T>),
    Func(F, Box<T>),
    Atan(Box<T>, Box<T>),
}

const PARAMS: [f64; 10] = [0.0, 3.0, -2.5, 0.125, 10.0, -7.0, 1e-7, 123.456, 0.0, 1.0];
const NAMES: [(&str, f64); 3] = [("_g1", 4.0), ("l2", -0.5), ("_g3", 2.0)];

/// A decimal literal: the text, in one of the forms CAM and people write,
/// and its correctly rounded value (Rust's parser on the canonical form).
fn literal() -> impl Strategy<Value = T> {
    (0u64..100_000, 0u32..5, 0u8..6, any::<bool>()).prop_map(|(m, frac, style, neg)| {
        let digits = m.to_string();
        let (int, dec) = if (frac as usize) < digits.len() {
            digits.split_at(digits.len() - frac as usize)
        } else {
            ("", digits.as_str())
        };
        let dec = format!("{dec:0>width$}", width = frac as usize);
        let int = if int.is_empty() { "0" } else { int };
        let canonical = format!("{int}.{dec}");
        let value: f64 = canonical.parse().unwrap();
        let mut text = match style {
            0 if frac == 0 => int.to_string(),
            1 => format!("00{int}.{dec}"),
            2 if frac == 0 => format!("{int}."),
            3 if int == "0" && frac > 0 => format!(".{dec}"),
            4 => format!("{int}.{dec}000"),
            5 => format!("+{int}.{dec}"),
            _ => canonical.clone(),
        };
        if neg {
            text = if let Some(t) = text.strip_prefix('+') {
                format!("-{t}")
            } else {
                format!("-{text}")
            };
        }
        T::Num(text, if neg { -value } else { value })
    })
}

fn leaf() -> impl Strategy<Value = T> {
    prop_oneof![
        4 => literal(),
        1 => (1usize..10).prop_map(T::Param),
        1 => prop::sample::select(NAMES.iter().map(|n| n.0).collect::<Vec<_>>()).prop_map(T::Named),
    ]
}

/// Trees whose evaluation uses no degree conversion.
fn exact() -> impl Strategy<Value = T> {
    leaf().prop_recursive(5, 40, 2, |inner| {
        prop_oneof![
            1 => inner.clone().prop_map(|t| T::Neg(Box::new(t))),
            5 => (prop::sample::select(OPS.to_vec()), inner.clone(), inner.clone())
                .prop_map(|(op, a, b)| T::Bin(op, Box::new(a), Box::new(b))),
            2 => (
                prop::sample::select(vec![F::Abs, F::Fix, F::Fup, F::Round, F::Sqrt, F::Exp, F::Ln]),
                inner,
            )
                .prop_map(|(f, a)| T::Func(f, Box::new(a))),
        ]
    })
}

/// Trees with trigonometry, only under continuous operations.
fn continuous() -> impl Strategy<Value = T> {
    let angle = (-36_000i64..36_000).prop_map(|v| {
        let x = v as f64 / 100.0;
        T::Num(format!("{x}"), x)
    });
    let unit = (-1000i64..=1000).prop_map(|v| {
        let x = v as f64 / 1000.0;
        T::Num(format!("{x}"), x)
    });
    let small = (-1000i64..=1000).prop_map(|v| {
        let x = v as f64 / 10.0;
        T::Num(format!("{x}"), x)
    });
    let trig = prop_oneof![
        (prop::sample::select(vec![F::Sin, F::Cos]), angle.clone())
            .prop_map(|(f, a)| T::Func(f, Box::new(a))),
        (-8_000i64..8_000).prop_map(|v| {
            let x = v as f64 / 100.0;
            T::Func(F::Tan, Box::new(T::Num(format!("{x}"), x)))
        }),
        (prop::sample::select(vec![F::Asin, F::Acos]), unit)
            .prop_map(|(f, a)| T::Func(f, Box::new(a))),
        (small.clone(), small.clone()).prop_map(|(y, x)| T::Atan(Box::new(y), Box::new(x))),
        small,
    ];
    trig.prop_recursive(3, 16, 2, |inner| {
        prop_oneof![
            1 => inner.clone().prop_map(|t| T::Neg(Box::new(t))),
            1 => inner.clone().prop_map(|t| T::Func(F::Abs, Box::new(t))),
            4 => (prop::sample::select(vec![Op::Add, Op::Sub, Op::Mul]), inner.clone(), inner)
                .prop_map(|(op, a, b)| T::Bin(op, Box::new(a), Box::new(b))),
        ]
    })
}

/// The reference semantics. `None`: LinuxCNC refuses (an error).
fn eval(t: &T) -> Option<f64> {
    let deg = std::f64::consts::PI / 180.0;
    let v = match t {
        T::Num(_, v) => *v,
        T::Param(n) => PARAMS[*n],
        T::Named(n) => NAMES.iter().find(|(k, _)| k == n).unwrap().1,
        T::Neg(a) => -eval(a)?,
        T::Func(f, a) => {
            let x = eval(a)?;
            match f {
                F::Abs => x.abs(),
                F::Fix => x.floor(),
                F::Fup => x.ceil(),
                F::Round => {
                    // (int)(x + 0.5) toward zero, for x - 0.5 below zero.
                    let y = if x < 0.0 { x - 0.5 } else { x + 0.5 };
                    y.trunc()
                }
                F::Sqrt if x < 0.0 => return None,
                F::Sqrt => x.sqrt(),
                F::Exp => x.exp(),
                F::Ln if x <= 0.0 => return None,
                F::Ln => x.ln(),
                F::Sin => (x * deg).sin(),
                F::Cos => (x * deg).cos(),
                F::Tan => (x * deg).tan(),
                F::Asin if !(-1.0..=1.0).contains(&x) => return None,
                F::Asin => x.asin() / deg,
                F::Acos if !(-1.0..=1.0).contains(&x) => return None,
                F::Acos => x.acos() / deg,
            }
        }
        T::Atan(y, x) => eval(y)?.atan2(eval(x)?) / deg,
        T::Bin(op, a, b) => {
            let (a, b) = (eval(a)?, eval(b)?);
            let t = |c: bool| if c { 1.0 } else { 0.0 };
            match op {
                Op::Pow if a < 0.0 && b.fract() != 0.0 => return None,
                Op::Pow => a.powf(b),
                Op::Mul => a * b,
                Op::Div if b == 0.0 => return None,
                Op::Div => a / b,
                Op::Mod if b == 0.0 => return None,
                Op::Mod => {
                    let r = a % b;
                    if r < 0.0 { r + b.abs() } else { r }
                }
                Op::Add => a + b,
                Op::Sub => a - b,
                Op::Eq => t((a - b).abs() < 1e-6),
                Op::Ne => t((a - b).abs() >= 1e-6),
                Op::Gt => t(a > b),
                Op::Ge => t(a >= b || (a - b).abs() < 1e-6),
                Op::Lt => t(a < b),
                Op::Le => t(a <= b || (a - b).abs() < 1e-6),
                Op::And => t(a != 0.0 && b != 0.0),
                Op::Or => t(a != 0.0 || b != 0.0),
                Op::Xor => t((a != 0.0) ^ (b != 0.0)),
            }
        }
    };
    v.is_finite().then_some(v)
}

/// The forward error scale of a continuous tree (absolute values combined).
fn scale(t: &T) -> f64 {
    match t {
        T::Bin(Op::Mul, a, b) => scale(a) * scale(b),
        T::Bin(_, a, b) => scale(a) + scale(b),
        T::Neg(a) | T::Func(F::Abs, a) => scale(a),
        T::Atan(..) => 180.0,
        T::Func(F::Tan, a) => eval(a).map_or(1.0, |x| 1.0 + (x.to_radians().tan()).powi(2)) * 90.0,
        other => eval(other).map_or(1.0, f64::abs).max(1.0),
    }
}

/// Printing choices: extra brackets, case, spaces.
#[derive(Debug, Clone)]
struct Style {
    bits: Vec<u8>,
}

impl Style {
    fn pick(&self, k: &mut usize) -> u8 {
        let b = self.bits[*k % self.bits.len()];
        *k += 1;
        b
    }
}

fn case(s: &str, b: u8) -> String {
    match b % 3 {
        0 => s.to_uppercase(),
        1 => s.to_lowercase(),
        _ => s
            .chars()
            .enumerate()
            .map(|(i, c)| {
                if i % 2 == 0 {
                    c.to_ascii_uppercase()
                } else {
                    c.to_ascii_lowercase()
                }
            })
            .collect(),
    }
}

/// Prints `t` as the operand of an operator of `level` (`right`: its right
/// side), with brackets only where precedence and left-to-right order need
/// them, or where the style adds some.
fn print(t: &T, level: u8, right: bool, st: &Style, k: &mut usize, out: &mut String) {
    match t {
        T::Num(text, _) => out.push_str(text),
        T::Param(n) => match st.pick(k) % 3 {
            0 => out.push_str(&format!("#{n}")),
            1 => out.push_str(&format!("#[{n}]")),
            // #(10+n) holds n: ##(10+n) is #n.
            _ => out.push_str(&format!("##{}", 10 + n)),
        },
        T::Named(n) => {
            let shown = case(n, st.pick(k));
            out.push_str(&format!("#<{shown}>"));
        }
        T::Neg(a) => {
            out.push('-');
            match **a {
                T::Bin(..) => {
                    out.push('[');
                    print(a, 0, false, st, k, out);
                    out.push(']');
                }
                _ => print(a, 6, false, st, k, out),
            }
        }
        T::Func(f, a) => {
            out.push_str(&case(f.text(), st.pick(k)));
            out.push('[');
            print(a, 0, false, st, k, out);
            out.push(']');
        }
        T::Atan(y, x) => {
            out.push_str(&case("ATAN", st.pick(k)));
            out.push('[');
            print(y, 0, false, st, k, out);
            out.push_str("]/[");
            print(x, 0, false, st, k, out);
            out.push(']');
        }
        T::Bin(op, a, b) => {
            let needed = op.level() < level || (op.level() == level && right);
            let extra = st.pick(k).is_multiple_of(5);
            let bracket = needed || extra;
            if bracket {
                out.push('[');
            }
            let l = if bracket { 0 } else { level };
            let _ = l;
            print(a, op.level(), false, st, k, out);
            out.push(' ');
            out.push_str(&case(op.text(), st.pick(k)));
            out.push(' ');
            print(b, op.level(), true, st, k, out);
            if bracket {
                out.push(']');
            }
        }
    }
}

/// Spaces inserted at random (LinuxCNC removes white space outside comments).
fn spaced(text: &str, st: &Style) -> String {
    let mut out = String::with_capacity(text.len() * 2);
    for (i, c) in text.chars().enumerate() {
        out.push(c);
        if st.bits[(i * 7 + 3) % st.bits.len()].is_multiple_of(11) {
            out.push(' ');
        }
    }
    out
}

fn program() -> Program<Interpreter> {
    let mut params = Parameters::new();
    for (n, v) in PARAMS.iter().enumerate().skip(1) {
        params.set(n, *v);
        params.set(10 + n, n as f64);
    }
    for (name, v) in NAMES {
        params.set_named(name, v);
    }
    Program::new(Interpreter::default(), params, Options::default())
}

/// kerf's value of the expression text: `#100 = [text]`.
fn kerf(text: &str) -> Result<f64, String> {
    let mut p = program();
    let mut sink = Collect::default();
    let line = format!("#100 = [{text}]");
    p.line(1, line.as_bytes(), &mut NoSubroutines, &mut sink);
    match sink.errors.first() {
        Some(e) => Err(e.to_string()),
        None => Ok(p.params().get(100)),
    }
}

fn config() -> ProptestConfig {
    let mut c = ProptestConfig {
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    if std::env::var_os("PROPTEST_CASES").is_none() {
        c.cases = 1024;
    }
    if std::env::var_os("PROPTEST_RNG_SEED").is_none() {
        c.rng_seed = RngSeed::Fixed(0x6b65_7266_6c61_6e67);
    }
    c
}

fn style() -> impl Strategy<Value = Style> {
    prop::collection::vec(any::<u8>(), 16..64).prop_map(|bits| Style { bits })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn exact_expressions_evaluate_as_the_reference(t in exact(), st in style()) {
        let mut text = String::new();
        print(&t, 0, false, &st, &mut 0, &mut text);
        let text = spaced(&text, &st);
        let expected = eval(&t);
        match (kerf(&text), expected) {
            (Ok(v), Some(e)) => prop_assert!(
                v.to_bits() == (e + 0.0).to_bits() || v == e,
                "[{text}]: kerf {v:?}, reference {e:?}"
            ),
            (Err(_), None) => {}
            (got, e) => prop_assert!(false, "[{text}]: kerf {got:?}, reference {e:?}"),
        }
    }

    #[test]
    fn trigonometry_evaluates_within_rounding(t in continuous(), st in style()) {
        let mut text = String::new();
        print(&t, 0, false, &st, &mut 0, &mut text);
        let text = spaced(&text, &st);
        let expected = eval(&t).expect("continuous trees have values");
        let v = kerf(&text).map_err(|e| TestCaseError::fail(format!("[{text}]: {e}")))?;
        let tolerance = 1e-12 * (1.0 + scale(&t));
        prop_assert!((v - expected).abs() <= tolerance, "[{text}]: kerf {v}, reference {expected}, tolerance {tolerance}");
    }

    #[test]
    fn numbers_read_correctly_rounded(m in 0u64..10_000_000_000_000_000, frac in 0usize..20, lead in 0usize..3) {
        let digits = m.to_string();
        let (int, dec) = if frac < digits.len() {
            digits.split_at(digits.len() - frac)
        } else {
            ("", digits.as_str())
        };
        let dec = format!("{dec:0>frac$}");
        let int = if int.is_empty() { "0" } else { int };
        let canonical = format!("{int}.{dec}");
        let value: f64 = canonical.parse().unwrap();
        let text = format!("{}{int}.{dec}", "0".repeat(lead));
        match kerf(&text) {
            Ok(v) => prop_assert_eq!(v.to_bits(), value.to_bits(), "{}", text),
            Err(e) => prop_assert!(value >= 1e15, "{text}: {e}"),
        }
    }
}

#[test]
fn precedence_table_examples() {
    // The manual's examples, and left-to-right within a level.
    for (text, want) in [
        ("2.0 / 3 * 1.5 - 5.5 / 11.0", 0.5),
        (
            "1 + acos[0] - [#3 ** [4.0/2]]",
            1.0 + 90.0 - 0.125f64.powi(2),
        ),
        (
            "9+8*7/6+5-4*3**2+1",
            9.0 + 8.0 * 7.0 / 6.0 + 5.0 - 4.0 * 9.0 + 1.0,
        ),
        ("2 ** 3 ** 2", 64.0),
        ("1 EQ 1.0000005", 1.0),
        ("1 LE 0.9999995", 1.0),
        ("1 GE 1.0000005", 1.0),
        ("1 LT 0.9999995", 0.0),
        ("-7 MOD 3", 2.0),
        ("7 MOD -3", 1.0),
        ("1 OR 0 AND 0", 0.0),
        ("0 AND 0 OR 1", 1.0),
        ("3 GT 2 EQ 1", 1.0),
        ("round[-0.5]", -1.0),
        ("fix[-0.5]", -1.0),
        ("fup[-0.5]", -0.0),
    ] {
        let v = kerf(text).unwrap();
        assert!((v - want).abs() < 1e-12, "[{text}] = {v}, expected {want}");
    }
}
