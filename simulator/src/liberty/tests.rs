//! The emulated Liberty driven in-process, decoded with the daemon's own lexer. (The
//! daemon's start-up dialogue against it over a real pty needs the library's tokio port: it
//! is in the root crate's `tests/sim_startup.rs`.)

use super::*;
use buyofu_tracker::frame::Frame;
use buyofu_tracker::tracker::liberty::{bytes_per_station, decode_ascii_record, decode_record, LibertyLexer};
use buyofu_tracker::tracker::Lexer;
use buyofu_tracker::units::quat_from_euler_deg;
use glam::Quat;

/// A clock the test sets by hand and fixed poses; counts measurements taken.
struct FakeSensors {
    t_us: u64,
    poses: Vec<Pose>,
    measurements: usize,
}

impl Sensors for FakeSensors {
    fn time_us(&self) -> u64 {
        self.t_us
    }
    fn poses(&mut self) -> &[Pose] {
        self.measurements += 1;
        &self.poses
    }
}

/// Sensor i somewhere on a performer below the overhead source, each turned its own way.
fn world_pose(i: usize) -> Pose {
    Pose {
        pos: Vec3::new(-0.3 + 0.15 * i as f32, 0.1 - 0.05 * i as f32, -1.7 + 0.1 * i as f32),
        rot: quat_from_euler_deg(-40.0 + 25.0 * i as f32, 10.0 - 4.0 * i as f32, 30.0 * i as f32 - 80.0),
    }
}

fn sensors(n: usize) -> FakeSensors {
    FakeSensors { t_us: 1_000_000, poses: (0..n).map(world_pose).collect(), measurements: 0 }
}

/// A device whose source hangs overhead whatever the hemisphere (so that the mirror
/// through the source shows).
fn device(n: usize) -> LibertyDevice {
    LibertyDevice::new(LibertyDeviceConfig {
        sensors: n,
        source: Some(source_position(MOUNT_HEMISPHERE)),
        ..LibertyDeviceConfig::default()
    })
}

fn send(dev: &mut LibertyDevice, s: &mut FakeSensors, bytes: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    dev.on_input(bytes, s, &mut out);
    out
}

fn frames(bytes: &[u8], lexer: &mut LibertyLexer) -> Vec<Frame> {
    let mut f: Vec<Frame> = bytes.iter().filter_map(|&b| lexer.push(b)).collect();
    f.extend(lexer.finish_frame());
    f
}

fn rot_close(a: Quat, b: Quat, tol: f32) -> bool {
    (a - b).length().min((a + b).length()) <= tol
}

#[test]
fn source_placement() {
    assert_eq!(source_position([0.0, 0.0, 1.0]), Vec3::new(0.0, 0.0, -2.5));
    assert_eq!(source_position([1.0, 0.0, 0.0]), Vec3::new(-1.5, 0.0, -1.0));
    assert_eq!(source_position([0.0, 0.0, 0.0]), source_position(FACTORY_HEMISPHERE));
    assert_eq!(LibertyDeviceConfig::default().source, None, "mounted for the hemisphere in force");
    // A sensor 0.3 m behind the centre line, 1 m below the source.
    let src = Vec3::new(0.0, 0.0, -2.5);
    let world = Vec3::new(-0.3, 0.1, -1.5);
    assert_eq!(measured_position(src, Vec3::Z, world), Vec3::new(-0.3, 0.1, 1.0));
    assert_eq!(measured_position(src, Vec3::X, world), Vec3::new(0.3, -0.1, -1.0), "mirrored");
}

#[test]
fn the_default_source_is_mounted_for_the_hemisphere_in_force() {
    let mut dev = LibertyDevice::new(LibertyDeviceConfig { sensors: 3, ..LibertyDeviceConfig::default() });
    let mut s = sensors(3);
    // Factory +X: the source stands behind the volume, and no sensor is mirrored.
    assert_eq!(dev.source(), source_position(FACTORY_HEMISPHERE));
    let items = ItemList::from_codes(&[2]).unwrap();
    let out = send(&mut dev, &mut s, b"F1\rO*,2\rP");
    let f = frames(&out, &mut LibertyLexer::new(StationSet::first(3), &items, LibertyUnits::Inches))[0];
    for (i, sample) in f.samples().iter().enumerate() {
        let want = world_pose(i).pos - source_position(FACTORY_HEMISPHERE);
        assert!((sample.pose.pos - want).length() < 1e-5, "sensor {i}: {:?} vs {want:?}", sample.pose.pos);
    }
    // The daemon's +Z: overhead.
    send(&mut dev, &mut s, b"H*,0,0,1\r");
    assert_eq!(dev.source(), source_position(MOUNT_HEMISPHERE));
}

#[test]
fn without_the_station_map_query_the_device_is_silent() {
    let mut dev =
        LibertyDevice::new(LibertyDeviceConfig { sensors: 2, station_map: false, ..LibertyDeviceConfig::default() });
    let mut s = sensors(2);
    assert!(send(&mut dev, &mut s, b"F1\r\x150\r").is_empty());
    assert_eq!(send(&mut dev, &mut s, b"O*,2\rP").len(), 2 * (8 + 12));
}

#[test]
fn factory_state_answers_p_in_ascii() {
    let mut dev = device(3);
    let mut s = sensors(3);
    assert_eq!(dev.sensors(), 3);
    assert_eq!(dev.stream_period(), None);
    let out = send(&mut dev, &mut s, b"P");
    assert_eq!(s.measurements, 1, "one measurement per P");
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<&str> = text.split_inclusive("\r\n").collect();
    assert_eq!(lines.len(), 3, "{text:?}");
    for (i, line) in lines.iter().enumerate() {
        assert!(line.starts_with(&format!("0{}P ", i + 1)), "{line:?}");
        let rec = decode_ascii_record(line.as_bytes(), &ItemList::FACTORY, LibertyUnits::Inches).unwrap();
        // Factory hemisphere +X: sensors behind the overhead source are mirrored.
        let want = measured_position(dev.source(), Vec3::X, world_pose(i).pos);
        assert!((rec.pose.pos - want).length() < 0.0254 * 0.001, "station {}", i + 1);
        assert!(rot_close(rec.pose.rot, world_pose(i).rot, 1e-4));
    }
    // Sensor 0 sits at x = -0.3, behind the source: reported mirrored, x = +0.3 m.
    let first = decode_ascii_record(lines[0].as_bytes(), &ItemList::FACTORY, LibertyUnits::Inches).unwrap();
    assert!((first.pose.pos - Vec3::new(0.3, -0.1, -0.8)).length() < 1e-4, "{:?}", first.pose.pos);
}

/// Configures binary output with `list`, `units` and hemisphere +Z, polls once, decodes.
fn poll_binary(codes: &[u8], units: LibertyUnits) -> (Vec<u8>, LibertyDevice, FakeSensors) {
    let n = 4;
    let mut dev = device(n);
    let mut s = sensors(n);
    let list = codes.iter().map(|c| c.to_string()).collect::<Vec<_>>().join(",");
    let setup = format!("\rF1\rO*,{list}\rU{}\rH*,0,0,1\r", units.code());
    assert!(send(&mut dev, &mut s, setup.as_bytes()).is_empty(), "configuration commands are silent");
    s.t_us = 2_500_000;
    let out = send(&mut dev, &mut s, b"P");
    (out, dev, s)
}

#[test]
fn binary_round_trips_for_several_lists() {
    let lists: [&[u8]; 6] = [&[2, 4, 1], &[8, 9, 11, 3, 7], &[2, 4, 9], &[6, 0, 2], &[5, 3, 1, 8], &[7]];
    for codes in lists {
        for units in [LibertyUnits::Inches, LibertyUnits::Centimetres] {
            let (out, dev, _) = poll_binary(codes, units);
            let items = ItemList::from_codes(codes).unwrap();
            let len = bytes_per_station(codes);
            assert_eq!(out.len(), 4 * len, "{codes:?}");
            let mut lexer = LibertyLexer::new(StationSet::first(4), &items, units);
            let got = frames(&out, &mut lexer);
            assert_eq!(got.len(), 1, "{codes:?} {units:?}");
            assert_eq!(lexer.stats().discarded_bytes, 0);
            let f = got[0];
            assert_eq!(f.valid_count(), 4);
            let has_pos = codes.contains(&2) || codes.contains(&3);
            let euler_only = !codes.contains(&6) && !codes.contains(&7);
            for (i, sample) in f.samples().iter().enumerate() {
                let want = world_pose(i).pos - dev.source();
                if has_pos {
                    assert!((sample.pose.pos - want).length() < 1e-5, "{codes:?} {units:?} sensor {i}");
                }
                assert!(rot_close(sample.pose.rot, world_pose(i).rot, if euler_only { 2e-3 } else { 1e-5 }));
            }
            assert_eq!(f.device_counter, codes.contains(&9).then_some(600), "2.5 s × 240 Hz");
            for (i, chunk) in out.chunks(len).enumerate() {
                assert_eq!(&chunk[..4], &[b'L', b'Y', i as u8 + 1, b'P']);
                let rec = decode_record(chunk, &items, units).unwrap();
                if codes.contains(&8) {
                    assert_eq!(rec.timestamp_ms, 2500);
                }
                assert_eq!(rec.distortion, 0);
            }
        }
    }
}

#[test]
fn continuous_output_at_the_rate_and_p_stops_it() {
    let mut dev = device(2);
    let mut s = sensors(2);
    assert!(send(&mut dev, &mut s, b"F1\rO*,2,7,9\rC\r").is_empty(), "C itself sends nothing");
    let period = dev.stream_period().unwrap();
    assert!((period.as_secs_f64() - 1.0 / 240.0).abs() < 1e-9);
    let items = ItemList::from_codes(&[2, 7, 9]).unwrap();
    let mut lexer = LibertyLexer::new(StationSet::first(2), &items, LibertyUnits::Inches);
    let mut counts = Vec::new();
    for k in 0..5u64 {
        // Jitter of a millisecond either way must not disturb the count.
        s.t_us = 1_000_000 + k * 4167 + if k % 2 == 0 { 1500 } else { 0 };
        let mut out = Vec::new();
        dev.emit_stream(&mut s, &mut out);
        assert_eq!(out[3], b'C');
        for f in frames(&out, &mut lexer) {
            assert_eq!(f.valid_count(), 2);
            counts.push(f.device_counter.unwrap());
        }
    }
    assert_eq!(counts, [240, 241, 242, 243, 244]);
    s.t_us = 1_030_000;
    let out = send(&mut dev, &mut s, b"P");
    assert_eq!(dev.stream_period(), None, "P ends continuous output");
    assert_eq!(out[3], b'P', "and answers with one frame");
    assert_eq!(out.len(), 2 * items.record_len());
    let mut none = Vec::new();
    dev.emit_stream(&mut s, &mut none);
    assert!(none.is_empty());
}

#[test]
fn ascii_continuous_output() {
    let mut dev = device(2);
    let mut s = sensors(2);
    send(&mut dev, &mut s, b"c\r");
    let mut out = Vec::new();
    dev.emit_stream(&mut s, &mut out);
    let text = String::from_utf8(out).unwrap();
    assert!(text.starts_with("01C ") && text.contains("\r\n02C "), "{text:?}");
}

#[test]
fn station_map_in_both_formats() {
    let mut dev = device(5);
    let mut s = sensors(5);
    assert_eq!(send(&mut dev, &mut s, b"\x150\r"), b"00U 001F 001F\r\n");
    assert_eq!(send(&mut dev, &mut s, b"F1\r\x150\r"), [b'L', b'Y', 0, 0x15, 0, 0, 4, 0, 0x1F, 0, 0x1F, 0]);
}

#[test]
fn who_am_i_is_ascii_in_any_format() {
    let mut dev = device(12);
    let mut s = sensors(12);
    for setup in [&b""[..], b"F1\r"] {
        let out = send(&mut dev, &mut s, &[setup, b"\x16\r"].concat());
        let text = String::from_utf8(out).unwrap();
        assert!(text.starts_with("0LIBERTY 240/16"), "{text:?}");
        assert!(text.ends_with("\r\n") && text.lines().count() >= 2);
    }
}

#[test]
fn reset_is_silent_then_factory() {
    let mut dev = LibertyDevice::new(LibertyDeviceConfig {
        sensors: 2,
        reset: Duration::from_millis(200),
        ..LibertyDeviceConfig::default()
    });
    let mut s = sensors(2);
    send(&mut dev, &mut s, b"F1\rO*,7\rU1\rC\r");
    assert!(dev.stream_period().is_some());
    // ^Y, and commands right behind it in the same write, which the device never hears.
    assert!(send(&mut dev, &mut s, b"\x19\rP").is_empty());
    assert_eq!(dev.stream_period(), None);
    assert!(dev.is_resetting(s.t_us));
    s.t_us += 100_000;
    assert!(send(&mut dev, &mut s, b"\x16\rP").is_empty(), "silent while resetting");
    s.t_us += 100_001;
    assert!(!dev.is_resetting(s.t_us));
    let out = send(&mut dev, &mut s, b"P");
    let text = String::from_utf8(out).unwrap();
    assert!(text.starts_with("01P "), "factory ASCII output: {text:?}");
    assert_eq!(text.matches("\r\n").count(), 2, "factory list 2,4,1");
    assert_eq!((dev.units(), dev.station_items(1)), (LibertyUnits::Inches, Some(ItemList::FACTORY)));
    assert_eq!(dev.hemisphere(2), Some(Vec3::X));
    // Frame count and timestamp start again at the end of the reset.
    let out = send(&mut dev, &mut s, b"F1\rO*,8,9\rP");
    let recs: Vec<Record> = out
        .chunks(16)
        .map(|c| decode_record(c, &ItemList::from_codes(&[8, 9]).unwrap(), LibertyUnits::Inches).unwrap())
        .collect();
    assert_eq!(recs.iter().map(|r| (r.timestamp_ms, r.frame_count)).collect::<Vec<_>>(), [(0, 0), (0, 0)]);
}

#[test]
fn q0_restarts_the_timestamp_only() {
    let mut dev = device(1);
    let mut s = sensors(1);
    send(&mut dev, &mut s, b"F1\rO*,8,9\r");
    let items = ItemList::from_codes(&[8, 9]).unwrap();
    let poll = |dev: &mut LibertyDevice, s: &mut FakeSensors| {
        let out = send(dev, s, b"P");
        let r = decode_record(&out, &items, LibertyUnits::Inches).unwrap();
        (r.timestamp_ms, r.frame_count)
    };
    s.t_us = 5_000_000;
    assert_eq!(poll(&mut dev, &mut s), (5000, 1200));
    send(&mut dev, &mut s, b"Q0\r");
    s.t_us = 5_250_000;
    assert_eq!(poll(&mut dev, &mut s), (250, 1260));
}

#[test]
fn hemisphere_mirrors_positions_through_the_source() {
    let mut dev = device(3);
    let mut s = sensors(3);
    let src = dev.source();
    let items = ItemList::from_codes(&[2]).unwrap();
    // Upward hemisphere for all, then station 2 back to down.
    let out = send(&mut dev, &mut s, b"F1\rO*,2\rH*,0,0,-1\rH2,0,0,2\rP");
    let mut lexer = LibertyLexer::new(StationSet::first(3), &items, LibertyUnits::Inches);
    let f = frames(&out, &mut lexer)[0];
    for (i, sample) in f.samples().iter().enumerate() {
        let rel = world_pose(i).pos - src;
        let want = if i == 1 { rel } else { -rel };
        assert!((sample.pose.pos - want).length() < 1e-5, "sensor {i}: {:?} vs {want:?}", sample.pose.pos);
    }
    assert_eq!(dev.hemisphere(2), Some(Vec3::Z), "stored normalized");
    // A zero vector is no hemisphere: ignored.
    send(&mut dev, &mut s, b"H*,0,0,0\r");
    assert_eq!(dev.hemisphere(2), Some(Vec3::Z));
}

#[test]
fn per_station_output_lists() {
    let mut dev = device(3);
    let mut s = sensors(3);
    let out = send(&mut dev, &mut s, b"F1\rO*,2,4,9\rO2,7,9\rP");
    assert_eq!(out.len(), 36 + (8 + 16 + 4) + 36);
    let mut lexer = LibertyLexer::new(StationSet::first(3), &ItemList::DAEMON, LibertyUnits::Inches);
    lexer.set_station_items(2, &ItemList::from_codes(&[7, 9]).unwrap());
    let f = frames(&out, &mut lexer)[0];
    assert_eq!(f.valid_count(), 3);
    assert!(rot_close(f.samples()[1].pose.rot, world_pose(1).rot, 1e-5));
    assert_eq!(f.samples()[1].pose.pos, Vec3::ZERO, "no position item for station 2");
}

#[test]
fn commands_split_anywhere_in_lower_case() {
    let mut dev = device(2);
    let mut s = sensors(2);
    let mut out = Vec::new();
    for &b in b"\r\nf1\r\no*,2,4,9\r\nu1\r\nh*,0,0,1\r\nx0,1,0,0\ry0.5,0.2,0.8,0.9\rzz\rp" {
        dev.on_input(&[b], &mut s, &mut out);
    }
    assert_eq!(dev.filters(), (Filter::OFF, Filter { sensitivity: 0.5, low: 0.2, high: 0.8, max_rate: 0.9 }));
    assert_eq!(dev.units(), LibertyUnits::Centimetres);
    let mut lexer = LibertyLexer::new(StationSet::first(2), &ItemList::DAEMON, LibertyUnits::Centimetres);
    let f = frames(&out, &mut lexer);
    assert_eq!(f.len(), 1);
    assert!((f[0].samples()[0].pose.pos - (world_pose(0).pos - dev.source())).length() < 1e-5);
}

#[test]
fn garbage_input_never_disturbs_the_device() {
    let mut dev = device(2);
    let mut s = sensors(2);
    let noise: Vec<u8> = (0..5000u32).map(|i| (i.wrapping_mul(2_654_435_761) >> 13) as u8).collect();
    let mut out = Vec::new();
    // Without ^Y in it (a reset is a legitimate command), garbage changes nothing lasting:
    // after CR the device still answers P.
    let noise: Vec<u8> = noise.into_iter().filter(|&b| b != 0x19).collect();
    dev.on_input(&noise, &mut s, &mut out);
    out.clear();
    send(&mut dev, &mut s, b"\rF1\rO*,2,4,9\r");
    dev.on_input(b"P", &mut s, &mut out);
    assert_eq!(out.len(), 72);
}
