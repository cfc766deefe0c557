//! The progress line of long commands, on stderr: the phase, simulated time out of the
//! total, events per second and the time left. It is drawn only when stderr is a
//! terminal and the user did not ask for quiet, and it is cleared when the work ends,
//! so nothing of it reaches stdout, a log file or `summary.json`. The handle also carries
//! the caller's request to stop (`cancel`): the run's driver looks at it between
//! stretches of events and stops, leaving its last checkpoint to resume from.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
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
        }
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
