//! The dynamic model at the tool point: a set of modes in the cut frame.
//!
//! Mode `r` has natural frequency `w_r` [rad/s], damping ratio `zeta_r` and the mass-normalised
//! mode shape `phi_r` at the tool point (3-vector in the cut frame, [1/sqrt(kg)]: the modal mass
//! is 1). The receptance (modal superposition, Ewins, *Modal Testing*, 2nd ed., Eq. 2.67 with
//! viscous modal damping) is
//!
//! ```text
//! G(i w) = sum_r phi_r phi_r^T / (w_r^2 - w^2 + 2 i zeta_r w_r w)        [m/N]
//! ```
//!
//! A mode given per direction as (frequency, damping, stiffness k [N/m], axis) has the shape
//! `phi = (w_r / sqrt(k)) e_axis`, so that its static compliance `phi^2 / w_r^2` is `1 / k`.

use super::ChatterError;
use crate::frequency_response::C64;
use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// An axis of the cut frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum CutAxis {
    /// Feed direction.
    X,
    /// Normal to the feed in the cut plane (`z x x`).
    Y,
    /// Tool axis (tip to spindle).
    Z,
}

impl CutAxis {
    /// Parse "x", "y" or "z" (case-insensitive).
    pub fn from_name(s: &str) -> Option<CutAxis> {
        match s.trim().to_ascii_lowercase().as_str() {
            "x" => Some(CutAxis::X),
            "y" => Some(CutAxis::Y),
            "z" => Some(CutAxis::Z),
            _ => None,
        }
    }
    /// Unit vector of the axis.
    pub fn unit(self) -> Vector3<f64> {
        match self {
            CutAxis::X => Vector3::x(),
            CutAxis::Y => Vector3::y(),
            CutAxis::Z => Vector3::z(),
        }
    }
}

/// A mode in the user's per-direction form (the job's `[tool] modes`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DirectionalMode {
    /// Natural frequency [Hz].
    pub frequency_hz: f64,
    /// Viscous damping ratio (dimensionless, 0 < zeta < 1).
    pub damping_ratio: f64,
    /// Modal stiffness [N/m] along the axis.
    pub stiffness: f64,
    /// Direction of the mode in the cut frame.
    pub axis: CutAxis,
}

/// One mode at the tool point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ToolPointMode {
    /// Natural frequency [Hz].
    pub frequency_hz: f64,
    /// Viscous damping ratio (dimensionless).
    pub damping_ratio: f64,
    /// Mass-normalised mode shape at the tool point in the cut frame [1/sqrt(kg)].
    pub shape: Vector3<f64>,
}

impl ToolPointMode {
    /// Natural circular frequency `w_r = 2 pi f_r` [rad/s].
    pub fn omega(&self) -> f64 {
        TAU * self.frequency_hz
    }
}

/// The modes at the tool point (at one pose, in the cut frame).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ToolPointModes {
    /// The modes.
    pub modes: Vec<ToolPointMode>,
}

fn check_mode(i: usize, f: f64, zeta: f64) -> Result<(), ChatterError> {
    if !(f.is_finite() && f > 0.0) {
        return Err(ChatterError::Modes(format!("mode {i}: frequency must be finite and > 0 Hz, got {f}")));
    }
    if !(zeta.is_finite() && zeta > 0.0 && zeta < 1.0) {
        return Err(ChatterError::Modes(format!("mode {i}: damping ratio must be in (0, 1), got {zeta}")));
    }
    Ok(())
}

impl ToolPointModes {
    /// From the per-direction form: each mode gets the shape `(w / sqrt(k)) e_axis`.
    pub fn from_directional(modes: &[DirectionalMode]) -> Result<ToolPointModes, ChatterError> {
        let mut out = Vec::with_capacity(modes.len());
        for (i, m) in modes.iter().enumerate() {
            check_mode(i, m.frequency_hz, m.damping_ratio)?;
            if !(m.stiffness.is_finite() && m.stiffness > 0.0) {
                return Err(ChatterError::Modes(format!("mode {i}: stiffness must be finite and > 0 N/m, got {}", m.stiffness)));
            }
            let shape = m.axis.unit() * (TAU * m.frequency_hz / m.stiffness.sqrt());
            out.push(ToolPointMode { frequency_hz: m.frequency_hz, damping_ratio: m.damping_ratio, shape });
        }
        ToolPointModes::from_modes(out)
    }

    /// From a modal model (e.g. the robot's multibody model): frequencies [Hz], damping ratios
    /// and mass-normalised tool-point shapes in the cut frame [1/sqrt(kg)], one per mode.
    pub fn from_modal(
        frequencies_hz: &[f64],
        damping_ratios: &[f64],
        shapes: &[Vector3<f64>],
    ) -> Result<ToolPointModes, ChatterError> {
        if frequencies_hz.len() != damping_ratios.len() || frequencies_hz.len() != shapes.len() {
            return Err(ChatterError::Modes(format!(
                "{} frequencies, {} damping ratios and {} shapes given (one of each per mode expected)",
                frequencies_hz.len(),
                damping_ratios.len(),
                shapes.len()
            )));
        }
        let modes = (0..shapes.len())
            .map(|i| ToolPointMode { frequency_hz: frequencies_hz[i], damping_ratio: damping_ratios[i], shape: shapes[i] })
            .collect();
        ToolPointModes::from_modes(modes)
    }

    /// From modes already in this form (checked: frequency > 0, 0 < zeta < 1, finite shape).
    pub fn from_modes(modes: Vec<ToolPointMode>) -> Result<ToolPointModes, ChatterError> {
        let s = ToolPointModes { modes };
        s.validate()?;
        Ok(s)
    }

    /// Check every mode; at least one mode must move the tool in the cut plane (x or y).
    pub fn validate(&self) -> Result<(), ChatterError> {
        if self.modes.is_empty() {
            return Err(ChatterError::Modes("no mode given".into()));
        }
        for (i, m) in self.modes.iter().enumerate() {
            check_mode(i, m.frequency_hz, m.damping_ratio)?;
            if !m.shape.iter().all(|v| v.is_finite()) {
                return Err(ChatterError::Modes(format!("mode {i}: shape must be finite, got {:?}", m.shape.as_slice())));
            }
        }
        if self.modes.iter().all(|m| m.shape.x == 0.0 && m.shape.y == 0.0) {
            return Err(ChatterError::Modes(
                "no mode moves the tool in the cut plane (x, y): no regenerative chatter possible".into(),
            ));
        }
        Ok(())
    }

    /// The same modes with shapes expressed in another frame: `phi' = R^T phi`, with `R` the
    /// rotation whose columns are the new frame's axes in the current frame (e.g. base -> cut).
    pub fn rotated(&self, r: &Matrix3<f64>) -> ToolPointModes {
        let modes = self.modes.iter().map(|m| ToolPointMode { shape: r.transpose() * m.shape, ..*m }).collect();
        ToolPointModes { modes }
    }

    /// Receptance `G(i w)` [m/N] at circular frequency `w` [rad/s] (module doc).
    pub fn receptance(&self, omega: f64) -> Matrix3<C64> {
        let mut g = Matrix3::<C64>::zeros();
        for m in &self.modes {
            let wn = m.omega();
            let h = C64::new(1.0, 0.0) / C64::new(wn * wn - omega * omega, 2.0 * m.damping_ratio * wn * omega);
            let pp = m.shape * m.shape.transpose();
            for i in 0..3 {
                for j in 0..3 {
                    g[(i, j)] += h * pp[(i, j)];
                }
            }
        }
        g
    }

    /// Static compliance `sum phi phi^T / w_r^2` [m/N].
    pub fn static_compliance(&self) -> Matrix3<f64> {
        self.modes.iter().map(|m| m.shape * m.shape.transpose() / (m.omega() * m.omega())).sum()
    }

    /// Lowest and highest natural frequency [Hz].
    pub fn frequency_range_hz(&self) -> (f64, f64) {
        let lo = self.modes.iter().map(|m| m.frequency_hz).fold(f64::INFINITY, f64::min);
        let hi = self.modes.iter().map(|m| m.frequency_hz).fold(0.0, f64::max);
        (lo, hi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn benchmark_x() -> ToolPointModes {
        ToolPointModes::from_directional(&[DirectionalMode {
            frequency_hz: 922.0,
            damping_ratio: 0.011,
            stiffness: 1.34e6,
            axis: CutAxis::X,
        }])
        .expect("valid")
    }

    #[test]
    fn directional_mode_has_the_given_static_stiffness_and_benchmark_mass() {
        let m = benchmark_x();
        let c = m.static_compliance();
        assert!((c[(0, 0)] * 1.34e6 - 1.0).abs() < 1e-12);
        assert_eq!(c[(1, 1)], 0.0);
        // modal mass k / w^2 = 0.03993 kg (docs/data.md)
        let mass = 1.0 / (m.modes[0].shape.x * m.modes[0].shape.x);
        assert!((mass - 0.03993).abs() < 5e-5, "{mass}");
    }

    #[test]
    fn receptance_matches_single_dof_closed_form() {
        // 1-DOF: G = 1 / (k - m w^2 + i c w), c = 2 zeta sqrt(k m)
        let m = benchmark_x();
        let (k, zeta, wn) = (1.34e6, 0.011, TAU * 922.0);
        let mass = k / (wn * wn);
        for w in [0.0, 0.5 * wn, wn, 1.3 * wn] {
            let g = m.receptance(w)[(0, 0)];
            let oracle = C64::new(1.0, 0.0) / C64::new(k - mass * w * w, 2.0 * zeta * (k * mass).sqrt() * w);
            assert!((g - oracle).norm() < 1e-12 * oracle.norm(), "{w}: {g} vs {oracle}");
        }
    }

    #[test]
    fn bad_modes_are_rejected_with_the_reason() {
        let bad = DirectionalMode { frequency_hz: 922.0, damping_ratio: 1.5, stiffness: 1.0e6, axis: CutAxis::Y };
        let e = ToolPointModes::from_directional(&[bad]).expect_err("zeta >= 1");
        assert!(e.to_string().contains("damping ratio"), "{e}");
        let z_only = DirectionalMode { frequency_hz: 922.0, damping_ratio: 0.01, stiffness: 1.0e6, axis: CutAxis::Z };
        assert!(ToolPointModes::from_directional(&[z_only]).is_err());
        assert!(ToolPointModes::from_modal(&[100.0], &[0.02], &[]).is_err());
    }
}
