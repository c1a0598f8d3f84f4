//! From a resolved scene to the replica records: builds the propagator's configuration in
//! internal units, runs the replicas on the requested number of threads, and times the run.

use crate::dsmc::{run_replicas, Control, Drive, DsmcConfig};
use crate::md::{self, MdConfig};
use crate::observe::ReplicaRecord;
use crate::scene::{Effects, Method, Mode, Scene};
use crate::theory::{self, Coefficients};
use std::time::Instant;

/// How the white noise was set, in scene units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct NoiseSetting {
    pub chi: f64,
    /// The temperature asked for, if the scene gave one instead of `chi`.
    pub target_temperature: Option<f64>,
    /// How `chi` was obtained.
    #[serde(skip)]
    pub source: &'static str,
}

/// A finished (or stopped) run.
#[derive(Clone, Debug)]
pub struct Outcome {
    pub records: Vec<ReplicaRecord>,
    pub effects: Effects,
    pub noise: Option<NoiseSetting>,
    pub wall_s: f64,
    pub threads: usize,
    pub bytes_per_particle: f64,
    /// Run-level failure that stopped it (the records hold what was measured before).
    pub failure: Option<String>,
}

/// A run that cannot start or fails.
#[derive(Debug)]
pub enum RunFailure {
    /// Input that is legal for the parser but impossible for the physics (exit status 2).
    BadInput(String),
    /// Failure while running (exit status 1).
    Runtime(String),
}

impl std::fmt::Display for RunFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunFailure::BadInput(s) | RunFailure::Runtime(s) => f.write_str(s),
        }
    }
}

/// Internal units of the DSMC: `m = 1`, velocity `sqrt(T0/m)`, length `1/(n g2 pi sigma^2)`.
pub struct Units {
    pub velocity: f64,
    pub length: f64,
}

impl Units {
    pub fn of(scene: &Scene) -> Units {
        Units {
            velocity: (scene.temperature0 / scene.mass).sqrt(),
            length: 1.0 / (scene.density * scene.g2 * std::f64::consts::PI * scene.sigma * scene.sigma),
        }
    }
    /// `chi^2` in internal units (`[chi^2] = velocity^2 / time`, time = length / velocity).
    pub fn chi2_internal(&self, chi: f64) -> f64 {
        chi * chi * self.length / self.velocity.powi(3)
    }
}

/// The noise strength of a thermostat scene, in scene units.
pub fn noise_setting(scene: &Scene) -> Result<Option<NoiseSetting>, RunFailure> {
    let Some(t) = &scene.thermostat else { return Ok(None) };
    if let Some(chi) = t.chi {
        return Ok(Some(NoiseSetting { chi, target_temperature: None, source: "given" }));
    }
    let temp = t.temperature.unwrap_or(scene.temperature0);
    let mut c = Coefficients::default();
    if scene.beta > -1.0 {
        c.r = theory::closed::r_maxwell_thermostat(scene.beta, scene.q)
            .map_err(|e| RunFailure::BadInput(format!("thermostat.temperature: {e}")))?;
    }
    let zs = theory::closed::zeta_star(scene.eps, scene.beta, scene.q, &c)
        .map_err(|e| RunFailure::BadInput(format!("thermostat.temperature: {e}")))?;
    let chi = theory::closed::chi_for_temperature(temp, scene.mass, scene.sigma, scene.density, scene.g2, zs)
        .map_err(|e| {
            RunFailure::BadInput(format!(
                "thermostat.temperature = {temp}: {e}; give thermostat.chi instead (the gas does not cool, so no steady temperature can be targeted)"
            ))
        })?;
    Ok(Some(NoiseSetting {
        chi,
        target_temperature: Some(temp),
        source: "from the energy balance m chi^2 = zeta T, zeta* of eq:psi_tr in the Maxwell approximation (a20 = a11 = bbar = 0, r of the white-noise steady state)",
    }))
}

/// The DSMC configuration of a scene.
pub fn dsmc_config(scene: &Scene, noise: Option<&NoiseSetting>) -> DsmcConfig {
    let eff = scene.effects();
    let units = Units::of(scene);
    let drive = match (scene.mode, noise) {
        (Mode::Thermostat, Some(n)) => Drive::WhiteNoise { chi2: units.chi2_internal(n.chi) },
        _ => Drive::Cooling,
    };
    let steps = ((scene.transient + scene.collisions_per_particle) / scene.dtau).ceil().max(1.0);
    let series_every = if scene.series_points == 0 { usize::MAX } else { (steps as usize / scene.series_points).max(1) };
    DsmcConfig {
        material: scene.material(),
        particles: scene.particles,
        drive,
        spin: eff.rotation,
        track: eff.tracers,
        dtau: scene.dtau,
        block_size: scene.block_size,
        chunks: 16,
        transient: scene.transient,
        window: scene.collisions_per_particle,
        batch: scene.batch,
        r0: scene.r0,
        seed: scene.seed,
        series_every,
    }
}

/// The MD configuration of a scene.
pub fn md_config(scene: &Scene) -> MdConfig {
    let steps = ((scene.transient + scene.collisions_per_particle) / 0.2).ceil().max(1.0);
    MdConfig {
        material: scene.material(),
        particles: scene.particles,
        sigma: scene.sigma,
        mass: scene.mass,
        box_len: scene.md.as_ref().map(|m| m.box_len).unwrap_or(132.0),
        t0: scene.temperature0,
        r0: scene.r0,
        transient: scene.transient,
        window: scene.collisions_per_particle,
        batch: scene.batch,
        seed: scene.seed,
        series_every: (steps as usize / scene.series_points.max(1)).max(1),
        tc_time: None,
    }
}

fn in_pool<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<(T, usize), RunFailure> {
    let mut b = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        b = b.num_threads(t);
    }
    let pool = b.build().map_err(|e| RunFailure::Runtime(format!("cannot start the thread pool: {e}")))?;
    let n = pool.current_num_threads();
    Ok((pool.install(f), n))
}

/// Runs a scene: the replicas (DSMC) or independent runs (MD).
pub fn run(scene: &Scene, ctl: &Control) -> Result<Outcome, RunFailure> {
    let effects = scene.effects();
    let noise = noise_setting(scene)?;
    let start = Instant::now();
    let (result, threads, bytes) = match scene.method {
        Method::Dsmc => {
            let cfg = dsmc_config(scene, noise.as_ref());
            let bytes = crate::gas::Gas::new(1, cfg.spin, cfg.track).bytes() as f64
                * if scene.particles > cfg.block_size * 3 / 2 { 2.0 } else { 1.0 };
            let (r, t) = in_pool(scene.threads, || run_replicas(&cfg, scene.replicas, ctl))?;
            (Ok(r), t, bytes)
        }
        Method::Md => {
            let cfg = md_config(scene);
            cfg.validate().map_err(|e| RunFailure::BadInput(e.to_string()))?;
            let (r, t) = in_pool(scene.threads, || md::run_md_runs(&cfg, scene.replicas, ctl))?;
            (r.map_err(|e| e.to_string()), t, 0.0)
        }
    };
    let wall_s = start.elapsed().as_secs_f64();
    let (records, failure) = match result {
        Ok(r) => (r, None),
        Err(e) => (Vec::new(), Some(e)),
    };
    Ok(Outcome { records, effects, noise, wall_s, threads, bytes_per_particle: bytes, failure })
}
