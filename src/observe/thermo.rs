//! Temperatures, collision virial pressure and collision rate of a box of spheres.

use crate::engine::{Engine, EventQueue, FreeFlight, Observer, PairLaw, Virial, Walls};

/// Translational `kT = m Σ v² / (3(N−1))` (total momentum is conserved and zero, so
/// `3(N−1)` degrees of freedom) and rotational `kT_rot = I Σ ω² / (3N)`, for unit mass.
pub fn temperatures<F: FreeFlight, P: PairLaw, W: Walls, O: Observer, Q: EventQueue>(
    e: &Engine<F, P, W, O, Q>,
) -> (f64, f64) {
    let n = e.len() as f64;
    let (tr, rot) = e.kinetic_energy();
    let kt = 2.0 * tr / (3.0 * (n - 1.0).max(1.0));
    // `rot` is Σ (I/m) ω²/2 (zero without spin).
    let kt_rot = 2.0 * rot / (3.0 * n);
    (kt, kt_rot)
}

/// Running totals at one instant, so that a block's averages are differences.
#[derive(Clone, Copy, Debug, serde::Serialize, serde::Deserialize)]
pub struct Mark {
    pub time: f64,
    pub virial: f64,
    pub pair: u64,
}

impl Mark {
    pub fn take<F: FreeFlight, P: PairLaw, W: Walls, Q: EventQueue>(
        e: &Engine<F, P, W, Virial, Q>,
    ) -> Mark {
        Mark {
            time: e.time(),
            virial: e.observer().sum,
            pair: e.counters().pair,
        }
    }
}

/// `Z = PV/NkT = 1 + W/(3 t N kT)` over the interval between two marks, with `W` the
/// collision virial `Σ r_ij·Δp_i` (per unit mass) and `kT` per unit mass.
pub fn compressibility(a: Mark, b: Mark, n: usize, kt: f64) -> f64 {
    1.0 + (b.virial - a.virial) / (3.0 * (b.time - a.time) * n as f64 * kt)
}

/// Collisions per particle per unit time (each collision involves two particles).
pub fn collision_rate(a: Mark, b: Mark, n: usize) -> f64 {
    2.0 * (b.pair - a.pair) as f64 / (n as f64 * (b.time - a.time))
}
