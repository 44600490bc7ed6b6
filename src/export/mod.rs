//! Basic motions out: a take, a frame range of a take or a basic motion as BVH or CSV.
//!
//! Everything a command needs is here, so that `buyofu export --db` and the daemon's query
//! socket (a thin handler over [`select`], [`SiteFrames::read`] and [`write`]) export alike:
//! - [`select`] turns a take (optionally `[from, to)`) or a motion into a frame range; a
//!   motion's range is exactly its frames `[start, end)`.
//! - [`SiteFrames::read`] reads those raw frames from the store, in [`Site::ALL`] order
//!   whatever the take's sensor order, either as recorded (the tracker frame) or standardized
//!   with the take's own calibration and site map ([`FrameKind`]).
//! - [`bvh::write`] and [`csv::write`] write them; [`file_name`] names a file in a folder;
//!   [`page`] cuts the text into pages of whole lines (the daemon's replies).
//!
//! Samples a frame marks invalid keep the site's last valid pose in BVH (a joint cannot be
//! absent) and are empty fields in CSV.

pub mod bvh;
pub mod csv;

use crate::frame::Pose;
use crate::pipeline::PipelineConfig;
use crate::site::Site;
use crate::standardize::{Calibration, StandardModel, Standardizer, StdFrame};
use crate::store::{MotionId, MotionRecord, Store, StoreError, TakeId, TakeRecord};
use std::fmt;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::str::FromStr;

#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error("no take {0}")]
    NoTake(TakeId),
    #[error("no basic motion {0}")]
    NoMotion(MotionId),
    #[error("take {take} has {frames} stored frames (0..{frames}); frames {from}..{to} lie beyond")]
    Beyond { take: TakeId, frames: u64, from: u64, to: u64 },
    #[error("frames {from}..{to}: an empty range (to is exclusive and must be above from)")]
    Empty { from: u64, to: u64 },
    #[error("take {take} has no frame {seq} (its stored frames jump to {next})")]
    Gap { take: TakeId, seq: u64, next: u64 },
    #[error("take {take} has no valid {site} sample in frames {from}..{to}: nothing to export for it")]
    NoSample { take: TakeId, site: Site, from: u64, to: u64 },
    #[error("take {0} has no calibration: its frames cannot be standardized (export --frame raw)")]
    NotCalibrated(TakeId),
    #[error("take {take}'s sensors do not include the {site} site: a 15-site export needs all of them")]
    MissingSite { take: TakeId, site: Site },
    #[error("unknown export format '{0}' (bvh or csv)")]
    UnknownFormat(String),
    #[error("unknown frame '{0}' (raw or standardized)")]
    UnknownFrame(String),
    #[error("offset {offset} is not the start of a line of the {bytes}-byte file (give 0, or a page's next offset)")]
    BadOffset { offset: u64, bytes: u64 },
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
}

/// What to export.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum What {
    /// A take's frames `[from, to)` (None: from its first, to past its last).
    Take { take: TakeId, from: Option<u64>, to: Option<u64> },
    /// A basic motion: its take's frames `[start, end)`.
    Motion(MotionId),
}

/// The file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    Bvh,
    Csv,
}

impl Format {
    pub fn extension(self) -> &'static str {
        match self {
            Format::Bvh => "bvh",
            Format::Csv => "csv",
        }
    }
}

impl FromStr for Format {
    type Err = ExportError;
    fn from_str(s: &str) -> Result<Format, ExportError> {
        match s.to_ascii_lowercase().as_str() {
            "bvh" => Ok(Format::Bvh),
            "csv" => Ok(Format::Csv),
            _ => Err(ExportError::UnknownFormat(s.to_string())),
        }
    }
}

/// Which frame the site poses are in.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FrameKind {
    /// As recorded: the tracker frame (+X forward, +Y right, +Z down), metres.
    #[default]
    Raw,
    /// Standardized (DESIGN.md): head, arms and trunk in the upper-body frame at the waist
    /// sensor, legs in the waist's heading frame on the floor; +Z up, metres; segment lengths
    /// scaled to the standard model.
    Standardized,
}

impl FromStr for FrameKind {
    type Err = ExportError;
    fn from_str(s: &str) -> Result<FrameKind, ExportError> {
        match s.to_ascii_lowercase().as_str() {
            "raw" => Ok(FrameKind::Raw),
            "standardized" | "standardised" | "std" => Ok(FrameKind::Standardized),
            _ => Err(ExportError::UnknownFrame(s.to_string())),
        }
    }
}

impl fmt::Display for FrameKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FrameKind::Raw => "raw",
            FrameKind::Standardized => "standardized",
        })
    }
}

/// A frame range of a take, resolved.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    pub take: TakeRecord,
    pub from: u64,
    pub to: u64,
    /// The motion, when one was asked for.
    pub motion: Option<MotionRecord>,
}

/// Resolves what to export into a frame range, checked against the stored frames.
pub fn select(store: &Store, what: What) -> Result<Selection, ExportError> {
    let (take_id, from, to, motion) = match what {
        What::Take { take, from, to } => (take, from, to, None),
        What::Motion(id) => {
            let m = store.motion(id)?.ok_or(ExportError::NoMotion(id))?;
            (m.take, Some(m.start), Some(m.end), Some(m))
        }
    };
    let take = store.take(take_id)?.ok_or(ExportError::NoTake(take_id))?;
    let frames = store.frame_count(take_id)?;
    let (from, to) = (from.unwrap_or(0), to.unwrap_or(frames));
    if to <= from {
        return Err(ExportError::Empty { from, to });
    }
    if to > frames {
        return Err(ExportError::Beyond { take: take_id, frames, from, to });
    }
    Ok(Selection { take, from, to, motion })
}

/// A file name for a selection in an export folder: `take-T-frames-A-B.EXT` or
/// `motion-M-take-T-frames-A-B.EXT`.
pub fn file_name(sel: &Selection, format: Format) -> String {
    let range = format!("take-{}-frames-{}-{}", sel.take.id, sel.from, sel.to);
    match &sel.motion {
        Some(m) => format!("motion-{}-{}-{range}.{}", m.id, m.part, format.extension()),
        None => format!("{range}.{}", format.extension()),
    }
}

/// The 15 site poses of every frame of a selection.
#[derive(Clone, Debug, PartialEq)]
pub struct SiteFrames {
    pub take: TakeId,
    pub kind: FrameKind,
    /// Frames per second.
    pub fps: f32,
    /// The take's seq of each frame (`from`, `from + 1`, …).
    pub seqs: Vec<u64>,
    /// Per frame, the 15 poses in [`Site::ALL`] order, metres.
    pub poses: Vec<[Pose; 15]>,
    /// Per frame, whether each site's sample was valid (an invalid one holds the last
    /// valid pose, or the next valid one before any).
    pub valid: Vec<[bool; 15]>,
    /// The take's calibration, for the BVH rest pose.
    pub calibration: Option<Calibration>,
}

impl SiteFrames {
    /// Reads the frames of `sel` from the store. `cfg` gives the rate and the upper-body
    /// frame of standardization; the take's own calibration and site map are used.
    pub fn read(
        store: &Store,
        sel: &Selection,
        kind: FrameKind,
        cfg: &PipelineConfig,
        model: &StandardModel,
    ) -> Result<SiteFrames, ExportError> {
        let take = &sel.take;
        let index: Vec<usize> = Site::ALL
            .iter()
            .map(|&site| take.sites.index_of(site).ok_or(ExportError::MissingSite { take: take.id, site }))
            .collect::<Result<_, _>>()?;
        let mut std = match kind {
            FrameKind::Raw => None,
            FrameKind::Standardized => {
                let cal = take.calibration.ok_or(ExportError::NotCalibrated(take.id))?;
                Some((Standardizer::new(model, cal, &take.sites, cfg.upper_frame), StdFrame::default()))
            }
        };
        let n = (sel.to - sel.from) as usize;
        let mut out = SiteFrames {
            take: take.id,
            kind,
            fps: cfg.fps,
            seqs: Vec::with_capacity(n),
            poses: Vec::with_capacity(n),
            valid: Vec::with_capacity(n),
            calibration: take.calibration,
        };
        for r in store.frames_from(take.id, sel.from) {
            let (seq, f) = r?;
            if seq < sel.from {
                continue;
            }
            if seq >= sel.to {
                break;
            }
            let want = sel.from + out.seqs.len() as u64;
            if seq != want {
                return Err(ExportError::Gap { take: take.id, seq: want, next: seq });
            }
            let mut poses = [Pose::IDENTITY; 15];
            let mut valid = [false; 15];
            match &mut std {
                None => {
                    for (k, &i) in index.iter().enumerate() {
                        if let Some(s) = f.samples().get(i).filter(|s| s.valid) {
                            poses[k] = s.pose;
                            valid[k] = true;
                        }
                    }
                }
                Some((s, sf)) => {
                    s.standardize(&f, sf);
                    for (k, &site) in Site::ALL.iter().enumerate() {
                        let x = sf.get(site);
                        poses[k] = Pose { pos: x.pos, rot: x.rot };
                        valid[k] = x.valid;
                    }
                }
            }
            out.seqs.push(seq);
            out.poses.push(poses);
            out.valid.push(valid);
        }
        if out.seqs.len() < n {
            let frames = store.frame_count(take.id)?;
            return Err(ExportError::Beyond { take: take.id, frames, from: sel.from, to: sel.to });
        }
        out.hold_invalid(sel)?;
        Ok(out)
    }

    /// Invalid samples take the last valid pose of their site (before any: the first).
    fn hold_invalid(&mut self, sel: &Selection) -> Result<(), ExportError> {
        for k in 0..15 {
            let Some(first) = self.valid.iter().position(|v| v[k]) else {
                return Err(ExportError::NoSample { take: self.take, site: Site::ALL[k], from: sel.from, to: sel.to });
            };
            let mut last = self.poses[first][k];
            for (p, v) in self.poses.iter_mut().zip(&self.valid) {
                if v[k] {
                    last = p[k];
                } else {
                    p[k] = last;
                }
            }
        }
        Ok(())
    }

    pub fn len(&self) -> usize {
        self.seqs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.seqs.is_empty()
    }
}

/// Writes `frames` in `format`.
pub fn write(frames: &SiteFrames, format: Format, out: &mut impl Write) -> std::io::Result<()> {
    match format {
        Format::Bvh => bvh::write(frames, out),
        Format::Csv => csv::write(frames, out),
    }
}

/// One page of an export's text: whole lines, from byte `offset` of the file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Page {
    pub text: String,
    pub offset: u64,
    /// The whole file's size in bytes.
    pub bytes: u64,
    /// Where the next page starts; `None` on the last.
    pub next: Option<u64>,
}

/// The page of the file [`write`] gives for `frames` that starts at `offset` (0, or the
/// `next` of the page before): as many whole lines as fit in `limit` bytes (at least one).
/// Pages laid end to end are the file, byte for byte. The file is written again for each
/// page, and only the page is kept.
pub fn page(frames: &SiteFrames, format: Format, offset: u64, limit: usize) -> Result<Page, ExportError> {
    let mut w = Window { offset, limit: limit.max(1), ..Window::default() };
    write(frames, format, &mut w).map_err(|source| ExportError::Io { path: "the export's text".into(), source })?;
    let bytes = w.pos;
    let at_line = offset == 0 || (offset < bytes && w.before == Some(b'\n'));
    if !at_line {
        return Err(ExportError::BadOffset { offset, bytes });
    }
    let mut buf = w.buf;
    if offset + (buf.len() as u64) < bytes {
        if let Some(i) = buf.iter().rposition(|&b| b == b'\n') {
            buf.truncate(i + 1);
        }
    }
    let end = offset + buf.len() as u64;
    // The writers write ASCII, and a page ends at a line end: always valid UTF-8.
    let text = String::from_utf8(buf).unwrap_or_else(|e| String::from_utf8_lossy(e.as_bytes()).into_owned());
    Ok(Page { text, offset, bytes, next: (end < bytes).then_some(end) })
}

/// A writer that counts every byte and keeps those from `offset`: `limit` bytes, then on to
/// the end of the line in progress when no line has ended yet.
#[derive(Default)]
struct Window {
    offset: u64,
    limit: usize,
    /// Bytes written so far.
    pos: u64,
    buf: Vec<u8>,
    /// The byte just before `offset`.
    before: Option<u8>,
    /// Whether `buf` holds a line end.
    has_line: bool,
    full: bool,
}

impl Write for Window {
    fn write(&mut self, data: &[u8]) -> std::io::Result<usize> {
        let start = self.pos;
        self.pos += data.len() as u64;
        if self.offset > start && self.offset <= self.pos {
            self.before = Some(data[(self.offset - 1 - start) as usize]);
        }
        if self.full || self.pos <= self.offset {
            return Ok(data.len());
        }
        let mut chunk = &data[self.offset.saturating_sub(start) as usize..];
        while !self.full && !chunk.is_empty() {
            let room = self.limit.saturating_sub(self.buf.len());
            let n = if room > 0 {
                room.min(chunk.len())
            } else if self.has_line {
                self.full = true;
                break;
            } else {
                // A line longer than the page: all of it.
                match chunk.iter().position(|&b| b == b'\n') {
                    Some(i) => {
                        self.full = true;
                        i + 1
                    }
                    None => chunk.len(),
                }
            };
            self.has_line |= chunk[..n].contains(&b'\n');
            self.buf.extend_from_slice(&chunk[..n]);
            chunk = &chunk[n..];
        }
        Ok(data.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// Exports a selection to `path` (a file; created or truncated, synced).
pub fn write_file(frames: &SiteFrames, format: Format, path: &Path) -> Result<(), ExportError> {
    let io = |source| ExportError::Io { path: path.display().to_string(), source };
    let mut f = std::io::BufWriter::new(std::fs::File::create(path).map_err(io)?);
    write(frames, format, &mut f).map_err(io)?;
    f.into_inner().map_err(|e| io(e.into_error()))?.sync_all().map_err(io)
}

/// The whole export of one selection: read, write to `out` (a file, or a folder that gets
/// [`file_name`]), returning the path written.
pub fn export(
    store: &Store,
    what: What,
    format: Format,
    kind: FrameKind,
    cfg: &PipelineConfig,
    model: &StandardModel,
    out: &Path,
) -> Result<PathBuf, ExportError> {
    let sel = select(store, what)?;
    let frames = SiteFrames::read(store, &sel, kind, cfg, model)?;
    let path = if out.is_dir() { out.join(file_name(&sel, format)) } else { out.to_path_buf() };
    write_file(&frames, format, &path)?;
    Ok(path)
}

#[cfg(test)]
mod tests;
