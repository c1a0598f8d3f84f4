//! Self-diffusion beyond the first Sonine approximation: a Galerkin solution of the Boltzmann–Lorentz equation of a tagged particle, with exact matrix elements.
//!
//! Formulation (equivalent to the Chapman–Enskog route of the paper, eqs. `eq:forf1s` to
//! `eq:forD_final`). In the rescaled time `s` (`ds = nu0 dt`, `nu0 = g2 sigma^2 n v_T`) a tagged
//! particle's reduced state `(c, w)` is a stationary Markov process with generator
//!
//! ```text
//! HCS:         L psi = L_coll psi + (zeta~/2) c.grad_c psi + (zeta~_R/2) w.grad_w psi
//! white noise: L psi = L_coll psi - (J[c^2]/6) lap_c psi
//! ```
//!
//! where `L_coll psi(1) = int f(2) Theta |c12.e| [psi(1') - psi(1)]` is the Lorentz collision
//! operator and the HCS drift comes from measuring velocities in the decaying `v_T(t), w_T(t)`
//! (it is the paper's `-zeta T dD/dT` term: basis size 1 gives exactly its `-zeta/2`). Its
//! displacement is `x = l int c ds` with the constant `l = v_T / nu0`, so
//! `D / D_E = (8 sqrt(2 pi) / 9) int_0^inf <c(s).c(0)> ds` and the time integral is
//! `<c . h>` with `-L h = c`. The Galerkin solution in a basis `psi_1..psi_n` solves
//! `M x = rhs` with `M_ab = -<psi_a . L psi_b>`, `rhs_a = <psi_a . c>`, and
//! `D/D_E = (8 sqrt(2 pi)/9) rhs . x` (the paper's projection uses `M^T`, which gives the same
//! value). Averages are over the gas distribution: the Maxwellian, or eq. `eq:disfunc`
//! linearised in the cumulants like the Sonine theory.
//!
//! The basis, in order: `c, c x w, w (c.w), c w^2, c c^2` (all polar vectors; `c x w` is the
//! one that couples velocity and spin at first order in roughness).

use std::sync::OnceLock;

use super::moments::{
    KappaPoly, PointParams, collision_integrals, pair_after, pair_before, pair_weights,
    single_averages, single_weights,
};
use super::poly::{ParamPoly, Poly, SLOT_C, SLOT_W1, V3};
use super::sonine::{Lin, PointRates, energy_rates, lin_eval, lin_mul};
use super::{Coefficients, TheoryError, TheoryMode, closed, linalg};

/// Size of the full basis.
pub const MAX_BASIS: usize = 5;

/// The basis functions, in order, as short formulas.
pub const BASIS_NAMES: [&str; MAX_BASIS] = ["c", "c x w", "w (c.w)", "c w^2", "c c^2"];

/// Basis function `i` of a particle with reduced `c, w`.
fn basis(i: usize, c: &V3, w: &V3) -> V3 {
    match i {
        0 => c.clone(),
        1 => c.cross(w),
        2 => w.times(&c.dot(w)),
        3 => c.times(&w.norm2()),
        _ => c.times(&c.norm2()),
    }
}

/// Degrees of basis function `i` in `c` and in `w` (for the HCS rescaling drift).
fn degrees(i: usize) -> (f64, f64) {
    [(1.0, 0.0), (1.0, 1.0), (1.0, 2.0), (1.0, 2.0), (3.0, 0.0)][i]
}

/// Parameter-free parts of the matrix elements, per weight (Maxwellian, then cumulants).
struct Tables {
    /// `<psi_a . L_coll psi_b>`, symbolic in the collision parameters.
    collision: Vec<Vec<Vec<ParamPoly>>>,
    /// `<psi_a . psi_b>`.
    gram: [[Lin; MAX_BASIS]; MAX_BASIS],
    /// `<psi_a . lap_c psi_b>`.
    laplace: [[Lin; MAX_BASIS]; MAX_BASIS],
    /// `<psi_a . c>`.
    rhs: [Lin; MAX_BASIS],
}

fn to_lin(v: &[f64]) -> Lin {
    std::array::from_fn(|k| v[k])
}

fn tables() -> &'static Tables {
    static TABLES: OnceLock<Tables> = OnceLock::new();
    TABLES.get_or_init(|| {
        let before = pair_before();
        let after = pair_after(&before);
        let pw = pair_weights(&before);
        let sw = single_weights();
        let (c, w) = (V3::slots(SLOT_C), V3::slots(SLOT_W1));
        let test: Vec<V3> = (0..MAX_BASIS)
            .map(|a| basis(a, &before.c1, &before.w1))
            .collect();
        let delta: Vec<V3> = (0..MAX_BASIS)
            .map(|b| basis(b, &after.c1, &after.w1).sub(&test[b]))
            .collect();
        let collision = (0..MAX_BASIS)
            .map(|a| {
                (0..MAX_BASIS)
                    .map(|b| collision_integrals(&test[a].dot(&delta[b]), &pw))
                    .collect()
            })
            .collect();
        let single: Vec<V3> = (0..MAX_BASIS).map(|a| basis(a, &c, &w)).collect();
        let lap: Vec<V3> = single
            .iter()
            .map(|v| {
                V3(std::array::from_fn(|k| {
                    (0..3).fold(Poly::zero(), |acc, i| {
                        &acc + &v.0[k].derivative(SLOT_C + i).derivative(SLOT_C + i)
                    })
                }))
            })
            .collect();
        let avg = |p: &Poly| to_lin(&single_averages(p, &sw));
        Tables {
            collision,
            gram: std::array::from_fn(|a| std::array::from_fn(|b| avg(&single[a].dot(&single[b])))),
            laplace: std::array::from_fn(|a| std::array::from_fn(|b| avg(&single[a].dot(&lap[b])))),
            rhs: std::array::from_fn(|a| avg(&single[a].dot(&c))),
        }
    })
}

/// The Galerkin system of one point, with the gas state fixed.
struct System {
    matrix: [[f64; MAX_BASIS]; MAX_BASIS],
    rhs: [f64; MAX_BASIS],
}

/// Builds the full 5 x 5 system; smaller bases use its leading block (the basis is ordered).
fn system(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    gas: &Coefficients,
) -> Result<System, TheoryError> {
    closed::validate(eps, beta, q)?;
    let at = PointParams::new(eps, beta, q);
    let smooth = at.eta == 0.0;
    closed::validate_coefficients(gas)?;
    if !smooth && gas.r <= 0.0 {
        return Err(TheoryError::InvalidInput {
            name: "r",
            value: gas.r,
            allowed: "(0, inf)",
        });
    }
    let r = if smooth { 1.0 } else { gas.r };
    let kappa = (r / q).sqrt();
    let x: Lin = [1.0, gas.a20, gas.a02, gas.a11, 1.5 * gas.bbar];
    let t = tables();
    let (jc2, jw2) = energy_rates(&PointRates::new(eps, beta, q), r);
    let element = |a: usize, b: usize| {
        let coll: Lin =
            std::array::from_fn(|k| KappaPoly::collapse(&t.collision[a][b][k], &at).eval(kappa));
        let extra = match mode {
            TheoryMode::Hcs => {
                // (zeta~ d_c + zeta~_R d_w)/2 with zeta~ = -(2/3) J[c^2], zeta~_R = -(2/3) J[w^2]
                let (dc, dw) = degrees(b);
                let drift: Lin = std::array::from_fn(|k| -(dc * jc2[k] + dw * jw2[k]) / 3.0);
                lin_mul(&drift, &t.gram[a][b])
            }
            TheoryMode::Thermostat => lin_mul(&jc2.map(|v| -v / 6.0), &t.laplace[a][b]),
        };
        -lin_eval(&coll, &x) - lin_eval(&extra, &x)
    };
    let matrix = std::array::from_fn(|a| std::array::from_fn(|b| element(a, b)));
    Ok(System {
        matrix,
        rhs: std::array::from_fn(|a| lin_eval(&t.rhs[a], &x)),
    })
}

impl System {
    fn d_over_de(&self, n: usize) -> Result<f64, TheoryError> {
        let a = (0..n).flat_map(|i| self.matrix[i][..n].to_vec()).collect();
        let rhs = self.rhs[..n].to_vec();
        let x = linalg::solve(a, rhs, &format!("Galerkin system with {n} basis functions"))?;
        let d = 8.0 * (2.0 * std::f64::consts::PI).sqrt() / 9.0
            * x.iter().zip(&self.rhs).map(|(a, b)| a * b).sum::<f64>();
        if d.is_finite() && d > 0.0 {
            Ok(d)
        } else {
            Err(TheoryError::Singular {
                what: format!("Galerkin D/D_E = {d} with {n} basis functions"),
            })
        }
    }
}

/// `D/D_E` with the first `basis_size` (1..=5) basis functions, for a gas with temperature
/// ratio `gas.r` and cumulants `gas.a20, a02, a11, bbar` (zeros: the Maxwellian gas). For
/// smooth spheres (`beta = -1`) `gas.r` is ignored.
pub fn d_over_de(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    gas: &Coefficients,
    basis_size: usize,
) -> Result<f64, TheoryError> {
    if !(1..=MAX_BASIS).contains(&basis_size) {
        return Err(TheoryError::InvalidInput {
            name: "basis_size",
            value: basis_size as f64,
            allowed: "1..=5",
        });
    }
    system(mode, eps, beta, q, gas)?.d_over_de(basis_size)
}

/// `D/D_E` for every basis size 1..=5 (the convergence with the basis).
pub fn d_over_de_by_basis(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    gas: &Coefficients,
) -> Result<[f64; MAX_BASIS], TheoryError> {
    let s = system(mode, eps, beta, q, gas)?;
    let mut out = [0.0; MAX_BASIS];
    for (n, v) in out.iter_mut().enumerate() {
        *v = s.d_over_de(n + 1)?;
    }
    Ok(out)
}

/// The Maxwellian gas at the Maxwell temperature ratio of the mode (`r` is 0, i.e. unused,
/// for smooth spheres, where it is not defined).
pub fn maxwell_gas(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
) -> Result<Coefficients, TheoryError> {
    closed::validate(eps, beta, q)?;
    if beta == -1.0 {
        return Ok(Coefficients::default());
    }
    let r = match mode {
        TheoryMode::Hcs => closed::r_maxwell_hcs(eps, beta, q)?,
        TheoryMode::Thermostat => closed::r_maxwell_thermostat(beta, q)?,
    };
    Ok(Coefficients {
        r,
        ..Coefficients::default()
    })
}
