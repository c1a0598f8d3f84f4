//! The hard-sphere collision kernel: a colliding pair's contact direction `e` has density
//! proportional to `|v12 . e|` on the approaching hemisphere `v12 . e < 0`.

use super::vec3::{scale, V3};
use rand::{Rng, RngExt};

/// Two unit vectors `a, b` completing the unit vector `n` to an orthonormal basis (Frisvad's
/// branch-free construction, with the sign fix of Duff et al. 2017 for `n_z < 0`).
#[inline(always)]
pub fn unit_orthonormal_pair(n: V3) -> (V3, V3) {
    let sign = 1.0f64.copysign(n[2]);
    let a = -1.0 / (sign + n[2]);
    let b = n[0] * n[1] * a;
    (
        [1.0 + sign * n[0] * n[0] * a, sign * b, -sign * n[0]],
        [b, sign + n[1] * n[1] * a, -n[1]],
    )
}

/// Contact direction for a pair with relative velocity `v12` of length `g > 0`.
///
/// With `theta` the angle between `-e` and `v12`, the density `|cos theta|` on the hemisphere
/// makes `cos^2 theta` uniform on `[0, 1)`, so `cos theta = sqrt(U)`; the azimuth is uniform.
/// The returned `e` always satisfies `v12 . e <= 0` (pitfall 8: the tangential rule is odd in `e`).
#[inline(always)]
pub fn sample_contact_direction<R: Rng + ?Sized>(rng: &mut R, v12: V3, g: f64) -> V3 {
    let n = scale(1.0 / g, v12);
    let u: f64 = rng.random();
    let cos_t = u.sqrt();
    let sin_t = (1.0 - u).sqrt();
    let phi = std::f64::consts::TAU * rng.random::<f64>();
    let (sp, cp) = phi.sin_cos();
    let (a, b) = unit_orthonormal_pair(n);
    let (ta, tb) = (sin_t * cp, sin_t * sp);
    [
        -cos_t * n[0] + ta * a[0] + tb * b[0],
        -cos_t * n[1] + ta * a[1] + tb * b[1],
        -cos_t * n[2] + ta * a[2] + tb * b[2],
    ]
}
