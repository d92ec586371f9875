//! Lines a grbl 1.1 server writes, byte for byte as `report.c` writes them
//! (each ends in CR LF).

use crate::codes::{AlarmCode, ErrorCode};
use crate::number::{RPM_DECIMALS, write_axes, write_coord, write_fixed, write_rate};

/// The version in the banner and `$I`.
pub const GRBL_VERSION: &str = "1.1h";

pub const OK: &str = "ok\r\n";

/// The welcome message, written after every soft reset and at start, never
/// at another time (grbl writes an empty line before it).
pub const BANNER: &str = "\r\nGrbl 1.1h ['$' for help]\r\n";

/// `$` help (grbl 1.1h).
pub const HELP: &str =
    "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]\r\n";

pub fn error(code: ErrorCode) -> String {
    format!("error:{}\r\n", code.number())
}

pub fn alarm(code: AlarmCode) -> String {
    format!("ALARM:{}\r\n", code.number())
}

/// grbl's fixed feedback messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Message {
    /// After a hard or soft limit alarm.
    ResetToContinue,
    /// After the banner when starting in alarm.
    AlarmLock,
    /// `$X`
    CautionUnlocked,
    /// `$C` on
    Enabled,
    /// `$C` off
    Disabled,
    CheckDoor,
    CheckLimits,
    /// M2 / M30
    ProgramEnd,
    RestoringDefaults,
    /// `$SLP`
    Sleeping,
}

impl Message {
    pub fn text(self) -> &'static str {
        match self {
            Message::ResetToContinue => "Reset to continue",
            Message::AlarmLock => "'$H'|'$X' to unlock",
            Message::CautionUnlocked => "Caution: Unlocked",
            Message::Enabled => "Enabled",
            Message::Disabled => "Disabled",
            Message::CheckDoor => "Check Door",
            Message::CheckLimits => "Check Limits",
            Message::ProgramEnd => "Pgm End",
            Message::RestoringDefaults => "Restoring defaults",
            Message::Sleeping => "Sleeping",
        }
    }

    pub fn line(self) -> String {
        format!("[MSG:{}]\r\n", self.text())
    }
}

/// `[MSG:text]` for kerf's own messages. Characters that would break the
/// framing (`]`, CR, LF) become spaces; the words grbl senders scan lines for
/// (`ok`, `error`, `ALARM`, `Grbl`) must not appear, so a sender never takes
/// a message for a response: they are refused with `None`.
pub fn custom_message(text: &str) -> Option<String> {
    let clean: String = text
        .chars()
        .map(|c| {
            if matches!(c, ']' | '\r' | '\n') {
                ' '
            } else {
                c
            }
        })
        .collect();
    let has_word = |w: &str| {
        clean.match_indices(w).any(|(i, _)| {
            let before = clean[..i].chars().last();
            let after = clean[i + w.len()..].chars().next();
            !before.is_some_and(|c| c.is_alphanumeric())
                && !after.is_some_and(|c| c.is_alphanumeric())
        })
    };
    if ["ok", "error", "ALARM", "Grbl"].iter().any(|w| has_word(w)) {
        return None;
    }
    Some(format!("[MSG:{clean}]\r\n"))
}

/// The parser state `$G` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct ParserState {
    /// Motion mode: "0", "1", "2", "3", "38.2".."38.5" or "80".
    pub motion: &'static str,
    /// Work coordinate system 54..59.
    pub coord_system: u8,
    /// Plane: 17, 18, 19.
    pub plane: u8,
    pub inches: bool,
    pub incremental: bool,
    pub inverse_time: bool,
    /// M0, M2 or M30 while a program is paused or has ended.
    pub program_flow: Option<u8>,
    /// 3, 4 or 5.
    pub spindle: u8,
    pub mist: bool,
    pub flood: bool,
    pub tool: u32,
    /// Programmed feed in mm/min (printed in the report units).
    pub feed_mm_min: f64,
    pub spindle_rpm: f64,
}

impl Default for ParserState {
    /// grbl's state after a reset.
    fn default() -> Self {
        Self {
            motion: "0",
            coord_system: 54,
            plane: 17,
            inches: false,
            incremental: false,
            inverse_time: false,
            program_flow: None,
            spindle: 5,
            mist: false,
            flood: false,
            tool: 0,
            feed_mm_min: 0.0,
            spindle_rpm: 0.0,
        }
    }
}

impl ParserState {
    /// `[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]` as grbl 1.1h writes it.
    pub fn format(&self, report_inches: bool) -> String {
        let mut out = format!(
            "[GC:G{} G{} G{} G{} G{} G{}",
            self.motion,
            self.coord_system,
            self.plane,
            if self.inches { 20 } else { 21 },
            if self.incremental { 91 } else { 90 },
            if self.inverse_time { 93 } else { 94 },
        );
        if let Some(flow) = self.program_flow {
            out.push_str(&format!(" M{flow}"));
        }
        out.push_str(&format!(" M{}", self.spindle));
        match (self.mist, self.flood) {
            (false, false) => out.push_str(" M9"),
            (mist, flood) => {
                if mist {
                    out.push_str(" M7");
                }
                if flood {
                    out.push_str(" M8");
                }
            }
        }
        out.push_str(&format!(" T{} F", self.tool));
        write_rate(&mut out, self.feed_mm_min, report_inches);
        out.push_str(" S");
        write_fixed(&mut out, self.spindle_rpm, RPM_DECIMALS);
        out.push_str("]\r\n");
        out
    }
}

/// The offsets `$#` reports, mm.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Parameters {
    /// G54..G59.
    pub coord_systems: [[f64; 3]; 6],
    pub g28: [f64; 3],
    pub g30: [f64; 3],
    pub g92: [f64; 3],
    /// Tool length offset.
    pub tlo: f64,
    pub probe: [f64; 3],
    pub probe_succeeded: bool,
}

impl Parameters {
    pub fn format(&self, inches: bool) -> String {
        let mut out = String::with_capacity(320);
        let mut line = |name: &str, v: &[f64]| {
            out.push('[');
            out.push_str(name);
            out.push(':');
            write_axes(&mut out, v, inches);
            out.push_str("]\r\n");
        };
        for (i, c) in self.coord_systems.iter().enumerate() {
            line(&format!("G{}", 54 + i), c);
        }
        line("G28", &self.g28);
        line("G30", &self.g30);
        line("G92", &self.g92);
        out.push_str("[TLO:");
        write_coord(&mut out, self.tlo, inches);
        out.push_str("]\r\n[PRB:");
        write_axes(&mut out, &self.probe, inches);
        out.push_str(if self.probe_succeeded {
            ":1]\r\n"
        } else {
            ":0]\r\n"
        });
        out
    }
}

/// What `$I` reports.
#[derive(Debug, Clone, PartialEq)]
pub struct BuildInfo {
    /// After the version: kerf names itself here (`1.1h.kerf-0.0.0`).
    pub build: String,
    /// The user string of `$I=`.
    pub user: String,
    /// `[OPT:]` codes: V variable spindle, N line numbers, M mist (M7).
    pub options: String,
    pub planner_blocks: usize,
    pub rx_buffer_bytes: usize,
}

impl BuildInfo {
    pub fn kerf(planner_blocks: usize, rx_buffer_bytes: usize) -> Self {
        Self {
            build: format!("kerf-{}", env!("CARGO_PKG_VERSION")),
            user: String::new(),
            options: "VNM".into(),
            planner_blocks,
            rx_buffer_bytes,
        }
    }

    /// `[VER:1.1h.<build>:<user>]` and `[OPT:<codes>,<blocks>,<bytes>]`.
    pub fn format(&self) -> String {
        format!(
            "[VER:{GRBL_VERSION}.{}:{}]\r\n[OPT:{},{},{}]\r\n",
            self.build, self.user, self.options, self.planner_blocks, self.rx_buffer_bytes
        )
    }
}

/// `$N`: the startup lines.
pub fn startup_lines(lines: &[String]) -> String {
    lines
        .iter()
        .enumerate()
        .map(|(i, l)| format!("$N{i}={l}\r\n"))
        .collect()
}

/// `>line:ok` / `>line:error:N` after a startup line ran.
pub fn startup_line_result(line: &str, result: Result<(), ErrorCode>) -> String {
    match result {
        Ok(()) => format!(">{line}:ok\r\n"),
        Err(e) => format!(">{line}:error:{}\r\n", e.number()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn responses_are_grbls_bytes() {
        assert_eq!(OK, "ok\r\n");
        assert_eq!(error(ErrorCode::UnsupportedCommand), "error:20\r\n");
        assert_eq!(alarm(AlarmCode::AbortCycle), "ALARM:3\r\n");
        assert_eq!(BANNER, "\r\nGrbl 1.1h ['$' for help]\r\n");
        assert_eq!(
            Message::CautionUnlocked.line(),
            "[MSG:Caution: Unlocked]\r\n"
        );
        assert_eq!(Message::AlarmLock.line(), "[MSG:'$H'|'$X' to unlock]\r\n");
        assert_eq!(startup_line_result("G20G54", Ok(())), ">G20G54:ok\r\n");
        assert_eq!(
            startup_lines(&["G54".into(), String::new()]),
            "$N0=G54\r\n$N1=\r\n"
        );
    }

    #[test]
    fn parser_state_prints_like_dollar_g() {
        assert_eq!(
            ParserState::default().format(false),
            "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]\r\n"
        );
        let s = ParserState {
            motion: "2",
            coord_system: 55,
            plane: 18,
            inches: true,
            incremental: true,
            program_flow: Some(30),
            spindle: 3,
            mist: true,
            flood: true,
            tool: 4,
            feed_mm_min: 1500.0,
            spindle_rpm: 12000.0,
            ..ParserState::default()
        };
        assert_eq!(
            s.format(false),
            "[GC:G2 G55 G18 G20 G91 G94 M30 M3 M7 M8 T4 F1500 S12000]\r\n"
        );
    }

    #[test]
    fn parameters_print_like_dollar_hash() {
        let mut p = Parameters::default();
        p.coord_systems[0] = [4.0, 0.0, 0.0];
        p.tlo = 1.25;
        let text = p.format(false);
        assert!(text.starts_with("[G54:4.000,0.000,0.000]\r\n[G55:0.000,0.000,0.000]\r\n"));
        assert!(
            text.ends_with(
                "[G92:0.000,0.000,0.000]\r\n[TLO:1.250]\r\n[PRB:0.000,0.000,0.000:0]\r\n"
            )
        );
        assert_eq!(text.matches("\r\n").count(), 11);
    }

    #[test]
    fn build_info_names_kerf_after_the_grbl_version() {
        let text = BuildInfo::kerf(15, 1024).format();
        assert!(text.starts_with("[VER:1.1h.kerf-"), "{text}");
        assert!(text.ends_with(":]\r\n[OPT:VNM,15,1024]\r\n"), "{text}");
    }

    #[test]
    fn custom_messages_never_look_like_responses() {
        assert_eq!(
            custom_message("$110 set to 6000.000 until restart").unwrap(),
            "[MSG:$110 set to 6000.000 until restart]\r\n"
        );
        assert_eq!(custom_message("bad ] \n").unwrap(), "[MSG:bad    ]\r\n");
        assert!(custom_message("it is ok").is_none());
        assert!(custom_message("error here").is_none());
        assert!(custom_message("Grbl says").is_none());
        assert!(custom_message("a broken token").is_some());
    }
}
