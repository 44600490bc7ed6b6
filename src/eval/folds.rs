//! Leave-styles-out folds of a styled dataset: the same contents performed in several
//! styles (Bandai Namco's `dataset-1_{content}_{style}_{id}.bvh`), name = content.
//!
//! The styles, in a given order, are cut into folds of `per_fold` consecutive styles; fold
//! `k` searches its styles with every other style as teachers, and only the contents the
//! teacher styles have count (a content no teacher performs cannot be found by name). The
//! teacher styles come in groups of `per_fold` too (in style order), one label file each,
//! so that settings can be chosen on the teachers alone the way the folds test them: each
//! group searched with the others.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

/// A file of the dataset: its content (the name searched) and its style.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Styled {
    pub path: PathBuf,
    pub content: String,
    pub style: String,
}

impl Styled {
    /// A file named `PREFIX_{content}_{style}_{id}.EXT` (content and style without `_`).
    pub fn parse(path: &Path) -> Option<Styled> {
        let stem = path.file_stem()?.to_str()?;
        let parts: Vec<&str> = stem.split('_').collect();
        match parts.as_slice() {
            [_, content, style, _] if !content.is_empty() && !style.is_empty() => {
                Some(Styled { path: path.to_path_buf(), content: content.to_string(), style: style.to_string() })
            }
            _ => None,
        }
    }
}

/// One fold: the styles searched, their files of taught contents, and the teacher groups.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Fold {
    pub styles: Vec<String>,
    pub database: Vec<Styled>,
    pub teachers: Vec<Vec<Styled>>,
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum FoldError {
    #[error("{0} styles do not make folds of {1}")]
    Uneven(usize, usize),
    #[error("style {0} of the files is not in the style list")]
    UnknownStyle(String),
}

/// The folds of `files` over `styles` (in order), `per_fold` styles a fold.
pub fn leave_styles_out(files: &[Styled], styles: &[String], per_fold: usize) -> Result<Vec<Fold>, FoldError> {
    if per_fold == 0 || styles.len() % per_fold != 0 || styles.len() < 2 * per_fold {
        return Err(FoldError::Uneven(styles.len(), per_fold));
    }
    if let Some(f) = files.iter().find(|f| !styles.contains(&f.style)) {
        return Err(FoldError::UnknownStyle(f.style.clone()));
    }
    let of = |group: &[String]| -> Vec<Styled> {
        let mut v: Vec<Styled> = files.iter().filter(|f| group.contains(&f.style)).cloned().collect();
        v.sort_by(|a, b| a.path.cmp(&b.path));
        v
    };
    let mut folds = Vec::new();
    for searched in styles.chunks(per_fold) {
        let rest: Vec<String> = styles.iter().filter(|s| !searched.contains(s)).cloned().collect();
        let teachers: Vec<Vec<Styled>> = rest.chunks(per_fold).map(of).collect();
        let taught: BTreeSet<&str> = teachers.iter().flatten().map(|f| f.content.as_str()).collect();
        let database = of(searched).into_iter().filter(|f| taught.contains(f.content.as_str())).collect();
        folds.push(Fold { styles: searched.to_vec(), database, teachers });
    }
    Ok(folds)
}

/// A label file's text: one row per file, name = content.
pub fn label_text(files: &[Styled]) -> String {
    files.iter().map(|f| format!("{}\t{}\n", f.path.display(), f.content)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(content: &str, style: &str, id: u32) -> Styled {
        Styled::parse(Path::new(&format!("/d/dataset-1_{content}_{style}_{id:03}.bvh"))).unwrap()
    }

    #[test]
    fn names_give_content_and_style() {
        let f = file("walk-back", "not-confident", 1);
        assert_eq!((f.content.as_str(), f.style.as_str()), ("walk-back", "not-confident"));
        assert_eq!(Styled::parse(Path::new("/d/readme.txt")), None);
        assert_eq!(Styled::parse(Path::new("/d/a_b_c.bvh")), None);
    }

    #[test]
    fn folds_search_each_style_once_with_the_others_as_teachers() {
        let styles: Vec<String> = ["s0", "s1", "s2", "s3", "s4", "s5"].map(String::from).to_vec();
        let mut files = Vec::new();
        for s in &styles {
            files.push(file("walk", s, 1));
            files.push(file("walk", s, 2));
            files.push(file("bow", s, 1));
        }
        // A content only fold 0's styles perform: taught by nobody there, so left out.
        files.push(file("kick", "s0", 1));
        files.push(file("kick", "s1", 1));
        // A content only s4 performs: taught in folds 0 and 1, searched in none.
        files.push(file("punch", "s4", 1));
        let folds = leave_styles_out(&files, &styles, 2).unwrap();
        assert_eq!(folds.len(), 3);
        for (k, f) in folds.iter().enumerate() {
            assert_eq!(f.styles, [format!("s{}", 2 * k), format!("s{}", 2 * k + 1)]);
            assert!(f.database.iter().all(|x| f.styles.contains(&x.style)));
            // Two groups of two teacher styles, in style order, none of them searched.
            assert_eq!(f.teachers.len(), 2);
            let groups: Vec<BTreeSet<&str>> =
                f.teachers.iter().map(|g| g.iter().map(|x| x.style.as_str()).collect()).collect();
            let rest: Vec<&str> =
                styles.iter().map(String::as_str).filter(|s| !f.styles.iter().any(|x| x == s)).collect();
            assert_eq!(groups, [rest[..2].iter().copied().collect(), rest[2..].iter().copied().collect()]);
            // Every file is in the fold once: searched, teacher, or untaught.
            let n = f.database.len() + f.teachers.iter().map(Vec::len).sum::<usize>();
            let untaught = [2, 0, 1][k];
            assert_eq!(n + untaught, files.len(), "fold {k}");
        }
        assert!(!folds[0].database.iter().any(|x| x.content == "kick"));
        assert!(folds[1].teachers[0].iter().any(|x| x.content == "kick"), "fold 1 is taught it by s0 and s1");
        assert!(folds.iter().all(|f| f.database.iter().all(|x| x.content != "punch")));
        assert_eq!(label_text(&folds[0].database[..1]), "/d/dataset-1_bow_s0_001.bvh\tbow\n");
    }

    #[test]
    fn uneven_styles_and_unknown_ones_are_refused() {
        let styles: Vec<String> = ["a", "b", "c"].map(String::from).to_vec();
        assert_eq!(leave_styles_out(&[], &styles, 2), Err(FoldError::Uneven(3, 2)));
        assert_eq!(leave_styles_out(&[], &styles, 3), Err(FoldError::Uneven(3, 3)));
        let two: Vec<String> = ["a", "b"].map(String::from).to_vec();
        assert_eq!(leave_styles_out(&[file("walk", "z", 1)], &two, 1), Err(FoldError::UnknownStyle("z".into())));
    }
}
