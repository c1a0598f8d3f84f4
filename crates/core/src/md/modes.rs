//! Density and momentum modes of the MD gas at the box's smallest wavenumbers, over their values for uncorrelated particles.
//!
//! At `k = (2 pi/L) e_a` (the three axes `a`): the density mode `rho_k = sum_i exp(i k.r_i)`
//! and the momentum modes `J_b(k) = sum_i m_i v_b,i exp(i k.r_i)` (masses over the gas's).
//! For uncorrelated velocities of zero mean, `<|J_b(k)|^2> = sum_i m_i^2 <v_b,i^2>` whatever the
//! positions, so a sample's ratio `|J_b|^2 / sum_i m_i^2 v_b,i^2` is 1 on average; likewise
//! `<|rho_k|^2>/N = 1` for uncorrelated points (the hard-sphere value is the Carnahan–Starling
//! `S(0)`). The **shear** (transverse) ratio averages the six modes `b != a`, the
//! **longitudinal** one the three `b = a`. A growing shear ratio is a vortex field building up
//! (the HCS's shear instability); a growing density ratio, clusters.

use crate::model::vec3::V3;

/// Pre-declared flow criterion (fixed before the paper's points were looked at): a mode whose
/// window mean exceeds this many times its thermal value has grown into a flow (vortices for
/// the shear modes, clusters for the density modes). The same factor as the density test of
/// the homogeneity check.
pub const FLOW_MODE_RATIO: f64 = 2.0;

/// One sample's modes at `k_min` and the cell-occupation variance ratio.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Modes {
    /// `|rho_k|^2/N`, mean of the three axes.
    pub structure: f64,
    /// Transverse momentum modes over their thermal value, mean of six.
    pub shear: f64,
    /// Longitudinal momentum modes over their thermal value, mean of three.
    pub longitudinal: f64,
    pub cell_variance: f64,
}

/// Running sums of one sample over the spheres.
#[derive(Clone, Copy, Debug, Default)]
pub struct ModeSums {
    /// `(sum cos, sum sin)` of `k r_a` per axis `a`.
    rho: [[f64; 2]; 3],
    /// `(sum m v_b cos, sum m v_b sin)` of `k r_a`, `[a][b]`.
    j: [[[f64; 2]; 3]; 3],
    /// `sum m^2 v_b^2` per component `b`.
    thermal: [f64; 3],
}

impl ModeSums {
    /// Adds a sphere at `p` with velocity `v` and mass `m` (over the gas's) at wavenumber `k`.
    #[inline]
    pub fn add(&mut self, k: f64, p: V3, v: V3, m: f64) {
        for b in 0..3 {
            self.thermal[b] += m * m * v[b] * v[b];
        }
        for a in 0..3 {
            let (s, c) = (k * p[a]).sin_cos();
            self.rho[a][0] += c;
            self.rho[a][1] += s;
            for b in 0..3 {
                self.j[a][b][0] += m * v[b] * c;
                self.j[a][b][1] += m * v[b] * s;
            }
        }
    }

    /// `(structure, shear, longitudinal)` ratios of `n` spheres (module doc).
    pub fn ratios(&self, n: f64) -> (f64, f64, f64) {
        let abs2 = |z: [f64; 2]| z[0] * z[0] + z[1] * z[1];
        let structure = self.rho.iter().map(|z| abs2(*z) / n).sum::<f64>() / 3.0;
        let (mut shear, mut longitudinal) = (0.0, 0.0);
        for a in 0..3 {
            for b in 0..3 {
                let x = abs2(self.j[a][b]) / self.thermal[b];
                if a == b {
                    longitudinal += x;
                } else {
                    shear += x;
                }
            }
        }
        (structure, shear / 6.0, longitudinal / 3.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{Purpose, stream};
    use rand::RngExt;
    use rand_distr::StandardNormal;

    fn normal(rng: &mut crate::rng::Rng) -> f64 {
        rng.sample(StandardNormal)
    }

    /// Uncorrelated positions and velocities: every ratio averages to 1 (to 3 standard errors
    /// of the mean over the samples).
    #[test]
    fn uncorrelated_particles_give_one() {
        let mut rng = stream(7, 0, Purpose::Md, 0, 0);
        let (n, l, samples) = (500, 10.0, 400);
        let k = std::f64::consts::TAU / l;
        let mut acc = [[0.0; 2]; 3];
        for _ in 0..samples {
            let mut m = ModeSums::default();
            for _ in 0..n {
                let p = [
                    rng.random::<f64>() * l,
                    rng.random::<f64>() * l,
                    rng.random::<f64>() * l,
                ];
                let v = [normal(&mut rng), normal(&mut rng), normal(&mut rng)];
                m.add(k, p, v, 1.0);
            }
            let (s, sh, lo) = m.ratios(n as f64);
            for (a, x) in acc.iter_mut().zip([s, sh, lo]) {
                a[0] += x;
                a[1] += x * x;
            }
        }
        for a in acc {
            let mean = a[0] / samples as f64;
            let se = ((a[1] / samples as f64 - mean * mean) / samples as f64).sqrt();
            assert!((mean - 1.0).abs() < 3.0 * se, "{mean} +- {se}");
        }
    }

    /// A transverse sine flow `v_y = U sin(k x)` on top of thermal motion shows in the shear
    /// ratio: `|J|^2 = (N U/2)^2` over the thermal `N (1 + U^2/2)` for the one mode of six.
    #[test]
    fn a_shear_flow_is_seen() {
        let mut rng = stream(3, 1, Purpose::Md, 0, 0);
        let (n, l, u) = (20000, 10.0, 0.5);
        let k = std::f64::consts::TAU / l;
        let mut m = ModeSums::default();
        for i in 0..n {
            // a regular lattice in x removes the density noise
            let x = (i as f64 + 0.5) / n as f64 * l;
            let p = [x, rng.random::<f64>() * l, rng.random::<f64>() * l];
            let v = [
                normal(&mut rng),
                normal(&mut rng) + u * (k * x).sin(),
                normal(&mut rng),
            ];
            m.add(k, p, v, 1.0);
        }
        let (_, shear, _) = m.ratios(n as f64);
        let nf = n as f64;
        let want = (nf * u / 2.0).powi(2) / (nf * (1.0 + u * u / 2.0)) / 6.0;
        assert!(
            (shear - want).abs() < 0.05 * want + 2.0,
            "{shear} against {want}"
        );
    }
}
