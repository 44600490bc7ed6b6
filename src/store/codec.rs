//! Record encoding (postcard) with errors that name the tree and key, and the
//! read-modify-write loop that updates a record without losing a concurrent update.

use super::error::{Result, StoreError};
use serde::de::DeserializeOwned;
use serde::Serialize;
use std::fmt::Write;

/// A key for messages: 8-byte keys as a number, 16-byte keys as `a/b`, text as text,
/// anything else as hex.
pub(crate) fn describe_key(key: &[u8]) -> String {
    let num = |b: &[u8]| <[u8; 8]>::try_from(b).map(u64::from_be_bytes).ok();
    match key.len() {
        8 => num(key).map(|n| n.to_string()),
        16 => num(&key[..8]).zip(num(&key[8..])).map(|(a, b)| format!("{a}/{b}")),
        _ => None,
    }
    .or_else(|| {
        std::str::from_utf8(key)
            .ok()
            .filter(|s| !s.is_empty() && s.bytes().all(|c| c.is_ascii_graphic()))
            .map(|s| format!("'{s}'"))
    })
    .unwrap_or_else(|| {
        key.iter().fold(String::from("0x"), |mut s, b| {
            let _ = write!(s, "{b:02x}");
            s
        })
    })
}

/// A key shown through [`describe_key`] only when formatted (messages built lazily).
pub(crate) struct KeyDesc<'a>(pub &'a [u8]);

impl std::fmt::Display for KeyDesc<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&describe_key(self.0))
    }
}

pub(crate) fn encode<T: Serialize>(value: &T, what: impl std::fmt::Display) -> Result<Vec<u8>> {
    postcard::to_stdvec(value).map_err(|e| StoreError::Encode { what: what.to_string(), msg: e.to_string() })
}

/// Decodes a whole value: trailing bytes are corruption too.
pub(crate) fn decode<T: DeserializeOwned>(tree: &'static str, key: &[u8], bytes: &[u8]) -> Result<T> {
    let corrupt = |msg: String| StoreError::Corrupt { tree, key: describe_key(key), msg };
    let (value, rest) = postcard::take_from_bytes(bytes).map_err(|e| corrupt(e.to_string()))?;
    if !rest.is_empty() {
        return Err(corrupt(format!("{} trailing bytes", rest.len())));
    }
    Ok(value)
}

/// Reads and decodes one record.
pub(crate) fn get<T: DeserializeOwned>(tree: &sled::Tree, name: &'static str, key: &[u8]) -> Result<Option<T>> {
    let v = tree.get(key).map_err(|e| StoreError::sled(e, format_args!("reading {name} {}", describe_key(key))))?;
    v.map(|v| decode(name, key, &v)).transpose()
}

/// Writes one record.
pub(crate) fn put<T: Serialize>(tree: &sled::Tree, name: &'static str, key: &[u8], value: &T) -> Result<()> {
    let bytes = encode(value, format_args!("{name} {}", KeyDesc(key)))?;
    tree.insert(key, bytes).map_err(|e| StoreError::sled(e, format_args!("writing {name} {}", describe_key(key))))?;
    Ok(())
}

/// Read-modify-write of one record by compare-and-swap, retried when another thread changed
/// it meanwhile. `None` when the record does not exist; `f` may refuse with an error.
pub(crate) fn update<T: Serialize + DeserializeOwned>(
    tree: &sled::Tree,
    name: &'static str,
    key: &[u8],
    mut f: impl FnMut(&mut T) -> Result<()>,
) -> Result<Option<T>> {
    let doing = |what: &str| format!("{what} {name} {}", KeyDesc(key));
    loop {
        let Some(old) = tree.get(key).map_err(|e| StoreError::sled(e, doing("reading")))? else {
            return Ok(None);
        };
        let mut rec: T = decode(name, key, &old)?;
        f(&mut rec)?;
        let new = encode(&rec, format_args!("{name} {}", KeyDesc(key)))?;
        match tree.compare_and_swap(key, Some(&old), Some(new)).map_err(|e| StoreError::sled(e, doing("updating")))? {
            Ok(()) => return Ok(Some(rec)),
            Err(_) => continue,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_described_readably() {
        assert_eq!(describe_key(&7u64.to_be_bytes()), "7");
        let mut k = 3u64.to_be_bytes().to_vec();
        k.extend_from_slice(&90u64.to_be_bytes());
        assert_eq!(describe_key(&k), "3/90");
        assert_eq!(describe_key(b"schema_version"), "'schema_version'");
        assert_eq!(describe_key(&[1, 2, 0xff]), "0x0102ff");
    }

    #[test]
    fn trailing_bytes_are_corruption() {
        let mut b = encode(&5u32, "x").unwrap();
        assert_eq!(decode::<u32>("t", b"k", &b).unwrap(), 5);
        b.push(0);
        let e = decode::<u32>("t", b"k", &b).unwrap_err().to_string();
        assert!(e.contains("tree 't'") && e.contains("'k'"), "{e}");
    }
}
