//! The progress line of long commands, on stderr: the phase, simulated time out of the
//! total, events per second and the time left. It is drawn only when stderr is a
//! terminal and the user did not ask for quiet, and it is cleared when the work ends,
//! so nothing of it reaches stdout, a log file or `summary.json`. The handle also carries
//! what the caller asks of the run: to stop (`cancel`: the driver looks between stretches
//! of events and stops, leaving its last checkpoint to resume from), and, for a caller
//! that steps the run (Python's `Simulation`), a [`Hold`] at a time.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressFinish, ProgressStyle};

/// Resolution of the bar: positions per whole run.
const TICKS: u64 = 10_000;

/// A handle on one progress line (cheap to clone; a hidden one does nothing).
#[derive(Clone)]
pub struct Progress {
    bar: ProgressBar,
    span: Arc<Mutex<Span>>,
    cancel: Arc<AtomicBool>,
    hold: Option<Arc<Hold>>,
}

/// The simulated-time range the bar covers, its unit, and the last rate measurement.
struct Span {
    from: f64,
    to: f64,
    unit: &'static str,
    last: Option<(Instant, u64)>,
    rate: f64,
    /// What the engine adds to the line (the sector engine's undo and border counts).
    detail: String,
}

impl Progress {
    /// A progress line if `wanted` and stderr is a terminal, else a hidden one.
    pub fn new(wanted: bool) -> Progress {
        let target = if wanted && std::io::stderr().is_terminal() {
            ProgressDrawTarget::stderr()
        } else {
            ProgressDrawTarget::hidden()
        };
        // Cleared however the work ends, an error included.
        let bar = ProgressBar::with_draw_target(Some(TICKS), target)
            .with_finish(ProgressFinish::AndClear);
        bar.set_style(
            ProgressStyle::with_template("{prefix:>11} [{bar:30}] {msg}, ETA {eta}")
                .expect("a valid template")
                .progress_chars("=> "),
        );
        Progress {
            bar,
            span: Arc::new(Mutex::new(Span {
                from: 0.0,
                to: 1.0,
                unit: "s",
                last: None,
                rate: f64::NAN,
                detail: String::new(),
            })),
            cancel: Arc::new(AtomicBool::new(false)),
            hold: None,
        }
    }

    /// This handle, with the run held by `hold` (see [`Hold`]).
    pub fn with_hold(mut self, hold: Arc<Hold>) -> Progress {
        self.hold = Some(hold);
        self
    }

    /// The caller's hold on the run, if it steps it.
    pub fn hold(&self) -> Option<&Hold> {
        self.hold.as_deref()
    }

    /// Ask the work to stop at its next look (from any thread, e.g. on Ctrl-C).
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    /// Whether the work was asked to stop.
    pub fn cancelled(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    /// A progress line that is never drawn (library callers, tests, sweep points).
    pub fn hidden() -> Progress {
        Progress::new(false)
    }

    pub fn is_hidden(&self) -> bool {
        self.bar.is_hidden()
    }

    /// The whole run covers simulated times `from..to` (in `unit`).
    pub fn span(&self, from: f64, to: f64, unit: &'static str) {
        let mut s = self.span.lock().expect("no panic holds it");
        s.from = from;
        s.to = to;
        s.unit = unit;
        self.bar.reset_eta();
    }

    /// The phase now running (settle, equilibrate, average, …).
    pub fn phase(&self, name: &'static str) {
        self.bar.set_prefix(name);
    }

    /// The run has reached simulated time `t` after `events` events in all.
    pub fn at(&self, t: f64, events: u64) {
        if self.bar.is_hidden() {
            return;
        }
        let mut s = self.span.lock().expect("no panic holds it");
        let now = Instant::now();
        match s.last {
            Some((then, before)) if now - then >= Duration::from_millis(500) => {
                s.rate = events.saturating_sub(before) as f64 / (now - then).as_secs_f64();
                s.last = Some((now, events));
            }
            None => s.last = Some((now, events)),
            _ => {}
        }
        let width = s.to - s.from;
        let frac = if width > 0.0 {
            ((t - s.from) / width).clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.bar.set_position((frac * TICKS as f64) as u64);
        // Callers that count no events (a bench over workloads) show no rate.
        let rate = match (events, s.rate.is_finite()) {
            (0, _) => String::new(),
            (_, true) => format!(", {:.2} M events/s", s.rate / 1e6),
            (_, false) => ", … events/s".to_string(),
        };
        self.bar.set_message(format!(
            "t = {t:.3} / {:.3} {}{rate}{}",
            s.to, s.unit, s.detail
        ));
    }

    /// Text appended to the line from now on (empty: none).
    pub fn detail(&self, text: String) {
        self.span.lock().expect("no panic holds it").detail = text;
    }

    /// A line above the bar (or nothing when hidden: the caller prints its own log).
    pub fn println(&self, line: impl AsRef<str>) {
        self.bar.println(line);
    }

    /// Remove the line: the work is done (or failed).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

/// Where a held run stands: paused at `time` after `events` events and `collisions`
/// collisions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Paused {
    pub time: f64,
    pub events: u64,
    pub collisions: u64,
}

/// What the caller asks a paused run.
#[derive(Clone, Debug, PartialEq)]
pub enum Ask {
    /// Every particle at the clock, in id order.
    States,
    /// The protocol's instantaneous observables (the pan's ω_t and ω_r), as JSON.
    Now,
    /// Write a checkpoint into the run's folder now.
    Checkpoint,
}

/// The run's answer.
#[derive(Clone, Debug)]
pub enum Answer {
    States(Vec<crate::state::State>),
    Now(serde_json::Value),
    Done(Result<(), String>),
}

/// Where the caller's [`Hold::go_to`] found the run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reached {
    Paused(Paused),
    /// The run ended before the time (its thread returns its result).
    Ended,
    /// Still running: ask again.
    NotYet,
}

/// What wakes a paused run.
pub enum Wake {
    /// A question to answer (then pause again).
    Ask(Ask),
    /// The clock may move on.
    Go,
}

#[derive(Default)]
struct HoldState {
    /// The run pauses once its clock reaches this.
    until: f64,
    /// Where the run is paused, while it is.
    at: Option<Paused>,
    asked: Option<Ask>,
    answer: Option<Answer>,
    /// The run ended (its thread returned) or was released.
    over: bool,
}

/// A caller stepping a run: the run pauses when its clock reaches `until` (stopping the
/// engine there changes no event, so stepping in pieces is the same computation as one
/// run), answers the caller's questions about its state, and goes on when the caller
/// moves `until`. The run's side is [`Hold::pause`]; the caller's, [`Hold::go_to`] and
/// [`Hold::ask`].
#[derive(Default)]
pub struct Hold {
    state: Mutex<HoldState>,
    cv: Condvar,
}

impl Hold {
    /// A hold that pauses the run as soon as it has built its engine.
    pub fn new() -> Arc<Hold> {
        Arc::new(Hold::default())
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, HoldState> {
        self.state.lock().expect("no panic holds it")
    }

    /// The time the run is to pause at.
    pub fn until(&self) -> f64 {
        self.lock().until
    }

    /// The run's side: paused at `p`, wait for a question or for the clock to move on.
    pub fn pause(&self, p: Paused) -> Wake {
        let mut g = self.lock();
        g.at = Some(p);
        self.cv.notify_all();
        loop {
            if let Some(a) = g.asked.take() {
                return Wake::Ask(a);
            }
            if g.until > p.time || g.over {
                g.at = None;
                return Wake::Go;
            }
            g = self.cv.wait(g).expect("no panic holds it");
        }
    }

    /// The run's side: the answer to the last question.
    pub fn answer(&self, a: Answer) {
        self.lock().answer = Some(a);
        self.cv.notify_all();
    }

    /// The run's thread has returned (or the caller lets it go): wake everyone.
    pub fn end(&self) {
        self.lock().over = true;
        self.cv.notify_all();
    }

    /// The caller's side: let the run go on to `t` and wait, at most `patience`, until
    /// it pauses there. A time at or before the pause returns at once.
    pub fn go_to(&self, t: f64, patience: std::time::Duration) -> Reached {
        let deadline = Instant::now() + patience;
        let mut g = self.lock();
        if g.until < t {
            g.until = t;
            self.cv.notify_all();
        }
        loop {
            if let Some(p) = g.at
                && p.time >= t
            {
                return Reached::Paused(p);
            }
            if g.over {
                return Reached::Ended;
            }
            let now = Instant::now();
            if now >= deadline {
                return Reached::NotYet;
            }
            g = self
                .cv
                .wait_timeout(g, deadline - now)
                .expect("no panic holds it")
                .0;
        }
    }

    /// The caller's side: ask the paused run; `None` when it is not paused (it ended).
    pub fn ask(&self, a: Ask) -> Option<Answer> {
        let mut g = self.lock();
        g.at?;
        g.asked = Some(a);
        g.answer = None;
        self.cv.notify_all();
        loop {
            if let Some(ans) = g.answer.take() {
                return Some(ans);
            }
            if g.over {
                return None;
            }
            g = self.cv.wait(g).expect("no panic holds it");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    /// A run's side as the driver plays it: a clock in steps of 1, paused where held.
    fn a_run(hold: Arc<Hold>) -> std::thread::JoinHandle<u64> {
        std::thread::spawn(move || {
            let mut answered = 0;
            for k in 0..=10u64 {
                let t = k as f64;
                while t >= hold.until() {
                    let p = Paused {
                        time: t,
                        events: k,
                        collisions: 0,
                    };
                    match hold.pause(p) {
                        Wake::Go => break,
                        Wake::Ask(_) => {
                            answered += 1;
                            hold.answer(Answer::Now(serde_json::json!(t)));
                        }
                    }
                }
            }
            hold.end();
            answered
        })
    }

    #[test]
    fn a_held_run_pauses_where_asked_answers_there_and_ends() {
        let hold = Hold::new();
        let run = a_run(hold.clone());
        let long = Duration::from_secs(10);
        assert_eq!(
            hold.go_to(f64::NEG_INFINITY, long),
            Reached::Paused(Paused {
                time: 0.0,
                events: 0,
                collisions: 0
            })
        );
        let Reached::Paused(p) = hold.go_to(3.0, long) else {
            panic!("not paused at 3")
        };
        assert_eq!((p.time, p.events), (3.0, 3));
        // A time already reached returns at once, where the run stands.
        assert_eq!(hold.go_to(2.0, long), Reached::Paused(p));
        match hold.ask(Ask::Now) {
            Some(Answer::Now(v)) => assert_eq!(v, serde_json::json!(3.0)),
            other => panic!("{other:?}"),
        }
        assert_eq!(hold.go_to(20.0, long), Reached::Ended);
        assert!(hold.ask(Ask::States).is_none());
        assert_eq!(run.join().unwrap(), 1);
    }

    #[test]
    fn a_caller_that_waits_too_little_hears_not_yet() {
        let hold = Hold::new();
        // No run: nothing ever pauses.
        assert_eq!(hold.go_to(1.0, Duration::from_millis(5)), Reached::NotYet);
        hold.end();
        assert_eq!(hold.go_to(1.0, Duration::from_millis(5)), Reached::Ended);
    }
}
