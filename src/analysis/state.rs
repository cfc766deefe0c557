//! State labels of a pan run from its measured circulation and bed height.
//!
//! Toroidal: |ω_r| beyond `NOISE_SIGMAS` standard errors *and* beyond `OMEGA_R_FLOOR`,
//! labelled inward or outward by the sign of ω_r (positive: outward on the top surface).
//! Gas: the bed is no longer held down by gravity, judged by its mean centre height above
//! the bottom against the layer depth H. Heap otherwise. The tangential flow is "with" the
//! pan's counter-clockwise rotation when ω_t > 0, "against" it when ω_t < 0, each beyond
//! the noise test, and "none" within it.
//!
//! The two thresholds come from the paper's grid run with panflow (15 f × 20 α, 2 s + 1 s,
//! `docs/reproduction.md`):
//! - At 8.6–12 Hz, where the bed rests on the bottom, |ω_r| stays at or below 0.34 rad/s;
//!   where the roll sets in (15.7 Hz, α = 108°–252°) it jumps to 0.40–1.11 rad/s, and it
//!   reaches 4.9 rad/s at 55 Hz. The floor sits between the two. At 5 Hz the resting bed
//!   creeps with up to 0.53 rad/s, and three of its 20 points clear the floor; the report
//!   gives this as a disagreement with the paper, and `analysis::phase::onset` asks that a
//!   roll persist to the next frequency.
//! - A bed at rest has its mean centre height at H/2 (measured 0.47–0.48 H at 5 Hz); it
//!   rises smoothly with f. The bed counts as a gas once its mean height exceeds H, i.e.
//!   once it has more than doubled its resting extent: no longer a layer resting on the
//!   bottom, but particles whose height is set by their kinetic energy.

use crate::observe::blocks::BlockStats;

/// Standard errors a mean must clear to count as non-zero.
pub const NOISE_SIGMAS: f64 = 3.0;
/// Least |ω_r| (rad/s) of a toroidal state.
pub const OMEGA_R_FLOOR: f64 = 0.35;
/// Mean centre height above the bottom, in layer depths H, above which the bed is a gas.
pub const GAS_MEAN_HEIGHT_OVER_DEPTH: f64 = 1.0;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlowState {
    Heap,
    ToroidalInward,
    ToroidalOutward,
    Gas,
}

impl FlowState {
    /// Every state, in the order tables and legends list them.
    pub const ALL: [FlowState; 4] = [
        FlowState::Heap,
        FlowState::ToroidalInward,
        FlowState::ToroidalOutward,
        FlowState::Gas,
    ];

    pub fn name(self) -> &'static str {
        match self {
            FlowState::Heap => "heap",
            FlowState::ToroidalInward => "toroidal-inward",
            FlowState::ToroidalOutward => "toroidal-outward",
            FlowState::Gas => "gas",
        }
    }

    pub fn from_name(s: &str) -> Option<FlowState> {
        FlowState::ALL.into_iter().find(|x| x.name() == s)
    }
}

/// Whether a block-averaged mean is distinguishable from zero.
pub fn nonzero(x: BlockStats, floor: f64) -> bool {
    x.mean.abs() > (NOISE_SIGMAS * x.stderr).max(floor)
}

pub fn classify(omega_r: BlockStats, mean_height_over_depth: f64) -> FlowState {
    if mean_height_over_depth > GAS_MEAN_HEIGHT_OVER_DEPTH {
        FlowState::Gas
    } else if nonzero(omega_r, OMEGA_R_FLOOR) {
        if omega_r.mean > 0.0 {
            FlowState::ToroidalOutward
        } else {
            FlowState::ToroidalInward
        }
    } else {
        FlowState::Heap
    }
}

/// Direction of the tangential flow relative to the pan's rotation.
pub fn tangential(omega_t: BlockStats) -> &'static str {
    if !nonzero(omega_t, 0.0) {
        "none"
    } else if omega_t.mean > 0.0 {
        "with"
    } else {
        "against"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn b(mean: f64, stderr: f64) -> BlockStats {
        BlockStats {
            mean,
            stderr,
            blocks: 20,
        }
    }

    #[test]
    fn labels_follow_the_stated_tests() {
        assert_eq!(classify(b(-2.0, 0.05), 0.7), FlowState::ToroidalInward);
        assert_eq!(classify(b(1.0, 0.05), 0.7), FlowState::ToroidalOutward);
        // Within three standard errors, or below the floor: no roll.
        assert_eq!(classify(b(0.5, 0.2), 0.7), FlowState::Heap);
        assert_eq!(classify(b(0.3, 0.01), 0.7), FlowState::Heap);
        assert_eq!(classify(b(-2.0, 0.05), 1.05), FlowState::Gas);
        assert_eq!(tangential(b(-0.5, 0.01)), "against");
        assert_eq!(tangential(b(0.5, 0.01)), "with");
        assert_eq!(tangential(b(0.02, 0.01)), "none");
        for s in ["heap", "toroidal-inward", "toroidal-outward", "gas"] {
            assert_eq!(FlowState::from_name(s).unwrap().name(), s);
        }
    }
}
