//! `buyofu eval --choose`: the key setting and mode chosen on the teacher files alone.
//!
//! Every candidate of a [`Grid`] is scored by leave-one-teacher-out: for every ordered pair
//! (A, B) of distinct teacher files, A's names build the dictionary and B is searched with its
//! names as the ground truth, for each target; a candidate's score is the mean over pairs and
//! targets of (recall + precision) / 2. The best candidate wins, ties broken toward the simpler
//! one ([`rank`]). [`choose`] is given the teacher files only, never the database's: whatever
//! the real evaluation later searches takes no part in the choice.

use super::parallel::ordered_map;
use super::{mode_text, parse_mode, prepare, EvalError, Target};
use crate::pipeline::PipelineConfig;
use crate::search::Mode;
use crate::site::Site;
use serde::{Serialize, Serializer};
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The default grid, as the flags' text.
pub const DEFAULT_N: &str = "5,8,10,12";
pub const DEFAULT_M: &str = "5,7,9";
pub const DEFAULT_LEGS: &str = "right_foot,left_foot;right_foot,left_foot,right_shin,left_shin";
pub const DEFAULT_ARMS: &str = "hand;hand,forearm";
pub const DEFAULT_MODES: &str = "nearest,knn,knn:3";

/// Scores this close count as equal (then the simpler setting wins).
const SCORE_EPS: f64 = 1e-9;

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum GridError {
    #[error("--grid-{flag}: no alternatives")]
    Empty { flag: &'static str },
    #[error("--grid-{flag}: '{text}': {msg}")]
    Bad { flag: &'static str, text: String, msg: String },
    #[error("--grid-{flag}: '{text}' is listed twice")]
    Duplicate { flag: &'static str, text: String },
}

#[derive(Debug, thiserror::Error)]
pub enum ChooseError {
    #[error("--choose needs at least 2 distinct --teacher files (got {0})")]
    TooFewTeachers(usize),
    #[error("--choose needs at least one --part")]
    NoTargets,
    #[error(transparent)]
    Grid(#[from] GridError),
    #[error("grid setting {setting}: {msg}")]
    Key { setting: String, msg: String },
    #[error("teacher {teacher} searched by {database}: {source}")]
    Pair { teacher: String, database: String, source: Box<EvalError> },
}

/// The candidates: every combination of n, m, legs and arms (a key setting), each with every mode.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    pub n: Vec<usize>,
    pub m: Vec<u8>,
    /// Alternatives for the legs' sites.
    pub legs: Vec<Vec<Site>>,
    /// Alternatives for the arms: the right arm's sites and the left arm's.
    pub arms: Vec<(Vec<Site>, Vec<Site>)>,
    /// In order of preference on ties.
    pub modes: Vec<Mode>,
}

/// `text` split at `sep`, trimmed; empty or repeated items are errors.
fn items<'a>(flag: &'static str, text: &'a str, sep: char) -> Result<Vec<&'a str>, GridError> {
    let parts: Vec<&str> = text.split(sep).map(str::trim).collect();
    if parts.iter().all(|p| p.is_empty()) {
        return Err(GridError::Empty { flag });
    }
    for (i, p) in parts.iter().enumerate() {
        if p.is_empty() {
            return Err(GridError::Bad { flag, text: text.to_string(), msg: format!("empty item at {}", i + 1) });
        }
        if parts[..i].contains(p) {
            return Err(GridError::Duplicate { flag, text: p.to_string() });
        }
    }
    Ok(parts)
}

fn bad(flag: &'static str, text: &str, msg: impl Into<String>) -> GridError {
    GridError::Bad { flag, text: text.to_string(), msg: msg.into() }
}

/// Comma-separated sites, none twice.
fn sites(flag: &'static str, text: &str) -> Result<Vec<Site>, GridError> {
    items(flag, text, ',')?.into_iter().map(|s| s.parse::<Site>().map_err(|e| bad(flag, s, e.to_string()))).collect()
}

impl Grid {
    /// The grid from the flags' text: `n` and `m` comma-separated numbers; `legs` `;`-separated
    /// alternatives, each comma-separated sites; `arms` `;`-separated alternatives, each
    /// comma-separated arm segments (`hand`, `forearm`, `upper_arm`) meaning that segment of
    /// both arms; `modes` comma-separated modes ([`parse_mode`]).
    pub fn parse(n: &str, m: &str, legs: &str, arms: &str, modes: &str) -> Result<Grid, GridError> {
        let n = items("n", n, ',')?
            .into_iter()
            .map(|s| match s.parse::<usize>() {
                Ok(v) if v >= 1 => Ok(v),
                _ => Err(bad("n", s, "a number of sample points ≥ 1")),
            })
            .collect::<Result<_, _>>()?;
        let m = items("m", m, ',')?
            .into_iter()
            .map(|s| match s.parse::<u8>() {
                Ok(v) if v >= 2 => Ok(v),
                _ => Err(bad("m", s, "a number of levels, 2..=255")),
            })
            .collect::<Result<_, _>>()?;
        let legs = items("legs", legs, ';')?.into_iter().map(|alt| sites("legs", alt)).collect::<Result<_, _>>()?;
        let arms = items("arms", arms, ';')?
            .into_iter()
            .map(|alt| {
                let segs = items("arms", alt, ',')?;
                let side = |side: &str| -> Result<Vec<Site>, GridError> {
                    segs.iter()
                        .map(|&seg| match seg {
                            "hand" | "forearm" | "upper_arm" => {
                                Ok(format!("{side}_{seg}").parse::<Site>().expect("every arm segment is a site"))
                            }
                            _ => Err(bad("arms", seg, "not an arm segment (hand, forearm, upper_arm)")),
                        })
                        .collect()
                };
                Ok((side("right")?, side("left")?))
            })
            .collect::<Result<_, GridError>>()?;
        let mut parsed: Vec<Mode> = Vec::new();
        for s in items("mode", modes, ',')? {
            let mode = parse_mode(s).map_err(|e| bad("mode", s, e.to_string()))?;
            if parsed.contains(&mode) {
                return Err(GridError::Duplicate { flag: "mode", text: s.to_string() });
            }
            parsed.push(mode);
        }
        let modes = parsed;
        Ok(Grid { n, m, legs, arms, modes })
    }

    /// The default grid.
    pub fn default_grid() -> Grid {
        Grid::parse(DEFAULT_N, DEFAULT_M, DEFAULT_LEGS, DEFAULT_ARMS, DEFAULT_MODES).expect("the default grid parses")
    }

    /// Every key setting, in grid order (n, then m, then legs, then arms, as listed).
    pub fn keys(&self) -> Vec<KeySetting> {
        let mut out = Vec::new();
        for &n in &self.n {
            for &m in &self.m {
                for legs in &self.legs {
                    for (right_arm, left_arm) in &self.arms {
                        out.push(KeySetting {
                            n,
                            m,
                            legs: legs.clone(),
                            right_arm: right_arm.clone(),
                            left_arm: left_arm.clone(),
                        });
                    }
                }
            }
        }
        out
    }
}

/// What one import fixes: the key's sample points and levels and the sites of legs and arms.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct KeySetting {
    pub n: usize,
    pub m: u8,
    pub legs: Vec<Site>,
    pub right_arm: Vec<Site>,
    pub left_arm: Vec<Site>,
}

impl KeySetting {
    /// `base` with this key setting.
    pub fn apply(&self, base: &PipelineConfig) -> PipelineConfig {
        let mut cfg = PipelineConfig { n: self.n, m: self.m, ..base.clone() };
        cfg.sites.legs = self.legs.clone();
        cfg.sites.right_arm = self.right_arm.clone();
        cfg.sites.left_arm = self.left_arm.clone();
        cfg
    }

    /// Sites of legs and arms together.
    pub fn site_count(&self) -> usize {
        self.legs.len() + self.right_arm.len() + self.left_arm.len()
    }
}

impl std::fmt::Display for KeySetting {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let list = |s: &[Site]| s.iter().map(|s| s.name()).collect::<Vec<_>>().join(",");
        write!(
            f,
            "n={} m={} legs={} right_arm={} left_arm={}",
            self.n,
            self.m,
            list(&self.legs),
            list(&self.right_arm),
            list(&self.left_arm)
        )
    }
}

fn serialize_mode<S: Serializer>(mode: &Mode, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(&mode_text(*mode))
}

/// One candidate and its score.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scored {
    #[serde(flatten)]
    pub key: KeySetting,
    #[serde(serialize_with = "serialize_mode")]
    pub mode: Mode,
    /// Mean over pairs and targets of (recall + precision) / 2.
    pub score: f64,
    /// Position of the mode in the grid's modes (earlier wins ties).
    #[serde(skip)]
    pub mode_rank: usize,
    /// Position of the key setting in [`Grid::keys`] (the last tie-break).
    #[serde(skip)]
    pub key_rank: usize,
}

impl std::fmt::Display for Scored {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} mode={}", self.key, mode_text(self.mode))
    }
}

/// Sorts candidates best first: higher score (scores within 1e-9 are equal), then smaller n,
/// smaller m, fewer sites, the mode listed first, the key setting listed first. The order is
/// total and depends on nothing else, so the choice is reproducible.
pub fn rank(sweep: &mut [Scored]) {
    let quantum = |s: f64| (s / SCORE_EPS).round() as i64;
    sweep.sort_by(|a, b| {
        quantum(b.score)
            .cmp(&quantum(a.score))
            .then(a.key.n.cmp(&b.key.n))
            .then(a.key.m.cmp(&b.key.m))
            .then(a.key.site_count().cmp(&b.key.site_count()))
            .then(a.mode_rank.cmp(&b.mode_rank))
            .then(a.key_rank.cmp(&b.key_rank))
    });
}

/// Where the sweep is: `done` of `total` key settings scored after `elapsed`, the last `key`.
pub struct Progress<'a> {
    pub done: usize,
    pub total: usize,
    pub key: &'a KeySetting,
    pub elapsed: Duration,
}

/// The sweep's result.
#[derive(Clone, Debug)]
pub struct Choice {
    /// Every candidate, best first ([`rank`]); the first is the choice.
    pub sweep: Vec<Scored>,
    /// The ordered teacher pairs each candidate was scored on.
    pub pairs: usize,
}

impl Choice {
    pub fn chosen(&self) -> &Scored {
        &self.sweep[0]
    }
}

/// Scores every candidate of `grid` by leave-one-teacher-out over `teachers` for `targets`
/// (one import per key setting and ordered pair, every mode scored on it) and ranks them.
/// Takes no database: the files the real evaluation searches cannot influence the choice.
pub fn choose(
    teachers: &[PathBuf],
    targets: &[Target],
    grid: &Grid,
    base: &PipelineConfig,
    threshold: f64,
    mut progress: impl FnMut(Progress<'_>),
) -> Result<Choice, ChooseError> {
    let mut distinct: Vec<&PathBuf> = Vec::new();
    for t in teachers {
        if !distinct.contains(&t) {
            distinct.push(t);
        }
    }
    if distinct.len() < 2 {
        return Err(ChooseError::TooFewTeachers(distinct.len()));
    }
    if targets.is_empty() {
        return Err(ChooseError::NoTargets);
    }
    let keys = grid.keys();
    // Every key must make a valid configuration before the first (slow) import.
    for k in &keys {
        k.apply(base).key_params().map_err(|e| ChooseError::Key { setting: k.to_string(), msg: e.to_string() })?;
    }
    let pairs: Vec<(&PathBuf, &PathBuf)> =
        distinct.iter().flat_map(|&a| distinct.iter().filter(move |&&b| b != a).map(move |&b| (a, b))).collect();
    let start = Instant::now();
    // Each key setting's mean score per mode, the settings side by side.
    let score = |key: &KeySetting| -> Result<Vec<f64>, ChooseError> {
        let cfg = key.apply(base);
        let mut sums = vec![0.0; grid.modes.len()];
        for &(a, b) in &pairs {
            let pair_err = |source| ChooseError::Pair {
                teacher: a.display().to_string(),
                database: b.display().to_string(),
                source: Box::new(source),
            };
            let prepared =
                prepare(std::slice::from_ref(a), std::slice::from_ref(b), &cfg, threshold).map_err(pair_err)?;
            for (sum, &mode) in sums.iter_mut().zip(&grid.modes) {
                for &target in targets {
                    let r = prepared.score(target, mode).map_err(pair_err)?;
                    *sum += (r.recall + r.precision) / 2.0;
                }
            }
        }
        let count = (pairs.len() * targets.len()) as f64;
        Ok(sums.into_iter().map(|s| s / count).collect())
    };
    let scores = ordered_map(&keys, score, |key_rank, _| {
        let key = &keys[key_rank];
        progress(Progress { done: key_rank + 1, total: keys.len(), key, elapsed: start.elapsed() })
    });
    let mut sweep = Vec::with_capacity(keys.len() * grid.modes.len());
    for (key_rank, (key, scores)) in keys.iter().zip(scores).enumerate() {
        for (mode_rank, (&mode, score)) in grid.modes.iter().zip(scores?).enumerate() {
            sweep.push(Scored { key: key.clone(), mode, score, mode_rank, key_rank });
        }
    }
    rank(&mut sweep);
    Ok(Choice { sweep, pairs: pairs.len() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(n: usize, m: u8, legs: &[Site], arm: usize) -> KeySetting {
        let (r, l) = ([Site::RightHand, Site::RightForearm], [Site::LeftHand, Site::LeftForearm]);
        KeySetting { n, m, legs: legs.to_vec(), right_arm: r[..arm].to_vec(), left_arm: l[..arm].to_vec() }
    }

    fn scored(key: KeySetting, mode: Mode, mode_rank: usize, key_rank: usize, score: f64) -> Scored {
        Scored { key, mode, score, mode_rank, key_rank }
    }

    const FEET: &[Site] = &[Site::RightFoot, Site::LeftFoot];
    const FEET_SHINS: &[Site] = &[Site::RightFoot, Site::LeftFoot, Site::RightShin, Site::LeftShin];

    #[test]
    fn the_default_grid_parses() {
        let g = Grid::default_grid();
        assert_eq!(g.n, vec![5, 8, 10, 12]);
        assert_eq!(g.m, vec![5, 7, 9]);
        assert_eq!(g.legs, vec![FEET.to_vec(), FEET_SHINS.to_vec()]);
        assert_eq!(
            g.arms,
            vec![
                (vec![Site::RightHand], vec![Site::LeftHand]),
                (vec![Site::RightHand, Site::RightForearm], vec![Site::LeftHand, Site::LeftForearm]),
            ]
        );
        assert_eq!(g.modes, vec![Mode::Nearest { reject: f32::INFINITY }, Mode::Knn(1), Mode::Knn(3)]);
        let keys = g.keys();
        assert_eq!(keys.len(), 4 * 3 * 2 * 2);
        assert_eq!(keys[0], key(5, 5, FEET, 1));
        assert_eq!(keys[1], key(5, 5, FEET, 2));
        assert_eq!(keys[2], key(5, 5, FEET_SHINS, 1));
        assert_eq!(keys[47], key(12, 9, FEET_SHINS, 2));
    }

    #[test]
    fn grid_text_is_trimmed_and_ranked_reads_as_r() {
        let g = Grid::parse(" 8 ", "9", "right_foot", " hand , forearm ", "ranked, knn:5").unwrap();
        assert_eq!(g.n, vec![8]);
        assert_eq!(g.legs, vec![vec![Site::RightFoot]]);
        assert_eq!(g.arms, vec![(vec![Site::RightHand, Site::RightForearm], vec![Site::LeftHand, Site::LeftForearm])]);
        assert_eq!(g.modes, vec![Mode::Ranked(0), Mode::Knn(5)]);
        assert_eq!(mode_text(g.modes[0]), "ranked");
    }

    #[test]
    fn bad_grid_text_is_an_error() {
        let ok = |n, m, legs, arms, modes| Grid::parse(n, m, legs, arms, modes);
        assert_eq!(ok("", "5", "right_foot", "hand", "knn"), Err(GridError::Empty { flag: "n" }));
        assert!(matches!(ok("5,,8", "5", "right_foot", "hand", "knn"), Err(GridError::Bad { flag: "n", .. })));
        assert!(matches!(ok("0", "5", "right_foot", "hand", "knn"), Err(GridError::Bad { flag: "n", .. })));
        assert!(matches!(ok("5", "1", "right_foot", "hand", "knn"), Err(GridError::Bad { flag: "m", .. })));
        assert!(matches!(ok("5", "300", "right_foot", "hand", "knn"), Err(GridError::Bad { flag: "m", .. })));
        assert_eq!(
            ok("5,8,5", "5", "right_foot", "hand", "knn"),
            Err(GridError::Duplicate { flag: "n", text: "5".into() })
        );
        assert!(matches!(ok("5", "5", "right_foot;", "hand", "knn"), Err(GridError::Bad { flag: "legs", .. })));
        assert!(matches!(ok("5", "5", "right_toe", "hand", "knn"), Err(GridError::Bad { flag: "legs", .. })));
        assert_eq!(
            ok("5", "5", "right_foot,right_foot", "hand", "knn"),
            Err(GridError::Duplicate { flag: "legs", text: "right_foot".into() })
        );
        assert!(matches!(ok("5", "5", "right_foot", "hand;foot", "knn"), Err(GridError::Bad { flag: "arms", .. })));
        assert!(matches!(ok("5", "5", "right_foot", "right_hand", "knn"), Err(GridError::Bad { flag: "arms", .. })));
        assert!(matches!(ok("5", "5", "right_foot", "hand", "knn:0"), Err(GridError::Bad { flag: "mode", .. })));
        assert_eq!(
            ok("5", "5", "right_foot", "hand", "knn,knn:1"),
            Err(GridError::Duplicate { flag: "mode", text: "knn:1".into() }),
            "the same mode spelled twice"
        );
    }

    #[test]
    fn the_best_score_wins() {
        let mut s = vec![
            scored(key(5, 5, FEET, 1), Mode::Knn(1), 0, 0, 0.80),
            scored(key(12, 9, FEET_SHINS, 2), Mode::Knn(3), 1, 5, 0.91),
            scored(key(8, 9, FEET, 2), Mode::Knn(1), 0, 3, 0.90),
        ];
        rank(&mut s);
        assert_eq!(s.iter().map(|s| s.score).collect::<Vec<_>>(), vec![0.91, 0.90, 0.80]);
    }

    #[test]
    fn ties_go_to_smaller_n_then_m_then_fewer_sites_then_mode_order_then_grid_order() {
        let nearest = Mode::Nearest { reject: f32::INFINITY };
        let cands = vec![
            scored(key(8, 5, FEET, 1), Mode::Knn(1), 1, 0, 0.9),
            scored(key(5, 9, FEET, 1), Mode::Knn(1), 1, 1, 0.9),
            scored(key(5, 7, FEET_SHINS, 2), Mode::Knn(3), 2, 2, 0.9),
            scored(key(5, 7, FEET, 1), Mode::Knn(3), 2, 3, 0.9),
            scored(key(5, 7, FEET, 1), nearest, 0, 3, 0.9 + 1e-12),
            // 4 sites each: feet and shins with hands, or feet with hand and forearm.
            scored(key(5, 7, FEET_SHINS, 1), Mode::Knn(1), 1, 5, 0.9),
            scored(key(5, 7, FEET, 2), Mode::Knn(1), 1, 4, 0.9),
            scored(key(5, 5, FEET, 1), Mode::Knn(1), 1, 6, 0.5),
        ];
        let order = [4, 3, 6, 5, 2, 1, 0, 7];
        let mut s = cands.clone();
        rank(&mut s);
        assert_eq!(s, order.iter().map(|&i| cands[i].clone()).collect::<Vec<_>>());
        // The same whatever order the candidates come in.
        let mut r = cands.clone();
        r.reverse();
        rank(&mut r);
        assert_eq!(r, s);
        assert_eq!(
            s[0].to_string(),
            "n=5 m=7 legs=right_foot,left_foot right_arm=right_hand left_arm=left_hand mode=nearest"
        );
    }

    #[test]
    fn choose_needs_two_distinct_teachers() {
        let g = Grid::parse("5", "5", "right_foot", "hand", "knn").unwrap();
        let cfg = PipelineConfig::default();
        let t = PathBuf::from("/nonexistent/t.tsv");
        let err = choose(&[t.clone(), t], &[Target::Body], &g, &cfg, 0.5, |_| {}).unwrap_err();
        assert!(matches!(err, ChooseError::TooFewTeachers(1)), "{err}");
    }
}
