//! Sphere against a moving, tilting plane (the pan bottom, a lid, a vibrated plate).
//!
//! The centre `r(τ) = r + v τ − g τ²/2 ẑ` is at signed distance `n·(r − p) − h` from the
//! contact plane; with `side = +1` (above the plane: bottom, plate) or `−1` (below it:
//! lid), `F(τ) = side·(n(t+τ)·(r(τ) − p(t+τ)) − h)` is positive inside. Its second
//! derivative `n''·(r−p) + 2n'·(r'−p') + n·(r''−p'')` is bounded on `[0, T]` by
//! `n2 ρ + 2 n1 (|v| + gT + p1) + g + np2`, with `ρ = |r − p| + (|v| + p1) T + gT²/2`,
//! so `predict::root` finds the earliest contact with certainty (error bound there:
//! reported at most `tol` in distance before contact, and after it by no more than the
//! round-off of the distance: a few ulps of the coordinates plus the wall's speed times an
//! ulp of the absolute time).

use glam::DVec3;

use super::motion::{Anchored, WallMotion};
use super::root::{RootSearch, earliest_root_windowed};

/// Signed distance function of the sphere centre and its time derivative.
#[inline(always)]
pub fn plane_gap(m: &impl WallMotion, r: DVec3, v: DVec3, t: f64, side: f64, h: f64) -> (f64, f64) {
    let ((n, dn), (p, dp)) = m.pose(t);
    let d = r - p;
    (side * (n.dot(d) - h), side * (dn.dot(d) + n.dot(v - dp)))
}

/// Earliest contact offset within `min(horizon, window)` from absolute time `t0`; beyond
/// `window` (when shorter than the horizon) the search resumes later.
#[allow(clippy::too_many_arguments)]
pub fn sphere_plane_time(
    m: &impl WallMotion,
    r: DVec3,
    v: DVec3,
    g: f64,
    t0: f64,
    side: f64,
    h: f64,
    horizon: f64,
    window: f64,
    tol: f64,
) -> RootSearch {
    let span = horizon.min(window);
    // The first evaluation is at `t0 + 0.0`, which is `t0` but at `t0 = −0`.
    let m = &Anchored::at(m, t0 + 0.0);
    let b = m.bounds();
    let speed = v.length();
    let (p0, _) = m.point(t0);
    let rho = (r - p0).length() + (speed + b.p1) * span + 0.5 * g * span * span;
    let m2 = b.n2 * rho + 2.0 * b.n1 * (speed + g * span + b.p1) + g + b.np2;
    let at = |tau: f64| {
        let rt = DVec3::new(
            r.x + v.x * tau,
            r.y + v.y * tau,
            r.z + (v.z - 0.5 * g * tau) * tau,
        );
        let vt = DVec3::new(v.x, v.y, v.z - g * tau);
        plane_gap(m, rt, vt, t0 + tau, side, h)
    };
    earliest_root_windowed(at, m2, horizon, window, tol, t0)
}
