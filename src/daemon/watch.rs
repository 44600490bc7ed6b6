//! `watch`: pushed `FRAME`, `MOTION` and `DEVICE` objects on a query connection.
//!
//! Each watcher has its own receiver on the pipeline thread's broadcast channel, which
//! holds `watch.queue` events. The pipeline thread never waits: a watcher that falls
//! behind skips the oldest events and is told `{"class":"LAG","dropped":N}`; one whose
//! socket takes nothing for `watch.stuck_ms` is disconnected by the connection's write
//! deadline (the server's `Out`). A watching connection's kernel send buffer is set
//! to `watch.send_buffer`, so that a stuck watcher is noticed soon.

use super::call::Ctx;
use super::event::Event;
use super::json::{self, Kind};
use super::protocol::{line, CmdResult, ProtoError, Reply, Request};
use crate::fields;
use crate::site::SiteMap;
use crate::time::rfc3339_ms;
use serde_json::Value;
use tokio::sync::broadcast::{self, error::RecvError};

/// One connection's subscription.
pub struct Watcher {
    rx: broadcast::Receiver<Event>,
    frames: Option<Kind>,
    motions: bool,
    /// Every `decimate`-th frame is sent.
    decimate: u64,
    count: u64,
    /// Events skipped so far (every LAG added up).
    pub dropped: u64,
}

impl Watcher {
    pub async fn recv(&mut self) -> Result<Event, RecvError> {
        self.rx.recv().await
    }

    /// Puts the line for `ev` into `out`: `Some(true)` when there is one to send,
    /// `Some(false)` when this watcher does not want the event, `None` when the channel
    /// closed (the daemon is stopping).
    pub fn render(&mut self, ev: Result<Event, RecvError>, sites: &SiteMap, out: &mut String) -> Option<bool> {
        match ev {
            Err(RecvError::Closed) => None,
            Err(RecvError::Lagged(n)) => {
                self.dropped += n;
                out.clear();
                out.push_str(&line("LAG", None, &fields! { "dropped" => n, "total_dropped" => self.dropped }));
                Some(true)
            }
            Ok(Event::Frame(f)) => {
                let Some(kind) = self.frames else { return Some(false) };
                self.count += 1;
                if (self.count - 1) % self.decimate != 0 {
                    return Some(false);
                }
                json::write_frame_line(out, &f, kind, sites);
                Some(true)
            }
            Ok(Event::Motion(m)) => {
                if !self.motions {
                    return Some(false);
                }
                out.clear();
                out.push_str(&line("MOTION", None, &fields! { "motion" => json::motion(&m) }));
                Some(true)
            }
            Ok(Event::Device { notice, ms }) => {
                let mut f = match serde_json::to_value(&notice) {
                    Ok(Value::Object(m)) => m,
                    _ => Default::default(),
                };
                f.insert("time".into(), Value::String(rfc3339_ms(ms)));
                out.clear();
                out.push_str(&line("DEVICE", None, &f));
                Some(true)
            }
        }
    }
}

/// `watch {frames?, motions?, decimate?}`: starts watching, or changes what is watched.
pub fn configure(req: &Request, watcher: &mut Option<Watcher>, ctx: &Ctx, fd: i32) -> CmdResult {
    req.allow(&["frames", "motions", "decimate"])?;
    let frames = match req.opt_choice("frames", &["raw", "standardized", "none"])? {
        None | Some("raw") => Some(Kind::Raw),
        Some("standardized") => Some(Kind::Standardized),
        Some(_) => None,
    };
    let motions = req.opt_bool("motions")?.unwrap_or(true);
    let decimate = req.opt_u64("decimate")?.unwrap_or(1);
    if decimate == 0 {
        return Err(ProtoError::bad_argument("watch: \"decimate\" must be at least 1 (every frame)"));
    }
    match watcher {
        Some(w) => {
            w.frames = frames;
            w.motions = motions;
            w.decimate = decimate;
            w.count = 0;
        }
        None => {
            set_send_buffer(fd, ctx.config.watch.send_buffer);
            *watcher = Some(Watcher { rx: ctx.events.subscribe(), frames, motions, decimate, count: 0, dropped: 0 });
        }
    }
    Ok(Reply::ack(
        "watch",
        fields! {
            "frames" => frames.map_or("none", Kind::name),
            "motions" => motions,
            "decimate" => decimate,
            "queue" => ctx.config.watch.queue,
        },
    ))
}

/// Sets a connection's kernel send buffer (`bytes` = 0: the system's default).
pub fn set_send_buffer(fd: i32, bytes: usize) {
    if bytes == 0 {
        return;
    }
    let v = bytes.min(i32::MAX as usize) as libc::c_int;
    // SAFETY: setsockopt on the connection's own descriptor with a c_int option value.
    let r = unsafe {
        libc::setsockopt(
            fd,
            libc::SOL_SOCKET,
            libc::SO_SNDBUF,
            &v as *const libc::c_int as *const libc::c_void,
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if r != 0 {
        tracing::debug!("SO_SNDBUF {bytes}: {}", std::io::Error::last_os_error());
    }
}
