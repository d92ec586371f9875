//! `kerfd --config FILE`: grbl 1.1 over TCP for the machine of FILE (the
//! built-in simulated machine without one). Logs go to stderr, filtered by
//! `RUST_LOG` (default `info`), coloured only when stderr is a terminal (a
//! log file gets plain text). SIGINT or SIGTERM: the machine is brought to
//! rest within its limits, then kerfd exits.

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use kerfd::{Options, server};
use tracing_subscriber::EnvFilter;

#[derive(Debug, Parser)]
#[command(
    name = "kerfd",
    version,
    about = "kerfd: grbl 1.1 over TCP for a kerf machine"
)]
struct Args {
    /// Machine configuration (TOML); default: the built-in simulated machine.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Listen here instead of the config's daemon.listen (HOST:PORT).
    #[arg(long, value_name = "HOST:PORT")]
    listen: Option<String>,
    /// Run the simulated machine this many times faster than real time.
    #[arg(
        long,
        default_value_t = 1.0,
        value_name = "FACTOR",
        allow_negative_numbers = true
    )]
    time_scale: f64,
}

#[tokio::main]
async fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        // Colour escapes only for a terminal: `kerfd 2>kerfd.log` is text.
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let args = Args::parse();
    match run(args).await {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("kerfd: {e}");
            ExitCode::from(2)
        }
    }
}

async fn run(args: Args) -> Result<(), Box<dyn std::error::Error>> {
    let mut config = match &args.config {
        Some(path) => {
            let text =
                std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
            kerf_config::Config::parse(&text).map_err(|e| format!("{}: {e}", path.display()))?
        }
        None => kerf_config::Config::builtin(),
    };
    if let Some(listen) = args.listen {
        config.daemon.listen = listen;
    }
    let listener = server::bind(&config.daemon).await?;
    let options = Options {
        time_scale: args.time_scale,
        config_path: args.config.clone(),
        ..Options::new(config)
    };
    server::run(listener, options, shutdown_signal()).await?;
    Ok(())
}

/// SIGINT or SIGTERM.
async fn shutdown_signal() {
    use tokio::signal::unix::{SignalKind, signal};
    let term = signal(SignalKind::terminate());
    match term {
        Ok(mut term) => {
            tokio::select! {
                _ = tokio::signal::ctrl_c() => {}
                _ = term.recv() => {}
            }
        }
        Err(_) => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
}
