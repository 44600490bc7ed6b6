//! The kata: a seeded sequence of full-body steps, the same for every actor.
//!
//! A kata opens from attention (`MusubiDachi`, hands `Yoi`), performs three pairs of
//! lines (to either side and to the front, in a seeded order) — each pair goes out along
//! an axis with two or three moves and comes back along it with the same moves after a
//! 180° turn, as in the Heian/Pinan embusen — turns back to the front and closes to
//! attention where it started. Moves are the classic combinations (step-in punch, rising
//! block, knife-hand block in back or cat stance, outside block, reverse punch, side block,
//! front kick and punch, grab and spear-hand, back-fist in horse stance …), each one or two
//! steps. Only the seed chooses moves, sides and timing, so teacher actors and database
//! actors perform the same names at a given seed.

use super::mix::Mix;
use super::posture::{ArmPosture, HeadPosture, LegPosture, TrunkPosture};
use super::truth::Part;

/// Left or right side of the body.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    Right,
    Left,
}

impl Side {
    pub fn other(self) -> Side {
        match self {
            Side::Right => Side::Left,
            Side::Left => Side::Right,
        }
    }

    /// +1 right, −1 left: the sign of the side's lateral (tracker +Y) direction.
    pub fn sign(self) -> f32 {
        match self {
            Side::Right => 1.0,
            Side::Left => -1.0,
        }
    }
}

/// What every part holds at the end of a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Postures {
    pub head: HeadPosture,
    pub right_arm: ArmPosture,
    pub left_arm: ArmPosture,
    pub trunk: TrunkPosture,
    pub legs: LegPosture,
}

impl Postures {
    /// Attention with the hands ready: where every kata starts and ends.
    pub const REST: Postures = Postures {
        head: HeadPosture::ShomenMuku,
        right_arm: ArmPosture::Yoi,
        left_arm: ArmPosture::Yoi,
        trunk: TrunkPosture::Shomen,
        legs: LegPosture::MusubiDachi,
    };

    /// The posture name of one part.
    pub fn name(&self, part: Part) -> &'static str {
        match part {
            Part::Head => self.head.name(),
            Part::RightArm => self.right_arm.name(),
            Part::LeftArm => self.left_arm.name(),
            Part::Trunk => self.trunk.name(),
            Part::Legs => self.legs.name(),
        }
    }

    fn arm_mut(&mut self, side: Side) -> &mut ArmPosture {
        match side {
            Side::Right => &mut self.right_arm,
            Side::Left => &mut self.left_arm,
        }
    }
}

/// How a step is timed: its base durations and when each part moves within it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Kind {
    /// Opening and closing to attention.
    Formal,
    /// Stepping forward with a technique.
    Step,
    /// Turning to a new line with a technique.
    Turn,
    /// A technique without moving the feet.
    InPlace,
    /// Looking to the next direction before a turn.
    Look,
    /// Kicking out.
    Kick,
}

impl Kind {
    /// Movement and hold (seconds at tempo 1).
    fn base(self) -> (f64, f64) {
        match self {
            Kind::Formal => (1.2, 1.0),
            Kind::Step => (1.0, 0.7),
            Kind::Turn => (1.2, 0.8),
            Kind::InPlace => (0.65, 0.6),
            Kind::Look => (0.5, 0.45),
            Kind::Kick => (0.7, 0.4),
        }
    }

    /// The part of the step's movement (fractions, from–to) in which each part moves, in
    /// [`Part::ALL`] order. The legs carry the body and set the pace; a stepping technique
    /// lands with the stance (kime), the head leads a turn.
    pub(crate) fn windows(self) -> [(f64, f64); 5] {
        match self {
            Kind::Formal => [(0.0, 1.0), (0.1, 1.0), (0.1, 1.0), (0.0, 1.0), (0.0, 1.0)],
            Kind::Step => [(0.0, 0.7), (0.25, 1.0), (0.25, 1.0), (0.15, 1.0), (0.0, 1.0)],
            Kind::Turn => [(0.0, 0.6), (0.3, 1.0), (0.3, 1.0), (0.15, 1.0), (0.0, 1.0)],
            Kind::InPlace => [(0.0, 0.8), (0.0, 1.0), (0.0, 1.0), (0.1, 1.0), (0.0, 1.0)],
            Kind::Look => [(0.0, 1.0), (0.2, 1.0), (0.2, 1.0), (0.2, 1.0), (0.2, 1.0)],
            Kind::Kick => [(0.0, 1.0), (0.1, 1.0), (0.1, 1.0), (0.0, 0.8), (0.0, 1.0)],
        }
    }
}

/// One step of a kata, before timing is scaled and an actor performs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct StepSpec {
    /// Postures at the end of the step.
    pub to: Postures,
    /// Heading change in quarter turns (+ to the right).
    pub turn: i8,
    /// The foot that stays planted while the legs move.
    pub support: Side,
    pub kind: Kind,
    /// Movement and hold, seconds at tempo 1.
    pub moving: f64,
    pub hold: f64,
}

/// A kata: a still lead-in, then its steps.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Kata {
    /// Seconds at tempo 1 standing at attention before the first step.
    pub lead_in: f64,
    pub steps: Vec<StepSpec>,
}

/// The combinations a line is made of, with their seeded options fixed when the line is
/// composed, so that the return line repeats the outward one exactly.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Move {
    OiZuki {
        jodan: bool,
    },
    AgeUke {
        look_up: bool,
    },
    ShutoStep {
        nekoashi: bool,
    },
    SotoUke,
    GyakuZuki,
    YokoUkeGyakuZuki,
    MaeGeriOiZuki,
    TsukamiNukite,
    /// Turn right (else left) into horse (else sumo) stance.
    KibaUraken {
        right: bool,
        shiko: bool,
    },
}

impl Move {
    /// Weights of the move kinds above, in their order.
    const WEIGHTS: [u32; 9] = [3, 2, 2, 1, 2, 1, 2, 1, 1];

    /// A move drawn by weight, its options drawn too.
    fn draw(m: &mut Mix) -> Move {
        let total: u32 = Move::WEIGHTS.iter().sum();
        let mut r = m.below(total as usize) as u32;
        let mut kind = 0;
        for (i, w) in Move::WEIGHTS.iter().enumerate() {
            if r < *w {
                kind = i;
                break;
            }
            r -= w;
        }
        match kind {
            0 => Move::OiZuki { jodan: m.chance(0.3) },
            1 => Move::AgeUke { look_up: m.chance(0.4) },
            2 => Move::ShutoStep { nekoashi: m.chance(0.35) },
            3 => Move::SotoUke,
            4 => Move::GyakuZuki,
            5 => Move::YokoUkeGyakuZuki,
            6 => Move::MaeGeriOiZuki,
            7 => Move::TsukamiNukite,
            _ => Move::KibaUraken { right: m.chance(0.5), shiko: m.chance(0.3) },
        }
    }

    /// Moves performed from a front stance only (they keep the feet where they are).
    fn needs_front_stance(self) -> bool {
        matches!(self, Move::GyakuZuki | Move::YokoUkeGyakuZuki | Move::TsukamiNukite)
    }
}

fn zenkutsu(front: Side) -> LegPosture {
    match front {
        Side::Right => LegPosture::MigiZenkutsuDachi,
        Side::Left => LegPosture::HidariZenkutsuDachi,
    }
}

fn kokutsu(front: Side) -> LegPosture {
    match front {
        Side::Right => LegPosture::MigiKokutsuDachi,
        Side::Left => LegPosture::HidariKokutsuDachi,
    }
}

fn nekoashi(front: Side) -> LegPosture {
    match front {
        Side::Right => LegPosture::MigiNekoashiDachi,
        Side::Left => LegPosture::HidariNekoashiDachi,
    }
}

fn mae_geri(kicking: Side) -> LegPosture {
    match kicking {
        Side::Right => LegPosture::MigiMaeGeri,
        Side::Left => LegPosture::HidariMaeGeri,
    }
}

fn hanmi(forward: Side) -> TrunkPosture {
    match forward {
        Side::Right => TrunkPosture::MigiHanmi,
        Side::Left => TrunkPosture::HidariHanmi,
    }
}

fn muku(side: Side) -> HeadPosture {
    match side {
        Side::Right => HeadPosture::MigiMuku,
        Side::Left => HeadPosture::HidariMuku,
    }
}

/// Builds a kata step by step, tracking the current postures, front foot and heading.
struct Composer {
    m: Mix,
    now: Postures,
    /// The foot in front (for the stances with one); after the opening, the left, so the
    /// first step forward is with the right foot.
    front: Side,
    /// Heading in quarter turns from the start.
    quarters: i32,
    steps: Vec<StepSpec>,
}

impl Composer {
    /// Appends a step, unless it would change nothing (a repeated reverse punch): a step
    /// in which nothing moves would be a hold, not a step.
    fn push(&mut self, kind: Kind, support: Side, turn: i8, change: impl FnOnce(&mut Postures)) {
        let before = self.now;
        change(&mut self.now);
        if self.now == before && turn == 0 {
            return;
        }
        let (moving, hold) = kind.base();
        let spread = |m: &mut Mix| 1.0 + f64::from(m.sym(0.12));
        let moving = moving * spread(&mut self.m);
        let hold = hold * spread(&mut self.m);
        self.quarters += i32::from(turn);
        self.steps.push(StepSpec { to: self.now, turn, support, kind, moving, hold });
    }

    fn in_front_stance(&self) -> bool {
        matches!(self.now.legs, LegPosture::MigiZenkutsuDachi | LegPosture::HidariZenkutsuDachi)
    }

    /// Turns to face `target` (quarter turns from the start): look, then turn with a block.
    ///
    /// A quarter turn steps out towards the new direction with the foot on that side,
    /// pivoting on the other. A half turn is the kihon turn: both feet pivot where they
    /// stand, the back foot becoming the front one, turning towards its side; the body stays
    /// nearly in place, so a line and its return line end where the first began.
    fn turn_to(&mut self, target: i32) {
        let (q, side, support) = match (target - self.quarters).rem_euclid(4) {
            0 => return,
            1 => (1, Side::Right, Side::Left),
            3 => (-1, Side::Left, Side::Right),
            _ => {
                let back = self.front.other();
                (if back == Side::Right { 2 } else { -2 }, back, self.front)
            }
        };
        if self.now.head != muku(side) {
            self.push(Kind::Look, support, 0, |p| p.head = muku(side));
        }
        let mut technique = self.m.below(4);
        // The stance must change, or the legs would turn without a posture to show it.
        if technique != 2 && self.now.legs == zenkutsu(side) {
            technique = 2;
        } else if technique == 2 && self.now.legs == kokutsu(side) {
            technique = 0;
        }
        let down = self.m.chance(0.3);
        self.push(Kind::Turn, support, q, |p| {
            p.head = if down && technique != 2 { HeadPosture::ShitaMuku } else { HeadPosture::ShomenMuku };
            match technique {
                2 => {
                    p.legs = kokutsu(side);
                    *p.arm_mut(side) = ArmPosture::ShutoUke;
                    *p.arm_mut(side.other()) = ArmPosture::ShutoKamae;
                }
                3 => {
                    p.legs = zenkutsu(side);
                    *p.arm_mut(side) = ArmPosture::ChudanSotoUke;
                    *p.arm_mut(side.other()) = ArmPosture::Hikite;
                }
                _ => {
                    p.legs = zenkutsu(side);
                    *p.arm_mut(side) = ArmPosture::GedanBarai;
                    *p.arm_mut(side.other()) = ArmPosture::Hikite;
                }
            }
            p.trunk = hanmi(side);
        });
        self.front = side;
    }

    /// A step forward with the back foot, which becomes the front one.
    fn step_in(&mut self, legs: LegPosture, technique: impl FnOnce(&mut Postures, Side, Side)) {
        let (old, new) = (self.front, self.front.other());
        self.push(Kind::Step, old, 0, |p| {
            p.legs = legs;
            p.head = HeadPosture::ShomenMuku;
            technique(p, new, old);
        });
        self.front = new;
    }

    fn perform(&mut self, mv: Move) {
        let mv = if mv.needs_front_stance() && !self.in_front_stance() { Move::OiZuki { jodan: false } } else { mv };
        let new = self.front.other();
        match mv {
            Move::OiZuki { jodan } => {
                self.step_in(zenkutsu(new), |p, n, f| {
                    *p.arm_mut(n) = if jodan { ArmPosture::SeikenJodanTsuki } else { ArmPosture::SeikenChudanTsuki };
                    *p.arm_mut(f) = ArmPosture::Hikite;
                    p.trunk = TrunkPosture::Shomen;
                });
            }
            Move::AgeUke { look_up } => {
                self.step_in(zenkutsu(new), |p, n, f| {
                    *p.arm_mut(n) = ArmPosture::JodanAgeUke;
                    *p.arm_mut(f) = ArmPosture::Hikite;
                    p.trunk = hanmi(n);
                    if look_up {
                        p.head = HeadPosture::UeMuku;
                    }
                });
            }
            Move::ShutoStep { nekoashi: neko } => {
                let legs = if neko { nekoashi(new) } else { kokutsu(new) };
                self.step_in(legs, |p, n, f| {
                    *p.arm_mut(n) = ArmPosture::ShutoUke;
                    *p.arm_mut(f) = ArmPosture::ShutoKamae;
                    p.trunk = hanmi(n);
                });
            }
            Move::SotoUke => self.step_in(zenkutsu(new), |p, n, f| {
                *p.arm_mut(n) = ArmPosture::ChudanSotoUke;
                *p.arm_mut(f) = ArmPosture::Hikite;
                p.trunk = hanmi(f);
            }),
            Move::GyakuZuki => self.gyaku_zuki(),
            Move::YokoUkeGyakuZuki => {
                let f = self.front;
                self.push(Kind::InPlace, f, 0, |p| {
                    *p.arm_mut(f) = ArmPosture::ChudanYokoUke;
                    *p.arm_mut(f.other()) = ArmPosture::Hikite;
                    p.trunk = hanmi(f);
                });
                self.gyaku_zuki();
            }
            Move::MaeGeriOiZuki => {
                let f = self.front;
                self.push(Kind::Kick, f, 0, |p| {
                    p.legs = mae_geri(f.other());
                    p.trunk = TrunkPosture::UshiroSori;
                });
                self.step_in(zenkutsu(new), |p, n, f| {
                    *p.arm_mut(n) = ArmPosture::SeikenChudanTsuki;
                    *p.arm_mut(f) = ArmPosture::Hikite;
                    p.trunk = TrunkPosture::Shomen;
                });
            }
            Move::TsukamiNukite => {
                let f = self.front;
                self.push(Kind::InPlace, f, 0, |p| {
                    *p.arm_mut(f) = ArmPosture::TsukamiHikiyose;
                    *p.arm_mut(f.other()) = ArmPosture::ChudanKamae;
                    p.trunk = TrunkPosture::Shomen;
                });
                self.push(Kind::InPlace, f, 0, |p| {
                    *p.arm_mut(f) = ArmPosture::NukiteChudanTsuki;
                    *p.arm_mut(f.other()) = ArmPosture::Hikite;
                    p.trunk = TrunkPosture::MaeKagami;
                });
            }
            Move::KibaUraken { right, shiko } => self.kiba_uraken(right, shiko),
        }
    }

    /// Reverse punch with the rear arm from a front stance.
    fn gyaku_zuki(&mut self) {
        let f = self.front;
        self.push(Kind::InPlace, f, 0, |p| {
            *p.arm_mut(f.other()) = ArmPosture::SeikenChudanTsuki;
            *p.arm_mut(f) = ArmPosture::Hikite;
            p.trunk = hanmi(f.other());
        });
    }

    /// Turn sideways into horse stance with a back-fist along the line, then turn back
    /// stepping forward with a reverse punch: no net change of heading.
    fn kiba_uraken(&mut self, right: bool, shiko: bool) {
        let q: i8 = if right { 1 } else { -1 };
        // Turning right puts the line on the body's left.
        let s = if q > 0 { Side::Left } else { Side::Right };
        let legs = if shiko { LegPosture::ShikoDachi } else { LegPosture::KibaDachi };
        let f = self.front;
        self.push(Kind::Turn, f, q, |p| {
            p.legs = legs;
            *p.arm_mut(s) = ArmPosture::UrakenJodanUchi;
            *p.arm_mut(s.other()) = ArmPosture::Hikite;
            p.trunk = TrunkPosture::Shomen;
            p.head = muku(s);
        });
        self.push(Kind::Turn, s.other(), -q, |p| {
            p.legs = zenkutsu(s);
            *p.arm_mut(s.other()) = ArmPosture::SeikenChudanTsuki;
            *p.arm_mut(s) = ArmPosture::Hikite;
            p.trunk = hanmi(s.other());
            p.head = HeadPosture::ShomenMuku;
        });
        self.front = s;
    }

    /// Back to the start's heading, feet together, hands ready: the closing.
    fn close(&mut self) {
        self.turn_to(0);
        let f = self.front;
        self.push(Kind::Formal, f, 0, |p| {
            *p = Postures { legs: LegPosture::HeikoDachi, ..Postures::REST };
        });
        self.push(Kind::Formal, Side::Right, 0, |p| *p = Postures::REST);
    }
}

/// The kata of a seed.
pub(crate) fn compose(seed: u64) -> Kata {
    let mut c = Composer { m: Mix::new(seed), now: Postures::REST, front: Side::Left, quarters: 0, steps: Vec::new() };
    c.push(Kind::Formal, Side::Right, 0, |p| p.legs = LegPosture::HeikoDachi);
    let mut axes = [1, -1, 0];
    for i in (1..axes.len()).rev() {
        axes.swap(i, c.m.below(i + 1));
    }
    for &axis in &axes {
        let n = 2 + c.m.below(2);
        let moves: Vec<Move> = (0..n).map(|_| Move::draw(&mut c.m)).collect();
        for target in [axis, axis + 2] {
            c.turn_to(target);
            for &mv in &moves {
                c.perform(mv);
            }
        }
    }
    c.close();
    Kata { lead_in: 1.5, steps: c.steps }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kata_returns_to_the_start() {
        for seed in 0..50 {
            let k = compose(seed);
            let quarters: i32 = k.steps.iter().map(|s| i32::from(s.turn)).sum();
            assert_eq!(quarters.rem_euclid(4), 0, "seed {seed}");
            assert_eq!(k.steps.last().map(|s| s.to), Some(Postures::REST));
            assert!((24..=50).contains(&k.steps.len()), "seed {seed}: {} steps", k.steps.len());
        }
    }

    #[test]
    fn every_step_changes_something_and_turns_change_the_stance() {
        for seed in 0..50 {
            let k = compose(seed);
            let mut prev = Postures::REST;
            for (i, s) in k.steps.iter().enumerate() {
                assert_ne!(s.to, prev, "seed {seed} step {i} changes nothing");
                if s.turn != 0 {
                    assert_ne!(s.to.legs, prev.legs, "seed {seed} step {i} turns on the spot");
                }
                prev = s.to;
            }
        }
    }
}
