//! Driving a grbl board over a byte stream: the grbl backend's and `kerf
//! send`'s shared sender.
//!
//! [`Link`] wraps anything that reads and writes (a serial port opened by
//! [`open_serial`], a pseudo-terminal, a TCP socket) and runs grbl's
//! character-counting protocol with [`Streamer`]: it waits for the banner,
//! checks the board is idle, streams the lines with never more unanswered
//! bytes than the board's receive buffer, polls status at 5 Hz and relays it,
//! passes the operator's realtime commands through at once, stops at the
//! first `error:N` (feed hold, then a soft reset to flush what the board
//! still buffers) or `ALARM:N`, and waits for Idle at the end. The port's
//! read timeout should be short (a few milliseconds): the loop polls.
//!
//! A soft reset asked for while streaming, and an interrupt (Ctrl-C), never
//! reach the board bare: a reset in motion is grbl's ALARM:3 (position
//! lost), so the board is held first and reset once at rest ([`Link::stop`]),
//! and what happened (at rest or not, the alarm) is in the error.

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::sync::mpsc::Receiver;
use std::time::{Duration, Instant};

use crate::board::{self, BoardInfo, BoardSettings};
use crate::client::{BoardMessage, LineReader, Streamer};
use crate::error::{Error, Result};
use crate::number::MM_PER_INCH;
use crate::realtime::Realtime;
use crate::status::{MachineState, StatusReport};

/// What the operator asks for while a job streams.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// A realtime command: hold, resume, overrides go out at once; a soft
    /// reset goes out as a feed hold, then the reset once the board is at
    /// rest (the job then ends with [`Error::ResetByOperator`]).
    Realtime(Realtime),
    /// Ctrl-C or SIGTERM: the same stop, and the job ends with
    /// [`Error::Interrupted`]. A second one while the board is still braking
    /// resets it at once.
    Interrupt,
}

/// How [`Link::stop`] left the board.
#[derive(Debug, Clone, PartialEq)]
pub struct Stopped {
    /// The board came to rest in the hold before the reset, so it kept its
    /// position and raised no alarm.
    pub at_rest: bool,
    /// The `ALARM:N` the reset raised (3: reset in motion).
    pub alarm: Option<u8>,
    /// The last machine position the board reported, mm.
    pub position_mm: Option<[f64; 3]>,
}

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let at = match self.position_mm {
            Some(p) => format!(" at X{:.3} Y{:.3} Z{:.3}", p[0], p[1], p[2]),
            None => String::new(),
        };
        match (self.at_rest, self.alarm) {
            (true, None) => write!(
                f,
                "feed hold, the board came to rest{at}, then a soft reset: it is idle and nothing more of the program runs"
            ),
            (_, Some(n)) => write!(
                f,
                "feed hold, then a soft reset{}: the board is in ALARM:{n} (the position may be lost: home it with $H, or unlock it with $X), stopped{at}",
                if self.at_rest {
                    ""
                } else {
                    " before the board came to rest"
                }
            ),
            (false, None) => write!(
                f,
                "feed hold, then a soft reset before the board reported rest{at}: it is idle; check its position"
            ),
        }
    }
}

/// One line to stream, with the program line it came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ProgramLine {
    pub text: String,
    pub source_line: u32,
}

/// How [`Link`] streams.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkOptions {
    /// The board's receive buffer (grbl: 128).
    pub rx_buffer_bytes: usize,
    /// Time between `?` polls (grbl recommends at most 5 Hz).
    pub status_interval: Duration,
    /// How long to wait for the banner before (and after) a soft reset.
    pub banner_timeout: Duration,
    /// No byte from the board for this long (while polling) is an error.
    pub silence_timeout: Duration,
    /// Send lines longer than the receive buffer alone (kerfd takes them;
    /// a real grbl would refuse them anyway).
    pub allow_oversize_lines: bool,
    /// Longest wait for a held board to come to rest before it is reset
    /// anyway ([`Link::stop`]).
    pub stop_timeout: Duration,
    /// Append `G4 P0.01` so the last answer comes only when the motion is
    /// done (grbl's synchronisation idiom), then wait for Idle.
    pub sync_at_end: bool,
}

impl Default for LinkOptions {
    fn default() -> Self {
        Self {
            rx_buffer_bytes: 128,
            status_interval: Duration::from_millis(200),
            banner_timeout: Duration::from_millis(2500),
            silence_timeout: Duration::from_secs(10),
            allow_oversize_lines: false,
            stop_timeout: Duration::from_secs(20),
            sync_at_end: true,
        }
    }
}

/// What happened while streaming, for progress bars and logs.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// Line `index` (0-based into the program lines) was written.
    Sent {
        index: usize,
    },
    /// Line `index` was answered `ok`.
    Acknowledged {
        index: usize,
        source_line: u32,
    },
    Status(StatusReport),
    /// `[MSG:...]` and other lines the board pushed.
    Message(String),
    /// An operator's realtime command went out.
    Realtime(Realtime),
}

/// What a finished job reports.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    pub lines: usize,
    /// Most unanswered bytes at any time (never above the receive buffer).
    pub peak_in_flight_bytes: usize,
    /// The board's last status (Idle at the end of a job).
    pub final_status: Option<StatusReport>,
    pub elapsed: Duration,
}

/// A link over a serial port ([`open_serial`]).
pub type SerialLink = Link<Box<dyn serialport::SerialPort>>;

/// Opens a serial port for a grbl board (8N1, no flow control), with a
/// short read timeout for polling.
pub fn open_serial(path: &str, baud: u32) -> Result<Box<dyn serialport::SerialPort>> {
    serialport::new(path, baud)
        .timeout(Duration::from_millis(2))
        .open()
        .map_err(|source| Error::Port {
            port: path.to_string(),
            source,
        })
}

/// A grbl board on a byte stream. See the module documentation.
pub struct Link<P> {
    port: P,
    options: LinkOptions,
    reader: LineReader,
    /// Board lines read but not yet handled.
    inbox: VecDeque<String>,
    last_wco: [f64; 3],
    last_status: Option<StatusReport>,
    last_byte_at: Instant,
    /// The board reports in inches (`$13=1`, read by [`Link::board_info`]).
    inches: bool,
}

/// The tag of a streamed line: its index, or None for kerf's own sync line.
type Tag = Option<usize>;

impl<P: Read + Write> Link<P> {
    pub fn new(port: P, options: LinkOptions) -> Self {
        Self {
            port,
            options,
            reader: LineReader::default(),
            inbox: VecDeque::new(),
            last_wco: [0.0; 3],
            last_status: None,
            last_byte_at: Instant::now(),
            inches: false,
        }
    }

    /// The last machine position the board reported, mm.
    pub fn last_position(&self) -> Option<[f64; 3]> {
        self.last_status
            .as_ref()
            .map(|r| board::machine_position(r, self.last_wco, self.inches))
    }

    /// Asks the board what kerf needs before streaming to it: `$$`, `$I`,
    /// `$G`, `$#` and a status report. A board in alarm answers these too;
    /// one that is running does not (`$$` and `$#` are refused then).
    pub fn board_info(&mut self) -> Result<BoardInfo> {
        let t = Duration::from_secs(5);
        let (lines, _) = self.command("$$", t)?;
        let settings = BoardSettings::from_lines(lines.iter().map(String::as_str));
        self.inches = settings.report_inches();
        let (lines, _) = self.command("$I", t)?;
        let (version, planner_blocks, rx_buffer_bytes) = board::build_info(&lines);
        let (mut lines, _) = self.command("$G", t)?;
        let (params, _) = self.command("$#", t)?;
        lines.extend(params);
        let status = self.status(Duration::from_secs(2))?;
        let wco = board::work_offset(&lines, self.inches)
            .or(status
                .wco_mm
                .map(|w| w.map(|v| if self.inches { v * MM_PER_INCH } else { v })))
            .unwrap_or([0.0; 3]);
        self.last_wco = wco;
        Ok(BoardInfo {
            settings,
            version,
            planner_blocks,
            rx_buffer_bytes,
            state: status.state,
            mpos_mm: board::machine_position(&status, wco, self.inches),
            wco_mm: wco,
        })
    }

    /// Stops the board safely: feed hold, wait (at most
    /// `options.stop_timeout`, or until another [`Command::Interrupt`] or
    /// reset arrives on `controls`) for it to be at rest, then a soft reset
    /// (so that the lines it still buffers never run) and its banner. A reset
    /// at rest in a hold raises no alarm in grbl; one in motion is ALARM:3.
    pub fn stop(&mut self, controls: Option<&Receiver<Command>>) -> Result<Stopped> {
        self.realtime(Realtime::FeedHold)?;
        let deadline = Instant::now() + self.options.stop_timeout;
        let mut at_rest = false;
        let mut alarm = None;
        let mut next_poll = Instant::now();
        'wait: while Instant::now() < deadline {
            if let Some(c) = controls {
                while let Ok(cmd) = c.try_recv() {
                    if matches!(
                        cmd,
                        Command::Interrupt | Command::Realtime(Realtime::SoftReset)
                    ) {
                        break 'wait;
                    }
                }
            }
            if Instant::now() >= next_poll {
                self.write(b"?")?;
                next_poll = Instant::now() + Duration::from_millis(50);
            }
            self.pump()?;
            while let Some(msg) = self.next_message() {
                match msg {
                    BoardMessage::Status(r)
                        if matches!(
                            r.state,
                            MachineState::Hold { complete: true }
                                | MachineState::Idle
                                | MachineState::Check
                                | MachineState::Door(0)
                                | MachineState::Alarm
                        ) =>
                    {
                        at_rest = true;
                        break 'wait;
                    }
                    BoardMessage::Alarm(n) => alarm = Some(n),
                    _ => {}
                }
            }
        }
        self.realtime(Realtime::SoftReset)?;
        let deadline = Instant::now() + self.options.banner_timeout;
        'banner: while Instant::now() < deadline {
            self.pump()?;
            while let Some(msg) = self.next_message() {
                match msg {
                    BoardMessage::Alarm(n) => alarm = Some(n),
                    BoardMessage::Welcome { .. } => break 'banner,
                    _ => {}
                }
            }
        }
        Ok(Stopped {
            at_rest,
            alarm,
            position_mm: self.last_position(),
        })
    }

    /// The same link (connected, what it read kept) with other options.
    pub fn with_options(mut self, options: LinkOptions) -> Self {
        self.options = options;
        self
    }

    pub fn into_inner(self) -> P {
        self.port
    }

    /// The last `WCO:` the board reported (grbl sends it now and then), or
    /// the offset [`Link::board_info`] read.
    pub fn last_wco(&self) -> [f64; 3] {
        self.last_wco
    }

    /// The last status report the board sent.
    pub fn last_status(&self) -> Option<&StatusReport> {
        self.last_status.as_ref()
    }

    /// The board reports in inches (`$13=1`, read by [`Link::board_info`]).
    pub fn reports_inches(&self) -> bool {
        self.inches
    }

    /// Writes bytes (a line with its end, or realtime bytes) as they are.
    pub fn write_bytes(&mut self, bytes: &[u8]) -> Result<()> {
        self.write(bytes)
    }

    /// The next line from the board: one already read, else whatever one
    /// read (waiting at most the port's timeout) brings. Status reports
    /// update [`Link::last_status`] and [`Link::last_wco`] on the way.
    pub fn next_message_or_read(&mut self) -> Result<Option<BoardMessage>> {
        if self.inbox.is_empty() {
            self.pump()?;
        }
        Ok(self.next_message())
    }

    /// How long the board has said nothing.
    pub fn silent_for(&self) -> Duration {
        self.last_byte_at.elapsed()
    }

    fn write(&mut self, bytes: &[u8]) -> Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush().or_else(|e| {
            if e.kind() == ErrorKind::Other {
                Ok(())
            } else {
                Err(e)
            }
        })?;
        Ok(())
    }

    /// Reads what is there (waiting at most the port's timeout) into the
    /// inbox.
    fn pump(&mut self) -> Result<()> {
        let mut buf = [0u8; 1024];
        match self.port.read(&mut buf) {
            Ok(0) => Ok(()),
            Ok(n) => {
                self.last_byte_at = Instant::now();
                let mut lines = Vec::new();
                self.reader.feed(&buf[..n], &mut lines);
                self.inbox.extend(lines);
                Ok(())
            }
            Err(e)
                if matches!(
                    e.kind(),
                    ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
                ) =>
            {
                Ok(())
            }
            Err(e) => Err(e.into()),
        }
    }

    fn next_message(&mut self) -> Option<BoardMessage> {
        let line = self.inbox.pop_front()?;
        let msg = BoardMessage::parse(&line);
        if let BoardMessage::Status(r) = &msg {
            if let Some(w) = r.wco_mm {
                self.last_wco = w;
            }
            self.last_status = Some((**r).clone());
        }
        Some(msg)
    }

    fn wait_banner(&mut self, timeout: Duration) -> Result<bool> {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            self.pump()?;
            while let Some(msg) = self.next_message() {
                if matches!(msg, BoardMessage::Welcome { .. }) {
                    return Ok(true);
                }
            }
        }
        Ok(false)
    }

    /// Waits for the banner (a board that resets when its port opens sends
    /// one); without one in time, sends a soft reset and waits again.
    pub fn connect(&mut self) -> Result<()> {
        if self.wait_banner(self.options.banner_timeout)? {
            return Ok(());
        }
        self.write(&[Realtime::SoftReset.byte()])?;
        if self.wait_banner(self.options.banner_timeout)? {
            return Ok(());
        }
        Err(Error::NoBanner {
            seconds: self.options.banner_timeout.as_secs_f64() * 2.0,
        })
    }

    /// Sends `?` and waits for the report.
    pub fn status(&mut self, timeout: Duration) -> Result<StatusReport> {
        self.write(b"?")?;
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            self.pump()?;
            while let Some(msg) = self.next_message() {
                if let BoardMessage::Status(r) = msg {
                    return Ok(*r);
                }
            }
        }
        Err(Error::Silent {
            seconds: timeout.as_secs_f64(),
        })
    }

    /// Sends one line (a `$` command) and waits for its answer; returns the
    /// lines the board pushed before it and whether it was `ok`.
    pub fn command(
        &mut self,
        line: &str,
        timeout: Duration,
    ) -> Result<(Vec<String>, Result<(), u8>)> {
        self.write(format!("{line}\n").as_bytes())?;
        let deadline = Instant::now() + timeout;
        let mut pushed = Vec::new();
        while Instant::now() < deadline {
            self.pump()?;
            while let Some(raw) = self.inbox.front().cloned() {
                let msg = self.next_message();
                match msg {
                    Some(BoardMessage::Ok) => return Ok((pushed, Ok(()))),
                    Some(BoardMessage::Error(n)) => return Ok((pushed, Err(n))),
                    _ => pushed.push(raw),
                }
            }
        }
        Err(Error::Silent {
            seconds: timeout.as_secs_f64(),
        })
    }

    /// Waits for the banner after a reset (soft reset, `$C` off).
    pub fn wait_for_banner(&mut self) -> Result<()> {
        if self.wait_banner(self.options.banner_timeout)? {
            Ok(())
        } else {
            Err(Error::NoBanner {
                seconds: self.options.banner_timeout.as_secs_f64(),
            })
        }
    }

    /// Sends one realtime command.
    pub fn realtime(&mut self, command: Realtime) -> Result<()> {
        self.write(&[command.byte()])
    }

    /// Streams a program; see the module documentation. `controls` carries
    /// the operator's commands (hold, resume, overrides, reset, interrupt).
    pub fn stream(
        &mut self,
        lines: &[ProgramLine],
        controls: &Receiver<Command>,
        on_event: &mut dyn FnMut(&Event),
    ) -> Result<Summary> {
        let started = Instant::now();
        let status = self.status(Duration::from_secs(2))?;
        if !matches!(status.state, MachineState::Idle | MachineState::Check) {
            return Err(Error::NotIdle {
                state: status.state.name(),
            });
        }
        // In check mode ($C) the board reports Check, not Idle, when done.
        let done_state = status.state;
        let mut streamer: Streamer<Tag> = Streamer::new(self.options.rx_buffer_bytes)
            .allow_oversize_lines(self.options.allow_oversize_lines);
        for (i, l) in lines.iter().enumerate() {
            streamer.push(&l.text, Some(i));
        }
        if self.options.sync_at_end {
            streamer.push("G4P0.01", None);
        }
        let source = |tag: &Tag| tag.and_then(|i| lines.get(i)).map(|l| l.source_line);
        let mut last_answered_line = 0u32;
        let mut next_poll = Instant::now();
        let mut waiting_idle_since: Option<Instant> = None;
        self.last_byte_at = Instant::now();
        loop {
            while let Ok(cmd) = controls.try_recv() {
                match cmd {
                    Command::Realtime(Realtime::SoftReset) => {
                        on_event(&Event::Realtime(Realtime::FeedHold));
                        let stopped = self.stop(Some(controls))?;
                        return Err(Error::ResetByOperator {
                            last_answered_line,
                            stopped,
                        });
                    }
                    Command::Interrupt => {
                        on_event(&Event::Realtime(Realtime::FeedHold));
                        let stopped = self.stop(Some(controls))?;
                        return Err(Error::Interrupted {
                            last_answered_line,
                            stopped,
                        });
                    }
                    Command::Realtime(rt) => {
                        self.realtime(rt)?;
                        on_event(&Event::Realtime(rt));
                    }
                }
            }
            while let Some(bytes) = streamer.next_to_send()? {
                let bytes = bytes.to_vec();
                self.write(&bytes)?;
                if let Some(Some(index)) = streamer.pending_tag() {
                    on_event(&Event::Sent { index: *index });
                }
                streamer.sent();
            }
            let now = Instant::now();
            if now >= next_poll {
                self.write(b"?")?;
                next_poll = now + self.options.status_interval;
            }
            if now.duration_since(self.last_byte_at) > self.options.silence_timeout {
                return Err(Error::Silent {
                    seconds: self.options.silence_timeout.as_secs_f64(),
                });
            }
            self.pump()?;
            while let Some(msg) = self.next_message() {
                match &msg {
                    BoardMessage::Ok | BoardMessage::Error(_) => {
                        let Some(answered) = streamer.on_message(&msg)? else {
                            continue;
                        };
                        let line = source(&answered.tag);
                        match answered.result {
                            Ok(()) => {
                                if let (Some(index), Some(source_line)) = (answered.tag, line) {
                                    last_answered_line = source_line;
                                    on_event(&Event::Acknowledged { index, source_line });
                                }
                            }
                            Err(code) => {
                                let text = answered
                                    .tag
                                    .and_then(|i| lines.get(i))
                                    .map(|l| l.text.clone());
                                self.stop_after_error();
                                return Err(Error::BoardError {
                                    code,
                                    source_line: line.unwrap_or(last_answered_line),
                                    text: text.unwrap_or_else(|| "G4P0.01".into()),
                                });
                            }
                        }
                    }
                    BoardMessage::Alarm(code) => {
                        let near = streamer
                            .in_flight()
                            .next()
                            .and_then(source)
                            .unwrap_or(last_answered_line);
                        return Err(Error::Alarm {
                            code: *code,
                            source_line: near,
                        });
                    }
                    BoardMessage::Welcome { .. } => {
                        return Err(Error::BoardReset { last_answered_line });
                    }
                    BoardMessage::Status(r) => {
                        if streamer.is_done() && r.state == done_state {
                            // Idle twice in a row, a poll apart: the job is over.
                            if waiting_idle_since.is_some() {
                                return Ok(Summary {
                                    lines: lines.len(),
                                    peak_in_flight_bytes: streamer.peak_in_flight_bytes(),
                                    final_status: Some((**r).clone()),
                                    elapsed: started.elapsed(),
                                });
                            }
                            waiting_idle_since = Some(Instant::now());
                        } else {
                            waiting_idle_since = None;
                        }
                        on_event(&Event::Status((**r).clone()));
                    }
                    BoardMessage::Message(m) => on_event(&Event::Message(m.clone())),
                    BoardMessage::Feedback { tag, body } => {
                        on_event(&Event::Message(format!("{tag}:{body}")))
                    }
                    _ => {}
                }
            }
        }
    }

    /// After an `error:N`: hold what is moving, then reset so the lines the
    /// board still buffers never run. Best effort: the error is what counts.
    fn stop_after_error(&mut self) {
        let _ = self.stop(None);
    }
}
