//! The offline dictionary commands: `buyofu dictionary` (the motion-word dictionary's
//! entries) and `buyofu words` (its vocabulary). They open the database directly, like the
//! other `--db` commands; the stored dictionary is caught up with the motions (or built)
//! first, so that what they show is what a search would use.

use anyhow::Context;
use buyofu::dictionary::{Dictionary, SyncReport, DEFAULT_THRESHOLD};
use buyofu::part::Part;
use buyofu::store::Store;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct DictionaryArgs {
    #[command(subcommand)]
    pub action: Option<DictionaryAction>,
    /// Database directory (offline); without it, the daemon answers (entries, `rebuild`).
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// Rebuild the dictionary from every teacher motion (replacing the stored one).
    #[arg(long)]
    rebuild: bool,
    /// JSON: an array of entries (--db), the daemon's reply (DICTIONARY, or the rebuild's ACK).
    #[arg(long, global = true)]
    pub json: bool,
    /// Variance threshold in levels²: an element keeps its mean below it, else '-'.
    #[arg(long, default_value_t = DEFAULT_THRESHOLD)]
    threshold: f64,
    /// Only this part (head, right_arm, left_arm, trunk, legs).
    #[arg(long)]
    pub part: Option<Part>,
}

#[derive(clap::Args)]
pub struct WordsArgs {
    /// Database directory (offline); without it, the daemon's query socket answers.
    #[arg(long)]
    pub db: Option<PathBuf>,
    /// JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

#[derive(clap::Subcommand, Clone, Copy)]
pub enum DictionaryAction {
    /// Rebuild the dictionary from every teacher motion (in the daemon without --db).
    Rebuild,
}

fn db_of(db: &Option<PathBuf>) -> anyhow::Result<&Path> {
    db.as_deref().context("--db DIR is needed here")
}

fn open(db: &Path, rebuild: bool, threshold: f64) -> anyhow::Result<(Store, Dictionary, SyncReport)> {
    anyhow::ensure!(threshold.is_finite() && threshold >= 0.0, "--threshold {threshold}: must be a number ≥ 0");
    let store = crate::offline::open_store(db)?;
    let (dict, report) = if rebuild {
        let d = Dictionary::rebuild(&store, threshold).context("rebuilding the motion-word dictionary")?;
        (d, SyncReport { rebuilt: Some("--rebuild".into()), ..Default::default() })
    } else {
        Dictionary::open_report(&store, threshold).context("opening the motion-word dictionary")?
    };
    for s in dict.skipped() {
        eprintln!("left out motion {}: {}", s.id, s.reason);
    }
    Ok((store, dict, report))
}

pub fn dictionary(a: DictionaryArgs) -> anyhow::Result<ExitCode> {
    quiet_broken_pipe(dictionary_to(a, &mut std::io::stdout().lock()))
}

/// Output cut short by the reader (`| head`) is not a failure.
fn quiet_broken_pipe(r: anyhow::Result<ExitCode>) -> anyhow::Result<ExitCode> {
    match r {
        Err(e) if e.downcast_ref::<std::io::Error>().is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe) => {
            Ok(ExitCode::SUCCESS)
        }
        r => r,
    }
}

fn dictionary_to(a: DictionaryArgs, out: &mut impl Write) -> anyhow::Result<ExitCode> {
    let rebuild = a.rebuild || matches!(a.action, Some(DictionaryAction::Rebuild));
    let (_store, dict, report) = open(db_of(&a.db)?, rebuild, a.threshold)?;
    let parts: Vec<Part> = a.part.map_or(Part::ALL.to_vec(), |p| vec![p]);
    let m = dict.params().m;
    if a.json {
        let rows = buyofu::daemon::json::dictionary_entries(&dict, &parts);
        writeln!(out, "{}", serde_json::Value::Array(rows))?;
    } else {
        writeln!(out, "{:<10} {:<32} {:>6} partial", "part", "entry", "count")?;
        for &part in &parts {
            for (e, s) in dict.entries(part) {
                writeln!(
                    out,
                    "{:<10} {:<32} {:>6} {}",
                    part.name(),
                    e.to_string(),
                    s.count,
                    s.partial(m, dict.threshold())
                )?;
            }
        }
    }
    let entries: usize = parts.iter().map(|&p| dict.entries(p).count()).sum();
    let teachers: u64 = parts.iter().map(|&p| dict.teacher_count(p)).sum();
    let how = match (&report.rebuilt, report.added + report.removed) {
        (Some(why), _) => format!("; rebuilt ({why})"),
        (None, 0) => String::new(),
        (None, _) => format!("; {} teacher motions added, {} subtracted since last time", report.added, report.removed),
    };
    eprintln!(
        "{entries} entries from {teachers} teacher motions (n = {}, m = {m}, threshold {} levels²){how}",
        dict.params().n,
        dict.threshold()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn words(a: WordsArgs) -> anyhow::Result<ExitCode> {
    quiet_broken_pipe(words_to(a, &mut std::io::stdout().lock()))
}

fn words_to(a: WordsArgs, out: &mut impl Write) -> anyhow::Result<ExitCode> {
    let (_store, dict, _) = open(db_of(&a.db)?, false, DEFAULT_THRESHOLD)?;
    let v = dict.vocabulary();
    if a.json {
        let rows: Vec<_> = v.iter().map(|(w, c)| serde_json::json!({ "word": w, "count": c })).collect();
        writeln!(out, "{}", serde_json::Value::Array(rows))?;
    } else {
        writeln!(out, "{:<24} {:>6}", "word", "count")?;
        for (w, c) in v.iter() {
            writeln!(out, "{w:<24} {c:>6}")?;
        }
    }
    eprintln!("{} motion words", v.len());
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use buyofu::key::Key;
    use buyofu::store::{BoundarySource, NameEntry, NewMotion, TakeSource};

    fn db() -> tempfile::TempDir {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let t = store
            .begin_take(
                "a",
                None,
                TakeSource::Live { port: "/dev/null".into() },
                None,
                &buyofu::site::SiteMap::default(),
                None,
            )
            .unwrap();
        for (part, name, key) in [
            (Part::RightArm, "SeikenChudanTsuki > ChudanYokoUke", "ABCDEABCDEABCDEABCDEABCDEABCDE"),
            (Part::RightArm, "SeikenChudanTsuki", "ABCDEABCDEABCDEABCDEABCDEABCDE"),
            (Part::Legs, "Kamae", "AAAAAAAAAAAAAAAAAAAAAAAAAAAAAA"),
        ] {
            store
                .add_motion(NewMotion {
                    take: t,
                    part,
                    start: 0,
                    end: 5,
                    source: BoundarySource::Label,
                    key: key.parse::<Key>().unwrap(),
                    values: Vec::new(),
                    name: Some(NameEntry { name: name.into(), uid: None, ms: 0 }),
                })
                .unwrap();
        }
        dir
    }

    #[test]
    fn dictionary_table_and_json() {
        let dir = db();
        let args = |json, part| DictionaryArgs {
            action: None,
            db: Some(dir.path().to_path_buf()),
            rebuild: false,
            json,
            threshold: DEFAULT_THRESHOLD,
            part,
        };
        let mut out = Vec::new();
        dictionary_to(args(false, None), &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("part") && lines[0].ends_with("partial"), "{text}");
        // 3 + 3 pairs for right_arm (chudan+tsuki shared), kamae for legs.
        assert_eq!(lines.len(), 1 + 6 + 1, "{text}");
        assert!(text.contains("chudan+tsuki") && text.contains("ABCDEABCDEABCDEABCDEABCDEABCDE"), "{text}");
        let mut out = Vec::new();
        dictionary_to(args(true, Some(Part::Legs)), &mut out).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert_eq!(
            v,
            serde_json::json!([{ "part": "legs", "words": ["kamae"], "count": 1, "formed": 1, "partial": "A".repeat(30) }])
        );
        let mut out = Vec::new();
        let mut a = args(false, Some(Part::RightArm));
        a.rebuild = true;
        dictionary_to(a, &mut out).unwrap();
        assert!(String::from_utf8(out).unwrap().contains("seiken+tsuki"));
    }

    #[test]
    fn words_table_and_json() {
        let dir = db();
        let mut out = Vec::new();
        words_to(WordsArgs { db: Some(dir.path().to_path_buf()), json: false }, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert!(text.lines().any(|l| l.split_whitespace().collect::<Vec<_>>() == ["chudan", "2"]), "{text}");
        let mut out = Vec::new();
        words_to(WordsArgs { db: Some(dir.path().to_path_buf()), json: true }, &mut out).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&out).unwrap();
        assert_eq!(v.as_array().unwrap().len(), 6);
        assert_eq!(v[0], serde_json::json!({ "word": "chudan", "count": 2 }));
    }

    #[test]
    fn errors_say_which_database() {
        let dir = tempfile::tempdir().unwrap();
        let store = Store::open(dir.path()).unwrap();
        let e = words_to(WordsArgs { db: Some(dir.path().to_path_buf()), json: false }, &mut Vec::new()).unwrap_err();
        assert!(format!("{e:#}").contains(&dir.path().display().to_string()), "{e:#}");
        drop(store);
        let a = DictionaryArgs {
            action: None,
            db: Some(dir.path().into()),
            rebuild: false,
            json: false,
            threshold: -1.0,
            part: None,
        };
        assert!(dictionary_to(a, &mut Vec::new()).unwrap_err().to_string().contains("threshold"));
    }
}
