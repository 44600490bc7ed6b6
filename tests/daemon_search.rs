//! The search commands over real sockets with the simulator: takes recorded, motions named
//! through `name`, the dictionary rebuilt; then `search` per part and body in every mode,
//! `search.key` and `search.like` give exactly what the library's `generate` and `Index`
//! give on the same database (opened offline after the daemon stopped). Naming one more
//! motion changes the dictionary without a rebuild, and renaming does not double-count; a
//! discarded take's motions leave the hits; motions recorded while a search client is
//! connected are found without a restart; bad input gets its error code and the
//! connection stays usable.

mod daemon_util;

use buyofu::dictionary::{Dictionary, DEFAULT_THRESHOLD};
use buyofu::generate;
use buyofu::part::Part;
use buyofu::pattern::Pattern;
use buyofu::search::{Index, Mode, Teachers};
use buyofu::store::{MotionId, Store};
use daemon_util::{calibrate, Client, Rig, RigOptions};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::time::Duration;

fn sleep_ms(ms: u64) {
    std::thread::sleep(Duration::from_millis(ms));
}

/// Records a take with `marks` (a part, or `None` for the whole body) `gap_ms` apart.
fn record(c: &mut Client, marks: &[Option<&str>], gap_ms: u64) -> u64 {
    let take = c.ok(json!({"cmd": "take.start", "actor": "A1"}))["take"].as_u64().unwrap();
    for m in marks {
        sleep_ms(gap_ms);
        match m {
            Some(p) => c.ok(json!({"cmd": "mark", "part": p})),
            None => c.ok(json!({"cmd": "mark"})),
        };
    }
    sleep_ms(gap_ms);
    c.ok(json!({"cmd": "take.stop"}));
    take
}

/// The motions of a take: (id, part, start, end), in id order.
fn motions_of(q: &mut Client, take: u64) -> Vec<(u64, String, u64, u64)> {
    let r = q.ok(json!({"cmd": "motions", "take": take, "limit": 1000}));
    r["motions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| {
            (
                m["id"].as_u64().unwrap(),
                m["part"].as_str().unwrap().to_string(),
                m["frames"][0].as_u64().unwrap(),
                m["frames"][1].as_u64().unwrap(),
            )
        })
        .collect()
}

/// Distinct (start, end) ranges of a take's motions that every part has, in order.
fn shared_ranges(ms: &[(u64, String, u64, u64)]) -> Vec<(u64, u64)> {
    let mut by: BTreeMap<(u64, u64), usize> = BTreeMap::new();
    for (_, _, s, e) in ms {
        *by.entry((*s, *e)).or_default() += 1;
    }
    by.into_iter().filter(|(_, n)| *n == 5).map(|(r, _)| r).collect()
}

/// The vocabulary of a WORDS reply.
fn words(q: &mut Client) -> BTreeMap<String, u64> {
    let r = q.ok(json!({"cmd": "words"}));
    assert_eq!(r["class"], "WORDS", "{r}");
    r["words"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| (w["word"].as_str().unwrap().into(), w["count"].as_u64().unwrap()))
        .collect()
}

/// The hits of a part search reply: (motion, distance).
fn part_hits(r: &Value) -> Vec<(u64, f64)> {
    assert_eq!(r["class"], "SEARCH", "{r}");
    r["hits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| (h["motion"].as_u64().unwrap(), h["distance"].as_f64().unwrap()))
        .collect()
}

/// The hits of a body search reply: (take, start, end, distance).
fn body_hits(r: &Value) -> Vec<(u64, u64, u64, f64)> {
    assert_eq!(r["class"], "SEARCH", "{r}");
    assert_eq!(r["part"], "body", "{r}");
    r["hits"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| {
            (
                h["take"].as_u64().unwrap(),
                h["frames"][0].as_u64().unwrap(),
                h["frames"][1].as_u64().unwrap(),
                h["distance"].as_f64().unwrap(),
            )
        })
        .collect()
}

fn round(d: f32) -> f64 {
    (d as f64 * 1e4).round() / 1e4
}

fn mode_of(text: &str) -> Mode {
    text.parse().unwrap()
}

/// The library's answer to a part search by name on the offline database.
fn expected_part(
    ix: &Index,
    dict: &Dictionary,
    teachers: &Teachers,
    name: &str,
    part: Part,
    mode: Mode,
) -> (String, Vec<(u64, f64)>) {
    let parsed = dict.parse_name(name).unwrap();
    let canon = parsed.to_string();
    let pattern = generate::generate(&parsed, part, dict).unwrap();
    let hits = match mode {
        Mode::Knn(k) => ix.search_knn(part, &canon, teachers.part(part), k).unwrap(),
        Mode::Nearest { reject } => {
            let mut names = vec![(canon.clone(), pattern.clone())];
            names.extend(generate::generate_all_names(part, dict).into_iter().filter(|(n, _)| *n != canon));
            ix.search_nearest(part, &canon, &names, reject).unwrap()
        }
        m => ix.search(part, &pattern, m).unwrap(),
    };
    (pattern.to_string(), hits.iter().map(|h| (h.id.0, round(h.distance))).collect())
}

/// The library's answer to a body search by name.
fn expected_body(
    ix: &Index,
    dict: &Dictionary,
    teachers: &Teachers,
    name: &str,
    mode: Mode,
) -> Vec<(u64, u64, u64, f64)> {
    let parsed = dict.parse_name(name).unwrap();
    let canon = parsed.to_string();
    let query: Vec<(Part, Pattern)> =
        Part::ALL.iter().filter_map(|&p| generate::generate(&parsed, p, dict).ok().map(|k| (p, k))).collect();
    let hits = match mode {
        Mode::Knn(k) => ix.search_body_knn(&canon, teachers.bodies(), k).unwrap(),
        Mode::Nearest { reject } => {
            let mut by: BTreeMap<String, Vec<(Part, Pattern)>> = BTreeMap::new();
            for p in Part::ALL {
                for (n, k) in generate::generate_all_names(p, dict) {
                    if n != canon {
                        by.entry(n).or_default().push((p, k));
                    }
                }
            }
            let mut names = vec![(canon.clone(), query.clone())];
            names.extend(by);
            ix.search_body_nearest(&canon, &names, reject).unwrap()
        }
        m => ix.search_body(&query, m).unwrap(),
    };
    hits.iter().map(|h| (h.span.take.0, h.span.start, h.span.end, round(h.distance))).collect()
}

const NAMES: [&str; 3] = ["Age Uke", "Gedan Barai > Age Uke", "Chudan Tsuki"];
const MODES: [&str; 7] = ["exact", "within:1", "ranked:5", "nearest", "nearest:0.8", "knn", "knn:3"];

#[test]
fn searches_through_the_daemon_are_the_librarys() {
    let mut rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut q = rig.query();
    calibrate(&mut c, "A1");
    // Past the still stretch: the performer moves, keys differ.
    sleep_ms(3200);

    // Take 1: right-arm boundaries only (the other parts, without a boundary, give no
    // motion), so no range is shared by all parts.
    let t1 = record(&mut c, &[Some("right_arm"), Some("right_arm"), Some("right_arm")], 300);
    let ms1 = motions_of(&mut q, t1);
    assert!(ms1.len() == 4 && ms1.iter().all(|m| m.1 == "right_arm"), "{ms1:?}");
    for (i, (id, _, _, _)) in ms1.iter().enumerate() {
        c.ok(json!({"cmd": "name", "motion": id, "name": NAMES[i % 3]}));
    }
    let rebuilt = c.ok(json!({"cmd": "dictionary.rebuild"}));
    assert_eq!(rebuilt["class"], "ACK", "{rebuilt}");
    assert_eq!((rebuilt["teacher_motions"].as_u64(), rebuilt["words"].as_u64()), (Some(4), Some(6)), "{rebuilt}");
    let msg = q.err(json!({"cmd": "search", "name": "Age Uke"}), "no_shared_ranges");
    assert!(msg.contains("shared"), "{msg}");
    q.ok(json!({"cmd": "search", "name": "Age Uke", "part": "right_arm", "mode": "exact"}));

    // Take 2: whole-body marks; its first ranges named motion by motion, one range by the
    // range form (new motions, which must reach the index and the dictionary).
    let t2 = record(&mut c, &[None, None, None, None, None], 300);
    let ms2 = motions_of(&mut q, t2);
    let ranges = shared_ranges(&ms2);
    assert!(ranges.len() >= 6, "{ranges:?}");
    for (i, r) in ranges.iter().take(4).enumerate() {
        for (id, _, s, e) in &ms2 {
            if (*s, *e) == *r {
                c.ok(json!({"cmd": "name", "motion": id, "name": NAMES[i % 3]}));
            }
        }
    }
    let (from, to) = ranges[4];
    let named = c.ok(json!({"cmd": "name", "take": t2, "from": from, "to": to, "name": "Gedan Barai"}));
    assert_eq!(named["motions"].as_array().unwrap().len(), 5, "{named}");
    let by_range = named["motions"][1].as_u64().unwrap();

    // Take 3: the database, unnamed.
    let t3 = record(&mut c, &[None, None, None, None, None], 300);
    c.ok(json!({"cmd": "dictionary.rebuild"}));

    // Naming one more motion updates the dictionary without a rebuild; renaming it does
    // not count it twice.
    let before = words(&mut q);
    let ms3 = motions_of(&mut q, t3);
    let extra = ms3.iter().find(|m| m.1 == "legs").unwrap().0;
    c.ok(json!({"cmd": "name", "motion": extra, "name": "Age Uke"}));
    let after = words(&mut q);
    assert_eq!(after["age"], before["age"] + 1, "{before:?} → {after:?}");
    assert_eq!(after["uke"], before["uke"] + 1);
    // knn's teachers follow the names: "mae geri" is taught only once the rename is done.
    let knn_mae = json!({"cmd": "search", "name": "Mae Geri", "part": "legs", "mode": "knn", "limit": 1000});
    q.err(knn_mae.clone(), "not_taught");
    c.ok(json!({"cmd": "name", "motion": extra, "name": "Mae Geri"}));
    let r = q.ok(knn_mae);
    assert!(r["hits"].as_array().unwrap().iter().any(|h| h["motion"] == extra), "{r}");
    let renamed = words(&mut q);
    assert_eq!(renamed["age"], before["age"], "{renamed:?}");
    assert_eq!((renamed["mae"], renamed["geri"]), (1, 1), "{renamed:?}");
    // Naming a range (new motions, one per part) counts them without a rebuild too.
    let (from, to) = shared_ranges(&ms3)[1];
    c.ok(json!({"cmd": "name", "take": t3, "from": from, "to": to, "name": "Kiba Dachi"}));
    let kiba = words(&mut q);
    assert_eq!((kiba.get("kiba"), kiba.get("dachi")), (Some(&5), Some(&5)), "{kiba:?}");
    // The motion named by range is found, under its name.
    let r = q
        .ok(json!({"cmd": "search", "name": "Gedan Barai", "part": "right_arm", "mode": "ranked:1000", "limit": 1000}));
    assert!(r["hits"].as_array().unwrap().iter().any(|h| h["motion"] == by_range && h["name"] == "Gedan Barai"), "{r}");

    // Motions recorded while this client is connected are searched without a restart, even
    // during their take; a discarded take's motions leave the hits.
    let all_arm = |q: &mut Client| -> Vec<Value> {
        let key = "-".repeat(29) + "A";
        let r =
            q.ok(json!({"cmd": "search.key", "key": key, "part": "right_arm", "mode": "ranked:1000", "limit": 1000}));
        r["hits"].as_array().unwrap().clone()
    };
    let n0 = all_arm(&mut q).len();
    let t4 = c.ok(json!({"cmd": "take.start", "actor": "A1"}))["take"].as_u64().unwrap();
    sleep_ms(300);
    c.ok(json!({"cmd": "mark"}));
    let live = all_arm(&mut q);
    assert_eq!(live.len(), n0 + 1, "the motion cut by the mark is searched during the take");
    assert!(live.iter().any(|h| h["take"] == t4));
    sleep_ms(300);
    c.ok(json!({"cmd": "mark"}));
    sleep_ms(300);
    c.ok(json!({"cmd": "take.stop"}));
    assert_eq!(all_arm(&mut q).len(), n0 + 3);
    let gone = motions_of(&mut q, t4)[0].0;
    c.ok(json!({"cmd": "take.discard", "take": t4}));
    let hits = all_arm(&mut q);
    assert_eq!(hits.len(), n0);
    assert!(hits.iter().all(|h| h["take"] != t4));
    q.err(json!({"cmd": "search.like", "motion": gone}), "no_such_motion");
    let body = q.ok(json!({"cmd": "search", "name": "Age Uke", "mode": "ranked:1000", "limit": 1000}));
    assert!(body_hits(&body).iter().all(|h| h.0 != t4), "{body}");
    c.ok(json!({"cmd": "take.purge", "take": t4}));
    assert_eq!(all_arm(&mut q).len(), n0);

    // The searches to compare with the library.
    let mut part_searches = Vec::new();
    let mut body_searches = Vec::new();
    for name in NAMES {
        for mode in MODES {
            for part in ["right_arm", "left_arm", "legs"] {
                let req = json!({"cmd": "search", "name": name, "part": part, "mode": mode, "limit": 1000});
                let r = q.ok(req.clone());
                assert_eq!((r["part"].as_str(), r["truncated"].as_bool()), (Some(part), Some(false)), "{r}");
                if mode.starts_with("knn") {
                    // knn votes for names: a key alone has none.
                    q.err(json!({"cmd": "search.key", "key": r["key"], "part": part, "mode": mode}), "bad_argument");
                    part_searches.push((name, part, mode, r));
                    continue;
                }
                // The same key given as a key finds the same motions.
                let by_key =
                    q.ok(json!({"cmd": "search.key", "key": r["key"], "part": part, "mode": mode, "limit": 1000}));
                assert_eq!(part_hits(&by_key), part_hits(&r), "{name} {part} {mode}: search.key differs");
                assert_eq!((by_key["name"].clone(), by_key["key"].clone()), (Value::Null, r["key"].clone()));
                part_searches.push((name, part, mode, r));
            }
            let r = q.ok(json!({"cmd": "search", "name": name, "mode": mode, "limit": 1000}));
            body_searches.push((name, mode, r));
        }
    }
    let default = q.ok(json!({"cmd": "search", "name": "age uke"}));
    assert_eq!((default["part"].as_str(), default["mode"].as_str()), (Some("body"), Some("nearest")), "{default}");
    // The name as the dictionary reads it (canonical: lower case, one posture when both are one).
    assert_eq!(default["name"], "age uke");
    let like_of = ms3.iter().find(|m| m.1 == "right_arm").unwrap().0;
    let mut likes = Vec::new();
    for mode in ["ranked:3", "within:1", "exact"] {
        let r = q.ok(json!({"cmd": "search.like", "motion": like_of, "mode": mode}));
        assert_eq!((r["like"].as_u64(), r["part"].as_str()), (Some(like_of), Some("right_arm")), "{r}");
        assert!(part_hits(&r).iter().all(|h| h.0 != like_of), "{r}");
        likes.push((mode, r));
    }
    let like_body = q.ok(json!({"cmd": "search.like", "motion": like_of, "part": "body", "mode": "ranked:3"}));
    assert_eq!(body_hits(&like_body).len(), 3, "{like_body}");

    // Bad input: each answered with its code, the connection usable after each.
    let msg = q.err(json!({"cmd": "search", "name": "Zzyzx Uke", "part": "right_arm"}), "unknown_word");
    assert!(msg.contains("'zzyzx'"), "{msg}");
    let msg = q.err(json!({"cmd": "search", "name": "Agee Uke"}), "unknown_word");
    assert!(msg.contains("agee") && msg.contains("age"), "{msg}");
    for (req, words) in [
        (json!({"cmd": "search", "name": 5}), vec!["name", "must be a string"]),
        (json!({"cmd": "search"}), vec!["name", "required"]),
        (json!({"cmd": "search", "name": "Age Uke", "part": "tail"}), vec!["tail", "body"]),
        (json!({"cmd": "search", "name": "Age Uke", "mode": "fuzzy"}), vec!["fuzzy", "modes: exact"]),
        (json!({"cmd": "search", "name": "Age Uke", "mode": "ranked:0"}), vec!["ranked"]),
        (json!({"cmd": "search", "name": "Age Uke", "limit": 0}), vec!["limit"]),
        (json!({"cmd": "search", "name": "Age Uke", "limit": 1001}), vec!["limit", "1000"]),
        (json!({"cmd": "search", "name": "Age Uke", "limit": "x"}), vec!["limit"]),
        (json!({"cmd": "search", "name": "Age Uke", "like": 3}), vec!["unknown argument", "like"]),
        (json!({"cmd": "search", "name": " > Uke"}), vec!["name"]),
        (json!({"cmd": "search.key", "key": "ABC", "part": "right_arm"}), vec!["key", "multiple"]),
        (json!({"cmd": "search.key", "key": "A".repeat(60), "part": "right_arm"}), vec!["60"]),
        (json!({"cmd": "search.key", "key": "A".repeat(30)}), vec!["part", "required"]),
        (json!({"cmd": "search.key", "key": "A".repeat(30), "part": "body"}), vec!["part name"]),
        (json!({"cmd": "search.key", "key": "Z".repeat(30), "part": "legs"}), vec!["level letter"]),
        (json!({"cmd": "search.like", "motion": "x"}), vec!["motion", "non-negative integer"]),
        (json!({"cmd": "search.like", "motion": like_of, "part": "legs"}), vec!["right_arm"]),
        (json!({"cmd": "words", "all": true}), vec!["all"]),
        (json!({"cmd": "dictionary", "part": "tail"}), vec!["tail"]),
        (json!({"cmd": "dictionary", "part": 3}), vec!["part"]),
    ] {
        let msg = q.err(req.clone(), "bad_argument");
        for w in words {
            assert!(msg.contains(w), "{req} → {msg:?} does not mention {w:?}");
        }
        q.ok(json!({"cmd": "words"}));
    }
    let msg = q.err(json!({"cmd": "search.key", "key": "-".repeat(30), "part": "legs"}), "blank_key");
    assert!(msg.contains("all '-'"), "{msg}");
    // knn needs teacher motions of the name itself; the words alone do not do.
    let msg = q.err(json!({"cmd": "search", "name": "Age Barai", "part": "right_arm", "mode": "knn"}), "not_taught");
    assert!(msg.contains("'age barai'") && msg.contains("nearest"), "{msg}");
    q.err(json!({"cmd": "search.like", "motion": 1, "mode": "knn:3"}), "bad_argument");
    let msg = q.err(json!({"cmd": "search.like", "motion": 999_999}), "no_such_motion");
    assert!(msg.contains("999999"), "{msg}");
    let t1_arm = motions_of(&mut q, t1).iter().find(|m| m.1 == "right_arm").unwrap().0;
    q.err(json!({"cmd": "search.like", "motion": t1_arm, "part": "body"}), "bad_argument");
    c.err(json!({"cmd": "dictionary.rebuild", "now": true}), "bad_argument");
    let final_words = words(&mut q);

    // Re-keying rebuilds the index and the dictionary under the new parameters (and back:
    // the keys come from the same raw frames, so the library below sees the same keys).
    c.ok(json!({"cmd": "rekey", "n": 6, "m": 5}));
    let r =
        q.ok(json!({"cmd": "search", "name": "Age Uke", "part": "right_arm", "mode": "ranked:1000", "limit": 1000}));
    assert_eq!(r["key"].as_str().unwrap().len(), 36, "{r}");
    assert_eq!(r["hits"].as_array().unwrap().len(), n0, "{r}");
    assert_eq!(r["hits"][0]["key"].as_str().unwrap().len(), 36, "{r}");
    q.err(json!({"cmd": "search.key", "key": "A".repeat(30), "part": "right_arm"}), "bad_argument");
    c.ok(json!({"cmd": "rekey", "n": 5, "m": 5}));
    assert_eq!(words(&mut q), final_words);

    // The library on the same database, offline.
    let status = rig.signal_and_wait(libc::SIGTERM, Duration::from_secs(20));
    assert!(status.success(), "{status}");
    let store = Store::open(&rig.db).unwrap();
    let ix = Index::from_store(&store).unwrap();
    let dict = Dictionary::from_store(&store, DEFAULT_THRESHOLD).unwrap();
    let stored = Dictionary::open(&store, DEFAULT_THRESHOLD).unwrap();
    let teachers = Teachers::from_store(&store).unwrap();
    let vocab = |d: &Dictionary| d.vocabulary().iter().map(|(w, n)| (w.to_string(), n)).collect::<BTreeMap<_, _>>();
    assert_eq!(final_words, vocab(&dict), "the daemon's incremental dictionary is not the rebuilt one");
    assert_eq!(vocab(&stored), vocab(&dict));
    for p in Part::ALL {
        let entries = |d: &Dictionary| {
            d.entries(p).map(|(e, s)| (e.to_string(), s.partial(5, d.threshold()))).collect::<Vec<_>>()
        };
        assert_eq!(entries(&stored), entries(&dict), "{p}: stored dictionary entries differ from a rebuild");
    }
    let mut nonempty = 0;
    for (name, part, mode, r) in &part_searches {
        let (key, want) = expected_part(&ix, &dict, &teachers, name, part.parse().unwrap(), mode_of(mode));
        assert_eq!(r["key"], key, "{name} {part} {mode}");
        assert_eq!(part_hits(r), want, "{name} {part} {mode}");
        nonempty += usize::from(!want.is_empty());
    }
    assert!(nonempty > part_searches.len() / 2, "most searches find something ({nonempty} of {})", part_searches.len());
    for (name, mode, r) in &body_searches {
        assert_eq!(body_hits(r), expected_body(&ix, &dict, &teachers, name, mode_of(mode)), "{name} body {mode}");
    }
    for (mode, r) in &likes {
        let want: Vec<(u64, f64)> = ix
            .by_example(MotionId(like_of), mode_of(mode))
            .unwrap()
            .iter()
            .map(|h| (h.id.0, round(h.distance)))
            .collect();
        assert_eq!(part_hits(r), want, "search.like {mode}");
    }
    let n = ix.part_len(Part::RightArm);
    assert_eq!(n, n0, "the index offline holds the motions the daemon searched");
}
