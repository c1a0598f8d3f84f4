//! Collisions per second of the DSMC for the default scene (eps = beta = 0.9, q = 0.4, spins
//! and tracers on) at N = 1e4 ... 1e7, on 1 and 2 threads. Stepping time only (the initial
//! state is timed apart), for one replica and for the default scene's two. Run:
//! `cargo bench --bench dsmc_throughput` (optionally `-- QUICK`; `-- FLOORS` stops after the
//! reference loops and the floors of the aim). Each row is the best of three
//! runs; the bare-loop reference of the issue is measured first, in the same run.

use dsmc_core::dsmc::{Control, Drive, DsmcConfig, run_replicas};
use dsmc_core::model::{Material, collide_rough, sample_contact_direction};
use rand::{Rng as _, RngExt, SeedableRng};

fn cfg(n: usize, collisions: f64) -> DsmcConfig {
    DsmcConfig {
        material: Material::new(0.9, 0.9, 0.4).unwrap(),
        particles: n,
        drive: Drive::Cooling,
        spin: true,
        track: true,
        vacf: false,
        distributions: false,
        dtau: 1.0,
        block_size: 4096,
        chunks: 16,
        transient: 0.0,
        auto_transient: false,
        window: collisions,
        batch: 1.0,
        r0: 1.0,
        seed: 1,
        series_every: usize::MAX,
        start: dsmc_core::dsmc::Start::Maxwellian,
        fault_nan_step: None,
        intruder: None,
    }
}

/// One measurement: collisions per second of stepping, stepping wall time, initial-state time,
/// and the blocks' thread time per collision by stage (open, collide, close; ns).
struct Meas {
    rate: f64,
    step: f64,
    init: f64,
    stages_ns: [f64; 3],
}

/// Collisions per second of stepping (initial states timed apart) for `replicas` replicas of
/// `n` particles on `threads` threads, about `total_collisions` in all; the best of `reps`
/// runs (the machine is shared: the fastest run is the least disturbed one).
fn measure(n: usize, threads: usize, replicas: usize, total_collisions: f64, reps: usize) -> Meas {
    // collisions per particle so that the run does about `total_collisions` collisions
    let c = (2.0 * total_collisions / (n * replicas) as f64).max(2.0);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let mut best: Option<Meas> = None;
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        let recs = pool.install(|| run_replicas(&cfg(n, c), replicas, &Control::default()));
        let wall = t0.elapsed().as_secs_f64();
        // replicas start together, so the stepping time is the wall time after the longest start
        let init = recs.iter().map(|r| r.timing.init_s).fold(0.0, f64::max);
        let step = wall - init;
        let collisions: u64 = recs.iter().map(|r| r.counters.collisions).sum();
        let per = |f: fn(&dsmc_core::observe::Timing) -> f64| {
            1e9 * recs.iter().map(|r| f(&r.timing)).sum::<f64>() / collisions as f64
        };
        let m = Meas {
            rate: collisions as f64 / step,
            step,
            init,
            stages_ns: [per(|t| t.open_s), per(|t| t.collide_s), per(|t| t.close_s)],
        };
        if best.as_ref().is_none_or(|b| m.rate > b.rate) {
            best = Some(m);
        }
    }
    best.unwrap()
}

/// A bare collision loop on `n` rough spheres (struct-of-arrays velocities and spins), random
/// pairs of the whole gas, every candidate accepted (no majorant, no clock, no tracers, no
/// observables), the solver's own contact sampler and collision rule; one thread. The gas is
/// rescaled to its starting energy every 10 collisions per particle (5 n collisions; timed with
/// the loop: about one multiply-add per collision), so that it never cools onto its centre of mass, where
/// g = 0; pairs at relative rest, a null event, count as collisions. Nanoseconds per collision.
///
/// `FAST`: pairs by one multiply-shift per index of one random word (the cheapest draw; not
/// exactly uniform, which only makes a floor lower) and unchecked indexing; otherwise rand's
/// exact `random_range` and checked indexing (the reference as it stands).
#[inline(always)]
fn rough_loop<const FAST: bool>(n: usize, collisions: usize, seed: u64) -> f64 {
    let mat = Material::new(0.9, 0.9, 0.4).unwrap();
    let mut rng = dsmc_core::rng::Rng::seed_from_u64(seed);
    let mut v: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..n).map(|_| rng.random::<f64>() - 0.5).collect());
    let mut s: [Vec<f64>; 3] =
        std::array::from_fn(|_| (0..n).map(|_| rng.random::<f64>() - 0.5).collect());
    for a in v.iter_mut() {
        let m = a.iter().sum::<f64>() / n as f64;
        a.iter_mut().for_each(|x| *x -= m);
    }
    let energy = |v: &[Vec<f64>; 3], s: &[Vec<f64>; 3]| -> f64 {
        v.iter().chain(s.iter()).flatten().map(|x| x * x).sum()
    };
    let e0 = energy(&v, &s);
    let (n1, n2) = (n as u64, n as u64 - 1);
    let t0 = std::time::Instant::now();
    let mut done = 0;
    while done < collisions {
        let chunk = (5 * n).min(collisions - done);
        for _ in 0..chunk {
            let (i, mut j) = if FAST {
                let r = rng.next_u64();
                (
                    (((r >> 32) * n1) >> 32) as usize,
                    (((r & 0xFFFF_FFFF) * n2) >> 32) as usize,
                )
            } else {
                (rng.random_range(0..n), rng.random_range(0..n - 1))
            };
            j += (j >= i) as usize;
            // SAFETY (FAST): i, j < n, the length of every array
            let ld = |a: &[Vec<f64>; 3], k: usize| -> [f64; 3] {
                std::array::from_fn(|c| {
                    if FAST {
                        unsafe { *a[c].get_unchecked(k) }
                    } else {
                        a[c][k]
                    }
                })
            };
            let (mut a, mut c) = (ld(&v, i), ld(&v, j));
            let (mut s1, mut s2) = (ld(&s, i), ld(&s, j));
            let v12 = [a[0] - c[0], a[1] - c[1], a[2] - c[2]];
            let g = (v12[0] * v12[0] + v12[1] * v12[1] + v12[2] * v12[2]).sqrt();
            if g == 0.0 {
                // a pair at relative rest cannot collide (the solver never accepts one)
                continue;
            }
            let e = sample_contact_direction(&mut rng, v12, g);
            collide_rough(&mat, e, &mut a, &mut c, &mut s1, &mut s2);
            let st = |a: &mut [Vec<f64>; 3], k: usize, w: [f64; 3]| {
                for (c, &w) in w.iter().enumerate() {
                    if FAST {
                        unsafe { *a[c].get_unchecked_mut(k) = w };
                    } else {
                        a[c][k] = w;
                    }
                }
            };
            st(&mut v, i, a);
            st(&mut v, j, c);
            st(&mut s, i, s1);
            st(&mut s, j, s2);
        }
        done += chunk;
        let f = (e0 / energy(&v, &s)).sqrt();
        v.iter_mut()
            .chain(s.iter_mut())
            .flatten()
            .for_each(|x| *x *= f);
    }
    let ns = 1e9 * t0.elapsed().as_secs_f64() / collisions as f64;
    assert!(energy(&v, &s).is_finite(), "the loop's gas stays finite");
    // keep the state alive (and the loop from being optimised away)
    std::hint::black_box((&v, &s));
    ns
}

/// The reference: [`rough_loop`] as the issue describes it, in the baseline
/// instruction set. Collisions per second.
fn bare_loop(n: usize, collisions: usize) -> f64 {
    1e9 / rough_loop::<false>(n, collisions, 7)
}

/// Floor 1 of the aim: the collision alone on data in L2 cache, [`rough_loop`] with the
/// cheapest pair draw on a gas of one block's size (so every access hits L2). Whatever the
/// solver does per collision includes this work. Nanoseconds per collision.
#[inline(always)]
fn collision_floor_body(n: usize, collisions: usize, seed: u64) -> f64 {
    rough_loop::<true>(n, collisions, seed)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2,bmi1,bmi2,lzcnt,popcnt")]
fn collision_floor_wide(n: usize, collisions: usize, seed: u64) -> f64 {
    collision_floor_body(n, collisions, seed)
}

/// [`collision_floor_body`] in the instruction set the solver's block step runs.
fn collision_floor(n: usize, collisions: usize, seed: u64) -> f64 {
    #[cfg(target_arch = "x86_64")]
    if dsmc_core::dsmc::wide_instructions() {
        // SAFETY: the CPU has these features (that is what `wide_instructions` says)
        return unsafe { collision_floor_wide(n, collisions, seed) };
    }
    collision_floor_body(n, collisions, seed)
}

/// Floor 2 of the aim: the memory traffic of re-drawing the blocks. A gas larger than L2 must
/// bring every particle's `arrays` values into cache and write them back once per step (each
/// step's blocks are new random samples of the gas); this is one plain contiguous copy of
/// `arrays` arrays of `n` values from one buffer to another (no chunking, no computation), the
/// cheapest form of that traffic. Nanoseconds per particle per step.
fn copy_floor(n: usize, arrays: usize, reps: usize) -> f64 {
    let src: Vec<Vec<f64>> = (0..arrays).map(|k| vec![k as f64 + 0.5; n]).collect();
    let mut dst: Vec<Vec<f64>> = (0..arrays).map(|_| vec![0.0; n]).collect();
    let mut best = f64::INFINITY;
    for _ in 0..reps {
        let t0 = std::time::Instant::now();
        for _ in 0..10 {
            for (d, s) in dst.iter_mut().zip(&src) {
                d.copy_from_slice(std::hint::black_box(s));
            }
            std::hint::black_box(&mut dst);
        }
        best = best.min(1e9 * t0.elapsed().as_secs_f64() / (10 * n) as f64);
    }
    best
}

/// The aim's floors, measured in this run, against its 66.7 ns per collision.
fn floors(reps: usize, total: f64) {
    println!(
        "Floors of the aim (1.5e7 collisions/s = 66.7 ns per collision at N = 1e5), 1 thread, best of {reps}"
    );
    let c = (0..reps)
        .map(|r| collision_floor(4096, total as usize / 4, 11 + r as u64))
        .fold(f64::INFINITY, f64::min);
    println!(
        "{:>10} collision alone in L2 (N = 4096, every candidate accepted, no clock, no tracers): {c:.1} ns/collision",
        ""
    );
    // one step has N/2 collisions (each particle collides about once per unit of dtau), so the
    // per-particle traffic counts twice per collision
    for (arrays, what) in [(6, "v, s"), (12, "v, s, x, p")] {
        let p = copy_floor(100_000, arrays, 5 * reps);
        println!(
            "{:>10} block exchange at N = 1e5, {arrays} arrays ({what}) copied once: {:.1} ns/collision at one collision per particle per step",
            "",
            2.0 * p
        );
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "QUICK");
    let total = if quick { 5e6 } else { 4e7 };
    let reps = if quick { 1 } else { 3 };
    println!("best of {reps} runs per row");
    println!(
        "Reference: bare collision loop (random pairs of the whole gas, every candidate accepted, rough spheres, no tracers, no observables), 1 thread"
    );
    for &n in &[10_000usize, 100_000, 10_000_000] {
        let rate = (0..reps)
            .map(|_| bare_loop(n, total as usize / 2))
            .fold(0.0, f64::max);
        println!(
            "{n:>10} bare loop {rate:>14.3e} collisions/s {:>8.1} ns/collision",
            1e9 / rate
        );
    }
    floors(reps, total);
    if std::env::args().any(|a| a == "FLOORS") {
        return;
    }
    println!(
        "DSMC throughput, default scene (eps = beta = 0.9, q = 0.4, rotation + tracers), block 4096, dtau 1"
    );
    println!(
        "1 replica: the blocks of one gas share the threads; 2 replicas (the default scene's): each thread mostly runs its own"
    );
    println!(
        "{:>10} {:>8} {:>8} {:>14} {:>10} {:>10} {:>12} {:>24}",
        "N",
        "replicas",
        "threads",
        "collisions/s",
        "step_s",
        "init_s",
        "ns/collision",
        "open/collide/close ns"
    );
    let mut base = None;
    for &n in &[10_000usize, 100_000, 1_000_000, 10_000_000] {
        for replicas in [1, 2] {
            let mut one = 0.0;
            for threads in [1, 2] {
                let m = measure(n, threads, replicas, total, reps);
                let [o, c, z] = m.stages_ns;
                println!(
                    "{n:>10} {replicas:>8} {threads:>8} {:>14.3e} {:>10.2} {:>10.2} {:>12.1} {:>24}",
                    m.rate,
                    m.step,
                    m.init,
                    1e9 / m.rate,
                    format!("{o:.1}/{c:.1}/{z:.1}")
                );
                if threads == 1 {
                    one = m.rate;
                    if replicas == 1 {
                        base.get_or_insert(m.rate);
                    }
                } else {
                    println!(
                        "{:>10} speed-up on 2 threads: {:.2}; cost per collision against N = 1e4 (1 replica, 1 thread): {:.2}",
                        "",
                        m.rate / one,
                        base.unwrap() / one
                    );
                }
            }
        }
    }
    // the block step's two builds, alternated in this run (same bytes: tests/all/isa.rs)
    println!(
        "baseline vs AVX2 + BMI2 build of the block step, N = 1e5, 1 replica, 1 thread, alternated"
    );
    let mut best = [0.0f64; 2];
    for _ in 0..reps.max(3) {
        for (k, wide) in [false, true].into_iter().enumerate() {
            dsmc_core::dsmc::set_wide_instructions(wide);
            best[k] = best[k].max(measure(100_000, 1, 1, total, 1).rate);
        }
    }
    dsmc_core::dsmc::set_wide_instructions(true);
    println!(
        "{:>10} baseline {:.3e}, wide {:.3e} collisions/s (best of {}): ratio {:.3}{}",
        "",
        best[0],
        best[1],
        reps.max(3),
        best[1] / best[0],
        if dsmc_core::dsmc::wide_instructions() {
            ""
        } else {
            " (this CPU has no AVX2: both ran the baseline)"
        }
    );
}
