//! Accuracy–cost study (issue 8): statistical error against work, systematic error of each knob against a long reference, and the cheapest settings for 1 %, 0.3 %, 0.1 % in D/D_E.

use clap::Parser;
use dsmc::dsmc::Control;
use dsmc::observe::estimate::{self, Estimate};
use dsmc::run::{self, RunOptions, Target};
use dsmc::scene::{Mode, Scene, SceneFile};
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::error::Error;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::time::Instant;

#[derive(Parser, Debug)]
#[command(
    about = "Accuracy-cost study: `cargo run --release --example accuracy_cost -- [--quick] [--out DIR] [--scale S]`"
)]
struct Args {
    /// Tiny runs (under a minute): checks the pipeline, not the numbers.
    #[arg(long)]
    quick: bool,
    /// Output directory (default validation/accuracy, or a temporary directory with --quick).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Multiplies every run length (the full study at 1 takes about 20 minutes on 2 cores).
    #[arg(long, default_value_t = 1.0)]
    scale: f64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<u64>,
}

/// Accuracy levels of the study: relative for D/D_E, r and T, absolute for a20 and a11.
const LEVELS_REL: [f64; 3] = [1e-2, 3e-3, 1e-3];
const LEVELS_ABS: [f64; 3] = [1e-3, 3e-4, 1e-4];

/// A measured quantity: its batch value in the records, and whether its error is relative.
#[derive(Clone, Copy)]
struct Obs {
    key: &'static str,
    label: &'static str,
    relative: bool,
}

const D: Obs = Obs {
    key: "D_over_DE",
    label: "D/D_E",
    relative: true,
};
const R: Obs = Obs {
    key: "r",
    label: "r",
    relative: true,
};
const A20: Obs = Obs {
    key: "a20",
    label: "a20",
    relative: false,
};
const A11: Obs = Obs {
    key: "a11",
    label: "a11",
    relative: false,
};
const T: Obs = Obs {
    key: "T",
    label: "T",
    relative: true,
};

impl Obs {
    fn levels(&self) -> [f64; 3] {
        if self.relative {
            LEVELS_REL
        } else {
            LEVELS_ABS
        }
    }
    /// An error or a difference in this quantity's units (relative to `scale` or absolute).
    fn scaled(&self, x: f64, scale: f64) -> f64 {
        if self.relative { x / scale.abs() } else { x }
    }
    fn fmt(&self, x: f64) -> String {
        if self.relative {
            format!("{:.3} %", 100.0 * x)
        } else {
            format!("{:.5}", x)
        }
    }
}

/// A state point of the study.
#[derive(Clone, Copy)]
struct Point {
    name: &'static str,
    label: &'static str,
    mode: Mode,
    eps: f64,
    beta: f64,
}

const PAPER: Point = Point {
    name: "paper",
    label: "paper point HCS eps=0.9 beta=0.9 q=0.4",
    mode: Mode::Hcs,
    eps: 0.9,
    beta: 0.9,
};
const HARD: Point = Point {
    name: "hard",
    label: "hard point HCS eps=0.3 beta=0.9 q=0.4",
    mode: Mode::Hcs,
    eps: 0.3,
    beta: 0.9,
};
const THERMO: Point = Point {
    name: "thermostat",
    label: "thermostat eps=0.9 beta=0.9 q=0.4",
    mode: Mode::Thermostat,
    eps: 0.9,
    beta: 0.9,
};

impl Point {
    fn observables(&self) -> Vec<Obs> {
        match self.mode {
            Mode::Hcs => vec![D, R, A20, A11],
            Mode::Thermostat => vec![D, R, A20, T],
        }
    }
}

/// The knobs of one run (everything else at the scene defaults).
#[derive(Clone, Debug)]
struct Settings {
    particles: usize,
    replicas: usize,
    window: f64,
    transient: f64,
    dtau: f64,
    block: usize,
    batch: f64,
}

impl Settings {
    /// The command line's defaults at a point.
    fn default_for(p: &Point) -> Settings {
        Settings {
            particles: 100_000,
            replicas: 2,
            window: 200.0,
            transient: 30.0,
            dtau: if p.mode == Mode::Thermostat {
                0.25
            } else {
                1.0
            },
            block: 4096,
            batch: 10.0,
        }
    }
    /// A window holding about `collisions` collisions (a collision moves two particles), at
    /// least six batches so that the error bar rests on ten or more batch values.
    fn budget(mut self, collisions: f64) -> Settings {
        let w = 2.0 * collisions / (self.particles * self.replicas) as f64;
        self.window = (w / self.batch).ceil().max(6.0) * self.batch;
        self
    }
    fn key(&self) -> String {
        format!(
            "N{}/K{}/dtau{}/G{}/t0{}/b{}",
            self.particles, self.replicas, self.dtau, self.block, self.transient, self.batch
        )
    }
}

/// Replicas for a systematic run of `n` particles: about `total` particles in all, so that
/// small gases still give a window of moderate length (and both cores work), 2 to 256.
fn replicas_for(n: usize, total: usize) -> usize {
    (total / n).clamp(2, 256)
}

/// A mean with its standard error.
#[derive(Clone, Copy, Debug)]
struct Meas {
    mean: f64,
    se: f64,
}

impl From<Estimate> for Meas {
    fn from(e: Estimate) -> Meas {
        Meas {
            mean: e.mean,
            se: e.stderr,
        }
    }
}

/// One finished run.
struct Run {
    s: Settings,
    seed: u64,
    collisions: u64,
    window_collisions: f64,
    wall_s: f64,
    est: BTreeMap<&'static str, Meas>,
    target: Option<run::TargetReport>,
}

impl Run {
    fn rate(&self) -> f64 {
        self.collisions as f64 / self.wall_s
    }
    fn get(&self, o: &Obs) -> Meas {
        self.est[o.key]
    }
    /// Standard error in the quantity's units.
    fn err(&self, o: &Obs) -> f64 {
        let m = self.get(o);
        o.scaled(m.se, m.mean)
    }
}

/// Runs, their seeds (one new seed per run, so that no two runs share random streams) and the log.
struct Study {
    threads: Option<u64>,
    next_seed: u64,
    runs: usize,
    collisions: u64,
    /// Finished runs by point and settings, reused when the same settings come up again.
    cache: BTreeMap<String, Rc<Run>>,
}

impl Study {
    fn scene(&self, p: &Point, s: &Settings, seed: u64) -> Scene {
        let f = SceneFile {
            mode: Some(p.mode),
            eps: Some(p.eps),
            beta: Some(p.beta),
            q: Some(0.4),
            particles: Some(s.particles as u64),
            collisions_per_particle: Some(s.window),
            transient: Some(s.transient),
            replicas: Some(s.replicas as u64),
            seed: Some(seed),
            threads: self.threads,
            dtau: Some(s.dtau),
            block_size: Some(s.block as u64),
            batch: Some(s.batch),
            ..SceneFile::default()
        };
        Scene::resolve(&f, &BTreeMap::new()).expect("the study's scenes are valid")
    }

    fn run(&mut self, p: &Point, s: &Settings, target: Option<f64>, label: &str) -> Run {
        let seed = self.next_seed;
        self.next_seed += 1;
        let scene = self.scene(p, s, seed);
        let opts = RunOptions {
            target: target.map(|x| Target {
                observable: D.key.into(),
                rel_stderr: x,
                plan: None,
            }),
            // a bound that no recommended run should meet, so that a hung one still ends
            max_wall_s: target.map(|_| 600.0),
            ..RunOptions::default()
        };
        let out = run::run_with(
            &scene,
            &SceneFile::default(),
            &Control::default(),
            &opts,
            None,
        )
        .expect("the study's runs start");
        assert!(
            out.records.iter().all(|r| r.incomplete.is_none()),
            "{label}: run incomplete"
        );
        let collisions: u64 = out.records.iter().map(|r| r.counters.collisions).sum();
        let window_collisions: f64 = out
            .records
            .iter()
            .map(|r| r.counters.window_collisions_pp * s.particles as f64 / 2.0)
            .sum();
        let mut est = BTreeMap::new();
        for o in p.observables() {
            if let Some(e) = estimate::estimate(&out.records, |b| run::batch_value(o.key, b)) {
                est.insert(o.key, Meas::from(e));
            }
        }
        self.runs += 1;
        self.collisions += collisions;
        let r = Run {
            s: s.clone(),
            seed,
            collisions,
            window_collisions,
            wall_s: out.wall_s,
            est,
            target: out.target,
        };
        eprintln!(
            "accuracy_cost: [{}] {} {label} {}: {:.3e} collisions, {:.2} s, {:.2e} collisions/s, D/D_E = {:.5} +- {:.5}",
            self.runs,
            p.name,
            s.key(),
            r.collisions as f64,
            r.wall_s,
            r.rate(),
            r.get(&D).mean,
            r.get(&D).se
        );
        r
    }

    /// A run of these settings, reusing an earlier one with at least this window.
    fn cached(&mut self, p: &Point, s: Settings, label: &str) -> Rc<Run> {
        let key = format!("{}:{}", p.name, s.key());
        if let Some(r) = self.cache.get(&key).filter(|r| r.s.window >= s.window) {
            return r.clone();
        }
        let r = Rc::new(self.run(p, &s, None, label));
        self.cache.insert(key, r.clone());
        r
    }
}

/// Run lengths (collisions in the window) and sizes of each part of the study.
#[derive(Clone, Copy)]
struct Budget {
    /// Particles of the reference gas; particles of all replicas of a systematic run.
    big: usize,
    all_replicas: usize,
    /// Statistical study: base gas, window, seeds per setting.
    stat_particles: usize,
    stat_window: f64,
    seeds: usize,
    /// Systematic study: reference and knob runs, per point.
    reference: f64,
    knob: f64,
    /// Transient study: many replicas of a small gas.
    transient_replicas: usize,
    transient_particles: usize,
    /// Timing: collisions per timed run, rounds.
    timing: f64,
    timing_rounds: usize,
    /// Repeats of each recommended run.
    repeats: usize,
}

impl Budget {
    fn new(quick: bool, scale: f64) -> Budget {
        if quick {
            // a smaller reference gas keeps the minimum window (six batches) cheap
            return Budget {
                big: 20_000,
                all_replicas: 20_000,
                stat_particles: 2000,
                stat_window: 40.0,
                seeds: 2,
                reference: 2e6 * scale,
                knob: 1e6 * scale,
                transient_replicas: 4,
                transient_particles: 2000,
                timing: 2e5 * scale,
                timing_rounds: 2,
                repeats: 1,
            };
        }
        Budget {
            big: 100_000,
            all_replicas: 200_000,
            stat_particles: 10_000,
            stat_window: 100.0 * scale,
            seeds: 4,
            reference: 2.4e8 * scale,
            knob: 8e7 * scale,
            transient_replicas: (64.0 * scale).round().max(4.0) as usize,
            transient_particles: 10_000,
            timing: 2e6 * scale,
            timing_rounds: 3,
            repeats: 3,
        }
    }
    /// The hard point and the thermostat get half the paper point's budget.
    fn halved(&self) -> Budget {
        Budget {
            reference: self.reference / 2.0,
            knob: self.knob / 2.0,
            transient_replicas: (self.transient_replicas / 2).max(4),
            seeds: self.seeds.min(3),
            ..*self
        }
    }
}

// ---------------------------------------------------------------- statistics

/// One setting of the statistical study, run with several seeds.
struct StatRow {
    knob: &'static str,
    value: f64,
    runs: Vec<Run>,
}

impl StatRow {
    /// Root-mean-square reported error over the seeds.
    fn err(&self, o: &Obs) -> f64 {
        (self.runs.iter().map(|r| r.err(o).powi(2)).sum::<f64>() / self.runs.len() as f64).sqrt()
    }
    fn work(&self) -> f64 {
        median(self.runs.iter().map(|r| r.window_collisions).collect())
    }
    fn wall(&self) -> f64 {
        median(self.runs.iter().map(|r| r.wall_s).collect())
    }
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n == 0 {
        f64::NAN
    } else if n % 2 == 1 {
        xs[n / 2]
    } else {
        0.5 * (xs[n / 2 - 1] + xs[n / 2])
    }
}

/// Least-squares slope of `ln y` against `ln x`, with its standard error.
fn loglog_slope(pts: &[(f64, f64)]) -> (f64, f64) {
    let pts: Vec<(f64, f64)> = pts
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0)
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    let n = pts.len() as f64;
    if n < 3.0 {
        return (f64::NAN, f64::NAN);
    }
    let (mx, my) = (
        pts.iter().map(|p| p.0).sum::<f64>() / n,
        pts.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = sxy / sxx;
    let res: f64 = pts
        .iter()
        .map(|p| (p.1 - my - slope * (p.0 - mx)).powi(2))
        .sum();
    (slope, (res / (n - 2.0) / sxx).sqrt())
}

fn stat_study(st: &mut Study, p: &Point, b: &Budget) -> Vec<StatRow> {
    let base = Settings {
        particles: b.stat_particles,
        replicas: 2,
        window: b.stat_window,
        ..Settings::default_for(p)
    };
    let n0 = b.stat_particles as f64;
    let w0 = b.stat_window;
    // each knob spans a factor 16 in work around the same base setting
    let knobs: [(&'static str, Vec<f64>); 3] = [
        (
            "particles",
            [0.1, 0.3, 1.0, 3.0, 10.0]
                .iter()
                .map(|f| (f * n0).round())
                .collect(),
        ),
        (
            "window",
            [0.5, 1.0, 2.0, 4.0, 8.0].iter().map(|f| f * w0).collect(),
        ),
        ("replicas", vec![1.0, 2.0, 4.0, 8.0, 16.0]),
    ];
    let mut rows = Vec::new();
    for (knob, values) in knobs {
        for v in values {
            let mut s = base.clone();
            match knob {
                "particles" => s.particles = v as usize,
                "window" => s.window = (v / s.batch).round().max(3.0) * s.batch,
                _ => s.replicas = v as usize,
            }
            let runs = (0..b.seeds)
                .map(|k| st.run(p, &s, None, &format!("stat {knob}={v} seed#{k}")))
                .collect();
            rows.push(StatRow {
                knob,
                value: v,
                runs,
            });
        }
    }
    rows
}

/// Scatter of the seeds' means against their reported errors, pooled over all settings:
/// about 1 when the batch-mean error bars are honest.
fn scatter_ratio(rows: &[StatRow], o: &Obs) -> Option<(f64, usize)> {
    let (mut chi2, mut dof) = (0.0, 0usize);
    for row in rows.iter().filter(|r| r.runs.len() > 1) {
        let m: Vec<Meas> = row.runs.iter().map(|r| r.get(o)).collect();
        let w: f64 = m.iter().map(|x| 1.0 / x.se.powi(2)).sum();
        let mean = m.iter().map(|x| x.mean / x.se.powi(2)).sum::<f64>() / w;
        chi2 += m
            .iter()
            .map(|x| ((x.mean - mean) / x.se).powi(2))
            .sum::<f64>();
        dof += m.len() - 1;
    }
    (dof > 0).then(|| ((chi2 / dof as f64).sqrt(), dof))
}

/// `err * sqrt(window collisions)`: the error of a run of one collision, so that
/// `(c / A)^2` collisions give the error `A` (geometric mean over the study's runs).
fn prefactor(rows: &[StatRow], o: &Obs) -> f64 {
    let logs: Vec<f64> = rows
        .iter()
        .flat_map(|r| r.runs.iter())
        .map(|r| (r.err(o) * r.window_collisions.sqrt()).ln())
        .collect();
    (logs.iter().sum::<f64>() / logs.len() as f64).exp()
}

// ---------------------------------------------------------------- systematics

/// One value of a knob against its reference.
struct SysRow {
    knob: &'static str,
    value: f64,
    /// Per observable: difference (in the quantity's units) and its standard error.
    diff: Vec<(f64, f64)>,
    collisions: f64,
    rate: f64,
    /// Relative standard error of D/D_E of this run alone (for the plot).
    d_err: f64,
}

impl SysRow {
    fn bound(&self, i: usize) -> f64 {
        self.diff[i].0.abs() + 2.0 * self.diff[i].1
    }
}

/// A knob: its values from the reference outwards (cheaper or coarser), compared with the first.
struct SysKnob {
    point: &'static str,
    knob: &'static str,
    what: String,
    obs: Vec<Obs>,
    /// The reference's measured values.
    reference: Vec<Meas>,
    rows: Vec<SysRow>,
}

impl SysKnob {
    /// The farthest value from the reference up to which every bound stays below `level`.
    fn limit(&self, i: usize, level: f64) -> f64 {
        let mut last = self.rows[0].value;
        for r in &self.rows[1..] {
            if r.bound(i) > level {
                break;
            }
            last = r.value;
        }
        last
    }
    /// The first value whose bias is resolved (more than 3 standard errors).
    fn detected(&self, i: usize) -> Option<f64> {
        self.rows[1..]
            .iter()
            .find(|r| r.diff[i].0.abs() > 3.0 * r.diff[i].1)
            .map(|r| r.value)
    }
}

fn diffs(obs: &[Obs], m: &[Meas], reference: &[Meas]) -> Vec<(f64, f64)> {
    obs.iter()
        .zip(m.iter().zip(reference))
        .map(|(o, (a, r))| {
            (
                o.scaled(a.mean - r.mean, r.mean),
                o.scaled((a.se.powi(2) + r.se.powi(2)).sqrt(), r.mean),
            )
        })
        .collect()
}

/// A knob measured by separate runs, each against the reference run (the first value);
/// `settings(value, is_reference)` gives each run's settings, window included.
fn knob_by_runs(
    st: &mut Study,
    p: &Point,
    knob: &'static str,
    what: String,
    values: &[f64],
    settings: impl Fn(f64, bool) -> Settings,
) -> SysKnob {
    let obs = p.observables();
    let runs: Vec<Rc<Run>> = values
        .iter()
        .enumerate()
        .map(|(i, &v)| st.cached(p, settings(v, i == 0), &format!("{knob}={v}")))
        .collect();
    let measures = |r: &Run| obs.iter().map(|o| r.get(o)).collect::<Vec<Meas>>();
    let reference = measures(&runs[0]);
    let rows = values
        .iter()
        .zip(&runs)
        .enumerate()
        .map(|(i, (&value, r))| SysRow {
            knob,
            value,
            // the reference against itself: no difference and no error
            diff: if i == 0 {
                vec![(0.0, 0.0); obs.len()]
            } else {
                diffs(&obs, &measures(r), &reference)
            },
            collisions: r.collisions as f64,
            rate: r.rate(),
            d_err: r.err(&D),
        })
        .collect();
    SysKnob {
        point: p.name,
        knob,
        what,
        obs,
        reference,
        rows,
    }
}

fn systematics(st: &mut Study, p: &Point, b: &Budget) -> Vec<SysKnob> {
    let def = Settings {
        particles: b.big,
        ..Settings::default_for(p)
    };
    // the reference of each knob runs longer than its other values
    let sized = |s: Settings, is_ref: bool| s.budget(if is_ref { b.reference } else { b.knob });
    let mut knobs = Vec::new();
    if p.mode == Mode::Thermostat {
        // the noise splitting step: known O(dtau^2) error, reference at dtau = 1/8
        knobs.push(knob_by_runs(
            st,
            p,
            "dtau",
            format!(
                "N = {}, 2 replicas, blocks of 4096; reference dtau = 0.125",
                b.big
            ),
            &[0.125, 0.25, 0.5, 1.0, 2.0],
            |v, r| {
                sized(
                    Settings {
                        dtau: v,
                        ..def.clone()
                    },
                    r,
                )
            },
        ));
        return knobs;
    }
    let hcs = Settings {
        dtau: 1.0,
        ..def.clone()
    };
    knobs.push(knob_by_runs(
        st,
        p,
        "particles",
        format!("dtau 1, blocks of 4096 (one block for N <= 6000), replicas {}/N (2..256); reference N = {}", b.all_replicas, b.big),
        &[b.big as f64, 10_000.0, 3000.0, 1000.0, 300.0, 100.0],
        |v, r| sized(Settings { particles: v as usize, replicas: replicas_for(v as usize, b.all_replicas), ..hcs.clone() }, r),
    ));
    knobs.push(knob_by_runs(
        st,
        p,
        "dtau",
        format!("N = {}, 2 replicas, blocks of 4096; reference dtau = 0.25; a batch holds round(10/dtau) steps", b.big),
        &[0.25, 0.5, 1.0, 2.0, 4.0],
        |v, r| sized(Settings { dtau: v, ..hcs.clone() }, r),
    ));
    // one block of the whole gas is the exact Kac process; the gas is kept small enough for
    // that block to stay in cache, and N cancels in the difference
    let n_block = 16_384;
    knobs.push(knob_by_runs(
        st,
        p,
        "block",
        format!(
            "N = {n_block}, {} replicas, dtau 1; reference one block of the whole gas",
            replicas_for(n_block, b.all_replicas)
        ),
        &[n_block as f64, 4096.0, 1024.0, 256.0],
        |v, r| {
            sized(
                Settings {
                    particles: n_block,
                    replicas: replicas_for(n_block, b.all_replicas),
                    block: v as usize,
                    ..hcs.clone()
                },
                r,
            )
        },
    ));
    // D/D_E of a batch corrects its segment's mean-square displacement by the correlation with
    // the previous segment only, so velocity correlations longer than a batch are lost
    let n_batch = 20_000;
    knobs.push(knob_by_runs(
        st,
        p,
        "batch",
        format!(
            "N = {n_batch}, {} replicas, dtau 1; reference batches of 40 collisions per particle",
            replicas_for(n_batch, b.all_replicas)
        ),
        &[40.0, 20.0, 10.0, 5.0, 2.0],
        |v, r| {
            sized(
                Settings {
                    particles: n_batch,
                    replicas: replicas_for(n_batch, b.all_replicas),
                    batch: v,
                    ..hcs.clone()
                },
                r,
            )
        },
    ));
    // a short window after each transient shows the transient's bias least diluted; many
    // replicas of a small gas make it precise
    let (n_t, k_t, w_t) = (b.transient_particles, b.transient_replicas, 30.0);
    knobs.push(knob_by_runs(
        st,
        p,
        "transient",
        format!("window of {w_t} collisions per particle (D/D_E from its last 20) after the transient, {k_t} replicas of {n_t} particles, dtau 1; reference transient 100; the bias of a window W is about {w_t}/W of this"),
        &[100.0, 30.0, 10.0, 5.0, 2.0, 0.0],
        |v, _| Settings { particles: n_t, replicas: k_t, window: w_t, transient: v, ..hcs.clone() },
    ));
    knobs
}

/// Weighted fit of the difference against `dtau^2` through the origin of the reference
/// (`dtau_ref^2` subtracted): the slope `b` of an O(dtau^2) error, its error and chi^2/dof.
fn dtau2_fit(k: &SysKnob, i: usize) -> (f64, f64, f64) {
    let x0 = k.rows[0].value.powi(2);
    let pts: Vec<(f64, f64, f64)> = k.rows[1..]
        .iter()
        .map(|r| (r.value.powi(2) - x0, r.diff[i].0, r.diff[i].1))
        .collect();
    let sww: f64 = pts.iter().map(|(x, _, s)| x * x / (s * s)).sum();
    let b = pts.iter().map(|(x, y, s)| x * y / (s * s)).sum::<f64>() / sww;
    let chi2: f64 = pts.iter().map(|(x, y, s)| ((y - b * x) / s).powi(2)).sum();
    (b, (1.0 / sww).sqrt(), chi2 / (pts.len() as f64 - 1.0))
}

// ---------------------------------------------------------------- timing

/// Collisions per second of each knob value, timed in interleaved rounds so that a change of
/// the machine's load hits every setting alike; the best round is the rate of the code, the
/// median what a user sees.
struct Timing {
    label: String,
    best: f64,
    median: f64,
}

fn timing(st: &mut Study, p: &Point, b: &Budget) -> BTreeMap<String, Timing> {
    let def = Settings {
        particles: b.big,
        ..Settings::default_for(p)
    };
    let mut settings: Vec<(String, Settings)> = Vec::new();
    for n in [b.big, 10_000, 3000, 1000, 300, 100] {
        settings.push((
            format!("particles={n}"),
            Settings {
                particles: n,
                ..def.clone()
            },
        ));
    }
    for d in [0.25, 0.5, 2.0, 4.0] {
        settings.push((
            format!("dtau={d}"),
            Settings {
                dtau: d,
                ..def.clone()
            },
        ));
    }
    for g in [16_384, 4096, 1024, 256] {
        settings.push((
            format!("block={g}"),
            Settings {
                particles: 16_384,
                replicas: 2,
                block: g,
                ..def.clone()
            },
        ));
    }
    let mut rates: Vec<Vec<f64>> = vec![Vec::new(); settings.len()];
    for round in 0..b.timing_rounds {
        for (i, (label, s)) in settings.iter().enumerate() {
            // short transient and batches: timing only
            let s = Settings {
                transient: 2.0,
                batch: s.dtau.max(1.0),
                ..s.clone()
            }
            .budget(b.timing);
            rates[i].push(
                st.run(p, &s, None, &format!("timing {label} round {round}"))
                    .rate(),
            );
        }
    }
    settings
        .into_iter()
        .zip(rates)
        .map(|((label, _), r)| {
            let best = r.iter().copied().fold(0.0, f64::max);
            (
                label.clone(),
                Timing {
                    label,
                    best,
                    median: median(r),
                },
            )
        })
        .collect()
}

// ---------------------------------------------------------------- recommendation

struct Recommendation {
    point: &'static str,
    level: f64,
    kind: &'static str,
    s: Settings,
    predicted_collisions: f64,
    runs: Vec<Run>,
    /// Deviation of each run's D/D_E from the reference, in combined standard errors.
    dev_sigma: Vec<f64>,
    /// Systematic bound of D/D_E at these settings and the runs' median window.
    bound: f64,
}

/// The timed rate of a knob value (the default setting is timed as `particles=N`).
fn rate_of(times: &BTreeMap<String, Timing>, knob: &str, v: f64, big: usize) -> f64 {
    let label = if knob == "dtau" && v == 1.0 {
        format!("particles={big}")
    } else {
        format!("{knob}={v}")
    };
    times.get(&label).map_or(0.0, |t| t.best)
}

/// Window (collisions per particle) after the transient in the transient study: the bias of
/// a longer window W is about `TRANSIENT_WINDOW / W` of the measured one.
const TRANSIENT_WINDOW: f64 = 30.0;

fn knob_of<'a>(knobs: &'a [SysKnob], p: &Point, name: &str) -> &'a SysKnob {
    knobs
        .iter()
        .find(|k| k.point == p.name && k.knob == name)
        .expect("knob measured")
}

/// Systematic bound of D/D_E for settings with a window of `window` collisions per particle:
/// the root sum of squares of each knob's bound at its value (0 at a reference), the
/// transient's diluted by the window. NaN if a value was not studied.
fn systematic_bound(knobs: &[SysKnob], p: &Point, s: &Settings, window: f64) -> f64 {
    let values = [
        ("particles", s.particles as f64, 1.0),
        ("dtau", s.dtau, 1.0),
        ("block", s.block as f64, 1.0),
        ("batch", s.batch, 1.0),
        (
            "transient",
            s.transient,
            (TRANSIENT_WINDOW / window).min(1.0),
        ),
    ];
    values
        .iter()
        .map(|(name, v, f)| {
            let k = knob_of(knobs, p, name);
            // a block larger than the gas is one block, like the reference
            let v = if *name == "block" && *v >= s.particles as f64 {
                k.rows[0].value
            } else {
                *v
            };
            k.rows
                .iter()
                .find(|r| r.value == v)
                .map_or(f64::NAN, |r| (r.bound(0) * f).powi(2))
        })
        .sum::<f64>()
        .sqrt()
}

/// The settings that reach `level` in D/D_E fastest: every combination of the studied knob
/// values whose total systematic bound (`systematic_bound`, the transient's diluted by the
/// window) stays below the level, the one with the least predicted wall time. Collisions:
/// those the statistics need (the study's error prefactor, scaled by the batch's measured
/// efficiency), at least the minimum window, plus the transient; rate: the timed rate of the
/// gas size times the timed speed-up of dtau and block size. Batches shorter than 10 are left
/// out: their batch values are correlated and their error bars too small (pitfall 7). Returns
/// the settings and the predicted collisions.
fn recommend(
    p: &Point,
    level: f64,
    knobs: &[SysKnob],
    c_d: f64,
    times: &BTreeMap<String, Timing>,
    b: &Budget,
) -> (Settings, f64) {
    let values = |name: &str| {
        knob_of(knobs, p, name)
            .rows
            .iter()
            .map(|r| r.value)
            .collect::<Vec<f64>>()
    };
    let speedup = |name: &str, v: f64, default: f64| {
        rate_of(times, name, v, b.big) / rate_of(times, name, default, b.big)
    };
    // error of D/D_E per collision relative to batches of 10 (longer batches give fewer,
    // equally noisy batch values); all batch runs had the same budget
    let batch_knob = knob_of(knobs, p, "batch");
    let per_collision = |v: f64| {
        batch_knob
            .rows
            .iter()
            .find(|r| r.value == v)
            .map_or(f64::NAN, |r| r.d_err * r.collisions.sqrt())
    };
    let k: f64 = 2.0;
    let mut best: Option<(f64, Settings, f64)> = None;
    for n in values("particles") {
        for batch in values("batch").into_iter().filter(|&x| x >= 10.0) {
            let stat = (c_d * per_collision(batch) / per_collision(10.0) / level).powi(2);
            // the target check needs ten batch values of D/D_E (the first batch has none)
            let window = (2.0 * stat / (n * k)).max(batch * ((10.0 / k) + 1.0).ceil());
            for transient in values("transient") {
                for dtau in values("dtau") {
                    for block in values("block") {
                        let s = Settings {
                            particles: n as usize,
                            replicas: k as usize,
                            window: batch * 6.0,
                            transient,
                            dtau,
                            block: block as usize,
                            batch,
                        };
                        let bound = systematic_bound(knobs, p, &s, window);
                        // a NaN bound (a value not studied) does not pass either
                        if bound.is_nan() || bound > level {
                            continue;
                        }
                        // one block holds the whole gas whatever the block size asked for
                        let block_speedup = if block >= n {
                            1.0
                        } else {
                            speedup("block", block, 4096.0)
                        };
                        let rate = rate_of(times, "particles", n, b.big)
                            * speedup("dtau", dtau, 1.0)
                            * block_speedup;
                        let collisions = n * k * (window + transient) / 2.0;
                        if best.as_ref().is_none_or(|(w, _, _)| collisions / rate < *w) {
                            best = Some((collisions / rate, s, collisions));
                        }
                    }
                }
            }
        }
    }
    let (_, s, collisions) = best.expect("the references have no systematic bound");
    (s, collisions)
}

/// The settings the command line uses for `--target-stderr level` on the default scene
/// (`Scene::adjust_for_target`, which reads the study's previous `systematic.csv`).
fn cli_target_settings(st: &Study, p: &Point, level: f64) -> Settings {
    let mut scene = st.scene(p, &Settings::default_for(p), 1);
    scene.adjust_for_target(D.key, level);
    Settings {
        particles: scene.particles,
        replicas: scene.replicas,
        window: scene.collisions_per_particle,
        transient: scene.transient,
        dtau: scene.dtau,
        block: scene.block_size,
        batch: scene.batch,
    }
}

/// Settings to run in target mode: what they are for and what was predicted.
struct Candidate {
    level: f64,
    kind: &'static str,
    s: Settings,
    predicted_collisions: f64,
}

fn run_recommendation(
    st: &mut Study,
    p: &Point,
    c: Candidate,
    knobs: &[SysKnob],
    repeats: usize,
) -> Recommendation {
    let Candidate {
        level,
        kind,
        s,
        predicted_collisions,
    } = c;
    // the long run at the command line's settings
    let reference = knob_of(knobs, p, "particles").reference[0];
    let runs: Vec<Run> = (0..repeats)
        .map(|k| st.run(p, &s, Some(level), &format!("{kind} target {level} #{k}")))
        .collect();
    let dev_sigma = runs
        .iter()
        .map(|r| {
            let m = r.get(&D);
            (m.mean - reference.mean).abs() / (m.se.powi(2) + reference.se.powi(2)).sqrt()
        })
        .collect();
    let window = 2.0 * median(runs.iter().map(|r| r.window_collisions).collect())
        / (s.particles * s.replicas) as f64;
    let bound = systematic_bound(knobs, p, &s, window);
    Recommendation {
        point: p.name,
        level,
        kind,
        s,
        predicted_collisions,
        runs,
        dev_sigma,
        bound,
    }
}

// ---------------------------------------------------------------- output

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    format!("{cpu}, {cores} cores available")
}

fn load() -> String {
    std::fs::read_to_string("/proc/loadavg").map_or_else(
        |_| "unknown".into(),
        |t| t.split_whitespace().take(3).collect::<Vec<_>>().join(" "),
    )
}

fn date() -> String {
    std::process::Command::new("date")
        .args(["-u", "+%Y-%m-%d %H:%M UTC"])
        .output()
        .ok()
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown date".into())
}

fn sci(x: f64) -> String {
    format!("{x:.2e}")
}

fn stat_csv(all: &[(Point, Vec<StatRow>)]) -> String {
    let mut s = String::from(
        "point,knob,value,seed,particles,replicas,window,transient,collisions,window_collisions,wall_s,collisions_per_s",
    );
    for o in [D, R, A20, A11] {
        write!(s, ",{0}_mean,{0}_stderr", o.key).unwrap();
    }
    s.push('\n');
    for (p, rows) in all {
        for row in rows {
            for r in &row.runs {
                write!(
                    s,
                    "{},{},{},{},{},{},{},{},{},{:.0},{:.4},{:.4e}",
                    p.name,
                    row.knob,
                    row.value,
                    r.seed,
                    r.s.particles,
                    r.s.replicas,
                    r.s.window,
                    r.s.transient,
                    r.collisions,
                    r.window_collisions,
                    r.wall_s,
                    r.rate()
                )
                .unwrap();
                for o in [D, R, A20, A11] {
                    let m = r.get(&o);
                    write!(s, ",{:.8},{:.3e}", m.mean, m.se).unwrap();
                }
                s.push('\n');
            }
        }
    }
    s
}

fn sys_csv(knobs: &[SysKnob]) -> String {
    let mut s = String::from(
        "point,knob,value,observable,reference_mean,reference_stderr,difference,difference_stderr,bound,relative,collisions,collisions_per_s\n",
    );
    for k in knobs {
        for r in &k.rows {
            for (i, o) in k.obs.iter().enumerate() {
                writeln!(
                    s,
                    "{},{},{},{},{:.8},{:.3e},{:.4e},{:.3e},{:.3e},{},{:.4e},{:.4e}",
                    k.point,
                    r.knob,
                    r.value,
                    o.key,
                    k.reference[i].mean,
                    k.reference[i].se,
                    r.diff[i].0,
                    r.diff[i].1,
                    r.bound(i),
                    o.relative,
                    r.collisions,
                    r.rate
                )
                .unwrap();
            }
        }
    }
    s
}

fn rec_csv(recs: &[Recommendation]) -> String {
    let mut s = String::from(
        "point,target,kind,particles,replicas,transient,dtau,block,batch,predicted_collisions,systematic_bound,seed,collisions,wall_s,collisions_per_s,reached,reached_rel_stderr,D_mean,D_stderr,deviation_sigma\n",
    );
    for r in recs {
        for (run, dev) in r.runs.iter().zip(&r.dev_sigma) {
            let t = run.target.as_ref().expect("target run");
            writeln!(
                s,
                "{},{},{},{},{},{},{},{},{},{:.4e},{:.3e},{},{},{:.4},{:.4e},{},{:.4e},{:.6},{:.3e},{:.2}",
                r.point, r.level, r.kind, r.s.particles, r.s.replicas, r.s.transient, r.s.dtau, r.s.block, r.s.batch, r.predicted_collisions, r.bound, run.seed,
                run.collisions, run.wall_s, run.rate(), t.reached, t.reached_rel_stderr.unwrap_or(f64::NAN), run.get(&D).mean, run.get(&D).se, dev
            )
            .unwrap();
        }
    }
    s
}

fn timing_csv(times: &BTreeMap<String, Timing>) -> String {
    let mut s = String::from("setting,best_collisions_per_s,median_collisions_per_s\n");
    for t in times.values() {
        writeln!(s, "{},{:.4e},{:.4e}", t.label, t.best, t.median).unwrap();
    }
    s
}

/// One line of the plot: (wall s, relative error of D/D_E).
struct Line {
    name: String,
    pts: Vec<(f64, f64)>,
    color: RGBColor,
}

/// A panel: title, knob lines, and the target runs (recommended, command-line default).
type Panel = (String, Vec<Line>, [Vec<(f64, f64)>; 2]);

fn plot(path: &Path, panels: &[Panel]) -> Result<(), Box<dyn Error>> {
    let root = SVGBackend::new(path, (560 * panels.len() as u32, 480)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len()));
    for ((title, lines, targets), area) in panels.iter().zip(areas) {
        let all: Vec<(f64, f64)> = lines
            .iter()
            .flat_map(|l| l.pts.iter().copied())
            .chain(targets.iter().flatten().copied())
            .collect();
        let (x0, x1) = all
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.0), a.1.max(p.0)));
        let (y0, y1) = all
            .iter()
            .fold((f64::MAX, f64::MIN), |a, p| (a.0.min(p.1), a.1.max(p.1)));
        // whole decades, so that the log axis is labelled at 0.01 %, 0.1 %, 1 %, ...
        let (y0, y1) = (
            10f64.powf(y0.min(5e-4).log10().floor()),
            10f64.powf(y1.max(1.5e-2).log10().ceil()),
        );
        let mut chart = ChartBuilder::on(&area)
            .caption(title, ("sans-serif", 16))
            .margin(10)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d((x0 * 0.7..x1 * 1.4).log_scale(), (y0..y1).log_scale())?;
        chart
            .configure_mesh()
            .x_desc("wall time (s)")
            .y_desc("relative stderr of D/D_E")
            .y_labels(4)
            .y_label_formatter(&|y| format!("{}%", 100.0 * y))
            .x_label_formatter(&|x| format!("{x:.2}"))
            .draw()?;
        for level in LEVELS_REL {
            chart.draw_series(DashedLineSeries::new(
                [(x0 * 0.7, level), (x1 * 1.4, level)],
                4,
                4,
                BLACK.mix(0.4).stroke_width(1),
            ))?;
        }
        for l in lines {
            let c = l.color;
            // in the knob's order, so that the line follows the knob
            let pts = l.pts.clone();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?
                .label(l.name.clone())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], c.stroke_width(2))
                });
            chart.draw_series(pts.iter().map(|&p| Circle::new(p, 3, c.filled())))?;
        }
        chart
            .draw_series(
                targets[0]
                    .iter()
                    .map(|&p| TriangleMarker::new(p, 6, BLACK.filled())),
            )?
            .label("target run, recommended settings")
            .legend(|(x, y)| TriangleMarker::new((x + 8, y), 5, BLACK.filled()));
        chart
            .draw_series(targets[1].iter().map(|&(x, y)| {
                Rectangle::new(
                    [(x / 1.06, y / 1.06), (x * 1.06, y * 1.06)],
                    BLACK.stroke_width(1),
                )
            }))?
            .label("target run, command-line defaults")
            .legend(|(x, y)| {
                Rectangle::new([(x + 4, y - 4), (x + 12, y + 4)], BLACK.stroke_width(1))
            });
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
    }
    root.present()?;
    Ok(())
}

fn lines_for(p: &Point, stat: &[StatRow], knobs: &[SysKnob]) -> Vec<Line> {
    let colors = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(148, 103, 189),
        RGBColor(255, 127, 14),
    ];
    let mut lines = Vec::new();
    for (i, knob) in ["particles", "window", "replicas"].iter().enumerate() {
        let pts = stat
            .iter()
            .filter(|r| r.knob == *knob)
            .map(|r| (r.wall(), r.err(&D)))
            .collect();
        lines.push(Line {
            name: format!("{knob} (N, W, K from the base)"),
            pts,
            color: colors[i],
        });
    }
    for (i, knob) in ["dtau", "block"].iter().enumerate() {
        if let Some(k) = knobs.iter().find(|k| k.point == p.name && k.knob == *knob) {
            // every run rescaled to the same collisions (error as 1/sqrt, wall as the rate):
            // what the knob costs at equal work
            let c0 = k.rows[1].collisions;
            let pts = k
                .rows
                .iter()
                .map(|r| (c0 / r.rate, r.d_err * (r.collisions / c0).sqrt()))
                .collect();
            lines.push(Line {
                name: format!("{knob} (runs rescaled to {} collisions)", sci(c0)),
                pts,
                color: colors[3 + i],
            });
        }
    }
    lines
}

/// How and where the study ran.
struct Provenance {
    cmd: String,
    started: String,
    load0: String,
    wall: f64,
    /// Particles of the reference gas.
    big: usize,
}

/// Everything the study measured.
struct Findings {
    stats: Vec<(Point, Vec<StatRow>)>,
    knobs: Vec<SysKnob>,
    times: BTreeMap<String, Timing>,
    recs: Vec<Recommendation>,
    prefactors: Vec<(Point, Vec<(Obs, f64)>)>,
}

fn report(pv: &Provenance, st: &Study, f: &Findings) -> String {
    let Provenance {
        cmd,
        started,
        load0,
        wall,
        big,
    } = pv;
    let Findings {
        stats,
        knobs,
        times,
        recs,
        prefactors,
    } = f;
    let mut m = String::new();
    let w = &mut m;
    writeln!(w, "# Accuracy and cost of `dsmc` (issue 8)\n").unwrap();
    writeln!(w, "Produced by `{cmd}` on {started}: {}; load average (1, 5, 15 min) {load0} at the start, {} at the end; {} runs, {:.3e} collisions, {:.0} s. Wall times are of this shared machine at that load: read collisions/s as relative, and rescale costs by the collision rate of your build (every run's rate is in the CSV files).\n",
        machine(), load(), st.runs, st.collisions as f64, wall).unwrap();
    writeln!(w, "Errors: relative for D/D_E, r, T; absolute for a20, a11. Every error bar is the batch-mean standard error of the result file (batches of 10 collisions per particle, pooled over replicas) unless stated.\n").unwrap();

    // -------- statistics
    writeln!(w, "## 1. Statistical error against work\n").unwrap();
    let base = |knob: &str| {
        stats[0]
            .1
            .iter()
            .find(|r| r.knob == knob)
            .map(|r| r.runs[0].s.clone())
            .expect("stat rows")
    };
    writeln!(w, "Each knob is varied from one base setting (N = {} particles, window W = {} collisions per particle, K = 2 replicas, transient 30, dtau 1, blocks of 4096), each setting with {} seeds (paper point; hard point up to 3); the error is the root mean square of the seeds' reported errors, the wall time their median. Work = collisions in the window.\n",
        base("window").particles, base("particles").window, stats[0].1[0].runs.len()).unwrap();
    for (p, rows) in stats {
        writeln!(w, "### {}\n", p.label).unwrap();
        writeln!(w, "| knob | value | N | K | W | collisions in window | wall (s, median) | D/D_E | r | a20 | a11 |").unwrap();
        writeln!(
            w,
            "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
        )
        .unwrap();
        for r in rows {
            let s = &r.runs[0].s;
            writeln!(
                w,
                "| {} | {} | {} | {} | {} | {} | {:.3} | {} | {} | {} | {} |",
                r.knob,
                r.value,
                s.particles,
                s.replicas,
                s.window,
                sci(r.work()),
                r.wall(),
                D.fmt(r.err(&D)),
                R.fmt(r.err(&R)),
                A20.fmt(r.err(&A20)),
                A11.fmt(r.err(&A11))
            )
            .unwrap();
        }
        writeln!(w, "\nFitted exponent p of error ∝ work^p (expected -1/2) and, for D/D_E, of error ∝ wall^p:\n").unwrap();
        writeln!(
            w,
            "| knob | D/D_E vs work | r vs work | a20 vs work | a11 vs work | D/D_E vs wall |"
        )
        .unwrap();
        writeln!(w, "| --- | --- | --- | --- | --- | --- |").unwrap();
        let mut all_knobs: Vec<&str> = vec!["particles", "window", "replicas"];
        all_knobs.push("all");
        for knob in all_knobs {
            let sel: Vec<&StatRow> = rows
                .iter()
                .filter(|r| knob == "all" || r.knob == knob)
                .collect();
            let fit = |o: &Obs, by_wall: bool| {
                let pts: Vec<(f64, f64)> = sel
                    .iter()
                    .map(|r| (if by_wall { r.wall() } else { r.work() }, r.err(o)))
                    .collect();
                let (s, e) = loglog_slope(&pts);
                format!("{s:.3} ± {e:.3}")
            };
            writeln!(
                w,
                "| {knob} | {} | {} | {} | {} | {} |",
                fit(&D, false),
                fit(&R, false),
                fit(&A20, false),
                fit(&A11, false),
                fit(&D, true)
            )
            .unwrap();
        }
        write!(w, "\nHonesty of the error bars: scatter of the seeds' means over their reported errors, pooled over all settings (1 if honest; ± about 1/sqrt(2 dof)):").unwrap();
        for o in [D, R, A20, A11] {
            if let Some((x, dof)) = scatter_ratio(rows, &o) {
                write!(w, " {} {x:.2} ({dof} dof);", o.label).unwrap();
            }
        }
        writeln!(w, "\n").unwrap();
        if let Some((_, pf)) = prefactors.iter().find(|(q, _)| q.name == p.name) {
            write!(w, "Error of a run of C collisions in the window, error = c / sqrt(C), c from all runs above:").unwrap();
            for (o, c) in pf {
                write!(
                    w,
                    " {} c = {:.3}{};",
                    o.label,
                    c,
                    if o.relative { "" } else { " (absolute)" }
                )
                .unwrap();
            }
            let c = pf[0].1;
            writeln!(
                w,
                " so D/D_E to 1 %, 0.3 %, 0.1 % needs {}, {}, {} collisions in the window.\n",
                sci((c / 1e-2).powi(2)),
                sci((c / 3e-3).powi(2)),
                sci((c / 1e-3).powi(2))
            )
            .unwrap();
        }
    }

    // -------- timing
    writeln!(w, "## 2. Collision rate of each setting\n").unwrap();
    writeln!(w, "Short runs of the paper point (N = {big}, 2 replicas, dtau 1, blocks of 4096 unless stated), timed in interleaved rounds; best and median collisions/s over the rounds, and the best relative to the default.\n").unwrap();
    writeln!(
        w,
        "| setting | best collisions/s | median | best / default |"
    )
    .unwrap();
    writeln!(w, "| --- | --- | --- | --- |").unwrap();
    let def_rate = times
        .get(&format!("particles={big}"))
        .map_or(f64::NAN, |t| t.best);
    for t in times.values() {
        writeln!(
            w,
            "| {} | {} | {} | {:.2} |",
            t.label,
            sci(t.best),
            sci(t.median),
            t.best / def_rate
        )
        .unwrap();
    }
    writeln!(w).unwrap();

    // -------- systematics
    writeln!(w, "## 3. Systematic errors\n").unwrap();
    writeln!(w, "Each knob value against a reference run (the first row of each table), difference ± its standard error (both runs' errors combined). The bound is |difference| + 2 stderr: the systematic error is smaller than a statistical error A where its bound is below A. Rows are ordered from the reference outwards.\n").unwrap();
    for k in knobs {
        writeln!(w, "### {} — {} ({})\n", k.point, k.knob, k.what).unwrap();
        write!(
            w,
            "| {} | collisions | collisions/s | stderr of D/D_E (this run) |",
            k.knob
        )
        .unwrap();
        for o in &k.obs {
            write!(w, " Δ{} | bound |", o.label).unwrap();
        }
        writeln!(w).unwrap();
        writeln!(w, "|{}", " --- |".repeat(4 + 2 * k.obs.len())).unwrap();
        for (j, r) in k.rows.iter().enumerate() {
            write!(
                w,
                "| {}{} | {} | {} | {} |",
                r.value,
                if j == 0 { " (ref)" } else { "" },
                sci(r.collisions),
                sci(r.rate),
                D.fmt(r.d_err)
            )
            .unwrap();
            for (i, o) in k.obs.iter().enumerate() {
                if j == 0 {
                    write!(
                        w,
                        " {:.5} ± {:.5} | |",
                        k.reference[i].mean, k.reference[i].se
                    )
                    .unwrap();
                } else {
                    let flag = if r.diff[i].0.abs() > 3.0 * r.diff[i].1 {
                        " **"
                    } else {
                        ""
                    };
                    write!(
                        w,
                        " {} ± {}{flag} | {} |",
                        o.fmt(r.diff[i].0),
                        o.fmt(r.diff[i].1),
                        o.fmt(r.bound(i))
                    )
                    .unwrap();
                }
            }
            writeln!(w).unwrap();
        }
        writeln!(
            w,
            "\n(** resolved: |Δ| > 3 stderr; the reference row gives the reference's values)\n"
        )
        .unwrap();
        if k.point == "thermostat" {
            for (i, o) in k.obs.iter().enumerate() {
                let (b, e, chi) = dtau2_fit(k, i);
                writeln!(w, "- {}: fit Δ = b (dtau² - 0.125²): b = {} ± {} per unit dtau², chi²/dof = {chi:.2}; so at dtau = 1: {}, at 0.25: {}", o.label, o.fmt(b), o.fmt(e), o.fmt(b * (1.0 - 0.125f64.powi(2))), o.fmt(b * (0.0625 - 0.015625))).unwrap();
            }
            writeln!(w).unwrap();
        }
    }
    writeln!(w, "### Thresholds\n").unwrap();
    writeln!(w, "For each knob and quantity: the farthest value from the reference up to which the bound stays below each accuracy level (the systematic error is smaller than a statistical error of that size), and the first value where a bias is resolved at 3 stderr. Levels: 1 %, 0.3 %, 0.1 % (relative) or 1e-3, 3e-4, 1e-4 (absolute).\n").unwrap();
    writeln!(w, "| point | knob | quantity | limit at 1 % / 1e-3 | at 0.3 % / 3e-4 | at 0.1 % / 1e-4 | bias resolved from |").unwrap();
    writeln!(w, "| --- | --- | --- | --- | --- | --- | --- |").unwrap();
    for k in knobs {
        for (i, o) in k.obs.iter().enumerate() {
            let l = o.levels();
            writeln!(
                w,
                "| {} | {} | {} | {} | {} | {} | {} |",
                k.point,
                k.knob,
                o.label,
                k.limit(i, l[0]),
                k.limit(i, l[1]),
                k.limit(i, l[2]),
                k.detected(i)
                    .map_or("not resolved".into(), |v| v.to_string())
            )
            .unwrap();
        }
    }
    writeln!(w).unwrap();

    // -------- recommendation
    writeln!(w, "## 4. What an accuracy in D/D_E costs\n").unwrap();
    writeln!(w, "`recommended`: the settings of `recommend`: of all combinations of the studied knob values (2 replicas, batches of at least 10), the one with the least predicted wall time whose systematic bound in D/D_E is below the target; `cli default`: the default scene under `--target-stderr` (`Scene::adjust_for_target`). Each ran in target mode (`run_with` with a target, as `--target-stderr`), repeated with new seeds: collisions and wall time are medians over the repeats (min in brackets). Systematic bound: root sum of squares of the knobs' bounds in D/D_E at these settings (0 at a reference; transient scaled by {TRANSIENT_WINDOW}/window), relative to the references of section 3. Deviation: |D/D_E - reference| in combined stderr, largest over the repeats (reference: the long N = {big} run at the command line's settings).\n").unwrap();
    writeln!(w, "| point | target | settings | N | transient | dtau | block | batch | systematic bound | predicted collisions | collisions | wall s (min) | reached | max deviation |").unwrap();
    writeln!(
        w,
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"
    )
    .unwrap();
    for r in recs {
        let coll = median(r.runs.iter().map(|x| x.collisions as f64).collect());
        let wall = median(r.runs.iter().map(|x| x.wall_s).collect());
        let wmin = r.runs.iter().map(|x| x.wall_s).fold(f64::MAX, f64::min);
        let reached = r
            .runs
            .iter()
            .filter(|x| x.target.as_ref().is_some_and(|t| t.reached))
            .count();
        let dev = r.dev_sigma.iter().copied().fold(0.0, f64::max);
        writeln!(w, "| {} | {} % | {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.3} ({:.3}) | {}/{} | {:.2} |", r.point, 100.0 * r.level, r.kind, r.s.particles, r.s.transient, r.s.dtau, r.s.block, r.s.batch,
            if r.bound.is_nan() { "not studied".into() } else { D.fmt(r.bound) },
            if r.kind == "recommended" { sci(r.predicted_collisions) } else { "".into() }, sci(coll), wall, wmin, reached, r.runs.len(), dev).unwrap();
    }
    let devs: Vec<f64> = recs
        .iter()
        .flat_map(|r| r.dev_sigma.iter().copied())
        .collect();
    let rms = (devs.iter().map(|d| d * d).sum::<f64>() / devs.len() as f64).sqrt();
    writeln!(w, "\nRoot mean square of the deviations over all {} target runs: {rms:.2} stderr (1 if the error bar at which a target run stops is honest; stopping at the first batch below the target favours a low error estimate).\n", devs.len()).unwrap();
    writeln!(w, "Files: `stat.csv` (every run of section 1), `timing.csv`, `systematic.csv` (every difference), `recommendation.csv`, `error_vs_wall.svg` (error of D/D_E against wall time, one line per knob; triangles and squares: the target runs of section 4; dashed: 1 %, 0.3 %, 0.1 %).").unwrap();
    m
}

fn main() -> Result<(), Box<dyn Error>> {
    let args = Args::parse();
    // the quick smoke test writes to a temporary directory, not over the study's outputs
    let out = args.out.clone().unwrap_or_else(|| match args.quick {
        true => std::env::temp_dir().join("dsmc-accuracy-quick"),
        false => PathBuf::from("validation/accuracy"),
    });
    std::fs::create_dir_all(&out)?;
    let given: Vec<String> = std::env::args().skip(1).collect();
    let cmd = match given.is_empty() {
        true => "cargo run --release --example accuracy_cost".to_string(),
        false => format!(
            "cargo run --release --example accuracy_cost -- {}",
            given.join(" ")
        ),
    };
    let (started, load0, t0) = (date(), load(), Instant::now());
    let mut st = Study {
        threads: args.threads,
        next_seed: 1,
        runs: 0,
        collisions: 0,
        cache: BTreeMap::new(),
    };
    let full = Budget::new(args.quick, args.scale);
    let half = full.halved();

    let times = timing(&mut st, &PAPER, &full);
    let mut stats = Vec::new();
    let mut knobs = Vec::new();
    for (p, b) in [(PAPER, full), (HARD, half)] {
        stats.push((p, stat_study(&mut st, &p, &b)));
        knobs.extend(systematics(&mut st, &p, &b));
    }
    knobs.extend(systematics(&mut st, &THERMO, &half));

    let prefactors: Vec<(Point, Vec<(Obs, f64)>)> = stats
        .iter()
        .map(|(p, rows)| {
            (
                *p,
                [D, R, A20, A11]
                    .iter()
                    .map(|o| (*o, prefactor(rows, o)))
                    .collect(),
            )
        })
        .collect();
    let mut recs = Vec::new();
    for (p, pf) in &prefactors {
        let levels: &[f64] = if args.quick {
            &LEVELS_REL[..1]
        } else {
            &LEVELS_REL
        };
        for &level in levels {
            let (s, predicted) = recommend(p, level, &knobs, pf[0].1, &times, &full);
            let best = Candidate {
                level,
                kind: "recommended",
                s,
                predicted_collisions: predicted,
            };
            recs.push(run_recommendation(&mut st, p, best, &knobs, full.repeats));
            let cli = Candidate {
                level,
                kind: "cli default",
                s: cli_target_settings(&st, p, level),
                predicted_collisions: f64::NAN,
            };
            recs.push(run_recommendation(&mut st, p, cli, &knobs, full.repeats));
        }
    }

    let wall = t0.elapsed().as_secs_f64();
    std::fs::write(out.join("stat.csv"), stat_csv(&stats))?;
    std::fs::write(out.join("systematic.csv"), sys_csv(&knobs))?;
    std::fs::write(out.join("timing.csv"), timing_csv(&times))?;
    std::fs::write(out.join("recommendation.csv"), rec_csv(&recs))?;
    let panels: Vec<Panel> = stats
        .iter()
        .map(|(p, rows)| {
            let targets = |kind: &str| {
                recs.iter()
                    .filter(|r| r.point == p.name && r.kind == kind)
                    .flat_map(|r| r.runs.iter().map(|x| (x.wall_s, x.err(&D))))
                    .collect::<Vec<_>>()
            };
            (
                p.label.to_string(),
                lines_for(p, rows, &knobs),
                [targets("recommended"), targets("cli default")],
            )
        })
        .collect();
    plot(&out.join("error_vs_wall.svg"), &panels)?;
    let pv = Provenance {
        cmd,
        started,
        load0,
        wall,
        big: full.big,
    };
    let findings = Findings {
        stats,
        knobs,
        times,
        recs,
        prefactors,
    };
    let md = report(&pv, &st, &findings);
    std::fs::write(out.join("accuracy.md"), md)?;
    eprintln!(
        "accuracy_cost: {} runs, {:.3e} collisions, {wall:.0} s; wrote {}",
        st.runs,
        st.collisions as f64,
        out.display()
    );
    Ok(())
}
