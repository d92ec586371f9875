//! The interpreter's machine state: what outlives a program and what LinuxCNC
//! keeps in its numbered parameters (`#5061`-`#5070` probe, `#5161`-`#5189`
//! G28/G30, `#5210`-`#5219` G92, `#5220`-`#5390` work offsets, `#5400`-`#5413`
//! the tool in the spindle).
//!
//! Lengths are machine units, mm; angles degrees. [`MachineState::parameter`]
//! and [`MachineState::set_parameter`] read and write it by LinuxCNC's
//! parameter numbers, in the same units (LinuxCNC's parameters are in the
//! machine's units too, whatever G20/G21 says). The CLI and the daemon own the
//! file it is saved in; this module does no IO.

use std::collections::BTreeMap;

use crate::canonical::Position;

/// How many work coordinate systems there are: G54, G55, G56, G57, G58, G59,
/// G59.1, G59.2, G59.3.
pub const COORDINATE_SYSTEMS: usize = 9;

/// One entry of the tool table (LinuxCNC's `T1 P1 D6.35 Z+12.5 ;comment`).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tool {
    /// P: the pocket (LinuxCNC's; kerf's tool changes are manual, so it is kept
    /// and reported only).
    pub pocket: u32,
    /// X Y Z A B C: the tool's offsets (mm, degrees); Z is the tool length
    /// that G43 applies.
    pub offset: Position,
    /// D: the diameter (mm), for cutter compensation.
    pub diameter_mm: f64,
    /// I, J: lathe front and back angles (degrees), kept and reported only.
    pub front_angle_deg: f64,
    pub back_angle_deg: f64,
    /// Q: lathe orientation, kept and reported only.
    pub orientation: u32,
    /// The `;` comment of the entry.
    pub comment: String,
}

/// The tool table, by tool number.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ToolTable {
    tools: BTreeMap<u32, Tool>,
}

impl ToolTable {
    pub fn new() -> Self {
        Self::default()
    }
    pub fn get(&self, tool: u32) -> Option<&Tool> {
        self.tools.get(&tool)
    }
    pub fn get_mut(&mut self, tool: u32) -> Option<&mut Tool> {
        self.tools.get_mut(&tool)
    }
    /// Adds or replaces the entry of `number`.
    pub fn insert(&mut self, number: u32, tool: Tool) -> Option<Tool> {
        self.tools.insert(number, tool)
    }
    pub fn remove(&mut self, number: u32) -> Option<Tool> {
        self.tools.remove(&number)
    }
    /// Entries in tool-number order.
    pub fn iter(&self) -> impl Iterator<Item = (u32, &Tool)> + '_ {
        self.tools.iter().map(|(n, t)| (*n, t))
    }
    pub fn len(&self) -> usize {
        self.tools.len()
    }
    pub fn is_empty(&self) -> bool {
        self.tools.is_empty()
    }
    /// The tool's length (its Z offset, mm), if it is in the table.
    pub fn length_mm(&self, tool: u32) -> Option<f64> {
        self.get(tool).map(|t| t.offset.0[2])
    }
}

/// The result of the last G38 probe move (`#5061`-`#5070`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ProbeResult {
    /// Where the probe tripped (or where the move ended if it did not), in
    /// machine coordinates (mm, degrees): grbl's `[PRB:...]`.
    pub machine: Position,
    /// The same point in the work coordinates and units the G38 ran in
    /// (LinuxCNC's `#5061`-`#5066`).
    pub program: Position,
    /// `#5070`: the probe tripped.
    pub tripped: bool,
}

/// What a program changes that is not a modal setting: work offsets, G92,
/// stored positions, tools, the probe result. The CLI and the daemon load it
/// from their state file and save it when [`Interpreter::machine`](crate::Interpreter::machine)
/// has changed.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MachineState {
    /// G54 ... G59.3: the machine coordinates of each system's origin
    /// (`#5221 + 20·i` ...).
    pub coordinate_systems: [Position; COORDINATE_SYSTEMS],
    /// XY rotation of each system, degrees (`#5230 + 20·i`, G10 L2 R).
    pub rotation_deg: [f64; COORDINATE_SYSTEMS],
    /// The active system, 0 (G54) to 8 (G59.3) (`#5220` is this plus one).
    pub coordinate_system: usize,
    /// G92 offsets as stored (`#5211`-`#5216`), added to the work offset while
    /// [`g92_applied`](Self::g92_applied) (`#5210`); G92.2 clears the flag and
    /// keeps the values, G92.3 sets it again.
    pub g92_offset: Position,
    pub g92_applied: bool,
    /// G28 and G30 stored positions, machine coordinates (`#5161`-`#5166`,
    /// `#5181`-`#5186`), set by G28.1 / G30.1.
    pub g28: Position,
    pub g30: Position,
    pub tools: ToolTable,
    /// T: the tool selected for the next M6.
    pub selected_tool: u32,
    /// The tool in the spindle (`#5400`); 0 is none.
    pub tool_in_spindle: u32,
    /// The tool length offset in effect (G43, G43.1, G43.2; zero after G49),
    /// added to the program-to-machine offset of each axis.
    pub tool_offset: Position,
    pub probe: ProbeResult,
}

/// Why [`MachineState::set_parameter`] refused a value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParameterError {
    /// Not one of the machine state's parameters (the caller keeps it).
    NotMachineState,
    /// A parameter the program may read but not write (`#5400`-`#5413`).
    ReadOnly,
    /// A U, V or W slot: kerf machines have X Y Z A B C; only 0 can be stored.
    NoSuchAxis { letter: char },
    /// `#5220` must be 1 to 9.
    BadCoordinateSystem,
    /// A rotation other than 0: kerf does not rotate coordinate systems.
    RotationUnsupported,
}

/// Axis slots of a LinuxCNC parameter group (X Y Z A B C U V W): kerf's axis
/// index, or the missing letter.
fn slot(k: u32) -> Result<usize, char> {
    match k {
        0..=5 => Ok(k as usize),
        6 => Err('U'),
        7 => Err('V'),
        _ => Err('W'),
    }
}

impl MachineState {
    /// The program-to-machine offset of an axis: the active work offset, the
    /// G92 offset if applied, and the tool offset in effect.
    pub fn offset(&self, axis: usize) -> f64 {
        let work = self
            .coordinate_systems
            .get(self.coordinate_system)
            .map_or(0.0, |p| p.0[axis]);
        let g92 = if self.g92_applied {
            self.g92_offset.0[axis]
        } else {
            0.0
        };
        work + g92 + self.tool_offset.0[axis]
    }

    /// The whole program-to-machine offset (grbl's WCO).
    pub fn offsets(&self) -> Position {
        Position(std::array::from_fn(|i| self.offset(i)))
    }

    /// The G92 offset in effect (zero while not applied).
    pub fn g92_in_effect(&self) -> Position {
        if self.g92_applied {
            self.g92_offset
        } else {
            Position::default()
        }
    }

    /// The tool in the spindle's table entry, if any.
    pub fn spindle_tool(&self) -> Option<&Tool> {
        match self.tool_in_spindle {
            0 => None,
            t => self.tools.get(t),
        }
    }

    /// True for the parameter numbers this state holds.
    pub fn is_parameter(number: u32) -> bool {
        match number {
            5061..=5070 | 5161..=5169 | 5181..=5189 | 5210..=5220 | 5400..=5413 => true,
            5221..=5390 => (number - 5221) % 20 < 10,
            _ => false,
        }
    }

    /// A parameter by LinuxCNC's number, or None if the machine state does not
    /// hold it. (Parameters that need the current position, `#5420`-`#5428`,
    /// are the interpreter's: [`Interpreter::parameter`](crate::Interpreter::parameter).)
    pub fn parameter(&self, number: u32) -> Option<f64> {
        let axis = |p: &Position, k: u32| slot(k).map_or(0.0, |i| p.0[i]);
        Some(match number {
            5061..=5069 => axis(&self.probe.program, number - 5061),
            5070 => f64::from(u8::from(self.probe.tripped)),
            5161..=5169 => axis(&self.g28, number - 5161),
            5181..=5189 => axis(&self.g30, number - 5181),
            5210 => f64::from(u8::from(self.g92_applied)),
            5211..=5219 => axis(&self.g92_offset, number - 5211),
            5220 => (self.coordinate_system + 1) as f64,
            5221..=5390 => {
                let (system, k) = ((number - 5221) / 20, (number - 5221) % 20);
                match k {
                    0..=8 => axis(&self.coordinate_systems[system as usize], k),
                    9 => self.rotation_deg[system as usize],
                    // The ten numbers between two systems are not the state's.
                    _ => return None,
                }
            }
            5400 => f64::from(self.tool_in_spindle),
            5401..=5413 => {
                let tool = self.spindle_tool();
                let t = |f: fn(&Tool) -> f64| tool.map_or(0.0, f);
                match number {
                    5401..=5409 => tool.map_or(0.0, |t| axis(&t.offset, number - 5401)),
                    5410 => t(|t| t.diameter_mm),
                    5411 => t(|t| t.front_angle_deg),
                    5412 => t(|t| t.back_angle_deg),
                    _ => t(|t| f64::from(t.orientation)),
                }
            }
            _ => return None,
        })
    }

    /// Sets a parameter by LinuxCNC's number. Work offsets take effect at once
    /// (kerf keeps one copy of them; LinuxCNC re-reads an active system's
    /// parameters only when it is selected again).
    pub fn set_parameter(&mut self, number: u32, value: f64) -> Result<(), ParameterError> {
        let set = |p: &mut Position, k: u32| -> Result<(), ParameterError> {
            match slot(k) {
                Ok(i) => {
                    p.0[i] = value;
                    Ok(())
                }
                Err(_) if value == 0.0 => Ok(()),
                Err(letter) => Err(ParameterError::NoSuchAxis { letter }),
            }
        };
        match number {
            5061..=5069 => set(&mut self.probe.program, number - 5061),
            5070 => {
                self.probe.tripped = value != 0.0;
                Ok(())
            }
            5161..=5169 => set(&mut self.g28, number - 5161),
            5181..=5189 => set(&mut self.g30, number - 5181),
            5210 => {
                self.g92_applied = value != 0.0;
                Ok(())
            }
            5211..=5219 => set(&mut self.g92_offset, number - 5211),
            5220 => {
                let n = value.round();
                if value.fract() != 0.0 || !(1.0..=COORDINATE_SYSTEMS as f64).contains(&n) {
                    return Err(ParameterError::BadCoordinateSystem);
                }
                self.coordinate_system = n as usize - 1;
                Ok(())
            }
            5221..=5390 => {
                let (system, k) = ((number - 5221) / 20, (number - 5221) % 20);
                match k {
                    0..=8 => set(&mut self.coordinate_systems[system as usize], k),
                    9 if value == 0.0 => {
                        self.rotation_deg[system as usize] = 0.0;
                        Ok(())
                    }
                    9 => Err(ParameterError::RotationUnsupported),
                    _ => Err(ParameterError::NotMachineState),
                }
            }
            5400..=5413 => Err(ParameterError::ReadOnly),
            _ => Err(ParameterError::NotMachineState),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_alias_the_state() {
        let mut m = MachineState::default();
        m.set_parameter(5241, 10.0).unwrap(); // G55 X
        m.set_parameter(5383, -2.5).unwrap(); // G59.3 Z
        m.set_parameter(5163, 7.0).unwrap(); // G28 Z
        m.set_parameter(5220, 2.0).unwrap();
        assert_eq!(m.coordinate_systems[1].0[0], 10.0);
        assert_eq!(m.coordinate_systems[8].0[2], -2.5);
        assert_eq!(m.g28.0[2], 7.0);
        assert_eq!(m.coordinate_system, 1);
        assert_eq!(m.parameter(5241), Some(10.0));
        assert_eq!(m.parameter(5220), Some(2.0));
        assert_eq!(m.offset(0), 10.0);
        assert_eq!(m.parameter(5227), Some(0.0)); // U
        assert_eq!(
            m.set_parameter(5227, 1.0),
            Err(ParameterError::NoSuchAxis { letter: 'U' })
        );
        assert_eq!(m.set_parameter(5400, 1.0), Err(ParameterError::ReadOnly));
        assert_eq!(m.parameter(5000), None);
        assert_eq!(m.parameter(5235), None);
        assert!(!MachineState::is_parameter(5235));
        assert!(MachineState::is_parameter(5230));
        assert!(MachineState::is_parameter(5070));
        assert_eq!(
            m.set_parameter(5230, 30.0),
            Err(ParameterError::RotationUnsupported)
        );
    }

    #[test]
    fn spindle_tool_parameters() {
        let mut m = MachineState::default();
        let mut t = Tool {
            pocket: 3,
            diameter_mm: 6.35,
            ..Tool::default()
        };
        t.offset.0[2] = 12.5;
        m.tools.insert(3, t);
        assert_eq!(m.parameter(5403), Some(0.0));
        m.tool_in_spindle = 3;
        assert_eq!(m.parameter(5400), Some(3.0));
        assert_eq!(m.parameter(5403), Some(12.5));
        assert_eq!(m.parameter(5410), Some(6.35));
    }
}
