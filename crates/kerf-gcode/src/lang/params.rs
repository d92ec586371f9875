//! Parameters: numbered `#1`-`#5601`, named local `#<name>` and global
//! `#<_name>`, the subroutine arguments `#1`-`#30`, and the file that keeps
//! the persistent ones.
//!
//! Scope is LinuxCNC's: `#1`-`#30` and local names belong to the
//! subroutine call (saved and restored around it), `#31` and above and
//! names starting with `_` are global. An unset numbered parameter reads 0;
//! an unset named one is an error. The machine's own parameters (work
//! offsets, G28/G30 positions, the position, the tool) are not stored here:
//! the language layer asks the [`Machine`](super::Machine) for them first.

use std::collections::HashMap;

use crate::lang::expr::PARAMETER_COUNT;

/// `#1` ... `#30`: a subroutine's arguments.
pub const SUBROUTINE_PARAMETERS: usize = 30;

/// The `(DEBUG,...)` switch (1: messages shown).
pub const DEBUG_SWITCH: usize = 5599;

/// Parameters LinuxCNC saves in its parameter file (its
/// `_required_parameters` without the G92 offsets #5210-#5219, which kerf
/// keeps volatile as LinuxCNC does by default): G28 #5161-#5169, G30
/// #5181-#5189, the selected coordinate system #5220 and the nine work
/// offsets #5221-#5390 (X Y Z A B C U V W R each, 20 apart).
pub fn is_persistent(n: usize) -> bool {
    match n {
        5161..=5169 | 5181..=5189 | 5220 => true,
        5221..=5390 => (n - 5221) % 20 < 10,
        _ => false,
    }
}

/// The persistent parameter numbers, ascending.
pub fn persistent_numbers() -> impl Iterator<Item = usize> {
    (5161..=5390).filter(|&n| is_persistent(n))
}

/// LinuxCNC's read-only numbered parameters (`readonly_parameters` in
/// `interp_array.cc`): the machine position #5021-#5029, the tool
/// #5400-#5413 and the current position #5420-#5428.
pub fn is_read_only(n: usize) -> bool {
    matches!(n, 5021..=5029 | 5400..=5413 | 5420..=5428)
}

#[derive(Debug, Clone, Default)]
struct Frame {
    locals: HashMap<Box<str>, f64>,
    /// `#1`-`#30` of the caller, restored on return (None for M98 calls,
    /// which share them).
    saved: Option<[f64; SUBROUTINE_PARAMETERS]>,
}

/// The parameter store of one program (and, in kerfd, of the machine).
#[derive(Debug, Clone)]
pub struct Parameters {
    numbered: Vec<f64>,
    globals: HashMap<Box<str>, f64>,
    frames: Vec<Frame>,
    /// `#<_value>`: the value of the last `return` / `endsub`.
    pub value: f64,
    /// `#<_value_returned>`.
    pub value_returned: bool,
}

impl Default for Parameters {
    fn default() -> Self {
        Self::new()
    }
}

impl Parameters {
    pub fn new() -> Self {
        let mut numbered = vec![0.0; PARAMETER_COUNT];
        numbered[DEBUG_SWITCH] = 1.0;
        Self {
            numbered,
            globals: HashMap::new(),
            frames: vec![Frame::default()],
            value: 0.0,
            value_returned: false,
        }
    }

    /// A numbered parameter as stored (0 ..= 5601; 0 for others).
    pub fn get(&self, n: usize) -> f64 {
        self.numbered.get(n).copied().unwrap_or(0.0)
    }

    /// Stores a numbered parameter (ignored outside 0 ..= 5601).
    pub fn set(&mut self, n: usize, value: f64) {
        if let Some(p) = self.numbered.get_mut(n) {
            *p = value;
        }
    }

    /// A user's named parameter: global when the name starts with `_`,
    /// else local to the current call.
    pub fn named(&self, name: &str) -> Option<f64> {
        if name.starts_with('_') {
            self.globals.get(name).copied()
        } else {
            self.frame().locals.get(name).copied()
        }
    }

    pub fn set_named(&mut self, name: &str, value: f64) {
        if name.starts_with('_') {
            match self.globals.get_mut(name) {
                Some(v) => *v = value,
                None => {
                    self.globals.insert(name.into(), value);
                }
            }
        } else {
            let frame = self.frame_mut();
            match frame.locals.get_mut(name) {
                Some(v) => *v = value,
                None => {
                    frame.locals.insert(name.into(), value);
                }
            }
        }
    }

    fn frame(&self) -> &Frame {
        self.frames
            .last()
            .unwrap_or_else(|| unreachable!("frame 0 always exists"))
    }

    fn frame_mut(&mut self) -> &mut Frame {
        if self.frames.is_empty() {
            self.frames.push(Frame::default());
        }
        let last = self.frames.len() - 1;
        &mut self.frames[last]
    }

    /// Subroutine nesting: 0 in the main program.
    pub fn call_level(&self) -> usize {
        self.frames.len() - 1
    }

    /// Enters a subroutine: a fresh scope of local names; for an O-word
    /// call, `#1`-`#30` are saved and set to `args` (the rest 0, as
    /// LinuxCNC's `read_o` does), for M98 (`args` None) they are shared.
    pub fn enter(&mut self, args: Option<&[f64]>) {
        let saved = args.map(|args| {
            let mut saved = [0.0; SUBROUTINE_PARAMETERS];
            saved.copy_from_slice(&self.numbered[1..=SUBROUTINE_PARAMETERS]);
            for k in 0..SUBROUTINE_PARAMETERS {
                self.numbered[1 + k] = args.get(k).copied().unwrap_or(0.0);
            }
            saved
        });
        self.frames.push(Frame {
            locals: HashMap::new(),
            saved,
        });
    }

    /// Leaves a subroutine: its local names go, `#1`-`#30` come back.
    pub fn leave(&mut self) {
        if self.frames.len() <= 1 {
            return;
        }
        if let Some(frame) = self.frames.pop()
            && let Some(saved) = frame.saved
        {
            self.numbered[1..=SUBROUTINE_PARAMETERS].copy_from_slice(&saved);
        }
    }

    /// Drops every call frame (after an error or an abort), restoring the
    /// main program's `#1`-`#30`.
    pub fn unwind(&mut self) {
        while self.frames.len() > 1 {
            self.leave();
        }
    }

    /// The persistent parameters and their values, ascending (what a
    /// parameter file holds).
    pub fn persistent(&self) -> Vec<(usize, f64)> {
        persistent_numbers().map(|n| (n, self.get(n))).collect()
    }
}

/// A line of a parameter file that could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}: {reason}")]
pub struct ParameterFileError {
    pub line: usize,
    pub reason: String,
}

/// Reads a LinuxCNC parameter (`.var`) file: lines of a parameter number
/// and its value, ascending; lines that are not exactly two numbers are
/// skipped, as LinuxCNC skips them.
pub fn read_parameter_file(text: &str) -> Result<Vec<(usize, f64)>, ParameterFileError> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    for (k, line) in text.lines().enumerate() {
        let mut fields = line.split_whitespace();
        let (Some(a), Some(b), None) = (fields.next(), fields.next(), fields.next()) else {
            continue;
        };
        let (Ok(n), Ok(v)) = (a.parse::<usize>(), b.parse::<f64>()) else {
            continue;
        };
        let bad = |reason: String| ParameterFileError {
            line: k + 1,
            reason,
        };
        if n == 0 || n >= PARAMETER_COUNT {
            return Err(bad(format!("parameter number {n} is not from 1 to 5601")));
        }
        if !v.is_finite() {
            return Err(bad(format!("the value of #{n} is not a finite number")));
        }
        if let Some(&(last, _)) = out.last()
            && n <= last
        {
            return Err(bad(format!(
                "parameter file out of order: #{n} after #{last}"
            )));
        }
        out.push((n, v));
    }
    Ok(out)
}

/// Writes a parameter file LinuxCNC reads too (number, tab, value in full
/// precision).
pub fn write_parameter_file(values: &[(usize, f64)]) -> String {
    use std::fmt::Write as _;
    let mut s = String::with_capacity(values.len() * 16);
    for &(n, v) in values {
        let v = if v == 0.0 { 0.0 } else { v };
        let _ = writeln!(s, "{n}\t{v:?}");
    }
    s
}
