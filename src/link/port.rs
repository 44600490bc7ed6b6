//! The serial port as the drivers use it: async reads with timeouts, input flushes,
//! the RTS reset, and an optional raw byte log of everything received. It is the tokio
//! side of the start-up dialogues' [`Wire`].

use crate::rawlog::RawLogWriter;
pub use crate::tracker::wire::is_disconnect;
use crate::tracker::wire::Wire;
use crate::tracker::TrackerError;
use std::io;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio_serial::{SerialPort, SerialPortBuilderExt, SerialStream};

/// An open serial port.
pub struct Port {
    path: String,
    stream: SerialStream,
    log: Option<RawLogWriter>,
    /// Bytes read ahead of a caller (by `read_until`) and not yet handed out.
    pending: Vec<u8>,
}

impl Port {
    /// Opens `path` at `baud`, 8N1, no flow control, raw. Must run inside a tokio runtime.
    pub fn open(path: &str, baud: u32) -> Result<Port, TrackerError> {
        let stream = tokio_serial::new(path, baud)
            .data_bits(tokio_serial::DataBits::Eight)
            .parity(tokio_serial::Parity::None)
            .stop_bits(tokio_serial::StopBits::One)
            .flow_control(tokio_serial::FlowControl::None)
            .open_native_async()
            .map_err(|e| TrackerError::Open { port: path.to_string(), source: io::Error::from(e) })?;
        Ok(Port { path: path.to_string(), stream, log: None, pending: Vec::new() })
    }

    pub fn path(&self) -> &str {
        &self.path
    }

    /// Records every byte received from now on.
    pub fn set_log(&mut self, log: Option<RawLogWriter>) {
        self.log = log;
    }

    pub fn take_log(&mut self) -> Option<RawLogWriter> {
        self.log.take()
    }

    /// Writes all of `bytes`.
    pub async fn send(&mut self, bytes: &[u8]) -> Result<(), TrackerError> {
        self.stream.write_all(bytes).await.map_err(io_err)?;
        self.stream.flush().await.map_err(io_err)?;
        Ok(())
    }

    /// Reads whatever is available (at least one byte); `Ok(0)` never happens: a read of
    /// zero bytes is reported as a disconnect.
    pub async fn read_some(&mut self, buf: &mut [u8]) -> Result<usize, TrackerError> {
        if !self.pending.is_empty() {
            let n = self.pending.len().min(buf.len());
            buf[..n].copy_from_slice(&self.pending[..n]);
            self.pending.drain(..n);
            return Ok(n);
        }
        let n = self.stream.read(buf).await.map_err(io_err)?;
        if n == 0 {
            return Err(TrackerError::Disconnected("read of 0 bytes".into()));
        }
        if let Some(log) = &mut self.log {
            log.record(&buf[..n]);
        }
        Ok(n)
    }

    /// Reads exactly `n` bytes within `timeout`.
    pub async fn read_exact(&mut self, n: usize, timeout: Duration, what: &str) -> Result<Vec<u8>, TrackerError> {
        let mut out = Vec::with_capacity(n);
        let deadline = tokio::time::Instant::now() + timeout;
        let mut buf = [0u8; 256];
        while out.len() < n {
            let want = (n - out.len()).min(buf.len());
            match tokio::time::timeout_at(deadline, self.read_some(&mut buf[..want])).await {
                Ok(r) => out.extend_from_slice(&buf[..r?]),
                Err(_) => {
                    return Err(TrackerError::Timeout { what: format!("{what} ({} of {n} bytes)", out.len()), timeout })
                }
            }
        }
        Ok(out)
    }

    /// Reads until `delim` has been received (included in the result), at most `max` bytes,
    /// within `timeout`. Bytes after the delimiter stay for the next read.
    pub async fn read_until(
        &mut self,
        delim: &[u8],
        max: usize,
        timeout: Duration,
        what: &str,
    ) -> Result<Vec<u8>, TrackerError> {
        let mut out = Vec::new();
        let deadline = tokio::time::Instant::now() + timeout;
        let mut buf = [0u8; 256];
        loop {
            if let Some(pos) = find(&out, delim) {
                let rest = out.split_off(pos + delim.len());
                self.pending.splice(0..0, rest);
                return Ok(out);
            }
            if out.len() >= max {
                return Err(TrackerError::BadReply {
                    what: what.into(),
                    detail: format!("no terminator in {max} bytes"),
                });
            }
            match tokio::time::timeout_at(deadline, self.read_some(&mut buf)).await {
                Ok(r) => out.extend_from_slice(&buf[..r?]),
                Err(_) => return Err(TrackerError::Timeout { what: what.into(), timeout }),
            }
        }
    }

    /// Discards input until the line has been quiet for `quiet` (bounded by 20 × quiet
    /// so that a device that never stops streaming cannot hold us). Returns bytes dropped.
    pub async fn drain(&mut self, quiet: Duration) -> Result<usize, TrackerError> {
        let mut dropped = std::mem::take(&mut self.pending).len();
        let limit = tokio::time::Instant::now() + quiet * 20;
        let mut buf = [0u8; 512];
        loop {
            match tokio::time::timeout(quiet, self.read_some(&mut buf)).await {
                Ok(r) => dropped += r?,
                Err(_) => return Ok(dropped),
            }
            if tokio::time::Instant::now() >= limit {
                return Ok(dropped);
            }
        }
    }

    /// Flock reset: RTS high for `hold`, low, then `settle`. A pty has no RTS (ENOTTY):
    /// that is logged and the sequence goes on.
    pub async fn pulse_rts(&mut self, hold: Duration, settle: Duration) {
        if let Err(e) = self.stream.write_request_to_send(true) {
            tracing::debug!(port = %self.path, error = %e, "RTS not available; skipping hardware reset");
            return;
        }
        tokio::time::sleep(hold).await;
        let _ = self.stream.write_request_to_send(false);
        tokio::time::sleep(settle).await;
    }
}

impl Wire for Port {
    fn path(&self) -> &str {
        Port::path(self)
    }

    async fn send(&mut self, bytes: &[u8]) -> Result<(), TrackerError> {
        Port::send(self, bytes).await
    }

    async fn read_exact(&mut self, n: usize, timeout: Duration, what: &str) -> Result<Vec<u8>, TrackerError> {
        Port::read_exact(self, n, timeout, what).await
    }

    async fn read_until(
        &mut self,
        delim: &[u8],
        max: usize,
        timeout: Duration,
        what: &str,
    ) -> Result<Vec<u8>, TrackerError> {
        Port::read_until(self, delim, max, timeout, what).await
    }

    async fn drain(&mut self, quiet: Duration) -> Result<usize, TrackerError> {
        Port::drain(self, quiet).await
    }

    async fn pulse_rts(&mut self, hold: Duration, settle: Duration) {
        Port::pulse_rts(self, hold, settle).await
    }

    async fn sleep(&mut self, d: Duration) {
        tokio::time::sleep(d).await
    }
}

fn find(hay: &[u8], needle: &[u8]) -> Option<usize> {
    hay.windows(needle.len()).position(|w| w == needle)
}

fn io_err(e: io::Error) -> TrackerError {
    if is_disconnect(&e) {
        TrackerError::Disconnected(e.to_string())
    } else {
        TrackerError::Io(e)
    }
}
