//! Streaming benchmark (not a test): a CAM program of short G1 segments
//! streamed through kerfd on loopback with grbl's character counting, while
//! other connections poll the status at 5 Hz. Prints lines per second, the
//! time to first motion and the realtime loop's counters.
//!
//! `cargo run --release -p kerfd --example stream_bench -- [LINES] [POLLERS]
//! [TIME_SCALE] [SEGMENT_MM] [RX_BYTES] [check]` (defaults 100000 20 1 0.05
//! 128). With `check` the program goes through check mode (`$C`): parser,
//! interpreter and protocol only, kerfd's own ceiling without the machine.
//! The machine is the built-in simulated one with its realtime settings
//! (SCHED_FIFO and mlockall when allowed).

use std::collections::VecDeque;
use std::io::{ErrorKind, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use kerf_grbl::status::{MachineState, Position, StatusReport};
use kerfd::Options;
use kerfd::server::Background;

fn arg<T: std::str::FromStr>(i: usize, default: T) -> T {
    std::env::args()
        .nth(i)
        .and_then(|a| a.parse().ok())
        .unwrap_or(default)
}

/// A spiral of `n` segments of about `seg_mm` each, inside the travel, as a
/// CAM post writes it (G1 with 4 decimals).
fn program(n: usize, seg_mm: f64) -> Vec<String> {
    let mut lines = vec!["G90 G21 G17 G94".to_string(), "G1 F6000 X0 Y0".to_string()];
    let (mut r, mut theta) = (50.0f64, 0.0f64);
    while lines.len() < n {
        theta += seg_mm / r;
        r += 0.002 * seg_mm;
        if r > 150.0 {
            r = 50.0;
        }
        lines.push(format!(
            "G1 X{:.4} Y{:.4}",
            r * theta.cos() - 50.0,
            r * theta.sin()
        ));
    }
    lines
}

struct Conn {
    s: TcpStream,
    partial: Vec<u8>,
}

impl Conn {
    fn open(addr: SocketAddr) -> Self {
        let s = TcpStream::connect(addr).expect("connect");
        s.set_nodelay(true).unwrap();
        s.set_read_timeout(Some(Duration::from_millis(1))).unwrap();
        Self {
            s,
            partial: Vec::new(),
        }
    }

    fn lines(&mut self, out: &mut Vec<String>) {
        let mut buf = [0u8; 65536];
        match self.s.read(&mut buf) {
            Ok(0) => panic!("kerfd closed the connection"),
            Ok(n) => {
                for &b in &buf[..n] {
                    if b == b'\n' {
                        let l = String::from_utf8_lossy(&self.partial)
                            .trim_end()
                            .to_string();
                        self.partial.clear();
                        out.push(l);
                    } else {
                        self.partial.push(b);
                    }
                }
            }
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
            Err(e) => panic!("{e}"),
        }
    }
}

fn x_of(r: &StatusReport) -> [f64; 3] {
    match r.position {
        Position::Machine(p) | Position::Work(p) => p,
    }
}

fn main() {
    let n: usize = arg(1, 100_000);
    let pollers: usize = arg(2, 20);
    let time_scale: f64 = arg(3, 1.0);
    let seg_mm: f64 = arg(4, 0.05);
    let rx: usize = arg(5, 128);
    let check = std::env::args().nth(6).as_deref() == Some("check");
    let lines = program(n, seg_mm);
    let mut options = Options::new(kerf_config::Config::builtin());
    options.time_scale = time_scale;
    options.config.daemon.max_connections = pollers + 4;
    let d = Background::start(options).expect("kerfd starts");
    let addr = d.addr;

    let stop = Arc::new(AtomicBool::new(false));
    let reports = Arc::new(AtomicU64::new(0));
    let mut threads = Vec::new();
    for _ in 0..pollers {
        let (stop, reports) = (stop.clone(), reports.clone());
        threads.push(std::thread::spawn(move || {
            let mut c = Conn::open(addr);
            let mut got = Vec::new();
            let mut next = Instant::now();
            while !stop.load(Ordering::Relaxed) {
                if Instant::now() >= next {
                    c.s.write_all(b"?").unwrap();
                    next += Duration::from_millis(200);
                }
                got.clear();
                c.lines(&mut got);
                let k = got.iter().filter(|l| l.starts_with('<')).count();
                reports.fetch_add(k as u64, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(5));
            }
        }));
    }
    std::thread::sleep(Duration::from_millis(300));

    let mut c = Conn::open(addr);
    let mut got = Vec::new();
    while !got.iter().any(|l: &String| l.starts_with("Grbl")) {
        c.lines(&mut got);
    }
    got.clear();
    if check {
        c.s.write_all(b"$C\n").unwrap();
        while !got.iter().any(|l: &String| l == "ok") {
            c.lines(&mut got);
        }
        got.clear();
    }
    let mut in_flight: VecDeque<usize> = VecDeque::new();
    let mut used = 0usize;
    let (mut next, mut answered) = (0usize, 0usize);
    let start = Instant::now();
    let mut first_motion: Option<Duration> = None;
    let mut next_poll = start;
    let mut out = Vec::with_capacity(4096);
    let mut last_ok = start;
    let mut idle = None;
    while idle.is_none() {
        out.clear();
        while next < lines.len() {
            let len = lines[next].len() + 1;
            if used + len > rx && !in_flight.is_empty() {
                break;
            }
            out.extend_from_slice(lines[next].as_bytes());
            out.push(b'\n');
            in_flight.push_back(len);
            used += len;
            next += 1;
        }
        let now = Instant::now();
        if now >= next_poll {
            out.push(b'?');
            // Fast polls until the machine moves (time to first motion), then 5 Hz.
            next_poll = now
                + if first_motion.is_some() {
                    Duration::from_millis(200)
                } else {
                    Duration::from_millis(1)
                };
        }
        if !out.is_empty() {
            c.s.write_all(&out).unwrap();
        }
        got.clear();
        c.lines(&mut got);
        for l in &got {
            if l == "ok" || l.starts_with("error:") {
                assert_eq!(l, "ok", "line {answered}: {l}");
                used -= in_flight.pop_front().unwrap_or(0);
                answered += 1;
                last_ok = Instant::now();
            } else if l.starts_with('<') {
                let Ok(r) = StatusReport::parse(l) else {
                    continue;
                };
                if check && answered == lines.len() {
                    idle = Some(start.elapsed());
                }
                if first_motion.is_none() && x_of(&r) != [0.0; 3] {
                    first_motion = Some(start.elapsed());
                }
                if answered == lines.len() && r.state == MachineState::Idle {
                    idle = Some(start.elapsed());
                }
            }
        }
    }
    stop.store(true, Ordering::Relaxed);
    for t in threads {
        let _ = t.join();
    }
    let counters = d.machine.control().counters();
    let stream_s = (last_ok - start).as_secs_f64();
    println!(
        "kerfd stream_bench: {n} lines ({seg_mm} mm G1 segments, F6000){}, rx window {rx} bytes, time scale {time_scale}, {pollers} pollers at 5 Hz",
        if check { " in check mode" } else { "" }
    );
    println!(
        "  streamed (last ok) in {stream_s:.2} s: {:.0} lines/s",
        n as f64 / stream_s
    );
    println!(
        "  time to first motion {:.1} ms; Idle at the end after {:.2} s",
        first_motion.map_or(f64::NAN, |d| d.as_secs_f64() * 1e3),
        idle.map_or(f64::NAN, |d| d.as_secs_f64())
    );
    println!(
        "  realtime loop: {} samples, {} deadline misses, {} underruns, worst lateness {:.0} us; {} status reports to the pollers",
        counters.samples,
        counters.deadline_misses,
        counters.underruns,
        counters.worst_lateness_s * 1e6,
        reports.load(Ordering::Relaxed)
    );
    let machine_lines_s = 100.0 * time_scale / seg_mm;
    println!("  (the machine at full feed takes {machine_lines_s:.0} lines/s of this program)");
}
