//! Particle state as struct-of-arrays, holding only the arrays the scene needs.

/// Velocities (always), spins in velocity units `s = (sigma/2) w` (only for rough spheres) and
/// tracer displacement data (only when diffusion is measured). Lengths are all `n` or 0.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gas {
    pub v: [Vec<f64>; 3],
    pub s: [Vec<f64>; 3],
    /// Displacement since the start of the current MSD segment (within a step, while the
    /// collisions run, it is held as `x - v t`: see `dsmc::block`).
    pub x: [Vec<f64>; 3],
    /// Displacement over the previous MSD segment.
    pub p: [Vec<f64>; 3],
    /// Velocity at the start of the current MSD segment (the origin of the velocity
    /// autocorrelation; only when it is measured). It travels with the particle like `x`, `p`.
    #[serde(default)]
    pub u: [Vec<f64>; 3],
}

/// `n` zeros, every page of them written once: a zeroed allocation is otherwise mapped lazily
/// and its first writes, in the first steps, pay the kernel's page faults (about 0.3 s per GB
/// here), which belong to building the state, not to the stepping.
fn zeros(n: usize) -> Vec<f64> {
    let mut a = vec![0.0; n];
    for i in (0..n).step_by(512) {
        // SAFETY: `i < n`; a volatile write so that it is not elided as storing a known zero
        unsafe { std::ptr::write_volatile(a.as_mut_ptr().add(i), 0.0) };
    }
    a
}

impl Gas {
    pub fn new(n: usize, spin: bool, track: bool) -> Self {
        Gas::with_vacf(n, spin, track, false)
    }
    /// [`Gas::new`], with the velocity-autocorrelation origins `u` when `vacf` (and `track`).
    pub fn with_vacf(n: usize, spin: bool, track: bool, vacf: bool) -> Self {
        let arr = |on: bool| -> [Vec<f64>; 3] {
            let len = if on { n } else { 0 };
            [zeros(len), zeros(len), zeros(len)]
        };
        Gas {
            v: arr(true),
            s: arr(spin),
            x: arr(track),
            p: arr(track),
            u: arr(track && vacf),
        }
    }
    pub fn len(&self) -> usize {
        self.v[0].len()
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Whether every array has the length of `n` particles with (without) spins and tracking,
    /// as the stepping reads them: `n` for velocities, and `n` or 0 for the rest.
    pub fn is_shaped(&self, n: usize, spin: bool, track: bool) -> bool {
        let all = |a: &[Vec<f64>; 3], on: bool| a.iter().all(|x| x.len() == if on { n } else { 0 });
        all(&self.v, true) && all(&self.s, spin) && all(&self.x, track) && all(&self.p, track)
    }
    /// Whether the velocity-autocorrelation origins are carried, at full length.
    pub fn has_vacf(&self) -> bool {
        self.u.iter().all(|a| a.len() == self.len()) && !self.u[0].is_empty()
    }
    pub fn has_spin(&self) -> bool {
        !self.s[0].is_empty()
    }
    pub fn is_tracked(&self) -> bool {
        !self.x[0].is_empty()
    }
    /// Bytes of particle data held (what the memory figures of validation/README.md count).
    pub fn bytes(&self) -> usize {
        let arrays = 3
            + 3 * (self.has_spin() as usize)
            + 6 * (self.is_tracked() as usize)
            + 3 * (!self.u[0].is_empty() as usize);
        arrays * self.len() * std::mem::size_of::<f64>()
    }
}
