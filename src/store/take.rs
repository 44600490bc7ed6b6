//! Take records: one continuous recording, live or imported, and its life.
//!
//! `Open` while frames arrive; `Closed` when it ended normally; `Interrupted` when the
//! daemon died with it open (found at the next open, every flushed frame kept);
//! `Discarded` when an operator threw it away (data kept, hidden from searches, until
//! purged).

use super::codec::{self, KeyDesc};
use super::error::{Result, StoreError};
use super::frames;
use super::ids::TakeId;
use super::{Inner, Store};
use crate::site::SiteMap;
use crate::standardize::Calibration;
use crate::time::utc_now_ms;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::PathBuf;

const TREE: &str = "takes";

/// Where a take's frames came from.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TakeSource {
    /// Captured live from a tracker on a serial port.
    Live { port: String },
    /// Imported from a recorded file; `digest` identifies its content (re-import detection).
    File { path: PathBuf, digest: String },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TakeState {
    Open,
    Closed,
    Interrupted,
    Discarded,
}

impl TakeState {
    pub fn name(self) -> &'static str {
        match self {
            TakeState::Open => "open",
            TakeState::Closed => "closed",
            TakeState::Interrupted => "interrupted",
            TakeState::Discarded => "discarded",
        }
    }
}

impl fmt::Display for TakeState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A reconnect within a take: the link was down for `ms` after frame `after_seq`
/// (seqs run on across the gap).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Gap {
    pub after_seq: u64,
    pub ms: u64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TakeRecord {
    pub id: TakeId,
    pub actor: String,
    pub label: Option<String>,
    pub source: TakeSource,
    pub calibration: Option<Calibration>,
    /// UTC ms ([`crate::time`]).
    pub started_ms: i64,
    /// UTC ms when closed or discarded; `None` while open and for an interrupted take (the
    /// crash time is not known).
    pub stopped_ms: Option<i64>,
    pub state: TakeState,
    /// Frames stored: updated at every frame flush and at close; for an interrupted take
    /// counted from the blocks that reached the disk.
    pub frames: u64,
    /// The peer (Unix uid on the control socket) that started it.
    pub uid: Option<u32>,
    pub gaps: Vec<Gap>,
    /// Sensor index → site of its raw frames (the configured `tracker.sites` of a live take,
    /// the readers' default order for an imported file): every recomputation from the raw
    /// frames (re-keying, cutting, naming) standardizes with this map, not today's
    /// configuration. Schema 2; takes of schema 1 were upgraded with the default map.
    pub sites: SiteMap,
}

/// A take record of schema 1 (before `sites`), for the upgrade only.
#[derive(Deserialize)]
#[cfg_attr(test, derive(Serialize))]
pub(crate) struct TakeRecordV1 {
    id: TakeId,
    actor: String,
    label: Option<String>,
    source: TakeSource,
    calibration: Option<Calibration>,
    started_ms: i64,
    stopped_ms: Option<i64>,
    state: TakeState,
    frames: u64,
    uid: Option<u32>,
    gaps: Vec<Gap>,
}

impl TakeRecordV1 {
    /// Schema 1 kept no site map; its `rekey` always standardized with the default one, so
    /// that is the map its keys were last computed with.
    pub(crate) fn upgrade(self) -> TakeRecord {
        TakeRecord {
            id: self.id,
            actor: self.actor,
            label: self.label,
            source: self.source,
            calibration: self.calibration,
            started_ms: self.started_ms,
            stopped_ms: self.stopped_ms,
            state: self.state,
            frames: self.frames,
            uid: self.uid,
            gaps: self.gaps,
            sites: SiteMap::default(),
        }
    }

    /// The schema 1 record of `r` (tests write schema 1 databases with it).
    #[cfg(test)]
    pub(crate) fn of(r: TakeRecord) -> TakeRecordV1 {
        TakeRecordV1 {
            id: r.id,
            actor: r.actor,
            label: r.label,
            source: r.source,
            calibration: r.calibration,
            started_ms: r.started_ms,
            stopped_ms: r.stopped_ms,
            state: r.state,
            frames: r.frames,
            uid: r.uid,
            gaps: r.gaps,
        }
    }
}

impl Store {
    /// Starts a take and returns its id once the record is flushed.
    pub fn begin_take(
        &self,
        actor: &str,
        label: Option<&str>,
        source: TakeSource,
        calibration: Option<Calibration>,
        sites: &SiteMap,
        uid: Option<u32>,
    ) -> Result<TakeId> {
        let id = TakeId(self.inner.take_ids.next()?);
        let rec = TakeRecord {
            id,
            actor: actor.to_string(),
            label: label.map(str::to_string),
            source,
            calibration,
            started_ms: utc_now_ms(),
            stopped_ms: None,
            state: TakeState::Open,
            frames: 0,
            uid,
            gaps: Vec::new(),
            sites: sites.clone(),
        };
        codec::put(&self.inner.takes, TREE, &id.to_be_bytes(), &rec)?;
        self.inner.flush()?;
        Ok(id)
    }

    pub fn take(&self, id: TakeId) -> Result<Option<TakeRecord>> {
        codec::get(&self.inner.takes, TREE, &id.to_be_bytes())
    }

    /// Every take, in id order.
    pub fn takes(&self) -> Result<Vec<TakeRecord>> {
        self.inner
            .takes
            .iter()
            .map(|kv| {
                let (k, v) = kv.map_err(|e| StoreError::sled(e, "reading takes"))?;
                codec::decode(TREE, &k, &v)
            })
            .collect()
    }

    /// The most recent take (highest id, any state) whose source equals `source`.
    pub fn find_take_by_source(&self, source: &TakeSource) -> Result<Option<TakeRecord>> {
        for kv in self.inner.takes.iter().rev() {
            let (k, v) = kv.map_err(|e| StoreError::sled(e, "reading takes"))?;
            let rec: TakeRecord = codec::decode(TREE, &k, &v)?;
            if rec.source == *source {
                return Ok(Some(rec));
            }
        }
        Ok(None)
    }

    /// Sets (or replaces) a take's calibration, in any state (re-standardization). Flushed.
    pub fn set_calibration(&self, id: TakeId, calibration: Calibration) -> Result<()> {
        self.update_take(id, |r| {
            r.calibration = Some(calibration);
            Ok(())
        })?;
        self.inner.flush()
    }

    /// Records a reconnect of an open take (durable with the next frame flush).
    pub fn record_gap(&self, id: TakeId, after_seq: u64, ms: u64) -> Result<()> {
        self.update_take(id, |r| {
            require_open(r, "recording a gap")?;
            r.gaps.push(Gap { after_seq, ms });
            Ok(())
        })?;
        Ok(())
    }

    /// Ends an open take: writes the frames its writer still buffers, then marks it closed
    /// with the stop time. Flushed; returns the final record.
    pub fn close_take(&self, id: TakeId) -> Result<TakeRecord> {
        self.end_take(id, TakeState::Closed)
    }

    /// Throws a take away: hidden from searches, every byte kept until [`Store::purge_take`].
    /// An open take is ended first (its buffered frames written). Discarding a discarded take
    /// does nothing. Flushed.
    pub fn discard_take(&self, id: TakeId) -> Result<TakeRecord> {
        self.end_take(id, TakeState::Discarded)
    }

    /// Deletes a discarded take for good: its frames, motions, their index entries and name
    /// histories, then the record itself. Any other state is refused. The id is never
    /// reused. Flushed.
    pub fn purge_take(&self, id: TakeId) -> Result<()> {
        let rec = self.take(id)?.ok_or(StoreError::NoTake(id))?;
        if rec.state != TakeState::Discarded {
            return Err(StoreError::NotDiscarded { id, state: rec.state });
        }
        let i = &self.inner;
        let prefix = id.to_be_bytes();
        let sled_err = |what: &'static str| move |e| StoreError::sled(e, format_args!("purging take {id}: {what}"));
        // Motions first, the record last: a purge cut short by a crash leaves a discarded
        // take that can be purged again.
        for kv in i.motions_by_take.scan_prefix(prefix) {
            let (k, _) = kv.map_err(sled_err("reading the motion index"))?;
            let motion = super::ids::u64_key("motions_by_take", &k, 8)?.to_be_bytes();
            i.motions.remove(motion).map_err(sled_err("removing a motion"))?;
            i.names.remove(motion).map_err(sled_err("removing a name history"))?;
            i.motions_by_take.remove(&k).map_err(sled_err("removing an index entry"))?;
        }
        let mut batch = sled::Batch::default();
        for k in i.frames.scan_prefix(prefix).keys() {
            batch.remove(k.map_err(sled_err("reading frame blocks"))?);
        }
        i.frames.apply_batch(batch).map_err(sled_err("removing frame blocks"))?;
        i.takes.remove(prefix).map_err(sled_err("removing the record"))?;
        i.flush()
    }

    fn end_take(&self, id: TakeId, to: TakeState) -> Result<TakeRecord> {
        let rec = self.take(id)?.ok_or(StoreError::NoTake(id))?;
        match (rec.state, to) {
            (TakeState::Discarded, TakeState::Discarded) => return Ok(rec),
            (TakeState::Open, _) | (_, TakeState::Discarded) => {}
            (state, _) => return Err(StoreError::TakeNotOpen { id, state, doing: "closing" }),
        }
        let frames = match self.seal_writer(id, to)? {
            Some(n) => {
                // The frames are durable before the record says the take ended.
                self.inner.flush()?;
                n
            }
            None => frames::count_frames(&self.inner.frames, id)?,
        };
        let now = utc_now_ms();
        let rec = self.update_take(id, |r| {
            if to == TakeState::Closed {
                require_open(r, "closing")?;
            }
            if r.state == TakeState::Open {
                r.frames = frames;
            }
            r.state = to;
            r.stopped_ms.get_or_insert(now);
            Ok(())
        })?;
        self.inner.flush()?;
        Ok(rec)
    }

    /// Read-modify-write of a take record (safe against concurrent updates).
    pub(crate) fn update_take(&self, id: TakeId, f: impl FnMut(&mut TakeRecord) -> Result<()>) -> Result<TakeRecord> {
        update_take(&self.inner, id, f)
    }
}

pub(super) fn update_take(
    inner: &Inner,
    id: TakeId,
    f: impl FnMut(&mut TakeRecord) -> Result<()>,
) -> Result<TakeRecord> {
    codec::update(&inner.takes, TREE, &id.to_be_bytes(), f)?.ok_or(StoreError::NoTake(id))
}

pub(crate) fn require_open(r: &TakeRecord, doing: &'static str) -> Result<()> {
    if r.state == TakeState::Open {
        Ok(())
    } else {
        Err(StoreError::TakeNotOpen { id: r.id, state: r.state, doing })
    }
}

/// At open: every take still open was cut short by a crash. Marks it interrupted with the
/// frames that reached the disk, and flushes.
pub(super) fn recover(inner: &Inner) -> Result<Vec<TakeId>> {
    let mut open = Vec::new();
    for kv in inner.takes.iter() {
        let (k, v) = kv.map_err(|e| StoreError::sled(e, "reading takes"))?;
        let rec: TakeRecord = codec::decode(TREE, &k, &v)?;
        if rec.id.to_be_bytes()[..] != k[..] {
            return Err(StoreError::Corrupt {
                tree: TREE,
                key: KeyDesc(&k).to_string(),
                msg: format!("holds the record of take {}", rec.id),
            });
        }
        if rec.state == TakeState::Open {
            open.push(rec.id);
        }
    }
    for &id in &open {
        let frames = frames::count_frames(&inner.frames, id)?;
        update_take(inner, id, |r| {
            r.state = TakeState::Interrupted;
            r.frames = frames;
            Ok(())
        })?;
        tracing::warn!("take {id} was open at a crash: now interrupted, {frames} frames kept");
    }
    if !open.is_empty() {
        inner.flush()?;
    }
    Ok(open)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_have_names() {
        assert_eq!(TakeState::Interrupted.to_string(), "interrupted");
        assert_eq!(serde_json::to_string(&TakeState::Discarded).unwrap(), "\"discarded\"");
    }
}
