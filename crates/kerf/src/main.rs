//! The `kerf` command line. One module per subcommand; `main` only parses the
//! arguments and hands over.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// `eprintln!` that never panics: a message for standard error, dropped if
/// standard error cannot take it (`2>/dev/full`), as nothing else could
/// tell the user.
#[macro_export]
macro_rules! report {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        let mut err = std::io::stderr().lock();
        let _ = writeln!(err, $($arg)*);
    }};
}

mod check;
mod convert;
mod diag;
mod gcode;
mod lines;
mod machine;
mod plot;
mod remote;
mod run;
mod send;
mod state;
mod system_line;
mod unlock;

#[derive(Debug, Parser)]
#[command(
    name = "kerf",
    version,
    about = "kerf: a CNC motion controller that machines NURBS natively"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Validate part programs: parse and interpret every block, report every
    /// error with its place, print a summary per file.
    Check(check::Args),
    /// Run a part program: one position per axis every sample period
    /// (`--backend dry-run` prints them as CSV or JSON lines).
    Run(run::Args),
    /// Draw a part program's samples: the tool path coloured by speed
    /// deviation, with the NURBS control polygons, and speed against time.
    Plot(plot::Args),
    /// Write a part program as G-code another controller takes (`--to grbl`:
    /// NURBS as biarcs within a checked tolerance).
    Convert(convert::Args),
    /// Stream a part program with grbl's character counting to kerfd
    /// (`--to HOST:PORT`) or to a grbl board (`--port DEVICE`).
    Send(send::Args),
    /// Print kerfd's status report (`--to HOST:PORT`).
    Status(remote::Args),
    /// Feed hold on kerfd's machine, then print the status report.
    Hold(remote::Args),
    /// Cycle start (resume) on kerfd's machine, then print the status report.
    Resume(remote::Args),
    /// Soft reset kerfd's machine (an alarm if it was moving), then print the
    /// status report.
    Reset(remote::Args),
    /// The way out of Alarm: grbl's `$X` to a grbl board (`--port DEVICE`)
    /// or kerfd (`--to HOST:PORT`), then print the status report.
    Unlock(unlock::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Check(args) => check::run(&args),
        Command::Run(args) => run::run(&args),
        Command::Plot(args) => plot::run(&args),
        Command::Convert(args) => convert::run(&args),
        Command::Send(args) => send::run(&args),
        Command::Status(args) => remote::run(&args, remote::Action::Status),
        Command::Hold(args) => remote::run(&args, remote::Action::Hold),
        Command::Resume(args) => remote::run(&args, remote::Action::Resume),
        Command::Reset(args) => remote::run(&args, remote::Action::Reset),
        Command::Unlock(args) => unlock::run(&args),
    }
}
