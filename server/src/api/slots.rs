//! The clocks of the live sessions. The 30 Hz period is cut into
//! [`SLOTS`] phases; each phase is one tokio task with one interval, and
//! every live session belongs to the least loaded phase. At each of its
//! ticks a slot takes each session's queued commands, runs the first half
//! of every session's tick, infers the CNN once for all of them (tract
//! costs less per sample in a batch, and the answer is the same bits
//! whatever the batch — `expert::cnn`), runs the second halves, then
//! carries out what the machines asked for (`live::Shell::apply`). A
//! session's end (recording finished, index updated) is handed to its own
//! task so the slot's other sessions are not held up.
//!
//! Why slots rather than one task per session: a session's task woke up
//! 60 times a second (30 ticks, 30 inputs), a slot wakes 30 times for all
//! of its sessions, and input waits in its queue for the next tick (the
//! latest input is all a tick uses). Spreading sessions over the phases
//! keeps each slot's work — and so the tick lateness — short.
//!
//! Missed ticks are *skipped* (`MissedTickBehavior::Skip`): after a stall
//! a slot resumes on its original 30 Hz grid instead of bursting through
//! the missed ticks back to back — a burst would make the car jump under
//! the driver's hands. The simulation just runs slower for the stalled
//! moment (its time is the tick count); skipped ticks are counted in
//! `drivecoach_ticks_skipped`.

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use tokio::sync::mpsc;
use tokio::time::{Instant, Interval, MissedTickBehavior};
use tokio_util::task::TaskTracker;
use tokio_util::task::task_tracker::TaskTrackerToken;

use super::live::{Ended, Ending, Shell, TICK_PERIOD};
use super::metrics::Metrics;
use crate::expert::cnn::{CnnBatcher, CnnModel};
use crate::expert::features::FeatureMatrix;
use crate::session::machine::TickStart;
use crate::session::spec::ExpertSlot;

/// Phases of the 30 Hz period: one slot every ≈ 2 ms, so at 500 sessions
/// a slot holds about 31 — its CNN batch (tract's per-sample cost falls
/// until a batch of about 8, then stays flat), and its share of the work
/// (a slot of 31 sessions takes about 1.5 ms: the last frame of a slot is
/// that late). Measured with `scripts/loadbench.sh`: 32 slots and 8 slots
/// cost the same CPU per session; 8 made frames later.
pub const SLOTS: usize = 16;

/// What happens when a session has ended (the hub forgets it).
pub type OnEnd = Box<dyn FnOnce(Ended) + Send>;

struct Joined {
    shell: Box<Shell>,
    on_end: OnEnd,
    /// Counts the session in the tracker until it has ended.
    token: TaskTrackerToken,
}

#[derive(Debug)]
struct SlotHandle {
    add: mpsc::UnboundedSender<Joined>,
    load: Arc<AtomicUsize>,
}

/// The slots.
#[derive(Debug)]
pub struct Slots {
    slots: Vec<SlotHandle>,
    /// Every session from joining until its end is carried out.
    sessions: TaskTracker,
}

impl Slots {
    /// `count` slots (≥ 1) on this runtime, their phases spread over the
    /// period from now; each ends when this is dropped and it is empty.
    pub fn new(count: usize, metrics: Arc<Metrics>) -> Self {
        let count = count.max(1);
        let origin = Instant::now();
        let sessions = TaskTracker::new();
        let slots = (0..count)
            .map(|k| {
                let (add, rx) = mpsc::unbounded_channel();
                let load = Arc::new(AtomicUsize::new(0));
                let phase = origin + TICK_PERIOD * k as u32 / count as u32;
                let slot = Slot {
                    rx,
                    phase,
                    load: Arc::clone(&load),
                    metrics: Arc::clone(&metrics),
                    sessions: sessions.clone(),
                    entries: Vec::new(),
                    model: None,
                };
                tokio::spawn(slot.run());
                SlotHandle { add, load }
            })
            .collect();
        Self { slots, sessions }
    }

    /// Give a session to the least loaded slot; `on_end` runs once its
    /// end is carried out.
    pub fn add(&self, shell: Shell, on_end: OnEnd) {
        let Some(slot) = self
            .slots
            .iter()
            .min_by_key(|s| s.load.load(Ordering::Relaxed))
        else {
            return;
        };
        slot.load.fetch_add(1, Ordering::Relaxed);
        let joined = Joined {
            shell: Box::new(shell),
            on_end,
            token: self.sessions.token(),
        };
        if let Err(mpsc::error::SendError(j)) = slot.add.send(joined) {
            // The slot's task is gone (the runtime is shutting down).
            tracing::error!(session = %j.shell.id, "no slot to run the session");
        }
    }

    /// Wait until every session added has ended.
    pub async fn wait(&self) {
        self.sessions.close();
        self.sessions.wait().await;
        self.sessions.reopen();
    }
}

struct Slot {
    rx: mpsc::UnboundedReceiver<Joined>,
    phase: Instant,
    load: Arc<AtomicUsize>,
    metrics: Arc<Metrics>,
    sessions: TaskTracker,
    entries: Vec<Joined>,
    /// The CNN of this slot's sessions (the server loads one).
    model: Option<Arc<CnnModel>>,
}

thread_local! {
    /// The CNN batcher of this worker thread (plans' states and buffers).
    static BATCHER: std::cell::RefCell<Option<CnnBatcher>> = const { std::cell::RefCell::new(None) };
}

impl Slot {
    /// The interval of this slot's grid, from its next deadline.
    fn interval(&self) -> Interval {
        let now = Instant::now();
        let periods = (now.saturating_duration_since(self.phase).as_nanos()
            / TICK_PERIOD.as_nanos().max(1)) as u32;
        let mut interval =
            tokio::time::interval_at(self.phase + TICK_PERIOD * (periods + 1), TICK_PERIOD);
        interval.set_missed_tick_behavior(MissedTickBehavior::Skip);
        interval
    }

    async fn run(mut self) {
        let mut interval: Option<Interval> = None;
        let mut last_deadline: Option<Instant> = None;
        let mut matrices: Vec<FeatureMatrix> = Vec::new();
        let mut asking: Vec<usize> = Vec::new();
        let mut stepping: Vec<usize> = Vec::new();
        let mut answers = Vec::new();
        loop {
            let deadline = match interval.as_mut() {
                // Empty: sleep until a session joins (no idle ticking).
                None => match self.rx.recv().await {
                    Some(j) => {
                        self.entries.push(j);
                        interval = Some(self.interval());
                        last_deadline = None;
                        continue;
                    }
                    None => return,
                },
                Some(i) => tokio::select! {
                    biased;
                    joined = self.rx.recv() => {
                        match joined {
                            Some(j) => self.entries.push(j),
                            None if self.entries.is_empty() => return,
                            None => {}
                        }
                        continue;
                    }
                    deadline = i.tick() => deadline,
                },
            };
            if let Some(last) = last_deadline {
                let periods = (deadline - last).as_nanos() / TICK_PERIOD.as_nanos().max(1);
                if periods > 1 {
                    self.metrics
                        .ticks_skipped
                        .inc_by((periods as u64 - 1) * self.entries.len() as u64);
                }
            }
            last_deadline = Some(deadline);

            // First halves (with the commands queued since the last tick).
            matrices.clear();
            asking.clear();
            stepping.clear();
            for (k, e) in self.entries.iter_mut().enumerate() {
                let now = Instant::now();
                self.metrics
                    .tick_lateness
                    .observe((now - deadline).as_secs_f64());
                let shell = &mut e.shell;
                shell.take_commands(now);
                match shell.machine.begin_tick(now - shell.origin, &mut shell.out) {
                    TickStart::Idle => {}
                    TickStart::Stepping(None) => stepping.push(k),
                    TickStart::Stepping(Some(m)) => {
                        if self.model.is_none()
                            && let ExpertSlot::Cnn(r) = shell.machine.session().expert_slot()
                        {
                            self.model = Some(Arc::clone(r.model()));
                        }
                        matrices.push(m);
                        asking.push(k);
                        stepping.push(k);
                    }
                }
            }
            // One CNN call for the slot, on this worker thread's batcher:
            // slots follow each other every 2 ms on a thread, so its plan
            // buffers stay in cache (a batcher per slot was reused only
            // every 33 ms and ran about twice as slow in the server).
            answers.clear();
            if let Some(model) = self.model.as_ref().filter(|_| !matrices.is_empty()) {
                BATCHER.with_borrow_mut(|b| {
                    let b = match b {
                        Some(b) if Arc::ptr_eq(b.model(), model) => b,
                        other => other.insert(model.batcher()),
                    };
                    b.infer(&matrices, &mut answers);
                });
            }
            let mut answer = answers.drain(..);
            let mut asked = asking.iter().peekable();
            for &k in &stepping {
                let cnn = if asked.peek() == Some(&&k) {
                    asked.next();
                    answer.next()
                } else {
                    None
                };
                if let Some(e) = self.entries.get_mut(k) {
                    let shell = &mut e.shell;
                    shell.machine.end_tick(cnn, &mut shell.out);
                }
            }
            drop(answer);
            // Carry out the outputs; hand ends to their own tasks.
            let mut k = 0;
            while k < self.entries.len() {
                let ended = self.entries[k].shell.apply();
                self.metrics
                    .tick_done_lateness
                    .observe((Instant::now() - deadline).as_secs_f64());
                match ended {
                    None => k += 1,
                    Some(info) => {
                        let Joined {
                            shell,
                            on_end,
                            token,
                        } = self.entries.swap_remove(k);
                        self.load.fetch_sub(1, Ordering::Relaxed);
                        self.sessions.spawn(async move {
                            let ended = Ending { shell, info }.finish().await;
                            on_end(ended);
                            drop(token);
                        });
                    }
                }
            }
            if self.entries.is_empty() {
                interval = None;
            }
        }
    }
}
