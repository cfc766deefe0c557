//! Time of contact of two spheres in linear relative motion.
//!
//! Gravity acts identically on both spheres, so relative motion is linear even in the pan:
//! `dr(t) = dr + dv t`. Contact is the smaller root of `|dr + dv t|² = d²`, written as
//! `t = c / (−b + √(b² − v²c))` with `b = dr·dv`, `c = dr² − d²`, `v² = dv²`. For an
//! approaching pair (`b < 0`) the denominator is a sum of two non-negative terms, so no
//! cancellation occurs and the relative error of `t` is a few ulps of the inputs' error;
//! the textbook `(−b − √disc)/v²` loses all digits for grazing or nearly touching pairs.
//!
//! The stable rule (design.md §3): an approaching pair that overlaps by round-off
//! (`c < 0`, `b < 0`) collides now (`t = 0`); a receding pair (`b ≥ 0`) never collides.

use glam::DVec3;

/// The contact quadratic `v² t² + 2 b t + c` of a pair and its discriminant `b² − v²c`,
/// from `dr = r_j − r_i`, `dv = v_j − v_i` and the squared contact distance `d2`. Both
/// the sieve and the contact time read it; the prediction lanes compute the same values
/// four pairs at a time, in the same order, and hand a passing pair's over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairQuadratic {
    pub b: f64,
    pub c: f64,
    pub v2: f64,
    pub disc: f64,
}

impl PairQuadratic {
    #[inline(always)]
    pub fn of(dr: DVec3, dv: DVec3, d2: f64) -> Self {
        let b = dr.dot(dv);
        let c = dr.length_squared() - d2;
        let v2 = dv.length_squared();
        PairQuadratic {
            b,
            c,
            v2,
            disc: b * b - v2 * c,
        }
    }

    /// The offset to contact (see [`pair_time`]).
    #[inline(always)]
    pub fn contact_time(&self) -> Option<f64> {
        let PairQuadratic { b, c, disc, .. } = *self;
        if b >= 0.0 {
            return None;
        }
        if c <= 0.0 {
            return Some(0.0);
        }
        if disc < 0.0 {
            return None;
        }
        Some(c / (-b + disc.sqrt()))
    }
}

/// Offset to contact of two spheres at centre distance `d`, or `None` if they never touch.
///
/// `dr = r_j − r_i`, `dv = v_j − v_i`, both at the same time origin.
#[inline(always)]
pub fn pair_time(dr: DVec3, dv: DVec3, d2: f64) -> Option<f64> {
    PairQuadratic::of(dr, dv, d2).contact_time()
}

/// Whether the pair touches within `[0, horizon]`: the sieve that spares most
/// neighbours the square root and the division of [`pair_time`].
///
/// With `q(t) = v² t² + 2 b t + c`, an approaching pair (`b < 0`) that does not overlap
/// (`c > 0`) has `q` decreasing until its vertex `t* = −b/v²`. If `t* ≥ T` the first root is
/// before `T` iff `q(T) ≤ 0`; if `t* < T` a root exists (and precedes `t*`) iff the
/// discriminant is non-negative. Overlapping approaching pairs always pass. Only products
/// and sums: the verdict can differ from `pair_time(..) ≤ T` only for roots within a few
/// ulps of `T`, where either order of the two events is equally correct.
#[inline(always)]
pub fn pair_hits_within(dr: DVec3, dv: DVec3, d2: f64, horizon: f64) -> bool {
    let PairQuadratic { b, c, v2, disc } = PairQuadratic::of(dr, dv, d2);
    let q_t = (v2 * horizon + 2.0 * b) * horizon + c;
    // Sign bits, not comparisons: LLVM turned `(b < 0) & …` on bools into an early branch
    // on `b`, which half the neighbours take at random (cachegrind: ~14 mispredicts per
    // event in the list scan). Each test is a sign bit of a value shifted by the smallest
    // normal number, so `x ≤ 0` becomes `x − tiny < 0`: looser by 2.2e-308 only, and a
    // looser sieve is still safe (a pass only means `pair_time` is asked).
    let neg = |x: f64| (x - f64::MIN_POSITIVE).to_bits();
    let approaching = b.to_bits();
    let vertex_before = neg(-(b + v2 * horizon));
    let bits = approaching & (neg(c) | neg(q_t) | (vertex_before & neg(-disc)));
    bits >> 63 != 0
}

/// Contact offset for spheres whose common diameter grows linearly, `d(t) = d + a t`
/// (Lubachevsky–Stillinger compression). Solves `|dr + dv t|² = (d + a t)²`:
/// `(v² − a²) t² + 2(b − a d) t + (dr² − d²) = 0`, smaller positive root in the same
/// cancellation-free form. When the growth outruns the relative speed (`v² < a²`) the
/// pair always meets, approaching or not.
#[inline]
pub fn pair_time_growing(dr: DVec3, dv: DVec3, d: f64, a: f64) -> Option<f64> {
    let qa = dv.length_squared() - a * a;
    let qb = dr.dot(dv) - a * d;
    let qc = dr.length_squared() - d * d;
    if qb >= 0.0 && qa >= 0.0 {
        return None;
    }
    if qc <= 0.0 && qb < 0.0 {
        return Some(0.0);
    }
    let disc = qb * qb - qa * qc;
    if disc < 0.0 {
        return None;
    }
    let den = -qb + disc.sqrt();
    if den <= 0.0 {
        return None;
    }
    Some((qc / den).max(0.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn head_on_contact_time_is_exact() {
        // Centres 3 apart closing at speed 2: contact at distance 1 after exactly 1.
        let t = pair_time(DVec3::new(3.0, 0.0, 0.0), DVec3::new(-2.0, 0.0, 0.0), 1.0).unwrap();
        assert_eq!(t, 1.0);
    }

    #[test]
    fn receding_pair_never_collides_even_when_overlapping() {
        assert!(pair_time(DVec3::new(0.9, 0.0, 0.0), DVec3::new(1.0, 0.0, 0.0), 1.0).is_none());
    }

    #[test]
    fn approaching_overlapping_pair_collides_now() {
        let t = pair_time(
            DVec3::new(1.0 - 1e-13, 0.0, 0.0),
            DVec3::new(-1.0, 0.1, 0.0),
            1.0,
        );
        assert_eq!(t, Some(0.0));
    }

    #[test]
    fn miss_and_graze() {
        // Impact parameter 1.5 > 1: miss.
        assert!(pair_time(DVec3::new(5.0, 1.5, 0.0), DVec3::new(-1.0, 0.0, 0.0), 1.0).is_none());
        // Impact parameter exactly 1: grazing touch at x = 0, i.e. after 5.
        let t = pair_time(DVec3::new(5.0, 1.0, 0.0), DVec3::new(-1.0, 0.0, 0.0), 1.0).unwrap();
        assert!((t - 5.0).abs() < 1e-15);
    }

    #[test]
    fn nearly_touching_pair_keeps_relative_accuracy() {
        // Gap 1e-12 closed at speed 1 takes 1e-12; the naive formula returns round-off noise.
        let gap = 1e-12;
        let t = pair_time(
            DVec3::new(1.0 + gap, 0.0, 0.0),
            DVec3::new(-1.0, 0.0, 0.0),
            1.0,
        )
        .unwrap();
        assert!((t - gap).abs() / gap < 1e-3, "t = {t:e}");
    }

    #[test]
    fn sieve_agrees_with_exact_time() {
        let mut s = 12345u64;
        let mut r = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut disagreements = 0;
        for _ in 0..100_000 {
            let dr = DVec3::new(r(), r(), r()) * 2.5;
            let dv = DVec3::new(r(), r(), r()) * 3.0;
            let horizon = 0.5 * (r() + 1.0);
            let exact = pair_time(dr, dv, 1.0).is_some_and(|t| t <= horizon);
            if exact != pair_hits_within(dr, dv, 1.0, horizon) {
                disagreements += 1;
            }
        }
        assert_eq!(disagreements, 0);
        // An infinite horizon is "does it ever touch".
        assert!(pair_hits_within(
            DVec3::new(5.0, 0.5, 0.0),
            DVec3::new(-1.0, 0.0, 0.0),
            1.0,
            f64::INFINITY
        ));
        assert!(!pair_hits_within(
            DVec3::new(5.0, 1.5, 0.0),
            DVec3::new(-1.0, 0.0, 0.0),
            1.0,
            f64::INFINITY
        ));
    }

    #[test]
    fn growing_spheres_meet_even_when_receding_slowly() {
        // Receding at 0.1 while the diameter grows at 0.5: gap 1 closes at 0.4.
        let t = pair_time_growing(
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.1, 0.0, 0.0),
            1.0,
            0.5,
        )
        .unwrap();
        let dist = 2.0 + 0.1 * t;
        assert!((dist - (1.0 + 0.5 * t)).abs() < 1e-14);
        assert!((t - 1.0 / 0.4).abs() < 1e-12);
    }
}
