//! Faults over real pseudo-terminals, the simulator paced by its line rate: a device that kept
//! running is resumed without the start-up dialogue, one that lost its power gets the full
//! start-up, an unplug during a start-up restarts it, and each loss gives one DEVICE `lost`
//! and one `reconnected` however many attempts the return takes (also with the simulator's
//! periodic unplugs). The tolerant start-ups: optional Flock parameters unanswered, a
//! Liberty without the station map, a Liberty already streaming when the link starts. A
//! noisy line: no sample beyond the plausibility limits counts. The simulator's line rate.

mod common;

use buyofu::link::{DeviceNotice, LinkConfig, LinkEvent, LinkHandle};
use buyofu::tracker::flock::Param;
use buyofu::tracker::{Protocol, Waits};
use buyofu_sim::device::Device;
use buyofu_sim::flock::{FlockDevice, FlockDeviceConfig};
use buyofu_sim::liberty::{LibertyDevice, LibertyDeviceConfig};
use buyofu_sim::sim::{self, Feed, Pace, SimConfig, SimHandle};
use common::{angle_between, collect, runtime, start_link, Analytic};
use crossbeam_channel::Receiver;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// A simulator in real time. Its line runs at 1 Mbaud: paced, but with a reply well inside
/// the poll period even on a busy machine (at 115200 baud 15 records take 17 of the 33 ms).
fn spawn_sim(link: &Path, dev: Box<dyn Device>, n: usize) -> SimHandle {
    let cfg = SimConfig {
        rate_hz: 30.0,
        pace: Pace::Speed(1.0),
        baud: 1_000_000,
        link: Some(link.to_path_buf()),
        ..SimConfig::default()
    };
    sim::spawn(cfg, dev, Feed::Motion(Box::new(Analytic { n }))).expect("simulator starts")
}

fn flock(n: usize) -> FlockDevice {
    FlockDevice::new(FlockDeviceConfig { sensors: n, erc: Some(1), rate_hz: 100.0 })
}

fn link_config(link: &Path, protocol: Protocol, sensors: usize) -> LinkConfig {
    let mut cfg = LinkConfig::new(link.to_str().expect("utf-8 path"), protocol, sensors);
    cfg.waits = Waits::short();
    cfg.backoff_max = Duration::from_millis(200);
    cfg
}

/// The notices until frames flow again after a loss (at most `within`).
fn until_back(rx: &Receiver<LinkEvent>, within: Duration) -> Vec<DeviceNotice> {
    let deadline = Instant::now() + within;
    let mut notices = Vec::new();
    loop {
        match rx.recv_timeout(deadline.saturating_duration_since(Instant::now())) {
            Ok(LinkEvent::Device(n)) => {
                let back = matches!(n, DeviceNotice::Reconnected { .. });
                notices.push(n);
                if back {
                    return notices;
                }
            }
            Ok(LinkEvent::Frame(_)) => {}
            Err(_) => panic!("not back within {within:?}; notices {notices:?}"),
        }
    }
}

fn kinds(notices: &[DeviceNotice]) -> Vec<&'static str> {
    notices
        .iter()
        .map(|n| match n {
            DeviceNotice::Connected { .. } => "connected",
            DeviceNotice::Lost { .. } => "lost",
            DeviceNotice::Reconnected { .. } => "reconnected",
        })
        .collect()
}

fn counts(h: &LinkHandle) -> (u64, u64, u64) {
    let s = h.stats.snapshot();
    (s.startups, s.resumes, s.reconnects)
}

#[test]
fn flock_kept_running_is_resumed_and_a_power_cycle_gets_the_full_startup() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let sim = spawn_sim(&link, Box::new(flock(15)), 15);
    let rt = runtime();
    let (h, rx) = start_link(&rt, link_config(&link, Protocol::Flock, 15));
    collect(&rx, 10, Duration::from_secs(10));
    for k in 1..=2 {
        sim.unplug(Duration::from_millis(300));
        assert_eq!(kinds(&until_back(&rx, Duration::from_secs(5))), ["lost", "reconnected"]);
        assert_eq!(counts(&h), (1, k, k), "(start-ups, resumes, reconnects) after unplug {k}");
    }
    sim.power_cycle(Duration::from_millis(300));
    assert_eq!(kinds(&until_back(&rx, Duration::from_secs(5))), ["lost", "reconnected"]);
    assert_eq!(counts(&h), (2, 2, 3), "the changed device was started up again");
    let (frames, _) = collect(&rx, 20, Duration::from_secs(5));
    assert!(frames.iter().all(|f| f.valid_count() == 15));
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn an_unplug_during_a_startup_restarts_it_with_one_lost_notice() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let sim = spawn_sim(&link, Box::new(flock(4)), 4);
    let rt = runtime();
    let mut cfg = link_config(&link, Protocol::Flock, 4);
    // A start-up long enough to be cut: the auto-configuration wait.
    cfg.waits.autoconfig = Duration::from_millis(800);
    let (h, rx) = start_link(&rt, cfg);
    collect(&rx, 10, Duration::from_secs(10));
    sim.power_cycle(Duration::from_millis(200));
    let t0 = Instant::now();
    while h.stats.startups.load(Ordering::Relaxed) < 2 {
        assert!(t0.elapsed() < Duration::from_secs(5), "no second start-up");
        std::thread::sleep(Duration::from_millis(10));
    }
    std::thread::sleep(Duration::from_millis(200));
    sim.unplug(Duration::from_millis(200));
    assert_eq!(kinds(&until_back(&rx, Duration::from_secs(8))), ["lost", "reconnected"]);
    let (startups, resumes, reconnects) = counts(&h);
    assert_eq!((startups, resumes, reconnects), (3, 0, 1), "the cut start-up ran again from the beginning");
    let (frames, _) = collect(&rx, 10, Duration::from_secs(5));
    assert!(frames.iter().all(|f| f.valid_count() == 4));
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn optional_flock_parameters_unanswered_are_skipped_and_reported() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let old = flock(4).without_params(&[
        Param::SoftwareRevision,
        Param::CrystalSpeed,
        Param::MeasurementRate,
        Param::ModelId,
    ]);
    let _sim = spawn_sim(&link, Box::new(old), 4);
    let rt = runtime();
    let (h, rx) = start_link(&rt, link_config(&link, Protocol::Flock, 4));
    let (frames, _) = collect(&rx, 10, Duration::from_secs(10));
    assert!(frames.iter().all(|f| f.valid_count() == 4));
    let assumed = h.stats.snapshot().assumed;
    assert_eq!(assumed.len(), 5, "{assumed:?}");
    assert!(assumed.iter().any(|a| a.contains("measurement rate 100 Hz")), "{assumed:?}");
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn liberty_without_station_map_takes_its_stations_from_records_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let dev = LibertyDevice::new(LibertyDeviceConfig {
        sensors: 6,
        rate_hz: 30.0,
        station_map: false,
        ..LibertyDeviceConfig::default()
    });
    let sim = spawn_sim(&link, Box::new(dev), 6);
    let rt = runtime();
    let (h, rx) = start_link(&rt, link_config(&link, Protocol::Liberty, 6));
    let (frames, _) = collect(&rx, 10, Duration::from_secs(10));
    assert!(frames.iter().all(|f| f.valid_count() == 6));
    let assumed = h.stats.snapshot().assumed;
    assert!(assumed.len() == 1 && assumed[0].contains("from the first records"), "{assumed:?}");
    sim.unplug(Duration::from_millis(300));
    assert_eq!(kinds(&until_back(&rx, Duration::from_secs(5))), ["lost", "reconnected"]);
    assert_eq!(counts(&h), (1, 1, 1));
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn a_liberty_already_streaming_is_silenced_and_brought_up() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let dev = LibertyDevice::new(LibertyDeviceConfig { sensors: 8, ..LibertyDeviceConfig::default() });
    let _sim = spawn_sim(&link, Box::new(dev), 8);
    // An earlier host left it streaming binary records at 240 Hz (8 stations: 69 kB/s).
    {
        let mut p = serialport::new(link.to_str().unwrap(), 115_200).open_native().expect("pty opens");
        p.write_all(b"\rF1\rO*,2,4,9\rC\r").unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    let rt = runtime();
    let (h, rx) = start_link(&rt, link_config(&link, Protocol::Liberty, 8));
    let (frames, notices) = collect(&rx, 10, Duration::from_secs(10));
    assert_eq!(frames.len(), 10, "notices {notices:?}; stats {:?}", h.stats.snapshot());
    assert!(frames.iter().all(|f| f.valid_count() == 8));
    assert_eq!(h.stats.snapshot().startups, 1, "brought up at the first attempt");
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn periodic_unplugs_each_give_one_lost_and_one_reconnected() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let cfg = SimConfig {
        rate_hz: 30.0,
        pace: Pace::Speed(1.0),
        link: Some(link.clone()),
        unplug_every: Some((Duration::from_millis(1200), Duration::from_millis(200))),
        ..SimConfig::default()
    };
    let _sim = sim::spawn(cfg, Box::new(flock(4)), Feed::Motion(Box::new(Analytic { n: 4 }))).unwrap();
    let rt = runtime();
    let (h, rx) = start_link(&rt, link_config(&link, Protocol::Flock, 4));
    collect(&rx, 5, Duration::from_secs(5));
    for _ in 0..2 {
        assert_eq!(kinds(&until_back(&rx, Duration::from_secs(5))), ["lost", "reconnected"]);
    }
    assert_eq!(h.stats.snapshot().startups, 1, "every return resumed");
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn on_a_noisy_line_no_sample_beyond_the_limits_counts() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    // Lock step at 30 Hz, no noise: frame k is measurement k + offset of the analytic motion.
    let cfg = SimConfig {
        rate_hz: 30.0,
        pace: Pace::Max,
        noise: buyofu_sim::sim::Noise::NONE,
        link: Some(link.clone()),
        line_errors: 0.005,
        seed: 3,
        ..SimConfig::default()
    };
    let dev = flock(15);
    let _sim = sim::spawn(cfg, Box::new(dev), Feed::Motion(Box::new(Analytic { n: 15 }))).unwrap();
    let rt = runtime();
    let mut lc = link_config(&link, Protocol::Flock, 15);
    lc.fps = 200.0;
    lc.baud = 1_000_000;
    lc.measurement_interval = Some(Duration::from_secs_f64(1.0 / 30.0));
    let limits = lc.plausibility.clone();
    let (h, rx) = start_link(&rt, lc);
    let (frames, _) = collect(&rx, 1500, Duration::from_secs(30));
    let stats = h.stats.snapshot();
    rt.block_on(h.stop()).unwrap();
    let origin = buyofu_sim::flock::transmitter_position(buyofu::tracker::flock::Hemisphere::Forward);
    let truth = |k: i64, i: usize| {
        let p = Analytic::pose(i, k.max(0) as f64 / 30.0);
        (p.pos - origin, p.rot)
    };
    // Each frame's measurement: the one most of its samples match (within a few LSB).
    let mut k0 = 0i64;
    let (mut worst_m, mut worst_deg, mut valid) = (0f32, 0f32, 0usize);
    for (j, f) in frames.iter().enumerate() {
        let score = |k: i64| {
            f.samples()
                .iter()
                .enumerate()
                .filter(|(i, s)| s.valid && s.pose.pos.distance(truth(k, *i).0) < 0.003)
                .count()
        };
        let k = (k0 - 3..k0 + 300).map(|c| c + j as i64).max_by_key(|&k| score(k)).unwrap();
        if score(k) >= 8 {
            k0 = k - j as i64;
        }
        for (i, s) in f.samples().iter().enumerate().filter(|(_, s)| s.valid) {
            let (p, q) = truth(k0 + j as i64, i);
            worst_m = worst_m.max(s.pose.pos.distance(p));
            worst_deg = worst_deg.max(angle_between(s.pose.rot, q).to_degrees());
            valid += 1;
        }
    }
    assert!(stats.implausible_samples > 0, "a line this noisy gives implausible samples: {stats:?}");
    assert!(valid > 1500 * 15 * 9 / 10, "{valid} valid samples");
    // A sensor's reference is its last accepted sample, at most a few frames back.
    // Beyond a frame's worth of the limits (0.67 m, 100° at 30 fps) nothing counts; without
    // the check corrupted words reach metres and half turns.
    let frame = 1.0 / 30.0;
    assert!(worst_m <= limits.max_speed_m_s * 2.0 * frame, "a sample {worst_m} m off counted");
    assert!(worst_deg <= limits.max_angular_speed_deg_s * 1.5 * frame, "a sample {worst_deg}° off counted");
}

#[test]
fn the_simulator_sends_no_faster_than_its_line_rate() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let cfg = SimConfig {
        rate_hz: 100.0,
        pace: Pace::Speed(1.0),
        baud: 38_400,
        link: Some(link.clone()),
        ..SimConfig::default()
    };
    let _sim = sim::spawn(cfg, Box::new(flock(15)), Feed::Motion(Box::new(Analytic { n: 15 }))).unwrap();
    let mut p = serialport::new(link.to_str().unwrap(), 38_400)
        .timeout(Duration::from_millis(50))
        .open_native()
        .expect("pty opens");
    // Group mode, then stream: 15 records of 13 bytes at 100 Hz want 19.5 kB/s.
    use buyofu::tracker::flock::{Command, Setting};
    for c in [Command::Change(Setting::AutoConfig(16)), Command::Change(Setting::GroupMode(true)), Command::Stream] {
        p.write_all(&c.to_bytes(None)).unwrap();
    }
    let mut buf = [0u8; 4096];
    let t0 = Instant::now();
    let mut got = 0usize;
    while t0.elapsed() < Duration::from_millis(1500) {
        got += std::io::Read::read(&mut p, &mut buf).unwrap_or(0);
    }
    let secs = t0.elapsed().as_secs_f64();
    let line = 38_400.0 / 10.0;
    assert!(got as f64 <= line * secs + 64.0, "{got} bytes in {secs:.2} s on a {line} B/s line");
    assert!(got as f64 >= line * secs * 0.5, "{got} bytes in {secs:.2} s: the stream should fill the line");
}
