//! The robot's natural frequencies, mode shapes and 3x3 tool-point receptance at one pose
//! (`docs/model.md` section 2, Eq. 6-7), from the dynamic model of
//! [`crate::pipeline::dynamic_model`] (rigid or Craig-Bampton flexible links, joint springs,
//! motors locked or under computed-torque control). Written by [`crate::outputs::modal_tables`].

use crate::inputs::dynamics::DynamicsSettings;
use crate::inputs::job_inputs::UserLinkData;
use crate::pipeline::dynamic_model::build_dynamic_model;
use robomach::frequency_response::{C64, frequency_grid, tool_receptance};
use robomach::linearized_model::LinearizedModel;
use robomach::process_dynamics::ModelAtPose;
use robomach::robot::{Frame, Joints, Robot};

/// The model at the requested pose and a description of it.
#[derive(Debug, Clone)]
pub struct PoseModel {
    /// The linear model.
    pub model: LinearizedModel,
    /// Lines describing robot, pose, model options and which data are estimates.
    pub description: Vec<String>,
    /// Joint spring stiffnesses [N m/rad] (of the first six coordinates).
    pub spring_stiffness: [f64; 6],
}

/// The model of `settings` (with the user links' files `user_links`) for `robot` with the tool
/// centre point `tcp` at the controller joint values `q` [rad]; `q_label` is how the pose is
/// named in the description (the joint values as the user wrote them, in degrees).
pub fn pose_model(
    robot: &Robot,
    tcp: &Frame,
    settings: &DynamicsSettings,
    user_links: &[UserLinkData],
    q: &Joints,
    q_label: &str,
) -> Result<PoseModel, String> {
    if !robot.within_limits(q, 0.0) {
        return Err(format!("--q-deg: {q_label} is outside the joint limits of {}", robot.name));
    }
    let (assembly, lines) = build_dynamic_model(robot, tcp, settings, user_links)?;
    let model = assembly.model_at(q);
    let mut description =
        vec![format!("{} at q = [{}] deg, TCP {:.1} mm from the flange", robot.name, q_label, tcp.p.norm() * 1e3)];
    description.extend(lines);
    description.push(format!("{} generalized coordinates", model.n_dof()));
    let spring_stiffness = std::array::from_fn(|j| robot.joints[j].stiffness);
    Ok(PoseModel { model, description, spring_stiffness })
}

/// Frequency sweep of `robomach frf`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sweep {
    /// Lowest frequency [Hz].
    pub f_min_hz: f64,
    /// Highest frequency [Hz].
    pub f_max_hz: f64,
    /// Number of frequencies.
    pub points: usize,
    /// Logarithmic spacing.
    pub log: bool,
}

impl Sweep {
    /// Checks the range and count (errors name the CLI options).
    pub fn validate(&self) -> Result<(), String> {
        let s = self;
        if !(s.f_min_hz.is_finite() && s.f_max_hz.is_finite() && s.f_min_hz >= 0.0 && s.f_max_hz > s.f_min_hz) {
            return Err(format!("frequency range: need 0 <= --f-min-hz < --f-max-hz, got {} .. {}", s.f_min_hz, s.f_max_hz));
        }
        if s.log && s.f_min_hz <= 0.0 {
            return Err("--log needs --f-min-hz > 0".into());
        }
        if !(2..=100_000).contains(&s.points) {
            return Err(format!("--points: expected 2 to 100000, got {}", s.points));
        }
        Ok(())
    }
}

/// The tool-point receptance of `pm` over `sweep`: the frequencies [Hz] and H(f) [m/N] (force
/// direction j to displacement direction i, robot base).
pub fn receptance_sweep(pm: &PoseModel, sweep: &Sweep) -> Result<(Vec<f64>, Vec<nalgebra::Matrix3<C64>>), String> {
    sweep.validate()?;
    let f = frequency_grid(sweep.f_min_hz, sweep.f_max_hz, sweep.points, sweep.log);
    let h = tool_receptance(&pm.model, &f).map_err(|e| e.to_string())?;
    Ok((f, h))
}
