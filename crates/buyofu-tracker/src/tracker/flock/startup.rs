//! The host's start-up dialogue, the session it yields, and shutdown.
//!
//! The order is VRPN's, which real flocks are known to accept, with three additions: the
//! button mode goes to every bird with its format and hemisphere (it changes the record
//! length, so it is not left to whatever state the device was in); a super-expanded flock
//! (learned from parameter 19) gets its per-bird commands again with `0xA0, addr` prefixes,
//! since the one-byte prefixes sent before are not its form; and the software revision is
//! read with the other optional parameters (crystal, measurement rate, model id).

use super::codec::{Codec, QuatConvention, RecordLayout, ScaleDivisor, FULL_SCALE_ERC_IN};
use super::command::{
    encode_prefix, measurement_rate_hz, AddressingMode, Command, Hemisphere, Param, ReportRate, Setting,
};
use super::lexer::FlockLexer;
use super::reply::Reply;
use super::Format;
use crate::frame::MAX_SENSORS;
use crate::tracker::budget::Budget;
use crate::tracker::wire::Wire;
use crate::tracker::{Lexer, Mode, TrackerError, Waits};
use serde::{Deserialize, Serialize};

/// What the host asks of the flock.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct FlockSetup {
    /// Output format. Default POSITION/QUATERNION (15 bytes a bird in group mode, 59% of
    /// 115200 baud for 15 birds at 30 fps): a unit quaternion carries one number more than
    /// a rotation needs, so the decoder refuses an orientation corrupted on the line (the
    /// Flock has no checksum), which three angles cannot show. POSITION/ANGLES (13 bytes)
    /// is the compact record; POSITION/MATRIX (25 bytes, 98% of the link) has more
    /// redundancy but no room left on the line.
    pub format: Format,
    /// Hemisphere (default forward: the transmitter stands behind the capture volume
    /// and the actor stays in front of it, as the simulator places it; a ceiling-mounted
    /// transmitter would want lower).
    pub hemisphere: Hemisphere,
    /// Group mode: all birds' records, each with its address, through the master (default
    /// on). Off means one standalone bird, whose records carry no address.
    pub group: bool,
    /// Units to auto-configure, every unit on the FBB counted; 0 (default) derives it as
    /// the expected receivers plus one if `erc`.
    pub units: u8,
    /// Whether the flock has a transmitter-only extended-range controller (default on,
    /// as the 15-sensor rig needs one). Only used to derive `units`; the ERC's address
    /// comes from the flock status.
    pub erc: bool,
    /// Button mode: a button byte after each record.
    pub button: bool,
    /// Poll (`B` per frame, the default) or stream (`@`).
    pub mode: Mode,
    /// Report rate while streaming.
    pub report: ReportRate,
    /// Scaling divisor (32768 unless the site's device is known to differ).
    pub scale_divisor: ScaleDivisor,
    /// Quaternion / matrix convention (see [`QuatConvention`]).
    pub quat_convention: QuatConvention,
}

impl Default for FlockSetup {
    fn default() -> Self {
        FlockSetup {
            format: Format::PositionQuaternion,
            hemisphere: Hemisphere::Forward,
            group: true,
            units: 0,
            erc: true,
            button: false,
            mode: Mode::Poll,
            report: ReportRate::Every1,
            scale_divisor: ScaleDivisor::D32768,
            quat_convention: QuatConvention::Inverse,
        }
    }
}

impl FlockSetup {
    /// The auto-configuration count for `expected_receivers`.
    pub fn units_for(&self, expected_receivers: usize) -> usize {
        match self.units {
            0 => expected_receivers + self.erc as usize,
            n => n as usize,
        }
    }

    /// The record layout this setup asks for.
    pub fn layout(&self) -> RecordLayout {
        RecordLayout { format: self.format, button: self.button, group: self.group }
    }

    fn codec(&self, full_scale_in: f32) -> Codec {
        Codec { full_scale_in, divisor: self.scale_divisor, convention: self.quat_convention }
    }
}

/// What start-up learned: everything the link needs to cut frames and check the budget.
#[derive(Clone, Debug, PartialEq)]
pub struct FlockSession {
    layout: RecordLayout,
    codec: Codec,
    receivers: Vec<u8>,
    erc: Option<u8>,
    addressing: AddressingMode,
    measurement_rate_hz: f32,
    model_id: String,
    software_revision: (u8, u8),
    crystal_mhz: u16,
    mode: Mode,
    report: ReportRate,
    hemisphere: Hemisphere,
    /// What start-up assumed because the device did not say (optional EXAMINEs unanswered).
    assumed: Vec<String>,
}

impl FlockSession {
    /// A session without a dialogue (replaying a raw log, tests): the receivers and full
    /// scale are taken as given; the rate is the device's nominal 100 Hz.
    pub fn assumed(setup: &FlockSetup, receivers: &[u8], full_scale_in: f32) -> Result<FlockSession, TrackerError> {
        FlockLexer::new(setup.layout(), setup.codec(full_scale_in), receivers)?;
        let addressing = AddressingMode::for_units(receivers.iter().copied().max().unwrap_or(1) as usize)
            .unwrap_or(AddressingMode::SuperExpanded);
        Ok(FlockSession {
            layout: setup.layout(),
            codec: setup.codec(full_scale_in),
            receivers: receivers.to_vec(),
            erc: None,
            addressing,
            measurement_rate_hz: 100.0,
            model_id: String::new(),
            software_revision: (0, 0),
            crystal_mhz: 0,
            mode: setup.mode,
            report: setup.report,
            hemisphere: setup.hemisphere,
            assumed: Vec::new(),
        })
    }

    /// What start-up assumed for parameters the device did not answer (empty when it
    /// answered every one).
    pub fn assumptions(&self) -> &[String] {
        &self.assumed
    }

    /// A lexer for this session's records.
    pub fn lexer(&self) -> FlockLexer {
        FlockLexer::build(self.layout, self.codec, &self.receivers)
    }

    /// Bytes one frame takes on the wire: one record per receiver.
    pub fn bytes_per_frame(&self) -> usize {
        self.receivers.len() * self.layout.len()
    }

    /// Frames per second that cross the wire: the poll rate when polling, else the
    /// measurement rate divided by the report rate.
    pub fn wire_fps(&self, poll_fps: f64) -> f64 {
        match self.mode {
            Mode::Poll => poll_fps,
            Mode::Stream => self.measurement_rate_hz as f64 / self.report.divisor() as f64,
        }
    }

    /// The link budget at `baud` for this session.
    pub fn budget(&self, poll_fps: f64, baud: u32) -> Budget {
        Budget { bytes_per_frame: self.bytes_per_frame(), wire_fps: self.wire_fps(poll_fps), baud }
    }

    /// What to send once per frame when polling: `B` (group mode: every bird answers).
    pub fn poll_bytes() -> &'static [u8] {
        b"B"
    }

    /// What starts streaming: the report rate byte, then `@`.
    pub fn stream_start_bytes(&self) -> Vec<u8> {
        vec![self.report.byte(), b'@']
    }

    /// Record layout.
    pub fn layout(&self) -> RecordLayout {
        self.layout
    }

    /// Codec (full scale, divisor, convention).
    pub fn codec(&self) -> Codec {
        self.codec
    }

    /// Receiver addresses in sensor order.
    pub fn receivers(&self) -> &[u8] {
        &self.receivers
    }

    /// Address of the extended-range controller, if the flock has one.
    pub fn erc(&self) -> Option<u8> {
        self.erc
    }

    /// FBB addressing mode.
    pub fn addressing(&self) -> AddressingMode {
        self.addressing
    }

    /// Position full scale in inches.
    pub fn full_scale_in(&self) -> f32 {
        self.codec.full_scale_in
    }

    /// Device measurement rate in Hz (parameter 7).
    pub fn measurement_rate_hz(&self) -> f32 {
        self.measurement_rate_hz
    }

    /// Model id of the master (parameter 15).
    pub fn model_id(&self) -> &str {
        &self.model_id
    }

    /// Master's software revision (major, minor).
    pub fn software_revision(&self) -> (u8, u8) {
        self.software_revision
    }

    /// Master's crystal speed in MHz.
    pub fn crystal_mhz(&self) -> u16 {
        self.crystal_mhz
    }

    /// Poll or stream.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Report rate while streaming.
    pub fn report(&self) -> ReportRate {
        self.report
    }
}

/// Sends `bytes`, then pauses the inter-command wait.
async fn send<W: Wire>(port: &mut W, bytes: &[u8], waits: &Waits) -> Result<(), TrackerError> {
    port.send(bytes).await?;
    if !waits.command.is_zero() {
        port.sleep(waits.command).await;
    }
    Ok(())
}

/// EXAMINE VALUE of `param` on the master; reads and decodes exactly its reply.
async fn examine<W: Wire>(
    port: &mut W,
    param: Param,
    mode: AddressingMode,
    waits: &Waits,
) -> Result<Reply, TrackerError> {
    let what = format!("EXAMINE {:#04x} ({param:?})", param.number());
    port.send(&Command::Examine(param).to_bytes(None)).await?;
    let bytes = port.read_exact(param.reply_len(mode), waits.reply_timeout, &what).await?;
    Reply::decode(param, mode, &bytes)
        .map_err(|e| TrackerError::BadReply { what, detail: format!("{e} ({bytes:02x?})") })
}

fn unexpected(param: Param, reply: Reply) -> TrackerError {
    TrackerError::BadReply { what: format!("EXAMINE {param:?}"), detail: format!("decoded as {reply:?}") }
}

/// Format, hemisphere and button mode for every unit 1..=units (prefixed in `mode`'s
/// form), or for the one standalone bird (unprefixed).
async fn per_bird<W: Wire>(
    port: &mut W,
    setup: &FlockSetup,
    units: usize,
    mode: AddressingMode,
    waits: &Waits,
) -> Result<(), TrackerError> {
    let commands =
        [Command::Format(setup.format), Command::Hemisphere(setup.hemisphere), Command::ButtonMode(setup.button)];
    let targets: Vec<Option<u8>> = if setup.group { (1..=units as u8).map(Some).collect() } else { vec![None] };
    for target in targets {
        for c in commands {
            let mut bytes = Vec::with_capacity(4);
            if let Some(address) = target {
                encode_prefix(address, mode, &mut bytes);
            }
            c.encode(None, &mut bytes);
            send(port, &bytes, waits).await?;
        }
    }
    Ok(())
}

/// Brings the flock from power-on (or any state) to polling or streaming readiness and
/// learns its shape. The caller then sends [`FlockSession::poll_bytes`] per frame, or
/// [`FlockSession::stream_start_bytes`] once.
pub async fn startup<W: Wire>(
    port: &mut W,
    setup: &FlockSetup,
    expected_receivers: usize,
    waits: &Waits,
) -> Result<FlockSession, TrackerError> {
    if expected_receivers == 0 || expected_receivers > MAX_SENSORS {
        return Err(TrackerError::Config(format!(
            "flock: {expected_receivers} receivers; 1 to {MAX_SENSORS} supported"
        )));
    }
    if !setup.group && expected_receivers != 1 {
        return Err(TrackerError::Config(format!(
            "flock: {expected_receivers} receivers need group mode (a standalone bird's records carry no address)"
        )));
    }
    let units = setup.units_for(expected_receivers);
    if setup.group && !(expected_receivers..=126).contains(&units) {
        return Err(TrackerError::Config(format!(
            "flock: auto-configuring {units} units cannot give {expected_receivers} receivers (1 to 126 units)"
        )));
    }

    port.pulse_rts(waits.reset_hold, waits.reset_settle).await;
    send(port, &Command::Point.to_bytes(None), waits).await?;
    port.drain(waits.flush_quiet).await?;
    if setup.group {
        send(port, &Command::Change(Setting::AutoConfig(units as u8)).to_bytes(None), waits).await?;
        port.sleep(waits.autoconfig).await;
    }
    send(port, &Command::Change(Setting::GroupMode(setup.group)).to_bytes(None), waits).await?;
    per_bird(port, setup, units, AddressingMode::Normal, waits).await?;
    port.drain(waits.flush_quiet).await?;

    let addressing = match examine(port, Param::AddressingMode, AddressingMode::Normal, waits).await? {
        Reply::AddressingMode(m) => m,
        r => return Err(unexpected(Param::AddressingMode, r)),
    };
    if setup.group && addressing == AddressingMode::SuperExpanded {
        per_bird(port, setup, units, addressing, waits).await?;
        port.drain(waits.flush_quiet).await?;
    }

    let (receivers, erc) = if setup.group {
        let status = match examine(port, Param::FlockStatus, addressing, waits).await? {
            Reply::FlockStatus(s) => s,
            r => return Err(unexpected(Param::FlockStatus, r)),
        };
        let receivers: Vec<u8> = status.receivers().collect();
        if receivers.len() != expected_receivers {
            return Err(TrackerError::BadReply {
                what: "flock system status (EXAMINE 0x24)".into(),
                detail: format!(
                    "{} running receivers at addresses {receivers:?}, expected {expected_receivers} \
                     (auto-configured {units} units; unit status bytes {status:?})",
                    receivers.len()
                ),
            });
        }
        (receivers, status.erc())
    } else {
        match examine(port, Param::FbbAddress, addressing, waits).await? {
            Reply::FbbAddress(a) if (1..=126).contains(&a) => (vec![a], None),
            r => return Err(unexpected(Param::FbbAddress, r)),
        }
    };

    let full_scale_in = match examine(port, Param::PositionScaling, addressing, waits).await? {
        Reply::PositionScaling(_) if erc.is_some() => FULL_SCALE_ERC_IN,
        Reply::PositionScaling(s) => s.full_scale_in(),
        r => return Err(unexpected(Param::PositionScaling, r)),
    };
    let mut assumed = Vec::new();
    let software_revision = match optional(port, Param::SoftwareRevision, addressing, waits, &mut assumed).await? {
        Some(Reply::SoftwareRevision { major, minor }) => (major, minor),
        None => (0, 0),
        Some(r) => return Err(unexpected(Param::SoftwareRevision, r)),
    };
    let crystal_mhz = match optional(port, Param::CrystalSpeed, addressing, waits, &mut assumed).await? {
        Some(Reply::CrystalSpeed(c)) => c,
        None => 0,
        Some(r) => return Err(unexpected(Param::CrystalSpeed, r)),
    };
    let measurement_rate_hz = match optional(port, Param::MeasurementRate, addressing, waits, &mut assumed).await? {
        Some(Reply::MeasurementRate(w)) if w > 0 => measurement_rate_hz(w),
        None => {
            assumed.push(format!("measurement rate {} Hz (the factory default)", super::DEFAULT_MEASUREMENT_RATE_HZ));
            super::DEFAULT_MEASUREMENT_RATE_HZ
        }
        Some(r) => return Err(unexpected(Param::MeasurementRate, r)),
    };
    let model_id = match optional(port, Param::ModelId, addressing, waits, &mut assumed).await? {
        Some(Reply::ModelId(id)) => id.text(),
        None => String::new(),
        Some(r) => return Err(unexpected(Param::ModelId, r)),
    };

    tracing::info!(
        port = port.path(),
        receivers = ?receivers,
        erc = ?erc,
        ?addressing,
        full_scale_in,
        measurement_rate_hz,
        model = %model_id,
        revision = ?software_revision,
        assumed = ?assumed,
        "flock ready"
    );
    Ok(FlockSession {
        layout: setup.layout(),
        codec: setup.codec(full_scale_in),
        receivers,
        erc,
        addressing,
        measurement_rate_hz,
        model_id,
        software_revision,
        crystal_mhz,
        mode: setup.mode,
        report: setup.report,
        hemisphere: setup.hemisphere,
        assumed,
    })
}

/// An EXAMINE the protocol calls optional (VRPN asks none of them; older firmware may not
/// answer): no reply within the reply timeout is logged, noted in `assumed` and skipped,
/// and whatever part of a reply came is drained so that it cannot pass for the next.
async fn optional<W: Wire>(
    port: &mut W,
    param: Param,
    mode: AddressingMode,
    waits: &Waits,
    assumed: &mut Vec<String>,
) -> Result<Option<Reply>, TrackerError> {
    match examine(port, param, mode, waits).await {
        Ok(r) => Ok(Some(r)),
        Err(e @ TrackerError::Timeout { .. }) => {
            tracing::warn!(port = port.path(), error = %e, "optional parameter unanswered; going on without it");
            port.drain(waits.flush_quiet).await?;
            assumed.push(format!("parameter {} ({param:?}) unanswered", param.number()));
            Ok(None)
        }
        Err(e) => Err(e),
    }
}

/// Checks, after the port came back, that the flock is still as [`startup`] left it (the
/// device kept its power while the adapter was out): the running receivers, group mode,
/// the master's hemisphere, and one poll whose records all decode with the session's
/// layout. `Ok` means polling (or streaming) can go on at once; any mismatch is a
/// [`TrackerError::BadReply`] naming it, and the caller runs the full start-up.
pub async fn resume<W: Wire>(port: &mut W, session: &FlockSession, waits: &Waits) -> Result<(), TrackerError> {
    // `B` ends a stream; its answer and anything else in flight are drained.
    send(port, &Command::Point.to_bytes(None), waits).await?;
    port.drain(waits.flush_quiet).await?;
    let differs = |what: &str, detail: String| TrackerError::BadReply { what: what.into(), detail };
    if session.layout.group {
        match examine(port, Param::GroupMode, session.addressing, waits).await? {
            Reply::GroupMode(true) => {}
            r => return Err(differs("group mode (EXAMINE 0x23)", format!("{r:?}, expected on"))),
        }
        match examine(port, Param::FlockStatus, session.addressing, waits).await? {
            Reply::FlockStatus(st) if st.receivers().eq(session.receivers.iter().copied()) => {}
            r => return Err(differs("flock system status (EXAMINE 0x24)", format!("{r:?}"))),
        }
    }
    match examine(port, Param::Hemisphere, session.addressing, waits).await? {
        Reply::Hemisphere(h) if h == session.hemisphere => {}
        r => return Err(differs("hemisphere (EXAMINE 0x16)", format!("{r:?}, expected {:?}", session.hemisphere))),
    }
    port.send(FlockSession::poll_bytes()).await?;
    let bytes = port.read_exact(session.bytes_per_frame(), waits.reply_timeout, "test poll (B)").await?;
    let mut lexer = session.lexer();
    let frame = bytes.iter().find_map(|&b| lexer.push(b)).or_else(|| lexer.finish_frame());
    match frame {
        Some(f) if f.valid_count() == f.len() => Ok(()),
        f => Err(differs(
            "test poll (B)",
            format!("{} of {} records decoded", f.map_or(0, |f| f.valid_count()), session.receivers.len()),
        )),
    }
}

/// Stops the flock: `B` (ends any stream) then `G` (sleep).
pub async fn shutdown<W: Wire>(port: &mut W) -> Result<(), TrackerError> {
    port.send(b"BG").await
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setup_defaults_and_units() {
        let s = FlockSetup::default();
        assert_eq!(s.units_for(15), 16);
        assert_eq!(FlockSetup { erc: false, ..s.clone() }.units_for(15), 15);
        assert_eq!(FlockSetup { units: 4, ..s.clone() }.units_for(2), 4);
        // POSITION/QUATERNION: 7 words and the address byte.
        assert_eq!(s.layout().len(), 15);
        assert_eq!(FlockSetup { format: Format::PositionAngles, ..s }.layout().len(), 13);
    }

    #[test]
    fn session_arithmetic() {
        let setup = FlockSetup::default();
        let receivers: Vec<u8> = (2..=16).collect();
        let s = FlockSession::assumed(&setup, &receivers, 144.0).unwrap();
        assert_eq!(s.bytes_per_frame(), 15 * 15);
        assert_eq!(s.wire_fps(30.0), 30.0);
        assert_eq!(s.addressing(), AddressingMode::Expanded);
        let budget = s.budget(30.0, 115_200);
        assert!(budget.check().is_ok());
        assert!((budget.utilization() - 6750.0 / 11520.0).abs() < 1e-9, "59% of the link");
        // POSITION/MATRIX fits too, with 2% of the link to spare.
        let matrix = FlockSetup { format: Format::PositionMatrix, ..setup.clone() };
        let m = FlockSession::assumed(&matrix, &receivers, 144.0).unwrap().budget(30.0, 115_200);
        assert!(m.check().is_ok() && m.utilization() > 0.97, "{}", m.utilization());
        let streaming =
            FlockSession::assumed(&FlockSetup { mode: Mode::Stream, ..setup.clone() }, &receivers, 144.0).unwrap();
        assert_eq!(streaming.wire_fps(30.0), 100.0);
        assert!(streaming.budget(30.0, 115_200).check().is_err(), "15 birds at 100 Hz do not fit");
        let halved = FlockSession::assumed(
            &FlockSetup { mode: Mode::Stream, report: ReportRate::Every2, ..setup.clone() },
            &receivers,
            144.0,
        )
        .unwrap();
        assert_eq!(halved.wire_fps(30.0), 50.0);
        assert_eq!(halved.stream_start_bytes(), b"R@");
        assert_eq!(FlockSession::poll_bytes(), b"B");
        assert_eq!(s.lexer().receivers(), &receivers[..]);
        assert!(FlockSession::assumed(&setup, &[3, 2], 36.0).is_err());
    }
}
