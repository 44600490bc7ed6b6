//! Search tests: each mode by hand, tie-breaking, body search, search by example, and a property
//! test holding the index (and the scan) to a naive linear reference through inserts and removes.

use super::*;
use crate::key::{Key, KeyParams};
use crate::pattern::Pattern;
use crate::store::{BoundarySource, MotionRecord, TakeId};
use proptest::prelude::*;
use std::collections::{BTreeMap, HashMap};

const P: KeyParams = KeyParams { n: 5, m: 5 };

fn rec(id: u64, part: Part, take: u64, start: u64, key: &str) -> MotionRecord {
    MotionRecord::for_test(id, take, part, (start, start + 30), key, P, None)
}

fn pat(s: &str) -> Pattern {
    Pattern::parse(s, P).unwrap()
}

fn ids(h: &[Hit]) -> Vec<u64> {
    h.iter().map(|h| h.id.0).collect()
}

/// 30 letters: X Y Z (positions) then Rx Ry Rz (angles), 5 each.
const BASE: &str = "CCCCCCCCCCCCCCCAAAAAAAAAAAAAAA";

/// `BASE` with element `e` set to letter `c`.
fn with(mut k: Vec<u8>, e: usize, c: u8) -> Vec<u8> {
    k[e] = c;
    k
}

fn key_str(k: &[u8]) -> String {
    String::from_utf8(k.to_vec()).unwrap()
}

fn one_part_index() -> Index {
    let b = BASE.as_bytes().to_vec();
    let motions = [
        rec(1, Part::RightArm, 1, 0, BASE),
        rec(2, Part::RightArm, 1, 30, &key_str(&with(b.clone(), 0, b'D'))), // position +1
        rec(3, Part::RightArm, 1, 60, &key_str(&with(b.clone(), 0, b'A'))), // position −2
        rec(4, Part::RightArm, 1, 90, &key_str(&with(b.clone(), 15, b'E'))), // angle A→E: 1 apart
        rec(5, Part::RightArm, 1, 120, &key_str(&with(b.clone(), 15, b'C'))), // angle A→C: 2 apart
        rec(6, Part::Head, 1, 0, BASE),
    ];
    Index::build(P, motions.iter()).unwrap()
}

/// More than two 2^16-slot chunks in one part, slots in key order (`build`) and in id order
/// (`insert`): the bitmaps span several containers and the first condition is chosen by span.
#[test]
fn index_matches_the_scan_across_containers() {
    use rand::{Rng, SeedableRng};
    let mut rng = rand::rngs::SmallRng::seed_from_u64(7);
    let protos: Vec<Vec<u8>> = (0..40).map(|_| (0..30).map(|_| rng.gen_range(0..5)).collect()).collect();
    let mut motions = Vec::new();
    let mut scan = Scan::new(P);
    for id in 1..=140_000u64 {
        let proto = &protos[rng.gen_range(0..protos.len())];
        let key: Vec<u8> = proto.iter().map(|&l| if rng.gen_bool(0.2) { rng.gen_range(0..5) } else { l }).collect();
        scan.push(MotionId(id), Part::Legs, &key).unwrap();
        motions.push(MotionRecord {
            key: Key::from_levels(key, 5).unwrap(),
            ..rec(id, Part::Legs, 1 + id / 1000, (id % 1000) * 30, BASE)
        });
    }
    let built = Index::build(P, motions.iter()).unwrap();
    let mut inserted = Index::new(P);
    for m in &motions {
        inserted.insert(m).unwrap();
    }
    for proto in protos.iter().take(8) {
        let p = Pattern::new(proto.iter().map(|&l| (!rng.gen_bool(0.2)).then_some(l)).collect());
        for mode in [Mode::Exact, Mode::Within(1), Mode::Ranked(10)] {
            let want = scan.search(Part::Legs, &p, mode).unwrap();
            assert!(mode != Mode::Within(1) || want.len() > 10, "a query that finds something");
            assert_eq!(built.search(Part::Legs, &p, mode).unwrap(), want, "built, {p} {mode}");
            assert_eq!(inserted.search(Part::Legs, &p, mode).unwrap(), want, "inserted, {p} {mode}");
        }
    }
}

#[test]
fn build_keeps_the_last_record_of_an_id() {
    let b = BASE.as_bytes().to_vec();
    let other = key_str(&with(b, 0, b'E'));
    let ix = Index::build(P, [rec(1, Part::Head, 1, 0, BASE), rec(1, Part::Head, 1, 0, &other)]).unwrap();
    assert_eq!(ix.len(), 1);
    assert!(ix.search(Part::Head, &pat(BASE), Mode::Exact).unwrap().is_empty());
    assert_eq!(ids(&ix.search(Part::Head, &pat(&other), Mode::Exact).unwrap()), vec![1]);
}

#[test]
fn index_is_shareable_across_threads() {
    fn send_sync<T: Send + Sync>() {}
    send_sync::<Index>();
    send_sync::<SearchError>();
}

#[test]
fn huge_k_returns_everything() {
    let ix = one_part_index();
    let mut scan = Scan::new(P);
    for (id, key) in [(1u64, BASE), (2, BASE)] {
        scan.push(MotionId(id), Part::RightArm, Key::parse(key, P).unwrap().levels()).unwrap();
    }
    assert_eq!(ix.search(Part::RightArm, &pat(BASE), Mode::Ranked(usize::MAX)).unwrap().len(), 5);
    assert_eq!(ix.by_example(MotionId(1), Mode::Ranked(usize::MAX)).unwrap().len(), 4);
    assert_eq!(scan.search(Part::RightArm, &pat(BASE), Mode::Ranked(usize::MAX)).unwrap().len(), 2);
    assert_eq!(ix.search(Part::RightArm, &pat(BASE), Mode::Within(255)).unwrap().len(), 5);
    // ranked:0 cannot be parsed, but can be built: nothing.
    assert!(ix.search(Part::RightArm, &pat(BASE), Mode::Ranked(0)).unwrap().is_empty());
    assert!(scan.search(Part::RightArm, &pat(BASE), Mode::Ranked(0)).unwrap().is_empty());
}

#[test]
fn exact_is_the_papers_rule_ignoring_dashes() {
    let ix = one_part_index();
    assert_eq!(ids(&ix.search(Part::RightArm, &pat(BASE), Mode::Exact).unwrap()), vec![1]);
    // '-' at elements 0 and 15: the differences there no longer count.
    let mut p = BASE.as_bytes().to_vec();
    p[0] = b'-';
    p[15] = b'-';
    let hits = ix.search(Part::RightArm, &pat(&key_str(&p)), Mode::Exact).unwrap();
    assert_eq!(ids(&hits), vec![1, 2, 3, 4, 5]);
    assert!(hits.iter().all(|h| h.distance == 0.0));
    // Another part's motions never appear.
    assert_eq!(ids(&ix.search(Part::Head, &pat(BASE), Mode::Exact).unwrap()), vec![6]);
    assert!(ix.search(Part::Legs, &pat(BASE), Mode::Exact).unwrap().is_empty());
}

#[test]
fn within_is_circular_on_angles_and_linear_on_positions() {
    let ix = one_part_index();
    let w1 = ix.search(Part::RightArm, &pat(BASE), Mode::Within(1)).unwrap();
    // 2: position 1 off; 4: angle E vs A, 1 apart across 2π. Not 3 (position 2 off), not 5.
    assert_eq!(ids(&w1), vec![1, 2, 4]);
    assert_eq!(w1[1].distance, 1.0 / 30.0);
    let w2 = ix.search(Part::RightArm, &pat(BASE), Mode::Within(2)).unwrap();
    assert_eq!(ids(&w2), vec![1, 2, 4, 3, 5]); // by distance, then id
    assert_eq!(w2[3].distance, 2.0 / 30.0);
}

#[test]
fn ranked_orders_by_mean_distance_then_id() {
    let ix = one_part_index();
    let r = ix.search(Part::RightArm, &pat(BASE), Mode::Ranked(3)).unwrap();
    assert_eq!(ids(&r), vec![1, 2, 4]);
    assert_eq!(r.iter().map(|h| h.distance).collect::<Vec<_>>(), vec![0.0, 1.0 / 30.0, 1.0 / 30.0]);
    let all = ix.search(Part::RightArm, &pat(BASE), Mode::Ranked(100)).unwrap();
    assert_eq!(ids(&all), vec![1, 2, 4, 3, 5]);
    // The mean is over the defined elements only: 15 defined, one of them 1 off.
    let half = format!("{}{}", &BASE[..15], "-".repeat(15));
    let r = ix.search(Part::RightArm, &pat(&half), Mode::Ranked(5)).unwrap();
    assert_eq!(ids(&r), vec![1, 4, 5, 2, 3]);
    assert_eq!(r[3].distance, 1.0 / 15.0);
}

#[test]
fn ties_are_broken_by_id_whatever_the_insertion_order() {
    // Identical keys inserted in descending id order, then one removed and re-added.
    let mut ix = Index::new(P);
    for id in [9, 3, 7, 1, 5] {
        ix.insert(&rec(id, Part::Legs, 1, id * 30, BASE)).unwrap();
    }
    ix.remove(MotionId(3));
    ix.insert(&rec(3, Part::Legs, 2, 0, BASE)).unwrap();
    assert_eq!(ids(&ix.search(Part::Legs, &pat(BASE), Mode::Ranked(3)).unwrap()), vec![1, 3, 5]);
    assert_eq!(ids(&ix.search(Part::Legs, &pat(BASE), Mode::Exact).unwrap()), vec![1, 3, 5, 7, 9]);
    assert_eq!(ids(&ix.search(Part::Legs, &pat(BASE), Mode::Within(1)).unwrap()), vec![1, 3, 5, 7, 9]);
}

#[test]
fn nearest_assigns_each_motion_to_its_nearest_name() {
    let ix = one_part_index();
    let b = BASE.as_bytes().to_vec();
    let names = vec![
        ("base".to_string(), pat(BASE)),
        ("low_x".to_string(), pat(&key_str(&with(b.clone(), 0, b'A')))),
        ("angle".to_string(), pat(&key_str(&with(b.clone(), 15, b'D')))),
        ("blank".to_string(), pat(&"-".repeat(30))),
    ];
    let got = |n: &str, r: f32| ids(&ix.search_nearest(Part::RightArm, n, &names, r).unwrap());
    // 1: base 0. 2 (X=D): base 1, low_x 3 → base. 3 (X=A): low_x. 4 (Rx=E): base 1, angle 1 → tie:
    // both. 5 (Rx=C): base 2, angle 1 → angle.
    assert_eq!(got("base", f32::INFINITY), vec![1, 2, 4]);
    assert_eq!(got("low_x", f32::INFINITY), vec![3]);
    assert_eq!(got("angle", f32::INFINITY), vec![4, 5]);
    assert_eq!(got("base", 0.0), vec![1]);
    assert_eq!(got("angle", 1.0 / 30.0), vec![4, 5]);
    assert!(matches!(
        ix.search_nearest(Part::RightArm, "nobody", &names, 1.0),
        Err(SearchError::UnknownName(n)) if n == "nobody"
    ));
    assert!(matches!(ix.search_nearest(Part::RightArm, "blank", &names, 1.0), Err(SearchError::BlankPattern { .. })));
    assert!(matches!(ix.search_nearest(Part::RightArm, "base", &names, -1.0), Err(SearchError::BadReject(_))));
    assert!(matches!(
        ix.search(Part::RightArm, &pat(BASE), Mode::Nearest { reject: 1.0 }),
        Err(SearchError::NearestNeedsNames(_))
    ));
}

#[test]
fn errors_say_what_is_wrong() {
    let ix = one_part_index();
    let p2 = KeyParams { n: 5, m: 5 };
    let long = Pattern::parse(&format!("{BASE}{BASE}"), p2).unwrap();
    let e = ix.search(Part::RightArm, &long, Mode::Exact).unwrap_err();
    assert!(matches!(e, SearchError::PatternLength { got: 60, want: 30, .. }), "{e}");
    assert_eq!(e.to_string(), "the pattern has 60 elements but right_arm keys have 30");
    let short = Pattern::new(vec![Some(0); 7]);
    assert!(matches!(ix.search(Part::RightArm, &short, Mode::Exact), Err(SearchError::PatternShape { got: 7, .. })));
    let high = Pattern::new(vec![Some(7); 30]);
    assert!(matches!(ix.search(Part::RightArm, &high, Mode::Exact), Err(SearchError::PatternLevel { level: 7, .. })));
    let blank = pat(&"-".repeat(30));
    assert!(ix.search(Part::RightArm, &blank, Mode::Exact).unwrap_err().to_string().contains("all '-'"));
    let e: SearchError = "arms".parse::<Part>().unwrap_err().into();
    assert_eq!(e.to_string(), "unknown part 'arms' (head, right_arm, left_arm, trunk, legs)");
    // Keys that do not fit the part's layout are refused, the index unchanged.
    let mut ix = one_part_index();
    let mut bad = rec(50, Part::RightArm, 1, 0, BASE);
    bad.key = Key::from_levels(vec![0; 60], 5).unwrap();
    assert!(matches!(ix.insert(&bad), Err(SearchError::KeyLength { got: 60, want: 30, .. })));
    bad.key = Key::from_levels(vec![9; 30], 10).unwrap();
    assert!(matches!(ix.insert(&bad), Err(SearchError::BadKey { .. })));
    assert_eq!(ix.len(), 6);
    // The only motion of a part may change length (re-keyed with more sites).
    let mut head = rec(6, Part::Head, 1, 0, BASE);
    head.key = Key::from_levels(vec![1; 60], 5).unwrap();
    ix.insert(&head).unwrap();
    assert_eq!(ix.key_len(Part::Head), Some(60));
}

#[test]
fn remove_and_rekey_update_the_index() {
    let mut ix = one_part_index();
    assert!(ix.remove(MotionId(1)));
    assert!(!ix.remove(MotionId(1)));
    assert!(ix.search(Part::RightArm, &pat(BASE), Mode::Exact).unwrap().is_empty());
    // Re-keying motion 2 to BASE: replaced in place, the id kept.
    ix.insert(&rec(2, Part::RightArm, 1, 30, BASE)).unwrap();
    assert_eq!(ids(&ix.search(Part::RightArm, &pat(BASE), Mode::Exact).unwrap()), vec![2]);
    assert_eq!(ix.len(), 5);
    assert_eq!(ix.remove_take(TakeId(1)), 5);
    assert!(ix.is_empty());
    assert_eq!(ix.key_len(Part::RightArm), None);
}

#[test]
fn by_example_excludes_the_example_itself() {
    let ix = one_part_index();
    let r = ix.by_example(MotionId(1), Mode::Ranked(2)).unwrap();
    assert_eq!(ids(&r), vec![2, 4]);
    assert_eq!(r[0].distance, 1.0 / 30.0);
    // Even when other motions tie with it at distance 0 and have lower ids.
    let mut ix = Index::new(P);
    for id in 1..=4 {
        ix.insert(&rec(id, Part::Trunk, 1, id * 30, BASE)).unwrap();
    }
    assert_eq!(ids(&ix.by_example(MotionId(4), Mode::Ranked(2)).unwrap()), vec![1, 2]);
    assert_eq!(ids(&ix.by_example(MotionId(2), Mode::Ranked(9)).unwrap()), vec![1, 3, 4]);
    assert_eq!(ids(&ix.by_example(MotionId(3), Mode::Exact).unwrap()), vec![1, 2, 4]);
    assert!(matches!(ix.by_example(MotionId(99), Mode::Exact), Err(SearchError::NoMotion(MotionId(99)))));
}

#[test]
fn knn_votes_with_the_nearest_teacher_motions() {
    let ix = one_part_index();
    let b = BASE.as_bytes().to_vec();
    let teachers = vec![
        ("still".to_string(), pat(BASE)),
        ("still".to_string(), pat(&key_str(&with(b.clone(), 0, b'D')))),
        ("low".to_string(), pat(&key_str(&with(b.clone(), 0, b'A')))),
        ("turn".to_string(), pat(&key_str(&with(b.clone(), 15, b'D')))),
        ("nothing".to_string(), pat(&"-".repeat(30))),
    ];
    let got = |n: &str, k: usize| ids(&ix.search_knn(Part::RightArm, n, &teachers, k).unwrap());
    // k = 1. 1, 2: a "still" teacher at 0. 3 (X=A): "low" at 0. 4 (Rx=E): "still" and "turn" both
    // 1 away, a tie: both. 5 (Rx=C): "turn" 1 away, "still" 2.
    assert_eq!(got("still", 1), vec![1, 2, 4]);
    assert_eq!(got("low", 1), vec![3]);
    assert_eq!(got("turn", 1), vec![4, 5]);
    // k = 3: the two "still" teachers are among the three nearest of every motion (teachers tied
    // with the third vote too), so "still" wins everywhere; sorted by the nearest "still" teacher.
    assert_eq!(got("still", 3), vec![1, 2, 4, 3, 5]);
    assert!(got("low", 3).is_empty());
    // An all-'-' teacher does not vote; its name is known but never wins.
    assert!(got("nothing", 1).is_empty());
    let hits = ix.search_knn(Part::RightArm, "turn", &teachers, 1).unwrap();
    assert_eq!(hits[0].distance, 1.0 / 30.0);
    // The scan agrees.
    let mut scan = Scan::new(P);
    for (id, key) in [(1, BASE.to_string()), (3, key_str(&with(b, 0, b'A')))] {
        scan.push(MotionId(id), Part::RightArm, Key::parse(&key, P).unwrap().levels()).unwrap();
    }
    assert_eq!(ids(&scan.search_knn(Part::RightArm, "still", &teachers, 1).unwrap()), vec![1]);
    assert_eq!(ids(&scan.search_knn(Part::RightArm, "low", &teachers, 1).unwrap()), vec![3]);
    // Errors.
    assert!(matches!(
        ix.search_knn(Part::RightArm, "nobody", &teachers, 1),
        Err(SearchError::UnknownName(n)) if n == "nobody"
    ));
    assert!(matches!(ix.search_knn(Part::RightArm, "still", &teachers, 0), Err(SearchError::BadKnn)));
    assert!(matches!(scan.search_knn(Part::RightArm, "still", &teachers, 0), Err(SearchError::BadKnn)));
    assert!(matches!(ix.search(Part::RightArm, &pat(BASE), Mode::Knn(1)), Err(SearchError::KnnNeedsTeachers(_))));
    assert!(matches!(scan.search(Part::RightArm, &pat(BASE), Mode::Knn(1)), Err(SearchError::KnnNeedsTeachers(_))));
    assert!(matches!(ix.by_example(MotionId(1), Mode::Knn(1)), Err(SearchError::KnnNeedsTeachers(_))));
    let short = vec![("still".to_string(), Pattern::new(vec![Some(0); 60]))];
    assert!(matches!(ix.search_knn(Part::RightArm, "still", &short, 1), Err(SearchError::PatternLength { .. })));
}

/// Two clips of take 1 cut for the whole body (frames 0..30, 30..60), plus per-part motions of
/// take 2 whose ranges differ (detected boundaries).
fn body_index() -> Index {
    let b = BASE.as_bytes().to_vec();
    let mut ix = Index::new(P);
    let mut id = 0;
    let mut add = |ix: &mut Index, part, take, start, key: &str| {
        id += 1;
        ix.insert(&rec(id, part, take, start, key)).unwrap();
    };
    for p in Part::ALL {
        add(&mut ix, p, 1, 0, BASE);
    }
    for p in Part::ALL {
        let k = if p == Part::Legs { key_str(&with(b.clone(), 3, b'D')) } else { BASE.to_string() };
        add(&mut ix, p, 1, 30, &k);
    }
    for (i, p) in Part::ALL.into_iter().enumerate() {
        add(&mut ix, p, 2, i as u64, BASE);
    }
    ix
}

#[test]
fn body_search_over_shared_ranges() {
    let ix = body_index();
    assert_eq!(ix.shared_ranges(), 2);
    let blank = pat(&"-".repeat(30));
    let q = |legs: &str| {
        vec![
            (Part::Head, pat(BASE)),
            (Part::RightArm, blank.clone()),
            (Part::Legs, pat(legs)),
            (Part::Trunk, pat(BASE)),
        ]
    };
    let starts = |h: &[BodyHit]| h.iter().map(|h| (h.span.take.0, h.span.start)).collect::<Vec<_>>();
    let exact = ix.search_body(&q(BASE), Mode::Exact).unwrap();
    assert_eq!(starts(&exact), vec![(1, 0)]);
    assert_eq!(exact[0].motions.len(), 5);
    assert_eq!(exact[0].motions[Part::Legs.index()], (Part::Legs, MotionId(5)));
    let within = ix.search_body(&q(BASE), Mode::Within(1)).unwrap();
    assert_eq!(starts(&within), vec![(1, 0), (1, 30)]);
    assert_eq!(within[1].distance, 1.0 / 30.0);
    // Ranked: summed distance over the taking parts (head, legs, trunk; the arm is all '-').
    let legs_d = key_str(&with(BASE.as_bytes().to_vec(), 3, b'D'));
    let ranked = ix.search_body(&q(&legs_d), Mode::Ranked(5)).unwrap();
    assert_eq!(starts(&ranked), vec![(1, 30), (1, 0)]);
    assert_eq!(ranked[1].distance, 1.0 / 30.0);
    // Nearest among body names.
    let names = vec![
        ("still".to_string(), q(BASE)),
        ("step".to_string(), vec![(Part::Legs, pat(&legs_d))]),
        ("nothing".to_string(), vec![(Part::Legs, blank.clone())]),
    ];
    assert_eq!(starts(&ix.search_body_nearest("still", &names, f32::INFINITY).unwrap()), vec![(1, 0)]);
    assert_eq!(starts(&ix.search_body_nearest("step", &names, f32::INFINITY).unwrap()), vec![(1, 30)]);
    assert!(matches!(ix.search_body_nearest("nothing", &names, 1.0), Err(SearchError::BlankBody)));
    // knn among whole-body teacher motions: the still range votes "still", the step range "step".
    let all = |legs: &str| Part::ALL.iter().map(|&p| (p, pat(if p == Part::Legs { legs } else { BASE }))).collect();
    let teachers: Vec<(String, Vec<(Part, Pattern)>)> = vec![
        ("still".to_string(), all(BASE)),
        ("step".to_string(), all(&legs_d)),
        ("nothing".to_string(), vec![(Part::Legs, blank.clone())]),
    ];
    let still = ix.search_body_knn("still", &teachers, 1).unwrap();
    assert_eq!(starts(&still), vec![(1, 0)]);
    assert_eq!(still[0].distance, 0.0);
    assert_eq!(starts(&ix.search_body_knn("step", &teachers, 1).unwrap()), vec![(1, 30)]);
    // k = 2 counts both teachers: one vote each, and the tie goes to the nearer teacher's name.
    assert_eq!(starts(&ix.search_body_knn("step", &teachers, 2).unwrap()), vec![(1, 30)]);
    assert_eq!(starts(&ix.search_body_knn("still", &teachers, 2).unwrap()), vec![(1, 0)]);
    assert!(ix.search_body_knn("nothing", &teachers, 1).unwrap().is_empty());
    assert!(matches!(ix.search_body_knn("nobody", &teachers, 1), Err(SearchError::UnknownName(_))));
    assert!(matches!(ix.search_body_knn("still", &teachers, 0), Err(SearchError::BadKnn)));
    assert!(matches!(ix.search_body(&q(BASE), Mode::Knn(1)), Err(SearchError::KnnNeedsTeachers(_))));
    // Errors.
    assert!(matches!(ix.search_body(&[(Part::Legs, blank.clone())], Mode::Exact), Err(SearchError::BlankBody)));
    assert!(matches!(
        ix.search_body(&[(Part::Legs, pat(BASE)), (Part::Legs, pat(BASE))], Mode::Exact),
        Err(SearchError::DuplicatePart { part: Part::Legs })
    ));
}

#[test]
fn body_search_without_shared_ranges_says_so() {
    let mut ix = body_index();
    // Removing one part's motion breaks a range; removing the other clip's legs breaks the last.
    ix.remove(MotionId(5));
    assert_eq!(ix.shared_ranges(), 1);
    ix.remove(MotionId(10));
    assert_eq!(ix.shared_ranges(), 0);
    let e = ix.search_body(&[(Part::Head, pat(BASE))], Mode::Exact).unwrap_err();
    assert!(matches!(e, SearchError::NoSharedRanges));
    assert!(e.to_string().contains("no time range is shared by all five parts"), "{e}");
    // Putting one back restores it.
    ix.insert(&rec(10, Part::Legs, 1, 30, BASE)).unwrap();
    assert_eq!(ix.shared_ranges(), 1);
    assert_eq!(ix.search_body(&[(Part::Head, pat(BASE))], Mode::Exact).unwrap().len(), 1);
    assert!(matches!(Index::new(P).search_body(&[], Mode::Exact), Err(SearchError::NoSharedRanges)));
}

#[test]
fn index_from_store_hides_discarded_takes() {
    use crate::store::{NewMotion, Store, TakeSource};
    let dir = tempfile::tempdir().unwrap();
    let store = Store::open(dir.path()).unwrap();
    let src = |p: &str| TakeSource::Live { port: p.into() };
    let a = store.begin_take("a", None, src("a"), None, &crate::site::SiteMap::default(), None).unwrap();
    let b = store.begin_take("b", None, src("b"), None, &crate::site::SiteMap::default(), None).unwrap();
    for take in [a, b] {
        store
            .add_motion(NewMotion {
                take,
                part: Part::Head,
                start: 0,
                end: 30,
                source: BoundarySource::Detected,
                key: Key::parse(BASE, P).unwrap(),
                values: Vec::new(),
                name: None,
            })
            .unwrap();
    }
    store.close_take(b).unwrap();
    store.discard_take(b).unwrap();
    let ix = Index::from_store(&store).unwrap();
    assert_eq!(ix.len(), 1);
    assert_eq!(ix.search(Part::Head, &pat(BASE), Mode::Exact).unwrap().len(), 1);
}

// ---- The property test: index = scan = a naive reference -------------------------------------

/// Head keys have two sites (24 letters at n = 2), the other parts one (12).
fn part_len(part: Part) -> usize {
    if part == Part::Head {
        24
    } else {
        12
    }
}

#[derive(Clone, Debug)]
struct Motion {
    part: Part,
    span: Span,
    key: Vec<u8>,
}

/// The naive distance of one element.
fn el_dist(a: u8, b: u8, e: usize, params: KeyParams) -> u32 {
    let d = (a as i32 - b as i32).unsigned_abs();
    if params.is_angle(e) {
        d.min(params.m as u32 - d)
    } else {
        d
    }
}

/// The naive reference: `(sum, defined)` of a pattern against a key.
fn naive_sum(p: &Pattern, key: &[u8], params: KeyParams) -> (u32, usize) {
    let mut s = 0;
    let mut n = 0;
    for (e, l) in p.levels().iter().enumerate() {
        if let Some(l) = *l {
            s += el_dist(l, key[e], e, params);
            n += 1;
        }
    }
    (s, n)
}

/// The largest element distance over the pattern's defined elements.
fn naive_max(p: &Pattern, key: &[u8], params: KeyParams) -> u32 {
    p.levels().iter().enumerate().filter_map(|(e, l)| l.map(|l| el_dist(l, key[e], e, params))).max().unwrap_or(0)
}

fn naive_hits(v: Vec<(u32, MotionId)>, n: usize) -> Vec<Hit> {
    let mut v = v;
    v.sort();
    v.into_iter().map(|(s, id)| Hit { id, distance: s as f32 / n as f32 }).collect()
}

fn naive_search(live: &BTreeMap<MotionId, Motion>, part: Part, p: &Pattern, mode: Mode, params: KeyParams) -> Vec<Hit> {
    let n = p.defined();
    let scored = live
        .iter()
        .filter(|(_, m)| m.part == part)
        .map(|(&id, m)| (naive_sum(p, &m.key, params).0, naive_max(p, &m.key, params), id));
    match mode {
        Mode::Exact => naive_hits(scored.filter(|x| x.1 == 0).map(|x| (0, x.2)).collect(), n),
        Mode::Within(k) => naive_hits(scored.filter(|x| x.1 <= k as u32).map(|x| (x.0, x.2)).collect(), n),
        Mode::Ranked(k) => {
            let mut h = naive_hits(scored.map(|x| (x.0, x.2)).collect(), n);
            h.truncate(k);
            h
        }
        Mode::Nearest { .. } | Mode::Knn(_) => unreachable!(),
    }
}

fn naive_nearest(
    live: &BTreeMap<MotionId, Motion>,
    part: Part,
    name: &str,
    names: &[(String, Pattern)],
    reject: f32,
    params: KeyParams,
) -> Vec<Hit> {
    let own = &names.iter().find(|(n, _)| n == name).unwrap().1;
    let v = live
        .iter()
        .filter(|(_, m)| m.part == part)
        .filter_map(|(&id, m)| {
            let (sx, nx) = naive_sum(own, &m.key, params);
            let beaten = names.iter().filter(|(n, p)| n != name && !p.is_blank()).any(|(_, p)| {
                let (s, n) = naive_sum(p, &m.key, params);
                (s as f64 / n as f64) < (sx as f64 / nx as f64)
            });
            (!beaten && sx as f32 / nx as f32 <= reject).then_some((sx, id))
        })
        .collect();
    naive_hits(v, own.defined())
}

/// The naive body reference: `None` for "no shared ranges".
fn naive_body(
    live: &BTreeMap<MotionId, Motion>,
    query: &[(Part, Pattern)],
    mode: Mode,
    params: KeyParams,
) -> Option<Vec<BodyHit>> {
    type ByPart<'a> = HashMap<Part, Vec<(MotionId, &'a Vec<u8>)>>;
    let mut spans: BTreeMap<Span, ByPart> = BTreeMap::new();
    for (&id, m) in live {
        spans.entry(m.span).or_default().entry(m.part).or_default().push((id, &m.key));
    }
    spans.retain(|_, e| e.len() == 5);
    if spans.is_empty() {
        return None;
    }
    let taking: Vec<&(Part, Pattern)> = query.iter().filter(|(_, p)| !p.is_blank()).collect();
    let k = match mode {
        Mode::Exact => Some(0),
        Mode::Within(k) => Some(k as u32),
        _ => None,
    };
    let mut hits = Vec::new();
    'span: for (span, e) in spans {
        let mut motions: Vec<(Part, MotionId)> =
            Part::ALL.iter().map(|&p| (p, e[&p].iter().map(|x| x.0).min().unwrap())).collect();
        let mut d = 0f64;
        for (part, p) in &taking {
            let best = e[part]
                .iter()
                .filter(|(_, key)| k.is_none_or(|k| naive_max(p, key, params) <= k))
                .map(|(id, key)| (naive_sum(p, key, params).0, *id))
                .min();
            let Some((s, id)) = best else { continue 'span };
            d += (s as f32 / p.defined() as f32) as f64;
            motions[part.index()].1 = id;
        }
        hits.push(BodyHit { span, distance: d as f32, motions });
    }
    hits.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.span.cmp(&b.span)));
    if let Mode::Ranked(k) = mode {
        hits.truncate(k);
    }
    Some(hits)
}

#[derive(Clone, Debug)]
enum Op {
    Insert { id: u64, part: Part, take: u64, start: u64, key: Vec<u8> },
    Remove { id: u64 },
    Check,
}

#[derive(Clone, Debug)]
struct Case {
    m: u8,
    ops: Vec<Op>,
    /// Per part, a few patterns (the names of `nearest`).
    patterns: Vec<(Part, Vec<Pattern>)>,
    modes: Vec<Mode>,
    reject: f32,
}

/// The reference of `knn:K`: every teacher's mean distance, the K nearest with ties at the K-th,
/// the names with most votes and among them those with the nearest teacher; sorted by the
/// nearest own teacher's mean, then id.
fn naive_knn(
    live: &BTreeMap<MotionId, Motion>,
    part: Part,
    name: &str,
    teachers: &[(String, Pattern)],
    k: usize,
    params: KeyParams,
) -> Vec<Hit> {
    let mut hits = Vec::new();
    for (&id, mo) in live.iter().filter(|(_, mo)| mo.part == part) {
        let mut d: Vec<(&str, u32, usize)> = teachers
            .iter()
            .filter(|(_, p)| !p.is_blank())
            .map(|(n, p)| {
                let (s, c) = naive_sum(p, &mo.key, params);
                (n.as_str(), s, c)
            })
            .collect();
        if d.is_empty() {
            continue;
        }
        let cmp =
            |a: &(&str, u32, usize), b: &(&str, u32, usize)| (a.1 as u64 * b.2 as u64).cmp(&(b.1 as u64 * a.2 as u64));
        d.sort_by(cmp);
        let kth = d[k.min(d.len()) - 1];
        let mut votes: BTreeMap<&str, usize> = BTreeMap::new();
        for t in d.iter().filter(|t| cmp(t, &kth).is_le()) {
            *votes.entry(t.0).or_default() += 1;
        }
        let best = votes.values().copied().max().unwrap_or(0);
        let nearest_of = |n: &str| d.iter().find(|t| t.0 == n).copied();
        let winners: Vec<&str> = votes.iter().filter(|(_, &v)| v == best).map(|(n, _)| *n).collect();
        let closest = winners.iter().filter_map(|n| nearest_of(n)).min_by(cmp).unwrap();
        if winners.contains(&name) && cmp(&nearest_of(name).unwrap(), &closest).is_eq() {
            let own = nearest_of(name).unwrap();
            hits.push(Hit { id, distance: (own.1 as f64 / own.2 as f64) as f32 });
        }
    }
    hits.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.id.cmp(&b.id)));
    hits
}

fn part_strategy() -> impl Strategy<Value = Part> {
    prop::sample::select(Part::ALL.to_vec())
}

/// Keys near a few per-part prototypes, so that matches, near misses and ties are common.
fn case_strategy() -> impl Strategy<Value = Case> {
    (3u8..=6).prop_flat_map(|m| {
        let protos = prop::collection::vec(prop::collection::vec(0..m, 24), 3);
        (Just(m), protos).prop_flat_map(move |(m, protos)| {
            let protos2 = protos.clone();
            let key = move |part: Part, which: usize, noise: Vec<(bool, u8)>| -> Vec<u8> {
                (0..part_len(part)).map(|e| if noise[e].0 { noise[e].1 } else { protos[which][e] }).collect()
            };
            let noise = prop::collection::vec((prop::bool::weighted(0.25), 0..m), 24);
            let op = prop_oneof![
                6 => (1u64..50, part_strategy(), 1u64..3, 0u64..3, 0usize..3, noise.clone()).prop_map(
                    move |(id, part, take, start, which, noise)| Op::Insert {
                        id, part, take, start: start * 10, key: key(part, which, noise)
                    }
                ),
                2 => (1u64..50).prop_map(|id| Op::Remove { id }),
                1 => Just(Op::Check),
            ];
            let pattern = move |part: Part, which: usize, mask: Vec<(u8, u8)>| -> Pattern {
                Pattern::new(
                    (0..part_len(part))
                        .map(|e| match mask[e].0 {
                            0 => None,
                            1 => Some(mask[e].1),
                            _ => Some(protos2[which][e]),
                        })
                        .collect(),
                )
            };
            let mask = prop::collection::vec((0u8..5, 0..m), 24);
            let names =
                (part_strategy(), prop::collection::vec((0usize..3, mask), 1..4)).prop_map(move |(part, ps)| {
                    (part, ps.into_iter().map(|(w, mask)| pattern(part, w, mask)).collect::<Vec<_>>())
                });
            let mode =
                prop_oneof![Just(Mode::Exact), (0u8..4).prop_map(Mode::Within), (1usize..12).prop_map(Mode::Ranked),];
            (
                Just(m),
                prop::collection::vec(op, 1..80),
                prop::collection::vec(names, 1..4),
                prop::collection::vec(mode, 1..4),
                prop_oneof![Just(f32::INFINITY), 0.0f32..2.0],
            )
                .prop_map(|(m, ops, patterns, modes, reject)| Case { m, ops, patterns, modes, reject })
        })
    })
}

/// Checks every query with the candidate sets read from bitmaps only, from keys as soon as
/// possible, and at the default switch.
fn check(ix: &mut Index, live: &BTreeMap<MotionId, Motion>, case: &Case) -> Result<(), TestCaseError> {
    for verify_at in [0, index::VERIFY_AT, u64::MAX] {
        ix.set_verify_at(verify_at);
        check_with(ix, live, case)?;
    }
    Ok(())
}

fn check_with(ix: &Index, live: &BTreeMap<MotionId, Motion>, case: &Case) -> Result<(), TestCaseError> {
    let params = ix.params();
    let mut scan = Scan::new(params);
    for (&id, mo) in live {
        scan.push(id, mo.part, &mo.key).unwrap();
    }
    prop_assert_eq!(ix.len(), live.len());
    for (part, pats) in &case.patterns {
        let names: Vec<(String, Pattern)> =
            pats.iter().enumerate().map(|(i, p)| (format!("n{i}"), p.clone())).collect();
        for (i, p) in pats.iter().enumerate() {
            if p.is_blank() {
                let blank = matches!(ix.search(*part, p, Mode::Exact), Err(SearchError::BlankPattern { .. }));
                prop_assert!(blank, "a blank pattern must be refused");
                continue;
            }
            for &mode in &case.modes {
                let want = naive_search(live, *part, p, mode, params);
                let got = ix.search(*part, p, mode).unwrap();
                prop_assert_eq!(&got, &want, "index, {} {} {}", part, p, mode);
                prop_assert_eq!(&scan.search(*part, p, mode).unwrap(), &want, "scan, {} {} {}", part, p, mode);
            }
            let name = format!("n{i}");
            let want = naive_nearest(live, *part, &name, &names, case.reject, params);
            let got = ix.search_nearest(*part, &name, &names, case.reject).unwrap();
            prop_assert_eq!(&got, &want, "index nearest:{} {} {}", case.reject, part, p);
            prop_assert_eq!(&scan.search_nearest(*part, &name, &names, case.reject).unwrap(), &want, "scan nearest");
        }
        // knn: the patterns as teacher motions, two names among them.
        let teachers: Vec<(String, Pattern)> =
            pats.iter().enumerate().map(|(i, p)| (format!("t{}", i % 2), p.clone())).collect();
        for k in [1, 2, 3] {
            for name in ["t0", "t1"] {
                if !teachers.iter().any(|(n, _)| n == name) {
                    continue;
                }
                let want = naive_knn(live, *part, name, &teachers, k, params);
                prop_assert_eq!(&ix.search_knn(*part, name, &teachers, k).unwrap(), &want, "index knn:{} {}", k, part);
                prop_assert_eq!(&scan.search_knn(*part, name, &teachers, k).unwrap(), &want, "scan knn:{} {}", k, part);
            }
        }
    }
    // Body: one query from the first pattern of each listed part.
    let mut query: Vec<(Part, Pattern)> = Vec::new();
    for (part, pats) in &case.patterns {
        if !query.iter().any(|(p, _)| p == part) {
            query.push((*part, pats[0].clone()));
        }
    }
    for &mode in &case.modes {
        let want = naive_body(live, &query, mode, params);
        match (ix.search_body(&query, mode), want) {
            (Err(SearchError::NoSharedRanges), None) => {}
            (Err(SearchError::BlankBody), Some(_)) => prop_assert!(query.iter().all(|(_, p)| p.is_blank())),
            (Ok(got), Some(want)) => prop_assert_eq!(got, want, "body {}", mode),
            (got, want) => prop_assert!(false, "body {}: got {:?}, want {:?}", mode, got, want),
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn index_answers_exactly_as_a_linear_scan(case in case_strategy()) {
        let params = KeyParams { n: 2, m: case.m };
        let mut ix = Index::new(params);
        let mut live: BTreeMap<MotionId, Motion> = BTreeMap::new();
        for op in &case.ops {
            match op {
                Op::Insert { id, part, take, start, key } => {
                    let span = Span { take: TakeId(*take), start: *start, end: start + 10 };
                    ix.insert_key(MotionId(*id), *part, span, key).unwrap();
                    live.insert(MotionId(*id), Motion { part: *part, span, key: key.clone() });
                }
                Op::Remove { id } => {
                    prop_assert_eq!(ix.remove(MotionId(*id)), live.remove(&MotionId(*id)).is_some());
                }
                Op::Check => check(&mut ix, &live, &case)?,
            }
        }
        check(&mut ix, &live, &case)?;
    }
}
