//! Raw frames in blocks: the record of what the tracker delivered.
//!
//! sled's per-key cost would be most of the time budget at one key per frame, so frames
//! are stored in *blocks* of consecutive seqs (by default 30 = one second), one sled value
//! per block, keyed by take id and first seq (both u64 big-endian, so blocks sort in seq
//! order). A block holds an exact range of seqs: a partial block written at a flush stays
//! in the writer's buffer and is written again, under the same key, when it has grown, so
//! no frame is ever stored twice.
//!
//! # Block layout (version 1), all integers and floats little-endian
//!
//! ```text
//! block   := u8 version (= 1) | u8 reserved (= 0) | u16 count (≥ 1) | frame × count
//! frame   := u64 received_ns | u8 flags (bit 0: device counter present, others 0)
//!            | u32 device_counter (0 when absent) | u8 sensors (≤ MAX_SENSORS)
//!            | sample × sensors
//! sample  := u8 flags (bit 0: valid, bit 1: saturated, others 0)
//!            | f32 pos.x | f32 pos.y | f32 pos.z
//!            | f32 rot.x | f32 rot.y | f32 rot.z | f32 rot.w
//! ```
//!
//! A frame is 14 + 29·sensors bytes (449 for 15 sensors); the frames of a block have seqs
//! `first, first + 1, …, first + count − 1`. Floats are stored bit for bit.

use super::codec::describe_key;
use super::error::{Result, StoreError};
use super::ids::TakeId;
use super::take::{self, TakeState};
use super::Store;
use crate::frame::{Frame, Pose, Sample, MAX_SENSORS};
use glam::{Quat, Vec3};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

const TREE: &str = "frames";

/// The Durability convention: in live capture raw frames are flushed at least this often.
pub const FLUSH_INTERVAL: Duration = Duration::from_millis(200);

pub const LAYOUT_VERSION: u8 = 1;
const BLOCK_HEADER: usize = 4;
const FRAME_HEADER: usize = 14;
const SAMPLE_BYTES: usize = 29;
const FLAG_COUNTER: u8 = 1;
const FLAG_VALID: u8 = 1;
const FLAG_SATURATED: u8 = 2;

/// Bytes of one encoded frame of `sensors` samples.
pub const fn frame_bytes(sensors: usize) -> usize {
    FRAME_HEADER + SAMPLE_BYTES * sensors
}

fn block_key(take: TakeId, first_seq: u64) -> [u8; 16] {
    let mut k = [0u8; 16];
    k[..8].copy_from_slice(&take.to_be_bytes());
    k[8..].copy_from_slice(&first_seq.to_be_bytes());
    k
}

/// Appends one frame in the block layout (no allocation while `buf` has capacity: the
/// writer reserves a full block).
fn encode_frame(buf: &mut Vec<u8>, f: &Frame) {
    buf.extend_from_slice(&f.received_ns.to_le_bytes());
    match f.device_counter {
        Some(c) => {
            buf.push(FLAG_COUNTER);
            buf.extend_from_slice(&c.to_le_bytes());
        }
        None => buf.extend_from_slice(&[0; 5]),
    }
    buf.push(f.len() as u8);
    for s in f.samples() {
        buf.push(if s.valid { FLAG_VALID } else { 0 } | if s.saturated { FLAG_SATURATED } else { 0 });
        let [x, y, z] = s.pose.pos.to_array();
        let [qx, qy, qz, qw] = s.pose.rot.to_array();
        for v in [x, y, z, qx, qy, qz, qw] {
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
}

fn f32_at(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

/// Decodes the frame at `b[0..]`; returns it and its length, or what is wrong.
fn decode_frame(b: &[u8]) -> std::result::Result<(Frame, usize), String> {
    if b.len() < FRAME_HEADER {
        return Err(format!("frame header cut short ({} bytes left)", b.len()));
    }
    let received_ns = u64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]);
    let device_counter = match b[8] {
        0 => None,
        FLAG_COUNTER => Some(u32::from_le_bytes([b[9], b[10], b[11], b[12]])),
        x => return Err(format!("unknown frame flags {x:#04x}")),
    };
    let n = b[13] as usize;
    if n > MAX_SENSORS {
        return Err(format!("{n} sensors, at most {MAX_SENSORS}"));
    }
    let len = frame_bytes(n);
    if b.len() < len {
        return Err(format!("frame of {n} sensors cut short ({} bytes left)", b.len()));
    }
    let mut f = Frame::new(n);
    f.received_ns = received_ns;
    f.device_counter = device_counter;
    for (i, s) in f.samples_mut().iter_mut().enumerate() {
        let at = FRAME_HEADER + i * SAMPLE_BYTES;
        let flags = b[at];
        if flags & !(FLAG_VALID | FLAG_SATURATED) != 0 {
            return Err(format!("sample {i}: unknown flags {flags:#04x}"));
        }
        let v = |k: usize| f32_at(b, at + 1 + 4 * k);
        *s = Sample {
            pose: Pose { pos: Vec3::new(v(0), v(1), v(2)), rot: Quat::from_xyzw(v(3), v(4), v(5), v(6)) },
            valid: flags & FLAG_VALID != 0,
            saturated: flags & FLAG_SATURATED != 0,
        };
    }
    Ok((f, len))
}

/// A block's header: its frame count, checked.
fn block_count(key: &[u8], v: &[u8]) -> Result<u16> {
    let corrupt = |msg: String| StoreError::Corrupt { tree: TREE, key: describe_key(key), msg };
    if key.len() != 16 {
        return Err(corrupt(format!("key of {} bytes, expected 16", key.len())));
    }
    if v.len() < BLOCK_HEADER {
        return Err(corrupt(format!("block of {} bytes has no header", v.len())));
    }
    if v[0] != LAYOUT_VERSION || v[1] != 0 {
        return Err(corrupt(format!("block layout version {} (reserved {}), expected {LAYOUT_VERSION}", v[0], v[1])));
    }
    match u16::from_le_bytes([v[2], v[3]]) {
        0 => Err(corrupt("empty block".into())),
        n => Ok(n),
    }
}

fn first_seq(key: &[u8]) -> Result<u64> {
    super::ids::u64_key(TREE, key, 8)
}

/// One past a block's last seq; a block that would run past the largest seq is corrupt
/// (no writer numbers frames that far).
fn block_end(key: &[u8], first: u64, count: u16) -> Result<u64> {
    first.checked_add(count as u64).ok_or_else(|| StoreError::Corrupt {
        tree: TREE,
        key: describe_key(key),
        msg: format!("a block of {count} frames from seq {first} runs past the largest seq"),
    })
}

/// StoredFrames of a take stored on disk (the sum of its blocks' counts).
pub(crate) fn count_frames(tree: &sled::Tree, take: TakeId) -> Result<u64> {
    let mut n = 0;
    for kv in tree.scan_prefix(take.to_be_bytes()) {
        let (k, v) = kv.map_err(|e| StoreError::sled(e, format_args!("reading frames of take {take}")))?;
        n += block_count(&k, &v)? as u64;
    }
    Ok(n)
}

/// One past the last stored seq of a take (0 when it has none).
fn end_seq(tree: &sled::Tree, take: TakeId) -> Result<u64> {
    match tree
        .scan_prefix(take.to_be_bytes())
        .next_back()
        .transpose()
        .map_err(|e| StoreError::sled(e, format_args!("reading frames of take {take}")))?
    {
        None => Ok(0),
        Some((k, v)) => block_end(&k, first_seq(&k)?, block_count(&k, &v)?),
    }
}

/// The block a writer is filling, shared with the store so that closing the take from
/// anywhere writes it.
pub(crate) struct Block {
    take: TakeId,
    /// Header and the encoded frames; capacity for a full block, reused.
    buf: Vec<u8>,
    first_seq: u64,
    count: u16,
    cap: u16,
    /// One past the last appended seq.
    next_seq: u64,
    /// StoredFrames in this take's earlier, complete blocks.
    before: u64,
    /// The frame count last written into the take record.
    recorded: u64,
    /// When the oldest frame not yet flushed was appended.
    dirty_since: Option<Instant>,
    /// Set when the take was ended; appends are refused after.
    ended: Option<TakeState>,
    /// One past the last seq written to sled (flushed or not).
    written: u64,
}

impl Block {
    fn total(&self) -> u64 {
        self.before + self.count as u64
    }

    /// Writes the block (complete or partial) under its key; no flush.
    fn write(&mut self, tree: &sled::Tree) -> Result<()> {
        if self.count == 0 {
            return Ok(());
        }
        self.buf[2..4].copy_from_slice(&self.count.to_le_bytes());
        tree.insert(block_key(self.take, self.first_seq), &self.buf[..]).map_err(|e| {
            StoreError::sled(e, format_args!("writing frames {}.. of take {}", self.first_seq, self.take))
        })?;
        self.written = self.next_seq;
        Ok(())
    }

    /// Writes the current block and starts an empty one.
    fn seal(&mut self, tree: &sled::Tree) -> Result<()> {
        self.write(tree)?;
        self.before += self.count as u64;
        self.count = 0;
        Ok(())
    }
}

fn lock(b: &Mutex<Block>) -> MutexGuard<'_, Block> {
    b.lock().unwrap_or_else(|e| e.into_inner())
}

/// Buffers the frames of one open take and writes them in blocks. One per take; owned by
/// the thread that receives the frames. Dropping it writes and flushes what it buffers.
pub struct FrameWriter {
    store: Store,
    take: TakeId,
    block: Arc<Mutex<Block>>,
}

impl Store {
    /// The writer for an open take's frames; it continues after the frames already stored.
    pub fn frame_writer(&self, take: TakeId) -> Result<FrameWriter> {
        let rec = self.take(take)?.ok_or(StoreError::NoTake(take))?;
        take::require_open(&rec, "writing frames")?;
        let mut writers = self.inner.writers.lock().unwrap_or_else(|e| e.into_inner());
        if writers.contains_key(&take) {
            return Err(StoreError::WriterExists(take));
        }
        let cap = self.inner.block_frames;
        let before = count_frames(&self.inner.frames, take)?;
        let block = Arc::new(Mutex::new(Block {
            take,
            buf: Vec::with_capacity(BLOCK_HEADER + cap as usize * frame_bytes(MAX_SENSORS)),
            first_seq: 0,
            count: 0,
            cap,
            next_seq: end_seq(&self.inner.frames, take)?,
            before,
            recorded: rec.frames,
            dirty_since: None,
            ended: None,
            written: 0,
        }));
        writers.insert(take, block.clone());
        Ok(FrameWriter { store: self.clone(), take, block })
    }

    /// A take's stored frames in seq order. StoredFrames a writer still buffers (the current
    /// partial block) appear once written: when the block fills or at a flush.
    pub fn frames(&self, take: TakeId) -> StoredFrames {
        self.frames_from(take, 0)
    }

    /// A take's stored frames from seq `from` on, in seq order.
    pub fn frames_from(&self, take: TakeId, from: u64) -> StoredFrames {
        let t = &self.inner.frames;
        // Start at the block that holds `from`: the last one starting at or before it.
        let at = block_key(take, from);
        let (start, error) = match t.range(block_key(take, 0)..=at).next_back() {
            None => (at.to_vec(), None),
            Some(Ok((k, _))) => (k.to_vec(), None),
            Some(Err(e)) => {
                (at.to_vec(), Some(StoreError::sled(e, format_args!("finding frame {from} of take {take}"))))
            }
        };
        let end = match take.0.checked_add(1) {
            Some(next) => block_key(TakeId(next), 0).to_vec(),
            None => vec![0xff; 17],
        };
        StoredFrames { take, iter: t.range(start..end), cur: None, prev_end: None, from, error, failed: false }
    }

    /// StoredFrames of a take stored on disk.
    pub fn frame_count(&self, take: TakeId) -> Result<u64> {
        count_frames(&self.inner.frames, take)
    }

    /// Ends the writer of `take`, if any: writes its block and refuses further appends.
    /// Returns the take's frame total as the writer knows it.
    pub(crate) fn seal_writer(&self, take: TakeId, to: TakeState) -> Result<Option<u64>> {
        let writers = self.inner.writers.lock().unwrap_or_else(|e| e.into_inner());
        let Some(block) = writers.get(&take).cloned() else {
            return Ok(None);
        };
        drop(writers);
        let mut b = lock(&block);
        b.write(&self.inner.frames)?;
        b.ended = Some(to);
        b.dirty_since = None;
        Ok(Some(b.total()))
    }
}

impl FrameWriter {
    pub fn take(&self) -> TakeId {
        self.take
    }

    /// The seq the next frame would continue the block with.
    pub fn next_seq(&self) -> u64 {
        lock(&self.block).next_seq
    }

    /// Every frame before this seq is in sled (readable; durable after the next flush):
    /// what is derived from frames is stored only once they are written, raw first.
    pub fn written_through(&self) -> u64 {
        let b = lock(&self.block);
        b.written.max(if b.count == 0 { b.next_seq } else { b.first_seq })
    }

    /// StoredFrames appended to the take so far (stored ones included).
    pub fn frames(&self) -> u64 {
        lock(&self.block).total()
    }

    /// Adds frame `seq`; seqs must increase (a jump starts a new block). Writes a block to
    /// sled when it is full, never flushes: the caller decides when ([`Self::maybe_flush`]).
    pub fn append(&mut self, seq: u64, frame: &Frame) -> Result<()> {
        let tree = &self.store.inner.frames;
        let mut b = lock(&self.block);
        if let Some(state) = b.ended {
            return Err(StoreError::TakeNotOpen { id: self.take, state, doing: "writing frames" });
        }
        if seq < b.next_seq {
            return Err(StoreError::SeqNotIncreasing { take: self.take, seq, last: b.next_seq - 1 });
        }
        if b.count > 0 && seq != b.next_seq {
            b.seal(tree)?;
        }
        if b.count == 0 {
            b.first_seq = seq;
            b.buf.clear();
            b.buf.extend_from_slice(&[LAYOUT_VERSION, 0, 0, 0]);
        }
        encode_frame(&mut b.buf, frame);
        b.count += 1;
        b.next_seq = seq + 1;
        if b.dirty_since.is_none() {
            b.dirty_since = Some(Instant::now());
        }
        if b.count == b.cap {
            b.seal(tree)?;
        }
        Ok(())
    }

    /// Whether the oldest unflushed frame is at least `max_age` old at `now`.
    pub fn flush_due(&self, now: Instant, max_age: Duration) -> bool {
        lock(&self.block).dirty_since.is_some_and(|t| now.saturating_duration_since(t) >= max_age)
    }

    /// Flushes when the oldest unflushed frame is at least `max_age` old (call it per frame
    /// with [`FLUSH_INTERVAL`] in live capture). Returns whether it flushed.
    pub fn maybe_flush(&mut self, max_age: Duration) -> Result<bool> {
        if self.flush_due(Instant::now(), max_age) {
            self.flush()?;
            Ok(true)
        } else {
            Ok(false)
        }
    }

    /// Writes the partial block, updates the take's frame count, and flushes sled: when it
    /// returns, every appended frame is durable.
    pub fn flush(&mut self) -> Result<()> {
        let inner = &self.store.inner;
        let mut b = lock(&self.block);
        if b.ended.is_none() {
            b.write(&inner.frames)?;
            let total = b.total();
            if total != b.recorded {
                take::update_take(inner, self.take, |r| {
                    if r.state == TakeState::Open {
                        r.frames = total;
                    }
                    Ok(())
                })?;
                b.recorded = total;
            }
        }
        inner.flush()?;
        b.dirty_since = None;
        Ok(())
    }

    /// Writes the remaining frames and closes the take ([`Store::close_take`]).
    pub fn close(self) -> Result<super::TakeRecord> {
        self.store.close_take(self.take)
    }
}

impl Drop for FrameWriter {
    fn drop(&mut self) {
        let pending = {
            let b = lock(&self.block);
            b.ended.is_none() && b.dirty_since.is_some()
        };
        if pending {
            if let Err(e) = self.flush() {
                tracing::error!("take {}: frames not flushed: {e}", self.take);
            }
        }
        let mut writers = self.store.inner.writers.lock().unwrap_or_else(|e| e.into_inner());
        writers.remove(&self.take);
    }
}

/// A take's stored frames in seq order, `(seq, frame)`; a corrupt block ends it with an
/// error naming the block.
pub struct StoredFrames {
    take: TakeId,
    iter: sled::Iter,
    cur: Option<Cursor>,
    /// One past the previous block's last seq (blocks must not overlap).
    prev_end: Option<u64>,
    from: u64,
    /// An error found before the first block, reported first.
    error: Option<StoreError>,
    failed: bool,
}

struct Cursor {
    key: sled::IVec,
    val: sled::IVec,
    pos: usize,
    left: u16,
    seq: u64,
}

impl StoredFrames {
    fn next_block(&mut self) -> Result<Option<Cursor>> {
        let Some(kv) = self.iter.next() else {
            return Ok(None);
        };
        let (key, val) = kv.map_err(|e| StoreError::sled(e, format_args!("reading frames of take {}", self.take)))?;
        let left = block_count(&key, &val)?;
        let seq = first_seq(&key)?;
        if let Some(end) = self.prev_end {
            if seq < end {
                return Err(StoreError::Corrupt {
                    tree: TREE,
                    key: describe_key(&key),
                    msg: format!("block overlaps the previous one, which ends at seq {end}"),
                });
            }
        }
        self.prev_end = Some(block_end(&key, seq, left)?);
        Ok(Some(Cursor { key, val, pos: BLOCK_HEADER, left, seq }))
    }

    fn step(&mut self) -> Result<Option<(u64, Frame)>> {
        loop {
            match &mut self.cur {
                Some(c) if c.left > 0 => {
                    let (frame, len) = decode_frame(&c.val[c.pos..]).map_err(|msg| StoreError::Corrupt {
                        tree: TREE,
                        key: describe_key(&c.key),
                        msg: format!("frame {}: {msg}", c.seq),
                    })?;
                    c.pos += len;
                    c.left -= 1;
                    let seq = c.seq;
                    c.seq += 1;
                    if c.left == 0 && c.pos != c.val.len() {
                        return Err(StoreError::Corrupt {
                            tree: TREE,
                            key: describe_key(&c.key),
                            msg: format!("{} bytes after the last frame", c.val.len() - c.pos),
                        });
                    }
                    if seq >= self.from {
                        return Ok(Some((seq, frame)));
                    }
                }
                _ => match self.next_block()? {
                    Some(c) => self.cur = Some(c),
                    None => return Ok(None),
                },
            }
        }
    }
}

impl Iterator for StoredFrames {
    type Item = Result<(u64, Frame)>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        if let Some(e) = self.error.take() {
            self.failed = true;
            return Some(Err(e));
        }
        let r = self.step().transpose();
        if matches!(r, Some(Err(_))) {
            self.failed = true;
        }
        r
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_is_as_documented() {
        let mut f = Frame::new(2);
        f.received_ns = 0x0102_0304_0506_0708;
        f.device_counter = Some(0xaabb_ccdd);
        f.samples_mut()[1] = Sample {
            pose: Pose { pos: Vec3::new(1.0, 2.0, 3.0), rot: Quat::from_xyzw(0.0, 0.0, 0.0, 1.0) },
            valid: true,
            saturated: true,
        };
        let mut buf = Vec::new();
        encode_frame(&mut buf, &f);
        assert_eq!(buf.len(), frame_bytes(2));
        assert_eq!(&buf[..8], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(buf[8], 1);
        assert_eq!(&buf[9..13], &[0xdd, 0xcc, 0xbb, 0xaa]);
        assert_eq!(buf[13], 2);
        // Sample 0: invalid identity pose.
        assert_eq!(buf[14], 0);
        assert_eq!(&buf[14 + 25..14 + 29], &1f32.to_le_bytes());
        let s1 = 14 + 29;
        assert_eq!(buf[s1], 3);
        assert_eq!(&buf[s1 + 1..s1 + 5], &1f32.to_le_bytes());
        assert_eq!(&buf[s1 + 9..s1 + 13], &3f32.to_le_bytes());
        let (back, len) = decode_frame(&buf).unwrap();
        assert_eq!(len, buf.len());
        assert_eq!(back, f);
    }

    #[test]
    fn bad_bytes_are_reported() {
        let mut buf = Vec::new();
        encode_frame(&mut buf, &Frame::new(3));
        assert!(decode_frame(&buf[..buf.len() - 1]).unwrap_err().contains("cut short"));
        let mut b = buf.clone();
        b[8] = 9;
        assert!(decode_frame(&b).unwrap_err().contains("flags"));
        let mut b = buf.clone();
        b[13] = 17;
        assert!(decode_frame(&b).unwrap_err().contains("17 sensors"));
        let mut b = buf;
        b[14] = 0x80;
        assert!(decode_frame(&b).unwrap_err().contains("sample 0"));
    }
}
