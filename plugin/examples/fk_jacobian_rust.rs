//! The Rust side of `bench/python_overhead/fk_jacobian.py`: per-pose cost of fk and fk+jacobian
//! on the poses the Python side uses.
//!
//! `cargo run --release -p robomach-python --example fk_jacobian_rust -- POSES.f64 [REPEATS]`
//! reads N x 6 joint values [rad] (raw little-endian f64) and prints one JSON object per line
//! (best of REPEATS, default 5) for: the plain per-pose loop over the core (`Chain::tool_pose`,
//! `Chain::tool_jacobian`, serial) and the binding's batch kernels (`kernels::fk`,
//! `kernels::fk_jacobian`, parallel per `RAYON_NUM_THREADS`). The tool is 0.3 m along flange z.

use nalgebra::{Matrix3, Matrix6, Vector3};
use robomach::kinematics::Chain;
use robomach::robot::{Frame, Joints, Robot};
use robomach_python::kernels;
use std::hint::black_box;
use std::time::Instant;

fn best_ns_per_pose(n: usize, repeats: usize, mut f: impl FnMut()) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let t = Instant::now();
        f();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best * 1e9 / n as f64
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let path = args.next().ok_or("usage: fk_jacobian_rust POSES.f64 [REPEATS]")?;
    let repeats: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(5);
    let bytes = std::fs::read(&path)?;
    let q: Vec<f64> =
        bytes.chunks_exact(8).map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])).collect();
    let n = q.len() / 6;
    if n == 0 || q.len() % 6 != 0 {
        return Err(format!("{path}: expected N x 6 f64 values, got {}", q.len()).into());
    }
    let chain = Chain::new(&Robot::gp225());
    let tool = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
    let threads = rayon::current_num_threads();
    let report =
        |name: &str, ns: f64| println!("{{\"case\": \"{name}\", \"ns_per_pose\": {ns:.3}, \"threads\": {threads}, \"n\": {n}}}");

    let mut poses = vec![Frame::identity(); n];
    let ns = best_ns_per_pose(n, repeats, || {
        for (k, out) in poses.iter_mut().enumerate() {
            let j = &q[6 * k..6 * k + 6];
            *out = chain.tool_pose(&Joints::from_column_slice(j), &tool);
        }
        black_box(&poses);
    });
    report("core_loop_fk", ns);
    let mut both = vec![(Frame::identity(), Matrix6::zeros()); n];
    let ns = best_ns_per_pose(n, repeats, || {
        for (k, (p, jac)) in both.iter_mut().enumerate() {
            let j = &q[6 * k..6 * k + 6];
            *p = chain.tool_jacobian(&Joints::from_column_slice(j), &tool, jac);
        }
        black_box(&both);
    });
    report("core_loop_fk_jacobian", ns);

    let mut out = vec![0.0; 16 * n];
    let ns = best_ns_per_pose(n, repeats, || {
        kernels::fk(&chain, &tool, &q, &mut out);
        black_box(&out);
    });
    report("kernel_fk", ns);
    let (mut p, mut j) = (vec![0.0; 16 * n], vec![0.0; 36 * n]);
    let ns = best_ns_per_pose(n, repeats, || {
        kernels::fk_jacobian(&chain, &tool, &q, &mut p, &mut j);
        black_box((&p, &j));
    });
    report("kernel_fk_jacobian", ns);
    Ok(())
}
