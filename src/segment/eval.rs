//! The boundary evaluation of `buyofu eval-boundaries`: the detector against known cuts.
//!
//! **Synthetic.** The built-in performer's kata ([`Performance::kata`], tempo 1) for each
//! actor and seed, recorded as a file would be ([`Performance::clip`] at 100 fps, then
//! [`recording::from_clip`] to 30 fps), standardized ([`StandardModel::default`],
//! [`SiteMap::default`], [`UpperFrame::Heading`]) and cut by one detector per part on the
//! part's default sites. The truth of a part is the internal boundaries of its truth rows
//! (every row's start except frame 0), each in the middle of a whole-body hold. A found
//! boundary that matches none and lies where the part holds its posture (outside its
//! movements shrunk by the tolerance) is left out of the score, as `ignored`: a hold cut
//! at its ends as well splits no motion of the part (the detector cuts a long hold at both
//! ends, where the Shorin-ryu clips are cut), as a cut near a don't-care join below.
//!
//! **Shorin-ryu sessions.** The dataset's own cut clips
//! (`hachaj-shorinryu-techniques/ShoriunRiu_N/<technique>/*.bvh`, 100 fps), sorted by path,
//! joined end to end at 30 fps into one take per session, standardized with one calibration
//! (the first clip's), and cut the same way. Each clip is one basic motion of the whole
//! body, so the true boundaries are the join points. Per part that needs care: a part may
//! not move at all in a technique (the head in a kick). A part is *active* in a clip when
//! its representative site moves away from where the clip started by at least
//! [`ACTIVE_POS_M`] or turns by [`ACTIVE_ROT_RAD`], relative to its chain's root sensor
//! ([`parent`]: the head and hands relative to the chest, the chest to the waist, the feet
//! as standardized) — the part's own joints moving, as the synthetic truth counts a part's
//! motion by its own posture changing, not by being carried. Then, per part:
//! - a join between two clips in which the part is active is a true boundary of the part;
//! - a join where it is active on one side only is *don't care*: by the convention of the
//!   synthetic truth a still stretch belongs to the motion before it, so the boundary would
//!   fall elsewhere, yet cutting at the join is not wrong either; found boundaries within
//!   the tolerance of such a join (and not of a true one) are left out of the score;
//! - a join where it is still on both sides is no boundary of the part (finding one there
//!   is a false positive).
//!
//! Besides the per-part scores (and `overall`: their counts added), `pooled` scores the
//! body: every join is true, and the found boundaries are those of all parts together,
//! where boundaries of different parts within the tolerance of each other count once
//! (clustered from the earliest: a cluster takes every boundary within `tol` of its first
//! one, and stands at the cluster's median).

use super::f1::{self, Score};
use super::{detect, parent, DetectorConfig};
use crate::part::Part;
use crate::recording::{self, RecordingError};
use crate::site::SiteMap;
use crate::standardize::{StandardModel, Standardizer, StdFrame, UpperFrame};
use crate::synthetic::{add_noise, Actor, Performance};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The pipeline's frame rate, at which everything is scored.
pub const FPS: f32 = 30.0;

/// A part moving at least this far (m) within a clip is active in it.
pub const ACTIVE_POS_M: f32 = 0.10;

/// … or turning at least this much (rad, 20°).
pub const ACTIVE_ROT_RAD: f32 = 0.35;

/// The synthetic seeds the default configuration was tuned on (with Shorin-ryu session 1).
pub const TUNING_SEEDS: [u64; 4] = [1, 2, 3, 4];

/// The Shorin-ryu clips' own rate (their headers say `Frame Time: 0.0`).
pub const SHORINRYU_FPS: f32 = 100.0;

/// What went wrong reading the data.
#[derive(Debug, thiserror::Error)]
pub enum EvalError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{0}: no .bvh clips found")]
    NoClips(String),
}

/// One part's figures.
#[derive(Clone, Debug, Serialize)]
pub struct PartReport {
    pub part: Part,
    #[serde(flatten)]
    pub score: Score,
    /// Found boundaries left out near don't-care joins.
    pub ignored: u64,
    /// Mean of found − true over the matched pairs (frames; positive: found late).
    pub mean_offset: f64,
}

/// Figures of one data set.
#[derive(Clone, Debug, Serialize)]
pub struct SetReport {
    pub name: String,
    /// Whether the configuration was tuned on this set (`tuning`) or not (`held-out`).
    pub role: &'static str,
    pub takes: usize,
    pub frames: usize,
    pub parts: Vec<PartReport>,
    /// The parts' counts added.
    pub overall: Score,
    /// The body: all parts' boundaries together against every join (Shorin-ryu only).
    pub pooled: Option<Score>,
}

/// Standardizes a take with one calibration.
fn standardize(frames: &[crate::frame::Frame], cal: crate::standardize::Calibration) -> Vec<StdFrame> {
    let mut st = Standardizer::new(&StandardModel::default(), cal, &SiteMap::default(), UpperFrame::Heading);
    frames
        .iter()
        .map(|f| {
            let mut out = StdFrame::default();
            st.standardize(f, &mut out);
            out
        })
        .collect()
}

/// Per-part accumulators.
#[derive(Clone, Debug, Default)]
struct Acc {
    score: Score,
    ignored: u64,
    offset_sum: f64,
    offset_n: u64,
}

impl Acc {
    fn add(&mut self, truth: &[u64], found: &[u64], tol: u64) {
        self.score = self.score.add(&f1::score(truth, found, tol));
        for (t, f) in f1::pairs(truth, found, tol) {
            self.offset_sum += f as f64 - t as f64;
            self.offset_n += 1;
        }
    }

    fn report(&self, part: Part) -> PartReport {
        let mean_offset = if self.offset_n == 0 { 0.0 } else { self.offset_sum / self.offset_n as f64 };
        PartReport { part, score: self.score, ignored: self.ignored, mean_offset }
    }
}

fn finish(
    name: String,
    role: &'static str,
    takes: usize,
    frames: usize,
    acc: &[Acc; 5],
    pooled: Option<Score>,
) -> SetReport {
    let parts: Vec<PartReport> = Part::ALL.iter().map(|&p| acc[p.index()].report(p)).collect();
    let overall = parts.iter().fold(Score::from_counts(0, 0, 0), |s, p| s.add(&p.score));
    SetReport { name, role, takes, frames, parts, overall, pooled }
}

/// The synthetic evaluation over `actors` × `seeds` (tempo 1), with sensor noise `noise`
/// times the simulator's default (1 mm, 0.1°; 0: none).
pub fn synthetic(
    cfg: &DetectorConfig,
    tol: u64,
    actors: &[u32],
    seeds: &[u64],
    noise: f32,
    role: &'static str,
) -> SetReport {
    let takes: Vec<SyntheticTake> =
        actors.iter().flat_map(|&a| seeds.iter().map(move |&s| synthetic_take(a, s, noise))).collect();
    let mut r = score_synthetic(cfg, tol, &takes, role);
    let list = |v: &[u64]| v.iter().map(|x| x.to_string()).collect::<Vec<_>>().join(",");
    r.name = format!("synthetic seeds {}", list(seeds));
    if noise > 0.0 {
        r.name += &format!(" noise {noise}");
    }
    r
}

/// A synthetic take, standardized, with each part's true boundaries and movements.
pub struct SyntheticTake {
    pub frames: Vec<StdFrame>,
    pub truth: [Vec<u64>; 5],
    /// Per part, the frames `(start, end)` in which it moves.
    pub moving: [Vec<(u64, u64)>; 5],
}

/// Scores prepared synthetic takes.
pub fn score_synthetic(cfg: &DetectorConfig, tol: u64, takes: &[SyntheticTake], role: &'static str) -> SetReport {
    let mut acc: [Acc; 5] = Default::default();
    let mut frames = 0;
    for t in takes {
        frames += t.frames.len();
        for part in Part::ALL {
            let p = part.index();
            let found = detect(cfg, FPS, part.default_sites(), &t.frames);
            let near = |b: u64| t.truth[p].iter().any(|&x| x.abs_diff(b) <= tol);
            let moving = |b: u64| t.moving[p].iter().any(|&(s, e)| s + tol < b && b + tol < e);
            let kept: Vec<u64> = found.iter().copied().filter(|&b| near(b) || moving(b)).collect();
            acc[p].ignored += (found.len() - kept.len()) as u64;
            acc[p].add(&t.truth[p], &kept, tol);
        }
    }
    finish("synthetic".into(), role, takes.len(), frames, &acc, None)
}

/// One synthetic take, standardized, with each part's true boundaries and movements.
/// `noise`: sensor noise in multiples of 1 mm and 0.1° (the simulator's unit), seeded.
pub fn synthetic_take(actor: u32, seed: u64, noise: f32) -> SyntheticTake {
    let perf = Performance::kata(&Actor::preset(actor), seed, 1.0);
    let mut rec = recording::from_clip(perf.clip(100.0), Path::new("synthetic.bvh"), FPS)
        .expect("the synthetic performer records as a valid clip");
    if noise > 0.0 {
        use rand::SeedableRng;
        let mut rng = rand::rngs::SmallRng::seed_from_u64(seed ^ (u64::from(actor) << 32));
        let mut poses = [crate::frame::Pose::IDENTITY; 15];
        for f in &mut rec.frames {
            for (p, s) in poses.iter_mut().zip(f.samples()) {
                *p = s.pose;
            }
            add_noise(&mut poses, &mut rng, 0.001 * noise, 0.1f32.to_radians() * noise);
            for (s, p) in f.samples_mut().iter_mut().zip(&poses) {
                s.pose = *p;
            }
        }
    }
    let frames = standardize(&rec.frames, rec.calibration);
    let mut truth: [Vec<u64>; 5] = Default::default();
    for row in perf.truth(FPS) {
        if row.start > 0 {
            truth[row.part.index()].push(row.start as u64);
        }
    }
    let at = |t: f64| (t * f64::from(FPS)).round().max(0.0) as u64;
    let moving = Part::ALL.map(|p| perf.movements(p).iter().map(|&(s, e)| (at(s), at(e))).collect());
    SyntheticTake { frames, truth, moving }
}

/// The clips of one Shorin-ryu session: `dir/<technique>/*.bvh`, sorted by path.
pub fn session_clips(dir: &Path) -> Result<Vec<PathBuf>, EvalError> {
    let io = |e| EvalError::Io { path: dir.display().to_string(), source: e };
    let mut out = Vec::new();
    for t in std::fs::read_dir(dir).map_err(io)? {
        let t = t.map_err(io)?.path();
        if !t.is_dir() {
            continue;
        }
        let io = |e| EvalError::Io { path: t.display().to_string(), source: e };
        for f in std::fs::read_dir(&t).map_err(io)? {
            let f = f.map_err(io)?.path();
            if f.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")) {
                out.push(f);
            }
        }
    }
    out.sort();
    if out.is_empty() {
        return Err(EvalError::NoClips(dir.display().to_string()));
    }
    Ok(out)
}

/// A joined session: standardized frames, the join points, and per clip and part whether
/// the part is active.
pub struct Session {
    pub frames: Vec<StdFrame>,
    /// Start frame of every clip (the first is 0).
    pub starts: Vec<u64>,
    pub active: Vec<[bool; 5]>,
}

/// Joins the clips (30 fps raw frames end to end) and standardizes with the first clip's
/// calibration.
pub fn join_session(clips: &[PathBuf]) -> Result<Session, EvalError> {
    let mut raw = Vec::new();
    let mut starts = Vec::new();
    let mut cal = None;
    for p in clips {
        let rec = recording::load(p, None, Some(SHORINRYU_FPS), FPS)?;
        cal.get_or_insert(rec.calibration);
        starts.push(raw.len() as u64);
        raw.extend(rec.frames);
    }
    let Some(cal) = cal else { return Err(EvalError::NoClips(String::new())) };
    let frames = standardize(&raw, cal);
    let mut active = Vec::with_capacity(starts.len());
    for (i, &a) in starts.iter().enumerate() {
        let b = starts.get(i + 1).copied().unwrap_or(frames.len() as u64);
        let clip = &frames[a as usize..b as usize];
        let mut on = [false; 5];
        for part in Part::ALL {
            on[part.index()] = part.default_sites().iter().any(|&s| {
                let Some(first) = relative_pose(&clip[0], s) else { return false };
                clip.iter()
                    .filter_map(|f| relative_pose(f, s))
                    .any(|(p, q)| (p - first.0).length() >= ACTIVE_POS_M || q.angle_between(first.1) >= ACTIVE_ROT_RAD)
            });
        }
        active.push(on);
    }
    Ok(Session { frames, starts, active })
}

/// A site's pose relative to its chain's root ([`parent`]), as the detector measures it.
fn relative_pose(f: &StdFrame, s: crate::site::Site) -> Option<(glam::Vec3, glam::Quat)> {
    let x = f.get(s);
    if !x.valid {
        return None;
    }
    match parent(s) {
        None => Some((x.pos, x.rot)),
        Some(r) => {
            let r = f.get(r);
            r.valid.then(|| (r.rot.inverse() * (x.pos - r.pos), r.rot.inverse() * x.rot))
        }
    }
}

/// Boundaries of several lists within `tol` of each other as one: clusters from the
/// earliest, each at its median.
pub fn cluster(mut all: Vec<u64>, tol: u64) -> Vec<u64> {
    all.sort_unstable();
    let mut out = Vec::new();
    let mut i = 0;
    while i < all.len() {
        let mut j = i;
        while j < all.len() && all[j] - all[i] <= tol {
            j += 1;
        }
        out.push(all[i + (j - i - 1) / 2]);
        i = j;
    }
    out
}

/// The evaluation of one joined Shorin-ryu session.
pub fn shorinryu(cfg: &DetectorConfig, tol: u64, dir: &Path, role: &'static str) -> Result<SetReport, EvalError> {
    let clips = session_clips(dir)?;
    let s = join_session(&clips)?;
    Ok(score_session(cfg, tol, &s, dir.file_name().map_or("session".into(), |n| n.to_string_lossy().into()), role))
}

/// Scores a joined session (see the module doc for the truth per part).
pub fn score_session(cfg: &DetectorConfig, tol: u64, s: &Session, name: String, role: &'static str) -> SetReport {
    let mut acc: [Acc; 5] = Default::default();
    let mut all = Vec::new();
    for part in Part::ALL {
        let p = part.index();
        let found = detect(cfg, FPS, part.default_sites(), &s.frames);
        all.extend_from_slice(&found);
        let (mut truth, mut dont_care) = (Vec::new(), Vec::new());
        for i in 1..s.starts.len() {
            match (s.active[i - 1][p], s.active[i][p]) {
                (true, true) => truth.push(s.starts[i]),
                (false, false) => {}
                _ => dont_care.push(s.starts[i]),
            }
        }
        let near = |list: &[u64], b: u64| list.iter().any(|&t| t.abs_diff(b) <= tol);
        let kept: Vec<u64> = found.iter().copied().filter(|&b| near(&truth, b) || !near(&dont_care, b)).collect();
        acc[p].ignored += (found.len() - kept.len()) as u64;
        acc[p].add(&truth, &kept, tol);
    }
    let joins = &s.starts[1..];
    let pooled = f1::score(joins, &cluster(all, tol), tol);
    finish(name, role, 1, s.frames.len(), &acc, Some(pooled))
}

/// What `buyofu eval-boundaries` evaluates.
#[derive(Clone, Debug)]
pub struct EvalOptions {
    pub cfg: DetectorConfig,
    pub tol: u64,
    pub actors: Vec<u32>,
    /// Seeds of the synthetic katas; those in [`TUNING_SEEDS`] are scored as one set
    /// (tuned on), the others as another (held out).
    pub seeds: Vec<u64>,
    /// Synthetic sensor noise, in multiples of 1 mm and 0.1°.
    pub noise: f32,
    /// The data folder (holding `hachaj-shorinryu-techniques`), if there is one.
    pub data: Option<PathBuf>,
    /// Sessions tuned on (the others are reported as held out).
    pub tuning_sessions: Vec<u32>,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            cfg: DetectorConfig::default(),
            tol: 5,
            actors: vec![0, 1, 2],
            seeds: (1..=8).collect(),
            noise: 0.0,
            data: None,
            tuning_sessions: vec![1],
        }
    }
}

/// Runs the whole evaluation: synthetic first, then sessions 1–3 when the data is there.
pub fn run(o: &EvalOptions) -> Result<Vec<SetReport>, EvalError> {
    let (tuning, held): (Vec<u64>, Vec<u64>) = o.seeds.iter().partition(|s| TUNING_SEEDS.contains(s));
    let mut out = Vec::new();
    for (seeds, role) in [(tuning, "tuning"), (held, "held-out")] {
        if !seeds.is_empty() {
            out.push(synthetic(&o.cfg, o.tol, &o.actors, &seeds, o.noise, role));
        }
    }
    if let Some(data) = &o.data {
        for k in 1..=3u32 {
            let dir = data.join("hachaj-shorinryu-techniques").join(format!("ShoriunRiu_{k}"));
            let role = if o.tuning_sessions.contains(&k) { "tuning" } else { "held-out" };
            out.push(shorinryu(&o.cfg, o.tol, &dir, role)?);
        }
    }
    Ok(out)
}
