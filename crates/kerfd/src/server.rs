//! The server: accepts connections (at most `daemon.max_connections`),
//! serves the pseudo-terminal if configured, runs the machine's supervisor,
//! and on shutdown brings the machine to rest before returning.

use std::future::Future;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Duration;

use tokio::io::AsyncWriteExt;
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{Semaphore, watch};
use tokio::task::JoinSet;
use tracing::{error, info, warn};

use crate::Error;
use crate::connection;
use crate::machine::{Machine, Options};
use crate::pty::{self, PtyMaster};

/// How often the supervisor looks at the machine.
const TICK: Duration = Duration::from_millis(2);

/// Longest wait for the machine to come to rest on shutdown.
const STOP_TIMEOUT: Duration = Duration::from_secs(60);

/// Binds `daemon.listen`, refusing a non-loopback address unless
/// `daemon.allow_remote` is true (and warning when it is).
pub async fn bind(daemon: &kerf_config::Daemon) -> Result<TcpListener, Error> {
    let addrs: Vec<SocketAddr> = tokio::net::lookup_host(&daemon.listen)
        .await
        .map_err(|e| Error::io(format!("daemon.listen = {}", daemon.listen), e))?
        .collect();
    let Some(addr) = addrs.first().copied() else {
        return Err(Error::Config(format!(
            "daemon.listen = {} names no address",
            daemon.listen
        )));
    };
    if !addr.ip().is_loopback() {
        if !daemon.allow_remote {
            return Err(Error::RemoteRefused {
                addr: daemon.listen.clone(),
            });
        }
        warn!("listening on {addr}, beyond this machine: the grbl protocol has no authentication");
    }
    TcpListener::bind(addr)
        .await
        .map_err(|e| Error::io(format!("binding {addr}"), e))
}

/// Serves grbl 1.1 on `listener` (and the pty of `daemon.pty_link`) until
/// `shutdown` completes; then stops the machine within its limits and
/// returns once it is at rest.
pub async fn run(
    listener: TcpListener,
    options: Options,
    shutdown: impl Future,
) -> Result<(), Error> {
    let machine = Arc::new(Machine::new(options)?);
    run_machine(listener, machine, shutdown).await
}

/// [`run`] on a machine the caller made (and may look at: its counters).
pub async fn run_machine(
    listener: TcpListener,
    machine: Arc<Machine>,
    shutdown: impl Future,
) -> Result<(), Error> {
    let daemon = machine.daemon_config();
    let timeout = Duration::from_secs_f64(daemon.client_timeout_s.clamp(0.01, 86_400.0));
    let (stop_tx, stop_rx) = watch::channel(false);
    let mut tasks = JoinSet::new();

    let sup = machine.clone();
    let mut sup_stop = stop_rx.clone();
    tasks.spawn(async move {
        let mut tick = tokio::time::interval(TICK);
        tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        loop {
            tokio::select! {
                _ = tick.tick() => sup.tick(),
                _ = sup_stop.changed() => return,
            }
        }
    });

    let mut pty_link = None;
    if let Some(path) = &daemon.pty_link {
        let path = std::path::PathBuf::from(path);
        let master = PtyMaster::open().map_err(|e| Error::io("opening a pseudo-terminal", e))?;
        pty::link(&master.slave_path, &path)
            .map_err(|e| Error::io(format!("linking {}", path.display()), e))?;
        info!(
            "serving on the pseudo-terminal {} ({})",
            path.display(),
            master.slave_path.display()
        );
        pty_link = Some(path.clone());
        tasks.spawn(serve_pty(
            master,
            path,
            machine.clone(),
            timeout,
            stop_rx.clone(),
        ));
    }

    match listener.local_addr() {
        Ok(a) => info!("listening on {a}"),
        Err(e) => warn!("listening (address unknown: {e})"),
    }
    let limit = Arc::new(Semaphore::new(daemon.max_connections.max(1)));
    let accept = accept_loop(
        &listener,
        &machine,
        &limit,
        daemon.max_connections.max(1),
        timeout,
        &stop_rx,
        &mut tasks,
    );
    tokio::select! {
        r = accept => r?,
        _ = shutdown => info!("shutting down: bringing the machine to rest"),
    }

    machine.stop();
    let deadline = tokio::time::Instant::now() + STOP_TIMEOUT;
    while !machine.is_idle() && tokio::time::Instant::now() < deadline {
        machine.tick();
        tokio::time::sleep(TICK).await;
    }
    if !machine.is_idle() {
        error!("the machine did not come to rest in {STOP_TIMEOUT:?}: emergency stop");
        machine.control().emergency_stop();
        for _ in 0..500 {
            machine.tick();
            if machine.is_idle() {
                break;
            }
            tokio::time::sleep(TICK).await;
        }
    }
    let _ = stop_tx.send(true);
    let _ = tokio::time::timeout(Duration::from_secs(3), async {
        while tasks.join_next().await.is_some() {}
    })
    .await;
    tasks.abort_all();
    if let Some(path) = pty_link {
        let _ = std::fs::remove_file(path);
    }
    info!("stopped");
    Ok(())
}

async fn accept_loop(
    listener: &TcpListener,
    machine: &Arc<Machine>,
    limit: &Arc<Semaphore>,
    max: usize,
    timeout: Duration,
    stop: &watch::Receiver<bool>,
    tasks: &mut JoinSet<()>,
) -> Result<(), Error> {
    let mut next_id: u64 = 1;
    let mut backoff = Duration::from_millis(10);
    let registry: Registry = Arc::default();
    let overflow = Arc::new(Semaphore::new(max.saturating_mul(OVERFLOW_FACTOR).max(64)));
    loop {
        let (socket, peer) = match listener.accept().await {
            Ok(s) => {
                backoff = Duration::from_millis(10);
                s
            }
            Err(e) => {
                // Out of descriptors, a connection reset before accept, ...: wait and go on.
                warn!("accept failed: {e}; retrying in {backoff:?}");
                tokio::time::sleep(backoff).await;
                backoff = (backoff * 2).min(Duration::from_secs(1));
                continue;
            }
        };
        // Reap finished connection tasks so the set does not grow.
        while tasks.try_join_next().is_some() {}
        let id = next_id;
        next_id += 1;
        let admission = match limit.clone().try_acquire_owned() {
            Ok(p) => Admission::Now(p),
            Err(_) => match evict_stalest(&registry, machine) {
                // The evicted client's slot comes free within milliseconds.
                Some(victim) => {
                    info!(conn = victim, "closed to make room: idle for the longest");
                    Admission::AfterEviction
                }
                None => match overflow.clone().try_acquire_owned() {
                    Ok(slot) => Admission::Overflow(slot),
                    Err(_) => Admission::Refused,
                },
            },
        };
        prepare(&socket, timeout);
        let machine = machine.clone();
        let stop = stop.clone();
        let registry = registry.clone();
        let limit = limit.clone();
        tasks.spawn(async move {
            let permit = match admission {
                Admission::Now(p) => p,
                Admission::AfterEviction => {
                    match tokio::time::timeout(EVICTION_WAIT, limit.acquire_owned()).await {
                        Ok(Ok(p)) => p,
                        _ => return refuse(socket, max, peer).await,
                    }
                }
                Admission::Overflow(slot) => {
                    info!(%peer, "over the limit: realtime commands only");
                    connection::serve_overflow(socket, machine, max).await;
                    drop(slot);
                    return;
                }
                Admission::Refused => return refuse(socket, max, peer).await,
            };
            info!(conn = id, %peer, "connected");
            let activity = Arc::new(connection::Activity::default());
            lock(&registry).insert(id, activity.clone());
            let end = connection::serve_with(socket, machine, id, timeout, stop, activity).await;
            lock(&registry).remove(&id);
            drop(permit);
            let _ = end;
        });
    }
}

async fn refuse(mut socket: TcpStream, max: usize, peer: SocketAddr) {
    warn!(%peer, "refused: {max} connections already");
    if let Some(m) =
        kerf_grbl::response::custom_message(&format!("kerfd serves at most {max} connections"))
    {
        let _ = socket.write_all(m.as_bytes()).await;
    }
    let _ = socket.shutdown().await;
}

/// How a new connection gets in.
enum Admission {
    Now(tokio::sync::OwnedSemaphorePermit),
    /// Once the stalest idle client has gone.
    AfterEviction,
    /// Beyond the limit: realtime commands only, for a while.
    Overflow(tokio::sync::OwnedSemaphorePermit),
    Refused,
}

/// Connections served, by id.
type Registry = Arc<std::sync::Mutex<std::collections::HashMap<u64, Arc<connection::Activity>>>>;

fn lock(
    r: &Registry,
) -> std::sync::MutexGuard<'_, std::collections::HashMap<u64, Arc<connection::Activity>>> {
    r.lock().unwrap_or_else(|e| e.into_inner())
}

/// A client that has completed no input for this long may be closed to let
/// a new one in when every slot is taken (never the streaming client).
pub const EVICT_IDLE: Duration = Duration::from_secs(2);

/// How long a new connection waits for the slot of the client it evicted.
const EVICTION_WAIT: Duration = Duration::from_millis(500);

/// Connections beyond the limit served realtime commands at once, at most
/// this many times the limit (the rest are refused at once).
const OVERFLOW_FACTOR: usize = 4;

/// Tells the stalest idle client (not the streamer) to close; its id.
fn evict_stalest(registry: &Registry, machine: &Machine) -> Option<u64> {
    let streamer = machine.streamer();
    let reg = lock(registry);
    let (id, activity) = reg
        .iter()
        .filter(|(id, _)| Some(**id) != streamer)
        .map(|(id, a)| (*id, a, a.idle()))
        .filter(|(_, _, idle)| *idle >= EVICT_IDLE)
        .max_by_key(|(_, _, idle)| *idle)
        .map(|(id, a, _)| (id, a.clone()))?;
    drop(reg);
    lock(registry).remove(&id);
    activity.evicted.notify_one();
    Some(id)
}

/// No Nagle delay (every `ok` goes out at once) and TCP keepalive probes,
/// so that a peer that vanished is noticed within about the client timeout.
fn prepare(socket: &TcpStream, timeout: Duration) {
    if let Err(e) = socket.set_nodelay(true) {
        warn!("TCP_NODELAY: {e}");
    }
    let idle = Duration::from_secs((timeout.as_secs() / 2).clamp(1, 7200));
    let interval = Duration::from_secs((timeout.as_secs() / 6).clamp(1, 600));
    let keepalive = socket2::TcpKeepalive::new()
        .with_time(idle)
        .with_interval(interval)
        .with_retries(3);
    if let Err(e) = socket2::SockRef::from(socket).set_tcp_keepalive(&keepalive) {
        warn!("TCP keepalive: {e}");
    }
}

/// The pty connection, opened again (and re-linked) if it ever ends.
async fn serve_pty(
    mut master: PtyMaster,
    path: std::path::PathBuf,
    machine: Arc<Machine>,
    timeout: Duration,
    stop: watch::Receiver<bool>,
) {
    let id = 0;
    loop {
        let end = connection::serve(master, machine.clone(), id, timeout, stop.clone()).await;
        if *stop.borrow() {
            return;
        }
        warn!("pseudo-terminal connection ended ({end:?}); opening a new one");
        tokio::time::sleep(Duration::from_millis(200)).await;
        master = match PtyMaster::open() {
            Ok(m) => m,
            Err(e) => {
                error!("cannot open a new pseudo-terminal: {e}");
                return;
            }
        };
        if let Err(e) = pty::link(&master.slave_path, &path) {
            error!("cannot link {}: {e}", path.display());
            return;
        }
    }
}

/// kerfd on a thread of its own (its own tokio runtime), on 127.0.0.1 and a
/// free port: for tests, benchmarks and programs that do not use tokio.
/// Dropping it shuts the daemon down (the machine is brought to rest first).
pub struct Background {
    /// Where it listens.
    pub addr: SocketAddr,
    /// The machine it drives.
    pub machine: Arc<Machine>,
    stop: Option<tokio::sync::oneshot::Sender<()>>,
    thread: Option<std::thread::JoinHandle<Result<(), Error>>>,
}

impl Background {
    pub fn start(options: Options) -> Result<Self, Error> {
        let std_listener = std::net::TcpListener::bind("127.0.0.1:0")
            .map_err(|e| Error::io("binding 127.0.0.1:0", e))?;
        let addr = std_listener
            .local_addr()
            .map_err(|e| Error::io("reading the bound address", e))?;
        std_listener
            .set_nonblocking(true)
            .map_err(|e| Error::io("setting the listener non-blocking", e))?;
        let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
        let machine = Arc::new(Machine::new(options)?);
        let driven = machine.clone();
        let thread = std::thread::Builder::new()
            .name("kerfd".into())
            .spawn(move || {
                let rt = tokio::runtime::Builder::new_multi_thread()
                    .worker_threads(2)
                    .enable_all()
                    .build()
                    .map_err(|e| Error::io("starting the tokio runtime", e))?;
                rt.block_on(async move {
                    let listener = TcpListener::from_std(std_listener)
                        .map_err(|e| Error::io("registering the listener", e))?;
                    run_machine(listener, driven, async {
                        let _ = stopped.await;
                    })
                    .await
                })
            })
            .map_err(|e| Error::io("starting the kerfd thread", e))?;
        Ok(Self {
            addr,
            machine,
            stop: Some(stop),
            thread: Some(thread),
        })
    }

    /// Shuts down and waits for the machine to come to rest.
    pub fn stop(mut self) -> Result<(), Error> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> Result<(), Error> {
        if let Some(stop) = self.stop.take() {
            let _ = stop.send(());
        }
        match self.thread.take().map(|t| t.join()) {
            Some(Ok(r)) => r,
            Some(Err(_)) => Err(Error::Config("the kerfd thread panicked".into())),
            None => Ok(()),
        }
    }
}

impl Drop for Background {
    fn drop(&mut self) {
        let _ = self.shutdown();
    }
}
