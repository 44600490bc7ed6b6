//! Test only: text files broken the ways files get broken (cut short, a token lost or
//! replaced by a number no file should hold, a line doubled or dropped), for fuzzing the
//! readers: whatever comes out, a reader must refuse it with an error or read it, never
//! panic.

use super::{Clip, SitePlayer};
use crate::frame::Pose;
use proptest::prelude::*;
use std::sync::Arc;

/// Tokens that stress a reader: numbers past every range, keywords out of place.
const NASTY: &[&str] = &[
    "nan",
    "NaN",
    "inf",
    "-inf",
    "1e39",
    "-1e39",
    "1e308",
    "0",
    "-0",
    "-1",
    "3.5",
    "4294967296",
    "18446744073709551616",
    "99999999999999999999999",
    "",
    "{",
    "}",
    "x",
    "JOINT",
    "ROOT",
    "End",
    "Site",
    "OFFSET",
    "CHANNELS",
    "MOTION",
    "Frames:",
    "Frame",
    "Time:",
    ":bonedata",
    ":hierarchy",
    "begin",
    "end",
    "dof",
    "limits",
    "(-inf",
    "inf)",
    "axis",
    "XYZ",
    "id",
    "name",
    "root",
    "lhumerus",
    "Xrotation",
    "7",
];

/// One edit of a text.
#[derive(Clone, Debug)]
pub enum Edit {
    /// The i-th whitespace-separated token (modulo their count) replaced.
    Replace(usize, &'static str),
    /// The i-th token removed.
    Delete(usize),
    /// The i-th line written twice.
    DupLine(usize),
    /// The i-th line left out.
    DropLine(usize),
    /// Cut at this share (per mille) of the text.
    Cut(u16),
}

/// One to four edits.
pub fn edits() -> impl Strategy<Value = Vec<Edit>> {
    let edit = prop_oneof![
        4 => (any::<usize>(), prop::sample::select(NASTY)).prop_map(|(i, t)| Edit::Replace(i, t)),
        2 => any::<usize>().prop_map(Edit::Delete),
        1 => any::<usize>().prop_map(Edit::DupLine),
        1 => any::<usize>().prop_map(Edit::DropLine),
        1 => (0u16..1000).prop_map(Edit::Cut),
    ];
    prop::collection::vec(edit, 1..5)
}

/// `text` with `edits` applied in order.
pub fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    for e in edits {
        match *e {
            Edit::Replace(i, t) => token(&mut lines, i, t),
            Edit::Delete(i) => token(&mut lines, i, ""),
            Edit::DupLine(i) if !lines.is_empty() => {
                let k = i % lines.len();
                lines.insert(k, lines[k].clone());
            }
            Edit::DropLine(i) if !lines.is_empty() => {
                lines.remove(i % lines.len());
            }
            Edit::Cut(share) => {
                let mut s = lines.join("\n");
                let mut at = s.len() * share as usize / 1000;
                while !s.is_char_boundary(at) {
                    at -= 1;
                }
                s.truncate(at);
                lines = s.lines().map(str::to_string).collect();
            }
            _ => {}
        }
    }
    let mut s = lines.join("\n");
    s.push('\n');
    s
}

/// Replaces the i-th token (modulo the count) with `by`.
fn token(lines: &mut [String], i: usize, by: &str) {
    let count: usize = lines.iter().map(|l| l.split_whitespace().count()).sum();
    if count == 0 {
        return;
    }
    let mut k = i % count;
    for l in lines.iter_mut() {
        let n = l.split_whitespace().count();
        if k < n {
            let mut words: Vec<&str> = l.split_whitespace().collect();
            words[k] = by;
            *l = words.join(" ");
            return;
        }
        k -= n;
    }
}

/// What an import does with a clip that was read: its rig found and its sites played at
/// 30 Hz over the first frames.
pub fn play(clip: Clip) {
    let Ok(mut player) = SitePlayer::detect(Arc::new(clip)) else { return };
    let mut out = [Pose::IDENTITY; 15];
    for k in 0..player.samples_at(30.0).min(20) {
        player.sample(k as f64 / 30.0, &mut out);
    }
}
