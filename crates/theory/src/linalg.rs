//! Small dense linear solves (Gaussian elimination with partial pivoting) that report singular systems instead of returning wild numbers.

use super::TheoryError;

/// After row equilibration (largest entry of every row 1), a pivot below this marks the system
/// singular: the matrices here are at most 5x5, so well-posed systems never come near it, while
/// a true singularity is hit only up to rounding.
const RELATIVE_PIVOT: f64 = 1e-11;

/// Solves `a x = b` for a square `n x n` matrix given row by row (`a.len() == n * n`).
pub fn solve(a: Vec<f64>, b: Vec<f64>, what: &str) -> Result<Vec<f64>, TheoryError> {
    solve_with_det_sign(a, b, what).map(|(x, _)| x)
}

/// [`solve`], also returning the sign of `det a` (+1 or -1): a sign change between two
/// parameter values reveals a singularity between them.
pub fn solve_with_det_sign(
    mut a: Vec<f64>,
    mut b: Vec<f64>,
    what: &str,
) -> Result<(Vec<f64>, f64), TheoryError> {
    let n = b.len();
    if a.len() != n * n {
        return Err(TheoryError::Singular {
            what: format!("{what}: matrix is not {n} x {n}"),
        });
    }
    if a.iter().chain(&b).any(|v| !v.is_finite()) {
        return Err(TheoryError::Singular {
            what: format!("{what}: non-finite matrix elements"),
        });
    }
    let singular = || TheoryError::Singular {
        what: format!("{what}: singular linear system"),
    };
    // Equilibrate the rows (each equation may be scaled at will): the balances mix terms of
    // very different size near the smooth limit, and the pivot test must not mistake a small
    // row for a singular one.
    for row in 0..n {
        let m = a[row * n..(row + 1) * n]
            .iter()
            .fold(0.0f64, |m, v| m.max(v.abs()));
        if m == 0.0 {
            return Err(singular());
        }
        a[row * n..(row + 1) * n].iter_mut().for_each(|v| *v /= m);
        b[row] /= m;
    }
    let mut det_sign = 1.0;
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))
            .unwrap_or(col);
        if a[pivot * n + col].abs() <= RELATIVE_PIVOT {
            return Err(singular());
        }
        if pivot != col {
            for k in 0..n {
                a.swap(col * n + k, pivot * n + k);
            }
            b.swap(col, pivot);
            det_sign = -det_sign;
        }
        det_sign *= a[col * n + col].signum();
        for row in col + 1..n {
            let f = a[row * n + col] / a[col * n + col];
            for k in col..n {
                a[row * n + k] -= f * a[col * n + k];
            }
            b[row] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for row in (0..n).rev() {
        let s: f64 = (row + 1..n).map(|k| a[row * n + k] * x[k]).sum();
        x[row] = (b[row] - s) / a[row * n + row];
    }
    Ok((x, det_sign))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn solves_and_detects_singular() {
        let x = solve(vec![0.0, 2.0, 1.0, 1.0], vec![4.0, 3.0], "t").unwrap();
        assert!((x[0] - 1.0).abs() < 1e-15 && (x[1] - 2.0).abs() < 1e-15);
        assert!(matches!(
            solve(vec![1.0, 2.0, 2.0, 4.0], vec![1.0, 1.0], "t"),
            Err(TheoryError::Singular { .. })
        ));
        assert!(solve(vec![f64::NAN], vec![1.0], "t").is_err());
        // det [[0, 2], [1, 1]] = -2, det [[2, 0], [0, 3]] = 6
        assert_eq!(
            solve_with_det_sign(vec![0.0, 2.0, 1.0, 1.0], vec![1.0, 1.0], "t")
                .unwrap()
                .1,
            -1.0
        );
        assert_eq!(
            solve_with_det_sign(vec![2.0, 0.0, 0.0, 3.0], vec![1.0, 1.0], "t")
                .unwrap()
                .1,
            1.0
        );
    }
}
