//! The window's batches: the accumulator of one batch's steps and the batch values it closes to.

use super::config::DsmcConfig;
use crate::observe::{Batch, Snapshot};

pub(super) fn steps_per_batch(cfg: &DsmcConfig) -> usize {
    ((cfg.batch / cfg.dtau).round() as usize).max(1)
}

pub(super) fn simpson(ys: &[f64], h: f64) -> f64 {
    let n = ys.len() - 1;
    let mut s = ys[0] + ys[n];
    for (i, y) in ys.iter().enumerate().take(n).skip(1) {
        s += if i % 2 == 1 { 4.0 * y } else { 2.0 * y };
    }
    s * h / 3.0
}

/// Batch accumulator.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub(super) struct BatchAcc {
    pub(super) steps: usize,
    pub(super) tau: f64,
    pub(super) t: f64,
    pub(super) a20: f64,
    pub(super) rot: [f64; 4],
    pub(super) ln_t_loss: f64,
    pub(super) x2_by_lag: Vec<(f64, f64)>,
    /// `sum u . v` at each step's end (the VACF's lags), with VACF.
    #[serde(default)]
    pub(super) uv_by_lag: Vec<f64>,
    /// `sum v^2` at each step's end (before the closing half-kick), with VACF.
    #[serde(default)]
    pub(super) v2_by_lag: Vec<f64>,
}

impl BatchAcc {
    /// Adds one step of the window: its length in rescaled time, the physical temperature at
    /// its start, its snapshot, `ln` of the energy kept by its collisions, and (with tracers)
    /// the mean-square displacement at its end in reduced units.
    pub(super) fn add_step(
        &mut self,
        dtau: f64,
        t_phys: f64,
        snap: &Snapshot,
        ln_t_loss: f64,
        msd: Option<f64>,
    ) {
        self.steps += 1;
        self.tau += dtau;
        self.t += t_phys;
        self.a20 += snap.a20;
        if let Some(r) = snap.rot {
            for (acc, x) in self.rot.iter_mut().zip([r.r, r.a02, r.a11, r.bbar]) {
                *acc += x;
            }
        }
        self.ln_t_loss += ln_t_loss;
        if let Some(m) = msd {
            self.x2_by_lag.push((self.tau, m));
        }
    }

    /// The batch's values: step averages, the reduced cooling rate from the energy lost, and
    /// `d_over_de` (from the closed MSD segment, when there is one); `spin`: spins are carried.
    pub(super) fn close(&self, spin: bool, d_over_de: Option<f64>) -> Batch {
        let k = self.steps as f64;
        let rot = spin.then(|| self.rot.map(|x| x / k));
        Batch {
            tau_len: self.tau,
            t: self.t / k,
            a20: self.a20 / k,
            r: rot.map(|x| x[0]),
            a02: rot.map(|x| x[1]),
            a11: rot.map(|x| x[2]),
            bbar: rot.map(|x| x[3]),
            zeta_star: -0.75 * self.ln_t_loss / self.tau,
            d_over_de,
            d_over_de_gk: None,
            intruder: None,
        }
    }
}
