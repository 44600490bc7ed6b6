//! Dictionary tests: statistics (linear and circular), threshold, entries, incremental add
//! equals rebuild, rename, persistence and catching up with the store.

use super::*;
use crate::key::Key;
use crate::store::{BoundarySource, NameEntry, NewMotion, TakeSource};
use proptest::prelude::*;

const P: KeyParams = KeyParams { n: 5, m: 5 };

fn w(s: &str) -> Word {
    Word::new(s).unwrap()
}

fn pair(a: &str, b: &str) -> Entry {
    Entry::pair(w(a), w(b))
}

fn motion(id: u64, part: Part, name: Option<&str>, key: &str) -> MotionRecord {
    MotionRecord::for_test(id, 1, part, (0, 10), key, P, name)
}

/// A key whose every element is `l` except element `e`, which is `at`.
fn key_with(e: usize, at: u8, l: u8) -> String {
    (0..30).map(|i| (b'A' + if i == e { at } else { l }) as char).collect()
}

#[test]
fn circular_statistics() {
    // Levels 4 and 0 with m = 5: 288° and 0°, mean 324° = 4.5 levels → half up → 5 ≡ 0.
    let e = 15; // the first Rx element
    let d = Dictionary::build(
        [
            motion(1, Part::Head, Some("Kamae"), &key_with(e, 4, 0)),
            motion(2, Part::Head, Some("Kamae"), &key_with(e, 0, 0)),
        ],
        P,
        0.5,
    );
    let s = d.entry(Part::Head, &Entry::single(w("kamae"))).unwrap();
    let st = s.element(e, 5).unwrap();
    assert!((st.mean - 4.5).abs() < 1e-9, "{st:?}");
    // R = cos 36°, σ² = −2 ln R; in levels² (σ·5/2π)² ≈ 0.2685.
    let r = 36f64.to_radians().cos();
    let want = (-2.0 * r.ln()) * (5.0 / TAU).powi(2);
    assert!((st.variance - want).abs() < 1e-9 && st.variance < 0.5, "{st:?} want {want}");
    assert_eq!(d.partial(Part::Head, &Entry::single(w("kamae"))).unwrap().levels()[e], Some(0));
    // The same through the angle rule of the keys: 324° → level round(4.5) mod 5 = 0.
    assert_eq!(crate::key::angle_level(324f32.to_radians(), 5), 0);

    // Levels 0 and 2: 0° and 144°, R = cos 72°: variance ≈ 1.49 levels², '-'.
    let d = Dictionary::build(
        [
            motion(1, Part::Head, Some("Kamae"), &key_with(e, 0, 0)),
            motion(2, Part::Head, Some("Kamae"), &key_with(e, 2, 0)),
        ],
        P,
        0.5,
    );
    let s = d.entry(Part::Head, &Entry::single(w("kamae"))).unwrap();
    let st = s.element(e, 5).unwrap();
    let want = (-2.0 * 72f64.to_radians().cos().ln()) * (5.0 / TAU).powi(2);
    assert!((st.variance - want).abs() < 1e-9 && st.variance > 1.4, "{st:?}");
    assert!((st.mean - 1.0).abs() < 1e-9, "{st:?}");
    assert_eq!(s.partial(5, 0.5).levels()[e], None);
    assert_eq!(s.partial(5, 1.5).levels()[e], Some(1));
    // Every other element agrees: defined.
    assert_eq!(s.partial(5, 0.5).defined(), 29);
}

#[test]
fn circular_mean_wraps_and_opposites_have_no_mean() {
    assert_eq!(circular_mean_level([4, 1], 5), Some(0)); // 288°, 72° → 0°
    assert_eq!(circular_mean_level([4, 4, 0], 5), Some(4));
    assert_eq!(circular_mean_level([3, 4], 5), Some(4)); // 3.5 → half up
    assert_eq!(circular_mean_level([0, 2], 4), None);
    // Exact halves that float error puts just below .5 (1.4999999999999998 for m = 6) still
    // round up.
    assert_eq!(circular_mean_level([1, 2], 6), Some(2));
    assert_eq!(circular_mean_level([3, 4], 6), Some(4));
    assert_eq!(circular_mean_level([4, 7], 10), Some(6));
    assert_eq!(circular_mean_level([], 5), None);
    let s = circular(0.0, 0.0, 5);
    assert!(s.mean.is_nan() && s.variance.is_infinite());
}

#[test]
fn linear_statistics_and_threshold() {
    let e = 0; // X's first sample
    let build = |levels: &[u8], t: f64| {
        let ms: Vec<_> = levels
            .iter()
            .enumerate()
            .map(|(i, &l)| motion(i as u64, Part::Trunk, Some("Zenkutsu"), &key_with(e, l, 2)))
            .collect();
        Dictionary::build(&ms, P, t)
    };
    let ent = Entry::single(w("zenkutsu"));
    // 1 and 3: mean 2, variance 1.
    let d = build(&[1, 3], 0.5);
    let st = d.entry(Part::Trunk, &ent).unwrap().element(e, 5).unwrap();
    assert_eq!(st, ElementStat { mean: 2.0, variance: 1.0 });
    assert_eq!(d.partial(Part::Trunk, &ent).unwrap().levels()[e], None);
    // Strictly below the threshold.
    assert_eq!(build(&[1, 3], 1.0).partial(Part::Trunk, &ent).unwrap().levels()[e], None);
    assert_eq!(build(&[1, 3], 1.01).partial(Part::Trunk, &ent).unwrap().levels()[e], Some(2));
    // 1 and 2: mean 1.5 → half up → 2 (C); variance 0.25.
    let d = build(&[1, 2], 0.5);
    let st = d.entry(Part::Trunk, &ent).unwrap().element(e, 5).unwrap();
    assert_eq!(st, ElementStat { mean: 1.5, variance: 0.25 });
    assert_eq!(d.partial(Part::Trunk, &ent).unwrap().levels()[e], Some(2));
    // 1, 1, 2: mean 1.33 → B; variance 2/9.
    let d = build(&[1, 1, 2], 0.5);
    assert_eq!(d.partial(Part::Trunk, &ent).unwrap().levels()[e], Some(1));
    // One teacher motion: its key, variance 0.
    let d = build(&[4], 0.5);
    assert_eq!(d.partial(Part::Trunk, &ent).unwrap().to_string(), key_with(e, 4, 2));
}

#[test]
fn entries_pairs_singles_and_repeats() {
    let k = "A".repeat(30);
    let d = Dictionary::build(
        [
            motion(1, Part::RightArm, Some("SeikenChudanTsuki > ChudanYokoUke"), &k),
            motion(2, Part::RightArm, Some("Chudan Chudan Tsuki"), &k),
            motion(3, Part::RightArm, Some("Kamae"), &k),
            motion(4, Part::RightArm, Some("Tsuki Tsuki > Kamae"), &k),
            motion(5, Part::RightArm, None, &k),
        ],
        P,
        0.5,
    );
    let formed: Vec<String> = d.entries(Part::RightArm).map(|(e, _)| e.to_string()).collect();
    assert_eq!(
        formed,
        ["chudan+seiken", "chudan+tsuki", "chudan+uke", "chudan+yoko", "kamae", "seiken+tsuki", "tsuki", "uke+yoko"]
    );
    let get = |e: &Entry| d.entry(Part::RightArm, e).map(|s| (s.count, s.formed));
    // chudan+tsuki: motion 1's start posture and motion 2 (repeat counts once).
    assert_eq!(get(&pair("tsuki", "chudan")), Some((2, 2)));
    // The word chudan is in motions 1 and 2 but never a posture alone: contained, not formed.
    assert_eq!(get(&Entry::single(w("chudan"))), Some((2, 0)));
    // tsuki alone: formed by motion 4's start posture, contained in 1, 2, 4.
    assert_eq!(get(&Entry::single(w("tsuki"))), Some((3, 1)));
    // kamae: motions 3 and 4.
    assert_eq!(get(&Entry::single(w("kamae"))), Some((2, 2)));
    // Across postures is not an entry.
    assert_eq!(get(&pair("seiken", "uke")), None);
    assert_eq!(d.vocabulary().count("tsuki"), 3);
    assert_eq!(d.vocabulary().len(), 6);
    assert_eq!(d.teacher_count(Part::RightArm), 4);
    assert!(pair("tsuki", "chudan").is_contained_in(&Name::parse("Chudan Tsuki > Uke", None).unwrap()));
    assert!(!pair("tsuki", "uke").is_contained_in(&Name::parse("Chudan Tsuki > Uke", None).unwrap()));
    assert_eq!(Entry::parse("tsuki+chudan"), Some(pair("chudan", "tsuki")));
    assert_eq!(Entry::parse("kamae"), Some(Entry::single(w("kamae"))));
    assert_eq!(Entry::parse("a+b+c"), None);
    // Teacher names are split without a vocabulary: canonical text.
    let names: Vec<_> = d.teacher_names(Part::RightArm).collect();
    assert_eq!(names[0], ("chudan chudan tsuki", 1));
}

#[test]
fn one_motion_counts_once_per_entry() {
    let k = "B".repeat(30);
    // No '>': the name is both postures, but counted once.
    let d = Dictionary::build([motion(1, Part::Legs, Some("KibaDachi"), &k)], P, 0.5);
    assert_eq!(d.entry(Part::Legs, &pair("kiba", "dachi")).unwrap().count, 1);
    // The same pair in both postures: once.
    let d = Dictionary::build([motion(1, Part::Legs, Some("KibaDachi > DachiKiba"), &k)], P, 0.5);
    assert_eq!(d.entry(Part::Legs, &pair("kiba", "dachi")).unwrap().count, 1);
}

#[test]
fn bad_teacher_motions_are_skipped() {
    let mut d = Dictionary::new(P, 0.5);
    assert!(!d.add(&motion(1, Part::Head, None, &"A".repeat(30))).unwrap());
    assert!(matches!(d.add(&motion(2, Part::Head, Some("!!"), &"A".repeat(30))), Err(DictionaryError::Name { .. })));
    let mut m = motion(3, Part::Head, Some("Kamae"), &"A".repeat(30));
    m.key = Key::parse(&"A".repeat(60), P).unwrap();
    assert!(d.add(&m).unwrap());
    let e = d.add(&motion(4, Part::Head, Some("Kamae"), &"A".repeat(30))).unwrap_err();
    assert!(e.to_string().contains("have 60"), "{e}");
    // A level not below m.
    let mut m = motion(5, Part::Legs, Some("Kamae"), &"A".repeat(30));
    m.key = Key::from_levels(vec![7; 30], 8).unwrap();
    assert!(d.add(&m).unwrap_err().to_string().contains("not below m = 5"));
    let d = Dictionary::build([motion(2, Part::Head, Some("> x"), &"A".repeat(30))], P, 0.5);
    assert_eq!(d.skipped().len(), 1);
    assert_eq!(d.skipped()[0].id, MotionId(2));
}

#[test]
fn removing_what_was_not_added_changes_nothing() {
    let k = "A".repeat(30);
    let mut d = Dictionary::build([motion(1, Part::Head, Some("Kamae"), &k)], P, 0.5);
    let e = d.remove(&motion(2, Part::Head, Some("ShomenMuku"), &k)).unwrap_err();
    assert!(matches!(e, DictionaryError::NotCounted { .. }), "{e}");
    assert_eq!(d.entry(Part::Head, &Entry::single(w("kamae"))).unwrap().count, 1);
    assert!(d.remove(&motion(1, Part::Head, Some("Kamae"), &k)).unwrap());
    assert_eq!(d.entries(Part::Head).count(), 0);
    assert!(d.vocabulary().is_empty());
    assert_eq!(d.teacher_count(Part::Head), 0);
}

/// Same entries, counts, sums (to float error), names and vocabulary.
fn assert_same(a: &Dictionary, b: &Dictionary) {
    for part in Part::ALL {
        let pa = &a.parts[part.index()];
        let pb = &b.parts[part.index()];
        assert_eq!(pa.entries.keys().collect::<Vec<_>>(), pb.entries.keys().collect::<Vec<_>>(), "{part}");
        for (e, sa) in &pa.entries {
            let sb = &pb.entries[e];
            assert_eq!((sa.count, sa.formed), (sb.count, sb.formed), "{part} {e}");
            for (x, y) in sa.sums.iter().zip(&sb.sums) {
                let (x, y) = match (x, y) {
                    (Sums::Linear { sum, sum_sq }, Sums::Linear { sum: s2, sum_sq: q2 }) => {
                        ([*sum, *sum_sq], [*s2, *q2])
                    }
                    (Sums::Angle { sum_cos, sum_sin }, Sums::Angle { sum_cos: c2, sum_sin: s2 }) => {
                        ([*sum_cos, *sum_sin], [*c2, *s2])
                    }
                    _ => panic!("{part} {e}: element kinds differ"),
                };
                assert!((x[0] - y[0]).abs() < 1e-9 && (x[1] - y[1]).abs() < 1e-9, "{part} {e}: {x:?} {y:?}");
            }
            assert_eq!(a.partial(part, e), b.partial(part, e), "{part} {e}");
        }
        assert_eq!(pa.names, pb.names, "{part}");
    }
    assert_eq!(a.vocabulary(), b.vocabulary());
}

const WORDS: [&str; 6] = ["Seiken", "Chudan", "Tsuki", "Yoko", "Uke", "Kamae"];

fn arb_name() -> impl Strategy<Value = String> {
    let posture = proptest::collection::vec(0..WORDS.len(), 1..4)
        .prop_map(|ix| ix.into_iter().map(|i| WORDS[i]).collect::<String>());
    (posture.clone(), proptest::option::of(posture)).prop_map(|(s, e)| match e {
        Some(e) => format!("{s} > {e}"),
        None => s,
    })
}

fn arb_motion() -> impl Strategy<Value = MotionRecord> {
    (proptest::option::of(arb_name()), 0..3usize, proptest::collection::vec(0u8..5, 30)).prop_map(
        |(name, part, levels)| {
            let mut m = motion(0, [Part::Head, Part::RightArm, Part::Legs][part], name.as_deref(), &"A".repeat(30));
            m.key = Key::from_levels(levels, 5).unwrap();
            m
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Adding one by one (in another order), or adding extra motions and then removing them,
    /// gives the dictionary built at once.
    #[test]
    fn incremental_equals_rebuild(
        ms in proptest::collection::vec(arb_motion(), 0..12),
        extra in proptest::collection::vec(arb_motion(), 0..6),
    ) {
        let built = Dictionary::build(&ms, P, 0.5);
        let mut inc = Dictionary::new(P, 0.5);
        for (i, m) in extra.iter().enumerate() {
            inc.add(m).unwrap();
            if i < ms.len() {
                inc.add(&ms[ms.len() - 1 - i]).unwrap();
            }
        }
        for m in ms.iter().rev().skip(extra.len()) {
            inc.add(m).unwrap();
        }
        for m in &extra {
            inc.remove(m).unwrap();
        }
        assert_same(&inc, &built);
    }

    /// Renaming is subtracting the old name and adding the new one.
    #[test]
    fn rename_equals_rebuild(ms in proptest::collection::vec(arb_motion(), 1..10), which in 0..10usize, to in arb_name()) {
        let mut d = Dictionary::build(&ms, P, 0.5);
        let i = which % ms.len();
        let mut renamed = ms.clone();
        renamed[i].name = Some(to);
        d.remove(&ms[i]).unwrap();
        d.add(&renamed[i]).unwrap();
        assert_same(&d, &Dictionary::build(&renamed, P, 0.5));
    }
}

// ---- with a store ----

fn key_text(l: u8) -> Key {
    Key::parse(&((b'A' + l) as char).to_string().repeat(30), P).unwrap()
}

fn add(store: &Store, take: TakeId, part: Part, name: Option<&str>, l: u8) -> MotionId {
    store
        .add_motion(NewMotion {
            take,
            part,
            start: 0,
            end: 10,
            source: BoundarySource::Label,
            key: key_text(l),
            values: Vec::new(),
            name: name.map(|n| NameEntry { name: n.into(), uid: None, ms: 1 }),
        })
        .unwrap()
}

fn take(store: &Store) -> TakeId {
    store
        .begin_take(
            "actor",
            None,
            TakeSource::Live { port: "/dev/null".into() },
            None,
            &crate::site::SiteMap::default(),
            None,
        )
        .unwrap()
}

#[test]
fn persists_across_reopen() {
    let dir = tempfile::tempdir().unwrap();
    let before = {
        let store = Store::open(dir.path()).unwrap();
        let t = take(&store);
        add(&store, t, Part::RightArm, Some("SeikenChudanTsuki > ChudanYokoUke"), 1);
        add(&store, t, Part::RightArm, Some("SeikenJodanTsuki"), 2);
        add(&store, t, Part::Legs, Some("ZenkutsuDachi"), 3);
        add(&store, t, Part::Legs, None, 4);
        let (d, report) = Dictionary::open_report(&store, 0.5).unwrap();
        assert_eq!(report.rebuilt.as_deref(), Some("none stored"));
        assert_eq!(d.teacher_count(Part::RightArm), 2);
        d
    };
    let store = Store::open(dir.path()).unwrap();
    let loaded = Dictionary::load(&store, 0.5).unwrap().expect("stored");
    assert_same(&loaded, &before);
    let (opened, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert_eq!(report, SyncReport::default());
    assert_same(&opened, &before);
}

#[test]
fn renaming_through_the_dictionary_keeps_it_consistent() {
    let dir = tempfile::tempdir().unwrap();
    {
        let store = Store::open(dir.path()).unwrap();
        let t = take(&store);
        let a = add(&store, t, Part::RightArm, Some("SeikenChudanTsuki"), 1);
        let b = add(&store, t, Part::RightArm, None, 3);
        add(&store, t, Part::RightArm, Some("SeikenChudanTsuki"), 1);
        let mut d = Dictionary::open(&store, 0.5).unwrap();
        // Rename a named motion, name an unnamed one.
        d.name_motion(&store, a, "ChudanYokoUke", Some(5), 10).unwrap();
        d.name_motion(&store, b, "seiken_chudan_tsuki", None, 11).unwrap();
        assert_eq!(store.motion(a).unwrap().unwrap().name.as_deref(), Some("ChudanYokoUke"));
        assert_same(&d, &Dictionary::from_store(&store, 0.5).unwrap());
        let st = d.entry(Part::RightArm, &pair("seiken", "chudan")).unwrap();
        assert_eq!(st.count, 2);
        // Levels 1 and 3: variance 1 → '-' everywhere.
        assert!(d.partial(Part::RightArm, &pair("seiken", "tsuki")).unwrap().is_blank());
        // A name without motion words is refused, nothing written.
        let e = d.name_motion(&store, a, "!!", None, 12).unwrap_err();
        assert!(matches!(e, DictionaryError::Name { .. }), "{e}");
        assert_eq!(store.motion(a).unwrap().unwrap().name.as_deref(), Some("ChudanYokoUke"));
        // A missing motion.
        assert!(d.name_motion(&store, MotionId(999), "Kamae", None, 13).is_err());
    }
    // The renames persisted.
    let store = Store::open(dir.path()).unwrap();
    let loaded = Dictionary::load(&store, 0.5).unwrap().unwrap();
    assert_same(&loaded, &Dictionary::from_store(&store, 0.5).unwrap());
    assert_eq!(
        loaded.teacher_names(Part::RightArm).collect::<Vec<_>>(),
        [("chudan yoko uke", 1), ("seiken chudan tsuki", 2)]
    );
}

#[test]
fn catches_up_with_imports_discards_and_purges() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let t1 = take(&store);
    add(&store, t1, Part::Head, Some("ShomenMuku"), 0);
    let d = Dictionary::open(&store, 0.5).unwrap();
    assert_eq!(d.teacher_count(Part::Head), 1);
    // An import adds teacher motions behind the dictionary's back.
    let t2 = take(&store);
    add(&store, t2, Part::Head, Some("MigiMuku"), 1);
    add(&store, t2, Part::Head, Some("ShomenMuku"), 0);
    add(&store, t2, Part::Head, None, 0);
    let (d, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert_eq!((report.added, report.removed, report.rebuilt.clone()), (2, 0, None));
    assert_same(&d, &Dictionary::from_store(&store, 0.5).unwrap());
    assert_eq!(d.teacher_count(Part::Head), 3);
    // A discarded take is subtracted.
    store.discard_take(t2).unwrap();
    let (d, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert_eq!((report.added, report.removed, report.rebuilt.clone()), (0, 2, None));
    assert_same(&d, &Dictionary::from_store(&store, 0.5).unwrap());
    assert_eq!(d.teacher_count(Part::Head), 1);
    assert!(!d.vocabulary().contains("migi"));
    // Naming a motion of a discarded take leaves the dictionary alone.
    let mut d = d;
    let hidden = store.motions_of_take(t2).unwrap()[2].id;
    d.name_motion(&store, hidden, "UeMuku", None, 5).unwrap();
    assert!(!d.vocabulary().contains("ue"));
    // A take purged before the dictionary saw it discarded: rebuilt.
    let t3 = take(&store);
    add(&store, t3, Part::Head, Some("UeMuku"), 2);
    let d = Dictionary::open(&store, 0.5).unwrap();
    assert!(d.vocabulary().contains("ue"));
    store.discard_take(t3).unwrap();
    store.purge_take(t3).unwrap();
    let (d, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert!(report.rebuilt.unwrap().contains("purged"));
    assert!(!d.vocabulary().contains("ue"));
    assert_same(&d, &Dictionary::from_store(&store, 0.5).unwrap());
}

#[test]
fn rebuilds_after_rekeying_a_cut_short_naming_or_corruption() {
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let t = take(&store);
    let id = add(&store, t, Part::Trunk, Some("Kamae"), 1);
    let d = Dictionary::open(&store, 0.5).unwrap();
    // A naming cut short between the pending mark and the dictionary's batch.
    d.write_meta(&store, Some(id)).unwrap();
    assert!(Dictionary::load(&store, 0.5).unwrap().is_none());
    let (_, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert!(report.rebuilt.unwrap().contains("cut short"));
    assert!(Dictionary::load(&store, 0.5).unwrap().is_some());
    // Re-keyed with other parameters.
    store.set_params(KeyParams { n: 5, m: 7 }, Ranges::default()).unwrap();
    let (d, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert!(report.rebuilt.unwrap().contains("key parameters"));
    assert_eq!(d.params().m, 7);
    let (_, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert_eq!(report.rebuilt, None);
    // A record that does not decode: load says so, open rebuilds.
    store.write_dictionary(vec![(vec![3, TAG_ENTRY, b'x'], Some(vec![0xff; 3]))], false).unwrap();
    let e = Dictionary::load(&store, 0.5).unwrap_err();
    assert!(e.to_string().contains("corrupt dictionary record"), "{e}");
    let (d, report) = Dictionary::open_report(&store, 0.5).unwrap();
    assert!(report.rebuilt.unwrap().contains("corrupt"));
    assert_eq!(d.teacher_count(Part::Trunk), 1);
    assert!(Dictionary::load(&store, 0.5).unwrap().is_some());
}
