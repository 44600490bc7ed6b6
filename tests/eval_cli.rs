//! `buyofu eval` on a few Shorin-ryu clips: it runs, prints Table 1's shape for the paper's mode
//! and for `knn`, and its confusion matrix adds up; `--choose` sweeps a small grid on the teacher
//! files before it reads the database. Skipped when `../shared/data` is absent.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The first `per_name` clips of two names of a session, pointed at `data`.
fn subset(session: u32, data: &Path, per_name: usize, out: &Path) -> PathBuf {
    let path = common::shorinryu_subset(session, data, out, |name, before| {
        ["Mae Geri Left", "Mae Geri Right"].contains(&name) && before < per_name
    });
    let rows = std::fs::read_to_string(&path).unwrap().lines().count();
    assert_eq!(rows, 2 * per_name, "session {session} has {per_name} clips of each name");
    path
}

#[test]
fn eval_prints_table_one_and_the_confusion_matrix() {
    let Some(data) = common::shared_data() else { return };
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

/// `buyofu eval --choose` with a small grid: the sweep on the teacher files picks a setting, the
/// same one on every run, and the database is evaluated with it; a database that does not exist
/// fails only after the whole sweep (the choice never reads it).
#[test]
fn eval_choose_picks_on_the_teachers_then_evaluates_the_database() {
    let Some(data) = common::shared_data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (t1, t2, db) =
        (subset(1, &data, 2, dir.path()), subset(2, &data, 2, dir.path()), subset(3, &data, 2, dir.path()));
    let grid = ["--grid-n", "5,8", "--grid-m", "5", "--grid-legs", "right_foot,left_foot", "--grid-arms", "hand"];
    let run = |db: &Path, json: bool| {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_buyofu"));
        cmd.args(["eval", "--choose", "--teacher"]).arg(&t1).arg("--teacher").arg(&t2).arg("--database").arg(db);
        cmd.args(grid).args(["--grid-mode", "knn,knn:3"]);
        if json {
            cmd.arg("--json");
        }
        cmd.output().unwrap()
    };
    let out = run(&db, true);
    let (text, err) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{text}{err}");
    assert!(err.contains("setting 1 of 2") && err.contains("setting 2 of 2"), "{err}");
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 1, "one object for the one --part (body): {text}");
    let v: serde_json::Value = serde_json::from_str(lines[0]).unwrap();
    let sweep = v["sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), 4, "2 key settings × 2 modes");
    assert_eq!(v["chosen"], sweep[0]);
    let scores: Vec<f64> = sweep.iter().map(|s| s["score"].as_f64().unwrap()).collect();
    assert!(scores.windows(2).all(|w| w[0] >= w[1] - 1e-9), "{scores:?}");
    assert!(scores.iter().all(|s| (0.0..=1.0).contains(s)), "{scores:?}");
    let chosen = &v["chosen"];
    for key in ["n", "m", "legs", "right_arm", "left_arm", "mode", "score"] {
        assert!(!chosen[key].is_null(), "chosen.{key} missing: {chosen}");
    }
    assert_eq!(chosen["m"], 5);
    assert_eq!(chosen["legs"], serde_json::json!(["right_foot", "left_foot"]));
    assert_eq!(chosen["right_arm"], serde_json::json!(["right_hand"]));
    let report = &v["report"];
    assert_eq!(report["part"], "body");
    assert_eq!(report["mode"], chosen["mode"]);
    let appearances: u64 = report["rows"].as_array().unwrap().iter().map(|r| r["appearances"].as_u64().unwrap()).sum();
    assert_eq!(appearances, 4);
    // Reproducible: the same choice again.
    let again = run(&db, true);
    assert_eq!(String::from_utf8_lossy(&again.stdout), text);

    // The text output: the choice, the sweep, Table 1.
    let out = run(&db, false);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.starts_with("chosen on the teacher files only (2 ordered pairs, part body): n="), "{text}");
    assert!(text.contains("sweep, top 4 of 4"), "{text}");
    assert!(text.contains(&format!("mode {}, part body", chosen["mode"].as_str().unwrap())), "{text}");

    // The database is read only after the sweep.
    let missing = dir.path().join("no-such-database.tsv");
    let out = run(&missing, true);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("setting 2 of 2"), "the sweep ran before the database was opened: {err}");
    assert!(err.contains("no-such-database.tsv"), "{err}");

    // One teacher file is not enough to choose; --choose with explicit key flags is refused.
    let one = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval", "--choose", "--teacher"])
        .arg(&t1)
        .arg("--database")
        .arg(&db)
        .output()
        .unwrap();
    assert!(!one.status.success());
    assert!(String::from_utf8_lossy(&one.stderr).contains("at least 2 distinct --teacher files"));
    let both = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval", "--choose", "--n", "5", "--teacher"])
        .arg(&t1)
        .arg("--teacher")
        .arg(&t2)
        .arg("--database")
        .arg(&db)
        .output()
        .unwrap();
    assert!(!both.status.success());
    assert!(String::from_utf8_lossy(&both.stderr).contains("cannot be used with"));
}
