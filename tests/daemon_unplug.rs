//! Unplug during a take (the simulator drops its pty and makes a new one): the take goes
//! on after the reconnection with its seqs running on, the gap is recorded, and watchers
//! get DEVICE notices.

mod daemon_util;

use daemon_util::{assert_shape, calibrate, doc_examples, example, Rig, RigOptions};
use serde_json::json;
use std::time::Duration;

#[test]
fn unplug_during_a_take_records_a_gap_and_the_take_goes_on() {
    let rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut w = rig.query();
    w.ok(json!({"cmd": "watch", "frames": "none", "motions": false}));
    calibrate(&mut c, "A1");
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    std::thread::sleep(Duration::from_millis(700));
    let before = c.ok(json!({"cmd": "status"}))["take"]["frames"].as_u64().unwrap();
    rig.sim.as_ref().unwrap().unplug(Duration::from_millis(400));
    let lost = w.wait_push("DEVICE", Duration::from_secs(5));
    assert_eq!(lost["event"], "lost", "{lost}");
    assert!(lost["reason"].is_string() && lost["port"].is_string() && lost["time"].is_string(), "{lost}");
    let back = w.wait_push("DEVICE", Duration::from_secs(5));
    assert_eq!(back["event"], "reconnected", "{back}");
    let doc = doc_examples();
    assert_shape(example(&doc, "push", "DEVICE"), &lost, "DEVICE");
    assert_shape(example(&doc, "push", "DEVICE.reconnected"), &back, "DEVICE");
    std::thread::sleep(Duration::from_millis(700));
    let status = c.ok(json!({"cmd": "status"}));
    assert_eq!((status["take"]["id"].clone(), status["take"]["gaps"].clone()), (json!(1), json!(1)), "{status}");
    let mid = status["take"]["frames"].as_u64().unwrap();
    c.ok(json!({"cmd": "mark"}));
    let stop = c.ok(json!({"cmd": "take.stop"}));
    assert_eq!(stop["gaps"], 1);
    let mut q = rig.query();
    let t = q.ok(json!({"cmd": "takes"}))["takes"][0].clone();
    assert_eq!(t["state"], "closed");
    let gap = &t["gaps"][0];
    let after = gap["after_seq"].as_u64().unwrap();
    assert!(after + 1 >= before && after < mid, "gap after {after}; {before} frames before the unplug: {t}");
    assert!(gap["ms"].as_u64().unwrap() >= 400, "{gap}");
    // Frames went on after the gap, numbered on.
    assert!(t["frames"].as_u64().unwrap() > after + 10, "{t}");
    let dev = q.ok(json!({"cmd": "devices"}));
    assert_eq!(dev["devices"][0]["reconnects"], 1, "{dev}");
    assert_eq!(dev["devices"][0]["connected"], true, "{dev}");
    assert!(dev["devices"][0]["last_error"].is_string(), "{dev}");
    // The motions span the gap: cut from frame 0 to the mark.
    let m = q.ok(json!({"cmd": "motions", "take": 1, "part": "head"}));
    assert_eq!(m["motions"][0]["frames"][0], 0);
    assert!(m["motions"][0]["frames"][1].as_u64().unwrap() > after, "{m}");
}
