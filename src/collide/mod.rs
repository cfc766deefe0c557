//! Pure collision operators: velocities and spins in, velocity and spin changes out.

pub mod bottom;
pub mod restitution;
pub mod walton;

pub use restitution::{NormalRestitution, VelocityDependent};
pub use walton::{PairImpulse, Tangential, walton_pair};
