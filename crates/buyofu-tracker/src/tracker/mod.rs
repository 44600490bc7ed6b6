//! Tracker drivers: the wire protocols of the devices, behind one interface.
//!
//! Each protocol module has both directions — decoding for the daemon, encoding for the
//! simulator — and a byte-at-a-time [`Lexer`] that assembles frames, resyncs after any
//! garbage and counts what it threw away (in the manner of gpsd's packet sniffer).

pub mod budget;
pub mod flock;
pub mod liberty;
pub mod wire;

use crate::frame::Frame;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;
use std::time::Duration;

/// The device protocols buyofu speaks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Ascension Flock of Birds, RS-232.
    Flock,
    /// Polhemus Liberty, binary output over RS-232.
    Liberty,
}

impl Protocol {
    pub fn name(self) -> &'static str {
        match self {
            Protocol::Flock => "flock",
            Protocol::Liberty => "liberty",
        }
    }
}

impl fmt::Display for Protocol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Protocol {
    type Err = TrackerError;
    fn from_str(s: &str) -> Result<Protocol, TrackerError> {
        match s {
            "flock" => Ok(Protocol::Flock),
            "liberty" => Ok(Protocol::Liberty),
            _ => Err(TrackerError::Config(format!("unknown protocol '{s}' (flock or liberty)"))),
        }
    }
}

/// How the host obtains frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    /// The host is the clock: one poll (Flock `B`, Liberty `P`) per frame period.
    #[default]
    Poll,
    /// The device streams at its own rate (Flock `@`, Liberty `C`).
    Stream,
}

impl FromStr for Mode {
    type Err = TrackerError;
    fn from_str(s: &str) -> Result<Mode, TrackerError> {
        match s {
            "poll" => Ok(Mode::Poll),
            "stream" => Ok(Mode::Stream),
            _ => Err(TrackerError::Config(format!("unknown mode '{s}' (poll or stream)"))),
        }
    }
}

/// What a lexer threw away, and why.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LexerStats {
    /// Bytes that belonged to no accepted record (garbage, resync, replies out of place).
    pub discarded_bytes: u64,
    /// Records that started but were rejected (bad phasing, bad header, bad address, …).
    pub rejected_records: u64,
    /// Samples with a position word at ±full scale.
    pub saturated_samples: u64,
    /// Frames emitted.
    pub frames: u64,
}

/// A byte-at-a-time frame assembler. It never panics on input: any byte sequence yields
/// frames, counted discards and counted rejects.
pub trait Lexer: Send {
    /// Feeds one received byte; returns a frame when this byte completes one. A frame whose
    /// record for some sensor was rejected or missing still comes out, that sample invalid.
    fn push(&mut self, byte: u8) -> Option<Frame>;

    /// Ends the frame in progress, if it has any sample (the link calls this when a poll's
    /// reply is overdue, so that a lost last record does not hold the frame back).
    fn finish_frame(&mut self) -> Option<Frame>;

    /// Discards any partial record and frame (after a reset or reconnect); counts the
    /// dropped bytes as discarded.
    fn reset(&mut self);

    fn stats(&self) -> LexerStats;
}

/// The waits of a device's start-up sequence. Real hardware needs the long ones; the
/// simulator answers at once, so tests use [`Waits::short`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Waits {
    /// RTS held high for a reset (Flock ~1 s).
    pub reset_hold: Duration,
    /// Settling time after reset (Flock ~2 s, Liberty ~10 s after ^Y).
    pub reset_settle: Duration,
    /// Wait after FBB auto-configuration (Flock ≥ 600 ms; drivers use 300 ms to 10 s).
    pub autoconfig: Duration,
    /// Pause after an ordinary command before the next.
    pub command: Duration,
    /// How long to wait for a reply to an examine or query.
    pub reply_timeout: Duration,
    /// Quiet interval that ends an input flush.
    pub flush_quiet: Duration,
}

impl Waits {
    /// The waits real devices need.
    pub fn real() -> Waits {
        Waits {
            reset_hold: Duration::from_millis(1000),
            reset_settle: Duration::from_millis(2000),
            autoconfig: Duration::from_millis(1000),
            command: Duration::from_millis(50),
            reply_timeout: Duration::from_millis(1000),
            flush_quiet: Duration::from_millis(100),
        }
    }

    /// Short waits for a simulator on a pty.
    pub fn short() -> Waits {
        Waits {
            reset_hold: Duration::from_millis(5),
            reset_settle: Duration::from_millis(5),
            autoconfig: Duration::from_millis(20),
            command: Duration::from_millis(0),
            reply_timeout: Duration::from_millis(500),
            flush_quiet: Duration::from_millis(20),
        }
    }
}

impl Default for Waits {
    fn default() -> Self {
        Waits::real()
    }
}

/// Errors of the tracker path.
#[derive(Debug, thiserror::Error)]
pub enum TrackerError {
    #[error("serial port {port}: {source}")]
    Open { port: String, source: std::io::Error },
    #[error("serial I/O: {0}")]
    Io(#[from] std::io::Error),
    #[error("the device disconnected ({0})")]
    Disconnected(String),
    #[error("no reply from the device to {what} within {timeout:?}")]
    Timeout { what: String, timeout: Duration },
    #[error("unexpected reply to {what}: {detail}")]
    BadReply { what: String, detail: String },
    #[error("configuration: {0}")]
    Config(String),
    #[error("{0}")]
    Budget(#[from] budget::BudgetError),
}

impl TrackerError {
    /// Whether this error means the port went away (reopen and retry) rather than the
    /// device misbehaving.
    pub fn is_disconnect(&self) -> bool {
        match self {
            TrackerError::Disconnected(_) | TrackerError::Open { .. } => true,
            TrackerError::Io(e) => wire::is_disconnect(e),
            _ => false,
        }
    }
}
