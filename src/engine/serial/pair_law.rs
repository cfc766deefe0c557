//! Sphere–sphere interaction rules (DynamO's "interactions"): prediction and collision of
//! a pair, chosen once per scene. Each is a thin wrapper over the pure kernels in
//! `predict/` and `collide/`; what a law does not use (spin, a restitution law) costs
//! nothing in the event loop because the loop is monomorphised over the law.

use glam::DVec3;

use crate::collide::restitution::NormalRestitution;
use crate::collide::{PairImpulse, Tangential, walton_pair};
use crate::predict::{pair_hits_within, pair_time, pair_time_growing};

/// A pair rule. Hard spheres of fixed diameter need only `diameter` and `collide`; the
/// defaults give the cancellation-free contact time and its sieve. Laws whose contact
/// distance changes (growth) override the geometry methods.
pub trait PairLaw: Copy + Send + Sync + 'static {
    /// Whether collisions read and change spins.
    const SPIN: bool;
    /// Whether the law sieves and predicts with the defaults `may_hit_within` and
    /// `predict` (hard spheres of fixed diameter), which the prediction lanes compute
    /// four at a time from one `PairQuadratic`; a law that overrides either must say
    /// `false`.
    const FIXED_SIEVE: bool = true;
    /// The fixed contact distance of hard spheres (the largest one, for growing laws).
    fn diameter(&self) -> f64;
    /// Contact distance (diameter) at absolute time `t`.
    #[inline(always)]
    fn contact(&self, _t: f64) -> f64 {
        self.diameter()
    }
    /// The largest contact distance the law will ever reach (sizes shells and cells).
    #[inline(always)]
    fn max_contact(&self) -> f64 {
        self.diameter()
    }
    /// Offset to contact from `now`, for relative position and velocity at `now`.
    #[inline(always)]
    fn predict(&self, dr: DVec3, dv: DVec3, _now: f64) -> Option<f64> {
        let d = self.diameter();
        pair_time(dr, dv, d * d)
    }
    /// Cheap test whether contact happens within `horizon` of `now`; `predict` is called
    /// only for pairs that pass.
    #[inline(always)]
    fn may_hit_within(&self, dr: DVec3, dv: DVec3, _now: f64, horizon: f64) -> bool {
        let d = self.diameter();
        pair_hits_within(dr, dv, d * d, horizon)
    }
    /// Collision of `i` and `j` in contact at `now`; `n` is the unit vector from `i` to `j`.
    fn collide(
        &self,
        n: DVec3,
        vi: DVec3,
        vj: DVec3,
        wi: DVec3,
        wj: DVec3,
        now: f64,
    ) -> PairImpulse;
    /// The energy-conserving collision the TC model uses for a contact that follows
    /// another within `t_c`: elastic and smooth (no tangential impulse, spins unchanged).
    #[inline]
    fn collide_conservative(
        &self,
        n: DVec3,
        vi: DVec3,
        vj: DVec3,
        _wi: DVec3,
        _wj: DVec3,
        _now: f64,
    ) -> PairImpulse {
        smooth_impulse(n, vi, vj, 1.0)
    }
}

/// Smooth collision with restitution `e`: only the normal relative velocity changes,
/// `g_n' = −e g_n` (for `e = 1`, `jn = g_n` exactly).
#[inline(always)]
fn smooth_impulse(n: DVec3, vi: DVec3, vj: DVec3, e: f64) -> PairImpulse {
    let gn = (vi - vj).dot(n);
    let jn = 0.5 * (1.0 + e) * gn;
    PairImpulse {
        dv_i: -jn * n,
        dw: DVec3::ZERO,
        jn: jn.abs(),
        e,
        gn,
    }
}

/// Smooth spheres (no tangential force, no spin) with a normal restitution law.
#[derive(Clone, Copy, Debug)]
pub struct Smooth<R> {
    pub sigma: f64,
    pub restitution: R,
}

/// Smooth, elastic: the fastest path (`e ≡ 1` folds away at compile time).
#[derive(Clone, Copy, Debug, Default)]
pub struct Elastic;

impl NormalRestitution for Elastic {
    #[inline(always)]
    fn e(&self, _v: f64) -> f64 {
        1.0
    }
}

impl<R: NormalRestitution + 'static> PairLaw for Smooth<R> {
    const SPIN: bool = false;
    #[inline(always)]
    fn diameter(&self) -> f64 {
        self.sigma
    }
    #[inline(always)]
    fn collide(
        &self,
        n: DVec3,
        vi: DVec3,
        vj: DVec3,
        _wi: DVec3,
        _wj: DVec3,
        _now: f64,
    ) -> PairImpulse {
        let e = self.restitution.e((vi - vj).dot(n).abs());
        smooth_impulse(n, vi, vj, e)
    }
}

/// Rough spheres: Walton's operator with a normal restitution law and a tangential rule.
#[derive(Clone, Copy, Debug)]
pub struct Rough<R> {
    pub sigma: f64,
    pub restitution: R,
    pub tangential: Tangential,
}

impl<R: NormalRestitution + 'static> PairLaw for Rough<R> {
    const SPIN: bool = true;
    #[inline(always)]
    fn diameter(&self) -> f64 {
        self.sigma
    }
    #[inline]
    fn collide(
        &self,
        n: DVec3,
        vi: DVec3,
        vj: DVec3,
        wi: DVec3,
        wj: DVec3,
        _now: f64,
    ) -> PairImpulse {
        let gn = (vi - vj).dot(n);
        let e = self.restitution.e(gn.abs());
        walton_pair(n, (vi, wi), (vj, wj), self.sigma, e, self.tangential)
    }
}

/// Lubachevsky–Stillinger growth: smooth elastic spheres whose diameter grows as
/// `d(t) = d0 + rate · t`. A collision sends the pair apart faster than the contact grows:
/// the normal separation speed `s` becomes `2·rate − s`.
#[derive(Clone, Copy, Debug)]
pub struct Growing {
    pub d0: f64,
    pub rate: f64,
    /// Where growth stops being used (the target diameter).
    pub d_max: f64,
}

impl PairLaw for Growing {
    const SPIN: bool = false;
    const FIXED_SIEVE: bool = false;
    #[inline(always)]
    fn contact(&self, t: f64) -> f64 {
        self.d0 + self.rate * t
    }
    fn diameter(&self) -> f64 {
        self.d_max
    }
    #[inline]
    fn predict(&self, dr: DVec3, dv: DVec3, now: f64) -> Option<f64> {
        pair_time_growing(dr, dv, self.contact(now), self.rate)
    }
    /// The fixed-diameter sieve does not hold for growing spheres: test every pair.
    #[inline(always)]
    fn may_hit_within(&self, _dr: DVec3, _dv: DVec3, _now: f64, _horizon: f64) -> bool {
        true
    }
    /// Growth collisions are elastic already; the TC model has nothing to change.
    #[inline]
    fn collide_conservative(
        &self,
        n: DVec3,
        vi: DVec3,
        vj: DVec3,
        wi: DVec3,
        wj: DVec3,
        now: f64,
    ) -> PairImpulse {
        self.collide(n, vi, vj, wi, wj, now)
    }
    #[inline]
    fn collide(
        &self,
        n: DVec3,
        vi: DVec3,
        vj: DVec3,
        _wi: DVec3,
        _wj: DVec3,
        _now: f64,
    ) -> PairImpulse {
        // Separation speed s = (v_j − v_i)·n; the new one is 2a − s.
        let s = (vj - vi).dot(n);
        let ds = 2.0 * (self.rate - s).max(0.0);
        PairImpulse {
            dv_i: -0.5 * ds * n,
            dw: DVec3::ZERO,
            jn: 0.5 * ds,
            e: 1.0,
            gn: -s,
        }
    }
}
