//! The machine's state file and tool table next to its config
//! (docs/config.md, "The state file"): read before a program, written back
//! atomically (a temporary file, then a rename) when the program changed them.
//!
//! For `--config DIR/NAME.toml` the state file is `DIR/NAME.state.toml`; it
//! names its tool table (relative to its directory); without one,
//! `DIR/NAME.tbl` is the tool table if it exists. The built-in machine has
//! neither: it starts empty and keeps nothing.

use std::path::{Path, PathBuf};

use kerf_gcode::{MachineState, StateFile, ToolTable};

/// Where the state and the tools live, and what they held when read.
#[derive(Debug, Clone, Default)]
pub struct MachineFiles {
    state_path: Option<PathBuf>,
    tools_path: Option<PathBuf>,
    /// As written in the state file (kept when rewriting it).
    tools_name: Option<String>,
    loaded: MachineState,
    /// A tool table was read (else `kerf check` does not know the tools).
    pub has_tools: bool,
}

impl MachineFiles {
    /// The files of the machine configured in `config` (None: the built-in
    /// machine, which keeps nothing).
    pub fn load(config: Option<&Path>) -> Result<Self, String> {
        let Some(config) = config else {
            return Ok(Self::default());
        };
        let state_path = kerf_gcode::interp::state_file::state_path(config);
        let dir = state_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let (mut machine, tools_name) = match std::fs::read_to_string(&state_path) {
            Ok(text) => {
                let f =
                    StateFile::parse(&text).map_err(|e| format!("{}:{e}", state_path.display()))?;
                (f.machine, f.tool_table)
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => (MachineState::default(), None),
            Err(e) => return Err(format!("{}: {e}", state_path.display())),
        };
        let tools_path = match &tools_name {
            Some(name) => Some(dir.join(name)),
            None => {
                let default = config.with_extension("tbl");
                default.exists().then_some(default)
            }
        };
        let mut has_tools = false;
        if let Some(path) = &tools_path {
            match std::fs::read_to_string(path) {
                Ok(text) => {
                    machine.tools =
                        ToolTable::parse(&text).map_err(|e| format!("{}:{e}", path.display()))?;
                    has_tools = true;
                }
                // A table the state file names but that is not there yet
                // starts empty (G10 L1 writes it).
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => has_tools = true,
                Err(e) => return Err(format!("{}: {e}", path.display())),
            }
        }
        Ok(Self {
            state_path: Some(state_path),
            tools_path,
            tools_name,
            loaded: machine,
            has_tools,
        })
    }

    /// The machine state to start from.
    pub fn machine(&self) -> &MachineState {
        &self.loaded
    }

    /// Writes back what `now` changed: the state file when a persistent field
    /// differs, the tool table when the tools do. Returns the files written.
    pub fn save(&mut self, now: &MachineState) -> Result<Vec<PathBuf>, String> {
        let Some(state_path) = self.state_path.clone() else {
            return Ok(Vec::new());
        };
        let mut written = Vec::new();
        if now.tools != self.loaded.tools {
            let path = match &self.tools_path {
                Some(p) => p.clone(),
                None => {
                    let p = state_path.with_file_name(
                        state_path
                            .file_name()
                            .and_then(|n| n.to_str())
                            .map_or("tools.tbl".into(), |n| {
                                n.trim_end_matches(".state.toml").to_string() + ".tbl"
                            }),
                    );
                    self.tools_name = p.file_name().map(|n| n.to_string_lossy().into_owned());
                    self.tools_path = Some(p.clone());
                    p
                }
            };
            write_atomic(&path, &now.tools.to_string())?;
            written.push(path);
        }
        if !now.same_persistent_state(&self.loaded) || !written.is_empty() {
            let text = StateFile::to_text(now, self.tools_name.as_deref());
            write_atomic(&state_path, &text)?;
            written.push(state_path);
        }
        self.loaded = now.clone();
        Ok(written)
    }
}

/// Writes `text` to a temporary file beside `path`, then renames it over
/// `path`: a crash leaves the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), String> {
    use std::io::Write as _;
    let tmp = path.with_extension(format!(
        "{}.tmp{}",
        path.extension().and_then(|e| e.to_str()).unwrap_or(""),
        std::process::id()
    ));
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(text.as_bytes())?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        format!("{}: {e}", path.display())
    })
}

/// The interpreter's settings for a machine: its state, tools, travel.
pub fn interp_config(
    config: Option<&kerf_config::Config>,
    files: &MachineFiles,
    initial_position: kerf_gcode::Position,
) -> kerf_gcode::Config {
    let mut c = kerf_gcode::Config {
        initial_position,
        machine: files.machine().clone(),
        lenient_tools: config.is_none() && !files.has_tools,
        ..kerf_gcode::Config::default()
    };
    if let Some(config) = config {
        for (axis, index) in config.axes.iter().zip(config.axis_indices()) {
            if let Some(slot) = c.travel.get_mut(index) {
                *slot = Some(axis.travel_mm);
            }
        }
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn state_and_tools_are_written_back_atomically_and_read_again() {
        let dir = std::env::temp_dir().join(format!("kerf-state-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let config = dir.join("mill.toml");
        std::fs::write(dir.join("mill.tbl"), "T1 P1 Z+12.5 D6 ;end mill\n").unwrap();
        let mut files = MachineFiles::load(Some(&config)).unwrap();
        assert!(files.has_tools);
        assert_eq!(files.machine().tools.length_mm(1), Some(12.5));
        let mut now = files.machine().clone();
        assert!(files.save(&now).unwrap().is_empty(), "nothing changed");
        now.coordinate_systems[1].0[0] = 100.0;
        now.tools.get_mut(1).unwrap().offset.0[2] = 13.0;
        let written = files.save(&now).unwrap();
        assert_eq!(written.len(), 2);
        let again = MachineFiles::load(Some(&config)).unwrap();
        assert_eq!(again.machine().coordinate_systems[1].0[0], 100.0);
        assert_eq!(again.machine().tools.length_mm(1), Some(13.0));
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .filter(|e| e.file_name().to_string_lossy().contains(".tmp"))
            .collect();
        assert!(leftovers.is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
