//! Realtime commands: single bytes that act at once, wherever they occur in
//! the stream, and never enter the line buffer (grbl 1.1 `config.h`,
//! `serial.c`).
//!
//! Also the override arithmetic of grbl's `protocol.c`, shared by the fake
//! board and the daemon: feed and spindle 10..200 % in steps of 10 and 1,
//! rapids 100 / 50 / 25 %.

/// One realtime command of grbl 1.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Realtime {
    /// 0x18 (ctrl-x).
    SoftReset,
    /// `?`
    StatusReport,
    /// `~`
    CycleStart,
    /// `!`
    FeedHold,
    /// 0x84
    SafetyDoor,
    /// 0x85
    JogCancel,
    /// 0x86 (grbl answers it only when built with DEBUG).
    DebugReport,
    /// 0x90
    FeedOvrReset,
    /// 0x91
    FeedOvrCoarsePlus,
    /// 0x92
    FeedOvrCoarseMinus,
    /// 0x93
    FeedOvrFinePlus,
    /// 0x94
    FeedOvrFineMinus,
    /// 0x95
    RapidOvrReset,
    /// 0x96
    RapidOvrMedium,
    /// 0x97
    RapidOvrLow,
    /// 0x99
    SpindleOvrReset,
    /// 0x9A
    SpindleOvrCoarsePlus,
    /// 0x9B
    SpindleOvrCoarseMinus,
    /// 0x9C
    SpindleOvrFinePlus,
    /// 0x9D
    SpindleOvrFineMinus,
    /// 0x9E (acts only in feed hold)
    SpindleOvrStop,
    /// 0xA0
    CoolantFloodToggle,
    /// 0xA1
    CoolantMistToggle,
}

impl Realtime {
    pub const ALL: [Realtime; 23] = {
        use Realtime::*;
        [
            SoftReset,
            StatusReport,
            CycleStart,
            FeedHold,
            SafetyDoor,
            JogCancel,
            DebugReport,
            FeedOvrReset,
            FeedOvrCoarsePlus,
            FeedOvrCoarseMinus,
            FeedOvrFinePlus,
            FeedOvrFineMinus,
            RapidOvrReset,
            RapidOvrMedium,
            RapidOvrLow,
            SpindleOvrReset,
            SpindleOvrCoarsePlus,
            SpindleOvrCoarseMinus,
            SpindleOvrFinePlus,
            SpindleOvrFineMinus,
            SpindleOvrStop,
            CoolantFloodToggle,
            CoolantMistToggle,
        ]
    };

    /// The byte that carries the command.
    pub fn byte(self) -> u8 {
        use Realtime::*;
        match self {
            SoftReset => 0x18,
            StatusReport => b'?',
            CycleStart => b'~',
            FeedHold => b'!',
            SafetyDoor => 0x84,
            JogCancel => 0x85,
            DebugReport => 0x86,
            FeedOvrReset => 0x90,
            FeedOvrCoarsePlus => 0x91,
            FeedOvrCoarseMinus => 0x92,
            FeedOvrFinePlus => 0x93,
            FeedOvrFineMinus => 0x94,
            RapidOvrReset => 0x95,
            RapidOvrMedium => 0x96,
            RapidOvrLow => 0x97,
            SpindleOvrReset => 0x99,
            SpindleOvrCoarsePlus => 0x9A,
            SpindleOvrCoarseMinus => 0x9B,
            SpindleOvrFinePlus => 0x9C,
            SpindleOvrFineMinus => 0x9D,
            SpindleOvrStop => 0x9E,
            CoolantFloodToggle => 0xA0,
            CoolantMistToggle => 0xA1,
        }
    }

    /// The command a byte carries, if it is one of grbl 1.1's.
    pub fn from_byte(byte: u8) -> Option<Self> {
        use Realtime::*;
        Some(match byte {
            0x18 => SoftReset,
            b'?' => StatusReport,
            b'~' => CycleStart,
            b'!' => FeedHold,
            0x84 => SafetyDoor,
            0x85 => JogCancel,
            0x86 => DebugReport,
            0x90 => FeedOvrReset,
            0x91 => FeedOvrCoarsePlus,
            0x92 => FeedOvrCoarseMinus,
            0x93 => FeedOvrFinePlus,
            0x94 => FeedOvrFineMinus,
            0x95 => RapidOvrReset,
            0x96 => RapidOvrMedium,
            0x97 => RapidOvrLow,
            0x99 => SpindleOvrReset,
            0x9A => SpindleOvrCoarsePlus,
            0x9B => SpindleOvrCoarseMinus,
            0x9C => SpindleOvrFinePlus,
            0x9D => SpindleOvrFineMinus,
            0x9E => SpindleOvrStop,
            0xA0 => CoolantFloodToggle,
            0xA1 => CoolantMistToggle,
            _ => return None,
        })
    }

    /// A short name for logs and command lines.
    pub fn name(self) -> &'static str {
        use Realtime::*;
        match self {
            SoftReset => "soft-reset",
            StatusReport => "status",
            CycleStart => "resume",
            FeedHold => "hold",
            SafetyDoor => "safety-door",
            JogCancel => "jog-cancel",
            DebugReport => "debug-report",
            FeedOvrReset => "feed-100",
            FeedOvrCoarsePlus => "feed+10",
            FeedOvrCoarseMinus => "feed-10",
            FeedOvrFinePlus => "feed+1",
            FeedOvrFineMinus => "feed-1",
            RapidOvrReset => "rapid-100",
            RapidOvrMedium => "rapid-50",
            RapidOvrLow => "rapid-25",
            SpindleOvrReset => "spindle-100",
            SpindleOvrCoarsePlus => "spindle+10",
            SpindleOvrCoarseMinus => "spindle-10",
            SpindleOvrFinePlus => "spindle+1",
            SpindleOvrFineMinus => "spindle-1",
            SpindleOvrStop => "spindle-stop",
            CoolantFloodToggle => "flood-toggle",
            CoolantMistToggle => "mist-toggle",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|r| r.name() == name)
    }

    /// True for the feed, rapid and spindle override commands (0x90-0x9D).
    pub fn is_override(self) -> bool {
        (0x90..=0x9D).contains(&self.byte())
    }
}

/// The override values of grbl 1.1, in percent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Overrides {
    pub feed_pct: u8,
    pub rapid_pct: u8,
    pub spindle_pct: u8,
}

impl Default for Overrides {
    fn default() -> Self {
        Self {
            feed_pct: 100,
            rapid_pct: 100,
            spindle_pct: 100,
        }
    }
}

/// grbl's `MIN_FEED_RATE_OVERRIDE` and friends (config.h defaults).
pub const OVERRIDE_MIN_PCT: u8 = 10;
pub const OVERRIDE_MAX_PCT: u8 = 200;
pub const RAPID_MEDIUM_PCT: u8 = 50;
pub const RAPID_LOW_PCT: u8 = 25;

impl Overrides {
    /// Applies an override command as grbl does; returns true when a value
    /// changed (grbl then shows `Ov:` in the next status report). Commands
    /// that are not overrides change nothing.
    pub fn apply(&mut self, command: Realtime) -> bool {
        use Realtime::*;
        let before = *self;
        let step = |v: u8, d: i16| -> u8 {
            (i16::from(v) + d).clamp(i16::from(OVERRIDE_MIN_PCT), i16::from(OVERRIDE_MAX_PCT)) as u8
        };
        match command {
            FeedOvrReset => self.feed_pct = 100,
            FeedOvrCoarsePlus => self.feed_pct = step(self.feed_pct, 10),
            FeedOvrCoarseMinus => self.feed_pct = step(self.feed_pct, -10),
            FeedOvrFinePlus => self.feed_pct = step(self.feed_pct, 1),
            FeedOvrFineMinus => self.feed_pct = step(self.feed_pct, -1),
            RapidOvrReset => self.rapid_pct = 100,
            RapidOvrMedium => self.rapid_pct = RAPID_MEDIUM_PCT,
            RapidOvrLow => self.rapid_pct = RAPID_LOW_PCT,
            SpindleOvrReset => self.spindle_pct = 100,
            SpindleOvrCoarsePlus => self.spindle_pct = step(self.spindle_pct, 10),
            SpindleOvrCoarseMinus => self.spindle_pct = step(self.spindle_pct, -10),
            SpindleOvrFinePlus => self.spindle_pct = step(self.spindle_pct, 1),
            SpindleOvrFineMinus => self.spindle_pct = step(self.spindle_pct, -1),
            _ => {}
        }
        *self != before
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_command_round_trips_through_its_byte_and_name() {
        for r in Realtime::ALL {
            assert_eq!(Realtime::from_byte(r.byte()), Some(r));
            assert_eq!(Realtime::from_name(r.name()), Some(r));
        }
    }

    #[test]
    fn only_grbl_bytes_are_realtime() {
        let count = (0u8..=255)
            .filter(|b| Realtime::from_byte(*b).is_some())
            .count();
        assert_eq!(count, Realtime::ALL.len());
        for b in [0x80, 0x83, 0x87, 0x98, 0x9F, 0xA2, 0xFF, b'\n', b'G'] {
            assert_eq!(Realtime::from_byte(b), None, "{b:#x}");
        }
    }

    #[test]
    fn feed_override_clamps_to_10_and_200_percent() {
        let mut o = Overrides::default();
        for _ in 0..20 {
            o.apply(Realtime::FeedOvrCoarsePlus);
        }
        assert_eq!(o.feed_pct, 200);
        assert!(!o.apply(Realtime::FeedOvrFinePlus));
        for _ in 0..30 {
            o.apply(Realtime::FeedOvrCoarseMinus);
        }
        assert_eq!(o.feed_pct, 10);
        assert!(o.apply(Realtime::FeedOvrFinePlus));
        assert_eq!(o.feed_pct, 11);
        assert!(o.apply(Realtime::FeedOvrReset));
        assert_eq!(o, Overrides::default());
    }

    #[test]
    fn rapid_override_takes_three_values() {
        let mut o = Overrides::default();
        assert!(o.apply(Realtime::RapidOvrLow));
        assert_eq!(o.rapid_pct, 25);
        assert!(o.apply(Realtime::RapidOvrMedium));
        assert_eq!(o.rapid_pct, 50);
        assert!(!o.apply(Realtime::RapidOvrMedium));
        assert!(!o.apply(Realtime::FeedHold));
    }
}
