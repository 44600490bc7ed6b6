//! Who is on the other end of a connection, and whether the socket is for them. The
//! socket files' modes are the kernel's check; this is the daemon's own, from the peer's
//! credentials as the kernel recorded them at `connect` (SO_PEERCRED: uid, gid;
//! SO_PEERGROUPS: the supplementary groups), so that a socket file whose mode was widened
//! by mistake (or a socket unit with another group) still lets no one else in.

use std::os::fd::RawFd;
use std::sync::Arc;

/// SO_PEERGROUPS (Linux 4.13), not exported by libc for every target.
const SO_PEERGROUPS: libc::c_int = 59;

/// The peer's credentials.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Peer {
    pub uid: u32,
    pub gid: u32,
    /// Supplementary groups (empty when the kernel does not say).
    pub groups: Vec<u32>,
}

impl Peer {
    /// The credentials of the peer of a connected Unix socket.
    pub fn of(fd: RawFd) -> std::io::Result<Peer> {
        let mut cred = libc::ucred { pid: 0, uid: 0, gid: 0 };
        let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
        // SAFETY: getsockopt into a ucred we own, its size given.
        let r = unsafe {
            libc::getsockopt(
                fd,
                libc::SOL_SOCKET,
                libc::SO_PEERCRED,
                &mut cred as *mut _ as *mut libc::c_void,
                &mut len,
            )
        };
        if r != 0 {
            return Err(std::io::Error::last_os_error());
        }
        Ok(Peer { uid: cred.uid, gid: cred.gid, groups: peer_groups(fd) })
    }

    /// Whether the peer may use a socket for group `gid`: a member (primary or
    /// supplementary), the daemon's own user, or root.
    pub fn in_group(&self, gid: u32, daemon_uid: u32) -> bool {
        self.uid == 0 || self.uid == daemon_uid || self.gid == gid || self.groups.contains(&gid)
    }
}

fn peer_groups(fd: RawFd) -> Vec<u32> {
    let mut groups = vec![0 as libc::gid_t; 64];
    loop {
        let mut len = (groups.len() * std::mem::size_of::<libc::gid_t>()) as libc::socklen_t;
        // SAFETY: getsockopt into a buffer we own, its size given.
        let r = unsafe {
            libc::getsockopt(fd, libc::SOL_SOCKET, SO_PEERGROUPS, groups.as_mut_ptr() as *mut libc::c_void, &mut len)
        };
        let n = len as usize / std::mem::size_of::<libc::gid_t>();
        if r == 0 {
            groups.truncate(n);
            return groups;
        }
        // ERANGE: `len` says how much is needed.
        if std::io::Error::last_os_error().raw_os_error() == Some(libc::ERANGE) && n > groups.len() && n <= 65536 {
            groups.resize(n, 0);
            continue;
        }
        return Vec::new();
    }
}

/// The group a socket is for: its gid, and its name for messages.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Gate {
    pub gid: u32,
    pub group: String,
}

impl Gate {
    /// The gate of a configured group name whose gid start-up looked up (`None`: the name is
    /// empty, the daemon's own primary group).
    pub fn of(name: &str, gid: Option<u32>) -> Gate {
        // SAFETY: getegid has no preconditions.
        let gid = gid.unwrap_or_else(|| unsafe { libc::getegid() });
        let group = if name.trim().is_empty() { format!("the daemon's own group {gid}") } else { name.trim().into() };
        Gate { gid, group }
    }

    /// Why `peer` may not use the socket named `socket`; `None` when it may.
    pub fn refuse(&self, peer: &Peer, socket: &str) -> Option<String> {
        if peer.in_group(self.gid, super::dirs::euid()) {
            return None;
        }
        Some(format!(
            "uid {} (gid {}) may not use the {socket} socket: it is for the group {} (gid {})",
            peer.uid, peer.gid, self.group, self.gid
        ))
    }
}

/// Both sockets' gates, from the gids start-up looked up (the groups the socket files were
/// given), shared by the listeners and the web console's bridged connections.
#[derive(Debug)]
pub struct Gates {
    pub control: Arc<Gate>,
    pub query: Arc<Gate>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::fd::AsRawFd;

    #[test]
    fn a_peer_is_admitted_by_its_groups_its_uid_or_root() {
        let p = Peer { uid: 1002, gid: 1002, groups: vec![1002, 997] };
        assert!(p.in_group(997, 999) && p.in_group(1002, 999) && p.in_group(5, 1002));
        assert!(!p.in_group(998, 999));
        assert!(Peer { uid: 0, gid: 0, groups: vec![] }.in_group(998, 999));
        let gate = Gate { gid: 998, group: "buyofu-ctl".into() };
        let why = gate.refuse(&p, "control").unwrap();
        assert!(why.contains("uid 1002") && why.contains("buyofu-ctl (gid 998)"), "{why}");
        // The credentials of a real connection are this process's.
        let (a, _b) = std::os::unix::net::UnixStream::pair().unwrap();
        let me = Peer::of(a.as_raw_fd()).unwrap();
        // SAFETY: getuid/getgid have no preconditions.
        assert_eq!((me.uid, me.gid), unsafe { (libc::getuid(), libc::getgid()) });
    }
}
