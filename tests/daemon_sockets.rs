//! Sockets on disk: modes 0660 and 0750 with the configured group; a peer outside the
//! group refused and one inside it served (child processes that drop to uid 65534), with
//! its uid recorded; a stale socket replaced, a live daemon refused, a held database
//! refused; socket activation with LISTEN_FDS / LISTEN_FDNAMES.

mod daemon_util;

use daemon_util::{daemon_bin, start_sim, Client, Rig, RigOptions};
use serde_json::json;
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

const NOBODY: u32 = 65534;
const NOGROUP: u32 = 65534;

/// Run as a child process that dropped its privileges: connects to the socket in
/// `BUYOFU_PEER_SOCKET`, sends the line in `BUYOFU_PEER_LINE`, prints what happened.
#[test]
fn peer_helper() {
    let Ok(path) = std::env::var("BUYOFU_PEER_SOCKET") else { return };
    // SAFETY: getuid/getgid have no preconditions.
    let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
    match UnixStream::connect(&path) {
        Ok(s) => {
            let mut c = Client::on(s);
            let line = std::env::var("BUYOFU_PEER_LINE").unwrap_or_else(|_| "{\"cmd\":\"status\"}".into());
            let r = c.send(&serde_json::from_str(&line).unwrap());
            println!("PEER uid={uid} gid={gid} connected {r}");
        }
        Err(e) => println!("PEER uid={uid} gid={gid} refused {:?}", e.kind()),
    }
}

/// Runs [`peer_helper`] as `uid`:`gid` (no supplementary groups); its report line.
fn as_peer(uid: u32, gid: u32, socket: &Path, line: &str) -> String {
    let exe = std::env::current_exe().unwrap();
    let mut cmd = Command::new(exe);
    cmd.args(["peer_helper", "--exact", "--nocapture", "--test-threads", "1"])
        .env("BUYOFU_PEER_SOCKET", socket)
        .env("BUYOFU_PEER_LINE", line)
        .stdin(Stdio::null());
    // SAFETY: only async-signal-safe system calls between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            if libc::setgroups(0, std::ptr::null()) != 0 || libc::setgid(gid) != 0 || libc::setuid(uid) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    let out = cmd.output().expect("peer runs");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find_map(|l| l.find("PEER ").map(|i| &l[i..]));
    line.unwrap_or_else(|| panic!("no report from the peer: {text}")).to_string()
}

#[test]
fn socket_modes_group_and_peers() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 || buyofu::daemon::sockets::group_gid("nogroup").ok().flatten() != Some(NOGROUP)
    {
        println!("skipping: dropping to uid 65534 needs root and the group nogroup (65534)");
        return;
    }
    let rig = Rig::start(RigOptions { group: "nogroup", ..RigOptions::default() });
    // The peers must be able to reach the run directory through the temporary directory.
    std::fs::set_permissions(rig.dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let run = std::fs::metadata(&rig.run_dir).unwrap();
    assert_eq!((run.mode() & 0o7777, run.gid()), (0o750, NOGROUP), "run directory");
    for p in [rig.control_path(), rig.query_path()] {
        let m = std::fs::metadata(&p).unwrap();
        assert_eq!((m.mode() & 0o7777, m.gid()), (0o660, NOGROUP), "{}", p.display());
    }
    // Outside the group: refused, on both sockets.
    for p in [rig.control_path(), rig.query_path()] {
        let r = as_peer(NOBODY, 1, &p, r#"{"cmd":"status"}"#);
        assert!(r.contains("refused PermissionDenied"), "{r}");
    }
    // In the group: served, and what it does carries its uid.
    let r = as_peer(NOBODY, NOGROUP, &rig.control_path(), r#"{"cmd":"take.start","actor":"P1"}"#);
    assert!(r.contains("connected") && r.contains("\"class\":\"ACK\""), "{r}");
    let r = as_peer(NOBODY, NOGROUP, &rig.query_path(), r#"{"cmd":"takes"}"#);
    assert!(r.contains("\"uid\":65534"), "{r}");
    let mut c = rig.control();
    let stop = c.ok(json!({"cmd": "take.stop"}));
    assert_eq!(stop["take"], 1);
    let mut q = rig.query();
    assert_eq!(q.ok(json!({"cmd": "takes"}))["takes"][0]["uid"], NOBODY);
}

#[test]
fn stale_socket_replaced_live_daemon_and_held_database_refused() {
    let mut rig = Rig::start(RigOptions::default());
    // A second daemon on the same sockets (another database): refused, the first serves on.
    let mut second = rig.command();
    second.arg("--db").arg(rig.dir.path().join("other-db"));
    let out = second.output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("already serving"), "{err}");
    rig.control().ok(json!({"cmd": "status"}));
    // A second daemon on the same database (other sockets): refused by the database lock.
    let mut third = rig.command();
    third.arg("--run-dir").arg(rig.dir.path().join("other-run"));
    let out = third.output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("held by another process"), "{err}");
    assert!(!rig.dir.path().join("other-run").exists(), "a refused daemon left sockets behind");
    // SIGKILL leaves the socket files behind: the next start replaces them.
    rig.kill();
    assert!(rig.control_path().exists() && rig.query_path().exists());
    assert!(UnixStream::connect(rig.control_path()).is_err());
    rig.start_daemon();
    rig.wait_connected(Duration::from_secs(10));
    rig.control().ok(json!({"cmd": "status"}));
    assert!(std::fs::read_to_string(&rig.log).unwrap().contains("stale socket"));
    // SIGTERM removes the sockets it bound.
    assert!(rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(10)).success());
    assert!(!rig.control_path().exists() && !rig.query_path().exists());
}

#[test]
fn socket_activation_with_listen_fds() {
    let rig = Rig::prepare(&RigOptions::default());
    let _sim = start_sim(&rig.tty, 4.0, buyofu_sim::sim::Pace::Max);
    // systemd's side: two sockets bound elsewhere, passed as fds 3 and 4, named.
    let sockets = rig.dir.path().join("activated");
    std::fs::create_dir(&sockets).unwrap();
    let (qpath, cpath) = (sockets.join("q.sock"), sockets.join("c.sock"));
    let (ql, cl) = (UnixListener::bind(&qpath).unwrap(), UnixListener::bind(&cpath).unwrap());
    let (qfd, cfd) = (ql.as_raw_fd(), cl.as_raw_fd());
    let mut cmd = Command::new("/bin/sh");
    cmd.arg("-c")
        .arg(r#"LISTEN_PID=$$ LISTEN_FDS=2 LISTEN_FDNAMES=query:control exec "$0" "$@""#)
        .arg(daemon_bin())
        .arg("--config")
        .arg(&rig.config)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&rig.log).unwrap());
    // SAFETY: only fcntl/dup2/close between fork and exec.
    unsafe {
        cmd.pre_exec(move || {
            let a = libc::fcntl(qfd, libc::F_DUPFD, 100);
            let b = libc::fcntl(cfd, libc::F_DUPFD, 100);
            if a < 0 || b < 0 || libc::dup2(a, 3) < 0 || libc::dup2(b, 4) < 0 {
                return Err(std::io::Error::last_os_error());
            }
            libc::close(a);
            libc::close(b);
            Ok(())
        });
    }
    let mut child = cmd.spawn().unwrap();
    drop((ql, cl));
    let connect = |p: &Path| {
        for _ in 0..200 {
            if let Ok(s) = UnixStream::connect(p) {
                return Client::on(s);
            }
            std::thread::sleep(Duration::from_millis(25));
        }
        let _ = std::process::Command::new("kill").arg(child.id().to_string()).status();
        panic!("no daemon on {}: {}", p.display(), std::fs::read_to_string(&rig.log).unwrap_or_default());
    };
    let mut c = connect(&cpath);
    let mut q = connect(&qpath);
    assert_eq!(c.version["socket"], "control", "fd 4 was named control");
    assert_eq!(q.version["socket"], "query", "fd 3 was named query");
    c.ok(json!({"cmd": "status"}));
    q.ok(json!({"cmd": "takes"}));
    assert!(!rig.run_dir.exists(), "an activated daemon binds nothing in its run directory");
    // SAFETY: kill(2) on our child.
    unsafe { libc::kill(child.id() as i32, libc::SIGTERM) };
    let status = child.wait().unwrap();
    assert!(status.success(), "{status}: {}", std::fs::read_to_string(&rig.log).unwrap_or_default());
    assert!(cpath.exists() && qpath.exists(), "the activated sockets belong to systemd: left in place");
}
