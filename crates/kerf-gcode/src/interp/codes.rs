//! G and M codes by name, their modal groups, and the words of a block sorted
//! by what reads them.
//!
//! The names follow LinuxCNC's interpreter (`enum GCodes` in
//! `src/emc/rs274ngc/interp_internal.hh`): a G code is its number times ten,
//! so `G_5_2` is G5.2 and `G_53` is G53. Group numbers follow the RS274NGC
//! standard's modal groups (LinuxCNC's `GM_*`).

use std::fmt;

use crate::block::Block;
use crate::error::{Error, ErrorKind};

/// A G code: its number times ten (G5.2 is 52, G53 is 530), as LinuxCNC's
/// interpreter keeps it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GCode(u16);

impl GCode {
    /// The code whose number times ten is `x10`.
    pub const fn from_x10(x10: u16) -> Self {
        GCode(x10)
    }
    /// The code's number times ten.
    pub const fn x10(self) -> u16 {
        self.0
    }
    /// The code of a `G` word's value, if it has at most one decimal.
    pub fn from_value(value: f64) -> Option<Self> {
        code_x10(value).map(GCode)
    }
}

impl fmt::Display for GCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_multiple_of(10) {
            write!(f, "G{}", self.0 / 10)
        } else {
            write!(f, "G{}.{}", self.0 / 10, self.0 % 10)
        }
    }
}

macro_rules! g_codes {
    ($($name:ident = $x10:expr),* $(,)?) => {
        $(#[doc = concat!("`", stringify!($name), "` (", stringify!($x10), " / 10)")]
        pub const $name: GCode = GCode($x10);)*
    };
}

g_codes! {
    G_0 = 0, G_1 = 10, G_2 = 20, G_3 = 30, G_4 = 40,
    G_5 = 50, G_5_1 = 51, G_5_2 = 52, G_5_3 = 53,
    G_6_1 = 61, G_6_2 = 62, G_6_3 = 63, G_7 = 70, G_8 = 80,
    G_10 = 100, G_15 = 150, G_16 = 160,
    G_17 = 170, G_18 = 180, G_19 = 190, G_20 = 200, G_21 = 210,
    G_28 = 280, G_28_1 = 281, G_30 = 300, G_30_1 = 301,
    G_33 = 330, G_33_1 = 331,
    G_38_2 = 382, G_38_3 = 383, G_38_4 = 384, G_38_5 = 385,
    G_40 = 400, G_41 = 410, G_41_1 = 411, G_42 = 420, G_42_1 = 421,
    G_43 = 430, G_43_1 = 431, G_43_2 = 432, G_49 = 490,
    G_50 = 500, G_51 = 510, G_52 = 520, G_53 = 530,
    G_54 = 540, G_55 = 550, G_56 = 560, G_57 = 570, G_58 = 580, G_59 = 590,
    G_59_1 = 591, G_59_2 = 592, G_59_3 = 593,
    G_61 = 610, G_61_1 = 611, G_64 = 640, G_68 = 680, G_69 = 690,
    G_70 = 700, G_71 = 710, G_72 = 720, G_73 = 730, G_74 = 740, G_76 = 760,
    G_80 = 800, G_81 = 810, G_82 = 820, G_83 = 830, G_84 = 840, G_85 = 850,
    G_86 = 860, G_87 = 870, G_88 = 880, G_89 = 890,
    G_90 = 900, G_90_1 = 901, G_91 = 910, G_91_1 = 911,
    G_92 = 920, G_92_1 = 921, G_92_2 = 922, G_92_3 = 923,
    G_93 = 930, G_94 = 940, G_95 = 950, G_96 = 960, G_97 = 970, G_98 = 980, G_99 = 990,
}

/// An M code (a whole number).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct MCode(u16);

impl MCode {
    pub const fn new(number: u16) -> Self {
        MCode(number)
    }
    pub const fn number(self) -> u16 {
        self.0
    }
}

impl fmt::Display for MCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "M{}", self.0)
    }
}

macro_rules! m_codes {
    ($($name:ident = $n:expr),* $(,)?) => {
        $(#[doc = concat!("`", stringify!($name), "`")]
        pub const $name: MCode = MCode($n);)*
    };
}

m_codes! {
    M_0 = 0, M_1 = 1, M_2 = 2, M_3 = 3, M_4 = 4, M_5 = 5, M_6 = 6,
    M_7 = 7, M_8 = 8, M_9 = 9, M_30 = 30, M_60 = 60, M_61 = 61,
    M_62 = 62, M_63 = 63, M_64 = 64, M_65 = 65, M_66 = 66, M_67 = 67, M_68 = 68,
    M_70 = 70, M_71 = 71, M_72 = 72, M_73 = 73,
}

/// The G modal groups, as indices into [`Codes::g`].
pub mod group {
    /// Group 0, non-modal: G4 G10 G28 G30 G52 G53 G92...
    pub const MODAL_0: usize = 0;
    /// Group 1, motion.
    pub const MOTION: usize = 1;
    /// Group 2, plane selection.
    pub const PLANE: usize = 2;
    /// Group 3, distance mode.
    pub const DISTANCE: usize = 3;
    /// Group 4, arc (IJK) distance mode.
    pub const ARC_DISTANCE: usize = 4;
    /// Group 5, feed rate mode.
    pub const FEED_MODE: usize = 5;
    /// Group 6, units.
    pub const UNITS: usize = 6;
    /// Group 7, cutter radius compensation.
    pub const CUTTER_COMP: usize = 7;
    /// Group 8, tool length offset.
    pub const TOOL_LENGTH: usize = 8;
    /// Group 12, coordinate system.
    pub const COORD_SYSTEM: usize = 9;
    /// Group 13, path control.
    pub const CONTROL_MODE: usize = 10;
    /// Group 10, canned cycle return mode.
    pub const RETRACT_MODE: usize = 11;
    /// Group 14, spindle speed mode.
    pub const SPINDLE_MODE: usize = 12;
    /// How many groups [`Codes::g`](super::Codes::g) holds.
    pub const COUNT: usize = 13;
    /// Names in messages, by index.
    pub const NAMES: [&str; COUNT] = [
        "non-modal: G4 G10 G28 G30 G52 G53 G92",
        "motion",
        "plane",
        "distance mode",
        "arc distance mode",
        "feed rate mode",
        "units",
        "cutter compensation",
        "tool length offset",
        "work offset",
        "path control",
        "canned cycle return mode",
        "spindle speed mode",
    ];
}

/// The M groups, as indices into [`Codes::m`] (LinuxCNC's numbering in
/// the comments).
pub mod m_group {
    /// Group 4: stopping (M0 M1 M2 M30 M60).
    pub const STOP: usize = 0;
    /// Group 6: tool change (M6 M61).
    pub const TOOL_CHANGE: usize = 1;
    /// Group 7: spindle (M3 M4 M5) and, as in LinuxCNC, the modal state
    /// M70-M73.
    pub const SPINDLE: usize = 2;
    /// Group 8: coolant (M7 M8 M9).
    pub const COOLANT: usize = 3;
    /// Group 5: I/O (M62-M68).
    pub const IO: usize = 4;
    pub const COUNT: usize = 5;
    pub const NAMES: [&str; COUNT] = ["stopping", "tool change", "spindle", "coolant", "I/O"];
}

/// The G code's modal group, or why it is refused.
pub fn g_group(code: GCode) -> Result<usize, ErrorKind> {
    use group::*;
    let unsupported = |what: &str| {
        Err(ErrorKind::Unsupported {
            what: format!("{code} ({what})"),
        })
    };
    match code {
        G_0 | G_1 | G_2 | G_3 | G_5_2 | G_5_3 | G_6_2 | G_80 => Ok(MOTION),
        G_38_2 | G_38_3 | G_38_4 | G_38_5 => Ok(MOTION),
        G_73 | G_74 | G_81 | G_82 | G_83 | G_84 | G_85 | G_86 | G_87 | G_88 | G_89 => Ok(MOTION),
        G_4 | G_10 | G_28 | G_28_1 | G_30 | G_30_1 | G_52 | G_53 | G_92 | G_92_1 | G_92_2
        | G_92_3 => Ok(MODAL_0),
        G_17 | G_18 | G_19 => Ok(PLANE),
        G_90 | G_91 => Ok(DISTANCE),
        G_90_1 | G_91_1 => Ok(ARC_DISTANCE),
        G_93 | G_94 | G_95 => Ok(FEED_MODE),
        G_20 | G_21 => Ok(UNITS),
        G_40 | G_41 | G_41_1 | G_42 | G_42_1 => Ok(CUTTER_COMP),
        G_43 | G_43_1 | G_43_2 | G_49 => Ok(TOOL_LENGTH),
        G_54 | G_55 | G_56 | G_57 | G_58 | G_59 | G_59_1 | G_59_2 | G_59_3 => Ok(COORD_SYSTEM),
        G_61 | G_61_1 | G_64 => Ok(CONTROL_MODE),
        G_98 | G_99 => Ok(RETRACT_MODE),
        G_96 | G_97 => Ok(SPINDLE_MODE),
        G_5 | G_5_1 => unsupported("cubic and quadratic splines; use G5.2 or G6.2"),
        G_6_1 | G_6_3 => unsupported("only G6.2 of the G6 family"),
        G_7 | G_8 => unsupported("lathe diameter and radius mode"),
        G_33 | G_33_1 => unsupported("spindle-synchronised motion"),
        G_70 | G_71 | G_72 | G_76 => unsupported("lathe cycles"),
        _ if matches!(code.0, 711 | 712 | 721 | 722) => unsupported("lathe cycles"),
        G_15 | G_16 => unsupported("polar coordinates"),
        G_50 | G_51 | G_68 | G_69 => unsupported("scaling and coordinate rotation"),
        _ if matches!(code.0, 171 | 181 | 191) => unsupported("the U V W planes"),
        _ => Err(ErrorKind::UnknownGCode {
            code: code.to_string().trim_start_matches('G').to_string(),
        }),
    }
}

/// The M code's group, or why it is refused.
pub fn m_group(code: MCode) -> Result<usize, ErrorKind> {
    match code.0 {
        0 | 1 | 2 | 30 | 60 => Ok(m_group::STOP),
        6 | 61 => Ok(m_group::TOOL_CHANGE),
        3..=5 | 70..=73 => Ok(m_group::SPINDLE),
        7..=9 => Ok(m_group::COOLANT),
        62..=68 => Ok(m_group::IO),
        19 => Err(ErrorKind::Unsupported {
            what: "M19 (spindle orientation)".into(),
        }),
        48..=53 => Err(ErrorKind::Unsupported {
            what: format!("{code} (override switches)"),
        }),
        100..=199 => Err(ErrorKind::Unsupported {
            what: format!("{code} (user-defined M codes)"),
        }),
        _ => Err(ErrorKind::UnknownMCode {
            code: code.0.to_string(),
        }),
    }
}

/// Words of one block, sorted by what reads them. The interpreter keeps one
/// and [`sort_words`] refills it for each block: a value word is present
/// when its bit of `letters` is set, so the values of other letters are left
/// as an earlier block wrote them, unread (no per-block clearing of the 26
/// slots, and no copy of the whole struct out of a by-value `Result`).
#[derive(Debug, Clone)]
pub(crate) struct Codes {
    /// Per G modal group: (code, column).
    pub g: [Option<(GCode, u32)>; group::COUNT],
    /// Per M group: (code, column); coolant keeps M7 and M8 apart.
    pub m: [Option<(MCode, u32)>; m_group::COUNT],
    pub mist_on: Option<u32>,
    pub flood_on: Option<u32>,
    /// Bit `group` set for each G group of `g` that has a code, and for each
    /// M group of `m` in `m_groups` (a word each to test, where testing the
    /// arrays would load what was just stored in narrower pieces).
    g_groups: u32,
    m_groups: u32,
    /// Value words by letter A..Z: the value and its column, meaningful
    /// where the letter's bit of `letters` is set.
    value: [f64; 26],
    column: [u32; 26],
    /// Bit `letter - 'A'` set for each value word present.
    letters: u32,
}

impl Default for Codes {
    fn default() -> Self {
        Self {
            g: [None; group::COUNT],
            m: [None; m_group::COUNT],
            mist_on: None,
            flood_on: None,
            g_groups: 0,
            m_groups: 0,
            value: [0.0; 26],
            column: [0; 26],
            letters: 0,
        }
    }
}

fn idx(letter: char) -> usize {
    (letter as u8 - b'A') as usize
}

pub(crate) const AXES: [char; 6] = ['X', 'Y', 'Z', 'A', 'B', 'C'];

/// The bits of `letters` in [`Codes`] for these letters.
pub(crate) const fn letter_bits(letters: &[u8]) -> u32 {
    let mut bits = 0;
    let mut i = 0;
    while i < letters.len() {
        bits |= 1 << (letters[i] - b'A');
        i += 1;
    }
    bits
}

const AXIS_BITS: u32 = letter_bits(b"XYZABC");

/// Reads a block's words into [`Codes`], refusing repeats, unknown codes and
/// two codes of one modal group.
pub(crate) fn sort_words(block: &Block, c: &mut Codes) -> Result<(), Error> {
    let line = block.line;
    c.g = [None; group::COUNT];
    c.m = [None; m_group::COUNT];
    c.mist_on = None;
    c.flood_on = None;
    c.g_groups = 0;
    c.m_groups = 0;
    c.letters = 0;
    for w in &block.words {
        let here = |kind| Error::new(line, w.column, kind);
        match w.letter {
            'G' => {
                let code = GCode::from_value(w.value).ok_or_else(|| {
                    here(ErrorKind::UnknownGCode {
                        code: w.value.to_string(),
                    })
                })?;
                let group = g_group(code).map_err(here)?;
                // LinuxCNC (read_g): G80 beside another motion code is
                // ignored, whichever comes first.
                if group == group::MOTION {
                    match c.g[group] {
                        Some(_) if code == G_80 => continue,
                        Some((G_80, _)) => {
                            c.g[group] = Some((code, w.column));
                            continue;
                        }
                        _ => {}
                    }
                }
                if let Some((first, _)) = c.g[group] {
                    return Err(here(ErrorKind::ModalGroupConflict {
                        group: group::NAMES[group],
                        first: first.to_string(),
                        second: code.to_string(),
                    }));
                }
                c.g[group] = Some((code, w.column));
                c.g_groups |= 1 << group;
            }
            'M' => {
                let code = match code_x10(w.value) {
                    Some(x) if x % 10 == 0 => MCode(x / 10),
                    _ => {
                        return Err(here(ErrorKind::UnknownMCode {
                            code: w.value.to_string(),
                        }));
                    }
                };
                let group = m_group(code).map_err(here)?;
                if group == m_group::COOLANT {
                    // M7 and M8 may share a block; M9 shares it with neither.
                    if let Some((prev, _)) = c.m[m_group::COOLANT] {
                        let clash = prev == M_9
                            || code == M_9
                            || (code == M_7 && c.mist_on.is_some())
                            || (code == M_8 && c.flood_on.is_some());
                        if clash {
                            return Err(here(ErrorKind::ModalGroupConflict {
                                group: "coolant",
                                first: prev.to_string(),
                                second: code.to_string(),
                            }));
                        }
                    }
                    match code {
                        M_7 => c.mist_on = Some(w.column),
                        M_8 => c.flood_on = Some(w.column),
                        _ => {}
                    }
                    c.m[m_group::COOLANT] = Some((code, w.column));
                    c.m_groups |= 1 << m_group::COOLANT;
                    continue;
                }
                if let Some((first, _)) = c.m[group] {
                    return Err(here(ErrorKind::ModalGroupConflict {
                        group: m_group::NAMES[group],
                        first: first.to_string(),
                        second: code.to_string(),
                    }));
                }
                c.m[group] = Some((code, w.column));
                c.m_groups |= 1 << group;
            }
            letter => {
                let i = idx(letter);
                if c.letters & (1 << i) != 0 {
                    return Err(here(ErrorKind::RepeatedWord { letter }));
                }
                c.value[i] = w.value;
                c.column[i] = w.column;
                c.letters |= 1 << i;
            }
        }
    }
    Ok(())
}

/// `value * 10` as an integer when `value` has at most one decimal.
fn code_x10(value: f64) -> Option<u16> {
    let x = value * 10.0;
    let r = x.round();
    ((x - r).abs() < 1e-6 && (0.0..=65535.0).contains(&r)).then_some(r as u16)
}

impl Codes {
    #[inline]
    pub fn get(&self, letter: char) -> Option<(f64, u32)> {
        let i = idx(letter);
        (self.letters & (1 << i) != 0).then(|| (self.value[i], self.column[i]))
    }
    #[inline]
    pub fn has(&self, letter: char) -> bool {
        self.letters & (1 << idx(letter)) != 0
    }
    /// The code of a G group, if the block has one.
    pub fn g(&self, group: usize) -> Option<GCode> {
        self.g[group].map(|(c, _)| c)
    }
    /// The column of a G group's code, or `default`.
    pub fn g_column(&self, group: usize, default: u32) -> u32 {
        self.g[group].map_or(default, |(_, c)| c)
    }
    /// The code of an M group, if the block has one.
    pub fn m(&self, group: usize) -> Option<MCode> {
        self.m[group].map(|(c, _)| c)
    }
    /// The block has a code of this G group.
    #[inline]
    pub fn has_g(&self, group: usize) -> bool {
        self.g_groups & (1 << group) != 0
    }
    /// The block has a G code of a group other than `group`.
    #[inline]
    pub fn has_g_besides(&self, group: usize) -> bool {
        self.g_groups & !(1 << group) != 0
    }
    /// The block has an M code.
    #[inline]
    pub fn has_m(&self) -> bool {
        self.m_groups != 0
    }
    pub fn has_axis(&self) -> bool {
        self.letters & AXIS_BITS != 0
    }

    /// The block has one of these value words (a mask of [`letter_bits`]).
    pub fn has_any(&self, mask: u32) -> bool {
        self.letters & mask != 0
    }
    pub fn first_axis_column(&self) -> Option<u32> {
        AXES.iter()
            .filter_map(|&l| self.get(l).map(|(_, c)| c))
            .min()
    }
}
