//! The emulated Polhemus Liberty: it parses the host's commands a byte at a time and
//! answers, byte for byte, what the device would (shared/specs/polhemus-liberty.md), using
//! the same codec as the daemon (`buyofu_tracker::tracker::liberty`).
//!
//! **Power-on (factory) state:** ASCII output (`F0`), inches, output list `O*,2,4,1` for
//! every station, hemisphere +X (`H*,1,0,0`), both filters at their factory setting, not
//! continuous. Stations 1..=N are detected and active.
//!
//! **Transmitter placement.** The device measures sensor positions relative to its
//! transmitter (the source), whose axes are those of the world (tracker axes, +Z down),
//! so orientations pass through unchanged. The source sits at
//! [`LibertyDeviceConfig::source`], by default where an installer puts it for the
//! hemisphere the host uses (station 1's, the factory +X until the host sets one):
//! [`source_position`] of it — for the daemon's `H*,0,0,1` hung 1.5 m above the centre of
//! the volume's working height, for +X 1.5 m behind it. A magnetic tracker cannot tell a position from its
//! mirror image through the source; it reports the one in the commanded hemisphere, so a
//! position p (relative to the source) with p · h < 0 is reported as −p
//! ([`measured_position`]).
//!
//! **Timing.** Device time is [`Sensors::time_us`]. The timestamp item is milliseconds since
//! power-on or the last `Q0`; the frame count is the number of measurements at `rate_hz`
//! since power-on: for `P` derived from the time (the nearest measurement), in continuous
//! mode counted from the measurement at `C`, one per streamed frame, so that simulator
//! jitter cannot make it skip or repeat. ^Y reboots: the device is deaf and silent for
//! [`LibertyDeviceConfig::reset`], then in its factory state with a fresh power-on time.
//!
//! Filters (`X`, `Y`) are accepted and remembered but change nothing: the emulated
//! measurements are exact.

use crate::device::{Device, Sensors};
use buyofu_tracker::frame::Pose;
use buyofu_tracker::tracker::liberty::{
    encode_ascii_record, encode_ascii_station_map, encode_record, encode_station_map, Command, CommandParser, Filter,
    ItemList, LibertyUnits, OutputFormat, Preamble, Record, StationMap, StationSel, StationSet, MAX_STATIONS, RATE_HZ,
};
use glam::Vec3;
use std::time::Duration;

/// The middle of the capture volume at working height: 1 m above the floor at the
/// volume's centre (world frame, +Z down).
pub const VOLUME_CENTRE: Vec3 = Vec3::new(0.0, 0.0, -1.0);
/// How far the source stands off from [`VOLUME_CENTRE`], against the hemisphere vector.
pub const SOURCE_STANDOFF: f32 = 1.5;
/// The hemisphere the default source placement suits: +Z (down), the source overhead.
pub const MOUNT_HEMISPHERE: [f32; 3] = [0.0, 0.0, 1.0];
/// The device's factory hemisphere, +X.
pub const FACTORY_HEMISPHERE: [f32; 3] = [1.0, 0.0, 0.0];

/// Where the transmitter goes (world metres, tracker axes, +Z down) so that the capture
/// volume lies in `hemisphere`: [`SOURCE_STANDOFF`] from [`VOLUME_CENTRE`] opposite the
/// hemisphere vector. `[0, 0, 1]` puts it 2.5 m above the floor, straight over the centre;
/// `[1, 0, 0]` 1.5 m behind the centre at 1 m height. A zero or non-finite vector counts
/// as +X.
pub fn source_position(hemisphere: [f32; 3]) -> Vec3 {
    let h = Vec3::from(hemisphere).try_normalize().unwrap_or(Vec3::X);
    VOLUME_CENTRE - SOURCE_STANDOFF * h
}

/// The position the device reports (metres, relative to the source at `source`) for a
/// sensor at `world`, with hemisphere vector `hemisphere`: mirrored through the source
/// when it lies in the other hemisphere.
pub fn measured_position(source: Vec3, hemisphere: Vec3, world: Vec3) -> Vec3 {
    let rel = world - source;
    if rel.dot(hemisphere) < 0.0 {
        -rel
    } else {
        rel
    }
}

/// How the emulated Liberty is built.
#[derive(Clone, Debug, PartialEq)]
pub struct LibertyDeviceConfig {
    /// Stations 1..=sensors are detected and active (at most 16).
    pub sensors: usize,
    /// Measurement rate, the continuous-output rate. Default 240 Hz.
    pub rate_hz: f32,
    /// How long ^Y keeps the device silent. Default 10 s (the simulator scales it).
    pub reset: Duration,
    /// The transmitter, world metres. `None` (default): mounted to suit the hemisphere
    /// in force for station 1, [`source_position`] of it — as an installer mounts the
    /// source for the hemisphere the host uses, the factory +X included —, so that the
    /// body never crosses into the other hemisphere.
    pub source: Option<Vec3>,
    /// Whether the firmware answers the station map query (^U0); older firmware stays
    /// silent. Default true.
    pub station_map: bool,
}

impl Default for LibertyDeviceConfig {
    fn default() -> Self {
        LibertyDeviceConfig {
            sensors: 15,
            rate_hz: RATE_HZ as f32,
            reset: Duration::from_secs(10),
            source: None,
            station_map: true,
        }
    }
}

/// What the host can change.
#[derive(Clone, Debug, PartialEq)]
struct State {
    format: OutputFormat,
    units: LibertyUnits,
    lists: [ItemList; MAX_STATIONS as usize],
    hemispheres: [Vec3; MAX_STATIONS as usize],
    continuous: bool,
    position_filter: Filter,
    attitude_filter: Filter,
}

impl State {
    fn factory() -> State {
        State {
            format: OutputFormat::Ascii,
            units: LibertyUnits::Inches,
            lists: [ItemList::FACTORY; MAX_STATIONS as usize],
            hemispheres: [Vec3::from(FACTORY_HEMISPHERE); MAX_STATIONS as usize],
            continuous: false,
            position_filter: Filter::FACTORY,
            attitude_filter: Filter::FACTORY,
        }
    }

    /// The indices (station − 1) a selector addresses.
    fn targets(sel: StationSel) -> std::ops::Range<usize> {
        match sel {
            StationSel::All => 0..MAX_STATIONS as usize,
            StationSel::One(s) => {
                let i = (s.clamp(1, MAX_STATIONS) - 1) as usize;
                i..i + 1
            }
        }
    }
}

/// The emulated Liberty.
#[derive(Clone, Debug)]
pub struct LibertyDevice {
    cfg: LibertyDeviceConfig,
    state: State,
    parser: CommandParser,
    /// Device time of power-on (or the end of the last reset): the frame count's origin.
    power_on_us: u64,
    /// Origin of the timestamp item (power-on or the last `Q0`).
    timestamp_epoch_us: u64,
    /// While device time is below this, a reset is in progress.
    busy_until_us: u64,
    /// The frame count of the next streamed frame.
    stream_count: u32,
    /// Who-am-I and station-map queries answered (where a replay's start-up ends).
    queries: u64,
}

impl LibertyDevice {
    /// A device just powered on (at device time 0).
    pub fn new(cfg: LibertyDeviceConfig) -> LibertyDevice {
        let mut cfg = cfg;
        cfg.sensors = cfg.sensors.min(MAX_STATIONS as usize);
        if !(cfg.rate_hz.is_finite() && cfg.rate_hz > 0.0) {
            cfg.rate_hz = RATE_HZ as f32;
        }
        LibertyDevice {
            cfg,
            state: State::factory(),
            parser: CommandParser::new(),
            power_on_us: 0,
            timestamp_epoch_us: 0,
            busy_until_us: 0,
            stream_count: 0,
            queries: 0,
        }
    }

    pub fn config(&self) -> &LibertyDeviceConfig {
        &self.cfg
    }

    pub fn output_format(&self) -> OutputFormat {
        self.state.format
    }

    pub fn units(&self) -> LibertyUnits {
        self.state.units
    }

    pub fn is_continuous(&self) -> bool {
        self.state.continuous
    }

    /// The output list of a station (1–16).
    pub fn station_items(&self, station: u8) -> Option<ItemList> {
        self.state.lists.get((station as usize).checked_sub(1)?).copied()
    }

    /// The hemisphere vector of a station (1–16), normalized.
    pub fn hemisphere(&self, station: u8) -> Option<Vec3> {
        self.state.hemispheres.get((station as usize).checked_sub(1)?).copied()
    }

    /// The position and attitude filters last set.
    pub fn filters(&self) -> (Filter, Filter) {
        (self.state.position_filter, self.state.attitude_filter)
    }

    /// Whether a ^Y reset is still in progress at device time `now_us`.
    pub fn is_resetting(&self, now_us: u64) -> bool {
        now_us < self.busy_until_us
    }

    /// The stations: 1..=sensors, all detected and active.
    pub fn station_map(&self) -> StationMap {
        let s = StationSet::first(self.cfg.sensors);
        StationMap { detected: s, active: s }
    }

    /// The who-am-I reply: lines starting with `0`, each ended by CR LF.
    pub fn who_am_i(&self) -> String {
        let model = if self.cfg.sensors <= 8 { 8 } else { 16 };
        format!(
            "0LIBERTY 240/{model} buyofu-sim {}\r\n  stations active: {}\r\n  measurement rate: {} Hz\r\n",
            env!("CARGO_PKG_VERSION"),
            self.station_map().active,
            self.cfg.rate_hz
        )
    }

    /// The nearest measurement's count at device time `now_us`.
    pub fn frame_count_at(&self, now_us: u64) -> u32 {
        let t = now_us.saturating_sub(self.power_on_us) as f64 / 1e6;
        (t * self.cfg.rate_hz as f64).round() as u64 as u32
    }

    /// Where the source stands now (world metres): the configured place, or mounted for
    /// station 1's hemisphere.
    pub fn source(&self) -> Vec3 {
        self.cfg.source.unwrap_or_else(|| source_position(self.state.hemispheres[0].to_array()))
    }

    /// One record per active station, from one measurement.
    fn emit_records(&mut self, command: u8, frame_count: u32, sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        let now = sensors.time_us();
        let timestamp_ms = (now.saturating_sub(self.timestamp_epoch_us) / 1000) as u32;
        let source = self.source();
        let poses = sensors.poses();
        for i in 0..self.cfg.sensors {
            let world = poses.get(i).copied().unwrap_or_default();
            let pos = measured_position(source, self.state.hemispheres[i], world.pos);
            let rec = Record {
                preamble: Preamble::Liberty,
                station: i as u8 + 1,
                command,
                error: 0,
                pose: Pose { pos, rot: world.rot },
                timestamp_ms,
                frame_count,
                distortion: 0,
            };
            match self.state.format {
                OutputFormat::Binary => encode_record(&rec, &self.state.lists[i], self.state.units, out),
                OutputFormat::Ascii => encode_ascii_record(&rec, &self.state.lists[i], self.state.units, out),
            }
        }
    }

    fn execute(&mut self, cmd: Command, sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        let now = sensors.time_us();
        match cmd {
            Command::Format(f) => self.state.format = f,
            Command::Continuous => {
                if !self.state.continuous {
                    self.stream_count = self.frame_count_at(now);
                }
                self.state.continuous = true;
            }
            Command::Single => {
                self.state.continuous = false;
                let count = self.frame_count_at(now);
                self.emit_records(b'P', count, sensors, out);
            }
            Command::Units(u) => self.state.units = u,
            Command::OutputList { station, items } => {
                State::targets(station).for_each(|i| self.state.lists[i] = items);
            }
            Command::Hemisphere { station, vector } => {
                // A zero vector names no hemisphere; the device keeps the one it has.
                if let Some(h) = Vec3::from(vector).try_normalize() {
                    State::targets(station).for_each(|i| self.state.hemispheres[i] = h);
                }
            }
            Command::PositionFilter(f) => self.state.position_filter = f,
            Command::AttitudeFilter(f) => self.state.attitude_filter = f,
            Command::ResetTimestamp => self.timestamp_epoch_us = now,
            Command::WhoAmI => {
                self.queries += 1;
                out.extend_from_slice(self.who_am_i().as_bytes())
            }
            Command::StationMap if !self.cfg.station_map => {}
            Command::StationMap => match self.state.format {
                OutputFormat::Binary => encode_station_map(&self.station_map(), out),
                OutputFormat::Ascii => encode_ascii_station_map(&self.station_map(), out),
            },
            Command::Reset => {
                let done = now.saturating_add(self.cfg.reset.as_micros() as u64);
                self.state = State::factory();
                self.parser.clear();
                self.busy_until_us = done;
                self.power_on_us = done;
                self.timestamp_epoch_us = done;
            }
        }
    }
}

impl Device for LibertyDevice {
    fn on_input(&mut self, bytes: &[u8], sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        for &b in bytes {
            // Resetting: deaf to everything, including what followed the ^Y.
            if self.is_resetting(sensors.time_us()) {
                return;
            }
            if let Some(cmd) = self.parser.push(b) {
                self.execute(cmd, sensors, out);
            }
        }
    }

    fn stream_period(&self) -> Option<Duration> {
        self.state.continuous.then(|| Duration::from_secs_f64(1.0 / self.cfg.rate_hz as f64))
    }

    fn emit_stream(&mut self, sensors: &mut dyn Sensors, out: &mut Vec<u8>) {
        if !self.state.continuous || self.is_resetting(sensors.time_us()) {
            return;
        }
        let count = self.stream_count;
        self.stream_count = self.stream_count.wrapping_add(1);
        self.emit_records(b'C', count, sensors, out);
    }

    fn power_on(&mut self) {
        self.state = State::factory();
        self.parser.clear();
        self.power_on_us = 0;
        self.timestamp_epoch_us = 0;
        self.busy_until_us = 0;
    }

    fn sensors(&self) -> usize {
        self.cfg.sensors
    }

    fn queries_answered(&self) -> u64 {
        self.queries
    }
}

#[cfg(test)]
mod tests;
