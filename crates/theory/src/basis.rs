//! The trial functions of the tagged particle's Galerkin problem, grown systematically by order.
//!
//! The solution `h(c, w)` of `-L h = c` is a polar vector field of the polar velocity `c` and the
//! axial spin `w`. Every such field (odd under `c -> -c`, covariant under rotations and
//! reflections) is `c f1 + w (c.w) f2 + (c x w) f3` with `f1, f2, f3` scalar functions of the
//! three invariants `c^2`, `w^2`, `(c.w)^2` (`c.w` itself is a pseudoscalar). The basis is the
//! three *structures* `c`, `c x w`, `w (c.w)` times the scalar monomials
//! `c^(2i) w^(2j) (c.w)^(2k)`; a function of total polynomial degree `d` (in `c` and `w`
//! together) belongs to **order** `d / 2` (integer division), so that
//!
//! | order | new functions | size |
//! |---|---|---|
//! | 0 | `c` | 1 |
//! | 1 | `c x w`, `w (c.w)`, `c w^2`, `c c^2` (the five-function basis of wave 1) | 5 |
//! | 2 | degree 4 and 5 | 13 |
//! | 3 | degree 6 and 7 | 27 |
//!
//! Monomials instead of Sonine polynomials span the same spaces; the solver orthonormalises
//! them (see [`super::tracer`]). For smooth spheres (`beta = -1`) the spin never changes and
//! decouples: the basis is `c c^(2i)` alone, one function per order.
//! Each function is homogeneous, of degree `d_c` in `c` and `d_w` in `w` (the HCS rescaling
//! drift multiplies it by `(d_c zeta~ + d_w zeta~_R)/2`).

use super::poly::{Poly, V3};

/// The vector part of a trial function.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Structure {
    /// `c`
    C,
    /// `c x w`
    CrossW,
    /// `w (c.w)`
    WDot,
}

impl Structure {
    const ALL: [Structure; 3] = [Structure::C, Structure::CrossW, Structure::WDot];

    /// Degrees in `c` and in `w`.
    fn degrees(self) -> (u32, u32) {
        match self {
            Structure::C => (1, 0),
            Structure::CrossW => (1, 1),
            Structure::WDot => (1, 2),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Structure::C => "c",
            Structure::CrossW => "c x w",
            Structure::WDot => "w (c.w)",
        }
    }
}

/// One trial function `structure * c^(2i) w^(2j) (c.w)^(2k)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TrialFunction {
    pub structure: Structure,
    pub i: u32,
    pub j: u32,
    pub k: u32,
}

impl TrialFunction {
    /// Degrees in `c` and in `w`.
    pub fn degrees(&self) -> (u32, u32) {
        let (sc, sw) = self.structure.degrees();
        (sc + 2 * self.i + 2 * self.k, sw + 2 * self.j + 2 * self.k)
    }

    /// Total polynomial degree.
    pub fn degree(&self) -> u32 {
        let (dc, dw) = self.degrees();
        dc + dw
    }

    /// The order the function enters the basis at.
    pub fn order(&self) -> usize {
        (self.degree() / 2) as usize
    }

    /// The function of a particle with reduced velocity `c` and spin `w`, as polynomials.
    pub fn eval(&self, c: &V3, w: &V3) -> V3 {
        let vector = match self.structure {
            Structure::C => c.clone(),
            Structure::CrossW => c.cross(w),
            Structure::WDot => w.times(&c.dot(w)),
        };
        let (c2, w2, cw) = (c.norm2(), w.norm2(), c.dot(w));
        let cw2 = &cw * &cw;
        let pow = |p: &Poly, n: u32| (0..n).fold(Poly::constant(1.0), |acc, _| &acc * p);
        let scalar = &(&pow(&c2, self.i) * &pow(&w2, self.j)) * &pow(&cw2, self.k);
        vector.times(&scalar)
    }

    /// A short formula, e.g. `c x w c^2 (c.w)^2`.
    pub fn name(&self) -> String {
        let mut s = self.structure.name().to_string();
        for (n, base) in [(self.i, "c"), (self.j, "w")] {
            if n > 0 {
                s.push_str(&format!(" {base}^{}", 2 * n));
            }
        }
        if self.k > 0 {
            s.push_str(&format!(" (c.w)^{}", 2 * self.k));
        }
        s
    }
}

/// The basis up to and including `order`, sorted by order (so that every order's basis is a
/// prefix of the next one's). Within order 1 the functions come in the order of the
/// five-function basis of wave 1 (`c, c x w, w (c.w), c w^2, c c^2`).
pub fn up_to(order: usize, smooth: bool) -> Vec<TrialFunction> {
    let mut out = Vec::new();
    for n in 0..=order {
        let mut this: Vec<TrialFunction> = Vec::new();
        let d_max = 2 * n as u32 + 1;
        for structure in Structure::ALL {
            if smooth && structure != Structure::C {
                continue;
            }
            let (sc, sw) = structure.degrees();
            let rest = d_max.saturating_sub(sc + sw) / 2;
            for k in 0..=rest / 2 {
                for j in 0..=rest - 2 * k {
                    for i in 0..=rest - 2 * k - j {
                        if smooth && (j > 0 || k > 0) {
                            continue;
                        }
                        let f = TrialFunction { structure, i, j, k };
                        if f.order() == n {
                            this.push(f);
                        }
                    }
                }
            }
        }
        // a fixed order inside an order: by degree, then the spin-carrying structures first
        // and the higher powers of w first (which puts order 1 in the five-function basis's order)
        let rank = |s: Structure| match s {
            Structure::WDot => 0,
            Structure::CrossW => 1,
            Structure::C => 2,
        };
        this.sort_by_key(|f| {
            (
                f.degree(),
                rank(f.structure),
                std::cmp::Reverse(f.j),
                std::cmp::Reverse(f.k),
            )
        });
        out.extend(this);
    }
    out
}

/// Number of functions up to each order (`sizes(order)[n]` = basis size at order `n`).
pub fn sizes(order: usize, smooth: bool) -> Vec<usize> {
    let b = up_to(order, smooth);
    (0..=order)
        .map(|n| b.iter().filter(|f| f.order() <= n).count())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn orders_grow_as_documented() {
        assert_eq!(sizes(3, false), vec![1, 5, 13, 27]);
        assert_eq!(sizes(4, true), vec![1, 2, 3, 4, 5]);
    }

    /// Order 1 is the five-function basis of wave 1, in its order.
    #[test]
    fn order_one_is_the_five_function_basis() {
        let names: Vec<String> = up_to(1, false).iter().map(|f| f.name()).collect();
        assert_eq!(names, ["c", "c x w", "w (c.w)", "c w^2", "c c^2"]);
    }

    #[test]
    fn no_function_twice() {
        let b = up_to(4, false);
        for (n, f) in b.iter().enumerate() {
            assert!(!b[..n].contains(f), "{} twice", f.name());
        }
    }
}
