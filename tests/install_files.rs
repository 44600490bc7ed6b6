//! The files an administrator installs — systemd units, the sysusers file, the udev rule —
//! checked the way the system would read them: `systemd-analyze verify` for the units (with
//! `ExecStart` pointed at the built daemon), `systemd-sysusers --dry-run` into an empty root,
//! and the udev rule's matches and assignments (udev 252 has no `udevadm verify`). A tool
//! that is not installed prints a `skipping:` line; the checks of the files' contents run
//! anyway.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(path)
}

fn read(path: &str) -> String {
    std::fs::read_to_string(repo(path)).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// `Key=value` lines of a unit file, in order.
fn unit_settings(text: &str) -> Vec<(String, String)> {
    text.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && !l.starts_with('['))
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect()
}

fn setting<'a>(settings: &'a [(String, String)], key: &str) -> Vec<&'a str> {
    settings.iter().filter(|(k, _)| k == key).map(|(_, v)| v.as_str()).collect()
}

fn tool(name: &str) -> bool {
    let found = Command::new(name).arg("--version").output().is_ok_and(|o| o.status.success());
    if !found {
        println!("skipping: {name} is not installed");
    }
    found
}

#[test]
fn the_units_verify_cleanly_and_agree_with_the_daemon() {
    let service = unit_settings(&read("config/buyofud.service"));
    assert_eq!(setting(&service, "User"), ["buyofu"]);
    assert_eq!(setting(&service, "SupplementaryGroups"), ["dialout"]);
    assert_eq!(setting(&service, "StateDirectory"), ["buyofu"]);
    // The database is not for other users; both sockets' groups pass through the run directory.
    assert_eq!(setting(&service, "StateDirectoryMode"), ["0750"]);
    assert_eq!(setting(&service, "RuntimeDirectoryMode"), [format!("{:04o}", buyofu::daemon::sockets::RUN_DIR_MODE)]);
    // The groups are the configuration's defaults: control for operators, query for readers.
    let defaults = buyofu::daemon::config::Config::default();
    assert_eq!(defaults.daemon.control_group, "buyofu-ctl");
    for (unit, name, sock, group) in [
        ("config/buyofud-control.socket", "control", "control.sock", "buyofu-ctl"),
        ("config/buyofud-query.socket", "query", "query.sock", "buyofu"),
    ] {
        let s = unit_settings(&read(unit));
        // buyofud finds its sockets by these names in LISTEN_FDNAMES.
        assert_eq!(setting(&s, "FileDescriptorName"), [name], "{unit}");
        assert_eq!(setting(&s, "ListenStream"), [format!("/run/buyofu/{sock}").as_str()], "{unit}");
        assert_eq!(setting(&s, "SocketMode"), ["0660"], "{unit}");
        assert_eq!(setting(&s, "SocketGroup"), [group], "{unit}");
        assert_eq!(setting(&s, "DirectoryMode"), [format!("{:04o}", buyofu::daemon::sockets::RUN_DIR_MODE)], "{unit}");
        assert_eq!(setting(&s, "Service"), ["buyofud.service"], "{unit}");
    }
    if !tool("systemd-analyze") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let daemon = env!("CARGO_BIN_EXE_buyofud");
    for f in ["buyofud.service", "buyofud-control.socket", "buyofud-query.socket"] {
        let text = read(&format!("config/{f}")).replace("/usr/bin/buyofud", daemon);
        std::fs::write(dir.path().join(f), text).unwrap();
    }
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .args(["buyofud.service", "buyofud-control.socket", "buyofud-query.socket"].map(|f| dir.path().join(f)))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    // Unknown keys are only warnings (exit 0): any output at all is a fault of the units.
    assert!(out.status.success() && stderr.trim().is_empty(), "systemd-analyze verify: {stderr}");
}

#[test]
fn sysusers_creates_the_daemon_user_in_its_groups() {
    if !tool("systemd-sysusers") {
        return;
    }
    let root = tempfile::tempdir().unwrap();
    std::fs::create_dir(root.path().join("etc")).unwrap();
    let out = Command::new("systemd-sysusers")
        .arg("--dry-run")
        .arg(format!("--root={}", root.path().display()))
        .arg(repo("config/buyofu.sysusers"))
        .output()
        .unwrap();
    let text = format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(out.status.success(), "{text}");
    for want in
        ["Creating group 'buyofu'", "Creating group 'buyofu-ctl'", "Creating group 'dialout'", "Creating user 'buyofu'"]
    {
        assert!(text.contains(want), "{want:?} not in: {text}");
    }
}

/// The rules of a udev file, continuation lines joined; `#` rules that are examples (a
/// commented rule) are returned too, flagged, so the alternative stays correct.
fn udev_rules(text: &str) -> Vec<(bool, String)> {
    let mut rules = Vec::new();
    let mut cur: Option<(bool, String)> = None;
    for line in text.lines() {
        let commented = line.starts_with('#');
        let body = line.trim_start_matches('#').trim();
        match cur.as_mut() {
            Some((_, r)) => r.push_str(body.trim_end_matches('\\')),
            None if body.starts_with("SUBSYSTEM") => cur = Some((commented, body.trim_end_matches('\\').to_string())),
            None => continue,
        }
        if !body.ends_with('\\') {
            rules.extend(cur.take());
        }
    }
    rules
}

#[test]
fn the_udev_rule_names_one_adapter_and_hands_it_to_the_daemon() {
    let rules = udev_rules(&read("udev/60-buyofu-tracker.rules"));
    assert!(rules.iter().any(|(commented, _)| !commented), "no active rule: {rules:?}");
    assert!(rules.iter().any(|(_, r)| r.contains("ENV{ID_PATH}==")), "no rule for adapters without a serial");
    for (_, r) in &rules {
        let has = |s: &str| r.contains(s);
        assert!(has("SUBSYSTEM==\"tty\"") && has("ENV{ID_VENDOR_ID}==") && has("ENV{ID_MODEL_ID}=="), "{r}");
        // Never vendor/product alone: two adapters of one make would swap names.
        assert!(has("ENV{ID_SERIAL_SHORT}==") || has("ENV{ID_PATH}=="), "matches vendor/product alone: {r}");
        for want in [
            "SYMLINK+=\"buyofu/tracker0\"",
            "GROUP=\"dialout\"",
            "MODE=\"0660\"",
            "ENV{ID_MM_DEVICE_IGNORE}=\"1\"",
            "TAG+=\"systemd\"",
            "ENV{SYSTEMD_WANTS}+=\"buyofud.service\"",
        ] {
            assert!(has(want), "{want} missing in: {r}");
        }
    }
}
