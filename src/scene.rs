//! Scene files: what physics is in play and what the user wants to know. Parsing (serde,
//! unknown fields rejected), flag overrides, validation, defaults, and the effects to simulate.

use crate::accuracy::{Knob, Knobs, Plan, Study};
pub use crate::model::Mode;
use crate::model::{IntruderMaterial, IntruderNoise, Material};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// Number density of the paper's MD: 8000 spheres in a cubic box of side 132.
pub const PAPER_DENSITY: f64 = 8000.0 / (132.0 * 132.0 * 132.0);

/// The scene that runs when no `--config` is given: the paper's point
/// `eps = 0.9, beta = 0.9, q = 0.4` in the HCS.
pub const DEFAULT_SCENE: &str = include_str!("../configs/paper-hcs.json");

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    Dsmc,
    Md,
}

/// What a scene can ask to measure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Observable {
    /// `r` and the rotational temperature (rough spheres only).
    Spin,
    /// `a02`, `a11` (rough spheres only); `a20` is always measured.
    SpinCumulants,
    /// The spin–velocity correlation `bbar` (rough spheres only).
    Bbar,
    /// Mean-square displacement of tagged particles and `D/D_E`.
    Diffusion,
    /// Down-sampled time series in the result.
    Series,
    /// The tagged particles' velocity autocorrelation (`series.vacf_tau`, `series.vacf`) and
    /// the Green–Kubo `D_over_DE_gk` (needs `diffusion`: it is checked against the MSD route).
    Vacf,
    /// Marginal distributions of `|c|`, `|w*|`, `cos theta` and the tail of `c^2`, beside the
    /// Maxwell and Maxwell x (1 + Sonine) curves (the top-level `distributions` object).
    Distributions,
}

impl Observable {
    /// What a scene without an `observables` list measures (not the VACF and the
    /// distributions, which a scene asks for by name: the embedded default scene does).
    pub const ALL: [Observable; 5] = [
        Observable::Spin,
        Observable::SpinCumulants,
        Observable::Bbar,
        Observable::Diffusion,
        Observable::Series,
    ];
    pub fn needs_spin(self) -> bool {
        matches!(
            self,
            Observable::Spin | Observable::SpinCumulants | Observable::Bbar
        )
    }
    pub fn name(self) -> &'static str {
        match self {
            Observable::Spin => "spin",
            Observable::SpinCumulants => "spin_cumulants",
            Observable::Bbar => "bbar",
            Observable::Diffusion => "diffusion",
            Observable::Series => "series",
            Observable::Vacf => "vacf",
            Observable::Distributions => "distributions",
        }
    }
}

/// Tagged particles: mechanically identical to the gas (tagging gas particles is then the same
/// as tracers obeying the Boltzmann–Lorentz equation), or none.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tracers {
    Gas,
    None,
}

/// White-noise settings: exactly one of `chi` and `temperature`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ThermostatSpec {
    /// Noise strength: velocity kicks of variance `chi^2 dt` per component (scene units).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub chi: Option<f64>,
    /// Steady temperature to reach; `chi` then follows from `m chi^2 = zeta T` (eq. `eq:psi_tr`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub temperature: Option<f64>,
}

/// The discarded transient: a fixed number of collisions per particle, or `"auto"`: stretches
/// are discarded until the state is reached (the rule of [`crate::observe::transient`]), up to
/// a cap. Written as a number or the word `auto` in scene files and flags.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Transient {
    Collisions(f64),
    Auto,
}

impl Transient {
    /// The fixed number of collisions per particle, if it is one.
    pub fn fixed(self) -> Option<f64> {
        match self {
            Transient::Collisions(x) => Some(x),
            Transient::Auto => None,
        }
    }
    /// Parses a flag's value: a number of collisions per particle or `auto`.
    pub fn parse(s: &str) -> Result<Transient, String> {
        if s.trim().eq_ignore_ascii_case("auto") {
            return Ok(Transient::Auto);
        }
        s.trim()
            .parse::<f64>()
            .map(Transient::Collisions)
            .map_err(|_| format!("`{s}` is neither a number of collisions per particle nor `auto`"))
    }
}

impl Serialize for Transient {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Transient::Collisions(x) => s.serialize_f64(*x),
            Transient::Auto => s.serialize_str("auto"),
        }
    }
}

impl<'de> Deserialize<'de> for Transient {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Transient, D::Error> {
        struct V;
        impl serde::de::Visitor<'_> for V {
            type Value = Transient;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number of collisions per particle or \"auto\"")
            }
            fn visit_f64<E: serde::de::Error>(self, x: f64) -> Result<Transient, E> {
                Ok(Transient::Collisions(x))
            }
            fn visit_u64<E: serde::de::Error>(self, x: u64) -> Result<Transient, E> {
                Ok(Transient::Collisions(x as f64))
            }
            fn visit_i64<E: serde::de::Error>(self, x: i64) -> Result<Transient, E> {
                Ok(Transient::Collisions(x as f64))
            }
            fn visit_str<E: serde::de::Error>(self, s: &str) -> Result<Transient, E> {
                match s {
                    "auto" => Ok(Transient::Auto),
                    _ => Err(E::invalid_value(serde::de::Unexpected::Str(s), &self)),
                }
            }
        }
        d.deserialize_any(V)
    }
}

/// Settings of the event-driven MD (only with `"method": "md"`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MdSpec {
    /// Side of the cubic periodic box (scene length units).
    pub box_len: f64,
}

/// An intruder species as written (DESIGN.md, *Contract additions*): the ratios are required,
/// the coefficients default to the gas's.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IntruderFile {
    /// `m0/m`.
    pub mass_ratio: Option<f64>,
    /// `sigma0/sigma`.
    pub size_ratio: Option<f64>,
    pub q: Option<f64>,
    /// Restitution coefficients of intruder–gas collisions.
    pub eps: Option<f64>,
    pub beta: Option<f64>,
    /// Number of intruders (per replica; DSMC default: as many as gas particles; MD: 80).
    pub count: Option<u64>,
    /// Thermostat only: `equal_power` (default), `same_kicks` or `none`.
    pub noise: Option<IntruderNoise>,
}

/// The resolved intruder: every field set, recorded as `params.intruder`.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct IntruderScene {
    pub mass_ratio: f64,
    pub size_ratio: f64,
    pub q: f64,
    pub eps: f64,
    pub beta: f64,
    pub count: usize,
    /// Only under the thermostat.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub noise: Option<IntruderNoise>,
    /// The DSMC's initial `T0/T` and `R0/T` of the intruders: the Maxwellian two-temperature
    /// theory's steady values (so that the transient does not have to grow them: a heavy
    /// intruder's `T0/T` in the HCS reaches thousands), or the gas's own (`1` and `r0`) where
    /// the theory has none.
    pub start_t0_over_t: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub start_r0_over_t: Option<f64>,
    /// Where the start came from, and (DSMC, when `count` was not given) why `count` is what
    /// it is.
    pub start_source: String,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub count_rule: Option<String>,
    /// The intruder's velocity relaxation time `D0/(T0/m0)` in collisions per particle (first
    /// Sonine, Maxwellian theory): the MSD segments must be several of these long.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_time: Option<f64>,
    /// The start is not expected to be the steady state (no theory value, or the theory flags
    /// the intruder as near-critical): the automatic transient then watches `T0/T` and `R0/R`.
    pub start_unsettled: bool,
}

impl IntruderScene {
    /// The intruder's material against the scene's gas.
    pub fn material(&self, gas: &Material) -> IntruderMaterial {
        IntruderMaterial::new(
            gas,
            self.mass_ratio,
            self.size_ratio,
            self.q,
            self.eps,
            self.beta,
        )
        .expect("validated in Scene::resolve")
    }
}

/// MSD segments (batches) at least this many intruder velocity relaxation times long (the
/// gas's own default batch of 10 is 7.8 of its relaxation times, 1.28, at the paper's point).
pub const INTRUDER_SEGMENTS: f64 = 7.5;

/// Default number of MD intruders among the gas spheres (1 % of the paper's 8000).
pub const MD_DEFAULT_INTRUDERS: usize = 80;

/// A scene file as written: every field optional, unknown fields rejected.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneFile {
    pub description: Option<String>,
    pub mode: Option<Mode>,
    pub method: Option<Method>,
    pub eps: Option<f64>,
    pub beta: Option<f64>,
    pub q: Option<f64>,
    pub particles: Option<u64>,
    pub collisions_per_particle: Option<f64>,
    /// Collisions per particle, or "auto" (the default of the DSMC).
    pub transient: Option<Transient>,
    /// Cap of the automatic transient, collisions per particle.
    pub transient_cap: Option<f64>,
    pub replicas: Option<u64>,
    pub seed: Option<u64>,
    pub threads: Option<u64>,
    /// DSMC step (block lifetime) in collisions per particle.
    pub dtau: Option<f64>,
    pub block_size: Option<u64>,
    /// Batch length for error bars, collisions per particle.
    pub batch: Option<f64>,
    /// Initial `R(0)/T(0)`.
    pub r0: Option<f64>,
    /// Initial temperature `T(0)` (scene units).
    pub temperature0: Option<f64>,
    pub mass: Option<f64>,
    pub sigma: Option<f64>,
    /// Number density (DSMC; the MD takes it from `particles / box^3`).
    pub density: Option<f64>,
    pub observables: Option<Vec<Observable>>,
    pub tracers: Option<Tracers>,
    pub thermostat: Option<ThermostatSpec>,
    pub md: Option<MdSpec>,
    /// An intruder species (tracer limit in the DSMC; a finite concentration in the MD).
    pub intruder: Option<IntruderFile>,
    /// Carry spin arrays even for smooth spheres (a test of the effect switch, not physics).
    pub force_spin: Option<bool>,
    pub series_points: Option<u64>,
    /// Initial velocities: "maxwellian" (default), "one_hot" or "bimodal" (DSMC).
    pub start: Option<crate::dsmc::Start>,
    /// Parameter lists or ranges: read by `dsmc sweep` (src/sweep/), refused by a single run.
    pub sweep: Option<serde_json::Value>,
}

/// Bad input: the field (or flag), its value and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    pub field: String,
    pub value: String,
    pub allowed: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} = {}: {}", self.field, self.value, self.allowed)
    }
}

impl std::error::Error for SceneError {}

fn bad(field: &str, value: impl std::fmt::Display, allowed: &str) -> SceneError {
    SceneError {
        field: field.to_string(),
        value: value.to_string(),
        allowed: allowed.to_string(),
    }
}

impl SceneFile {
    /// Parses a scene; a type error names the field it happened in.
    pub fn parse(text: &str) -> Result<SceneFile, SceneError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let msg = inner.to_string();
            // serde names an unknown field in its message; a path "." means the top level
            let field = if let Some(rest) = msg.strip_prefix("unknown field `") {
                let name = rest.split('`').next().unwrap_or("?");
                if path == "." {
                    name.to_string()
                } else {
                    format!("{path}.{name}")
                }
            } else {
                path
            };
            bad(&format!("scene field `{field}`"), "(as written)", &msg)
        })
    }
}

/// A value and where it came from, so that errors can name the flag or the scene field.
fn origin(field: &str, flags: &BTreeMap<String, String>) -> String {
    match flags.get(field) {
        Some(flag) => format!("flag {flag}"),
        None => format!("scene field `{field}`"),
    }
}

/// The complete resolved scene: every knob with its value, recorded in every result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Scene {
    pub description: String,
    pub mode: Mode,
    pub method: Method,
    pub eps: f64,
    pub beta: f64,
    pub q: f64,
    pub particles: usize,
    pub collisions_per_particle: f64,
    pub transient: Transient,
    /// Cap of the automatic transient, collisions per particle (only with `transient: auto`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub transient_cap: Option<f64>,
    pub replicas: usize,
    pub seed: u64,
    pub threads: Option<usize>,
    pub dtau: f64,
    pub block_size: usize,
    pub batch: f64,
    pub r0: f64,
    pub temperature0: f64,
    pub mass: f64,
    pub sigma: f64,
    pub density: f64,
    /// Carnahan–Starling pair correlation at contact at the scene's packing fraction.
    pub g2: f64,
    pub observables: Vec<Observable>,
    pub tracers: Tracers,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub thermostat: Option<ThermostatSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub md: Option<MdSpec>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub intruder: Option<IntruderScene>,
    pub force_spin: bool,
    pub series_points: usize,
    pub start: crate::dsmc::Start,
    /// Warnings about legal but unusual input (e.g. negative `eps`).
    #[serde(skip)]
    pub warnings: Vec<String>,
}

/// What the run will simulate, derived once from the scene (the `effects` of the result).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Effects {
    pub rotation: bool,
    pub tracers: bool,
    pub white_noise: bool,
    pub rescaling: bool,
    pub intruders: bool,
}

impl Effects {
    pub fn names(&self) -> Vec<&'static str> {
        let mut v = vec!["collisions"];
        if self.rotation {
            v.push("rotation");
        }
        if self.tracers {
            v.push("tracers");
        }
        if self.white_noise {
            v.push("white_noise");
        }
        if self.rescaling {
            v.push("rescaling");
        }
        if self.intruders {
            v.push("intruders");
        }
        v
    }
}

fn check_range(
    field: &str,
    flags: &BTreeMap<String, String>,
    x: f64,
    ok: bool,
    allowed: &str,
) -> Result<(), SceneError> {
    if !x.is_finite() || !ok {
        return Err(bad(&origin(field, flags), x, allowed));
    }
    Ok(())
}

impl Scene {
    /// Resolves a scene file (with flag overrides already merged in; `flags` maps each field
    /// that a flag set to the flag's name) into a validated scene with every default filled.
    pub fn resolve(f: &SceneFile, flags: &BTreeMap<String, String>) -> Result<Scene, SceneError> {
        let o = |k: &str| origin(k, flags);
        if f.sweep.is_some() {
            return Err(bad(
                "scene field `sweep`",
                "(present)",
                "a sweep runs with `dsmc sweep --config FILE`, not as one run",
            ));
        }
        let mode = f.mode.unwrap_or(Mode::Hcs);
        let method = f.method.unwrap_or(Method::Dsmc);
        let eps = f.eps.unwrap_or(0.9);
        let beta = f.beta.unwrap_or(0.9);
        let q = f.q.unwrap_or(0.4);
        check_range(
            "eps",
            flags,
            eps,
            (-1.0..=1.0).contains(&eps),
            "allowed range [-1, 1]",
        )?;
        check_range(
            "beta",
            flags,
            beta,
            (-1.0..=1.0).contains(&beta),
            "allowed range [-1, 1]",
        )?;
        check_range(
            "q",
            flags,
            q,
            q > 0.0 && q <= 2.0 / 3.0 + 1e-12,
            "allowed range (0, 2/3]",
        )?;
        let mut warnings = Vec::new();
        if eps < 0.0 {
            warnings.push(format!(
                "eps = {eps} < 0: negative normal restitution (reported for nanoparticles) is outside the usual model"
            ));
        }
        let particles = f.particles.unwrap_or(match method {
            Method::Dsmc => 100_000,
            Method::Md => 8000,
        });
        if !(2..=2_000_000_000).contains(&particles) {
            return Err(bad(&o("particles"), particles, "allowed range [2, 2e9]"));
        }
        let collisions_per_particle = f.collisions_per_particle.unwrap_or(200.0);
        check_range(
            "collisions_per_particle",
            flags,
            collisions_per_particle,
            collisions_per_particle > 0.0 && collisions_per_particle <= 1e9,
            "allowed range (0, 1e9]",
        )?;
        // the DSMC's default is the automatic transient; the MD runs a fixed one (its runs are
        // not synchronised stretch by stretch), 30 collisions per particle as before
        let mut transient = f.transient.unwrap_or(match method {
            Method::Dsmc => Transient::Auto,
            Method::Md => Transient::Collisions(30.0),
        });
        if method == Method::Md && transient == Transient::Auto {
            warnings.push(format!(
                "{} = auto: the automatic transient is the DSMC's; the MD discards a fixed 30 collisions per particle (give a number to choose)",
                o("transient")
            ));
            transient = Transient::Collisions(30.0);
        }
        if let Transient::Collisions(x) = transient {
            check_range(
                "transient",
                flags,
                x,
                (0.0..=1e9).contains(&x),
                "allowed range [0, 1e9] collisions per particle, or auto",
            )?;
        }
        let transient_cap = match (transient, f.transient_cap) {
            (Transient::Auto, cap) => {
                let cap = cap.unwrap_or(crate::observe::transient::DEFAULT_CAP);
                check_range(
                    "transient_cap",
                    flags,
                    cap,
                    cap > 0.0 && cap <= 1e9,
                    "allowed range (0, 1e9] collisions per particle",
                )?;
                Some(cap)
            }
            (Transient::Collisions(_), Some(cap)) => {
                return Err(bad(
                    &o("transient_cap"),
                    cap,
                    "only with transient = auto (a fixed transient has no cap)",
                ));
            }
            (Transient::Collisions(_), None) => None,
        };
        let replicas = f.replicas.unwrap_or(2);
        if !(1..=100_000).contains(&replicas) {
            return Err(bad(&o("replicas"), replicas, "allowed range [1, 100000]"));
        }
        let threads = f.threads;
        if let Some(t) = threads
            && !(1..=1024).contains(&t)
        {
            return Err(bad(&o("threads"), t, "allowed range [1, 1024]"));
        }
        // The HCS step only sets how long cache blocks live (the collisions inside are exact in
        // continuous time); under white noise it is also the splitting step of the kicks, whose
        // O(dtau^2) error in T and r is below the statistical error from dtau = 0.25 on
        // (validation/README.md).
        let dtau = f.dtau.unwrap_or(match mode {
            Mode::Hcs => 1.0,
            Mode::Thermostat => 0.25,
        });
        check_range(
            "dtau",
            flags,
            dtau,
            dtau > 0.0 && dtau <= 100.0,
            "allowed range (0, 100] collisions per particle per step",
        )?;
        let block_size = f.block_size.unwrap_or(4096);
        if !(2..=1 << 30).contains(&block_size) {
            return Err(bad(&o("block_size"), block_size, "allowed range [2, 2^30]"));
        }
        let mut batch = f.batch.unwrap_or(10.0);
        check_range(
            "batch",
            flags,
            batch,
            batch <= 1e6,
            "allowed range [dtau, 1e6] collisions per particle",
        )?;
        if batch < dtau {
            return Err(bad(
                &format!("{} and {}", o("batch"), o("dtau")),
                format!("{batch} and {dtau}"),
                "a batch holds at least one step: batch >= dtau",
            ));
        }
        if batch > collisions_per_particle {
            return Err(bad(
                &format!("{} and {}", o("batch"), o("collisions_per_particle")),
                format!("{batch} and {collisions_per_particle}"),
                "the window needs at least one batch: batch <= collisions_per_particle",
            ));
        }
        let r0 = f.r0.unwrap_or(1.0);
        check_range(
            "r0",
            flags,
            r0,
            (0.0..=1e12).contains(&r0),
            "allowed range [0, 1e12]",
        )?;
        let temperature0 = f.temperature0.unwrap_or(1.0);
        check_range(
            "temperature0",
            flags,
            temperature0,
            temperature0 > 0.0 && temperature0 < 1e300,
            "allowed range (0, 1e300)",
        )?;
        let mass = f.mass.unwrap_or(1.0);
        check_range(
            "mass",
            flags,
            mass,
            mass > 0.0 && mass < 1e300,
            "allowed range (0, 1e300)",
        )?;
        // Defaults of the paper's MD: sigma = 2, m = 1, 8000 spheres in a box of 132.
        let sigma = f.sigma.unwrap_or(2.0);
        check_range(
            "sigma",
            flags,
            sigma,
            sigma > 0.0 && sigma < 1e100,
            "allowed range (0, 1e100)",
        )?;
        let md = match (method, &f.md) {
            (Method::Md, Some(m)) => {
                check_range(
                    "md.box_len",
                    flags,
                    m.box_len,
                    m.box_len >= 2.0 * sigma,
                    "at least two diameters",
                )?;
                Some(m.clone())
            }
            (Method::Md, None) => Some(MdSpec { box_len: 132.0 }),
            (Method::Dsmc, Some(_)) => {
                return Err(bad(
                    "scene field `md`",
                    "(present)",
                    "only with \"method\": \"md\"",
                ));
            }
            (Method::Dsmc, None) => None,
        };
        let density = match (&md, f.density) {
            (Some(_), Some(d)) => {
                return Err(bad(
                    &o("density"),
                    d,
                    "not with \"method\": \"md\" (the density is particles / box_len^3)",
                ));
            }
            (Some(m), None) => particles as f64 / m.box_len.powi(3),
            (None, Some(d)) => d,
            (None, None) => PAPER_DENSITY,
        };
        check_range(
            "density",
            flags,
            density,
            density > 0.0 && density < 1e300,
            "allowed range (0, 1e300)",
        )?;
        let phi = density * std::f64::consts::PI * sigma.powi(3) / 6.0;
        if phi >= 0.5 {
            let fields = if md.is_some() {
                format!(
                    "{}, scene field `md.box_len` and {}",
                    o("particles"),
                    o("sigma")
                )
            } else {
                format!("{} and {}", o("density"), o("sigma"))
            };
            return Err(bad(
                &fields,
                format!("{density} and {sigma}"),
                &format!("the packing fraction n pi sigma^3 / 6 = {phi:.3e} must stay below 0.5"),
            ));
        }
        let g2 = (1.0 - phi / 2.0) / (1.0 - phi).powi(3);
        let thermostat = match (mode, &f.thermostat) {
            (Mode::Hcs, Some(_)) => {
                return Err(bad(
                    "scene field `thermostat`",
                    "(present)",
                    "only with \"mode\": \"thermostat\"",
                ));
            }
            (Mode::Hcs, None) => None,
            (Mode::Thermostat, t) => {
                let t = t.clone().unwrap_or_default();
                match (t.chi, t.temperature) {
                    (Some(c), Some(tt)) => {
                        return Err(bad(
                            "scene fields `thermostat.chi` and `thermostat.temperature`",
                            format!("{c} and {tt}"),
                            "give one of them, not both",
                        ));
                    }
                    (Some(c), None) => check_range(
                        "thermostat.chi",
                        flags,
                        c,
                        c > 0.0 && c < 1e150,
                        "allowed range (0, 1e150)",
                    )?,
                    (None, Some(tt)) => check_range(
                        "thermostat.temperature",
                        flags,
                        tt,
                        tt > 0.0 && tt < 1e300,
                        "allowed range (0, 1e300)",
                    )?,
                    (None, None) => {}
                }
                let mut t = t;
                if t.chi.is_none() && t.temperature.is_none() {
                    t.temperature = Some(temperature0);
                }
                Some(t)
            }
        };
        let smooth = beta == -1.0;
        let observables = match &f.observables {
            Some(list) => {
                let mut l = list.clone();
                l.sort();
                l.dedup();
                // flags override the scene file: observables that a flag made impossible
                // (`--beta -1`: no spins; `--tracers none`: no tagged particles) are dropped,
                // so that e.g. `dsmc --beta -1` still runs the embedded default scene
                if smooth && flags.contains_key("beta") {
                    l.retain(|x| !x.needs_spin());
                }
                if f.tracers == Some(Tracers::None) && flags.contains_key("tracers") {
                    l.retain(|x| !matches!(x, Observable::Diffusion | Observable::Vacf));
                }
                if l.contains(&Observable::Vacf) && !l.contains(&Observable::Diffusion) {
                    return Err(bad(
                        &o("observables"),
                        "vacf",
                        "the velocity autocorrelation needs \"diffusion\" among the observables (it is measured on the tagged particles and checked against the MSD route)",
                    ));
                }
                if smooth && let Some(x) = l.iter().find(|x| x.needs_spin()) {
                    return Err(bad(
                        &o("observables"),
                        x.name(),
                        "spin observables need rough spheres (beta > -1): smooth spheres never change their spins",
                    ));
                }
                l
            }
            None => Observable::ALL
                .iter()
                .copied()
                .filter(|x| !(smooth && x.needs_spin()))
                .collect(),
        };
        let tracers = match (f.tracers, observables.contains(&Observable::Diffusion)) {
            (Some(Tracers::None), true) if f.observables.is_some() => {
                return Err(bad(
                    &o("tracers"),
                    "none",
                    "contradicts observables containing \"diffusion\": diffusion is measured on tagged particles",
                ));
            }
            (Some(Tracers::Gas), false) if f.observables.is_some() => {
                return Err(bad(
                    &o("tracers"),
                    "gas",
                    "tagged particles need \"diffusion\" among the observables (nothing else reads them)",
                ));
            }
            (Some(t), _) => t,
            (None, true) => Tracers::Gas,
            (None, false) => Tracers::None,
        };
        let observables = if tracers == Tracers::None {
            observables
                .into_iter()
                .filter(|o| *o != Observable::Diffusion)
                .collect()
        } else {
            observables
        };
        if tracers == Tracers::Gas && method == Method::Dsmc && batch < 10.0 {
            // MSD segments of a short batch still remember their ballistic start (pitfall 7)
            let study = Study::embedded();
            let k = Knobs {
                particles: usize::MAX,
                dtau: 0.0,
                block: usize::MAX,
                batch,
                transient: f64::INFINITY,
            };
            let worst = |batch: f64| {
                let k = Knobs { batch, ..k };
                ["paper", "hard"]
                    .iter()
                    .filter_map(|p| study.knob_bound(p, Knob::Batch, &k, "D_over_DE"))
                    .reduce(f64::max)
            };
            warnings.push(match (worst(batch), worst(10.0)) {
                (Some(b), Some(b10)) => format!(
                    "batch = {batch} collisions per particle is short for D/D_E: the accuracy study bounds its bias at {:.2} % (worst studied point), against {:.2} % for batches of 10; --target-stderr never certifies batches below 10",
                    100.0 * b,
                    100.0 * b10
                ),
                _ => format!(
                    "batch = {batch} collisions per particle is shorter than any the accuracy study measured: D/D_E may be biased; use batches of 10 or more"
                ),
            });
        }
        let force_spin = f.force_spin.unwrap_or(false);
        let series_points = f.series_points.unwrap_or(200);
        if series_points > 1_000_000 {
            return Err(bad(
                &o("series_points"),
                series_points,
                "allowed range [0, 1e6]",
            ));
        }
        let intruder = match &f.intruder {
            Some(i) => Some(resolve_intruder(
                i, flags, mode, method, eps, beta, q, particles, &md, sigma,
            )?),
            None => None,
        };
        // A heavy intruder's velocity stays correlated for about its relaxation time: MSD
        // segments (batches) must be several of them long, or D0 comes out low (at m0/m = 8 a
        // batch of 10 gave D0/D = 0.95 against 1.19 from batches of 40: validation/intruder/).
        if let Some(t) = intruder.as_ref().and_then(|i| i.velocity_time) {
            let need = (INTRUDER_SEGMENTS * t).ceil();
            if batch < need {
                if f.batch.is_none() && need <= collisions_per_particle / 4.0 {
                    warnings.push(format!(
                        "batch raised from {batch} to {need} collisions per particle: the intruder's velocity relaxation time is {t:.2} (first Sonine), and its MSD segments must be {INTRUDER_SEGMENTS} of them long for an unbiased D0"
                    ));
                    batch = need;
                } else {
                    warnings.push(format!(
                        "{} = {batch} collisions per particle is short for the intruder's D0: its velocity relaxation time is {t:.2} (first Sonine); batches under {need} bias D0 low (validation/intruder/)",
                        o("batch")
                    ));
                }
            }
        }
        if method == Method::Md && mode == Mode::Thermostat {
            return Err(bad(
                &o("method"),
                "md",
                "the MD engine runs the HCS only (mode hcs)",
            ));
        }
        Ok(Scene {
            description: f.description.clone().unwrap_or_default(),
            mode,
            method,
            eps,
            beta,
            q,
            particles: particles as usize,
            collisions_per_particle,
            transient,
            transient_cap,
            replicas: replicas as usize,
            seed: f.seed.unwrap_or(1),
            threads: threads.map(|t| t as usize),
            dtau,
            block_size: block_size as usize,
            batch,
            r0,
            temperature0,
            mass,
            sigma,
            density,
            g2,
            observables,
            tracers,
            thermostat,
            md,
            intruder,
            force_spin,
            series_points: series_points as usize,
            start: f.start.unwrap_or_default(),
            warnings,
        })
    }

    /// The settings of this scene that carry a systematic error.
    pub fn knobs(&self) -> Knobs {
        Knobs {
            particles: self.particles,
            dtau: self.dtau,
            block: self.block_size,
            batch: self.batch,
            transient: self.transient_floor(),
        }
    }

    /// The shortest transient the scene can run, collisions per particle: the fixed one, or
    /// the automatic rule's minimum (three stretches).
    pub fn transient_floor(&self) -> f64 {
        match self.transient {
            Transient::Collisions(x) => x,
            Transient::Auto => crate::observe::transient::min_collisions(self.dtau),
        }
    }

    /// Tightens the settings for a run to a relative standard error `target` of `observable`:
    /// the cheapest settings, no looser than the scene's, whose systematic error the accuracy
    /// study bounds below the target ([`crate::accuracy`]). The plan says whether the study
    /// certifies them and what was changed.
    pub fn adjust_for_target(&mut self, observable: &str, target: f64) -> Plan {
        let floor = self.transient_floor();
        let plan =
            Study::embedded().plan(self.mode, observable, target, &self.knobs(), self.replicas);
        let k = plan.knobs;
        self.particles = k.particles;
        self.dtau = k.dtau;
        self.block_size = k.block;
        self.batch = k.batch;
        if k.transient != floor {
            // the study certifies fixed transients: one longer than the automatic rule's
            // minimum replaces it
            self.transient = Transient::Collisions(k.transient);
            self.transient_cap = None;
        }
        plan
    }

    pub fn material(&self) -> Material {
        Material::new(self.eps, self.beta, self.q).expect("validated in Scene::resolve")
    }

    pub fn wants(&self, o: Observable) -> bool {
        self.observables.contains(&o)
    }

    /// The effects to simulate: spins only for rough spheres (or when forced) and when
    /// something needs them — for rough spheres the spins always act back on the velocities,
    /// so they are carried even when no spin observable is asked for; tracking only for
    /// diffusion; noise only under the thermostat; rescaling only in the HCS.
    pub fn effects(&self) -> Effects {
        Effects {
            rotation: self.beta > -1.0 || self.force_spin,
            tracers: self.tracers == Tracers::Gas,
            white_noise: self.mode == Mode::Thermostat,
            rescaling: self.mode == Mode::Hcs,
            intruders: self.intruder.is_some(),
        }
    }
}

/// Resolves and checks the scene's `intruder` object (the field names of the errors are
/// `intruder.<field>`, or the flag that set it).
#[allow(clippy::too_many_arguments)]
fn resolve_intruder(
    i: &IntruderFile,
    flags: &BTreeMap<String, String>,
    mode: Mode,
    method: Method,
    eps: f64,
    beta: f64,
    q: f64,
    particles: u64,
    md: &Option<MdSpec>,
    sigma: f64,
) -> Result<IntruderScene, SceneError> {
    let o = |k: &str| origin(k, flags);
    let required = |k: &str, x: Option<f64>| {
        x.ok_or_else(|| {
            bad(
                &o(k),
                "(missing)",
                "required in an intruder (the mass and size ratios have no default)",
            )
        })
    };
    let mass_ratio = required("intruder.mass_ratio", i.mass_ratio)?;
    let size_ratio = required("intruder.size_ratio", i.size_ratio)?;
    let (q0, eps0, beta0) = (
        i.q.unwrap_or(q),
        i.eps.unwrap_or(eps),
        i.beta.unwrap_or(beta),
    );
    let gas = Material::new(eps, beta, q).expect("checked before");
    IntruderMaterial::new(&gas, mass_ratio, size_ratio, q0, eps0, beta0).map_err(|e| {
        bad(
            &o(e.field),
            e.value,
            &format!("allowed range {}", e.allowed),
        )
    })?;
    if beta == -1.0 && beta0 > -1.0 {
        return Err(bad(
            &o("intruder.beta"),
            beta0,
            "a rough intruder (beta > -1) needs a rough gas: a smooth gas (beta = -1) carries no spins for its contacts; give intruder.beta = -1 or a rough gas",
        ));
    }
    let im = IntruderMaterial::new(&gas, mass_ratio, size_ratio, q0, eps0, beta0)
        .expect("checked above");
    let theory_mode = match mode {
        Mode::Hcs => crate::theory::TheoryMode::Hcs,
        Mode::Thermostat => crate::theory::TheoryMode::Thermostat,
    };
    let noise_or_default = i.noise.unwrap_or_default();
    let temps = crate::theory::intruder::temperatures(
        theory_mode,
        eps,
        beta,
        q,
        &im,
        noise_or_default,
        None,
    )
    .ok()
    .filter(|t| t.t0_over_t.is_finite() && t.t0_over_t > 0.0);
    let (start_t0_over_t, start_r0_over_t, start_source) = match &temps {
        Some(t) => (
            t.t0_over_t,
            t.r0_over_t.filter(|x| x.is_finite() && *x >= 0.0),
            "the Maxwellian two-temperature theory's steady T0/T and R0/T".to_string(),
        ),
        None => (1.0, None, "the gas's T and R (no theory value)".to_string()),
    };
    let mut count_rule = None;
    let count = match (i.count, method) {
        (Some(c), _) => c,
        (None, Method::Dsmc) => {
            // as many intruder collisions as gas collisions: a fast (light, large, hot) intruder
            // collides nu01/nu times as often as a gas particle, so fewer of them cost the same
            let ratio = temps
                .as_ref()
                .map(|t| crate::theory::intruder::nu01_over_nu_at(&im, t.t0_over_t))
                .filter(|x| x.is_finite() && *x > 0.0)
                .unwrap_or(1.0);
            let c = ((particles as f64 / ratio.max(1.0)).ceil() as u64).max(particles.min(100));
            count_rule = Some(format!(
                "default: particles / max(1, nu01/nu) = {particles} / {:.4} (the Maxwellian collision frequency ratio), at least min(particles, 100): as many intruder collisions as gas collisions",
                ratio.max(1.0)
            ));
            c
        }
        (None, Method::Md) => (MD_DEFAULT_INTRUDERS as u64).min(particles / 2),
    };
    if count == 0 {
        return Err(bad(
            &o("intruder.count"),
            0,
            "at least one intruder (remove the intruder object for none)",
        ));
    }
    match method {
        Method::Dsmc if count > 2_000_000_000 => {
            return Err(bad(&o("intruder.count"), count, "allowed range [1, 2e9]"));
        }
        Method::Md => {
            // the intruders replace gas spheres; they must fit in the box beside the gas
            let box_len = md.as_ref().map_or(132.0, |m| m.box_len);
            let volume = std::f64::consts::PI / 6.0
                * sigma.powi(3)
                * ((particles - count.min(particles)) as f64 + count as f64 * size_ratio.powi(3));
            let phi = volume / box_len.powi(3);
            if count >= particles || phi >= 0.5 || size_ratio * sigma > 0.5 * box_len {
                return Err(bad(
                    &o("intruder.count"),
                    count,
                    &format!(
                        "the MD's intruders are among its {particles} spheres and must fit: fewer than the spheres, packing fraction below 0.5 (here {phi:.3}) and diameters below half the box"
                    ),
                ));
            }
        }
        Method::Dsmc => {}
    }
    let noise = match (mode, i.noise) {
        (Mode::Hcs, Some(n)) => {
            return Err(bad(
                &o("intruder.noise"),
                n.name(),
                "only with \"mode\": \"thermostat\" (the HCS has no noise)",
            ));
        }
        (Mode::Hcs, None) => None,
        (Mode::Thermostat, n) => Some(n.unwrap_or_default()),
    };
    Ok(IntruderScene {
        mass_ratio,
        size_ratio,
        q: q0,
        eps: eps0,
        beta: beta0,
        count: count as usize,
        noise,
        start_t0_over_t,
        start_r0_over_t,
        start_source,
        count_rule,
        start_unsettled: temps.as_ref().is_none_or(|t| t.near_critical),
        // D0 = (T0/m0) tau_v; in units of tau_c with D_E = (T/m) (3/2) tau_c:
        // tau_v / tau_c = (3/2) (D0/D_E) (m0/m) / (T0/T)
        velocity_time: temps.as_ref().and_then(|t| {
            let d0 = crate::theory::intruder::d0_over_de_sonine(
                theory_mode,
                eps,
                beta,
                q,
                &im,
                noise_or_default,
                None,
            )
            .ok()?;
            let tv = 1.5 * d0 * mass_ratio / t.t0_over_t;
            (tv.is_finite() && tv > 0.0 && !t.near_critical).then_some(tv)
        }),
    })
}
