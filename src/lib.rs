//! `dsmc`: direct-simulation Monte Carlo of granular gases of inelastic rough hard spheres.
//!
//! Data flows one way: [`scene::Scene`] -> particle state -> stepping (DSMC or MD) ->
//! observers -> [`report`]. The stepping code knows nothing about files.
//!
//! The library is three crates: `dsmc-core` (`crates/core`: [`model`], [`gas`], [`rng`],
//! [`dsmc`], [`md`], [`observe`], [`json`]), `dsmc-theory` (`crates/theory`: [`theory`]) and
//! this one, which re-exports both under the paths used here. The first two hold the hot loops
//! and the theory and compile optimised, in parallel; this one (scene, runs, reports, sweeps,
//! plots, the command line) compiles unoptimised in `release` (`Cargo.toml`).
//!
//! # Where things live
//!
//! **The scene.** [`scene`] reads and validates a scene file and the flags into a
//! [`scene::Scene`] (its [`scene::Mode`] lives in [`model`]); [`accuracy`] holds the accuracy
//! study's tables, from which `--target-stderr` takes its settings ([`accuracy::Study::plan`]).
//!
//! **The physics of one collision.** The collision rule of rough spheres with constant normal
//! and tangential restitution: [`model::collide_rough`] (smooth: [`model::collide_smooth`]) on a
//! [`model::Material`]; the contact direction with density `|v12 . e|`:
//! [`model::sample_contact_direction`]. The DSMC and the MD share both. An intruder of its own
//! mass, size, inertia and restitution against the gas: [`model::IntruderMaterial`] (the rule of
//! unequal rough spheres; the thermostat's noise conventions: [`model::IntruderNoise`]).
//!
//! **The state.** [`gas::Gas`]: velocities, spins and displacements as plain arrays of `f64`
//! (structure of arrays); [`rng`]: the random streams, pure functions of seed, replica, step
//! and block.
//!
//! **The DSMC stepping** ([`dsmc`]). The pair sampler and the exact Kac process inside one cache
//! block (thinning against the majorant `2 max|v|`, exponential waiting times):
//! [`dsmc::collide_block`]. A block's step (opening pass, collisions, closing pass) and the step
//! of a replica: [`dsmc::Replica::advance`]. What drives the gas between collisions is
//! [`dsmc::Drive`]: [`dsmc::Drive::Cooling`] is the HCS step (velocities and spins rescaled to
//! `T = 1` every step), [`dsmc::Drive::WhiteNoise`] the thermostat step (two half-kicks of
//! Gaussian noise around the collisions). The files of `crates/core/src/dsmc/` are named by
//! role: `config`, `init`, `layout`, `exchange`, `step`, `open` (the opening pass), `block` (the
//! collisions), `replica`, `batch`, `intruder`. Intruders in the tracer limit ([`dsmc::IntruderConfig`]) collide with each block's gas in the same continuous
//! time, as a [`dsmc::Spectator`] of the block's Kac process with its own random stream, so the
//! gas is the same bits with and without them.
//!
//! **The MD cross-check** ([`md`]). The event-driven engine [`md::Engine`] of the same spheres
//! in a periodic box, and its driver [`md::run_md`].
//!
//! **The observers** ([`observe`]): they read the state and never change it. The moments and
//! cumulants of a snapshot (`T`, `r`, `a20`, `a02`, `a11`, `bbar`): [`observe::MomentSums`] and
//! [`observe::Snapshot`]; compensated sums: [`observe::Sum`]; what a replica records (batches,
//! series, mean-square displacement against lag, counters, timings):
//! [`observe::ReplicaRecord`]; batch means with their standard errors (one rule for every
//! reported error: [`observe::estimate::ErrorRule`]), drifts and correlations:
//! [`observe::estimate`]; the marginal distributions of `|c|`, `|w*|`, `cos theta`
//! and the `c^2` tail with their Maxwell and Sonine curves: [`observe::dist`]. The velocity
//! autocorrelation and the Green–Kubo `D` (origins `u` carried with the tagged particles, a
//! compiled variant of the tracked stepping) are summed in the DSMC's closing pass. The tracers'
//! displacements (`D/D_E`) are advanced in the DSMC's closing pass and closed into batches in
//! [`dsmc::Replica::advance`]. The automatic transient (stretches compared until `r` and `a20`
//! settle): [`observe::transient`].
//!
//! **The theory.** Closed forms of the paper (Maxwell `r`, `zeta*`, `D/D_E` of eqs.
//! `eq:D_roughMax`, `eq:D_rough`, `eq:D_termo`): [`theory::closed`]; the linearised Sonine
//! theory of the cumulants: [`theory::sonine`], with the quadratic terms kept:
//! [`theory::sonine_quadratic`]; the Boltzmann–Lorentz equation for `D/D_E` solved to
//! convergence in a basis grown by order: [`theory::tracer`] (its basis: [`theory::basis`]; its
//! first five functions are the five-function Galerkin of wave 1); the intruder's Maxwellian
//! two-temperature theory, first-Sonine and Galerkin `D0/D` and mimicry mass:
//! [`theory::intruder`]; the whole `theory` block of a result: [`theory::block()`].
//!
//! **Running and reporting.** [`run::run`] turns a scene into an [`run::Outcome`] (replicas,
//! checkpoints, targets); [`report::result`] turns that into the result file (the intruder's
//! part: `report/intruder.rs`); [`compare`] runs a
//! scene by DSMC and MD side by side; [`sweep`] runs parameter sweeps (`plan`, `execute`,
//! `summary`, `merge`); [`pool`] combines results of one scene run with different seeds
//! (`dsmc pool`, from the batch values every result carries: [`observe::columns`]); [`plot`]
//! draws the SVG figures of a result or a sweep summary (`dsmc plot`); [`cli`] is the command
//! line's plumbing (whole-number flags, the atomic result file, the progress bar); the command
//! line itself (flags, dispatch): [`command`].

// Component loops `for k in 0..3` over several 3-vectors at once read better indexed.
#![allow(clippy::needless_range_loop)]

pub use dsmc_core::{dsmc, gas, json, md, model, observe, rng};
pub use dsmc_theory as theory;

pub mod accuracy;
pub mod cli;
pub mod command;
pub mod compare;
pub mod plot;
pub mod pool;
pub mod report;
pub mod run;
pub mod scene;
pub mod sweep;

/// The program's version, recorded in every result and checkpoint (a checkpoint of another
/// version is refused).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
