//! Stiffness at one pose and on a grid: the static stiffness of Eq. 10-11 and the Eq. 15 axis
//! stiffnesses (`docs/model.md` sections 4 and 6.1, robomach core
//! [`robomach::joint_compliance`] and [`robomach::stiffness_map`]).

use crate::pipeline::Progress;
use nalgebra::Vector3;
use robomach::cell::Cell;
use robomach::joint_compliance::{StaticStiffness, static_stiffness};
use robomach::kinematics::Chain;
use robomach::quasi_static::PathSettings;
use robomach::robot::{Frame, Joints, Robot};
use robomach::stiffness_map::{MapGrid, MapModel, MapPoint, MapSettings, best_over_spin, stiffness_map};
use std::time::Instant;

/// The stiffness of `robot` at the controller joint values `q` [rad] with the tool centre point
/// `tcp` under `force` [N] (robot base), and the tool pose there.
#[derive(Debug, Clone)]
pub struct PoseStiffness {
    /// The tool pose in the robot base.
    pub pose: Frame,
    /// Deflection, Eq. 15 stiffnesses, compliance and the 6x6 stiffness (if not singular).
    pub stiffness: StaticStiffness,
}

/// [`PoseStiffness`] at `q`; `q_label` names the pose in the error when it is outside the limits.
pub fn pose_stiffness(
    robot: &Robot,
    tcp: &Frame,
    q: &Joints,
    force: &Vector3<f64>,
    q_label: &str,
) -> Result<PoseStiffness, String> {
    if !robot.within_limits(q, 0.0) {
        return Err(format!("--q-deg: {q_label} is outside the joint limits of {}", robot.name));
    }
    let chain = Chain::new(robot);
    let stiffness = static_stiffness(&chain, q, tcp, &robot.stiffness(), force);
    Ok(PoseStiffness { pose: chain.tool_pose(q, tcp), stiffness })
}

/// An Eq. 15 stiffness map and how long it took.
#[derive(Debug, Clone)]
pub struct StiffnessMapRun {
    /// One point per grid node (grid order).
    pub points: Vec<MapPoint>,
    /// Wall-clock seconds.
    pub seconds: f64,
}

/// The Eq. 15 map of `robot` in `cell` on `grid` (table frame), with `path`'s limit margin and
/// home pose; with `best_spin = Some(n)`, the best of `n` rotations about the tool axis per node.
pub fn stiffness_map_run(
    robot: &Robot,
    cell: &Cell,
    path: &PathSettings,
    grid: &MapGrid,
    best_spin: Option<usize>,
    progress: &dyn Progress,
) -> Result<StiffnessMapRun, String> {
    let model = MapModel::new(robot, cell).map_err(|e| e.to_string())?;
    let settings =
        MapSettings { force: robomach::joint_compliance::EQ15_FORCE, limit_margin: path.limit_margin, home: path.home };
    let bar = progress.start("map", grid.len());
    let t0 = Instant::now();
    let points = match best_spin {
        Some(n) => best_over_spin(&model, grid, &settings, n, &|d, t| bar.update(d, t)),
        None => stiffness_map(&model, grid, &settings, &|d, t| bar.update(d, t)),
    };
    bar.finish();
    Ok(StiffnessMapRun { points, seconds: t0.elapsed().as_secs_f64() })
}
