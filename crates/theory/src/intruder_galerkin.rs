//! The Galerkin `D0` of an intruder: its Boltzmann–Lorentz equation solved with the machinery of
//! self-diffusion ([`crate::tracer`]), with the unequal pair layout and collision map.
//!
//! Formulation ([`crate::tracer`]'s). Rescaled time `ds = nu0 dt`,
//! `nu0 = g2 n sigma^2 v_T` (the gas's); the intruder's reduced state is `c = v0/v_T0`,
//! `w = s0/s_T0` with `v_T0 = sqrt(2 T0/m0)`, `s_T0 = sqrt(2 R0/(q0 m0))` (spins in velocity
//! units, `s0 = (sigma0/2) w0`), its distribution the two-temperature Maxwellian at the
//! Maxwellian `T0, R0` of [`super::temperatures`]. The gas partner's is `c1 = v1/v_T`,
//! `w1 = s1/s_T` (Maxwellian at its `r`, or eq. `eq:disfunc` linearised in given cumulants, as in
//! the self-diffusion solve). With `tau = v_T0/v_T = sqrt(theta/m0)`,
//! `tau_s = s_T0/v_T = sqrt(rho/(q0 m0))`, `kappa = s_T/v_T = sqrt(r/q)` (`theta = T0/T`,
//! `rho = R0/T`), the physical `g = v0 - v1` and `S = s0 + s1` are `v_T (tau c - c1)` and
//! `v_T (tau_s w + kappa w1)`, and the rule of PHYSICS.md with `n = -z` (the self-diffusion
//! engine's `e = z`, approaching `g_z < 0`) gives
//!
//! ```text
//! Delta c = -(2 mu/tau) [ a01 g_n + eta01 (g_t + z x S) ]
//! Delta w =  (2 mu eta01/(q0 tau_s)) (z x g - S_perp)          (g, S in units of v_T)
//! ```
//!
//! Pair layout ([`Measure::CollisionTracer`]): the tangential slots hold `c_x, c_y` and
//! `c1_x, c1_y`; the normal components are mixed so that `g_z` is one slot: with
//! `s = sqrt(1 + tau^2)`, `c_z = (tau/s) G + (1/s) K`, `c1_z = -(1/s) G + (tau/s) K`,
//! `G = g_slot/sqrt(2)`, `K = sqrt(2) C_slot` (independent, each `N(0, 1/2)`), so that
//! `tau c_z - c1_z = (s/sqrt(2)) g_slot`. For the identical intruder (`tau = 1`) this is exactly
//! [`crate::moments::tracer_pair`]. The collision rate in `nu0` units is then
//! `(sigma01/sigma)^2 (s/sqrt(2)) Theta(-g_slot) |g_slot|`: the measure's kernel times
//! `(sigma01/sigma)^2 s/sqrt(2)`.
//!
//! Generator: `L = L_coll` plus, in the HCS, the rescaling drift `(zeta~/2)(c.grad_c + w.grad_w)`
//! (`T0` and `R0` decay at the gas's rate `zeta` in the scaling state; `zeta~ = zeta/nu0 =
//! (8/3) sqrt(2 pi) zeta*`), under white noise the intruder's kicks
//! `(h/theta)(zeta~/4) lap_c` (`h = 1, m0/m, 0` for equal power, same kicks, none: module docs
//! of [`super`]). `M_ab = -<psi_a . L psi_b>`, `rhs_a = <psi_a . c>`, and
//! `D0/D_E = tau^2 (8 sqrt(2 pi)/9) rhs . M^-1 rhs` (`D_E` the gas's). The basis is
//! [`crate::basis`]'s, orthonormalised by its Maxwellian Gram matrix before solving.
//!
//! The compiled-in tables of self-diffusion cover equal spheres only (their symbolic parameters
//! are the five of the equal rule), so every element is computed at runtime, with the numbers
//! of the point substituted before the algebra (no symbolic parameters: far fewer terms). The
//! order caps are self-diffusion's, [`MAX_ORDER`] = 3 for rough intruders (27 functions) and
//! [`MAX_ORDER_SMOOTH`] = 8 for smooth ones: one point takes 60–90 ms in a release build on one
//! loaded core (the first call of a process about 0.25 s more, for the parameter-free tables and
//! self-diffusion's). `D0/D` divides each order's `D0` by the gas's self-diffusion `D` of the same
//! order ([`crate::tracer::d_over_de_by_order`], the same gas), so that the truncation
//! of the shared machinery partly cancels and the identical intruder gives 1 at every order;
//! the value is the last order's (the intruder's sequence stops by self-diffusion's rule).
//!
//! Limits. As for self-diffusion, the HCS sequence converges only while the collisions dominate
//! the rescaling drift: heavy intruders in the HCS (their Maxwellian `T0/T` grows steeply with
//! `m0/m`, flagged `near_critical`) have sequences that do not settle (0.9/0.9, `m0/m = 100`:
//! 732, 485, 472, 532; the truncation estimate says 11 %), and very heavy small ones
//! (`m0/m = 1e4`, `sigma0/sigma = 0.01`) a negative `D0`, reported as `Singular`: no finite
//! `D0/D_E` of the scaling state in this basis. Light intruders converge slowly (rough,
//! `m0/m = 0.01`: the last steps about 0.4 %, stated in the truncation estimate).

use rayon::prelude::*;

use super::{Builder, IntruderMaterial, IntruderNoise, Temperatures};
use crate::basis::{self, TrialFunction};
use crate::moments::{N_WEIGHTS, cumulant_functions, single_averages, single_weights};
use crate::poly::{
    Measure, PARTNER_SLOTS, Poly, SLOT_C, SLOT_G, SLOT_W1, SLOT_W2, V3, integrate_bilinear,
};
use crate::sonine::Lin;
use crate::{Coefficients, TheoryError, TheoryMode, tracer};

/// Highest order of a rough intruder's basis (27 functions at order 3, as for self-diffusion).
pub const MAX_ORDER: usize = 3;
/// Highest order of a smooth intruder's basis (`c c^(2i)`, as for self-diffusion).
pub const MAX_ORDER_SMOOTH: usize = 8;
/// Relative change of `D0` at which the sequence stops (the self-diffusion solve's).
pub const TOLERANCE: f64 = tracer::TOLERANCE;

/// The numbers of one point that enter the collision map and the layout.
#[derive(Clone, Copy, Debug)]
struct Point {
    tau: f64,
    tau_s: f64,
    kappa: f64,
    mu: f64,
    a01: f64,
    eta01: f64,
    q0: f64,
    /// `(sigma01/sigma)^2 s/sqrt(2)`.
    rate: f64,
}

/// The pair before the collision (module docs), intruder `(c, w)`, gas `(c1, w1)`.
fn layout(p: &Point) -> [V3; 4] {
    let v = Poly::var;
    let s = (1.0 + p.tau * p.tau).sqrt();
    let g = v(SLOT_G + 2).scale(1.0 / 2f64.sqrt());
    let k = v(SLOT_C + 2).scale(2f64.sqrt());
    let cz = &g.scale(p.tau / s) + &k.scale(1.0 / s);
    let c1z = &g.scale(-1.0 / s) + &k.scale(p.tau / s);
    [
        V3([v(SLOT_C), v(SLOT_C + 1), cz]),
        V3::slots(SLOT_W1),
        V3([v(SLOT_G), v(SLOT_G + 1), c1z]),
        V3::slots(SLOT_W2),
    ]
}

/// The intruder after the collision (module docs for the map).
fn after(p: &Point, pair: &[V3; 4]) -> (V3, V3) {
    let [c, w, c1, w1] = pair;
    let g = c.scale(p.tau).sub(c1);
    let big_s = w.scale(p.tau_s).add(&w1.scale(p.kappa));
    let z = V3([Poly::zero(), Poly::zero(), Poly::constant(1.0)]);
    let g_n = V3([Poly::zero(), Poly::zero(), g.0[2].clone()]);
    let g_t = V3([g.0[0].clone(), g.0[1].clone(), Poly::zero()]);
    let s_perp = V3([big_s.0[0].clone(), big_s.0[1].clone(), Poly::zero()]);
    let f = 2.0 * p.mu / p.tau;
    let dc = g_n
        .scale(-f * p.a01)
        .add(&g_t.add(&z.cross(&big_s)).scale(-f * p.eta01));
    let c_after = c.add(&dc);
    if p.eta01 == 0.0 {
        return (c_after, w.clone());
    }
    let dw = z
        .cross(&g)
        .sub(&s_perp)
        .scale(2.0 * p.mu * p.eta01 / (p.q0 * p.tau_s));
    (c_after, w.add(&dw))
}

/// One trial function's polynomials at a point.
struct Function {
    tested: V3,
    /// The partner average of `psi' - psi`, plain and times the gas's cumulant functions.
    kicked: Vec<V3>,
}

fn function(f: &TrialFunction, pair: &[V3; 4], post: &(V3, V3), n_weights: usize) -> Function {
    let psi = f.eval(&pair[0], &pair[1]);
    let delta = f.eval(&post.0, &post.1).sub(&psi);
    let average = |v: &V3| {
        V3(std::array::from_fn(|i| {
            v.0[i].average_over(&PARTNER_SLOTS, 0.5)
        }))
    };
    let mut kicked = vec![average(&delta)];
    if n_weights > 1 {
        let partner = cumulant_functions(&pair[2], &pair[3]);
        for phi in partner.iter().take(n_weights - 1) {
            kicked.push(average(&delta.times(phi)));
        }
    }
    Function {
        tested: psi,
        kicked,
    }
}

fn parts(v: &V3) -> [&Poly; 3] {
    [&v.0[0], &v.0[1], &v.0[2]]
}

/// Single-particle (Maxwellian) averages: Gram, Laplacian and right-hand side of a basis.
struct Single {
    gram: Vec<f64>,
    laplace: Vec<f64>,
    rhs: Vec<f64>,
}

fn single(basis: &[TrialFunction]) -> Single {
    let n = basis.len();
    let sw = single_weights();
    let (c, w) = (V3::slots(SLOT_C), V3::slots(SLOT_W1));
    let psi: Vec<V3> = basis.iter().map(|f| f.eval(&c, &w)).collect();
    let lap: Vec<V3> = psi
        .iter()
        .map(|v| {
            V3(std::array::from_fn(|k| {
                (0..3).fold(Poly::zero(), |acc, i| {
                    &acc + &v.0[k].derivative(SLOT_C + i).derivative(SLOT_C + i)
                })
            }))
        })
        .collect();
    let avg = |p: &Poly| single_averages(p, &sw)[0];
    let mut gram = vec![0.0; n * n];
    let mut laplace = vec![0.0; n * n];
    for a in 0..n {
        for b in 0..n {
            gram[a * n + b] = avg(&psi[a].dot(&psi[b]));
            laplace[a * n + b] = avg(&psi[a].dot(&lap[b]));
        }
    }
    Single {
        gram,
        laplace,
        rhs: psi.iter().map(|p| avg(&p.dot(&c))).collect(),
    }
}

/// The Maxwellian single-particle averages of the basis up to the cap, built once.
fn single_tables(smooth: bool) -> &'static Single {
    static SMOOTH: std::sync::OnceLock<Single> = std::sync::OnceLock::new();
    static ROUGH: std::sync::OnceLock<Single> = std::sync::OnceLock::new();
    let (cell, cap) = if smooth {
        (&SMOOTH, MAX_ORDER_SMOOTH)
    } else {
        (&ROUGH, MAX_ORDER)
    };
    cell.get_or_init(|| single(&basis::up_to(cap, smooth)))
}

/// The intruder's Galerkin `D0/D_E` and how it got there.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Solution {
    /// `D0/D_E` (the gas's `D_E`) at orders `0, 1, ..` (order 0 is the first Sonine value).
    pub by_order: Vec<f64>,
    /// Basis size at each order.
    pub basis_sizes: Vec<usize>,
    /// The value taken: the last order's, or for a diverging sequence the middle of the band of
    /// the orders around its smallest step (the self-diffusion rule).
    pub value: f64,
    /// Relative truncation estimate of `value` (the self-diffusion solve's rule).
    pub truncation: f64,
    pub rule: tracer::TruncationRule,
    /// Whether the last order changed `D0` by less than the tolerance (otherwise the cap).
    pub converged: bool,
    /// The Maxwellian temperatures the intruder's distribution has.
    pub temperatures: Temperatures,
}

/// The value and relative truncation estimate of a sequence by the self-diffusion solve's rule
/// ([`crate::tracer`] module docs; judged from order 2 on): where the steps grow twice
/// in a row (not converged), the middle of the band of the orders around the smallest step and
/// its half-width; where the steps shrink at least by half, the last step or its geometric
/// tail; otherwise the larger of the last two steps, or, where those steps have one sign and
/// shrink (`1/2 < rho < 1`), the geometric tail if it is larger (more cautious than the
/// self-diffusion rule, which light intruders' slowly shrinking steps would make optimistic).
/// Shorter sequences: the last step.
fn truncation(v: &[f64], converged: bool) -> (f64, f64, tracer::TruncationRule) {
    let n = v.len();
    let value = v[n - 1];
    let step = |k: usize| (v[k] - v[k - 1]).abs();
    if n < 3 {
        let last = if n == 2 { step(1) } else { 0.0 };
        return (value, last / value.abs(), tracer::TruncationRule::LastSteps);
    }
    let diverging =
        !converged && (4..n).any(|k| step(k) > step(k - 1) && step(k - 1) > step(k - 2));
    if diverging {
        let at = (2..n)
            .min_by(|&a, &b| step(a).total_cmp(&step(b)))
            .unwrap_or(n - 1);
        let band = &v[at - 1..(at + 2).min(n)];
        let lo = band.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = band.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let mid = 0.5 * (lo + hi);
        return (
            mid,
            0.5 * (hi - lo) / mid.abs(),
            tracer::TruncationRule::Band,
        );
    }
    let (last, before) = (step(n - 1), step(n - 2));
    if last == 0.0 {
        return (value, 0.0, tracer::TruncationRule::Geometric);
    }
    let rho = last / before;
    if rho <= 0.5 {
        let tail = last * rho / (1.0 - rho);
        (
            value,
            last.max(tail) / value.abs(),
            tracer::TruncationRule::Geometric,
        )
    } else {
        (
            value,
            last.max(before) / value.abs(),
            tracer::TruncationRule::LastSteps,
        )
    }
}

/// The gas's cumulant weights `[1, a20, a02, a11, b]` (`b = 3 bbar/2`) and how many are used.
fn gas_weights(given: Option<&Coefficients>) -> (Lin, usize) {
    match given {
        Some(c) if c.a20 != 0.0 || c.a02 != 0.0 || c.a11 != 0.0 || c.bbar != 0.0 => {
            ([1.0, c.a20, c.a02, c.a11, 1.5 * c.bbar], N_WEIGHTS)
        }
        _ => ([1.0, 0.0, 0.0, 0.0, 0.0], 1),
    }
}

/// Everything a point needs besides the basis: the checked material, its temperatures, the
/// map's numbers, the gas's `zeta~ = zeta/nu0` and the white-noise strength of the intruder's
/// Laplacian term (module docs).
struct Setup {
    im: IntruderMaterial,
    temps: Temperatures,
    p: Point,
    zeta: f64,
    noise_strength: f64,
}

fn setup(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
) -> Result<Setup, TheoryError> {
    let im = super::checked_material(eps, beta, q, im)?;
    let temps = super::temperatures(mode, eps, beta, q, &im, noise, given)?;
    let m0 = im.mass_ratio;
    let theta = temps.t0_over_t;
    let tau = (theta / m0).sqrt();
    let p = Point {
        tau,
        tau_s: temps
            .r0_over_t
            .map_or(1.0, |rho| (rho / (im.q0 * m0)).sqrt()),
        kappa: temps.gas.r.map_or(0.0, |r| (r / q).sqrt()),
        mu: 1.0 / (1.0 + m0),
        a01: im.a01,
        eta01: im.eta01,
        q0: im.q0,
        rate: im.cross_section * (1.0 + tau * tau).sqrt() / 2f64.sqrt(),
    };
    let zeta = 8.0 / 3.0 * (2.0 * std::f64::consts::PI).sqrt() * temps.gas.zeta_star;
    let heat = match noise {
        IntruderNoise::EqualPower => 1.0,
        IntruderNoise::SameKicks => m0,
        IntruderNoise::None => 0.0,
    };
    Ok(Setup {
        im,
        temps,
        p,
        zeta,
        noise_strength: heat / theta * zeta / 4.0,
    })
}

/// The intruder's Galerkin `D0/D_E`, grown order by order until the last order changes it by
/// less than `tolerance` (relative, judged from order 2 on) or to the cap (module docs).
#[allow(clippy::too_many_arguments)]
pub fn d0_over_de(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
    tolerance: f64,
) -> Result<Solution, TheoryError> {
    let Setup {
        im,
        temps,
        p,
        zeta,
        noise_strength,
    } = setup(mode, eps, beta, q, im, noise, given)?;
    let smooth = im.is_smooth();
    let tau = p.tau;
    let (x, n_weights) = gas_weights(given);
    let cap = if smooth { MAX_ORDER_SMOOTH } else { MAX_ORDER };
    let basis = basis::up_to(cap, smooth);
    let sizes = basis::sizes(cap, smooth);
    let n = basis.len();
    let sg = single_tables(smooth);
    let pair = layout(&p);
    let post = after(&p, &pair);
    let mut functions: Vec<Function> = Vec::with_capacity(n);
    let mut matrix = vec![0.0; n * n];
    let mut by_order: Vec<f64> = Vec::new();
    let mut converged = false;
    let pref = 8.0 * (2.0 * std::f64::consts::PI).sqrt() / 9.0 * tau * tau;
    for (order, &m) in sizes.iter().enumerate() {
        let old = functions.len();
        let new: Vec<Function> = basis[old..m]
            .par_iter()
            .map(|f| function(f, &pair, &post, n_weights))
            .collect();
        functions.extend(new);
        let pairs: Vec<(usize, usize)> = (0..m)
            .flat_map(|a| (0..m).map(move |b| (a, b)))
            .filter(|&(a, b)| a >= old || b >= old)
            .collect();
        let values: Vec<f64> = pairs
            .par_iter()
            .map(|&(a, b)| {
                let coll: f64 = (0..n_weights)
                    .map(|k| {
                        x[k] * integrate_bilinear(
                            &parts(&functions[a].tested),
                            &parts(&functions[b].kicked[k]),
                            Measure::CollisionTracer,
                        )
                        .constant()
                    })
                    .sum::<f64>()
                    * p.rate;
                let extra = match mode {
                    TheoryMode::Hcs => {
                        let (dc, dw) = basis[b].degrees();
                        0.5 * zeta * f64::from(dc + dw) * sg.gram[a * n + b]
                    }
                    TheoryMode::Thermostat => noise_strength * sg.laplace[a * n + b],
                };
                -coll - extra
            })
            .collect();
        for (&(a, b), v) in pairs.iter().zip(values) {
            matrix[a * n + b] = v;
        }
        let d = pref
            * tracer::orthonormal_quadratic_form(
                &matrix,
                &sg.gram,
                &sg.rhs,
                n,
                m,
                "intruder Galerkin system",
            )?;
        if !(d.is_finite() && d > 0.0) {
            return Err(TheoryError::Singular {
                what: format!("intruder Galerkin D0/D_E = {d} with {m} basis functions"),
            });
        }
        by_order.push(d);
        if order >= 2 && ((d - by_order[order - 1]) / d).abs() < tolerance {
            converged = true;
            break;
        }
    }
    let (value, trunc, rule) = truncation(&by_order, converged);
    Ok(Solution {
        basis_sizes: sizes[..by_order.len()].to_vec(),
        value,
        truncation: trunc,
        rule,
        converged,
        temperatures: temps,
        by_order,
    })
}

/// The intruder's Galerkin `D0/D` against the gas's self-diffusion Galerkin `D`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Ratio {
    /// `D0/D` at each order of the intruder's sequence, over the gas's `D` at the same order.
    pub by_order: Vec<f64>,
    /// The last entry of `by_order` (or the band's middle, as for the intruder's own value).
    pub value: f64,
    /// Relative truncation estimate of `value`: the rule applied to the ratio's sequence.
    pub truncation: f64,
    /// The intruder's own sequence.
    pub intruder: Solution,
    /// The gas's `D/D_E` by order (tracer.rs), as many orders as the intruder's where they
    /// exist.
    pub gas_by_order: Vec<f64>,
}

/// The gas the self-diffusion solve is run in: the given coefficients or the Maxwellian at the
/// mode's Maxwell `r`.
fn gas_coefficients(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    given: Option<&Coefficients>,
) -> Result<Coefficients, TheoryError> {
    match given {
        Some(c) => Ok(*c),
        None => tracer::maxwell_gas(mode, eps, beta, q),
    }
}

/// Galerkin `D0/D`: the intruder's `D0/D_E` at each order over the gas's self-diffusion
/// `D/D_E` of the same order ([`crate::tracer::d_over_de_by_order`], the same gas). A
/// smooth intruder in a rough gas has more orders than the gas's basis: those are divided by
/// the gas's highest order.
#[allow(clippy::too_many_arguments)]
pub fn d0_over_d(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
    tolerance: f64,
) -> Result<Ratio, TheoryError> {
    let intruder = d0_over_de(mode, eps, beta, q, im, noise, given, tolerance)?;
    let gas = gas_coefficients(mode, eps, beta, q, given)?;
    let top = intruder.by_order.len() - 1;
    let gas_by_order = tracer::d_over_de_by_order(mode, eps, beta, q, &gas, top)?;
    let by_order: Vec<f64> = intruder
        .by_order
        .iter()
        .enumerate()
        .map(|(k, d0)| d0 / gas_by_order[k.min(gas_by_order.len() - 1)])
        .collect();
    let (value, trunc, _) = truncation(&by_order, intruder.converged);
    Ok(Ratio {
        value,
        truncation: trunc,
        by_order,
        intruder,
        gas_by_order,
    })
}

/// The Galerkin keys of [`super::intruder_block`].
#[allow(clippy::too_many_arguments)]
pub(super) fn block_keys(
    b: &mut Builder,
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    im: &IntruderMaterial,
    noise: IntruderNoise,
    given: Option<&Coefficients>,
) {
    let r = d0_over_d(mode, eps, beta, q, im, noise, given, TOLERANCE);
    let gas = if given.is_some() {
        "the gas with the given coefficients (linearised in its cumulants)"
    } else {
        "the Maxwellian gas at its Maxwell r"
    };
    b.number(
        "D0_over_D_galerkin",
        &format!(
            "intruder's Boltzmann-Lorentz Galerkin D0 (two-temperature Maxwellian intruder at \
             T0/T_maxwell, R0/T_maxwell; unequal collision map and pair layout; basis grown by \
             order to tolerance {TOLERANCE} or the cap {MAX_ORDER} (smooth intruder: \
             {MAX_ORDER_SMOOTH})) over the gas's self-diffusion Galerkin D at the same order, \
             in {gas}"
        ),
        r.clone().map(|r| r.value),
    );
    b.put(
        "D0_over_D_galerkin_by_order",
        "the same at every order 0, 1, ..: order 0 is the first-Sonine D0/D of the same gas",
        r.clone().map(|r| r.by_order),
    );
    b.number(
        "D0_over_D_galerkin_truncation",
        "relative truncation estimate of D0_over_D_galerkin: the self-diffusion rule applied to \
         the ratio's sequence (geometric tail where the steps halve, else the larger of the last \
         two steps)",
        r.clone().map(|r| r.truncation),
    );
    b.number(
        "D0_over_DE_galerkin",
        "the intruder's Galerkin D0 over the gas's D_E = (T/m) tau_E, last order",
        r.clone().map(|r| r.intruder.value),
    );
    b.number(
        "D0_over_DE_galerkin_truncation",
        "relative truncation estimate of D0_over_DE_galerkin (the self-diffusion rule)",
        r.clone().map(|r| r.intruder.truncation),
    );
    b.put(
        "D0_over_D_galerkin_convergence",
        "order of the value, basis sizes, whether the tolerance was met before the cap, the \
         truncation rule of the intruder's sequence",
        r.map(|r| {
            serde_json::json!({
                "order": r.intruder.by_order.len() - 1,
                "basis_sizes": r.intruder.basis_sizes,
                "converged": r.intruder.converged,
                "truncation_rule": r.intruder.rule,
                "max_order": if im.beta0 == -1.0 { MAX_ORDER_SMOOTH } else { MAX_ORDER },
            })
        }),
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::Material;

    const Q: f64 = 0.4;

    fn gas_of(mode: TheoryMode, eps: f64, beta: f64) -> Coefficients {
        tracer::maxwell_gas(mode, eps, beta, Q).unwrap()
    }

    /// The identical intruder is the tagged gas particle: at every order its `D0/D_E` is
    /// tracer.rs's self-diffusion `D/D_E` to round-off (1e-12 relative), so `D0/D = 1` at every
    /// order, in both modes, rough and smooth. This checks the unequal layout and map against
    /// the symbolic equal-sphere engine (compiled-in tables) term by term.
    #[test]
    fn identical_intruder_reproduces_self_diffusion_at_every_order() {
        for (mode, eps, beta) in [
            (TheoryMode::Hcs, 0.9, 0.9),
            (TheoryMode::Hcs, 0.5, 0.0),
            (TheoryMode::Thermostat, 0.7, -0.5),
            (TheoryMode::Thermostat, 0.9, 0.9),
            (TheoryMode::Hcs, 0.8, -1.0),
            (TheoryMode::Thermostat, 0.6, -1.0),
        ] {
            let im = IntruderMaterial::identical(&Material::new(eps, beta, Q).unwrap());
            let noise = IntruderNoise::EqualPower;
            let s = d0_over_de(mode, eps, beta, Q, &im, noise, None, 0.0).unwrap();
            let gas = gas_of(mode, eps, beta);
            let want =
                tracer::d_over_de_by_order(mode, eps, beta, Q, &gas, s.by_order.len() - 1).unwrap();
            assert_eq!(want.len(), s.by_order.len());
            for (a, b) in s.by_order.iter().zip(&want) {
                assert!(
                    (a / b - 1.0).abs() < 1e-12,
                    "{mode:?} {eps} {beta}: {s:?} vs {want:?}"
                );
            }
            let r = d0_over_d(mode, eps, beta, Q, &im, noise, None, TOLERANCE).unwrap();
            assert!(r.by_order.iter().all(|x| (x - 1.0).abs() < 1e-12), "{r:?}");
            assert!(
                (r.value - 1.0).abs() < 1e-12 && r.truncation < 1e-12,
                "{r:?}"
            );
        }
    }

    /// Order 0 (the one function `c`) is the first-Sonine `D0` of PHYSICS.md for any intruder,
    /// to round-off (1e-12): mass, size, inertia, coefficients, mode and noise. In particular for
    /// smooth elastic spheres (the classical Lorentz-gas first approximation).
    #[test]
    fn order_zero_is_the_first_sonine_d0() {
        let gas = Material::new(0.9, 0.9, Q).unwrap();
        let smooth_elastic = Material::new(1.0, -1.0, Q).unwrap();
        let mut cases = vec![];
        for (m0, s0, q0, eps0, beta0) in [
            (0.01, 1.0, 0.4, 0.9, 0.9),
            (0.3, 2.0, 0.2, 0.5, 0.0),
            (5.0, 0.5, 0.6, 1.0, 1.0),
            (50.0, 3.0, 0.4, 0.2, -1.0),
        ] {
            cases.push((
                gas,
                IntruderMaterial::new(&gas, m0, s0, q0, eps0, beta0).unwrap(),
            ));
            let im = IntruderMaterial::new(&smooth_elastic, m0, s0, q0, 1.0, -1.0).unwrap();
            cases.push((smooth_elastic, im));
        }
        for (g, im) in cases {
            for (mode, noise) in [
                (TheoryMode::Hcs, IntruderNoise::EqualPower),
                (TheoryMode::Thermostat, IntruderNoise::SameKicks),
                (TheoryMode::Thermostat, IntruderNoise::None),
            ] {
                let s = d0_over_de(mode, g.eps, g.beta, Q, &im, noise, None, TOLERANCE).unwrap();
                let first =
                    super::super::d0_over_de_sonine(mode, g.eps, g.beta, Q, &im, noise, None)
                        .unwrap();
                assert!(
                    (s.by_order[0] / first - 1.0).abs() < 1e-12,
                    "{im:?} {mode:?}: {s:?} {first}"
                );
            }
        }
    }

    /// Brownian limit (trend check): under the thermostat with no noise on the intruder, a heavy
    /// intruder thermalises with the gas (`T0 ~ T`), so it is slow (`v_T0/v_T ~ sqrt(m/m0)`),
    /// its collisional friction becomes linear in its velocity and the one-function (first
    /// Sonine) `D0` becomes exact: the relative distance of the Galerkin value from order 0
    /// falls monotonically with `m0/m` and stays below `0.1 m/m0` from `m0/m = 10` on (measured
    /// at 0.9/0.9: rough `0.066 m/m0`, smooth faster, about `0.03 (m/m0)^2`). With equal-power
    /// noise the heavy intruder is not slow (`T0/T` grows like `m0/m`, its thermal speed stays
    /// a fixed fraction of the gas's) and the distance levels off near 3e-4; in the HCS its
    /// `T0/T` grows faster still (module docs of `super`): neither is a Brownian limit.
    #[test]
    fn heavy_intruder_approaches_the_first_sonine_value() {
        let gas = Material::new(0.9, 0.9, Q).unwrap();
        let dev = |m0: f64, beta0: f64| {
            let im = IntruderMaterial::new(&gas, m0, 1.0, Q, 0.9, beta0).unwrap();
            let mode = TheoryMode::Thermostat;
            let noise = IntruderNoise::None;
            let s = d0_over_de(mode, 0.9, 0.9, Q, &im, noise, None, TOLERANCE).unwrap();
            (s.value / s.by_order[0] - 1.0).abs()
        };
        for beta0 in [0.9, -1.0] {
            let mut last = f64::INFINITY;
            for m0 in [3.0, 10.0, 30.0, 100.0, 1e3, 1e4] {
                let d = dev(m0, beta0);
                assert!(d < last, "{beta0} {m0}: {d} after {last}");
                assert!(m0 < 10.0 || d < 0.1 / m0, "{beta0} {m0}: {d}");
                last = d;
            }
        }
    }

    /// A gas given with zero cumulants is the Maxwellian path; with cumulants it is a finite,
    /// positive answer near the Maxwellian one (the cumulants are a few per cent).
    #[test]
    fn given_gas_coefficients() {
        let (mode, eps, beta) = (TheoryMode::Hcs, 0.9, 0.5);
        let gas = Material::new(eps, beta, Q).unwrap();
        let im = IntruderMaterial::new(&gas, 2.0, 1.5, 0.3, 0.8, 0.7).unwrap();
        let noise = IntruderNoise::EqualPower;
        let maxwell = gas_of(mode, eps, beta);
        let a = d0_over_d(mode, eps, beta, Q, &im, noise, None, TOLERANCE).unwrap();
        let b = d0_over_d(mode, eps, beta, Q, &im, noise, Some(&maxwell), TOLERANCE).unwrap();
        assert_eq!(a, b);
        let sonine = crate::sonine::solve(mode, eps, beta, Q, true)
            .unwrap()
            .coefficients();
        let c = d0_over_d(mode, eps, beta, Q, &im, noise, Some(&sonine), TOLERANCE).unwrap();
        assert!(
            c.value.is_finite() && (c.value / a.value - 1.0).abs() < 0.05,
            "{c:?} {a:?}"
        );
    }

    /// The engine's map, layout, rate and drift/noise against the Maxwellian temperature theory
    /// (an independent derivation: PHYSICS.md's energy formulas): at the Maxwellian `T0, R0`
    /// the generator's averages of `c^2` and `w^2` vanish, `<L c^2> = <L w^2> = 0` (1e-12
    /// relative to the collisional part or to the rate factor, whichever is larger: under white
    /// noise the spin balance is zero term by term), for unequal masses, sizes, inertias and coefficients,
    /// in the HCS and with every noise.
    #[test]
    fn the_maxwellian_temperatures_are_stationary_under_the_engine() {
        use crate::poly::integrate;
        let gas = Material::new(0.8, 0.5, Q).unwrap();
        for (m0, s0, q0, eps0, beta0) in [
            (0.05, 0.5, 0.3, 0.7, 0.2),
            (3.0, 2.0, 0.6, 0.9, 0.8),
            (20.0, 1.0, 0.1, 0.5, -0.4),
        ] {
            let im = IntruderMaterial::new(&gas, m0, s0, q0, eps0, beta0).unwrap();
            for (mode, noise) in [
                (TheoryMode::Hcs, IntruderNoise::EqualPower),
                (TheoryMode::Thermostat, IntruderNoise::EqualPower),
                (TheoryMode::Thermostat, IntruderNoise::SameKicks),
                (TheoryMode::Thermostat, IntruderNoise::None),
            ] {
                let st = setup(mode, gas.eps, gas.beta, Q, &im, noise, None).unwrap();
                let pair = layout(&st.p);
                let post = after(&st.p, &pair);
                let one = Poly::constant(1.0);
                for (psi, psi_after, dc, dw) in [
                    (pair[0].norm2(), post.0.norm2(), 2.0, 0.0),
                    (pair[1].norm2(), post.1.norm2(), 0.0, 2.0),
                ] {
                    let coll = st.p.rate
                        * integrate(&psi_after.sub(&psi), &one, Measure::CollisionTracer)
                            .constant();
                    // <psi> = 3/2; lap_c c^2 = 6, lap_c w^2 = 0
                    let extra = match mode {
                        TheoryMode::Hcs => 0.5 * st.zeta * (dc + dw) * 1.5,
                        TheoryMode::Thermostat => st.noise_strength * 3.0 * dc,
                    };
                    assert!(
                        (coll + extra).abs() < 1e-12 * coll.abs().max(st.p.rate),
                        "{m0} {mode:?} {noise:?} d = ({dc}, {dw}): {coll} + {extra}"
                    );
                }
            }
        }
    }

    /// Matrix elements against a Monte Carlo average of the model's own collision rule
    /// (`IntruderMaterial::collide_intruder`, an independent implementation in physical units):
    /// `<psi_a . (psi_b(1') - psi_b(1))>` over the collision measure, for unequal spheres and
    /// rough coupling, with both particles Maxwellian at the intruder's Maxwellian `T0, R0` and
    /// the gas's `T, R`. Tolerance: 5 standard errors of the sample mean (1e6 collisions, fixed
    /// seed; about 1.3 % of each element here). A run with 4e6 collisions and another seed
    /// agreed to within 1.3 standard errors (0.2 %) for all seven elements.
    #[test]
    fn elements_agree_with_a_monte_carlo_of_the_model_rule() {
        use crate::model::vec3::{dot, sub};
        use crate::rng::Rng;
        use rand::{RngExt, SeedableRng};
        use rand_distr::StandardNormal;
        let gas = Material::new(0.8, 0.5, Q).unwrap();
        let im = IntruderMaterial::new(&gas, 3.0, 2.0, 0.6, 0.9, 0.6).unwrap();
        let mode = TheoryMode::Hcs;
        let st = setup(mode, gas.eps, gas.beta, Q, &im, IntruderNoise::None, None).unwrap();
        let basis = basis::up_to(1, false);
        let pair = layout(&st.p);
        let post = after(&st.p, &pair);
        let funcs: Vec<Function> = basis.iter().map(|f| function(f, &pair, &post, 1)).collect();
        let exact = |a: usize, b: usize| {
            st.p.rate
                * integrate_bilinear(
                    &parts(&funcs[a].tested),
                    &parts(&funcs[b].kicked[0]),
                    Measure::CollisionTracer,
                )
                .constant()
        };
        // physical units: m = 1, T = 1; v_T = sqrt 2, nu0 = n sigma^2 v_T with n sigma^2 = 1
        let (m0, theta) = (im.mass_ratio, st.temps.t0_over_t);
        let rho = st.temps.r0_over_t.unwrap();
        let r = st.temps.gas.r.unwrap();
        let (sd_v0, sd_s0) = ((theta / m0).sqrt(), (rho / (im.q0 * m0)).sqrt());
        let (sd_s1, v_t) = ((r / Q).sqrt(), 2f64.sqrt());
        let (vt0, st0) = ((2.0 * theta / m0).sqrt(), (2.0 * rho / (im.q0 * m0)).sqrt());
        let mut rng = Rng::seed_from_u64(2024);
        let mut gauss = |sd: f64| -> [f64; 3] {
            std::array::from_fn(|_| sd * rng.sample::<f64, _>(StandardNormal))
        };
        let pairs = [(0, 0), (0, 4), (4, 0), (1, 1), (0, 1), (2, 3), (4, 4)];
        let samples = 1_000_000;
        let mut sum = vec![0.0; pairs.len()];
        let mut sum2 = vec![0.0; pairs.len()];
        // the trial function in numbers: structure times c^(2i) w^(2j) (c.w)^(2k)
        let eval = |f: &TrialFunction, c: [f64; 3], w: [f64; 3]| -> [f64; 3] {
            use crate::model::vec3::{cross, scale};
            let (c2, w2, cw) = (dot(c, c), dot(w, w), dot(c, w));
            let v = match f.structure {
                basis::Structure::C => c,
                basis::Structure::CrossW => cross(c, w),
                basis::Structure::WDot => scale(cw, w),
            };
            let k = c2.powi(f.i as i32) * w2.powi(f.j as i32) * (cw * cw).powi(f.k as i32);
            scale(k, v)
        };
        for _ in 0..samples {
            let (v0, s0, v1, s1) = (gauss(sd_v0), gauss(sd_s0), gauss(1.0), gauss(sd_s1));
            let u = gauss(1.0);
            let n = {
                let l = dot(u, u).sqrt();
                [u[0] / l, u[1] / l, u[2] / l]
            };
            let gn = dot(sub(v0, v1), n);
            if gn <= 0.0 {
                continue; // not approaching: the sample contributes zero
            }
            let (mut a0, mut b0) = (v0, s0);
            im.collide_intruder(n, &mut a0, &mut b0, v1, s1);
            let red = |v: [f64; 3], s: f64| -> [f64; 3] { std::array::from_fn(|k| v[k] / s) };
            let (c, w, c2, w2) = (red(v0, vt0), red(s0, st0), red(a0, vt0), red(b0, st0));
            // 4 pi (sigma01/sigma)^2 (g.n) / v_T, the rate in nu0 units times the sphere's area
            let weight = 4.0 * std::f64::consts::PI * im.cross_section * gn / v_t;
            for (k, &(a, b)) in pairs.iter().enumerate() {
                let pa = eval(&basis[a], c, w);
                let (pb, pb2) = (eval(&basis[b], c, w), eval(&basis[b], c2, w2));
                let x = weight * (0..3).map(|i| pa[i] * (pb2[i] - pb[i])).sum::<f64>();
                sum[k] += x;
                sum2[k] += x * x;
            }
        }
        let ns = samples as f64;
        for (k, &(a, b)) in pairs.iter().enumerate() {
            let mean = sum[k] / ns;
            let err = ((sum2[k] / ns - mean * mean) / ns).sqrt();
            let want = exact(a, b);
            assert!(
                (mean - want).abs() < 5.0 * err,
                "<{} . L {}>: MC {mean} +- {err}, exact {want}",
                basis[a].name(),
                basis[b].name()
            );
        }
    }

    /// Hard cases (`m0/m` 1e-3 and 1e4, `sigma0/sigma` 0.01 and 100, `eps0` 0 and 1,
    /// `beta0 = -1, 1`, both modes): no panic; a finite positive `D0/D` with a finite truncation
    /// estimate, or an error.
    #[test]
    fn robust_across_the_hard_cases() {
        let gas = Material::new(0.9, 0.9, Q).unwrap();
        let mut found = 0;
        for m0 in [1e-3, 1.0, 1e4] {
            for s0 in [0.01, 100.0] {
                for eps0 in [0.0, 1.0] {
                    for beta0 in [-1.0, 1.0] {
                        let im = IntruderMaterial::new(&gas, m0, s0, 0.1, eps0, beta0).unwrap();
                        for mode in [TheoryMode::Hcs, TheoryMode::Thermostat] {
                            let noise = IntruderNoise::EqualPower;
                            let r = d0_over_d(mode, 0.9, 0.9, Q, &im, noise, None, TOLERANCE);
                            if let Ok(r) = r {
                                assert!(r.value.is_finite() && r.value > 0.0, "{r:?}");
                                assert!(r.truncation.is_finite(), "{r:?}");
                                found += 1;
                            }
                        }
                    }
                }
            }
        }
        assert!(found > 0);
    }
}
