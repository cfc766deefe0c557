//! How a moving wall moves: a unit normal `n(t)` and a reference point `p(t)`, with
//! bounds on their derivatives (all the root finders need to be certain).

use glam::DVec3;

/// Bounds `|n'| ≤ n1`, `|n''| ≤ n2`, `|p'| ≤ p1`, `|p''| ≤ p2` and `|n·p''| ≤ np2` over
/// all time. `np2` is what a plane's distance function sees of the point's acceleration:
/// for the pan it is `sin γ` of `p2` (the orbit is horizontal), which keeps the plane
/// search's derivative bound, and so its step count, down.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MotionBounds {
    pub n1: f64,
    pub n2: f64,
    pub p1: f64,
    pub p2: f64,
    pub np2: f64,
}

pub trait WallMotion {
    /// `(n, n')` at absolute time `t`.
    fn normal(&self, t: f64) -> (DVec3, DVec3);
    /// `(p, p')` at absolute time `t`.
    fn point(&self, t: f64) -> (DVec3, DVec3);
    fn bounds(&self) -> MotionBounds;
    /// `((n, n'), (p, p'))` at once, for motions that share work between the two.
    #[inline]
    fn pose(&self, t: f64) -> ((DVec3, DVec3), (DVec3, DVec3)) {
        (self.normal(t), self.point(t))
    }
}
