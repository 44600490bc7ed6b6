//! `buyofu eval`: the paper's Table 1 on label files.
//!
//! The defaults are the settings a sweep over the Shorin-ryu sessions picked (README "Retrieval
//! evaluation": one setting for all rotations, so each rotation's database session took part in
//! the choice): n = 8, m = 9, both feet for the legs, hand and forearm for each arm, and `knn`
//! matching. `--n 5 --m 5 --legs right_foot --right-arm right_hand --left-arm left_hand` is the
//! paper's key. `--choose` picks key setting and mode instead on the teacher files alone
//! (leave-one-teacher-out over a grid; `buyofu::eval::choose`), then evaluates the database with
//! the choice.

use buyofu::dictionary::DEFAULT_THRESHOLD;
use buyofu::eval::choose::{self, Choice, Grid};
use buyofu::eval::{self, clips, continuous, Confusion, Report, Target};
use buyofu::pipeline::PipelineConfig;
use buyofu::poses::Compare;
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
    #[arg(long, default_value = "knn", value_parser = parse_mode, value_delimiter = ',', conflicts_with = "choose")]
    mode: Vec<Mode>,
    /// A part, or body (ranges all parts share); comma-separated or repeated.
    #[arg(long, default_value = "body", value_delimiter = ',')]
    part: Vec<Target>,
    /// Dictionary variance threshold, levels².
    #[arg(long, default_value_t = DEFAULT_THRESHOLD)]
    threshold: f64,
    /// Key sample points and levels.
    #[arg(long, default_value_t = 8, conflicts_with = "choose")]
    n: usize,
    #[arg(long, default_value_t = 9, conflicts_with = "choose")]
    m: u8,
    /// Representative sites of the legs, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "right_foot,left_foot", conflicts_with = "choose")]
    legs: Vec<Site>,
    /// Representative sites of the right arm, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "right_hand,right_forearm", conflicts_with = "choose")]
    right_arm: Vec<Site>,
    /// Representative sites of the left arm, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "left_hand,left_forearm", conflicts_with = "choose")]
    left_arm: Vec<Site>,
    /// Frame of head, arms and trunk: heading (default) or waist (the paper's).
    #[arg(long, default_value = "heading")]
    upper_frame: String,
    /// Also print (or, with --json, emit) the confusion matrix: true name × searched name
    /// (--clips: × the name each clip was given).
    #[arg(long)]
    confusion: bool,
    /// One JSON object per table (and per confusion matrix) a line; with --choose one object per
    /// --part: {"chosen":…,"sweep":[…],"report":{…}} (and "confusion" with --confusion).
    #[arg(long)]
    json: bool,
    /// Choose n, m, legs, arms and mode on the teacher files only: every grid setting scored by
    /// leave-one-teacher-out (each ordered pair of teacher files, one the teacher, the other
    /// searched, for the --part targets; score: mean of (recall + precision) / 2); the best,
    /// ties to smaller n, then m, then fewer sites, then the mode listed first, then evaluates
    /// the database with it. Needs ≥ 2 --teacher files.
    #[arg(long)]
    choose: bool,
    /// --choose: the sample points tried, comma-separated.
    #[arg(long, default_value = choose::DEFAULT_N, requires = "choose")]
    grid_n: String,
    /// --choose: the levels tried, comma-separated [default: 5,7,9; with --continuous
    /// 7,9,12,16].
    #[arg(long, requires = "choose")]
    grid_m: Option<String>,
    /// --choose: the legs' sites tried, alternatives separated by ';', sites by ','.
    #[arg(long, default_value = choose::DEFAULT_LEGS, requires = "choose")]
    grid_legs: String,
    /// --choose: the arms' segments tried (hand, forearm, upper_arm; each meaning that segment of
    /// both arms), alternatives separated by ';', segments by ','.
    #[arg(long, default_value = choose::DEFAULT_ARMS, requires = "choose")]
    grid_arms: String,
    /// --choose: the modes tried, comma-separated, in order of preference on ties.
    #[arg(long, default_value = choose::DEFAULT_MODES, requires = "choose")]
    grid_mode: String,
    /// Continuous takes: each --database file's clips joined into one take, boundaries
    /// detected (none supplied), every name searched as time ranges, hits scored by IoU
    /// (buyofu::eval::continuous).
    /// With --choose: n, m, legs and arms chosen on the teacher files alone (each setting's
    /// reject distance as `--reject teachers`), then the database evaluated with the winner.
    #[arg(long, conflicts_with = "confusion")]
    continuous: bool,
    /// --continuous: the IoU a hit needs with a truth range of its name.
    #[arg(long, default_value_t = 0.5, requires = "continuous")]
    iou: f32,
    /// --continuous: drop hits farther than this distance (mean level difference, or with
    /// poses the poses' distance); `teachers` (the
    /// default) chooses it on the teacher files alone (each ordered pair, one the teachers,
    /// the other joined and searched), `none` keeps every hit.
    #[arg(long, default_value = "teachers", requires = "continuous")]
    reject: String,
    /// --continuous: extra cut points every this many frames besides the detected
    /// boundaries (0: detected only).
    #[arg(long, default_value_t = continuous::Windows::default().grid, requires = "continuous")]
    grid: u64,
    /// --continuous: the most cut intervals one window spans.
    #[arg(long, default_value_t = continuous::Windows::default().max_cuts, requires = "continuous")]
    window_cuts: usize,
    /// Pre-cut clips through the range search (buyofu::eval::clips): each database clip keyed
    /// whole and named after its nearest teacher clip, whatever its length.
    /// With --choose: n, m, legs, arms (and with --travel teachers the travel weight) chosen
    /// on the teacher files alone, each teacher file searched with the others.
    #[arg(long, conflicts_with = "continuous")]
    clips: bool,
    /// --clips, --continuous: how much the body's travel weighs beside the keys (mean level
    /// difference per m/s and per radian of turn; 0: the keys alone), or `teachers`: chosen
    /// among --grid-travel on the teacher files alone (--clips: each teacher file searched
    /// with the others; --continuous --choose: one more dimension of the key grid).
    #[arg(long, default_value = "0")]
    travel: String,
    /// --travel teachers: the weights tried, comma-separated.
    #[arg(long, default_value = clips::DEFAULT_TRAVEL_GRID)]
    grid_travel: String,
    /// --clips, --continuous: what a window or clip is compared with a teacher by: `keys`
    /// (the paper's keys, mean level difference), `poses` (the key sites' samples unquantized,
    /// buyofu::poses), or `teachers`: both tried with every other setting, chosen on the
    /// teacher files alone (as --travel teachers).
    #[arg(long, value_enum, default_value_t = CompareArg::Keys)]
    compare: CompareArg,
    /// --compare poses or teachers: what a radian between two orientations weighs beside a
    /// metre [default: 0.2].
    #[arg(long)]
    rotation: Option<f32>,
    /// --compare poses or teachers: how many sample points a pose may be matched away from
    /// its own [default: 1].
    #[arg(long)]
    warp: Option<usize>,
}

/// `--compare`: keys, poses, or either as the teacher files choose.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum CompareArg {
    Keys,
    Poses,
    Teachers,
}

/// The comparisons `--compare` asks for: each config of the key grid as `keys`, as `poses`
/// (m does not matter to poses, so settings differing only in m are tried once), or both
/// (`teachers`, keys first).
fn comparisons(a: &Args, configs: Vec<PipelineConfig>) -> anyhow::Result<Vec<PipelineConfig>> {
    let mut out = match a.compare {
        CompareArg::Keys if a.rotation.is_some() || a.warp.is_some() => {
            anyhow::bail!("--rotation and --warp weigh poses: add --compare poses or --compare teachers")
        }
        CompareArg::Keys => return Ok(configs),
        CompareArg::Poses => Vec::new(),
        CompareArg::Teachers => configs.clone(),
    };
    let rotation = a.rotation.unwrap_or(buyofu::pipeline::DEFAULT_ROTATION);
    if !(rotation.is_finite() && rotation >= 0.0) {
        anyhow::bail!("--rotation {rotation}: a weight of 0 or more");
    }
    let warp = a.warp.unwrap_or(buyofu::pipeline::DEFAULT_WARP);
    let mut seen = std::collections::BTreeSet::new();
    for c in &configs {
        let p = PipelineConfig { compare: Compare::Poses, rotation, warp, ..c.clone() };
        if seen.insert(continuous::key_text(&p)) {
            out.push(p);
        }
    }
    Ok(out)
}

/// A comma-separated list of weights ≥ 0.
fn weights(flag: &str, text: &str) -> anyhow::Result<Vec<f32>> {
    text.split(',')
        .map(|x| match x.trim().parse::<f32>() {
            Ok(w) if w.is_finite() && w >= 0.0 => Ok(w),
            _ => anyhow::bail!("{flag} {text}: weights of 0 or more, comma-separated"),
        })
        .collect()
}

/// `--travel`: a weight, or None for `teachers`.
fn travel_of(a: &Args) -> anyhow::Result<Option<f32>> {
    match a.travel.as_str() {
        "teachers" => Ok(None),
        x => match x.parse::<f32>() {
            Ok(w) if w.is_finite() && w >= 0.0 => Ok(Some(w)),
            _ => anyhow::bail!("--travel {x}: a weight of 0 or more, or `teachers`"),
        },
    }
}

fn travel_grid(a: &Args) -> anyhow::Result<Vec<f32>> {
    weights("--grid-travel", &a.grid_travel)
}

/// `ranked` alone retrieves, for each name, as many motions as it appears (R).
fn parse_mode(s: &str) -> Result<Mode, String> {
    eval::parse_mode(s).map_err(|e| e.to_string())
}

pub fn run(a: Args) -> anyhow::Result<ExitCode> {
    let upper_frame = match a.upper_frame.as_str() {
        "heading" => buyofu::standardize::UpperFrame::Heading,
        "waist" => buyofu::standardize::UpperFrame::Waist,
        other => anyhow::bail!("--upper-frame {other}: heading or waist"),
    };
    let travel = travel_of(&a)?;
    let mut cfg = PipelineConfig { upper_frame, travel: travel.unwrap_or(0.0), ..PipelineConfig::default() };
    if travel.is_none() && !(a.clips || (a.continuous && a.choose)) {
        anyhow::bail!("--travel teachers needs --clips or --continuous --choose");
    }
    if a.compare == CompareArg::Teachers && !(a.clips || (a.continuous && a.choose)) {
        anyhow::bail!("--compare teachers needs --clips or --continuous --choose");
    }
    if a.compare != CompareArg::Keys && !(a.clips || a.continuous) {
        anyhow::bail!("--compare: only --clips and --continuous compare by poses");
    }
    if a.choose && a.continuous {
        return run_continuous_choose(&a, cfg);
    }
    if a.choose && a.clips {
        return run_clips(&a, cfg, true);
    }
    if a.choose {
        return run_choose(a, cfg);
    }
    cfg.n = a.n;
    cfg.m = a.m;
    cfg.sites.legs = a.legs.clone();
    cfg.sites.right_arm = a.right_arm.clone();
    cfg.sites.left_arm = a.left_arm.clone();
    if a.continuous {
        // --compare keys or poses here (teachers needs --choose): one setting.
        let one = comparisons(&a, vec![cfg])?;
        return run_continuous(&a, &one[0]);
    }
    if a.clips {
        return run_clips(&a, cfg, false);
    }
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

/// `--continuous`: range search in joined takes, scored by IoU.
/// `--continuous --choose`: the key setting chosen on the teacher files, then the database
/// evaluated with it; with `--json` one object `{"chosen":…,"sweep":[…],"report":{…}}`.
fn run_continuous_choose(a: &Args, base: PipelineConfig) -> anyhow::Result<ExitCode> {
    if a.reject != "teachers" {
        anyhow::bail!("--continuous --choose chooses the reject distance on the teacher files: drop --reject");
    }
    let grid_m = a.grid_m.as_deref().unwrap_or(continuous::DEFAULT_GRID_M);
    let grid = Grid::parse(&a.grid_n, grid_m, &a.grid_legs, &a.grid_arms, &a.grid_mode)?;
    let travels = if travel_of(a)?.is_none() { travel_grid(a)? } else { vec![base.travel] };
    let configs = comparisons(a, grid.keys().iter().map(|k| k.apply(&base)).collect())?;
    let candidates: Vec<PipelineConfig> =
        configs.iter().flat_map(|c| travels.iter().map(move |&t| PipelineConfig { travel: t, ..c.clone() })).collect();
    let total = candidates.len();
    eprintln!("choosing on the {} teacher files only: {total} key settings", a.teacher.len());
    let model = buyofu::standardize::StandardModel::default();
    let windows = continuous::Windows { grid: a.grid, max_cuts: a.window_cuts };
    let mut done = 0;
    let (best, sweep) = continuous::choose(&a.teacher, &candidates, &model, a.iou, windows, |c| {
        done += 1;
        eprintln!("setting {done} of {total}: {} score {:.4}", c.key, c.score);
    })?;
    let reject = sweep[best].reject.map_or(continuous::Reject::None, continuous::Reject::At);
    let report =
        continuous::evaluate(&a.teacher, &a.database, &candidates[best], &model, a.iou, reject, windows, |_, _| {})?;
    if a.json {
        println!("{}", serde_json::json!({ "chosen": sweep[best], "sweep": sweep, "report": report }));
        return Ok(ExitCode::SUCCESS);
    }
    println!("chosen on the teachers: {} (score {:.4})", sweep[best].key, sweep[best].score);
    print_continuous(&report);
    Ok(ExitCode::SUCCESS)
}

/// `--clips`: pre-cut clips named by their nearest teacher clip. With `--choose` (the key
/// grid) or `--travel teachers` (the travel grid), the setting is chosen first on the teacher
/// files alone; with `--json` then one object `{"chosen":…,"sweep":[…],"report":{…}}`.
fn run_clips(a: &Args, base: PipelineConfig, keys: bool) -> anyhow::Result<ExitCode> {
    let model = buyofu::standardize::StandardModel::default();
    let travels = if travel_of(a)?.is_none() { travel_grid(a)? } else { vec![base.travel] };
    let configs: Vec<PipelineConfig> = if keys {
        let grid_m = a.grid_m.as_deref().unwrap_or(choose::DEFAULT_M);
        Grid::parse(&a.grid_n, grid_m, &a.grid_legs, &a.grid_arms, &a.grid_mode)?
            .keys()
            .iter()
            .map(|k| k.apply(&base))
            .collect()
    } else {
        vec![base]
    };
    let configs = comparisons(a, configs)?;
    let candidates: Vec<PipelineConfig> =
        configs.iter().flat_map(|c| travels.iter().map(move |&t| PipelineConfig { travel: t, ..c.clone() })).collect();
    let (best, sweep) = if candidates.len() > 1 {
        let total = candidates.len();
        eprintln!("choosing on the {} teacher files only: {total} settings", a.teacher.len());
        let mut done = 0;
        let (best, sweep) = clips::choose(&a.teacher, &candidates, &model, |c| {
            done += 1;
            eprintln!("setting {done} of {total}: {} score {:.4}", c.key, c.score);
        })?;
        (best, Some(sweep))
    } else {
        (0, None)
    };
    let (report, confusion) = clips::evaluate(&a.teacher, &a.database, &candidates[best], &model, |path, n| {
        eprintln!("searched {}: {n} clips", path.display());
    })?;
    let confusion = a.confusion.then_some(confusion);
    if a.json {
        match &sweep {
            Some(s) => {
                let mut o = serde_json::json!({ "chosen": s[best], "sweep": s, "report": report });
                if let Some(c) = &confusion {
                    o["confusion"] = serde_json::to_value(c)?;
                }
                println!("{o}");
            }
            None => {
                println!("{}", serde_json::to_string(&report)?);
                if let Some(c) = &confusion {
                    println!("{}", serde_json::to_string(c)?);
                }
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(s) = &sweep {
        println!("chosen on the teachers: {} (score {:.4})", s[best].key, s[best].score);
    }
    print_continuous(&report);
    if let Some(c) = &confusion {
        print_confusion(c);
    }
    Ok(ExitCode::SUCCESS)
}

fn run_continuous(a: &Args, cfg: &PipelineConfig) -> anyhow::Result<ExitCode> {
    let model = buyofu::standardize::StandardModel::default();
    let reject = match a.reject.as_str() {
        "teachers" => continuous::Reject::Teachers,
        "none" => continuous::Reject::None,
        x => continuous::Reject::At(
            x.parse().map_err(|_| anyhow::anyhow!("--reject {x}: a distance, `teachers` or `none`"))?,
        ),
    };
    let windows = continuous::Windows { grid: a.grid, max_cuts: a.window_cuts };
    let report =
        continuous::evaluate(&a.teacher, &a.database, cfg, &model, a.iou, reject, windows, |path, windows| {
            eprintln!("searched {}: {windows} windows keyed", path.display());
        })?;
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
        return Ok(ExitCode::SUCCESS);
    }
    print_continuous(&report);
    Ok(ExitCode::SUCCESS)
}

fn print_continuous(report: &continuous::ContinuousReport) {
    println!("key: {}", report.key);
    println!(
        "continuous: {} takes, {} frames, {} cut points; hit correct at IoU >= {}; reject distance {}",
        report.takes,
        report.frames,
        report.cuts,
        report.iou,
        report.reject.map_or("none".to_string(), |t| format!("{t:.3}"))
    );
    println!("{:<34} {:>6} {:>9} {:>7} {:>6} {:>6}", "name", "appear", "retrieved", "correct", "faults", "AP");
    for r in &report.rows {
        println!(
            "{:<34} {:>6} {:>9} {:>7} {:>6} {:>6.3}",
            r.name, r.appearances, r.retrieved, r.correct, r.faults, r.ap
        );
    }
    println!("recall {:.3}  precision {:.3}  mAP {:.3}", report.recall, report.precision, report.map);
}

/// `--choose`: the sweep on the teacher files, then the evaluation of the database with its winner.
fn run_choose(a: Args, base: PipelineConfig) -> anyhow::Result<ExitCode> {
    let grid_m = a.grid_m.as_deref().unwrap_or(choose::DEFAULT_M);
    let grid = Grid::parse(&a.grid_n, grid_m, &a.grid_legs, &a.grid_arms, &a.grid_mode)?;
    eprintln!(
        "choosing on the {} teacher files only: {} key settings × {} modes, one import per key setting and ordered pair",
        a.teacher.len(),
        grid.keys().len(),
        grid.modes.len()
    );
    // The choice sees the teacher files only; the database is first read below.
    let choice = choose::choose(&a.teacher, &a.part, &grid, &base, a.threshold, |p| {
        eprintln!("setting {} of {}: {} ({:.1} s elapsed)", p.done, p.total, p.key, p.elapsed.as_secs_f64());
    })?;
    let chosen = choice.chosen();
    let prepared = eval::prepare(&a.teacher, &a.database, &chosen.key.apply(&base), a.threshold)?;
    if !a.json {
        print_choice(&choice, &a.part);
    }
    for &part in &a.part {
        let report = prepared.score(part, chosen.mode)?;
        let confusion = if a.confusion { Some(prepared.confusion(part, chosen.mode)?) } else { None };
        if a.json {
            let mut obj = serde_json::json!({ "chosen": chosen, "sweep": choice.sweep, "report": report });
            if let Some(c) = &confusion {
                obj["confusion"] = serde_json::to_value(c)?;
            }
            println!("{obj}");
        } else {
            print_table(&report);
            if let Some(c) = &confusion {
                print_confusion(c);
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

fn print_choice(c: &Choice, parts: &[Target]) {
    let parts: Vec<String> = parts.iter().map(Target::to_string).collect();
    println!(
        "chosen on the teacher files only ({} ordered pairs, part {}): {}, score {:.4}",
        c.pairs,
        parts.join(","),
        c.chosen(),
        c.chosen().score
    );
    println!(
        "sweep, top {} of {} (score: mean over pairs of (recall + precision) / 2):",
        c.sweep.len().min(10),
        c.sweep.len()
    );
    for (i, s) in c.sweep.iter().take(10).enumerate() {
        println!("{:>3}  {:.4}  {s}", i + 1, s.score);
    }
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
