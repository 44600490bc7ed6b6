//! A range of a take's *stored* raw frames, standardized and keyed: the one path from the
//! store back to keys, shared by naming a range of frames, the standardized frames of a
//! motion, and re-keying. Standardization uses the take's own calibration and site map
//! ([`TakeRecord::sites`]) and keying is the pipeline's ([`key::key_of`]), so a range keyed
//! here gets the key the live pipeline gave (or would have given) it.

use crate::frame::Frame;
use crate::key::{self, Key, KeyError, KeyParams, Ranges};
use crate::part::Part;
use crate::site::Site;
use crate::standardize::{StandardModel, Standardizer, StdFrame, StdSample, UpperFrame};
use crate::store::{Store, StoreError, TakeId, TakeRecord};

/// Why a range cannot be read or keyed.
#[derive(Debug, thiserror::Error)]
pub enum RangeError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("take {take} has no frame {seq} (stored frames jump to {next})")]
    Hole { take: TakeId, seq: u64, next: u64 },
    #[error("take {take} has {have} stored frames (0..{have}); frames {from}..{to} lie beyond")]
    Beyond { take: TakeId, have: u64, from: u64, to: u64 },
    #[error("take {take} (actor {actor}) has no calibration: its frames cannot be standardized")]
    NotCalibrated { take: TakeId, actor: String },
}

/// The raw frames `[from, to)` of a take, every one of them.
pub fn raw_frames(store: &Store, take: TakeId, from: u64, to: u64) -> Result<Vec<(u64, Frame)>, RangeError> {
    let mut out = Vec::with_capacity(to.saturating_sub(from).min(1 << 16) as usize);
    for r in store.frames_from(take, from) {
        let (seq, f) = r?;
        if seq < from {
            continue;
        }
        if seq >= to {
            break;
        }
        let want = from + out.len() as u64;
        if seq != want {
            return Err(RangeError::Hole { take, seq: want, next: seq });
        }
        out.push((seq, f));
    }
    if (out.len() as u64) < to.saturating_sub(from) {
        return Err(RangeError::Beyond { take, have: store.frame_count(take)?, from, to });
    }
    Ok(out)
}

/// Standardized frames of a take from seq `first` on (frames missing from the store are
/// invalid samples).
#[derive(Clone, Debug, Default)]
pub struct Standardized {
    first: u64,
    frames: Vec<StdFrame>,
}

impl Standardized {
    /// Frames `[from, to)`, every one of them stored.
    pub fn range(
        store: &Store,
        take: &TakeRecord,
        from: u64,
        to: u64,
        upper: UpperFrame,
        model: &StandardModel,
    ) -> Result<Standardized, RangeError> {
        let mut std = standardizer(take, upper, model)?;
        let raw = raw_frames(store, take.id, from, to)?;
        let mut frames = vec![StdFrame::default(); raw.len()];
        for ((_, f), out) in raw.iter().zip(&mut frames) {
            std.standardize(f, out);
        }
        Ok(Standardized { first: from, frames })
    }

    /// Every stored frame of a take (re-keying: one pass over the take for all its motions).
    pub fn whole(
        store: &Store,
        take: &TakeRecord,
        upper: UpperFrame,
        model: &StandardModel,
    ) -> Result<Standardized, RangeError> {
        let mut std = standardizer(take, upper, model)?;
        let mut first = None;
        let mut frames: Vec<StdFrame> = Vec::new();
        for r in store.frames(take.id) {
            let (seq, f) = r?;
            let base = *first.get_or_insert(seq);
            let i = (seq - base) as usize;
            frames.resize(i + 1, StdFrame::default());
            std.standardize(&f, &mut frames[i]);
        }
        Ok(Standardized { first: first.unwrap_or(0), frames })
    }

    /// Frames held in memory (a recording or a joined take), standardized with `cal` and
    /// `sites`, numbered from 0.
    pub fn of_frames(
        frames: &[Frame],
        cal: crate::standardize::Calibration,
        sites: &crate::site::SiteMap,
        upper: UpperFrame,
        model: &StandardModel,
    ) -> Standardized {
        let mut std = Standardizer::new(model, cal, sites, upper);
        let mut out = vec![StdFrame::default(); frames.len()];
        for (f, o) in frames.iter().zip(&mut out) {
            std.standardize(f, o);
        }
        Standardized { first: 0, frames: out }
    }

    /// Frames already standardized, numbered from 0.
    pub fn of_std(frames: Vec<StdFrame>) -> Standardized {
        Standardized { first: 0, frames }
    }

    /// The standardized frames, in seq order from the first.
    pub fn as_slice(&self) -> &[StdFrame] {
        &self.frames
    }

    /// The sample of `site` at take seq `seq` (invalid outside the range).
    pub fn sample(&self, seq: u64, site: Site) -> StdSample {
        self.frames.get(seq.wrapping_sub(self.first) as usize).map(|f| *f.get(site)).unwrap_or_default()
    }

    /// The root sample (the body's place and heading) at take seq `seq` (invalid outside).
    pub fn root(&self, seq: u64) -> StdSample {
        self.frames.get(seq.wrapping_sub(self.first) as usize).map(|f| f.root).unwrap_or_default()
    }

    /// The key of `part` over the basic motion `[from, to)` (keyed over `[from, to − 1]`).
    pub fn key(
        &self,
        from: u64,
        to: u64,
        part: Part,
        sites: &[Site],
        ranges: &Ranges,
        params: KeyParams,
    ) -> Result<(Key, Vec<f32>), KeyError> {
        key::key_of(|s, site| self.sample(s, site), from, to.saturating_sub(1), part, sites, ranges, params)
    }

    /// Frames in the range.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// `(seq, frame)` pairs, in seq order.
    pub fn frames(&self) -> impl Iterator<Item = (u64, &StdFrame)> + '_ {
        self.frames.iter().enumerate().map(|(i, f)| (self.first + i as u64, f))
    }
}

fn standardizer(take: &TakeRecord, upper: UpperFrame, model: &StandardModel) -> Result<Standardizer, RangeError> {
    let cal = take.calibration.ok_or_else(|| RangeError::NotCalibrated { take: take.id, actor: take.actor.clone() })?;
    Ok(Standardizer::new(model, cal, &take.sites, upper))
}
