//! Random initial state: random sequential insertion of non-overlapping spheres, Maxwellian velocities and spins.

use super::{MdConfig, MdError, MdState};
use crate::model::vec3::{V3, norm2};
use crate::rng::{Purpose, stream};
use rand::RngExt;
use rand_distr::StandardNormal;

/// Highest packing fraction accepted for a random start (random sequential addition jams near
/// 0.38 and slows down well before).
pub const MAX_RANDOM_PACKING: f64 = 0.3;

/// Insertion attempts allowed per sphere before giving up.
const ATTEMPTS_PER_SPHERE: usize = 10_000;

/// Stream blocks of the MD purpose (block 0.. are labels inside `Purpose::Md`).
const BLOCK_POSITIONS: u64 = 0;
const BLOCK_VELOCITIES: u64 = 1;
const BLOCK_SPINS: u64 = 2;

/// Run `run`'s initial state: positions by random sequential insertion, velocities Maxwellian,
/// centred exactly and scaled to `T = t0`, spins Maxwellian scaled to `R = r0 t0`.
///
/// With intruders (the last `N0` spheres): they are inserted first (the larger spheres while
/// the box is empty), every pair kept apart by its own contact distance; their velocities and
/// spins are drawn at the gas's temperatures and scaled to `T0 = t0`, `R0 = r0 t0` exactly, and
/// the gas's velocities are centred so that the total momentum `sum m_i v_i` is zero.
pub fn random_state(cfg: &MdConfig, run: u64) -> Result<MdState, MdError> {
    cfg.validate()?;
    let n = cfg.particles;
    let n0 = cfg.intruder_count();
    let ng = n - n0;
    let (l, sigma) = (cfg.box_len, cfg.sigma);
    let s0 = cfg.intruder.map_or(1.0, |i| i.material.size_ratio);
    // contact distance of a pair by species (true: intruder)
    let contact = |a: bool, b: bool| match (a, b) {
        (false, false) => sigma,
        (true, true) => sigma * s0,
        _ => 0.5 * sigma * (1.0 + s0),
    };
    let reach = cfg.intruder.map_or(sigma, |i| sigma * i.max_contact());
    let mut rng = stream(cfg.seed, run, Purpose::Md, 0, BLOCK_POSITIONS);
    // an insertion grid of cells at least one contact distance wide: only 27 cells to check
    let m = ((l / reach).floor() as usize).clamp(1, 256);
    let cw = l / m as f64;
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); m * m * m];
    let cell_of = |p: &V3| -> [usize; 3] { p.map(|x| ((x / cw) as usize).min(m - 1)) };
    let mut pos: Vec<V3> = Vec::with_capacity(n);
    // species of each inserted sphere: the intruders come first
    let is_intruder = |k: usize| k < n0;
    let mut attempts = 0usize;
    let limit = ATTEMPTS_PER_SPHERE.saturating_mul(n);
    while pos.len() < n {
        attempts += 1;
        if attempts > limit {
            return Err(MdError::BadInput {
                field: "particles",
                value: format!(
                    "{n} (only {} inserted at packing fraction {:.3})",
                    pos.len(),
                    cfg.packing_fraction()
                ),
                allowed: "a packing fraction random insertion reaches".into(),
            });
        }
        let p: V3 = [
            rng.random::<f64>() * l,
            rng.random::<f64>() * l,
            rng.random::<f64>() * l,
        ];
        let c = cell_of(&p);
        let mine = is_intruder(pos.len());
        let mut free = true;
        'scan: for dz in -1i64..=1 {
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let w = |c: usize, d: i64| (c as i64 + d).rem_euclid(m as i64) as usize;
                    let idx = (w(c[2], dz) * m + w(c[1], dy)) * m + w(c[0], dx);
                    for &j in &cells[idx] {
                        let q = pos[j as usize];
                        let mut d2 = 0.0;
                        for k in 0..3 {
                            let mut d = p[k] - q[k];
                            d -= l * (d / l).round();
                            d2 += d * d;
                        }
                        let s = contact(mine, is_intruder(j as usize));
                        if d2 < s * s {
                            free = false;
                            break 'scan;
                        }
                    }
                }
            }
        }
        if free {
            cells[(c[2] * m + c[1]) * m + c[0]].push(pos.len() as u32);
            pos.push(p);
        }
    }
    if n0 > 0 {
        // inserted intruders first; stored gas first
        pos.rotate_left(n0);
        return Ok(with_intruders(cfg, run, pos, ng));
    }
    let mut vel = gaussian(cfg, run, BLOCK_VELOCITIES, n);
    let mut mean = [0.0; 3];
    for v in &vel {
        for k in 0..3 {
            mean[k] += v[k] / n as f64;
        }
    }
    for v in vel.iter_mut() {
        for k in 0..3 {
            v[k] -= mean[k];
        }
    }
    // T = m <v^2>/3
    let v2: f64 = vel.iter().map(|v| norm2(*v)).sum();
    let f = (3.0 * n as f64 * cfg.t0 / (cfg.mass * v2)).sqrt();
    vel.iter_mut().for_each(|v| *v = v.map(|x| x * f));
    // R = q m <s^2>/3
    let mut spin = gaussian(cfg, run, BLOCK_SPINS, n);
    let s2: f64 = spin.iter().map(|s| norm2(*s)).sum();
    let f = (3.0 * n as f64 * cfg.r0 * cfg.t0 / (cfg.material.q * cfg.mass * s2)).sqrt();
    spin.iter_mut().for_each(|s| *s = s.map(|x| x * f));
    Ok(MdState { pos, vel, spin })
}

/// Velocities and spins of a state with intruders (`pos`: gas first, then the intruders).
fn with_intruders(cfg: &MdConfig, run: u64, pos: Vec<V3>, ng: usize) -> MdState {
    let n = pos.len();
    let n0 = n - ng;
    let it = cfg.intruder.expect("only with intruders");
    let (m0, q0) = (it.material.mass_ratio, it.material.q0);
    let (m, t0, q) = (cfg.mass, cfg.t0, cfg.material.q);
    let mut vel = gaussian(cfg, run, BLOCK_VELOCITIES, n);
    let mut spin = gaussian(cfg, run, BLOCK_SPINS, n);
    let mean = |v: &[V3]| -> V3 {
        let mut s = [0.0; 3];
        for x in v {
            for k in 0..3 {
                s[k] += x[k] / v.len() as f64;
            }
        }
        s
    };
    let scale_to = |v: &mut [V3], sum_sq: f64| {
        let have: f64 = v.iter().map(|x| norm2(*x)).sum();
        let f = (sum_sq / have).sqrt();
        v.iter_mut().for_each(|x| *x = x.map(|c| c * f));
    };
    let (gas, intr) = vel.split_at_mut(ng);
    // intruders: centred among themselves when there are several, T0 = m0 m <v0^2>/3 = t0
    if n0 >= 2 {
        let c = mean(intr);
        intr.iter_mut()
            .for_each(|x| *x = [x[0] - c[0], x[1] - c[1], x[2] - c[2]]);
    }
    scale_to(intr, 3.0 * n0 as f64 * t0 / (m0 * m));
    // gas: centred, then the intruders' momentum taken up (w), and T = m <v^2>/3 = t0
    let c = mean(gas);
    gas.iter_mut()
        .for_each(|x| *x = [x[0] - c[0], x[1] - c[1], x[2] - c[2]]);
    let mut p0 = [0.0; 3];
    for x in intr.iter() {
        for k in 0..3 {
            p0[k] += m0 * x[k];
        }
    }
    let w = p0.map(|p| -p / ng as f64);
    let target = 3.0 * ng as f64 * t0 / m - ng as f64 * norm2(w);
    scale_to(gas, target.max(0.0));
    gas.iter_mut()
        .for_each(|x| *x = [x[0] + w[0], x[1] + w[1], x[2] + w[2]]);
    // spins: R = q m <s^2>/3 = r0 t0 and R0 = q0 m0 m <s0^2>/3 = r0 t0
    let (sg, si) = spin.split_at_mut(ng);
    scale_to(sg, 3.0 * ng as f64 * cfg.r0 * t0 / (q * m));
    scale_to(si, 3.0 * n0 as f64 * cfg.r0 * t0 / (q0 * m0 * m));
    MdState { pos, vel, spin }
}

fn gaussian(cfg: &MdConfig, run: u64, block: u64, n: usize) -> Vec<V3> {
    let mut rng = stream(cfg.seed, run, Purpose::Md, 0, block);
    (0..n)
        .map(|_| {
            let a: f64 = rng.sample(StandardNormal);
            let b: f64 = rng.sample(StandardNormal);
            let c: f64 = rng.sample(StandardNormal);
            [a, b, c]
        })
        .collect()
}
