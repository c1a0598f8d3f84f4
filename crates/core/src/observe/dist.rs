//! Marginal distributions of the reduced velocity `|c|`, the reduced spin `|w*|`, the angle
//! between them (`cos theta`) and the high-energy tail of `c^2`, normalised by the instantaneous
//! `T` and `R` of the particles binned (as the cumulants are), and the curves they are compared
//! with: Maxwell, and Maxwell x (1 + Sonine) of PHYSICS.md eq. `eq:disfunc` with the measured
//! `a20, a02, a11, bbar`.
//!
//! # The marginals of eq. `eq:disfunc`
//!
//! With `M(c) = pi^(-3/2) exp(-c^2)` and `f = M(c) M(w) [1 + a20 S2(c^2) + a02 S2(w^2) +
//! a11 S1(c^2) S1(w^2) + bbar c^2 w^2 P2(cos theta)]`:
//! - `|c|`: integrating over `w` kills every term but `a20` (`S1`, `S2` are orthogonal to 1
//!   under the weight `x^(1/2) e^(-x)`, and `P2` averages to 0 over directions), so
//!   `f_c(c) = (4/sqrt(pi)) c^2 exp(-c^2) [1 + a20 S2(c^2)]`; likewise `f_w` with `a02`;
//! - `x = c^2`: `f(x) = (2/sqrt(pi)) sqrt(x) exp(-x) [1 + a20 S2(x)]`;
//! - `cos theta`: only the `bbar` term survives the radial integrals, with `<c^2> <w^2> = 9/4`:
//!   `f(x) = (1 + (9/4) bbar P2(x)) / 2` on `[-1, 1]`.
//!
//! The unit tests integrate the full `f` numerically and check each formula.

use serde::{Deserialize, Serialize};

/// Bins of `|c|` and `|w*|` on `[0, C_MAX]`, of `cos theta` on `[-1, 1]`.
pub const C_BINS: usize = 50;
pub const C_MAX: f64 = 5.0;
pub const COS_BINS: usize = 40;
/// Bins of `c^2`: `[0, TAIL_MIN]`, then `TAIL_LOG_BINS` log-spaced ones up to `TAIL_MAX` (each
/// `(TAIL_MAX/TAIL_MIN)^(1/TAIL_LOG_BINS) = 1.31` times the last), so that the whole
/// distribution is binned (its density integrates to 1) and the tail has bins of its own.
pub const TAIL_LOG_BINS: usize = 30;
pub const TAIL_BINS: usize = TAIL_LOG_BINS + 1;
pub const TAIL_MIN: f64 = 0.01;
pub const TAIL_MAX: f64 = 36.0;

/// Counts of one batch (or of the batch being filled).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Histograms {
    pub c: Vec<f64>,
    pub w: Vec<f64>,
    pub cos: Vec<f64>,
    pub tail: Vec<f64>,
    /// Particles binned (all of them, in range or not: the tail's normalisation).
    pub particles: f64,
    /// Snapshots binned.
    pub snapshots: u64,
}

fn lin_edges(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect()
}

/// Bin edges: `|c|` (and `|w*|`), `cos theta`, `c^2` tail.
pub fn c_edges() -> Vec<f64> {
    lin_edges(0.0, C_MAX, C_BINS)
}
pub fn cos_edges() -> Vec<f64> {
    lin_edges(-1.0, 1.0, COS_BINS)
}
pub fn tail_edges() -> Vec<f64> {
    let r = (TAIL_MAX / TAIL_MIN).ln();
    std::iter::once(0.0)
        .chain((0..=TAIL_LOG_BINS).map(|i| TAIL_MIN * (r * i as f64 / TAIL_LOG_BINS as f64).exp()))
        .collect()
}

/// [`tail_edges`] as an array, built once (the binning's table of guesses and edges,
/// [`tail_table`], is built from it).
fn tail_edge_array() -> &'static [f64; TAIL_BINS + 1] {
    static EDGES: std::sync::OnceLock<[f64; TAIL_BINS + 1]> = std::sync::OnceLock::new();
    EDGES.get_or_init(|| tail_edges().try_into().expect("TAIL_BINS + 1 edges"))
}

impl Histograms {
    pub fn new(spin: bool) -> Histograms {
        let z = |n: usize, on: bool| vec![0.0; if on { n } else { 0 }];
        Histograms {
            c: z(C_BINS, true),
            w: z(C_BINS, spin),
            cos: z(COS_BINS, spin),
            tail: z(TAIL_BINS, true),
            particles: 0.0,
            snapshots: 0,
        }
    }

    pub fn is_empty(&self) -> bool {
        self.snapshots == 0
    }

    /// Whether these are histograms of this build's bins (`w`, `cos` only with `spin`).
    pub fn has_bins(&self, spin: bool) -> bool {
        let with = |n: usize| if spin { n } else { 0 };
        self.c.len() == C_BINS
            && self.tail.len() == TAIL_BINS
            && self.w.len() == with(C_BINS)
            && self.cos.len() == with(COS_BINS)
    }

    /// Bins particles `0..n` (velocity `v(i)`, spin `s(i)` in velocity units, `s` only with spin
    /// histograms), reduced by their own centred `T` and their `R`: [`Histograms::add_columns`]
    /// of the particles copied into columns (for callers whose particles are not stored as
    /// columns, such as the MD's; the counts are the same; the copy allocates its columns per
    /// call, which is per snapshot, never per collision).
    pub fn add(&mut self, n: usize, v: impl Fn(usize) -> [f64; 3], s: impl Fn(usize) -> [f64; 3]) {
        let spin = !self.w.is_empty();
        // each particle read once, its components pushed onto the columns
        let columns = |f: &dyn Fn(usize) -> [f64; 3], m: usize| {
            let mut c: [Vec<f64>; 3] = std::array::from_fn(|_| Vec::with_capacity(m));
            for i in 0..m {
                let x = f(i);
                (0..3).for_each(|k| c[k].push(x[k]));
            }
            c
        };
        let v = columns(&v, n);
        let s = columns(&s, if spin { n } else { 0 });
        self.add_columns([&v[0], &v[1], &v[2]], [&s[0], &s[1], &s[2]]);
    }

    /// Bins the particles whose velocity components are the columns `v` (all of one length)
    /// and spins, in velocity units, the columns `s` (read only with spin histograms), reduced
    /// by their own centred `T` and their `R`: two passes, the sums behind `T` and `R` in
    /// order, then the binning, in chunks on the worker threads.
    pub fn add_columns(&mut self, v: [&[f64]; 3], s: [&[f64]; 3]) {
        let n = v[0].len();
        if n == 0 {
            return;
        }
        let spin = !self.w.is_empty();
        // the counts below are added bin by bin (a checkpoint of other bins is refused at
        // `--resume`: `Replica::matches_histograms`)
        assert!(
            self.has_bins(spin),
            "histograms of {}, {}, {}, {} bins",
            self.c.len(),
            self.w.len(),
            self.cos.len(),
            self.tail.len()
        );
        assert!(
            v.iter().all(|c| c.len() == n) && (!spin || s.iter().all(|c| c.len() == n)),
            "columns of unequal lengths"
        );
        let nf = n as f64;
        let (mut vbar, mut v2, mut s2) = ([0.0; 3], 0.0, 0.0);
        for i in 0..n {
            let x = [v[0][i], v[1][i], v[2][i]];
            for k in 0..3 {
                vbar[k] += x[k];
            }
            v2 += x[0] * x[0] + x[1] * x[1] + x[2] * x[2];
            if spin {
                let y = [s[0][i], s[1][i], s[2][i]];
                s2 += y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
            }
        }
        vbar = vbar.map(|x| x / nf);
        // c = v / sqrt(2T), T = <|v - vbar|^2> / 3 (m = 1); w* likewise with <s^2>
        let mv2 = v2 / nf - (vbar[0] * vbar[0] + vbar[1] * vbar[1] + vbar[2] * vbar[2]);
        let (kc, kw) = (1.5 / mv2, if spin { 1.5 * nf / s2 } else { 0.0 });
        if !(kc.is_finite() && kw.is_finite()) {
            return;
        }
        let scale = Reduction {
            vbar,
            kc,
            kw,
            tail: tail_table(),
        };
        // Integer counts: their sum is exact in any order, so the result does not depend on
        // the chunks or the threads (binned serially, a snapshot left the other threads idle
        // when there were more threads than replicas).
        use rayon::prelude::*;
        let counts = (0..n.div_ceil(BIN_CHUNK))
            .into_par_iter()
            .map(|k| {
                let r = k * BIN_CHUNK..n.min((k + 1) * BIN_CHUNK);
                match spin {
                    true => scale.bin::<true>(rows(v, r.clone()), rows(s, r)),
                    false => scale.bin::<false>(rows(v, r), [&[]; 3]),
                }
            })
            .reduce(Counts::default, Counts::sum);
        for (dst, src) in [
            (&mut self.c[..], &counts.c[..C_BINS]),
            (&mut self.tail[..], &counts.tail[..TAIL_BINS]),
            (&mut self.w[..], &counts.w[..C_BINS]),
            (&mut self.cos[..], &counts.cos[..COS_BINS]),
        ] {
            // (the spin histograms are empty without spin: nothing to add)
            for (x, &c) in dst.iter_mut().zip(src) {
                *x += c as f64;
            }
        }
        self.particles += nf;
        self.snapshots += 1;
    }
}

/// Rows `r` of three columns.
#[inline(always)]
fn rows(c: [&[f64]; 3], r: std::ops::Range<usize>) -> [&[f64]; 3] {
    [&c[0][r.clone()], &c[1][r.clone()], &c[2][r]]
}

/// Particles binned by one task of a snapshot.
const BIN_CHUNK: usize = 16384;

/// Particles whose bins are computed together, in loops without branches (so that they
/// vectorise), before they are counted.
const GROUP: usize = 64;

/// Slots of a linear histogram's counts: its bins, then one that takes what is out of range
/// (never added to the histogram), rounded up to a power of two so that a bin index needs a
/// mask, not a bounds check.
const SLOTS: usize = 64;
const _: () = assert!(C_BINS < SLOTS && COS_BINS < SLOTS && SLOTS.is_power_of_two());

/// A group's `c^2`, tail cells, and slots of `|c|`, `|w*|` and `cos theta`.
type GroupBins<'a> = (
    &'a mut [f64; GROUP],
    &'a mut [u16; GROUP],
    &'a mut [u8; GROUP],
    &'a mut [u8; GROUP],
    &'a mut [u8; GROUP],
);

/// A snapshot's reduction to `c`, `w*` and the bins' edges.
struct Reduction {
    vbar: [f64; 3],
    kc: f64,
    kw: f64,
    tail: &'static TailTable,
}

/// Counts of one chunk of a snapshot, in fixed-size arrays (their indices need no bounds
/// checks, the histograms' `Vec`s did); the linear ones with their out-of-range slot.
#[derive(Clone)]
struct Counts {
    c: [u64; SLOTS],
    tail: [u64; TAIL_BINS + 1],
    w: [u64; SLOTS],
    cos: [u64; SLOTS],
}

impl Default for Counts {
    fn default() -> Self {
        Counts {
            c: [0; SLOTS],
            tail: [0; TAIL_BINS + 1],
            w: [0; SLOTS],
            cos: [0; SLOTS],
        }
    }
}

impl Counts {
    fn sum(mut self, o: Counts) -> Counts {
        let add = |a: &mut [u64], b: &[u64]| a.iter_mut().zip(b).for_each(|(x, y)| *x += y);
        add(&mut self.c, &o.c);
        add(&mut self.tail, &o.tail);
        add(&mut self.w, &o.w);
        add(&mut self.cos, &o.cos);
        self
    }
}

impl Reduction {
    /// Bins the particles of the columns `v` (and, with `SPIN`, `s`), group by group: first
    /// every particle's linear bins and `c^2`, then the counts, in two interleaved copies
    /// (even and odd particles) so that the increments of the popular bins do not wait on
    /// each other through memory.
    #[inline(always)]
    fn bin<const SPIN: bool>(&self, v: [&[f64]; 3], s: [&[f64]; 3]) -> Counts {
        let mut h = [Counts::default(), Counts::default()];
        let n = v[0].len();
        let (mut jc, mut jw, mut jcos) = ([0u8; GROUP], [0u8; GROUP], [0u8; GROUP]);
        let (mut c2, mut cell) = ([0.0; GROUP], [0u16; GROUP]);
        for g in (0..n).step_by(GROUP) {
            let m = GROUP.min(n - g);
            let v = rows(v, g..g + m);
            let s = if SPIN {
                rows(s, g..g + m)
            } else {
                [&[][..]; 3]
            };
            let bins = (&mut c2, &mut cell, &mut jc, &mut jw, &mut jcos);
            self.group_bins::<SPIN>(v, s, bins);
            for l in 0..m {
                let h = &mut h[l & 1];
                h.c[jc[l] as usize & (SLOTS - 1)] += 1;
                // (slot TAIL_BINS: beyond the last bin, never added)
                h.tail[tail_bin_in(c2[l], cell[l], self.tail).min(TAIL_BINS)] += 1;
                if SPIN {
                    h.w[jw[l] as usize & (SLOTS - 1)] += 1;
                    h.cos[jcos[l] as usize & (SLOTS - 1)] += 1;
                }
            }
        }
        let [a, b] = h;
        a.sum(b)
    }

    /// The group's `c^2`, its tail cells and its linear bins (`C_BINS` for `|c|` or `|w*|` out
    /// of range, `COS_BINS` for a particle without a `cos theta`): the same IEEE operations, in
    /// the same order, per particle as the binning has always done, only free of branches.
    #[inline(always)]
    fn group_bins<const SPIN: bool>(&self, v: [&[f64]; 3], s: [&[f64]; 3], bins: GroupBins<'_>) {
        let (c2, cell, jc, jw, jcos) = bins;
        let (vbar, kc, kw) = (self.vbar, self.kc, self.kw);
        let cb = C_BINS as f64 / C_MAX;
        let cosb = COS_BINS as f64 / 2.0;
        let m = v[0].len().min(GROUP);
        // every column cut to `m` rows, so that the loop's indices need no checks
        let v = rows(v, 0..m);
        let s = if SPIN { rows(s, 0..m) } else { [&[][..]; 3] };
        for l in 0..m {
            let d = [v[0][l] - vbar[0], v[1][l] - vbar[1], v[2][l] - vbar[2]];
            let dd = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
            let x = dd * kc;
            c2[l] = x;
            cell[l] = tail_cell(x);
            jc[l] = lin_slot::<C_BINS>(x.sqrt() * cb);
            if SPIN {
                let y = [s[0][l], s[1][l], s[2][l]];
                let ss = y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
                jw[l] = lin_slot::<C_BINS>((ss * kw).sqrt() * cb);
                let den = (dd * ss).sqrt();
                let x = (d[0] * y[0] + d[1] * y[1] + d[2] * y[2]) / den;
                // the last bin takes `cos theta = 1` (and rounding beyond it)
                let j = lin_slot::<COS_BINS>((x + 1.0) * cosb).min(COS_BINS as u8 - 1);
                jcos[l] = if den > 0.0 { j } else { COS_BINS as u8 };
            }
        }
    }
}

/// `floor(y)` as a slot of a linear histogram's counts of `N` bins: `floor(y)` for
/// `0 <= y < N`, `N` (out of range) for `y >= N` (and `+inf`), bin 0 for a negative `y` or NaN:
/// what `(y as usize)` then `< N` gave, without the saturating conversion's extra instructions
/// or a branch.
#[inline(always)]
fn lin_slot<const N: usize>(y: f64) -> u8 {
    let y = y.max(0.0);
    let y = if y < N as f64 { y } else { N as f64 };
    // SAFETY: 0 <= y <= N < 256, so its truncation is representable
    unsafe { y.to_int_unchecked::<i32>() as u8 }
}

/// Cells of `c^2` by the top bits of its representation (exponent and 6 bits of mantissa:
/// each cell ends 1.008–1.016 times its start, far finer than the bins' 1.31) from `TAIL_MIN`
/// up to `TAIL_MAX`.
const GUESS_SHIFT: u32 = 46;
const GUESS_CELLS: usize =
    ((TAIL_MAX.to_bits() >> GUESS_SHIFT) - (TAIL_MIN.to_bits() >> GUESS_SHIFT)) as usize + 1;

/// The cells' two extra slots: `c^2` below `TAIL_MIN` (the first bin), and at or beyond
/// `TAIL_MAX` or NaN (no bin).
const BELOW: usize = GUESS_CELLS;
const BEYOND: usize = GUESS_CELLS + 1;

/// What finds a `c^2`'s tail bin without a search or a logarithm.
struct TailTable {
    /// For each cell, the tail bin (1..TAIL_BINS) of its lowest value, which is the bin of
    /// every `c^2` of the cell or the one below it; then 0 for [`BELOW`] and `TAIL_BINS` for
    /// [`BEYOND`].
    guess: [u8; GUESS_CELLS + 2],
    /// The lower edge of the bin above each bin, where a cell's values move up one bin; NaN,
    /// which no `c^2` reaches (even `+inf`), above the last bin (it ends at `TAIL_MAX`,
    /// whatever the rounding of its last edge) and above "no bin".
    up: [f64; TAIL_BINS + 2],
}

fn tail_table() -> &'static TailTable {
    static TABLE: std::sync::OnceLock<TailTable> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        let edges = tail_edge_array();
        let base = TAIL_MIN.to_bits() >> GUESS_SHIFT;
        let guess = std::array::from_fn(|k| match k {
            BELOW => 0,
            BEYOND => TAIL_BINS as u8,
            _ => {
                let lo = f64::from_bits((base + k as u64) << GUESS_SHIFT).max(TAIL_MIN);
                (1..TAIL_BINS).rev().find(|&j| edges[j] <= lo).unwrap_or(1) as u8
            }
        });
        let up = std::array::from_fn(|j| if j < TAIL_BINS { edges[j] } else { f64::NAN });
        TailTable { guess, up }
    })
}

/// The cell of `c2` ([`BELOW`] under `TAIL_MIN`, [`BEYOND`] at or above `TAIL_MAX` and for
/// NaN), from its leading bits; free of branches, so that a group of particles' cells
/// vectorise.
#[inline(always)]
fn tail_cell(c2: f64) -> u16 {
    let cell = ((c2.to_bits() >> GUESS_SHIFT).wrapping_sub(TAIL_MIN.to_bits() >> GUESS_SHIFT))
        .min(GUESS_CELLS as u64 - 1);
    let cell = if c2 < TAIL_MAX { cell } else { BEYOND as u64 };
    (if c2 < TAIL_MIN { BELOW as u64 } else { cell }) as u16
}

/// The tail bin of `c2` in its cell `cell` (`TAIL_BINS`: none): the cell's guess, moved up one
/// bin where `c2` has passed the next edge.
#[inline(always)]
fn tail_bin_in(c2: f64, cell: u16, t: &TailTable) -> usize {
    let j = (t.guess[(cell as usize).min(BEYOND)] as usize).min(TAIL_BINS);
    j + (c2 >= t.up[j + 1]) as usize
}

/// The `c^2` bin of `c2` (0 below `TAIL_MIN`, `TAIL_BINS` at or beyond `TAIL_MAX` and for NaN).
#[cfg(test)]
fn tail_bin(c2: f64) -> usize {
    tail_bin_in(c2, tail_cell(c2), tail_table())
}

fn s1(x: f64) -> f64 {
    1.5 - x
}
fn s2(x: f64) -> f64 {
    (15.0 - 20.0 * x + 4.0 * x * x) / 8.0
}
fn p2(x: f64) -> f64 {
    (3.0 * x * x - 1.0) / 2.0
}

/// Measured coefficients of eq. `eq:disfunc` (0 where not measured).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sonine {
    pub a20: f64,
    pub a02: f64,
    pub a11: f64,
    pub bbar: f64,
}

/// Density of `|c|` (and, with `a02` for `a20`, of `|w*|`): Maxwell x (1 + a S2(c^2)).
pub fn speed_density(c: f64, a: f64) -> f64 {
    4.0 / std::f64::consts::PI.sqrt() * c * c * (-c * c).exp() * (1.0 + a * s2(c * c))
}
/// Density of `x = c^2`.
pub fn c2_density(x: f64, a20: f64) -> f64 {
    2.0 / std::f64::consts::PI.sqrt() * x.sqrt() * (-x).exp() * (1.0 + a20 * s2(x))
}
/// Density of `cos theta` on `[-1, 1]`.
pub fn cos_density(x: f64, bbar: f64) -> f64 {
    0.5 * (1.0 + 2.25 * bbar * p2(x))
}

/// The full `f(c, w, cos theta)` of eq. `eq:disfunc` as a density in `(|c|, |w|, cos theta)`
/// (the directions integrated): for the tests of the marginals.
pub fn full_density(c: f64, w: f64, x: f64, k: &Sonine) -> f64 {
    let (c2, w2) = (c * c, w * w);
    // (4 pi c^2)(2 pi w^2) pi^-3 exp(-c^2 - w^2) over dc dw dx
    8.0 / std::f64::consts::PI
        * c2
        * w2
        * (-c2 - w2).exp()
        * (1.0
            + k.a20 * s2(c2)
            + k.a02 * s2(w2)
            + k.a11 * s1(c2) * s1(w2)
            + k.bbar * c2 * w2 * p2(x))
}

/// Average of `f` over `[a, b]` (Simpson's rule on 16 intervals: the curves are smooth on a
/// bin; the `c^2` density's `sqrt(x)` at 0 costs 1e-3 of the first bin's tiny weight).
pub fn bin_average(f: impl Fn(f64) -> f64, a: f64, b: f64) -> f64 {
    let n = 16;
    let h = (b - a) / n as f64;
    let mut s = f(a) + f(b);
    for i in 1..n {
        s += f(a + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0 / (b - a)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Chunks and threads do not change a snapshot's counts: one of 50001 particles (four
    /// chunks, the last short), with spins, gives the same histograms on pools of 1 and 3
    /// threads, and no chunk is lost or counted twice (every particle has a `cos theta` bin).
    #[test]
    fn chunked_binning_is_the_same_on_any_number_of_threads() {
        let n = 50001;
        // a deterministic, roughly Maxwellian cloud with a few outliers beyond the bins
        let val = |i: usize, k: usize| {
            let x = ((i * 7919 + k * 104729) % 10007) as f64 / 10007.0;
            let g = (x - 0.5) * 3.4;
            if i.is_multiple_of(997) { 40.0 * g } else { g }
        };
        let bin = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let mut h = Histograms::new(true);
            pool.install(|| {
                h.add(
                    n,
                    |i| [val(i, 0), val(i, 1), val(i, 2)],
                    |i| [val(i, 3), val(i, 4), val(i, 5)],
                )
            });
            h
        };
        let (one, three) = (bin(1), bin(3));
        assert_eq!(one, three);
        // every particle lands in the tail's histogram or beyond its last edge, and in the
        // cos histogram (no zero spins here)
        let sum = |x: &[f64]| x.iter().sum::<f64>();
        assert!(sum(&one.tail) <= n as f64 && sum(&one.tail) > 0.99 * n as f64);
        assert_eq!(sum(&one.cos), n as f64);
        assert_eq!((one.particles, one.snapshots), (n as f64, 1));
    }

    fn simpson2(f: impl Fn(f64) -> f64, a: f64, b: f64, n: usize) -> f64 {
        let h = (b - a) / n as f64;
        let mut s = f(a) + f(b);
        for i in 1..n {
            s += f(a + h * i as f64) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    /// The marginal formulas of the module docs against the full eq. `eq:disfunc` integrated
    /// numerically over the other two variables (Simpson, converged to 1e-9), at coefficients of
    /// the size DSMC measures and larger; the full density is normalised (its integral is 1).
    #[test]
    fn marginals_of_the_sonine_distribution() {
        let k = Sonine {
            a20: -0.05,
            a02: 0.12,
            a11: 0.07,
            bbar: -0.04,
        };
        let l = 7.0;
        let n = 400;
        let total = simpson2(
            |c| {
                simpson2(
                    |w| simpson2(|x| full_density(c, w, x, &k), -1.0, 1.0, 8),
                    0.0,
                    l,
                    n,
                )
            },
            0.0,
            l,
            n,
        );
        assert!((total - 1.0).abs() < 1e-9, "normalisation {total}");
        for c in [0.3, 0.9, 1.5, 2.4, 3.3] {
            let m = simpson2(
                |w| simpson2(|x| full_density(c, w, x, &k), -1.0, 1.0, 8),
                0.0,
                l,
                n,
            );
            let want = speed_density(c, k.a20);
            assert!((m - want).abs() < 1e-9, "c {c}: {m} vs {want}");
            let mw = simpson2(
                |cc| simpson2(|x| full_density(cc, c, x, &k), -1.0, 1.0, 8),
                0.0,
                l,
                n,
            );
            let want = speed_density(c, k.a02);
            assert!((mw - want).abs() < 1e-9, "w {c}: {mw} vs {want}");
            // density of x = c^2: f_c(c) / (2c)
            let x = c * c;
            assert!((c2_density(x, k.a20) - speed_density(c, k.a20) / (2.0 * c)).abs() < 1e-12);
        }
        for x in [-0.95, -0.4, 0.0, 0.6, 1.0] {
            let m = simpson2(
                |c| simpson2(|w| full_density(c, w, x, &k), 0.0, l, n),
                0.0,
                l,
                n,
            );
            let want = cos_density(x, k.bbar);
            assert!((m - want).abs() < 1e-9, "cos {x}: {m} vs {want}");
        }
    }

    /// The bin of `c^2` by the rule the binning has always had, from a plain search of the
    /// edges: 0 below `TAIL_MIN` (negatives and `-inf` too), `TAIL_BINS` (none) at or beyond
    /// `TAIL_MAX` and for NaN, else the last log bin whose lower edge is at or below it (the
    /// last bin ends at `TAIL_MAX`, whatever the rounding of its edge).
    fn searched_tail_bin(x: f64) -> usize {
        let e = tail_edge_array();
        if x < TAIL_MIN {
            0
        } else if x < TAIL_MAX {
            (1..TAIL_BINS).rev().find(|&j| e[j] <= x).unwrap_or(1)
        } else {
            TAIL_BINS
        }
    }

    /// The tail bins found without logarithms are those of the edges, at and between them.
    #[test]
    fn tail_bins_match_the_edges() {
        let e = tail_edge_array();
        for j in 1..TAIL_BINS {
            for x in [
                e[j],
                e[j] * (1.0 + 1e-15),
                0.5 * (e[j] + e[j + 1]),
                e[j + 1] * (1.0 - 1e-15),
            ] {
                if x < e[j + 1] && x >= e[j] {
                    assert_eq!(tail_bin(x), j, "x = {x}");
                }
            }
        }
        for (x, j) in [
            (TAIL_MAX, TAIL_BINS),
            (1e300, TAIL_BINS),
            (f64::INFINITY, TAIL_BINS),
            (f64::NAN, TAIL_BINS),
            (0.0, 0),
            (-0.0, 0),
            (-1.0, 0),
            (f64::NEG_INFINITY, 0),
            (f64::from_bits(TAIL_MIN.to_bits() - 1), 0),
            (TAIL_MIN, 1),
            (f64::from_bits(TAIL_MAX.to_bits() - 1), TAIL_BINS - 1),
        ] {
            assert_eq!(tail_bin(x), j, "x = {x:e}");
        }
    }

    /// The cell guess and its one-step correction give the bin of the edges for every `c^2`:
    /// 200000 log-uniform values over the binned range and beyond, each edge one ulp either
    /// side, and the special values, against a plain search of the edges (the rule of the
    /// `rough_log2` guess and the correction loops it replaced).
    #[test]
    fn tail_bins_equal_a_search_of_the_edges() {
        use rand::{RngExt, SeedableRng};
        let e = tail_edge_array();
        let mut rng = rand_xoshiro::Xoshiro256PlusPlus::seed_from_u64(7);
        let (lo, hi) = ((0.5 * TAIL_MIN).ln(), (1.1 * TAIL_MAX).ln());
        let ulp = |x: f64, d: i64| f64::from_bits((x.to_bits() as i64 + d) as u64);
        let edge_values = e[1..].iter().flat_map(|&x| [ulp(x, -1), x, ulp(x, 1)]);
        let random = (0..200_000).map(|_| (lo + (hi - lo) * rng.random::<f64>()).exp());
        let special = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            -1.0,
            0.0,
            1e-300,
        ];
        for x in edge_values.chain(random).chain(special) {
            assert_eq!(tail_bin(x), searched_tail_bin(x), "c2 = {x:e}");
        }
    }

    /// Each cell's guess is its bin or the one below, at both ends of the cell, by the search
    /// of the edges: what lets the binning correct a guess by one step, without a loop.
    #[test]
    fn tail_guesses_are_at_most_one_bin_low() {
        let g = &tail_table().guess;
        let base = TAIL_MIN.to_bits() >> GUESS_SHIFT;
        for (k, &guess) in g[..GUESS_CELLS].iter().enumerate() {
            let first = f64::from_bits((base + k as u64) << GUESS_SHIFT).max(TAIL_MIN);
            let last = f64::from_bits(((base + k as u64 + 1) << GUESS_SHIFT) - 1);
            for x in [first, last] {
                if x < TAIL_MAX {
                    assert_eq!(tail_cell(x) as usize, k, "c2 = {x:e}");
                    let d = searched_tail_bin(x) as i64 - guess as i64;
                    assert!(
                        d == 0 || d == 1,
                        "cell {k}, c2 = {x:e}: guess {guess}, off by {d}"
                    );
                }
            }
        }
        assert_eq!((g[BELOW], g[BEYOND]), (0, TAIL_BINS as u8));
    }

    /// `lin_slot` is `(y as usize)` kept when below `N` (else the out-of-range slot `N`), for
    /// every kind of `y`, and the cos bins' `.min(COS_BINS - 1)` of it is the old
    /// `(y as usize).min(COS_BINS - 1)`.
    #[test]
    fn linear_bins_are_the_saturating_conversions() {
        let below = |x: f64| f64::from_bits(x.to_bits() - 1);
        let old = |y: f64, n: usize| Some(y as usize).filter(|&j| j < n).unwrap_or(n);
        let wide = [
            f64::MIN_POSITIVE / 4.0,
            -f64::MIN_POSITIVE / 4.0,
            below(50.0),
            below(40.0),
            f64::MAX,
            -f64::MAX,
        ];
        for y in wide {
            assert_eq!(lin_slot::<50>(y) as usize, old(y, 50), "y = {y:e}");
            let old_cos = (y as usize).min(COS_BINS - 1);
            assert_eq!(
                (lin_slot::<COS_BINS>(y) as usize).min(COS_BINS - 1),
                old_cos,
                "y = {y:e}"
            );
        }
        let ys = [
            f64::NAN,
            f64::NEG_INFINITY,
            -3.5,
            -1e-300,
            -0.0,
            0.0,
            0.999999,
            1.0,
            17.3,
            39.0,
            39.999999999,
            40.0,
            40.5,
            1e300,
            f64::INFINITY,
        ];
        for y in ys {
            assert_eq!(lin_slot::<40>(y) as usize, old(y, 40), "y = {y}");
        }
    }

    /// The histograms of a large Maxwellian sample (normal velocities and spins) sit on the
    /// Maxwell curves within 4 standard errors of their counts, in every bin with 20 or more
    /// expected counts.
    #[test]
    fn maxwellian_sample_on_the_maxwell_curves() {
        use rand::SeedableRng;
        use rand_distr::{Distribution, StandardNormal};
        let mut rng = crate::rng::Rng::seed_from_u64(7);
        let n = 400_000;
        let g: Vec<[f64; 6]> = (0..n)
            .map(|_| std::array::from_fn(|_| StandardNormal.sample(&mut rng)))
            .collect();
        let mut h = Histograms::new(true);
        h.add(
            n,
            |i| [g[i][0], g[i][1], g[i][2]],
            |i| [g[i][3], g[i][4], g[i][5]],
        );
        let nf = n as f64;
        let check = |counts: &[f64], edges: &[f64], f: &dyn Fn(f64) -> f64| {
            for (j, &k) in counts.iter().enumerate() {
                let (a, b) = (edges[j], edges[j + 1]);
                let want = nf * bin_average(f, a, b) * (b - a);
                if want >= 20.0 {
                    assert!(
                        (k - want).abs() < 4.0 * want.sqrt(),
                        "bin {a}: {k} vs {want}"
                    );
                }
            }
        };
        check(&h.c, &c_edges(), &|c| speed_density(c, 0.0));
        check(&h.w, &c_edges(), &|c| speed_density(c, 0.0));
        check(&h.cos, &cos_edges(), &|x| cos_density(x, 0.0));
        check(&h.tail, &tail_edges(), &|x| c2_density(x, 0.0));
        assert_eq!(h.particles, nf);
    }
}
