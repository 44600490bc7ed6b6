//! `export` through the daemon's query socket, and `buyofu export` / `search --export`
//! without `--db`: a take, a range, a motion, a list of motions and search hits, raw and
//! standardized, BVH and CSV; every file equal, byte for byte, to the offline export of the
//! same database once the daemon has stopped; bad requests get their codes.

mod daemon_util;

use daemon_util::{calibrate, Client, Rig, RigOptions};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

fn buyofu(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_buyofu")).args(args).env_remove("BUYOFU_RUN_DIR").output().expect("buyofu runs")
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "stdout: {}\nstderr: {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Every file of a folder (recursively), by its path inside it.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                todo.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

/// One file through the socket, page by page; its name and text.
fn paged(q: &mut Client, mut req: Value) -> (String, String, usize) {
    let (mut text, mut offset, mut pages) = (String::new(), 0u64, 0);
    loop {
        req["offset"] = json!(offset);
        let r = q.ok(req.clone());
        assert_eq!(r["class"], "EXPORT", "{r}");
        let f = &r["files"][0];
        assert_eq!(f["offset"], json!(offset));
        let name = f["file"].as_str().unwrap().to_string();
        let page = f["text"].as_str().unwrap();
        assert!(page.ends_with('\n'));
        text.push_str(page);
        pages += 1;
        match f["next"].as_u64() {
            Some(n) => offset = n,
            None => {
                assert_eq!(f["bytes"].as_u64(), Some(text.len() as u64));
                return (name, text, pages);
            }
        }
    }
}

#[test]
fn exports_through_the_daemon_are_the_offline_files_byte_for_byte() {
    let mut rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut q = rig.query();
    calibrate(&mut c, "A1");
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    std::thread::sleep(Duration::from_millis(1500));
    let mark = c.ok(json!({"cmd": "mark"}));
    std::thread::sleep(Duration::from_millis(600));
    c.ok(json!({"cmd": "mark", "part": "right_arm"}));
    std::thread::sleep(Duration::from_millis(800));
    let stop = c.ok(json!({"cmd": "take.stop"}));
    let frames = stop["frames"].as_u64().unwrap();
    let seq = mark["seq"].as_u64().unwrap();
    // The right arm's first motion, named: a teacher for the search.
    let m = q.ok(json!({"cmd": "motions", "take": 1, "part": "right_arm"}));
    let arm = m["motions"][0]["id"].as_u64().unwrap();
    assert_eq!(m["motions"][0]["frames"], json!([0, seq]));
    c.ok(json!({"cmd": "name", "motion": arm, "name": "Age Uke"}));
    // The first marked range named as a whole: five motions sharing it, for a body search.
    c.ok(json!({"cmd": "name", "take": 1, "from": 0, "to": seq, "name": "Age Uke"}));

    let root = tempfile::tempdir().unwrap();
    let (on, off) = (root.path().join("on"), root.path().join("off"));
    let run = rig.run_dir.to_str().unwrap().to_string();
    let db = rig.db.to_str().unwrap().to_string();
    let arm_s = arm.to_string();
    // The same commands online (--socket-dir) and, later, offline (--db); the file to
    // write, or None for the folder (the file then named after what it holds).
    let exports: Vec<(Vec<&str>, Option<&str>)> = vec![
        (vec!["--take", "1"], Some("take.bvh")),
        (vec!["--take", "1", "--format", "csv", "--frame", "standardized"], Some("take-std.csv")),
        (vec!["--take", "1", "--from", "5", "--to", "25", "--format", "csv"], Some("range.csv")),
        (vec!["--take", "1", "--from", "5", "--to", "25", "--frame", "standardized"], Some("range-std.bvh")),
        (vec!["--motion", &arm_s, "--format", "csv"], None),
        (vec!["--motion", &arm_s, "--frame", "standardized"], None),
    ];
    let search = ["search", "Age Uke", "--part", "right_arm", "--mode", "ranked:3", "--json"];
    let run_all = |dir: &Path, with: [&str; 2]| -> Value {
        std::fs::create_dir_all(dir).unwrap();
        for (e, file) in &exports {
            let out = file.map_or(dir.to_path_buf(), |f| dir.join(f));
            let mut args = vec!["export", with[0], with[1], "--out", out.to_str().unwrap()];
            args.extend(e);
            ok(buyofu(&args));
        }
        let hits = dir.join("hits");
        let mut args = search.to_vec();
        args.extend([with[0], with[1], "--export", hits.to_str().unwrap(), "--export-format", "csv"]);
        let part: Value = serde_json::from_slice(&ok(buyofu(&args)).stdout).unwrap();
        // A body search's hits are frame ranges of takes.
        let body = dir.join("body");
        let args =
            ["search", "Age Uke", "--part", "body", "--json", with[0], with[1], "--export", body.to_str().unwrap()];
        let body: Value = serde_json::from_slice(&ok(buyofu(&args)).stdout).unwrap();
        assert!(!body["hits"].as_array().unwrap().is_empty(), "{body}");
        assert!(body["hits"][0]["motion"].is_null(), "{body}");
        part
    };
    let online_hits = run_all(&on, ["--socket-dir", &run]);
    let hit_ids: Vec<u64> =
        online_hits["hits"].as_array().unwrap().iter().map(|h| h["motion"].as_u64().unwrap()).collect();
    assert!(!hit_ids.is_empty(), "{online_hits}");
    assert!(hit_ids.contains(&arm), "{online_hits}");

    // Pages of whole lines (the smallest limit), laid end to end; and a list in one reply.
    let (name, take_csv, pages) = paged(&mut q, json!({"cmd": "export", "take": 1, "format": "csv", "limit": 65536}));
    assert_eq!(name, format!("take-1-frames-0-{frames}.csv"));
    assert!(pages > 1, "{pages} page(s) of {} bytes", take_csv.len());
    assert_eq!(take_csv.lines().filter(|l| !l.starts_with('#')).count() as u64, frames + 1);
    let list = q.ok(json!({"cmd": "export", "motions": hit_ids, "format": "csv"}));
    let listed: Vec<(String, String)> = list["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            assert_eq!((f["offset"].as_u64(), &f["next"]), (Some(0), &Value::Null));
            (f["file"].as_str().unwrap().to_string(), f["text"].as_str().unwrap().to_string())
        })
        .collect();
    assert_eq!(listed.len(), hit_ids.len());

    // Refusals, each with its code; the connection goes on.
    for (req, code) in [
        (json!({"cmd": "export", "take": 99}), "no_such_take"),
        (json!({"cmd": "export", "motion": 9999}), "no_such_motion"),
        (json!({"cmd": "export", "motions": [arm, 9999]}), "no_such_motion"),
        (json!({"cmd": "export", "take": 1, "from": 10, "to": frames + 1}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "from": 10, "to": 10}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "format": "fbx"}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "frame": "world"}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "offset": 3}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "offset": 1u64 << 40}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "limit": 10}), "bad_argument"),
        (json!({"cmd": "export", "from": 1, "to": 5}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "motion": arm}), "bad_argument"),
        (json!({"cmd": "export", "motions": []}), "bad_argument"),
        (json!({"cmd": "export", "motions": [arm], "offset": 0}), "bad_argument"),
        (json!({"cmd": "export", "motions": "all"}), "bad_argument"),
        (json!({"cmd": "export", "take": 1, "path": "/etc/passwd"}), "bad_argument"),
        (json!({"cmd": "export"}), "bad_argument"),
        (json!({"cmd": "export", "motions": vec![arm; 40], "format": "csv", "limit": 65536}), "too_large"),
    ] {
        let msg = q.err(req.clone(), code);
        assert!(!msg.contains("panic"), "{req}: {msg}");
    }
    let msg = q.err(json!({"cmd": "export", "take": 1, "format": "fbx"}), "bad_argument");
    assert!(msg.contains("unknown export format 'fbx'"), "{msg}");
    // The client says the daemon's refusal (exit 5) and leaves no file behind.
    let bad = on.join("bad.bvh");
    let r = buyofu(&["export", "--socket-dir", &run, "--take", "99", "--out", bad.to_str().unwrap()]);
    assert_eq!(r.status.code(), Some(5), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stderr).contains("no_such_take: no take 99"));
    assert!(!bad.exists());

    // The daemon stops; offline, the same commands write the same files.
    drop((c, q));
    assert!(rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(10)).success());
    let offline_hits = run_all(&off, ["--db", &db]);
    assert_eq!(online_hits["hits"], offline_hits["hits"]);
    let (a, b) = (files(&on), files(&off));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    assert!(a.len() > exports.len() + hit_ids.len(), "{:?}", a.keys());
    assert!(a.keys().any(|k| k.starts_with("body/take-1-frames-")), "{:?}", a.keys());
    for (name, bytes) in &a {
        assert!(bytes == &b[name], "{name} differs online and offline");
    }
    ok(buyofu(&[
        "export",
        "--db",
        &db,
        "--take",
        "1",
        "--format",
        "csv",
        "--out",
        off.join("t.csv").to_str().unwrap(),
    ]));
    assert_eq!(take_csv.as_bytes(), &std::fs::read(off.join("t.csv")).unwrap()[..], "the paged take");
    for (name, text) in listed {
        assert_eq!(text.as_bytes(), &b[&format!("hits/{name}")][..], "{name} of the list");
    }
}
