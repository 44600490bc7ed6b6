//! `buyofu demo --json`: the whole method on the simulated rig finishes, in under a
//! minute, with a Table 1 of the third actor's names, and leaves nothing behind.

use serde_json::Value;
use std::process::Command;
use std::time::Instant;

/// The demo runs the simulator's binary from beside `buyofu`: a package of its own, which
/// this package's tests do not build by themselves.
fn build_simulator() {
    let status = Command::new(env!("CARGO"))
        .args(["build", "-p", "buyofu-sim", "--bin", "buyofu-sim"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .status()
        .expect("cargo runs");
    assert!(status.success(), "building buyofu-sim: {status}");
}

#[test]
fn the_demo_finishes_with_a_table_1() {
    build_simulator();
    // Its temporary directory goes under this one, which must be empty afterwards.
    let tmp = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["demo", "--json"])
        .env("TMPDIR", tmp.path())
        .output()
        .expect("buyofu demo runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{}\nstdout: {stdout}\nstderr: {stderr}", out.status);
    let v: Value = serde_json::from_str(stdout.lines().last().expect("a line")).expect("JSON");
    assert_eq!(v["finished"], true);
    let takes = v["takes"].as_array().unwrap();
    assert_eq!(takes.len(), 3, "{v}");
    for t in takes {
        assert!(t["frames"].as_u64().unwrap() > 300 && t["motions"].as_u64().unwrap() > 20, "{t}");
    }
    let table = &v["table"];
    let rows = table["rows"].as_array().unwrap();
    assert!(rows.len() >= 10, "{table}");
    let mut sum = [0u64; 3];
    for r in rows {
        let n = |k: &str| r[k].as_u64().unwrap_or_else(|| panic!("{k} in {r}"));
        assert!(r["name"].as_str().unwrap().contains(" > "), "{r}");
        assert!(n("appearances") >= 1 && n("correct") <= n("retrieved").min(n("appearances")), "{r}");
        assert_eq!(n("faults"), n("retrieved") - n("correct"), "{r}");
        sum = [sum[0] + n("appearances"), sum[1] + n("retrieved"), sum[2] + n("correct")];
    }
    let (recall, precision) = (table["recall"].as_f64().unwrap(), table["precision"].as_f64().unwrap());
    assert!((recall - sum[2] as f64 / sum[0] as f64).abs() < 1e-9, "{table}");
    assert!((precision - sum[2] as f64 / sum[1].max(1) as f64).abs() < 1e-9, "{table}");
    assert!(recall > 0.2, "the names of the teachers find the third actor's motions: {table}");
    assert!(t0.elapsed().as_secs() < 90, "took {:?}", t0.elapsed());
    let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
    assert!(left.is_empty(), "the demo left {left:?}");
}

#[test]
fn a_bad_search_mode_is_refused_before_anything_starts() {
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu")).args(["demo", "--mode", "sideways"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("search mode 'sideways'"));
}

/// Whether process `pid` is gone (or a zombie nobody reaped yet).
fn gone(pid: i32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Err(_) => true,
        Ok(s) => s.rsplit_once(") ").is_some_and(|(_, rest)| rest.starts_with('Z')),
    }
}

#[test]
fn demo_web_leaves_the_daemon_serving_its_console() {
    build_simulator();
    let tmp = tempfile::tempdir().unwrap();
    let keep = tmp.path().join("demo");
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["demo", "--json", "--tempo", "16", "--web", "127.0.0.1:0", "--keep"])
        .arg(&keep)
        .output()
        .expect("buyofu demo runs");
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{}\nstdout: {stdout}\nstderr: {stderr}", out.status);
    let v: Value = serde_json::from_str(stdout.lines().last().expect("a line")).expect("JSON");
    let web = &v["web"];
    let pids = [web["buyofud_pid"].as_i64().unwrap() as i32, web["sim_pid"].as_i64().unwrap() as i32];
    let check = || {
        let url = web["url"].as_str().unwrap();
        let printed = Command::new(env!("CARGO_BIN_EXE_buyofu"))
            .args(["web-url", "--socket-dir"])
            .arg(keep.join("run"))
            .output()
            .unwrap();
        assert_eq!(String::from_utf8_lossy(&printed.stdout).trim(), url);
        let host = url.trim_start_matches("http://").split('/').next().unwrap();
        let mut s = std::net::TcpStream::connect(host).unwrap();
        use std::io::{Read, Write};
        write!(s, "GET / HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").unwrap();
        let mut page = String::new();
        s.read_to_string(&mut page).unwrap();
        assert!(page.starts_with("HTTP/1.1 200") && page.contains("buyofu console"), "{page}");
        let takes = Command::new(env!("CARGO_BIN_EXE_buyofu"))
            .args(["takes", "--json", "--socket-dir"])
            .arg(keep.join("run"))
            .output()
            .unwrap();
        let takes: Value = serde_json::from_slice(&takes.stdout).expect("takes");
        assert_eq!(takes["takes"].as_array().unwrap().len(), 3, "the demo's data: {takes}");
    };
    let result = std::panic::catch_unwind(check);
    for pid in pids {
        // SAFETY: kill(2) on the processes the demo left for us to stop.
        unsafe { libc::kill(pid, libc::SIGTERM) };
    }
    let deadline = Instant::now() + std::time::Duration::from_secs(10);
    while !pids.iter().all(|p| gone(*p)) && Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    result.unwrap();
    assert!(pids.iter().all(|p| gone(*p)), "buyofud and buyofu-sim stop on SIGTERM");
}
