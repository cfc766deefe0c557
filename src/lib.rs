//! panflow: event-driven molecular dynamics of granular flow in a vibrating pan.
//!
//! Data flow: [`config`] → [`scene`] (geometry, motion, collision laws, chosen once) →
//! [`engine`] (particles with lazy times, cell grid, calendar, event loop) with the pure
//! kernels [`predict`] and [`collide`] → [`observe`] → [`io`]. [`analysis`] holds
//! reference values and fits.

pub mod analysis;
pub mod bench;
pub mod boundary;
pub mod collide;
pub mod config;
pub mod engine;
pub mod figures;
pub mod io;
pub mod observe;
pub mod predict;
pub mod resources;
pub mod run;
pub mod scene;
pub mod state;
pub mod sweep;
