//! `dsmc`: direct-simulation Monte Carlo of granular gases of inelastic rough hard spheres.
//!
//! Data flows one way: [`scene::Scene`] -> particle state -> stepping (DSMC or MD) ->
//! observers -> [`report`]. The stepping code knows nothing about files.

pub mod model;
pub mod theory;
pub mod dsmc;
pub mod gas;
pub mod observe;
pub mod rng;
pub mod md;
