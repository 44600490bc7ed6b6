//! The store's decoders under damaged bytes on disk (issue 11, fuzzing): a database whose
//! frame blocks, block keys, take, motion or name records were changed is opened or
//! refused with an error, and read with an error naming the tree and key, never a panic;
//! the frames before a damaged block still read back exactly as they were written.
//!
//! The damage is done through sled itself, with the store closed, as a disk or another
//! program would leave it.

use buyofu::frame::{Frame, Pose, Sample};
use buyofu::key::Key;
use buyofu::part::Part;
use buyofu::site::SiteMap;
use buyofu::store::{BoundarySource, NameEntry, NewMotion, Store, StoreError, StoreOptions, TakeId, TakeSource};
use glam::{Quat, Vec3};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use std::path::Path;
use std::time::{Duration, Instant};

const FRAMES: u64 = 10;
const BLOCK: u16 = 4;

fn frame(seq: u64) -> Frame {
    let mut f = Frame::new(3);
    f.received_ns = 1_000 + seq;
    f.device_counter = (seq % 2 == 0).then_some(seq as u32);
    for (i, s) in f.samples_mut().iter_mut().enumerate() {
        let t = seq as f32 + i as f32;
        *s = Sample::valid(Pose { pos: Vec3::new(t, -t, 0.5), rot: Quat::from_rotation_z(t) });
    }
    f
}

/// A closed take of [`FRAMES`] frames in blocks of [`BLOCK`], one named motion.
fn build(dir: &Path) -> TakeId {
    let s = Store::open_with(dir, StoreOptions { block_frames: BLOCK }).unwrap();
    let take = s
        .begin_take("A1", None, TakeSource::Live { port: "/dev/tty0".into() }, None, &SiteMap::default_for(3), None)
        .unwrap();
    let mut w = s.frame_writer(take).unwrap();
    for seq in 0..FRAMES {
        w.append(seq, &frame(seq)).unwrap();
    }
    w.close().unwrap();
    let key: Key = "DDDEEBCCCCBCCDDDEEEDCBCDDCCDEE".parse().unwrap();
    s.insert_motion(NewMotion {
        take,
        part: Part::Head,
        start: 0,
        end: 8,
        source: BoundarySource::Supplied,
        values: vec![0.5; key.len()],
        key,
        name: Some(NameEntry { name: "Yoi > Hikite".into(), uid: Some(1), ms: 5 }),
    })
    .unwrap();
    s.flush().unwrap();
    take
}

/// What is done to the bytes.
#[derive(Clone, Debug)]
enum Damage {
    /// A byte of a record's value changed (tree, record, position, new byte).
    Flip(&'static str, prop::sample::Index, prop::sample::Index, u8),
    /// A record's value cut short.
    Cut(&'static str, prop::sample::Index, prop::sample::Index),
    /// Bytes appended to a record's value.
    Extend(&'static str, prop::sample::Index, Vec<u8>),
    /// A block's frame count set to this.
    Count(prop::sample::Index, u16),
    /// A block stored again under another first seq of the same take.
    Moved(prop::sample::Index, u64),
    /// A frame-tree key of any length with a block's value.
    StrayKey(Vec<u8>, prop::sample::Index),
}

fn tree() -> impl Strategy<Value = &'static str> {
    prop::sample::select(&["frames", "frames", "frames", "takes", "motions", "names", "motions_by_take", "meta"][..])
}

fn damage() -> impl Strategy<Value = Damage> {
    let ix = any::<prop::sample::Index>;
    prop_oneof![
        4 => (tree(), ix(), ix(), any::<u8>()).prop_map(|(t, r, a, b)| Damage::Flip(t, r, a, b)),
        2 => (tree(), ix(), ix()).prop_map(|(t, r, a)| Damage::Cut(t, r, a)),
        1 => (tree(), ix(), prop::collection::vec(any::<u8>(), 1..40)).prop_map(|(t, r, b)| Damage::Extend(t, r, b)),
        2 => (ix(), any::<u16>()).prop_map(|(r, n)| Damage::Count(r, n)),
        2 => (ix(), prop_oneof![0u64..12, Just(u64::MAX), Just(u64::MAX - 1), Just(u64::MAX - 3)])
            .prop_map(|(r, s)| Damage::Moved(r, s)),
        1 => (prop::collection::vec(any::<u8>(), 0..20), ix()).prop_map(|(k, r)| Damage::StrayKey(k, r)),
    ]
}

/// Opens the database with sled alone, once the store has let go of it.
fn raw_open(dir: &Path) -> sled::Db {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        match sled::Config::new().path(dir).open() {
            Ok(db) => return db,
            Err(e) if Instant::now() < deadline => {
                let _ = e;
                std::thread::sleep(Duration::from_millis(5));
            }
            Err(e) => panic!("opening {}: {e}", dir.display()),
        }
    }
}

/// The store again, waiting while sled still holds the lock.
fn reopen(dir: &Path) -> Result<Store, StoreError> {
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        match Store::open_with(dir, StoreOptions { block_frames: BLOCK }) {
            Err(StoreError::InUse { .. }) if Instant::now() < deadline => std::thread::sleep(Duration::from_millis(5)),
            r => return r,
        }
    }
}

fn record(t: &sled::Tree, at: &prop::sample::Index) -> Option<(sled::IVec, sled::IVec)> {
    let all: Vec<_> = t.iter().map(|kv| kv.unwrap()).collect();
    (!all.is_empty()).then(|| all[at.index(all.len())].clone())
}

/// Applies the damage; the first seq of the first block it touched in the frames tree.
fn apply(db: &sled::Db, take: TakeId, d: &Damage) -> Option<u64> {
    let seq_of = |k: &[u8]| <[u8; 8]>::try_from(k.get(8..16)?).ok().map(u64::from_be_bytes);
    let (name, key, value) = match d {
        Damage::Flip(t, r, ..) | Damage::Cut(t, r, _) | Damage::Extend(t, r, _) => {
            let tr = db.open_tree(t).unwrap();
            let (k, v) = record(&tr, r)?;
            (*t, k, v.to_vec())
        }
        Damage::Count(r, _) | Damage::Moved(r, _) | Damage::StrayKey(_, r) => {
            let (k, v) = record(&db.open_tree("frames").unwrap(), r)?;
            ("frames", k, v.to_vec())
        }
    };
    let t = db.open_tree(name).unwrap();
    let mut v = value;
    let mut k = key.to_vec();
    match d {
        Damage::Flip(_, _, at, b) if !v.is_empty() => {
            let i = at.index(v.len());
            v[i] = *b;
        }
        Damage::Cut(_, _, at) => v.truncate(at.index(v.len().max(1))),
        Damage::Extend(_, _, bytes) => v.extend_from_slice(bytes),
        Damage::Count(_, n) if v.len() >= 4 => v[2..4].copy_from_slice(&n.to_le_bytes()),
        Damage::Moved(_, seq) => {
            k = take.to_be_bytes().to_vec();
            k.extend_from_slice(&seq.to_be_bytes());
        }
        Damage::StrayKey(bytes, _) => {
            k = take.to_be_bytes().to_vec();
            k.extend_from_slice(bytes);
        }
        _ => {}
    }
    t.insert(&k, v).unwrap();
    db.flush().unwrap();
    if name != "frames" {
        return None;
    }
    seq_of(&key).into_iter().chain(seq_of(&k)).min()
}

/// Everything a client can read of the take, none of it panicking; the frames read before
/// the first error.
fn read_all(s: &Store, take: TakeId) -> Vec<(u64, Frame)> {
    let _ = s.takes();
    let _ = s.take(take);
    let _ = s.frame_count(take);
    let _ = s.motions_of_take(take);
    if let Ok(it) = s.all_motions() {
        for m in it.flatten() {
            let _ = s.name_history(m.id);
        }
    }
    let mut good = Vec::new();
    for f in s.frames(take) {
        match f {
            Ok(f) => good.push(f),
            Err(e) => {
                assert!(!e.to_string().is_empty());
                break;
            }
        }
    }
    let _ = s.frames_from(take, 5).count();
    good
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 40, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn damaged_databases_are_refused_or_read(damages in prop::collection::vec(damage(), 1..3)) {
        let dir = tempfile::tempdir().unwrap();
        let take = build(dir.path());
        let first_damaged = {
            let db = raw_open(dir.path());
            let hit = damages.iter().filter_map(|d| apply(&db, take, d)).min();
            drop(db);
            hit
        };
        let Ok(store) = reopen(dir.path()) else { return Ok(()) };
        let good = read_all(&store, take);
        // Frames come in seq order (a block written over leaves a gap, never a repeat),
        // and every frame before the first damaged block is there as it was written.
        prop_assert!(good.windows(2).all(|w| w[0].0 < w[1].0), "seqs out of order");
        for (i, (seq, f)) in good.iter().enumerate() {
            if first_damaged.is_none_or(|d| *seq < d) {
                prop_assert_eq!(*seq, i as u64);
                prop_assert_eq!(f, &frame(*seq));
            }
        }
        let intact = first_damaged.unwrap_or(FRAMES).min(FRAMES);
        prop_assert!(good.len() as u64 >= intact, "{} of {} frames before the damage read back", good.len(), intact);
    }
}

/// Found by the fuzzing above: a block keyed at the last seqs made reading the take add
/// past u64::MAX (a panic). It is corruption, said so.
#[test]
fn a_block_past_the_last_seq_is_corruption() {
    let dir = tempfile::tempdir().unwrap();
    let take = build(dir.path());
    {
        let db = raw_open(dir.path());
        // Any block will do: each holds at least 2 frames.
        let mut runner = proptest::test_runner::TestRunner::deterministic();
        let block = any::<prop::sample::Index>().new_tree(&mut runner).unwrap().current();
        apply(&db, take, &Damage::Moved(block, u64::MAX - 1));
    }
    let s = reopen(dir.path()).unwrap();
    let e = s.frames(take).find_map(Result::err).expect("an error");
    assert!(e.to_string().contains("runs past the largest seq"), "{e}");
    assert_eq!(s.frames(take).filter_map(Result::ok).count() as u64, FRAMES);
}
