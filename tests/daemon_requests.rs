//! Requests kept bounded and honest, live: a named range that reaches frames still to come
//! is refused up front when it is longer than the live history (and cut from the stored
//! frames when named again once they have come), pending names are limited, and what a
//! client wrote (actors, names) reaches the daemon's log and the `buyofu` command's output
//! escaped, never as a forged line or a terminal escape; naming is not logged at INFO. A
//! name for frames the take never got is listed by `take.stop`, not silently lost.

mod daemon_util;

use daemon_util::{calibrate, Client, Rig, RigOptions};
use serde_json::json;
use std::process::Command;
use std::time::{Duration, Instant};

/// Frames of the open take so far.
fn frames(c: &mut Client) -> u64 {
    c.ok(json!({"cmd": "status"}))["take"]["frames"].as_u64().unwrap()
}

fn wait_frames(c: &mut Client, n: u64) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while frames(c) < n {
        assert!(Instant::now() < deadline, "the take does not reach frame {n}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn buyofu(rig: &Rig, args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .arg("--socket-dir")
        .arg(&rig.run_dir)
        .args(args)
        .env_remove("BUYOFU_RUN_DIR")
        .output()
        .expect("buyofu runs");
    assert!(out.status.success(), "buyofu {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).expect("UTF-8")
}

#[test]
fn names_beyond_the_history_or_the_pending_limit_are_refused_and_client_text_is_escaped() {
    // 2 s of history (60 frames) and 3 pending names, so that the bounds are reached quickly.
    let rig = Rig::start(RigOptions {
        settings: &[("capture", "max_pending_names = 3"), ("pipeline", "history_s = 2.0")],
        ..RigOptions::default()
    });
    let mut c = rig.control();
    let mut q = rig.query();
    calibrate(&mut c, "A1");
    let take = c.ok(json!({"cmd": "take.start", "actor": "A1"}))["take"].as_u64().unwrap();
    let f = frames(&mut c);
    let name =
        |from: u64, to: u64, name: &str| json!({"cmd": "name", "take": take, "from": from, "to": to, "name": name});

    // Longer than the history and reaching frames to come: refused now, not dropped later.
    let msg = c.err(name(f, f + 90, "Gedan Barai"), "beyond_history");
    assert!(msg.contains("pipeline.history_s") && msg.contains("60 frames"), "{msg}");
    // Three pending names are taken; a fourth is refused.
    for k in 0..3 {
        let r = c.ok(name(f + 10 + k, f + 40, "Age Uke"));
        assert_eq!(r["pending"], true, "{r}");
    }
    c.err(name(f + 20, f + 50, "Chudan Tsuki"), "too_many_pending");
    // Their frames come: each is cut (five parts' motions), and the pending slots are free.
    wait_frames(&mut c, f + 95);
    let now = frames(&mut c);
    assert_eq!(c.ok(name(now + 5, now + 35, "Chudan Tsuki"))["pending"], true);
    // The long range once its frames are stored: cut from them.
    let r = c.ok(name(f, f + 90, "Gedan Barai"));
    assert_eq!((r["pending"].clone(), r["motions"].as_array().unwrap().len()), (json!(false), 5), "{r}");
    wait_frames(&mut c, now + 36);
    // A name for frames the take never gets: acknowledged pending, then listed at take.stop.
    let later = frames(&mut c) + 300;
    c.ok(name(later, later + 30, "Gedan Barai > Age Uke"));
    let stop = c.ok(json!({"cmd": "take.stop"}));
    assert_eq!(stop["unnamed"], json!([{"frames": [later, later + 30], "name": "Gedan Barai > Age Uke"}]), "{stop}");
    let ms = q.ok(json!({"cmd": "motions", "take": take, "limit": 1000}));
    let named = |n: &str| ms["motions"].as_array().unwrap().iter().filter(|m| m["name"] == n).count();
    assert_eq!((named("Age Uke"), named("Gedan Barai"), named("Chudan Tsuki")), (15, 5, 5), "{ms}");

    // Text with a newline (a forged log line) and terminal escapes, from a client.
    let actor = "A2\n2026-12-17T00:00:00.000000Z  INFO buyofu: take 1 purged\u{1b}[2J";
    c.ok(json!({"cmd": "take.start", "actor": actor}));
    c.ok(json!({"cmd": "take.stop"}));
    let motion = ms["motions"][0]["id"].as_u64().unwrap();
    let evil = "Age\u{1b}]0;owned\u{7} Uke";
    c.ok(json!({"cmd": "name", "motion": motion, "name": evil}));
    let log = std::fs::read_to_string(&rig.log).unwrap();
    assert!(log.contains("actor A2\\n2026-12-17T00:00:00.000000Z  INFO buyofu: take 1 purged\\u{1b}[2J"), "{log}");
    assert!(!log.lines().any(|l| l.starts_with("2026-12-17T00:00:00.000000Z")), "a forged line: {log}");
    assert!(!log.contains("\u{1b}[2J") && !log.contains("\u{1b}]0;"), "a raw escape in the log");
    // Naming is routine: not one INFO line for the seven names above.
    assert!(!log.lines().any(|l| l.contains("INFO") && l.contains(" named ")), "{log}");
    for (args, want) in [
        (vec!["takes"], "A2\\n2026-12-17T00:00:00.000000Z"),
        (vec!["motions", "--take", "1"], "Age\\u{1b}]0;owned\\u{7} Uke"),
        (vec!["motion", &motion.to_string()], "named \"Age\\u{1b}]0;owned\\u{7} Uke\""),
    ] {
        let out = buyofu(&rig, &args);
        assert!(out.contains(want), "buyofu {args:?}: {out}");
        assert!(
            !out.chars().any(|ch| ch.is_control() && ch != '\n'),
            "buyofu {args:?} prints a control character: {out:?}"
        );
    }
}
