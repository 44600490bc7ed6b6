//! Records: the 14-bit words, the output formats, scaling and the rotation convention.
//!
//! Both directions live here so that the simulator's encoder and the daemon's decoder
//! cannot drift apart: one [`Codec`] value carries every choice the spec leaves open
//! (the scaling divisor, the quaternion/matrix convention) and is used by both.

use crate::frame::{Pose, Sample};
use crate::units::{self, euler_deg_from_quat, half_sin_cos_deg, quat_from_euler_deg, quat_from_half_sin_cos, INCH};
use glam::{Mat3, Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::sync::OnceLock;

/// Bit 7 of the first byte of every bird's record, clear on every other byte: the
/// lexer resynchronizes on it.
pub const PHASING_BIT: u8 = 0x80;
/// The largest word the device can send (`0x7FFC`, 14 bits shifted left by 2).
pub const WORD_MAX: i16 = 0x7FFC;
/// The smallest word the device can send.
pub const WORD_MIN: i16 = i16::MIN;
/// Position full scale with parameter 3 = 0 (standard range transmitter).
pub const FULL_SCALE_STANDARD_IN: f32 = 36.0;
/// Position full scale with parameter 3 = 1.
pub const FULL_SCALE_EXTENDED_IN: f32 = 72.0;
/// Position full scale with an extended-range controller (ERC) in the flock.
pub const FULL_SCALE_ERC_IN: f32 = 144.0;
/// Angle full scale in degrees.
pub const ANGLE_FULL_SCALE_DEG: f32 = 180.0;
/// The longest record: POSITION/MATRIX (24 bytes) + button + address.
pub const MAX_RECORD_LEN: usize = 26;

/// Slack for the decoder's own f32 arithmetic in the rotation checks (a few ulps of 1,
/// some 30 times below the quantization's bound).
const ARITHMETIC_SLACK: f32 = 1e-5;

/// Decodes one word from its two bytes (LS first, 7 data bits each, phasing bit ignored).
pub fn decode_word(ls: u8, ms: u8) -> i16 {
    ((((ms & 0x7F) as u16) << 9) | (((ls & 0x7F) as u16) << 2)) as i16
}

/// Encodes one word as its two bytes `[LS, MS]`, bit 7 clear on both. The two low bits
/// of `v` are not representable and are dropped.
pub fn encode_word(v: i16) -> [u8; 2] {
    let u = v as u16;
    [((u >> 2) & 0x7F) as u8, ((u >> 9) & 0x7F) as u8]
}

/// The divisor of `value = v / divisor × full scale`. The spec's drivers disagree, so it
/// is configuration; the device's own worked example decodes exactly with 32768.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ScaleDivisor {
    /// 32768, as the spec and VRPN use (the worked examples match it to 4 decimals).
    #[default]
    #[serde(rename = "32768")]
    D32768,
    /// 32767, as a few drivers use.
    #[serde(rename = "32767")]
    D32767,
}

impl ScaleDivisor {
    /// The divisor as a number.
    pub fn value(self) -> f32 {
        match self {
            ScaleDivisor::D32768 => 32768.0,
            ScaleDivisor::D32767 => 32767.0,
        }
    }
}

/// Which rotation the device's quaternion and matrix describe, relative to the rotation
/// of its Euler angles (sensor → tracker, `Rz(az)·Ry(el)·Rx(roll)`, see `units.rs`).
///
/// The default is [`QuatConvention::Inverse`]: Ascension documents the matrix as
/// `M11 = cos E·cos A, M12 = cos E·sin A, M13 = −sin E, …`, which is the transpose of the
/// Euler rotation (tracker → sensor), and the drivers that compared the quaternion output
/// against the angles found it describing that same inverse rotation. The spec marks this
/// disputed, so [`QuatConvention::Direct`] is available; encoder and decoder use the same
/// value, and the tests pin the default against the angles of the same pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QuatConvention {
    /// Quaternion and matrix describe the inverse of the Euler rotation (tracker → sensor).
    #[default]
    Inverse,
    /// Quaternion and matrix describe the Euler rotation itself (sensor → tracker).
    Direct,
}

/// What orientation a format carries.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Orientation {
    /// None: decoded as identity.
    None,
    /// Azimuth, elevation, roll in degrees.
    Angles,
    /// Nine matrix elements, column by column.
    Matrix,
    /// q0 (scalar), q1, q2, q3.
    Quaternion,
}

/// The seven output formats and their command bytes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    /// X Y Z (`V`).
    Position,
    /// Azimuth, elevation, roll (`W`).
    Angles,
    /// Rotation matrix (`X`).
    Matrix,
    /// Position then angles (`Y`): the compact 6-DOF format, the device's own at power-on.
    #[default]
    PositionAngles,
    /// Position then matrix (`Z`).
    PositionMatrix,
    /// Quaternion (`\`).
    Quaternion,
    /// Position then quaternion (`]`).
    PositionQuaternion,
}

impl Format {
    /// Every format, in command-byte order.
    pub const ALL: [Format; 7] = [
        Format::Position,
        Format::Angles,
        Format::Matrix,
        Format::PositionAngles,
        Format::PositionMatrix,
        Format::Quaternion,
        Format::PositionQuaternion,
    ];

    /// The command byte that selects this format.
    pub fn byte(self) -> u8 {
        match self {
            Format::Position => b'V',
            Format::Angles => b'W',
            Format::Matrix => b'X',
            Format::PositionAngles => b'Y',
            Format::PositionMatrix => b'Z',
            Format::Quaternion => b'\\',
            Format::PositionQuaternion => b']',
        }
    }

    /// The format a command byte selects.
    pub fn from_byte(b: u8) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.byte() == b)
    }

    /// Number of 14-bit words in a record.
    pub fn words(self) -> usize {
        match self {
            Format::Position | Format::Angles => 3,
            Format::Matrix => 9,
            Format::PositionAngles => 6,
            Format::PositionMatrix => 12,
            Format::Quaternion => 4,
            Format::PositionQuaternion => 7,
        }
    }

    /// Whether the record starts with X Y Z.
    pub fn has_position(self) -> bool {
        matches!(self, Format::Position | Format::PositionAngles | Format::PositionMatrix | Format::PositionQuaternion)
    }

    /// What orientation the record carries after the position (if any).
    pub fn orientation(self) -> Orientation {
        match self {
            Format::Position => Orientation::None,
            Format::Angles | Format::PositionAngles => Orientation::Angles,
            Format::Matrix | Format::PositionMatrix => Orientation::Matrix,
            Format::Quaternion | Format::PositionQuaternion => Orientation::Quaternion,
        }
    }

    /// Bytes of one bird's record: the words, plus the button byte in button mode, plus
    /// the address byte in group mode.
    pub fn record_len(self, button: bool, group: bool) -> usize {
        2 * self.words() + button as usize + group as usize
    }

    /// The format's code in bits 1–4 of the bird status word (parameter 0): the command
    /// byte's distance from `V`, plus one (`[` between `Z` and `\` is unused).
    pub fn status_code(self) -> u16 {
        (self.byte() - b'V') as u16 + 1
    }

    /// The format a status code names.
    pub fn from_status_code(code: u16) -> Option<Format> {
        Format::ALL.into_iter().find(|f| f.status_code() == code)
    }
}

/// The shape of one bird's record on the wire: what the lexer must know to cut records.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RecordLayout {
    /// The output format.
    pub format: Format,
    /// Button mode: one button byte after the data.
    pub button: bool,
    /// Group mode: one address byte after the data (and button byte).
    pub group: bool,
}

impl RecordLayout {
    /// Bytes of one record.
    pub fn len(&self) -> usize {
        self.format.record_len(self.button, self.group)
    }

    /// Bytes of the data words alone.
    pub fn data_len(&self) -> usize {
        2 * self.format.words()
    }

    /// Never true (every format has words); present for clippy's `len_without_is_empty`.
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// The numbers of one record, in the device's units (inches, degrees, unitless elements),
/// in wire order; only the first `format.words()` entries are used.
pub type RecordValues = [f32; 12];

/// Scaling and convention shared by encoder and decoder.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Codec {
    /// Position full scale in inches: 36, 72 (parameter 3 = 1) or 144 (ERC).
    pub full_scale_in: f32,
    /// The scaling divisor.
    pub divisor: ScaleDivisor,
    /// Which rotation quaternion and matrix describe.
    pub convention: QuatConvention,
}

impl Default for Codec {
    fn default() -> Self {
        Codec::new(FULL_SCALE_STANDARD_IN)
    }
}

impl Codec {
    /// A codec with the default divisor (32768) and convention (inverse).
    pub fn new(full_scale_in: f32) -> Codec {
        Codec { full_scale_in, divisor: ScaleDivisor::default(), convention: QuatConvention::default() }
    }

    /// The value one word step (4 in `v`, the 14-bit resolution) stands for at `full_scale`.
    pub fn lsb(&self, full_scale: f32) -> f32 {
        4.0 * full_scale / self.divisor.value()
    }

    /// The value of word `v` at `full_scale`.
    pub fn from_word(&self, v: i16, full_scale: f32) -> f32 {
        v as f32 / self.divisor.value() * full_scale
    }

    /// The word nearest `x` at `full_scale`, clamped to the representable range as the
    /// device does; the flag says the word sits at an end of the range (saturated).
    /// A non-finite `x` gives 0, saturated.
    pub fn to_word(&self, x: f32, full_scale: f32) -> (i16, bool) {
        let w = (x / full_scale * self.divisor.value() / 4.0).round();
        if !w.is_finite() {
            return (0, true);
        }
        let v = (w.clamp(-8192.0, 8191.0) as i32 * 4) as i16;
        (v, is_saturated_word(v))
    }

    /// The word of an angle in degrees, wrapped (not clamped) into [−180°, 180°).
    pub fn angle_word(&self, deg: f32) -> i16 {
        let w = (deg / ANGLE_FULL_SCALE_DEG * self.divisor.value() / 4.0).round();
        if !w.is_finite() {
            return 0;
        }
        let wrapped = (w as i64 + 8192).rem_euclid(16384) - 8192;
        (wrapped * 4) as i16
    }

    /// The record's numbers for `pose`, in the device's units and wire order.
    pub fn record_values(&self, format: Format, pose: &Pose) -> RecordValues {
        let mut vals = [0.0; 12];
        let mut n = 0;
        if format.has_position() {
            let p = pose.pos / INCH;
            vals[..3].copy_from_slice(&[p.x, p.y, p.z]);
            n = 3;
        }
        match format.orientation() {
            Orientation::None => {}
            Orientation::Angles => vals[n..n + 3].copy_from_slice(&euler_deg_from_quat(pose.rot)),
            Orientation::Matrix => vals[n..n + 9].copy_from_slice(&self.device_matrix(pose.rot).to_cols_array()),
            Orientation::Quaternion => {
                let q = self.device_quat(pose.rot);
                vals[n..n + 4].copy_from_slice(&[q.w, q.x, q.y, q.z]);
            }
        }
        vals
    }

    /// Appends one bird's record for `pose` in `format`: the words (phasing bit on the
    /// first byte), then `button` if in button mode, then `address` if in group mode.
    /// Positions beyond full scale are clamped; returns whether any position word is
    /// saturated.
    pub fn encode_record(
        &self,
        out: &mut Vec<u8>,
        format: Format,
        pose: &Pose,
        address: Option<u8>,
        button: Option<u8>,
    ) -> bool {
        let vals = self.record_values(format, pose);
        let start = out.len();
        let mut saturated = false;
        for (i, &x) in vals[..format.words()].iter().enumerate() {
            let v = match word_kind(format, i) {
                WordKind::Position => {
                    let (v, sat) = self.to_word(x, self.full_scale_in);
                    saturated |= sat;
                    v
                }
                WordKind::Angle => self.angle_word(x),
                WordKind::Element => self.to_word(x, 1.0).0,
            };
            out.extend_from_slice(&encode_word(v));
        }
        out[start] |= PHASING_BIT;
        if let Some(b) = button {
            out.push(b & 0x7F);
        }
        if let Some(a) = address {
            out.push(a & 0x7F);
        }
        saturated
    }

    /// The record's numbers from its data bytes (`2 × words` bytes, phasing bit ignored),
    /// in the device's units; `None` if `data` is too short.
    pub fn decode_values(&self, format: Format, data: &[u8]) -> Option<RecordValues> {
        Some(self.scale_words(format, &record_words(format, data)?))
    }

    /// Decodes one record's data bytes into a valid sample (metres, sensor → tracker
    /// quaternion). `None` when the bytes cannot be a device record: too short, or a
    /// quaternion / matrix that is not a rotation (the lexer counts it as rejected).
    pub fn decode_record(&self, format: Format, data: &[u8]) -> Option<Sample> {
        let words = record_words(format, data)?;
        let vals = self.scale_words(format, &words);
        let mut sample = Sample::valid(Pose::IDENTITY);
        let mut n = 0;
        if format.has_position() {
            sample.pose.pos = Vec3::new(vals[0], vals[1], vals[2]) * INCH;
            sample.saturated = words[..3].iter().any(|&v| is_saturated_word(v));
            n = 3;
        }
        sample.pose.rot = match format.orientation() {
            Orientation::None => Quat::IDENTITY,
            Orientation::Angles => quat_from_euler_deg(vals[n], vals[n + 1], vals[n + 2]),
            Orientation::Matrix => self.rotation_of_matrix(&vals[n..n + 9])?,
            Orientation::Quaternion => self.rotation_of_quat(&vals[n..n + 4])?,
        };
        Some(sample)
    }

    /// [`Codec::from_word`] with the divisor a constant of each arm, so that the compiler
    /// turns the division by 32768 into the (exact) multiplication by its reciprocal. The
    /// same value, bit for bit.
    #[inline(always)]
    fn value_of_word(&self, v: i16, full_scale: f32) -> f32 {
        match self.divisor {
            ScaleDivisor::D32768 => v as f32 / 32768.0 * full_scale,
            ScaleDivisor::D32767 => v as f32 / 32767.0 * full_scale,
        }
    }

    /// [`Codec::decode_record`] of the first `2 × format.words()` bytes of a lexer's record
    /// buffer: the same result, bit for bit, without the intermediate word and value
    /// arrays or the generic Euler conversion. The lexer's per-record path.
    #[inline]
    pub(crate) fn decode_record_fast(&self, format: Format, data: &[u8; MAX_RECORD_LEN]) -> Option<Sample> {
        let word = |i: usize| decode_word(data[2 * i], data[2 * i + 1]);
        let mut sample = Sample::valid(Pose::IDENTITY);
        if format.has_position() {
            let (x, y, z) = (word(0), word(1), word(2));
            let fs = self.full_scale_in;
            sample.pose.pos =
                Vec3::new(self.value_of_word(x, fs), self.value_of_word(y, fs), self.value_of_word(z, fs)) * INCH;
            sample.saturated = is_saturated_word(x) | is_saturated_word(y) | is_saturated_word(z);
        }
        match format.orientation() {
            Orientation::None => {}
            Orientation::Angles => {
                let n = if format.has_position() { 3 } else { 0 };
                let table = half_angle_table(self.divisor);
                let half = |i: usize| table[angle_index(word(n + i))];
                sample.pose.rot = quat_from_half_sin_cos(half(0), half(1), half(2));
            }
            // No trigonometry to save here: the reference path, with its rotation checks.
            Orientation::Matrix | Orientation::Quaternion => return self.decode_record(format, data),
        }
        Some(sample)
    }

    /// The words' values in the device's units.
    fn scale_words(&self, format: Format, words: &[i16; 12]) -> RecordValues {
        let mut vals = [0.0; 12];
        for (i, (val, &v)) in vals.iter_mut().zip(words).take(format.words()).enumerate() {
            *val = match word_kind(format, i) {
                WordKind::Position => self.from_word(v, self.full_scale_in),
                WordKind::Angle => self.from_word(v, ANGLE_FULL_SCALE_DEG),
                WordKind::Element => self.from_word(v, 1.0),
            };
        }
        vals
    }

    /// The quaternion the device sends for a sensor → tracker rotation, scalar part ≥ 0.
    pub fn device_quat(&self, rot: Quat) -> Quat {
        let q = match self.convention {
            QuatConvention::Inverse => rot.conjugate(),
            QuatConvention::Direct => rot,
        }
        .normalize();
        if q.w < 0.0 {
            -q
        } else {
            q
        }
    }

    /// The matrix the device sends for a sensor → tracker rotation (sent column by column).
    pub fn device_matrix(&self, rot: Quat) -> Mat3 {
        let m = Mat3::from_quat(rot);
        match self.convention {
            QuatConvention::Inverse => m.transpose(),
            QuatConvention::Direct => m,
        }
    }

    /// How far from unit length (squared) a quaternion, or from orthonormal (each element
    /// of `MᵀM − I`) a matrix, the device can send: each element is a 14-bit word, off
    /// from the true value by at most one step (rounded or truncated to the spec's
    /// resolution, full scale / 8192; +1.0 itself goes out as 0.99988, one step short), so
    /// the deviation stays within [`units::unit_tolerance`] of that step over the
    /// `elements` of a quaternion (4) or a matrix column (3). A byte corrupted on the line
    /// moves one element by a multiple of 1/8192 (LS byte) or 1/64 (MS byte), which puts
    /// the length beyond this bound unless the new value happens to keep it (in effect an
    /// element's sign flipped: a rare coincidence of both bytes, measured in the tests).
    /// The LS byte alone turns a rotation by at most 1.8°.
    pub fn unit_tolerance(&self, elements: usize) -> f32 {
        units::unit_tolerance(elements, self.lsb(1.0)) + ARITHMETIC_SLACK
    }

    fn rotation_of_quat(&self, v: &[f32]) -> Option<Quat> {
        let q = units::rotation_of_unit_quat(Quat::from_xyzw(v[1], v[2], v[3], v[0]), self.unit_tolerance(4))?;
        Some(match self.convention {
            QuatConvention::Inverse => q.conjugate(),
            QuatConvention::Direct => q,
        })
    }

    fn rotation_of_matrix(&self, v: &[f32]) -> Option<Quat> {
        let d = Mat3::from_cols_slice(v);
        let q = units::rotation_of_orthonormal(d, self.unit_tolerance(3))?;
        Some(match self.convention {
            QuatConvention::Inverse => q.conjugate(),
            QuatConvention::Direct => q,
        })
    }
}

/// Values an angle word can take: 14 bits.
const ANGLE_WORDS: usize = 1 << 14;

/// `(sin, cos)` of half of each angle word's angle, indexed by [`angle_index`].
type HalfAngleTable = [(f32, f32); ANGLE_WORDS];

/// The index of angle word `v` (low two bits always 0) in a [`HalfAngleTable`].
#[inline(always)]
fn angle_index(v: i16) -> usize {
    (v as u16 >> 2) as usize & (ANGLE_WORDS - 1)
}

/// The table of `(sin, cos)` of the half angles of every angle word at `divisor`, as
/// [`Codec::decode_record`] computes them (the same function of the same value, so a
/// look-up is bit-identical to the computation): an angle has only 2^14 values, and three
/// `sin_cos` per record were the decoder's largest cost. Built once per divisor, on first
/// use (128 KiB, 16 384 `sin_cos`); the lexer asks for it when it is built.
pub(crate) fn half_angle_table(divisor: ScaleDivisor) -> &'static HalfAngleTable {
    static TABLES: [OnceLock<Box<HalfAngleTable>>; 2] = [OnceLock::new(), OnceLock::new()];
    let slot = match divisor {
        ScaleDivisor::D32768 => &TABLES[0],
        ScaleDivisor::D32767 => &TABLES[1],
    };
    slot.get_or_init(|| {
        let codec = Codec { divisor, ..Codec::default() };
        let table: Vec<(f32, f32)> = (0..ANGLE_WORDS)
            .map(|k| half_sin_cos_deg(codec.value_of_word(((k as u16) << 2) as i16, ANGLE_FULL_SCALE_DEG)))
            .collect();
        // Built on the heap directly (a boxed array literal may pass through the stack).
        match table.into_boxed_slice().try_into() {
            Ok(table) => table,
            Err(_) => unreachable!("the table has ANGLE_WORDS entries"),
        }
    })
}

/// A position word at either end of the range: the device could not represent the value.
pub fn is_saturated_word(v: i16) -> bool {
    v == WORD_MIN || v == WORD_MAX
}

/// [`Codec::encode_record`] with the default divisor and convention at `full_scale_in`.
pub fn encode_record(
    out: &mut Vec<u8>,
    format: Format,
    pose: &Pose,
    full_scale_in: f32,
    address: Option<u8>,
    button: Option<u8>,
) -> bool {
    Codec::new(full_scale_in).encode_record(out, format, pose, address, button)
}

/// The words of a record's data bytes; `None` if `data` is too short.
fn record_words(format: Format, data: &[u8]) -> Option<[i16; 12]> {
    let data = data.get(..2 * format.words())?;
    let mut words = [0i16; 12];
    for (w, pair) in words.iter_mut().zip(data.chunks_exact(2)) {
        *w = decode_word(pair[0], pair[1]);
    }
    Some(words)
}

#[derive(Clone, Copy, PartialEq, Eq)]
enum WordKind {
    Position,
    Angle,
    Element,
}

fn word_kind(format: Format, i: usize) -> WordKind {
    if format.has_position() && i < 3 {
        return WordKind::Position;
    }
    match format.orientation() {
        Orientation::Angles => WordKind::Angle,
        _ => WordKind::Element,
    }
}

/// The angle in radians of the rotation between two unit quaternions, accurate for small
/// angles (unlike `acos` of the dot product in f32).
#[cfg(test)]
pub(crate) fn rotation_angle(a: Quat, b: Quat) -> f32 {
    let d = a.conjugate() * b;
    2.0 * Vec3::new(d.x, d.y, d.z).length().atan2(d.w.abs())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::quat_from_euler;
    use proptest::prelude::*;

    fn bytes(hex: &str) -> Vec<u8> {
        hex.split_whitespace().map(|h| u8::from_str_radix(h, 16).unwrap()).collect()
    }

    #[test]
    fn word_formula_matches_the_spec() {
        assert_eq!(decode_word(0xE3, 0x11), 9100);
        assert_eq!(decode_word(0x0E, 0x77), -4552);
        assert_eq!(decode_word(0x7F, 0x3F), WORD_MAX);
        assert_eq!(decode_word(0x00, 0x40), WORD_MIN);
        for v in [0i16, 4, -4, 9100, -4552, WORD_MAX, WORD_MIN] {
            let [ls, ms] = encode_word(v);
            assert_eq!(ls & 0x80 | ms & 0x80, 0);
            assert_eq!(decode_word(ls, ms), v);
        }
    }

    #[test]
    fn worked_example_position_quaternion() {
        let rec = bytes("e3 11 0e 77 47 23 7f 3f 00 00 00 00 00 00 01");
        let layout = RecordLayout { format: Format::PositionQuaternion, button: false, group: true };
        assert_eq!(rec.len(), layout.len());
        let codec = Codec::new(FULL_SCALE_STANDARD_IN);
        let v = codec.decode_values(Format::PositionQuaternion, &rec).unwrap();
        assert!((v[0] - 9.9976).abs() < 5e-5, "X {}", v[0]);
        assert!((v[1] + 5.0010).abs() < 5e-5, "Y {}", v[1]);
        assert!((v[2] - 19.9995).abs() < 5e-5, "Z {}", v[2]);
        assert!((v[3] - 0.99988).abs() < 5e-6, "q0 {}", v[3]);
        assert_eq!(&v[4..7], &[0.0, 0.0, 0.0]);
        assert_eq!(rec[14], 1, "address byte");
        let s = codec.decode_record(Format::PositionQuaternion, &rec).unwrap();
        assert!((s.pose.pos - Vec3::new(9.9976, -5.0010, 19.9995) * INCH).length() < 1e-5);
        assert!(rotation_angle(s.pose.rot, Quat::IDENTITY) < 1e-6);
        assert!(!s.saturated);
    }

    #[test]
    fn worked_example_position_angles() {
        let rec = bytes("e3 69 63 05 39 0c 00 20 00 00 00 00 02");
        let layout = RecordLayout { format: Format::PositionAngles, button: false, group: true };
        assert_eq!(rec.len(), layout.len());
        let codec = Codec::new(FULL_SCALE_STANDARD_IN);
        let v = codec.decode_values(Format::PositionAngles, &rec).unwrap();
        // The spec states only the azimuth; the position words decode to these.
        assert!((v[0] + 12.5024).abs() < 1e-3, "X {}", v[0]);
        assert!((v[1] - 3.2476).abs() < 1e-3, "Y {}", v[1]);
        assert!((v[2] - 7.0005).abs() < 1e-3, "Z {}", v[2]);
        assert_eq!(&v[3..6], &[90.0, 0.0, 0.0]);
        assert_eq!(rec[12], 2, "address byte");
        let s = codec.decode_record(Format::PositionAngles, &rec).unwrap();
        assert!((s.pose.rot * Vec3::X - Vec3::Y).length() < 1e-6, "azimuth 90° turns +X to +Y");
    }

    #[test]
    fn the_32767_divisor_is_selectable() {
        let codec = Codec { divisor: ScaleDivisor::D32767, ..Codec::new(36.0) };
        let v = codec.decode_values(Format::Position, &bytes("e3 11 00 00 00 00")).unwrap();
        assert!((v[0] - 9100.0 / 32767.0 * 36.0).abs() < 1e-5);
    }

    #[test]
    fn format_table() {
        let table = [
            (Format::Position, b'V', 6),
            (Format::Angles, b'W', 6),
            (Format::Matrix, b'X', 18),
            (Format::PositionAngles, b'Y', 12),
            (Format::PositionMatrix, b'Z', 24),
            (Format::Quaternion, b'\\', 8),
            (Format::PositionQuaternion, b']', 14),
        ];
        for (f, byte, len) in table {
            assert_eq!(f.byte(), byte);
            assert_eq!(Format::from_byte(byte), Some(f));
            assert_eq!(f.record_len(false, false), len);
            assert_eq!(f.record_len(true, true), len + 2);
            assert_eq!(Format::from_status_code(f.status_code()), Some(f));
        }
        assert_eq!(Format::from_byte(b'['), None);
        assert!(Format::ALL.iter().map(|f| f.record_len(true, true)).all(|l| l <= MAX_RECORD_LEN));
    }

    #[test]
    fn positions_beyond_full_scale_clamp_and_saturate() {
        let codec = Codec::new(36.0);
        let pose = Pose { pos: Vec3::new(40.0, -40.0, 1.0) * INCH, rot: Quat::IDENTITY };
        let mut out = Vec::new();
        assert!(codec.encode_record(&mut out, Format::Position, &pose, None, None));
        assert_eq!(decode_word(out[0], out[1]), WORD_MAX);
        assert_eq!(decode_word(out[2], out[3]), WORD_MIN);
        let s = codec.decode_record(Format::Position, &out).unwrap();
        assert!(s.saturated);
        assert!((s.pose.pos.x / INCH - 35.9956).abs() < 1e-3);
        let inside = Pose { pos: Vec3::new(30.0, -30.0, 1.0) * INCH, rot: Quat::IDENTITY };
        out.clear();
        assert!(!codec.encode_record(&mut out, Format::Position, &inside, None, None));
        assert!(!codec.decode_record(Format::Position, &out).unwrap().saturated);
    }

    #[test]
    fn angles_wrap_instead_of_clamping() {
        let codec = Codec::new(36.0);
        assert_eq!(codec.angle_word(180.0), WORD_MIN);
        assert_eq!(codec.angle_word(-180.0), WORD_MIN);
        assert_eq!(codec.angle_word(90.0), 16384);
        assert_eq!(codec.angle_word(270.0), -16384);
    }

    #[test]
    fn known_pose_quaternion_and_matrix_under_the_inverse_convention() {
        // Azimuth 90°: the Euler rotation is +90° about +Z (sensor → tracker). The device
        // sends its inverse: q = (cos 45°, 0, 0, −sin 45°), and the matrix transposed:
        // columns (0, −1, 0), (1, 0, 0), (0, 0, 1).
        let codec = Codec::new(36.0);
        let pose = Pose { pos: Vec3::ZERO, rot: quat_from_euler_deg(90.0, 0.0, 0.0) };
        let mut out = Vec::new();
        codec.encode_record(&mut out, Format::Quaternion, &pose, None, None);
        let q = codec.decode_values(Format::Quaternion, &out).unwrap();
        let h = std::f32::consts::FRAC_1_SQRT_2;
        let want = [h, 0.0, 0.0, -h];
        for i in 0..4 {
            assert!((q[i] - want[i]).abs() < 1.3e-4, "q{i} = {} want {}", q[i], want[i]);
        }
        out.clear();
        codec.encode_record(&mut out, Format::Matrix, &pose, None, None);
        let m = codec.decode_values(Format::Matrix, &out).unwrap();
        let want = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        for i in 0..9 {
            assert!((m[i] - want[i]).abs() < 1.3e-4, "m[{i}] = {} want {}", m[i], want[i]);
        }
        // And this is the matrix Ascension documents: M12 = cos E · sin A = 1 (row 1,
        // column 2 is the 4th element sent, column by column).
        assert!((m[3] - 1.0).abs() < 1.3e-4);
    }

    #[test]
    fn angles_quaternion_and_matrix_of_one_pose_agree() {
        for convention in [QuatConvention::Inverse, QuatConvention::Direct] {
            let codec = Codec { convention, ..Codec::new(72.0) };
            let rot = quat_from_euler_deg(35.0, -20.0, 110.0);
            let pose = Pose { pos: Vec3::new(0.3, -0.2, 0.5), rot };
            let decoded: Vec<Quat> = [Format::PositionAngles, Format::PositionQuaternion, Format::PositionMatrix]
                .into_iter()
                .map(|f| {
                    let mut out = Vec::new();
                    codec.encode_record(&mut out, f, &pose, Some(1), None);
                    codec.decode_record(f, &out).unwrap().pose.rot
                })
                .collect();
            for q in &decoded {
                assert!(rotation_angle(*q, rot) < 1e-3, "{convention:?}: {q:?} vs {rot:?}");
            }
        }
        // The conventions differ: a record made under one, read under the other, is the
        // inverse rotation; so the choice is observable and the test above can fail.
        let inv = Codec::new(36.0);
        let direct = Codec { convention: QuatConvention::Direct, ..inv };
        let rot = quat_from_euler_deg(60.0, 0.0, 0.0);
        let mut out = Vec::new();
        inv.encode_record(&mut out, Format::Quaternion, &Pose { pos: Vec3::ZERO, rot }, None, None);
        let read = direct.decode_record(Format::Quaternion, &out).unwrap().pose.rot;
        assert!(rotation_angle(read, rot.conjugate()) < 1e-3);
        assert!(rotation_angle(read, rot) > 1.0);
    }

    #[test]
    fn formats_without_position_or_orientation_decode_neutral() {
        let codec = Codec::new(36.0);
        let pose = Pose { pos: Vec3::new(0.1, 0.2, 0.3), rot: quat_from_euler_deg(10.0, 20.0, 30.0) };
        for f in Format::ALL {
            let mut out = Vec::new();
            codec.encode_record(&mut out, f, &pose, None, None);
            let s = codec.decode_record(f, &out).unwrap();
            if !f.has_position() {
                assert_eq!(s.pose.pos, Vec3::ZERO, "{f:?}");
            }
            if f.orientation() == Orientation::None {
                assert_eq!(s.pose.rot, Quat::IDENTITY, "{f:?}");
            }
        }
    }

    #[test]
    fn implausible_orientations_are_refused() {
        let codec = Codec::new(36.0);
        assert!(codec.decode_record(Format::Quaternion, &[0x80, 0, 0, 0, 0, 0, 0, 0]).is_none());
        assert!(codec.decode_record(Format::Matrix, &[0x80; 18]).is_none());
        assert!(codec.decode_record(Format::PositionAngles, &[0x80; 11]).is_none(), "too short");
    }

    #[test]
    fn button_and_address_bytes_follow_the_data() {
        let mut out = Vec::new();
        encode_record(&mut out, Format::Angles, &Pose::IDENTITY, 36.0, Some(5), Some(0x30));
        assert_eq!(out.len(), Format::Angles.record_len(true, true));
        assert_eq!(out[0] & PHASING_BIT, PHASING_BIT);
        assert!(out[1..].iter().all(|b| b & PHASING_BIT == 0));
        assert_eq!(&out[6..], &[0x30, 5]);
    }

    fn pose_strategy(full_scale_in: f32) -> impl Strategy<Value = Pose> {
        let p = -full_scale_in..full_scale_in;
        (p.clone(), p.clone(), p, -180.0f32..180.0, -90.0f32..90.0, -180.0f32..180.0).prop_map(|(x, y, z, a, e, r)| {
            Pose {
                pos: Vec3::new(x, y, z) * INCH,
                rot: quat_from_euler(a.to_radians(), e.to_radians(), r.to_radians()),
            }
        })
    }

    fn codec_strategy() -> impl Strategy<Value = Codec> {
        (
            prop_oneof![Just(36.0f32), Just(72.0f32), Just(144.0f32)],
            prop_oneof![Just(ScaleDivisor::D32768), Just(ScaleDivisor::D32767)],
            prop_oneof![Just(QuatConvention::Inverse), Just(QuatConvention::Direct)],
        )
            .prop_map(|(full_scale_in, divisor, convention)| Codec { full_scale_in, divisor, convention })
    }

    /// Angle difference in degrees on the circle.
    fn angle_diff(a: f32, b: f32) -> f32 {
        let d = (a - b).rem_euclid(360.0);
        d.min(360.0 - d)
    }

    /// Every entry of both half-angle tables, against the reference path's own numbers:
    /// the word's value by `from_word`, then `quat_from_euler_deg`'s half-angle sin_cos.
    #[test]
    fn half_angle_tables_are_exact() {
        for divisor in [ScaleDivisor::D32768, ScaleDivisor::D32767] {
            let codec = Codec { divisor, ..Codec::default() };
            let table = half_angle_table(divisor);
            for (k, &(ts, tc)) in table.iter().enumerate() {
                let v = ((k as u16) << 2) as i16;
                assert_eq!(angle_index(v), k);
                let (s, c) = (codec.from_word(v, ANGLE_FULL_SCALE_DEG).to_radians() * 0.5).sin_cos();
                assert_eq!((ts.to_bits(), tc.to_bits()), (s.to_bits(), c.to_bits()), "{divisor:?} word {v}");
            }
        }
    }

    /// The formats whose orientation carries redundancy, and the elements it spans.
    const REDUNDANT: [(Format, usize); 4] =
        [(Format::Quaternion, 4), (Format::PositionQuaternion, 4), (Format::Matrix, 3), (Format::PositionMatrix, 3)];

    /// The exact deviation from unit (quaternion) or orthonormal (matrix) of a record's
    /// orientation elements, in f64.
    fn exact_deviation(format: Format, vals: &[f32]) -> f64 {
        let n = if format.has_position() { 3 } else { 0 };
        let v: Vec<f64> = vals[n..format.words()].iter().map(|&x| x as f64).collect();
        if format.orientation() == Orientation::Quaternion {
            return (v.iter().map(|x| x * x).sum::<f64>() - 1.0).abs();
        }
        let col = |c: usize| &v[3 * c..3 * c + 3];
        let mut worst = 0.0f64;
        for i in 0..3 {
            for j in 0..3 {
                let dot: f64 = col(i).iter().zip(col(j)).map(|(a, b)| a * b).sum();
                worst = worst.max((dot - if i == j { 1.0 } else { 0.0 }).abs());
            }
        }
        worst
    }

    /// Rotations spread over the sphere (a low-discrepancy sequence), for the counts below.
    fn spread_rotations(n: usize) -> impl Iterator<Item = Quat> {
        let frac = |x: f64| x - x.floor();
        (0..n).map(move |k| {
            let k = k as f64 + 0.5;
            let a = frac(k * 0.618_033_988_75) * 360.0 - 180.0;
            let e = (2.0 * frac(k * 0.754_877_666_2) - 1.0).asin().to_degrees();
            let r = frac(k * 0.569_840_290_998) * 360.0 - 180.0;
            quat_from_euler_deg(a as f32, e as f32, r as f32)
        })
    }

    /// Every single-byte corruption of an orientation element (both bytes, all 128
    /// values) of records spread over the rotations: how many still pass the rotation
    /// check turned by more than 2°, of all the corruptions that turned by that much.
    #[test]
    fn corrupted_orientation_bytes_are_caught() {
        let codec = Codec::new(FULL_SCALE_ERC_IN);
        for (format, _) in REDUNDANT.into_iter().filter(|(f, _)| f.has_position()) {
            let (mut far, mut far_passed, mut ls_far) = (0u32, 0u32, 0u32);
            for rot in spread_rotations(200) {
                let pose = Pose { pos: Vec3::new(0.5, -0.3, 1.0), rot };
                let mut clean = Vec::new();
                codec.encode_record(&mut clean, format, &pose, None, None);
                let truth = codec.decode_record(format, &clean).unwrap().pose.rot;
                for byte in 6..2 * format.words() {
                    for value in 0..0x80u8 {
                        let mut rec = clean.clone();
                        rec[byte] = value;
                        let turned = |q: Quat| rotation_angle(q, truth).to_degrees() > 2.0;
                        let raw = codec.scale_words(format, &record_words(format, &rec).unwrap());
                        let n = if format.orientation() == Orientation::Quaternion { 4 } else { 9 };
                        let as_is = if n == 4 {
                            Quat::from_xyzw(raw[4], raw[5], raw[6], raw[3]).normalize()
                        } else {
                            Quat::from_mat3(&Mat3::from_cols_slice(&raw[3..12])).normalize()
                        };
                        let as_is = if codec.convention == QuatConvention::Inverse { as_is.conjugate() } else { as_is };
                        if !turned(as_is) {
                            continue;
                        }
                        far += 1;
                        ls_far += (byte % 2 == 0) as u32;
                        if codec.decode_record(format, &rec).is_some() {
                            far_passed += 1;
                        }
                    }
                }
            }
            eprintln!("{format:?}: {far_passed} of {far} corruptions beyond 2° pass");
            assert!(far > 50_000, "{format:?}: {far} corruptions turned the rotation by more than 2°");
            assert_eq!(ls_far, 0, "{format:?}: an LS byte alone turns a rotation by less than 2°");
            // Measured: 144 of 99 835 (quaternion), 0 of 214 121 (matrix).
            assert!(far_passed * 1000 <= far * 2, "{format:?}: {far_passed} of {far} passed");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// A device that rounds or truncates each element to its word (any of the two
        /// words around the exact value, chosen per element) sends a rotation that passes.
        #[test]
        fn every_pose_the_device_can_send_passes(
            codec in codec_strategy(),
            pose in pose_strategy(36.0),
            fi in 0usize..4,
            up in proptest::array::uniform12(any::<bool>()),
        ) {
            let (format, _) = REDUNDANT[fi];
            let vals = codec.record_values(format, &pose);
            let mut rec = Vec::new();
            for (i, &x) in vals[..format.words()].iter().enumerate() {
                let full_scale = if word_kind(format, i) == WordKind::Position { codec.full_scale_in } else { 1.0 };
                let steps = x / full_scale * codec.divisor.value() / 4.0;
                let steps = if up[i] { steps.ceil() } else { steps.floor() };
                rec.extend_from_slice(&encode_word((steps.clamp(-8192.0, 8191.0) as i32 * 4) as i16));
            }
            let s = codec.decode_record(format, &rec);
            prop_assert!(s.is_some(), "{:?} of {:?} refused", format, pose.rot);
            let q = s.unwrap().pose.rot;
            prop_assert!(rotation_angle(q, pose.rot) < 0.1f32.to_radians());
        }

        /// One orientation byte corrupted: when the elements' exact deviation from a
        /// rotation is beyond the bound, the record is refused.
        #[test]
        fn a_corrupted_word_beyond_the_bound_is_refused(
            codec in codec_strategy(),
            pose in pose_strategy(36.0),
            fi in 0usize..4,
            element in 0usize..9,
            ms in any::<bool>(),
            value in 0u8..0x80,
        ) {
            let (format, k) = REDUNDANT[fi];
            let n = if format.has_position() { 3 } else { 0 };
            let word = n + element % (format.words() - n);
            let mut rec = Vec::new();
            codec.encode_record(&mut rec, format, &pose, None, None);
            rec[2 * word + ms as usize] = value;
            let vals = codec.decode_values(format, &rec).unwrap();
            let deviation = exact_deviation(format, &vals);
            if deviation > codec.unit_tolerance(k) as f64 + 1e-6 {
                prop_assert!(codec.decode_record(format, &rec).is_none(), "{:?}: deviation {}", format, deviation);
            }
        }

        /// The lexer's fast decoder is the reference decoder, bit for bit, on any bytes.
        #[test]
        fn fast_decode_is_the_reference(
            codec in codec_strategy(),
            fi in 0usize..7,
            data in proptest::array::uniform26(any::<u8>()),
        ) {
            let format = Format::ALL[fi];
            let want = codec.decode_record(format, &data);
            let got = codec.decode_record_fast(format, &data);
            let bits = |s: Option<Sample>| s.map(|s| {
                let p = s.pose;
                let v = [p.pos.x, p.pos.y, p.pos.z, p.rot.x, p.rot.y, p.rot.z, p.rot.w];
                (v.map(f32::to_bits), s.valid, s.saturated)
            });
            prop_assert_eq!(bits(got), bits(want));
        }

        /// Every format: each number comes back within one LSB of its word, the position
        /// within one LSB in metres, the rotation up to sign within the resolution.
        #[test]
        fn round_trip_every_format(
            codec in codec_strategy(),
            pose in pose_strategy(144.0),
            fi in 0usize..7,
            button in proptest::option::of(0u8..0x80),
            address in proptest::option::of(1u8..127),
        ) {
            let format = Format::ALL[fi];
            // Keep the position inside this codec's full scale.
            let pose = Pose { pos: pose.pos * (codec.full_scale_in / 144.0), rot: pose.rot };
            let mut out = Vec::new();
            codec.encode_record(&mut out, format, &pose, address, button);
            prop_assert_eq!(out.len(), format.record_len(button.is_some(), address.is_some()));
            prop_assert!(out[1..].iter().all(|b| b & PHASING_BIT == 0));

            let want = codec.record_values(format, &pose);
            let got = codec.decode_values(format, &out).unwrap();
            for i in 0..format.words() {
                let (lsb, diff) = match word_kind(format, i) {
                    WordKind::Position => (codec.lsb(codec.full_scale_in), (got[i] - want[i]).abs()),
                    WordKind::Angle => (codec.lsb(ANGLE_FULL_SCALE_DEG), angle_diff(got[i], want[i])),
                    WordKind::Element => (codec.lsb(1.0), (got[i] - want[i]).abs()),
                };
                prop_assert!(diff <= lsb, "{:?} word {}: {} vs {} (lsb {})", format, i, got[i], want[i], lsb);
            }

            let s = codec.decode_record(format, &out).unwrap();
            prop_assert!(s.valid);
            if format.has_position() {
                let lsb_m = codec.lsb(codec.full_scale_in) * INCH;
                prop_assert!((s.pose.pos - pose.pos).abs().max_element() <= lsb_m);
            }
            let q = s.pose.rot;
            let q = if q.dot(pose.rot) < 0.0 { -q } else { q };
            match format.orientation() {
                Orientation::None => {}
                // Three angles each within half an LSB: the rotation within 1.5 LSB.
                Orientation::Angles => prop_assert!(
                    rotation_angle(q, pose.rot) <= 2.0 * codec.lsb(ANGLE_FULL_SCALE_DEG).to_radians()
                ),
                // Elements within half an LSB; normalization at most doubles that.
                Orientation::Matrix | Orientation::Quaternion => prop_assert!(
                    (glam::Vec4::from(q) - glam::Vec4::from(pose.rot)).abs().max_element() <= 3.0 * codec.lsb(1.0),
                    "{:?}: {:?} vs {:?}", format, q, pose.rot
                ),
            }
        }
    }
}
