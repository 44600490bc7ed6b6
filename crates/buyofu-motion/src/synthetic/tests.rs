//! Tests of the synthetic performer as a whole. Each states the property it guards and
//! fails if the property breaks (wrong axes, tempo-dependent shapes, moving boundaries…).

use super::*;
use crate::frame::Pose;
use crate::mocap::skeleton::Skeleton;
use crate::site::Site;
use glam::{Quat, Vec3};
use std::collections::{HashMap, HashSet};

fn sites_at(perf: &Performance, t: f64) -> [Pose; 15] {
    *Sampler::new().sample(perf, t)
}

/// Rotation difference in radians, accurate for tiny angles (glam's `angle_between` uses
/// an approximate arccosine that reads noise near zero).
fn turn(a: Quat, b: Quat) -> f32 {
    let d = (a - b).length().min((a + b).length());
    4.0 * (0.5 * d).asin()
}

fn site(poses: &[Pose; 15], s: Site) -> Pose {
    poses[s.default_index()]
}

/// Global joint poses of the skeleton at rest (identity rotations), standing on the floor.
fn rest_joints(actor: &Actor) -> Vec<Pose> {
    let skeleton: Skeleton = actor.skeleton();
    let body = actor.body();
    let mut local = vec![Quat::IDENTITY; skeleton.len()];
    local[joint::HIPS] = Quat::from_rotation_z(actor.heading);
    let mut out = vec![Pose::IDENTITY; skeleton.len()];
    let root = Vec3::new(actor.start.x, actor.start.y, -body.hips_height());
    skeleton.forward(root, &local, &mut out);
    out
}

/// Body-frame (heading removed, relative to the waist) position of a site.
fn in_body(poses: &[Pose; 15], s: Site, heading: f32) -> Vec3 {
    let w = site(poses, Site::Waist).pos;
    Quat::from_rotation_z(-heading) * (site(poses, s).pos - w)
}

#[test]
fn standing_skeleton_has_the_actors_height_and_sides() {
    let mut heights = Vec::new();
    for k in 0..6 {
        let a = Actor::preset(k);
        let j = rest_joints(&a);
        assert!(
            (j[joint::HEAD_END].pos.z + a.height_m).abs() < 1e-4,
            "preset {k}: crown at {}",
            j[joint::HEAD_END].pos.z
        );
        for toe in [joint::RIGHT_TOE, joint::LEFT_TOE] {
            assert!(j[toe].pos.z.abs() < 1e-4, "preset {k}: toe at {}", j[toe].pos.z);
        }
        // Facing along the heading, the right hand lies to the right (+Y turned by heading).
        let right = Quat::from_rotation_z(a.heading) * Vec3::Y;
        let hips = j[joint::HIPS].pos;
        assert!((j[joint::RIGHT_HAND].pos - hips).dot(right) > 0.1, "preset {k}");
        assert!((j[joint::LEFT_HAND].pos - hips).dot(right) < -0.1, "preset {k}");
        heights.push(a.height_m);
    }
    let distinct: HashSet<u32> = heights.iter().map(|h| (h * 1000.0) as u32).collect();
    assert_eq!(distinct.len(), heights.len(), "presets share a height: {heights:?}");
    assert_eq!(Actor::preset(0).skeleton().find("RightForearm"), Some(joint::RIGHT_FOREARM));
    assert_eq!(Actor::preset(7), Actor::preset(7));
}

#[test]
fn performance_starts_standing_on_the_floor_at_the_actors_place() {
    for k in 0..4 {
        let a = Actor::preset(k);
        let perf = Performance::kata(&a, 3, 1.0);
        let s = sites_at(&perf, 0.0);
        let head = site(&s, Site::Head).pos;
        // The head sensor sits half a head below the crown; the legs are almost straight.
        let expect = -a.height_m + 0.5 * a.body().head;
        assert!((head.z - expect).abs() < 0.01, "preset {k}: head at {} not {expect}", head.z);
        let foot = site(&s, Site::RightFoot).pos;
        assert!((foot.z + 0.5 * a.body().ankle).abs() < 0.003, "preset {k}: foot at {}", foot.z);
        let w = site(&s, Site::Waist).pos;
        assert!((w.x - a.start.x).abs() < 1e-4 && (w.y - a.start.y).abs() < 1e-4);
        assert!(in_body(&s, Site::RightHand, a.heading).y > 0.05, "preset {k}");
        assert!(in_body(&s, Site::LeftHand, a.heading).y < -0.05, "preset {k}");
    }
}

/// Local rotations of one part's posture placed into an otherwise resting key.
fn posed(part: Part, rotations: &[Quat]) -> [Quat; JOINT_COUNT] {
    let mut local = [Quat::IDENTITY; JOINT_COUNT];
    for (&j, &q) in part_joints(part).iter().zip(rotations) {
        local[j] = q;
    }
    local
}

fn forward(actor: &Actor, local: &[Quat; JOINT_COUNT]) -> Vec<Pose> {
    let mut out = vec![Pose::IDENTITY; JOINT_COUNT];
    actor.skeleton().forward(Vec3::ZERO, local, &mut out);
    out
}

#[test]
fn stances_stand_on_the_floor_and_kicks_leave_it() {
    for k in 0..5 {
        let a = Actor::preset(k);
        let body = a.body();
        for &p in LegPosture::ALL {
            let j = forward(&a, &posed(Part::Legs, &posture::leg_rotations(posture::leg_spec(p), &body)));
            // Lowest point (largest z) of each foot: heel or toe.
            let low = |ankle: usize, toe: usize| {
                let heel = j[ankle].pos + j[ankle].rot * Vec3::new(-body.heel, 0.0, body.ankle);
                heel.z.max(j[toe].pos.z)
            };
            let (r, l) = (low(joint::RIGHT_FOOT, joint::RIGHT_TOE), low(joint::LEFT_FOOT, joint::LEFT_TOE));
            let kick = matches!(p, LegPosture::MigiMaeGeri | LegPosture::HidariMaeGeri);
            if kick {
                assert!((r - l).abs() > 0.3, "preset {k} {p}: kick foot only {} up", (r - l).abs());
            } else {
                assert!((r - l).abs() < 0.003, "preset {k} {p}: feet differ by {}", r - l);
            }
        }
    }
}

/// Whether two site poses differ visibly: 5 cm apart or 15° turned.
fn visibly_different(a: Pose, b: Pose) -> bool {
    a.pos.distance(b.pos) > 0.05 || turn(a.rot, b.rot) > 15f32.to_radians()
}

/// The pose of a joint relative to a reference joint (so part postures compare alone).
fn relative(j: &[Pose], joint: usize, reference: usize) -> Pose {
    let r = j[reference];
    Pose { pos: r.rot.inverse() * (j[joint].pos - r.pos), rot: r.rot.inverse() * j[joint].rot }
}

#[test]
fn postures_of_a_part_are_visibly_different() {
    let a = Actor::preset(0);
    let body = a.body();
    let check = |part: Part, poses: Vec<(String, Vec<Pose>)>| {
        for (i, (na, pa)) in poses.iter().enumerate() {
            for (nb, pb) in &poses[i + 1..] {
                assert!(pa.iter().zip(pb).any(|(x, y)| visibly_different(*x, *y)), "{part}: {na} and {nb} look alike");
            }
        }
    };
    let arm = ArmPosture::ALL
        .iter()
        .map(|&p| {
            let j = forward(&a, &posed(Part::RightArm, &posture::right_arm_rotations(p)));
            (p.name().to_string(), vec![relative(&j, joint::RIGHT_HAND, joint::CHEST)])
        })
        .collect();
    check(Part::RightArm, arm);
    let head = HeadPosture::ALL
        .iter()
        .map(|&p| {
            let j = forward(&a, &posed(Part::Head, &posture::head_rotations(p)));
            (p.name().to_string(), vec![relative(&j, joint::HEAD, joint::CHEST)])
        })
        .collect();
    check(Part::Head, head);
    let trunk = TrunkPosture::ALL
        .iter()
        .map(|&p| {
            let j = forward(&a, &posed(Part::Trunk, &posture::trunk_rotations(p)));
            (p.name().to_string(), vec![relative(&j, joint::CHEST, joint::HIPS)])
        })
        .collect();
    check(Part::Trunk, trunk);
    let legs = LegPosture::ALL
        .iter()
        .map(|&p| {
            let j = forward(&a, &posed(Part::Legs, &posture::leg_rotations(posture::leg_spec(p), &body)));
            let feet = [joint::RIGHT_FOOT, joint::LEFT_FOOT].map(|f| relative(&j, f, joint::HIPS));
            (p.name().to_string(), feet.to_vec())
        })
        .collect();
    check(Part::Legs, legs);
}

#[test]
fn left_arm_mirrors_the_right() {
    let a = Actor::preset(2);
    for &p in ArmPosture::ALL {
        let r = forward(&a, &posed(Part::RightArm, &posture::right_arm_rotations(p)));
        let l = forward(&a, &posed(Part::LeftArm, &posture::left_arm_rotations(p)));
        for (rj, lj) in [(joint::RIGHT_HAND, joint::LEFT_HAND), (joint::RIGHT_FOREARM, joint::LEFT_FOREARM)] {
            let m = r[rj].pos * Vec3::new(1.0, -1.0, 1.0);
            assert!((m - l[lj].pos).length() < 1e-5, "{p}: {m} vs {}", l[lj].pos);
        }
    }
}

/// The vocabulary of a part: its posture names.
fn vocabulary(part: Part) -> Vec<&'static str> {
    match part {
        Part::Head => HeadPosture::ALL.iter().map(|p| p.name()).collect(),
        Part::RightArm | Part::LeftArm => ArmPosture::ALL.iter().map(|p| p.name()).collect(),
        Part::Trunk => TrunkPosture::ALL.iter().map(|p| p.name()).collect(),
        Part::Legs => LegPosture::ALL.iter().map(|p| p.name()).collect(),
    }
}

#[test]
fn names_are_motion_words_and_words_are_shared() {
    assert_eq!(motion_words("SeikenChudanTsuki").collect::<Vec<_>>(), ["Seiken", "Chudan", "Tsuki"]);
    assert_eq!(motion_words("Yoi").collect::<Vec<_>>(), ["Yoi"]);
    assert_eq!(motion_words("").count(), 0);
    let mut uses: HashMap<&str, usize> = HashMap::new();
    for part in [Part::Head, Part::RightArm, Part::Trunk, Part::Legs] {
        for name in vocabulary(part) {
            for w in motion_words(name) {
                assert!(w.len() >= 2 && w.chars().all(|c| c.is_ascii_alphabetic()), "{name}: word '{w}'");
                assert!(w.starts_with(|c: char| c.is_ascii_uppercase()));
                *uses.entry(w).or_default() += 1;
            }
        }
    }
    for w in ["Chudan", "Jodan", "Uke", "Tsuki", "Shuto", "Dachi", "Migi", "Hidari", "Muku", "Hanmi"] {
        assert!(uses.get(w).copied().unwrap_or(0) >= 2, "'{w}' is in fewer than two postures");
    }
}

/// Word pairs within one posture of a name: the dictionary's entries.
fn word_pairs(name: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for posture in name.split(" > ") {
        let words: Vec<&str> = motion_words(posture).collect();
        for i in 0..words.len() {
            for j in i + 1..words.len() {
                out.push((words[i].to_string(), words[j].to_string()));
            }
        }
    }
    out
}

#[test]
fn truth_rows_tile_each_part_with_well_formed_names() {
    let cases = [(0u64, 1.0, 30.0f32, 1u32), (5, 1.0, 100.0, 1), (9, 2.0, 30.0, 1), (4, 1.0, 30.0, 3)];
    for (seed, tempo, fps, cycles) in cases {
        let a = Actor::preset(1);
        let perf = if cycles == 1 {
            Performance::kata(&a, seed, tempo)
        } else {
            Performance::looped(&a, seed, tempo, perf_len(&a, seed, tempo) * f64::from(cycles) - 1.0)
        };
        assert_eq!(perf.cycles(), cycles);
        let frames = perf.frames(fps);
        let rows = perf.truth(fps);
        for part in Part::ALL {
            let mine: Vec<&TruthRow> = rows.iter().filter(|r| r.part == part).collect();
            assert!(mine.len() >= 3, "seed {seed}: {part} has {} rows", mine.len());
            assert_eq!(mine[0].start, 0);
            assert_eq!(mine.last().map(|r| r.end), Some(frames));
            for w in mine.windows(2) {
                assert_eq!(w[0].end, w[1].start, "seed {seed} {part}: gap or overlap at {:?}", w[1]);
            }
            let vocab = vocabulary(part);
            for r in &mine {
                assert!(r.start < r.end && r.end <= frames);
                let names: Vec<&str> = r.name.split(" > ").collect();
                assert_eq!(names.len(), 2, "{}", r.name);
                assert_ne!(names[0], names[1], "{} holds still", r.name);
                for n in names {
                    assert!(vocab.contains(&n), "{part}: '{n}' is not in its vocabulary");
                    assert!(motion_words(n).count() >= 1);
                }
            }
        }
    }
}

fn perf_len(actor: &Actor, seed: u64, tempo: f64) -> f64 {
    Performance::kata(actor, seed, tempo).duration()
}

#[test]
fn kata_has_a_reasonable_length_and_shared_word_pairs() {
    for seed in 0..20 {
        let perf = Performance::kata(&Actor::preset(0), seed, 1.0);
        assert!((20..=45).contains(&perf.step_count()), "seed {seed}: {} steps", perf.step_count());
        assert!((35.0..=85.0).contains(&perf.duration()), "seed {seed}: {} s", perf.duration());
        let rows = perf.truth(30.0);
        let mut names_of_pair: HashMap<(String, String), HashSet<&str>> = HashMap::new();
        for r in &rows {
            for pair in word_pairs(&r.name) {
                names_of_pair.entry(pair).or_default().insert(&r.name);
            }
        }
        let shared = names_of_pair.values().filter(|n| n.len() >= 3).count();
        assert!(shared >= 5, "seed {seed}: only {shared} word pairs occur in 3+ names");
    }
}

#[test]
fn tempo_scales_time_but_not_shape() {
    let a = Actor::preset(2);
    let perfs: Vec<Performance> = [0.5, 1.0, 2.0].iter().map(|&t| Performance::kata(&a, 11, t)).collect();
    assert!((perfs[0].duration() - 4.0 * perfs[2].duration()).abs() < 1e-9);
    let mut compared = 0;
    for step in 0..perfs[1].step_count() {
        for part in Part::ALL {
            let windows: Vec<(f64, f64)> = perfs.iter().filter_map(|p| p.movement_window(0, step, part)).collect();
            if windows.len() != 3 {
                assert!(windows.is_empty());
                continue;
            }
            for k in 0..=8 {
                let u = f64::from(k) / 8.0;
                let poses: Vec<[Pose; 15]> =
                    perfs.iter().zip(&windows).map(|(p, (s, e))| sites_at(p, s + u * (e - s))).collect();
                for other in &poses[1..] {
                    for (x, y) in poses[0].iter().zip(other) {
                        assert!(x.pos.distance(y.pos) < 2e-5, "step {step} {part} u {u}: {} vs {}", x.pos, y.pos);
                        assert!(turn(x.rot, y.rot) < 1e-4, "step {step} {part} u {u}: {}", turn(x.rot, y.rot));
                    }
                }
                compared += 1;
            }
        }
    }
    assert!(compared > 100);
}

/// Linear and angular speed of every site at `t` by a central difference.
fn speeds(perf: &Performance, t: f64) -> [(f32, f32); 15] {
    let dt = 1e-3;
    let (a, b) = (sites_at(perf, t - dt), sites_at(perf, t + dt));
    let mut out = [(0.0, 0.0); 15];
    for (o, (x, y)) in out.iter_mut().zip(a.iter().zip(&b)) {
        *o = (x.pos.distance(y.pos) / (2.0 * dt) as f32, turn(x.rot, y.rot) / (2.0 * dt) as f32);
    }
    out
}

/// The sites that show a part's own motion, the representative one first.
fn part_sites(part: Part) -> &'static [Site] {
    match part {
        Part::Head => &[Site::Head],
        Part::RightArm => &[Site::RightHand, Site::RightForearm],
        Part::LeftArm => &[Site::LeftHand, Site::LeftForearm],
        Part::Trunk => &[Site::Chest],
        Part::Legs => &[Site::RightFoot, Site::LeftFoot, Site::Waist],
    }
}

#[test]
fn boundaries_are_speed_minima_and_rows_move() {
    let fps = 100.0;
    for seed in [0u64, 7] {
        let perf = Performance::kata(&Actor::preset(3), seed, 1.0);
        let rows = perf.truth(fps);
        for r in rows.iter().filter(|r| r.start > 0) {
            let t = r.start as f64 / f64::from(fps);
            let here = speeds(&perf, t);
            let rep = part_sites(r.part)[0].default_index();
            // Every site is still at a boundary (it lies in a whole-body hold) ...
            for (i, (v, w)) in here.iter().enumerate() {
                assert!(*v < 1e-3 && *w < 1e-3, "seed {seed} {:?}: site {i} moves at {v} m/s {w} rad/s", r);
            }
            // ... and the representative site is at a local minimum of its speed.
            for k in 1..=5 {
                for d in [-1.0, 1.0] {
                    let near = speeds(&perf, t + d * f64::from(k) / f64::from(fps))[rep];
                    assert!(here[rep].0 <= near.0 + 1e-6 && here[rep].1 <= near.1 + 1e-6);
                }
            }
        }
        // Each row's part really moves somewhere inside the row.
        for r in &rows {
            let mut peak = 0.0f32;
            for f in (r.start..r.end).step_by(2) {
                let s = speeds(&perf, f as f64 / f64::from(fps));
                for st in part_sites(r.part) {
                    let (v, w) = s[st.default_index()];
                    peak = peak.max(v).max(0.3 * w);
                }
            }
            assert!(peak > 0.1, "seed {seed} {:?} barely moves ({peak})", r);
        }
    }
}

#[test]
fn seeds_decide_the_kata_and_actors_share_it() {
    let a = Actor::preset(0);
    let p1 = Performance::kata(&a, 21, 1.0);
    let p2 = Performance::kata(&a, 21, 1.0);
    assert_eq!(p1.truth(30.0), p2.truth(30.0));
    for t in [0.0, 7.3, 19.9, p1.duration() * 0.77] {
        assert_eq!(sites_at(&p1, t), sites_at(&p2, t));
    }
    let other = Performance::kata(&a, 22, 1.0);
    assert_ne!(p1.truth(30.0), other.truth(30.0));
    let mid = 0.5 * p1.duration();
    assert_ne!(sites_at(&p1, mid), sites_at(&other, mid));
    // Other actors perform the same names at the same frames, with their own bodies.
    for k in 1..4 {
        let b = Performance::kata(&Actor::preset(k), 21, 1.0);
        assert_eq!(b.truth(30.0), p1.truth(30.0), "preset {k}");
        assert_ne!(sites_at(&b, mid), sites_at(&p1, mid));
    }
}

#[test]
fn variation_changes_angles_but_not_names() {
    let mut a = Actor::preset(0);
    let exact = Performance::kata(&Actor { variation_rad: 0.0, ..a }, 2, 1.0);
    let varied = Performance::kata(&a, 2, 1.0);
    assert_eq!(exact.truth(30.0), varied.truth(30.0));
    let t = 0.4 * exact.duration();
    let (e, v) = (sites_at(&exact, t), sites_at(&varied, t));
    let d = site(&e, Site::RightHand).pos.distance(site(&v, Site::RightHand).pos);
    assert!(d > 1e-3 && d < 0.15, "variation moved the hand by {d}");
    a.style_seed += 1;
    assert_ne!(sites_at(&Performance::kata(&a, 2, 1.0), t), v);
}

#[test]
fn feet_never_sink() {
    let a = Actor::preset(1);
    let body = a.body();
    let perf = Performance::kata(&a, 13, 1.0);
    let clip = perf.clip(60.0);
    assert_eq!(clip.frames(), perf.frames(60.0));
    let mut joints = vec![Pose::IDENTITY; JOINT_COUNT];
    for k in 0..clip.frames() {
        clip.forward(k, &mut joints);
        let mut lowest = f32::MIN;
        for (ankle, toe) in [(joint::RIGHT_FOOT, joint::RIGHT_TOE), (joint::LEFT_FOOT, joint::LEFT_TOE)] {
            let heel = joints[ankle].pos + joints[ankle].rot * Vec3::new(-body.heel, 0.0, body.ankle);
            lowest = lowest.max(heel.z.max(joints[toe].pos.z));
        }
        assert!(lowest.abs() < 1e-4, "frame {k}: lowest sole point at z = {lowest}");
    }
}

#[test]
fn the_support_foot_stays_put_while_stepping() {
    // Over each stepping step the foot that stays slides only by its share of the path's
    // closing correction (a few centimetres at most) and turns flat on the floor: it tilts
    // no more than it does at the step's ends.
    let tilt = |p: &Pose| (p.rot * Vec3::Z).angle_between(Vec3::Z);
    for (k, seed) in [(1u32, 13u64), (0, 0), (2, 5), (3, 29)] {
        let perf = Performance::kata(&Actor::preset(k), seed, 1.0);
        let mut worst = 0.0f32;
        for step in 0..perf.step_count() {
            let Some((s, e)) = perf.movement_window(0, step, Part::Legs) else {
                continue;
            };
            let path: Vec<[Pose; 15]> = (0..=20).map(|i| sites_at(&perf, s + (e - s) * f64::from(i) / 20.0)).collect();
            let slide = |f: Site| {
                let start = site(&path[0], f).pos;
                path.iter().map(|p| site(p, f).pos.distance(start)).fold(0.0f32, f32::max)
            };
            let planted = if slide(Site::RightFoot) < slide(Site::LeftFoot) { Site::RightFoot } else { Site::LeftFoot };
            worst = worst.max(slide(planted));
            let ends = tilt(&site(&path[0], planted)).max(tilt(&site(&path[20], planted)));
            for p in &path {
                let t = tilt(&site(p, planted));
                assert!(t <= ends + 2f32.to_radians(), "preset {k} seed {seed} step {step}: planted foot tilts {t}");
            }
        }
        assert!(worst < 0.06, "preset {k} seed {seed}: the planted foot slides {worst} m");
    }
}

#[test]
fn kata_path_closes_and_looped_takes_repeat_seamlessly() {
    let a = Actor::preset(2);
    let one = Performance::kata(&a, 8, 1.0);
    let (s0, s1) = (sites_at(&one, 0.0), sites_at(&one, one.duration()));
    for (x, y) in s0.iter().zip(&s1) {
        assert!(x.pos.distance(y.pos) < 1e-4 && turn(x.rot, y.rot) < 1e-4);
    }
    let hour = Performance::looped(&a, 8, 1.0, 3600.0);
    assert!(hour.duration() >= 3600.0 && hour.duration() < 3600.0 + one.duration() + 1e-6);
    let p = hour.period();
    for t in [3.3, 17.0, 41.5] {
        let (x, y) = (sites_at(&hour, t), sites_at(&hour, t + 40.0 * p));
        for (u, v) in x.iter().zip(&y) {
            assert!(u.pos.distance(v.pos) < 1e-4, "t {t}: {} vs {}", u.pos, v.pos);
        }
    }
    // One hour of 15 sensors at 30 fps, sampled with one set of buffers, stays within a
    // few metres of the start.
    let mut sampler = Sampler::new();
    let mut far = 0.0f32;
    let mut prev: Option<[Pose; 15]> = None;
    for k in 0..hour.frames(30.0) {
        let s = *sampler.sample(&hour, k as f64 / 30.0);
        let w = site(&s, Site::Waist).pos;
        far = far.max((w.truncate() - a.start).length());
        if let Some(q) = prev {
            // Continuity at 30 fps, across kata seams too: no site moves faster than a kick.
            let jump = s.iter().zip(&q).map(|(x, y)| x.pos.distance(y.pos)).fold(0.0f32, f32::max);
            assert!(jump < 0.25, "frame {k}: jump {jump}");
        }
        prev = Some(s);
    }
    assert!(far < 4.0, "waist went {far} m from the start");
}

#[test]
fn clip_and_pose_at_agree_and_bad_rates_are_empty() {
    let perf = Performance::kata(&Actor::preset(0), 1, 1.5);
    let clip = perf.clip(30.0);
    assert_eq!(clip.skeleton.len(), JOINT_COUNT);
    let mut local = [Quat::IDENTITY; JOINT_COUNT];
    for k in [0, 77, clip.frames() - 1] {
        let root = perf.pose_at(k as f64 / 30.0, &mut local);
        assert_eq!(root, clip.root[k]);
        assert_eq!(&local[..], clip.local_of(k));
    }
    assert_eq!(perf.frames(0.0), 0);
    assert!(perf.truth(f32::NAN).is_empty());
    assert_eq!(Performance::kata(&Actor::preset(0), 1, f64::NAN).tempo(), 1.0);
    assert_eq!(Performance::kata(&Actor::preset(0), 1, 1e9).tempo(), TEMPO_RANGE.1);
}

#[test]
fn truth_writes_a_label_file() {
    let perf = Performance::kata(&Actor::preset(0), 4, 1.0);
    let rows = perf.truth(30.0);
    let mut buf = Vec::new();
    write_truth(&rows, "synthetic/kata4.bvh", &mut buf).unwrap();
    let text = String::from_utf8(buf).unwrap();
    let data: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(data.len(), rows.len());
    for (line, r) in data.iter().zip(&rows) {
        let f: Vec<&str> = line.split('\t').collect();
        assert_eq!(f[0], "synthetic/kata4.bvh");
        assert_eq!(f[1], r.name);
        assert_eq!(f[2], format!("start={}", r.start));
        assert_eq!(f[3], format!("end={}", r.end));
        assert_eq!(f[4].strip_prefix("part=").and_then(|p| p.parse::<Part>().ok()), Some(r.part));
    }
}

#[test]
fn site_mounts_find_the_synthetic_joints_by_name() {
    let a = Actor::preset(0);
    let m = SiteMounts::for_skeleton(&a.skeleton()).unwrap();
    assert_eq!(m, SiteMounts::synthetic());
    let foot = m.mount(Site::RightFoot);
    assert_eq!((foot.joint, foot.tip, foot.along), (joint::RIGHT_FOOT, joint::RIGHT_TOE, 0.5));
    let j = rest_joints(&a);
    let mut out = [Pose::IDENTITY; 15];
    site_poses(&m, &j, &mut out);
    let head = out[Site::Head.default_index()].pos;
    assert!((head.z + a.height_m - 0.5 * a.body().head).abs() < 1e-4);
    assert_eq!(out[Site::Waist.default_index()].pos, j[joint::HIPS].pos);
    let bare =
        Skeleton::new(vec![crate::mocap::skeleton::Joint { name: "Hips".into(), parent: None, offset: Vec3::ZERO }])
            .unwrap();
    assert!(SiteMounts::for_skeleton(&bare).is_err());
}

/// Each part's own movement (relative to the segment it hangs from) starts and ends with
/// zero velocity: the profile, not only the holds, is at rest at the ends.
#[test]
fn movements_start_and_end_at_rest() {
    let perf = Performance::kata(&Actor::preset(0), 6, 1.0);
    let mut checked = 0;
    for step in 0..perf.step_count() {
        for part in Part::ALL {
            let Some((s, e)) = perf.movement_window(0, step, part) else {
                continue;
            };
            let speed = |u: f64| {
                let t = s + u * (e - s);
                let (a, b) = (sites_at(&perf, t - 1e-3), sites_at(&perf, t + 1e-3));
                let reference = match part {
                    Part::Head | Part::RightArm | Part::LeftArm => Site::Chest,
                    Part::Trunk | Part::Legs => Site::Waist,
                };
                let own = |p: &[Pose; 15], st: Site| {
                    let r = site(p, reference);
                    Pose { pos: r.rot.inverse() * (site(p, st).pos - r.pos), rot: r.rot.inverse() * site(p, st).rot }
                };
                part_sites(part).iter().filter(|&&st| st != reference).fold(0.0f32, |m, &st| {
                    let (x, y) = (own(&a, st), own(&b, st));
                    m.max(x.pos.distance(y.pos) / 2e-3).max(0.3 * turn(x.rot, y.rot) / 2e-3)
                })
            };
            let peak = (1..20).map(|i| speed(f64::from(i) / 20.0)).fold(0.0f32, f32::max);
            if peak < 0.05 {
                continue;
            }
            // Minimum jerk: 2 % into the movement the speed is ~0.6 % of its peak.
            for u in [0.02, 0.98] {
                assert!(speed(u) < 0.05 * peak, "step {step} {part}: {} at {u} of peak {peak}", speed(u));
            }
            checked += 1;
        }
    }
    assert!(checked > 60, "only {checked} movements checked");
}
