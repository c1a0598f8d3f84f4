//! Collisions per second of the DSMC for the default scene (eps = beta = 0.9, q = 0.4, spins
//! and tracers on) at N = 1e4 ... 1e7, on 1 and 2 threads. Stepping time only (the initial
//! state is timed apart). Run: `cargo bench --bench dsmc_throughput` (optionally `-- QUICK`).

use dsmc::dsmc::{Control, Drive, DsmcConfig, run_replicas};
use dsmc::model::Material;

fn cfg(n: usize, collisions: f64) -> DsmcConfig {
    DsmcConfig {
        material: Material::new(0.9, 0.9, 0.4).unwrap(),
        particles: n,
        drive: Drive::Cooling,
        spin: true,
        track: true,
        dtau: 1.0,
        block_size: 4096,
        chunks: 16,
        transient: 0.0,
        window: collisions,
        batch: 1.0,
        r0: 1.0,
        seed: 1,
        series_every: usize::MAX,
        start: dsmc::dsmc::Start::Maxwellian,
        fault_nan_step: None,
    }
}

fn measure(n: usize, threads: usize, total_collisions: f64) -> (f64, f64, f64) {
    // collisions per particle so that the run does about `total_collisions` collisions
    let c = (2.0 * total_collisions / n as f64).max(2.0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let recs = pool.install(|| run_replicas(&cfg(n, c), 1, &Control::default()));
    let r = &recs[0];
    let rate = r.counters.collisions as f64 / r.timing.step_s;
    (rate, r.timing.step_s, r.timing.init_s)
}

fn main() {
    let quick = std::env::args().any(|a| a == "QUICK");
    let total = if quick { 5e6 } else { 4e7 };
    println!(
        "DSMC throughput, default scene (eps = beta = 0.9, q = 0.4, rotation + tracers), block 4096, dtau 1"
    );
    println!(
        "{:>10} {:>8} {:>14} {:>10} {:>10} {:>12}",
        "N", "threads", "collisions/s", "step_s", "init_s", "ns/collision"
    );
    let mut base = None;
    for &n in &[10_000usize, 100_000, 1_000_000, 10_000_000] {
        let mut one = 0.0;
        for threads in [1, 2] {
            let (rate, step, init) = measure(n, threads, total);
            println!(
                "{n:>10} {threads:>8} {rate:>14.3e} {step:>10.2} {init:>10.2} {:>12.1}",
                1e9 / rate
            );
            if threads == 1 {
                one = rate;
                base.get_or_insert(rate);
            } else {
                println!(
                    "{:>10} speed-up on 2 threads: {:.2}; cost per collision against N = 1e4 (1 thread): {:.2}",
                    "",
                    rate / one,
                    base.unwrap() / one
                );
            }
        }
    }
}
