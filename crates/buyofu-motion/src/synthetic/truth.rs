//! Ground truth: which basic motion of which part spans which frames, and its label file.
//!
//! A basic motion of a part is one transition of that part from one posture to another,
//! named `Start > End` from the two posture names (`Hikite > SeikenChudanTsuki`). A part
//! that holds its posture through a step does not move and gets no row for it; the still
//! stretch belongs to the rows around it. A part's rows tile the take: the first starts at
//! frame 0, the last ends at the last frame, and consecutive rows meet at a boundary in
//! the middle of a whole-body hold (every part still), namely the hold nearest to the
//! middle of the part's own still interval between the two transitions. So every boundary
//! is a speed minimum (zero) of every site, and a detector based on minima of a part's
//! speed can find it.

use std::io::{self, Write};

pub use crate::part::{Part, UnknownPart};

/// One basic motion of one part: frames `start..end` (end exclusive) at the rate the rows
/// were made for.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct TruthRow {
    /// `Start > End`, posture names in CamelCase motion words.
    pub name: String,
    pub part: Part,
    pub start: usize,
    pub end: usize,
}

/// A transition of one part, in seconds from the start of the take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Transition {
    pub start: f64,
    pub end: f64,
    pub from: &'static str,
    pub to: &'static str,
}

/// Rows of one part from its transitions (in time order) and the whole-body holds
/// (sorted, disjoint intervals in seconds), for `frames` frames at `fps`.
pub(crate) fn part_rows(
    part: Part,
    transitions: &[Transition],
    holds: &[(f64, f64)],
    fps: f64,
    frames: usize,
    out: &mut Vec<TruthRow>,
) {
    let to_frame = |t: f64| ((t * fps).round().max(0.0) as usize).min(frames);
    let mut start = 0;
    let mut h = 0;
    for (i, tr) in transitions.iter().enumerate() {
        let end = match transitions.get(i + 1) {
            None => frames,
            Some(next) => {
                let (b, used) = boundary(tr.end, next.start, &holds[h..]);
                h += used;
                to_frame(b)
            }
        };
        if end > start {
            out.push(TruthRow { name: format!("{} > {}", tr.from, tr.to), part, start, end });
            start = end;
        }
    }
}

/// The boundary between a transition ending at `a` and the next starting at `b`: the
/// middle of the hold in (a, b) whose middle lies nearest to (a + b) / 2 (or that middle
/// itself if no hold lies between). Returns it and how many holds lie before it, so the
/// caller can skip them next time.
fn boundary(a: f64, b: f64, holds: &[(f64, f64)]) -> (f64, usize) {
    let target = 0.5 * (a + b);
    let mut best: Option<(f64, usize)> = None;
    for (i, &(s, e)) in holds.iter().enumerate() {
        if e <= a + 1e-9 {
            continue;
        }
        if s >= b - 1e-9 {
            break;
        }
        let mid = 0.5 * (s.max(a) + e.min(b));
        let closer = match best {
            None => true,
            Some((m, _)) => (mid - target).abs() < (m - target).abs(),
        };
        if closer {
            best = Some((mid, i));
        }
    }
    best.unwrap_or((target, 0))
}

/// Writes rows as a label file (DESIGN.md, Conventions: Label files): one line per row,
/// `path<TAB>name<TAB>start=N<TAB>end=N<TAB>part=P`, after a `#` comment saying what it is.
/// Fails with `InvalidInput` if the path would break the format (tab or line break).
pub fn write_truth(rows: &[TruthRow], recording_path: &str, out: &mut impl Write) -> io::Result<()> {
    if recording_path.contains(['\t', '\n', '\r']) {
        return Err(io::Error::new(io::ErrorKind::InvalidInput, "recording path contains a tab or line break"));
    }
    writeln!(out, "# buyofu synthetic performer: ground-truth basic motions (end exclusive)")?;
    for r in rows {
        writeln!(out, "{}\t{}\tstart={}\tend={}\tpart={}", recording_path, r.name, r.start, r.end, r.part)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn label_lines_have_the_conventions_fields() {
        let rows =
            vec![TruthRow { name: "Hikite > SeikenChudanTsuki".into(), part: Part::RightArm, start: 0, end: 45 }];
        let mut buf = Vec::new();
        write_truth(&rows, "takes/kata.bvh", &mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with('#'));
        assert_eq!(lines[1], "takes/kata.bvh\tHikite > SeikenChudanTsuki\tstart=0\tend=45\tpart=right_arm");
        assert!(write_truth(&rows, "bad\tpath", &mut Vec::new()).is_err());
    }

    #[test]
    fn boundaries_sit_in_the_hold_nearest_the_middle() {
        let holds = [(1.0, 2.0), (3.0, 3.5), (5.0, 6.0)];
        // Between transitions ending at 0.9 and starting at 5.5 the middle is 3.2: the
        // hold (3.0, 3.5) wins.
        assert_eq!(boundary(0.9, 5.5, &holds).0, 3.25);
        // A hold cut by a transition counts only where the part is still.
        assert_eq!(boundary(1.5, 2.5, &holds).0, 1.75);
        let tr = |s, e| Transition { start: s, end: e, from: "A", to: "B" };
        let mut rows = Vec::new();
        part_rows(Part::Head, &[tr(0.2, 0.8), tr(2.2, 2.8)], &holds, 10.0, 70, &mut rows);
        assert_eq!((rows[0].start, rows[0].end, rows[1].start, rows[1].end), (0, 15, 15, 70));
        assert!("elbow".parse::<Part>().is_err());
        assert_eq!("left_arm".parse::<Part>(), Ok(Part::LeftArm));
    }
}
