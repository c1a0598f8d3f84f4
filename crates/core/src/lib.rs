//! `dsmc-core`: the particle state, the DSMC and MD stepping and the observers of `dsmc`.
//!
//! The crate that runs the hot loops, compiled with full optimisation; the `dsmc` crate
//! re-exports its modules under their old paths (`dsmc::model`, `dsmc::dsmc`, ...), and its
//! front page is the map of where each part lives.

// Component loops `for k in 0..3` over several 3-vectors at once read better indexed.
#![allow(clippy::needless_range_loop)]

pub mod dsmc;
pub mod gas;
pub mod json;
pub mod md;
pub mod model;
pub mod observe;
pub mod rng;
