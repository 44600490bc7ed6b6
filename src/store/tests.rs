//! Store tests: round trips, blocks, life of a take, schema, ids, names, re-keying.

use super::*;
use crate::frame::{Frame, Pose, Sample};
use crate::key::Key;
use crate::part::Part;
use crate::standardize::Calibration;
use glam::{Quat, Vec3};
use std::time::{Duration, Instant};

/// A frame that depends only on `seq` (and exercises every field of the layout).
fn frame(seq: u64, sensors: usize) -> Frame {
    let mut f = Frame::new(sensors);
    f.received_ns = 1_000_000_000 + seq * 33_333_333;
    f.device_counter = (seq % 5 != 0).then_some(seq as u32 ^ 0xa5a5);
    for (i, s) in f.samples_mut().iter_mut().enumerate() {
        let t = seq as f32 * 0.01 + i as f32;
        *s = Sample {
            pose: Pose {
                pos: Vec3::new(t.sin(), t.cos() * 0.5, -0.1 * i as f32),
                rot: Quat::from_rotation_z(t) * Quat::from_rotation_x(0.3 * i as f32),
            },
            valid: (seq + i as u64) % 7 != 0,
            saturated: (seq * (i as u64 + 1)) % 11 == 0,
        };
    }
    f
}

fn tmp() -> tempfile::TempDir {
    tempfile::tempdir().unwrap()
}

fn small_blocks(dir: &std::path::Path, n: u16) -> Store {
    Store::open_with(dir, StoreOptions { block_frames: n }).unwrap()
}

fn live_take(s: &Store) -> TakeId {
    s.begin_take(
        "actor",
        None,
        TakeSource::Live { port: "/dev/ttyUSB0".into() },
        None,
        &crate::site::SiteMap::default(),
        Some(1000),
    )
    .unwrap()
}

fn calibration() -> Calibration {
    Calibration {
        floor_z: -0.02,
        front_local: Vec3::new(0.0, 1.0, 0.0),
        waist_height: 1.0,
        trunk_length: 0.6,
        right_arm_length: 0.7,
        left_arm_length: 0.71,
    }
}

fn new_motion(take: TakeId, part: Part, start: u64, name: Option<&str>) -> NewMotion {
    let key: Key = "DDDEEBCCCCBCCDDDEEEDCBCDDCCDEE".parse().unwrap();
    NewMotion {
        take,
        part,
        start,
        end: start + 20,
        source: BoundarySource::Detected,
        values: (0..key.len()).map(|i| i as f32 * 0.5).collect(),
        key,
        name: name.map(|n| NameEntry { name: n.into(), uid: Some(7), ms: 1234 }),
    }
}

fn all_frames(s: &Store, take: TakeId) -> Vec<(u64, Frame)> {
    s.frames(take).collect::<Result<_, _>>().unwrap()
}

#[test]
fn handles_cross_threads() {
    fn send_sync<T: Send + Sync>() {}
    fn send<T: Send>() {}
    send_sync::<Store>();
    send_sync::<StoreError>();
    send::<FrameWriter>();
    send::<StoredFrames>();
    send::<MotionIter>();
}

#[test]
fn take_records_round_trip() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let src = TakeSource::File { path: "/data/kata/heian1.bvh".into(), digest: "sha256:00ff".into() };
    let before = crate::time::utc_now_ms();
    let id = s
        .begin_take(
            "Ann",
            Some("heian shodan"),
            src.clone(),
            Some(calibration()),
            &crate::site::SiteMap::default(),
            Some(42),
        )
        .unwrap();
    let r = s.take(id).unwrap().unwrap();
    assert_eq!(r.id, id);
    assert_eq!(r.actor, "Ann");
    assert_eq!(r.label.as_deref(), Some("heian shodan"));
    assert_eq!(r.source, src);
    assert_eq!(r.calibration, Some(calibration()));
    assert!(r.started_ms >= before);
    assert_eq!((r.stopped_ms, r.state, r.frames, r.uid), (None, TakeState::Open, 0, Some(42)));
    assert!(r.gaps.is_empty());

    let mut cal = calibration();
    cal.trunk_length = 0.65;
    s.set_calibration(id, cal).unwrap();
    s.record_gap(id, 99, 1500).unwrap();
    let live = live_take(&s);
    let closed = s.close_take(id).unwrap();
    assert_eq!(closed.state, TakeState::Closed);
    assert!(closed.stopped_ms.unwrap() >= r.started_ms);
    assert_eq!(closed.gaps, vec![Gap { after_seq: 99, ms: 1500 }]);
    assert_eq!(closed.calibration, Some(cal));
    assert!(matches!(s.record_gap(id, 1, 1), Err(StoreError::TakeNotOpen { .. })));
    assert!(matches!(s.close_take(id), Err(StoreError::TakeNotOpen { .. })));
    assert!(matches!(s.take(TakeId(999)), Ok(None)));
    assert!(matches!(s.close_take(TakeId(999)), Err(StoreError::NoTake(_))));

    // Survives reopening, ordered by id; found by source.
    drop(s);
    let s = Store::open(dir.path()).unwrap();
    let all = s.takes().unwrap();
    assert_eq!(all.iter().map(|t| t.id).collect::<Vec<_>>(), vec![id, live]);
    assert_eq!(all[0], closed);
    assert_eq!(s.find_take_by_source(&src).unwrap().unwrap().id, id);
    let other = TakeSource::File { path: "/data/kata/heian1.bvh".into(), digest: "sha256:0100".into() };
    assert!(s.find_take_by_source(&other).unwrap().is_none());
    // The take left open was recovered as interrupted.
    assert_eq!(s.recovered(), &[live]);
    assert_eq!(s.take(live).unwrap().unwrap().state, TakeState::Interrupted);
}

#[test]
fn frames_cross_blocks_and_partial_blocks_are_not_duplicated() {
    let dir = tmp();
    let s = small_blocks(dir.path(), 4);
    let t = live_take(&s);
    let mut w = s.frame_writer(t).unwrap();
    for seq in 0..6 {
        w.append(seq, &frame(seq, 15)).unwrap();
    }
    // One full block written (0..4), 4..6 buffered: not visible until flushed.
    assert_eq!(s.frame_count(t).unwrap(), 4);
    w.flush().unwrap();
    assert_eq!(s.frame_count(t).unwrap(), 6);
    assert_eq!(s.take(t).unwrap().unwrap().frames, 6);
    for seq in 6..11 {
        w.append(seq, &frame(seq, 15)).unwrap();
    }
    w.flush().unwrap();
    w.flush().unwrap();
    let got = all_frames(&s, t);
    assert_eq!(got.len(), 11);
    for (i, (seq, f)) in got.iter().enumerate() {
        assert_eq!(*seq, i as u64);
        assert_eq!(*f, frame(i as u64, 15));
    }
    // Blocks start at 0, 4, 8: the partial block 4.. was rewritten in place.
    let firsts: Vec<u64> = s
        .inner
        .frames
        .scan_prefix(t.to_be_bytes())
        .keys()
        .map(|k| u64::from_be_bytes(k.unwrap()[8..].try_into().unwrap()))
        .collect();
    assert_eq!(firsts, vec![0, 4, 8]);

    // A jump in seq starts a new block; seqs must increase.
    w.append(20, &frame(20, 3)).unwrap();
    w.append(21, &frame(21, 0)).unwrap();
    assert!(matches!(w.append(21, &frame(21, 3)), Err(StoreError::SeqNotIncreasing { seq: 21, last: 21, .. })));
    let rec = w.close().unwrap();
    assert_eq!(rec.frames, 13);
    let seqs: Vec<u64> = all_frames(&s, t).iter().map(|x| x.0).collect();
    assert_eq!(seqs, (0..11).chain([20, 21]).collect::<Vec<_>>());
    assert_eq!(all_frames(&s, t)[12].1, frame(21, 0));

    // Reading from a seq inside a block, after the last, and of another take.
    let from: Vec<u64> = s.frames_from(t, 5).map(|r| r.unwrap().0).collect();
    assert_eq!(from, (5..11).chain([20, 21]).collect::<Vec<_>>());
    let from: Vec<u64> = s.frames_from(t, 15).map(|r| r.unwrap().0).collect();
    assert_eq!(from, vec![20, 21]);
    assert_eq!(s.frames_from(t, 22).count(), 0);
    assert_eq!(s.frames(TakeId(77)).count(), 0);

    drop(s);
    let s = Store::open(dir.path()).unwrap();
    assert_eq!(all_frames(&s, t).len(), 13);
    assert_eq!(s.frame_count(t).unwrap(), 13);
}

#[test]
fn closing_writes_buffered_frames_and_stops_the_writer() {
    let dir = tmp();
    let s = small_blocks(dir.path(), 30);
    // Closed through the store while the writer still buffers frames.
    let t = live_take(&s);
    let mut w = s.frame_writer(t).unwrap();
    assert!(matches!(s.frame_writer(t), Err(StoreError::WriterExists(_))));
    for seq in 0..45 {
        w.append(seq, &frame(seq, 15)).unwrap();
    }
    let rec = s.close_take(t).unwrap();
    assert_eq!(rec.frames, 45);
    assert!(matches!(w.append(45, &frame(45, 15)), Err(StoreError::TakeNotOpen { state: TakeState::Closed, .. })));
    drop(w);
    assert_eq!(all_frames(&s, t).len(), 45);
    assert!(matches!(s.frame_writer(t), Err(StoreError::TakeNotOpen { .. })));

    // A dropped writer flushes; a new writer continues after the stored frames.
    let t2 = live_take(&s);
    let mut w = s.frame_writer(t2).unwrap();
    for seq in 0..10 {
        w.append(seq, &frame(seq, 2)).unwrap();
    }
    drop(w);
    assert_eq!(s.take(t2).unwrap().unwrap().frames, 10);
    let mut w = s.frame_writer(t2).unwrap();
    assert_eq!((w.next_seq(), w.frames()), (10, 10));
    assert!(w.append(9, &frame(9, 2)).is_err());
    w.append(10, &frame(10, 2)).unwrap();
    assert_eq!(w.close().unwrap().frames, 11);
    let got = all_frames(&s, t2);
    assert_eq!(got.iter().map(|x| x.0).collect::<Vec<_>>(), (0..11).collect::<Vec<_>>());
}

#[test]
fn flush_is_due_by_age_of_the_oldest_unflushed_frame() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let t = live_take(&s);
    let mut w = s.frame_writer(t).unwrap();
    assert!(!w.flush_due(Instant::now(), Duration::ZERO));
    w.append(0, &frame(0, 15)).unwrap();
    let later = Instant::now() + Duration::from_millis(250);
    assert!(w.flush_due(later, FLUSH_INTERVAL));
    assert!(!w.flush_due(Instant::now(), Duration::from_secs(60)));
    assert!(!w.maybe_flush(Duration::from_secs(60)).unwrap());
    assert!(w.maybe_flush(Duration::ZERO).unwrap());
    assert!(!w.flush_due(later, FLUSH_INTERVAL));
    assert_eq!(s.frame_count(t).unwrap(), 1);
}

#[test]
fn purge_only_discarded_takes() {
    let dir = tmp();
    let s = small_blocks(dir.path(), 8);
    let t = live_take(&s);
    let keep = live_take(&s);
    let mut w = s.frame_writer(t).unwrap();
    for seq in 0..20 {
        w.append(seq, &frame(seq, 15)).unwrap();
    }
    w.flush().unwrap();
    let m = s.add_motion(new_motion(t, Part::Head, 0, Some("A > B"))).unwrap();
    let mk = s.add_motion(new_motion(keep, Part::Legs, 0, Some("C"))).unwrap();
    assert!(matches!(s.purge_take(t), Err(StoreError::NotDiscarded { state: TakeState::Open, .. })));
    drop(w);
    s.close_take(keep).unwrap();
    assert!(matches!(s.purge_take(keep), Err(StoreError::NotDiscarded { state: TakeState::Closed, .. })));

    // Discarding keeps every byte and ends the take.
    let d = s.discard_take(t).unwrap();
    assert_eq!((d.state, d.frames), (TakeState::Discarded, 20));
    assert!(d.stopped_ms.is_some());
    assert_eq!(s.discard_take(t).unwrap(), d);
    assert_eq!(all_frames(&s, t).len(), 20);
    assert!(s.motion(m).unwrap().is_some());
    assert!(matches!(s.add_motion(new_motion(t, Part::Head, 30, None)), Err(StoreError::TakeDiscarded(_))));

    s.purge_take(t).unwrap();
    assert!(s.take(t).unwrap().is_none());
    assert_eq!(s.frames(t).count(), 0);
    assert!(s.motion(m).unwrap().is_none());
    assert!(s.name_history(m).unwrap().is_empty());
    assert!(s.motions_of_take(t).unwrap().is_empty());
    assert!(matches!(s.purge_take(t), Err(StoreError::NoTake(_))));
    // The other take is untouched.
    assert_eq!(s.motions_of_take(keep).unwrap()[0].id, mk);
    assert_eq!(s.motion_count(), 1);
    // The purged id is not handed out again.
    assert!(live_take(&s) > keep);
}

/// A database of schema 1 (take records without a site map) opens upgraded: every take
/// gets the default map, every other record and frame is as it was, and the version is 2.
#[test]
fn schema_1_databases_are_upgraded_in_place() {
    let dir = tmp();
    let (want, frames) = {
        let s = Store::open(dir.path()).unwrap();
        let a = live_take(&s);
        let mut w = s.frame_writer(a).unwrap();
        for k in 0..40 {
            w.append(k, &frame(k, 15)).unwrap();
        }
        w.close().unwrap();
        s.begin_take(
            "b",
            Some("second"),
            TakeSource::File { path: "x.bvh".into(), digest: "d".into() },
            Some(calibration()),
            &crate::site::SiteMap::default(),
            None,
        )
        .unwrap();
        // Write the records as schema 1 wrote them.
        for rec in s.takes().unwrap() {
            let old = codec::encode(&take::TakeRecordV1::of(rec.clone()), "v1").unwrap();
            s.inner.takes.insert(rec.id.to_be_bytes(), old).unwrap();
        }
        schema::write_version(&s.inner.meta, 1).unwrap();
        s.inner.flush().unwrap();
        (vec![(a, "actor".to_string()), (TakeId(a.0 + 1), "b".to_string())], all_frames(&s, a))
    };
    let s = Store::open(dir.path()).unwrap();
    let got = s.takes().unwrap();
    assert_eq!(got.len(), 2);
    for (g, (id, actor)) in got.iter().zip(&want) {
        assert_eq!((g.id, &g.actor), (*id, actor));
        assert_eq!(g.sites, crate::site::SiteMap::default());
    }
    assert_eq!(got[1].calibration, Some(calibration()));
    assert_eq!(all_frames(&s, got[0].id), frames);
    let v = s.inner.meta.get(schema::SCHEMA_KEY).unwrap().unwrap();
    assert_eq!(u32::from_le_bytes(v[..].try_into().unwrap()), 2);
    drop(s);
    // Opening again is a no-op.
    assert_eq!(Store::open(dir.path()).unwrap().takes().unwrap(), got);
}

#[test]
fn newer_schema_is_refused() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    live_take(&s);
    schema::write_version(&s.inner.meta, SCHEMA_VERSION + 1).unwrap();
    drop(s);
    let e = Store::open(dir.path()).err().expect("a newer schema must be refused");
    assert!(
        matches!(e, StoreError::NewerSchema { found, supported, .. }
            if found == SCHEMA_VERSION + 1 && supported == SCHEMA_VERSION),
        "{e}"
    );
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("version {}", SCHEMA_VERSION + 1)) && msg.contains(&format!("version {SCHEMA_VERSION}")),
        "{msg}"
    );
    // The refusal changed nothing: the open take is still open.
    let db = sled::open(dir.path()).unwrap();
    let takes = db.open_tree("takes").unwrap();
    let (k, v) = takes.first().unwrap().unwrap();
    let rec: TakeRecord = codec::decode("takes", &k, &v).unwrap();
    assert_eq!(rec.state, TakeState::Open);
}

#[test]
fn a_second_open_is_refused_as_in_use() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let e = Store::open(dir.path()).err().expect("a second open must fail");
    assert!(matches!(&e, StoreError::InUse { dir: d } if d == dir.path()), "{e}");
    assert!(e.to_string().contains("held by another process"), "{e}");
    drop(s);
    Store::open(dir.path()).unwrap();
}

#[test]
fn ids_are_never_reused_after_reopening() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let t1 = live_take(&s);
    let m1 = s.add_motion(new_motion(t1, Part::Head, 0, None)).unwrap();
    let m2 = s.add_motion(new_motion(t1, Part::Trunk, 0, None)).unwrap();
    assert!(m2 > m1);
    drop(s);
    let s = Store::open(dir.path()).unwrap();
    let t2 = live_take(&s);
    let m3 = s.add_motion(new_motion(t2, Part::Head, 0, None)).unwrap();
    // A clean shutdown keeps ids dense.
    assert_eq!((t2.0, m3.0), (t1.0 + 1, m2.0 + 1));
    // Even with the reservation marks gone, ids start after the records present.
    drop(s);
    {
        let db = sled::open(dir.path()).unwrap();
        let meta = db.open_tree("meta").unwrap();
        meta.remove(schema::NEXT_TAKE_KEY).unwrap().unwrap();
        meta.remove(schema::NEXT_MOTION_KEY).unwrap().unwrap();
    }
    let s = Store::open(dir.path()).unwrap();
    assert!(live_take(&s) > t2);
    assert!(s.add_motion(new_motion(t2, Part::Head, 0, None)).unwrap() > m3);
}

#[test]
fn motions_round_trip_names_and_rekeying() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let t = live_take(&s);
    let other = live_take(&s);
    let a = s.add_motion(new_motion(t, Part::RightArm, 0, None)).unwrap();
    let b = s.add_motion(new_motion(other, Part::Legs, 5, None)).unwrap();
    let c = s.add_motion(new_motion(t, Part::Legs, 20, Some("SeikenChudanTsuki > ChudanYokoUke"))).unwrap();
    let ra = s.motion(a).unwrap().unwrap();
    let nm = new_motion(t, Part::RightArm, 0, None);
    assert_eq!(
        ra,
        MotionRecord {
            id: a,
            take: t,
            part: Part::RightArm,
            start: 0,
            end: 20,
            source: BoundarySource::Detected,
            key: nm.key,
            values: nm.values,
            name: None,
            named_by: None,
            named_ms: None,
        }
    );
    let rc = s.motion(c).unwrap().unwrap();
    assert_eq!(rc.name.as_deref(), Some("SeikenChudanTsuki > ChudanYokoUke"));
    assert_eq!((rc.named_by, rc.named_ms), (Some(7), Some(1234)));
    let ids = |v: Vec<MotionRecord>| v.into_iter().map(|m| m.id).collect::<Vec<_>>();
    assert_eq!(ids(s.motions_of_take(t).unwrap()), vec![a, c]);
    assert_eq!(ids(s.motions_of_take(other).unwrap()), vec![b]);
    assert_eq!(s.motion_count(), 3);

    // Naming and renaming: the history keeps every name.
    assert!(s.name_history(a).unwrap().is_empty());
    s.set_name(a, "Chudan > Uke", Some(1), 10).unwrap();
    s.set_name(a, "ChudanYokoUke", None, 20).unwrap();
    let h = s.name_history(a).unwrap();
    assert_eq!(
        h,
        vec![
            NameEntry { name: "Chudan > Uke".into(), uid: Some(1), ms: 10 },
            NameEntry { name: "ChudanYokoUke".into(), uid: None, ms: 20 }
        ]
    );
    let ra = s.motion(a).unwrap().unwrap();
    assert_eq!((ra.name.as_deref(), ra.named_by, ra.named_ms), (Some("ChudanYokoUke"), None, Some(20)));
    assert_eq!(s.name_history(c).unwrap().len(), 1);
    assert!(matches!(s.set_name(MotionId(999), "x", None, 0), Err(StoreError::NoMotion(_))));
    assert!(matches!(s.set_name(a, " ", None, 0), Err(StoreError::BadMotion { .. })));

    // Re-keying keeps id, boundaries and name.
    let key: Key = "AAAAABBBBBCCCCCDDDDDEEEEEAAAAAAB".parse().unwrap();
    assert!(matches!(s.replace_key(a, key.clone(), vec![1.0]), Err(StoreError::BadMotion { .. })));
    s.replace_key(a, key.clone(), vec![0.25; key.len()]).unwrap();
    let rk = s.motion(a).unwrap().unwrap();
    assert_eq!(rk.key, key);
    assert_eq!(rk.values, vec![0.25; key.len()]);
    assert_eq!((rk.id, rk.start, rk.end, rk.part, rk.take), (a, 0, 20, Part::RightArm, t));
    assert_eq!(rk.name.as_deref(), Some("ChudanYokoUke"));
    assert_eq!(s.name_history(a).unwrap(), h);
    assert!(matches!(s.replace_key(MotionId(999), key, vec![]), Err(StoreError::NoMotion(_))));

    // Bad motions are refused.
    let mut bad = new_motion(t, Part::Head, 5, None);
    bad.end = 5;
    assert!(matches!(s.add_motion(bad), Err(StoreError::BadMotion { .. })));
    assert!(matches!(s.add_motion(new_motion(TakeId(999), Part::Head, 0, None)), Err(StoreError::NoTake(_))));

    // Survives reopening.
    drop(s);
    let s = Store::open(dir.path()).unwrap();
    assert_eq!(s.motion(a).unwrap().unwrap(), rk);
    assert_eq!(s.name_history(a).unwrap(), h);
}

#[test]
fn discarded_takes_are_hidden_from_the_filtered_iterator() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let t1 = live_take(&s);
    let t2 = live_take(&s);
    let a = s.add_motion(new_motion(t1, Part::Head, 0, None)).unwrap();
    let b = s.add_motion(new_motion(t2, Part::Head, 0, None)).unwrap();
    let c = s.add_motion(new_motion(t1, Part::Trunk, 0, None)).unwrap();
    s.discard_take(t2).unwrap();
    let ids = |it: MotionIter| it.map(|m| m.unwrap().id).collect::<Vec<_>>();
    assert_eq!(ids(s.all_motions().unwrap()), vec![a, c]);
    assert_eq!(ids(s.all_motions_with_discarded()), vec![a, b, c]);
}

/// The three writes of a motion are ordered, not atomic: after a crash (a take left open)
/// the invariants are restored from the records and the name histories.
#[test]
fn motions_are_repaired_after_a_crash() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let t = live_take(&s);
    let a = s.add_motion(new_motion(t, Part::Head, 0, Some("X"))).unwrap();
    let b = s.add_motion(new_motion(t, Part::Trunk, 0, None)).unwrap();
    let index = |m: u64| [t.to_be_bytes(), m.to_be_bytes()].concat();
    let i = &s.inner;
    i.motions_by_take.remove(index(a.0)).unwrap().unwrap();
    i.motions_by_take.insert(index(999), &[]).unwrap();
    let y = vec![NameEntry { name: "Y".into(), uid: None, ms: 5 }];
    codec::put(&i.names, "names", &b.to_be_bytes(), &y).unwrap();
    codec::put(&i.names, "names", &998u64.to_be_bytes(), &y).unwrap();
    drop(s);

    let s = Store::open(dir.path()).unwrap();
    assert_eq!(s.recovered(), &[t]);
    let of: Vec<MotionId> = s.motions_of_take(t).unwrap().iter().map(|m| m.id).collect();
    assert_eq!(of, vec![a, b]);
    assert_eq!(s.inner.motions_by_take.len(), 2);
    assert!(!s.inner.names.contains_key(998u64.to_be_bytes()).unwrap());
    let rb = s.motion(b).unwrap().unwrap();
    assert_eq!((rb.name.as_deref(), rb.named_ms), (Some("Y"), Some(5)));
    assert_eq!(s.motion(a).unwrap().unwrap().name.as_deref(), Some("X"));
}

#[test]
fn params_round_trip() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    assert!(s.params().unwrap().is_none());
    let p = crate::key::KeyParams::new(8, 7).unwrap();
    let mut r = crate::key::Ranges::default();
    r.0[4][2] = [0.0, 1.25];
    s.set_params(p, r).unwrap();
    drop(s);
    let s = Store::open(dir.path()).unwrap();
    assert_eq!(s.params().unwrap(), Some((p, r)));
}

#[test]
fn corrupt_values_are_errors_naming_tree_and_key() {
    let dir = tmp();
    let s = small_blocks(dir.path(), 4);
    let t = live_take(&s);
    let mut w = s.frame_writer(t).unwrap();
    for seq in 0..8 {
        w.append(seq, &frame(seq, 15)).unwrap();
    }
    w.close().unwrap();
    s.inner.takes.insert(t.to_be_bytes(), &[0xff, 0xff, 0xff][..]).unwrap();
    let e = s.take(t).unwrap_err().to_string();
    assert!(e.contains("'takes'") && e.contains(&format!("key {t}")), "{e}");

    let mut k = t.to_be_bytes().to_vec();
    k.extend_from_slice(&4u64.to_be_bytes());
    let mut v = s.inner.frames.get(&k).unwrap().unwrap().to_vec();
    v[BLOCK_OFFSET_OF_FIRST_SAMPLE_FLAGS] = 0x40;
    s.inner.frames.insert(&k, v).unwrap();
    let got: Vec<_> = s.frames(t).collect();
    assert_eq!(got.len(), 5, "4 good frames, then the error, then nothing");
    let e = got[4].as_ref().unwrap_err().to_string();
    assert!(e.contains("'frames'") && e.contains(&format!("{t}/4")) && e.contains("frame 4"), "{e}");

    s.inner.frames.insert(&k, &[2u8, 0, 1, 0][..]).unwrap();
    let e = s.frame_count(t).unwrap_err().to_string();
    assert!(e.contains("layout version 2"), "{e}");
}

/// Block header (4) + frame header (14): the flags byte of the first sample.
const BLOCK_OFFSET_OF_FIRST_SAMPLE_FLAGS: usize = 18;

/// CPU time of the whole process (every thread: sled's I/O threads too).
fn cpu_time() -> Duration {
    // SAFETY: getrusage fills the struct we own.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut ru) };
    let tv = |t: libc::timeval| Duration::new(t.tv_sec as u64, t.tv_usec as u32 * 1000);
    tv(ru.ru_utime) + tv(ru.ru_stime)
}

/// One hour of 15-sensor frames at 30 fps through a writer, flushed every 200 ms of
/// wall-clock time and at the end, as the daemon does.
/// `cargo test -p buyofu --lib store::tests::hour_of_frames -- --ignored --nocapture`
#[test]
#[ignore = "timing; run by hand"]
fn hour_of_frames() {
    let dir = tmp();
    let s = Store::open(dir.path()).unwrap();
    let t = live_take(&s);
    let frames: Vec<Frame> = (0..300).map(|i| frame(i, 15)).collect();
    let mut w = s.frame_writer(t).unwrap();
    let n = 108_000u64;
    let cpu0 = cpu_time();
    let start = Instant::now();
    let mut flushes = 0;
    let mut flush_time = Duration::ZERO;
    for seq in 0..n {
        w.append(seq, &frames[(seq % 300) as usize]).unwrap();
        if w.flush_due(Instant::now(), FLUSH_INTERVAL) {
            let f0 = Instant::now();
            w.flush().unwrap();
            flush_time += f0.elapsed();
            flushes += 1;
        }
    }
    let f0 = Instant::now();
    w.flush().unwrap();
    flush_time += f0.elapsed();
    let frames_time = start.elapsed();
    let frames_cpu = cpu_time() - cpu0;
    // One motion per part per second, as a dense segmentation would give.
    let cpu0 = cpu_time();
    let start = Instant::now();
    for i in 0..3600u64 {
        for part in Part::ALL {
            s.add_motion(new_motion(t, part, i * 30, None)).unwrap();
        }
    }
    s.flush().unwrap();
    let motions_time = start.elapsed();
    let motions_cpu = cpu_time() - cpu0;
    let start = Instant::now();
    let read = s.frames(t).count();
    let read_time = start.elapsed();
    assert_eq!(read as u64, n);
    println!(
        "108k frames: append+flush {frames_time:?} wall, {frames_cpu:?} CPU (all threads; \
         {flushes}+1 flushes took {flush_time:?}); 18000 motions {motions_time:?} wall, \
         {motions_cpu:?} CPU; reading the frames back {read_time:?}; {} MB on disk",
        s.size_on_disk().unwrap() / 1_000_000
    );
}
