//! The non-modal codes of group 0 that change offsets or go to stored
//! positions: G10 (LinuxCNC's `convert_setup` and `convert_setup_tool`), G28
//! and G30 (`convert_home`), G28.1 and G30.1 (`convert_savehome`), G52 and
//! the G92 family (`convert_axis_offsets`).

use super::codes::*;
use super::machine::{COORDINATE_SYSTEMS, Tool};
use super::{Exec, FeedMode};
use crate::canonical::{Linear, MoveKind, Position};
use crate::error::{Error, ErrorKind};

impl Exec<'_> {
    /// A value word in machine units (mm for X Y Z, degrees for A B C).
    fn axis_word(&self, axis: usize) -> Option<f64> {
        self.codes
            .get(AXES[axis])
            .map(|(v, _)| if axis < 3 { v * self.unit } else { v })
    }

    fn g10_error(&self, col: u32, reason: impl Into<String>) -> Error {
        self.at(
            col,
            ErrorKind::G10 {
                reason: reason.into(),
            },
        )
    }

    /// G10 L1 / L10 / L11 (tool table), L2 / L20 (coordinate systems).
    pub(super) fn g10(&mut self, col: u32) -> Result<(), Error> {
        let Some((l, lcol)) = self.codes.get('L') else {
            return Err(self.g10_error(
                col,
                "needs L: L1, L10, L11 (tool table) or L2, L20 (work offsets)",
            ));
        };
        let l = match l {
            1.0 => 1,
            2.0 => 2,
            10.0 => 10,
            11.0 => 11,
            20.0 => 20,
            _ => {
                return Err(self.g10_error(
                    lcol,
                    format!("L{l} is not one of L1, L2, L10, L11, L20 (G10 L0, reloading the tool table, is the CLI's job)"),
                ));
            }
        };
        let (p, pcol) = self
            .codes
            .get('P')
            .ok_or_else(|| self.g10_error(col, format!("L{l} needs P")))?;
        let p_int = p.round();
        if (p - p_int).abs() > 0.0002 {
            return Err(self.g10_error(pcol, format!("P must be a whole number (found {p})")));
        }
        match l {
            2 | 20 => {
                if !(0.0..=COORDINATE_SYSTEMS as f64).contains(&p_int) {
                    return Err(self.g10_error(
                        pcol,
                        format!("P for L{l} must be 0 (the active system) or 1 (G54) to 9 (G59.3) (found {p})"),
                    ));
                }
                self.g10_coordinate_system(l, p_int as usize, col)
            }
            _ => {
                if p_int < 1.0 || p_int > f64::from(u32::MAX) {
                    return Err(self.g10_error(
                        pcol,
                        format!("P for L{l} must be a tool number, 1 or more (found {p})"),
                    ));
                }
                self.g10_tool(l, p_int as u32, pcol)
            }
        }
    }

    /// G10 L2 P (origin of system P from the axis words) and L20 (origin so
    /// the current point has the axis words' coordinates in system P).
    fn g10_coordinate_system(&mut self, l: u32, p: usize, col: u32) -> Result<(), Error> {
        for letter in ['I', 'J'] {
            if let Some((_, c)) = self.codes.get(letter) {
                return Err(self.g10_error(c, format!("{letter} is not allowed with L{l}")));
            }
        }
        if let Some((_, c)) = self.codes.get('Q') {
            return Err(self.g10_error(c, format!("Q is not allowed with L{l}")));
        }
        let system = if p == 0 {
            self.m.coordinate_system
        } else {
            p - 1
        };
        if self.comp_on() && system == self.m.coordinate_system {
            return Err(self.at(
                col,
                ErrorKind::CutterComp {
                    reason: "changing the active coordinate system is not allowed while it is on"
                        .into(),
                },
            ));
        }
        if let Some((r, rcol)) = self.codes.get('R') {
            if l == 20 {
                return Err(self.g10_error(rcol, "R is not allowed with L20"));
            }
            if r != 0.0 {
                return Err(self.at(
                    rcol,
                    ErrorKind::Unsupported {
                        what: format!("G10 L2 R{r} (coordinate system rotation)"),
                    },
                ));
            }
        }
        let here = self.base();
        let m = self.m.to_mut();
        let g92 = m.g92_in_effect();
        for (axis, letter) in AXES.iter().enumerate() {
            let Some(v) = self
                .codes
                .get(*letter)
                .map(|(v, _)| if axis < 3 { v * self.unit } else { v })
            else {
                continue;
            };
            m.coordinate_systems[system].0[axis] = if l == 2 {
                v
            } else {
                // L20: the current point's coordinate in system P becomes v.
                here.0[axis] - g92.0[axis] - m.tool_offset.0[axis] - v
            };
        }
        if self.codes.has('R') {
            m.rotation_deg[system] = 0.0;
        }
        Ok(())
    }

    /// G10 L1 P (tool P's entry from the words), L10 (offsets so the current
    /// point has the axis words' coordinates, tool offset not applied) and L11
    /// (the same in G59.3, without G92).
    fn g10_tool(&mut self, l: u32, tool: u32, pcol: u32) -> Result<(), Error> {
        let col = self.codes.g_column(group::MODAL_0, self.first_col);
        let mut entry = match self.m.tools.get(tool) {
            Some(t) => t.clone(),
            None if self.config.lenient_tools || l != 1 => {
                if !self.config.lenient_tools {
                    return Err(self.at(
                        pcol,
                        ErrorKind::UnknownTool {
                            reason: format!("G10 L{l}: tool {tool} is not in the tool table"),
                        },
                    ));
                }
                Tool {
                    pocket: tool,
                    ..Tool::default()
                }
            }
            // L1 may create the entry: a tool table written from the program.
            None => Tool {
                pocket: tool,
                ..Tool::default()
            },
        };
        let any = self.codes.has_axis() || ['R', 'Q', 'I', 'J'].iter().any(|&c| self.codes.has(c));
        if !any {
            return Err(self.g10_error(col, format!("L{l} without offsets has no effect")));
        }
        let here = self.base();
        for axis in 0..6 {
            let Some(v) = self.axis_word(axis) else {
                continue;
            };
            entry.offset.0[axis] = match l {
                1 => v,
                10 => {
                    let work = self.m.coordinate_systems[self.m.coordinate_system].0[axis];
                    here.0[axis] - work - self.m.g92_in_effect().0[axis] - v
                }
                _ => {
                    let work = self.m.coordinate_systems[COORDINATE_SYSTEMS - 1].0[axis];
                    here.0[axis] - work - v
                }
            };
        }
        if let Some((r, _)) = self.codes.get('R') {
            entry.diameter_mm = 2.0 * r * self.unit;
        }
        if let Some((i, _)) = self.codes.get('I') {
            entry.front_angle_deg = i;
        }
        if let Some((j, _)) = self.codes.get('J') {
            entry.back_angle_deg = j;
        }
        if let Some((q, qcol)) = self.codes.get('Q') {
            match super::whole(q) {
                Some(o) if o <= 9 => entry.orientation = o,
                _ => {
                    return Err(self.g10_error(
                        qcol,
                        format!("Q (tool orientation) must be a whole number 0 to 9 (found {q})"),
                    ));
                }
            }
        }
        self.m.to_mut().tools.insert(tool, entry);
        Ok(())
    }

    /// G28 / G30: rapid to the axis words' point (if any), then to the stored
    /// position: of the axes given, or of every axis when none is.
    pub(super) fn go_home(&mut self, code: GCode, col: u32) -> Result<(), Error> {
        self.refuse_in_comp(&format!("{code}"), col)?;
        let waypoint = self.target(false);
        let from = self.s.position;
        self.emit(MoveKind::Rapid(Linear { from, to: waypoint }));
        let stored = if code == G_28 { self.m.g28 } else { self.m.g30 };
        let any = self.codes.has_axis();
        let mut to = waypoint;
        for (axis, letter) in AXES.iter().enumerate() {
            if !any || self.codes.has(*letter) {
                to.0[axis] = stored.0[axis];
            }
        }
        self.emit(MoveKind::Rapid(Linear { from: waypoint, to }));
        self.s.position = to;
        self.moved_to_programmed(to);
        if self.cycle_memory().initial_mm.is_some() {
            self.cycle_memory_mut().initial_mm = None;
        }
        Ok(())
    }

    /// G28.1 / G30.1: the current machine position becomes the stored one.
    pub(super) fn save_home(&mut self, code: GCode, col: u32) -> Result<(), Error> {
        if self.comp_on() {
            return Err(self.at(
                col,
                ErrorKind::CutterComp {
                    reason: format!(
                        "{code} (setting a reference point) is not allowed while it is on"
                    ),
                },
            ));
        }
        let here = self.base();
        let m = self.m.to_mut();
        if code == G_28_1 {
            m.g28 = here;
        } else {
            m.g30 = here;
        }
        Ok(())
    }

    /// G52 (the G92 offset set directly), G92 (offsets so the current point has
    /// the axis words' coordinates), G92.1 (cleared, parameters too), G92.2
    /// (not applied, kept), G92.3 (applied again).
    pub(super) fn axis_offsets(&mut self, code: GCode, col: u32) -> Result<(), Error> {
        if self.comp_on() {
            return Err(self.at(
                col,
                ErrorKind::CutterComp {
                    reason: format!("{code} (changing axis offsets) is not allowed while it is on"),
                },
            ));
        }
        match code {
            G_52 | G_92 => {
                if !self.codes.has_axis() {
                    return Err(self.at(
                        col,
                        if code == G_92 {
                            ErrorKind::G92NoAxes
                        } else {
                            ErrorKind::Offsets {
                                code: "G52".into(),
                                reason: "needs at least one axis word".into(),
                            }
                        },
                    ));
                }
                let here = self.base();
                let values: [Option<f64>; 6] = std::array::from_fn(|axis| self.axis_word(axis));
                let m = self.m.to_mut();
                let mut g92 = m.g92_in_effect();
                let work = m.coordinate_systems[m.coordinate_system];
                for (axis, v) in values.iter().enumerate() {
                    if let Some(v) = *v {
                        g92.0[axis] = if code == G_52 {
                            v
                        } else {
                            here.0[axis] - work.0[axis] - m.tool_offset.0[axis] - v
                        };
                    }
                }
                m.g92_offset = g92;
                m.g92_applied = true;
            }
            G_92_1 => {
                let m = self.m.to_mut();
                m.g92_offset = Position::default();
                m.g92_applied = false;
            }
            G_92_2 => {
                if self.m.g92_applied {
                    self.m.to_mut().g92_applied = false;
                }
            }
            _ => {
                if !self.m.g92_applied {
                    self.m.to_mut().g92_applied = true;
                }
            }
        }
        Ok(())
    }

    /// In G93, canned cycles and probing are refused (LinuxCNC).
    pub(super) fn inverse_time(&self) -> bool {
        self.s.feed_mode == FeedMode::InverseTime
    }
}
