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

pub use cell_exit::{CellExit, exit_gravity, exit_linear, exit_vertical};
pub use sphere_sphere::{PairQuadratic, pair_hits_within, pair_time, pair_time_growing};
