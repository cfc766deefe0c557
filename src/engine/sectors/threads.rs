//! The sector engine on threads: the superstep of `sectors/mod.rs` in two phases, each
//! run at once on the threads that have work in it: the sectors' interiors (each thread
//! a share of the sectors), then the border zone's pieces (each thread a share of the
//! pieces).
//!
//! **Why the threads may share one store.** An event of a particle in cell `c` reads and
//! writes only items within two cells of `c` (the module header of `sectors/mod.rs`;
//! `engine/trace.rs` names each item). In the interior phase every cell within two cells
//! of an interior cell is its sector's, so each thread reads and writes only records,
//! lists, cell rows and calendar entries of its own sectors' cells. In the border phase
//! the pieces lie more than four cells apart (`Layout::zone_pieces`), so the items
//! within two cells of one piece's cells are never within two cells of another's. Either way no location written by one thread is read
//! or written by another in the same phase. An entry handed to a calendar of the other
//! group goes, on a helper, to an outbox of its own (`Zones::view`), and the caller
//! moves it home after the phase. The tables of rows are pinned for the phase
//! (`slots.rs`), so none moves under another thread, and the gates order every write of
//! a phase before every read of the next (release and acquire). Each helper works on a
//! copy of the store's and the neighbourhood's headers (`alias`): the same buffers,
//! never reallocated nor freed through the copy, with counts, tallies, scratch space and
//! an observer of its own that the caller merges.
//!
//! **One read crosses, and is noted.** A stale pair event (its partner's counter changed
//! since the prediction, so the partner may have moved off into another thread's cells)
//! reads the old partner's counter, and the loop prefetches its list. Whichever value
//! the read sees differs from the stored counter, so the event is stale either way and
//! the outcome cannot depend on the other thread; the lazy-clock test skips a stale
//! partner. It is still a read racing a write on plain memory, which Rust's model does
//! not allow, as are the whole-slice borrows of the shared records while another thread
//! writes other elements: a known gap, benign on the targets built for.
//!
//! **Why the order is the serial one.** As on one thread, where sectors (and border
//! pieces) already run one after another, each up to the other group's earliest event:
//! a calendar may be handed an entry earlier than what another of its group has run. The
//! caller finds that at the end of the phase (the earliest entry handed over, against the
//! latest clock of the group) and counts it late: the calendars that may have been
//! overtaken (the border's after the interior phase, the interiors' after the border
//! phase) then check their events against the lazy clock, as the border calendar does on
//! one thread, and a sphere past an event's time is a violation (the run's fault: there
//! is no checkpoint on threads).
//!
//! **Waits** spin for about the time of a few events, then park (`Gate`): on these
//! 2-core machines a thread descheduled while another spins for it stalls both, and the
//! threads are never more than the cores. A phase in which one thread alone has work
//! runs on the caller's: handing it over would cost more than it runs.

use std::mem::ManuallyDrop;
use std::sync::atomic::Ordering::{Acquire, SeqCst};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize};
use std::sync::{Condvar, Mutex, MutexGuard};

use super::super::serial::flight::FreeFlight;
use super::super::serial::neighbourhood::RebuildScratch;
use super::super::serial::observer::Observer;
use super::super::serial::pair_law::PairLaw;
use super::super::serial::prediction::Kernels;
use super::super::serial::queue::EventQueue;
use super::super::serial::tallies::Tallies;
use super::super::serial::walls::Walls;
use super::super::serial::{Halt, World};
use super::super::serial::{Stop, Watch};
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

/// The two groups of calendars a superstep runs in turn, each group's at once.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Group {
    /// The sectors' interiors.
    Interior = 0,
    /// The border zone's pieces.
    Border = 1,
}

impl Group {
    /// A calendar of the other group, which a thread keeps lent while the group's run
    /// elsewhere (the first border calendar, or sector 0's).
    fn keep(self, sectors: usize) -> usize {
        match self {
            Group::Interior => sectors,
            Group::Border => 0,
        }
    }
}

/// A thread's share of one phase: which group, up to where, watching which calendars
/// (the other group's: an entry handed to one of them bounds the share), and its budget.
#[derive(Clone, Debug)]
struct Share {
    group: Group,
    bound: Key,
    watched: u64,
    t_end: f64,
    budget: u64,
}

/// A helper thread's state, handed between it and the caller at each phase.
pub(super) struct Helper<Q: EventQueue, O> {
    /// Its sectors' calendars while it runs them; the border calendar's place holds
    /// what it handed to the border.
    view: Zones<Q>,
    /// The store and the neighbourhood are the caller's (`alias`); the rest is its own.
    world: ManuallyDrop<World<Q>>,
    obs: O,
    /// Its calendars of each group (`own_calendars`).
    own: [Vec<usize>; 2],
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
    /// The caller's calendars of each group.
    own: [Vec<usize>; 2],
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
fn alias<Q: EventQueue>(main: &World<Q>, queue: Q) -> ManuallyDrop<World<Q>> {
    // SAFETY: bitwise copies of the headers; see above for why no buffer is freed or
    // written twice at once through them.
    let (store, mut nbhd) = unsafe { (std::ptr::read(&main.store), std::ptr::read(&main.nbhd)) };
    nbhd.pin_copy();
    ManuallyDrop::new(World {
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
    })
}

/// Point a helper's copies at the caller's buffers as they are now, if the tables moved
/// since (the store's vectors never do).
fn refresh<Q: EventQueue>(helper: &mut World<Q>, main: &mut World<Q>) {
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
fn retire<Q: EventQueue>(world: ManuallyDrop<World<Q>>) {
    let World {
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
    } = ManuallyDrop::into_inner(world);
    std::mem::forget(store);
    std::mem::forget(nbhd);
}

impl<Q: EventQueue> Zones<Q> {
    /// A helper's view: the zone map, empty calendars where the caller's will be lent,
    /// and an outbox for what it hands to calendars it does not hold.
    fn helper_view(&self, n: usize, now: f64) -> Zones<Q> {
        let empty = || Q::laid_out(0, self.params, now, 1.0);
        Zones {
            home: self.home.clone(),
            sectors: self.sectors,
            borders: self.borders,
            queues: (0..self.calendars()).map(|_| empty()).collect(),
            clocks: self.clocks.clone(),
            running: 0,
            params: self.params,
            lag: 0.0,
            check_interior_until: f64::NEG_INFINITY,
            check_until: f64::NEG_INFINITY,
            violated: false,
            fault: None,
            stats: ZoneStats::default(),
            how: self.how,
            threads: 1,
            view: true,
            outbox: Q::laid_out(n, self.params, now, 1.0),
            handed: Vec::new(),
            earliest_handed: f64::INFINITY,
            cpu: 0.0,
            row_clock: self.row_clock.clone(),
        }
    }

    /// Thread `t`'s calendars of a group: every `threads`-th of it, from its `t`-th.
    fn own_calendars(&self, group: Group, t: usize) -> Vec<usize> {
        let range = match group {
            Group::Interior => 0..self.sectors,
            Group::Border => self.sectors..self.calendars(),
        };
        range.skip(t).step_by(self.threads).collect()
    }

    /// `run_repaired` with a team of `threads − 1` helpers for the phases.
    pub(super) fn run_on_threads<F, P, W, O>(
        &mut self,
        world: &mut World<Q>,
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
        let n = world.store.len();
        let helpers = (1..self.threads)
            .map(|t| {
                let placeholder = Q::laid_out(0, self.params, world.time, 1.0);
                Mutex::new(Helper {
                    view: self.helper_view(n, world.time),
                    world: alias(world, placeholder),
                    obs: obs.fork(),
                    own: [
                        self.own_calendars(Group::Interior, t),
                        self.own_calendars(Group::Border, t),
                    ],
                    share: Share {
                        group: Group::Interior,
                        bound: super::NO_KEY,
                        watched: 0,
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
        let own = [
            self.own_calendars(Group::Interior, 0),
            self.own_calendars(Group::Border, 0),
        ];
        let stop = std::thread::scope(|sc| {
            // Before any spawn: a spawn that fails must not leave the others waiting.
            let _dismissal = Dismissal(&team);
            for h in 0..team.helpers.len() {
                let team = &team;
                sc.spawn(move || serve(team, h, k, account));
            }
            let mut crew = Crew {
                team: &team,
                own,
                phases: 0,
                waits: 0,
                parked: 0,
            };
            let stop = self.run_repaired(world, k, obs, t_end, max_events, Some(&mut crew));
            self.stats.waits += crew.waits;
            self.stats.parked_waits += crew.parked;
            stop
        });
        for h in team.helpers {
            let h = h.into_inner().expect("a zones thread panicked");
            self.stats.waits += h.waits;
            self.stats.parked_waits += h.parked;
            self.cpu += h.cpu;
            retire(h.world);
        }
        stop
    }

    /// One superstep whose phases run on the crew's threads (see the module's header):
    /// `None` to go on, or why the run stops.
    pub(super) fn superstep_on_threads<F, P, W, O>(
        &mut self,
        crew: &mut Crew<'_, Q, O>,
        world: &mut World<Q>,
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
        if left < MERGED_TAIL {
            return Some(self.run_merged(world, k, obs, t_end, left));
        }
        let budget = left - MERGED_TAIL / 2;
        self.stats.supersteps += 1;
        let end = (t_end, u64::MAX);
        let bound = min_key(self.earliest(world, self.border_mask()), end);
        let (halt, mut progress) =
            self.phase_on_threads(crew, world, k, obs, Group::Interior, bound, t_end, budget);
        if halt == Some(Stop::Runaway) {
            return Some(Stop::Runaway);
        }
        // A sector may have run past an entry another handed to the border.
        // At the same time too: the lazy clock cannot order ties by rank.
        let latest = self.latest_of(0..self.sectors);
        if self.earliest_handed <= latest {
            self.stats.late_border_events += 1;
            self.check_until = self.check_until.max(latest);
        }
        if !self.violated {
            let bound = min_key(self.earliest(world, self.interior_mask()), end);
            let left = budget.saturating_sub(progress).max(1);
            let (halt, n) =
                self.phase_on_threads(crew, world, k, obs, Group::Border, bound, t_end, left);
            self.stats.border_events += n;
            progress += n;
            if halt == Some(Stop::Runaway) {
                return Some(Stop::Runaway);
            }
            let latest = self.latest_of(self.sectors..self.calendars());
            self.note_late_interior(latest);
        }
        (progress == 0).then(|| self.finish(world, t_end))
    }

    /// The latest clock of some calendars (none lent).
    fn latest_of(&self, calendars: std::ops::Range<usize>) -> f64 {
        calendars
            .map(|c| self.clocks[c])
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// One phase: a group's calendars up to `bound`, on the threads that hold any with
    /// an earlier head (on the caller's alone if only it does). Returns a stop of the
    /// run, if one came, and the events run.
    #[allow(clippy::too_many_arguments)]
    fn phase_on_threads<F, P, W, O>(
        &mut self,
        crew: &mut Crew<'_, Q, O>,
        world: &mut World<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        group: Group,
        bound: Key,
        t_end: f64,
        budget: u64,
    ) -> (Option<Stop>, u64)
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let keep = group.keep(self.sectors);
        let (first, watched) = match group {
            Group::Interior => (0, self.border_mask()),
            Group::Border => (self.sectors, self.interior_mask()),
        };
        let count = match group {
            Group::Interior => self.sectors,
            Group::Border => self.borders,
        };
        let mut busy = 0u64;
        for j in 0..count {
            if self.head(world, first + j) < bound {
                busy |= 1 << (j % self.threads);
            }
        }
        self.earliest_handed = f64::INFINITY;
        let g = group as usize;
        if busy.count_ones() < 2 {
            // One thread has work (mostly: a border phase holds one or two events): the
            // caller runs it, since handing it over and waiting costs more (perf/zones.md).
            let all: Vec<usize> = (first..first + count).collect();
            let share = Share {
                group,
                bound,
                watched,
                t_end,
                budget,
            };
            return self.run_share(world, k, obs, &share, &all, keep);
        }
        self.stats.parallel_phases += 1;
        let share = Share {
            group,
            bound,
            watched,
            t_end,
            budget: (budget / self.threads as u64).max(1),
        };
        // The caller keeps a calendar of the other group lent while its helpers hold
        // theirs, and the tables stay where they are.
        self.lend(world, keep);
        world.nbhd.pin();
        for helper in &crew.team.helpers {
            let mut helper = lock(helper);
            let helper = &mut *helper;
            helper.share = share.clone();
            for &c in &helper.own[g] {
                std::mem::swap(&mut self.queues[c], &mut helper.view.queues[c]);
            }
            helper.view.clocks.copy_from_slice(&self.clocks);
            helper.view.check_until = self.check_until;
            helper.view.check_interior_until = self.check_interior_until;
            refresh(&mut helper.world, world);
            helper.world.watch = Watch {
                events: 0,
                time: world.time,
                start: world.time,
            };
        }
        crew.phases += 1;
        crew.team.go.open();
        let (mut halt, mut events) = self.run_share(world, k, obs, &share, &crew.own[g], keep);
        crew.waits += 1;
        if crew
            .team
            .done
            .wait_for(crew.phases * crew.team.helpers.len() as u64)
        {
            crew.parked += 1;
        }
        let mut fullest = world.nbhd.fullest();
        for helper in &crew.team.helpers {
            let mut helper = lock(helper);
            let helper = &mut *helper;
            for &c in &helper.own[g] {
                std::mem::swap(&mut self.queues[c], &mut helper.view.queues[c]);
                self.clocks[c] = helper.view.clocks[c];
            }
            self.take_handed(world, &mut helper.view);
            let theirs = helper.world.nbhd.fullest();
            fullest = [fullest[0].max(theirs[0]), fullest[1].max(theirs[1])];
            world.tallies.merge(&helper.world.tallies);
            helper.world.tallies = Tallies::default();
            if let Some(f) = helper.world.fault.take() {
                world.fault.get_or_insert(f);
            }
            obs.absorb(&mut helper.obs);
            halt = halt.or(helper.halt.take());
            events += helper.events;
        }
        world.nbhd.unpin(fullest);
        (halt, events)
    }

    /// Move what a helper handed to calendars it did not hold into them, with its counts
    /// and findings.
    fn take_handed(&mut self, world: &mut World<Q>, view: &mut Zones<Q>) {
        // Each id once (a sphere handed twice holds its last entry), and every one moved,
        // a re-prediction to no event (∞) too: it must replace the entry left at home.
        view.handed.sort_unstable();
        view.handed.dedup();
        for i in view.handed.drain(..) {
            let (t, rank) = (view.outbox.time_of(i), view.outbox.rank_of(i));
            view.outbox.remove(i);
            let home = self.home_of(world, i);
            let q = if home == self.running {
                &mut world.queue
            } else {
                &mut self.queues[home]
            };
            q.schedule_ranked(i, t, rank);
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

    /// A thread's share of a phase: each of `calendars` in turn up to the bound (and
    /// the earliest entry it handed to a watched calendar). Returns a stop of the run, if
    /// one came, and the events run. Ends with `keep` lent, so that the calendars run
    /// are back in `queues`.
    fn run_share<F, P, W, O>(
        &mut self,
        world: &mut World<Q>,
        k: &Kernels<F, P, W>,
        obs: &mut O,
        share: &Share,
        calendars: &[usize],
        keep: usize,
    ) -> (Option<Stop>, u64)
    where
        F: FreeFlight,
        P: PairLaw,
        W: Walls,
        O: Observer,
    {
        let mut budget = share.budget;
        let mut events = 0;
        let mut stop = None;
        for &c in calendars {
            let handed = match self.outbox.peek() {
                Some((i, t)) => (t, self.outbox.rank_of(i)),
                None => super::NO_KEY,
            };
            let bound = min_key(share.bound, self.earliest(world, share.watched));
            let bound = min_key(bound, handed);
            if self.head(world, c) >= bound {
                continue;
            }
            let stretch = Stretch::after(c, bound, share.watched);
            let (halt, n) = self.phase(world, k, obs, share.t_end, budget, stretch);
            budget -= n;
            events += n;
            if let Halt::Stop(s @ (Stop::Runaway | Stop::Events)) = halt {
                stop = Some(s);
                break;
            }
        }
        self.lend(world, keep);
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
            let g = helper.share.group as usize;
            let keep = helper.share.group.keep(helper.view.sectors);
            let (halt, n) = helper.view.run_share(
                &mut helper.world,
                k,
                &mut helper.obs,
                &helper.share,
                &helper.own[g],
                keep,
            );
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
