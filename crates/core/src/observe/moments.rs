//! Velocity and spin moments of the gas, and the temperatures and cumulants they give.
//!
//! Definitions (PHYSICS.md, eq. `eq:disfunc`), with `c^2 = 3 v^2 / (2 <v^2>)` and
//! `w*^2 = 3 s^2 / (2 <s^2>)` normalised by the instantaneous temperatures:
//! `a20 = (3/5) <v^4>/<v^2>^2 - 1`, `a02 = (3/5) <s^4>/<s^2>^2 - 1`,
//! `a11 = <v^2 s^2>/(<v^2><s^2>) - 1`, `bbar = (2/5) (3 <(v.s)^2> - <v^2 s^2>)/(<v^2><s^2>)`,
//! and `r = q <s^2>/<v^2>` (spins in velocity units, `R = q m <s^2>/3`).

use super::sum::Sum;

/// Moment sums of one group of particles (one cache block), compensated (Neumaier) so that
/// even 1e7 particles sum to full precision; groups are combined in [`MomentSums::combine`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BlockMoments {
    pub n: f64,
    pub v: [Sum; 3],
    pub v2: Sum,
    pub v4: Sum,
    pub s2: Sum,
    pub s4: Sum,
    pub v2s2: Sum,
    pub vs2: Sum,
}

impl BlockMoments {
    /// Translational moments only (smooth spheres).
    #[inline]
    pub fn add_v(&mut self, v: [f64; 3]) {
        let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        self.n += 1.0;
        for k in 0..3 {
            self.v[k].add(v[k]);
        }
        self.v2.add(v2);
        self.v4.add(v2 * v2);
    }
    #[inline]
    pub fn add_vs(&mut self, v: [f64; 3], s: [f64; 3]) {
        self.add_v(v);
        let v2 = v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
        let s2 = s[0] * s[0] + s[1] * s[1] + s[2] * s[2];
        let vs = v[0] * s[0] + v[1] * s[1] + v[2] * s[2];
        self.s2.add(s2);
        self.s4.add(s2 * s2);
        self.v2s2.add(v2 * s2);
        self.vs2.add(vs * vs);
    }
    /// Moments of whole arrays (spins may be empty).
    pub fn of_arrays(v: [&[f64]; 3], s: [&[f64]; 3]) -> Self {
        let mut m = BlockMoments::default();
        if s[0].is_empty() {
            for i in 0..v[0].len() {
                m.add_v([v[0][i], v[1][i], v[2][i]]);
            }
        } else {
            for i in 0..v[0].len() {
                m.add_vs([v[0][i], v[1][i], v[2][i]], [s[0][i], s[1][i], s[2][i]]);
            }
        }
        m
    }
}

/// Moments of the whole gas, summed over blocks with compensation.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MomentSums {
    pub n: f64,
    pub v: [f64; 3],
    pub v2: f64,
    pub v4: f64,
    pub s2: f64,
    pub s4: f64,
    pub v2s2: f64,
    pub vs2: f64,
}

impl MomentSums {
    pub fn combine<'a>(blocks: impl IntoIterator<Item = &'a BlockMoments>) -> Self {
        let mut acc = [Sum::default(); 10];
        for b in blocks {
            let xs = [
                Sum::exact(b.n),
                b.v[0],
                b.v[1],
                b.v[2],
                b.v2,
                b.v4,
                b.s2,
                b.s4,
                b.v2s2,
                b.vs2,
            ];
            for (a, x) in acc.iter_mut().zip(xs) {
                a.merge(x);
            }
        }
        let x: Vec<f64> = acc.iter().map(Sum::value).collect();
        MomentSums {
            n: x[0],
            v: [x[1], x[2], x[3]],
            v2: x[4],
            v4: x[5],
            s2: x[6],
            s4: x[7],
            v2s2: x[8],
            vs2: x[9],
        }
    }

    /// Temperatures and cumulants (m = 1 units; `q` converts spin energy to `R`). The mean
    /// velocity is subtracted from the second moment (it is zero up to round-off, pitfall 2).
    pub fn snapshot(&self, q: f64, spin: bool) -> Snapshot {
        let n = self.n;
        let vbar2 = (self.v[0].powi(2) + self.v[1].powi(2) + self.v[2].powi(2)) / (n * n);
        let mv2 = self.v2 / n - vbar2;
        let mv4 = self.v4 / n;
        let t = mv2 / 3.0;
        let a20 = 0.6 * mv4 / (mv2 * mv2) - 1.0;
        if !spin {
            return Snapshot { t, rot: None, a20 };
        }
        let ms2 = self.s2 / n;
        let rot = Rotational {
            r_temp: q * ms2 / 3.0,
            r: q * ms2 / mv2,
            a02: 0.6 * (self.s4 / n) / (ms2 * ms2) - 1.0,
            a11: (self.v2s2 / n) / (mv2 * ms2) - 1.0,
            bbar: 0.4 * (3.0 * self.vs2 / n - self.v2s2 / n) / (mv2 * ms2),
        };
        Snapshot {
            t,
            rot: Some(rot),
            a20,
        }
    }
}

/// The spin part of a snapshot (absent for smooth spheres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rotational {
    /// Rotational temperature `R` (internal units).
    pub r_temp: f64,
    pub r: f64,
    pub a02: f64,
    pub a11: f64,
    pub bbar: f64,
}

/// Temperatures and cumulants of the gas at one instant (internal units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Snapshot {
    pub t: f64,
    pub a20: f64,
    pub rot: Option<Rotational>,
}
