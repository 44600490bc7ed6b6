//! Label files: which recording holds which named basic motion.
//!
//! UTF-8, tab-separated, `#` starts a comment line. Column 1 the file path (relative to the
//! label file's folder unless absolute), column 2 the motion name, then optional
//! `key=value` fields: `skeleton=FILE.asf`, `start=N`, `end=N` (frames of the file's own
//! rate, end exclusive), `part=P` (default: all parts), `fps=F`, `sites=FILE.toml` (the
//! user's site mapping, see [`crate::mocap::user_sites`]).

use crate::part::Part;
use std::path::{Path, PathBuf};

/// One row of a label file.
#[derive(Clone, Debug, PartialEq)]
pub struct LabelRow {
    /// Line number in the label file (1-based), for error messages.
    pub line: usize,
    pub file: PathBuf,
    pub name: String,
    pub skeleton: Option<PathBuf>,
    /// Frame range `[start, end)` in the file's own frames; `None` = the whole file.
    pub range: Option<(usize, usize)>,
    /// `None` = every part.
    pub part: Option<Part>,
    pub fps: Option<f32>,
    /// `sites=FILE.toml`: the user's site mapping for this file ([`crate::mocap::UserSites`]).
    pub sites: Option<PathBuf>,
}

#[derive(Debug, thiserror::Error)]
pub enum LabelError {
    #[error("{path}: {source}")]
    Io { path: String, source: std::io::Error },
    #[error("{path}:{line}: {msg}")]
    Row { path: String, line: usize, msg: String },
}

/// Reads and checks a whole label file.
pub fn read(path: &Path) -> Result<Vec<LabelRow>, LabelError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| LabelError::Io { path: path.display().to_string(), source })?;
    parse(&text, path)
}

/// Parses label-file text; `path` names it in errors and anchors relative paths.
pub fn parse(text: &str, path: &Path) -> Result<Vec<LabelRow>, LabelError> {
    let base = path.parent().unwrap_or(Path::new("."));
    let mut rows = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let line = i + 1;
        let l = raw.trim_end_matches('\r');
        if l.trim().is_empty() || l.trim_start().starts_with('#') {
            continue;
        }
        let err = |msg: String| LabelError::Row { path: path.display().to_string(), line, msg };
        rows.push(parse_row(l, line, base).map_err(err)?);
    }
    Ok(rows)
}

fn parse_row(l: &str, line: usize, base: &Path) -> Result<LabelRow, String> {
    let mut cols = l.split('\t');
    let file = cols.next().map(str::trim).filter(|s| !s.is_empty()).ok_or("empty file path")?;
    let name =
        cols.next().map(str::trim).filter(|s| !s.is_empty()).ok_or("no motion name (columns are tab-separated)")?;
    let mut row = LabelRow {
        line,
        file: resolve(base, file),
        name: name.to_string(),
        skeleton: None,
        range: None,
        part: None,
        fps: None,
        sites: None,
    };
    let (mut start, mut end) = (None, None);
    for field in cols.map(str::trim).filter(|s| !s.is_empty()) {
        let (k, v) = field.split_once('=').ok_or_else(|| format!("field '{field}' is not key=value"))?;
        match k {
            "skeleton" => row.skeleton = Some(resolve(base, v)),
            "sites" => row.sites = Some(resolve(base, v)),
            "start" => start = Some(v.parse::<usize>().map_err(|_| format!("start={v}: not a frame number"))?),
            "end" => end = Some(v.parse::<usize>().map_err(|_| format!("end={v}: not a frame number"))?),
            "part" => row.part = Some(v.parse().map_err(|e: crate::part::UnknownPart| e.to_string())?),
            "fps" => {
                let f: f32 = v.parse().map_err(|_| format!("fps={v}: not a number"))?;
                if !(f.is_finite() && f > 0.0) {
                    return Err(format!("fps={v}: must be positive"));
                }
                row.fps = Some(f);
            }
            _ => return Err(format!("unknown field '{k}' (skeleton, start, end, part, fps, sites)")),
        }
    }
    row.range = match (start, end) {
        (None, None) => None,
        (Some(s), Some(e)) if s < e => Some((s, e)),
        (Some(s), Some(e)) => return Err(format!("start={s} is not before end={e} (end is exclusive)")),
        _ => return Err("start and end go together".into()),
    };
    Ok(row)
}

fn resolve(base: &Path, p: &str) -> PathBuf {
    let p = Path::new(p);
    if p.is_absolute() {
        p.to_path_buf()
    } else {
        base.join(p)
    }
}

/// Writes one row in the label-file format.
pub fn format_row(file: &str, name: &str, range: Option<(usize, usize)>, part: Option<Part>) -> String {
    let mut s = format!("{file}\t{name}");
    if let Some((a, b)) = range {
        s.push_str(&format!("\tstart={a}\tend={b}"));
    }
    if let Some(p) = part {
        s.push_str(&format!("\tpart={p}"));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_fields_and_relative_paths() {
        let text = "# teacher\nclips/a.bvh\tAge Uke Left\tfps=100\n/abs/b.amc\tMae Geri\tskeleton=s.asf\tstart=3\tend=40\tpart=legs\tsites=m/s.toml\n\n";
        let rows = parse(text, Path::new("/data/labels/t.tsv")).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[0].file, PathBuf::from("/data/labels/clips/a.bvh"));
        assert_eq!(rows[0].fps, Some(100.0));
        assert_eq!(rows[0].range, None);
        assert_eq!(rows[1].file, PathBuf::from("/abs/b.amc"));
        assert_eq!(rows[1].skeleton, Some(PathBuf::from("/data/labels/s.asf")));
        assert_eq!(rows[1].range, Some((3, 40)));
        assert_eq!(rows[1].part, Some(Part::Legs));
        assert_eq!(rows[1].sites, Some(PathBuf::from("/data/labels/m/s.toml")));
        assert_eq!(rows[1].line, 3);
    }

    #[test]
    fn bad_rows_name_file_and_line() {
        for (text, needle) in [
            ("a.bvh\n", "no motion name"),
            ("a.bvh\tX\tstart=5\n", "go together"),
            ("a.bvh\tX\tstart=5\tend=5\n", "not before"),
            ("a.bvh\tX\tpart=arms\n", "unknown part"),
            ("a.bvh\tX\tcolour=red\n", "unknown field"),
            ("a.bvh\tX\tfps=-3\n", "positive"),
        ] {
            let e = parse(&format!("# c\n{text}"), Path::new("l.tsv")).unwrap_err().to_string();
            assert!(e.starts_with("l.tsv:2: ") && e.contains(needle), "{e}");
        }
    }

    #[test]
    fn format_row_reads_back() {
        let l = format_row("x.bvh", "A > B", Some((1, 9)), Some(Part::Head));
        let r = parse(&l, Path::new("/t/l.tsv")).unwrap();
        assert_eq!(r[0].name, "A > B");
        assert_eq!(r[0].range, Some((1, 9)));
        assert_eq!(r[0].part, Some(Part::Head));
    }
}
