//! The `meta` tree: schema version, id reservations, key parameters.
//!
//! Records are postcard, which is not self-describing, so a database written by a later
//! build (whose records may have other fields) must be refused before anything reads or
//! writes it: the check runs first in [`Store::open`](super::Store::open).

use super::codec;
use super::error::{Result, StoreError};
use crate::key::{KeyParams, Ranges};
use std::path::Path;

/// The layout this build reads and writes. Version 1: the trees of [`super`] as documented
/// there, frame blocks of layout version 1 ([`super::frames`]).
pub const SCHEMA_VERSION: u32 = 1;

pub(crate) const SCHEMA_KEY: &[u8] = b"schema_version";
pub(crate) const NEXT_TAKE_KEY: &[u8] = b"next_take_id";
pub(crate) const NEXT_MOTION_KEY: &[u8] = b"next_motion_id";
const KEY_PARAMS_KEY: &[u8] = b"key_params";
const RANGES_KEY: &[u8] = b"ranges";

/// Checks (or, for a new database, writes) the schema version. `has_data` tells whether any
/// record tree holds data: data without a version is not a buyofu database of any version.
pub(crate) fn check(dir: &Path, meta: &sled::Tree, has_data: bool) -> Result<()> {
    let stored = meta.get(SCHEMA_KEY).map_err(|e| StoreError::sled(e, "reading the schema version"))?;
    let Some(v) = stored else {
        if has_data {
            return Err(StoreError::Corrupt {
                tree: "meta",
                key: "'schema_version'".into(),
                msg: format!("missing, but {} holds records: not a buyofu database", dir.display()),
            });
        }
        write_version(meta, SCHEMA_VERSION)?;
        return Ok(());
    };
    let found = <[u8; 4]>::try_from(&v[..]).map(u32::from_le_bytes).map_err(|_| StoreError::Corrupt {
        tree: "meta",
        key: "'schema_version'".into(),
        msg: format!("{} bytes, expected a u32 (4 bytes)", v.len()),
    })?;
    if found > SCHEMA_VERSION {
        return Err(StoreError::NewerSchema { dir: dir.to_path_buf(), found, supported: SCHEMA_VERSION });
    }
    if found == 0 {
        return Err(StoreError::Corrupt {
            tree: "meta",
            key: "'schema_version'".into(),
            msg: "version 0 was never written by any build".into(),
        });
    }
    Ok(())
}

/// Writes a schema version (a new database; tests write later versions to see refusal).
pub(crate) fn write_version(meta: &sled::Tree, version: u32) -> Result<()> {
    meta.insert(SCHEMA_KEY, &version.to_le_bytes()).map_err(|e| StoreError::sled(e, "writing the schema version"))?;
    Ok(())
}

/// The key parameters under which the stored keys were computed.
pub(crate) fn params(meta: &sled::Tree) -> Result<Option<(KeyParams, Ranges)>> {
    let p: Option<KeyParams> = codec::get(meta, "meta", KEY_PARAMS_KEY)?;
    let r: Option<Ranges> = codec::get(meta, "meta", RANGES_KEY)?;
    match (p, r) {
        (None, None) => Ok(None),
        (Some(p), Some(r)) => {
            // Decoded fields are not validated by serde: check them as KeyParams::new does.
            KeyParams::new(p.n, p.m).map_err(|e| StoreError::Corrupt {
                tree: "meta",
                key: "'key_params'".into(),
                msg: e.to_string(),
            })?;
            Ok(Some((p, r)))
        }
        (p, _) => Err(StoreError::Corrupt {
            tree: "meta",
            key: if p.is_some() { "'ranges'" } else { "'key_params'" }.into(),
            msg: "missing while its companion is present".into(),
        }),
    }
}

pub(crate) fn set_params(meta: &sled::Tree, p: KeyParams, r: &Ranges) -> Result<()> {
    let kp = codec::encode(&p, "key parameters")?;
    let rg = codec::encode(r, "key ranges")?;
    let mut batch = sled::Batch::default();
    batch.insert(KEY_PARAMS_KEY, kp);
    batch.insert(RANGES_KEY, rg);
    meta.apply_batch(batch).map_err(|e| StoreError::sled(e, "writing the key parameters"))
}
