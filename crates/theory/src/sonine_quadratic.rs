//! Sonine theory of the HCS scaling state and of the white-noise steady state that keeps the products of cumulants (the full pair weight `f1 f2`, balances to full order), solved by Newton's method.
//!
//! Same truncated distribution, units and balances as [`super::sonine`] (read its module doc):
//! `f = M (1 + sum_k X_k phi_k)`, `X = (a20, a02, a11, b)`, `b` the coefficient of
//! `(c.w)^2 - c^2 w^2/3` (`bbar = 2b/3`), time in units of `1/nu0`. What differs:
//!
//! * The pair weight is the exact product
//!   `f1 f2 = M1 M2 (1 + sum_k X_k phi_k(1)) (1 + sum_l X_l phi_l(2))`: beside the linear weights
//!   `phi_k(1) + phi_k(2)` it has the cross weights `phi_k(1) phi_l(2)`. Only their symmetric
//!   part enters (the coefficient `X_k X_l` is symmetric), so ten weights are tabulated:
//!   `phi_k(1) phi_k(2)` (coefficient `X_k^2`) and `phi_k(1) phi_l(2) + phi_l(1) phi_k(2)`,
//!   `k < l` (coefficient `X_k X_l`). The two orders `phi_k(1) phi_l(2)` and `phi_l(1) phi_k(2)`
//!   do not give the same rate of a moment of particle 1 separately; their sum is all that is
//!   needed. Every rate `J[Psi]` is then a quadratic form in `X`.
//! * The single-particle moments `<Psi>` and `<lap_c Psi>` are exactly linear in `X`, so the
//!   balances (`J[Psi] + rescaling * <Psi>` in the HCS, `J[Psi] - (J[c^2]/6) <lap_c Psi>` under
//!   white noise) are cubic polynomials in `X`. By default ([`Order::Full`]) every term is kept:
//!   the nonlinear solution of the same truncated distribution. [`Order::Second`] drops the
//!   cubic terms (the "`a2^2` kept" convention), [`Order::Linear`] everything beyond linear.
//! * Unknowns `(ln r, a20, a02, a11, b)` (only `a20` for smooth spheres, no `b` without
//!   `with_b`), equations: the `r` balance and the fourth-moment balances; Newton's method with
//!   the exact Jacobian, started from the linearised solution of [`super::sonine::solve`].

use std::sync::OnceLock;

use super::moments::{
    KappaPoly, N_CUM, N_WEIGHTS, PointParams, collision_integrals, cumulant_functions, pair_after,
    pair_before, pair_weights, single_averages, single_weights,
};
use super::poly::{Measure, ParamPoly, Poly, SLOT_C, SLOT_W1, V3, integrate_bilinear};
use super::sonine::{self, Lin, MAX_CUMULANT, MOMENTS, Moment, SonineSolution, SpinPart};
use super::{TheoryError, TheoryMode, closed, linalg};

/// Number of symmetrised cross weights `phi_k(1) phi_l(2)`, `k <= l`.
const N_QUAD: usize = N_CUM * (N_CUM + 1) / 2;

/// The pairs `(k, l)`, `k <= l` (cumulant indices 0..4), of the cross weights, in table order.
const PAIRS: [(usize, usize); N_QUAD] = {
    let mut p = [(0, 0); N_QUAD];
    let mut n = 0;
    let mut k = 0;
    while k < N_CUM {
        let mut l = k;
        while l < N_CUM {
            p[n] = (k, l);
            n += 1;
            l += 1;
        }
        k += 1;
    }
    p
};

/// Which terms the balances keep, in powers of the cumulants.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Order {
    /// Terms linear in `X` only: the linearised theory of [`super::sonine`].
    Linear = 1,
    /// Up to `X^2` (cubic terms of the balances dropped).
    Second = 2,
    /// Every term (the balances are cubic in `X`).
    Full = 3,
}

/// What the nonlinear system keeps: the cross weights of the pair distribution, and the order
/// of the balances in `X`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Options {
    /// Include the cross weights `phi_k(1) phi_l(2)` of `f1 f2` (false: linear pair weight).
    pub cross_weights: bool,
    pub order: Order,
}

impl Options {
    /// The full nonlinear theory: cross weights, every order.
    pub const FULL: Options = Options {
        cross_weights: true,
        order: Order::Full,
    };
}

/// A polynomial of degree <= 3 in the four cumulants, dense: index 0 the constant, then the
/// coefficients of `x_i` (4), `x_i x_j` (16) and `x_i x_j x_k` (64), multi-indices in base 4.
#[derive(Clone, Copy, Debug, PartialEq)]
struct XPoly([f64; X_LEN]);

const X_LEN: usize = 85;
/// First index of each degree.
const OFFSET: [usize; 5] = [0, 1, 5, 21, 85];

impl XPoly {
    const ZERO: XPoly = XPoly([0.0; X_LEN]);

    /// A linear form of [`super::sonine`] (`[const, a20, a02, a11, b]`).
    fn from_lin(l: &Lin) -> XPoly {
        let mut p = XPoly::ZERO;
        p.0[..N_WEIGHTS].copy_from_slice(l);
        p
    }

    fn combine(&self, a: f64, o: &XPoly, b: f64) -> XPoly {
        XPoly(std::array::from_fn(|i| a * self.0[i] + b * o.0[i]))
    }

    /// Product, keeping the terms of total degree `<= max_degree`.
    fn mul(&self, o: &XPoly, max_degree: usize) -> XPoly {
        let mut out = XPoly::ZERO;
        let max = max_degree.min(3);
        for da in 0..=max {
            for db in 0..=max - da {
                let d = da + db;
                let stride = 4usize.pow(db as u32);
                for ia in 0..OFFSET[da + 1] - OFFSET[da] {
                    let ca = self.0[OFFSET[da] + ia];
                    if ca == 0.0 {
                        continue;
                    }
                    for ib in 0..OFFSET[db + 1] - OFFSET[db] {
                        out.0[OFFSET[d] + ia * stride + ib] += ca * o.0[OFFSET[db] + ib];
                    }
                }
            }
        }
        out
    }

    /// Zeroes the terms of degree above `max_degree`.
    fn truncate(mut self, max_degree: usize) -> XPoly {
        self.0[OFFSET[(max_degree + 1).min(4)]..].fill(0.0);
        self
    }

    /// Value and gradient at `x`.
    fn eval_grad(&self, x: &[f64; N_CUM]) -> (f64, [f64; N_CUM]) {
        let c = &self.0;
        let mut v = c[0];
        let mut g = [0.0; N_CUM];
        for i in 0..N_CUM {
            v += c[1 + i] * x[i];
            g[i] += c[1 + i];
            for j in 0..N_CUM {
                let c2 = c[5 + 4 * i + j];
                v += c2 * x[i] * x[j];
                g[i] += c2 * x[j];
                g[j] += c2 * x[i];
                for k in 0..N_CUM {
                    let c3 = c[21 + 16 * i + 4 * j + k];
                    if c3 == 0.0 {
                        continue;
                    }
                    v += c3 * x[i] * x[j] * x[k];
                    g[i] += c3 * x[j] * x[k];
                    g[j] += c3 * x[i] * x[k];
                    g[k] += c3 * x[i] * x[j];
                }
            }
        }
        (v, g)
    }
}

/// Everything about one moment that does not depend on the parameters.
struct MomentTable {
    /// `J[Psi]` per linear weight (index 0 the Maxwellian).
    rate_lin: Vec<ParamPoly>,
    /// `J[Psi]` per symmetrised cross weight, in [`PAIRS`] order.
    rate_quad: Vec<ParamPoly>,
    mean: Lin,
    noise: Lin,
}

/// Builds the symbolic tables (no caching: [`tables`] caches; the timing test calls this).
fn build_tables() -> [MomentTable; 6] {
    let before = pair_before();
    let after = pair_after(&before);
    let pw = pair_weights(&before);
    let f1 = cumulant_functions(&before.c1, &before.w1);
    let f2 = cumulant_functions(&before.c2, &before.w2);
    let qw: Vec<Poly> = PAIRS
        .iter()
        .map(|&(k, l)| {
            if k == l {
                &f1[k] * &f2[k]
            } else {
                &(&f1[k] * &f2[l]) + &(&f1[l] * &f2[k])
            }
        })
        .collect();
    let sw = single_weights();
    let (c, w) = (V3::slots(SLOT_C), V3::slots(SLOT_W1));
    let to_lin = |v: Vec<f64>| -> Lin { std::array::from_fn(|k| v[k]) };
    MOMENTS.map(|m| {
        let delta = &m.psi(&after.c1, &after.w1) - &m.psi(&before.c1, &before.w1);
        let psi = m.psi(&c, &w);
        let lap = (0..3).fold(Poly::zero(), |acc, i| {
            &acc + &psi.derivative(SLOT_C + i).derivative(SLOT_C + i)
        });
        MomentTable {
            rate_lin: collision_integrals(&delta, &pw),
            // the cross weights have up to ~2000 terms: pair only terms of matching parity
            rate_quad: qw
                .iter()
                .map(|w| integrate_bilinear(&[w], &[&delta], Measure::Collision))
                .collect(),
            mean: to_lin(single_averages(&psi, &sw)),
            noise: to_lin(single_averages(&lap, &sw)),
        }
    })
}

/// The symbolic rates, built once per process.
fn tables() -> &'static [MomentTable; 6] {
    static TABLES: OnceLock<[MomentTable; 6]> = OnceLock::new();
    TABLES.get_or_init(build_tables)
}

/// The rates of one parameter point as Laurent polynomials in `kappa = sqrt(r/q)`.
struct PointRates {
    q: f64,
    smooth: bool,
    lin: [[KappaPoly; N_WEIGHTS]; 6],
    quad: [[KappaPoly; N_QUAD]; 6],
}

impl PointRates {
    fn new(eps: f64, beta: f64, q: f64) -> Self {
        let at = PointParams::new(eps, beta, q);
        let t = tables();
        PointRates {
            q,
            smooth: at.eta == 0.0,
            lin: std::array::from_fn(|m| {
                std::array::from_fn(|k| KappaPoly::collapse(&t[m].rate_lin[k], &at))
            }),
            quad: std::array::from_fn(|m| {
                std::array::from_fn(|k| KappaPoly::collapse(&t[m].rate_quad[k], &at))
            }),
        }
    }

    /// `J[Psi]` of every moment as quadratic forms in `X`, and their derivatives in `ln r`.
    fn rates_at(&self, r: f64, cross_weights: bool) -> ([XPoly; 6], [XPoly; 6]) {
        let kappa = if self.smooth {
            1.0
        } else {
            (r / self.q).sqrt()
        };
        // d/d ln r = (kappa / 2) d/d kappa; nothing depends on r for smooth spheres
        let du = if self.smooth { 0.0 } else { 0.5 * kappa };
        let mut val = [XPoly::ZERO; 6];
        let mut der = [XPoly::ZERO; 6];
        for m in 0..6 {
            for k in 0..N_WEIGHTS {
                let (v, d) = self.lin[m][k].eval_with_derivative(kappa);
                val[m].0[k] = v;
                der[m].0[k] = du * d;
            }
            if cross_weights {
                for (n, &(k, l)) in PAIRS.iter().enumerate() {
                    let (v, d) = self.quad[m][n].eval_with_derivative(kappa);
                    let idx = OFFSET[2] + 4 * k + l;
                    val[m].0[idx] = v;
                    der[m].0[idx] = du * d;
                }
            }
        }
        (val, der)
    }
}

/// The balance of moment `m` (zero in the steady state). Linear in the rates `j`, so the same
/// function gives its derivative in `ln r` from the derivatives of the rates.
fn moment_balance(mode: TheoryMode, m: Moment, j: &[XPoly; 6], order: Order) -> XPoly {
    let t = &tables()[m as usize];
    let d = order as usize;
    let (jc2, jw2) = (&j[Moment::C2 as usize], &j[Moment::W2 as usize]);
    let jm = j[m as usize].truncate(d);
    match mode {
        TheoryMode::Hcs => {
            let (dc, dw) = m.degrees();
            // (d_c zeta~ + d_w zeta~_R)/2 with zeta~ = -(2/3) J[c^2], zeta~_R = -(2/3) J[w^2]
            let rescale = jc2.combine(-dc / 3.0, jw2, -dw / 3.0);
            jm.combine(1.0, &rescale.mul(&XPoly::from_lin(&t.mean), d), 1.0)
        }
        TheoryMode::Thermostat => {
            let noise = jc2.combine(-1.0 / 6.0, &XPoly::ZERO, 0.0);
            jm.combine(1.0, &noise.mul(&XPoly::from_lin(&t.noise), d), 1.0)
        }
    }
}

/// The balance that fixes `r`: `J[c^2] - J[w^2]` (HCS) or `J[w^2]` (white noise).
fn r_balance(mode: TheoryMode, j: &[XPoly; 6], order: Order) -> XPoly {
    let (jc2, jw2) = (&j[Moment::C2 as usize], &j[Moment::W2 as usize]);
    match mode {
        TheoryMode::Hcs => jc2.combine(1.0, jw2, -1.0),
        TheoryMode::Thermostat => *jw2,
    }
    .truncate(order as usize)
}

/// Unknown cumulants (indices 0..4 into `X`: the linear theory's weight indices less one) and
/// the balances that determine them.
fn system(smooth: bool, with_b: bool) -> (Vec<usize>, &'static [Moment]) {
    let (weights, balances) = sonine::system(smooth, with_b);
    (weights.iter().map(|k| k - 1).collect(), balances)
}

/// The residuals (first the `r` balance unless smooth, then the moment balances) and the
/// Jacobian row by row in the unknowns `(ln r, X_unknowns)` (without `ln r` when smooth).
fn residual_and_jacobian(
    mode: TheoryMode,
    p: &PointRates,
    with_b: bool,
    opts: Options,
    r: f64,
    x: &[f64; N_CUM],
) -> (Vec<f64>, Vec<f64>) {
    let (unknowns, balances) = system(p.smooth, with_b);
    let (j, dj) = p.rates_at(r, opts.cross_weights);
    let mut rows: Vec<(XPoly, XPoly)> = Vec::with_capacity(5);
    if !p.smooth {
        rows.push((
            r_balance(mode, &j, opts.order),
            r_balance(mode, &dj, opts.order),
        ));
    }
    for &m in balances {
        rows.push((
            moment_balance(mode, m, &j, opts.order),
            moment_balance(mode, m, &dj, opts.order),
        ));
    }
    let mut f = Vec::with_capacity(rows.len());
    let mut jac = Vec::with_capacity(rows.len() * rows.len());
    for (bal, dbal) in &rows {
        let (v, g) = bal.eval_grad(x);
        f.push(v);
        if !p.smooth {
            jac.push(dbal.eval_grad(x).0);
        }
        jac.extend(unknowns.iter().map(|&k| g[k]));
    }
    (f, jac)
}

/// Starting point and outcome of a Newton solve: `r` (ignored for smooth spheres) and `X`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State {
    pub r: f64,
    pub x: [f64; N_CUM],
}

impl State {
    fn from_solution(s: &SonineSolution) -> State {
        let sp = s.spin.unwrap_or(SpinPart {
            r: 1.0,
            a02: 0.0,
            a11: 0.0,
            b: 0.0,
        });
        State {
            r: sp.r,
            x: [s.a20, sp.a02, sp.a11, sp.b],
        }
    }
}

/// Newton iterations allowed; from the linearised solution 4-6 are used.
const MAX_NEWTON: usize = 40;
/// Convergence: the last Newton step below this in every unknown (`ln r` and the cumulants).
const NEWTON_TOL: f64 = 1e-13;

/// The nonlinear system solved by Newton's method from `start`, with the terms `opts` keeps.
/// Returns the solution and the number of Newton steps taken.
pub fn solve_with(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    with_b: bool,
    opts: Options,
    start: State,
) -> Result<(SonineSolution, usize), TheoryError> {
    closed::validate(eps, beta, q)?;
    let p = PointRates::new(eps, beta, q);
    let (unknowns, _) = system(p.smooth, with_b);
    let mut u = if p.smooth { 0.0 } else { start.r.ln() };
    let mut x = [0.0; N_CUM];
    for &k in &unknowns {
        x[k] = start.x[k];
    }
    let what = |it: usize| {
        format!(
            "quadratic Sonine theory ({mode}, eps = {eps}, beta = {beta}, q = {q}), Newton step {it}"
        )
    };
    for it in 1..=MAX_NEWTON {
        let (f, jac) = residual_and_jacobian(mode, &p, with_b, opts, u.exp(), &x);
        let step = linalg::solve(jac, f, &what(it))?;
        let mut s = step.iter();
        if !p.smooth {
            u -= s.next().copied().unwrap_or(0.0);
        }
        for (&k, dx) in unknowns.iter().zip(s) {
            x[k] -= dx;
        }
        if let Some((k, v)) = x
            .iter()
            .enumerate()
            .find(|(_, v)| !v.is_finite() || v.abs() > MAX_CUMULANT)
        {
            let name = ["a20", "a02", "a11", "b"][k];
            return Err(TheoryError::RunAway {
                what: format!(
                    "{}: {name} = {v:.3e} left |{name}| <= {MAX_CUMULANT}",
                    what(it)
                ),
            });
        }
        if !(u.is_finite() && u.abs() < 50.0) {
            return Err(TheoryError::RunAway {
                what: format!(
                    "{}: temperature ratio r = {:.3e} ran away",
                    what(it),
                    u.exp()
                ),
            });
        }
        if step.iter().all(|d| d.abs() < NEWTON_TOL) {
            let spin = (!p.smooth).then(|| SpinPart {
                r: u.exp(),
                a02: x[1],
                a11: x[2],
                b: x[3],
            });
            return Ok((SonineSolution { a20: x[0], spin }, it));
        }
    }
    Err(TheoryError::RunAway {
        what: format!(
            "quadratic Sonine theory ({mode}, eps = {eps}, beta = {beta}, q = {q}): Newton's method did not converge in {MAX_NEWTON} steps"
        ),
    })
}

/// Solves the steady state keeping the quadratic terms: the pair weight `f1 f2` in full and
/// the balances to every order (module docs), for `r` and the cumulants, with `b` (`with_b`)
/// or with `b = 0`. Smooth spheres (`beta = -1`): only `a20`, `spin` is `None`.
///
/// Newton's method starts from the linearised solution [`super::sonine::solve`] (its errors
/// are passed on). Fails with `RunAway` when an iterate has `|cumulant| > MAX_CUMULANT`, a
/// non-finite value or a run-away `r`, or when Newton has not converged in 40 steps; with
/// `Singular` when the Jacobian is singular.
pub fn solve_quadratic(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    with_b: bool,
) -> Result<SonineSolution, TheoryError> {
    let linear = sonine::solve(mode, eps, beta, q, with_b)?;
    let start = State::from_solution(&linear);
    solve_with(mode, eps, beta, q, with_b, Options::FULL, start).map(|(s, _)| s)
}

/// The residuals of the nonlinear balances (first the `r` balance unless smooth) at the state
/// `s`, in units of `nu0` (zero at a solution of [`solve_with`] with the same options).
pub fn residuals(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    with_b: bool,
    opts: Options,
    s: &SonineSolution,
) -> Result<Vec<f64>, TheoryError> {
    closed::validate(eps, beta, q)?;
    let p = PointRates::new(eps, beta, q);
    let st = State::from_solution(s);
    Ok(residual_and_jacobian(mode, &p, with_b, opts, st.r, &st.x).0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const MODES: [TheoryMode; 2] = [TheoryMode::Hcs, TheoryMode::Thermostat];

    fn spin(s: &SonineSolution) -> SpinPart {
        s.spin.expect("rough spheres have a spin part")
    }

    fn values(s: &SonineSolution) -> [f64; 5] {
        let sp = spin(s);
        [sp.r, s.a20, sp.a02, sp.a11, sp.b]
    }

    /// The cross-check point of PHYSICS.md, HCS eps = 0.9, beta = 0.5, q = 0.4. Linear:
    /// r = 0.8526, a20 = -0.0060, a02 = 0.0825, a11 = 0.0323, b = -0.0200; DSMC: 0.852, -0.008,
    /// 0.083, 0.032, -0.019. The quadratic solution must lie within a few % of the linear one:
    /// r to 1 %, every cumulant to 5 % of the largest one (0.004).
    #[test]
    fn reference_point_close_to_linear() {
        let lin = sonine::solve(TheoryMode::Hcs, 0.9, 0.5, 0.4, true).unwrap();
        let quad = solve_quadratic(TheoryMode::Hcs, 0.9, 0.5, 0.4, true).unwrap();
        let (l, qv) = (values(&lin), values(&quad));
        println!("linear    r a20 a02 a11 b = {l:.5?}");
        println!("quadratic r a20 a02 a11 b = {qv:.5?}");
        assert!((qv[0] / l[0] - 1.0).abs() < 0.01);
        for k in 1..5 {
            assert!((qv[k] - l[k]).abs() < 0.004, "{k}: {} vs {}", qv[k], l[k]);
        }
        // the quadratic terms do move the solution
        assert!((qv[2] - l[2]).abs() > 1e-5);
    }

    /// At the Newton solution every residual (r balance and moment balances, in units of
    /// `nu0`, entries of order 1-10) is zero to 1e-12, in both modes, with and without `b`.
    #[test]
    fn residual_vanishes_at_solution() {
        for mode in MODES {
            for (eps, beta) in [(0.9, 0.5), (0.7, 0.0), (0.5, 0.9), (0.9, -1.0), (0.3, -1.0)] {
                for with_b in [true, false] {
                    let s = solve_quadratic(mode, eps, beta, 0.4, with_b).unwrap();
                    let f = residuals(mode, eps, beta, 0.4, with_b, Options::FULL, &s).unwrap();
                    assert!(
                        f.iter().all(|v| v.abs() < 1e-12),
                        "{mode} {eps} {beta} {with_b}: {f:?}"
                    );
                    if !with_b && let Some(sp) = s.spin {
                        assert_eq!(sp.b, 0.0);
                    }
                }
            }
        }
    }

    /// Structure: without the cross weights and with the balances cut to linear order, the
    /// Newton solve of this module, started from the Maxwell state (Maxwell `r`, zero
    /// cumulants), lands on the linearised solution of `sonine::solve` (to 1e-11 in `r`
    /// relative and in the cumulants): the same system, reached by another route.
    #[test]
    fn linear_options_reproduce_linear_solver() {
        let opts = Options {
            cross_weights: false,
            order: Order::Linear,
        };
        for mode in MODES {
            for (eps, beta, q) in [
                (0.9, 0.5, 0.4),
                (0.7, 0.0, 0.4),
                (0.5, 0.9, 0.2),
                (0.9, -1.0, 0.4),
                (1.0, 1.0, 0.4),
            ] {
                for with_b in [true, false] {
                    let lin = sonine::solve(mode, eps, beta, q, with_b).unwrap();
                    let r0 = match mode {
                        TheoryMode::Hcs if beta > -1.0 => {
                            closed::r_maxwell_hcs(eps, beta, q).unwrap()
                        }
                        TheoryMode::Thermostat if beta > -1.0 => {
                            closed::r_maxwell_thermostat(beta, q).unwrap()
                        }
                        _ => 1.0,
                    };
                    let start = State { r: r0, x: [0.0; 4] };
                    let (s, _) = solve_with(mode, eps, beta, q, with_b, opts, start).unwrap();
                    assert!((s.a20 - lin.a20).abs() < 1e-11, "{mode} {eps} {beta}");
                    assert_eq!(s.spin.is_some(), lin.spin.is_some());
                    if let (Some(a), Some(b)) = (s.spin, lin.spin) {
                        assert!((a.r / b.r - 1.0).abs() < 1e-11, "{mode} {eps} {beta}");
                        for (x, y) in [(a.a02, b.a02), (a.a11, b.a11), (a.b, b.b)] {
                            assert!((x - y).abs() < 1e-11, "{mode} {eps} {beta}: {x} {y}");
                        }
                    }
                    // and the linear solution is a zero of these balances
                    let f = residuals(mode, eps, beta, q, with_b, opts, &lin).unwrap();
                    assert!(f.iter().all(|v| v.abs() < 1e-9), "{f:?}");
                }
            }
        }
    }

    /// Smooth spheres (beta = -1), only `a2 = a20`. With `mu_p = -J[c^p]` the engine gives
    /// `mu2 = sqrt(2 pi) (1 - eps^2) (1 + 3 a2/16 + 9 a2^2/1024)` (Brilliantov & Poeschel, PRE
    /// 61, 2809 (2000), quoted from memory; the cooling rate `zeta* = mu2 / (4 sqrt(2 pi))` of
    /// PHYSICS.md fixes the prefactor) and `mu4 = sqrt(2 pi) (t1 + t2 a2 + t3 a2^2)` with
    /// `t1 = (1 - eps^2)(9/2 + eps^2)` (memory, same source). The HCS balance
    /// `mu4 = (4/3) mu2 <c^4> = 5 mu2 (1 + a2)`:
    /// * linear in `a2`: van Noije & Ernst's `a2` (closed form, exact);
    /// * kept to `a2^2` (van Noije & Ernst's quadratic): `(t1 - 5 m0) + (t2 - 95 m0/16) a2 +
    ///   (t3 - 1005 m0/1024) a2^2 = 0`, `m0 = 1 - eps^2`, solved here in closed form: the root
    ///   nearest the linear `a2` equals [`Order::Second`] to 1e-12;
    /// * in full, the cubic with the extra `-45 m0/1024 a2^3`, equals [`Order::Full`].
    ///
    /// White noise: `mu4 = (1/6) mu2 <lap c^4> = 5 mu2`, no product with a moment of `f`, so the
    /// full equation is the quadratic `(t1 - 5 m0) + (t2 - 15 m0/16) a2 + (t3 - 45 m0/1024) a2^2`.
    #[test]
    fn smooth_spheres_quadratic_equation() {
        let s2p = (2.0 * std::f64::consts::PI).sqrt();
        for eps in [0.1, 0.3, 0.5, 0.7, 0.9, 0.99] {
            let p = PointRates::new(eps, -1.0, 0.4);
            let (j, _) = p.rates_at(1.0, true);
            let (jc2, jc4) = (&j[Moment::C2 as usize].0, &j[Moment::C4 as usize].0);
            let m0 = 1.0 - eps * eps;
            // mu2 coefficients: constant, a2, a2^2 (index 5 = x0 x0)
            assert!((-jc2[0] - s2p * m0).abs() < 1e-12);
            assert!((-jc2[1] - s2p * m0 * 3.0 / 16.0).abs() < 1e-12);
            assert!((-jc2[5] - s2p * m0 * 9.0 / 1024.0).abs() < 1e-12);
            let (t1, t2, t3) = (-jc4[0] / s2p, -jc4[1] / s2p, -jc4[5] / s2p);
            assert!((t1 - m0 * (4.5 + eps * eps)).abs() < 1e-12, "t1 = {t1}");
            // linear: van Noije & Ernst
            let a_lin = -(t1 - 5.0 * m0) / (t2 - 95.0 * m0 / 16.0);
            let vne = closed::a2_vne_hcs(eps).unwrap();
            assert!((a_lin - vne).abs() < 1e-12, "{a_lin} vs {vne}");
            let root = |a: f64, b: f64, c: f64| {
                let d = (b * b - 4.0 * a * c).sqrt();
                // the root that tends to -a/b as c -> 0 (numerically stable form)
                -2.0 * a / (b + b.signum() * d)
            };
            let a2_second = root(
                t1 - 5.0 * m0,
                t2 - 95.0 * m0 / 16.0,
                t3 - 1005.0 * m0 / 1024.0,
            );
            let start = State {
                r: 1.0,
                x: [vne, 0.0, 0.0, 0.0],
            };
            let second = Options {
                cross_weights: true,
                order: Order::Second,
            };
            let (s, _) = solve_with(TheoryMode::Hcs, eps, -1.0, 0.4, true, second, start).unwrap();
            assert!(
                (s.a20 - a2_second).abs() < 1e-12,
                "{} vs {a2_second}",
                s.a20
            );
            assert!(s.spin.is_none());
            let full = solve_quadratic(TheoryMode::Hcs, eps, -1.0, 0.4, true).unwrap();
            let a = full.a20;
            let cubic =
                (t1 - 5.0 * m0) + (t2 - 95.0 * m0 / 16.0) * a + (t3 - 1005.0 * m0 / 1024.0) * a * a
                    - 45.0 * m0 / 1024.0 * a * a * a;
            assert!(cubic.abs() < 1e-13, "cubic residual {cubic}");
            // the a2^3 term moves a2 by O(a2^3)
            assert!(
                (a - a2_second).abs() < 0.1 * a.abs().powi(3) + 1e-12,
                "{a} vs {a2_second}"
            );
            println!(
                "eps {eps}: t2 = {t2:.10}, t3 = {t3:.10}; HCS a2 linear {vne:.6}, a2^2 kept {a2_second:.6}, full {a:.6}"
            );

            let wn = solve_quadratic(TheoryMode::Thermostat, eps, -1.0, 0.4, true).unwrap();
            let a2_wn = root(
                t1 - 5.0 * m0,
                t2 - 15.0 * m0 / 16.0,
                t3 - 45.0 * m0 / 1024.0,
            );
            assert!((wn.a20 - a2_wn).abs() < 1e-12, "{} vs {a2_wn}", wn.a20);
            let vne_wn = closed::a2_vne_white_noise(eps).unwrap();
            assert!((wn.a20 - vne_wn).abs() < 0.05 * vne_wn.abs() + 1e-4);
        }
    }

    /// Both modes over a grid: the quadratic solution exists wherever the linear one has
    /// modest cumulants (all below 0.3 in magnitude), and lies near it (r to 3 %, cumulants to
    /// 20 % of the largest linear one + 1e-3).
    #[test]
    fn both_modes_near_linear() {
        for mode in MODES {
            for eps in [0.5, 0.7, 0.9] {
                for beta in [-0.5, 0.0, 0.5, 0.9] {
                    let Ok(lin) = sonine::solve(mode, eps, beta, 0.4, true) else {
                        continue;
                    };
                    let l = values(&lin);
                    let big = l[1..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                    if big > 0.3 {
                        continue;
                    }
                    let quad = solve_quadratic(mode, eps, beta, 0.4, true).unwrap();
                    let qv = values(&quad);
                    assert!((qv[0] / l[0] - 1.0).abs() < 0.03, "{mode} {eps} {beta}");
                    for k in 1..5 {
                        assert!(
                            (qv[k] - l[k]).abs() < 0.2 * big + 1e-3,
                            "{mode} {eps} {beta} {k}: {qv:?} vs {l:?}"
                        );
                    }
                }
            }
        }
    }

    /// Where the linear theory breaks down (HCS eps = 0.7, beta = -0.5, q = 0.4, see the linear
    /// tests) the quadratic solve reports an error instead of numbers.
    #[test]
    fn breakdown_is_an_error() {
        for with_b in [true, false] {
            if sonine::solve(TheoryMode::Hcs, 0.7, -0.5, 0.4, with_b).is_err() {
                assert!(solve_quadratic(TheoryMode::Hcs, 0.7, -0.5, 0.4, with_b).is_err());
            }
        }
        // a start far outside the range is caught by the range check, not returned
        let start = State {
            r: 1.0,
            x: [2.0, 0.0, 0.0, 0.0],
        };
        let e = solve_with(TheoryMode::Hcs, 0.9, 0.5, 0.4, true, Options::FULL, start);
        assert!(matches!(e, Err(TheoryError::RunAway { .. })), "{e:?}");
    }

    /// The cross weight `phi_k(1) phi_l(2)` and its mirror `phi_l(1) phi_k(2)` give different
    /// rates of a moment of particle 1 (so the 16 orders are not 16 copies of 10 numbers), and
    /// their sum is the tabulated symmetrised weight; shown for `J[c^2]`, `(k, l) = (a20, a02)`.
    #[test]
    fn cross_weights_need_symmetrising() {
        let before = pair_before();
        let after = pair_after(&before);
        let f1 = cumulant_functions(&before.c1, &before.w1);
        let f2 = cumulant_functions(&before.c2, &before.w2);
        let delta = &after.c1.norm2() - &before.c1.norm2();
        let w = [&f1[0] * &f2[1], &f1[1] * &f2[0]];
        let rates = collision_integrals(&delta, &w);
        let raw = super::super::moments::raw_params(&PointParams::new(0.7, 0.3, 0.4), 0.4, 0.8);
        let (x, y) = (rates[0].eval(&raw), rates[1].eval(&raw));
        assert!((x - y).abs() > 1e-3 * (x.abs() + y.abs()), "{x} {y}");
        let n = PAIRS.iter().position(|&p| p == (0, 1)).unwrap();
        let tab = tables()[Moment::C2 as usize].rate_quad[n].eval(&raw);
        assert!((tab - (x + y)).abs() < 1e-12 * (1.0 + tab.abs()));
    }

    /// Speed: the symbolic tables (built once per process) and one solve, measured and printed
    /// (`cargo test --release --lib sonine_quadratic -- --nocapture`); the bounds asserted are
    /// loose (a shared machine), the targets are ~50 ms and < 1 ms.
    #[test]
    fn timing() {
        let mut build = std::time::Duration::MAX;
        let mut built = None;
        for _ in 0..3 {
            let t = std::time::Instant::now();
            built = Some(build_tables());
            build = build.min(t.elapsed());
        }
        let built = built.unwrap();
        assert_eq!(built.len(), 6);
        let _ = tables();
        let n = 200;
        let t = std::time::Instant::now();
        for _ in 0..n {
            solve_quadratic(TheoryMode::Hcs, 0.9, 0.5, 0.4, true).unwrap();
        }
        let solve = t.elapsed() / n;
        let t = std::time::Instant::now();
        for _ in 0..n {
            sonine::solve(TheoryMode::Hcs, 0.9, 0.5, 0.4, true).unwrap();
        }
        let linear = t.elapsed() / n;
        let lin = sonine::solve(TheoryMode::Hcs, 0.9, 0.5, 0.4, true).unwrap();
        let (_, steps) = solve_with(
            TheoryMode::Hcs,
            0.9,
            0.5,
            0.4,
            true,
            Options::FULL,
            State::from_solution(&lin),
        )
        .unwrap();
        println!(
            "tables built in {build:?}; solve_quadratic {solve:?} per call (linear start {linear:?}), {steps} Newton steps"
        );
        assert!(build.as_secs_f64() < 2.0 && solve.as_secs_f64() < 0.02);
    }

    /// The comparison table of the note (run with `--ignored --nocapture`).
    #[test]
    #[ignore]
    fn print_comparison_table() {
        println!("| mode | eps | beta | theory | r | a20 | a02 | a11 | b | Newton steps |");
        println!("|---|---|---|---|---|---|---|---|---|---|");
        for mode in MODES {
            for eps in [0.5, 0.7, 0.9] {
                for beta in [-0.5, 0.0, 0.5, 0.9] {
                    let lin = sonine::solve(mode, eps, beta, 0.4, true);
                    let quad = lin.as_ref().map_err(Clone::clone).and_then(|l| {
                        solve_with(
                            mode,
                            eps,
                            beta,
                            0.4,
                            true,
                            Options::FULL,
                            State::from_solution(l),
                        )
                    });
                    let row = |name: &str, v: Result<[f64; 5], String>, steps: String| match v {
                        Ok(v) => println!(
                            "| {mode} | {eps} | {beta} | {name} | {:.4} | {:.4} | {:.4} | {:.4} | {:.4} | {steps} |",
                            v[0], v[1], v[2], v[3], v[4]
                        ),
                        Err(e) => println!("| {mode} | {eps} | {beta} | {name} | {e} |||||"),
                    };
                    row(
                        "linear",
                        lin.as_ref().map(values).map_err(|e| e.to_string()),
                        String::new(),
                    );
                    row(
                        "quadratic",
                        quad.as_ref()
                            .map(|s| values(&s.0))
                            .map_err(|e| e.to_string()),
                        quad.as_ref().map(|s| s.1.to_string()).unwrap_or_default(),
                    );
                }
            }
        }
    }
}
