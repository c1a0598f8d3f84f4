//! The table of checks. Every allowance is fixed here, with its reason, before the study's
//! runs were looked at; a failure is reported, never absorbed by widening an allowance.

use crate::{PointResult, fmt_g};
use std::fmt::Write as _;

/// Standard errors a deviation may reach on top of the allowance.
pub(crate) const K: f64 = 3.0;

/// `T0/T`, `R0/R` against the Maxwellian two-temperature theory: 2 % of the value. The theory
/// takes both the gas and the intruder Maxwellian; at this gas point the gas's cumulants are
/// about 1 % (`a20` = -0.013, `a11` = -0.011), so corrections of that order, doubled for the
/// intruder's own cumulants at extreme mass ratios, are expected.
pub(crate) const TEMP_MAXWELL: f64 = 0.02;

/// `D0/D` against the first-Sonine Maxwellian `D0`: 5 % of the value (PHYSICS.md: "several per
/// cent" away for rough intruders; the paper figure's 5 % for the gas's first-Sonine `D`).
pub(crate) const D0_SONINE: f64 = 0.05;

/// `D0/D` against the Galerkin solution: its own truncation estimate plus 1 % of the value.
/// The Galerkin intruder is weighted by a two-temperature Maxwellian at the Maxwellian `T0/T`,
/// `R0/T` (not the measured ones) in the Maxwellian gas; the gas's Galerkin `D` matches DSMC to
/// 0.3 % (paper figure), the intruder's temperature error adds about half a per cent.
pub(crate) const D0_GALERKIN: f64 = 0.01;

/// MD (x0 = 1 %, packing fraction 0.0146) against the DSMC tracer limit, standard errors
/// combined: 1 % of `T0/T`, `R0/R` (the gas feels the intruders at O(x0)) and 2 % of `D0/D`
/// (the paper figure's MD-against-DSMC allowance for `D/D_E`; finite density and concentration).
pub(crate) const MD_TEMP: f64 = 0.01;
pub(crate) const MD_D0: f64 = 0.02;

/// The identical intruder (m0/m = sigma0/sigma = 1) is the gas: `T0/T = R0/R = D0/D = 1`
/// exactly, so no allowance.
pub(crate) const IDENTITY: f64 = 0.0;

pub(crate) const RULE: &str = "**Rule**: pass if |measured − reference| <= 3 stderr + allowance (the allowance is a fraction of the reference). \
Allowances fixed in advance in validation/intruder_figure/checks.rs, with their reasons: \
2 % for T0/T and R0/R against the Maxwellian two-temperature theory (it neglects the gas's cumulants, about 1 % here, and the intruder's own); \
5 % for D0/D against the first-Sonine Maxwellian D0 (PHYSICS.md: several per cent); \
the Galerkin truncation estimate + 1 % for D0/D against the Galerkin solution (its intruder weight is the Maxwellian at the theory's T0/T, R0/T); \
0 for the identical intruder (T0/T = R0/R = D0/D = 1 exactly); \
MD against DSMC with the two standard errors combined: 1 % for T0/T and R0/R, 2 % for D0/D (finite concentration x0 = 1 % and density). \
Mimicry: at the mimicry mass T0/T = R0/R = 1 within 3 stderr + 2 % (the Maxwellian theory's allowance); at the other masses of the mimicry sweep \
the check is that they are *clearly not* 1, |measured − 1| > 3 stderr (the row's result says pass when it is outside the errors; \
whether it is also outside the 2 % allowance is in the source column). \
Points the theory flags `intruder_near_critical` and points whose state was not reached are shown but *not graded*.\n";

/// One comparison of a measured value with a reference.
pub(crate) struct Check {
    pub(crate) quantity: String,
    pub(crate) scene: String,
    pub(crate) value: f64,
    pub(crate) stderr: f64,
    pub(crate) reference: f64,
    pub(crate) source: String,
    pub(crate) allowance: f64,
    /// The check is that the value is NOT the reference (outside K stderr).
    pub(crate) differs: bool,
    pub(crate) ungraded: Option<String>,
}

impl Check {
    pub(crate) fn dev(&self) -> f64 {
        self.value - self.reference
    }
    pub(crate) fn passes(&self) -> bool {
        if self.differs {
            self.dev().abs() > K * self.stderr
        } else {
            self.dev().abs() <= K * self.stderr + self.allowance
        }
    }
    fn result(&self) -> String {
        match (&self.ungraded, self.passes()) {
            (Some(why), _) => format!("not graded: {why}"),
            (None, true) => "pass".into(),
            (None, false) => "**FAIL**".into(),
        }
    }
}

fn fmt_err(x: f64, e: f64) -> String {
    if e > 0.0 {
        format!("{x:.5} ± {e:.5}")
    } else {
        format!("{x:.5}")
    }
}

pub(crate) fn checks_table(checks: &[Check]) -> String {
    let mut s = String::from(
        "| quantity | scene | measured | reference | source | dev / stderr | allowance | result |\n|---|---|---|---|---|---|---|---|\n",
    );
    for c in checks {
        let z = if c.stderr > 0.0 {
            format!("{:+.2}", c.dev() / c.stderr)
        } else {
            "—".into()
        };
        let _ = writeln!(
            s,
            "| {} | {} | {} | {:.5} | {} | {z} | {} | {} |",
            c.quantity,
            c.scene,
            fmt_err(c.value, c.stderr),
            c.reference,
            c.source,
            if c.differs {
                "must differ".to_string()
            } else {
                format!("{:.5}", c.allowance)
            },
            c.result()
        );
    }
    s
}

/// Why a point is not graded against the Maxwellian theory, if it is not.
fn ungraded(p: &PointResult) -> Option<String> {
    if p.near_critical() {
        return Some("theory flags intruder_near_critical".into());
    }
    p.not_reached()
}

#[allow(clippy::too_many_arguments)]
fn push(
    out: &mut Vec<Check>,
    quantity: &str,
    scene: String,
    m: Option<(f64, f64)>,
    reference: Option<f64>,
    source: String,
    rel: f64,
    ungraded: Option<String>,
) {
    if let (Some((v, e)), Some(r)) = (m, reference) {
        out.push(Check {
            quantity: quantity.into(),
            scene,
            value: v,
            stderr: e,
            reference: r,
            source,
            allowance: rel * r.abs(),
            differs: false,
            ungraded,
        });
    }
}

/// DSMC points against the theory.
fn theory_checks(points: &[&PointResult], out: &mut Vec<Check>) {
    for p in points {
        let u = ungraded(p);
        let sc = p.label();
        if p.mass_ratio == 1.0 && p.size_ratio == 1.0 {
            for q in ["T0_over_T", "R0_over_R", "D0_over_D"] {
                push(
                    out,
                    &q.replace("_over_", "/"),
                    sc.clone(),
                    p.measured(q),
                    Some(1.0),
                    "identical intruder (exact)".into(),
                    IDENTITY,
                    p.not_reached(),
                );
            }
        }
        for (q, t) in [
            ("T0_over_T", "T0_over_T_maxwell"),
            ("R0_over_R", "R0_over_R_maxwell"),
        ] {
            push(
                out,
                &q.replace("_over_", "/"),
                sc.clone(),
                p.measured(q),
                p.theory(t),
                "Maxwellian two-temperature theory".into(),
                TEMP_MAXWELL,
                u.clone(),
            );
        }
        push(
            out,
            "D0/D",
            sc.clone(),
            p.measured("D0_over_D"),
            p.theory("D0_over_D_sonine"),
            "first Sonine (Maxwellian)".into(),
            D0_SONINE,
            u.clone(),
        );
        let trunc = p.theory("D0_over_D_galerkin_truncation").unwrap_or(0.0);
        push(
            out,
            "D0/D",
            sc,
            p.measured("D0_over_D"),
            p.theory("D0_over_D_galerkin"),
            format!("Galerkin (truncation {trunc:.1e})"),
            D0_GALERKIN + trunc,
            u,
        );
    }
}

/// The mimicry test: T0/T = R0/R = 1 at the mimicry mass, clearly not elsewhere.
fn mimicry_checks(points: &[&PointResult], out: &mut Vec<Check>) {
    for p in points {
        let Some(mim) = p.theory("intruder_mimicry_mass_ratio") else {
            continue;
        };
        let at = (p.mass_ratio / mim - 1.0).abs() < 1e-5;
        for q in ["T0_over_T", "R0_over_R"] {
            let Some((v, e)) = p.measured(q) else {
                continue;
            };
            let source = if at {
                format!("mimicry: m0/m = {} gives 1", fmt_g(mim))
            } else {
                format!(
                    "mimicry mass {} ≠ m0/m: must differ from 1 ({} the 2 % allowance; Maxwell {:.4})",
                    fmt_g(mim),
                    if (v - 1.0).abs() > K * e + TEMP_MAXWELL {
                        "also outside"
                    } else {
                        "inside"
                    },
                    p.theory(&format!("{q}_maxwell")).unwrap_or(f64::NAN)
                )
            };
            out.push(Check {
                quantity: format!("{} (mimicry)", q.replace("_over_", "/")),
                scene: p.label(),
                value: v,
                stderr: e,
                reference: 1.0,
                source,
                allowance: if at { TEMP_MAXWELL } else { 0.0 },
                differs: !at,
                ungraded: p.not_reached(),
            });
        }
    }
}

/// MD against the DSMC point of the same intruder.
fn md_checks(md: &[&PointResult], dsmc: &[&PointResult], out: &mut Vec<Check>) {
    for p in md {
        let Some(d) = dsmc.iter().find(|d| {
            (d.mass_ratio - p.mass_ratio).abs() < 1e-9 && (d.size_ratio - p.size_ratio).abs() < 1e-9
        }) else {
            continue;
        };
        let why = p.not_reached().or(d.not_reached());
        for (q, rel) in [
            ("T0_over_T", MD_TEMP),
            ("R0_over_R", MD_TEMP),
            ("D0_over_D", MD_D0),
        ] {
            let (Some((v, e)), Some((r, re))) = (p.measured(q), d.measured(q)) else {
                continue;
            };
            out.push(Check {
                quantity: q.replace("_over_", "/"),
                scene: p.label(),
                value: v,
                stderr: (e * e + re * re).sqrt(),
                reference: r,
                source: format!("DSMC tracer limit {r:.5} ± {re:.5} (errors combined)"),
                allowance: rel * r.abs(),
                differs: false,
                ungraded: why.clone(),
            });
        }
    }
}

pub(crate) fn all_checks(
    fig: &[&PointResult],
    mim: &[&PointResult],
    md: &[&PointResult],
    md_dsmc: &[&PointResult],
) -> Vec<Check> {
    let mut out = Vec::new();
    theory_checks(fig, &mut out);
    theory_checks(md_dsmc, &mut out);
    theory_checks(mim, &mut out);
    mimicry_checks(mim, &mut out);
    md_checks(md, md_dsmc, &mut out);
    out
}
