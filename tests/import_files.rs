//! `buyofu import` on the real recordings: labelled clips become named basic motions,
//! an unlabelled kata is cut by the detector, everything reads back unchanged in a new
//! process, a second import skips what is complete, and a malformed file leaves nothing
//! (the good files beside it import).

mod common;

use std::path::{Path, PathBuf};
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

fn motions(db: &Path) -> Vec<serde_json::Value> {
    let out = ok(buyofu(&["motions", "--db", db.to_str().unwrap(), "--json"]));
    serde_json::from_slice::<serde_json::Value>(&out.stdout).unwrap().as_array().unwrap().clone()
}

fn labels(session: u32) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("eval/shorinryu-session{session}.tsv"))
}

#[test]
fn shorinryu_clips_with_labels_give_360_times_5_named_motions() {
    if common::shared_data().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db");
    let d = db.to_str().unwrap();
    for s in 1..=3 {
        ok(buyofu(&["import", "--db", d, "--labels", labels(s).to_str().unwrap()]));
    }
    let all = motions(&db);
    assert_eq!(all.len(), 360 * 5);
    for m in &all {
        let key = m["key"].as_str().unwrap();
        assert_eq!(key.len(), 30, "{m}");
        assert!(key.bytes().all(|c| (b'A'..=b'E').contains(&c)), "{m}");
        assert_eq!(m["source"], "label");
        assert!(m["name"].as_str().unwrap().contains(' '), "{m}");
    }
    let names: std::collections::BTreeSet<_> = all.iter().map(|m| m["name"].as_str().unwrap().to_string()).collect();
    assert_eq!(names.len(), 12, "{names:?}");
    // A second import skips every file; a new process reads the same motions.
    let again = ok(buyofu(&["import", "--db", d, "--labels", labels(1).to_str().unwrap()]));
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("120 already imported"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    assert_eq!(motions(&db), all);
}

#[test]
fn an_unlabelled_kata_is_cut_by_the_detector() {
    let Some(data) = common::shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("db");
    let kata = data.join("hachaj-kata-2performers/pinian_shodan.bvh");
    ok(buyofu(&["import", "--db", db.to_str().unwrap(), kata.to_str().unwrap()]));
    let all = motions(&db);
    assert!(all.len() > 20, "{} motions", all.len());
    assert!(all.iter().all(|m| m["source"] == "detected" && m["name"].is_null()));
    for part in ["head", "right_arm", "left_arm", "trunk", "legs"] {
        assert!(all.iter().any(|m| m["part"] == part), "no {part} motion");
    }
    assert_eq!(motions(&db), all, "read back unchanged");
}

#[test]
fn a_malformed_file_is_refused_by_file_and_line_and_leaves_nothing_while_the_good_one_imports() {
    let Some(data) = common::shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let good = data.join("hachaj-shorinryu-techniques/ShoriunRiu_1/mae_geri_left/sample0.bvh");
    let text = std::fs::read_to_string(&good).unwrap();
    let bad = dir.path().join("bad.bvh");
    // Cut inside frame 83 (line 193): a short last line.
    std::fs::write(&bad, &text[..text.len() * 2 / 3]).unwrap();
    let db = dir.path().join("db");
    let both = dir.path().join("both.tsv");
    std::fs::write(&both, format!("{}\tMae Geri Left\tfps=100\nbad.bvh\tMae Geri Left\tfps=100\n", good.display()))
        .unwrap();
    let out = buyofu(&["import", "--db", db.to_str().unwrap(), "--labels", both.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.bvh:193:"), "{err}");
    // The good file imported, the bad one left nothing: one take, its five parts.
    let all = motions(&db);
    assert_eq!(all.len(), 5, "{all:?}");
    assert!(all.iter().all(|m| m["take"] == all[0]["take"]));
    // A label row naming a range beyond the file is refused with the label file's line.
    let lab = dir.path().join("l.tsv");
    std::fs::write(&lab, format!("# one row\n{}\tMae Geri Left\tfps=100\tstart=0\tend=99999\n", good.display()))
        .unwrap();
    let out = buyofu(&["import", "--db", db.to_str().unwrap(), "--labels", lab.to_str().unwrap()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("l.tsv:2:"), "{err}");
}
