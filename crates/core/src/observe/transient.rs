//! The automatic transient (`--transient auto`): when the state is reached.
//!
//! The transient is discarded in stretches of at least [`STRETCH`] collisions per particle (a
//! whole, even number of steps: [`stretch_steps`]) and at least a quarter of the transient so
//! far ([`GROWTH`]): a relaxation that has lasted `t` is slow on the scale `t`, and a stretch of
//! fixed length would see the drift of a slow one drown in its noise. Every replica splits its stretch into two halves
//! and closes each into batch values; at the end of each stretch the values of all replicas are
//! pooled, per observable ([`observables`]: `r` and `a20` in the HCS, `T` and `r` under the
//! thermostat), into the stretch mean and its standard error `sd / sqrt(values)`. The stretch
//! passes when, for every observable, `|mean_k - mean_{k-1}| < THRESHOLD sqrt(se_k^2 +
//! se_{k-1}^2)`; the state is reached after [`PASSES`] consecutive passing stretches (so at
//! least three stretches are discarded), and the window opens at the next step. The transient
//! stops at the first stretch end at or after its cap otherwise, and the result then says the
//! state was not reached. The decision depends only on the replicas' states at the stretch
//! ends, so it does not depend on the thread count, and its state is saved in checkpoints.

use super::estimate::Estimate;
use super::record::Batch;
use crate::model::Mode;
use serde::{Deserialize, Serialize};

/// Stretch length, collisions per particle (the batch length of the window: long enough for
/// batch means of the fourth moments to be nearly independent, pitfall 7; short enough that a
/// gas that relaxes within a few collisions stops after 30, the old fixed default).
pub const STRETCH: f64 = 10.0;
/// A stretch is at least this fraction of the transient so far.
pub const GROWTH: f64 = 0.25;
/// Default cap, collisions per particle.
pub const DEFAULT_CAP: f64 = 2000.0;
/// Drift allowed between successive stretches, in combined standard errors.
pub const THRESHOLD: f64 = 2.0;
/// Consecutive passing comparisons needed.
pub const PASSES: u32 = 2;

/// Steps per stretch: at least [`STRETCH`] collisions per particle, even (two halves), >= 2.
pub fn stretch_steps(dtau: f64) -> u64 {
    let s = ((STRETCH / dtau).ceil().max(2.0)) as u64;
    s + s % 2
}

/// The shortest automatic transient, collisions per particle (nominal: steps of `dtau`; the
/// first stretches are not lengthened by [`GROWTH`]).
pub fn min_collisions(dtau: f64) -> f64 {
    (PASSES as f64 + 1.0) * stretch_steps(dtau) as f64 * dtau
}

/// A quantity the rule watches: its name and its batch value.
pub type Watched = (&'static str, fn(&Batch) -> Option<f64>);

/// The quantities whose drift decides, by mode; quantities a run does not measure (`r` of
/// smooth spheres) have no values and are skipped. With `intruder`, the intruder's `T0/T` and
/// `R0/R` are watched too: a run sets it when the intruders start far from their steady state
/// (no theory start, or a near-critical heavy intruder, which settles long after the gas:
/// PHYSICS.md). Intruders started at the theory's steady values are not watched: every watched
/// quantity is one more chance for a noisy stretch (4 values) to fail by chance, and watching
/// them made a paper-point transient five times longer (validation/README.md, section 13); the
/// intruder's own state check over the window still reports a drift.
pub fn observables(mode: Mode, intruder: bool) -> Vec<Watched> {
    let mut v: Vec<Watched> = match mode {
        Mode::Hcs => vec![("r", |b| b.r), ("a20", |b| Some(b.a20))],
        Mode::Thermostat => vec![("T", |b| Some(b.t)), ("r", |b| b.r)],
    };
    if intruder {
        v.push(("T0_over_T", |b| b.intruder.map(|i| i.t0_over_t)));
        v.push(("R0_over_R", |b| b.intruder.and_then(|i| i.r0_over_r)));
    }
    v
}

/// One watched quantity over one stretch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StretchValue {
    pub name: String,
    pub mean: f64,
    pub stderr: f64,
    pub samples: usize,
}

/// One evaluated stretch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stretch {
    /// Collisions per particle at its end (mean over replicas).
    pub end_collisions_per_particle: f64,
    pub values: Vec<StretchValue>,
    /// Whether it agrees with the previous stretch within the threshold (absent for the first).
    pub within_errors: Option<bool>,
}

/// Why the transient ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    Reached,
    Cap,
    /// Half of `--max-wall-s` was spent before the state was reached: the window takes the
    /// rest, so that the result still holds measurements.
    WallTime,
}

impl StopReason {
    pub fn name(self) -> &'static str {
        match self {
            StopReason::Reached => "reached",
            StopReason::Cap => "cap",
            StopReason::WallTime => "wall_time",
        }
    }
}

/// The rule's state: saved with the replicas in a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AutoTransient {
    pub mode: Mode,
    /// Cap, collisions per particle.
    pub cap: f64,
    pub stretch_steps: u64,
    pub dtau: f64,
    /// Steps at the end of the last evaluated stretch.
    pub end_step: u64,
    pub stretches: Vec<Stretch>,
    pub passes: u32,
    pub stop: Option<StopReason>,
    /// The intruder's `T0/T` and `R0/R` are watched too ([`observables`]).
    #[serde(default)]
    pub watch_intruder: bool,
}

impl AutoTransient {
    pub fn new(mode: Mode, cap: f64, dtau: f64) -> AutoTransient {
        AutoTransient {
            mode,
            cap,
            stretch_steps: stretch_steps(dtau),
            dtau,
            end_step: 0,
            stretches: Vec::new(),
            passes: 0,
            stop: None,
            watch_intruder: false,
        }
    }

    /// The steps at which the next stretch starts and ends: at least the base stretch and a
    /// quarter of the transient so far, an even number of steps, cut at the cap (in nominal
    /// steps of `dtau`).
    pub fn next_stretch(&self) -> (u64, u64) {
        let start = self.end_step;
        let grown = (GROWTH * start as f64).ceil() as u64;
        let mut len = self.stretch_steps.max(grown + grown % 2);
        let cap_steps = (self.cap / self.dtau).ceil() as u64;
        if cap_steps > start {
            let left = cap_steps - start;
            len = len.min((left + left % 2).max(2));
        }
        (start, start + len)
    }

    /// The rule in words (recorded in the result).
    pub fn rule(&self) -> String {
        let names: Vec<&str> = observables(self.mode, self.watch_intruder)
            .iter()
            .map(|o| o.0)
            .collect();
        format!(
            "auto: stretches of max({} steps ({} collisions per particle nominal), {GROWTH} x the transient so far), whole even numbers of steps, cut at the cap; each replica's stretch closed into two half-stretch batch values, pooled over replicas into the stretch mean and stderr = sd/sqrt(values); reached when |mean_k - mean_(k-1)| < {THRESHOLD} sqrt(se_k^2 + se_(k-1)^2) for each of {} (those measured) on {PASSES} consecutive stretches; otherwise stopped at the cap of {} collisions per particle (nominal steps of dtau), or, with --max-wall-s, after the stretch that passes half of it",
            self.stretch_steps,
            self.stretch_steps as f64 * self.dtau,
            names.join(", "),
            self.cap
        )
    }

    /// Evaluates a finished stretch from every replica's half-stretch values (in replica
    /// order) and the collisions per particle so far; returns whether the transient ends.
    pub fn evaluate(&mut self, halves: &[Vec<Batch>], collisions_pp: f64) -> bool {
        let (_, end) = self.next_stretch();
        self.end_step = end;
        let values: Vec<StretchValue> = observables(self.mode, self.watch_intruder)
            .iter()
            .filter_map(|(name, f)| {
                let xs: Vec<f64> = halves.iter().flatten().filter_map(f).collect();
                Estimate::unadjusted(&xs).map(|e| StretchValue {
                    name: name.to_string(),
                    mean: e.mean,
                    stderr: e.stderr,
                    samples: e.samples,
                })
            })
            .collect();
        let within = self.stretches.last().map(|prev| {
            !values.is_empty()
                && values.iter().all(|v| {
                    prev.values
                        .iter()
                        .find(|p| p.name == v.name)
                        .is_some_and(|p| {
                            let se = (v.stderr.powi(2) + p.stderr.powi(2)).sqrt();
                            (v.mean - p.mean).abs() < THRESHOLD * se
                        })
                })
        });
        self.passes = if within == Some(true) {
            self.passes + 1
        } else {
            0
        };
        self.stretches.push(Stretch {
            end_collisions_per_particle: collisions_pp,
            values,
            within_errors: within,
        });
        if self.passes >= PASSES {
            self.stop = Some(StopReason::Reached);
        } else if end as f64 * self.dtau >= self.cap {
            self.stop = Some(StopReason::Cap);
        }
        self.stop.is_some()
    }
}
