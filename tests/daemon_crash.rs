//! Crash safety, live: SIGKILL of buyofud during a take, then a restart — every frame
//! flushed before the kill is there (equal to what a watcher saw), the take is
//! interrupted, the daemon serves again. SIGTERM closes the take cleanly, its last
//! motions cut.

mod daemon_util;

use buyofu::store::{Store, TakeId};
use daemon_util::{calibrate, Client, Rig, RigOptions};
use serde_json::{json, Value};
use std::time::{Duration, Instant};

/// Reads FRAME pushes of `take` for `d`; (seq, raw sensors) of each.
fn watch_frames(w: &mut Client, take: u64, d: Duration) -> Vec<(u64, Value)> {
    let deadline = Instant::now() + d;
    let mut out = Vec::new();
    while Instant::now() < deadline {
        let f = w.wait_push("FRAME", Duration::from_secs(5));
        if f["take"] == take {
            out.push((f["seq"].as_u64().unwrap(), f["sensors"].clone()));
        }
    }
    out
}

/// A daemon with A1 calibrated and take 1 open, a control client and a raw-frame watcher.
fn take_under_watch() -> (Rig, Client, Client) {
    let rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut w = rig.query();
    w.ok(json!({"cmd": "watch", "frames": "raw", "motions": false}));
    calibrate(&mut c, "A1");
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    (rig, c, w)
}

#[test]
fn sigkill_during_a_take_keeps_every_flushed_frame() {
    let (mut rig, mut c, mut w) = take_under_watch();
    let mut seen = watch_frames(&mut w, 1, Duration::from_millis(1000));
    let flushed = c.ok(json!({"cmd": "flush"}))["frames"].as_u64().unwrap();
    seen.extend(watch_frames(&mut w, 1, Duration::from_millis(700)));
    rig.kill();
    let watched = seen.len() as u64;
    assert!(watched > 40 && flushed > 20, "watched {watched}, flushed {flushed}");

    // Restart: the take is interrupted with its frames; the daemon serves.
    rig.start_daemon();
    rig.wait_connected(Duration::from_secs(10));
    let mut q = rig.query();
    let takes = q.ok(json!({"cmd": "takes"}));
    let t = &takes["takes"][0];
    assert_eq!(t["state"], "interrupted", "{t}");
    let stored = t["frames"].as_u64().unwrap();
    assert!(stored >= flushed, "{stored} frames stored, {flushed} were flushed before the kill");
    // Flushed at least every 200 ms: at most ~7 frames (and the watcher's lag) were lost.
    assert!(stored + 10 >= watched, "{stored} frames stored, {watched} watched before the kill");
    assert!(std::fs::read_to_string(&rig.log).unwrap().contains("now interrupted"));
    let mut c = rig.control();
    let next = c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    assert_eq!(next["take"], 2, "ids go on after the crash: {next}");
    std::thread::sleep(Duration::from_millis(300));
    c.ok(json!({"cmd": "take.stop"}));
    assert!(rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(10)).success());

    // The stored frames are the frames the watcher saw, bit for bit.
    let store = Store::open(&rig.db).unwrap();
    let frames: Vec<_> = store.frames(TakeId(1)).map(|r| r.unwrap()).collect();
    assert_eq!(frames.len() as u64, stored);
    let mut compared = 0;
    for (seq, sensors) in &seen {
        let Some((s, f)) = frames.get(*seq as usize) else { continue };
        assert_eq!(s, seq);
        for (i, sample) in f.samples().iter().enumerate() {
            let pos = &sensors[i]["pos"];
            let got = [sample.pose.pos.x, sample.pose.pos.y, sample.pose.pos.z];
            for k in 0..3 {
                assert_eq!(pos[k].as_f64().unwrap() as f32, got[k], "take 1 frame {seq} sensor {i}");
            }
        }
        compared += 1;
    }
    assert!(compared as u64 >= flushed, "compared {compared}");
}

#[test]
fn sigterm_closes_the_open_take_cleanly() {
    let (mut rig, mut c, mut w) = take_under_watch();
    let mut seen = watch_frames(&mut w, 1, Duration::from_millis(600));
    let mark = c.ok(json!({"cmd": "mark"}))["seq"].as_u64().unwrap();
    seen.extend(watch_frames(&mut w, 1, Duration::from_millis(400)));
    let status = rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(10));
    assert!(status.success(), "{status}");
    let watched = seen.len() as u64;

    rig.start_daemon();
    let mut q = rig.query();
    let t = q.ok(json!({"cmd": "takes"}))["takes"][0].clone();
    assert_eq!(t["state"], "closed", "{t}");
    assert!(t["stopped"].is_string());
    let frames = t["frames"].as_u64().unwrap();
    assert!(frames >= watched, "{frames} stored, {watched} watched");
    // The motions in progress were cut at the end of the take.
    let motions = q.ok(json!({"cmd": "motions", "take": 1}));
    let ends: Vec<(u64, u64)> = motions["motions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m["frames"][0].as_u64().unwrap(), m["frames"][1].as_u64().unwrap()))
        .collect();
    assert_eq!(ends.iter().filter(|&&(s, e)| s == mark && e == frames).count(), 5, "{motions}");
}

#[test]
fn a_link_that_dies_ends_the_daemon_with_a_failure_status_saying_why() {
    // A real fault: the raw byte log cannot be written, so the link task ends at once; the
    // pipeline thread sees its frame channel close. Serving on would help no one: systemd's
    // Restart=on-failure needs a failure status.
    let rig = Rig::prepare(&RigOptions {
        settings: &[("tracker", "raw_log = \"/nonexistent-buyofu-dir/raw.log\"")],
        ..RigOptions::default()
    });
    let mut child = rig
        .command()
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::fs::File::create(&rig.log).unwrap())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("buyofud serves on without its link:\n{}", rig.log_text());
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let log = std::fs::read_to_string(&rig.log).unwrap();
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("the link ended") && log.contains("/nonexistent-buyofu-dir/raw.log"), "{log}");
    assert!(log.contains("so that systemd restarts it"), "{log}");
    assert!(!rig.control_path().exists(), "the sockets it bound are removed");
}
