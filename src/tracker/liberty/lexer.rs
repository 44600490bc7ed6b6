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
    decode_record, is_record_start, ItemList, LibertyUnits, RecordError, StationSet, MAX_RECORD, MAX_STATIONS,
};
use crate::frame::{monotonic_ns, Frame, Sample};
use crate::tracker::{Lexer, LexerStats};

/// Window size: one record can be under inspection while up to one more is read behind it
/// after a rescan, so two records' worth never overflows.
const WINDOW: usize = 2 * MAX_RECORD + 4;

/// What one look at the window found. The frame travels by value on purpose: boxing it
/// would allocate per frame.
#[allow(clippy::large_enum_variant)]
enum Step {
    /// The window is a valid prefix; wait for bytes.
    NeedMore,
    /// Bytes were consumed; look again.
    Progress,
    /// Bytes were consumed and a frame completed.
    Frame(Frame),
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
    buf: [u8; WINDOW],
    start: usize,
    end: usize,
    frame: Frame,
    in_progress: bool,
    prev_station: u8,
    stats: LexerStats,
}

impl LibertyLexer {
    /// A lexer for `stations` (sensor i = the i-th of them in ascending order), all with
    /// the output list `items` (`O*`), positions in `units`.
    pub fn new(stations: StationSet, items: &ItemList, units: LibertyUnits) -> LibertyLexer {
        LibertyLexer {
            units,
            stations,
            last: stations.last().unwrap_or(0),
            lists: [*items; MAX_STATIONS as usize + 1],
            buf: [0; WINDOW],
            start: 0,
            end: 0,
            frame: Frame::new(stations.len()),
            in_progress: false,
            prev_station: 0,
            stats: LexerStats::default(),
        }
    }

    /// Sets one station's output list (after an `O{n},…`); out-of-range stations are
    /// ignored.
    pub fn set_station_items(&mut self, station: u8, items: &ItemList) {
        if (1..=MAX_STATIONS).contains(&station) {
            self.lists[station as usize] = *items;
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

    fn append(&mut self, byte: u8) {
        if self.end == WINDOW {
            self.buf.copy_within(self.start..self.end, 0);
            self.end -= self.start;
            self.start = 0;
        }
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
    }

    fn drop_front(&mut self, n: usize) {
        let n = n.min(self.end - self.start);
        self.start += n;
        self.stats.discarded_bytes += n as u64;
        self.normalize();
    }

    fn consume(&mut self, n: usize) {
        self.start += n.min(self.end - self.start);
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

    /// Puts a record of active `station` into the frame (invalid for a rejected one).
    fn place(&mut self, station: u8, sample: Sample, counter: Option<u32>) -> Option<Frame> {
        let index = self.stations.index_of(station)?;
        let mut out = None;
        let new_count = matches!((counter, self.frame.device_counter), (Some(c), Some(f)) if c != f);
        if self.in_progress && (station <= self.prev_station || new_count) {
            out = Some(self.take_frame());
        }
        if let Some(slot) = self.frame.samples_mut().get_mut(index) {
            *slot = sample;
        }
        if sample.valid && self.frame.device_counter.is_none() {
            self.frame.device_counter = counter;
        }
        self.in_progress = true;
        self.prev_station = station;
        if station == self.last && out.is_none() {
            out = Some(self.take_frame());
        }
        out
    }

    fn step(&mut self) -> Step {
        let window = &self.buf[self.start..self.end];
        if window.is_empty() {
            return Step::NeedMore;
        }
        if !is_record_start(&window[..window.len().min(4)]) {
            self.drop_front(1);
            return Step::Progress;
        }
        if window.len() < 4 {
            return Step::NeedMore;
        }
        let station = window[2];
        let list = self.lists[station as usize];
        let len = list.record_len();
        if window.len() < len {
            return Step::NeedMore;
        }
        let active = self.stations.contains(station);
        let counter = list.contains(super::record::Item::FrameCount);
        match decode_record(&window[..len], &list, self.units) {
            Ok(rec) if active => {
                self.consume(len);
                let out = self.place(station, rec.sample(), counter.then_some(rec.frame_count));
                out.map_or(Step::Progress, Step::Frame)
            }
            Ok(_) | Err(RecordError::DeviceError(_)) => {
                self.stats.rejected_records += 1;
                self.drop_front(len);
                if active {
                    if let Some(f) = self.place(station, Sample::INVALID, None) {
                        return Step::Frame(f);
                    }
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

    /// Looks at the window until it needs more bytes or a frame comes out.
    fn run(&mut self) -> Option<Frame> {
        loop {
            match self.step() {
                Step::NeedMore => return None,
                Step::Progress => {}
                Step::Frame(f) => return Some(f),
            }
        }
    }
}

impl Lexer for LibertyLexer {
    fn push(&mut self, byte: u8) -> Option<Frame> {
        self.append(byte);
        self.run()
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
