//! Tests of the Liberty codec, commands, lexer and session arithmetic. The start-up
//! dialogue against the emulated device over a pty is tested in the simulator crate
//! (`buyofu_sim::liberty`), where both ends are available.

use super::command::{CTRL_U, CTRL_V, CTRL_Y, LINE_MAX};
use super::*;
use crate::frame::{Frame, Pose, Sample};
use crate::tracker::{Lexer, Mode};
use crate::units::{self, quat_from_euler_deg};
use glam::{Quat, Vec3};
use proptest::prelude::*;

fn pose(x: f32, y: f32, z: f32, az: f32, el: f32, roll: f32) -> Pose {
    Pose { pos: Vec3::new(x, y, z), rot: quat_from_euler_deg(az, el, roll) }
}

fn list(codes: &[u8]) -> ItemList {
    ItemList::from_codes(codes).unwrap()
}

fn encoded(rec: &Record, items: &ItemList, units: LibertyUnits) -> Vec<u8> {
    let mut out = Vec::new();
    encode_record(rec, items, units, &mut out);
    out
}

fn rot_close(a: Quat, b: Quat, tol: f32) -> bool {
    (a - b).length().min((a + b).length()) <= tol
}

fn f32_at(bytes: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap())
}

fn push_all(lexer: &mut LibertyLexer, bytes: &[u8]) -> Vec<Frame> {
    let mut frames: Vec<Frame> = bytes.iter().filter_map(|&b| lexer.push(b)).collect();
    while let Some(f) = lexer.finish_frame() {
        frames.push(f);
    }
    frames
}

// ---------------------------------------------------------------------------------------
// Items, lists, stations
// ---------------------------------------------------------------------------------------

#[test]
fn item_codes_and_sizes() {
    let sizes: Vec<(u8, usize)> = Item::ALL.iter().map(|i| (i.code(), i.size())).collect();
    assert_eq!(sizes, [(0, 1), (1, 2), (2, 12), (3, 12), (4, 12), (5, 12), (6, 36), (7, 16), (8, 4), (9, 4), (11, 4)]);
    assert_eq!(Item::from_code(10), None);
    assert_eq!(Item::from_code(12), None);
    for i in Item::ALL {
        assert_eq!(Item::from_code(i.code()), Some(i));
    }
}

#[test]
fn preambles_are_read_back_exactly() {
    for a in 0..=255u8 {
        for b in 0..=255u8 {
            let want = Preamble::ALL.iter().copied().find(|p| p.bytes() == [a, b]);
            assert_eq!(Preamble::from_bytes(a, b), want, "{a:#04x} {b:#04x}");
        }
    }
}

#[test]
fn kept_payload_lengths_are_the_sums() {
    for codes in [&[2u8, 4, 9][..], &[2, 4, 1], &[0], &[6, 7, 8, 11, 3, 5], &[1; 32]] {
        let l = list(codes);
        assert_eq!(l.payload_len(), l.items().iter().map(|i| i.size()).sum::<usize>(), "{codes:?}");
    }
    assert_eq!(ItemList::DAEMON.payload_len(), 28);
    assert_eq!(ItemList::FACTORY.payload_len(), 26);
}

#[test]
fn bytes_per_station_matches_the_spec() {
    assert_eq!(bytes_per_station(&[2, 4, 1]), 34, "factory list");
    assert_eq!(bytes_per_station(&[2, 4]), 32, "leanest useful list");
    assert_eq!(bytes_per_station(&[2, 4, 9]), 36, "daemon list");
    assert_eq!(bytes_per_station(&[8, 9, 11, 3, 7]), 8 + 4 + 4 + 4 + 12 + 16);
    assert_eq!(bytes_per_station(&[6, 0]), 8 + 36 + 1);
    assert_eq!(bytes_per_station(&[10]), 8, "unknown codes count nothing");
    assert_eq!(ItemList::FACTORY.record_len(), 34);
    assert_eq!(ItemList::DAEMON.record_len(), 36);
    assert_eq!(ItemList::default(), ItemList::DAEMON);
}

#[test]
fn item_list_limits() {
    assert_eq!(ItemList::from_codes(&[]), Err(LibertyError::EmptyItemList));
    assert_eq!(ItemList::from_codes(&[2, 10]), Err(LibertyError::UnknownItem(10)));
    assert_eq!(ItemList::from_codes(&[2; MAX_ITEMS + 1]), Err(LibertyError::TooManyItems(MAX_ITEMS + 1)));
    let l = list(&[8, 9, 11, 3, 7]);
    assert_eq!(l.to_string(), "8,9,11,3,7");
    assert_eq!(l.codes().collect::<Vec<_>>(), [8, 9, 11, 3, 7]);
    assert!(l.contains(Item::Quaternion) && !l.contains(Item::Euler));
    assert_eq!(ItemList::from_codes(&[2; MAX_ITEMS]).unwrap().payload_len(), 12 * MAX_ITEMS);
}

#[test]
fn station_sets() {
    let s = StationSet::from_stations(&[9, 2, 5]).unwrap();
    assert_eq!(s.iter().collect::<Vec<_>>(), [2, 5, 9]);
    assert_eq!((s.index_of(2), s.index_of(5), s.index_of(9), s.index_of(3)), (Some(0), Some(1), Some(2), None));
    assert_eq!(s.last(), Some(9));
    assert_eq!(s.len(), 3);
    assert_eq!(s.to_string(), "2, 5, 9");
    assert_eq!(StationSet::first(4).bits(), 0b1111);
    assert_eq!(StationSet::first(16).bits(), 0xFFFF);
    assert_eq!(StationSet::first(40).last(), Some(16));
    assert_eq!(StationSet::EMPTY.last(), None);
    assert_eq!(StationSet::EMPTY.to_string(), "none");
    assert_eq!(StationSet::from_stations(&[0]), Err(LibertyError::BadStation(0)));
    assert_eq!(StationSet::from_stations(&[17]), Err(LibertyError::BadStation(17)));
    assert!(!s.contains(0) && !s.contains(17));
    assert_eq!(StationSet::from_bits(0x8000).index_of(16), Some(0));
}

#[test]
fn station_map_bytes() {
    let map = StationMap { detected: StationSet::from_bits(0x001F), active: StationSet::from_bits(0x000F) };
    let mut out = Vec::new();
    encode_station_map(&map, &mut out);
    assert_eq!(out, [b'L', b'Y', 0, 0x15, 0, 0, 4, 0, 0x1F, 0, 0x0F, 0]);
    assert_eq!(decode_station_map(&out), Ok(map));
    assert!(decode_station_map(&out[..11]).is_err());
    let mut pa = out.clone();
    pa[..2].copy_from_slice(b"PA");
    assert_eq!(decode_station_map(&pa), Ok(map));
    let mut err = out.clone();
    err[4] = 3;
    assert_eq!(decode_station_map(&err), Err(RecordError::DeviceError(3)));
    let mut ascii = Vec::new();
    encode_ascii_station_map(&map, &mut ascii);
    assert_eq!(ascii, b"00U 001F 000F\r\n");
}

// ---------------------------------------------------------------------------------------
// Binary records
// ---------------------------------------------------------------------------------------

#[test]
fn record_bytes_are_exact() {
    // Position (1, 2, 3) in, azimuth 90°: the factory list, inches.
    let p = Pose { pos: Vec3::new(1.0, 2.0, 3.0) * units::INCH, rot: quat_from_euler_deg(90.0, 0.0, 0.0) };
    let rec = Record { station: 3, command: b'P', ..Record::new(3, b'P', p) };
    let bytes = encoded(&rec, &ItemList::FACTORY, LibertyUnits::Inches);
    assert_eq!(bytes.len(), 34);
    assert_eq!(&bytes[..8], &[b'L', b'Y', 3, b'P', 0, 0, 26, 0]);
    for (k, want) in [1.0f32, 2.0, 3.0, 90.0, 0.0, 0.0].iter().enumerate() {
        assert!((f32_at(&bytes, 8 + 4 * k) - want).abs() < 1e-4, "float {k}");
    }
    assert_eq!(&bytes[32..], b"\r\n");
    let back = decode_record(&bytes, &ItemList::FACTORY, LibertyUnits::Inches).unwrap();
    assert_eq!((back.station, back.command, back.error), (3, b'P', 0));
    assert!((back.pose.pos - p.pos).length() < 1e-6);
    assert!(rot_close(back.pose.rot, p.rot, 1e-5));
}

#[test]
fn centimetres_and_inches_both_decode_to_metres() {
    let p = pose(0.5, -1.25, 0.75, 10.0, 20.0, 30.0);
    for (units, scale) in [(LibertyUnits::Inches, 1.0 / 0.0254), (LibertyUnits::Centimetres, 100.0)] {
        let bytes = encoded(&Record::new(1, b'C', p), &list(&[2]), units);
        assert!((f32_at(&bytes, 8) - 0.5 * scale).abs() < 1e-3, "{units:?}");
        let back = decode_record(&bytes, &list(&[2]), units).unwrap();
        assert!((back.pose.pos - p.pos).length() < 1e-6, "{units:?}");
        assert_eq!(back.pose.rot, Quat::IDENTITY, "no orientation item");
    }
}

/// Rz(az)·Ry(el)·Rx(roll) built from axis rotations, independently of units.rs.
fn zyx(az: f32, el: f32, roll: f32) -> Quat {
    Quat::from_axis_angle(Vec3::Z, az.to_radians())
        * Quat::from_axis_angle(Vec3::Y, el.to_radians())
        * Quat::from_axis_angle(Vec3::X, roll.to_radians())
}

#[test]
fn euler_quaternion_and_direction_cosines_agree() {
    // One pose, all three orientation items in one record: decode each on its own and
    // compare with the rotation built by hand from the stated convention.
    for (az, el, roll) in [(30.0, 20.0, 10.0), (-120.0, -45.0, 170.0), (90.0, 0.0, 0.0), (5.0, 80.0, -60.0)] {
        let truth = zyx(az, el, roll);
        let rec = Record::new(1, b'P', Pose { pos: Vec3::ZERO, rot: truth });
        let items = list(&[4, 6, 7]);
        let bytes = encoded(&rec, &items, LibertyUnits::Inches);
        let e = [f32_at(&bytes, 8), f32_at(&bytes, 12), f32_at(&bytes, 16)];
        assert!((e[0] - az).abs() < 1e-3 && (e[1] - el).abs() < 1e-3 && (e[2] - roll).abs() < 1e-3, "{e:?}");
        let dc: Vec<f32> = (0..9).map(|k| f32_at(&bytes, 20 + 4 * k)).collect();
        let q = [f32_at(&bytes, 56), f32_at(&bytes, 60), f32_at(&bytes, 64), f32_at(&bytes, 68)];
        let from_q = Quat::from_xyzw(q[1], q[2], q[3], q[0]);
        assert!(rot_close(from_q, truth, 1e-5), "quaternion is w x y z of Rz·Ry·Rx");
        // Columns of the row-major matrix are the sensor axes in tracker coordinates.
        for (c, axis) in [Vec3::X, Vec3::Y, Vec3::Z].into_iter().enumerate() {
            let col = Vec3::new(dc[c], dc[3 + c], dc[6 + c]);
            assert!((col - truth * axis).length() < 1e-5, "column {c}");
        }
        // Decoding each item alone gives the same rotation.
        for codes in [[4u8], [6], [7]] {
            let one = encoded(&rec, &list(&codes), LibertyUnits::Inches);
            let back = decode_record(&one, &list(&codes), LibertyUnits::Inches).unwrap();
            assert!(rot_close(back.pose.rot, truth, 1e-4), "item {codes:?} at {az},{el},{roll}");
        }
    }
}

#[test]
fn azimuth_90_direction_cosines_pinned() {
    let rec = Record::new(1, b'P', pose(0.0, 0.0, 0.0, 90.0, 0.0, 0.0));
    let bytes = encoded(&rec, &list(&[6]), LibertyUnits::Inches);
    let dc: Vec<f32> = (0..9).map(|k| f32_at(&bytes, 8 + 4 * k)).collect();
    let want = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
    for k in 0..9 {
        assert!((dc[k] - want[k]).abs() < 1e-6, "{dc:?}");
    }
}

#[test]
fn quaternion_preferred_over_euler() {
    // Craft a record whose Euler angles and quaternion disagree: the quaternion wins,
    // whatever the order in the list.
    for codes in [[4u8, 7], [7, 4]] {
        let items = list(&codes);
        let mut bytes =
            encoded(&Record::new(1, b'P', pose(0.0, 0.0, 0.0, 40.0, 0.0, 0.0)), &items, LibertyUnits::Inches);
        let e_at = 8 + if codes[0] == 4 { 0 } else { 16 };
        bytes[e_at..e_at + 4].copy_from_slice(&(-10.0f32).to_le_bytes());
        let back = decode_record(&bytes, &items, LibertyUnits::Inches).unwrap();
        assert!(rot_close(back.pose.rot, quat_from_euler_deg(40.0, 0.0, 0.0), 1e-5), "{codes:?}");
    }
}

#[test]
fn other_items_round_trip() {
    let mut rec = Record::new(16, b'C', pose(0.1, 0.2, 0.3, 1.0, 2.0, 3.0));
    rec.timestamp_ms = 0xDEAD_BEEF;
    rec.frame_count = 123_456;
    rec.distortion = -7;
    rec.preamble = Preamble::Latus;
    let items = list(&[8, 9, 11, 3, 7]);
    let bytes = encoded(&rec, &items, LibertyUnits::Centimetres);
    assert_eq!(&bytes[..2], b"LU");
    assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]) as usize, items.payload_len());
    let back = decode_record(&bytes, &items, LibertyUnits::Centimetres).unwrap();
    assert_eq!((back.timestamp_ms, back.frame_count, back.distortion), (0xDEAD_BEEF, 123_456, -7));
    assert_eq!(back.preamble, Preamble::Latus);
}

#[test]
fn size_field_is_checked_only_when_sane() {
    let items = ItemList::DAEMON;
    let good = encoded(&Record::new(1, b'P', Pose::IDENTITY), &items, LibertyUnits::Inches);
    let with_size = |size: u16| {
        let mut b = good.clone();
        b[6..8].copy_from_slice(&size.to_le_bytes());
        decode_record(&b, &items, LibertyUnits::Inches)
    };
    assert!(with_size(28).is_ok());
    assert!(with_size(0).is_ok(), "0: firmware that does not fill it");
    assert!(with_size(0xFFFF).is_ok(), "impossible: ignored");
    assert_eq!(with_size(30), Err(RecordError::SizeMismatch { field: 30, expected: 28 }));
}

#[test]
fn error_codes_and_separators() {
    let items = list(&[0, 2, 1]);
    let good = encoded(&Record::new(2, b'P', Pose::IDENTITY), &items, LibertyUnits::Inches);
    let patched = |at: usize, v: u8| {
        let mut b = good.clone();
        b[at] = v;
        decode_record(&b, &items, LibertyUnits::Inches)
    };
    assert!(patched(4, b' ').is_ok(), "a space is no error");
    assert_eq!(patched(4, 5), Err(RecordError::DeviceError(5)));
    assert!(!RecordError::DeviceError(5).is_misframe());
    assert_eq!(patched(8, b'x'), Err(RecordError::BadSeparator { item: 0 }));
    assert_eq!(patched(21, b'\n'), Err(RecordError::BadSeparator { item: 1 }));
    assert_eq!(patched(2, 0), Err(RecordError::BadHeader));
    assert_eq!(patched(2, 17), Err(RecordError::BadHeader));
    assert_eq!(patched(3, b'X'), Err(RecordError::BadHeader));
    assert_eq!(decode_record(&good[..20], &items, LibertyUnits::Inches), Err(RecordError::Short { need: 23, got: 20 }));
    let mut nan = good.clone();
    nan[9..13].copy_from_slice(&f32::NAN.to_le_bytes());
    assert_eq!(decode_record(&nan, &items, LibertyUnits::Inches), Err(RecordError::NotFinite { item: 2 }));
    let mut far = good.clone();
    far[9..13].copy_from_slice(&1e9f32.to_le_bytes());
    assert!(matches!(decode_record(&far, &items, LibertyUnits::Inches), Err(RecordError::Implausible { item: 2, .. })));
}

#[test]
fn implausible_orientations_are_rejected() {
    let q_items = list(&[7]);
    let mut b = encoded(&Record::new(1, b'P', Pose::IDENTITY), &q_items, LibertyUnits::Inches);
    b[8..12].copy_from_slice(&3.0f32.to_le_bytes());
    assert!(matches!(decode_record(&b, &q_items, LibertyUnits::Inches), Err(RecordError::Implausible { item: 7, .. })));
    let d_items = list(&[6]);
    let mut b = encoded(&Record::new(1, b'P', Pose::IDENTITY), &d_items, LibertyUnits::Inches);
    b[8..12].copy_from_slice(&(-1.0f32).to_le_bytes()); // a reflection, not a rotation
    assert!(matches!(decode_record(&b, &d_items, LibertyUnits::Inches), Err(RecordError::Implausible { item: 6, .. })));
    let e_items = list(&[4]);
    let mut b = encoded(&Record::new(1, b'P', Pose::IDENTITY), &e_items, LibertyUnits::Inches);
    b[8..12].copy_from_slice(&4000.0f32.to_le_bytes());
    assert!(matches!(decode_record(&b, &e_items, LibertyUnits::Inches), Err(RecordError::Implausible { item: 4, .. })));
}

#[test]
fn ascii_records() {
    let mut rec = Record::new(2, b'P', pose(0.254, -0.0254, 1.0, 45.0, -30.0, 120.0));
    rec.frame_count = 77;
    let mut out = Vec::new();
    encode_ascii_record(&rec, &ItemList::FACTORY, LibertyUnits::Inches, &mut out);
    let text = String::from_utf8(out.clone()).unwrap();
    assert!(text.starts_with("02P "), "{text:?}");
    assert!(text.ends_with("\r\n"));
    assert!(text.contains("  10.000   -1.000") && text.contains("  45.000  -30.000  120.000"), "{text:?}");
    let back = decode_ascii_record(&out, &ItemList::FACTORY, LibertyUnits::Inches).unwrap();
    assert!((back.pose.pos - rec.pose.pos).length() < 1e-4);
    assert!(rot_close(back.pose.rot, rec.pose.rot, 1e-4));
    let all = list(&[0, 3, 5, 6, 7, 8, 9, 11, 1]);
    let mut out = Vec::new();
    encode_ascii_record(&rec, &all, LibertyUnits::Centimetres, &mut out);
    let text = String::from_utf8(out.clone()).unwrap();
    assert!(text.contains(" 2.540000E+01 -2.540000E+00  1.000000E+02"), "{text:?}");
    let back = decode_ascii_record(&out, &all, LibertyUnits::Centimetres).unwrap();
    assert_eq!(back.frame_count, 77);
    assert!((back.pose.pos - rec.pose.pos).length() < 1e-5);
    assert!(rot_close(back.pose.rot, rec.pose.rot, 1e-3));
    assert!(decode_ascii_record(b"02P  1 2", &ItemList::FACTORY, LibertyUnits::Inches).is_err());
    assert!(decode_ascii_record("0\u{8f3d}P 1".as_bytes(), &ItemList::FACTORY, LibertyUnits::Inches).is_err());
    assert!(decode_ascii_record(b"02P*  1 2 3 4 5 6\r\n", &ItemList::FACTORY, LibertyUnits::Inches).is_err());
}

// ---------------------------------------------------------------------------------------
// Property tests: codec
// ---------------------------------------------------------------------------------------

fn arb_item() -> impl Strategy<Value = Item> {
    prop::sample::select(Item::ALL.to_vec())
}

fn arb_items(max: usize) -> impl Strategy<Value = ItemList> {
    prop::collection::vec(arb_item(), 1..=max).prop_map(|v| ItemList::new(&v).unwrap())
}

fn arb_rot() -> impl Strategy<Value = Quat> {
    prop::array::uniform4(-1.0f32..1.0)
        .prop_filter("non-degenerate", |v| v.iter().map(|c| c * c).sum::<f32>() > 0.01)
        .prop_map(|v| Quat::from_xyzw(v[0], v[1], v[2], v[3]).normalize())
}

fn arb_pose() -> impl Strategy<Value = Pose> {
    (prop::array::uniform3(-3.0f32..3.0), arb_rot()).prop_map(|(p, rot)| Pose { pos: Vec3::from(p), rot })
}

fn arb_units() -> impl Strategy<Value = LibertyUnits> {
    prop::sample::select(vec![LibertyUnits::Inches, LibertyUnits::Centimetres])
}

fn arb_record() -> impl Strategy<Value = Record> {
    (
        prop::sample::select(Preamble::ALL.to_vec()),
        1u8..=16,
        prop::sample::select(vec![b'C', b'P']),
        prop::sample::select(vec![0u8, b' ']),
        arb_pose(),
        any::<u32>(),
        any::<u32>(),
        any::<i32>(),
    )
        .prop_map(|(preamble, station, command, error, pose, timestamp_ms, frame_count, distortion)| Record {
            preamble,
            station,
            command,
            error,
            pose,
            timestamp_ms,
            frame_count,
            distortion,
        })
}

fn check_round_trip(rec: &Record, items: &ItemList, units: LibertyUnits) -> Result<(), TestCaseError> {
    let bytes = encoded(rec, items, units);
    prop_assert_eq!(bytes.len(), items.record_len());
    prop_assert_eq!(u16::from_le_bytes([bytes[6], bytes[7]]) as usize, items.payload_len());
    let back = decode_record(&bytes, items, units).map_err(|e| TestCaseError::fail(e.to_string()))?;
    prop_assert_eq!(
        (back.preamble, back.station, back.command, back.error),
        (rec.preamble, rec.station, rec.command, rec.error)
    );
    let has = |i: Item| items.contains(i);
    if has(Item::Position) || has(Item::PositionExt) {
        prop_assert!((back.pose.pos - rec.pose.pos).length() < 1e-5, "{:?} vs {:?}", back.pose.pos, rec.pose.pos);
    } else {
        prop_assert_eq!(back.pose.pos, Vec3::ZERO);
    }
    let tol = if has(Item::Quaternion) || has(Item::DirectionCosines) { 1e-5 } else { 2e-3 };
    if has(Item::Quaternion) || has(Item::DirectionCosines) || has(Item::Euler) || has(Item::EulerExt) {
        prop_assert!(rot_close(back.pose.rot, rec.pose.rot, tol), "{:?} vs {:?}", back.pose.rot, rec.pose.rot);
    } else {
        prop_assert_eq!(back.pose.rot, Quat::IDENTITY);
    }
    prop_assert_eq!(back.timestamp_ms, if has(Item::Timestamp) { rec.timestamp_ms } else { 0 });
    prop_assert_eq!(back.frame_count, if has(Item::FrameCount) { rec.frame_count } else { 0 });
    prop_assert_eq!(back.distortion, if has(Item::Distortion) { rec.distortion } else { 0 });
    Ok(())
}

proptest! {
    #[test]
    fn every_item_round_trips(rec in arb_record(), item in arb_item(), units in arb_units()) {
        check_round_trip(&rec, &ItemList::new(&[item]).unwrap(), units)?;
    }

    #[test]
    fn random_item_lists_round_trip(rec in arb_record(), items in arb_items(12), units in arb_units()) {
        check_round_trip(&rec, &items, units)?;
    }

    #[test]
    fn euler_and_quaternion_of_one_pose_agree(rot in arb_rot()) {
        // The Euler item and the quaternion item of one record, each decoded alone.
        let rec = Record::new(1, b'P', Pose { pos: Vec3::ZERO, rot });
        let bytes = encoded(&rec, &list(&[4, 7]), LibertyUnits::Inches);
        let e = [f32_at(&bytes, 8), f32_at(&bytes, 12), f32_at(&bytes, 16)];
        let q = Quat::from_xyzw(f32_at(&bytes, 24), f32_at(&bytes, 28), f32_at(&bytes, 32), f32_at(&bytes, 20));
        prop_assert!(rot_close(zyx(e[0], e[1], e[2]), q, 2e-3));
        prop_assert!(e[0].abs() <= 180.01 && e[1].abs() <= 90.01 && e[2].abs() <= 180.01);
    }

    #[test]
    fn ascii_round_trip(rec in arb_record(), units in arb_units()) {
        let items = list(&[2, 7, 9, 1]);
        let rec = Record { error: 0, ..rec };
        let mut out = Vec::new();
        encode_ascii_record(&rec, &items, units, &mut out);
        let back = decode_ascii_record(&out, &items, units).map_err(|e| TestCaseError::fail(e.to_string()))?;
        prop_assert_eq!((back.station, back.command, back.frame_count), (rec.station, rec.command, rec.frame_count));
        prop_assert!((back.pose.pos - rec.pose.pos).length() < 0.0254 * 0.001);
        prop_assert!(rot_close(back.pose.rot, rec.pose.rot, 2e-4));
    }

    #[test]
    fn decoder_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..200), items in arb_items(8), units in arb_units()) {
        let _ = decode_record(&bytes, &items, units);
        let _ = decode_ascii_record(&bytes, &items, units);
        let _ = decode_station_map(&bytes);
    }
}

// ---------------------------------------------------------------------------------------
// Commands
// ---------------------------------------------------------------------------------------

#[test]
fn command_bytes() {
    let cases: Vec<(Command, &[u8])> = vec![
        (Command::Format(OutputFormat::Ascii), b"F0\r"),
        (Command::Format(OutputFormat::Binary), b"F1\r"),
        (Command::Continuous, b"C\r"),
        (Command::Single, b"P"),
        (Command::Units(LibertyUnits::Centimetres), b"U1\r"),
        (Command::OutputList { station: StationSel::All, items: ItemList::DAEMON }, b"O*,2,4,9\r"),
        (Command::OutputList { station: StationSel::One(12), items: list(&[8, 9, 11, 3, 7]) }, b"O12,8,9,11,3,7\r"),
        (Command::Hemisphere { station: StationSel::All, vector: [0.0, 0.0, 1.0] }, b"H*,0,0,1\r"),
        (Command::Hemisphere { station: StationSel::One(2), vector: [-0.5, 1.25, 0.0] }, b"H2,-0.5,1.25,0\r"),
        (Command::PositionFilter(Filter::OFF), b"X0,1,0,0\r"),
        (Command::AttitudeFilter(Filter::FACTORY), b"Y0.2,0.2,0.8,0.95\r"),
        (Command::ResetTimestamp, b"Q0\r"),
        (Command::WhoAmI, &[CTRL_V, b'\r']),
        (Command::StationMap, &[CTRL_U, b'0', b'\r']),
        (Command::Reset, &[CTRL_Y, b'\r']),
    ];
    for (cmd, bytes) in cases {
        assert_eq!(cmd.encode(), bytes, "{cmd:?}");
        let mut p = CommandParser::new();
        let got: Vec<Command> = bytes.iter().filter_map(|&b| p.push(b)).collect();
        assert_eq!(got, [cmd]);
    }
}

#[test]
fn commands_are_case_insensitive_and_lenient_about_blanks() {
    let parse = |s: &str| Command::parse_line(s.as_bytes());
    assert_eq!(parse("f1"), Some(Command::Format(OutputFormat::Binary)));
    assert_eq!(parse("o*, 2 ,4,1"), Some(Command::OutputList { station: StationSel::All, items: ItemList::FACTORY }));
    assert_eq!(parse("h3,1,0,0 "), Some(Command::Hemisphere { station: StationSel::One(3), vector: [1.0, 0.0, 0.0] }));
    assert_eq!(parse("q"), Some(Command::ResetTimestamp));
    assert_eq!(parse("c"), Some(Command::Continuous));
    assert_eq!(parse("x0,1,0,0"), Some(Command::PositionFilter(Filter::OFF)));
    assert_eq!(parse("\u{15} 0"), Some(Command::StationMap));
    for bad in [
        "",
        "F2",
        "U3",
        "O*",
        "O0,2",
        "O17,2",
        "O*,10",
        "O*,2,,4",
        "H*,1,0",
        "H*,1,0,0,0",
        "H*,nan,0,0",
        "X1,2,3",
        "C1",
        "Q1",
        "\u{15}",
        "\u{16}x",
        "Z",
        "O*,2,4,1x",
        "é",
    ] {
        assert_eq!(parse(bad), None, "{bad:?}");
    }
}

#[test]
fn parser_handles_p_without_cr_and_garbage() {
    let mut p = CommandParser::new();
    let feed = |p: &mut CommandParser, s: &[u8]| s.iter().filter_map(|&b| p.push(b)).collect::<Vec<_>>();
    // The host's typical opening: CR, F0 CR, P (no CR), then ^V CR.
    assert_eq!(
        feed(&mut p, b"\rF0\rP\x16\r"),
        [Command::Format(OutputFormat::Ascii), Command::Single, Command::WhoAmI]
    );
    assert_eq!(feed(&mut p, b"pppP"), [Command::Single; 4]);
    assert_eq!(feed(&mut p, b"C\r\nP"), [Command::Continuous, Command::Single], "CR LF line ends work");
    // A garbage line is dropped at its CR, and counted; 'P' inside a line is not a poll.
    assert_eq!(feed(&mut p, b"zzPz\rP"), [Command::Single]);
    assert_eq!(p.rejected(), 1);
    // An overlong line is rejected whole.
    let mut long = vec![b'O'; LINE_MAX + 10];
    long.push(b'\r');
    assert_eq!(feed(&mut p, &long), []);
    assert_eq!(p.rejected(), 2);
    assert_eq!(feed(&mut p, b"U1\r"), [Command::Units(LibertyUnits::Centimetres)]);
}

fn arb_station_sel() -> impl Strategy<Value = StationSel> {
    prop_oneof![Just(StationSel::All), (1u8..=16).prop_map(StationSel::One)]
}

fn arb_filter() -> impl Strategy<Value = Filter> {
    prop::array::uniform4(-100.0f32..100.0).prop_map(|[sensitivity, low, high, max_rate]| Filter {
        sensitivity,
        low,
        high,
        max_rate,
    })
}

fn arb_command() -> impl Strategy<Value = Command> {
    prop_oneof![
        prop::sample::select(vec![OutputFormat::Ascii, OutputFormat::Binary]).prop_map(Command::Format),
        Just(Command::Continuous),
        Just(Command::Single),
        arb_units().prop_map(Command::Units),
        (arb_station_sel(), arb_items(MAX_ITEMS)).prop_map(|(station, items)| Command::OutputList { station, items }),
        (arb_station_sel(), prop::array::uniform3(-1e3f32..1e3))
            .prop_map(|(station, vector)| Command::Hemisphere { station, vector }),
        arb_filter().prop_map(Command::PositionFilter),
        arb_filter().prop_map(Command::AttitudeFilter),
        Just(Command::ResetTimestamp),
        Just(Command::WhoAmI),
        Just(Command::StationMap),
        Just(Command::Reset),
    ]
}

proptest! {
    #[test]
    fn command_round_trip(cmds in prop::collection::vec(arb_command(), 1..10), lower in any::<bool>()) {
        let mut bytes = Vec::new();
        for c in &cmds {
            c.encode_into(&mut bytes);
        }
        if lower {
            bytes.make_ascii_lowercase();
        }
        let mut p = CommandParser::new();
        let got: Vec<Command> = bytes.iter().filter_map(|&b| p.push(b)).collect();
        prop_assert_eq!(got, cmds);
        prop_assert_eq!(p.rejected(), 0);
    }

    #[test]
    fn command_parser_never_panics(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        let mut p = CommandParser::new();
        for b in bytes {
            let _ = p.push(b);
        }
        // A fresh line after CR still parses.
        p.push(b'\r');
        prop_assert_eq!(p.push(b'P'), Some(Command::Single));
    }
}

// ---------------------------------------------------------------------------------------
// Lexer
// ---------------------------------------------------------------------------------------

fn frame_bytes(stations: &[u8], items: &ItemList, units: LibertyUnits, count: u32, poses: &[Pose]) -> Vec<u8> {
    let mut out = Vec::new();
    for (k, &s) in stations.iter().enumerate() {
        let mut rec = Record::new(s, b'C', poses[k % poses.len()]);
        rec.frame_count = count;
        encode_record(&rec, items, units, &mut out);
    }
    out
}

fn sample_pose(i: usize) -> Pose {
    pose(0.1 * i as f32, -0.05 * i as f32, 0.3, 10.0 * i as f32, 5.0, -3.0 * i as f32)
}

#[test]
fn lexer_assembles_frames_in_station_order() {
    // Non-contiguous stations: sensor i is the i-th active station.
    let stations = [2u8, 5, 9];
    let set = StationSet::from_stations(&stations).unwrap();
    let poses: Vec<Pose> = (0..3).map(sample_pose).collect();
    let mut lx = LibertyLexer::new(set, &ItemList::DAEMON, LibertyUnits::Inches);
    let bytes = frame_bytes(&stations, &ItemList::DAEMON, LibertyUnits::Inches, 41, &poses);
    let mut frames = Vec::new();
    for (k, &b) in bytes.iter().enumerate() {
        if let Some(f) = lx.push(b) {
            assert_eq!(k, bytes.len() - 1, "the frame comes out with the last station's last byte");
            frames.push(f);
        }
    }
    assert_eq!(frames.len(), 1);
    let f = frames[0];
    assert_eq!(f.len(), 3);
    assert_eq!(f.device_counter, Some(41));
    assert!(f.received_ns > 0);
    for (i, s) in f.samples().iter().enumerate() {
        assert!(s.valid);
        assert!((s.pose.pos - poses[i].pos).length() < 1e-5, "sensor {i}");
    }
    assert_eq!(lx.stats().frames, 1);
    assert_eq!(lx.stats().discarded_bytes, 0);
    assert_eq!(lx.finish_frame(), None, "nothing in progress");
}

#[test]
fn a_lost_last_record_closes_early_or_on_finish() {
    let st = [1u8, 2, 3];
    let items = ItemList::FACTORY;
    let poses: Vec<Pose> = (0..3).map(sample_pose).collect();
    let mut lx = LibertyLexer::new(StationSet::first(3), &items, LibertyUnits::Inches);
    let first_two = frame_bytes(&st[..2], &items, LibertyUnits::Inches, 0, &poses);
    assert!(first_two.iter().all(|&b| lx.push(b).is_none()));
    // The next frame's station 1 closes the frame in progress.
    let next = frame_bytes(&st, &items, LibertyUnits::Inches, 0, &poses);
    let frames: Vec<Frame> = next.iter().filter_map(|&b| lx.push(b)).collect();
    assert_eq!(frames.len(), 2);
    assert_eq!(frames[0].samples().iter().map(|s| s.valid).collect::<Vec<_>>(), [true, true, false]);
    assert_eq!(frames[0].device_counter, None, "the factory list has no frame count");
    assert_eq!(frames[1].valid_count(), 3);
    // finish_frame flushes a partial frame, and drops a partial record.
    let partial = frame_bytes(&st[..1], &items, LibertyUnits::Inches, 0, &poses);
    partial.iter().for_each(|&b| assert!(lx.push(b).is_none()));
    let half = frame_bytes(&[2], &items, LibertyUnits::Inches, 0, &poses);
    half[..10].iter().for_each(|&b| assert!(lx.push(b).is_none()));
    let f = lx.finish_frame().unwrap();
    assert_eq!(f.samples().iter().map(|s| s.valid).collect::<Vec<_>>(), [true, false, false]);
    assert_eq!(lx.stats().discarded_bytes, 10);
    assert_eq!(lx.finish_frame(), None);
    assert_eq!(lx.stats().frames, 3);
}

#[test]
fn a_new_frame_count_closes_the_frame_in_progress() {
    // The last record of frame 7 and the first of frame 8 are lost: station 2 of frame 8
    // follows station 1 of frame 7, in ascending order, but its count says "new frame".
    let items = ItemList::DAEMON;
    let poses: Vec<Pose> = (0..3).map(sample_pose).collect();
    let f7 = frame_bytes(&[1, 2, 3], &items, LibertyUnits::Inches, 7, &poses);
    let f8 = frame_bytes(&[1, 2, 3], &items, LibertyUnits::Inches, 8, &poses);
    let rl = items.record_len();
    let mut bytes = f7[..rl].to_vec();
    bytes.extend_from_slice(&f8[rl..]);
    let mut lx = LibertyLexer::new(StationSet::first(3), &items, LibertyUnits::Inches);
    let frames = push_all(&mut lx, &bytes);
    let summary: Vec<_> =
        frames.iter().map(|f| (f.device_counter, f.samples().iter().map(|s| s.valid).collect::<Vec<_>>())).collect();
    assert_eq!(summary, [(Some(7), vec![true, false, false]), (Some(8), vec![false, true, true])]);
}

#[test]
fn rejected_records_leave_their_sample_invalid() {
    let items = ItemList::DAEMON;
    let poses: Vec<Pose> = (0..3).map(sample_pose).collect();
    let mut lx = LibertyLexer::new(StationSet::first(3), &items, LibertyUnits::Inches);
    let mut bytes = frame_bytes(&[1, 2, 3], &items, LibertyUnits::Inches, 9, &poses);
    let rl = items.record_len();
    bytes[rl + 4] = 7; // station 2 reports an error
    bytes[2 * rl + 4] = 1; // so does the last station: the frame must still come out at its end
    let frames: Vec<Frame> = bytes.iter().filter_map(|&b| lx.push(b)).collect();
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].samples().iter().map(|s| s.valid).collect::<Vec<_>>(), [true, false, false]);
    assert_eq!(frames[0].device_counter, Some(9));
    assert_eq!(lx.stats().rejected_records, 2);
    assert_eq!(lx.stats().discarded_bytes, 2 * rl as u64);
}

#[test]
fn records_of_inactive_stations_are_rejected() {
    let items = ItemList::DAEMON;
    let poses: Vec<Pose> = (0..4).map(sample_pose).collect();
    let mut lx = LibertyLexer::new(StationSet::from_stations(&[1, 3]).unwrap(), &items, LibertyUnits::Inches);
    let bytes = frame_bytes(&[1, 2, 3], &items, LibertyUnits::Inches, 0, &poses);
    let frames = push_all(&mut lx, &bytes);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].valid_count(), 2);
    assert!((frames[0].samples()[1].pose.pos - poses[2].pos).length() < 1e-5, "sensor 1 = station 3");
    assert_eq!(lx.stats().rejected_records, 1);
    assert_eq!(lx.stats().discarded_bytes, items.record_len() as u64);
}

#[test]
fn ascii_text_between_records_is_discarded_and_counted() {
    let items = ItemList::DAEMON;
    let poses: Vec<Pose> = (0..2).map(sample_pose).collect();
    let text = b"0LIBERTY 240/8 emulated\r\n  2 stations, 240 Hz\r\n01P   12.000 PA  LY LU L\r\n";
    let mut bytes = text.to_vec();
    bytes.extend(frame_bytes(&[1, 2], &items, LibertyUnits::Inches, 1, &poses));
    bytes.extend_from_slice(text);
    bytes.extend(frame_bytes(&[1, 2], &items, LibertyUnits::Inches, 2, &poses));
    let mut lx = LibertyLexer::new(StationSet::first(2), &items, LibertyUnits::Inches);
    let frames = push_all(&mut lx, &bytes);
    assert_eq!(
        frames.iter().map(|f| (f.valid_count(), f.device_counter)).collect::<Vec<_>>(),
        [(2, Some(1)), (2, Some(2))]
    );
    assert_eq!(lx.stats().discarded_bytes, 2 * text.len() as u64);
    assert_eq!(lx.stats().rejected_records, 0);
}

#[test]
fn other_products_and_per_station_lists() {
    let poses: Vec<Pose> = (0..2).map(sample_pose).collect();
    let mut lx = LibertyLexer::new(StationSet::first(2), &ItemList::FACTORY, LibertyUnits::Centimetres);
    let q = list(&[7, 9]);
    lx.set_station_items(2, &q);
    assert_eq!(lx.station_items(2), Some(&q));
    let mut bytes = Vec::new();
    let mut r1 = Record::new(1, b'P', poses[0]);
    r1.preamble = Preamble::Patriot;
    encode_record(&r1, &ItemList::FACTORY, LibertyUnits::Centimetres, &mut bytes);
    let mut r2 = Record::new(2, b'P', poses[1]);
    r2.preamble = Preamble::Latus;
    r2.frame_count = 5;
    encode_record(&r2, &q, LibertyUnits::Centimetres, &mut bytes);
    let frames = push_all(&mut lx, &bytes);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].valid_count(), 2);
    assert_eq!(frames[0].device_counter, Some(5), "from the first record that has a frame count");
    assert!(rot_close(frames[0].samples()[1].pose.rot, poses[1].rot, 1e-5));
}

#[test]
fn a_truncated_record_does_not_take_the_next_one_with_it() {
    // Station 1's record loses its last 6 bytes; the misframed candidate fails its
    // checks and the scan finds station 2's header inside it.
    let items = list(&[2, 7, 1]);
    let poses: Vec<Pose> = (0..2).map(sample_pose).collect();
    let full = frame_bytes(&[1, 2], &items, LibertyUnits::Inches, 0, &poses);
    let rl = items.record_len();
    let mut bytes = full[..rl - 6].to_vec();
    bytes.extend_from_slice(&full[rl..]);
    let mut lx = LibertyLexer::new(StationSet::first(2), &items, LibertyUnits::Inches);
    let frames = push_all(&mut lx, &bytes);
    assert_eq!(frames.len(), 1);
    assert_eq!(frames[0].samples().iter().map(|s| s.valid).collect::<Vec<_>>(), [false, true]);
    assert_eq!(lx.stats().rejected_records, 1);
    assert_eq!(lx.stats().discarded_bytes, (rl - 6) as u64);
}

#[test]
fn reset_discards_everything_in_progress() {
    let items = ItemList::DAEMON;
    let poses = [sample_pose(1)];
    let bytes = frame_bytes(&[1, 2], &items, LibertyUnits::Inches, 0, &poses);
    let mut lx = LibertyLexer::new(StationSet::first(2), &items, LibertyUnits::Inches);
    bytes[..items.record_len() + 5].iter().for_each(|&b| assert!(lx.push(b).is_none()));
    lx.reset();
    assert_eq!(lx.stats().discarded_bytes, 5);
    assert_eq!(lx.finish_frame(), None, "the partial frame went with the reset");
    assert_eq!(push_all(&mut lx, &bytes).len(), 1);
}

/// The sync pattern (preamble, station 1–16, C/P) at `i`.
fn sync_at(bytes: &[u8], i: usize) -> bool {
    bytes.len() >= i + 4 && record::is_record_start(&bytes[i..i + 4])
}

struct Stream {
    bytes: Vec<u8>,
    /// Per record: (frame, sensor index, start offset in `bytes`, touched, expected sample).
    records: Vec<(usize, usize, usize, bool, Sample)>,
    garbage: usize,
}

/// Frames of records with garbage inserted at `inserts` (position selector, bytes); a
/// selector picks a record and, with `inside`, an offset strictly inside it.
fn build_stream(
    n_st: usize,
    items: &ItemList,
    units: LibertyUnits,
    poses: &[Pose],
    n_frames: usize,
    inserts: &[(usize, usize, Vec<u8>)],
    inside: bool,
) -> Stream {
    let rl = items.record_len();
    let mut chunks: Vec<Vec<u8>> = Vec::new();
    let mut meta = Vec::new();
    for f in 0..n_frames {
        for s in 0..n_st {
            let k = f * n_st + s;
            let mut p = poses[k % poses.len()];
            // Every record distinct, so that the checks can tell them apart by value.
            p.pos.x += 0.0125 * k as f32;
            let mut rec = Record::new(s as u8 + 1, b'C', p);
            rec.frame_count = f as u32;
            let mut b = Vec::new();
            encode_record(&rec, items, units, &mut b);
            let sample = decode_record(&b, items, units).unwrap().sample();
            chunks.push(b);
            meta.push((f, s, sample));
        }
    }
    let n = chunks.len();
    // Garbage per record: before it (between records), or at an offset inside it.
    let mut before: Vec<Vec<u8>> = vec![Vec::new(); n + 1];
    let mut inner: Vec<Option<(usize, Vec<u8>)>> = vec![None; n];
    for (sel, off, g) in inserts {
        if inside && !g.is_empty() {
            let r = sel % n;
            if inner[r].is_none() {
                inner[r] = Some((1 + off % (rl - 1), g.clone()));
            }
        } else {
            before[sel % (n + 1)].extend_from_slice(g);
        }
    }
    let mut bytes = Vec::new();
    let mut records = Vec::new();
    let mut garbage = 0;
    for (r, chunk) in chunks.iter().enumerate() {
        bytes.extend_from_slice(&before[r]);
        garbage += before[r].len();
        let start = bytes.len();
        match &inner[r] {
            Some((at, g)) => {
                bytes.extend_from_slice(&chunk[..*at]);
                bytes.extend_from_slice(g);
                bytes.extend_from_slice(&chunk[*at..]);
            }
            None => bytes.extend_from_slice(chunk),
        }
        let (f, s, sample) = meta[r];
        records.push((f, s, start, inner[r].is_some(), sample));
    }
    bytes.extend_from_slice(&before[n]);
    garbage += before[n].len();
    Stream { bytes, records, garbage }
}

/// Whether the stream holds the sync pattern anywhere but at its records' starts: garbage
/// that itself looks like a header is the one thing no checksum-less protocol can tell.
fn has_false_sync(s: &Stream) -> bool {
    let starts: std::collections::HashSet<usize> = s.records.iter().map(|r| r.2).collect();
    (0..s.bytes.len()).any(|i| sync_at(&s.bytes, i) && !starts.contains(&i))
}

fn arb_stream_items() -> impl Strategy<Value = ItemList> {
    // Always a position, so that records are told apart by value.
    (prop::collection::vec(arb_item(), 0..5), any::<prop::sample::Index>()).prop_map(|(mut v, at)| {
        v.insert(at.index(v.len() + 1), Item::Position);
        ItemList::new(&v).unwrap()
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn lexer_never_panics(
        bytes in prop::collection::vec(
            prop_oneof![any::<u8>(), prop::sample::select(vec![b'L', b'Y', b'P', b'A', b'U', b'C', 0, 1, 2, 16, b' ', b'\r', b'\n'])],
            0..2000),
        n_st in 0usize..=16,
        items in arb_items(6),
        units in arb_units(),
    ) {
        let mut lx = LibertyLexer::new(StationSet::first(n_st), &items, units);
        let mut frames = 0u64;
        for (k, &b) in bytes.iter().enumerate() {
            if lx.push(b).is_some() {
                frames += 1;
            }
            if k % 97 == 0 && lx.finish_frame().is_some() {
                frames += 1;
            }
        }
        while lx.finish_frame().is_some() {
            frames += 1;
        }
        prop_assert_eq!(lx.stats().frames, frames);
        prop_assert!(lx.stats().discarded_bytes <= bytes.len() as u64);
    }

    #[test]
    fn garbage_between_records_loses_nothing(
        n_st in 1usize..=4,
        n_frames in 1usize..=5,
        items in arb_stream_items(),
        units in arb_units(),
        poses in prop::collection::vec(arb_pose(), 20),
        inserts in prop::collection::vec((any::<usize>(), any::<usize>(), prop::collection::vec(any::<u8>(), 0..24)), 0..6),
    ) {
        let s = build_stream(n_st, &items, units, &poses, n_frames, &inserts, false);
        prop_assume!(!has_false_sync(&s));
        let mut lx = LibertyLexer::new(StationSet::first(n_st), &items, units);
        let frames = push_all(&mut lx, &s.bytes);
        prop_assert_eq!(frames.len(), n_frames);
        for (f, s_idx, _, _, sample) in &s.records {
            prop_assert_eq!(frames[*f].samples()[*s_idx], *sample);
            prop_assert_eq!(frames[*f].device_counter, Some(*f as u32).filter(|_| items.contains(Item::FrameCount)));
        }
        prop_assert_eq!(lx.stats().discarded_bytes, s.garbage as u64);
        prop_assert_eq!(lx.stats().rejected_records, 0);
    }

    #[test]
    fn garbage_inside_records_loses_only_those(
        n_st in 1usize..=4,
        n_frames in 1usize..=5,
        items in arb_stream_items(),
        units in arb_units(),
        poses in prop::collection::vec(arb_pose(), 20),
        inserts in prop::collection::vec((any::<usize>(), any::<usize>(), prop::collection::vec(any::<u8>(), 1..24)), 0..6),
        between in prop::collection::vec((any::<usize>(), any::<usize>(), prop::collection::vec(any::<u8>(), 0..24)), 0..3),
    ) {
        let s = build_mixed(n_st, &items, units, &poses, n_frames, &inserts, &between);
        prop_assume!(!has_false_sync(&s));
        let touched = s.records.iter().filter(|r| r.3).count();
        let mut lx = LibertyLexer::new(StationSet::first(n_st), &items, units);
        let frames = push_all(&mut lx, &s.bytes);
        // Output samples in order, with their frame.
        let out: Vec<(usize, usize, Sample)> = frames
            .iter()
            .enumerate()
            .flat_map(|(j, f)| f.samples().iter().enumerate().filter(|(_, x)| x.valid).map(move |(i, x)| (j, i, *x)))
            .collect();
        let mut k = 0;
        let mut skipped = 0;
        let mut matched: Vec<(usize, usize)> = Vec::new(); // (input frame, output frame)
        for (f, s_idx, _, was_touched, sample) in &s.records {
            if *was_touched {
                continue;
            }
            loop {
                prop_assert!(k < out.len(), "untouched record of frame {} sensor {} lost", f, s_idx);
                let (j, i, x) = out[k];
                k += 1;
                if i == *s_idx && x == *sample {
                    matched.push((*f, j));
                    break;
                }
                skipped += 1;
            }
        }
        prop_assert!(skipped + (out.len() - k) <= touched, "{} extra samples from {} touched records", skipped + out.len() - k, touched);
        // Without a frame count a lost frame boundary (the last record of one frame and
        // the first of the next both touched) merges two partial frames, and nothing can
        // tell; with one, frames never merge, but a touched record decoded with a wrong
        // count may split its frame. Untouched records are never split otherwise.
        let counted = items.contains(Item::FrameCount);
        for w in matched.windows(2) {
            let (same_in, same_out) = (w[0].0 == w[1].0, w[0].1 == w[1].1);
            if counted {
                prop_assert!(same_in || !same_out, "two input frames merged: {:?}", w);
            } else {
                prop_assert!(!same_in || same_out, "an input frame split: {:?}", w);
            }
        }
    }
}

/// A stream with garbage inside some records and between others.
fn build_mixed(
    n_st: usize,
    items: &ItemList,
    units: LibertyUnits,
    poses: &[Pose],
    n_frames: usize,
    inside: &[(usize, usize, Vec<u8>)],
    between: &[(usize, usize, Vec<u8>)],
) -> Stream {
    let a = build_stream(n_st, items, units, poses, n_frames, inside, true);
    // Insert the between-garbage at record boundaries of the first stream.
    let n = a.records.len();
    let mut at: Vec<Vec<u8>> = vec![Vec::new(); n + 1];
    for (sel, _, g) in between {
        at[sel % (n + 1)].extend_from_slice(g);
    }
    let mut bytes = Vec::new();
    let mut records = Vec::new();
    let mut garbage = a.garbage;
    for (r, rec) in a.records.iter().enumerate() {
        let end = a.records.get(r + 1).map_or(a.bytes.len(), |n| n.2);
        bytes.extend_from_slice(&at[r]);
        garbage += at[r].len();
        let start = bytes.len();
        bytes.extend_from_slice(&a.bytes[rec.2..end]);
        records.push((rec.0, rec.1, start, rec.3, rec.4));
    }
    bytes.extend_from_slice(&at[n]);
    garbage += at[n].len();
    Stream { bytes, records, garbage }
}

// ---------------------------------------------------------------------------------------
// Session arithmetic
// ---------------------------------------------------------------------------------------

fn session(n: usize, items: ItemList, mode: Mode) -> LibertySession {
    LibertySession {
        stations: StationSet::first(n),
        detected: StationSet::first(n),
        who_am_i: "0LIBERTY".into(),
        items,
        units: LibertyUnits::Inches,
        mode,
        assumed: Vec::new(),
    }
}

#[test]
fn session_wire_arithmetic() {
    let s = session(15, ItemList::FACTORY, Mode::Poll);
    assert_eq!(s.bytes_per_frame(), 15 * 34);
    assert_eq!(s.wire_fps(30.0), 30.0);
    assert!(s.budget(30.0, 115_200).check().is_err(), "15 stations × 34 bytes × 30 fps do not fit");
    assert!(session(11, ItemList::FACTORY, Mode::Poll).budget(30.0, 115_200).check().is_ok(), "11 do");
    // Continuous: the device's 240 Hz crosses the wire. One station with the daemon list
    // fits (8640 B/s); two do only with a list as lean as position alone.
    let st = session(1, ItemList::DAEMON, Mode::Stream);
    assert_eq!(st.wire_fps(30.0), 240.0);
    assert!(st.budget(30.0, 115_200).check().is_ok());
    assert!(session(2, ItemList::DAEMON, Mode::Stream).budget(30.0, 115_200).check().is_err());
    assert!(session(2, ItemList::FACTORY, Mode::Stream).budget(30.0, 115_200).check().is_err());
    assert!(session(2, list(&[2]), Mode::Stream).budget(30.0, 115_200).check().is_ok());
    assert_eq!(LibertySession::poll_bytes(), b"P");
    assert_eq!(st.stream_start_bytes(), b"C\r");
    let lx = st.lexer();
    assert_eq!(lx.stations(), StationSet::first(1));
    assert_eq!(lx.station_items(1), Some(&ItemList::DAEMON));
}

#[test]
fn setup_defaults() {
    let s = LibertySetup::default();
    assert_eq!(s.items, [2, 4, 9]);
    assert_eq!(bytes_per_station(&s.items), 36);
    assert_eq!(s.units, LibertyUnits::Inches);
    assert_eq!(s.mode, Mode::Poll);
    assert_eq!(s.hemisphere, [0.0, 0.0, 1.0]);
    assert_eq!((s.position_filter, s.attitude_filter), (None, None));
    assert_eq!(s.item_list().unwrap(), ItemList::DAEMON);
    let bad = LibertySetup { items: vec![2, 10], ..LibertySetup::default() };
    assert!(matches!(bad.item_list(), Err(crate::tracker::TrackerError::Config(_))));
    // Serde: a partial table fills in the defaults.
    let parsed: LibertySetup = serde_json::from_str(r#"{"units":"centimetres","items":[2,7]}"#).unwrap();
    assert_eq!(
        (parsed.units, parsed.items.as_slice(), parsed.hemisphere),
        (LibertyUnits::Centimetres, &[2u8, 7][..], [0.0, 0.0, 1.0])
    );
}
