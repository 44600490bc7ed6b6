//! Actors' calibrations, kept across restarts in `buyofud-actors.json` in the database
//! directory (written whole to a temporary file, synced, then renamed over the old one).
//! A take stores its own copy of its actor's calibration in its record.

use crate::standardize::Calibration;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

pub const FILE_NAME: &str = "buyofud-actors.json";

/// One actor's reference pose: the calibration, when (UTC ms) and by whom it was taken.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActorEntry {
    pub calibration: Calibration,
    pub ms: i64,
    pub uid: Option<u32>,
}

pub struct ActorBook {
    path: PathBuf,
    map: BTreeMap<String, ActorEntry>,
}

impl ActorBook {
    /// Reads the book beside the database `db`; a missing file is an empty book, an
    /// unreadable one is logged and kept aside (renamed `.bad`), never overwritten unseen.
    pub fn load(db: &Path) -> ActorBook {
        let path = db.join(FILE_NAME);
        let map = match std::fs::read(&path) {
            Ok(bytes) => match serde_json::from_slice(&bytes) {
                Ok(m) => m,
                Err(e) => {
                    let aside = path.with_extension("json.bad");
                    tracing::error!(
                        "{}: {e}; actors' calibrations start empty (the file is kept as {})",
                        path.display(),
                        aside.display()
                    );
                    let _ = std::fs::rename(&path, &aside);
                    BTreeMap::new()
                }
            },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => BTreeMap::new(),
            Err(e) => {
                tracing::error!("{}: {e}; actors' calibrations start empty", path.display());
                BTreeMap::new()
            }
        };
        ActorBook { path, map }
    }

    pub fn get(&self, actor: &str) -> Option<&ActorEntry> {
        self.map.get(actor)
    }

    pub fn iter(&self) -> impl Iterator<Item = (&String, &ActorEntry)> {
        self.map.iter()
    }

    /// Records an actor's calibration and writes the book.
    pub fn set(&mut self, actor: &str, entry: ActorEntry) -> std::io::Result<()> {
        self.map.insert(actor.to_string(), entry);
        let tmp = self.path.with_extension("json.tmp");
        let bytes = serde_json::to_vec_pretty(&self.map).map_err(std::io::Error::other)?;
        {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(&bytes)?;
            f.sync_all()?;
        }
        std::fs::rename(&tmp, &self.path)?;
        if let Some(dir) = self.path.parent() {
            if let Ok(d) = std::fs::File::open(dir) {
                let _ = d.sync_all();
            }
        }
        Ok(())
    }
}
