//! The linear dynamics of the GP225 at one pose (issue 6 "Assembly and analysis at a pose"):
//! model build, modes (Eq. 7) and a 400-frequency tool-point FRF sweep, for the rigid-link model
//! (locked brakes, 6 DOF; computed torque, 12 DOF) and the flexible-link model (Craig-Bampton beam
//! links, 4 modes each, 66 DOF; the link reduction itself is timed separately, it is done once).
//! `cargo bench -p robomach --bench dynamics_at_pose`.

use criterion::{Criterion, criterion_group, criterion_main};
use robomach::craig_bampton::CraigBamptonOptions;
use robomach::fe::gp225_links::gp225_link_estimates;
use robomach::frequency_response::{ReceptanceWorkspace, frequency_grid, receptance_at};
use robomach::modal_analysis::modal_analysis;
use robomach::multibody_assembly::{
    ComputedTorqueGains, DriveModel, FlexibleLinkAssembly, RigidLinkAssembly, flexible_links_from_estimates,
};
use robomach::rigid_body_dynamics::RobotInertia;
use robomach::robot::{Frame, Joints, Robot};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let robot = Robot::gp225();
    let inertia = RobotInertia::gp225(&robot);
    let tcp = Frame { r: nalgebra::Matrix3::identity(), p: nalgebra::Vector3::new(0.0, 0.0, 0.3) };
    let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
    let omegas: Vec<f64> = frequency_grid(1.0, 200.0, 400, true).iter().map(|f| 2.0 * std::f64::consts::PI * f).collect();
    let mut g = c.benchmark_group("dynamics_at_pose");
    for (name, drives) in [
        ("rigid_locked", DriveModel::BrakesLocked),
        ("rigid_computed_torque", DriveModel::ComputedTorque(ComputedTorqueGains::default())),
    ] {
        let asm = RigidLinkAssembly::new(&robot, &inertia, &tcp, drives).expect("assembly");
        let mut model = asm.model_at(&q);
        g.bench_function(format!("{name}/build_in_place"), |b| b.iter(|| asm.update(black_box(&q), &mut model)));
        g.bench_function(format!("{name}/modes"), |b| b.iter(|| modal_analysis(black_box(&model)).expect("modes")));
        let mut ws = ReceptanceWorkspace::new(model.n_dof());
        g.bench_function(format!("{name}/frf_400"), |b| {
            b.iter(|| {
                for &w in &omegas {
                    black_box(receptance_at(&model, w, &mut ws).expect("frf"));
                }
            })
        });
        g.bench_function(format!("{name}/build_modes_frf_400"), |b| {
            b.iter(|| {
                asm.update(black_box(&q), &mut model);
                black_box(modal_analysis(&model).expect("modes"));
                for &w in &omegas {
                    black_box(receptance_at(&model, w, &mut ws).expect("frf"));
                }
            })
        });
    }
    let cb = CraigBamptonOptions { max_modes: 4, ..CraigBamptonOptions::default() };
    let est = gp225_link_estimates();
    g.sample_size(10);
    g.bench_function("flexible/craig_bampton_6_links", |b| {
        b.iter(|| flexible_links_from_estimates(&est, 8, &cb, 0.02).expect("links"))
    });
    let links = flexible_links_from_estimates(&est, 8, &cb, 0.02).expect("links");
    let asm = FlexibleLinkAssembly::new(&robot, &inertia, links, &tcp, DriveModel::BrakesLocked).expect("assembly");
    let model = asm.model_at(&q);
    g.bench_function("flexible/build", |b| b.iter(|| asm.model_at(black_box(&q))));
    g.bench_function("flexible/modes", |b| b.iter(|| modal_analysis(black_box(&model)).expect("modes")));
    let mut ws = ReceptanceWorkspace::new(model.n_dof());
    g.bench_function("flexible/frf_400", |b| {
        b.iter(|| {
            for &w in &omegas {
                black_box(receptance_at(&model, w, &mut ws).expect("frf"));
            }
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
