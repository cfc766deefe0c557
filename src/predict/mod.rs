//! Pure prediction kernels: when does the next event of one kind happen?
//!
//! Every kernel takes relative quantities at a common time origin and returns the
//! time *offset* from that origin, never a negative number. Each kernel file states the
//! error bound of its result.

pub mod cell_exit;
pub mod motion;
pub mod root;
pub mod sphere_cylinder;
pub mod sphere_plane;
pub mod sphere_sphere;
pub mod trig;

/// `if c { a } else { b }` by the bits, without a branch, for tests that go by coin
/// tosses (the signs of velocities, whether a partner was found): both operands are
/// computed anyway, and the result is the bits of the one picked. (LLVM may still make a
/// branch of it where an operand can be deferred; a `cmov` forced by `asm!` measured
/// slower: 0.967x in the fluid box.)
#[inline(always)]
pub fn pick(c: bool, a: f64, b: f64) -> f64 {
    let m = (c as u64).wrapping_neg();
    f64::from_bits((a.to_bits() & m) | (b.to_bits() & !m))
}

pub use cell_exit::{CellExit, exit_gravity, exit_linear, exit_vertical};
pub use sphere_sphere::{PairQuadratic, pair_hits_within, pair_time, pair_time_growing};
