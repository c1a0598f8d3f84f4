//! The MD driver: the rescaled-time clock, samples, batches and MSD segments, rescaling of the cooling gas, homogeneity and collapse checks.
//!
//! `T` changes only at collisions, so the rescaled time `tau = int dt / tau_c` is integrated
//! exactly, event by event. Samples fall at regular `tau` (every [`SAMPLE_DTAU`] or a little
//! less, so that a batch holds a whole number of them); at every batch boundary all particles
//! are brought to the current time, velocities and spins are rescaled together to `T = t0` and
//! the total momentum is removed (pitfalls 1 and 2), and every event is predicted afresh.
//!
//! With `vacf`, every batch (MSD segment) starts from origins `u_i`, the gas spheres'
//! velocities just after the rescaling at its start; each sample adds `sum u.v` and
//! `sum v^2`, so `C(s) = sum u.v / sqrt(sum u^2 sum v^2)` (normalised by the instantaneous
//! temperatures, as the DSMC's), and the batch's Green–Kubo value is
//! `D/D_E = (4/9) <c(0) . X~(S)>` with `c(0) = u/sqrt(2 T_u/m)` and `X~ = kx x` the reduced
//! displacement over the batch (`X~(S) = int_0^S c ds` exactly, the displacement being
//! integrated exactly between collisions): no quadrature error, only the truncation at the
//! batch length `S`. Like the MSD's, the first batch's value is not used (the two routes
//! then share their batches).
//!
//! With intruders, `T`, `R`, the cumulants, the gas's MSD and the clock are the gas spheres'
//! (the clock's `n` and `g2` are those of all `N` spheres counted as gas spheres, so that an
//! intruder identical to the gas changes nothing). Rescaling applies the gas's factor to the
//! intruders' velocities and spins too, and removes the total momentum `sum m_i v_i` (intruders
//! with their mass). Displacements are measured relative to the mass-weighted centre of mass of
//! all spheres (at rest: it is not the intruders' own sample mean, which would take `1/N0` off
//! their MSD). The intruders' batch values ([`IntruderBatch`]) use their raw moments (no sample
//! mean subtracted, for the same reason: at `N0 = 80` it would take 1.25 % off `T0`), and their
//! ratios are taken of sums pooled over the batch's samples, each sample normalised by the gas's
//! instantaneous `T` and `R` (a ratio per sample over `N0` intruders is biased by `O(1/N0)`:
//! `-2/(3 N0)` in `a20` of a Maxwellian, `+2/(3 N0)` in `r0`).

use super::engine::{Engine, EngineStats, Event, Intruders, MdState};
use super::modes::Modes;
use super::{MdConfig, MdError};
use crate::dsmc::Control;
use crate::model::vec3::{V3, dot, norm2};
use crate::observe::{
    Batch, BlockMoments, Counters, Histograms, IntruderBatch, MomentSums, ReplicaRecord,
    SeriesPoint, Snapshot,
};
use std::sync::atomic::Ordering;

/// Target sampling interval in rescaled time.
pub const SAMPLE_DTAU: f64 = 0.5;
/// Default TC-model duration, in mean free times: about 2e-5 of all collisions are affected
/// in a homogeneous gas, far below any statistical error here.
pub const DEFAULT_TC: f64 = 1e-5;
/// Engine cells about this many mean interparticle spacings `n^(-1/3)` wide (never less than
/// `sigma`): fastest in examples/md_bench.rs at the paper's density.
pub const CELL_SPACINGS: f64 = 0.65;
/// With intruders the cells are at least the largest contact distance wide: up to this many
/// times the gas's own cell width (a neighbour scan then costs up to its cube in gas scans).
pub const MAX_CELL_GROWTH: f64 = 2.0;
/// A sample interval with this many times the collisions of a homogeneous gas is a collapse.
const STALL_FACTOR: f64 = 100.0;
/// Homogeneity thresholds: window means of `|rho_k|^2/N` at the smallest `k` and of the cell
/// occupation variance over its mean, relative to their Poisson values.
const MAX_STRUCTURE: f64 = 2.0;
const MAX_CELL_VARIANCE: f64 = 1.5;
/// A batch's worth of samples in a row with under this fraction of the collisions of a
/// homogeneous gas ends the run (marked incomplete): the energy sits in a collective flow, the
/// gas is far from homogeneous, and the window in collisions per particle would take forever.
const STARVE_FRACTION: f64 = 0.01;

/// How homogeneous the gas stayed over the measurement window.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Homogeneity {
    /// Window mean of `|rho_k|^2 / N` over the three smallest wave vectors `2 pi/L e_a`
    /// (grows exponentially when clusters form).
    pub structure_kmin: f64,
    /// Its value for uncorrelated points (1) and for equilibrium hard spheres at this packing
    /// (Carnahan–Starling compressibility `S(0)`).
    pub structure_poisson: f64,
    pub structure_hs: f64,
    /// Window mean of `sum_c (n_c - N/K)^2 / N` over the `K` engine cells, and its value for
    /// uncorrelated points, `1 - 1/K`.
    pub cell_variance: f64,
    pub cell_variance_poisson: f64,
    pub cells: usize,
    /// `(structure_kmin, cell_variance)` per batch.
    pub per_batch: Vec<(f64, f64)>,
    /// `structure_kmin < 2` and `cell_variance < 1.5 (1 - 1/K)`.
    pub homogeneous: bool,
    /// Window mean of the transverse (shear) momentum modes at `k = 2 pi/L` over their
    /// thermal value `sum_i m_i^2 v_b,i^2` (1 for uncorrelated velocities; [`super::modes`]),
    /// and of the longitudinal ones.
    pub shear_kmin: f64,
    pub longitudinal_kmin: f64,
    /// `(shear, longitudinal)` per batch.
    pub velocity_modes_per_batch: Vec<(f64, f64)>,
}

/// What an MD run measured besides its [`ReplicaRecord`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MdExtras {
    pub homogeneity: Homogeneity,
    pub stats: EngineStats,
    pub packing_fraction: f64,
    pub g2: f64,
    pub cells_per_side: usize,
    /// TC-model duration used, in mean free times.
    pub tc_time: f64,
    /// The intruders' run facts (only with intruders).
    pub intruders: Option<IntruderExtras>,
}

/// What an MD run with intruders records about them besides the batches.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct IntruderExtras {
    /// `N0` and the concentration `x0 = N0/N`.
    pub count: usize,
    pub concentration: f64,
    /// Collisions of an intruder with a gas sphere, and of two intruders.
    pub intruder_gas_collisions: u64,
    pub intruder_intruder_collisions: u64,
    /// Packing fraction of all spheres with the intruders' own diameter.
    pub packing_fraction_total: f64,
}

/// One run from its random initial state, with its extras.
pub fn run_md_with_extras(
    cfg: &MdConfig,
    run: u64,
    ctl: &Control,
) -> Result<(ReplicaRecord, MdExtras), MdError> {
    let t0 = std::time::Instant::now();
    let state = super::random_state(cfg, run)?;
    let init_s = t0.elapsed().as_secs_f64();
    let mut out = run_md_from_state(cfg, run, state, ctl)?;
    out.0.timing.init_s += init_s;
    Ok(out)
}

/// Moment sums of velocities and spins (blocks of 4096 combined with compensation).
fn moments(vel: &[V3], spin: &[V3], spin_on: bool) -> MomentSums {
    let blocks: Vec<BlockMoments> = vel
        .chunks(4096)
        .zip(spin.chunks(4096))
        .map(|(v, s)| {
            let mut b = BlockMoments::default();
            for (v, s) in v.iter().zip(s) {
                if spin_on {
                    b.add_vs(*v, *s)
                } else {
                    b.add_v(*v)
                }
            }
            b
        })
        .collect();
    MomentSums::combine(&blocks)
}

/// Batch accumulator (as the DSMC's).
#[derive(Default)]
struct BatchAcc {
    samples: usize,
    t: f64,
    a20: f64,
    rot: [f64; 4],
    structure: f64,
    cellvar: f64,
    shear: f64,
    longitudinal: f64,
    x2_by_lag: Vec<(f64, f64)>,
    /// Intruders: sums over samples and intruders of `x, x^2, y, y^2, x y, z` (see
    /// [`intruder_sums`]) and the count of terms; `<X0~^2>` by lag.
    i_sums: [f64; 6],
    i_terms: f64,
    i_x2_by_lag: Vec<(f64, f64)>,
    /// VACF: `(sum u.v, sum v^2)` over the gas spheres per sample.
    uv_by_lag: Vec<(f64, f64)>,
}

/// The intruders' constants in the driver.
#[derive(Clone, Copy)]
struct IntrCtx {
    it: Intruders,
    /// Both the gas and the intruder rough (the intruder's spin is then measured).
    rough: bool,
}

/// One sample's sums over the intruders of `x = m0 v0^2/T`, `x^2`, `y = m0 q0 s0^2/R`, `y^2`,
/// `x y` and `z = m0 q0 s0^2/T` (`T`, `R` the gas's at that instant, per unit gas mass):
/// `<x> = 3 T0/T`, `<y> = 3 R0/R`, `<z> = 3 R0/T`, and pooled over a batch
/// `a20 = 0.6 <x^2>/<x>^2 - 1`, `a02 = 0.6 <y^2>/<y>^2 - 1`, `a11 = <x y>/(<x><y>) - 1`.
fn intruder_sums(ctx: &IntrCtx, gas: &Snapshot, v: &[V3], s: &[V3]) -> [f64; 6] {
    let im = &ctx.it.material;
    let kx = im.mass_ratio / gas.t;
    let rot = gas.rot.filter(|_| ctx.rough);
    let (ky, kz) = rot.map_or((0.0, 0.0), |r| {
        let e = im.mass_ratio * im.q0;
        (e / r.r_temp, e / gas.t)
    });
    let mut acc = [0.0; 6];
    for (i, vi) in v.iter().enumerate() {
        let x = kx * norm2(*vi);
        acc[0] += x;
        acc[1] += x * x;
        if rot.is_some() {
            let s2 = norm2(s[i]);
            let y = ky * s2;
            acc[2] += y;
            acc[3] += y * y;
            acc[4] += x * y;
            acc[5] += kz * s2;
        }
    }
    acc
}

/// The state of the driver between samples.
struct Driver<'a> {
    cfg: &'a MdConfig,
    run: u64,
    eng: Engine,
    nf: f64,
    /// Gas spheres `0..ng` (all `nf` spheres without intruders).
    ng: usize,
    ngf: f64,
    intr: Option<IntrCtx>,
    /// `dtau/dt = kc sqrt(T)` and `X~ = kx X`.
    kc: f64,
    kx: f64,
    tc: f64,
    tau: f64,
    rate: f64,
    /// `rate` at `T = 1e-200 t0`.
    rate_floor: f64,
    /// `ln` of the factor from internal to physical velocities (grows as the gas is rescaled).
    ln_v: f64,
    spin_on: bool,
    occupation: Vec<u32>,
}

impl Driver<'_> {
    /// Moment sums of the gas spheres.
    fn moments(&mut self) -> MomentSums {
        let (spin_on, ng) = (self.spin_on, self.ng);
        let (v, s) = self.eng.velocities_and_spins();
        moments(&v[..ng], &s[..ng], spin_on)
    }

    /// The intruders' sums of one sample against the gas's `snap` ([`intruder_sums`]).
    fn intruder_sums(&mut self, snap: &Snapshot) -> Option<[f64; 6]> {
        let ctx = self.intr?;
        let ng = self.ng;
        let (v, s) = self.eng.velocities_and_spins();
        Some(intruder_sums(&ctx, snap, &v[ng..], &s[ng..]))
    }

    /// The velocity to remove: the gas's mean without intruders, the centre-of-mass velocity
    /// `sum m_i v_i / sum m_i` with them.
    fn drift(&mut self, m: &MomentSums) -> V3 {
        let Some(ctx) = self.intr else {
            return m.v.map(|x| x / m.n);
        };
        let m0 = ctx.it.material.mass_ratio;
        let ng = self.ng;
        let v = self.eng.velocities();
        let mut p = m.v;
        for x in &v[ng..] {
            for k in 0..3 {
                p[k] += m0 * x[k];
            }
        }
        let mass = m.n + m0 * (v.len() - ng) as f64;
        p.map(|x| x / mass)
    }

    /// Displacement of the mass-weighted centre of mass of all spheres (with intruders).
    fn cm_displacement(&self) -> V3 {
        let m0 = self.intr.map_or(1.0, |c| c.it.material.mass_ratio);
        let (mut s, mut mass) = ([0.0; 3], 0.0);
        for i in 0..self.eng.len() {
            let w = if i < self.ng { 1.0 } else { m0 };
            let d = self.eng.displacement(i);
            for k in 0..3 {
                s[k] += w * d[k];
            }
            mass += w;
        }
        s.map(|x| x / mass)
    }

    fn t_internal(&self, m: &MomentSums) -> f64 {
        self.cfg.mass * m.snapshot(self.cfg.material.q, false).t
    }

    fn set_rate(&mut self) -> Result<(), MdError> {
        let t = self.cfg.mass * self.eng.v2sum() / (3.0 * self.ngf);
        if !(t.is_finite() && t > 0.0) {
            return Err(MdError::NonFinite {
                run: self.run,
                step: self.eng.stats.collisions,
                quantity: "translational temperature (or it vanished)",
            });
        }
        self.rate = self.kc * t.sqrt();
        // the TC duration is counted in mean free times tau_c = 1/rate
        self.eng.set_tc(self.tc / self.rate);
        Ok(())
    }

    /// Processes events until `tau` reaches `target`; more than `limit` collisions, more than
    /// `event_limit` events, or a vanishing temperature is a collapse (so the loop always ends).
    fn advance_to(&mut self, target: f64, limit: u64, event_limit: u64) -> Result<(), MdError> {
        let start = self.eng.stats.collisions;
        let expected = 0.5 * self.nf * SAMPLE_DTAU;
        let mut events = 0u64;
        loop {
            events += 1;
            if events > event_limit {
                return Err(MdError::Collapse {
                    step: self.eng.stats.collisions,
                    detail: format!(
                        "{events} events within {SAMPLE_DTAU} tau without reaching the next sample (tau = {:.3})",
                        self.tau
                    ),
                });
            }
            let te = self.eng.next_time();
            let tau_e = self.tau + (te - self.eng.time()) * self.rate;
            if tau_e >= target {
                let ts = self.eng.time() + (target - self.tau) / self.rate;
                self.eng.set_time(ts.min(te));
                self.tau = target;
                return Ok(());
            }
            self.tau = tau_e;
            if self.eng.step() == Event::Collision {
                self.rate = self.kc * (self.cfg.mass * self.eng.v2sum() / (3.0 * self.ngf)).sqrt();
                // the TC duration follows the mean free time continuously: a collapse cools
                // the gas by many decades within one sample
                self.eng.set_tc(self.tc / self.rate);
                let done = self.eng.stats.collisions - start;
                if done > limit {
                    return Err(MdError::Collapse {
                        step: self.eng.stats.collisions,
                        detail: format!(
                            "{done} collisions within {SAMPLE_DTAU} tau (a homogeneous gas has about {:.0}) \
                             at tau = {:.3}: an inelastic-collapse sequence or runaway clustering; \
                             enable or lengthen the TC model (tc_time), or lower the density",
                            expected, self.tau
                        ),
                    });
                }
                if !self.rate.is_finite() {
                    return Err(MdError::NonFinite {
                        run: self.run,
                        step: self.eng.stats.collisions,
                        quantity: "translational temperature",
                    });
                }
                // internal T is rescaled to t0 every batch: falling 200 decades within one
                // sample is a collapse (and would underflow the moments)
                if self.rate <= self.rate_floor {
                    return Err(MdError::Collapse {
                        step: self.eng.stats.collisions,
                        detail: format!(
                            "the temperature fell by over 200 decades within {SAMPLE_DTAU} tau ({done} collisions) \
                             at tau = {:.3}: all relative motion is being dissipated",
                            self.tau
                        ),
                    });
                }
            }
        }
    }

    /// Rescales velocities and spins to `T = t0` and removes the total momentum.
    fn rescale(&mut self, m: &MomentSums) -> Result<(), MdError> {
        let t = self.t_internal(m);
        let lambda = (self.cfg.t0 / t).sqrt();
        if !(lambda.is_finite() && lambda > 0.0) {
            return Err(MdError::NonFinite {
                run: self.run,
                step: self.eng.stats.collisions,
                quantity: "rescaling factor",
            });
        }
        let shift = self.drift(m);
        self.eng.rescale(lambda, shift);
        self.ln_v -= lambda.ln();
        self.set_rate()
    }

    /// `sum_i |d_i - dbar|^2` of the displacements since the segment start (centre of mass
    /// removed) over the gas spheres, and over the intruders (with intruders).
    fn msd_sum(&self) -> (f64, f64) {
        if self.intr.is_some() {
            let c = self.cm_displacement();
            let (mut g, mut o) = (0.0, 0.0);
            for i in 0..self.eng.len() {
                let d = self.eng.displacement(i);
                let x = norm2([d[0] - c[0], d[1] - c[1], d[2] - c[2]]);
                if i < self.ng {
                    g += x;
                } else {
                    o += x;
                }
            }
            return (g, o);
        }
        let (mut s2, mut s) = (0.0, [0.0; 3]);
        for i in 0..self.eng.len() {
            let d = self.eng.displacement(i);
            s2 += norm2(d);
            for k in 0..3 {
                s[k] += d[k];
            }
        }
        (s2 - norm2(s) / self.nf, 0.0)
    }

    /// The modes at `k = 2 pi/L` along each axis: `|rho_k|^2/N`, the transverse and the
    /// longitudinal momentum modes over their thermal values ([`super::modes`]), and the cell
    /// variance ratio.
    fn homogeneity(&mut self) -> Modes {
        let k = std::f64::consts::TAU / self.cfg.box_len;
        let mut m = super::modes::ModeSums::default();
        for i in 0..self.eng.len() {
            let w = if i < self.ng {
                1.0
            } else {
                self.eng.mass_ratio(i)
            };
            m.add(k, self.eng.position(i), self.eng.velocity(i), w);
        }
        let (sk, shear, longitudinal) = m.ratios(self.nf);
        self.eng.cell_occupation(&mut self.occupation);
        let mean = self.nf / self.occupation.len() as f64;
        let var = self
            .occupation
            .iter()
            .map(|&c| (c as f64 - mean).powi(2))
            .sum::<f64>()
            / self.nf;
        Modes {
            structure: sk,
            shear,
            longitudinal,
            cell_variance: var,
        }
    }

    /// Sets the VACF origins to the gas spheres' velocities now; returns `sum u^2`.
    fn set_origins(&self, u: &mut [V3]) -> f64 {
        let mut u2 = 0.0;
        for (i, x) in u.iter_mut().enumerate() {
            *x = self.eng.velocity(i);
            u2 += norm2(*x);
        }
        u2
    }

    /// `(sum u.v, sum v^2)` over the gas spheres now.
    fn uv(&self, u: &[V3]) -> (f64, f64) {
        let (mut uv, mut v2) = (0.0, 0.0);
        for (i, x) in u.iter().enumerate() {
            let v = self.eng.velocity(i);
            uv += dot(*x, v);
            v2 += norm2(v);
        }
        (uv, v2)
    }

    fn point(&self, snap: &Snapshot) -> SeriesPoint {
        let ln10 = std::f64::consts::LN_10;
        let ln_t = 2.0 * self.ln_v + (self.cfg.mass * snap.t / self.cfg.t0).ln();
        let rot = snap.rot.filter(|_| self.spin_on);
        SeriesPoint {
            tau: self.tau,
            collisions_pp: 2.0 * self.eng.stats.collisions as f64 / self.nf,
            log10_t: ln_t / ln10,
            log10_r_temp: rot
                .map(|r| (2.0 * self.ln_v + (self.cfg.mass * r.r_temp / self.cfg.t0).ln()) / ln10),
            r: rot.map(|r| r.r),
            a20: snap.a20,
            a02: rot.map(|r| r.a02),
            a11: rot.map(|r| r.a11),
            bbar: rot.map(|r| r.bbar),
        }
    }
}

/// One run from a given state (checked: no overlaps; positions are wrapped into the box).
pub fn run_md_from_state(
    cfg: &MdConfig,
    run: u64,
    state: MdState,
    ctl: &Control,
) -> Result<(ReplicaRecord, MdExtras), MdError> {
    cfg.validate()?;
    let clock = std::time::Instant::now();
    if state.pos.len() != cfg.particles {
        return Err(MdError::BadInput {
            field: "state",
            value: format!("{} spheres", state.pos.len()),
            allowed: format!("particles = {}", cfg.particles),
        });
    }
    let n = cfg.particles;
    let nf = n as f64;
    let n0 = cfg.intruder_count();
    let ng = n - n0;
    let dens = cfg.density();
    let g2 = cfg.g2();
    let sqrt_pi = std::f64::consts::PI.sqrt();
    let coef = 4.0 * sqrt_pi * g2 * cfg.sigma.powi(2) * dens;
    let tc = cfg.tc_time.unwrap_or(super::DEFAULT_TC);
    let cell_target = CELL_SPACINGS * dens.powf(-1.0 / 3.0);
    let eng = Engine::with_intruders(
        cfg.material,
        cfg.sigma,
        cfg.box_len,
        cell_target,
        state,
        0.0,
        cfg.intruder,
    )?;
    let init_s = clock.elapsed().as_secs_f64();
    let mut d = Driver {
        cfg,
        run,
        eng,
        nf,
        ng,
        ngf: ng as f64,
        intr: cfg.intruder.map(|it| IntrCtx {
            it,
            rough: !cfg.material.is_smooth() && !it.material.is_smooth(),
        }),
        kc: coef / cfg.mass.sqrt(),
        kx: coef / std::f64::consts::SQRT_2,
        tc,
        tau: 0.0,
        rate: 0.0,
        rate_floor: coef / cfg.mass.sqrt() * (1e-200 * cfg.t0).sqrt(),
        ln_v: 0.0,
        spin_on: !cfg.material.is_smooth(),
        occupation: Vec::new(),
    };
    d.set_rate()?;
    // the initial temperature is t0 up to round-off; the physical clock starts from it
    d.ln_v = 0.5 * (cfg.t0 / (cfg.mass * d.eng.v2sum() / (3.0 * d.ngf))).ln();

    let spb = ((cfg.batch / SAMPLE_DTAU).ceil() as usize).max(1);
    let dts = cfg.batch / spb as f64;
    let limit = (STALL_FACTOR * 0.5 * nf * dts).ceil() as u64 + 1000;
    // crossings per sample of a Maxwellian gas: N dts 3 <|v_x|> / (cw dtau/dt), T-independent
    let crossings = nf * dts * 3.0 * (2.0 / (std::f64::consts::PI * cfg.mass)).sqrt()
        / (d.eng.cell_width() * d.kc);
    let event_limit = (STALL_FACTOR * (0.5 * nf * dts + crossings + nf)).min(1e15) as u64 + 100_000;
    let q = cfg.material.q;
    let kx2 = d.kx * d.kx;
    let mut rec = ReplicaRecord::default();
    let mut c = Counters::default();
    let mut in_window = false;
    let mut hist = Histograms::new(d.spin_on);
    let mut window_start_coll = 0u64;
    let mut since_rescale = 0usize;
    let mut batch = BatchAcc::default();
    let mut batch_index = 0usize;
    let mut batch_ln_t0 = 0.0;
    let mut lag_sum: Vec<(f64, f64)> = vec![(0.0, 0.0); spb];
    let mut lag_sum0: Vec<(f64, f64)> = vec![(0.0, 0.0); spb];
    let mut batch_icoll = 0u64;
    let mut prev: Vec<V3> = vec![[0.0; 3]; n];
    // VACF origins of the gas spheres and their sum u^2; lag sums (lag, C) over batches
    let mut origin: Vec<V3> = vec![[0.0; 3]; if cfg.vacf { ng } else { 0 }];
    let mut origin_u2 = 0.0;
    let mut vacf_sum: Vec<(f64, f64)> = vec![(0.0, 0.0); if cfg.vacf { spb + 1 } else { 0 }];
    let mut vacf_batches = 0usize;
    let mut hom = Homogeneity {
        structure_poisson: 1.0,
        structure_hs: {
            let p = cfg.packing_fraction();
            (1.0 - p).powi(4) / (1.0 + 4.0 * p + 4.0 * p * p - 4.0 * p.powi(3) + p.powi(4))
        },
        cells: d.eng.cells_per_side().pow(3),
        cell_variance_poisson: 1.0 - 1.0 / (d.eng.cells_per_side().pow(3) as f64),
        ..Default::default()
    };
    let mut reported = 0u64;
    let mut sample: u64 = 0;
    let mut starved = 0usize;
    let mut m = d.moments();
    rec.series.push(d.point(&m.snapshot(q, d.spin_on)));
    loop {
        if ctl.stop.load(Ordering::Relaxed) {
            rec.incomplete = Some("interrupted".into());
            break;
        }
        let coll_pp = 2.0 * d.eng.stats.collisions as f64 / nf;
        if !in_window && coll_pp >= cfg.transient {
            in_window = true;
            window_start_coll = d.eng.stats.collisions;
            c.transient_collisions_pp = coll_pp;
            c.transient_tau = d.tau;
            d.rescale(&m)?;
            d.eng.reset_displacements();
            if cfg.vacf {
                origin_u2 = d.set_origins(&mut origin);
            }
            since_rescale = 0;
            m = d.moments();
            batch_ln_t0 = 2.0 * d.ln_v + (d.t_internal(&m) / cfg.t0).ln();
            batch_icoll = d.eng.stats.intruder_collisions;
        }
        let target = d.tau + dts;
        let before = d.eng.stats.collisions;
        let res = d.advance_to(target, limit, event_limit);
        ctl.collisions
            .fetch_add(d.eng.stats.collisions - reported, Ordering::Relaxed);
        reported = d.eng.stats.collisions;
        res?;
        sample += 1;
        let expected = 0.5 * nf * dts;
        if ((d.eng.stats.collisions - before) as f64) < STARVE_FRACTION * expected {
            starved += 1;
            if starved >= spb {
                rec.incomplete = Some(format!(
                    "collisions nearly stopped at tau = {:.1} (under {STARVE_FRACTION} of the homogeneous rate \
                     for {spb} samples): the gas is no longer homogeneous",
                    d.tau
                ));
                break;
            }
        } else {
            starved = 0;
        }
        d.set_rate()?;
        m = d.moments();
        let snap = m.snapshot(q, d.spin_on);
        if !(snap.t.is_finite() && snap.a20.is_finite()) {
            return Err(MdError::NonFinite {
                run,
                step: d.eng.stats.collisions,
                quantity: "velocity moments",
            });
        }
        let point = d.point(&snap);
        if sample.is_multiple_of(cfg.series_every.max(1) as u64) {
            rec.series.push(point);
        }
        since_rescale += 1;
        if !in_window {
            if since_rescale == spb {
                d.rescale(&m)?;
                since_rescale = 0;
            }
            continue;
        }
        batch.samples += 1;
        if cfg.distributions {
            let (v, s) = d.eng.velocities_and_spins();
            let spin = d.spin_on && !s.is_empty();
            hist.add(ng, |i| v[i], |i| if spin { s[i] } else { [0.0; 3] });
        }
        if let Some(sums) = d.intruder_sums(&snap) {
            for (acc, x) in batch.i_sums.iter_mut().zip(sums) {
                *acc += x;
            }
            batch.i_terms += n0 as f64;
        }
        batch.t += (point.log10_t * std::f64::consts::LN_10).exp();
        batch.a20 += snap.a20;
        if let Some(r) = snap.rot.filter(|_| d.spin_on) {
            for (acc, x) in batch.rot.iter_mut().zip([r.r, r.a02, r.a11, r.bbar]) {
                *acc += x;
            }
        }
        let modes = d.homogeneity();
        batch.structure += modes.structure;
        batch.cellvar += modes.cell_variance;
        batch.shear += modes.shear;
        batch.longitudinal += modes.longitudinal;
        if cfg.vacf {
            batch.uv_by_lag.push(d.uv(&origin));
        }
        let (x2, x20) = d.msd_sum();
        let lag = batch.samples as f64 * dts;
        batch.x2_by_lag.push((lag, x2 / d.ngf * kx2));
        if n0 > 0 {
            batch.i_x2_by_lag.push((lag, x20 / n0 as f64 * kx2));
        }
        if batch.samples < spb {
            continue;
        }
        // --- close the batch and its MSD segment
        let k = batch.samples as f64;
        let tau_len = k * dts;
        let dbar = if n0 > 0 {
            d.cm_displacement()
        } else {
            let mut dbar = [0.0; 3];
            for i in 0..n {
                let x = d.eng.displacement(i);
                for a in 0..3 {
                    dbar[a] += x[a] / nf;
                }
            }
            dbar
        };
        let (mut seg_q, mut seg_q0, mut seg_ud) = (0.0, 0.0, 0.0);
        for (i, p) in prev.iter_mut().enumerate() {
            let x = d.eng.displacement(i);
            let x = [x[0] - dbar[0], x[1] - dbar[1], x[2] - dbar[2]];
            let q = norm2(x) + 2.0 * dot(x, *p);
            if i < ng {
                seg_q += q;
                if let Some(u) = origin.get(i) {
                    seg_ud += dot(*u, x);
                }
            } else {
                seg_q0 += q;
            }
            *p = x;
        }
        let intruder = d.intr.map(|ctx| {
            let im = &ctx.it.material;
            let [x, x2, y, y2, xy, z] = batch.i_sums.map(|a| a / batch.i_terms);
            let t0t = x / 3.0;
            let rot = ctx.rough.then(|| {
                [
                    y / 3.0,
                    z / 3.0,
                    z / x,
                    0.6 * y2 / (y * y) - 1.0,
                    xy / (x * y) - 1.0,
                ]
            });
            let icoll = d.eng.stats.intruder_collisions - batch_icoll;
            // the Maxwellian intruder–gas rate at the gas's own density (1 - x0) N/L^3, in
            // units of the clock's 1/tau_c
            let nu01 =
                im.cross_section * (0.5 * (1.0 + t0t / im.mass_ratio)).sqrt() * (ng as f64 / nf);
            IntruderBatch {
                t0_over_t: t0t,
                r0_over_r: rot.map(|x| x[0]),
                r0_over_t: rot.map(|x| x[1]),
                r0: rot.map(|x| x[2]),
                a20: 0.6 * x2 / (x * x) - 1.0,
                a02: rot.map(|x| x[3]),
                a11: rot.map(|x| x[4]),
                d0_over_de: (batch_index > 0)
                    .then(|| 2.0 / 9.0 * seg_q0 / n0 as f64 * kx2 / tau_len),
                nu_over_nu01: icoll as f64 / (n0 as f64 * tau_len) / nu01,
            }
        });
        let ln_t1 = point.log10_t * std::f64::consts::LN_10;
        let rot = d.spin_on.then(|| batch.rot.map(|x| x / k));
        rec.batches.push(Batch {
            tau_len,
            t: batch.t / k,
            a20: batch.a20 / k,
            r: rot.map(|x| x[0]),
            a02: rot.map(|x| x[1]),
            a11: rot.map(|x| x[2]),
            bbar: rot.map(|x| x[3]),
            zeta_star: -0.75 * (ln_t1 - batch_ln_t0) / tau_len,
            d_over_de: (batch_index > 0).then(|| 2.0 / 9.0 * seg_q / d.ngf * kx2 / tau_len),
            d_over_de_gk: (cfg.vacf && batch_index > 0).then(|| {
                // c(0) = u / sqrt(2 T_u/m), X~ = kx x
                let t_u = cfg.mass * origin_u2 / (3.0 * d.ngf);
                4.0 / 9.0 * (seg_ud / d.ngf) * d.kx / (2.0 * t_u / cfg.mass).sqrt()
            }),
            intruder,
        });
        hom.per_batch.push((batch.structure / k, batch.cellvar / k));
        hom.velocity_modes_per_batch
            .push((batch.shear / k, batch.longitudinal / k));
        if cfg.distributions {
            rec.dist
                .push(std::mem::replace(&mut hist, Histograms::new(d.spin_on)));
        }
        for (acc, x) in lag_sum.iter_mut().zip(&batch.x2_by_lag) {
            acc.0 += x.0;
            acc.1 += x.1;
        }
        for (acc, x) in lag_sum0.iter_mut().zip(&batch.i_x2_by_lag) {
            acc.0 += x.0;
            acc.1 += x.1;
        }
        if cfg.vacf && batch_index > 0 {
            vacf_sum[0].1 += 1.0;
            for (k, (uv, v2)) in batch.uv_by_lag.iter().enumerate() {
                let acc = &mut vacf_sum[k + 1];
                acc.0 += batch.x2_by_lag[k].0;
                acc.1 += uv / (origin_u2 * v2).sqrt();
            }
            vacf_batches += 1;
        }
        batch = BatchAcc::default();
        batch_index += 1;
        d.eng.reset_displacements();
        d.rescale(&m)?;
        if cfg.vacf {
            origin_u2 = d.set_origins(&mut origin);
        }
        since_rescale = 0;
        batch_ln_t0 = ln_t1;
        batch_icoll = d.eng.stats.intruder_collisions;
        let window_pp = 2.0 * (d.eng.stats.collisions - window_start_coll) as f64 / nf;
        if window_pp >= cfg.window {
            c.window_collisions_pp = window_pp;
            break;
        }
    }
    if batch_index > 0 {
        let b = batch_index as f64;
        rec.msd_lag = lag_sum.iter().map(|(t, x)| (t / b, x / b)).collect();
        if n0 > 0 {
            rec.intruder_msd_lag = lag_sum0.iter().map(|(t, x)| (t / b, x / b)).collect();
        }
        if vacf_batches > 0 {
            let k = vacf_batches as f64;
            rec.vacf_lag = vacf_sum.iter().map(|(t, x)| (t / k, x / k)).collect();
        }
        hom.structure_kmin = hom.per_batch.iter().map(|x| x.0).sum::<f64>() / b;
        hom.cell_variance = hom.per_batch.iter().map(|x| x.1).sum::<f64>() / b;
        hom.shear_kmin = hom
            .velocity_modes_per_batch
            .iter()
            .map(|x| x.0)
            .sum::<f64>()
            / b;
        hom.longitudinal_kmin = hom
            .velocity_modes_per_batch
            .iter()
            .map(|x| x.1)
            .sum::<f64>()
            / b;
    }
    hom.homogeneous = hom.structure_kmin < MAX_STRUCTURE * hom.structure_poisson
        && hom.cell_variance < MAX_CELL_VARIANCE * hom.cell_variance_poisson;
    c.steps = sample;
    c.collisions = d.eng.stats.collisions;
    c.intruder_collisions = d.eng.stats.intruder_collisions;
    c.window_tau = rec.batches.iter().map(|b| b.tau_len).sum();
    if c.window_collisions_pp == 0.0 && in_window {
        c.window_collisions_pp = 2.0 * (d.eng.stats.collisions - window_start_coll) as f64 / nf;
    }
    rec.counters = c;
    rec.timing.init_s = init_s;
    rec.timing.step_s = clock.elapsed().as_secs_f64() - init_s;
    let extras = MdExtras {
        homogeneity: hom,
        stats: d.eng.stats,
        packing_fraction: cfg.packing_fraction(),
        g2,
        cells_per_side: d.eng.cells_per_side(),
        tc_time: tc,
        intruders: cfg.intruder.map(|it| IntruderExtras {
            count: it.count,
            concentration: it.count as f64 / nf,
            intruder_gas_collisions: d.eng.stats.intruder_collisions,
            intruder_intruder_collisions: d.eng.stats.intruder_pairs,
            packing_fraction_total: cfg.total_packing_fraction(),
        }),
    };
    Ok((rec, extras))
}
