//! The real-time pipeline: raw frames → standardized frames → boundaries → keyed basic
//! motions. The daemon runs it on live frames and `buyofu import` on recorded files: the
//! same code, the same results.
//!
//! Memory is bounded: standardized frames live in a ring buffer as long as the longest
//! basic motion (`history_s`); per frame nothing is allocated. A motion that would
//! outgrow the history is cut where the history ends.
//!
//! Boundaries per part come from three inputs:
//! - *marks* ([`Pipeline::mark`]): an operator's "boundary now", for one part or all;
//! - *supplied ranges* ([`Pipeline::supply`]): a label file's `[start, end)` with a name,
//!   a motion of its own, independent of the boundary chain;
//! - the *detector* ([`PartDetector`]), with bounded look-ahead.
//!
//! With `boundaries = "both"`, a detected boundary within [`BOTH_WINDOW_S`] of a supplied
//! one is dropped: a detected boundary is held until that window has passed, so a mark
//! that comes just after it still wins.
//!
//! A motion between boundaries `a` and `b` spans frames `[a, b)` and is keyed over
//! `[a, b − 1]`.

use crate::frame::Frame;
use crate::key::{self, Key, KeyError, KeyParams, Ranges};
use crate::part::Part;
use crate::poses::Compare;
use crate::segment::{BoundaryMode, DetectorConfig, PartDetector};
use crate::site::{Site, SiteMap};
use crate::standardize::{Calibration, StandardModel, Standardizer, StdFrame, StdSample, UpperFrame};
use crate::store::BoundarySource;
use serde::{Deserialize, Serialize};

/// Detected boundaries this close to a supplied one are dropped in `both` mode.
pub const BOTH_WINDOW_S: f32 = 0.2;

/// The range search's default travel weight. Travel only weighs in the range search (the
/// paper's modes compare keys alone), and on the paper's key (n = m = 5, its five single
/// sites) half a level per m/s raised the mean of every evaluation measured (README, "The
/// range search's defaults"): continuous Shorin-ryu recall / precision 0.750 / 0.761 →
/// 0.836 / 0.837, pre-cut clips 0.861 → 0.914 (one rotation of three lower), Bandai across
/// styles 0.400 → 0.764.
pub const DEFAULT_TRAVEL: f32 = 0.5;

/// The default weight of a radian against a metre when poses are compared: a fifth, so that
/// a forearm turned a quarter of a turn weighs like a hand 0.3 m off on every axis (chosen
/// after seeing the pre-cut Shorin-ryu figures; the evaluation chooses its own on the teachers).
pub const DEFAULT_ROTATION: f32 = 0.2;

/// The default warp of poses compared: one sample point either way (chosen after seeing the
/// pre-cut Shorin-ryu figures, where it took each rotation to 0.98 or more; Bandai did not
/// change).
pub const DEFAULT_WARP: usize = 1;

/// Everything the pipeline is configured with.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// Frames per second of the stream.
    pub fps: f32,
    pub boundaries: BoundaryMode,
    pub upper_frame: UpperFrame,
    /// The longest basic motion kept whole, seconds.
    pub history_s: f32,
    pub n: usize,
    pub m: u8,
    /// Representative sites per part (a part's key is their concatenation).
    pub sites: PartSites,
    pub detector: DetectorConfig,
    /// Position ranges per part and axis; `None`: from the standard model's reach.
    pub ranges: Option<Ranges>,
    /// How much the body's travel ([`crate::travel`]) weighs beside the keys when the range
    /// search compares a window with a teacher: mean level difference added per m/s (and
    /// per radian of turn); 0 compares the keys alone. Default [`DEFAULT_TRAVEL`].
    pub travel: f32,
    /// What the range search compares a window with a teacher by: the paper's keys (the
    /// default) or the key sites' poses unquantized ([`crate::poses`]).
    pub compare: Compare,
    /// With `compare = "poses"`: what one radian between two orientations weighs beside one
    /// metre of position difference per axis.
    pub rotation: f32,
    /// With `compare = "poses"`: how many sample points a pose may be matched away from its
    /// own along one alignment of the two motions (0: none).
    pub warp: usize,
}

/// Representative sites of each part.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PartSites {
    pub head: Vec<Site>,
    pub right_arm: Vec<Site>,
    pub left_arm: Vec<Site>,
    pub trunk: Vec<Site>,
    pub legs: Vec<Site>,
}

impl PartSites {
    pub fn of(&self, p: Part) -> &[Site] {
        match p {
            Part::Head => &self.head,
            Part::RightArm => &self.right_arm,
            Part::LeftArm => &self.left_arm,
            Part::Trunk => &self.trunk,
            Part::Legs => &self.legs,
        }
    }
}

impl Default for PartSites {
    fn default() -> Self {
        let d = |p: Part| p.default_sites().to_vec();
        PartSites {
            head: d(Part::Head),
            right_arm: d(Part::RightArm),
            left_arm: d(Part::LeftArm),
            trunk: d(Part::Trunk),
            legs: d(Part::Legs),
        }
    }
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            fps: 30.0,
            boundaries: BoundaryMode::Both,
            upper_frame: UpperFrame::Heading,
            history_s: 60.0,
            n: 5,
            m: 5,
            sites: PartSites::default(),
            detector: DetectorConfig::default(),
            ranges: None,
            travel: DEFAULT_TRAVEL,
            compare: Compare::Keys,
            rotation: DEFAULT_ROTATION,
            warp: DEFAULT_WARP,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error(transparent)]
    Key(#[from] KeyError),
    #[error("part {0} has no representative site")]
    NoSites(Part),
    #[error("fps = {0}: must be positive")]
    Fps(f32),
    #[error("travel = {0}: a weight, finite and ≥ 0 (0: the keys alone)")]
    Travel(f32),
    #[error("rotation = {0}: a weight, finite and ≥ 0 (0: positions alone)")]
    Rotation(f32),
}

impl PipelineConfig {
    pub fn key_params(&self) -> Result<KeyParams, KeyError> {
        KeyParams::new(self.n, self.m)
    }

    pub fn ranges_or_default(&self, model: &StandardModel) -> Ranges {
        self.ranges.unwrap_or_else(|| Ranges::from_model(model))
    }

    /// Checks what `Pipeline::new` relies on.
    pub fn validate(&self) -> Result<(), PipelineError> {
        self.key_params()?;
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(PipelineError::Fps(self.fps));
        }
        for p in Part::ALL {
            if self.sites.of(p).is_empty() {
                return Err(PipelineError::NoSites(p));
            }
        }
        if !(self.travel.is_finite() && self.travel >= 0.0) {
            return Err(PipelineError::Travel(self.travel));
        }
        if !(self.rotation.is_finite() && self.rotation >= 0.0) {
            return Err(PipelineError::Rotation(self.rotation));
        }
        Ok(())
    }
}

/// A basic motion cut and keyed.
#[derive(Clone, Debug, PartialEq)]
pub struct BasicMotion {
    pub part: Part,
    /// Frames `[start, end)` of the take.
    pub start: u64,
    pub end: u64,
    pub source: BoundarySource,
    pub key: Key,
    pub values: Vec<f32>,
    /// The name a supplied range came with.
    pub name: Option<String>,
}

/// Standardized frames of the recent past.
struct StdHistory {
    frames: Vec<StdFrame>,
    /// Seq of the next frame to be pushed.
    next: u64,
}

impl StdHistory {
    fn new(cap: usize) -> StdHistory {
        StdHistory { frames: vec![StdFrame::default(); cap.max(2)], next: 0 }
    }

    fn cap(&self) -> u64 {
        self.frames.len() as u64
    }

    fn push(&mut self, f: &StdFrame) {
        let i = (self.next % self.cap()) as usize;
        self.frames[i] = *f;
        self.next += 1;
    }

    /// The oldest seq still held.
    fn oldest(&self) -> u64 {
        self.next.saturating_sub(self.cap())
    }

    fn sample(&self, seq: u64, site: Site) -> StdSample {
        if seq < self.oldest() || seq >= self.next {
            return StdSample::default();
        }
        *self.frames[(seq % self.cap()) as usize].get(site)
    }
}

/// A label file's range waiting for its last frame.
#[derive(Clone, Debug)]
struct Supplied {
    part: Part,
    start: u64,
    end: u64,
    name: Option<String>,
}

/// One part's boundary chain.
struct PartState {
    part: Part,
    /// Where the motion in progress began, and what put the boundary there.
    open: (u64, BoundarySource),
    detector: PartDetector,
    /// Detected boundaries held until the "both" window has passed.
    held: Vec<u64>,
    /// Recent supplied marks (for the "both" rule), pruned as time moves on.
    marks: Vec<u64>,
    /// Whether any mark came: in `supplied` mode a part never marked has no chain.
    marked: bool,
}

/// The streaming pipeline of one take.
pub struct Pipeline {
    cfg: PipelineConfig,
    params: KeyParams,
    ranges: Ranges,
    std: Standardizer,
    history: StdHistory,
    parts: Vec<PartState>,
    supplied: Vec<Supplied>,
    scratch: StdFrame,
    window: u64,
}

impl Pipeline {
    /// A pipeline for one actor's take. `history_frames` overrides the history length
    /// (import sizes it to the whole file so that any labelled range stays whole).
    pub fn new(
        cfg: &PipelineConfig,
        model: &StandardModel,
        calibration: Calibration,
        sites: &SiteMap,
        history_frames: Option<usize>,
    ) -> Result<Pipeline, PipelineError> {
        cfg.validate()?;
        let params = cfg.key_params()?;
        let cap = history_frames.unwrap_or((cfg.history_s * cfg.fps).ceil() as usize);
        let parts = Part::ALL
            .iter()
            .map(|&p| PartState {
                part: p,
                open: (0, BoundarySource::Detected),
                detector: PartDetector::new(&cfg.detector, cfg.fps, cfg.sites.of(p)),
                held: Vec::with_capacity(8),
                marks: Vec::with_capacity(8),
                marked: false,
            })
            .collect();
        Ok(Pipeline {
            params,
            ranges: cfg.ranges_or_default(model),
            std: Standardizer::new(model, calibration, sites, cfg.upper_frame),
            history: StdHistory::new(cap),
            parts,
            supplied: Vec::new(),
            scratch: StdFrame::default(),
            window: (BOTH_WINDOW_S * cfg.fps).round() as u64,
            cfg: cfg.clone(),
        })
    }

    pub fn params(&self) -> KeyParams {
        self.params
    }

    pub fn ranges(&self) -> &Ranges {
        &self.ranges
    }

    /// Seq the next frame will get.
    pub fn next_seq(&self) -> u64 {
        self.history.next
    }

    /// Frames the history holds: a supplied range longer than this cannot be keyed live.
    pub fn history_frames(&self) -> u64 {
        self.history.cap()
    }

    /// The standardized form of the last frame pushed.
    pub fn last_standardized(&self) -> &StdFrame {
        &self.scratch
    }

    /// Queues a supplied range `[start, end)` for one part or all, with a name. It is cut
    /// when its last frame has been pushed.
    pub fn supply(&mut self, part: Option<Part>, start: u64, end: u64, name: Option<String>) {
        for p in parts_of(part) {
            self.supplied.push(Supplied { part: p, start, end, name: name.clone() });
        }
    }

    /// An operator's mark: a boundary at the newest frame, for one part or all. Ignored in
    /// `detected` mode.
    pub fn mark(&mut self, part: Option<Part>, out: &mut Vec<BasicMotion>) {
        if self.cfg.boundaries == BoundaryMode::Detected || self.history.next == 0 {
            return;
        }
        let at = self.history.next - 1;
        for p in parts_of(part) {
            let i = p.index();
            self.parts[i].marks.push(at);
            self.parts[i].marked = true;
            self.parts[i].held.retain(|&d| d.abs_diff(at) > self.window);
            self.boundary(i, at, BoundarySource::Supplied, out);
        }
    }

    /// Pushes the next raw frame; appends any motion it completes to `out`.
    pub fn push(&mut self, frame: &Frame, out: &mut Vec<BasicMotion>) {
        self.std.standardize(frame, &mut self.scratch);
        self.history.push(&self.scratch);
        let seq = self.history.next - 1;
        for i in 0..self.parts.len() {
            if self.cfg.boundaries != BoundaryMode::Supplied {
                // The whole-body speed is the same for every part: measured once, by the
                // first part's detector.
                let found = match self.parts.split_at_mut(i) {
                    ([], rest) => rest[0].detector.push(seq, &self.scratch),
                    (done, rest) => rest[0].detector.push_following(seq, &self.scratch, &done[0].detector),
                };
                if let Some(b) = found {
                    self.parts[i].held.push(b);
                }
            }
            self.release_held(i, seq, out);
            // A motion may not outgrow the history.
            let (start, _) = self.parts[i].open;
            let chained = self.cfg.boundaries != BoundaryMode::Supplied || self.parts[i].marked;
            if chained && seq + 1 - start >= self.history.cap() {
                self.boundary(i, seq, BoundarySource::Detected, out);
            }
        }
        self.cut_supplied(seq, out);
    }

    /// Ends the take: pending boundaries, the motion in progress, and any supplied range
    /// whose end lies beyond the last frame (cut at the last frame).
    pub fn finish(&mut self, out: &mut Vec<BasicMotion>) {
        let end = self.history.next;
        if end == 0 {
            return;
        }
        for i in 0..self.parts.len() {
            if self.cfg.boundaries != BoundaryMode::Supplied {
                if let Some(b) = self.parts[i].detector.finish() {
                    self.parts[i].held.push(b);
                }
            }
            self.release_held(i, u64::MAX, out);
            if self.cfg.boundaries != BoundaryMode::Supplied || self.parts[i].marked {
                self.boundary(i, end, BoundarySource::Detected, out);
            }
        }
        for s in std::mem::take(&mut self.supplied) {
            self.emit_range(s.part, s.start, s.end.min(end), BoundarySource::Label, s.name, out);
        }
    }

    /// Commits held detected boundaries whose "both" window has passed.
    fn release_held(&mut self, i: usize, now: u64, out: &mut Vec<BasicMotion>) {
        let both = self.cfg.boundaries == BoundaryMode::Both;
        let wait = if both { self.window } else { 0 };
        while let Some(&d) = self.parts[i].held.first() {
            if d.saturating_add(wait) > now {
                break;
            }
            self.parts[i].held.remove(0);
            let near_mark = both && self.parts[i].marks.iter().any(|&m| m.abs_diff(d) <= self.window);
            if !near_mark {
                self.boundary(i, d, BoundarySource::Detected, out);
            }
        }
        let horizon = now.saturating_sub(self.window * 2 + self.parts[i].detector.lookahead());
        if now != u64::MAX {
            self.parts[i].marks.retain(|&m| m >= horizon);
        }
    }

    /// A boundary at `at` for part `i`: the open motion `[open, at)` is cut.
    fn boundary(&mut self, i: usize, at: u64, source: BoundarySource, out: &mut Vec<BasicMotion>) {
        let (start, start_source) = self.parts[i].open;
        if at <= start {
            return;
        }
        let part = self.parts[i].part;
        // A motion's boundary source is that of its start (the take's start counts as
        // detected unless a mark supplied it).
        let src = if start_source == BoundarySource::Supplied || source == BoundarySource::Supplied {
            BoundarySource::Supplied
        } else {
            BoundarySource::Detected
        };
        self.parts[i].open = (at, source);
        self.emit_range(part, start, at, src, None, out);
    }

    fn cut_supplied(&mut self, seq: u64, out: &mut Vec<BasicMotion>) {
        let mut k = 0;
        while k < self.supplied.len() {
            if self.supplied[k].end <= seq + 1 {
                let s = self.supplied.swap_remove(k);
                self.emit_range(s.part, s.start, s.end, BoundarySource::Label, s.name, out);
            } else {
                k += 1;
            }
        }
    }

    /// Keys frames `[start, end)` of `part` and appends the motion. Ranges of fewer than
    /// two frames, or older than the history, cannot be keyed and are skipped.
    fn emit_range(
        &self,
        part: Part,
        start: u64,
        end: u64,
        source: BoundarySource,
        name: Option<String>,
        out: &mut Vec<BasicMotion>,
    ) {
        // Saturating: a supplied range may end anywhere up to u64::MAX.
        let frames = end.saturating_sub(start);
        if frames < 2 || start < self.history.oldest() {
            if frames >= 2 {
                tracing::warn!(%part, start, end, "motion older than the history; not keyed");
            }
            return;
        }
        let sites = self.cfg.sites.of(part);
        match key::key_of(
            |s, site| self.history.sample(s, site),
            start,
            end - 1,
            part,
            sites,
            &self.ranges,
            self.params,
        ) {
            Ok((key, values)) => out.push(BasicMotion { part, start, end, source, key, values, name }),
            Err(e) => tracing::debug!(%part, start, end, error = %e, "motion not keyed"),
        }
    }
}

fn parts_of(part: Option<Part>) -> impl Iterator<Item = Part> {
    Part::ALL.into_iter().filter(move |p| part.is_none_or(|q| q == *p))
}
