//! The robot's linear dynamics at one configuration (`docs/model.md` section 2, Eq. 6):
//!
//! `M u'' + C u' + K u = B f(t)`, tool-point deviation `d = D u`, with `B = D^T` (the cutting
//! force acts where the deviation is measured, so the model is collocated and its receptance
//! `D (K - w^2 M + i w C)^-1 D^T` is symmetric).
//!
//! `u` are the generalized coordinates of the assembled model (joint spring deflections, motor-side
//! angles, Craig-Bampton boundary and modal coordinates of flexible links, ...), each named in
//! `dof_names`. Units: SI per coordinate (rad for angles, m for translations, 1 for modal
//! amplitudes), so `M` is in kg m^2 / kg / ..., `K` in N m/rad / N/m / ...; `f` is the force at the
//! tool centre point in the robot base frame [N] and `d` its translation in the robot base [m].
//!
//! This is the interface between the model builders (`multibody_assembly`) and the analyses that
//! consume a model (modes, FRF, time integration, the harmonic steady state).

use nalgebra::DMatrix;
use std::fmt;

/// `M u'' + C u' + K u = D^T f`, `d = D u` (Eq. 6) at one configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct LinearizedModel {
    /// One name per generalized coordinate, e.g. `"S spring"`, `"L motor"`, `"link3 mode 2"`.
    pub dof_names: Vec<String>,
    /// Mass matrix M (n x n, symmetric positive definite).
    pub mass: DMatrix<f64>,
    /// Damping matrix C (n x n, symmetric positive semi-definite).
    pub damping: DMatrix<f64>,
    /// Stiffness matrix K (n x n, symmetric positive definite when the model is grounded).
    pub stiffness: DMatrix<f64>,
    /// Tool-point output map D (3 x n): tool translation in the robot base [m] per unit of each
    /// coordinate. The generalized force of a tool force `f` [N] is `D^T f`.
    pub tool_map: DMatrix<f64>,
}

/// Why a [`LinearizedModel`] is not usable.
#[derive(Debug, Clone, PartialEq)]
pub enum ModelError {
    /// A matrix has the wrong shape.
    Shape { what: &'static str, expected: (usize, usize), got: (usize, usize) },
    /// A matrix that must be symmetric is not (relative asymmetry given).
    NotSymmetric { what: &'static str, relative_asymmetry: f64 },
    /// A matrix holds NaN or infinity.
    NotFinite { what: &'static str },
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Shape { what, expected, got } => {
                write!(f, "{what}: expected a {}x{} matrix, got {}x{}", expected.0, expected.1, got.0, got.1)
            }
            Self::NotSymmetric { what, relative_asymmetry } => {
                write!(f, "{what} is not symmetric (relative asymmetry {relative_asymmetry:.3e})")
            }
            Self::NotFinite { what } => write!(f, "{what} holds NaN or infinite entries"),
        }
    }
}

impl std::error::Error for ModelError {}

impl LinearizedModel {
    /// Number of generalized coordinates n.
    pub fn n_dof(&self) -> usize {
        self.dof_names.len()
    }

    /// Check shapes, finiteness and the symmetry of M, C, K (to 1e-9 relative).
    pub fn validate(&self) -> Result<(), ModelError> {
        let n = self.n_dof();
        for (what, m) in [("mass matrix", &self.mass), ("damping matrix", &self.damping), ("stiffness matrix", &self.stiffness)] {
            if m.shape() != (n, n) {
                return Err(ModelError::Shape { what, expected: (n, n), got: m.shape() });
            }
            if m.iter().any(|x| !x.is_finite()) {
                return Err(ModelError::NotFinite { what });
            }
            let scale = m.amax().max(f64::MIN_POSITIVE);
            let asym = (m - m.transpose()).amax() / scale;
            if asym > 1e-9 {
                return Err(ModelError::NotSymmetric { what, relative_asymmetry: asym });
            }
        }
        if self.tool_map.shape() != (3, n) {
            return Err(ModelError::Shape { what: "tool map", expected: (3, n), got: self.tool_map.shape() });
        }
        if self.tool_map.iter().any(|x| !x.is_finite()) {
            return Err(ModelError::NotFinite { what: "tool map" });
        }
        Ok(())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn two_dof() -> LinearizedModel {
        LinearizedModel {
            dof_names: vec!["a".into(), "b".into()],
            mass: DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 1.0]),
            damping: DMatrix::zeros(2, 2),
            stiffness: DMatrix::from_row_slice(2, 2, &[3.0, -1.0, -1.0, 1.0]),
            tool_map: DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.0, 0.0]),
        }
    }

    #[test]
    fn validate_accepts_a_good_model_and_names_what_is_wrong() {
        assert_eq!(two_dof().validate(), Ok(()));
        let mut m = two_dof();
        m.stiffness[(0, 1)] = -2.0;
        assert!(matches!(m.validate(), Err(ModelError::NotSymmetric { what: "stiffness matrix", .. })));
        let mut m = two_dof();
        m.tool_map = DMatrix::zeros(2, 2);
        assert_eq!(m.validate().unwrap_err().to_string(), "tool map: expected a 3x2 matrix, got 2x2");
        let mut m = two_dof();
        m.mass[(1, 1)] = f64::NAN;
        assert!(matches!(m.validate(), Err(ModelError::NotFinite { what: "mass matrix" })));
    }
}
