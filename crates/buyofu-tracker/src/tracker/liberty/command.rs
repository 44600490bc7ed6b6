//! Liberty commands, both directions: [`Command::encode`] for the host, and the device's
//! byte-at-a-time [`CommandParser`] for the simulator.
//!
//! Commands are ASCII lines ended by CR, case-insensitive. `P` alone needs no CR: the
//! device acts on it the moment it arrives, which is what makes polling cheap (one byte
//! per frame). The control commands ^V (who-am-I), ^U `0` (station map) and ^Y (reset)
//! are a control byte followed by CR.

use super::record::{ItemList, LibertyUnits, MAX_ITEMS, MAX_STATIONS};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;

/// ^U: station map.
pub const CTRL_U: u8 = 0x15;
/// ^V: who-am-I.
pub const CTRL_V: u8 = 0x16;
/// ^Y: reset.
pub const CTRL_Y: u8 = 0x19;
/// The longest command line the device parser holds; a longer line is rejected whole.
pub const LINE_MAX: usize = 128;

/// Output format (`F0` / `F1`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub enum OutputFormat {
    /// `F0`, the factory default.
    #[default]
    Ascii,
    /// `F1`.
    Binary,
}

/// The station an `O` or `H` command addresses.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum StationSel {
    /// `*`: every station.
    All,
    /// One station, 1–16.
    One(u8),
}

/// Parameters of a position (`X`) or attitude (`Y`) filter: sensitivity F, low and high
/// filter limits, and the maximum transition rate. [`Filter::OFF`] (`0,1,0,0`) passes the
/// measurements through unfiltered.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Filter {
    pub sensitivity: f32,
    pub low: f32,
    pub high: f32,
    pub max_rate: f32,
}

impl Filter {
    /// No filtering: `X0,1,0,0`.
    pub const OFF: Filter = Filter { sensitivity: 0.0, low: 1.0, high: 0.0, max_rate: 0.0 };
    /// The factory setting of both filters.
    pub const FACTORY: Filter = Filter { sensitivity: 0.2, low: 0.2, high: 0.8, max_rate: 0.95 };

    fn values(&self) -> [f32; 4] {
        [self.sensitivity, self.low, self.high, self.max_rate]
    }
}

/// A Liberty command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Command {
    /// `F0` / `F1`.
    Format(OutputFormat),
    /// `C`: continuous output at the measurement rate.
    Continuous,
    /// `P`: one record per active station; also ends continuous output. Sent without CR.
    Single,
    /// `U0` / `U1`.
    Units(LibertyUnits),
    /// `O{n|*},i1,i2,…`.
    OutputList { station: StationSel, items: ItemList },
    /// `H{n|*},x,y,z`: the hemisphere the sensors are in, a vector in tracker axes.
    Hemisphere { station: StationSel, vector: [f32; 3] },
    /// `XF,FLow,FHigh,Factor`.
    PositionFilter(Filter),
    /// `YF,FLow,FHigh,Factor`.
    AttitudeFilter(Filter),
    /// `Q0`: the timestamp item restarts from 0.
    ResetTimestamp,
    /// ^V CR.
    WhoAmI,
    /// ^U `0` CR.
    StationMap,
    /// ^Y CR: reboot to the factory state (about 10 s, silent meanwhile).
    Reset,
}

fn write_station(s: &mut String, sel: StationSel) {
    match sel {
        StationSel::All => s.push('*'),
        StationSel::One(n) => {
            let _ = write!(s, "{n}");
        }
    }
}

fn write_floats(s: &mut String, vals: &[f32]) {
    for (k, v) in vals.iter().enumerate() {
        if k > 0 {
            s.push(',');
        }
        // Display writes the shortest decimal that reads back as the same f32.
        let _ = write!(s, "{v}");
    }
}

impl Command {
    /// The bytes the host sends (CR included, except for `P`).
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_into(&mut out);
        out
    }

    pub fn encode_into(&self, out: &mut Vec<u8>) {
        let mut s = String::new();
        match self {
            Command::Format(OutputFormat::Ascii) => s.push_str("F0"),
            Command::Format(OutputFormat::Binary) => s.push_str("F1"),
            Command::Continuous => s.push('C'),
            Command::Single => {
                out.push(b'P');
                return;
            }
            Command::Units(u) => {
                let _ = write!(s, "U{}", u.code());
            }
            Command::OutputList { station, items } => {
                s.push('O');
                write_station(&mut s, *station);
                let _ = write!(s, ",{items}");
            }
            Command::Hemisphere { station, vector } => {
                s.push('H');
                write_station(&mut s, *station);
                s.push(',');
                write_floats(&mut s, vector);
            }
            Command::PositionFilter(f) => {
                s.push('X');
                write_floats(&mut s, &f.values());
            }
            Command::AttitudeFilter(f) => {
                s.push('Y');
                write_floats(&mut s, &f.values());
            }
            Command::ResetTimestamp => s.push_str("Q0"),
            Command::WhoAmI => s.push(CTRL_V as char),
            Command::StationMap => {
                s.push(CTRL_U as char);
                s.push('0');
            }
            Command::Reset => s.push(CTRL_Y as char),
        }
        out.extend_from_slice(s.as_bytes());
        out.push(b'\r');
    }

    /// Parses one command line (without its CR; case-insensitive; surrounding blanks
    /// ignored). `None` for anything the Liberty would not accept.
    pub fn parse_line(line: &[u8]) -> Option<Command> {
        let line = std::str::from_utf8(line).ok()?.trim_matches([' ', '\t']);
        let mut chars = line.chars();
        let first = chars.next()?.to_ascii_uppercase();
        let rest = chars.as_str();
        let cmd = match first {
            'F' => Command::Format(match rest {
                "0" => OutputFormat::Ascii,
                "1" => OutputFormat::Binary,
                _ => return None,
            }),
            'C' if rest.is_empty() => Command::Continuous,
            'P' if rest.is_empty() => Command::Single,
            'U' => Command::Units(LibertyUnits::from_code(rest.parse().ok()?)?),
            'O' => {
                let (station, args) = parse_station(rest)?;
                let mut codes = [0u8; MAX_ITEMS];
                let mut n = 0;
                for a in args.split(',') {
                    *codes.get_mut(n)? = a.trim().parse().ok()?;
                    n += 1;
                }
                Command::OutputList { station, items: ItemList::from_codes(&codes[..n]).ok()? }
            }
            'H' => {
                let (station, args) = parse_station(rest)?;
                Command::Hemisphere { station, vector: parse_floats::<3>(args)? }
            }
            'X' | 'Y' => {
                let [sensitivity, low, high, max_rate] = parse_floats::<4>(rest)?;
                let f = Filter { sensitivity, low, high, max_rate };
                if first == 'X' {
                    Command::PositionFilter(f)
                } else {
                    Command::AttitudeFilter(f)
                }
            }
            'Q' if rest.is_empty() || rest == "0" => Command::ResetTimestamp,
            '\u{16}' if rest.is_empty() => Command::WhoAmI,
            '\u{15}' if rest.trim() == "0" => Command::StationMap,
            '\u{19}' if rest.is_empty() => Command::Reset,
            _ => return None,
        };
        Some(cmd)
    }
}

/// `*,rest` or `n,rest` with n = 1–16.
fn parse_station(s: &str) -> Option<(StationSel, &str)> {
    let (st, args) = s.split_once(',')?;
    let sel = match st.trim() {
        "*" => StationSel::All,
        n => {
            let n: u8 = n.parse().ok()?;
            if !(1..=MAX_STATIONS).contains(&n) {
                return None;
            }
            StationSel::One(n)
        }
    };
    Some((sel, args))
}

/// Exactly N finite comma-separated numbers.
fn parse_floats<const N: usize>(s: &str) -> Option<[f32; N]> {
    let mut out = [0.0f32; N];
    let mut parts = s.split(',');
    for slot in out.iter_mut() {
        let v: f32 = parts.next()?.trim().parse().ok()?;
        if !v.is_finite() {
            return None;
        }
        *slot = v;
    }
    parts.next().is_none().then_some(out)
}

/// The device side: turns host bytes, one at a time, into commands. It never panics and
/// holds at most [`LINE_MAX`] bytes; garbage lines are counted and dropped at their CR.
#[derive(Clone, Debug)]
pub struct CommandParser {
    line: [u8; LINE_MAX],
    len: usize,
    overflow: bool,
    rejected: u64,
}

impl Default for CommandParser {
    fn default() -> Self {
        CommandParser::new()
    }
}

impl CommandParser {
    pub fn new() -> CommandParser {
        CommandParser { line: [0; LINE_MAX], len: 0, overflow: false, rejected: 0 }
    }

    /// Feeds one byte; returns the command it completes. `P` at the start of a line is a
    /// command by itself; LF is ignored (hosts that end lines with CR LF work too).
    pub fn push(&mut self, byte: u8) -> Option<Command> {
        match byte {
            b'\r' => {
                let (len, overflow) = (self.len, self.overflow);
                self.clear();
                if len == 0 && !overflow {
                    return None;
                }
                let cmd = if overflow { None } else { Command::parse_line(&self.line[..len]) };
                if cmd.is_none() {
                    self.rejected += 1;
                }
                cmd
            }
            b'\n' => None,
            b'P' | b'p' if self.len == 0 && !self.overflow => Some(Command::Single),
            _ => {
                match self.line.get_mut(self.len) {
                    Some(slot) => {
                        *slot = byte;
                        self.len += 1;
                    }
                    None => self.overflow = true,
                }
                None
            }
        }
    }

    /// Drops the line in progress (after a reset).
    pub fn clear(&mut self) {
        self.len = 0;
        self.overflow = false;
    }

    /// Lines that were not a command.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }
}
