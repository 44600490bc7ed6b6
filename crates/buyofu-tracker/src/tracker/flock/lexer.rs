//! The byte-at-a-time frame assembler for the daemon.
//!
//! Two layers: records are cut on the phasing bit (a byte with bit 7 starts a record; one
//! arriving inside a record cuts it short and starts the next), then validated (group
//! mode: the address byte names an expected receiver; quaternions and matrices must be
//! rotations) and decoded; accepted records are placed into frames by receiver address.
//! Everything is fixed-size: nothing allocates per byte or per frame.

use super::codec::{half_angle_table, Codec, RecordLayout, MAX_RECORD_LEN, PHASING_BIT};
use crate::frame::{monotonic_ns, Frame, Sample, MAX_SENSORS};
use crate::tracker::{Lexer, LexerStats, TrackerError};

/// An accepted record: sensor index, FBB address, decoded sample.
type Record = (usize, u8, Sample);

/// Frames from Flock of Birds records (group mode or a standalone bird).
///
/// Sensor index `i` is the `i`-th receiver in ascending FBB address. A frame is complete
/// when the last receiver's record arrives; a record whose address is not above the
/// previous one's closes the frame in progress early (its missing samples invalid), and
/// both records are refused: one of the two addresses may have been corrupted on the line
/// (see [`FlockLexer::place`]).
#[derive(Clone, Debug)]
pub struct FlockLexer {
    layout: RecordLayout,
    codec: Codec,
    receivers: [u8; MAX_SENSORS],
    n: usize,
    /// FBB address → sensor index + 1 (0: not a receiver).
    index_of: [u8; 128],
    buf: [u8; MAX_RECORD_LEN],
    /// Bytes of the record in progress; 0 while waiting for a phasing byte.
    len: usize,
    /// `layout.len()`, kept for the per-byte test.
    rec_len: usize,
    frame: Frame,
    /// Address of the last record placed in the frame in progress.
    last: Option<u8>,
    /// Records placed in the frame in progress.
    placed: usize,
    stats: LexerStats,
}

impl FlockLexer {
    /// A lexer for records of `layout`, decoded with `codec`, from the receivers at
    /// `receivers` (FBB addresses, strictly ascending, 1–126; exactly one when not in
    /// group mode, since a standalone record carries no address).
    pub fn new(layout: RecordLayout, codec: Codec, receivers: &[u8]) -> Result<FlockLexer, TrackerError> {
        let bad = |why: &str| Err(TrackerError::Config(format!("flock receivers {receivers:?}: {why}")));
        if receivers.is_empty() || receivers.len() > MAX_SENSORS {
            return bad(&format!("need 1 to {MAX_SENSORS} receivers"));
        }
        if !layout.group && receivers.len() != 1 {
            return bad("without group mode the records carry no address, so only one receiver can be told apart");
        }
        if receivers.iter().any(|a| !(1..=126).contains(a)) || receivers.windows(2).any(|w| w[0] >= w[1]) {
            return bad("addresses must be 1 to 126 and strictly ascending");
        }
        Ok(FlockLexer::build(layout, codec, receivers))
    }

    /// [`FlockLexer::new`] for receivers already validated (at most `MAX_SENSORS` are
    /// used; invalid addresses simply never match).
    pub(crate) fn build(layout: RecordLayout, codec: Codec, receivers: &[u8]) -> FlockLexer {
        let n = receivers.len().min(MAX_SENSORS);
        let mut addrs = [0u8; MAX_SENSORS];
        addrs[..n].copy_from_slice(&receivers[..n]);
        // Built here, once per process, rather than on the first record.
        half_angle_table(codec.divisor);
        let mut index_of = [0u8; 128];
        for (i, &a) in addrs[..n].iter().enumerate() {
            if let Some(slot) = index_of.get_mut(a as usize) {
                *slot = i as u8 + 1;
            }
        }
        FlockLexer {
            layout,
            codec,
            receivers: addrs,
            n,
            index_of,
            buf: [0; MAX_RECORD_LEN],
            len: 0,
            rec_len: layout.len(),
            frame: Frame::new(n),
            last: None,
            placed: 0,
            stats: LexerStats::default(),
        }
    }

    /// The record layout being cut.
    pub fn layout(&self) -> RecordLayout {
        self.layout
    }

    /// The codec records are decoded with.
    pub fn codec(&self) -> Codec {
        self.codec
    }

    /// Receiver addresses in sensor order.
    pub fn receivers(&self) -> &[u8] {
        &self.receivers[..self.n]
    }

    /// The record layer's cut, one byte in: true when the byte completes a record in
    /// `buf` (`len` then equals the record length). The per-byte path, kept small.
    #[inline(always)]
    fn cut(&mut self, b: u8) -> bool {
        if b & PHASING_BIT != 0 {
            if self.len > 0 {
                // A phasing bit inside a record: that record is cut short.
                self.reject(self.len);
            }
            self.buf[0] = b;
            self.len = 1;
        } else if self.len == 0 {
            self.stats.discarded_bytes += 1;
            return false;
        } else if let Some(slot) = self.buf.get_mut(self.len) {
            // Always taken: `len` < `rec_len` ≤ `MAX_RECORD_LEN` here.
            *slot = b;
            self.len += 1;
        }
        self.len >= self.rec_len
    }

    /// The record layer's verdict on the complete record in `buf`: the accepted record,
    /// or `None` (counted) when it is rejected.
    #[inline(always)]
    fn accept(&mut self) -> Option<Record> {
        let rec_len = self.rec_len;
        self.len = 0;
        let (index, address) = if self.layout.group {
            let address = *self.buf.get(rec_len.wrapping_sub(1))?;
            match self.index_of[address as usize & 0x7F] {
                0 => return self.reject(rec_len),
                i => (i as usize - 1, address),
            }
        } else {
            (0, self.receivers[0])
        };
        match self.codec.decode_record_fast(self.layout.format, &self.buf) {
            Some(sample) => Some((index, address, sample)),
            None => self.reject(rec_len),
        }
    }

    /// The record layer: one byte in, an accepted record out when the byte completes one.
    #[cfg(test)]
    fn push_record(&mut self, b: u8) -> Option<Record> {
        if self.cut(b) {
            self.accept()
        } else {
            None
        }
    }

    /// A byte completed a record: judge it and place it. Out of line so that the
    /// per-byte path of [`Lexer::push`] stays a leaf with nothing to save.
    #[inline(never)]
    fn complete(&mut self) -> Option<Frame> {
        let record = self.accept()?;
        self.place(record)
    }

    fn reject(&mut self, bytes: usize) -> Option<Record> {
        self.stats.rejected_records += 1;
        self.stats.discarded_bytes += bytes as u64;
        self.len = 0;
        None
    }

    /// The frame layer: places an accepted record, returning the frame it completes or
    /// closes.
    ///
    /// Within a frame the birds come in ascending address order, so an address not above
    /// the previous record's means that the frame lost its end (a record of the last
    /// receiver refused; in poll mode the frame is closed before the next poll instead) or
    /// that an address byte was corrupted: this record's, filed under an earlier bird, or
    /// the previous record's, filed under a later one. Either way a genuine record sits in
    /// another bird's slot, a sample that no check of its values can catch, and the two
    /// cases cannot be told apart: both records are refused (counted as rejected). (An
    /// address corrupted into the last receiver's completes the frame at once; the
    /// collision shows only in the next record, after the frame has gone out.)
    fn place(&mut self, (index, address, sample): Record) -> Option<Frame> {
        if let Some(last) = self.last.filter(|&last| address <= last) {
            let previous = self.index_of[last as usize & 0x7F] as usize;
            if let Some(s) = previous.checked_sub(1).and_then(|i| self.frame.samples_mut().get_mut(i)) {
                *s = Sample::default();
            }
            self.reject(self.rec_len);
            self.reject(self.rec_len);
            self.placed -= 1;
            let closed = self.emit();
            // `emit` leaves a frame with nothing placed as it is.
            self.frame.clear();
            self.last = None;
            return closed;
        }
        self.frame.samples_mut()[index] = sample;
        self.stats.saturated_samples += sample.saturated as u64;
        self.last = Some(address);
        self.placed += 1;
        if index + 1 == self.n {
            return self.emit();
        }
        None
    }

    fn emit(&mut self) -> Option<Frame> {
        if self.placed == 0 {
            return None;
        }
        let mut out = self.frame;
        out.received_ns = monotonic_ns();
        self.frame.clear();
        self.last = None;
        self.placed = 0;
        self.stats.frames += 1;
        Some(out)
    }
}

impl Lexer for FlockLexer {
    #[inline]
    fn push(&mut self, byte: u8) -> Option<Frame> {
        if self.cut(byte) {
            self.complete()
        } else {
            None
        }
    }

    /// Ends the frame in progress. A partial record is kept: its remaining bytes may
    /// still arrive, and if they do not, the next phasing byte rejects it.
    fn finish_frame(&mut self) -> Option<Frame> {
        self.emit()
    }

    fn reset(&mut self) {
        let dropped = self.len + self.placed * self.layout.len();
        self.stats.discarded_bytes += dropped as u64;
        self.len = 0;
        self.frame.clear();
        self.last = None;
        self.placed = 0;
    }

    fn stats(&self) -> LexerStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::Pose;
    use crate::tracker::flock::{Format, FULL_SCALE_ERC_IN};
    use crate::units::{quat_from_euler_deg, INCH};
    use glam::Vec3;
    use proptest::prelude::*;

    fn codec() -> Codec {
        Codec::new(FULL_SCALE_ERC_IN)
    }

    fn pose(k: usize) -> Pose {
        let k = k as f32;
        Pose {
            pos: Vec3::new(10.0 + k, -20.0 + 2.0 * k, 30.0 - k) * INCH,
            rot: quat_from_euler_deg(5.0 * k - 90.0, 3.0 * k - 40.0, 170.0 - 7.0 * k),
        }
    }

    /// One record for `pose` at `address` in `layout`.
    fn record(layout: RecordLayout, p: &Pose, address: u8) -> Vec<u8> {
        let mut out = Vec::new();
        let button = layout.button.then_some(0x10);
        codec().encode_record(&mut out, layout.format, p, layout.group.then_some(address), button);
        out
    }

    fn sample_of(layout: RecordLayout, bytes: &[u8]) -> Sample {
        codec().decode_record(layout.format, &bytes[..layout.data_len()]).unwrap()
    }

    fn feed(lx: &mut FlockLexer, bytes: &[u8]) -> Vec<Frame> {
        bytes.iter().filter_map(|&b| lx.push(b)).collect()
    }

    const GROUP: RecordLayout = RecordLayout { format: Format::PositionAngles, button: false, group: true };

    #[test]
    fn group_frames_in_address_order_with_the_erc_elsewhere() {
        // ERC at address 2: receivers 1, 3, 4 are sensors 0, 1, 2.
        let receivers = [1, 3, 4];
        let mut lx = FlockLexer::new(GROUP, codec(), &receivers).unwrap();
        let mut bytes = Vec::new();
        for (i, &a) in receivers.iter().enumerate() {
            bytes.extend(record(GROUP, &pose(i), a));
        }
        let frames = feed(&mut lx, &bytes);
        assert_eq!(frames.len(), 1);
        let f = &frames[0];
        assert_eq!(f.len(), 3);
        for i in 0..3 {
            assert!(f.samples()[i].valid);
            assert!((f.samples()[i].pose.pos - pose(i).pos).length() < 0.001, "sensor {i}");
        }
        assert!(f.received_ns > 0);
        assert_eq!(lx.stats(), LexerStats { frames: 1, ..LexerStats::default() });
    }

    #[test]
    fn a_rejected_record_leaves_its_sample_invalid_but_the_frame_comes_out() {
        let receivers = [1, 2, 3];
        let mut lx = FlockLexer::new(GROUP, codec(), &receivers).unwrap();
        let mut bytes = record(GROUP, &pose(0), 1);
        let mut bad = record(GROUP, &pose(1), 2);
        bad[5] |= 0x80; // bit 7 inside the record
        bytes.extend(&bad);
        bytes.extend(record(GROUP, &pose(2), 3));
        let frames = feed(&mut lx, &bytes);
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].samples().iter().map(|s| s.valid).collect::<Vec<_>>(), [true, false, true]);
        let st = lx.stats();
        // The record is cut at the stray bit (5 bytes), then the fake record that starts
        // there is cut by the next real one (8 bytes).
        assert_eq!(st.rejected_records, 2);
        assert_eq!(st.discarded_bytes, 13);
    }

    #[test]
    fn unexpected_addresses_are_rejected() {
        let mut lx = FlockLexer::new(GROUP, codec(), &[2, 3]).unwrap();
        let mut bytes = record(GROUP, &pose(0), 1); // the ERC never sends; 1 is not expected
        bytes.extend(record(GROUP, &pose(0), 2));
        bytes.extend(record(GROUP, &pose(1), 3));
        let frames = feed(&mut lx, &bytes);
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].valid_count(), 2);
        assert_eq!(lx.stats().rejected_records, 1);
        assert_eq!(lx.stats().discarded_bytes, 13);
    }

    #[test]
    fn an_address_not_above_the_previous_closes_the_frame_early() {
        let mut lx = FlockLexer::new(GROUP, codec(), &[1, 2, 3]).unwrap();
        let mut bytes = record(GROUP, &pose(0), 1);
        bytes.extend(record(GROUP, &pose(1), 2));
        // The record of 3 is lost; the next frame begins.
        bytes.extend(record(GROUP, &pose(2), 1));
        bytes.extend(record(GROUP, &pose(3), 2));
        bytes.extend(record(GROUP, &pose(4), 3));
        let frames = feed(&mut lx, &bytes);
        // The frame closes without the record of 2, and the record that closed it is
        // refused too: either address may be the corrupted one.
        assert_eq!(frames.len(), 2);
        assert_eq!(frames[0].samples().iter().map(|s| s.valid).collect::<Vec<_>>(), [true, false, false]);
        assert_eq!(frames[0].samples()[0], sample_of(GROUP, &record(GROUP, &pose(0), 1)));
        assert_eq!(frames[1].samples().iter().map(|s| s.valid).collect::<Vec<_>>(), [false, true, true]);
        assert!(lx.finish_frame().is_none());
        assert_eq!(lx.stats().frames, 2);
        assert_eq!(lx.stats().rejected_records, 2);
    }

    /// A corrupted address byte files a genuine record under another bird: neither it nor
    /// the record whose address it collides with is taken, whichever way it went.
    #[test]
    fn a_record_filed_under_another_address_is_refused() {
        let receivers = [2u8, 3, 4, 5];
        let frame = |k: usize, corrupt: Option<(usize, u8)>| {
            let mut bytes = Vec::new();
            for (i, &a) in receivers.iter().enumerate() {
                let a = corrupt.filter(|&(at, _)| at == i).map_or(a, |(_, to)| to);
                bytes.extend(record(GROUP, &pose(4 * k + i), a));
            }
            bytes
        };
        // Up: bird 3's record (index 1) says 4. Down: bird 4's record (index 2) says 2.
        for (corrupt, wrong_slot) in [((1, 4u8), 2usize), ((2, 2), 0)] {
            let mut lx = FlockLexer::new(GROUP, codec(), &receivers).unwrap();
            let mut frames = Vec::new();
            for k in 0..3 {
                frames.extend(feed(&mut lx, &frame(k, (k == 1).then_some(corrupt))));
                frames.extend(lx.finish_frame());
            }
            for f in &frames {
                for (i, s) in f.samples().iter().enumerate().filter(|(_, s)| s.valid) {
                    let k = (0..3).find(|&k| *s == sample_of(GROUP, &record(GROUP, &pose(4 * k + i), receivers[i])));
                    assert!(k.is_some(), "{corrupt:?}: slot {i} holds another bird's sample (slot {wrong_slot})");
                }
            }
            assert_eq!(lx.stats().rejected_records, 2, "{corrupt:?}");
            let valid: usize = frames.iter().map(|f| f.valid_count()).sum();
            assert_eq!(valid, 12 - 2, "{corrupt:?}: all but the corrupted record and the one it collided with");
        }
    }

    #[test]
    fn standalone_records_are_frames() {
        let layout = RecordLayout { format: Format::PositionQuaternion, button: true, group: false };
        let mut lx = FlockLexer::new(layout, codec(), &[1]).unwrap();
        let mut bytes = vec![0x00, 0x11]; // noise before the first phasing byte
        bytes.extend(record(layout, &pose(0), 1));
        bytes.extend(record(layout, &pose(1), 1));
        let frames = feed(&mut lx, &bytes);
        assert_eq!(frames.len(), 2);
        assert!(frames.iter().all(|f| f.len() == 1 && f.samples()[0].valid));
        assert_eq!(lx.stats().discarded_bytes, 2);
        assert!(FlockLexer::new(layout, codec(), &[1, 2]).is_err());
    }

    #[test]
    fn saturation_is_counted() {
        let mut lx = FlockLexer::new(GROUP, Codec::new(36.0), &[1]).unwrap();
        let far = Pose { pos: Vec3::new(2.0, 0.0, 0.0), rot: glam::Quat::IDENTITY };
        let mut out = Vec::new();
        Codec::new(36.0).encode_record(&mut out, GROUP.format, &far, Some(1), None);
        let frames = feed(&mut lx, &out);
        assert!(frames[0].samples()[0].saturated);
        assert_eq!(lx.stats().saturated_samples, 1);
    }

    #[test]
    fn reset_drops_partial_work_and_counts_it() {
        let mut lx = FlockLexer::new(GROUP, codec(), &[1, 2]).unwrap();
        let r1 = record(GROUP, &pose(0), 1);
        let r2 = record(GROUP, &pose(1), 2);
        assert!(feed(&mut lx, &r1).is_empty());
        assert!(feed(&mut lx, &r2[..4]).is_empty());
        lx.reset();
        assert_eq!(lx.stats().discarded_bytes, 13 + 4);
        assert!(lx.finish_frame().is_none());
        assert_eq!(feed(&mut lx, &[r1.clone(), r2.clone()].concat()).len(), 1);
    }

    #[test]
    fn constructor_refuses_bad_receiver_lists() {
        assert!(FlockLexer::new(GROUP, codec(), &[]).is_err());
        assert!(FlockLexer::new(GROUP, codec(), &[2, 1]).is_err());
        assert!(FlockLexer::new(GROUP, codec(), &[0]).is_err());
        assert!(FlockLexer::new(GROUP, codec(), &(1..=17).collect::<Vec<u8>>()).is_err());
    }

    fn layout_strategy() -> impl Strategy<Value = RecordLayout> {
        (0usize..7, any::<bool>(), any::<bool>()).prop_map(|(f, button, group)| RecordLayout {
            format: Format::ALL[f],
            button,
            group,
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn never_panics_and_accounts_for_every_byte(
            layout in layout_strategy(),
            n in 1usize..=16,
            bytes in proptest::collection::vec(any::<u8>(), 0..2048),
        ) {
            let receivers: Vec<u8> = if layout.group { (1..=n as u8).collect() } else { vec![1] };
            let mut lx = FlockLexer::new(layout, codec(), &receivers).unwrap();
            let mut frames = 0u64;
            for &b in &bytes {
                if let Some(f) = lx.push(b) {
                    prop_assert_eq!(f.len(), receivers.len());
                    frames += 1;
                }
            }
            frames += lx.finish_frame().is_some() as u64;
            lx.reset();
            let st = lx.stats();
            prop_assert_eq!(st.frames, frames);
            prop_assert!(st.discarded_bytes <= bytes.len() as u64);
            // Every phasing byte started a record that was accepted or rejected (the
            // reset ended the last one without a verdict).
            let phasing = bytes.iter().filter(|b| *b & 0x80 != 0).count() as u64;
            prop_assert!(st.rejected_records <= phasing);
        }

        /// Garbage anywhere: the records it did not touch (no garbage strictly inside
        /// them) decode exactly and in order; every byte is accounted for; every phasing
        /// byte began a record that was accepted or rejected.
        #[test]
        fn resync_loses_only_the_records_garbage_touched(
            layout in layout_strategy(),
            n_records in 1usize..40,
            // (record index, offset inside the record or 0 for "before it", garbage)
            garbage in proptest::collection::vec(
                (0usize..40, 0usize..26, proptest::collection::vec(any::<u8>(), 1..30)), 0..12),
        ) {
            let receivers: Vec<u8> = if layout.group { vec![1, 2, 5, 9] } else { vec![1] };
            let records: Vec<Vec<u8>> = (0..n_records)
                .map(|k| record(layout, &pose(k), receivers[k % receivers.len()]))
                .collect();
            let len = layout.len();
            // The last record stays clean so that no record is left unfinished.
            let mut touched = vec![false; n_records];
            let mut inserts: Vec<(usize, usize, Vec<u8>)> = Vec::new();
            for (k, off, g) in garbage {
                let (k, off) = (k % n_records, off % len);
                if k + 1 == n_records && (off > 0 || n_records == 1) {
                    continue;
                }
                if off > 0 {
                    touched[k] = true;
                }
                inserts.push((k, off, g));
            }
            let mut stream = Vec::new();
            for (k, rec) in records.iter().enumerate() {
                for (off, &b) in rec.iter().enumerate() {
                    for (_, _, g) in inserts.iter().filter(|(ik, io, _)| *ik == k && *io == off) {
                        stream.extend_from_slice(g);
                    }
                    stream.push(b);
                }
            }

            let mut lx = FlockLexer::new(layout, codec(), &receivers).unwrap();
            let accepted: Vec<Record> = stream.iter().filter_map(|&b| lx.push_record(b)).collect();
            let st = lx.stats();

            // Untouched records appear, in order, decoded exactly as on their own.
            let mut it = accepted.iter();
            for (k, rec) in records.iter().enumerate() {
                if touched[k] {
                    continue;
                }
                let want = (k % receivers.len(), receivers[k % receivers.len()], sample_of(layout, rec));
                prop_assert!(it.any(|r| *r == want), "record {} lost", k);
            }
            prop_assert_eq!(st.discarded_bytes + (accepted.len() * len) as u64, stream.len() as u64);
            let phasing = stream.iter().filter(|b| *b & 0x80 != 0).count() as u64;
            prop_assert_eq!(accepted.len() as u64 + st.rejected_records, phasing);
        }

        /// Garbage only between records, shorter than a record (so it cannot pose as
        /// one): every frame comes out exactly as sent.
        #[test]
        fn frames_survive_garbage_between_records(
            layout in layout_strategy().prop_filter("group", |l| l.group),
            n_frames in 1usize..12,
            garbage in proptest::collection::vec((0usize..64, proptest::collection::vec(any::<u8>(), 1..6)), 0..10),
        ) {
            let receivers = [2u8, 3, 7];
            let mut stream = Vec::new();
            let mut slot = 0;
            for f in 0..n_frames {
                for (i, &a) in receivers.iter().enumerate() {
                    for (_, g) in garbage.iter().filter(|(s, g)| *s == slot && g.len() < layout.len()) {
                        stream.extend_from_slice(g);
                    }
                    slot += 1;
                    stream.extend(record(layout, &pose(f * 3 + i), a));
                }
            }
            let mut lx = FlockLexer::new(layout, codec(), &receivers).unwrap();
            let frames = feed(&mut lx, &stream);
            prop_assert_eq!(frames.len(), n_frames);
            for (f, frame) in frames.iter().enumerate() {
                for (i, &a) in receivers.iter().enumerate() {
                    let want = sample_of(layout, &record(layout, &pose(f * 3 + i), a));
                    prop_assert_eq!(frame.samples()[i], want);
                }
            }
        }
    }
}
