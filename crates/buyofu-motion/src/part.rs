//! The five body parts of the method and their representative sites.

use crate::site::Site;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A body part: each gets its own basic motions and keys.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Part {
    Head,
    RightArm,
    LeftArm,
    Trunk,
    Legs,
}

impl Part {
    pub const ALL: [Part; 5] = [Part::Head, Part::RightArm, Part::LeftArm, Part::Trunk, Part::Legs];

    pub fn name(self) -> &'static str {
        match self {
            Part::Head => "head",
            Part::RightArm => "right_arm",
            Part::LeftArm => "left_arm",
            Part::Trunk => "trunk",
            Part::Legs => "legs",
        }
    }

    /// Position in [`Part::ALL`] (a dense index for per-part arrays).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The default representative sites (DESIGN.md, Conventions: Sensors).
    pub fn default_sites(self) -> &'static [Site] {
        match self {
            Part::Head => &[Site::Head],
            Part::RightArm => &[Site::RightHand],
            Part::LeftArm => &[Site::LeftHand],
            Part::Trunk => &[Site::Chest],
            Part::Legs => &[Site::RightFoot],
        }
    }
}

impl fmt::Display for Part {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("unknown part '{0}' (head, right_arm, left_arm, trunk, legs)")]
pub struct UnknownPart(pub String);

impl FromStr for Part {
    type Err = UnknownPart;
    fn from_str(s: &str) -> Result<Part, UnknownPart> {
        Part::ALL.iter().copied().find(|p| p.name() == s).ok_or_else(|| UnknownPart(s.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_index() {
        for (i, p) in Part::ALL.iter().enumerate() {
            assert_eq!(p.name().parse::<Part>().unwrap(), *p);
            assert_eq!(p.index(), i);
        }
        assert!("arms".parse::<Part>().is_err());
    }
}
