//! The DSMC propagator: steps of cache blocks, mixing between blocks, rescaling (HCS) or
//! white-noise kicks (thermostat), the rescaled-time clock, and the window's batches.
//!
//! Units inside: `m = 1`, length `1 / (n g2 pi sigma^2)`, velocity `sqrt(T0/m)`. Then a pair
//! collides at rate `|v_ij| / (N - 1)`, `1/tau_c = (4/sqrt(pi)) sqrt(T)`, and the reduced
//! displacement of PHYSICS.md is `X~ = X 2 sqrt(2/pi)` (because `v_T tau_c` is constant).

use super::block::{
    BlockStart, BlockView, CollisionStats, collide_block, prepare_block, prepare_runs,
};
use crate::gas::Gas;
use crate::model::Material;
use crate::observe::{
    Batch, BlockMoments, Counters, MomentSums, ReplicaRecord, SeriesPoint, Snapshot,
};
use crate::rng::{Purpose, Rng, stream};
use rand::{Rng as _, RngExt};
use rand_distr::StandardNormal;
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// What drives the gas besides collisions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Drive {
    /// Homogeneous cooling: no forcing; velocities and spins are rescaled every step.
    Cooling,
    /// White noise on translational velocities, `chi2 = chi^2` in internal units.
    WhiteNoise { chi2: f64 },
}

/// Everything the propagator needs, resolved from the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct DsmcConfig {
    pub material: Material,
    pub particles: usize,
    pub drive: Drive,
    /// Carry spin arrays (off only for smooth spheres, where spins cannot act back).
    pub spin: bool,
    /// Track displacements (only when diffusion is measured).
    pub track: bool,
    /// Step length in rescaled time (about collisions per particle per step).
    pub dtau: f64,
    /// Target particles per cache block (the whole gas is one block if it is smaller).
    pub block_size: usize,
    /// Chunks each block is cut into when particles move between blocks.
    pub chunks: usize,
    /// Discarded transient and measurement window, in collisions per particle.
    pub transient: f64,
    pub window: f64,
    /// Batch length in rescaled time (also the MSD segment length).
    pub batch: f64,
    /// Initial `R/T`.
    pub r0: f64,
    pub seed: u64,
    /// Keep one series point every this many steps.
    pub series_every: usize,
    /// The initial velocity distribution.
    pub start: Start,
    /// Fault injection for the tests of the non-finite guard: a NaN velocity at this step.
    pub fault_nan_step: Option<u64>,
}

/// Initial velocity distributions (all centred exactly and scaled to `T = 1`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Start {
    /// Maxwellian velocities.
    #[default]
    Maxwellian,
    /// All the energy in one particle (far from equilibrium: a test of the majorant).
    OneHot,
    /// Two speeds: half the particles at 1/4 of the other half's (random directions).
    Bimodal,
}

impl DsmcConfig {
    /// The defaults of a plain HCS run of `particles` spheres of `material` (tests, benchmarks).
    pub fn defaults(material: Material, particles: usize) -> DsmcConfig {
        DsmcConfig {
            material,
            particles,
            drive: Drive::Cooling,
            spin: !material.is_smooth(),
            track: true,
            dtau: 1.0,
            block_size: 4096,
            chunks: 16,
            transient: 30.0,
            window: 200.0,
            batch: 10.0,
            r0: 1.0,
            seed: 1,
            series_every: 1,
            start: Start::Maxwellian,
            fault_nan_step: None,
        }
    }
}

/// Why a replica could not go on (recorded in its `incomplete` field).
#[derive(Clone, Debug, PartialEq)]
pub enum RunError {
    /// A non-finite value appeared in the state.
    NonFinite {
        replica: u64,
        step: u64,
        quantity: &'static str,
    },
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::NonFinite {
                replica,
                step,
                quantity,
            } => {
                write!(
                    f,
                    "non-finite {quantity} in replica {replica} at step {step}"
                )
            }
        }
    }
}

/// Shared progress counter (collisions done, all replicas) and stop flag (set by a signal
/// handler or a wall-time bound; replicas stop at their next step boundary).
#[derive(Debug, Default)]
pub struct Control {
    pub collisions: AtomicU64,
    pub stop: Arc<AtomicBool>,
}

/// Cache-block layout: `m` blocks of `base` or `base + 1` particles.
#[derive(Clone, Copy, Debug)]
struct Layout {
    m: usize,
    base: usize,
    rem: usize,
}

impl Layout {
    fn new(n: usize, target: usize) -> Self {
        let m = (n as f64 / target.max(2) as f64).round().max(1.0) as usize;
        Layout {
            m,
            base: n / m,
            rem: n % m,
        }
    }
    fn start(&self, b: usize) -> usize {
        b * self.base + b.min(self.rem)
    }
    fn len(&self, b: usize) -> usize {
        self.base + (b < self.rem) as usize
    }
}

/// Splits every array of `gas` into the blocks of `lay`.
fn views<'a>(gas: &'a mut Gas, lay: &Layout) -> Vec<BlockView<'a>> {
    fn split<'a>(mut a: &'a mut [f64], lay: &Layout) -> Vec<&'a mut [f64]> {
        if a.is_empty() {
            return (0..lay.m).map(|_| <&mut [f64]>::default()).collect();
        }
        let mut out = Vec::with_capacity(lay.m);
        for b in 0..lay.m {
            let (head, tail) = a.split_at_mut(lay.len(b));
            out.push(head);
            a = tail;
        }
        out
    }
    let Gas { v, s, x, p } = gas;
    let it3 = |arr: &'a mut [Vec<f64>; 3]| {
        let [a, b, c] = arr;
        (
            split(a, lay).into_iter(),
            split(b, lay).into_iter(),
            split(c, lay).into_iter(),
        )
    };
    let (mut v0, mut v1, mut v2) = it3(v);
    let (mut s0, mut s1, mut s2) = it3(s);
    let (mut x0, mut x1, mut x2) = it3(x);
    let (mut p0, mut p1, mut p2) = it3(p);
    (0..lay.m)
        .map(|_| BlockView {
            v: [v0.next().unwrap(), v1.next().unwrap(), v2.next().unwrap()],
            s: [s0.next().unwrap(), s1.next().unwrap(), s2.next().unwrap()],
            x: [x0.next().unwrap(), x1.next().unwrap(), x2.next().unwrap()],
            p: [p0.next().unwrap(), p1.next().unwrap(), p2.next().unwrap()],
        })
        .collect()
}

/// Per-step instructions for every block.
#[derive(Clone, Copy, Debug)]
struct StepPlan {
    step: u64,
    dt: f64,
    /// Applied first: `v <- lambda (v - shift)`, `s <- lambda s`.
    lambda: f64,
    shift: [f64; 3],
    /// Standard deviation of one half-kick per component (0 in the HCS).
    kick_sd: f64,
    /// Restart the displacements (window start).
    reset_tracks: bool,
    /// Every displacement `x` is 0 at the start of the step (the previous one closed a segment).
    x_zero: bool,
    /// This step closes an MSD segment; `with_prev`: a previous segment exists.
    segment_end: bool,
    with_prev: bool,
}

/// What one block reports for a step.
#[derive(Clone, Debug, Default)]
struct BlockReport {
    moments: BlockMoments,
    coll: CollisionStats,
    kick: [f64; 3],
    /// `sum |x|^2` at the end of the step, and over a closed segment `sum |d|^2` and
    /// `sum (|d|^2 + 2 d . p)`.
    x2: f64,
    seg_d2: f64,
    seg_q: f64,
    /// Thread time of the opening pass, the collisions and the closing pass.
    stage_s: [f64; 3],
}

#[inline(always)]
fn kick(v: &mut [&mut [f64]; 3], sd: f64, rng: &mut Rng, acc: &mut [f64; 3]) {
    for k in 0..3 {
        for x in v[k].iter_mut() {
            let z: f64 = rng.sample(StandardNormal);
            let dv = sd * z;
            *x += dv;
            acc[k] += dv;
        }
    }
}

/// A block between its opening pass and its collisions: the report so far, the majorant data
/// and the noise stream (thermostat) for the closing half-kick.
struct Opened {
    rep: BlockReport,
    start: BlockStart,
    noise: Option<Rng>,
}

/// What every block of a step shares: the run, the replica, the previous layout to gather from
/// (when there are several blocks) and the step's instructions.
#[derive(Clone, Copy)]
struct Job<'a> {
    cfg: &'a DsmcConfig,
    replica: u64,
    src: Option<(&'a Gas, &'a Layout, &'a [usize])>,
    plan: &'a StepPlan,
}

/// One block's opening: gather (when there are several blocks), restart the tracks, transform,
/// measure, half-kick.
#[inline(always)]
fn open_block<const SPIN: bool, const TRACK: bool>(
    job: &Job<'_>,
    b: usize,
    view: &mut BlockView<'_>,
) -> Opened {
    let Job {
        cfg,
        replica,
        src,
        plan,
    } = *job;
    // the fault injection (tests of the non-finite guard) writes into the gathered block
    let fault = cfg.fault_nan_step == Some(plan.step) && b == 0 && !view.is_empty();
    let fused = src.filter(|_| !fault);
    if let Some((a, lay, offsets)) = src {
        gather(a, lay, offsets, b, view, plan, fused.is_none());
    }
    let mut rep = BlockReport::default();
    if TRACK && plan.reset_tracks {
        for k in 0..3 {
            view.x[k].fill(0.0);
            view.p[k].fill(0.0);
        }
    }
    let mut noise = (plan.kick_sd > 0.0)
        .then(|| stream(cfg.seed, replica, Purpose::Noise, plan.step, b as u64));
    if fault {
        view.v[0][0] = f64::NAN;
    }
    let kick = noise.as_mut().map(|r| (plan.kick_sd, r));
    let prep = match fused {
        Some((a, lay, offsets)) => {
            // the runs of `gather`, in its order
            let run = |j: usize| {
                let (from, _, n) = exchange_run(lay, offsets, b, j);
                let [v0, v1, v2] = &a.v;
                let [s0, s1, s2] = &a.s;
                // wrapping: the spin arrays are empty without SPIN (never read then)
                let ptrs = [v0, v1, v2, s0, s1, s2].map(|x| x.as_ptr().wrapping_add(from));
                (n, Some(ptrs))
            };
            let runs = exchange_runs(lay, offsets, b);
            // SAFETY: the runs fill the block (the chunks, and the extra particle of a long
            // block) and read inside the old gas, a separate allocation whose arrays have the
            // configured shape (asserted by `advance_impl`)
            unsafe { prepare_runs::<SPIN>(view, runs, run, plan.lambda, plan.shift, kick) }
        }
        None => prepare_block::<SPIN>(view, plan.lambda, plan.shift, kick),
    };
    rep.moments = prep.moments;
    rep.kick = prep.kick;
    Opened {
        rep,
        start: prep.start,
        noise,
    }
}

/// One block's closing after its collisions: flush the displacements, half-kick, close the
/// MSD segment.
#[inline(always)]
fn close_block<const TRACK: bool>(
    view: &mut BlockView<'_>,
    plan: &StepPlan,
    mut o: Opened,
    coll: CollisionStats,
) -> BlockReport {
    o.rep.coll = coll;
    if TRACK {
        close_tracks(view, plan, &mut o.rep);
    }
    if let Some(rng) = o.noise.as_mut() {
        kick(&mut view.v, plan.kick_sd, rng, &mut o.rep.kick);
    }
    o.rep
}

/// One block's whole step: open, collide, close, each stage timed.
///
/// Compiled twice on x86-64: for the baseline instruction set and with AVX2 and BMI2
/// (three-operand vector instructions, flag-free shifts: 8 % fewer instructions, 5 % faster in a
/// same-run comparison), chosen at run time by [`wide_instructions`]. Both builds run the same
/// IEEE operations in the same order (Rust never contracts `a * b + c` into an FMA, and FMA is
/// not enabled), so they give the same bytes (tests/isa.rs).
fn block_step<const SPIN: bool, const TRACK: bool>(
    job: &Job<'_>,
    b: usize,
    view: &mut BlockView<'_>,
) -> BlockReport {
    #[cfg(target_arch = "x86_64")]
    if wide_instructions() {
        // SAFETY: the CPU has every feature the wide build is compiled for (checked at run time)
        return unsafe { block_step_wide::<SPIN, TRACK>(job, b, view) };
    }
    block_step_body::<SPIN, TRACK>(job, b, view)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
fn block_step_wide<const SPIN: bool, const TRACK: bool>(
    job: &Job<'_>,
    b: usize,
    view: &mut BlockView<'_>,
) -> BlockReport {
    block_step_body::<SPIN, TRACK>(job, b, view)
}

#[inline(always)]
fn block_step_body<const SPIN: bool, const TRACK: bool>(
    job: &Job<'_>,
    b: usize,
    view: &mut BlockView<'_>,
) -> BlockReport {
    let (cfg, plan) = (job.cfg, job.plan);
    let t0 = std::time::Instant::now();
    let o = open_block::<SPIN, TRACK>(job, b, view);
    let t1 = std::time::Instant::now();
    let mut rng = stream(
        cfg.seed,
        job.replica,
        Purpose::Collisions,
        plan.step,
        b as u64,
    );
    let coll =
        collide_block::<SPIN, TRACK>(&cfg.material, view, o.start, plan.dt, CHECKPOINTS, &mut rng);
    let t2 = std::time::Instant::now();
    let mut rep = close_block::<TRACK>(view, plan, o, coll);
    let t3 = std::time::Instant::now();
    rep.stage_s = [t1 - t0, t2 - t1, t3 - t2].map(|d| d.as_secs_f64());
    rep
}

/// 0: not yet decided; 1: baseline; 2: AVX2 + BMI2.
static ISA: std::sync::atomic::AtomicU8 = std::sync::atomic::AtomicU8::new(0);

/// Whether the block steps run the AVX2 + BMI2 build (decided once from the CPU, unless
/// [`set_wide_instructions`] said otherwise).
pub fn wide_instructions() -> bool {
    match ISA.load(Ordering::Relaxed) {
        1 => false,
        2 => true,
        _ => {
            let wide = cpu_has_wide();
            // a concurrent `set_wide_instructions` may have stored its choice meanwhile: keep it
            let _ = ISA.compare_exchange(0, 1 + wide as u8, Ordering::Relaxed, Ordering::Relaxed);
            ISA.load(Ordering::Relaxed) == 2
        }
    }
}

/// Forces the baseline build (`false`) or, where the CPU has it, the AVX2 + BMI2 one (`true`):
/// for the test that both give the same bytes, and for benchmarks comparing them.
pub fn set_wide_instructions(on: bool) {
    let wide = on && cpu_has_wide();
    ISA.store(1 + wide as u8, Ordering::Relaxed);
}

fn cpu_has_wide() -> bool {
    #[cfg(target_arch = "x86_64")]
    return std::arch::is_x86_feature_detected!("avx2")
        && std::arch::is_x86_feature_detected!("bmi1")
        && std::arch::is_x86_feature_detected!("bmi2")
        && std::arch::is_x86_feature_detected!("lzcnt")
        && std::arch::is_x86_feature_detected!("popcnt");
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The closing pass of the tracers, one sweep: advance every displacement to the end of the step
/// (`x <- x + v dt` from the collisions' `x - v t`, with the velocities before the closing
/// half-kick); sum `|x|^2`; and, when the step closes an MSD segment, its sums, with `p <- x`
/// and `x <- 0`.
#[inline(always)]
fn close_tracks(view: &mut BlockView<'_>, plan: &StepPlan, rep: &mut BlockReport) {
    let (x2, seg_q) = match (plan.segment_end, plan.with_prev) {
        (false, _) => close::<false, false>(view, plan.dt),
        (true, false) => close::<true, false>(view, plan.dt),
        (true, true) => close::<true, true>(view, plan.dt),
    };
    rep.x2 += x2;
    if plan.segment_end {
        rep.seg_d2 += x2;
        rep.seg_q += seg_q;
    }
}

/// [`close_tracks`] for one kind of step (`SEG`: it closes a segment; `PREV`: after another
/// one), four particles at a time side by side (independent sums, so they vectorise); returns
/// `sum |d|^2` and `sum (|d|^2 + 2 d . p)`.
#[inline(always)]
fn close<const SEG: bool, const PREV: bool>(view: &mut BlockView<'_>, dt: f64) -> (f64, f64) {
    let n = view.len();
    let BlockView { v, x, p, .. } = view;
    let v: [&[f64]; 3] = [&v[0][..n], &v[1][..n], &v[2][..n]];
    let [x0, x1, x2] = x;
    let mut x: [&mut [f64]; 3] = [&mut x0[..n], &mut x1[..n], &mut x2[..n]];
    let [p0, p1, p2] = p;
    let mut p: [&mut [f64]; 3] = [&mut p0[..n], &mut p1[..n], &mut p2[..n]];
    let mut acc = ([0.0; CLOSE_LANES], [0.0; CLOSE_LANES]);
    let full = n - n % CLOSE_LANES;
    for i in (0..full).step_by(CLOSE_LANES) {
        // SAFETY: `i + CLOSE_LANES <= n`
        unsafe { close_group::<SEG, PREV, CLOSE_LANES>(&v, &mut x, &mut p, i, dt, &mut acc) };
    }
    for i in full..n {
        // SAFETY: `i + 1 <= n` (one lane)
        unsafe { close_group::<SEG, PREV, 1>(&v, &mut x, &mut p, i, dt, &mut acc) };
    }
    (acc.0.iter().sum(), acc.1.iter().sum())
}

const CLOSE_LANES: usize = 4;
type CloseLanes = [f64; CLOSE_LANES];

/// `M <= CLOSE_LANES` particles from `i` for [`close`]; lanes beyond `M` hold zeros, whose terms
/// are exact zeros, and are not stored.
///
/// # Safety
/// `i + M` must not exceed the length of any of the slices.
#[inline(always)]
unsafe fn close_group<const SEG: bool, const PREV: bool, const M: usize>(
    v: &[&[f64]; 3],
    x: &mut [&mut [f64]; 3],
    p: &mut [&mut [f64]; 3],
    i: usize,
    dt: f64,
    (x2s, q): &mut (CloseLanes, CloseLanes),
) {
    let ld = |a: &[f64]| -> CloseLanes {
        std::array::from_fn(|l| {
            if l < M {
                unsafe { *a.get_unchecked(i + l) }
            } else {
                0.0
            }
        })
    };
    let st = |a: &mut [f64], y: CloseLanes| {
        for (l, &y) in y.iter().enumerate().take(M) {
            unsafe { *a.get_unchecked_mut(i + l) = y };
        }
    };
    let d: [CloseLanes; 3] = std::array::from_fn(|k| {
        let (xk, vk) = (ld(x[k]), ld(v[k]));
        std::array::from_fn(|l| xk[l] + vk[l] * dt)
    });
    let d2: CloseLanes =
        std::array::from_fn(|l| d[0][l] * d[0][l] + d[1][l] * d[1][l] + d[2][l] * d[2][l]);
    for l in 0..CLOSE_LANES {
        x2s[l] += d2[l];
    }
    if SEG {
        if PREV {
            let pp = [ld(p[0]), ld(p[1]), ld(p[2])];
            for l in 0..CLOSE_LANES {
                let dp = d[0][l] * pp[0][l] + d[1][l] * pp[1][l] + d[2][l] * pp[2][l];
                q[l] += d2[l] + 2.0 * dp;
            }
        }
        for k in 0..3 {
            st(p[k], d[k]);
            st(x[k], [0.0; CLOSE_LANES]);
        }
    } else {
        for k in 0..3 {
            st(x[k], d[k]);
        }
    }
}

/// Runs of block `b`'s exchange: the chunks, and the extra particle of a long block.
fn exchange_runs(lay: &Layout, offsets: &[usize], b: usize) -> usize {
    offsets.len() + (lay.len(b) > lay.base) as usize
}

/// Run `j` of block `b`'s exchange as `(index in the old gas, slot in the block, length)`:
/// chunk `j < k` from block `(b + offsets[j]) mod m`, then the extra particle of a long block
/// from its own place.
fn exchange_run(lay: &Layout, offsets: &[usize], b: usize, j: usize) -> (usize, usize, usize) {
    let k = offsets.len();
    if j < k {
        let (lo, hi) = (j * lay.base / k, (j + 1) * lay.base / k);
        (lay.start((b + offsets[j]) % lay.m) + lo, lo, hi - lo)
    } else {
        (lay.start(b) + lay.base, lay.base, 1)
    }
}

/// Fills block `b` of the new layout: chunk `j` comes from block `(b + offsets[j]) mod m` of the
/// old one; the extra particle of a long block stays where it is. Velocities and spins only
/// when `velocities` (otherwise the opening pass reads them from the old gas itself,
/// [`prepare_runs`]).
///
/// Memory traffic is what limits large gases here, so arrays whose content is known are not
/// copied: `x` is 0 after a step that closed an MSD segment (and, like `p`, is cleared anyway
/// at the window start).
#[inline(always)]
fn gather(
    a: &Gas,
    lay: &Layout,
    offsets: &[usize],
    b: usize,
    view: &mut BlockView<'_>,
    plan: &StepPlan,
    velocities: bool,
) {
    let runs = exchange_runs(lay, offsets, b);
    let copy = |dst: &mut [f64], srcv: &[f64]| {
        if dst.is_empty() {
            return;
        }
        for j in 0..runs {
            let (from, slot, n) = exchange_run(lay, offsets, b, j);
            dst[slot..slot + n].copy_from_slice(&srcv[from..from + n]);
        }
    };
    for c in 0..3 {
        if velocities {
            copy(view.v[c], &a.v[c]);
            copy(view.s[c], &a.s[c]);
        }
        if plan.reset_tracks {
            continue;
        }
        if plan.x_zero {
            view.x[c].fill(0.0);
        } else {
            copy(view.x[c], &a.x[c]);
        }
        copy(view.p[c], &a.p[c]);
    }
}

/// Clock checkpoints per step (even: Simpson's rule).
const CHECKPOINTS: usize = 8;

/// Initial state: Maxwellian velocities centred exactly and scaled to `T = 1`; Maxwellian
/// spins scaled to `R = r0` (separate streams, so carrying spins never changes the velocities).
pub fn initial_gas(cfg: &DsmcConfig, replica: u64) -> Gas {
    let n = cfg.particles;
    let mut gas = Gas::new(n, cfg.spin, cfg.track);
    let mut rng = stream(cfg.seed, replica, Purpose::InitVelocity, 0, 0);
    for k in 0..3 {
        for x in gas.v[k].iter_mut() {
            *x = rng.sample(StandardNormal);
        }
    }
    match cfg.start {
        Start::Maxwellian => {}
        Start::OneHot => {
            for k in 0..3 {
                gas.v[k].iter_mut().skip(1).for_each(|x| *x = 0.0);
            }
        }
        Start::Bimodal => {
            for i in 0..n {
                let v = [gas.v[0][i], gas.v[1][i], gas.v[2][i]];
                let len = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                    .sqrt()
                    .max(f64::MIN_POSITIVE);
                let speed = if i % 2 == 0 { 1.0 } else { 0.25 };
                for k in 0..3 {
                    gas.v[k][i] = speed * v[k] / len;
                }
            }
        }
    }
    for k in 0..3 {
        let mean = crate::observe::Sum::of(gas.v[k].iter().copied()) / n as f64;
        gas.v[k].iter_mut().for_each(|x| *x -= mean);
    }
    let v2 = crate::observe::Sum::of((0..3).flat_map(|k| gas.v[k].iter().map(|x| x * x)));
    let f = (3.0 * n as f64 / v2).sqrt();
    gas.v
        .iter_mut()
        .for_each(|a| a.iter_mut().for_each(|x| *x *= f));
    if cfg.spin {
        let mut rng = stream(cfg.seed, replica, Purpose::InitSpin, 0, 0);
        for k in 0..3 {
            for x in gas.s[k].iter_mut() {
                *x = rng.sample(StandardNormal);
            }
        }
        // R = q <s^2>/3 = r0
        let s2 = crate::observe::Sum::of((0..3).flat_map(|k| gas.s[k].iter().map(|x| x * x)));
        let f = if s2 > 0.0 {
            (3.0 * n as f64 * cfg.r0 / (cfg.material.q * s2)).sqrt()
        } else {
            0.0
        };
        gas.s
            .iter_mut()
            .for_each(|a| a.iter_mut().for_each(|x| *x *= f));
    }
    gas
}

/// One replica's complete dynamical state between two steps: the particles, the clocks, the
/// pending transform, the batch being filled and the record so far. Serialisable, so that a
/// checkpoint restores it exactly; random streams are pure functions of (seed, replica, step,
/// block), so no generator state needs saving.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Replica {
    pub replica: u64,
    gas: Gas,
    step: u64,
    tau: f64,
    /// `ln` of the physical velocity unit in internal units (HCS rescaling).
    ln_v: f64,
    t_int: f64,
    lambda: f64,
    shift: [f64; 3],
    in_window: bool,
    window_start_coll: u64,
    batch: BatchAcc,
    batch_index: usize,
    lag_sum: Vec<(f64, f64)>,
    lag_batches: usize,
    counters: Counters,
    rec: ReplicaRecord,
    /// The window is complete (or the run failed: `rec.incomplete` says why).
    pub done: bool,
    /// Scratch buffer of the block exchange (not part of the state).
    #[serde(skip)]
    scratch: Gas,
}

impl Replica {
    pub fn new(cfg: &DsmcConfig, replica: u64) -> Replica {
        let t0 = std::time::Instant::now();
        let gas = initial_gas(cfg, replica);
        let steps_per_batch = steps_per_batch(cfg);
        let mut r = Replica {
            replica,
            gas,
            step: 0,
            tau: 0.0,
            ln_v: 0.0,
            t_int: 1.0,
            lambda: 1.0,
            shift: [0.0; 3],
            in_window: false,
            window_start_coll: 0,
            batch: BatchAcc::default(),
            batch_index: 0,
            lag_sum: vec![(0.0, 0.0); steps_per_batch],
            lag_batches: 0,
            counters: Counters::default(),
            rec: ReplicaRecord::default(),
            done: false,
            // the block exchange's second buffer, built with the state (see `Gas::new`)
            scratch: if Layout::new(cfg.particles, cfg.block_size).m > 1 {
                Gas::new(cfg.particles, cfg.spin, cfg.track)
            } else {
                Gas::default()
            },
        };
        r.rec.timing.init_s = t0.elapsed().as_secs_f64();
        r
    }

    /// Completed batches of the window so far.
    pub fn batches(&self) -> usize {
        self.rec.batches.len()
    }

    pub fn record(&self) -> &ReplicaRecord {
        &self.rec
    }

    /// Whether this state holds `particles` particles with (without) spin and tracking arrays,
    /// every array of full length (a check of a checkpoint against its scene: the stepping
    /// reads the arrays unchecked).
    pub fn matches(&self, particles: usize, spin: bool, track: bool) -> bool {
        self.gas.is_shaped(particles, spin, track)
    }

    /// Collisions performed so far.
    pub fn collisions(&self) -> u64 {
        self.counters.collisions
    }

    /// Steps until the window is complete, `batches` batches are done, or `ctl.stop` is set
    /// (the state then stays consistent, between two steps).
    pub fn advance(&mut self, cfg: &DsmcConfig, ctl: &Control, batches: usize) {
        let t0 = std::time::Instant::now();
        match (cfg.spin, cfg.track) {
            (true, true) => self.advance_impl::<true, true>(cfg, ctl, batches),
            (true, false) => self.advance_impl::<true, false>(cfg, ctl, batches),
            (false, true) => self.advance_impl::<false, true>(cfg, ctl, batches),
            (false, false) => self.advance_impl::<false, false>(cfg, ctl, batches),
        }
        self.rec.timing.step_s += t0.elapsed().as_secs_f64();
    }

    /// The record, with the counters and the averaged MSD against lag filled in.
    pub fn finish(mut self) -> ReplicaRecord {
        let nf = self.gas.len() as f64;
        let c = &mut self.counters;
        if self.lag_batches > 0 {
            let k = self.lag_batches as f64;
            self.rec.msd_lag = self.lag_sum.iter().map(|(t, x)| (t / k, x / k)).collect();
        }
        c.window_tau = self.rec.batches.iter().map(|b| b.tau_len).sum();
        if self.in_window && c.window_collisions_pp == 0.0 {
            c.window_collisions_pp = 2.0 * (c.collisions - self.window_start_coll) as f64 / nf;
        }
        self.rec.counters = *c;
        self.rec
    }

    fn advance_impl<const SPIN: bool, const TRACK: bool>(
        &mut self,
        cfg: &DsmcConfig,
        ctl: &Control,
        batches: usize,
    ) {
        let n = cfg.particles;
        let nf = n as f64;
        // the opening pass reads the old gas through unchecked pointers: a state of another
        // shape (a corrupt checkpoint that bypassed `matches`) must stop here, not be read
        assert!(
            self.gas.is_shaped(n, SPIN, TRACK),
            "replica state does not have the shape of its configuration (see Replica::matches)"
        );
        let lay = Layout::new(n, cfg.block_size);
        if lay.m > 1 && !self.scratch.is_shaped(n, SPIN, TRACK) {
            self.scratch = Gas::new(n, SPIN, TRACK);
        }
        let chunks = cfg.chunks.clamp(1, lay.base.max(1));
        let steps_per_batch = steps_per_batch(cfg);
        let sqrt_pi = std::f64::consts::PI.sqrt();
        let q = cfg.material.q;
        let kick_var_rate = match cfg.drive {
            Drive::Cooling => 0.0,
            Drive::WhiteNoise { chi2 } => chi2,
        };
        let replica = self.replica;
        while !self.done && self.rec.batches.len() < batches {
            if ctl.stop.load(Ordering::Relaxed) {
                return;
            }
            let step = self.step;
            let c = &mut self.counters;
            let coll_pp = 2.0 * c.collisions as f64 / nf;
            let reset_tracks = !self.in_window && coll_pp >= cfg.transient;
            if reset_tracks {
                self.in_window = true;
                self.window_start_coll = c.collisions;
                c.transient_collisions_pp = coll_pp;
                c.transient_tau = self.tau;
            }
            let dt = cfg.dtau * sqrt_pi / (4.0 * self.t_int.sqrt());
            let segment_end = self.in_window && self.batch.steps + 1 == steps_per_batch;
            let plan = StepPlan {
                step,
                dt,
                lambda: self.lambda,
                shift: self.shift,
                kick_sd: (0.5 * kick_var_rate * dt).sqrt(),
                reset_tracks,
                // the previous step completed a batch, so closed a segment and cleared `x`
                x_zero: self.in_window && self.batch.steps == 0 && self.batch_index > 0,
                segment_end,
                with_prev: self.batch_index > 0,
            };
            let offsets: Vec<usize> = if lay.m > 1 {
                let mut r = stream(cfg.seed, replica, Purpose::Mixing, step, 0);
                (0..chunks)
                    .map(|_| ((r.next_u64() as u128 * lay.m as u128) >> 64) as usize)
                    .collect()
            } else {
                Vec::new()
            };
            let reports: Vec<BlockReport> = if lay.m > 1 {
                let job = Job {
                    cfg,
                    replica,
                    src: Some((&self.gas, &lay, offsets.as_slice())),
                    plan: &plan,
                };
                let out = views(&mut self.scratch, &lay)
                    .into_par_iter()
                    .enumerate()
                    .map(|(b, mut view)| block_step::<SPIN, TRACK>(&job, b, &mut view))
                    .collect();
                std::mem::swap(&mut self.gas, &mut self.scratch);
                out
            } else {
                let job = Job {
                    cfg,
                    replica,
                    src: None,
                    plan: &plan,
                };
                let mut vs = views(&mut self.gas, &lay);
                vec![block_step::<SPIN, TRACK>(&job, 0, &mut vs[0])]
            };
            // --- combine, in block order (deterministic whatever the thread count)
            let m = MomentSums::combine(reports.iter().map(|r| &r.moments));
            let snap: Snapshot = m.snapshot(q, SPIN);
            let mut s2_at = [0.0; CHECKPOINTS + 1];
            let mut kick_sum = [0.0; 3];
            let (mut x2, mut seg_q) = (0.0, 0.0);
            let tm = &mut self.rec.timing;
            for r in &reports {
                tm.open_s += r.stage_s[0];
                tm.collide_s += r.stage_s[1];
                tm.close_s += r.stage_s[2];
            }
            for r in &reports {
                c.candidates += r.coll.candidates;
                c.collisions += r.coll.collisions;
                c.majorant_violations += r.coll.violations;
                for (acc, x) in s2_at.iter_mut().zip(&r.coll.s2_at) {
                    *acc += x;
                }
                for k in 0..3 {
                    kick_sum[k] += r.kick[k];
                }
                x2 += r.x2;
                seg_q += r.seg_q;
            }
            ctl.collisions.fetch_add(
                reports.iter().map(|r| r.coll.collisions).sum(),
                Ordering::Relaxed,
            );
            let t_start = snap.t;
            let s_start = s2_at[0];
            let s_end = s2_at[CHECKPOINTS];
            // Non-finite guard: stop, keep what was measured, say where and what.
            let bad = if !(t_start.is_finite() && t_start > 0.0) {
                Some("translational temperature (velocities)")
            } else if !s_end.is_finite() {
                Some("translational energy after the collisions")
            } else if snap.rot.is_some_and(|r| !r.r_temp.is_finite()) {
                Some("rotational temperature (spins)")
            } else if TRACK && !x2.is_finite() {
                Some("tracer displacements")
            } else {
                None
            };
            if let Some(quantity) = bad {
                self.rec.incomplete = Some(
                    RunError::NonFinite {
                        replica,
                        step,
                        quantity,
                    }
                    .to_string(),
                );
                self.done = true;
                return;
            }
            let sq: Vec<f64> = s2_at.iter().map(|s| (s / (3.0 * nf)).sqrt()).collect();
            let dtau = 4.0 / sqrt_pi * simpson(&sq, dt / CHECKPOINTS as f64);
            let ln_v = self.ln_v;
            let ln_t_phys = 2.0 * ln_v + t_start.ln();
            if (step as usize).is_multiple_of(cfg.series_every.max(1)) {
                self.rec.series.push(SeriesPoint {
                    tau: self.tau,
                    collisions_pp: coll_pp,
                    log10_t: ln_t_phys / std::f64::consts::LN_10,
                    log10_r_temp: snap
                        .rot
                        .map(|r| (2.0 * ln_v + r.r_temp.ln()) / std::f64::consts::LN_10),
                    r: snap.rot.map(|r| r.r),
                    a20: snap.a20,
                    a02: snap.rot.map(|r| r.a02),
                    a11: snap.rot.map(|r| r.a11),
                    bbar: snap.rot.map(|r| r.bbar),
                });
            }
            if self.in_window {
                let b = &mut self.batch;
                b.steps += 1;
                b.tau += dtau;
                b.t += ln_t_phys.exp();
                b.a20 += snap.a20;
                if let Some(r) = snap.rot {
                    for (acc, x) in b.rot.iter_mut().zip([r.r, r.a02, r.a11, r.bbar]) {
                        *acc += x;
                    }
                }
                b.ln_t_loss += (s_end / s_start).ln();
                if TRACK {
                    b.x2_by_lag
                        .push((b.tau, x2 / nf * 8.0 / std::f64::consts::PI));
                }
                if b.steps == steps_per_batch {
                    let k = b.steps as f64;
                    let rot = SPIN.then(|| b.rot.map(|x| x / k));
                    let d = (TRACK && self.batch_index > 0)
                        .then(|| 2.0 / 9.0 * (seg_q / nf) * (8.0 / std::f64::consts::PI) / b.tau);
                    self.rec.batches.push(Batch {
                        tau_len: b.tau,
                        t: b.t / k,
                        a20: b.a20 / k,
                        r: rot.map(|x| x[0]),
                        a02: rot.map(|x| x[1]),
                        a11: rot.map(|x| x[2]),
                        bbar: rot.map(|x| x[3]),
                        zeta_star: -0.75 * b.ln_t_loss / b.tau,
                        d_over_de: d,
                    });
                    if TRACK {
                        for (acc, x) in self.lag_sum.iter_mut().zip(&b.x2_by_lag) {
                            acc.0 += x.0;
                            acc.1 += x.1;
                        }
                        self.lag_batches += 1;
                    }
                    self.batch = BatchAcc::default();
                    self.batch_index += 1;
                    let window_pp = 2.0 * (c.collisions - self.window_start_coll) as f64 / nf;
                    if window_pp >= cfg.window {
                        c.window_collisions_pp = window_pp;
                        self.done = true;
                    }
                }
            }
            // --- the next step's transform: momentum is conserved by collisions, so the mean
            // after the step is the mean before it plus the kicks, all removed (pitfall 2; under
            // noise this removes the mean kick)
            let total_v = [
                m.v[0] + kick_sum[0],
                m.v[1] + kick_sum[1],
                m.v[2] + kick_sum[2],
            ];
            self.shift = [total_v[0] / nf, total_v[1] / nf, total_v[2] / nf];
            let t_end = s_end / (3.0 * nf);
            match cfg.drive {
                Drive::Cooling => {
                    self.lambda = if t_end > 0.0 { 1.0 / t_end.sqrt() } else { 1.0 };
                    self.ln_v -= self.lambda.ln();
                    self.t_int = 1.0;
                }
                Drive::WhiteNoise { .. } => {
                    self.lambda = 1.0;
                    self.t_int = t_end.max(f64::MIN_POSITIVE);
                }
            }
            self.tau += dtau;
            self.step += 1;
            c.steps = self.step;
        }
    }
}

fn steps_per_batch(cfg: &DsmcConfig) -> usize {
    ((cfg.batch / cfg.dtau).round() as usize).max(1)
}

/// Runs one replica from its initial state to the end of its window.
pub fn run_replica(cfg: &DsmcConfig, replica: u64, ctl: &Control) -> ReplicaRecord {
    let mut r = Replica::new(cfg, replica);
    r.advance(cfg, ctl, usize::MAX);
    if !r.done && ctl.stop.load(Ordering::Relaxed) {
        r.rec.incomplete = Some("interrupted".into());
    }
    r.finish()
}

fn simpson(ys: &[f64], h: f64) -> f64 {
    let n = ys.len() - 1;
    let mut s = ys[0] + ys[n];
    for (i, y) in ys.iter().enumerate().take(n).skip(1) {
        s += if i % 2 == 1 { 4.0 * y } else { 2.0 * y };
    }
    s * h / 3.0
}

/// Batch accumulator.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
struct BatchAcc {
    steps: usize,
    tau: f64,
    t: f64,
    a20: f64,
    rot: [f64; 4],
    ln_t_loss: f64,
    x2_by_lag: Vec<(f64, f64)>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The opening pass fused into the exchange between blocks gives the blocks the same
    /// contents, to the bit, as the exchange followed by the in-place pass, and the same moments
    /// up to the rounding of their sums (grouped differently), for layouts with and without a
    /// long block's extra particle, chunks that do not divide the blocks, and without spins.
    #[test]
    fn fused_opening_matches_gather_then_transform() {
        use rand::SeedableRng;
        for (n, block, chunks, spin) in [
            (10_001, 4096, 16, true),
            (12_290, 4096, 5, true),
            (9_002, 3000, 7, false),
        ] {
            let mut rng = Rng::seed_from_u64(n as u64);
            let mut a = Gas::new(n, spin, true);
            for arr in a.v.iter_mut().chain(a.s.iter_mut()).chain(a.x.iter_mut()) {
                arr.iter_mut().for_each(|x| *x = rng.random::<f64>() - 0.3);
            }
            for arr in a.p.iter_mut() {
                arr.iter_mut().for_each(|x| *x = rng.random::<f64>());
            }
            let mat = Material::new(0.9, if spin { 0.9 } else { -1.0 }, 0.4).unwrap();
            let mut cfg = DsmcConfig::defaults(mat, n);
            (cfg.spin, cfg.block_size, cfg.chunks) = (spin, block, chunks);
            let lay = Layout::new(n, block);
            assert!(lay.m > 1 && lay.rem > 0, "the layout has a long block");
            let offsets: Vec<usize> = (0..chunks).map(|_| rng.random_range(0..lay.m)).collect();
            let plan = StepPlan {
                step: 3,
                dt: 0.1,
                lambda: 1.25,
                shift: [0.1, -0.2, 0.05],
                kick_sd: 0.0,
                reset_tracks: false,
                x_zero: false,
                segment_end: false,
                with_prev: false,
            };
            let job = Job {
                cfg: &cfg,
                replica: 0,
                src: Some((&a, &lay, &offsets)),
                plan: &plan,
            };
            let (mut fused, mut plain) = (Gas::new(n, spin, true), Gas::new(n, spin, true));
            let opened: Vec<Opened> = views(&mut fused, &lay)
                .iter_mut()
                .enumerate()
                .map(|(b, view)| {
                    if spin {
                        open_block::<true, true>(&job, b, view)
                    } else {
                        open_block::<false, true>(&job, b, view)
                    }
                })
                .collect();
            let prepared: Vec<_> = views(&mut plain, &lay)
                .iter_mut()
                .enumerate()
                .map(|(b, view)| {
                    gather(&a, &lay, &offsets, b, view, &plan, true);
                    if spin {
                        prepare_block::<true>(view, plan.lambda, plan.shift, None)
                    } else {
                        prepare_block::<false>(view, plan.lambda, plan.shift, None)
                    }
                })
                .collect();
            for k in 0..3 {
                for (f, g) in [
                    (&fused.v[k], &plain.v[k]),
                    (&fused.s[k], &plain.s[k]),
                    (&fused.x[k], &plain.x[k]),
                    (&fused.p[k], &plain.p[k]),
                ] {
                    assert!(f.iter().zip(g).all(|(x, y)| x.to_bits() == y.to_bits()));
                }
            }
            for (o, p) in opened.iter().zip(&prepared) {
                let (m, w) = (&o.rep.moments, &p.moments);
                assert_eq!(m.n, w.n);
                assert_eq!(o.start.vmax2.to_bits(), p.start.vmax2.to_bits());
                let sums = |m: &BlockMoments| {
                    [
                        m.v[0], m.v[1], m.v[2], m.v2, m.v4, m.s2, m.s4, m.v2s2, m.vs2,
                    ]
                    .map(|s| s.value())
                };
                // the sums differ by their rounding only (block.rs, CHUNK: 1.7e-15 of the sum
                // of the terms' magnitudes, which is of order 1 to 10 per term here); a lost or
                // doubled particle would move them by order 1
                for (x, y) in sums(m).into_iter().zip(sums(w)) {
                    assert!((x - y).abs() <= 1e-14 * (1.0 + y.abs()), "{x} vs {y}");
                }
            }
        }
    }

    /// The closing pass against a plain loop for every length up to three lane groups (the
    /// lanes' tail once closed only one leftover particle: wrong when the lanes grew to 4).
    #[test]
    fn closing_pass_covers_every_particle() {
        let dt = 0.375;
        for n in 0..=3 * CLOSE_LANES + 1 {
            let f = |k: usize, c: f64| -> Vec<f64> {
                (0..n).map(|i| c + (i * 3 + k) as f64 * 0.25).collect()
            };
            let (v0, x0, p0): (Vec<_>, Vec<_>, Vec<_>) = (0..3)
                .map(|k| (f(k, -1.0), f(k, 0.5), f(k, 2.0)))
                .fold((vec![], vec![], vec![]), |mut a, (v, x, p)| {
                    a.0.push(v);
                    a.1.push(x);
                    a.2.push(p);
                    a
                });
            for (seg, prev) in [(false, false), (true, false), (true, true)] {
                let (mut v, mut x, mut p) = (v0.clone(), x0.clone(), p0.clone());
                let [v_0, v_1, v_2] = &mut v[..] else {
                    unreachable!()
                };
                let [x_0, x_1, x_2] = &mut x[..] else {
                    unreachable!()
                };
                let [p_0, p_1, p_2] = &mut p[..] else {
                    unreachable!()
                };
                let mut view = BlockView {
                    v: [v_0, v_1, v_2],
                    s: [&mut [], &mut [], &mut []],
                    x: [x_0, x_1, x_2],
                    p: [p_0, p_1, p_2],
                };
                let (x2, q) = match (seg, prev) {
                    (false, _) => close::<false, false>(&mut view, dt),
                    (true, false) => close::<true, false>(&mut view, dt),
                    (true, true) => close::<true, true>(&mut view, dt),
                };
                let (mut want_x2, mut want_q) = (0.0, 0.0);
                for i in 0..n {
                    let d: [f64; 3] = std::array::from_fn(|k| x0[k][i] + v0[k][i] * dt);
                    let d2 = d.iter().map(|a| a * a).sum::<f64>();
                    want_x2 += d2;
                    if prev {
                        want_q += d2 + 2.0 * (0..3).map(|k| d[k] * p0[k][i]).sum::<f64>();
                    }
                    for k in 0..3 {
                        let (xw, pw) = if seg { (0.0, d[k]) } else { (d[k], p0[k][i]) };
                        assert_eq!((x[k][i], p[k][i]), (xw, pw), "n {n}, particle {i}");
                    }
                }
                let close_enough = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
                assert!(close_enough(x2, want_x2), "n {n}: {x2} vs {want_x2}");
                assert!(close_enough(q, want_q), "n {n}: {q} vs {want_q}");
            }
        }
    }
}
