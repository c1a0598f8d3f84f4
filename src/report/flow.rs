//! The MD result's `md.flow` block: the measured density and shear modes against their thermal values, the box against the HCS's critical sizes, and whether flow has begun.
//!
//! Flow has begun (`flow_begun`) when the box is at or above the shear mode's critical size
//! (`L/L_c >= 1`, [`crate::md::stability`]: the rough-sphere viscosity, checked three ways), or
//! when a mode has grown: the density mode's window mean above [`FLOW_MODE_RATIO`] times its
//! thermal value, the shear mode's above that many times its stationary value below `L_c`
//! (fluctuating hydrodynamics: `1/(1 - (L/L_c)^2)`, which itself exceeds 2 from
//! `L/L_c = 0.71`). The clustering mode's critical size is reported from the smooth-sphere
//! reference only (no rough-sphere heat-mode coefficients here), so it is a caveat, not a
//! verdict. (Revised on review, after the paper's points had been run: the first criterion
//! also let the smooth-sphere clustering reference and a stationary shear amplitude of 2 below
//! `L_c` declare flow; it exempted the `eps = 0.1` MD point from grading on that reference
//! alone.) A mode above its thermal value by more than 3 standard errors is reported as
//! `enhanced`: velocity or density correlations of a box near its critical size, which
//! molecular chaos leaves out as much as it leaves out flow. The modes' errors are the run's
//! estimator (groups of batches within each run, Student-t margin).

use crate::md::modes::FLOW_MODE_RATIO;
use crate::md::{MdExtras, stability};
use crate::observe::estimate::{ErrorRule, Estimate};
use crate::scene::Scene;
use serde_json::{Map, Value, json};

/// A mode from the runs' batch values (run by run, the run's estimator), with its verdicts:
/// grown beyond `FLOW_MODE_RATIO x stationary`, enhanced above the thermal value 1.
fn mode(
    per_run: Vec<Vec<f64>>,
    rule: ErrorRule,
    stationary: f64,
) -> Option<(Estimate, bool, bool)> {
    let e = Estimate::of_replicas(&per_run, rule)?;
    let grown = e.mean > FLOW_MODE_RATIO * stationary.max(1.0);
    let enhanced = e.stderr > 0.0 && e.mean - 1.0 > 3.0 * e.stderr;
    Some((e, grown, enhanced))
}

/// The flow block of MD runs; `measured` is the result's measured map (its `zeta_star` and `r`
/// set the critical sizes). Pushes a warning when flow has begun.
pub(super) fn block(
    scene: &Scene,
    md: &[MdExtras],
    measured: &Map<String, Value>,
    warnings: &mut Vec<String>,
) -> Option<Value> {
    let first = md.first()?;
    let box_len = scene.md.as_ref()?.box_len;
    let mean = |k: &str| measured.get(k).and_then(|v| v["mean"].as_f64());
    let critical = mean("zeta_star").map(|zs| {
        stability::critical_size(
            scene.eps,
            scene.beta,
            scene.q,
            mean("r").unwrap_or(0.0),
            zs,
            scene.density,
            scene.sigma,
            first.g2,
            box_len,
        )
    });
    let ge1 = |x: Option<f64>| x.is_some_and(|x| x >= 1.0);
    let shear_unstable = critical.as_ref().is_some_and(|c| ge1(c.l_over_lc_shear));
    let cluster_unstable = critical
        .as_ref()
        .is_some_and(|c| ge1(c.l_over_lc_cluster_smooth));
    let mut reasons = Vec::new();
    if let Some(c) = critical.as_ref().filter(|_| shear_unstable) {
        reasons.push(format!(
            "the box is above the shear mode's critical size (L/L_c = {:.2})",
            c.l_over_lc_shear.unwrap_or(f64::NAN)
        ));
    }
    let mut caveats = Vec::new();
    if let Some(c) = critical.as_ref().filter(|_| cluster_unstable) {
        caveats.push(format!(
            "the smooth-sphere reference puts the box above the clustering mode's critical size (L/L_c = {:.2}); without the rough gas's heat-mode coefficients this is not a verdict",
            c.l_over_lc_cluster_smooth.unwrap_or(f64::NAN)
        ));
    }
    // Fluctuating hydrodynamics of the HCS (van Noije, Ernst, Brito & Orza, PRL 79, 411
    // (1997)): the shear mode's damping falls from eta k^2/(m n) to eta k^2/(m n) - zeta/2,
    // so its stationary amplitude over the thermal one is about 1/(1 - (k_c/k)^2).
    let shear_estimate = critical
        .as_ref()
        .and_then(|c| c.l_over_lc_shear)
        .filter(|x| *x < 1.0)
        .map(|x| 1.0 / (1.0 - x * x));
    let rule = ErrorRule::for_batch(scene.batch);
    let per_run = |f: fn(&MdExtras) -> Vec<f64>| md.iter().map(f).collect::<Vec<Vec<f64>>>();
    let structure = mode(
        per_run(|x| x.homogeneity.per_batch.iter().map(|b| b.0).collect()),
        rule,
        1.0,
    );
    let shear = mode(
        per_run(|x| {
            x.homogeneity
                .velocity_modes_per_batch
                .iter()
                .map(|b| b.0)
                .collect()
        }),
        rule,
        shear_estimate.unwrap_or(1.0),
    );
    let longitudinal = mode(
        per_run(|x| {
            x.homogeneity
                .velocity_modes_per_batch
                .iter()
                .map(|b| b.1)
                .collect()
        }),
        rule,
        1.0,
    );
    let mut modes = Map::new();
    let mut enhanced = Vec::new();
    for (name, m) in [
        ("structure_kmin", &structure),
        ("shear_kmin", &shear),
        ("longitudinal_kmin", &longitudinal),
    ] {
        let Some((e, grown, enh)) = *m else { continue };
        modes.insert(
            name.into(),
            json!({ "mean": e.mean, "stderr": e.stderr, "samples": e.samples, "dof": e.dof, "grown": grown, "enhanced": enh }),
        );
        if grown && name != "longitudinal_kmin" {
            reasons.push(format!(
                "{name} = {:.3} ± {:.3} exceeds {FLOW_MODE_RATIO} x its {} value",
                e.mean,
                e.stderr,
                if name == "shear_kmin" && shear_estimate.is_some() {
                    "stationary (fluctuating hydrodynamics)"
                } else {
                    "thermal"
                }
            ));
        } else if enh {
            enhanced.push(name);
        }
    }
    let flow_begun = !reasons.is_empty();
    if flow_begun {
        warnings.push(format!(
            "MD: flow has begun ({}); an MD-DSMC difference here is hydrodynamic flow, not a failure of molecular chaos",
            reasons.join("; ")
        ));
    }
    Some(json!({
        "flow_begun": flow_begun,
        "reasons": reasons,
        "caveats": caveats,
        "enhanced_modes": enhanced,
        "criterion": format!(
            "flow has begun when L/L_c >= 1 for the shear mode, or when the window mean of the density mode (|rho_k|^2/N) at k = 2 pi/L exceeds {FLOW_MODE_RATIO} x its thermal value 1, or that of the shear mode (|J_perp,k|^2 / sum m^2 v_perp^2) {FLOW_MODE_RATIO} x its stationary value 1/(1 - (L/L_c)^2) (revised on review after the paper's points were run: the smooth-sphere clustering reference is now a caveat, not a verdict, and the shear mode is measured against its stationary value); 'enhanced': a mode more than 3 stderr above 1"
        ),
        "modes": Value::Object(modes),
        "modes_thermal_value": 1.0,
        "shear_kmin_fluctuating_hydrodynamics": shear_estimate,
        "structure_hs": first.homogeneity.structure_hs,
        "critical_size": critical.map(|c| json!({
            "box_len": box_len,
            "k_min": c.k_min,
            "k_unit_g2_n_sigma2": c.k_unit,
            "nu_eta_star": c.nu_eta_star,
            "eta_star": c.eta_star,
            "k_c_shear": c.k_shear,
            "L_over_Lc_shear": c.l_over_lc_shear,
            "k_c_clustering_smooth_reference": c.k_cluster_smooth,
            "L_over_Lc_clustering_smooth_reference": c.l_over_lc_cluster_smooth,
            "zeta_star_used": c.zeta_star,
            "r_used": c.r,
            "source": "linearised Navier-Stokes hydrodynamics of the HCS, dilute (Boltzmann) limit with the Enskog factor g2 on every rate: shear k_c^2 = m n zeta/(2 eta) (Brey, Ruiz-Montero & Cubero PRE 54, 3664 (1996); Garzo PRE 72, 021106 (2005); rough spheres: Garzo, Santos & Kremer PRE 97, 052901 (2018)) with eta of the first Sonine approximation in a two-temperature Maxwellian (Kremer, Santos & Garzo PRE 90, 022205 (2014) trial function; nu_eta* derived in dsmc::md::stability, reduces to BDKS 1998 and to Pidduck's viscosity); clustering: heat-mode k_c^2 = 3 n zeta/(4 (kappa - n mu/T)) with the smooth-sphere kappa, mu of Brey, Dufty, Kim & Santos PRE 58, 4638 (1998) at a2 = 0 (rough-sphere kappa, mu not implemented: a reference, not a bound); zeta* and r are this run's measured values",
        })),
    }))
}
