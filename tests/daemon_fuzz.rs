//! Fuzzing that stays (issue 11, item 8), against `buyofud` on `buyofu-sim` over a pty:
//!
//! - every command of both sockets gets arguments drawn at random (its own argument names
//!   and strangers, every JSON type, edge numbers, odd strings) and the request line itself
//!   is mangled: each request gets exactly one reply, with its `id`, never `internal`, and
//!   the daemon never panics;
//! - a soak of 100,000 random requests of both sockets' shapes, pipelined on several
//!   connections: no missing reply, no `internal`, and capture keeps the full frame rate
//!   with every frame stored.

mod daemon_util;

use daemon_util::{calibrate, Rig, RigOptions};
use proptest::prelude::*;
use proptest::test_runner::{Config as PtConfig, TestCaseError, TestRunner};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use serde_json::{json, Map, Value};
use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::UnixStream;
use std::path::Path;
use std::time::{Duration, Instant};

/// The commands of each socket with the arguments each takes (docs/PROTOCOL.md).
const CONTROL: &[(&str, &[&str])] = &[
    ("take.start", &["actor", "label"]),
    ("take.stop", &[]),
    ("take.discard", &["take"]),
    ("take.purge", &["take"]),
    ("mark", &["part"]),
    ("name", &["motion", "name", "take", "part", "from", "to"]),
    ("calibrate", &["actor"]),
    ("status", &[]),
    ("rekey", &["n", "m"]),
    ("flush", &[]),
    ("dictionary.rebuild", &[]),
];
const QUERY: &[(&str, &[&str])] = &[
    ("motion", &["motion", "frames"]),
    ("motions", &["take", "name", "part", "cursor", "limit"]),
    ("takes", &[]),
    ("devices", &[]),
    ("poll", &["frames"]),
    ("watch", &["frames", "motions", "decimate"]),
    ("export", &["take", "from", "to", "motion", "motions", "format", "frame", "offset", "limit"]),
    ("search", &["name", "part", "mode", "limit", "take"]),
    ("search.like", &["motion", "part", "mode", "limit"]),
    ("search.key", &["key", "part", "mode", "limit"]),
    ("words", &[]),
    ("dictionary", &["part"]),
];

const PARTS: &[&str] = &["head", "right_arm", "left_arm", "trunk", "legs", "body", "tail", "HEAD", ""];
const NAMES: &[&str] = &[
    "Hikite > SeikenChudanTsuki",
    "Yoi > Hikite",
    "GedanBarai",
    "A > B > C",
    ">",
    " > X",
    "- _ -",
    "Seiken\nChudan",
    "\u{1b}[31mred\u{1b}[0m",
    "日本語 > 空手",
];
const MODES: &[&str] = &[
    "nearest",
    "nearest",
    "ranked:5",
    "within:1",
    "exact",
    "knn:1",
    "ranges",
    "nearest:0",
    "nearest:-1",
    "nearest:NaN",
    "nearest:inf",
    "exact",
    "within:2",
    "within:300",
    "ranked:1",
    "ranked:0",
    "ranked:18446744073709551615",
    "knn",
    "knn:0",
    "knn:3",
    "knn:99999999999999999999",
    "ranges",
    "ranges:0.5",
    "ranges:-1",
    "ranges:NaN",
    "ranges:inf",
    "fuzzy",
    ":",
];
const WORDS: &[&str] = &["raw", "standardized", "none", "bvh", "csv", "json", "x", "  ", "1", "null"];

/// Integers at and around every bound a handler might have.
fn edge_int() -> impl Strategy<Value = Value> {
    prop_oneof![
        4 => (0u64..40).prop_map(Value::from),
        1 => Just(Value::from(u64::MAX)),
        1 => Just(Value::from(u64::MAX - 1)),
        1 => Just(Value::from(u32::MAX as u64 + 1)),
        1 => Just(Value::from(1u64 << 53)),
        1 => (-5i64..0).prop_map(Value::from),
        1 => Just(Value::from(i64::MIN)),
        1 => Just(json!(1.5)),
        1 => Just(json!(1e300)),
        1 => Just(json!(-0.0)),
        1 => (1000u64..200_000).prop_map(Value::from),
    ]
}

fn any_string() -> impl Strategy<Value = String> {
    prop_oneof![
        3 => "[A-Za-z_ >\\-]{0,40}",
        1 => any::<String>(),
        1 => "[A-E\\-]{0,40}",
        1 => Just("x".repeat(300)),
        1 => Just(String::new()),
        1 => Just("\u{0}".to_string()),
    ]
}

/// Any JSON value, a little nested.
fn any_value() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        edge_int(),
        any_string().prop_map(Value::from),
    ];
    leaf.prop_recursive(2, 8, 4, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..4).prop_map(Value::from),
            prop::collection::btree_map("[a-z]{1,6}", inner, 0..3)
                .prop_map(|m| Value::Object(m.into_iter().collect::<Map<String, Value>>())),
        ]
    })
}

/// A value for argument `arg`: mostly of the kind it takes (so that handlers go past
/// their type checks), otherwise anything.
fn value_for(arg: &'static str) -> BoxedStrategy<Value> {
    let plausible: BoxedStrategy<Value> = match arg {
        "take" | "motion" | "from" | "to" | "cursor" | "offset" | "n" | "m" | "decimate" | "limit" => {
            prop_oneof![2 => (1u64..25).prop_map(Value::from), 1 => edge_int()].boxed()
        }
        "part" => prop::sample::select(PARTS).prop_map(Value::from).boxed(),
        "name" => {
            prop_oneof![3 => prop::sample::select(NAMES).prop_map(Value::from), 1 => any_string().prop_map(Value::from)]
                .boxed()
        }
        "mode" => prop::sample::select(MODES).prop_map(Value::from).boxed(),
        "frames" | "format" | "frame" => prop::sample::select(WORDS).prop_map(Value::from).boxed(),
        "motions" => prop_oneof![
            prop::collection::vec(edge_int(), 0..5).prop_map(Value::from),
            Just(Value::from((0..101).collect::<Vec<u64>>())),
        ]
        .boxed(),
        "key" => "[A-F\\-]{0,35}".prop_map(Value::from).boxed(),
        "actor" | "label" => any_string().prop_map(Value::from).boxed(),
        _ => any_value().boxed(),
    };
    prop_oneof![4 => plausible, 1 => any_value()].boxed()
}

/// One request of a socket's shape: a command (or a stranger), some of its arguments and
/// maybe one it does not take.
fn request(table: &'static [(&'static str, &'static [&'static str])]) -> impl Strategy<Value = Map<String, Value>> {
    let cmd = prop_oneof![
        12 => prop::sample::select(table).prop_map(|(c, a)| (Value::from(c), a)),
        1 => any_value().prop_map(|v| (v, &[][..])),
    ];
    cmd.prop_flat_map(|(cmd, args)| {
        let picked: Vec<BoxedStrategy<Option<(String, Value)>>> = args
            .iter()
            .map(|&a| prop::option::of(value_for(a).prop_map(move |v| (a.to_string(), v))).boxed())
            .collect();
        let stranger = prop::option::weighted(0.05, ("[a-z]{1,8}", any_value()));
        (Just(cmd), picked, stranger)
    })
    .prop_map(|(cmd, picked, stranger)| {
        let mut m = Map::new();
        m.insert("cmd".into(), cmd);
        for (k, v) in picked.into_iter().flatten() {
            m.insert(k, v);
        }
        if let Some((k, v)) = stranger {
            if k != "cmd" && k != "id" {
                m.insert(k, v);
            }
        }
        m
    })
}

/// A connection that reads replies itself: pushed objects (of a watching connection) are
/// skipped, the rest must be the reply.
struct Conn {
    rd: BufReader<UnixStream>,
    wr: UnixStream,
}

impl Conn {
    fn open(path: &Path) -> Conn {
        let s = UnixStream::connect(path).unwrap_or_else(|e| panic!("connecting {}: {e}", path.display()));
        s.set_read_timeout(Some(Duration::from_secs(30))).expect("timeout");
        let wr = s.try_clone().expect("clone");
        let mut c = Conn { rd: BufReader::new(s), wr };
        let v = c.line().expect("VERSION");
        assert_eq!(v["class"], "VERSION", "{v}");
        c
    }

    fn line(&mut self) -> Option<Value> {
        let mut s = String::new();
        match self.rd.read_line(&mut s) {
            Ok(0) => None,
            Ok(_) => Some(serde_json::from_str(&s).unwrap_or_else(|e| panic!("a reply is not JSON ({e}): {s:?}"))),
            Err(e) => panic!("no reply: {e}"),
        }
    }

    /// The reply to the request just sent: the first object that is neither pushed (no
    /// id) nor `PROGRESS`.
    fn reply(&mut self, watching: bool) -> Option<Value> {
        loop {
            let v = self.line()?;
            let pushed =
                matches!(v["class"].as_str(), Some("FRAME" | "MOTION" | "DEVICE" | "LAG")) && v.get("id").is_none();
            if v["class"] == "PROGRESS" || (watching && pushed) {
                continue;
            }
            return Some(v);
        }
    }
}

/// Checks one reply: an object with a class, the request's id echoed, an ERROR with a
/// code and a message, and never `internal`.
fn check_reply(sent: &str, id: Option<&Value>, r: &Value) -> Result<(), TestCaseError> {
    let class = r["class"].as_str().ok_or_else(|| TestCaseError::fail(format!("{sent} → no class: {r}")))?;
    prop_assert_eq!(r.get("id"), id, "{} → {}", sent, r);
    if class == "ERROR" {
        let code = r["code"].as_str().unwrap_or("");
        prop_assert!(!code.is_empty() && r["message"].as_str().is_some_and(|m| !m.is_empty()), "{} → {}", sent, r);
        prop_assert_ne!(code, "internal", "{} → {}", sent, r);
    }
    Ok(())
}

/// A rig whose calibrations give up after 0.4 s (a fuzzed `calibrate` must not hold a case
/// up for long), with actor A1 calibrated, a take open and a few named motions.
fn fuzz_rig() -> Rig {
    let mut rig = Rig::prepare(&RigOptions::default());
    let text = std::fs::read_to_string(&rig.config).expect("config");
    std::fs::write(
        &rig.config,
        text.replace("calibration_timeout_s = 10.0", "calibration_s = 0.2\ncalibration_timeout_s = 0.4"),
    )
    .expect("config");
    rig.sim = Some(daemon_util::start_sim(&rig.tty, 4.0, buyofu_sim::sim::Pace::Speed(1.0)));
    rig.start_daemon();
    rig.wait_connected(Duration::from_secs(15));
    let mut c = rig.control();
    calibrate(&mut c, "A1");
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    for name in ["Yoi > Hikite", "Hikite > SeikenChudanTsuki", "SeikenChudanTsuki > GedanBarai"] {
        std::thread::sleep(Duration::from_millis(300));
        let m = c.ok(json!({"cmd": "mark"}));
        for id in m["motions"].as_array().expect("motions") {
            c.ok(json!({"cmd": "name", "motion": id, "name": name}));
        }
    }
    rig
}

/// The two tests of this file one at a time: the soak measures the capture rate.
static ONE_RIG: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_rig() -> std::sync::MutexGuard<'static, ()> {
    ONE_RIG.lock().unwrap_or_else(|e| e.into_inner())
}

fn assert_no_panic(rig: &Rig) {
    let log = std::fs::read_to_string(&rig.log).unwrap_or_default();
    assert!(!log.contains("panicked"), "the daemon panicked:\n{}", rig.log_text());
}

#[test]
fn every_command_answers_random_arguments_clearly() {
    let _one = one_rig();
    let rig = fuzz_rig();
    // First, while the database is as the rig made it.
    edge_requests(&rig);
    searches(&rig);
    let started = Instant::now();
    // The runner takes a Fn: the two connections are borrowed per case.
    let control = std::cell::RefCell::new(Conn::open(&rig.control_path()));
    let query = std::cell::RefCell::new(Conn::open(&rig.query_path()));
    let tally = std::cell::RefCell::new(std::collections::BTreeMap::<String, u64>::new());
    // More cases for a longer hunt: BUYOFU_FUZZ_CASES=100000 cargo test --test daemon_fuzz.
    let cases = std::env::var("BUYOFU_FUZZ_CASES").ok().and_then(|s| s.parse().ok()).unwrap_or(1500);
    let mut runner = TestRunner::new(PtConfig { cases, failure_persistence: None, ..PtConfig::default() });
    let strategy = (any::<bool>(), request(CONTROL), request(QUERY), prop::option::of(any_value()), 0u8..8);
    let result = runner.run(&strategy, |(on_control, creq, qreq, id, mangle)| {
        let (mut obj, shared, path) =
            if on_control { (creq, &control, rig.control_path()) } else { (qreq, &query, rig.query_path()) };
        let mut borrowed = shared.borrow_mut();
        let conn = &mut *borrowed;
        if let Some(id) = &id {
            obj.insert("id".into(), id.clone());
        }
        let watch = obj.get("cmd") == Some(&json!("watch"));
        // A watch gets a connection of its own, closed after its reply.
        let mut own;
        let conn = if watch {
            own = Conn::open(&path);
            &mut own
        } else {
            conn
        };
        let mut line = Value::Object(obj).to_string().into_bytes();
        // Mangled lines: cut short (bad JSON, maybe not UTF-8), a \r before the newline.
        let expect_id = match mangle {
            0 => {
                line.truncate(line.len() / 2);
                None
            }
            1 => {
                line.push(b'\r');
                id.as_ref()
            }
            _ => id.as_ref(),
        };
        let sent = String::from_utf8_lossy(&line).into_owned();
        line.push(b'\n');
        conn.wr.write_all(&line).map_err(|e| TestCaseError::fail(format!("{sent}: write: {e}")))?;
        if sent.trim().is_empty() {
            return Ok(());
        }
        let r = conn.reply(watch).ok_or_else(|| TestCaseError::fail(format!("{sent}: the connection closed")))?;
        let what = match r["code"].as_str() {
            Some(code) => code.to_string(),
            None => r["class"].as_str().unwrap_or("?").to_string(),
        };
        *tally.borrow_mut().entry(what).or_default() += 1;
        if mangle == 0 {
            prop_assert_eq!(&r["class"], "ERROR", "{} → {}", sent, r);
            return Ok(());
        }
        check_reply(&sent, expect_id, &r)
    });
    if let Err(e) = result {
        panic!("{e}\n{}", rig.log_text());
    }
    assert_no_panic(&rig);
    // Still serving, still capturing.
    let mut c = rig.control();
    let s = c.ok(json!({"cmd": "status"}));
    assert_eq!(s["device"]["connected"], true, "{s}");
    eprintln!("{cases} fuzzed requests in {:.1} s: {:?}", started.elapsed().as_secs_f64(), tally.borrow());
}

/// Requests at the bounds that random draws rarely combine: ranges to the end of u64,
/// counts past every limit, ids that exist with arguments that do not fit them.
fn edge_requests(rig: &Rig) {
    let max = u64::MAX;
    let mut c = Conn::open(&rig.control_path());
    let mut q = Conn::open(&rig.query_path());
    let control = [
        json!({"cmd": "name", "take": 1, "from": 0, "to": max, "name": "Yoi > Hikite"}),
        json!({"cmd": "name", "take": 1, "from": max - 1, "to": max, "name": "Yoi > Hikite"}),
        json!({"cmd": "name", "take": 1, "from": max - 2, "to": max, "name": "Yoi > Hikite", "part": "legs"}),
        json!({"cmd": "name", "take": 1, "from": 0, "to": 3, "name": "Yoi > Hikite", "part": "legs"}),
        json!({"cmd": "name", "take": max, "from": 0, "to": 9, "name": "Yoi"}),
        json!({"cmd": "name", "motion": max, "name": "Yoi"}),
        json!({"cmd": "take.discard", "take": max}),
        json!({"cmd": "take.purge", "take": max}),
        json!({"cmd": "rekey", "n": max, "m": max}),
        json!({"cmd": "rekey", "n": 64, "m": 26}),
        json!({"cmd": "rekey", "n": 65, "m": 5}),
        json!({"cmd": "mark", "part": "legs"}),
        // The same ranges of a closed take (cut from its stored frames at once), then a
        // take open again for what follows.
        json!({"cmd": "take.stop"}),
        json!({"cmd": "name", "take": 1, "from": 0, "to": max, "name": "Yoi > Hikite"}),
        json!({"cmd": "name", "take": 1, "from": max - 2, "to": max, "name": "Yoi > Hikite", "part": "legs"}),
        json!({"cmd": "name", "take": 1, "from": 20, "to": max, "name": "Yoi > Hikite", "part": "legs"}),
        json!({"cmd": "name", "take": 1, "from": 0, "to": 2, "name": "Yoi > Hikite"}),
        json!({"cmd": "take.start", "actor": "A1"}),
        json!({"cmd": "take.stop"}),
        json!({"cmd": "take.discard", "take": 2}),
        json!({"cmd": "name", "take": 2, "from": 0, "to": max, "name": "Yoi"}),
        json!({"cmd": "take.purge", "take": 2}),
        json!({"cmd": "take.purge", "take": 2}),
        json!({"cmd": "take.start", "actor": "A1"}),
    ];
    let query = [
        json!({"cmd": "motions", "take": max}),
        json!({"cmd": "motions", "cursor": max, "limit": 1000}),
        json!({"cmd": "motion", "motion": max, "frames": "standardized"}),
        json!({"cmd": "motion", "motion": 1, "frames": "standardized"}),
        json!({"cmd": "export", "take": 1, "from": 0, "to": max}),
        json!({"cmd": "export", "take": 1, "from": max - 1, "to": max}),
        json!({"cmd": "export", "take": 1, "from": 5, "to": 5}),
        json!({"cmd": "export", "take": 1, "from": 9, "to": 3}),
        json!({"cmd": "export", "take": 1, "offset": max, "limit": 65536}),
        json!({"cmd": "export", "take": 1, "format": "csv", "frame": "standardized", "offset": 1}),
        json!({"cmd": "export", "motions": [1, 1, 1, max]}),
        json!({"cmd": "export", "motion": 1, "offset": max}),
        json!({"cmd": "search", "name": "Yoi > Hikite", "mode": "ranked:18446744073709551615"}),
        json!({"cmd": "search", "name": "Yoi > Hikite", "part": "legs", "mode": "ranked:18446744073709551615"}),
        json!({"cmd": "search", "name": "Yoi > Hikite", "mode": "knn:18446744073709551615"}),
        json!({"cmd": "search", "name": "Yoi > Hikite", "mode": "within:255", "part": "head"}),
        json!({"cmd": "search", "name": "Yoi > Hikite", "mode": "ranges", "take": max}),
        json!({"cmd": "search", "name": "Yoi > Hikite", "mode": "ranges:inf", "take": 1}),
        json!({"cmd": "search", "name": "Yoi > Hikite", "mode": "nearest:inf"}),
        json!({"cmd": "search.like", "motion": 1, "mode": "ranked:18446744073709551615", "part": "body"}),
        json!({"cmd": "search.like", "motion": 1, "mode": "within:255"}),
        json!({"cmd": "search.like", "motion": max}),
        json!({"cmd": "search.key", "key": "Z".repeat(30), "part": "head"}),
        json!({"cmd": "search.key", "key": "A".repeat(256), "part": "head"}),
        json!({"cmd": "search.key", "key": "aaaaa-----AAAAA-----BBBBB-----", "part": "head", "mode": "ranked:1000000"}),
        json!({"cmd": "watch", "decimate": max}),
        json!({"cmd": "dictionary", "part": "body"}),
    ];
    // Ids as a JavaScript client makes them (Math.random(), Date.now() / 1000): echoed
    // to the last digit, or the client cannot match its replies.
    for id in
        [json!(0.30000000000000004), json!(4.573708603735203e49), json!(0.8922190751552968), json!(1765938153.123)]
    {
        let line = json!({"cmd": "takes", "id": id}).to_string();
        q.wr.write_all(format!("{line}\n").as_bytes()).expect("write");
        let reply = q.reply(false).expect("reply");
        assert_eq!(reply["id"].to_string(), id.to_string(), "{line} → {reply}");
    }
    let mut id = 0u64;
    for (conn, reqs) in [(&mut c, &control[..]), (&mut q, &query[..])] {
        for r in reqs {
            id += 1;
            let mut r = r.clone();
            r["id"] = json!(id);
            let line = r.to_string();
            conn.wr.write_all(format!("{line}\n").as_bytes()).expect("write");
            let reply = conn.reply(true).unwrap_or_else(|| panic!("{line}: no reply\n{}", rig.log_text()));
            if let Err(e) = check_reply(&line, Some(&json!(id)), &reply) {
                panic!("{e}\n{}", rig.log_text());
            }
        }
    }
}

/// Searches and exports that get past the argument checks: names the dictionary knows,
/// modes that parse, parts, keys and ranges that exist, one odd value at a time.
fn searches(rig: &Rig) {
    let q = std::cell::RefCell::new(Conn::open(&rig.query_path()));
    let taught =
        prop::sample::select(&["Yoi > Hikite", "Hikite > SeikenChudanTsuki", "Hikite", "Yoi > GedanBarai"][..]);
    let valid_part = prop::sample::select(&["head", "right_arm", "left_arm", "trunk", "legs", "body"][..]);
    let mode = prop::sample::select(MODES);
    let key = "[A-E\\-]{30}";
    let strategy = (0u8..5, taught, valid_part, mode, key, 1u64..40, 0u64..30, 0u64..40);
    let cases = std::env::var("BUYOFU_FUZZ_CASES").ok().and_then(|s| s.parse::<u32>().ok()).map_or(300, |n| n / 5);
    let tally = std::cell::RefCell::new(std::collections::BTreeMap::<String, u64>::new());
    let mut runner = TestRunner::new(PtConfig { cases, failure_persistence: None, ..PtConfig::default() });
    let result = runner.run(&strategy, |(what, name, part, mode, key, limit, a, b)| {
        let req = match what {
            0 => json!({"cmd": "search", "name": name, "part": part, "mode": mode, "limit": limit}),
            1 => json!({"cmd": "search.like", "motion": a, "part": part, "mode": mode, "limit": limit}),
            2 => json!({"cmd": "search.key", "key": key, "part": part, "mode": mode, "limit": limit}),
            3 => json!({"cmd": "search", "name": name, "mode": mode, "take": 1}),
            _ => json!({"cmd": "export", "take": 1, "from": a, "to": b,
                        "format": if limit % 2 == 0 { "bvh" } else { "csv" },
                        "frame": if a % 2 == 0 { "raw" } else { "standardized" }}),
        };
        let mut line = req.to_string();
        line.truncate(line.len() - 1);
        line.push_str(",\"id\":7}\n");
        let mut q = q.borrow_mut();
        q.wr.write_all(line.as_bytes()).map_err(|e| TestCaseError::fail(e.to_string()))?;
        let r = q.reply(false).ok_or_else(|| TestCaseError::fail(format!("{line}: connection closed")))?;
        let what = r["code"].as_str().or(r["class"].as_str()).unwrap_or("?").to_string();
        *tally.borrow_mut().entry(what).or_default() += 1;
        check_reply(line.trim_end(), Some(&json!(7)), &r)
    });
    if let Err(e) = result {
        panic!("{e}\n{}", rig.log_text());
    }
    eprintln!("{cases} searches and exports: {:?}", tally.borrow());
}

/// One random request of the soak: the shapes clients send, good and bad, cheap enough
/// that 100,000 take well under a minute.
/// The line and the id its reply must carry (none for a line that is not a request).
fn soak_request(rng: &mut SmallRng, control: bool, id: u64) -> (String, Option<u64>) {
    let pick = |rng: &mut SmallRng, xs: &[&'static str]| xs[rng.gen_range(0..xs.len())];
    let part = pick(rng, PARTS);
    let small = rng.gen_range(0..30u64);
    let v = if control {
        match rng.gen_range(0..100) {
            0..=39 => json!({"cmd": "status"}),
            40..=49 => json!({"cmd": "flush"}),
            50 => json!({"cmd": "mark", "part": part}),
            51..=59 => json!({"cmd": "name", "motion": small, "name": pick(rng, NAMES)}),
            60..=64 => json!({"cmd": "name", "take": small, "from": rng.gen_range(0..500), "to": rng.gen_range(0..500),
                              "name": pick(rng, NAMES), "part": part}),
            65..=69 => json!({"cmd": "take.start", "actor": "A1"}),
            70..=74 => json!({"cmd": "take.purge", "take": 1}),
            75..=79 => json!({"cmd": "rekey", "n": small, "m": 40}),
            80..=84 => json!({"cmd": "take.discard", "take": 1000 + small}),
            85..=89 => json!({"cmd": "status", "verbose": true}),
            90..=94 => json!({"cmd": pick(rng, &["takes", "search", "watch", "", "STATUS"])}),
            _ => return (garbage(rng), None),
        }
    } else {
        match rng.gen_range(0..100) {
            0..=14 => json!({"cmd": "devices"}),
            15..=24 => json!({"cmd": "takes"}),
            25..=34 => json!({"cmd": "poll", "frames": pick(rng, &["raw", "standardized"])}),
            35..=44 => json!({"cmd": "motions", "limit": rng.gen_range(0..20), "part": part}),
            45..=54 => json!({"cmd": "motion", "motion": small}),
            55..=64 => json!({"cmd": "search", "name": pick(rng, NAMES), "part": part, "mode": pick(rng, MODES)}),
            65..=69 => json!({"cmd": "search.key", "key": "C".repeat(rng.gen_range(0..40)), "part": part}),
            70..=74 => json!({"cmd": "search.like", "motion": small, "mode": pick(rng, MODES)}),
            75..=79 => json!({"cmd": "words"}),
            80..=84 => json!({"cmd": "dictionary", "part": part}),
            85..=89 => json!({"cmd": "motions", "cursor": u64::MAX, "take": small}),
            90..=94 => json!({"cmd": pick(rng, &["status", "take.stop", "export.all", "", "Takes"])}),
            _ => return (garbage(rng), None),
        }
    };
    let mut v = v;
    v["id"] = json!(id);
    (v.to_string(), Some(id))
}

/// A line that is not a request: cut JSON, not an object, random bytes made text.
fn garbage(rng: &mut SmallRng) -> String {
    match rng.gen_range(0..4) {
        0 => "{\"cmd\":\"status\"".into(),
        1 => "[1,2,3]".into(),
        2 => "{\"cmd\":5}".into(),
        _ => {
            let len = rng.gen_range(1..60);
            let s: String = (0..len).map(|_| rng.gen_range(b'!'..=b'~') as char).collect();
            format!("x{s}")
        }
    }
}

/// Reads a watching connection until `soaking` turns false: the FRAMEs pushed, and the
/// events it was told it missed (`LAG`).
fn watch_until(w: &mut Conn, soaking: &std::sync::atomic::AtomicBool) -> (u64, u64) {
    w.rd.get_ref().set_read_timeout(Some(Duration::from_millis(200))).expect("timeout");
    let (mut frames, mut lagged) = (0, 0);
    let mut line = String::new();
    while soaking.load(std::sync::atomic::Ordering::Relaxed) {
        // A timeout keeps what was read of the line; the next call completes it.
        match w.rd.read_line(&mut line) {
            Ok(0) => panic!("the watcher was disconnected"),
            Ok(_) => {
                frames += line.starts_with("{\"class\":\"FRAME\"") as u64;
                lagged += line.starts_with("{\"class\":\"LAG\"") as u64;
                line.clear();
            }
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {}
            Err(e) => panic!("watcher: {e}"),
        }
    }
    (frames, lagged)
}

const SOAK_REQUESTS: u64 = 100_000;
/// Connections per socket, each with this many requests in flight.
const SOAK_CONNS: u64 = 3;
const SOAK_WINDOW: usize = 64;

/// Sends `count` requests on one connection, `SOAK_WINDOW` at a time, and checks that
/// each gets its reply, in order, never `internal`.
fn soak_conn(path: &Path, control: bool, seed: u64, count: u64) -> Result<u64, String> {
    let mut c = Conn::open(path);
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut sent = 0u64;
    let mut out = String::with_capacity(SOAK_WINDOW * 128);
    let mut ids = Vec::with_capacity(SOAK_WINDOW);
    while sent < count {
        out.clear();
        ids.clear();
        for _ in 0..SOAK_WINDOW.min((count - sent) as usize) {
            let id = seed * 1_000_000 + sent;
            let (line, id) = soak_request(&mut rng, control, id);
            ids.push(id);
            out.push_str(&line);
            out.push('\n');
            sent += 1;
        }
        c.wr.write_all(out.as_bytes()).map_err(|e| format!("write: {e}"))?;
        for id in &ids {
            let r = c.reply(false).ok_or("the connection closed with replies missing")?;
            let got = r.get("id").and_then(Value::as_u64);
            if r["class"].as_str().is_none() || (id.is_some() && got != *id) {
                return Err(format!("expected the reply to id {id:?}, got {r}"));
            }
            if r["code"] == "internal" {
                return Err(format!("internal error: {r}"));
            }
        }
    }
    Ok(sent)
}

#[test]
fn soak_of_random_requests_keeps_capture_at_full_rate() {
    let _one = one_rig();
    let rig = fuzz_rig();
    let mut q = rig.query();
    let mut c = rig.control();
    let dev = |q: &mut daemon_util::Client| q.ok(json!({"cmd": "devices"}))["devices"][0].clone();
    let before = dev(&mut q);
    let stored_before = c.ok(json!({"cmd": "status"}))["take"]["frames"].as_u64().expect("a take is open");
    // A watcher of standardized frames all along: it must get every frame, none skipped.
    let mut w = Conn::open(&rig.query_path());
    w.wr.write_all(b"{\"cmd\":\"watch\",\"frames\":\"standardized\",\"id\":1}\n").expect("watch");
    assert_eq!(w.reply(true).expect("watch reply")["class"], "ACK");
    let soaking = std::sync::atomic::AtomicBool::new(true);
    let t0 = Instant::now();
    let per_conn = SOAK_REQUESTS.div_ceil(2 * SOAK_CONNS);
    let (results, watched) = std::thread::scope(|s| {
        let watcher = s.spawn(|| watch_until(&mut w, &soaking));
        let handles: Vec<_> = (0..2 * SOAK_CONNS)
            .map(|k| {
                let control = k % 2 == 0;
                let path = if control { rig.control_path() } else { rig.query_path() };
                s.spawn(move || soak_conn(&path, control, k + 1, per_conn))
            })
            .collect();
        let results: Vec<Result<u64, String>> = handles.into_iter().map(|h| h.join().expect("soak thread")).collect();
        soaking.store(false, std::sync::atomic::Ordering::Relaxed);
        (results, watcher.join().expect("watcher"))
    });
    let elapsed = t0.elapsed().as_secs_f64();
    let after = dev(&mut q);
    let status = c.ok(json!({"cmd": "status"}));
    let mut total = 0;
    for r in results {
        total += r.unwrap_or_else(|e| panic!("soak: {e}\n{}", rig.log_text()));
    }
    assert!(total >= SOAK_REQUESTS, "{total} requests");
    assert_no_panic(&rig);

    let frames = after["frames"].as_u64().unwrap() - before["frames"].as_u64().unwrap();
    let fps = frames as f64 / elapsed;
    let configured = after["configured_fps"].as_f64().unwrap();
    eprintln!(
        "soak: {total} requests in {elapsed:.1} s ({:.0}/s) on {} connections; capture {fps:.2} fps of {configured}; \
         {} frames pushed to a watcher",
        total as f64 / elapsed,
        2 * SOAK_CONNS,
        watched.0
    );
    // Full rate: the daemon polls once a frame period whatever the sockets do (5% for
    // the edges of the measurement), nothing dropped on the way, every frame stored.
    assert!(fps >= configured * 0.95, "capture fell to {fps:.2} fps (configured {configured}) during the soak");
    assert_eq!(after["overflow"], before["overflow"], "frames dropped between link and pipeline: {after}");
    assert_eq!(after["reconnects"], before["reconnects"], "{after}");
    assert_eq!(status["take"]["id"], 1, "the take stayed open: {status}");
    let (got, lagged) = watched;
    assert_eq!(lagged, 0, "the watcher was told LAG");
    assert!(got + 2 >= frames, "{frames} frames captured, {got} pushed to the watcher");
    let stored = status["take"]["frames"].as_u64().unwrap() - stored_before;
    assert!(stored + 2 >= frames, "{frames} frames received, {stored} stored");
}
