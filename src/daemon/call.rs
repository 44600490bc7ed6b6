//! What a command handler is given and how handlers are tabled: the context of the
//! daemon, one request's call, and the command table of a socket. The handlers
//! ([`super::control`], [`super::query`], [`super::search`], [`super::watch`]) build on this;
//! the server ([`super::server`]) builds on them.

use super::config::Config;
use super::event::{CaptureHandle, Event, Publisher};
use super::protocol::{CmdResult, Reply, Request};
use crate::link::LinkStats;
use crate::pipeline::PipelineConfig;
use crate::site::SiteMap;
use crate::standardize::StandardModel;
use crate::store::Store;
use std::collections::BTreeMap;
use std::sync::{Arc, RwLock};
use tokio::sync::broadcast;

/// Which socket a connection came in on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Socket {
    Control,
    Query,
}

impl Socket {
    pub fn name(self) -> &'static str {
        match self {
            Socket::Control => "control",
            Socket::Query => "query",
        }
    }
}

/// Everything a handler may use.
pub struct Ctx {
    pub config: Config,
    pub store: Store,
    pub model: StandardModel,
    pub sites: SiteMap,
    /// The pipeline settings in force (n and m change with `rekey`).
    pub pipeline: Arc<RwLock<PipelineConfig>>,
    pub capture: CaptureHandle,
    pub link: Arc<LinkStats>,
    pub events: broadcast::Sender<Event>,
    /// The search index and the motion-word dictionary.
    pub catalog: Arc<super::catalog::Catalog>,
    /// How motions stored here (named by range) become known, as the pipeline thread's do.
    pub publisher: Publisher,
    /// Who may use each socket.
    pub gates: super::peer::Gates,
}

impl Ctx {
    /// The pipeline settings in force.
    pub fn pipeline(&self) -> PipelineConfig {
        let mut p = self.pipeline.read().map(|c| c.clone()).unwrap_or_default();
        p.fps = self.config.tracker.fps as f32;
        p
    }
}

/// One request being handled.
pub struct Call<'a> {
    pub ctx: &'a Ctx,
    pub req: &'a Request,
    /// The peer's uid (SO_PEERCRED).
    pub uid: Option<u32>,
    pub(super) push: &'a (dyn Fn(Reply) + Sync),
}

impl Call<'_> {
    /// Sends an object before the reply (it carries the request's id too).
    pub fn push(&self, r: Reply) {
        (self.push)(r)
    }
}

/// A command's handler: runs on the blocking pool, returns the reply.
pub type Handler = fn(&Call<'_>) -> CmdResult;

/// The commands of one socket.
pub struct Commands {
    socket: Socket,
    table: BTreeMap<&'static str, Handler>,
}

impl Commands {
    pub fn new(socket: Socket) -> Commands {
        Commands { socket, table: BTreeMap::new() }
    }

    /// Adds (or replaces) a command.
    pub fn add(&mut self, name: &'static str, h: Handler) -> &mut Commands {
        self.table.insert(name, h);
        self
    }

    pub fn get(&self, name: &str) -> Option<Handler> {
        self.table.get(name).copied()
    }

    pub fn names(&self) -> impl Iterator<Item = &'static str> + '_ {
        self.table.keys().copied()
    }

    pub fn socket(&self) -> Socket {
        self.socket
    }
}
