//! The simulated serial port: a pseudo-terminal pair and a stable symlink to it.
//!
//! The simulator keeps both ends open — the master, which it reads and writes as the
//! device, and the slave, so that the master never sees EIO while no host has the port
//! open — and points `--link PATH` at the slave. Unplugging drops both ends (the host's
//! reads fail, as with a pulled USB adapter); plugging in makes a new pair and repoints
//! the link atomically.

use serialport::{SerialPort, TTYPort};
use std::io;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// One plugged-in pseudo-terminal.
pub struct VirtualPort {
    master: TTYPort,
    /// Held open only so that the master does not read EIO between host connections.
    _slave: TTYPort,
    slave_path: PathBuf,
}

impl VirtualPort {
    /// Makes a new pty pair and points `link` (if given) at its slave.
    pub fn plug(link: Option<&Path>) -> io::Result<VirtualPort> {
        let (mut master, slave) = TTYPort::pair().map_err(io::Error::from)?;
        let slave_path = slave.name().map(PathBuf::from).ok_or_else(|| io::Error::other("pty slave has no name"))?;
        master.set_timeout(Duration::from_millis(1)).map_err(io::Error::from)?;
        if let Some(link) = link {
            repoint(link, &slave_path)?;
        }
        Ok(VirtualPort { master, _slave: slave, slave_path })
    }

    /// The slave's path (`/dev/pts/N`): what a host opens.
    pub fn slave_path(&self) -> &Path {
        &self.slave_path
    }

    pub fn master(&mut self) -> &mut TTYPort {
        &mut self.master
    }

    /// Sets how long a read of the master may wait for host bytes.
    pub fn set_read_timeout(&mut self, t: Duration) -> io::Result<()> {
        self.master.set_timeout(t).map_err(io::Error::from)
    }
}

/// Points the symlink `link` at `target`, replacing any old link atomically.
pub fn repoint(link: &Path, target: &Path) -> io::Result<()> {
    let tmp = link.with_extension(format!("tmp{}", std::process::id()));
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)?;
    std::fs::rename(&tmp, link)
}

/// Removes the symlink if it still exists.
pub fn unlink(link: &Path) {
    if std::fs::symlink_metadata(link).map(|m| m.file_type().is_symlink()).unwrap_or(false) {
        let _ = std::fs::remove_file(link);
    }
}
