//! Simulator → link over real pseudo-terminals, both protocols: every frame arrives, in
//! order, equal to what the simulator measured within one LSB; stream mode; an ERC at
//! address 2; and an unplugged adapter that comes back.

mod common;

use buyofu::frame::Frame;
use buyofu::link::{DeviceNotice, LinkConfig, LinkEvent};
use buyofu::tracker::{Mode, Protocol, Waits};
use buyofu_sim::device::Device;
use buyofu_sim::flock::{transmitter_position, FlockDevice, FlockDeviceConfig};
use buyofu_sim::liberty::{source_position, LibertyDevice, LibertyDeviceConfig};
use buyofu_sim::sim::{self, Feed, Noise, Pace, SimConfig};
use common::{angle_between, collect, runtime, start_link, Analytic};
use std::path::Path;
use std::time::Duration;

/// One LSB of a Flock position at 144 in full scale, in metres, with a margin for f32.
const FLOCK_POS_LSB: f32 = 144.0 / 8192.0 * 0.0254 * 1.01;
/// One LSB of a Flock angle (180° / 8192), radians, with margin.
const FLOCK_ANG_LSB: f32 = (180.0f32 / 8192.0 * 1.5).to_radians();

fn sim_config(rate_hz: f64, link: &Path) -> SimConfig {
    SimConfig {
        rate_hz,
        pace: Pace::Max,
        frames: None,
        seed: 7,
        noise: Noise::NONE,
        link: Some(link.to_path_buf()),
        ..SimConfig::default()
    }
}

fn link_config(link: &Path, protocol: Protocol, sensors: usize) -> LinkConfig {
    let mut cfg = LinkConfig::new(link.to_str().expect("utf-8 path"), protocol, sensors);
    cfg.waits = Waits::short();
    cfg.backoff_max = Duration::from_millis(400);
    cfg
}

/// Finds the source time step of frame 0 and checks that every later frame is the next
/// measurement, within the tolerances. `origin` is the device's reference point in the
/// world (the transmitter or source).
fn check_against_source(frames: &[Frame], rate_hz: f64, origin: glam::Vec3, pos_tol: f32, ang_tol: f32) {
    let n = frames[0].len();
    let matches = |f: &Frame, k: u64| {
        let t = k as f64 / rate_hz;
        f.samples().iter().enumerate().all(|(i, s)| {
            let want = Analytic::pose(i, t);
            s.valid
                && (s.pose.pos - (want.pos - origin)).abs().max_element() <= pos_tol
                && angle_between(s.pose.rot, want.rot) <= ang_tol
        })
    };
    let k0 = (0..200).find(|&k| matches(&frames[0], k)).unwrap_or_else(|| {
        let bad: Vec<_> = frames[0]
            .samples()
            .iter()
            .enumerate()
            .map(|(i, s)| {
                (
                    i,
                    s.pose.pos - (Analytic::pose(i, 0.0).pos - origin),
                    angle_between(s.pose.rot, Analytic::pose(i, 0.0).rot),
                )
            })
            .collect();
        panic!("frame 0 matches no measurement; against measurement 0: {bad:?}")
    });
    for (j, f) in frames.iter().enumerate() {
        assert_eq!(f.len(), n);
        assert!(
            matches(f, k0 + j as u64),
            "frame {j} is not measurement {} (device counters {:?})",
            k0 + j as u64,
            frames.iter().map(|f| f.device_counter).collect::<Vec<_>>()
        );
    }
}

fn flock_device(sensors: usize, erc: Option<u8>, rate: f32) -> Box<dyn Device> {
    Box::new(FlockDevice::new(FlockDeviceConfig { sensors, erc, rate_hz: rate }))
}

/// A 15-bird Flock measuring the analytic motion in lock step at `rate` Hz, linked at `link`.
fn lockstep_flock(link: &Path, erc: Option<u8>, rate: f64) -> buyofu_sim::sim::SimHandle {
    sim::spawn(sim_config(rate, link), flock_device(15, erc, rate as f32), Feed::Motion(Box::new(Analytic { n: 15 })))
        .unwrap()
}

#[test]
fn flock_15_birds_poll_30fps_every_frame_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    // Lock step at 30 Hz: each poll is the next measurement, so the truth of frame j is known.
    let _sim = lockstep_flock(&link, Some(1), 30.0);
    let rt = runtime();
    let cfg = link_config(&link, Protocol::Flock, 15);
    let origin = transmitter_position(cfg.flock.hemisphere);
    let (h, rx) = start_link(&rt, cfg);
    let (frames, notices) = collect(&rx, 60, Duration::from_secs(10));
    check_against_source(&frames, 30.0, origin, FLOCK_POS_LSB, FLOCK_ANG_LSB);
    assert!(matches!(notices.first(), Some(LinkEvent::Device(DeviceNotice::Connected { .. }))), "{notices:?}");
    let snap = h.stats.snapshot();
    assert_eq!(snap.rejected_records, 0);
    assert_eq!(snap.reconnects, 0);
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn flock_erc_at_address_2() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let _sim = lockstep_flock(&link, Some(2), 30.0);
    let rt = runtime();
    let cfg = link_config(&link, Protocol::Flock, 15);
    let origin = transmitter_position(cfg.flock.hemisphere);
    let (h, rx) = start_link(&rt, cfg);
    let (frames, _) = collect(&rx, 30, Duration::from_secs(10));
    check_against_source(&frames, 30.0, origin, FLOCK_POS_LSB, FLOCK_ANG_LSB);
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn flock_stream_mode_at_a_report_rate_that_fits() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    // 15 birds × 15 bytes (POSITION/QUATERNION) at 100 Hz / 2 = 11,250 B/s: fits 115200 baud.
    let _sim = lockstep_flock(&link, Some(1), 100.0);
    let rt = runtime();
    let mut cfg = link_config(&link, Protocol::Flock, 15);
    cfg.mode = Mode::Stream;
    cfg.flock.report = buyofu::tracker::flock::ReportRate::Every2;
    cfg.check_budget().expect("fits");
    let origin = transmitter_position(cfg.flock.hemisphere);
    let (h, rx) = start_link(&rt, cfg);
    let (frames, _) = collect(&rx, 100, Duration::from_secs(10));
    // Every 2nd measurement is reported.
    check_against_source(
        &frames.iter().step_by(1).copied().collect::<Vec<_>>(),
        50.0,
        origin,
        FLOCK_POS_LSB,
        FLOCK_ANG_LSB,
    );
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn liberty_8_stations_poll_30fps_with_frame_counts() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let dev = Box::new(LibertyDevice::new(LibertyDeviceConfig {
        sensors: 8,
        rate_hz: 30.0,
        reset: Duration::from_millis(10),
        ..Default::default()
    }));
    let _sim = sim::spawn(sim_config(30.0, &link), dev, Feed::Motion(Box::new(Analytic { n: 8 }))).unwrap();
    let rt = runtime();
    let cfg = link_config(&link, Protocol::Liberty, 8);
    let origin = source_position(cfg.liberty.hemisphere);
    let (h, rx) = start_link(&rt, cfg);
    let (frames, _) = collect(&rx, 60, Duration::from_secs(10));
    check_against_source(&frames, 30.0, origin, 1e-4, 1e-3);
    let counters: Vec<u32> = frames.iter().map(|f| f.device_counter.expect("frame count item")).collect();
    assert!(counters.windows(2).all(|w| w[1] == w[0] + 1), "frame counts not consecutive: {counters:?}");
    rt.block_on(h.stop()).unwrap();
}

#[test]
fn unplugged_adapter_reconnects_within_3s_and_carries_on() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("tty");
    let mut sc = sim_config(30.0, &link);
    sc.pace = Pace::Speed(1.0);
    // Paced, but a reply well inside the poll period even on a busy machine (at 115200 baud
    // one takes 17 of the 33 ms).
    sc.baud = 1_000_000;
    let sim = sim::spawn(sc, flock_device(15, Some(1), 100.0), Feed::Motion(Box::new(Analytic { n: 15 }))).unwrap();
    let rt = runtime();
    let (h, rx) = start_link(&rt, link_config(&link, Protocol::Flock, 15));
    collect(&rx, 15, Duration::from_secs(10));
    sim.unplug(Duration::from_millis(300));
    let t0 = std::time::Instant::now();
    // Frames again after the loss, with Lost and Reconnected notices in between.
    let mut lost = false;
    let mut back = false;
    while !back {
        match rx.recv_timeout(Duration::from_secs(3).saturating_sub(t0.elapsed())) {
            Ok(LinkEvent::Device(DeviceNotice::Lost { .. })) => lost = true,
            Ok(LinkEvent::Device(DeviceNotice::Reconnected { .. })) => back = true,
            Ok(_) => {}
            Err(_) => panic!("no reconnection within 3 s (lost seen: {lost})"),
        }
    }
    assert!(lost);
    assert!(t0.elapsed() < Duration::from_secs(3), "reconnected after {:?}", t0.elapsed());
    let (frames, _) = collect(&rx, 30, Duration::from_secs(5));
    assert!(frames.iter().all(|f| f.valid_count() == 15));
    assert_eq!(h.stats.snapshot().reconnects, 1);
    rt.block_on(h.stop()).unwrap();
}
