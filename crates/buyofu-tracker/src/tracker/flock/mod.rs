//! Ascension Flock of Birds over RS-232 (shared/specs/flock-of-birds.md), both directions.
//!
//! - [`codec`]: the 14-bit words, the seven formats, scaling, and the quaternion/matrix
//!   convention; `encode_record` for the simulator, `Codec::decode_record` for the host.
//! - [`command`]: every host command with its data, addressing prefixes, and the
//!   device-side [`CommandParser`].
//! - [`reply`]: the EXAMINE replies of every parameter, both directions.
//! - [`lexer`]: [`FlockLexer`], the byte-at-a-time frame assembler.
//! - [`startup`]: the host's start-up dialogue ([`startup()`]), the [`FlockSession`] it
//!   yields, and [`shutdown`].
//!
//! Positions leave this module in metres and orientations as sensor → tracker quaternions
//! (the Conventions of DESIGN.md); inches, degrees and device matrices stay inside.

pub mod codec;
pub mod command;
pub mod lexer;
pub mod reply;
pub mod startup;

pub use codec::{
    decode_word, encode_record, encode_word, is_saturated_word, Codec, Format, Orientation, QuatConvention,
    RecordLayout, RecordValues, ScaleDivisor, ANGLE_FULL_SCALE_DEG, FULL_SCALE_ERC_IN, FULL_SCALE_EXTENDED_IN,
    FULL_SCALE_STANDARD_IN, MAX_RECORD_LEN, PHASING_BIT, WORD_MAX, WORD_MIN,
};
pub use command::{
    angle_words, encode_prefix, measurement_rate_hz, measurement_rate_word, rotation_of_angle_words,
    rotation_of_sin_cos_words, sin_cos_words, AddressingMode, Command, CommandParser, Hemisphere, Param,
    PositionScaling, ReportRate, Setting,
};
pub use lexer::FlockLexer;
pub use reply::{status, AutoConfig, FlockStatus, ModelId, Reply, ReplyError, UnitStatus};
pub use startup::{resume, shutdown, startup, FlockSession, FlockSetup};

/// The measurement rate a Flock runs at out of the box (about 100 Hz); the session reads
/// the real one with `O 0x07`.
pub const DEFAULT_MEASUREMENT_RATE_HZ: f32 = 100.0;
