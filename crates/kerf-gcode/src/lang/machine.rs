//! What the language layer needs from the machine: a block executor that
//! also holds the machine's parameters (offsets, positions, the tool) and
//! the predefined named parameters (`#<_x>`, `#<_motion_mode>` ...).

use crate::block::Block;
use crate::canonical::{Move, Plane, Spindle};
use crate::error::{Error, ErrorKind, Warning};
use crate::interp::{Interpreter, Motion};

const MM_PER_INCH: f64 = 25.4;

/// The interpreter as the language layer drives it. `Clone` gives the
/// snapshot a statement is undone to when it fails in interactive mode.
pub trait Machine: Clone {
    /// Executes one concrete block, all or nothing.
    fn execute(&mut self, block: &Block, out: &mut Vec<Move>) -> Result<(), Error>;
    /// Warnings since the last call.
    fn take_warnings(&mut self, out: &mut Vec<Warning>);
    /// A numbered parameter the machine holds (work offsets, stored
    /// positions, the tool, the position); None for the program's own.
    fn parameter(&self, number: usize) -> Option<f64>;
    /// Stores a numbered parameter the machine holds: `Ok(false)` when it is
    /// not the machine's (the program keeps it).
    fn set_parameter(&mut self, number: usize, value: f64) -> Result<bool, ErrorKind>;
    /// A predefined named parameter of the machine's modal state.
    fn named_parameter(&self, name: &str) -> Option<f64>;
    /// M2, M30 or a closing `%` has ended the program.
    fn ended(&self) -> bool;
    /// The block delete switch: lines starting with `/` are skipped.
    fn skip_deleted(&self) -> bool;
    /// End of the program: what is left open is an error.
    fn finish(&mut self) -> Result<(), Error>;
    /// A statement after the end of the program was not executed (the
    /// machine warns once, as for a block).
    fn skipped_after_end(&mut self, line: u32, column: u32);
    /// A subroutine call begins.
    fn enter_call(&mut self) {}
    /// A subroutine call returns (M73 state is restored here).
    fn leave_call(&mut self) -> Result<(), ErrorKind> {
        Ok(())
    }
}

impl Machine for Interpreter {
    fn execute(&mut self, block: &Block, out: &mut Vec<Move>) -> Result<(), Error> {
        self.block(block, out)
    }

    fn take_warnings(&mut self, out: &mut Vec<Warning>) {
        out.extend(Interpreter::take_warnings(self));
    }

    fn parameter(&self, number: usize) -> Option<f64> {
        let s = self.state();
        let units = if s.inches { MM_PER_INCH } else { 1.0 };
        let linear = |axis: usize, v: f64| if axis < 3 { v / units } else { v };
        match number {
            // Machine position (G53), program units.
            5021..=5026 => {
                let a = number - 5021;
                Some(linear(a, s.position.0[a]))
            }
            5027..=5029 | 5427..=5428 | 5426 => Some(0.0),
            5400 => Some(f64::from(s.tool)),
            5420..=5425 => {
                let a = number - 5420;
                Some(linear(a, s.position.0[a] - self.program_offset(a)))
            }
            _ => None,
        }
    }

    fn set_parameter(&mut self, _number: usize, _value: f64) -> Result<bool, ErrorKind> {
        Ok(false)
    }

    fn named_parameter(&self, name: &str) -> Option<f64> {
        let s = self.state();
        let b = |c: bool| f64::from(u8::from(c));
        let axis = |a: usize| self.parameter(5420 + a);
        let abs = |a: usize| self.parameter(5021 + a);
        Some(match name {
            "_motion_mode" => match s.motion {
                Motion::None => 800.0,
                Motion::Rapid => 0.0,
                Motion::Linear => 10.0,
                Motion::ArcCw => 20.0,
                Motion::ArcCcw => 30.0,
                Motion::NurbsG62 => 62.0,
                Motion::NurbsG52 => 52.0,
            },
            "_plane" => match s.plane {
                Plane::XY => 170.0,
                Plane::ZX => 180.0,
                Plane::YZ => 190.0,
            },
            "_ccomp" => 400.0,
            "_metric" => b(!s.inches),
            "_imperial" => b(s.inches),
            "_absolute" => b(s.absolute),
            "_incremental" => b(!s.absolute),
            "_inverse_time" => b(s.inverse_time),
            "_units_per_minute" => b(!s.inverse_time),
            "_units_per_rev" => 0.0,
            "_coord_system" => 540.0 + 10.0 * s.work_offset as f64,
            "_tool_offset" => b(s.tool_length_mm != 0.0),
            "_retract_r_plane" => 1.0,
            "_retract_old_z" => 0.0,
            "_spindle_rpm_mode" => 1.0,
            "_spindle_css_mode" => 0.0,
            "_ijk_absolute_mode" => b(s.arc_absolute),
            "_lathe_diameter_mode" => 0.0,
            "_lathe_radius_mode" => 1.0,
            "_spindle_on" => b(s.spindle != Spindle::Off),
            "_spindle_cw" => b(matches!(s.spindle, Spindle::Clockwise { .. })),
            "_mist" => b(s.mist),
            "_flood" => b(s.flood),
            "_speed_override" | "_feed_override" => 1.0,
            "_adaptive_feed" | "_feed_hold" => 0.0,
            "_feed" => s.feed.unwrap_or(0.0),
            "_rpm" => s.speed_rpm,
            "_current_tool" => f64::from(s.tool),
            "_selected_tool" => f64::from(s.selected_tool),
            "_current_pocket" | "_selected_pocket" => -1.0,
            "_metric_machine" => 1.0,
            "_x" => axis(0)?,
            "_y" => axis(1)?,
            "_z" => axis(2)?,
            "_a" => axis(3)?,
            "_b" => axis(4)?,
            "_c" => axis(5)?,
            "_u" | "_v" | "_w" | "_abs_u" | "_abs_v" | "_abs_w" => 0.0,
            "_abs_x" => abs(0)?,
            "_abs_y" => abs(1)?,
            "_abs_z" => abs(2)?,
            "_abs_a" => abs(3)?,
            "_abs_b" => abs(4)?,
            "_abs_c" => abs(5)?,
            _ => return None,
        })
    }

    fn ended(&self) -> bool {
        self.state().ended.is_some()
    }

    fn skip_deleted(&self) -> bool {
        self.config().skip_deleted_blocks
    }

    fn finish(&mut self) -> Result<(), Error> {
        Interpreter::finish(self)
    }

    fn skipped_after_end(&mut self, line: u32, column: u32) {
        // The interpreter warns (once) about any block after the end.
        let mut b = Block::new(line);
        b.push_word('G', 80.0, column);
        let _ = self.block(&b, &mut Vec::new());
    }
}

impl Interpreter {
    /// The program-to-machine offset of an axis (mm, degrees): work offset,
    /// G92 offset and, on Z, the tool length.
    fn program_offset(&self, axis: usize) -> f64 {
        let s = self.state();
        let work = self
            .config()
            .work_offsets
            .get(s.work_offset)
            .map_or(0.0, |p| p.0[axis]);
        work + s.g92_offset[axis] + if axis == 2 { s.tool_length_mm } else { 0.0 }
    }
}
