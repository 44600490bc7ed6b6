//! `buyofu export --db` and `buyofu search --db … --export DIR`: a take, a range, a basic
//! motion and the hits of a search, as BVH and CSV, frame-exact; bad requests refused.

use buyofu::mocap::bvh;
use buyofu::synthetic::{Actor, Performance};
use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn buyofu(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_buyofu")).args(args).output().expect("buyofu runs")
}

fn ok(out: Output) -> Output {
    assert!(
        out.status.success(),
        "stdout: {}\nstderr: {}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn csv_seqs(path: &Path) -> Vec<u64> {
    let text = std::fs::read_to_string(path).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect()
}

fn bvh_frames(path: &Path) -> usize {
    bvh::read(path).unwrap().frames()
}

#[test]
fn takes_ranges_motions_and_search_hits_export_frame_exact() {
    let dir = tempfile::tempdir().unwrap();
    let clip = Performance::kata(&Actor::preset(1), 2, 1.0).clip(30.0);
    let kata = dir.path().join("kata.bvh");
    bvh::write_file(&clip, &kata).unwrap();
    let db = dir.path().join("db");
    let d = db.to_str().unwrap();
    // Named motions to search for: the kata's own truth is not needed, a label row will do.
    let labels = dir.path().join("l.tsv");
    std::fs::write(
        &labels,
        "kata.bvh\tAge Uke > Gedan Barai\tstart=30\tend=75\nkata.bvh\tMae Geri > Gedan Barai\tstart=100\tend=160\n",
    )
    .unwrap();
    ok(buyofu(&["import", "--db", d, "--labels", labels.to_str().unwrap()]));
    let motions: Vec<Value> = serde_json::from_slice(&ok(buyofu(&["motions", "--db", d, "--json"])).stdout).unwrap();
    let m = motions.iter().find(|m| m["frames"][0] == 100).expect("the labelled motion");
    let (id, start, end) =
        (m["id"].as_u64().unwrap(), m["frames"][0].as_u64().unwrap(), m["frames"][1].as_u64().unwrap());
    assert_eq!((start, end), (100, 160));

    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let o = out.to_str().unwrap();
    let take = dir.path().join("take.bvh");
    ok(buyofu(&["export", "--db", d, "--take", "1", "--out", take.to_str().unwrap()]));
    let frames = clip.frames();
    assert!(bvh_frames(&take).abs_diff(frames) <= 1, "{} vs {frames}", bvh_frames(&take));
    let range = dir.path().join("range.csv");
    ok(buyofu(&[
        "export",
        "--db",
        d,
        "--take",
        "1",
        "--from",
        "7",
        "--to",
        "19",
        "--format",
        "csv",
        "--out",
        range.to_str().unwrap(),
    ]));
    assert_eq!(csv_seqs(&range), (7..19).collect::<Vec<u64>>());
    ok(buyofu(&["export", "--db", d, "--motion", &id.to_string(), "--format", "csv", "--out", o]));
    ok(buyofu(&["export", "--db", d, "--motion", &id.to_string(), "--frame", "standardized", "--out", o]));
    let part = m["part"].as_str().unwrap();
    let named = |ext: &str| out.join(format!("motion-{id}-{part}-take-1-frames-{start}-{end}.{ext}"));
    assert_eq!(csv_seqs(&named("csv")), (start..end).collect::<Vec<u64>>());
    assert_eq!(bvh_frames(&named("bvh")), (end - start) as usize);

    // Search hits: one file per hit, each exactly its motion's frames.
    let hits = dir.path().join("hits");
    let s = ok(buyofu(&[
        "search",
        "--db",
        d,
        "Mae Geri > Gedan Barai",
        "--part",
        "legs",
        "--mode",
        "ranked:3",
        "--json",
        "--export",
        hits.to_str().unwrap(),
        "--export-format",
        "csv",
    ]));
    let reply: Value = serde_json::from_slice(&s.stdout).unwrap();
    let n = reply["hits"].as_array().unwrap().len();
    assert!(n >= 1, "{reply}");
    let files: Vec<_> = std::fs::read_dir(&hits).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(files.len(), n);
    for h in reply["hits"].as_array().unwrap() {
        let (a, b) = (h["frames"][0].as_u64().unwrap(), h["frames"][1].as_u64().unwrap());
        let f = hits.join(format!("motion-{}-legs-take-1-frames-{a}-{b}.csv", h["motion"]));
        assert_eq!(csv_seqs(&f), (a..b).collect::<Vec<u64>>());
    }
    // A body search exports each hit's frame range.
    let body = dir.path().join("body");
    ok(buyofu(&["search", "--db", d, "Mae Geri > Gedan Barai", "--part", "body", "--export", body.to_str().unwrap()]));
    assert!(std::fs::read_dir(&body).unwrap().count() >= 1);

    // Refusals.
    for (args, needle) in [
        (vec!["--take", "1", "--from", "10", "--to", "999999"], "lie beyond"),
        (vec!["--take", "9"], "no take 9"),
        (vec!["--motion", "4242"], "no basic motion 4242"),
        (vec!["--take", "1", "--format", "fbx"], "unknown export format 'fbx'"),
    ] {
        let mut all = vec!["export", "--db", d, "--out", o];
        all.extend(args);
        let r = buyofu(&all);
        assert!(!r.status.success());
        assert!(String::from_utf8_lossy(&r.stderr).contains(needle), "{}", String::from_utf8_lossy(&r.stderr));
    }
}
