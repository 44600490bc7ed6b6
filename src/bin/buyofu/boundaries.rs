//! `buyofu eval-boundaries`: boundary F1 of the detector, per part and overall, on the
//! synthetic performer's truth and on the Shorin-ryu sessions joined from their cut clips
//! (see `buyofu::segment::eval` for what is true where).

use anyhow::Context;
use buyofu::segment::eval::{self, EvalOptions, SetReport};
use buyofu::segment::DetectorConfig;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// The data folder holding `hachaj-shorinryu-techniques` (default: $BUYOFU_DATA, else
    /// ../shared/data beside the source tree); synthetic only when it is absent.
    #[arg(long)]
    data: Option<PathBuf>,
    /// Tolerance in frames of 30 fps.
    #[arg(long, default_value_t = 5)]
    tol: u64,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    json: bool,
    /// Detector configuration (TOML; fields not given keep their defaults).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Seeds of the synthetic katas (comma-separated); 1–4 were tuned on, others are
    /// reported as held out.
    #[arg(long, value_delimiter = ',', default_value = "1,2,3,4,5,6,7,8")]
    seeds: Vec<u64>,
    /// Sensor noise on the synthetic takes, in multiples of 1 mm and 0.1° (the
    /// simulator's --noise unit).
    #[arg(long, default_value_t = 0.0)]
    noise: f32,
    /// Synthetic actor presets (comma-separated).
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    actors: Vec<u32>,
}

fn data_dir(given: Option<PathBuf>) -> Option<PathBuf> {
    let dir = given
        .or_else(|| std::env::var_os("BUYOFU_DATA").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/data")));
    if dir.join("hachaj-shorinryu-techniques").is_dir() {
        Some(dir)
    } else {
        eprintln!("skipping: no hachaj-shorinryu-techniques in {} (synthetic only)", dir.display());
        None
    }
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let cfg = match &a.config {
        None => DetectorConfig::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p).with_context(|| format!("{}", p.display()))?;
            toml::from_str(&text).with_context(|| format!("{}", p.display()))?
        }
    };
    let opts = EvalOptions {
        cfg,
        tol: a.tol,
        actors: a.actors,
        seeds: a.seeds,
        noise: a.noise,
        data: data_dir(a.data),
        ..EvalOptions::default()
    };
    let started = std::time::Instant::now();
    let sets = eval::run(&opts)?;
    let seconds = started.elapsed().as_secs_f64();
    if a.json {
        let v = serde_json::json!({
            "class": "eval-boundaries",
            "fps": eval::FPS,
            "tol": opts.tol,
            "config": opts.cfg,
            "actors": opts.actors,
            "seeds": opts.seeds,
            "noise": opts.noise,
            "sets": sets,
            "seconds": seconds,
        });
        println!("{v}");
    } else {
        println!("boundary F1 at ±{} frames of {} fps", opts.tol, eval::FPS);
        for s in &sets {
            print_set(s);
        }
        println!("({seconds:.1} s)");
    }
    Ok(ExitCode::SUCCESS)
}

fn print_set(s: &SetReport) {
    println!();
    println!("{} ({}; {} takes, {} frames)", s.name, s.role, s.takes, s.frames);
    println!(
        "  {:<10} {:>5} {:>5} {:>5} {:>6} {:>6} {:>6} {:>7} {:>7}",
        "part", "tp", "fp", "fn", "prec", "recall", "f1", "offset", "ignored"
    );
    let row = |name: &str, sc: &buyofu::segment::f1::Score, off: Option<f64>, ign: Option<u64>| {
        let off = off.map_or(String::new(), |o| format!("{o:+.2}"));
        let ign = ign.map_or(String::new(), |i| i.to_string());
        println!(
            "  {:<10} {:>5} {:>5} {:>5} {:>6.3} {:>6.3} {:>6.3} {:>7} {:>7}",
            name, sc.tp, sc.fp, sc.fn_, sc.precision, sc.recall, sc.f1, off, ign
        );
    };
    for p in &s.parts {
        row(p.part.name(), &p.score, Some(p.mean_offset), Some(p.ignored));
    }
    row("overall", &s.overall, None, None);
    if let Some(pooled) = &s.pooled {
        row("pooled", pooled, None, None);
    }
}
