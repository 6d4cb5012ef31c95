//! Chatter stability of one operation at one pose (`docs/model.md` section 8): the tool-point
//! modes of the robot with the spindle/holder/tool attached ([`pose_tool_point_modes`]) turned
//! into the cut frame, the zero-order and full-discretization lobe diagrams
//! ([`robomach::chatter`]), the margin of the planned cut, and the mode-coupling check of the
//! robot's low modes. No filesystem access.
//!
//! Which modes go where: a mode far below the tooth frequency hardly changes between two teeth,
//! so it regenerates little and couples through the current displacement instead (Pan et al.
//! 2006). Modes below [`REGENERATIVE_FLOOR`] of the lowest tooth frequency of the speed grid are
//! left to the mode-coupling check; all others enter the lobes. The margin is read from the
//! discretization diagram (it sees the flip lobes the zero-order approximation misses at low
//! immersion); its critical depth is the first crossing of a coarse depth scan (0.2 mm steps)
//! refined by bisection to 0.01 mm.

use crate::inputs::tool_modes::ToolModes;
use nalgebra::{Matrix3, Vector3};
use robomach::chatter::full_discretization::{self, DiscretizationSettings};
use robomach::chatter::mode_coupling::{ModeCouplingCheck, mode_coupling_check};
use robomach::chatter::stability_margin::{CutStability, DEFAULT_SPEED_SAFETY, cut_stability};
use robomach::chatter::zero_order_lobes::{self, ZeroOrderSettings};
use robomach::chatter::{
    CutAxis, DirectionalMode, LobeDiagram, MillingCut, PoseToolPointModes, ToolPointMode, ToolPointModes, pose_tool_point_modes,
    speed_grid,
};
use robomach::linearized_model::LinearizedModel;
use robomach::milling_forces::{Engagement, Material, Tool};

/// Modes below this fraction of the lowest tooth frequency go to the mode-coupling check only.
pub const REGENERATIVE_FLOOR: f64 = 0.25;

/// Spindle speeds of a lobe study: from `SPEED_SPAN.0` to `SPEED_SPAN.1` times the planned speed.
pub const SPEED_SPAN: (f64, f64) = (0.5, 1.5);

/// Number of spindle speeds of a lobe study.
pub const SPEED_POINTS: usize = 200;

/// The planned cut.
#[derive(Debug, Clone, Copy)]
pub struct PlannedCut<'a> {
    /// The tool.
    pub tool: &'a Tool,
    /// The work material (its K_tc, K_rc, K_ac regenerate).
    pub material: &'a Material,
    /// Axial and radial depth, milling mode.
    pub engagement: Engagement,
    /// Spindle speed [rpm].
    pub spindle_rpm: f64,
}

/// Result of a lobe study.
#[derive(Debug, Clone, PartialEq)]
pub struct LobeStudy {
    /// The cut as the solvers see it.
    pub cut: MillingCut,
    /// Modes in the lobes (cut frame).
    pub regenerative_modes: ToolPointModes,
    /// Modes left to the mode-coupling check (cut frame); may be empty.
    pub coupling_modes: Vec<ToolPointMode>,
    /// Zero-order lobes.
    pub zero_order: LobeDiagram,
    /// Full-discretization lobes (the margin's source).
    pub discretization: LobeDiagram,
    /// Planned speed [rpm] and depth [m].
    pub operating_point: (f64, f64),
    /// Margin of the planned cut.
    pub stability: Option<CutStability>,
    /// Mode coupling of the low modes (`None` without such modes).
    pub mode_coupling: Option<ModeCouplingCheck>,
}

/// The job's tool modes as 1-DOF modes along the TCP axes (`[[tool.modes]]`, one per direction given).
pub fn tool_directional_modes(modes: &ToolModes) -> Vec<DirectionalMode> {
    let axes = [CutAxis::X, CutAxis::Y, CutAxis::Z];
    let mut d = Vec::new();
    for m in &modes.modes {
        for (axis, k) in axes.iter().zip(m.stiffness) {
            if let Some(k) = k {
                d.push(DirectionalMode {
                    frequency_hz: m.frequency_hz,
                    damping_ratio: m.damping_ratio,
                    stiffness: k,
                    axis: *axis,
                });
            }
        }
    }
    d
}

/// The tool-point modes at a pose (shapes in the robot base): the robot's linear model there
/// with the job's tool modes attached along the TCP axes `tcp_axes` (columns, robot base).
pub fn pose_modes(robot: &LinearizedModel, tcp_axes: &Matrix3<f64>, tool: &ToolModes) -> Result<PoseToolPointModes, String> {
    pose_tool_point_modes(robot, tcp_axes, &tool_directional_modes(tool)).map_err(|e| e.to_string())
}

/// The cut frame in the robot base: x the feed direction projected normal to the tool axis
/// `tool_axis`, z the tool axis, y = z x x. Errors if the feed is along the tool axis.
pub fn cut_frame(feed: &Vector3<f64>, tool_axis: &Vector3<f64>) -> Result<Matrix3<f64>, String> {
    let z = tool_axis.normalize();
    let x = feed - z * z.dot(feed);
    // NaN (a non-finite feed or axis) fails too.
    if x.norm().is_nan() || x.norm() <= 1e-9 * feed.norm().max(1e-300) {
        return Err("the feed direction is along the tool axis: no cut frame (plunge moves have no lobes)".into());
    }
    let x = x.normalize();
    Ok(Matrix3::from_columns(&[x, z.cross(&x), z]))
}

/// The spindle speeds of the study of a cut planned at `rpm` ([`SPEED_SPAN`], [`SPEED_POINTS`]).
pub fn study_speeds(rpm: f64) -> Vec<f64> {
    speed_grid(SPEED_SPAN.0 * rpm, SPEED_SPAN.1 * rpm, SPEED_POINTS)
}

/// The lobe study of `planned` with the tool-point modes `modes_base` (shapes in the robot base)
/// in the cut frame `frame` (columns in the robot base, [`cut_frame`]), on the speed grid
/// `speeds` [rpm] (increasing; [`study_speeds`]).
pub fn lobe_study(
    modes_base: &ToolPointModes,
    frame: &Matrix3<f64>,
    planned: &PlannedCut<'_>,
    speeds: &[f64],
) -> Result<LobeStudy, String> {
    let m = planned.material;
    let e = &planned.engagement;
    let rpm = planned.spindle_rpm;
    if !(rpm.is_finite() && rpm > 0.0 && e.axial_depth > 0.0) {
        return Err(format!(
            "the lobes need a spindle speed > 0 and an axial depth > 0, got {rpm} rpm, {} mm",
            e.axial_depth * 1e3
        ));
    }
    let cut = MillingCut::new(planned.tool, e.radial_depth, e.mode, m.k_tc, m.k_rc, m.k_ac).map_err(|x| x.to_string())?;
    let lowest = speeds.first().copied().unwrap_or(rpm);
    let floor_hz = REGENERATIVE_FLOOR * lowest * cut.teeth as f64 / 60.0;
    let all = modes_base.rotated(frame);
    let (regen, low): (Vec<_>, Vec<_>) = all.modes.into_iter().partition(|md| md.frequency_hz >= floor_hz);
    let regenerative_modes =
        ToolPointModes::from_modes(regen).map_err(|x| format!("chatter modes above {floor_hz:.0} Hz: {x}"))?;
    let zero_order =
        zero_order_lobes::lobes(&regenerative_modes, &cut, speeds, &ZeroOrderSettings::default()).map_err(|x| x.to_string())?;
    let settings = DiscretizationSettings { max_depth: (3.0 * e.axial_depth).max(10e-3), ..Default::default() };
    let discretization = full_discretization::lobes(&regenerative_modes, &cut, speeds, &settings).map_err(|x| x.to_string())?;
    let stability = cut_stability(&discretization, rpm, e.axial_depth, DEFAULT_SPEED_SAFETY);
    let mode_coupling = match ToolPointModes::from_modes(low.clone()) {
        Ok(set) => Some(
            mode_coupling_check(&set, &cut, settings.scan_step, settings.max_depth * 10.0, settings.tolerance)
                .map_err(|x| x.to_string())?,
        ),
        Err(_) => None,
    };
    Ok(LobeStudy {
        cut,
        regenerative_modes,
        coupling_modes: low,
        zero_order,
        discretization,
        operating_point: (rpm, e.axial_depth),
        stability,
        mode_coupling,
    })
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use robomach::milling_forces::MillingMode;

    fn benchmark_material() -> Material {
        Material { id: "bench".into(), k_tc: 6e8, k_rc: 2e8, k_ac: 0.0, k_te: 0.0, k_re: 0.0, k_ae: 0.0, origin: String::new() }
    }

    #[test]
    fn cut_frame_is_right_handed_with_the_feed_projected() {
        let f = cut_frame(&Vector3::new(1.0, 1.0, 0.5), &Vector3::z()).unwrap();
        assert!((f.column(0) - Vector3::new(1.0, 1.0, 0.0).normalize()).norm() < 1e-12);
        assert!((f.column(2) - Vector3::z()).norm() < 1e-12);
        assert!((f.determinant() - 1.0).abs() < 1e-12);
        assert!(cut_frame(&Vector3::z(), &Vector3::z()).is_err());
    }

    /// The benchmark of docs/data.md section 3 as a stiff "robot" (one coordinate along x, far
    /// too stiff to matter) carrying the 922 Hz tool mode along x only: in slotting the
    /// zero-order minimum is the closed form `2 k zeta (1 + zeta) / (N K_n / 4)` = 0.298 mm,
    /// the discretization agrees at full immersion, and the margin is the diagram's depth over
    /// the planned one.
    #[test]
    /// The closed form is for ONE mode along x (the feed direction) in slotting; a symmetric
    /// x-y pair couples through the off-diagonal directional factors and chatters at a smaller
    /// depth (about 6x here), which is why an x-y mode set cannot be checked against it.
    fn benchmark_tool_on_a_rigid_robot_gives_the_closed_form_slotting_minimum() {
        let robot = LinearizedModel {
            dof_names: vec!["ground".into()],
            mass: nalgebra::DMatrix::from_element(1, 1, 1e4),
            damping: nalgebra::DMatrix::from_element(1, 1, 1e5),
            stiffness: nalgebra::DMatrix::from_element(1, 1, 1e14),
            tool_map: nalgebra::DMatrix::from_column_slice(3, 1, &[1.0, 0.0, 0.0]),
        };
        let k = 1.34e6;
        let tool_modes = ToolModes {
            modes: vec![crate::inputs::tool_modes::ToolMode {
                frequency_hz: 922.0,
                damping_ratio: 0.011,
                stiffness: [Some(k), None, None],
            }],
            estimate: None,
        };
        let pose = pose_modes(&robot, &Matrix3::identity(), &tool_modes).unwrap();
        let tool = Tool::uniform("t", 0.01, 2, 0.0);
        let material = benchmark_material();
        let planned = PlannedCut {
            tool: &tool,
            material: &material,
            engagement: Engagement { axial_depth: 1e-3, radial_depth: 0.01, mode: MillingMode::Down },
            spindle_rpm: 10000.0,
        };
        let speeds = speed_grid(5000.0, 25000.0, 400);
        let s = lobe_study(&pose.modes, &Matrix3::identity(), &planned, &speeds).unwrap();
        let zoa_min = s.zero_order.critical_depth.iter().copied().fold(f64::INFINITY, f64::min);
        let oracle = 2.0 * k * 0.011 * 1.011 / (2.0 * 2e8 / 4.0);
        assert!((zoa_min - oracle).abs() < 0.01 * oracle, "{zoa_min} vs {oracle}");
        // 1-DOF slotting with two teeth: the discretization keeps the harmonics of the
        // directional coefficient the zero-order method drops, and finds the minimum 5-10 % higher
        // (0.322 mm at 0.01 mm resolution; see full_discretization's agreement test).
        let fd_min = s.discretization.critical_depth.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(fd_min > oracle && fd_min < 1.12 * oracle, "{fd_min} vs {oracle}");
        let st = s.stability.unwrap();
        let a = s.discretization.critical_depth_at(10000.0).unwrap();
        assert!((st.margin - a / 1e-3).abs() < 1e-12);
        assert!(s.mode_coupling.is_none() && s.coupling_modes.is_empty());
    }
}
