//! A key generated from a name: per element a level, or `-` for "no feature here".
//!
//! Stored keys ([`Key`]) always have a level at every element; a pattern is what a search
//! compares them with, ignoring its `-` elements.

use crate::key::{Key, KeyParams};
use serde::{Deserialize, Serialize};
use std::fmt;

/// A generated key: `None` is `-`.
#[derive(Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Pattern(Box<[Option<u8>]>);

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("pattern '{text}': {msg}")]
pub struct PatternError {
    pub text: String,
    pub msg: String,
}

impl Pattern {
    pub fn new(levels: Vec<Option<u8>>) -> Pattern {
        Pattern(levels.into_boxed_slice())
    }

    /// Every element defined: the pattern of a stored key (search by example).
    pub fn of_key(k: &Key) -> Pattern {
        Pattern(k.levels().iter().map(|&l| Some(l)).collect())
    }

    /// Parses letters and `-`, each letter below `m`, length a multiple of `6n`.
    pub fn parse(s: &str, p: KeyParams) -> Result<Pattern, PatternError> {
        let err = |msg: String| PatternError { text: s.to_string(), msg };
        if s.is_empty() || s.len() % p.per_site() != 0 {
            return Err(err(format!("length {} is not a multiple of 6n = {}", s.len(), p.per_site())));
        }
        s.bytes()
            .map(|c| match c {
                b'-' => Ok(None),
                b'A'..=b'Z' if c - b'A' < p.m => Ok(Some(c - b'A')),
                _ => Err(err(format!(
                    "'{}' is neither '-' nor a level letter A–{}",
                    c as char,
                    (b'A' + p.m - 1) as char
                ))),
            })
            .collect::<Result<Vec<_>, _>>()
            .map(Pattern::new)
    }

    pub fn levels(&self) -> &[Option<u8>] {
        &self.0
    }

    pub fn len(&self) -> usize {
        self.0.len()
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Elements that carry a feature.
    pub fn defined(&self) -> usize {
        self.0.iter().filter(|l| l.is_some()).count()
    }

    /// True when every element is `-` (the name says nothing this part can match).
    pub fn is_blank(&self) -> bool {
        self.defined() == 0
    }
}

impl fmt::Display for Pattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for l in self.0.iter() {
            fmt::Write::write_char(f, l.map_or('-', |l| (b'A' + l) as char))?;
        }
        Ok(())
    }
}

impl fmt::Debug for Pattern {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Pattern({self})")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trip_and_blank() {
        let p = KeyParams::default();
        let s = "DD-EEBCCCCBCCDDDEEEDCBCDDCC---";
        let pat = Pattern::parse(s, p).unwrap();
        assert_eq!(pat.to_string(), s);
        assert_eq!(pat.defined(), 26);
        assert!(Pattern::parse(&"-".repeat(30), p).unwrap().is_blank());
        assert!(Pattern::parse("DDF", p).is_err());
        assert!(Pattern::parse(&"F".repeat(30), p).is_err());
        let k: Key = "ABCDEABCDEABCDEABCDEABCDEABCDE".parse().unwrap();
        assert_eq!(Pattern::of_key(&k).to_string(), k.to_string());
    }
}
