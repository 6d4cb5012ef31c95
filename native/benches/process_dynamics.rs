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
//!   static response exact at every point): the "<= 2 s on one core" case. Run it on
//!   one core: `RAYON_NUM_THREADS=1 taskset -c 0 cargo bench -p robomach --bench
//!   process_dynamics -- flexible_path` (the simulation itself is sequential). The case is
//!   defined once in `benches/common/case2_path.rs`; the example `dynamics_case2` times the same
//!   call once (wall and CPU), this bench takes criterion's mean of it.
//!
//! Each iteration includes building the model at the pose and discretizing it (for the path: at
//! every re-discretization; the poses and quasi-static records are computed once outside).

use criterion::{Criterion, SamplingMode, criterion_group, criterion_main};
use nalgebra::Vector3;
use robomach::frequency_response::ReceptanceWorkspace;
use robomach::harmonic_response::{HarmonicWorkspace, harmonics_for, model_periodic_response};
use robomach::multibody_assembly::{ComputedTorqueGains, DriveModel, RigidLinkAssembly};
use robomach::process_dynamics::{simulate_process, tooth_period};
use robomach::rigid_body_dynamics::RobotInertia;
use robomach::robot::{Frame, Joints, Robot};
use robomach::time_integration::{Integrator, ModalTruncation, Scheme};
use std::hint::black_box;
use std::time::Duration;

#[path = "common/case2_path.rs"]
mod case2_path;
use case2_path::{case2_forces, flexible_assembly, flexible_path_settings, path_case};

fn bench(c: &mut Criterion) {
    let op = case2_forces();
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
    let flexible = flexible_assembly(&robot, &inertia, &tcp);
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
    // The 60 s path: the same call the example `dynamics_case2` times (`common/case2_path.rs`).
    let (dm, pts, poses, ops, quasi) = path_case(&robot, &op);
    let settings = flexible_path_settings();
    g.bench_function("flexible_path_modal_1khz_60s", |b| {
        b.iter(|| black_box(simulate_process(&dm, &flexible, &pts, &poses, &ops, &quasi, &settings).expect("path").steps))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
