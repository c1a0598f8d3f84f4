//! Counter-based seeding: every random stream is a pure function of (seed, labels), so results
//! do not depend on the number of threads or on the order in which blocks are processed.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

mod exponential;
pub use exponential::exp1;

/// The generator used everywhere (fast, 256-bit state, passes BigCrush).
pub type Rng = Xoshiro256PlusPlus;

/// What a stream is for; part of its label so that streams never coincide.
#[derive(Clone, Copy, Debug)]
#[repr(u64)]
pub enum Purpose {
    InitVelocity = 1,
    InitSpin = 2,
    Collisions = 3,
    Mixing = 4,
    Noise = 5,
    Md = 6,
    /// The intruders' initial state, and their kicks and collisions (one stream per block and step).
    IntruderInit = 7,
    Intruders = 8,
}

/// SplitMix64 finaliser: a bijective mix with full avalanche.
#[inline]
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The stream for `(seed, replica, purpose, step, block)`.
pub fn stream(seed: u64, replica: u64, purpose: Purpose, step: u64, block: u64) -> Rng {
    let mut h = mix64(seed);
    for x in [replica, purpose as u64, step, block] {
        h = mix64(h ^ x);
    }
    Rng::seed_from_u64(h)
}

/// `k as f64` for `k < 2^52`, exactly, by placing `k` in the mantissa of `2^52` and subtracting
/// it (both steps exact).
///
/// Why not `as f64`: in the AVX build the conversion instruction (`vcvtsi2sd`) merges its result
/// into a register LLVM picks as if unused, but the collision loop writes it, so every random
/// number waited for the previous collision's arithmetic (a false dependency that serialised
/// consecutive collisions: 44 against 35 ns per collision in the floor loop of
/// `benches/dsmc_throughput.rs`, same run). Integer and float bit operations carry no such
/// dependency; the value is the same to the bit. (rand's own conversions remain in the rare
/// paths of its normal sampler, the ziggurat's wedge and tail.)
#[inline(always)]
pub fn exact_f64(k: u64) -> f64 {
    debug_assert!(k < 1 << 52);
    const TWO52: f64 = (1u64 << 52) as f64;
    f64::from_bits(TWO52.to_bits() | k) - TWO52
}

/// `(w >> 11) * 2^-53`, uniform on `[0, 1)` in steps of `2^-53`, the same value to the bit as
/// the usual `(w >> 11) as f64 * 2^-53`, without an integer-to-float instruction (see
/// [`exact_f64`]): the top 52 bits as the mantissa of a number in `[1, 2)`, minus 1, plus the
/// 53rd bit as `0` or `2^-53` (every step exact).
#[inline(always)]
pub fn unit_f64(w: u64) -> f64 {
    let hi = f64::from_bits(1f64.to_bits() | (w >> 12)) - 1.0;
    let lo = f64::from_bits(((w >> 11) & 1) * (1.0f64 / (1u64 << 53) as f64).to_bits());
    hi + lo
}

/// `k 2^-31 - 1` for a 32-bit `k` (a coordinate uniform on `[-1, 1)` in steps of `2^-31`), the
/// same value to the bit as `k as f64 * 2^-31 - 1.0`, without an integer-to-float instruction
/// (see [`exact_f64`]): `k` as the top of the mantissa of a number in `[2, 4)`, `2 + k 2^-31`,
/// minus 3 (exact: both lie in `[1, 4)`, Sterbenz).
#[inline(always)]
pub fn disc_coordinate(k: u64) -> f64 {
    debug_assert!(k < 1 << 32);
    f64::from_bits(2f64.to_bits() | (k << 20)) - 3.0
}

#[cfg(test)]
mod conversion_tests {
    use super::*;
    use rand::{Rng as _, SeedableRng};

    #[test]
    fn exact_conversions_equal_the_casts() {
        let mut rng = Rng::seed_from_u64(5);
        let edge = [0u64, 1, 2, (1 << 52) - 1, 1 << 51, 12345];
        for k in edge
            .into_iter()
            .chain((0..100_000).map(|_| rng.next_u64() >> 12))
        {
            assert_eq!(exact_f64(k).to_bits(), (k as f64).to_bits(), "k = {k}");
        }
        let words = [0u64, u64::MAX, 1 << 11, 1 << 12, (1 << 11) - 1, 1 << 63];
        for w in words
            .into_iter()
            .chain((0..100_000).map(|_| rng.next_u64()))
        {
            let want = (w >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
            assert_eq!(unit_f64(w).to_bits(), want.to_bits(), "w = {w:#x}");
        }
        let edge = [
            0u64,
            1,
            (1 << 31) - 1,
            1 << 31,
            (1 << 31) + 1,
            (1 << 32) - 1,
        ];
        for k in edge
            .into_iter()
            .chain((0..100_000).map(|_| rng.next_u64() >> 32))
        {
            let want = k as f64 * (1.0 / (1u64 << 31) as f64) - 1.0;
            assert_eq!(disc_coordinate(k).to_bits(), want.to_bits(), "k = {k}");
        }
    }
}
