//! `kerf plot PROGRAM --output FILE.png|FILE.svg`: what the thesis' figures
//! 7 to 16 draw, from the same samples `kerf run` prints (same options).
//!
//! Left: the tool path in the XY plane, every period's chord coloured by its
//! speed deviation v - F (blue slow, green on feed, red fast, on a symmetric
//! scale with a colour bar), the NURBS control polygons dashed with their
//! control points circled, rapids in grey. Right, top: the chord speed against
//! time, with the commanded feed; right, bottom: v - F against time, zoomed.
//! The last, partial step of each move (shorter than a period's travel by
//! design) is drawn in grey and left out of the deviation scale, as the
//! thesis and the reference leave it out of their statistics.
//!
//! Memory stays bounded on long programs: past [`MAX_INTERVALS`] chords,
//! neighbouring chords are merged in pairs, each pair keeping the larger
//! deviation, so a spike is never averaged away.

use std::cell::RefCell;
use std::path::PathBuf;
use std::process::ExitCode;
use std::rc::Rc;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::run::{Failure, SampleArgs, SampleSink, SegmentView, Setup, Summary, sample_program};

/// DejaVu Sans, shipped in the repository (licence beside it): the plot needs
/// no system font.
const FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");

/// Most chords kept for drawing.
pub const MAX_INTERVALS: usize = 40_000;

/// Most control points kept for drawing.
const MAX_CONTROL_POINTS: usize = 100_000;

#[derive(Debug, Clone, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub sample: SampleArgs,
    /// The picture: FILE.png or FILE.svg.
    #[arg(long, short, value_name = "FILE")]
    pub output: PathBuf,
    /// Picture width and height in pixels.
    #[arg(long, value_name = "PIXELS", default_value_t = 1800)]
    pub width: u32,
    #[arg(long, value_name = "PIXELS", default_value_t = 1000)]
    pub height: u32,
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

/// What the segment hook learns, shared with the sink.
#[derive(Debug, Default)]
struct SegmentState {
    feed_mm_s: f64,
    rapid: bool,
    /// Bumped at every motion segment.
    generation: u64,
    polygons: Vec<Vec<[f64; 2]>>,
    control_points: usize,
}

/// Collects the chords, merging pairs past the cap.
struct Collector {
    shared: Rc<RefCell<SegmentState>>,
    period_s: f64,
    start: Option<[f64; 2]>,
    last_position: Vec<f64>,
    last_generation: u64,
    /// The chord ending at the last sample: partial if the next sample
    /// belongs to another segment.
    held: Option<Chord>,
    chords: Vec<Chord>,
    /// Raw chords per stored chord (doubles at every compaction).
    stride: usize,
    pending: Option<(Chord, usize)>,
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
            chords: Vec::new(),
            stride: 1,
            pending: None,
        }
    }

    fn store(&mut self, chord: Chord) {
        let (merged, n) = match self.pending.take() {
            None => (chord, 1),
            Some((p, n)) => (Chord::merge(p, chord), n + 1),
        };
        if n < self.stride {
            self.pending = Some((merged, n));
            return;
        }
        self.chords.push(merged);
        if self.chords.len() >= MAX_INTERVALS {
            self.chords = self
                .chords
                .chunks(2)
                .map(|c| {
                    if c.len() == 2 {
                        Chord::merge(c[0], c[1])
                    } else {
                        c[0]
                    }
                })
                .collect();
            self.stride *= 2;
        }
    }

    /// After the last sample: its chord ended the last segment.
    fn finish(&mut self) {
        if let Some(mut c) = self.held.take() {
            c.partial = true;
            self.store(c);
        }
        if let Some((c, _)) = self.pending.take() {
            self.chords.push(c);
        }
    }
}

impl SampleSink for Collector {
    fn sample(&mut self, t_s: f64, _line: u32, position: &[f64]) -> std::io::Result<()> {
        let (generation, feed_mm_s, rapid) = {
            let s = self.shared.borrow();
            (s.generation, s.feed_mm_s, s.rapid)
        };
        if let Some(mut held) = self.held.take() {
            held.partial |= generation != self.last_generation;
            self.store(held);
        }
        let xy = [position[0], position[1]];
        if self.last_position.is_empty() {
            self.start = Some(xy);
        } else {
            let chord_mm = position
                .iter()
                .zip(&self.last_position)
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>()
                .sqrt();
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

/// What is drawn.
struct Picture {
    title: String,
    start: [f64; 2],
    chords: Vec<Chord>,
    polygons: Vec<Vec<[f64; 2]>>,
    /// Largest |v - F| over full steps at a programmed feed.
    max_dev: f64,
}

pub fn run(args: &Args) -> ExitCode {
    match plot(args) {
        Ok(summary) => {
            eprintln!(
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
    let setup = Setup::new(&args.sample)?;
    let shared = Rc::new(RefCell::new(SegmentState::default()));
    let hook_state = Rc::clone(&shared);
    let hook = Box::new(move |s: &dyn SegmentView| {
        let mut st = hook_state.borrow_mut();
        st.generation += 1;
        st.feed_mm_s = s.feed_mm_s().unwrap_or(f64::NAN);
        st.rapid = s.is_rapid();
        if let Some(poly) = s.control_polygon_xy()
            && st.control_points + poly.len() <= MAX_CONTROL_POINTS
        {
            st.control_points += poly.len();
            st.polygons.push(poly);
        }
    });
    let mut collector = Collector::new(Rc::clone(&shared), setup.period_s);
    let summary = sample_program(&setup, &mut collector, Some(hook))?;
    collector.finish();
    let polygons = std::mem::take(&mut shared.borrow_mut().polygons);
    let max_dev = collector
        .chords
        .iter()
        .filter(|c| !c.partial && !c.rapid)
        .map(|c| c.deviation().abs())
        .fold(0.0, f64::max);
    let name = setup.program.file_name().map_or_else(
        || setup.program.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let feeds: Vec<f64> = collector
        .chords
        .iter()
        .filter(|c| !c.partial && !c.rapid)
        .map(|c| c.feed_mm_s)
        .collect();
    let feed_text = match (
        feeds.iter().copied().reduce(f64::min),
        feeds.iter().copied().reduce(f64::max),
    ) {
        (Some(a), Some(b)) if a == b => format!("F = {} mm/s", short(a)),
        (Some(a), Some(b)) => format!("F = {} .. {} mm/s", short(a), short(b)),
        _ => "no feed moves".into(),
    };
    let title = format!(
        "{name}: {} interpolator, Ts = {} ms, {feed_text}, {} samples; max |v - F| = {} mm/s",
        setup.interp.name(),
        short(setup.period_s * 1e3),
        summary.samples,
        sci(max_dev)
    );
    let picture = Picture {
        title,
        start: collector.start.unwrap_or([0.0, 0.0]),
        chords: collector.chords,
        polygons,
        max_dev,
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

/// A number in few characters: 200, 0.002, 1.5.
fn short(v: f64) -> String {
    let s = format!("{v:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// 3 significant digits in exponent form: 3.28e-3.
fn sci(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let s = format!("{v:.2e}");
    s.replace("e0", "").replace("e-0", "e-")
}

/// Axis labels with as many decimals as the tick spacing needs.
fn tick_formatter(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let span = (hi - lo).abs().max(f64::MIN_POSITIVE);
    let scientific = !(1e-3..=1e6).contains(&span);
    let decimals = (-(span / 5.0).log10().floor()).clamp(0.0, 12.0) as usize;
    move |v: &f64| {
        if scientific {
            if v.abs() < span * 1e-9 {
                "0".into()
            } else {
                format!("{v:.1e}")
            }
        } else {
            format!("{v:.decimals$}")
        }
    }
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

const GREY: RGBColor = RGBColor(170, 170, 170);
const POLYGON: RGBColor = RGBColor(90, 90, 90);

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw<DB: DrawingBackend>(root: DrawingArea<DB, Shift>, pic: &Picture) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (w, h) = root.dim_in_pixel();
    let font = ("sans-serif", (h as f64 / 50.0).max(12.0));
    let small = ("sans-serif", (h as f64 / 62.0).max(11.0));
    let root = root.titled(&pic.title, font)?;
    let (left, right) = root.split_horizontally(w * 53 / 100);
    let (path_area, bar_area) = left.split_horizontally(w * 53 / 100 - w * 9 / 100);
    draw_path(&path_area, pic, small)?;
    draw_colour_bar(&bar_area, pic, small)?;
    let (speed_area, dev_area) = right.split_vertically(right.dim_in_pixel().1 / 2);
    draw_speed(&speed_area, pic, small)?;
    draw_deviation(&dev_area, pic, small)?;
    root.present()?;
    Ok(())
}

fn draw_path<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &Picture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let mut lo = pic.start;
    let mut hi = pic.start;
    let points = pic
        .chords
        .iter()
        .map(|c| c.end)
        .chain(pic.polygons.iter().flatten().copied());
    for p in points {
        lo = [lo[0].min(p[0]), lo[1].min(p[1])];
        hi = [hi[0].max(p[0]), hi[1].max(p[1])];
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
        .caption("tool path (X, Y), coloured by v - F", font)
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
    for poly in &pic.polygons {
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
    let scale = if pic.max_dev > 0.0 { pic.max_dev } else { 1.0 };
    let mut from = pic.start;
    let width = 3;
    for c in &pic.chords {
        let colour = if c.partial || c.rapid {
            GREY
        } else {
            deviation_colour(c.deviation() / scale)
        };
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(from[0], from[1]), (c.end[0], c.end[1])],
            ShapeStyle::from(&colour).stroke_width(width),
        )))?;
        from = c.end;
    }
    chart.draw_series(std::iter::once(Cross::new(
        (pic.start[0], pic.start[1]),
        8,
        ShapeStyle::from(&BLACK).stroke_width(2),
    )))?;
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &Picture,
    font: (&str, f64),
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let s = if pic.max_dev > 0.0 { pic.max_dev } else { 1.0 };
    let mut chart = ChartBuilder::on(area)
        .margin_top(55)
        .margin_bottom(55)
        .margin_right(10)
        .y_label_area_size(0)
        .right_y_label_area_size(95)
        .build_cartesian_2d(0.0..1.0, -s..s)?;
    let f = |v: &f64| {
        if v.abs() < s * 1e-6 {
            "0".to_string()
        } else {
            sci(*v)
        }
    };
    chart
        .configure_mesh()
        .disable_x_mesh()
        .disable_y_mesh()
        .disable_x_axis()
        .y_labels(5)
        .y_label_formatter(&f)
        .label_style(font)
        .draw()?;
    let n = 200;
    chart.draw_series((0..n).map(|i| {
        let a = -s + 2.0 * s * i as f64 / n as f64;
        let b = -s + 2.0 * s * (i + 1) as f64 / n as f64;
        Rectangle::new(
            [(0.0, a), (1.0, b)],
            deviation_colour(0.5 * (a + b) / s).filled(),
        )
    }))?;
    area.draw_text("v - F (mm/s)", &font.into_text_style(area), (0, 20))?;
    Ok(())
}

fn draw_speed<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    pic: &Picture,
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
    pic: &Picture,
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
