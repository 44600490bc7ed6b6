//! The emulated Ascension Flock of Birds: a master and its FBB units, answering every
//! command of the spec byte for byte, at any time (even while streaming), as the hardware
//! would.
//!
//! FBB addresses run 1..=units; the extended-range controller (if any) takes its own
//! address and has no receiver; the receivers take the others in ascending order, and
//! receiver `i` measures sensor `i` of the [`Sensors`]. Positions are reported relative to
//! the transmitter, placed by [`transmitter_position`] for the first receiver's hemisphere
//! (the transmitter's axes are the world's), mirrored through the transmitter when they
//! fall in the other half-space, and clamped at full scale.

use crate::device::{Device, Sensors};
use buyofu_tracker::frame::Pose;
use buyofu_tracker::tracker::flock::{
    measurement_rate_hz, measurement_rate_word, rotation_of_angle_words, rotation_of_sin_cos_words, status,
    AddressingMode, AutoConfig, Codec, Command, CommandParser, FlockStatus, Format, Hemisphere, ModelId, Param,
    PositionScaling, Reply, ReportRate, Setting, UnitStatus, FULL_SCALE_ERC_IN,
};
use glam::{Quat, Vec3};
use std::time::Duration;

/// The emulated flock's shape.
#[derive(Clone, Debug, PartialEq)]
pub struct FlockDeviceConfig {
    /// Receivers (sensors). Units are `sensors + 1` with an ERC; at most 30 units.
    pub sensors: usize,
    /// FBB address of a transmitter-only extended-range controller (default 1, as VRPN
    /// assumes; real flocks also had it at 2). `None`: a standard transmitter on the
    /// master (address 1).
    pub erc: Option<u8>,
    /// Measurement rate in Hz (parameter 7; default 100).
    pub rate_hz: f32,
}

impl Default for FlockDeviceConfig {
    fn default() -> Self {
        FlockDeviceConfig { sensors: 15, erc: Some(1), rate_hz: 100.0 }
    }
}

/// Where the device stands its transmitter for hemisphere `h`, in world metres (tracker
/// axes: +X forward, +Y right, +Z down; origin on the floor at the centre of the capture
/// volume), so that the volume lies in `h`: 1.8 m behind, in front of, left or right of
/// the centre at 1 m height for the horizontal hemispheres; on the ceiling (2.8 m up) for
/// lower; 0.2 m under the floor for upper.
pub fn transmitter_position(h: Hemisphere) -> Vec3 {
    match h {
        Hemisphere::Forward => Vec3::new(-1.8, 0.0, -1.0),
        Hemisphere::Aft => Vec3::new(1.8, 0.0, -1.0),
        Hemisphere::Right => Vec3::new(0.0, -1.8, -1.0),
        Hemisphere::Left => Vec3::new(0.0, 1.8, -1.0),
        Hemisphere::Lower => Vec3::new(0.0, 0.0, -2.8),
        Hemisphere::Upper => Vec3::new(0.0, 0.0, 0.2),
    }
}

/// Software revision the master reports (parameter 1).
pub const SOFTWARE_REVISION: (u8, u8) = (3, 71);
/// Crystal speed the units report (parameter 2), MHz.
pub const CRYSTAL_MHZ: u16 = 25;
/// The error code (parameter 10) this simulator sets when an auto-configuration asks
/// for no units or more units than the FBB has (the real codes are not in the spec).
pub const ERROR_AUTOCONFIG: u8 = 7;
/// Lowest and highest measurement rates the device accepts, Hz (a parameter 7 word holds
/// rates below 256 Hz).
const RATE_RANGE_HZ: (f32, f32) = (1.0, 255.0);

/// Parameter 6 (measurement rate count) for a rate: the simulator models the count as
/// crystal cycles / 8 per quarter measurement period, less a fixed 0.3 ms, the relation
/// the Bird's manual gives; the spec names the parameter without a formula.
pub fn rate_count(rate_hz: f32, crystal_mhz: u16) -> u16 {
    let quarter_ms = 1000.0 / rate_hz / 4.0 - 0.3;
    (quarter_ms * crystal_mhz as f32 * 1000.0 / 8.0).round().clamp(0.0, u16::MAX as f32) as u16
}

/// The rate of a parameter 6 count (inverse of [`rate_count`]).
pub fn rate_of_count(count: u16, crystal_mhz: u16) -> f32 {
    1000.0 / (4.0 * (count as f32 * 8.0 / (crystal_mhz.max(1) as f32 * 1000.0) + 0.3))
}

/// One FBB unit's settings.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Unit {
    receiver: bool,
    erc: bool,
    format: Format,
    button: bool,
    hemisphere: Hemisphere,
    scaling: PositionScaling,
    filter: u16,
    /// REFERENCE FRAME: orientations are reported relative to this rotation of the
    /// transmitter's axes (positions are not; that is parameter 17, not emulated).
    reference: Quat,
    /// ANGLE ALIGN: the sensor's mounting rotation, removed from its orientation.
    align: Quat,
}

impl Unit {
    fn power_on(receiver: bool, erc: bool) -> Unit {
        Unit {
            receiver,
            erc,
            format: Format::PositionAngles,
            button: false,
            hemisphere: Hemisphere::Forward,
            scaling: PositionScaling::In36,
            filter: 0,
            reference: Quat::IDENTITY,
            align: Quat::IDENTITY,
        }
    }
}

/// The emulated flock (see the module documentation).
#[derive(Clone, Debug)]
pub struct FlockDevice {
    config: FlockDeviceConfig,
    /// EXAMINE commands answered (where a replay's start-up dialogue ends).
    examined: u64,
    units: Vec<Unit>,
    receivers: Vec<u8>,
    erc: Option<u8>,
    addressing: AddressingMode,
    parser: CommandParser,
    group: bool,
    /// Streaming, and from which unit (standalone); group mode streams every receiver.
    streaming: Option<u8>,
    asleep: bool,
    report: ReportRate,
    rate_hz: f32,
    /// Units 1..=configured are running (auto-configuration).
    configured: u8,
    autoconfigured: bool,
    error: u8,
    /// Parameters whose EXAMINE gets no answer.
    unanswered: Vec<Param>,
}

/// The address the host talks to.
const MASTER: u8 = 1;

impl FlockDevice {
    /// A flock of `config.sensors` receivers and the optional ERC, powered on (see
    /// [`FlockDevice::power_on`]). A
    /// configuration beyond 30 units is cut to 30; an ERC address beyond the flock
    /// moves to its last address.
    pub fn new(config: FlockDeviceConfig) -> FlockDevice {
        let max_units = AddressingMode::Expanded.max_address() as usize;
        let sensors = config.sensors.min(max_units - config.erc.is_some() as usize);
        let n_units = (sensors + config.erc.is_some() as usize).max(1);
        let erc = config.erc.map(|a| a.clamp(1, n_units as u8));
        let units: Vec<Unit> = (1..=n_units as u8)
            .map(|a| {
                let is_erc = Some(a) == erc;
                Unit::power_on(!is_erc && sensors > 0, is_erc)
            })
            .collect();
        let receivers = (1..=n_units as u8).filter(|&a| units[a as usize - 1].receiver).collect();
        let addressing = AddressingMode::for_units(n_units).unwrap_or(AddressingMode::Expanded);
        let config = FlockDeviceConfig { sensors, erc, ..config };
        FlockDevice {
            rate_hz: config.rate_hz.clamp(RATE_RANGE_HZ.0, RATE_RANGE_HZ.1),
            examined: 0,
            config,
            units,
            receivers,
            erc,
            addressing,
            parser: CommandParser::new(),
            group: false,
            streaming: None,
            asleep: false,
            report: ReportRate::Every1,
            configured: n_units as u8,
            autoconfigured: false,
            error: 0,
            unanswered: Vec::new(),
        }
    }

    /// Back to the power-on state (what the RTS reset does): group mode off, not
    /// streaming, every unit at POSITION/ANGLES, forward hemisphere, 36 in, no button,
    /// all units running but not auto-configured.
    pub fn power_on(&mut self) {
        let unanswered = std::mem::take(&mut self.unanswered);
        *self = FlockDevice::new(self.config.clone());
        self.unanswered = unanswered;
    }

    /// Firmware that does not know these parameters: their EXAMINEs get no answer (as
    /// older masters do with the ones the protocol calls optional).
    pub fn without_params(mut self, unanswered: &[Param]) -> FlockDevice {
        self.unanswered = unanswered.to_vec();
        self
    }

    /// The configuration, as normalized by [`FlockDevice::new`].
    pub fn config(&self) -> &FlockDeviceConfig {
        &self.config
    }

    /// Receiver addresses, ascending (receiver `i` measures sensor `i`).
    pub fn receivers(&self) -> &[u8] {
        &self.receivers
    }

    /// The ERC's address, if any.
    pub fn erc(&self) -> Option<u8> {
        self.erc
    }

    /// Units on the FBB.
    pub fn units(&self) -> usize {
        self.units.len()
    }

    /// Addressing mode (normal up to 14 units, expanded up to 30).
    pub fn addressing_mode(&self) -> AddressingMode {
        self.addressing
    }

    /// Current measurement rate in Hz.
    pub fn rate_hz(&self) -> f32 {
        self.rate_hz
    }

    /// Whether group mode is on.
    pub fn group_mode(&self) -> bool {
        self.group
    }

    /// Position full scale in inches of unit `address`: 144 with an ERC in the flock,
    /// else 36 or 72 by its parameter 3.
    pub fn full_scale_in(&self, address: u8) -> f32 {
        match (self.erc, self.unit(address)) {
            (Some(_), _) => FULL_SCALE_ERC_IN,
            (None, Some(u)) => u.scaling.full_scale_in(),
            (None, None) => PositionScaling::In36.full_scale_in(),
        }
    }

    fn unit(&self, address: u8) -> Option<&Unit> {
        self.units.get((address as usize).wrapping_sub(1))
    }

    fn running(&self, address: u8) -> bool {
        !self.asleep && (1..=self.configured).contains(&address)
    }

    /// Applies `f` to the prefixed unit (none if there is no such unit), or to every unit.
    fn apply(&mut self, prefix: Option<u8>, f: impl FnMut(&mut Unit)) {
        match prefix {
            Some(a) => self.units.get_mut((a as usize).wrapping_sub(1)).into_iter().for_each(f),
            None => self.units.iter_mut().for_each(f),
        }
    }

    /// The pose a receiver reports for a world pose (see the module documentation).
    fn reported(&self, unit: &Unit, world: &Pose) -> Pose {
        let placement =
            self.receivers.first().and_then(|&a| self.unit(a)).map_or(Hemisphere::Forward, |u| u.hemisphere);
        let rel = world.pos - transmitter_position(placement);
        let pos = if unit.hemisphere.contains(rel) { rel } else { -rel };
        Pose { pos, rot: unit.reference.conjugate() * world.rot * unit.align.conjugate() }
    }

    /// Appends the records of one measurement: every running receiver in group mode,
    /// else the one unit asked (if it has a receiver and runs).
    fn measure(&self, target: u8, sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        let chosen = |a: u8| self.running(a) && (self.group || a == target);
        if !self.receivers.iter().any(|&a| chosen(a)) {
            return;
        }
        let poses = sensors.poses();
        for (i, &a) in self.receivers.iter().enumerate() {
            if !chosen(a) {
                continue;
            }
            let Some(unit) = self.unit(a) else { continue };
            let world = poses.get(i).copied().unwrap_or(Pose::IDENTITY);
            let codec = Codec::new(self.full_scale_in(a));
            let address = self.group.then_some(a);
            codec.encode_record(out, unit.format, &self.reported(unit, &world), address, unit.button.then_some(0));
        }
    }

    /// Parameter 0 in the bit layout the drivers decode: master, initialized (after
    /// auto-configuration), error, running, expanded addressing, sleeping, format code and
    /// streaming. Group mode has no bit there; it is parameter 35.
    fn bird_status(&self, address: u8, unit: &Unit) -> u16 {
        let mut w = (unit.format.status_code() << 1) & status::FORMAT_MASK;
        let flags = [
            (address == MASTER, status::MASTER),
            (self.autoconfigured, status::INITIALIZED),
            (self.error != 0, status::ERROR),
            (self.running(address), status::RUNNING),
            (self.addressing != AddressingMode::Normal, status::EXPANDED),
            (self.asleep, status::SLEEPING),
            (self.streaming.is_some(), status::STREAMING),
        ];
        for (on, bit) in flags {
            if on {
                w |= bit;
            }
        }
        w
    }

    fn flock_status(&self) -> FlockStatus {
        let mut st = FlockStatus::new(self.addressing);
        for (i, u) in self.units.iter().enumerate() {
            let a = i as u8 + 1;
            let mut bits = UnitStatus::ACCESSIBLE;
            if self.running(a) {
                bits |= UnitStatus::RUNNING;
            }
            if u.receiver {
                bits |= UnitStatus::RECEIVER;
            }
            if u.erc {
                bits |= UnitStatus::ERT | UnitStatus::TRANSMITTER;
            } else if self.erc.is_none() && a == MASTER {
                bits |= UnitStatus::TRANSMITTER;
            }
            st.set(a, UnitStatus(bits));
        }
        st
    }

    fn examine(&mut self, address: u8, param: Param) -> Option<Reply> {
        if self.unanswered.contains(&param) {
            return None;
        }
        let unit = *self.unit(address)?;
        Some(match param {
            Param::BirdStatus => Reply::BirdStatus(self.bird_status(address, &unit)),
            Param::SoftwareRevision => {
                Reply::SoftwareRevision { major: SOFTWARE_REVISION.0, minor: SOFTWARE_REVISION.1 }
            }
            Param::CrystalSpeed => Reply::CrystalSpeed(CRYSTAL_MHZ),
            Param::PositionScaling => Reply::PositionScaling(unit.scaling),
            Param::Filter => Reply::Filter(unit.filter),
            Param::MeasurementRateCount => Reply::MeasurementRateCount(rate_count(self.rate_hz, CRYSTAL_MHZ)),
            Param::MeasurementRate => Reply::MeasurementRate(measurement_rate_word(self.rate_hz)),
            // Reading the error code clears it, as on the device.
            Param::ErrorCode => Reply::ErrorCode(std::mem::take(&mut self.error)),
            Param::ModelId => Reply::ModelId(if unit.erc { ModelId::ERC } else { ModelId::FOB }),
            Param::ExpandedError => Reply::ExpandedError { code: self.error, address },
            Param::AddressingMode => Reply::AddressingMode(self.addressing),
            Param::FbbAddress => Reply::FbbAddress(address),
            Param::Hemisphere => Reply::Hemisphere(unit.hemisphere),
            Param::GroupMode => Reply::GroupMode(self.group),
            Param::FlockStatus => Reply::FlockStatus(self.flock_status()),
            Param::AutoConfig => Reply::AutoConfig(AutoConfig {
                mode: self.addressing,
                config_mode: 0,
                units: self.configured as u16,
                running: (1..=self.units.len() as u8).filter(|&a| self.running(a)).fold(0u128, |m, a| m | 1 << (a - 1)),
            }),
        })
    }

    fn set_rate(&mut self, hz: f32) {
        if hz.is_finite() && hz > 0.0 {
            self.rate_hz = hz.clamp(RATE_RANGE_HZ.0, RATE_RANGE_HZ.1);
        }
    }

    fn change(&mut self, prefix: Option<u8>, setting: Setting) {
        match setting {
            Setting::PositionScaling(s) => self.apply(prefix, |u| u.scaling = s),
            Setting::Filter(f) => self.apply(prefix, |u| u.filter = f),
            Setting::Hemisphere(h) => self.apply(prefix, |u| u.hemisphere = h),
            Setting::MeasurementRateCount(c) => self.set_rate(rate_of_count(c, CRYSTAL_MHZ)),
            Setting::MeasurementRate(w) => self.set_rate(measurement_rate_hz(w)),
            Setting::GroupMode(on) => self.group = on,
            Setting::AutoConfig(n) if (1..=self.units.len()).contains(&(n as usize)) => {
                // Auto-configuration (re)starts the flock: the first n units run.
                self.configured = n;
                self.autoconfigured = true;
                self.asleep = false;
                self.streaming = None;
            }
            Setting::AutoConfig(_) => self.error = ERROR_AUTOCONFIG,
        }
    }

    /// Carries out one command; appends any answer to `out`.
    fn execute(&mut self, prefix: Option<u8>, command: Command, sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        let target = prefix.unwrap_or(MASTER);
        match command {
            Command::Point => {
                self.streaming = None;
                self.measure(target, sensors, out);
            }
            Command::Stream => self.streaming = Some(target),
            Command::StopStream => self.streaming = None,
            Command::Run => self.asleep = false,
            Command::Sleep => self.asleep = true,
            Command::Hemisphere(h) => self.apply(prefix, |u| u.hemisphere = h),
            Command::ButtonMode(on) => self.apply(prefix, |u| u.button = on),
            Command::Format(f) => self.apply(prefix, |u| u.format = f),
            Command::Examine(p) => {
                self.examined += 1;
                if let Some(reply) = self.examine(target, p) {
                    reply.encode(out);
                }
            }
            Command::Change(s) => self.change(prefix, s),
            Command::ReportRate(r) => self.report = r,
            Command::Sync(_) | Command::NextTransmitter { .. } => {}
            Command::FbbReset => {
                for u in self.units.iter_mut().skip(1) {
                    *u = Unit::power_on(u.receiver, u.erc);
                }
                self.streaming = None;
            }
            Command::ReferenceFrame1(w) => {
                let q = rotation_of_sin_cos_words(w);
                self.apply(prefix, |u| u.reference = q)
            }
            Command::ReferenceFrame2(w) => {
                let q = rotation_of_angle_words(w);
                self.apply(prefix, |u| u.reference = q)
            }
            Command::AngleAlign1(w) => {
                let q = rotation_of_sin_cos_words(w);
                self.apply(prefix, |u| u.align = q)
            }
            Command::AngleAlign2(w) => {
                let q = rotation_of_angle_words(w);
                self.apply(prefix, |u| u.align = q)
            }
        }
    }
}

impl Device for FlockDevice {
    fn on_input(&mut self, bytes: &[u8], sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        for &b in bytes {
            if let Some((prefix, command)) = self.parser.push(b) {
                self.execute(prefix, command, sensors, out);
            }
        }
    }

    fn stream_period(&self) -> Option<Duration> {
        match self.streaming {
            Some(_) if !self.asleep => {
                Some(Duration::from_secs_f64(self.report.divisor() as f64 / self.rate_hz as f64))
            }
            _ => None,
        }
    }

    fn emit_stream(&mut self, sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        if let (Some(target), false) = (self.streaming, self.asleep) {
            self.measure(target, sensors, out);
        }
    }

    fn power_on(&mut self) {
        FlockDevice::power_on(self)
    }

    fn sensors(&self) -> usize {
        self.receivers.len()
    }

    fn queries_answered(&self) -> u64 {
        self.examined
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use buyofu_tracker::frame::Frame;
    use buyofu_tracker::tracker::flock::{FlockLexer, RecordLayout, FULL_SCALE_STANDARD_IN};
    use buyofu_tracker::tracker::Lexer;
    use buyofu_tracker::units::{quat_from_euler_deg, INCH};
    use proptest::prelude::*;

    use crate::testkit::{check_frame, fixed, rotation_angle, Fixed};

    fn send(dev: &mut FlockDevice, s: &mut Fixed, bytes: &[u8]) -> Vec<u8> {
        let mut out = Vec::new();
        dev.on_input(bytes, s, &mut out);
        out
    }

    fn cmd(c: Command, prefix: Option<u8>) -> Vec<u8> {
        c.to_bytes(prefix)
    }

    fn examine(dev: &mut FlockDevice, s: &mut Fixed, p: Param) -> Reply {
        let bytes = send(dev, s, &cmd(Command::Examine(p), None));
        Reply::decode(p, dev.addressing_mode(), &bytes).unwrap()
    }

    /// Auto-config, group mode, and `format` on every unit, as a host would.
    fn configure_group(dev: &mut FlockDevice, s: &mut Fixed, format: Format) {
        let mut bytes = cmd(Command::Change(Setting::AutoConfig(dev.units() as u8)), None);
        bytes.extend(cmd(Command::Change(Setting::GroupMode(true)), None));
        for a in 1..=dev.units() as u8 {
            bytes.extend(cmd(Command::Format(format), Some(a)));
        }
        assert!(send(dev, s, &bytes).is_empty(), "configuration commands answer nothing");
    }

    fn frames(lx: &mut FlockLexer, bytes: &[u8]) -> Vec<Frame> {
        bytes.iter().filter_map(|&b| lx.push(b)).collect()
    }

    #[test]
    fn group_round_trip_every_format_and_erc_placement() {
        for erc in [Some(1), Some(2), None] {
            for format in Format::ALL {
                let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 4, erc, rate_hz: 100.0 });
                let want_receivers: Vec<u8> = match erc {
                    Some(1) => vec![2, 3, 4, 5],
                    Some(2) => vec![1, 3, 4, 5],
                    _ => vec![1, 2, 3, 4],
                };
                assert_eq!(dev.receivers(), &want_receivers[..]);
                let mut s = fixed(4);
                configure_group(&mut dev, &mut s, format);
                let out = send(&mut dev, &mut s, b"B");
                let layout = RecordLayout { format, button: false, group: true };
                assert_eq!(out.len(), 4 * layout.len(), "{erc:?} {format:?}");
                let full_scale = if erc.is_some() { FULL_SCALE_ERC_IN } else { FULL_SCALE_STANDARD_IN };
                let mut lx = FlockLexer::new(layout, Codec::new(full_scale), dev.receivers()).unwrap();
                let f = frames(&mut lx, &out);
                assert_eq!(f.len(), 1);
                check_frame(&f[0], &s, format, full_scale);
                assert_eq!(lx.stats().discarded_bytes, 0);
                assert_eq!(s.measurements, 1, "one measurement per POINT");
            }
        }
    }

    #[test]
    fn standalone_bird_with_button_byte() {
        let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 1, erc: None, rate_hz: 100.0 });
        let mut s = fixed(1);
        let mut setup = cmd(Command::Format(Format::PositionQuaternion), None);
        setup.extend(cmd(Command::ButtonMode(true), None));
        assert!(send(&mut dev, &mut s, &setup).is_empty());
        let out = send(&mut dev, &mut s, b"B");
        let layout = RecordLayout { format: Format::PositionQuaternion, button: true, group: false };
        assert_eq!(out.len(), layout.len());
        assert_eq!(out[14], 0, "no button pressed");
        let mut lx = FlockLexer::new(layout, Codec::new(36.0), &[1]).unwrap();
        let f = frames(&mut lx, &out);
        check_frame(&f[0], &s, Format::PositionQuaternion, 36.0);
    }

    #[test]
    fn fifteen_receivers_need_expanded_addressing() {
        let mut dev = FlockDevice::new(FlockDeviceConfig::default());
        let mut s = fixed(15);
        assert_eq!(dev.units(), 16);
        assert_eq!(dev.addressing_mode(), AddressingMode::Expanded);
        assert_eq!(dev.receivers(), &(2..=16).collect::<Vec<u8>>()[..]);
        assert_eq!(examine(&mut dev, &mut s, Param::AddressingMode), Reply::AddressingMode(AddressingMode::Expanded));
        configure_group(&mut dev, &mut s, Format::PositionAngles);
        // Address 16 takes the expanded prefix 0xE0: give it a different format.
        assert_eq!(cmd(Command::Format(Format::Position), Some(16))[0], 0xE0);
        send(&mut dev, &mut s, &cmd(Command::Format(Format::Position), Some(16)));
        let out = send(&mut dev, &mut s, b"B");
        assert_eq!(out.len(), 14 * 13 + (6 + 1));
        let layout = RecordLayout { format: Format::PositionAngles, button: false, group: true };
        let mut lx = FlockLexer::new(layout, Codec::new(FULL_SCALE_ERC_IN), &(2..=15).collect::<Vec<u8>>()).unwrap();
        let f = frames(&mut lx, &out[..14 * 13]);
        assert_eq!(f.len(), 1);
        assert_eq!(f[0].valid_count(), 14);
        assert_eq!(out[out.len() - 1], 16, "last record is address 16's");
        match examine(&mut dev, &mut s, Param::FlockStatus) {
            Reply::FlockStatus(st) => {
                assert_eq!(st.receivers().collect::<Vec<_>>(), dev.receivers());
                assert_eq!(st.erc(), Some(1));
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn stream_period_follows_report_and_measurement_rate() {
        let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 2, erc: Some(1), rate_hz: 100.0 });
        let mut s = fixed(2);
        configure_group(&mut dev, &mut s, Format::PositionAngles);
        assert_eq!(dev.stream_period(), None);
        for (r, ms) in [(b'Q', 10), (b'R', 20), (b'S', 80), (b'T', 320)] {
            send(&mut dev, &mut s, &[r, b'@']);
            assert_eq!(dev.stream_period(), Some(Duration::from_millis(ms)), "{}", r as char);
        }
        send(&mut dev, &mut s, b"Q");
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::MeasurementRate(measurement_rate_word(50.0))), None));
        assert_eq!(dev.stream_period(), Some(Duration::from_millis(20)));
        assert_eq!(examine(&mut dev, &mut s, Param::MeasurementRate), Reply::MeasurementRate(50 * 256));
        // A count sets the rate too, and reads back consistently.
        let count = rate_count(80.0, CRYSTAL_MHZ);
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::MeasurementRateCount(count)), None));
        assert!((dev.rate_hz() - 80.0).abs() < 0.05);
        assert_eq!(examine(&mut dev, &mut s, Param::MeasurementRateCount), Reply::MeasurementRateCount(count));

        let mut out = Vec::new();
        dev.emit_stream(&mut s, &mut out);
        assert_eq!(out.len(), 2 * 13);
        send(&mut dev, &mut s, b"?");
        assert_eq!(dev.stream_period(), None);
        send(&mut dev, &mut s, b"@");
        let point = send(&mut dev, &mut s, b"B");
        assert_eq!(point.len(), 2 * 13, "POINT answers and stops the stream");
        assert_eq!(dev.stream_period(), None);
        send(&mut dev, &mut s, b"@G");
        assert_eq!(dev.stream_period(), None, "asleep: no records");
        send(&mut dev, &mut s, b"F");
        assert!(dev.stream_period().is_some());
    }

    #[test]
    fn commands_while_streaming_are_obeyed() {
        let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 1, erc: Some(1), rate_hz: 100.0 });
        let mut s = fixed(1);
        configure_group(&mut dev, &mut s, Format::PositionAngles);
        send(&mut dev, &mut s, b"@");
        assert!(send(&mut dev, &mut s, &cmd(Command::Hemisphere(Hemisphere::Lower), Some(2))).is_empty());
        assert_eq!(dev.unit(2).map(|u| u.hemisphere), Some(Hemisphere::Lower));
        assert!(dev.stream_period().is_some(), "still streaming");
    }

    #[test]
    fn examine_replies() {
        let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 3, erc: Some(2), rate_hz: 100.0 });
        let mut s = fixed(3);
        // Before auto-configuration: master, running, not initialized, POSITION/ANGLES.
        let before = match examine(&mut dev, &mut s, Param::BirdStatus) {
            Reply::BirdStatus(w) => w,
            r => panic!("{r:?}"),
        };
        assert_eq!(before & status::MASTER, status::MASTER);
        assert_eq!(before & status::INITIALIZED, 0);
        assert_eq!(before & status::FORMAT_MASK, Format::PositionAngles.status_code() << 1);
        configure_group(&mut dev, &mut s, Format::Quaternion);
        send(&mut dev, &mut s, b"@");
        let w = match examine(&mut dev, &mut s, Param::BirdStatus) {
            Reply::BirdStatus(w) => w,
            r => panic!("{r:?}"),
        };
        assert_eq!(w & (status::INITIALIZED | status::RUNNING | status::STREAMING), 0x5001);
        assert_eq!(w & status::FORMAT_MASK, Format::Quaternion.status_code() << 1);
        assert_eq!(w & status::EXPANDED, 0);
        send(&mut dev, &mut s, b"B");
        send(&mut dev, &mut s, b"G");
        let asleep = match examine(&mut dev, &mut s, Param::BirdStatus) {
            Reply::BirdStatus(w) => w,
            r => panic!("{r:?}"),
        };
        assert_eq!(asleep & (status::SLEEPING | status::RUNNING | status::STREAMING), status::SLEEPING);
        send(&mut dev, &mut s, b"F");

        let st = match examine(&mut dev, &mut s, Param::FlockStatus) {
            Reply::FlockStatus(st) => st,
            r => panic!("{r:?}"),
        };
        assert_eq!(st.get(1), UnitStatus(0x80 | 0x40 | 0x20));
        assert_eq!(st.get(2), UnitStatus(0x80 | 0x40 | 0x10 | 0x01));
        assert_eq!(st.get(4), UnitStatus(0xE0));
        assert_eq!(st.get(5), UnitStatus(0));
        let simple = [
            (Param::SoftwareRevision, Reply::SoftwareRevision { major: 3, minor: 71 }),
            (Param::CrystalSpeed, Reply::CrystalSpeed(25)),
            (Param::PositionScaling, Reply::PositionScaling(PositionScaling::In36)),
            (Param::Filter, Reply::Filter(0)),
            (Param::MeasurementRate, Reply::MeasurementRate(25600)),
            (Param::ErrorCode, Reply::ErrorCode(0)),
            (Param::ModelId, Reply::ModelId(ModelId::FOB)),
            (Param::ExpandedError, Reply::ExpandedError { code: 0, address: 1 }),
            (Param::AddressingMode, Reply::AddressingMode(AddressingMode::Normal)),
            (Param::FbbAddress, Reply::FbbAddress(1)),
            (Param::Hemisphere, Reply::Hemisphere(Hemisphere::Forward)),
            (Param::GroupMode, Reply::GroupMode(true)),
            (
                Param::AutoConfig,
                Reply::AutoConfig(AutoConfig {
                    mode: AddressingMode::Normal,
                    config_mode: 0,
                    units: 4,
                    running: 0b1111,
                }),
            ),
        ];
        for (p, want) in simple {
            assert_eq!(examine(&mut dev, &mut s, p), want, "{p:?}");
        }
        // Prefixed examines answer for that unit.
        let erc_id = send(&mut dev, &mut s, &cmd(Command::Examine(Param::ModelId), Some(2)));
        assert_eq!(erc_id, ModelId::ERC.0);
        let addr = send(&mut dev, &mut s, &cmd(Command::Examine(Param::FbbAddress), Some(3)));
        assert_eq!(addr, [3]);
        assert!(send(&mut dev, &mut s, &cmd(Command::Examine(Param::FbbAddress), Some(9))).is_empty(), "no unit 9");
        assert_eq!(s.measurements, 1, "examines take no measurement");
    }

    #[test]
    fn changes_take_effect() {
        let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 2, erc: None, rate_hz: 100.0 });
        let mut s = fixed(2);
        configure_group(&mut dev, &mut s, Format::Position);
        assert_eq!(dev.full_scale_in(1), 36.0);
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::PositionScaling(PositionScaling::In72)), None));
        assert_eq!(dev.full_scale_in(1), 72.0);
        assert_eq!(examine(&mut dev, &mut s, Param::PositionScaling), Reply::PositionScaling(PositionScaling::In72));
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::Filter(3)), Some(2)));
        assert_eq!(send(&mut dev, &mut s, &cmd(Command::Examine(Param::Filter), Some(2))), [3, 0]);
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::Hemisphere(Hemisphere::Aft)), Some(1)));
        assert_eq!(examine(&mut dev, &mut s, Param::Hemisphere), Reply::Hemisphere(Hemisphere::Aft));
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::GroupMode(false)), None));
        assert!(!dev.group_mode());
        // Auto-configuring fewer units: the rest stop.
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::GroupMode(true)), None));
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::AutoConfig(1)), None));
        assert_eq!(send(&mut dev, &mut s, b"B").len(), 7, "only unit 1 runs");
        // An impossible auto-configuration is refused with an error code, read once.
        send(&mut dev, &mut s, &cmd(Command::Change(Setting::AutoConfig(9)), None));
        assert_eq!(examine(&mut dev, &mut s, Param::ErrorCode), Reply::ErrorCode(ERROR_AUTOCONFIG));
        assert_eq!(examine(&mut dev, &mut s, Param::ErrorCode), Reply::ErrorCode(0));
        // FBB RESET returns the slaves to power-on settings.
        send(&mut dev, &mut s, b"/");
        assert_eq!(dev.unit(2).map(|u| u.format), Some(Format::PositionAngles));
        assert_eq!(dev.unit(1).map(|u| u.format), Some(Format::Position));
        // Power-on (the RTS reset) forgets everything the host set.
        dev.power_on();
        assert!(!dev.group_mode());
        assert_eq!(dev.unit(1).map(|u| u.format), Some(Format::PositionAngles));
        assert_eq!(dev.full_scale_in(1), 36.0);
    }

    #[test]
    fn hemisphere_mirror_and_clamp() {
        let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 1, erc: None, rate_hz: 100.0 });
        // Behind a forward transmitter: reported mirrored through it.
        let behind =
            Pose { pos: transmitter_position(Hemisphere::Forward) + Vec3::new(-0.3, 0.1, 0.2), rot: Quat::IDENTITY };
        let mut s = Fixed { poses: vec![behind], measurements: 0 };
        send(&mut dev, &mut s, b"V");
        let out = send(&mut dev, &mut s, b"B");
        let layout = RecordLayout { format: Format::Position, button: false, group: false };
        let mut lx = FlockLexer::new(layout, Codec::new(36.0), &[1]).unwrap();
        let got = frames(&mut lx, &out)[0].samples()[0];
        assert!((got.pose.pos - Vec3::new(0.3, -0.1, -0.2)).length() < 0.002, "{:?}", got.pose.pos);
        assert!(!got.saturated);
        // Lower hemisphere: the transmitter is on the ceiling, a foot on the floor is
        // 2.8 m below it: beyond 36 in, so clamped and saturated.
        send(&mut dev, &mut s, &cmd(Command::Hemisphere(Hemisphere::Lower), None));
        s.poses[0].pos = Vec3::new(0.1, 0.0, 0.0);
        let out = send(&mut dev, &mut s, b"B");
        let got = frames(&mut lx, &out)[0].samples()[0];
        assert!(got.saturated);
        assert!((got.pose.pos.z / INCH - 36.0).abs() < 0.01, "clamped at full scale: {:?}", got.pose.pos / INCH);
        assert_eq!(lx.stats().saturated_samples, 1);
    }

    #[test]
    fn reference_frame_and_angle_align_rotate_orientation() {
        let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 1, erc: Some(1), rate_hz: 100.0 });
        let rot = quat_from_euler_deg(40.0, 10.0, -20.0);
        let mut s = Fixed { poses: vec![Pose { pos: Vec3::ZERO, rot }], measurements: 0 };
        configure_group(&mut dev, &mut s, Format::Angles);
        // Aligning to the sensor's own angles makes it read zero.
        send(
            &mut dev,
            &mut s,
            &cmd(Command::AngleAlign2(buyofu_tracker::tracker::flock::angle_words(40.0, 10.0, -20.0)), Some(2)),
        );
        let layout = RecordLayout { format: Format::Angles, button: false, group: true };
        let mut lx = FlockLexer::new(layout, Codec::new(144.0), &[2]).unwrap();
        let got = frames(&mut lx, &send(&mut dev, &mut s, b"B"))[0].samples()[0];
        assert!(rotation_angle(got.pose.rot, Quat::IDENTITY) < 2e-3);
        // A reference frame turned like the sensor makes it read zero as well.
        send(
            &mut dev,
            &mut s,
            &cmd(Command::AngleAlign1(buyofu_tracker::tracker::flock::sin_cos_words(0.0, 0.0, 0.0)), None),
        );
        send(
            &mut dev,
            &mut s,
            &cmd(Command::ReferenceFrame1(buyofu_tracker::tracker::flock::sin_cos_words(40.0, 10.0, -20.0)), None),
        );
        let got = frames(&mut lx, &send(&mut dev, &mut s, b"B"))[0].samples()[0];
        assert!(rotation_angle(got.pose.rot, Quat::IDENTITY) < 2e-3);
    }

    proptest! {
        #[test]
        fn any_host_bytes_are_survived(bytes in proptest::collection::vec(any::<u8>(), 0..1024)) {
            let mut dev = FlockDevice::new(FlockDeviceConfig { sensors: 3, erc: Some(2), rate_hz: 100.0 });
            let mut s = fixed(3);
            let mut out = Vec::new();
            for chunk in bytes.chunks(7) {
                dev.on_input(chunk, &mut s, &mut out);
                if dev.stream_period().is_some() {
                    dev.emit_stream(&mut s, &mut out);
                }
            }
            prop_assert!(dev.stream_period().is_none_or(|p| p >= Duration::from_millis(3)));
        }
    }
}
