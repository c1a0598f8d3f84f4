//! Linearised Sonine theory of the HCS scaling state and of the white-noise steady state: `r` and the cumulants `a20, a02, a11, b` from exact collisional moment rates.
//!
//! Time is counted in units of `1/nu0`, `nu0 = g2 sigma^2 n v_T`. With `J[Psi]` the collisional
//! rate of a reduced moment (see `moments`) and `zeta~ = zeta/nu0 = -(2/3) J[c^2]`,
//! `zeta~_R = -(2/3) J[w^2]`:
//!
//! * HCS: a reduced moment of degree `d_c` in `c` and `d_w` in `w` changes by collisions and by
//!   the rescaling with `v_T(t), w_T(t)`: `d<Psi>/ds = J[Psi] + (d_c zeta~ + d_w zeta~_R)/2 <Psi>`.
//!   Stationarity of `r` is `zeta = zeta_R`, i.e. `J[c^2] = J[w^2]`; stationarity of `<c^4>`,
//!   `<w^4>`, `<c^2 w^2>`, `<(c.w)^2>` closes the system.
//! * White noise `dv = chi dW`: `T` and `R` are steady. Ito's formula adds
//!   `(chi^2/2) <lap_v Psi>` to `d<Psi>/dt`; the temperature balance fixes
//!   `chi^2 / (v_T^2 nu0) = -J[c^2]/3`, so in reduced units the noise term is
//!   `-(J[c^2]/6) <lap_c Psi>` (`lap_c c^4 = 20 c^2`, `lap_c c^2 w^2 = 6 w^2`,
//!   `lap_c (c.w)^2 = 2 w^2`). The spin balance `J[w^2] = 0` fixes `r`.
//!
//! Linearisation (the convention of PHYSICS.md's reference derivation): every rate and every
//! moment is linear in the cumulants `X = (a20, a02, a11, b)`, and in products such as
//! `J[c^2] <c^4>` only the terms linear in `X` are kept. At fixed `r` the four fourth-moment
//! balances are then linear in `X`; `r` itself is solved nonlinearly from its balance with
//! `X(r)`, taking the root nearest the Maxwell `r`. `b` multiplies `(c.w)^2 - c^2 w^2/3`, so
//! `bbar = 2b/3`.

use std::sync::OnceLock;

use super::moments::{
    KappaPoly, N_WEIGHTS, PointParams, collision_integrals, pair_after, pair_before, pair_weights,
    single_averages, single_weights,
};
use super::poly::{ParamPoly, Poly, SLOT_C, SLOT_W1, V3};
use super::{Coefficients, TheoryError, TheoryMode, closed, linalg};

/// A linear form in the cumulants: index 0 is the constant (Maxwellian) part, 1..=4 the
/// coefficients of `a20, a02, a11, b`.
pub(crate) type Lin = [f64; N_WEIGHTS];

/// Product of two linear forms, dropping products of cumulants.
pub(crate) fn lin_mul(p: &Lin, q: &Lin) -> Lin {
    let mut out = [0.0; N_WEIGHTS];
    out[0] = p[0] * q[0];
    for k in 1..N_WEIGHTS {
        out[k] = p[0] * q[k] + p[k] * q[0];
    }
    out
}

/// Value of a linear form at `X = [1, a20, a02, a11, b]`.
pub(crate) fn lin_eval(p: &Lin, x: &Lin) -> f64 {
    p.iter().zip(x).map(|(a, b)| a * b).sum()
}

/// The moments whose balances are used, in table order.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Moment {
    C2 = 0,
    W2,
    C4,
    W4,
    C2W2,
    CW2,
}

pub(crate) const MOMENTS: [Moment; 6] = [
    Moment::C2,
    Moment::W2,
    Moment::C4,
    Moment::W4,
    Moment::C2W2,
    Moment::CW2,
];

impl Moment {
    /// `Psi(c, w)` as a polynomial.
    pub(crate) fn psi(self, c: &V3, w: &V3) -> Poly {
        let (c2, w2) = (c.norm2(), w.norm2());
        match self {
            Moment::C2 => c2,
            Moment::W2 => w2,
            Moment::C4 => &c2 * &c2,
            Moment::W4 => &w2 * &w2,
            Moment::C2W2 => &c2 * &w2,
            Moment::CW2 => {
                let cw = c.dot(w);
                &cw * &cw
            }
        }
    }

    /// Degrees in `c` and in `w` (they set the rescaling terms of the HCS).
    pub(crate) fn degrees(self) -> (f64, f64) {
        match self {
            Moment::C2 => (2.0, 0.0),
            Moment::W2 => (0.0, 2.0),
            Moment::C4 => (4.0, 0.0),
            Moment::W4 => (0.0, 4.0),
            Moment::C2W2 | Moment::CW2 => (2.0, 2.0),
        }
    }
}

/// Everything about one moment that does not depend on the parameters.
struct MomentTable {
    /// `J[Psi]` per weight, symbolic in the collision parameters.
    rate: Vec<ParamPoly>,
    /// `<Psi>` per weight.
    mean: Lin,
    /// `<lap_c Psi>` per weight (the white-noise term).
    noise: Lin,
}

fn to_lin(v: &[f64]) -> Lin {
    std::array::from_fn(|k| v[k])
}

/// The symbolic rates, built once per process (the only expensive step, a few milliseconds).
fn tables() -> &'static [MomentTable; 6] {
    static TABLES: OnceLock<[MomentTable; 6]> = OnceLock::new();
    TABLES.get_or_init(|| {
        let before = pair_before();
        let after = pair_after(&before);
        let pw = pair_weights(&before);
        let sw = single_weights();
        let (c, w) = (V3::slots(SLOT_C), V3::slots(SLOT_W1));
        MOMENTS.map(|m| {
            let delta = &m.psi(&after.c1, &after.w1) - &m.psi(&before.c1, &before.w1);
            let psi = m.psi(&c, &w);
            let lap = (0..3).fold(Poly::zero(), |acc, i| {
                &acc + &psi.derivative(SLOT_C + i).derivative(SLOT_C + i)
            });
            MomentTable {
                rate: collision_integrals(&delta, &pw),
                mean: to_lin(&single_averages(&psi, &sw)),
                noise: to_lin(&single_averages(&lap, &sw)),
            }
        })
    })
}

/// The rates of one parameter point, as Laurent polynomials in `kappa = sqrt(r/q)`.
pub(crate) struct PointRates {
    q: f64,
    smooth: bool,
    rates: [[KappaPoly; N_WEIGHTS]; 6],
}

impl PointRates {
    pub(crate) fn new(eps: f64, beta: f64, q: f64) -> Self {
        let at = PointParams::new(eps, beta, q);
        let t = tables();
        let rates = std::array::from_fn(|m| {
            std::array::from_fn(|k| KappaPoly::collapse(&t[m].rate[k], &at))
        });
        PointRates {
            q,
            smooth: at.eta == 0.0,
            rates,
        }
    }

    /// `J[Psi]` of every moment as linear forms at temperature ratio `r` (any `r > 0` when
    /// the spheres are smooth: then nothing depends on it).
    pub(crate) fn rates_at(&self, r: f64) -> [Lin; 6] {
        let kappa = if self.smooth {
            1.0
        } else {
            (r / self.q).sqrt()
        };
        std::array::from_fn(|m| std::array::from_fn(|k| self.rates[m][k].eval(kappa)))
    }
}

/// `J[c^2]` and `J[w^2]` as linear forms (used by the Galerkin solver for the rescaling and
/// noise terms).
pub(crate) fn energy_rates(p: &PointRates, r: f64) -> (Lin, Lin) {
    let j = p.rates_at(r);
    (j[Moment::C2 as usize], j[Moment::W2 as usize])
}

/// The balance of moment `m` (zero in the steady state), as a linear form.
fn moment_balance(mode: TheoryMode, m: Moment, j: &[Lin; 6]) -> Lin {
    let t = &tables()[m as usize];
    let (jc2, jw2) = (&j[Moment::C2 as usize], &j[Moment::W2 as usize]);
    match mode {
        TheoryMode::Hcs => {
            let (dc, dw) = m.degrees();
            // (d_c zeta~ + d_w zeta~_R)/2 with zeta~ = -(2/3) J[c^2], zeta~_R = -(2/3) J[w^2]
            let rescale: Lin = std::array::from_fn(|k| -(dc * jc2[k] + dw * jw2[k]) / 3.0);
            let product = lin_mul(&rescale, &t.mean);
            std::array::from_fn(|k| j[m as usize][k] + product[k])
        }
        TheoryMode::Thermostat => {
            // the noise strength in reduced units, -J[c^2]/6, times <lap_c Psi>
            let product = lin_mul(&jc2.map(|v| -v / 6.0), &t.noise);
            std::array::from_fn(|k| j[m as usize][k] + product[k])
        }
    }
}

/// The balance that fixes `r`: `J[c^2] - J[w^2]` (HCS, `zeta = zeta_R`) or `J[w^2]` (noise).
fn r_balance(mode: TheoryMode, j: &[Lin; 6]) -> Lin {
    let (jc2, jw2) = (&j[Moment::C2 as usize], &j[Moment::W2 as usize]);
    match mode {
        TheoryMode::Hcs => std::array::from_fn(|k| jc2[k] - jw2[k]),
        TheoryMode::Thermostat => *jw2,
    }
}

/// Which cumulants are unknowns (weight indices) and which balances determine them.
pub(crate) fn system(smooth: bool, with_b: bool) -> (&'static [usize], &'static [Moment]) {
    if smooth {
        (&[1], &[Moment::C4])
    } else if with_b {
        (
            &[1, 2, 3, 4],
            &[Moment::C4, Moment::W4, Moment::C2W2, Moment::CW2],
        )
    } else {
        (&[1, 2, 3], &[Moment::C4, Moment::W4, Moment::C2W2])
    }
}

/// The balances at fixed `r`, solved: `X = [1, a20, a02, a11, b]` (unused cumulants zero),
/// the rates, and the sign of the determinant of the linear system (it flips across a pole of
/// `X(r)`).
struct AtR {
    x: Lin,
    rates: [Lin; 6],
    det_sign: f64,
}

/// Solves the linear fourth-moment balances at fixed `r`.
fn cumulants_at(
    mode: TheoryMode,
    p: &PointRates,
    r: f64,
    with_b: bool,
) -> Result<AtR, TheoryError> {
    let rates = p.rates_at(r);
    let (unknowns, balances) = system(p.smooth, with_b);
    let n = unknowns.len();
    let mut a = Vec::with_capacity(n * n);
    let mut rhs = Vec::with_capacity(n);
    for &m in balances {
        let e = moment_balance(mode, m, &rates);
        a.extend(unknowns.iter().map(|&k| e[k]));
        rhs.push(-e[0]);
    }
    let (sol, det_sign) =
        linalg::solve_with_det_sign(a, rhs, &format!("cumulant balances at r = {r}"))?;
    let mut x = [0.0; N_WEIGHTS];
    x[0] = 1.0;
    for (&k, v) in unknowns.iter().zip(sol) {
        x[k] = v;
    }
    Ok(AtR { x, rates, det_sign })
}

/// Spin part of a Sonine solution (absent for smooth spheres).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SpinPart {
    pub r: f64,
    pub a02: f64,
    pub a11: f64,
    /// Coefficient of `(c.w)^2 - c^2 w^2/3`; `bbar = 2b/3`.
    pub b: f64,
}

/// The Sonine-theory state. For smooth spheres (`beta = -1`) only `a20` exists: spins never
/// change, so `r` and the spin cumulants keep their initial values (and in the HCS `r` grows
/// without bound); they are reported as absent.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SonineSolution {
    pub a20: f64,
    pub spin: Option<SpinPart>,
}

impl SonineSolution {
    /// The coefficients in the convention of the closed forms (`bbar = 2b/3`). For smooth
    /// spheres the spin entries are set to zero: every formula multiplies them by `eta = 0`.
    pub fn coefficients(&self) -> Coefficients {
        let s = self.spin.unwrap_or(SpinPart {
            r: 0.0,
            a02: 0.0,
            a11: 0.0,
            b: 0.0,
        });
        Coefficients {
            r: s.r,
            a20: self.a20,
            a02: s.a02,
            a11: s.a11,
            bbar: 2.0 * s.b / 3.0,
        }
    }
}

/// Largest acceptable magnitude of a cumulant: beyond it the linear Sonine expansion has
/// certainly broken down (already at `a02 = 1` the factor `1 + a02 S2(w^2)` is negative around
/// `w^2 = 5/2`, in the bulk of the distribution).
pub const MAX_CUMULANT: f64 = 1.0;

/// Solves the steady state for `r` and the cumulants, with `b` (`with_b`) or with `b = 0`.
///
/// Fails with `Singular` where the linear balances are singular, and with `RunAway` where no
/// root of the `r` balance lies within a factor ~170 of the Maxwell `r`, or where the root has
/// `|cumulant| > MAX_CUMULANT` or non-positive `r`.
pub fn solve(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    with_b: bool,
) -> Result<SonineSolution, TheoryError> {
    closed::validate(eps, beta, q)?;
    let p = PointRates::new(eps, beta, q);
    if p.smooth {
        let x = cumulants_at(mode, &p, 1.0, with_b)?.x;
        return check(SonineSolution {
            a20: x[1],
            spin: None,
        });
    }
    let r0 = match mode {
        TheoryMode::Hcs => closed::r_maxwell_hcs(eps, beta, q)?,
        TheoryMode::Thermostat => closed::r_maxwell_thermostat(beta, q)?,
    };
    let residual = |r: f64| -> Result<(f64, f64), TheoryError> {
        let s = cumulants_at(mode, &p, r, with_b)?;
        Ok((lin_eval(&r_balance(mode, &s.rates), &s.x), s.det_sign))
    };
    // Up to a factor e^5.12 ~ 170 from the Maxwell r: a root further away is no correction.
    let r = nearest_root(residual, r0, 10)?;
    let x = cumulants_at(mode, &p, r, with_b)?.x;
    check(SonineSolution {
        a20: x[1],
        spin: Some(SpinPart {
            r,
            a02: x[2],
            a11: x[3],
            b: x[4],
        }),
    })
}

fn check(s: SonineSolution) -> Result<SonineSolution, TheoryError> {
    let c = s.coefficients();
    let values = [
        ("a20", c.a20),
        ("a02", c.a02),
        ("a11", c.a11),
        ("b", 1.5 * c.bbar),
    ];
    for (name, v) in values {
        if !v.is_finite() || v.abs() > MAX_CUMULANT {
            return Err(TheoryError::RunAway {
                what: format!(
                    "Sonine expansion breaks down: {name} = {v:.3e} (|{name}| > {MAX_CUMULANT})"
                ),
            });
        }
    }
    if let Some(sp) = s.spin
        && !(sp.r.is_finite() && sp.r > 0.0)
    {
        return Err(TheoryError::RunAway {
            what: format!("temperature ratio r = {} is not positive", sp.r),
        });
    }
    Ok(s)
}

/// The root of `f` nearest to `r0` in `ln r`. `f` returns the residual and the sign of the
/// determinant of the linear balances: a sign change of the residual together with one of the
/// determinant is a pole of the cumulants, not a root, and the search goes on past it. The
/// bracket grows in steps doubling from 1 % on both sides, then Illinois
/// regula falsi in `ln r` refines it. `doublings` bounds the search: the bracket reaches
/// `r0 exp(+-0.01 * 2^(doublings - 1))`.
fn nearest_root(
    mut f: impl FnMut(f64) -> Result<(f64, f64), TheoryError>,
    r0: f64,
    doublings: u32,
) -> Result<f64, TheoryError> {
    let (f0, d0) = f(r0)?;
    if f0 == 0.0 {
        return Ok(r0);
    }
    let u0 = r0.ln();
    // Last point examined on each side of r0, above and below: (ln r, residual, det sign).
    let mut last = [(u0, f0, d0), (u0, f0, d0)];
    let mut bracket = None;
    'search: for k in 0..doublings {
        let h = 0.01 * f64::from(1u32 << k);
        for (side, dir) in [(0, 1.0), (1, -1.0)] {
            let u = u0 + dir * h;
            let (fu, du) = f(u.exp())?;
            if fu == 0.0 {
                return Ok(u.exp());
            }
            let (_, fl, dl) = last[side];
            if fu.signum() != fl.signum() && du == dl {
                bracket = Some(((last[side].0, fl), (u, fu)));
                break 'search;
            }
            last[side] = (u, fu, du);
        }
    }
    let Some(((mut a, mut fa), (mut b, mut fb))) = bracket else {
        return Err(TheoryError::RunAway {
            what: format!(
                "no root of the r balance within a factor {:.3e} of r = {r0:.6}",
                (0.01 * f64::from(1u32 << doublings.saturating_sub(1))).exp()
            ),
        });
    };
    // Illinois: regula falsi that halves the stale end's value, superlinear and always bracketed.
    let mut last_side = 0i8;
    for _ in 0..100 {
        let c = (a * fb - b * fa) / (fb - fa);
        let (fc, _) = f(c.exp())?;
        if fc == 0.0 {
            return Ok(c.exp());
        }
        if fc.signum() == fb.signum() {
            b = c;
            fb = fc;
            if last_side == -1 {
                fa *= 0.5;
            }
            last_side = -1;
        } else {
            a = c;
            fa = fc;
            if last_side == 1 {
                fb *= 0.5;
            }
            last_side = 1;
        }
        if (b - a).abs() < 1e-13 * (1.0 + a.abs()) {
            break;
        }
    }
    Ok(((a + b) / 2.0).exp())
}

/// Reduced cooling rate `zeta* = -J[c^2] / (4 sqrt(2 pi))` computed by the moment engine for
/// given coefficients (`b = 3 bbar / 2`): the engine's check against eq. `eq:psi_tr`.
pub fn zeta_star_engine(eps: f64, beta: f64, q: f64, c: &Coefficients) -> Result<f64, TheoryError> {
    closed::validate(eps, beta, q)?;
    closed::validate_coefficients(c)?;
    let p = PointRates::new(eps, beta, q);
    if !p.smooth && c.r == 0.0 {
        return Err(TheoryError::InvalidInput {
            name: "r",
            value: c.r,
            allowed: "(0, inf)",
        });
    }
    let (jc2, _) = energy_rates(&p, c.r);
    let x = [1.0, c.a20, c.a02, c.a11, 1.5 * c.bbar];
    Ok(-lin_eval(&jc2, &x) / (4.0 * (2.0 * std::f64::consts::PI).sqrt()))
}

/// The Maxwell-approximation `r` found by the engine (root of the `r` balance with zero
/// cumulants), to check the closed forms `eq:r_steady` and `q(1+beta)/(1+2q-beta)`.
pub fn maxwell_r_engine(mode: TheoryMode, eps: f64, beta: f64, q: f64) -> Result<f64, TheoryError> {
    closed::validate(eps, beta, q)?;
    let p = PointRates::new(eps, beta, q);
    let zero = [1.0, 0.0, 0.0, 0.0, 0.0];
    // From r = 1 out to factors e^(+-82): the Maxwell r spans many decades near beta = -1.
    nearest_root(
        |r| Ok((lin_eval(&r_balance(mode, &p.rates_at(r)), &zero), 1.0)),
        1.0,
        14,
    )
}
