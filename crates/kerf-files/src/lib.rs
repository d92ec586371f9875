//! The files of a machine that the command line (`kerf`) and the daemon
//! (`kerfd`) share, so both read and write them the same way:
//!
//! - [`MachineFiles`]: the state file and tool table next to the config
//!   (docs/config.md, "The state file"): read before a program or at start,
//!   written back atomically (a temporary file, synced, then renamed over the
//!   old one) when the machine state changed, so a crash leaves the old file
//!   or the new one, never half of one;
//! - [`SubroutineDirs`]: subroutine files (`o<name> call` reads `name.ngc`)
//!   from `[gcode] subroutine_path`, for the language layer's
//!   [`Subroutines`] trait (kerf-gcode does no IO).
//!
//! For `--config DIR/NAME.toml` the state file is `DIR/NAME.state.toml`; it
//! names its tool table (relative to its directory); without one,
//! `DIR/NAME.tbl` is the tool table if it exists, and where one is written
//! when the tools change. The built-in machine (no config file) has neither:
//! it starts empty and keeps nothing.

use std::path::{Path, PathBuf};

use kerf_gcode::{MachineState, StateFile, SubroutineFile, Subroutines, ToolTable};

/// What can go wrong with a machine's files; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    #[error("{}: {source}", path.display())]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file's text is not what its format says (the message has the line).
    #[error("{}:{message}", path.display())]
    Parse { path: PathBuf, message: String },
    #[error("{}: {source}", path.display())]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Where a machine's state and tools live, and what they held when last read
/// or written.
#[derive(Debug, Clone, Default)]
pub struct MachineFiles {
    state_path: Option<PathBuf>,
    tools_path: Option<PathBuf>,
    /// As written in the state file (kept when rewriting it).
    tools_name: Option<String>,
    saved: MachineState,
    has_tools: bool,
}

impl MachineFiles {
    /// The files of the machine configured in `config` (None: the built-in
    /// machine, which keeps nothing).
    pub fn load(config: Option<&Path>) -> Result<Self, Error> {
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
                let f = StateFile::parse(&text).map_err(|e| Error::Parse {
                    path: state_path.clone(),
                    message: e.to_string(),
                })?;
                (f.machine, f.tool_table)
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => (MachineState::default(), None),
            Err(source) => {
                return Err(Error::Read {
                    path: state_path,
                    source,
                });
            }
        };
        // A table the state file names is the machine's even before it
        // exists (G10 L1 writes it); the default one only if it is there.
        let (tools_path, mut has_tools) = match &tools_name {
            Some(name) => (dir.join(name), true),
            None => (config.with_extension("tbl"), false),
        };
        match std::fs::read_to_string(&tools_path) {
            Ok(text) => {
                machine.tools = ToolTable::parse(&text).map_err(|e| Error::Parse {
                    path: tools_path.clone(),
                    message: e.to_string(),
                })?;
                has_tools = true;
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(source) => {
                return Err(Error::Read {
                    path: tools_path,
                    source,
                });
            }
        }
        Ok(Self {
            state_path: Some(state_path),
            tools_path: Some(tools_path),
            tools_name,
            saved: machine,
            has_tools,
        })
    }

    /// The machine state last read or written: the one to start from.
    pub fn machine(&self) -> &MachineState {
        &self.saved
    }

    /// The machine has a tool table (one was read, or the state file names
    /// one); without one `kerf check` does not know the tools.
    pub fn has_tools(&self) -> bool {
        self.has_tools
    }

    /// Writes back what changed since the last read or save: the tool table
    /// when the tools differ, the state file when a persistent field does (or
    /// the table it names changed). Returns the files written. After an error
    /// nothing counts as saved, so the next call tries again.
    pub fn save(&mut self, now: &MachineState) -> Result<Vec<PathBuf>, Error> {
        let Some(state_path) = self.state_path.clone() else {
            return Ok(Vec::new());
        };
        let mut written = Vec::new();
        let mut tools_name = self.tools_name.clone();
        let tools_changed = now.tools != self.saved.tools;
        if tools_changed && let Some(path) = &self.tools_path {
            write_atomic(path, &now.tools.to_string())?;
            if tools_name.is_none() {
                tools_name = path.file_name().map(|n| n.to_string_lossy().into_owned());
            }
            written.push(path.clone());
        }
        if !now.same_persistent_state(&self.saved) || !written.is_empty() {
            let text = StateFile::to_text(now, tools_name.as_deref());
            write_atomic(&state_path, &text)?;
            written.push(state_path);
        }
        self.tools_name = tools_name;
        self.has_tools |= tools_changed;
        self.saved = now.clone();
        Ok(written)
    }
}

/// Writes `text` to a temporary file beside `path`, synced, then renames it
/// over `path`: a crash leaves the old file or the new one, never half of one.
pub fn write_atomic(path: &Path, text: &str) -> Result<(), Error> {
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
    result.map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        Error::Write {
            path: path.to_path_buf(),
            source,
        }
    })
}

/// The directories `o<name> call` looks in for `name.ngc`: `[gcode]
/// subroutine_path` (relative ones against the configuration file's
/// directory), then any added with [`SubroutineDirs::then`].
#[derive(Debug, Clone, Default)]
pub struct SubroutineDirs {
    dirs: Vec<PathBuf>,
}

impl SubroutineDirs {
    pub fn new(config: &kerf_config::Config, config_file: Option<&Path>) -> Self {
        let base = config_file
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .unwrap_or_default();
        Self {
            dirs: config
                .gcode
                .subroutine_path
                .iter()
                .map(|d| base.join(d))
                .collect(),
        }
    }

    /// Looks in `dir` too, after the configured ones (the command line adds
    /// the program's own directory).
    pub fn then(mut self, dir: PathBuf) -> Self {
        self.dirs.push(dir);
        self
    }
}

impl Subroutines for SubroutineDirs {
    fn find(&mut self, name: &str) -> Option<Result<SubroutineFile, String>> {
        // LinuxCNC's rule for subroutine file names (lower case letters,
        // digits, '-', '_'): no path can come in through a subroutine name.
        if name.is_empty()
            || !name
                .bytes()
                .all(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || b == b'-' || b == b'_')
        {
            return None;
        }
        let file = format!("{name}.ngc");
        let path = self
            .dirs
            .iter()
            .map(|d| d.join(&file))
            .find(|p| p.is_file())?;
        Some(
            std::fs::read(&path)
                .map(|text| SubroutineFile {
                    path: path.display().to_string(),
                    text,
                })
                .map_err(|e| format!("{}: {e}", path.display())),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("kerf-files-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn leftovers(dir: &Path) -> Vec<String> {
        std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains(".tmp"))
            .collect()
    }

    #[test]
    fn state_and_tools_are_written_back_atomically_and_read_again() {
        let dir = scratch("roundtrip");
        let config = dir.join("mill.toml");
        std::fs::write(dir.join("mill.tbl"), "T1 P1 Z+12.5 D6 ;end mill\n").unwrap();
        let mut files = MachineFiles::load(Some(&config)).unwrap();
        assert!(files.has_tools());
        assert_eq!(files.machine().tools.length_mm(1), Some(12.5));
        let mut now = files.machine().clone();
        assert!(files.save(&now).unwrap().is_empty(), "nothing changed");
        now.coordinate_systems[1].0[0] = 100.0;
        now.tools.get_mut(1).unwrap().offset.0[2] = 13.0;
        let written = files.save(&now).unwrap();
        assert_eq!(
            written,
            vec![dir.join("mill.tbl"), dir.join("mill.state.toml")]
        );
        let again = MachineFiles::load(Some(&config)).unwrap();
        assert_eq!(again.machine().coordinate_systems[1].0[0], 100.0);
        assert_eq!(again.machine().tools.length_mm(1), Some(13.0));
        assert!(leftovers(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_machine_without_files_gets_them_when_its_state_changes() {
        let dir = scratch("fresh");
        let config = dir.join("mill.toml");
        let mut files = MachineFiles::load(Some(&config)).unwrap();
        assert!(!files.has_tools(), "no table yet");
        let mut now = files.machine().clone();
        now.coordinate_systems[0].0[1] = -5.0;
        assert_eq!(files.save(&now).unwrap(), vec![dir.join("mill.state.toml")]);
        assert!(!dir.join("mill.tbl").exists(), "the tools did not change");
        let again = MachineFiles::load(Some(&config)).unwrap();
        assert_eq!(again.machine().coordinate_systems[0].0[1], -5.0);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_built_in_machine_keeps_nothing() {
        let mut files = MachineFiles::load(None).unwrap();
        let mut now = files.machine().clone();
        now.coordinate_systems[0].0[0] = 1.0;
        assert!(files.save(&now).unwrap().is_empty());
    }

    #[test]
    fn a_broken_state_file_is_an_error_naming_it() {
        let dir = scratch("broken");
        let config = dir.join("mill.toml");
        std::fs::write(dir.join("mill.state.toml"), "this is = = not toml\n").unwrap();
        let e = MachineFiles::load(Some(&config)).unwrap_err();
        assert!(matches!(e, Error::Parse { .. }), "{e:?}");
        assert!(e.to_string().contains("mill.state.toml"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_failed_write_names_the_file_and_leaves_nothing_behind() {
        let dir = scratch("readonly");
        let missing = dir.join("no/such/dir/x.tbl");
        let e = write_atomic(&missing, "T1 P1\n").unwrap_err();
        assert!(matches!(e, Error::Write { .. }));
        assert!(e.to_string().contains("x.tbl"), "{e}");
        assert!(leftovers(&dir).is_empty());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn subroutine_names_cannot_carry_a_path() {
        let dir = scratch("subs");
        std::fs::write(dir.join("peck.ngc"), "o<peck> sub\no<peck> endsub\n").unwrap();
        let mut dirs = SubroutineDirs::default().then(dir.clone());
        assert!(dirs.find("peck").unwrap().is_ok());
        assert!(dirs.find("../peck").is_none());
        assert!(dirs.find("Peck").is_none());
        assert!(dirs.find("absent").is_none());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
