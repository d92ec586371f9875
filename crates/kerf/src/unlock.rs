//! `kerf unlock --port DEVICE` (a grbl board) or `--to HOST:PORT` (kerfd):
//! the way out of Alarm. Sends grbl's kill-alarm-lock `$X`, then prints the
//! machine's status report, so the state after is seen, not assumed.
//!
//! `$X` clears the lock without homing: the machine's position may be wrong
//! after a limit switch or an abort (home it with `$H` where it has
//! switches). Exit status: 0 the machine is out of Alarm, 1 it is still in
//! Alarm or refused `$X` (error:N), 2 it cannot be opened or reached.

use std::io::Write as _;
use std::process::ExitCode;
use std::time::Duration;

use kerf_grbl::link::{Link, LinkOptions, open_serial};
use kerf_grbl::status::{MachineState, StatusReport};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// A grbl board's serial device.
    #[arg(
        long,
        value_name = "DEVICE",
        conflicts_with = "to",
        required_unless_present = "to"
    )]
    pub port: Option<String>,
    /// kerfd's address (grbl 1.1 over TCP).
    #[arg(long, value_name = "HOST:PORT")]
    pub to: Option<String>,
    /// Serial baud rate (default: the config's grbl.baud).
    #[arg(long, allow_negative_numbers = true)]
    pub baud: Option<u32>,
    /// Seconds to wait for each answer.
    #[arg(
        long,
        default_value_t = 5.0,
        value_name = "S",
        allow_negative_numbers = true
    )]
    pub timeout: f64,
    /// Machine configuration (TOML), for `[grbl] baud`; default: the
    /// built-in machine.
    #[arg(long, value_name = "FILE")]
    pub config: Option<std::path::PathBuf>,
}

pub fn run(args: &Args) -> ExitCode {
    let (place, result) = match (&args.port, &args.to) {
        (Some(port), _) => (port.clone(), on_board(args, port)),
        (None, Some(to)) => (to.clone(), crate::remote::unlock(to, args.timeout)),
        (None, None) => {
            crate::report!(
                "kerf unlock: give --port DEVICE (a grbl board) or --to HOST:PORT (kerfd)"
            );
            return ExitCode::from(2);
        }
    };
    let (answer, report) = match result {
        Ok(r) => r,
        Err(e) => {
            crate::report!("kerf unlock: {place}: {e}");
            return ExitCode::from(2);
        }
    };
    let mut out = std::io::stdout().lock();
    if let Err(e) = writeln!(out, "{}", report.format(false).trim_end()).and_then(|()| out.flush())
    {
        crate::report!("kerf: writing to standard output: {e}");
        return ExitCode::from(2);
    }
    if let Err(code) = answer {
        crate::report!(
            "kerf unlock: {place} answered error:{code} to $X: {}",
            kerf_grbl::ErrorCode::from_number(code)
                .map(kerf_grbl::ErrorCode::description)
                .unwrap_or("an error code grbl 1.1h does not define")
        );
        return ExitCode::from(1);
    }
    if report.state == MachineState::Alarm {
        crate::report!(
            "kerf unlock: {place} is still in Alarm (a limit switch still pressed, or homing required: $H)"
        );
        return ExitCode::from(1);
    }
    crate::report!(
        "kerf unlock: {place}: alarm lock cleared; the position is not homed: check it before cutting"
    );
    ExitCode::SUCCESS
}

/// `$X` to the grbl board on `port`, then its status report.
fn on_board(args: &Args, port: &str) -> Result<(Result<(), u8>, StatusReport), String> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        return Err(format!(
            "--timeout {} must be a positive number",
            args.timeout
        ));
    }
    let config = crate::convert::load_config(args.config.as_ref())?;
    let timeout = Duration::from_secs_f64(args.timeout);
    let device =
        open_serial(port, args.baud.unwrap_or(config.grbl.baud)).map_err(|e| e.to_string())?;
    let mut link = Link::new(device, LinkOptions::default());
    link.connect().map_err(|e| e.to_string())?;
    let (_, answer) = link.command("$X", timeout).map_err(|e| e.to_string())?;
    let report = link.status(timeout).map_err(|e| e.to_string())?;
    Ok((answer, report))
}
