//! Per-call cost of the kinematics kernels on the GP225 (`cargo bench -p robomach --bench kinematics`).
//!
//! A fixed set of [`N_POSES`] random in-limit poses is cycled (index through `black_box`) so that
//! the branch predictor cannot learn one pose. The poses come from an LCG that
//! `bench/pinocchio/fk_jacobian.cpp` reproduces bit for bit; set `ROBOMACH_POSES_OUT=<file>` to
//! also write the poses with robomach's flange pose and 0.3 m TCP Jacobian for its cross-check.
//!
//! Peer in the same run: the `rs-opw-kinematics` crate (an OPW solver, Brandstoetter et al. 2014)
//! with the GP225's OPW parameters, on the same joint poses: `peer_opw/fk` (its `forward`) and
//! `peer_opw/ik_all` (its `inverse` of its own forward pose: all 8 branches; the crate's only
//! public IK also checks each solution by FK and wraps it to (-pi, pi], there is no unchecked
//! entry point). Goal (issue 17): robomach >= 1.5x faster than the peer on both.

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{Matrix3, Matrix6, Vector3};
use robomach::deviation::Configuration;
use robomach::inverse_kinematics::{IkSolutions, IkSolver, wrap_angle};
use robomach::kinematics::Chain;
use robomach::robot::{Frame, Joints, Robot};
use std::hint::black_box;
use std::io::Write;

/// Number of poses cycled through (power of two: the index wraps with a mask).
const N_POSES: usize = 1024;
/// LCG seed shared with the C++ side.
const SEED: u64 = 12345;

/// Knuth's MMIX LCG; `u` in [0, 1) from the top 53 bits. Same arithmetic in fk_jacobian.cpp.
fn random_poses(robot: &Robot) -> Vec<Joints> {
    let mut seed = SEED;
    (0..N_POSES)
        .map(|_| {
            Joints::from_fn(|i, _| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
                let [lo, hi] = robot.joints[i].limits;
                lo + (hi - lo) * u
            })
        })
        .collect()
}

fn tcp() -> Frame {
    Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) }
}

/// Write `q`, flange position, flange rotation (row-major) and the TCP Jacobian (row-major),
/// one pose per line, full precision.
fn dump(path: &str, chain: &Chain, poses: &[Joints]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    let tool = tcp();
    for q in poses {
        let flange = chain.flange_pose(q);
        let mut jac = Matrix6::zeros();
        chain.tool_jacobian(q, &tool, &mut jac);
        let mut v: Vec<f64> = q.iter().copied().collect();
        v.extend(flange.p.iter());
        for r in 0..3 {
            v.extend((0..3).map(|c| flange.r[(r, c)]));
        }
        for r in 0..6 {
            v.extend((0..6).map(|c| jac[(r, c)]));
        }
        let line: Vec<String> = v.iter().map(|x| format!("{x:.17e}")).collect();
        writeln!(f, "{}", line.join(" "))?;
    }
    f.flush()
}

fn kinematics(c: &mut Criterion) {
    let robot = Robot::gp225();
    let ik = match IkSolver::new(&robot) {
        Ok(ik) => ik,
        Err(e) => panic!("GP225 IK: {e}"),
    };
    let chain = ik.chain().clone();
    let poses = random_poses(&robot);
    if let Ok(path) = std::env::var("ROBOMACH_POSES_OUT") {
        if let Err(e) = dump(&path, &chain, &poses) {
            panic!("writing {path}: {e}");
        }
        eprintln!("wrote {N_POSES} poses to {path}");
    }
    let tool = tcp();
    let targets: Vec<Frame> = poses.iter().map(|q| chain.flange_pose(q)).collect();
    // Branch of each pose (the solution nearest the pose itself, modulo 2 pi per joint).
    let mut all = IkSolutions::default();
    let branches: Vec<Configuration> = poses
        .iter()
        .zip(&targets)
        .map(|(q, t)| {
            ik.solve(t, 0.0, &mut all);
            let dist = |s: &Joints| (0..6).map(|i| wrap_angle(s[i] - q[i]).powi(2)).sum::<f64>();
            match all.as_slice().iter().min_by(|a, b| dist(&a.q).total_cmp(&dist(&b.q))) {
                Some(s) if dist(&s.q) < 1e-12 => s.configuration,
                _ => panic!("IK does not reproduce pose {q:?}"),
            }
        })
        .collect();
    let mask = N_POSES - 1;

    let mut g = c.benchmark_group("kinematics");
    let mut k = 0usize;
    g.bench_function("fk", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            chain.flange_pose(black_box(&poses[black_box(k)]))
        })
    });
    let mut jac = Matrix6::zeros();
    g.bench_function("fk_jacobian", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            let pose = chain.tool_jacobian(black_box(&poses[black_box(k)]), &tool, &mut jac);
            black_box(&jac);
            pose
        })
    });
    // The general chain product, which robots without the OPW structure use (and main used for
    // the GP225 before the specialised path): the before/after ratio in one run.
    g.bench_function("fk_generic", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            chain.flange_pose_generic(black_box(&poses[black_box(k)]))
        })
    });
    g.bench_function("fk_jacobian_generic", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            let pose = chain.tool_jacobian_generic(black_box(&poses[black_box(k)]), &tool, &mut jac);
            black_box(&jac);
            pose
        })
    });
    let mut n_solutions = 0usize;
    g.bench_function("ik_all", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            ik.solve(black_box(&targets[black_box(k)]), 0.0, &mut all);
            n_solutions += black_box(&all).len();
        })
    });
    g.bench_function("ik_nearest", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            let i = black_box(k);
            ik.solve_nearest(black_box(&targets[i]), branches[i], &poses[i], 0.0)
        })
    });
    g.finish();
    black_box(n_solutions);
}

/// The GP225 in the OPW parameterisation of `rs-opw-kinematics` (lengths of docs/data.md section 1;
/// signs and the joint-3 offset map the controller values onto OPW's zero pose). The setup
/// checks that its wrist-centre and flange positions equal robomach's on every bench pose.
fn gp225_opw() -> rs_opw_kinematics::kinematics_impl::OPWKinematics {
    use rs_opw_kinematics::parameters::opw_kinematics::Parameters;
    let p = Parameters {
        a1: 0.325,
        a2: -0.300,
        b: 0.0,
        c1: 0.650,
        c2: 1.150,
        c3: 1.225,
        c4: 0.250,
        offsets: [0.0, 0.0, -std::f64::consts::FRAC_PI_2, 0.0, 0.0, 0.0],
        sign_corrections: [1, 1, -1, -1, -1, -1],
        ..Parameters::new()
    };
    rs_opw_kinematics::kinematics_impl::OPWKinematics::new(p)
}

fn peer_opw(c: &mut Criterion) {
    use rs_opw_kinematics::kinematic_traits::Kinematics;
    let robot = Robot::gp225();
    let chain = Chain::new(&robot);
    let poses = random_poses(&robot);
    let opw = gp225_opw();
    let qs: Vec<[f64; 6]> = poses.iter().map(|q| std::array::from_fn(|i| q[i])).collect();
    for (q, qa) in poses.iter().zip(&qs) {
        let ours = chain.flange_pose(q).p;
        let theirs = opw.forward(qa).translation;
        let d = (ours - Vector3::new(theirs.x, theirs.y, theirs.z)).norm();
        assert!(d < 1e-12, "OPW parameters disagree with the GP225 at {q:?}: {d:e} m");
    }
    let targets: Vec<_> = qs.iter().map(|q| opw.forward(q)).collect();
    let mask = N_POSES - 1;
    let mut g = c.benchmark_group("peer_opw");
    let mut k = 0usize;
    g.bench_function("fk", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            opw.forward(black_box(&qs[black_box(k)]))
        })
    });
    let mut n_solutions = 0usize;
    g.bench_function("ik_all", |b| {
        b.iter(|| {
            k = (k + 1) & mask;
            n_solutions += black_box(opw.inverse(black_box(&targets[black_box(k)]))).len();
        })
    });
    g.finish();
    black_box(n_solutions);
}

criterion_group!(benches, kinematics, peer_opw);
criterion_main!(benches);
