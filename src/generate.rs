//! A search key from a name: method step 8.
//!
//! The entries of the start and of the end posture (two-word combinations, or the word of a
//! one-word posture; each distinct entry once) are looked up in the part's dictionary and
//! their partial vectors averaged element by element, `-` left out (all `-` gives `-`):
//! linear elements by the arithmetic mean of the letters' levels rounded half up, angle
//! elements by the circular mean of the levels' angles through the angle rule (opposite
//! levels with no mean direction give `-`). An entry no teacher motion of the part contains
//! (two known words never together in a posture) contributes nothing.

use crate::dictionary::{circular_mean_level, mean_letter, Dictionary, Entry};
use crate::key::KeyParams;
use crate::name::{Name, NameError};
use crate::part::Part;
use crate::pattern::Pattern;
use std::fmt;

/// Suggestions given per unknown word.
pub const SUGGESTIONS: usize = 3;

/// A word of the name that no teacher motion of the part has, with the closest known words.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct UnknownWord {
    pub word: String,
    /// Up to [`SUGGESTIONS`] known words of the part, closest first (edit distance).
    pub suggestions: Vec<String>,
}

impl fmt::Display for UnknownWord {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "'{}'", self.word)?;
        if self.suggestions.is_empty() {
            write!(f, " (no similar known word)")
        } else {
            write!(f, " (did you mean {}?)", self.suggestions.join(", "))
        }
    }
}

#[derive(Debug, thiserror::Error, Clone, PartialEq, Eq)]
pub enum GenerateError {
    #[error("unknown motion words for {part}: {}", list(.words))]
    UnknownWords { part: Part, words: Vec<UnknownWord> },
    #[error(
        "the name '{name}' gives no feature for {part}: every element of its generated key is '-'{}",
        blank_detail(.missing, *.found)
    )]
    Blank {
        /// Canonical text of the name.
        name: String,
        part: Part,
        /// Entries of the name that no teacher motion of the part contains.
        missing: Vec<Entry>,
        /// Entries found (all of whose partial vectors were `-`, or that averaged to `-`).
        found: usize,
    },
    #[error(transparent)]
    Name(#[from] NameError),
}

fn list(words: &[UnknownWord]) -> String {
    words.iter().map(|w| w.to_string()).collect::<Vec<_>>().join(", ")
}

fn blank_detail(missing: &[Entry], found: usize) -> String {
    let mut s = String::new();
    if found > 0 {
        s.push_str(&format!(
            " ({found} word combination(s) found, but their teacher motions disagree on every element)"
        ));
    }
    if !missing.is_empty() {
        let m: Vec<String> = missing.iter().map(|e| e.to_string()).collect();
        s.push_str(&format!("; never together in a posture of a teacher name: {}", m.join(", ")));
    }
    s
}

/// The key generated from a name for one part; see the module documentation.
pub fn generate(name: &Name, part: Part, dict: &Dictionary) -> Result<Pattern, GenerateError> {
    let unknown: Vec<_> = name.distinct_words().into_iter().filter(|w| !dict.knows(part, w)).collect();
    if !unknown.is_empty() {
        let vocab = dict.vocabulary_of(part);
        let words = unknown
            .into_iter()
            .map(|w| UnknownWord { word: w.to_string(), suggestions: vocab.suggest(w.as_str(), SUGGESTIONS) })
            .collect();
        return Err(GenerateError::UnknownWords { part, words });
    }
    let mut partials = Vec::new();
    let mut missing = Vec::new();
    for e in Entry::of_name(name) {
        match dict.partial(part, &e) {
            Some(p) => partials.push(p),
            None => missing.push(e),
        }
    }
    let key = average(&partials, dict.params());
    match key {
        Some(k) if !k.is_blank() => Ok(k),
        _ => Err(GenerateError::Blank { name: name.to_string(), part, missing, found: partials.len() }),
    }
}

/// [`generate`] for a name given as text, parsed with the dictionary's vocabulary.
pub fn generate_from_text(text: &str, part: Part, dict: &Dictionary) -> Result<Pattern, GenerateError> {
    generate(&dict.parse_name(text)?, part, dict)
}

/// The generated keys of every distinct teacher name of the part (canonical text,
/// alphabetical); names whose key is all `-` are left out. For "nearest name" matching.
pub fn generate_all_names(part: Part, dict: &Dictionary) -> Vec<(String, Pattern)> {
    dict.teacher_names(part)
        .filter_map(|(text, _)| {
            let name = Name::parse(text, None).ok()?;
            generate(&name, part, dict).ok().map(|p| (text.to_string(), p))
        })
        .collect()
}

/// Element-by-element average of patterns, `-` left out (all `-` gives `-`): linear
/// elements by the mean level rounded half up, angle elements circularly. `None` when there
/// are no patterns; the length is the shortest pattern's.
pub fn average(patterns: &[Pattern], params: KeyParams) -> Option<Pattern> {
    let len = patterns.iter().map(|p| p.len()).min()?;
    let levels = (0..len)
        .map(|e| {
            let defined = patterns.iter().filter_map(|p| p.levels()[e]);
            if params.is_angle(e) {
                circular_mean_level(defined, params.m)
            } else {
                let (sum, n) = defined.fold((0u64, 0u64), |(s, n), l| (s + l as u64, n + 1));
                if n == 0 {
                    None
                } else {
                    mean_letter(sum as f64 / n as f64, false, params.m)
                }
            }
        })
        .collect();
    Some(Pattern::new(levels))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::store::MotionRecord;

    const P: KeyParams = KeyParams { n: 5, m: 5 };

    fn motion(id: u64, part: Part, name: &str, key: &str) -> MotionRecord {
        MotionRecord::for_test(id, 1, part, (0, 10), key, P, Some(name))
    }

    fn pat(s: &str) -> Pattern {
        Pattern::parse(s, P).unwrap()
    }

    /// Letters 0..15 linear, 15..30 angles.
    #[test]
    fn averaging_partial_vectors() {
        // Linear: A and B → 0.5 → B (half up); C and - → C; - and - → -.
        // Angles (m = 5): E and A → circular mean 4.5 → A; A and C → mean 1 → B; E and - → E.
        let lin1 = "AC-AAAAAAAAAAAA";
        let lin2 = "B--AAAAAAAAAAAA";
        let ang1 = "EAEAAAAAAAAAAA-";
        let ang2 = "AC-AAAAAAAAAAA-";
        let p1 = pat(&format!("{lin1}{ang1}"));
        let p2 = pat(&format!("{lin2}{ang2}"));
        let avg = average(&[p1.clone(), p2], P).unwrap().to_string();
        assert_eq!(&avg[..3], "BC-");
        assert_eq!(&avg[15..18], "ABE");
        assert_eq!(&avg[29..], "-");
        assert_eq!(average(std::slice::from_ref(&p1), P).unwrap(), p1);
        assert_eq!(average(&[], P), None);
        // Opposite-ish angles with no mean direction: m = 4, levels A and C.
        let p4 = KeyParams { n: 2, m: 4 };
        let a = Pattern::parse("AAAAAAAAAAAA", p4).unwrap();
        let c = Pattern::parse("AAAAAAACAAAA", p4).unwrap();
        assert_eq!(average(&[a, c], p4).unwrap().to_string(), "AAAAAAA-AAAA");
    }

    fn dict() -> Dictionary {
        let k1 = "ABCDEABCDEABCDEABCDEABCDEABCDE";
        let k2 = "ABCDEABCDEABCDEEDCBAEDCBAEDCBA";
        let motions = [
            motion(1, Part::RightArm, "SeikenChudanTsuki > ChudanYokoUke", k1),
            motion(2, Part::RightArm, "SeikenChudanTsuki > ChudanYokoUke", k1),
            motion(3, Part::RightArm, "SeikenJodanTsuki", k2),
            motion(4, Part::RightArm, "Kamae", "CCCCCCCCCCCCCCCCCCCCCCCCCCCCCC"),
            motion(5, Part::Legs, "Kamae", "AAAAAAAAAAAAAAAAAAAAAAAAAAAAAA"),
        ];
        Dictionary::build(&motions, P, 0.5)
    }

    #[test]
    fn generates_the_teacher_key_back() {
        let d = dict();
        let n = Name::parse("SeikenChudanTsuki > ChudanYokoUke", None).unwrap();
        assert_eq!(generate(&n, Part::RightArm, &d).unwrap().to_string(), "ABCDEABCDEABCDEABCDEABCDEABCDE");
        let k = generate_from_text("kamae", Part::Legs, &d).unwrap();
        assert_eq!(k.to_string(), "A".repeat(30));
    }

    #[test]
    fn shared_pairs_average_and_disagreement_is_dashed() {
        let d = dict();
        // seiken+tsuki is contained in motions 1, 2 (k1) and 3 (k2): the angles disagree
        // (k1 ABCDE vs k2 EDCBA, twice k1), so the variance decides.
        let e = Entry::pair(crate::name::Word::new("seiken").unwrap(), crate::name::Word::new("tsuki").unwrap());
        let s = d.entry(Part::RightArm, &e).unwrap();
        assert_eq!(s.count, 3);
        let part = d.partial(Part::RightArm, &e).unwrap().to_string();
        assert_eq!(&part[..15], "ABCDEABCDEABCDE");
        // Middle sample: C in both → defined.
        assert_eq!(&part[17..18], "C");
        // First sample: A, A, E (levels 0, 0, 4): close on the circle → defined, A.
        assert_eq!(&part[15..16], "A");
        // Second: B, B, D (1, 1, 3): spread → '-'.
        assert_eq!(&part[16..17], "-");
    }

    #[test]
    fn unknown_words_get_suggestions() {
        let d = dict();
        let e = generate_from_text("SeikenChudnTski > Kamea", Part::RightArm, &d).unwrap_err();
        let GenerateError::UnknownWords { part, words } = &e else { panic!("{e}") };
        assert_eq!(*part, Part::RightArm);
        assert_eq!(words.len(), 3);
        assert_eq!(words[0], UnknownWord { word: "chudn".into(), suggestions: vec!["chudan".into()] });
        assert_eq!(words[1].word, "tski");
        assert_eq!(words[1].suggestions[0], "tsuki");
        assert_eq!(words[2].suggestions, ["kamae"]);
        let msg = e.to_string();
        assert!(msg.contains("'chudn' (did you mean chudan?)") && msg.contains("right_arm"), "{msg}");
        // Known in one part, unknown in another.
        let e = generate_from_text("SeikenChudanTsuki", Part::Legs, &d).unwrap_err();
        assert!(matches!(e, GenerateError::UnknownWords { part: Part::Legs, .. }), "{e}");
        assert!(e.to_string().contains("no similar known word"), "{e}");
        // At most three suggestions.
        let mut many = Vec::new();
        for (i, w) in ["uka", "ukb", "ukc", "ukd", "uke"].iter().enumerate() {
            many.push(motion(10 + i as u64, Part::Head, w, &"A".repeat(30)));
        }
        let d = Dictionary::build(&many, P, 0.5);
        let Err(GenerateError::UnknownWords { words, .. }) = generate_from_text("ukx", Part::Head, &d) else {
            panic!()
        };
        assert_eq!(words[0].suggestions, ["uka", "ukb", "ukc"]);
    }

    #[test]
    fn blank_and_missing_pairs() {
        let d = dict();
        // Known words never together in a posture: no entry found.
        let e = generate_from_text("YokoKamae", Part::RightArm, &d).unwrap_err();
        let GenerateError::Blank { missing, found, .. } = &e else { panic!("{e}") };
        assert_eq!(missing.iter().map(|e| e.to_string()).collect::<Vec<_>>(), ["kamae+yoko"]);
        assert_eq!(*found, 0);
        assert!(e.to_string().contains("every element") && e.to_string().contains("kamae+yoko"), "{e}");
        // Entries found but all '-': a threshold of 0 defines nothing.
        let mut d = dict();
        d.set_threshold(0.0);
        let e = generate_from_text("Kamae", Part::RightArm, &d).unwrap_err();
        assert!(matches!(e, GenerateError::Blank { found: 1, .. }), "{e}");
        assert!(e.to_string().contains("disagree"), "{e}");
    }

    #[test]
    fn all_teacher_names() {
        let d = dict();
        let all = generate_all_names(Part::RightArm, &d);
        let names: Vec<&str> = all.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["kamae", "seiken chudan tsuki > chudan yoko uke", "seiken jodan tsuki"]);
        assert_eq!(all[0].1.to_string(), "C".repeat(30));
        assert_eq!(generate_all_names(Part::Legs, &d).len(), 1);
        assert!(generate_all_names(Part::Head, &d).is_empty());
    }
}
