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

/// `((n, n'), (p, p'))`, as [`WallMotion::pose`] gives it.
type Pose = ((DVec3, DVec3), (DVec3, DVec3));

/// A motion whose pose at one time, the start of a wall search, is computed once: the
/// search reads it for its derivative bound's reference point and again for its first
/// evaluation, and the pan's pose costs a `sin_cos` and a dozen products. Any other time
/// goes to the motion itself, so every value is the motion's own, bit for bit.
pub struct Anchored<'a, M> {
    motion: &'a M,
    t0: u64,
    pose: Pose,
}

impl<'a, M: WallMotion> Anchored<'a, M> {
    /// `motion` with its pose at `t0` kept. Matched by bits, so `−0` and `+0` are two
    /// times.
    #[inline(always)]
    pub fn at(motion: &'a M, t0: f64) -> Self {
        Anchored {
            motion,
            t0: t0.to_bits(),
            pose: motion.pose(t0),
        }
    }

    /// The kept pose, if `t` is its time.
    #[inline(always)]
    fn kept(&self, t: f64) -> Option<&Pose> {
        (t.to_bits() == self.t0).then_some(&self.pose)
    }
}

impl<M: WallMotion> WallMotion for Anchored<'_, M> {
    #[inline(always)]
    fn normal(&self, t: f64) -> (DVec3, DVec3) {
        self.kept(t).map_or_else(|| self.motion.normal(t), |p| p.0)
    }
    #[inline(always)]
    fn point(&self, t: f64) -> (DVec3, DVec3) {
        self.kept(t).map_or_else(|| self.motion.point(t), |p| p.1)
    }
    fn bounds(&self) -> MotionBounds {
        self.motion.bounds()
    }
    #[inline(always)]
    fn pose(&self, t: f64) -> Pose {
        self.kept(t).map_or_else(|| self.motion.pose(t), |p| *p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A motion that tells `−0` from `+0` (`1/t`) and changes at every time.
    struct Signed;

    impl WallMotion for Signed {
        fn normal(&self, t: f64) -> (DVec3, DVec3) {
            let (s, c) = t.sin_cos();
            (DVec3::new(s, c, 0.0), DVec3::new(c, -s, 0.0))
        }
        fn point(&self, t: f64) -> (DVec3, DVec3) {
            (
                DVec3::new(t, 1.0 / t, 0.0),
                DVec3::new(1.0, -1.0 / (t * t), 0.0),
            )
        }
        fn bounds(&self) -> MotionBounds {
            MotionBounds {
                n1: 1.0,
                n2: 1.0,
                p1: 1.0,
                p2: 1.0,
                np2: 1.0,
            }
        }
    }

    fn bits(pose: ((DVec3, DVec3), (DVec3, DVec3))) -> [u64; 12] {
        let ((n, dn), (p, dp)) = pose;
        let mut out = [0; 12];
        for (k, v) in [n, dn, p, dp].iter().enumerate() {
            for (l, x) in v.to_array().iter().enumerate() {
                out[3 * k + l] = x.to_bits();
            }
        }
        out
    }

    #[test]
    fn an_anchored_motion_is_the_motion_at_every_time() {
        for t0 in [0.0, -0.0, 1.5, -2.25e-300, 7.0e8] {
            let anchored = Anchored::at(&Signed, t0);
            for t in [t0, -t0, t0.next_up(), t0.next_down(), 0.0, -0.0, 3.0] {
                assert_eq!(
                    bits(anchored.pose(t)),
                    bits(Signed.pose(t)),
                    "t0 {t0:e}, t {t:e}"
                );
                let split = (anchored.normal(t), anchored.point(t));
                assert_eq!(bits(split), bits(Signed.pose(t)), "t0 {t0:e}, t {t:e}");
            }
        }
    }
}
