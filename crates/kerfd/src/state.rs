//! The machine's state file and tool table next to its config
//! (docs/config.md, "The state file"): read at start, written atomically (a
//! temporary file renamed over the old one) whenever a line a sender sends
//! changes them (G10, G28.1, G30.1, G92, G54..., M6, M61). The format is
//! `kerf_gcode::StateFile`'s; `kerf run` keeps the same files.

use std::path::{Path, PathBuf};

use kerf_gcode::{MachineState, StateFile, ToolTable};
use tracing::{info, warn};

/// The files of one machine and what they held when last read or written.
#[derive(Debug, Clone, Default)]
pub struct MachineFiles {
    state_path: Option<PathBuf>,
    tools_path: Option<PathBuf>,
    tools_name: Option<String>,
    saved: MachineState,
}

impl MachineFiles {
    /// The state of the machine configured in `config` (none: the built-in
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
            None => Some(config.with_extension("tbl")),
        };
        if let Some(path) = &tools_path {
            match std::fs::read_to_string(path) {
                Ok(text) => {
                    machine.tools =
                        ToolTable::parse(&text).map_err(|e| format!("{}:{e}", path.display()))?;
                }
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(format!("{}: {e}", path.display())),
            }
        }
        Ok(Self {
            state_path: Some(state_path),
            tools_name: tools_name.or_else(|| {
                tools_path
                    .as_ref()
                    .and_then(|p| p.file_name())
                    .map(|n| n.to_string_lossy().into_owned())
            }),
            tools_path,
            saved: machine,
        })
    }

    /// The machine state last read or written.
    pub fn machine(&self) -> &MachineState {
        &self.saved
    }

    /// Writes what changed since the last save; a write that fails is logged
    /// and tried again at the next change.
    pub fn save(&mut self, now: &MachineState) {
        let Some(state_path) = self.state_path.clone() else {
            return;
        };
        let tools_changed = now.tools != self.saved.tools;
        if !tools_changed && now.same_persistent_state(&self.saved) {
            return;
        }
        if tools_changed && let Some(path) = &self.tools_path {
            if let Err(e) = write_atomic(path, &now.tools.to_string()) {
                warn!("tool table not saved: {e}");
                return;
            }
            info!("tool table written to {}", path.display());
        }
        let text = StateFile::to_text(now, self.tools_name.as_deref());
        if let Err(e) = write_atomic(&state_path, &text) {
            warn!("machine state not saved: {e}");
            return;
        }
        self.saved = now.clone();
    }
}

/// `text` into a temporary file beside `path`, synced, then renamed over it.
fn write_atomic(path: &Path, text: &str) -> Result<(), String> {
    use std::io::Write as _;
    let tmp = path.with_extension(format!("tmp{}", std::process::id()));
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
