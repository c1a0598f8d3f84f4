//! The result file (`dsmc-result/1`, DESIGN.md): measured values with standard errors, the
//! theory beside them, down-sampled series, and what the run cost.

use crate::observe::estimate::{self, Drift, ErrorRule, Estimate};
use crate::observe::transient::{AutoTransient, StopReason};
use crate::observe::{Batch, ReplicaRecord};
use crate::run::Outcome;
use crate::scene::{Method, Mode, Observable, Scene};
use crate::theory::{self, Coefficients, TheoryMode};
use serde_json::{Map, Value, json};

/// The crate version, recorded in every result (defined at the crate root, where the checkpoints
/// of `run` read it too).
pub use crate::VERSION;

mod flow;
mod intruder;

fn est(e: Estimate) -> Value {
    json!({ "mean": e.mean, "stderr": e.stderr, "samples": e.samples, "dof": e.dof })
}

fn put(m: &mut Map<String, Value>, key: &str, e: Option<Estimate>) {
    if let Some(e) = e
        && e.mean.is_finite()
        && e.stderr.is_finite()
    {
        m.insert(key.into(), est(e));
    }
}

/// Finite numbers only: JSON has no NaN, and a result never carries one.
fn finite_or_null(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// The measured estimates of a run (keys of the contract).
pub struct Measured {
    pub map: Map<String, Value>,
    pub coefficients: Option<Coefficients>,
    pub d_over_de: Option<Estimate>,
    pub t: Option<Estimate>,
}

pub fn measured(scene: &Scene, recs: &[ReplicaRecord]) -> Measured {
    let mut m = Map::new();
    let rule = ErrorRule::for_batch(scene.batch);
    let e = |f: &dyn Fn(&Batch) -> Option<f64>| estimate::estimate(recs, rule, f);
    let a20 = e(&|b| Some(b.a20));
    put(&mut m, "a20", a20);
    put(&mut m, "zeta_star", e(&|b| Some(b.zeta_star)));
    let t = (scene.mode == Mode::Thermostat)
        .then(|| e(&|b| Some(b.t)))
        .flatten()
        .map(|x| x.scaled(scene.temperature0));
    put(&mut m, "T", t);
    let (r, a02, a11, bbar) = (e(&|b| b.r), e(&|b| b.a02), e(&|b| b.a11), e(&|b| b.bbar));
    if scene.wants(Observable::Spin) {
        put(&mut m, "r", r);
        if let (Some(t), Some(r)) = (t, r) {
            // R = r T; the error of the product is dominated by that of T.
            let rel = (t.rel().powi(2) + r.rel().powi(2)).sqrt();
            let mean = t.mean * r.mean;
            put(
                &mut m,
                "R",
                Some(Estimate {
                    mean,
                    stderr: rel * mean.abs(),
                    samples: t.samples,
                    dof: t.dof.min(r.dof),
                }),
            );
        }
    }
    if scene.wants(Observable::SpinCumulants) {
        put(&mut m, "a02", a02);
        put(&mut m, "a11", a11);
    }
    if scene.wants(Observable::Bbar) {
        put(&mut m, "bbar", bbar);
        put(&mut m, "b", bbar.map(|x| x.scaled(1.5)));
    }
    let d = e(&|b| b.d_over_de);
    if scene.wants(Observable::Diffusion) {
        put(&mut m, "D_over_DE", d);
    }
    if scene.intruder.is_some() {
        intruder::measured(recs, rule, &mut m);
    }
    if scene.wants(Observable::Vacf) {
        put(&mut m, "D_over_DE_gk", e(&|b| b.d_over_de_gk));
        // the two routes on the same batches: their difference from the batch differences
        let pair = estimate::paired(recs, rule, |b| b.d_over_de_gk, |b| b.d_over_de);
        put(&mut m, "D_over_DE_gk_minus_msd", pair.map(|p| p.difference));
    }
    let coefficients = a20.map(|a20| Coefficients {
        r: r.map_or(0.0, |x| x.mean),
        a20: a20.mean,
        a02: a02.map_or(0.0, |x| x.mean),
        a11: a11.map_or(0.0, |x| x.mean),
        bbar: bbar.map_or(0.0, |x| x.mean),
    });
    Measured {
        map: m,
        coefficients,
        d_over_de: d,
        t,
    }
}

fn drift_json(d: Option<Drift>) -> Value {
    match d {
        Some(d) => {
            json!({ "difference": d.difference, "stderr": d.stderr, "significant": d.significant })
        }
        None => Value::Null,
    }
}

/// The state check of the window: HCS scaling state (drift of `r` and `a20`), thermostat
/// steady state (drift of `T` and `r`). Returns the result's key and its object.
pub fn state_check(
    scene: &Scene,
    recs: &[ReplicaRecord],
    transient: Option<&AutoTransient>,
    warnings: &mut Vec<String>,
) -> (String, Value) {
    let mut m = Map::new();
    let mut significant = false;
    let mut add = |name: &str, d: Option<Drift>| {
        significant |= d.is_some_and(|d| d.significant);
        m.insert(format!("drift_{name}"), drift_json(d));
    };
    let spin = recs.iter().any(|r| r.batches.iter().any(|b| b.r.is_some()));
    match scene.mode {
        Mode::Hcs => {
            if spin {
                add("r", estimate::drift(recs, |b| b.r));
            }
            add("a20", estimate::drift(recs, |b| Some(b.a20)));
        }
        Mode::Thermostat => {
            add("T", estimate::drift(recs, |b| Some(b.t)));
            if spin {
                add("r", estimate::drift(recs, |b| b.r));
            }
        }
    }
    let batches = recs.iter().map(|r| r.batches.len()).min().unwrap_or(0);
    // an automatic transient that stopped at its cap (or did not finish) did not reach the state
    let transient_reached = transient.is_none_or(|a| a.stop == Some(StopReason::Reached));
    let reached = !significant && batches >= 4 && transient_reached;
    let key = if scene.mode == Mode::Hcs {
        "scaling_state"
    } else {
        "steady_state"
    };
    if let Some(a) = transient
        && !transient_reached
    {
        warnings.push(format!(
            "the {} was not reached: the automatic transient {} after {:.0} collisions per particle (cap {}); {}",
            key.replace('_', " "),
            match a.stop {
                Some(StopReason::Cap) => "stopped at its cap",
                Some(StopReason::WallTime) => "was stopped at half of --max-wall-s",
                _ => "did not finish",
            },
            a.stretches.last().map_or(0.0, |s| s.end_collisions_per_particle),
            a.cap,
            if a.stop == Some(StopReason::WallTime) {
                "raise --max-wall-s or give a fixed --transient"
            } else {
                "raise --transient-cap or give a longer fixed --transient"
            }
        ));
    } else if !reached {
        warnings.push(format!(
            "the {} was not reached (or not shown: {} batches per replica): the window drifts; lengthen the transient",
            key.replace('_', " "),
            batches
        ));
    }
    m.insert("reached".into(), json!(reached));
    m.insert(
        "test".into(),
        json!("second half of each replica's window minus its first half, pooled; significant if more than 3 standard errors"),
    );
    (key.to_string(), Value::Object(m))
}

fn series(scene: &Scene, recs: &[ReplicaRecord]) -> Value {
    let s = estimate::mean_series(recs, scene.series_points);
    let mut m = Map::new();
    let col = |f: &dyn Fn(&crate::observe::SeriesPoint) -> Option<f64>| -> Option<Value> {
        let v: Option<Vec<Value>> = s.iter().map(|p| f(p).map(finite_or_null)).collect();
        v.filter(|v| !v.is_empty()).map(Value::Array)
    };
    let mut add = |k: &str, v: Option<Value>| {
        if let Some(v) = v {
            m.insert(k.into(), v);
        }
    };
    add("tau", col(&|p| Some(p.tau)));
    add("collisions_per_particle", col(&|p| Some(p.collisions_pp)));
    add(
        "log10_T",
        col(&|p| Some(p.log10_t + scene.temperature0.log10())),
    );
    add(
        "T",
        col(&|p| Some(10f64.powf(p.log10_t) * scene.temperature0)),
    );
    add(
        "log10_R",
        col(&|p| p.log10_r_temp.map(|x| x + scene.temperature0.log10())),
    );
    add("r", col(&|p| p.r));
    add("a20", col(&|p| Some(p.a20)));
    add("a02", col(&|p| p.a02));
    add("a11", col(&|p| p.a11));
    add("bbar", col(&|p| p.bbar));
    if scene.wants(Observable::Vacf) {
        let vacf = estimate::mean_lag(recs, |r| &r.vacf_lag);
        if !vacf.is_empty() {
            m.insert(
                "vacf_tau".into(),
                vacf.iter().map(|x| finite_or_null(x.0)).collect(),
            );
            m.insert(
                "vacf".into(),
                vacf.iter().map(|x| finite_or_null(x.1)).collect(),
            );
        }
    }
    let lag = estimate::mean_msd_lag(recs);
    if !lag.is_empty() {
        m.insert(
            "msd_tau".into(),
            lag.iter().map(|x| finite_or_null(x.0)).collect(),
        );
        m.insert(
            "msd".into(),
            lag.iter().map(|x| finite_or_null(x.1)).collect(),
        );
    }
    Value::Object(m)
}

/// Theory of the scene, with the measured coefficients where there are any.
pub fn theory_block(scene: &Scene, coefficients: Option<&Coefficients>) -> Value {
    let mode = match scene.mode {
        Mode::Hcs => TheoryMode::Hcs,
        Mode::Thermostat => TheoryMode::Thermostat,
    };
    let mut block = theory::block(mode, scene.eps, scene.beta, scene.q, coefficients);
    if let (Some(i), Value::Object(b)) = (&scene.intruder, &mut block) {
        let im = i.material(&scene.material());
        let noise = i.noise.unwrap_or_default();
        let intr = theory::intruder::intruder_block(
            mode, scene.eps, scene.beta, scene.q, &im, noise, None,
        );
        merge_intruder_theory(b, intr);
    }
    block
}

/// Merges the intruder's theory keys into the gas's block: numbers beside the gas's, an
/// undefined one absent and its reason under `not_defined` (the block's convention), the
/// formulas beside the gas's formulas.
fn merge_intruder_theory(b: &mut Map<String, Value>, intr: Value) {
    let Value::Object(intr) = intr else { return };
    for (k, v) in intr {
        match (k.as_str(), v) {
            ("formulas" | "missing", Value::Object(m)) => {
                let into = if k == "formulas" {
                    "formulas"
                } else {
                    "not_defined"
                };
                if let Some(Value::Object(dst)) = b.get_mut(into) {
                    dst.extend(m);
                } else {
                    b.insert(into.into(), Value::Object(m));
                }
            }
            (_, Value::Null) => {}
            (_, v) => {
                b.insert(k, v);
            }
        }
    }
}

/// The theory block of a run: [`theory_block`] with the measured coefficients, and under white
/// noise of strength `chi` the energy balance with them (`T_energy_balance`, eq. `eq:psi_tr`).
pub fn run_theory(scene: &Scene, coefficients: Option<&Coefficients>, chi: Option<f64>) -> Value {
    let mut theory = theory_block(scene, coefficients);
    if let (Some(chi), Some(c), Value::Object(th)) = (chi, coefficients, &mut theory)
        && let Ok(zs) = theory::closed::zeta_star(scene.eps, scene.beta, scene.q, c)
        && let Ok(t) = theory::closed::steady_temperature_white_noise(
            chi,
            scene.mass,
            scene.sigma,
            scene.density,
            scene.g2,
            zs,
        )
    {
        th.insert("T_energy_balance".into(), json!(t));
    }
    theory
}

/// MD runs: packing fraction, `g2`, TC-model use and whether the gas stayed homogeneous.
fn md_block(
    scene: &Scene,
    out: &Outcome,
    measured: &Map<String, Value>,
    warnings: &mut Vec<String>,
) -> Option<Value> {
    let first = out.md.first()?;
    let runs: Vec<Value> = out
        .md
        .iter()
        .map(|x| {
            json!({
                "homogeneity": x.homogeneity,
                "collisions": x.stats.collisions,
                "tc_collisions": x.stats.tc_collisions,
                "cell_crossings": x.stats.crossings,
            })
        })
        .collect();
    let inhomogeneous = out.md.iter().filter(|x| !x.homogeneity.homogeneous).count();
    if inhomogeneous > 0 {
        warnings.push(format!(
            "{inhomogeneous} of {} MD runs did not stay homogeneous (density modes or cell occupation above their Poisson values): clusters or shear modes; the Boltzmann-equation comparison does not hold there",
            out.md.len()
        ));
    }
    let mut block = json!({
        "packing_fraction": first.packing_fraction,
        "g2_carnahan_starling": first.g2,
        "cells_per_side": first.cells_per_side,
        "tc_time_mean_free_times": first.tc_time,
        "homogeneous": inhomogeneous == 0,
        "homogeneity_test": "window mean of |rho_k|^2/N at k = 2 pi/L below 2 and cell-occupation variance below 1.5 x its Poisson value",
        "runs": runs,
        "flow": flow::block(scene, &out.md, measured, warnings),
    });
    if let (Some(it), Value::Object(b)) = (&first.intruders, &mut block) {
        let sum = |f: fn(&crate::md::IntruderExtras) -> u64| -> u64 {
            out.md
                .iter()
                .filter_map(|x| x.intruders.as_ref())
                .map(f)
                .sum()
        };
        if it.concentration > 0.05 {
            warnings.push(format!(
                "MD intruder concentration x0 = {:.3}: the gas feels the intruders at this concentration; this is not the tracer limit the DSMC and the theory describe",
                it.concentration
            ));
        }
        b.insert(
            "intruders".into(),
            json!({
                "count": it.count,
                "concentration_x0": it.concentration,
                "packing_fraction_with_intruders": it.packing_fraction_total,
                "intruder_gas_collisions": sum(|x| x.intruder_gas_collisions),
                "intruder_intruder_collisions": sum(|x| x.intruder_intruder_collisions),
                "finite_concentration": "the intruders are among the MD's spheres: every intruder-gas collision changes both spheres (the gas feels the intruders, an O(x0) effect on the gas), and intruders meet each other, touching at sigma0 and colliding by the equal-sphere rule with eps0, beta0, q0",
                "clock": "tau, D_E and the gas's T, R, cumulants and D are those of the gas spheres (n and g2 of all N spheres counted as gas spheres, so that an identical intruder changes nothing); nu_over_nu01 counts intruder-gas collisions against the Maxwellian rate at the gas's density (1 - x0) N / L^3",
            }),
        );
    }
    Some(block)
}

/// The whole result file of a run.
pub fn result(scene: &Scene, out: &Outcome, command: &[String]) -> Value {
    let recs = &out.records;
    let mut warnings = scene.warnings.clone();
    let meas = measured(scene, recs);
    // with the energy balance of the measured coefficients (eq:psi_tr) beside the measured T
    let theory = run_theory(scene, meas.coefficients.as_ref(), out.noise.map(|n| n.chi));
    let (state_key, state) = state_check(scene, recs, out.transient.as_ref(), &mut warnings);
    if let Some(reason) = theory
        .get("intruder_near_critical")
        .and_then(Value::as_bool)
        .filter(|x| *x)
        .and(theory.get("intruder_near_critical_reason"))
        .and_then(Value::as_str)
    {
        warnings.push(format!(
            "the intruder is near the heavy-intruder critical point: {reason}. The Maxwellian theory's T0/T and R0/T are not trustworthy here (compare the measured ones) and such an intruder settles slowly; this run started the intruders at the theory's values and its own state check (intruder.state) says whether they settled"
        ));
    }
    let intruder_block = if scene.intruder.is_some() {
        let (_, st) = intruder::state_check(recs, &mut warnings);
        intruder::block(scene, recs, st, &mut warnings)
    } else {
        Value::Null
    };
    let c: Vec<_> = recs.iter().map(|r| r.counters).collect();
    let collisions: u64 = c.iter().map(|c| c.collisions).sum();
    let candidates: u64 = c.iter().map(|c| c.candidates).sum();
    let violations: u64 = c.iter().map(|c| c.majorant_violations).sum();
    let steps: u64 = c.iter().map(|c| c.steps).sum();
    if violations > 0 {
        warnings.push(format!("the NTC majorant was exceeded {violations} times"));
    }
    let incomplete: Vec<String> = recs
        .iter()
        .filter_map(|r| r.incomplete.clone())
        .chain(out.failure.clone())
        .collect();
    for (name, e) in [("D_over_DE", meas.d_over_de), ("T", meas.t)] {
        if let Some(e) = e
            && e.samples < 8
        {
            warnings.push(format!(
                "{name}: only {} batch values behind the error bar; it is rough",
                e.samples
            ));
        }
    }
    if out.wall_limited {
        warnings.push("stopped by --max-wall-s: the window is shorter than asked for".into());
    }
    if let Some(t) = &out.target
        && !t.reached
    {
        warnings.push(format!("target not reached: {}", t.reason));
    }
    let lag1 = estimate::lag1_correlation(recs, |b| Some(b.a20));
    if lag1.is_some_and(|x| x > 0.3) {
        warnings
            .push("batch means of a20 are correlated (lag-1 > 0.3): lengthen the batches".into());
    }
    let mut params = serde_json::to_value(scene).unwrap_or(Value::Null);
    if let (Value::Object(p), Some(n)) = (&mut params, &out.noise) {
        p.insert("chi".into(), json!(n.chi));
        p.insert("chi_source".into(), json!(n.source));
        if let Some(t) = n.target_temperature {
            p.insert("target_temperature".into(), json!(t));
        }
        p.insert(
            "momentum".into(),
            json!("the mean kick is removed every step, so the total momentum stays zero"),
        );
    }
    let target = out
        .target
        .as_ref()
        .map(|t| serde_json::to_value(t).unwrap_or(Value::Null));
    let md = md_block(scene, out, &meas.map, &mut warnings);
    let per_particle_step = if steps > 0 {
        2.0 * collisions as f64 / (scene.particles as f64 * steps as f64)
    } else {
        0.0
    };
    let windows: Vec<f64> = c.iter().map(|c| c.window_collisions_pp).collect();
    // What every method measures, then what this method measures (nothing reported as a zero
    // that was not measured).
    let mut performance = json!({
        "wall_s": out.wall_s,
        "collisions": collisions,
        "collisions_per_s": if out.wall_s > 0.0 { collisions as f64 / out.wall_s } else { 0.0 },
        "threads": out.threads,
    });
    let own = match scene.method {
        Method::Dsmc => json!({
            "candidates": candidates,
            "acceptance": if candidates > 0 { collisions as f64 / candidates as f64 } else { 0.0 },
            "majorant_violations": violations,
            "steps": steps,
            "collisions_per_particle_per_step": per_particle_step,
            "bytes_per_particle": out.bytes_per_particle,
            "stage_thread_s": stage_thread_s(recs),
        }),
        Method::Md => {
            let sum = |f: fn(&crate::md::EngineStats) -> u64| -> u64 {
                out.md.iter().map(|x| f(&x.stats)).sum()
            };
            let time = |f: fn(&crate::observe::Timing) -> f64| -> f64 {
                recs.iter().map(|r| f(&r.timing)).sum()
            };
            json!({
                "cell_crossings": sum(|s| s.crossings),
                "stale_events": sum(|s| s.stale),
                "tc_collisions": sum(|s| s.tc_collisions),
                "stage_thread_s": { "init": time(|t| t.init_s), "events": time(|t| t.step_s) },
            })
        }
    };
    if let (Value::Object(p), Value::Object(o)) = (&mut performance, own) {
        p.extend(o);
    }
    let mut out = json!({
        "schema": "dsmc-result/1",
        "mode": scene.mode.name(),
        "method": match scene.method { Method::Dsmc => "dsmc", Method::Md => "md" },
        "complete": incomplete.is_empty(),
        "incomplete": incomplete,
        "version": VERSION,
        "command": command,
        "params": params,
        "effects": out.effects.names(),
        "measured": Value::Object(meas.map),
        "error_method": estimate::METHOD,
        "error_estimator": error_estimator(scene, recs),
        "batch_lag1_correlation_a20": lag1.map(finite_or_null),
        state_key: state,
        "window": window_block(&c, &windows, out.transient.as_ref()),
        "theory": theory,
        "target": target,
        "md": md,
        "intruder": intruder_block,
        "series": series(scene, recs),
        "batches": crate::observe::columns::to_json(recs),
        "green_kubo": green_kubo(scene, recs),
        "distributions": distributions(scene, recs, meas.coefficients.as_ref()),
        "distributions_info": distributions_info(scene, recs, meas.coefficients.as_ref()),
        "performance": performance,
        "warnings": warnings,
    });
    // what the scene did not ask for is absent, not null
    if let Value::Object(o) = &mut out {
        for k in [
            "green_kubo",
            "distributions",
            "distributions_info",
            "intruder",
        ] {
            if o.get(k).is_some_and(Value::is_null) {
                o.remove(k);
            }
        }
    }
    out
}

/// The result's `error_estimator`: the rule of [`estimate::ErrorRule`] at this scene's
/// batches, and the batches behind it.
pub fn error_estimator(scene: &Scene, recs: &[ReplicaRecord]) -> Value {
    let mut v = ErrorRule::for_batch(scene.batch).describe(scene.batch);
    v["replicas"] = json!(recs.len());
    v["batches_per_replica"] = json!(recs.first().map_or(0, |r| r.batches.len()));
    v["batch_collisions_per_particle"] = json!(scene.batch);
    v
}

/// How the Green–Kubo `D` was measured and how its error relates to the MSD route's (null
/// unless the scene asks for `vacf`).
pub fn green_kubo(scene: &Scene, recs: &[ReplicaRecord]) -> Value {
    let measured = recs
        .iter()
        .any(|r| r.batches.iter().any(|b| b.d_over_de_gk.is_some()));
    if !scene.wants(Observable::Vacf) || !measured {
        return Value::Null;
    }
    let pair = estimate::paired(
        recs,
        ErrorRule::for_batch(scene.batch),
        |b| b.d_over_de_gk,
        |b| b.d_over_de,
    );
    json!({
        "estimator": "D/D_E = (4/9) <c(0) . X~(S)> per batch: origins c(0) at the batch's start, X~(S) the reduced displacement over the batch (S = batch length), which is (4/9) int_0^S <c(0).c(s)> ds exactly",
        "truncation_tau": recs.first().and_then(|r| r.batches.first()).map(|b| b.tau_len),
        "correlation_with_msd": pair.map(|p| finite_or_null(p.correlation)),
        "errors": "same trajectories and batches as D_over_DE: D_over_DE_gk_minus_msd has the standard error of the batch differences, which includes their covariance",
    })
}

/// The window's non-empty histograms, one per batch and replica (none unless the scene asks
/// for the distributions).
fn window_histograms<'a>(
    scene: &Scene,
    recs: &'a [ReplicaRecord],
) -> Option<Vec<&'a crate::observe::Histograms>> {
    if !scene.wants(Observable::Distributions) {
        return None;
    }
    let batches: Vec<_> = recs
        .iter()
        .flat_map(|r| r.dist.iter())
        .filter(|h| !h.is_empty())
        .collect();
    (!batches.is_empty()).then_some(batches)
}

/// The marginal distributions of the window (null unless the scene asks for them): per
/// batch densities pooled over replicas, their mean and standard error per bin, and the
/// Maxwell and Maxwell x (1 + Sonine) curves (averaged over each bin) from the measured
/// coefficients.
fn distributions(
    scene: &Scene,
    recs: &[ReplicaRecord],
    coefficients: Option<&Coefficients>,
) -> Value {
    use crate::observe::dist;
    let Some(batches) = window_histograms(scene, recs) else {
        return Value::Null;
    };
    let k = coefficients.copied().unwrap_or_default();
    let rule = ErrorRule::for_batch(scene.batch);
    // mean and standard error over batches of the per-batch density in each bin;
    // `total`: the batch's normalisation (in-range counts, or all particles for the tail)
    let per_bin = |counts: &dyn Fn(&crate::observe::Histograms) -> &Vec<f64>,
                   edges: &[f64],
                   in_range: bool|
     -> (Vec<f64>, Vec<f64>) {
        let nbins = edges.len() - 1;
        let density = |h: &crate::observe::Histograms| -> Vec<f64> {
            let c = counts(h);
            let total = if in_range {
                c.iter().sum::<f64>()
            } else {
                h.particles
            };
            (0..nbins)
                .map(|j| c[j] / (total * (edges[j + 1] - edges[j])))
                .collect()
        };
        // replica by replica, in batch order (the error rule groups adjacent batches)
        let dens: Vec<Vec<Vec<f64>>> = recs
            .iter()
            .map(|r| {
                r.dist
                    .iter()
                    .filter(|h| !h.is_empty())
                    .map(density)
                    .collect()
            })
            .collect();
        (0..nbins)
            .map(|j| {
                let xs: Vec<Vec<f64>> = dens
                    .iter()
                    .map(|r| r.iter().map(|d| d[j]).collect())
                    .collect();
                let e = Estimate::of_replicas(&xs, rule).expect("at least one batch");
                (e.mean, e.stderr)
            })
            .unzip()
    };
    let block = |name: &str,
                 counts: &dyn Fn(&crate::observe::Histograms) -> &Vec<f64>,
                 edges: Vec<f64>,
                 in_range: bool|
     -> Value {
        let (density, stderr) = per_bin(counts, &edges, in_range);
        let (mx, so) = distribution_curves(name, &edges, &k);
        let mut o = json!({
            "edges": edges,
            "density": density.iter().map(|x| finite_or_null(*x)).collect::<Vec<_>>(),
            "stderr": stderr.iter().map(|x| finite_or_null(*x)).collect::<Vec<_>>(),
            "maxwell": mx,
            "sonine": so,
        });
        if !in_range {
            put_tail_ratios(&mut o);
        }
        o
    };
    let spin = batches.iter().all(|h| !h.w.is_empty());
    let mut out = json!({
        "c": block("c", &|h| &h.c, dist::c_edges(), true),
        "c2_tail": block("c2_tail", &|h| &h.tail, dist::tail_edges(), false),
    });
    if spin {
        out["w"] = block("w", &|h| &h.w, dist::c_edges(), true);
        out["cos_theta"] = block("cos_theta", &|h| &h.cos, dist::cos_edges(), true);
    }
    out
}

/// The Maxwell and the Maxwell x (1 + Sonine) curve of the histogram `name` (`c`, `c2_tail`,
/// `w`, `cos_theta`), each averaged over the bins of `edges`, the second from the coefficients
/// `k` (`dsmc pool` rebuilds them from the pooled coefficients).
pub fn distribution_curves(name: &str, edges: &[f64], k: &Coefficients) -> (Vec<f64>, Vec<f64>) {
    use crate::observe::dist;
    let curve = |f: &dyn Fn(f64) -> f64| -> Vec<f64> {
        edges
            .windows(2)
            .map(|w| dist::bin_average(f, w[0], w[1]))
            .collect()
    };
    match name {
        "c2_tail" => (
            curve(&|x| dist::c2_density(x, 0.0)),
            curve(&|x| dist::c2_density(x, k.a20)),
        ),
        "w" => (
            curve(&|c| dist::speed_density(c, 0.0)),
            curve(&|c| dist::speed_density(c, k.a02)),
        ),
        "cos_theta" => (
            curve(&|x| dist::cos_density(x, 0.0)),
            curve(&|x| dist::cos_density(x, k.bbar)),
        ),
        _ => (
            curve(&|c| dist::speed_density(c, 0.0)),
            curve(&|c| dist::speed_density(c, k.a20)),
        ),
    }
}

/// The tail's density against the Maxwell and the Sonine curve, bin by bin, from the
/// histogram object's `density`, `stderr`, `maxwell` and `sonine` (null where the truncated
/// Sonine curve is not positive: it turns negative far out).
pub fn put_tail_ratios(o: &mut Value) {
    let num = |k: &str| -> Vec<Option<f64>> {
        o[k].as_array()
            .map_or(Vec::new(), |a| a.iter().map(Value::as_f64).collect())
    };
    let (density, stderr, mx, so) = (num("density"), num("stderr"), num("maxwell"), num("sonine"));
    let div = |a: &[Option<f64>], positive_only: bool| -> Vec<Value> {
        a.iter()
            .zip(if positive_only { &so } else { &mx })
            .map(|(d, m)| match (d, m) {
                (Some(d), Some(m)) if !positive_only || *m > 0.0 => finite_or_null(d / m),
                _ => Value::Null,
            })
            .collect()
    };
    o["ratio_to_maxwell"] = json!(div(&density, false));
    o["ratio_stderr"] = json!(div(&stderr, false));
    o["ratio_to_sonine"] = json!(div(&density, true));
}

/// What the `distributions` were built from (beside them: every entry of `distributions` is
/// a histogram).
fn distributions_info(
    scene: &Scene,
    recs: &[ReplicaRecord],
    coefficients: Option<&Coefficients>,
) -> Value {
    let Some(batches) = window_histograms(scene, recs) else {
        return Value::Null;
    };
    let k = coefficients.copied().unwrap_or_default();
    json!({
        "normalisation": "c = |v - vbar| / sqrt(2T), w* = |w| / sqrt(2R/I), T and R the instantaneous temperatures of the particles binned (as for the cumulants); each density integrates to 1 over its bins (c2_tail: the density of c^2 on [0, 0.01] and log-spaced bins up to 36, per unit c^2); stderr per bin from the batch densities",
        "batches": batches.len(),
        "snapshots": batches.iter().map(|h| h.snapshots).sum::<u64>(),
        "particle_samples": batches.iter().map(|h| h.particles).sum::<f64>(),
        "coefficients": { "a20": k.a20, "a02": k.a02, "a11": k.a11, "bbar": k.bbar },
        "curves": "maxwell: eq:disfunc with every coefficient 0; sonine: Maxwell x (1 + Sonine) with the measured coefficients, integrated over the other variables (dsmc::observe::dist); both averaged over each bin",
    })
}

/// Transient and window actually run; with the automatic transient, its rule, why it stopped
/// and every stretch it judged (a fixed transient's block is unchanged).
fn window_block(
    c: &[crate::observe::Counters],
    windows: &[f64],
    transient: Option<&AutoTransient>,
) -> Value {
    let mut w = json!({
        "transient_collisions_per_particle": c.first().map(|c| c.transient_collisions_pp),
        "window_collisions_per_particle": windows,
        "transient_tau": c.first().map(|c| c.transient_tau),
        "window_tau": c.first().map(|c| c.window_tau),
    });
    if let (Some(a), Value::Object(m)) = (transient, &mut w) {
        m.insert("transient_rule".into(), json!(a.rule()));
        m.insert(
            "transient_stop_reason".into(),
            json!(a.stop.map_or("not_finished", |s| s.name())),
        );
        m.insert("transient_cap_collisions_per_particle".into(), json!(a.cap));
        m.insert(
            "transient_stretches".into(),
            serde_json::to_value(&a.stretches).unwrap_or(Value::Null),
        );
    }
    w
}

/// The DSMC's time by stage, summed over blocks and replicas: the initial states, and the
/// blocks' opening passes, collisions and closing passes (what a user tuning `dtau` or the
/// block size needs: the passes cost per step, the collisions per collision).
fn stage_thread_s(recs: &[ReplicaRecord]) -> Value {
    let sum =
        |f: fn(&crate::observe::Timing) -> f64| recs.iter().map(|r| f(&r.timing)).sum::<f64>();
    json!({
        "init": sum(|t| t.init_s),
        "open": sum(|t| t.open_s),
        "collide": sum(|t| t.collide_s),
        "close": sum(|t| t.close_s),
    })
}

/// The closing summary line of a run (standard error): work, rates and where the time went.
pub fn summary(result: &Value) -> String {
    let p = &result["performance"];
    let num = |k: &str| p[k].as_f64().unwrap_or(0.0);
    let st = &p["stage_thread_s"];
    let stage = |k: &str| st[k].as_f64().unwrap_or(0.0);
    let total: f64 = ["open", "collide", "close"].iter().map(|k| stage(k)).sum();
    let threads = num("threads");
    let mut line = format!(
        "{:.3e} collisions in {:.2} s ({:.3e}/s on {threads} thread{})",
        num("collisions"),
        num("wall_s"),
        num("collisions_per_s"),
        if threads == 1.0 { "" } else { "s" }
    );
    // the DSMC's figures (the MD has no candidates and no majorant)
    if num("candidates") > 0.0 {
        line += &format!(
            "; {:.2} collisions per particle per step, acceptance {:.3}, {} majorant violations",
            num("collisions_per_particle_per_step"),
            num("acceptance"),
            num("majorant_violations")
        );
    }
    if total > 0.0 {
        line += &format!(
            "; time in blocks: open {:.0} %, collide {:.0} %, close {:.0} % ({:.1} ns per collision)",
            100.0 * stage("open") / total,
            100.0 * stage("collide") / total,
            100.0 * stage("close") / total,
            1e9 * total / num("collisions").max(1.0)
        );
    }
    line
}
