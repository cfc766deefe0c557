//! Observers of the event loop (rapier's `EventHandler`, DynamO's output plugins): what a
//! run records of the events as they happen, outside the engine's own state. The engine
//! calls each hook at its event; `()` observes nothing and costs nothing (the loop is
//! monomorphised over the observer). An observer is part of a checkpoint: what it holds
//! travels in the engine's snapshot.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use super::event::LogEntry;
use super::walls::WallEvent;

pub trait Observer: Clone + Default + Send + Serialize + DeserializeOwned {
    /// A pair collision at `time`: centre distance and normal impulse per unit mass (the
    /// collision virial is the sum of their products).
    #[inline(always)]
    fn pair(&mut self, _time: f64, _distance: f64, _impulse: f64) {}
    /// A resolved wall collision.
    #[inline(always)]
    fn wall(&mut self, _hit: &WallEvent) {}
    /// Every processed event (in external ids).
    #[inline(always)]
    fn processed(&mut self, _entry: &LogEntry) {}
    /// An empty observer that records what this one does (for a thread that runs part
    /// of the loop and hears its own events).
    fn fork(&self) -> Self {
        Self::default()
    }
    /// Take in what a fork heard, leaving it empty. What the two heard interleaves in
    /// time; a sum of floating-point terms may differ from the serial loop's in the
    /// last bits, and records come in the order the threads handed them back.
    fn absorb(&mut self, fork: &mut Self);
    /// Whether `processed` is wanted (the loop skips building the entry otherwise).
    const LOGS: bool = false;
}

impl Observer for () {
    fn absorb(&mut self, _fork: &mut Self) {}
}

/// The collision virial `Σ r_ij · Δp_i / m` (the box's pressure).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Virial {
    pub sum: f64,
}

impl Observer for Virial {
    #[inline(always)]
    fn pair(&mut self, _time: f64, distance: f64, impulse: f64) {
        self.sum += distance * impulse;
    }
    fn absorb(&mut self, fork: &mut Self) {
        self.sum += std::mem::take(&mut fork.sum);
    }
}

/// Resolved wall hits, kept from when a run switches it on (a momentum map, an impact
/// log) until the run takes them.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WallLog {
    on: bool,
    hits: Vec<WallEvent>,
}

impl WallLog {
    pub fn enable(&mut self) {
        self.on = true;
    }
    /// The hits recorded so far, leaving recording on.
    pub fn drain(&mut self) -> Vec<WallEvent> {
        std::mem::take(&mut self.hits)
    }
}

impl Observer for WallLog {
    #[inline(always)]
    fn wall(&mut self, hit: &WallEvent) {
        if self.on {
            self.hits.push(*hit);
        }
    }
    fn fork(&self) -> Self {
        WallLog {
            on: self.on,
            hits: Vec::new(),
        }
    }
    fn absorb(&mut self, fork: &mut Self) {
        self.hits.append(&mut fork.hits);
    }
}

/// Every processed event, in order (the engines' equality tests).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EventLog {
    pub entries: Vec<LogEntry>,
}

impl Observer for EventLog {
    #[inline(always)]
    fn processed(&mut self, entry: &LogEntry) {
        self.entries.push(*entry);
    }
    fn absorb(&mut self, fork: &mut Self) {
        self.entries.append(&mut fork.entries);
    }
    const LOGS: bool = true;
}
