//! The candidate clock of a block: candidates come at the mean spacing `1/rate` of the
//! candidates' Poisson process from a random phase, so a step of length `dt` holds `rate dt`
//! candidates on average (and, while the rate stays put, always the integer just below or above).

use dsmc::dsmc::{BlockStart, BlockView, collide_block};
use dsmc::model::Material;
use rand::SeedableRng;

/// Candidates of one step of a block of `g` particles all moving alike (no pair can collide, so
/// the majorant, hence the rate, never changes), with stream `seed`.
fn candidates(g: usize, dt: f64, seed: u64) -> (u64, f64) {
    let (mut a, mut b, mut c) = (vec![0.3; g], vec![-0.4; g], vec![1.2; g]);
    let mut e: [Vec<f64>; 9] = Default::default();
    let [e0, e1, e2, e3, e4, e5, e6, e7, e8] = &mut e;
    let mut view = BlockView {
        v: [&mut a, &mut b, &mut c],
        s: [e0, e1, e2],
        x: [e3, e4, e5],
        p: [e6, e7, e8],
    };
    let v2 = 0.3f64 * 0.3 + 0.4 * 0.4 + 1.2 * 1.2;
    let start = BlockStart {
        s2: g as f64 * v2,
        vmax2: v2,
    };
    let mut rng = dsmc::rng::Rng::seed_from_u64(seed);
    let mat = Material::new(0.9, -1.0, 0.4).unwrap();
    let st = collide_block::<false, false>(&mat, &mut view, start, dt, 8, &mut rng);
    assert_eq!(st.collisions, 0);
    // the majorant 2 max |v| and the rate G gmax / 2 of the block loop
    let rate = 0.5 * g as f64 * (2.0 * v2.sqrt() + 1e-300);
    (st.candidates, rate * dt)
}

#[test]
fn a_step_holds_rate_times_dt_candidates_on_average() {
    let (g, dt) = (1000, 0.01237);
    let runs = 400;
    let mut counts = Vec::new();
    let mut expected = 0.0;
    for seed in 0..runs {
        let (k, e) = candidates(g, dt, seed);
        expected = e;
        // while the rate is constant the count is the integer just below or just above
        assert!((k as f64 - e).abs() < 1.0, "count {k} against rate dt {e}");
        counts.push(k as f64);
    }
    let mean = counts.iter().sum::<f64>() / runs as f64;
    let var = counts.iter().map(|k| (k - mean).powi(2)).sum::<f64>() / (runs - 1) as f64;
    let se = (var / runs as f64).sqrt();
    println!(
        "mean candidates {mean:.4} +- {se:.4} against rate dt = {expected:.4} ({:.2} stderr)",
        (mean - expected).abs() / se
    );
    // the fractional part of rate dt is the probability of the upper count: a Bernoulli mean,
    // checked to 4 stderr
    assert!((mean - expected).abs() <= 4.0 * se);
}
