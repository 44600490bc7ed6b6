//! One take flowing into the store, raw first: every frame is appended before the
//! pipeline sees it, and a basic motion is stored only once all of its frames are in sled.
//! The daemon, `buyofu import` and the ingest benchmark all run takes through this.

use crate::frame::Frame;
use crate::part::Part;
use crate::pipeline::{CutMotion, Pipeline, PipelineConfig, PipelineError};
use crate::site::SiteMap;
use crate::standardize::{Calibration, StandardModel, StdFrame};
use crate::store::{FrameWriter, MotionId, NameEntry, NewMotion, Store, StoreError, TakeId, TakeRecord};
use std::collections::VecDeque;
use std::time::Duration;

#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
}

/// A stored motion, as the ingest reports it (for watchers).
#[derive(Clone, Debug, PartialEq)]
pub struct Stored {
    pub id: MotionId,
    pub motion: CutMotion,
}

/// A take being ingested.
pub struct Ingest {
    store: Store,
    writer: FrameWriter,
    pipeline: Pipeline,
    seq: u64,
    /// Cut motions whose frames are not all written yet.
    pending: VecDeque<CutMotion>,
    cut: Vec<CutMotion>,
    stored: Vec<Stored>,
    /// Who names supplied ranges (the uid of a label import or an operator).
    namer: Option<u32>,
}

impl Ingest {
    /// Starts ingesting frames into the open take `take`.
    pub fn new(
        store: &Store,
        take: TakeId,
        cfg: &PipelineConfig,
        model: &StandardModel,
        calibration: Calibration,
        sites: &SiteMap,
        history_frames: Option<usize>,
    ) -> Result<Ingest, IngestError> {
        let pipeline = Pipeline::new(cfg, model, calibration, sites, history_frames)?;
        let writer = store.frame_writer(take)?;
        let seq = writer.next_seq();
        Ok(Ingest {
            store: store.clone(),
            writer,
            pipeline,
            seq,
            pending: VecDeque::new(),
            cut: Vec::with_capacity(16),
            stored: Vec::with_capacity(16),
            namer: None,
        })
    }

    pub fn take(&self) -> TakeId {
        self.writer.take()
    }

    /// Seq the next frame gets.
    pub fn next_seq(&self) -> u64 {
        self.seq
    }

    pub fn set_namer(&mut self, uid: Option<u32>) {
        self.namer = uid;
    }

    pub fn pipeline(&self) -> &Pipeline {
        &self.pipeline
    }

    /// The last frame, standardized.
    pub fn last_standardized(&self) -> &StdFrame {
        self.pipeline.last_standardized()
    }

    /// Appends a frame (raw first), runs the pipeline, and stores the motions whose frames
    /// are written. Returns the motions stored by this call.
    pub fn push(&mut self, frame: &Frame) -> Result<&[Stored], IngestError> {
        self.stored.clear();
        self.writer.append(self.seq, frame)?;
        self.seq += 1;
        self.pipeline.push(frame, &mut self.cut);
        self.commit_ready()?;
        Ok(&self.stored)
    }

    /// A boundary now, for one part or all.
    pub fn mark(&mut self, part: Option<Part>) -> Result<&[Stored], IngestError> {
        self.stored.clear();
        self.pipeline.mark(part, &mut self.cut);
        self.commit_ready()?;
        Ok(&self.stored)
    }

    /// A supplied, named range `[start, end)`.
    pub fn supply(&mut self, part: Option<Part>, start: u64, end: u64, name: Option<String>) {
        self.pipeline.supply(part, start, end, name);
    }

    /// Flushes the frames if the oldest unflushed one is `max_age` old (the Durability
    /// convention: at least every 200 ms of live capture).
    pub fn maybe_flush(&mut self, max_age: Duration) -> Result<bool, IngestError> {
        let flushed = self.writer.maybe_flush(max_age)?;
        if flushed {
            self.stored.clear();
            self.commit_ready()?;
        }
        Ok(flushed)
    }

    /// Ends the take: the last motions, every frame flushed, the take closed.
    pub fn finish(mut self) -> Result<(TakeRecord, Vec<Stored>), IngestError> {
        self.stored.clear();
        self.pipeline.finish(&mut self.cut);
        self.writer.flush()?;
        self.commit_ready()?;
        let stored = std::mem::take(&mut self.stored);
        let rec = self.writer.close()?;
        Ok((rec, stored))
    }

    /// Ends the ingest without closing the take (the daemon keeps it open across a
    /// device loss); everything is flushed and the last motions are stored.
    pub fn flush(&mut self) -> Result<(), IngestError> {
        self.writer.flush()?;
        self.stored.clear();
        self.commit_ready()
    }

    fn commit_ready(&mut self) -> Result<(), IngestError> {
        self.pending.extend(self.cut.drain(..));
        let written = self.writer.written_through();
        while let Some(m) = self.pending.front() {
            if m.end > written {
                break;
            }
            let Some(m) = self.pending.pop_front() else { break };
            let name = m.name.clone().map(|name| NameEntry { name, uid: self.namer, ms: crate::time::utc_now_ms() });
            let id = self.store.add_motion(NewMotion {
                take: self.writer.take(),
                part: m.part,
                start: m.start,
                end: m.end,
                source: m.source,
                key: m.key.clone(),
                values: m.values.clone(),
                name,
            })?;
            self.stored.push(Stored { id, motion: m });
        }
        Ok(())
    }
}
