//! kerfd under a crowd (issue 11, item 13), a benchmark, not a test: how
//! long `kerf hold` takes (connect, banner, `!`, `?`, the report) while 200
//! clients poll `?` at 5 Hz, 32 slowloris clients hold connections with a
//! line they never finish, and a storm of 1 000 connections opens and
//! closes as fast as it can. Peer in the same run: the same `kerf hold` on
//! the quiet daemon first. Everything on 127.0.0.1; every loop is bounded.
//!
//! cargo run --release -p kerfd --example crowd_bench -- [POLLERS] [SLOWLORIS] [STORM] [HOLDS]

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use kerfd::server::Background;

/// `kerf hold`: connect, wait for the banner, `!`, `?`, the status report.
fn hold(addr: SocketAddr) -> Result<Duration, String> {
    let t = Instant::now();
    let mut s = TcpStream::connect(addr).map_err(|e| e.to_string())?;
    s.set_nodelay(true).map_err(|e| e.to_string())?;
    s.set_read_timeout(Some(Duration::from_millis(50)))
        .map_err(|e| e.to_string())?;
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let mut sent = false;
    let deadline = t + Duration::from_secs(5);
    while Instant::now() < deadline {
        match s.read(&mut buf) {
            Ok(0) => return Err("closed".into()),
            Ok(n) => got.extend_from_slice(&buf[..n]),
            Err(_) => {}
        }
        let text = String::from_utf8_lossy(&got);
        if !sent && text.contains("Grbl 1.1h") {
            s.write_all(b"!?").map_err(|e| e.to_string())?;
            sent = true;
        }
        if sent && text.contains('<') && text[text.find('<').unwrap_or(0)..].contains('>') {
            return Ok(t.elapsed());
        }
    }
    Err("no report in 5 s".into())
}

fn quantiles(mut d: Vec<Duration>) -> String {
    if d.is_empty() {
        return "none".into();
    }
    d.sort();
    let q = |p: f64| d[((d.len() - 1) as f64 * p).round() as usize].as_secs_f64() * 1e3;
    format!(
        "median {:.2} ms, p90 {:.2} ms, worst {:.2} ms ({} holds)",
        q(0.5),
        q(0.9),
        q(1.0),
        d.len()
    )
}

fn arg(n: usize, default: usize) -> usize {
    std::env::args()
        .nth(n)
        .and_then(|a| a.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let pollers = arg(1, 200);
    let slowloris = arg(2, 32);
    let storm = arg(3, 1000);
    let holds = arg(4, 50);
    let mut config = kerf_config::Config::builtin();
    config.daemon.max_connections = 256;
    config.realtime.fifo_priority = 0;
    config.realtime.lock_memory = false;
    let d = Background::start(kerfd::Options::new(config)).expect("kerfd starts");
    let addr = d.addr;

    let quiet: Vec<Duration> = (0..holds).filter_map(|_| hold(addr).ok()).collect();
    println!("quiet daemon: kerf hold {}", quantiles(quiet.clone()));
    // Resume after each hold series so the machine stays the same.
    let _ = TcpStream::connect(addr).and_then(|mut s| s.write_all(b"~"));

    let stop = Arc::new(AtomicBool::new(false));
    let reports = Arc::new(AtomicU64::new(0));
    let mut threads = Vec::new();
    for _ in 0..pollers {
        let stop = stop.clone();
        let reports = reports.clone();
        threads.push(std::thread::spawn(move || {
            let Ok(mut s) = TcpStream::connect(addr) else {
                return;
            };
            let _ = s.set_read_timeout(Some(Duration::from_millis(200)));
            let mut buf = [0u8; 4096];
            let end = Instant::now() + Duration::from_secs(120);
            while !stop.load(Ordering::Relaxed) && Instant::now() < end {
                if s.write_all(b"?").is_err() {
                    return;
                }
                if let Ok(n) = s.read(&mut buf)
                    && n > 0
                {
                    reports.fetch_add(1, Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(200));
            }
        }));
    }
    let mut loris = Vec::new();
    for _ in 0..slowloris {
        if let Ok(mut s) = TcpStream::connect(addr) {
            let _ = s.write_all(b"G1 X");
            loris.push(s);
        }
    }
    std::thread::sleep(Duration::from_millis(500));
    let storm_done = Arc::new(AtomicU64::new(0));
    let storm_full = Arc::new(AtomicU64::new(0));
    for t in 0..4 {
        let done = storm_done.clone();
        let full = storm_full.clone();
        threads.push(std::thread::spawn(move || {
            for _ in 0..storm / 4 + usize::from(t < storm % 4) {
                if let Ok(mut s) = TcpStream::connect(addr) {
                    let _ = s.set_read_timeout(Some(Duration::from_millis(200)));
                    let mut buf = [0u8; 512];
                    if let Ok(n) = s.read(&mut buf)
                        && !String::from_utf8_lossy(&buf[..n]).contains("at most")
                    {
                        full.fetch_add(1, Ordering::Relaxed);
                    }
                }
                done.fetch_add(1, Ordering::Relaxed);
            }
        }));
    }
    let mut loaded = Vec::new();
    let mut failed = 0;
    let t0 = Instant::now();
    for _ in 0..holds {
        match hold(addr) {
            Ok(d) => loaded.push(d),
            Err(_) => failed += 1,
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let during = t0.elapsed();
    stop.store(true, Ordering::Relaxed);
    for t in threads {
        let _ = t.join();
    }
    println!(
        "under {pollers} pollers, {} slowloris, a storm of {storm} connections: kerf hold {}, {failed} failed",
        loris.len(),
        quantiles(loaded.clone())
    );
    println!(
        "  storm: {} of {} connections got a full slot (the others realtime-only service); {} status reports to the pollers in {:.1} s",
        storm_full.load(Ordering::Relaxed),
        storm_done.load(Ordering::Relaxed),
        reports.load(Ordering::Relaxed),
        during.as_secs_f64()
    );
    let median = |v: &[Duration]| {
        let mut v = v.to_vec();
        v.sort();
        v.get(v.len() / 2).copied().unwrap_or_default()
    };
    if !quiet.is_empty() && !loaded.is_empty() {
        println!(
            "  ratio of medians loaded / quiet: {:.1}",
            median(&loaded).as_secs_f64() / median(&quiet).as_secs_f64().max(1e-9)
        );
    }
    drop(loris);
}
