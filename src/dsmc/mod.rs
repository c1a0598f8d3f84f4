//! Spatially homogeneous DSMC: cache blocks running the exact Kac process, mixed every step.

mod block;
mod engine;

pub use block::{BlockStart, BlockView, CollisionStats, collide_block};
pub use engine::{
    Control, Drive, DsmcConfig, Replica, RunError, Start, initial_gas, run_replica,
    set_wide_instructions, wide_instructions,
};

use crate::observe::ReplicaRecord;
use rayon::prelude::*;

/// Runs `replicas` independent replicas in parallel (replica `k` has its own random streams,
/// so the records do not depend on how many threads run them).
pub fn run_replicas(cfg: &DsmcConfig, replicas: usize, ctl: &Control) -> Vec<ReplicaRecord> {
    (0..replicas as u64)
        .into_par_iter()
        .map(|k| run_replica(cfg, k, ctl))
        .collect()
}
