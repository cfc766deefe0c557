//! The integration tests, one crate: each file is a module, so the suite links once
//! (each of the former 11 test binaries linked the whole engine on its own). The long
//! physics runs are `#[ignore = "long ..."]`; `.ci/run` runs them with `-- --ignored`.

mod ball;
mod boundary;
mod box_equation_of_state;
mod checkpoint;
mod common;
mod config_input;
mod docs_data;
mod engine_equivalence;
mod kernels_proptest;
mod layers;
mod order;
mod pan;
mod pan_states;
mod parallel;
mod rough_and_cooling;
mod stress;
mod sweep;
