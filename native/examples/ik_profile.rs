//! A plain loop over `IkSolver::solve` for instruction counting, which stays repeatable on a
//! loaded machine (timings there do not): `valgrind --tool=callgrind target/release/examples/ik_profile 20000`.
//! Timings are the criterion benchmark's job (`cargo bench -p robomach --bench kinematics`).
use robomach::inverse_kinematics::{IkSolutions, IkSolver};
use robomach::robot::{Joints, Robot};
use std::hint::black_box;
fn main() {
    let robot = Robot::gp225();
    let ik = IkSolver::new(&robot).expect("ik");
    let chain = ik.chain().clone();
    let mut seed: u64 = 12345;
    let poses: Vec<Joints> = (0..1024)
        .map(|_| {
            Joints::from_fn(|i, _| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
                let [lo, hi] = robot.joints[i].limits;
                lo + (hi - lo) * u
            })
        })
        .collect();
    let targets: Vec<_> = poses.iter().map(|q| chain.flange_pose(q)).collect();
    let mut all = IkSolutions::default();
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(200_000);
    let mut total = 0;
    let t = std::time::Instant::now();
    for k in 0..n {
        ik.solve(black_box(&targets[k & 1023]), 0.0, &mut all);
        total += all.len();
    }
    println!("{:.1} ns/solve ({total})", t.elapsed().as_nanos() as f64 / n as f64);
}
