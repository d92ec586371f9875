//! Subroutine files for streamed programs: `o<name> call` of a subroutine
//! the stream has not defined reads `name.ngc` from `[gcode]
//! subroutine_path` (the daemon does the IO; kerf-gcode does none).

use std::path::{Path, PathBuf};

use kerf_gcode::{SubroutineFile, Subroutines};

/// The directories of `[gcode] subroutine_path`, relative ones resolved
/// against the configuration file's directory.
#[derive(Debug, Clone, Default)]
pub struct Dirs {
    dirs: Vec<PathBuf>,
}

impl Dirs {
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
}

impl Subroutines for Dirs {
    fn find(&mut self, name: &str) -> Option<Result<SubroutineFile, String>> {
        // LinuxCNC's file names: lower case letters, digits, '-' and '_' (no
        // path can come in through a subroutine name).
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
