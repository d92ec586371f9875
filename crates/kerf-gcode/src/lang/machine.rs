//! What the language layer needs from the machine: a block executor that
//! also holds the machine's parameters (offsets, positions, the tool) and
//! the predefined named parameters (`#<_x>`, `#<_motion_mode>` ...).

use crate::block::Block;
use crate::canonical::{Move, Plane, Spindle};
use crate::error::{Error, ErrorKind, Warning};
use crate::interp::machine::{MachineState, ParameterError};
use crate::interp::{CompSide, FeedMode, Interpreter, Motion, RetractMode, SpindleMode};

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
    /// A subroutine call returns at `line`: M73 state is restored here, the
    /// moves that restore it (spindle, coolant) into `out`.
    fn leave_call(&mut self, _line: u32, _out: &mut Vec<Move>) -> Result<(), ErrorKind> {
        Ok(())
    }
}

// The per-block methods are `#[inline]`: `Program` is generic over the
// machine and calls them on every line, and a straight program's lines cost
// little more than these calls (docs/performance.md).
impl Machine for Interpreter {
    #[inline]
    fn execute(&mut self, block: &Block, out: &mut Vec<Move>) -> Result<(), Error> {
        self.block(block, out)
    }

    fn enter_call(&mut self) {
        self.enter_subroutine();
    }

    fn leave_call(&mut self, line: u32, out: &mut Vec<Move>) -> Result<(), ErrorKind> {
        self.leave_subroutine(line, out);
        Ok(())
    }

    #[inline]
    fn take_warnings(&mut self, out: &mut Vec<Warning>) {
        if self.has_warnings() {
            out.extend(Interpreter::take_warnings(self));
        }
    }

    fn parameter(&self, number: usize) -> Option<f64> {
        let s = self.state();
        let units = if s.inches { MM_PER_INCH } else { 1.0 };
        let linear = |axis: usize, v: f64| if axis < 3 { v / units } else { v };
        match number {
            // The machine position (G53, no offset), program units.
            5021..=5026 => {
                let a = number - 5021;
                Some(linear(a, s.position.0[a]))
            }
            5027..=5029 | 5087..=5089 => Some(0.0),
            // The tool offset in effect (G43), program units.
            5081..=5086 => {
                let a = number - 5081;
                Some(linear(a, self.machine().tool_offset.0[a]))
            }
            _ => Interpreter::parameter(self, u32::try_from(number).ok()?),
        }
    }

    fn set_parameter(&mut self, number: usize, value: f64) -> Result<bool, ErrorKind> {
        let Ok(n) = u32::try_from(number) else {
            return Ok(false);
        };
        if !MachineState::is_parameter(n) {
            return Ok(false);
        }
        let reason = match self.machine_mut().set_parameter(n, value) {
            Ok(()) => return Ok(true),
            Err(ParameterError::NotMachineState) => return Ok(false),
            Err(ParameterError::ReadOnly) => {
                return Err(ErrorKind::ReadOnlyParameter {
                    name: format!("#{n}"),
                });
            }
            Err(ParameterError::NoSuchAxis { letter }) => format!(
                "#{n} is the {letter} axis of {}: kerf machines have X Y Z A B C, so it can only be 0",
                group_name(n)
            ),
            Err(ParameterError::BadCoordinateSystem) => format!(
                "#5220 (the coordinate system) must be 1 to 9, for G54 to G59.3 (found {value})"
            ),
            Err(ParameterError::RotationUnsupported) => format!(
                "#{n} is the XY rotation of {}: kerf does not rotate coordinate systems, so it can only be 0",
                group_name(n)
            ),
        };
        Err(ErrorKind::MachineParameter { reason })
    }

    fn named_parameter(&self, name: &str) -> Option<f64> {
        let s = self.state();
        let m = self.machine();
        let b = |c: bool| f64::from(u8::from(c));
        let rel = |a: usize| Machine::parameter(self, 5420 + a);
        let abs = |a: usize| Machine::parameter(self, 5021 + a);
        Some(match name {
            "_motion_mode" => match s.motion {
                Motion::None => 800.0,
                Motion::Rapid => 0.0,
                Motion::Linear => 10.0,
                Motion::ArcCw => 20.0,
                Motion::ArcCcw => 30.0,
                Motion::NurbsG62 => 62.0,
                Motion::NurbsG52 => 52.0,
                // G38.2 382, G81 810 ... (the code times ten, as LinuxCNC).
                Motion::Probe(code) | Motion::Cycle(code) => f64::from(code.x10()),
            },
            "_plane" => match s.plane {
                Plane::XY => 170.0,
                Plane::ZX => 180.0,
                Plane::YZ => 190.0,
            },
            "_ccomp" => match s.comp_side {
                CompSide::Off => 400.0,
                CompSide::Left => 410.0,
                CompSide::Right => 420.0,
            },
            "_metric" => b(!s.inches),
            "_imperial" => b(s.inches),
            "_absolute" => b(s.absolute),
            "_incremental" => b(!s.absolute),
            "_inverse_time" => b(s.feed_mode == FeedMode::InverseTime),
            "_units_per_minute" => b(s.feed_mode == FeedMode::UnitsPerMinute),
            "_units_per_rev" => b(s.feed_mode == FeedMode::UnitsPerRevolution),
            // G54 540 ... G59 590, G59.1 591, G59.2 592, G59.3 593.
            "_coord_system" => match m.coordinate_system {
                i @ 0..=5 => 540.0 + 10.0 * i as f64,
                i => 585.0 + i as f64,
            },
            "_tool_offset" => b(m.tool_offset.0.iter().any(|&v| v != 0.0)),
            "_retract_r_plane" => b(s.retract == RetractMode::RPlane),
            "_retract_old_z" => b(s.retract == RetractMode::OldZ),
            "_spindle_rpm_mode" => b(s.spindle_mode == SpindleMode::Rpm),
            "_spindle_css_mode" => b(s.spindle_mode != SpindleMode::Rpm),
            "_ijk_absolute_mode" => b(s.arc_absolute),
            "_lathe_diameter_mode" => 0.0,
            "_lathe_radius_mode" => 1.0,
            "_spindle_on" => b(s.spindle != Spindle::Off),
            "_spindle_cw" => b(matches!(s.spindle, Spindle::Clockwise { .. })),
            "_mist" => b(s.mist),
            "_flood" => b(s.flood),
            // LinuxCNC's defaults: overrides and feed hold enabled.
            "_speed_override" | "_feed_override" | "_feed_hold" => 1.0,
            "_adaptive_feed" => 0.0,
            "_feed" => s.feed.unwrap_or(0.0),
            "_rpm" => s.speed_rpm,
            "_current_tool" => f64::from(m.tool_in_spindle),
            "_selected_tool" => f64::from(m.selected_tool),
            "_current_pocket" => m.spindle_tool().map_or(-1.0, |t| f64::from(t.pocket)),
            "_selected_pocket" => m
                .tools
                .get(m.selected_tool)
                .map_or(-1.0, |t| f64::from(t.pocket)),
            "_metric_machine" => 1.0,
            "_x" => rel(0)?,
            "_y" => rel(1)?,
            "_z" => rel(2)?,
            "_a" => rel(3)?,
            "_b" => rel(4)?,
            "_c" => rel(5)?,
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

    #[inline]
    fn ended(&self) -> bool {
        self.state().ended.is_some()
    }

    #[inline]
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

/// The coordinate system or stored position a parameter belongs to.
fn group_name(n: u32) -> String {
    const SYSTEMS: [&str; 9] = [
        "G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3",
    ];
    match n {
        5161..=5169 => "the G28 position".into(),
        5181..=5189 => "the G30 position".into(),
        5211..=5219 => "the G92 offset".into(),
        5221..=5390 => SYSTEMS[((n - 5221) / 20) as usize].into(),
        5061..=5069 => "the probe result".into(),
        _ => format!("#{n}"),
    }
}
