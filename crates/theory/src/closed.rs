//! Closed-form theory of PHYSICS.md: times and Enskog values, Maxwell temperature ratios, the cooling rate and the first-Sonine D/D_E.
//!
//! Everything is dimensionless except [`tau_c`], [`tau_e`], [`d_e`], the steady temperature of
//! the thermostat and its inverse. Inputs outside their range give
//! [`TheoryError::InvalidInput`]; quantities that do not exist at a point (the HCS `r` of
//! smooth spheres, a steady temperature without cooling) give [`TheoryError::NotDefined`].

use super::{Coefficients, TheoryError};

/// Checks `eps` and `beta` in `[-1, 1]` and `q` in `(0, 2/3]` (2/3 with a rounding allowance,
/// as in `model::Material`), all finite.
pub fn validate(eps: f64, beta: f64, q: f64) -> Result<(), TheoryError> {
    let bad = |name, value, allowed| {
        Err(TheoryError::InvalidInput {
            name,
            value,
            allowed,
        })
    };
    if !(eps.is_finite() && (-1.0..=1.0).contains(&eps)) {
        return bad("eps", eps, "[-1, 1]");
    }
    if !(beta.is_finite() && (-1.0..=1.0).contains(&beta)) {
        return bad("beta", beta, "[-1, 1]");
    }
    if !(q.is_finite() && q > 0.0 && q <= 2.0 / 3.0 + 1e-12) {
        return bad("q", q, "(0, 2/3]");
    }
    Ok(())
}

/// Checks that every coefficient is finite and `r >= 0`.
pub fn validate_coefficients(c: &Coefficients) -> Result<(), TheoryError> {
    let fields = [
        ("r", c.r),
        ("a20", c.a20),
        ("a02", c.a02),
        ("a11", c.a11),
        ("bbar", c.bbar),
    ];
    for (name, value) in fields {
        if !value.is_finite() {
            return Err(TheoryError::InvalidInput {
                name,
                value,
                allowed: "finite",
            });
        }
    }
    if c.r < 0.0 {
        return Err(TheoryError::InvalidInput {
            name: "r",
            value: c.r,
            allowed: "[0, inf)",
        });
    }
    Ok(())
}

fn positive(name: &'static str, value: f64) -> Result<f64, TheoryError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(TheoryError::InvalidInput {
            name,
            value,
            allowed: "(0, inf)",
        })
    }
}

/// `eta = q (1 + beta) / (2 (1 + q))`, the tangential transfer coefficient.
pub fn eta(beta: f64, q: f64) -> f64 {
    q * (1.0 + beta) / (2.0 * (1.0 + q))
}

/// Carnahan–Starling contact value `g2 = (1 - phi/2) / (1 - phi)^3`, `phi` in `[0, 1)`.
pub fn g2_carnahan_starling(phi: f64) -> Result<f64, TheoryError> {
    if !(phi.is_finite() && (0.0..1.0).contains(&phi)) {
        return Err(TheoryError::InvalidInput {
            name: "phi",
            value: phi,
            allowed: "[0, 1)",
        });
    }
    Ok((1.0 - 0.5 * phi) / (1.0 - phi).powi(3))
}

/// The paper's mean collision time: `1/tau_c = 4 sqrt(pi) g2 sigma^2 n sqrt(T/m)`.
pub fn tau_c(m: f64, sigma: f64, n: f64, g2: f64, t: f64) -> Result<f64, TheoryError> {
    let (m, sigma, n, g2, t) = (
        positive("m", m)?,
        positive("sigma", sigma)?,
        positive("n", n)?,
        positive("g2", g2)?,
        positive("T", t)?,
    );
    Ok(1.0 / (4.0 * std::f64::consts::PI.sqrt() * g2 * sigma * sigma * n * (t / m).sqrt()))
}

/// Enskog time (eq. `eq:tau_E`): `1/tau_E = (8/3) g2 sigma^2 n sqrt(pi T / m)`.
pub fn tau_e(m: f64, sigma: f64, n: f64, g2: f64, t: f64) -> Result<f64, TheoryError> {
    let (m, sigma, n, g2, t) = (
        positive("m", m)?,
        positive("sigma", sigma)?,
        positive("n", n)?,
        positive("g2", g2)?,
        positive("T", t)?,
    );
    Ok(3.0 / (8.0 * g2 * sigma * sigma * n * (std::f64::consts::PI * t / m).sqrt()))
}

/// Enskog self-diffusion coefficient `D_E = (T/m) tau_E`.
pub fn d_e(m: f64, sigma: f64, n: f64, g2: f64, t: f64) -> Result<f64, TheoryError> {
    Ok(t / m * tau_e(m, sigma, n, g2, t)?)
}

/// The constant `C` of eq. `eq:r_steady` (diverges like `1/(1+beta)^2` at `beta = -1`).
fn c_hcs(eps: f64, beta: f64, q: f64) -> f64 {
    let b1 = 1.0 + beta;
    (1.0 + q) / (2.0 * q * b1) * ((1.0 - eps * eps) / b1 * (1.0 + q) - (1.0 - q) * (1.0 - beta))
}

/// Maxwell-approximation temperature ratio of the HCS, eq. `eq:r_steady`: `r = sqrt(1+C^2) + C`.
///
/// Evaluated without overflow or cancellation: `hypot(1, C) + C` for `C >= 0` and
/// `1 / (hypot(1, C) - C)` for `C < 0`. At `beta = -1` the spins decouple and `C` diverges: no
/// scaling state exists (the limit `beta -> -1+` is `r -> inf` for `eps < 1`, `r -> 0` for
/// `eps = 1`), so the result is `NotDefined`; likewise if `C` overflows very close to it.
pub fn r_maxwell_hcs(eps: f64, beta: f64, q: f64) -> Result<f64, TheoryError> {
    validate(eps, beta, q)?;
    let not_defined = || TheoryError::NotDefined {
        quantity: "r_maxwell",
        reason: "smooth spheres (beta = -1): spins decouple and the HCS has no scaling value of r"
            .into(),
    };
    if beta == -1.0 {
        return Err(not_defined());
    }
    let c = c_hcs(eps, beta, q);
    if !c.is_finite() {
        return Err(not_defined());
    }
    let r = if c >= 0.0 {
        1f64.hypot(c) + c
    } else {
        1.0 / (1f64.hypot(c) - c)
    };
    if r.is_finite() && r > 0.0 {
        Ok(r)
    } else {
        Err(not_defined())
    }
}

/// Maxwell-approximation temperature ratio under the white-noise thermostat,
/// `r = q (1 + beta) / (1 + 2q - beta)`.
///
/// Derivation (checked by the moment engine, `tests/theory_sonine.rs`): the noise heats only
/// translation, so the steady state needs `dR/dt = 0`, i.e. the Maxwellian rate of `<w^2>`
/// vanishes. It is `4 sqrt(2 pi) (eta/q) [eta/r + eta/q - 1]` in units of `nu0` (the spin gains
/// `lambda^2 <g_t^2>` from translation and loses `rho` per collision), whence
/// `r = q eta / (q - eta)`, the formula above; `eps` does not enter. At `beta = -1` (`eta = 0`) the spin rate vanishes
/// for every `r`: spins never change and `R` keeps its initial value, so `r` is not a property
/// of the steady state (the limit `beta -> -1+` is `r -> 0`). That gives `NotDefined`.
pub fn r_maxwell_thermostat(beta: f64, q: f64) -> Result<f64, TheoryError> {
    validate(0.0, beta, q)?;
    if beta == -1.0 {
        return Err(TheoryError::NotDefined {
            quantity: "r_maxwell",
            reason: "smooth spheres (beta = -1): spins decouple and R keeps its initial value \
                     (the limit beta -> -1+ is r -> 0)"
                .into(),
        });
    }
    Ok(q * (1.0 + beta) / (1.0 + 2.0 * q - beta))
}

/// Reduced cooling rate, eq. `eq:psi_tr` (`zeta = 2 zeta* / tau_E`):
/// `zeta* = ((1-eps^2)/4 + eta(1-eta)) (1 + 3 a20/16) - (1 - a20/16 + a11/4 - bbar/8) (eta^2/q) r`.
/// With `eta = 0` (smooth spheres) `r` drops out and may be anything finite.
pub fn zeta_star(eps: f64, beta: f64, q: f64, c: &Coefficients) -> Result<f64, TheoryError> {
    validate(eps, beta, q)?;
    validate_coefficients(c)?;
    let e = eta(beta, q);
    Ok(
        ((1.0 - eps * eps) / 4.0 + e * (1.0 - e)) * (1.0 + 3.0 * c.a20 / 16.0)
            - spin_factor(c) * e * e / q * c.r,
    )
}

/// `1 - a20/16 + a11/4 - bbar/8`, the correction of the translation-to-spin term.
fn spin_factor(c: &Coefficients) -> f64 {
    1.0 - c.a20 / 16.0 + c.a11 / 4.0 - c.bbar / 8.0
}

fn inverse_of(denominator: f64, what: &str) -> Result<f64, TheoryError> {
    if denominator.is_finite() && denominator > 0.0 {
        Ok(1.0 / denominator)
    } else {
        Err(TheoryError::Singular {
            what: format!("{what}: denominator {denominator} is not positive"),
        })
    }
}

/// First-Sonine `D/D_E` of the HCS with the non-Maxwellian corrections, eq. `eq:D_rough`:
/// `1 / [ (1 + 3 a20/16)((1+eps)^2/4 + eta^2) + (1 - a20/16 + a11/4 - bbar/8)(eta^2/q) r ]`.
pub fn d_rough(eps: f64, beta: f64, q: f64, c: &Coefficients) -> Result<f64, TheoryError> {
    validate(eps, beta, q)?;
    validate_coefficients(c)?;
    let e = eta(beta, q);
    let den = (1.0 + 3.0 * c.a20 / 16.0) * ((1.0 + eps).powi(2) / 4.0 + e * e)
        + spin_factor(c) * e * e / q * c.r;
    inverse_of(den, "eq:D_rough")
}

/// Maxwell approximation of the HCS `D/D_E`, eq. `eq:D_roughMax` with `r` of eq. `eq:r_steady`:
/// `1 / [ (1+eps)^2/4 + eta^2 (1 + r/q) ]`.
///
/// At `beta = -1` exactly (`eta = 0`) this is the smooth-sphere value `4/(1+eps)^2`: `r` drops
/// out. Note the limit is singular: as `beta -> -1+`, `eta^2 r/q -> (1-eps^2)/4` (because
/// `r ~ 1/(1+beta)^2`), so `D/D_E -> 2/(1+eps)`, not `4/(1+eps)^2`.
pub fn d_rough_maxwell(eps: f64, beta: f64, q: f64) -> Result<f64, TheoryError> {
    validate(eps, beta, q)?;
    let r = if beta == -1.0 {
        0.0
    } else {
        r_maxwell_hcs(eps, beta, q)?
    };
    let e = eta(beta, q);
    inverse_of(
        (1.0 + eps).powi(2) / 4.0 + e * e * (1.0 + r / q),
        "eq:D_roughMax",
    )
}

/// White-noise thermostat, eq. `eq:D_termo`: `D/D_E = 1 / [ (1 + 3 a20/16)((1+eps)/2 + eta) ]`.
pub fn d_thermo(eps: f64, beta: f64, q: f64, a20: f64) -> Result<f64, TheoryError> {
    validate(eps, beta, q)?;
    if !a20.is_finite() {
        return Err(TheoryError::InvalidInput {
            name: "a20",
            value: a20,
            allowed: "finite",
        });
    }
    inverse_of(
        (1.0 + 3.0 * a20 / 16.0) * ((1.0 + eps) / 2.0 + eta(beta, q)),
        "eq:D_termo",
    )
}

fn validate_eps(eps: f64) -> Result<(), TheoryError> {
    validate(eps, 0.0, 0.4)
}

/// van Noije–Ernst first-Sonine `a2` of smooth spheres in the HCS (`d = 3`):
/// `16 (1-eps)(1-2eps^2) / (81 - 17 eps + 30 eps^2 (1-eps))` (denominator >= 64 on `[-1, 1]`).
pub fn a2_vne_hcs(eps: f64) -> Result<f64, TheoryError> {
    validate_eps(eps)?;
    Ok(16.0 * (1.0 - eps) * (1.0 - 2.0 * eps * eps)
        / (81.0 - 17.0 * eps + 30.0 * eps * eps * (1.0 - eps)))
}

/// van Noije–Ernst first-Sonine `a2` of smooth spheres under white noise (`d = 3`):
/// `16 (1-eps)(1-2eps^2) / (241 - 177 eps + 30 eps^2 (1-eps))` (denominator >= 64 on `[-1, 1]`).
pub fn a2_vne_white_noise(eps: f64) -> Result<f64, TheoryError> {
    validate_eps(eps)?;
    Ok(16.0 * (1.0 - eps) * (1.0 - 2.0 * eps * eps)
        / (241.0 - 177.0 * eps + 30.0 * eps * eps * (1.0 - eps)))
}

/// Steady temperature of the white-noise thermostat: solves `m chi^2 = zeta T` with
/// `zeta = 2 zeta*/tau_E`, `1/tau_E = (8/3) g2 sigma^2 n sqrt(pi T/m)`, i.e.
/// `T^(3/2) = 3 m^(3/2) chi^2 / (16 sqrt(pi) zeta* g2 sigma^2 n)`.
/// `NotDefined` when `zeta* <= 0` (no collisional cooling: the temperature grows without bound).
pub fn steady_temperature_white_noise(
    chi: f64,
    m: f64,
    sigma: f64,
    n: f64,
    g2: f64,
    zeta_star: f64,
) -> Result<f64, TheoryError> {
    let (chi, m, sigma, n, g2) = (
        positive("chi", chi)?,
        positive("m", m)?,
        positive("sigma", sigma)?,
        positive("n", n)?,
        positive("g2", g2)?,
    );
    check_cooling(zeta_star)?;
    let t32 = 3.0 * m.powf(1.5) * chi * chi
        / (16.0 * std::f64::consts::PI.sqrt() * zeta_star * g2 * sigma * sigma * n);
    Ok(t32.powf(2.0 / 3.0))
}

/// Inverse of [`steady_temperature_white_noise`]: the noise strength `chi = sqrt(zeta T / m)`
/// that holds the temperature at `t`.
pub fn chi_for_temperature(
    t: f64,
    m: f64,
    sigma: f64,
    n: f64,
    g2: f64,
    zeta_star: f64,
) -> Result<f64, TheoryError> {
    check_cooling(zeta_star)?;
    let zeta = 2.0 * zeta_star / tau_e(m, sigma, n, g2, t)?;
    Ok((zeta * t / m).sqrt())
}

fn check_cooling(zeta_star: f64) -> Result<(), TheoryError> {
    if !zeta_star.is_finite() {
        return Err(TheoryError::InvalidInput {
            name: "zeta_star",
            value: zeta_star,
            allowed: "finite",
        });
    }
    if zeta_star <= 0.0 {
        return Err(TheoryError::NotDefined {
            quantity: "steady temperature",
            reason: format!("zeta* = {zeta_star} <= 0: no collisional cooling balances the noise"),
        });
    }
    Ok(())
}
