//! A full operator session against the simulator over real sockets: calibrate, take.start,
//! marks, take.stop, names, queries; the motions and keys equal those of the same stored
//! frames run through the pipeline offline; discard hides, purge deletes. And a take
//! started before its actor was calibrated: raw frames only, then cutting once calibrated.

mod daemon_util;

use buyofu::part::Part;
use buyofu::pipeline::{Pipeline, PipelineConfig};
use buyofu::segment::BoundaryMode;
use buyofu::site::SiteMap;
use buyofu::standardize::StandardModel;
use buyofu::store::{Store, TakeId};
use daemon_util::{calibrate, Rig, RigOptions};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::time::Duration;

fn sleep_ms(ms: u64) {
    std::thread::sleep(Duration::from_millis(ms));
}

/// (part, start, end) → key of every motion in a MOTIONS reply.
fn keyed(motions: &Value) -> BTreeMap<(String, u64, u64), String> {
    motions["motions"]
        .as_array()
        .expect("motions")
        .iter()
        .map(|m| {
            let f = &m["frames"];
            (
                (m["part"].as_str().unwrap().to_string(), f[0].as_u64().unwrap(), f[1].as_u64().unwrap()),
                m["key"].as_str().unwrap().to_string(),
            )
        })
        .collect()
}

#[test]
fn operator_session_gives_the_motions_of_the_stored_frames() {
    let mut rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut q = rig.query();
    let cal = calibrate(&mut c, "A1");
    assert!(cal["calibration"]["trunk_length"].as_f64().unwrap() > 0.3, "{cal}");

    let start = c.ok(json!({"cmd": "take.start", "actor": "A1", "label": "kata"}));
    assert_eq!((start["take"].clone(), start["calibrated"].clone()), (json!(1), json!(true)), "{start}");
    assert!(start.get("warning").is_none());
    c.err(json!({"cmd": "take.start", "actor": "A1"}), "take_open");
    sleep_ms(1200);
    let m1 = c.ok(json!({"cmd": "mark"}));
    assert_eq!(m1["motions"].as_array().unwrap().len(), 5, "{m1}");
    let a = m1["seq"].as_u64().unwrap();
    sleep_ms(800);
    let m2 = c.ok(json!({"cmd": "mark", "part": "right_arm"}));
    assert_eq!(m2["motions"].as_array().unwrap().len(), 1, "{m2}");
    let b = m2["seq"].as_u64().unwrap();
    let status = c.ok(json!({"cmd": "status"}));
    assert_eq!(status["take"]["id"], 1);
    assert_eq!(status["take"]["calibrated"], true);
    sleep_ms(500);
    let stop = c.ok(json!({"cmd": "take.stop"}));
    let frames = stop["frames"].as_u64().unwrap();
    assert!(frames > b + 5, "{stop}");
    assert_eq!(stop["motions"], 11, "{stop}");
    c.err(json!({"cmd": "take.stop"}), "no_open_take");

    // takes: the record of the take, with the operator's uid.
    let takes = q.ok(json!({"cmd": "takes"}));
    let t = &takes["takes"][0];
    assert_eq!((t["id"].clone(), t["state"].clone(), t["frames"].clone()), (json!(1), json!("closed"), json!(frames)));
    assert_eq!((t["actor"].clone(), t["label"].clone(), t["uid"].clone()), (json!("A1"), json!("kata"), json!(0)));
    assert!(t["started"].as_str().unwrap().ends_with('Z') && t["stopped"].is_string(), "{t}");

    // motions: exactly the marked ranges, per part.
    let all = q.ok(json!({"cmd": "motions", "take": 1}));
    let got = keyed(&all);
    let mut want: Vec<(String, u64, u64)> = Vec::new();
    for p in Part::ALL {
        if p == Part::RightArm {
            want.extend([(p.name().into(), 0, a), (p.name().into(), a, b), (p.name().into(), b, frames)]);
        } else {
            want.extend([(p.name().into(), 0, a), (p.name().into(), a, frames)]);
        }
    }
    want.sort();
    assert_eq!(got.keys().cloned().collect::<Vec<_>>(), want);
    // Paging by cursor gives the same motions.
    let page1 = q.ok(json!({"cmd": "motions", "take": 1, "limit": 4}));
    assert_eq!(page1["motions"].as_array().unwrap().len(), 4);
    let next = page1["next"].as_u64().expect("a cursor");
    let page2 = q.ok(json!({"cmd": "motions", "take": 1, "cursor": next, "limit": 1000}));
    assert_eq!(page2["motions"].as_array().unwrap().len(), 7);
    assert!(page2["next"].is_null());
    let arms = q.ok(json!({"cmd": "motions", "part": "right_arm"}));
    assert_eq!(arms["motions"].as_array().unwrap().len(), 3);

    // motion: the record, and its frames raw and standardized.
    let id = all["motions"][0]["id"].as_u64().unwrap();
    let one = q.ok(json!({"cmd": "motion", "motion": id, "frames": "raw"}));
    assert_eq!(one["class"], "MOTION");
    let (s, e) = (one["motion"]["frames"][0].as_u64().unwrap(), one["motion"]["frames"][1].as_u64().unwrap());
    let raw = one["frames"].as_array().unwrap();
    assert_eq!(raw.len() as u64, e - s);
    assert_eq!(raw[0]["seq"], s);
    assert_eq!(raw[0]["sensors"].as_array().unwrap().len(), 15);
    let std = q.ok(json!({"cmd": "motion", "motion": id, "frames": "standardized"}));
    assert_eq!(std["frames"].as_array().unwrap().len() as u64, e - s);
    assert_eq!(std["frames"][0]["sensors"][0]["site"], "head");
    // The request id names the motion when "motion" is absent.
    let by_id = q.send(&json!({"cmd": "motion", "id": id}));
    assert_eq!((by_id["id"].clone(), by_id["motion"]["id"].clone()), (json!(id), json!(id)));

    // Names: a motion renamed keeps its history; a range of the closed take is cut from
    // its stored frames with the key the live pipeline gives the same frames.
    let arm = all["motions"].as_array().unwrap().iter().find(|m| m["part"] == "right_arm").unwrap()["id"].clone();
    c.ok(json!({"cmd": "name", "motion": arm, "name": "Hikite > ChudanUke"}));
    let renamed = c.ok(json!({"cmd": "name", "motion": arm, "name": "Hikite > SeikenChudanTsuki"}));
    assert_eq!(renamed["previous"], "Hikite > ChudanUke");
    assert_eq!(renamed["history"], 2);
    let hist = q.ok(json!({"cmd": "motion", "motion": arm}));
    assert_eq!(hist["motion"]["name"], "Hikite > SeikenChudanTsuki");
    assert_eq!(hist["history"].as_array().unwrap().len(), 2);
    assert_eq!(hist["history"][0]["uid"], 0);
    let ranged =
        c.ok(json!({"cmd": "name", "take": 1, "part": "right_arm", "from": a, "to": b, "name": "Jodan > Gedan"}));
    let rid = ranged["motions"][0].as_u64().unwrap();
    let r = q.ok(json!({"cmd": "motion", "motion": rid}));
    assert_eq!(r["motion"]["source"], "label");
    assert_eq!(r["motion"]["name"], "Jodan > Gedan");
    assert_eq!(r["motion"]["key"], got[&("right_arm".to_string(), a, b)], "cut from stored frames: {r}");
    let named = q.ok(json!({"cmd": "motions", "name": "Jodan > Gedan"}));
    assert_eq!(named["motions"].as_array().unwrap().len(), 1);

    // Discard hides the take from the motions of all takes; purge deletes it.
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    sleep_ms(300);
    c.ok(json!({"cmd": "mark"}));
    c.ok(json!({"cmd": "take.stop"}));
    c.err(json!({"cmd": "take.purge", "take": 2}), "bad_state");
    let d = c.ok(json!({"cmd": "take.discard", "take": 2}));
    assert_eq!(d["state"], "discarded");
    let visible = q.ok(json!({"cmd": "motions", "limit": 1000}));
    assert!(visible["motions"].as_array().unwrap().iter().all(|m| m["take"] == 1), "{visible}");
    assert!(!q.ok(json!({"cmd": "motions", "take": 2}))["motions"].as_array().unwrap().is_empty());
    c.ok(json!({"cmd": "take.purge", "take": 2}));
    q.err(json!({"cmd": "motions", "take": 2}), "no_such_take");
    assert_eq!(q.ok(json!({"cmd": "takes"}))["takes"].as_array().unwrap().len(), 1);

    // The same stored frames through the pipeline offline, with the same marks.
    let status = rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(10));
    assert!(status.success(), "{status}");
    let store = Store::open(&rig.db).unwrap();
    let take = store.take(TakeId(1)).unwrap().unwrap();
    let cfg = PipelineConfig { boundaries: BoundaryMode::Supplied, ..PipelineConfig::default() };
    let mut p =
        Pipeline::new(&cfg, &StandardModel::default(), take.calibration.unwrap(), &SiteMap::default(), None).unwrap();
    let mut cut = Vec::new();
    for r in store.frames(TakeId(1)) {
        let (seq, f) = r.unwrap();
        p.push(&f, &mut cut);
        if seq == a {
            p.mark(None, &mut cut);
        }
        if seq == b {
            p.mark(Some(Part::RightArm), &mut cut);
        }
    }
    p.finish(&mut cut);
    let offline: BTreeMap<(String, u64, u64), String> =
        cut.iter().map(|m| ((m.part.name().to_string(), m.start, m.end), m.key.to_string())).collect();
    assert_eq!(offline, got, "live motions and keys differ from the stored frames run offline");
}

#[test]
fn a_take_of_an_uncalibrated_actor_stores_raw_frames_and_cuts_once_calibrated() {
    // Standing still all the time: calibration succeeds whenever asked.
    let rig = Rig::start(RigOptions { still_s: 1.0e6, ..RigOptions::default() });
    let mut c = rig.control();
    let mut q = rig.query();
    let start = c.ok(json!({"cmd": "take.start", "actor": "B2"}));
    assert_eq!(start["calibrated"], false);
    assert!(start["warning"].as_str().unwrap().contains("not calibrated"), "{start}");
    let status = c.ok(json!({"cmd": "status"}));
    assert_eq!(status["take"]["calibrated"], false);
    assert!(status["take"]["warning"].as_str().unwrap().contains("calibrate"), "{status}");
    sleep_ms(500);
    c.err(json!({"cmd": "mark"}), "not_calibrated");
    c.err(json!({"cmd": "name", "take": 1, "from": 0, "to": 10, "name": "A > B"}), "not_calibrated");

    let cal = calibrate(&mut c, "B2");
    assert_eq!(cal["take"], 1, "{cal}");
    let from = cal["cutting_from"].as_u64().unwrap();
    assert!(from > 10, "{cal}");
    sleep_ms(600);
    let m = c.ok(json!({"cmd": "mark"}));
    let at = m["seq"].as_u64().unwrap();
    assert_eq!(m["motions"].as_array().unwrap().len(), 5, "{m}");
    // A range still to come is cut when its last frame arrives.
    let later = c.ok(json!({"cmd": "name", "take": 1, "part": "head", "from": at, "to": at + 9, "name": "Mae > Yoko"}));
    assert_eq!(later["pending"], true);
    // A range already stored is cut at once.
    let past =
        c.ok(json!({"cmd": "name", "take": 1, "part": "legs", "from": from, "to": at, "name": "Zenkutsu > Kiba"}));
    assert_eq!((past["pending"].clone(), past["motions"].as_array().unwrap().len()), (json!(false), 1));
    sleep_ms(600);
    let stop = c.ok(json!({"cmd": "take.stop"}));
    assert!(stop["frames"].as_u64().unwrap() > at + 9);
    let motions = q.ok(json!({"cmd": "motions", "take": 1}));
    let ms = motions["motions"].as_array().unwrap();
    assert!(ms.iter().all(|m| m["frames"][0].as_u64().unwrap() >= from), "{motions}");
    assert!(ms.iter().any(|m| m["name"] == "Mae > Yoko" && m["frames"] == json!([at, at + 9]) && m["part"] == "head"));
    assert!(ms.iter().any(|m| m["name"] == "Zenkutsu > Kiba" && m["frames"] == json!([from, at])));
    // The take records the calibration; the next take of the actor cuts from frame 0.
    let t = &q.ok(json!({"cmd": "takes"}))["takes"][0];
    assert_eq!(t["calibrated"], true);
    let next = c.ok(json!({"cmd": "take.start", "actor": "B2"}));
    assert_eq!(next["calibrated"], true);
    let status = c.ok(json!({"cmd": "status"}));
    assert!(status["actors"].as_array().unwrap().iter().any(|a| a["actor"] == "B2"));
    // Discarding the open take ends it: its frames kept, no take open any more.
    sleep_ms(300);
    let d = c.ok(json!({"cmd": "take.discard", "take": 2}));
    assert_eq!(d["state"], "discarded");
    assert!(d["frames"].as_u64().unwrap() > 3, "{d}");
    assert!(c.ok(json!({"cmd": "status"}))["take"].is_null());
    c.err(json!({"cmd": "mark"}), "no_open_take");
    let t = &q.ok(json!({"cmd": "takes"}))["takes"][1];
    assert_eq!((t["state"].clone(), t["frames"].clone()), (json!("discarded"), d["frames"].clone()));
}

#[test]
fn rekey_rewrites_every_key_and_later_takes_use_the_new_parameters() {
    let rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut q = rig.query();
    calibrate(&mut c, "A1");
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    sleep_ms(500);
    c.ok(json!({"cmd": "mark"}));
    sleep_ms(300);
    c.ok(json!({"cmd": "take.stop"}));
    let before = q.ok(json!({"cmd": "motions"}));
    assert!(before["motions"].as_array().unwrap().iter().all(|m| m["key"].as_str().unwrap().len() == 30));
    let r = c.ok(json!({"cmd": "rekey", "n": 4, "m": 7}));
    assert_eq!((r["motions"].clone(), r["skipped"].clone()), (json!(10), json!(0)), "{r}");
    let progress: Vec<&Value> = c.pushes.iter().filter(|p| p["class"] == "PROGRESS").collect();
    assert!(!progress.is_empty() && progress.last().unwrap()["done"] == 10, "{progress:?}");
    let after = q.ok(json!({"cmd": "motions"}));
    let ids = |v: &Value| v["motions"].as_array().unwrap().iter().map(|m| m["id"].clone()).collect::<Vec<_>>();
    assert_eq!(ids(&before), ids(&after), "rekey keeps the motions");
    assert!(after["motions"].as_array().unwrap().iter().all(|m| m["key"].as_str().unwrap().len() == 24), "{after}");
    assert_eq!(c.ok(json!({"cmd": "status"}))["params"], json!({"n": 4, "m": 7}));
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    sleep_ms(300);
    let m = c.ok(json!({"cmd": "mark", "part": "head"}));
    let id = m["motions"][0].as_u64().unwrap();
    let rec = q.ok(json!({"cmd": "motion", "motion": id}));
    assert_eq!(rec["motion"]["key"].as_str().unwrap().len(), 24, "{rec}");
}
