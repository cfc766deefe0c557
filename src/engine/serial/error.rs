//! What can go wrong in an engine, as values a caller can match on.

use std::fmt;

/// An engine error: a system the engine cannot hold, a snapshot that does not fit it, or
/// a broken invariant found between stretches (named by particles, event and time).
#[derive(Clone, Debug, PartialEq)]
pub enum EngineError {
    /// More particles than a neighbour-list entry can index.
    TooManyParticles { n: usize, limit: usize },
    /// The cell grid cannot be laid out (a periodic side too short for three cells).
    Grid(String),
    /// A snapshot of another size, time or TC setting than the engine it is restored into.
    SnapshotMismatch {
        snapshot: (usize, f64, usize),
        engine: (usize, f64, usize),
    },
    /// A broken invariant (see the engine's `fault` and `check_invariants`).
    Invariant(Fault),
}

/// A broken invariant, with the particles (external ids) and times that name it.
#[derive(Clone, Debug, PartialEq)]
pub enum Fault {
    /// A popped event earlier than the clock.
    TimeReversal {
        event: u64,
        particle: u32,
        time: f64,
        clock: f64,
    },
    /// A collision found deeper than the tolerance.
    OverlappedCollision {
        pair: (u32, u32),
        depth: f64,
        time: f64,
        tolerance: f64,
        count: u64,
    },
    /// A non-finite particle state.
    NonFinite {
        particle: u32,
        time: f64,
        detail: String,
    },
    /// A particle whose own time is after the clock.
    AheadOfClock { particle: u32, own: f64, clock: f64 },
    /// A queue entry that differs from the particle's stored event.
    QueueMismatch {
        particle: u32,
        queued: f64,
        event: f64,
    },
    /// A pending event in the past.
    EventInPast {
        particle: u32,
        event: f64,
        clock: f64,
    },
    /// Two particles closer than contact by more than the tolerance.
    Overlap {
        pair: (u32, u32),
        depth: f64,
        time: f64,
        tolerance: f64,
    },
    /// An event found a sphere already past its time (a caller that splits the calendar
    /// ran that sphere ahead), with no checkpoint to repair it from: the run is no longer
    /// the serial loop's.
    OrderViolation { count: u64, time: f64 },
}

impl fmt::Display for EngineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EngineError::TooManyParticles { n, limit } => {
                write!(f, "{n} particles exceed the engine's limit of {limit}")
            }
            EngineError::Grid(msg) => write!(f, "{msg}"),
            EngineError::SnapshotMismatch { snapshot, engine } => write!(
                f,
                "the snapshot ({} particles at t = {}, TC memory {}) does not match the engine \
                 ({} at t = {}, TC memory {})",
                snapshot.0, snapshot.1, snapshot.2, engine.0, engine.1, engine.2
            ),
            EngineError::Invariant(fault) => write!(f, "{fault}"),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::TimeReversal {
                event,
                particle,
                time,
                clock,
            } => write!(
                f,
                "time ran backwards: event {event} of particle {particle} at t = {time:.17e} s \
                 precedes the clock {clock:.17e} s"
            ),
            Fault::OverlappedCollision {
                pair: (a, b),
                depth,
                time,
                tolerance,
                count,
            } => write!(
                f,
                "particles {a} and {b} collided overlapping by {depth:.3e} contact diameters at \
                 t = {time:.17e} s (tolerance {tolerance:e}; {count} overlapped collisions in all)"
            ),
            Fault::NonFinite {
                particle,
                time,
                detail,
            } => write!(
                f,
                "particle {particle} has a non-finite state at t = {time:.17e} s: {detail}"
            ),
            Fault::AheadOfClock {
                particle,
                own,
                clock,
            } => write!(
                f,
                "particle {particle} is ahead of the clock: own time {own:.17e} s > {clock:.17e} s"
            ),
            Fault::QueueMismatch {
                particle,
                queued,
                event,
            } => write!(
                f,
                "the calendar holds t = {queued:.17e} s for particle {particle}, whose next \
                 event is at {event:.17e} s"
            ),
            Fault::EventInPast {
                particle,
                event,
                clock,
            } => write!(
                f,
                "particle {particle}'s next event at {event:.17e} s lies before the clock \
                 {clock:.17e} s"
            ),
            Fault::Overlap {
                pair: (a, b),
                depth,
                time,
                tolerance,
            } => write!(
                f,
                "particles {a} and {b} overlap by {depth:.3e} contact diameters at t = \
                 {time:.17e} s (tolerance {tolerance:e})"
            ),
            Fault::OrderViolation { count, time } => write!(
                f,
                "the sector engine found {count} sphere(s) past a border event's time by t = \
                 {time:.17e} s, with no checkpoint to repair from: the run is not the serial \
                 loop's (rerun with engine.sectors = 1, and report it)"
            ),
        }
    }
}

impl std::error::Error for EngineError {}
impl std::error::Error for Fault {}

impl From<Fault> for EngineError {
    fn from(f: Fault) -> Self {
        EngineError::Invariant(f)
    }
}
