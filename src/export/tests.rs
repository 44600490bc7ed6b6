use super::*;
use crate::frame::Frame;
use crate::import::{self, Importer};
use crate::ingest::Ingest;
use crate::mocap::rig::Profile;
use crate::mocap::{bvh as mbvh, ReadOptions, SiteRig};
use crate::recording::from_clip;
use crate::site::SiteMap;
use crate::store::TakeSource;
use crate::synthetic::{Actor, Performance};

/// A store with one take of a synthetic performance (`seconds` long), its sensors in
/// reversed order (so that export must map them back to the site order).
fn store_with_take(dir: &Path, seconds: f32) -> (Store, TakeId) {
    let mut clip = Performance::kata(&Actor::preset(2), 3, 1.0).clip(30.0);
    let n = ((seconds * 30.0) as usize).min(clip.frames());
    clip.root.truncate(n);
    clip.local.truncate(n * clip.skeleton.len());
    let rec = from_clip(clip, Path::new("kata.bvh"), 30.0).unwrap();
    let sites = SiteMap::new(Site::ALL.iter().rev().copied().collect()).unwrap();
    let store = Store::open(dir).unwrap();
    let cfg = PipelineConfig::default();
    let model = StandardModel::default();
    let src = TakeSource::Live { port: "/dev/ttyUSB0".into() };
    let take = store.begin_take("a", None, src, Some(rec.calibration), &sites, None).unwrap();
    let mut ingest = Ingest::new(&store, take, &cfg, &model, rec.calibration, &sites, None).unwrap();
    for f in &rec.frames {
        let mut g = Frame::new(15);
        for (i, s) in g.samples_mut().iter_mut().enumerate() {
            *s = f.samples()[sites.site(i).unwrap().default_index()];
        }
        ingest.push(&g).unwrap();
    }
    ingest.finish().unwrap();
    (store, take)
}

/// The angle between two orientations (radians; precise near zero, unlike acos of the dot).
fn angle(a: glam::Quat, b: glam::Quat) -> f32 {
    let d = a.inverse() * b;
    2.0 * d.xyz().length().atan2(d.w.abs())
}

#[test]
fn export_bvh_reads_back_site_for_site() {
    let dir = tempfile::tempdir().unwrap();
    let (store, take) = store_with_take(dir.path(), 8.0);
    let cfg = PipelineConfig::default();
    let model = StandardModel::default();
    let sel = select(&store, What::Take { take, from: Some(30), to: Some(130) }).unwrap();
    let frames = SiteFrames::read(&store, &sel, FrameKind::Raw, &cfg, &model).unwrap();
    assert_eq!(frames.seqs, (30..130).collect::<Vec<u64>>());
    let mut text = Vec::new();
    bvh::write(&frames, &mut text).unwrap();
    let text = String::from_utf8(text).unwrap();
    let loaded = mbvh::load_str(&text, "export.bvh", ReadOptions::default()).unwrap();
    assert_eq!(loaded.rebased_on, None);
    let clip = loaded.clip;
    assert_eq!(clip.frames(), 100);
    assert_eq!(clip.fps, 30.0);
    let rig = SiteRig::detect(&clip.skeleton).unwrap();
    assert_eq!(rig.profile(), Profile::Export);
    let mut scratch = rig.scratch();
    let mut out = [Pose::IDENTITY; 15];
    let raw: Vec<Frame> = store.frames(take).map(|r| r.unwrap().1).collect();
    for k in 0..100 {
        rig.poses(&clip, k, &mut scratch, &mut out);
        for (i, site) in Site::ALL.into_iter().enumerate() {
            let want = raw[30 + k].samples()[sel.take.sites.index_of(site).unwrap()].pose;
            assert!((out[i].pos - want.pos).length() < 1e-5, "frame {k} {site}: {} vs {}", out[i].pos, want.pos);
            let e = angle(out[i].rot, want.rot);
            assert!(e < 1e-4, "frame {k} {site}: {e} rad");
        }
    }
}

#[test]
fn a_motion_exports_exactly_its_frames_as_csv() {
    let dir = tempfile::tempdir().unwrap();
    let (store, take) = store_with_take(dir.path(), 8.0);
    let m = store.motions_of_take(take).unwrap().into_iter().find(|m| m.start > 0).expect("a motion");
    let sel = select(&store, What::Motion(m.id)).unwrap();
    assert_eq!((sel.from, sel.to), (m.start, m.end));
    let cfg = PipelineConfig::default();
    let frames = SiteFrames::read(&store, &sel, FrameKind::Raw, &cfg, &StandardModel::default()).unwrap();
    let mut out = Vec::new();
    csv::write(&frames, &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let rows: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
    assert!(rows[0].starts_with("seq,time,head_x,head_y,head_z,head_qw,head_qx,head_qy,head_qz,chest_x"));
    assert_eq!(rows[0].split(',').count(), 2 + 15 * 7);
    assert_eq!(rows.len() as u64 - 1, m.end - m.start);
    assert!(rows[1].starts_with(&format!("{},", m.start)));
    assert!(rows.last().unwrap().starts_with(&format!("{},", m.end - 1)));
    assert!(text.contains("metres"));
    // The waist's x on the first row is the stored raw sample's.
    let raw = store.frames_from(take, m.start).map(|r| r.unwrap()).find(|(s, _)| *s == m.start).unwrap().1;
    let waist = raw.samples()[sel.take.sites.index_of(Site::Waist).unwrap()].pose.pos.x;
    let col: f32 = rows[1].split(',').nth(2 + 2 * 7).unwrap().parse().unwrap();
    assert_eq!(col, waist);
    let name = file_name(&sel, Format::Csv);
    assert_eq!(name, format!("motion-{}-{}-take-{take}-frames-{}-{}.csv", m.id, m.part, m.start, m.end));
}

#[test]
fn standardized_frames_and_bad_ranges() {
    let dir = tempfile::tempdir().unwrap();
    let (store, take) = store_with_take(dir.path(), 3.0);
    let cfg = PipelineConfig::default();
    let model = StandardModel::default();
    let sel = select(&store, What::Take { take, from: None, to: None }).unwrap();
    assert_eq!((sel.from, sel.to), (0, 90));
    let f = SiteFrames::read(&store, &sel, FrameKind::Standardized, &cfg, &model).unwrap();
    // The upper body is relative to the waist sensor: the waist sits at the origin.
    assert!(f.poses.iter().all(|p| p[Site::Waist.default_index()].pos.length() < 1e-4));
    let mut text = Vec::new();
    bvh::write(&f, &mut text).unwrap();
    let loaded = mbvh::load_str(std::str::from_utf8(&text).unwrap(), "std.bvh", ReadOptions::default()).unwrap();
    assert_eq!(loaded.clip.frames(), 90);
    for (what, needle) in [
        (What::Take { take, from: Some(10), to: Some(10) }, "empty range"),
        (What::Take { take, from: Some(0), to: Some(91) }, "frames 0..91 lie beyond"),
        (What::Take { take: TakeId(99), from: None, to: None }, "no take 99"),
        (What::Motion(MotionId(12345)), "no basic motion 12345"),
    ] {
        let e = select(&store, what).unwrap_err().to_string();
        assert!(e.contains(needle), "{e}");
    }
    assert!("xml".parse::<Format>().is_err() && "std".parse::<FrameKind>().is_ok());
}

/// Export a take as BVH, import that file: the calibration and every basic motion's key
/// come back (the take was imported from a file, so its calibration is the rest pose's).
#[test]
fn round_trip_export_then_import_gives_the_same_keys() {
    let dir = tempfile::tempdir().unwrap();
    let mut clip = Performance::kata(&Actor::preset(1), 5, 1.0).clip(30.0);
    let n = 600.min(clip.frames());
    clip.root.truncate(n);
    clip.local.truncate(n * clip.skeleton.len());
    let original = dir.path().join("kata.bvh");
    mbvh::write_file(&clip, &original).unwrap();
    let cfg = PipelineConfig::default();
    let model = StandardModel::default();
    let import_into = |store: &Store, file: &Path| {
        let jobs = import::plan(&[file.to_path_buf()], None).unwrap();
        let c = import::check(jobs.into_iter().next().unwrap(), 30.0).unwrap();
        let importer = Importer { store, cfg: &cfg, model: &model, names: true };
        match importer.import(c, |_| {}).unwrap() {
            import::Outcome::Imported { take, .. } => take,
            o => panic!("{o:?}"),
        }
    };
    let a = Store::open(&dir.path().join("a")).unwrap();
    let take = import_into(&a, &original);
    let exported = dir.path().join("export.bvh");
    export(&a, What::Take { take, from: None, to: None }, Format::Bvh, FrameKind::Raw, &cfg, &model, &exported)
        .unwrap();
    let b = Store::open(&dir.path().join("b")).unwrap();
    let back = import_into(&b, &exported);
    let (ta, tb) = (a.take(take).unwrap().unwrap(), b.take(back).unwrap().unwrap());
    assert_eq!(ta.frames, tb.frames);
    let (ca, cb) = (ta.calibration.unwrap(), tb.calibration.unwrap());
    assert!((ca.waist_height - cb.waist_height).abs() < 1e-5, "{ca:?} {cb:?}");
    assert!((ca.trunk_length - cb.trunk_length).abs() < 1e-5, "{ca:?} {cb:?}");
    assert!((ca.front_local - cb.front_local).length() < 1e-5, "{ca:?} {cb:?}");
    let keys = |s: &Store, t| -> Vec<(crate::part::Part, u64, u64, String)> {
        s.motions_of_take(t).unwrap().iter().map(|m| (m.part, m.start, m.end, m.key.to_string())).collect()
    };
    let (ka, kb) = (keys(&a, take), keys(&b, back));
    assert!(ka.len() > 10, "{} motions", ka.len());
    assert_eq!(ka, kb);
}

/// Sensors strapped on at an angle (every sensor's axes turned by a fixed mount rotation, the
/// waist's tilted 20° forward), as on a live rig: the exported rest pose stands level facing
/// the calibration's front, so the re-imported calibration's front loses the tilt of the
/// waist sensor (its vertical part: a BVH rest pose has every joint unturned), and the heading
/// the standardizer derives from it each frame can differ slightly where the waist tilts.
/// This measures how many keys agree (here: all 36, and at least 90% is required).
#[test]
fn round_trip_of_tilted_sensors_measures_key_agreement() {
    use crate::standardize::Calibration;
    let dir = tempfile::tempdir().unwrap();
    let mut clip = Performance::kata(&Actor::preset(1), 5, 1.0).clip(30.0);
    let n = 600.min(clip.frames());
    clip.root.truncate(n);
    clip.local.truncate(n * clip.skeleton.len());
    let rec = from_clip(clip, Path::new("kata.bvh"), 30.0).unwrap();
    let mount = |site: Site| match site {
        Site::Waist => glam::Quat::from_rotation_y(20f32.to_radians()),
        _ => glam::Quat::from_rotation_x(0.3) * glam::Quat::from_rotation_z(0.2),
    };
    let frames: Vec<Frame> = rec
        .frames
        .iter()
        .map(|f| {
            let mut g = *f;
            for (s, site) in g.samples_mut().iter_mut().zip(Site::ALL) {
                s.pose.rot = (s.pose.rot * mount(site)).normalize();
            }
            g
        })
        .collect();
    let cal = Calibration::from_frames(&frames[..1], &SiteMap::default()).unwrap();
    let cfg = PipelineConfig::default();
    let model = StandardModel::default();
    let a = Store::open(&dir.path().join("a")).unwrap();
    let src = TakeSource::Live { port: "/dev/ttyUSB0".into() };
    let take = a.begin_take("a", None, src, Some(cal), &SiteMap::default(), None).unwrap();
    let mut ingest = Ingest::new(&a, take, &cfg, &model, cal, &SiteMap::default(), None).unwrap();
    for f in &frames {
        ingest.push(f).unwrap();
    }
    ingest.finish().unwrap();
    let exported = dir.path().join("export.bvh");
    export(&a, What::Take { take, from: None, to: None }, Format::Bvh, FrameKind::Raw, &cfg, &model, &exported)
        .unwrap();
    let b = Store::open(&dir.path().join("b")).unwrap();
    let jobs = import::plan(&[exported], None).unwrap();
    let c = import::check(jobs.into_iter().next().unwrap(), 30.0).unwrap();
    let importer = Importer { store: &b, cfg: &cfg, model: &model, names: true };
    let import::Outcome::Imported { take: back, .. } = importer.import(c, |_| {}).unwrap() else { panic!() };
    let keys = |s: &Store, t| -> Vec<(crate::part::Part, u64, u64, String)> {
        s.motions_of_take(t).unwrap().iter().map(|m| (m.part, m.start, m.end, m.key.to_string())).collect()
    };
    let (ka, kb) = (keys(&a, take), keys(&b, back));
    let same = ka.iter().filter(|k| kb.contains(k)).count();
    let cb = b.take(back).unwrap().unwrap().calibration.unwrap();
    println!(
        "tilted sensors: {same} of {} keys agree ({} re-imported); front {:?} → {:?}, waist height {} → {}",
        ka.len(),
        kb.len(),
        cal.front_local,
        cb.front_local,
        cal.waist_height,
        cb.waist_height
    );
    assert!(ka.len() > 10);
    assert!(same * 10 >= ka.len() * 9, "{same} of {}", ka.len());
}

#[test]
fn pages_of_whole_lines_laid_end_to_end_are_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let (store, take) = store_with_take(dir.path(), 3.0);
    let cfg = PipelineConfig::default();
    let model = StandardModel::default();
    let sel = select(&store, What::Take { take, from: None, to: None }).unwrap();
    let frames = SiteFrames::read(&store, &sel, FrameKind::Raw, &cfg, &model).unwrap();
    for format in [Format::Bvh, Format::Csv] {
        let mut whole = Vec::new();
        write(&frames, format, &mut whole).unwrap();
        // One page holds it all.
        let p = page(&frames, format, 0, usize::MAX).unwrap();
        assert_eq!((p.text.as_bytes(), p.bytes, p.next), (&whole[..], whole.len() as u64, None));
        // Small pages (smaller than a BVH motion line too): whole lines, end to end.
        for limit in [100, 4096] {
            let (mut text, mut offset, mut pages) = (String::new(), Some(0), 0);
            while let Some(o) = offset {
                let p = page(&frames, format, o, limit).unwrap();
                assert!(p.text.ends_with('\n'), "{format:?} page at {o}");
                assert!(p.text.len() <= limit || p.text.lines().count() == 1, "{format:?} page at {o}");
                assert_eq!(p.bytes, whole.len() as u64);
                text.push_str(&p.text);
                offset = p.next;
                pages += 1;
            }
            assert_eq!(text.as_bytes(), &whole[..], "{format:?} in pages of {limit}");
            assert!(pages > 1);
        }
        // An offset inside a line, or past the end, is refused.
        assert!(matches!(page(&frames, format, 3, 4096), Err(ExportError::BadOffset { offset: 3, .. })));
        let past = whole.len() as u64;
        assert!(matches!(page(&frames, format, past, 4096), Err(ExportError::BadOffset { .. })));
    }
}
