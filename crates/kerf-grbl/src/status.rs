//! Realtime status reports: `<State|MPos:x,y,z|Bf:blocks,bytes|Ln:n|FS:feed,speed|Pn:..|WCO:x,y,z|Ov:f,r,s|A:..>`.
//!
//! [`StatusReporter`] writes them on the server side with grbl 1.1's rules
//! (`report.c`): the state and the position always; `Bf:` when `$10` bit 1
//! is set; `Ln:` when a line number is executing; `FS:` always; `Pn:` when an
//! input is triggered; `WCO:` in the first report after a reset, at once
//! after it changes, and every 10th report (30th while busy); `Ov:` (with
//! `A:`) in the second report after a reset, at once after a change (one
//! report later if `WCO:` is in that one), and every 10th report (20th while
//! busy). [`StatusReport::parse`] reads them on the client side.

use crate::error::Error;
use crate::number::{RPM_DECIMALS, write_axes, write_fixed, write_rate};
use crate::realtime::Overrides;

/// grbl's `REPORT_WCO_REFRESH_BUSY_COUNT` and friends (config.h defaults).
pub const WCO_REFRESH_BUSY: u8 = 30;
pub const WCO_REFRESH_IDLE: u8 = 10;
pub const OVR_REFRESH_BUSY: u8 = 20;
pub const OVR_REFRESH_IDLE: u8 = 10;

/// The machine state, first field of every report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MachineState {
    Idle,
    Run,
    /// `Hold:0` when the hold is complete (ready to resume), `Hold:1` while
    /// decelerating.
    Hold {
        complete: bool,
    },
    Jog,
    Alarm,
    /// `Door:0` closed and ready to resume, `1` stopped with the door ajar,
    /// `2` opened and holding, `3` closed and resuming.
    Door(u8),
    Check,
    Home,
    Sleep,
}

impl MachineState {
    /// grbl's busy states (homing, cycle, hold, jog, door) refresh `WCO:`
    /// and `Ov:` less often.
    pub fn is_busy(self) -> bool {
        matches!(
            self,
            MachineState::Run
                | MachineState::Hold { .. }
                | MachineState::Jog
                | MachineState::Door(_)
                | MachineState::Home
        )
    }

    pub fn write(self, out: &mut String) {
        match self {
            MachineState::Idle => out.push_str("Idle"),
            MachineState::Run => out.push_str("Run"),
            MachineState::Hold { complete } => {
                out.push_str(if complete { "Hold:0" } else { "Hold:1" })
            }
            MachineState::Jog => out.push_str("Jog"),
            MachineState::Alarm => out.push_str("Alarm"),
            MachineState::Door(n) => {
                out.push_str("Door:");
                out.push(char::from(b'0' + n.min(3)));
            }
            MachineState::Check => out.push_str("Check"),
            MachineState::Home => out.push_str("Home"),
            MachineState::Sleep => out.push_str("Sleep"),
        }
    }

    pub fn name(self) -> String {
        let mut s = String::new();
        self.write(&mut s);
        s
    }

    /// Reads `Idle`, `Hold:0`, `Door:2`, ... A bare `Hold` or `Door` (grbl
    /// before 1.1) reads as sub-state 0.
    pub fn parse(text: &str) -> Option<Self> {
        let (name, sub) = match text.split_once(':') {
            Some((n, s)) => (n, Some(s.parse::<u8>().ok()?)),
            None => (text, None),
        };
        Some(match (name, sub) {
            ("Idle", None) => MachineState::Idle,
            ("Run", None) => MachineState::Run,
            ("Hold", None | Some(0)) => MachineState::Hold { complete: true },
            ("Hold", Some(1)) => MachineState::Hold { complete: false },
            ("Jog", None) => MachineState::Jog,
            ("Alarm", None) => MachineState::Alarm,
            ("Door", None) => MachineState::Door(0),
            ("Door", Some(n @ 0..=3)) => MachineState::Door(n),
            ("Check", None) => MachineState::Check,
            ("Home", None) => MachineState::Home,
            ("Sleep", None) => MachineState::Sleep,
            _ => return None,
        })
    }
}

/// Spindle and coolant outputs, for `A:`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Accessories {
    /// `Some(true)` clockwise (`S`), `Some(false)` counter-clockwise (`C`).
    pub spindle_cw: Option<bool>,
    pub flood: bool,
    pub mist: bool,
}

impl Accessories {
    fn is_empty(&self) -> bool {
        self.spindle_cw.is_none() && !self.flood && !self.mist
    }
}

/// Triggered input pins, for `Pn:` (letters `XYZADHRS`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pins {
    pub limit_x: bool,
    pub limit_y: bool,
    pub limit_z: bool,
    pub probe: bool,
    pub door: bool,
    pub hold: bool,
    pub soft_reset: bool,
    pub cycle_start: bool,
}

impl Pins {
    fn letters(&self) -> String {
        [
            (self.limit_x, 'X'),
            (self.limit_y, 'Y'),
            (self.limit_z, 'Z'),
            (self.probe, 'P'),
            (self.door, 'D'),
            (self.hold, 'H'),
            (self.soft_reset, 'R'),
            (self.cycle_start, 'S'),
        ]
        .iter()
        .filter(|(on, _)| *on)
        .map(|(_, c)| *c)
        .collect()
    }
}

/// What the server knows at the moment of a `?`.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub state: MachineState,
    /// Machine position, mm.
    pub mpos_mm: [f64; 3],
    /// Work coordinate offset (G54..G59 + G92 + tool length), mm:
    /// `WPos = MPos - WCO`.
    pub wco_mm: [f64; 3],
    pub planner_blocks_free: usize,
    pub rx_bytes_free: usize,
    /// The N number of the block executing, if it had one.
    pub line_number: Option<u32>,
    pub feed_mm_min: f64,
    pub spindle_rpm: f64,
    pub overrides: Overrides,
    pub accessories: Accessories,
    pub pins: Pins,
}

impl Snapshot {
    pub fn idle_at(mpos_mm: [f64; 3]) -> Self {
        Self {
            state: MachineState::Idle,
            mpos_mm,
            wco_mm: [0.0; 3],
            planner_blocks_free: 15,
            rx_bytes_free: 128,
            line_number: None,
            feed_mm_min: 0.0,
            spindle_rpm: 0.0,
            overrides: Overrides::default(),
            accessories: Accessories::default(),
            pins: Pins::default(),
        }
    }
}

/// The report options of `$10` and `$13`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReportOptions {
    /// `$10` bit 0: `MPos:` (set) or `WPos:` (clear).
    pub machine_position: bool,
    /// `$10` bit 1: `Bf:`.
    pub buffer_state: bool,
    /// `$13`: positions and rates in inches.
    pub inches: bool,
}

impl ReportOptions {
    pub fn from_mask(mask: u8, inches: bool) -> Self {
        Self {
            machine_position: mask & 1 != 0,
            buffer_state: mask & 2 != 0,
            inches,
        }
    }
}

/// Writes status reports with grbl's field schedule. One per connection (or
/// per machine, as grbl has one); [`StatusReporter::reset`] on soft reset.
#[derive(Debug, Clone)]
pub struct StatusReporter {
    wco_counter: u8,
    ovr_counter: u8,
    last_wco: Option<[f64; 3]>,
    last_overrides: Option<Overrides>,
}

impl Default for StatusReporter {
    fn default() -> Self {
        Self::new()
    }
}

impl StatusReporter {
    /// As after a reset: `WCO:` in the next report, `Ov:` in the one after.
    pub fn new() -> Self {
        Self {
            wco_counter: 0,
            ovr_counter: 0,
            last_wco: None,
            last_overrides: None,
        }
    }

    pub fn reset(&mut self) {
        *self = Self::new();
    }

    /// Show `WCO:` in the next report (grbl's `system_flag_wco_change`).
    /// Changes of the offset in snapshots are also noticed by themselves.
    pub fn wco_changed(&mut self) {
        self.wco_counter = 0;
    }

    /// Show `Ov:` in the next report (one later if `WCO:` is due).
    pub fn overrides_changed(&mut self) {
        self.ovr_counter = 0;
    }

    /// The report line for a snapshot, ending in CR LF.
    pub fn report(&mut self, snap: &Snapshot, options: ReportOptions) -> String {
        if self.last_wco.is_some_and(|w| w != snap.wco_mm) {
            self.wco_counter = 0;
        }
        if self.last_overrides.is_some_and(|o| o != snap.overrides) {
            self.ovr_counter = 0;
        }
        let busy = snap.state.is_busy();
        let mut report = StatusReport {
            state: snap.state,
            position: if options.machine_position {
                Position::Machine(snap.mpos_mm)
            } else {
                Position::Work(std::array::from_fn(|i| snap.mpos_mm[i] - snap.wco_mm[i]))
            },
            buffer: options
                .buffer_state
                .then_some((snap.planner_blocks_free, snap.rx_bytes_free)),
            line_number: snap.line_number.filter(|&n| n > 0),
            feed_mm_min: snap.feed_mm_min,
            spindle_rpm: Some(snap.spindle_rpm),
            pins: snap.pins,
            wco_mm: None,
            overrides: None,
            accessories: Accessories::default(),
        };
        if self.wco_counter > 0 {
            self.wco_counter -= 1;
        } else {
            self.wco_counter = if busy {
                WCO_REFRESH_BUSY - 1
            } else {
                WCO_REFRESH_IDLE - 1
            };
            if self.ovr_counter == 0 {
                self.ovr_counter = 1;
            }
            report.wco_mm = Some(snap.wco_mm);
            self.last_wco = Some(snap.wco_mm);
        }
        if self.ovr_counter > 0 {
            self.ovr_counter -= 1;
        } else {
            self.ovr_counter = if busy {
                OVR_REFRESH_BUSY - 1
            } else {
                OVR_REFRESH_IDLE - 1
            };
            report.overrides = Some(snap.overrides);
            report.accessories = snap.accessories;
            self.last_overrides = Some(snap.overrides);
        }
        report.format(options.inches)
    }
}

/// The position field: `MPos:` or `WPos:`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Position {
    Machine([f64; 3]),
    Work([f64; 3]),
}

/// One status report, as written or as read.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusReport {
    pub state: MachineState,
    pub position: Position,
    /// `Bf:` free planner blocks, free receive bytes.
    pub buffer: Option<(usize, usize)>,
    /// `Ln:`
    pub line_number: Option<u32>,
    /// `F:` or the first value of `FS:`, mm/min (or inch/min with `$13=1`).
    pub feed_mm_min: f64,
    /// The second value of `FS:` (None for `F:`).
    pub spindle_rpm: Option<f64>,
    pub pins: Pins,
    /// `WCO:`
    pub wco_mm: Option<[f64; 3]>,
    /// `Ov:`
    pub overrides: Option<Overrides>,
    /// `A:` (only written with `Ov:`).
    pub accessories: Accessories,
}

impl StatusReport {
    /// The report with CR LF, as grbl writes it.
    pub fn format(&self, inches: bool) -> String {
        let mut out = String::with_capacity(96);
        out.push('<');
        self.state.write(&mut out);
        match self.position {
            Position::Machine(p) => {
                out.push_str("|MPos:");
                write_axes(&mut out, &p, inches);
            }
            Position::Work(p) => {
                out.push_str("|WPos:");
                write_axes(&mut out, &p, inches);
            }
        }
        if let Some((blocks, bytes)) = self.buffer {
            out.push_str(&format!("|Bf:{blocks},{bytes}"));
        }
        if let Some(n) = self.line_number {
            out.push_str(&format!("|Ln:{n}"));
        }
        match self.spindle_rpm {
            Some(rpm) => {
                out.push_str("|FS:");
                write_rate(&mut out, self.feed_mm_min, inches);
                out.push(',');
                write_fixed(&mut out, rpm, RPM_DECIMALS);
            }
            None => {
                out.push_str("|F:");
                write_rate(&mut out, self.feed_mm_min, inches);
            }
        }
        let pins = self.pins.letters();
        if !pins.is_empty() {
            out.push_str("|Pn:");
            out.push_str(&pins);
        }
        if let Some(w) = self.wco_mm {
            out.push_str("|WCO:");
            write_axes(&mut out, &w, inches);
        }
        if let Some(o) = self.overrides {
            out.push_str(&format!(
                "|Ov:{},{},{}",
                o.feed_pct, o.rapid_pct, o.spindle_pct
            ));
            if !self.accessories.is_empty() {
                out.push_str("|A:");
                match self.accessories.spindle_cw {
                    Some(true) => out.push('S'),
                    Some(false) => out.push('C'),
                    None => {}
                }
                if self.accessories.flood {
                    out.push('F');
                }
                if self.accessories.mist {
                    out.push('M');
                }
            }
        }
        out.push_str(">\r\n");
        out
    }

    /// Reads a report line (with or without its line end). Fields kerf does
    /// not know are skipped, as grbl tells senders to; values beyond the
    /// third axis are ignored.
    pub fn parse(line: &str) -> Result<Self, Error> {
        let line = line.trim_end_matches(['\r', '\n']);
        let inner = line
            .strip_prefix('<')
            .and_then(|l| l.strip_suffix('>'))
            .ok_or_else(|| {
                Error::Status(format!(
                    "a status report is enclosed in '<' and '>': {:?}",
                    line.chars().take(64).collect::<String>()
                ))
            })?;
        let mut fields = inner.split('|');
        let state_text = fields.next().unwrap_or("");
        let state = MachineState::parse(state_text)
            .ok_or_else(|| Error::Status(format!("unknown machine state {state_text:?}")))?;
        let mut report = StatusReport {
            state,
            position: Position::Machine([0.0; 3]),
            buffer: None,
            line_number: None,
            feed_mm_min: 0.0,
            spindle_rpm: None,
            pins: Pins::default(),
            wco_mm: None,
            overrides: None,
            accessories: Accessories::default(),
        };
        let mut have_position = false;
        for field in fields {
            let (name, value) = field.split_once(':').unwrap_or((field, ""));
            let bad = |expected: &str| {
                let f: String = field.chars().take(64).collect();
                Error::Status(format!("field {f:?}: expected {expected}"))
            };
            match name {
                "MPos" => {
                    report.position = Position::Machine(axes3(value).ok_or_else(|| bad("x,y,z"))?);
                    have_position = true;
                }
                "WPos" => {
                    report.position = Position::Work(axes3(value).ok_or_else(|| bad("x,y,z"))?);
                    have_position = true;
                }
                "WCO" => report.wco_mm = Some(axes3(value).ok_or_else(|| bad("x,y,z"))?),
                "Bf" => {
                    let v = ints(value).ok_or_else(|| bad("blocks,bytes"))?;
                    let [b, r] = v[..] else {
                        return Err(bad("blocks,bytes"));
                    };
                    report.buffer = Some((b, r));
                }
                "Ln" => report.line_number = Some(value.parse().map_err(|_| bad("a line number"))?),
                "F" => report.feed_mm_min = number(value).ok_or_else(|| bad("a feed rate"))?,
                "FS" => {
                    let (f, s) = value.split_once(',').ok_or_else(|| bad("feed,speed"))?;
                    report.feed_mm_min = number(f).ok_or_else(|| bad("feed,speed"))?;
                    report.spindle_rpm = Some(number(s).ok_or_else(|| bad("feed,speed"))?);
                }
                "Ov" => {
                    let v = ints(value).ok_or_else(|| bad("feed,rapid,spindle"))?;
                    let pct = |i: usize| v.get(i).and_then(|&x| u8::try_from(x).ok());
                    report.overrides = Some(Overrides {
                        feed_pct: pct(0).ok_or_else(|| bad("feed,rapid,spindle"))?,
                        rapid_pct: pct(1).ok_or_else(|| bad("feed,rapid,spindle"))?,
                        spindle_pct: pct(2).unwrap_or(100),
                    });
                }
                "A" => {
                    for c in value.chars() {
                        match c {
                            'S' => report.accessories.spindle_cw = Some(true),
                            'C' => report.accessories.spindle_cw = Some(false),
                            'F' => report.accessories.flood = true,
                            'M' => report.accessories.mist = true,
                            _ => {}
                        }
                    }
                }
                "Pn" => {
                    for c in value.chars() {
                        let p = &mut report.pins;
                        match c {
                            'X' => p.limit_x = true,
                            'Y' => p.limit_y = true,
                            'Z' => p.limit_z = true,
                            'P' => p.probe = true,
                            'D' => p.door = true,
                            'H' => p.hold = true,
                            'R' => p.soft_reset = true,
                            'S' => p.cycle_start = true,
                            _ => {}
                        }
                    }
                }
                _ => {}
            }
        }
        if !have_position {
            return Err(Error::Status("no MPos: or WPos: field".into()));
        }
        Ok(report)
    }

    /// Machine position, given the last `WCO:` seen (grbl sends one position
    /// vector; `MPos = WPos + WCO`).
    pub fn machine_position(&self, last_wco_mm: [f64; 3]) -> [f64; 3] {
        match self.position {
            Position::Machine(p) => p,
            Position::Work(p) => std::array::from_fn(|i| p[i] + last_wco_mm[i]),
        }
    }

    /// Work position, given the last `WCO:` seen.
    pub fn work_position(&self, last_wco_mm: [f64; 3]) -> [f64; 3] {
        match self.position {
            Position::Machine(p) => std::array::from_fn(|i| p[i] - last_wco_mm[i]),
            Position::Work(p) => p,
        }
    }
}

fn number(text: &str) -> Option<f64> {
    let v: f64 = text.trim().parse().ok()?;
    v.is_finite().then_some(v)
}

fn axes3(text: &str) -> Option<[f64; 3]> {
    let mut it = text.split(',');
    let a = number(it.next()?)?;
    let b = number(it.next()?)?;
    let c = number(it.next()?)?;
    for rest in it {
        number(rest)?;
    }
    Some([a, b, c])
}

fn ints(text: &str) -> Option<Vec<usize>> {
    text.split(',').map(|v| v.trim().parse().ok()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn options() -> ReportOptions {
        ReportOptions {
            machine_position: true,
            buffer_state: true,
            inches: false,
        }
    }

    #[test]
    fn first_report_after_reset_has_wco_and_the_second_has_ov() {
        let mut r = StatusReporter::new();
        let snap = Snapshot::idle_at([1.0, -2.5, 0.0]);
        assert_eq!(
            r.report(&snap, options()),
            "<Idle|MPos:1.000,-2.500,0.000|Bf:15,128|FS:0,0|WCO:0.000,0.000,0.000>\r\n"
        );
        assert_eq!(
            r.report(&snap, options()),
            "<Idle|MPos:1.000,-2.500,0.000|Bf:15,128|FS:0,0|Ov:100,100,100>\r\n"
        );
        assert_eq!(
            r.report(&snap, options()),
            "<Idle|MPos:1.000,-2.500,0.000|Bf:15,128|FS:0,0>\r\n"
        );
    }

    #[test]
    fn wco_repeats_every_10th_report_when_idle_and_30th_when_busy() {
        let mut r = StatusReporter::new();
        let mut snap = Snapshot::idle_at([0.0; 3]);
        let with_wco = |r: &mut StatusReporter, snap: &Snapshot, n: usize| {
            (0..n)
                .filter(|_| r.report(snap, options()).contains("WCO:"))
                .count()
        };
        assert_eq!(with_wco(&mut r, &snap, 100), 10);
        snap.state = MachineState::Run;
        let mut r = StatusReporter::new();
        assert_eq!(with_wco(&mut r, &snap, 90), 3);
    }

    #[test]
    fn changed_overrides_show_in_the_next_report() {
        let mut r = StatusReporter::new();
        let mut snap = Snapshot::idle_at([0.0; 3]);
        snap.state = MachineState::Run;
        for _ in 0..3 {
            r.report(&snap, options());
        }
        snap.overrides.feed_pct = 110;
        assert!(r.report(&snap, options()).contains("|Ov:110,100,100"));
        assert!(!r.report(&snap, options()).contains("|Ov:"));
    }

    #[test]
    fn changed_wco_shows_at_once_and_delays_ov_by_one_report() {
        let mut r = StatusReporter::new();
        let mut snap = Snapshot::idle_at([0.0; 3]);
        snap.state = MachineState::Run;
        for _ in 0..3 {
            r.report(&snap, options());
        }
        snap.wco_mm = [10.0, 0.0, 0.0];
        snap.overrides.rapid_pct = 50;
        let first = r.report(&snap, options());
        assert!(
            first.contains("|WCO:10.000,0.000,0.000") && !first.contains("Ov:"),
            "{first}"
        );
        assert!(r.report(&snap, options()).contains("|Ov:100,50,100"));
    }

    #[test]
    fn work_position_and_no_buffer_field_follow_dollar_10() {
        let mut r = StatusReporter::new();
        let mut snap = Snapshot::idle_at([5.0, 5.0, 5.0]);
        snap.wco_mm = [1.0, 2.0, 3.0];
        let text = r.report(&snap, ReportOptions::from_mask(0, false));
        assert!(
            text.starts_with("<Idle|WPos:4.000,3.000,2.000|FS:0,0|WCO:1.000,2.000,3.000>"),
            "{text}"
        );
    }

    #[test]
    fn states_line_numbers_pins_and_accessories_are_written_as_grbl_writes_them() {
        let mut r = StatusReporter::new();
        let mut snap = Snapshot::idle_at([0.0; 3]);
        r.report(&snap, options());
        snap.state = MachineState::Hold { complete: false };
        snap.line_number = Some(42);
        snap.feed_mm_min = 1234.6;
        snap.spindle_rpm = 8000.0;
        snap.pins.door = true;
        snap.accessories = Accessories {
            spindle_cw: Some(true),
            flood: true,
            mist: false,
        };
        assert_eq!(
            r.report(&snap, options()),
            "<Hold:1|MPos:0.000,0.000,0.000|Bf:15,128|Ln:42|FS:1235,8000|Pn:D|Ov:100,100,100|A:SF>\r\n"
        );
        for (state, text) in [
            (MachineState::Hold { complete: true }, "Hold:0"),
            (MachineState::Door(2), "Door:2"),
            (MachineState::Check, "Check"),
            (MachineState::Home, "Home"),
            (MachineState::Sleep, "Sleep"),
            (MachineState::Jog, "Jog"),
            (MachineState::Alarm, "Alarm"),
        ] {
            assert_eq!(state.name(), text);
            assert_eq!(MachineState::parse(text), Some(state));
        }
    }

    #[test]
    fn parses_grbl_and_grblhal_reports() {
        let r = StatusReport::parse("<Run|MPos:1.000,2.000,3.000|Bf:14,100|Ln:7|FS:500,8000|WCO:0.000,1.500,0.000|Ov:120,50,100|A:CM>").unwrap();
        assert_eq!(r.state, MachineState::Run);
        assert_eq!(r.position, Position::Machine([1.0, 2.0, 3.0]));
        assert_eq!(r.buffer, Some((14, 100)));
        assert_eq!(r.line_number, Some(7));
        assert_eq!((r.feed_mm_min, r.spindle_rpm), (500.0, Some(8000.0)));
        assert_eq!(
            r.overrides,
            Some(Overrides {
                feed_pct: 120,
                rapid_pct: 50,
                spindle_pct: 100
            })
        );
        assert_eq!(
            r.accessories,
            Accessories {
                spindle_cw: Some(false),
                flood: false,
                mist: true
            }
        );
        assert_eq!(r.work_position([0.0, 1.5, 0.0]), [1.0, 0.5, 3.0]);
        let h = StatusReport::parse("<Idle|WPos:0.000,0.000,0.000,0.000|F:0|Pn:XZ|SD:0,|H:0>\r\n")
            .unwrap();
        assert_eq!(h.position, Position::Work([0.0; 3]));
        assert!(h.pins.limit_x && h.pins.limit_z && !h.pins.limit_y);
        assert!(StatusReport::parse("<Idle|FS:0,0>").is_err());
        assert!(StatusReport::parse("<Dancing|MPos:0,0,0>").is_err());
        assert!(StatusReport::parse("Idle|MPos:0,0,0").is_err());
        assert!(StatusReport::parse("<Idle|MPos:0,x,0>").is_err());
    }
}
