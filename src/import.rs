//! `buyofu import`: recorded files through the same pipeline as live capture.
//!
//! Every file (and every label row) is read and checked whole before anything of it is
//! stored, so a malformed file or row is refused with its file and line and leaves nothing
//! behind; a file that fails while it is stored has its take purged. Files are independent:
//! `buyofu import` reports a failed one and goes on with the next.
//! Each file becomes one take whose source records the file's path and content digest: a
//! file already imported completely is skipped, and one whose import was interrupted (its
//! take left open by a crash, found interrupted at the next open) is discarded and redone.

use crate::ingest::{Ingest, IngestError};
use crate::labels::{self, LabelError, LabelRow};
use crate::mocap::UserSites;
use crate::pipeline::PipelineConfig;
use crate::recording::{self, Recording, RecordingError};
use crate::segment::BoundaryMode;
use crate::site::SiteMap;
use crate::standardize::StandardModel;
use crate::store::{Store, StoreError, TakeId, TakeSource, TakeState};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error(transparent)]
    Labels(#[from] LabelError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error("{path}:{line}: frames {start}..{end} lie beyond the file's {frames} frames")]
    Range { path: String, line: usize, start: usize, end: usize, frames: usize },
    #[error("{path}:{line}: {msg}")]
    Row { path: String, line: usize, msg: String },
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error(transparent)]
    Store(#[from] StoreError),
    #[error(transparent)]
    Ingest(#[from] IngestError),
}

/// One file to import and the label rows that name its motions.
#[derive(Clone, Debug)]
pub struct Job {
    pub file: PathBuf,
    pub rows: Vec<LabelRow>,
    /// The label file the rows come from (for messages).
    pub labels: Option<PathBuf>,
    /// The user's site mapping (`--sites`) for a file whose rows name none.
    pub sites: Option<PathBuf>,
}

/// Files on the command line plus every file the label file names, in that order, each
/// once, with its rows.
pub fn plan(files: &[PathBuf], labels_path: Option<&Path>) -> Result<Vec<Job>, ImportError> {
    plan_with(files, labels_path, None)
}

/// [`plan`] where `files` may name directories (their `.bvh` files, recursively, in name
/// order; AMC files come in through label rows, which name their skeleton) and every job
/// gets `sites` unless its rows name a `sites=` file.
pub fn plan_with(files: &[PathBuf], labels_path: Option<&Path>, sites: Option<&Path>) -> Result<Vec<Job>, ImportError> {
    let rows = match labels_path {
        Some(p) => labels::read(p)?,
        None => Vec::new(),
    };
    let mut expanded = Vec::new();
    for f in files {
        if f.is_dir() {
            bvh_files(f, &mut expanded)?;
        } else {
            expanded.push(f.clone());
        }
    }
    let mut jobs: Vec<Job> = Vec::new();
    let mut add = |file: PathBuf| {
        let canon = canonical(&file);
        if !jobs.iter().any(|j| canonical(&j.file) == canon) {
            jobs.push(Job {
                file,
                rows: Vec::new(),
                labels: labels_path.map(Path::to_path_buf),
                sites: sites.map(Path::to_path_buf),
            });
        }
    };
    expanded.into_iter().for_each(&mut add);
    rows.iter().for_each(|r| add(r.file.clone()));
    for r in rows {
        let canon = canonical(&r.file);
        if let Some(j) = jobs.iter_mut().find(|j| canonical(&j.file) == canon) {
            j.rows.push(r);
        }
    }
    Ok(jobs)
}

/// The `.bvh` files under `dir`, recursively, sorted by path.
fn bvh_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), ImportError> {
    let io = |source| ImportError::Io { path: dir.display().to_string(), source };
    let mut entries: Vec<PathBuf> =
        std::fs::read_dir(dir).map_err(io)?.map(|e| e.map(|e| e.path())).collect::<Result<_, _>>().map_err(io)?;
    entries.sort();
    for p in entries {
        if p.is_dir() {
            bvh_files(&p, out)?;
        } else if p.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("bvh")) {
            out.push(p);
        }
    }
    Ok(())
}

fn canonical(p: &Path) -> PathBuf {
    std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf())
}

/// A job read and checked whole.
pub struct Checked {
    pub job: Job,
    pub recording: Recording,
    pub source: TakeSource,
}

/// Reads the file and checks its rows (same skeleton and fps on every row; ranges inside
/// the file).
pub fn check(job: Job, fps: f32) -> Result<Checked, ImportError> {
    let lpath = || job.labels.as_ref().map(|p| p.display().to_string()).unwrap_or_default();
    let first = job.rows.first();
    let skeleton = first.and_then(|r| r.skeleton.clone());
    let file_fps = first.and_then(|r| r.fps);
    let row_sites = first.and_then(|r| r.sites.clone());
    for r in &job.rows {
        if r.skeleton != skeleton || r.fps != file_fps || r.sites != row_sites {
            return Err(ImportError::Row {
                path: lpath(),
                line: r.line,
                msg: "rows of one file must agree on skeleton=, fps= and sites=".into(),
            });
        }
    }
    let sites = match row_sites.or_else(|| job.sites.clone()) {
        Some(p) => Some(UserSites::read(&p).map_err(RecordingError::from)?),
        None => None,
    };
    let recording = recording::load_with_sites(&job.file, skeleton.as_deref(), file_fps, fps, sites.as_ref())?;
    let source_frames = (recording.frames.len() as f64 / fps as f64 * recording.source_fps as f64).round() as usize;
    for r in &job.rows {
        if let Some((start, end)) = r.range {
            if end > source_frames + 1 {
                return Err(ImportError::Range { path: lpath(), line: r.line, start, end, frames: source_frames });
            }
        }
    }
    let bytes =
        std::fs::read(&job.file).map_err(|source| ImportError::Io { path: job.file.display().to_string(), source })?;
    let source = TakeSource::File { path: canonical(&job.file), digest: digest(&bytes) };
    Ok(Checked { job, recording, source })
}

/// FNV-1a 64 of the file's bytes: stable across builds, enough to tell a changed file.
pub fn digest(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    format!("fnv1a64:{h:016x}")
}

/// What happened to one file.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    Imported { take: TakeId, frames: u64, motions: usize, redone: Option<TakeId> },
    Skipped { take: TakeId },
}

/// Settings of an import run.
pub struct Importer<'a> {
    pub store: &'a Store,
    pub cfg: &'a PipelineConfig,
    pub model: &'a StandardModel,
    /// Store the label rows' names with the motions (false: the rows give boundaries only,
    /// as for an evaluation's database whose names are only the ground truth).
    pub names: bool,
}

/// A label row as cut: the take, the part (all when `None`), pipeline frames `[start,
/// end)`, and the row's name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct CutRow {
    pub take: TakeId,
    pub part: Option<crate::part::Part>,
    pub start: u64,
    pub end: u64,
    pub name: String,
}

impl Importer<'_> {
    /// Imports one checked file as a take. `progress` is called with frames done.
    pub fn import(&self, c: Checked, progress: impl FnMut(u64)) -> Result<Outcome, ImportError> {
        self.import_rows(c, progress).map(|(o, _)| o)
    }

    /// [`Importer::import`], also returning the label rows as cut (the ground truth of an
    /// evaluation).
    pub fn import_rows(
        &self,
        c: Checked,
        mut progress: impl FnMut(u64),
    ) -> Result<(Outcome, Vec<CutRow>), ImportError> {
        let mut redone = None;
        if let Some(old) = self.store.find_take_by_source(&c.source)? {
            match old.state {
                TakeState::Closed => return Ok((Outcome::Skipped { take: old.id }, Vec::new())),
                TakeState::Interrupted | TakeState::Open => {
                    self.store.discard_take(old.id)?;
                    redone = Some(old.id);
                }
                TakeState::Discarded => {}
            }
        }
        let rec = &c.recording;
        let actor = rec.path.file_stem().and_then(|s| s.to_str()).unwrap_or("import").to_string();
        let take =
            self.store.begin_take(&actor, None, c.source.clone(), Some(rec.calibration), &SiteMap::default(), None)?;
        // A file that fails here leaves nothing behind: its take is purged.
        match self.ingest_take(&c, take, &mut progress) {
            Ok((frames, cut)) => {
                let motions = self.store.motions_of_take(take)?.len();
                Ok((Outcome::Imported { take, frames, motions, redone }, cut))
            }
            Err(e) => {
                if let Err(purge) = self.store.discard_take(take).and_then(|_| self.store.purge_take(take)) {
                    tracing::warn!("take {take} of a failed import could not be purged: {purge}");
                }
                Err(e)
            }
        }
    }

    fn ingest_take(
        &self,
        c: &Checked,
        take: TakeId,
        progress: &mut impl FnMut(u64),
    ) -> Result<(u64, Vec<CutRow>), ImportError> {
        let rec = &c.recording;
        let mut cfg = self.cfg.clone();
        cfg.fps = rec.fps;
        cfg.boundaries = if c.job.rows.is_empty() { BoundaryMode::Detected } else { BoundaryMode::Supplied };
        let mut ingest = Ingest::new(
            self.store,
            take,
            &cfg,
            self.model,
            rec.calibration,
            &SiteMap::default(),
            Some(rec.frames.len() + 1),
        )?;
        let total = rec.frames.len() as u64;
        let mut cut = Vec::with_capacity(c.job.rows.len());
        for r in &c.job.rows {
            let (start, end) = match r.range {
                Some((s, e)) => (rec.frame_of(s), rec.frame_of(e).min(total)),
                None => (0, total),
            };
            ingest.supply(r.part, start, end, self.names.then(|| r.name.clone()), None);
            cut.push(CutRow { take, part: r.part, start, end, name: r.name.clone() });
        }
        for (i, f) in rec.frames.iter().enumerate() {
            ingest.push(f)?;
            if i % 256 == 255 {
                progress(i as u64 + 1);
            }
        }
        let (record, _) = ingest.finish()?;
        progress(total);
        Ok((record.frames, cut))
    }
}
