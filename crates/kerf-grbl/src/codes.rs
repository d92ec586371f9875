//! grbl 1.1's error and alarm codes, numbered and worded as gnea/grbl's
//! `doc/csv/error_codes_en_US.csv` and `alarm_codes_en_US.csv` number them.

/// The `N` of an `error:N` response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ErrorCode {
    ExpectedCommandLetter = 1,
    BadNumberFormat = 2,
    InvalidStatement = 3,
    NegativeValue = 4,
    SettingDisabled = 5,
    SettingStepPulseMin = 6,
    SettingReadFail = 7,
    IdleError = 8,
    SystemGcLock = 9,
    SoftLimitError = 10,
    Overflow = 11,
    MaxStepRateExceeded = 12,
    CheckDoor = 13,
    LineLengthExceeded = 14,
    TravelExceeded = 15,
    InvalidJogCommand = 16,
    SettingDisabledLaser = 17,
    UnsupportedCommand = 20,
    ModalGroupViolation = 21,
    UndefinedFeedRate = 22,
    CommandValueNotInteger = 23,
    AxisCommandConflict = 24,
    WordRepeated = 25,
    NoAxisWords = 26,
    InvalidLineNumber = 27,
    ValueWordMissing = 28,
    UnsupportedCoordSys = 29,
    G53InvalidMotionMode = 30,
    AxisWordsExist = 31,
    NoAxisWordsInPlane = 32,
    InvalidTarget = 33,
    ArcRadiusError = 34,
    NoOffsetsInPlane = 35,
    UnusedWords = 36,
    G43DynamicAxisError = 37,
    MaxValueExceeded = 38,
}

impl ErrorCode {
    pub const ALL: [ErrorCode; 36] = {
        use ErrorCode::*;
        [
            ExpectedCommandLetter,
            BadNumberFormat,
            InvalidStatement,
            NegativeValue,
            SettingDisabled,
            SettingStepPulseMin,
            SettingReadFail,
            IdleError,
            SystemGcLock,
            SoftLimitError,
            Overflow,
            MaxStepRateExceeded,
            CheckDoor,
            LineLengthExceeded,
            TravelExceeded,
            InvalidJogCommand,
            SettingDisabledLaser,
            UnsupportedCommand,
            ModalGroupViolation,
            UndefinedFeedRate,
            CommandValueNotInteger,
            AxisCommandConflict,
            WordRepeated,
            NoAxisWords,
            InvalidLineNumber,
            ValueWordMissing,
            UnsupportedCoordSys,
            G53InvalidMotionMode,
            AxisWordsExist,
            NoAxisWordsInPlane,
            InvalidTarget,
            ArcRadiusError,
            NoOffsetsInPlane,
            UnusedWords,
            G43DynamicAxisError,
            MaxValueExceeded,
        ]
    };

    pub fn number(self) -> u8 {
        self as u8
    }

    pub fn from_number(n: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.number() == n)
    }

    /// The description column of grbl's error code table.
    pub fn description(self) -> &'static str {
        use ErrorCode::*;
        match self {
            ExpectedCommandLetter => {
                "G-code words consist of a letter and a value. Letter was not found."
            }
            BadNumberFormat => {
                "Missing the expected G-code word value or numeric value format is not valid."
            }
            InvalidStatement => "Grbl '$' system command was not recognized or supported.",
            NegativeValue => "Negative value received for an expected positive value.",
            SettingDisabled => "Homing cycle failure. Homing is not enabled via settings.",
            SettingStepPulseMin => "Minimum step pulse time must be greater than 3usec.",
            SettingReadFail => {
                "An EEPROM read failed. Auto-restoring affected EEPROM to default values."
            }
            IdleError => {
                "Grbl '$' command cannot be used unless Grbl is IDLE. Ensures smooth operation during a job."
            }
            SystemGcLock => "G-code commands are locked out during alarm or jog state.",
            SoftLimitError => "Soft limits cannot be enabled without homing also enabled.",
            Overflow => "Max characters per line exceeded. Received command line was not executed.",
            MaxStepRateExceeded => {
                "Grbl '$' setting value cause the step rate to exceed the maximum supported."
            }
            CheckDoor => "Safety door detected as opened and door state initiated.",
            LineLengthExceeded => {
                "Build info or startup line exceeded EEPROM line length limit. Line not stored."
            }
            TravelExceeded => "Jog target exceeds machine travel. Jog command has been ignored.",
            InvalidJogCommand => "Jog command has no '=' or contains prohibited g-code.",
            SettingDisabledLaser => "Laser mode requires PWM output.",
            UnsupportedCommand => "Unsupported or invalid g-code command found in block.",
            ModalGroupViolation => {
                "More than one g-code command from same modal group found in block."
            }
            UndefinedFeedRate => "Feed rate has not yet been set or is undefined.",
            CommandValueNotInteger => "G-code command in block requires an integer value.",
            AxisCommandConflict => {
                "More than one g-code command that requires axis words found in block."
            }
            WordRepeated => "Repeated g-code word found in block.",
            NoAxisWords => {
                "No axis words found in block for g-code command or current modal state which requires them."
            }
            InvalidLineNumber => "Line number value is invalid.",
            ValueWordMissing => "G-code command is missing a required value word.",
            UnsupportedCoordSys => "G59.x work coordinate systems are not supported.",
            G53InvalidMotionMode => "G53 only allowed with G0 and G1 motion modes.",
            AxisWordsExist => {
                "Axis words found in block when no command or current modal state uses them."
            }
            NoAxisWordsInPlane => "G2 and G3 arcs require at least one in-plane axis word.",
            InvalidTarget => "Motion command target is invalid.",
            ArcRadiusError => "Arc radius value is invalid.",
            NoOffsetsInPlane => "G2 and G3 arcs require at least one in-plane offset word.",
            UnusedWords => "Unused value words found in block.",
            G43DynamicAxisError => {
                "G43.1 dynamic tool length offset is not assigned to configured tool length axis."
            }
            MaxValueExceeded => "Tool number greater than max supported value.",
        }
    }
}

impl std::fmt::Display for ErrorCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "error:{} ({})", self.number(), self.description())
    }
}

/// The `N` of an `ALARM:N` push message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum AlarmCode {
    HardLimit = 1,
    SoftLimit = 2,
    AbortCycle = 3,
    ProbeFailInitial = 4,
    ProbeFailContact = 5,
    HomingFailReset = 6,
    HomingFailDoor = 7,
    HomingFailPulloff = 8,
    HomingFailApproach = 9,
    HomingFailDualApproach = 10,
}

impl AlarmCode {
    pub const ALL: [AlarmCode; 10] = {
        use AlarmCode::*;
        [
            HardLimit,
            SoftLimit,
            AbortCycle,
            ProbeFailInitial,
            ProbeFailContact,
            HomingFailReset,
            HomingFailDoor,
            HomingFailPulloff,
            HomingFailApproach,
            HomingFailDualApproach,
        ]
    };

    pub fn number(self) -> u8 {
        self as u8
    }

    pub fn from_number(n: u8) -> Option<Self> {
        Self::ALL.into_iter().find(|c| c.number() == n)
    }

    /// The description column of grbl's alarm code table.
    pub fn description(self) -> &'static str {
        use AlarmCode::*;
        match self {
            HardLimit => {
                "Hard limit has been triggered. Machine position is likely lost due to sudden halt. Re-homing is highly recommended."
            }
            SoftLimit => {
                "Soft limit alarm. G-code motion target exceeds machine travel. Machine position retained. Alarm may be safely unlocked."
            }
            AbortCycle => {
                "Reset while in motion. Machine position is likely lost due to sudden halt. Re-homing is highly recommended."
            }
            ProbeFailInitial => {
                "Probe fail. Probe is not in the expected initial state before starting probe cycle when G38.2 and G38.3 is not triggered and G38.4 and G38.5 is triggered."
            }
            ProbeFailContact => {
                "Probe fail. Probe did not contact the workpiece within the programmed travel for G38.2 and G38.4."
            }
            HomingFailReset => "Homing fail. The active homing cycle was reset.",
            HomingFailDoor => "Homing fail. Safety door was opened during homing cycle.",
            HomingFailPulloff => {
                "Homing fail. Pull off travel failed to clear limit switch. Try increasing pull-off setting or check wiring."
            }
            HomingFailApproach => {
                "Homing fail. Could not find limit switch within search distances. Try increasing max travel, decreasing pull-off distance, or check wiring."
            }
            HomingFailDualApproach => {
                "Homing fail. Second dual axis limit switch failed to trigger within configured search distance after first. Try increasing trigger fail distance or check wiring."
            }
        }
    }
}

impl std::fmt::Display for AlarmCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ALARM:{} ({})", self.number(), self.description())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn error_numbers_round_trip_and_skip_18_and_19() {
        for code in ErrorCode::ALL {
            assert_eq!(ErrorCode::from_number(code.number()), Some(code));
        }
        assert_eq!(ErrorCode::from_number(18), None);
        assert_eq!(ErrorCode::from_number(19), None);
        assert_eq!(ErrorCode::from_number(39), None);
        assert_eq!(ErrorCode::UnsupportedCommand.number(), 20);
        assert_eq!(ErrorCode::MaxValueExceeded.number(), 38);
    }

    #[test]
    fn alarm_numbers_round_trip() {
        for code in AlarmCode::ALL {
            assert_eq!(AlarmCode::from_number(code.number()), Some(code));
        }
        assert_eq!(AlarmCode::from_number(0), None);
        assert_eq!(AlarmCode::from_number(11), None);
    }
}
