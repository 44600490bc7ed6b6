//! EXAMINE VALUE replies: what the device sends for each parameter, encoded by the
//! simulator and decoded by the host's start-up, from one definition.

use super::command::{AddressingMode, Hemisphere, Param, PositionScaling};
use std::fmt;

/// The 10-character system model identification (parameter 15), space padded.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct ModelId(pub [u8; 10]);

impl ModelId {
    /// A Flock of Birds unit.
    pub const FOB: ModelId = ModelId(*b"6DFOB     ");
    /// An extended-range controller.
    pub const ERC: ModelId = ModelId(*b"6DERC     ");

    /// The model id of `s`, truncated or space padded to 10 bytes.
    pub fn new(s: &str) -> ModelId {
        let mut id = [b' '; 10];
        for (d, b) in id.iter_mut().zip(s.bytes()) {
            *d = b;
        }
        ModelId(id)
    }

    /// The id as text, trailing spaces and NULs removed, other non-printables as `?`.
    pub fn text(&self) -> String {
        let end = self.0.iter().rposition(|&b| b != b' ' && b != 0).map_or(0, |i| i + 1);
        self.0[..end].iter().map(|&b| if b.is_ascii_graphic() || b == b' ' { b as char } else { '?' }).collect()
    }
}

impl fmt::Debug for ModelId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ModelId({:?})", self.text())
    }
}

/// One unit's byte of the flock system status (parameter 36).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct UnitStatus(pub u8);

impl UnitStatus {
    /// The unit answers on the FBB.
    pub const ACCESSIBLE: u8 = 0x80;
    /// The unit is running (auto-configured, not asleep).
    pub const RUNNING: u8 = 0x40;
    /// The unit has a receiver (it sends records).
    pub const RECEIVER: u8 = 0x20;
    /// The unit is an extended-range transmitter (controller).
    pub const ERT: u8 = 0x10;
    /// The unit has a transmitter (number 0).
    pub const TRANSMITTER: u8 = 0x01;

    /// Whether the unit is on the bus.
    pub fn accessible(self) -> bool {
        self.0 & Self::ACCESSIBLE != 0
    }

    /// Whether the unit is running.
    pub fn running(self) -> bool {
        self.0 & Self::RUNNING != 0
    }

    /// Whether the unit has a receiver.
    pub fn has_receiver(self) -> bool {
        self.0 & Self::RECEIVER != 0
    }

    /// Whether the unit is an extended-range transmitter.
    pub fn is_erc(self) -> bool {
        self.0 & Self::ERT != 0
    }

    /// Whether the unit has a transmitter.
    pub fn has_transmitter(self) -> bool {
        self.0 & Self::TRANSMITTER != 0
    }
}

/// The flock system status: one [`UnitStatus`] per FBB address of the addressing mode
/// (14, 30 or 126). Fixed size, so replies never allocate.
#[derive(Clone, Copy, PartialEq, Eq)]
pub struct FlockStatus {
    mode: AddressingMode,
    units: [u8; 126],
}

impl FlockStatus {
    /// All units absent.
    pub fn new(mode: AddressingMode) -> FlockStatus {
        FlockStatus { mode, units: [0; 126] }
    }

    /// The addressing mode (the reply's length).
    pub fn mode(&self) -> AddressingMode {
        self.mode
    }

    /// The status of FBB address `address` (absent outside the mode's range).
    pub fn get(&self, address: u8) -> UnitStatus {
        match address {
            1..=126 if address <= self.mode.max_address() => UnitStatus(self.units[address as usize - 1]),
            _ => UnitStatus(0),
        }
    }

    /// Sets the status of `address`; addresses outside the mode's range are ignored.
    pub fn set(&mut self, address: u8, status: UnitStatus) {
        if (1..=self.mode.max_address()).contains(&address) {
            self.units[address as usize - 1] = status.0;
        }
    }

    /// Addresses and statuses of the units that are accessible.
    pub fn units(&self) -> impl Iterator<Item = (u8, UnitStatus)> + '_ {
        (1..=self.mode.max_address()).map(|a| (a, self.get(a))).filter(|(_, s)| s.accessible())
    }

    /// Ascending addresses of accessible, running units with a receiver: the sensors.
    pub fn receivers(&self) -> impl Iterator<Item = u8> + '_ {
        self.units().filter(|(_, s)| s.running() && s.has_receiver()).map(|(a, _)| a)
    }

    /// The first accessible extended-range controller, if any.
    pub fn erc(&self) -> Option<u8> {
        self.units().find(|(_, s)| s.is_erc()).map(|(a, _)| a)
    }
}

impl fmt::Debug for FlockStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_map().entries(self.units().map(|(a, s)| (a, format!("{:#04x}", s.0)))).finish()
    }
}

/// The auto-configuration reply (parameter 50). The spec gives only its length (5, 7 or
/// 19 bytes by addressing mode); this is the layout both sides use: configuration mode
/// (0: one transmitter, N receivers), the number of units configured (word, LSB first),
/// and a bitmap of the running units (bit `a − 1` for address `a`; 2, 4 or 16 bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AutoConfig {
    /// Addressing mode (the reply's length).
    pub mode: AddressingMode,
    /// Configuration mode.
    pub config_mode: u8,
    /// Units configured.
    pub units: u16,
    /// Running units, bit `a − 1` for address `a`.
    pub running: u128,
}

impl AutoConfig {
    fn bitmap_len(mode: AddressingMode) -> usize {
        Param::AutoConfig.reply_len(mode) - 3
    }
}

/// A decoded EXAMINE reply.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reply {
    /// 0: status word (bits: see [`status`]).
    BirdStatus(u16),
    /// 1: software revision.
    SoftwareRevision {
        /// Major number.
        major: u8,
        /// Minor number.
        minor: u8,
    },
    /// 2: crystal speed in MHz.
    CrystalSpeed(u16),
    /// 3: 36 or 72 inches.
    PositionScaling(PositionScaling),
    /// 4: filter bits.
    Filter(u16),
    /// 6: measurement rate count.
    MeasurementRateCount(u16),
    /// 7: measurement rate word (rate × 256).
    MeasurementRate(u16),
    /// 10: error code (0 = none).
    ErrorCode(u8),
    /// 15: model id.
    ModelId(ModelId),
    /// 16: expanded error code.
    ExpandedError {
        /// Error code.
        code: u8,
        /// FBB address of the unit in error.
        address: u8,
    },
    /// 19: addressing mode.
    AddressingMode(AddressingMode),
    /// 21: FBB address.
    FbbAddress(u8),
    /// 22: hemisphere.
    Hemisphere(Hemisphere),
    /// 35: group mode.
    GroupMode(bool),
    /// 36: flock system status.
    FlockStatus(FlockStatus),
    /// 50: auto-configuration.
    AutoConfig(AutoConfig),
}

/// Bits of the bird status word (parameter 0), as the drivers decode them.
pub mod status {
    /// The unit is the master (the one the host talks to).
    pub const MASTER: u16 = 0x8000;
    /// The flock has been auto-configured.
    pub const INITIALIZED: u16 = 0x4000;
    /// An error was detected.
    pub const ERROR: u16 = 0x2000;
    /// The unit is running (not asleep).
    pub const RUNNING: u16 = 0x1000;
    /// Expanded (or super-expanded) addressing.
    pub const EXPANDED: u16 = 0x0400;
    /// Asleep.
    pub const SLEEPING: u16 = 0x0020;
    /// Output format code field (see `Format::status_code`), shifted left by 1.
    pub const FORMAT_MASK: u16 = 0x001E;
    /// Streaming.
    pub const STREAMING: u16 = 0x0001;
}

/// Why a reply could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ReplyError {
    /// The reply had the wrong number of bytes.
    #[error("{got} bytes, expected {want}")]
    Length {
        /// Bytes received.
        got: usize,
        /// Bytes the parameter's reply has.
        want: usize,
    },
    /// A byte or word held a value the parameter cannot have.
    #[error("value {0:#06x} is not valid for this parameter")]
    Value(u16),
}

impl Reply {
    /// The parameter this replies to.
    pub fn param(&self) -> Param {
        match self {
            Reply::BirdStatus(_) => Param::BirdStatus,
            Reply::SoftwareRevision { .. } => Param::SoftwareRevision,
            Reply::CrystalSpeed(_) => Param::CrystalSpeed,
            Reply::PositionScaling(_) => Param::PositionScaling,
            Reply::Filter(_) => Param::Filter,
            Reply::MeasurementRateCount(_) => Param::MeasurementRateCount,
            Reply::MeasurementRate(_) => Param::MeasurementRate,
            Reply::ErrorCode(_) => Param::ErrorCode,
            Reply::ModelId(_) => Param::ModelId,
            Reply::ExpandedError { .. } => Param::ExpandedError,
            Reply::AddressingMode(_) => Param::AddressingMode,
            Reply::FbbAddress(_) => Param::FbbAddress,
            Reply::Hemisphere(_) => Param::Hemisphere,
            Reply::GroupMode(_) => Param::GroupMode,
            Reply::FlockStatus(_) => Param::FlockStatus,
            Reply::AutoConfig(_) => Param::AutoConfig,
        }
    }

    /// Appends the reply's bytes (device side). Flock status and auto-config are written
    /// at their own addressing mode's length.
    pub fn encode(&self, out: &mut Vec<u8>) {
        match *self {
            Reply::BirdStatus(w)
            | Reply::CrystalSpeed(w)
            | Reply::Filter(w)
            | Reply::MeasurementRateCount(w)
            | Reply::MeasurementRate(w) => out.extend_from_slice(&w.to_le_bytes()),
            Reply::SoftwareRevision { major, minor } => out.extend_from_slice(&[major, minor]),
            Reply::PositionScaling(s) => out.extend_from_slice(&s.word().to_le_bytes()),
            Reply::ErrorCode(c) => out.push(c),
            Reply::ModelId(id) => out.extend_from_slice(&id.0),
            Reply::ExpandedError { code, address } => out.extend_from_slice(&[code, address]),
            Reply::AddressingMode(m) => out.push(m.byte()),
            Reply::FbbAddress(a) => out.push(a),
            Reply::Hemisphere(h) => out.extend_from_slice(&h.bytes()),
            Reply::GroupMode(on) => out.push(on as u8),
            Reply::FlockStatus(s) => out.extend_from_slice(&s.units[..s.mode.max_address() as usize]),
            Reply::AutoConfig(c) => {
                out.push(c.config_mode);
                out.extend_from_slice(&c.units.to_le_bytes());
                out.extend_from_slice(&c.running.to_le_bytes()[..AutoConfig::bitmap_len(c.mode)]);
            }
        }
    }

    /// Decodes the reply to EXAMINE `param` from exactly its bytes (host side); `mode`
    /// gives the length of the flock status and auto-config replies.
    pub fn decode(param: Param, mode: AddressingMode, bytes: &[u8]) -> Result<Reply, ReplyError> {
        let want = param.reply_len(mode);
        if bytes.len() != want {
            return Err(ReplyError::Length { got: bytes.len(), want });
        }
        let word = u16::from_le_bytes([bytes[0], *bytes.get(1).unwrap_or(&0)]);
        Ok(match param {
            Param::BirdStatus => Reply::BirdStatus(word),
            Param::SoftwareRevision => Reply::SoftwareRevision { major: bytes[0], minor: bytes[1] },
            Param::CrystalSpeed => Reply::CrystalSpeed(word),
            Param::PositionScaling => {
                Reply::PositionScaling(PositionScaling::from_word(word).ok_or(ReplyError::Value(word))?)
            }
            Param::Filter => Reply::Filter(word),
            Param::MeasurementRateCount => Reply::MeasurementRateCount(word),
            Param::MeasurementRate => Reply::MeasurementRate(word),
            Param::ErrorCode => Reply::ErrorCode(bytes[0]),
            Param::ModelId => Reply::ModelId(ModelId(bytes.try_into().map_err(|_| ReplyError::Value(word))?)),
            Param::ExpandedError => Reply::ExpandedError { code: bytes[0], address: bytes[1] },
            Param::AddressingMode => {
                Reply::AddressingMode(AddressingMode::from_byte(bytes[0]).ok_or(ReplyError::Value(bytes[0] as u16))?)
            }
            Param::FbbAddress => Reply::FbbAddress(bytes[0]),
            Param::Hemisphere => {
                Reply::Hemisphere(Hemisphere::from_bytes(bytes[0], bytes[1]).ok_or(ReplyError::Value(word))?)
            }
            Param::GroupMode => Reply::GroupMode(bytes[0] != 0),
            Param::FlockStatus => {
                let mut s = FlockStatus::new(mode);
                s.units[..bytes.len()].copy_from_slice(bytes);
                Reply::FlockStatus(s)
            }
            Param::AutoConfig => {
                let mut bitmap = [0u8; 16];
                bitmap[..bytes.len() - 3].copy_from_slice(&bytes[3..]);
                Reply::AutoConfig(AutoConfig {
                    mode,
                    config_mode: bytes[0],
                    units: u16::from_le_bytes([bytes[1], bytes[2]]),
                    running: u128::from_le_bytes(bitmap),
                })
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip(r: Reply, mode: AddressingMode) {
        let mut out = Vec::new();
        r.encode(&mut out);
        assert_eq!(out.len(), r.param().reply_len(mode), "{r:?}");
        assert_eq!(Reply::decode(r.param(), mode, &out), Ok(r));
    }

    #[test]
    fn every_reply_round_trips() {
        for mode in [AddressingMode::Normal, AddressingMode::Expanded, AddressingMode::SuperExpanded] {
            let mut st = FlockStatus::new(mode);
            st.set(1, UnitStatus(0x80 | 0x40 | 0x10 | 0x01));
            st.set(2, UnitStatus(0x80 | 0x40 | 0x20));
            st.set(mode.max_address(), UnitStatus(0x80 | 0x40 | 0x20));
            let replies = [
                Reply::BirdStatus(0xD009),
                Reply::SoftwareRevision { major: 3, minor: 71 },
                Reply::CrystalSpeed(25),
                Reply::PositionScaling(PositionScaling::In72),
                Reply::Filter(2),
                Reply::MeasurementRateCount(6875),
                Reply::MeasurementRate(25600),
                Reply::ErrorCode(0),
                Reply::ModelId(ModelId::ERC),
                Reply::ExpandedError { code: 4, address: 2 },
                Reply::AddressingMode(mode),
                Reply::FbbAddress(1),
                Reply::Hemisphere(Hemisphere::Upper),
                Reply::GroupMode(true),
                Reply::FlockStatus(st),
                Reply::AutoConfig(AutoConfig {
                    mode,
                    config_mode: 0,
                    units: 3,
                    running: 0b111 | 1 << (mode.max_address() - 1),
                }),
            ];
            assert_eq!(replies.len(), Param::ALL.len());
            for r in replies {
                round_trip(r, mode);
            }
        }
    }

    #[test]
    fn flock_status_finds_receivers_and_the_erc_anywhere() {
        let mut st = FlockStatus::new(AddressingMode::Normal);
        st.set(1, UnitStatus(0xE0));
        st.set(2, UnitStatus(0x80 | 0x40 | 0x10 | 0x01));
        st.set(3, UnitStatus(0xE0));
        st.set(4, UnitStatus(0xA0)); // has a receiver but not running
        st.set(15, UnitStatus(0xE0)); // beyond normal addressing: ignored
        assert_eq!(st.receivers().collect::<Vec<_>>(), [1, 3]);
        assert_eq!(st.erc(), Some(2));
        assert_eq!(st.get(15), UnitStatus(0));
    }

    #[test]
    fn bad_replies_are_errors() {
        assert_eq!(
            Reply::decode(Param::FlockStatus, AddressingMode::Expanded, &[0; 14]),
            Err(ReplyError::Length { got: 14, want: 30 })
        );
        assert!(Reply::decode(Param::AddressingMode, AddressingMode::Normal, &[2]).is_err());
        assert!(Reply::decode(Param::PositionScaling, AddressingMode::Normal, &[7, 0]).is_err());
        assert!(Reply::decode(Param::Hemisphere, AddressingMode::Normal, &[1, 1]).is_err());
    }

    #[test]
    fn model_id_text() {
        assert_eq!(ModelId::FOB.text(), "6DFOB");
        assert_eq!(ModelId::new("abc").0, *b"abc       ");
    }
}
