//! Sockets on disk: modes 0660 and 0751, the control socket with the operators' group and
//! the query socket with the readers'; a query-group member refused on the control socket
//! by the kernel, and by the daemon's own check of its credentials when the file's mode
//! lets it through; a run or database directory that another user created first refuses
//! the start (child processes that drop to uid 65534); 64 idle clients do not lock the next
//! operator out, and idle connections are closed (watchers are not); a stale socket
//! replaced, a live daemon refused, a held database refused; socket activation with
//! LISTEN_FDS / LISTEN_FDNAMES.

mod daemon_util;

use daemon_util::{daemon_bin, start_sim, Client, Rig, RigOptions};
use serde_json::json;
use std::io::{BufRead, BufReader};
use std::os::fd::AsRawFd;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::net::{UnixListener, UnixStream};
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const NOBODY: u32 = 65534;
const NOGROUP: u32 = 65534;
/// The operators' group of these tests: a gid with no name (the daemon takes numbers).
const CONTROL_GID: u32 = 4242;

/// Run as a child process that dropped its privileges: with `BUYOFU_PEER_MKDIR`, creates
/// that directory; else connects to the socket in `BUYOFU_PEER_SOCKET`, sends the line in
/// `BUYOFU_PEER_LINE` once greeted, prints what happened.
#[test]
fn peer_helper() {
    // SAFETY: getuid/getgid have no preconditions.
    let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
    if let Ok(dir) = std::env::var("BUYOFU_PEER_MKDIR") {
        match std::fs::create_dir(&dir) {
            Ok(()) => println!("PEER uid={uid} gid={gid} created {dir}"),
            Err(e) => println!("PEER uid={uid} gid={gid} mkdir failed {e}"),
        }
        return;
    }
    let Ok(path) = std::env::var("BUYOFU_PEER_SOCKET") else { return };
    match UnixStream::connect(&path) {
        Ok(s) => {
            let mut greeting = String::new();
            BufReader::new(s.try_clone().unwrap()).read_line(&mut greeting).unwrap();
            if !greeting.contains("\"VERSION\"") {
                println!("PEER uid={uid} gid={gid} greeted {}", greeting.trim());
                return;
            }
            let mut c = Client::on_greeted(s, &greeting);
            let line = std::env::var("BUYOFU_PEER_LINE").unwrap_or_else(|_| "{\"cmd\":\"status\"}".into());
            let r = c.send(&serde_json::from_str(&line).unwrap());
            println!("PEER uid={uid} gid={gid} connected {r}");
        }
        Err(e) => println!("PEER uid={uid} gid={gid} refused {:?}", e.kind()),
    }
}

/// Runs [`peer_helper`] as `uid`:`gid` (no supplementary groups) with `env`; its report line.
fn as_peer(uid: u32, gid: u32, env: &[(&str, &str)]) -> String {
    let exe = std::env::current_exe().unwrap();
    let mut cmd = Command::new(exe);
    cmd.args(["peer_helper", "--exact", "--nocapture", "--test-threads", "1"]).stdin(Stdio::null());
    for (k, v) in env {
        cmd.env(k, v);
    }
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

fn connect_as(uid: u32, gid: u32, socket: &Path, line: &str) -> String {
    as_peer(uid, gid, &[("BUYOFU_PEER_SOCKET", socket.to_str().unwrap()), ("BUYOFU_PEER_LINE", line)])
}

/// Whether this process can drop a child to uid 65534: it must be root, and the child must
/// be able to run this test binary (every directory above it open to others). Says why not.
fn can_drop_privileges() -> bool {
    // SAFETY: geteuid has no preconditions.
    let euid = unsafe { libc::geteuid() };
    if euid != 0 {
        println!("skipping: dropping a child process to uid 65534 needs root (these tests run as uid {euid})");
        return false;
    }
    let exe = std::env::current_exe().unwrap();
    let closed = exe.ancestors().skip(1).find(|d| std::fs::metadata(d).is_ok_and(|m| m.mode() & 0o001 == 0));
    if let Some(d) = closed {
        println!(
            "skipping: uid 65534 cannot reach the test binary {} ({} is closed to others)",
            exe.display(),
            d.display()
        );
        return false;
    }
    true
}

#[test]
fn two_groups_checked_by_file_mode_and_again_by_peer_credentials() {
    if !can_drop_privileges() {
        return;
    }
    let rig = Rig::start(RigOptions { group: "65534", control_group: "4242", ..RigOptions::default() });
    // The peers must be able to reach the run directory through the temporary directory.
    std::fs::set_permissions(rig.dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    let run = std::fs::metadata(&rig.run_dir).unwrap();
    assert_eq!((run.mode() & 0o7777, run.gid()), (0o751, NOGROUP), "run directory");
    for (p, gid) in [(rig.control_path(), CONTROL_GID), (rig.query_path(), NOGROUP)] {
        let m = std::fs::metadata(&p).unwrap();
        assert_eq!((m.mode() & 0o7777, m.gid()), (0o660, gid), "{}", p.display());
    }
    // A query-group member: served on the query socket, refused by the kernel on the control one.
    let r = connect_as(NOBODY, NOGROUP, &rig.query_path(), r#"{"cmd":"takes"}"#);
    assert!(r.contains("connected") && r.contains("\"class\":\"TAKES\""), "{r}");
    let r = connect_as(NOBODY, NOGROUP, &rig.control_path(), r#"{"cmd":"take.purge","take":1}"#);
    assert!(r.contains("refused PermissionDenied"), "{r}");
    // In neither group: refused on both.
    for p in [rig.control_path(), rig.query_path()] {
        let r = connect_as(NOBODY, 1, &p, r#"{"cmd":"status"}"#);
        assert!(r.contains("refused PermissionDenied"), "{r}");
    }
    // An operator: served, and what it does carries its uid.
    let r = connect_as(NOBODY, CONTROL_GID, &rig.control_path(), r#"{"cmd":"take.start","actor":"P1"}"#);
    assert!(r.contains("connected") && r.contains("\"class\":\"ACK\""), "{r}");
    // The control socket's mode widened by mistake: the daemon still refuses the query-group
    // member, from its credentials, and logs its uid.
    std::fs::set_permissions(rig.control_path(), std::fs::Permissions::from_mode(0o666)).unwrap();
    let r = connect_as(NOBODY, NOGROUP, &rig.control_path(), r#"{"cmd":"take.stop"}"#);
    assert!(r.contains("greeted") && r.contains("\"code\":\"not_permitted\""), "{r}");
    assert!(r.contains("uid 65534") && r.contains("gid 4242"), "{r}");
    let log = std::fs::read_to_string(&rig.log).unwrap();
    assert!(log.lines().any(|l| l.contains("control socket: connection refused") && l.contains("uid 65534")), "{log}");
    // The take the operator started is still open: the refused peer did nothing.
    let mut c = rig.control();
    let stop = c.ok(json!({"cmd": "take.stop"}));
    assert_eq!(stop["take"], 1);
    let mut q = rig.query();
    assert_eq!(q.ok(json!({"cmd": "takes"}))["takes"][0]["uid"], NOBODY);
}

#[test]
fn a_run_or_database_directory_another_user_created_refuses_the_start() {
    if !can_drop_privileges() {
        return;
    }
    let rig = Rig::prepare(&RigOptions::default());
    std::fs::set_permissions(rig.dir.path(), std::fs::Permissions::from_mode(0o755)).unwrap();
    // A directory any local user may create entries in, like /tmp.
    let shared = rig.dir.path().join("shared");
    std::fs::create_dir(&shared).unwrap();
    std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o1777)).unwrap();
    for (what, flag) in [("run directory", "--run-dir"), ("database directory", "--db")] {
        let dir = shared.join(flag.trim_start_matches('-'));
        let r = as_peer(NOBODY, NOGROUP, &[("BUYOFU_PEER_MKDIR", dir.to_str().unwrap())]);
        assert!(r.contains("created"), "{r}");
        assert_eq!(std::fs::metadata(&dir).unwrap().uid(), NOBODY);
        let out = rig.command().arg(flag).arg(&dir).stdin(Stdio::null()).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains(what) && err.contains("belongs to uid 65534"), "{err}");
        assert_eq!(
            std::fs::read_dir(&dir).unwrap().count(),
            0,
            "the refused daemon put something in {}",
            dir.display()
        );
    }
    // Others may write in it (and own it or not): refused too.
    let open = rig.dir.path().join("open");
    std::fs::create_dir(&open).unwrap();
    std::fs::set_permissions(&open, std::fs::Permissions::from_mode(0o777)).unwrap();
    let out = rig.command().arg("--run-dir").arg(&open).stdin(Stdio::null()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("writable by others"), "{err}");
}

#[test]
fn idle_clients_neither_lock_operators_out_nor_stay_for_ever() {
    let rig = Rig::start(RigOptions { settings: &[("daemon", "idle_ms = 2500")], ..RigOptions::default() });
    let greeted = |p: &Path| {
        let s = UnixStream::connect(p).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
        let mut r = BufReader::new(s);
        let mut line = String::new();
        r.read_line(&mut line).unwrap();
        (r, line)
    };
    let mut watcher = rig.query();
    watcher.ok(json!({"cmd": "watch", "frames": "none"}));
    let since = Instant::now();
    // 64 idle clients: every ordinary slot of the control socket.
    let idle: Vec<_> = (0..64)
        .map(|_| {
            let (r, line) = greeted(&rig.control_path());
            assert!(line.contains("\"VERSION\""), "{line}");
            r
        })
        .collect();
    // The next operator is served, from a slot kept for control; so are three more.
    let mut kept: Vec<Client> = (0..4).map(|_| rig.control()).collect();
    kept[0].ok(json!({"cmd": "status"}));
    // Beyond the kept slots: busy.
    let (_busy, line) = greeted(&rig.control_path());
    assert!(line.contains("\"code\":\"busy\""), "{line}");
    kept[3].ok(json!({"cmd": "status"}));
    // Idle clients are closed, each told why, not before daemon.idle_ms.
    for mut r in idle {
        let mut line = String::new();
        r.read_line(&mut line).unwrap();
        assert!(line.contains("\"code\":\"idle\""), "{line}");
        assert!(since.elapsed() >= Duration::from_millis(2000), "closed after {:?}", since.elapsed());
        line.clear();
        assert_eq!(r.read_line(&mut line).unwrap(), 0, "the connection is closed after the idle ERROR");
    }
    // Room again for ordinary clients; the watcher was never idle.
    rig.control().ok(json!({"cmd": "status"}));
    watcher.ok(json!({"cmd": "poll"}));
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
