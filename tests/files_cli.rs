//! Files from other tools through the `buyofu` command: `inspect` (text and JSON, a good
//! file, a non-humanoid one), `--sites` (over the matcher, in `inspect`, `import` and a
//! label row's `sites=`, bad files refused at their line), and a batch import of a folder
//! that reports each failed file and goes on.

use buyofu::mocap::bvh;
use buyofu::synthetic::{Actor, Performance};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::Path;
use std::process::{Command, Output};

fn buyofu(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_buyofu")).args(args).output().expect("buyofu runs")
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ok(out: Output) -> Output {
    assert!(out.status.success(), "stdout: {}\nstderr: {}", text(&out.stdout), text(&out.stderr));
    out
}

/// A short synthetic performance (actor `k`) as BVH.
fn write_kata(path: &Path, k: u32, seconds: f32) {
    let mut clip = Performance::kata(&Actor::preset(k), k as u64, 1.0).clip(30.0);
    let frames = ((seconds * 30.0) as usize).min(clip.frames());
    clip.root.truncate(frames);
    clip.local.truncate(frames * clip.skeleton.len());
    bvh::write_file(&clip, path).unwrap();
}

const QUADRUPED_HIERARCHY: &str = "HIERARCHY
ROOT Pelvis
{
\tOFFSET 0 60 0
\tCHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
\tJOINT Spine
\t{
\t\tOFFSET 0 10 20
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT Neck
\t\t{
\t\t\tOFFSET 0 30 5
\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\tJOINT Head
\t\t\t{
\t\t\t\tOFFSET 0 10 5
\t\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\t\tEnd Site
\t\t\t\t{
\t\t\t\t\tOFFSET 0 0 15
\t\t\t\t}
\t\t\t}
\t\t}
\t\tJOINT LeftFrontLeg
\t\t{
\t\t\tOFFSET 10 -5 0
\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\tJOINT LeftFrontPaw
\t\t\t{
\t\t\t\tOFFSET 0 -60 0
\t\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\t\tEnd Site
\t\t\t\t{
\t\t\t\t\tOFFSET 0 0 5
\t\t\t\t}
\t\t\t}
\t\t}
\t\tJOINT RightFrontLeg
\t\t{
\t\t\tOFFSET -10 -5 0
\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\tJOINT RightFrontPaw
\t\t\t{
\t\t\t\tOFFSET 0 -60 0
\t\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\t\tEnd Site
\t\t\t\t{
\t\t\t\t\tOFFSET 0 0 5
\t\t\t\t}
\t\t\t}
\t\t}
\t}
\tJOINT LeftHindLeg
\t{
\t\tOFFSET 10 -5 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT LeftHindPaw
\t\t{
\t\t\tOFFSET 0 -50 0
\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 0 5
\t\t\t}
\t\t}
\t}
\tJOINT RightHindLeg
\t{
\t\tOFFSET -10 -5 0
\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\tJOINT RightHindPaw
\t\t{
\t\t\tOFFSET 0 -50 0
\t\t\tCHANNELS 3 Zrotation Xrotation Yrotation
\t\t\tEnd Site
\t\t\t{
\t\t\t\tOFFSET 0 0 5
\t\t\t}
\t\t}
\t}
}
";

/// A four-legged skeleton (39 channels) with two frames, its root `dz` cm along z on the second.
fn quadruped(dz: f32) -> String {
    let zeros = vec!["0"; 36].join(" ");
    format!("{QUADRUPED_HIERARCHY}MOTION\nFrames: 2\nFrame Time: 0.0333333\n0 60 0 {zeros}\n0 60 {dz} {zeros}\n")
}

fn motions(db: &Path) -> Vec<Value> {
    let out = ok(buyofu(&["motions", "--db", db.to_str().unwrap(), "--json"]));
    serde_json::from_slice::<Value>(&out.stdout).unwrap().as_array().unwrap().clone()
}

fn takes_of(all: &[Value]) -> BTreeSet<u64> {
    all.iter().map(|m| m["take"].as_u64().unwrap()).collect()
}

#[test]
fn inspect_says_where_every_site_goes_and_why() {
    let dir = tempfile::tempdir().unwrap();
    let kata = dir.path().join("kata.bvh");
    write_kata(&kata, 1, 2.0);
    let out = ok(buyofu(&["inspect", kata.to_str().unwrap()]));
    let t = text(&out.stdout);
    for needle in [
        "kata.bvh: ok",
        "rate 30 fps, 60 frames, 2.000 s",
        "units: centimetre",
        "up axis: +y",
        "sites (hierarchy)",
        "where the spine and both legs branch",
        "not rebased",
    ] {
        assert!(t.contains(needle), "{needle}: {t}");
    }
    let out = ok(buyofu(&["inspect", "--json", kata.to_str().unwrap()]));
    let r: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["ok"], true);
    assert_eq!(r["frames"], 60);
    assert_eq!(r["metres_per_unit"].as_f64().unwrap(), 0.01);
    assert_eq!(r["unit"], "centimetre");
    assert_eq!(r["up"], "+y");
    let sites = r["sites"].as_array().unwrap();
    assert_eq!(sites.len(), 15);
    assert_eq!(sites[2]["site"], "waist");
    assert!(sites.iter().all(|s| !s["why"].as_str().unwrap().is_empty()), "{r}");
}

#[test]
fn inspect_of_a_non_humanoid_names_what_is_missing_and_exits_1() {
    let dir = tempfile::tempdir().unwrap();
    let dog = dir.path().join("dog.bvh");
    std::fs::write(&dog, quadruped(1.0)).unwrap();
    let kata = dir.path().join("kata.bvh");
    write_kata(&kata, 1, 1.0);
    let out = buyofu(&["inspect", "--json", kata.to_str().unwrap(), dog.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let lines: Vec<Value> = text(&out.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2, "one object per file");
    assert_eq!(lines[0]["ok"], true);
    let e = &lines[1]["error"];
    assert_eq!(lines[1]["ok"], false);
    assert!(e["reason"].as_str().unwrap().contains("no joint is named like a right hand"), "{e}");
    assert!(e["unplaced"].as_array().unwrap().iter().any(|s| s == "right_hand"), "{e}");
    assert!(e["candidates"].as_array().unwrap().iter().any(|s| s == "RightFrontPaw"), "{e}");
    assert_eq!(lines[1]["joints"].as_array().unwrap().len(), 17, "the joints seen, end sites too");
    let out = buyofu(&["inspect", dog.to_str().unwrap()]);
    let t = text(&out.stdout);
    assert!(t.contains("FAILED") && t.contains("sites not placed: ") && t.contains("closest candidates: "), "{t}");
    assert!(t.contains("joints seen: Pelvis, Spine"), "{t}");
    // A truncated file: the reason names the file and line.
    let cut = dir.path().join("cut.bvh");
    let full = std::fs::read_to_string(&kata).unwrap();
    std::fs::write(&cut, &full[..full.len() - 200]).unwrap();
    let out = buyofu(&["inspect", cut.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stdout).contains("cut.bvh:"), "{}", text(&out.stdout));
}

/// Sites for the quadruped: its front legs as arms, its hind legs as legs.
const DOG_SITES: &str = r#"# a dog, as well as it goes
head = { joint = "Head", to = "Head_end" }
chest = { joint = "Spine", to = "Neck", t = 0.5 }
waist = "Pelvis"
right_upper_arm = { joint = "RightFrontLeg", to = "RightFrontPaw", t = 0.25 }
right_forearm = { joint = "RightFrontLeg", to = "RightFrontPaw", t = 0.75 }
right_hand = "RightFrontPaw"
left_upper_arm = { joint = "LeftFrontLeg", to = "LeftFrontPaw", t = 0.25 }
left_forearm = { joint = "LeftFrontLeg", to = "LeftFrontPaw", t = 0.75 }
left_hand = "LeftFrontPaw"
right_thigh = { joint = "RightHindLeg", to = "RightHindPaw", t = 0.25 }
right_shin = { joint = "RightHindLeg", to = "RightHindPaw", t = 0.75 }
right_foot = "RightHindPaw"
left_thigh = { joint = "LeftHindLeg", to = "LeftHindPaw", t = 0.25 }
left_shin = { joint = "LeftHindLeg", to = "LeftHindPaw", t = 0.75 }
left_foot = "LeftHindPaw"
"#;

#[test]
fn sites_files_override_the_matcher_and_reach_every_reader() {
    let dir = tempfile::tempdir().unwrap();
    let kata = dir.path().join("kata.bvh");
    write_kata(&kata, 2, 2.0);
    let k = kata.to_str().unwrap();
    // One site moved: the rest stay the matcher's.
    let hand = dir.path().join("hand.toml");
    std::fs::write(&hand, "# mine\nright_hand = { joint = \"RightForeArm\", to = \"RightHand\", t = 0.9 }\n").unwrap();
    let inspected = |extra: &[&str]| -> Value {
        let mut args = vec!["inspect", "--json", k];
        args.extend_from_slice(extra);
        serde_json::from_slice(&ok(buyofu(&args)).stdout).unwrap()
    };
    let base = inspected(&[]);
    let r = inspected(&["--sites", hand.to_str().unwrap()]);
    let rh = &r["sites"][5];
    assert_eq!(rh["site"], "right_hand");
    assert!(rh["why"].as_str().unwrap().contains("hand.toml:2"), "{rh}");
    assert_eq!(rh["t"].as_f64().unwrap(), 0.9);
    for i in (0..15).filter(|&i| i != 5) {
        assert_eq!(r["sites"][i], base["sites"][i], "site {i} stays the matcher's");
    }
    // A bad sites file: refused with its file and line.
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "head = \"Head\"\nright_hnd = \"RightHand\"\n").unwrap();
    let out = buyofu(&["inspect", k, "--sites", bad.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stdout).contains("bad.toml:2: unknown site 'right_hnd'"), "{}", text(&out.stdout));
    let ghost = dir.path().join("ghost.toml");
    std::fs::write(&ghost, "\nhead = \"Skull\"\n").unwrap();
    let out = buyofu(&["inspect", k, "--sites", ghost.to_str().unwrap()]);
    assert!(text(&out.stdout).contains("ghost.toml:2: head: no joint 'Skull'"), "{}", text(&out.stdout));

    // The quadruped imports only with all 15 sites given.
    let dog = dir.path().join("dog.bvh");
    std::fs::write(&dog, quadruped(1.0)).unwrap();
    let dog_sites = dir.path().join("dog.toml");
    std::fs::write(&dog_sites, DOG_SITES).unwrap();
    let r: Value = serde_json::from_slice(
        &ok(buyofu(&["inspect", "--json", dog.to_str().unwrap(), "--sites", dog_sites.to_str().unwrap()])).stdout,
    )
    .unwrap();
    assert_eq!(r["profile"], "--sites");
    let partial = dir.path().join("partial.toml");
    std::fs::write(&partial, "right_hand = \"RightFrontPaw\"\n").unwrap();
    let out = buyofu(&["inspect", dog.to_str().unwrap(), "--sites", partial.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stdout).contains("places only 1 of the 15 sites"), "{}", text(&out.stdout));

    // import --sites, and a label row's sites= (relative to the label file's folder).
    let db = dir.path().join("db");
    let d = db.to_str().unwrap();
    let out = buyofu(&["import", "--db", d, dog.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1), "no sites: the dog fails");
    ok(buyofu(&["import", "--db", d, "--sites", dog_sites.to_str().unwrap(), dog.to_str().unwrap()]));
    assert_eq!(takes_of(&motions(&db)).len(), 1);
    let sub = dir.path().join("labels");
    std::fs::create_dir(&sub).unwrap();
    std::fs::copy(&dog_sites, sub.join("dog.toml")).unwrap();
    let dog2 = dir.path().join("dog2.bvh");
    std::fs::write(&dog2, quadruped(2.0)).unwrap();
    let labels = sub.join("l.tsv");
    std::fs::write(&labels, "../dog2.bvh\tSniff > Sit\tsites=dog.toml\n").unwrap();
    ok(buyofu(&["import", "--db", d, "--labels", labels.to_str().unwrap()]));
    let all = motions(&db);
    assert_eq!(takes_of(&all).len(), 2);
    assert!(all.iter().any(|m| m["name"] == "Sniff > Sit"));
}

#[test]
fn a_folder_imports_file_by_file_reporting_failures_and_going_on() {
    let dir = tempfile::tempdir().unwrap();
    let clips = dir.path().join("clips");
    std::fs::create_dir_all(clips.join("more")).unwrap();
    write_kata(&clips.join("a.bvh"), 1, 6.0);
    write_kata(&clips.join("more/b.bvh"), 2, 6.0);
    let full = std::fs::read_to_string(clips.join("a.bvh")).unwrap();
    std::fs::write(clips.join("more/cut.bvh"), &full[..full.len() * 2 / 3]).unwrap();
    std::fs::write(clips.join("dog.bvh"), quadruped(1.0)).unwrap();
    std::fs::write(clips.join("notes.txt"), "not a recording").unwrap();
    let db = dir.path().join("db");
    let d = db.to_str().unwrap();
    let out = buyofu(&["import", "--db", d, clips.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    let failed: Vec<&str> = err.lines().filter(|l| l.starts_with("failed: ")).collect();
    assert_eq!(failed.len(), 2, "{err}");
    assert!(failed.iter().any(|l| l.contains("cut.bvh:")), "{err}");
    assert!(failed.iter().any(|l| l.contains("dog.bvh: ") && l.contains("right hand")), "{err}");
    assert!(err.contains("imported 2 files") && err.contains("0 already imported, skipped; 2 failed"), "{err}");
    let all = motions(&db);
    assert_eq!(takes_of(&all).len(), 2, "the failed files left nothing");
    // Again: the good files are skipped, the bad ones fail again.
    let out = buyofu(&["import", "--db", d, clips.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        text(&out.stderr)
            .contains("imported 0 files (0 frames, 0 basic motions); 2 already imported, skipped; 2 failed"),
        "{}",
        text(&out.stderr)
    );
    assert_eq!(motions(&db), all);
    // Only good files: success.
    ok(buyofu(&["import", "--db", d, clips.join("a.bvh").to_str().unwrap()]));
}
