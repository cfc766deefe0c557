//! The zones on threads: the superstep of `zones.rs` with the sectors' interiors run at
//! once, one share of the sectors per thread, and the border events on the caller's
//! thread between them.
//!
//! **Why the threads may share one store.** During the interior phase a thread runs
//! only interior events of its own sectors. Such an event of a particle in cell `c`
//! reads and writes only items within two cells of `c` (the module header of
//! `zones.rs`), and every cell within two cells of an interior cell is its sector's.
//! So each thread writes only records, lists, cell rows and calendar entries of its own
//! sectors' cells, and reads only those: no location written by one thread is read or
//! written by another in the same phase. An interior event may hand a zone particle's
//! entry to the border calendar; a helper puts it into a calendar of its own instead
//! (`Zones::view`), and the caller moves it into the border calendar after the phase.
//! The tables of rows are pinned for the phase (`slots.rs`), so none moves under
//! another thread, and the gates order every write of a phase before every read of the
//! next (release and acquire). Each helper works on a copy of the store's and the
//! neighbourhood's headers (`alias`): the same buffers, never reallocated nor freed
//! through the copy, with counts, tallies, scratch space and an observer of its own that
//! the caller merges.
//!
//! **Why the order is the serial one.** As on one thread, with one difference: a sector
//! cannot see, while it runs, an entry that another thread hands to the border calendar
//! earlier than the bound it runs to. The caller finds that at the end of the phase
//! (the earliest entry handed over, against the latest clock any sector reached) and
//! counts it as a late border event: the border calendar then checks its events against
//! the lazy clock, as it does on one thread, and a sphere past an event's time is a
//! violation (the run's fault: there is no checkpoint on threads).
//!
//! **Waits** spin for about the time of a few events, then park (`Gate`): on these
//! 2-core machines a thread descheduled while another spins for it stalls both, and the
//! threads are never more than the cores.

use std::mem::ManuallyDrop;
use std::sync::atomic::Ordering::{Acquire, SeqCst};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize};
use std::sync::{Condvar, Mutex, MutexGuard};

use super::super::flight::FreeFlight;
use super::super::neighbourhood::RebuildScratch;
use super::super::observer::Observer;
use super::super::pair_law::PairLaw;
use super::super::prediction::Kernels;
use super::super::queue::EventQueue;
use super::super::sector::{Halt, Sector};
use super::super::tallies::Tallies;
use super::super::walls::Walls;
use super::super::{Stop, Watch};
use super::{Key, MERGED_TAIL, Stretch, ZoneStats, Zones, min_key};

/// Spins of a wait before it parks: about 20 µs on this machine, some 15 events of the
/// 256 000 box (a spin is ~1.2 ns; `perf/wait_cost.rs` measures one wait at 35–233 ns
/// spinning and 7 µs parked).
const SPINS: u32 = 1 << 14;

/// A count that threads wait on: spin first, then park.
pub(super) struct Gate {
    count: AtomicU64,
    sleepers: AtomicUsize,
    lock: Mutex<()>,
    wake: Condvar,
}

impl Gate {
    fn new() -> Self {
        Gate {
            count: AtomicU64::new(0),
            sleepers: AtomicUsize::new(0),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        }
    }

    /// Advance the count and wake whoever parked on it. A waiter counts itself a
    /// sleeper before its last look at the count, under the lock: one of the two sees
    /// the other (both in the one order of `SeqCst`), so no wake-up is lost.
    fn open(&self) {
        self.count.fetch_add(1, SeqCst);
        if self.sleepers.load(SeqCst) > 0 {
            let _held = lock(&self.lock);
            self.wake.notify_all();
        }
    }

    /// Wait until the count reaches `target`; whether the wait parked.
    fn wait_for(&self, target: u64) -> bool {
        for _ in 0..SPINS {
            if self.count.load(Acquire) >= target {
                return false;
            }
            std::hint::spin_loop();
        }
        let mut held = lock(&self.lock);
        self.sleepers.fetch_add(1, SeqCst);
        while self.count.load(SeqCst) < target {
            held = self.wake.wait(held).unwrap_or_else(|e| e.into_inner());
        }
        self.sleepers.fetch_sub(1, SeqCst);
        true
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().expect("a zones thread panicked")
}

/// A share of one interior phase: the sectors, the bound, the budget.
#[derive(Clone, Debug)]
struct Share {
    calendars: Vec<usize>,
    bound: Key,
    t_end: f64,
    budget: u64,
}

/// A helper thread's state, handed between it and the caller at each phase.
pub(super) struct Helper<Q: EventQueue, O> {
    /// Its sectors' calendars while it runs them; the border calendar's place holds
    /// what it handed to the border.
    view: Zones<Q>,
    /// The store and the neighbourhood are the caller's (`alias`); the rest is its own.
    sector: ManuallyDrop<Sector<Q>>,
    obs: O,
    share: Share,
    halt: Option<Stop>,
    events: u64,
    waits: u64,
    parked: u64,
    cpu: f64,
}

/// The helpers and the gates they wait on.
pub(super) struct Team<Q: EventQueue, O> {
    helpers: Vec<Mutex<Helper<Q, O>>>,
    go: Gate,
    done: Gate,
    quit: AtomicBool,
}

impl<Q: EventQueue, O> Team<Q, O> {
    /// Let the helpers go home (also when the caller unwinds: they would wait forever).
    fn dismiss(&self) {
        self.quit.store(true, SeqCst);
        self.go.open();
    }
}

/// The caller's side of a team: the team and the phases opened so far.
pub(super) struct Crew<'t, Q: EventQueue, O> {
    team: &'t Team<Q, O>,
    phases: u64,
    /// Waits of the caller for its helpers, and those that parked.
    waits: u64,
    parked: u64,
}

/// Dismisses the team when the caller leaves its scope, by return or by panic.
struct Dismissal<'t, Q: EventQueue, O>(&'t Team<Q, O>);

impl<Q: EventQueue, O> Drop for Dismissal<'_, Q, O> {
    fn drop(&mut self) {
        self.0.dismiss();
    }
}

/// A sector over the caller's store and neighbourhood, with a calendar, scratch space,
/// counts and clock of its own.
///
/// SAFETY (of its use): the copies share the caller's buffers. They are refreshed before
/// each phase (`refresh`), so they see buffers that a border phase reallocated; they
/// never reallocate (the store's vectors never grow while running, the tables are
/// pinned) and never free (`retire` forgets them); and within a phase the threads touch
/// disjoint elements (the module's header).
fn alias<Q: EventQueue>(main: &Sector<Q>, queue: Q) -> ManuallyDrop<Sector<Q>> {
    // SAFETY: bitwise copies of the headers; see above for why no buffer is freed or
    // written twice at once through them.
    let (store, mut nbhd) = unsafe { (std::ptr::read(&main.store), std::ptr::read(&main.nbhd)) };
    nbhd.pin_copy();
    ManuallyDrop::new(Sector {
        store,
        nbhd,
        queue,
        queue_params: main.queue_params,
        prefetch_partners: main.prefetch_partners,
        scratch: RebuildScratch::new(main.store.len()),
        time: main.time,
        tallies: Tallies::default(),
        watch: main.watch,
        fault: None,
        generation: 0,
        border: None,
    })
}

/// Point a helper's copies at the caller's buffers as they are now, if the tables moved
/// since (the store's vectors never do).
fn refresh<Q: EventQueue>(helper: &mut Sector<Q>, main: &mut Sector<Q>) {
    if helper.nbhd.place() == main.nbhd.place() {
        return;
    }
    // SAFETY: as in `alias`; the old copies are overwritten without being dropped.
    unsafe {
        std::ptr::write(&mut helper.store, std::ptr::read(&main.store));
        std::ptr::write(&mut helper.nbhd, std::ptr::read(&main.nbhd));
    }
    helper.nbhd.pin_copy();
}

/// Drop what a helper's sector owns and forget the copies of the caller's.
fn retire<Q: EventQueue>(sector: ManuallyDrop<Sector<Q>>) {
    let Sector {
        store,
        nbhd,
        queue: _,
        queue_params: _,
        prefetch_partners: _,
        scratch: _,
        time: _,
        tallies: _,
        watch: _,
        fault: _,
        generation: _,
        border: _,
    } = ManuallyDrop::into_inner(sector);
    std::mem::forget(store);
    std::mem::forget(nbhd);
}

impl<Q: EventQueue> Zones<Q> {
    /// A helper's view: the zone map, its clocks, empty calendars where the caller's
    /// will be lent, and a calendar for what it hands to the border.
    fn helper_view(&self, now: f64) -> Zones<Q> {
        let count = self.sectors + 1;
        let empty = || Q::laid_out(0, self.params, now, 1.0);
        Zones {
            home: self.home.clone(),
            sectors: self.sectors,
            queues: (0..count).map(|_| empty()).collect(),
            clocks: self.clocks.clone(),
            running: self.sectors,
            params: self.params,
            lag: 0.0,
            check_until: f64::NEG_INFINITY,
            violated: false,
            fault: None,
            stats: ZoneStats::default(),
            how: self.how,
            threads: 1,
            view: true,
            handed: Vec::new(),
            earliest_handed: f64::INFINITY,
            cpu: 0.0,
        }
    }

    /// `run_repaired` with a team of `threads − 1` helpers for the interior phases.
    pub(super) fn run_on_threads<F, P, W, O>(
        &mut self,
        sector: &mut Sector<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        max_events: u64,
    ) -> Stop
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let n = sector.store.len();
        let helpers = (1..self.threads)
            .map(|_| {
                // The helper's running calendar is its outbox (the border's place).
                let outbox = Q::laid_out(n, self.params, sector.time, 1.0);
                Mutex::new(Helper {
                    view: self.helper_view(sector.time),
                    sector: alias(sector, outbox),
                    obs: obs.fork(),
                    share: Share {
                        calendars: Vec::new(),
                        bound: super::NO_KEY,
                        t_end,
                        budget: 0,
                    },
                    halt: None,
                    events: 0,
                    waits: 0,
                    parked: 0,
                    cpu: 0.0,
                })
            })
            .collect();
        let team = Team {
            helpers,
            go: Gate::new(),
            done: Gate::new(),
            quit: AtomicBool::new(false),
        };
        let account = crate::resources::account();
        let stop = std::thread::scope(|sc| {
            for h in 0..team.helpers.len() {
                let team = &team;
                sc.spawn(move || serve(team, h, k, account));
            }
            let _dismissal = Dismissal(&team);
            let mut crew = Crew {
                team: &team,
                phases: 0,
                waits: 0,
                parked: 0,
            };
            let stop = self.run_repaired(sector, k, obs, t_end, max_events, Some(&mut crew));
            self.stats.waits += crew.waits;
            self.stats.parked_waits += crew.parked;
            stop
        });
        for h in team.helpers {
            let h = h.into_inner().expect("a zones thread panicked");
            self.stats.waits += h.waits;
            self.stats.parked_waits += h.parked;
            self.cpu += h.cpu;
            retire(h.sector);
        }
        self.stats.threads = self.threads;
        stop
    }

    /// One superstep whose interior runs on the crew's threads (see the module's header):
    /// `None` to go on, or why the run stops.
    pub(super) fn superstep_on_threads<F, P, W, O>(
        &mut self,
        crew: &mut Crew<'_, Q, O>,
        sector: &mut Sector<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        t_end: f64,
        left: u64,
    ) -> Option<Stop>
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let border = self.sectors;
        if left < MERGED_TAIL {
            return Some(self.run_merged(sector, k, obs, t_end, left));
        }
        let budget = left - MERGED_TAIL / 2;
        self.stats.supersteps += 1;
        // The caller keeps the border calendar lent while its helpers hold theirs.
        self.lend(sector, border);
        let bound = min_key(self.head(sector, border), (t_end, u64::MAX));
        let (threads, sectors) = (self.threads, self.sectors);
        let mut busy = 0u64;
        for s in 0..self.sectors {
            if self.head(sector, s) < bound {
                busy |= 1 << (s % threads);
            }
        }
        let mut progress = 0u64;
        let mut halt = None;
        self.earliest_handed = f64::INFINITY;
        let share = |t: usize| Share {
            calendars: (t..sectors).step_by(threads).collect(),
            bound,
            t_end,
            budget: (budget / threads as u64).max(1),
        };
        if busy & !1 != 0 {
            self.stats.parallel_phases += 1;
            sector.nbhd.pin();
            for (h, helper) in crew.team.helpers.iter().enumerate() {
                let mut helper = lock(helper);
                let helper = &mut *helper;
                helper.share = share(h + 1);
                for &s in &helper.share.calendars {
                    std::mem::swap(&mut self.queues[s], &mut helper.view.queues[s]);
                    helper.view.clocks[s] = self.clocks[s];
                }
                helper.view.clocks[border] = self.clocks[border];
                refresh(&mut helper.sector, sector);
                helper.sector.watch = Watch {
                    events: 0,
                    time: self.clocks[border],
                    start: self.clocks[border],
                };
            }
            crew.phases += 1;
            crew.team.go.open();
            let (own, n) = self.run_share(sector, k, obs, &share(0));
            halt = halt.or(own);
            progress += n;
            crew.waits += 1;
            if crew
                .team
                .done
                .wait_for(crew.phases * crew.team.helpers.len() as u64)
            {
                crew.parked += 1;
            }
            let mut fullest = sector.nbhd.fullest();
            for helper in &crew.team.helpers {
                let mut helper = lock(helper);
                let helper = &mut *helper;
                for &s in &helper.share.calendars {
                    std::mem::swap(&mut self.queues[s], &mut helper.view.queues[s]);
                    self.clocks[s] = helper.view.clocks[s];
                }
                self.take_handed(sector, helper);
                let theirs = helper.sector.nbhd.fullest();
                fullest = [fullest[0].max(theirs[0]), fullest[1].max(theirs[1])];
                sector.tallies.merge(&helper.sector.tallies);
                helper.sector.tallies = Tallies::default();
                if let Some(f) = helper.sector.fault.take() {
                    sector.fault.get_or_insert(f);
                }
                obs.absorb(&mut helper.obs);
                halt = halt.or(helper.halt.take());
                progress += helper.events;
            }
            sector.nbhd.unpin(fullest);
        } else if busy & 1 != 0 {
            let (own, n) = self.run_share(sector, k, obs, &share(0));
            halt = halt.or(own);
            progress += n;
        }
        // A sector may have run past an entry another handed to the border.
        let latest = (0..self.sectors)
            .map(|s| self.clocks[s])
            .fold(f64::NEG_INFINITY, f64::max);
        if self.earliest_handed < latest {
            self.stats.late_border_events += 1;
            self.check_until = self.check_until.max(latest);
        }
        if halt == Some(Stop::Runaway) {
            return Some(Stop::Runaway);
        }
        let bound = (0..self.sectors)
            .map(|s| self.head(sector, s))
            .fold((t_end, u64::MAX), min_key);
        if self.head(sector, border) < bound && !self.violated {
            let left = budget.saturating_sub(progress).max(1);
            let stretch = Stretch::after(border, bound, (1 << self.sectors) - 1);
            let (halt, n) = self.phase(sector, k, obs, t_end, left, stretch);
            self.stats.border_events += n;
            progress += n;
            if halt == Halt::Stop(Stop::Runaway) {
                return Some(Stop::Runaway);
            }
        }
        (progress == 0).then(|| self.finish(sector, t_end))
    }

    /// Move what a helper handed to the border into the border calendar (lent to the
    /// caller's sector), with its counts and findings.
    fn take_handed<O>(&mut self, sector: &mut Sector<Q>, helper: &mut Helper<Q, O>) {
        let view = &mut helper.view;
        debug_assert_eq!(
            view.running, view.sectors,
            "the outbox is the helper's lent calendar"
        );
        let outbox = &mut helper.sector.queue;
        for i in view.handed.drain(..) {
            let t = outbox.time_of(i);
            if t.is_finite() {
                let rank = outbox.rank_of(i);
                outbox.remove(i);
                sector.queue.schedule_ranked(i, t, rank);
            }
        }
        self.earliest_handed = self.earliest_handed.min(view.earliest_handed);
        view.earliest_handed = f64::INFINITY;
        let (mine, theirs) = (&mut self.stats, &mut view.stats);
        mine.handovers += theirs.handovers;
        mine.violations += theirs.violations;
        mine.violations_interior += theirs.violations_interior;
        *theirs = ZoneStats::default();
        self.violated |= std::mem::take(&mut view.violated);
    }

    /// A thread's share of the interior: each of its calendars in turn up to the bound
    /// (and the earliest entry it handed to the border). Returns a stop of the run, if
    /// one came, and the events run. Ends with the border's place lent again, so that
    /// its sectors' calendars are back in `queues`.
    fn run_share<F, P, W, O>(
        &mut self,
        sector: &mut Sector<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        share: &Share,
    ) -> (Option<Stop>, u64)
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let border = self.sectors;
        let mut budget = share.budget;
        let mut events = 0;
        let mut stop = None;
        for &s in &share.calendars {
            let bound = min_key(share.bound, self.head(sector, border));
            if self.head(sector, s) >= bound {
                continue;
            }
            let stretch = Stretch::after(s, bound, 1 << border);
            let (halt, n) = self.phase(sector, k, obs, share.t_end, budget, stretch);
            budget -= n;
            events += n;
            if let Halt::Stop(s @ (Stop::Runaway | Stop::Events)) = halt {
                stop = Some(s);
                break;
            }
        }
        self.lend(sector, border);
        (stop.filter(|&s| s == Stop::Runaway), events)
    }
}

/// A helper thread: wait for a phase, run its share, say it is done; until dismissed.
fn serve<F, P, W, Q, O>(
    team: &Team<Q, O>,
    h: usize,
    k: &Kernels<F, P, W>,
    account: crate::resources::AccountId,
) where
    F: FreeFlight,
    P: PairLaw,
    W: Walls,
    Q: EventQueue,
    O: Observer,
{
    let _counted = crate::resources::enter(account);
    let c0 = crate::resources::thread_cpu_seconds();
    let mut phase = 0u64;
    loop {
        phase += 1;
        let parked = team.go.wait_for(phase);
        if team.quit.load(SeqCst) {
            break;
        }
        let run = std::panic::AssertUnwindSafe(|| {
            let mut helper = lock(&team.helpers[h]);
            let helper = &mut *helper;
            helper.waits += 1;
            helper.parked += parked as u64;
            let (halt, n) =
                helper
                    .view
                    .run_share(&mut helper.sector, k, &mut helper.obs, &helper.share);
            helper.halt = halt;
            helper.events = n;
        });
        let result = std::panic::catch_unwind(run);
        // Done either way: the caller waits for every helper, then finds the panic
        // (the poisoned lock) and unwinds.
        team.done.open();
        if let Err(p) = result {
            std::panic::resume_unwind(p);
        }
    }
    if let Ok(mut helper) = team.helpers[h].lock() {
        helper.cpu += crate::resources::thread_cpu_seconds() - c0;
    }
}
