//! The boundary detector end to end: F1 floors on the synthetic performer's truth and on the
//! joined Shorin-ryu clips (skipped with a message when `../shared/data` is absent; the
//! environment variable `BUYOFU_DATA` points elsewhere), no allocation per frame, and the
//! `buyofu eval-boundaries` command.

mod alloc_count;

use alloc_count::allocs;
use buyofu::part::Part;
use buyofu::segment::{eval, BothMerger, DetectorConfig, PartDetector};
use std::path::PathBuf;

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("BUYOFU_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")));
    let sessions = dir.join("hachaj-shorinryu-techniques");
    if sessions.is_dir() {
        Some(dir)
    } else {
        println!("skipping: ../shared/data not found (looked in {})", dir.display());
        None
    }
}

#[test]
fn synthetic_truth_is_found() {
    // Measured with the defaults: 0.972 overall (head 0.95, trunk 0.95, legs 0.94, arms
    // 1.0), the cuts at the ends of holds left out where the part holds (`ignored`).
    let r = eval::synthetic(&DetectorConfig::default(), 5, &[0], &[1], 0.0, "test");
    assert!(r.overall.f1 >= 0.93, "{:#?}", r.overall);
    for p in &r.parts {
        assert!(p.score.f1 >= 0.8, "{}: {:#?}", p.part, p.score);
        assert!(p.mean_offset.abs() <= 2.0, "{}: offset {}", p.part, p.mean_offset);
    }
    // The simulator's default sensor noise (1 mm, 0.1°): measured 0.974.
    let noisy = eval::synthetic(&DetectorConfig::default(), 5, &[1], &[2], 1.0, "test");
    assert!(noisy.overall.f1 >= 0.9, "{:#?}", noisy.overall);
    // Scoring one tolerance tighter cannot score better.
    let tight = eval::synthetic(&DetectorConfig::default(), 1, &[0], &[1], 0.0, "test");
    assert!(tight.overall.tp <= r.overall.tp);
}

#[test]
fn the_joins_of_the_shorinryu_sessions_are_found() {
    let Some(data) = data_dir() else { return };
    // Recall of the joins, all parts pooled, measured with the defaults: 0.950 (session 1,
    // tuned on), 0.975 and 0.975 (sessions 2 and 3, held out; issue 12 asks 0.95).
    for (k, floor) in [(1, 0.94), (2, 0.95), (3, 0.95)] {
        let dir = data.join(format!("hachaj-shorinryu-techniques/ShoriunRiu_{k}"));
        let clips = eval::session_clips(&dir).unwrap();
        assert_eq!(clips.len(), 120);
        let s = eval::join_session(&clips).unwrap();
        assert_eq!(s.starts.len(), 120);
        let r = eval::score_session(&DetectorConfig::default(), 5, &s, format!("ShoriunRiu_{k}"), "test");
        // Per part (session 1: 0.80), where a join a part is still across is no boundary.
        assert!(r.overall.f1 >= 0.55, "session {k}: {:#?}", r.overall);
        let pooled = r.pooled.unwrap();
        assert!(pooled.recall >= floor, "session {k}: {pooled:#?}");
    }
}

#[test]
fn detecting_does_not_allocate_per_frame() {
    let frames = eval::synthetic_take(2, 3, 1.0).frames;
    let cfg = DetectorConfig::default();
    let mut dets: Vec<PartDetector> =
        Part::ALL.iter().map(|p| PartDetector::new(&cfg, 30.0, p.default_sites())).collect();
    let mut mergers: Vec<BothMerger> = dets.iter().map(|d| BothMerger::new(30.0, d.lookahead())).collect();
    let mut found = 0;
    let before = allocs();
    for (i, f) in frames.iter().enumerate() {
        let seq = i as u64;
        for (d, m) in dets.iter_mut().zip(&mut mergers) {
            if let Some(b) = d.push(seq, f) {
                found += 1;
                let _ = m.detected(b);
            }
            if seq % 97 == 0 {
                let _ = m.supplied(seq);
            }
            while m.poll(seq).is_some() {}
        }
    }
    for (d, m) in dets.iter_mut().zip(&mut mergers) {
        while d.finish().is_some() {}
        while m.finish().is_some() {}
    }
    assert_eq!(allocs() - before, 0, "allocations over {} frames", frames.len());
    assert!(found > 50, "{found} boundaries");
}

#[test]
fn eval_boundaries_prints_json() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval-boundaries", "--data", "/nonexistent", "--seeds", "1,5", "--actors", "0", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stderr).contains("skipping:"));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["class"], "eval-boundaries");
    assert_eq!(v["tol"], 5);
    let sets = v["sets"].as_array().unwrap();
    assert_eq!(sets.len(), 2, "{v}");
    assert_eq!(sets[0]["role"], "tuning");
    assert_eq!(sets[1]["role"], "held-out");
    for s in sets {
        assert_eq!(s["parts"].as_array().unwrap().len(), 5);
        assert!(s["overall"]["f1"].as_f64().unwrap() > 0.9, "{s}");
        assert!(s["overall"]["fn"].is_u64());
    }
}
