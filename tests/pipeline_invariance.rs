//! Standardization and keys do what the method promises: the same motion performed by
//! actors of different size, start position and heading gives identical keys; at half and
//! double tempo too; with sensor noise, keys stay within one level.

use buyofu::frame::Frame;
use buyofu::key::{Key, KeyParams};
use buyofu::part::Part;
use buyofu::pipeline::{BasicMotion, Pipeline, PipelineConfig};
use buyofu::recording::{self, Recording};
use buyofu::segment::BoundaryMode;
use buyofu::site::SiteMap;
use buyofu::standardize::StandardModel;
use buyofu::synthetic::{add_noise, Actor, Performance};
use glam::Vec2;
use rand::rngs::SmallRng;
use rand::SeedableRng;
use std::path::Path;

const SEED: u64 = 4;

/// The synthetic kata by `actor` at `tempo`, cut at its true boundaries (supplied ranges,
/// so that only standardization and keying are under test).
fn keys(actor: &Actor, tempo: f64, noise: Option<(f32, f32)>) -> Vec<(Part, String, Key)> {
    keys_at(actor, tempo, 30.0, noise)
}

fn keys_at(actor: &Actor, tempo: f64, fps: f32, noise: Option<(f32, f32)>) -> Vec<(Part, String, Key)> {
    let perf = Performance::kata(actor, SEED, tempo);
    let mut rec: Recording = recording::from_clip(perf.clip(120.0), Path::new("kata.bvh"), fps).unwrap();
    if let Some((p, r)) = noise {
        let mut rng = SmallRng::seed_from_u64(9);
        for f in &mut rec.frames {
            let mut poses: Vec<_> = f.samples().iter().map(|s| s.pose).collect();
            add_noise(&mut poses, &mut rng, p, r);
            for (s, q) in f.samples_mut().iter_mut().zip(poses) {
                s.pose = q;
            }
        }
    }
    let mut cfg = PipelineConfig { fps, boundaries: BoundaryMode::Supplied, ..PipelineConfig::default() };
    cfg.history_s = 1e4;
    let mut p = Pipeline::new(&cfg, &StandardModel::default(), rec.calibration, &SiteMap::default(), None).unwrap();
    for row in perf.truth(fps) {
        p.supply(Some(row.part), row.start as u64, row.end as u64, Some(row.name.clone()));
    }
    let mut out: Vec<BasicMotion> = Vec::new();
    rec.frames.iter().for_each(|f: &Frame| p.push(f, &mut out));
    p.finish(&mut out);
    out.sort_by_key(|m| (m.part, m.start));
    out.into_iter().map(|m| (m.part, m.name.unwrap_or_default(), m.key)).collect()
}

fn actor(height: f32, at: (f32, f32), heading: f32) -> Actor {
    Actor { start: Vec2::new(at.0, at.1), heading, ..Actor::standard(height) }
}

/// Positions of keys that differ, as (part, name, element) — for a readable failure.
fn differences(a: &[(Part, String, Key)], b: &[(Part, String, Key)]) -> Vec<String> {
    assert_eq!(a.len(), b.len(), "same number of motions");
    let mut d = Vec::new();
    for (x, y) in a.iter().zip(b) {
        assert_eq!((x.0, &x.1), (y.0, &y.1));
        if x.2 != y.2 {
            d.push(format!("{} {}: {} vs {}", x.0, x.1, x.2, y.2));
        }
    }
    d
}

#[test]
fn actors_of_any_size_place_and_heading_give_identical_keys() {
    let reference = keys(&actor(1.70, (0.0, 0.0), 0.0), 1.0, None);
    assert!(reference.len() > 50, "{} motions", reference.len());
    for other in [actor(1.52, (0.8, -0.5), 0.7), actor(1.91, (-1.2, 0.9), -2.4)] {
        let d = differences(&reference, &keys(&other, 1.0, None));
        assert!(d.is_empty(), "{} of {} keys differ:\n{}", d.len(), reference.len(), d.join("\n"));
    }
}

/// Captured at a rate proportional to the tempo (the same frames per motion), half and
/// double tempo give identical keys: nothing in standardization or keying depends on speed.
#[test]
fn half_and_double_tempo_give_identical_keys() {
    let reference = keys_at(&actor(1.70, (0.0, 0.0), 0.0), 1.0, 30.0, None);
    for tempo in [0.5, 2.0] {
        let d = differences(&reference, &keys_at(&actor(1.70, (0.0, 0.0), 0.0), tempo, 30.0 * tempo as f32, None));
        assert!(d.is_empty(), "tempo {tempo}: {} of {} keys differ:\n{}", d.len(), reference.len(), d.join("\n"));
    }
}

/// At a fixed 30 fps a faster motion has fewer frames, so its boundaries round to frames
/// differently and a value lying on a level edge can fall either side: nearly all keys
/// are identical and none is off by more than one level.
#[test]
fn half_and_double_tempo_at_a_fixed_rate_stay_within_one_level() {
    let p = KeyParams::default();
    let reference = keys(&actor(1.70, (0.0, 0.0), 0.0), 1.0, None);
    for tempo in [0.5, 2.0] {
        let other = keys(&actor(1.70, (0.0, 0.0), 0.0), tempo, None);
        let d = differences(&reference, &other);
        assert!(
            d.len() * 10 <= reference.len(),
            "tempo {tempo}: {} of {} keys differ:\n{}",
            d.len(),
            reference.len(),
            d.join("\n")
        );
        assert_within_one_level(&reference, &other, p);
    }
}

fn assert_within_one_level(a: &[(Part, String, Key)], b: &[(Part, String, Key)], p: KeyParams) {
    for (x, y) in a.iter().zip(b) {
        for (e, (l, r)) in x.2.levels().iter().zip(y.2.levels()).enumerate() {
            let d = l.abs_diff(*r);
            let d = if p.is_angle(e) { d.min(p.m - d) } else { d };
            assert!(d <= 1, "{} {} element {e}: {} vs {}", x.0, x.1, x.2, y.2);
        }
    }
}

#[test]
fn with_sensor_noise_keys_stay_within_one_level() {
    let p = KeyParams::default();
    let clean = keys(&actor(1.70, (0.0, 0.0), 0.0), 1.0, None);
    // The simulator's default noise: 1 mm and 0.1°.
    let noisy = keys(&actor(1.70, (0.0, 0.0), 0.0), 1.0, Some((0.001, 0.1f32.to_radians())));
    assert_eq!(clean.len(), noisy.len());
    assert_within_one_level(&clean, &noisy, p);
}
