//! Where the time of the flexible-link path simulation goes (development aid):
//! `cargo run --release -p robomach --example profile_flexible_path`.
use nalgebra::Vector3;
use robomach::craig_bampton::CraigBamptonOptions;
use robomach::deviation::PointDeviation;
use robomach::multibody_assembly::{DriveModel, FlexibleLinkAssembly, flexible_links_from_estimates};
use robomach::process_dynamics::{ProcessSettings, simulate_process};
use robomach::quasi_static::{DeviationModel, OperationForces, PathPose, PathSettings, deviations, poses_along_path};
use robomach::rigid_body_dynamics::RobotInertia;
use robomach::robot::{Frame, Joints, Robot};
use robomach::time_integration::{Integrator, ModalIntegrator, ModalTruncation, Scheme};
use robomach::toolpath::{ClPoint, MotionKind};
use std::time::Instant;

fn main() {
    let robot = Robot::gp225();
    let inertia = RobotInertia::gp225(&robot);
    let tcp = Frame::from(&robomach::cell::tcp_along_flange_z(0.3));
    let links = flexible_links_from_estimates(
        &robomach::fe::gp225_links::gp225_link_estimates(),
        8,
        &CraigBamptonOptions { max_modes: 4, ..Default::default() },
        0.02,
    )
    .expect("links");
    let fa = FlexibleLinkAssembly::new(&robot, &inertia, links, &tcp, DriveModel::BrakesLocked).expect("model");
    let q = Joints::from_fn(|i, _| [0.0f64, 21.7047, -16.3294, 0.0, -51.9659, 0.0][i].to_radians());
    let n = 200;
    let t = Instant::now();
    let mut model = fa.model_at(&q);
    for _ in 0..n {
        model = fa.model_at(&q);
    }
    println!("model_at: {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / n as f64);
    let t = Instant::now();
    let mut tr = ModalTruncation::new(&model, 1000.0).expect("modes");
    for _ in 0..n {
        tr = ModalTruncation::new(&model, 1000.0).expect("modes");
    }
    println!(
        "ModalTruncation::new: {:.3} ms, {} modes of {}",
        t.elapsed().as_secs_f64() * 1e3 / n as f64,
        tr.reduced.n_dof(),
        model.n_dof()
    );
    let h = 60.0 / 15915.494 / 2.0 / 40.0;
    let t = Instant::now();
    for _ in 0..n {
        let _ = Integrator::new(&tr.reduced, h, Scheme::ExactTransition).expect("integ");
    }
    println!("Integrator::new (reduced): {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / n as f64);
    let t = Instant::now();
    for _ in 0..n {
        let _ = ModalIntegrator::new(&model, 1000.0, h, Scheme::ExactTransition).expect("integ");
    }
    println!("ModalIntegrator::new: {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / n as f64);
    let t = Instant::now();
    let eig = model.stiffness.clone().symmetric_eigen();
    for _ in 0..n {
        let _ = model.stiffness.clone().symmetric_eigen();
    }
    println!("symmetric_eigen 66: {:.3} ms ({})", t.elapsed().as_secs_f64() * 1e3 / n as f64, eig.eigenvalues[0]);
    let mut mi = ModalIntegrator::new(&model, 1000.0, h, Scheme::ExactTransition).expect("integ");
    let t = Instant::now();
    for _ in 0..n {
        mi.set_tool_map(&model.tool_map);
    }
    println!("set_tool_map: {:.3} ms", t.elapsed().as_secs_f64() * 1e3 / n as f64);
    let f = nalgebra::Vector3::new(100.0, 50.0, -30.0);
    let steps = 1_000_000;
    let t = Instant::now();
    let mut acc = nalgebra::Vector3::zeros();
    for _ in 0..steps {
        mi.step(&f);
        acc += mi.tool_deviation(&f);
    }
    println!("step: {:.3} us ({acc:?})", t.elapsed().as_secs_f64() * 1e6 / steps as f64);
    let c = robomach::milling_forces::CuttingConditions {
        tool: robomach::milling_forces::Tool::end_mill_10mm(),
        material: robomach::milling_forces::Material::preset("al7075-t6").expect("preset"),
        engagement: robomach::milling_forces::Engagement {
            axial_depth: 0.010,
            radial_depth: 0.0015,
            mode: robomach::milling_forces::MillingMode::Down,
        },
        feed_per_tooth: robomach::milling_forces::feed_per_tooth(2.5 / 60.0, 15915.494, 2),
    };
    let op = OperationForces { history: robomach::milling_forces::force_history(&c, 40, 10), spindle_rpm: 15915.494, teeth: 2 };
    let (dm, pts, poses, ops, quasi) = path_case(&robot, &op);
    for thr in [1e-3, 2e-3, 5e-3] {
        let settings = ProcessSettings { modal_cutoff_hz: Some(1000.0), rediscretize_joint_change: thr, ..Default::default() };
        let t = Instant::now();
        let r = simulate_process(&dm, &fa, &pts, &poses, &ops, &quasi, &settings).expect("path");
        println!(
            "path, threshold {thr}: {:.3} s wall, {} discretizations, {} steps, {:.1} s simulated",
            t.elapsed().as_secs_f64(),
            r.discretizations,
            r.steps,
            r.duration
        );
    }
}

type PathCase = (DeviationModel, Vec<ClPoint>, Vec<PathPose>, Vec<Option<OperationForces>>, Vec<PointDeviation>);

/// Zig-zag of 100 mm lines along x, 1.5 mm step-over, CL points every mm, on the level table at
/// (1.9, 0, 0.65) m with a vertical tool; enough lines for 60 s at 2,500 mm/min.
fn path_case(robot: &Robot, op: &OperationForces) -> PathCase {
    let cell = robomach::cell::Cell {
        table: robomach::cell::RotaryTable { pose: nalgebra::Isometry3::translation(1.9, 0.0, 0.65), tilt: 0.0, rotation: 0.0 },
        placement: robomach::cell::Placement::default(),
        tcp: robomach::cell::tcp_along_flange_z(0.3),
        tool_spin: 0.0,
    };
    let dm = DeviationModel::new(robot, &cell).expect("cell");
    let feed = 2.5 / 60.0;
    let point = |x: f64, y: f64, dir: Vector3<f64>| ClPoint {
        position: Vector3::new(x, y, 0.0),
        tool_axis: Vector3::z_axis(),
        tool_x: None,
        feed_direction: dir,
        feed,
        kind: MotionKind::Feed,
        motion: 0,
        line: 1,
        operation: 0,
        arc_length: 0.0,
    };
    let mut pts = Vec::new();
    let (mut y, mut fwd) = (-0.018, true);
    while pts.len() < (60.0 * feed / 1e-3) as usize {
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
