//! `buyofu eval` on a few Shorin-ryu clips: it runs, prints Table 1's shape for the paper's mode
//! and for `knn`, and its confusion matrix adds up. Skipped when `../shared/data` is absent.

use std::path::{Path, PathBuf};
use std::process::Command;

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("BUYOFU_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")));
    if dir.is_dir() {
        Some(dir)
    } else {
        println!("skipping: ../shared/data not found (looked in {})", dir.display());
        None
    }
}

/// The first `per_name` clips of two names of a session, pointed at `data`.
fn subset(session: u32, data: &Path, per_name: usize, out: &Path) -> PathBuf {
    let src = format!("{}/eval/shorinryu-session{session}.tsv", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(src).unwrap();
    let mut rows = Vec::new();
    for name in ["Mae Geri Left", "Mae Geri Right"] {
        let of: Vec<&str> = text.lines().filter(|l| l.split('\t').nth(1) == Some(name)).take(per_name).collect();
        assert_eq!(of.len(), per_name, "session {session} has {per_name} clips of {name}");
        rows.extend(of.into_iter().map(|l| l.replacen("../../shared/data", &data.display().to_string(), 1)));
    }
    let path = out.join(format!("s{session}.tsv"));
    std::fs::write(&path, rows.join("\n") + "\n").unwrap();
    path
}

#[test]
fn eval_prints_table_one_and_the_confusion_matrix() {
    let Some(data) = data_dir() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (t1, t2, db) =
        (subset(1, &data, 2, dir.path()), subset(2, &data, 2, dir.path()), subset(3, &data, 2, dir.path()));
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval", "--teacher"])
        .arg(&t1)
        .arg("--teacher")
        .arg(&t2)
        .arg("--database")
        .arg(&db)
        .args(["--mode", "exact,knn", "--part", "body,legs", "--confusion"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}{}", text, String::from_utf8_lossy(&out.stderr));
    for head in ["mode exact, part body", "mode exact, part legs", "mode knn, part body", "mode knn, part legs"] {
        assert!(text.contains(head), "{head} missing:\n{text}");
    }
    assert_eq!(text.matches("name                             appearances retrieved correct faults").count(), 4);
    assert_eq!(text.matches("\nMae Geri Left ").count(), 4, "{text}");
    assert_eq!(text.matches("recall ").count(), 4);
    // Every table: 4 clips, totals consistent (retrieved = correct + faults).
    for line in text.lines().filter(|l| l.starts_with("total")) {
        let n: Vec<usize> = line.split_whitespace().skip(1).map(|v| v.parse().unwrap()).collect();
        assert_eq!(n[0], 4, "{line}");
        assert_eq!(n[1], n[2] + n[3], "{line}");
    }
    // Confusion rows: the two names, each a row of 2 counts plus the ones none retrieved.
    let rows: Vec<&str> =
        text.lines().filter(|l| l.starts_with(" 1 mae geri left") || l.starts_with(" 2 mae geri right")).collect();
    assert_eq!(rows.len(), 8, "{text}");

    // Bad input is an error, not a panic.
    let bad = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval", "--teacher"])
        .arg(&t1)
        .arg("--database")
        .arg(&db)
        .args(["--mode", "knn:0"])
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("K ≥ 1"));
}
