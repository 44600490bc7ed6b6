//! The daemon's start-up dialogues (the library's tokio `Port` and `buyofu::tracker`) against
//! the simulator's emulated Flock of Birds and Liberty over real pseudo-terminals: the
//! simulator's own crate has no tokio and no library, so these integration tests live here.

use buyofu::frame::{Frame, Pose};
use buyofu::tracker::Lexer;
use buyofu_sim::device::{Device, Sensors};
use std::time::Duration;

/// The Flock: the host's start-up against the emulated device, as the daemon would run it.
mod flock {
    use super::*;
    use buyofu::link::port::Port;

    use buyofu::tracker::flock::{AddressingMode, FlockLexer, Format, ReportRate};

    use buyofu_sim::flock::{FlockDevice, FlockDeviceConfig, SOFTWARE_REVISION};

    use buyofu_sim::testkit::{check_frame, fixed, Fixed};

    use buyofu::tracker::flock::{shutdown, startup, FlockSetup};
    use buyofu::tracker::{Mode, TrackerError, Waits};
    use serialport::{SerialPort, TTYPort};
    use std::io::{Read, Write};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::time::Instant;

    /// Runs `dev` on the pty master in a thread until the returned flag is set.
    fn serve(
        mut master: TTYPort,
        mut dev: FlockDevice,
        mut s: Fixed,
    ) -> (Arc<AtomicBool>, std::thread::JoinHandle<()>) {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::spawn(move || {
            let _ = master.set_timeout(Duration::from_millis(2));
            let mut buf = [0u8; 256];
            let mut out = Vec::new();
            let mut next = Instant::now();
            while !flag.load(Ordering::Relaxed) {
                out.clear();
                if let Ok(n) = master.read(&mut buf) {
                    dev.on_input(&buf[..n], &mut s, &mut out);
                }
                match dev.stream_period() {
                    Some(p) if Instant::now() >= next => {
                        dev.emit_stream(&mut s, &mut out);
                        next = Instant::now() + p;
                    }
                    Some(_) => {}
                    None => next = Instant::now(),
                }
                if !out.is_empty() && master.write_all(&out).is_err() {
                    break;
                }
            }
        });
        (stop, handle)
    }

    async fn read_frames(port: &mut Port, lx: &mut FlockLexer, n: usize) -> Vec<Frame> {
        let mut frames = Vec::new();
        while frames.len() < n {
            let bytes = port.read_exact(1, Duration::from_secs(2), "records").await.unwrap();
            frames.extend(lx.push(bytes[0]));
        }
        frames
    }

    #[tokio::test]
    async fn startup_poll_and_stream_with_the_erc_at_2() {
        let (master, slave) = TTYPort::pair().unwrap();
        let dev = FlockDevice::new(FlockDeviceConfig { sensors: 3, erc: Some(2), rate_hz: 100.0 });
        let (stop, handle) = serve(master, dev, fixed(3));
        let mut port = Port::open(&slave.name().unwrap(), 115_200).unwrap();
        let setup = FlockSetup { report: ReportRate::Every2, ..FlockSetup::default() };
        let session = startup(&mut port, &setup, 3, &Waits::short()).await.unwrap();
        assert_eq!(session.receivers(), [1, 3, 4]);
        assert_eq!(session.erc(), Some(2));
        assert_eq!(session.full_scale_in(), 144.0);
        assert_eq!(session.addressing(), AddressingMode::Normal);
        assert_eq!(session.measurement_rate_hz(), 100.0);
        assert_eq!(session.model_id(), "6DFOB");
        assert_eq!(session.software_revision(), SOFTWARE_REVISION);
        // The default POSITION/QUATERNION: 3 birds × (14 data bytes + the address).
        assert_eq!(session.bytes_per_frame(), 45);

        let mut lx = session.lexer();
        port.send(FlockSession::poll_bytes()).await.unwrap();
        let f = read_frames(&mut port, &mut lx, 1).await;
        check_frame(&f[0], &fixed(3), Format::PositionQuaternion, 144.0);

        port.send(&session.stream_start_bytes()).await.unwrap();
        let t0 = Instant::now();
        let f = read_frames(&mut port, &mut lx, 3).await;
        assert!(f.iter().all(|f| f.valid_count() == 3));
        assert!(t0.elapsed() >= Duration::from_millis(30), "report rate R: 50 frames/s");
        shutdown(&mut port).await.unwrap();
        stop.store(true, Ordering::Relaxed);
        handle.join().unwrap();
        drop(slave);
    }

    use buyofu::tracker::flock::FlockSession;

    #[tokio::test]
    async fn startup_fifteen_receivers_expanded() {
        let (master, slave) = TTYPort::pair().unwrap();
        let (stop, handle) = serve(master, FlockDevice::new(FlockDeviceConfig::default()), fixed(15));
        let mut port = Port::open(&slave.name().unwrap(), 115_200).unwrap();
        let setup = FlockSetup { mode: Mode::Poll, ..FlockSetup::default() };
        let session = startup(&mut port, &setup, 15, &Waits::short()).await.unwrap();
        assert_eq!(session.receivers(), &(2..=16).collect::<Vec<u8>>()[..]);
        assert_eq!(session.erc(), Some(1));
        assert_eq!(session.addressing(), AddressingMode::Expanded);
        assert_eq!(session.model_id(), "6DERC");
        assert!(session.budget(30.0, 115_200).check().is_ok());
        let mut lx = session.lexer();
        port.send(FlockSession::poll_bytes()).await.unwrap();
        let f = read_frames(&mut port, &mut lx, 1).await;
        check_frame(&f[0], &fixed(15), Format::PositionQuaternion, 144.0);
        stop.store(true, Ordering::Relaxed);
        handle.join().unwrap();
        drop(slave);
    }

    #[tokio::test]
    async fn startup_names_a_receiver_mismatch() {
        let (master, slave) = TTYPort::pair().unwrap();
        let dev = FlockDevice::new(FlockDeviceConfig { sensors: 2, erc: None, rate_hz: 100.0 });
        let (stop, handle) = serve(master, dev, fixed(2));
        let mut port = Port::open(&slave.name().unwrap(), 115_200).unwrap();
        let setup = FlockSetup { erc: false, ..FlockSetup::default() };
        let err = startup(&mut port, &setup, 3, &Waits::short()).await.unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, TrackerError::BadReply { .. }), "{msg}");
        assert!(msg.contains("expected 3") && msg.contains("[1, 2]"), "{msg}");
        stop.store(true, Ordering::Relaxed);
        handle.join().unwrap();
        drop(slave);
    }
}

/// The Liberty: the daemon's start-up dialogue against the emulated device.
mod liberty {
    use super::*;
    use buyofu::link::port::Port;
    use buyofu::tracker::liberty::{
        reset, shutdown, startup, Filter, LibertyLexer, LibertySession, LibertySetup, LibertyUnits, StationSet,
    };
    use buyofu::tracker::{TrackerError, Waits};
    use buyofu::units::quat_from_euler_deg;
    use buyofu_sim::liberty::{source_position, LibertyDevice, LibertyDeviceConfig, MOUNT_HEMISPHERE};
    use glam::{Quat, Vec3};

    /// Sensor i somewhere on a performer below the overhead source, each turned its own way.
    fn world_pose(i: usize) -> Pose {
        Pose {
            pos: Vec3::new(-0.3 + 0.15 * i as f32, 0.1 - 0.05 * i as f32, -1.7 + 0.1 * i as f32),
            rot: quat_from_euler_deg(-40.0 + 25.0 * i as f32, 10.0 - 4.0 * i as f32, 30.0 * i as f32 - 80.0),
        }
    }

    fn rot_close(a: Quat, b: Quat, tol: f32) -> bool {
        (a - b).length().min((a + b).length()) <= tol
    }
    use serialport::{SerialPort, TTYPort};
    use std::io::{Read, Write};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::Arc;
    use std::thread::JoinHandle;
    use std::time::Instant;

    struct ClockSensors {
        start: Instant,
        poses: Vec<Pose>,
    }

    impl Sensors for ClockSensors {
        fn time_us(&self) -> u64 {
            self.start.elapsed().as_micros() as u64
        }
        fn poses(&mut self) -> &[Pose] {
            &self.poses
        }
    }

    /// The device on the master side of a pty, in a thread, until `stop`.
    struct Rig {
        path: String,
        stop: Arc<AtomicBool>,
        thread: Option<JoinHandle<()>>,
        _slave: TTYPort,
    }

    impl Rig {
        fn new(n: usize) -> Rig {
            Rig::with(LibertyDeviceConfig { sensors: n, ..LibertyDeviceConfig::default() })
        }

        fn with(cfg: LibertyDeviceConfig) -> Rig {
            let n = cfg.sensors;
            let (mut master, slave) = TTYPort::pair().expect("pty pair");
            let path = slave.name().expect("pty name");
            let stop = Arc::new(AtomicBool::new(false));
            let flag = stop.clone();
            let thread = std::thread::spawn(move || {
                let mut dev = LibertyDevice::new(cfg);
                let mut sensors = ClockSensors { start: Instant::now(), poses: (0..n).map(world_pose).collect() };
                let _ = master.set_timeout(Duration::from_millis(1));
                let mut buf = [0u8; 512];
                let mut out = Vec::new();
                let mut next_us = None;
                while !flag.load(Ordering::Relaxed) {
                    match master.read(&mut buf) {
                        Ok(k) => dev.on_input(&buf[..k], &mut sensors, &mut out),
                        Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {}
                        Err(_) => break,
                    }
                    match dev.stream_period() {
                        Some(p) => {
                            let now = sensors.time_us();
                            let due = *next_us.get_or_insert(now);
                            if now >= due {
                                dev.emit_stream(&mut sensors, &mut out);
                                next_us = Some(due + p.as_micros() as u64);
                            }
                        }
                        None => next_us = None,
                    }
                    if !out.is_empty() {
                        if master.write_all(&out).is_err() {
                            break;
                        }
                        out.clear();
                    }
                }
            });
            Rig { path, stop, thread: Some(thread), _slave: slave }
        }
    }

    impl Drop for Rig {
        fn drop(&mut self) {
            self.stop.store(true, Ordering::Relaxed);
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
        }
    }

    fn runtime() -> tokio::runtime::Runtime {
        tokio::runtime::Builder::new_current_thread().enable_all().build().expect("runtime")
    }

    async fn read_frames(port: &mut Port, lexer: &mut LibertyLexer, n: usize) -> Vec<Frame> {
        let mut got = Vec::new();
        let deadline = tokio::time::Instant::now() + Duration::from_secs(2);
        let mut buf = [0u8; 256];
        while got.len() < n {
            let k = tokio::time::timeout_at(deadline, port.read_some(&mut buf)).await.expect("frames in time").unwrap();
            got.extend(buf[..k].iter().filter_map(|&b| lexer.push(b)));
        }
        got
    }

    #[test]
    fn startup_poll_and_stream() {
        let rig = Rig::new(4);
        runtime().block_on(async {
            let mut port = Port::open(&rig.path, 115_200).unwrap();
            // Leave the device streaming ASCII first: start-up must cope.
            port.send(b"C\r").await.unwrap();
            tokio::time::sleep(Duration::from_millis(20)).await;
            let setup = LibertySetup::default();
            let session = startup(&mut port, &setup, 4, &Waits::short()).await.unwrap();
            assert_eq!(session.stations, StationSet::first(4));
            assert_eq!(session.detected, StationSet::first(4));
            assert!(session.who_am_i.starts_with("0LIBERTY 240/8"), "{:?}", session.who_am_i);
            assert_eq!(session.who_am_i.lines().count(), 3, "every line of the reply: {:?}", session.who_am_i);
            assert_eq!(session.bytes_per_frame(), 4 * 36);
            let src = source_position(MOUNT_HEMISPHERE);

            let mut lexer = session.lexer();
            for _ in 0..3 {
                port.send(LibertySession::poll_bytes()).await.unwrap();
                let f = read_frames(&mut port, &mut lexer, 1).await[0];
                assert_eq!(f.valid_count(), 4);
                for (i, s) in f.samples().iter().enumerate() {
                    assert!((s.pose.pos - (world_pose(i).pos - src)).length() < 1e-5, "sensor {i}");
                    assert!(rot_close(s.pose.rot, world_pose(i).rot, 2e-3));
                }
                assert!(f.device_counter.is_some());
            }

            port.send(&session.stream_start_bytes()).await.unwrap();
            let streamed = read_frames(&mut port, &mut lexer, 12).await;
            let counts: Vec<u32> = streamed.iter().map(|f| f.device_counter.unwrap()).collect();
            assert!(counts.windows(2).all(|w| w[1] == w[0] + 1), "consecutive measurements: {counts:?}");
            assert!(streamed.iter().all(|f| f.valid_count() == 4));
            shutdown(&mut port).await.unwrap();
            tokio::time::sleep(Duration::from_millis(20)).await;
            port.drain(Duration::from_millis(20)).await.unwrap();
            // Stopped: nothing more arrives.
            assert_eq!(port.drain(Duration::from_millis(30)).await.unwrap(), 0);
            assert_eq!(lexer.stats().rejected_records, 0);
        });
    }

    #[test]
    fn startup_in_centimetres_with_another_list_and_filters() {
        let rig = Rig::new(2);
        runtime().block_on(async {
            let mut port = Port::open(&rig.path, 115_200).unwrap();
            let setup = LibertySetup {
                items: vec![8, 9, 11, 3, 7],
                units: LibertyUnits::Centimetres,
                position_filter: Some(Filter::OFF),
                attitude_filter: Some(Filter::OFF),
                ..LibertySetup::default()
            };
            let session = startup(&mut port, &setup, 2, &Waits::short()).await.unwrap();
            assert_eq!(session.bytes_per_frame(), 2 * 48);
            let mut lexer = session.lexer();
            port.send(LibertySession::poll_bytes()).await.unwrap();
            let f = read_frames(&mut port, &mut lexer, 1).await[0];
            let src = source_position(MOUNT_HEMISPHERE);
            assert!((f.samples()[1].pose.pos - (world_pose(1).pos - src)).length() < 1e-5);
            assert!(rot_close(f.samples()[1].pose.rot, world_pose(1).rot, 1e-5));
        });
    }

    #[test]
    fn reset_then_startup() {
        let rig = Rig::with(LibertyDeviceConfig {
            sensors: 2,
            reset: Duration::from_millis(300),
            ..LibertyDeviceConfig::default()
        });
        runtime().block_on(async {
            let mut port = Port::open(&rig.path, 115_200).unwrap();
            let mut waits = Waits::short();
            startup(&mut port, &LibertySetup::default(), 2, &waits).await.unwrap();
            // Too short a settle: the device is still resetting and does not answer.
            waits.reset_settle = Duration::from_millis(10);
            reset(&mut port, &waits).await.unwrap();
            let err = startup(&mut port, &LibertySetup::default(), 2, &waits).await.unwrap_err();
            assert!(matches!(err, TrackerError::Timeout { .. }), "{err:?}");
            tokio::time::sleep(Duration::from_millis(300)).await;
            let session = startup(&mut port, &LibertySetup::default(), 2, &waits).await.unwrap();
            let mut lexer = session.lexer();
            port.send(LibertySession::poll_bytes()).await.unwrap();
            assert_eq!(read_frames(&mut port, &mut lexer, 1).await[0].valid_count(), 2);
        });
    }

    #[test]
    fn startup_refuses_a_station_count_mismatch() {
        let rig = Rig::new(3);
        runtime().block_on(async {
            let mut port = Port::open(&rig.path, 115_200).unwrap();
            let err = startup(&mut port, &LibertySetup::default(), 5, &Waits::short()).await.unwrap_err();
            let msg = err.to_string();
            assert!(matches!(err, TrackerError::Config(_)), "{err:?}");
            assert!(msg.contains("3 active stations (1, 2, 3") && msg.contains("5 sensors"), "{msg}");
            let bad = LibertySetup { items: vec![2, 12], ..LibertySetup::default() };
            let err = startup(&mut port, &bad, 3, &Waits::short()).await.unwrap_err();
            assert!(err.to_string().contains("output item 12"), "{err}");
        });
    }
}
