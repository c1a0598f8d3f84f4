//! One cache block for one step: the exact continuous-time Kac process of its particles.
//!
//! Why this samples the Boltzmann collision integral without bias. The homogeneous Boltzmann
//! equation is the large-N limit of Kac's master equation, in which every pair `(i, j)` of the
//! `N` particles collides at rate `|v_i - v_j| / (N - 1)` (in units where `n g2 pi sigma^2 = 1`),
//! so that each particle collides at the rate `<|v_1 - v_2|>` of the collision integral, and the
//! contact direction has density `|v12 . e|` on the approaching hemisphere. Within a step of
//! length `dt` the particles are split into blocks of `G` (a few thousand, so that a block sits
//! in L2 cache); inside a block the pair rate is `|v_i - v_j| / (G - 1)`, so each particle's
//! collision rate and its partners' distribution are those of the whole gas as long as the block
//! is a random sample of it. The process inside a block is simulated exactly: candidate events
//! form a Poisson process of rate `G g_max / 2` (exponential waiting times, no time step),
//! candidates are uniform pairs, and a candidate is accepted with probability `|v_ij| / g_max`
//! (thinning). `g_max = 2 max_k |v_k - vbar|` bounds every `|v_ij|` by the triangle inequality
//! and is raised at once when a collision produces a faster particle, so it is never exceeded
//! (violations are still counted, to show it). Between steps, particles move between blocks
//! (see `engine.rs`); colliding particles also swap slots, which shuffles each block for free.
//! The only approximation is that partners are drawn from `G - 1` instead of `N - 1` particles
//! for the duration of a step: correlations of relative order `1/G`, which the tests measure
//! against a single block holding the whole gas (the exact Kac process). Displacements are
//! advanced lazily from each particle's last collision, so they are exact too.

use crate::model::{Material, collide_rough, collide_smooth, sample_contact_direction};
use crate::observe::{BlockMoments, Sum};
use crate::rng::Rng;
use rand::{Rng as _, RngExt};
use rand_distr::StandardNormal;

/// Mutable views of one block's particles (spin and tracking slices are empty when off).
pub struct BlockView<'a> {
    pub v: [&'a mut [f64]; 3],
    pub s: [&'a mut [f64]; 3],
    pub x: [&'a mut [f64]; 3],
    pub p: [&'a mut [f64]; 3],
    pub t: &'a mut [f64],
}

impl BlockView<'_> {
    pub fn len(&self) -> usize {
        self.v[0].len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What one block's collision phase reports.
#[derive(Clone, Debug, Default)]
pub struct CollisionStats {
    pub candidates: u64,
    pub collisions: u64,
    pub violations: u64,
    /// Sum of `v^2` of the block at the clock checkpoints `k dt / (len - 1)`.
    pub s2_at: Vec<f64>,
}

#[inline(always)]
fn uniform(rng: &mut Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Exactly uniform index below `n` from an `L`-bit field `bits` (Lemire 2019, for any field
/// width with `1 <= n <= 2^L`): `bits * n` splits into the index (high part) and a remainder;
/// remainders below `2^L mod n` are rejected and replaced by fresh bits, which leaves every index
/// with exactly `floor(2^L / n)` accepted fields. `L + 32 <= 64`, so the product fits in 64 bits.
#[inline(always)]
fn below<const L: u32>(bits: u64, n: u64, rng: &mut Rng) -> usize {
    let mask = (1u64 << L) - 1;
    let mut m = bits * n;
    if (m & mask) < n {
        let threshold = ((1u64 << L) - n) % n;
        while (m & mask) < threshold {
            m = (rng.next_u64() >> (64 - L)) * n;
        }
    }
    (m >> L) as usize
}

/// Width of the acceptance field of a candidate; the rest of the test is drawn only in the
/// rare case (probability `2^-ACC_BITS`) that these bits alone cannot decide it.
const ACC_BITS: u32 = 22;

/// Blocks up to this size draw a whole candidate (pair and acceptance field) from one 64-bit
/// word: 21 + 21 + 22 bits. Larger blocks (a whole small gas) use a second word.
const PACKED_MAX: usize = 1 << 16;

/// A uniform unordered pair of distinct indices below `g` and `ACC_BITS` uniform bits, all
/// independent (disjoint bit fields of uniform words).
#[inline(always)]
fn candidate(rng: &mut Rng, g: usize) -> (usize, usize, u64) {
    let r = rng.next_u64();
    let (i, mut j, acc);
    if g <= PACKED_MAX {
        const F: u64 = (1 << 21) - 1;
        i = below::<21>(r >> 43, g as u64, rng);
        j = below::<21>((r >> ACC_BITS) & F, g as u64 - 1, rng);
        acc = r & ((1 << ACC_BITS) - 1);
    } else {
        i = below::<32>(r >> 32, g as u64, rng);
        j = below::<32>(r & 0xFFFF_FFFF, g as u64 - 1, rng);
        acc = rng.next_u64() >> (64 - ACC_BITS);
    }
    j += (j >= i) as usize;
    (i, j, acc)
}

/// `Gamma(k, 1)` for an integer `k >= 1`: the sum of `k` standard exponentials, by the exact
/// rejection method of Marsaglia & Tsang (2000) — about one normal and one uniform whatever `k`.
#[inline]
fn gamma_int(k: u32, rng: &mut Rng) -> f64 {
    let d = k as f64 - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x: f64 = rng.sample(StandardNormal);
        let v = 1.0 + c * x;
        if v <= 0.0 {
            continue;
        }
        let v = v * v * v;
        let u = uniform(rng);
        let x2 = x * x;
        // the squeeze accepts almost always; the logarithmic test is the exact one
        if u < 1.0 - 0.0331 * x2 * x2 || u.ln() < 0.5 * x2 + d * (1.0 - v + v.ln()) {
            return d * v;
        }
    }
}

/// Binomial(`k`, `p`) for small `k`, by counting uniforms.
fn binomial_small(k: u32, p: f64, rng: &mut Rng) -> u64 {
    (0..k).map(|_| (uniform(rng) < p) as u64).sum()
}

/// Rejected candidates after which the clock is advanced even without a collision, so that a
/// block whose pairs are never accepted (all at rest relative to each other) still ends its step.
const CLOCK_CHUNK: u32 = 64;

/// Moves the clock over a run of `k` candidates (a Gamma(k) / rate waiting time) and counts
/// them; true when the run's last candidate lies beyond `dt`, i.e. the step has ended. The
/// `k - 1` earlier candidates are then uniform on (t, t_last), so those before `dt` are counted
/// by a binomial draw.
#[inline(always)]
fn advance_clock(
    t: &mut f64,
    k: &mut u32,
    rate: f64,
    dt: f64,
    candidates: &mut u64,
    rng: &mut Rng,
) -> bool {
    let tn = *t + gamma_int(*k, rng) / rate;
    if tn >= dt {
        *candidates += binomial_small(*k - 1, (dt - *t) / (tn - *t), rng);
        return true;
    }
    *t = tn;
    *candidates += *k as u64;
    *k = 0;
    false
}

/// Runs the collisions of one block over internal time `dt`. `checkpoints + 1` values of the
/// block's `sum v^2` are recorded at equally spaced times (for the rescaled-time clock).
pub fn collide_block<const SPIN: bool, const TRACK: bool>(
    mat: &Material,
    b: &mut BlockView<'_>,
    start: BlockStart,
    dt: f64,
    checkpoints: usize,
    rng: &mut Rng,
) -> CollisionStats {
    let g = b.len();
    assert!(b.v.iter().all(|a| a.len() == g) && g < u32::MAX as usize);
    assert!(!SPIN || b.s.iter().all(|a| a.len() == g));
    assert!(!TRACK || (b.x.iter().chain(b.p.iter()).all(|a| a.len() == g) && b.t.len() == g));
    let mut st = CollisionStats {
        s2_at: Vec::with_capacity(checkpoints + 1),
        ..Default::default()
    };
    let mut s2 = start.s2;
    if g < 2 {
        st.s2_at.resize(checkpoints + 1, s2);
        return st;
    }
    // |v_i - v_j| <= |v_i| + |v_j| <= 2 max |v|: a majorant of every candidate (the mean
    // velocity is removed every step, so centring on 0 costs nothing in acceptance).
    let mut vmax2 = start.vmax2;
    let mut gmax = 2.0 * vmax2.sqrt() + 1e-300;
    let mut rate = 0.5 * g as f64 * gmax;
    // the acceptance field `acc` stands for U = (acc + V) / 2^ACC_BITS, V uniform in [0, 1)
    let mut unit = gmax * (1.0 / (1u64 << ACC_BITS) as f64);
    let h = dt / checkpoints as f64;
    let mut next_ck = 0usize;
    let mut t = 0.0;
    // Candidates form a Poisson process of rate `rate`, and the state, so the rate, changes only
    // at accepted ones. Candidate times are independent of their pairs and acceptance draws, so
    // the clock need not be drawn per candidate: the time from one event to the next accepted
    // candidate, `k` candidates later, is a sum of `k` exponentials, Gamma(k) / rate, drawn at
    // acceptance. If it lands beyond `dt`, the step ended before that candidate, after only
    // rejected ones (no state change): the candidate is dropped and the step is over. Long runs
    // of rejections advance the clock every CLOCK_CHUNK candidates (Gamma sums add up).
    let mut k = 0u32;
    loop {
        let (i, j, acc) = candidate(rng, g);
        k += 1;
        // SAFETY: `candidate` returns indices below `g`, the common length of every array here.
        let load = |i: usize, j: usize| unsafe {
            (
                [
                    *b.v[0].get_unchecked(i),
                    *b.v[1].get_unchecked(i),
                    *b.v[2].get_unchecked(i),
                ],
                [
                    *b.v[0].get_unchecked(j),
                    *b.v[1].get_unchecked(j),
                    *b.v[2].get_unchecked(j),
                ],
            )
        };
        let (v1, v2) = load(i, j);
        let v12 = [v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]];
        let gg = v12[0] * v12[0] + v12[1] * v12[1] + v12[2] * v12[2];
        // Accept iff U gmax < |v12|. The field's lower end decides a rejection, its upper end an
        // acceptance; in between (rarely) the remaining bits V are drawn: the test stays exact.
        let lo = acc as f64 * unit;
        let accepted = if lo * lo >= gg {
            false
        } else {
            let hi = lo + unit;
            hi * hi <= gg || {
                let u = lo + uniform(rng) * unit;
                u * u < gg
            }
        };
        if !accepted {
            if k == CLOCK_CHUNK && advance_clock(&mut t, &mut k, rate, dt, &mut st.candidates, rng)
            {
                break;
            }
            continue;
        }
        if advance_clock(&mut t, &mut k, rate, dt, &mut st.candidates, rng) {
            break;
        }
        // a candidate beyond the majorant would be accepted whatever U: count it (never seen)
        st.violations += (gg > gmax * gmax) as u64;
        while next_ck <= checkpoints && (next_ck as f64) * h <= t {
            st.s2_at.push(s2);
            next_ck += 1;
        }
        st.collisions += 1;
        // Reload the pair (from L1) rather than keep it live through the candidate loop, where
        // holding six velocities spills registers on every (mostly rejected) candidate.
        let (v1, v2) = load(std::hint::black_box(i), j);
        let v12 = [v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]];
        let gabs = gg.sqrt();
        let e = sample_contact_direction(rng, v12, gabs);
        let (mut a, mut c) = (v1, v2);
        // SAFETY (all unchecked accesses below): `i, j < g`, and with SPIN (TRACK) every spin
        // (tracking) array has length `g`, asserted at the top.
        if SPIN {
            let [sx, sy, sz] = &mut b.s;
            let (sx, sy, sz) = (&mut **sx, &mut **sy, &mut **sz);
            unsafe {
                let mut s1 = [
                    *sx.get_unchecked(i),
                    *sy.get_unchecked(i),
                    *sz.get_unchecked(i),
                ];
                let mut s2v = [
                    *sx.get_unchecked(j),
                    *sy.get_unchecked(j),
                    *sz.get_unchecked(j),
                ];
                collide_rough(mat, e, &mut a, &mut c, &mut s1, &mut s2v);
                // swap slots: particle i moves to slot j and vice versa
                *sx.get_unchecked_mut(j) = s1[0];
                *sy.get_unchecked_mut(j) = s1[1];
                *sz.get_unchecked_mut(j) = s1[2];
                *sx.get_unchecked_mut(i) = s2v[0];
                *sy.get_unchecked_mut(i) = s2v[1];
                *sz.get_unchecked_mut(i) = s2v[2];
            }
        } else {
            collide_smooth(mat, e, &mut a, &mut c);
        }
        if TRACK {
            let bt = &mut *b.t;
            for (xk, pk, (&w1, &w2)) in
                b.x.iter_mut()
                    .zip(b.p.iter_mut())
                    .zip(v1.iter().zip(&v2))
                    .map(|((x, p), w)| (x, p, w))
            {
                unsafe {
                    let xi = *xk.get_unchecked(i) + w1 * (t - *bt.get_unchecked(i));
                    let xj = *xk.get_unchecked(j) + w2 * (t - *bt.get_unchecked(j));
                    *xk.get_unchecked_mut(j) = xi;
                    *xk.get_unchecked_mut(i) = xj;
                    let (pi, pj) = (*pk.get_unchecked(i), *pk.get_unchecked(j));
                    *pk.get_unchecked_mut(i) = pj;
                    *pk.get_unchecked_mut(j) = pi;
                }
            }
            unsafe {
                *bt.get_unchecked_mut(i) = t;
                *bt.get_unchecked_mut(j) = t;
            }
        }
        unsafe {
            *b.v[0].get_unchecked_mut(j) = a[0];
            *b.v[1].get_unchecked_mut(j) = a[1];
            *b.v[2].get_unchecked_mut(j) = a[2];
            *b.v[0].get_unchecked_mut(i) = c[0];
            *b.v[1].get_unchecked_mut(i) = c[1];
            *b.v[2].get_unchecked_mut(i) = c[2];
        }
        let (a2, c2) = (
            a[0] * a[0] + a[1] * a[1] + a[2] * a[2],
            c[0] * c[0] + c[1] * c[1] + c[2] * c[2],
        );
        s2 += (a2 + c2) - gg_sum(v1, v2);
        let m2 = a2.max(c2);
        if m2 > vmax2 {
            vmax2 = m2;
            gmax = 2.0 * vmax2.sqrt();
            rate = 0.5 * g as f64 * gmax;
            unit = gmax * (1.0 / (1u64 << ACC_BITS) as f64);
        }
    }
    st.s2_at.resize(checkpoints + 1, s2);
    st
}

#[inline(always)]
fn gg_sum(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) + (b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
}

/// The block's `sum v^2` and `max v^2` when its collisions start.
#[derive(Clone, Copy, Debug, Default)]
pub struct BlockStart {
    pub s2: f64,
    pub vmax2: f64,
}

/// What the opening pass of a step reports.
#[derive(Clone, Copy, Debug, Default)]
pub struct Prepared {
    /// Moments of the state after the transform and before the kick.
    pub moments: BlockMoments,
    pub kick: [f64; 3],
    pub start: BlockStart,
}

/// Compensated sums by Knuth's branch-free TwoSum, in `L` independent lanes: every addition's
/// rounding error is recovered exactly and accumulated in `lo`, the same error-free scheme (and
/// accuracy) as the Neumaier sum of `observe::Sum`, but without its data-dependent branch and
/// with lanes the compiler can put side by side in SIMD registers (two particles at a time).
#[derive(Clone, Copy)]
struct TwoSum<const L: usize> {
    hi: [f64; L],
    lo: [f64; L],
}

impl<const L: usize> Default for TwoSum<L> {
    fn default() -> Self {
        TwoSum {
            hi: [0.0; L],
            lo: [0.0; L],
        }
    }
}

impl<const L: usize> TwoSum<L> {
    #[inline(always)]
    fn add(&mut self, x: [f64; L]) {
        for l in 0..L {
            let s = self.hi[l] + x[l];
            let xv = s - self.hi[l];
            let err = (self.hi[l] - (s - xv)) + (x[l] - xv);
            self.hi[l] = s;
            self.lo[l] += err;
        }
    }
    /// The lanes merged into one `Sum` (which keeps the compensation).
    fn sum(self) -> Sum {
        let mut s = Sum::exact(self.hi[0]);
        for l in 1..L {
            s.add(self.hi[l]);
        }
        for l in 0..L {
            s.add(self.lo[l]);
        }
        s
    }
}

/// Lanes of the opening pass: particles `i` and `i + 1` side by side.
const LANES: usize = 2;
type Lanes = [f64; LANES];

#[inline(always)]
fn lanes(f: impl Fn(usize) -> f64) -> Lanes {
    std::array::from_fn(f)
}

/// The moment sums of [`BlockMoments`], accumulated with [`TwoSum`].
#[derive(Clone, Copy, Default)]
struct MomentAcc {
    v: [TwoSum<LANES>; 3],
    v2: TwoSum<LANES>,
    v4: TwoSum<LANES>,
    s2: TwoSum<LANES>,
    s4: TwoSum<LANES>,
    v2s2: TwoSum<LANES>,
    vs2: TwoSum<LANES>,
}

impl MomentAcc {
    /// Translational moments; `v2 = |v|^2`.
    #[inline(always)]
    fn add_v(&mut self, v: [Lanes; 3], v2: Lanes) {
        for k in 0..3 {
            self.v[k].add(v[k]);
        }
        self.v2.add(v2);
        self.v4.add(lanes(|l| v2[l] * v2[l]));
    }
    #[inline(always)]
    fn add_s(&mut self, v: [Lanes; 3], v2: Lanes, s: [Lanes; 3]) {
        let s2 = lanes(|l| s[0][l] * s[0][l] + s[1][l] * s[1][l] + s[2][l] * s[2][l]);
        let vs = lanes(|l| v[0][l] * s[0][l] + v[1][l] * s[1][l] + v[2][l] * s[2][l]);
        self.s2.add(s2);
        self.s4.add(lanes(|l| s2[l] * s2[l]));
        self.v2s2.add(lanes(|l| v2[l] * s2[l]));
        self.vs2.add(lanes(|l| vs[l] * vs[l]));
    }
    fn moments(&self, n: usize) -> BlockMoments {
        BlockMoments {
            n: n as f64,
            v: self.v.map(TwoSum::sum),
            v2: self.v2.sum(),
            v4: self.v4.sum(),
            s2: self.s2.sum(),
            s4: self.s4.sum(),
            v2s2: self.v2s2.sum(),
            vs2: self.vs2.sum(),
        }
    }
}

/// The opening pass of a step, fused into one sweep of the block: the transform
/// `v <- lambda (v - shift)`, `s <- lambda s`; the moments; the (half-)kick of standard deviation
/// `kick.0` per component; and the majorant data for the collisions.
pub fn prepare_block<const SPIN: bool>(
    b: &mut BlockView<'_>,
    lambda: f64,
    shift: [f64; 3],
    kick: Option<(f64, &mut Rng)>,
) -> Prepared {
    let mut p = Prepared::default();
    let mut acc = MomentAcc::default();
    let mut kick = kick;
    let n = b.len();
    let [vx, vy, vz] = &mut b.v;
    let vv = [&mut vx[..n], &mut vy[..n], &mut vz[..n]];
    let ss = if SPIN {
        let [sx, sy, sz] = &mut b.s;
        [&mut sx[..n], &mut sy[..n], &mut sz[..n]]
    } else {
        [&mut [][..], &mut [][..], &mut [][..]]
    };
    // LANES particles at a time; a short last group is padded with particles at rest, whose
    // terms are exact zeros (and which are neither stored nor kicked).
    let mut group =
        |v, s, m| prepare_group::<SPIN>(&mut acc, &mut p, v, s, m, lambda, shift, &mut kick);
    let full = n - n % LANES;
    for i0 in (0..full).step_by(LANES) {
        let load = |a: &[f64]| -> Lanes { a[i0..i0 + LANES].try_into().unwrap() };
        let v = [load(vv[0]), load(vv[1]), load(vv[2])];
        let s = if SPIN {
            [load(ss[0]), load(ss[1]), load(ss[2])]
        } else {
            [[0.0; LANES]; 3]
        };
        let (v, s) = group(v, s, LANES);
        for k in 0..3 {
            vv[k][i0..i0 + LANES].copy_from_slice(&v[k]);
            if SPIN {
                ss[k][i0..i0 + LANES].copy_from_slice(&s[k]);
            }
        }
    }
    for i in full..n {
        let pad = |a: &[f64]| -> Lanes { lanes(|l| if l == 0 { a[i] } else { 0.0 }) };
        let v = [pad(vv[0]), pad(vv[1]), pad(vv[2])];
        let s = if SPIN {
            [pad(ss[0]), pad(ss[1]), pad(ss[2])]
        } else {
            [[0.0; LANES]; 3]
        };
        let (v, s) = group(v, s, 1);
        for k in 0..3 {
            vv[k][i] = v[k][0];
            if SPIN {
                ss[k][i] = s[k][0];
            }
        }
    }
    p.moments = acc.moments(n);
    p
}

/// One group of `LANES` particles of [`prepare_block`], of which the first `m` are real.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn prepare_group<const SPIN: bool>(
    acc: &mut MomentAcc,
    p: &mut Prepared,
    v: [Lanes; 3],
    s: [Lanes; 3],
    m: usize,
    lambda: f64,
    shift: [f64; 3],
    kick: &mut Option<(f64, &mut Rng)>,
) -> ([Lanes; 3], [Lanes; 3]) {
    let mut v: [Lanes; 3] = std::array::from_fn(|k| {
        lanes(|l| {
            if l < m {
                lambda * (v[k][l] - shift[k])
            } else {
                0.0
            }
        })
    });
    let mut v2 = lanes(|l| v[0][l] * v[0][l] + v[1][l] * v[1][l] + v[2][l] * v[2][l]);
    acc.add_v(v, v2);
    let s: [Lanes; 3] = std::array::from_fn(|k| lanes(|l| lambda * s[k][l]));
    if SPIN {
        acc.add_s(v, v2, s);
    }
    if let Some((sd, rng)) = kick.as_mut() {
        for l in 0..m {
            for k in 0..3 {
                let z: f64 = rng.sample(StandardNormal);
                let dv = *sd * z;
                v[k][l] += dv;
                p.kick[k] += dv;
            }
            v2[l] = v[0][l] * v[0][l] + v[1][l] * v[1][l] + v[2][l] * v[2][l];
        }
    }
    for l in 0..m {
        p.start.s2 += v2[l];
        p.start.vmax2 = p.start.vmax2.max(v2[l]);
    }
    (v, s)
}
