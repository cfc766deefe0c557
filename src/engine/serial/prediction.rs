//! Prediction: a particle's earliest event as a function of the store, the neighbourhood
//! and the time, with the scene's kernels. Nothing here writes engine state; the wall
//! searches count into the caller's tally.

use glam::DVec3;

use super::event::ParticleId;
use super::event::{Candidate, Cause, Event, NO_PARTNER};
use super::flight::FreeFlight;
#[cfg(test)]
use super::flight::{Gravity, Straight};
use super::lanes::{self, ImageShift};
use super::neighbourhood::Neighbourhood;
use super::pair_law::PairLaw;
#[cfg(test)]
use super::pair_law::{Elastic, Smooth};
use super::shell_lists;
use super::store::Particle;
use super::tallies::WallTally;
use super::walls::Walls;
use crate::predict::pick;

/// Particle records as a prediction reads them (the store's).
pub trait Records {
    fn record(&self, j: u32) -> &Particle;
    fn count(&self) -> usize;
    /// The store's records underneath (for prefetching).
    fn base(&self) -> &[Particle];
}

impl Records for [Particle] {
    #[inline(always)]
    fn record(&self, j: u32) -> &Particle {
        &self[j as usize]
    }
    #[inline(always)]
    fn count(&self) -> usize {
        self.len()
    }
    #[inline(always)]
    fn base(&self) -> &[Particle] {
        self
    }
}

/// The scene's kernels, as prediction reads them.
pub struct Kernels<'a, F, P, W> {
    pub flight: F,
    pub law: P,
    pub walls: &'a W,
}

/// Earliest event of particle `i` from time `now`: leaving its shell, a wall, or a
/// partner from its neighbour list. The store's records are read through `records`; `i`'s
/// shell centre and list are the neighbourhood's (or a planned rebuild's). `prefetch`:
/// ask for the partners' records first (large systems).
#[inline]
#[allow(clippy::too_many_arguments)]
pub fn predict<F: FreeFlight, P: PairLaw, W: Walls, R: Records + ?Sized, const LANES: bool>(
    k: &Kernels<F, P, W>,
    records: &R,
    nbhd: &Neighbourhood,
    i: ParticleId,
    centre: DVec3,
    list: &[u32],
    now: f64,
    prefetch: bool,
    tally: &mut WallTally,
) -> Event {
    let pi = *records.record(i);
    let (pos, vel) = if pi.time == now {
        (pi.pos, pi.vel)
    } else {
        let dt = now - pi.time;
        (
            k.flight.position(pi.pos, pi.vel, dt),
            k.flight.velocity(pi.vel, dt),
        )
    };
    let x = centre;
    let h = DVec3::splat(nbhd.half_width);
    let exit = k.flight.cell_exit(pos, vel, x - h, x + h);
    let (mut unpaired_dt, mut unpaired_cause, mut unpaired_face_or_wall) =
        (exit.dt, Cause::Shell, exit.dir);
    let here = Particle {
        pos,
        vel,
        time: now,
        ..pi
    };
    if let Some((dt, w)) = k
        .walls
        .predict(&here, (x - h, x + h), now, unpaired_dt, tally)
        && dt < unpaired_dt
    {
        (unpaired_dt, unpaired_cause, unpaired_face_or_wall) = (dt, Cause::Wall, w);
    }
    let scan = Scan {
        records,
        shifts: &nbhd.shifts,
        flight: k.flight,
        law: k.law,
        now,
        pos,
        vel,
    };
    // Ask for every partner's cache line first: the scan's branches would otherwise
    // serialise the misses.
    if prefetch {
        prefetch_partners(records.base(), list);
    }
    // `i`'s shell lies in its record's cell.
    debug_assert_eq!(pi.cell, nbhd.cells().cell_of(centre));
    let periodic = nbhd.across_seams(pi.cell);
    let ((t1, j1), (t2, j2)) = if LANES {
        // SAFETY: the caller asked `lanes::use_for`, which says the processor has AVX.
        #[cfg(target_arch = "x86_64")]
        unsafe {
            if periodic {
                scan.two_earliest_lanes::<true>(list, unpaired_dt)
            } else {
                scan.two_earliest_lanes::<false>(list, unpaired_dt)
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        unreachable!("lanes only on x86_64")
    } else if periodic {
        scan.two_earliest::<true>(list, unpaired_dt)
    } else {
        scan.two_earliest::<false>(list, unpaired_dt)
    };
    if unpaired_dt == f64::INFINITY && j1 == NO_PARTNER {
        return Event::NEVER;
    }
    // A select, not a branch (whether a partner exists is a coin toss here): the load
    // reads a valid record either way and the result is masked.
    let last = records.count() as u32 - 1;
    let counter = |j: u32| {
        let c = records.record(j.min(last)).counter;
        if j == NO_PARTNER { 0 } else { c }
    };
    // Whether a partner was found is a coin toss: the event is assembled by picks
    // (`cmov`s; LLVM keeps one short branch for the time's load), not in a block behind
    // that test. Without a partner, `j1` is `NO_PARTNER` and its counter 0.
    let paired = j1 != NO_PARTNER;
    let unpaired_time = unpaired_dt + now;
    Event {
        time: pick(paired, t1 + now, unpaired_time),
        partner: j1,
        partner_counter: counter(j1),
        cause: if paired { Cause::Pair } else { unpaired_cause },
        face_or_wall: if paired { 0 } else { unpaired_face_or_wall },
        unpaired_cause,
        unpaired_face_or_wall,
        unpaired_time,
        runner_up: Candidate {
            time: t2 + now,
            partner: j2,
            partner_counter: counter(j2),
        },
    }
}

/// Hint that the records of the listed partners will be read soon.
#[inline(always)]
pub fn prefetch_partners(particles: &[Particle], list: &[u32]) {
    // Pointer arithmetic, not indexing: a prefetch needs no bounds check (it never
    // faults), and the list entries are valid indices anyway.
    let base = particles.as_ptr();
    for &e in list {
        super::prefetch(base.wrapping_add(shell_lists::unpack(e).0 as usize));
    }
}

/// One particle's neighbour-list scan: what it reads, at the time `now`.
struct Scan<'a, F, P, R: ?Sized> {
    records: &'a R,
    shifts: &'a [ImageShift; 32],
    flight: F,
    law: P,
    now: f64,
    /// The scanning particle's position and velocity at `now`.
    pos: DVec3,
    vel: DVec3,
}

/// The two earliest partners `(t1, j1, t2, j2)` once `(dt, j)`, which comes before the
/// second, is added to the first `(t1, j1)`.
#[inline(always)]
fn second_best(dt: f64, j: u32, (t1, j1): (f64, u32)) -> (f64, u32, f64, u32) {
    if dt < t1 {
        (dt, j, t1, j1)
    } else {
        (t1, j1, dt, j)
    }
}

impl<F: FreeFlight, P: PairLaw, R: Records + ?Sized> Scan<'_, F, P, R> {
    /// The two earliest partners of the list before `horizon` (strict `<`, so of equal
    /// times the earlier entry wins), as `((t1, j1), (t2, j2))` offsets from `now`;
    /// `NO_PARTNER` where none. `PERIODIC = false` (no periodic axis, as in the pan, or a
    /// shell in a seamless cell: `Neighbourhood::across_seams`) skips the image shifts,
    /// which are all zero there.
    #[inline(always)]
    fn two_earliest<const PERIODIC: bool>(
        &self,
        list: &[u32],
        horizon: f64,
    ) -> ((f64, u32), (f64, u32)) {
        // The two best partners live in locals so they stay in registers.
        let (mut t1, mut j1, mut t2, mut j2) = (horizon, NO_PARTNER, horizon, NO_PARTNER);
        for &e in list {
            if let Some((dt, j)) = self.candidate::<PERIODIC>(e, t2) {
                (t1, j1, t2, j2) = second_best(dt, j, (t1, j1));
            }
        }
        ((t1, j1), (t2, j2))
    }

    /// [`Self::two_earliest`] with the sieve in four lanes (`lanes::sieve4`, each lane
    /// the scalar sieve's verdict): the partners that pass are visited in list order as
    /// the scalar scan visits them, and once one lowers the horizon the rest of its four
    /// are sieved again against the new one (from the quadratics already formed), so the
    /// result is the scalar scan's. A tail of two or three partners is one more group with
    /// its spare lanes masked off; a tail of one takes the scalar step. In a periodic box
    /// (`PERIODIC`) a group whose four partners are all in the same image adds the zero
    /// shift; only a group across a face gathers its shifts.
    ///
    /// # Safety
    /// The processor must have AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn two_earliest_lanes<const PERIODIC: bool>(
        &self,
        list: &[u32],
        horizon: f64,
    ) -> ((f64, u32), (f64, u32)) {
        let d = self.law.diameter();
        let sieve = lanes::Sieve {
            now: self.now,
            pos: self.pos,
            vel: self.vel,
            d2: d * d,
            gravity: self.flight.gravity(),
        };
        let mut best = (horizon, NO_PARTNER, horizon, NO_PARTNER);
        let groups = list.chunks_exact(4);
        let tail = groups.remainder();
        for g in groups {
            // SAFETY: the caller's.
            unsafe { self.group::<PERIODIC>(&sieve, [g[0], g[1], g[2], g[3]], 0b1111, &mut best) };
        }
        // A tail of two or three is one more group whose spare lanes repeat its last
        // partner and are masked off (a lane's verdict is its own partner's alone); one
        // alone takes the scalar step, which costs less than a group.
        match *tail {
            [e] => {
                let (t1, j1, t2, _) = best;
                if let Some((dt, j)) = self.candidate::<PERIODIC>(e, t2) {
                    best = second_best(dt, j, (t1, j1));
                }
            }
            // SAFETY (both): the caller's.
            [a, b] => unsafe { self.group::<PERIODIC>(&sieve, [a, b, b, b], 0b0011, &mut best) },
            [a, b, c] => unsafe { self.group::<PERIODIC>(&sieve, [a, b, c, c], 0b0111, &mut best) },
            _ => {}
        }
        let (t1, j1, t2, j2) = best;
        ((t1, j1), (t2, j2))
    }

    /// Four partners of [`Self::two_earliest_lanes`], of which the `lanes` set are real,
    /// folded into `best` (`t1, j1, t2, j2`) in list order.
    ///
    /// # Safety
    /// The processor must have AVX.
    #[cfg(target_arch = "x86_64")]
    #[inline(always)]
    unsafe fn group<const PERIODIC: bool>(
        &self,
        sieve: &lanes::Sieve,
        group: [u32; 4],
        lanes: u32,
        best: &mut (f64, u32, f64, u32),
    ) {
        const SAME: u32 = (shell_lists::SAME_IMAGE as u32) << shell_lists::INDEX_BITS;
        let (mut t1, mut j1, mut t2, mut j2) = *best;
        let p = group.map(shell_lists::unpack);
        let r = |k: usize| self.records.record(p[k].0);
        let records = [r(0), r(1), r(2), r(3)];
        // SAFETY (all four): the caller's.
        let shift = if PERIODIC
            && ((group[0] ^ SAME) | (group[1] ^ SAME) | (group[2] ^ SAME) | (group[3] ^ SAME))
                >> shell_lists::INDEX_BITS
                != 0
        {
            unsafe { lanes::shift4(self.shifts, [p[0].1, p[1].1, p[2].1, p[3].1]) }
        } else {
            unsafe { lanes::same_image4() }
        };
        let (pass, quadratics) = unsafe { lanes::sieve4::<PERIODIC>(sieve, records, &shift, t2) };
        let mut pass = pass & lanes;
        while pass != 0 {
            let k = pass.trailing_zeros();
            let before = t2;
            // The lane's verdict is `may_hit_within` against `t2`, and its quadratic the
            // one `predict` would form (a `FIXED_SIEVE` law's): `candidate`'s result,
            // from the lanes.
            if let Some(dt) = quadratics.lane(k as usize).contact_time()
                && dt < t2
            {
                (t1, j1, t2, j2) = second_best(dt, p[k as usize].0, (t1, j1));
            }
            pass &= !((2u32 << k) - 1);
            if t2 != before && pass != 0 {
                pass &= unsafe { quadratics.within(t2) };
            }
        }
        *best = (t1, j1, t2, j2);
    }

    /// One partner of the scan: its contact time from `now` and its index where it
    /// passes the sieve against `horizon` and meets before it.
    #[inline(always)]
    fn candidate<const PERIODIC: bool>(&self, e: u32, horizon: f64) -> Option<(f64, u32)> {
        let (now, pos, vel) = (self.now, self.pos, self.vel);
        let (j, image) = shell_lists::unpack(e);
        let pj = self.records.record(j);
        let dtj = now - pj.time;
        let at = self.flight.position(pj.pos, pj.vel, dtj);
        let dr = if PERIODIC {
            at + self.shifts[image].vec() - pos
        } else {
            at - pos
        };
        let dv = self.flight.velocity(pj.vel, dtj) - vel;
        if self.law.may_hit_within(dr, dv, now, horizon)
            && let Some(dt) = self.law.predict(dr, dv, now)
            && dt < horizon
        {
            return Some((dt, j));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn v3(r: f64) -> impl Strategy<Value = DVec3> {
        (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    /// A partner of the scanner at `pos`, `vel` (time `now`): its record's offset,
    /// velocity and age, its image code, and its kind: at random, touching the scanner
    /// and approaching, touching and grazing, a copy of the partner before it (an
    /// exact tie of times), or at the scanner itself with a zero's other sign.
    type Partner = (DVec3, DVec3, f64, usize, u8);

    fn place(
        p: Partner,
        pos: DVec3,
        vel: DVec3,
        now: f64,
        d: f64,
        before: Option<Particle>,
    ) -> Particle {
        let (offset, v, age, _, kind) = p;
        let n = if offset.length() < 1e-3 {
            DVec3::X
        } else {
            offset.normalize()
        };
        match (kind, before) {
            (3, Some(b)) => b,
            // At the scanner, with −0 where its coordinate is 0 (`the_lane_scan_is_the_scalar_scan`
            // puts the scanner at x = 0): Δr is all zeros, their signs by the path.
            (4, _) => Particle::new(pos.map(|x| if x == 0.0 { -0.0 } else { x }), v, now),
            (1, _) => Particle::new(pos + n * d, vel - n * v.length(), now),
            (2, _) => Particle::new(pos + n * d, vel + (v - n * v.dot(n)), now),
            _ => Particle::new(pos + offset, v, now - age),
        }
    }

    /// Both scans of one list, and the scalar scan without shifts, as
    /// `((t1, j1), (t2, j2))` in bits.
    fn both<F: FreeFlight>(
        scan: &Scan<F, Smooth<Elastic>, [Particle]>,
        periodic: bool,
        list: &[u32],
        horizon: f64,
    ) -> [(u64, u32, u64, u32); 3] {
        let bits =
            |((t1, j1), (t2, j2)): ((f64, u32), (f64, u32))| (t1.to_bits(), j1, t2.to_bits(), j2);
        let unshifted = bits(scan.two_earliest::<false>(list, horizon));
        // SAFETY (lanes): the caller checked `lanes::enabled`.
        if periodic {
            [
                bits(scan.two_earliest::<true>(list, horizon)),
                bits(unsafe { scan.two_earliest_lanes::<true>(list, horizon) }),
                unshifted,
            ]
        } else {
            [
                unshifted,
                bits(unsafe { scan.two_earliest_lanes::<false>(list, horizon) }),
                unshifted,
            ]
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The lanes' scan names the scalar scan's two earliest partners at the same
        /// times, bit for bit, for lists of any length (whole groups of four and a tail),
        /// touching, grazing and tied partners, with and without gravity and images.
        #[test]
        fn the_lane_scan_is_the_scalar_scan(
            pos in v3(3.0),
            vel in v3(2.0),
            now in 0.5..2.0f64,
            g in prop_oneof![Just(None), (0.1..20.0f64).prop_map(Some)],
            periodic in any::<bool>(),
            horizon in prop_oneof![Just(f64::INFINITY), 0.0..2.0f64],
            partners in proptest::collection::vec(
                (v3(2.0), v3(2.0), 0.0..0.5f64, prop_oneof![Just(13usize), 0..27usize], 0..5u8),
                0..24,
            ),
            seamless in any::<bool>(),
        ) {
            if !lanes::enabled() {
                return Ok(());
            }
            // `seamless`: every partner in the scanner's own image, as a shell in a
            // seamless cell lists them.
            let partners: Vec<Partner> = partners
                .into_iter()
                .map(|p| if seamless { (p.0, p.1, p.2, 13, p.4) } else { p })
                .collect();
            let pos = if partners.iter().any(|p| p.4 == 4) {
                DVec3::new(0.0, pos.y, pos.z)
            } else {
                pos
            };
            let l = 7.0;
            let table: [DVec3; 32] = std::array::from_fn(|k| {
                if k < 27 && periodic {
                    let o = |a: usize| (a as f64 - 1.0) * l;
                    DVec3::new(o(k % 3), o(k / 3 % 3), o(k / 9))
                } else {
                    DVec3::ZERO
                }
            });
            let shifts = lanes::image_shifts(&table);
            let mut records: Vec<Particle> = vec![];
            let mut list = vec![];
            for &p in &partners {
                let copy = p.4 == 3 && !records.is_empty();
                let image = match (copy, list.last()) {
                    // A copy is seen through its original's image.
                    (true, Some(&e)) => shell_lists::unpack(e).1,
                    _ if periodic => p.3,
                    _ => shell_lists::SAME_IMAGE as usize,
                };
                let mut r = place(p, pos, vel, now, 1.0, records.last().copied());
                if !copy {
                    // The record sits one shift away from where the scanner sees it.
                    r.pos -= table[image];
                }
                list.push(shell_lists::pack(records.len() as u32, image as u8));
                records.push(r);
            }
            let law = Smooth { sigma: 1.0, restitution: Elastic };
            let records = &records[..];
            let shifts = &shifts;
            let [scalar, lanes, unshifted] = match g {
                None => {
                    let scan = Scan { records, shifts, flight: Straight, law, now, pos, vel };
                    both(&scan, periodic, &list, horizon)
                }
                Some(g) => {
                    let scan = Scan { records, shifts, flight: Gravity { g }, law, now, pos, vel };
                    both(&scan, periodic, &list, horizon)
                }
            };
            prop_assert_eq!(scalar, lanes);
            // A list all in one image scans the same without the zero shift (the path of
            // a seamless cell, `Neighbourhood::across_seams`).
            if seamless {
                prop_assert_eq!(scalar, unshifted);
            }
        }
    }
}
