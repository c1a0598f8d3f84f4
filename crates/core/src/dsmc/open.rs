//! The opening pass of a block's step: one sweep that transforms the particles (the HCS
//! rescaling `v <- lambda (v - shift)`, `s <- lambda s`), sums their moments with a bounded
//! rounding error, applies the thermostat's (half-)kick, and finds the majorant data the
//! collisions of `block.rs` start from. Fused into the exchange between blocks when the
//! particles arrive from other blocks (`prepare_runs`), in place otherwise (`prepare_block`).

use super::block::{BlockStart, BlockView};
use crate::model::vec3;
use crate::observe::{BlockMoments, Sum};
use crate::rng::Rng;
use rand_distr::{Distribution, StandardNormal};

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

/// Four lanes from their index (not `std::array::from_fn`: see `vec3::each`); the closing pass
/// of `step.rs` builds its lanes with it too.
#[inline(always)]
pub(super) fn lanes(f: impl Fn(usize) -> f64) -> Lanes {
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
