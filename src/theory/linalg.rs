//! Small dense linear solves (Gaussian elimination with partial pivoting) that report singular systems instead of returning wild numbers.

use super::TheoryError;

/// A pivot smaller than this fraction of the largest matrix entry marks the system singular:
/// the matrices here are at most 5x5 with entries of order one, so genuine solutions never come
/// near it, while a true singularity is hit only up to rounding.
const RELATIVE_PIVOT: f64 = 1e-11;

/// Solves `a x = b` for a square `n x n` matrix given row by row (`a.len() == n * n`).
pub fn solve(mut a: Vec<f64>, mut b: Vec<f64>, what: &str) -> Result<Vec<f64>, TheoryError> {
    let n = b.len();
    if a.len() != n * n {
        return Err(TheoryError::Singular { what: format!("{what}: matrix is not {n} x {n}") });
    }
    let scale = a.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !scale.is_finite() || b.iter().any(|v| !v.is_finite()) {
        return Err(TheoryError::Singular { what: format!("{what}: non-finite matrix elements") });
    }
    let singular = || TheoryError::Singular { what: format!("{what}: singular linear system") };
    if scale == 0.0 {
        return Err(singular());
    }
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))
            .unwrap_or(col);
        if a[pivot * n + col].abs() <= RELATIVE_PIVOT * scale {
            return Err(singular());
        }
        if pivot != col {
            for k in 0..n {
                a.swap(col * n + k, pivot * n + k);
            }
            b.swap(col, pivot);
        }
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
    Ok(x)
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
    }
}
