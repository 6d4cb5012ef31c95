//! Natural frequencies and mode shapes of a [`LinearizedModel`] (`docs/model.md` Eq. 7):
//! `(K - w_i^2 M) p_i = 0`, a generalized symmetric eigenproblem reduced to a standard one by a
//! Cholesky factor (Golub & Van Loan, *Matrix Computations*, 4th ed., section 8.7.2). For a grounded
//! model (K positive definite) the factor is the one of K, `K = L L'`,
//! `L^-1 M L^-T y = mu y`, `w^2 = 1 / mu`, `p = L^-T y / sqrt(mu)`: the absolute error of `mu` is
//! about `eps mu_max = eps / w_min^2`, so the low modes that matter at the tool keep full relative
//! accuracy even beside very stiff local modes of flexible links (the Cholesky factor of M, the
//! textbook choice, loses `eps w_max^2 / w_min^2`, 1e-3 on a flexible GP225 model). Models with a
//! singular K (rigid-body modes) use the factor of M ([`crate::sparse_eigen::dense_generalized_eigen`]).
//! Either way the shapes are M-orthonormal (`P' M P = 1`, `P' K P = diag(w^2)`).
//!
//! Per mode it also reports:
//! - the modal damping ratio `zeta_i = p_i' C p_i / (2 w_i)` (exact for classically damped models,
//!   the usual first-order estimate for light non-proportional damping);
//! - the tool-point shape `D p_i` [m per unit modal amplitude, sqrt(kg) m] (how the mode moves the
//!   tool in the robot base);
//! - its share of the static tool compliance, `|D p_i|^2 / w_i^2 / trace(D K^-1 D')` (the modal
//!   expansion `D K^-1 D' = sum_i (D p_i)(D p_i)' / w_i^2` makes the shares add up to 1 for a
//!   grounded model), which says which modes matter at the tool.

use crate::linearized_model::{LinearizedModel, ModelError};
use crate::sparse_eigen::dense_generalized_eigen;
use nalgebra::{DMatrix, Vector3};
use std::fmt;

/// Why the modal analysis failed.
#[derive(Debug, Clone, PartialEq)]
pub enum ModalError {
    /// The model is malformed.
    Model(ModelError),
    /// The mass matrix is not positive definite (or the eigen-solution failed).
    Eigen(String),
}

impl fmt::Display for ModalError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModalError::Model(e) => write!(f, "{e}"),
            ModalError::Eigen(s) => write!(f, "modal analysis: {s}"),
        }
    }
}

impl std::error::Error for ModalError {}

/// The modes of a model, ascending in frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct ModalAnalysis {
    /// Undamped natural frequencies [Hz] (0 for rigid-body modes).
    pub frequencies_hz: Vec<f64>,
    /// Modal damping ratios `p' C p / (2 w)` [-] (NaN for rigid-body modes).
    pub damping_ratios: Vec<f64>,
    /// Mode shapes, one M-normalised column per mode (n x n).
    pub shapes: DMatrix<f64>,
    /// Tool translation of each mode `D p_i` [m per unit modal amplitude].
    pub tool_shapes: Vec<Vector3<f64>>,
    /// Share of each mode in the static tool compliance `trace(D K^-1 D')` [-] (NaN for
    /// rigid-body modes).
    pub compliance_share: Vec<f64>,
}

/// Eq. 7 on `model` (see the module documentation).
pub fn modal_analysis(model: &LinearizedModel) -> Result<ModalAnalysis, ModalError> {
    model.validate().map_err(ModalError::Model)?;
    // grounded: every mode is elastic; otherwise eigenvalues below round-off of the largest are
    // rigid-body modes
    let (lambda, shapes, tiny) = match stiffness_factor_eigen(&model.stiffness, &model.mass) {
        Some((l, p)) => (l, p, 0.0),
        None => {
            let (l, p) = dense_generalized_eigen(&model.stiffness, &model.mass).map_err(|e| ModalError::Eigen(e.to_string()))?;
            let tiny = 1e-12 * l.iter().fold(0.0f64, |a, &v| a.max(v.abs()));
            (l, p, tiny)
        }
    };
    let n = model.n_dof();
    let mut frequencies_hz = Vec::with_capacity(n);
    let mut damping_ratios = Vec::with_capacity(n);
    let mut tool_shapes = Vec::with_capacity(n);
    let mut flex = Vec::with_capacity(n);
    for (i, &l) in lambda.iter().enumerate() {
        let p = shapes.column(i);
        let w = if l > tiny { l.sqrt() } else { 0.0 };
        frequencies_hz.push(w / (2.0 * std::f64::consts::PI));
        let cp = (p.transpose() * &model.damping * p)[(0, 0)];
        damping_ratios.push(if w > 0.0 { cp / (2.0 * w) } else { f64::NAN });
        let d = &model.tool_map * p;
        let dv = Vector3::new(d[0], d[1], d[2]);
        tool_shapes.push(dv);
        flex.push(if w > 0.0 { dv.norm_squared() / (w * w) } else { f64::NAN });
    }
    let total: f64 = flex.iter().filter(|v| v.is_finite()).sum();
    let compliance_share = flex.iter().map(|v| if total > 0.0 { v / total } else { f64::NAN }).collect();
    Ok(ModalAnalysis { frequencies_hz, damping_ratios, shapes, tool_shapes, compliance_share })
}

/// Eq. 7 through the Cholesky factor of K (see the module documentation); `None` if K is not
/// positive definite or M has a non-positive direction. Eigenvalues `w^2` ascending, M-orthonormal
/// shapes.
fn stiffness_factor_eigen(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Option<(Vec<f64>, DMatrix<f64>)> {
    let n = k.nrows();
    let l = k.clone().cholesky()?.unpack();
    // A = L^-1 M L^-T by two triangular solves
    let x = l.solve_lower_triangular(m)?; // L^-1 M
    let a = l.solve_lower_triangular(&x.transpose())?; // L^-1 (L^-1 M)' = L^-1 M L^-T
    let a = (&a + a.transpose()) * 0.5;
    let eig = nalgebra::SymmetricEigen::new(a);
    let mu_max = eig.eigenvalues.amax();
    if mu_max.is_nan() || mu_max <= 0.0 || eig.eigenvalues.iter().any(|&mu| mu <= 1e-15 * mu_max) {
        return None;
    }
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let lt = l.transpose();
    let mut shapes = DMatrix::zeros(n, n);
    let mut lambda = Vec::with_capacity(n);
    for (c, &i) in order.iter().enumerate() {
        let mu = eig.eigenvalues[i];
        let p = lt.solve_upper_triangular(&eig.eigenvectors.column(i).into_owned())? / mu.sqrt();
        shapes.set_column(c, &p);
        lambda.push(1.0 / mu);
    }
    Some((lambda, shapes))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;
    use crate::multibody_assembly::{DriveModel, RigidLinkAssembly};
    use crate::rigid_body_dynamics::RobotInertia;
    use crate::robot::{Frame, Joints, Robot};
    use nalgebra::Matrix3;

    pub(crate) fn gp225_locked() -> LinearizedModel {
        let robot = Robot::gp225();
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let a = RigidLinkAssembly::new(&robot, &RobotInertia::gp225(&robot), &tcp, DriveModel::BrakesLocked).unwrap();
        a.model_at(&Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians()))
    }

    fn chain_2dof(m: f64, k: f64, c: f64) -> LinearizedModel {
        // ground -k- m1 -k- m2, dampers c in parallel with the springs
        LinearizedModel {
            dof_names: vec!["x1".into(), "x2".into()],
            mass: DMatrix::from_row_slice(2, 2, &[m, 0.0, 0.0, m]),
            damping: DMatrix::from_row_slice(2, 2, &[2.0 * c, -c, -c, c]),
            stiffness: DMatrix::from_row_slice(2, 2, &[2.0 * k, -k, -k, k]),
            tool_map: DMatrix::from_row_slice(3, 2, &[0.0, 1.0, 0.0, 0.0, 0.0, 0.0]),
        }
    }

    #[test]
    fn one_and_two_dof_closed_forms() {
        let one = LinearizedModel {
            dof_names: vec!["x".into()],
            mass: DMatrix::from_element(1, 1, 4.0),
            damping: DMatrix::from_element(1, 1, 2.0),
            stiffness: DMatrix::from_element(1, 1, 900.0),
            tool_map: DMatrix::from_row_slice(3, 1, &[1.0, 0.0, 0.0]),
        };
        let r = modal_analysis(&one).unwrap();
        let w = 15.0;
        assert!((r.frequencies_hz[0] - w / (2.0 * std::f64::consts::PI)).abs() < 1e-12);
        assert!((r.damping_ratios[0] - 2.0 / (2.0 * (900.0f64 * 4.0).sqrt())).abs() < 1e-12);
        assert!((r.compliance_share[0] - 1.0).abs() < 1e-12);
        // two equal masses and springs: w^2 = (3 -/+ sqrt 5)/2 k/m, c = beta k: zeta = beta w / 2
        let (m, k, beta) = (2.0, 5000.0, 1e-3);
        let r = modal_analysis(&chain_2dof(m, k, beta * k)).unwrap();
        for (i, s) in [-1.0, 1.0].iter().enumerate() {
            let w = ((3.0 + s * 5f64.sqrt()) / 2.0 * k / m).sqrt();
            assert!((r.frequencies_hz[i] * 2.0 * std::f64::consts::PI / w - 1.0).abs() < 1e-12);
            assert!((r.damping_ratios[i] / (beta * w / 2.0) - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn free_free_model_has_a_rigid_body_mode() {
        // two masses joined by one spring, not grounded: w = 0 and sqrt(2 k / m)
        let mut model = chain_2dof(3.0, 600.0, 0.0);
        model.stiffness = DMatrix::from_row_slice(2, 2, &[600.0, -600.0, -600.0, 600.0]);
        let r = modal_analysis(&model).unwrap();
        assert_eq!(r.frequencies_hz[0], 0.0);
        assert!(r.damping_ratios[0].is_nan() && r.compliance_share[0].is_nan());
        assert!((r.frequencies_hz[1] * 2.0 * std::f64::consts::PI - 20.0).abs() < 1e-9);
        assert!((r.shapes.transpose() * &model.mass * &r.shapes - DMatrix::identity(2, 2)).amax() < 1e-12);
    }

    #[test]
    fn gp225_modes_are_orthonormal_and_satisfy_eq7() {
        let model = gp225_locked();
        let r = modal_analysis(&model).unwrap();
        let p = &r.shapes;
        let ptmp = p.transpose() * &model.mass * p;
        assert!((ptmp - DMatrix::identity(6, 6)).amax() < 1e-9);
        for i in 0..6 {
            let w2 = (2.0 * std::f64::consts::PI * r.frequencies_hz[i]).powi(2);
            let res = (&model.stiffness - &model.mass * w2) * p.column(i);
            assert!(res.amax() <= 1e-9 * model.stiffness.amax() * p.column(i).amax(), "mode {i}");
        }
        // ascending, inside the 4-40 Hz band of a large robot's first modes (`docs/model.md` sec. 4)
        assert!(r.frequencies_hz.windows(2).all(|w| w[0] <= w[1]));
        assert!(r.frequencies_hz[0] > 4.0 && r.frequencies_hz[0] < 40.0, "{:?}", r.frequencies_hz);
        assert!((r.compliance_share.iter().sum::<f64>() - 1.0).abs() < 1e-9);
        // the shares reproduce the static compliance trace
        let c = &model.tool_map * model.stiffness.clone().try_inverse().unwrap() * model.tool_map.transpose();
        let sum: f64 =
            (0..6).map(|i| r.tool_shapes[i].norm_squared() / (2.0 * std::f64::consts::PI * r.frequencies_hz[i]).powi(2)).sum();
        assert!((sum / c.trace() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn bad_mass_matrix_is_reported() {
        let mut m = chain_2dof(1.0, 1.0, 0.0);
        m.mass[(1, 1)] = -1.0;
        assert!(matches!(modal_analysis(&m), Err(ModalError::Eigen(_))));
        m.mass = DMatrix::zeros(3, 3);
        assert!(matches!(modal_analysis(&m), Err(ModalError::Model(_))));
    }
}
