//! Self-diffusion solved to convergence: the Galerkin solution of the tagged particle's Boltzmann–Lorentz equation in a basis grown order by order ([`super::basis`]) until the last order changes `D` by less than a tolerance.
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
//! (it is the paper's `-zeta T dD/dT` term: the one-function basis gives exactly its `-zeta/2`).
//! The displacement is `x = l int c ds` with the constant `l = v_T / nu0`, so
//! `D / D_E = (8 sqrt(2 pi) / 9) int_0^inf <c(s).c(0)> ds` and the time integral is `<c . h>`
//! with `-L h = c`. The Galerkin solution in a basis `psi_1..psi_n` solves `M x = rhs` with
//! `M_ab = -<psi_a . L psi_b>`, `rhs_a = <psi_a . c>`, and
//! `D/D_E = (8 sqrt(2 pi)/9) rhs . M^-1 rhs` (the paper's projection uses `M^T`, which gives the
//! same value). The matrix elements are exact polynomial integrals, symbolic in the collision
//! parameters, built once per process (most are compiled in: `tracer_tables_{rough,smooth}.bin`). The gas
//! is the Maxwellian at a temperature ratio `r` ([`maxwell_gas`]), or eq. `eq:disfunc`
//! linearised in its cumulants (any `r, a20, a02, a11, bbar`: the Sonine theory's or a run's
//! measured ones).
//!
//! The first five functions of the rough basis (order 1: `c, c x w, w (c.w), c w^2, c c^2`) are
//! the five-function basis of the first Galerkin solution (wave 1, which had its own module):
//! [`d_over_de_by_basis`] gives `D` with its first 1..5 functions, the theory block's
//! `_by_basis` keys. For smooth spheres those keys keep the spin functions in the basis (they
//! decouple: sizes 1 to 4 are the one-function value), while the converged smooth sequence uses
//! the basis `c c^(2i)` alone.
//!
//! The elements of a basis function are built the first time an order needs it (the higher
//! orders cost seconds, the first two milliseconds) and kept for the process. Before solving,
//! the basis is orthonormalised with the Maxwellian Gram matrix (Cholesky): the monomials of
//! high degree are far from orthogonal, and the solution does not depend on the basis of the
//! space it spans.
//!
//! Unequal spheres (the intruder of issue 15) change two inputs, not the machinery: the pair
//! layout ([`super::moments::tracer_pair`] and [`Measure::CollisionTracer`]: the tracer's slots
//! then have its own reduced temperature, and the normal components split into `g_z` and the
//! temperature-weighted centre of mass that is independent of it), and the collision map
//! ([`super::moments::pair_after`], whose parameters `A, eta, nu, lambda, rho` become the
//! unequal rule's `2 mu a01`, `2 mu eta01`, ... of PHYSICS.md). The basis, the partner average,
//! the bilinear integration, the table format and the orthonormalised solve are shared.
//!
//! Truncation: the sequence stops when the last order's change `d_n = D_n - D_(n-1)` is below
//! the tolerance (relative), or at [`MAX_ORDER`] (smooth spheres: [`MAX_ORDER_SMOOTH`]), and
//! says which. Only the steps from order 2 on are judged (the first correction of the
//! one-function value can be small by accident). The relative truncation estimate of the last
//! order ([`TruncationRule`]): where the steps shrink at least by half (`rho = |d_n/d_(n-1)|
//! <= 1/2`), `|d_n|` or the geometric tail `|d_n| rho/(1 - rho)`, whichever is larger; where they
//! shrink more slowly or not at all (a non-Maxwellian gas adds a slower, alternating part to the
//! steps), the larger of `|d_n|` and `|d_(n-1)|`.
//!
//! In the HCS the sequence converges only while the collisions dominate the rescaling drift:
//! on a polynomial of degree `d` the drift's symmetric part grows like `zeta d`, the collision
//! rate of hard spheres only like `sqrt(d)`, so at strong inelasticity (smooth spheres at
//! `eps = 0.3`: from order 5 on) the steps grow again. A sequence with two consecutive growing
//! steps is truncated where its step is smallest: the value is the middle of the band spanned by
//! the orders just before and after that step, the truncation estimate its half-width.

use std::sync::{Mutex, OnceLock};

use rayon::prelude::*;

use super::basis::{self, TrialFunction};
use super::moments::{
    KappaPoly, N_WEIGHTS, PointParams, cumulant_functions, pair_after, single_averages,
    single_weights, tracer_pair,
};
use super::poly::{
    Measure, PAR_ETA, PAR_LAMBDA, PAR_NU, PAR_RHO, PARTNER_SLOTS, ParamPoly, Poly, SLOT_C, SLOT_W1,
    V3, integrate_bilinear,
};
use super::sonine::{Lin, PointRates, energy_rates, lin_eval, lin_mul};
use super::{Coefficients, TheoryError, TheoryMode, closed};

/// Highest order of the rough-sphere basis (27 functions at order 3).
pub const MAX_ORDER: usize = 3;
/// Highest order of the smooth-sphere basis (`c c^(2i)`, one function per order).
pub const MAX_ORDER_SMOOTH: usize = 8;
/// Default relative change of `D` at which the sequence is taken as converged.
pub const TOLERANCE: f64 = 1e-5;

/// The polynomials of one trial function, in the layout of [`Measure::CollisionTracer`].
struct Function {
    /// `psi(1)` and `psi(1) phi_k(1)` (k = 1..4): the test side, the tracer's own weights.
    tested: Vec<V3>,
    /// The partner's average of `psi(1') - psi(1)`, plain and times `phi_k(2)` (k = 1..4),
    /// symbolic in the collision parameters: a polynomial of the tracer's slots only.
    kicked: Vec<V3>,
    /// `psi(c, w)` in the single-particle slots.
    single: V3,
    /// `lap_c psi` in the single-particle slots.
    laplace: V3,
}

/// Keeps only the terms free of the spin couplings `eta, nu, lambda, rho` (smooth spheres).
fn without_spin_coupling(v: &V3) -> V3 {
    V3(std::array::from_fn(|i| {
        v.0[i].restricted_to_zero(&[PAR_ETA, PAR_NU, PAR_LAMBDA, PAR_RHO])
    }))
}

impl Function {
    fn new(f: &TrialFunction, smooth: bool) -> Self {
        Self::of_field(|c, w| f.eval(c, w), smooth)
    }

    /// The polynomials of any vector field `field(c, w)` (trial functions, or the fields of the
    /// wrong parity that the tests check couple to nothing).
    fn of_field(field: impl Fn(&V3, &V3) -> V3, smooth: bool) -> Self {
        let before = tracer_pair();
        let mut after = pair_after(&before);
        if smooth {
            after.c1 = without_spin_coupling(&after.c1);
            after.w1 = without_spin_coupling(&after.w1);
        }
        let own = cumulant_functions(&before.c1, &before.w1);
        let partner = cumulant_functions(&before.c2, &before.w2);
        let psi = field(&before.c1, &before.w1);
        let delta = field(&after.c1, &after.w1).sub(&psi);
        // smooth spheres: the spin cumulants average to zero against spin-free functions
        let n_weights = if smooth { 2 } else { N_WEIGHTS };
        let average = |v: &V3| {
            V3(std::array::from_fn(|i| {
                v.0[i].average_over(&PARTNER_SLOTS, 0.5)
            }))
        };
        let mut tested = vec![psi.clone()];
        let mut kicked = vec![average(&delta)];
        for k in 1..n_weights {
            tested.push(psi.times(&own[k - 1]));
            kicked.push(average(&delta.times(&partner[k - 1])));
        }
        let single = field(&V3::slots(SLOT_C), &V3::slots(SLOT_W1));
        let laplace = V3(std::array::from_fn(|k| {
            (0..3).fold(Poly::zero(), |acc, i| {
                &acc + &single.0[k].derivative(SLOT_C + i).derivative(SLOT_C + i)
            })
        }));
        Function {
            tested,
            kicked,
            single,
            laplace,
        }
    }
}

/// The parameter-free parts of one matrix element.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Element {
    /// `<psi_a . L_coll psi_b>` per weight, symbolic in the collision parameters.
    pub(super) collision: Vec<ParamPoly>,
    /// `<psi_a . psi_b>` per weight.
    pub(super) gram: Lin,
    /// `<psi_a . lap_c psi_b>` per weight.
    pub(super) laplace: Lin,
}

fn to_lin(v: &[f64]) -> Lin {
    std::array::from_fn(|k| v[k])
}

fn parts(v: &V3) -> [&Poly; 3] {
    [&v.0[0], &v.0[1], &v.0[2]]
}

fn sum(p: ParamPoly, q: ParamPoly) -> ParamPoly {
    let mut terms = p.terms;
    terms.extend(q.terms);
    terms.sort_by_key(|t| t.0);
    let mut out: Vec<([u8; super::poly::N_PAR], f64)> = Vec::with_capacity(terms.len());
    for (e, c) in terms {
        match out.last_mut() {
            Some(last) if last.0 == e => last.1 += c,
            _ => out.push((e, c)),
        }
    }
    ParamPoly { terms: out }
}

impl Element {
    fn new(a: &Function, b: &Function) -> Self {
        let sw = single_weights();
        let bilinear =
            |x: &V3, y: &V3| integrate_bilinear(&parts(x), &parts(y), Measure::CollisionTracer);
        // linearised pair weight 1 + X_k (phi_k(1) + phi_k(2)): the tracer's part on the test
        // side, the partner's inside the partner average
        let mut collision = vec![bilinear(&a.tested[0], &b.kicked[0])];
        for k in 1..N_WEIGHTS {
            collision.push(match (a.tested.get(k), b.kicked.get(k)) {
                (Some(t), Some(kk)) => sum(bilinear(t, &b.kicked[0]), bilinear(&a.tested[0], kk)),
                _ => ParamPoly::default(),
            });
        }
        let single = |x: &V3, y: &V3| to_lin(&single_averages(&x.dot(y), &sw));
        Element {
            collision,
            gram: single(&a.single, &b.single),
            laplace: single(&a.single, &b.laplace),
        }
    }
}

/// The basis of one kind of sphere (smooth or rough) and every element built so far.
pub(super) struct Tables {
    smooth: bool,
    basis: Vec<TrialFunction>,
    functions: Vec<OnceLock<Function>>,
    elements: Vec<OnceLock<Element>>,
    rhs: Vec<OnceLock<Lin>>,
    /// Serialises the builds of new orders (two threads asking for the same order build it once).
    building: Mutex<()>,
}

impl Tables {
    fn new(smooth: bool, embedded: bool) -> Self {
        let basis = basis::up_to(if smooth { MAX_ORDER_SMOOTH } else { MAX_ORDER }, smooth);
        let n = basis.len();
        let t = Tables {
            smooth,
            basis,
            functions: (0..n).map(|_| OnceLock::new()).collect(),
            elements: (0..n * n).map(|_| OnceLock::new()).collect(),
            rhs: (0..n).map(|_| OnceLock::new()).collect(),
            building: Mutex::new(()),
        };
        if embedded {
            // The elements of every order are compiled in: building the highest orders takes
            // seconds. A table that does not match this basis is ignored (and a test fails).
            if let Ok(pre) =
                super::tracer_tables::decode(super::tracer_tables::embedded(smooth), &t.basis)
            {
                for (a, r) in pre.rhs.into_iter().enumerate() {
                    let _ = t.rhs[a].set(r);
                }
                let m = pre.size;
                for (idx, e) in pre.elements.into_iter().enumerate() {
                    let _ = t.elements[(idx / m) * n + idx % m].set(e);
                }
            }
        }
        t
    }

    /// The basis and, computed now where missing, the elements and right-hand sides of its
    /// first `size` functions (for writing the compiled-in table).
    #[cfg(test)]
    pub(super) fn computed(
        smooth: bool,
        size: usize,
    ) -> (Vec<TrialFunction>, Vec<Lin>, Vec<Element>) {
        let t = Tables::new(smooth, false);
        t.ensure(size);
        let rhs = (0..size).map(|a| *t.rhs(a)).collect();
        let el = (0..size)
            .flat_map(|a| (0..size).map(move |b| (a, b)))
            .map(|(a, b)| t.element(a, b).clone())
            .collect();
        (t.basis[..size].to_vec(), rhs, el)
    }

    /// Builds the elements afresh (ignoring the compiled-in table), for the table's tests.
    #[cfg(test)]
    pub(super) fn fresh_element(smooth: bool, a: usize, b: usize) -> (Element, Lin) {
        let basis = basis::up_to(if smooth { MAX_ORDER_SMOOTH } else { MAX_ORDER }, smooth);
        let fa = Function::new(&basis[a], smooth);
        let fb = Function::new(&basis[b], smooth);
        let c = V3::slots(SLOT_C);
        let rhs = to_lin(&single_averages(&fa.single.dot(&c), &single_weights()));
        (Element::new(&fa, &fb), rhs)
    }

    fn function(&self, i: usize) -> &Function {
        self.functions[i].get_or_init(|| Function::new(&self.basis[i], self.smooth))
    }

    fn element(&self, a: usize, b: usize) -> &Element {
        let n = self.basis.len();
        self.elements[a * n + b].get_or_init(|| Element::new(self.function(a), self.function(b)))
    }

    fn rhs(&self, a: usize) -> &Lin {
        self.rhs[a].get_or_init(|| {
            let c = V3::slots(SLOT_C);
            to_lin(&single_averages(
                &self.function(a).single.dot(&c),
                &single_weights(),
            ))
        })
    }

    /// Builds every element of the first `size` functions (in parallel, once).
    fn ensure(&self, size: usize) {
        let n = self.basis.len();
        if (0..size).all(|a| (0..size).all(|b| self.elements[a * n + b].get().is_some())) {
            return;
        }
        let _guard = self.building.lock().unwrap_or_else(|e| e.into_inner());
        let pairs: Vec<(usize, usize)> = (0..size)
            .flat_map(|a| (0..size).map(move |b| (a, b)))
            .filter(|&(a, b)| self.elements[a * n + b].get().is_none())
            .collect();
        let needed: Vec<usize> = {
            let mut v: Vec<usize> = pairs.iter().flat_map(|&(a, b)| [a, b]).collect();
            v.sort_unstable();
            v.dedup();
            v
        };
        needed.into_par_iter().for_each(|i| {
            self.function(i);
        });
        pairs.into_par_iter().for_each(|(a, b)| {
            self.element(a, b);
        });
    }
}

pub(super) fn tables(smooth: bool) -> &'static Tables {
    static SMOOTH: OnceLock<Tables> = OnceLock::new();
    static ROUGH: OnceLock<Tables> = OnceLock::new();
    if smooth {
        SMOOTH.get_or_init(|| Tables::new(true, true))
    } else {
        ROUGH.get_or_init(|| Tables::new(false, true))
    }
}

/// The converged Galerkin `D/D_E` and how it got there.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Converged {
    /// `D/D_E` at orders `0, 1, ..` (order 0 is the one-function value, eq. `eq:D_rough`'s
    /// structure; order 1 the five-function basis).
    pub by_order: Vec<f64>,
    /// Basis size at each order.
    pub basis_sizes: Vec<usize>,
    /// The value taken: the last order's, or, where the steps stop shrinking, the middle of
    /// the band of the orders around the smallest step (optimal truncation).
    pub value: f64,
    /// The order of `value`: the last one computed, or for a band the order of its smallest
    /// step (the band spans the orders before and after it).
    pub order: usize,
    /// How the truncation estimate was made.
    pub rule: TruncationRule,
    /// Whether every order changed `D` less than the one before.
    pub contracting: bool,
    /// Relative truncation estimate of `value` (module docs).
    pub truncation: f64,
    /// Whether the last order changed `D` by less than the tolerance (otherwise the cap stopped it).
    pub converged: bool,
    /// The tolerance asked for.
    pub tolerance: f64,
}

/// How a truncation estimate was made (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum TruncationRule {
    /// Steps shrinking at least by half: the last step and its geometric tail.
    Geometric,
    /// Steps shrinking slowly or not at all: the larger of the last two steps.
    LastSteps,
    /// Steps that grow again (the sequence diverges): the band of orders around the smallest.
    Band,
}

/// The Galerkin system of one point (the gas fixed), in the full basis built so far.
struct System {
    matrix: Vec<f64>,
    rhs: Vec<f64>,
    gram: Vec<f64>,
    n: usize,
}

fn system(
    t: &Tables,
    size: usize,
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    gas: &Coefficients,
) -> System {
    let at = PointParams::new(eps, beta, q);
    let smooth = at.eta == 0.0;
    let r = if smooth { 1.0 } else { gas.r };
    let kappa = (r / q).sqrt();
    let x: Lin = [1.0, gas.a20, gas.a02, gas.a11, 1.5 * gas.bbar];
    let (jc2, jw2) = energy_rates(&PointRates::new(eps, beta, q), r);
    let mut matrix = vec![0.0; size * size];
    let mut gram = vec![0.0; size * size];
    for a in 0..size {
        for b in 0..size {
            let e = t.element(a, b);
            let coll: Lin =
                std::array::from_fn(|k| KappaPoly::collapse(&e.collision[k], &at).eval(kappa));
            let extra = match mode {
                TheoryMode::Hcs => {
                    // (zeta~ d_c + zeta~_R d_w)/2, zeta~ = -(2/3) J[c^2], zeta~_R = -(2/3) J[w^2]
                    let (dc, dw) = t.basis[b].degrees();
                    let (dc, dw) = (f64::from(dc), f64::from(dw));
                    let drift: Lin = std::array::from_fn(|k| -(dc * jc2[k] + dw * jw2[k]) / 3.0);
                    lin_mul(&drift, &e.gram)
                }
                TheoryMode::Thermostat => lin_mul(&jc2.map(|v| -v / 6.0), &e.laplace),
            };
            matrix[a * size + b] = -lin_eval(&coll, &x) - lin_eval(&extra, &x);
            gram[a * size + b] = e.gram[0];
        }
    }
    let rhs = (0..size).map(|a| lin_eval(t.rhs(a), &x)).collect();
    System {
        matrix,
        rhs,
        gram,
        n: size,
    }
}

impl System {
    /// `D/D_E` with the first `m` basis functions, solved in the basis orthonormalised by the
    /// Maxwellian Gram matrix.
    fn d_over_de(&self, m: usize) -> Result<f64, TheoryError> {
        let q = orthonormal_quadratic_form(
            &self.matrix,
            &self.gram,
            &self.rhs,
            self.n,
            m,
            "Galerkin system",
        )?;
        let d = 8.0 * (2.0 * std::f64::consts::PI).sqrt() / 9.0 * q;
        if d.is_finite() && d > 0.0 {
            Ok(d)
        } else {
            Err(TheoryError::Singular {
                what: format!("Galerkin D/D_E = {d} with {m} basis functions"),
            })
        }
    }
}

/// `rhs . M^-1 rhs` with the first `m` of the `n` basis functions (`matrix`, `gram`: `n x n`,
/// row-major), solved in the basis orthonormalised by the Maxwellian Gram matrix: Cholesky
/// `G = L L^T` of the leading block, then `T = L^-1` applied to `M` on both sides and to `rhs`
/// (the self-diffusion solve and the intruder's share it; `what` names the system in errors).
pub(super) fn orthonormal_quadratic_form(
    matrix: &[f64],
    gram: &[f64],
    rhs: &[f64],
    n: usize,
    m: usize,
    what: &str,
) -> Result<f64, TheoryError> {
    let what = || format!("{what} with {m} basis functions");
    let mut l = vec![0.0; m * m];
    for i in 0..m {
        for j in 0..=i {
            let s = gram[i * n + j] - (0..j).map(|k| l[i * m + k] * l[j * m + k]).sum::<f64>();
            if i == j {
                // NaN fails too
                if s.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
                    return Err(TheoryError::Singular {
                        what: format!("{}: Gram matrix not positive", what()),
                    });
                }
                l[i * m + i] = s.sqrt();
            } else {
                l[i * m + j] = s / l[j * m + j];
            }
        }
    }
    // T = L^-1 applied to the columns of a vector / matrix by forward substitution
    let forward = |v: &mut [f64], stride: usize| {
        for i in 0..m {
            let s: f64 = (0..i).map(|k| l[i * m + k] * v[k * stride]).sum();
            v[i * stride] = (v[i * stride] - s) / l[i * m + i];
        }
    };
    let mut a: Vec<f64> = (0..m)
        .flat_map(|i| matrix[i * n..i * n + m].to_vec())
        .collect();
    for col in 0..m {
        forward(&mut a[col..], m); // T M (column by column)
    }
    for row in 0..m {
        forward(&mut a[row * m..], 1); // (T M) T^T (row by row)
    }
    let mut b = rhs[..m].to_vec();
    forward(&mut b, 1);
    let x = super::linalg::solve(a, b.clone(), &what())?;
    Ok(x.iter().zip(&b).map(|(p, q)| p * q).sum())
}

/// Checks the inputs: the collision parameters, finite coefficients, and `r > 0` for rough spheres
/// (for smooth spheres `gas.r` is ignored).
fn validate(eps: f64, beta: f64, q: f64, gas: &Coefficients) -> Result<(), TheoryError> {
    closed::validate(eps, beta, q)?;
    closed::validate_coefficients(gas)?;
    if beta != -1.0 && gas.r <= 0.0 {
        return Err(TheoryError::InvalidInput {
            name: "r",
            value: gas.r,
            allowed: "(0, inf)",
        });
    }
    Ok(())
}

/// `D/D_E` at every order up to `order` (capped at the basis's highest order), no stopping rule.
pub fn d_over_de_by_order(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    gas: &Coefficients,
    order: usize,
) -> Result<Vec<f64>, TheoryError> {
    validate(eps, beta, q, gas)?;
    let smooth = PointParams::new(eps, beta, q).eta == 0.0;
    let t = tables(smooth);
    let top = order.min(if smooth { MAX_ORDER_SMOOTH } else { MAX_ORDER });
    let sizes = basis::sizes(top, smooth);
    t.ensure(sizes[top]);
    let s = system(t, sizes[top], mode, eps, beta, q, gas);
    sizes.iter().map(|&m| s.d_over_de(m)).collect()
}

/// Size of the five-function basis (the rough basis up to order 1).
pub const FIVE_FUNCTION_BASIS: usize = 5;

/// Names of the five-function basis, in its order: `c, c x w, w (c.w), c w^2, c c^2`.
pub fn five_function_basis_names() -> Vec<String> {
    basis_names(1, false)
}

/// `D/D_E` with the first `1..=5` functions of the five-function basis (the rough basis's order
/// 1), for a gas with temperature ratio `gas.r` and cumulants `gas.a20, a02, a11, bbar` (zeros:
/// the Maxwellian gas): entry `m - 1` is the basis size `m`. For smooth spheres (`beta = -1`,
/// `gas.r` ignored) the rough elements are taken at the smooth collision parameters, so that
/// the spin functions stay in the basis (they decouple: sizes 1 to 4 give the one-function
/// value, size 5 the smooth order 1).
pub fn d_over_de_by_basis(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    gas: &Coefficients,
) -> Result<Vec<f64>, TheoryError> {
    validate(eps, beta, q, gas)?;
    let t = tables(false);
    t.ensure(FIVE_FUNCTION_BASIS);
    let s = system(t, FIVE_FUNCTION_BASIS, mode, eps, beta, q, gas);
    (1..=FIVE_FUNCTION_BASIS).map(|m| s.d_over_de(m)).collect()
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

/// `D/D_E` grown order by order until the last order changes it by less than `tolerance`
/// (relative), or to the cap.
pub fn d_over_de(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    gas: &Coefficients,
    tolerance: f64,
) -> Result<Converged, TheoryError> {
    validate(eps, beta, q, gas)?;
    let smooth = PointParams::new(eps, beta, q).eta == 0.0;
    let t = tables(smooth);
    let cap = if smooth { MAX_ORDER_SMOOTH } else { MAX_ORDER };
    let all_sizes = basis::sizes(cap, smooth);
    t.ensure(all_sizes[cap]);
    let s = system(t, all_sizes[cap], mode, eps, beta, q, gas);
    let mut by_order: Vec<f64> = Vec::new();
    let mut converged = false;
    for (order, &m) in all_sizes.iter().enumerate() {
        let d = s.d_over_de(m)?;
        by_order.push(d);
        // orders 0 and 1 can agree by accident, so the test starts at order 2
        if order >= 2 && ((d - by_order[order - 1]) / d).abs() < tolerance {
            converged = true;
            break;
        }
    }
    Ok(truncated(by_order, all_sizes, converged, tolerance))
}

/// The value and truncation estimate of a computed sequence (module docs). Only the steps from
/// order 2 on decide: the step from order 0 to 1 can be small by accident (it is the first
/// correction of a one-function value).
fn truncated(by_order: Vec<f64>, sizes: Vec<usize>, converged: bool, tolerance: f64) -> Converged {
    let n = by_order.len();
    let step = |k: usize| (by_order[k] - by_order[k - 1]).abs();
    let contracting = (3..n).all(|k| step(k) < step(k - 1));
    // diverging: two consecutive steps that grow (the HCS drift outgrowing the collisions)
    let diverging =
        !converged && (4..n).any(|k| step(k) > step(k - 1) && step(k - 1) > step(k - 2));
    let (order, value, truncation, rule) = if diverging {
        // optimal truncation: the band of the orders around the smallest step
        let at = (2..n)
            .min_by(|&a, &b| step(a).total_cmp(&step(b)))
            .unwrap_or(n - 1);
        let band = &by_order[at - 1..(at + 2).min(n)];
        let lo = band.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = band.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        let value = 0.5 * (lo + hi);
        (at, value, 0.5 * (hi - lo) / value, TruncationRule::Band)
    } else {
        let (last, before) = (step(n - 1), step(n - 2));
        let rho = last / before;
        let value = by_order[n - 1];
        if rho <= 0.5 {
            // a geometric tail: what is left after the last step
            let tail = last * rho / (1.0 - rho);
            (
                n - 1,
                value,
                last.max(tail) / value,
                TruncationRule::Geometric,
            )
        } else {
            // steps that shrink slowly or not at all: the last two bound what is left
            (
                n - 1,
                value,
                last.max(before) / value,
                TruncationRule::LastSteps,
            )
        }
    };
    Converged {
        basis_sizes: sizes[..n].to_vec(),
        value,
        order,
        truncation,
        rule,
        converged,
        contracting,
        tolerance,
        by_order,
    }
}

/// Names of the basis functions of the rough (or smooth) basis up to `order`.
pub fn basis_names(order: usize, smooth: bool) -> Vec<String> {
    basis::up_to(order, smooth)
        .iter()
        .map(|f| f.name())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Order 1 is the five-function basis: `d_over_de_by_basis` at size 5 is the order-1 value
    /// and at size 1 the order-0 value, to rounding, for the Maxwellian and the Sonine-theory
    /// gas. For smooth spheres this compares two independent tables: the rough elements at the
    /// smooth collision parameters (the spin functions decouple) against the smooth basis
    /// `{c, c c^2}` (with the Sonine gas's `a2`: the second Sonine approximation of smooth
    /// inelastic spheres). (When the separate
    /// five-function module was retired, its values over 790 basis sizes, points and gases
    /// agreed with these to 1.8e-15 relative.)
    #[test]
    fn order_one_is_the_five_function_basis() {
        let mut checked = 0;
        for &(mode, eps, beta) in &[
            (TheoryMode::Hcs, 0.9, 0.9),
            (TheoryMode::Hcs, 0.5, 0.0),
            (TheoryMode::Thermostat, 0.7, -0.5),
            (TheoryMode::Hcs, 0.8, -1.0),
            (TheoryMode::Thermostat, 0.4, -1.0),
        ] {
            // (the Sonine theory has no solution at some points)
            let sonine = crate::sonine::solve(mode, eps, beta, 0.4, true)
                .map(|s| s.coefficients())
                .ok();
            let gases = [Some(maxwell_gas(mode, eps, beta, 0.4).unwrap()), sonine];
            for gas in gases.into_iter().flatten() {
                checked += 1;
                let five = d_over_de_by_basis(mode, eps, beta, 0.4, &gas).unwrap();
                let new = d_over_de_by_order(mode, eps, beta, 0.4, &gas, 1).unwrap();
                assert!(
                    (new[1] - five[4]).abs() < 1e-12 * five[4],
                    "{mode:?} {eps} {beta} {gas:?}: {new:?} {five:?}"
                );
                assert!((new[0] - five[0]).abs() < 1e-12 * five[0]);
                if beta == -1.0 {
                    for v in &five[1..4] {
                        assert!((v - five[0]).abs() < 1e-12 * five[0], "{five:?}");
                    }
                }
            }
        }
        assert!(checked >= 8, "{checked}");
    }

    /// Elastic smooth spheres. Order 1 is Chapman & Cowling's second approximation to the
    /// self-diffusion of hard spheres, exactly `59/58` of the first; the converged value agrees
    /// with the higher Chapman–Enskog approximations' limit `1.01896` for rigid spheres to five
    /// significant digits. Source caveat: that number is quoted from memory of the
    /// arbitrary-order Sonine solutions (Tompson, Tipton & Loyalka, Eur. J. Mech. B/Fluids 28,
    /// 695 (2009)); no stored copy reachable here prints it (searched again for it and for
    /// Mason 1957, Lindenfeld & Shizgal, Chapman & Cowling's third approximation and Ferziger &
    /// Kaper: validation/README.md section 9 lists the searches). The sequence's own
    /// convergence (the tail below 1e-5) and its exact second approximation are what is checked
    /// independently of it.
    #[test]
    fn elastic_smooth_spheres_reach_the_chapman_enskog_value() {
        let gas = Coefficients::default();
        let c = d_over_de(TheoryMode::Hcs, 1.0, -1.0, 0.4, &gas, TOLERANCE).unwrap();
        assert!(
            (c.by_order[1] - 59.0 / 58.0).abs() < 1e-13,
            "{:?}",
            c.by_order
        );
        assert!(c.converged, "{c:?}");
        assert!((c.value - 1.01896).abs() < 2e-5, "{c:?}"); // five significant digits
        assert!(c.truncation < 2e-5, "{c:?}");
    }

    /// The sequence is Cauchy: every order changes `D` less than the one before, and smooth
    /// spheres get below the tolerance before the cap (points where collisions dominate the
    /// HCS drift; the strongly inelastic case is the next test).
    #[test]
    fn the_sequence_is_cauchy() {
        for &(mode, eps, beta) in &[
            (TheoryMode::Hcs, 1.0, 1.0),
            (TheoryMode::Hcs, 0.9, 0.9),
            (TheoryMode::Hcs, 0.9, 0.0),
            (TheoryMode::Thermostat, 0.7, 0.5),
            (TheoryMode::Thermostat, 0.3, -1.0),
            (TheoryMode::Hcs, 0.9, -1.0),
        ] {
            let gas = maxwell_gas(mode, eps, beta, 0.4).unwrap();
            let v = d_over_de_by_order(mode, eps, beta, 0.4, &gas, 8).unwrap();
            let steps: Vec<f64> = v.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
            for w in steps.windows(2) {
                assert!(w[1] < w[0], "{mode:?} {eps} {beta}: {v:?}");
            }
            if beta == -1.0 {
                let c = d_over_de(mode, eps, beta, 0.4, &gas, TOLERANCE).unwrap();
                assert!(
                    c.converged && c.by_order.len() <= MAX_ORDER_SMOOTH + 1,
                    "{c:?}"
                );
            }
        }
    }

    /// Smooth spheres at `eps = 0.3` in the HCS: the steps shrink to order 4 and grow after it
    /// (module docs). The result says so, takes the band of orders 3 to 5, and states its
    /// half-width (0.7 %) as the truncation, not the tolerance.
    #[test]
    fn a_sequence_that_stops_contracting_is_reported_as_such() {
        let c = d_over_de(
            TheoryMode::Hcs,
            0.3,
            -1.0,
            0.4,
            &Coefficients::default(),
            TOLERANCE,
        )
        .unwrap();
        assert!(!c.converged && !c.contracting, "{c:?}");
        assert_eq!(c.rule, TruncationRule::Band, "{c:?}");
        assert_eq!(c.order, 4, "{c:?}");
        let band = &c.by_order[3..6];
        for v in band {
            assert!(
                (v - c.value).abs() <= c.truncation * c.value * (1.0 + 1e-12),
                "{c:?}"
            );
        }
        assert!(c.truncation > 1e-3 && c.truncation < 0.05, "{c:?}");
    }

    /// A non-Maxwellian gas whose steps shrink slowly (the Sonine-theory gas at eps = 0.1,
    /// beta = 0.9: 1.39047, 1.39236, 1.39691, 1.39426). A small first correction (order 0 to 1)
    /// decides nothing; the value is the last order and the truncation the larger of the last
    /// two steps, not a band that would discard order 3 (a review finding: the band took the
    /// middle of orders 0 and 2).
    #[test]
    fn slowly_shrinking_steps_keep_the_last_order() {
        let gas = crate::sonine::solve(TheoryMode::Hcs, 0.1, 0.9, 0.4, true)
            .unwrap()
            .coefficients();
        let c = d_over_de(TheoryMode::Hcs, 0.1, 0.9, 0.4, &gas, TOLERANCE).unwrap();
        let n = c.by_order.len();
        assert_eq!(n, 4, "{c:?}");
        assert_eq!(c.value, c.by_order[3], "{c:?}");
        assert_eq!(c.rule, TruncationRule::LastSteps, "{c:?}");
        let d2 = (c.by_order[2] - c.by_order[1]).abs();
        let d3 = (c.by_order[3] - c.by_order[2]).abs();
        assert!(
            c.truncation * c.value >= d2.max(d3) * (1.0 - 1e-12),
            "{c:?}"
        );
        // the same rule where two steps are nearly equal (rho ~ 1, which made the geometric tail
        // blow up): the Sonine-theory gas at the paper's point
        let gas = crate::sonine::solve(TheoryMode::Hcs, 0.9, 0.9, 0.4, true)
            .unwrap()
            .coefficients();
        let c = d_over_de(TheoryMode::Hcs, 0.9, 0.9, 0.4, &gas, TOLERANCE).unwrap();
        assert_eq!(c.value, c.by_order[3], "{c:?}");
        assert!(c.truncation < 1e-3, "{c:?}");
    }

    /// The value stopped at a tolerance lies within its stated truncation estimate of the
    /// highest order available (rough: stopped at order 2, compared with order 3; smooth:
    /// stopped at 1e-5, compared with order 8).
    #[test]
    fn the_truncation_estimate_covers_the_next_orders() {
        let mut checked = 0;
        for &(mode, eps, beta, tol) in &[
            (TheoryMode::Hcs, 1.0, 1.0, 1e-3),
            (TheoryMode::Hcs, 0.9, 0.9, 1e-3),
            (TheoryMode::Hcs, 0.7, 0.9, 1e-3),
            (TheoryMode::Thermostat, 0.8, 0.0, 1e-3),
            (TheoryMode::Hcs, 1.0, -1.0, TOLERANCE),
            (TheoryMode::Hcs, 0.5, -1.0, TOLERANCE),
        ] {
            let gas = maxwell_gas(mode, eps, beta, 0.4).unwrap();
            let c = d_over_de(mode, eps, beta, 0.4, &gas, tol).unwrap();
            let all = d_over_de_by_order(mode, eps, beta, 0.4, &gas, 8).unwrap();
            let reach = if c.rule == TruncationRule::Band { 2 } else { 1 };
            if c.order + reach >= all.len() {
                continue; // the cap, or a band that holds it: nothing higher to compare with
            }
            let best = *all.last().unwrap();
            assert!(
                ((c.value - best) / best).abs() <= c.truncation,
                "{mode:?} {eps} {beta}: {c:?} against {best}"
            );
            checked += 1;
        }
        assert!(checked >= 4, "only {checked} points stopped before the cap");
    }

    /// Fields of the wrong parity (axial vectors: `w`, `c (c.w)`, `(c x w)(c.w)`, `w c^2`)
    /// couple to no trial function: every collision element, Gram element and
    /// right-hand side vanishes identically in the collision parameters.
    #[test]
    fn wrong_parity_couples_to_nothing() {
        let wrong: [fn(&V3, &V3) -> V3; 4] = [
            |_, w| w.clone(),
            |c, w| c.times(&c.dot(w)),
            |c, w| c.cross(w).times(&c.dot(w)),
            |c, w| w.times(&c.norm2()),
        ];
        let basis = basis::up_to(2, false);
        for field in wrong {
            let bad = Function::of_field(field, false);
            let c = V3::slots(SLOT_C);
            let rhs = single_averages(&bad.single.dot(&c), &single_weights());
            assert!(rhs.iter().all(|v| v.abs() < 1e-14), "{rhs:?}");
            for f in &basis {
                let good = Function::new(f, false);
                for e in [Element::new(&bad, &good), Element::new(&good, &bad)] {
                    let scale = 1.0;
                    for p in &e.collision {
                        assert!(
                            p.terms.iter().all(|t| t.1.abs() < 1e-12 * scale),
                            "{}: {p:?}",
                            f.name()
                        );
                    }
                    assert!(e.gram.iter().all(|v| v.abs() < 1e-13), "{}", f.name());
                    assert!(e.laplace.iter().all(|v| v.abs() < 1e-13), "{}", f.name());
                }
            }
        }
    }
}
