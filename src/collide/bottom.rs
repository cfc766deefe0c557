//! The paper's one-parameter rough bottom: in the bottom's frame the relative incident
//! velocity `u` is reflected and scaled, `v_rel' = e(|u|)[u − 2(u·n)n]`, with `e` of Eq. 7
//! evaluated at `|u|` (ε = 0.8); spin is unchanged. The scaling of all three components
//! is what entrains particles to the moving bottom.
//!
//! Because `e` is taken at the full speed `|u|`, a sphere sliding along the moving bottom
//! loses normal speed geometrically and would collapse onto it (infinitely many bounces
//! in finite time). The TC model of Luding & McNamara (1998), in its floor form, removes
//! that: bounces whose normal speed is below `elastic_below = g t_c/2` (flights shorter
//! than `t_c`) reflect the normal component elastically; the tangential part is still
//! scaled by `e`, so entrainment is kept.

use glam::DVec3;

use super::restitution::NormalRestitution;

/// New velocity of a sphere hitting a surface with unit normal `n` (pointing into the
/// container) that moves with `u_wall` at the contact point. Returns `None` when the
/// sphere is not approaching (nothing to resolve).
#[inline]
pub fn bottom_bounce(
    v: DVec3,
    u_wall: DVec3,
    n: DVec3,
    law: &impl NormalRestitution,
    elastic_below: f64,
) -> Option<DVec3> {
    let un = (v - u_wall).dot(n);
    if un >= 0.0 {
        return None;
    }
    Some(bottom_bounce_at(v, u_wall, n, un, law, elastic_below))
}

/// The same law with the normal relative speed `un < 0` given by the caller: a moving
/// wall decides "approaching" with its root function's derivative, and the law must use
/// that very number, or a grazing contact could be a root for one and not for the other.
#[inline]
pub fn bottom_bounce_at(
    v: DVec3,
    u_wall: DVec3,
    n: DVec3,
    un: f64,
    law: &impl NormalRestitution,
    elastic_below: f64,
) -> DVec3 {
    let u = v - u_wall;
    let ut = u - u.dot(n) * n;
    let e = law.e((ut.length_squared() + un * un).sqrt());
    let e_normal = if -un < elastic_below { 1.0 } else { e };
    u_wall + e * ut - e_normal * un * n
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collide::restitution::Constant;

    #[test]
    fn reflects_and_scales_in_the_wall_frame() {
        let n = DVec3::Z;
        let wall = DVec3::new(0.3, 0.0, 0.1);
        let v = DVec3::new(1.0, 0.5, -2.0);
        let out = bottom_bounce(v, wall, n, &Constant(0.8), 0.0).unwrap();
        let u = v - wall;
        let expect = wall + 0.8 * DVec3::new(u.x, u.y, -u.z);
        assert!((out - expect).length() < 1e-15);
        // Receding: nothing happens.
        assert!(
            bottom_bounce(
                DVec3::new(0.0, 0.0, 1.0),
                DVec3::ZERO,
                n,
                &Constant(0.8),
                0.0
            )
            .is_none()
        );
        // A slow normal impact under the TC speed is elastic in the normal direction.
        let slow = bottom_bounce(
            DVec3::new(1.0, 0.0, -1e-5),
            DVec3::ZERO,
            n,
            &Constant(0.8),
            1e-4,
        )
        .unwrap();
        assert!((slow - DVec3::new(0.8, 0.0, 1e-5)).length() < 1e-15);
    }
}
