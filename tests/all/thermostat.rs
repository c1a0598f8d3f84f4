//! White-noise thermostat: steady temperature from the energy balance, the white-noise a2 of
//! smooth spheres, equipartition of the driven elastic rough gas, and D/D_E with its theory.

use crate::common;
use common::{assert_close, est, run, scene};
use dsmc::run::Units;

#[test]
fn steady_temperature_matches_the_energy_balance() {
    // Heating m chi^2 balances collisional cooling zeta T (PHYSICS.md) with zeta = 2 zeta*/tau_E,
    // i.e. T^(3/2) = 3 sqrt(pi) chi^2 / (16 zeta*) in internal units, zeta* measured directly
    // from the collisional energy loss. The error of the prediction is (2/3) of the relative
    // error of zeta*; tolerance 3 combined stderr.
    let s = scene(
        r#"{"mode": "thermostat", "particles": 20000, "transient": 30, "collisions_per_particle": 200, "replicas": 2, "thermostat": {"temperature": 1.0}}"#,
    );
    let out = dsmc::run::run(&s, &dsmc::dsmc::Control::default()).unwrap();
    let chi = out.noise.unwrap().chi;
    let recs = out.records;
    let t = est(&recs, |b| Some(b.t));
    let z = est(&recs, |b| Some(b.zeta_star));
    let chi2 = Units::of(&s).chi2_internal(chi);
    let tb = (chi2 * 3.0 * std::f64::consts::PI.sqrt() / (16.0 * z.mean)).powf(2.0 / 3.0);
    let tb_se = tb * (2.0 / 3.0) * z.rel();
    let combined = dsmc::observe::estimate::Estimate {
        mean: t.mean,
        stderr: (t.stderr.powi(2) + tb_se.powi(2)).sqrt(),
        samples: t.samples,
        dof: t.dof,
    };
    assert_close("steady T vs energy balance", combined, tb, 3.0, 0.0);
    let dr = est(&recs, |b| b.r);
    println!(
        "r = {:.5} +- {:.5} (Maxwell white-noise r = q(1+beta)/(1+2q-beta) = 0.84444)",
        dr.mean, dr.stderr
    );
}

#[test]
fn smooth_spheres_eps_08_white_noise_a2() {
    // Reference: an independent DSMC, a2 = -0.0096(4) (PHYSICS.md), 3 combined stderr; and the
    // first-Sonine van Noije-Ernst value 16(1-e)(1-2e^2)/(241-177e+30e^2(1-e)) = -0.00868
    // within 3 stderr + 15 % of |a2| (the first Sonine approximation is 5-12 % off).
    let s = scene(
        r#"{"mode": "thermostat", "eps": 0.8, "beta": -1.0, "particles": 20000, "transient": 30, "collisions_per_particle": 300, "replicas": 2, "observables": []}"#,
    );
    let recs = run(&s);
    let a2 = est(&recs, |b| Some(b.a20));
    let e = 0.8f64;
    let vne =
        16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (241.0 - 177.0 * e + 30.0 * e * e * (1.0 - e));
    assert_close(
        "a2 vs van Noije-Ernst (white noise)",
        a2,
        vne,
        3.0,
        0.15 * vne.abs(),
    );
    let independent = dsmc::observe::estimate::Estimate {
        mean: a2.mean,
        stderr: (a2.stderr.powi(2) + 0.0004f64.powi(2)).sqrt(),
        samples: a2.samples,
        dof: a2.dof,
    };
    assert_close(
        "a2 vs independent DSMC -0.0096(4)",
        independent,
        -0.0096,
        3.0,
        0.0,
    );
}

#[test]
fn driven_elastic_rough_gas_keeps_equipartition() {
    // eps = beta = 1: collisions conserve energy, so the noise heats the gas without bound;
    // with heating slow against collisions (chi^2 = 5e-4 in internal units: T grows about 5 %
    // over the run) the spins follow at once: r = 1 and the cumulants vanish, up to a lag
    // of order (heating rate)/(collision rate) ~ 2e-4, below the error. 3 stderr each.
    let base = r#""mode": "thermostat", "eps": 1.0, "beta": 1.0, "particles": 20000, "transient": 20, "collisions_per_particle": 200, "replicas": 2, "observables": ["spin", "spin_cumulants"]"#;
    let s0 = scene(&format!("{{{base}, \"thermostat\": {{\"chi\": 1.0}}}}"));
    let chi = (5e-4 / Units::of(&s0).chi2_internal(1.0)).sqrt();
    let recs = run(&scene(&format!(
        "{{{base}, \"thermostat\": {{\"chi\": {chi}}}}}"
    )));
    assert_close("r", est(&recs, |b| b.r), 1.0, 3.0, 0.0);
    assert_close("a20", est(&recs, |b| Some(b.a20)), 0.0, 3.0, 0.0);
    assert_close("a02", est(&recs, |b| b.a02), 0.0, 3.0, 0.0);
    assert_close("a11", est(&recs, |b| b.a11), 0.0, 3.0, 0.0);
}

#[test]
fn paper_point_self_diffusion_with_error_and_theory() {
    // eps = beta = 0.9, q = 0.4: D/D_E with relative stderr below 1.5 %, compared with
    // eq:D_termo with the measured a20 — which the DSMC must sit below (the first Sonine
    // approximation overestimates D, PHYSICS.md) — and with the 5-function Galerkin solution of
    // the theory engine, within 3 stderr + 1 % (its own truncation error, issue 4).
    let s = scene(
        r#"{"mode": "thermostat", "particles": 20000, "transient": 30, "collisions_per_particle": 150, "replicas": 2}"#,
    );
    let recs = run(&s);
    let d = est(&recs, |b| b.d_over_de);
    let a20 = est(&recs, |b| Some(b.a20)).mean;
    let eta = 0.4 * 1.9 / (2.0 * 1.4);
    let termo = 1.0 / ((1.0 + 3.0 * a20 / 16.0) * (1.9 / 2.0 + eta));
    println!(
        "D/D_E = {:.5} +- {:.5} ({:.2} %), eq:D_termo {termo:.5}",
        d.mean,
        d.stderr,
        100.0 * d.rel()
    );
    assert!(d.rel() < 0.015);
    assert!(
        termo - d.mean > 3.0 * d.stderr,
        "the first Sonine value lies above the Boltzmann value"
    );
    let th = dsmc::theory::block(dsmc::theory::TheoryMode::Thermostat, 0.9, 0.9, 0.4, None);
    let g = th["D_over_DE_galerkin"].as_f64().expect("Galerkin value");
    assert_close("D/D_E vs Galerkin", d, g, 3.0, 0.01 * g);
}
