//! The sockets on disk: the run directory (mode 0751, the daemon's own: see
//! [`super::dirs`]), the socket files (mode 0660, each with its group from the
//! configuration), a stale socket from a crash replaced and a live daemon on the path
//! refused; or, under systemd, sockets handed over by socket activation (`LISTEN_PID`,
//! `LISTEN_FDS`, `LISTEN_FDNAMES` with the names `control` and `query`). The file system
//! decides first who may connect (the owner and the socket's group); [`super::peer`]
//! checks the peer's credentials again.

use std::ffi::CString;
use std::io;
use std::os::fd::{FromRawFd, RawFd};
use std::os::unix::fs::{FileTypeExt, PermissionsExt};
use std::os::unix::net::{UnixDatagram, UnixListener, UnixStream};
use std::path::{Path, PathBuf};

/// Socket file mode: owner and group read and write (connecting needs write).
pub const SOCKET_MODE: u32 = 0o660;
/// Run directory mode: owner all, group enter and list, others enter only. The two sockets
/// have different groups, so both must reach them; their own modes decide who connects.
pub const RUN_DIR_MODE: u32 = 0o751;
/// The first descriptor systemd passes.
const SD_LISTEN_FDS_START: RawFd = 3;

#[derive(Debug, thiserror::Error)]
pub enum SocketError {
    #[error("{path}: a buyofud is already serving on this socket (it answered a connection); stop it first, or use another run directory")]
    Live { path: PathBuf },
    #[error("{path} exists and is not a socket: not touching it")]
    NotSocket { path: PathBuf },
    #[error(transparent)]
    Dir(#[from] super::dirs::DirError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error("group {0:?} does not exist: create it (see config/buyofu.sysusers) or set it to \"\" for the daemon's own group")]
    NoGroup(String),
    #[error("socket activation: {0}")]
    Activation(String),
}

fn io_err(path: &Path) -> impl FnOnce(io::Error) -> SocketError + '_ {
    move |source| SocketError::Io { path: path.to_path_buf(), source }
}

/// The gid of a group name (or number); `None` for the empty name (the daemon's own).
pub fn group_gid(name: &str) -> Result<Option<u32>, SocketError> {
    let name = name.trim();
    if name.is_empty() {
        return Ok(None);
    }
    if let Ok(gid) = name.parse::<u32>() {
        return Ok(Some(gid));
    }
    let c = CString::new(name).map_err(|_| SocketError::NoGroup(name.into()))?;
    let mut grp: libc::group = unsafe { std::mem::zeroed() };
    let mut buf = vec![0 as libc::c_char; 16 * 1024];
    let mut result: *mut libc::group = std::ptr::null_mut();
    // SAFETY: getgrnam_r with buffers we own; the result points into them.
    let r = unsafe { libc::getgrnam_r(c.as_ptr(), &mut grp, buf.as_mut_ptr(), buf.len(), &mut result) };
    if r != 0 || result.is_null() {
        return Err(SocketError::NoGroup(name.into()));
    }
    Ok(Some(grp.gr_gid))
}

fn chown(path: &Path, gid: Option<u32>) -> io::Result<()> {
    match gid {
        Some(g) => std::os::unix::fs::chown(path, None, Some(g)),
        None => Ok(()),
    }
}

/// Creates the run directory (mode 0751, group `gid`), or brings one of ours to that
/// mode. One that belongs to another user, or that others may write in (like /tmp), is
/// refused: the sockets need a directory only the daemon controls.
pub fn prepare_run_dir(dir: &Path, gid: Option<u32>) -> Result<(), SocketError> {
    match std::fs::symlink_metadata(dir) {
        Ok(md) => super::dirs::check_own("run directory", dir, &md)?,
        Err(e) if e.kind() == io::ErrorKind::NotFound => {
            std::fs::create_dir_all(dir).map_err(io_err(dir))?;
        }
        Err(e) => return Err(io_err(dir)(e)),
    }
    chown(dir, gid).map_err(io_err(dir))?;
    std::fs::set_permissions(dir, std::fs::Permissions::from_mode(RUN_DIR_MODE)).map_err(io_err(dir))?;
    Ok(())
}

/// Binds a socket file (mode 0660, group `gid`). A socket file nobody answers on is left
/// over from a crash and replaced; one that answers belongs to a live daemon: refused.
pub fn bind(path: &Path, gid: Option<u32>) -> Result<UnixListener, SocketError> {
    match std::fs::symlink_metadata(path) {
        Ok(md) if !md.file_type().is_socket() => return Err(SocketError::NotSocket { path: path.to_path_buf() }),
        Ok(_) => match UnixStream::connect(path) {
            Ok(_) => return Err(SocketError::Live { path: path.to_path_buf() }),
            Err(e) if matches!(e.kind(), io::ErrorKind::ConnectionRefused | io::ErrorKind::NotFound) => {
                tracing::warn!("{}: stale socket from an earlier run; replacing it", path.display());
                std::fs::remove_file(path).map_err(io_err(path))?;
            }
            Err(e) => return Err(io_err(path)(e)),
        },
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(io_err(path)(e)),
    }
    // Created with no access for others from the start; the mode is then set exactly.
    // SAFETY: umask only changes this process's file creation mask.
    let old = unsafe { libc::umask(0o177) };
    let l = UnixListener::bind(path);
    // SAFETY: as above.
    unsafe { libc::umask(old) };
    let l = l.map_err(io_err(path))?;
    chown(path, gid).map_err(io_err(path))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(SOCKET_MODE)).map_err(io_err(path))?;
    Ok(l)
}

/// Sockets handed over by systemd.
#[derive(Debug, Default)]
pub struct Activated {
    pub control: Option<UnixListener>,
    pub query: Option<UnixListener>,
}

/// Takes the sockets of socket activation, if any (and unsets the variables, so that
/// children do not see them). Call before any thread starts.
pub fn take_activated() -> Result<Activated, SocketError> {
    let pid = std::env::var("LISTEN_PID").ok();
    let fds = std::env::var("LISTEN_FDS").ok();
    let names = std::env::var("LISTEN_FDNAMES").ok();
    for v in ["LISTEN_PID", "LISTEN_FDS", "LISTEN_FDNAMES"] {
        std::env::remove_var(v);
    }
    let (Some(pid), Some(fds)) = (pid, fds) else { return Ok(Activated::default()) };
    let act = |m: String| SocketError::Activation(m);
    let pid: u32 = pid.trim().parse().map_err(|_| act(format!("LISTEN_PID={pid:?} is not a process id")))?;
    if pid != std::process::id() {
        tracing::debug!("LISTEN_PID {pid} is not this process: not socket-activated");
        return Ok(Activated::default());
    }
    let n: i32 = fds.trim().parse().map_err(|_| act(format!("LISTEN_FDS={fds:?} is not a number")))?;
    if !(0..=64).contains(&n) {
        return Err(act(format!("LISTEN_FDS={n}: out of range")));
    }
    let names: Vec<String> = match names {
        Some(s) => s.split(':').map(str::to_string).collect(),
        None if n == 2 => {
            tracing::warn!("LISTEN_FDNAMES is not set: taking fd 3 as control, fd 4 as query");
            vec!["control".into(), "query".into()]
        }
        None => return Err(act(format!("{n} sockets without LISTEN_FDNAMES: name them control and query"))),
    };
    if names.len() != n as usize {
        return Err(act(format!("LISTEN_FDS={n} but LISTEN_FDNAMES names {}", names.len())));
    }
    let mut out = Activated::default();
    for (i, name) in names.iter().enumerate() {
        let fd = SD_LISTEN_FDS_START + i as i32;
        check_listening_unix(fd).map_err(|m| act(format!("fd {fd} ({name}): {m}")))?;
        // SAFETY: systemd passed us this descriptor; we take ownership of it once.
        let l = unsafe { UnixListener::from_raw_fd(fd) };
        // SAFETY: fcntl on our own descriptor.
        unsafe { libc::fcntl(fd, libc::F_SETFD, libc::FD_CLOEXEC) };
        let slot = match name.as_str() {
            "control" => &mut out.control,
            "query" => &mut out.query,
            other => {
                tracing::warn!("socket activation: fd {fd} is named {other:?}, not control or query: closed");
                continue;
            }
        };
        if slot.is_some() {
            return Err(act(format!("two sockets are named {name}")));
        }
        *slot = Some(l);
    }
    Ok(out)
}

fn check_listening_unix(fd: RawFd) -> Result<(), String> {
    let get = |opt| -> Result<libc::c_int, String> {
        let mut v: libc::c_int = 0;
        let mut len = std::mem::size_of::<libc::c_int>() as libc::socklen_t;
        // SAFETY: getsockopt into a c_int we own.
        let r = unsafe { libc::getsockopt(fd, libc::SOL_SOCKET, opt, &mut v as *mut _ as *mut libc::c_void, &mut len) };
        if r != 0 {
            return Err(format!("not a socket ({})", io::Error::last_os_error()));
        }
        Ok(v)
    };
    if get(libc::SO_DOMAIN)? != libc::AF_UNIX {
        return Err("not a Unix socket".into());
    }
    if get(libc::SO_TYPE)? != libc::SOCK_STREAM {
        return Err("not a stream socket".into());
    }
    if get(libc::SO_ACCEPTCONN)? == 0 {
        return Err("not listening".into());
    }
    Ok(())
}

/// Tells systemd (Type=notify) how the daemon is doing, when it asked (`NOTIFY_SOCKET`).
pub fn notify(state: &str) {
    let Some(path) = std::env::var_os("NOTIFY_SOCKET") else { return };
    let path = PathBuf::from(path);
    if path.as_os_str().as_encoded_bytes().first() == Some(&b'@') {
        // Abstract socket names are not supported here; the service uses Type=simple then.
        return;
    }
    if let Ok(s) = UnixDatagram::unbound() {
        let _ = s.send_to(state.as_bytes(), &path);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::MetadataExt;

    #[test]
    fn sockets_and_run_dir_get_their_modes_and_stale_ones_are_replaced() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().join("run");
        prepare_run_dir(&run, None).unwrap();
        assert_eq!(std::fs::metadata(&run).unwrap().mode() & 0o7777, RUN_DIR_MODE);
        let p = run.join("control.sock");
        let l = bind(&p, None).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().mode() & 0o7777, SOCKET_MODE);
        assert!(matches!(bind(&p, None), Err(SocketError::Live { .. })));
        drop(l);
        // The file stays behind, as after a crash: replaced.
        assert!(p.exists());
        let _l = bind(&p, None).unwrap();
        std::fs::write(run.join("file"), b"x").unwrap();
        assert!(matches!(bind(&run.join("file"), None), Err(SocketError::NotSocket { .. })));
        let e = prepare_run_dir(Path::new("/tmp"), None).unwrap_err().to_string();
        assert!(e.contains("writable by others") && e.contains("run directory"), "{e}");
        assert!(matches!(group_gid("no-such-group-buyofu"), Err(SocketError::NoGroup(_))));
        assert_eq!(group_gid("").unwrap(), None);
        assert_eq!(group_gid("0").unwrap(), Some(0));
    }
}
