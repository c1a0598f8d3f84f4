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
//! (see `exchange.rs`); colliding particles also swap slots, which shuffles each block for free.
//! The only approximation is that partners are drawn from `G - 1` instead of `N - 1` particles
//! for the duration of a step: correlations of relative order `1/G`, which the tests measure
//! against a single block holding the whole gas (the exact Kac process). Displacements are
//! exact too: during a step each particle's `x` holds `x(t) - v t`, its displacement
//! extrapolated back to the step's start along its current velocity, which stays constant
//! between its collisions; a collision at time `t` that changes `v` to `v'` adds `(v - v') t`,
//! and the closing pass of the step (`step.rs`) restores `x(dt) = x + v dt`.

use crate::model::{Material, collide_rough, collide_smooth, sample_contact_direction, vec3};
use crate::observe::{BlockMoments, Sum};
use crate::rng::{Rng, exact_f64, unit_f64};
use rand::Rng as _;
use rand_distr::{Distribution, StandardNormal};

/// Mutable views of one block's particles (spin and tracking slices are empty when off).
pub struct BlockView<'a> {
    pub v: [&'a mut [f64]; 3],
    pub s: [&'a mut [f64]; 3],
    pub x: [&'a mut [f64]; 3],
    pub p: [&'a mut [f64]; 3],
    /// Velocity-autocorrelation origins (empty unless measured; they travel like `p`).
    pub u: [&'a mut [f64]; 3],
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
    unit_f64(rng.next_u64())
}

/// Exactly uniform index below `n` from an `L`-bit field `bits` (Lemire 2019, for any field
/// width with `1 <= n <= 2^L`): `bits * n` splits into the index (high part) and a remainder;
/// remainders below `2^L mod n` are rejected and replaced by fresh bits, which leaves every index
/// with exactly `floor(2^L / n)` accepted fields. `L + 32 <= 64`, so the product fits in 64 bits.
#[inline(always)]
pub(super) fn below<const L: u32>(bits: u64, n: u64, rng: &mut Rng) -> usize {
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
pub(super) const ACC_BITS: u32 = 22;

/// Blocks up to this size draw a whole candidate (pair and acceptance field) from one 64-bit
/// word: 21 + 21 + 22 bits. Larger blocks (a whole small gas) use a second word.
const PACKED_MAX: usize = 1 << 16;

/// A uniform unordered pair of distinct indices below `g` and `ACC_BITS` uniform bits, all
/// independent (disjoint bit fields of uniform words). `PACKED` needs `g <= PACKED_MAX`.
#[inline(always)]
fn candidate<const PACKED: bool>(rng: &mut Rng, g: usize) -> (usize, usize, u64) {
    let r = rng.next_u64();
    let (i, mut j, acc);
    let (n1, n2) = (g as u64, g as u64 - 1);
    if PACKED {
        const F: u64 = (1 << 21) - 1;
        let (fi, fj) = (r >> 43, (r >> ACC_BITS) & F);
        let (mi, mj) = (fi * n1, fj * n2);
        // one branch for both fields: only a remainder below `n` can need Lemire's rejection
        if ((mi & F) < n1) | ((mj & F) < n2) {
            i = below::<21>(fi, n1, rng);
            j = below::<21>(fj, n2, rng);
        } else {
            i = (mi >> 21) as usize;
            j = (mj >> 21) as usize;
        }
        acc = r & ((1 << ACC_BITS) - 1);
    } else {
        i = below::<32>(r >> 32, n1, rng);
        j = below::<32>(r & 0xFFFF_FFFF, n2, rng);
        acc = rng.next_u64() >> (64 - ACC_BITS);
    }
    j += (j >= i) as usize;
    (i, j, acc)
}

/// `Gamma(k, 1)` for an integer `k >= 1`: the sum of `k` standard exponentials, by the exact
/// rejection method of Marsaglia & Tsang (2000) — about one normal and one uniform whatever `k`.
#[inline(always)]
fn gamma_int(k: u32, rng: &mut Rng) -> f64 {
    let d = exact_f64(k as u64) - 1.0 / 3.0;
    let c = 1.0 / (9.0 * d).sqrt();
    loop {
        let x: f64 = StandardNormal.sample(rng);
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
#[inline(always)]
pub fn collide_block<const SPIN: bool, const TRACK: bool>(
    mat: &Material,
    b: &mut BlockView<'_>,
    start: BlockStart,
    dt: f64,
    checkpoints: usize,
    rng: &mut Rng,
) -> CollisionStats {
    collide_block_with::<SPIN, TRACK, false, _>(
        mat,
        b,
        start,
        dt,
        checkpoints,
        rng,
        &mut NoSpectator,
    )
}

/// What runs beside a block's gas in the same time, reading the gas and never changing it: the
/// intruders of `super::intruder`, whose collision partners are the block's gas particles at
/// the instant of each collision. The gas's state is constant between two of its collisions,
/// so the block calls [`Spectator::advance`] once per gas collision, for the interval that
/// ends there, and once for the rest of the step.
pub trait Spectator {
    /// Advances over `[t_from, t_to)`, during which the block's gas is constant: `g` particles
    /// whose velocities (spins, when carried) are read through `v` (`s`), `vmax2` bounding
    /// every `|v|^2`.
    ///
    /// # Safety
    /// `v` (and `s`, when the spectator reads spins) must be valid for reads of `g` elements and
    /// not written during the call.
    unsafe fn advance(
        &mut self,
        t_from: f64,
        t_to: f64,
        v: [*const f64; 3],
        s: [*const f64; 3],
        g: usize,
        vmax2: f64,
    );
}

/// No spectator: the gas alone (compiled to nothing).
pub struct NoSpectator;

impl Spectator for NoSpectator {
    #[inline(always)]
    unsafe fn advance(
        &mut self,
        _: f64,
        _: f64,
        _: [*const f64; 3],
        _: [*const f64; 3],
        _: usize,
        _: f64,
    ) {
    }
}

/// [`collide_block`], with (`VACF`) the velocity-autocorrelation origins `u` carried along:
/// colliding particles swap slots, so their `u` swap too (the only cost of the VACF in the
/// collision loop: three loads and stores per particle, like `p`; compiled out without it).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn collide_block_with<const SPIN: bool, const TRACK: bool, const VACF: bool, H: Spectator>(
    mat: &Material,
    b: &mut BlockView<'_>,
    start: BlockStart,
    dt: f64,
    checkpoints: usize,
    rng: &mut Rng,
    spectator: &mut H,
) -> CollisionStats {
    let g = b.len();
    assert!(b.v.iter().all(|a| a.len() == g) && g < u32::MAX as usize);
    assert!(!SPIN || b.s.iter().all(|a| a.len() == g));
    assert!(!TRACK || (b.x.iter().chain(b.p.iter()).all(|a| a.len() == g)));
    assert!(!VACF || (TRACK && b.u.iter().all(|a| a.len() == g)));
    let mut st = CollisionStats {
        s2_at: Vec::with_capacity(checkpoints + 1),
        ..Default::default()
    };
    if g < 2 {
        st.s2_at.resize(checkpoints + 1, start.s2);
        let v = vec3::each(|k| b.v[k].as_ptr());
        let s = vec3::each(|k| b.s[k].as_ptr());
        // SAFETY: the block's own slices, not written during the call
        unsafe { spectator.advance(0.0, dt, v, s, g, start.vmax2) };
        return st;
    }
    // SAFETY (of every access through these pointers in `run`): they come from distinct `&mut`
    // slices borrowed for the whole call, every index used is below `g`, and with SPIN (TRACK)
    // every spin (tracking; with VACF also `u`) slice has length `g` (asserted above); the slices themselves are
    // not touched while the pointers are in use.
    let ptrs = Ptrs {
        v: vec3::each(|k| b.v[k].as_mut_ptr()),
        s: vec3::each(|k| b.s[k].as_mut_ptr()),
        x: vec3::each(|k| b.x[k].as_mut_ptr()),
        p: vec3::each(|k| b.p[k].as_mut_ptr()),
        u: vec3::each(|k| b.u[k].as_mut_ptr()),
    };
    let s2 = if g <= PACKED_MAX {
        unsafe {
            run::<SPIN, TRACK, VACF, true, H>(
                mat,
                &ptrs,
                g,
                start,
                dt,
                checkpoints,
                rng,
                &mut st,
                spectator,
            )
        }
    } else {
        unsafe {
            run::<SPIN, TRACK, VACF, false, H>(
                mat,
                &ptrs,
                g,
                start,
                dt,
                checkpoints,
                rng,
                &mut st,
                spectator,
            )
        }
    };
    st.s2_at.resize(checkpoints + 1, s2);
    st
}

/// Base pointers of a block's arrays, held in locals so that the collision loop does not reload
/// them from the [`BlockView`].
struct Ptrs {
    v: [*mut f64; 3],
    s: [*mut f64; 3],
    x: [*mut f64; 3],
    p: [*mut f64; 3],
    u: [*mut f64; 3],
}

/// The collision loop of [`collide_block`] (`PACKED`: candidates from one word); returns the
/// final `sum v^2`.
///
/// # Safety
/// Every pointer of `ptrs` must be valid for reads and writes of `g` elements (the spin ones
/// with SPIN, the tracking ones with TRACK, `u` with VACF), the arrays must not overlap, and nothing else may
/// access them during the call.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn run<
    const SPIN: bool,
    const TRACK: bool,
    const VACF: bool,
    const PACKED: bool,
    H: Spectator,
>(
    mat: &Material,
    ptrs: &Ptrs,
    g: usize,
    start: BlockStart,
    dt: f64,
    checkpoints: usize,
    rng: &mut Rng,
    st: &mut CollisionStats,
    spectator: &mut H,
) -> f64 {
    let Ptrs { v, s, x, p, u } = *ptrs;
    // SAFETY: the caller's contract; `i < g` wherever these are called.
    let ld = |a: [*mut f64; 3], i: usize| unsafe { [*a[0].add(i), *a[1].add(i), *a[2].add(i)] };
    let sto = |a: [*mut f64; 3], i: usize, w: [f64; 3]| unsafe {
        *a[0].add(i) = w[0];
        *a[1].add(i) = w[1];
        *a[2].add(i) = w[2];
    };
    let mut s2 = start.s2;
    // |v_i - v_j| <= |v_i| + |v_j| <= 2 max |v|: a majorant of every candidate (the mean
    // velocity is removed every step, so centring on 0 costs nothing in acceptance).
    let mut vmax2 = start.vmax2;
    let mut gmax = 2.0 * vmax2.sqrt() + 1e-300;
    let mut gmax2 = gmax * gmax;
    let mut rate = 0.5 * g as f64 * gmax;
    // the acceptance field `acc` stands for U = (acc + V) / 2^ACC_BITS, V uniform in [0, 1)
    let mut unit = gmax * (1.0 / (1u64 << ACC_BITS) as f64);
    // An infinite speed (a non-finite state: the step's guard reports it) would make every
    // waiting time 0 and the step endless: it ends the step at once instead (without the
    // spectator, which would meet the same infinity).
    if rate == f64::INFINITY {
        return s2;
    }
    let h = dt / checkpoints as f64;
    // the next checkpoint, and its time (infinite once all are recorded)
    let ck_time = |n: usize| {
        if n <= checkpoints {
            exact_f64(n as u64) * h
        } else {
            f64::INFINITY
        }
    };
    let mut next_ck = 0usize;
    let mut t_ck = ck_time(0);
    let mut t = 0.0;
    // Candidates form a Poisson process of rate `rate`, and the state, so the rate, changes only
    // at accepted ones. Candidate times are independent of their pairs and acceptance draws, so
    // the clock need not be drawn per candidate: the time from one event to the next accepted
    // candidate, `k` candidates later, is a sum of `k` exponentials, Gamma(k) / rate, drawn at
    // acceptance. If it lands beyond `dt`, the step ended before that candidate, after only
    // rejected ones (no state change): the candidate is dropped and the step is over. Long runs
    // of rejections advance the clock every CLOCK_CHUNK candidates (Gamma sums add up).
    let mut k = 0u32;
    let (mut cands, mut colls, mut viols) = (0u64, 0u64, 0u64);
    // the time of the gas's last change (the spectator's interval starts there)
    let mut t_last = 0.0;
    let (vr, sr) = (
        vec3::each(|k| v[k] as *const f64),
        vec3::each(|k| s[k] as *const f64),
    );
    'step: loop {
        // the candidates up to the next accepted one (the inner loop, run ~4 times per collision)
        let (i, j, gg) = loop {
            let (i, j, acc) = candidate::<PACKED>(rng, g);
            k += 1;
            let (v1, v2) = (ld(v, i), ld(v, j));
            let v12 = [v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]];
            let gg = v12[0] * v12[0] + v12[1] * v12[1] + v12[2] * v12[2];
            // Accept iff U gmax < |v12|. The field's lower end decides a rejection, its upper
            // end an acceptance; in between (rarely) the remaining bits V are drawn: the test
            // stays exact.
            let lo = exact_f64(acc) * unit;
            let accepted = if lo * lo >= gg {
                false
            } else {
                let hi = lo + unit;
                hi * hi <= gg || {
                    let u = lo + uniform(rng) * unit;
                    u * u < gg
                }
            };
            if accepted {
                break (i, j, gg);
            }
            if k == CLOCK_CHUNK && advance_clock(&mut t, &mut k, rate, dt, &mut cands, rng) {
                break 'step;
            }
        };
        if advance_clock(&mut t, &mut k, rate, dt, &mut cands, rng) {
            break;
        }
        // SAFETY: the block's arrays (the caller's contract), not written during the call
        unsafe { spectator.advance(t_last, t, vr, sr, g, vmax2) };
        t_last = t;
        // a candidate beyond the majorant would be accepted whatever U: count it (never seen)
        viols += (gg > gmax2) as u64;
        while t_ck <= t {
            st.s2_at.push(s2);
            next_ck += 1;
            t_ck = ck_time(next_ck);
        }
        colls += 1;
        // Reload the pair (from L1) rather than keep it live through the candidate loop, where
        // holding six velocities spills registers on every (mostly rejected) candidate.
        let (v1, v2) = (ld(v, std::hint::black_box(i)), ld(v, j));
        let v12 = [v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]];
        let gabs = gg.sqrt();
        let e = sample_contact_direction(rng, v12, gabs);
        let (mut a, mut c) = (v1, v2);
        // particles i and j swap slots as they collide: i moves to slot j and vice versa
        if SPIN {
            let (mut s1, mut s2v) = (ld(s, i), ld(s, j));
            collide_rough(mat, e, &mut a, &mut c, &mut s1, &mut s2v);
            sto(s, j, s1);
            sto(s, i, s2v);
        } else {
            collide_smooth(mat, e, &mut a, &mut c);
        }
        if TRACK {
            // `x - v t` is continuous at the collision: `x' = x + (v - v') t`, where the change
            // of `v` is opposite for the two particles (momentum is conserved; up to rounding)
            let d: [f64; 3] = vec3::each(|k| (v1[k] - a[k]) * t);
            let (x1, x2) = (ld(x, i), ld(x, j));
            let xi: [f64; 3] = vec3::each(|k| x1[k] + d[k]);
            let xj: [f64; 3] = vec3::each(|k| x2[k] - d[k]);
            sto(x, j, xi);
            sto(x, i, xj);
            let (p1, p2) = (ld(p, i), ld(p, j));
            sto(p, i, p2);
            sto(p, j, p1);
            if VACF {
                let (u1, u2) = (ld(u, i), ld(u, j));
                sto(u, i, u2);
                sto(u, j, u1);
            }
        }
        sto(v, j, a);
        sto(v, i, c);
        let (a2, c2) = (
            a[0] * a[0] + a[1] * a[1] + a[2] * a[2],
            c[0] * c[0] + c[1] * c[1] + c[2] * c[2],
        );
        // |a|^2 + |c|^2 = (|a + c|^2 + |a - c|^2) / 2 and a + c = v1 + v2 (momentum; up to
        // rounding), so the pair's v^2 changes by (|a - c|^2 - |v1 - v2|^2) / 2
        let ac = [a[0] - c[0], a[1] - c[1], a[2] - c[2]];
        s2 += 0.5 * ((ac[0] * ac[0] + ac[1] * ac[1] + ac[2] * ac[2]) - gg);
        let m2 = a2.max(c2);
        if m2 > vmax2 {
            vmax2 = m2;
            gmax = 2.0 * vmax2.sqrt();
            gmax2 = gmax * gmax;
            rate = 0.5 * g as f64 * gmax;
            unit = gmax * (1.0 / (1u64 << ACC_BITS) as f64);
            if rate == f64::INFINITY {
                break;
            }
        }
    }
    if rate < f64::INFINITY {
        // SAFETY: as above
        unsafe { spectator.advance(t_last, dt, vr, sr, g, vmax2) };
    }
    st.candidates += cands;
    st.collisions += colls;
    st.violations += viols;
    s2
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
/// in lanes side by side in SIMD registers. It adds up the plain partial sums of [`CHUNK`]s.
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

/// Lanes of the opening pass: particles `i .. i + 4` side by side (one AVX register; two SSE
/// registers in the baseline build, the same arithmetic). Four lanes instead of two: the opening
/// pass 25.5 -> 23.0 ns per collision at N = 1e5 (same-run A/B, best of 8).
const LANES: usize = 4;
// the tail of a chunk is handled as one group of 1, 2 or 3 lanes (`prepare_runs`)
const _: () = assert!(LANES == 4);
type Lanes = [f64; LANES];

#[inline(always)]
fn lanes(f: impl Fn(usize) -> f64) -> Lanes {
    // not `std::array::from_fn`: see `vec3::each`
    [f(0), f(1), f(2), f(3)]
}

/// Particles of the opening pass whose moment terms are summed plainly before the partial sums
/// enter the compensated accumulators: `CHUNK / LANES = 16` terms per lane.
///
/// Error bound: a plain sum of `k` terms carries a rounding error of at most `(k - 1) u` times
/// the sum of their magnitudes (`u = 2^-53`); the [`TwoSum`] additions that follow are
/// error-free. So every block sum (and, with the compensated merge across blocks, every sum over
/// the whole gas) is within `15 u < 1.7e-15` of the exact sum, relative to the sum of the
/// magnitudes of its terms: `1.7e-15` relative for the positive moments (`v^2, v^4, ...`) and
/// `1.7e-15 sum |v|` absolute for the momentum. The compensated sums of every term cost about
/// four times as many instructions for a precision no observable can use.
const CHUNK: usize = 64;

/// The moment sums of [`BlockMoments`]: chunks' plain partial sums, accumulated with [`TwoSum`].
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

/// Plain per-lane sums of one chunk, in the order of [`MomentAcc`].
#[derive(Clone, Copy, Default)]
struct Partial {
    v: [Lanes; 3],
    v2: Lanes,
    v4: Lanes,
    s2: Lanes,
    s4: Lanes,
    v2s2: Lanes,
    vs2: Lanes,
    /// Lane-wise `max |v|^2`.
    vmax2: Lanes,
}

impl MomentAcc {
    fn add(&mut self, p: &Partial, spin: bool) {
        for k in 0..3 {
            self.v[k].add(p.v[k]);
        }
        self.v2.add(p.v2);
        self.v4.add(p.v4);
        if spin {
            self.s2.add(p.s2);
            self.s4.add(p.s4);
            self.v2s2.add(p.v2s2);
            self.vs2.add(p.vs2);
        }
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

#[inline(always)]
fn add_lanes(a: &mut Lanes, x: Lanes) {
    for l in 0..LANES {
        a[l] += x[l];
    }
}

/// Transforms `LANES` particles (`v <- lambda (v - shift)`, `s <- lambda s`) and adds their
/// moment terms to `p`. Lanes beyond `m` are padding: their terms are exact zeros.
#[inline(always)]
fn group<const SPIN: bool>(
    p: &mut Partial,
    v: [Lanes; 3],
    s: [Lanes; 3],
    m: usize,
    lambda: f64,
    shift: [f64; 3],
) -> ([Lanes; 3], [Lanes; 3]) {
    let v: [Lanes; 3] = vec3::each(|k| {
        lanes(|l| {
            if l < m {
                lambda * (v[k][l] - shift[k])
            } else {
                0.0
            }
        })
    });
    let v2 = lanes(|l| v[0][l] * v[0][l] + v[1][l] * v[1][l] + v[2][l] * v[2][l]);
    for k in 0..3 {
        add_lanes(&mut p.v[k], v[k]);
    }
    add_lanes(&mut p.v2, v2);
    add_lanes(&mut p.v4, lanes(|l| v2[l] * v2[l]));
    // a plain comparison (one instruction; a NaN never raises the majorant: the guard reports it)
    p.vmax2 = lanes(|l| {
        if v2[l] > p.vmax2[l] {
            v2[l]
        } else {
            p.vmax2[l]
        }
    });
    let s: [Lanes; 3] = vec3::each(|k| lanes(|l| lambda * s[k][l]));
    if SPIN {
        let s2 = lanes(|l| s[0][l] * s[0][l] + s[1][l] * s[1][l] + s[2][l] * s[2][l]);
        let vs = lanes(|l| v[0][l] * s[0][l] + v[1][l] * s[1][l] + v[2][l] * s[2][l]);
        add_lanes(&mut p.s2, s2);
        add_lanes(&mut p.s4, lanes(|l| s2[l] * s2[l]));
        add_lanes(&mut p.v2s2, lanes(|l| v2[l] * s2[l]));
        add_lanes(&mut p.vs2, lanes(|l| vs[l] * vs[l]));
    }
    (v, s)
}

/// The opening pass of a step, one sweep of the block in place: the transform
/// `v <- lambda (v - shift)`, `s <- lambda s`; the moments; the (half-)kick of standard deviation
/// `kick.0` per component; and the majorant data for the collisions.
#[inline(always)]
pub fn prepare_block<const SPIN: bool>(
    b: &mut BlockView<'_>,
    lambda: f64,
    shift: [f64; 3],
    kick: Option<(f64, &mut Rng)>,
) -> Prepared {
    let n = b.len();
    // SAFETY: one run, the block's own elements read where they are written
    unsafe { prepare_runs::<SPIN>(b, 1, |_| (n, None), lambda, shift, kick) }
}

/// Base pointers of a block's velocity and spin arrays (`v0 v1 v2 s0 s1 s2`; the spin ones are
/// those of empty slices without SPIN).
#[inline(always)]
fn block_ptrs<const SPIN: bool>(b: &mut BlockView<'_>) -> [*mut f64; 6] {
    let [v0, v1, v2] = &mut b.v;
    let [s0, s1, s2] = &mut b.s;
    [v0, v1, v2, s0, s1, s2].map(|a| a.as_mut_ptr())
}

/// `M <= LANES` particles of a run from its element `i`: read from `src` at `at + i ..` (`at`:
/// the run's offset in the block when `src` is the block's own base, else 0), transformed,
/// their moment terms added to `part`, written to the block's slots from `pos + i`.
///
/// # Safety
/// `src` valid for reads of elements `at + i .. at + i + M`, `dst` for writes of
/// `pos + i .. pos + i + M` (spins only with SPIN), either disjoint or the same elements.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
unsafe fn transform<const SPIN: bool, const M: usize>(
    src: [*const f64; 6],
    dst: [*mut f64; 6],
    i: usize,
    at: usize,
    pos: usize,
    part: &mut Partial,
    lambda: f64,
    shift: [f64; 3],
) {
    let ld = |a: *const f64| -> Lanes {
        lanes(|l| {
            if l < M {
                unsafe { *a.add(at + i + l) }
            } else {
                0.0
            }
        })
    };
    let v = [ld(src[0]), ld(src[1]), ld(src[2])];
    let s = if SPIN {
        [ld(src[3]), ld(src[4]), ld(src[5])]
    } else {
        [[0.0; LANES]; 3]
    };
    let (v, s) = group::<SPIN>(part, v, s, M, lambda, shift);
    for k in 0..3 {
        for l in 0..M {
            unsafe {
                *dst[k].add(pos + i + l) = v[k][l];
                if SPIN {
                    *dst[3 + k].add(pos + i + l) = s[k][l];
                }
            }
        }
    }
}

/// [`prepare_block`] reading the block's velocities and spins from elsewhere: the block is the
/// concatenation of `runs` runs, run `k` being `run(k) = (len, pointers)`, `len` particles read
/// from `pointers` (`v0 v1 v2 s0 s1 s2`; `None`: the block's own slots, in place) and written,
/// transformed, to the block's next `len` slots. Fused into the exchange between blocks, the
/// transform and the moments are computed on the values while they stream in from memory,
/// instead of in a second sweep over the block.
///
/// # Safety
/// The runs' lengths must add up to the block's length; each run's pointers must be valid for
/// reads of `len` elements (the spin ones only with SPIN) and not overlap the block's arrays.
#[inline(always)]
pub unsafe fn prepare_runs<const SPIN: bool>(
    b: &mut BlockView<'_>,
    runs: usize,
    run: impl Fn(usize) -> (usize, Option<[*const f64; 6]>),
    lambda: f64,
    shift: [f64; 3],
    kick: Option<(f64, &mut Rng)>,
) -> Prepared {
    let mut p = Prepared::default();
    let mut acc = MomentAcc::default();
    let mut kick = kick;
    let n = b.len();
    assert!(b.v.iter().all(|a| a.len() == n));
    assert!(!SPIN || b.s.iter().all(|a| a.len() == n));
    let dst = block_ptrs::<SPIN>(b);
    let mut vmax2 = 0.0f64;
    let mut pos = 0;
    for r in 0..runs {
        let (len, src) = run(r);
        assert!(pos + len <= n, "the runs overfill the block");
        // in place: read through the same pointers that write (offset like the writes)
        let (src, at) = match src {
            Some(src) => (src, 0),
            None => (dst.map(|a| a as *const f64), pos),
        };
        let mut c0 = 0;
        while c0 < len {
            let c1 = (c0 + CHUNK).min(len);
            let mut part = Partial::default();
            let full = c1 - (c1 - c0) % LANES;
            // SAFETY (of every `transform` below): the caller's contract for `src`; `pos + len <= n`, the length
            // of the block's arrays (asserted); spins only with SPIN
            for i in (c0..full).step_by(LANES) {
                unsafe { transform::<SPIN, LANES>(src, dst, i, at, pos, &mut part, lambda, shift) };
            }
            // the chunk's last `c1 - full < LANES` particles as one group, so that no lane sums
            // more than `CHUNK / LANES` terms (the error bound of CHUNK)
            let (i, pt) = (full, &mut part);
            match c1 - full {
                0 => {}
                1 => unsafe { transform::<SPIN, 1>(src, dst, i, at, pos, pt, lambda, shift) },
                2 => unsafe { transform::<SPIN, 2>(src, dst, i, at, pos, pt, lambda, shift) },
                _ => unsafe { transform::<SPIN, 3>(src, dst, i, at, pos, pt, lambda, shift) },
            }
            acc.add(&part, SPIN);
            vmax2 = part.vmax2.iter().fold(vmax2, |a, &x| a.max(x));
            c0 = c1;
        }
        pos += len;
    }
    assert_eq!(pos, n, "the runs must fill the block");
    let [vx, vy, vz] = &mut b.v;
    let vv = [&mut vx[..n], &mut vy[..n], &mut vz[..n]];
    p.moments = acc.moments(n);
    if let Some((sd, rng)) = kick.as_mut() {
        // the kick comes after the moments; the collisions start from the kicked state
        let (mut s2, mut m2) = (0.0, 0.0f64);
        for i in 0..n {
            let mut w2 = 0.0;
            for k in 0..3 {
                let z: f64 = StandardNormal.sample(rng);
                let dv = *sd * z;
                vv[k][i] += dv;
                p.kick[k] += dv;
                w2 += vv[k][i] * vv[k][i];
            }
            s2 += w2;
            m2 = m2.max(w2);
        }
        p.start = BlockStart { s2, vmax2: m2 };
    } else {
        p.start = BlockStart {
            s2: p.moments.v2.value(),
            vmax2,
        };
    }
    p
}
