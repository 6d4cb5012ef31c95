//! The vectorized loops behind the Python methods: pure Rust over flat row-major `f64` slices
//! (no Python types), so that they run with the GIL released and the benchmark example times
//! exactly what Python calls.
//!
//! Layouts (row-major, one record per pose): joints 6 values [rad]; a pose 16 values (4x4
//! homogeneous matrix, translation [m] in the last column); a 6x6 matrix 36 values. Large
//! batches are split into chunks of [`CHUNK`] poses that rayon spreads over its threads; nothing
//! is allocated per pose (every workspace lives on the stack of the chunk's loop).

use nalgebra::{Matrix3, Matrix6, Vector3};
use rayon::prelude::*;
use robomach::deviation::Configuration;
use robomach::inverse_kinematics::{IkSolutions, IkSolver};
use robomach::joint_compliance::cartesian_compliance;
use robomach::kinematics::Chain;
use robomach::robot::{Frame, Joints, NJ};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Poses per parallel work item.
pub const CHUNK: usize = 1024;
/// Below this many poses the loop runs on the calling thread (rayon's hand-off costs more).
pub const PARALLEL_MIN_POSES: usize = 4 * CHUNK;
/// Number of closed-form IK branches (front/back x elbow up/down x wrist noflip/flip).
pub const IK_BRANCHES: usize = 8;
/// Tolerance on `R^T R = I` and the last row `[0 0 0 1]` of an input pose.
pub const POSE_TOLERANCE: f64 = 1e-6;

/// Run `f(input record, output record)` for every pose, in parallel for large batches.
fn for_each_pose<F>(input: &[f64], in_len: usize, out: &mut [f64], out_len: usize, f: F)
where
    F: Fn(&[f64], &mut [f64]) + Sync,
{
    let n = input.len() / in_len;
    debug_assert_eq!(out.len(), n * out_len);
    let run = |inp: &[f64], o: &mut [f64]| {
        for (i, o) in inp.chunks_exact(in_len).zip(o.chunks_exact_mut(out_len)) {
            f(i, o);
        }
    };
    if n < PARALLEL_MIN_POSES {
        run(input, out);
    } else {
        input.par_chunks(CHUNK * in_len).zip(out.par_chunks_mut(CHUNK * out_len)).for_each(|(i, o)| run(i, o));
    }
}

/// Joints from a 6-value record [rad].
#[inline(always)]
fn joints(r: &[f64]) -> Joints {
    Joints::from_fn(|i, _| r[i])
}

/// Write a frame as a row-major 4x4 homogeneous matrix.
#[inline(always)]
fn write_pose(t: &Frame, o: &mut [f64]) {
    for r in 0..3 {
        o[4 * r] = t.r[(r, 0)];
        o[4 * r + 1] = t.r[(r, 1)];
        o[4 * r + 2] = t.r[(r, 2)];
        o[4 * r + 3] = t.p[r];
    }
    o[12] = 0.0;
    o[13] = 0.0;
    o[14] = 0.0;
    o[15] = 1.0;
}

/// Write a 6x6 matrix row-major.
#[inline(always)]
fn write_6x6(m: &Matrix6<f64>, o: &mut [f64]) {
    for r in 0..6 {
        for c in 0..6 {
            o[6 * r + c] = m[(r, c)];
        }
    }
}

/// A frame from a row-major 4x4 record, if it is a rigid transform within [`POSE_TOLERANCE`].
pub fn read_pose(m: &[f64]) -> Option<Frame> {
    let r = Matrix3::new(m[0], m[1], m[2], m[4], m[5], m[6], m[8], m[9], m[10]);
    let p = Vector3::new(m[3], m[7], m[11]);
    let finite = m.iter().all(|v| v.is_finite());
    let last = (m[12].abs() + m[13].abs() + m[14].abs() + (m[15] - 1.0).abs()) <= POSE_TOLERANCE;
    let orthonormal = (r.transpose() * r - Matrix3::identity()).amax() <= POSE_TOLERANCE && r.determinant() > 0.0;
    (finite && last && orthonormal).then_some(Frame { r, p })
}

/// Tool poses `T_b_tool(q)` [m] (Eq. 2): 6 joints in, 16 out per pose.
pub fn fk(chain: &Chain, tool: &Frame, q: &[f64], out: &mut [f64]) {
    for_each_pose(q, NJ, out, 16, |q, o| write_pose(&chain.tool_pose(&joints(q), tool), o));
}

/// Geometric Jacobians at the tool point (see [`Chain::tool_jacobian`]): 36 out per pose.
pub fn jacobian(chain: &Chain, tool: &Frame, q: &[f64], out: &mut [f64]) {
    for_each_pose(q, NJ, out, 36, |q, o| {
        let mut jac = Matrix6::zeros();
        chain.tool_jacobian(&joints(q), tool, &mut jac);
        write_6x6(&jac, o);
    });
}

/// Tool poses (16 per pose into `poses`) and Jacobians (36 per pose into `jacs`) in one pass:
/// one chain product per pose.
pub fn fk_jacobian(chain: &Chain, tool: &Frame, q: &[f64], poses: &mut [f64], jacs: &mut [f64]) {
    let run = |q: &[f64], p: &mut [f64], j: &mut [f64]| {
        for ((q, p), j) in q.chunks_exact(NJ).zip(p.chunks_exact_mut(16)).zip(j.chunks_exact_mut(36)) {
            let mut jac = Matrix6::zeros();
            let t = chain.tool_jacobian(&joints(q), tool, &mut jac);
            write_pose(&t, p);
            write_6x6(&jac, j);
        }
    };
    if q.len() / NJ < PARALLEL_MIN_POSES {
        run(q, poses, jacs);
    } else {
        q.par_chunks(CHUNK * NJ)
            .zip(poses.par_chunks_mut(CHUNK * 16))
            .zip(jacs.par_chunks_mut(CHUNK * 36))
            .for_each(|((q, p), j)| run(q, p, j));
    }
}

/// Cartesian compliance `C = J K^-1 J^T` at the tool (Eq. 10-11): 36 out per pose.
pub fn compliance(chain: &Chain, tool: &Frame, stiffness: &Joints, q: &[f64], out: &mut [f64]) {
    for_each_pose(q, NJ, out, 36, |q, o| {
        let mut jac = Matrix6::zeros();
        chain.tool_jacobian(&joints(q), tool, &mut jac);
        write_6x6(&cartesian_compliance(&jac, stiffness), o);
    });
}

/// The configuration of IK branch slot `b`: bit 0 back, bit 1 elbow down, bit 2 flip.
pub fn branch_configuration(b: usize) -> Configuration {
    Configuration { back: b & 1 != 0, elbow_down: b & 2 != 0, flip: b & 4 != 0 }
}

/// The slot of a configuration (inverse of [`branch_configuration`]).
#[inline]
fn branch_slot(c: &Configuration) -> usize {
    usize::from(c.back) | usize::from(c.elbow_down) << 1 | usize::from(c.flip) << 2
}

/// All closed-form IK solutions of tool poses (16 in per pose): per pose 8 x 6 joints [rad]
/// (NaN where the branch has no solution inside the limits shrunk by `margin`) and 8 validity
/// flags (true = solution). Returns the index of the first pose that is not a rigid transform.
pub fn ik(
    solver: &IkSolver,
    tool_inverse: &Frame,
    margin: f64,
    poses: &[f64],
    q_out: &mut [f64],
    valid: &mut [bool],
) -> Result<(), usize> {
    let n = poses.len() / 16;
    let bad = AtomicUsize::new(usize::MAX);
    let one = |k: usize, m: &[f64], q: &mut [f64], v: &mut [bool]| {
        q.fill(f64::NAN);
        v.fill(false);
        let Some(target) = read_pose(m) else {
            bad.fetch_min(k, Ordering::Relaxed);
            return;
        };
        let mut sols = IkSolutions::default();
        solver.solve(&target.compose(tool_inverse), margin, &mut sols);
        for s in sols.as_slice() {
            let b = branch_slot(&s.configuration);
            if !v[b] {
                v[b] = true;
                q[b * NJ..(b + 1) * NJ].copy_from_slice(s.q.as_slice());
            }
        }
    };
    let run = |first: usize, p: &[f64], q: &mut [f64], v: &mut [bool]| {
        for (k, ((m, q), v)) in
            p.chunks_exact(16).zip(q.chunks_exact_mut(IK_BRANCHES * NJ)).zip(v.chunks_exact_mut(IK_BRANCHES)).enumerate()
        {
            one(first + k, m, q, v);
        }
    };
    if n < PARALLEL_MIN_POSES {
        run(0, poses, q_out, valid);
    } else {
        poses
            .par_chunks(CHUNK * 16)
            .zip(q_out.par_chunks_mut(CHUNK * IK_BRANCHES * NJ))
            .zip(valid.par_chunks_mut(CHUNK * IK_BRANCHES))
            .enumerate()
            .for_each(|(c, ((p, q), v))| run(c * CHUNK, p, q, v));
    }
    match bad.into_inner() {
        usize::MAX => Ok(()),
        k => Err(k),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use robomach::robot::Robot;

    fn poses(n: usize) -> Vec<f64> {
        let mut seed = 7u64;
        (0..n * NJ)
            .map(|_| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 3.0
            })
            .collect()
    }

    #[test]
    fn parallel_and_serial_paths_agree_with_the_core() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let tool = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        for n in [3, PARALLEL_MIN_POSES + 17] {
            let q = poses(n);
            let (mut a, mut j) = (vec![0.0; n * 16], vec![0.0; n * 36]);
            fk_jacobian(&chain, &tool, &q, &mut a, &mut j);
            let mut jj = vec![0.0; n * 36];
            jacobian(&chain, &tool, &q, &mut jj);
            assert_eq!(j, jj);
            let mut p = vec![0.0; n * 16];
            fk(&chain, &tool, &q, &mut p);
            for k in [0, n / 2, n - 1] {
                let t = chain.tool_pose(&joints(&q[k * NJ..]), &tool);
                assert_eq!(p[k * 16 + 3], t.p.x);
                assert_eq!(&a[k * 16..k * 16 + 16], &p[k * 16..k * 16 + 16]);
            }
        }
    }

    #[test]
    fn ik_slots_follow_the_labels_and_bad_poses_are_reported() {
        let robot = Robot::gp225();
        let solver = IkSolver::new(&robot).unwrap();
        let chain = Chain::new(&robot);
        let q: Vec<f64> = [20.0f64, 10.0, -20.0, 40.0, -50.0, 30.0].iter().map(|d| d.to_radians()).collect();
        let mut pose = vec![0.0; 16];
        fk(&chain, &Frame::identity(), &q, &mut pose);
        pose.extend(std::iter::repeat_n(0.0, 16)); // an all-zero matrix is no pose
        let (mut qo, mut v) = (vec![0.0; 2 * 48], vec![false; 16]);
        assert_eq!(ik(&solver, &Frame::identity(), 0.0, &pose, &mut qo, &mut v), Err(1));
        // front elbow-up noflip and flip only (see the core's unreachable_and_out_of_limits)
        assert_eq!(&v[..8], &[true, false, false, false, true, false, false, false]);
        assert!((0..6).all(|i| (qo[i] - q[i]).abs() < 1e-9));
        assert!(qo[6..24].iter().all(|x| x.is_nan()));
        assert_eq!(branch_configuration(4).label(), "front/up/flip");
    }
}
