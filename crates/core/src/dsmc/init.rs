//! A replica's initial state: the start distribution of velocities and spins, centred and scaled.

use super::config::{DsmcConfig, Start};
use crate::gas::Gas;
use crate::rng::{Purpose, stream};
use rand::RngExt;
use rand_distr::StandardNormal;

/// Initial state: Maxwellian velocities centred exactly and scaled to `T = 1`; Maxwellian
/// spins scaled to `R = r0` (separate streams, so carrying spins never changes the velocities).
pub fn initial_gas(cfg: &DsmcConfig, replica: u64) -> Gas {
    let n = cfg.particles;
    let mut gas = Gas::with_vacf(n, cfg.spin, cfg.track, cfg.vacf);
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

/// The intruders' initial state: Maxwellian velocities at `T0 = start_t0_over_t` (the gas has
/// `T = 1`: variance `T0/m0` per component) and spins at `R0 = start_r0_over_t`, from their own
/// streams (so that the gas's state is the same with and without them). Not centred: the
/// intruders exchange momentum with the gas, their mean is not conserved.
pub fn initial_intruders(cfg: &DsmcConfig, replica: u64) -> Gas {
    let Some(ic) = cfg.intruder.as_ref() else {
        return Gas::default();
    };
    let n = ic.count;
    let m0 = ic.material.mass_ratio;
    let mut g = Gas::new(n, ic.spin, cfg.track);
    let mut rng = stream(cfg.seed, replica, Purpose::IntruderInit, 0, 0);
    let sd = (ic.start_t0_over_t / m0).sqrt();
    for k in 0..3 {
        for x in g.v[k].iter_mut() {
            *x = sd * rng.sample::<f64, _>(StandardNormal);
        }
    }
    if ic.spin {
        // R0 = q0 m0 <s0^2>/3
        let sd = (ic.start_r0_over_t / (ic.material.q0 * m0)).sqrt();
        for k in 0..3 {
            for x in g.s[k].iter_mut() {
                *x = sd * rng.sample::<f64, _>(StandardNormal);
            }
        }
    }
    g
}
