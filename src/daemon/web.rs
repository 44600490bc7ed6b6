//! The browser console: HTTP and a WebSocket (`/ws`) on the daemon's own runtime, off
//! unless `[web] listen` is set (or `buyofud --web ADDR`).
//!
//! The page ([`assets`]) is embedded in the binary, nothing is fetched at run time (a
//! rig's machine is often offline). The WebSocket speaks the sockets' protocol: each of
//! its connections is bridged ([`bridge`]) onto socket-pair connections served by the
//! sockets' own loop ([`super::server`]), so that the page has no semantics of its own.
//! Control commands need the token ([`access`]); `Host` and `Origin` are checked on every
//! request, and every response carries a Content-Security-Policy.

pub mod access;
pub mod assets;
pub mod bridge;

use super::call::Ctx;
use super::server::Tables;
use axum::extract::ws::WebSocketUpgrade;
use axum::extract::{Query, Request, State};
use axum::http::{header, HeaderMap, StatusCode};
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::serve::ListenerExt;
use axum::Router;
use std::collections::HashMap;
use std::net::SocketAddr;
use std::os::fd::AsRawFd;
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicUsize;
use std::sync::Arc;
use tokio::sync::watch;

/// The token file in the run directory.
pub const TOKEN_FILE: &str = "web-token";
/// The console's base URL (without the token), for `buyofu web-url`.
pub const URL_FILE: &str = "web-url";

#[derive(Debug, thiserror::Error)]
pub enum WebError {
    #[error("web console: cannot listen on {addr}: {source}")]
    Bind { addr: SocketAddr, source: std::io::Error },
    #[error("web console: {path}: {source}")]
    File { path: PathBuf, source: std::io::Error },
}

/// The console's listener, bound before the device is touched, and its token.
pub struct Bound {
    listener: std::net::TcpListener,
    pub addr: SocketAddr,
    pub token: access::Token,
    /// The files written into the run directory (removed at exit).
    pub files: Vec<PathBuf>,
}

impl Bound {
    /// The URL a browser on this machine opens (an unspecified address becomes loopback).
    pub fn url(&self) -> String {
        base_url(self.addr)
    }
}

/// `http://ADDR/`, with `0.0.0.0` and `::` shown as loopback (reachable from here).
pub fn base_url(addr: SocketAddr) -> String {
    let mut a = addr;
    if a.ip().is_unspecified() {
        a.set_ip(if a.is_ipv4() { std::net::Ipv4Addr::LOCALHOST.into() } else { std::net::Ipv6Addr::LOCALHOST.into() });
    }
    format!("http://{a}/")
}

/// Binds `addr` and writes `web-token` (mode 0640, group `gid`) and `web-url` into
/// `run_dir`.
pub fn bind(addr: SocketAddr, run_dir: &Path, gid: Option<u32>) -> Result<Bound, WebError> {
    let listener = std::net::TcpListener::bind(addr).map_err(|source| WebError::Bind { addr, source })?;
    let addr = listener.local_addr().map_err(|source| WebError::Bind { addr, source })?;
    let token = access::Token::generate();
    let mut bound = Bound { listener, addr, token, files: Vec::new() };
    let file = |name: &str| run_dir.join(name);
    let token_path = file(TOKEN_FILE);
    bound.token.write(&token_path, gid).map_err(|source| WebError::File { path: token_path.clone(), source })?;
    bound.files.push(token_path);
    let url_path = file(URL_FILE);
    std::fs::write(&url_path, format!("{}\n", bound.url()))
        .map_err(|source| WebError::File { path: url_path.clone(), source })?;
    bound.files.push(url_path);
    Ok(bound)
}

/// What the console's handlers share.
pub struct Web {
    pub ctx: Arc<Ctx>,
    pub tables: Arc<Tables>,
    pub shutdown: watch::Receiver<bool>,
    token: access::Token,
    hosts: Vec<String>,
    /// Connections of the console to each socket's loop, counted against `max_clients`.
    clients: [Arc<AtomicUsize>; 2],
}

/// Serves the console until `shutdown` turns true.
pub async fn serve(bound: Bound, ctx: Arc<Ctx>, tables: Arc<Tables>, shutdown: watch::Receiver<bool>) {
    let hosts = ctx.config.web.hosts.clone();
    let web = Arc::new(Web {
        ctx,
        tables,
        shutdown: shutdown.clone(),
        token: bound.token,
        hosts,
        clients: Default::default(),
    });
    let listener =
        match bound.listener.set_nonblocking(true).and_then(|()| tokio::net::TcpListener::from_std(bound.listener)) {
            Ok(l) => l,
            Err(e) => {
                tracing::error!("web console: {e}");
                return;
            }
        };
    // Frames go out as they come (no Nagle delay); a small send buffer, as for a socket's
    // watcher, so that a browser that takes nothing is noticed soon.
    let send_buffer = web.ctx.config.watch.send_buffer;
    let listener = listener.tap_io(move |tcp| {
        let _ = tcp.set_nodelay(true);
        super::watch::set_send_buffer(tcp.as_raw_fd(), send_buffer);
    });
    let app = Router::new()
        .route("/", get(|| async { assets::page(assets::INDEX) }))
        .route("/app.js", get(|| async { assets::page(assets::APP_JS) }))
        .route("/style.css", get(|| async { assets::page(assets::STYLE) }))
        .route("/favicon.svg", get(|| async { assets::page(assets::ICON) }))
        .route("/ws", get(websocket))
        .fallback(|| async { (StatusCode::NOT_FOUND, "no such page on the buyofu console\n") })
        .layer(middleware::from_fn_with_state(web.clone(), guard))
        .with_state(web);
    let mut stop = shutdown;
    let r = axum::serve(listener, app)
        .with_graceful_shutdown(async move {
            let _ = stop.changed().await;
        })
        .await;
    if let Err(e) = r {
        tracing::error!("web console: {e}");
    }
}

/// Refuses a `Host` of another site; adds the security headers to every response.
async fn guard(State(web): State<Arc<Web>>, req: Request, next: Next) -> Response {
    let host = req.headers().get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
    let mut resp = if access::host_allowed(host, &web.hosts) {
        next.run(req).await
    } else {
        tracing::info!("web console: refused a request for host {host:?} (not localhost, an IP address or web.hosts)");
        (StatusCode::FORBIDDEN, format!("host {host:?} is not this console's: add it to [web] hosts\n")).into_response()
    };
    assets::secure(resp.headers_mut());
    resp
}

/// `/ws`: the upgrade, if the `Origin` is the page's own; `?token=` grants control.
async fn websocket(
    State(web): State<Arc<Web>>,
    headers: HeaderMap,
    Query(q): Query<HashMap<String, String>>,
    up: WebSocketUpgrade,
) -> Response {
    let host = headers.get(header::HOST).and_then(|h| h.to_str().ok()).unwrap_or("");
    let origin = headers.get(header::ORIGIN).map(|o| o.to_str().unwrap_or("?"));
    if !access::origin_allowed(origin, host) {
        tracing::info!("web console: refused a WebSocket from origin {origin:?} (the page is http://{host})");
        return (StatusCode::FORBIDDEN, "a WebSocket from another origin is refused\n").into_response();
    }
    let grant = match q.get("token").map(String::as_str) {
        None | Some("") => bridge::Grant::Query,
        Some(t) if web.token.matches(t) => bridge::Grant::Control,
        Some(_) => bridge::Grant::WrongToken,
    };
    let max = super::protocol::MAX_LINE + 2;
    up.max_message_size(max).max_frame_size(max).on_upgrade(move |ws| bridge::run(ws, web, grant))
}
