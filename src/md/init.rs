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
pub fn random_state(cfg: &MdConfig, run: u64) -> Result<MdState, MdError> {
    cfg.validate()?;
    let n = cfg.particles;
    let (l, sigma) = (cfg.box_len, cfg.sigma);
    let mut rng = stream(cfg.seed, run, Purpose::Md, 0, BLOCK_POSITIONS);
    // an insertion grid of cells at least one diameter wide: only 27 cells to check
    let m = ((l / sigma).floor() as usize).clamp(1, 256);
    let cw = l / m as f64;
    let mut cells: Vec<Vec<u32>> = vec![Vec::new(); m * m * m];
    let cell_of = |p: &V3| -> [usize; 3] { p.map(|x| ((x / cw) as usize).min(m - 1)) };
    let mut pos: Vec<V3> = Vec::with_capacity(n);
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
                        if d2 < sigma * sigma {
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
