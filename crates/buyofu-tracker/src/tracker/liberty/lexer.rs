//! The Liberty frame assembler: binary records in, [`Frame`]s out, a byte at a time.
//!
//! The stream is scanned through a fixed window. A record starts at the sync pattern
//! (preamble `LY`/`PA`/`LU`, station 1–16, command `C`/`P`); its length comes from that
//! station's output list. A complete record is then
//! - *accepted*: its sample goes into the frame;
//! - *rejected but real*: the device flagged an error, or the station is not active.
//!   The record is consumed whole; an active station's sample stays invalid, and the
//!   record still counts for frame assembly (its station did report);
//! - *misframed*: the size field disagrees, a separator item is wrong, or a number is not
//!   finite or not plausible. The protocol has no checksum, so this is how a false header
//!   in garbage, or a record that lost bytes, shows itself. Only the first byte is dropped
//!   and the scan resumes inside the rejected bytes, so that a real record hidden there is
//!   not lost with it.
//!
//! Frame assembly: the records of the active stations come in ascending station order;
//! the frame is complete when the last active station's record arrives. A station at or
//! below the previous one closes the frame in progress early (its last records were lost),
//! and so does, when the list has item 9, a frame count other than the frame's: that
//! tells two frames apart even when the last record of one and the first of the next
//! were both lost, so that one frame never mixes two measurements.
//!
//! Liberty records carry floats, not full-scale words, so no sample is ever marked
//! saturated (`saturated_samples` stays 0).

use super::record::{
    decode_record, is_record_start, Item, ItemList, LibertyUnits, Preamble, RecordError, StationSet, CMD_CONTINUOUS,
    CMD_SINGLE, MAX_RECORD, MAX_STATIONS,
};
use crate::frame::{monotonic_ns, Frame, Sample};
use crate::tracker::{Lexer, LexerStats};

/// Window size: one record can be under inspection while up to one more is read behind it
/// after a rescan, so two records' worth never overflows.
const WINDOW: usize = 2 * MAX_RECORD + 4;

/// [`LibertyLexer::index_of`] of a station that is not active.
const NOT_ACTIVE: u8 = u8::MAX;

/// What one look at the window found.
enum Step {
    /// The window is a valid prefix; wait for bytes.
    NeedMore,
    /// Bytes were consumed; look again.
    Progress,
    /// Bytes were consumed and the frame in progress is complete: [`LibertyLexer::run`]
    /// takes it (copying it once, into the caller's return value), then places the
    /// record that closed it, if one is deferred.
    Frame,
}

/// A record that closed the frame in progress early and opens the next one: placed once
/// the closed frame is out.
#[derive(Clone, Copy, Debug)]
struct Deferred {
    index: usize,
    station: u8,
    sample: Sample,
    counter: Option<u32>,
}

/// The byte-at-a-time Liberty lexer (binary output, `F1`). Fixed-size: no allocation per
/// byte or frame.
#[derive(Clone)]
pub struct LibertyLexer {
    units: LibertyUnits,
    stations: StationSet,
    last: u8,
    /// Output list per station (index = station; 0 unused).
    lists: [ItemList; MAX_STATIONS as usize + 1],
    /// `lists[s].record_len()`, kept for the per-record look.
    record_lens: [u16; MAX_STATIONS as usize + 1],
    /// Bit `s`: `lists[s]` has item 9 (frame count).
    counted: u32,
    /// Sensor index of each station (`stations.index_of`), `NOT_ACTIVE` if none.
    index_of: [u8; MAX_STATIONS as usize + 1],
    buf: [u8; WINDOW],
    start: usize,
    end: usize,
    /// The window length below which a look at it is sure to find nothing to do (it is a
    /// valid prefix waiting for bytes): a byte that leaves the window shorter is only
    /// stored. Set where a look ends waiting; 0 (look at once) after any other change.
    need: usize,
    frame: Frame,
    /// Set only between a [`Step::Frame`] and the [`LibertyLexer::run`] that takes it.
    deferred: Option<Deferred>,
    in_progress: bool,
    prev_station: u8,
    stats: LexerStats,
}

impl LibertyLexer {
    /// A lexer for `stations` (sensor i = the i-th of them in ascending order), all with
    /// the output list `items` (`O*`), positions in `units`.
    pub fn new(stations: StationSet, items: &ItemList, units: LibertyUnits) -> LibertyLexer {
        let mut lexer = LibertyLexer {
            units,
            stations,
            last: stations.last().unwrap_or(0),
            lists: [*items; MAX_STATIONS as usize + 1],
            record_lens: [0; MAX_STATIONS as usize + 1],
            counted: 0,
            index_of: [NOT_ACTIVE; MAX_STATIONS as usize + 1],
            buf: [0; WINDOW],
            start: 0,
            end: 0,
            need: 0,
            frame: Frame::new(stations.len()),
            deferred: None,
            in_progress: false,
            prev_station: 0,
            stats: LexerStats::default(),
        };
        for s in 0..=MAX_STATIONS {
            lexer.derive_station(s);
            if let Some(i) = stations.index_of(s) {
                lexer.index_of[s as usize] = i as u8;
            }
        }
        lexer
    }

    /// Refreshes what is kept of `lists[station]`.
    fn derive_station(&mut self, station: u8) {
        let s = station as usize;
        if let Some(list) = self.lists.get(s) {
            // At most `MAX_RECORD`, far below `u16::MAX`.
            self.record_lens[s] = list.record_len() as u16;
            let bit = 1u32 << s;
            self.counted = if list.contains(Item::FrameCount) { self.counted | bit } else { self.counted & !bit };
        }
    }

    /// Sets one station's output list (after an `O{n},…`); out-of-range stations are
    /// ignored.
    pub fn set_station_items(&mut self, station: u8, items: &ItemList) {
        if (1..=MAX_STATIONS).contains(&station) {
            self.lists[station as usize] = *items;
            self.derive_station(station);
            self.need = 0;
        }
    }

    pub fn stations(&self) -> StationSet {
        self.stations
    }

    pub fn units(&self) -> LibertyUnits {
        self.units
    }

    /// The output list the lexer expects from `station`.
    pub fn station_items(&self, station: u8) -> Option<&ItemList> {
        self.lists.get(station as usize).filter(|_| station >= 1)
    }

    /// [`Lexer::push`] when the window has reached the end of the buffer: moves the window
    /// to the front first.
    #[cold]
    #[inline(never)]
    fn push_compacting(&mut self, byte: u8) -> Option<Frame> {
        self.buf.copy_within(self.start..self.end, 0);
        self.end -= self.start;
        self.start = 0;
        if self.end == WINDOW {
            // Unreachable by construction (the window never holds more than a record and
            // a partial one); drop the oldest byte rather than panic.
            self.drop_front(1);
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
        self.buf[self.end] = byte;
        self.end += 1;
        self.look()
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.end - self.start);
        self.start += n;
        self.stats.discarded_bytes += n as u64;
        self.need = 0;
        self.normalize();
    }

    fn consume(&mut self, n: usize) {
        self.start += n.min(self.end - self.start);
        self.need = 0;
        self.normalize();
    }

    fn normalize(&mut self) {
        if self.start == self.end {
            self.start = 0;
            self.end = 0;
        }
    }

    fn take_frame(&mut self) -> Frame {
        let mut f = self.frame;
        f.received_ns = monotonic_ns();
        self.frame.clear();
        self.in_progress = false;
        self.prev_station = 0;
        self.stats.frames += 1;
        f
    }

    /// Puts a record of active `station` into the frame (invalid for a rejected one), or
    /// defers it when it closes the frame in progress. True when the frame in progress is
    /// complete (closed early, or the last station's record is in).
    fn place(&mut self, station: u8, sample: Sample, counter: Option<u32>) -> bool {
        let index = match self.index_of.get(station as usize) {
            Some(&i) if i != NOT_ACTIVE => i as usize,
            _ => return false,
        };
        let new_count = matches!((counter, self.frame.device_counter), (Some(c), Some(f)) if c != f);
        if self.in_progress && (station <= self.prev_station || new_count) {
            // This record opens the next frame (even if it is the last station's: that
            // frame then waits for the next close or `finish_frame`).
            self.deferred = Some(Deferred { index, station, sample, counter });
            return true;
        }
        self.put(Deferred { index, station, sample, counter });
        station == self.last
    }

    fn put(&mut self, Deferred { index, station, sample, counter }: Deferred) {
        if let Some(slot) = self.frame.samples_mut().get_mut(index) {
            *slot = sample;
        }
        if sample.valid && self.frame.device_counter.is_none() {
            self.frame.device_counter = counter;
        }
        self.in_progress = true;
        self.prev_station = station;
    }

    fn step(&mut self) -> Step {
        let window = &self.buf[self.start..self.end];
        if window.is_empty() {
            self.need = 1;
            return Step::NeedMore;
        }
        if !is_record_start(&window[..window.len().min(4)]) {
            self.drop_front(1);
            return Step::Progress;
        }
        if window.len() < 4 {
            // Every byte of a partial sync pattern is checked as it arrives.
            self.need = window.len() + 1;
            return Step::NeedMore;
        }
        let station = window[2];
        let len = self.record_lens[station as usize] as usize;
        if window.len() < len {
            // The sync pattern is complete and nothing else is looked at before the
            // whole record is in.
            self.need = len;
            return Step::NeedMore;
        }
        let active = self.stations.contains(station);
        let counter = self.counted & (1 << station) != 0;
        match decode_record(&window[..len], &self.lists[station as usize], self.units) {
            Ok(rec) if active => {
                self.consume(len);
                if self.place(station, rec.sample(), counter.then_some(rec.frame_count)) {
                    Step::Frame
                } else {
                    Step::Progress
                }
            }
            Ok(_) | Err(RecordError::DeviceError(_)) => {
                self.stats.rejected_records += 1;
                self.drop_front(len);
                if active && self.place(station, Sample::INVALID, None) {
                    return Step::Frame;
                }
                Step::Progress
            }
            Err(_) => {
                self.stats.rejected_records += 1;
                self.drop_front(1);
                Step::Progress
            }
        }
    }

    /// The look [`LibertyLexer::step`] would take at a window of `len` ≤ 4 bytes whose first
    /// `len − 1` are a valid sync prefix (which is what `need == len` ≤ 4 says), done for
    /// the one new byte and inline: true (and `need` set as `step` sets it) when the window
    /// is still a valid prefix waiting for bytes; false when `step` must look.
    #[inline(always)]
    fn sync_continues(&mut self, len: usize) -> bool {
        let w = &self.buf[self.start..self.end];
        let ok = match *w {
            [a] => a == b'L' || a == b'P',
            [a, b] => Preamble::from_bytes(a, b).is_some(),
            [_, _, s] => (1..=MAX_STATIONS).contains(&s),
            [_, _, s, c] => {
                // The record's length is known from here on.
                let record_len = self.record_lens.get(s as usize).map_or(0, |&l| l as usize);
                if (c == CMD_CONTINUOUS || c == CMD_SINGLE) && record_len > len {
                    self.need = record_len;
                    return true;
                }
                false
            }
            _ => false,
        };
        if ok {
            self.need = len + 1;
        }
        ok
    }

    /// What [`Lexer::push`] does when the window has reached `need`: the inline check of
    /// a sync byte, else a full look. Out of line so that the per-byte path stays a leaf
    /// with nothing to save.
    #[inline(never)]
    fn look(&mut self) -> Option<Frame> {
        let len = self.end - self.start;
        if len == self.need && len <= 4 && self.sync_continues(len) {
            return None;
        }
        self.run()
    }

    /// Looks at the window until it needs more bytes or a frame comes out. Out of line,
    /// so that [`LibertyLexer::look`] stays light for the bytes of a sync pattern.
    #[inline(never)]
    fn run(&mut self) -> Option<Frame> {
        loop {
            match self.step() {
                Step::NeedMore => return None,
                Step::Progress => {}
                Step::Frame => {
                    let out = Some(self.take_frame());
                    if let Some(d) = self.deferred.take() {
                        self.put(d);
                    }
                    return out;
                }
            }
        }
    }
}

impl Lexer for LibertyLexer {
    #[inline]
    fn push(&mut self, byte: u8) -> Option<Frame> {
        let Some(slot) = self.buf.get_mut(self.end) else {
            return self.push_compacting(byte);
        };
        *slot = byte;
        self.end += 1;
        if self.end - self.start < self.need {
            return None;
        }
        self.look()
    }

    /// Ends the frame in progress. Complete records still in the window (possible only
    /// after a rescan) are assembled first, and if they complete a frame that frame is
    /// returned; call again for the rest. A partial record left in the window is late
    /// for the frame being finished: it is dropped (counted as discarded), and its
    /// remainder will be discarded as garbage when it arrives.
    fn finish_frame(&mut self) -> Option<Frame> {
        if let Some(f) = self.run() {
            return Some(f);
        }
        self.drop_front(self.end - self.start);
        self.in_progress.then(|| self.take_frame())
    }

    fn reset(&mut self) {
        self.drop_front(self.end - self.start);
        self.frame.clear();
        self.in_progress = false;
        self.prev_station = 0;
    }

    fn stats(&self) -> LexerStats {
        self.stats
    }
}

impl std::fmt::Debug for LibertyLexer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LibertyLexer")
            .field("stations", &self.stations)
            .field("units", &self.units)
            .field("buffered", &(self.end - self.start))
            .field("stats", &self.stats)
            .finish()
    }
}
