//! Polhemus Liberty over RS-232, binary output (shared/specs/polhemus-liberty.md).
//!
//! Both directions: the daemon decodes records and sends commands, the simulator parses
//! commands and encodes records, with the same code so that the two cannot drift apart.
//!
//! - [`record`]: output items, the binary header, [`StationSet`] and the station map,
//!   [`encode_record`] / [`decode_record`] (and the ASCII forms).
//! - [`command`]: [`Command`] with [`Command::encode`], and the device's [`CommandParser`].
//! - [`lexer`]: [`LibertyLexer`], the byte-at-a-time frame assembler.
//! - [`host`]: [`startup`], [`LibertySession`], [`shutdown`], [`reset`].
//!
//! # Wire format
//!
//! A binary record is an 8-byte header — preamble `LY` (Patriot `PA`, Latus `LU`), station
//! 1–16, the command that produced it (`C` continuous, `P` single), error code (0 or a
//! space: none), reserved, payload size u16 LE — and then the items of the station's
//! output list, in list order, little-endian:
//!
//! | code | item | bytes |
//! |---|---|---|
//! | 0 | space | 1 |
//! | 1 | CR LF | 2 |
//! | 2, 3 | position x y z, f32 (3 is "extended precision", the same in binary) | 12 |
//! | 4, 5 | Euler azimuth, elevation, roll, degrees, f32 | 12 |
//! | 6 | direction cosines, 9 × f32 | 36 |
//! | 7 | quaternion w x y z, f32 | 16 |
//! | 8 | timestamp, ms, u32 | 4 |
//! | 9 | frame count, u32 | 4 |
//! | 11 | distortion level, i32 | 4 |
//!
//! Positions are inches (`U0`, default) or centimetres (`U1`) in the tracker frame (+X
//! forward, +Y right, +Z down); decoded samples are metres.
//!
//! **Orientation convention.** The Euler angles are applied azimuth about Z, elevation
//! about Y, roll about X (intrinsic Z-Y-X), and the rotation they describe, the
//! quaternion and the direction cosines all are one rotation R, sensor → tracker
//! (`units::quat_from_euler`): R·v turns a vector in sensor axes into tracker axes.
//! **Direction cosines** are R row by row: `r00 r01 r02 r10 r11 r12 r20 r21 r22`, so that
//! the sensor's x axis in tracker coordinates is (r00, r10, r20), its y axis
//! (r01, r11, r21) and its z axis (r02, r12, r22) — the columns, as in Polhemus's manuals
//! (the first row holds the X components of the sensor's three axes). For azimuth 90°
//! the sensor's x axis points along tracker +Y, so r10 = 1.
//!
//! When a list has several orientation items the decoder takes the quaternion, then the
//! direction cosines, then the Euler angles.
//!
//! The **station map** (reply to ^U `0`) is a header with station 0 and command byte
//! 0x15, payload size 4, then u16 LE *detected* and u16 LE *active* bit maps (bit 0 =
//! station 1): 12 bytes. In ASCII output it is the line `00U dddd aaaa` CR LF with the two
//! maps in hex. The who-am-I reply (^V) is always ASCII: lines starting with `0`, each
//! ended by CR LF, of no fixed length.
//!
//! The ASCII record format (`F0`) is described at [`encode_ascii_record`].

pub mod command;
pub mod host;
pub mod lexer;
pub mod record;

pub use command::{Command, CommandParser, Filter, OutputFormat, StationSel};
pub use host::{reset, resume, shutdown, startup, LibertySession, LibertySetup};
pub use lexer::LibertyLexer;
pub use record::{
    bytes_per_station, decode_ascii_record, decode_record, decode_station_map, encode_ascii_record,
    encode_ascii_station_map, encode_record, encode_station_map, Header, Item, ItemList, LibertyError, LibertyUnits,
    Preamble, Record, RecordError, StationMap, StationSet, HEADER_LEN, MAX_ITEMS, MAX_STATIONS, RATE_HZ,
};

#[cfg(test)]
mod tests;
