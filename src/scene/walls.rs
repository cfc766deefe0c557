//! The moving walls of the vibrated scenes: the pan (bottom, side wall, optional lid) and
//! the flat vibrated plate (`ball` and `plate` scenes). Both use the same root kernels
//! (`predict::sphere_plane`, `predict::sphere_cylinder`) and collision laws.

use glam::DVec3;

use super::motion::{Kind, PanMotion, PlateMotion, velocity_at};
use crate::collide::Tangential;
use crate::collide::bottom::bottom_bounce_at;
use crate::collide::restitution::{NormalRestitution, RestitutionLaw};
use crate::collide::walton::walton_wall_at;
use crate::engine::{Particle, RECHECK, WallHit, WallTally, Walls};
use crate::predict::motion::WallMotion;
use crate::predict::root::RootSearch;
use crate::predict::sphere_cylinder::{cylinder_gap, sphere_cylinder_time};
use crate::predict::sphere_plane::{plane_gap, sphere_plane_time};

pub const BOTTOM: u8 = 0;
pub const SIDE: u8 = 1;
pub const LID: u8 = 2;

/// Root-search settings shared by the wall sets.
#[derive(Clone, Copy, Debug, Default)]
pub struct Search {
    /// Distance tolerance of a contact (`engine.root_tolerance` × σ).
    pub tol: f64,
    /// Longest stretch searched at once; longer horizons resume (keeps the derivative
    /// bound tight).
    pub window: f64,
}

impl Search {
    pub fn new(tol: f64, window: f64) -> Self {
        Search { tol, window }
    }
}

/// A search's outcome as the engine takes it, counted into `tally`.
fn record(tally: &mut WallTally, r: RootSearch, wall: u8) -> Option<(f64, u8)> {
    tally.searches += 1;
    let (out, it) = match r {
        RootSearch::Root { t, iterations } => (Some((t, wall)), iterations),
        RootSearch::Resume { t, iterations } => (Some((t, RECHECK)), iterations),
        RootSearch::None { iterations } => (None, iterations),
    };
    tally.iterations += it as u64;
    out
}

fn earliest(a: Option<(f64, u8)>, b: Option<(f64, u8)>) -> Option<(f64, u8)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.0 < x.0 { y } else { x }),
        (x, None) => x,
        (None, y) => y,
    }
}

/// A flat plate oscillating vertically, under gravity; the one-parameter bottom law.
#[derive(Clone, Debug)]
pub struct PlateWalls {
    pub motion: PlateMotion,
    pub sigma: f64,
    pub g: f64,
    pub law: RestitutionLaw,
    /// Wall TC speed `g t / 2`: no bounce leaves slower (0: off).
    pub min_speed: f64,
    pub search: Search,
}

impl PlateWalls {
    /// Plate walls with a contact tolerance of `root_tolerance`·σ, searched a quarter
    /// period at a time (a free-fall time over σ for a plate at rest).
    pub fn new(
        motion: PlateMotion,
        sigma: f64,
        g: f64,
        law: RestitutionLaw,
        min_speed: f64,
        root_tolerance: f64,
    ) -> Self {
        let window = if motion.omega != 0.0 {
            0.25 * std::f64::consts::TAU / motion.omega.abs()
        } else {
            (2.0 * sigma / g).sqrt()
        };
        PlateWalls {
            motion,
            sigma,
            g,
            law,
            min_speed,
            search: Search::new(root_tolerance * sigma, window),
        }
    }
}

impl Walls for PlateWalls {
    fn predict(
        &self,
        p: &Particle,
        shell: (DVec3, DVec3),
        now: f64,
        horizon: f64,
        tally: &mut WallTally,
    ) -> Option<(f64, u8)> {
        // The plate never rises above its amplitude.
        if shell.0.z > self.motion.amplitude.abs() + 0.5 * self.sigma {
            return None;
        }
        let r = sphere_plane_time(
            &self.motion,
            p.pos,
            p.vel,
            self.g,
            now,
            1.0,
            0.5 * self.sigma,
            horizon,
            self.search.window,
            self.search.tol,
        );
        record(tally, r, BOTTOM)
    }

    fn collide(
        &self,
        p: &mut Particle,
        _spin: &mut DVec3,
        wall: u8,
        now: f64,
        _recent: bool,
    ) -> Option<WallHit> {
        if wall != BOTTOM {
            return None;
        }
        // Approach is decided by the root function's own derivative (see bottom_bounce_at).
        let (_, rate) = plane_gap(&self.motion, p.pos, p.vel, now, 1.0, 0.5 * self.sigma);
        if rate >= 0.0 {
            return None;
        }
        let (_, u) = self.motion.point(now);
        let v = bottom_bounce_at(p.vel, u, DVec3::Z, rate, &self.law, self.min_speed);
        let dv = v - p.vel;
        p.vel = v;
        Some(WallHit { wall, dv })
    }

    fn in_tc_model(&self, _wall: u8) -> bool {
        false
    }

    fn names(&self) -> &'static [&'static str] {
        &["plate"]
    }
}

/// The pan: bottom (one-parameter law), side wall and lid (Walton against a massive
/// moving wall).
#[derive(Clone, Debug)]
pub struct PanWalls {
    pub motion: PanMotion,
    pub radius: f64,
    pub sigma: f64,
    pub g: f64,
    pub bottom_law: RestitutionLaw,
    /// Wall TC speed `g t / 2` (`collisions.wall_tc_time`): no bounce off the bottom, side
    /// wall or lid leaves slower than this in the normal direction (0: off).
    pub min_speed: f64,
    pub wall_restitution: f64,
    pub wall_tangential: Tangential,
    /// `collisions.bottom_law = "walton"`: Walton's operator against the moving bottom with
    /// this tangential law (and e(v_n) of the bottom's Eq. 7), instead of the paper's
    /// one-parameter law.
    pub bottom_friction: Option<Tangential>,
    /// Lid distance above the bottom along the normal, if closed.
    pub lid: Option<f64>,
    pub search: Search,
}

impl PanWalls {
    /// Whether a centre confined to `shell` can reach each wall (the walls' extreme
    /// positions over the whole motion).
    fn reach(&self, shell: (DVec3, DVec3)) -> [bool; 3] {
        let (lo, hi) = shell;
        let tan = self.motion.tan_tilt().abs();
        let cos = self.motion.cos_tilt();
        let half = 0.5 * self.sigma;
        // Inside the pan the bottom is at most R tan γ above z = 0; a centre touches it
        // at most σ/(2 cos γ) above that.
        let bottom = lo.z <= self.radius * tan + half / cos;
        let far = DVec3::new(lo.x.abs().max(hi.x.abs()), lo.y.abs().max(hi.y.abs()), 0.0).length();
        let side = far >= self.radius - half - self.motion.max_orbit();
        let lid = self
            .lid
            .is_some_and(|h| hi.z >= (h - half) * cos - self.radius * tan - half);
        [bottom, side, lid]
    }
}

impl PanWalls {
    /// Walton's operator against a wall moving with `u` at the contact, `towards` the
    /// wall from the centre, with the root function's approach speed and the walls' TC
    /// lift (`min_speed`): the bottom under `collisions.bottom_law = "walton"`, the side
    /// wall and the lid.
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn walton(
        &self,
        p: &mut Particle,
        spin: &mut DVec3,
        towards: DVec3,
        u: DVec3,
        approach: f64,
        e: f64,
        tangential: Tangential,
    ) {
        let (dv, dw) = walton_wall_at(
            towards,
            p.vel,
            *spin,
            u,
            approach,
            self.sigma,
            e,
            tangential,
            self.min_speed,
        );
        p.vel += dv;
        *spin += dw;
    }
}

/// The wall searches and bounces over either kind of motion ([`Kind`]), chosen once per
/// call.
impl PanWalls {
    #[inline(always)]
    fn predict_with<M: WallMotion>(
        &self,
        m: &M,
        p: &Particle,
        shell: (DVec3, DVec3),
        now: f64,
        horizon: f64,
        tally: &mut WallTally,
    ) -> Option<(f64, u8)> {
        let [bottom, side, lid] = self.reach(shell);
        let (tol, window) = (self.search.tol, self.search.window);
        let half = 0.5 * self.sigma;
        let mut best = None;
        if bottom {
            let r = sphere_plane_time(
                m, p.pos, p.vel, self.g, now, 1.0, half, horizon, window, tol,
            );
            best = earliest(best, record(tally, r, BOTTOM));
        }
        let horizon = best.map_or(horizon, |b: (f64, u8)| b.0);
        if side {
            let r = sphere_cylinder_time(
                m,
                p.pos,
                p.vel,
                now,
                self.radius - half,
                horizon,
                window,
                tol,
            );
            best = earliest(best, record(tally, r, SIDE));
        }
        if let (true, Some(h)) = (lid, self.lid) {
            let horizon = best.map_or(horizon, |b: (f64, u8)| b.0);
            let r = sphere_plane_time(
                m,
                p.pos,
                p.vel,
                self.g,
                now,
                -1.0,
                h - half,
                horizon,
                window,
                tol,
            );
            best = earliest(best, record(tally, r, LID));
        }
        best
    }

    #[inline(always)]
    fn collide_with<M: WallMotion>(
        &self,
        m: &M,
        p: &mut Particle,
        spin: &mut DVec3,
        wall: u8,
        now: f64,
        recent: bool,
    ) -> Option<WallHit> {
        let half = 0.5 * self.sigma;
        let (n, _) = m.normal(now);
        let v0 = p.vel;
        // Approach is decided by each wall's root function's derivative, evaluated exactly
        // as the search evaluates it, and the law uses that normal speed: a grazing
        // contact is then a root for both or for neither (see bottom::bottom_bounce_at).
        match wall {
            BOTTOM => {
                let (_, rate) = plane_gap(m, p.pos, p.vel, now, 1.0, half);
                if rate >= 0.0 {
                    return None;
                }
                let u = velocity_at(m, p.pos - half * n, now);
                match self.bottom_friction {
                    None => {
                        p.vel =
                            bottom_bounce_at(p.vel, u, n, rate, &self.bottom_law, self.min_speed)
                    }
                    Some(tangential) => {
                        // Towards the wall is −n; the approach speed is the root function's.
                        let approach = -rate;
                        let e = self.bottom_law.e(approach);
                        self.walton(p, spin, -n, u, approach, e, tangential);
                    }
                }
            }
            SIDE | LID => {
                // Unit normal from the centre towards the wall, and the approach speed.
                let (out, approach) = if wall == SIDE {
                    let (c, _) = m.point(now);
                    let d = (p.pos - c).truncate();
                    let (_, rate) = cylinder_gap(m, p.pos, p.vel, now, self.radius - half);
                    (d.extend(0.0) / d.length(), -rate / (2.0 * d.length()))
                } else {
                    let h = self.lid.unwrap_or(f64::INFINITY) - half;
                    let (_, rate) = plane_gap(m, p.pos, p.vel, now, -1.0, h);
                    (n, -rate)
                };
                if approach <= 0.0 || !approach.is_finite() {
                    return None;
                }
                let u = velocity_at(m, p.pos + half * out, now);
                // TC: a contact within t_c of the previous one is elastic and smooth.
                let (e, tangential) = if recent {
                    (1.0, Tangential::Constant(-1.0))
                } else {
                    (self.wall_restitution, self.wall_tangential)
                };
                // A sphere pressed against the orbiting wall by its acceleration rests on
                // it as on a floor: lifted like at the bottom (collide::bottom).
                self.walton(p, spin, out, u, approach, e, tangential);
            }
            _ => return None,
        }
        Some(WallHit {
            wall,
            dv: p.vel - v0,
        })
    }
}

impl Walls for PanWalls {
    #[inline(always)]
    fn predict(
        &self,
        p: &Particle,
        shell: (DVec3, DVec3),
        now: f64,
        horizon: f64,
        tally: &mut WallTally,
    ) -> Option<(f64, u8)> {
        match self.motion.kind() {
            Kind::Pure(m) => self.predict_with(&m, p, shell, now, horizon, tally),
            Kind::Beating(m) => self.predict_with(&m, p, shell, now, horizon, tally),
        }
    }

    fn collide(
        &self,
        p: &mut Particle,
        spin: &mut DVec3,
        wall: u8,
        now: f64,
        recent: bool,
    ) -> Option<WallHit> {
        match self.motion.kind() {
            Kind::Pure(m) => self.collide_with(&m, p, spin, wall, now, recent),
            Kind::Beating(m) => self.collide_with(&m, p, spin, wall, now, recent),
        }
    }

    fn in_tc_model(&self, wall: u8) -> bool {
        wall != BOTTOM
    }

    fn names(&self) -> &'static [&'static str] {
        &["bottom", "side", "lid"]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{BottomLaw, Config};
    use crate::scene::pan::Pan;

    /// One bounce off the moving bottom under `law`: the sphere touches the bottom at
    /// t = 0.01 s, coming down and sliding relative to it. Returns the contact point's
    /// velocity relative to the bottom before and after, and the spin after.
    fn bounce(law: BottomLaw) -> (DVec3, DVec3, DVec3, DVec3) {
        let mut cfg = Config::default();
        cfg.collisions.bottom_law = law;
        let pan = Pan::from_config(&cfg);
        let walls = pan.walls(&cfg, pan.motion);
        let t = 0.01;
        let (n, _) = pan.motion.normal(t);
        let (c, _) = pan.motion.point(t);
        let pos = c + 0.5 * pan.sigma * n;
        let u = pan.motion.velocity_at(pos - 0.5 * pan.sigma * n, t);
        let vel = u + DVec3::new(0.3, -0.1, 0.0) - 0.4 * n;
        let mut p = Particle::new(pos, vel, t);
        let mut spin = DVec3::ZERO;
        let contact = |v: DVec3, w: DVec3| v - u + (0.5 * pan.sigma) * w.cross(-n);
        let before = contact(p.vel, spin);
        walls.collide(&mut p, &mut spin, BOTTOM, t, false).unwrap();
        (before, contact(p.vel, spin), spin, n)
    }

    #[test]
    fn the_walton_bottom_law_grips_where_the_papers_law_only_reflects() {
        let (before, after, spin, n) = bounce(BottomLaw::Paper);
        // The paper's law: spin untouched, tangential slip kept (scaled by e at most).
        assert_eq!(spin, DVec3::ZERO);
        let tangential = |g: DVec3| g - g.dot(n) * n;
        assert!(tangential(after).length() > 0.5 * tangential(before).length());
        let (before, after, spin, n) = bounce(BottomLaw::Walton);
        // Walton's: the sphere rebounds slower than it came (e < 1), and friction spins it
        // up and cuts the slip, never reversing it beyond β₀ = 0.35.
        assert!(before.dot(n) < 0.0 && 0.0 < after.dot(n) && after.dot(n) < -before.dot(n));
        assert!(spin.length() > 0.0);
        assert!(
            spin.dot(n).abs() < 1e-12 * spin.length(),
            "spin about the normal"
        );
        let (gt0, gt1) = (tangential(before), tangential(after));
        assert!(gt1.length() < gt0.length(), "{gt0} → {gt1}");
        assert!(gt1.dot(gt0) >= -0.35 * gt0.length_squared() - 1e-12);
    }
}
