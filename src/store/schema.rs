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
/// there, frame blocks of layout version 1 ([`super::frames`]). Version 2: take records
/// carry their site map ([`super::TakeRecord::sites`]); a version 1 database is upgraded in
/// place when opened ([`upgrade`]).
pub const SCHEMA_VERSION: u32 = 2;

pub(crate) const SCHEMA_KEY: &[u8] = b"schema_version";
pub(crate) const NEXT_TAKE_KEY: &[u8] = b"next_take_id";
pub(crate) const NEXT_MOTION_KEY: &[u8] = b"next_motion_id";
const KEY_PARAMS_KEY: &[u8] = b"key_params";
const RANGES_KEY: &[u8] = b"ranges";

/// Checks (or, for a new database, writes) the schema version, upgrading an older one.
/// `has_data` tells whether any record tree holds data: data without a version is not a
/// buyofu database of any version.
pub(crate) fn check(dir: &Path, meta: &sled::Tree, takes: &sled::Tree, has_data: bool) -> Result<()> {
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
    if found == 1 {
        upgrade(meta, takes)?;
    }
    Ok(())
}

/// Version 1 → 2: every take record rewritten with the default site map, and the version,
/// in one sled transaction over both trees (a crash leaves version 1 whole, and the next
/// open upgrades again).
fn upgrade(meta: &sled::Tree, takes: &sled::Tree) -> Result<()> {
    use super::take::TakeRecordV1;
    use sled::Transactional;
    let mut new = Vec::new();
    for kv in takes.iter() {
        let (k, v) = kv.map_err(|e| StoreError::sled(e, "reading takes for the schema upgrade"))?;
        let old: TakeRecordV1 = codec::decode("takes", &k, &v)?;
        new.push((k, codec::encode(&old.upgrade(), "an upgraded take record")?));
    }
    (meta, takes)
        .transaction(|(m, t)| {
            for (k, v) in &new {
                t.insert(k, v.as_slice())?;
            }
            m.insert(SCHEMA_KEY, &SCHEMA_VERSION.to_le_bytes())?;
            Ok(())
        })
        .map_err(|e: sled::transaction::TransactionError<()>| match e {
            sled::transaction::TransactionError::Storage(e) => StoreError::sled(e, "upgrading the schema"),
            sled::transaction::TransactionError::Abort(()) => unreachable!("the upgrade never aborts"),
        })?;
    meta.flush().map_err(|e| StoreError::sled(e, "flushing the schema upgrade"))?;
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
