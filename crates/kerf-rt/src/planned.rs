//! The planned motion source: a part program's canonical moves, fed from any
//! thread, through the planner and the interpolator, obeying the operator.
//!
//! [`channel`] gives a [`Feeder`] (the side that reads the program: the CLI,
//! or a daemon connection) and a [`PlannedSource`] (the side `run_job` drives
//! on its producer thread). Moves travel through an unbounded channel, but the
//! feeder refuses a move once `capacity` moves are queued and not yet executed,
//! so the reader can apply backpressure; the source drains the channel before
//! every period.
//!
//! The operator's commands act through the planner: a hold brakes along the
//! path within every limit and the source reports [`Item::Held`] at rest; a
//! resume (or the cycle start after an M0/M1 pause) continues from that exact
//! point; an override changes the feed within the hard limits; an abort brakes
//! as fast as the limits allow and ends the job; an emergency stop ends it at
//! once.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel as mpsc_channel};

use kerf_config::Config;
use kerf_gcode::canonical::Move;
use kerf_geom::Point;
use kerf_interp::{AnyInterpolator, InterpError, PlannedItem, PlannedSampler};
use kerf_plan::Action;

use crate::backend::{Event, MAX_AXES, Sample};
use crate::control::Commands;
use crate::source::{Item, MotionSource};

/// Axes the planned source drives (X Y Z).
const AXES: usize = 3;

enum Feed {
    Move(Move),
    Flush,
    Finish,
}

/// Counters shared by both ends.
#[derive(Default)]
struct Shared {
    /// Moves the feeder has sent.
    sent: AtomicU64,
    /// Moves the source has executed (all before this count are done).
    done: AtomicU64,
    /// The source has ended (finished, aborted or failed).
    ended: AtomicBool,
}

/// The move queue is full: stop reading and try again later (TCP backpressure).
#[derive(Debug)]
pub struct Full(pub Box<Move>);

/// Why a planned source could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PlannedError {
    #[error("{0}")]
    Interp(#[from] InterpError),
    #[error("the planned source drives {AXES} axes (X Y Z); the configuration has {0}")]
    Axes(usize),
}

/// The reading side: sends moves to the source.
pub struct Feeder {
    tx: Sender<Feed>,
    shared: Arc<Shared>,
    capacity: usize,
}

impl Feeder {
    /// Queues a move, or gives it back if `capacity` moves are queued.
    pub fn try_push(&self, mv: Move) -> Result<(), Full> {
        if self.queued() >= self.capacity {
            return Err(Full(Box::new(mv)));
        }
        self.shared.sent.fetch_add(1, Ordering::AcqRel);
        self.tx.send(Feed::Move(mv)).map_err(|e| match e.0 {
            Feed::Move(mv) => Full(Box::new(mv)),
            _ => unreachable!("only a move was sent"),
        })
    }

    /// Queues a move, waiting (polling every 2 ms) while the queue is full;
    /// false if the source ended first (finished, aborted or failed), which
    /// bounds the wait.
    pub fn push_waiting(&self, mv: Move) -> bool {
        let mut mv = mv;
        loop {
            match self.try_push(mv) {
                Ok(()) => return true,
                Err(Full(back)) => {
                    if self.ended() {
                        return false;
                    }
                    mv = *back;
                    std::thread::sleep(std::time::Duration::from_millis(2));
                }
            }
        }
    }

    /// The stream paused: run to rest at the end of what was sent (a later move
    /// then starts from rest there).
    pub fn flush(&self) {
        let _ = self.tx.send(Feed::Flush);
    }

    /// No more moves: the source ends once at rest at the end of the program.
    pub fn finish(&self) {
        let _ = self.tx.send(Feed::Finish);
    }

    /// Moves sent and not yet executed.
    pub fn queued(&self) -> usize {
        let sent = self.shared.sent.load(Ordering::Acquire);
        let done = self.shared.done.load(Ordering::Acquire);
        sent.saturating_sub(done) as usize
    }

    /// Moves the queue holds before [`Feeder::try_push`] refuses.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Whether the source has ended (program finished, aborted or failed).
    pub fn ended(&self) -> bool {
        self.shared.ended.load(Ordering::Acquire)
    }
}

/// The motion source for `run_job`. See the module comment.
pub struct PlannedSource {
    sampler: PlannedSampler<AXES, AnyInterpolator>,
    rx: Receiver<Feed>,
    shared: Arc<Shared>,
    /// For each move received and not yet executed: the planner's sequence
    /// count right after it was pushed (it is done once the planner's
    /// `done_seq` reaches that count).
    markers: std::collections::VecDeque<u64>,
    received: u64,
    finishing: bool,
    hold: bool,
    resumes: Option<u32>,
    feed_scale: f64,
    held_reported: bool,
    aborting: bool,
    line: u32,
    period_s: f64,
    start_index: u64,
    pending: std::collections::VecDeque<Item>,
    /// Scratch of `braking_tail`.
    tail: Vec<kerf_interp::Sample<AXES>>,
}

/// A feeder and its source for a machine with `config`, at rest at `start_mm`.
pub fn channel(
    config: &Config,
    start_mm: [f64; MAX_AXES],
) -> Result<(Feeder, PlannedSource), PlannedError> {
    if config.axes.len() != AXES {
        return Err(PlannedError::Axes(config.axes.len()));
    }
    let start = Point::<AXES>::from_fn(|i, _| start_mm[i]);
    let sampler = PlannedSampler::new(config, start, AnyInterpolator::new(config.interpolator))?;
    let (tx, rx) = mpsc_channel();
    let shared = Arc::new(Shared::default());
    let capacity = config.lookahead_moves;
    Ok((
        Feeder {
            tx,
            shared: shared.clone(),
            capacity,
        },
        PlannedSource {
            sampler,
            rx,
            shared,
            markers: Default::default(),
            received: 0,
            finishing: false,
            hold: false,
            resumes: None,
            feed_scale: 1.0,
            held_reported: false,
            aborting: false,
            line: 0,
            period_s: config.period_s,
            start_index: 0,
            pending: Default::default(),
            tail: Vec::new(),
        },
    ))
}

impl PlannedSource {
    /// The interpreter's machine position is kept by the caller; this is the
    /// last commanded position.
    pub fn position(&self) -> [f64; MAX_AXES] {
        let p = self.sampler.position();
        let mut out = [0.0; MAX_AXES];
        out[..AXES].copy_from_slice(p.as_slice());
        out
    }

    fn drain(&mut self) -> Result<(), InterpError> {
        loop {
            match self.rx.try_recv() {
                Ok(Feed::Move(mv)) if self.aborting => {
                    // Sent before the feeder heard of the abort: never run,
                    // and no error (the job ends as aborted, at rest).
                    drop(mv);
                    self.received += 1;
                    self.shared.done.fetch_add(1, Ordering::AcqRel);
                }
                Ok(Feed::Move(mv)) => {
                    self.received += 1;
                    self.sampler.push(mv)?;
                    self.markers.push_back(self.sampler.planner().next_seq());
                }
                Ok(Feed::Flush) => self.sampler.flush(),
                Ok(Feed::Finish) => {
                    self.sampler.flush();
                    self.finishing = true;
                }
                Err(TryRecvError::Empty) => return Ok(()),
                Err(TryRecvError::Disconnected) => {
                    self.sampler.flush();
                    self.finishing = true;
                    return Ok(());
                }
            }
        }
    }

    /// Counts the moves the planner has finished.
    fn account(&mut self) {
        let done_seq = self.sampler.planner().done_seq();
        let mut done = self.shared.done.load(Ordering::Acquire);
        while let Some(&m) = self.markers.front() {
            if m > done_seq {
                break;
            }
            self.markers.pop_front();
            done += 1;
        }
        self.shared.done.store(done, Ordering::Release);
    }

    fn obey(&mut self, cmd: &Commands) {
        if let Some(r) = self.resumes
            && r != cmd.resumes
            && !cmd.hold
        {
            // A cycle start: ends an operator hold and a program pause alike.
            self.sampler.planner_mut().resume();
            self.held_reported = false;
        }
        self.resumes = Some(cmd.resumes);
        if cmd.hold != self.hold {
            self.hold = cmd.hold;
            if cmd.hold {
                self.sampler.planner_mut().hold();
            } else {
                self.sampler.planner_mut().resume();
            }
            self.held_reported = false;
        }
        let scale = cmd.feed_scale();
        if scale != self.feed_scale {
            self.feed_scale = scale;
            self.sampler.planner_mut().set_feed_override(scale);
        }
        if cmd.abort && !self.aborting {
            self.aborting = true;
            self.sampler.planner_mut().abort();
        }
    }

    fn rest_sample(&mut self) -> Result<kerf_interp::Sample<AXES>, InterpError> {
        self.sampler.rest_sample().inspect_err(|_| {
            self.shared.ended.store(true, Ordering::Release);
        })
    }

    /// Checks every sample with `kerf_interp::verify` (on by default in debug
    /// builds): a breach ends the job with an error naming the line.
    pub fn set_verify(&mut self, on: bool) {
        self.sampler.set_verify(on);
    }

    fn sample(&self, s: kerf_interp::Sample<AXES>) -> Item {
        Item::Sample(self.to_sample(&s))
    }

    fn to_sample(&self, s: &kerf_interp::Sample<AXES>) -> Sample {
        let mut pos = [0.0; MAX_AXES];
        pos[..AXES].copy_from_slice(s.position.as_slice());
        let t_s = (s.index - self.start_index) as f64 * self.period_s;
        Sample { t_s, pos_mm: pos }
    }
}

impl MotionSource for PlannedSource {
    type Error = InterpError;

    fn braking_tail(&mut self, max: usize, tail: &mut Vec<Sample>) -> bool {
        tail.clear();
        if !self.pending.is_empty() {
            // A sample is made but not yet yielded: the tail would begin after it.
            return false;
        }
        let mut own = std::mem::take(&mut self.tail);
        let complete = self.sampler.braking_tail(max, &mut own);
        tail.extend(own.iter().map(|s| self.to_sample(s)));
        self.tail = own;
        complete
    }

    fn next(&mut self, cmd: &Commands) -> Result<Option<Item>, InterpError> {
        if let Some(item) = self.pending.pop_front() {
            return Ok(Some(item));
        }
        if cmd.emergency_stop {
            self.shared.ended.store(true, Ordering::Release);
            return Ok(None);
        }
        if let Err(e) = self.drain() {
            self.shared.ended.store(true, Ordering::Release);
            return Err(e);
        }
        self.obey(cmd);
        let item = match self.sampler.next_item() {
            Ok(item) => item,
            Err(e) => {
                // The sample stream's checker found a breach (kerf_interp::verify):
                // the sample is not executed, the job ends in alarm.
                self.shared.ended.store(true, Ordering::Release);
                return Err(e);
            }
        };
        self.account();
        match item {
            Some(PlannedItem::Sample(s)) => {
                if s.line != self.line && s.line != 0 {
                    self.line = s.line;
                    let item = self.sample(s);
                    self.pending.push_back(item);
                    return Ok(Some(Item::Event(Event::Line(s.line))));
                }
                Ok(Some(self.sample(s)))
            }
            Some(PlannedItem::Action { line, action }) => {
                self.line = line;
                let event = match action {
                    Action::Spindle { rpm } => Some(Event::Spindle { rpm }),
                    Action::Coolant { mist, flood } => Some(Event::Coolant { mist, flood }),
                    Action::ToolChange { tool } => Some(Event::ToolChange { tool }),
                    Action::Output {
                        index,
                        value,
                        analog,
                    } => Some(Event::Output {
                        index,
                        value,
                        analog,
                    }),
                    Action::Pause { .. } | Action::Dwell { .. } | Action::End => None,
                };
                match event {
                    Some(e) => Ok(Some(Item::Event(e))),
                    None => Ok(Some(Item::Event(Event::Line(line)))),
                }
            }
            None => {
                // At rest with nothing to do now.
                let planner = self.sampler.planner();
                if self.aborting {
                    self.shared.ended.store(true, Ordering::Release);
                    return Ok(None);
                }
                if planner.is_held() {
                    let rest = self.rest_sample()?;
                    if !self.held_reported {
                        self.held_reported = true;
                        let item = self.sample(rest);
                        self.pending.push_back(item);
                        return Ok(Some(Item::Held));
                    }
                    return Ok(Some(self.sample(rest)));
                }
                if self.finishing && !planner.has_pending() {
                    self.shared.ended.store(true, Ordering::Release);
                    return Ok(None);
                }
                // Waiting for moves: hold the position, time goes on.
                let rest = self.rest_sample()?;
                Ok(Some(self.sample(rest)))
            }
        }
    }
}
