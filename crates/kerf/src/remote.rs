//! `kerf status|hold|resume|reset --to HOST:PORT`: one realtime command to
//! kerfd (or any grbl 1.1 server on TCP), for scripts.
//!
//! Each connects, waits for the banner (a soft reset is never sent to get
//! one), sends its realtime byte, and prints the status report that follows,
//! as grbl writes it (`<Hold:0|MPos:...|...>`), on standard output. `reset`
//! waits for the banner the reset brings first. Exit status: 0 done, 1 the
//! server answered but the machine is in alarm after `reset` or `resume`, 2
//! a connection or protocol error.

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use kerf_grbl::Realtime;
use kerf_grbl::client::{BoardMessage, LineReader};
use kerf_grbl::status::{MachineState, StatusReport};

#[derive(Debug, clap::Args)]
pub struct Args {
    /// kerfd's address (grbl 1.1 over TCP).
    #[arg(long, value_name = "HOST:PORT")]
    pub to: String,
    /// Seconds to wait for each answer.
    #[arg(
        long,
        default_value_t = 3.0,
        value_name = "S",
        allow_negative_numbers = true
    )]
    pub timeout: f64,
}

/// What to send.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Status,
    Hold,
    Resume,
    Reset,
}

pub fn run(args: &Args, action: Action) -> ExitCode {
    match talk(args, action) {
        Ok(report) => {
            let mut out = std::io::stdout().lock();
            if let Err(e) =
                writeln!(out, "{}", report.format(false).trim_end()).and_then(|()| out.flush())
            {
                crate::report!("kerf: writing to standard output: {e}");
                return ExitCode::from(2);
            }
            let alarm = report.state == MachineState::Alarm;
            if alarm && matches!(action, Action::Reset | Action::Resume) {
                ExitCode::from(1)
            } else {
                ExitCode::SUCCESS
            }
        }
        Err(e) => {
            crate::report!("kerf: {}: {e}", args.to);
            ExitCode::from(2)
        }
    }
}

struct Peer {
    stream: TcpStream,
    reader: LineReader,
    lines: Vec<String>,
    timeout: Duration,
}

impl Peer {
    /// The next message from the server, waiting at most the timeout.
    fn next(&mut self) -> Result<BoardMessage, String> {
        let deadline = Instant::now() + self.timeout;
        loop {
            if !self.lines.is_empty() {
                return Ok(BoardMessage::parse(&self.lines.remove(0)));
            }
            if Instant::now() > deadline {
                return Err(format!("no answer in {:.1} s", self.timeout.as_secs_f64()));
            }
            let mut buf = [0u8; 1024];
            match self.stream.read(&mut buf) {
                Ok(0) => return Err("the server closed the connection".into()),
                Ok(n) => self.reader.feed(&buf[..n], &mut self.lines),
                Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
                Err(e) => return Err(e.to_string()),
            }
        }
    }

    fn banner(&mut self) -> Result<(), String> {
        loop {
            match self.next()? {
                BoardMessage::Welcome { .. } => return Ok(()),
                BoardMessage::Message(m) if m.contains("at most") => {
                    return Err(format!("refused: {m}"));
                }
                _ => {}
            }
        }
    }

    fn send(&mut self, command: Realtime) -> Result<(), String> {
        self.stream
            .write_all(&[command.byte()])
            .map_err(|e| e.to_string())
    }

    /// Sends one line and waits for its `ok` or `error:N`.
    fn line(&mut self, line: &str) -> Result<Result<(), u8>, String> {
        self.stream
            .write_all(format!("{line}\n").as_bytes())
            .map_err(|e| e.to_string())?;
        loop {
            match self.next()? {
                BoardMessage::Ok => return Ok(Ok(())),
                BoardMessage::Error(n) => return Ok(Err(n)),
                _ => {}
            }
        }
    }

    fn status(&mut self) -> Result<StatusReport, String> {
        self.send(Realtime::StatusReport)?;
        loop {
            if let BoardMessage::Status(r) = self.next()? {
                return Ok(*r);
            }
        }
    }
}

fn connect(to: &str, timeout_s: f64) -> Result<Peer, String> {
    if !(timeout_s.is_finite() && timeout_s > 0.0) {
        return Err(format!("--timeout {timeout_s} must be a positive number"));
    }
    let stream = TcpStream::connect(to).map_err(|e| e.to_string())?;
    stream
        .set_read_timeout(Some(Duration::from_millis(20)))
        .map_err(|e| e.to_string())?;
    let _ = stream.set_nodelay(true);
    let mut peer = Peer {
        stream,
        reader: LineReader::default(),
        lines: Vec::new(),
        timeout: Duration::from_secs_f64(timeout_s),
    };
    peer.banner()?;
    Ok(peer)
}

/// `$X` to kerfd, then its status report; `Err(n)`: kerfd answered error:N.
pub fn unlock(to: &str, timeout_s: f64) -> Result<(Result<(), u8>, StatusReport), String> {
    let mut peer = connect(to, timeout_s)?;
    let answer = peer.line("$X")?;
    Ok((answer, peer.status()?))
}

fn talk(args: &Args, action: Action) -> Result<StatusReport, String> {
    let mut peer = connect(&args.to, args.timeout)?;
    match action {
        Action::Status => {}
        Action::Hold => peer.send(Realtime::FeedHold)?,
        Action::Resume => peer.send(Realtime::CycleStart)?,
        Action::Reset => {
            peer.send(Realtime::SoftReset)?;
            peer.banner()?;
        }
    }
    peer.status()
}
