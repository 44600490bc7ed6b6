//! `buyofu monitor` against a simulator started with the command line a user would type:
//! the frames it prints, the budget refusal, and a raw byte log replayed by the simulator.

mod common;

use buyofu_sim::cli::{self, Options};
use clap::Parser;
use std::process::Command;

fn sim(args: &[&str]) -> buyofu_sim::sim::SimHandle {
    let mut argv = vec!["buyofu-sim"];
    argv.extend_from_slice(args);
    cli::start(&Options::parse_from(argv)).expect("simulator starts")
}

/// The synthetic performer at its own pace: in lock step, each poll the next 1/30 s.
fn performer(protocol: &str, sensors: &str, link: &str) -> buyofu_sim::sim::SimHandle {
    sim(&[
        "--protocol",
        protocol,
        "--sensors",
        sensors,
        "--source",
        "synthetic",
        "--max",
        "--rate",
        "30",
        "--link",
        link,
    ])
}

fn monitor(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_buyofu")).arg("monitor").args(args).output().expect("buyofu runs")
}

/// The JSON lines of a monitor run: frames, then the summary.
fn frames_and_summary(out: &std::process::Output) -> (Vec<serde_json::Value>, serde_json::Value) {
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines: Vec<serde_json::Value> = text.lines().map(|l| serde_json::from_str(l).expect("JSON line")).collect();
    let summary = lines.pop().expect("a summary line");
    (lines, summary)
}

#[test]
fn flock_15_birds_150_frames_as_json() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let l = link.to_str().unwrap();
    let _s = performer("flock", "15", l);
    let out = monitor(&["--port", l, "--protocol", "flock", "--sensors", "15", "--fast", "--frames", "150", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (frames, summary) = frames_and_summary(&out);
    assert_eq!(frames.len(), 150);
    for (i, f) in frames.iter().enumerate() {
        assert_eq!(f["seq"], i as u64);
        let sensors = f["sensors"].as_array().unwrap();
        assert_eq!(sensors.len(), 15);
        assert_eq!(sensors[0]["site"], "head");
        assert!(sensors.iter().all(|s| s["valid"] == true && s["pos"].as_array().unwrap().len() == 3));
    }
    // The head is above the waist (tracker +Z is down), positions in centimetres.
    let z = |f: &serde_json::Value, i: usize| f["sensors"][i]["pos"][2].as_f64().unwrap();
    assert!(z(&frames[0], 0) < z(&frames[0], 2) - 30.0);
    assert_eq!(summary["summary"]["frames"], 150);
    assert_eq!(summary["summary"]["rejected_records"], 0);
    assert_eq!(summary["summary"]["implausible_samples"], 0, "a body's motion passes the plausibility check");
}

#[test]
fn liberty_8_stations_and_15_refused_by_the_budget() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let l = link.to_str().unwrap();
    let _s = performer("liberty", "8", l);
    let out = monitor(&["--port", l, "--protocol", "liberty", "--sensors", "8", "--fast", "--frames", "60", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (frames, _) = frames_and_summary(&out);
    assert_eq!(frames.len(), 60);
    assert!(frames.iter().all(|f| f["sensors"].as_array().unwrap().len() == 8));

    let out = monitor(&["--port", l, "--protocol", "liberty", "--sensors", "15", "--fast", "--frames", "10"]);
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("540 bytes/frame") && err.contains("16200 B/s") && err.contains("11520 B/s"), "{err}");
}

#[test]
fn a_raw_log_replays_the_same_frames() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let l = link.to_str().unwrap();
    let log = dir.path().join("take.log");
    let frames_of = |out: &std::process::Output| {
        let (frames, _) = frames_and_summary(out);
        frames.into_iter().map(|f| f["sensors"].clone()).collect::<Vec<_>>()
    };
    let recorded = {
        let _s = performer("flock", "15", l);
        let out = monitor(&[
            "--port",
            l,
            "--protocol",
            "flock",
            "--fast",
            "--frames",
            "40",
            "--json",
            "--log",
            log.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        frames_of(&out)
    };
    let replay = buyofu::rawlog::RawLog::read(&log).unwrap();
    assert_eq!(replay.header("protocol"), Some("flock"));
    assert!(replay.data_chunks().len() < replay.chunks.len(), "the log marks where start-up ended");
    // As fast as the monitor reads: at the line rate a chunk takes 17 ms to arrive, and a
    // poll tick in the middle of one would end its frame early.
    let _s = sim(&["--protocol", "flock", "--sensors", "15", "--source", log.to_str().unwrap(), "--max", "--link", l]);
    let out = monitor(&["--port", l, "--protocol", "flock", "--fast", "--frames", "30", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let replayed = frames_of(&out);
    // The replay starts at the log's first data chunk: the recorded frames, in order.
    let start = recorded.iter().position(|f| *f == replayed[0]).expect("first replayed frame was recorded");
    assert_eq!(&recorded[start..start + 30.min(recorded.len() - start)], &replayed[..30.min(recorded.len() - start)]);
}
