//! The paper's one-parameter rough bottom: in the bottom's frame the relative incident
//! velocity `u` is reflected and scaled, `v_rel' = e(|u|)[u − 2(u·n)n]`, with `e` of Eq. 7
//! evaluated at `|u|` (ε = 0.8); spin is unchanged. The scaling of all three components
//! is what entrains particles to the moving bottom.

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
) -> Option<DVec3> {
    let u = v - u_wall;
    let un = u.dot(n);
    if un >= 0.0 {
        return None;
    }
    let e = law.e(u.length());
    Some(u_wall + e * (u - 2.0 * un * n))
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
        let out = bottom_bounce(v, wall, n, &Constant(0.8)).unwrap();
        let u = v - wall;
        let expect = wall + 0.8 * DVec3::new(u.x, u.y, -u.z);
        assert!((out - expect).length() < 1e-15);
        // Receding: nothing happens.
        assert!(bottom_bounce(DVec3::new(0.0, 0.0, 1.0), DVec3::ZERO, n, &Constant(0.8)).is_none());
    }
}
