//! The serial line as the start-up dialogues see it. The dialogues only send bytes, read
//! replies with deadlines and wait; the runtime that does this (the daemon's tokio port,
//! `buyofu::link::port::Port`) implements [`Wire`], so this crate needs no async runtime.

use super::TrackerError;
use std::future::Future;
use std::io;
use std::time::Duration;

/// A serial line to a device: what [`flock::startup`](super::flock::startup()) and
/// [`liberty::startup`](super::liberty::startup()) need of a port. Every future is `Send`,
/// so that a dialogue can run inside a spawned task.
pub trait Wire: Send {
    /// The port's path, for messages.
    fn path(&self) -> &str;

    /// Writes all of `bytes`.
    fn send(&mut self, bytes: &[u8]) -> impl Future<Output = Result<(), TrackerError>> + Send;

    /// Reads exactly `n` bytes within `timeout` ([`TrackerError::Timeout`] names `what`).
    fn read_exact(
        &mut self,
        n: usize,
        timeout: Duration,
        what: &str,
    ) -> impl Future<Output = Result<Vec<u8>, TrackerError>> + Send;

    /// Reads until `delim` has been received (included in the result), at most `max` bytes,
    /// within `timeout`. Bytes after the delimiter stay for the next read.
    fn read_until(
        &mut self,
        delim: &[u8],
        max: usize,
        timeout: Duration,
        what: &str,
    ) -> impl Future<Output = Result<Vec<u8>, TrackerError>> + Send;

    /// Discards input until the line has been quiet for `quiet`; returns the bytes dropped.
    fn drain(&mut self, quiet: Duration) -> impl Future<Output = Result<usize, TrackerError>> + Send;

    /// Flock reset: RTS high for `hold`, low, then `settle` (skipped where there is no RTS).
    fn pulse_rts(&mut self, hold: Duration, settle: Duration) -> impl Future<Output = ()> + Send;

    /// Waits `d` (the pauses a device needs between commands).
    fn sleep(&mut self, d: Duration) -> impl Future<Output = ()> + Send;
}

/// Whether an I/O error means the port is gone (unplugged adapter, closed pty).
pub fn is_disconnect(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::BrokenPipe
            | io::ErrorKind::NotFound
            | io::ErrorKind::UnexpectedEof
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
    ) || matches!(e.raw_os_error(), Some(libc::EIO) | Some(libc::ENXIO) | Some(libc::ENODEV) | Some(libc::EBADF))
}
