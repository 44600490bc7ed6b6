//! The `dictionary` tree: the motion-word dictionary's records, kept for
//! [`crate::dictionary`], which alone knows their keys and values (the store only holds the
//! bytes, writes them atomically and says where they are).

use super::error::{Result, StoreError};
use super::ids::MotionId;
use super::take::TakeState;
use super::{MotionRecord, Store};
use std::collections::HashSet;

const TREE: &str = "dictionary";

impl Store {
    /// Every record of the `dictionary` tree, in key order.
    pub fn dictionary_records(&self) -> Result<Vec<(Vec<u8>, Vec<u8>)>> {
        self.inner
            .dictionary
            .iter()
            .map(|kv| {
                kv.map(|(k, v)| (k.to_vec(), v.to_vec()))
                    .map_err(|e| StoreError::sled(e, format_args!("reading the {TREE} tree")))
            })
            .collect()
    }

    /// One record of the `dictionary` tree.
    pub fn dictionary_record(&self, key: &[u8]) -> Result<Option<Vec<u8>>> {
        let v =
            self.inner.dictionary.get(key).map_err(|e| StoreError::sled(e, format_args!("reading the {TREE} tree")))?;
        Ok(v.map(|v| v.to_vec()))
    }

    /// Writes (`Some`) and removes (`None`) records of the `dictionary` tree in one atomic
    /// batch; with `replace`, every record not written is removed in the same batch.
    /// Flushed.
    pub fn write_dictionary(&self, changes: Vec<(Vec<u8>, Option<Vec<u8>>)>, replace: bool) -> Result<()> {
        let tree = &self.inner.dictionary;
        let mut batch = sled::Batch::default();
        if replace {
            let written: HashSet<&[u8]> = changes.iter().filter(|c| c.1.is_some()).map(|c| &c.0[..]).collect();
            for k in tree.iter().keys() {
                let k = k.map_err(|e| StoreError::sled(e, format_args!("reading the {TREE} tree")))?;
                if !written.contains(&k[..]) {
                    batch.remove(k);
                }
            }
        }
        for (k, v) in changes {
            match v {
                Some(v) => batch.insert(k, v),
                None => batch.remove(k),
            }
        }
        tree.apply_batch(batch).map_err(|e| StoreError::sled(e, format_args!("writing the {TREE} tree")))?;
        self.inner.flush()
    }

    /// The motions with an id above `after` (all when `None`), in id order, except those of
    /// discarded takes: what [`Store::all_motions`] would give past that id.
    pub fn motions_after(&self, after: Option<MotionId>) -> Result<Vec<MotionRecord>> {
        let hidden: HashSet<_> =
            self.takes()?.into_iter().filter(|t| t.state == TakeState::Discarded).map(|t| t.id).collect();
        let from = match after {
            None => 0,
            Some(MotionId(u64::MAX)) => return Ok(Vec::new()),
            Some(id) => id.0 + 1,
        };
        let mut out = Vec::new();
        for k in self.inner.motions.range(from.to_be_bytes()..).keys() {
            let k = k.map_err(|e| StoreError::sled(e, "reading motions"))?;
            let id = MotionId(super::ids::u64_key("motions", &k, 0)?);
            if let Some(m) = self.motion(id)? {
                if !hidden.contains(&m.take) {
                    out.push(m);
                }
            }
        }
        Ok(out)
    }
}
