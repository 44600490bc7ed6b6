//! What crosses between the pipeline thread and the sockets: the events it publishes, the
//! commands it takes (and the handle that sends them), and the state the sockets read
//! without asking it. At the bottom of the daemon's modules: the pipeline thread
//! ([`super::capture`]) and the socket handlers both build on it, neither on the other.

use super::catalog::Catalog;
use super::protocol::{Code, ProtoError};
use crate::frame::Frame;
use crate::key::KeyParams;
use crate::link::DeviceNotice;
use crate::part::Part;
use crate::segment::BoundaryMode;
use crate::standardize::{Calibration, StdFrame};
use crate::store::{MotionId, MotionRecord, TakeId, TakeState};
use crossbeam_channel::Sender;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::broadcast;

/// A frame as watchers and `poll` see it.
#[derive(Clone, Copy, Debug)]
pub struct LiveFrame {
    /// The take it was stored in, and its seq there (none between takes).
    pub take: Option<(TakeId, u64)>,
    /// UTC ms when the pipeline thread took it.
    pub ms: i64,
    pub frame: Frame,
    /// Standardized with the take's calibration (or, between takes, with the calibration
    /// of the actor last calibrated or recorded); none without one.
    pub std: Option<StdFrame>,
}

/// What the pipeline thread publishes.
#[derive(Clone, Debug)]
#[allow(clippy::large_enum_variant)]
pub enum Event {
    Frame(LiveFrame),
    Motion(Arc<MotionRecord>),
    Device { notice: DeviceNotice, ms: i64 },
}

/// State the sockets read without asking the pipeline thread.
#[derive(Debug, Default)]
pub struct Shared {
    pub(super) latest: Mutex<Option<LiveFrame>>,
    /// Id of the open take; 0: none.
    pub(super) open_take: AtomicU64,
    /// Frames per second measured over the last second, ×1000.
    pub(super) rate_milli: AtomicU64,
    /// Monotonic ns of the last frame.
    pub(super) last_frame_ns: AtomicU64,
    pub stopping: AtomicBool,
}

impl Shared {
    pub fn latest(&self) -> Option<LiveFrame> {
        self.latest.lock().map(|l| *l).unwrap_or(None)
    }

    pub fn open_take(&self) -> Option<TakeId> {
        match self.open_take.load(Ordering::Acquire) {
            0 => None,
            id => Some(TakeId(id)),
        }
    }

    /// The measured frame rate (0 when no frame came for two seconds).
    pub fn frame_rate(&self) -> f64 {
        let last = self.last_frame_ns.load(Ordering::Relaxed);
        if last == 0 || crate::frame::monotonic_ns().saturating_sub(last) > 2_000_000_000 {
            return 0.0;
        }
        self.rate_milli.load(Ordering::Relaxed) as f64 / 1000.0
    }
}

/// What the control socket asks of the pipeline thread.
#[derive(Debug)]
pub enum Op {
    TakeStart {
        actor: String,
        label: Option<String>,
        uid: Option<u32>,
    },
    TakeStop,
    /// Discard a take that is (or was, a moment ago) the open one.
    Discard {
        take: TakeId,
    },
    Mark {
        part: Option<Part>,
    },
    /// Name frames `[from, to)` of the open take: supplied to its pipeline when frames are
    /// still to come ([`Done::NamePending`]), else its frames are written
    /// ([`Done::RangeStored`]: the handler cuts the range from the store).
    NameRange {
        take: TakeId,
        part: Option<Part>,
        from: u64,
        to: u64,
        name: String,
        uid: Option<u32>,
    },
    Calibrate {
        actor: String,
        uid: Option<u32>,
    },
    Status,
    Flush,
    /// Re-keying may start only with no take open; takes cannot start while it runs.
    BeginRekey,
    EndRekey {
        params: Option<KeyParams>,
    },
    /// Close the open take and stop.
    Shutdown,
}

/// What the pipeline thread answers, typed: the socket handlers render it to JSON
/// ([`super::control`]), so nothing on the real-time thread builds protocol objects.
#[derive(Debug)]
pub enum Done {
    /// Done, nothing to report (the re-keying gate).
    Ack,
    TakeStarted(TakeStarted),
    /// The take closed (`None`: none was open).
    TakeStopped(Option<TakeStopped>),
    Discarded {
        take: TakeId,
        state: TakeState,
        frames: u64,
    },
    Marked {
        take: TakeId,
        seq: u64,
        part: Option<Part>,
        motions: Vec<MotionId>,
    },
    /// A named range with frames still to come: cut when its last frame arrives.
    NamePending {
        take: TakeId,
        part: Option<Part>,
        from: u64,
        to: u64,
        name: String,
    },
    /// Every frame of a named range is stored: cut it from the store.
    RangeStored,
    Calibrated(Calibrated),
    Status(Box<Status>),
    Flushed {
        take: Option<TakeId>,
        frames: u64,
    },
}

/// The pipeline thread's answer to one command.
pub type Answer = Result<Done, ProtoError>;

#[derive(Debug)]
pub struct TakeStarted {
    pub take: TakeId,
    pub actor: String,
    pub label: Option<String>,
    pub started_ms: i64,
    pub calibrated: bool,
    pub connected: bool,
}

#[derive(Debug)]
pub struct TakeStopped {
    pub take: TakeId,
    pub state: TakeState,
    pub frames: u64,
    pub motions: u64,
    pub gaps: usize,
    pub stopped_ms: Option<i64>,
    /// Named ranges that waited for frames the take never got: (from, to, name).
    pub unnamed: Vec<(u64, u64, String)>,
}

#[derive(Debug)]
pub struct Calibrated {
    pub actor: String,
    pub ms: i64,
    pub calibration: Calibration,
    /// When it was asked for.
    pub since_ms: i64,
    /// The open take of that actor, which starts cutting at this seq.
    pub cutting: Option<(TakeId, u64)>,
}

/// What `status` reports of the pipeline thread.
#[derive(Debug)]
pub struct Status {
    pub take: Option<TakeStatus>,
    pub calibrating: Option<CalibratingStatus>,
    /// Actor, UTC ms of the calibration, who calibrated.
    pub actors: Vec<(String, i64, Option<u32>)>,
    pub rekeying: bool,
    pub frames_seen: u64,
    pub n: usize,
    pub m: u8,
    pub boundaries: BoundaryMode,
    pub uptime_s: u64,
    pub last_error: Option<String>,
}

#[derive(Debug)]
pub struct TakeStatus {
    pub id: TakeId,
    pub actor: String,
    pub label: Option<String>,
    pub uid: Option<u32>,
    pub started_ms: i64,
    pub frames: u64,
    pub motions: u64,
    pub gaps: u64,
    /// The seq from which motions are cut (None: the actor is not calibrated).
    pub cut_from: Option<u64>,
}

#[derive(Debug)]
pub struct CalibratingStatus {
    pub actor: String,
    pub since_ms: i64,
    /// Why the last full window was refused.
    pub last: String,
}

/// The one way a stored motion becomes known: the search catalog first (it never makes
/// the caller wait), then watchers. The pipeline thread and `name` both publish through it.
#[derive(Clone)]
pub struct Publisher {
    events: broadcast::Sender<Event>,
    catalog: Arc<Catalog>,
}

impl Publisher {
    pub fn new(events: broadcast::Sender<Event>, catalog: Arc<Catalog>) -> Publisher {
        Publisher { events, catalog }
    }

    /// Publishes (and drains) motions just stored.
    pub fn motions(&self, stored: &mut Vec<MotionRecord>) {
        if stored.is_empty() {
            return;
        }
        self.catalog.committed(stored);
        for m in stored.drain(..) {
            if self.events.receiver_count() > 0 {
                let _ = self.events.send(Event::Motion(Arc::new(m)));
            }
        }
    }
}

pub(super) struct Cmd {
    pub(super) op: Op,
    pub(super) reply: Sender<Answer>,
}

/// The sockets' end of the pipeline thread.
#[derive(Clone)]
pub struct CaptureHandle {
    pub(super) tx: Sender<Cmd>,
    pub shared: Arc<Shared>,
}

impl CaptureHandle {
    /// Sends `op` and waits up to `timeout` for the reply (call from a blocking context).
    pub fn call(&self, op: Op, timeout: Duration) -> Answer {
        if self.shared.stopping.load(Ordering::Relaxed) && !matches!(op, Op::Shutdown) {
            return Err(ProtoError::new(Code::ShuttingDown, "the daemon is stopping"));
        }
        let (reply, rx) = crossbeam_channel::bounded(1);
        self.tx.try_send(Cmd { op, reply }).map_err(|e| match e {
            crossbeam_channel::TrySendError::Full(_) => {
                ProtoError::new(Code::Busy, "the pipeline thread has too many commands queued; try again")
            }
            crossbeam_channel::TrySendError::Disconnected(_) => {
                ProtoError::new(Code::ShuttingDown, "the pipeline thread has stopped")
            }
        })?;
        rx.recv_timeout(timeout).unwrap_or_else(|e| match e {
            crossbeam_channel::RecvTimeoutError::Timeout => {
                Err(ProtoError::new(Code::Timeout, format!("the pipeline thread did not answer within {timeout:?}")))
            }
            crossbeam_channel::RecvTimeoutError::Disconnected => {
                Err(ProtoError::new(Code::ShuttingDown, "the pipeline thread has stopped"))
            }
        })
    }

    /// The ordinary timeout of a command.
    pub const TIMEOUT: Duration = Duration::from_secs(10);
}
