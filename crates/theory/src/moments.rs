//! The rough-sphere collision rule in reduced variables and exact collisional rates of moments over the Sonine-corrected distribution.
//!
//! Reduced variables: `c = v / v_T`, `w = omega / w_T` with `v_T = sqrt(2T/m)`,
//! `w_T = sqrt(2R/I)`. Dividing the contact velocity `g = v12 + (sigma/2) e x (w1 + w2)` by `v_T`
//! gives `c12 + kappa e x (w1 + w2)` with `kappa = (sigma/2) w_T / v_T = sqrt(r/q)` (use
//! `I = q m sigma^2 / 4`), and the spin update `2 eta/(q sigma) e x g_t` becomes
//! `lambda e x gamma_t` in `w`, with `lambda = eta / (q kappa)`. With `e = z` (see
//! [`Measure::Collision`]), writing `W = w1 + w2`:
//!
//! ```text
//! Delta c1 = -A g_z z - eta g_t - nu (z x W),        A = (1+eps)/2, nu = eta kappa
//! Delta w1 = lambda (z x g) - rho W_perp,            rho = lambda kappa = eta / q
//! Delta c2 = -Delta c1,  Delta w2 = Delta w1
//! ```
//!
//! A collisional rate of a single-particle moment `Psi`, per particle and per unit of the rate
//! `nu0 = g2 sigma^2 n v_T`, is
//! `J[Psi] = int dc1 dc2 dw1 dw2 de f1 f2 Theta(-c12.e) |c12.e| [Psi(1') - Psi(1)]`,
//! with `f` the reduced distribution of eq. `eq:disfunc` normalised to one. Products of
//! cumulants are dropped: `f1 f2 = M1 M2 (1 + sum_k X_k (phi_k(1) + phi_k(2)))`.

use super::poly::{
    Measure, N_PAR, PAR_A, PAR_ETA, PAR_LAMBDA, PAR_NU, PAR_RHO, ParamPoly, Poly, SLOT_C, SLOT_G,
    SLOT_W1, SLOT_W2, V3, integrate,
};

/// Number of cumulants: `a20, a02, a11, b` (in this order, index 1..=4 of a weight array).
pub const N_CUM: usize = 4;
/// Weight index 0 is the Maxwellian, 1..=4 the cumulant corrections.
pub const N_WEIGHTS: usize = N_CUM + 1;

/// The state of a colliding pair in reduced variables, as polynomials of the kinematic slots.
pub struct Pair {
    pub c1: V3,
    pub c2: V3,
    pub w1: V3,
    pub w2: V3,
}

/// The pair before the collision: `c1 = C + g/2`, `c2 = C - g/2`.
pub fn pair_before() -> Pair {
    let big_c = V3::slots(SLOT_C);
    let half_g = V3::slots(SLOT_G).scale(0.5);
    Pair {
        c1: big_c.add(&half_g),
        c2: big_c.sub(&half_g),
        w1: V3::slots(SLOT_W1),
        w2: V3::slots(SLOT_W2),
    }
}

/// The pair before the collision in the tracer layout of [`Measure::CollisionTracer`]:
/// `c1 = (x_0, x_1, C_z + g_z/2)`, `c2 = (x_3, x_4, C_z - g_z/2)` with the slots of `C` and `g`
/// (their tangential slots now hold the two particles' own tangential velocities).
///
/// [`Measure::CollisionTracer`]: super::poly::Measure::CollisionTracer
pub fn tracer_pair() -> Pair {
    let v = Poly::var;
    let (cz, half_gz) = (v(SLOT_C + 2), v(SLOT_G + 2).scale(0.5));
    Pair {
        c1: V3([v(SLOT_C), v(SLOT_C + 1), &cz + &half_gz]),
        c2: V3([v(SLOT_G), v(SLOT_G + 1), &cz - &half_gz]),
        w1: V3::slots(SLOT_W1),
        w2: V3::slots(SLOT_W2),
    }
}

/// The pair after the collision with contact vector `e = z` (module docs for the rule).
pub fn pair_after(p: &Pair) -> Pair {
    let par = |i| Poly::var(i);
    let g = p.c1.sub(&p.c2);
    let big_w = p.w1.add(&p.w2);
    let z = V3([Poly::zero(), Poly::zero(), Poly::constant(1.0)]);
    let g_t = V3([g.0[0].clone(), g.0[1].clone(), Poly::zero()]);
    let w_perp = V3([big_w.0[0].clone(), big_w.0[1].clone(), Poly::zero()]);
    let g_n = V3([Poly::zero(), Poly::zero(), g.0[2].clone()]);
    let dc1 = g_n
        .times(&par(PAR_A))
        .add(&g_t.times(&par(PAR_ETA)))
        .add(&z.cross(&big_w).times(&par(PAR_NU)))
        .scale(-1.0);
    let dw1 = z
        .cross(&g)
        .times(&par(PAR_LAMBDA))
        .sub(&w_perp.times(&par(PAR_RHO)));
    Pair {
        c1: p.c1.add(&dc1),
        c2: p.c2.sub(&dc1),
        w1: p.w1.add(&dw1),
        w2: p.w2.add(&dw1),
    }
}

/// `S1(x) = 3/2 - x`.
fn sonine1(x: &Poly) -> Poly {
    &Poly::constant(1.5) - x
}

/// `S2(x) = (15 - 20 x + 4 x^2) / 8` (the corrected sign of PHYSICS.md).
fn sonine2(x: &Poly) -> Poly {
    (&(&Poly::constant(15.0) - &x.scale(20.0)) + &(x * x).scale(4.0)).scale(0.125)
}

/// The cumulant functions of eq. `eq:disfunc` for a particle with reduced `c, w`:
/// `S2(c^2), S2(w^2), S1(c^2) S1(w^2), (c.w)^2 - c^2 w^2 / 3` (the last multiplies `b`;
/// `bbar c^2 w^2 P2(cos theta) = (3/2) bbar ((c.w)^2 - c^2 w^2/3)`, so `b = 3 bbar / 2`).
pub fn cumulant_functions(c: &V3, w: &V3) -> [Poly; N_CUM] {
    let c2 = c.norm2();
    let w2 = w.norm2();
    let cw = c.dot(w);
    [
        sonine2(&c2),
        sonine2(&w2),
        &sonine1(&c2) * &sonine1(&w2),
        &(&cw * &cw) - &(&c2 * &w2).scale(1.0 / 3.0),
    ]
}

/// The pair weights: index 0 is 1 (the Maxwellian pair), index k the linear correction
/// `phi_k(1) + phi_k(2)`.
pub fn pair_weights(p: &Pair) -> [Poly; N_WEIGHTS] {
    let f1 = cumulant_functions(&p.c1, &p.w1);
    let f2 = cumulant_functions(&p.c2, &p.w2);
    std::array::from_fn(|k| {
        if k == 0 {
            Poly::constant(1.0)
        } else {
            &f1[k - 1] + &f2[k - 1]
        }
    })
}

/// The single-particle weights: 1 and `phi_k(c, w)`, in the [`Measure::Single`] slots.
pub fn single_weights() -> [Poly; N_WEIGHTS] {
    let f = cumulant_functions(&V3::slots(SLOT_C), &V3::slots(SLOT_W1));
    let mut w: [Poly; N_WEIGHTS] = Default::default();
    w[0] = Poly::constant(1.0);
    w[1..].clone_from_slice(&f);
    w
}

/// `4 pi <Theta |g_z| integrand * weight_k>` for every weight: the exact collisional integral of
/// `integrand` as a polynomial in the collision parameters, per weight.
pub fn collision_integrals(integrand: &Poly, weights: &[Poly]) -> Vec<ParamPoly> {
    weights
        .iter()
        .map(|w| integrate(integrand, w, Measure::Collision))
        .collect()
}

/// Single-particle averages `<psi * weight_k>` (pure numbers).
pub fn single_averages(psi: &Poly, weights: &[Poly]) -> Vec<f64> {
    weights
        .iter()
        .map(|w| integrate(psi, w, Measure::Single).constant())
        .collect()
}

/// Collision parameters of one point `(eps, beta, q)`; `r` enters only through `kappa` and is
/// left free so that root searches in `r` cost a few multiplications per evaluation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointParams {
    pub a: f64,
    pub eta: f64,
    pub rho: f64,
}

impl PointParams {
    pub fn new(eps: f64, beta: f64, q: f64) -> Self {
        let eta = super::closed::eta(beta, q);
        PointParams {
            a: 0.5 * (1.0 + eps),
            eta,
            rho: eta / q,
        }
    }
}

/// A Laurent polynomial in `kappa = sqrt(r/q)`: `sum_p coefs[p] kappa^(p + min_pow)`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct KappaPoly {
    min_pow: i32,
    coefs: Vec<f64>,
}

impl KappaPoly {
    /// Collapses a parameter polynomial at fixed `A, eta, rho`: a monomial
    /// `A^i eta^j nu^k lambda^l rho^m` is `A^i eta^(j+k) rho^(l+m) kappa^(k-l)`.
    pub fn collapse(p: &ParamPoly, at: &PointParams) -> Self {
        let pow = |e: &[u8; N_PAR]| e[PAR_NU - PAR_A] as i32 - e[PAR_LAMBDA - PAR_A] as i32;
        let (lo, hi) = p.terms.iter().fold((0, 0), |(lo, hi), (e, _)| {
            let k = pow(e);
            (lo.min(k), hi.max(k))
        });
        let mut coefs = vec![0.0; (hi - lo + 1) as usize];
        for (e, c) in &p.terms {
            let eta_pow = e[PAR_ETA - PAR_A] + e[PAR_NU - PAR_A];
            let rho_pow = e[PAR_LAMBDA - PAR_A] + e[PAR_RHO - PAR_A];
            let v = c
                * at.a.powi(e[0] as i32)
                * at.eta.powi(eta_pow as i32)
                * at.rho.powi(rho_pow as i32);
            coefs[(pow(e) - lo) as usize] += v;
        }
        KappaPoly { min_pow: lo, coefs }
    }

    /// Value at `kappa > 0`.
    pub fn eval(&self, kappa: f64) -> f64 {
        let horner = self.coefs.iter().rev().fold(0.0, |acc, &c| acc * kappa + c);
        horner * kappa.powi(self.min_pow)
    }

    /// Value and derivative `d/dkappa` at `kappa > 0`.
    pub fn eval_with_derivative(&self, kappa: f64) -> (f64, f64) {
        let (mut v, mut d) = (0.0, 0.0);
        for (p, &c) in self.coefs.iter().enumerate() {
            let n = p as i32 + self.min_pow;
            v += c * kappa.powi(n);
            d += c * f64::from(n) * kappa.powi(n - 1);
        }
        (v, d)
    }
}

/// The five raw parameters `[A, eta, nu, lambda, rho]` at temperature ratio `r` (for direct
/// evaluation of a [`ParamPoly`]). When `eta = 0` the spin couplings vanish whatever `r` is.
pub fn raw_params(at: &PointParams, q: f64, r: f64) -> [f64; N_PAR] {
    if at.eta == 0.0 {
        return [at.a, 0.0, 0.0, 0.0, 0.0];
    }
    let kappa = (r / q).sqrt();
    [at.a, at.eta, at.eta * kappa, at.rho / kappa, at.rho]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::poly::N_VARS;

    /// Deterministic pseudo-random numbers in [-1, 1) for test points (no RNG state shared).
    fn pseudo(i: u64) -> f64 {
        let x = (i.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 11) as f64 / (1u64 << 53) as f64;
        2.0 * x - 1.0
    }

    /// Random point of the kinematic slots plus the parameters of `(eps, beta, q, r)`.
    fn point(seed: u64, eps: f64, beta: f64, q: f64, r: f64) -> [f64; N_VARS] {
        let mut x = [0.0; N_VARS];
        for (i, v) in x.iter_mut().enumerate().take(12) {
            *v = 2.0 * pseudo(seed * 31 + i as u64);
        }
        let p = raw_params(&PointParams::new(eps, beta, q), q, r);
        x[12..].copy_from_slice(&p);
        x
    }

    /// PHYSICS.md: `g_n' = -eps g_n` and `g_t' = -beta g_t` for the contact velocity, in reduced
    /// form `gamma = c12 + kappa z x (w1 + w2)`; checked at random points to 1e-12.
    #[test]
    fn contact_velocity_restitution() {
        let before = pair_before();
        let after = pair_after(&before);
        let (eps, beta, q, r): (f64, f64, f64, f64) = (0.7, 0.3, 0.4, 0.8);
        let kappa = (r / q).sqrt();
        let z = V3([Poly::zero(), Poly::zero(), Poly::constant(1.0)]);
        let gamma = |p: &Pair| p.c1.sub(&p.c2).add(&z.cross(&p.w1.add(&p.w2)).scale(kappa));
        let (g0, g1) = (gamma(&before), gamma(&after));
        for s in 0..20 {
            let x = point(s, eps, beta, q, r);
            let ev = |v: &V3| [v.0[0].eval(&x), v.0[1].eval(&x), v.0[2].eval(&x)];
            let (a, b) = (ev(&g0), ev(&g1));
            assert!((b[2] + eps * a[2]).abs() < 1e-12);
            assert!((b[0] + beta * a[0]).abs() < 1e-12 && (b[1] + beta * a[1]).abs() < 1e-12);
        }
    }

    /// Energy `T (c1^2 + c2^2) + R (w1^2 + w2^2)`, i.e. `c^2 + r w^2` per particle, is conserved
    /// for `eps = 1`, `beta = +-1`; otherwise the loss is PHYSICS.md's
    /// `(1/4)[(1-eps^2) g_n^2 + q/(1+q) (1-beta^2) g_t^2]` in units of `m v_T^2` (tolerance 1e-12).
    #[test]
    fn energy_balance_of_the_rule() {
        let before = pair_before();
        let after = pair_after(&before);
        let energy = |p: &Pair, r: f64| {
            &(&p.c1.norm2() + &p.c2.norm2()) + &(&p.w1.norm2() + &p.w2.norm2()).scale(r)
        };
        let cases: [(f64, f64, f64, f64); 3] = [
            (1.0, 1.0, 0.4, 0.7),
            (1.0, -1.0, 0.5, 2.0),
            (0.6, 0.2, 0.3, 1.3),
        ];
        for &(eps, beta, q, r) in &cases {
            let kappa = (r / q).sqrt();
            let z = V3([Poly::zero(), Poly::zero(), Poly::constant(1.0)]);
            let gamma = before
                .c1
                .sub(&before.c2)
                .add(&z.cross(&before.w1.add(&before.w2)).scale(kappa));
            let de = &energy(&before, r) - &energy(&after, r);
            for s in 0..10 {
                let x = point(s + 100, eps, beta, q, r);
                let gn2 = gamma.0[2].eval(&x).powi(2);
                let gt2 = gamma.0[0].eval(&x).powi(2) + gamma.0[1].eval(&x).powi(2);
                // energy of one particle in units of T is c^2 + r w^2; m v_T^2 = 2T
                let expect = 2.0
                    * 0.25
                    * ((1.0 - eps * eps) * gn2 + q / (1.0 + q) * (1.0 - beta * beta) * gt2);
                assert!(
                    (de.eval(&x) - expect).abs() < 1e-12,
                    "{eps} {beta}: {} vs {expect}",
                    de.eval(&x)
                );
            }
        }
    }

    /// Momentum `c1 + c2` is conserved exactly (symbolically).
    #[test]
    fn momentum_conserved() {
        let before = pair_before();
        let after = pair_after(&before);
        assert_eq!(before.c1.add(&before.c2), after.c1.add(&after.c2));
    }

    /// Normalisation of `eq:disfunc`: every cumulant function has zero mean and leaves `<c^2>`
    /// and `<w^2>` unchanged (so `T` and `R` are those of the Maxwellian part), exactly.
    #[test]
    fn cumulant_functions_keep_normalisation() {
        let w = single_weights();
        let c2 = V3::slots(SLOT_C).norm2();
        let w2 = V3::slots(SLOT_W1).norm2();
        let one = Poly::constant(1.0);
        for (k, wk) in w.iter().enumerate().skip(1) {
            for psi in [&one, &c2, &w2] {
                let m = integrate(psi, wk, Measure::Single).constant();
                assert!(m.abs() < 1e-14, "k = {k}: {m}");
            }
        }
    }

    /// The moments that define the coefficients (PHYSICS.md): `a20 = (4/15)<c^4> - 1`, etc., and
    /// `bbar = (16/45) <c^2 w^2 P2(cos theta)>` with `bbar = 2b/3`; exact to 1e-14.
    #[test]
    fn coefficients_from_moments() {
        let w = single_weights();
        let c = V3::slots(SLOT_C);
        let wv = V3::slots(SLOT_W1);
        let (c2, w2, cw) = (c.norm2(), wv.norm2(), c.dot(&wv));
        let avg = |p: &Poly| single_averages(p, &w);
        let c4 = avg(&(&c2 * &c2));
        let w4 = avg(&(&w2 * &w2));
        let c2w2 = avg(&(&c2 * &w2));
        // c^2 w^2 P2 = (3/2)(c.w)^2 - c^2 w^2 / 2
        let p2 = avg(&(&(&cw * &cw).scale(1.5) - &(&c2 * &w2).scale(0.5)));
        let unit = |k: usize| {
            (0..N_WEIGHTS)
                .map(|i| f64::from(u8::from(i == k)))
                .collect::<Vec<_>>()
        };
        let close = |a: &[f64], b: &[f64]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-13);
        let scaled = |v: &[f64], s: f64| v.iter().map(|x| x * s).collect::<Vec<_>>();
        let mut e = unit(0);
        e[1] = 1.0;
        assert!(close(&scaled(&c4, 4.0 / 15.0), &e));
        let mut e = unit(0);
        e[2] = 1.0;
        assert!(close(&scaled(&w4, 4.0 / 15.0), &e));
        let mut e = unit(0);
        e[3] = 1.0;
        assert!(close(&scaled(&c2w2, 4.0 / 9.0), &e));
        // (16/45) <c^2 w^2 P2> = bbar = (2/3) b: coefficient of b is 2/3, nothing else.
        let mut e = vec![0.0; N_WEIGHTS];
        e[4] = 2.0 / 3.0;
        assert!(close(&scaled(&p2, 16.0 / 45.0), &e), "{p2:?}");
    }
}
