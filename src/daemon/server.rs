//! Serving a socket: accepting, the per-connection loop, and command dispatch.
//!
//! Each connection is a tokio task. It greets with `VERSION`, then reads request lines
//! (at most [`MAX_LINE`](super::protocol::MAX_LINE) bytes) and answers each in order. A
//! command's handler is a plain function from a [`Commands`] table; it runs on tokio's
//! blocking pool (handlers read and write sled and may wait for the pipeline thread) and
//! may push intermediate objects (`rekey`'s `PROGRESS`) before its reply. On the query
//! socket a connection may also `watch`: then pushed events are interleaved with replies.
//! Every write has a deadline (`watch.stuck_ms`): a client that does not read is
//! disconnected, so no client holds anything up. A connection is first checked against
//! its socket's group ([`super::peer`]); one that sends no request for `daemon.idle_ms`
//! (not watching) is closed; the control socket keeps `control_reserve` slots beyond
//! `max_clients` for an operator's next command, so idle clients cannot lock operators out.
//!
//! Command tables are built by [`super::control::commands`] and [`super::query::commands`];
//! further modules add theirs to them (see those functions).

use super::call::{Call, Commands, Ctx, Socket};
use super::config::RESERVED_IDLE;
use super::event::Event;
use super::peer::{Gate, Peer};
use super::protocol::{self, CmdResult, Code, ProtoError, ReadLine, Reply, Request};
use super::watch::Watcher;
use std::os::fd::AsRawFd;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncWriteExt, BufReader};
use tokio::net::unix::OwnedWriteHalf;
use tokio::net::{UnixListener, UnixStream};
use tokio::sync::{broadcast, watch};

/// The commands of both sockets, for dispatch and for "did you mean the other socket".
pub struct Tables {
    pub control: Commands,
    pub query: Commands,
}

impl Tables {
    fn of(&self, s: Socket) -> &Commands {
        match s {
            Socket::Control => &self.control,
            Socket::Query => &self.query,
        }
    }

    fn unknown(&self, s: Socket, cmd: &str) -> ProtoError {
        let mut names: Vec<&str> = self.of(s).names().collect();
        if s == Socket::Query {
            names.push("watch");
            names.sort_unstable();
        }
        let other = match s {
            Socket::Control => Socket::Query,
            Socket::Query => Socket::Control,
        };
        let elsewhere = self.of(other).get(cmd).is_some() || (other == Socket::Query && cmd == "watch");
        let hint =
            if elsewhere { format!(" ({cmd} is a command of the {} socket)", other.name()) } else { String::new() };
        ProtoError::new(
            Code::UnknownCommand,
            format!("unknown command \"{cmd}\" on the {} socket{hint}; its commands: {}", s.name(), names.join(", ")),
        )
    }
}

/// Accepts connections until `shutdown` turns true.
pub async fn serve(
    listener: UnixListener,
    socket: Socket,
    ctx: Arc<Ctx>,
    tables: Arc<Tables>,
    mut shutdown: watch::Receiver<bool>,
) {
    let clients = Arc::new(AtomicUsize::new(0));
    let gate = gate_of(&ctx, socket);
    loop {
        tokio::select! {
            r = listener.accept() => match r {
                Ok((stream, _)) => {
                    let conn = Conn {
                        ctx: ctx.clone(),
                        tables: tables.clone(),
                        socket,
                        shutdown: shutdown.clone(),
                        clients: clients.clone(),
                        gate: gate.clone(),
                    };
                    tokio::spawn(conn.run(stream));
                }
                Err(e) => {
                    // EMFILE and the like: wait a little rather than spin.
                    tracing::warn!("{} socket: accept: {e}", socket.name());
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            },
            _ = shutdown.changed() => break,
        }
    }
}

/// Who may use `socket` (resolved at start).
fn gate_of(ctx: &Ctx, socket: Socket) -> Arc<Gate> {
    match socket {
        Socket::Control => ctx.gates.control.clone(),
        Socket::Query => ctx.gates.query.clone(),
    }
}

/// Serves one connection that came another way than a listener: the web console bridges
/// each WebSocket onto one end of a socket pair ([`super::web`]), so that it is served by
/// this very loop (its peer is the daemon itself, which the gate lets in). `clients` counts
/// the connections of its kind against `max_clients`.
pub fn spawn_connection(
    stream: UnixStream,
    socket: Socket,
    ctx: Arc<Ctx>,
    tables: Arc<Tables>,
    shutdown: watch::Receiver<bool>,
    clients: Arc<AtomicUsize>,
) {
    let gate = gate_of(&ctx, socket);
    tokio::spawn(Conn { ctx, tables, socket, shutdown, clients, gate }.run(stream));
}

/// The writing half, every write under the stuck deadline.
pub struct Out {
    wr: OwnedWriteHalf,
    stuck: Duration,
}

impl Out {
    pub async fn send(&mut self, line: &str) -> std::io::Result<()> {
        match tokio::time::timeout(self.stuck, self.wr.write_all(line.as_bytes())).await {
            Ok(r) => r,
            Err(_) => Err(std::io::Error::new(std::io::ErrorKind::TimedOut, "the client takes no data")),
        }
    }
}

struct Conn {
    ctx: Arc<Ctx>,
    tables: Arc<Tables>,
    socket: Socket,
    shutdown: watch::Receiver<bool>,
    clients: Arc<AtomicUsize>,
    gate: Arc<Gate>,
}

/// Decrements the client count when the connection ends.
struct Counted(Arc<AtomicUsize>);

impl Drop for Counted {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

#[allow(clippy::large_enum_variant)]
enum Step {
    Line(std::io::Result<ReadLine>),
    Event(Result<Event, broadcast::error::RecvError>),
    Idle,
    Stop,
}

impl Conn {
    /// The idle limit of the `n`th connection, or `None` when there is no room for it. The
    /// control socket's reserved slots (beyond `max_clients`) are for a command now.
    fn admit(&self, n: usize) -> Option<Duration> {
        let d = &self.ctx.config.daemon;
        let idle = Duration::from_millis(d.idle_ms);
        let reserve = if self.socket == Socket::Control { d.control_reserve } else { 0 };
        if n <= d.max_clients {
            Some(idle)
        } else if n <= d.max_clients + reserve {
            Some(idle.min(RESERVED_IDLE))
        } else {
            None
        }
    }

    async fn run(mut self, stream: UnixStream) {
        let _counted = Counted(self.clients.clone());
        let n = self.clients.fetch_add(1, Ordering::Relaxed) + 1;
        let fd = stream.as_raw_fd();
        let peer = Peer::of(fd);
        let uid = peer.as_ref().ok().map(|p| p.uid);
        let (rd, wr) = stream.into_split();
        let mut out = Out { wr, stuck: Duration::from_millis(self.ctx.config.watch.stuck_ms) };
        let refused = match &peer {
            Ok(p) => self.gate.refuse(p, self.socket.name()),
            Err(e) => Some(format!("the peer's credentials cannot be read ({e})")),
        };
        if let Some(why) = refused {
            tracing::warn!("{} socket: connection refused: {why}", self.socket.name());
            let _ = out.send(&protocol::error_line(None, &ProtoError::new(Code::NotPermitted, why))).await;
            return;
        }
        let Some(idle) = self.admit(n) else {
            let e = ProtoError::new(
                Code::Busy,
                format!("{} clients are connected to the {} socket, the most allowed", n - 1, self.socket.name()),
            );
            let _ = out.send(&protocol::error_line(None, &e)).await;
            return;
        };
        tracing::debug!("{} socket: client uid {uid:?} connected", self.socket.name());
        if out.send(&protocol::version_line(self.socket.name())).await.is_err() {
            return;
        }
        let mut rd = BufReader::with_capacity(16 * 1024, rd);
        let mut buf = Vec::with_capacity(1024);
        let mut watcher: Option<Watcher> = None;
        let mut text = String::with_capacity(4096);
        let idle_at = tokio::time::sleep(idle);
        tokio::pin!(idle_at);
        loop {
            let step = tokio::select! {
                biased;
                _ = self.shutdown.changed() => Step::Stop,
                r = protocol::read_line(&mut rd, &mut buf) => Step::Line(r),
                ev = async { watcher.as_mut().expect("guarded").recv().await }, if watcher.is_some() => Step::Event(ev),
                _ = &mut idle_at, if watcher.is_none() => Step::Idle,
            };
            let ok = match step {
                Step::Stop => false,
                Step::Idle => {
                    let e = ProtoError::new(
                        Code::Idle,
                        format!("no request for {} s: closing the connection (daemon.idle_ms)", idle.as_secs_f64()),
                    );
                    tracing::debug!("{} socket: client uid {uid:?} idle: closed", self.socket.name());
                    let _ = out.send(&protocol::error_line(None, &e)).await;
                    false
                }
                Step::Line(Ok(ReadLine::Line)) => {
                    let ok = if buf.iter().all(|b| b.is_ascii_whitespace()) {
                        true
                    } else {
                        self.request(&buf, uid, fd, &mut out, &mut watcher).await
                    };
                    buf.clear();
                    // Idle from the reply on: a long request (calibrate) is not idleness.
                    idle_at.as_mut().reset(tokio::time::Instant::now() + idle);
                    ok
                }
                Step::Line(Ok(ReadLine::TooLong)) => {
                    let e = ProtoError::new(
                        Code::LineTooLong,
                        format!("the request line is longer than {} bytes; closing the connection", protocol::MAX_LINE),
                    );
                    let _ = out.send(&protocol::error_line(None, &e)).await;
                    false
                }
                Step::Line(Ok(ReadLine::Eof)) | Step::Line(Err(_)) => false,
                Step::Event(ev) => match watcher.as_mut() {
                    None => true,
                    Some(w) => match w.render(ev, &self.ctx.sites, &mut text) {
                        None => false,
                        Some(false) => true,
                        Some(true) => match out.send(&text).await {
                            Ok(()) => true,
                            Err(e) => {
                                tracing::info!("query socket: watcher uid {uid:?} disconnected: {e}");
                                false
                            }
                        },
                    },
                },
            };
            if !ok {
                break;
            }
        }
        tracing::debug!("{} socket: client uid {uid:?} gone", self.socket.name());
    }

    /// Answers one request line; false when the connection must close.
    async fn request(
        &mut self,
        line: &[u8],
        uid: Option<u32>,
        fd: i32,
        out: &mut Out,
        watcher: &mut Option<Watcher>,
    ) -> bool {
        let req = match Request::parse(line) {
            Ok(r) => r,
            Err(bad) => return out.send(&protocol::error_line(bad.id.as_ref(), &bad.error)).await.is_ok(),
        };
        let id = req.id.clone();
        if self.socket == Socket::Query && req.cmd == "watch" {
            let r = super::watch::configure(&req, watcher, &self.ctx, fd);
            return out.send(&result_line(id.as_ref(), r)).await.is_ok();
        }
        let Some(handler) = self.tables.of(self.socket).get(&req.cmd) else {
            let e = self.tables.unknown(self.socket, &req.cmd);
            return out.send(&protocol::error_line(id.as_ref(), &e)).await.is_ok();
        };
        let (ptx, mut prx) = tokio::sync::mpsc::unbounded_channel::<Reply>();
        let ctx = self.ctx.clone();
        let cmd = req.cmd.clone();
        let mut task = tokio::task::spawn_blocking(move || {
            let push = move |r: Reply| {
                let _ = ptx.send(r);
            };
            handler(&Call { ctx: &ctx, req: &req, uid, push: &push })
        });
        let result = loop {
            tokio::select! {
                r = &mut task => break r,
                Some(p) = prx.recv() => {
                    if out.send(&protocol::line(p.class, id.as_ref(), &p.fields)).await.is_err() {
                        // The client left; the handler finishes on its own.
                        return false;
                    }
                }
            }
        };
        while let Ok(p) = prx.try_recv() {
            if out.send(&protocol::line(p.class, id.as_ref(), &p.fields)).await.is_err() {
                return false;
            }
        }
        let r = result.unwrap_or_else(|e| {
            tracing::error!("{cmd}: the handler failed: {e}");
            Err(ProtoError::internal(format!("{cmd}: the daemon failed handling this request (a bug: see its log)")))
        });
        out.send(&result_line(id.as_ref(), r)).await.is_ok()
    }
}

fn result_line(id: Option<&serde_json::Value>, r: CmdResult) -> String {
    match r {
        Ok(reply) => protocol::line(reply.class, id, &reply.fields),
        Err(e) => protocol::error_line(id, &e),
    }
}
