//! MD benchmark: collisions per second of the event-driven engine at the paper's density.
//!
//! `cargo run --release --example md_bench [--engine-only] [collisions_per_particle] [cell_spacings...]`
//! (`--reps=K`: K engine runs from independent initial states per size and spacing, summed)
//! runs N = 8000 and N = 64000 (box scaled to keep `phi = 0.0146`), eps = 0.9, beta = 0.9,
//! q = 0.4, one thread, and then a full `run_md` of 1000 collisions per particle (deep cooling).

use dsmc_core::dsmc::Control;
use dsmc_core::md::{Engine, MdConfig, random_state, run_md_with_extras};
use dsmc_core::model::Material;
use std::time::Instant;

/// CPU seconds of this thread, so that a machine shared with other jobs still gives the cost on
/// one core: the scheduler's nanosecond count when the kernel keeps it, else utime + stime
/// (10 ms ticks).
fn cpu_seconds() -> f64 {
    if let Some(ns) = std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .filter(|&ns| ns > 0.0)
    {
        return ns * 1e-9;
    }
    let stat = std::fs::read_to_string("/proc/thread-self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = after
        .split_whitespace()
        .filter_map(|x| x.parse().ok())
        .collect();
    // fields 14 and 15 of stat; `after` starts at field 3 (the state letter is not a number)
    if f.len() > 12 {
        (f[10] + f[11]) / 100.0
    } else {
        f64::NAN
    }
}

fn main() {
    let engine_only = std::env::args().any(|a| a == "--engine-only");
    // `--n=8000` restricts the engine runs to one size (for valgrind runs)
    let only_n: Option<usize> =
        std::env::args().find_map(|a| a.strip_prefix("--n=").and_then(|x| x.parse().ok()));
    let reps: u64 = std::env::args()
        .find_map(|a| a.strip_prefix("--reps=").and_then(|x| x.parse().ok()))
        .unwrap_or(1);
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let cpp = args.first().copied().unwrap_or(20.0);
    let spacings: Vec<f64> = if args.len() > 1 {
        args[1..].to_vec()
    } else {
        vec![0.65]
    };
    let mat = Material::new(0.9, 0.9, 0.4).unwrap();
    for &n in &[8000usize, 64000] {
        if only_n.is_some_and(|k| k != n) {
            continue;
        }
        let mut cfg = MdConfig::paper(mat, 1);
        cfg.particles = n;
        cfg.box_len = 132.0 * (n as f64 / 8000.0).cbrt();
        let states: Vec<_> = (0..reps).map(|r| random_state(&cfg, r).unwrap()).collect();
        for &k in &spacings {
            let target = k * cfg.density().powf(-1.0 / 3.0);
            let goal = (cpp * n as f64 / 2.0) as u64;
            let (mut wall, mut s, mut events) = (0.0, 0.0, 0u64);
            let mut stats = dsmc_core::md::EngineStats::default();
            let (mut cells, mut energy) = (0, 0.0);
            for state in &states {
                let mut eng =
                    Engine::new(mat, cfg.sigma, cfg.box_len, target, state.clone(), 0.0).unwrap();
                let start = Instant::now();
                let cpu0 = cpu_seconds();
                while eng.stats.collisions < goal {
                    eng.step();
                    events += 1;
                }
                wall += start.elapsed().as_secs_f64();
                s += cpu_seconds() - cpu0;
                stats.crossings += eng.stats.crossings;
                stats.stale += eng.stats.stale;
                cells = eng.cells_per_side();
                energy = eng.energy();
            }
            let goal = goal * reps;
            println!(
                "N = {n:6}  cells/side = {:3} ({:.2} spacings)  wall {:.2} s  cpu {:.2} s  per cpu-second: collisions {:.3e}  \
                 events {:.3e}  ns/collision = {:.0}  crossings/collision = {:.2}  stale/collision = {:.2}  \
                 final energy {:.15e}",
                cells,
                k,
                wall,
                s,
                goal as f64 / s,
                events as f64 / s,
                1e9 * s / goal as f64,
                stats.crossings as f64 / goal as f64,
                stats.stale as f64 / goal as f64,
                energy
            );
        }
    }
    if engine_only {
        return;
    }
    // the whole driver: deep cooling over 1000 collisions per particle at N = 8000
    let mut cfg = MdConfig::paper(mat, 2);
    cfg.transient = 0.0;
    cfg.window = 1000.0;
    let ctl = Control::default();
    let start = Instant::now();
    let cpu0 = cpu_seconds();
    let (rec, ex) = run_md_with_extras(&cfg, 0, &ctl).unwrap();
    let wall = start.elapsed().as_secs_f64();
    let s = cpu_seconds() - cpu0;
    let last = rec.series.last().unwrap();
    println!(
        "run_md N = 8000, {:.0} collisions per particle: wall {wall:.2} s, cpu {:.2} s, collisions per cpu-second = {:.3e}, final log10(T/T0) = {:.1}, \
         homogeneous = {} (S(kmin) = {:.2}, cell variance = {:.3} vs {:.3})",
        rec.counters.window_collisions_pp,
        s,
        rec.counters.collisions as f64 / s,
        last.log10_t,
        ex.homogeneity.homogeneous,
        ex.homogeneity.structure_kmin,
        ex.homogeneity.cell_variance,
        ex.homogeneity.cell_variance_poisson
    );
}
