//! The machine state file: what [`MachineState`] keeps between runs, as TOML
//! (docs/config.md, "The state file"). Text in, text out: the CLI and the
//! daemon read it, and write it atomically (a temporary file renamed over it)
//! when the state has changed.
//!
//! ```toml
//! # kerf machine state: written by kerf and kerfd
//! version = 1
//! tool_table = "tools.tbl"
//! coordinate_system = 1
//! tool_in_spindle = 3
//! g92_applied = false
//!
//! [offsets]
//! G54 = [10.0, 20.0, -5.0, 0.0, 0.0, 0.0]
//! "G59.3" = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
//! G92 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
//! G28 = [0.0, 0.0, 50.0, 0.0, 0.0, 0.0]
//! G30 = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
//! ```

use std::fmt::Write as _;

use serde::Deserialize;

use super::machine::{COORDINATE_SYSTEMS, MachineState};
use crate::canonical::Position;
use crate::error::{Error, ErrorKind};

/// The version this build writes and reads.
pub const STATE_FILE_VERSION: u32 = 1;

const SYSTEMS: [&str; COORDINATE_SYSTEMS] = [
    "G54", "G55", "G56", "G57", "G58", "G59", "G59.1", "G59.2", "G59.3",
];

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    version: u32,
    #[serde(default)]
    tool_table: Option<String>,
    #[serde(default = "one")]
    coordinate_system: usize,
    #[serde(default)]
    tool_in_spindle: u32,
    #[serde(default)]
    g92_applied: bool,
    #[serde(default)]
    offsets: Offsets,
}

fn one() -> usize {
    1
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct Offsets {
    #[serde(rename = "G54")]
    g54: Option<[f64; 6]>,
    #[serde(rename = "G55")]
    g55: Option<[f64; 6]>,
    #[serde(rename = "G56")]
    g56: Option<[f64; 6]>,
    #[serde(rename = "G57")]
    g57: Option<[f64; 6]>,
    #[serde(rename = "G58")]
    g58: Option<[f64; 6]>,
    #[serde(rename = "G59")]
    g59: Option<[f64; 6]>,
    #[serde(rename = "G59.1")]
    g59_1: Option<[f64; 6]>,
    #[serde(rename = "G59.2")]
    g59_2: Option<[f64; 6]>,
    #[serde(rename = "G59.3")]
    g59_3: Option<[f64; 6]>,
    #[serde(rename = "G92")]
    g92: Option<[f64; 6]>,
    #[serde(rename = "G28")]
    g28: Option<[f64; 6]>,
    #[serde(rename = "G30")]
    g30: Option<[f64; 6]>,
}

/// What a state file says: the machine state (without tools: those are in the
/// tool table file it names) and the tool table's path, as written.
#[derive(Debug, Clone, PartialEq)]
pub struct StateFile {
    pub machine: MachineState,
    /// The tool table file, relative to the state file's directory unless
    /// absolute.
    pub tool_table: Option<String>,
}

fn line_col(text: &str, at: usize) -> (u32, u32) {
    let before = &text[..at.min(text.len())];
    let line = before.matches('\n').count() as u32 + 1;
    let col = before
        .rfind('\n')
        .map_or(before.len(), |k| before.len() - k - 1) as u32
        + 1;
    (line, col)
}

impl StateFile {
    /// Reads a state file; an unknown key, a bad value or another version is
    /// an error (E0402) naming its line and column.
    pub fn parse(text: &str) -> Result<StateFile, Error> {
        let file: File = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map_or((1, 1), |s| line_col(text, s.start));
            Error::new(
                line,
                column,
                ErrorKind::StateFile {
                    reason: e.message().trim().to_string(),
                },
            )
        })?;
        let at_key = |key: &str| text.find(key).map_or((1, 1), |k| line_col(text, k));
        let bad = |key: &str, reason: String| {
            let (line, column) = at_key(key);
            Error::new(line, column, ErrorKind::StateFile { reason })
        };
        if file.version != STATE_FILE_VERSION {
            return Err(bad(
                "version",
                format!(
                    "version {} is not the version this kerf reads ({STATE_FILE_VERSION})",
                    file.version
                ),
            ));
        }
        if !(1..=COORDINATE_SYSTEMS).contains(&file.coordinate_system) {
            return Err(bad(
                "coordinate_system",
                format!(
                    "coordinate_system must be 1 (G54) to 9 (G59.3), found {}",
                    file.coordinate_system
                ),
            ));
        }
        let o = &file.offsets;
        let systems = [
            o.g54, o.g55, o.g56, o.g57, o.g58, o.g59, o.g59_1, o.g59_2, o.g59_3,
        ];
        let all = systems.iter().chain([&o.g92, &o.g28, &o.g30]);
        for (name, v) in SYSTEMS.iter().chain(&["G92", "G28", "G30"]).zip(all) {
            if let Some(v) = v
                && v.iter().any(|x| !x.is_finite())
            {
                return Err(bad(
                    name,
                    format!("{name} has a value that is not a finite number"),
                ));
            }
        }
        let mut m = MachineState {
            coordinate_system: file.coordinate_system - 1,
            tool_in_spindle: file.tool_in_spindle,
            g92_applied: file.g92_applied,
            ..MachineState::default()
        };
        for (slot, v) in m.coordinate_systems.iter_mut().zip(systems) {
            *slot = Position(v.unwrap_or_default());
        }
        m.g92_offset = Position(o.g92.unwrap_or_default());
        m.g28 = Position(o.g28.unwrap_or_default());
        m.g30 = Position(o.g30.unwrap_or_default());
        m.selected_tool = m.tool_in_spindle;
        Ok(StateFile {
            machine: m,
            tool_table: file.tool_table,
        })
    }

    /// The file's text (it parses back to the same state).
    pub fn to_text(machine: &MachineState, tool_table: Option<&str>) -> String {
        let mut out = String::from(
            "# kerf machine state: written by kerf and kerfd when it changes (docs/config.md).\n\
             # Offsets are machine coordinates: X Y Z in mm, A B C in degrees.\n",
        );
        let _ = writeln!(out, "version = {STATE_FILE_VERSION}");
        if let Some(t) = tool_table {
            let _ = writeln!(out, "tool_table = {}", toml_string(t));
        }
        let _ = writeln!(
            out,
            "coordinate_system = {}",
            machine.coordinate_system.min(COORDINATE_SYSTEMS - 1) + 1
        );
        let _ = writeln!(out, "tool_in_spindle = {}", machine.tool_in_spindle);
        let _ = writeln!(out, "g92_applied = {}", machine.g92_applied);
        out.push_str("\n[offsets]\n");
        let row = |out: &mut String, name: &str, p: &Position| {
            let key = if name.contains('.') {
                format!("\"{name}\"")
            } else {
                name.to_string()
            };
            let vals: Vec<String> = p.0.iter().map(|v| format!("{:?}", v + 0.0)).collect();
            let _ = writeln!(out, "{key} = [{}]", vals.join(", "));
        };
        for (name, p) in SYSTEMS.iter().zip(&machine.coordinate_systems) {
            row(&mut out, name, p);
        }
        row(&mut out, "G92", &machine.g92_offset);
        row(&mut out, "G28", &machine.g28);
        row(&mut out, "G30", &machine.g30);
        out
    }
}

/// The state file of the machine whose config is `config`: `NAME.toml` has
/// `NAME.state.toml` beside it.
pub fn state_path(config: &std::path::Path) -> std::path::PathBuf {
    let stem = config
        .file_stem()
        .map_or_else(|| "kerf".into(), |s| s.to_string_lossy().into_owned());
    config.with_file_name(format!("{stem}.state.toml"))
}

impl MachineState {
    /// The fields the state file keeps are equal (tools aside: they are in
    /// the tool table's file).
    pub fn same_persistent_state(&self, other: &MachineState) -> bool {
        self.coordinate_systems == other.coordinate_systems
            && self.rotation_deg == other.rotation_deg
            && self.coordinate_system == other.coordinate_system
            && self.g92_offset == other.g92_offset
            && self.g92_applied == other.g92_applied
            && self.g28 == other.g28
            && self.g30 == other.g30
            && self.tool_in_spindle == other.tool_in_spindle
    }
}

/// A TOML basic string.
fn toml_string(s: &str) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => {
                let _ = write!(out, "\\u{:04X}", c as u32);
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_file_round_trips() {
        let mut m = MachineState::default();
        m.coordinate_systems[0].0 = [10.0, 20.0, -5.0, 0.0, 0.0, 90.0];
        m.coordinate_systems[8].0[2] = -1.25;
        m.coordinate_system = 8;
        m.g92_offset.0[0] = 3.0;
        m.g92_applied = true;
        m.g28.0[2] = 50.0;
        m.g30.0[1] = -7.5;
        m.tool_in_spindle = 4;
        let text = StateFile::to_text(&m, Some("tools \"one\".tbl"));
        let back = StateFile::parse(&text).unwrap();
        assert_eq!(back.tool_table.as_deref(), Some("tools \"one\".tbl"));
        m.selected_tool = 4;
        assert_eq!(back.machine, m);
    }

    #[test]
    fn bad_state_files_name_the_place() {
        let e = StateFile::parse("version = 1\ncoordinate_system = 12\n").unwrap_err();
        assert_eq!((e.line, e.code()), (2, "E0402"));
        let e = StateFile::parse("version = 1\n[offsets]\nG54 = [1, 2]\n").unwrap_err();
        assert_eq!((e.line, e.code()), (3, "E0402"));
        let e = StateFile::parse("version = 1\nfrobnicate = 2\n").unwrap_err();
        assert_eq!(e.line, 2);
        assert!(StateFile::parse("version = 2\n").is_err());
        // Everything but the version may be left out.
        let s = StateFile::parse("version = 1\n").unwrap();
        assert_eq!(s.machine, MachineState::default());
    }
}
