//! Every kind of bad input, on both sockets, during a take: each gets an ERROR whose code
//! and message say what was wrong, the connection stays usable (except after an over-long
//! line, which closes it), and nothing in capture or the database changes.

mod daemon_util;

use daemon_util::{calibrate, Client, Rig, RigOptions};
use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use std::io::Write;
use std::time::Duration;

/// Sends a raw line and expects an ERROR with `code`; returns the message.
fn raw_err(c: &mut Client, line: &[u8], code: &str) -> String {
    let mut l = line.to_vec();
    l.push(b'\n');
    c.send_raw(&l);
    let r = c.reply();
    assert_eq!(r["class"], "ERROR", "{:?} → {r}", String::from_utf8_lossy(line));
    assert_eq!(r["code"], code, "{:?} → {r}", String::from_utf8_lossy(line));
    r["message"].as_str().unwrap().to_string()
}

fn contains(msg: &str, words: &[&str]) {
    for w in words {
        assert!(msg.contains(w), "message {msg:?} does not mention {w:?}");
    }
}

/// The database's takes and motions, without the moving frame counter of the open take.
fn snapshot(q: &mut Client) -> (Vec<Value>, Value) {
    let mut takes: Vec<Value> = q.ok(json!({"cmd": "takes"}))["takes"].as_array().unwrap().clone();
    for t in &mut takes {
        t.as_object_mut().unwrap().remove("frames");
    }
    (takes, q.ok(json!({"cmd": "motions", "limit": 1000}))["motions"].clone())
}

#[test]
fn bad_input_is_answered_and_changes_nothing() {
    let rig = Rig::start(RigOptions::default());
    let mut c = rig.control();
    let mut q = rig.query();
    calibrate(&mut c, "A1");
    c.ok(json!({"cmd": "take.start", "actor": "A1"}));
    std::thread::sleep(Duration::from_millis(400));
    c.ok(json!({"cmd": "mark"}));
    let before = snapshot(&mut q);
    let frames_before = c.ok(json!({"cmd": "status"}))["take"]["frames"].as_u64().unwrap();

    // Not JSON, not an object, no command.
    contains(&raw_err(&mut c, br#"{"cmd":"status""#, "bad_json"), &["malformed JSON"]);
    contains(&raw_err(&mut c, b"status", "bad_json"), &["JSON"]);
    contains(&raw_err(&mut c, &[0xff, 0xfe, b'{', b'}'], "bad_json"), &["UTF-8"]);
    contains(&raw_err(&mut c, b"[1,2]", "not_object"), &["an array"]);
    contains(&raw_err(&mut c, b"\"status\"", "not_object"), &["a string"]);
    contains(&raw_err(&mut c, b"42", "not_object"), &["a number"]);
    contains(&raw_err(&mut c, b"null", "not_object"), &["null"]);
    let r = c.send(&json!({"id": "x1"}));
    assert_eq!((r["code"].clone(), r["id"].clone()), (json!("missing_cmd"), json!("x1")), "{r}");
    contains(&c.err(json!({"cmd": 7}), "missing_cmd"), &["\"cmd\" must be a string"]);

    // Unknown commands, on the wrong socket too.
    contains(&c.err(json!({"cmd": "take.begin"}), "unknown_command"), &["take.begin", "take.start"]);
    contains(&c.err(json!({"cmd": "search", "name": "Gedan > Jodan"}), "unknown_command"), &["query socket"]);
    contains(&q.err(json!({"cmd": "dictionary.rebuild"}), "unknown_command"), &["control socket"]);
    contains(&c.err(json!({"cmd": "takes"}), "unknown_command"), &["query socket"]);
    contains(&q.err(json!({"cmd": "take.stop"}), "unknown_command"), &["control socket"]);

    // Wrong types, bad values, unknown arguments.
    for (req, words) in [
        (json!({"cmd": "take.start", "actor": 5}), vec!["actor", "must be a string", "a number"]),
        (json!({"cmd": "take.start"}), vec!["actor", "required"]),
        (json!({"cmd": "take.start", "actor": ""}), vec!["actor", "empty"]),
        (json!({"cmd": "take.start", "actor": "A1", "lable": "x"}), vec!["unknown argument", "lable"]),
        (json!({"cmd": "take.stop", "force": true}), vec!["force", "no arguments"]),
        (json!({"cmd": "mark", "part": 3}), vec!["part", "must be a string"]),
        (json!({"cmd": "mark", "part": "tail"}), vec!["unknown part", "tail"]),
        (json!({"cmd": "take.discard", "take": 1.5}), vec!["take", "non-negative integer"]),
        (json!({"cmd": "take.purge", "take": "1"}), vec!["take", "non-negative integer"]),
        (json!({"cmd": "name", "motion": "x", "name": "A > B"}), vec!["motion", "non-negative integer"]),
        (json!({"cmd": "name", "motion": 1}), vec!["name", "required"]),
        (json!({"cmd": "name", "take": -1, "from": 0, "to": 9, "name": "A"}), vec!["take"]),
        (json!({"cmd": "name", "take": 1, "from": 5, "to": 6, "name": "A"}), vec!["2 frames"]),
        (json!({"cmd": "name", "name": "A"}), vec!["motion", "take"]),
        (json!({"cmd": "name", "motion": 1, "name": "A > B > C"}), vec!["cannot be used"]),
        (json!({"cmd": "name", "take": 1, "from": 0, "to": 9, "name": "- _ -"}), vec!["cannot be used"]),
        (json!({"cmd": "calibrate", "actor": []}), vec!["actor", "an array"]),
        (json!({"cmd": "rekey", "n": "five", "m": 5}), vec!["n"]),
        (json!({"cmd": "rekey", "n": 1, "m": 5}), vec!["n = 1"]),
        (json!({"cmd": "rekey", "n": 5, "m": 40}), vec!["m = 40"]),
    ] {
        let msg = c.err(req.clone(), "bad_argument");
        contains(&msg, &words);
    }
    for (req, words) in [
        (json!({"cmd": "motions", "limit": 0}), vec!["limit"]),
        (json!({"cmd": "motions", "limit": "x"}), vec!["limit"]),
        (json!({"cmd": "motions", "part": "wing"}), vec!["wing"]),
        (json!({"cmd": "motion", "motion": 1, "frames": "json"}), vec!["frames", "raw, standardized"]),
        (json!({"cmd": "watch", "decimate": 0}), vec!["decimate"]),
        (json!({"cmd": "watch", "frames": "cooked"}), vec!["frames"]),
        (json!({"cmd": "watch", "motions": "yes"}), vec!["motions", "true or false"]),
        (json!({"cmd": "poll", "frames": 1}), vec!["frames"]),
        (json!({"cmd": "takes", "all": true}), vec!["all"]),
        (json!({"cmd": "search", "name": 5}), vec!["name", "must be a string"]),
        (json!({"cmd": "search", "name": "Age Uke", "part": "tail"}), vec!["tail", "body"]),
        (json!({"cmd": "search", "name": "Age Uke", "mode": "fuzzy"}), vec!["fuzzy", "modes"]),
        (json!({"cmd": "search", "name": "Age Uke", "limit": 5000}), vec!["limit"]),
        (json!({"cmd": "search.key", "key": "ABC", "part": "right_arm"}), vec!["key"]),
        (json!({"cmd": "search.key", "key": "A".repeat(30)}), vec!["part"]),
        (json!({"cmd": "search.like", "motion": "x"}), vec!["motion", "non-negative integer"]),
        (json!({"cmd": "words", "all": true}), vec!["all"]),
    ] {
        let msg = q.err(req.clone(), "bad_argument");
        contains(&msg, &words);
    }

    contains(&raw_err(&mut q, br#"{"cmd":"motion","id":"m"}"#, "bad_argument"), &["\"motion\""]);

    // Ids that do not exist; states that do not allow it.
    contains(&c.err(json!({"cmd": "take.discard", "take": 999}), "no_such_take"), &["999"]);
    contains(&c.err(json!({"cmd": "take.purge", "take": 999}), "no_such_take"), &["999"]);
    contains(&c.err(json!({"cmd": "take.purge", "take": 1}), "bad_state"), &["discard"]);
    contains(&c.err(json!({"cmd": "name", "motion": 999, "name": "A > B"}), "no_such_motion"), &["999"]);
    contains(&c.err(json!({"cmd": "name", "take": 999, "from": 0, "to": 9, "name": "A"}), "no_such_take"), &["999"]);
    contains(&c.err(json!({"cmd": "take.start", "actor": "A2"}), "take_open"), &["take.stop"]);
    contains(&c.err(json!({"cmd": "rekey", "n": 6, "m": 6}), "take_open"), &["stop it first"]);
    contains(&q.err(json!({"cmd": "motion", "motion": 999}), "no_such_motion"), &["999"]);
    contains(&q.err(json!({"cmd": "motions", "take": 999}), "no_such_take"), &["999"]);
    contains(&q.err(json!({"cmd": "search.like", "motion": 999}), "no_such_motion"), &["999"]);
    // Unknown motion words (nothing is named yet: the dictionary is empty, and says so).
    contains(
        &q.err(json!({"cmd": "search", "name": "Gedan > Jodan"}), "unknown_word"),
        &["'gedan'", "'jodan'", "dictionary is empty"],
    );
    contains(&q.err(json!({"cmd": "search.key", "key": "-".repeat(30), "part": "legs"}), "blank_key"), &["all '-'"]);

    // Random garbage lines: one ERROR each, never a crash.
    let mut rng = rand::rngs::SmallRng::seed_from_u64(11);
    for _ in 0..150 {
        let len = rng.gen_range(1..300);
        let mut line: Vec<u8> = (0..len).map(|_| rng.gen_range(0u8..=255)).filter(|b| *b != b'\n').collect();
        if rng.gen_bool(0.5) {
            line.insert(0, b'{');
        }
        if line.iter().all(|b| b.is_ascii_whitespace()) {
            continue;
        }
        line.push(b'\n');
        c.send_raw(&line);
        assert_eq!(c.reply()["class"], "ERROR");
    }

    // Both connections still work; the take is the same and still recording; the database
    // is as it was.
    std::thread::sleep(Duration::from_millis(200));
    let status = c.ok(json!({"cmd": "status"}));
    assert_eq!(status["take"]["id"], 1, "{status}");
    assert!(status["take"]["frames"].as_u64().unwrap() > frames_before, "{status}");
    assert_eq!(snapshot(&mut q), before);

    // An over-long line: ERROR, then the connection is closed; the daemon serves on.
    for with_newline in [true, false] {
        let mut long = rig.control();
        let mut line = br#"{"cmd":"status","pad":""#.to_vec();
        line.extend(std::iter::repeat_n(b'x', 70 * 1024));
        line.extend_from_slice(b"\"}");
        if with_newline {
            line.push(b'\n');
        }
        let _ = long.writer.write_all(&line);
        let r = long.line().expect("an ERROR before the close");
        assert_eq!((r["class"].clone(), r["code"].clone()), (json!("ERROR"), json!("line_too_long")), "{r}");
        contains(r["message"].as_str().unwrap(), &["65536"]);
        assert!(long.line().is_none(), "the connection stays open after an over-long line");
    }
    assert_eq!(c.ok(json!({"cmd": "status"}))["take"]["id"], 1);
    c.ok(json!({"cmd": "take.stop"}));
    assert!(rig.daemon.as_ref().is_some(), "daemon still running");
}
