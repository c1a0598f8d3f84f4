//! `dsmc`: direct-simulation Monte Carlo of granular gases of inelastic rough hard spheres.
//!
//! Data flows one way: [`scene::Scene`] -> particle state -> stepping (DSMC or MD) ->
//! observers -> [`report`]. The stepping code knows nothing about files.

pub mod cli;
pub mod compare;
pub mod dsmc;
pub mod gas;
pub mod md;
pub mod model;
pub mod observe;
pub mod report;
pub mod rng;
pub mod run;
pub mod scene;
pub mod sweep;
pub mod theory;
