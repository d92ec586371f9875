//! `kerf plot PROGRAM --output FILE.png|FILE.svg`: a picture of the samples
//! `kerf run` prints (same options), in one of two forms.
//!
//! **`--profile planned`** (the default): why the machine goes as fast as it
//! does. Left: the tool path in the XY plane, every period's chord coloured by
//! the planner's speed as a fraction of the programmed feed, v / F (blue
//! slow, cyan half, green on the feed, orange to red above it; a colour bar
//! beside it), with a dot every so many seconds that ties the path to the
//! time axis, the NURBS control polygons dashed with their control points
//! circled, rapids in grey. Right, top: the feed against time, the planner's
//! speed coloured by the limit active in each period (commanded, velocity,
//! chord, acceleration, jerk, corner, end; grey while the machine holds still
//! in a dwell), the commanded feed dashed, and a legend naming the limits that
//! occur with their share of the cycle; rapids far faster than the feed moves
//! are clipped (the caption says so). Right, bottom: the path acceleration
//! dv/dt in the same colours, where the jerk-limited ramps show. The path is
//! coloured by speed, not by limit, because the panels then answer different
//! questions: the path says where the tool slows and by how much, the time
//! charts say why. Limit colours on the path repeat the chart, hide the depth
//! of a slow-down, and a short jerk phase is a few pixels of path.
//!
//! **`--profile constant`**: what the thesis' figures 7 to 16 draw. Left: the
//! path, every period's chord coloured by its speed deviation v - F (blue
//! slow, green on feed, red fast, on a symmetric scale with a colour bar), the
//! control polygons, rapids in grey. Right, top: the chord speed against time,
//! with the commanded feed; right, bottom: v - F against time, zoomed. The
//! last, partial step of each move (shorter than a period's travel by design)
//! is drawn in grey and left out of the deviation scale, as the thesis and the
//! reference leave it out of their statistics.
//!
//! Memory stays bounded on long programs: past [`MAX_INTERVALS`] periods,
//! neighbouring ones are merged in pairs, each pair keeping what must not be
//! averaged away: the larger deviation (constant); the lower speed, the larger
//! |dv/dt|, and the count of periods per limit, so a merged run is drawn in the
//! colour of the limit that held longest (planned).

use std::cell::RefCell;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::process::ExitCode;
use std::rc::Rc;

use kerf_plan::Limit;
use plotters::coord::Shift;
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::run::{
    Failure, Profile, SampleArgs, SampleSink, SegmentView, Setup, Summary, sample_program,
};

/// DejaVu Sans, shipped in the repository (licence beside it): the plot needs
/// no system font.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Most periods kept for drawing.
pub const MAX_INTERVALS: usize = 40_000;

/// Most control points kept for drawing.
const MAX_CONTROL_POINTS: usize = 100_000;

/// Most vertices of the programmed polyline kept for drawing.
const MAX_POLYLINE_POINTS: usize = 200_000;

/// Vertex dots are drawn up to this many (beyond, the line alone).
const MAX_VERTEX_DOTS: usize = 20_000;

#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub sample: SampleArgs,
    /// The picture: FILE.png or FILE.svg.
    #[arg(long, short, value_name = "FILE")]
    pub output: PathBuf,
    /// Picture width and height in pixels.
    #[arg(
        long,
        value_name = "PIXELS",
        default_value_t = 1800,
        allow_negative_numbers = true
    )]
    pub width: u32,
    #[arg(
        long,
        value_name = "PIXELS",
        default_value_t = 1000,
        allow_negative_numbers = true
    )]
    pub height: u32,
}

/// What two neighbouring periods become when memory runs short.
trait Merge: Copy {
    fn merge(a: Self, b: Self) -> Self;
}

/// The periods kept for drawing: past [`MAX_INTERVALS`], pairs are merged and
/// every later run of `stride` periods arrives as one.
struct Thinned<T> {
    items: Vec<T>,
    /// Raw periods per stored item (doubles at every compaction).
    stride: usize,
    /// The run being gathered, and how many periods it holds.
    pending: Option<(T, usize)>,
}

impl<T: Merge> Thinned<T> {
    fn new() -> Self {
        Self {
            items: Vec::new(),
            stride: 1,
            pending: None,
        }
    }

    fn push(&mut self, item: T) {
        let (merged, n) = match self.pending.take() {
            None => (item, 1),
            Some((p, n)) => (T::merge(p, item), n + 1),
        };
        if n < self.stride {
            self.pending = Some((merged, n));
            return;
        }
        self.items.push(merged);
        if self.items.len() >= MAX_INTERVALS {
            self.items = self
                .items
                .chunks(2)
                .map(|c| {
                    if let [a, b] = c {
                        T::merge(*a, *b)
                    } else {
                        c[0]
                    }
                })
                .collect();
            self.stride *= 2;
        }
    }

    /// The periods kept, the last partial run included.
    fn finish(mut self) -> Vec<T> {
        if let Some((c, _)) = self.pending.take() {
            self.items.push(c);
        }
        self.items
    }
}

/// One chord (or a merged run of chords) of the samples.
#[derive(Debug, Clone, Copy)]
struct Chord {
    /// End time and end point (X, Y); it starts where the previous one ended.
    t_s: f64,
    end: [f64; 2],
    speed_mm_s: f64,
    feed_mm_s: f64,
    /// The last, partial step of a move (or merged with one only).
    partial: bool,
    rapid: bool,
}

impl Chord {
    fn deviation(&self) -> f64 {
        self.speed_mm_s - self.feed_mm_s
    }
}

impl Merge for Chord {
    /// The one of two neighbours that represents both: a full step over a
    /// partial one, then the larger deviation; ending where the second ends.
    fn merge(a: Chord, b: Chord) -> Chord {
        let keep = match (a.partial, b.partial) {
            (false, true) => a,
            (true, false) => b,
            _ if a.deviation().abs() >= b.deviation().abs() => a,
            _ => b,
        };
        Chord {
            t_s: b.t_s,
            end: b.end,
            ..keep
        }
    }
}

/// A move's commanded feed, as the segment hook saw it.
#[derive(Debug, Clone, Copy)]
struct Commanded {
    line: u32,
    /// mm/s; NaN for a dwell.
    feed_mm_s: f64,
    rapid: bool,
}

/// What the segment hook learns, shared with the sink.
#[derive(Debug, Default)]
struct SegmentState {
    feed_mm_s: f64,
    rapid: bool,
    /// Bumped at every motion segment.
    generation: u64,
    /// The planned profile takes moves ahead of their samples (up to the
    /// look-ahead): their feeds wait here until the samples reach their line.
    ahead: VecDeque<Commanded>,
    polygons: Vec<Vec<[f64; 2]>>,
    control_points: usize,
    /// The programmed polyline: runs of consecutive straight moves.
    polyline: Vec<Vec<[f64; 2]>>,
    polyline_points: usize,
}

/// Collects the chords of the constant profile, merging pairs past the cap.
struct Collector {
    shared: Rc<RefCell<SegmentState>>,
    period_s: f64,
    start: Option<[f64; 2]>,
    last_position: Vec<f64>,
    last_generation: u64,
    /// The chord ending at the last sample: partial if the next sample
    /// belongs to another segment.
    held: Option<Chord>,
    chords: Thinned<Chord>,
}

impl Collector {
    fn new(shared: Rc<RefCell<SegmentState>>, period_s: f64) -> Self {
        Self {
            shared,
            period_s,
            start: None,
            last_position: Vec::new(),
            last_generation: 0,
            held: None,
            chords: Thinned::new(),
        }
    }

    /// After the last sample: its chord ended the last segment.
    fn finish(mut self) -> Vec<Chord> {
        if let Some(mut c) = self.held.take() {
            c.partial = true;
            self.chords.push(c);
        }
        self.chords.finish()
    }
}

/// Euclidean distance over every axis.
fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(a, b)| (a - b).powi(2))
        .sum::<f64>()
        .sqrt()
}

impl SampleSink for Collector {
    fn sample(&mut self, t_s: f64, _line: u32, position: &[f64]) -> std::io::Result<()> {
        let (generation, feed_mm_s, rapid) = {
            let s = self.shared.borrow();
            (s.generation, s.feed_mm_s, s.rapid)
        };
        if let Some(mut held) = self.held.take() {
            held.partial |= generation != self.last_generation;
            self.chords.push(held);
        }
        let xy = [position[0], position[1]];
        if self.last_position.is_empty() {
            self.start = Some(xy);
        } else {
            let chord_mm = distance(position, &self.last_position);
            self.held = Some(Chord {
                t_s,
                end: xy,
                speed_mm_s: chord_mm / self.period_s,
                feed_mm_s,
                // A dwell's samples hold still: not a step at a feed.
                partial: feed_mm_s.is_nan(),
                rapid,
            });
        }
        self.last_generation = generation;
        self.last_position.clear();
        self.last_position.extend_from_slice(position);
        Ok(())
    }
}

/// Every limit, in legend order.
const LIMITS: [Limit; 7] = [
    Limit::Commanded,
    Limit::Velocity,
    Limit::Chord,
    Limit::Acceleration,
    Limit::Jerk,
    Limit::Corner,
    Limit::End,
];

/// What a period is drawn as: one of [`LIMITS`] by its index, or [`AT_REST`].
type Cause = usize;

/// A period that starts and ends at rest (a dwell): the machine holds still,
/// whatever limit the planner last named.
const AT_REST: Cause = LIMITS.len();

/// Periods per cause.
const CAUSES: usize = LIMITS.len() + 1;

fn cause_name(cause: Cause) -> &'static str {
    LIMITS.get(cause).map_or("at rest", |l| l.name())
}

fn cause_colour(cause: Cause) -> RGBColor {
    LIMITS.get(cause).map_or(GREY, |l| limit_colour(*l))
}

fn limit_index(limit: Limit) -> Cause {
    match limit {
        Limit::Commanded => 0,
        Limit::Velocity => 1,
        Limit::Chord => 2,
        Limit::Acceleration => 3,
        Limit::Jerk => 4,
        Limit::Corner => 5,
        Limit::End => 6,
    }
}

/// Okabe and Ito's colour-blind-safe palette (black for the end of the path).
fn limit_colour(limit: Limit) -> RGBColor {
    match limit {
        Limit::Commanded => RGBColor(0, 158, 115),
        Limit::Velocity => RGBColor(86, 180, 233),
        Limit::Chord => RGBColor(204, 121, 167),
        Limit::Acceleration => RGBColor(0, 114, 178),
        Limit::Jerk => RGBColor(230, 159, 0),
        Limit::Corner => RGBColor(213, 94, 0),
        Limit::End => RGBColor(0, 0, 0),
    }
}

/// One period of the planned profile (or a merged run of periods).
#[derive(Debug, Clone, Copy)]
struct Step {
    /// End time and end point (X, Y); it starts where the previous one ended.
    t_s: f64,
    end: [f64; 2],
    /// The planner's speed at the end of the period (of a run: the lowest).
    speed_mm_s: f64,
    /// dv/dt over the period (of a run: the largest in magnitude).
    accel_mm_s2: f64,
    /// The commanded feed (of a run: the lowest); NaN in a dwell.
    feed_mm_s: f64,
    /// Part of a G0 (of a run: only if all of it is).
    rapid: bool,
    /// Periods per cause.
    periods: [u32; CAUSES],
}

impl Step {
    /// The cause that held longest (on a tie, the later in [`LIMITS`]: a
    /// reason to slow down over the commanded feed).
    fn cause(&self) -> Cause {
        (0..CAUSES).max_by_key(|&k| self.periods[k]).unwrap_or(0)
    }
    /// v / F; NaN without a programmed feed.
    fn fraction(&self) -> f64 {
        if self.rapid || self.feed_mm_s.is_nan() || self.feed_mm_s <= 0.0 {
            f64::NAN
        } else {
            self.speed_mm_s / self.feed_mm_s
        }
    }
}

impl Merge for Step {
    fn merge(a: Step, b: Step) -> Step {
        let mut periods = a.periods;
        for (p, q) in periods.iter_mut().zip(b.periods) {
            *p = p.saturating_add(q);
        }
        // f64::min skips a NaN (a dwell's feed).
        let (feed_mm_s, rapid) = match (a.rapid, b.rapid) {
            (false, true) => (a.feed_mm_s, false),
            (true, false) => (b.feed_mm_s, false),
            (r, _) => (a.feed_mm_s.min(b.feed_mm_s), r),
        };
        Step {
            t_s: b.t_s,
            end: b.end,
            speed_mm_s: a.speed_mm_s.min(b.speed_mm_s),
            accel_mm_s2: if a.accel_mm_s2.abs() >= b.accel_mm_s2.abs() {
                a.accel_mm_s2
            } else {
                b.accel_mm_s2
            },
            feed_mm_s,
            rapid,
            periods,
        }
    }
}

/// Collects the periods of the planned profile with the planner's speed and
/// limit, merging pairs past the cap.
struct PlanCollector {
    shared: Rc<RefCell<SegmentState>>,
    period_s: f64,
    start: Option<[f64; 2]>,
    last_position: Vec<f64>,
    /// What [`SampleSink::plan`] said about the coming sample.
    plan: Option<(f64, Limit)>,
    last_speed_mm_s: f64,
    last_limit: Limit,
    /// The move the samples are in.
    current: Option<Commanded>,
    steps: Thinned<Step>,
    /// Periods per cause over the whole program (exact, for the legend).
    periods: [u64; CAUSES],
}

impl PlanCollector {
    fn new(shared: Rc<RefCell<SegmentState>>, period_s: f64) -> Self {
        Self {
            shared,
            period_s,
            start: None,
            last_position: Vec::new(),
            plan: None,
            last_speed_mm_s: 0.0,
            last_limit: Limit::Commanded,
            current: None,
            steps: Thinned::new(),
            periods: [0; CAUSES],
        }
    }

    /// The move of source line `line`: moves come in line order, so every one
    /// before `line` is passed. A line without a move of its own (an M code)
    /// keeps the previous move's feed.
    fn follow(&mut self, line: u32) {
        let ahead = &mut self.shared.borrow_mut().ahead;
        while let Some(&c) = ahead.front()
            && c.line < line
        {
            self.current = Some(c);
            ahead.pop_front();
        }
        if let Some(&c) = ahead.front()
            && c.line == line
        {
            self.current = Some(c);
        }
    }
}

impl SampleSink for PlanCollector {
    fn plan(&mut self, speed_mm_s: f64, limit: Limit) {
        self.plan = Some((speed_mm_s, limit));
    }

    fn sample(&mut self, t_s: f64, line: u32, position: &[f64]) -> std::io::Result<()> {
        let xy = [position[0], position[1]];
        if self.start.is_none() {
            self.start = Some(xy);
        } else {
            self.follow(line);
            // The planner reports every sample but the first; should it not,
            // the chord's own speed stands in under the last limit.
            let (speed_mm_s, limit) = self.plan.take().unwrap_or_else(|| {
                (
                    distance(position, &self.last_position) / self.period_s,
                    self.last_limit,
                )
            });
            let (feed_mm_s, rapid) = self
                .current
                .map_or((f64::NAN, false), |c| (c.feed_mm_s, c.rapid));
            // A dwell's samples carry the line of the move before it: it is
            // known by holding still.
            let still = speed_mm_s == 0.0 && self.last_speed_mm_s == 0.0;
            let cause = if feed_mm_s.is_nan() || still {
                AT_REST
            } else {
                limit_index(limit)
            };
            let mut periods = [0; CAUSES];
            periods[cause] = 1;
            self.periods[cause] += 1;
            self.steps.push(Step {
                t_s,
                end: xy,
                speed_mm_s,
                accel_mm_s2: (speed_mm_s - self.last_speed_mm_s) / self.period_s,
                feed_mm_s,
                rapid,
                periods,
            });
            self.last_speed_mm_s = speed_mm_s;
            self.last_limit = limit;
        }
        self.last_position.clear();
        self.last_position.extend_from_slice(position);
        Ok(())
    }
}

/// The thesis' picture (constant profile).
struct ConstantPicture {
    title: String,
    start: [f64; 2],
    chords: Vec<Chord>,
    polygons: Vec<Vec<[f64; 2]>>,
    /// Largest |v - F| over full steps at a programmed feed.
    max_dev: f64,
}

/// The planner's picture.
struct PlannedPicture {
    title: String,
    start: [f64; 2],
    steps: Vec<Step>,
    polygons: Vec<Vec<[f64; 2]>>,
    /// The programmed polyline (straight moves), drawn over the path.
    polyline: Vec<Vec<[f64; 2]>>,
    /// Periods per cause.
    periods: [u64; CAUSES],
    /// Largest v / F (1 unless an override or a bug makes it more).
    max_fraction: f64,
}

enum Picture {
    Constant(ConstantPicture),
    Planned(PlannedPicture),
}

pub fn run(args: &Args) -> ExitCode {
    match plot(args) {
        Ok(summary) => {
            crate::report!(
                "kerf plot: {} samples drawn into {}",
                summary.samples,
                args.output.display()
            );
            ExitCode::SUCCESS
        }
        Err(f) => f.report("plot"),
    }
}

fn plot(args: &Args) -> Result<Summary, Failure> {
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase);
    let svg = match ext.as_deref() {
        Some("png") => false,
        Some("svg") => true,
        _ => {
            return Err(Failure::Usage(format!(
                "--output {}: expected a .png or .svg file",
                args.output.display()
            )));
        }
    };
    if !(200..=10_000).contains(&args.width) || !(200..=10_000).contains(&args.height) {
        return Err(Failure::Usage(
            "--width and --height must be 200 to 10000 pixels".into(),
        ));
    }
    writable(&args.output)?;
    let setup = Setup::new(&args.sample)?;
    let planned = setup.profile == Profile::Planned;
    let shared = Rc::new(RefCell::new(SegmentState::default()));
    let hook_state = Rc::clone(&shared);
    let hook = Box::new(move |s: &dyn SegmentView| {
        let mut st = hook_state.borrow_mut();
        st.generation += 1;
        st.feed_mm_s = s.feed_mm_s().unwrap_or(f64::NAN);
        st.rapid = s.is_rapid();
        if planned {
            let c = Commanded {
                line: s.line(),
                feed_mm_s: st.feed_mm_s,
                rapid: st.rapid,
            };
            st.ahead.push_back(c);
        }
        if let Some(poly) = s.control_polygon_xy()
            && st.control_points + poly.len() <= MAX_CONTROL_POINTS
        {
            st.control_points += poly.len();
            st.polygons.push(poly);
        }
        match s.line_xy() {
            Some((a, b)) if planned && st.polyline_points < MAX_POLYLINE_POINTS => {
                st.polyline_points += 1;
                let joined = st.polyline.last().and_then(|l| l.last()) == Some(&a);
                if joined && let Some(l) = st.polyline.last_mut() {
                    l.push(b);
                } else {
                    st.polyline_points += 1;
                    st.polyline.push(vec![a, b]);
                }
            }
            Some(_) => {}
            // A curve or a dwell ends the polyline's run.
            None => {
                if st.polyline.last().is_some_and(|l| !l.is_empty()) {
                    st.polyline.push(Vec::new());
                }
            }
        }
    });
    let name = setup.program.file_name().map_or_else(
        || setup.program.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let (summary, picture) = if planned {
        let mut collector = PlanCollector::new(Rc::clone(&shared), setup.period_s);
        let summary = sample_program(&setup, &mut collector, Some(hook))?;
        let polygons = std::mem::take(&mut shared.borrow_mut().polygons);
        let polyline = std::mem::take(&mut shared.borrow_mut().polyline);
        let mut picture = planned_picture(&setup, &summary, &name, collector, polygons);
        picture.polyline = polyline;
        (summary, Picture::Planned(picture))
    } else {
        let mut collector = Collector::new(Rc::clone(&shared), setup.period_s);
        let summary = sample_program(&setup, &mut collector, Some(hook))?;
        let polygons = std::mem::take(&mut shared.borrow_mut().polygons);
        let picture = constant_picture(&setup, &summary, &name, collector, polygons);
        (summary, Picture::Constant(picture))
    };
    plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
        .map_err(|_| Failure::Usage("the embedded font does not load".into()))?;
    let size = (args.width, args.height);
    let drawn = if svg {
        draw(
            SVGBackend::new(&args.output, size).into_drawing_area(),
            &picture,
        )
    } else {
        draw(
            BitMapBackend::new(&args.output, size).into_drawing_area(),
            &picture,
        )
    };
    drawn.map_err(|e| Failure::Usage(format!("{}: {e}", args.output.display())))?;
    Ok(summary)
}

/// Refuses an output file that cannot be written (no such directory, no
/// permission) before the program is sampled, naming the path and the
/// system's reason: plotters only finds out at the end and says it as a
/// Debug dump. A file made only to find out is removed again.
fn writable(path: &std::path::Path) -> Result<(), Failure> {
    let existed = path.exists();
    match std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(false)
        .open(path)
    {
        Ok(_) => {
            if !existed {
                let _ = std::fs::remove_file(path);
            }
            Ok(())
        }
        Err(e) => Err(Failure::Usage(format!(
            "--output {}: cannot write the picture there: {e}",
            path.display()
        ))),
    }
}

/// "F = 200 mm/s" or "F = 100 .. 200 mm/s" over the feeds of the moves drawn.
fn feed_text(feeds: impl Iterator<Item = f64>) -> String {
    let (lo, hi) = feeds
        .filter(|f| f.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), f| {
            (lo.min(f), hi.max(f))
        });
    if lo > hi {
        "no feed moves".into()
    } else if lo == hi {
        format!("F = {} mm/s", short(lo))
    } else {
        format!("F = {} .. {} mm/s", short(lo), short(hi))
    }
}

fn constant_picture(
    setup: &Setup,
    summary: &Summary,
    name: &str,
    collector: Collector,
    polygons: Vec<Vec<[f64; 2]>>,
) -> ConstantPicture {
    let start = collector.start.unwrap_or([0.0, 0.0]);
    let chords = collector.finish();
    let full = || chords.iter().filter(|c| !c.partial && !c.rapid);
    let max_dev = full().map(|c| c.deviation().abs()).fold(0.0, f64::max);
    let title = format!(
        "{name}: {} interpolator, Ts = {} ms, {}, {} samples; max |v - F| = {} mm/s",
        setup.interp.name(),
        short(setup.period_s * 1e3),
        feed_text(full().map(|c| c.feed_mm_s)),
        summary.samples,
        sci(max_dev)
    );
    ConstantPicture {
        title,
        start,
        chords,
        polygons,
        max_dev,
    }
}

fn planned_picture(
    setup: &Setup,
    summary: &Summary,
    name: &str,
    collector: PlanCollector,
    polygons: Vec<Vec<[f64; 2]>>,
) -> PlannedPicture {
    let start = collector.start.unwrap_or([0.0, 0.0]);
    let periods = collector.periods;
    let steps = collector.steps.finish();
    let max_fraction = steps
        .iter()
        .map(Step::fraction)
        .filter(|f| f.is_finite())
        .fold(1.0, f64::max);
    let mut title = format!(
        "{name}: {} interpolator, Ts = {} ms, planned profile, {}; cycle time {} s",
        setup.interp.name(),
        short(setup.period_s * 1e3),
        feed_text(steps.iter().filter(|s| !s.rapid).map(|s| s.feed_mm_s)),
        short_s(summary.duration_s),
    );
    if let Some(st) = summary.smoothing.filter(|st| st.moves_smoothed > 0) {
        title += &format!(
            "; {} G1 moves smoothed into {} curves",
            st.moves_smoothed, st.curves
        );
    }
    PlannedPicture {
        title,
        start,
        steps,
        polygons,
        polyline: Vec::new(),
        periods,
        max_fraction,
    }
}

/// A number in few characters: 200, 0.002, 1.5.
fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// A duration to the millisecond: 7.059.
fn short_s(v: f64) -> String {
    format!("{v:.3}")
}

/// 3 significant digits in exponent form: 3.28e-3.
fn sci(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let s = format!("{v:.2e}");
    s.replace("e0", "").replace("e-0", "e-")
}

/// Axis labels with the decimals the tick spacing needs (plotters puts up to
/// ten ticks on an axis: 1, 2 or 5 times a power of ten apart), trailing
/// zeros dropped: 0, 0.5, 1 and 0.001, 0.0015.
fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let span = (hi - lo).abs().max(f64::MIN_POSITIVE);
    let scientific = !(1e-3..=1e6).contains(&span);
    let decimals = (-(span / 10.0).log10().floor()).clamp(0.0, 12.0) as usize;
    move |v: &f64| {
        if scientific {
            if v.abs() < span * 1e-9 {
                "0".into()
            } else {
                format!("{v:.1e}")
            }
        } else {
            let s = format!("{v:.decimals$}");
            let s = if s.contains('.') {
                s.trim_end_matches('0').trim_end_matches('.')
            } else {
                &s
            };
            if s == "-0" { "0".into() } else { s.to_string() }
        }
    }
}

/// 1, 2 or 5 times a power of ten, at least `rough`.
fn nice_step(rough: f64) -> f64 {
    if !(rough.is_finite() && rough > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(rough.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= rough)
        .unwrap_or(10.0 * p)
}

/// Diverging colours for d in [-1, 1]: blue (slow), cyan, green (on feed),
/// orange, red (fast). Saturated enough to show on white.
fn deviation_colour(d: f64) -> RGBColor {
    const STOPS: [(f64, [f64; 3]); 5] = [
        (-1.0, [30.0, 60.0, 200.0]),
        (-0.5, [0.0, 170.0, 210.0]),
        (0.0, [20.0, 160.0, 40.0]),
        (0.5, [240.0, 160.0, 0.0]),
        (1.0, [210.0, 20.0, 20.0]),
    ];
    let d = if d.is_finite() {
        d.clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let k = STOPS.iter().position(|s| s.0 >= d).unwrap_or(4).max(1);
    let (a, b) = (STOPS[k - 1], STOPS[k]);
    let f = (d - a.0) / (b.0 - a.0);
    let c = |i: usize| (a.1[i] + (b.1[i] - a.1[i]) * f).round() as u8;
    RGBColor(c(0), c(1), c(2))
}

/// v / F on the same colours as the thesis picture's v - F: 0 (at rest)
/// blue, 1/2 cyan, 1 (on the feed) green, above it orange to red.
fn fraction_colour(f: f64) -> RGBColor {
    deviation_colour(f - 1.0)
}

const GREY: RGBColor = RGBColor(170, 170, 170);
const POLYGON: RGBColor = RGBColor(90, 90, 90);
const COMMANDED: RGBColor = RGBColor(60, 60, 60);

type DrawResult = Result<(), Box<dyn std::error::Error>>;
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, pic: &Picture) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (w, h) = root.dim_in_pixel();
    let font = ("sans-serif", (h as f64 / 50.0).max(12.0));
    let small = ("sans-serif", (h as f64 / 62.0).max(11.0));
    let title = match pic {
        Picture::Constant(p) => &p.title,
        Picture::Planned(p) => &p.title,
    };
    let root = root.titled(title, font)?;
    let (left, right) = root.split_horizontally(w * 53 / 100);
    let (path_area, bar_area) = left.split_horizontally(w * 53 / 100 - w * 9 / 100);
    match pic {
        Picture::Constant(pic) => {
            draw_path(&path_area, pic, small)?;
            let s = if pic.max_dev > 0.0 { pic.max_dev } else { 1.0 };
            let f = move |v: &f64| {
                if v.abs() < s * 1e-6 {
                    "0".to_string()
                } else {
                    sci(*v)
                }
            };
            let colour = move |v: f64| deviation_colour(v / s);
            draw_colour_bar(&bar_area, (-s, s), colour, &f, "v - F (mm/s)", small)?;
            let (speed_area, dev_area) = right.split_vertically(right.dim_in_pixel().1 / 2);
            draw_speed(&speed_area, pic, small)?;
            draw_deviation(&dev_area, pic, small)?;
        }
        Picture::Planned(pic) => {
            draw_planned_path(&path_area, pic, small)?;
            // Beyond 2 every colour is red: a longer bar would only squash it.
            let top = pic.max_fraction.min(2.0);
            let f = |v: &f64| short((v * 100.0).round() / 100.0);
            draw_colour_bar(&bar_area, (0.0, top), fraction_colour, &f, "v / F", small)?;
            let (entries, legend_h) = legend_layout(&right, pic, small)?;
            let (legend_area, charts) = right.split_vertically(legend_h);
            let (feed_area, accel_area) = charts.split_vertically(charts.dim_in_pixel().1 * 3 / 5);
            draw_legend(&legend_area, &entries, small)?;
            draw_feed(&feed_area, pic, small)?;
            draw_acceleration(&accel_area, pic, small)?;
        }
    }
    root.present()?;
    Ok(())
}

/// A chart of the XY plane on equal scales, framing `points`, with its mesh.
fn path_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    points: impl Iterator<Item = [f64; 2]>,
    caption: &str,
    font: (&str, f64),
) -> Result<Chart<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
    }
    if lo[0] > hi[0] {
        (lo, hi) = ([0.0; 2], [0.0; 2]);
    }
    // Equal scales on X and Y: the picture is a true shape.
    let (aw, ah) = area.dim_in_pixel();
    let (plot_w, plot_h) = ((aw as f64 - 90.0).max(10.0), (ah as f64 - 80.0).max(10.0));
    let span = ((hi[0] - lo[0]) / plot_w)
        .max((hi[1] - lo[1]) / plot_h)
        .max(1e-9)
        * 1.08;
    let cx = 0.5 * (lo[0] + hi[0]);
    let cy = 0.5 * (lo[1] + hi[1]);
    let (xr, yr) = (span * plot_w * 0.5, span * plot_h * 0.5);
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .caption(caption, font)
        .build_cartesian_2d((cx - xr)..(cx + xr), (cy - yr)..(cy + yr))?;
    let fx = tick_formatter(cx - xr, cx + xr);
    let fy = tick_formatter(cy - yr, cy + yr);
    chart
        .configure_mesh()
        .x_desc("X (mm)")
        .y_desc("Y (mm)")
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(font)
        .axis_desc_style(font)
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    Ok(chart)
}

/// The control polygons, dashed, their points circled.
fn draw_polygons<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    polygons: &[Vec<[f64; 2]>],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    for poly in polygons {
        let style = ShapeStyle::from(&POLYGON).stroke_width(1);
        chart.draw_series(DashedLineSeries::new(
            poly.iter().map(|p| (p[0], p[1])),
            8,
            5,
            style,
        ))?;
        chart
            .draw_series(poly.iter().map(|p| {
                Circle::new((p[0], p[1]), 6, ShapeStyle::from(&POLYGON).stroke_width(2))
            }))?;
    }
    Ok(())
}

/// The programmed polyline over the path: a thin black line, its vertices
/// dotted while there are few enough to see.
fn draw_polyline<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    polyline: &[Vec<[f64; 2]>],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let vertices: usize = polyline.iter().map(Vec::len).sum();
    for run in polyline.iter().filter(|l| l.len() > 1) {
        chart.draw_series(std::iter::once(PathElement::new(
            run.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>(),
            ShapeStyle::from(&BLACK).stroke_width(1),
        )))?;
        if vertices <= MAX_VERTEX_DOTS {
            chart.draw_series(
                run.iter()
                    .map(|p| Circle::new((p[0], p[1]), 2, BLACK.filled())),
            )?;
        }
    }
    Ok(())
}

/// The chords from `start`, each in its colour, and the start's cross.
fn draw_chords<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    start: [f64; 2],
    chords: impl Iterator<Item = ([f64; 2], RGBColor)>,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut from = start;
    for (end, colour) in chords {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(from[0], from[1]), (end[0], end[1])],
            ShapeStyle::from(&colour).stroke_width(3),
        )))?;
        from = end;
    }
    chart.draw_series(std::iter::once(Cross::new(
        (start[0], start[1]),
        8,
        ShapeStyle::from(&BLACK).stroke_width(2),
    )))?;
    Ok(())
}

fn draw_path<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &ConstantPicture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let points = std::iter::once(pic.start)
        .chain(pic.chords.iter().map(|c| c.end))
        .chain(pic.polygons.iter().flatten().copied());
    let mut chart = path_chart(area, points, "tool path (X, Y), coloured by v - F", font)?;
    draw_polygons(&mut chart, &pic.polygons)?;
    let scale = if pic.max_dev > 0.0 { pic.max_dev } else { 1.0 };
    let chords = pic.chords.iter().map(|c| {
        let colour = if c.partial || c.rapid {
            GREY
        } else {
            deviation_colour(c.deviation() / scale)
        };
        (c.end, colour)
    });
    draw_chords(&mut chart, pic.start, chords)
}

fn draw_planned_path<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &PlannedPicture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t_end = pic.steps.last().map_or(0.0, |s| s.t_s);
    let every_s = nice_step(t_end / 10.0);
    let points = std::iter::once(pic.start)
        .chain(pic.steps.iter().map(|s| s.end))
        .chain(pic.polygons.iter().flatten().copied());
    let polyline = pic.polyline.iter().any(|l| l.len() > 1);
    let caption = format!(
        "tool path (X, Y), coloured by v / F{}; a dot every {} s",
        if polyline {
            "; programmed polyline thin black"
        } else {
            ""
        },
        short(every_s)
    );
    let mut chart = path_chart(area, points, &caption, font)?;
    draw_polygons(&mut chart, &pic.polygons)?;
    let chords = pic.steps.iter().map(|s| {
        let f = s.fraction();
        let colour = if f.is_nan() { GREY } else { fraction_colour(f) };
        (s.end, colour)
    });
    draw_chords(&mut chart, pic.start, chords)?;
    draw_polyline(&mut chart, &pic.polyline)?;
    // Where the tool is at every `every_s`: the time axis on the path.
    let mut marks = Vec::new();
    let mut k = 1.0;
    // None close to the end, where the label would sit on the last point.
    while k * every_s < t_end - 0.25 * every_s {
        let t = k * every_s;
        let at = pic.steps.partition_point(|s| s.t_s < t - 1e-9);
        if let Some(s) = pic.steps.get(at) {
            marks.push((s.end, format!("{} s", short(t))));
        }
        k += 1.0;
    }
    let text = TextStyle::from(font).color(&BLACK);
    chart.draw_series(marks.iter().map(|(p, label)| {
        EmptyElement::at((p[0], p[1]))
            + Circle::new((0, 0), 4, BLACK.filled())
            + Text::new(label.clone(), (7, 2), text.clone())
    }))?;
    Ok(())
}

/// A vertical bar of `colour` over `range`, labelled on its right.
fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    range: (f64, f64),
    colour: impl Fn(f64) -> RGBColor,
    labels: &dyn Fn(&f64) -> String,
    name: &str,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let (lo, hi) = range;
    let mut chart = ChartBuilder::on(area)
        .margin_top(55)
        .margin_bottom(55)
        .margin_right(10)
        .y_label_area_size(0)
        .right_y_label_area_size(95)
        .build_cartesian_2d(0.0..1.0, lo..hi)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_labels(5)
        .y_label_formatter(labels)
        .label_style(font)
        .draw()?;
    let n = 200;
    chart.draw_series((0..n).map(|i| {
        let a = lo + (hi - lo) * i as f64 / n as f64;
        let b = lo + (hi - lo) * (i + 1) as f64 / n as f64;
        Rectangle::new([(0.0, a), (1.0, b)], colour(0.5 * (a + b)).filled())
    }))?;
    area.draw_text(name, &font.into_text_style(area), (0, 20))?;
    Ok(())
}

fn draw_speed<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &ConstantPicture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t_end = pic.chords.last().map_or(1.0, |c| c.t_s).max(1e-9);
    let vmax = pic
        .chords
        .iter()
        .map(|c| {
            c.speed_mm_s.max(if c.feed_mm_s.is_nan() {
                0.0
            } else {
                c.feed_mm_s
            })
        })
        .fold(0.0, f64::max);
    let top = if vmax > 0.0 { vmax * 1.08 } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .caption(
            "speed against time (every period; grey: last step of a move)",
            font,
        )
        .build_cartesian_2d(0.0..t_end, 0.0..top)?;
    let fx = tick_formatter(0.0, t_end);
    let fy = tick_formatter(0.0, top);
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("v (mm/s)")
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(font)
        .axis_desc_style(font)
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let commanded: Vec<(f64, f64)> = pic
        .chords
        .iter()
        .filter(|c| !c.feed_mm_s.is_nan())
        .map(|c| (c.t_s, c.feed_mm_s))
        .collect();
    chart
        .draw_series(LineSeries::new(
            commanded,
            ShapeStyle::from(&RGBColor(200, 60, 60)).stroke_width(2),
        ))?
        .label("commanded feed F")
        .legend(|(x, y)| {
            PathElement::new(
                vec![(x, y), (x + 20, y)],
                RGBColor(200, 60, 60).stroke_width(2),
            )
        });
    let full: Vec<(f64, f64)> = pic
        .chords
        .iter()
        .filter(|c| !c.partial)
        .map(|c| (c.t_s, c.speed_mm_s))
        .collect();
    chart
        .draw_series(LineSeries::new(
            full,
            ShapeStyle::from(&BLACK).stroke_width(1),
        ))?
        .label("chord speed v")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(1)));
    chart.draw_series(
        pic.chords
            .iter()
            .filter(|c| c.partial)
            .map(|c| Circle::new((c.t_s, c.speed_mm_s), 3, GREY.filled())),
    )?;
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(font)
        .draw()?;
    Ok(())
}

fn draw_deviation<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &ConstantPicture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t_end = pic.chords.last().map_or(1.0, |c| c.t_s).max(1e-9);
    let s = if pic.max_dev > 0.0 {
        pic.max_dev * 1.15
    } else {
        1.0
    };
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .caption(
            "speed deviation v - F (full steps at a programmed feed)",
            font,
        )
        .build_cartesian_2d(0.0..t_end, -s..s)?;
    let fx = tick_formatter(0.0, t_end);
    let fy = tick_formatter(-s, s);
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc("v - F (mm/s)")
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(font)
        .axis_desc_style(font)
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    let scale = if pic.max_dev > 0.0 { pic.max_dev } else { 1.0 };
    let full: Vec<&Chord> = pic
        .chords
        .iter()
        .filter(|c| !c.partial && !c.rapid)
        .collect();
    chart.draw_series(LineSeries::new(
        full.iter().map(|c| (c.t_s, c.deviation())),
        ShapeStyle::from(&RGBColor(120, 120, 120)).stroke_width(1),
    ))?;
    chart.draw_series(full.iter().map(|c| {
        Circle::new(
            (c.t_s, c.deviation()),
            2,
            deviation_colour(c.deviation() / scale).filled(),
        )
    }))?;
    Ok(())
}

/// What stands before a legend entry's text.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Mark {
    /// Nothing: the heading.
    None,
    /// A cause's colour.
    Solid(RGBColor),
    /// The commanded feed's dashes.
    Dashed,
}

/// A legend entry, placed: its mark and text from `at`, the top left corner.
struct Entry {
    mark: Mark,
    text: String,
    at: (i32, i32),
}

/// The legend: a heading, then every cause that occurs with its share of the
/// cycle, then the commanded feed; laid out in rows as wide as `area`.
/// Returns the entries and the height the rows take.
fn legend_layout<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &PlannedPicture,
    font: (&str, f64),
) -> Result<(Vec<Entry>, u32), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let style = font.into_text_style(area);
    let total = pic.periods.iter().sum::<u64>().max(1);
    let mut entries = vec![(Mark::None, "active limit, share of the cycle:".to_string())];
    for (cause, &n) in pic.periods.iter().enumerate() {
        if n == 0 {
            continue;
        }
        let share = 100.0 * n as f64 / total as f64;
        let share = if share < 1.0 {
            "<1".to_string()
        } else {
            format!("{share:.0}")
        };
        entries.push((
            Mark::Solid(cause_colour(cause)),
            format!("{} {share} %", cause_name(cause)),
        ));
    }
    entries.push((Mark::Dashed, "commanded feed F (dashed)".to_string()));
    let (width, _) = area.dim_in_pixel();
    let row_h = (font.1 * 1.5) as i32;
    let gap = (font.1 * 1.2) as i32;
    let stroke = legend_stroke(font);
    let left = 90;
    let (mut x, mut y) = (left, (font.1 * 0.5) as i32);
    let mut placed = Vec::with_capacity(entries.len());
    for (mark, text) in entries {
        let (tw, _) = area.estimate_text_size(&text, &style)?;
        let w = tw as i32 + if mark == Mark::None { 0 } else { stroke + 6 };
        if x > left && x + w > width as i32 - 10 {
            (x, y) = (left, y + row_h);
        }
        placed.push(Entry {
            mark,
            text,
            at: (x, y),
        });
        x += w + gap;
    }
    Ok((placed, (y + row_h) as u32 + 4))
}

fn legend_stroke(font: (&str, f64)) -> i32 {
    (font.1 * 1.8) as i32
}

fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    entries: &[Entry],
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let style = font.into_text_style(area);
    let stroke = legend_stroke(font);
    let mid = (font.1 * 0.5) as i32;
    for e in entries {
        let (mut x, y) = e.at;
        match e.mark {
            Mark::Dashed => {
                for k in (0..stroke).step_by(10) {
                    area.draw(&PathElement::new(
                        vec![(x + k, y + mid), (x + (k + 6).min(stroke), y + mid)],
                        COMMANDED.stroke_width(1),
                    ))?;
                }
                x += stroke + 6;
            }
            Mark::Solid(c) => {
                area.draw(&PathElement::new(
                    vec![(x, y + mid), (x + stroke, y + mid)],
                    c.stroke_width(5),
                ))?;
                x += stroke + 6;
            }
            Mark::None => {}
        }
        area.draw_text(&e.text, &style, (x, y))?;
    }
    Ok(())
}

/// A time chart on `(0, t_end) x y_range` with its mesh.
fn time_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    t_end: f64,
    (lo, hi): (f64, f64),
    caption: &str,
    y_desc: &str,
    font: (&str, f64),
) -> Result<Chart<'a, DB>, Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    let mut chart = ChartBuilder::on(area)
        .margin(10)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .caption(caption, font)
        .build_cartesian_2d(0.0..t_end, lo..hi)?;
    let fx = tick_formatter(0.0, t_end);
    let fy = tick_formatter(lo, hi);
    chart
        .configure_mesh()
        .x_desc("t (s)")
        .y_desc(y_desc)
        .x_label_formatter(&fx)
        .y_label_formatter(&fy)
        .label_style(font)
        .axis_desc_style(font)
        .light_line_style(WHITE.mix(0.0))
        .draw()?;
    Ok(chart)
}

/// `value` of every step against time from `(0, first)`, each run of periods
/// under the same limit in its colour (each run starts where the previous one
/// ended, so the line has no gaps).
fn draw_by_limit<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    steps: &[Step],
    first: f64,
    value: impl Fn(&Step) -> f64,
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut from = (0.0, first);
    let mut k = 0;
    while let Some(head) = steps.get(k) {
        let cause = head.cause();
        let n = steps[k..].iter().take_while(|s| s.cause() == cause).count();
        let mut line = vec![from];
        let mut kept = chart.backend_coord(&from);
        for (i, s) in steps[k..k + n].iter().enumerate() {
            // Points closer than 2 pixels add nothing but jagged joins of
            // thick strokes: keep one, and the last of the run.
            let p = (s.t_s, value(s));
            let at = chart.backend_coord(&p);
            let (dx, dy) = (at.0 - kept.0, at.1 - kept.1);
            if dx * dx + dy * dy >= 4 || i + 1 == n {
                line.push(p);
                kept = at;
            }
        }
        from = line.last().copied().unwrap_or(from);
        // Segment by segment: plotters' mitred joins of a thick polyline
        // spike where pixel rounding bends it sharply.
        let style = cause_colour(cause).stroke_width(3);
        chart.draw_series(
            line.windows(2)
                .map(|w| PathElement::new(vec![w[0], w[1]], style)),
        )?;
        k += n;
    }
    Ok(())
}

fn draw_feed<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &PlannedPicture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t_end = pic.steps.last().map_or(1.0, |s| s.t_s).max(1e-9);
    let commanded = |s: &Step| !s.rapid && s.feed_mm_s.is_finite() && s.cause() != AT_REST;
    let fold = |steps: &mut dyn Iterator<Item = &Step>| {
        steps
            .map(|s| {
                let f = if commanded(s) { s.feed_mm_s } else { 0.0 };
                s.speed_mm_s.max(f)
            })
            .fold(0.0, f64::max)
    };
    // Rapids far faster than the feed moves would flatten them: clip those.
    let feeding = fold(&mut pic.steps.iter().filter(|s| !s.rapid));
    let all = fold(&mut pic.steps.iter());
    let clip = feeding > 0.0 && all > 1.5 * feeding;
    let vmax = if clip { feeding } else { all };
    let top = if vmax > 0.0 { vmax * 1.08 } else { 1.0 };
    let caption = if clip {
        format!(
            "feed against time: the planner's speed, coloured by what limits it (rapids clipped; up to {} mm/s)",
            short(all.round())
        )
    } else {
        "feed against time: the planner's speed, coloured by what limits it".to_string()
    };
    let mut chart = time_chart(area, t_end, (0.0, top), &caption, "v (mm/s)", font)?;
    draw_by_limit(&mut chart, &pic.steps, 0.0, |s| s.speed_mm_s.min(top))?;
    // The commanded feed on top (dashes over the speed where they agree),
    // broken where there is none (rapids, dwells).
    let mut k = 0;
    while k < pic.steps.len() {
        let n = pic.steps[k..].iter().take_while(|s| commanded(s)).count();
        let steps = &pic.steps[k..k + n];
        k += n.max(1);
        // The feed is flat between changes: its corners are enough.
        let run: Vec<(f64, f64)> = steps
            .iter()
            .enumerate()
            .filter(|&(i, s)| {
                i == 0
                    || i + 1 == n
                    || steps[i - 1].feed_mm_s != s.feed_mm_s
                    || steps[i + 1].feed_mm_s != s.feed_mm_s
            })
            .map(|(_, s)| (s.t_s, s.feed_mm_s))
            .collect();
        if run.len() > 1 {
            chart.draw_series(DashedLineSeries::new(
                run,
                10,
                6,
                ShapeStyle::from(&COMMANDED).stroke_width(1),
            ))?;
        }
    }
    Ok(())
}

fn draw_acceleration<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &PlannedPicture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let t_end = pic.steps.last().map_or(1.0, |s| s.t_s).max(1e-9);
    let amax = pic
        .steps
        .iter()
        .map(|s| s.accel_mm_s2.abs())
        .filter(|a| a.is_finite())
        .fold(0.0, f64::max);
    let s = if amax > 0.0 { amax * 1.1 } else { 1.0 };
    let mut chart = time_chart(
        area,
        t_end,
        (-s, s),
        "path acceleration dv/dt, coloured by what limits the speed",
        "dv/dt (mm/s²)",
        font,
    )?;
    chart.draw_series(std::iter::once(PathElement::new(
        vec![(0.0, 0.0), (t_end, 0.0)],
        GREY.stroke_width(1),
    )))?;
    let first = pic.steps.first().map_or(0.0, |s| s.accel_mm_s2);
    draw_by_limit(&mut chart, &pic.steps, first, |s| s.accel_mm_s2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A period ending at `t_s` under `cause`, at `speed_mm_s`.
    fn step(t_s: f64, speed_mm_s: f64, accel_mm_s2: f64, cause: Cause) -> Step {
        let mut periods = [0; CAUSES];
        periods[cause] = 1;
        Step {
            t_s,
            end: [t_s, 0.0],
            speed_mm_s,
            accel_mm_s2,
            feed_mm_s: 100.0,
            rapid: false,
            periods,
        }
    }

    /// Pushes `steps` through [`Thinned`]; what is kept.
    fn thin(steps: impl Iterator<Item = Step>) -> Vec<Step> {
        let mut kept = Thinned::new();
        for s in steps {
            kept.push(s);
        }
        kept.finish()
    }

    #[test]
    fn thinning_stays_under_the_cap_and_accounts_for_every_period() {
        let n = 3 * MAX_INTERVALS + 17;
        let kept = thin((1..=n).map(|k| step(k as f64, 50.0, 0.0, k % CAUSES)));
        assert!(kept.len() < MAX_INTERVALS, "{}", kept.len());
        assert!(kept.len() > MAX_INTERVALS / 4, "{}", kept.len());
        let periods: u32 = kept.iter().flat_map(|s| s.periods).sum();
        assert_eq!(periods as usize, n);
        assert_eq!(kept.last().map(|s| s.t_s), Some(n as f64));
        assert!(kept.windows(2).all(|w| w[0].t_s < w[1].t_s));
    }

    #[test]
    fn a_slow_down_and_an_acceleration_spike_are_never_merged_away() {
        let n = 5 * MAX_INTERVALS;
        let kept = thin((0..n).map(|k| match k {
            77_777 => step(k as f64, 3.0, 0.0, 0),
            123_456 => step(k as f64, 50.0, -9_000.0, 0),
            _ => step(k as f64, 50.0, 10.0, 0),
        }));
        let slowest = kept.iter().map(|s| s.speed_mm_s).fold(f64::MAX, f64::min);
        assert_eq!(slowest, 3.0);
        let spike = kept.iter().map(|s| s.accel_mm_s2).fold(0.0, f64::min);
        assert_eq!(spike, -9_000.0);
    }

    #[test]
    fn a_merged_run_is_drawn_as_its_longest_cause() {
        let jerk = limit_index(Limit::Jerk);
        let accel = limit_index(Limit::Acceleration);
        let run = [jerk, accel, accel, jerk, accel]
            .iter()
            .enumerate()
            .map(|(k, &c)| step(k as f64, 10.0 + k as f64, 0.0, c))
            .reduce(Step::merge)
            .unwrap();
        assert_eq!(run.cause(), accel);
        assert_eq!((run.t_s, run.speed_mm_s), (4.0, 10.0));
        // A tie goes to the later cause: a reason over the commanded feed.
        let tie = Step::merge(step(0.0, 1.0, 0.0, 0), step(1.0, 1.0, 0.0, jerk));
        assert_eq!(tie.cause(), jerk);
    }

    #[test]
    fn a_run_with_a_feed_move_is_not_a_rapid_and_keeps_its_feed() {
        let mut rapid = step(0.0, 150.0, 0.0, 1);
        rapid.rapid = true;
        rapid.feed_mm_s = 180.0;
        let mut feed = step(1.0, 20.0, 0.0, 0);
        feed.feed_mm_s = 25.0;
        for m in [Step::merge(rapid, feed), Step::merge(feed, rapid)] {
            assert!(!m.rapid);
            assert_eq!(m.feed_mm_s, 25.0);
        }
        assert!(Step::merge(rapid, rapid).rapid);
    }

    #[test]
    fn tick_labels_carry_the_decimals_the_spacing_needs() {
        let check = |lo: f64, hi: f64, v: f64, want: &str| {
            assert_eq!(tick_formatter(lo, hi)(&v), want, "{v} on {lo}..{hi}");
        };
        check(0.0, 7.06, 3.0, "3");
        check(0.0, 5.4, 4.5, "4.5");
        check(-0.0038, 0.0038, 0.0015, "0.0015");
        check(-0.0038, 0.0038, -0.0, "0");
        check(0.0, 216.0, 200.0, "200");
        check(0.0, 2e-5, 1e-5, "1.0e-5");
    }

    #[test]
    fn nice_steps_are_one_two_or_five_times_a_power_of_ten() {
        for (rough, want) in [
            (0.706, 1.0),
            (7.44, 10.0),
            (0.13, 0.2),
            (3.0, 5.0),
            (0.0, 1.0),
        ] {
            assert_eq!(nice_step(rough), want, "{rough}");
        }
    }
}
