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

/// Uniform on (0, 1] (never 0, so that its logarithm is finite).
#[inline(always)]
fn open_uniform(rng: &mut Rng) -> f64 {
    ((rng.next_u64() >> 11) + 1) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// Exactly uniform index below `n < 2^32` from 32 random bits (Lemire 2019).
#[inline(always)]
fn below32(bits: u32, n: u32, rng: &mut Rng) -> usize {
    let mut m = bits as u64 * n as u64;
    if (m as u32) < n {
        let threshold = n.wrapping_neg() % n;
        while (m as u32) < threshold {
            m = (rng.next_u64() >> 32) * n as u64;
        }
    }
    (m >> 32) as usize
}

/// A uniform unordered pair of distinct indices below `g`, from one 64-bit draw.
#[inline(always)]
fn pair(rng: &mut Rng, g: usize) -> (usize, usize) {
    let r = rng.next_u64();
    let i = below32((r >> 32) as u32, g as u32, rng);
    let mut j = below32(r as u32, g as u32 - 1, rng);
    j += (j >= i) as usize;
    (i, j)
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
    let [vx, vy, vz] = &mut b.v;
    let (vx, vy, vz) = (&mut **vx, &mut **vy, &mut **vz);
    let mut st = CollisionStats { s2_at: Vec::with_capacity(checkpoints + 1), ..Default::default() };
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
    let h = dt / checkpoints as f64;
    let mut next_ck = 0usize;
    let mut t = 0.0;
    // Candidates form a Poisson process of rate `rate`; the state, and so the rate, only
    // changes at accepted ones. After K candidates the time elapsed is a sum of K exponentials,
    // -ln(U_1 ... U_K) / rate: one logarithm per collision. The step ends when that sum passes
    // the time left, i.e. when the running product falls below `thr = exp(logs - budget)` —
    // tested on every candidate, so a block whose pairs are never accepted (all at rest
    // relative to each other) still reaches the end of its step.
    let mut prod = 1.0f64;
    let mut logs = 0.0f64;
    let mut budget = dt * rate;
    let mut thr = (-budget).exp();
    loop {
        prod *= open_uniform(rng);
        if prod <= thr {
            break;
        }
        st.candidates += 1;
        let (i, j) = pair(rng, g);
        // SAFETY: `pair` returns indices below `g`, the common length of every array here.
        let (v1, v2) = unsafe {
            (
                [*vx.get_unchecked(i), *vy.get_unchecked(i), *vz.get_unchecked(i)],
                [*vx.get_unchecked(j), *vy.get_unchecked(j), *vz.get_unchecked(j)],
            )
        };
        let v12 = [v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]];
        let gg = v12[0] * v12[0] + v12[1] * v12[1] + v12[2] * v12[2];
        let u = uniform(rng) * gmax;
        if u * u >= gg {
            if prod < 1e-250 {
                logs -= prod.ln();
                prod = 1.0;
                thr = (logs - budget).exp();
            }
            continue;
        }
        t += (logs - prod.ln()) / rate;
        prod = 1.0;
        logs = 0.0;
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
        let m2 = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).max(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
        if m2 > vmax2 {
            vmax2 = m2;
            gmax = 2.0 * vmax2.sqrt();
            rate = 0.5 * g as f64 * gmax;
        }
        budget = (dt - t) * rate;
        thr = (-budget).exp();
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
    let mut kick = kick;
    for i in 0..b.len() {
        let mut v = [0.0; 3];
        for k in 0..3 {
            v[k] = lambda * (b.v[k][i] - shift[k]);
        }
        if SPIN {
            let mut s = [0.0; 3];
            for k in 0..3 {
                s[k] = lambda * b.s[k][i];
                b.s[k][i] = s[k];
            }
            p.moments.add_vs(v, s);
        } else {
            p.moments.add_v(v);
        }
        if let Some((sd, rng)) = kick.as_mut() {
            for k in 0..3 {
                let z: f64 = rng.sample(StandardNormal);
                let dv = *sd * z;
                v[k] += dv;
                p.kick[k] += dv;
            }
        }
        let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        p.start.s2 += v2;
        p.start.vmax2 = p.start.vmax2.max(v2);
        for k in 0..3 {
            b.v[k][i] = v[k];
        }
    }
    p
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

