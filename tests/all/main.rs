//! The integration tests, one program: each file here is one module (one `mod` line below per
//! file; add a file, add its line). One binary links once, where one per file linked about 25
//! times. `cargo test --release --test all MODULE::` runs one file's tests.

mod common;

mod accuracy_policy;
mod build_cost;
mod cli;
mod clock;
mod collision_rule;
mod contact_kernel;
mod dsmc_physics;
mod effects;
mod estimator;
mod golden;
mod hard_cases;
mod hot_loop_source;
mod interrupt;
mod intruder;
mod isa;
mod md_collapse;
mod md_cooling;
mod md_enskog;
mod md_flow;
mod md_green_kubo;
mod md_intruder;
mod md_invariants;
mod md_vs_dsmc;
mod module_graph;
mod observers;
mod plot;
mod pool;
mod regressions;
mod scene_fuzz;
mod sweep;
mod target;
mod theory_block;
mod theory_closed;
mod theory_galerkin;
mod theory_intruder;
mod theory_sonine;
mod theory_vs_dsmc;
mod thermostat;
mod transient;
