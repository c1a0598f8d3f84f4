//! The `dsmc` command line: parse the flags, load the scene, run, write the result.
//! Exit status 0 on success, 2 on bad input (nothing written), 1 on a failure while running.

use crate::cli::whole_number;
use crate::scene::{
    DEFAULT_SCENE, Method, Mode, Scene, SceneError, SceneFile, ThermostatSpec, Transient,
};
use crate::{cli, run};
use clap::{Args, Parser, Subcommand, ValueEnum};
use std::collections::BTreeMap;
use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "dsmc",
    version,
    about = "DSMC of granular gases of inelastic rough spheres: the Boltzmann-equation answer with error bars, theory beside it, and an MD cross-check"
)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Print the theory block alone (closed forms, Sonine theory, Galerkin D/D_E) as JSON.
    Theory(TheoryArgs),
    /// Run every point of a scene's "sweep" (in parallel, resumable, shardable).
    Sweep(crate::sweep::SweepArgs),
    /// Join the summaries of sweep shards into one.
    Merge(crate::sweep::MergeArgs),
    /// Run a scene by DSMC and by event-driven MD and print them side by side.
    Compare(crate::compare::CompareArgs),
    /// Combine results of the same scene run with different seeds into one result.
    Pool(crate::pool::PoolArgs),
    /// Write the SVG figures of a result file or a sweep summary.
    Plot(crate::plot::PlotArgs),
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum ModeArg {
    Hcs,
    Thermostat,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum TracersArg {
    Gas,
    None,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum IntruderNoiseArg {
    EqualPower,
    SameKicks,
    None,
}

#[derive(Copy, Clone, Debug, ValueEnum)]
enum MethodArg {
    Dsmc,
    Md,
}

#[derive(Args, Debug)]
struct TheoryArgs {
    #[arg(long, value_enum, default_value = "hcs")]
    mode: ModeArg,
    #[arg(long, default_value_t = 0.9, allow_negative_numbers = true)]
    eps: f64,
    #[arg(long, default_value_t = 0.9, allow_negative_numbers = true)]
    beta: f64,
    #[arg(long, default_value_t = 0.4)]
    q: f64,
    /// Evaluate a G x G grid of eps in [0, 1] and beta in [-1, 1] instead of one point.
    #[arg(long, value_parser = whole_number::<usize>)]
    grid: Option<usize>,
}

#[derive(Args, Debug)]
struct RunArgs {
    /// hcs: homogeneous cooling state; thermostat: white-noise driven steady state.
    #[arg(long, value_enum)]
    mode: Option<ModeArg>,
    /// dsmc (default) or md (event-driven molecular dynamics of the same spheres).
    #[arg(long, value_enum)]
    method: Option<MethodArg>,
    /// Scene file (JSON); without it the embedded default scene runs.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Normal restitution, [-1, 1].
    #[arg(long, allow_negative_numbers = true)]
    eps: Option<f64>,
    /// Tangential restitution, [-1, 1] (-1 smooth, +1 perfectly rough).
    #[arg(long, allow_negative_numbers = true)]
    beta: Option<f64>,
    /// Reduced moment of inertia 4I/(m sigma^2), (0, 2/3].
    #[arg(long, allow_negative_numbers = true)]
    q: Option<f64>,
    /// Simulated particles per replica (tagged ones included).
    #[arg(long, allow_negative_numbers = true, value_parser = whole_number::<i64>)]
    particles: Option<i64>,
    /// Length of the measurement window, collisions per particle.
    #[arg(long, allow_negative_numbers = true)]
    collisions_per_particle: Option<f64>,
    /// Discarded transient: collisions per particle, or auto (until the state is reached).
    #[arg(long, allow_negative_numbers = true, value_parser = Transient::parse)]
    transient: Option<Transient>,
    /// Cap of the automatic transient, collisions per particle (default 2000).
    #[arg(long, allow_negative_numbers = true)]
    transient_cap: Option<f64>,
    /// Independent replicas (run in parallel).
    #[arg(long, allow_negative_numbers = true, value_parser = whole_number::<i64>)]
    replicas: Option<i64>,
    /// Random seed (recorded in the result).
    #[arg(long, value_parser = whole_number::<u64>)]
    seed: Option<u64>,
    /// Worker threads (default: all cores). Results do not depend on it.
    #[arg(long, allow_negative_numbers = true, value_parser = whole_number::<i64>)]
    threads: Option<i64>,
    /// DSMC step (block lifetime), collisions per particle per step.
    #[arg(long, allow_negative_numbers = true)]
    dtau: Option<f64>,
    /// Batch length for the error bars, collisions per particle.
    #[arg(long, allow_negative_numbers = true)]
    batch: Option<f64>,
    /// Particles per cache block of the DSMC.
    #[arg(long, allow_negative_numbers = true, value_parser = whole_number::<i64>)]
    block_size: Option<i64>,
    /// Tagged particles: gas (identical to the gas; measures D/D_E) or none (no tracking).
    #[arg(long, value_enum)]
    tracers: Option<TracersArg>,
    /// Intruder mass ratio m0/m (creates the scene's intruder if it has none).
    #[arg(long, allow_negative_numbers = true)]
    intruder_mass_ratio: Option<f64>,
    /// Intruder size ratio sigma0/sigma.
    #[arg(long, allow_negative_numbers = true)]
    intruder_size_ratio: Option<f64>,
    /// Intruder reduced inertia q0, (0, 2/3] (default: the gas's q).
    #[arg(long, allow_negative_numbers = true)]
    intruder_q: Option<f64>,
    /// Normal restitution of intruder–gas collisions (default: the gas's eps).
    #[arg(long, allow_negative_numbers = true)]
    intruder_eps: Option<f64>,
    /// Tangential restitution of intruder–gas collisions (default: the gas's beta).
    #[arg(long, allow_negative_numbers = true)]
    intruder_beta: Option<f64>,
    /// Number of intruders per replica (DSMC default: as many as gas particles; MD: 80).
    #[arg(long, allow_negative_numbers = true, value_parser = whole_number::<i64>)]
    intruders: Option<i64>,
    /// Thermostat noise on the intruders: equal_power (default), same_kicks or none.
    #[arg(long, value_enum)]
    intruder_noise: Option<IntruderNoiseArg>,
    /// Thermostat noise strength chi (scene units).
    #[arg(long, allow_negative_numbers = true)]
    chi: Option<f64>,
    /// Thermostat steady temperature to reach (chi from the energy balance).
    #[arg(long, allow_negative_numbers = true)]
    temperature: Option<f64>,
    /// Write the full state to FILE periodically and when stopped (DSMC).
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Seconds between checkpoints.
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    checkpoint_every_s: f64,
    /// Continue the run saved in FILE (the scene comes from it): same result as without the stop.
    #[arg(long, value_name = "FILE")]
    resume: Option<PathBuf>,
    /// Run until the relative standard error of the target observable is below X.
    #[arg(long, allow_negative_numbers = true)]
    target_stderr: Option<f64>,
    /// Observable of --target-stderr: D_over_DE (default), r, a20, a02, a11, bbar, zeta_star, T;
    /// with intruders also D0_over_D, T0_over_T, R0_over_R.
    #[arg(long, default_value = "D_over_DE")]
    target_observable: String,
    /// Stop after this many seconds with the best result so far. The bound counts from the start
    /// but cuts only the window (after its first batches, so that a result holds measurements)
    /// and an automatic transient (at half of it); a fixed --transient runs to its end.
    #[arg(long, allow_negative_numbers = true)]
    max_wall_s: Option<f64>,
    /// Result file (written atomically); standard output without it.
    #[arg(long)]
    out: Option<PathBuf>,
    /// No progress bar and no warnings on standard error.
    #[arg(long)]
    quiet: bool,
}

/// Parses the command line, runs what it asks and returns the exit status.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let argv: Vec<String> = std::env::args().collect();
    let code = match cli.cmd {
        Some(Cmd::Theory(t)) => theory(&t),
        Some(Cmd::Sweep(a)) => crate::sweep::sweep_command(&a),
        Some(Cmd::Merge(a)) => crate::sweep::merge_command(&a),
        Some(Cmd::Compare(a)) => crate::compare::compare_command(&a),
        Some(Cmd::Pool(a)) => crate::pool::pool_command(&a),
        Some(Cmd::Plot(a)) => crate::plot::plot_command(&a),
        None => run_main(&cli.run, &argv),
    };
    ExitCode::from(code)
}

fn theory(t: &TheoryArgs) -> u8 {
    let mode = match t.mode {
        ModeArg::Hcs => crate::theory::TheoryMode::Hcs,
        ModeArg::Thermostat => crate::theory::TheoryMode::Thermostat,
    };
    if let Some(g) = t.grid {
        if !(1..=1000).contains(&g) {
            eprintln!("dsmc: --grid = {g}: allowed range [1, 1000]");
            return 2;
        }
        let eps: Vec<f64> = (0..g)
            .map(|i| {
                if g == 1 {
                    0.9
                } else {
                    i as f64 / (g - 1) as f64
                }
            })
            .collect();
        let beta: Vec<f64> = (0..g)
            .map(|i| {
                if g == 1 {
                    0.9
                } else {
                    -1.0 + 2.0 * i as f64 / (g - 1) as f64
                }
            })
            .collect();
        let start = std::time::Instant::now();
        let points = crate::theory::grid(mode, &eps, &beta, t.q);
        let out = serde_json::json!({ "mode": mode.name(), "q": t.q, "points": points, "wall_s": start.elapsed().as_secs_f64() });
        return print_json(&out);
    }
    for (name, x, ok) in [
        ("--eps", t.eps, (-1.0..=1.0).contains(&t.eps)),
        ("--beta", t.beta, (-1.0..=1.0).contains(&t.beta)),
        ("--q", t.q, t.q > 0.0 && t.q <= 2.0 / 3.0 + 1e-12),
    ] {
        if !ok {
            eprintln!(
                "dsmc: flag {name} = {x}: outside the allowed range ({})",
                if name == "--q" { "(0, 2/3]" } else { "[-1, 1]" }
            );
            return 2;
        }
    }
    print_json(&crate::theory::block(mode, t.eps, t.beta, t.q, None))
}

/// Prints JSON to standard output; a closed pipe (`dsmc theory | head`) is not an error.
fn print_json(v: &serde_json::Value) -> u8 {
    use std::io::Write;
    let text = crate::json::to_string_pretty(v).unwrap_or_default();
    match writeln!(std::io::stdout().lock(), "{text}") {
        Ok(()) => 0,
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => 0,
        Err(e) => {
            eprintln!("dsmc: cannot write to standard output: {e}");
            1
        }
    }
}

/// Merges the flags into the scene file, remembering which field each flag set.
fn merge(a: &RunArgs, f: &mut SceneFile) -> Result<BTreeMap<String, String>, SceneError> {
    let mut flags = BTreeMap::new();
    let mut note = |field: &str, flag: &str| {
        flags.insert(field.to_string(), flag.to_string());
    };
    let count = |flag: &str, x: i64| -> Result<u64, SceneError> {
        u64::try_from(x).map_err(|_| SceneError {
            field: format!("flag {flag}"),
            value: x.to_string(),
            allowed: "a non-negative whole number".into(),
        })
    };
    if let Some(m) = a.mode {
        f.mode = Some(match m {
            ModeArg::Hcs => Mode::Hcs,
            ModeArg::Thermostat => Mode::Thermostat,
        });
        note("mode", "--mode");
    }
    if let Some(m) = a.method {
        f.method = Some(match m {
            MethodArg::Dsmc => Method::Dsmc,
            MethodArg::Md => Method::Md,
        });
        note("method", "--method");
    }
    macro_rules! set {
        ($field:ident, $flag:literal) => {
            if let Some(x) = a.$field {
                f.$field = Some(x);
                note(stringify!($field), $flag);
            }
        };
    }
    macro_rules! set_count {
        ($field:ident, $flag:literal) => {
            if let Some(x) = a.$field {
                f.$field = Some(count($flag, x)?);
                note(stringify!($field), $flag);
            }
        };
    }
    set!(eps, "--eps");
    set!(beta, "--beta");
    set!(q, "--q");
    set_count!(particles, "--particles");
    set!(collisions_per_particle, "--collisions-per-particle");
    set!(transient, "--transient");
    set!(transient_cap, "--transient-cap");
    set_count!(replicas, "--replicas");
    set!(seed, "--seed");
    set_count!(threads, "--threads");
    set!(dtau, "--dtau");
    set!(batch, "--batch");
    set_count!(block_size, "--block-size");
    if let Some(t) = a.tracers {
        f.tracers = Some(match t {
            TracersArg::Gas => crate::scene::Tracers::Gas,
            TracersArg::None => crate::scene::Tracers::None,
        });
        note("tracers", "--tracers");
    }
    {
        let any = a.intruder_mass_ratio.is_some()
            || a.intruder_size_ratio.is_some()
            || a.intruder_q.is_some()
            || a.intruder_eps.is_some()
            || a.intruder_beta.is_some()
            || a.intruders.is_some()
            || a.intruder_noise.is_some();
        if any {
            let i = f.intruder.get_or_insert_with(Default::default);
            macro_rules! set_intruder {
                ($arg:ident, $field:ident, $flag:literal) => {
                    if let Some(x) = a.$arg {
                        i.$field = Some(x);
                        note(concat!("intruder.", stringify!($field)), $flag);
                    }
                };
            }
            set_intruder!(intruder_mass_ratio, mass_ratio, "--intruder-mass-ratio");
            set_intruder!(intruder_size_ratio, size_ratio, "--intruder-size-ratio");
            set_intruder!(intruder_q, q, "--intruder-q");
            set_intruder!(intruder_eps, eps, "--intruder-eps");
            set_intruder!(intruder_beta, beta, "--intruder-beta");
            if let Some(n) = a.intruders {
                i.count = Some(count("--intruders", n)?);
                note("intruder.count", "--intruders");
            }
            if let Some(n) = a.intruder_noise {
                i.noise = Some(match n {
                    IntruderNoiseArg::EqualPower => crate::model::IntruderNoise::EqualPower,
                    IntruderNoiseArg::SameKicks => crate::model::IntruderNoise::SameKicks,
                    IntruderNoiseArg::None => crate::model::IntruderNoise::None,
                });
                note("intruder.noise", "--intruder-noise");
            }
        }
    }
    if a.chi.is_some() || a.temperature.is_some() {
        // a flag replaces the scene's choice of chi or temperature
        let t = ThermostatSpec {
            chi: a.chi,
            temperature: a.temperature,
        };
        if a.chi.is_some() {
            note("thermostat.chi", "--chi");
        }
        if a.temperature.is_some() {
            note("thermostat.temperature", "--temperature");
        }
        f.thermostat = Some(t);
    }
    Ok(flags)
}

/// Flags that would change the scene of a resumed run.
fn scene_flags(a: &RunArgs) -> Vec<&'static str> {
    let mut v = Vec::new();
    let mut f = |on: bool, name: &'static str| {
        if on {
            v.push(name);
        }
    };
    f(a.config.is_some(), "--config");
    f(a.mode.is_some(), "--mode");
    f(a.method.is_some(), "--method");
    f(a.eps.is_some(), "--eps");
    f(a.beta.is_some(), "--beta");
    f(a.q.is_some(), "--q");
    f(a.particles.is_some(), "--particles");
    f(
        a.collisions_per_particle.is_some(),
        "--collisions-per-particle",
    );
    f(a.transient.is_some(), "--transient");
    f(a.transient_cap.is_some(), "--transient-cap");
    f(a.replicas.is_some(), "--replicas");
    f(a.seed.is_some(), "--seed");
    f(a.dtau.is_some(), "--dtau");
    f(a.batch.is_some(), "--batch");
    f(a.block_size.is_some(), "--block-size");
    f(a.tracers.is_some(), "--tracers");
    f(a.intruder_mass_ratio.is_some(), "--intruder-mass-ratio");
    f(a.intruder_size_ratio.is_some(), "--intruder-size-ratio");
    f(a.intruder_q.is_some(), "--intruder-q");
    f(a.intruder_eps.is_some(), "--intruder-eps");
    f(a.intruder_beta.is_some(), "--intruder-beta");
    f(a.intruders.is_some(), "--intruders");
    f(a.intruder_noise.is_some(), "--intruder-noise");
    f(a.chi.is_some(), "--chi");
    f(a.temperature.is_some(), "--temperature");
    v
}

/// The run's options from the flags, checked.
fn options(a: &RunArgs) -> Result<run::RunOptions, String> {
    if !(a.checkpoint_every_s.is_finite() && a.checkpoint_every_s >= 0.0) {
        return Err(format!(
            "flag --checkpoint-every-s = {}: allowed range [0, inf)",
            a.checkpoint_every_s
        ));
    }
    let target = match a.target_stderr {
        None => None,
        Some(x) => {
            if !(x.is_finite() && x > 0.0 && x < 1.0) {
                return Err(format!(
                    "flag --target-stderr = {x}: a relative standard error in (0, 1)"
                ));
            }
            if !run::TARGET_OBSERVABLES.contains(&a.target_observable.as_str()) {
                return Err(format!(
                    "flag --target-observable = {}: one of {}",
                    a.target_observable,
                    run::TARGET_OBSERVABLES.join(", ")
                ));
            }
            Some(run::Target {
                observable: a.target_observable.clone(),
                rel_stderr: x,
                plan: None,
            })
        }
    };
    if let Some(w) = a.max_wall_s
        && !(w.is_finite() && w > 0.0)
    {
        return Err(format!("flag --max-wall-s = {w}: allowed range (0, inf)"));
    }
    Ok(run::RunOptions {
        checkpoint: a.checkpoint.clone(),
        checkpoint_every_s: a.checkpoint_every_s,
        target,
        max_wall_s: a.max_wall_s,
    })
}

fn run_main(a: &RunArgs, argv: &[String]) -> u8 {
    let quiet = a.quiet;
    let mut opts = match options(a) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("dsmc: bad input: {e}");
            return 2;
        }
    };
    let (file, resume) = match &a.resume {
        Some(path) => {
            let given = scene_flags(a);
            if !given.is_empty() {
                eprintln!(
                    "dsmc: bad input: flag {} with --resume: the scene comes from the checkpoint",
                    given.join(", ")
                );
                return 2;
            }
            match run::read_checkpoint(path) {
                Ok((f, reps)) => (f, Some(reps)),
                Err(e) => {
                    eprintln!("dsmc: bad input: flag --resume: {e}");
                    return 2;
                }
            }
        }
        None => {
            let text = match &a.config {
                Some(p) => match std::fs::read_to_string(p) {
                    Ok(t) => t,
                    Err(e) => {
                        eprintln!(
                            "dsmc: cannot read scene file {} (flag --config): {e}",
                            p.display()
                        );
                        return 2;
                    }
                },
                None => DEFAULT_SCENE.to_string(),
            };
            match SceneFile::parse(&text) {
                Ok(f) => (f, None),
                Err(e) => {
                    eprintln!("dsmc: bad input: {e}");
                    return 2;
                }
            }
        }
    };
    let mut file = file;
    let scene = merge(a, &mut file).and_then(|flags| Scene::resolve(&file, &flags));
    let mut scene = match scene {
        Ok(s) => s,
        Err(e) => {
            eprintln!("dsmc: bad input: {e}");
            return 2;
        }
    };
    if let Some(t) = opts.target.as_mut() {
        if let Some(why) = run::target_unavailable(&t.observable, &scene) {
            eprintln!(
                "dsmc: bad input: flag --target-observable = {}: {why}",
                t.observable
            );
            return 2;
        }
        let plan = scene.adjust_for_target(&t.observable, t.rel_stderr);
        for c in &plan.changes {
            scene
                .warnings
                .push(format!("settings adjusted for --target-stderr: {c}"));
        }
        if let Some(why) = &plan.reason {
            scene.warnings.push(format!(
                "--target-stderr: the systematic error is not certified below the target: {why}"
            ));
        }
        t.plan = Some(plan);
    }
    if let Some(reps) = &resume
        && (reps.len() != scene.replicas || {
            let eff = scene.effects();
            let cfg = crate::run::dsmc_config(&scene, None);
            reps.iter().any(|r| {
                !r.matches(scene.particles, eff.rotation, eff.tracers)
                    || !r.matches_intruders(&cfg)
                    || !r.matches_histograms(&cfg)
            })
        })
    {
        eprintln!(
            "dsmc: bad input: flag --resume: the checkpoint's replicas do not match its scene"
        );
        return 2;
    }
    let sink = match cli::OutputSink::open(a.out.as_deref()) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("dsmc: bad input: {e}");
            return 2;
        }
    };
    let ctl = crate::dsmc::Control::default();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, ctl.stop.clone()) {
            eprintln!("dsmc: warning: cannot watch signal {sig}: {e}");
        }
    }
    let show = !quiet && std::io::stderr().is_terminal();
    let outcome = cli::with_progress(show, cli::expected_collisions(&scene), &ctl, || {
        run::run_with(&scene, &file, &ctl, &opts, resume)
    });
    let outcome = match outcome {
        Ok(o) => o,
        Err(run::RunFailure::BadInput(e)) => {
            sink.discard();
            eprintln!("dsmc: bad input: {e}");
            return 2;
        }
        Err(run::RunFailure::Runtime(e)) => {
            sink.discard();
            eprintln!("dsmc: failed: {e}");
            return 1;
        }
    };
    let result = crate::report::result(&scene, &outcome, argv);
    if !quiet && let Some(w) = result["warnings"].as_array() {
        for w in w {
            eprintln!("dsmc: warning: {}", w.as_str().unwrap_or_default());
        }
    }
    if !quiet {
        eprintln!("dsmc: {}", crate::report::summary(&result));
    }
    let complete = result["complete"].as_bool().unwrap_or(false);
    if let Err(e) = sink.write(&result) {
        eprintln!("dsmc: failed to write the result: {e}");
        return 1;
    }
    if !complete {
        eprintln!("dsmc: the run stopped early: {}", result["incomplete"]);
        return 1;
    }
    0
}
