//! Liberty records: output items, the 8-byte binary header, station sets and the station
//! map, and the conversion of one station's measurement to and from bytes (binary and
//! ASCII) in the units of the Conventions (metres, sensor → tracker quaternion).

use crate::frame::{Pose, Sample};
use crate::units;
use glam::{Mat3, Quat, Vec3};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::io::Write as _;

/// Bytes in a binary record header.
pub const HEADER_LEN: usize = 8;
/// Stations a Liberty can have (240/16).
pub const MAX_STATIONS: u8 = 16;
/// Items one output list may hold. The device sets no documented limit; 32 holds every
/// item once with room for repeats and keeps records and lexer buffers fixed-size.
pub const MAX_ITEMS: usize = 32;
/// The largest payload an output list of [`MAX_ITEMS`] items can make.
pub const MAX_PAYLOAD: usize = MAX_ITEMS * 36;
/// The largest binary record.
pub const MAX_RECORD: usize = HEADER_LEN + MAX_PAYLOAD;
/// The Liberty's measurement rate (full rate; every measurement crosses the wire in
/// continuous mode).
pub const RATE_HZ: f64 = 240.0;

/// Command byte of a record sent in continuous mode.
pub const CMD_CONTINUOUS: u8 = b'C';
/// Command byte of a record sent for a `P`.
pub const CMD_SINGLE: u8 = b'P';
/// Command byte of the station map reply (the ^U that asked for it).
pub const CMD_STATION_MAP: u8 = 0x15;
/// Bytes in the binary station map reply: header + u16 detected + u16 active.
pub const STATION_MAP_LEN: usize = HEADER_LEN + 4;

/// Largest position coordinate (inches or centimetres) a decoded record may carry. The
/// Liberty's range is a few metres; anything near this is a misframed record, and since
/// the protocol has no checksum such plausibility checks are what detect misframing.
const POSITION_LIMIT: f32 = 10_000.0;
/// Largest Euler angle in degrees (the device reports azimuth and roll in ±180,
/// elevation in ±90; a little slack for other firmware).
const ANGLE_LIMIT: f32 = 360.5;
/// How far a quaternion's squared length from 1, or an element of `MᵀM − I` of a direction
/// cosine matrix from 0, may be (the device's f32 rounding is far below this; misframed
/// bytes far above).
const UNIT_TOLERANCE: f32 = 0.02;

/// One output item of an `O` list.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Item {
    /// 0: an ASCII space (one byte, in binary output too).
    Space,
    /// 1: CR LF.
    CrLf,
    /// 2: position x y z.
    Position,
    /// 3: position, extended precision (identical in binary).
    PositionExt,
    /// 4: Euler azimuth, elevation, roll in degrees.
    Euler,
    /// 5: Euler, extended precision (identical in binary).
    EulerExt,
    /// 6: direction cosines, the rotation matrix row by row (see the module docs).
    DirectionCosines,
    /// 7: quaternion w x y z.
    Quaternion,
    /// 8: timestamp, milliseconds (u32).
    Timestamp,
    /// 9: frame count (u32).
    FrameCount,
    /// 11: distortion level (i32).
    Distortion,
}

impl Item {
    /// Every item, in code order.
    pub const ALL: [Item; 11] = [
        Item::Space,
        Item::CrLf,
        Item::Position,
        Item::PositionExt,
        Item::Euler,
        Item::EulerExt,
        Item::DirectionCosines,
        Item::Quaternion,
        Item::Timestamp,
        Item::FrameCount,
        Item::Distortion,
    ];

    /// The item of an `O` code; `None` for codes the Liberty does not define.
    pub fn from_code(code: u8) -> Option<Item> {
        Item::ALL.iter().copied().find(|i| i.code() == code)
    }

    /// The item's `O` code.
    pub const fn code(self) -> u8 {
        match self {
            Item::Space => 0,
            Item::CrLf => 1,
            Item::Position => 2,
            Item::PositionExt => 3,
            Item::Euler => 4,
            Item::EulerExt => 5,
            Item::DirectionCosines => 6,
            Item::Quaternion => 7,
            Item::Timestamp => 8,
            Item::FrameCount => 9,
            Item::Distortion => 11,
        }
    }

    /// Bytes the item takes in a binary record.
    pub const fn size(self) -> usize {
        match self {
            Item::Space => 1,
            Item::CrLf => 2,
            Item::Position | Item::PositionExt | Item::Euler | Item::EulerExt => 12,
            Item::DirectionCosines => 36,
            Item::Quaternion => 16,
            Item::Timestamp | Item::FrameCount | Item::Distortion => 4,
        }
    }
}

/// Bytes of one station's binary record for an output list given as `O` codes: the header
/// plus the items. Codes the Liberty does not define count 0 (start-up refuses them).
pub fn bytes_per_station(items: &[u8]) -> usize {
    HEADER_LEN + items.iter().filter_map(|&c| Item::from_code(c)).map(Item::size).sum::<usize>()
}

/// Errors of Liberty configuration values (item lists, station numbers).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LibertyError {
    #[error("output item {0} is not a Liberty item (0-9, 11)")]
    UnknownItem(u8),
    #[error("an output list of {0} items exceeds the {MAX_ITEMS} this codec holds")]
    TooManyItems(usize),
    #[error("an output list needs at least one item")]
    EmptyItemList,
    #[error("station {0} is not a Liberty station (1-16)")]
    BadStation(u8),
}

/// An output list (`O` command): fixed-size, `Copy`, so that a lexer or a device can hold
/// one per station without allocation.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct ItemList {
    len: u8,
    items: [Item; MAX_ITEMS],
    /// The items' bytes ([`ItemList::payload_len`]), kept: a decoder needs it per record.
    payload: u16,
}

impl ItemList {
    /// The factory default list `O*,2,4,1`: position, Euler, CR LF (34 bytes a record).
    pub const FACTORY: ItemList = ItemList::from_items_const(&[Item::Position, Item::Euler, Item::CrLf]);
    /// The daemon's default list `2,4,9`: position, Euler, frame count (36 bytes a record).
    /// The frame count replaces CR LF so that the host can detect lost measurements.
    pub const DAEMON: ItemList = ItemList::from_items_const(&[Item::Position, Item::Euler, Item::FrameCount]);

    const fn from_items_const(items: &[Item]) -> ItemList {
        let mut out = [Item::Space; MAX_ITEMS];
        let mut payload = 0;
        let mut i = 0;
        while i < items.len() {
            out[i] = items[i];
            payload += items[i].size();
            i += 1;
        }
        // At most `MAX_PAYLOAD` (1152).
        ItemList { len: items.len() as u8, items: out, payload: payload as u16 }
    }

    /// A list of the given items (1 to [`MAX_ITEMS`]).
    pub fn new(items: &[Item]) -> Result<ItemList, LibertyError> {
        if items.is_empty() {
            return Err(LibertyError::EmptyItemList);
        }
        if items.len() > MAX_ITEMS {
            return Err(LibertyError::TooManyItems(items.len()));
        }
        Ok(ItemList::from_items_const(items))
    }

    /// A list of `O` codes.
    pub fn from_codes(codes: &[u8]) -> Result<ItemList, LibertyError> {
        if codes.len() > MAX_ITEMS {
            return Err(LibertyError::TooManyItems(codes.len()));
        }
        let mut items = [Item::Space; MAX_ITEMS];
        for (slot, &c) in items.iter_mut().zip(codes) {
            *slot = Item::from_code(c).ok_or(LibertyError::UnknownItem(c))?;
        }
        ItemList::new(&items[..codes.len()])
    }

    pub fn items(&self) -> &[Item] {
        &self.items[..self.len as usize]
    }

    /// The list as `O` codes.
    pub fn codes(&self) -> impl Iterator<Item = u8> + '_ {
        self.items().iter().map(|i| i.code())
    }

    pub fn contains(&self, item: Item) -> bool {
        self.items().contains(&item)
    }

    /// Bytes of the items (the header's payload size).
    #[inline]
    pub fn payload_len(&self) -> usize {
        self.payload as usize
    }

    /// Bytes of one binary record with this list.
    #[inline]
    pub fn record_len(&self) -> usize {
        HEADER_LEN + self.payload_len()
    }
}

impl Default for ItemList {
    /// The daemon's list, [`ItemList::DAEMON`].
    fn default() -> Self {
        ItemList::DAEMON
    }
}

impl fmt::Display for ItemList {
    /// The list as the `O` command writes it: `2,4,9`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, c) in self.codes().enumerate() {
            if k > 0 {
                f.write_str(",")?;
            }
            write!(f, "{c}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for ItemList {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ItemList({self})")
    }
}

/// Position units (`U0` / `U1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LibertyUnits {
    /// `U0`, the factory default.
    #[default]
    Inches,
    /// `U1`.
    Centimetres,
}

impl LibertyUnits {
    /// Metres per unit.
    pub fn metres(self) -> f32 {
        match self {
            LibertyUnits::Inches => units::INCH,
            LibertyUnits::Centimetres => units::CM,
        }
    }

    /// The digit of the `U` command.
    pub fn code(self) -> u8 {
        match self {
            LibertyUnits::Inches => 0,
            LibertyUnits::Centimetres => 1,
        }
    }

    pub fn from_code(code: u8) -> Option<LibertyUnits> {
        match code {
            0 => Some(LibertyUnits::Inches),
            1 => Some(LibertyUnits::Centimetres),
            _ => None,
        }
    }
}

/// The two bytes that open a binary record: they name the product.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum Preamble {
    /// `LY`, Liberty.
    #[default]
    Liberty,
    /// `PA`, Patriot.
    Patriot,
    /// `LU`, Liberty Latus.
    Latus,
}

impl Preamble {
    pub const ALL: [Preamble; 3] = [Preamble::Liberty, Preamble::Patriot, Preamble::Latus];

    pub const fn bytes(self) -> [u8; 2] {
        match self {
            Preamble::Liberty => *b"LY",
            Preamble::Patriot => *b"PA",
            Preamble::Latus => *b"LU",
        }
    }

    #[inline]
    pub fn from_bytes(a: u8, b: u8) -> Option<Preamble> {
        match &[a, b] {
            b"LY" => Some(Preamble::Liberty),
            b"PA" => Some(Preamble::Patriot),
            b"LU" => Some(Preamble::Latus),
            _ => None,
        }
    }
}

/// The 8-byte header of a binary record.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    pub preamble: Preamble,
    /// 1–16 for measurement records, 0 for the station map.
    pub station: u8,
    /// The command that produced the record: [`CMD_CONTINUOUS`], [`CMD_SINGLE`], …
    pub command: u8,
    /// 0 (or an ASCII space) when there is no error.
    pub error: u8,
    pub reserved: u8,
    /// Payload bytes after the header, little-endian on the wire.
    pub size: u16,
}

impl Header {
    /// Reads the fields of the first 8 bytes; `None` if shorter or without a preamble.
    /// Nothing else is checked here.
    pub fn parse(bytes: &[u8]) -> Option<Header> {
        let b: &[u8; HEADER_LEN] = bytes.get(..HEADER_LEN)?.try_into().ok()?;
        Some(Header {
            preamble: Preamble::from_bytes(b[0], b[1])?,
            station: b[2],
            command: b[3],
            error: b[4],
            reserved: b[5],
            size: u16::from_le_bytes([b[6], b[7]]),
        })
    }

    pub fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.preamble.bytes());
        out.extend_from_slice(&[self.station, self.command, self.error, self.reserved]);
        out.extend_from_slice(&self.size.to_le_bytes());
    }
}

/// Whether `prefix` (up to 4 bytes) can begin a measurement record: a preamble, a station
/// 1–16 and the command byte `C` or `P`. This is the lexer's sync pattern.
pub fn is_record_start(prefix: &[u8]) -> bool {
    let ok0 = |b: u8| b == b'L' || b == b'P';
    match *prefix {
        [] => true,
        [a] => ok0(a),
        [a, b] => Preamble::from_bytes(a, b).is_some(),
        [a, b, s] => Preamble::from_bytes(a, b).is_some() && (1..=MAX_STATIONS).contains(&s),
        [a, b, s, c, ..] => {
            Preamble::from_bytes(a, b).is_some()
                && (1..=MAX_STATIONS).contains(&s)
                && (c == CMD_CONTINUOUS || c == CMD_SINGLE)
        }
    }
}

/// A set of stations (bit `s − 1` for station `s`), as in the station map.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
pub struct StationSet(u16);

impl StationSet {
    pub const EMPTY: StationSet = StationSet(0);

    pub const fn from_bits(bits: u16) -> StationSet {
        StationSet(bits)
    }

    pub const fn bits(self) -> u16 {
        self.0
    }

    /// Stations 1..=n (n clamped to 16): how a Liberty with n sensors plugged in from the
    /// first port reports itself.
    pub fn first(n: usize) -> StationSet {
        let n = n.min(MAX_STATIONS as usize);
        StationSet(((1u32 << n) - 1) as u16)
    }

    pub fn from_stations(stations: &[u8]) -> Result<StationSet, LibertyError> {
        let mut set = StationSet::EMPTY;
        for &s in stations {
            if !(1..=MAX_STATIONS).contains(&s) {
                return Err(LibertyError::BadStation(s));
            }
            set.0 |= 1 << (s - 1);
        }
        Ok(set)
    }

    pub fn contains(self, station: u8) -> bool {
        (1..=MAX_STATIONS).contains(&station) && self.0 & (1 << (station - 1)) != 0
    }

    pub fn len(self) -> usize {
        self.0.count_ones() as usize
    }

    pub fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// The stations in ascending order.
    pub fn iter(self) -> impl Iterator<Item = u8> {
        (1..=MAX_STATIONS).filter(move |&s| self.contains(s))
    }

    /// The sensor index of a station: its rank among the set's stations in ascending order
    /// (DESIGN.md, Conventions: Sensors).
    pub fn index_of(self, station: u8) -> Option<usize> {
        self.contains(station).then(|| (self.0 & ((1u32 << (station - 1)) - 1) as u16).count_ones() as usize)
    }

    /// The highest station: its record completes a frame.
    pub fn last(self) -> Option<u8> {
        (self.0 != 0).then(|| 16 - self.0.leading_zeros() as u8)
    }
}

impl fmt::Display for StationSet {
    /// `1, 2, 3`, or `none`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_empty() {
            return f.write_str("none");
        }
        for (k, s) in self.iter().enumerate() {
            if k > 0 {
                f.write_str(", ")?;
            }
            write!(f, "{s}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for StationSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "StationSet({self})")
    }
}

/// The reply to ^U `0`: which stations have a sensor plugged in, and which are active
/// (produce records).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct StationMap {
    pub detected: StationSet,
    pub active: StationSet,
}

/// Appends the binary station map: header `LY`, station 0, command 0x15, error 0,
/// reserved 0, size 4; then u16 LE detected and u16 LE active bit maps (bit 0 = station 1).
pub fn encode_station_map(map: &StationMap, out: &mut Vec<u8>) {
    Header { preamble: Preamble::Liberty, station: 0, command: CMD_STATION_MAP, error: 0, reserved: 0, size: 4 }
        .write(out);
    out.extend_from_slice(&map.detected.bits().to_le_bytes());
    out.extend_from_slice(&map.active.bits().to_le_bytes());
}

/// Whether `bytes` (at least 4) open a binary station map: any preamble, station 0,
/// command 0x15.
pub fn is_station_map_start(bytes: &[u8]) -> bool {
    matches!(bytes, [a, b, 0, CMD_STATION_MAP, ..] if Preamble::from_bytes(*a, *b).is_some())
}

/// Reads a binary station map from the first [`STATION_MAP_LEN`] bytes.
pub fn decode_station_map(bytes: &[u8]) -> Result<StationMap, RecordError> {
    if bytes.len() < STATION_MAP_LEN {
        return Err(RecordError::Short { need: STATION_MAP_LEN, got: bytes.len() });
    }
    if !is_station_map_start(bytes) {
        return Err(RecordError::BadHeader);
    }
    let h = Header::parse(bytes).ok_or(RecordError::BadHeader)?;
    if h.error != 0 && h.error != b' ' {
        return Err(RecordError::DeviceError(h.error));
    }
    let word = |i: usize| u16::from_le_bytes([bytes[i], bytes[i + 1]]);
    Ok(StationMap { detected: StationSet(word(HEADER_LEN)), active: StationSet(word(HEADER_LEN + 2)) })
}

/// Appends the ASCII station map: `00U ` (station 00, the letter of ^U, no error), the
/// detected and the active bit maps as 4 upper-case hex digits each, separated by a space,
/// and CR LF: `00U 000F 000F\r\n`.
pub fn encode_ascii_station_map(map: &StationMap, out: &mut Vec<u8>) {
    let _ = write!(out, "00U {:04X} {:04X}\r\n", map.detected.bits(), map.active.bits());
}

/// One station's measurement as a record carries it, in the code's units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record {
    pub preamble: Preamble,
    pub station: u8,
    /// [`CMD_CONTINUOUS`] or [`CMD_SINGLE`].
    pub command: u8,
    pub error: u8,
    /// Metres and the sensor → tracker rotation. Identity where the list has no such item.
    pub pose: Pose,
    /// Item 8 (0 where absent).
    pub timestamp_ms: u32,
    /// Item 9 (0 where absent).
    pub frame_count: u32,
    /// Item 11 (0 where absent).
    pub distortion: i32,
}

impl Record {
    /// A Liberty record without error, other items zero.
    pub fn new(station: u8, command: u8, pose: Pose) -> Record {
        Record {
            preamble: Preamble::Liberty,
            station,
            command,
            error: 0,
            pose,
            timestamp_ms: 0,
            frame_count: 0,
            distortion: 0,
        }
    }

    pub fn sample(&self) -> Sample {
        Sample::valid(self.pose)
    }
}

/// Why a record was not accepted.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RecordError {
    #[error("record too short: {got} of {need} bytes")]
    Short { need: usize, got: usize },
    #[error("no record header (preamble, station 1-16, command C or P)")]
    BadHeader,
    #[error("the header's payload size is {field} bytes but the output list makes {expected}")]
    SizeMismatch { field: u16, expected: usize },
    #[error("the device reports error code {0:#04x}")]
    DeviceError(u8),
    #[error("item {item} does not hold its separator bytes")]
    BadSeparator { item: u8 },
    #[error("item {item} holds a value that is not a finite number")]
    NotFinite { item: u8 },
    #[error("item {item} is implausible: {why}")]
    Implausible { item: u8, why: &'static str },
    #[error("ASCII record: {0}")]
    Ascii(&'static str),
}

impl RecordError {
    /// Whether the error means the bytes were probably not a record at all (so the lexer
    /// looks for a header inside them) rather than a record the device meant to send.
    pub fn is_misframe(&self) -> bool {
        !matches!(self, RecordError::DeviceError(_))
    }
}

/// The rotation matrix (sensor → tracker) as item 6 carries it: row-major, so the three
/// columns are the sensor's x, y, z axes in tracker coordinates.
fn direction_cosines(q: Quat) -> [f32; 9] {
    let m = Mat3::from_quat(q);
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[3 * r + c] = m.col(c)[r];
        }
    }
    out
}

fn matrix_from_rows(v: &[f32; 9]) -> Mat3 {
    Mat3::from_cols(Vec3::new(v[0], v[3], v[6]), Vec3::new(v[1], v[4], v[7]), Vec3::new(v[2], v[5], v[8]))
}

/// The rotation of direction cosines (row-major), if the matrix is a rotation.
fn quat_from_direction_cosines(v: &[f32; 9], item: u8) -> Result<Quat, RecordError> {
    units::rotation_of_orthonormal(matrix_from_rows(v), UNIT_TOLERANCE)
        .ok_or(RecordError::Implausible { item, why: "direction cosines are not a rotation" })
}

fn quat_from_wxyz(v: [f32; 4], item: u8) -> Result<Quat, RecordError> {
    units::rotation_of_unit_quat(Quat::from_xyzw(v[1], v[2], v[3], v[0]), UNIT_TOLERANCE)
        .ok_or(RecordError::Implausible { item, why: "quaternion is not of unit length" })
}

fn check_position(p: [f32; 3], item: u8) -> Result<Vec3, RecordError> {
    if p.iter().any(|c| c.abs() > POSITION_LIMIT) {
        return Err(RecordError::Implausible { item, why: "position out of range" });
    }
    Ok(Vec3::from(p))
}

fn quat_from_euler(e: [f32; 3], item: u8) -> Result<Quat, RecordError> {
    if e.iter().any(|a| a.abs() > ANGLE_LIMIT) {
        return Err(RecordError::Implausible { item, why: "Euler angle out of range" });
    }
    // The fast form of `units::quat_from_euler_deg`, bit for bit.
    Ok(units::quat_from_euler_deg_fast(e[0], e[1], e[2]))
}

/// Appends the binary record of `rec` for `items`, positions in `units`; the header's
/// payload size is filled in.
pub fn encode_record(rec: &Record, items: &ItemList, units: LibertyUnits, out: &mut Vec<u8>) {
    Header {
        preamble: rec.preamble,
        station: rec.station,
        command: rec.command,
        error: rec.error,
        reserved: 0,
        size: items.payload_len() as u16,
    }
    .write(out);
    let put = |out: &mut Vec<u8>, vals: &[f32]| vals.iter().for_each(|v| out.extend_from_slice(&v.to_le_bytes()));
    let pos = rec.pose.pos / units.metres();
    let q = rec.pose.rot;
    for item in items.items() {
        match item {
            Item::Space => out.push(b' '),
            Item::CrLf => out.extend_from_slice(b"\r\n"),
            Item::Position | Item::PositionExt => put(out, &pos.to_array()),
            Item::Euler | Item::EulerExt => put(out, &units::euler_deg_from_quat(q)),
            Item::DirectionCosines => put(out, &direction_cosines(q)),
            Item::Quaternion => put(out, &[q.w, q.x, q.y, q.z]),
            Item::Timestamp => out.extend_from_slice(&rec.timestamp_ms.to_le_bytes()),
            Item::FrameCount => out.extend_from_slice(&rec.frame_count.to_le_bytes()),
            Item::Distortion => out.extend_from_slice(&rec.distortion.to_le_bytes()),
        }
    }
}

/// Which orientation item a decoder trusts most: the quaternion (exact, no gimbal
/// ambiguity), then direction cosines (exact), then Euler angles.
fn orientation_rank(item: Item) -> u8 {
    match item {
        Item::Quaternion => 3,
        Item::DirectionCosines => 2,
        Item::Euler | Item::EulerExt => 1,
        _ => 0,
    }
}

/// Collects a pose from the numeric items of one record (binary or ASCII): the first
/// position item, the best-ranked orientation item. Every item is checked, used or not.
struct PoseBuilder {
    pose: Pose,
    have_pos: bool,
    rot_rank: u8,
    metres: f32,
}

impl PoseBuilder {
    fn new(units: LibertyUnits) -> PoseBuilder {
        PoseBuilder { pose: Pose::IDENTITY, have_pos: false, rot_rank: 0, metres: units.metres() }
    }

    /// Adds a position or orientation item's values (`v[..item.size() / 4]`).
    fn add(&mut self, item: Item, v: &[f32; 9]) -> Result<(), RecordError> {
        match item {
            Item::Position | Item::PositionExt | Item::Euler | Item::EulerExt => {
                // The unused slots are zero, so they change no verdict.
                self.add3(item, [v[0], v[1], v[2]])
            }
            Item::Quaternion | Item::DirectionCosines => {
                let code = item.code();
                if v.iter().any(|x| !x.is_finite()) {
                    return Err(RecordError::NotFinite { item: code });
                }
                let q = match item {
                    Item::Quaternion => quat_from_wxyz([v[0], v[1], v[2], v[3]], code)?,
                    _ => quat_from_direction_cosines(v, code)?,
                };
                self.rotation(item, q);
                Ok(())
            }
            _ => Ok(()),
        }
    }

    /// [`PoseBuilder::add`] for the three-value items (position, Euler): the binary
    /// decoder's common case, without the nine-slot array.
    #[inline(always)]
    fn add3(&mut self, item: Item, v: [f32; 3]) -> Result<(), RecordError> {
        let code = item.code();
        if v.iter().any(|x| !x.is_finite()) {
            return Err(RecordError::NotFinite { item: code });
        }
        match item {
            Item::Position | Item::PositionExt => {
                let p = check_position(v, code)?;
                if !self.have_pos {
                    self.pose.pos = p * self.metres;
                    self.have_pos = true;
                }
            }
            Item::Euler | Item::EulerExt => {
                let q = quat_from_euler(v, code)?;
                self.rotation(item, q);
            }
            _ => {}
        }
        Ok(())
    }

    /// Keeps `q` if `item` outranks the orientation held so far.
    #[inline]
    fn rotation(&mut self, item: Item, q: Quat) {
        if orientation_rank(item) > self.rot_rank {
            self.pose.rot = q;
            self.rot_rank = orientation_rank(item);
        }
    }
}

/// Whether an item carries f32 values (position or orientation).
fn is_numeric(item: Item) -> bool {
    matches!(
        item,
        Item::Position | Item::PositionExt | Item::Euler | Item::EulerExt | Item::DirectionCosines | Item::Quaternion
    )
}

fn le_u32(b: &[u8]) -> u32 {
    u32::from_le_bytes([b[0], b[1], b[2], b[3]])
}

/// The `N` little-endian f32 at the start of `field` (which holds at least `4 × N` bytes).
#[inline(always)]
fn le_f32s<const N: usize>(field: &[u8]) -> [f32; N] {
    let mut out = [0.0; N];
    for (v, b) in out.iter_mut().zip(field.chunks_exact(4)) {
        *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    }
    out
}

/// Decodes one binary record (the first `items.record_len()` bytes of `bytes`).
///
/// The payload length comes from the output list, never from the header's size field;
/// that field is only a consistency check, and only when it is *sane* (1 to
/// [`MAX_PAYLOAD`]): a sane size that differs from the list's means the bytes are not the
/// record we think (misframed, or the device holds another list). A size of 0 or an
/// impossible one is ignored (firmware that does not fill it).
///
/// Position comes from the first of items 2 and 3; orientation from the best of items
/// 7, 6, 4/5 ([`Item::Quaternion`] first).
#[inline]
pub fn decode_record(bytes: &[u8], items: &ItemList, units: LibertyUnits) -> Result<Record, RecordError> {
    let need = items.record_len();
    if bytes.len() < need {
        return Err(RecordError::Short { need, got: bytes.len() });
    }
    if !is_record_start(&bytes[..4]) {
        return Err(RecordError::BadHeader);
    }
    let h = Header::parse(bytes).ok_or(RecordError::BadHeader)?;
    let expected = items.payload_len();
    if (1..=MAX_PAYLOAD).contains(&(h.size as usize)) && h.size as usize != expected {
        return Err(RecordError::SizeMismatch { field: h.size, expected });
    }
    if h.error != 0 && h.error != b' ' {
        return Err(RecordError::DeviceError(h.error));
    }
    let mut rec = Record {
        preamble: h.preamble,
        station: h.station,
        command: h.command,
        error: h.error,
        pose: Pose::IDENTITY,
        timestamp_ms: 0,
        frame_count: 0,
        distortion: 0,
    };
    let mut pose = PoseBuilder::new(units);
    let mut at = HEADER_LEN;
    for &item in items.items() {
        let field = &bytes[at..at + item.size()];
        at += item.size();
        let bad_separator = RecordError::BadSeparator { item: item.code() };
        match item {
            Item::Space if field != b" " => return Err(bad_separator),
            Item::CrLf if field != b"\r\n" => return Err(bad_separator),
            Item::Timestamp => rec.timestamp_ms = le_u32(field),
            Item::FrameCount => rec.frame_count = le_u32(field),
            Item::Distortion => rec.distortion = le_u32(field) as i32,
            Item::Position | Item::PositionExt | Item::Euler | Item::EulerExt => pose.add3(item, le_f32s(field))?,
            Item::Quaternion => {
                let [w, x, y, z] = le_f32s(field);
                pose.add(item, &[w, x, y, z, 0.0, 0.0, 0.0, 0.0, 0.0])?
            }
            Item::DirectionCosines => pose.add(item, &le_f32s(field))?,
            Item::Space | Item::CrLf => {}
        }
    }
    rec.pose = pose.pose;
    Ok(rec)
}

/// `Sx.xxxxxxESxx`: the extended-precision ASCII field (sign or space, mantissa, signed
/// two-digit exponent), preceded by a separating space.
fn write_ext(out: &mut Vec<u8>, v: f32) {
    let s = format!("{:.6E}", v);
    let (mant, exp) = s.split_once('E').unwrap_or((s.as_str(), "0"));
    let exp: i32 = exp.parse().unwrap_or(0);
    let sign = if mant.starts_with('-') { "" } else { " " };
    let esign = if exp < 0 { '-' } else { '+' };
    let _ = write!(out, " {sign}{mant}E{esign}{:02}", exp.abs());
}

/// Appends the ASCII record of `rec` (output format `F0`).
///
/// Layout: the station as two decimal digits (`01`–`16`), the command letter (`P`/`C`),
/// the error indicator (a space when there is none); then the items in list order, each
/// number preceded by one space: position and Euler `%8.3f` each, their extended forms
/// `Sx.xxxxxxESxx`, direction cosines (9, row-major) and quaternion (4) `%7.4f`,
/// timestamp, frame count and distortion as decimal integers; item 0 is one space, item 1
/// CR LF. Records of a list without item 1 run on without a line break, as on the device.
pub fn encode_ascii_record(rec: &Record, items: &ItemList, units: LibertyUnits, out: &mut Vec<u8>) {
    let err = if rec.error == 0 { b' ' } else { rec.error };
    let _ = write!(out, "{:02}", rec.station);
    out.extend_from_slice(&[rec.command, err]);
    let pos = rec.pose.pos / units.metres();
    let q = rec.pose.rot;
    let fixed = |out: &mut Vec<u8>, vals: &[f32], prec: usize| {
        vals.iter().for_each(|v| {
            let _ = write!(out, " {:w$.p$}", v, w = prec + 5, p = prec);
        })
    };
    for item in items.items() {
        match item {
            Item::Space => out.push(b' '),
            Item::CrLf => out.extend_from_slice(b"\r\n"),
            Item::Position => fixed(out, &pos.to_array(), 3),
            Item::Euler => fixed(out, &units::euler_deg_from_quat(q), 3),
            Item::PositionExt => pos.to_array().iter().for_each(|&v| write_ext(out, v)),
            Item::EulerExt => units::euler_deg_from_quat(q).iter().for_each(|&v| write_ext(out, v)),
            Item::DirectionCosines => fixed(out, &direction_cosines(q), 4),
            Item::Quaternion => fixed(out, &[q.w, q.x, q.y, q.z], 4),
            Item::Timestamp => {
                let _ = write!(out, " {}", rec.timestamp_ms);
            }
            Item::FrameCount => {
                let _ = write!(out, " {}", rec.frame_count);
            }
            Item::Distortion => {
                let _ = write!(out, " {}", rec.distortion);
            }
        }
    }
}

/// Decodes one ASCII record as [`encode_ascii_record`] writes it (`text` holds exactly one
/// record). Numbers are read as whitespace-separated tokens, so field widths do not matter;
/// the precision is that of the text. For tests and diagnostics: the daemon runs binary.
pub fn decode_ascii_record(text: &[u8], items: &ItemList, units: LibertyUnits) -> Result<Record, RecordError> {
    if !text.is_ascii() {
        return Err(RecordError::Ascii("not ASCII"));
    }
    let text = std::str::from_utf8(text).map_err(|_| RecordError::Ascii("not ASCII"))?;
    if text.len() < 4 {
        return Err(RecordError::Ascii("shorter than its header"));
    }
    let (head, body) = text.split_at(4);
    let hb = head.as_bytes();
    let station: u8 = head[..2].trim().parse().map_err(|_| RecordError::Ascii("station is not a number"))?;
    if !(1..=MAX_STATIONS).contains(&station) || !matches!(hb[2], CMD_CONTINUOUS | CMD_SINGLE) {
        return Err(RecordError::Ascii("bad station or command letter"));
    }
    if hb[3] != b' ' {
        return Err(RecordError::DeviceError(hb[3]));
    }
    let mut rec = Record::new(station, hb[2], Pose::IDENTITY);
    let mut tokens = body.split_ascii_whitespace();
    let mut next = || tokens.next().ok_or(RecordError::Ascii("too few numbers"));
    let mut pose = PoseBuilder::new(units);
    for &item in items.items() {
        let int_err = |_| RecordError::Ascii("not an integer");
        match item {
            Item::Timestamp => rec.timestamp_ms = next()?.parse().map_err(int_err)?,
            Item::FrameCount => rec.frame_count = next()?.parse().map_err(int_err)?,
            Item::Distortion => rec.distortion = next()?.parse().map_err(int_err)?,
            _ if is_numeric(item) => {
                let mut v = [0.0f32; 9];
                for slot in v.iter_mut().take(item.size() / 4) {
                    *slot = next()?.parse().map_err(|_| RecordError::Ascii("not a number"))?;
                }
                pose.add(item, &v)?;
            }
            _ => {}
        }
    }
    rec.pose = pose.pose;
    if next().is_ok() {
        return Err(RecordError::Ascii("more numbers than the output list has"));
    }
    Ok(rec)
}
