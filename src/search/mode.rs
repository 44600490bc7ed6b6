//! How a generated key is compared with stored keys: [`Mode`] and its text form.

use std::fmt;
use std::str::FromStr;

/// A matching rule. In every mode only the pattern's defined elements (not `-`) count, and the
/// distance between two levels is their absolute difference — circular on angle elements (with
/// `m = 5`, levels 0 and 4 are 1 apart), linear on positions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Mode {
    /// The paper's rule: equal at every defined element. Text `exact`.
    Exact,
    /// Every defined element within `k` levels. Text `within:K`.
    Within(u8),
    /// The `k` motions of smallest mean level difference over the defined elements, ties broken
    /// by motion id. Text `ranked:K` (K ≥ 1).
    Ranked(usize),
    /// A motion is retrieved for name X when, among the patterns of every name the caller gives,
    /// none is strictly nearer to the motion than X's (ties retrieve for each tied name) and X's
    /// mean distance is at most `reject`. Text `nearest` (no rejection: `reject` = ∞) or
    /// `nearest:R`.
    Nearest { reject: f32 },
    /// A motion is retrieved for name X when X has the most votes among the `k` teacher motions
    /// nearest to it (every teacher tied with the k-th votes too; a tie in votes goes to the
    /// tied name with the nearest teacher). Needs the teacher motions: see [`super::knn`]. Text `knn` (k = 1) or
    /// `knn:K` (K ≥ 1).
    Knn(usize),
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("search mode '{text}': {msg} (modes: exact, within:K, ranked:K, nearest, nearest:R, knn, knn:K)")]
pub struct ModeError {
    pub text: String,
    pub msg: String,
}

impl fmt::Display for Mode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Mode::Exact => f.write_str("exact"),
            Mode::Within(k) => write!(f, "within:{k}"),
            Mode::Ranked(k) => write!(f, "ranked:{k}"),
            Mode::Nearest { reject } if reject.is_infinite() => f.write_str("nearest"),
            Mode::Nearest { reject } => write!(f, "nearest:{reject}"),
            Mode::Knn(1) => f.write_str("knn"),
            Mode::Knn(k) => write!(f, "knn:{k}"),
        }
    }
}

impl FromStr for Mode {
    type Err = ModeError;

    fn from_str(s: &str) -> Result<Mode, ModeError> {
        let err = |msg: &str| ModeError { text: s.to_string(), msg: msg.to_string() };
        let (name, arg) = match s.split_once(':') {
            Some((n, a)) => (n, Some(a)),
            None => (s, None),
        };
        match (name, arg) {
            ("exact", None) => Ok(Mode::Exact),
            ("within", Some(a)) => {
                a.parse::<u8>().map(Mode::Within).map_err(|_| err("K must be a whole number of levels, 0..=255"))
            }
            ("ranked", Some(a)) => match a.parse::<usize>() {
                Ok(0) => Err(err("ranked:K needs K ≥ 1")),
                Ok(k) => Ok(Mode::Ranked(k)),
                Err(_) => Err(err("K must be a whole number of motions")),
            },
            ("nearest", None) => Ok(Mode::Nearest { reject: f32::INFINITY }),
            ("nearest", Some(a)) => match a.parse::<f32>() {
                Ok(r) if r >= 0.0 => Ok(Mode::Nearest { reject: r }),
                _ => Err(err("R must be a distance in levels, ≥ 0")),
            },
            ("knn", None) => Ok(Mode::Knn(1)),
            ("knn", Some(a)) => match a.parse::<usize>() {
                Ok(0) => Err(err("knn:K needs K ≥ 1")),
                Ok(k) => Ok(Mode::Knn(k)),
                Err(_) => Err(err("K must be a whole number of teacher motions")),
            },
            ("exact", Some(_)) => Err(err("exact takes no argument")),
            ("within" | "ranked", None) => Err(err("needs a number after ':'")),
            _ => Err(err("unknown mode")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_round_trips() {
        for m in [
            Mode::Exact,
            Mode::Within(0),
            Mode::Within(2),
            Mode::Ranked(10),
            Mode::Nearest { reject: f32::INFINITY },
            Mode::Nearest { reject: 1.5 },
            Mode::Nearest { reject: 0.0 },
            Mode::Knn(1),
            Mode::Knn(5),
        ] {
            assert_eq!(m.to_string().parse::<Mode>().unwrap(), m, "{m}");
        }
        assert_eq!("nearest".parse::<Mode>().unwrap().to_string(), "nearest");
        assert_eq!("within:1".parse::<Mode>().unwrap(), Mode::Within(1));
        assert_eq!("nearest:0.8".parse::<Mode>().unwrap(), Mode::Nearest { reject: 0.8 });
        assert_eq!("knn".parse::<Mode>().unwrap(), Mode::Knn(1));
        assert_eq!("knn:1".parse::<Mode>().unwrap().to_string(), "knn");
        assert_eq!("knn:3".parse::<Mode>().unwrap(), Mode::Knn(3));
    }

    #[test]
    fn bad_text_is_refused_clearly() {
        for bad in [
            "",
            "Exact",
            "exact:1",
            "within",
            "within:",
            "within:-1",
            "within:x",
            "ranked:0",
            "ranked",
            "nearest:-1",
            "knn:0",
            "knn:x",
            "knn:-2",
        ] {
            let e = bad.parse::<Mode>().unwrap_err();
            assert!(e.to_string().contains("modes: exact"), "{bad}: {e}");
        }
        assert!("ranked:0".parse::<Mode>().unwrap_err().msg.contains("K ≥ 1"));
        assert!("nearest:NaN".parse::<Mode>().is_err());
        assert!("knn:0".parse::<Mode>().unwrap_err().msg.contains("K ≥ 1"));
    }
}
