//! `buyofu eval`: the paper's Table 1 on label files.
//!
//! The defaults are the settings chosen on teacher data only for the Shorin-ryu clips
//! (`eval/run.sh`, README "Retrieval evaluation"): n = 8, m = 9, both feet for the legs, hand and
//! forearm for each arm, and `knn` matching. `--n 5 --m 5 --legs right_foot --right-arm right_hand
//! --left-arm left_hand` is the paper's key.

use buyofu::dictionary::DEFAULT_THRESHOLD;
use buyofu::eval::{self, Confusion, Report, Target};
use buyofu::pipeline::PipelineConfig;
use buyofu::search::Mode;
use buyofu::site::Site;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// Teacher label files: their names build the dictionary (repeatable).
    #[arg(long, required = true)]
    teacher: Vec<PathBuf>,
    /// Database label files: searched; their names are only the ground truth (repeatable).
    #[arg(long, required = true)]
    database: Vec<PathBuf>,
    /// exact, within:K, ranked:K, ranked (K = the name's appearances), nearest[:R], knn[:K];
    /// comma-separated or repeated for several tables from one import.
    #[arg(long, default_value = "knn", value_parser = parse_mode, value_delimiter = ',')]
    mode: Vec<Mode>,
    /// A part, or body (ranges all parts share); comma-separated or repeated.
    #[arg(long, default_value = "body", value_delimiter = ',')]
    part: Vec<Target>,
    /// Dictionary variance threshold, levels².
    #[arg(long, default_value_t = DEFAULT_THRESHOLD)]
    threshold: f64,
    /// Key sample points and levels.
    #[arg(long, default_value_t = 8)]
    n: usize,
    #[arg(long, default_value_t = 9)]
    m: u8,
    /// Representative sites of the legs, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "right_foot,left_foot")]
    legs: Vec<Site>,
    /// Representative sites of the right arm, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "right_hand,right_forearm")]
    right_arm: Vec<Site>,
    /// Representative sites of the left arm, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "left_hand,left_forearm")]
    left_arm: Vec<Site>,
    /// Frame of head, arms and trunk: heading (default) or waist (the paper's).
    #[arg(long, default_value = "heading")]
    upper_frame: String,
    /// Also print (or, with --json, emit) the confusion matrix: true name × searched name.
    #[arg(long)]
    confusion: bool,
    /// One JSON object per table (and per confusion matrix) a line.
    #[arg(long)]
    json: bool,
}

/// `ranked` alone retrieves, for each name, as many motions as it appears (R).
fn parse_mode(s: &str) -> Result<Mode, String> {
    if s == "ranked" {
        return Ok(Mode::Ranked(0));
    }
    s.parse().map_err(|e: buyofu::search::ModeError| e.to_string())
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut cfg = PipelineConfig { n: a.n, m: a.m, ..PipelineConfig::default() };
    cfg.sites.legs = a.legs.clone();
    cfg.sites.right_arm = a.right_arm.clone();
    cfg.sites.left_arm = a.left_arm.clone();
    cfg.upper_frame = match a.upper_frame.as_str() {
        "heading" => buyofu::standardize::UpperFrame::Heading,
        "waist" => buyofu::standardize::UpperFrame::Waist,
        other => anyhow::bail!("--upper-frame {other}: heading or waist"),
    };
    let prepared = eval::prepare(&a.teacher, &a.database, &cfg, a.threshold)?;
    for &mode in &a.mode {
        for &part in &a.part {
            let report = prepared.score(part, mode)?;
            let confusion = if a.confusion { Some(prepared.confusion(part, mode)?) } else { None };
            if a.json {
                println!("{}", serde_json::to_string(&report)?);
                if let Some(c) = &confusion {
                    println!("{}", serde_json::to_string(c)?);
                }
            } else {
                print_table(&report);
                if let Some(c) = &confusion {
                    print_confusion(c);
                }
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_table(r: &Report) {
    println!("mode {}, part {}", r.mode, r.part);
    println!("{:<32} {:>11} {:>9} {:>7} {:>6}", "name", "appearances", "retrieved", "correct", "faults");
    let (mut a, mut re, mut c, mut f) = (0, 0, 0, 0);
    for row in &r.rows {
        println!("{:<32} {:>11} {:>9} {:>7} {:>6}", row.name, row.appearances, row.retrieved, row.correct, row.faults);
        a += row.appearances;
        re += row.retrieved;
        c += row.correct;
        f += row.faults;
    }
    println!("{:<32} {:>11} {:>9} {:>7} {:>6}", "total", a, re, c, f);
    print!("recall {:.3}, precision {:.3}", r.recall, r.precision);
    if let (Some(p), Some(m)) = (r.p_at_r, r.map) {
        print!(", precision at R {p:.3}, mAP {m:.3}");
    }
    println!();
}

/// Rows: true names; columns: the searched names, numbered as the rows; then the items no
/// search retrieved.
fn print_confusion(c: &Confusion) {
    println!("confusion, mode {}, part {}: rows true name, columns searched name (row numbers)", c.mode, c.part);
    print!("{:<28}", "");
    for i in 0..c.names.len() {
        print!("{:>4}", i + 1);
    }
    println!("  none");
    for (i, (n, row)) in c.names.iter().zip(&c.counts).enumerate() {
        print!("{:>2} {:<25}", i + 1, n);
        for v in row {
            if *v == 0 {
                print!("{:>4}", ".");
            } else {
                print!("{v:>4}");
            }
        }
        println!("{:>6}", c.missed[i]);
    }
}
