//! Scenes: geometry, motion and collision laws, chosen once per run.

pub mod ball;
pub mod init;
pub mod motion;
pub mod pan;
pub mod periodic_box;
pub mod plate;
pub mod walls;
