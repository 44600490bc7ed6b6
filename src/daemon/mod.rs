//! `buyofud`: link → pipeline → store running continuously, with a control socket for
//! operators and a query socket for downstream programs (docs/PROTOCOL.md).
//!
//! Threads (DESIGN.md, Conventions): the link is a tokio task; its frames cross to the
//! pipeline thread ([`capture`]) through a bounded crossbeam channel; the pipeline thread
//! writes sled and publishes to watchers through a tokio broadcast channel; the sockets
//! are tokio tasks ([`server`]), whose handlers run on tokio's blocking pool.
//!
//! - [`config`]: the configuration file, `buyofu.toml`.
//! - [`protocol`]: JSON lines, `VERSION`, `ERROR` codes and the conversions of the
//!   library's errors into them, requests and their arguments.
//! - [`event`]: what crosses between the pipeline thread and the sockets (events,
//!   commands, the capture handle, shared state).
//! - [`capture`]: the pipeline thread; [`live`]: one take (an [`crate::ingest::Ingest`]);
//!   [`actors`]: calibrations.
//! - [`catalog`]: the search index and the motion-word dictionary, kept current.
//! - [`call`]: a handler's context and the command tables; [`control`] and [`query`]: the
//!   commands; [`search`]: the search commands; [`naming`]: naming stored frames;
//!   [`watch`]: pushed events; [`json`]: the objects' shapes.
//! - [`server`]: connections and command dispatch; [`sockets`]: run directory and socket
//!   files, modes and groups, stale and live sockets, socket activation; [`peer`]: the
//!   peer's credentials against the socket's group; [`dirs`]: the daemon's directories
//!   are its own; [`supervise`]: a dead pipeline thread or link ends the daemon.
//! - [`web`]: the browser console, its page and its WebSocket bridged onto [`server`].

pub mod actors;
pub mod calibration;
pub mod call;
pub mod capture;
pub mod catalog;
pub mod config;
pub mod control;
pub mod dirs;
pub mod event;
pub mod json;
pub mod live;
pub mod meter;
pub mod naming;
pub mod peer;
pub mod protocol;
pub mod query;
pub mod search;
pub mod server;
pub mod sockets;
pub mod supervise;
pub mod watch;
pub mod web;

use anyhow::Context;
use config::Config;
use std::path::PathBuf;
use std::sync::{Arc, RwLock};

/// Runs the daemon until SIGTERM or SIGINT; then closes the open take, flushes and
/// returns. Call before any other thread is started (socket activation reads and unsets
/// the environment).
pub fn run(config: Config) -> anyhow::Result<()> {
    config.validate()?;
    dirs::set_umask();
    let activated = sockets::take_activated()?;
    let gid = sockets::group_gid(&config.daemon.socket_group).context("daemon.socket_group")?;
    let control_gid = sockets::group_gid(&config.daemon.control_group).context("daemon.control_group")?;
    let model = config.standard_model()?;
    let sites = config.site_map()?;

    // The database first: its lock keeps a second daemon off it.
    let db = &config.daemon.db;
    dirs::prepare_db_dir(db)?;
    let opts = crate::store::StoreOptions { block_frames: config.capture.block_frames };
    let store = crate::store::Store::open_with(db, opts)?;
    for t in store.recovered() {
        tracing::warn!("take {t} was open when the daemon last stopped: it is now interrupted");
    }
    let mut pipeline = config.pipeline();
    match store.params()? {
        Some((p, r)) => {
            if (p.n, p.m) != (pipeline.n, pipeline.m) || pipeline.ranges.is_some_and(|cr| cr != r) {
                tracing::warn!(
                    "the database is keyed with n = {}, m = {} (and its ranges); the configuration's pipeline settings \
                     differ: the database's are used (change them with rekey)",
                    p.n,
                    p.m
                );
            }
            pipeline.n = p.n;
            pipeline.m = p.m;
            pipeline.ranges = Some(r);
        }
        None => store.set_params(pipeline.key_params()?, pipeline.ranges_or_default(&model))?,
    }

    // The sockets, before the device is touched: a refused start leaves it alone.
    let (control_l, query_l, mut bound) = listeners(&config, activated, control_gid, gid)?;
    let web = match console(&config, control_gid) {
        Ok(w) => w,
        Err(e) => {
            for p in &bound {
                let _ = std::fs::remove_file(p);
            }
            return Err(e);
        }
    };
    if let Some(w) = &web {
        bound.extend(w.files.iter().cloned());
    }

    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("buyofud")
        .enable_all()
        .build()
        .context("starting the tokio runtime")?;
    let d = &config.daemon;
    let gates = peer::Gates {
        control: Arc::new(peer::Gate::of(&d.control_group, control_gid)),
        query: Arc::new(peer::Gate::of(&d.socket_group, gid)),
    };
    let result = rt.block_on(serve(config, store, model, sites, pipeline, control_l, query_l, gates, web));
    // A handler still waiting (a calibrate) must not hold the exit up.
    rt.shutdown_timeout(std::time::Duration::from_secs(2));
    for p in bound {
        let _ = std::fs::remove_file(&p);
    }
    result
}

/// The two listeners, activated or bound; and the paths this process bound (removed at
/// exit).
fn listeners(
    config: &Config,
    activated: sockets::Activated,
    control_gid: Option<u32>,
    gid: Option<u32>,
) -> anyhow::Result<(std::os::unix::net::UnixListener, std::os::unix::net::UnixListener, Vec<PathBuf>)> {
    let mut bound = Vec::new();
    if activated.control.is_none() || activated.query.is_none() {
        sockets::prepare_run_dir(&config.daemon.run_dir, gid)?;
    }
    let mut take = |l: Option<std::os::unix::net::UnixListener>, path: PathBuf, gid| -> anyhow::Result<_> {
        match l {
            Some(l) => {
                tracing::info!("{}: socket-activated", path.display());
                Ok(l)
            }
            None => {
                let l = sockets::bind(&path, gid)?;
                bound.push(path);
                Ok(l)
            }
        }
    };
    let both = take(activated.control, config.control_socket(), control_gid)
        .and_then(|control| take(activated.query, config.query_socket(), gid).map(|query| (control, query)));
    match both {
        Ok((c, q)) => Ok((c, q, bound)),
        Err(e) => {
            for p in &bound {
                let _ = std::fs::remove_file(p);
            }
            Err(e)
        }
    }
}

/// The web console's listener and token, when `[web] listen` is set; the token's group is
/// the control socket's.
fn console(config: &Config, gid: Option<u32>) -> anyhow::Result<Option<web::Bound>> {
    let Some(addr) = config.web.addr()? else { return Ok(None) };
    Ok(Some(web::bind(addr, &config.daemon.run_dir, gid)?))
}

#[allow(clippy::too_many_arguments)]
async fn serve(
    config: Config,
    store: crate::store::Store,
    model: crate::standardize::StandardModel,
    sites: crate::site::SiteMap,
    pipeline: crate::pipeline::PipelineConfig,
    control_l: std::os::unix::net::UnixListener,
    query_l: std::os::unix::net::UnixListener,
    gates: peer::Gates,
    web: Option<web::Bound>,
) -> anyhow::Result<()> {
    use tokio::signal::unix::{signal, SignalKind};
    let mut term = signal(SignalKind::terminate()).context("installing the SIGTERM handler")?;
    let mut int = signal(SignalKind::interrupt()).context("installing the SIGINT handler")?;
    let to_tokio = |l: std::os::unix::net::UnixListener| -> anyhow::Result<tokio::net::UnixListener> {
        l.set_nonblocking(true)?;
        Ok(tokio::net::UnixListener::from_std(l)?)
    };
    let (control_l, query_l) = (to_tokio(control_l)?, to_tokio(query_l)?);

    // The index before the pipeline thread stores anything.
    let catalog = {
        let (store, threshold) = (store.clone(), config.search.threshold);
        tokio::task::spawn_blocking(move || catalog::Catalog::open(&store, threshold)).await??
    };
    let catalog = Arc::new(catalog);
    let (tx, rx) = crossbeam_channel::bounded(config.capture.queue);
    let (supervisor, mut deaths) = supervise::channel();
    let link = crate::link::spawn(config.link(), tx)?;
    let (events, _) = tokio::sync::broadcast::channel(config.watch.queue);
    let pipeline = Arc::new(RwLock::new(pipeline));
    let setup = capture::CaptureSetup {
        config: config.clone(),
        store: store.clone(),
        model,
        sites: sites.clone(),
        pipeline: pipeline.clone(),
        events: events.clone(),
        link: link.stats.clone(),
        catalog: catalog.clone(),
        supervisor,
    };
    let (capture, thread) = capture::spawn(setup, rx).context("starting the pipeline thread")?;
    let ctx = Arc::new(call::Ctx {
        config: config.clone(),
        store,
        model,
        sites,
        pipeline,
        capture: capture.clone(),
        link: link.stats.clone(),
        publisher: event::Publisher::new(events.clone(), catalog.clone()),
        events,
        catalog,
        gates,
    });
    let tables = Arc::new(server::Tables { control: control::commands(), query: query::commands() });
    let (stop_tx, stop_rx) = tokio::sync::watch::channel(false);
    let console = web.map(|w| {
        tracing::info!("web console on {} (the token is in {})", w.url(), w.files[0].display());
        tokio::spawn(web::serve(w, ctx.clone(), tables.clone(), stop_rx.clone()))
    });
    let servers = [
        tokio::spawn(server::serve(control_l, call::Socket::Control, ctx.clone(), tables.clone(), stop_rx.clone())),
        tokio::spawn(server::serve(query_l, call::Socket::Query, ctx.clone(), tables, stop_rx)),
    ];
    tracing::info!(
        "buyofud {} serving: control {}, query {}, database {}, tracker {} ({})",
        env!("CARGO_PKG_VERSION"),
        config.control_socket().display(),
        config.query_socket().display(),
        config.daemon.db.display(),
        config.tracker.port,
        config.tracker.protocol
    );
    sockets::notify("READY=1");
    let (why, death) = tokio::select! {
        _ = term.recv() => ("SIGTERM".to_string(), None),
        _ = int.recv() => ("SIGINT".to_string(), None),
        d = deaths.next() => (d.to_string(), Some(d)),
    };
    if death.is_some() {
        tracing::error!("{why}: closing the open take and stopping, with a failure status (for a restart)");
    } else {
        tracing::info!("{why}: closing the open take and stopping");
    }
    sockets::notify("STOPPING=1");
    capture.shared.stopping.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = stop_tx.send(true);
    for s in servers {
        let _ = s.await;
    }
    if let Some(c) = console {
        // Its WebSockets end with the connections behind them; a browser holding an idle
        // HTTP connection open does not hold the exit up.
        if tokio::time::timeout(std::time::Duration::from_secs(2), c).await.is_err() {
            tracing::debug!("web console: connections still open at exit");
        }
    }
    // The take is closed (every frame flushed) before the link lets go of the device.
    let c = capture.clone();
    let reply =
        tokio::task::spawn_blocking(move || c.call(event::Op::Shutdown, std::time::Duration::from_secs(30))).await;
    match reply {
        Ok(Ok(event::Done::TakeStopped(t))) => {
            tracing::info!("pipeline thread stopped: take {:?} closed", t.map(|t| t.take.0))
        }
        Ok(Ok(_)) => tracing::info!("pipeline thread stopped"),
        Ok(Err(e)) => tracing::error!("stopping the pipeline thread: {e}"),
        Err(e) => tracing::error!("stopping the pipeline thread: {e}"),
    }
    drop(ctx);
    drop(capture);
    let _ = tokio::task::spawn_blocking(move || thread.join()).await;
    let link_end = link.stop().await;
    match (death, link_end) {
        (None, Err(e)) => tracing::warn!("stopping the link: {e}"),
        (Some(d), end) => {
            let detail = end.err().map(|e| format!(": {e}")).unwrap_or_default();
            anyhow::bail!("{d}{detail}; the daemon stopped (exit status 1, so that systemd restarts it)");
        }
        (None, Ok(())) => {}
    }
    tracing::info!("stopped");
    Ok(())
}
