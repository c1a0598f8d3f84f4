//! Estimators: means and the reported standard errors from the batches of all replicas (one
//! rule, [`ErrorRule`]), drift of the window, and down-sampled series averaged over replicas.

use super::record::{Batch, ReplicaRecord, SeriesPoint};
use serde::Serialize;

/// How every reported standard error is made (validation/README.md, section 11: the honesty
/// study). Successive batches of a replica are correlated at lag 1 (the state's fluctuations
/// outlive a batch boundary by a few collisions: lag-1 correlation 0.13 for `r`, 0.09 for
/// `a20`, 0.04 for `D/D_E` at batches of 10 collisions per particle, nothing beyond lag 1), so
/// the error is computed from groups of adjacent batches of one replica spanning at least
/// [`MIN_GROUP_SPAN`] collisions per particle (a replica's leftover batches form a smaller
/// group, weighted by its batch count); and a few groups give a rough error, so it is inflated by the Student-t quantile:
/// `value +- 1.96 stderr` is the 95 % t-interval with `groups - 1` degrees of freedom. The mean
/// is the plain mean of the batch values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ErrorRule {
    /// Adjacent batches of one replica merged into one group for the error.
    pub group: usize,
}

/// Shortest span of a group of batches, collisions per particle: at batches of 10 the lag-1
/// correlation of pairs is about half that of single batches, and what is left (about 6 % of
/// the standard error of `r`) is within the study's targets.
pub const MIN_GROUP_SPAN: f64 = 20.0;

/// The two-sided level of the interval the inflation makes exact, and its normal quantile.
pub const LEVEL: f64 = 0.95;
pub const Z975: f64 = 1.959_963_984_540_054;

/// The result's `error_method`, in words.
pub const METHOD: &str = "grouped batch means with a Student-t margin: the batch values of each replica in order, adjacent batches merged into groups spanning at least 20 collisions per particle (a replica's leftover batches form a smaller group) because successive batches are correlated; stderr = t(0.975, groups - 1) / 1.96 x sqrt(sum_g w_g (y_g - mean)^2 / ((groups - 1) sum_g w_g)) (y_g the group means, w_g their batch counts; ratios and differences of two quantities by the same groups, with their covariance), so that mean +- 1.96 stderr is the 95 % Student-t interval; `dof` = groups - 1";

impl ErrorRule {
    /// The rule for batches of `batch` collisions per particle.
    pub fn for_batch(batch: f64) -> ErrorRule {
        let k = if batch > 0.0 && batch.is_finite() {
            // a little slack so that 10 x 2 counts as 20
            (MIN_GROUP_SPAN / batch - 1e-9).ceil().max(1.0) as usize
        } else {
            1
        };
        ErrorRule { group: k }
    }
    /// Independent values, one per group.
    pub const INDEPENDENT: ErrorRule = ErrorRule { group: 1 };

    /// The result's `error_estimator` object.
    pub fn describe(&self, batch: f64) -> serde_json::Value {
        serde_json::json!({
            "name": "grouped batch means, Student-t",
            "group_batches": self.group,
            "group_collisions_per_particle": self.group as f64 * batch,
            "min_group_span_collisions_per_particle": MIN_GROUP_SPAN,
            "interval": "mean +- 1.96 stderr = 95 % Student-t interval with dof = groups - 1",
            "source": "validation/README.md, section 11",
        })
    }
}

/// The 97.5 % quantile of Student's t with `nu` degrees of freedom: a table to 30, the
/// Cornish–Fisher expansion in `1/nu` beyond (Abramowitz & Stegun 26.7.5, error below 4e-8
/// there); infinite for `nu = 0`.
pub fn student_t975(nu: usize) -> f64 {
    const TABLE: [f64; 30] = [
        12.706_204_736_2,
        4.302_652_729_7,
        3.182_446_305_3,
        2.776_445_105_2,
        2.570_581_835_6,
        2.446_911_851_1,
        2.364_624_251_6,
        2.306_004_135_2,
        2.262_157_162_8,
        2.228_138_852_0,
        2.200_985_160_1,
        2.178_812_829_7,
        2.160_368_656_5,
        2.144_786_687_9,
        2.131_449_545_6,
        2.119_905_299_2,
        2.109_815_577_8,
        2.100_922_040_2,
        2.093_024_054_4,
        2.085_963_447_3,
        2.079_613_844_7,
        2.073_873_067_9,
        2.068_657_610_4,
        2.063_898_561_6,
        2.059_538_552_8,
        2.055_529_438_6,
        2.051_830_516_5,
        2.048_407_141_8,
        2.045_229_642_1,
        2.042_272_456_3,
    ];
    match nu {
        0 => f64::INFINITY,
        1..=30 => TABLE[nu - 1],
        _ => {
            let (z, n) = (Z975, nu as f64);
            let g1 = (z.powi(3) + z) / 4.0;
            let g2 = (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / 96.0;
            let g3 = (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / 384.0;
            let g4 = (79.0 * z.powi(9) + 776.0 * z.powi(7) + 1482.0 * z.powi(5)
                - 1920.0 * z.powi(3)
                - 945.0 * z)
                / 92160.0;
            z + g1 / n + g2 / n.powi(2) + g3 / n.powi(3) + g4 / n.powi(4)
        }
    }
}

/// The factor that turns the standard error of a mean from `nu` degrees of freedom into the
/// reported one: `t(0.975, nu) / 1.96` (1 as `nu` grows; not finite for `nu = 0`).
pub fn t_inflation(nu: usize) -> f64 {
    student_t975(nu) / Z975
}

/// A measured quantity with its reported standard error (the estimator of [`ErrorRule`]:
/// `mean +- 1.96 stderr` is the 95 % Student-t interval).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    /// Reported standard error ([`ErrorRule`]): `mean +- 1.96 stderr` is the 95 % interval.
    pub stderr: f64,
    /// Number of batch values behind it.
    pub samples: usize,
    /// Degrees of freedom of the standard error: groups of batches - 1.
    pub dof: usize,
}

/// The groups of one quantity: per group the sums of each of its `D` components and its
/// batch count, replica by replica, adjacent values merged by `rule`.
fn groups<const D: usize>(per_replica: &[Vec<[f64; D]>], rule: ErrorRule) -> Vec<([f64; D], f64)> {
    let k = rule.group.max(1);
    let mut out = Vec::new();
    for xs in per_replica {
        // a replica's leftover batches form a smaller group of their own (weighted by their
        // count): joining them to the last group would cost a degree of freedom
        for g in xs.chunks(k) {
            let mut s = [0.0; D];
            for x in g {
                for (a, b) in s.iter_mut().zip(x) {
                    *a += b;
                }
            }
            out.push((s, g.len() as f64));
        }
    }
    out
}

/// Means of `D` quantities and the covariance matrix of the means from their groups (the
/// batch-count weighted scatter of the group means), the values and the degrees of freedom.
struct GroupMoments<const D: usize> {
    mean: [f64; D],
    cov: [[f64; D]; D],
    samples: usize,
    dof: usize,
}

fn group_moments<const D: usize>(
    per_replica: &[Vec<[f64; D]>],
    rule: ErrorRule,
) -> Option<GroupMoments<D>> {
    let n: usize = per_replica.iter().map(Vec::len).sum();
    if n == 0 {
        return None;
    }
    let mut mean = [0.0; D];
    for (i, m) in mean.iter_mut().enumerate() {
        *m = super::Sum::of(per_replica.iter().flatten().map(|x| x[i])) / n as f64;
    }
    let gs = groups(per_replica, rule);
    let dof = gs.len() - 1;
    let mut cov = [[0.0; D]; D];
    if dof > 0 {
        let w: f64 = gs.iter().map(|g| g.1).sum();
        for (i, row) in cov.iter_mut().enumerate() {
            for (j, c) in row.iter_mut().enumerate() {
                *c = super::Sum::of(
                    gs.iter()
                        .map(|(s, k)| k * (s[i] / k - mean[i]) * (s[j] / k - mean[j])),
                ) / (dof as f64 * w);
            }
        }
    }
    Some(GroupMoments {
        mean,
        cov,
        samples: n,
        dof,
    })
}

impl Estimate {
    /// Mean and reported standard error of a quantity's batch values, replica by replica in
    /// batch order, by `rule` (stderr is 0 for a single group, and the mean alone is then
    /// reported; callers flag it through `samples`).
    pub fn of_replicas(per_replica: &[Vec<f64>], rule: ErrorRule) -> Option<Estimate> {
        let v: Vec<Vec<[f64; 1]>> = per_replica
            .iter()
            .map(|xs| xs.iter().map(|&x| [x]).collect())
            .collect();
        let g = group_moments(&v, rule)?;
        Some(Estimate {
            mean: g.mean[0],
            stderr: Self::reported(g.cov[0][0], g.dof),
            samples: g.samples,
            dof: g.dof,
        })
    }

    /// Independent values (each its own group), with the Student-t margin.
    pub fn of(xs: &[f64]) -> Option<Estimate> {
        Self::of_replicas(&[xs.to_vec()], ErrorRule::INDEPENDENT)
    }

    /// `sqrt(var) x t(0.975, dof) / 1.96`, 0 without degrees of freedom.
    fn reported(var_of_mean: f64, dof: usize) -> f64 {
        if dof == 0 {
            0.0
        } else {
            var_of_mean.max(0.0).sqrt() * t_inflation(dof)
        }
    }

    /// Plain `sd / sqrt(n)` of independent values, no margin: the automatic transient's
    /// decision statistic (its rule is stated in those terms), not a reported error bar.
    pub fn unadjusted(xs: &[f64]) -> Option<Estimate> {
        if xs.is_empty() {
            return None;
        }
        let n = xs.len() as f64;
        let mean = super::Sum::of(xs.iter().copied()) / n;
        let var = if xs.len() > 1 {
            super::Sum::of(xs.iter().map(|x| (x - mean).powi(2))) / (n - 1.0)
        } else {
            0.0
        };
        Some(Estimate {
            mean,
            stderr: (var / n).sqrt(),
            samples: xs.len(),
            dof: xs.len() - 1,
        })
    }

    pub fn scaled(self, f: f64) -> Estimate {
        Estimate {
            mean: self.mean * f,
            stderr: self.stderr * f.abs(),
            ..self
        }
    }
    /// Relative standard error.
    pub fn rel(&self) -> f64 {
        self.stderr / self.mean.abs()
    }
}

/// Drift of a quantity across the window: second half of each replica's batches minus its
/// first half, pooled.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Drift {
    pub difference: f64,
    pub stderr: f64,
    /// `|difference| > 3 stderr`.
    pub significant: bool,
}

/// Pooled batch values of one quantity over all replicas.
pub fn pooled(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Vec<f64> {
    recs.iter()
        .flat_map(|r| r.batches.iter().filter_map(&f))
        .collect()
}

/// The batch values of one quantity, replica by replica, in batch order.
pub fn per_replica(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Vec<Vec<f64>> {
    recs.iter()
        .map(|r| r.batches.iter().filter_map(&f).collect())
        .collect()
}

/// The reported estimate of a quantity from the batches of all replicas ([`ErrorRule`]).
pub fn estimate(
    recs: &[ReplicaRecord],
    rule: ErrorRule,
    f: impl Fn(&Batch) -> Option<f64>,
) -> Option<Estimate> {
    Estimate::of_replicas(&per_replica(recs, f), rule)
}

/// Lag-1 autocorrelation of consecutive batch values inside replicas: near 0 when batches
/// are long enough to be independent.
pub fn lag1_correlation(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Option<f64> {
    let all = pooled(recs, &f);
    let m = Estimate::unadjusted(&all)?.mean;
    let (mut num, mut den) = (0.0, 0.0);
    for r in recs {
        let xs: Vec<f64> = r.batches.iter().filter_map(&f).map(|x| x - m).collect();
        for w in xs.windows(2) {
            num += w[0] * w[1];
        }
        den += xs.iter().map(|x| x * x).sum::<f64>();
    }
    (den > 0.0).then(|| num / den)
}

/// The drift, a decision statistic like the automatic transient's (not a reported error bar):
/// each half's plain `sd / sqrt(values)` ([`Estimate::unadjusted`]). Correlated batches make it
/// smaller than the honest error, so the check errs towards warning; with the honest error it
/// missed the drift of near-smooth spheres (`r` growing 1.85-fold per batch: 2.6 instead of
/// 4.3 standard errors; tests/all/hard_cases.rs).
pub fn drift(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Option<Drift> {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for r in recs {
        let xs: Vec<f64> = r.batches.iter().filter_map(&f).collect();
        let h = xs.len() / 2;
        a.extend_from_slice(&xs[..h]);
        b.extend_from_slice(&xs[xs.len() - h..]);
    }
    let (ea, eb) = (Estimate::unadjusted(&a)?, Estimate::unadjusted(&b)?);
    if ea.samples < 2 || eb.samples < 2 {
        return None;
    }
    let d = eb.mean - ea.mean;
    let se = (ea.stderr.powi(2) + eb.stderr.powi(2)).sqrt();
    Some(Drift {
        difference: d,
        stderr: se,
        significant: d.abs() > 3.0 * se,
    })
}

/// Series point by point averaged over the replicas that reached it, then thinned to at most
/// `points` points.
pub fn mean_series(recs: &[ReplicaRecord], points: usize) -> Vec<SeriesPoint> {
    let len = recs.iter().map(|r| r.series.len()).min().unwrap_or(0);
    if len == 0 || points == 0 {
        return Vec::new();
    }
    let stride = len.div_ceil(points);
    let k = recs.len() as f64;
    let avg = |xs: &mut dyn Iterator<Item = Option<f64>>| -> Option<f64> {
        let v: Option<Vec<f64>> = xs.collect();
        v.map(|v| v.iter().sum::<f64>() / k)
    };
    (0..len)
        .step_by(stride)
        .map(|i| {
            let p = |f: &dyn Fn(&SeriesPoint) -> Option<f64>| {
                avg(&mut recs.iter().map(|r| f(&r.series[i])))
            };
            SeriesPoint {
                tau: p(&|s| Some(s.tau)).unwrap_or(0.0),
                collisions_pp: p(&|s| Some(s.collisions_pp)).unwrap_or(0.0),
                log10_t: p(&|s| Some(s.log10_t)).unwrap_or(0.0),
                log10_r_temp: p(&|s| s.log10_r_temp),
                r: p(&|s| s.r),
                a20: p(&|s| Some(s.a20)).unwrap_or(0.0),
                a02: p(&|s| s.a02),
                a11: p(&|s| s.a11),
                bbar: p(&|s| s.bbar),
            }
        })
        .collect()
}

/// MSD against lag averaged over replicas.
pub fn mean_msd_lag(recs: &[ReplicaRecord]) -> Vec<(f64, f64)> {
    mean_lag(recs, |r| &r.msd_lag)
}

/// A per-replica curve against lag (`msd_lag`, `vacf_lag`) averaged over the replicas that
/// have it.
pub fn mean_lag(
    recs: &[ReplicaRecord],
    f: impl Fn(&ReplicaRecord) -> &Vec<(f64, f64)>,
) -> Vec<(f64, f64)> {
    let with: Vec<&Vec<(f64, f64)>> = recs.iter().map(&f).filter(|l| !l.is_empty()).collect();
    let len = with.iter().map(|l| l.len()).min().unwrap_or(0);
    let k = with.len() as f64;
    (0..len)
        .map(|i| {
            let (t, x) = with
                .iter()
                .fold((0.0, 0.0), |a, l| (a.0 + l[i].0, a.1 + l[i].1));
            (t / k, x / k)
        })
        .collect()
}

/// Two quantities measured on the same batches: the pooled batch values of both, their
/// correlation coefficient, and the difference `a - b` with its standard error from the batch
/// differences (so from the measured covariance: `var(a - b) = var a + var b - 2 cov`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Paired {
    pub correlation: f64,
    pub difference: Estimate,
}

/// The paired batch values `(a, b)` of two quantities, replica by replica, where both are
/// defined.
fn pairs_per_replica(
    recs: &[ReplicaRecord],
    a: impl Fn(&Batch) -> Option<f64>,
    b: impl Fn(&Batch) -> Option<f64>,
) -> Vec<Vec<[f64; 2]>> {
    recs.iter()
        .map(|r| {
            r.batches
                .iter()
                .filter_map(|x| Some([a(x)?, b(x)?]))
                .collect()
        })
        .collect()
}

pub fn paired(
    recs: &[ReplicaRecord],
    rule: ErrorRule,
    a: impl Fn(&Batch) -> Option<f64>,
    b: impl Fn(&Batch) -> Option<f64>,
) -> Option<Paired> {
    let per = pairs_per_replica(recs, a, b);
    let pairs: Vec<[f64; 2]> = per.iter().flatten().copied().collect();
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let (ma, mb) = (
        pairs.iter().map(|p| p[0]).sum::<f64>() / n,
        pairs.iter().map(|p| p[1]).sum::<f64>() / n,
    );
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for [x, y] in &pairs {
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
        sab += (x - ma) * (y - mb);
    }
    let d: Vec<Vec<f64>> = per
        .iter()
        .map(|xs| xs.iter().map(|[x, y]| x - y).collect())
        .collect();
    Some(Paired {
        correlation: sab / (saa * sbb).sqrt(),
        difference: Estimate::of_replicas(&d, rule)?,
    })
}

/// The ratio `mean(a) / mean(b)` of two quantities measured on the same batches, with its
/// standard error to first order (the delta method, with the measured covariance of the two:
/// `(se/R)^2 = se_a^2/a^2 + se_b^2/b^2 - 2 cov_ab/(a b)`, the (co)variances of the means from
/// the groups of paired batch values of `rule`, and its Student-t margin). `D0/D` is one: both
/// diffusion coefficients come from the same segments.
pub fn ratio(
    recs: &[ReplicaRecord],
    rule: ErrorRule,
    a: impl Fn(&Batch) -> Option<f64>,
    b: impl Fn(&Batch) -> Option<f64>,
) -> Option<Estimate> {
    ratio_of_pairs(&pairs_per_replica(recs, a, b), rule)
}

/// [`ratio`] from the paired batch values `[a, b]`, replica by replica in batch order.
pub fn ratio_of_pairs(per: &[Vec<[f64; 2]>], rule: ErrorRule) -> Option<Estimate> {
    let GroupMoments {
        mean: m,
        cov: c,
        samples: n,
        dof,
    } = group_moments(per, rule)?;
    if n < 2 {
        return None;
    }
    let r = m[0] / m[1];
    let rel2 = c[0][0] / (m[0] * m[0]) + c[1][1] / (m[1] * m[1]) - 2.0 * c[0][1] / (m[0] * m[1]);
    Some(Estimate {
        mean: r,
        stderr: Estimate::reported(r * r * rel2, dof),
        samples: n,
        dof,
    })
}
