//! Motion names: method step 6 — `Start Posture > End Posture`, each posture a list of
//! *motion words* (`SeikenChudanTsuki > ChudanYokoUke`: seiken, chudan, tsuki > chudan,
//! yoko, uke). A name without `>` is both postures (the paper: where no end posture fits,
//! the name itself serves as the end posture).
//!
//! Splitting a posture into words ([`split_words`]):
//! - separators: whitespace, `_`, `-`, other ASCII punctuation, control characters, and
//!   common Unicode punctuation (the General Punctuation block — dashes, quotes, … —, `、`,
//!   `。`, `・`, full-width ASCII punctuation);
//! - a run of digits (`char::is_numeric`) is a word of its own (`Front1Reps` → front 1 reps);
//! - CamelCase: a word starts at an uppercase letter that follows a non-uppercase one
//!   (`SeikenChudan` → seiken chudan), and at the last uppercase letter of an uppercase run
//!   that a lowercase letter follows (`kickLFront` → kick l front; `MAE GERI` → mae geri);
//!   so two one-letter capitals in a row stay one word (`LRFront` → lr front) unless the
//!   vocabulary splits them;
//! - words are compared case-insensitively: every word is lowercased (char by char);
//! - with a [`Vocabulary`], a run of letters that is not a known word is split into known
//!   words where it can be: dynamic programming for the fewest words; among splits with as
//!   few words, the one whose first word is longest (then the next, and so on). A run that
//!   cannot be split wholly into known words stays as it is (`seikenchudantsuki` →
//!   seiken chudan tsuki once seiken, chudan and tsuki are known).
//!
//! Every character of the input is either a separator or part of exactly one word, in order
//! (lowercased): splitting never loses letters.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

/// A motion word: non-empty, lowercase (compared case-insensitively).
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Word(String);

impl Word {
    /// A word from text: lowercased; `None` when empty. No splitting is done (use
    /// [`split_words`] for text that may hold several words).
    pub fn new(text: &str) -> Option<Word> {
        if text.is_empty() {
            None
        } else {
            Some(Word(lower(text)))
        }
    }

    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl fmt::Display for Word {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl fmt::Debug for Word {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Word({})", self.0)
    }
}

impl AsRef<str> for Word {
    fn as_ref(&self) -> &str {
        &self.0
    }
}

/// One posture: its motion words in order (repeats kept as written; the dictionary counts
/// a word once per posture).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Posture {
    pub words: Vec<Word>,
}

impl Posture {
    /// The words, each once, in order of first appearance.
    pub fn distinct_words(&self) -> Vec<&Word> {
        let mut out: Vec<&Word> = Vec::with_capacity(self.words.len());
        for w in &self.words {
            if !out.contains(&w) {
                out.push(w);
            }
        }
        out
    }
}

impl fmt::Display for Posture {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, w) in self.words.iter().enumerate() {
            if i > 0 {
                f.write_str(" ")?;
            }
            f.write_str(w.as_str())?;
        }
        Ok(())
    }
}

/// A basic motion name: start and end posture (the same posture when the name has no `>`).
#[derive(Clone, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct Name {
    pub start: Posture,
    pub end: Posture,
}

/// Which posture of a name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Which {
    Start,
    End,
}

impl fmt::Display for Which {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Which::Start => "start",
            Which::End => "end",
        })
    }
}

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum NameError {
    #[error("the name is empty: a motion name is `Start Posture > End Posture`, or a single posture")]
    Empty,
    #[error("'{name}' has no motion words (letters or digits)")]
    NoWords { name: String },
    #[error(
        "the {which} posture of '{name}' has no motion words: a motion name is `Start Posture > End Posture` \
         with words on both sides of '>' (or a single posture without '>')"
    )]
    EmptyPosture { name: String, which: Which },
    #[error(
        "'{name}' has {count} postures ({separators} '>'): a motion name is `Start Posture > End Posture`, \
         with at most one '>'",
        separators = count - 1
    )]
    TooManyPostures { name: String, count: usize },
}

impl Name {
    /// The canonical text of a stored name (how motions of one name are grouped, whatever
    /// its spelling); text that does not parse as a name stands as written.
    pub fn canonical(text: &str) -> String {
        Name::parse(text, None).map(|n| n.to_string()).unwrap_or_else(|_| text.to_string())
    }

    /// Parses `Start Posture > End Posture` (or one posture, which is then both). Words are
    /// split as the module documentation says; with a vocabulary, unknown letter runs are
    /// split into known words where they can be.
    pub fn parse(text: &str, vocabulary: Option<&Vocabulary>) -> Result<Name, NameError> {
        if text.trim().is_empty() {
            return Err(NameError::Empty);
        }
        let postures: Vec<&str> = text.split(is_posture_separator).collect();
        match postures.as_slice() {
            [one] => {
                let words = split_words(one, vocabulary);
                if words.is_empty() {
                    return Err(NameError::NoWords { name: text.to_string() });
                }
                let p = Posture { words };
                Ok(Name { start: p.clone(), end: p })
            }
            [start, end] => {
                let posture = |t: &str, which| {
                    let words = split_words(t, vocabulary);
                    if words.is_empty() {
                        Err(NameError::EmptyPosture { name: text.to_string(), which })
                    } else {
                        Ok(Posture { words })
                    }
                };
                Ok(Name { start: posture(start, Which::Start)?, end: posture(end, Which::End)? })
            }
            many => Err(NameError::TooManyPostures { name: text.to_string(), count: many.len() }),
        }
    }

    /// Whether the name was written as one posture (start and end the same).
    pub fn is_single_posture(&self) -> bool {
        self.start == self.end
    }

    /// The postures: start, then end.
    pub fn postures(&self) -> [&Posture; 2] {
        [&self.start, &self.end]
    }

    /// Every word of the name, each once, start posture's first.
    pub fn distinct_words(&self) -> Vec<&Word> {
        let mut out = self.start.distinct_words();
        for w in self.end.distinct_words() {
            if !out.contains(&w) {
                out.push(w);
            }
        }
        out
    }
}

/// The canonical text: lowercase words separated by spaces, ` > ` between the postures, one
/// posture only when start and end are the same. Parsing it gives the same name back.
impl fmt::Display for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_single_posture() {
            write!(f, "{}", self.start)
        } else {
            write!(f, "{} > {}", self.start, self.end)
        }
    }
}

impl std::str::FromStr for Name {
    type Err = NameError;
    /// [`Name::parse`] without a vocabulary.
    fn from_str(s: &str) -> Result<Name, NameError> {
        Name::parse(s, None)
    }
}

fn is_posture_separator(c: char) -> bool {
    c == '>' || c == '＞'
}

/// Characters between words.
fn is_separator(c: char) -> bool {
    c.is_whitespace()
        || c.is_control()
        || c.is_ascii_punctuation()
        || ('\u{2000}'..='\u{206F}').contains(&c)
        || matches!(c, '\u{3001}' | '\u{3002}' | '\u{30FB}')
        || matches!(c, '\u{FF01}'..='\u{FF0F}' | '\u{FF1A}'..='\u{FF20}' | '\u{FF3B}'..='\u{FF40}' | '\u{FF5B}'..='\u{FF65}')
}

fn lower(s: &str) -> String {
    s.chars().flat_map(char::to_lowercase).collect()
}

/// Splits text (one posture, no `>` handling) into motion words; see the module
/// documentation. Never panics; every non-separator character ends up, lowercased, in
/// exactly one word, in order.
pub fn split_words(text: &str, vocabulary: Option<&Vocabulary>) -> Vec<Word> {
    let mut out = Vec::new();
    let chars: Vec<char> = text.chars().collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if is_separator(c) {
            i += 1;
            continue;
        }
        let numeric = c.is_numeric();
        let mut j = i + 1;
        while j < chars.len() && !is_separator(chars[j]) && chars[j].is_numeric() == numeric {
            j += 1;
        }
        if numeric {
            out.push(Word(lower(&chars[i..j].iter().collect::<String>())));
        } else {
            let mut start = i;
            for k in i + 1..j {
                if camel_boundary(&chars, i, j, k) {
                    push_letters(&chars[start..k], vocabulary, &mut out);
                    start = k;
                }
            }
            push_letters(&chars[start..j], vocabulary, &mut out);
        }
        i = j;
    }
    out
}

/// Whether a new word starts at `k` inside the letter run `run_start..run_end`.
fn camel_boundary(chars: &[char], run_start: usize, run_end: usize, k: usize) -> bool {
    debug_assert!(k > run_start && k < run_end);
    let (prev, cur) = (chars[k - 1], chars[k]);
    if !cur.is_uppercase() {
        return false;
    }
    if !prev.is_uppercase() {
        return true;
    }
    // An uppercase run: the last capital starts the next word when a lowercase follows.
    k + 1 < run_end && chars[k + 1].is_lowercase()
}

fn push_letters(run: &[char], vocabulary: Option<&Vocabulary>, out: &mut Vec<Word>) {
    let word = lower(&run.iter().collect::<String>());
    if word.is_empty() {
        return;
    }
    match vocabulary {
        Some(v) if !v.contains(&word) => match v.split_known(&word) {
            Some(pieces) => out.extend(pieces.into_iter().map(Word)),
            None => out.push(Word(word)),
        },
        _ => out.push(Word(word)),
    }
}

/// Known motion words, each with a count (how many teacher motions use it, for the
/// dictionary's vocabulary; any number for a hand-made one). Words are lowercase.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Vocabulary {
    words: BTreeMap<String, u64>,
    /// Longest word in chars (bounds the splitting search).
    max_chars: usize,
}

impl Vocabulary {
    pub fn new() -> Vocabulary {
        Vocabulary::default()
    }

    /// A vocabulary of the given words, each with count 1 (repeats add up). Each item is
    /// taken as one word, lowercased.
    pub fn from_words<S: AsRef<str>>(words: impl IntoIterator<Item = S>) -> Vocabulary {
        let mut v = Vocabulary::new();
        for w in words {
            v.add(w.as_ref(), 1);
        }
        v
    }

    /// Adds `count` to a word's count (inserting it). Empty words are ignored.
    pub fn add(&mut self, word: &str, count: u64) {
        let w = lower(word);
        if w.is_empty() {
            return;
        }
        self.max_chars = self.max_chars.max(w.chars().count());
        *self.words.entry(w).or_insert(0) += count;
    }

    /// Subtracts `count` from a word's count; the word is forgotten at zero.
    pub fn subtract(&mut self, word: &str, count: u64) {
        let w = lower(word);
        let Some(c) = self.words.get_mut(&w) else {
            return;
        };
        *c = c.saturating_sub(count);
        if *c == 0 {
            self.words.remove(&w);
            if w.chars().count() == self.max_chars {
                self.max_chars = self.words.keys().map(|k| k.chars().count()).max().unwrap_or(0);
            }
        }
    }

    /// Case-insensitive.
    pub fn contains(&self, word: &str) -> bool {
        self.words.contains_key(word) || self.words.contains_key(&lower(word))
    }

    /// The word's count, 0 when unknown. Case-insensitive.
    pub fn count(&self, word: &str) -> u64 {
        self.words.get(word).or_else(|| self.words.get(&lower(word))).copied().unwrap_or(0)
    }

    /// Words and counts in alphabetical order.
    pub fn iter(&self) -> impl Iterator<Item = (&str, u64)> {
        self.words.iter().map(|(w, &c)| (w.as_str(), c))
    }

    pub fn len(&self) -> usize {
        self.words.len()
    }

    pub fn is_empty(&self) -> bool {
        self.words.is_empty()
    }

    /// Splits a lowercase run into the fewest known words (ties: longest first word, then
    /// longest second, …); `None` when it cannot be split wholly into known words.
    pub fn split_known(&self, run: &str) -> Option<Vec<String>> {
        if self.max_chars == 0 {
            return None;
        }
        let chars: Vec<char> = run.chars().collect();
        let n = chars.len();
        // best[i]: fewest words for chars[i..]; next[i]: where the first of them ends.
        let mut best = vec![usize::MAX; n + 1];
        let mut next = vec![0usize; n + 1];
        best[n] = 0;
        let mut piece = String::new();
        for i in (0..n).rev() {
            let limit = (i + self.max_chars).min(n);
            // Longest first, so that a tie keeps the longest first word.
            for j in (i + 1..=limit).rev() {
                if best[j] == usize::MAX || best[j] + 1 >= best[i] {
                    continue;
                }
                piece.clear();
                piece.extend(&chars[i..j]);
                if self.words.contains_key(&piece) {
                    best[i] = best[j] + 1;
                    next[i] = j;
                }
            }
        }
        if best[0] == usize::MAX {
            return None;
        }
        let mut out = Vec::with_capacity(best[0]);
        let mut i = 0;
        while i < n {
            out.push(chars[i..next[i]].iter().collect());
            i = next[i];
        }
        Some(out)
    }

    /// Up to `max` known words closest to `word` by edit distance (Levenshtein, in chars),
    /// closest first (ties: the more used, then alphabetical); only words within
    /// `max(1, chars/2)` edits, so that a word unlike any known one gets no suggestion.
    pub fn suggest(&self, word: &str, max: usize) -> Vec<String> {
        let w: Vec<char> = lower(word).chars().collect();
        let limit = (w.len() / 2).max(1);
        let mut scored: Vec<(usize, std::cmp::Reverse<u64>, &str)> = self
            .words
            .iter()
            .filter_map(|(k, &c)| {
                let d = edit_distance(&w, &k.chars().collect::<Vec<_>>());
                (d <= limit).then_some((d, std::cmp::Reverse(c), k.as_str()))
            })
            .collect();
        scored.sort();
        scored.into_iter().take(max).map(|(_, _, k)| k.to_string()).collect()
    }
}

/// Levenshtein distance.
pub fn edit_distance(a: &[char], b: &[char]) -> usize {
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.iter().enumerate() {
        cur[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn words(text: &str, v: Option<&Vocabulary>) -> Vec<String> {
        split_words(text, v).into_iter().map(|w| w.0).collect()
    }

    #[test]
    fn splitter_cases() {
        assert_eq!(words("SeikenChudanTsuki", None), ["seiken", "chudan", "tsuki"]);
        assert_eq!(words("kickLFront1Reps", None), ["kick", "l", "front", "1", "reps"]);
        assert_eq!(words("age_uke_left", None), ["age", "uke", "left"]);
        assert_eq!(words("Oi-zuki", None), ["oi", "zuki"]);
        assert_eq!(words("  Heian   Shodan ", None), ["heian", "shodan"]);
        assert_eq!(words("MAE GERI", None), ["mae", "geri"]);
        assert_eq!(words("HTTPServer", None), ["http", "server"]);
        assert_eq!(words("LRFront", None), ["lr", "front"]);
        assert_eq!(words("front12kick", None), ["front", "12", "kick"]);
        assert_eq!(words("Pinan (Pinian) Shodan", None), ["pinan", "pinian", "shodan"]);
        assert_eq!(words("Ōi–Zuki", None), ["ōi", "zuki"]);
        assert_eq!(words("正拳・中段", None), ["正拳", "中段"]);
        // Numerals with case are lowercased too.
        assert_eq!(words("KataⅫ", None), ["kata", "ⅻ"]);
        assert!(words("", None).is_empty());
        assert!(words(" _-_ ", None).is_empty());
    }

    #[test]
    fn vocabulary_splits_unknown_runs() {
        let v = Vocabulary::from_words(["seiken", "chudan", "tsuki", "l", "r", "front"]);
        assert_eq!(words("seikenchudantsuki", Some(&v)), ["seiken", "chudan", "tsuki"]);
        assert_eq!(words("SeikenChudantsuki", Some(&v)), ["seiken", "chudan", "tsuki"]);
        assert_eq!(words("LRFront", Some(&v)), ["l", "r", "front"]);
        // Cannot be split wholly: stays as it is.
        assert_eq!(words("seikenxtsuki", Some(&v)), ["seikenxtsuki"]);
        // Without the vocabulary, no splitting.
        assert_eq!(words("seikenchudantsuki", None), ["seikenchudantsuki"]);
        // Known words are kept even if they could be split.
        let v = Vocabulary::from_words(["mawashi", "geri", "mawashigeri"]);
        assert_eq!(words("mawashigeri", Some(&v)), ["mawashigeri"]);
        // Japanese without spaces.
        let v = Vocabulary::from_words(["正拳", "中段", "突き"]);
        assert_eq!(words("正拳中段突き", Some(&v)), ["正拳", "中段", "突き"]);
    }

    #[test]
    fn fewest_words_then_longest_first() {
        let v = Vocabulary::from_words(["a", "b", "c", "ab", "bc", "abc0"]);
        assert_eq!(v.split_known("abc"), Some(vec!["ab".to_string(), "c".to_string()]));
        let v = Vocabulary::from_words(["a", "b", "c", "bc"]);
        assert_eq!(v.split_known("abc"), Some(vec!["a".to_string(), "bc".to_string()]));
        let v = Vocabulary::from_words(["chu", "dan", "chudan", "tsu", "ki"]);
        assert_eq!(v.split_known("chudantsuki"), Some(vec!["chudan".into(), "tsu".into(), "ki".into()]));
        assert_eq!(v.split_known("chudanx"), None);
        assert_eq!(Vocabulary::new().split_known("abc"), None);
    }

    #[test]
    fn names_parse() {
        let n = Name::parse("SeikenChudanTsuki > ChudanYokoUke", None).unwrap();
        assert_eq!(n.start.to_string(), "seiken chudan tsuki");
        assert_eq!(n.end.to_string(), "chudan yoko uke");
        assert_eq!(n.to_string(), "seiken chudan tsuki > chudan yoko uke");
        assert!(!n.is_single_posture());
        let one = Name::parse("age_uke_left", None).unwrap();
        assert_eq!(one.start, one.end);
        assert_eq!(one.to_string(), "age uke left");
        let w: Vec<&str> = n.distinct_words().iter().map(|w| w.as_str()).collect();
        assert_eq!(w, ["seiken", "chudan", "tsuki", "yoko", "uke"]);
        assert_eq!(Name::parse("TsukamiHikiyose>NukiteChudanTsuki", None).unwrap().end.words.len(), 3);
        // Case-insensitive.
        assert_eq!(Name::parse("SEIKEN_chudan", None).unwrap(), Name::parse("seiken Chudan", None).unwrap());
    }

    #[test]
    fn name_errors_say_what_is_wrong() {
        assert_eq!(Name::parse("", None), Err(NameError::Empty));
        assert_eq!(Name::parse("   ", None), Err(NameError::Empty));
        let e = Name::parse("> ChudanUke", None).unwrap_err();
        assert_eq!(e, NameError::EmptyPosture { name: "> ChudanUke".into(), which: Which::Start });
        assert!(e.to_string().contains("start posture"), "{e}");
        let e = Name::parse("ChudanUke >  ", None).unwrap_err();
        assert!(matches!(e, NameError::EmptyPosture { which: Which::End, .. }));
        assert!(e.to_string().contains("end posture"), "{e}");
        let e = Name::parse("A > B > C", None).unwrap_err();
        assert_eq!(e, NameError::TooManyPostures { name: "A > B > C".into(), count: 3 });
        assert!(e.to_string().contains("2 '>'") && e.to_string().contains("at most one"), "{e}");
        let e = Name::parse("!!! ...", None).unwrap_err();
        assert!(matches!(e, NameError::NoWords { .. }));
        assert!(e.to_string().contains("no motion words"), "{e}");
        assert!(matches!(Name::parse(">", None), Err(NameError::EmptyPosture { which: Which::Start, .. })));
    }

    #[test]
    fn suggestions_by_edit_distance() {
        let mut v = Vocabulary::from_words(["tsuki", "tsuke", "uke", "chudan", "jodan", "gedan"]);
        v.add("tsuke", 5);
        assert_eq!(v.suggest("tsuk", 3), ["tsuke", "tsuki"]);
        assert_eq!(v.suggest("chudn", 3), ["chudan"]);
        assert_eq!(v.suggest("xyzzyq", 3), Vec::<String>::new());
        assert_eq!(v.suggest("odan", 3), ["jodan", "gedan"]);
        assert_eq!(edit_distance(&['a', 'b'], &['b', 'a']), 2);
        assert_eq!(edit_distance(&[], &['x']), 1);
    }

    #[test]
    fn vocabulary_counts_and_forgets() {
        let mut v = Vocabulary::new();
        v.add("Chudan", 2);
        v.add("verylongword", 1);
        assert!(v.contains("CHUDAN"));
        assert_eq!(v.count("chudan"), 2);
        v.subtract("verylongword", 1);
        assert!(!v.contains("verylongword"));
        assert_eq!(v.max_chars, 6);
        v.subtract("chudan", 5);
        assert!(v.is_empty());
        assert_eq!(v.max_chars, 0);
    }

    /// A capitalized ASCII word of 2..9 letters.
    fn camel_word() -> impl Strategy<Value = String> {
        "[A-Z][a-z]{1,8}"
    }

    proptest! {
        #[test]
        fn camel_case_round_trips(ws in proptest::collection::vec(camel_word(), 1..8)) {
            let joined: String = ws.concat();
            let got = words(&joined, None);
            let want: Vec<String> = ws.iter().map(|w| w.to_lowercase()).collect();
            prop_assert_eq!(got, want);
        }

        #[test]
        fn separators_round_trip(
            ws in proptest::collection::vec("[a-zA-Z]{1,8}|[0-9]{1,3}", 1..8),
            seps in proptest::collection::vec("[ _\\-]{1,3}", 8),
        ) {
            let mut text = String::new();
            for (w, s) in ws.iter().zip(&seps) {
                text.push_str(s);
                text.push_str(&w.to_lowercase());
            }
            let want: Vec<String> = ws.iter().map(|w| w.to_lowercase()).collect();
            prop_assert_eq!(words(&text, None), want);
        }

        #[test]
        fn vocabulary_splits_joined_known_words(ws in proptest::collection::vec("[a-z]{2,6}", 1..6)) {
            let v = Vocabulary::from_words(&ws);
            let joined: String = ws.concat();
            let got = words(&joined, Some(&v));
            // Every piece is known, they join to the run, and there are no more than written.
            prop_assert_eq!(got.concat(), joined);
            prop_assert!(got.len() <= ws.len());
            prop_assert!(got.iter().all(|w| v.contains(w)));
        }

        #[test]
        fn splitting_never_loses_letters(text in "\\PC{0,40}", vocab in proptest::collection::vec("\\PC{1,4}", 0..5)) {
            let v = Vocabulary::from_words(&vocab);
            for voc in [None, Some(&v)] {
                let got = split_words(&text, voc);
                let kept: String = text.chars().filter(|&c| !is_separator(c)).flat_map(char::to_lowercase).collect();
                let joined: String = got.iter().map(|w| w.as_str()).collect();
                prop_assert_eq!(&joined, &kept);
                prop_assert!(got.iter().all(|w| !w.as_str().is_empty()));
            }
        }

        #[test]
        fn parsing_never_panics(text in any::<String>()) {
            let v = Vocabulary::from_words(["a", "ab", "é"]);
            let _ = Name::parse(&text, Some(&v));
            if let Ok(n) = Name::parse(&text, None) {
                prop_assert!(!n.start.words.is_empty() && !n.end.words.is_empty());
            }
        }

        #[test]
        fn canonical_text_parses_back(text in "[A-Za-z0-9 _>-]{0,30}") {
            if let Ok(n) = Name::parse(&text, None) {
                prop_assert_eq!(Name::parse(&n.to_string(), None).unwrap(), n);
            }
        }
    }
}
