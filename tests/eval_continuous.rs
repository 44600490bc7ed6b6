//! `buyofu eval --continuous` on a few Shorin-ryu clips per name, joined into one take: the
//! range search finds most of them where they are, the JSON adds up, and the reject distance
//! is chosen on the teacher files. Skipped when `../shared/data` is absent.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The first `per_name` clips of every name of a session, pointed at `data`.
fn subset(session: u32, data: &Path, per_name: usize, out: &Path) -> PathBuf {
    common::shorinryu_subset(session, data, out, |_, before| before < per_name)
}

/// `buyofu eval MODE --json ARGS…` with sessions 1 and 2 (`per_name` clips a name) the
/// teachers and session 3 the database: the JSON and the standard error.
fn eval_as(mode: &str, data: &Path, per_name: usize, args: &[&str]) -> (serde_json::Value, String) {
    let dir = tempfile::tempdir().unwrap();
    let [t1, t2, db] = [1, 2, 3].map(|s| subset(s, data, per_name, dir.path()));
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval", mode, "--json"])
        .args(args)
        .arg("--teacher")
        .arg(&t1)
        .arg("--teacher")
        .arg(&t2)
        .arg("--database")
        .arg(&db)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "{stderr}");
    (serde_json::from_slice(&out.stdout).unwrap(), stderr)
}

fn eval(data: &Path, per_name: usize, args: &[&str]) -> (serde_json::Value, String) {
    eval_as("--continuous", data, per_name, args)
}

#[test]
fn continuous_takes_are_searched_by_name_and_scored_by_iou() {
    let Some(data) = common::shared_data() else { return };
    let (r, _) = eval(&data, 3, &[]);
    let rows = r["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 12, "{r}");
    let total = |k: &str| rows.iter().map(|x| x[k].as_u64().unwrap()).sum::<u64>();
    assert_eq!(total("appearances"), 36);
    assert_eq!(total("retrieved"), total("correct") + total("faults"));
    let (recall, precision) = (r["recall"].as_f64().unwrap(), r["precision"].as_f64().unwrap());
    assert_eq!(recall, total("correct") as f64 / 36.0);
    println!("continuous, 3 clips per name: recall {recall:.3} precision {precision:.3} mAP {}", r["map"]);
    // Far above what stored basic motions gave (recall 0.23 at best per part, ~0 for body).
    assert!(recall > 0.6 && precision > 0.6, "{r}");
    assert!(r["reject"].as_f64().is_some(), "the reject distance is chosen on the teachers: {r}");
}

/// `--compare poses`: windows and teachers compared by their key sites' poses (reject
/// distance chosen on the teachers in the poses' own units).
#[test]
fn continuous_takes_are_searched_by_poses_too() {
    let Some(data) = common::shared_data() else { return };
    let (r, _) = eval(&data, 2, &["--compare", "poses", "--travel", "0.25"]);
    assert!(r["key"].as_str().unwrap().contains("poses rotation=0.2 warp=1"), "{r}");
    assert!(r["key"].as_str().unwrap().ends_with("travel=0.25"), "{r}");
    assert_eq!(r["rows"].as_array().unwrap().len(), 12, "{r}");
    let (recall, precision) = (r["recall"].as_f64().unwrap(), r["precision"].as_f64().unwrap());
    println!("continuous by poses, 2 clips per name: recall {recall:.3} precision {precision:.3}");
    assert!(recall > 0.6 && precision > 0.6, "{r}");
}

/// `--choose`: the key setting is picked on the teacher files (every candidate scored, the
/// winner the best of them), then the database is evaluated with it.
#[test]
fn continuous_choose_picks_the_key_on_the_teachers() {
    let Some(data) = common::shared_data() else { return };
    let grid = ["--choose", "--grid-n", "5,8", "--grid-m", "9,12", "--grid-legs", "right_foot,left_foot"];
    let (r, stderr) = eval(&data, 2, &[&grid[..], &["--grid-arms", "hand,forearm"]].concat());
    assert!(stderr.contains("setting 4 of 4"), "progress per setting: {stderr}");
    let sweep = r["sweep"].as_array().unwrap();
    assert_eq!(sweep.len(), 4, "{r}");
    let best = sweep.iter().map(|c| c["score"].as_f64().unwrap()).fold(f64::MIN, f64::max);
    assert_eq!(r["chosen"]["score"].as_f64().unwrap(), best, "{r}");
    assert_eq!(r["report"]["key"], r["chosen"]["key"], "the database is searched with the winner: {r}");
    assert_eq!(r["report"]["reject"], r["chosen"]["reject"], "{r}");
    assert_eq!(r["report"]["rows"].as_array().unwrap().len(), 12);
}

/// `--clips`: every database clip is retrieved once, for its nearest teacher clip's name;
/// with `--travel teachers` the weight is chosen on the teacher files (each searched with
/// the other), the keys alone (0) first, and the database searched with the winner.
#[test]
fn clips_are_named_by_their_nearest_teacher_and_travel_is_chosen_on_the_teachers() {
    let Some(data) = common::shared_data() else { return };
    let (r, _) = eval_as("--clips", &data, 2, &[]);
    let rows = r["rows"].as_array().unwrap();
    let total = |k: &str| rows.iter().map(|x| x[k].as_u64().unwrap()).sum::<u64>();
    assert_eq!((total("appearances"), total("retrieved")), (24, 24), "one name per clip: {r}");
    assert_eq!(r["recall"], r["precision"]);
    assert!(r["recall"].as_f64().unwrap() > 0.75, "{r}");
    let (c, stderr) = eval_as("--clips", &data, 2, &["--travel", "teachers", "--grid-travel", "0,1"]);
    assert!(stderr.contains("setting 2 of 2"), "{stderr}");
    let sweep = c["sweep"].as_array().unwrap();
    assert!(
        !sweep[0]["key"].as_str().unwrap().contains("travel")
            && sweep[1]["key"].as_str().unwrap().ends_with("travel=1")
    );
    let best = sweep.iter().map(|x| x["score"].as_f64().unwrap()).fold(f64::MIN, f64::max);
    assert_eq!(c["chosen"]["score"].as_f64().unwrap(), best, "{c}");
    assert_eq!(c["report"]["key"], c["chosen"]["key"], "{c}");
    if c["chosen"]["key"] == sweep[0]["key"] {
        assert_eq!(c["report"]["recall"], r["recall"], "the keys alone are the first run's");
    }
}

/// `--compare`: poses (the key sites' samples unquantized) name the clips too, and with
/// `teachers` the comparison is one more choice made on the teacher files, keys first.
#[test]
fn clips_compare_by_poses_and_the_teachers_choose_between_keys_and_poses() {
    let Some(data) = common::shared_data() else { return };
    let (p, _) = eval_as("--clips", &data, 2, &["--compare", "poses"]);
    assert!(p["key"].as_str().unwrap().contains("poses rotation=0.2 warp=1"), "{p}");
    assert!(p["recall"].as_f64().unwrap() > 0.75, "{p}");
    let (c, stderr) = eval_as("--clips", &data, 2, &["--compare", "teachers", "--warp", "2", "--confusion"]);
    assert!(stderr.contains("setting 2 of 2"), "{stderr}");
    let sweep = c["sweep"].as_array().unwrap();
    assert!(sweep[0]["key"].as_str().unwrap().contains(" m=9 "), "{c}");
    assert!(sweep[1]["key"].as_str().unwrap().contains("poses rotation=0.2 warp=2"), "{c}");
    let best = sweep.iter().map(|x| x["score"].as_f64().unwrap()).fold(f64::MIN, f64::max);
    assert_eq!(c["chosen"]["score"].as_f64().unwrap(), best, "{c}");
    assert_eq!(c["report"]["key"], c["chosen"]["key"], "{c}");
    // The confusion matrix: every clip once, on the diagonal when named right.
    let m = &c["confusion"];
    let counts: Vec<Vec<u64>> = serde_json::from_value(m["counts"].clone()).unwrap();
    let total: u64 = counts.iter().flatten().sum::<u64>()
        + m["missed"].as_array().unwrap().iter().map(|x| x.as_u64().unwrap()).sum::<u64>();
    assert_eq!(total, 24, "{m}");
    let diagonal: u64 = (0..counts.len()).map(|i| counts[i][i]).sum();
    assert_eq!(diagonal as f64 / 24.0, c["report"]["recall"].as_f64().unwrap(), "{c}");
    let out = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval", "--compare", "poses", "--teacher", "a.tsv", "--database", "b.tsv"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--compare"), "says which flag");
}

/// `buyofu eval-folds` cuts a styled dataset by its file names: every style searched once,
/// the others the teachers in groups, only taught contents searched.
#[test]
fn eval_folds_writes_leave_styles_out_label_files() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    std::fs::create_dir(&data).unwrap();
    let styles = ["a", "b", "c", "d"];
    for s in styles {
        for c in ["walk", "bow"] {
            std::fs::write(data.join(format!("dataset-1_{c}_{s}_001.bvh")), "").unwrap();
        }
    }
    std::fs::write(data.join("dataset-1_kick_a_001.bvh"), "").unwrap();
    std::fs::write(data.join("dataset-1_walk_a_001.json"), "{}").unwrap();
    let list = dir.path().join("styles.txt");
    std::fs::write(&list, styles.map(|s| format!("dataset-1_{s}\n")).concat()).unwrap();
    let out = dir.path().join("out");
    let run = Command::new(env!("CARGO_BIN_EXE_buyofu"))
        .args(["eval-folds", "--per-fold", "1", "--data"])
        .arg(&data)
        .arg("--styles")
        .arg(&list)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(stdout.lines().count(), 4, "{stdout}");
    let read = |f: &str| std::fs::read_to_string(out.join(f)).unwrap();
    // Fold 0 searches style a: its kick is taught by nobody else.
    assert_eq!(read("fold0-database.tsv").lines().count(), 2, "{}", read("fold0-database.tsv"));
    assert!(read("fold1-teacher.tsv").contains("kick_a"));
    assert_eq!(read("fold1-teacher.tsv").lines().count(), 7);
    assert_eq!(read("fold1-teacher-g0.tsv").lines().count(), 3, "style a: walk, bow, kick");
    assert!(read("fold0-teacher-g2.tsv").lines().all(|l| l.contains("_d_001.bvh\t")), "group 2 of fold 0 is style d");
}
