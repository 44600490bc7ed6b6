//! docs/PROTOCOL.md: every example request is sent to a live daemon (in an order that
//! makes them all meaningful) and each reply has the documented shape: the same class,
//! at least the documented members with the same JSON types; error examples give the
//! documented code. The greeting and the pushed FRAME, MOTION and PROGRESS objects are
//! checked against their examples too. `BUYOFU_DOC_DUMP=1` prints the actual replies.

mod daemon_util;

use daemon_util::{assert_shape, doc_examples, example, Client, Example, Rig, RigOptions};
use serde_json::Value;
use std::collections::BTreeSet;
use std::time::Duration;

struct Doc {
    all: Vec<Example>,
    sent: BTreeSet<String>,
    dump: bool,
}

impl Doc {
    /// Sends example request `label` on `c` and checks the reply against its example.
    fn send(&mut self, c: &mut Client, label: &str) -> Value {
        let req = example(&self.all, "request", label).clone();
        let want = example(&self.all, "reply", label).clone();
        let got = c.send(&req);
        if self.dump {
            println!("```json reply {label}\n{got}\n```");
            self.sent.insert(label.to_string());
            return got;
        }
        assert_eq!(got["class"], want["class"], "{label}: {req} → {got}");
        if want["class"] == "ERROR" {
            assert_eq!(got["code"], want["code"], "{label}: {req} → {got}");
        }
        assert_shape(&want, &got, label);
        if let Some(id) = req.get("id") {
            assert_eq!(got.get("id"), Some(id), "{label}: id not echoed");
        }
        self.sent.insert(label.to_string());
        got
    }

    fn push(&self, class: &str, got: &Value) {
        if self.dump {
            println!("```json push {class}\n{got}\n```");
            return;
        }
        assert_shape(example(&self.all, "push", class), got, class);
    }
}

#[test]
fn every_example_of_the_protocol_document_gets_a_reply_of_its_shape() {
    let rig = Rig::start(RigOptions::default());
    let mut doc = Doc { all: doc_examples(), sent: BTreeSet::new(), dump: std::env::var("BUYOFU_DOC_DUMP").is_ok() };
    let mut c = rig.control();
    let mut q = rig.query();
    let mut w = rig.query();
    if doc.dump {
        println!("```json greeting VERSION\n{}\n```", c.version);
    }
    assert_shape(example(&doc.all, "greeting", "VERSION"), &c.version, "VERSION");
    assert_shape(example(&doc.all, "greeting", "VERSION"), &q.version, "VERSION");
    doc.send(&mut w, "watch");
    // Before any motion: no range is shared by all parts.
    doc.send(&mut q, "error.query.no_shared_ranges");

    doc.send(&mut c, "calibrate");
    doc.send(&mut c, "take.start");
    std::thread::sleep(Duration::from_millis(900));
    doc.send(&mut c, "status");
    let mark = doc.send(&mut c, "mark");
    std::thread::sleep(Duration::from_millis(500));
    doc.send(&mut c, "mark.part");
    doc.send(&mut c, "flush");
    doc.send(&mut q, "poll");
    std::thread::sleep(Duration::from_millis(400));
    doc.send(&mut c, "take.stop");
    doc.send(&mut c, "name.motion");
    doc.send(&mut c, "name.range");
    let frame = w.wait_push("FRAME", Duration::from_secs(3));
    doc.push("FRAME", &frame);
    let motion = w.wait_push("MOTION", Duration::from_secs(3));
    doc.push("MOTION", &motion);

    for label in [
        "takes",
        "motions",
        "motion",
        "motion.frames",
        "motion.standardized",
        "devices",
        "export",
        "export.range",
        "export.motions",
    ] {
        doc.send(&mut q, label);
    }

    // Teacher data for the searches: the first marked range named as a whole (five new
    // motions sharing it), and the right arm's next range.
    let seq = mark["seq"].as_u64().expect("mark seq");
    c.ok(serde_json::json!({"cmd": "name", "take": 1, "from": 0, "to": seq, "name": "Age Uke"}));
    c.ok(serde_json::json!({"cmd": "name", "take": 1, "part": "right_arm", "from": seq, "to": seq + 12,
        "name": "Gedan Barai > Age Uke"}));
    doc.send(&mut c, "dictionary.rebuild");
    for label in ["words", "dictionary", "search", "search.part", "search.knn", "search.like", "search.key"] {
        doc.send(&mut q, label);
    }
    // The range search's teachers: a range whose five motions carry one name (the
    // mark's first range, motions 1 to 5).
    for id in 1..=5 {
        c.ok(serde_json::json!({"cmd": "name", "motion": id, "name": "Age Uke"}));
    }
    doc.send(&mut q, "search.ranges");
    doc.send(&mut c, "rekey");
    let progress = c.pushes.iter().find(|p| p["class"] == "PROGRESS").expect("rekey pushed PROGRESS").clone();
    doc.push("PROGRESS", &progress);

    // A second take to throw away.
    c.ok(example(&doc.all, "request", "take.start").clone());
    std::thread::sleep(Duration::from_millis(300));
    c.ok(serde_json::json!({"cmd": "take.stop"}));
    doc.send(&mut c, "take.discard");
    doc.send(&mut c, "take.purge");

    // The error examples, on the socket each names.
    let errors: Vec<String> = doc
        .all
        .iter()
        .filter(|e| e.role == "request" && e.label.starts_with("error.") && !doc.sent.contains(&e.label))
        .map(|e| e.label.clone())
        .collect();
    for label in errors {
        let on_query = label.starts_with("error.query.");
        doc.send(if on_query { &mut q } else { &mut c }, &label);
    }

    // Every request example was sent; every documented error code is one the daemon has.
    let documented: BTreeSet<String> =
        doc.all.iter().filter(|e| e.role == "request").map(|e| e.label.clone()).collect();
    assert_eq!(documented, doc.sent, "requests documented but not exercised, or exercised but not documented");
    let codes: BTreeSet<&str> = buyofu::daemon::protocol::Code::ALL.iter().map(|c| c.as_str()).collect();
    let text =
        std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("docs/PROTOCOL.md")).unwrap();
    for code in &codes {
        assert!(text.contains(&format!("`{code}`")), "error code {code} is not documented");
    }
    for e in doc.all.iter().filter(|e| e.role == "reply" && e.value["class"] == "ERROR") {
        assert!(codes.contains(e.value["code"].as_str().unwrap()), "{}: unknown code", e.label);
    }
}
