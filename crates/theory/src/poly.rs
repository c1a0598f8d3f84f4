//! Exact polynomial algebra in the kinematic variables of a colliding pair and the collision parameters, integrated against Gaussian weights.
//!
//! A [`Poly`] is a sparse polynomial in 17 variables: 12 kinematic ones (the centre-of-mass
//! velocity `C`, the relative velocity `g = c1 - c2`, the spins `w1`, `w2`, all reduced) and 5
//! collision parameters (`A = (1+eps)/2`, `eta`, `nu = eta kappa`, `lambda = eta/(q kappa)`,
//! `rho = eta/q`, with `kappa = sqrt(r/q)`). Keeping the parameters symbolic lets the heavy algebra
//! run once per process: [`integrate`] removes the kinematic variables exactly and leaves a
//! [`ParamPoly`] that is evaluated cheaply at every parameter point.
//!
//! The integrals are products of one-dimensional Gaussian moments, closed-form rationals, except
//! for the normal relative velocity `g_z`, which carries the collision weight
//! `Theta(-g_z) |g_z|` (the contact vector is fixed to `e = z`; see [`Measure::Collision`]).

use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A map keyed by monomial keys. The integrals' maps are only filled and read (their order
/// never reaches a result: [`param_poly`] sorts), so they need no protection against crafted
/// keys, and the standard SipHash cost a fifth of a theory block's time.
type KeyMap<V> = HashMap<Key, V, BuildHasherDefault<KeyHasher>>;

/// Multiply-rotate hashing of a `u128` key (its two halves, then the high bits folded into the
/// low ones, which pick the bucket).
#[derive(Default)]
struct KeyHasher(u64);

impl Hasher for KeyHasher {
    fn finish(&self) -> u64 {
        self.0 ^ (self.0 >> 29)
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_u64(&mut self, x: u64) {
        self.0 = (self.0.rotate_left(5) ^ x).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
    fn write_u128(&mut self, x: u128) {
        self.write_u64(x as u64);
        self.write_u64((x >> 64) as u64);
    }
}

/// Number of variables of a [`Poly`].
pub const N_VARS: usize = 17;
/// Number of kinematic variables (the first ones); the rest are parameters.
pub const N_KIN: usize = 12;
/// Number of parameter variables.
pub const N_PAR: usize = N_VARS - N_KIN;

/// First slot of the centre-of-mass velocity `C = (c1 + c2)/2` (x, y, z follow).
pub const SLOT_C: usize = 0;
/// First slot of the relative velocity `g = c1 - c2`; `SLOT_G + 2` is the normal component.
pub const SLOT_G: usize = 3;
/// First slot of the reduced spin of particle 1.
pub const SLOT_W1: usize = 6;
/// First slot of the reduced spin of particle 2.
pub const SLOT_W2: usize = 9;
/// Parameter `A = (1 + eps)/2`.
pub const PAR_A: usize = 12;
/// Parameter `eta`.
pub const PAR_ETA: usize = 13;
/// Parameter `nu = eta kappa`.
pub const PAR_NU: usize = 14;
/// Parameter `lambda = eta / (q kappa)`.
pub const PAR_LAMBDA: usize = 15;
/// Parameter `rho = eta / q`.
pub const PAR_RHO: usize = 16;

/// Bits per exponent in the packed monomial key: exponents up to 63, far above the degrees used.
const BITS: u32 = 6;
const FIELD: u128 = (1 << BITS) - 1;

/// A monomial: the exponents of all variables packed into one integer, so that multiplying
/// monomials is adding keys (no field ever reaches 64 in this engine: degrees stay below 16).
type Key = u128;

fn key_of(exps: &[u8; N_VARS]) -> Key {
    exps.iter()
        .enumerate()
        .fold(0, |k, (i, &e)| k | ((e as u128) << (BITS * i as u32)))
}

fn exponent(key: Key, var: usize) -> u32 {
    ((key >> (BITS * var as u32)) & FIELD) as u32
}

/// A sparse polynomial with `f64` coefficients; terms are sorted by key, unique and non-zero.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Poly {
    terms: Vec<(Key, f64)>,
}

impl Poly {
    pub fn zero() -> Self {
        Poly { terms: Vec::new() }
    }

    pub fn constant(c: f64) -> Self {
        Self::from_terms(vec![(0, c)])
    }

    /// The variable with index `var` (one of the `SLOT_*` + component or `PAR_*` constants).
    pub fn var(var: usize) -> Self {
        let mut e = [0u8; N_VARS];
        e[var] = 1;
        Self::from_terms(vec![(key_of(&e), 1.0)])
    }

    /// Sorts, merges equal monomials and drops zero coefficients.
    fn from_terms(mut terms: Vec<(Key, f64)>) -> Self {
        terms.sort_unstable_by_key(|t| t.0);
        let mut out: Vec<(Key, f64)> = Vec::with_capacity(terms.len());
        for (k, c) in terms {
            match out.last_mut() {
                Some(last) if last.0 == k => last.1 += c,
                _ => out.push((k, c)),
            }
        }
        out.retain(|t| t.1 != 0.0);
        Poly { terms: out }
    }

    pub fn len(&self) -> usize {
        self.terms.len()
    }

    pub fn is_empty(&self) -> bool {
        self.terms.is_empty()
    }

    pub fn scale(&self, s: f64) -> Poly {
        Self::from_terms(self.terms.iter().map(|&(k, c)| (k, s * c)).collect())
    }

    pub fn add(&self, other: &Poly) -> Poly {
        Self::from_terms(
            self.terms
                .iter()
                .chain(other.terms.iter())
                .copied()
                .collect(),
        )
    }

    pub fn sub(&self, other: &Poly) -> Poly {
        self.add(&other.scale(-1.0))
    }

    pub fn mul(&self, other: &Poly) -> Poly {
        let mut terms = Vec::with_capacity(self.terms.len() * other.terms.len());
        for &(ka, ca) in &self.terms {
            for &(kb, cb) in &other.terms {
                terms.push((ka + kb, ca * cb));
            }
        }
        Self::from_terms(terms)
    }

    /// Partial derivative with respect to variable `var`.
    pub fn derivative(&self, var: usize) -> Poly {
        let unit: Key = 1 << (BITS * var as u32);
        let terms = self
            .terms
            .iter()
            .filter_map(|&(k, c)| {
                let e = exponent(k, var);
                (e > 0).then(|| (k - unit, c * e as f64))
            })
            .collect();
        Self::from_terms(terms)
    }

    /// Value at a point (all 17 variables): used by tests of the collision algebra.
    pub fn eval(&self, x: &[f64; N_VARS]) -> f64 {
        self.terms
            .iter()
            .map(|&(k, c)| (0..N_VARS).fold(c, |acc, v| acc * x[v].powi(exponent(k, v) as i32)))
            .sum()
    }
}

impl std::ops::Add for &Poly {
    type Output = Poly;
    fn add(self, rhs: &Poly) -> Poly {
        Poly::add(self, rhs)
    }
}

impl std::ops::Sub for &Poly {
    type Output = Poly;
    fn sub(self, rhs: &Poly) -> Poly {
        Poly::sub(self, rhs)
    }
}

impl std::ops::Mul for &Poly {
    type Output = Poly;
    fn mul(self, rhs: &Poly) -> Poly {
        Poly::mul(self, rhs)
    }
}

/// A three-vector of polynomials, for writing the collision rule as vector algebra.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct V3(pub [Poly; 3]);

impl V3 {
    /// The vector whose components are the three variables starting at `slot`.
    pub fn slots(slot: usize) -> V3 {
        V3([Poly::var(slot), Poly::var(slot + 1), Poly::var(slot + 2)])
    }

    pub fn zero() -> V3 {
        V3([Poly::zero(), Poly::zero(), Poly::zero()])
    }

    pub fn add(&self, o: &V3) -> V3 {
        V3(std::array::from_fn(|i| &self.0[i] + &o.0[i]))
    }

    pub fn sub(&self, o: &V3) -> V3 {
        V3(std::array::from_fn(|i| &self.0[i] - &o.0[i]))
    }

    pub fn scale(&self, s: f64) -> V3 {
        V3(std::array::from_fn(|i| self.0[i].scale(s)))
    }

    /// Every component multiplied by the scalar polynomial `p`.
    pub fn times(&self, p: &Poly) -> V3 {
        V3(std::array::from_fn(|i| &self.0[i] * p))
    }

    pub fn dot(&self, o: &V3) -> Poly {
        (0..3).fold(Poly::zero(), |acc, i| &acc + &(&self.0[i] * &o.0[i]))
    }

    pub fn cross(&self, o: &V3) -> V3 {
        let (a, b) = (&self.0, &o.0);
        V3([
            &(&a[1] * &b[2]) - &(&a[2] * &b[1]),
            &(&a[2] * &b[0]) - &(&a[0] * &b[2]),
            &(&a[0] * &b[1]) - &(&a[1] * &b[0]),
        ])
    }

    pub fn norm2(&self) -> Poly {
        self.dot(self)
    }
}

/// The Gaussian weight a polynomial is integrated against.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Measure {
    /// The Maxwellian pair `pi^-6 exp(-c1^2 - c2^2 - w1^2 - w2^2)` times the collision weight
    /// `Theta(-g.e) |g.e|`, integrated over `e` too. The integrand is rotation invariant (every
    /// quantity is built from dot and cross products), so the `e` integral is `4 pi` times the
    /// value at `e = z`. In `C, g`: `C ~ N(0, 1/4)`, `g ~ N(0, 1)` per component, `w ~ N(0, 1/2)`.
    Collision,
    /// The same collision measure in the tracer layout of
    /// [`tracer_pair`](super::moments::tracer_pair): the slots of the
    /// tangential velocities hold `c1_x, c1_y` and `c2_x, c2_y` (each `N(0, 1/2)`), the normal
    /// ones `C_z` (`N(0, 1/4)`) and `g_z` (the collision weight), the spins as before. The
    /// partner's own slots ([`PARTNER_SLOTS`]) can then be integrated out alone.
    CollisionTracer,
    /// A single Maxwellian particle `pi^-3 exp(-c^2 - w^2)`, with `c` in the `SLOT_C` slots and
    /// `w` in the `SLOT_W1` slots (`N(0, 1/2)` per component); the other kinematic slots must
    /// not appear (they integrate to zero).
    Single,
}

/// `(2k-1)!!` for `k >= 0` (1 for `k = 0`).
fn double_factorial_odd(k: u32) -> f64 {
    (1..=k).fold(1.0, |acc, j| acc * (2 * j - 1) as f64)
}

/// `E[x^n]` of a centred normal variable with variance `var`.
fn normal_moment(n: u32, var: f64) -> f64 {
    if !n.is_multiple_of(2) {
        0.0
    } else {
        double_factorial_odd(n / 2) * var.powi((n / 2) as i32)
    }
}

/// `E[Theta(-x) |x| x^n]` of a standard normal `x`: `(-1)^n int_0^inf x^(n+1) phi(x) dx`, which is
/// `2^j j! / sqrt(2 pi)` for `n = 2j` and `-(2j+1)!!/2` for `n = 2j+1`.
fn half_line_moment(n: u32) -> f64 {
    let j = n / 2;
    if n.is_multiple_of(2) {
        let fact: f64 = (1..=j).map(|i| i as f64).product();
        2f64.powi(j as i32) * fact / (2.0 * std::f64::consts::PI).sqrt()
    } else {
        -double_factorial_odd(j + 1) / 2.0
    }
}

/// Largest exponent per kinematic variable the moment tables cover.
const MAX_EXP: usize = 40;
/// Length of a moment table's row: every index a lookup can form (one exponent field in
/// [`integrate`], at most `FIELD`; the sum of two in [`integrate_bilinear`], at most `2 FIELD`),
/// so that a lookup needs no bounds check. The entries beyond [`MAX_EXP`] are NaN, which a
/// degree too high for the tables carries into the integral rather than a wrong finite number
/// (as `get` returned before). A field overflowing in `integrate`'s key sum is not caught here.
const TABLE_LEN: usize = 128;
// so the lookups' mask `& (TABLE_LEN - 1)` never changes an index
const _: () = assert!((2 * FIELD as usize) < TABLE_LEN && TABLE_LEN.is_power_of_two());

/// Per-slot one-dimensional moment tables of a measure, and the mask of slots whose odd moments
/// vanish (used to discard most monomials with one AND).
struct MomentTable {
    m: [[f64; TABLE_LEN]; N_KIN],
    odd_mask: Key,
    prefactor: f64,
}

impl MomentTable {
    /// The table of `measure`, built once per process (a block's integrals ask for it thousands
    /// of times; building it was a fifth of a theory block's time).
    fn of(measure: Measure) -> &'static MomentTable {
        static TABLES: std::sync::OnceLock<[MomentTable; 3]> = std::sync::OnceLock::new();
        let t = TABLES.get_or_init(|| {
            [
                Measure::Collision,
                Measure::CollisionTracer,
                Measure::Single,
            ]
            .map(MomentTable::new)
        });
        match measure {
            Measure::Collision => &t[0],
            Measure::CollisionTracer => &t[1],
            Measure::Single => &t[2],
        }
    }

    fn new(measure: Measure) -> Self {
        let mut m = [[f64::NAN; TABLE_LEN]; N_KIN];
        let mut odd_mask: Key = 0;
        for (slot, row) in m.iter_mut().enumerate() {
            for (n, v) in row[..=MAX_EXP].iter_mut().enumerate() {
                let n = n as u32;
                *v = match (measure, slot) {
                    (Measure::Collision, s) if s == SLOT_G + 2 => half_line_moment(n),
                    (Measure::Collision, s) if s < SLOT_G => normal_moment(n, 0.25),
                    (Measure::Collision, s) if s < SLOT_W1 => normal_moment(n, 1.0),
                    (Measure::Collision, _) => normal_moment(n, 0.5),
                    (Measure::CollisionTracer, s) if s == SLOT_G + 2 => half_line_moment(n),
                    (Measure::CollisionTracer, s) if s == SLOT_C + 2 => normal_moment(n, 0.25),
                    (Measure::CollisionTracer, _) => normal_moment(n, 0.5),
                    (Measure::Single, s) if s < SLOT_G || (SLOT_W1..SLOT_W2).contains(&s) => {
                        normal_moment(n, 0.5)
                    }
                    (Measure::Single, _) => f64::from(u8::from(n == 0)),
                };
            }
            let symmetric = measure == Measure::Single || slot != SLOT_G + 2;
            if symmetric {
                odd_mask |= 1 << (BITS * slot as u32);
            }
        }
        let prefactor = match measure {
            Measure::Collision | Measure::CollisionTracer => 4.0 * std::f64::consts::PI,
            Measure::Single => 1.0,
        };
        MomentTable {
            m,
            odd_mask,
            prefactor,
        }
    }
}

/// A polynomial in the five collision parameters (exponents of `A, eta, nu, lambda, rho`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ParamPoly {
    pub terms: Vec<([u8; N_PAR], f64)>,
}

impl ParamPoly {
    /// The constant part (the value when every parameter is zero), e.g. for one-particle
    /// averages, which carry no collision parameter.
    pub fn constant(&self) -> f64 {
        self.terms
            .iter()
            .filter(|t| t.0 == [0; N_PAR])
            .map(|t| t.1)
            .sum()
    }

    /// Value at the parameters `[A, eta, nu, lambda, rho]`.
    pub fn eval(&self, p: &[f64; N_PAR]) -> f64 {
        self.terms
            .iter()
            .map(|(e, c)| (0..N_PAR).fold(*c, |acc, i| acc * p[i].powi(e[i] as i32)))
            .sum()
    }
}

/// The accumulated parameter monomials (keys shifted past the kinematic fields) as a sorted
/// [`ParamPoly`], times the measure's prefactor.
fn param_poly(acc: KeyMap<f64>, prefactor: f64) -> ParamPoly {
    let mut terms: Vec<([u8; N_PAR], f64)> = acc
        .into_iter()
        .filter(|t| t.1 != 0.0)
        .map(|(k, c)| (std::array::from_fn(|i| exponent(k, i) as u8), c * prefactor))
        .collect();
    terms.sort_by_key(|t| t.0);
    ParamPoly { terms }
}

/// `int weight(measure) * p * w`, exactly, over the kinematic variables; the parameters stay
/// symbolic. The product `p * w` is never built: the moments of each pair of monomials are
/// accumulated directly, most of them rejected at once by the parity mask.
pub fn integrate(p: &Poly, w: &Poly, measure: Measure) -> ParamPoly {
    let table = MomentTable::of(measure);
    const KIN_BITS: u32 = BITS * N_KIN as u32;
    let kin_mask: Key = (1 << KIN_BITS) - 1;
    let mut acc: KeyMap<f64> = KeyMap::default();
    for &(kp, cp) in &p.terms {
        for &(kw, cw) in &w.terms {
            let k = kp + kw;
            let kin = k & kin_mask;
            if kin & table.odd_mask != 0 {
                continue;
            }
            let mut v = cp * cw;
            for slot in 0..N_KIN {
                // Every slot counts, the zeroth moment too: it is 1/sqrt(2 pi), not 1, for the
                // normal relative velocity. Degrees stay far below MAX_EXP; a larger one would
                // be a construction error, reported as NaN rather than a wrong finite number.
                let n = exponent(kin, slot) as usize;
                v *= table.m[slot][n & (TABLE_LEN - 1)];
            }
            if v != 0.0 {
                *acc.entry(k >> KIN_BITS).or_insert(0.0) += v;
            }
        }
    }
    param_poly(acc, table.prefactor)
}

/// The slots of the collision partner alone in the [`Measure::CollisionTracer`] layout: its
/// tangential velocity and its spin.
pub const PARTNER_SLOTS: [usize; 5] = [SLOT_G, SLOT_G + 1, SLOT_W2, SLOT_W2 + 1, SLOT_W2 + 2];

impl Poly {
    /// The polynomial with the given variables set to zero.
    pub fn restricted_to_zero(&self, vars: &[usize]) -> Poly {
        let mask: Key = vars
            .iter()
            .fold(0, |m, &s| m | (FIELD << (BITS * s as u32)));
        Poly {
            terms: self
                .terms
                .iter()
                .copied()
                .filter(|t| t.0 & mask == 0)
                .collect(),
        }
    }

    /// The Gaussian average over the given slots (each `N(0, var)`), the other variables kept.
    pub fn average_over(&self, slots: &[usize], var: f64) -> Poly {
        let mask: Key = slots
            .iter()
            .fold(0, |m, &s| m | (FIELD << (BITS * s as u32)));
        Self::from_terms(
            self.terms
                .iter()
                .filter_map(|&(k, c)| {
                    let f = slots
                        .iter()
                        .map(|&s| normal_moment(exponent(k, s), var))
                        .product::<f64>();
                    (f != 0.0).then_some((k & !mask, c * f))
                })
                .collect(),
        )
    }
}

/// `int weight(measure) * a . b`, exactly, for a parameter-free `a` (components of a vector, or
/// one scalar) and a `b` symbolic in the parameters: the bilinear form behind a Galerkin matrix
/// element. Neither product is ever expanded: the terms of `a` are grouped by parity signature,
/// and each term of `b` meets only the group with its own signature (the others integrate to
/// zero), so the work is about `|a| |b| / 2^11` moment evaluations instead of `|a| |b|`.
pub fn integrate_bilinear(a: &[&Poly], b: &[&Poly], measure: Measure) -> ParamPoly {
    assert_eq!(a.len(), b.len(), "integrate_bilinear: components differ");
    let table = MomentTable::of(measure);
    const KIN_BITS: u32 = BITS * N_KIN as u32;
    let kin_mask: Key = (1 << KIN_BITS) - 1;
    let mut acc: KeyMap<f64> = KeyMap::default();
    for (pa, pb) in a.iter().zip(b) {
        let mut groups: KeyMap<Vec<([u8; N_KIN], f64)>> = KeyMap::default();
        for &(k, c) in &pa.terms {
            assert!(
                k & !kin_mask == 0,
                "integrate_bilinear: `a` must be parameter-free"
            );
            let e = std::array::from_fn(|s| exponent(k, s) as u8);
            groups.entry(k & table.odd_mask).or_default().push((e, c));
        }
        for &(k, c) in &pb.terms {
            let Some(group) = groups.get(&(k & table.odd_mask)) else {
                continue;
            };
            let eb: [usize; N_KIN] = std::array::from_fn(|s| exponent(k, s) as usize);
            let mut sum = 0.0;
            for (ea, ca) in group {
                let mut v = *ca;
                for s in 0..N_KIN {
                    v *= table.m[s][(ea[s] as usize + eb[s]) & (TABLE_LEN - 1)];
                }
                sum += v;
            }
            if sum != 0.0 {
                *acc.entry(k >> KIN_BITS).or_insert(0.0) += c * sum;
            }
        }
    }
    param_poly(acc, table.prefactor)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference: `int_0^inf x^(n+1) exp(-x^2/2) dx / sqrt(2 pi)`, by the closed forms
    /// `n=0: 1/sqrt(2pi)`, `n=1: 1/2`, `n=2: 2/sqrt(2pi)`, `n=3: 3/2` (signs alternate with n).
    #[test]
    fn half_line_moments_closed_forms() {
        let s = (2.0 * std::f64::consts::PI).sqrt();
        let expect = [1.0 / s, -0.5, 2.0 / s, -1.5, 8.0 / s];
        for (n, e) in expect.iter().enumerate() {
            assert!((half_line_moment(n as u32) - e).abs() < 1e-15, "n = {n}");
        }
    }

    /// Single-particle Maxwellian moments: <c^2> = 3/2, <c^4> = 15/4, <c^2 w^2> = 9/4 (exact).
    #[test]
    fn single_particle_moments() {
        let c = V3::slots(SLOT_C);
        let w = V3::slots(SLOT_W1);
        let one = Poly::constant(1.0);
        let c2 = c.norm2();
        let w2 = w.norm2();
        let m = |p: &Poly| integrate(p, &one, Measure::Single).constant();
        assert!((m(&c2) - 1.5).abs() < 1e-14);
        assert!((m(&(&c2 * &c2)) - 3.75).abs() < 1e-14);
        assert!((m(&(&c2 * &w2)) - 2.25).abs() < 1e-14);
        assert!((m(&one) - 1.0).abs() < 1e-15);
    }

    /// Collision measure: the total collision rate `int Theta |g.e| = pi <|g|>`, and
    /// `<|g|>` of a Maxwellian pair is `2 sqrt(2/pi)` in these units (chi distribution, 3 dof,
    /// unit variance); so the integral of 1 must be `pi * 2 sqrt(2) / sqrt(pi) = 2 sqrt(2 pi)`.
    /// Also `int Theta |g.e| (g.e)^2 = (pi/2) <|g|^3> = (pi/2) 8 sqrt(2/pi) = 4 sqrt(2 pi)`.
    #[test]
    fn collision_measure_closed_forms() {
        let one = Poly::constant(1.0);
        let s2p = (2.0 * std::f64::consts::PI).sqrt();
        let rate = integrate(&one, &one, Measure::Collision).constant();
        assert!((rate - 2.0 * s2p).abs() < 1e-13, "{rate}");
        let gz = Poly::var(SLOT_G + 2);
        let m3 = integrate(&(&gz * &gz), &one, Measure::Collision).constant();
        assert!((m3 - 4.0 * s2p).abs() < 1e-13, "{m3}");
        // A tangential component is independent of the normal one and has unit variance:
        // <Theta |g_z| g_x^2> = <Theta |g_z|>.
        let gx = Poly::var(SLOT_G);
        let mx = integrate(&(&gx * &gx), &one, Measure::Collision).constant();
        assert!((mx - rate).abs() < 1e-13);
    }

    #[test]
    fn algebra_basics() {
        let x = Poly::var(SLOT_C);
        let y = Poly::var(SLOT_G);
        let p = &(&x + &y) * &(&x - &y);
        let q = &(&x * &x) - &(&y * &y);
        assert_eq!(p, q);
        assert_eq!(p.derivative(SLOT_C), x.scale(2.0));
        let mut pt = [0.0; N_VARS];
        pt[SLOT_C] = 3.0;
        pt[SLOT_G] = 2.0;
        assert_eq!(p.eval(&pt), 5.0);
    }
}
