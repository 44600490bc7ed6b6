//! The `buyofu` command as the client of a live buyofud (simulator on a pty, real sockets,
//! sled on disk): operator commands, listings as tables and JSON, the daemon's refusals,
//! no daemon, a database held by the daemon, and the offline search once it is stopped.

mod daemon_util;

use daemon_util::{Rig, RigOptions};
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};
use std::time::Duration;

fn buyofu(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_buyofu")).args(args).env_remove("BUYOFU_RUN_DIR").output().expect("buyofu runs")
}

/// `buyofu --socket-dir RUN ARGS…`
fn on(rig: &Rig, args: &[&str]) -> Output {
    let mut all = vec!["--socket-dir", rig.run_dir.to_str().unwrap()];
    all.extend_from_slice(args);
    buyofu(&all)
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "status {}\nstdout: {}\nstderr: {}",
        out.status,
        text(&out.stdout),
        text(&out.stderr)
    );
    text(&out.stdout)
}

fn json_lines(s: &str) -> Vec<Value> {
    s.lines().map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("not JSON ({e}): {l}"))).collect()
}

/// Waits until the open take has stored at least `n` frames.
fn wait_frames(rig: &Rig, n: u64) {
    let mut c = rig.control();
    for _ in 0..400 {
        let s = c.ok(serde_json::json!({"cmd": "status"}));
        if s["take"]["frames"].as_u64().unwrap_or(0) >= n {
            return;
        }
        std::thread::sleep(Duration::from_millis(25));
    }
    panic!("the take did not reach {n} frames");
}

#[test]
fn an_operator_session_with_the_buyofu_command() {
    let mut rig = Rig::start(RigOptions::default());
    let cal = json_lines(&ok(on(&rig, &["calibrate", "--actor", "A1", "--json"])));
    assert_eq!(cal[0]["class"], "ACK");
    assert_eq!(cal[0]["actor"], "A1");

    let start = ok(on(&rig, &["take", "start", "--actor", "A1", "--label", "kata 1"]));
    assert!(start.starts_with("take.start: take=1") && start.contains("actor=A1"), "{start}");
    wait_frames(&rig, 20);
    let mark = json_lines(&ok(on(&rig, &["mark", "--json"])));
    assert_eq!(mark[0]["motions"].as_array().unwrap().len(), 5, "{mark:?}");
    wait_frames(&rig, 40);
    ok(on(&rig, &["mark", "--part", "right_arm"]));
    let stop = json_lines(&ok(on(&rig, &["take", "stop", "--json"])));
    assert_eq!(stop[0]["state"], "closed");

    // takes and motions, as tables and as JSON.
    let takes = ok(on(&rig, &["takes"]));
    let lines: Vec<&str> = takes.lines().collect();
    assert_eq!(lines[0].split_whitespace().collect::<Vec<_>>()[..4], ["id", "actor", "label", "state"], "{takes}");
    assert!(lines[1].contains("kata 1") && lines[1].contains("closed"), "{takes}");
    let table = ok(on(&rig, &["motions", "--take", "1"]));
    assert!(table.lines().next().unwrap().starts_with("id  take  part"), "{table}");
    let motions = json_lines(&ok(on(&rig, &["motions", "--json"])));
    assert!(motions.len() >= 6, "{motions:?}");
    assert_eq!(table.lines().count(), motions.len() + 1, "{table}");
    // Following the cursor a page of 2 at a time gives the same motions.
    let limited = json_lines(&ok(on(&rig, &["motions", "--json", "--limit", "3"])));
    assert_eq!(limited, motions[..3]);
    let arm = motions.iter().find(|m| m["part"] == "right_arm").expect("a right-arm motion");
    let id = arm["id"].to_string();

    let named = ok(on(&rig, &["name", "--motion", &id, "Yoi > Hikite"]));
    assert!(named.starts_with("name:") && named.contains("name=Yoi > Hikite"), "{named}");
    let found = json_lines(&ok(on(&rig, &["motions", "--name", "Yoi > Hikite", "--json"])));
    assert_eq!(found.len(), 1);
    assert_eq!(found[0]["id"], arm["id"]);
    let one = json_lines(&ok(on(&rig, &["motion", &id, "--json"])));
    assert_eq!(one[0]["class"], "MOTION");
    assert_eq!(one[0]["history"][0]["name"], "Yoi > Hikite");
    let range =
        ok(on(&rig, &["name", "--take", "1", "--part", "left_arm", "--from", "5", "--to", "15", "Yoi > Hikite"]));
    assert!(range.contains("pending=no"), "{range}");

    let status = ok(on(&rig, &["status"]));
    assert!(status.lines().any(|l| l.starts_with("device") && l.contains("connected=yes")), "{status}");
    let devices = ok(on(&rig, &["devices"]));
    assert!(devices.lines().any(|l| l.starts_with("frame_rate")), "{devices}");
    let dev = json_lines(&ok(on(&rig, &["devices", "--json"])));
    assert_eq!(dev[0]["class"], "DEVICES");
    let polled = json_lines(&ok(on(&rig, &["poll", "--json"])));
    assert_eq!(polled[0]["class"], "POLL");
    let watched = json_lines(&ok(on(&rig, &["watch", "--count", "3", "--json"])));
    assert_eq!(watched.len(), 3);
    assert!(watched.iter().all(|w| w["class"] == "FRAME"), "{watched:?}");

    // The daemon's refusal: its code and message, exit code 5.
    let out = on(&rig, &["take", "stop"]);
    assert_eq!(out.status.code(), Some(5), "{}", text(&out.stderr));
    assert_eq!(text(&out.stderr).trim(), "buyofu: no_open_take: take.stop: no take is open");
    let out = on(&rig, &["motion", "9999"]);
    assert_eq!(out.status.code(), Some(5));
    assert!(text(&out.stderr).starts_with("buyofu: no_such_motion: "), "{}", text(&out.stderr));

    // --db on the database the daemon holds.
    let db = rig.db.to_str().unwrap().to_string();
    let out = buyofu(&["motions", "--db", &db]);
    assert_eq!(out.status.code(), Some(7), "{}", text(&out.stderr));
    let msg = text(&out.stderr);
    let want = format!("the database {db} is held by a running buyofud (pid {}): use the daemon's socket", rig.pid());
    assert!(msg.contains(&want), "{msg}\nwanted: {want}");

    // Search over the query socket.
    let rebuilt = json_lines(&ok(on(&rig, &["dictionary", "rebuild", "--json"])));
    assert_eq!(rebuilt[0]["class"], "ACK", "{rebuilt:?}");
    let online = json_lines(&ok(on(&rig, &["search", "yoi > hikite", "--part", "right_arm", "--json"])));
    assert_eq!(online[0]["class"], "SEARCH", "{online:?}");
    let knn_args = ["search", "yoi > hikite", "--part", "right_arm", "--mode", "knn:3", "--json"];
    let online_knn = json_lines(&ok(on(&rig, &knn_args)));
    assert!(!online_knn[0]["hits"].as_array().unwrap().is_empty(), "{online_knn:?}");
    let online_dict = json_lines(&ok(on(&rig, &["dictionary", "--json"])));
    assert_eq!(online_dict[0]["class"], "DICTIONARY", "{online_dict:?}");
    assert!(ok(on(&rig, &["dictionary", "--part", "right_arm"])).lines().any(|l| l.starts_with("right_arm ")));
    let words = json_lines(&ok(on(&rig, &["words", "--json"])));
    assert_eq!(words[0]["class"], "WORDS");
    assert!(words[0]["words"].as_array().unwrap().iter().any(|w| w["word"] == "hikite"), "{words:?}");
    let out = on(&rig, &["search", "Gedan > Barai", "--part", "right_arm"]);
    assert_eq!(out.status.code(), Some(5));
    assert!(text(&out.stderr).starts_with("buyofu: unknown_word: "), "{}", text(&out.stderr));

    // Stopped, the database is the offline commands' again, and searching it gives what the
    // daemon gave.
    let s = rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(10));
    assert!(s.success(), "{s}");
    let res = json_lines(&ok(buyofu(&["search", "--db", &db, "yoi > hikite", "--part", "right_arm", "--json"])));
    assert_eq!(res, online, "offline and online search differ");
    let mut offline_knn = vec!["search", "--db", &db];
    offline_knn.extend(&knn_args[1..]);
    assert_eq!(json_lines(&ok(buyofu(&offline_knn))), online_knn, "offline and online knn differ");
    let r = &res[0];
    assert_eq!(r["class"], "SEARCH");
    // Words compare case-insensitively.
    assert_eq!(r["name"].as_str().unwrap().to_lowercase(), "yoi > hikite", "{r}");
    assert_eq!(r["part"], "right_arm");
    assert_eq!(r["mode"], "nearest");
    assert_eq!(r["truncated"], false);
    assert_eq!(r["key"].as_str().unwrap().len(), 30, "{r}");
    let hit = r["hits"].as_array().unwrap().iter().find(|h| h["motion"] == arm["id"]).expect("the named motion");
    for k in ["take", "part", "frames", "key", "distance", "name"] {
        assert!(hit.get(k).is_some(), "{k} missing in {hit}");
    }
    assert_eq!(hit["name"], "Yoi > Hikite");
    let table = ok(buyofu(&["search", "--db", &db, "Yoi > Hikite", "--part", "right_arm"]));
    assert!(table.to_lowercase().starts_with("search \"yoi > hikite\" part=right_arm mode=nearest\nkey "), "{table}");
    assert!(table.lines().nth(2).unwrap().starts_with("motion  take  part"), "{table}");
    let like = json_lines(&ok(buyofu(&["search", "--db", &db, "--like", &id, "--json"])));
    assert_eq!(like[0]["like"], arm["id"]);
    let out = buyofu(&["search", "--db", &db, "Gedan > Barai", "--part", "right_arm"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("unknown motion words"), "{}", text(&out.stderr));
    let offline_dict = json_lines(&ok(buyofu(&["dictionary", "--db", &db, "--json"])));
    assert_eq!(offline_dict[0], online_dict[0]["entries"], "offline and online dictionary entries differ");
    let words = ok(buyofu(&["words", "--db", &db]));
    assert!(words.lines().any(|l| l.split_whitespace().next() == Some("hikite")), "{words}");
}

#[test]
fn no_daemon_says_where_it_looked() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().to_str().unwrap();
    let out = buyofu(&["--socket-dir", d, "status"]);
    assert_eq!(out.status.code(), Some(3));
    let msg = text(&out.stderr);
    let sock = Path::new(d).join("control.sock");
    assert!(msg.starts_with(&format!("buyofu: no buyofud at {}: ", sock.display())), "{msg}");
    assert!(msg.contains("start it, or pass --socket-dir"), "{msg}");
    // The configuration's run directory is the default.
    let config = dir.path().join("c.toml");
    std::fs::write(&config, format!("[daemon]\nrun_dir = {:?}\n", dir.path().join("elsewhere"))).unwrap();
    let out = buyofu(&["--config", config.to_str().unwrap(), "takes"]);
    assert_eq!(out.status.code(), Some(3));
    assert!(text(&out.stderr).contains("elsewhere/query.sock"), "{}", text(&out.stderr));
    let help = text(&buyofu(&["--help"]).stdout);
    assert!(help.contains("Exit codes:") && help.contains("7  --db names a database"), "{help}");
}
