//! One client: the bytes it sends, in order, into realtime commands (acted
//! on at once) and lines (answered one by one, in order), and the bytes it
//! is sent.
//!
//! The socket is read all the time, whatever the lines wait for, so that a
//! realtime byte behind a line that waits for planner room is acted on as it
//! arrives: lines are kept in the connection's receive buffer until they are
//! answered. Only when that buffer holds more than [`READ_LIMIT_BYTES`] (a
//! sender that does not count characters) does the connection stop reading,
//! and TCP's flow control holds the sender back: no byte is dropped or
//! reordered. Character-counting senders keep at most their own buffer size
//! (128 bytes, or [`RX_BUFFER_BYTES`] when they read `$I`) in flight.
//!
//! A soft reset drops the lines received before it, as grbl's reset empties
//! its receive buffer; they are not answered (the banner tells the sender).

use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use kerf_grbl::splitter::KERF_MAX_LINE_BYTES;
use kerf_grbl::{Input, InputSplitter, LineError, Realtime, StatusReporter};
use tokio::io::{AsyncRead, AsyncReadExt, AsyncWrite, AsyncWriteExt};
use tokio::sync::{Notify, mpsc, watch};
use tokio::time::Instant;
use tracing::{debug, info, warn};

use crate::machine::{ConnId, Machine, Outbox, RX_BUFFER_BYTES, Step, Work};

/// Received bytes kept before the connection stops reading.
pub const READ_LIMIT_BYTES: usize = 64 * 1024;

/// How often a waiting line asks the machine again.
const RETRY: Duration = Duration::from_millis(1);

/// A received line waiting for its answer.
struct Received {
    /// The line, or why it was refused whole.
    line: Result<String, LineError>,
    wire_bytes: usize,
    /// Soft resets before it arrived.
    epoch: u64,
}

/// How a connection ended.
#[derive(Debug, PartialEq, Eq)]
pub enum End {
    /// The client closed, every line it sent was answered.
    Closed,
    /// The client went silent while streaming, or its connection broke.
    Lost(String),
    /// kerfd is shutting down, or the client stopped reading.
    Dropped,
}

/// When a connection last completed an input, and how the server closes it
/// to make room (see `server`: a full house drops its stalest idle client).
#[derive(Debug)]
pub struct Activity {
    born: std::time::Instant,
    /// Milliseconds from `born` to the last complete line or realtime byte.
    last_ms: std::sync::atomic::AtomicU64,
    pub evicted: Notify,
}

impl Default for Activity {
    fn default() -> Self {
        Self {
            born: std::time::Instant::now(),
            last_ms: std::sync::atomic::AtomicU64::new(0),
            evicted: Notify::new(),
        }
    }
}

impl Activity {
    fn touch(&self) {
        let ms = self.born.elapsed().as_millis() as u64;
        self.last_ms.store(ms, Ordering::Relaxed);
    }

    /// When the client last completed an input (or connected).
    pub fn last(&self) -> Instant {
        let ms = self.last_ms.load(Ordering::Relaxed);
        Instant::from_std(self.born + Duration::from_millis(ms))
    }

    /// How long since the client last completed an input.
    pub fn idle(&self) -> Duration {
        let ms = self.last_ms.load(Ordering::Relaxed);
        self.born
            .elapsed()
            .saturating_sub(Duration::from_millis(ms))
    }
}

/// Serves one client until it goes. `timeout` is `daemon.client_timeout_s`.
pub async fn serve<S>(
    stream: S,
    machine: Arc<Machine>,
    id: ConnId,
    timeout: Duration,
    shutdown: watch::Receiver<bool>,
) -> End
where
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    serve_with(stream, machine, id, timeout, shutdown, Arc::default()).await
}

/// [`serve`], with the activity record the server keeps for the connection.
pub async fn serve_with<S>(
    stream: S,
    machine: Arc<Machine>,
    id: ConnId,
    timeout: Duration,
    mut shutdown: watch::Receiver<bool>,
    activity: Arc<Activity>,
) -> End
where
    S: AsyncRead + AsyncWrite + Send + 'static,
{
    let (mut reader, mut writer) = tokio::io::split(stream);
    let (tx, mut rx) = mpsc::unbounded_channel::<String>();
    let queued = Arc::new(AtomicUsize::new(0));
    let close = Arc::new(Notify::new());
    let outbox = Outbox {
        tx,
        queued: queued.clone(),
        close: close.clone(),
    };
    let write_close = close.clone();
    let writer_task = tokio::spawn(async move {
        let mut buf = Vec::with_capacity(16 * 1024);
        while let Some(first) = rx.recv().await {
            buf.clear();
            buf.extend_from_slice(first.as_bytes());
            while buf.len() < 64 * 1024 {
                match rx.try_recv() {
                    Ok(more) => buf.extend_from_slice(more.as_bytes()),
                    Err(_) => break,
                }
            }
            if writer.write_all(&buf).await.is_err() || writer.flush().await.is_err() {
                write_close.notify_one();
                return;
            }
            queued.fetch_sub(
                buf.len().min(queued.load(Ordering::Relaxed)),
                Ordering::Relaxed,
            );
        }
        let _ = writer.shutdown().await;
    });
    machine.connect(id, outbox);

    let mut conn = Connection {
        machine: machine.clone(),
        id,
        splitter: InputSplitter::default(),
        inputs: Vec::new(),
        pending: VecDeque::new(),
        work: None,
        reporter: StatusReporter::new(),
        rx_used: 0,
        epoch: machine.epoch(),
        retry: false,
    };
    let mut buf = vec![0u8; 16 * 1024];
    let mut eof = false;
    let mut last_byte = Instant::now();
    let end = loop {
        conn.advance();
        let streaming = machine.is_streaming(id);
        if eof && streaming {
            // A sender killed mid-program closes its socket as cleanly as
            // one that finished: the streamer is gone while its job runs.
            break End::Lost("closed its connection while its program runs".into());
        }
        if eof && conn.pending.is_empty() && conn.work.is_none() {
            break End::Closed;
        }
        let waiting = conn.work.is_some() || conn.retry;
        // An over-long line keeps only its length in the splitter: it
        // counts as one line's worth, never as its megabytes.
        let partial = conn
            .splitter
            .partial_line_bytes()
            .min(KERF_MAX_LINE_BYTES + 1);
        let can_read = !eof && conn.rx_used + partial < READ_LIMIT_BYTES;
        // A line begun and not finished within the client timeout is a
        // client holding its slot without talking (slowloris).
        let dawdling = partial > 0 && !eof;
        tokio::select! {
            r = reader.read(&mut buf), if can_read => match r {
                Ok(0) => {
                    debug!(conn = id, "end of input");
                    eof = true;
                }
                Ok(n) => {
                    last_byte = Instant::now();
                    if conn.received(&buf[..n]) {
                        activity.touch();
                    }
                }
                Err(e) => break End::Lost(e.to_string()),
            },
            _ = tokio::time::sleep(RETRY), if waiting => {}
            _ = tokio::time::sleep_until(last_byte + timeout), if streaming && !eof => {
                break End::Lost(format!("no byte for {:.1} s", timeout.as_secs_f64()));
            }
            _ = tokio::time::sleep_until(activity.last() + timeout), if dawdling && !streaming => {
                break End::Dropped;
            }
            _ = close.notified() => break End::Dropped,
            _ = activity.evicted.notified() => break End::Dropped,
            _ = shutdown.changed() => break End::Dropped,
        }
    };
    if let Some((work, _)) = conn.work.take() {
        machine.abandon(id, work);
    }
    match &end {
        End::Lost(why) => {
            warn!(conn = id, "connection lost: {why}");
            machine.client_lost(id, why);
        }
        End::Closed => {
            info!(conn = id, "closed");
            machine.disconnect(id);
        }
        End::Dropped => {
            info!(conn = id, "dropped");
            machine.disconnect(id);
        }
    }
    // The outbox senders are gone with the machine's registry entry and `conn`.
    drop(conn);
    // The slot is free now; the writer flushes what is left on its own.
    tokio::spawn(async move {
        let _ = tokio::time::timeout(Duration::from_secs(2), writer_task).await;
    });
    end
}

struct Connection {
    machine: Arc<Machine>,
    id: ConnId,
    splitter: InputSplitter,
    inputs: Vec<Input>,
    pending: VecDeque<Received>,
    /// The line being answered, waiting for the machine, with its bytes.
    work: Option<(Work, usize)>,
    reporter: StatusReporter,
    /// Bytes of received lines not yet answered.
    rx_used: usize,
    /// The epoch the connection last saw.
    epoch: u64,
    /// The front line asked to be given again later.
    retry: bool,
}

impl Connection {
    fn rx_free(&self) -> usize {
        RX_BUFFER_BYTES.saturating_sub(self.rx_used + self.splitter.partial_line_bytes())
    }

    /// Takes in received bytes; true when they completed an input (a line
    /// or a realtime command).
    fn received(&mut self, bytes: &[u8]) -> bool {
        self.inputs.clear();
        self.splitter.feed(bytes, &mut self.inputs);
        let inputs = std::mem::take(&mut self.inputs);
        for input in &inputs {
            match input {
                Input::Realtime(Realtime::StatusReport) => {
                    let free = self.rx_free();
                    let report = self.machine.status_report(&mut self.reporter, free);
                    self.machine.send_to(self.id, &report);
                }
                Input::Realtime(rt) => {
                    if *rt == Realtime::SoftReset {
                        self.reporter.reset();
                    }
                    self.machine.realtime(*rt);
                    self.sync_epoch();
                }
                Input::Line { text, wire_bytes } => self.queue(Ok(text.clone()), *wire_bytes),
                Input::BadLine { error, wire_bytes } => self.queue(Err(error.clone()), *wire_bytes),
            }
        }
        let any = !inputs.is_empty();
        self.inputs = inputs;
        any
    }

    fn queue(&mut self, line: Result<String, LineError>, wire_bytes: usize) {
        self.rx_used += wire_bytes;
        self.pending.push_back(Received {
            line,
            wire_bytes,
            epoch: self.epoch,
        });
    }

    /// After a soft reset: forget what was received before it.
    fn sync_epoch(&mut self) {
        let now = self.machine.epoch();
        if now == self.epoch {
            return;
        }
        self.epoch = now;
        self.reporter.reset();
        self.pending.retain(|r| r.epoch == now);
        self.work = None;
        self.splitter.clear();
        self.rx_used = self.pending.iter().map(|r| r.wire_bytes).sum();
    }

    /// Answers lines until one has to wait.
    fn advance(&mut self) {
        self.sync_epoch();
        self.retry = false;
        loop {
            if let Some((work, bytes)) = self.work.take() {
                match self.machine.resume(self.id, work) {
                    Step::Done => self.rx_used = self.rx_used.saturating_sub(bytes),
                    Step::Wait(w) => {
                        self.work = Some((w, bytes));
                        break;
                    }
                    Step::Retry => break,
                }
                continue;
            }
            let Some(front) = self.pending.front() else {
                break;
            };
            let step = match &front.line {
                Ok(text) => self.machine.line(self.id, text),
                Err(e) => {
                    self.machine.refuse(self.id, e.code());
                    Step::Done
                }
            };
            match step {
                Step::Retry => {
                    self.retry = true;
                    break;
                }
                Step::Done => {
                    if let Some(r) = self.pending.pop_front() {
                        self.rx_used = self.rx_used.saturating_sub(r.wire_bytes);
                    }
                }
                Step::Wait(w) => {
                    if let Some(r) = self.pending.pop_front() {
                        self.work = Some((w, r.wire_bytes));
                    }
                }
            }
            // A line may have reset the machine ($C off, $RST).
            self.sync_epoch();
        }
        let feeding = self.work.as_ref().is_some_and(|(w, _)| w.is_feeding());
        let busy = self.work.is_some() || !self.pending.is_empty();
        self.machine.activity(self.id, feeding, busy);
    }
}

/// How long a connection beyond the limit is served realtime commands.
pub const OVERFLOW_LIFETIME: Duration = Duration::from_secs(2);

/// A connection beyond `daemon.max_connections`: the banner, a message that
/// says so, then for [`OVERFLOW_LIFETIME`] its realtime commands (`?` is
/// answered; `!`, `~`, a reset, overrides act on the machine: a feed hold
/// reaches the machine from any client, however many there are); its lines
/// are not served. Then it is closed.
pub async fn serve_overflow(mut socket: tokio::net::TcpStream, machine: Arc<Machine>, max: usize) {
    let mut hello = kerf_grbl::response::BANNER.to_string();
    if let Some(m) = kerf_grbl::response::custom_message(&format!(
        "kerfd serves at most {max} connections: this one takes realtime commands only, for {} s",
        OVERFLOW_LIFETIME.as_secs()
    )) {
        hello.push_str(&m);
    }
    if socket.write_all(hello.as_bytes()).await.is_err() {
        return;
    }
    let deadline = Instant::now() + OVERFLOW_LIFETIME;
    let mut splitter = InputSplitter::default();
    let mut reporter = StatusReporter::new();
    let mut inputs = Vec::new();
    let mut buf = [0u8; 1024];
    loop {
        tokio::select! {
            r = socket.read(&mut buf) => match r {
                Ok(0) | Err(_) => break,
                Ok(n) => {
                    inputs.clear();
                    splitter.feed(&buf[..n], &mut inputs);
                    // Lines are not served here: only their length is kept.
                    splitter.clear();
                    for input in &inputs {
                        match input {
                            Input::Realtime(Realtime::StatusReport) => {
                                let report = machine.status_report(&mut reporter, 0);
                                if socket.write_all(report.as_bytes()).await.is_err() {
                                    return;
                                }
                            }
                            Input::Realtime(rt) => machine.realtime(*rt),
                            _ => {}
                        }
                    }
                }
            },
            _ = tokio::time::sleep_until(deadline) => break,
        }
    }
    let _ = socket.shutdown().await;
}
