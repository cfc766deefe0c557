//! Certain earliest root of a smooth function with a bounded second derivative
//! (the derivative-bound bracketing of Frenkel and of Bannerman's DynamO, in its simplest
//! safe-stepping form).
//!
//! Given `F(0) > 0` and `|F''| ≤ M` on `[0, T]`, Taylor's theorem gives
//! `F(t + δ) ≥ F(t) + F'(t) δ − M δ²/2`, so `F` has no root in `[t, t + δ*)` with
//! `δ* = (F' + √(F'² + 2MF))/M` (the positive root of the bound; written
//! `2F/(√(F'² + 2MF) − F')` for `F' < 0`, which has no cancellation). Stepping by `δ*`
//! therefore never passes a root, grazing ones included: a root is *never missed*, because
//! every point skipped is proven root-free. The steps approach a crossing root
//! quadratically (Newton-like once `MF ≪ F'²`) and pass a grazing minimum in about
//! `√(2F/M)`-sized steps.
//!
//! The only step not taken from the bound is the *floor*: an ulp of the larger of the
//! absolute time `clock + t` at which `F` is posed and the search span, `ε·max(|clock +
//! t|, T)`. A step below an ulp of the clock cannot change the time `F` sees (the search
//! would stand still), and at an exact tangency (`F = F' = 0`) the bound allows no step
//! at all. Passing a root by one ulp of the time is round-off of the function itself, so
//! the floor keeps the bound below. The span's ulp stands in near `clock = 0`, where an ulp
//! of the clock is subnormal and the steps out of a tangency, which grow geometrically
//! (by `1 + √2` on `F = Ms²/2`), would take some 800 iterations instead of about 40. (The
//! floor used to be `1e-15·(1 + t)`, an absolute time: with `tol/|F'|` smaller than that,
//! at `engine.root_tolerance = 1e-15`, it stepped up to 1e-15 s past the contact.)
//!
//! Error bound: `Root(t)` has `−δ ≤ F(t) ≤ tol` and no root in `[0, t)`, where `δ` is
//! the round-off of evaluating `F` itself: a few ulps of the coordinates it subtracts
//! (~1e-17 m in the pan) plus `|F'|` times an ulp of the absolute time at which the wall
//! is posed (1.8e-15 s at t = 10 s: ~1e-15 m, 1e-13 σ, in the pan). The contact is
//! reported at most `tol` (in `F`'s units) before it happens, and after it by no more
//! than that round-off: the last step is proven root-free in exact arithmetic, or is the
//! floor. In time: at most `tol/|F'|` early, at most the floor (an ulp of the clock or of
//! the span) plus `δ/|F'|` late, over the whole allowed range of `engine.root_tolerance` (1e-15 to 1e-3 σ).
//! `tests/suite/kernels_proptest.rs` checks exactly this bound, at both ends of that range in
//! SI and in unit scales; it found all three parts. A point with `F ≤ tol` that is not
//! approaching (`F' ≥ 0`) is stepped over, not reported.

/// What the search found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RootSearch {
    /// Contact at this offset (`F ≤ tol`, approaching).
    Root { t: f64, iterations: u32 },
    /// No contact before the horizon.
    None { iterations: u32 },
    /// The iteration budget ran out at this offset, root-free up to it: search again
    /// from there.
    Resume { t: f64, iterations: u32 },
}

pub const MAX_ITERATIONS: u32 = 1000;

/// Earliest root in `[0, horizon]` of `f` (returning `(F, F')`) with `|F''| ≤ m2`; the
/// offsets `t` are from the absolute time `clock` (`f` poses its wall at `clock + t`).
pub fn earliest_root(
    f: impl Fn(f64) -> (f64, f64),
    m2: f64,
    horizon: f64,
    tol: f64,
    clock: f64,
) -> RootSearch {
    let m2 = m2.max(f64::MIN_POSITIVE);
    let mut t = 0.0;
    for iterations in 1..=MAX_ITERATIONS {
        let (v, d) = f(t);
        if v <= tol && d < 0.0 {
            return RootSearch::Root { t, iterations };
        }
        let v = v.max(0.0);
        let s = (d * d + 2.0 * m2 * v).sqrt();
        let mut step = if d >= 0.0 {
            (d + s) / m2
        } else {
            2.0 * v / (s - d)
        };
        // At an exact tangency (F = F' = 0) the bound allows no step, and a step below an
        // ulp of the absolute time leaves F unchanged: the floor (see above). `max` also
        // replaces a NaN step (0/0 at the tangency) by the floor.
        step = step.max(f64::EPSILON * (clock + t).abs().max(horizon));
        t += step;
        if t > horizon {
            return RootSearch::None { iterations };
        }
    }
    RootSearch::Resume {
        t,
        iterations: MAX_ITERATIONS,
    }
}

/// [`earliest_root`] over `[0, min(horizon, window)]`; when the window is the shorter,
/// "no root" only means "none yet": the search resumes from the window's end.
pub fn earliest_root_windowed(
    f: impl Fn(f64) -> (f64, f64),
    m2: f64,
    horizon: f64,
    window: f64,
    tol: f64,
    clock: f64,
) -> RootSearch {
    let span = horizon.min(window);
    match earliest_root(f, m2, span, tol, clock) {
        RootSearch::None { iterations } if span < horizon => RootSearch::Resume {
            t: span,
            iterations,
        },
        r => r,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_a_crossing_root_to_tolerance() {
        // F = 1 − t², root at 1.
        match earliest_root(|t| (1.0 - t * t, -2.0 * t), 2.0, 10.0, 1e-14, 0.0) {
            RootSearch::Root { t, iterations } => {
                assert!(t <= 1.0 && 1.0 - t < 1e-13, "t = {t}");
                assert!(iterations < 60, "{iterations}");
            }
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn never_misses_the_earlier_of_two_roots_even_when_grazing() {
        // F = (t − 1)² − 1e-12 dips just below zero around t = 1: two roots 1 ± 1e-6,
        // a near-graze that a coarse scan would step over.
        let f = |t: f64| ((t - 1.0).powi(2) - 1e-12, 2.0 * (t - 1.0));
        match earliest_root(f, 2.0, 10.0, 1e-16, 0.0) {
            RootSearch::Root { t, .. } => assert!((t - (1.0 - 1e-6)).abs() < 1e-9, "t = {t}"),
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn a_slow_approach_below_the_old_floor_is_not_reported_late() {
        // F = x0 − c·t in SI-like units at the low end of the tolerance range: the last
        // bound steps near the root are ~1e-17 s, below the old floor 1e-15·(1 + t), which
        // stepped past the root by up to 1e-15 s (issue 15). Not late by more than two
        // floors (ulps of the clock or the span, 1e-16 s here), not early by more than tol/c.
        for k in 0..200 {
            let x0 = 1e-3 * (1.0 + k as f64 * 0.37);
            let (c, tol, clock) = (0.01 + 1e-3 * k as f64, 1e-17, 0.05);
            let f = |t: f64| (x0 - c * t, -c);
            let root = x0 / c;
            let horizon = 0.5;
            let RootSearch::Root { t, .. } = earliest_root(f, 1e-6, horizon, tol, clock) else {
                panic!("no root")
            };
            let ulp = f64::EPSILON * (clock + root).max(horizon);
            assert!(t <= root + 2.0 * ulp, "late by {:e} s", t - root);
            assert!(root - t <= tol / c + 2.0 * ulp, "early by {:e} s", root - t);
        }
    }

    #[test]
    fn an_exact_tangency_is_passed_in_few_steps() {
        // F = (t − 1)², F = F' = 0 at t = 1: no crossing, stepped over by the floor.
        let f = |t: f64| ((t - 1.0).powi(2), 2.0 * (t - 1.0));
        match earliest_root(f, 2.0, 3.0, 0.0, 1.0) {
            RootSearch::None { iterations } => assert!(iterations < 200, "{iterations}"),
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn a_tangency_at_the_start_of_a_run_is_passed_in_few_steps() {
        // F = t² from clock 0 (a sphere placed touching a wall, moving along it, at t = 0):
        // an ulp of the clock is subnormal there; the span's floor keeps the way out short.
        match earliest_root(|t: f64| (t * t, 2.0 * t), 2.0, 0.01, 0.0, 0.0) {
            RootSearch::None { iterations } => assert!(iterations < 100, "{iterations}"),
            r => panic!("{r:?}"),
        }
    }

    #[test]
    fn passes_a_minimum_that_stays_above_zero() {
        // Minimum 1e-9 at t = 1: no root before the horizon.
        let f = |t: f64| ((t - 1.0).powi(2) + 1e-9, 2.0 * (t - 1.0));
        assert!(matches!(
            earliest_root(f, 2.0, 2.0, 1e-14, 0.0),
            RootSearch::None { .. }
        ));
    }

    #[test]
    fn oscillating_function_first_root() {
        // F = 1.5 + sin(5t) − 0.2 t: first root where the oscillation first dips below 0.
        let f = |t: f64| (1.5 + (5.0 * t).sin() - 0.2 * t, 5.0 * (5.0 * t).cos() - 0.2);
        let r = earliest_root(f, 25.0, 100.0, 1e-13, 0.0);
        let RootSearch::Root { t, .. } = r else {
            panic!("{r:?}")
        };
        // Dense scan: F stays positive before t.
        for k in 0..200_000 {
            let s = t * k as f64 / 200_000.0;
            assert!(f(s).0 > 0.0, "root missed at {s}");
        }
        assert!(f(t).0 <= 1e-13 && f(t).0 >= 0.0);
    }
}
