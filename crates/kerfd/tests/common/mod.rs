//! A kerfd on 127.0.0.1:0 and a raw-bytes grbl client for the tests.
#![allow(dead_code)]

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::{Duration, Instant};

use kerf_grbl::status::{MachineState, Position, StatusReport};
use kerfd::Options;
use kerfd::server::Background;

/// The simulated machine, five times faster than real time, without the
/// realtime scheduler (tests share the machine), `timeout_s` of silence
/// before a streaming client counts as vanished.
pub fn options(timeout_s: f64, edit: impl FnOnce(&mut kerf_config::Config)) -> Options {
    let mut config = kerf_config::Config::builtin();
    config.realtime.fifo_priority = 0;
    config.realtime.lock_memory = false;
    config.daemon.client_timeout_s = timeout_s;
    edit(&mut config);
    Options {
        time_scale: 5.0,
        ..Options::new(config)
    }
}

pub fn start() -> Background {
    Background::start(options(30.0, |_| {})).expect("kerfd starts")
}

pub const BANNER: &str = "Grbl 1.1h ['$' for help]";

/// A grbl client speaking raw bytes.
pub struct Client {
    stream: TcpStream,
    partial: Vec<u8>,
    /// Lines received and not yet taken (status reports are taken apart).
    lines: VecDeque<String>,
    reports: VecDeque<String>,
    /// Every line ever received, in order.
    pub log: Vec<String>,
}

impl Client {
    /// Connects and reads the banner.
    pub fn connect(addr: SocketAddr) -> Self {
        let stream = TcpStream::connect(addr).expect("connect");
        stream.set_nodelay(true).unwrap();
        stream
            .set_read_timeout(Some(Duration::from_millis(5)))
            .unwrap();
        let mut c = Self {
            stream,
            partial: Vec::new(),
            lines: VecDeque::new(),
            reports: VecDeque::new(),
            log: Vec::new(),
        };
        assert_eq!(c.line(), "");
        assert_eq!(c.line(), BANNER);
        c
    }

    pub fn send(&mut self, bytes: &[u8]) {
        self.stream.write_all(bytes).expect("write");
    }

    fn pump(&mut self) -> bool {
        let mut buf = [0u8; 8192];
        match self.stream.read(&mut buf) {
            Ok(0) => false,
            Ok(n) => {
                for &b in &buf[..n] {
                    if b == b'\n' {
                        let mut l = std::mem::take(&mut self.partial);
                        if l.last() == Some(&b'\r') {
                            l.pop();
                        }
                        let l = String::from_utf8_lossy(&l).into_owned();
                        self.log.push(l.clone());
                        if l.starts_with('<') {
                            self.reports.push_back(l);
                        } else {
                            self.lines.push_back(l);
                        }
                    } else {
                        self.partial.push(b);
                    }
                }
                true
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => true,
            Err(_) => false,
        }
    }

    /// The next line that is not a status report (5 s at most).
    pub fn line(&mut self) -> String {
        self.try_line(Duration::from_secs(5))
            .unwrap_or_else(|| panic!("no line in 5 s; received {:?}", self.log))
    }

    pub fn try_line(&mut self, timeout: Duration) -> Option<String> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(l) = self.lines.pop_front() {
                return Some(l);
            }
            if Instant::now() > deadline || !self.pump() {
                return self.lines.pop_front();
            }
        }
    }

    /// True when the server closed the connection (within `timeout`).
    pub fn closed(&mut self, timeout: Duration) -> bool {
        let deadline = Instant::now() + timeout;
        while Instant::now() < deadline {
            if !self.pump() {
                return true;
            }
        }
        false
    }

    /// Sends a line and returns the lines up to its answer, and the answer.
    pub fn command(&mut self, line: &str) -> (Vec<String>, String) {
        self.send(format!("{line}\n").as_bytes());
        let mut before = Vec::new();
        loop {
            let l = self.line();
            if l == "ok" || l.starts_with("error:") {
                return (before, l);
            }
            before.push(l);
        }
    }

    /// `?` and the report.
    pub fn status(&mut self) -> StatusReport {
        let text = self.status_text();
        StatusReport::parse(&text).unwrap_or_else(|e| panic!("{text}: {e}"))
    }

    pub fn status_text(&mut self) -> String {
        self.send(b"?");
        let deadline = Instant::now() + Duration::from_secs(5);
        loop {
            if let Some(r) = self.reports.pop_front() {
                return r;
            }
            assert!(Instant::now() < deadline, "no status report in 5 s");
            assert!(self.pump(), "connection closed");
        }
    }

    /// Polls at 50 Hz until the state is `want` (10 s at most); the report.
    pub fn wait_state(&mut self, want: MachineState) -> StatusReport {
        let deadline = Instant::now() + Duration::from_secs(10);
        loop {
            let r = self.status();
            if r.state == want {
                return r;
            }
            assert!(
                Instant::now() < deadline,
                "state {:?}, waited for {want:?}; received {:?}",
                r.state,
                self.log
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// Polls until X has passed `x_mm` (the machine is really moving).
pub fn wait_past_x(c: &mut Client, x_mm: f64) -> StatusReport {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        let r = c.status();
        if mpos(&r)[0] > x_mm {
            return r;
        }
        assert!(Instant::now() < deadline, "X never passed {x_mm}: {r:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

pub fn mpos(r: &StatusReport) -> [f64; 3] {
    match r.position {
        Position::Machine(p) => p,
        Position::Work(p) => p,
    }
}

pub fn near(a: [f64; 3], b: [f64; 3]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1.5e-3)
}

/// Streams `lines` with grbl's character counting (`rx` bytes in flight at
/// most); returns every answer in order and the most bytes ever in flight.
pub fn stream(c: &mut Client, lines: &[String], rx: usize) -> (Vec<String>, usize) {
    let mut in_flight: VecDeque<usize> = VecDeque::new();
    let mut answers = Vec::new();
    let mut next = 0;
    let mut peak = 0;
    let deadline = Instant::now() + Duration::from_secs(30);
    while answers.len() < lines.len() {
        while next < lines.len() {
            let len = lines[next].len() + 1;
            let used: usize = in_flight.iter().sum();
            if used + len > rx && !in_flight.is_empty() {
                break;
            }
            c.send(format!("{}\n", lines[next]).as_bytes());
            in_flight.push_back(len);
            peak = peak.max(used + len);
            next += 1;
        }
        if let Some(l) = c.try_line(Duration::from_millis(50))
            && (l == "ok" || l.starts_with("error:"))
        {
            in_flight.pop_front();
            answers.push(l);
        }
        assert!(
            Instant::now() < deadline,
            "streaming took over 30 s: {answers:?}"
        );
    }
    (answers, peak)
}

pub fn program(text: &str) -> Vec<String> {
    text.lines().map(str::to_string).collect()
}
