//! A hash of the exact bits of a state: equal hashes mean bit-identical runs.

use crate::state::State;

/// FNV-1a (64 bit) offset basis: the hash of no bytes.
pub const FNV_START: u64 = 0xcbf2_9ce4_8422_2325;

/// FNV-1a (64 bit): continue hash `h` over `bytes`.
pub fn fnv1a(mut h: u64, bytes: &[u8]) -> u64 {
    for &byte in bytes {
        h ^= byte as u64;
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// FNV-1a over the little-endian bits of every position and velocity component.
pub fn state_hash(states: &[State]) -> String {
    let mut h = FNV_START;
    for s in states {
        for v in [s.pos, s.vel] {
            for x in v.to_array() {
                h = fnv1a(h, &x.to_bits().to_le_bytes());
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
