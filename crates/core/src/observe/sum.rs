//! Compensated (Neumaier) summation, so that sums over 1e7 particles keep full precision.

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sum {
    hi: f64,
    lo: f64,
}

impl Sum {
    #[inline]
    pub fn add(&mut self, x: f64) {
        let t = self.hi + x;
        if self.hi.abs() >= x.abs() {
            self.lo += (self.hi - t) + x;
        } else {
            self.lo += (x - t) + self.hi;
        }
        self.hi = t;
    }
    /// Adds another compensated sum, keeping both parts.
    #[inline]
    pub fn merge(&mut self, other: Sum) {
        self.add(other.hi);
        self.lo += other.lo;
    }
    /// A sum holding exactly `x`.
    pub fn exact(x: f64) -> Sum {
        Sum { hi: x, lo: 0.0 }
    }
    pub fn value(&self) -> f64 {
        self.hi + self.lo
    }
    pub fn of(xs: impl IntoIterator<Item = f64>) -> f64 {
        let mut s = Sum::default();
        xs.into_iter().for_each(|x| s.add(x));
        s.value()
    }
}
