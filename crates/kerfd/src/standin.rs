//! The stand-in motion source, behind the [`crate::motion`] contract, until
//! the planner's source (`kerf_rt::planned`) is wired in.
//!
//! What it does: moves go into a bounded queue; the source follows their end
//! points at the programmed feed (rapids at the fastest speed every axis
//! allows), straight from one end point to the next, one sample per period;
//! spindle, coolant and tool changes become events in order. Arcs and NURBS
//! are followed as the chord from their start to their end (the travel check
//! of the daemon uses their true extent). When the queue runs dry it stays
//! at rest and keeps yielding samples. Hold, resume, feed override and abort
//! come from `kerf_rt::retime::Retimed` over that stream, within limits on
//! the speed factor derived from the axes' acceleration and jerk.
//!
//! What it does not do: limit acceleration and jerk at the start and end of
//! a move or at a corner (speed changes there are steps). That is the
//! planner's job; kerfd's protocol behaviour does not depend on it.

use std::collections::VecDeque;
use std::convert::Infallible;
use std::sync::{Arc, Mutex, MutexGuard};

use kerf_config::Config;
use kerf_gcode::{Move, MoveKind, Spindle};
use kerf_rt::retime::{RetimeLimits, Retimed};
use kerf_rt::{Commands, Event, Item, MAX_AXES, MotionSource, Sample};

use crate::motion::{Feed, SetupError, Source};

/// Queue size in moves: the look-ahead of the configuration, at most 4096.
pub fn capacity(config: &Config) -> usize {
    config.lookahead_moves.clamp(16, 4096)
}

#[derive(Default)]
struct Queue {
    moves: VecDeque<Move>,
    /// A move has been taken and is being sampled.
    in_progress: bool,
    finished: bool,
}

fn lock(q: &Mutex<Queue>) -> MutexGuard<'_, Queue> {
    q.lock().unwrap_or_else(|e| e.into_inner())
}

struct Feeder {
    queue: Arc<Mutex<Queue>>,
    capacity: usize,
}

impl Feed for Feeder {
    fn try_push(&self, mv: Move) -> Result<(), Box<Move>> {
        let mut q = lock(&self.queue);
        if q.moves.len() >= self.capacity || q.finished {
            return Err(Box::new(mv));
        }
        q.moves.push_back(mv);
        Ok(())
    }

    fn flush(&self) {
        // The stand-in always runs to the end of what it has.
    }

    fn finish(&self) {
        lock(&self.queue).finished = true;
    }

    fn queued(&self) -> usize {
        let q = lock(&self.queue);
        q.moves.len() + usize::from(q.in_progress)
    }

    fn capacity(&self) -> usize {
        self.capacity
    }
}

/// A straight piece of the followed polyline.
struct Piece {
    from: [f64; MAX_AXES],
    to: [f64; MAX_AXES],
    length_mm: f64,
    done_mm: f64,
    speed_mm_s: f64,
}

/// The moves' end points, followed at their feed: the stream `Retimed` plays.
struct Polyline {
    queue: Arc<Mutex<Queue>>,
    /// For each configured axis (sample order), its index in X Y Z A B C.
    axes: Vec<usize>,
    max_vel_mm_s: Vec<f64>,
    period_s: f64,
    pos_mm: [f64; MAX_AXES],
    t_s: f64,
    piece: Option<Piece>,
    line: u32,
    out: VecDeque<Item>,
    started: bool,
    ended: bool,
}

enum Taken {
    Motion(Piece, u32),
    Event(Event),
    Nothing,
    Empty,
    Finished,
}

impl Polyline {
    fn take(&mut self) -> Taken {
        let mut q = lock(&self.queue);
        let Some(mv) = q.moves.pop_front() else {
            return if q.finished {
                Taken::Finished
            } else {
                Taken::Empty
            };
        };
        let (to, feed) = match &mv.kind {
            MoveKind::Rapid(g) => (g.to, f64::INFINITY),
            MoveKind::Line {
                geometry,
                feed_mm_s,
                ..
            } => (geometry.to, *feed_mm_s),
            MoveKind::Arc {
                geometry,
                feed_mm_s,
                ..
            } => (geometry.to, *feed_mm_s),
            MoveKind::Nurbs {
                geometry,
                feed_mm_s,
                ..
            } => (geometry.to, *feed_mm_s),
            MoveKind::Spindle(s) => {
                let rpm = match *s {
                    Spindle::Off => 0.0,
                    Spindle::Clockwise { rpm } => rpm,
                    Spindle::CounterClockwise { rpm } => -rpm,
                };
                return Taken::Event(Event::Spindle { rpm });
            }
            MoveKind::Coolant { mist, flood } => {
                return Taken::Event(Event::Coolant {
                    mist: *mist,
                    flood: *flood,
                });
            }
            MoveKind::ToolChange { tool } => {
                return Taken::Event(Event::ToolChange { tool: *tool });
            }
            MoveKind::Dwell { .. } | MoveKind::Pause { .. } | MoveKind::End => {
                return Taken::Nothing;
            }
        };
        let mut target = self.pos_mm;
        for (k, &i) in self.axes.iter().enumerate() {
            if let Some(v) = to.0.get(i) {
                target[k] = *v;
            }
        }
        let d: Vec<f64> = (0..self.axes.len())
            .map(|k| target[k] - self.pos_mm[k])
            .collect();
        let length_mm = d.iter().map(|x| x * x).sum::<f64>().sqrt();
        // The fastest speed along the piece that keeps every axis within its maximum.
        let mut limit = f64::INFINITY;
        for (k, dk) in d.iter().enumerate() {
            if dk.abs() > 1e-12 {
                limit = limit.min(self.max_vel_mm_s[k] * length_mm / dk.abs());
            }
        }
        let speed_mm_s = feed.min(limit);
        let speed_mm_s = if speed_mm_s.is_finite() && speed_mm_s > 0.0 {
            speed_mm_s
        } else {
            1.0
        };
        q.in_progress = true;
        Taken::Motion(
            Piece {
                from: self.pos_mm,
                to: target,
                length_mm,
                done_mm: 0.0,
                speed_mm_s,
            },
            mv.line,
        )
    }

    fn done_with_piece(&mut self) {
        self.piece = None;
        lock(&self.queue).in_progress = false;
    }
}

impl Iterator for Polyline {
    type Item = Result<Item, Infallible>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(item) = self.out.pop_front() {
            return Some(Ok(item));
        }
        if self.ended {
            return None;
        }
        if !self.started {
            self.started = true;
            return Some(Ok(Item::Sample(Sample {
                t_s: 0.0,
                pos_mm: self.pos_mm,
            })));
        }
        let mut budget_s = self.period_s;
        loop {
            if self.piece.is_none() {
                match self.take() {
                    Taken::Motion(p, line) => {
                        if line != self.line && line != 0 {
                            self.line = line;
                            self.out.push_back(Item::Event(Event::Line(line)));
                        }
                        self.piece = Some(p);
                    }
                    Taken::Event(e) => {
                        self.out.push_back(Item::Event(e));
                        continue;
                    }
                    Taken::Nothing => continue,
                    Taken::Empty => break,
                    Taken::Finished => {
                        if budget_s == self.period_s {
                            self.ended = true;
                            return self.out.pop_front().map(Ok);
                        }
                        break;
                    }
                }
            }
            let Some(p) = self.piece.as_mut() else { break };
            let left_s = (p.length_mm - p.done_mm) / p.speed_mm_s;
            if left_s <= budget_s {
                self.pos_mm = p.to;
                budget_s -= left_s;
                self.done_with_piece();
                continue;
            }
            p.done_mm += p.speed_mm_s * budget_s;
            let f = p.done_mm / p.length_mm;
            for k in 0..self.axes.len() {
                self.pos_mm[k] = p.from[k] + f * (p.to[k] - p.from[k]);
            }
            break;
        }
        self.t_s += self.period_s;
        self.out.push_back(Item::Sample(Sample {
            t_s: self.t_s,
            pos_mm: self.pos_mm,
        }));
        self.out.pop_front().map(Ok)
    }
}

struct StandIn(Retimed<Polyline>);

impl MotionSource for StandIn {
    type Error = String;
    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, String> {
        self.0.next(cmd).map_err(|e: Infallible| match e {})
    }
}

/// The stand-in's feeder and source; see the module documentation.
pub fn channel(
    config: &Config,
    start_mm: [f64; MAX_AXES],
) -> Result<(Box<dyn Feed>, Source), SetupError> {
    let axes = config.axis_indices();
    if axes.len() > MAX_AXES || axes.iter().any(|&i| i >= MAX_AXES) {
        return Err(format!(
            "the machine's axes {:?} are not among X Y Z A B C",
            config.axes.iter().map(|a| &a.name).collect::<Vec<_>>()
        ));
    }
    let queue = Arc::new(Mutex::new(Queue::default()));
    let vel: Vec<f64> = config.axes.iter().map(|a| a.max_velocity_mm_s).collect();
    let acc: Vec<f64> = config.axes.iter().map(|a| a.max_accel_mm_s2).collect();
    let jerk: Vec<f64> = config.axes.iter().map(|a| a.max_jerk_mm_s3).collect();
    let limits = RetimeLimits::for_axes(&vel, &vel, &acc, &jerk);
    let stream = Polyline {
        queue: queue.clone(),
        axes,
        max_vel_mm_s: vel,
        period_s: config.period_s,
        pos_mm: start_mm,
        t_s: 0.0,
        piece: None,
        line: 0,
        out: VecDeque::new(),
        started: false,
        ended: false,
    };
    let feeder = Feeder {
        queue,
        capacity: capacity(config),
    };
    Ok((
        Box::new(feeder),
        Box::new(StandIn(Retimed::new(stream, config.period_s, limits))),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use kerf_gcode::{Linear, PathControl, Position};

    fn line_to(x: f64, y: f64, feed_mm_s: f64, line: u32) -> Move {
        Move {
            line,
            kind: MoveKind::Line {
                geometry: Linear {
                    from: Position::default(),
                    to: Position([x, y, 0.0, 0.0, 0.0, 0.0]),
                },
                feed_mm_s,
                path: PathControl::default(),
            },
        }
    }

    #[test]
    fn follows_the_end_points_at_the_feed_and_ends_after_finish() {
        let config = Config::builtin();
        let (feed, mut source) = channel(&config, [0.0; MAX_AXES]).unwrap();
        feed.try_push(line_to(1.0, 0.0, 10.0, 1)).unwrap();
        feed.try_push(line_to(1.0, 1.0, 10.0, 2)).unwrap();
        assert_eq!(feed.queued(), 2);
        feed.finish();
        let cmd = Commands::default();
        let mut samples = Vec::new();
        let mut lines = Vec::new();
        while let Some(item) = source.next(&cmd).unwrap() {
            match item {
                Item::Sample(s) => samples.push(s),
                Item::Event(Event::Line(n)) => lines.push(n),
                _ => {}
            }
            assert!(samples.len() < 10_000);
        }
        assert_eq!(lines, vec![1, 2]);
        let last = samples.last().unwrap();
        assert_eq!((last.pos_mm[0], last.pos_mm[1]), (1.0, 1.0));
        // 2 mm at 10 mm/s: 0.2 s of 1 ms periods, give or take one.
        assert!((samples.len() as i64 - 201).abs() <= 2, "{}", samples.len());
        assert_eq!(feed.queued(), 0);
    }

    #[test]
    fn a_full_queue_gives_the_move_back() {
        let config = Config::builtin();
        let (feed, _source) = channel(&config, [0.0; MAX_AXES]).unwrap();
        for i in 0..feed.capacity() {
            feed.try_push(line_to(0.0, 0.0, 1.0, i as u32)).unwrap();
        }
        assert!(feed.try_push(line_to(0.0, 0.0, 1.0, 0)).is_err());
    }
}
