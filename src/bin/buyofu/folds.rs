//! `buyofu eval-folds`: leave-styles-out label files of a styled dataset
//! (`buyofu::eval::folds`), for `buyofu eval`.

use anyhow::Context;
use buyofu::eval::folds::{self, Styled};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The dataset's motion files (`PREFIX_{content}_{style}_{id}.bvh`), a folder.
    #[arg(long)]
    data: PathBuf,
    /// The styles in fold order, one a line (`PREFIX_style` or `style`), e.g. Bandai Namco's
    /// cfg/style_label.txt.
    #[arg(long)]
    styles: PathBuf,
    /// Styles a fold (and a teacher group).
    #[arg(long, default_value_t = 3)]
    per_fold: usize,
    /// Where the label files go: foldK-database.tsv, foldK-teacher.tsv (every teacher style)
    /// and foldK-teacher-gJ.tsv (the teacher groups).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&a.styles).with_context(|| format!("{}", a.styles.display()))?;
    let styles: Vec<String> = text
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .map(|l| l.rsplit_once('_').map_or(l, |(_, s)| s).to_string())
        .collect();
    let mut files = Vec::new();
    for e in std::fs::read_dir(&a.data).with_context(|| format!("{}", a.data.display()))? {
        let path = std::fs::canonicalize(e?.path())?;
        if path.extension().is_some_and(|x| x.eq_ignore_ascii_case("bvh")) {
            files.push(
                Styled::parse(&path).with_context(|| format!("{}: not PREFIX_content_style_id", path.display()))?,
            );
        }
    }
    let folds = folds::leave_styles_out(&files, &styles, a.per_fold)?;
    std::fs::create_dir_all(&a.out).with_context(|| format!("{}", a.out.display()))?;
    for (k, f) in folds.iter().enumerate() {
        let write = |name: String, files: &[Styled]| -> anyhow::Result<()> {
            let p = a.out.join(name);
            std::fs::write(&p, folds::label_text(files)).with_context(|| format!("{}", p.display()))
        };
        write(format!("fold{k}-database.tsv"), &f.database)?;
        let all: Vec<Styled> = f.teachers.iter().flatten().cloned().collect();
        write(format!("fold{k}-teacher.tsv"), &all)?;
        for (j, g) in f.teachers.iter().enumerate() {
            write(format!("fold{k}-teacher-g{j}.tsv"), g)?;
        }
        println!(
            "fold {k}: database styles {} ({} clips), teachers {} clips in {} groups",
            f.styles.join(" "),
            f.database.len(),
            all.len(),
            f.teachers.len()
        );
    }
    Ok(ExitCode::SUCCESS)
}
