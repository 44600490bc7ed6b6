//! The range search (`"mode":"ranges"`) through the query socket, on takes recorded live
//! from the simulator's synthetic performer: some ranges of one take named as wholes (the
//! teachers), another take searched; then the same search offline (`buyofu search --db …
//! --mode ranges --json`) gives the same object. Refusals carry their codes.

mod daemon_util;

use daemon_util::{calibrate, Client, Rig, RigOptions};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::process::Command;
use std::time::Duration;

fn sleep_ms(ms: u64) {
    std::thread::sleep(Duration::from_millis(ms));
}

/// Records a take with `marks` whole-body marks `gap_ms` apart.
fn record(c: &mut Client, marks: usize, gap_ms: u64) -> u64 {
    let take = c.ok(json!({"cmd": "take.start", "actor": "A1"}))["take"].as_u64().unwrap();
    for _ in 0..marks {
        sleep_ms(gap_ms);
        c.ok(json!({"cmd": "mark"}));
    }
    sleep_ms(gap_ms);
    c.ok(json!({"cmd": "take.stop"}));
    take
}

/// The motions of a take: (id, start, end).
fn motions_of(q: &mut Client, take: u64) -> Vec<(u64, u64, u64)> {
    let r = q.ok(json!({"cmd": "motions", "take": take, "limit": 1000}));
    r["motions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m["id"].as_u64().unwrap(), m["frames"][0].as_u64().unwrap(), m["frames"][1].as_u64().unwrap()))
        .collect()
}

/// Ranges of a take all five parts share, in order.
fn shared_ranges(ms: &[(u64, u64, u64)]) -> Vec<(u64, u64)> {
    let mut by: BTreeMap<(u64, u64), usize> = BTreeMap::new();
    for (_, s, e) in ms {
        *by.entry((*s, *e)).or_default() += 1;
    }
    by.into_iter().filter(|(_, n)| *n == 5).map(|(r, _)| r).collect()
}

fn without_id(mut v: Value) -> Value {
    v.as_object_mut().unwrap().remove("id");
    v
}

const NAMES: [&str; 3] = ["Age Uke", "Gedan Barai > Age Uke", "Chudan Tsuki"];

#[test]
fn range_search_finds_named_ranges_in_another_take_online_and_offline_alike() {
    // Travel weighed beside the keys, as `[pipeline] travel` asks: offline reads the same file.
    search_online_and_offline(&[("pipeline", "travel = 1.0")], true);
}

/// The same with poses compared: the teachers' own ranges are found (at distance 0), and
/// offline reads the comparison from the same file (keys would give other distances).
#[test]
fn range_search_by_poses_is_the_same_online_and_offline() {
    search_online_and_offline(
        &[("pipeline", "travel = 0.5"), ("pipeline", "compare = \"poses\""), ("pipeline", "rotation = 0.3")],
        false,
    );
}

/// Teachers named in one take, another searched, online then offline. `in_take_2`: a name
/// taught by take 1 must be found in take 2 too.
fn search_online_and_offline(settings: &'static [(&'static str, &'static str)], in_take_2: bool) {
    let mut rig = Rig::start(RigOptions { settings, ..RigOptions::default() });
    let mut c = rig.control();
    let mut q = rig.query();
    calibrate(&mut c, "A1");
    // Past the still stretch: the performer moves, keys differ.
    sleep_ms(3200);

    // Take 1: whole-body marks; its first ranges named (all five parts' motions), the teachers.
    let t1 = record(&mut c, 6, 300);
    let ms1 = motions_of(&mut q, t1);
    let ranges1 = shared_ranges(&ms1);
    assert!(ranges1.len() >= 6, "{ranges1:?}");
    let search = |take: Option<u64>, name: &str| {
        let mut r = json!({"cmd": "search", "name": name, "mode": "ranges", "part": "body", "limit": 1000});
        if let Some(t) = take {
            r["take"] = json!(t);
        }
        r
    };
    // Before any name: nothing teaches the name.
    q.err(search(Some(t1), "Age Uke"), "not_taught");
    for (i, r) in ranges1.iter().take(6).enumerate() {
        for (id, s, e) in &ms1 {
            if (*s, *e) == *r {
                c.ok(json!({"cmd": "name", "motion": id, "name": NAMES[i % 3]}));
            }
        }
    }

    // Take 2: the database, unnamed.
    let t2 = record(&mut c, 6, 300);
    let ms2 = motions_of(&mut q, t2);

    // The take searched on its own: hits in it, non-overlapping, best first, each with the
    // motions overlapping its range.
    let r = q.ok(search(Some(t2), "Age Uke"));
    assert_eq!(
        (r["class"].as_str(), r["mode"].as_str(), r["part"].as_str()),
        (Some("SEARCH"), Some("ranges"), Some("body"))
    );
    assert_eq!(r["name"], "age uke");
    assert_eq!(r["takes"], json!([t2]), "{r}");
    let hits = r["hits"].as_array().unwrap();
    assert!(!in_take_2 || !hits.is_empty(), "no range of take {t2} found for a name taught by take {t1}: {r}");
    let mut last = 0.0;
    let mut spans: Vec<(u64, u64)> = Vec::new();
    for h in hits {
        assert_eq!(h["take"], t2);
        assert_eq!(h["name"], "age uke");
        let (a, b) = (h["frames"][0].as_u64().unwrap(), h["frames"][1].as_u64().unwrap());
        assert!(a < b, "{h}");
        let d = h["distance"].as_f64().unwrap();
        assert!(d >= last, "not best first: {r}");
        last = d;
        let want: Vec<u64> = ms2.iter().filter(|(_, s, e)| *s < b && *e > a).map(|m| m.0).collect();
        let got: Vec<u64> = h["motions"].as_array().unwrap().iter().map(|m| m.as_u64().unwrap()).collect();
        assert_eq!(got, want, "{h}");
        spans.push((a, b));
    }
    spans.sort();
    for w in spans.windows(2) {
        let inter = w[0].1.saturating_sub(w[1].0);
        let shorter = (w[0].1 - w[0].0).min(w[1].1 - w[1].0);
        assert!(inter as f64 <= 0.2 * shorter as f64, "hits overlap: {spans:?}");
    }
    // Every take: the teachers' own ranges are found in take 1 too.
    let all = q.ok(search(None, "Age Uke"));
    assert_eq!(all["takes"], json!([t1, t2]), "{all}");
    assert!(all["hits"].as_array().unwrap().iter().any(|h| h["take"] == t1), "{all}");
    // Renaming changes the teachers (the cache is forgotten): a new name is found at once.
    let (id0, _, _) = ms1.iter().find(|(_, s, e)| (*s, *e) == ranges1[0]).copied().unwrap();
    q.err(search(None, "Mae Geri"), "not_taught");
    for (id, s, e) in &ms1 {
        if (*s, *e) == ranges1[0] {
            c.ok(json!({"cmd": "name", "motion": id, "name": "Mae Geri"}));
        }
    }
    assert!(id0 > 0);
    let mae = q.ok(search(None, "Mae Geri"));
    assert!(!mae["hits"].as_array().unwrap().is_empty(), "{mae}");

    // Refusals.
    let bad = json!({"cmd": "search", "name": "Age Uke", "mode": "ranges", "part": "right_arm"});
    let msg = q.err(bad, "bad_argument");
    assert!(msg.contains("body"), "{msg}");
    q.err(search(Some(999), "Age Uke"), "no_such_take");
    q.err(json!({"cmd": "search", "name": "Age Uke", "take": t2}), "bad_argument");
    q.err(json!({"cmd": "search", "name": "Age Uke", "mode": "ranges:x"}), "bad_argument");

    // Offline, on the same database: the same objects.
    let online_take = without_id(q.ok(search(Some(t2), "Age Uke")));
    let online_all = without_id(q.ok(search(None, "Age Uke")));
    drop((c, q));
    let s = rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(10));
    assert!(s.success(), "{s}");
    let db = rig.db.to_str().unwrap().to_string();
    let config = rig.config.to_str().unwrap().to_string();
    let offline_with = |config: &str, extra: &[&str]| -> Value {
        let mut args =
            vec!["--config", config, "search", "--db", &db, "Age Uke", "--mode", "ranges", "--limit", "1000", "--json"];
        args.extend(extra);
        let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
            .args(&args)
            .env_remove("BUYOFU_RUN_DIR")
            .output()
            .expect("buyofu runs");
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).expect("one JSON object")
    };
    let offline = |extra: &[&str]| offline_with(&config, extra);
    let t2s = t2.to_string();
    assert_eq!(offline(&["--take", &t2s]), online_take, "offline and online ranges differ (one take)");
    assert_eq!(offline(&[]), online_all, "offline and online ranges differ (every take)");
    // The comparison is read from the file: the other one gives other distances.
    let text = std::fs::read_to_string(&rig.config).unwrap();
    let other = if text.contains("compare = \"poses\"") {
        text.replace("compare = \"poses\"", "compare = \"keys\"")
    } else {
        text.replace("[pipeline]", "[pipeline]\ncompare = \"poses\"")
    };
    let other_path = rig.config.with_extension("other.toml");
    std::fs::write(&other_path, other).unwrap();
    let distances = |v: &Value| -> Vec<String> {
        v["hits"].as_array().unwrap().iter().map(|h| h["distance"].to_string()).collect()
    };
    assert_ne!(
        distances(&offline_with(other_path.to_str().unwrap(), &[])),
        distances(&online_all),
        "[pipeline] compare changes the distances"
    );
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["search", "--db", &db, "Age Uke", "--mode", "ranges", "--part", "legs", "--json"])
        .output()
        .unwrap();
    assert!(!out.status.success());
}
