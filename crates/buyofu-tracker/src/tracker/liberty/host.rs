//! The host's side of a Liberty session: the start-up dialogue and what the link needs to
//! run the device afterwards.

use super::command::{Command, Filter, OutputFormat, StationSel};
use super::lexer::LibertyLexer;
use super::record::{
    decode_station_map, is_record_start, is_station_map_start, Header, ItemList, LibertyUnits, StationMap, StationSet,
    HEADER_LEN, MAX_STATIONS, RATE_HZ, STATION_MAP_LEN,
};
use crate::tracker::budget::Budget;
use crate::tracker::wire::Wire;
use crate::tracker::{Lexer, Mode, TrackerError, Waits};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// The longest who-am-I line accepted, and how many lines at most.
const WHO_AM_I_LINE_MAX: usize = 1024;
const WHO_AM_I_LINES_MAX: usize = 32;
/// Bytes of other output skipped at most while looking for the station map.
const STATION_MAP_SEARCH: usize = 512;

/// How the daemon configures a Liberty.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct LibertySetup {
    /// Output list (`O*`), item codes. Default `2,4,9`: position, Euler angles and frame
    /// count, 36 bytes a station. Euler angles rather than the quaternion because they are
    /// 4 bytes shorter and the link is the bottleneck; the frame count to detect lost
    /// measurements.
    pub items: Vec<u8>,
    /// Default inches, the device's own default (the codec converts to metres anyway).
    pub units: LibertyUnits,
    /// Default [`Mode::Poll`]: the daemon is the clock (DESIGN.md, Rates).
    pub mode: Mode,
    /// Hemisphere vector (`H*`), tracker axes. Default `[0, 0, 1]` (+Z, down): the
    /// transmitter hangs above the capture volume, so every sensor on the body is below it
    /// and never crosses into the other hemisphere.
    pub hemisphere: [f32; 3],
    /// Position filter (`X`); `None` (default) leaves the device's setting alone.
    pub position_filter: Option<Filter>,
    /// Attitude filter (`Y`); `None` (default) leaves the device's setting alone.
    pub attitude_filter: Option<Filter>,
}

impl Default for LibertySetup {
    fn default() -> Self {
        LibertySetup {
            items: ItemList::DAEMON.codes().collect(),
            units: LibertyUnits::Inches,
            mode: Mode::Poll,
            hemisphere: [0.0, 0.0, 1.0],
            position_filter: None,
            attitude_filter: None,
        }
    }
}

impl LibertySetup {
    /// The output list, checked.
    pub fn item_list(&self) -> Result<ItemList, TrackerError> {
        ItemList::from_codes(&self.items).map_err(|e| TrackerError::Config(format!("Liberty output list: {e}")))
    }

    fn check(&self) -> Result<ItemList, TrackerError> {
        let items = self.item_list()?;
        let h = self.hemisphere;
        if h.iter().any(|v| !v.is_finite()) || h.iter().all(|&v| v == 0.0) {
            return Err(TrackerError::Config(format!("Liberty hemisphere {h:?} is not a direction")));
        }
        Ok(items)
    }
}

/// A configured Liberty, as start-up left it (binary output, the setup's list and units,
/// timestamp just reset, not streaming).
#[derive(Clone, Debug, PartialEq)]
pub struct LibertySession {
    /// The active stations; sensor i is the i-th of them.
    pub stations: StationSet,
    /// The stations with a sensor plugged in.
    pub detected: StationSet,
    /// The who-am-I reply, lines joined by `\n`, without the final CR LF.
    pub who_am_i: String,
    pub items: ItemList,
    pub units: LibertyUnits,
    pub mode: Mode,
    /// What start-up assumed because the device did not say (no station map: the
    /// stations were taken from its first records). Empty when it answered everything.
    pub assumed: Vec<String>,
}

impl LibertySession {
    /// A lexer for this session's records.
    pub fn lexer(&self) -> LibertyLexer {
        LibertyLexer::new(self.stations, &self.items, self.units)
    }

    /// Bytes of one frame on the wire (a record per active station).
    pub fn bytes_per_frame(&self) -> usize {
        self.stations.len() * self.items.record_len()
    }

    /// Frames per second crossing the wire: the poll rate, or in continuous mode the
    /// device's 240 Hz (everything it measures is sent, whatever the host keeps).
    pub fn wire_fps(&self, poll_fps: f64) -> f64 {
        match self.mode {
            Mode::Poll => poll_fps,
            Mode::Stream => RATE_HZ,
        }
    }

    /// The link budget of this session at `poll_fps` and `baud`.
    pub fn budget(&self, poll_fps: f64, baud: u32) -> Budget {
        Budget { bytes_per_frame: self.bytes_per_frame(), wire_fps: self.wire_fps(poll_fps), baud }
    }

    /// What to send for one frame in poll mode: `P`, no CR.
    pub fn poll_bytes() -> &'static [u8] {
        b"P"
    }

    /// What starts continuous output: `C` CR.
    pub fn stream_start_bytes(&self) -> Vec<u8> {
        Command::Continuous.encode()
    }
}

async fn send<W: Wire>(port: &mut W, cmd: Command, waits: &Waits) -> Result<(), TrackerError> {
    port.send(&cmd.encode()).await?;
    pause(port, waits.command).await;
    Ok(())
}

async fn pause<W: Wire>(port: &mut W, d: Duration) {
    if !d.is_zero() {
        port.sleep(d).await;
    }
}

/// Reads the who-am-I reply: a first line that must start with `0`, then any further
/// lines that follow without a pause. Its length differs between firmware versions, so
/// nothing depends on it.
async fn read_who_am_i<W: Wire>(port: &mut W, waits: &Waits) -> Result<String, TrackerError> {
    let what = "who-am-I (^V)";
    let first = port.read_until(b"\r\n", WHO_AM_I_LINE_MAX, waits.reply_timeout, what).await?;
    let start = first.iter().position(|b| !b" \t\r\n\0".contains(b)).unwrap_or(first.len());
    let first = &first[start..];
    if first.first() != Some(&b'0') {
        return Err(TrackerError::BadReply {
            what: what.into(),
            detail: format!("expected a line starting with '0', got {:?}", String::from_utf8_lossy(first)),
        });
    }
    let mut lines = vec![String::from_utf8_lossy(first).trim_end().to_string()];
    while lines.len() < WHO_AM_I_LINES_MAX {
        match port.read_until(b"\r\n", WHO_AM_I_LINE_MAX, waits.flush_quiet, what).await {
            Ok(line) => lines.push(String::from_utf8_lossy(&line).trim_end().to_string()),
            Err(TrackerError::Timeout { .. }) | Err(TrackerError::BadReply { .. }) => break,
            Err(e) => return Err(e),
        }
    }
    Ok(lines.join("\n"))
}

/// Reads the binary station map, skipping anything before its header.
async fn read_station_map<W: Wire>(port: &mut W, waits: &Waits) -> Result<StationMap, TrackerError> {
    let what = "station map (^U0)";
    let mut buf = port.read_exact(STATION_MAP_LEN, waits.reply_timeout, what).await?;
    let mut skipped = 0;
    while !is_station_map_start(&buf) {
        if skipped >= STATION_MAP_SEARCH {
            return Err(TrackerError::BadReply {
                what: what.into(),
                detail: format!("no station map header in {skipped} bytes"),
            });
        }
        buf.remove(0);
        buf.extend(port.read_exact(1, waits.reply_timeout, what).await?);
        skipped += 1;
    }
    decode_station_map(&buf).map_err(|e| TrackerError::BadReply { what: what.into(), detail: e.to_string() })
}

/// Polls once and checks that every active station's record decodes with the configured
/// list: a device that holds another output list is caught here, with the numbers, rather
/// than showing up later as a stream of rejected records.
async fn test_poll<W: Wire>(port: &mut W, session: &LibertySession, waits: &Waits) -> Result<(), TrackerError> {
    let what = "test poll (P)";
    port.send(LibertySession::poll_bytes()).await?;
    let bytes = port.read_exact(session.bytes_per_frame(), waits.reply_timeout, what).await?;
    let mut lexer = session.lexer();
    let frame = bytes.iter().find_map(|&b| lexer.push(b)).or_else(|| lexer.finish_frame());
    let stats = lexer.stats();
    match frame {
        Some(f) if f.valid_count() == f.len() => Ok(()),
        other => Err(TrackerError::BadReply {
            what: what.into(),
            detail: format!(
                "{} of {} stations decoded ({} records rejected, {} bytes discarded): does the device hold \
                 output list {}?",
                other.map_or(0, |f| f.valid_count()),
                session.stations.len(),
                stats.rejected_records,
                stats.discarded_bytes,
                session.items
            ),
        }),
    }
}

/// Brings a Liberty from any state into a configured session.
///
/// CR, `F0` CR and `P` end continuous output whatever the format; the line is drained;
/// ^V gives the who-am-I text (ASCII in any format). `F1` comes before ^U `0` so that the
/// station map arrives in its binary form. The active stations must number
/// `expected_stations` (the sensors the configuration maps to sites). Then `O*`, `H*`,
/// the filters that are configured, `U`; a test poll checks the list end to end, and `Q0`
/// restarts the timestamp. The caller then sends `P` per frame or
/// [`LibertySession::stream_start_bytes`].
pub async fn startup<W: Wire>(
    port: &mut W,
    setup: &LibertySetup,
    expected_stations: usize,
    waits: &Waits,
) -> Result<LibertySession, TrackerError> {
    let items = setup.check()?;
    if !(1..=MAX_STATIONS as usize).contains(&expected_stations) {
        return Err(TrackerError::Config(format!(
            "a Liberty has 1 to {MAX_STATIONS} stations, {expected_stations} configured"
        )));
    }
    silence(port, waits).await?;
    send(port, Command::Format(OutputFormat::Ascii), waits).await?;
    port.send(LibertySession::poll_bytes()).await?;
    port.drain(waits.flush_quiet).await?;

    port.send(&Command::WhoAmI.encode()).await?;
    let who_am_i = read_who_am_i(port, waits).await?;

    send(port, Command::Format(OutputFormat::Binary), waits).await?;
    port.send(&Command::StationMap.encode()).await?;
    let map = match read_station_map(port, waits).await {
        Ok(map) => Some(map),
        // VRPN never asks for the map, and firmware that does not know ^U0 stays silent:
        // the stations then come from the first records.
        Err(e @ TrackerError::Timeout { .. }) => {
            tracing::warn!(port = port.path(), error = %e, "no station map; taking the stations from the first records");
            port.drain(waits.flush_quiet).await?;
            None
        }
        Err(e) => return Err(e),
    };
    if let Some(map) = map.filter(|m| m.active.len() != expected_stations) {
        return Err(wrong_stations(map.active, map.detected, expected_stations));
    }

    send(port, Command::OutputList { station: StationSel::All, items }, waits).await?;
    send(port, Command::Hemisphere { station: StationSel::All, vector: setup.hemisphere }, waits).await?;
    if let Some(f) = setup.position_filter {
        send(port, Command::PositionFilter(f), waits).await?;
    }
    if let Some(f) = setup.attitude_filter {
        send(port, Command::AttitudeFilter(f), waits).await?;
    }
    send(port, Command::Units(setup.units), waits).await?;

    let mut assumed = Vec::new();
    let (stations, detected) = match map {
        Some(m) => (m.active, m.detected),
        None => {
            let s = stations_of_first_records(port, &items, waits).await?;
            if s.len() != expected_stations {
                return Err(wrong_stations(s, s, expected_stations));
            }
            assumed.push(format!("stations {s} from the first records (no station map); detected taken as active"));
            (s, s)
        }
    };
    let session = LibertySession { stations, detected, who_am_i, items, units: setup.units, mode: setup.mode, assumed };
    test_poll(port, &session, waits).await?;
    send(port, Command::ResetTimestamp, waits).await?;
    Ok(session)
}

fn wrong_stations(active: StationSet, detected: StationSet, expected: usize) -> TrackerError {
    TrackerError::Config(format!(
        "the Liberty has {} active stations ({active}; detected: {detected}) but {expected} sensors are configured",
        active.len()
    ))
}

/// How many times start-up asks a streaming device to stop before giving up.
const SILENCE_TRIES: usize = 5;

/// Stops whatever the device is doing and waits until it is quiet: CR ends a partial
/// command, `P` ends continuous output (in either format). A device already streaming
/// when the daemon starts sends a backlog first; it is drained, and `P` sent again until a
/// quiet interval passes with nothing received at all.
async fn silence<W: Wire>(port: &mut W, waits: &Waits) -> Result<(), TrackerError> {
    port.send(b"\r").await?;
    pause(port, waits.command).await;
    for _ in 0..SILENCE_TRIES {
        port.send(LibertySession::poll_bytes()).await?;
        port.drain(waits.flush_quiet).await?;
        if port.drain(waits.flush_quiet).await? == 0 {
            return Ok(());
        }
    }
    Err(TrackerError::BadReply {
        what: "silencing the device (P)".into(),
        detail: format!("still sending after {SILENCE_TRIES} tries"),
    })
}

/// The stations of one poll's records, read header by header until the line is quiet:
/// what a Liberty without the station map query tells of itself.
async fn stations_of_first_records<W: Wire>(
    port: &mut W,
    items: &ItemList,
    waits: &Waits,
) -> Result<StationSet, TrackerError> {
    let what = "first records (P)";
    port.send(LibertySession::poll_bytes()).await?;
    let mut stations = Vec::new();
    let mut timeout = waits.reply_timeout;
    loop {
        let head = match port.read_exact(HEADER_LEN, timeout, what).await {
            Ok(h) => h,
            Err(TrackerError::Timeout { .. }) if !stations.is_empty() => break,
            Err(e) => return Err(e),
        };
        let header = Header::parse(&head).filter(|_| is_record_start(&head[..4]));
        let Some(h) = header.filter(|h| h.size as usize == items.payload_len()) else {
            return Err(TrackerError::BadReply {
                what: what.into(),
                detail: format!("not a record of output list {items}: header {head:02x?}"),
            });
        };
        port.read_exact(h.size as usize, waits.reply_timeout, what).await?;
        if !stations.contains(&h.station) {
            stations.push(h.station);
        }
        timeout = waits.flush_quiet;
    }
    StationSet::from_stations(&stations)
        .map_err(|e| TrackerError::BadReply { what: what.into(), detail: e.to_string() })
}

/// Checks, after the port came back, that the Liberty is still as [`startup`] left it:
/// silenced, one poll whose records all decode with the session's stations, list and
/// binary format. `Ok` means polling (or streaming) can go on at once; otherwise the
/// caller runs the full start-up.
pub async fn resume<W: Wire>(port: &mut W, session: &LibertySession, waits: &Waits) -> Result<(), TrackerError> {
    silence(port, waits).await?;
    test_poll(port, session, waits).await
}

/// Ends continuous output (`P`), leaving the device configured. The one frame `P` answers
/// with is left for whoever reads next (start-up drains it).
pub async fn shutdown<W: Wire>(port: &mut W) -> Result<(), TrackerError> {
    port.send(LibertySession::poll_bytes()).await
}

/// Reboots the device (^Y CR): it is silent while it resets (about 10 s,
/// [`Waits::reset_settle`]) and comes back in its factory state (ASCII output, inches,
/// list `2,4,1`), so [`startup`] must follow. Whatever it sent meanwhile is drained.
pub async fn reset<W: Wire>(port: &mut W, waits: &Waits) -> Result<(), TrackerError> {
    port.send(&Command::Reset.encode()).await?;
    pause(port, waits.reset_settle).await;
    port.drain(waits.flush_quiet).await?;
    Ok(())
}
