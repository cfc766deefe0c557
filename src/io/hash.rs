//! A hash of the exact bits of a state: equal hashes mean bit-identical runs.

use crate::engine::State;

/// FNV-1a (64 bit) over the little-endian bits of every position and velocity component.
pub fn state_hash(states: &[State]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for s in states {
        for v in [s.pos, s.vel] {
            for x in v.to_array() {
                for byte in x.to_bits().to_le_bytes() {
                    h ^= byte as u64;
                    h = h.wrapping_mul(0x0000_0100_0000_01b3);
                }
            }
        }
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn one_ulp_changes_the_hash() {
        let a = State {
            pos: DVec3::new(1.0, 2.0, 3.0),
            vel: DVec3::ZERO,
            spin: DVec3::ZERO,
        };
        let mut b = a;
        b.pos.x = f64::from_bits(b.pos.x.to_bits() + 1);
        assert_ne!(state_hash(&[a]), state_hash(&[b]));
        assert_eq!(state_hash(&[a]), state_hash(&[a]));
    }
}
