//! The standard exponential variate `Exp(1)`, by a 256-layer ziggurat inlined into its caller,
//! in plain IEEE arithmetic.
//!
//! Why our own: the intruders draw one exponential waiting time per candidate, and
//! `rand_distr`'s `Exp1` (the same method) was neither inlined nor free of the platform's `exp`
//! and `ln`, whose last bit may differ between CPUs with and without FMA; a same-seed run must
//! give the same bytes everywhere. Here the tables are built at compile time and the rare paths
//! use this module's own `exp`, from `+ - * /` only (Rust never fuses them), so every draw is a
//! pure function of the generator's words.
//!
//! Conventions (Marsaglia & Tsang, J. Stat. Softw. 5(8), 2000). Under `f(x) = e^-x` lie 256
//! layers of equal area `V = f(R) (R + 1)`: the base layer is `[0, R] x [0, f(R)]` with the tail
//! `x > R`, given the virtual width `X[0] = V / f(R)`; layer `i >= 1` is the rectangle
//! `[0, X[i]] x [F[i], F[i+1]]` with `X[1] = R`, `F[i] = f(X[i])`,
//! `F[i+1] = F[i] + V / X[i]`, `X[i+1] = f^-1(F[i+1])`, up to `X[256] = 0`, `F[256] = 1`. A draw
//! takes the layer `i` from the low 8 bits of one word and `x = U X[i]` from its top 52 bits.
//! `x < X[i+1]` lies under the curve whatever the height (97.8 % of draws: one word, one
//! multiply, one compare). Otherwise, in the base layer, the tail beyond `R` is `R + Exp(1)`
//! (the exponential is memoryless); in the others, the wedge point is kept if a uniform height in
//! `[F[i], F[i+1]]` lies below `f(x)`, and a fresh draw is made if not.

use super::{Rng, exact_f64, unit_f64};
use rand::Rng as _;

/// The base layer's right edge for 256 layers (Marsaglia & Tsang, 2000, section 3).
const R: f64 = 7.697_117_470_131_05;

/// The layer count; the draw's low byte picks one.
const LAYERS: usize = 256;

/// `ln 2` split for an exact `k ln2_hi` (fdlibm's constants, by their bits: `LN2_HI`,
/// 6.93147180369123816490e-01, has 20 trailing zero bits; `LN2_LO` = 1.90821492927058770002e-10).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

/// `e^x` for `x` in `[-700, 700]`: `x = k ln 2 + r` with `|r| <= ln2 / 2`, the Taylor series of
/// `e^r` to degree 13 (truncation below `5e-18`), and `2^k` placed in the exponent.
pub const fn exp(x: f64) -> f64 {
    debug_assert!(
        x >= -700.0 && x <= 700.0,
        "exp: argument outside [-700, 700]"
    );
    let kf = x * core::f64::consts::LOG2_E;
    let k = if kf >= 0.0 {
        (kf + 0.5) as i64
    } else {
        (kf - 0.5) as i64
    };
    let r = (x - k as f64 * LN2_HI) - k as f64 * LN2_LO;
    let mut p = 1.0;
    let mut n = 13;
    while n > 0 {
        p = 1.0 + p * r / n as f64;
        n -= 1;
    }
    p * f64::from_bits(((k + 1023) as u64) << 52)
}

/// `ln y` for a normal positive `y`: `y = m 2^e` with `m` in `[sqrt(1/2), sqrt(2))`, and
/// `ln m = 2 atanh s`, `s = (m - 1)/(m + 1)`, `|s| <= 0.172`, by its series to `s^27`
/// (truncation below `1e-21`). Only the tables need it, at compile time.
pub const fn ln(y: f64) -> f64 {
    let bits = y.to_bits();
    let mut e = ((bits >> 52) & 0x7ff) as i64 - 1023;
    let mut m = f64::from_bits((bits & ((1u64 << 52) - 1)) | (1023u64 << 52));
    if m > core::f64::consts::SQRT_2 {
        m *= 0.5;
        e += 1;
    }
    let s = (m - 1.0) / (m + 1.0);
    let s2 = s * s;
    let mut sum = 0.0;
    let mut k = 13;
    while k > 0 {
        sum = 1.0 / (2 * k + 1) as f64 + s2 * sum;
        k -= 1;
    }
    let lnm = 2.0 * s * (1.0 + s2 * sum);
    e as f64 * LN2_HI + (e as f64 * LN2_LO + lnm)
}

/// The layers' edges `X`, `X` times `2^-52` (so that `x = k X[i] 2^-52` for the draw's 52-bit
/// `k`), and the heights `F`.
struct Ziggurat {
    x: [f64; LAYERS + 1],
    scaled: [f64; LAYERS + 1],
    f: [f64; LAYERS + 1],
}

impl Ziggurat {
    const fn build() -> Ziggurat {
        let mut x = [0.0; LAYERS + 1];
        let mut f = [0.0; LAYERS + 1];
        let fr = exp(-R);
        let v = fr * (R + 1.0);
        x[0] = v / fr;
        x[1] = R;
        f[1] = fr;
        let mut i = 1;
        while i < LAYERS - 1 {
            f[i + 1] = f[i] + v / x[i];
            x[i + 1] = -ln(f[i + 1]);
            i += 1;
        }
        f[LAYERS] = 1.0;
        let mut scaled = [0.0; LAYERS + 1];
        let mut i = 0;
        while i <= LAYERS {
            scaled[i] = x[i] * (1.0 / (1u64 << 52) as f64);
            i += 1;
        }
        Ziggurat { x, scaled, f }
    }

    /// The common layer area `V`.
    #[cfg(test)]
    fn area(&self) -> f64 {
        self.x[0] * self.f[1]
    }
}

/// The tables, computed by the compiler.
static ZIGGURAT: Ziggurat = Ziggurat::build();

/// One `Exp(1)` variate: the rectangle test inline, the wedge and the tail out of line.
#[inline(always)]
pub fn exp1(rng: &mut Rng) -> f64 {
    let z = &ZIGGURAT;
    let w = rng.next_u64();
    let i = (w & 0xff) as usize;
    let x = exact_f64(w >> 12) * z.scaled[i];
    if x < z.x[i + 1] {
        return x;
    }
    // the generator goes by value and comes back: a `&mut` to it would let its state escape,
    // and the caller's loop would then keep it in memory, a load and a store per word drawn
    let (x, state) = exp1_outside(rng.clone(), i, x);
    *rng = state;
    x
}

/// The draws outside the layers' inner rectangles (2.2 %): the tail and the wedges.
#[cold]
#[inline(never)]
fn exp1_outside(mut rng: Rng, mut i: usize, mut x: f64) -> (f64, Rng) {
    let z = &ZIGGURAT;
    let mut base = 0.0;
    loop {
        if i == 0 {
            // beyond R: R plus a fresh Exp(1)
            base += R;
        } else if z.f[i] + (z.f[i + 1] - z.f[i]) * unit_f64(rng.next_u64()) < exp(-x) {
            return (base + x, rng);
        }
        let w = rng.next_u64();
        i = (w & 0xff) as usize;
        x = exact_f64(w >> 12) * z.scaled[i];
        if x < z.x[i + 1] {
            return (base + x, rng);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn ulps(a: f64, b: f64) -> u64 {
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn exp_and_ln_are_within_two_ulps_of_the_platforms() {
        let mut rng = Rng::seed_from_u64(1);
        for _ in 0..200_000 {
            let x = -40.0 + 80.0 * unit_f64(rng.next_u64());
            assert!(
                ulps(exp(x), x.exp()) <= 2,
                "exp({x}): {} vs {}",
                exp(x),
                x.exp()
            );
            let y = f64::from_bits(rng.next_u64() >> 2 | 1 << 61) * 1e-100;
            assert!(ulps(ln(y), y.ln()) <= 2, "ln({y}): {} vs {}", ln(y), y.ln());
        }
        for y in [1.0, 0.5, 2.0, core::f64::consts::SQRT_2, 1e-300] {
            assert!(ulps(ln(y), y.ln()) <= 2, "ln({y})");
        }
        assert_eq!(exp(0.0), 1.0);
    }

    #[test]
    fn the_layers_have_equal_areas_and_close_at_the_top() {
        let z = &ZIGGURAT;
        let v = z.area();
        assert_eq!(z.x[1], R);
        assert!((v - 0.003_949_659_822_581_557).abs() < 1e-17, "V = {v}");
        for i in 1..LAYERS {
            let area = z.x[i] * (z.f[i + 1] - z.f[i]);
            assert!((area / v - 1.0).abs() < 1e-13, "layer {i}: {area}");
            assert!(z.x[i + 1] < z.x[i]);
            assert!(ulps(z.f[i], (-z.x[i]).exp()) <= 4, "F[{i}]");
        }
        // the recursion's last layer meets the top: f(X[255]) + V / X[255] = 1
        let top = z.f[LAYERS - 1] + v / z.x[LAYERS - 1];
        assert!((top - 1.0).abs() < 1e-14, "top {top}");
    }

    /// Distribution checks on 4e6 draws, each against its exact value with a stated number of
    /// standard errors (binomial or of the mean): mean and variance of Exp(1), the cumulative
    /// distribution at points inside the rectangles, in the wedges' region and beyond R, and
    /// that the tail beyond R is reached at all.
    #[test]
    fn the_draws_are_standard_exponential() {
        let mut rng = Rng::seed_from_u64(7);
        let n = 4_000_000;
        let cuts = [0.01, 0.1, 0.5, 1.0, 2.0, 4.0, 7.0, R, 9.0, 11.0];
        let mut below = [0u64; 10];
        let (mut s1, mut s2) = (0.0, 0.0);
        for _ in 0..n {
            let x = exp1(&mut rng);
            assert!(x >= 0.0 && x.is_finite());
            s1 += x;
            s2 += x * x;
            for (c, b) in cuts.iter().zip(below.iter_mut()) {
                *b += (x < *c) as u64;
            }
        }
        let nf = n as f64;
        let mean = s1 / nf;
        // Var(x) = 1; Var(x^2) = E x^4 - (E x^2)^2 = 24 - 4 = 20
        assert!((mean - 1.0).abs() < 5.0 / nf.sqrt(), "mean {mean}");
        let m2 = s2 / nf;
        assert!((m2 - 2.0).abs() < 5.0 * (20.0 / nf).sqrt(), "E x^2 = {m2}");
        for (c, b) in cuts.iter().zip(below) {
            let p = 1.0 - (-c).exp();
            let se = (p * (1.0 - p) / nf).sqrt();
            let got = b as f64 / nf;
            assert!((got - p).abs() < 5.0 * se, "P(x < {c}) = {got}, exact {p}");
        }
        assert!(below[7] < n as u64, "no draw beyond R");
    }

    /// The same seed gives the same draws on every CPU: the first 100000 draws of seed 42,
    /// their bits folded by FNV-1a, against the value this code gave when written (x86-64,
    /// 2026-12-22). The draws use only the generator's words and `+ - * /` (no platform
    /// `exp`/`ln`, no FMA), so a different value on another machine is a bug, not noise.
    const PINNED: u64 = 0xfb34_72f0_faf9_af17;

    #[test]
    fn the_draws_are_pinned_bit_for_bit() {
        let mut rng = Rng::seed_from_u64(42);
        let mut h: u64 = 0xcbf2_9ce4_8422_2325;
        for _ in 0..100_000 {
            for b in exp1(&mut rng).to_bits().to_le_bytes() {
                h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
            }
        }
        println!("FNV-1a of the first 100000 draws: {h:#018x}");
        assert_eq!(h, PINNED);
    }
}
