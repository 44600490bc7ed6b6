//! One take flowing into the store, raw first: every frame is appended before the
//! pipeline sees it, and a basic motion is stored only once all of its frames are in sled.
//! The daemon's live takes ([`crate::daemon`]), `buyofu import`, `rekey`'s tests and the
//! ingest benchmark all run takes through this one engine.
//!
//! A take may start before its actor is calibrated (live capture): it then stores raw
//! frames only, and cutting starts when the calibration arrives
//! ([`Ingest::start_cutting`]), at the take's seq of that moment (its *offset*): the
//! pipeline numbers its frames from 0, the take from the offset, and motions are stored in
//! take seqs. An imported file is calibrated from the start (offset 0).
//!
//! [`Commit`] says when a cut motion reaches the store: live, in the frame that completes
//! it (its frames written at once if still buffered, the store flushed: visible within one
//! frame period, DESIGN's Durability); on import, as soon as the frame writer has written
//! its frames anyway (batch speed).

use crate::frame::Frame;
use crate::part::Part;
use crate::pipeline::{BasicMotion, Pipeline, PipelineConfig, PipelineError};
use crate::site::SiteMap;
use crate::standardize::{Calibration, StandardModel, StdFrame};
use crate::store::{FrameWriter, MotionRecord, NameEntry, NewMotion, Store, StoreError, TakeId, TakeRecord};
use std::collections::VecDeque;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

/// When a cut motion is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Commit {
    /// Once the frame writer has written its frames (import: no extra flushes).
    WhenWritten,
    /// At once: its frames written if still buffered, the store flushed (live capture).
    Eager,
}

/// A named range supplied to the pipeline and who named it (take seqs).
struct Namer {
    start: u64,
    end: u64,
    name: String,
    uid: Option<u32>,
}

/// The pipeline of a take and where its frame 0 lies in the take.
struct TakePipeline {
    pipeline: Pipeline,
    offset: u64,
    cut: Vec<BasicMotion>,
    /// Cut motions (take seqs) whose frames are not all written yet.
    pending: VecDeque<BasicMotion>,
    namers: Vec<Namer>,
}

impl TakePipeline {
    /// Drops the namers of ranges already stored (their last frame is written and no cut
    /// motion of theirs waits), so that they count no more as pending.
    fn forget_stored_names(&mut self, written: u64) {
        let pending = &self.pending;
        self.namers.retain(|n| n.end > written || pending.iter().any(|m| m.start == n.start));
    }
}

/// A take being ingested.
pub struct Ingest {
    store: Store,
    writer: FrameWriter,
    /// The take's sensor order ([`TakeRecord::sites`]).
    sites: SiteMap,
    cutter: Option<TakePipeline>,
    history_frames: Option<usize>,
    seq: u64,
    commit: Commit,
    /// Motions stored by the last call.
    stored: Vec<MotionRecord>,
}

impl Ingest {
    /// Starts ingesting frames into the open take `take`, cutting from its next frame with
    /// `calibration` (an import: [`Commit::WhenWritten`]).
    pub fn new(
        store: &Store,
        take: TakeId,
        cfg: &PipelineConfig,
        model: &StandardModel,
        calibration: Calibration,
        sites: &SiteMap,
        history_frames: Option<usize>,
    ) -> Result<Ingest, IngestError> {
        let mut ingest = Ingest::uncut(store, take, sites, history_frames, Commit::WhenWritten)?;
        ingest.start_cutting(calibration, cfg, model)?;
        Ok(ingest)
    }

    /// Resumes or starts the open take `rec` with its own site map; it cuts from its next
    /// frame when it has a calibration, else stores raw frames until
    /// [`Ingest::start_cutting`].
    pub fn open(
        store: &Store,
        rec: &TakeRecord,
        cfg: &PipelineConfig,
        model: &StandardModel,
        commit: Commit,
    ) -> Result<Ingest, IngestError> {
        let mut ingest = Ingest::uncut(store, rec.id, &rec.sites, None, commit)?;
        if let Some(cal) = rec.calibration {
            ingest.start_cutting(cal, cfg, model)?;
        }
        Ok(ingest)
    }

    fn uncut(
        store: &Store,
        take: TakeId,
        sites: &SiteMap,
        history_frames: Option<usize>,
        commit: Commit,
    ) -> Result<Ingest, IngestError> {
        let writer = store.frame_writer(take)?;
        let seq = writer.next_seq();
        Ok(Ingest {
            store: store.clone(),
            writer,
            sites: sites.clone(),
            cutter: None,
            history_frames,
            seq,
            commit,
            stored: Vec::with_capacity(16),
        })
    }

    /// Starts cutting basic motions from the next frame on.
    pub fn start_cutting(
        &mut self,
        cal: Calibration,
        cfg: &PipelineConfig,
        model: &StandardModel,
    ) -> Result<(), IngestError> {
        let pipeline = Pipeline::new(cfg, model, cal, &self.sites, self.history_frames)?;
        self.cutter = Some(TakePipeline {
            pipeline,
            offset: self.seq,
            cut: Vec::with_capacity(16),
            pending: VecDeque::new(),
            namers: Vec::new(),
        });
        Ok(())
    }

    pub fn take(&self) -> TakeId {
        self.writer.take()
    }

    /// Seq the next frame gets (= frames in the take).
    pub fn next_seq(&self) -> u64 {
        self.seq
    }

    /// The take seq from which motions are cut (None: not calibrated yet).
    pub fn cut_from(&self) -> Option<u64> {
        self.cutter.as_ref().map(|c| c.offset)
    }

    /// Named ranges supplied and not yet stored (None: not cutting).
    pub fn pending_names(&self) -> Option<usize> {
        self.cutter.as_ref().map(|c| c.namers.len())
    }

    /// The supplied names whose range has fewer than 2 frames before `end`: ending the
    /// take at `end` cannot cut them. (from, to, name) in take seqs.
    pub fn names_without_frames(&self, end: u64) -> Vec<(u64, u64, String)> {
        let Some(c) = &self.cutter else { return Vec::new() };
        c.namers.iter().filter(|n| n.start.saturating_add(2) > end).map(|n| (n.start, n.end, n.name.clone())).collect()
    }

    /// The longest range the pipeline keys from its history (None: not cutting).
    pub fn history_frames(&self) -> Option<u64> {
        self.cutter.as_ref().map(|c| c.pipeline.history_frames())
    }

    /// The standardized form of the last frame, when cutting.
    pub fn last_standardized(&self) -> Option<&StdFrame> {
        self.cutter.as_ref().map(|c| c.pipeline.last_standardized())
    }

    /// The motions stored by the last call (each call starts the list anew).
    pub fn stored(&self) -> &[MotionRecord] {
        &self.stored
    }

    /// Takes the motions stored by the last call (for a publisher: no copy).
    pub fn drain_stored(&mut self) -> std::vec::Drain<'_, MotionRecord> {
        self.stored.drain(..)
    }

    /// Appends a frame (raw first), runs the pipeline, and stores the motions it completed.
    /// Returns the frame's seq.
    pub fn push(&mut self, frame: &Frame) -> Result<u64, IngestError> {
        self.stored.clear();
        let seq = self.seq;
        self.writer.append(seq, frame)?;
        self.seq += 1;
        if let Some(c) = &mut self.cutter {
            c.pipeline.push(frame, &mut c.cut);
        }
        self.commit_ready()?;
        Ok(seq)
    }

    /// A boundary at the newest frame, for one part or all. Returns its seq, or None when
    /// no frame has been cut yet.
    pub fn mark(&mut self, part: Option<Part>) -> Result<Option<u64>, IngestError> {
        self.stored.clear();
        let Some(c) = &mut self.cutter else { return Ok(None) };
        if c.pipeline.next_seq() == 0 {
            return Ok(None);
        }
        c.pipeline.mark(part, &mut c.cut);
        self.commit_ready()?;
        Ok(Some(self.seq - 1))
    }

    /// A supplied range `[start, end)` of take seqs, with its name and who gave it; cut
    /// when its last frame has come. Ignored unless cutting; the caller checks that `start`
    /// is not before the cut began.
    pub fn supply(&mut self, part: Option<Part>, start: u64, end: u64, name: Option<String>, uid: Option<u32>) {
        let Some(c) = &mut self.cutter else { return };
        if let Some(n) = &name {
            c.namers.push(Namer { start, end, name: n.clone(), uid });
        }
        let off = c.offset;
        c.pipeline.supply(part, start.saturating_sub(off), end.saturating_sub(off), name);
    }

    /// Flushes the frames if the oldest unflushed one is `max_age` old (the Durability
    /// convention: at least every 200 ms of live capture).
    pub fn maybe_flush(&mut self, max_age: Duration) -> Result<bool, IngestError> {
        self.stored.clear();
        let flushed = self.writer.maybe_flush(max_age)?;
        if flushed {
            self.commit_ready()?;
        }
        Ok(flushed)
    }

    /// Makes every frame so far durable and stores the motions that completes, without
    /// closing the take (the daemon keeps it open across a device loss).
    pub fn flush(&mut self) -> Result<(), IngestError> {
        self.stored.clear();
        self.writer.flush()?;
        self.commit_ready()
    }

    /// Ends the take: pending boundaries and the motions in progress, every frame flushed,
    /// the take closed. Returns the closed record and the motions this stored.
    pub fn finish(mut self) -> Result<(TakeRecord, Vec<MotionRecord>), IngestError> {
        self.stored.clear();
        if let Some(c) = &mut self.cutter {
            c.pipeline.finish(&mut c.cut);
        }
        self.writer.flush()?;
        self.commit_ready()?;
        let stored = std::mem::take(&mut self.stored);
        let rec = self.writer.close()?;
        Ok((rec, stored))
    }

    /// Stores the cut motions whose frames are all written (for [`Commit::Eager`], writing
    /// them first if need be).
    fn commit_ready(&mut self) -> Result<(), IngestError> {
        let Some(c) = &mut self.cutter else { return Ok(()) };
        for mut m in c.cut.drain(..) {
            m.start += c.offset;
            m.end += c.offset;
            c.pending.push_back(m);
        }
        if c.pending.is_empty() {
            c.forget_stored_names(self.writer.written_through());
            return Ok(());
        }
        if self.commit == Commit::Eager && c.pending.iter().any(|m| m.end > self.writer.written_through()) {
            self.writer.flush()?;
        }
        let written = self.writer.written_through();
        let before = self.stored.len();
        while c.pending.front().is_some_and(|m| m.end <= written) {
            let Some(m) = c.pending.pop_front() else { break };
            let name = m.name.map(|name| {
                let uid = c
                    .namers
                    .iter()
                    .find(|n| n.start == m.start && n.end == m.end && n.name == name)
                    .and_then(|n| n.uid);
                NameEntry { name, uid, ms: crate::time::utc_now_ms() }
            });
            let rec = self.store.insert_motion(NewMotion {
                take: self.writer.take(),
                part: m.part,
                start: m.start,
                end: m.end,
                source: m.source,
                key: m.key,
                values: m.values,
                name,
            })?;
            self.stored.push(rec);
        }
        c.forget_stored_names(written);
        if self.commit == Commit::Eager && self.stored.len() > before {
            self.store.flush()?;
        }
        Ok(())
    }
}
