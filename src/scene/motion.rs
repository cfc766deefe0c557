//! Wall kinematics. The pan (Eqs. 1–6): centre orbit `c(t) = A_c(cos ωt, sin ωt, 0)`,
//! normal `n(t) = (sin γ cos(ωt−α), sin γ sin(ωt−α), cos γ)`, both counter-clockwise;
//! the bottom is the plane through `c(t)` with normal `n(t)`, the side wall a vertical
//! cylinder of radius R about `c(t)`, the optional lid the plane parallel to the bottom at
//! distance H. The vibrated plate: horizontal, at height `A sin(ωt + φ)`.

use glam::DVec3;

use crate::predict::motion::{MotionBounds, WallMotion};
use crate::predict::trig::sin_cos;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanMotion {
    pub orbit: f64,
    pub tilt: f64,
    pub omega: f64,
    pub alpha: f64,
    /// sin γ, cos γ, tan γ, sin α, cos α: the root search evaluates the pose thousands
    /// of times per second, one `sin_cos` each.
    trig: [f64; 5],
}

impl PanMotion {
    pub fn new(orbit: f64, tilt: f64, omega: f64, alpha: f64) -> Self {
        let (sg, cg) = tilt.sin_cos();
        let (sa, ca) = alpha.sin_cos();
        PanMotion {
            orbit,
            tilt,
            omega,
            alpha,
            trig: [sg, cg, tilt.tan(), sa, ca],
        }
    }

    pub fn cos_tilt(&self) -> f64 {
        self.trig[1]
    }

    pub fn tan_tilt(&self) -> f64 {
        self.trig[2]
    }

    /// Velocity of the pan at lab point `r` (a point fixed in the pan frame there). The pan
    /// frame translates with `c(t)` without turning (Eqs. 3–5): horizontally every point
    /// moves with `c'`; vertically `z = −(x_p n_x + y_p n_y)/n_z` for fixed `(x_p, y_p)`, so
    /// `ż = −(x_p ṅ_x + y_p ṅ_y)/n_z`, i.e. `r ω tan γ sin(ωt − α − θ)` (the paper's form).
    pub fn velocity_at(&self, r: DVec3, t: f64) -> DVec3 {
        let ((n, dn), (c, dc)) = self.pose(t);
        let (xp, yp) = (r.x - c.x, r.y - c.y);
        DVec3::new(dc.x, dc.y, -(xp * dn.x + yp * dn.y) / n.z)
    }
}

impl WallMotion for PanMotion {
    #[inline]
    fn normal(&self, t: f64) -> (DVec3, DVec3) {
        self.pose(t).0
    }
    #[inline]
    fn point(&self, t: f64) -> (DVec3, DVec3) {
        self.pose(t).1
    }
    /// One `sin_cos` of ωt; the precession phase ωt − α by the angle-difference formulas.
    #[inline(always)]
    fn pose(&self, t: f64) -> ((DVec3, DVec3), (DVec3, DVec3)) {
        let (s, c) = sin_cos(self.omega * t);
        let [sg, cg, _, sa, ca] = self.trig;
        let (sp, cp) = (s * ca - c * sa, c * ca + s * sa);
        let (a, w) = (self.orbit, self.omega);
        (
            (
                DVec3::new(sg * cp, sg * sp, cg),
                DVec3::new(-sg * sp, sg * cp, 0.0) * w,
            ),
            (
                DVec3::new(a * c, a * s, 0.0),
                DVec3::new(-a * s, a * c, 0.0) * w,
            ),
        )
    }
    fn bounds(&self) -> MotionBounds {
        let (w, sg) = (self.omega.abs(), self.trig[0].abs());
        MotionBounds {
            n1: w * sg,
            n2: w * w * sg,
            p1: self.orbit * w,
            p2: self.orbit * w * w,
            np2: sg * self.orbit * w * w,
        }
    }
}

/// A horizontal plate oscillating vertically: height `A sin(ωt + φ)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlateMotion {
    pub amplitude: f64,
    pub omega: f64,
    pub phase: f64,
}

impl WallMotion for PlateMotion {
    #[inline]
    fn normal(&self, _t: f64) -> (DVec3, DVec3) {
        (DVec3::Z, DVec3::ZERO)
    }
    #[inline]
    fn point(&self, t: f64) -> (DVec3, DVec3) {
        let (s, c) = sin_cos(self.omega * t + self.phase);
        (
            DVec3::new(0.0, 0.0, self.amplitude * s),
            DVec3::new(0.0, 0.0, self.amplitude * self.omega * c),
        )
    }
    fn bounds(&self) -> MotionBounds {
        let w = self.omega.abs();
        MotionBounds {
            n1: 0.0,
            n2: 0.0,
            p1: self.amplitude * w,
            p2: self.amplitude * w * w,
            np2: self.amplitude * w * w,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pan() -> PanMotion {
        PanMotion::new(0.5, 0.2, 7.0, 2.5)
    }

    #[test]
    fn bottom_points_stay_on_the_bottom() {
        // A point fixed in the pan frame, moved with velocity_at, stays on the plane.
        let m = pan();
        let t = 0.3;
        let (c, _) = m.point(t);
        let (n, _) = m.normal(t);
        // A point on the plane: x_p = (1.2, −0.7), z from the plane equation.
        let (xp, yp) = (1.2, -0.7);
        let r = DVec3::new(c.x + xp, c.y + yp, -(xp * n.x + yp * n.y) / n.z);
        let v = m.velocity_at(r, t);
        let dt = 1e-6;
        let (c2, _) = m.point(t + dt);
        let (n2, _) = m.normal(t + dt);
        let r2 = DVec3::new(c2.x + xp, c2.y + yp, -(xp * n2.x + yp * n2.y) / n2.z);
        assert!(
            ((r2 - r) / dt - v).length() < 1e-4,
            "{} vs {v}",
            (r2 - r) / dt
        );
        assert!(n.dot(r - c).abs() < 1e-15);
    }

    #[test]
    fn paper_form_of_the_vertical_velocity() {
        // ż = r ω tan γ sin(ωt − α − θ) at pan-frame polar (r, θ).
        let m = pan();
        let (t, rr, th) = (0.77, 1.3, 0.4f64);
        let (c, _) = m.point(t);
        let (n, _) = m.normal(t);
        let (xp, yp) = (rr * th.cos(), rr * th.sin());
        let r = DVec3::new(c.x + xp, c.y + yp, -(xp * n.x + yp * n.y) / n.z);
        let vz = m.velocity_at(r, t).z;
        let paper = rr * m.omega * m.tilt.tan() * (m.omega * t - m.alpha - th).sin();
        assert!((vz - paper).abs() < 1e-12);
    }

    #[test]
    fn derivative_bounds_hold() {
        let m = pan();
        let b = m.bounds();
        let h = 1e-5;
        for k in 0..100 {
            let t = k as f64 * 0.013;
            let (_, dn) = m.normal(t);
            let (_, dn2) = m.normal(t + h);
            assert!(dn.length() <= b.n1 * (1.0 + 1e-12));
            assert!(((dn2 - dn) / h).length() <= b.n2 * (1.0 + 1e-3));
            let (_, dp) = m.point(t);
            assert!(dp.length() <= b.p1 * (1.0 + 1e-12));
            let (n, _) = m.normal(t);
            let (_, dp2) = m.point(t + h);
            let acc = (dp2 - dp) / h;
            assert!(acc.length() <= b.p2 * (1.0 + 1e-3));
            assert!(n.dot(acc).abs() <= b.np2 * (1.0 + 1e-3));
        }
    }
}
