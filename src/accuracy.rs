//! What the accuracy study (`validation/accuracy`) certifies: systematic bounds of the DSMC's settings, and the settings that keep them below a target error.
//!
//! The study (`cargo run --release --features studies --example accuracy_cost`) measures, at two HCS points (the
//! paper's `eps = 0.9, beta = 0.9` and the hard `eps = 0.3, beta = 0.9`, both `q = 0.4`) and one
//! thermostat point, each knob's effect against a long reference run: the bound `|difference| +
//! 2 stderr` of every studied value, in `systematic.csv`. That file is compiled in here, so the
//! command line's `--target-stderr` takes its settings from the study itself: rerun the study
//! and rebuild, and the settings follow.
//!
//! Rules, the same as the study's `systematic_bound` (tests/all/accuracy_policy.rs checks that they
//! reproduce the study's own numbers):
//! - the total bound is the root sum of squares of the knobs' bounds, the transient's diluted
//!   by `30 / window` (its study used a window of 30 collisions per particle; a shorter window
//!   gets a factor above 1, where the study's own rule stops at 1), and the worst
//!   over the studied points — the scene need not be one of them, so the worst case is the
//!   honest statement;
//! - a value that was not studied takes the larger bound of its two studied neighbours (the
//!   tables are not monotone within their noise: at eps = 0.3, dtau 2 has a larger bound than
//!   dtau 4), a value stricter than every studied one the bound of the strictest;
//! - a value looser than everything studied, or a knob the study did not measure for the
//!   observable, is not covered: the settings are then not certified;
//! - a block size at which the whole gas is one block is the block reference;
//! - bounds are relative to the study's references, so nothing below twice the smallest
//!   reference standard error (the study's resolution) is certified;
//! - batches shorter than 10 collisions per particle are never certified: their batch values
//!   are correlated, so the error bar a target run stops at is too small (pitfall 7; the study
//!   leaves them out of its recommendations for the same reason).

use crate::model::Mode;
use std::collections::HashMap;
use std::sync::OnceLock;

const SYSTEMATIC_CSV: &str = include_str!("../validation/accuracy/systematic.csv");
const STAT_CSV: &str = include_str!("../validation/accuracy/stat.csv");
const TIMING_CSV: &str = include_str!("../validation/accuracy/timing.csv");

/// Where the numbers come from (recorded in the result).
pub const SOURCE: &str = "validation/accuracy/systematic.csv (the accuracy study, issue 8)";

/// Window of the transient study, collisions per particle: the transient's bias in a window
/// `W` is about `TRANSIENT_WINDOW / W` of the measured one.
const TRANSIENT_WINDOW: f64 = 30.0;

fn dilution(knob: Knob, window: f64) -> f64 {
    if knob == Knob::Transient {
        TRANSIENT_WINDOW / window.max(1e-300)
    } else {
        1.0
    }
}

/// Shortest batch (collisions per particle) a target run is certified with.
pub const MIN_CERTIFIED_BATCH: f64 = 10.0;

/// The settings that carry a systematic error.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Knob {
    Particles,
    Dtau,
    Block,
    Batch,
    Transient,
}

impl Knob {
    pub const ALL: [Knob; 5] = [
        Knob::Particles,
        Knob::Dtau,
        Knob::Block,
        Knob::Batch,
        Knob::Transient,
    ];
    /// Where the knob stands in [`Knob::ALL`].
    fn position(self) -> usize {
        match self {
            Knob::Particles => 0,
            Knob::Dtau => 1,
            Knob::Block => 2,
            Knob::Batch => 3,
            Knob::Transient => 4,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Knob::Particles => "particles",
            Knob::Dtau => "dtau",
            Knob::Block => "block",
            Knob::Batch => "batch",
            Knob::Transient => "transient",
        }
    }
    fn parse(s: &str) -> Option<Knob> {
        Knob::ALL.into_iter().find(|k| k.name() == s)
    }
    /// Whether `a` is at least as strict (no larger bias) as `b`.
    fn stricter_or_equal(self, a: f64, b: f64) -> bool {
        match self {
            Knob::Dtau => a <= b,
            _ => a >= b,
        }
    }
}

/// Values of the knobs of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Knobs {
    pub particles: usize,
    pub dtau: f64,
    pub block: usize,
    pub batch: f64,
    pub transient: f64,
}

impl Knobs {
    pub fn get(&self, k: Knob) -> f64 {
        match k {
            Knob::Particles => self.particles as f64,
            Knob::Dtau => self.dtau,
            Knob::Block => self.block as f64,
            Knob::Batch => self.batch,
            Knob::Transient => self.transient,
        }
    }
    fn set(&mut self, k: Knob, v: f64) {
        match k {
            Knob::Particles => self.particles = v as usize,
            Knob::Dtau => self.dtau = v,
            Knob::Block => self.block = v as usize,
            Knob::Batch => self.batch = v,
            Knob::Transient => self.transient = v,
        }
    }
    /// A block size that holds the whole gas: the block reference. (The DSMC's layout makes
    /// one block up to `1.5 block`; the study's rule, kept here, is the stricter one.)
    fn one_block(&self) -> bool {
        self.block >= self.particles
    }
}

#[derive(Clone, Debug)]
struct Row {
    point: String,
    knob: Knob,
    value: f64,
    observable: String,
    reference_mean: f64,
    reference_stderr: f64,
    bound: f64,
    relative: bool,
}

/// The study's tables, parsed.
#[derive(Clone, Debug)]
pub struct Study {
    rows: Vec<Row>,
    /// The rows of each (point, observable), per knob in the order of [`Knob::ALL`], in file
    /// order: the bounds look rows up this way thousands of times per plan, and this crate is
    /// compiled unoptimised (a scan of all rows per lookup made a plan 36e6 instructions).
    index: HashMap<String, HashMap<String, [Vec<usize>; 5]>>,
    /// `(point, observable, c)`: relative error of a run of `C` window collisions is `c / sqrt(C)`.
    prefactors: Vec<(String, String, f64)>,
    /// `(setting, best collisions/s)`.
    timing: Vec<(String, f64)>,
}

/// One of the study's CSV tables: its header and its non-empty records, split at commas (the
/// study writes no quoted fields).
struct Csv<'a> {
    name: &'static str,
    header: Vec<&'a str>,
    records: Vec<Vec<&'a str>>,
}

impl<'a> Csv<'a> {
    fn parse(name: &'static str, text: &'a str) -> Result<Csv<'a>, String> {
        let mut lines = text.lines().filter(|l| !l.trim().is_empty());
        let header = lines.next().ok_or(format!("{name} is empty"))?;
        Ok(Csv {
            name,
            header: header.split(',').collect(),
            records: lines.map(|l| l.split(',').collect()).collect(),
        })
    }
    fn column(&self, n: &str) -> Result<usize, String> {
        self.header
            .iter()
            .position(|c| *c == n)
            .ok_or_else(|| format!("{}: column {n} missing", self.name))
    }
    fn field(&self, rec: &[&'a str], col: usize) -> Result<&'a str, String> {
        rec.get(col)
            .copied()
            .ok_or_else(|| format!("{}: short line {:?}", self.name, rec.join(",")))
    }
}

fn num(s: &str) -> Result<f64, String> {
    s.trim()
        .parse::<f64>()
        .map_err(|_| format!("not a number: {s:?}"))
}

impl Study {
    /// The study compiled into this build.
    pub fn embedded() -> &'static Study {
        static S: OnceLock<Study> = OnceLock::new();
        S.get_or_init(|| {
            Study::parse(SYSTEMATIC_CSV, STAT_CSV, TIMING_CSV)
                // the files are part of the source tree; tests/all/accuracy_policy.rs parses them
                .expect("validation/accuracy/*.csv of this build parse")
        })
    }

    pub fn parse(systematic: &str, stat: &str, timing: &str) -> Result<Study, String> {
        let t = Csv::parse("systematic.csv", systematic)?;
        let c = [
            "point",
            "knob",
            "value",
            "observable",
            "reference_mean",
            "reference_stderr",
            "bound",
            "relative",
        ]
        .map(|n| t.column(n));
        let c: Vec<usize> = c.into_iter().collect::<Result<_, _>>()?;
        let mut rows = Vec::new();
        for rec in &t.records {
            let get = |i: usize| t.field(rec, c[i]);
            rows.push(Row {
                point: get(0)?.to_string(),
                knob: Knob::parse(get(1)?)
                    .ok_or(format!("systematic.csv: unknown knob {:?}", get(1)?))?,
                value: num(get(2)?)?,
                observable: get(3)?.to_string(),
                reference_mean: num(get(4)?)?,
                reference_stderr: num(get(5)?)?,
                bound: num(get(6)?)?,
                relative: get(7)? == "true",
            });
        }
        let t = Csv::parse("stat.csv", stat)?;
        let (point, window) = (t.column("point")?, t.column("window_collisions")?);
        let mut observables = Vec::new();
        for o in t.header.iter().filter_map(|x| x.strip_suffix("_stderr")) {
            let (m, se) = (
                t.column(&format!("{o}_mean"))?,
                t.column(&format!("{o}_stderr"))?,
            );
            observables.push((o.to_string(), m, se));
        }
        // geometric mean of err * sqrt(C) over every run, as the study's own prefactor
        let mut acc: Vec<(String, String, f64, usize)> = Vec::new();
        for rec in &t.records {
            let p = t.field(rec, point)?;
            let wc = num(t.field(rec, window)?)?;
            for (o, m, se) in &observables {
                let (m, se) = (num(t.field(rec, *m)?)?, num(t.field(rec, *se)?)?);
                let x = (se / m.abs() * wc.sqrt()).ln();
                match acc.iter_mut().find(|a| a.0 == p && &a.1 == o) {
                    Some(a) => {
                        a.2 += x;
                        a.3 += 1;
                    }
                    None => acc.push((p.to_string(), o.clone(), x, 1)),
                }
            }
        }
        let prefactors = acc
            .into_iter()
            .map(|(p, o, s, n)| (p, o, (s / n as f64).exp()))
            .collect();
        let t = Csv::parse("timing.csv", timing)?;
        let (setting, best) = (t.column("setting")?, t.column("best_collisions_per_s")?);
        let timing = t
            .records
            .iter()
            .map(|rec| {
                Ok((
                    t.field(rec, setting)?.to_string(),
                    num(t.field(rec, best)?)?,
                ))
            })
            .collect::<Result<_, String>>()?;
        let mut index: HashMap<String, HashMap<String, [Vec<usize>; 5]>> = HashMap::new();
        for (i, r) in rows.iter().enumerate() {
            let per_knob = index
                .entry(r.point.clone())
                .or_default()
                .entry(r.observable.clone())
                .or_default();
            per_knob[r.knob.position()].push(i);
        }
        Ok(Study {
            rows,
            index,
            prefactors,
            timing,
        })
    }

    /// The studied points a scene's bounds come from, per knob: the thermostat point has only
    /// its step studied; every other knob comes from the HCS points.
    fn points(mode: Mode, knob: Knob) -> &'static [&'static str] {
        match (mode, knob) {
            (Mode::Thermostat, Knob::Dtau) => &["thermostat"],
            _ => &["paper", "hard"],
        }
    }

    fn rows_of<'a>(
        &'a self,
        point: &str,
        knob: Knob,
        observable: &str,
    ) -> impl Iterator<Item = &'a Row> + 'a {
        let found = (self.index.get(point))
            .and_then(|o| o.get(observable))
            .map_or(&[][..], |k| &k[knob.position()][..]);
        found.iter().map(|&i| &self.rows[i])
    }

    /// The studied values of a knob at the points `mode` takes it from, strictest first.
    pub fn values(&self, mode: Mode, knob: Knob) -> Vec<f64> {
        let points = Study::points(mode, knob);
        let mut v: Vec<f64> = self
            .rows
            .iter()
            .filter(|r| r.knob == knob && points.contains(&r.point.as_str()))
            .map(|r| r.value)
            .collect();
        v.sort_by(|a, b| a.total_cmp(b));
        v.dedup();
        if knob != Knob::Dtau {
            v.reverse();
        }
        v
    }

    /// One knob's bound at one studied point, relative (absolute observables are divided by
    /// the magnitude of the point's reference value), undiluted; `None` when not covered.
    pub fn knob_bound(&self, point: &str, knob: Knob, k: &Knobs, observable: &str) -> Option<f64> {
        let rows: Vec<&Row> = self.rows_of(point, knob, observable).collect();
        let reference = rows.first()?;
        let scale = |r: &Row| {
            if r.relative {
                r.bound
            } else {
                r.bound / reference.reference_mean.abs()
            }
        };
        if knob == Knob::Block && k.one_block() {
            return Some(0.0);
        }
        let v = k.get(knob);
        let order = |a: f64, b: f64| {
            if knob.stricter_or_equal(a, b) {
                std::cmp::Ordering::Less
            } else {
                std::cmp::Ordering::Greater
            }
        };
        // the strictest studied value no stricter than `v`, and the loosest no looser
        let looser = rows
            .iter()
            .filter(|r| knob.stricter_or_equal(v, r.value))
            .min_by(|a, b| order(a.value, b.value))?;
        if looser.value == v {
            return Some(scale(looser));
        }
        let stricter = rows
            .iter()
            .filter(|r| knob.stricter_or_equal(r.value, v))
            .max_by(|a, b| order(a.value, b.value));
        Some(stricter.map_or(scale(looser), |s| scale(s).max(scale(looser))))
    }

    /// The systematic bound of `observable` (relative) at one studied point: the root sum of
    /// squares of the knobs' bounds, the transient's diluted by the window (collisions per
    /// particle); `None` when a knob is not covered there.
    pub fn bound_at(&self, point: &str, observable: &str, k: &Knobs, window: f64) -> Option<f64> {
        let mut sum = 0.0;
        for knob in Knob::ALL {
            let b = self.knob_bound(point, knob, k, observable)? * dilution(knob, window);
            sum += b * b;
        }
        Some(sum.sqrt())
    }

    /// The systematic bound of `observable` (relative) for settings `k` and a window of
    /// `window` collisions per particle, worst over the studied points (under the thermostat,
    /// the HCS points' bounds with the thermostat point's step bound in place of theirs).
    pub fn bound(&self, mode: Mode, observable: &str, k: &Knobs, window: f64) -> Bound {
        let mut parts = Vec::new();
        let mut uncovered = Vec::new();
        let mut sums = [0.0f64; 2];
        for knob in Knob::ALL {
            let points = Study::points(mode, knob);
            let bs: Option<Vec<f64>> = points
                .iter()
                .map(|p| {
                    self.knob_bound(p, knob, k, observable)
                        .map(|b| b * dilution(knob, window))
                })
                .collect();
            let Some(bs) = bs else {
                uncovered.push(knob);
                continue;
            };
            let worst = bs.iter().copied().fold(0.0, f64::max);
            parts.push((knob, worst));
            for (i, s) in sums.iter_mut().enumerate() {
                // a knob from one point only (the thermostat's step) adds to both HCS points
                let b = if bs.len() == 2 { bs[i] } else { worst };
                *s += b * b;
            }
        }
        Bound {
            total: sums[0].max(sums[1]).sqrt(),
            parts,
            uncovered,
        }
    }

    /// Twice the smallest reference standard error of `observable` (relative): below it the
    /// study resolves nothing.
    pub fn resolution(&self, observable: &str) -> Option<f64> {
        self.rows
            .iter()
            .filter(|r| r.observable == observable && r.reference_stderr > 0.0)
            .map(|r| 2.0 * r.reference_stderr / r.reference_mean.abs())
            .min_by(|a, b| a.total_cmp(b))
    }

    fn prefactor(&self, observable: &str) -> f64 {
        let of = |o: &str| {
            self.prefactors
                .iter()
                .filter(|p| p.1 == o)
                .map(|p| p.2)
                .fold(f64::NAN, f64::max)
        };
        let c = of(observable);
        if c.is_finite() { c } else { of("D_over_DE") }
    }

    /// Collision rate of settings relative to the study's default (dtau 1, the largest gas),
    /// from its timing table at the nearest timed gas size and step (block sizes change the
    /// rate by a few per cent only, and are left out); 1 if not timed.
    fn speed(&self, k: &Knobs) -> f64 {
        let timed = |knob: &str| -> Vec<(f64, f64)> {
            self.timing
                .iter()
                .filter_map(|(s, r)| {
                    let v = s.strip_prefix(knob)?.strip_prefix('=')?.parse().ok()?;
                    Some((v, *r))
                })
                .collect()
        };
        let nearest = |t: &[(f64, f64)], v: f64, log: bool| {
            let d = |x: f64| {
                if log {
                    (x / v).ln().abs()
                } else {
                    (x - v).abs()
                }
            };
            t.iter()
                .min_by(|a, b| d(a.0).total_cmp(&d(b.0)))
                .map(|x| x.1)
        };
        let n = timed("particles");
        let Some(&(_, default)) = n.iter().max_by(|a, b| a.0.total_cmp(&b.0)) else {
            return 1.0;
        };
        let of_n = nearest(&n, k.particles as f64, true).unwrap_or(default) / default;
        let mut dt = timed("dtau");
        dt.push((1.0, default));
        let of_dt = nearest(&dt, k.dtau, false).unwrap_or(default) / default;
        of_n * of_dt
    }

    /// The settings for `target` (relative standard error of `observable`): the cheapest
    /// combination, no looser than `scene` in any knob, whose bound stays below the target.
    /// Without one, the strictest studied settings, marked not certified.
    pub fn plan(
        &self,
        mode: Mode,
        observable: &str,
        target: f64,
        scene: &Knobs,
        replicas: usize,
    ) -> Plan {
        let k = replicas.max(1) as f64;
        let stat = (self.prefactor(observable) / target).powi(2);
        let window_for = |s: &Knobs| {
            (2.0 * stat / (s.particles as f64 * k)).max(s.batch * ((10.0 / k).ceil() + 1.0))
        };
        if !self.prefactors.iter().any(|p| p.1 == observable) {
            // an observable the study never measured (the intruder's): nothing can be
            // certified, and tightening every knob to its strictest would only make the run
            // slower (a target D0_over_D ran 6 to 12 times longer so), so the scene's stand
            let w = window_for(scene);
            return Plan {
                knobs: *scene,
                bound: self.bound(mode, observable, scene, w),
                window: w,
                certified: false,
                reason: Some(format!(
                    "the accuracy study does not cover {observable}; the scene's settings are kept"
                )),
                changes: Vec::new(),
            };
        }
        let options = |knob: Knob| -> Vec<f64> {
            let v = scene.get(knob);
            let studied = self.values(mode, knob).into_iter();
            let stricter = studied.filter(|&x| knob.stricter_or_equal(x, v) && x != v);
            if knob == Knob::Batch {
                // batches shorter than the certified minimum are left out, the scene's too
                let ok = |x: &f64| *x >= MIN_CERTIFIED_BATCH;
                let mut o: Vec<f64> = Some(v).into_iter().filter(ok).collect();
                o.extend(stricter.filter(ok));
                if o.is_empty() {
                    o.push(v);
                }
                return o;
            }
            let mut o = vec![v];
            o.extend(stricter);
            o
        };
        let opts: Vec<Vec<f64>> = Knob::ALL.iter().map(|&kn| options(kn)).collect();
        let resolution = self.resolution(observable);
        let mut best: Option<(f64, Knobs, Bound, f64)> = None;
        let mut strictest = *scene;
        for (i, &kn) in Knob::ALL.iter().enumerate() {
            let v = opts[i]
                .iter()
                .copied()
                .reduce(|a, b| if kn.stricter_or_equal(a, b) { a } else { b });
            strictest.set(kn, v.unwrap_or(scene.get(kn)));
        }
        let mut idx = [0usize; 5];
        'all: loop {
            let mut s = *scene;
            for (i, kn) in Knob::ALL.iter().enumerate() {
                s.set(*kn, opts[i][idx[i]]);
            }
            let window = window_for(&s);
            let b = self.bound(mode, observable, &s, window);
            if b.uncovered.is_empty() && b.total < target && s.batch >= MIN_CERTIFIED_BATCH {
                let collisions = s.particles as f64 * k * (window + s.transient) / 2.0;
                let cost = collisions / self.speed(&s);
                if best.as_ref().is_none_or(|x| cost < x.0) {
                    best = Some((cost, s, b, window));
                }
            }
            for i in 0..5 {
                idx[i] += 1;
                if idx[i] < opts[i].len() {
                    continue 'all;
                }
                idx[i] = 0;
            }
            break;
        }
        let below_resolution = resolution.is_none_or(|r| target < r);
        let (knobs, bound, window, certified, reason) = match best {
            Some((_, s, b, w)) if !below_resolution => (s, b, w, true, None),
            _ => {
                let w = window_for(&strictest);
                let b = self.bound(mode, observable, &strictest, w);
                let why = if !b.uncovered.is_empty() {
                    format!(
                        "the accuracy study does not cover {} for {observable}",
                        b.uncovered
                            .iter()
                            .map(|k| k.name())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                } else if below_resolution {
                    format!(
                        "{target} is below the accuracy study's resolution for {observable} ({})",
                        resolution.map_or("none".into(), |r| format!("{r:.2e}"))
                    )
                } else {
                    format!(
                        "no studied settings bound the systematic error of {observable} below {target}"
                    )
                };
                (strictest, b, w, false, Some(why))
            }
        };
        let changes = Knob::ALL
            .iter()
            .filter(|&&kn| knobs.get(kn) != scene.get(kn))
            .map(|&kn| format!("{} {} -> {}", kn.name(), scene.get(kn), knobs.get(kn)))
            .collect();
        Plan {
            knobs,
            bound,
            window,
            certified,
            reason,
            changes,
        }
    }
}

/// A systematic bound: the total (relative), each knob's worst part, and what is not covered.
#[derive(Clone, Debug, PartialEq)]
pub struct Bound {
    pub total: f64,
    pub parts: Vec<(Knob, f64)>,
    pub uncovered: Vec<Knob>,
}

/// The settings chosen for a target.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    pub knobs: Knobs,
    /// The bound at the predicted window.
    pub bound: Bound,
    /// Predicted window, collisions per particle.
    pub window: f64,
    /// The study bounds the systematic error below the target at these settings.
    pub certified: bool,
    /// Why not, when not.
    pub reason: Option<String>,
    /// What was changed, `"knob old -> new"`.
    pub changes: Vec<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The index keeps each knob's rows at the knob's place in `Knob::ALL`.
    #[test]
    fn positions_follow_the_order_of_all() {
        for (i, k) in Knob::ALL.iter().enumerate() {
            assert_eq!(k.position(), i, "{}", k.name());
        }
    }
}
