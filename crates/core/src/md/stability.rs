//! Critical box size of the homogeneous cooling state's shear and clustering instabilities (linearised Navier–Stokes hydrodynamics of the dilute gas, Enskog factor `g2` on every rate).
//!
//! **Shear (transverse) mode.** A transverse flow `u_perp(k)` of a cooling gas obeys
//! `m n du/dt = -eta k^2 u`; measured against the thermal speed, which falls at `zeta/2`, it
//! grows as `exp[(zeta/2 - eta k^2/(m n)) t]`. The box's smallest wavenumber `k_min = 2 pi/L`
//! is unstable when `k_min < k_perp_c`:
//!
//! ```text
//! k_perp_c^2 = m n zeta / (2 eta)
//! ```
//!
//! (Brey, Ruiz-Montero & Cubero, PRE 54, 3664 (1996); Garzó, PRE 72, 021106 (2005), dilute
//! limit; for rough spheres the doubly degenerate shear mode of Garzó, Santos & Kremer, PRE 97,
//! 052901 (2018)). With `nu0 = n T/eta0 = (16 sqrt(pi)/5) g2 n sigma^2 sqrt(T/m)` (`eta0` the
//! elastic smooth-sphere viscosity `5 sqrt(m T/pi) / (16 sigma^2 g2)`), `z = zeta/nu0` and
//! `eta = n T / (nu0 (nu_eta* - z/2))` (the Chapman–Enskog structure of the HCS, whose `-z/2` is
//! the cooling acting on `eta ~ sqrt(T)`):
//!
//! ```text
//! k_perp_c = (8/5) sqrt(2 pi) g2 n sigma^2 sqrt(z (nu_eta* - z/2)),   z = (5/3) zeta*
//! ```
//!
//! (`zeta*` in the paper's convention `zeta = 2 zeta*/tau_E`, so `T` and `L` drop out).
//!
//! `nu_eta*` is the collisional decay rate of the traceless translational stress
//! `<v v - v^2/3>` in units of `nu0`, first Sonine approximation in a two-temperature Maxwellian
//! (`T_r = r T`, cumulants neglected), the trial function of Kremer, Santos & Garzó, PRE 90,
//! 022205 (2014) for the shear viscosity. Derived here from the collision rule of PHYSICS.md
//! (only `v12` changes the stress; spin averages give `<(e x W)(e x W)> = (2R/(q m)) (1 - e e)`):
//!
//! ```text
//! nu_eta* = (a + b)(4 - a - b)/4 + b^2 r/(24 q),   a = 1 + eps,  b = 2 eta_t = q (1+beta)/(1+q)
//! ```
//!
//! It reduces to the smooth-sphere `(1+eps)(3-eps)/4` (Brey, Dufty, Kim & Santos, PRE 58, 4638
//! (1998), `a2 = 0`) and, for elastic perfectly rough spheres (`r = 1`, `z = 0`), to Pidduck's
//! viscosity `eta/eta0 = 6 (1+q)^2/(6 + 13 q)` (Chapman & Cowling, ch. 11; recovered by KSG 2014):
//! both are tests.
//!
//! **Clustering (heat) mode.** The longitudinal block `(delta n/n, delta T/T, u_par)` has a
//! real eigenvalue crossing 0 where its determinant vanishes, at
//!
//! ```text
//! k_par_c^2 = 3 n zeta / (4 (kappa - n mu/T))
//! ```
//!
//! (`kappa` the thermal conductivity, `mu` the density-gradient heat coefficient). The
//! rough-sphere `kappa, mu` of KSG 2014 are not implemented: the value given is the
//! **smooth-sphere reference** at the same `eps` (dilute, first Sonine with `a2 = 0`, BDKS 1998:
//! `nu_kappa* = (1+eps)(1 + 33(1-eps)/16)/3`, `kappa* = (2/3)/(nu_kappa* - 2 z)`,
//! `mu* = 2 z kappa*/(2 nu_kappa* - 3 z)`, `z = (5/12)(1 - eps^2)`):
//!
//! ```text
//! k_par_c = (16/5) sqrt(pi/5) g2 n sigma^2 sqrt(z / (kappa* - mu*))
//! ```
//!
//! Garzó, Santos & Kremer (2018, abstract) find the rough gas less unstable than the smooth one
//! at small and large roughness and more unstable at medium roughness (a window that closes
//! as inelasticity grows), so the reference is an estimate, not a bound. Below `eps ~ 0.33` the
//! reference's heat mode overtakes its shear mode as `kappa* - mu*` shrinks (0.11 at
//! `eps = 0.1`), where the first Sonine `kappa*, mu*` are least reliable. `L/L_c = k_c/k_min`.

use std::f64::consts::PI;

/// Reduced collision frequency of the traceless translational stress, `nu_eta*` (module doc).
pub fn nu_eta_star(eps: f64, beta: f64, q: f64, r: f64) -> f64 {
    let a = 1.0 + eps;
    let b = q * (1.0 + beta) / (1.0 + q);
    let spin = if b == 0.0 {
        0.0
    } else {
        b * b * r / (24.0 * q)
    };
    0.25 * (a + b) * (4.0 - a - b) + spin
}

/// Reduced shear viscosity `eta* = eta/eta0 = 1/(nu_eta* - z/2)` (`z = zeta/nu0`); `None`
/// where the first Sonine approximation gives no positive viscosity.
pub fn eta_star(eps: f64, beta: f64, q: f64, r: f64, z: f64) -> Option<f64> {
    let d = nu_eta_star(eps, beta, q, r) - 0.5 * z;
    (d > 0.0).then(|| 1.0 / d)
}

/// `z = zeta/nu0` from the paper's `zeta*` (`zeta = 2 zeta*/tau_E`, `tau_E = 3/(8 sqrt(pi) g2 n
/// sigma^2 sqrt(T/m))`).
pub fn z_from_zeta_star(zeta_star: f64) -> f64 {
    5.0 / 3.0 * zeta_star
}

/// Critical wavenumber of the shear mode, in units of `g2 n sigma^2`.
pub fn k_shear_reduced(eps: f64, beta: f64, q: f64, r: f64, zeta_star: f64) -> Option<f64> {
    let z = z_from_zeta_star(zeta_star);
    let e = eta_star(eps, beta, q, r, z)?;
    Some(8.0 / 5.0 * (2.0 * PI).sqrt() * (z.max(0.0) / e).sqrt())
}

/// Smooth-sphere `(kappa*, mu*)` of BDKS 1998 (dilute, first Sonine, `a2 = 0`); `None` where
/// the approximation gives no positive conductivity.
pub fn heat_coefficients_smooth(eps: f64) -> Option<(f64, f64)> {
    let z = 5.0 / 12.0 * (1.0 - eps * eps);
    let nu = (1.0 + eps) * (1.0 + 33.0 * (1.0 - eps) / 16.0) / 3.0;
    let d = nu - 2.0 * z;
    let dm = 2.0 * nu - 3.0 * z;
    (d > 0.0 && dm > 0.0).then(|| {
        let kappa = 2.0 / 3.0 / d;
        (kappa, 2.0 * z * kappa / dm)
    })
}

/// Critical wavenumber of the smooth-sphere heat (clustering) mode, in units of `g2 n sigma^2`.
pub fn k_cluster_smooth_reduced(eps: f64) -> Option<f64> {
    let z = 5.0 / 12.0 * (1.0 - eps * eps);
    let (kappa, mu) = heat_coefficients_smooth(eps)?;
    let d = kappa - mu;
    (d > 0.0).then(|| 16.0 / 5.0 * (PI / 5.0).sqrt() * (z / d).sqrt())
}

/// The box against the critical sizes.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CriticalSize {
    /// `2 pi / L`.
    pub k_min: f64,
    /// `g2 n sigma^2` (the unit of the reduced wavenumbers).
    pub k_unit: f64,
    pub nu_eta_star: f64,
    pub eta_star: Option<f64>,
    pub k_shear: Option<f64>,
    /// `L / L_c = k_c / k_min` of the shear mode (>= 1: unstable).
    pub l_over_lc_shear: Option<f64>,
    /// Smooth-sphere reference of the heat mode (module doc).
    pub k_cluster_smooth: Option<f64>,
    pub l_over_lc_cluster_smooth: Option<f64>,
    /// The `r` and `zeta*` used (the run's measured values).
    pub r: f64,
    pub zeta_star: f64,
}

/// The critical sizes of a cubic periodic box of side `box_len` holding `n` spheres of diameter
/// `sigma` per unit volume (Enskog factor `g2`), for a gas cooling at `zeta_star` with `r`.
#[allow(clippy::too_many_arguments)]
pub fn critical_size(
    eps: f64,
    beta: f64,
    q: f64,
    r: f64,
    zeta_star: f64,
    density: f64,
    sigma: f64,
    g2: f64,
    box_len: f64,
) -> CriticalSize {
    let k_min = 2.0 * PI / box_len;
    let k_unit = g2 * density * sigma * sigma;
    let r = if beta == -1.0 { 0.0 } else { r };
    let k_shear = k_shear_reduced(eps, beta, q, r, zeta_star).map(|k| k * k_unit);
    let k_cluster = k_cluster_smooth_reduced(eps).map(|k| k * k_unit);
    CriticalSize {
        k_min,
        k_unit,
        nu_eta_star: nu_eta_star(eps, beta, q, r),
        eta_star: eta_star(eps, beta, q, r, z_from_zeta_star(zeta_star)),
        k_shear,
        l_over_lc_shear: k_shear.map(|k| k / k_min),
        k_cluster_smooth: k_cluster,
        l_over_lc_cluster_smooth: k_cluster.map(|k| k / k_min),
        r,
        zeta_star,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_viscosity_frequency_is_bdks() {
        // BDKS 1998, a2 = 0: nu_eta* = (1 + eps)(3 - eps)/4 (1 for elastic spheres: eta0)
        for eps in [1.0, 0.9, 0.5, 0.1] {
            let want = (1.0 + eps) * (3.0 - eps) / 4.0;
            assert!((nu_eta_star(eps, -1.0, 0.4, 1.0) - want).abs() < 1e-15);
        }
    }

    /// `nu_eta*` from the collision rule itself (`model::collide_rough`), by Monte Carlo over
    /// Maxwellian pairs (`T/m = 1`, spins `<s^2> = 3 r/q` per sphere) and contact vectors:
    /// `nu_eta* = -(5 sqrt(pi)/64) E[|u.e| Psi(u) : (u'u' - uu)] / 10`, `Psi(u) = u u - u^2/3`
    /// (the linear response of the traceless stress, module doc); within 4 Monte Carlo
    /// standard errors.
    #[test]
    fn viscosity_frequency_from_the_collision_rule() {
        use crate::model::{Material, collide_rough};
        use crate::rng::{Purpose, stream};
        use rand::RngExt;
        use rand_distr::StandardNormal;
        for (k, (eps, beta, q, r)) in [
            (1.0, -1.0, 0.4, 0.0),
            (0.5, 0.9, 0.4, 0.6),
            (0.9, 0.0, 0.25, 1.7),
            (0.2, -0.5, 2.0 / 3.0, 0.3),
        ]
        .into_iter()
        .enumerate()
        {
            let mat = Material::new(eps, beta, q).unwrap();
            let mut rng = stream(13, k as u64, Purpose::Md, 0, 0);
            let mut g = |sd: f64| -> [f64; 3] {
                let mut x = [0.0; 3];
                for c in &mut x {
                    *c = sd * rng.sample::<f64, _>(StandardNormal);
                }
                x
            };
            let n = 400_000;
            let (mut sum, mut sum2) = (0.0, 0.0);
            for _ in 0..n {
                let (mut v1, mut v2) = (g(1.0), g(1.0));
                let (mut s1, mut s2) = (g((r / q).sqrt()), g((r / q).sqrt()));
                let mut e = g(1.0);
                let ne = e.iter().map(|x| x * x).sum::<f64>().sqrt();
                e = e.map(|x| x / ne);
                let u: [f64; 3] = std::array::from_fn(|i| v1[i] - v2[i]);
                let un: f64 = (0..3).map(|i| u[i] * e[i]).sum();
                if un > 0.0 {
                    e = e.map(|x| -x);
                }
                collide_rough(&mat, e, &mut v1, &mut v2, &mut s1, &mut s2);
                let w: [f64; 3] = std::array::from_fn(|i| v1[i] - v2[i]);
                let u2: f64 = u.iter().map(|x| x * x).sum();
                let mut x = 0.0;
                for i in 0..3 {
                    for j in 0..3 {
                        let psi = u[i] * u[j] - if i == j { u2 / 3.0 } else { 0.0 };
                        x += psi * (w[i] * w[j] - u[i] * u[j]);
                    }
                }
                let x = un.abs() * x / 10.0;
                sum += x;
                sum2 += x * x;
            }
            let mean = sum / n as f64;
            let se = ((sum2 / n as f64 - mean * mean) / n as f64).sqrt();
            let c = -5.0 * PI.sqrt() / 64.0;
            let (got, err) = (c * mean, c.abs() * se);
            let want = nu_eta_star(eps, beta, q, r);
            println!(
                "eps {eps} beta {beta} q {q} r {r}: MC {got:.5} +- {err:.5}, formula {want:.5}"
            );
            assert!(
                (got - want).abs() < 4.0 * err,
                "{got} +- {err} against {want}"
            );
        }
    }

    #[test]
    fn pidduck_viscosity() {
        // Chapman & Cowling: elastic perfectly rough spheres eta/eta0 = 6 (1+q)^2 / (6 + 13 q)
        for q in [0.1, 0.4, 2.0 / 3.0] {
            let want = 6.0 * (1.0 + q) * (1.0 + q) / (6.0 + 13.0 * q);
            let got = eta_star(1.0, 1.0, q, 1.0, 0.0).unwrap();
            assert!((got - want).abs() < 1e-14, "q = {q}: {got} against {want}");
        }
    }

    #[test]
    fn elastic_gas_is_never_unstable() {
        let c = critical_size(1.0, 1.0, 0.4, 1.0, 0.0, 1e-3, 1.0, 1.0, 1e6);
        assert_eq!(c.l_over_lc_shear, Some(0.0));
        assert_eq!(c.l_over_lc_cluster_smooth, Some(0.0));
    }

    #[test]
    fn shear_growth_rate_vanishes_at_the_critical_wavenumber() {
        // physical units: zeta = 2 zeta*/tau_E, eta from eta*; zeta/2 = eta k_c^2/(m n)
        let (eps, beta, q, r, zs) = (0.5, 0.3, 0.4, 0.7, 0.2);
        let (n, sigma, g2, m, t) = (0.01, 1.3, 1.05, 2.0, 3.0);
        let c = critical_size(eps, beta, q, r, zs, n, sigma, g2, 100.0);
        let tau_e = 3.0 / (8.0 * g2 * n * sigma * sigma * (PI * t / m).sqrt());
        let zeta = 2.0 * zs / tau_e;
        let eta0 = 5.0 * (m * t / PI).sqrt() / (16.0 * sigma * sigma * g2);
        let eta = eta0 * c.eta_star.unwrap();
        let k = c.k_shear.unwrap();
        assert!((0.5 * zeta - eta * k * k / (m * n)).abs() < 1e-12 * zeta);
    }

    #[test]
    fn smooth_shear_mode_drives_before_clustering() {
        // dilute smooth spheres: k_perp_c > k_par_c (the shear mode is unstable first, BDKS
        // 1998; Brey, Ruiz-Montero & Cubero 1999)
        for eps in [0.9, 0.7, 0.5] {
            let zs = (1.0 - eps * eps) / 4.0;
            let ks = k_shear_reduced(eps, -1.0, 0.4, 0.0, zs).unwrap();
            let kc = k_cluster_smooth_reduced(eps).unwrap();
            assert!(ks > kc, "eps = {eps}: {ks} {kc}");
        }
    }
}
