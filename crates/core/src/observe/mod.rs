//! Observers: they read the particle state and never change it; estimators turn replica
//! records into means with standard errors.

pub mod columns;
pub mod dist;
pub mod estimate;
mod moments;
mod record;
mod sum;
pub mod transient;

pub use dist::Histograms;
pub use moments::{BlockMoments, MomentSums, Rotational, Snapshot};
pub use record::{Batch, Counters, IntruderBatch, ReplicaRecord, SeriesPoint, Timing};
pub use sum::Sum;
