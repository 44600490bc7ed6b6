//! One live take: an [`Ingest`] (the one engine, raw first, motions committed eagerly) and
//! what only live capture has: who started it, and the gaps a lost device leaves.

use crate::frame::Frame;
use crate::ingest::{Commit, Ingest, IngestError};
use crate::part::Part;
use crate::pipeline::PipelineConfig;
use crate::standardize::{Calibration, StandardModel, StdFrame};
use crate::store::{MotionRecord, Store, TakeId, TakeRecord};
use std::time::{Duration, Instant};

/// A take being captured.
pub struct LiveTake {
    pub id: TakeId,
    pub actor: String,
    pub label: Option<String>,
    pub uid: Option<u32>,
    pub started_ms: i64,
    ingest: Ingest,
    /// Basic motions stored so far.
    pub motions: u64,
    /// Gaps recorded so far.
    pub gaps: u64,
    /// The device was lost after this seq, whose frame came at this monotonic ns; and when.
    lost: Option<(u64, u64, Instant)>,
    /// Monotonic ns of the last frame.
    last_ns: u64,
}

impl LiveTake {
    /// Opens the take's frame writer (with its own site map); with a calibration the
    /// pipeline starts at once.
    pub fn new(
        store: &Store,
        rec: &TakeRecord,
        cfg: &PipelineConfig,
        model: &StandardModel,
    ) -> Result<LiveTake, IngestError> {
        Ok(LiveTake {
            id: rec.id,
            actor: rec.actor.clone(),
            label: rec.label.clone(),
            uid: rec.uid,
            started_ms: rec.started_ms,
            ingest: Ingest::open(store, rec, cfg, model, Commit::Eager)?,
            motions: 0,
            gaps: 0,
            lost: None,
            last_ns: 0,
        })
    }

    /// Starts cutting basic motions from the next frame on.
    pub fn start_cutting(
        &mut self,
        cal: Calibration,
        cfg: &PipelineConfig,
        model: &StandardModel,
    ) -> Result<(), IngestError> {
        self.ingest.start_cutting(cal, cfg, model)
    }

    /// Whether basic motions are being cut.
    pub fn cutting(&self) -> bool {
        self.ingest.cut_from().is_some()
    }

    /// The take seq from which motions are cut.
    pub fn cut_from(&self) -> Option<u64> {
        self.ingest.cut_from()
    }

    /// The seq the next frame gets (= frames in the take).
    pub fn next_seq(&self) -> u64 {
        self.ingest.next_seq()
    }

    /// Named ranges waiting for their frames (0 when not cutting).
    pub fn pending_names(&self) -> usize {
        self.ingest.pending_names().unwrap_or(0)
    }

    /// The longest range keyed live, in frames (the pipeline's history).
    pub fn history_frames(&self) -> Option<u64> {
        self.ingest.history_frames()
    }

    /// The standardized form of the last frame, when cutting.
    pub fn last_standardized(&self) -> Option<&StdFrame> {
        self.ingest.last_standardized()
    }

    /// Appends a frame (raw first), runs the pipeline, stores what it completed into `out`.
    pub fn push(&mut self, frame: &Frame, out: &mut Vec<MotionRecord>) -> Result<u64, IngestError> {
        let seq = self.ingest.push(frame)?;
        self.last_ns = frame.received_ns;
        self.collect(out);
        Ok(seq)
    }

    /// An operator's boundary at the newest frame. Returns its seq, or `None` when no frame
    /// has been cut yet.
    pub fn mark(&mut self, part: Option<Part>, out: &mut Vec<MotionRecord>) -> Result<Option<u64>, IngestError> {
        let at = self.ingest.mark(part)?;
        self.collect(out);
        Ok(at)
    }

    /// A named range `[start, end)` of take seqs, cut when its last frame has come. The
    /// caller checks that the take is cutting and that `start` is not before the cut began.
    pub fn supply(&mut self, part: Option<Part>, start: u64, end: u64, name: &str, uid: Option<u32>) {
        self.ingest.supply(part, start, end, Some(name.to_string()), uid);
    }

    /// Flushes when the oldest unflushed frame is `max_age` old.
    pub fn maybe_flush(&mut self, max_age: Duration, out: &mut Vec<MotionRecord>) -> Result<bool, IngestError> {
        let flushed = self.ingest.maybe_flush(max_age)?;
        self.collect(out);
        Ok(flushed)
    }

    /// Makes every frame so far durable.
    pub fn flush(&mut self, out: &mut Vec<MotionRecord>) -> Result<(), IngestError> {
        self.ingest.flush()?;
        self.collect(out);
        Ok(())
    }

    /// The device was lost: remembered to record the gap when it comes back.
    pub fn lost(&mut self) {
        if self.lost.is_none() {
            self.lost = Some((self.next_seq().saturating_sub(1), self.last_ns, Instant::now()));
        }
    }

    /// The device is back (its first frame is in): the gap is recorded, durable with the
    /// next flush, as the time between the frames on either side of it. Returns it.
    pub fn reconnected(&mut self, store: &Store) -> Result<Option<(u64, u64)>, IngestError> {
        let Some((after, before_ns, at)) = self.lost.take() else { return Ok(None) };
        let ms = if self.next_seq() > after + 1 && before_ns > 0 && self.last_ns > before_ns {
            (self.last_ns - before_ns) / 1_000_000
        } else {
            at.elapsed().as_millis() as u64
        };
        store.record_gap(self.id, after, ms)?;
        self.gaps += 1;
        Ok(Some((after, ms)))
    }

    /// Named ranges still waiting whose frames never came (fewer than 2 of them): ending
    /// the take now cannot cut them. (from, to, name).
    pub fn names_without_frames(&self) -> Vec<(u64, u64, String)> {
        self.ingest.names_without_frames(self.next_seq())
    }

    /// Ends the take: pending boundaries and the motions in progress, every frame flushed,
    /// the take closed.
    pub fn finish(mut self, store: &Store, out: &mut Vec<MotionRecord>) -> Result<TakeRecord, IngestError> {
        if let Some((after, _, at)) = self.lost.take() {
            // Still lost at the end: the gap runs to the end of the take.
            store.record_gap(self.id, after, at.elapsed().as_millis() as u64)?;
        }
        let (rec, stored) = self.ingest.finish()?;
        out.extend(stored);
        Ok(rec)
    }

    fn collect(&mut self, out: &mut Vec<MotionRecord>) {
        let before = out.len();
        out.extend(self.ingest.drain_stored());
        self.motions += (out.len() - before) as u64;
    }
}
