//! The JSON `theory` block of a result: every theory value by name, with the formula it comes from and the reason for every value that is absent.
//!
//! Keys (each number is finite; an undefined value is absent and listed under `not_defined`
//! with its reason; `formulas` names the source of every key):
//! `mode`, `inputs {eps, beta, q}`, `eta`, `r_maxwell`, `D_over_DE_maxwell`,
//! `zeta_star_maxwell`, `sonine {r, a20, a02, a11, b, bbar}`, `sonine_b0` (same with `b = 0`),
//! `sonine_quadratic` (the same distribution with the quadratic terms kept),
//! `coefficients_source` (`"sonine"` or `"measured"`), `D_over_DE_sonine`, `zeta_star_sonine`
//! (with those coefficients), `D_over_DE_sonine_theory` and `zeta_star_sonine_theory` (only
//! when measured coefficients are given), `galerkin_basis` and `D_over_DE_galerkin_by_basis`
//! (the five-function basis, Maxwellian gas at `r_maxwell`) and `D_over_DE_galerkin_sonine_by_basis`
//! (gas with the Sonine-theory state), `galerkin_convergence` (the stopping rule and the basis by
//! order), and the converged solutions, each with `_by_order`, `_truncation` and `_convergence`:
//! `D_over_DE_galerkin` (Maxwellian gas), `D_over_DE_galerkin_sonine` (Sonine-theory gas) and,
//! when measured coefficients are given, `D_over_DE_galerkin_measured_gas`; `a2_vne` (smooth
//! spheres only), `notes` (smooth HCS only), `formulas`, `not_defined`.

use rayon::prelude::*;
use serde_json::{Map, Value, json};

use super::sonine::{self, SonineSolution};
use super::sonine_quadratic;
use super::{Coefficients, TheoryError, TheoryMode, closed};
use super::{basis, tracer};

/// Collects values, their formulas and the reasons for missing ones; never stores NaN or inf.
struct Builder {
    values: Map<String, Value>,
    formulas: Map<String, Value>,
    not_defined: Map<String, Value>,
}

impl Builder {
    fn new() -> Self {
        Builder {
            values: Map::new(),
            formulas: Map::new(),
            not_defined: Map::new(),
        }
    }

    fn formula(&mut self, key: &str, formula: &str) {
        self.formulas.insert(key.into(), formula.into());
    }

    fn missing(&mut self, key: &str, reason: String) {
        self.not_defined.insert(key.into(), reason.into());
    }

    /// A number, or its reason under `not_defined` (non-finite values count as undefined).
    fn number(&mut self, key: &str, formula: &str, v: Result<f64, TheoryError>) {
        self.formula(key, formula);
        match v {
            Ok(x) if x.is_finite() => {
                self.values.insert(key.into(), json!(x));
            }
            Ok(x) => self.missing(key, format!("non-finite value {x}")),
            Err(e) => self.missing(key, e.to_string()),
        }
    }

    /// An array of numbers (all finite), or its reason.
    fn numbers(&mut self, key: &str, formula: &str, v: Result<Vec<f64>, TheoryError>) {
        self.formula(key, formula);
        match v {
            Ok(xs) if xs.iter().all(|x| x.is_finite()) => {
                self.values.insert(key.into(), json!(xs));
            }
            Ok(_) => self.missing(key, "non-finite value".into()),
            Err(e) => self.missing(key, e.to_string()),
        }
    }

    /// A Sonine solution as `{r, a20, a02, a11, b, bbar}`; spin entries of smooth spheres and
    /// failed solutions go to `not_defined` under `key.name`.
    fn sonine(&mut self, key: &str, formula: &str, s: &Result<SonineSolution, TheoryError>) {
        self.formula(key, formula);
        let spin_keys = ["r", "a02", "a11", "b", "bbar"];
        match s {
            Err(e) => self.missing(key, e.to_string()),
            Ok(sol) => {
                let mut obj = Map::new();
                obj.insert("a20".into(), json!(sol.a20));
                match sol.spin {
                    Some(sp) => {
                        let pairs = [
                            ("r", sp.r),
                            ("a02", sp.a02),
                            ("a11", sp.a11),
                            ("b", sp.b),
                            ("bbar", 2.0 * sp.b / 3.0),
                        ];
                        for (k, v) in pairs {
                            obj.insert(k.into(), json!(v));
                        }
                    }
                    None => {
                        for k in spin_keys {
                            self.missing(
                                &format!("{key}.{k}"),
                                "smooth spheres (beta = -1): spins never change, so r and the spin \
                                 cumulants keep their initial values"
                                    .into(),
                            );
                        }
                    }
                }
                self.values.insert(key.into(), Value::Object(obj));
            }
        }
    }

    /// A converged Galerkin solution: `key` (the value), `key_by_order`, `key_truncation` and
    /// `key_convergence` (`order`, `converged`, `contracting`, `truncation_rule`).
    fn converged(&mut self, key: &str, gas: &str, c: &Result<tracer::Converged, TheoryError>) {
        let v = c.as_ref().map_err(Clone::clone);
        self.number(
            key,
            &format!(
                "Boltzmann-Lorentz Galerkin solved to convergence (basis grown by order, \
                 galerkin_convergence), {gas}"
            ),
            v.clone().map(|c| c.value),
        );
        self.numbers(
            &format!("{key}_by_order"),
            "the same at every order 0, 1, ..: order 1 is the five-function basis",
            v.clone().map(|c| c.by_order.clone()),
        );
        self.number(
            &format!("{key}_truncation"),
            "relative truncation estimate of the value (truncation_rule: geometric = last step \
             and its tail, last_steps = the larger of the last two steps, band = half-width of \
             the orders around the smallest step of a diverging sequence)",
            v.clone().map(|c| c.truncation),
        );
        let conv_key = format!("{key}_convergence");
        self.formula(
            &conv_key,
            "order of the value, whether the tolerance was met, whether every step from order 2 \
             on shrank, and the truncation rule",
        );
        match v {
            Ok(c) => {
                self.values.insert(
                    conv_key,
                    json!({
                        "order": c.order,
                        "converged": c.converged,
                        "contracting": c.contracting,
                        "truncation_rule": c.rule,
                    }),
                );
            }
            Err(e) => self.missing(&conv_key, e.to_string()),
        }
    }

    fn finish(mut self) -> Value {
        self.values
            .insert("formulas".into(), Value::Object(self.formulas));
        self.values
            .insert("not_defined".into(), Value::Object(self.not_defined));
        Value::Object(self.values)
    }
}

/// JSON-safe number (non-finite inputs become `null`, never NaN).
fn safe(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

/// First-Sonine `D/D_E` of the mode with the given coefficients (`eq:D_rough` / `eq:D_termo`).
fn d_first_sonine(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    c: &Coefficients,
) -> Result<f64, TheoryError> {
    match mode {
        TheoryMode::Hcs => closed::d_rough(eps, beta, q, c),
        TheoryMode::Thermostat => closed::d_thermo(eps, beta, q, c.a20),
    }
}

/// The `theory` block for one point (module docs for the keys). `measured`, when given,
/// replaces the Sonine-theory coefficients in `D_over_DE_sonine` and `zeta_star_sonine` (the
/// theory values are then also given as `D_over_DE_sonine_theory`, `zeta_star_sonine_theory`).
pub fn block(
    mode: TheoryMode,
    eps: f64,
    beta: f64,
    q: f64,
    measured: Option<&Coefficients>,
) -> Value {
    let mut b = Builder::new();
    b.values.insert("mode".into(), json!(mode));
    b.values.insert(
        "inputs".into(),
        json!({ "eps": safe(eps), "beta": safe(beta), "q": safe(q) }),
    );
    if let Err(e) = closed::validate(eps, beta, q) {
        b.missing("all", e.to_string());
        return b.finish();
    }
    let d_first_name = match mode {
        TheoryMode::Hcs => "eq:D_rough (first Sonine, HCS)",
        TheoryMode::Thermostat => "eq:D_termo (first Sonine, white noise)",
    };

    b.number("eta", "eta = q(1+beta)/(2(1+q))", Ok(closed::eta(beta, q)));
    let maxwell = tracer::maxwell_gas(mode, eps, beta, q);
    let r_formula = match mode {
        TheoryMode::Hcs => "eq:r_steady: r = sqrt(1+C^2)+C (Maxwell, HCS)",
        TheoryMode::Thermostat => {
            "r = q(1+beta)/(1+2q-beta) (Maxwell, spin balance under white noise)"
        }
    };
    let r_maxwell = match mode {
        TheoryMode::Hcs => closed::r_maxwell_hcs(eps, beta, q),
        TheoryMode::Thermostat => closed::r_maxwell_thermostat(beta, q),
    };
    b.number("r_maxwell", r_formula, r_maxwell);
    let maxwell_d = match mode {
        TheoryMode::Hcs => closed::d_rough_maxwell(eps, beta, q),
        TheoryMode::Thermostat => closed::d_thermo(eps, beta, q, 0.0),
    };
    let maxwell_d_name = match mode {
        TheoryMode::Hcs => "eq:D_roughMax with r_maxwell (smooth-sphere 4/(1+eps)^2 at beta = -1)",
        TheoryMode::Thermostat => "eq:D_termo with a20 = 0",
    };
    b.number("D_over_DE_maxwell", maxwell_d_name, maxwell_d);
    b.number(
        "zeta_star_maxwell",
        "eq:psi_tr with r_maxwell and zero cumulants",
        maxwell
            .as_ref()
            .map_err(Clone::clone)
            .and_then(|c| closed::zeta_star(eps, beta, q, c)),
    );

    let theory = sonine::solve(mode, eps, beta, q, true);
    let theory_b0 = sonine::solve(mode, eps, beta, q, false);
    b.sonine(
        "sonine",
        "linearised Sonine theory of r, a20, a02, a11, b (exact moment engine)",
        &theory,
    );
    b.sonine(
        "sonine_b0",
        "linearised Sonine theory with b = 0",
        &theory_b0,
    );
    b.sonine(
        "sonine_quadratic",
        "Sonine theory of the same truncated distribution keeping every product of cumulants \
         (pair weight f1 f2 in full, balances to all orders; Newton from the linear solution)",
        &sonine_quadratic::solve_quadratic(mode, eps, beta, q, true),
    );

    let theory_coeffs = theory
        .as_ref()
        .map(SonineSolution::coefficients)
        .map_err(Clone::clone);
    let used = match measured {
        Some(m) => Ok(*m),
        None => theory_coeffs.clone(),
    };
    let source = if measured.is_some() {
        "measured"
    } else {
        "sonine"
    };
    b.values.insert("coefficients_source".into(), json!(source));
    b.number(
        "D_over_DE_sonine",
        &format!("{d_first_name} with the {source} coefficients"),
        used.clone()
            .and_then(|c| d_first_sonine(mode, eps, beta, q, &c)),
    );
    b.number(
        "zeta_star_sonine",
        &format!("eq:psi_tr with the {source} coefficients"),
        used.and_then(|c| closed::zeta_star(eps, beta, q, &c)),
    );
    if measured.is_some() {
        b.number(
            "D_over_DE_sonine_theory",
            &format!("{d_first_name} with the Sonine-theory coefficients"),
            theory_coeffs
                .clone()
                .and_then(|c| d_first_sonine(mode, eps, beta, q, &c)),
        );
        b.number(
            "zeta_star_sonine_theory",
            "eq:psi_tr with the Sonine-theory coefficients",
            theory_coeffs
                .clone()
                .and_then(|c| closed::zeta_star(eps, beta, q, &c)),
        );
    }

    b.values.insert(
        "galerkin_basis".into(),
        json!(tracer::five_function_basis_names()),
    );
    let by_basis = maxwell
        .clone()
        .and_then(|gas| tracer::d_over_de_by_basis(mode, eps, beta, q, &gas));
    b.numbers(
        "D_over_DE_galerkin_by_basis",
        "Boltzmann-Lorentz Galerkin in the five-function basis, sizes 1..5 (galerkin_basis \
         order), Maxwellian gas at r_maxwell; size 1 = D_over_DE_maxwell",
        by_basis,
    );
    let by_basis_sonine = theory_coeffs
        .clone()
        .and_then(|gas| tracer::d_over_de_by_basis(mode, eps, beta, q, &gas));
    b.numbers(
        "D_over_DE_galerkin_sonine_by_basis",
        "the same for the gas with the Sonine-theory coefficients; size 1 = D_over_DE_sonine \
         with the Sonine-theory coefficients",
        by_basis_sonine,
    );
    let solve = |gas: Result<Coefficients, TheoryError>| {
        gas.and_then(|g| tracer::d_over_de(mode, eps, beta, q, &g, tracer::TOLERANCE))
    };
    let galerkin_maxwell = solve(maxwell);
    let smooth = beta == -1.0;
    let cap = if smooth {
        tracer::MAX_ORDER_SMOOTH
    } else {
        tracer::MAX_ORDER
    };
    let convergence = json!({
        "tolerance": tracer::TOLERANCE,
        "max_order": cap,
        "basis_sizes": basis::sizes(cap, smooth),
        "basis": tracer::basis_names(cap, smooth),
    });
    b.values.insert("galerkin_convergence".into(), convergence);
    b.formula(
        "galerkin_convergence",
        "the stopping rule (relative change of the last order below tolerance, or max_order) \
         and the basis by order; each solution's own outcome is in its _convergence key",
    );
    b.converged(
        "D_over_DE_galerkin",
        "Maxwellian gas at r_maxwell",
        &galerkin_maxwell,
    );
    b.converged(
        "D_over_DE_galerkin_sonine",
        "gas with the Sonine-theory r and cumulants (linearised)",
        &solve(theory_coeffs),
    );
    if let Some(m) = measured {
        b.converged(
            "D_over_DE_galerkin_measured_gas",
            "gas with this run's measured r, a20, a02, a11, bbar (linearised)",
            &solve(Ok(*m)),
        );
    }

    let vne = match mode {
        TheoryMode::Hcs => (
            "van Noije-Ernst a2, HCS (smooth spheres)",
            closed::a2_vne_hcs(eps),
        ),
        TheoryMode::Thermostat => (
            "van Noije-Ernst a2, white noise (smooth spheres)",
            closed::a2_vne_white_noise(eps),
        ),
    };
    if beta == -1.0 {
        b.number("a2_vne", vne.0, vne.1);
        if mode == TheoryMode::Hcs {
            b.values.insert(
                "notes".into(),
                json!([
                    "beta = -1 is exactly smooth: spins decouple and eta = 0 removes r from \
                        every formula. The HCS limit beta -> -1+ is singular (r ~ 1/(1+beta)^2): \
                        D_over_DE_maxwell tends to 2/(1+eps), not 4/(1+eps)^2."
                ]),
            );
        }
    } else {
        b.formula("a2_vne", vne.0);
        b.missing(
            "a2_vne",
            "applies to smooth spheres (beta = -1) only".into(),
        );
    }
    b.finish()
}

/// Theory blocks on the `eps x beta` grid at fixed `q`, `eps` outer and `beta` inner
/// (`out[i * beta.len() + j]` is `(eps[i], beta[j])`), computed in parallel.
pub fn grid(mode: TheoryMode, eps: &[f64], beta: &[f64], q: f64) -> Vec<Value> {
    let points: Vec<(f64, f64)> = eps
        .iter()
        .flat_map(|&e| beta.iter().map(move |&b| (e, b)))
        .collect();
    points
        .par_iter()
        .map(|&(e, b)| block(mode, e, b, q, None))
        .collect()
}
