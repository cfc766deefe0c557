//! Property tests of the prediction kernels (issue 6): for random inputs, a predicted
//! time gives contact within the kernel's stated bound, and no earlier contact exists
//! (dense sampling plus local refinement of every sampled minimum). The config loader's
//! fuzz target is in tests/config_input.rs.

use glam::DVec3;
use proptest::prelude::*;

use panflow::predict::motion::WallMotion;
use panflow::predict::root::RootSearch;
use panflow::predict::sphere_cylinder::{cylinder_gap, sphere_cylinder_time};
use panflow::predict::sphere_plane::{plane_gap, sphere_plane_time};
use panflow::predict::{exit_gravity, pair_time};
use panflow::scene::motion::{Beat, PanMotion};

const G: f64 = 9.81;
const SIGMA: f64 = 0.0115;

/// Smallest value of `f` on `[0, t_end]`: 4000 samples, then a golden-section search
/// around every sampled local minimum (a grazing dip narrower than the sampling is
/// found by the refinement of its neighbourhood).
fn min_on(f: impl Fn(f64) -> f64, t_end: f64) -> f64 {
    let n = 4000;
    let ts: Vec<f64> = (0..=n).map(|k| t_end * k as f64 / n as f64).collect();
    let vs: Vec<f64> = ts.iter().map(|&t| f(t)).collect();
    let mut best = vs.iter().copied().fold(f64::INFINITY, f64::min);
    for k in 1..n {
        if vs[k] <= vs[k - 1] && vs[k] <= vs[k + 1] {
            let (mut a, mut b) = (ts[k - 1], ts[k + 1]);
            let r = 0.5 * (5f64.sqrt() - 1.0);
            for _ in 0..80 {
                let (c, d) = (b - r * (b - a), a + r * (b - a));
                if f(c) < f(d) { b = d } else { a = c }
            }
            best = best.min(f(0.5 * (a + b)));
        }
    }
    best
}

/// The gap from `x` to the next float in magnitude.
/// The pan with a beat of relative depth `depth` in amplitude and phase (none at 0).
fn beating(m: PanMotion, depth: f64, hz: f64) -> PanMotion {
    m.with_beat(Beat {
        omega: std::f64::consts::TAU * hz,
        depth,
        phase: depth,
    })
}

fn ulp(x: f64) -> f64 {
    x.abs().next_up() - x.abs()
}

/// A system of units for the tolerance-range tests: SI (the pan's σ = 11.5 mm, g =
/// 9.81 m/s²) or reduced (σ = g = 1). Lengths scale with σ, times with √(σ/g).
#[derive(Clone, Copy, Debug)]
struct Units {
    sigma: f64,
    g: f64,
}

impl Units {
    const SI: Units = Units { sigma: SIGMA, g: G };
    const REDUCED: Units = Units { sigma: 1.0, g: 1.0 };
    /// Factors from the SI pan's length, time and speed to these units.
    fn length(&self) -> f64 {
        self.sigma / SIGMA
    }
    fn time(&self) -> f64 {
        (self.sigma / self.g).sqrt() / (SIGMA / G).sqrt()
    }
    fn speed(&self) -> f64 {
        self.length() / self.time()
    }
}

/// The two ends of `engine.root_tolerance`'s allowed range, in σ.
const TOLERANCE_ENDS: [f64; 2] = [1e-15, 1e-3];

fn vec3(range: f64) -> impl Strategy<Value = DVec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    /// The not-late bound over the whole allowed range of `engine.root_tolerance` (issue
    /// 15), in SI and in reduced units, early in a run (where an ulp of the clock is far
    /// below the old absolute step floor of 1e-15 s): a bottom contact is reported with the
    /// gap at most `tol` and approaching, and *not late*: a time `L` before the report the
    /// gap was still open, with `L` the round-off of the gap itself (in time: its ulps
    /// over the approach speed) plus a few ulps of the clock and the search's step floor.
    #[test]
    fn bottom_contact_is_never_late_at_either_end_of_the_tolerance_range(
        xy in (-0.1f64..0.1, -0.1f64..0.1),
        height in 0.0f64..0.02,
        vel in vec3(1.5),
        f in 5.0f64..55.0,
        alpha in 0.0f64..std::f64::consts::TAU,
        t0 in prop_oneof![0.0f64..1e-3, 0.0f64..0.2, 0.0f64..10.0],
        end in 0usize..2,
        reduced in any::<bool>(),
    ) {
        let u = if reduced { Units::REDUCED } else { Units::SI };
        let (sigma, g) = (u.sigma, u.g);
        let t0 = t0 * u.time();
        let omega = std::f64::consts::TAU * f / u.time();
        let m = PanMotion::new(0.5 * sigma, 1.5f64.to_radians(), omega, alpha);
        let half = 0.5 * sigma;
        let tol = TOLERANCE_ENDS[end] * sigma;
        let vel = vel * u.speed();
        let ((n, _), (c, _)) = m.pose(t0);
        let (x, y) = (xy.0 * u.length(), xy.1 * u.length());
        let z_plane = c.z - (n.x * (x - c.x) + n.y * (y - c.y)) / n.z;
        let r = DVec3::new(x, y, z_plane + half / n.z + height * u.length());
        let gap = |tau: f64| {
            let rt = DVec3::new(r.x + vel.x * tau, r.y + vel.y * tau, r.z + (vel.z - 0.5 * g * tau) * tau);
            let vt = DVec3::new(vel.x, vel.y, vel.z - g * tau);
            plane_gap(&m, rt, vt, t0 + tau, 1.0, half)
        };
        prop_assume!(gap(0.0).0 > tol);
        let horizon = 0.05 * u.time();
        let window = 0.25 / (f / u.time());
        if let RootSearch::Root { t, .. } =
            sphere_plane_time(&m, r, vel, g, t0, 1.0, half, horizon, window, tol)
        {
            let (v, d) = gap(t);
            let roundoff = 8.0 * f64::EPSILON * (r.length() + sigma + d.abs() * (t0 + t));
            prop_assert!(v <= tol && d < 0.0, "gap {v:e} > tol {tol:e} or rate {d:e} ≥ 0");
            // `predict::root`'s floor is an ulp of the clock or of the search span.
            let floor = f64::EPSILON * (t0 + t).max(horizon.min(window));
            let late = roundoff / d.abs() + 4.0 * ulp(t0 + t) + floor;
            let before = gap((t - late).max(0.0)).0;
            prop_assert!(
                before > -roundoff,
                "late: the gap was {before:e} already {late:e} before the report at {t:e} \
                 (gap there {v:e}, rate {d:e})"
            );
        }
    }

    /// Pair contact: |dr + dv t| = d at the predicted t (to round-off), never closer
    /// before it; `None` only when the pair never comes within d.
    #[test]
    fn pair_time_is_the_first_contact(dir in vec3(1.0), dist in 1.0f64..3.0, dv in vec3(2.0)) {
        prop_assume!(dir.length() > 1e-3);
        let d = 1.0;
        let dr = dir.normalize() * dist * d;
        let gap = |t: f64| (dr + dv * t).length() - d;
        match pair_time(dr, dv, d * d) {
            Some(t) => {
                prop_assert!(t >= 0.0);
                prop_assert!(gap(t).abs() <= 1e-12 * (1.0 + dv.length() * t), "gap {} at {t}", gap(t));
                if t > 0.0 {
                    prop_assert!(min_on(gap, t * (1.0 - 1e-9)) > -1e-12, "earlier contact");
                }
            }
            None => {
                // The closest approach over all later time stays outside contact.
                let t_star = (-dr.dot(dv) / dv.length_squared().max(1e-300)).max(0.0);
                prop_assert!(gap(t_star) > -1e-12, "missed contact: {}", gap(t_star));
            }
        }
    }

    /// Leaving a box under gravity: the predicted time puts the centre on a face and
    /// the centre stays inside before it.
    #[test]
    fn gravity_cell_exit_is_the_first_face(
        frac in (0.0f64..1.0, 0.0f64..1.0, 0.0f64..1.0),
        vel in vec3(1.0),
        width in 0.5f64..2.0,
    ) {
        let (lo, hi) = (DVec3::ZERO, DVec3::splat(width));
        let pos = DVec3::new(frac.0, frac.1, frac.2) * width;
        let g = 9.81;
        let at = |t: f64| DVec3::new(pos.x + vel.x * t, pos.y + vel.y * t, pos.z + (vel.z - 0.5 * g * t) * t);
        let e = exit_gravity(pos, vel, g, lo, hi);
        prop_assert!(e.dt.is_finite() && e.dt >= 0.0);
        let p = at(e.dt);
        let axis = (e.dir / 2) as usize;
        let face = if e.dir % 2 == 1 { hi[axis] } else { lo[axis] };
        prop_assert!((p[axis] - face).abs() <= 1e-9 * width, "not on the face: {} vs {face}", p[axis]);
        // Inside before: the smallest margin to any face, sampled and refined.
        let margin = |t: f64| {
            let q = at(t);
            (q - lo).min_element().min((hi - q).min_element())
        };
        if e.dt > 0.0 {
            prop_assert!(min_on(margin, e.dt * (1.0 - 1e-9)) >= -1e-12 * width);
        }
    }

    /// Sphere against the moving, tilting pan bottom: the reported contact has the gap
    /// in [0, tol] and approaching; no contact before it; `None` only when the horizon
    /// passes without one.
    #[test]
    fn pan_bottom_contact_is_certain_and_first(
        xy in (-0.12f64..0.12, -0.12f64..0.12),
        height in 0.0f64..0.04,
        vel in vec3(0.8),
        f in 5.0f64..55.0,
        alpha in 0.0f64..std::f64::consts::TAU,
        t0 in 0.0f64..10.0,
        horizon in 0.001f64..0.1,
        beat in prop_oneof![Just(0.0), 0.0f64..0.3],
        beat_hz in 0.5f64..5.0,
    ) {
        let omega = std::f64::consts::TAU * f;
        let m = beating(PanMotion::new(0.5 * SIGMA, 1.5f64.to_radians(), omega, alpha), beat, beat_hz);
        let half = 0.5 * SIGMA;
        let tol = 1e-12 * SIGMA;
        // Start on or above the bottom's contact surface.
        let ((n, _), (c, _)) = m.pose(t0);
        let z_plane = c.z - (n.x * (xy.0 - c.x) + n.y * (xy.1 - c.y)) / n.z;
        let r = DVec3::new(xy.0, xy.1, z_plane + half / n.z + height);
        let gap = |tau: f64| {
            let rt = DVec3::new(r.x + vel.x * tau, r.y + vel.y * tau, r.z + (vel.z - 0.5 * G * tau) * tau);
            let vt = DVec3::new(vel.x, vel.y, vel.z - G * tau);
            plane_gap(&m, rt, vt, t0 + tau, 1.0, half)
        };
        prop_assume!(gap(0.0).0 > tol);
        let window = 0.25 / f;
        let found = match sphere_plane_time(&m, r, vel, G, t0, 1.0, half, horizon, window, tol) {
            RootSearch::Root { t, .. } => {
                let (v, d) = gap(t);
                // `predict::root`'s bound: at most tol early, late by no more than the
                // round-off of the gap: ulps of the coordinates, and the rate times an
                // ulp of the absolute time the wall is posed at.
                let roundoff = 8.0 * f64::EPSILON * (r.length() + SIGMA + d.abs() * (t0 + t));
                prop_assert!(v >= -roundoff && v <= tol && d < 0.0, "gap {v:e}, rate {d:e} at {t}");
                Some(t)
            }
            RootSearch::Resume { t, .. } => { prop_assert!(t > 0.0); Some(t) }
            RootSearch::None { .. } => None,
        };
        let clear_until = found.unwrap_or(horizon);
        prop_assert!(min_on(|s| gap(s).0, clear_until * (1.0 - 1e-9)) > 0.0, "earlier contact missed");
    }

    /// Sphere inside the orbiting side wall: as for the bottom.
    #[test]
    fn side_wall_contact_is_certain_and_first(
        rad in 0.0f64..0.13,
        angle in 0.0f64..std::f64::consts::TAU,
        vel in vec3(0.8),
        f in 5.0f64..55.0,
        t0 in 0.0f64..10.0,
        horizon in 0.001f64..0.1,
        beat in prop_oneof![Just(0.0), 0.0f64..0.3],
        beat_hz in 0.5f64..5.0,
    ) {
        let omega = std::f64::consts::TAU * f;
        let m = beating(PanMotion::new(0.5 * SIGMA, 1.5f64.to_radians(), omega, 2.5), beat, beat_hz);
        let a = 12.5 * SIGMA - 0.5 * SIGMA;
        let tol = 1e-12 * SIGMA;
        let (c, _) = m.point(t0);
        let r = DVec3::new(c.x + rad * angle.cos(), c.y + rad * angle.sin(), 0.01);
        let gap = |tau: f64| cylinder_gap(&m, r + vel * tau, vel, t0 + tau, a);
        prop_assume!(gap(0.0).0 > 2.0 * a * tol);
        let window = 0.25 / f;
        let found = match sphere_cylinder_time(&m, r, vel, t0, a, horizon, window, tol) {
            RootSearch::Root { t, .. } => {
                let (v, d) = gap(t);
                let roundoff = 8.0 * f64::EPSILON * (a * a + d.abs() * (t0 + t));
                prop_assert!(v >= -roundoff && v <= 2.0 * a * tol && d < 0.0, "gap {v:e}, rate {d:e}");
                Some(t)
            }
            RootSearch::Resume { t, .. } => { prop_assert!(t > 0.0); Some(t) }
            RootSearch::None { .. } => None,
        };
        let clear_until = found.unwrap_or(horizon);
        prop_assert!(min_on(|s| gap(s).0, clear_until * (1.0 - 1e-9)) > 0.0, "earlier contact missed");
    }
}
