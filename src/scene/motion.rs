//! Wall kinematics. The pan (Eqs. 1–6): centre orbit `c(t) = A_c(cos ωt, sin ωt, 0)`,
//! normal `n(t) = (sin γ cos(ωt−α), sin γ sin(ωt−α), cos γ)`, both counter-clockwise;
//! the bottom is the plane through `c(t)` with normal `n(t)`, the side wall a vertical
//! cylinder of radius R about `c(t)`, the optional lid the plane parallel to the bottom at
//! distance H. With a beat ([`Beat`], the paper's "weak pattern of beats"), A_c and γ
//! are scaled by `1 + ε sin Ωt` and the phase ωt becomes `ωt + δ(1 − cos Ωt)`. The
//! vibrated plate: horizontal, at height `A sin(ωt + φ)`.

use glam::DVec3;

use crate::predict::motion::{MotionBounds, WallMotion};
use crate::predict::trig::sin_cos;

/// Velocity of the pan `m` at lab point `r` (a point fixed in the pan frame there). The
/// pan frame translates with `c(t)` without turning (Eqs. 3–5): horizontally every point
/// moves with `c'`; vertically, from `n·(r − c) = 0` at fixed `(x_p, y_p)`,
/// `ż = −(x_p ṅ_x + y_p ṅ_y + z_p ṅ_z)/n_z`, i.e. `r ω tan γ sin(ωt − α − θ)` (the
/// paper's form) when γ is constant (ṅ_z = 0; a beat changes it).
#[inline]
pub fn velocity_at(m: &impl WallMotion, r: DVec3, t: f64) -> DVec3 {
    let ((n, dn), (c, dc)) = m.pose(t);
    let (xp, yp, zp) = (r.x - c.x, r.y - c.y, r.z - c.z);
    DVec3::new(dc.x, dc.y, -(xp * dn.x + yp * dn.y + zp * dn.z) / n.z)
}

/// A slow modulation of the pan's motion at angular frequency `omega` (Ω = 2π f_beat):
/// amplitudes (A_c and γ) scaled by `1 + depth·sin Ωt`, the phase advanced by
/// `phase·(1 − cos Ωt)`. Two tones f and f + f_beat of relative amplitude ε give, to first
/// order in ε, `depth = phase = ε` (up to a constant phase). At t = 0 the pose is the
/// pure motion's, so a pour at rest meets the same pan.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Beat {
    pub omega: f64,
    pub depth: f64,
    pub phase: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanMotion {
    pub orbit: f64,
    pub tilt: f64,
    pub omega: f64,
    pub alpha: f64,
    pub beat: Option<Beat>,
    /// sin γ, cos γ, tan γ, sin α, cos α: the root search evaluates the pose thousands
    /// of times per second, one `sin_cos` each.
    trig: [f64; 5],
    /// cos and tan of the largest tilt, and the largest orbit, over the whole motion.
    extreme: [f64; 3],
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
            beat: None,
            trig: [sg, cg, tilt.tan(), sa, ca],
            extreme: [cg, tilt.tan(), orbit],
        }
    }

    /// The same motion with a beat (none when both depths are 0).
    pub fn with_beat(self, beat: Beat) -> Self {
        if beat.depth == 0.0 && beat.phase == 0.0 {
            return self;
        }
        let g = self.tilt.abs() * (1.0 + beat.depth);
        PanMotion {
            beat: Some(beat),
            extreme: [g.cos(), g.tan(), self.orbit.abs() * (1.0 + beat.depth)],
            ..self
        }
    }

    /// cos of the largest tilt over the motion.
    pub fn cos_tilt(&self) -> f64 {
        self.extreme[0]
    }

    /// tan of the largest tilt over the motion.
    pub fn tan_tilt(&self) -> f64 {
        self.extreme[1]
    }

    /// The largest distance of the pan's centre from the axis over the motion.
    pub fn max_orbit(&self) -> f64 {
        self.extreme[2]
    }

    /// Velocity of the pan at lab point `r` (a point fixed in the pan frame there).
    pub fn velocity_at(&self, r: DVec3, t: f64) -> DVec3 {
        velocity_at(self, r, t)
    }

    /// The pose under a beat: γ(t) = γ m, A(t) = A_c m with m = 1 + ε sin Ωt, and the
    /// phase φ = ωt + δ(1 − cos Ωt); n' = γ' ∂n/∂γ + φ' ∂n/∂φ, c' = A' ĉ + A φ' ĉ⊥.
    #[inline]
    fn beating_pose(&self, t: f64, b: &Beat) -> ((DVec3, DVec3), (DVec3, DVec3)) {
        let (sb, cb) = sin_cos(b.omega * t);
        let (m, dm) = (1.0 + b.depth * sb, b.depth * b.omega * cb);
        let (phi, dphi) = (
            self.omega * t + b.phase * (1.0 - cb),
            self.omega + b.phase * b.omega * sb,
        );
        let (sg, cg) = sin_cos(self.tilt * m);
        let dg = self.tilt * dm;
        let (s, c) = sin_cos(phi);
        let [_, _, _, sa, ca] = self.trig;
        let (sp, cp) = (s * ca - c * sa, c * ca + s * sa);
        let (a, da) = (self.orbit * m, self.orbit * dm);
        (
            (
                DVec3::new(sg * cp, sg * sp, cg),
                DVec3::new(cg * cp, cg * sp, -sg) * dg + DVec3::new(-sp, cp, 0.0) * (sg * dphi),
            ),
            (
                DVec3::new(a * c, a * s, 0.0),
                DVec3::new(c, s, 0.0) * da + DVec3::new(-s, c, 0.0) * (a * dphi),
            ),
        )
    }

    /// Bounds under a beat: with |γ'| ≤ γεΩ, |γ''| ≤ γεΩ², |φ'| ≤ ω + δΩ, |φ''| ≤ δΩ² and
    /// the largest sin γ, |n''| ≤ |γ''| + sin γ|φ''| + γ'² + 2|γ'φ'| + sin γ φ'² (the
    /// second derivatives of n(γ, φ) have norms 1, cos γ and sin γ); likewise for c.
    fn beating_bounds(&self, b: &Beat) -> MotionBounds {
        let (w, wb) = (self.omega.abs(), b.omega.abs());
        let (g, a) = (self.tilt.abs(), self.orbit.abs());
        let sg = (g * (1.0 + b.depth)).sin();
        let (dg, ddg) = (g * b.depth * wb, g * b.depth * wb * wb);
        let (dphi, ddphi) = (w + b.phase * wb, b.phase * wb * wb);
        let (am, da, dda) = (a * (1.0 + b.depth), a * b.depth * wb, a * b.depth * wb * wb);
        let p2 = dda + 2.0 * da * dphi + am * ddphi + am * dphi * dphi;
        MotionBounds {
            n1: dg + sg * dphi,
            n2: ddg + sg * ddphi + dg * dg + 2.0 * dg * dphi + sg * dphi * dphi,
            p1: da + am * dphi,
            p2,
            np2: sg * p2,
        }
    }
}

impl PanMotion {
    /// One `sin_cos` of ωt; the precession phase ωt − α by the angle-difference formulas.
    #[inline(always)]
    fn pure_pose(&self, t: f64) -> ((DVec3, DVec3), (DVec3, DVec3)) {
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

    fn pure_bounds(&self) -> MotionBounds {
        let (w, sg) = (self.omega.abs(), self.trig[0].abs());
        MotionBounds {
            n1: w * sg,
            n2: w * w * sg,
            p1: self.orbit * w,
            p2: self.orbit * w * w,
            np2: sg * self.orbit * w * w,
        }
    }

    /// This motion as a type that knows whether it beats: the wall searches evaluate the
    /// pose many times per prediction, and so ask once per prediction, not at every
    /// evaluation.
    #[inline(always)]
    pub fn kind(&self) -> Kind<'_> {
        match &self.beat {
            None => Kind::Pure(Pure(self)),
            Some(b) => Kind::Beating(Beating(self, b)),
        }
    }
}

pub enum Kind<'a> {
    Pure(Pure<'a>),
    Beating(Beating<'a>),
}

/// The pan's motion without a beat.
pub struct Pure<'a>(&'a PanMotion);

/// The pan's motion with its beat.
pub struct Beating<'a>(&'a PanMotion, &'a Beat);

impl WallMotion for Pure<'_> {
    #[inline]
    fn normal(&self, t: f64) -> (DVec3, DVec3) {
        self.0.pure_pose(t).0
    }
    #[inline]
    fn point(&self, t: f64) -> (DVec3, DVec3) {
        self.0.pure_pose(t).1
    }
    #[inline(always)]
    fn pose(&self, t: f64) -> ((DVec3, DVec3), (DVec3, DVec3)) {
        self.0.pure_pose(t)
    }
    fn bounds(&self) -> MotionBounds {
        self.0.pure_bounds()
    }
}

impl WallMotion for Beating<'_> {
    #[inline]
    fn normal(&self, t: f64) -> (DVec3, DVec3) {
        self.0.beating_pose(t, self.1).0
    }
    #[inline]
    fn point(&self, t: f64) -> (DVec3, DVec3) {
        self.0.beating_pose(t, self.1).1
    }
    #[inline]
    fn pose(&self, t: f64) -> ((DVec3, DVec3), (DVec3, DVec3)) {
        self.0.beating_pose(t, self.1)
    }
    fn bounds(&self) -> MotionBounds {
        self.0.beating_bounds(self.1)
    }
}

/// Either kind, asked at each evaluation: for everything but the wall searches.
impl WallMotion for PanMotion {
    #[inline]
    fn normal(&self, t: f64) -> (DVec3, DVec3) {
        self.pose(t).0
    }
    #[inline]
    fn point(&self, t: f64) -> (DVec3, DVec3) {
        self.pose(t).1
    }
    #[inline]
    fn pose(&self, t: f64) -> ((DVec3, DVec3), (DVec3, DVec3)) {
        match self.kind() {
            Kind::Pure(m) => m.pose(t),
            Kind::Beating(m) => m.pose(t),
        }
    }
    fn bounds(&self) -> MotionBounds {
        match self.kind() {
            Kind::Pure(m) => m.bounds(),
            Kind::Beating(m) => m.bounds(),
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

    /// A strong beat, so that every term of its derivatives matters.
    fn beating() -> PanMotion {
        pan().with_beat(Beat {
            omega: 1.3,
            depth: 0.3,
            phase: 0.4,
        })
    }

    #[test]
    fn a_beat_starts_at_the_pure_pose_and_modulates_the_amplitudes() {
        let (p, b) = (pan(), beating());
        assert_eq!(b.pose(0.0).0.0, p.pose(0.0).0.0);
        assert_eq!(b.pose(0.0).1.0, p.pose(0.0).1.0);
        // A quarter beat on: sin Ωt = 1, so A_c and γ are 1.3 times larger.
        let t = 0.25 * std::f64::consts::TAU / 1.3;
        let (n, _) = b.normal(t);
        let (c, _) = b.point(t);
        assert!((c.truncate().length() - 0.5 * 1.3).abs() < 1e-15);
        assert!((n.z.acos() - 0.2 * 1.3).abs() < 1e-12);
        assert!((b.tan_tilt() - (0.2f64 * 1.3).tan()).abs() < 1e-15);
        assert_eq!(b.max_orbit(), 0.5 * 1.3);
        // No depth, no beat: the pure motion bit for bit.
        let none = pan().with_beat(Beat {
            omega: 1.3,
            depth: 0.0,
            phase: 0.0,
        });
        assert_eq!(none, pan());
    }

    #[test]
    fn a_beats_derivatives_are_those_of_its_pose() {
        let m = beating();
        let h = 1e-6;
        for k in 0..50 {
            let t = k as f64 * 0.137;
            let ((n0, dn), (p0, dp)) = m.pose(t);
            let ((n1, _), (p1, _)) = m.pose(t + h);
            let ((nm, _), (pm, _)) = m.pose(t - h);
            assert!(((n1 - nm) / (2.0 * h) - dn).length() < 1e-7, "{t}");
            assert!(((p1 - pm) / (2.0 * h) - dp).length() < 1e-7, "{t}");
            assert!((n0.length() - 1.0).abs() < 1e-15);
            assert_eq!(p0.z, 0.0);
        }
    }

    #[test]
    fn bottom_points_stay_on_the_bottom() {
        // A point fixed in the pan frame, moved with velocity_at, stays on the plane.
        for m in [pan(), beating()] {
            bottom_point_stays(m);
        }
    }

    fn bottom_point_stays(m: PanMotion) {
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
        for m in [pan(), beating()] {
            bounds_hold(m);
        }
    }

    fn bounds_hold(m: PanMotion) {
        let b = m.bounds();
        let h = 1e-5;
        for k in 0..2000 {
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
