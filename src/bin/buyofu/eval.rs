//! `buyofu eval`: the paper's Table 1 on label files.

use buyofu::dictionary::DEFAULT_THRESHOLD;
use buyofu::eval::{self, Report, Target};
use buyofu::pipeline::PipelineConfig;
use buyofu::search::Mode;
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
    /// exact, within:K, ranked:K (ranked:0 = as many as the name appears), nearest[:R].
    #[arg(long, default_value = "exact")]
    mode: Mode,
    /// A part, or body (ranges all parts share).
    #[arg(long, default_value = "body")]
    part: Target,
    /// Dictionary variance threshold, levels².
    #[arg(long, default_value_t = DEFAULT_THRESHOLD)]
    threshold: f64,
    /// Key sample points and levels.
    #[arg(long, default_value_t = 5)]
    n: usize,
    #[arg(long, default_value_t = 5)]
    m: u8,
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let cfg = PipelineConfig { n: a.n, m: a.m, ..PipelineConfig::default() };
    let prepared = eval::prepare(&a.teacher, &a.database, &cfg, a.threshold)?;
    let report = prepared.score(a.part, a.mode)?;
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        print_table(&report);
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
