//! Estimators: means and standard errors from the batches of all replicas, drift of the
//! window, and down-sampled series averaged over replicas.

use super::record::{Batch, ReplicaRecord, SeriesPoint};
use serde::Serialize;

/// A measured quantity with one standard error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Estimate {
    pub mean: f64,
    pub stderr: f64,
    /// Number of batch values behind it.
    pub samples: usize,
}

impl Estimate {
    /// Mean and standard error of the mean of independent values (stderr is 0 for one value
    /// and the mean alone is then reported; callers flag it through `samples`).
    pub fn of(xs: &[f64]) -> Option<Estimate> {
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
        })
    }
    pub fn scaled(self, f: f64) -> Estimate {
        Estimate {
            mean: self.mean * f,
            stderr: self.stderr * f.abs(),
            samples: self.samples,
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

pub fn estimate(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Option<Estimate> {
    Estimate::of(&pooled(recs, f))
}

/// Lag-1 autocorrelation of consecutive batch values inside replicas: near 0 when batches
/// are long enough to be independent.
pub fn lag1_correlation(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Option<f64> {
    let all = pooled(recs, &f);
    let m = Estimate::of(&all)?.mean;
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

pub fn drift(recs: &[ReplicaRecord], f: impl Fn(&Batch) -> Option<f64>) -> Option<Drift> {
    let (mut a, mut b) = (Vec::new(), Vec::new());
    for r in recs {
        let xs: Vec<f64> = r.batches.iter().filter_map(&f).collect();
        let h = xs.len() / 2;
        a.extend_from_slice(&xs[..h]);
        b.extend_from_slice(&xs[xs.len() - h..]);
    }
    let (ea, eb) = (Estimate::of(&a)?, Estimate::of(&b)?);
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

pub fn paired(
    recs: &[ReplicaRecord],
    a: impl Fn(&Batch) -> Option<f64>,
    b: impl Fn(&Batch) -> Option<f64>,
) -> Option<Paired> {
    let pairs: Vec<(f64, f64)> = recs
        .iter()
        .flat_map(|r| r.batches.iter().filter_map(|x| Some((a(x)?, b(x)?))))
        .collect();
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let (ma, mb) = (
        pairs.iter().map(|p| p.0).sum::<f64>() / n,
        pairs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for (x, y) in &pairs {
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
        sab += (x - ma) * (y - mb);
    }
    let d: Vec<f64> = pairs.iter().map(|(x, y)| x - y).collect();
    Some(Paired {
        correlation: sab / (saa * sbb).sqrt(),
        difference: Estimate::of(&d)?,
    })
}

/// The ratio `mean(a) / mean(b)` of two quantities measured on the same batches, with its
/// standard error to first order (the delta method, with the measured covariance of the two:
/// `(se/R)^2 = se_a^2/a^2 + se_b^2/b^2 - 2 cov_ab/(a b)`, the covariance of the means from the
/// paired batch values). `D0/D` is one: both diffusion coefficients come from the same segments.
pub fn ratio(
    recs: &[ReplicaRecord],
    a: impl Fn(&Batch) -> Option<f64>,
    b: impl Fn(&Batch) -> Option<f64>,
) -> Option<Estimate> {
    let pairs: Vec<(f64, f64)> = recs
        .iter()
        .flat_map(|r| r.batches.iter().filter_map(|x| Some((a(x)?, b(x)?))))
        .collect();
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let ma = super::Sum::of(pairs.iter().map(|p| p.0)) / n;
    let mb = super::Sum::of(pairs.iter().map(|p| p.1)) / n;
    let (mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0);
    for (x, y) in &pairs {
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
        sab += (x - ma) * (y - mb);
    }
    // variances and covariance of the means
    let k = n * (n - 1.0);
    let (va, vb, cab) = (saa / k, sbb / k, sab / k);
    let r = ma / mb;
    let rel2 = va / (ma * ma) + vb / (mb * mb) - 2.0 * cab / (ma * mb);
    Some(Estimate {
        mean: r,
        stderr: r.abs() * rel2.max(0.0).sqrt(),
        samples: pairs.len(),
    })
}
