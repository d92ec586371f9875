//! Canonical moves: what a part program asks the machine to do, in absolute
//! machine coordinates (mm; degrees for rotary axes), with the source line of
//! each. Units, distance modes, work offsets, tool length and plane have all been
//! applied; nothing downstream needs the modal state.

use kerf_geom::Nurbs;

/// The axes kerf knows, in the order of [`Position`].
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, serde::Serialize, serde::Deserialize,
)]
pub enum Axis {
    X,
    Y,
    Z,
    A,
    B,
    C,
}

impl Axis {
    pub const ALL: [Axis; 6] = [Axis::X, Axis::Y, Axis::Z, Axis::A, Axis::B, Axis::C];
    pub fn index(self) -> usize {
        self as usize
    }
    pub fn letter(self) -> char {
        b"XYZABC"[self as usize] as char
    }
}

/// Machine position of every axis: X Y Z in mm, A B C in degrees.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Position(pub [f64; 6]);

impl Position {
    pub fn xyz(&self) -> [f64; 3] {
        [self.0[0], self.0[1], self.0[2]]
    }
    pub fn get(&self, axis: Axis) -> f64 {
        self.0[axis.index()]
    }
}

/// The arc plane (G17, G18, G19), as RS274NGC orders its axes: the arc turns
/// from the first axis towards the second; the helix rises along the third.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Plane {
    #[default]
    XY,
    ZX,
    YZ,
}

impl Plane {
    /// (first, second, normal) axis indices into [`Position`].
    pub fn axes(self) -> (usize, usize, usize) {
        match self {
            Plane::XY => (0, 1, 2),
            Plane::ZX => (2, 0, 1),
            Plane::YZ => (1, 2, 0),
        }
    }
}

/// How a motion move joins the next (G61 / G64).
#[derive(Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum PathControl {
    /// G61: stop exactly at the end of the move.
    ExactStop,
    /// G64: blend into the next move; `tolerance_mm` is G64 P, the path
    /// tolerance of corner blends and of the smoother (None: the machine's
    /// configured tolerances); `naive_cam_mm` is G64 Q, LinuxCNC's naive CAM
    /// tolerance (moves collinear within it are merged into one line).
    Blend {
        tolerance_mm: Option<f64>,
        naive_cam_mm: Option<f64>,
    },
}

/// As derived, but G64's Q only when given (most programs have none).
impl std::fmt::Debug for PathControl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PathControl::ExactStop => f.write_str("ExactStop"),
            PathControl::Blend {
                tolerance_mm,
                naive_cam_mm,
            } => {
                let mut s = f.debug_struct("Blend");
                s.field("tolerance_mm", tolerance_mm);
                if let Some(q) = naive_cam_mm {
                    s.field("naive_cam_mm", q);
                }
                s.finish()
            }
        }
    }
}

impl Default for PathControl {
    fn default() -> Self {
        PathControl::Blend {
            tolerance_mm: None,
            naive_cam_mm: None,
        }
    }
}

/// A straight move (G0 or G1).
#[derive(Debug, Clone, PartialEq)]
pub struct Linear {
    pub from: Position,
    pub to: Position,
}

/// A circular or helical move (G2/G3) in the plane of `plane`.
#[derive(Debug, Clone, PartialEq)]
pub struct ArcMove {
    pub from: Position,
    pub to: Position,
    /// Centre in machine coordinates; its normal-axis component equals `from`'s.
    pub center: [f64; 3],
    pub plane: Plane,
    pub clockwise: bool,
    /// Full turns beyond the first (RS274NGC P minus one); a full circle has
    /// `from == to` in the plane and `turns == 0`.
    pub extra_turns: u32,
}

/// Which dialect a NURBS came from (for messages; the curve itself is complete).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum NurbsDialect {
    /// Fanuc G06.2.
    FanucG062,
    /// LinuxCNC G6.2 (Q accepted and ignored).
    LinuxCncG62,
    /// LinuxCNC G5.2/G5.3 (knots built as LinuxCNC builds them).
    LinuxCncG52,
}

/// A NURBS curve move over X Y Z; the other axes stay at `from`'s values.
#[derive(Debug, Clone, PartialEq)]
pub struct NurbsMove {
    pub from: Position,
    pub to: Position,
    pub curve: Nurbs<3>,
    pub dialect: NurbsDialect,
}

/// Spindle state (M3/M4/M5 with S).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum Spindle {
    Off,
    Clockwise { rpm: f64 },
    CounterClockwise { rpm: f64 },
}

/// How a G38 probe move ends (G38.2 ... G38.5).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ProbeMode {
    /// G38.2 / G38.3: stop when the probe touches (its input goes active);
    /// G38.4 / G38.5 (false): stop when it loses contact.
    pub toward: bool,
    /// G38.2 / G38.4: reaching the end without the change is an error (the
    /// machine alarms); G38.3 / G38.5 only record the failure (`#5070` = 0).
    pub error_if_no_contact: bool,
}

/// An input of the machine's I/O (M66).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Input {
    /// M66 P: a digital input.
    Digital(u32),
    /// M66 E: an analog input.
    Analog(u32),
}

/// What M66 waits for (its L word, LinuxCNC's numbering).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum WaitMode {
    /// L0: read the input now, do not wait.
    Immediate,
    /// L1: wait for a rising edge.
    Rise,
    /// L2: wait for a falling edge.
    Fall,
    /// L3: wait until the input is high.
    High,
    /// L4: wait until the input is low.
    Low,
}

/// The I/O commands (M62-M68). Digital and analog outputs are numbered from
/// 0, as LinuxCNC's `motion.digital-out-NN` and `analog-out-NN` pins.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum IoCommand {
    /// M62 / M63 (`synced`: with the next motion) and M64 / M65 (at once):
    /// digital output `index` on or off.
    Digital { index: u32, on: bool, synced: bool },
    /// M67 (`synced`) and M68: analog output `index` to `value`.
    Analog {
        index: u32,
        value: f64,
        synced: bool,
    },
    /// M66: wait for an input, at most `timeout_s` (0 with L0: read at once).
    /// The value read goes to `#5399` (-1 on a timeout).
    Wait {
        input: Input,
        mode: WaitMode,
        timeout_s: f64,
    },
}

/// What a block asks for, in execution order within the block.
#[derive(Debug, Clone, PartialEq)]
pub enum MoveKind {
    /// G0: at the machine's rapid rate.
    Rapid(Linear),
    /// G1 at `feed_mm_s`.
    Line {
        geometry: Linear,
        feed_mm_s: f64,
        path: PathControl,
    },
    /// G2/G3 at `feed_mm_s`.
    Arc {
        geometry: ArcMove,
        feed_mm_s: f64,
        path: PathControl,
    },
    /// G06.2 / G6.2 / G5.2 at `feed_mm_s`.
    Nurbs {
        geometry: Box<NurbsMove>,
        feed_mm_s: f64,
        path: PathControl,
    },
    /// G4.
    Dwell {
        seconds: f64,
    },
    Spindle(Spindle),
    /// M7 (mist), M8 (flood), M9 (both off).
    Coolant {
        mist: bool,
        flood: bool,
    },
    /// T selects, M6 changes: `tool` is the tool now in the spindle. A manual
    /// change: the machine stops here until the operator resumes (the spindle
    /// has been stopped by a `Spindle(Off)` before it).
    ToolChange {
        tool: u32,
    },
    /// M0 (`optional == false`) or M1.
    Pause {
        optional: bool,
    },
    /// M2 / M30.
    End,
    /// G38.2 ... G38.5: a straight feed move that stops where the probe
    /// input changes as `mode` says. The interpreter continues from the end
    /// point unless told where it stopped ([`Interpreter::probe_result`](crate::Interpreter::probe_result)).
    Probe {
        geometry: Linear,
        feed_mm_s: f64,
        mode: ProbeMode,
    },
    /// M62 ... M68.
    Io(IoCommand),
    /// The feed moves of G84 / G74 tapping: straight, exact stop, at a feed
    /// tied to the spindle (`mm_per_rev` = F / S); feed and spindle overrides
    /// do not apply.
    Tap {
        geometry: Linear,
        feed_mm_s: f64,
        mm_per_rev: f64,
    },
}

/// One canonical move with the source line it came from (1-based).
#[derive(Debug, Clone, PartialEq)]
pub struct Move {
    pub line: u32,
    pub kind: MoveKind,
}
