//! The 60 s case-2 path with flexible links: one definition for the criterion bench
//! (`benches/process_dynamics.rs`, `flexible_path_modal_1khz_60s`) and the example
//! (`examples/dynamics_case2.rs`), so both time the same call, [`simulate_process`] on
//! [`path_case`] with [`flexible_assembly`] and [`flexible_path_settings`].
//!
//! Published case 2 (`docs/data.md` section 5): 10 mm end mill, a_p 10 mm, a_e 1.5 mm, climb,
//! al7075-t6, 2500 mm/min, 15,915 rpm, 40 force step averages per tooth period.
//!
//! [`simulate_process`]: robomach::process_dynamics::simulate_process

use nalgebra::Vector3;
use robomach::craig_bampton::CraigBamptonOptions;
use robomach::deviation::PointDeviation;
use robomach::milling_forces::{CuttingConditions, Engagement, Material, MillingMode, Tool, feed_per_tooth, force_history};
use robomach::multibody_assembly::{DriveModel, FlexibleLinkAssembly, flexible_links_from_estimates};
use robomach::process_dynamics::ProcessSettings;
use robomach::quasi_static::{DeviationModel, OperationForces, PathPose, PathSettings, deviations, poses_along_path};
use robomach::rigid_body_dynamics::RobotInertia;
use robomach::robot::{Frame, Joints, Robot};
use robomach::toolpath::{ClPoint, MotionKind};

/// Spindle speed of case 2 [rpm].
pub const RPM: f64 = 15915.494;
/// Feed of case 2 [m/s] (2,500 mm/min).
pub const FEED: f64 = 2.5 / 60.0;
/// Simulated process time [s].
pub const DURATION: f64 = 60.0;

/// The case-2 cutting forces (40 step averages per tooth period).
pub fn case2_forces() -> OperationForces {
    let c = CuttingConditions {
        tool: Tool::end_mill_10mm(),
        material: Material::preset("al7075-t6").expect("preset"),
        engagement: Engagement { axial_depth: 0.010, radial_depth: 0.0015, mode: MillingMode::Down },
        feed_per_tooth: feed_per_tooth(FEED, RPM, 2),
    };
    OperationForces { history: force_history(&c, 40, 10), spindle_rpm: RPM, teeth: 2 }
}

/// The benchmark cell: GP225, level table at (1.9, 0, 0.65) m, 0.3 m TCP along the flange z.
pub fn case2_cell() -> robomach::cell::Cell {
    robomach::cell::Cell {
        table: robomach::cell::RotaryTable { pose: nalgebra::Isometry3::translation(1.9, 0.0, 0.65), tilt: 0.0, rotation: 0.0 },
        placement: robomach::cell::Placement::default(),
        tcp: robomach::cell::tcp_along_flange_z(0.3),
        tool_spin: 0.0,
    }
}

/// Flexible links (Craig-Bampton, 4 modes per link, 8 elements, 2 % damping), locked drives.
pub fn flexible_assembly(robot: &Robot, inertia: &RobotInertia, tcp: &Frame) -> FlexibleLinkAssembly {
    let links = flexible_links_from_estimates(
        &robomach::fe::gp225_links::gp225_link_estimates(),
        8,
        &CraigBamptonOptions { max_modes: 4, ..Default::default() },
        0.02,
    )
    .expect("links");
    FlexibleLinkAssembly::new(robot, inertia, links, tcp, DriveModel::BrakesLocked).expect("model")
}

/// Modes <= 1 kHz plus residual flexibility, re-computed after 2 mrad of joint motion (the job
/// file's flexible default).
pub fn flexible_path_settings() -> ProcessSettings {
    ProcessSettings { modal_cutoff_hz: Some(1000.0), rediscretize_joint_change: 2e-3, ..Default::default() }
}

/// The path's model, points, poses, operations and quasi-static records.
pub type PathCase = (DeviationModel, Vec<ClPoint>, Vec<PathPose>, Vec<Option<OperationForces>>, Vec<PointDeviation>);

/// A cutting CL point of the case at `(x, y, 0)` [m] in the part frame, feeding along `dir` at
/// [`FEED`] with a vertical tool.
pub fn cl_point(x: f64, y: f64, dir: Vector3<f64>) -> ClPoint {
    ClPoint {
        position: Vector3::new(x, y, 0.0),
        tool_axis: Vector3::z_axis(),
        tool_x: None,
        feed_direction: dir,
        feed: FEED,
        kind: MotionKind::Feed,
        motion: 0,
        line: 1,
        operation: 0,
        arc_length: 0.0,
    }
}

/// Zig-zag of 100 mm lines along x, 1.5 mm step-over, CL points every mm, on the case-2 cell
/// with a vertical tool; enough lines for 60 s at 2,500 mm/min.
pub fn path_case(robot: &Robot, op: &OperationForces) -> PathCase {
    let dm = DeviationModel::new(robot, &case2_cell()).expect("cell");
    let point = cl_point;
    let mut pts = Vec::new();
    let (mut y, mut fwd) = (-0.018, true);
    while pts.len() < (DURATION * FEED / 1e-3) as usize {
        for k in 0..=100 {
            let x = if fwd { -0.05 + k as f64 * 1e-3 } else { 0.05 - k as f64 * 1e-3 };
            let dir = if k == 0 {
                Vector3::y()
            } else if fwd {
                Vector3::x()
            } else {
                -Vector3::x()
            };
            pts.push(point(x, y, dir));
        }
        y += 0.0015;
        fwd = !fwd;
    }
    let home = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
    let poses = poses_along_path(&dm, &pts, &PathSettings { home, ..Default::default() });
    let ops = vec![Some(op.clone())];
    let quasi = deviations(&dm, &pts, &poses, &ops, &|_, _| {});
    (dm, pts, poses, ops, quasi)
}
