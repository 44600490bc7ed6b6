//! One WebSocket, bridged onto the sockets' own connection loop.
//!
//! Each WebSocket gets a socket-pair connection served as a query-socket connection, and,
//! with the token, a second one served as a control-socket connection (opened at its first
//! control command). A text message is one request line: a command only the control
//! socket has goes to the control connection (without the token: `unauthorized`),
//! anything else to the query connection, which answers unknown commands and bad lines as
//! the query socket does. Every line either connection writes becomes one text message.
//!
//! Capture first: a browser that does not take its messages holds up only this bridge;
//! the connection loop behind it then finds its writes stuck and drops the connection after
//! `watch.stuck_ms`, as it drops a stuck socket client, and its watcher skips events with a
//! `LAG` before that. A message that cannot be sent within `stuck_ms` ends the WebSocket.

use super::super::call::Socket;
use super::super::protocol::{self, Code, ProtoError, PROTO_MAJOR, PROTO_MINOR};
use super::super::server;
use super::Web;
use crate::fields;
use axum::extract::ws::{CloseFrame, Message, WebSocket};
use serde_json::Value;
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncBufReadExt, AsyncWriteExt, BufReader};
use tokio::net::unix::{OwnedReadHalf, OwnedWriteHalf};

/// What the WebSocket's URL was granted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grant {
    /// No token: query commands only.
    Query,
    /// The daemon's token: control commands too.
    Control,
    /// A token that is not the daemon's: query commands only, and the page is told.
    WrongToken,
}

/// One socket-pair connection to the connection loop.
struct Link {
    rd: BufReader<OwnedReadHalf>,
    wr: OwnedWriteHalf,
    buf: Vec<u8>,
}

impl Link {
    /// Opens a connection served as `socket`'s and reads its greeting; `Err` carries the
    /// line it sent instead (`busy`) or what failed.
    async fn open(web: &Web, socket: Socket) -> Result<Link, String> {
        let (ours, theirs) = tokio::net::UnixStream::pair().map_err(|e| {
            protocol::error_line(None, &ProtoError::internal(format!("the web console cannot connect: {e}")))
        })?;
        let clients = web.clients[(socket == Socket::Control) as usize].clone();
        server::spawn_connection(theirs, socket, web.ctx.clone(), web.tables.clone(), web.shutdown.clone(), clients);
        let (rd, wr) = ours.into_split();
        let mut link = Link { rd: BufReader::with_capacity(64 * 1024, rd), wr, buf: Vec::with_capacity(4096) };
        match link.line().await {
            Some(l) if l.starts_with("{\"class\":\"VERSION\"") => Ok(link),
            Some(l) => Err(l),
            None => Err(protocol::error_line(None, &ProtoError::new(Code::ShuttingDown, "the daemon is stopping"))),
        }
    }

    /// The next line the loop wrote (without its `\n`), `None` at its end. Cancel-safe: a
    /// partly read line stays in `buf`.
    async fn line(&mut self) -> Option<String> {
        match self.rd.read_until(b'\n', &mut self.buf).await {
            Ok(0) | Err(_) => None,
            Ok(_) if self.buf.last() != Some(&b'\n') => None,
            Ok(_) => {
                self.buf.pop();
                let s = String::from_utf8_lossy(&self.buf).into_owned();
                self.buf.clear();
                Some(s)
            }
        }
    }

    async fn send(&mut self, request: &str, stuck: Duration) -> bool {
        let w = async {
            self.wr.write_all(request.as_bytes()).await?;
            self.wr.write_all(b"\n").await
        };
        matches!(tokio::time::timeout(stuck, w).await, Ok(Ok(())))
    }
}

/// Where a request goes.
enum Route {
    Query,
    Control,
    Refused(String),
}

/// Serves one WebSocket until either side ends it.
pub async fn run(mut ws: WebSocket, web: Arc<Web>, grant: Grant) {
    let stuck = Duration::from_millis(web.ctx.config.watch.stuck_ms);
    let mut query = match Link::open(&web, Socket::Query).await {
        Ok(l) => l,
        Err(line) => {
            let _ = send(&mut ws, line.trim_end().to_string(), stuck).await;
            return;
        }
    };
    if !send(&mut ws, greeting(grant == Grant::Control), stuck).await {
        return;
    }
    if grant == Grant::WrongToken {
        let e = ProtoError::new(
            Code::Unauthorized,
            "the token in the URL is not this daemon's (it changes at every start: `buyofu web-url` prints the \
             current URL): control commands are refused",
        );
        if !send(&mut ws, protocol::error_line(None, &e).trim_end().to_string(), stuck).await {
            return;
        }
    }
    let mut control: Option<Link> = None;
    let why = loop {
        tokio::select! {
            m = ws.recv() => match m {
                Some(Ok(Message::Text(t))) => {
                    if !request(&mut ws, &web, grant, &mut query, &mut control, t.as_str(), stuck).await {
                        break "the connection is stuck";
                    }
                }
                Some(Ok(Message::Binary(_))) => {
                    let e = ProtoError::new(Code::BadJson, "a request is a text message (one JSON object), not binary");
                    if !send(&mut ws, protocol::error_line(None, &e).trim_end().to_string(), stuck).await {
                        break "the browser takes no data";
                    }
                }
                Some(Ok(_)) => {}
                Some(Err(_)) | None => return,
            },
            l = query.line() => match l {
                Some(l) => if !send(&mut ws, l, stuck).await { break "the browser takes no data" },
                None => break "the daemon closed the connection",
            },
            l = async { control.as_mut().expect("guarded").line().await }, if control.is_some() => match l {
                Some(l) => if !send(&mut ws, l, stuck).await { break "the browser takes no data" },
                None => control = None,
            },
        }
    };
    tracing::debug!("web console: WebSocket closed: {why}");
    let close = CloseFrame { code: axum::extract::ws::close_code::AWAY, reason: why.into() };
    let _ = tokio::time::timeout(stuck, ws.send(Message::Close(Some(close)))).await;
}

/// The WebSocket's `VERSION`: the sockets' members, `socket: "web"` and whether control
/// commands are granted.
fn greeting(control: bool) -> String {
    let l = protocol::line(
        "VERSION",
        None,
        &fields! {
            "release" => env!("CARGO_PKG_VERSION"),
            "proto_major" => PROTO_MAJOR,
            "proto_minor" => PROTO_MINOR,
            "socket" => "web",
            "control" => control,
        },
    );
    l.trim_end().to_string()
}

/// Passes one request on; false when the WebSocket must end.
async fn request(
    ws: &mut WebSocket,
    web: &Web,
    grant: Grant,
    query: &mut Link,
    control: &mut Option<Link>,
    text: &str,
    stuck: Duration,
) -> bool {
    let text = text.trim_end_matches(['\r', '\n']);
    if text.trim().is_empty() {
        return true;
    }
    if text.contains('\n') {
        let e = ProtoError::new(Code::BadJson, "a WebSocket message is one request: one JSON object on one line");
        return send(ws, protocol::error_line(None, &e).trim_end().to_string(), stuck).await;
    }
    let parsed: Option<Value> = serde_json::from_str(text).ok();
    let cmd = parsed.as_ref().and_then(|v| v.get("cmd")).and_then(Value::as_str);
    let route = match cmd {
        Some(c) if web.tables.control.get(c).is_some() && web.tables.query.get(c).is_none() => match grant {
            Grant::Control => Route::Control,
            _ => Route::Refused(format!(
                "{c} is a control command: the web console runs it only with the daemon's token (enter it in the \
                 page, or open the URL `buyofu web-url` prints)"
            )),
        },
        _ => Route::Query,
    };
    match route {
        Route::Query => query.send(text, stuck).await,
        Route::Control => {
            if control.is_none() {
                match Link::open(web, Socket::Control).await {
                    Ok(l) => *control = Some(l),
                    Err(line) => {
                        // The reply is the connection's refusal (busy), given the request's id.
                        let id = parsed.as_ref().and_then(|v| v.get("id"));
                        let line = relabel(&line, id);
                        return send(ws, line, stuck).await;
                    }
                }
            }
            control.as_mut().expect("opened").send(text, stuck).await
        }
        Route::Refused(msg) => {
            let id = parsed.as_ref().and_then(|v| v.get("id"));
            let e = ProtoError::new(Code::Unauthorized, msg);
            send(ws, protocol::error_line(id, &e).trim_end().to_string(), stuck).await
        }
    }
}

/// An id-less error line given the request's id.
fn relabel(line: &str, id: Option<&Value>) -> String {
    match (serde_json::from_str::<Value>(line), id) {
        (Ok(Value::Object(mut m)), Some(id)) => {
            m.insert("id".into(), id.clone());
            Value::Object(m).to_string()
        }
        _ => line.trim_end().to_string(),
    }
}

async fn send(ws: &mut WebSocket, line: String, stuck: Duration) -> bool {
    matches!(tokio::time::timeout(stuck, ws.send(Message::Text(line.into()))).await, Ok(Ok(())))
}
