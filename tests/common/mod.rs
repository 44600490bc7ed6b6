//! Shared helpers of the integration tests: an analytic motion source, and running a link
//! against an in-process simulator over a real pty.
#![allow(dead_code)]

use buyofu::frame::{Frame, Pose};
use buyofu::link::{self, LinkConfig, LinkEvent, LinkHandle};
use buyofu::units::quat_from_euler;
use buyofu_sim::source::Source;
use crossbeam_channel::Receiver;
use glam::Vec3;
use std::time::{Duration, Instant};

/// Smooth, distinct motion per sensor: every sensor's position and angles are known
/// functions of time, so a received frame can be checked against the truth.
pub struct Analytic {
    pub n: usize,
}

impl Analytic {
    pub fn pose(i: usize, t: f64) -> Pose {
        let f = i as f32;
        let t = t as f32;
        let pos = Vec3::new(
            0.30 * (0.7 * t + f).sin() + 0.05 * f,
            0.40 * (0.5 * t + 2.0 * f).cos(),
            -1.0 + 0.6 * (0.3 * t + 0.5 * f).sin(),
        );
        let rot =
            quat_from_euler(1.5 * (0.4 * t + f).sin(), 0.6 * (0.3 * t + 0.2 * f).cos(), 1.2 * (0.2 * t - f).sin());
        Pose { pos, rot }
    }
}

impl Source for Analytic {
    fn sensors(&self) -> usize {
        self.n
    }

    fn duration(&self) -> f64 {
        3600.0
    }

    fn sample(&mut self, t: f64, out: &mut [Pose]) {
        for (i, p) in out.iter_mut().enumerate().take(self.n) {
            *p = Analytic::pose(i, t);
        }
    }
}

/// A tokio runtime for link tests.
pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().expect("runtime")
}

/// Collects `n` frames (and every notice) from a link, or fails after `timeout`.
pub fn collect(rx: &Receiver<LinkEvent>, n: usize, timeout: Duration) -> (Vec<Frame>, Vec<LinkEvent>) {
    let deadline = Instant::now() + timeout;
    let mut frames = Vec::new();
    let mut notices = Vec::new();
    while frames.len() < n {
        let left = deadline.saturating_duration_since(Instant::now());
        match rx.recv_timeout(left) {
            Ok(LinkEvent::Frame(f)) => frames.push(f),
            Ok(ev) => notices.push(ev),
            Err(_) => panic!("only {} of {n} frames within {timeout:?}; notices {notices:?}", frames.len()),
        }
    }
    (frames, notices)
}

/// Starts a link on `rt` for `cfg`.
pub fn start_link(rt: &tokio::runtime::Runtime, cfg: LinkConfig) -> (LinkHandle, Receiver<LinkEvent>) {
    let (tx, rx) = crossbeam_channel::bounded(4096);
    let _g = rt.enter();
    let h = link::spawn(cfg, tx).expect("link starts");
    (h, rx)
}

/// Angle between two rotations in radians (sign-independent).
pub fn angle_between(a: glam::Quat, b: glam::Quat) -> f32 {
    // atan2 of the relative rotation's vector and scalar parts: exact near zero, where
    // acos of a dot product loses most of f32's precision.
    let d = a.inverse() * b;
    2.0 * glam::Vec3::new(d.x, d.y, d.z).length().atan2(d.w.abs())
}

/// Where the data folder is (`$BUYOFU_DATA`, else `../shared/data`), or `None` with a
/// printed skip line.
pub fn shared_data() -> Option<std::path::PathBuf> {
    let p = std::env::var_os("BUYOFU_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    if p.is_dir() {
        Some(p)
    } else {
        println!("skipping: ../shared/data not found (looked in {})", p.display());
        None
    }
}

/// A Shorin-ryu label file of `eval/` cut down for a test: the rows of `session` that `keep`
/// takes (given the row's name and how many rows of that name came before it), pointed at
/// `data`, written to `out/s<session>.tsv`.
pub fn shorinryu_subset(
    session: u32,
    data: &std::path::Path,
    out: &std::path::Path,
    keep: impl Fn(&str, usize) -> bool,
) -> std::path::PathBuf {
    let src = format!("{}/eval/shorinryu-session{session}.tsv", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(src).unwrap();
    let mut seen: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    let mut rows = Vec::new();
    for l in text.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        let name = l.split('\t').nth(1).unwrap_or("");
        let before = seen.entry(name.to_string()).or_default();
        if keep(name, *before) {
            rows.push(l.replacen("../../shared/data", &data.display().to_string(), 1));
        }
        *before += 1;
    }
    let path = out.join(format!("s{session}.tsv"));
    std::fs::write(&path, rows.join("\n") + "\n").unwrap();
    path
}
