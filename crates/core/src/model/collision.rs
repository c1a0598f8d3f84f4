//! The collision rule of inelastic rough spheres with constant normal and tangential restitution.
//!
//! Spins are carried in velocity units, `s = (sigma/2) w`, so the rule needs no diameter:
//! `g = v12 + e x (s1 + s2)` is the relative velocity of the contact points, and the spin update
//! `w' = w + 2 eta/(q sigma) (e x g_t)` becomes `s' = s + (eta/q) (e x g_t)`. The rotational
//! energy is `I w^2/2 = q m s^2/2` (with `q = 4I/(m sigma^2)`), so `R = q m <s^2>/3`.

use super::vec3::{V3, cross, dot, norm2, scale, sub};

/// Normal restitution `eps`, tangential restitution `beta`, reduced moment of inertia `q`, and the
/// derived tangential coefficient `eta = q (1 + beta) / (2 (1 + q))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    pub eps: f64,
    pub beta: f64,
    pub q: f64,
    /// `(1 + eps)/2`, the normal transfer coefficient.
    pub alpha_n: f64,
    pub eta: f64,
    /// `eta / q`, the spin transfer coefficient in velocity units (0 when `eta = 0`).
    pub eta_over_q: f64,
}

/// Why a material cannot be built; carries the offending name, value and allowed range.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialError {
    pub field: &'static str,
    pub value: f64,
    pub allowed: &'static str,
}

impl std::fmt::Display for MaterialError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} = {} is outside the allowed range {}",
            self.field, self.value, self.allowed
        )
    }
}

impl std::error::Error for MaterialError {}

impl Material {
    /// `eps` in `[-1, 1]`, `beta` in `[-1, 1]`, `q` in `(0, 2/3]`; every value finite.
    pub fn new(eps: f64, beta: f64, q: f64) -> Result<Self, MaterialError> {
        if !(eps.is_finite() && (-1.0..=1.0).contains(&eps)) {
            return Err(MaterialError {
                field: "eps",
                value: eps,
                allowed: "[-1, 1]",
            });
        }
        if !(beta.is_finite() && (-1.0..=1.0).contains(&beta)) {
            return Err(MaterialError {
                field: "beta",
                value: beta,
                allowed: "[-1, 1]",
            });
        }
        // 2/3 + a rounding allowance, so that a scene may write 0.6666666666666666.
        if !(q.is_finite() && q > 0.0 && q <= 2.0 / 3.0 + 1e-12) {
            return Err(MaterialError {
                field: "q",
                value: q,
                allowed: "(0, 2/3]",
            });
        }
        let eta = q * (1.0 + beta) / (2.0 * (1.0 + q));
        Ok(Material {
            eps,
            beta,
            q,
            alpha_n: 0.5 * (1.0 + eps),
            eta,
            eta_over_q: eta / q,
        })
    }

    /// Perfectly smooth spheres: the tangential impulse vanishes and spins never change.
    pub fn is_smooth(&self) -> bool {
        self.beta == -1.0
    }
}

/// Rough-sphere collision of particles 1 and 2 with unit contact vector `e` (along `r1 - r2`),
/// on velocities `v1, v2` and spins `s1, s2` (velocity units), in place.
///
/// Precondition: the pair approaches, `(v1 - v2) . e < 0`. The normal part of the contact
/// velocity is taken from the translational `v12 . e` alone: `e . (e x S) = 0` exactly in
/// arithmetic, and dropping it keeps smooth spheres (`eta = 0`) bit-identical to
/// [`collide_smooth`] whatever spins they carry.
#[inline(always)]
pub fn collide_rough(m: &Material, e: V3, v1: &mut V3, v2: &mut V3, s1: &mut V3, s2: &mut V3) {
    let v12 = sub(*v1, *v2);
    let vn = dot(v12, e);
    let gn = scale(vn, e);
    let ssum = [s1[0] + s2[0], s1[1] + s2[1], s1[2] + s2[2]];
    let exs = cross(e, ssum);
    // g_t = g - g_n with g = v12 + e x (s1 + s2)
    let gt = [
        v12[0] - gn[0] + exs[0],
        v12[1] - gn[1] + exs[1],
        v12[2] - gn[2] + exs[2],
    ];
    let an = m.alpha_n;
    let et = m.eta;
    for k in 0..3 {
        let dv = an * gn[k] + et * gt[k];
        v1[k] -= dv;
        v2[k] += dv;
    }
    let ds = scale(m.eta_over_q, cross(e, gt));
    for k in 0..3 {
        s1[k] += ds[k];
        s2[k] += ds[k];
    }
}

/// Smooth-sphere collision (no spins): only the normal relative velocity is reversed and scaled.
#[inline(always)]
pub fn collide_smooth(m: &Material, e: V3, v1: &mut V3, v2: &mut V3) {
    let vn = dot(sub(*v1, *v2), e);
    let an = m.alpha_n;
    for k in 0..3 {
        let dv = an * (vn * e[k]);
        v1[k] -= dv;
        v2[k] += dv;
    }
}

/// Energy (per unit mass) a collision removes, from PHYSICS.md:
/// `dE/m = (1/4) [ (1 - eps^2) |g_n|^2 + q/(1+q) (1 - beta^2) |g_t|^2 ]`.
pub fn energy_loss(m: &Material, e: V3, v1: V3, v2: V3, s1: V3, s2: V3) -> f64 {
    let v12 = sub(v1, v2);
    let gn2 = dot(v12, e).powi(2);
    let g = [
        v12[0] + cross(e, [s1[0] + s2[0], s1[1] + s2[1], s1[2] + s2[2]])[0],
        v12[1] + cross(e, [s1[0] + s2[0], s1[1] + s2[1], s1[2] + s2[2]])[1],
        v12[2] + cross(e, [s1[0] + s2[0], s1[1] + s2[1], s1[2] + s2[2]])[2],
    ];
    let gt2 = norm2(g) - dot(g, e).powi(2);
    0.25 * ((1.0 - m.eps * m.eps) * gn2 + m.q / (1.0 + m.q) * (1.0 - m.beta * m.beta) * gt2)
}
