//! Reconnects over real pseudo-terminals, the simulator at its line rate: a device that
//! kept running is resumed without the start-up dialogue, one that lost its power gets the
//! full start-up, an unplug during a start-up restarts it, and each loss gives one DEVICE
//! `lost` and one `reconnected` however many attempts the return takes. Also the tolerant
//! start-ups: optional Flock parameters unanswered, a Liberty without the station map, a
//! Liberty already streaming when the link starts.

mod common;

use buyofu::link::{DeviceNotice, LinkConfig, LinkEvent, LinkHandle};
use buyofu::tracker::flock::Param;
use buyofu::tracker::{Protocol, Waits};
use buyofu_sim::device::Device;
use buyofu_sim::flock::{FlockDevice, FlockDeviceConfig};
use buyofu_sim::liberty::{LibertyDevice, LibertyDeviceConfig};
use buyofu_sim::sim::{self, Feed, Pace, SimConfig, SimHandle};
use common::{collect, runtime, start_link, Analytic};
use crossbeam_channel::Receiver;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

fn spawn_sim(link: &Path, dev: Box<dyn Device>, n: usize) -> SimHandle {
    let cfg =
        SimConfig { rate_hz: 30.0, pace: Pace::Speed(1.0), link: Some(link.to_path_buf()), ..SimConfig::default() };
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
    let dev = LibertyDevice::new(LibertyDeviceConfig { sensors: 4, ..LibertyDeviceConfig::default() });
    let _sim = spawn_sim(&link, Box::new(dev), 4);
    // An earlier host left it streaming binary records at 240 Hz (more than the line carries).
    {
        let mut p = serialport::new(link.to_str().unwrap(), 115_200).open_native().expect("pty opens");
        p.write_all(b"\rF1\rO*,2,4,9\rC\r").unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    let rt = runtime();
    let (h, rx) = start_link(&rt, link_config(&link, Protocol::Liberty, 4));
    let (frames, notices) = collect(&rx, 10, Duration::from_secs(10));
    assert_eq!(frames.len(), 10, "notices {notices:?}; stats {:?}", h.stats.snapshot());
    assert!(frames.iter().all(|f| f.valid_count() == 4));
    assert_eq!(h.stats.snapshot().startups, 1, "brought up at the first attempt");
    rt.block_on(h.stop()).unwrap();
}
