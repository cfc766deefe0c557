//! Sphere inside a vertical cylinder of radius `a` (wall radius minus the sphere radius)
//! whose axis passes through the moving point `p(t)` (the pan's side wall).
//!
//! `G(τ) = a² − |d(τ)|²`, `d` the horizontal offset of the centre from the axis, is positive
//! inside. With `d' = v_h − p'_h` and `d'' = −p''_h` (gravity is vertical),
//! `|G''| = 2|d'² + d·d''| ≤ 2((|v_h| + p1)² + ρ p2)`, `ρ = |d(0)| + (|v_h| + p1) T`, so the
//! earliest contact is certain. The tolerance is given as a distance; near contact
//! `G ≈ 2a·gap`, so the search uses `2a·tol` on `G`.

use glam::DVec3;

use super::motion::{Anchored, WallMotion};
use super::root::{RootSearch, earliest_root_windowed};

#[inline]
pub fn cylinder_gap(m: &impl WallMotion, r: DVec3, v: DVec3, t: f64, a: f64) -> (f64, f64) {
    let (p, dp) = m.point(t);
    let d = (r - p).truncate();
    let dd = (v - dp).truncate();
    (a * a - d.length_squared(), -2.0 * d.dot(dd))
}

#[allow(clippy::too_many_arguments)]
pub fn sphere_cylinder_time(
    m: &impl WallMotion,
    r: DVec3,
    v: DVec3,
    t0: f64,
    a: f64,
    horizon: f64,
    window: f64,
    tol: f64,
) -> RootSearch {
    let span = horizon.min(window);
    // The first evaluation is at `t0 + 0.0`, which is `t0` but at `t0 = −0`.
    let m = &Anchored::at(m, t0 + 0.0);
    let b = m.bounds();
    let vh = v.truncate().length();
    let (p0, _) = m.point(t0);
    let rho = (r - p0).truncate().length() + (vh + b.p1) * span;
    let m2 = 2.0 * ((vh + b.p1).powi(2) + rho * b.p2);
    // Horizontal motion is straight: gravity does not enter.
    let at = |tau: f64| cylinder_gap(m, r + v * tau, v, t0 + tau, a);
    earliest_root_windowed(at, m2, horizon, window, 2.0 * a * tol, t0)
}
