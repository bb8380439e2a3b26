//! Continuous algebraic Riccati equation (CARE), for the LQR of MODEL.md [I-11]:
//!
//!   Aᵀ X + X A − X B R⁻¹ Bᵀ X + Q = 0,   X = Xᵀ ⪰ 0 stabilising
//!
//! solved by the matrix sign function of the Hamiltonian (Roberts 1971; Byers 1987,
//! "Solving the algebraic Riccati equation with the matrix sign function", Linear
//! Algebra Appl. 85):
//!
//!   H = [[A, −B R⁻¹ Bᵀ], [−Q, −Aᵀ]],   W = sign(H)
//!   Z_{k+1} = (Z_k / c_k + c_k Z_k⁻¹) / 2,  c_k = |det Z_k|^{1/2n}  (determinant scaling)
//!   [W12; W22 + I] X = −[W11 + I; W21]     (least squares, 2n × n)
//!
//! Off the hot path (dynamic matrices, allocation allowed): it runs once when an LQR
//! controller is built.

use nalgebra::DMatrix;

/// The CARE could not be solved.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CareError {
    /// The matrices do not have compatible shapes.
    #[error("CARE: incompatible shapes (A {a:?}, B {b:?}, Q {q:?}, R {r:?})")]
    Shape {
        /// A's shape.
        a: (usize, usize),
        /// B's shape.
        b: (usize, usize),
        /// Q's shape.
        q: (usize, usize),
        /// R's shape.
        r: (usize, usize),
    },
    /// R is singular or the sign iteration met a singular matrix (H has eigenvalues
    /// on the imaginary axis: (A, B) not stabilisable or (A, Q) not detectable).
    #[error("CARE: singular matrix in the sign iteration (no stabilising solution)")]
    Singular,
    /// The iteration did not converge.
    #[error("CARE: sign iteration did not converge after {0} iterations")]
    NoConvergence(usize),
    /// The solution does not satisfy the equation to the required accuracy.
    #[error("CARE: residual {0:e} too large")]
    Residual(f64),
}

/// Solves the CARE for the stabilising X.
#[allow(non_snake_case)]
pub fn solve_care(
    A: &DMatrix<f64>,
    B: &DMatrix<f64>,
    Q: &DMatrix<f64>,
    R: &DMatrix<f64>,
) -> Result<DMatrix<f64>, CareError> {
    let n = A.nrows();
    let m = B.ncols();
    if A.ncols() != n || B.nrows() != n || Q.shape() != (n, n) || R.shape() != (m, m) {
        return Err(CareError::Shape { a: A.shape(), b: B.shape(), q: Q.shape(), r: R.shape() });
    }
    let R_inv = R.clone().try_inverse().ok_or(CareError::Singular)?;
    let S = B * &R_inv * B.transpose();
    let mut H = DMatrix::zeros(2 * n, 2 * n);
    H.view_mut((0, 0), (n, n)).copy_from(A);
    H.view_mut((0, n), (n, n)).copy_from(&(-&S));
    H.view_mut((n, 0), (n, n)).copy_from(&(-Q));
    H.view_mut((n, n), (n, n)).copy_from(&(-A.transpose()));

    const MAX_ITER: usize = 100;
    let mut Z = H;
    let mut converged = false;
    for _ in 0..MAX_ITER {
        let det = Z.determinant();
        if !det.is_finite() || det == 0.0 {
            return Err(CareError::Singular);
        }
        let c = det.abs().powf(1.0 / (2 * n) as f64);
        let Z_inv = Z.clone().try_inverse().ok_or(CareError::Singular)?;
        let next = (&Z / c + &Z_inv * c) * 0.5;
        let change = (&next - &Z).norm() / next.norm();
        Z = next;
        if change < 1e-13 {
            converged = true;
            break;
        }
    }
    if !converged {
        return Err(CareError::NoConvergence(MAX_ITER));
    }
    let I = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&Z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n)).copy_from(&(Z.view((n, n), (n, n)) + &I));
    let mut rhs = DMatrix::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(Z.view((0, 0), (n, n)) + &I)));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-Z.view((n, 0), (n, n))));
    let X = lhs.svd(true, true).solve(&rhs, 1e-14).map_err(|_| CareError::Singular)?;
    let X = (&X + X.transpose()) * 0.5;
    let residual = (A.transpose() * &X + &X * A - &X * &S * &X + Q).norm();
    let scale = 1.0 + Q.norm() + (&X * &S * &X).norm();
    if !residual.is_finite() || residual > 1e-8 * scale {
        return Err(CareError::Residual(residual));
    }
    Ok(X)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Scalar: 2aX − X² b²/r + q = 0 → X = (a r + √(a² r² + b² q r)) / b².
    #[test]
    fn scalar_care_has_the_closed_form_solution() {
        for (a, b, q, r) in [(1.0, 1.0, 1.0, 1.0), (-2.0, 0.5, 3.0, 0.1), (0.3, 2.0, 10.0, 4.0)] {
            let x = solve_care(
                &DMatrix::from_element(1, 1, a),
                &DMatrix::from_element(1, 1, b),
                &DMatrix::from_element(1, 1, q),
                &DMatrix::from_element(1, 1, r),
            )
            .unwrap()[(0, 0)];
            let expect = (a * r + (a * a * r * r + b * b * q * r).sqrt()) / (b * b);
            assert!((x - expect).abs() < 1e-10 * expect, "{x} vs {expect}");
        }
    }

    /// Double integrator ẍ = u with Q = diag(q1, q2), R = r:
    /// X = [[x2 x3 / r, x2], [x2, x3]], x2 = √(q1 r), x3 = √(r (q2 + 2 x2)),
    /// so K = [√(q1/r), √((q2 + 2√(q1 r))/r)].
    #[test]
    fn double_integrator_care_has_the_closed_form_solution() {
        let (q1, q2, r) = (2000.0, 2.0, 0.1);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::from_row_slice(2, 2, &[q1, 0.0, 0.0, q2]);
        let x = solve_care(&a, &b, &q, &DMatrix::from_element(1, 1, r)).unwrap();
        let x2 = (q1 * r).sqrt();
        let x3 = (r * (q2 + 2.0 * x2)).sqrt();
        let expect = DMatrix::from_row_slice(2, 2, &[x2 * x3 / r, x2, x2, x3]);
        assert!((&x - &expect).amax() < 1e-9 * expect.amax(), "{x} vs {expect}");
    }

    #[test]
    fn an_unstabilisable_system_is_refused() {
        // ẋ = x with no input: unstable and not stabilisable.
        let r = solve_care(
            &DMatrix::from_element(1, 1, 1.0),
            &DMatrix::from_element(1, 1, 0.0),
            &DMatrix::from_element(1, 1, 1.0),
            &DMatrix::from_element(1, 1, 1.0),
        );
        assert!(r.is_err(), "{r:?}");
    }
}
