//! A kata performed by an actor: timing, interpolation, stepping, and sampling.
//!
//! Each step moves every part that changes posture from its previous posture to the next
//! along a minimum-jerk profile (zero velocity and acceleration at both ends) within its
//! window of the step's movement, then the whole body holds still briefly. All durations
//! are divided by `tempo`, and every trajectory is a function of the phase within its
//! window only, so sampling a transition at the same normalized times gives the same
//! poses at any tempo.
//!
//! Stepping is foot-planted: while the legs move, the root follows from the support
//! foot's mid-foot point staying where it stood (pivoting there with the turn), the support
//! foot turns flat on the floor, and the hips sit as high as keeps the lowest sole point on
//! the floor (Z = 0; the tracker's +Z is down). The swing foot lifts on a bump that
//! vanishes with its first two derivatives at both ends, and is raised further wherever it
//! would otherwise reach below the support foot. A kata's path is closed (it ends where it
//! began, as kata do): the seed's kata is the one of several candidates whose planted path
//! closes best, and the small remainder is spread over the stepping steps in proportion to
//! their travel, with the same ease (the planted foot slides 2 cm in a typical kata, 5 cm
//! at worst). A looped take repeats one kata, so sampling it needs only that kata's steps.

use super::actor::{joint, Actor, Body};
use super::kata::{compose, Kata, Postures, Side};
use super::mix::Mix;
use super::posture::{
    frame, head_rotations, jitter_legs, left_arm_rotations, leg_rotations, leg_spec, perpendicular,
    right_arm_rotations, trunk_rotations,
};
use super::truth::{part_rows, Part, Transition, TruthRow};
use crate::mocap::skeleton::{Clip, Skeleton};
use glam::{Quat, Vec2, Vec3};

/// Number of joints of the synthetic skeleton.
pub const JOINT_COUNT: usize = joint::COUNT;

/// Local rotations of every joint at a step boundary (the `Hips` entry excludes heading).
type Key = [Quat; JOINT_COUNT];

/// Slowest and fastest tempo accepted; others are clamped into this range.
pub const TEMPO_RANGE: (f64, f64) = (0.05, 20.0);

/// Largest number of katas a looped take repeats (about 1,000 hours at tempo 1).
const MAX_CYCLES: f64 = 65_536.0;

/// Swing-foot lift at the middle of a step: extra hip and knee flexion (radians).
const LIFT_HIP: f32 = 0.15;
const LIFT_KNEE: f32 = 1.0;
/// A swing foot whose footprint moves at least this far (metres) gets the nominal lift;
/// any swing foot is kept clear of the floor.
const LIFT_MIN_TRAVEL: f32 = 0.05;
/// Height (metres) by which a swing foot clears the support foot's sole at mid-step; it
/// scales with the bump, so nothing is asked at the ends.
const CLEARANCE: f32 = 0.02;

/// The joints each part moves.
pub fn part_joints(part: Part) -> &'static [usize] {
    use joint::*;
    match part {
        Part::Head => &[NECK, HEAD],
        Part::RightArm => &[RIGHT_SHOULDER, RIGHT_UPPER_ARM, RIGHT_FOREARM, RIGHT_HAND],
        Part::LeftArm => &[LEFT_SHOULDER, LEFT_UPPER_ARM, LEFT_FOREARM, LEFT_HAND],
        Part::Trunk => &[SPINE, CHEST],
        Part::Legs => &[RIGHT_THIGH, RIGHT_SHIN, RIGHT_FOOT, LEFT_THIGH, LEFT_SHIN, LEFT_FOOT],
    }
}

/// Minimum-jerk ease of a phase `u` ∈ [0, 1]: 10u³ − 15u⁴ + 6u⁵.
pub fn ease(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 + u * (-15.0 + 6.0 * u))
}

/// A bump that is 0 with zero first and second derivatives at u = 0 and 1, and 1 at ½.
fn bump(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    let v = u * (1.0 - u);
    64.0 * v * v * v
}

/// The yaw rotation of a heading and its action on floor vectors.
fn yaw(h: f32) -> Quat {
    Quat::from_rotation_z(h)
}

fn turn2(h: f32, v: Vec2) -> Vec2 {
    let (s, c) = h.sin_cos();
    Vec2::new(c * v.x - s * v.y, s * v.x + c * v.y)
}

/// One step of the performance, timed (seconds from the start of its kata, tempo applied).
#[derive(Clone, Debug, PartialEq)]
struct Step {
    start: f64,
    moving: f64,
    hold: f64,
    windows: [(f64, f64); 5],
    /// Parts that change posture in this step.
    moves: [bool; 5],
    heading: (f32, f32),
    support: Side,
    /// The legs move or the body turns, so the root travels.
    travels: bool,
    /// World floor position of the support foot's mid-foot point during the step.
    plant: Vec2,
    /// World orientation of the support foot at the start and end of the step: it turns
    /// from one to the other flat on the floor instead of tilting with the leg above.
    support_foot: (Quat, Quat),
    /// The same for the swing foot, so that lifting it raises the whole foot instead of
    /// tipping its toes down.
    swing_foot: (Quat, Quat),
    /// Share of the path's closing correction, added with the legs' ease.
    correction: Vec2,
    /// How high the swing foot is lifted on its way: the bump's scale (0: not at all).
    lift: f32,
}

impl Step {
    /// Raw phase (0..1) of part `p` at kata time `t`.
    fn phase(&self, p: usize, t: f64) -> f64 {
        let (a, b) = self.windows[p];
        let len = (b - a) * self.moving;
        if len <= 0.0 {
            return 1.0;
        }
        ((t - self.start - a * self.moving) / len).clamp(0.0, 1.0)
    }

    /// Seconds (kata time) when part `p` starts and stops moving.
    fn window(&self, p: usize) -> (f64, f64) {
        let (a, b) = self.windows[p];
        (self.start + a * self.moving, self.start + b * self.moving)
    }
}

/// The synthetic performer's motion: an actor performing a kata, once or repeatedly.
#[derive(Clone, Debug)]
pub struct Performance {
    actor: Actor,
    body: Body,
    skeleton: Skeleton,
    seed: u64,
    tempo: f64,
    lead_in: f64,
    steps: Vec<Step>,
    /// Postures at each step boundary: `[0]` is the start, `[k + 1]` the end of step k.
    postures: Vec<Postures>,
    keys: Vec<Key>,
    /// World floor position of the root at each step boundary.
    roots: Vec<Vec2>,
    period: f64,
    cycles: u32,
}

impl Performance {
    /// The kata of `seed` performed once by `actor` at `tempo` (2 = twice as fast; clamped
    /// to [`TEMPO_RANGE`], 1 if not a number). The step sequence depends on the seed only.
    pub fn kata(actor: &Actor, seed: u64, tempo: f64) -> Performance {
        Performance::build(actor, seed, tempo)
    }

    /// The kata of `seed` repeated until at least `total_seconds` have passed (whole
    /// katas, at least one): an arbitrarily long take that costs one kata to hold.
    pub fn looped(actor: &Actor, seed: u64, tempo: f64, total_seconds: f64) -> Performance {
        let mut p = Performance::build(actor, seed, tempo);
        let n = if total_seconds.is_finite() { (total_seconds / p.period).ceil() } else { 1.0 };
        p.cycles = n.clamp(1.0, MAX_CYCLES) as u32;
        p
    }

    fn build(actor: &Actor, seed: u64, tempo: f64) -> Performance {
        let tempo = if tempo.is_nan() { 1.0 } else { tempo.clamp(TEMPO_RANGE.0, TEMPO_RANGE.1) };
        let kata = closest_kata(seed);
        let body = actor.body();
        let postures = postures_of(&kata);
        let keys = resolve_keys(actor, &body, seed, &postures);
        let (steps, period) = time_steps(&kata, &postures, actor, tempo);
        let mut perf = Performance {
            actor: *actor,
            body,
            skeleton: body.skeleton(),
            seed,
            tempo,
            lead_in: kata.lead_in / tempo,
            steps,
            postures,
            keys,
            roots: Vec::new(),
            period,
            cycles: 1,
        };
        perf.plan_path();
        perf
    }

    /// Plants the support foot of every travelling step, closes the path, and decides
    /// which steps lift the swing foot.
    fn plan_path(&mut self) {
        let centre = |key: &Key, side| plant_point(&self.body, key, side);
        let natural = natural_path(&self.body, &self.steps, &self.keys);
        let residual: Vec2 = natural.iter().copied().sum();
        let weight: f32 = natural.iter().map(|d| d.length()).sum();
        let mut roots = vec![self.actor.start];
        for (k, s) in self.steps.iter_mut().enumerate() {
            let here = roots[k];
            if s.travels {
                s.plant = here + turn2(s.heading.0, centre(&self.keys[k], s.support));
                s.support_foot = (
                    yaw(s.heading.0) * foot_rotation(&self.keys[k], s.support),
                    yaw(s.heading.1) * foot_rotation(&self.keys[k + 1], s.support),
                );
                if weight > 0.0 {
                    s.correction = -residual * (natural[k].length() / weight);
                }
                let swing = s.support.other();
                s.swing_foot = (
                    yaw(s.heading.0) * foot_rotation(&self.keys[k], swing),
                    yaw(s.heading.1) * foot_rotation(&self.keys[k + 1], swing),
                );
                let next = here + natural[k] + s.correction;
                let from = here + turn2(s.heading.0, centre(&self.keys[k], swing));
                let to = next + turn2(s.heading.1, centre(&self.keys[k + 1], swing));
                if from.distance(to) > LIFT_MIN_TRAVEL {
                    s.lift = 1.0;
                }
                roots.push(next);
            } else {
                roots.push(here);
            }
        }
        // The kata is closed; make it exact so that a looped take joins without a seam.
        if let Some(last) = roots.last_mut() {
            *last = self.actor.start;
        }
        self.roots = roots;
    }

    /// The actor performing.
    pub fn actor(&self) -> &Actor {
        &self.actor
    }

    /// The actor's segment lengths.
    pub fn body(&self) -> &Body {
        &self.body
    }

    /// The skeleton the local rotations of [`Performance::pose_at`] refer to.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }

    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The tempo in effect (after clamping).
    pub fn tempo(&self) -> f64 {
        self.tempo
    }

    /// Seconds of one kata at this tempo.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// How many times the kata is performed.
    pub fn cycles(&self) -> u32 {
        self.cycles
    }

    /// Steps of one kata.
    pub fn step_count(&self) -> usize {
        self.steps.len()
    }

    /// Seconds of the whole take.
    pub fn duration(&self) -> f64 {
        self.period * f64::from(self.cycles)
    }

    /// Frames of the take sampled at `fps` (frame k at k / fps, both ends included);
    /// 0 for a rate that is not a positive number.
    pub fn frames(&self, fps: f32) -> usize {
        if !(fps.is_finite() && fps > 0.0) {
            return 0;
        }
        (self.duration() * f64::from(fps) + 1e-9).floor() as usize + 1
    }

    /// Time within the kata of take time `t` (clamped to the take).
    fn kata_time(&self, t: f64) -> f64 {
        let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, self.duration()) };
        if t >= self.duration() {
            return self.period;
        }
        t % self.period
    }

    /// The body at take time `t` (seconds, clamped to the take): writes the local rotation
    /// of every joint (the `Hips` entry carries the heading) and returns the root (`Hips`)
    /// position, tracker frame, metres. No allocation.
    pub fn pose_at(&self, t: f64, local: &mut [Quat; JOINT_COUNT]) -> Vec3 {
        let t = self.kata_time(t);
        let k = self.steps.partition_point(|s| s.start <= t);
        let Some(step) = k.checked_sub(1).and_then(|i| self.steps.get(i)) else {
            *local = self.keys[0];
            local[joint::HIPS] = yaw(self.actor.heading);
            return self.place_root(local, self.roots[0]);
        };
        let (from, to) = (&self.keys[k - 1], &self.keys[k]);
        for part in Part::ALL {
            let p = part.index();
            let s = if step.moves[p] { ease(step.phase(p, t)) as f32 } else { 1.0 };
            for &j in part_joints(part) {
                local[j] = if step.moves[p] { from[j].slerp(to[j], s) } else { to[j] };
            }
        }
        for j in [joint::HEAD_END, joint::RIGHT_HAND_END, joint::LEFT_HAND_END, joint::RIGHT_TOE, joint::LEFT_TOE] {
            local[j] = Quat::IDENTITY;
        }
        let legs = Part::Legs.index();
        let u = step.phase(legs, t);
        let s = ease(u) as f32;
        let h = legs_between(&self.body, step, u, local);
        let xy = if step.travels {
            step.plant - turn2(h, plant_point(&self.body, local, step.support)) + step.correction * s
        } else {
            self.roots[k - 1]
        };
        self.place_root(local, xy)
    }

    /// The root at floor position `xy`, as high as keeps the lowest sole point on the floor.
    fn place_root(&self, local: &Key, xy: Vec2) -> Vec3 {
        let mut lowest = f32::MIN;
        for side in [Side::Right, Side::Left] {
            for p in sole_points(&self.body, local, side) {
                lowest = lowest.max(p.z);
            }
        }
        Vec3::new(xy.x, xy.y, -lowest)
    }

    /// The take sampled at `fps` as a clip of the synthetic skeleton (tracker frame).
    pub fn clip(&self, fps: f32) -> Clip {
        let n = self.frames(fps);
        let mut root = Vec::with_capacity(n);
        let mut local = vec![Quat::IDENTITY; n * JOINT_COUNT];
        let mut frame = [Quat::IDENTITY; JOINT_COUNT];
        for (k, out) in local.chunks_exact_mut(JOINT_COUNT).enumerate() {
            root.push(self.pose_at(k as f64 / f64::from(fps), &mut frame));
            out.copy_from_slice(&frame);
        }
        Clip { skeleton: self.skeleton.clone(), fps, root, local, moves: None }
    }

    /// Whole-body holds (every part still) over the take, sorted and merged.
    fn holds(&self) -> Vec<(f64, f64)> {
        let mut holds: Vec<(f64, f64)> = Vec::new();
        let mut add = |s: f64, e: f64| match holds.last_mut() {
            Some(last) if last.1 >= s - 1e-9 => last.1 = e,
            _ => holds.push((s, e)),
        };
        for c in 0..self.cycles {
            let off = f64::from(c) * self.period;
            add(off, off + self.lead_in);
            for s in &self.steps {
                let end = off + s.start + s.moving;
                add(end, end + s.hold);
            }
        }
        holds
    }

    /// Take-time windows (start, end) in which `part` moves, in time order: between them
    /// the part holds its posture.
    pub fn movements(&self, part: Part) -> Vec<(f64, f64)> {
        self.transitions(part).iter().map(|t| (t.start, t.end)).collect()
    }

    /// The transitions of one part over the take, in time order.
    fn transitions(&self, part: Part) -> Vec<Transition> {
        let p = part.index();
        let mut out = Vec::new();
        for c in 0..self.cycles {
            let off = f64::from(c) * self.period;
            for (k, s) in self.steps.iter().enumerate().filter(|(_, s)| s.moves[p]) {
                let (a, b) = s.window(p);
                out.push(Transition {
                    start: off + a,
                    end: off + b,
                    from: self.postures[k].name(part),
                    to: self.postures[k + 1].name(part),
                });
            }
        }
        out
    }

    /// The ground truth at `fps`, sorted by start frame then part: one row per basic motion,
    /// that is per transition of a part from one posture to another, named `Start > End`.
    /// A part holding its posture through a step gets no row. Each part's rows tile the
    /// take (first from frame 0, last to [`Performance::frames`]); consecutive rows meet in
    /// the middle of a whole-body hold (every site still), the one nearest to the middle of
    /// the part's own still interval, so every boundary is a speed minimum.
    pub fn truth(&self, fps: f32) -> Vec<TruthRow> {
        let frames = self.frames(fps);
        let mut rows = Vec::new();
        if frames == 0 {
            return rows;
        }
        let holds = self.holds();
        for part in Part::ALL {
            part_rows(part, &self.transitions(part), &holds, f64::from(fps), frames, &mut rows);
        }
        rows.sort_by_key(|r| (r.start, r.part));
        rows
    }

    /// Seconds (take time) of every whole-body hold's middle: where all parts are still.
    pub fn hold_middles(&self) -> Vec<f64> {
        self.holds().iter().map(|(s, e)| 0.5 * (s + e)).collect()
    }

    /// Take-time window (start, end) of part `part`'s movement in step `step` of kata
    /// `cycle`, if it moves then.
    pub fn movement_window(&self, cycle: u32, step: usize, part: Part) -> Option<(f64, f64)> {
        let s = self.steps.get(step).filter(|s| s.moves[part.index()] && cycle < self.cycles)?;
        let off = f64::from(cycle) * self.period;
        let (a, b) = s.window(part.index());
        Some((off + a, off + b))
    }
}

/// Candidate katas tried per seed for the one whose planted path closes best.
const CANDIDATES: u64 = 16;

/// The kata of a seed: of several composed from it, the one whose planted path, walked by a
/// reference body without variation, ends nearest to where it began. Lines that go out and
/// come back cancel by themselves; turns to a new axis and the side that leads do not, and
/// what is left must be made up by sliding the feet. Choosing on a reference body keeps the
/// step sequence the same for every actor (stances scale with leg length, so the remainder
/// scales too).
fn closest_kata(seed: u64) -> Kata {
    let reference = Actor::standard(1.70);
    let body = reference.body();
    let miss = |kata: &Kata| {
        let postures = postures_of(kata);
        let keys = resolve_keys(&reference, &body, 0, &postures);
        let (steps, _) = time_steps(kata, &postures, &reference, 1.0);
        natural_path(&body, &steps, &keys).iter().copied().sum::<Vec2>().length()
    };
    let mut best = compose(seed);
    let mut best_miss = miss(&best);
    for i in 1..CANDIDATES {
        let kata = compose(Mix::keyed(seed, i, 0x00c1_05ed).next_u64());
        let m = miss(&kata);
        if m < best_miss {
            (best, best_miss) = (kata, m);
        }
    }
    best
}

/// Postures at every step boundary: the start, then the end of each step.
fn postures_of(kata: &Kata) -> Vec<Postures> {
    let mut postures = vec![Postures::REST];
    postures.extend(kata.steps.iter().map(|s| s.to));
    postures
}

/// The steps of a kata timed at `tempo` for an actor's start heading, and the kata's
/// duration; planting is left to [`Performance::plan_path`].
fn time_steps(kata: &Kata, postures: &[Postures], actor: &Actor, tempo: f64) -> (Vec<Step>, f64) {
    let mut quarters = 0i32;
    let mut t = kata.lead_in / tempo;
    let mut steps = Vec::with_capacity(kata.steps.len());
    for (k, spec) in kata.steps.iter().enumerate() {
        let h0 = heading(actor, quarters);
        quarters += i32::from(spec.turn);
        let mut moves = [false; 5];
        for p in Part::ALL {
            moves[p.index()] = postures[k].name(p) != postures[k + 1].name(p);
        }
        let (moving, hold) = (spec.moving / tempo, spec.hold / tempo);
        steps.push(Step {
            start: t,
            moving,
            hold,
            windows: spec.kind.windows(),
            moves,
            heading: (h0, heading(actor, quarters)),
            support: spec.support,
            travels: moves[Part::Legs.index()] || spec.turn != 0,
            plant: Vec2::ZERO,
            support_foot: (Quat::IDENTITY, Quat::IDENTITY),
            swing_foot: (Quat::IDENTITY, Quat::IDENTITY),
            correction: Vec2::ZERO,
            lift: 0.0,
        });
        t += moving + hold;
    }
    (steps, t)
}

/// The root's displacement over each step with the support foot planted (zero for steps
/// that do not travel).
fn natural_path(body: &Body, steps: &[Step], keys: &[Key]) -> Vec<Vec2> {
    let centre = |key: &Key, side| plant_point(body, key, side);
    steps
        .iter()
        .enumerate()
        .map(|(k, s)| {
            if s.travels {
                turn2(s.heading.0, centre(&keys[k], s.support)) - turn2(s.heading.1, centre(&keys[k + 1], s.support))
            } else {
                Vec2::ZERO
            }
        })
        .collect()
}

/// Heading after `quarters` quarter turns from the actor's start heading.
fn heading(actor: &Actor, quarters: i32) -> f32 {
    (f64::from(actor.heading) + f64::from(quarters) * std::f64::consts::FRAC_PI_2) as f32
}

/// Finishes the legs of a travelling step at raw phase `u` (their joints already
/// interpolated): lifts the swing foot, sets the heading, keeps the support foot turning
/// flat on the floor and the swing foot above it. Returns the heading.
fn legs_between(body: &Body, step: &Step, u: f64, local: &mut Key) -> f32 {
    let s = ease(u) as f32;
    let b = bump(u) as f32;
    let swing = step.support.other();
    if step.lift > 0.0 {
        lift(local, swing, step.lift * b);
    }
    let h = step.heading.0 + (step.heading.1 - step.heading.0) * s;
    local[joint::HIPS] = yaw(h);
    if step.travels {
        let foot = step.support_foot.0.slerp(step.support_foot.1, s);
        set_foot(local, step.support, yaw(h).inverse() * foot);
        let foot = step.swing_foot.0.slerp(step.swing_foot.1, s);
        set_foot(local, swing, yaw(h).inverse() * foot);
        keep_clear(body, local, swing, step.support, CLEARANCE * b);
    }
    h
}

/// Lowest point (largest z) of a foot's sole relative to the pelvis.
fn sole_low(body: &Body, local: &Key, side: Side) -> f32 {
    let [heel, toe] = sole_points(body, local, side);
    heel.z.max(toe.z)
}

/// Keeps the swing foot's sole `clearance` above the support foot's: otherwise a straight
/// back leg swinging under the hips would reach below the floor and push the body (and the
/// planted foot) up. Raises the ankle straight up by exactly the overshoot (the foot keeps
/// its orientation), so the correction is continuous and vanishes when the foot is clear.
fn keep_clear(body: &Body, local: &mut Key, swing: Side, support: Side, clearance: f32) {
    let over = sole_low(body, local, swing) - (sole_low(body, local, support) - clearance);
    if over > 0.0 {
        raise_ankle(body, local, swing, over);
    }
}

/// Two-bone inverse kinematics moving one ankle up by `rise` (pelvis frame) in the leg's
/// own plane of flexion, keeping the foot's orientation. With `rise` 0 it returns the leg
/// unchanged: the interpolated leg is planar (the knee turns about the thigh's +Y only).
fn raise_ankle(body: &Body, local: &mut Key, side: Side, rise: f32) {
    let (thigh, shin, foot) = leg(side);
    let (t, s) = (body.thigh, body.shin);
    let hip = body.offset(thigh);
    let foot_now = foot_rotation(local, side);
    let knee_at = hip + local[thigh] * body.offset(shin);
    let ankle = knee_at + local[thigh] * local[shin] * body.offset(foot);
    let v = ankle - Vec3::new(0.0, 0.0, rise) - hip;
    let d = v.length().clamp(1e-4, (t + s) * 0.9999);
    let dir = v / v.length().max(1e-6);
    let knee = std::f32::consts::PI - ((t * t + s * s - d * d) / (2.0 * t * s)).clamp(-1.0, 1.0).acos();
    let at_hip = ((t * t + d * d - s * s) / (2.0 * t * d)).clamp(-1.0, 1.0).acos();
    let kneecap = local[thigh] * Vec3::X;
    let front = perpendicular(kneecap, dir).unwrap_or(kneecap);
    let thigh_dir = dir * at_hip.cos() + front * at_hip.sin();
    let shin_dir = (dir * d - thigh_dir * t) / s;
    let cap = perpendicular(-shin_dir, thigh_dir).filter(|_| knee > 1e-3).unwrap_or(front);
    local[thigh] = frame(cap, thigh_dir);
    local[shin] = Quat::from_rotation_y(-knee);
    set_foot(local, side, foot_now);
}

/// Adds the swing leg's lift: extra hip flexion (thigh forward, in the pelvis frame) and
/// knee flexion, scaled by `b` ∈ [0, 1].
fn lift(local: &mut Key, swing: Side, b: f32) {
    let (thigh, shin) = match swing {
        Side::Right => (joint::RIGHT_THIGH, joint::RIGHT_SHIN),
        Side::Left => (joint::LEFT_THIGH, joint::LEFT_SHIN),
    };
    local[thigh] = Quat::from_rotation_y(LIFT_HIP * b) * local[thigh];
    local[shin] *= Quat::from_rotation_y(-LIFT_KNEE * b);
}

/// Heel and toe sole points of one foot relative to the pelvis, in the pelvis's heading
/// frame (the `Hips` rotation left out). Walks the leg chain by hand: no buffers.
fn sole_points(body: &Body, local: &Key, side: Side) -> [Vec3; 2] {
    let (thigh, shin, foot) = leg(side);
    let r_thigh = local[thigh];
    let knee = body.offset(thigh) + r_thigh * body.offset(shin);
    let r_shin = r_thigh * local[shin];
    let ankle = knee + r_shin * body.offset(foot);
    let r_foot = r_shin * local[foot];
    [ankle + r_foot * Vec3::new(-body.heel, 0.0, body.ankle), ankle + r_foot * Vec3::new(body.foot, 0.0, body.ankle)]
}

/// Joint indices of one leg: thigh, shin, foot.
fn leg(side: Side) -> (usize, usize, usize) {
    match side {
        Side::Right => (joint::RIGHT_THIGH, joint::RIGHT_SHIN, joint::RIGHT_FOOT),
        Side::Left => (joint::LEFT_THIGH, joint::LEFT_SHIN, joint::LEFT_FOOT),
    }
}

/// Floor position, relative to the pelvis (heading frame), of a foot's mid-foot point
/// (under the foot sensor, near the ball of the foot): the point a planted foot keeps
/// still and pivots about, as a karateka turns on the ball of the foot.
fn plant_point(body: &Body, local: &Key, side: Side) -> Vec2 {
    let [heel, toe] = sole_points(body, local, side);
    let ankle = heel - foot_rotation(local, side) * Vec3::new(-body.heel, 0.0, body.ankle);
    let mid = 0.5 * (ankle + toe);
    Vec2::new(mid.x, mid.y)
}

/// A foot's orientation in the pelvis frame (heading left out).
fn foot_rotation(local: &Key, side: Side) -> Quat {
    let (thigh, shin, foot) = leg(side);
    local[thigh] * local[shin] * local[foot]
}

/// Sets the ankle so that the foot has orientation `foot` in the pelvis frame.
fn set_foot(local: &mut Key, side: Side, foot: Quat) {
    let (thigh, shin, f) = leg(side);
    local[f] = ((local[thigh] * local[shin]).inverse() * foot).normalize();
}

/// Whether a posture is one of attention's: those get the actor's lasting deviation only,
/// not a fresh one each time, so that a kata closes exactly where it opened.
fn is_rest(postures: &Postures, part: Part) -> bool {
    postures.name(part) == Postures::REST.name(part)
}

/// Local rotations at every step boundary. A part that keeps its posture keeps its
/// rotations exactly; a part taking a posture gets the vocabulary's rotations with the
/// actor's lasting deviation for that posture and, except at attention, a fresh one for
/// this repetition (half as large).
fn resolve_keys(actor: &Actor, body: &Body, seed: u64, postures: &[Postures]) -> Vec<Key> {
    let mut keys: Vec<Key> = Vec::with_capacity(postures.len());
    for (k, now) in postures.iter().enumerate() {
        let mut key = keys.last().copied().unwrap_or([Quat::IDENTITY; JOINT_COUNT]);
        for part in Part::ALL {
            let changed = k == 0 || postures[k - 1].name(part) != now.name(part);
            if !changed {
                continue;
            }
            let rotations = part_rotations(actor, body, seed, k, now, part);
            for (&j, q) in part_joints(part).iter().zip(rotations) {
                key[j] = q;
            }
        }
        keys.push(key);
    }
    keys
}

/// A part's posture rotations (in [`part_joints`] order) with the actor's deviations.
fn part_rotations(actor: &Actor, body: &Body, seed: u64, k: usize, now: &Postures, part: Part) -> Vec<Quat> {
    let amount = actor.variation_rad.max(0.0);
    let posture_id = name_hash(now.name(part));
    let mut lasting = Mix::keyed(actor.style_seed, part.index() as u64, posture_id);
    let mut fresh = Mix::keyed(seed ^ actor.style_seed.rotate_left(17), k as u64, part.index() as u64);
    let fresh_amount = if is_rest(now, part) { 0.0 } else { 0.5 * amount };
    let mut rotations: Vec<Quat> = match part {
        Part::Head => head_rotations(now.head).to_vec(),
        Part::Trunk => trunk_rotations(now.trunk).to_vec(),
        Part::RightArm => right_arm_rotations(now.right_arm).to_vec(),
        Part::LeftArm => left_arm_rotations(now.left_arm).to_vec(),
        Part::Legs => {
            let spec = jitter_legs(leg_spec(now.legs), amount, &mut lasting);
            let spec = jitter_legs(spec, fresh_amount, &mut fresh);
            return leg_rotations(spec, body).to_vec();
        }
    };
    if amount > 0.0 {
        for q in &mut rotations {
            let d = Vec3::new(lasting.sym(amount), lasting.sym(amount), lasting.sym(amount))
                + Vec3::new(fresh.sym(fresh_amount), fresh.sym(fresh_amount), fresh.sym(fresh_amount));
            *q = (*q * Quat::from_scaled_axis(d)).normalize();
        }
    }
    rotations
}

/// FNV-1a of a posture name: a stable id for seeding its deviation.
fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}
