//! Host → device commands: encoding for the daemon, a byte-at-a-time parser for the
//! simulator. Both sides share one table (command bytes, data lengths, parameters), so a
//! command the host can say is a command the emulated device understands.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::units::quat_from_euler_deg;

/// The hemisphere the sensors stay in: the tracker cannot tell a position from its mirror
/// image through the transmitter, so the host names the half-space it trusts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Hemisphere {
    /// +X of the transmitter.
    #[default]
    Forward,
    /// −X.
    Aft,
    /// +Y.
    Right,
    /// −Y.
    Left,
    /// +Z (Z points down).
    Lower,
    /// −Z.
    Upper,
}

impl Hemisphere {
    /// Every hemisphere.
    pub const ALL: [Hemisphere; 6] = [
        Hemisphere::Forward,
        Hemisphere::Aft,
        Hemisphere::Right,
        Hemisphere::Left,
        Hemisphere::Lower,
        Hemisphere::Upper,
    ];

    /// The two data bytes of `L` (and of parameter 22): axis, sign.
    pub fn bytes(self) -> [u8; 2] {
        match self {
            Hemisphere::Forward => [0x00, 0x00],
            Hemisphere::Aft => [0x00, 0x01],
            Hemisphere::Right => [0x06, 0x00],
            Hemisphere::Left => [0x06, 0x01],
            Hemisphere::Lower => [0x0C, 0x00],
            Hemisphere::Upper => [0x0C, 0x01],
        }
    }

    /// The hemisphere two data bytes name.
    pub fn from_bytes(axis: u8, sign: u8) -> Option<Hemisphere> {
        Hemisphere::ALL.into_iter().find(|h| h.bytes() == [axis, sign])
    }

    /// The unit vector (tracker axes) pointing into the hemisphere.
    pub fn direction(self) -> Vec3 {
        match self {
            Hemisphere::Forward => Vec3::X,
            Hemisphere::Aft => Vec3::NEG_X,
            Hemisphere::Right => Vec3::Y,
            Hemisphere::Left => Vec3::NEG_Y,
            Hemisphere::Lower => Vec3::Z,
            Hemisphere::Upper => Vec3::NEG_Z,
        }
    }

    /// Whether a position relative to the transmitter lies in the hemisphere (the
    /// bounding plane included).
    pub fn contains(self, p: Vec3) -> bool {
        p.dot(self.direction()) >= 0.0
    }
}

/// Stream mode report rate: every 1st, 2nd, 8th or 32nd measurement.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ReportRate {
    /// `Q`: every measurement (the device's default).
    #[default]
    #[serde(rename = "1")]
    Every1,
    /// `R`: every 2nd.
    #[serde(rename = "2")]
    Every2,
    /// `S`: every 8th.
    #[serde(rename = "8")]
    Every8,
    /// `T`: every 32nd.
    #[serde(rename = "32")]
    Every32,
}

impl ReportRate {
    /// Every report rate.
    pub const ALL: [ReportRate; 4] = [ReportRate::Every1, ReportRate::Every2, ReportRate::Every8, ReportRate::Every32];

    /// The command byte.
    pub fn byte(self) -> u8 {
        match self {
            ReportRate::Every1 => b'Q',
            ReportRate::Every2 => b'R',
            ReportRate::Every8 => b'S',
            ReportRate::Every32 => b'T',
        }
    }

    /// The report rate a command byte selects.
    pub fn from_byte(b: u8) -> Option<ReportRate> {
        ReportRate::ALL.into_iter().find(|r| r.byte() == b)
    }

    /// Measurements per streamed record.
    pub fn divisor(self) -> u32 {
        match self {
            ReportRate::Every1 => 1,
            ReportRate::Every2 => 2,
            ReportRate::Every8 => 8,
            ReportRate::Every32 => 32,
        }
    }
}

/// FBB addressing mode (parameter 19, set by DIP switches): how many units the bus
/// reaches, and so how long the flock status and auto-config replies are.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AddressingMode {
    /// Addresses 1–14.
    #[default]
    Normal,
    /// Addresses 1–30.
    Expanded,
    /// Addresses 1–126.
    SuperExpanded,
}

impl AddressingMode {
    /// The parameter 19 byte.
    pub fn byte(self) -> u8 {
        match self {
            AddressingMode::Normal => 0,
            AddressingMode::Expanded => 1,
            AddressingMode::SuperExpanded => 3,
        }
    }

    /// The mode a parameter 19 byte names.
    pub fn from_byte(b: u8) -> Option<AddressingMode> {
        match b {
            0 => Some(AddressingMode::Normal),
            1 => Some(AddressingMode::Expanded),
            3 => Some(AddressingMode::SuperExpanded),
            _ => None,
        }
    }

    /// The highest FBB address, which is also the length of the flock status reply.
    pub fn max_address(self) -> u8 {
        match self {
            AddressingMode::Normal => 14,
            AddressingMode::Expanded => 30,
            AddressingMode::SuperExpanded => 126,
        }
    }

    /// The least mode that reaches `units` units (none beyond 126).
    pub fn for_units(units: usize) -> Option<AddressingMode> {
        [AddressingMode::Normal, AddressingMode::Expanded, AddressingMode::SuperExpanded]
            .into_iter()
            .find(|m| units <= m.max_address() as usize)
    }
}

/// The parameters of EXAMINE VALUE (`O`) and CHANGE VALUE (`P`) that the spec lists.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Param {
    /// 0: bird status word.
    BirdStatus,
    /// 1: software revision (major, minor).
    SoftwareRevision,
    /// 2: crystal speed, MHz.
    CrystalSpeed,
    /// 3: position scaling (0 → 36 in, 1 → 72 in).
    PositionScaling,
    /// 4: filter on/off bits.
    Filter,
    /// 6: measurement rate count.
    MeasurementRateCount,
    /// 7: measurement rate (measurements/s × 256).
    MeasurementRate,
    /// 10: error code.
    ErrorCode,
    /// 15: system model identification, 10 characters.
    ModelId,
    /// 16: expanded error code (code, FBB address).
    ExpandedError,
    /// 19: FBB addressing mode.
    AddressingMode,
    /// 21: FBB address of the unit examined.
    FbbAddress,
    /// 22: hemisphere (axis, sign).
    Hemisphere,
    /// 35: group mode.
    GroupMode,
    /// 36: flock system status, one byte per FBB address (examine only).
    FlockStatus,
    /// 50: FBB auto-configuration (change: number of units).
    AutoConfig,
}

impl Param {
    /// Every parameter.
    pub const ALL: [Param; 16] = [
        Param::BirdStatus,
        Param::SoftwareRevision,
        Param::CrystalSpeed,
        Param::PositionScaling,
        Param::Filter,
        Param::MeasurementRateCount,
        Param::MeasurementRate,
        Param::ErrorCode,
        Param::ModelId,
        Param::ExpandedError,
        Param::AddressingMode,
        Param::FbbAddress,
        Param::Hemisphere,
        Param::GroupMode,
        Param::FlockStatus,
        Param::AutoConfig,
    ];

    /// The parameter number on the wire.
    pub fn number(self) -> u8 {
        match self {
            Param::BirdStatus => 0,
            Param::SoftwareRevision => 1,
            Param::CrystalSpeed => 2,
            Param::PositionScaling => 3,
            Param::Filter => 4,
            Param::MeasurementRateCount => 6,
            Param::MeasurementRate => 7,
            Param::ErrorCode => 10,
            Param::ModelId => 15,
            Param::ExpandedError => 16,
            Param::AddressingMode => 19,
            Param::FbbAddress => 21,
            Param::Hemisphere => 22,
            Param::GroupMode => 35,
            Param::FlockStatus => 36,
            Param::AutoConfig => 50,
        }
    }

    /// The parameter a number names.
    pub fn from_number(n: u8) -> Option<Param> {
        Param::ALL.into_iter().find(|p| p.number() == n)
    }

    /// Bytes of the EXAMINE reply; flock status and auto-config depend on the mode.
    pub fn reply_len(self, mode: AddressingMode) -> usize {
        match self {
            Param::ErrorCode | Param::AddressingMode | Param::FbbAddress | Param::GroupMode => 1,
            Param::ModelId => 10,
            Param::FlockStatus => mode.max_address() as usize,
            Param::AutoConfig => match mode {
                AddressingMode::Normal => 5,
                AddressingMode::Expanded => 7,
                AddressingMode::SuperExpanded => 19,
            },
            _ => 2,
        }
    }

    /// Bytes that follow the parameter number in a CHANGE VALUE. Examine-only parameters
    /// keep their reply length (a device swallows those bytes and ignores the change),
    /// except flock status, whose length depends on the mode: a change of it carries no
    /// bytes. Auto-config takes one byte (the number of units).
    pub fn change_len(self) -> usize {
        match self {
            Param::FlockStatus => 0,
            Param::AutoConfig => 1,
            p => p.reply_len(AddressingMode::Normal),
        }
    }

    /// Whether CHANGE VALUE of this parameter has an effect.
    pub fn changeable(self) -> bool {
        matches!(
            self,
            Param::PositionScaling
                | Param::Filter
                | Param::MeasurementRateCount
                | Param::MeasurementRate
                | Param::Hemisphere
                | Param::GroupMode
                | Param::AutoConfig
        )
    }
}

/// Position scaling (parameter 3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PositionScaling {
    /// 0: 36 inches full scale.
    #[default]
    In36,
    /// 1: 72 inches full scale.
    In72,
}

impl PositionScaling {
    /// The parameter's word.
    pub fn word(self) -> u16 {
        self as u16
    }

    /// The scaling a word names.
    pub fn from_word(w: u16) -> Option<PositionScaling> {
        match w {
            0 => Some(PositionScaling::In36),
            1 => Some(PositionScaling::In72),
            _ => None,
        }
    }

    /// Full scale in inches for a standard-range transmitter (an ERC makes it 144).
    pub fn full_scale_in(self) -> f32 {
        match self {
            PositionScaling::In36 => super::FULL_SCALE_STANDARD_IN,
            PositionScaling::In72 => super::FULL_SCALE_EXTENDED_IN,
        }
    }
}

/// The word of parameter 7 for a rate in measurements per second (rate × 256, as the
/// Bird's manual encodes it; 100 Hz → 25600), clamped to what a word holds.
pub fn measurement_rate_word(hz: f32) -> u16 {
    (hz * 256.0).round().clamp(0.0, u16::MAX as f32) as u16
}

/// Measurements per second of a parameter 7 word.
pub fn measurement_rate_hz(word: u16) -> f32 {
    word as f32 / 256.0
}

/// A CHANGE VALUE (`P`) with its value, for the parameters a host may change.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Setting {
    /// 3: 36 or 72 inches.
    PositionScaling(PositionScaling),
    /// 4: filter bits.
    Filter(u16),
    /// 6: measurement rate count.
    MeasurementRateCount(u16),
    /// 7: measurement rate word (see [`measurement_rate_word`]).
    MeasurementRate(u16),
    /// 22: hemisphere.
    Hemisphere(Hemisphere),
    /// 35: group mode on or off.
    GroupMode(bool),
    /// 50: auto-configure this many units (every unit on the FBB, an ERC included).
    AutoConfig(u8),
}

impl Setting {
    /// The parameter changed.
    pub fn param(&self) -> Param {
        match self {
            Setting::PositionScaling(_) => Param::PositionScaling,
            Setting::Filter(_) => Param::Filter,
            Setting::MeasurementRateCount(_) => Param::MeasurementRateCount,
            Setting::MeasurementRate(_) => Param::MeasurementRate,
            Setting::Hemisphere(_) => Param::Hemisphere,
            Setting::GroupMode(_) => Param::GroupMode,
            Setting::AutoConfig(_) => Param::AutoConfig,
        }
    }

    fn encode_value(&self, out: &mut Vec<u8>) {
        match *self {
            Setting::PositionScaling(s) => out.extend_from_slice(&s.word().to_le_bytes()),
            Setting::Filter(w) | Setting::MeasurementRateCount(w) | Setting::MeasurementRate(w) => {
                out.extend_from_slice(&w.to_le_bytes())
            }
            Setting::Hemisphere(h) => out.extend_from_slice(&h.bytes()),
            Setting::GroupMode(on) => out.push(on as u8),
            Setting::AutoConfig(n) => out.push(n),
        }
    }

    /// The setting of a parameter's change bytes; `None` for examine-only parameters and
    /// values the device would not accept.
    fn parse(param: Param, v: &[u8]) -> Option<Setting> {
        let word = || u16::from_le_bytes([v[0], v[1]]);
        Some(match param {
            Param::PositionScaling => Setting::PositionScaling(PositionScaling::from_word(word())?),
            Param::Filter => Setting::Filter(word()),
            Param::MeasurementRateCount => Setting::MeasurementRateCount(word()),
            Param::MeasurementRate => Setting::MeasurementRate(word()),
            Param::Hemisphere => Setting::Hemisphere(Hemisphere::from_bytes(v[0], v[1])?),
            Param::GroupMode => Setting::GroupMode(v[0] != 0),
            Param::AutoConfig => Setting::AutoConfig(v[0]),
            _ => return None,
        })
    }
}

/// Every command of the spec's table, with its data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Command {
    /// `@`: stream records continuously.
    Stream,
    /// `B`: one record (group mode: one per bird); also stops streaming.
    Point,
    /// `?`: stop streaming (some firmware).
    StopStream,
    /// `F`: run.
    Run,
    /// `G`: sleep (no records).
    Sleep,
    /// `L` axis sign.
    Hemisphere(Hemisphere),
    /// `M` 0/1: a button byte after each record.
    ButtonMode(bool),
    /// `O` parameter.
    Examine(Param),
    /// `P` parameter value….
    Change(Setting),
    /// `Q R S T`.
    ReportRate(ReportRate),
    /// `V W X Y Z \ ]`.
    Format(super::Format),
    /// `A` sync type.
    Sync(u8),
    /// `0` (address << 4) | transmitter: switch to another transmitter.
    NextTransmitter {
        /// FBB address of the unit with the transmitter (0–15).
        address: u8,
        /// Transmitter number at that unit (0–15).
        transmitter: u8,
    },
    /// `/`: reset the slaves on the FBB.
    FbbReset,
    /// `H`: reference frame as sin A, cos A, sin E, cos E, sin R, cos R (× 32768).
    ReferenceFrame1([i16; 6]),
    /// `J`: angle align as sin A, cos A, sin E, cos E, sin R, cos R (× 32768).
    AngleAlign1([i16; 6]),
    /// `r`: reference frame as A, E, R (× 32768 / 180°).
    ReferenceFrame2([i16; 3]),
    /// `q`: angle align as A, E, R (× 32768 / 180°).
    AngleAlign2([i16; 3]),
}

/// Command bytes.
mod byte {
    pub const STREAM: u8 = b'@';
    pub const POINT: u8 = b'B';
    pub const STOP_STREAM: u8 = b'?';
    pub const RUN: u8 = b'F';
    pub const SLEEP: u8 = b'G';
    pub const HEMISPHERE: u8 = b'L';
    pub const BUTTON_MODE: u8 = b'M';
    pub const EXAMINE: u8 = b'O';
    pub const CHANGE: u8 = b'P';
    pub const SYNC: u8 = b'A';
    pub const NEXT_TRANSMITTER: u8 = b'0';
    pub const FBB_RESET: u8 = b'/';
    pub const REFERENCE_FRAME1: u8 = b'H';
    pub const ANGLE_ALIGN1: u8 = b'J';
    pub const REFERENCE_FRAME2: u8 = b'r';
    pub const ANGLE_ALIGN2: u8 = b'q';
    /// Prefix for addresses 1–15: `0xF0 + addr`.
    pub const PREFIX_NORMAL: u8 = 0xF0;
    /// Prefix for addresses 16–30: `0xE0 + (addr − 16)`.
    pub const PREFIX_EXPANDED: u8 = 0xE0;
    /// Prefix for super-expanded addressing: `0xA0, addr`.
    pub const PREFIX_SUPER: u8 = 0xA0;
}

/// Data bytes after a command byte (for `P`: after the parameter number, see
/// [`Param::change_len`]); `None` for a byte that is no command.
fn data_len(cmd: u8) -> Option<usize> {
    Some(match cmd {
        byte::STREAM | byte::POINT | byte::STOP_STREAM | byte::RUN | byte::SLEEP | byte::FBB_RESET => 0,
        byte::HEMISPHERE => 2,
        byte::BUTTON_MODE | byte::EXAMINE | byte::CHANGE | byte::SYNC | byte::NEXT_TRANSMITTER => 1,
        byte::REFERENCE_FRAME1 | byte::ANGLE_ALIGN1 => 12,
        byte::REFERENCE_FRAME2 | byte::ANGLE_ALIGN2 => 6,
        b if ReportRate::from_byte(b).is_some() || super::Format::from_byte(b).is_some() => 0,
        _ => return None,
    })
}

/// Appends the prefix that addresses the next command to FBB unit `address`: the
/// one-byte forms for 1–30 unless `mode` is super-expanded, else `0xA0, addr`.
pub fn encode_prefix(address: u8, mode: AddressingMode, out: &mut Vec<u8>) {
    match address {
        1..=15 if mode != AddressingMode::SuperExpanded => out.push(byte::PREFIX_NORMAL + address),
        16..=30 if mode != AddressingMode::SuperExpanded => out.push(byte::PREFIX_EXPANDED + (address - 16)),
        _ => out.extend_from_slice(&[byte::PREFIX_SUPER, address]),
    }
}

impl Command {
    /// Appends the command, preceded by the prefix for FBB unit `prefix` if given (the
    /// shortest form for the address; see [`encode_prefix`] for super-expanded flocks).
    pub fn encode(&self, prefix: Option<u8>, out: &mut Vec<u8>) {
        if let Some(address) = prefix {
            encode_prefix(address, AddressingMode::Normal, out);
        }
        let words = |out: &mut Vec<u8>, w: &[i16]| {
            for v in w {
                out.extend_from_slice(&v.to_le_bytes());
            }
        };
        match *self {
            Command::Stream => out.push(byte::STREAM),
            Command::Point => out.push(byte::POINT),
            Command::StopStream => out.push(byte::STOP_STREAM),
            Command::Run => out.push(byte::RUN),
            Command::Sleep => out.push(byte::SLEEP),
            Command::Hemisphere(h) => {
                out.push(byte::HEMISPHERE);
                out.extend_from_slice(&h.bytes());
            }
            Command::ButtonMode(on) => out.extend_from_slice(&[byte::BUTTON_MODE, on as u8]),
            Command::Examine(p) => out.extend_from_slice(&[byte::EXAMINE, p.number()]),
            Command::Change(s) => {
                out.extend_from_slice(&[byte::CHANGE, s.param().number()]);
                s.encode_value(out);
            }
            Command::ReportRate(r) => out.push(r.byte()),
            Command::Format(f) => out.push(f.byte()),
            Command::Sync(t) => out.extend_from_slice(&[byte::SYNC, t]),
            Command::NextTransmitter { address, transmitter } => {
                out.extend_from_slice(&[byte::NEXT_TRANSMITTER, (address << 4) | (transmitter & 0x0F)])
            }
            Command::FbbReset => out.push(byte::FBB_RESET),
            Command::ReferenceFrame1(w) => {
                out.push(byte::REFERENCE_FRAME1);
                words(out, &w);
            }
            Command::AngleAlign1(w) => {
                out.push(byte::ANGLE_ALIGN1);
                words(out, &w);
            }
            Command::ReferenceFrame2(w) => {
                out.push(byte::REFERENCE_FRAME2);
                words(out, &w);
            }
            Command::AngleAlign2(w) => {
                out.push(byte::ANGLE_ALIGN2);
                words(out, &w);
            }
        }
    }

    /// The command as bytes, with an optional prefix (start-up and tests; the per-frame
    /// path uses the fixed [`super::FlockSession::poll_bytes`]).
    pub fn to_bytes(&self, prefix: Option<u8>) -> Vec<u8> {
        let mut out = Vec::with_capacity(14);
        self.encode(prefix, &mut out);
        out
    }
}

/// Words of azimuth, elevation, roll in degrees for `r` and `q` (× 32768 / 180°).
pub fn angle_words(azimuth: f32, elevation: f32, roll: f32) -> [i16; 3] {
    [azimuth, elevation, roll].map(|d| (d / 180.0 * 32768.0).round().clamp(-32768.0, 32767.0) as i16)
}

/// Words of sin A, cos A, sin E, cos E, sin R, cos R for `H` and `J` (× 32768).
pub fn sin_cos_words(azimuth: f32, elevation: f32, roll: f32) -> [i16; 6] {
    let w = |x: f32| (x * 32768.0).round().clamp(-32768.0, 32767.0) as i16;
    let [a, e, r] = [azimuth, elevation, roll].map(f32::to_radians);
    [w(a.sin()), w(a.cos()), w(e.sin()), w(e.cos()), w(r.sin()), w(r.cos())]
}

/// The rotation (`Rz·Ry·Rx`) of `r` / `q` words.
pub fn rotation_of_angle_words(w: [i16; 3]) -> Quat {
    let [a, e, r] = w.map(|v| v as f32 / 32768.0 * 180.0);
    quat_from_euler_deg(a, e, r)
}

/// The rotation of `H` / `J` words (angles recovered with atan2, so scale errors cancel).
pub fn rotation_of_sin_cos_words(w: [i16; 6]) -> Quat {
    let ang = |s: i16, c: i16| (s as f32).atan2(c as f32);
    crate::units::quat_from_euler(ang(w[0], w[1]), ang(w[2], w[3]), ang(w[4], w[5]))
}

/// Where the parser is within a command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum ParseState {
    /// Between commands.
    Idle,
    /// After `0xA0`: the address byte comes next.
    SuperAddress,
    /// After a command byte with data, collecting `need` bytes.
    Data { cmd: u8, need: usize },
    /// After `P`, collecting the parameter's value bytes.
    ChangeValue { param: u8, need: usize },
}

/// The device side: host bytes in, commands out, one byte at a time, split anywhere.
/// Unknown bytes, commands with values the device would not accept, and changes of
/// examine-only parameters are counted and skipped; nothing panics.
#[derive(Clone, Debug)]
pub struct CommandParser {
    state: ParseState,
    prefix: Option<u8>,
    buf: [u8; 12],
    have: usize,
    ignored: u64,
}

impl Default for CommandParser {
    fn default() -> Self {
        CommandParser::new()
    }
}

impl CommandParser {
    /// A parser between commands.
    pub fn new() -> CommandParser {
        CommandParser { state: ParseState::Idle, prefix: None, buf: [0; 12], have: 0, ignored: 0 }
    }

    /// Bytes skipped so far (unknown bytes and the bytes of commands not accepted).
    pub fn ignored_bytes(&self) -> u64 {
        self.ignored
    }

    /// Forgets a partial command (device reset).
    pub fn reset(&mut self) {
        self.state = ParseState::Idle;
        self.prefix = None;
        self.have = 0;
    }

    /// Feeds one byte; returns the command it completes, with the FBB address of its
    /// prefix if it had one.
    pub fn push(&mut self, b: u8) -> Option<(Option<u8>, Command)> {
        match self.state {
            ParseState::Idle => self.start(b),
            ParseState::SuperAddress => {
                if (1..=126).contains(&b) {
                    self.prefix = Some(b);
                } else {
                    self.ignored += 2;
                }
                self.state = ParseState::Idle;
                None
            }
            ParseState::Data { cmd, need } => {
                if cmd == byte::CHANGE {
                    // The parameter number decides how many value bytes follow.
                    return match Param::from_number(b) {
                        Some(p) if p.change_len() > 0 => {
                            self.buf[0] = b;
                            self.have = 0;
                            self.state = ParseState::ChangeValue { param: b, need: p.change_len() };
                            None
                        }
                        _ => self.skip(2),
                    };
                }
                self.buf[self.have] = b;
                self.have += 1;
                if self.have < need {
                    return None;
                }
                self.finish(cmd)
            }
            ParseState::ChangeValue { param, need } => {
                self.buf[1 + self.have] = b;
                self.have += 1;
                if self.have < need {
                    return None;
                }
                let setting = Param::from_number(param).and_then(|p| Setting::parse(p, &self.buf[1..1 + need]));
                match setting {
                    Some(s) => self.emit(Command::Change(s)),
                    None => self.skip(2 + need),
                }
            }
        }
    }

    /// A byte between commands: a prefix, a command, or garbage.
    fn start(&mut self, b: u8) -> Option<(Option<u8>, Command)> {
        let address = match b {
            0xF1..=0xFF => Some(b - byte::PREFIX_NORMAL),
            0xE0..=0xEE => Some(b - byte::PREFIX_EXPANDED + 16),
            _ => None,
        };
        if let Some(a) = address {
            if self.prefix.take().is_some() {
                self.ignored += 1;
            }
            self.prefix = Some(a);
            return None;
        }
        if b == byte::PREFIX_SUPER {
            if self.prefix.take().is_some() {
                self.ignored += 1;
            }
            self.state = ParseState::SuperAddress;
            return None;
        }
        match data_len(b) {
            Some(0) => self.finish(b),
            Some(need) => {
                self.have = 0;
                self.state = ParseState::Data { cmd: b, need };
                None
            }
            None => {
                let dropped_prefix = self.prefix.take().is_some() as u64;
                self.ignored += 1 + dropped_prefix;
                None
            }
        }
    }

    /// The command byte `cmd` with its data in `buf[..have]`.
    fn finish(&mut self, cmd: u8) -> Option<(Option<u8>, Command)> {
        let d = &self.buf;
        let word = |i: usize| i16::from_le_bytes([d[2 * i], d[2 * i + 1]]);
        let command = match cmd {
            byte::STREAM => Command::Stream,
            byte::POINT => Command::Point,
            byte::STOP_STREAM => Command::StopStream,
            byte::RUN => Command::Run,
            byte::SLEEP => Command::Sleep,
            byte::FBB_RESET => Command::FbbReset,
            byte::HEMISPHERE => match Hemisphere::from_bytes(d[0], d[1]) {
                Some(h) => Command::Hemisphere(h),
                None => return self.skip(3),
            },
            byte::BUTTON_MODE => Command::ButtonMode(d[0] != 0),
            byte::EXAMINE => match Param::from_number(d[0]) {
                Some(p) => Command::Examine(p),
                None => return self.skip(2),
            },
            byte::SYNC => Command::Sync(d[0]),
            byte::NEXT_TRANSMITTER => Command::NextTransmitter { address: d[0] >> 4, transmitter: d[0] & 0x0F },
            byte::REFERENCE_FRAME1 => Command::ReferenceFrame1(std::array::from_fn(word)),
            byte::ANGLE_ALIGN1 => Command::AngleAlign1(std::array::from_fn(word)),
            byte::REFERENCE_FRAME2 => Command::ReferenceFrame2(std::array::from_fn(word)),
            byte::ANGLE_ALIGN2 => Command::AngleAlign2(std::array::from_fn(word)),
            b => match (ReportRate::from_byte(b), super::Format::from_byte(b)) {
                (Some(r), _) => Command::ReportRate(r),
                (_, Some(f)) => Command::Format(f),
                _ => return self.skip(1),
            },
        };
        self.emit(command)
    }

    fn emit(&mut self, command: Command) -> Option<(Option<u8>, Command)> {
        self.state = ParseState::Idle;
        self.have = 0;
        Some((self.prefix.take(), command))
    }

    /// Drops a command of `n` bytes (and its prefix) that the device would not accept.
    fn skip(&mut self, n: usize) -> Option<(Option<u8>, Command)> {
        self.ignored += n as u64 + self.prefix.take().is_some() as u64;
        self.state = ParseState::Idle;
        self.have = 0;
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tracker::flock::Format;
    use proptest::prelude::*;

    fn parse_all(bytes: &[u8]) -> Vec<(Option<u8>, Command)> {
        let mut p = CommandParser::new();
        bytes.iter().filter_map(|&b| p.push(b)).collect()
    }

    #[test]
    fn prefixes() {
        let mut out = Vec::new();
        Command::Point.encode(Some(1), &mut out);
        Command::Point.encode(Some(15), &mut out);
        Command::Point.encode(Some(16), &mut out);
        Command::Point.encode(Some(30), &mut out);
        Command::Point.encode(Some(31), &mut out);
        assert_eq!(out, [0xF1, b'B', 0xFF, b'B', 0xE0, b'B', 0xEE, b'B', 0xA0, 31, b'B']);
        let mut se = Vec::new();
        encode_prefix(3, AddressingMode::SuperExpanded, &mut se);
        assert_eq!(se, [0xA0, 3]);
        let parsed = parse_all(&out);
        let addrs: Vec<_> = parsed.iter().map(|(a, _)| *a).collect();
        assert_eq!(addrs, [Some(1), Some(15), Some(16), Some(30), Some(31)]);
    }

    #[test]
    fn the_spec_table_bytes() {
        let cases: Vec<(Command, Vec<u8>)> = vec![
            (Command::Stream, vec![0x40]),
            (Command::Point, vec![0x42]),
            (Command::StopStream, vec![0x3F]),
            (Command::Run, vec![0x46]),
            (Command::Sleep, vec![0x47]),
            (Command::Hemisphere(Hemisphere::Lower), vec![0x4C, 0x0C, 0x00]),
            (Command::Hemisphere(Hemisphere::Left), vec![0x4C, 0x06, 0x01]),
            (Command::ButtonMode(true), vec![0x4D, 1]),
            (Command::Examine(Param::FlockStatus), vec![0x4F, 0x24]),
            (Command::Change(Setting::AutoConfig(16)), vec![0x50, 0x32, 16]),
            (Command::Change(Setting::GroupMode(true)), vec![0x50, 0x23, 0x01]),
            (Command::Change(Setting::MeasurementRate(25600)), vec![0x50, 0x07, 0x00, 0x64]),
            (Command::Change(Setting::PositionScaling(PositionScaling::In72)), vec![0x50, 0x03, 1, 0]),
            (Command::ReportRate(ReportRate::Every8), vec![b'S']),
            (Command::Format(Format::Quaternion), vec![b'\\']),
            (Command::Sync(1), vec![0x41, 1]),
            (Command::NextTransmitter { address: 2, transmitter: 1 }, vec![0x30, 0x21]),
            (Command::FbbReset, vec![0x2F]),
            (Command::ReferenceFrame2([1, -1, 256]), vec![0x72, 1, 0, 0xFF, 0xFF, 0, 1]),
        ];
        for (cmd, bytes) in cases {
            assert_eq!(cmd.to_bytes(None), bytes, "{cmd:?}");
            assert_eq!(parse_all(&bytes), vec![(None, cmd)]);
        }
        assert_eq!(Command::AngleAlign1([0; 6]).to_bytes(None).len(), 13);
    }

    #[test]
    fn parameter_lengths() {
        use AddressingMode::*;
        for (p, n, len) in [
            (Param::BirdStatus, 0, 2),
            (Param::SoftwareRevision, 1, 2),
            (Param::CrystalSpeed, 2, 2),
            (Param::PositionScaling, 3, 2),
            (Param::Filter, 4, 2),
            (Param::MeasurementRateCount, 6, 2),
            (Param::MeasurementRate, 7, 2),
            (Param::ErrorCode, 10, 1),
            (Param::ModelId, 15, 10),
            (Param::ExpandedError, 16, 2),
            (Param::AddressingMode, 19, 1),
            (Param::FbbAddress, 21, 1),
            (Param::Hemisphere, 22, 2),
            (Param::GroupMode, 35, 1),
        ] {
            assert_eq!((p.number(), p.reply_len(Normal), p.change_len()), (n, len, len), "{p:?}");
            assert_eq!(Param::from_number(n), Some(p));
        }
        assert_eq!([Normal, Expanded, SuperExpanded].map(|m| Param::FlockStatus.reply_len(m)), [14, 30, 126]);
        assert_eq!([Normal, Expanded, SuperExpanded].map(|m| Param::AutoConfig.reply_len(m)), [5, 7, 19]);
        assert_eq!(Param::AutoConfig.change_len(), 1);
        assert_eq!(Param::from_number(5), None);
        assert_eq!(AddressingMode::for_units(14), Some(Normal));
        assert_eq!(AddressingMode::for_units(16), Some(Expanded));
        assert_eq!(AddressingMode::for_units(127), None);
    }

    #[test]
    fn examine_only_changes_are_swallowed_whole() {
        // CHANGE of the model id carries 10 bytes the device ignores; the following POINT
        // must still be seen, and the bytes must not be read as commands ('B' inside).
        let mut bytes = vec![0xF2, b'P', 15];
        bytes.extend_from_slice(b"BBBBBBBBBB");
        bytes.push(b'B');
        let mut p = CommandParser::new();
        let got: Vec<_> = bytes.iter().filter_map(|&b| p.push(b)).collect();
        assert_eq!(got, vec![(None, Command::Point)]);
        assert_eq!(p.ignored_bytes(), 13);
    }

    #[test]
    fn garbage_is_skipped() {
        let got = parse_all(&[0x00, 0x99, b'L', 9, 9, 0xF3, 0x01, b'O', 200, b'@']);
        assert_eq!(got, vec![(None, Command::Stream)]);
    }

    fn setting_strategy() -> impl Strategy<Value = Setting> {
        prop_oneof![
            prop_oneof![Just(PositionScaling::In36), Just(PositionScaling::In72)].prop_map(Setting::PositionScaling),
            any::<u16>().prop_map(Setting::Filter),
            any::<u16>().prop_map(Setting::MeasurementRateCount),
            any::<u16>().prop_map(Setting::MeasurementRate),
            (0usize..6).prop_map(|i| Setting::Hemisphere(Hemisphere::ALL[i])),
            any::<bool>().prop_map(Setting::GroupMode),
            any::<u8>().prop_map(Setting::AutoConfig),
        ]
    }

    pub(crate) fn command_strategy() -> impl Strategy<Value = Command> {
        prop_oneof![
            Just(Command::Stream),
            Just(Command::Point),
            Just(Command::StopStream),
            Just(Command::Run),
            Just(Command::Sleep),
            Just(Command::FbbReset),
            (0usize..6).prop_map(|i| Command::Hemisphere(Hemisphere::ALL[i])),
            any::<bool>().prop_map(Command::ButtonMode),
            (0usize..16).prop_map(|i| Command::Examine(Param::ALL[i])),
            setting_strategy().prop_map(Command::Change),
            (0usize..4).prop_map(|i| Command::ReportRate(ReportRate::ALL[i])),
            (0usize..7).prop_map(|i| Command::Format(Format::ALL[i])),
            any::<u8>().prop_map(Command::Sync),
            (0u8..16, 0u8..16).prop_map(|(address, transmitter)| Command::NextTransmitter { address, transmitter }),
            any::<[i16; 6]>().prop_map(Command::ReferenceFrame1),
            any::<[i16; 6]>().prop_map(Command::AngleAlign1),
            any::<[i16; 3]>().prop_map(Command::ReferenceFrame2),
            any::<[i16; 3]>().prop_map(Command::AngleAlign2),
        ]
    }

    proptest! {
        #[test]
        fn encode_parse_round_trip(
            cmds in proptest::collection::vec((proptest::option::of(1u8..=126), command_strategy()), 1..20),
        ) {
            let mut bytes = Vec::new();
            for (prefix, c) in &cmds {
                c.encode(*prefix, &mut bytes);
            }
            let mut p = CommandParser::new();
            let got: Vec<_> = bytes.iter().filter_map(|&b| p.push(b)).collect();
            prop_assert_eq!(got, cmds);
            prop_assert_eq!(p.ignored_bytes(), 0);
        }

        #[test]
        fn parser_survives_any_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..512)) {
            let mut p = CommandParser::new();
            for b in bytes {
                let _ = p.push(b);
            }
            // After garbage, a clean command still parses once the partial one is flushed.
            p.reset();
            prop_assert_eq!(p.push(b'B'), Some((None, Command::Point)));
        }
    }

    #[test]
    fn orientation_words() {
        let q = rotation_of_angle_words(angle_words(30.0, -10.0, 5.0));
        assert!(crate::tracker::flock::codec::rotation_angle(q, quat_from_euler_deg(30.0, -10.0, 5.0)) < 1e-3);
        let q = rotation_of_sin_cos_words(sin_cos_words(120.0, 45.0, -60.0));
        assert!(crate::tracker::flock::codec::rotation_angle(q, quat_from_euler_deg(120.0, 45.0, -60.0)) < 1e-3);
    }
}
