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
use crate::linearized_model::LinearizedModel;
use crate::modal_analysis::modal_analysis;
use nalgebra::{DMatrix, Matrix3, Vector3};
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

/// Robot modes below this share of the static tool compliance are left out of a pose's mode
/// set (`docs/model.md` section 8.1).
pub const MODE_SHARE_CUTOFF: f64 = 1e-4;

/// The tool-point modes of a robot carrying a spindle/holder/tool at one pose.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseToolPointModes {
    /// The modes of the coupled system, shapes in the robot base [1/sqrt(kg)].
    pub modes: ToolPointModes,
    /// Share of the coupled static tool compliance in the modes left out (below
    /// [`MODE_SHARE_CUTOFF`] or overdamped) [-].
    pub dropped_share: f64,
    /// Number of modes left out.
    pub dropped: usize,
}

/// The robot's linear model at a pose (`robot`, Eq. 6 of `docs/model.md`: `M u'' + C u' + K u =
/// D' f`, tool point `D u` in the robot base) with the spindle/holder/tool modes `tool` attached
/// at its tool point. `tool` are given per direction of the TCP frame, whose axes (columns, in
/// the robot base) are `tcp_axes`; their static stiffness and frequency are those of the tool on
/// a rigid base (an impact test on a stiff machine, or the preset's estimate).
///
/// Receptance coupling in physical coordinates (Schmitz & Smith, *Machining Dynamics*, 2nd ed.,
/// section 7.4, for point connections): each directional tool mode `j` (frequency `w_j`, damping
/// `zeta_j`, stiffness `k_j`, TCP axis `e_j`) is a mass `m_j = k_j / w_j^2` on a spring `k_j` and
/// dashpot `c_j = 2 zeta_j sqrt(k_j m_j)` riding on the robot's tool point; with its deflection
/// `s_j` relative to the flange as a new coordinate the tool tip is `d = D u + sum_j e_j s_j` and
///
/// ```text
/// M_c = [ M + sum_j m_j D' e_j e_j' D   m_j D' e_j ]   K_c = diag(K, k_j)   C_c = diag(C, c_j)
///       [ m_j e_j' D                    m_j        ]   D_c = [D  e_1 .. e_n]
/// ```
///
/// The modes of this coupled model (Eq. 7, [`modal_analysis`]: frequency, modal damping
/// `p' C_c p / (2 w)`, tool shape `D_c p`) are the tool-point modes. Its receptance is the
/// exact coupled one `G = 1 / (-m w^2 + i c w + ... )` of the chain, which differs from the sum
/// of the two receptances by the tool's inertia acting on the robot (sizeable where the robot
/// and tool modes are close). Modes below [`MODE_SHARE_CUTOFF`] of the static tool compliance,
/// rigid-body modes and overdamped modes are left out (the share is returned).
/// The coupled model of [`pose_tool_point_modes`] (robot coordinates, then one deflection per
/// directional tool mode).
pub fn robot_with_tool_model(
    robot: &LinearizedModel,
    tcp_axes: &Matrix3<f64>,
    tool: &[DirectionalMode],
) -> Result<LinearizedModel, ChatterError> {
    robot.validate().map_err(|e| ChatterError::Modes(format!("robot model: {e}")))?;
    let n = robot.n_dof();
    let t = tool.len();
    let mut m = DMatrix::<f64>::zeros(n + t, n + t);
    let mut c = DMatrix::<f64>::zeros(n + t, n + t);
    let mut k = DMatrix::<f64>::zeros(n + t, n + t);
    let mut d = DMatrix::<f64>::zeros(3, n + t);
    m.view_mut((0, 0), (n, n)).copy_from(&robot.mass);
    c.view_mut((0, 0), (n, n)).copy_from(&robot.damping);
    k.view_mut((0, 0), (n, n)).copy_from(&robot.stiffness);
    d.view_mut((0, 0), (3, n)).copy_from(&robot.tool_map);
    let mut names = robot.dof_names.clone();
    for (j, tm) in tool.iter().enumerate() {
        check_mode(j, tm.frequency_hz, tm.damping_ratio)?;
        if !(tm.stiffness.is_finite() && tm.stiffness > 0.0) {
            return Err(ChatterError::Modes(format!(
                "tool mode {j}: stiffness must be finite and > 0 N/m, got {}",
                tm.stiffness
            )));
        }
        let w = TAU * tm.frequency_hz;
        let mj = tm.stiffness / (w * w);
        let e = tcp_axes * tm.axis.unit();
        let de = robot.tool_map.transpose() * nalgebra::DVector::from_column_slice(e.as_slice()); // D' e_j (n)
        let col = n + j;
        for a in 0..n {
            for b in 0..n {
                m[(a, b)] += mj * de[a] * de[b];
            }
            m[(a, col)] = mj * de[a];
            m[(col, a)] = mj * de[a];
        }
        m[(col, col)] = mj;
        k[(col, col)] = tm.stiffness;
        c[(col, col)] = 2.0 * tm.damping_ratio * (tm.stiffness * mj).sqrt();
        for i in 0..3 {
            d[(i, col)] = e[i];
        }
        names.push(format!("tool mode {j}"));
    }
    Ok(LinearizedModel { dof_names: names, mass: m, damping: c, stiffness: k, tool_map: d })
}

pub fn pose_tool_point_modes(
    robot: &LinearizedModel,
    tcp_axes: &Matrix3<f64>,
    tool: &[DirectionalMode],
) -> Result<PoseToolPointModes, ChatterError> {
    let coupled = robot_with_tool_model(robot, tcp_axes, tool)?;
    let ma = modal_analysis(&coupled).map_err(|e| ChatterError::Modes(format!("modes of the robot with the tool: {e}")))?;
    let mut modes = Vec::new();
    let (mut dropped_share, mut dropped) = (0.0, 0);
    for i in 0..ma.frequencies_hz.len() {
        let (f, zeta, share) = (ma.frequencies_hz[i], ma.damping_ratios[i], ma.compliance_share[i]);
        if !(f > 0.0 && share.is_finite()) {
            dropped += 1; // rigid-body mode: no static compliance to share
            continue;
        }
        if share < MODE_SHARE_CUTOFF || !(zeta > 0.0 && zeta < 1.0) {
            dropped_share += share;
            dropped += 1;
            continue;
        }
        modes.push(ToolPointMode { frequency_hz: f, damping_ratio: zeta, shape: ma.tool_shapes[i] });
    }
    Ok(PoseToolPointModes { modes: ToolPointModes::from_modes(modes)?, dropped_share, dropped })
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

    /// The GP225 (rigid links, brakes) with two tool modes per bending direction: the static
    /// limit of the coupled set is exact in closed form, the robot's quasi-static compliance
    /// `D K^-1 D'` in series with the tool springs (`+ sum e_j e_j' / k_j`), to the share left
    /// out. The dynamic receptance is compared with the direct solve of the coupled model
    /// `D_c (K_c - w^2 M_c + i w C_c)^-1 D_c'`: the modal sum keeps only the diagonal of the
    /// modal damping, so where the joint damping (not proportional) couples modes they differ;
    /// measured: 0.3 % of the largest entry over the tool band (0.5-3 kHz, where the tool modes
    /// are classical: their damping is their own) and 22 % next to the robot's closely spaced
    /// low modes (5-100 Hz), which is why the robot band is only bounded loosely (the removed
    /// first attempt failed its 2 % bound there for this reason, not for the combination).
    #[test]
    fn gp225_with_tool_static_limit_is_series_compliance_and_tool_band_matches_the_direct_solve() {
        let robot = crate::modal_analysis::tests::gp225_locked();
        let tcp_axes = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0); // tool axis along base x
        let mut tool = Vec::new();
        for (f, z, k) in [(750.0, 0.04, 30e6), (2200.0, 0.03, 15e6)] {
            for axis in [CutAxis::X, CutAxis::Y] {
                tool.push(DirectionalMode { frequency_hz: f, damping_ratio: z, stiffness: k, axis });
            }
        }
        let set = pose_tool_point_modes(&robot, &tcp_axes, &tool).expect("coupled");
        assert!(set.dropped_share < 1e-3, "{}", set.dropped_share);
        let k_inv = robot.stiffness.clone().try_inverse().expect("grounded");
        let c_robot = &robot.tool_map * k_inv * robot.tool_map.transpose();
        let mut oracle = Matrix3::from_fn(|i, j| c_robot[(i, j)]);
        for t in &tool {
            let e = tcp_axes * t.axis.unit();
            oracle += e * e.transpose() / t.stiffness;
        }
        let err = (set.modes.static_compliance() - oracle).norm() / oracle.norm();
        assert!(err < 1e-3, "static: {err:.2e}");
        let coupled = robot_with_tool_model(&robot, &tcp_axes, &tool).expect("model");
        let band = |freqs: &[f64]| -> f64 {
            let direct = crate::frequency_response::tool_receptance(&coupled, freqs).expect("frf");
            freqs.iter().zip(&direct).fold(0.0f64, |worst, (&f, h)| {
                let g = set.modes.receptance(TAU * f);
                let scale = h.iter().map(|c| c.norm()).fold(0.0, f64::max);
                worst.max((0..9).map(|i| (g[i] - h[i]).norm()).fold(0.0, f64::max) / scale)
            })
        };
        let tool_band: Vec<f64> = (0..60).map(|i| 500.0 + 2500.0 * i as f64 / 59.0).collect();
        let robot_band: Vec<f64> = (0..60).map(|i| 5.0 + 95.0 * i as f64 / 59.0).collect();
        let (e_tool, e_robot) = (band(&tool_band), band(&robot_band));
        eprintln!("modal sum vs direct solve: tool band {e_tool:.2e}, robot band {e_robot:.2e}");
        assert!(e_tool < 1e-2, "tool band {e_tool:.3e}");
        assert!(e_robot < 0.3, "robot band {e_robot:.3e}");
    }

    /// Closed-form 2-DOF oracle: a robot of one coordinate (mass M, spring K, dashpot C along the
    /// base direction `e`) carrying a tool mode (m, k, c) along the same direction (the TCP x axis,
    /// rotated onto `e`). The tip receptance of the chain is
    /// `G = 1 / (k_t^-1 ... )`: with `z_t = k + i w c`, `H_r = 1 / (K - M w^2 + i w C)`,
    /// `G = 1 / (-m w^2 + 1 / (1 / z_t + H_r))` (force at the tip mass, spring in series with the
    /// robot). With proportional damping (`C = beta K`, `c = beta k`) the modes are classical and
    /// the modal sum is exact, so the coupled set must reproduce `G` to round-off along `e e'`.
    #[test]
    fn coupled_modes_reproduce_the_two_dof_closed_form() {
        let (mr, kr) = (150.0, 2.0e6); // robot: 18.4 Hz
        let (f_t, k_t) = (750.0, 30e6);
        let beta = 2.0 * 0.04 / (TAU * f_t); // tool at 4 % damping, robot at beta w_r / 2
        let theta = 0.7f64;
        let tcp_axes = Matrix3::new(theta.cos(), -theta.sin(), 0.0, theta.sin(), theta.cos(), 0.0, 0.0, 0.0, 1.0);
        let e = tcp_axes.column(0).into_owned();
        let robot = LinearizedModel {
            dof_names: vec!["robot".into()],
            mass: DMatrix::from_element(1, 1, mr),
            damping: DMatrix::from_element(1, 1, beta * kr),
            stiffness: DMatrix::from_element(1, 1, kr),
            tool_map: DMatrix::from_column_slice(3, 1, e.as_slice()),
        };
        let tool = [DirectionalMode { frequency_hz: f_t, damping_ratio: 0.04, stiffness: k_t, axis: CutAxis::X }];
        let set = pose_tool_point_modes(&robot, &tcp_axes, &tool).expect("coupled");
        assert_eq!(set.modes.modes.len(), 2);
        let m_t = k_t / (TAU * f_t).powi(2);
        let one = C64::new(1.0, 0.0);
        for f in [0.0, 5.0, 18.0, 18.4, 100.0, 700.0, 750.0, 760.0, 3000.0] {
            let w = TAU * f;
            let z_t = C64::new(k_t, w * beta * k_t);
            let h_r = one / C64::new(kr - mr * w * w, w * beta * kr);
            let oracle = one / (C64::new(-m_t * w * w, 0.0) + one / (one / z_t + h_r));
            let g = set.modes.receptance(w);
            let along = (0..3)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .fold(C64::new(0.0, 0.0), |s, (i, j)| s + g[(i, j)] * (e[i] * e[j]));
            assert!((along - oracle).norm() < 1e-9 * oracle.norm(), "{f} Hz: {along} vs {oracle}");
            // nothing across e
            let across = Vector3::new(-e.y, e.x, 0.0);
            let cross = (0..3)
                .flat_map(|i| (0..3).map(move |j| (i, j)))
                .fold(C64::new(0.0, 0.0), |s, (i, j)| s + g[(i, j)] * (across[i] * e[j]));
            assert!(cross.norm() < 1e-12 * oracle.norm(), "{f} Hz: {cross}");
        }
        // the plain sum of the two receptances is not the coupled one next to the tool mode
        let w = TAU * f_t;
        let h_r = one / C64::new(kr - mr * w * w, w * beta * kr);
        let sum = h_r + one / C64::new(k_t - m_t * w * w, w * beta * k_t);
        let z_t = C64::new(k_t, w * beta * k_t);
        let oracle = one / (C64::new(-m_t * w * w, 0.0) + one / (one / z_t + h_r));
        assert!((sum - oracle).norm() > 1e-3 * oracle.norm(), "{sum} vs {oracle}");
    }
}
