//! The neighbour-list sieve four partners at a time (AVX: four f64 lanes), in the pans
//! and the periodic box.
//!
//! A prediction scans the partners of one sphere's list and asks each the sieve
//! (`predict::pair_hits_within`: may the pair touch before the second-best time so far?)
//! before any square root; nearly all answer no. Here four partners are sieved at once:
//! their records (64 bytes each, `store::Particle`) are loaded as two 4 × f64 halves and
//! transposed into lanes, and every lane computes exactly what the scalar sieve computes,
//! the same operations in the same order (products and sums only, no fused multiply-add,
//! which Rust never forms unasked), so each lane's verdict is the scalar verdict's bit for
//! bit. The partners that pass go through the scalar step one by one, as in the scalar
//! scan; after one lowers the horizon, the rest of the four are sieved again against the
//! new one. The scan is therefore the scalar scan, event for event, only cheaper where
//! partners fail.
//!
//! Chosen at run time: AVX where the processor has it (`is_x86_feature_detected`), the
//! scalar scan elsewhere, or everywhere with `PANFLOW_SCALAR=1` in the environment (for
//! measuring one against the other in one binary). The same switch chooses the shell
//! rebuild's lanes (`cell_lanes`).

use std::sync::OnceLock;

use glam::DVec3;

#[cfg(test)]
use super::flight::{FreeFlight, Gravity, Straight};
use super::store::Particle;
use crate::predict::PairQuadratic;

/// Whether the lanes run: asked once per process.
#[inline(always)]
pub fn enabled() -> bool {
    static ON: OnceLock<bool> = OnceLock::new();
    *ON.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        let avx = std::is_x86_feature_detected!("avx");
        #[cfg(not(target_arch = "x86_64"))]
        let avx = false;
        avx && std::env::var_os("PANFLOW_SCALAR").is_none_or(|v| v == "0")
    })
}

/// Whether a scene's predictions scan with the lanes: where the processor has them and
/// the law sieves as hard spheres of fixed size.
#[inline(always)]
pub fn use_for<P: super::pair_law::PairLaw>() -> bool {
    P::FIXED_SIEVE && enabled()
}

/// An image shift (`Neighbourhood::shifts`), padded to 32 bytes and aligned so that the
/// lanes load four whole and transpose them like records; the scalar scan reads
/// [`ImageShift::vec`].
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct ImageShift(pub [f64; 4]);

impl ImageShift {
    /// The shift itself.
    #[inline(always)]
    pub fn vec(&self) -> DVec3 {
        DVec3::new(self.0[0], self.0[1], self.0[2])
    }
}

/// A table of image shifts by code, padded.
pub fn image_shifts(shifts: &[DVec3; 32]) -> [ImageShift; 32] {
    shifts.map(|s| ImageShift([s.x, s.y, s.z, 0.0]))
}

/// What four lanes share: the scanning sphere's position and velocity at `now`, the
/// squared contact distance, and the motion law's constants.
#[derive(Clone, Copy)]
pub struct Sieve {
    pub now: f64,
    pub pos: DVec3,
    pub vel: DVec3,
    pub d2: f64,
    /// Gravity along −z (`None` without): the lanes extrapolate partners as `Gravity`
    /// does.
    pub gravity: Option<f64>,
}

/// Four partners' image shifts, a component per register (`x`, `y`, `z`).
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub struct Shift4([std::arch::x86_64::__m256d; 3]);

/// The shifts of four images (codes of `Neighbourhood::shifts`), loaded from the lane
/// table: for a group of partners across a face. Where all four are in the same image
/// (the common case in a periodic box: a list crosses a face only near one), the scan
/// takes [`same_image4`] instead.
///
/// # Safety
/// The processor must have AVX ([`enabled`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub unsafe fn shift4(table: &[ImageShift; 32], images: [usize; 4]) -> Shift4 {
    use std::arch::x86_64::*;
    // SAFETY: each entry is 32-byte aligned and 32 bytes long.
    let load = |k: usize| unsafe { _mm256_load_pd(table[images[k] & 31].0.as_ptr()) };
    let [x, y, z, _] = transpose([load(0), load(1), load(2), load(3)]);
    Shift4([x, y, z])
}

/// No shift: the same image for all four (`+ 0.0`, as the scalar scan adds it).
///
/// # Safety
/// The processor must have AVX ([`enabled`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub unsafe fn same_image4() -> Shift4 {
    use std::arch::x86_64::*;
    let z = _mm256_setzero_pd();
    Shift4([z, z, z])
}

/// Four rows of four f64 into four columns.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub(crate) fn transpose(r: [std::arch::x86_64::__m256d; 4]) -> [std::arch::x86_64::__m256d; 4] {
    use std::arch::x86_64::*;
    let t0 = _mm256_unpacklo_pd(r[0], r[1]);
    let t1 = _mm256_unpackhi_pd(r[0], r[1]);
    let t2 = _mm256_unpacklo_pd(r[2], r[3]);
    let t3 = _mm256_unpackhi_pd(r[2], r[3]);
    [
        _mm256_permute2f128_pd(t0, t2, 0x20),
        _mm256_permute2f128_pd(t1, t3, 0x20),
        _mm256_permute2f128_pd(t0, t2, 0x31),
        _mm256_permute2f128_pd(t1, t3, 0x31),
    ]
}

/// The four partners' contact quadratics with the scanning sphere (`b`, `c`, `v2`,
/// `disc` of `PairQuadratic`), a coefficient per register, as the sieve computed them:
/// lane `k` is bit for bit `PairQuadratic::of` the scalar scan's `dr` and `dv` of
/// partner `k`, so a partner that passes gets its contact time from them instead of being
/// extrapolated again.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
pub struct Quadratic4([std::arch::x86_64::__m256d; 4]);

#[cfg(target_arch = "x86_64")]
impl Quadratic4 {
    /// The verdicts of `pair_hits_within` against `horizon`, lane by lane (bit k: lane
    /// k may touch within it), from the quadratics alone: the sieve's own, and a second
    /// judgement once the horizon has dropped, without recomputing the partners.
    ///
    /// # Safety
    /// The processor must have AVX ([`enabled`]).
    #[target_feature(enable = "avx")]
    #[inline]
    pub unsafe fn within(&self, horizon: f64) -> u32 {
        use std::arch::x86_64::*;
        let [b, c, v2, disc] = self.0;
        let all = _mm256_set1_pd;
        let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
        let h = all(horizon);
        let q_t = add(mul(add(mul(v2, h), mul(all(2.0), b)), h), c);
        let minus = |x: __m256d| _mm256_xor_pd(x, all(-0.0));
        let neg = |x: __m256d| _mm256_movemask_pd(sub(x, all(f64::MIN_POSITIVE))) as u32;
        let approaching = _mm256_movemask_pd(b) as u32;
        let vertex_before = neg(minus(add(b, mul(v2, h))));
        approaching & (neg(c) | neg(q_t) | (vertex_before & neg(minus(disc))))
    }

    /// Lane `k`'s quadratic.
    #[inline(always)]
    pub fn lane(&self, k: usize) -> PairQuadratic {
        // SAFETY: an `__m256d` is four f64.
        let c: [[f64; 4]; 4] = unsafe { std::mem::transmute(self.0) };
        PairQuadratic {
            b: c[0][k],
            c: c[1][k],
            v2: c[2][k],
            disc: c[3][k],
        }
    }
}

/// The sieve's verdicts for four partners: bit k set when partner k may touch the
/// scanning sphere within `horizon` of `now`, as `pair_hits_within` says for it; and the
/// four quadratics they were judged by, for the partners that pass and for judging them
/// again against a lower horizon ([`Quadratic4::within`]). `PERIODIC`: each partner's
/// position is shifted to its image by `shift` first, as the scalar scan's
/// `at + shift − pos` (else `at − pos`, and `shift` is not read).
///
/// # Safety
/// The processor must have AVX ([`enabled`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
pub unsafe fn sieve4<const PERIODIC: bool>(
    s: &Sieve,
    records: [&Particle; 4],
    shift: &Shift4,
    horizon: f64,
) -> (u32, Quadratic4) {
    use std::arch::x86_64::*;
    // Each record's first and second 32 bytes, [x, y, z, vx] and [vy, vz, time, ids]:
    // transposed, a component of the four partners per register.
    let half = |p: &Particle, k: usize| {
        // SAFETY: a record is 64-byte aligned and 64 bytes long.
        unsafe { _mm256_load_pd((p as *const Particle as *const f64).add(4 * k)) }
    };
    // Spelled out: `array::map` is not inlined here, and a call costs the lanes.
    let [px, py, pz, vx] = transpose([
        half(records[0], 0),
        half(records[1], 0),
        half(records[2], 0),
        half(records[3], 0),
    ]);
    let [vy, vz, time, _] = transpose([
        half(records[0], 1),
        half(records[1], 1),
        half(records[2], 1),
        half(records[3], 1),
    ]);
    let all = _mm256_set1_pd;
    let (add, sub, mul) = (_mm256_add_pd, _mm256_sub_pd, _mm256_mul_pd);
    // `FreeFlight::position` and `velocity` at `now`, then relative to the scanner.
    let dt = sub(all(s.now), time);
    let (ax, ay) = (add(px, mul(vx, dt)), add(py, mul(vy, dt)));
    let (az, wz) = match s.gravity {
        // `pos.z + (vel.z − 0.5·g·dt)·dt` and `vel.z − g·dt`, as `Gravity` has them.
        Some(g) => (
            add(pz, mul(sub(vz, mul(all(0.5 * g), dt)), dt)),
            sub(vz, mul(all(g), dt)),
        ),
        None => (add(pz, mul(vz, dt)), vz),
    };
    let (ax, ay, az) = if PERIODIC {
        let [sx, sy, sz] = shift.0;
        (add(ax, sx), add(ay, sy), add(az, sz))
    } else {
        (ax, ay, az)
    };
    let (drx, dry, drz) = (
        sub(ax, all(s.pos.x)),
        sub(ay, all(s.pos.y)),
        sub(az, all(s.pos.z)),
    );
    let (dvx, dvy, dvz) = (
        sub(vx, all(s.vel.x)),
        sub(vy, all(s.vel.y)),
        sub(wz, all(s.vel.z)),
    );
    // `pair_hits_within`, lane by lane: glam's dot is (x·x' + y·y') + z·z'.
    let dot = |a: [__m256d; 3], b: [__m256d; 3]| {
        add(add(mul(a[0], b[0]), mul(a[1], b[1])), mul(a[2], b[2]))
    };
    let (dr, dv) = ([drx, dry, drz], [dvx, dvy, dvz]);
    let b = dot(dr, dv);
    let c = sub(dot(dr, dr), all(s.d2));
    let v2 = dot(dv, dv);
    let disc = sub(mul(b, b), mul(v2, c));
    let q = Quadratic4([b, c, v2, disc]);
    // SAFETY: the caller's.
    (unsafe { q.within(horizon) }, q)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::predict::pair_hits_within;
    use proptest::prelude::*;

    /// The scalar sieve of one partner, as the scalar scan computes it.
    fn scalar(s: &Sieve, p: &Particle, shift: Option<DVec3>, horizon: f64) -> bool {
        let (dr, dv) = scalar_relative(s, p, shift);
        pair_hits_within(dr, dv, s.d2, horizon)
    }

    /// One partner's `dr` and `dv`, as the scalar scan computes them.
    fn scalar_relative(s: &Sieve, p: &Particle, shift: Option<DVec3>) -> (DVec3, DVec3) {
        let dt = s.now - p.time;
        let (at, v) = match s.gravity {
            Some(g) => (
                Gravity { g }.position(p.pos, p.vel, dt),
                Gravity { g }.velocity(p.vel, dt),
            ),
            None => (
                Straight.position(p.pos, p.vel, dt),
                Straight.velocity(p.vel, dt),
            ),
        };
        let dr = match shift {
            Some(shift) => at + shift - s.pos,
            None => at - s.pos,
        };
        (dr, v - s.vel)
    }

    /// Lane `k`'s quadratic is the scalar one of the same `dr`, `dv`, bit for bit.
    fn same_quadratic(lane: PairQuadratic, s: &Sieve, (dr, dv): (DVec3, DVec3)) -> bool {
        let bits = |q: PairQuadratic| [q.b, q.c, q.v2, q.disc].map(f64::to_bits);
        bits(lane) == bits(PairQuadratic::of(dr, dv, s.d2))
    }

    /// The image shifts of a periodic box of side `l` by code, as the grid numbers them
    /// (13: the same image).
    fn box_shifts(l: f64) -> [DVec3; 32] {
        std::array::from_fn(|k| {
            if k < 27 {
                let o = |a: usize| (a as f64 - 1.0) * l;
                DVec3::new(o(k % 3), o(k / 3 % 3), o(k / 9))
            } else {
                DVec3::ZERO
            }
        })
    }

    fn v3() -> impl Strategy<Value = DVec3> {
        (-3.0..3.0f64, -3.0..3.0f64, -3.0..3.0f64).prop_map(|(x, y, z)| DVec3::new(x, y, z))
    }

    /// A partner of the scanner (`pos`, `vel` at `now`): at random (its record at an
    /// earlier time), or at `now` touching it (|dr| = d up to rounding) or grazing it
    /// (touching, the relative velocity at right angles to dr).
    fn partner() -> impl Strategy<Value = (DVec3, DVec3, f64, u8, f64)> {
        (v3(), v3(), 0.0..1.0f64, 0..3u8, 0.0..1.0f64)
    }

    fn place(
        (d, v, t, kind, u): (DVec3, DVec3, f64, u8, f64),
        s: &Sieve,
        d_contact: f64,
    ) -> Particle {
        let n = if d.length() < 1e-3 {
            DVec3::X
        } else {
            d.normalize()
        };
        // Touching within a few ulps either way.
        let r = d_contact * (1.0 + (u - 0.5) * 4.0 * f64::EPSILON);
        match kind {
            0 => Particle::new(s.pos + d, v, s.now - t),
            1 => Particle::new(s.pos + n * r, s.vel + v, s.now),
            _ => Particle::new(s.pos + n * r, s.vel + (v - n * v.dot(n)), s.now),
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// Every lane's verdict is the scalar sieve's, with and without gravity, for
        /// random, touching and grazing partners and horizons.
        #[test]
        fn four_lanes_give_the_scalar_sieve_bit_for_bit(
            pos in v3(),
            vel in v3(),
            now in 0.5..2.0f64,
            d in 0.5..1.5f64,
            g in prop_oneof![Just(None), (0.1..20.0f64).prop_map(Some)],
            horizon in prop_oneof![Just(f64::INFINITY), 0.0..3.0f64],
            ps in proptest::array::uniform4(partner()),
        ) {
            if !enabled() {
                return Ok(());
            }
            let s = Sieve { now, pos, vel, d2: d * d, gravity: g };
            let ps = ps.map(|p| place(p, &s, d));
            let records = [&ps[0], &ps[1], &ps[2], &ps[3]];
            // SAFETY: `enabled` says the processor has AVX.
            let (bits, q) =
                unsafe { sieve4::<false>(&s, records, &same_image4(), horizon) };
            for (k, p) in ps.iter().enumerate() {
                prop_assert_eq!(bits >> k & 1 == 1, scalar(&s, p, None, horizon), "lane {}", k);
                prop_assert!(same_quadratic(q.lane(k), &s, scalar_relative(&s, p, None)), "lane {}", k);
            }
        }

        /// The same in a periodic box, each partner seen through an image of its own (the
        /// shifts gathered) or all through the same one (the zero shift): the scalar
        /// scan's `at + shift − pos`, bit for bit.
        #[test]
        fn four_lanes_give_the_scalar_sieve_through_images(
            pos in v3(),
            vel in v3(),
            now in 0.5..2.0f64,
            d in 0.5..1.5f64,
            l in 2.0..40.0f64,
            horizon in prop_oneof![Just(f64::INFINITY), 0.0..3.0f64],
            ps in proptest::array::uniform4(partner()),
            images in proptest::array::uniform4(prop_oneof![Just(13usize), 0..27usize]),
        ) {
            if !enabled() {
                return Ok(());
            }
            let s = Sieve { now, pos, vel, d2: d * d, gravity: None };
            let shifts = box_shifts(l);
            // Partners placed as seen through their image: their records sit one shift away.
            let ps: [Particle; 4] = std::array::from_fn(|k| {
                let mut p = place(ps[k], &s, d);
                p.pos -= shifts[images[k]];
                p
            });
            let records = [&ps[0], &ps[1], &ps[2], &ps[3]];
            let table = image_shifts(&shifts);
            // SAFETY: `enabled` says the processor has AVX.
            let (gathered, same) = unsafe {
                (shift4(&table, images), same_image4())
            };
            let (bits, q) = unsafe { sieve4::<true>(&s, records, &gathered, horizon) };
            for (k, p) in ps.iter().enumerate() {
                let shift = Some(shifts[images[k]]);
                let scalar = scalar(&s, p, shift, horizon);
                prop_assert_eq!(bits >> k & 1 == 1, scalar, "lane {} image {}", k, images[k]);
                prop_assert!(same_quadratic(q.lane(k), &s, scalar_relative(&s, p, shift)), "lane {}", k);
            }
            if images.iter().all(|&c| c == 13) {
                let (bits, _) = unsafe { sieve4::<true>(&s, records, &same, horizon) };
                for (k, p) in ps.iter().enumerate() {
                    prop_assert_eq!(bits >> k & 1 == 1, scalar(&s, p, Some(DVec3::ZERO), horizon));
                }
            }
        }
    }
}
