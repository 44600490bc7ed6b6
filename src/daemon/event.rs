//! What crosses between the pipeline thread and the sockets: the events it publishes, the
//! commands it takes (and the handle that sends them), and the state the sockets read
//! without asking it. At the bottom of the daemon's modules: the pipeline thread
//! ([`super::capture`]) and the socket handlers both build on it, neither on the other.

use super::protocol::{CmdResult, Code, ProtoError};
use crate::frame::Frame;
use crate::key::KeyParams;
use crate::link::DeviceNotice;
use crate::part::Part;
use crate::standardize::StdFrame;
use crate::store::{MotionRecord, TakeId};
use crossbeam_channel::Sender;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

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
    /// still to come, else its frames are written and the reply is `FLUSHED` ([`super::capture::FLUSHED`]).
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

pub(super) struct Cmd {
    pub(super) op: Op,
    pub(super) reply: Sender<CmdResult>,
}

/// The sockets' end of the pipeline thread.
#[derive(Clone)]
pub struct CaptureHandle {
    pub(super) tx: Sender<Cmd>,
    pub shared: Arc<Shared>,
}

impl CaptureHandle {
    /// Sends `op` and waits up to `timeout` for the reply (call from a blocking context).
    pub fn call(&self, op: Op, timeout: Duration) -> CmdResult {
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
