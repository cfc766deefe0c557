//! The sector engine's driver: rounds, threads, the global virtual time, the commit.
//!
//! A run is cut into **rounds**, each ending at a time `T` (a few thousand events per
//! sector, or the run's end). Within a round every thread runs its sectors' items (their
//! events and received messages) in stamp order without waiting for anyone, each sector
//! undoing what a late message proves wrong (`sectored.rs`). The round is over when no
//! sector has an item at or before `T` and no message is in flight: `T` is then the GVT,
//! every journal entry is final, and the round is **committed** on one thread — the
//! entries' counts added, the observer told what happened in the serial order of stamps
//! (a k-way merge of the sectors' journals), an event budget or the runaway watch cut at
//! the exact event the serial loop would stop at (every sector undoes what came after),
//! and the journals emptied.
//!
//! **Why the result is the serial loop's.** The sectors start from the serial engine's
//! state (`shard.rs`). Each sector applies its items in stamp order, the order the serial
//! loop pops them in (time, then the particle's stable id), and an item's effect is the
//! serial event's effect on what the sector holds: the same rules (`Sector::process`),
//! the same kernels on the same records. An item applied before one with an earlier stamp
//! arrived is undone with everything that read what the late one changes, or wrote what it
//! reads (`journal.rs`), so every surviving entry computed from the values the serial loop
//! had at its stamp. When the round ends nothing is late any more: the committed history
//! of each sector is the serial history restricted to what that sector holds. Which thread
//! runs which sector changes only when things happen in wall time, never what is
//! committed, so the result does not depend on the thread count either.
//!
//! **Termination without a race**: one atomic word counts the active threads (high bits)
//! and the messages in flight (low bits). A sender adds its messages before it pushes
//! them; a receiver counts itself active before it takes messages out, and takes the
//! count off only then. The word is zero only when nobody is active and nothing is in
//! flight, a state nothing can leave.

use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed, Ordering::SeqCst};

use crossbeam::queue::SegQueue;
use serde::{Deserialize, Serialize};

use super::border::{Message, SectorStats, Stamp};
use super::flight::FreeFlight;
use super::layout::Layout;
use super::observer::Observer;
use super::pair_law::PairLaw;
use super::prediction::Kernels;
use super::queue::EventQueue;
use super::sector::Sector;
use super::tallies::Tallies;
use super::walls::Walls;
use super::{RUNAWAY_FACTOR, RUNAWAY_WINDOW, Stop, Watch};

thread_local! {
    static HELD: std::cell::Cell<u64> = const { std::cell::Cell::new(0x9E37_79B9_7F4A_7C15) };
}

/// In a held-back schedule, a sector takes its messages one time in this many.
const HOLD_RATE: u64 = 5;

/// The held-back schedule's next pseudo-random number.
fn held_coin() -> u64 {
    HELD.with(|h| {
        let mut x = h.get();
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        h.set(x);
        x
    })
}

/// One active thread in the termination word.
const ACTIVE: u64 = 1 << 40;
/// Set when a thread panicked: every thread leaves the round.
const ABORT: u64 = 1 << 62;

/// Events per sector a round aims at, from the measurements in `perf/parallel.md`.
pub const ROUND_EVENTS: f64 = 4096.0;

/// How far (in events per sector) a sector may run ahead of the slowest one at the start:
/// the window of optimism, which then follows the undo it causes (`adapt_window`).
pub const WINDOW_EVENTS: f64 = 256.0;
/// The window's bounds, in events per sector.
const WINDOW_MIN: f64 = 4.0;
const WINDOW_MAX: f64 = 8192.0;
/// Undone events per committed event above which the window halves, and below which it
/// widens: `perf/sectors.md` measured undo growing with the lag in every system, to more
/// than the work done at a lag of 256 events in the paper's small pan.
const UNDO_HIGH: f64 = 0.05;
const UNDO_LOW: f64 = 0.01;

/// What the sector engine did (`summary.json`'s `sector_engine`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EngineStats {
    pub sectors: usize,
    pub threads: usize,
    pub layout: String,
    pub rounds: u64,
    /// Committed events per sector.
    pub events_per_sector: Vec<u64>,
    /// The busiest sector's events over the mean.
    pub load_imbalance: f64,
    /// Own events undone (and redone), and message applications undone.
    pub events_undone: u64,
    pub messages_undone: u64,
    pub undo_episodes: u64,
    /// Messages that arrived after their receiver had passed their stamp, of which
    /// applied in place without undoing anything.
    pub late_messages: u64,
    pub late_in_place: u64,
    /// How far behind a late message arrived: journal entries after its stamp, mean.
    pub gvt_lag_entries: f64,
    /// Committed events that sent a message or read a ghost.
    pub border_events: u64,
    pub messages: u64,
    pub cancellations: u64,
    pub migrations: u64,
}

/// A committed entry's stamp and its ranges of observer payloads (pairs, walls, logs).
type StampedRanges = (Stamp, [(u32, u32); 3]);

/// The sector engine's shared parts.
pub(crate) struct Parallel {
    pub layout: Arc<Layout>,
    pub threads: usize,
    inboxes: Vec<SegQueue<Message>>,
    /// A round's span of time, adapted to hold about `round_events` per sector.
    span: f64,
    round_events: f64,
    window_events: f64,
    /// Undone events counted up to the last round.
    undone_seen: u64,
    /// Each sector's next item's time, as last published (f64 bits).
    clocks: Vec<crossbeam::utils::CachePadded<AtomicU64>>,
    pub rounds: u64,
    /// What was counted before the sectors were made (a restored run's tallies).
    pub base: Tallies,
    pub watch: Watch,
    /// CPU seconds of the rounds' threads.
    pub cpu: f64,
    /// The commit's merge buffers, one per sector.
    merge: Vec<Vec<StampedRanges>>,
    pub n: usize,
    /// A held-back schedule's seed (tests of the undo).
    hold_back: Option<u64>,
}

impl Parallel {
    pub fn new(
        layout: Arc<Layout>,
        threads: usize,
        rate: f64,
        n: usize,
        watch: Watch,
        hold_back: u64,
    ) -> Self {
        let count = layout.count();
        let round_events = ROUND_EVENTS;
        Parallel {
            window_events: WINDOW_EVENTS,
            hold_back: (hold_back != 0).then_some(hold_back),
            undone_seen: 0,
            clocks: (0..count)
                .map(|_| crossbeam::utils::CachePadded::new(AtomicU64::new(0)))
                .collect(),
            layout,
            threads: threads.max(1),
            inboxes: (0..count).map(|_| SegQueue::new()).collect(),
            span: if rate.is_finite() && rate > 0.0 {
                round_events * count as f64 / rate
            } else {
                1.0
            },
            round_events,
            rounds: 0,
            base: Tallies::default(),
            watch,
            cpu: 0.0,
            merge: Vec::new(),
            n,
        }
    }
}

/// Events with time ≤ `t_end`, at most `max_events` of them, as the serial loop runs
/// them; the sectors' clocks end at the stop.
pub(crate) fn run_until<F, P, W, O, Q>(
    par: &mut Parallel,
    k: &Kernels<F, P, W>,
    sectors: &mut [Sector<Q>],
    obs: &mut O,
    t_end: f64,
    max_events: u64,
) -> Stop
where
    F: FreeFlight,
    P: PairLaw,
    W: Walls,
    O: Observer,
    Q: EventQueue,
{
    let mut done = 0u64;
    loop {
        if done >= max_events {
            return Stop::Events;
        }
        let next = sectors
            .iter_mut()
            .filter_map(|s| s.next_stamp())
            .min_by_key(|s| s.key());
        let start = match next {
            None => {
                let t = sectors[0].time.max(if t_end.is_finite() {
                    t_end
                } else {
                    f64::NEG_INFINITY
                });
                set_clocks(sectors, t);
                return Stop::Exhausted;
            }
            Some(s) if s.time > t_end => {
                set_clocks(sectors, t_end);
                return Stop::Time;
            }
            Some(s) => s.time,
        };
        let left = (max_events - done) as f64;
        let target = par.round_events * sectors.len() as f64;
        // Not past the event budget by much: a cut there undoes the rest of the round.
        let span = par.span.min((1.05 * left + 16.0) / target * par.span);
        let end = (start + span).min(t_end);
        round(par, k, sectors, end);
        par.rounds += 1;
        let events: u64 = sectors.iter().map(|s| s.count_own_entries()).sum();
        adapt_window(par, sectors, events);
        // The next round's span: this one's, scaled towards the target by at most 2 either
        // way (the first events of a start can be few, and a rate is noisy).
        if end < t_end || events as f64 > target {
            let ratio = if events == 0 {
                2.0
            } else {
                target / events as f64
            };
            par.span *= ratio.clamp(0.5, 2.0);
        }
        match commit(par, sectors, obs, done, max_events, end) {
            Committed::Round(n) => done += n,
            Committed::Cut(stop, n) => {
                let _ = n;
                return stop;
            }
        }
    }
}

/// The window follows the undo it causes: halved when a round undid more than
/// `UNDO_HIGH` of what it kept, widened by half below `UNDO_LOW`. The undo is measured,
/// so the window depends on the run's timing, never the results.
fn adapt_window<Q: EventQueue>(par: &mut Parallel, sectors: &[Sector<Q>], events: u64) {
    let undone: u64 = sectors
        .iter()
        .filter_map(|s| s.border.as_deref())
        .map(|b| b.stats.undone_events)
        .sum();
    let round = undone - par.undone_seen;
    par.undone_seen = undone;
    if events == 0 || par.threads < 2 {
        return;
    }
    let rate = round as f64 / events as f64;
    if rate > UNDO_HIGH {
        par.window_events = (par.window_events * 0.5).max(WINDOW_MIN);
    } else if rate < UNDO_LOW {
        par.window_events = (par.window_events * 1.5).min(WINDOW_MAX);
    }
}

fn set_clocks<Q: EventQueue>(sectors: &mut [Sector<Q>], t: f64) {
    for s in sectors {
        s.time = t;
    }
}

/// Run every item stamped at or before `end`, on the threads.
fn round<F, P, W, Q>(par: &mut Parallel, k: &Kernels<F, P, W>, sectors: &mut [Sector<Q>], end: f64)
where
    F: FreeFlight,
    P: PairLaw,
    W: Walls,
    Q: EventQueue,
{
    let count = sectors.len();
    let threads = par.threads.min(count);
    let inboxes = &par.inboxes;
    let state = AtomicU64::new(threads as u64 * ACTIVE);
    // The window in time: so many events per sector at the rounds' rate.
    let window = par.window_events / par.round_events * par.span;
    let window = Window {
        clocks: &par.clocks,
        width: if threads > 1 { window } else { f64::INFINITY },
        hold_back: par.hold_back,
    };
    for (c, s) in par.clocks.iter().zip(sectors.iter_mut()) {
        let t = s.next_stamp().map_or(f64::INFINITY, |st| st.time);
        c.store(t.to_bits(), SeqCst);
    }
    if threads == 1 {
        // The caller's thread: its CPU time is the run's already.
        worker(k, sectors, 0, inboxes, &state, end, &window);
        return;
    }
    // The sector threads' allocations count in the run's heap account.
    let account = crate::resources::account();
    let cpu = std::thread::scope(|sc| {
        let mut rest = sectors;
        let mut first = 0;
        let mut handles = Vec::with_capacity(threads);
        for t in 0..threads {
            let take = (count * (t + 1)) / threads - (count * t) / threads;
            let (mine, tail) = rest.split_at_mut(take);
            rest = tail;
            let (state, window) = (&state, &window);
            let start = first;
            handles.push(sc.spawn(move || {
                let _counted = crate::resources::enter(account);
                let c0 = crate::resources::thread_cpu_seconds();
                // A panicking thread stops the round everywhere (the others would wait
                // for it forever), then the panic goes on to the caller.
                let run = std::panic::AssertUnwindSafe(|| {
                    worker(k, mine, start, inboxes, state, end, window)
                });
                if let Err(p) = std::panic::catch_unwind(run) {
                    state.fetch_or(ABORT, SeqCst);
                    std::panic::resume_unwind(p);
                }
                crate::resources::thread_cpu_seconds() - c0
            }));
            first += take;
        }
        handles
            .into_iter()
            .map(|h| h.join().expect("a sector thread panicked"))
            .sum::<f64>()
    });
    par.cpu += cpu;
}

/// The window of optimism: every sector's published clock, and how far beyond the
/// slowest one a sector may go.
struct Window<'a> {
    clocks: &'a [crossbeam::utils::CachePadded<AtomicU64>],
    width: f64,
    /// A held-back schedule's seed (tests of the undo).
    hold_back: Option<u64>,
}

impl Window<'_> {
    fn publish(&self, s: usize, t: f64) {
        self.clocks[s].store(t.to_bits(), Relaxed);
    }

    /// The slowest sector's clock plus the width.
    fn limit(&self) -> f64 {
        let slowest = self
            .clocks
            .iter()
            .map(|c| f64::from_bits(c.load(Relaxed)))
            .fold(f64::INFINITY, f64::min);
        slowest + self.width
    }
}

/// One thread's share of a round: its sectors' items in stamp order until the round is
/// over everywhere, never more than the window ahead of the slowest sector.
fn worker<F, P, W, Q>(
    k: &Kernels<F, P, W>,
    mine: &mut [Sector<Q>],
    first: usize,
    inboxes: &[SegQueue<Message>],
    state: &AtomicU64,
    end: f64,
    window: &Window,
) where
    F: FreeFlight,
    P: PairLaw,
    W: Walls,
    Q: EventQueue,
{
    let mut idle = 0u32;
    // The window's limit as last read: read again only when a step would pass it.
    let mut limit = window.limit();
    // Each sector's next item, kept up to date as it steps and receives.
    let mut next: Vec<Option<Stamp>> = mine.iter_mut().map(|s| s.next_stamp()).collect();
    let shuffle = window.hold_back;
    // A held-back schedule sends even to this thread's sectors through their inboxes,
    // so that messages arrive late.
    let direct = shuffle.is_none();
    let mail = Mail {
        first,
        inboxes,
        state,
        direct,
    };
    if let Some(seed) = shuffle {
        HELD.with(|h| h.set(0x9E37_79B9_7F4A_7C15 ^ seed.wrapping_mul(0x2545_F491_4F6C_DD1D)));
    }
    let mut steps = 0u32;
    loop {
        let mut got = 0u64;
        // Messages are taken every few steps (a late one is undone work, a poll is a
        // cache line another core writes), and always before waiting.
        steps = steps.wrapping_add(1);
        let poll = steps.is_multiple_of(4) || idle > 0;
        for (n, s) in mine.iter_mut().enumerate().filter(|_| poll) {
            // A held-back schedule takes a sector's messages only now and then.
            if shuffle.is_some() && idle == 0 && !held_coin().is_multiple_of(HOLD_RATE) {
                continue;
            }
            let mut here = 0;
            while let Some(m) = inboxes[first + n].pop() {
                s.receive(m);
                here += 1;
            }
            if here > 0 {
                got += here;
            }
        }
        if got > 0 {
            // Cancellations taken on receipt may have undone entries: their own
            // cancellations go out now; every sector's next item may have moved.
            settle(mine, &mail);
            for (n, s) in mine.iter_mut().enumerate() {
                next[n] = s.next_stamp();
                window.publish(first + n, next[n].map_or(f64::INFINITY, |st| st.time));
            }
        }
        if got > 0 {
            state.fetch_sub(got, SeqCst);
        }
        let mut best: Option<(usize, Stamp)> = None;
        for (n, st) in next.iter().enumerate() {
            if let Some(st) = *st
                && st.time <= end
                && best.is_none_or(|(_, b)| st.key() < b.key())
            {
                best = Some((n, st));
            }
        }
        // A held-back schedule (tests): any sector with work may go next, so sectors run
        // ahead of each other by chance; sector 0 is held back, stepping one time in
        // `seed % 16 + 2`.
        if let (Some(seed), Some(_), true) = (shuffle, best, poll) {
            let ready: Vec<usize> = (0..mine.len())
                .filter(|&n| next[n].is_some_and(|st| st.time <= end))
                .collect();
            let r = held_coin() ^ seed;
            let pick = ready[(r % ready.len() as u64) as usize];
            let pick = if pick == 0 && !r.is_multiple_of(seed % 16 + 2) && ready.len() > 1 {
                ready[1]
            } else {
                pick
            };
            best = Some((pick, next[pick].expect("ready")));
        }
        if let Some((n, st)) = best {
            if st.time > limit {
                limit = window.limit();
                if state.load(SeqCst) & ABORT != 0 {
                    return;
                }
                if st.time > limit {
                    // Ahead of the window: let the slowest sector catch up (it is never
                    // held, so the window cannot deadlock).
                    wait(&mut idle);
                    continue;
                }
            }
            mine[n].step_sectored(k);
            let touched = settle_from(mine, n, &mail);
            for m in (0..mine.len()).filter(|&m| m == n || touched >> m & 1 == 1) {
                next[m] = mine[m].next_stamp();
                window.publish(first + m, next[m].map_or(f64::INFINITY, |st| st.time));
            }
            idle = 0;
            continue;
        }
        if !poll {
            // Look at the inboxes before going passive.
            idle = 1;
            continue;
        }
        // Nothing left here at or before the round's end: passive until a message comes
        // or the round is over everywhere.
        for n in 0..mine.len() {
            window.publish(first + n, f64::INFINITY);
        }
        state.fetch_sub(ACTIVE, SeqCst);
        loop {
            if (0..mine.len()).any(|n| !inboxes[first + n].is_empty()) {
                state.fetch_add(ACTIVE, SeqCst);
                break;
            }
            let now = state.load(SeqCst);
            if now == 0 || now & ABORT != 0 {
                return;
            }
            wait(&mut idle);
        }
    }
}

/// One turn of waiting: spin briefly, then yield, then sleep, so that a thread that waits
/// gives its core to the one it waits for when there are more threads than cores.
fn wait(idle: &mut u32) {
    *idle += 1;
    if *idle < 64 {
        std::hint::spin_loop();
    } else if *idle < 1024 {
        std::thread::yield_now();
    } else {
        std::thread::sleep(std::time::Duration::from_micros(20));
    }
}

/// Where a thread's messages go: its sectors (the first's index), every sector's inbox,
/// the termination word, and whether its own sectors receive directly.
#[derive(Clone, Copy)]
struct Mail<'a> {
    first: usize,
    inboxes: &'a [SegQueue<Message>],
    state: &'a AtomicU64,
    direct: bool,
}

/// Send everything this thread's sectors have to send, until nothing is left (a message
/// to a sector of this thread can make it undo, and send cancellations in turn).
fn settle<Q: EventQueue>(mine: &mut [Sector<Q>], mail: &Mail) -> u64 {
    let mut touched = 0;
    loop {
        let mut sent = false;
        for n in 0..mine.len() {
            if mine[n]
                .border
                .as_deref()
                .is_some_and(|b| !b.outbox.is_empty())
            {
                touched |= deliver(mine, n, mail);
                sent = true;
            }
        }
        if !sent {
            return touched;
        }
    }
}

/// [`settle`] after sector `n` stepped.
fn settle_from<Q: EventQueue>(mine: &mut [Sector<Q>], n: usize, mail: &Mail) -> u64 {
    let touched = deliver(mine, n, mail);
    if touched == 0 {
        return 0;
    }
    touched | settle(mine, mail)
}

/// Send what sector `n` of this thread's (`mine[n]`) last step produced: to a sector of
/// this thread straight into its pending messages (in time: this thread runs its sectors
/// in stamp order), to another thread's through its inbox. Returns the sectors of this
/// thread that received something, as a mask.
fn deliver<Q: EventQueue>(mine: &mut [Sector<Q>], n: usize, mail: &Mail) -> u64 {
    let Mail {
        first,
        inboxes,
        state,
        direct,
    } = *mail;
    let Some(b) = mine[n].border.as_deref_mut() else {
        return 0;
    };
    if b.outbox.is_empty() {
        return 0;
    }
    let mut out = std::mem::take(&mut b.outbox);
    let (lo, hi) = if direct {
        (first, first + mine.len())
    } else {
        (0, 0)
    };
    let far = out
        .iter()
        .filter(|(to, _)| !(lo..hi).contains(&(*to as usize)))
        .count();
    if far > 0 {
        state.fetch_add(far as u64, SeqCst);
    }
    let mut touched = 0u64;
    for (to, m) in out.drain(..) {
        let to = to as usize;
        if (lo..hi).contains(&to) {
            mine[to - lo].receive(m);
            touched |= 1 << (to - lo);
        } else {
            inboxes[to].push(m);
        }
    }
    // Give the buffer back (its capacity), unless receiving made a new outbox (a
    // cancellation's undo), which the caller sends next.
    let b = mine[n].border.as_deref_mut().expect("sector");
    if b.outbox.is_empty() {
        b.outbox = out;
    }
    touched
}

enum Committed {
    /// The whole round, this many events.
    Round(u64),
    /// Cut short at an event budget or a runaway.
    Cut(Stop, u64),
}

/// Make the round final: counts, the observer in stamp order, a cut at the budget or at
/// a runaway, the journals emptied.
fn commit<O: Observer, Q: EventQueue>(
    par: &mut Parallel,
    sectors: &mut [Sector<Q>],
    obs: &mut O,
    done: u64,
    max_events: u64,
    end: f64,
) -> Committed {
    let total_before: u64 = par.base.counters.events
        + sectors
            .iter()
            .map(|s| {
                s.border
                    .as_deref()
                    .map_or(0, |b| b.committed.counters.events)
            })
            .sum::<u64>();
    let events: u64 = sectors.iter().map(|s| s.count_own_entries()).sum();
    let budget_cut = done + events > max_events;
    let window_crossed = (total_before + events) / RUNAWAY_WINDOW > total_before / RUNAWAY_WINDOW;
    let wants = O::PAIRS || O::WALLS || O::LOGS;
    let mut cut: Option<(Stamp, Stop)> = None;
    if budget_cut || window_crossed || wants {
        let mut lists = std::mem::take(&mut par.merge);
        lists.resize_with(sectors.len(), Vec::new);
        for (l, s) in lists.iter_mut().zip(sectors.iter()) {
            l.clear();
            s.committed_events(l);
        }
        let mut at = vec![0usize; lists.len()];
        let mut count = 0u64;
        loop {
            let pick = (0..lists.len())
                .filter(|&s| at[s] < lists[s].len())
                .min_by_key(|&s| lists[s][at[s]].0.key());
            let Some(s) = pick else { break };
            let (stamp, payload) = lists[s][at[s]];
            at[s] += 1;
            count += 1;
            if wants {
                let rec = &sectors[s].border.as_deref().expect("sector").recorder;
                for &(t, d, j) in &rec.pairs[payload[0].0 as usize..payload[0].1 as usize] {
                    obs.pair(t, d, j);
                }
                for w in &rec.walls[payload[1].0 as usize..payload[1].1 as usize] {
                    obs.wall(w);
                }
                for l in &rec.logs[payload[2].0 as usize..payload[2].1 as usize] {
                    obs.processed(l);
                }
            }
            let total = total_before + count;
            if total.is_multiple_of(RUNAWAY_WINDOW) && runaway(&mut par.watch, total, stamp.time) {
                cut = Some((stamp, Stop::Runaway));
                break;
            }
            if done + count == max_events {
                if count < events {
                    cut = Some((stamp, Stop::Events));
                }
                break;
            }
        }
        par.merge = lists;
    }
    if let Some((s, stop)) = cut {
        for sec in sectors.iter_mut() {
            sec.undo_tail(s);
        }
        let n = sectors.iter().map(|s| s.count_own_entries()).sum::<u64>();
        for sec in sectors.iter_mut() {
            sec.commit_round();
            sec.time = s.time;
            if let Some(b) = sec.border.as_deref_mut() {
                b.high = s;
            }
        }
        return Committed::Cut(stop, n);
    }
    for sec in sectors.iter_mut() {
        sec.commit_round();
        sec.time = end;
    }
    Committed::Round(events)
}

/// The serial loop's runaway test (`Sector::runaway`) on the committed count and time.
fn runaway(w: &mut Watch, events: u64, time: f64) -> bool {
    let last = *w;
    let window = events - last.events;
    let span = time - last.time;
    w.events = events;
    w.time = time;
    let stopped = span <= 64.0 * f64::EPSILON * time.abs().max(f64::MIN_POSITIVE);
    let before = last.time - last.start;
    let diverged = last.events > 0
        && before > 0.0
        && (window as f64) * before > RUNAWAY_FACTOR * (last.events as f64) * span;
    stopped || diverged
}

/// The sectors' statistics together.
pub(crate) fn stats<Q: EventQueue>(par: &Parallel, sectors: &[Sector<Q>]) -> EngineStats {
    let mut sum = SectorStats::default();
    let mut per = Vec::with_capacity(sectors.len());
    for s in sectors {
        let b = s.border.as_deref().expect("sector");
        sum.merge(&b.stats);
        per.push(b.stats.events);
    }
    let mean = per.iter().sum::<u64>() as f64 / per.len().max(1) as f64;
    let max = per.iter().copied().max().unwrap_or(0) as f64;
    EngineStats {
        sectors: sectors.len(),
        threads: par.threads.min(sectors.len()),
        layout: par.layout.how.to_string(),
        rounds: par.rounds,
        events_per_sector: per,
        load_imbalance: if mean > 0.0 { max / mean } else { 1.0 },
        events_undone: sum.undone_events,
        messages_undone: sum.undone_messages,
        undo_episodes: sum.undo_episodes,
        late_messages: sum.late_arrivals,
        late_in_place: sum.late_in_place,
        gvt_lag_entries: if sum.late_arrivals > 0 {
            sum.lag_entries as f64 / sum.late_arrivals as f64
        } else {
            0.0
        },
        border_events: sum.border_events,
        messages: sum.messages,
        cancellations: sum.cancels,
        migrations: sum.migrations,
    }
}
