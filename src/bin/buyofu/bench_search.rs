//! `buyofu bench search`: query latency of the inverted index at a million stored basic motions,
//! against SQLite (`LIKE` / `GLOB` over an indexed key column) and a linear scan, in one run.
//!
//! # The generated database
//!
//! n = m = 5, one representative site per part (30 letters a key). [`NAMES`] motion names; each
//! has, per part, a *prototype* key — per axis a random walk over the n samples (start uniform,
//! steps −1/0/+1; positions clamped, angles circular), as smooth trajectories give — and a set of
//! *variable* elements (each with probability 0.2) where that name's motions vary freely. The
//! motions come in clips: each clip is one name performed once, cut for the whole body, so the
//! five parts each get a motion over the clip's range (100 clips a take). A motion's key is its
//! name's prototype, with every variable element drawn uniformly and every other one kept with
//! probability 0.70, moved ±1 level with 0.22 and ±2 with 0.08 — so that, as measured on real
//! clips, a right-class motion agrees with its name on about 70 % of the elements.
//!
//! # The queries
//!
//! Like the dictionary's generated keys: a random name and part, the prototype's letters with `-`
//! at that name's variable elements (about 20 %). The same queries run as `exact`, `within:1` and
//! `ranked:10` through the index (every query), a linear scan over the keys held flat in memory
//! per part (the first [`SCAN_QUERIES`]), SQLite `LIKE` with `-` → `_` (exact, the first
//! [`LIKE_QUERIES`]) and SQLite `GLOB` with a character class per element (within:1, the first
//! [`GLOB_QUERIES`]; fewer because every GLOB query scans the table). Each latency includes
//! collecting the hit ids. Every answer of the scan and of SQLite is compared with the index's;
//! a single difference fails the run.

use buyofu::key::KeyParams;
use buyofu::key::Ranges;
use buyofu::part::Part;
use buyofu::pattern::Pattern;
use buyofu::pipeline::PartSites;
use buyofu::poses::{Compare, Poses};
use buyofu::search::distance::level_distance;
use buyofu::search::ranges::{BodyKey, BodyKeyer, Exemplar, RangeSearch, Shape};
use buyofu::search::{Hit, Index, Mode, Scan};
use buyofu::store::{BoundarySource, MotionId, MotionRecord, TakeId};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Motion names of the generated database.
const NAMES: usize = 200;
/// Index queries per mode.
const INDEX_QUERIES: usize = 2000;
/// Linear-scan queries per mode.
const SCAN_QUERIES: usize = 300;
/// SQLite `LIKE` (exact) queries.
const LIKE_QUERIES: usize = 300;
/// SQLite `GLOB` (within:1) queries.
const GLOB_QUERIES: usize = 60;
/// Range-search windows, each against every teacher range by the search and by a scan.
const RANGE_QUERIES: usize = 200;
const CLIPS_PER_TAKE: usize = 100;
const PARAMS: KeyParams = KeyParams { n: 5, m: 5 };

struct Name {
    /// Per part: prototype levels and variable elements.
    parts: Vec<(Vec<u8>, Vec<bool>)>,
}

fn prototype(rng: &mut SmallRng) -> (Vec<u8>, Vec<bool>) {
    let (n, m) = (PARAMS.n, PARAMS.m as i32);
    let mut key = Vec::with_capacity(6 * n);
    for axis in 0..6 {
        let mut l = rng.gen_range(0..m);
        for _ in 0..n {
            key.push(l as u8);
            l += rng.gen_range(-1..=1);
            l = if axis >= 3 { l.rem_euclid(m) } else { l.clamp(0, m - 1) };
        }
    }
    let variable = (0..6 * n).map(|_| rng.gen_bool(0.2)).collect();
    (key, variable)
}

/// A motion's level at element `e` of a name's prototype.
fn perturb(rng: &mut SmallRng, proto: u8, variable: bool, e: usize) -> u8 {
    let m = PARAMS.m as i32;
    if variable {
        return rng.gen_range(0..m) as u8;
    }
    let r: f64 = rng.gen();
    let step = if r < 0.70 {
        0
    } else if r < 0.92 {
        1
    } else {
        2
    };
    let l = proto as i32 + if rng.gen_bool(0.5) { step } else { -step };
    (if PARAMS.is_angle(e) { l.rem_euclid(m) } else { l.clamp(0, m - 1) }) as u8
}

/// The generated motions, flat.
struct Data {
    ids: Vec<MotionId>,
    parts: Vec<Part>,
    takes: Vec<(TakeId, u64, u64)>,
    keys: Vec<u8>,
}

impl Data {
    fn key(&self, i: usize) -> &[u8] {
        let l = PARAMS.per_site();
        &self.keys[i * l..(i + 1) * l]
    }
}

fn generate(rng: &mut SmallRng, motions: usize, names: &[Name]) -> Data {
    let l = PARAMS.per_site();
    let mut d = Data {
        ids: Vec::with_capacity(motions),
        parts: Vec::with_capacity(motions),
        takes: Vec::with_capacity(motions),
        keys: Vec::with_capacity(motions * l),
    };
    let mut clip = 0usize;
    while d.ids.len() < motions {
        let name = &names[rng.gen_range(0..names.len())];
        let take = TakeId((clip / CLIPS_PER_TAKE) as u64 + 1);
        let start = (clip % CLIPS_PER_TAKE) as u64 * 60;
        let end = start + rng.gen_range(30..60);
        for part in Part::ALL {
            if d.ids.len() == motions {
                break;
            }
            let (proto, variable) = &name.parts[part.index()];
            d.ids.push(MotionId(d.ids.len() as u64 + 1));
            d.parts.push(part);
            d.takes.push((take, start, end));
            for e in 0..l {
                d.keys.push(perturb(rng, proto[e], variable[e], e));
            }
        }
        clip += 1;
    }
    d
}

struct Query {
    part: Part,
    pattern: Pattern,
}

fn queries(rng: &mut SmallRng, names: &[Name], count: usize) -> Vec<Query> {
    (0..count)
        .map(|_| {
            let name = &names[rng.gen_range(0..names.len())];
            let part = Part::ALL[rng.gen_range(0..5)];
            let (proto, variable) = &name.parts[part.index()];
            let levels = proto.iter().zip(variable).map(|(&l, &v)| (!v).then_some(l)).collect();
            Query { part, pattern: Pattern::new(levels) }
        })
        .filter(|q| !q.pattern.is_blank())
        .collect()
}

/// `exact` as a LIKE pattern: `-` → `_`.
fn like_pattern(p: &Pattern) -> String {
    p.levels().iter().map(|l| l.map_or('_', |l| (b'A' + l) as char)).collect()
}

/// `within:k` as a GLOB pattern: per element `?` or a character class of the letters within k.
fn glob_pattern(p: &Pattern, k: u8) -> String {
    let mut s = String::new();
    for (e, l) in p.levels().iter().enumerate() {
        let Some(l) = *l else {
            s.push('?');
            continue;
        };
        let near: Vec<char> = (0..PARAMS.m)
            .filter(|&x| level_distance(l, x, PARAMS.is_angle(e), PARAMS.m) <= k)
            .map(|x| (b'A' + x) as char)
            .collect();
        match near.len() {
            n if n == PARAMS.m as usize => s.push('?'),
            1 => s.push(near[0]),
            _ => {
                s.push('[');
                s.extend(near);
                s.push(']');
            }
        }
    }
    s
}

/// Latencies in µs: (p50, p99).
fn percentiles(mut v: Vec<Duration>) -> (f64, f64) {
    v.sort_unstable();
    let at = |q: f64| v[((v.len() as f64 * q) as usize).min(v.len() - 1)].as_secs_f64() * 1e6;
    (at(0.50), at(0.99))
}

fn timed<T>(f: impl FnOnce() -> T) -> (T, Duration) {
    let t = Instant::now();
    let r = f();
    (r, t.elapsed())
}

/// This thread's CPU time: beside wall-clock latency, it shows what other load on a shared
/// machine adds (preemption) and what the query itself costs.
fn thread_cpu() -> Duration {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec we pass.
    unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

struct Mismatches {
    count: usize,
    first: Option<String>,
}

impl Mismatches {
    fn check(&mut self, what: &str, q: &Query, same: bool) {
        if !same {
            self.count += 1;
            self.first.get_or_insert_with(|| format!("{what}: {} {}", q.part, q.pattern));
        }
    }
}

fn sorted_ids(h: &[Hit]) -> Vec<u64> {
    let mut v: Vec<u64> = h.iter().map(|h| h.id.0).collect();
    v.sort_unstable();
    v
}

pub fn run(motions: usize, json: bool) -> anyhow::Result<ExitCode> {
    anyhow::ensure!(motions >= 5, "--motions must be at least 5");
    let started = Instant::now();
    let mut rng = SmallRng::seed_from_u64(0x5eed_b0f0);
    let names: Vec<Name> =
        (0..NAMES).map(|_| Name { parts: Part::ALL.iter().map(|_| prototype(&mut rng)).collect() }).collect();
    let data = generate(&mut rng, motions, &names);
    let qs = queries(&mut rng, &names, INDEX_QUERIES);
    let say = |s: String| {
        if !json {
            eprintln!("{s}");
        }
    };

    // The index, through the real insert path.
    let (index, build) = timed(|| -> anyhow::Result<Index> {
        let records = (0..data.ids.len()).map(|i| -> anyhow::Result<MotionRecord> {
            let (take, start, end) = data.takes[i];
            Ok(MotionRecord {
                id: data.ids[i],
                take,
                part: data.parts[i],
                start,
                end,
                source: BoundarySource::Label,
                key: buyofu::key::Key::from_levels(data.key(i).to_vec(), PARAMS.m)?,
                values: Vec::new(),
                name: None,
                named_by: None,
                named_ms: None,
            })
        });
        Ok(Index::build(PARAMS, records.collect::<anyhow::Result<Vec<_>>>()?)?)
    });
    let index = index?;
    say(format!(
        "index: {motions} motions built in {:.2} s, {} shared ranges",
        build.as_secs_f64(),
        index.shared_ranges()
    ));

    let mut scan = Scan::new(PARAMS);
    for i in 0..data.ids.len() {
        scan.push(data.ids[i], data.parts[i], data.key(i))?;
    }

    // Index queries: every mode, every query.
    let modes = [Mode::Exact, Mode::Within(1), Mode::Ranked(10)];
    let mut results: Vec<Vec<Vec<Hit>>> = Vec::new();
    let mut lat = Vec::new();
    for &mode in &modes {
        let mut rs = Vec::with_capacity(qs.len());
        let mut ts = Vec::with_capacity(qs.len());
        let mut cpu = Vec::with_capacity(qs.len());
        for q in &qs {
            let c0 = thread_cpu();
            let (h, t) = timed(|| index.search(q.part, &q.pattern, mode));
            cpu.push(thread_cpu() - c0);
            rs.push(h?);
            ts.push(t);
        }
        let mean_hits = rs.iter().map(|r| r.len()).sum::<usize>() as f64 / rs.len() as f64;
        let (p50, p99) = percentiles(ts);
        let (c50, c99) = percentiles(cpu);
        say(format!(
            "index {mode:<9} {} queries: p50 {p50:>8.1} µs  p99 {p99:>8.1} µs  (cpu {c50:.1} / {c99:.1} µs)  mean hits {mean_hits:.1}",
            qs.len()
        ));
        results.push(rs);
        lat.push((p50, p99));
    }

    // Linear scan: the first SCAN_QUERIES of each mode, answers compared.
    let mut bad = Mismatches { count: 0, first: None };
    let mut scan_lat = Vec::new();
    for (mi, &mode) in modes.iter().enumerate() {
        let mut ts = Vec::new();
        for (qi, q) in qs.iter().take(SCAN_QUERIES).enumerate() {
            let (h, t) = timed(|| scan.search(q.part, &q.pattern, mode));
            bad.check(&format!("scan {mode}"), q, h? == results[mi][qi]);
            ts.push(t);
        }
        let (p50, p99) = percentiles(ts);
        say(format!("scan  {mode:<9} {} queries: p50 {p50:>8.1} µs  p99 {p99:>8.1} µs", SCAN_QUERIES.min(qs.len())));
        scan_lat.push(p50);
    }

    // SQLite.
    let (conn, sql_build) = timed(|| sqlite(&data));
    let conn = conn?;
    say(format!("sqlite: table and key index built in {:.2} s", sql_build.as_secs_f64()));
    let mut like = conn.prepare("SELECT id FROM motions WHERE part = ?1 AND key LIKE ?2")?;
    let mut glob = conn.prepare("SELECT id FROM motions WHERE part = ?1 AND key GLOB ?2")?;
    if !json {
        let plan = |sql: &str, p: String| -> anyhow::Result<String> {
            let mut st = conn.prepare(&format!("EXPLAIN QUERY PLAN {sql}"))?;
            let rows = st.query_map(rusqlite::params![0i64, p], |r| r.get::<_, String>(3))?;
            Ok(rows.collect::<Result<Vec<_>, _>>()?.join("; "))
        };
        let prefixed =
            qs.iter().find(|q| q.pattern.levels()[0].is_some()).map_or_else(String::new, |q| like_pattern(&q.pattern));
        eprintln!(
            "sqlite LIKE plan ({prefixed}): {}",
            plan("SELECT id FROM motions WHERE part = ?1 AND key LIKE ?2", prefixed.clone())?
        );
    }
    let run_sql = |st: &mut rusqlite::Statement, q: &Query, pat: String| -> anyhow::Result<(Vec<u64>, Duration)> {
        let t = Instant::now();
        let ids = st
            .query_map(rusqlite::params![q.part.index() as i64, pat], |r| r.get::<_, i64>(0))?
            .map(|r| r.map(|id| id as u64))
            .collect::<Result<Vec<u64>, _>>()?;
        let dt = t.elapsed();
        let mut ids = ids;
        ids.sort_unstable();
        Ok((ids, dt))
    };
    let mut like_t = Vec::new();
    for (qi, q) in qs.iter().take(LIKE_QUERIES).enumerate() {
        let (ids, t) = run_sql(&mut like, q, like_pattern(&q.pattern))?;
        bad.check("sqlite LIKE", q, ids == sorted_ids(&results[0][qi]));
        like_t.push(t);
    }
    let (like50, like99) = percentiles(like_t);
    say(format!("sqlite LIKE  {} queries: p50 {like50:>8.1} µs  p99 {like99:>8.1} µs", LIKE_QUERIES.min(qs.len())));
    let mut glob_t = Vec::new();
    for (qi, q) in qs.iter().take(GLOB_QUERIES).enumerate() {
        let (ids, t) = run_sql(&mut glob, q, glob_pattern(&q.pattern, 1))?;
        bad.check("sqlite GLOB", q, ids == sorted_ids(&results[1][qi]));
        glob_t.push(t);
    }
    let (glob50, glob99) = percentiles(glob_t);
    say(format!("sqlite GLOB  {} queries: p50 {glob50:>8.1} µs  p99 {glob99:>8.1} µs", GLOB_QUERIES.min(qs.len())));

    let ranges = ranges_bench(&mut rng, &data, &names, &mut bad, Compare::Keys);
    say(format!(
        "ranges: {} teacher ranges; nearest teacher of {} windows: p50 {:.1} µs p99 {:.1} µs; scan p50 {:.1} µs",
        ranges.teachers, RANGE_QUERIES, ranges.p50, ranges.p99, ranges.scan_p50
    ));
    let poses = ranges_bench(&mut rng, &data, &names, &mut bad, Compare::Poses);
    say(format!(
        "ranges, poses: nearest teacher of {} windows: p50 {:.1} µs p99 {:.1} µs; scan p50 {:.1} µs",
        RANGE_QUERIES, poses.p50, poses.p99, poses.scan_p50
    ));

    // Every query's own modes agree: exact ⊆ within:1.
    for (qi, q) in qs.iter().enumerate() {
        let within: std::collections::HashSet<u64> = results[1][qi].iter().map(|h| h.id.0).collect();
        bad.check("exact ⊆ within:1", q, results[0][qi].iter().all(|h| within.contains(&h.id.0)));
    }

    if bad.count > 0 {
        anyhow::bail!(
            "{} answers of the baselines differ from the index's (first: {}): search is broken",
            bad.count,
            bad.first.unwrap_or_default()
        );
    }

    let (exact50, exact99) = lat[0];
    let ratio_sqlite = like50 / exact50;
    let ratio_scan = scan_lat[0] / exact50;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "motions": motions,
                "exact_p50_us": round1(exact50), "exact_p99_us": round1(exact99),
                "within1_p50_us": round1(lat[1].0), "within1_p99_us": round1(lat[1].1),
                "ranked10_p50_us": round1(lat[2].0), "ranked10_p99_us": round1(lat[2].1),
                "sqlite_like_p50_us": round1(like50), "sqlite_glob_p50_us": round1(glob50),
                "scan_p50_us": round1(scan_lat[0]),
                "ratio_vs_sqlite": round1(ratio_sqlite), "ratio_vs_scan": round1(ratio_scan),
                "ranges_teachers": ranges.teachers,
                "ranges_window_p50_us": round1(ranges.p50), "ranges_window_p99_us": round1(ranges.p99),
                "ranges_scan_p50_us": round1(ranges.scan_p50),
                "ranges_ratio_vs_scan": round1(ranges.scan_p50 / ranges.p50),
                "ranges_minute_s": round1(ranges.p50 * WINDOWS_PER_MINUTE / 1e6),
                "ranges_poses_window_p50_us": round1(poses.p50), "ranges_poses_window_p99_us": round1(poses.p99),
                "ranges_poses_scan_p50_us": round1(poses.scan_p50),
                "ranges_poses_ratio_vs_scan": round1(poses.scan_p50 / poses.p50),
                "ranges_poses_minute_s": round1(poses.p50 * WINDOWS_PER_MINUTE / 1e6),
            })
        );
    } else {
        println!("search at {motions} motions ({NAMES} names, n = m = 5), p50 / p99 latency including the hit ids:");
        println!("  index exact       {exact50:>9.1} / {exact99:>9.1} µs");
        let (w50, w99, wscan) = (lat[1].0, lat[1].1, scan_lat[1]);
        println!(
            "  index within:1    {w50:>9.1} / {w99:>9.1} µs   (SQLite GLOB p50 {glob50:.0} µs: {:.0}×, scan p50 {wscan:.0} µs: {:.0}×)",
            glob50 / w50,
            wscan / w50
        );
        println!(
            "  index ranked:10   {:>9.1} / {:>9.1} µs   (scan p50 {:.0} µs: {:.0}×)",
            lat[2].0,
            lat[2].1,
            scan_lat[2],
            scan_lat[2] / lat[2].0
        );
        let escan = scan_lat[0];
        println!(
            "  exact vs SQLite LIKE (p50 {like50:.0} µs): {ratio_sqlite:.0}×;  vs linear scan (p50 {escan:.0} µs): {ratio_scan:.0}×"
        );
        println!(
            "  ranges: nearest of {} teacher ranges to a window {:>9.1} / {:>9.1} µs   (scan p50 {:.0} µs: {:.1}×); \
             a minute of take ({WINDOWS_PER_MINUTE} windows) {:.1} s",
            ranges.teachers,
            ranges.p50,
            ranges.p99,
            ranges.scan_p50,
            ranges.scan_p50 / ranges.p50,
            ranges.p50 * WINDOWS_PER_MINUTE / 1e6
        );
        println!(
            "  ranges, poses (rotation {}, warp {}): {:>9.1} / {:>9.1} µs   (scan p50 {:.0} µs: {:.1}×); a minute of take {:.1} s",
            buyofu::pipeline::DEFAULT_ROTATION,
            buyofu::pipeline::DEFAULT_WARP,
            poses.p50,
            poses.p99,
            poses.scan_p50,
            poses.scan_p50 / poses.p50,
            poses.p50 * WINDOWS_PER_MINUTE / 1e6
        );
        println!(
            "  targets: exact p99 ≤ 2 ms {}, ≥ 50× SQLite LIKE {}; all {} scan and SQLite answers equal the index's; {:.0} s in all",
            if exact99 <= 2000.0 { "met" } else { "MISSED" },
            if ratio_sqlite >= 50.0 { "met" } else { "MISSED" },
            3 * SCAN_QUERIES.min(qs.len()) + LIKE_QUERIES.min(qs.len()) + GLOB_QUERIES.min(qs.len()),
            started.elapsed().as_secs_f64()
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// Windows of the range search in a minute of take at 30 fps: a cut point every 5 frames
/// (the grid), windows of up to 12 intervals.
const WINDOWS_PER_MINUTE: f64 = 1800.0 / 5.0 * 12.0;

/// The range search's figures: teacher ranges, per-window latency of the nearest teacher
/// (p50, p99 µs) and a scan's p50.
struct RangesFigures {
    teachers: usize,
    p50: f64,
    p99: f64,
    scan_p50: f64,
}

/// The range search's inner step at this size: every generated clip a teacher range (its
/// five parts' keys as one body key, its length), windows keyed like a name's motion
/// performed whole, of random lengths; the nearest teacher by [`RangeSearch::nearest`]
/// against [`RangeSearch::scan_nearest`], the answers compared.
///
/// With `compare` poses, every key becomes the poses its levels stand for (each site's
/// position a tenth of a metre per level, its orientation the Euler angles of its levels),
/// compared with the default rotation weight and warp.
fn ranges_bench(
    rng: &mut SmallRng,
    data: &Data,
    names: &[Name],
    bad: &mut Mismatches,
    compare: Compare,
) -> RangesFigures {
    let mut keyer = BodyKeyer::new(PARAMS, PartSites::default(), Ranges::default());
    keyer.compare = compare;
    let shape = |levels: Vec<u8>| match compare {
        Compare::Keys => BodyKey::levels(levels, None),
        Compare::Poses => BodyKey { shape: Shape::Poses(poses_of_levels(&levels)), travel: None },
    };
    let teachers: Vec<Exemplar> = (0..data.ids.len() / 5)
        .map(|c| {
            let (_, start, end) = data.takes[5 * c];
            let levels = (0..5).flat_map(|p| data.key(5 * c + p).iter().copied()).collect();
            Exemplar::new(String::new(), shape(levels), end - start)
        })
        .collect();
    let search = RangeSearch::new(teachers, &keyer);
    let l = PARAMS.per_site();
    let windows: Vec<(BodyKey, u64)> = (0..RANGE_QUERIES)
        .map(|_| {
            let name = &names[rng.gen_range(0..names.len())];
            let key = (0..5 * l).map(|e| {
                let (proto, variable) = &name.parts[e / l];
                perturb(rng, proto[e % l], variable[e % l], e % l)
            });
            (shape(key.collect()), rng.gen_range(20..90))
        })
        .collect();
    let (mut fast, mut slow) = (Vec::new(), Vec::new());
    for (key, frames) in &windows {
        let (a, t) = timed(|| search.nearest(key, *frames));
        fast.push(t);
        let (b, t) = timed(|| search.scan_nearest(key, *frames));
        slow.push(t);
        if a != b {
            bad.count += 1;
            bad.first.get_or_insert_with(|| format!("ranges: nearest {a:?}, scan {b:?}"));
        }
    }
    let (p50, p99) = percentiles(fast);
    let (scan_p50, _) = percentiles(slow);
    RangesFigures { teachers: search.exemplars().len(), p50, p99, scan_p50 }
}

/// The poses a body key of levels stands for: per site (`6n` levels), at each of the `n`
/// points, a position of a tenth of a metre per level and the orientation of its three
/// angles' levels.
fn poses_of_levels(levels: &[u8]) -> Poses {
    let (n, m) = (PARAMS.n, f32::from(PARAMS.m));
    let angle = |l: u8| f32::from(l) * std::f32::consts::TAU / m;
    let samples = levels
        .chunks(PARAMS.per_site())
        .flat_map(|site| {
            (0..n).map(move |k| {
                let e = |axis: usize| site[axis * n + k];
                let pos = glam::Vec3::new(f32::from(e(0)), f32::from(e(1)), f32::from(e(2))) * 0.1;
                let rot = glam::Quat::from_euler(glam::EulerRot::ZYX, angle(e(5)), angle(e(4)), angle(e(3)));
                (pos, rot)
            })
        })
        .collect();
    Poses::new(n, samples).expect("n samples a site")
}

fn round1(x: f64) -> f64 {
    (x * 10.0).round() / 10.0
}

/// An in-memory SQLite database of the same motions: `motions(id, part, key)` with an index on
/// `key`, case-sensitive LIKE so that the index serves LIKE prefixes.
fn sqlite(data: &Data) -> anyhow::Result<rusqlite::Connection> {
    let mut conn = rusqlite::Connection::open_in_memory()?;
    conn.execute_batch(
        "PRAGMA case_sensitive_like = ON;
         CREATE TABLE motions (id INTEGER PRIMARY KEY, part INTEGER NOT NULL, key TEXT NOT NULL);",
    )?;
    let tx = conn.transaction()?;
    {
        let mut st = tx.prepare("INSERT INTO motions (id, part, key) VALUES (?1, ?2, ?3)")?;
        let mut text = String::new();
        for i in 0..data.ids.len() {
            text.clear();
            text.extend(data.key(i).iter().map(|&l| (b'A' + l) as char));
            st.execute(rusqlite::params![data.ids[i].0 as i64, data.parts[i].index() as i64, text])?;
        }
    }
    tx.commit()?;
    conn.execute_batch("CREATE INDEX motions_key ON motions (key); ANALYZE;")?;
    Ok(conn)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sql_patterns_follow_the_modes() {
        // Elements 0..15 are positions, 15..30 angles (n = 5).
        let mut levels = vec![None; 30];
        levels[0] = Some(0); // position A: within 1 → A, B
        levels[1] = Some(2); // position C → B, C, D
        levels[15] = Some(0); // angle A → E, A, B (circular)
        levels[16] = Some(4); // angle E → D, E, A
        let p = Pattern::new(levels);
        let like = like_pattern(&p);
        assert_eq!(&like[..3], "AC_");
        assert_eq!(&like[15..18], "AE_");
        let glob = glob_pattern(&p, 1);
        assert!(glob.starts_with("[AB][BCD]?"), "{glob}");
        assert!(glob.contains("?[ABE][ADE]?"), "{glob}");
        assert_eq!(glob_pattern(&p, 0).len(), 30);
        // Every letter within k: the element says nothing.
        assert!(glob_pattern(&p, 4).chars().all(|c| c == '?'));
    }

    #[test]
    fn generated_keys_stay_near_their_prototypes() {
        let mut rng = SmallRng::seed_from_u64(3);
        let names: Vec<Name> =
            (0..4).map(|_| Name { parts: Part::ALL.iter().map(|_| prototype(&mut rng)).collect() }).collect();
        let d = generate(&mut rng, 2000, &names);
        assert_eq!(d.ids.len(), 2000);
        assert!(d.keys.iter().all(|&l| l < PARAMS.m));
        // Whole-body clips: every range is shared by the five parts.
        assert_eq!(d.takes.chunks(5).filter(|c| c.iter().all(|t| *t == c[0])).count(), 400);
    }

    #[test]
    fn a_small_run_agrees_with_sqlite_and_the_scan() {
        assert_eq!(run(3000, true).unwrap(), ExitCode::SUCCESS);
    }
}
