//! grbl's `$` settings, mapped from kerf's machine configuration.
//!
//! `$$` prints them in grbl 1.1h's order; `$N=V` writes one with grbl's checks
//! (`settings.c`) and changes the running value; [`Settings::apply_to`] carries
//! the kerf-backed ones back into a [`kerf_config::Config`].

use crate::codes::ErrorCode;
use crate::number::{RPM_DECIMALS, SETTING_DECIMALS, write_fixed};
use kerf_config::Config;

/// How grbl prints a setting's value.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// `report_util_uint8_setting`: an integer 0..255.
    Int,
    /// `report_util_float_setting` with this many decimals.
    Float(u8),
}

/// Every setting grbl 1.1h prints, in its order, with the default value of
/// grbl's `defaults.h` (DEFAULTS_GENERIC).
const TABLE: [(u16, Kind, f64); 34] = [
    (0, Kind::Int, 10.0),
    (1, Kind::Int, 25.0),
    (2, Kind::Int, 0.0),
    (3, Kind::Int, 0.0),
    (4, Kind::Int, 0.0),
    (5, Kind::Int, 0.0),
    (6, Kind::Int, 0.0),
    (10, Kind::Int, 1.0),
    (11, Kind::Float(SETTING_DECIMALS), 0.010),
    (12, Kind::Float(SETTING_DECIMALS), 0.002),
    (13, Kind::Int, 0.0),
    (20, Kind::Int, 0.0),
    (21, Kind::Int, 0.0),
    (22, Kind::Int, 0.0),
    (23, Kind::Int, 0.0),
    (24, Kind::Float(SETTING_DECIMALS), 25.0),
    (25, Kind::Float(SETTING_DECIMALS), 500.0),
    (26, Kind::Int, 250.0),
    (27, Kind::Float(SETTING_DECIMALS), 1.0),
    (30, Kind::Float(RPM_DECIMALS), 1000.0),
    (31, Kind::Float(RPM_DECIMALS), 0.0),
    (32, Kind::Int, 0.0),
    (100, Kind::Float(SETTING_DECIMALS), 250.0),
    (101, Kind::Float(SETTING_DECIMALS), 250.0),
    (102, Kind::Float(SETTING_DECIMALS), 250.0),
    (110, Kind::Float(SETTING_DECIMALS), 500.0),
    (111, Kind::Float(SETTING_DECIMALS), 500.0),
    (112, Kind::Float(SETTING_DECIMALS), 500.0),
    (120, Kind::Float(SETTING_DECIMALS), 10.0),
    (121, Kind::Float(SETTING_DECIMALS), 10.0),
    (122, Kind::Float(SETTING_DECIMALS), 10.0),
    (130, Kind::Float(SETTING_DECIMALS), 200.0),
    (131, Kind::Float(SETTING_DECIMALS), 200.0),
    (132, Kind::Float(SETTING_DECIMALS), 200.0),
];

/// The `$` settings table with its running values.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    values: [f64; TABLE.len()],
}

impl Default for Settings {
    /// grbl 1.1h's defaults (what a freshly flashed board prints).
    fn default() -> Self {
        Self {
            values: TABLE.map(|(_, _, v)| v),
        }
    }
}

/// What a successful `$N=V` write changed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SettingChange {
    pub id: u16,
    pub old: f64,
    pub new: f64,
    /// True when the setting comes from kerf's machine configuration, so the
    /// running machine (planner limits, tolerances) changes with it.
    pub machine: bool,
}

/// Settings that mirror kerf's configuration: $11, $12, $100-$102,
/// $110-$112, $120-$122, $130-$132.
pub fn is_machine_setting(id: u16) -> bool {
    matches!(id, 11 | 12 | 100..=102 | 110..=112 | 120..=122 | 130..=132)
}

impl Settings {
    /// The table for kerf's machine: $11 corner tolerance, $12 chord
    /// tolerance, $100-$102 steps/mm, $110-$112 max rate (mm/min),
    /// $120-$122 acceleration (mm/s^2), $130-$132 travel (max - min, mm) of
    /// the first three axes. The rest are grbl's defaults except where kerf
    /// behaves otherwise: $10=3 (`Bf:` is reported), $20=1 (kerf checks every
    /// target against the travel), $22=1 (`$H` is available).
    pub fn from_config(config: &Config) -> Self {
        let mut s = Self::default();
        s.set(10, 3.0);
        s.set(20, 1.0);
        s.set(22, 1.0);
        s.set(11, config.corner_tolerance_mm);
        s.set(12, config.chord_tolerance_mm);
        for (i, axis) in config.axes.iter().take(3).enumerate() {
            let i = i as u16;
            s.set(100 + i, axis.steps_per_mm);
            s.set(110 + i, axis.max_velocity_mm_s * 60.0);
            s.set(120 + i, axis.max_accel_mm_s2);
            s.set(130 + i, axis.travel_mm[1] - axis.travel_mm[0]);
        }
        s
    }

    /// A board's own table, as its `$$` printed it (grbl's defaults for
    /// what it did not print; ids grbl 1.1h does not have are left out):
    /// what kerfd shows in front of a grbl board.
    pub fn from_board(board: &crate::board::BoardSettings) -> Self {
        let mut s = Self::default();
        for (id, v) in board.iter() {
            s.set(id, v);
        }
        s
    }

    fn index(id: u16) -> Option<usize> {
        TABLE.iter().position(|(n, _, _)| *n == id)
    }

    fn set(&mut self, id: u16, value: f64) {
        if let Some(i) = Self::index(id) {
            self.values[i] = value;
        }
    }

    /// The running value of `$id`.
    pub fn get(&self, id: u16) -> Option<f64> {
        Self::index(id).map(|i| self.values[i])
    }

    /// Setting ids in `$$` order.
    pub fn ids() -> impl Iterator<Item = u16> {
        TABLE.iter().map(|(n, _, _)| *n)
    }

    /// `$10`, the status report mask.
    pub fn report_mask(&self) -> u8 {
        self.get(10).unwrap_or(1.0) as u8
    }

    /// `$13`, report in inches.
    pub fn report_inches(&self) -> bool {
        self.get(13).unwrap_or(0.0) != 0.0
    }

    /// `$$`: every setting as `$N=V`, CR LF after each (the `ok` is the
    /// caller's).
    pub fn format(&self) -> String {
        let mut out = String::with_capacity(512);
        for (i, (id, kind, _)) in TABLE.iter().enumerate() {
            out.push('$');
            out.push_str(&id.to_string());
            out.push('=');
            match kind {
                Kind::Int => out.push_str(&((self.values[i] as i64).clamp(0, 255)).to_string()),
                Kind::Float(d) => write_fixed(&mut out, self.values[i], *d),
            }
            out.push_str("\r\n");
        }
        out
    }

    /// `$id=value` with grbl's checks: a negative value is `error:4`, `$0`
    /// below 3 us `error:6`, `$20=1` without homing `error:10`, an unknown
    /// id `error:3`. Integer settings keep the truncated value, as grbl does.
    pub fn write(&mut self, id: u16, value: f64) -> Result<SettingChange, ErrorCode> {
        if !value.is_finite() {
            return Err(ErrorCode::BadNumberFormat);
        }
        if value < 0.0 {
            return Err(ErrorCode::NegativeValue);
        }
        let i = Self::index(id).ok_or(ErrorCode::InvalidStatement)?;
        let kind = TABLE[i].1;
        let value = match kind {
            Kind::Int => (value.trunc() as u64 % 256) as f64,
            Kind::Float(_) => value,
        };
        match id {
            0 if value < 3.0 => return Err(ErrorCode::SettingStepPulseMin),
            20 if value != 0.0 && self.get(22) == Some(0.0) => {
                return Err(ErrorCode::SoftLimitError);
            }
            100..=102 | 110..=112 if value == 0.0 => return Err(ErrorCode::InvalidStatement),
            120..=122 | 130..=132 if value == 0.0 => return Err(ErrorCode::InvalidStatement),
            _ => {}
        }
        let old = self.values[i];
        self.values[i] = value;
        if id == 22 && value == 0.0 {
            // grbl: disabling homing forces soft limits off.
            self.set(20, 0.0);
        }
        Ok(SettingChange {
            id,
            old,
            new: value,
            machine: is_machine_setting(id),
        })
    }

    /// Carries the kerf-backed settings into a configuration: tolerances,
    /// steps/mm, max velocity (from mm/min), acceleration, and travel (the
    /// minimum stays, the maximum becomes min + $13x).
    pub fn apply_to(&self, config: &mut Config) {
        let get = |id| self.get(id).unwrap_or(0.0);
        config.corner_tolerance_mm = get(11);
        config.chord_tolerance_mm = get(12);
        for (i, axis) in config.axes.iter_mut().take(3).enumerate() {
            let i = i as u16;
            axis.steps_per_mm = get(100 + i);
            axis.max_velocity_mm_s = get(110 + i) / 60.0;
            axis.max_accel_mm_s2 = get(120 + i);
            axis.travel_mm[1] = axis.travel_mm[0] + get(130 + i);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_print_as_grbl_1_1h_prints_them() {
        let text = Settings::default().format();
        let lines: Vec<&str> = text.split("\r\n").collect();
        assert_eq!(
            &lines[..8],
            [
                "$0=10", "$1=25", "$2=0", "$3=0", "$4=0", "$5=0", "$6=0", "$10=1"
            ]
        );
        assert!(text.contains("$11=0.010\r\n$12=0.002\r\n$13=0\r\n"));
        assert!(
            text.contains("$26=250\r\n$27=1.000\r\n$30=1000\r\n$31=0\r\n$32=0\r\n$100=250.000\r\n")
        );
        assert!(text.ends_with("$132=200.000\r\n"));
        assert_eq!(lines.len(), 35);
    }

    #[test]
    fn the_table_maps_kerf_config() {
        let s = Settings::from_config(&Config::builtin());
        let text = s.format();
        for line in [
            "$10=3",
            "$11=0.010",
            "$12=0.001",
            "$20=1",
            "$22=1",
            "$100=800.000",
            "$110=12000.000",
            "$112=6000.000",
            "$120=2000.000",
            "$122=1000.000",
            "$130=400.000",
            "$132=200.000",
        ] {
            assert!(
                text.contains(&format!("{line}\r\n")),
                "{line} missing from\n{text}"
            );
        }
    }

    #[test]
    fn writes_change_the_running_value_and_the_config() {
        let base = Config::builtin();
        let mut s = Settings::from_config(&base);
        let change = s.write(110, 6000.0).unwrap();
        assert_eq!(
            (change.old, change.new, change.machine),
            (12000.0, 6000.0, true)
        );
        s.write(12, 0.002).unwrap();
        s.write(130, 300.0).unwrap();
        let mut config = base.clone();
        s.apply_to(&mut config);
        assert_eq!(config.axes[0].max_velocity_mm_s, 100.0);
        assert_eq!(config.chord_tolerance_mm, 0.002);
        assert_eq!(config.axes[0].travel_mm, [-200.0, 100.0]);
        assert!(!s.write(1, 255.0).unwrap().machine);
    }

    #[test]
    fn writes_are_checked_as_grbl_checks_them() {
        let mut s = Settings::default();
        assert_eq!(s.write(1, -1.0), Err(ErrorCode::NegativeValue));
        assert_eq!(s.write(0, 2.0), Err(ErrorCode::SettingStepPulseMin));
        assert_eq!(s.write(20, 1.0), Err(ErrorCode::SoftLimitError));
        assert_eq!(s.write(7, 1.0), Err(ErrorCode::InvalidStatement));
        assert_eq!(s.write(103, 1.0), Err(ErrorCode::InvalidStatement));
        s.write(22, 1.0).unwrap();
        s.write(20, 1.0).unwrap();
        s.write(22, 0.0).unwrap();
        assert_eq!(s.get(20), Some(0.0));
        s.write(1, 25.9).unwrap();
        assert_eq!(s.get(1), Some(25.0));
    }
}
