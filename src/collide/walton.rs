//! Walton's rough-sphere collision operator (Walton 1993; design.md §1).
//!
//! Contact-point relative velocity `g = v_i − v_j + (σ/2)(ω_i + ω_j) × n`, with `n` the unit
//! vector from `i` to `j`, split into `g_n = (g·n) n` and `g_t = g − g_n`. After the
//! collision `g_n' = −e g_n` and `g_t' = −β g_t`. With `I = q m (σ/2)²` (q = 2/5 for solid
//! spheres, so `I = mσ²/10`) the impulse on `i` is
//! `J = −(1+e) m_n g_n − (1+β) m_t g_t`, with `m_n = m_red`, `m_t = m_red q/(1+q)`,
//! `m_red = m/2` between equal spheres and `m` against an infinitely massive wall.
//!
//! Tangential law (Eq. 8): `β = min(β₀, −1 + (1+1/q) μ (1+e) |g_n|/|g_t|)`; the second
//! branch is Coulomb sliding, `|J_t| = μ |J_n|`. For q = 2/5 the factor is 7/2 for pairs and
//! walls alike. The branch test is written without division so `g_t = 0` needs no guard.

use glam::DVec3;

/// Shape factor `q` in `I = q m (σ/2)²`: solid spheres.
pub const INERTIA_SHAPE: f64 = 0.4;

/// What happens to the tangential relative velocity.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Tangential {
    /// `β` fixed (−1: smooth, +1: perfectly rough).
    Constant(f64),
    /// Walton: rolling with `β₀` or Coulomb sliding with friction `μ`.
    Coulomb { mu: f64, beta0: f64 },
}

impl Tangential {
    /// `(1 + β) g_t` for the given normal speed `gn = |g_n|` and tangential velocity.
    #[inline]
    pub fn one_plus_beta_gt(&self, e: f64, gn: f64, gt: DVec3) -> DVec3 {
        self.one_plus_beta_gt_for((1.0 + e) * gn, gt)
    }

    /// The same for a given normal velocity change `dgn = (1 + e)|g_n|` (what sets the
    /// Coulomb bound `|J_t| ≤ μ |J_n|`).
    #[inline]
    pub fn one_plus_beta_gt_for(&self, dgn: f64, gt: DVec3) -> DVec3 {
        match *self {
            Tangential::Constant(beta) => (1.0 + beta) * gt,
            Tangential::Coulomb { mu, beta0 } => {
                let gt_len = gt.length();
                let slide = (1.0 + 1.0 / INERTIA_SHAPE) * mu * dgn;
                if (1.0 + beta0) * gt_len <= slide {
                    (1.0 + beta0) * gt
                } else {
                    // Sliding: (1+β) = slide/|g_t|, and |g_t| > slide/(1+β₀) ≥ 0.
                    gt * (slide / gt_len)
                }
            }
        }
    }
}

/// Velocity and spin changes of a pair collision, and the normal impulse magnitude.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PairImpulse {
    /// Impulse on `i` divided by `m`; `j` receives the opposite.
    pub dv_i: DVec3,
    /// Spin change, the same for both spheres (torques `(σ/2) n × J` on each).
    pub dw: DVec3,
    /// `|J_n|/m`, for the collision virial.
    pub jn: f64,
    /// `e` used; `g_n` before (the normal approach speed).
    pub e: f64,
    pub gn: f64,
}

/// Walton operator between two equal spheres of diameter `sigma` (mass drops out: all
/// results are per unit mass), each given as (velocity, spin). `n` is the unit vector
/// from `i` to `j`; `e` is the normal
/// restitution already evaluated at the approach speed.
#[inline(always)]
pub fn walton_pair(
    n: DVec3,
    (vi, wi): (DVec3, DVec3),
    (vj, wj): (DVec3, DVec3),
    sigma: f64,
    e: f64,
    tangential: Tangential,
) -> PairImpulse {
    let half = 0.5 * sigma;
    let g = vi - vj + half * (wi + wj).cross(n);
    let gn = g.dot(n);
    let gt = g - gn * n;
    let q = INERTIA_SHAPE;
    // Per unit mass: m_n = 1/2, m_t = (1/2) q/(1+q).
    let jn_vec = -0.5 * (1.0 + e) * gn * n;
    let jt_vec = -0.5 * (q / (1.0 + q)) * tangential.one_plus_beta_gt(e, gn.abs(), gt);
    let dv_i = jn_vec + jt_vec;
    // Δω = (σ/2) n × J / I with I/m = q σ²/4.
    let dw = n.cross(dv_i) * (half / (q * half * half));
    PairImpulse {
        dv_i,
        dw,
        jn: 0.5 * (1.0 + e) * gn.abs(),
        e,
        gn,
    }
}

/// Walton operator against an infinitely massive wall moving with velocity `u_wall` at the
/// contact point; `n` points from the sphere centre to the wall. Returns `(Δv, Δω)`.
#[inline]
pub fn walton_wall(
    n: DVec3,
    v: DVec3,
    w: DVec3,
    u_wall: DVec3,
    sigma: f64,
    e: f64,
    tangential: Tangential,
) -> (DVec3, DVec3) {
    let gn = (v - u_wall).dot(n);
    walton_wall_at(n, v, w, u_wall, gn, sigma, e, tangential, 0.0)
}

/// The wall operator with the normal approach speed `gn` given by the caller (the wall's
/// root function decides approach; see `bottom::bottom_bounce_at`), and a least normal
/// separation speed `min_speed` (the walls' TC speed; 0: none).
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn walton_wall_at(
    n: DVec3,
    v: DVec3,
    w: DVec3,
    u_wall: DVec3,
    gn: f64,
    sigma: f64,
    e: f64,
    tangential: Tangential,
    min_speed: f64,
) -> (DVec3, DVec3) {
    let half = 0.5 * sigma;
    let g = v - u_wall + half * w.cross(n);
    let gt = g - g.dot(n) * n;
    let q = INERTIA_SHAPE;
    // Normal change: approach speed plus separation speed, `(1 + e) g_n` unless lifted.
    let dgn = gn + (e * gn).max(min_speed);
    // Per unit mass: m_n = 1, m_t = q/(1+q).
    let dv = -dgn * n - (q / (1.0 + q)) * tangential.one_plus_beta_gt_for(dgn.abs(), gt);
    let dw = n.cross(dv) * (half / (q * half * half));
    (dv, dw)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn contact_velocity(n: DVec3, vi: DVec3, vj: DVec3, wi: DVec3, wj: DVec3, s: f64) -> DVec3 {
        vi - vj + 0.5 * s * (wi + wj).cross(n)
    }

    struct Case {
        n: DVec3,
        vi: DVec3,
        vj: DVec3,
        wi: DVec3,
        wj: DVec3,
        ri: DVec3,
    }

    fn case(seed: u64) -> Case {
        // Deterministic pseudo-random inputs without pulling an RNG into the kernel tests.
        let mut s = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        let mut r = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        let mut v3 = |k: f64| DVec3::new(r() * k, r() * k, r() * k);
        let n = v3(1.0).normalize();
        let vi = v3(2.0) + n;
        let vj = v3(2.0) - n;
        Case {
            n,
            vi,
            vj,
            wi: v3(30.0),
            wj: v3(30.0),
            ri: v3(5.0),
        }
    }

    const M: f64 = 1.7;
    const S: f64 = 0.9;

    fn check_invariants(c: &Case, e: f64, tang: Tangential) {
        let imp = walton_pair(c.n, (c.vi, c.wi), (c.vj, c.wj), S, e, tang);
        let inertia = INERTIA_SHAPE * M * S * S / 4.0;
        let (vi2, vj2) = (c.vi + imp.dv_i, c.vj - imp.dv_i);
        let (wi2, wj2) = (c.wi + imp.dw, c.wj + imp.dw);
        let g0 = contact_velocity(c.n, c.vi, c.vj, c.wi, c.wj, S);
        let g1 = contact_velocity(c.n, vi2, vj2, wi2, wj2, S);
        let (gn0, gn1) = (g0.dot(c.n), g1.dot(c.n));
        let (gt0, gt1) = (g0 - gn0 * c.n, g1 - gn1 * c.n);
        let scale = g0.length();
        assert!((gn1 + e * gn0).abs() <= 1e-14 * scale, "g_n' = −e g_n");
        let beta = match tang {
            Tangential::Constant(b) => b,
            Tangential::Coulomb { mu, beta0 } => {
                beta0.min(-1.0 + 3.5 * mu * (1.0 + e) * gn0.abs() / gt0.length())
            }
        };
        assert!(
            (gt1 + beta * gt0).length() <= 1e-14 * scale,
            "g_t' = −β g_t"
        );
        // Linear momentum.
        let p0 = M * (c.vi + c.vj);
        let p1 = M * (vi2 + vj2);
        assert!((p1 - p0).length() <= 1e-14 * M * scale);
        // Angular momentum about the origin: orbital + spin, i at ri, j at ri + S n.
        let rj = c.ri + S * c.n;
        let l = |vi: DVec3, vj: DVec3, wi: DVec3, wj: DVec3| {
            M * c.ri.cross(vi) + M * rj.cross(vj) + inertia * (wi + wj)
        };
        let (l0, l1) = (l(c.vi, c.vj, c.wi, c.wj), l(vi2, vj2, wi2, wj2));
        assert!((l1 - l0).length() <= 1e-14 * l0.length().max(M * S * scale));
        // Energy loss.
        let ke = |vi: DVec3, vj: DVec3, wi: DVec3, wj: DVec3| {
            0.5 * M * (vi.length_squared() + vj.length_squared())
                + 0.5 * inertia * (wi.length_squared() + wj.length_squared())
        };
        let de = ke(vi2, vj2, wi2, wj2) - ke(c.vi, c.vj, c.wi, c.wj);
        let expected = -(M / 4.0) * (1.0 - e * e) * gn0 * gn0
            - (M / 14.0) * (1.0 - beta * beta) * gt0.length_squared();
        assert!(
            (de - expected).abs() <= 1e-12 * ke(c.vi, c.vj, c.wi, c.wj),
            "{de} vs {expected}"
        );
    }

    #[test]
    fn walton_invariants_hold_for_many_inputs() {
        for seed in 1..200 {
            let c = case(seed);
            check_invariants(
                &c,
                0.6,
                Tangential::Coulomb {
                    mu: 0.5,
                    beta0: 0.35,
                },
            );
            check_invariants(
                &c,
                0.9,
                Tangential::Coulomb {
                    mu: 0.05,
                    beta0: 0.35,
                },
            );
            check_invariants(&c, 1.0, Tangential::Constant(1.0));
            check_invariants(&c, 0.8, Tangential::Constant(-1.0));
        }
    }

    #[test]
    fn sliding_branch_impulse_is_mu_times_normal_impulse() {
        let mu = 0.05;
        let mut seen = 0;
        for seed in 1..200 {
            let c = case(seed);
            let tang = Tangential::Coulomb { mu, beta0: 0.35 };
            let imp = walton_pair(c.n, (c.vi, c.wi), (c.vj, c.wj), S, 0.6, tang);
            let g0 = contact_velocity(c.n, c.vi, c.vj, c.wi, c.wj, S);
            let gt0 = g0 - g0.dot(c.n) * c.n;
            let sliding = 1.35 * gt0.length() > 3.5 * mu * 1.6 * g0.dot(c.n).abs();
            if !sliding {
                continue;
            }
            seen += 1;
            let jn = imp.dv_i.dot(c.n).abs();
            let jt = (imp.dv_i - imp.dv_i.dot(c.n) * c.n).length();
            assert!((jt - mu * jn).abs() <= 1e-14 * jn, "|J_t| = μ|J_n|");
        }
        assert!(seen > 100, "the sliding branch must be exercised ({seen})");
    }

    #[test]
    fn rolling_branch_uses_beta0() {
        // No spin, purely normal impact with a tiny tangential part: rolling branch.
        let n = DVec3::X;
        let vi = DVec3::new(1.0, 1e-3, 0.0);
        let imp = walton_pair(
            n,
            (vi, DVec3::ZERO),
            (DVec3::ZERO, DVec3::ZERO),
            1.0,
            0.6,
            Tangential::Coulomb {
                mu: 0.5,
                beta0: 0.35,
            },
        );
        let g1 = vi + imp.dv_i - (-imp.dv_i) + 0.5 * (2.0 * imp.dw).cross(n);
        assert!((g1.y + 0.35 * 1e-3).abs() < 1e-16);
    }

    #[test]
    fn wall_operator_reflects_and_obeys_coulomb() {
        let n = DVec3::new(0.0, 0.0, -1.0);
        let v = DVec3::new(5.0, 0.0, -1.0);
        let (dv, dw) = walton_wall(
            n,
            v,
            DVec3::ZERO,
            DVec3::ZERO,
            1.0,
            1.0,
            Tangential::Coulomb {
                mu: 0.5,
                beta0: 0.35,
            },
        );
        let v1 = v + dv;
        assert!((v1.z - 1.0).abs() < 1e-15, "elastic normal reflection");
        // Sliding (1.35·|g_t| = 6.75 > 3.5·0.5·2·1): |J_t| = μ|J_n| = 0.5·2.
        assert!((dv.x + 1.0).abs() < 1e-15);
        assert!(dw.length() > 0.0);
    }
}
