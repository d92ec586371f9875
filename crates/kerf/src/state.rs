//! The machine's state file and tool table for the command line: the files
//! are `kerf_files::MachineFiles` (shared with kerfd: read before a program,
//! written back atomically when the program changed them); this module
//! turns them and the config into the interpreter's settings.

pub use kerf_files::MachineFiles;

/// The interpreter's settings for a machine: its state, tools, travel.
pub fn interp_config(
    config: Option<&kerf_config::Config>,
    files: &MachineFiles,
    initial_position: kerf_gcode::Position,
) -> kerf_gcode::Config {
    let mut c = kerf_gcode::Config {
        initial_position,
        machine: files.machine().clone(),
        lenient_tools: config.is_none() && !files.has_tools(),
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
