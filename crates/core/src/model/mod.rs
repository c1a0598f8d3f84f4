//! Physics with no I/O: the material of the spheres, the rough-sphere collision rule and the
//! hard-sphere collision kernel shared by the DSMC and the MD engines.

mod collision;
mod intruder;
mod kernel;

pub use collision::{Material, MaterialError, collide_rough, collide_smooth, energy_loss};
pub use intruder::{IntruderMaterial, IntruderNoise};
pub use kernel::{sample_contact_direction, unit_orthonormal_pair};

/// What drives the gas: free cooling (the homogeneous cooling state) or white noise (the
/// thermostat's steady state). Scenes name it (`"mode"`); the accuracy study's tables are per
/// mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Mode {
    Hcs,
    Thermostat,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::Hcs => "hcs",
            Mode::Thermostat => "thermostat",
        }
    }
}

/// Three-vector helpers on plain arrays (no allocation, inlined in the hot loop).
pub mod vec3 {
    pub type V3 = [f64; 3];
    /// `[f(0), f(1), f(2)]`: `std::array::from_fn` for the hot loop. The standard one calls its
    /// closure through an adapter that the `release` build (no LTO) left as a call; with it,
    /// array `map` and `RngExt::sample` the default scene ran at 304 instead of 183 ns per
    /// collision (validation/README.md, "Build time").
    #[inline(always)]
    pub fn each<T>(mut f: impl FnMut(usize) -> T) -> [T; 3] {
        [f(0), f(1), f(2)]
    }
    #[inline(always)]
    pub fn dot(a: V3, b: V3) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }
    #[inline(always)]
    pub fn cross(a: V3, b: V3) -> V3 {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    }
    #[inline(always)]
    pub fn sub(a: V3, b: V3) -> V3 {
        [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
    }
    #[inline(always)]
    pub fn add(a: V3, b: V3) -> V3 {
        [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
    }
    #[inline(always)]
    pub fn scale(s: f64, a: V3) -> V3 {
        [s * a[0], s * a[1], s * a[2]]
    }
    #[inline(always)]
    pub fn norm2(a: V3) -> f64 {
        dot(a, a)
    }
}
