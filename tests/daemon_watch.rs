//! Watchers: FRAME (raw, standardized, decimated) and MOTION pushes; a watcher that never
//! reads does not slow capture (frames still stored at full rate) and is disconnected; a
//! slow one gets LAG with the count of what it missed.

mod daemon_util;

use daemon_util::{assert_shape, calibrate, doc_examples, example, small_receive_buffer, Client, Rig, RigOptions};
use serde_json::json;
use std::os::unix::net::UnixStream;
use std::time::{Duration, Instant};

#[test]
fn stuck_and_slow_watchers_do_not_slow_capture() {
    let extra = "[watch]\nqueue = 16\nstuck_ms = 600\nsend_buffer = 4096\n";
    let rig = Rig::start(RigOptions { extra: extra.into(), ..RigOptions::default() });
    let mut c = rig.control();
    calibrate(&mut c, "A1");

    // A watcher that never reads, and one that reads a line every 150 ms.
    let stuck_sock = UnixStream::connect(rig.query_path()).unwrap();
    small_receive_buffer(&stuck_sock);
    let mut stuck = Client::on(stuck_sock);
    stuck.ok(json!({"cmd": "watch", "frames": "standardized"}));
    let slow_sock = UnixStream::connect(rig.query_path()).unwrap();
    small_receive_buffer(&slow_sock);
    let mut slow = Client::on(slow_sock);
    slow.ok(json!({"cmd": "watch", "frames": "raw"}));
    let slow_reader = std::thread::spawn(move || {
        let deadline = Instant::now() + Duration::from_secs(4);
        let mut lags = Vec::new();
        while Instant::now() < deadline {
            match slow.line() {
                Some(v) if v["class"] == "LAG" => lags.push(v),
                Some(_) => {}
                None => break,
            }
            std::thread::sleep(Duration::from_millis(150));
        }
        lags
    });

    let t0 = Instant::now();
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    std::thread::sleep(Duration::from_millis(3000));
    let stop = c.ok(json!({"cmd": "take.stop"}));
    let elapsed = t0.elapsed().as_secs_f64();
    let frames = stop["frames"].as_u64().unwrap() as f64;
    // Full rate: 30 fps, nothing dropped on the way to the pipeline thread.
    assert!(frames >= 0.93 * 30.0 * elapsed, "{frames} frames in {elapsed:.2} s");
    let mut q = rig.query();
    let dev = q.ok(json!({"cmd": "devices"}));
    assert_eq!(dev["devices"][0]["overflow"], 0, "{dev}");
    assert!(dev["devices"][0]["frame_rate"].as_f64().unwrap() > 27.0, "{dev}");

    let lags = slow_reader.join().unwrap();
    assert!(!lags.is_empty(), "the slow watcher got no LAG");
    assert!(lags.iter().all(|l| l["dropped"].as_u64().unwrap() > 0), "{lags:?}");
    assert_shape(example(&doc_examples(), "push", "LAG"), &lags[0], "LAG");
    // The stuck watcher was disconnected: what it has buffered ends with the close.
    let lines = stuck.read_to_close(Duration::from_secs(3)).expect("the stuck watcher was disconnected");
    assert!(!lines.is_empty());
    let status = c.ok(json!({"cmd": "status"}));
    assert!(status["watchers"].as_u64().unwrap() <= 1, "{status}");
}

/// The next FRAME for which `pred` holds (within a few seconds).
fn frame_where(c: &mut Client, pred: impl Fn(&serde_json::Value) -> bool) -> serde_json::Value {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        let f = c.wait_push("FRAME", Duration::from_secs(3));
        if pred(&f) {
            return f;
        }
        assert!(Instant::now() < deadline, "no such frame; last {f}");
    }
}

#[test]
fn frames_standardized_decimated_and_motions_are_pushed() {
    let rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut raw = rig.query();
    let mut std = rig.query();
    let mut dec = rig.query();
    // Before any calibration, standardized frames have no samples.
    let ack = std.ok(json!({"cmd": "watch", "frames": "standardized", "motions": false}));
    assert_eq!((ack["frames"].clone(), ack["motions"].clone()), (json!("standardized"), json!(false)));
    let f = std.wait_push("FRAME", Duration::from_secs(3));
    assert!(f["take"].is_null() && f["sensors"].is_null(), "{f}");
    calibrate(&mut c, "A1");
    raw.ok(json!({"cmd": "watch"}));
    dec.ok(json!({"cmd": "watch", "frames": "raw", "decimate": 10, "motions": false}));
    // Between takes, frames are watched (standardized with the actor just calibrated).
    let f = frame_where(&mut std, |f| !f["sensors"].is_null());
    assert!(f["take"].is_null() && f["sensors"][0]["valid"] == true, "{f}");

    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    std::thread::sleep(Duration::from_millis(700));
    let mark = c.ok(json!({"cmd": "mark"}));
    let ids: Vec<u64> = mark["motions"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap()).collect();
    let mut pushed = Vec::new();
    while pushed.len() < ids.len() {
        let m = raw.wait_push("MOTION", Duration::from_secs(3));
        pushed.push(m["motion"]["id"].as_u64().unwrap());
        assert_eq!(m["motion"]["take"], 1);
    }
    assert_eq!(pushed, ids);
    let r = frame_where(&mut raw, |f| f["take"] == 1);
    assert_eq!(r["kind"], "raw");
    assert_eq!(r["sensors"].as_array().unwrap().len(), 15);
    let s = frame_where(&mut std, |f| f["take"] == 1);
    assert_eq!(s["kind"], "standardized");
    assert_eq!(s["sensors"][2]["site"], "waist");
    let mut seqs = Vec::new();
    while seqs.len() < 3 {
        let f = dec.wait_push("FRAME", Duration::from_secs(3));
        if f["take"] == 1 {
            seqs.push(f["seq"].as_u64().unwrap());
        }
    }
    assert!(seqs.windows(2).all(|w| w[1] - w[0] == 10), "decimate 10: {seqs:?}");
    // Watching changes on the fly: no frames now, motions still.
    let ack = raw.ok(json!({"cmd": "watch", "frames": "none"}));
    assert_eq!(ack["frames"], "none");
    raw.pushes.clear();
    c.ok(json!({"cmd": "take.stop"}));
    let m = raw.wait_push("MOTION", Duration::from_secs(3));
    assert_eq!(m["motion"]["take"], 1);
    assert!(raw.pushes.iter().all(|p| p["class"] != "FRAME"));
}
