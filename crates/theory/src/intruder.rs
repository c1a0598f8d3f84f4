//! Theory of an intruder (impurity) in the tracer limit: the Maxwellian two-temperature `T0/T`,
//! `R0/T`, the first-Sonine `D0`, the collision frequency `nu01` and the JSON block of these
//! (PHYSICS.md, *Intruders*). The Galerkin `D0` is [`galerkin`] (file `intruder_galerkin.rs`);
//! [`intruder_block`] gathers all of it as JSON keys for a run's `theory` object.
//!
//! Conventions. Gas `m = 1`, `sigma = 1`, `T = 1`, `g2 n sigma^2 = 1`; the intruder is a
//! [`IntruderMaterial`] (`m0 = mass_ratio`, `sigma0 = size_ratio`, `q0`, `eps0`, `beta0` against
//! the gas). Time is counted in gas collision times: rates are divided by the gas particle's
//! Maxwellian collision frequency `nu = 4 sqrt(pi) g2 n sigma^2 sqrt(T/m)` (PHYSICS.md's
//! `1/tau_c`). With `theta = T0/T`, `rho = R0/T`, `mu = m/(m0 + m)`, `X = theta + m0`,
//! `Y = rho/q0 + m0 r/q` (`r = R/T` of the gas), the per-collision energy changes are
//! PHYSICS.md's (re-derived here: the collision-weighted `<g_n^2> = <g_t^2> = 2 X/m0`, the spin
//! part of `<|g_ct|^2>` is `2 Y/m0`, and `v0 = (T0/X) g + U` with `U` independent of `g`):
//!
//! ```text
//! <dE_tr>  = -4 mu (a01 + eta01) theta + 4 mu^2 [ (a01^2 + eta01^2) X + eta01^2 Y ]
//! <dE_rot> = -4 mu eta01 rho/q0 + (4 mu^2 eta01^2 / q0) (X + Y)
//! ```
//!
//! and `nu01/nu = (sigma01/sigma)^2 sqrt((theta/m0 + 1)/2)`. In gas collision times:
//!
//! * HCS: `d theta/ds = (2/3)(nu01/nu) <dE_tr> + zeta' theta`,
//!   `d rho/ds = (2/3)(nu01/nu) <dE_rot> + zeta' rho`, with `zeta' = zeta/nu = (4/3) zeta*`
//!   (`zeta*` of eq. `eq:psi_tr`; the gas cools as `dT/dt = -zeta T`).
//! * White noise: the gas is steady with `m chi^2 = zeta T`; the intruder's translation gains
//!   `dT0/dt|noise = m0 chi0^2`, i.e. `h zeta T` with `h = 1` (equal power, `chi0^2 = chi^2 m/m0`),
//!   `h = m0/m` (same kicks) or `h = 0` (none):
//!   `d theta/ds = (2/3)(nu01/nu) <dE_tr> + h zeta'`, `d rho/ds = (2/3)(nu01/nu) <dE_rot>`.
//!
//! The stationary point is found as PHYSICS.md says: the equations are integrated in rescaled
//! time from `T0 = T, R0 = R` (adaptive Bogacki–Shampine steps in `ln theta, ln rho`, so no
//! iterate can become negative: no spurious roots with `R0 < 0`), then polished with Newton.
//! The gas's `r` and `zeta*` are its Maxwell values (`closed::r_maxwell_hcs` or
//! `closed::r_maxwell_thermostat`, `closed::zeta_star` with zero cumulants) unless given
//! coefficients replace them (their `r` and `zeta*`; the intruder–gas collisions are still
//! evaluated with Maxwellians).
//!
//! Special cases. A smooth intruder (`beta0 = -1`) never changes its spin: only `T0/T` is
//! defined (`R0` keeps its initial value). A smooth gas (`beta = -1`) has no rotational
//! temperature of its own (its spins keep their initial values): a smooth intruder in it is fine,
//! a rough one is `NotDefined` (its energy balance involves the gas's `R`). A stationary point
//! with `T0/T` or `R0/T` above [`NEAR_CRITICAL`] is flagged `near_critical`: heavy intruders
//! with weak spin coupling (e.g. `m0/m >= 4` at `beta = 0`), and very heavy ones in the HCS,
//! sit near the rotational (translational) analogue of the Santos–Dufty heavy-impurity
//! transition, where the Maxwellian theory is not trustworthy (PHYSICS.md).
//!
//! First Sonine (PHYSICS.md): `D0 = (T0/m0) / (nu_D - zeta/2)` in the HCS and `(T0/m0)/nu_D`
//! under white noise (the kicks are uncorrelated with the velocity and leave the velocity
//! autocorrelation's decay rate alone), `nu_D tau_E = sqrt(2) mu (a01 + eta01)
//! (sigma01/sigma)^2 sqrt(theta/m0 + 1)`, so in units of the gas's `D_E = (T/m) tau_E`:
//! `D0/D_E = (theta/m0) / (sqrt(2) mu (a01 + eta01) (sigma01/sigma)^2 sqrt(theta/m0 + 1) - zeta*)`
//! (no `zeta*` under white noise). For the identical intruder this is eq. `eq:D_rough`
//! (`eq:D_termo`) with zero cumulants, term by term.

use serde_json::{Map, Value, json};

#[path = "intruder_galerkin.rs"]
pub mod galerkin;

use super::{Coefficients, TheoryError, TheoryMode, closed};
use crate::model::{IntruderMaterial, IntruderNoise, Material};

/// `T0/T` or `R0/T` above which the stationary point is flagged as near critical.
pub const NEAR_CRITICAL: f64 = 50.0;

/// The gas the intruder is immersed in: its `r` (`None` for smooth spheres) and `zeta*`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct GasState {
    pub r: Option<f64>,
    pub zeta_star: f64,
}

/// The gas of the mode: Maxwell `r` and `zeta*`, or the given coefficients' (`r` ignored for
/// smooth spheres).
pub fn gas_state(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    given: Option<&Coefficients>,
) -> Result<GasState, TheoryError> {
    closed::validate(eps, beta, q)?;
    let smooth = beta == -1.0;
    let coeffs = match given {
        Some(c) => {
            closed::validate_coefficients(c)?;
            if !smooth && c.r <= 0.0 {
                return Err(TheoryError::InvalidInput {
                    name: "r",
                    value: c.r,
                    allowed: "(0, inf)",
                });
            }
            *c
        }
        None if smooth => Coefficients::default(),
        None => Coefficients {
            r: match mode {
                TheoryMode::Hcs => closed::r_maxwell_hcs(eps, beta, q)?,
                TheoryMode::Thermostat => closed::r_maxwell_thermostat(beta, q)?,
            },
            ..Coefficients::default()
        },
    };
    let zs = closed::zeta_star(
        eps,
        beta,
        q,
        &Coefficients {
            r: if smooth { 0.0 } else { coeffs.r },
            ..coeffs
        },
    )?;
    // zeta* is a sum of terms of order one: an elastic gas gives round-off (~1e-17), which the
    // same-kicks heating m0 zeta* would amplify by m0 (up to 1e4): take it as exactly zero
    let zs = if zs.abs() < 1e-14 { 0.0 } else { zs };
    Ok(GasState {
        r: (!smooth).then_some(coeffs.r),
        zeta_star: zs,
    })
}

/// Re-derives the intruder's pair constants against the gas `(eps, beta, q)` (so that the
/// public fields of `im` cannot be inconsistent with the gas) and checks the ranges.
pub fn checked_material(
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
) -> Result<IntruderMaterial, TheoryError> {
    closed::validate(eps, beta, q)?;
    let as_theory = |e: crate::model::MaterialError| TheoryError::InvalidInput {
        name: e.field,
        value: e.value,
        allowed: e.allowed,
    };
    let gas = Material::new(eps, beta, q).map_err(as_theory)?;
    IntruderMaterial::new(&gas, im.mass_ratio, im.size_ratio, im.q0, im.eps0, im.beta0)
        .map_err(as_theory)
}

/// The Maxwellian two-temperature state of the intruder.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Temperatures {
    /// `T0/T`.
    pub t0_over_t: f64,
    /// `R0/T` (`None`: smooth intruder).
    pub r0_over_t: Option<f64>,
    /// `R0/R` (`None`: smooth intruder, or a gas without `r`).
    pub r0_over_r: Option<f64>,
    /// `r0 = R0/T0` (`None`: smooth intruder).
    pub r0: Option<f64>,
    /// The gas it was solved in.
    pub gas: GasState,
    /// `T0/T` or `R0/T` above [`NEAR_CRITICAL`]: the Maxwellian theory is not trustworthy.
    pub near_critical: bool,
    /// Why `near_critical` is set.
    pub near_critical_reason: Option<String>,
    /// Rescaled time (gas collisions per particle) the integration took to settle.
    pub settling_time: f64,
}

/// The balance equations in gas collision times (module docs).
struct Balance {
    mode: TheoryMode,
    m0: f64,
    mu: f64,
    a: f64,
    e: f64,
    q0: f64,
    cs: f64,
    /// `m0 r/q` (0 for a smooth gas).
    gas_spin: f64,
    /// `zeta/nu = (4/3) zeta*`.
    zeta: f64,
    /// Noise heating of translation over `zeta T` (thermostat only).
    heat: f64,
}

impl Balance {
    fn nu(&self, theta: f64) -> f64 {
        (2.0 / 3.0) * self.cs * ((theta / self.m0 + 1.0) / 2.0).sqrt()
    }

    /// `(d theta/ds, d rho/ds)`.
    fn rates(&self, theta: f64, rho: f64) -> (f64, f64) {
        let (mu, a, e, q0) = (self.mu, self.a, self.e, self.q0);
        let x = theta + self.m0;
        let y = rho / q0 + self.gas_spin;
        let etr = -4.0 * mu * (a + e) * theta + 4.0 * mu * mu * ((a * a + e * e) * x + e * e * y);
        let erot = -4.0 * mu * e * rho / q0 + 4.0 * mu * mu * e * e / q0 * (x + y);
        let nu = self.nu(theta);
        match self.mode {
            TheoryMode::Hcs => (nu * etr + self.zeta * theta, nu * erot + self.zeta * rho),
            TheoryMode::Thermostat => (nu * etr + self.heat * self.zeta, nu * erot),
        }
    }

    /// The rates of `(ln theta, ln rho)`; `rough = false` ignores the spin.
    fn log_rates(&self, u: [f64; 2], rough: bool) -> [f64; 2] {
        let (theta, rho) = (u[0].exp(), if rough { u[1].exp() } else { 0.0 });
        let (ft, fr) = self.rates(theta, rho);
        [ft / theta, if rough { fr / rho } else { 0.0 }]
    }
}

/// Central-difference Jacobian of the log rates.
fn jacobian(b: &Balance, u: [f64; 2], rough: bool) -> [[f64; 2]; 2] {
    let n = if rough { 2 } else { 1 };
    let mut jac = [[0.0; 2]; 2];
    for j in 0..n {
        let h = 1e-6 * (1.0 + u[j].abs());
        let (mut up, mut dn) = (u, u);
        up[j] += h;
        dn[j] -= h;
        let (fp, fm) = (b.log_rates(up, rough), b.log_rates(dn, rough));
        for (i, row) in jac.iter_mut().enumerate().take(n) {
            row[j] = (fp[i] - fm[i]) / (2.0 * h);
        }
    }
    jac
}

/// The Newton step `J^-1 F` of the log rates at `u` (non-finite when `J` is singular).
fn newton_step(b: &Balance, u: [f64; 2], rough: bool) -> [f64; 2] {
    let f0 = b.log_rates(u, rough);
    let jac = jacobian(b, u, rough);
    if rough {
        let det = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
        [
            (f0[0] * jac[1][1] - f0[1] * jac[0][1]) / det,
            (jac[0][0] * f0[1] - jac[1][0] * f0[0]) / det,
        ]
    } else {
        [f0[0] / jac[0][0], 0.0]
    }
}

fn run_away(what: String) -> TheoryError {
    TheoryError::RunAway { what }
}

/// Integrates `d(ln theta, ln rho)/ds` from `u` (adaptive Bogacki–Shampine 3(2), local error
/// 1e-8) until the rates are below `1e-8` per collision or the linearised distance to the
/// stationary point, the Newton step `|J^-1 F|`, is below 1e-3 (checked every 5 steps: near a
/// stiff stationary point the explicit steps jitter at the stability limit, near a critical one
/// they crawl); Newton then finishes. Returns the end point and the time taken.
fn integrate(b: &Balance, mut u: [f64; 2], rough: bool) -> Result<([f64; 2], f64), TheoryError> {
    let f = |u: [f64; 2]| b.log_rates(u, rough);
    let norm = |v: [f64; 2]| v[0].abs().max(v[1].abs());
    let mut k1 = f(u);
    if !(k1[0].is_finite() && k1[1].is_finite()) {
        return Err(run_away(format!(
            "non-finite balance rates {k1:?} at the start"
        )));
    }
    // the first step resolves the fastest initial rate (light, large intruders relax in a
    // fraction of a gas collision)
    let (mut s, mut h) = (0.0, 1e-2 / norm(k1).max(1.0));
    for step in 0..200_000 {
        if norm(k1) < 1e-8 {
            return Ok((u, s));
        }
        if step % 5 == 4 && norm(newton_step(b, u, rough)) < 1e-3 {
            return Ok((u, s));
        }
        let at = |k: [f64; 2], c: f64| [u[0] + c * h * k[0], u[1] + c * h * k[1]];
        let k2 = f(at(k1, 0.5));
        let k3 = f(at(k2, 0.75));
        let next: [f64; 2] =
            std::array::from_fn(|i| u[i] + h * (2.0 * k1[i] + 3.0 * k2[i] + 4.0 * k3[i]) / 9.0);
        let k4 = f(next);
        let err: f64 = (0..2)
            .map(|i| (h * (-5.0 * k1[i] / 72.0 + k2[i] / 12.0 + k3[i] / 9.0 - k4[i] / 8.0)).abs())
            .fold(
                0.0,
                |a: f64, b: f64| if b.is_nan() { f64::NAN } else { a.max(b) },
            );
        let finite = next.iter().chain(&k4).all(|x| x.is_finite());
        if !(err.is_finite() && finite) {
            h *= 0.25;
            if h < 1e-12 {
                return Err(run_away("the temperature balance diverged".into()));
            }
            continue;
        }
        let tol = 1e-8;
        if err <= tol {
            s += h;
            u = next;
            k1 = k4;
            if u[0].abs() > 300.0 || u[1].abs() > 300.0 {
                return Err(run_away(format!(
                    "T0/T or R0/T left [1e-130, 1e130] (ln = {:?}): no stationary state",
                    u
                )));
            }
        }
        let grow = 0.9 * (tol / err.max(1e-300)).powf(1.0 / 3.0);
        h *= grow.clamp(0.2, 5.0);
    }
    Err(run_away(format!(
        "the temperature balance did not settle in 200000 steps (rates {k1:?})"
    )))
}

/// Newton on the log rates from `u` (steps capped at 0.5 in the logarithms), to round-off.
/// Returns the root and whether it is an attractor of the balance (Jacobian with negative
/// trace and positive determinant).
fn polish(b: &Balance, mut u: [f64; 2], rough: bool) -> Result<([f64; 2], bool), TheoryError> {
    let mut converged = false;
    for _ in 0..100 {
        let mut step = newton_step(b, u, rough);
        let size = step[0].abs().max(step[1].abs());
        if !size.is_finite() {
            break;
        }
        if size > 0.5 {
            step = step.map(|s| s * 0.5 / size);
        }
        u = [u[0] - step[0], u[1] - step[1]];
        if size < 1e-13 {
            converged = true;
            break;
        }
    }
    // where the rates are large (light, large intruders: ~1e5 per collision) round-off keeps
    // the Newton steps above 1e-13; a remaining step below 1e-10 is a relative error of 1e-10
    let last = newton_step(b, u, rough);
    let small = last.iter().all(|x| x.abs() < 1e-10); // false for NaN
    if !converged && !small {
        return Err(run_away(format!(
            "Newton did not converge on the temperature balance (step {last:?} at ln = {u:?})"
        )));
    }
    let jac = jacobian(b, u, rough);
    let stable = if rough {
        jac[0][0] + jac[1][1] < 0.0 && jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0] > 0.0
    } else {
        jac[0][0] < 0.0
    };
    Ok((u, stable))
}

/// The intruder's Maxwellian `T0/T`, `R0/T` of the mode (module docs). `noise` matters only
/// under the thermostat; `given` replaces the gas's Maxwell `r` and `zeta*`.
pub fn temperatures(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
) -> Result<Temperatures, TheoryError> {
    let im = checked_material(eps, beta, q, im)?;
    let gas = gas_state(mode, eps, beta, q, given)?;
    let rough = !im.is_smooth();
    if rough && gas.r.is_none() {
        return Err(TheoryError::NotDefined {
            quantity: "intruder temperatures",
            reason: "a rough intruder (beta0 > -1) in a smooth gas (beta = -1): the gas's spins \
                     keep their initial values, so the intruder's energy balance has no defined \
                     gas rotational temperature"
                .into(),
        });
    }
    let m0 = im.mass_ratio;
    let r = gas.r.unwrap_or(0.0);
    let b = Balance {
        mode,
        m0,
        mu: 1.0 / (1.0 + m0),
        a: im.a01,
        e: im.eta01,
        q0: im.q0,
        cs: im.cross_section,
        gas_spin: m0 * r / q,
        zeta: 4.0 / 3.0 * gas.zeta_star,
        heat: match noise {
            IntruderNoise::EqualPower => 1.0,
            IntruderNoise::SameKicks => m0,
            IntruderNoise::None => 0.0,
        },
    };
    let start = [0.0, if rough { r.ln() } else { 0.0 }];
    let (u, settling_time) = integrate(&b, start, rough)?;
    let (u, stable) = polish(&b, u, rough)?;
    if !stable {
        return Err(run_away(format!(
            "the stationary point at ln(T0/T, R0/T) = {u:?} is not an attractor of the balance"
        )));
    }
    let theta = u[0].exp();
    let rho = rough.then(|| u[1].exp());
    if !(theta.is_finite() && theta > 0.0 && rho.is_none_or(|x| x.is_finite() && x > 0.0)) {
        return Err(run_away(format!(
            "the stationary point is not physical: T0/T = {theta}, R0/T = {rho:?}"
        )));
    }
    let big = |name: &str, v: f64| {
        (v > NEAR_CRITICAL).then(|| {
            format!(
                "{name} = {v:.4e} > {NEAR_CRITICAL}: near the heavy-intruder critical point \
                 (PHYSICS.md: the rotational/translational analogue of the Santos-Dufty \
                 transition), where the Maxwellian two-temperature theory is not trustworthy; \
                 it settled after {settling_time:.0} gas collisions per particle"
            )
        })
    };
    let reason = [big("T0/T", theta), rho.and_then(|x| big("R0/T", x))]
        .into_iter()
        .flatten()
        .collect::<Vec<_>>();
    Ok(Temperatures {
        t0_over_t: theta,
        r0_over_t: rho,
        r0_over_r: rho.and_then(|x| gas.r.map(|r| x / r)),
        r0: rho.map(|x| x / theta),
        gas,
        near_critical: !reason.is_empty(),
        near_critical_reason: (!reason.is_empty()).then(|| reason.join("; ")),
        settling_time,
    })
}

/// `nu01/nu` at `T0/T = theta`: `(sigma01/sigma)^2 sqrt((theta/m0 + 1)/2)`.
pub fn nu01_over_nu_at(im: &IntruderMaterial, theta: f64) -> f64 {
    im.cross_section * ((theta / im.mass_ratio + 1.0) / 2.0).sqrt()
}

/// The intruder's Maxwellian collision frequency over the gas particle's, at the Maxwellian
/// `T0/T` of the mode.
pub fn nu01_over_nu(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
) -> Result<f64, TheoryError> {
    let t = temperatures(mode, eps, beta, q, im, noise, given)?;
    Ok(nu01_over_nu_at(
        &checked_material(eps, beta, q, im)?,
        t.t0_over_t,
    ))
}

/// First-Sonine `D0/D_E` (`D_E` the gas's Enskog value) at `T0/T = theta` in a gas with
/// reduced cooling rate `zeta_star` (module docs).
pub fn d0_over_de_sonine_at(
    mode: TheoryMode,
    im: &IntruderMaterial,
    theta: f64,
    zeta_star: f64,
) -> Result<f64, TheoryError> {
    let m0 = im.mass_ratio;
    let nu_d = 2f64.sqrt() / (1.0 + m0)
        * (im.a01 + im.eta01)
        * im.cross_section
        * (theta / m0 + 1.0).sqrt();
    let den = match mode {
        TheoryMode::Hcs => nu_d - zeta_star,
        TheoryMode::Thermostat => nu_d,
    };
    if den.is_finite() && den > 0.0 {
        Ok(theta / m0 / den)
    } else {
        Err(TheoryError::Singular {
            what: format!("first-Sonine D0: nu_D - zeta/2 = {den} (units 1/tau_E) is not positive"),
        })
    }
}

/// First-Sonine `D0/D_E` with the Maxwellian `T0/T` of the mode.
pub fn d0_over_de_sonine(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
) -> Result<f64, TheoryError> {
    let t = temperatures(mode, eps, beta, q, im, noise, given)?;
    d0_over_de_sonine_at(
        mode,
        &checked_material(eps, beta, q, im)?,
        t.t0_over_t,
        t.gas.zeta_star,
    )
}

/// The gas's first-Sonine `D/D_E` of the mode: `closed::d_rough` (HCS) or `closed::d_thermo`,
/// with zero cumulants at the Maxwell `r`, or with the given coefficients.
pub fn gas_d_over_de_sonine(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    given: Option<&Coefficients>,
) -> Result<f64, TheoryError> {
    let gas = gas_state(mode, eps, beta, q, given)?;
    let c = match given {
        Some(c) => Coefficients {
            r: gas.r.unwrap_or(0.0),
            ..*c
        },
        None => Coefficients {
            r: gas.r.unwrap_or(0.0),
            ..Coefficients::default()
        },
    };
    match mode {
        TheoryMode::Hcs => closed::d_rough(eps, beta, q, &c),
        TheoryMode::Thermostat => closed::d_thermo(eps, beta, q, c.a20),
    }
}

/// First-Sonine `D0/D`: [`d0_over_de_sonine`] over [`gas_d_over_de_sonine`] (exactly 1 for the
/// identical intruder without given coefficients; with given cumulants the gas's `D` carries
/// them and the intruder's Maxwellian `D0` does not).
pub fn d0_over_d_sonine(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
) -> Result<f64, TheoryError> {
    let d0 = d0_over_de_sonine(mode, eps, beta, q, im, noise, given)?;
    Ok(d0 / gas_d_over_de_sonine(mode, eps, beta, q, given)?)
}

/// Collects the block's values, formulas and reasons (block.rs's style, but an undefined value
/// is present as `null` and its reason is under `missing`).
struct Builder {
    values: Map<String, Value>,
    formulas: Map<String, Value>,
    missing: Map<String, Value>,
}

impl Builder {
    fn put<T: Into<Value>>(&mut self, key: &str, formula: &str, v: Result<T, TheoryError>) {
        self.formulas.insert(key.into(), formula.into());
        let v = v.map(Into::into);
        let v = match v {
            Ok(Value::Number(n)) if !n.as_f64().is_some_and(f64::is_finite) => {
                Err(format!("non-finite value {n}"))
            }
            Ok(v) => Ok(v),
            Err(e) => Err(e.to_string()),
        };
        match v {
            Ok(v) if !v.is_null() => {
                self.values.insert(key.into(), v);
            }
            Ok(_) => {
                self.values.insert(key.into(), Value::Null);
            }
            Err(why) => {
                self.values.insert(key.into(), Value::Null);
                self.missing.insert(key.into(), why.into());
            }
        }
    }

    fn number(&mut self, key: &str, formula: &str, v: Result<f64, TheoryError>) {
        let v = v.and_then(|x| {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(TheoryError::RunAway {
                    what: format!("non-finite value {x}"),
                })
            }
        });
        self.put(key, formula, v);
    }

    fn finish(mut self) -> Value {
        self.values
            .insert("formulas".into(), Value::Object(self.formulas));
        self.values
            .insert("missing".into(), Value::Object(self.missing));
        Value::Object(self.values)
    }
}

/// The intruder's `theory` keys for one point, to be merged into a run's `theory` object:
/// `T0_over_T_maxwell`, `R0_over_R_maxwell`, `R0_over_T_maxwell`, `r0_maxwell`,
/// `intruder_near_critical` (bool) and `intruder_near_critical_reason`, `D0_over_DE_sonine`,
/// `D0_over_D_sonine`, `D0_over_D_galerkin` with `_by_order`, `_truncation` and
/// `_convergence`, `intruder_mimicry_mass_ratio`, `nu01_over_nu_maxwell`, `intruder_gas`
/// (the gas's `r` and `zeta*` used), `intruder_noise` (thermostat only), plus `formulas`
/// (key -> formula or convention) and `missing` (key -> why it is `null`). Never NaN: what is
/// not defined is `null` with its reason. `gas_coefficients` replaces the gas's Maxwell `r` and
/// `zeta*` (and its first-Sonine and Galerkin `D`) by the given ones.
pub fn intruder_block(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    gas_coefficients: Option<&Coefficients>,
) -> Value {
    let mut b = Builder {
        values: Map::new(),
        formulas: Map::new(),
        missing: Map::new(),
    };
    let given = gas_coefficients;
    let checked = checked_material(eps, beta, q, im);
    let temps = checked
        .clone()
        .and_then(|_| temperatures(mode, eps, beta, q, im, noise, given));
    let t = |f: fn(&Temperatures) -> Option<f64>, why: &str| {
        temps.clone().and_then(|t| {
            f(&t).ok_or_else(|| TheoryError::NotDefined {
                quantity: "intruder rotational temperature",
                reason: why.into(),
            })
        })
    };
    let smooth_why = "smooth intruder (beta0 = -1): its spin never changes, R0 keeps its initial \
                      value";
    let gas_source = if given.is_some() {
        "the given gas coefficients' r and zeta*"
    } else {
        "the gas's Maxwell r and zeta* (zero cumulants)"
    };
    let balance = match (mode, noise) {
        (TheoryMode::Hcs, _) => "HCS: stationary T0/T, R0/T of the Maxwellian two-temperature \
                                 balance (PHYSICS.md Intruders) relative to the gas's cooling"
            .to_string(),
        (TheoryMode::Thermostat, n) => format!(
            "white noise, intruder noise {}: stationary T0/T, R0/T of the Maxwellian \
             two-temperature balance with the intruder heated by dT0/dt = {} (the gas: m chi^2 \
             = zeta T)",
            n.name(),
            match n {
                IntruderNoise::EqualPower => "m chi^2 = zeta T (kicks of variance chi^2 m/m0)",
                IntruderNoise::SameKicks => "m0 chi^2 = (m0/m) zeta T (kicks of variance chi^2)",
                IntruderNoise::None => "0 (no kicks)",
            }
        ),
    };
    let balance = format!(
        "{balance}; integrated in rescaled time from T0 = T, R0 = R, polished by Newton; gas: \
         {gas_source}"
    );
    b.number(
        "T0_over_T_maxwell",
        &balance,
        temps.clone().map(|t| t.t0_over_t),
    );
    b.number(
        "R0_over_R_maxwell",
        &format!("R0/R of the same balance (R = r T of the gas); {balance}"),
        temps.clone().and_then(|t| match (t.r0_over_r, t.gas.r) {
            (Some(x), _) => Ok(x),
            (None, None) => Err(TheoryError::NotDefined {
                quantity: "R0/R",
                reason: "smooth gas (beta = -1): the gas has no rotational temperature".into(),
            }),
            (None, Some(_)) => Err(TheoryError::NotDefined {
                quantity: "R0/R",
                reason: smooth_why.into(),
            }),
        }),
    );
    b.number(
        "R0_over_T_maxwell",
        "R0/T of the same balance",
        t(|t| t.r0_over_t, smooth_why),
    );
    b.number(
        "r0_maxwell",
        "r0 = R0/T0 of the same balance",
        t(|t| t.r0, smooth_why),
    );
    b.put(
        "intruder_near_critical",
        &format!(
            "T0/T or R0/T above {NEAR_CRITICAL}: heavy intruder near the critical point where \
             the Maxwellian theory is not trustworthy (PHYSICS.md)"
        ),
        temps.clone().map(|t| t.near_critical),
    );
    b.put(
        "intruder_near_critical_reason",
        "why intruder_near_critical is set (null when it is not)",
        temps
            .clone()
            .map(|t| t.near_critical_reason.map_or(Value::Null, Value::from)),
    );
    b.put(
        "intruder_gas",
        "the gas the intruder is solved in: r (null for smooth spheres) and zeta*",
        gas_state(mode, eps, beta, q, given).map(|g| json!({ "r": g.r, "zeta_star": g.zeta_star })),
    );
    if mode == TheoryMode::Thermostat {
        b.values
            .insert("intruder_noise".into(), json!(noise.name()));
        b.formulas.insert(
            "intruder_noise".into(),
            "the white-noise convention for the intruder (equal_power, same_kicks, none)".into(),
        );
    }
    let d_sonine_name = match mode {
        TheoryMode::Hcs => {
            "first Sonine, HCS: D0 = (T0/m0)/(nu_D - zeta/2), nu_D = (8/3) sqrt(2 pi) \
             (m/(m0+m)) (a01+eta01) g2 n sigma01^2 sqrt(T0/m0 + T/m), at T0/T_maxwell"
        }
        TheoryMode::Thermostat => {
            "first Sonine, white noise: D0 = (T0/m0)/nu_D, nu_D = (8/3) sqrt(2 pi) (m/(m0+m)) \
             (a01+eta01) g2 n sigma01^2 sqrt(T0/m0 + T/m), at T0/T_maxwell"
        }
    };
    let d0 = match (&checked, &temps) {
        (Ok(c), Ok(t)) => d0_over_de_sonine_at(mode, c, t.t0_over_t, t.gas.zeta_star),
        (Err(e), _) | (_, Err(e)) => Err(e.clone()),
    };
    b.number(
        "D0_over_DE_sonine",
        &format!("{d_sonine_name}, over the gas's D_E = (T/m) tau_E"),
        d0.clone(),
    );
    let gas_d_name = match mode {
        TheoryMode::Hcs => "eq:D_rough",
        TheoryMode::Thermostat => "eq:D_termo",
    };
    b.number(
        "D0_over_D_sonine",
        &format!(
            "D0_over_DE_sonine over the gas's first-Sonine D/D_E ({gas_d_name} with {}); exactly 1 \
             for the identical intruder",
            if given.is_some() {
                "the given coefficients"
            } else {
                "zero cumulants at the Maxwell r"
            }
        ),
        d0.and_then(|d| Ok(d / gas_d_over_de_sonine(mode, eps, beta, q, given)?)),
    );
    galerkin::block_keys(&mut b, mode, eps, beta, q, im, noise, given);
    b.number(
        "intruder_mimicry_mass_ratio",
        "m0/m of the mimicry condition (m0/m)(1 + m0/m) = (1 + sigma0/sigma)^4/8 at this size \
         ratio (Maxwellian level, tracer limit, eps0 = eps, beta0 = beta, q0 = q: then T0 = T \
         and R0 = R whatever eps and beta)",
        checked
            .clone()
            .map(|c| IntruderMaterial::mimicry_mass_ratio(c.size_ratio)),
    );
    b.number(
        "nu01_over_nu_maxwell",
        "nu01/nu = (sigma01/sigma)^2 sqrt((T0/m0 + T/m)/(2 T/m)) at T0/T_maxwell: the intruder's \
         Maxwellian collision frequency 2 sqrt(2 pi) g2 n sigma01^2 sqrt(T0/m0 + T/m) over the \
         gas particle's 4 sqrt(pi) g2 n sigma^2 sqrt(T/m)",
        temps.and_then(|t| Ok(nu01_over_nu_at(&checked?, t.t0_over_t))),
    );
    b.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    const Q: f64 = 0.4;

    /// An intruder with the gas's own coefficients (`eps0 = eps, beta0 = beta, q0 = q`).
    fn like_gas(eps: f64, beta: f64, m0: f64, s0: f64) -> IntruderMaterial {
        let gas = Material::new(eps, beta, Q).unwrap();
        IntruderMaterial::new(&gas, m0, s0, Q, eps, beta).unwrap()
    }

    fn solve(
        mode: TheoryMode,
        noise: IntruderNoise,
        im: &IntruderMaterial,
        eps: f64,
        beta: f64,
    ) -> Temperatures {
        temperatures(mode, eps, beta, Q, im, noise, None).unwrap()
    }

    /// PHYSICS.md's cross-check numbers (derived independently at the Maxwellian level,
    /// `sigma0 = sigma`, `q0 = q = 0.4`, `eps0 = eps`, `beta0 = beta`), `T0/T, R0/T`. Tolerance:
    /// half a unit of the last digit given (the numbers are rounded), times 1.2.
    #[test]
    fn physics_md_cross_check_numbers() {
        let hcs = TheoryMode::Hcs;
        let wn = TheoryMode::Thermostat;
        let cases = [
            (
                hcs,
                IntruderNoise::EqualPower,
                0.9,
                0.9,
                0.5,
                0.9506,
                1e-4,
                1.003,
                1e-3,
            ),
            (
                hcs,
                IntruderNoise::EqualPower,
                0.9,
                0.9,
                2.0,
                1.0481,
                1e-4,
                1.165,
                1e-3,
            ),
            (
                hcs,
                IntruderNoise::EqualPower,
                0.9,
                0.5,
                4.0,
                1.4429,
                1e-4,
                2.577,
                1e-3,
            ),
            (
                wn,
                IntruderNoise::EqualPower,
                0.9,
                0.5,
                4.0,
                1.3445,
                1e-4,
                0.4781,
                1e-4,
            ),
            (
                wn,
                IntruderNoise::SameKicks,
                0.9,
                0.5,
                4.0,
                2.6657,
                1e-4,
                0.5415,
                1e-4,
            ),
        ];
        for (mode, noise, eps, beta, m0, t0, ut, r0, ur) in cases {
            let t = solve(mode, noise, &like_gas(eps, beta, m0, 1.0), eps, beta);
            let rho = t.r0_over_t.unwrap();
            assert!(
                (t.t0_over_t - t0).abs() <= 0.6 * ut,
                "{mode:?} {noise:?} {m0}: {t:?}"
            );
            assert!(
                (rho - r0).abs() <= 0.6 * ur,
                "{mode:?} {noise:?} {m0}: {t:?}"
            );
            assert!(!t.near_critical);
        }
    }

    /// The identical intruder has the gas's `T` and `R` to round-off (1e-12), in both modes,
    /// with either noise that gives it the gas's kicks (at `m0 = m` equal power and same kicks
    /// coincide); without kicks it is colder.
    #[test]
    fn identical_intruder_has_the_gas_temperatures() {
        for (eps, beta) in [(0.9, 0.9), (0.5, 0.0), (0.7, -0.5), (0.95, 1.0), (0.3, 0.6)] {
            let gas = Material::new(eps, beta, Q).unwrap();
            let im = IntruderMaterial::identical(&gas);
            for (mode, noise) in [
                (TheoryMode::Hcs, IntruderNoise::None),
                (TheoryMode::Thermostat, IntruderNoise::EqualPower),
                (TheoryMode::Thermostat, IntruderNoise::SameKicks),
            ] {
                let t = solve(mode, noise, &im, eps, beta);
                assert!(
                    (t.t0_over_t - 1.0).abs() < 1e-12,
                    "{eps} {beta} {mode:?}: {t:?}"
                );
                assert!((t.r0_over_r.unwrap() - 1.0).abs() < 1e-12, "{t:?}");
            }
            let cold = solve(TheoryMode::Thermostat, IntruderNoise::None, &im, eps, beta);
            assert!(cold.t0_over_t < 0.99, "{cold:?}");
        }
        // smooth gas, smooth identical intruder: T0/T only
        let gas = Material::new(0.8, -1.0, Q).unwrap();
        let im = IntruderMaterial::identical(&gas);
        for mode in [TheoryMode::Hcs, TheoryMode::Thermostat] {
            let t = solve(mode, IntruderNoise::EqualPower, &im, 0.8, -1.0);
            assert!((t.t0_over_t - 1.0).abs() < 1e-12, "{t:?}");
            assert_eq!((t.r0_over_t, t.r0_over_r, t.gas.r), (None, None, None));
        }
    }

    /// Detailed balance: an elastic intruder (`eps0 = 1`, `beta0 = +-1`) in an elastic gas
    /// (`eps = 1`, `beta = 1`: `r = 1`; or `beta = -1`, smooth) reaches equipartition whatever
    /// its mass, size and `q0`, in both modes and with every noise (elastic: `zeta = 0`, so the
    /// thermostat does not heat). Tolerance 1e-10.
    #[test]
    fn elastic_intruder_in_elastic_gas_is_at_equipartition() {
        for beta in [1.0, -1.0] {
            let gas = Material::new(1.0, beta, Q).unwrap();
            for m0 in [1e-3, 0.1, 1.0, 7.0, 1e4] {
                for s0 in [0.01, 0.5, 3.0, 100.0] {
                    for q0 in [0.05, 0.4, 2.0 / 3.0] {
                        for beta0 in [1.0, -1.0] {
                            if beta == -1.0 && beta0 == 1.0 {
                                continue; // a rough intruder in a smooth gas: not defined
                            }
                            let im = IntruderMaterial::new(&gas, m0, s0, q0, 1.0, beta0).unwrap();
                            for (mode, noise) in [
                                (TheoryMode::Hcs, IntruderNoise::EqualPower),
                                (TheoryMode::Thermostat, IntruderNoise::SameKicks),
                                (TheoryMode::Thermostat, IntruderNoise::None),
                            ] {
                                let t = solve(mode, noise, &im, 1.0, beta);
                                assert!((t.t0_over_t - 1.0).abs() < 1e-10, "{m0} {s0} {q0}: {t:?}");
                                if beta0 == 1.0 {
                                    assert!((t.r0_over_r.unwrap() - 1.0).abs() < 1e-10, "{t:?}");
                                } else {
                                    assert_eq!(t.r0_over_t, None);
                                }
                            }
                        }
                    }
                }
            }
        }
    }

    /// Mimicry (PHYSICS.md): at `m0/m = mimicry_mass_ratio(sigma0/sigma)` an intruder with the
    /// gas's `eps, beta, q` has `T0 = T`, `R0 = R` (1e-10) for any `eps, beta`, in the HCS and
    /// under equal-power noise; at half and twice that mass it is clearly off (> 0.5 %).
    #[test]
    fn mimicry_mass_gives_the_gas_temperatures() {
        for (eps, beta) in [(0.9, 0.9), (0.5, 0.0), (0.7, -0.5), (0.3, 1.0)] {
            for s0 in [0.3, 1.0, 2.0, 5.0] {
                let m = IntruderMaterial::mimicry_mass_ratio(s0);
                for mode in [TheoryMode::Hcs, TheoryMode::Thermostat] {
                    let noise = IntruderNoise::EqualPower;
                    let t = solve(mode, noise, &like_gas(eps, beta, m, s0), eps, beta);
                    assert!(
                        (t.t0_over_t - 1.0).abs() < 1e-10,
                        "{eps} {beta} {s0}: {t:?}"
                    );
                    assert!((t.r0_over_r.unwrap() - 1.0).abs() < 1e-10, "{t:?}");
                    for off in [0.5 * m, 2.0 * m] {
                        let t = solve(mode, noise, &like_gas(eps, beta, off, s0), eps, beta);
                        let dev = (t.t0_over_t - 1.0)
                            .abs()
                            .max((t.r0_over_r.unwrap() - 1.0).abs());
                        assert!(dev > 5e-3, "{eps} {beta} {s0} {off}: {t:?}");
                    }
                }
            }
        }
    }

    /// The identical intruder's first-Sonine `D0` is the gas's eq. `eq:D_rough` (HCS, Maxwell
    /// `r`) or eq. `eq:D_termo` (`a20 = 0`), so `D0/D = 1` to round-off (1e-13).
    #[test]
    fn identical_intruder_first_sonine_d0_is_the_gas_d() {
        for (eps, beta) in [(0.9, 0.9), (0.5, 0.0), (0.7, -0.5), (0.8, -1.0), (1.0, 1.0)] {
            let gas = Material::new(eps, beta, Q).unwrap();
            let im = IntruderMaterial::identical(&gas);
            for mode in [TheoryMode::Hcs, TheoryMode::Thermostat] {
                let noise = IntruderNoise::EqualPower;
                let d0 = d0_over_de_sonine(mode, eps, beta, Q, &im, noise, None).unwrap();
                let d = match mode {
                    TheoryMode::Hcs => closed::d_rough_maxwell(eps, beta, Q).unwrap(),
                    TheoryMode::Thermostat => closed::d_thermo(eps, beta, Q, 0.0).unwrap(),
                };
                assert!(
                    (d0 / d - 1.0).abs() < 1e-13,
                    "{eps} {beta} {mode:?}: {d0} {d}"
                );
                let ratio = d0_over_d_sonine(mode, eps, beta, Q, &im, noise, None).unwrap();
                assert!((ratio - 1.0).abs() < 1e-13, "{ratio}");
                let nu = nu01_over_nu(mode, eps, beta, Q, &im, noise, None).unwrap();
                assert!((nu - 1.0).abs() < 1e-13, "{nu}");
            }
        }
    }

    /// Heavy intruders with weak spin coupling (`beta = 0`, `m0/m >= 4`) have `R0/T` in the
    /// hundreds (PHYSICS.md); the state is found (positive, an attractor) and flagged. The
    /// PHYSICS.md cross-check points are not flagged.
    #[test]
    fn heavy_weakly_coupled_intruders_are_flagged_near_critical() {
        let mut last = 0.0;
        for m0 in [4.0, 10.0, 30.0, 100.0] {
            let t = solve(
                TheoryMode::Hcs,
                IntruderNoise::None,
                &like_gas(0.9, 0.0, m0, 1.0),
                0.9,
                0.0,
            );
            let rho = t.r0_over_t.unwrap();
            assert!(rho > 100.0 && rho > last, "{m0}: {t:?}");
            assert!(t.near_critical && t.near_critical_reason.is_some(), "{t:?}");
            last = rho;
        }
    }

    /// Hard cases: `m0/m` from 1e-3 to 1e4, `sigma0/sigma` from 0.01 to 100, `eps0` from 0 to 1,
    /// `beta0 = -1, 0, 1`, both modes and every noise: no panic; every answer is finite and
    /// positive, or an error; the rough ones are all found.
    #[test]
    fn robust_across_the_hard_cases() {
        let gas = Material::new(0.9, 0.9, Q).unwrap();
        let (mut ok, mut all) = (0, 0);
        for m0 in [1e-3, 1e-2, 0.3, 1.0, 3.0, 100.0, 1e4] {
            for s0 in [0.01, 0.3, 1.0, 10.0, 100.0] {
                for eps0 in [0.0, 1e-3, 0.5, 1.0] {
                    for beta0 in [-1.0, 0.0, 1.0] {
                        let im = IntruderMaterial::new(&gas, m0, s0, 0.1, eps0, beta0).unwrap();
                        for (mode, noise) in [
                            (TheoryMode::Hcs, IntruderNoise::EqualPower),
                            (TheoryMode::Thermostat, IntruderNoise::EqualPower),
                            (TheoryMode::Thermostat, IntruderNoise::SameKicks),
                            (TheoryMode::Thermostat, IntruderNoise::None),
                        ] {
                            all += 1;
                            let r = temperatures(mode, 0.9, 0.9, Q, &im, noise, None);
                            let Ok(t) = r else { continue };
                            ok += 1;
                            assert!(t.t0_over_t.is_finite() && t.t0_over_t > 0.0, "{t:?}");
                            if let Some(x) = t.r0_over_t {
                                assert!(x.is_finite() && x > 0.0, "{t:?}");
                            }
                            let d = d0_over_d_sonine(mode, 0.9, 0.9, Q, &im, noise, None);
                            if let Ok(d) = d {
                                assert!(d.is_finite() && d > 0.0);
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(
            ok, all,
            "every hard case has a stationary state in the Maxwellian theory"
        );
    }

    /// Bad input is an error, never a panic: an inconsistent hand-made material, a gas out of
    /// range, a rough intruder in a smooth gas, non-finite coefficients.
    #[test]
    fn bad_input_is_an_error() {
        let im = like_gas(0.9, 0.9, 2.0, 1.0);
        let run = |im: &IntruderMaterial, eps, beta, c: Option<&Coefficients>| {
            temperatures(
                TheoryMode::Hcs,
                eps,
                beta,
                Q,
                im,
                IntruderNoise::EqualPower,
                c,
            )
        };
        for bad in [
            IntruderMaterial {
                mass_ratio: -1.0,
                ..im
            },
            IntruderMaterial {
                mass_ratio: f64::NAN,
                ..im
            },
            IntruderMaterial {
                size_ratio: 0.0,
                ..im
            },
            IntruderMaterial { q0: 0.9, ..im },
            IntruderMaterial { eps0: 1.5, ..im },
            IntruderMaterial {
                beta0: f64::INFINITY,
                ..im
            },
        ] {
            assert!(
                matches!(
                    run(&bad, 0.9, 0.9, None),
                    Err(TheoryError::InvalidInput { .. })
                ),
                "{bad:?}"
            );
        }
        assert!(matches!(
            run(&im, 1.2, 0.9, None),
            Err(TheoryError::InvalidInput { .. })
        ));
        assert!(matches!(
            run(&im, 0.9, -1.0, None),
            Err(TheoryError::NotDefined { .. })
        ));
        let nan = Coefficients {
            r: 1.0,
            a20: f64::NAN,
            ..Default::default()
        };
        assert!(run(&im, 0.9, 0.9, Some(&nan)).is_err());
        let neg = Coefficients {
            r: -1.0,
            ..Default::default()
        };
        assert!(run(&im, 0.9, 0.9, Some(&neg)).is_err());
    }
}
