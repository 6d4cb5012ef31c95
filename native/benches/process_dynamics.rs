//! Process dynamics, published case 2 (`docs/data.md` section 5: 10 mm end mill, a_p 10 mm, a_e 1.5 mm,
//! climb, al7075-t6, 2500 mm/min, 15,915 rpm; 40 force step averages per tooth period) for 60 s
//! of process at a fixed GP225 pose (`cargo bench -p robomach --bench process_dynamics`):
//! - `rigid_locked_exact_60s`: rigid links, joint springs (6 DOF), exact state transition,
//!   1,273,240 steps (the MuJoCo comparison model, `bench/mujoco/compare.py`; target >= 10x faster);
//! - `rigid_controlled_exact_60s`: with motor coordinates and computed-torque PD (12 DOF);
//! - `flexible_modal_1khz_60s`: Craig-Bampton links (4 modes each, 66 DOF), modes <= 1 kHz plus
//!   residual flexibility (target <= 2 s on one core);
//! - `harmonic_point`: the periodic steady state at the pose (160 harmonics);
//! - `flexible_path_modal_1khz_60s`: the flexible-link model along a 60 s toolpath (a zig-zag of
//!   100 mm lines, 1.5 mm step-over, CL points every mm, 2,500 mm/min) with the pose updates of
//!   `simulate_process` (model rebuilt and modes <= 1 kHz re-computed whenever a joint moved more
//!   than 2 mrad, 1,251 times; the state carried over in pose-invariant physical coordinates; the
//!   static response exact at every point): the "<= 2 s on one core" case. Run it on one core: `RAYON_NUM_THREADS=1 taskset -c 0 cargo bench -p robomach --bench
//!   process_dynamics -- flexible_path` (the simulation itself is sequential).
//!
//! Each iteration includes building the model at the pose and discretizing it (for the path: at
//! every re-discretization; the poses and quasi-static records are computed once outside).

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use nalgebra::Vector3;
use robomach::craig_bampton::CraigBamptonOptions;
use robomach::deviation::PointDeviation;
use robomach::frequency_response::ReceptanceWorkspace;
use robomach::harmonic_response::{HarmonicWorkspace, harmonics_for, model_periodic_response};
use robomach::milling_forces::{CuttingConditions, Engagement, Material, MillingMode, Tool, feed_per_tooth, force_history};
use robomach::multibody_assembly::{
    ComputedTorqueGains, DriveModel, FlexibleLinkAssembly, RigidLinkAssembly, flexible_links_from_estimates,
};
use robomach::process_dynamics::{ProcessSettings, simulate_process, tooth_period};
use robomach::quasi_static::{DeviationModel, OperationForces, PathPose, PathSettings, deviations, poses_along_path};
use robomach::rigid_body_dynamics::RobotInertia;
use robomach::robot::{Frame, Joints, Robot};
use robomach::time_integration::{Integrator, ModalTruncation, Scheme};
use robomach::toolpath::{ClPoint, MotionKind};
use std::hint::black_box;
use std::time::Duration;

const RPM: f64 = 15915.494;

fn case2() -> OperationForces {
    let c = CuttingConditions {
        tool: Tool::end_mill_10mm(),
        material: Material::preset("al7075-t6").expect("preset"),
        engagement: Engagement { axial_depth: 0.010, radial_depth: 0.0015, mode: MillingMode::Down },
        feed_per_tooth: feed_per_tooth(2.5 / 60.0, RPM, 2),
    };
    OperationForces { history: force_history(&c, 40, 10), spindle_rpm: RPM, teeth: 2 }
}

fn bench(c: &mut Criterion) {
    let op = case2();
    let forces: Vec<Vector3<f64>> = (0..40).map(|k| op.history.force(k)).collect();
    let h = tooth_period(&op) / 40.0;
    let steps = (60.0 / h).round() as usize;
    let robot = Robot::gp225();
    let inertia = RobotInertia::gp225(&robot);
    let tcp = Frame::from(&robomach::cell::tcp_along_flange_z(0.3));
    // The pose of the benchmark cell (table at (1.9, 0, 0.65) m, tool vertical).
    let q = Joints::from_fn(|i, _| [0.0f64, 21.7047, -16.3294, 0.0, -51.9659, 0.0][i].to_radians());
    let locked = RigidLinkAssembly::new(&robot, &inertia, &tcp, DriveModel::BrakesLocked).expect("model");
    let controlled = RigidLinkAssembly::new(&robot, &inertia, &tcp, DriveModel::ComputedTorque(ComputedTorqueGains::default()))
        .expect("model");
    let links = flexible_links_from_estimates(
        &robomach::fe::gp225_links::gp225_link_estimates(),
        8,
        &CraigBamptonOptions { max_modes: 4, ..Default::default() },
        0.02,
    )
    .expect("links");
    let flexible = FlexibleLinkAssembly::new(&robot, &inertia, links, &tcp, DriveModel::BrakesLocked).expect("model");
    let run = |model: &robomach::linearized_model::LinearizedModel| {
        let mut integ = Integrator::new(model, h, Scheme::ExactTransition).expect("discretization");
        let mut acc = Vector3::zeros();
        for k in 0..steps {
            integ.step(&forces[k % 40]);
            acc += integ.tool_deviation();
        }
        acc
    };
    let mut g = c.benchmark_group("process_dynamics");
    g.sampling_mode(SamplingMode::Flat).sample_size(10).measurement_time(Duration::from_secs(8));
    g.bench_function("rigid_locked_exact_60s", |b| b.iter(|| black_box(run(&locked.model_at(black_box(&q))))));
    g.bench_function("rigid_controlled_exact_60s", |b| b.iter(|| black_box(run(&controlled.model_at(black_box(&q))))));
    g.bench_function("flexible_modal_1khz_60s", |b| {
        b.iter(|| {
            let t = ModalTruncation::new(&flexible.model_at(black_box(&q)), 1000.0).expect("modes");
            let mut integ = Integrator::new(&t.reduced, h, Scheme::ExactTransition).expect("discretization");
            let mut acc = Vector3::zeros();
            for k in 0..steps {
                let f = &forces[k % 40];
                integ.step(f);
                acc += t.tool_deviation(&integ, f);
            }
            black_box(acc)
        })
    });
    let model = locked.model_at(&q);
    let (mut rw, mut hw) = (ReceptanceWorkspace::new(6), HarmonicWorkspace::default());
    g.bench_function("harmonic_point", |b| {
        b.iter(|| black_box(model_periodic_response(&model, &forces, tooth_period(&op), harmonics_for(40), &mut rw, &mut hw)))
    });
    // The 60 s path (same as `examples/dynamics_case2.rs`).
    let (dm, pts, poses, ops, quasi) = path_case(&robot, &op);
    let settings = ProcessSettings { modal_cutoff_hz: Some(1000.0), rediscretize_joint_change: 2e-3, ..Default::default() };
    g.bench_function("flexible_path_modal_1khz_60s", |b| {
        b.iter(|| black_box(simulate_process(&dm, &flexible, &pts, &poses, &ops, &quasi, &settings).expect("path").steps))
    });
    g.finish();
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

criterion_group!(benches, bench);
criterion_main!(benches);
