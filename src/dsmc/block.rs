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

use crate::model::{collide_rough, collide_smooth, sample_contact_direction, Material};
use crate::observe::BlockMoments;
use crate::rng::Rng;
use rand::Rng as _;
use rand_distr::{Distribution, Exp1};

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

#[inline(always)]
fn below(rng: &mut Rng, n: usize) -> usize {
    ((rng.next_u64() as u128 * n as u128) >> 64) as usize
}

/// Runs the collisions of one block over internal time `dt`. `checkpoints + 1` values of the
/// block's `sum v^2` are recorded at equally spaced times (for the rescaled-time clock).
pub fn collide_block<const SPIN: bool, const TRACK: bool>(
    mat: &Material,
    b: &mut BlockView<'_>,
    dt: f64,
    checkpoints: usize,
    rng: &mut Rng,
) -> CollisionStats {
    let g = b.len();
    let [vx, vy, vz] = &mut b.v;
    let (vx, vy, vz) = (&mut **vx, &mut **vy, &mut **vz);
    let mut st = CollisionStats { s2_at: Vec::with_capacity(checkpoints + 1), ..Default::default() };
    let mut s2 = 0.0;
    let mut mean = [0.0; 3];
    for i in 0..g {
        s2 += vx[i] * vx[i] + vy[i] * vy[i] + vz[i] * vz[i];
        mean[0] += vx[i];
        mean[1] += vy[i];
        mean[2] += vz[i];
    }
    if g < 2 {
        st.s2_at.resize(checkpoints + 1, s2);
        return st;
    }
    let inv_g = 1.0 / g as f64;
    let mean = [mean[0] * inv_g, mean[1] * inv_g, mean[2] * inv_g];
    let dev2 = |x: f64, y: f64, z: f64| (x - mean[0]).powi(2) + (y - mean[1]).powi(2) + (z - mean[2]).powi(2);
    let mut smax2 = 0.0f64;
    for i in 0..g {
        smax2 = smax2.max(dev2(vx[i], vy[i], vz[i]));
    }
    // Majorant of |v_ij| and of the candidate rate; 1e-300 keeps a gas at rest finite.
    let mut gmax = 2.0 * smax2.sqrt() + 1e-300;
    let mut rate = 0.5 * g as f64 * gmax;
    let h = dt / checkpoints as f64;
    let mut next_ck = 0usize;
    let mut t = 0.0;
    loop {
        let w: f64 = Exp1.sample(rng);
        t += w / rate;
        if t >= dt {
            break;
        }
        st.candidates += 1;
        let i = below(rng, g);
        let mut j = below(rng, g - 1);
        j += (j >= i) as usize;
        let v1 = [vx[i], vy[i], vz[i]];
        let v2 = [vx[j], vy[j], vz[j]];
        let v12 = [v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]];
        let gg = v12[0] * v12[0] + v12[1] * v12[1] + v12[2] * v12[2];
        let u = uniform(rng) * gmax;
        if u * u >= gg {
            continue;
        }
        if gg > gmax * gmax {
            st.violations += 1;
        }
        while next_ck <= checkpoints && (next_ck as f64) * h <= t {
            st.s2_at.push(s2);
            next_ck += 1;
        }
        st.collisions += 1;
        let gabs = gg.sqrt();
        let e = sample_contact_direction(rng, v12, gabs);
        let (mut a, mut c) = (v1, v2);
        if SPIN {
            let [sx, sy, sz] = &mut b.s;
            let mut s1 = [sx[i], sy[i], sz[i]];
            let mut s2v = [sx[j], sy[j], sz[j]];
            collide_rough(mat, e, &mut a, &mut c, &mut s1, &mut s2v);
            // swap slots: particle i moves to slot j and vice versa
            sx[j] = s1[0];
            sy[j] = s1[1];
            sz[j] = s1[2];
            sx[i] = s2v[0];
            sy[i] = s2v[1];
            sz[i] = s2v[2];
        } else {
            collide_smooth(mat, e, &mut a, &mut c);
        }
        if TRACK {
            let [xx, xy, xz] = &mut b.x;
            let ti = t - b.t[i];
            let tj = t - b.t[j];
            let xi = [xx[i] + v1[0] * ti, xy[i] + v1[1] * ti, xz[i] + v1[2] * ti];
            let xj = [xx[j] + v2[0] * tj, xy[j] + v2[1] * tj, xz[j] + v2[2] * tj];
            xx[j] = xi[0];
            xy[j] = xi[1];
            xz[j] = xi[2];
            xx[i] = xj[0];
            xy[i] = xj[1];
            xz[i] = xj[2];
            b.t[i] = t;
            b.t[j] = t;
            let [px, py, pz] = &mut b.p;
            px.swap(i, j);
            py.swap(i, j);
            pz.swap(i, j);
        }
        vx[j] = a[0];
        vy[j] = a[1];
        vz[j] = a[2];
        vx[i] = c[0];
        vy[i] = c[1];
        vz[i] = c[2];
        s2 += (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) + (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]) - gg_sum(v1, v2);
        let m2 = dev2(a[0], a[1], a[2]).max(dev2(c[0], c[1], c[2]));
        if m2 > smax2 {
            smax2 = m2;
            gmax = 2.0 * smax2.sqrt();
            rate = 0.5 * g as f64 * gmax;
        }
    }
    st.s2_at.resize(checkpoints + 1, s2);
    st
}

#[inline(always)]
fn gg_sum(a: [f64; 3], b: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]) + (b[0] * b[0] + b[1] * b[1] + b[2] * b[2])
}

/// Advances every tracked displacement to the end of the step (`t = dt`) and restarts the
/// per-particle clocks.
pub fn flush_displacements(b: &mut BlockView<'_>, dt: f64) {
    for i in 0..b.len() {
        let tau = dt - b.t[i];
        for k in 0..3 {
            b.x[k][i] += b.v[k][i] * tau;
        }
        b.t[i] = 0.0;
    }
}

/// Moments of the block (spins included when present).
pub fn block_moments(b: &BlockView<'_>) -> BlockMoments {
    BlockMoments::of_arrays([&*b.v[0], &*b.v[1], &*b.v[2]], [&*b.s[0], &*b.s[1], &*b.s[2]])
}
