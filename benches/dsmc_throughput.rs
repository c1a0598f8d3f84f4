//! Collisions per second of the DSMC for the default scene (eps = beta = 0.9, q = 0.4, spins
//! and tracers on) at N = 1e4 ... 1e7, on 1 and 2 threads. Stepping time only (the initial
//! state is timed apart), for one replica and for the default scene's two. Run:
//! `cargo bench --bench dsmc_throughput` (optionally `-- QUICK`).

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

/// Collisions per second of stepping (initial states timed apart) for `replicas` replicas of
/// `n` particles on `threads` threads, about `total_collisions` in all.
fn measure(n: usize, threads: usize, replicas: usize, total_collisions: f64) -> (f64, f64, f64) {
    // collisions per particle so that the run does about `total_collisions` collisions
    let c = (2.0 * total_collisions / (n * replicas) as f64).max(2.0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let t0 = std::time::Instant::now();
    let recs = pool.install(|| run_replicas(&cfg(n, c), replicas, &Control::default()));
    let wall = t0.elapsed().as_secs_f64();
    // replicas start together, so the stepping time is the wall time after the longest start
    let init = recs.iter().map(|r| r.timing.init_s).fold(0.0, f64::max);
    let step = wall - init;
    let collisions: u64 = recs.iter().map(|r| r.counters.collisions).sum();
    (collisions as f64 / step, step, init)
}

fn main() {
    let quick = std::env::args().any(|a| a == "QUICK");
    let total = if quick { 5e6 } else { 4e7 };
    println!(
        "DSMC throughput, default scene (eps = beta = 0.9, q = 0.4, rotation + tracers), block 4096, dtau 1"
    );
    println!(
        "1 replica: the blocks of one gas share the threads; 2 replicas (the default scene's): each thread mostly runs its own"
    );
    println!(
        "{:>10} {:>8} {:>8} {:>14} {:>10} {:>10} {:>12}",
        "N", "replicas", "threads", "collisions/s", "step_s", "init_s", "ns/collision"
    );
    let mut base = None;
    for &n in &[10_000usize, 100_000, 1_000_000, 10_000_000] {
        for replicas in [1, 2] {
            let mut one = 0.0;
            for threads in [1, 2] {
                let (rate, step, init) = measure(n, threads, replicas, total);
                println!(
                    "{n:>10} {replicas:>8} {threads:>8} {rate:>14.3e} {step:>10.2} {init:>10.2} {:>12.1}",
                    1e9 / rate
                );
                if threads == 1 {
                    one = rate;
                    if replicas == 1 {
                        base.get_or_insert(rate);
                    }
                } else {
                    println!(
                        "{:>10} speed-up on 2 threads: {:.2}; cost per collision against N = 1e4 (1 replica, 1 thread): {:.2}",
                        "",
                        rate / one,
                        base.unwrap() / one
                    );
                }
            }
        }
    }
}
