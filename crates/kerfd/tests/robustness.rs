//! kerfd against clients that vanish, flood it or dawdle, and against its
//! own shutdown (issue 11, items 10 to 13): raw bytes on 127.0.0.1.

mod common;

use std::io::{Read, Write};
use std::net::TcpStream;
use std::os::fd::AsRawFd;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{BANNER, Client, mpos, near, options};
use kerf_grbl::status::{MachineState, StatusReport};
use kerfd::server::Background;

/// Closes `s` with a TCP reset (SO_LINGER 0), as a crashed peer's kernel does.
fn reset(s: TcpStream) {
    let linger = libc::linger {
        l_onoff: 1,
        l_linger: 0,
    };
    // SAFETY: setsockopt on a valid socket with a linger value.
    unsafe {
        libc::setsockopt(
            s.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_LINGER,
            (&linger as *const libc::linger).cast(),
            std::mem::size_of::<libc::linger>() as libc::socklen_t,
        );
    }
    drop(s);
}

/// Reads what arrives within `for_`, as text.
fn read_for(s: &mut TcpStream, for_: Duration) -> String {
    read_until(s, for_, |_| false)
}

/// What arrives on `s` until `done` holds for it or `limit` passes.
fn read_until(s: &mut TcpStream, limit: Duration, done: impl Fn(&str) -> bool) -> String {
    s.set_read_timeout(Some(Duration::from_millis(20))).unwrap();
    let end = Instant::now() + limit;
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    while Instant::now() < end && !done(&String::from_utf8_lossy(&out)) {
        match s.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            Err(_) => {}
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Item 11: a streamer reset mid-program while a line waited for queue
/// room; the next client's G-code continues from where the queue ends (no
/// "does not start where the previous one ended" alarm).
#[test]
fn a_line_dropped_with_a_reset_connection_leaves_nothing_half_done() {
    let d = Background::start(options(30.0, |c| c.lookahead_moves = 4)).unwrap();
    let mut a = TcpStream::connect(d.addr).unwrap();
    let mut text = String::new();
    for i in 1..=30 {
        text.push_str(&format!("G1 X{i} F300\n"));
    }
    a.write_all(text.as_bytes()).unwrap();
    // The queue holds 4 moves: some lines are answered, the rest wait.
    let seen = read_for(&mut a, Duration::from_millis(300));
    let oks = seen.matches("ok").count();
    assert!((3..30).contains(&oks), "{oks} answered: {seen:?}");
    reset(a);

    let mut b = Client::connect(d.addr);
    let held = b.wait_state(MachineState::Hold { complete: true });
    let x = mpos(&held)[0];
    assert!(x < 30.0, "{held:?}");
    b.send(b"~");
    b.wait_state(MachineState::Idle);
    let end = mpos(&b.status())[0];
    assert_eq!(b.command("G1 X40 F1200").1, "ok");
    let idle = b.wait_state(MachineState::Idle);
    assert!(
        near(mpos(&idle), [40.0, 0.0, 0.0]),
        "{idle:?} (was at {end})"
    );
    assert!(!b.log.iter().any(|l| l.starts_with("ALARM")), "{:?}", b.log);
}

/// Item 12: a sender killed mid-program closes its socket cleanly (FIN);
/// the machine holds where it is, as for a reset connection, and says so.
#[test]
fn a_streamer_that_closes_mid_program_leaves_the_machine_held() {
    let d = Background::start(options(30.0, |_| {})).unwrap();
    let mut a = Client::connect(d.addr);
    assert_eq!(a.command("G1 X60 F1200").1, "ok");
    common::wait_past_x(&mut a, 1.0);
    let mut b = Client::connect(d.addr);
    drop(a);
    let held = b.wait_state(MachineState::Hold { complete: true });
    let x = mpos(&held)[0];
    assert!(x > 1.0 && x < 60.0, "{held:?}");
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(mpos(&b.status())[0], x, "it stays held");
    assert!(
        b.log
            .iter()
            .any(|l| l.starts_with("[MSG:") && l.contains("lost")),
        "{:?}",
        b.log
    );
    b.send(b"~");
    let end = b.wait_state(MachineState::Idle);
    assert!(near(mpos(&end), [60.0, 0.0, 0.0]), "{end:?}");
}

/// Item 13: a line of 64 KiB and more is refused as one over-long line; the
/// connection keeps reading, so `?` and `!` behind it still act.
#[test]
fn a_huge_line_does_not_wedge_its_connection() {
    let d = Background::start(options(30.0, |_| {})).unwrap();
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("G1 X50 F1200").1, "ok");
    c.send(&vec![b'X'; 200 * 1024]);
    let r = c.status();
    assert!(matches!(r.state, MachineState::Run | MachineState::Idle));
    c.send(b"!");
    c.wait_state(MachineState::Hold { complete: true });
    c.send(b"\n");
    assert_eq!(c.line(), "error:11");
    c.send(b"~");
    c.wait_state(MachineState::Idle);
    assert_eq!(c.command("G0 X1").1, "ok");
}

/// Item 13: clients that hold every slot without talking (slowloris) lock
/// nobody out: a client beyond the limit still gets its realtime commands
/// served, an idle one is closed to make room, and a line left unfinished
/// for the client timeout closes its connection.
#[test]
fn slowloris_clients_lock_nobody_out() {
    let d = Background::start(options(1.0, |c| c.daemon.max_connections = 3)).unwrap();
    let mut loris: Vec<TcpStream> = (0..3)
        .map(|_| {
            let mut s = TcpStream::connect(d.addr).unwrap();
            s.write_all(b"G1 X").unwrap();
            s
        })
        .collect();
    std::thread::sleep(Duration::from_millis(100));
    // Beyond the limit at once: the banner, a message, and `!`/`?` work.
    let mut x = TcpStream::connect(d.addr).unwrap();
    x.set_nodelay(true).unwrap();
    let hello = read_for(&mut x, Duration::from_millis(300));
    assert!(hello.contains(BANNER), "{hello:?}");
    assert!(hello.contains("realtime commands only"), "{hello:?}");
    x.write_all(b"?").unwrap();
    let report = read_for(&mut x, Duration::from_millis(300));
    let line = report.lines().find(|l| l.starts_with('<')).unwrap_or("");
    StatusReport::parse(line).unwrap_or_else(|e| panic!("{report:?}: {e}"));
    // Once the slowloris have been idle past the eviction age, a new client
    // gets a full slot.
    std::thread::sleep(kerfd::server::EVICT_IDLE + Duration::from_millis(200));
    let mut c = Client::connect(d.addr);
    assert_eq!(c.command("G0 X1").1, "ok");
    // The ones left are closed once their line stays unfinished for the
    // client timeout (1 s here).
    std::thread::sleep(Duration::from_millis(1500));
    for s in &mut loris {
        let rest = read_for(s, Duration::from_millis(200));
        let mut b = [0u8; 1];
        s.set_read_timeout(Some(Duration::from_millis(200)))
            .unwrap();
        assert!(
            matches!(s.read(&mut b), Ok(0) | Err(_)),
            "still open after {rest:?}"
        );
    }
}

/// Item 13: slots come free as soon as a client closes: a hundred short
/// connections one after another each get a full connection.
#[test]
fn closed_connections_free_their_slot_at_once() {
    let d = Background::start(options(30.0, |c| c.daemon.max_connections = 2)).unwrap();
    let _held = Client::connect(d.addr);
    for i in 0..100 {
        let mut s = TcpStream::connect(d.addr).unwrap();
        // Until the banner arrives (a loaded machine may take longer than
        // any fixed window: 30 ms failed once under load).
        let mut hello = read_until(&mut s, Duration::from_secs(10), |t| {
            t.contains(BANNER) || t.contains("at most")
        });
        // A refusal is written with the banner: a little longer for it.
        hello.push_str(&read_for(&mut s, Duration::from_millis(30)));
        assert!(
            hello.contains(BANNER) && !hello.contains("at most"),
            "connection {i}: {hello:?}"
        );
        drop(s);
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The limit's message is still sent when even the realtime-only service is full.
#[test]
fn connections_beyond_the_limit_get_realtime_service_then_close() {
    let d = Background::start(options(30.0, |c| c.daemon.max_connections = 1)).unwrap();
    let _a = Client::connect(d.addr);
    let mut s = TcpStream::connect(d.addr).unwrap();
    s.write_all(b"!").unwrap();
    let mut text = String::new();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    let t = Instant::now();
    let _ = s.read_to_string(&mut text);
    assert!(
        text.contains("kerfd serves at most 1 connections"),
        "{text:?}"
    );
    assert!(
        t.elapsed() < kerfd::connection::OVERFLOW_LIFETIME + Duration::from_secs(2),
        "closed after {:?}",
        t.elapsed()
    );
}

/// kerfd as a process: the log line that says where it listens.
fn spawn_kerfd(config: &std::path::Path) -> (std::process::Child, std::net::SocketAddr) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_kerfd"))
        .args([
            "--config",
            config.to_str().unwrap(),
            "--listen",
            "127.0.0.1:0",
        ])
        .env("RUST_LOG", "info")
        .stderr(Stdio::piped())
        .spawn()
        .expect("kerfd starts");
    let stderr = child.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        use std::io::BufRead;
        let mut sent = false;
        let mut log = String::new();
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            if !sent && let Some(k) = line.find("listening on ") {
                let addr: std::net::SocketAddr = line[k + 13..].trim().parse().unwrap();
                let _ = tx.send(Ok(addr));
                sent = true;
            }
            log.push_str(&line);
            log.push('\n');
        }
        let _ = tx.send(Err(log));
    });
    let addr = match rx.recv_timeout(Duration::from_secs(20)) {
        Ok(Ok(a)) => a,
        other => panic!("kerfd did not say where it listens: {other:?}"),
    };
    (child, addr)
}

/// Item 10: SIGTERM during a stream brakes the machine to rest along the
/// path, raises no alarm, sends no debug text, and kerfd exits 0.
#[test]
fn sigterm_mid_stream_brakes_to_rest_and_exits_cleanly() {
    let text = include_str!("../../../config/kerf.toml")
        .replacen("fifo_priority = 80", "fifo_priority = 0", 1)
        .replacen("lock_memory = true", "lock_memory = false", 1);
    let dir = std::env::temp_dir().join(format!("kerfd-sigterm-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("kerf.toml");
    std::fs::write(&config, text).unwrap();
    let (mut child, addr) = spawn_kerfd(&config);
    let mut c = Client::connect(addr);
    // A stream of short moves at 100 mm/s, sent faster than they run.
    let mut lines = String::new();
    for i in 1..=400 {
        lines.push_str(&format!("G1 X{:.1} F6000\n", f64::from(i) * 0.5));
    }
    c.send(lines.as_bytes());
    let deadline = Instant::now() + Duration::from_secs(10);
    let moving = loop {
        let r = c.status();
        if r.feed_mm_min >= 50.0 * 60.0 {
            break r;
        }
        assert!(Instant::now() < deadline, "never reached speed: {r:?}");
        std::thread::sleep(Duration::from_millis(5));
    };
    // SAFETY: signalling the child we spawned.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    // Feeds seen while it stops: they fall, they do not jump to zero.
    let mut feeds = vec![moving.feed_mm_min];
    let until = Instant::now() + Duration::from_secs(5);
    while Instant::now() < until {
        c.send(b"?");
        std::thread::sleep(Duration::from_millis(3));
        if c.closed(Duration::from_millis(1)) {
            break;
        }
    }
    let status = child.wait().unwrap();
    for l in &c.log {
        if let Some(r) = l
            .strip_prefix('<')
            .and_then(|_| StatusReport::parse(l).ok())
        {
            feeds.push(r.feed_mm_min);
        }
    }
    assert!(status.success(), "exit {status:?}; client saw {:?}", c.log);
    for l in &c.log {
        assert!(!l.starts_with("ALARM"), "{:?}", c.log);
        assert!(!l.contains("Fault(") && !l.contains("Source("), "{l}");
    }
    let braking = feeds
        .iter()
        .filter(|&&f| f > 1.0 && f < moving.feed_mm_min * 0.9)
        .count();
    assert!(braking >= 2, "no braking seen: feeds {feeds:?}");
}

/// Issue 15: `kerfd 2>kerfd.log` writes plain text: no colour escapes when
/// standard error is not a terminal; a refused line is logged as `kerf
/// check` prints an error (place, code, the line, a caret).
#[test]
fn a_log_file_gets_plain_text_and_refused_lines_with_a_caret() {
    let dir = std::env::temp_dir().join(format!("kerfd-log-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("kerfd.log");
    let mut child = Command::new(env!("CARGO_BIN_EXE_kerfd"))
        .args(["--listen", "127.0.0.1:0"])
        .env("RUST_LOG", "info")
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .expect("kerfd starts");
    let deadline = Instant::now() + Duration::from_secs(20);
    let addr: std::net::SocketAddr = loop {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        if let Some(k) = text.find("listening on ") {
            let rest = &text[k + 13..];
            break rest[..rest.find('\n').unwrap_or(rest.len())]
                .trim()
                .parse()
                .unwrap();
        }
        assert!(
            Instant::now() < deadline,
            "kerfd did not say where it listens"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut c = Client::connect(addr);
    let (_, answer) = c.command("G0 Q1");
    assert!(answer.starts_with("error:"), "{answer}");
    drop(c);
    // SAFETY: signalling the child we spawned.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    assert!(child.wait().unwrap().success());
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(text.contains("INFO"), "{text:?}");
    assert!(
        !text.contains('\u{1b}'),
        "colour escapes in the log: {text:?}"
    );
    assert!(
        text.contains(":1:4: error[E0206]: word 'Q' is not used")
            && text.contains("\n1 | G0 Q1\n  |    ^"),
        "{text}"
    );
}
