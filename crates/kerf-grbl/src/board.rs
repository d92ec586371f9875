//! What kerf reads from a grbl board when it connects, to know where the
//! board stands and how it executes what it is sent: `$$` (the arc tolerance
//! `$12`, `$13` inches, steps per mm...), `$I` (planner blocks, receive
//! buffer), `$G` and `$#` (the work coordinate offset) and a status report
//! (state, position). Pure: [`crate::link::Link::board_info`] asks.

use std::collections::BTreeMap;

use crate::client::BoardMessage;
use crate::convert::GrblArcs;
use crate::number::MM_PER_INCH;
use crate::status::{MachineState, Position, StatusReport};

/// A board's `$$` table as it printed it (id to value).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BoardSettings {
    values: BTreeMap<u16, f64>,
}

impl BoardSettings {
    /// Reads `$N=V` lines; other lines are ignored.
    pub fn from_lines<'a>(lines: impl IntoIterator<Item = &'a str>) -> Self {
        let mut s = Self::default();
        for line in lines {
            if let BoardMessage::Setting { id, value } = BoardMessage::parse(line)
                && let Ok(v) = value.trim().parse::<f64>()
                && v.is_finite()
            {
                s.values.insert(id, v);
            }
        }
        s
    }

    pub fn insert(&mut self, id: u16, value: f64) {
        self.values.insert(id, value);
    }

    pub fn get(&self, id: u16) -> Option<f64> {
        self.values.get(&id).copied()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Every setting, in id order.
    pub fn iter(&self) -> impl Iterator<Item = (u16, f64)> + '_ {
        self.values.iter().map(|(k, v)| (*k, *v))
    }

    /// `$12`, how the board cuts arcs (grbl's default 0.002 mm when the
    /// board did not say).
    pub fn arcs(&self) -> GrblArcs {
        GrblArcs::new(
            self.get(12)
                .filter(|v| *v > 0.0)
                .unwrap_or(GrblArcs::default().arc_tolerance_mm),
        )
    }

    /// `$13=1`: the board reports positions in inches.
    pub fn report_inches(&self) -> bool {
        self.get(13).is_some_and(|v| v != 0.0)
    }

    /// `$100`-`$102` (grbl's default 250 when missing).
    pub fn steps_per_mm(&self) -> [f64; 3] {
        std::array::from_fn(|i| {
            self.get(100 + i as u16)
                .filter(|v| *v > 0.0)
                .unwrap_or(250.0)
        })
    }

    /// The longest step of X, Y and Z, mm: how far grbl's rounding of a
    /// target to whole steps may move it (half of it, per axis).
    pub fn step_mm(&self) -> f64 {
        self.steps_per_mm()
            .iter()
            .map(|s| 1.0 / s)
            .fold(0.0, f64::max)
    }
}

/// What a board said when kerf connected.
#[derive(Debug, Clone, PartialEq)]
pub struct BoardInfo {
    pub settings: BoardSettings,
    /// `[VER:...]`
    pub version: Option<String>,
    /// `[OPT:...,blocks,bytes]`
    pub planner_blocks: Option<usize>,
    pub rx_buffer_bytes: Option<usize>,
    pub state: MachineState,
    /// Machine position, mm.
    pub mpos_mm: [f64; 3],
    /// The work coordinate offset in force (work = machine - offset), mm.
    pub wco_mm: [f64; 3],
}

impl BoardInfo {
    /// The work position, mm.
    pub fn wpos_mm(&self) -> [f64; 3] {
        std::array::from_fn(|i| self.mpos_mm[i] - self.wco_mm[i])
    }
}

/// A probe cycle's outcome as the board reported it (`[PRB:x,y,z:s]`,
/// sent by grbl 1.1 before the probe line's `ok`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeReport {
    /// Machine position latched at the trip (or where the move ended
    /// without one, G38.3/G38.5), mm.
    pub mpos_mm: [f64; 3],
    /// The probe input changed during the move.
    pub tripped: bool,
}

impl ProbeReport {
    /// The body of `[PRB:...]`: `x,y,z:s` (more axes allowed, the first
    /// three kept), in the board's report units.
    pub fn parse(body: &str, inches: bool) -> Option<Self> {
        let (axes, flag) = body.rsplit_once(':')?;
        let tripped = match flag.trim() {
            "1" => true,
            "0" => false,
            _ => return None,
        };
        let v: Vec<f64> = axes
            .split(',')
            .map(|t| t.trim().parse::<f64>().ok().filter(|v| v.is_finite()))
            .collect::<Option<_>>()?;
        if v.len() < 3 {
            return None;
        }
        let scale = if inches { 25.4 } else { 1.0 };
        Some(Self {
            mpos_mm: [v[0] * scale, v[1] * scale, v[2] * scale],
            tripped,
        })
    }
}

/// `[VER:1.1h.20190830:]` -> version; `[OPT:V,15,128]` -> blocks, bytes.
pub fn build_info(lines: &[String]) -> (Option<String>, Option<usize>, Option<usize>) {
    let mut version = None;
    let (mut blocks, mut bytes) = (None, None);
    for line in lines {
        if let BoardMessage::Feedback { tag, body } = BoardMessage::parse(line) {
            match tag.as_str() {
                "VER" => version = Some(body.split(':').next().unwrap_or("").to_string()),
                "OPT" => {
                    let f: Vec<&str> = body.split(',').collect();
                    blocks = f.get(1).and_then(|v| v.trim().parse().ok());
                    bytes = f.get(2).and_then(|v| v.trim().parse().ok());
                }
                _ => {}
            }
        }
    }
    (version, blocks, bytes)
}

/// The work coordinate offset from `$G`'s `[GC:...]` (which of G54-G59 is
/// in force) and `$#`'s `[G54:...]`..`[G92:...]` `[TLO:...]`, as grbl adds
/// them up (system + G92, tool length on Z); in mm (`inches`: `$13=1`).
pub fn work_offset(lines: &[String], inches: bool) -> Option<[f64; 3]> {
    let mut system = None;
    let mut tables: BTreeMap<String, [f64; 3]> = BTreeMap::new();
    let mut tlo = 0.0;
    let scale = if inches { MM_PER_INCH } else { 1.0 };
    for line in lines {
        let BoardMessage::Feedback { tag, body } = BoardMessage::parse(line) else {
            continue;
        };
        if tag == "GC" {
            system = body
                .split_whitespace()
                .find(|w| matches!(*w, "G54" | "G55" | "G56" | "G57" | "G58" | "G59"))
                .map(str::to_string);
        } else if tag == "TLO" {
            tlo = body.trim().parse::<f64>().ok()? * scale;
        } else if tag.starts_with('G') {
            let v: Vec<f64> = body
                .split(':')
                .next()
                .unwrap_or("")
                .split(',')
                .filter_map(|t| t.trim().parse().ok())
                .collect();
            if v.len() >= 3 {
                tables.insert(tag, [v[0] * scale, v[1] * scale, v[2] * scale]);
            }
        }
    }
    let base = *tables.get(system.as_deref()?)?;
    let g92 = tables.get("G92").copied().unwrap_or([0.0; 3]);
    let mut w: [f64; 3] = std::array::from_fn(|i| base[i] + g92[i]);
    w[2] += tlo;
    Some(w)
}

/// The machine position of a report, mm, given the offset in force.
pub fn machine_position(report: &StatusReport, wco_mm: [f64; 3], inches: bool) -> [f64; 3] {
    let scale = if inches { MM_PER_INCH } else { 1.0 };
    match report.position {
        Position::Machine(p) => p.map(|v| v * scale),
        Position::Work(p) => std::array::from_fn(|i| p[i] * scale + wco_mm[i]),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(text: &str) -> Vec<String> {
        text.lines().map(str::to_string).collect()
    }

    #[test]
    fn settings_build_info_and_offsets_are_read_as_grbl_prints_them() {
        let s = BoardSettings::from_lines(["$12=0.010", "$13=0", "$100=80.000", "ok", "$x=1"]);
        assert_eq!(s.arcs().arc_tolerance_mm, 0.01);
        assert_eq!(s.steps_per_mm(), [80.0, 250.0, 250.0]);
        assert_eq!(s.step_mm(), 1.0 / 80.0);
        assert!(!s.report_inches());
        assert_eq!(BoardSettings::default().arcs().arc_tolerance_mm, 0.002);
        let (v, b, r) = build_info(&lines("[VER:1.1h.20190830:]\n[OPT:V,15,128]\nok"));
        assert_eq!(
            (v.as_deref(), b, r),
            (Some("1.1h.20190830"), Some(15), Some(128))
        );
        let p = lines(
            "[GC:G0 G55 G17 G21 G90 G94 M5 M9 T0 F0 S0]\n[G54:1.000,2.000,3.000]\n[G55:10.000,0.000,-5.000]\n[G92:0.500,0.000,0.000]\n[TLO:1.000]\n[PRB:0.000,0.000,0.000:0]",
        );
        assert_eq!(work_offset(&p, false), Some([10.5, 0.0, -4.0]));
        assert_eq!(work_offset(&p[1..], false), None, "no $G, no offset");
        let r = StatusReport::parse("<Idle|WPos:1.000,1.000,1.000|FS:0,0>").unwrap();
        assert_eq!(
            machine_position(&r, [1.0, 2.0, 3.0], false),
            [2.0, 3.0, 4.0]
        );
        let r = StatusReport::parse("<Idle|MPos:1.0000,0.0000,0.0000|FS:0,0>").unwrap();
        assert_eq!(machine_position(&r, [0.0; 3], true), [25.4, 0.0, 0.0]);
    }

    #[test]
    fn probe_reports_are_read_in_the_boards_units() {
        assert_eq!(
            ProbeReport::parse("1.000,-2.500,-3.125:1", false),
            Some(ProbeReport {
                mpos_mm: [1.0, -2.5, -3.125],
                tripped: true
            })
        );
        let p = ProbeReport::parse("0.1000,0.0000,-1.0000,5.000:0", true).unwrap();
        assert!(!p.tripped);
        assert!((p.mpos_mm[0] - 2.54).abs() < 1e-12 && (p.mpos_mm[2] + 25.4).abs() < 1e-12);
        for bad in ["1,2:1", "1,2,3", "1,2,x:1", "1,2,3:2", "", "nan,0,0:1"] {
            assert_eq!(ProbeReport::parse(bad, false), None, "{bad}");
        }
    }
}
