//! Counter-based seeding: every random stream is a pure function of (seed, labels), so results
//! do not depend on the number of threads or on the order in which blocks are processed.

use rand::SeedableRng;
use rand_xoshiro::Xoshiro256PlusPlus;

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
