//! The hard-sphere collision kernel: a colliding pair's contact direction `e` has density
//! proportional to `|v12 . e|` on the approaching hemisphere `v12 . e < 0`.

use super::vec3::{V3, scale};
use crate::rng::disc_coordinate;
use rand::Rng;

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
/// Cosine-weighted hemisphere sampling without trigonometry: if `u` is uniform on the unit
/// sphere, `(u - n)/|u - n|` has density `|n . e| / pi` on the hemisphere `n . e < 0`
/// (the sphere through the origin tangent to the plane `n . e = 0`). `u` is drawn by
/// Marsaglia's (1972) disc method, both disc coordinates from one 64-bit word (32 bits each:
/// the direction is resolved to 2^-31, far below anything a collision rule can tell). The
/// direction is `(g u - v12)/|g u - v12|`, the same vector without first dividing `v12` by `g`
/// (one division less on the collision's critical path). The returned `e` always satisfies
/// `v12 . e <= 0` (pitfall 8: the tangential rule is odd in `e`).
#[inline(always)]
pub fn sample_contact_direction<R: Rng + ?Sized>(rng: &mut R, v12: V3, g: f64) -> V3 {
    // beyond 1e150, |g u - v12|^2 could overflow: the same direction from v12 / g (exactly the
    // unscaled arithmetic below that)
    let (v12, g) = if g > 1e150 {
        (scale(1.0 / g, v12), 1.0)
    } else {
        (v12, g)
    };
    loop {
        let (a, b) = loop {
            let w = rng.next_u64();
            let a = disc_coordinate(w >> 32);
            let b = disc_coordinate(w & 0xFFFF_FFFF);
            if a * a + b * b < 1.0 {
                break (a, b);
            }
        };
        let s = a * a + b * b;
        let f = 2.0 * (1.0 - s).sqrt() * g;
        let d = [a * f - v12[0], b * f - v12[1], (1.0 - 2.0 * s) * g - v12[2]];
        let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
        // |g u - v12| = 0 only when u = v12 / g, a null event; the guard keeps rounding away
        // from 0/0. A non-finite v12 (or g = 0) gives a non-finite e at once (the caller's
        // guard reports it) rather than a loop that never ends.
        if d2 > 1e-24 * (g * g) || !(g > 0.0 && g.is_finite()) || d2.is_nan() {
            return scale(1.0 / d2.sqrt(), d);
        }
    }
}
