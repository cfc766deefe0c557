//! Objects acting on one particle at a time (DynamO's "locals"): walls, floors, lids.

use glam::DVec3;

use super::store::Particle;
use super::tallies::WallTally;

/// Wall number of a *re-check*: the root search ran out of iterations and proved only that
/// no contact comes before this time; the particle is re-predicted from there.
pub const RECHECK: u8 = u8::MAX;

/// A resolved wall collision: the particle's velocity change (per unit mass).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallHit {
    pub wall: u8,
    pub dv: DVec3,
}

/// A resolved wall collision as the wall log records it: when, the particle (external
/// id), its position and its velocity just after, and the hit.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WallEvent {
    pub time: f64,
    pub id: u32,
    pub pos: DVec3,
    pub vel: DVec3,
    pub hit: WallHit,
}

/// The walls of a scene.
pub trait Walls: Send + Sync {
    /// Offset to the earliest wall event of `p` (state at `now`) within `horizon`, with the
    /// wall's number (or [`RECHECK`]). `shell` is the box the centre stays in until
    /// `horizon`, so walls it cannot reach are skipped. Root searches count into `tally`.
    fn predict(
        &self,
        p: &Particle,
        shell: (DVec3, DVec3),
        now: f64,
        horizon: f64,
        tally: &mut WallTally,
    ) -> Option<(f64, u8)>;
    /// Resolve a wall event; `None` when nothing happened (a re-check, or the particle
    /// turned out not to be approaching). `recent`: the particle's previous contact lies
    /// within the TC model's `t_c`, so a wall whose law dissipates through Walton's
    /// operator must conserve energy (floors keep their own TC form, see collide::bottom).
    fn collide(
        &self,
        p: &mut Particle,
        spin: &mut DVec3,
        wall: u8,
        now: f64,
        recent: bool,
    ) -> Option<WallHit>;
    /// Whether a hit on `wall` is a contact of the engine's TC model (it sets the
    /// particle's last-contact time). Floors carry their own TC form in their law
    /// (`collide::bottom`), and a sphere chattering on a floor must not make its pair
    /// contacts conservative: that would cut the bottom's entrainment of the bed.
    fn in_tc_model(&self, _wall: u8) -> bool {
        true
    }
    /// The walls' names by number (`summary.json`'s `wall_collisions_by_kind`).
    fn names(&self) -> &'static [&'static str] {
        &[]
    }
}

/// No walls (periodic box).
#[derive(Clone, Copy, Debug, Default)]
pub struct NoWalls;

impl Walls for NoWalls {
    #[inline(always)]
    fn predict(
        &self,
        _p: &Particle,
        _shell: (DVec3, DVec3),
        _now: f64,
        _horizon: f64,
        _tally: &mut WallTally,
    ) -> Option<(f64, u8)> {
        None
    }
    fn collide(
        &self,
        _p: &mut Particle,
        _spin: &mut DVec3,
        _wall: u8,
        _now: f64,
        _recent: bool,
    ) -> Option<WallHit> {
        unreachable!("a scene without walls has no wall events")
    }
}
