//! Human-readable forms of the daemon's objects (docs/PROTOCOL.md classes). The offline
//! commands build the same objects, so one printer serves both.

use crate::table::{cell, Table};
use serde_json::Value;

/// `--json`: the object as one line, else the human form.
pub fn emit(v: &Value, json: bool, human: impl FnOnce(&Value)) {
    if json {
        println!("{v}");
    } else {
        human(v)
    }
}

/// Members of an object other than the framing ones, as `key=value`.
fn pairs(v: &Value) -> String {
    let Some(m) = v.as_object() else { return v.to_string() };
    m.iter()
        .filter(|(k, _)| !matches!(k.as_str(), "class" | "id" | "cmd"))
        .map(|(k, x)| match x {
            Value::Object(_) => format!("{k}={x}"),
            _ => format!("{k}={}", cell(x)),
        })
        .collect::<Vec<_>>()
        .join("  ")
}

/// An `ACK`: the command and what it did.
pub fn ack(v: &Value) {
    println!("{}: {}", v["cmd"].as_str().unwrap_or("ok"), pairs(v));
    if let Some(w) = v["warning"].as_str() {
        eprintln!("warning: {}", buyofu::escape::escaped(w));
    }
}

/// `STATUS`: one line per member.
pub fn status(v: &Value) {
    let Some(m) = v.as_object() else { return };
    for (k, x) in m.iter().filter(|(k, _)| !matches!(k.as_str(), "class" | "id")) {
        let text = match x {
            Value::Object(_) => pairs(x),
            Value::Array(a) => a.iter().map(pairs).collect::<Vec<_>>().join("; "),
            _ => cell(x),
        };
        println!("{k:<12} {text}");
    }
}

pub fn takes(v: &Value) {
    let mut t = Table::new(&[">id", "actor", "label", "state", ">frames", "started", "stopped", "calibrated", ">gaps"]);
    for x in v["takes"].as_array().into_iter().flatten() {
        t.row(vec![
            cell(&x["id"]),
            cell(&x["actor"]),
            cell(&x["label"]),
            cell(&x["state"]),
            cell(&x["frames"]),
            cell(&x["started"]),
            cell(&x["stopped"]),
            cell(&x["calibrated"]),
            x["gaps"].as_array().map_or(0, Vec::len).to_string(),
        ]);
    }
    t.print();
}

/// A table of motions (the objects of `MOTIONS`, `MOTION` and the offline `motions`).
pub fn motions<'a>(list: impl IntoIterator<Item = &'a Value>) -> usize {
    let mut t = Table::new(&[">id", ">take", "part", ">frames", "source", "key", "name"]);
    for m in list {
        t.row(vec![
            cell(&m["id"]),
            cell(&m["take"]),
            cell(&m["part"]),
            cell(&m["frames"]),
            cell(&m["source"]),
            cell(&m["key"]),
            cell(&m["name"]),
        ]);
    }
    let n = t.rows_len();
    t.print();
    n
}

/// `MOTION`: the motion, its names and, if asked, its frames.
pub fn motion(v: &Value) {
    motions([&v["motion"]]);
    for h in v["history"].as_array().into_iter().flatten() {
        println!("named \"{}\" by uid {} at {}", cell(&h["name"]), cell(&h["uid"]), cell(&h["time"]));
    }
    if let Some(frames) = v["frames"].as_array() {
        println!("{} frames ({})", frames.len(), cell(&v["kind"]));
        let mut t = Table::new(&[">seq", "site", "valid", "pos", "quat"]);
        for f in frames {
            for s in f["sensors"].as_array().into_iter().flatten() {
                t.row(vec![cell(&f["seq"]), cell(&s["site"]), cell(&s["valid"]), vec3(&s["pos"]), vec3(&s["quat"])]);
            }
        }
        t.print();
    }
}

fn vec3(v: &Value) -> String {
    match v.as_array() {
        Some(a) => {
            let xs: Vec<String> = a.iter().map(|x| x.as_f64().map_or("-".into(), |f| format!("{f:.4}"))).collect();
            xs.join(" ")
        }
        None => "-".into(),
    }
}

pub fn devices(v: &Value) {
    for (i, d) in v["devices"].as_array().into_iter().flatten().enumerate() {
        if i > 0 {
            println!();
        }
        status(d);
    }
}

/// A `FRAME` (pushed by `watch`, or the frame of `POLL`): one line, the head sensor shown.
pub fn frame(f: &Value) {
    let sensors = f["sensors"].as_array();
    let first = sensors.and_then(|s| s.first());
    println!(
        "{} take={} seq={} {} sensors={} {}={}",
        cell(&f["time"]),
        cell(&f["take"]),
        cell(&f["seq"]),
        cell(&f["kind"]),
        sensors.map_or(0, Vec::len),
        first.map_or("-".into(), |s| cell(&s["site"])),
        first.map_or("-".into(), |s| vec3(&s["pos"])),
    );
}

pub fn poll(v: &Value) {
    println!("connected={} age_ms={}", cell(&v["connected"]), cell(&v["age_ms"]));
    if v["frame"].is_null() {
        println!("no frame yet");
    } else {
        frame(&v["frame"]);
    }
}

/// Anything pushed on a watching connection.
pub fn pushed(v: &Value) {
    match v["class"].as_str() {
        Some("FRAME") => frame(v),
        Some("MOTION") => {
            let m = &v["motion"];
            println!(
                "motion {} take={} {} {} {} {}",
                cell(&m["id"]),
                cell(&m["take"]),
                cell(&m["part"]),
                cell(&m["frames"]),
                cell(&m["key"]),
                cell(&m["name"])
            );
        }
        Some("DEVICE") => println!("device {}: {}", cell(&v["event"]), pairs(v)),
        Some("LAG") => {
            eprintln!("lagging: {} events dropped ({} in all)", cell(&v["dropped"]), cell(&v["total_dropped"]))
        }
        _ => println!("{v}"),
    }
}

/// `PROGRESS` of a long command, on standard error.
pub fn progress(v: &Value) {
    if v["class"] == "PROGRESS" {
        eprintln!("{}: {}/{}", v["cmd"].as_str().unwrap_or("progress"), cell(&v["done"]), cell(&v["total"]));
    }
}

/// `SEARCH`: the generated key(s), then the hits.
pub fn search(v: &Value) {
    let like = v.get("like").filter(|l| !l.is_null()).map(|l| format!(" like motion {}", cell(l))).unwrap_or_default();
    println!(
        "search {}{} part={} mode={}",
        v["name"].as_str().map_or("-".into(), |n| format!("\"{}\"", buyofu::escape::escaped(n))),
        like,
        cell(&v["part"]),
        cell(&v["mode"])
    );
    let hits = v["hits"].as_array().cloned().unwrap_or_default();
    if v["mode"].as_str().is_some_and(|m| m.starts_with("ranges")) {
        let skipped = v["skipped"].as_array().map_or(0, Vec::len);
        println!("searched takes {} ({} frames), skipped {skipped}", cell(&v["takes"]), cell(&v["frames"]));
        let mut t = Table::new(&[">take", ">frames", ">distance", ">spans", "motions", "name"]);
        for h in &hits {
            t.row(vec![
                cell(&h["take"]),
                cell(&h["frames"]),
                dist(&h["distance"]),
                cell(&h["spans"]),
                cell(&h["motions"]),
                cell(&h["name"]),
            ]);
        }
        t.print();
    } else if v["part"] == "body" {
        for (p, k) in v["keys"].as_object().into_iter().flatten() {
            println!("key {p:<10} {}", cell(k));
        }
        let mut t = Table::new(&[">take", ">frames", ">distance", "motions", "name"]);
        for h in &hits {
            let ms = h["motions"].as_object().map_or(String::new(), |m| {
                m.iter().map(|(p, id)| format!("{p}={}", cell(id))).collect::<Vec<_>>().join(" ")
            });
            t.row(vec![cell(&h["take"]), cell(&h["frames"]), dist(&h["distance"]), ms, cell(&h["name"])]);
        }
        t.print();
    } else {
        println!("key {}", cell(&v["key"]));
        let mut t = Table::new(&[">motion", ">take", "part", ">frames", "key", ">distance", "name"]);
        for h in &hits {
            t.row(vec![
                cell(&h["motion"]),
                cell(&h["take"]),
                cell(&h["part"]),
                cell(&h["frames"]),
                cell(&h["key"]),
                dist(&h["distance"]),
                cell(&h["name"]),
            ]);
        }
        t.print();
    }
    let more = if v["truncated"] == true { " (more: raise --limit)" } else { "" };
    eprintln!("{} hits{more}", hits.len());
}

fn dist(v: &Value) -> String {
    v.as_f64().map_or_else(|| cell(v), |d| format!("{d:.3}"))
}

/// `WORDS`: the vocabulary with counts.
pub fn words(v: &Value) {
    let mut t = Table::new(&["word", ">count"]);
    for w in v["words"].as_array().into_iter().flatten() {
        t.row(vec![cell(&w["word"]), cell(&w["count"])]);
    }
    t.print();
}

/// A `DICTIONARY` reply: one line per entry, as `buyofu dictionary --db` prints them.
pub fn dictionary(v: &Value) {
    let mut t = Table::new(&["part", "entry", ">count", "partial"]);
    for e in v["entries"].as_array().into_iter().flatten() {
        let words: Vec<&str> = e["words"].as_array().into_iter().flatten().filter_map(Value::as_str).collect();
        t.row(vec![cell(&e["part"]), words.join("+"), cell(&e["count"]), cell(&e["partial"])]);
    }
    t.print();
}
