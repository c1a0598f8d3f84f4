//! The compiled-in matrix elements of the tracer bases (rough spheres to order 3, smooth ones to order 8), their binary format, and its writer.
//!
//! Building the highest orders takes seconds, so the elements are computed once, written to
//! `tracer_tables_rough.bin` and `tracer_tables_smooth.bin` beside this file and compiled in;
//! the engine falls back to computing them when a table does not match its basis.
//! Regenerate after any change to the basis or to the collision algebra with
//!
//! ```text
//! DSMC_WRITE_TRACER_TABLES=src cargo test --release -p dsmc-theory --lib write_tracer_tables -- --ignored
//! ```
//!
//! (a test runs in its crate's folder, `crates/theory`), and `tracer_tables::tests` checks a
//! sample of the compiled-in numbers, to the bit, against a fresh computation in every test run
//! (all of them: the ignored `all_embedded_elements_equal_a_fresh_computation`). Format
//! (little-endian): the magic line, `u32 n`, the basis as `n` records
//! `(structure, i, j, k)` of one byte each, `n` right-hand sides (5 `f64`), then the `n x n`
//! elements row by row, each `gram` (5 `f64`), `laplace` (5 `f64`) and, per weight, `u32` terms
//! of 5 exponent bytes and one `f64`.

use super::basis::{Structure, TrialFunction};
use super::moments::N_WEIGHTS;
use super::poly::{N_PAR, ParamPoly};
use super::sonine::Lin;
use super::tracer::Element;

const MAGIC: &[u8] = b"dsmc tracer tables 1\n";

/// The compiled-in table of the rough (or smooth) basis.
pub(super) fn embedded(smooth: bool) -> &'static [u8] {
    static ROUGH: &[u8] = include_bytes!("tracer_tables_rough.bin");
    static SMOOTH: &[u8] = include_bytes!("tracer_tables_smooth.bin");
    if smooth { SMOOTH } else { ROUGH }
}

/// File name of a table.
#[cfg(test)]
pub(super) fn file_name(smooth: bool) -> &'static str {
    if smooth {
        "tracer_tables_smooth.bin"
    } else {
        "tracer_tables_rough.bin"
    }
}

/// A decoded table.
pub(super) struct Decoded {
    pub size: usize,
    pub rhs: Vec<Lin>,
    pub elements: Vec<Element>,
}

fn structure_code(s: Structure) -> u8 {
    match s {
        Structure::C => 0,
        Structure::CrossW => 1,
        Structure::WDot => 2,
    }
}

/// Encodes a basis with its right-hand sides and elements (row-major).
#[cfg(test)]
pub(super) fn encode(basis: &[TrialFunction], rhs: &[Lin], elements: &[Element]) -> Vec<u8> {
    let mut out = MAGIC.to_vec();
    out.extend((basis.len() as u32).to_le_bytes());
    for f in basis {
        out.extend([structure_code(f.structure), f.i as u8, f.j as u8, f.k as u8]);
    }
    let lin = |out: &mut Vec<u8>, l: &Lin| l.iter().for_each(|v| out.extend(v.to_le_bytes()));
    for r in rhs {
        lin(&mut out, r);
    }
    for e in elements {
        lin(&mut out, &e.gram);
        lin(&mut out, &e.laplace);
        for p in &e.collision {
            out.extend((p.terms.len() as u32).to_le_bytes());
            for (exps, c) in &p.terms {
                out.extend(exps);
                out.extend(c.to_le_bytes());
            }
        }
    }
    out
}

struct Reader<'a> {
    bytes: &'a [u8],
}

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        if self.bytes.len() < n {
            return Err("tracer table: truncated".into());
        }
        let (head, rest) = self.bytes.split_at(n);
        self.bytes = rest;
        Ok(head)
    }
    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(
            self.take(4)?.try_into().map_err(|_| "u32")?,
        ))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(
            self.take(8)?.try_into().map_err(|_| "f64")?,
        ))
    }
    fn lin(&mut self) -> Result<Lin, String> {
        let mut l = [0.0; N_WEIGHTS];
        for v in &mut l {
            *v = self.f64()?;
        }
        Ok(l)
    }
}

/// Decodes a table whose basis is a prefix of `basis`; anything else is an error.
pub(super) fn decode(bytes: &[u8], basis: &[TrialFunction]) -> Result<Decoded, String> {
    let mut r = Reader { bytes };
    if r.take(MAGIC.len())? != MAGIC {
        return Err("tracer table: wrong magic line".into());
    }
    let size = r.u32()? as usize;
    if size > basis.len() {
        return Err(format!(
            "tracer table: {size} functions, the basis has {}",
            basis.len()
        ));
    }
    for f in &basis[..size] {
        let rec = r.take(4)?;
        if rec != [structure_code(f.structure), f.i as u8, f.j as u8, f.k as u8] {
            return Err(format!("tracer table: basis differs at {}", f.name()));
        }
    }
    let rhs = (0..size).map(|_| r.lin()).collect::<Result<Vec<_>, _>>()?;
    let mut elements = Vec::with_capacity(size * size);
    for _ in 0..size * size {
        let gram = r.lin()?;
        let laplace = r.lin()?;
        let mut collision = Vec::with_capacity(N_WEIGHTS);
        for _ in 0..N_WEIGHTS {
            let n = r.u32()? as usize;
            let mut terms = Vec::with_capacity(n);
            for _ in 0..n {
                let e: [u8; N_PAR] = r.take(N_PAR)?.try_into().map_err(|_| "exponents")?;
                terms.push((e, r.f64()?));
            }
            collision.push(ParamPoly { terms });
        }
        elements.push(Element {
            collision,
            gram,
            laplace,
        });
    }
    if !r.bytes.is_empty() {
        return Err("tracer table: trailing bytes".into());
    }
    Ok(Decoded {
        size,
        rhs,
        elements,
    })
}

#[cfg(test)]
mod tests {
    use super::super::basis;
    use super::super::tracer::{MAX_ORDER, MAX_ORDER_SMOOTH, Tables};
    use super::*;

    fn full_basis(smooth: bool) -> Vec<TrialFunction> {
        basis::up_to(if smooth { MAX_ORDER_SMOOTH } else { MAX_ORDER }, smooth)
    }

    /// The compiled-in tables hold the whole bases and decode.
    #[test]
    fn embedded_tables_match_the_bases() {
        for smooth in [false, true] {
            let b = full_basis(smooth);
            let d = decode(embedded(smooth), &b).expect("compiled-in tracer table");
            assert_eq!(
                d.size,
                b.len(),
                "regenerate {} (module docs)",
                file_name(smooth)
            );
        }
    }

    /// A sample of compiled-in elements (every element of orders 0 and 1, and some of the
    /// highest orders) equals a fresh computation to the bit.
    #[test]
    fn embedded_elements_equal_a_fresh_computation() {
        for (smooth, extra) in [
            (false, vec![(0, 12), (12, 0), (7, 9), (5, 20), (26, 1)]),
            (true, vec![(0, 8), (8, 8), (3, 6)]),
        ] {
            let b = full_basis(smooth);
            let d = decode(embedded(smooth), &b).unwrap();
            let n = d.size;
            let low = basis::sizes(1, smooth)[1];
            let mut sample: Vec<(usize, usize)> = (0..low)
                .flat_map(|a| (0..low).map(move |c| (a, c)))
                .collect();
            sample.extend(extra);
            for (a, c) in sample {
                let (fresh, rhs) = Tables::fresh_element(smooth, a, c);
                assert_eq!(
                    d.elements[a * n + c],
                    fresh,
                    "smooth {smooth}: element ({a}, {c})"
                );
                assert_eq!(d.rhs[a], rhs, "smooth {smooth}: rhs {a}");
            }
        }
    }

    /// Every compiled-in element against a fresh build (about 10 s: run after regenerating,
    /// `cargo test --release --lib all_embedded_elements -- --ignored`).
    #[test]
    #[ignore]
    fn all_embedded_elements_equal_a_fresh_computation() {
        for smooth in [false, true] {
            let b = full_basis(smooth);
            let d = decode(embedded(smooth), &b).unwrap();
            let (_, rhs, elements) = Tables::computed(smooth, d.size);
            assert_eq!(d.rhs, rhs, "smooth {smooth}");
            assert!(
                d.elements == elements,
                "smooth {smooth}: an element differs"
            );
        }
    }

    /// Writes both tables into the folder `DSMC_WRITE_TRACER_TABLES` (module docs); ignored
    /// unless asked for.
    #[test]
    #[ignore]
    fn write_tracer_tables() {
        let Ok(dir) = std::env::var("DSMC_WRITE_TRACER_TABLES") else {
            return;
        };
        for smooth in [false, true] {
            let size = full_basis(smooth).len();
            let (basis, rhs, elements) = Tables::computed(smooth, size);
            let path = std::path::Path::new(&dir).join(file_name(smooth));
            std::fs::write(&path, encode(&basis, &rhs, &elements)).unwrap();
            let back = decode(&std::fs::read(&path).unwrap(), &basis).unwrap();
            assert_eq!(back.elements, elements);
        }
    }
}
