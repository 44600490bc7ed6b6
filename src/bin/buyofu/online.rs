//! The commands that talk to a running buyofud over its sockets (docs/PROTOCOL.md): the
//! operator's (control socket) and the downstream programmer's (query socket).

use crate::client::{req, Socket, SocketArgs};
use crate::show;
use buyofu::part::Part;
use clap::{Args, Subcommand};
use serde_json::{json, Value};
use std::process::ExitCode;

#[derive(Args)]
pub struct TakeArgs {
    #[command(subcommand)]
    cmd: TakeCmd,
    /// Print the daemon's reply as a JSON line.
    #[arg(long, global = true)]
    json: bool,
}

#[derive(Subcommand)]
enum TakeCmd {
    /// Open a take: from now on every frame is stored.
    Start {
        #[arg(long)]
        actor: String,
        #[arg(long)]
        label: Option<String>,
    },
    /// End the open take.
    Stop,
    /// Mark a take discarded: hidden from search, kept on disk until purged.
    Discard { take: u64 },
    /// Delete a discarded take for good.
    Purge { take: u64 },
}

#[derive(Args)]
pub struct MarkArgs {
    /// Only this part's motion ends here (default: all five).
    #[arg(long)]
    part: Option<Part>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
#[command(group(clap::ArgGroup::new("what").required(true).args(["motion", "take"])))]
pub struct NameArgs {
    /// The name: `Start Posture > End Posture`.
    name: String,
    /// Name (or rename) this basic motion.
    #[arg(long)]
    motion: Option<u64>,
    /// Supply frames [--from, --to) of this take as a named motion.
    #[arg(long, requires_all = ["from", "to"])]
    take: Option<u64>,
    #[arg(long, requires = "take")]
    part: Option<Part>,
    #[arg(long, requires = "take")]
    from: Option<u64>,
    #[arg(long, requires = "take")]
    to: Option<u64>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct CalibrateArgs {
    #[arg(long)]
    actor: String,
    #[arg(long)]
    json: bool,
}

/// Options of a command that only prints its reply.
#[derive(Args)]
pub struct PlainArgs {
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct MotionArgs {
    /// The motion's id.
    id: u64,
    /// With its frames: raw or standardized.
    #[arg(long)]
    frames: Option<FramesKind>,
    #[arg(long)]
    json: bool,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum FramesKind {
    Raw,
    Standardized,
}

impl FramesKind {
    fn name(self) -> &'static str {
        match self {
            FramesKind::Raw => "raw",
            FramesKind::Standardized => "standardized",
        }
    }
}

#[derive(Args)]
pub struct PollArgs {
    #[arg(long)]
    frames: Option<FramesKind>,
    #[arg(long)]
    json: bool,
}

#[derive(Args)]
pub struct WatchArgs {
    /// Frames to push: raw (default) or standardized.
    #[arg(long)]
    frames: Option<FramesKind>,
    /// Motions only: no frames, only MOTION objects (and DEVICE notices).
    #[arg(long)]
    motions: bool,
    /// Every K-th frame.
    #[arg(long, value_name = "K")]
    decimate: Option<u64>,
    /// Stop after this many objects.
    #[arg(long, value_name = "N")]
    count: Option<u64>,
    #[arg(long)]
    json: bool,
}

fn print_reply(v: &Value, json: bool) {
    show::emit(v, json, show::ack)
}

pub fn take(a: TakeArgs, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let r = match a.cmd {
        TakeCmd::Start { actor, label } => {
            req("take.start", &[("actor", Some(json!(actor))), ("label", label.map(Value::from))])
        }
        TakeCmd::Stop => req("take.stop", &[]),
        TakeCmd::Discard { take } => req("take.discard", &[("take", Some(json!(take)))]),
        TakeCmd::Purge { take } => req("take.purge", &[("take", Some(json!(take)))]),
    };
    let v = s.connect(Socket::Control)?.request(r)?;
    print_reply(&v, a.json);
    Ok(ExitCode::SUCCESS)
}

pub fn mark(a: MarkArgs, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let v = s.connect(Socket::Control)?.request(req("mark", &[("part", a.part.map(|p| json!(p.name())))]))?;
    print_reply(&v, a.json);
    Ok(ExitCode::SUCCESS)
}

pub fn name(a: NameArgs, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let r = match (a.motion, a.take) {
        (Some(m), _) => req("name", &[("motion", Some(json!(m))), ("name", Some(json!(a.name)))]),
        (None, Some(t)) => req(
            "name",
            &[
                ("take", Some(json!(t))),
                ("part", a.part.map(|p| json!(p.name()))),
                ("from", a.from.map(Value::from)),
                ("to", a.to.map(Value::from)),
                ("name", Some(json!(a.name))),
            ],
        ),
        (None, None) => anyhow::bail!("name: give --motion ID, or --take T --from F --to T"),
    };
    let v = s.connect(Socket::Control)?.request(r)?;
    print_reply(&v, a.json);
    Ok(ExitCode::SUCCESS)
}

pub fn calibrate(a: CalibrateArgs, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    eprintln!("calibrating {}: stand still, arms straight down …", a.actor);
    let v = s.connect(Socket::Control)?.request(req("calibrate", &[("actor", Some(json!(a.actor)))]))?;
    print_reply(&v, a.json);
    Ok(ExitCode::SUCCESS)
}

/// A command without arguments whose reply is printed by `human`.
pub fn simple(cmd: &str, socket: Socket, a: PlainArgs, s: &SocketArgs, human: fn(&Value)) -> anyhow::Result<ExitCode> {
    let v = s.connect(socket)?.request(req(cmd, &[]))?;
    show::emit(&v, a.json, human);
    Ok(ExitCode::SUCCESS)
}

/// `rekey` over the control socket, its `PROGRESS` objects shown as they come.
pub fn rekey(n: usize, m: u8, json: bool, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let r = req("rekey", &[("n", Some(json!(n))), ("m", Some(json!(m)))]);
    let v = s.connect(Socket::Control)?.request_with(r, |p| if json { println!("{p}") } else { show::progress(p) })?;
    print_reply(&v, json);
    Ok(ExitCode::SUCCESS)
}

pub fn dictionary_rebuild(json: bool, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let v = s.connect(Socket::Control)?.request_with(req("dictionary.rebuild", &[]), show::progress)?;
    print_reply(&v, json);
    Ok(ExitCode::SUCCESS)
}

/// The filters of `motions`.
pub struct MotionsQuery {
    pub take: Option<u64>,
    pub name: Option<String>,
    pub part: Option<Part>,
    pub limit: Option<usize>,
    pub json: bool,
}

/// Largest page the daemon gives.
const PAGE: usize = 1000;

/// `motions`, following the `next` cursor until `limit` motions or the last page.
pub fn motions(q: MotionsQuery, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let mut c = s.connect(Socket::Query)?;
    let mut all = Vec::new();
    let mut cursor: Option<Value> = None;
    loop {
        let want = q.limit.map_or(PAGE, |l| (l - all.len()).min(PAGE));
        let r = req(
            "motions",
            &[
                ("take", q.take.map(Value::from)),
                ("name", q.name.clone().map(Value::from)),
                ("part", q.part.map(|p| json!(p.name()))),
                ("cursor", cursor.take()),
                ("limit", Some(json!(want))),
            ],
        );
        let v = c.request(r)?;
        let page = v["motions"].as_array().cloned().unwrap_or_default();
        for m in page {
            if q.json {
                println!("{m}");
            }
            all.push(m);
        }
        let done = q.limit.is_some_and(|l| all.len() >= l);
        match v.get("next").filter(|n| !n.is_null()) {
            Some(n) if !done => cursor = Some(n.clone()),
            _ => break,
        }
    }
    if !q.json {
        show::motions(&all);
        eprintln!("{} basic motions", all.len());
    }
    Ok(ExitCode::SUCCESS)
}

pub fn motion(a: MotionArgs, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let r = req("motion", &[("motion", Some(json!(a.id))), ("frames", a.frames.map(|f| json!(f.name())))]);
    let v = s.connect(Socket::Query)?.request(r)?;
    show::emit(&v, a.json, show::motion);
    Ok(ExitCode::SUCCESS)
}

pub fn poll(a: PollArgs, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let v = s.connect(Socket::Query)?.request(req("poll", &[("frames", a.frames.map(|f| json!(f.name())))]))?;
    show::emit(&v, a.json, show::poll);
    Ok(ExitCode::SUCCESS)
}

/// `watch`: prints what the daemon pushes until `--count` objects (or for ever).
pub fn watch(a: WatchArgs, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let frames = if a.motions { Some("none") } else { a.frames.map(FramesKind::name) };
    let r = req(
        "watch",
        &[
            ("frames", frames.map(Value::from)),
            ("motions", Some(json!(true))),
            ("decimate", a.decimate.map(Value::from)),
        ],
    );
    let mut c = s.connect(Socket::Query)?;
    let seen = std::cell::Cell::new(0u64);
    let limit = a.count.unwrap_or(u64::MAX);
    let print = |v: &Value| {
        if seen.get() < limit {
            show::emit(v, a.json, show::pushed);
            seen.set(seen.get() + 1);
        }
    };
    c.request_with(r, print)?;
    while seen.get() < limit {
        match c.line()? {
            Some(v) => print(&v),
            None => anyhow::bail!("buyofud closed the connection (a watcher that stops reading is disconnected)"),
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// What to search for: a name, a motion's key, or a key given.
pub struct SearchQuery {
    pub name: Option<String>,
    pub like: Option<u64>,
    pub key: Option<String>,
    /// The take a `ranges` search looks in.
    pub take: Option<u64>,
    /// A part name or `body`.
    pub part: Option<String>,
    pub mode: Option<String>,
    pub limit: Option<usize>,
    pub json: bool,
}

impl SearchQuery {
    /// The request for the query socket.
    pub fn request(&self) -> anyhow::Result<Value> {
        let common = |v: &mut Value| {
            if let Some(p) = &self.part {
                v["part"] = json!(p);
            }
            if let Some(m) = &self.mode {
                v["mode"] = json!(m);
            }
            if let Some(l) = self.limit {
                v["limit"] = json!(l);
            }
            if let Some(t) = self.take {
                v["take"] = json!(t);
            }
        };
        let mut v = match (&self.name, self.like, &self.key) {
            (Some(n), None, None) => json!({"cmd": "search", "name": n}),
            (None, Some(id), None) => json!({"cmd": "search.like", "motion": id}),
            (None, None, Some(k)) => {
                anyhow::ensure!(self.part.is_some(), "search --key needs --part: a key is one part's");
                json!({"cmd": "search.key", "key": k})
            }
            _ => anyhow::bail!("search: give one of NAME, --like ID or --key KEY"),
        };
        common(&mut v);
        Ok(v)
    }
}

pub fn search(q: SearchQuery, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let v = s.connect(Socket::Query)?.request(q.request()?)?;
    show::emit(&v, q.json, show::search);
    Ok(ExitCode::SUCCESS)
}

/// [`search`], then every hit exported into `dir` through the daemon (on the same
/// connection), as the offline `search --db … --export` writes them.
pub fn search_export(
    q: SearchQuery,
    s: &SocketArgs,
    dir: &std::path::Path,
    format: buyofu::export::Format,
    kind: buyofu::export::FrameKind,
) -> anyhow::Result<ExitCode> {
    let mut c = s.connect(Socket::Query)?;
    let v = c.request(q.request()?)?;
    show::emit(&v, q.json, show::search);
    let files = crate::export::hits(&mut crate::export::Source::Online(c), &v, dir, format, kind)?;
    eprintln!("exported {} hits into {}", files.len(), dir.display());
    Ok(ExitCode::SUCCESS)
}

pub fn dictionary(part: Option<Part>, json: bool, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let v = s.connect(Socket::Query)?.request(req("dictionary", &[("part", part.map(|p| json!(p.name())))]))?;
    show::emit(&v, json, show::dictionary);
    Ok(ExitCode::SUCCESS)
}

pub fn words(json: bool, s: &SocketArgs) -> anyhow::Result<ExitCode> {
    let v = s.connect(Socket::Query)?.request(req("words", &[]))?;
    show::emit(&v, json, show::words);
    Ok(ExitCode::SUCCESS)
}
