//! The G-code language for the command line: subroutine files from the
//! configured directories, the executor's options from `[gcode]`, messages.

use std::path::{Path, PathBuf};

use kerf_gcode::{Message, Options, SubroutineFile, Subroutines};

/// `[gcode] subroutine_path` (relative to the configuration file's
/// directory), then the program's own directory.
pub struct Dirs {
    dirs: Vec<PathBuf>,
}

impl Dirs {
    pub fn new(config: &kerf_config::Config, config_file: Option<&Path>, program: &Path) -> Self {
        let base = config_file
            .and_then(Path::parent)
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let mut dirs: Vec<PathBuf> = config
            .gcode
            .subroutine_path
            .iter()
            .map(|d| base.join(d))
            .collect();
        dirs.push(program.parent().map(Path::to_path_buf).unwrap_or_default());
        Self { dirs }
    }
}

impl Subroutines for Dirs {
    fn find(&mut self, name: &str) -> Option<Result<SubroutineFile, String>> {
        // LinuxCNC's rule for subroutine file names (lower case letters,
        // digits, '-', '_'): no path can be smuggled in.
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

/// The executor's options for a program from the command line.
pub fn options(config: &kerf_config::Config, task: bool) -> Options {
    Options {
        max_blocks: config.gcode.max_blocks,
        task,
        ..Options::default()
    }
}

/// `path:line: MSG: text` (the text as the program wrote it, leading
/// blanks dropped).
pub fn message_line(path: &str, m: &Message) -> String {
    format!(
        "{}:{}: {}: {}",
        m.file.as_deref().unwrap_or(path),
        m.line,
        m.kind.name(),
        m.text.trim_start()
    )
}
