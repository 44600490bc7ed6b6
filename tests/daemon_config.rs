//! `buyofud --check-config`: the shipped file validates; the command-line overrides are
//! enough without a file; a bad file is refused with its place and the setting named.

mod daemon_util;

use daemon_util::daemon_bin;
use std::process::Command;

fn check(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(daemon_bin()).arg("--check-config").args(args).output().expect("buyofud runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn check_config_validates_and_names_what_is_wrong() {
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/config/buyofu.toml");
    let (code, out, err) = check(&["--config", shipped]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("valid") && out.contains("run_dir = \"/run/buyofu\""), "{out}");

    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().display().to_string();
    let (code, out, err) = check(&[
        "--config",
        shipped,
        "--port",
        "/tmp/tty-x",
        "--protocol",
        "flock",
        "--db",
        &format!("{d}/db"),
        "--run-dir",
        &format!("{d}/run"),
    ]);
    assert_eq!(code, 0, "{err}");
    for want in [
        "port = \"/tmp/tty-x\"",
        "protocol = \"flock\"",
        &format!("db = \"{d}/db\""),
        &format!("run_dir = \"{d}/run\""),
    ] {
        assert!(out.contains(want), "{want} not in {out}");
    }

    // 15 Liberty stations at 30 fps do not fit 115200 baud: refused, saying so.
    let (code, _, err) = check(&["--config", shipped, "--protocol", "liberty"]);
    assert_eq!(code, 2);
    assert!(err.contains("link budget"), "{err}");

    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[tracker]\nsensors = 15\nbaud = \"fast\"\n").unwrap();
    let (code, _, err) = check(&["--config", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("bad.toml") && err.contains("baud"), "{err}");
    std::fs::write(&bad, "[capture]\nflush_ms = 1000\n").unwrap();
    let (code, _, err) = check(&["--config", bad.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("flush_ms"), "{err}");
    let (code, _, err) = check(&["--config", "/nonexistent/buyofu.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent/buyofu.toml"), "{err}");
    // A budget the link cannot carry is refused before anything is opened.
    std::fs::write(&bad, "[tracker]\nbaud = 9600\nfps = 100.0\n").unwrap();
    let (code, _, err) = check(&["--config", bad.to_str().unwrap()]);
    assert_eq!(code, 2, "{err}");
}
