//! The intruder species: its material against the gas and the collision rule of unequal rough
//! spheres (PHYSICS.md, *Intruders*).
//!
//! Conventions. The gas sphere has `m = 1`, `sigma = 1`; the intruder `m0 = mass_ratio`,
//! `sigma0 = size_ratio`, `q0 = 4 I0 / (m0 sigma0^2)`. Spins are carried in velocity units as for
//! the gas, `s0 = (sigma0/2) w0` and `s1 = (sigma/2) w1`, so that the contact-point relative
//! velocity is `g_c = g - n x (s0 + s1)` with `g = v0 - v1` and `n` the unit vector from the
//! intruder's centre to the gas particle's (approaching: `g . n > 0`). The impulse on the gas
//! particle is `J = 2 m01 [a01 (g.n) n + eta01 g_ct]`; then `v0' = v0 - J/m0`, `v1' = v1 + J`,
//! `s0' = s0 - (n x J)/(q0 m0)`, `s1' = s1 - (n x J)/q`. The rotational energy of the intruder is
//! `I0 w0^2/2 = q0 m0 s0^2/2`, so `R0 = q0 m0 <s0^2>/3`. With `n = -e` and identical spheres
//! (`m01 = 1/2`, `kappa01 = q`) this is exactly [`super::collide_rough`].

use super::collision::{Material, MaterialError};
use super::vec3::{self, V3, cross, dot, scale, sub};

/// How the white-noise thermostat drives an intruder (PHYSICS.md): `EqualPower` kicks of
/// variance `chi^2 (m/m0) dt` per component (every particle receives the mean power `m chi^2`),
/// `SameKicks` of variance `chi^2 dt`, or `None` (heated by collisions only).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum IntruderNoise {
    #[default]
    EqualPower,
    SameKicks,
    None,
}

impl IntruderNoise {
    pub fn name(self) -> &'static str {
        match self {
            IntruderNoise::EqualPower => "equal_power",
            IntruderNoise::SameKicks => "same_kicks",
            IntruderNoise::None => "none",
        }
    }
    /// The intruder's kick variance over the gas's, `m/m0`, 1 or 0.
    pub fn variance_factor(self, mass_ratio: f64) -> f64 {
        match self {
            IntruderNoise::EqualPower => 1.0 / mass_ratio,
            IntruderNoise::SameKicks => 1.0,
            IntruderNoise::None => 0.0,
        }
    }
}

/// The intruder and its coefficients against the gas, with the derived pair constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IntruderMaterial {
    /// `m0/m`.
    pub mass_ratio: f64,
    /// `sigma0/sigma`.
    pub size_ratio: f64,
    pub q0: f64,
    pub eps0: f64,
    pub beta0: f64,
    /// The gas's reduced inertia (for the partner's spin change).
    pub q: f64,
    /// Reduced mass `m01 = m0 m/(m0 + m)` (in units of `m`).
    pub m01: f64,
    /// `kappa01 = q0 q (m0 + m)/(q0 m0 + q m)`.
    pub kappa01: f64,
    /// `a01 = (1 + eps0)/2`.
    pub a01: f64,
    /// `eta01 = (1 + beta0) kappa01 / (2 (1 + kappa01))`.
    pub eta01: f64,
    /// `(sigma01/sigma)^2` with `sigma01 = (sigma + sigma0)/2`: the pair rate over the gas's.
    pub cross_section: f64,
}

impl IntruderMaterial {
    /// Checks the ranges (`mass_ratio, size_ratio > 0` and finite; `eps0, beta0` in `[-1, 1]`;
    /// `q0` in `(0, 2/3]`) against the gas `gas` and derives the pair constants.
    pub fn new(
        gas: &Material,
        mass_ratio: f64,
        size_ratio: f64,
        q0: f64,
        eps0: f64,
        beta0: f64,
    ) -> Result<Self, MaterialError> {
        let positive = |field, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(MaterialError {
                    field,
                    value,
                    allowed: "(0, inf), finite",
                })
            }
        };
        positive("intruder.mass_ratio", mass_ratio)?;
        positive("intruder.size_ratio", size_ratio)?;
        // the single-species checks give the same ranges; rename the field
        let named = |e: MaterialError| MaterialError {
            field: match e.field {
                "eps" => "intruder.eps",
                "beta" => "intruder.beta",
                "q" => "intruder.q",
                other => other,
            },
            ..e
        };
        Material::new(eps0, beta0, q0).map_err(named)?;
        let (m0, q) = (mass_ratio, gas.q);
        let m01 = m0 / (m0 + 1.0);
        let kappa01 = q0 * q * (m0 + 1.0) / (q0 * m0 + q);
        let sigma01 = 0.5 * (1.0 + size_ratio);
        Ok(IntruderMaterial {
            mass_ratio,
            size_ratio,
            q0,
            eps0,
            beta0,
            q,
            m01,
            kappa01,
            a01: 0.5 * (1.0 + eps0),
            eta01: (1.0 + beta0) * kappa01 / (2.0 * (1.0 + kappa01)),
            cross_section: sigma01 * sigma01,
        })
    }

    /// An intruder with the gas's own mass, size and coefficients (self-diffusion).
    pub fn identical(gas: &Material) -> Self {
        IntruderMaterial::new(gas, 1.0, 1.0, gas.q, gas.eps, gas.beta)
            .expect("a valid gas material is a valid intruder")
    }

    /// Smooth against the gas (`beta0 = -1`): no tangential impulse, the intruder's spin never
    /// changes (it carries no spin arrays).
    pub fn is_smooth(&self) -> bool {
        self.beta0 == -1.0
    }

    /// The impulse `J` on the gas particle for contact direction `n` (intruder to gas), and
    /// `n x J`, taken as `2 m01 eta01 (n x g_ct)` (`n x n = 0` in arithmetic): a smooth pair's
    /// spin change is then exactly zero, not rounding.
    #[inline(always)]
    pub fn impulse(&self, n: V3, v0: V3, v1: V3, s0: V3, s1: V3) -> (V3, V3) {
        let g = sub(v0, v1);
        let gn = dot(g, n);
        let ssum = [s0[0] + s1[0], s0[1] + s1[1], s0[2] + s1[2]];
        let nxs = cross(n, ssum);
        // g_c = g - n x S; its normal part is g.n exactly (n . (n x S) = 0)
        let gct: V3 = vec3::each(|k| g[k] - nxs[k] - gn * n[k]);
        let (a, b) = (2.0 * self.m01 * self.a01, 2.0 * self.m01 * self.eta01);
        let j = vec3::each(|k| a * gn * n[k] + b * gct[k]);
        (j, scale(b, cross(n, gct)))
    }

    /// The intruder's side of a collision: `v0 -= J/m0`, `s0 -= (n x J)/(q0 m0)` (the gas
    /// partner is left as it was: the tracer limit).
    #[inline(always)]
    pub fn collide_intruder(&self, n: V3, v0: &mut V3, s0: &mut V3, v1: V3, s1: V3) {
        let (j, nxj) = self.impulse(n, *v0, v1, *s0, s1);
        let (inv_m0, r0) = (1.0 / self.mass_ratio, 1.0 / (self.q0 * self.mass_ratio));
        for k in 0..3 {
            v0[k] -= j[k] * inv_m0;
            s0[k] -= nxj[k] * r0;
        }
    }

    /// The intruder's side of a smooth collision (no spins): `v0 -= 2 m01 a01 (g.n) n / m0`.
    #[inline(always)]
    pub fn collide_intruder_smooth(&self, n: V3, v0: &mut V3, v1: V3) {
        let gn = dot(sub(*v0, v1), n);
        let f = 2.0 * self.m01 * self.a01 * gn / self.mass_ratio;
        for k in 0..3 {
            v0[k] -= f * n[k];
        }
    }

    /// Both sides (molecular dynamics, where the gas feels the intruder).
    #[inline(always)]
    pub fn collide_both(&self, n: V3, v0: &mut V3, s0: &mut V3, v1: &mut V3, s1: &mut V3) {
        let (j, nxj) = self.impulse(n, *v0, *v1, *s0, *s1);
        let (inv_m0, r0, r1) = (
            1.0 / self.mass_ratio,
            1.0 / (self.q0 * self.mass_ratio),
            1.0 / self.q,
        );
        for k in 0..3 {
            v0[k] -= j[k] * inv_m0;
            v1[k] += j[k];
            s0[k] -= nxj[k] * r0;
            s1[k] -= nxj[k] * r1;
        }
    }

    /// Energy the collision removes (units of `m`), from PHYSICS.md:
    /// `dE = (m01/2) [(1 - eps0^2)(g.n)^2 + kappa01/(1 + kappa01) (1 - beta0^2) |g_ct|^2]`.
    pub fn energy_loss(&self, n: V3, v0: V3, v1: V3, s0: V3, s1: V3) -> f64 {
        let g = sub(v0, v1);
        let gn = dot(g, n);
        let nxs = cross(n, [s0[0] + s1[0], s0[1] + s1[1], s0[2] + s1[2]]);
        let gct: V3 = vec3::each(|k| g[k] - nxs[k] - gn * n[k]);
        let k = self.kappa01;
        0.5 * self.m01
            * ((1.0 - self.eps0 * self.eps0) * gn * gn
                + k / (1.0 + k) * (1.0 - self.beta0 * self.beta0) * dot(gct, gct))
    }

    /// Kinetic energy of the pair, translational and rotational (units of `m`).
    pub fn pair_energy(&self, v0: V3, s0: V3, v1: V3, s1: V3) -> f64 {
        let (m0, q0, q) = (self.mass_ratio, self.q0, self.q);
        0.5 * (m0 * dot(v0, v0) + q0 * m0 * dot(s0, s0) + dot(v1, v1) + q * dot(s1, s1))
    }

    /// The mimicry mass ratio at this size ratio (PHYSICS.md): the root `x > 0` of
    /// `x (1 + x) = (1 + sigma0/sigma)^4 / 8`.
    pub fn mimicry_mass_ratio(size_ratio: f64) -> f64 {
        let c = (1.0 + size_ratio).powi(4) / 8.0;
        // x = (-1 + sqrt(1 + 4c))/2 without cancellation for small c
        2.0 * c / (1.0 + (1.0 + 4.0 * c).sqrt())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::collide_rough;
    use crate::rng::Rng;
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, StandardNormal};

    fn gauss3(rng: &mut Rng, s: f64) -> V3 {
        vec3::each(|_| s * Distribution::<f64>::sample(&StandardNormal, &mut *rng))
    }

    fn unit(rng: &mut Rng) -> V3 {
        let a = gauss3(rng, 1.0);
        scale(1.0 / dot(a, a).sqrt(), a)
    }

    /// A random unequal pair: materials, states and an approaching contact direction.
    fn random_pair(rng: &mut Rng) -> (IntruderMaterial, V3, V3, V3, V3, V3) {
        let u = |rng: &mut Rng| rng.random::<f64>();
        let gas =
            Material::new(2.0 * u(rng) - 1.0, 2.0 * u(rng) - 1.0, 0.05 + 0.6 * u(rng)).unwrap();
        let im = IntruderMaterial::new(
            &gas,
            10f64.powf(4.0 * u(rng) - 2.0),
            10f64.powf(2.0 * u(rng) - 1.0),
            0.05 + 0.6 * u(rng),
            2.0 * u(rng) - 1.0,
            2.0 * u(rng) - 1.0,
        )
        .unwrap();
        let (v0, v1, s0, s1) = (
            gauss3(rng, 1.0),
            gauss3(rng, 1.0),
            gauss3(rng, 1.0),
            gauss3(rng, 1.0),
        );
        let mut n = unit(rng);
        if dot(sub(v0, v1), n) < 0.0 {
            n = scale(-1.0, n);
        }
        (im, n, v0, v1, s0, s1)
    }

    #[test]
    fn unequal_rule_keeps_momentum_contact_angular_momentum_and_restitutes() {
        let mut rng = Rng::seed_from_u64(7);
        for _ in 0..2000 {
            let (im, n, v0, v1, s0, s1) = random_pair(&mut rng);
            let (mut a0, mut b0, mut a1, mut b1) = (v0, s0, v1, s1);
            im.collide_both(n, &mut a0, &mut b0, &mut a1, &mut b1);
            let m0 = im.mass_ratio;
            let tol = 1e-12 * (1.0 + m0 + 1.0 / m0);
            for k in 0..3 {
                // total momentum
                let p = m0 * v0[k] + v1[k];
                let p2 = m0 * a0[k] + a1[k];
                assert!((p - p2).abs() < tol * (1.0 + p.abs()), "momentum");
            }
            // angular momentum of each sphere about the contact point, I w + m (r - r_c) x v;
            // r - r_c is -(sigma0/2) n for the intruder and +(sigma/2) n for the gas sphere, and
            // I w = q m (sigma/2) s in velocity-unit spins: both carry the radius, so compare
            // q0 m0 s0 - m0 n x v0 and q s1 + n x v1
            let l0 = |v: V3, s: V3| -> V3 {
                let nxv = cross(n, v);
                vec3::each(|k| im.q0 * m0 * s[k] - m0 * nxv[k])
            };
            let l1 = |v: V3, s: V3| -> V3 {
                let nxv = cross(n, v);
                vec3::each(|k| im.q * s[k] + nxv[k])
            };
            let (before0, after0) = (l0(v0, s0), l0(a0, b0));
            let (before1, after1) = (l1(v1, s1), l1(a1, b1));
            for k in 0..3 {
                assert!(
                    (before0[k] - after0[k]).abs() < tol * 10.0,
                    "intruder L about contact"
                );
                assert!(
                    (before1[k] - after1[k]).abs() < tol * 10.0,
                    "gas L about contact"
                );
            }
            // restitution of the contact velocity
            let gc = |v0: V3, v1: V3, s0: V3, s1: V3| -> V3 {
                let nxs = cross(n, [s0[0] + s1[0], s0[1] + s1[1], s0[2] + s1[2]]);
                vec3::each(|k| v0[k] - v1[k] - nxs[k])
            };
            let (g, g2) = (gc(v0, v1, s0, s1), gc(a0, a1, b0, b1));
            let (gn, gn2) = (dot(g, n), dot(g2, n));
            assert!((gn2 + im.eps0 * gn).abs() < 1e-10 * (1.0 + gn.abs()) * (1.0 + m0 + 1.0 / m0));
            for k in 0..3 {
                let (t, t2) = (g[k] - gn * n[k], g2[k] - gn2 * n[k]);
                assert!(
                    (t2 + im.beta0 * t).abs() < 1e-10 * (1.0 + t.abs()) * (1.0 + m0 + 1.0 / m0)
                );
            }
            // energy loss
            let de = im.pair_energy(v0, s0, v1, s1) - im.pair_energy(a0, b0, a1, b1);
            let want = im.energy_loss(n, v0, v1, s0, s1);
            let scale_e = im.pair_energy(v0, s0, v1, s1);
            assert!(
                (de - want).abs() < 1e-11 * scale_e,
                "energy: {de} vs {want}"
            );
            // the intruder-only update is the intruder's half of the full one, to the bit
            let (mut c0, mut d0) = (v0, s0);
            im.collide_intruder(n, &mut c0, &mut d0, v1, s1);
            assert_eq!((c0, d0), (a0, b0));
        }
    }

    #[test]
    fn identical_intruder_reduces_to_the_gas_rule() {
        let mut rng = Rng::seed_from_u64(11);
        for _ in 0..1000 {
            let (im, n, v0, v1, s0, s1) = random_pair(&mut rng);
            let gas = Material::new(im.eps0, im.beta0, im.q0).unwrap();
            let same = IntruderMaterial::identical(&gas);
            assert!((same.m01 - 0.5).abs() < 1e-15 && (same.kappa01 - gas.q).abs() < 1e-15);
            assert!((same.eta01 - gas.eta).abs() < 1e-15 && same.cross_section == 1.0);
            let (mut a0, mut b0, mut a1, mut b1) = (v0, s0, v1, s1);
            same.collide_both(n, &mut a0, &mut b0, &mut a1, &mut b1);
            let e = scale(-1.0, n);
            let (mut c0, mut c1, mut d0, mut d1) = (v0, v1, s0, s1);
            collide_rough(&gas, e, &mut c0, &mut c1, &mut d0, &mut d1);
            for k in 0..3 {
                for (x, y) in [
                    (a0[k], c0[k]),
                    (a1[k], c1[k]),
                    (b0[k], d0[k]),
                    (b1[k], d1[k]),
                ] {
                    assert!((x - y).abs() < 1e-13 * (1.0 + y.abs()), "{x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn smooth_intruder_update_equals_the_rough_rule_at_beta0_minus_one() {
        let mut rng = Rng::seed_from_u64(3);
        for _ in 0..500 {
            let (im, n, v0, v1, s0, s1) = random_pair(&mut rng);
            let gas = Material::new(0.5, 0.5, im.q).unwrap();
            let sm =
                IntruderMaterial::new(&gas, im.mass_ratio, im.size_ratio, im.q0, im.eps0, -1.0)
                    .unwrap();
            assert!(sm.is_smooth() && sm.eta01 == 0.0);
            let (mut a0, mut b0) = (v0, s0);
            sm.collide_intruder(n, &mut a0, &mut b0, v1, s1);
            let mut c0 = v0;
            sm.collide_intruder_smooth(n, &mut c0, v1);
            assert_eq!(b0, s0, "a smooth intruder's spin never changes");
            for k in 0..3 {
                assert!((a0[k] - c0[k]).abs() < 1e-13 * (1.0 + c0[k].abs()));
            }
        }
    }

    #[test]
    fn mimicry_mass_ratio_matches_physics_md() {
        // PHYSICS.md: sigma0/sigma = 2 gives m0/m = 2.721025; equal size gives x(1+x) = 2, x = 1
        let x = IntruderMaterial::mimicry_mass_ratio(2.0);
        assert!((x - 2.721025).abs() < 5e-7, "{x}");
        assert!((IntruderMaterial::mimicry_mass_ratio(1.0) - 1.0).abs() < 1e-15);
        let tiny = IntruderMaterial::mimicry_mass_ratio(1e-2);
        assert!((tiny * (1.0 + tiny) - 1.01f64.powi(4) / 8.0).abs() < 1e-15);
    }

    #[test]
    fn bad_intruder_fields_name_themselves() {
        let gas = Material::new(0.9, 0.9, 0.4).unwrap();
        let field = |m, s, q0, e, b| {
            IntruderMaterial::new(&gas, m, s, q0, e, b)
                .unwrap_err()
                .field
        };
        assert_eq!(field(0.0, 1.0, 0.4, 0.9, 0.9), "intruder.mass_ratio");
        assert_eq!(field(f64::NAN, 1.0, 0.4, 0.9, 0.9), "intruder.mass_ratio");
        assert_eq!(field(1.0, -1.0, 0.4, 0.9, 0.9), "intruder.size_ratio");
        assert_eq!(
            field(1.0, f64::INFINITY, 0.4, 0.9, 0.9),
            "intruder.size_ratio"
        );
        assert_eq!(field(1.0, 1.0, 0.7, 0.9, 0.9), "intruder.q");
        assert_eq!(field(1.0, 1.0, 0.0, 0.9, 0.9), "intruder.q");
        assert_eq!(field(1.0, 1.0, 0.4, 1.5, 0.9), "intruder.eps");
        assert_eq!(field(1.0, 1.0, 0.4, 0.9, -1.1), "intruder.beta");
    }
}
