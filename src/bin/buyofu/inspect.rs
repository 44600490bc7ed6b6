//! `buyofu inspect`: the joint tree of recorded files and where the 15 sites go on them.

use buyofu::inspect;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args)]
pub struct Args {
    /// BVH files, or AMC files with --skeleton.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// The ASF skeleton of AMC files.
    #[arg(long, value_name = "FILE.asf")]
    skeleton: Option<PathBuf>,
    /// Frames per second of the files (over a header's Frame Time; AMC default 120).
    #[arg(long)]
    fps: Option<f32>,
    /// The user's own site mapping over the matcher's (see README, "Files from other tools").
    #[arg(long, value_name = "FILE.toml")]
    sites: Option<PathBuf>,
    /// One JSON object per file, one a line.
    #[arg(long)]
    json: bool,
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let mut failed = 0;
    for f in &a.files {
        let r = inspect::inspect(f, a.skeleton.as_deref(), a.fps, a.sites.as_deref());
        failed += usize::from(!r.ok);
        if a.json {
            println!("{}", serde_json::to_string(&r)?);
        } else {
            print!("{}", r.text());
        }
    }
    if failed > 0 {
        eprintln!("{failed} of {} files cannot be imported", a.files.len());
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
