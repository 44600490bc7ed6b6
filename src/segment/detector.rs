//! The online boundary detector of one part (the method: see the [module doc](super)).

use super::DetectorConfig;
use crate::site::Site;
use crate::standardize::{StdFrame, StdSample};
use glam::{Quat, Vec3};

/// The site a site is measured against with [`DetectorConfig::relative_to_parent`]: the root
/// of its chain (head and arms: the chest; the chest: the waist sensor). `None` for the
/// waist and the legs, which are measured as standardized.
pub fn parent(s: Site) -> Option<Site> {
    match s {
        Site::Head => Some(Site::Chest),
        Site::Chest => Some(Site::Waist),
        Site::RightUpperArm
        | Site::RightForearm
        | Site::RightHand
        | Site::LeftUpperArm
        | Site::LeftForearm
        | Site::LeftHand => Some(Site::Chest),
        Site::Waist
        | Site::RightThigh
        | Site::RightShin
        | Site::RightFoot
        | Site::LeftThigh
        | Site::LeftShin
        | Site::LeftFoot => None,
    }
}

/// A finite pose with a usable (non-zero, finite) rotation, normalized.
fn usable(x: &StdSample) -> Option<(Vec3, Quat)> {
    if !x.valid || !x.pos.is_finite() || !x.rot.is_finite() {
        return None;
    }
    let n = x.rot.length();
    if !(n > 1e-6 && n.is_finite()) {
        return None;
    }
    Some((x.pos, x.rot / n))
}

/// The pose of `s` as the detector measures it.
fn measured(f: &StdFrame, s: Site, relative: bool) -> Option<(Vec3, Quat)> {
    let (p, q) = usable(f.get(s))?;
    match parent(s).filter(|_| relative) {
        None => Some((p, q)),
        Some(r) => {
            let (rp, rq) = usable(f.get(r))?;
            let inv = rq.conjugate();
            let out = (inv * (p - rp), inv * q);
            (out.0.is_finite() && out.1.is_finite()).then_some(out)
        }
    }
}

/// The last measured poses of every site, a ring of `len` frames per site.
#[derive(Clone, Debug)]
struct Poses {
    ring: Vec<Option<(Vec3, Quat)>>,
    len: usize,
}

impl Poses {
    fn new(len: usize) -> Poses {
        Poses { ring: vec![None; 15 * len], len }
    }

    fn clear(&mut self) {
        self.ring.fill(None);
    }

    fn at(&self, s: Site, k: u64) -> Option<(Vec3, Quat)> {
        self.ring[s as usize * self.len + (k % self.len as u64) as usize]
    }

    fn set(&mut self, s: Site, k: u64, p: Option<(Vec3, Quat)>) {
        self.ring[s as usize * self.len + (k % self.len as u64) as usize] = p;
    }
}

/// Speed (m/s, angular speed weighted by `radius` m/rad) between two poses `dt` s apart,
/// clamped to `[0, max]` (a non-finite result counts as `max`).
fn speed(a: (Vec3, Quat), b: (Vec3, Quat), dt: f32, radius: f32, max: f32) -> f32 {
    let lin = (b.0 - a.0).length() / dt;
    let ang = 2.0 * a.1.dot(b.1).abs().min(1.0).acos() / dt;
    let v = lin + radius * ang;
    if v.is_finite() {
        v.clamp(0.0, max)
    } else {
        max
    }
}

/// A running median over a fixed window of raw speeds (a ring), without allocation.
#[derive(Clone, Debug)]
struct Median {
    ring: Vec<f32>,
    scratch: Vec<f32>,
    len: usize,
    next: usize,
}

impl Median {
    fn new(window: usize) -> Median {
        Median { ring: vec![0.0; window], scratch: vec![0.0; window], len: 0, next: 0 }
    }

    fn clear(&mut self) {
        self.len = 0;
        self.next = 0;
    }

    fn push(&mut self, v: f32) {
        let n = self.ring.len();
        self.ring[self.next] = v;
        self.next = (self.next + 1) % n;
        self.len = (self.len + 1).min(n);
    }

    /// Median of the last `k` values pushed (k ≥ 1, clamped to what is there).
    fn median_of_last(&mut self, k: usize) -> f32 {
        let n = self.ring.len();
        let k = k.clamp(1, self.len.max(1));
        if self.len == 0 {
            return 0.0;
        }
        for i in 0..k {
            self.scratch[i] = self.ring[(self.next + n - 1 - i) % n];
        }
        let s = &mut self.scratch[..k];
        let mid = k / 2;
        s.select_nth_unstable_by(mid, f32::total_cmp);
        if k % 2 == 1 {
            s[mid]
        } else {
            // The lower middle is the largest of the lower half.
            let lo = s[..mid].iter().copied().fold(f32::MIN, f32::max);
            0.5 * (lo + s[mid])
        }
    }
}

/// Smoothed speeds of the last frames, by center index.
#[derive(Clone, Debug)]
struct SpeedHistory {
    part: Vec<f32>,
    body: Vec<f32>,
}

impl SpeedHistory {
    fn slot(&self, c: u64) -> usize {
        (c % self.part.len() as u64) as usize
    }
}

/// The frame counts of a config at a rate.
#[derive(Clone, Copy, Debug)]
struct FrameCounts {
    /// Half the speed's baseline: the speed of frame x is taken from x − half to x + half.
    half: u64,
    /// Median window (odd).
    window: usize,
    /// FrameCounts the judged frame lags the newest: `half` plus half the median window.
    delay: u64,
    min_motion: u64,
    max_motion: u64,
    lookahead: u64,
}

fn frames_of(cfg: &DetectorConfig, fps: f32) -> FrameCounts {
    let count = |s: f32, lo: u64, hi: u64| -> u64 {
        let hi = hi.max(lo);
        let x = s * fps;
        if x.is_finite() {
            (x.round().max(0.0) as u64).clamp(lo, hi)
        } else {
            hi
        }
    };
    let half = count(cfg.speed_baseline_s * 0.5, 1, 15);
    // At most one second of median (and at most 255 frames).
    let window = (count(cfg.smoothing_s, 1, (fps.round() as u64).clamp(1, 255)) | 1) as usize;
    let delay = half + (window / 2) as u64;
    let min_motion = count(cfg.min_motion_s, 1, 1 << 32);
    let max_motion = count(cfg.max_motion_s, min_motion + 1, 1 << 33).max(min_motion + 1);
    // The look-ahead buffers are allocated: at most 65,536 frames (36 minutes at 30 fps).
    let lookahead = count(cfg.lookahead_s, delay + 1, 1 << 16).max(delay + 1);
    FrameCounts { half, window, delay, min_motion, max_motion, lookahead }
}

/// A config with every number usable: non-finite or negative values replaced by the
/// defaults', ratios at least 1, `placement` at most 1.
fn sanitized(cfg: &DetectorConfig) -> DetectorConfig {
    let d = DetectorConfig::default();
    let pick = |x: f32, d: f32| if x.is_finite() && x >= 0.0 { x } else { d };
    DetectorConfig {
        speed_baseline_s: pick(cfg.speed_baseline_s, d.speed_baseline_s),
        smoothing_s: pick(cfg.smoothing_s, d.smoothing_s),
        swing_speed: pick(cfg.swing_speed, d.swing_speed),
        contrast: pick(cfg.contrast, d.contrast).max(1.0),
        still_speed: pick(cfg.still_speed, d.still_speed),
        angular_radius_m: pick(cfg.angular_radius_m, d.angular_radius_m),
        max_speed: if cfg.max_speed.is_finite() && cfg.max_speed > 0.0 { cfg.max_speed } else { d.max_speed },
        relative_to_parent: cfg.relative_to_parent,
        min_motion_s: pick(cfg.min_motion_s, d.min_motion_s),
        max_motion_s: pick(cfg.max_motion_s, d.max_motion_s),
        lookahead_s: pick(cfg.lookahead_s, d.lookahead_s),
        placement: pick(cfg.placement, d.placement).min(1.0),
        snap_to_body_rest: cfg.snap_to_body_rest,
        body_contrast: pick(cfg.body_contrast, d.body_contrast).max(1.0),
        hold_ratio: pick(cfg.hold_ratio, d.hold_ratio).min(1.0),
    }
}

/// Boundaries found and not returned yet (internal indices, increasing), oldest first, in
/// fixed memory. A frame adds at most one valley's [`Cuts`]; each `push` returns one.
#[derive(Clone, Copy, Debug, Default)]
struct Queue {
    at: [u64; QUEUE],
    len: usize,
}

/// Room in the [`Queue`]; also how many frames a boundary may wait in it at most.
const QUEUE: usize = 8;

impl Queue {
    /// Adds `b` at the back; a full queue drops it (only a configuration that allows a
    /// valley every frame can fill it).
    fn push(&mut self, b: u64) {
        if let Some(slot) = self.at.get_mut(self.len) {
            *slot = b;
            self.len += 1;
        }
    }

    fn pop(&mut self) -> Option<u64> {
        if self.len == 0 {
            return None;
        }
        let b = self.at[0];
        self.at.copy_within(1..self.len, 0);
        self.len -= 1;
        Some(b)
    }
}

/// The boundaries of one valley, increasing: its placement point, and the ends of a long
/// hold.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Cuts {
    at: [u64; 3],
    len: usize,
}

impl Cuts {
    fn one(b: u64) -> Cuts {
        Cuts { at: [b, 0, 0], len: 1 }
    }

    fn as_slice(&self) -> &[u64] {
        &self.at[..self.len]
    }
}

/// A valley waiting for the motion after it (the body did not slow down enough compared
/// with the motion before it): `place`'s arguments, the body speed it needs, and the body's
/// peak since.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Deferred {
    at: u64,
    min: f32,
    from: u64,
    to: u64,
    need: f32,
    peak: f32,
}

/// The swing being followed (hysteresis on the smoothed speed), at the judged frame.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    /// Speed rising or high: the largest value since the last valley.
    Up { peak: f32 },
    /// Speed fell well below the peak: the smallest value since and where.
    Down { min: f32, at: u64 },
}

/// The online boundary detector of one part. See the [module doc](super) for the method.
#[derive(Clone, Debug)]
pub struct PartDetector {
    cfg: DetectorConfig,
    fps: f32,
    n: FrameCounts,
    /// The part's sites (at most 15, deduplicated), as a fixed array.
    sites: [Site; 15],
    site_count: usize,
    poses: Poses,
    part_median: Median,
    body_median: Median,
    /// Speeds since the part's last measured one (for holding it through dropouts).
    part_stale: u64,
    last_part_raw: f32,
    history: SpeedHistory,
    /// The first seq of the take and the next expected one.
    seq0: u64,
    next_seq: Option<u64>,
    /// FrameCounts pushed (internal index of the next frame).
    k: u64,
    phase: Option<Phase>,
    /// The last boundary (internal index; the take's start at first).
    last: u64,
    /// Where the current stretch of motion (smoothed speed above `still_speed`) began.
    active: Option<u64>,
    /// A valley the body's motion after it may still confirm.
    deferred: Option<Deferred>,
    /// Boundaries found but not returned yet, oldest first: a hold cut at both ends gives
    /// several at once, and `push` returns one per frame (`finish` one per call).
    queue: Queue,
    last_speeds: (f32, f32),
    /// The raw whole-body speed of the last frame (what a follower reuses).
    last_body_raw: f32,
}

impl PartDetector {
    /// A detector for a part measured by `sites` (duplicates ignored; no sites: it never
    /// finds a boundary) at `fps` frames per second.
    pub fn new(cfg: &DetectorConfig, fps: f32, sites: &[Site]) -> PartDetector {
        let fps = if fps.is_finite() && fps > 0.0 { fps } else { 30.0 };
        let cfg = sanitized(cfg);
        let n = frames_of(&cfg, fps);
        let mut list = [Site::Head; 15];
        let mut count = 0;
        for &s in sites {
            if !list[..count].contains(&s) && count < 15 {
                list[count] = s;
                count += 1;
            }
        }
        let cap = n.lookahead as usize + 2;
        PartDetector {
            cfg,
            fps,
            n,
            sites: list,
            site_count: count,
            poses: Poses::new(2 * n.half as usize + 1),
            part_median: Median::new(n.window),
            body_median: Median::new(n.window),
            part_stale: u64::MAX,
            last_part_raw: 0.0,
            history: SpeedHistory { part: vec![0.0; cap], body: vec![0.0; cap] },
            seq0: 0,
            next_seq: None,
            k: 0,
            phase: None,
            last: 0,
            active: None,
            deferred: None,
            queue: Queue::default(),
            last_speeds: (0.0, 0.0),
            last_body_raw: 0.0,
        }
    }

    /// Frames a boundary can lag behind the newest frame: the bounded look-ahead, plus the
    /// few frames a boundary may wait when one valley gave several.
    pub fn lookahead(&self) -> u64 {
        self.n.lookahead + QUEUE as u64 - 1
    }

    /// FrameCounts the judged frame lags the newest (half the speed's baseline plus half the
    /// median's window): no boundary is returned sooner than this after it.
    pub fn delay(&self) -> u64 {
        self.n.delay
    }

    /// The smoothed speeds (m/s) of the part and of the whole body at the last frame judged,
    /// [`delay`](Self::delay) frames behind the newest: for monitoring and tuning.
    pub fn speeds(&self) -> (f32, f32) {
        self.last_speeds
    }

    fn restart(&mut self, seq: u64) {
        self.poses.clear();
        self.part_median.clear();
        self.body_median.clear();
        self.part_stale = u64::MAX;
        self.last_part_raw = 0.0;
        self.seq0 = seq;
        self.k = 0;
        self.phase = None;
        self.last = 0;
        self.active = None;
        self.queue = Queue::default();
        self.deferred = None;
    }

    /// The raw speeds (part, body) of frame `x` from the poses of `a` and `b` (a < b,
    /// both in the ring), pushed into the medians. A part without a measured speed keeps
    /// its last one for a median's window, then counts as still; the body counts
    /// unmeasured sites as still.
    fn push_speed(&mut self, a: u64, b: u64, shared_body: Option<f32>) {
        let dt = (b - a) as f32 / self.fps;
        let (radius, max) = (self.cfg.angular_radius_m, self.cfg.max_speed);
        let site_speed = |s: Site| Some(speed(self.poses.at(s, a)?, self.poses.at(s, b)?, dt, radius, max));
        let mut part: Option<f32> = None;
        for &s in &self.sites[..self.site_count] {
            if let Some(v) = site_speed(s) {
                part = Some(part.map_or(v, |p| p.max(v)));
            }
        }
        let mut body = 0.0f32;
        if let Some(b) = shared_body {
            body = b;
        } else if self.cfg.snap_to_body_rest {
            for s in Site::ALL {
                body = body.max(site_speed(s).unwrap_or(0.0));
            }
        }
        self.last_body_raw = body;
        let part = match part {
            Some(v) => {
                self.part_stale = 0;
                self.last_part_raw = v;
                v
            }
            None => {
                self.part_stale = self.part_stale.saturating_add(1);
                if self.part_stale <= self.n.window as u64 {
                    self.last_part_raw
                } else {
                    0.0
                }
            }
        };
        self.part_median.push(part);
        self.body_median.push(body);
    }

    /// Feeds the standardized frame `seq` (consecutive seqs); returns a boundary (a frame
    /// seq at most [`lookahead`](Self::lookahead) frames in the past) when this frame
    /// confirms one.
    pub fn push(&mut self, seq: u64, f: &StdFrame) -> Option<u64> {
        self.push_with(seq, f, None)
    }

    /// [`push`](Self::push) for a detector that follows `lead`, a detector of the same
    /// configuration fed the same frame just before: the whole-body speed, the same for
    /// every part, is taken from it instead of being measured again from all 15 sites.
    pub fn push_following(&mut self, seq: u64, f: &StdFrame, lead: &PartDetector) -> Option<u64> {
        let same =
            lead.next_seq == Some(seq + 1) && lead.k == self.k + 1 && lead.cfg == self.cfg && lead.fps == self.fps;
        if !same || self.next_seq != Some(seq) {
            return self.push_with(seq, f, None);
        }
        self.push_with(seq, f, Some(lead.last_body_raw))
    }

    fn push_with(&mut self, seq: u64, f: &StdFrame, shared_body: Option<f32>) -> Option<u64> {
        if self.next_seq != Some(seq) {
            self.restart(seq);
        }
        self.next_seq = seq.checked_add(1);
        let k = self.k;
        self.k += 1;
        let relative = self.cfg.relative_to_parent;
        if self.cfg.snap_to_body_rest {
            for s in Site::ALL {
                self.poses.set(s, k, measured(f, s, relative));
            }
        } else {
            for i in 0..self.site_count {
                let s = self.sites[i];
                self.poses.set(s, k, measured(f, s, relative));
            }
        }
        // The speed of frame x = k − half, from x − half (or the take's start) to k.
        let half = self.n.half;
        let x = k.checked_sub(half)?;
        self.push_speed(x.saturating_sub(half), k, shared_body);
        // The frame judged now, whose median window is complete (or as complete as the
        // take's start allows).
        let c = x.checked_sub((self.n.window / 2) as u64)?;
        let w = (x - c.saturating_sub((self.n.window / 2) as u64) + 1) as usize;
        self.step(c, k, w);
        self.queue.pop().map(|b| self.seq0.saturating_add(b))
    }

    /// End of the take: a boundary still pending, if any (the last frames, within the
    /// [`delay`](Self::delay), are judged on what remains of their windows). Call until it
    /// returns `None` (rarely more than one); the next `push` starts a new take.
    pub fn finish(&mut self) -> Option<u64> {
        if self.next_seq.is_some() && self.k > 0 {
            self.next_seq = None;
            let newest = self.k - 1;
            let (half, mid) = (self.n.half, (self.n.window / 2) as u64);
            // Speeds not computed yet: frames newest − half + 1 ..= newest, each from
            // x − half to the newest frame; then every frame not judged yet.
            let first_speed = (newest + 1).saturating_sub(half);
            let first_judged = (newest + 1).saturating_sub(half + mid);
            for x in first_speed..=newest {
                let a = x.saturating_sub(half);
                if a < newest {
                    self.push_speed(a, newest, None);
                } else {
                    // A take of one frame: no speed.
                    self.part_median.push(0.0);
                    self.body_median.push(0.0);
                }
            }
            for c in first_judged..=newest {
                // Window [c − mid, newest]: what remains of it.
                let w = (newest - c.saturating_sub(mid) + 1) as usize;
                self.step(c, newest, w);
            }
        }
        self.queue.pop().map(|b| self.seq0.saturating_add(b))
    }

    /// Judges center frame `c` with the newest frame `newest` and a median over the last `w`
    /// values; queues the boundaries it finds (internal indices).
    fn step(&mut self, c: u64, newest: u64, w: usize) {
        // With fewer values than w (take start), the median uses what there is.
        let sp = self.part_median.median_of_last(w);
        let sb = self.body_median.median_of_last(w);
        let slot = self.history.slot(c);
        self.history.part[slot] = sp;
        self.history.body[slot] = sb;
        self.last_speeds = (sp, sb);
        let n = self.n;
        let still = self.cfg.still_speed;
        // The oldest frame a boundary may name now.
        let oldest = newest.saturating_sub(n.lookahead);
        // The current stretch of motion (the part not still) began at `active`.
        if sp <= still {
            self.active = None;
        } else if self.active.is_none() {
            self.active = Some(c);
        }
        let (swing, contrast) = (self.cfg.swing_speed, self.cfg.contrast);
        let swung = |from: f32, to: f32| to - from >= swing && to >= from * contrast;
        match self.phase {
            None => self.phase = Some(Phase::Up { peak: sp }),
            Some(Phase::Up { peak }) => {
                if swung(sp, peak) {
                    self.phase = Some(Phase::Down { min: sp, at: c });
                } else if sp > peak {
                    self.phase = Some(Phase::Up { peak: sp });
                }
            }
            Some(Phase::Down { min, at }) => {
                if swung(min, sp) {
                    // A valley: the speed fell from a peak to `min` and rose again.
                    self.phase = Some(Phase::Up { peak: sp });
                    return self.valley(c, oldest, min, at);
                } else if sp < min {
                    self.phase = Some(Phase::Down { min: sp, at: c });
                }
            }
        }
        self.retry(sb, oldest, matches!(self.phase, Some(Phase::Down { .. })));
        // Too long without a valley: a forced cut at the slowest point we can still name
        // (once the queue is empty, so that no boundary waits long in it).
        let start = self.active.unwrap_or(c).max(self.last);
        if c - start >= n.max_motion && self.queue.len == 0 {
            let from = oldest.max(self.last + n.min_motion).max(start + 1);
            let mut best = c;
            let mut best_v = f32::INFINITY;
            for x in from..=c {
                let v = self.history.part[self.history.slot(x)];
                if v < best_v {
                    best_v = v;
                    best = x;
                }
            }
            self.phase = Some(Phase::Up { peak: sp });
            self.active = Some(best);
            self.last = best;
            self.deferred = None;
            self.queue.push(best);
        }
    }

    /// A valley confirmed at `c`, the speed having fallen to `min` at `at`: queues its
    /// boundaries, if they may lie here.
    fn valley(&mut self, c: u64, oldest: u64, min: f32, at: u64) {
        self.deferred = None;
        let from = oldest.max(self.last + self.n.min_motion);
        if from >= c {
            return;
        }
        match self.place(at.max(from), min, from, c - 1, 0.0) {
            Ok(cuts) => self.cut(cuts),
            Err(d) => self.deferred = Some(d),
        }
    }

    fn cut(&mut self, cuts: Cuts) {
        for &b in cuts.as_slice() {
            self.queue.push(b);
            self.last = b;
        }
    }

    /// A valley the body did not slow down enough for, judged again at `c` (with the
    /// body's smoothed speed `sb` there) now that the motion after it shows: it counts
    /// once the body moves `body_contrast` times faster than in the valley, before the
    /// part slows down again (`falling`), as long as its frames may still be named.
    fn retry(&mut self, sb: f32, oldest: u64, falling: bool) {
        let Some(mut d) = self.deferred.take() else { return };
        let from = d.from.max(oldest);
        if falling || from > d.to {
            return;
        }
        d.peak = d.peak.max(sb);
        if d.peak < d.need {
            self.deferred = Some(d);
            return;
        }
        if let Ok(cuts) = self.place(d.at.max(from), d.min, from, d.to, d.peak) {
            self.cut(cuts);
        }
    }

    /// The boundaries of a valley of depth `min` at frame `at`, within `[from, to]`: the
    /// valley's floor is the run of frames around `at` within `still_speed` of `min`; the
    /// boundary goes at `placement` of it, or into the whole-body rest within it whose
    /// placement point lies nearest; a long hold is cut at its ends too ([`Self::hold`]).
    /// `None` when the body does not slow down enough (`body_contrast`).
    fn place(&self, at: u64, min: f32, from: u64, to: u64, peak_after: f32) -> Result<Cuts, Deferred> {
        let at = at.clamp(from, to);
        let level = min + self.cfg.still_speed;
        let part = |x: u64| self.history.part[self.history.slot(x)];
        let body = |x: u64| self.history.body[self.history.slot(x)];
        let (mut a, mut b) = (at, at);
        while a > from && part(a - 1) <= level {
            a -= 1;
        }
        while b < to && part(b + 1) <= level {
            b += 1;
        }
        let frac = f64::from(self.cfg.placement);
        let point = |a: u64, b: u64| (a + ((b - a) as f64 * frac).round() as u64).clamp(from, to);
        let target = point(a, b);
        if !self.cfg.snap_to_body_rest {
            return Ok(self.hold(target, from, to));
        }
        // The body's slowest within the floor, and its fastest since the last boundary
        // (or after the valley, `peak_after`).
        let body_min = (a..=b).map(body).fold(f32::INFINITY, f32::min);
        let body_peak = (from.min(a)..=to).map(body).fold(peak_after, f32::max);
        let need = body_min * self.cfg.body_contrast;
        if body_peak < need {
            return Err(Deferred { at, min, from, to, need, peak: 0.0 });
        }
        // Runs of whole-body rest (within `still_speed` of its slowest) in the floor; the
        // one whose placement point lies nearest the target wins.
        let rest = body_min + self.cfg.still_speed;
        let mut best: Option<(u64, u64)> = None;
        let mut run: Option<u64> = None;
        for x in a..=b + 1 {
            let still = x <= b && body(x) <= rest;
            match (still, run) {
                (true, None) => run = Some(x),
                (false, Some(r)) => {
                    let p = point(r, x - 1);
                    if best.is_none_or(|(_, d)| p.abs_diff(target) < d) {
                        best = Some((p, p.abs_diff(target)));
                    }
                    run = None;
                }
                _ => {}
            }
        }
        Ok(self.hold(best.map_or(target, |(p, _)| p), from, to))
    }

    /// The cuts of a valley whose boundary goes at `p` (within `[from, to]`). The part
    /// *holds* around `p` while its speed stays below [`DetectorConfig::hold_ratio`] of its
    /// peak since the previous boundary (relative only: a small motion after a large one
    /// is no hold unless it is slower than that); a hold lasting at least [`DetectorConfig::min_motion_s`] is a
    /// posture held, a basic motion of its own, so it is cut where it begins and where it
    /// ends as well: the motion before ends at its first frame and the next begins after
    /// its last — where a clip that ends in a kime, or starts from a stance, is cut. `p`
    /// keeps the middle convention (the paper's, the synthetic performer's) where both
    /// halves are at least `min_motion_s` long; so is each cut after the one before.
    fn hold(&self, p: u64, from: u64, to: u64) -> Cuts {
        let ratio = self.cfg.hold_ratio;
        if ratio <= 0.0 {
            return Cuts::one(p);
        }
        let part = |x: u64| self.history.part[self.history.slot(x)];
        let peak = (from..=p).map(part).fold(0.0, f32::max);
        let held = ratio * peak;
        let (mut a, mut b) = (p, p);
        while a > from && part(a - 1) <= held {
            a -= 1;
        }
        while b < to && part(b + 1) <= held {
            b += 1;
        }
        let mm = self.n.min_motion;
        if b + 1 - a < mm {
            return Cuts::one(p);
        }
        let mut cuts = Cuts::default();
        for x in [a, p, b] {
            if x == p || x.abs_diff(p) >= mm {
                cuts.at[cuts.len] = x;
                cuts.len += 1;
            }
        }
        cuts
    }
}

/// Runs a fresh detector over a whole take (frames numbered from 0) and returns its
/// boundaries, finish included. A convenience for evaluation and tests (it allocates the
/// result).
pub fn detect(cfg: &DetectorConfig, fps: f32, sites: &[Site], frames: &[StdFrame]) -> Vec<u64> {
    let mut d = PartDetector::new(cfg, fps, sites);
    let mut out = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        out.extend(d.push(i as u64, f));
    }
    out.extend(d.finish());
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const FPS: f32 = 30.0;

    /// Every site valid, standing still; `site` at `p` turned by `q`.
    fn frame(site: Site, p: Vec3, q: Quat) -> StdFrame {
        let mut f = StdFrame::default();
        for (i, s) in f.samples.iter_mut().enumerate() {
            *s = StdSample { pos: Vec3::new(0.0, 0.0, 0.1 * i as f32), rot: Quat::IDENTITY, valid: true };
        }
        f.samples[site as usize] = StdSample { pos: p, rot: q, valid: true };
        f
    }

    fn ease(u: f32) -> f32 {
        let u = u.clamp(0.0, 1.0);
        u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
    }

    /// A piecewise trajectory of `site`: (seconds, target position); each piece moves from
    /// the previous target with a minimum-jerk ease, or holds when the target is the same.
    fn trajectory(site: Site, pieces: &[(f32, Vec3)]) -> (Vec<StdFrame>, Vec<(u64, u64, bool)>) {
        let mut frames = Vec::new();
        let mut spans = Vec::new();
        let mut at = pieces[0].1;
        for &(secs, to) in pieces {
            let n = (secs * FPS).round() as usize;
            let start = frames.len() as u64;
            for k in 0..n {
                let u = (k + 1) as f32 / n as f32;
                frames.push(frame(site, at + (to - at) * ease(u), Quat::IDENTITY));
            }
            spans.push((start, frames.len() as u64, to != at));
            at = to;
        }
        (frames, spans)
    }

    /// The defaults with one boundary per hold (its middle), for tests of other steps.
    fn middle_only() -> DetectorConfig {
        DetectorConfig { hold_ratio: 0.0, ..DetectorConfig::default() }
    }

    /// Runs a detector, checking the look-ahead bound and order on the way.
    fn run(cfg: &DetectorConfig, site: Site, frames: &[StdFrame]) -> Vec<u64> {
        let mut d = PartDetector::new(cfg, FPS, &[site]);
        let mut out: Vec<u64> = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            let seq = i as u64;
            if let Some(b) = d.push(seq, f) {
                assert!(b <= seq && b + d.lookahead() >= seq, "boundary {b} at {seq}, look-ahead {}", d.lookahead());
                assert!(out.last().is_none_or(|&l| l < b), "{b} after {out:?}");
                out.push(b);
            }
        }
        while let Some(b) = d.finish() {
            assert!(b + d.lookahead() + 1 >= frames.len() as u64);
            out.push(b);
        }
        out
    }

    #[test]
    fn boundaries_fall_in_the_holds_between_moves() {
        let (a, b, c) = (Vec3::new(0.3, 0.0, 0.1), Vec3::new(0.7, 0.2, 0.3), Vec3::new(0.4, -0.3, 0.2));
        let (frames, spans) =
            trajectory(Site::RightFoot, &[(1.0, a), (1.0, b), (0.8, b), (0.7, c), (1.5, c), (1.0, a), (1.0, a)]);
        let found = run(&middle_only(), Site::RightFoot, &frames);
        // Two holds lie between moves: one boundary in each, near its middle.
        let holds: Vec<_> = spans[1..spans.len() - 1].iter().filter(|s| !s.2).collect();
        assert_eq!(found.len(), holds.len(), "{found:?} for holds {holds:?}");
        for (b, &&(s, e, _)) in found.iter().zip(&holds) {
            assert!((s..e).contains(b), "{b} not in the hold {s}..{e}");
            assert!(b.abs_diff((s + e) / 2) <= 2, "{b} far from the middle of {s}..{e}");
        }
        for &(s, e, moving) in &spans {
            if moving {
                assert!(found.iter().all(|b| !(s + 2..e.saturating_sub(2)).contains(b)), "{found:?} inside {s}..{e}");
            }
        }
    }

    #[test]
    fn a_long_hold_is_cut_at_its_ends_and_in_its_middle() {
        let (a, b, c) = (Vec3::new(0.3, 0.0, 0.1), Vec3::new(0.7, 0.2, 0.3), Vec3::new(0.4, -0.3, 0.2));
        // Holds of 1 s (30 frames) and 0.4 s (12 frames) between moves of 0.8 s.
        let (frames, spans) =
            trajectory(Site::RightFoot, &[(1.0, a), (0.8, b), (1.0, b), (0.8, c), (0.4, c), (0.8, a), (1.0, a)]);
        let found = run(&DetectorConfig::default(), Site::RightFoot, &frames);
        let ((s, e, _), (s2, e2, _)) = (spans[2], spans[4]);
        // The long hold: where it begins (the move before slowing under a tenth of its
        // peak, a few frames early), its middle, and where it ends.
        let long: Vec<u64> = found.iter().copied().filter(|&x| (s - 8..e + 8).contains(&x)).collect();
        assert_eq!(long.len(), 3, "{found:?} for the hold {s}..{e}");
        assert!(long[0] + 8 >= s && long[0] <= s + 3, "{long:?} for the hold {s}..{e}");
        assert!(long[1].abs_diff((s + e) / 2) <= 2, "{long:?} for the hold {s}..{e}");
        assert!(long[2] + 3 >= e && long[2] <= e + 8, "{long:?} for the hold {s}..{e}");
        // The short one (with the moves' slow ends, 20 frames or so) is too short for three
        // motions of at least 0.3 s (9 frames): its middle, and at most one end.
        let short: Vec<u64> = found.iter().copied().filter(|&x| (s2 - 8..e2 + 8).contains(&x)).collect();
        assert!(!short.is_empty() && short.len() <= 2, "{found:?} for the hold {s2}..{e2}");
        assert!(short.iter().any(|x| x.abs_diff((s2 + e2) / 2) <= 2), "{short:?} for the hold {s2}..{e2}");
        assert!(found.windows(2).all(|w| w[1] - w[0] >= 9), "{found:?}");
    }

    #[test]
    fn a_pause_before_a_faster_strike_counts() {
        // The hand draws back slowly, stops, and strikes fast, while the head drifts at
        // 0.3 m/s throughout: at the pause the body is not much slower than during the
        // draw (0.3 against its peak of 0.6 m/s), but far slower than during the strike.
        let (a, b, c) = (Vec3::new(0.3, -0.2, 0.3), Vec3::new(0.0, -0.2, 0.3), Vec3::new(0.6, -0.2, 0.5));
        let (mut frames, spans) = trajectory(Site::RightHand, &[(0.5, a), (1.0, b), (0.3, c), (0.5, c)]);
        for (k, f) in frames.iter_mut().enumerate() {
            f.samples[Site::Head as usize].pos = Vec3::new(0.3 * k as f32 / FPS, 0.0, 0.6);
        }
        let found = run(&middle_only(), Site::RightHand, &frames);
        let pause = spans[2].0;
        assert!(found.iter().any(|&x| x.abs_diff(pause) <= 3), "{found:?}: no cut near the pause at {pause}");
    }

    #[test]
    fn turning_in_place_counts_as_motion() {
        // The head turns left, holds, turns back: one boundary in the hold.
        let mut frames = Vec::new();
        let turn = |u: f32| Quat::from_rotation_z(1.0 * ease(u));
        for k in 0..30 {
            frames.push(frame(Site::Head, Vec3::new(0.0, 0.0, 0.6), turn(0.0 * k as f32)));
        }
        for k in 0..20 {
            frames.push(frame(Site::Head, Vec3::new(0.0, 0.0, 0.6), turn((k + 1) as f32 / 20.0)));
        }
        for _ in 0..24 {
            frames.push(frame(Site::Head, Vec3::new(0.0, 0.0, 0.6), turn(1.0)));
        }
        for k in 0..20 {
            frames.push(frame(Site::Head, Vec3::new(0.0, 0.0, 0.6), turn(1.0 - (k + 1) as f32 / 20.0)));
        }
        for _ in 0..30 {
            frames.push(frame(Site::Head, Vec3::new(0.0, 0.0, 0.6), turn(0.0)));
        }
        let found = run(&middle_only(), Site::Head, &frames);
        assert_eq!(found.len(), 1, "{found:?}");
        assert!((50..74).contains(&found[0]), "{found:?}");
    }

    #[test]
    fn a_part_carried_by_the_trunk_does_not_move() {
        // Chest and hand translate together: the arm's own joints are still.
        let mut frames = Vec::new();
        for k in 0..200 {
            let t = k as f32 / FPS;
            let d = Vec3::new(0.2 * (2.0 * t).sin(), 0.0, 0.0);
            let mut f = frame(Site::RightHand, Vec3::new(0.3, -0.2, 0.3) + d, Quat::IDENTITY);
            f.samples[Site::Chest as usize].pos = Vec3::new(0.0, 0.0, 0.3) + d;
            frames.push(f);
        }
        assert!(run(&DetectorConfig::default(), Site::RightHand, &frames).is_empty());
        let absolute = DetectorConfig { relative_to_parent: false, ..DetectorConfig::default() };
        assert!(!run(&absolute, Site::RightHand, &frames).is_empty());
    }

    #[test]
    fn a_still_stream_has_no_boundaries() {
        let f = frame(Site::RightHand, Vec3::new(0.3, -0.2, 0.3), Quat::IDENTITY);
        let frames = vec![f; 3000];
        for cfg in [DetectorConfig::default(), DetectorConfig { max_motion_s: 0.5, ..DetectorConfig::default() }] {
            assert!(run(&cfg, Site::RightHand, &frames).is_empty());
        }
        // Nor a stream without any valid sample.
        let frames = vec![StdFrame::default(); 500];
        assert!(run(&DetectorConfig::default(), Site::RightHand, &frames).is_empty());
    }

    #[test]
    fn a_stream_that_never_stops_is_cut_at_most_every_max_duration() {
        // The foot circles at a constant 1.3 m/s: never a valley.
        let frames: Vec<StdFrame> = (0..1800)
            .map(|k| {
                let t = k as f32 / FPS;
                frame(Site::RightFoot, Vec3::new(0.3 * (4.3 * t).cos(), 0.3 * (4.3 * t).sin(), 0.1), Quat::IDENTITY)
            })
            .collect();
        for max in [1.0f32, 2.5, 4.0] {
            let cfg = DetectorConfig { max_motion_s: max, ..DetectorConfig::default() };
            let found = run(&cfg, Site::RightFoot, &frames);
            let max_frames = (max * FPS).round() as u64;
            let mut prev = 0;
            for &b in &found {
                assert!(b - prev <= max_frames + 1, "max {max}: {prev} → {b}");
                assert!(b - prev >= (cfg.min_motion_s * FPS).round() as u64);
                prev = b;
            }
            let expected = 1800 / max_frames - 1;
            assert!(found.len() as u64 >= expected, "max {max}: {} cuts, expected ≥ {expected}", found.len());
            assert!(1799 - prev <= max_frames + 1);
        }
    }

    #[test]
    fn no_motion_is_shorter_than_the_minimum() {
        // Short moves (0.25 s) with short holds (0.25 s) between, back and forth.
        let (a, b) = (Vec3::new(0.3, 0.0, 0.1), Vec3::new(0.6, 0.0, 0.1));
        let mut pieces = vec![(0.5, a)];
        for i in 0..20 {
            pieces.push((0.25, if i % 2 == 0 { b } else { a }));
            pieces.push((0.25, if i % 2 == 0 { b } else { a }));
        }
        let (frames, _) = trajectory(Site::RightFoot, &pieces);
        let every = run(&DetectorConfig::default(), Site::RightFoot, &frames);
        assert!(every.len() >= 15, "{every:?}");
        for min in [0.6f32, 1.0, 2.0] {
            let cfg = DetectorConfig { min_motion_s: min, ..DetectorConfig::default() };
            let found = run(&cfg, Site::RightFoot, &frames);
            let min_frames = (min * FPS).round() as u64;
            let mut prev = 0;
            for &b in &found {
                assert!(b - prev >= min_frames, "min {min}: {prev} → {b} in {found:?}");
                prev = b;
            }
            assert!(!found.is_empty());
        }
    }

    #[test]
    fn a_hold_longer_than_the_look_ahead_is_cut_within_it() {
        let (a, b) = (Vec3::new(0.3, 0.0, 0.1), Vec3::new(0.7, 0.2, 0.3));
        let (frames, spans) = trajectory(Site::RightFoot, &[(0.5, a), (1.0, b), (8.0, b), (1.0, a), (0.5, a)]);
        let cfg = DetectorConfig { lookahead_s: 2.0, ..middle_only() };
        let found = run(&cfg, Site::RightFoot, &frames);
        assert_eq!(found.len(), 1, "{found:?}");
        let (s, e, _) = spans[2];
        assert!((s..e).contains(&found[0]) && found[0] + 60 + 4 >= e, "{found:?} in {s}..{e}");
    }

    #[test]
    fn seq_jumps_restart_and_lookahead_has_a_floor() {
        let cfg = DetectorConfig { lookahead_s: 0.0, smoothing_s: 0.3, ..DetectorConfig::default() };
        let d = PartDetector::new(&cfg, FPS, &[Site::Head]);
        assert!(d.lookahead() > d.delay());
        let (frames, _) = trajectory(
            Site::RightFoot,
            &[(0.5, Vec3::ZERO), (1.0, Vec3::X), (1.0, Vec3::X), (1.0, Vec3::ZERO), (0.5, Vec3::ZERO)],
        );
        let mut d = PartDetector::new(&middle_only(), FPS, &[Site::RightFoot]);
        let mut found = Vec::new();
        for (i, f) in frames.iter().enumerate() {
            found.extend(d.push(1000 + i as u64, f));
        }
        assert_eq!(found.len(), 1);
        assert!((1045..1075).contains(&found[0]), "{found:?}");
        // A jump in seq starts a new take: nothing from before carries over.
        let mut after = Vec::new();
        for (i, f) in frames.iter().enumerate().take(60) {
            after.extend(d.push(5000 + i as u64, f));
        }
        assert!(after.is_empty(), "{after:?}");
    }

    fn sample() -> impl Strategy<Value = StdSample> {
        let num = prop_oneof![
            6 => -3.0f32..3.0,
            1 => Just(f32::NAN),
            1 => Just(f32::INFINITY),
            1 => Just(0.0f32),
            1 => any::<f32>(),
        ];
        (prop::array::uniform3(num.clone()), prop::array::uniform4(num), any::<bool>())
            .prop_map(|(p, q, valid)| StdSample { pos: Vec3::from_array(p), rot: Quat::from_array(q), valid })
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
        #[test]
        fn never_panics_on_any_input(
            frames in prop::collection::vec(prop::collection::vec(sample(), 15), 1..200),
            smoothing in prop_oneof![Just(0.17f32), 0.0f32..2.0, Just(f32::NAN)],
            fps in prop_oneof![Just(30.0f32), 0.5f32..500.0, Just(0.0), Just(f32::NAN)],
            lookahead in prop_oneof![Just(10.0f32), 0.0f32..3.0, Just(-1.0), Just(f32::INFINITY)],
            max_motion in prop_oneof![Just(4.0f32), 0.0f32..1.0],
            jump in 0usize..200,
        ) {
            let cfg = DetectorConfig {
                smoothing_s: smoothing,
                lookahead_s: lookahead,
                max_motion_s: max_motion,
                ..DetectorConfig::default()
            };
            for sites in [&[Site::RightHand][..], &[Site::Head, Site::Chest], &[], &[Site::LeftFoot, Site::LeftFoot]] {
                let mut d = PartDetector::new(&cfg, fps, sites);
                let mut last: Option<u64> = None;
                for (i, s) in frames.iter().enumerate() {
                    let mut f = StdFrame::default();
                    f.samples.copy_from_slice(s);
                    // A jump in seq once in a while.
                    let seq = if i >= jump { i as u64 + 77 } else { i as u64 };
                    if i == jump {
                        last = None;
                    }
                    if let Some(b) = d.push(seq, &f) {
                        prop_assert!(b <= seq && b + d.lookahead() >= seq);
                        prop_assert!(last.is_none_or(|l| l < b));
                        last = Some(b);
                    }
                    let (p, b) = d.speeds();
                    prop_assert!(p.is_finite() && b.is_finite());
                }
                while d.finish().is_some() {}
            }
        }
    }
}
