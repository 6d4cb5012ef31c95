//! Tool-point receptance of a [`LinearizedModel`] (Eq. 6 in the frequency domain):
//! `H(w) = D (K - w^2 M + i w C)^-1 D'` (3 x 3, complex) [m/N]: the tool translation in the robot
//! base per unit harmonic force at the tool, `d(t) = Re(H(w) F e^{i w t})`.
//!
//! Each frequency solves the complex symmetric system `A(w) X = D'` (n x 3) by Gaussian elimination
//! with partial pivoting (Golub & Van Loan, *Matrix Computations*, 4th ed., Algorithm 3.4.1) in a
//! reused [`ReceptanceWorkspace`]: nothing is allocated per frequency. Cost `n^3 / 3` complex
//! multiply-adds per frequency (12-DOF rigid-link model: about 600).

use crate::linearized_model::{LinearizedModel, ModelError};
use nalgebra::{Complex, DMatrix, Matrix3};
use std::fmt;

/// Complex number used by the FRF.
pub type C64 = Complex<f64>;

/// Why a receptance could not be computed.
#[derive(Debug, Clone, PartialEq)]
pub enum FrfError {
    /// The model is malformed.
    Model(ModelError),
    /// The dynamic stiffness is singular at this frequency [Hz] (an undamped resonance, or an
    /// ungrounded model at 0 Hz).
    Singular { frequency_hz: f64 },
    /// A frequency is negative or not finite.
    BadFrequency(f64),
}

impl fmt::Display for FrfError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrfError::Model(e) => write!(f, "{e}"),
            FrfError::Singular { frequency_hz } => {
                write!(f, "the dynamic stiffness K - w^2 M + i w C is singular at {frequency_hz} Hz (undamped resonance?)")
            }
            FrfError::BadFrequency(v) => write!(f, "frequency must be finite and >= 0 Hz, got {v}"),
        }
    }
}

impl std::error::Error for FrfError {}

/// Scratch space of one model size: the augmented system `[A | D']` (n x (n + 3)).
#[derive(Debug, Clone)]
pub struct ReceptanceWorkspace {
    a: DMatrix<C64>,
}

impl ReceptanceWorkspace {
    /// Workspace for `n`-DOF models.
    pub fn new(n: usize) -> Self {
        ReceptanceWorkspace { a: DMatrix::from_element(n, n + 3, C64::new(0.0, 0.0)) }
    }
}

/// `H(w)` at the angular frequency `omega` [rad/s] (see the module documentation). The model must
/// be valid ([`LinearizedModel::validate`]; checked by [`tool_receptance`], not here, so that
/// sweeps pay it once). The workspace is resized if the model size changed.
pub fn receptance_at(model: &LinearizedModel, omega: f64, ws: &mut ReceptanceWorkspace) -> Result<Matrix3<C64>, FrfError> {
    let n = model.n_dof();
    if ws.a.nrows() != n {
        *ws = ReceptanceWorkspace::new(n);
    }
    let a = &mut ws.a;
    let w2 = omega * omega;
    for j in 0..n {
        for i in 0..n {
            a[(i, j)] = C64::new(model.stiffness[(i, j)] - w2 * model.mass[(i, j)], omega * model.damping[(i, j)]);
        }
    }
    for c in 0..3 {
        for i in 0..n {
            a[(i, n + c)] = C64::new(model.tool_map[(c, i)], 0.0);
        }
    }
    let scale = a.columns(0, n).iter().fold(0.0f64, |s, z| s.max(z.norm()));
    let singular = || FrfError::Singular { frequency_hz: omega / (2.0 * std::f64::consts::PI) };
    // Column-oriented elimination on the column-major storage (contiguous inner loops): column k
    // keeps the multipliers, columns k+1.. (the RHS included) are updated.
    let d = a.as_mut_slice();
    let zero = C64::new(0.0, 0.0);
    for k in 0..n {
        let col_k = k * n;
        let mut piv = k;
        let mut best = d[col_k + k].norm_sqr();
        for i in k + 1..n {
            let v = d[col_k + i].norm_sqr();
            if v > best {
                best = v;
                piv = i;
            }
        }
        if best.is_nan() || best.sqrt() <= 1e-14 * scale {
            return Err(singular());
        }
        if piv != k {
            for j in k..n + 3 {
                d.swap(j * n + k, j * n + piv);
            }
        }
        let inv = C64::new(1.0, 0.0) / d[col_k + k];
        for i in k + 1..n {
            d[col_k + i] *= inv;
        }
        let (left, right) = d.split_at_mut((k + 1) * n);
        let l = &left[col_k + k + 1..col_k + n];
        for col in right.chunks_exact_mut(n) {
            let akj = col[k];
            if akj == zero {
                continue;
            }
            for (x, li) in col[k + 1..].iter_mut().zip(l) {
                *x -= li * akj;
            }
        }
    }
    // back substitution of the three right-hand sides (column-oriented)
    for c in 0..3 {
        let (mat, rhs) = d.split_at_mut(n * n);
        let b = &mut rhs[c * n..(c + 1) * n];
        for i in (0..n).rev() {
            let col = &mat[i * n..i * n + i + 1];
            let x = b[i] / col[i];
            b[i] = x;
            for (br, ar) in b[..i].iter_mut().zip(&col[..i]) {
                *br -= ar * x;
            }
        }
    }
    let mut h = Matrix3::from_element(C64::new(0.0, 0.0));
    for r in 0..3 {
        for c in 0..3 {
            let mut s = C64::new(0.0, 0.0);
            for i in 0..n {
                s += a[(i, n + c)] * model.tool_map[(r, i)];
            }
            h[(r, c)] = s;
        }
    }
    Ok(h)
}

/// `H` at every frequency of `frequencies_hz` [Hz] (validates the model once).
pub fn tool_receptance(model: &LinearizedModel, frequencies_hz: &[f64]) -> Result<Vec<Matrix3<C64>>, FrfError> {
    model.validate().map_err(FrfError::Model)?;
    if let Some(&bad) = frequencies_hz.iter().find(|f| !(f.is_finite() && **f >= 0.0)) {
        return Err(FrfError::BadFrequency(bad));
    }
    let mut ws = ReceptanceWorkspace::new(model.n_dof());
    frequencies_hz.iter().map(|&f| receptance_at(model, 2.0 * std::f64::consts::PI * f, &mut ws)).collect()
}

/// `n` frequencies from `f_min` to `f_max` [Hz], evenly spaced (`log = false`) or log-spaced.
pub fn frequency_grid(f_min: f64, f_max: f64, n: usize, log: bool) -> Vec<f64> {
    if n <= 1 {
        return vec![f_min];
    }
    (0..n)
        .map(|i| {
            let t = i as f64 / (n - 1) as f64;
            if log { f_min * (f_max / f_min).powf(t) } else { f_min + (f_max - f_min) * t }
        })
        .collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::modal_analysis::modal_analysis;
    use crate::multibody_assembly::{ComputedTorqueGains, DriveModel, RigidLinkAssembly};
    use crate::rigid_body_dynamics::RobotInertia;
    use crate::robot::{Frame, Joints, Robot};
    use nalgebra::Vector3;

    fn gp225(drives: DriveModel) -> LinearizedModel {
        let robot = Robot::gp225();
        let tcp = Frame { r: nalgebra::Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let a = RigidLinkAssembly::new(&robot, &RobotInertia::gp225(&robot), &tcp, drives).unwrap();
        a.model_at(&Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians()))
    }

    #[test]
    fn one_dof_closed_form() {
        let (m, c, k) = (3.0, 4.0, 1200.0);
        let model = LinearizedModel {
            dof_names: vec!["x".into()],
            mass: DMatrix::from_element(1, 1, m),
            damping: DMatrix::from_element(1, 1, c),
            stiffness: DMatrix::from_element(1, 1, k),
            tool_map: DMatrix::from_row_slice(3, 1, &[0.0, 2.0, 0.0]),
        };
        let f = [0.0, 1.0, 3.18, 10.0];
        let h = tool_receptance(&model, &f).unwrap();
        for (i, &fi) in f.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * fi;
            let expect = C64::new(4.0, 0.0) / C64::new(k - m * w * w, c * w);
            assert!((h[i][(1, 1)] - expect).norm() < 1e-14 * expect.norm());
            assert_eq!(h[i][(0, 0)], C64::new(0.0, 0.0));
        }
    }

    #[test]
    fn static_limit_is_the_quasi_static_compliance() {
        let model = gp225(DriveModel::BrakesLocked);
        let h0 = tool_receptance(&model, &[0.0]).unwrap()[0];
        let robot = Robot::gp225();
        let chain = crate::kinematics::Chain::new(&robot);
        let mut jac = nalgebra::Matrix6::zeros();
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        chain.tool_jacobian(&q, &Frame { r: nalgebra::Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) }, &mut jac);
        let cq = crate::joint_compliance::translational_compliance(&jac, &robot.stiffness());
        for i in 0..3 {
            for j in 0..3 {
                assert!((h0[(i, j)].re - cq[(i, j)]).abs() <= 1e-9 * cq.amax() && h0[(i, j)].im == 0.0);
            }
        }
        // `docs/data.md`: 1/C_xx = 707.6, 1/C_yy = 156.4, 1/C_zz = 428.0 N/mm
        for (i, k) in [707.6, 156.4, 428.0].iter().enumerate() {
            assert!((1.0 / h0[(i, i)].re / 1e3 / k - 1.0).abs() < 4e-4);
        }
    }

    #[test]
    fn equals_modal_superposition_with_classical_damping() {
        // C = a M + b K: H = sum_r (D p_r)(D p_r)' / (w_r^2 - w^2 + i 2 zeta_r w_r w)
        let mut model = gp225(DriveModel::ComputedTorque(ComputedTorqueGains::default()));
        model.damping = &model.mass * 2.0 + &model.stiffness * 3e-4;
        let modes = modal_analysis(&model).unwrap();
        let f = frequency_grid(1.0, 300.0, 40, true);
        let h = tool_receptance(&model, &f).unwrap();
        for (k, &fk) in f.iter().enumerate() {
            let w = 2.0 * std::f64::consts::PI * fk;
            let mut s = Matrix3::from_element(C64::new(0.0, 0.0));
            for r in 0..model.n_dof() {
                let wr = 2.0 * std::f64::consts::PI * modes.frequencies_hz[r];
                let den = C64::new(wr * wr - w * w, 2.0 * modes.damping_ratios[r] * wr * w);
                let d = modes.tool_shapes[r];
                s += (d * d.transpose()).map(|v| C64::new(v, 0.0)) / den;
            }
            let err = (h[k] - s).iter().fold(0.0f64, |a, z| a.max(z.norm()));
            let mag = h[k].iter().fold(0.0f64, |a, z| a.max(z.norm()));
            assert!(err <= 1e-9 * mag, "{fk} Hz: {err} vs {mag}");
            // collocated: H symmetric
            assert!((h[k] - h[k].transpose()).iter().all(|z| z.norm() <= 1e-12 * mag));
        }
    }

    #[test]
    fn errors_are_reported() {
        let model = gp225(DriveModel::BrakesLocked);
        assert!(matches!(tool_receptance(&model, &[-1.0]), Err(FrfError::BadFrequency(_))));
        let mut undamped = model.clone();
        undamped.damping.fill(0.0);
        let f0 = modal_analysis(&undamped).unwrap().frequencies_hz[0];
        // exactly at an undamped resonance the system is singular (or nearly: huge receptance)
        match tool_receptance(&undamped, &[f0]) {
            Err(FrfError::Singular { .. }) => {}
            Ok(h) => assert!(h[0].iter().fold(0.0f64, |a, z| a.max(z.norm())) > 1e3),
            Err(e) => panic!("{e}"),
        }
        let g = frequency_grid(1.0, 100.0, 3, true);
        assert!((g[1] - 10.0).abs() < 1e-12 && (g[2] - 100.0).abs() < 1e-12);
        assert_eq!(frequency_grid(0.0, 10.0, 3, false), vec![0.0, 5.0, 10.0]);
    }
}
