//! The daemon's configuration under odd numbers (issue 11, fuzzing): the shipped
//! `config/buyofu.toml` with one setting replaced by an edge value is refused with an error
//! naming it, or accepted; an accepted one builds the pipeline, runs frames through it and
//! gives the durations the daemon waits for, never a panic.

use buyofu::daemon::config::Config;
use buyofu::frame::{Frame, Pose, Sample};
use buyofu::pipeline::{BasicMotion, Pipeline};
use buyofu::standardize::Calibration;
use glam::{Quat, Vec3};
use proptest::prelude::*;
use std::time::Duration;

/// Numeric settings: section, key, whether a float.
const SETTINGS: &[(&str, &str, bool)] = &[
    ("daemon", "max_clients", false),
    ("tracker", "sensors", false),
    ("tracker", "baud", false),
    ("tracker", "fps", true),
    ("tracker", "watchdog_ms", false),
    ("tracker", "backoff_initial_ms", false),
    ("tracker", "backoff_max_ms", false),
    ("capture", "queue", false),
    ("capture", "flush_ms", false),
    ("capture", "block_frames", false),
    ("capture", "calibration_s", true),
    ("capture", "still_position_m", true),
    ("capture", "still_angle_deg", true),
    ("capture", "calibration_timeout_s", true),
    ("watch", "queue", false),
    ("watch", "stuck_ms", false),
    ("watch", "send_buffer", false),
    ("search", "threshold", true),
    ("pipeline", "history_s", true),
    ("pipeline", "n", false),
    ("pipeline", "m", false),
    ("pipeline", "travel", true),
    ("pipeline", "rotation", true),
    ("pipeline", "warp", false),
    ("pipeline.detector", "speed_baseline_s", true),
    ("pipeline.detector", "smoothing_s", true),
    ("pipeline.detector", "swing_speed", true),
    ("pipeline.detector", "contrast", true),
    ("pipeline.detector", "still_speed", true),
    ("pipeline.detector", "max_speed", true),
    ("pipeline.detector", "min_motion_s", true),
    ("pipeline.detector", "max_motion_s", true),
    ("pipeline.detector", "lookahead_s", true),
    ("pipeline.detector", "placement", true),
    ("pipeline.detector", "body_contrast", true),
];

const FLOATS: &[&str] =
    &["nan", "inf", "-inf", "-1.0", "0.0", "1e-300", "0.05", "0.5", "2.0", "90.0", "3600.0", "1e9", "1e300"];
const INTS: &[&str] =
    &["-1", "0", "1", "2", "26", "64", "65", "1000", "65535", "65536", "4294967296", "9223372036854775807"];

fn shipped() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/config/buyofu.toml")).expect("config/buyofu.toml")
}

/// The text with `key` of `[section]` set to `value` (added to the section when absent).
fn with(text: &str, section: &str, key: &str, value: &str) -> String {
    let mut out = Vec::new();
    let mut inside = false;
    let mut done = false;
    for line in text.lines() {
        let t = line.trim();
        if t.starts_with('[') {
            if inside && !done {
                out.push(format!("{key} = {value}"));
                done = true;
            }
            inside = t == format!("[{section}]");
        }
        if inside && !done && t.starts_with(&format!("{key} =")) {
            out.push(format!("{key} = {value}"));
            done = true;
            continue;
        }
        out.push(line.to_string());
    }
    if !done && inside {
        out.push(format!("{key} = {value}"));
    } else if !done {
        out.push(format!("[{section}]\n{key} = {value}"));
    }
    out.join("\n")
}

fn edit() -> impl Strategy<Value = (usize, &'static str)> {
    (0..SETTINGS.len()).prop_flat_map(|i| {
        let values = if SETTINGS[i].2 { FLOATS } else { INTS };
        (Just(i), prop::sample::select(values))
    })
}

/// What the daemon does with an accepted configuration before and during capture.
fn run(cfg: &Config) {
    let _ = cfg.link();
    let _ = cfg.flush_interval();
    let model = cfg.standard_model().expect("validated");
    let sites = cfg.site_map().expect("validated");
    // The pipeline thread's waits.
    assert!(Duration::try_from_secs_f64(cfg.capture.calibration_timeout_s).is_ok());
    assert!(Duration::try_from_secs_f64(cfg.capture.calibration_s).is_ok());
    let calibration = Calibration {
        floor_z: -0.9,
        front_local: Vec3::X,
        waist_height: 0.9,
        trunk_length: 0.6,
        right_arm_length: 0.6,
        left_arm_length: 0.6,
    };
    let mut p = Pipeline::new(&cfg.pipeline(), &model, calibration, &sites, None).expect("validated");
    let mut out: Vec<BasicMotion> = Vec::new();
    for k in 0..90u64 {
        let mut f = Frame::new(cfg.tracker.sensors);
        for (i, s) in f.samples_mut().iter_mut().enumerate() {
            let t = k as f32 * 0.05 + i as f32;
            *s = Sample::valid(Pose {
                pos: Vec3::new(t.sin() * 0.2, 0.1 * i as f32, -0.9),
                rot: Quat::from_rotation_z(t),
            });
        }
        p.push(&f, &mut out);
        if k % 30 == 29 {
            p.mark(None, &mut out);
        }
    }
    p.finish(&mut out);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn odd_settings_are_refused_or_run(edits in prop::collection::vec(edit(), 1..3)) {
        let mut text = shipped();
        for &(i, v) in &edits {
            let (section, key, _) = SETTINGS[i];
            text = with(&text, section, key, v);
        }
        let cfg = match Config::parse(&text, "f.toml") {
            Ok(c) => c,
            Err(e) => {
                prop_assert!(e.to_string().contains("f.toml"), "{}", e);
                return Ok(());
            }
        };
        match cfg.validate() {
            Ok(()) => run(&cfg),
            Err(e) => prop_assert!(!e.to_string().is_empty()),
        }
    }
}

/// Found by the fuzzing above: accepted, then the pipeline thread panicked at the first
/// `calibrate` (1e300 s is no Duration) or no motion was ever keyed (a negative history).
#[test]
fn timeouts_and_history_are_bounded() {
    for (section, key, value, says) in [
        ("capture", "calibration_timeout_s", "1e300", "calibration_timeout_s"),
        ("pipeline", "history_s", "-1.0", "history_s"),
        ("pipeline", "history_s", "1e9", "history_s"),
        ("pipeline", "travel", "-1.0", "travel"),
        ("pipeline", "travel", "inf", "travel"),
        ("pipeline", "rotation", "-1.0", "rotation"),
        ("pipeline", "rotation", "nan", "rotation"),
    ] {
        let cfg = Config::parse(&with(&shipped(), section, key, value), "f.toml").expect("parses");
        let e = cfg.validate().expect_err(value).to_string();
        assert!(e.contains(says), "{e}");
    }
}
