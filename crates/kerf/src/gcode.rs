//! The G-code language for the command line: subroutine files from the
//! configured directories, the executor's options from `[gcode]`, messages.

use std::path::Path;

use kerf_files::SubroutineDirs;
use kerf_gcode::{Message, Options};

/// The subroutine files of a program run from the command line: `[gcode]
/// subroutine_path` (relative to the configuration file's directory), then
/// the program's own directory.
pub fn dirs(
    config: &kerf_config::Config,
    config_file: Option<&Path>,
    program: &Path,
) -> SubroutineDirs {
    SubroutineDirs::new(config, config_file)
        .then(program.parent().map(Path::to_path_buf).unwrap_or_default())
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
