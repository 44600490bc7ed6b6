//! One live take, raw first: every frame is appended to the store before anything is
//! derived from it, and a basic motion is stored only once all of its frames are in sled.
//!
//! This is [`crate::ingest::Ingest`] for live capture, with one addition: a take may start
//! before its actor is calibrated. It then stores raw frames only, and the pipeline starts
//! when the calibration arrives, at the take's seq of that moment (its *offset*): the
//! pipeline numbers its frames from 0, the take from the offset.
//!
//! A motion is made visible (written to sled) in the frame that completes it: its frames
//! are written at once if they are still buffered, rather than at the next periodic flush,
//! so that it is visible within one frame period of its end boundary (Durability).

use crate::frame::Frame;
use crate::ingest::IngestError;
use crate::part::Part;
use crate::pipeline::{CutMotion, Pipeline, PipelineConfig};
use crate::site::SiteMap;
use crate::standardize::{Calibration, StandardModel, StdFrame};
use crate::store::{FrameWriter, MotionRecord, NameEntry, NewMotion, Store, TakeId, TakeRecord};
use std::collections::VecDeque;
use std::time::{Duration, Instant};

/// The pipeline of a take and where its frame 0 lies in the take.
struct Cutter {
    pipeline: Pipeline,
    offset: u64,
    cut: Vec<CutMotion>,
    /// Cut motions whose frames are not all written yet.
    pending: VecDeque<CutMotion>,
    /// Who supplied the named ranges `(start, end, name, uid)` (take seqs).
    namers: Vec<(u64, u64, String, Option<u32>)>,
}

/// A take being captured.
pub struct LiveTake {
    pub id: TakeId,
    pub actor: String,
    pub label: Option<String>,
    pub uid: Option<u32>,
    pub started_ms: i64,
    writer: FrameWriter,
    cutter: Option<Cutter>,
    next_seq: u64,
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
    /// Opens the take's frame writer; with a calibration the pipeline starts at frame 0.
    pub fn new(
        store: &Store,
        rec: &TakeRecord,
        cfg: &PipelineConfig,
        model: &StandardModel,
        sites: &SiteMap,
    ) -> Result<LiveTake, IngestError> {
        let writer = store.frame_writer(rec.id)?;
        let next_seq = writer.next_seq();
        let mut t = LiveTake {
            id: rec.id,
            actor: rec.actor.clone(),
            label: rec.label.clone(),
            uid: rec.uid,
            started_ms: rec.started_ms,
            writer,
            cutter: None,
            next_seq,
            motions: 0,
            gaps: 0,
            lost: None,
            last_ns: 0,
        };
        if let Some(cal) = rec.calibration {
            t.start_cutting(cal, cfg, model, sites)?;
        }
        Ok(t)
    }

    /// Starts cutting basic motions from the next frame on.
    pub fn start_cutting(
        &mut self,
        cal: Calibration,
        cfg: &PipelineConfig,
        model: &StandardModel,
        sites: &SiteMap,
    ) -> Result<(), IngestError> {
        let pipeline = Pipeline::new(cfg, model, cal, sites, None)?;
        self.cutter = Some(Cutter {
            pipeline,
            offset: self.next_seq,
            cut: Vec::with_capacity(16),
            pending: VecDeque::new(),
            namers: Vec::new(),
        });
        Ok(())
    }

    /// Whether basic motions are being cut.
    pub fn cutting(&self) -> bool {
        self.cutter.is_some()
    }

    /// The take seq from which motions are cut.
    pub fn cut_from(&self) -> Option<u64> {
        self.cutter.as_ref().map(|c| c.offset)
    }

    /// The seq the next frame gets (= frames in the take).
    pub fn next_seq(&self) -> u64 {
        self.next_seq
    }

    /// The standardized form of the last frame, when cutting.
    pub fn last_standardized(&self) -> Option<&StdFrame> {
        self.cutter.as_ref().map(|c| c.pipeline.last_standardized())
    }

    /// Appends a frame (raw first), runs the pipeline, stores what it completed into `out`.
    pub fn push(&mut self, store: &Store, frame: &Frame, out: &mut Vec<MotionRecord>) -> Result<u64, IngestError> {
        let seq = self.next_seq;
        self.writer.append(seq, frame)?;
        self.next_seq += 1;
        self.last_ns = frame.received_ns;
        if let Some(c) = &mut self.cutter {
            c.pipeline.push(frame, &mut c.cut);
        }
        self.commit(store, out)?;
        Ok(seq)
    }

    /// An operator's boundary at the newest frame. Returns its seq, or `None` when no frame
    /// has been cut yet.
    pub fn mark(
        &mut self,
        store: &Store,
        part: Option<Part>,
        out: &mut Vec<MotionRecord>,
    ) -> Result<Option<u64>, IngestError> {
        let Some(c) = &mut self.cutter else { return Ok(None) };
        if c.pipeline.next_seq() == 0 {
            return Ok(None);
        }
        c.pipeline.mark(part, &mut c.cut);
        let at = self.next_seq - 1;
        self.commit(store, out)?;
        Ok(Some(at))
    }

    /// A named range `[start, end)` of take seqs, cut when its last frame has come. The
    /// caller checks that the take is cutting and that `start` is not before the cut began.
    pub fn supply(&mut self, part: Option<Part>, start: u64, end: u64, name: &str, uid: Option<u32>) {
        if let Some(c) = &mut self.cutter {
            c.namers.push((start, end, name.to_string(), uid));
            c.pipeline.supply(part, start - c.offset, end - c.offset, Some(name.to_string()));
        }
    }

    /// Flushes when the oldest unflushed frame is `max_age` old.
    pub fn maybe_flush(
        &mut self,
        store: &Store,
        max_age: Duration,
        out: &mut Vec<MotionRecord>,
    ) -> Result<bool, IngestError> {
        let flushed = self.writer.maybe_flush(max_age)?;
        if flushed {
            self.commit(store, out)?;
        }
        Ok(flushed)
    }

    /// Makes every frame so far durable.
    pub fn flush(&mut self, store: &Store, out: &mut Vec<MotionRecord>) -> Result<(), IngestError> {
        self.writer.flush()?;
        self.commit(store, out)
    }

    /// The device was lost: remembered to record the gap when it comes back.
    pub fn lost(&mut self) {
        if self.lost.is_none() {
            self.lost = Some((self.next_seq.saturating_sub(1), self.last_ns, Instant::now()));
        }
    }

    /// The device is back (its first frame is in): the gap is recorded, durable with the
    /// next flush, as the time between the frames on either side of it. Returns it.
    pub fn reconnected(&mut self, store: &Store) -> Result<Option<(u64, u64)>, IngestError> {
        let Some((after, before_ns, at)) = self.lost.take() else { return Ok(None) };
        let ms = if self.next_seq > after + 1 && before_ns > 0 && self.last_ns > before_ns {
            (self.last_ns - before_ns) / 1_000_000
        } else {
            at.elapsed().as_millis() as u64
        };
        store.record_gap(self.id, after, ms)?;
        self.gaps += 1;
        Ok(Some((after, ms)))
    }

    /// Ends the take: pending boundaries and the motions in progress, every frame flushed,
    /// the take closed.
    pub fn finish(mut self, store: &Store, out: &mut Vec<MotionRecord>) -> Result<TakeRecord, IngestError> {
        if let Some(c) = &mut self.cutter {
            c.pipeline.finish(&mut c.cut);
        }
        self.writer.flush()?;
        self.commit(store, out)?;
        if let Some((after, _, at)) = self.lost.take() {
            // Still lost at the end: the gap runs to the end of the take.
            store.record_gap(self.id, after, at.elapsed().as_millis() as u64)?;
        }
        Ok(self.writer.close()?)
    }

    /// Stores the cut motions whose frames are all written (writing them if need be).
    fn commit(&mut self, store: &Store, out: &mut Vec<MotionRecord>) -> Result<(), IngestError> {
        let Some(c) = &mut self.cutter else { return Ok(()) };
        for mut m in c.cut.drain(..) {
            m.start += c.offset;
            m.end += c.offset;
            c.pending.push_back(m);
        }
        if c.pending.is_empty() {
            return Ok(());
        }
        if c.pending.iter().any(|m| m.end > self.writer.written_through()) {
            self.writer.flush()?;
        }
        let written = self.writer.written_through();
        let mut stored = false;
        while c.pending.front().is_some_and(|m| m.end <= written) {
            let Some(m) = c.pending.pop_front() else { break };
            let name = m.name.clone().map(|name| {
                let uid = c
                    .namers
                    .iter()
                    .find(|(s, e, n, _)| *s == m.start && *e == m.end && *n == name)
                    .and_then(|(_, _, _, u)| *u);
                NameEntry { name, uid, ms: crate::time::utc_now_ms() }
            });
            let rec = MotionRecord {
                id: crate::store::MotionId(0),
                take: self.id,
                part: m.part,
                start: m.start,
                end: m.end,
                source: m.source,
                key: m.key.clone(),
                values: Vec::new(),
                name: name.as_ref().map(|n| n.name.clone()),
                named_by: name.as_ref().and_then(|n| n.uid),
                named_ms: name.as_ref().map(|n| n.ms),
            };
            let id = store.add_motion(NewMotion {
                take: self.id,
                part: m.part,
                start: m.start,
                end: m.end,
                source: m.source,
                key: m.key,
                values: m.values,
                name,
            })?;
            out.push(MotionRecord { id, ..rec });
            self.motions += 1;
            stored = true;
        }
        if stored {
            store.flush()?;
        }
        Ok(())
    }
}
