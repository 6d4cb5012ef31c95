//! Forward kinematics and the geometric Jacobian of a 6R chain (`docs/model.md` Eq. 2, 3).
//!
//! [`Chain`] is the compiled, immutable form of a [`Robot`]'s kinematics used in hot loops:
//! origins as rotation matrices, each joint axis classified (principal axes get a 12-multiply
//! rotation update instead of a full Rodrigues matrix). An ortho-parallel arm with a spherical
//! wrist (the GP225 and most industrial 6R arms) takes the specialised path of
//! [`crate::opw_kinematics`], which [`Chain::new`] selects after checking that both agree to 1e-12;
//! `*_generic` keep the general product for every chain. Nothing here allocates.

use crate::opw_kinematics::OpwKinematics;
use crate::robot::{Frame, Joints, NJ, Robot};
use nalgebra::{Matrix3, Matrix6, Vector3};

/// How a joint rotates in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
enum AxisKind {
    /// About +x (sign folded into the angle).
    X(f64),
    /// About +y.
    Y(f64),
    /// About +z.
    Z(f64),
    /// About an arbitrary unit axis (Rodrigues' formula).
    General(Vector3<f64>),
}

/// Rotation matrix about `axis` by `theta`, Rodrigues' formula `R = I + sin K + (1 - cos) K^2`.
#[inline]
pub fn axis_rotation(axis: &Vector3<f64>, theta: f64) -> Matrix3<f64> {
    let (s, c) = theta.sin_cos();
    let k = axis.cross_matrix();
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// Compiled kinematic chain of a [`Robot`].
#[derive(Debug, Clone, PartialEq)]
pub struct Chain {
    origin: [Frame; NJ],
    kind: [AxisKind; NJ],
    axis: [Vector3<f64>; NJ],
    sign: [f64; NJ],
    offset: [f64; NJ],
    flange: Frame,
    /// The specialised form, where the geometry is ortho-parallel with a spherical wrist.
    opw: Option<Box<OpwKinematics>>,
}

/// World frames of every joint at a configuration, written by [`Chain::frames`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChainFrames {
    /// World pose of each joint frame after its rotation.
    pub joint: [Frame; NJ],
    /// World unit axis of each joint, already multiplied by the joint's sign so that it is the
    /// axis of rotation for a positive controller value.
    pub axis: [Vector3<f64>; NJ],
    /// Flange pose (ROS `tool0`, DH frame 6).
    pub flange: Frame,
}

impl Chain {
    /// Compile the kinematics of `robot`.
    pub fn new(robot: &Robot) -> Self {
        let classify = |a: &Vector3<f64>| -> AxisKind {
            let exact = |i: usize| a[i].abs() == 1.0 && (0..3).all(|k| k == i || a[k] == 0.0);
            if exact(0) {
                AxisKind::X(a[0])
            } else if exact(1) {
                AxisKind::Y(a[1])
            } else if exact(2) {
                AxisKind::Z(a[2])
            } else {
                AxisKind::General(*a)
            }
        };
        let mut chain = Chain {
            origin: std::array::from_fn(|i| Frame::from(&robot.joints[i].origin)),
            kind: std::array::from_fn(|i| classify(&robot.joints[i].axis.into_inner())),
            axis: std::array::from_fn(|i| robot.joints[i].axis.into_inner()),
            sign: std::array::from_fn(|i| robot.joints[i].sign),
            offset: std::array::from_fn(|i| robot.joints[i].offset),
            flange: Frame::from(&robot.flange),
            opw: None,
        };
        chain.opw = OpwKinematics::from_chain(&chain).map(Box::new);
        chain
    }

    /// Whether the specialised ortho-parallel/spherical-wrist path is in use.
    pub fn is_opw(&self) -> bool {
        self.opw.is_some()
    }

    /// Chain angle of joint `i` for controller value `q`.
    #[inline]
    pub fn theta(&self, i: usize, q: f64) -> f64 {
        self.sign[i] * q + self.offset[i]
    }

    /// `r * Rot(axis_i, theta)` computed without forming the full rotation for principal axes.
    #[cfg(test)]
    fn rotate(&self, i: usize, r: &Matrix3<f64>, theta: f64) -> Matrix3<f64> {
        let (sn, cs) = self.angle(i, theta).sin_cos();
        self.rotate_sc(i, r, sn, cs)
    }

    /// The angle whose sine and cosine [`Chain::rotate_sc`] takes for chain angle `theta`: the
    /// sign of a principal axis is folded into it.
    #[inline]
    fn angle(&self, i: usize, theta: f64) -> f64 {
        match self.kind[i] {
            AxisKind::X(s) | AxisKind::Y(s) | AxisKind::Z(s) => s * theta,
            AxisKind::General(_) => theta,
        }
    }

    /// Sine and cosine of every joint's [`Chain::angle`] at `q`. Computed before the chain
    /// product so that the libm calls do not interrupt it (each call clobbers every vector
    /// register, which spilled the running rotation to the stack six times per pose).
    #[inline]
    fn sin_cos(&self, q: &Joints) -> [(f64, f64); NJ] {
        std::array::from_fn(|i| self.angle(i, self.theta(i, q[i])).sin_cos())
    }

    /// `r * Rot(axis_i, theta)` from `(sin, cos)` of [`Chain::angle`].
    #[inline(always)]
    fn rotate_sc(&self, i: usize, r: &Matrix3<f64>, sn: f64, cs: f64) -> Matrix3<f64> {
        let mut out = *r;
        match self.kind[i] {
            AxisKind::Z(_) => {
                let (c0, c1) = (r.column(0).into_owned(), r.column(1).into_owned());
                out.set_column(0, &(c0 * cs + c1 * sn));
                out.set_column(1, &(c1 * cs - c0 * sn));
            }
            AxisKind::Y(_) => {
                let (c2, c0) = (r.column(2).into_owned(), r.column(0).into_owned());
                out.set_column(2, &(c2 * cs + c0 * sn));
                out.set_column(0, &(c0 * cs - c2 * sn));
            }
            AxisKind::X(_) => {
                let (c1, c2) = (r.column(1).into_owned(), r.column(2).into_owned());
                out.set_column(1, &(c1 * cs + c2 * sn));
                out.set_column(2, &(c2 * cs - c1 * sn));
            }
            AxisKind::General(a) => {
                let k = a.cross_matrix();
                out = r * (Matrix3::identity() + k * sn + k * k * (1.0 - cs));
            }
        }
        out
    }

    /// Flange pose `T_b_6(q)` (Eq. 2 without the tool), controller values `q` [rad].
    #[inline]
    pub fn flange_pose(&self, q: &Joints) -> Frame {
        match &self.opw {
            Some(opw) => opw.flange_pose(q),
            None => self.flange_pose_generic(q),
        }
    }

    /// [`Chain::flange_pose`] by the general chain product.
    pub fn flange_pose_generic(&self, q: &Joints) -> Frame {
        let sc = self.sin_cos(q);
        let mut t = Frame::identity();
        for i in 0..NJ {
            let o = &self.origin[i];
            t.p += t.r * o.p;
            let r = t.r * o.r;
            t.r = self.rotate_sc(i, &r, sc[i].0, sc[i].1);
        }
        t.compose(&self.flange)
    }

    /// Tool pose `T_b_tool = T_b_6(q) * T_6_tool` (Eq. 2).
    #[inline]
    pub fn tool_pose(&self, q: &Joints, tool: &Frame) -> Frame {
        self.flange_pose(q).compose(tool)
    }

    /// World frames and axes of all joints at `q`.
    #[inline]
    pub fn frames(&self, q: &Joints) -> ChainFrames {
        self.frames_generic(q)
    }

    /// [`Chain::frames`] by the general chain product (the only form; named for symmetry with
    /// the other `*_generic` methods that [`crate::opw_kinematics`] is checked against).
    pub fn frames_generic(&self, q: &Joints) -> ChainFrames {
        let sc = self.sin_cos(q);
        let mut t = Frame::identity();
        let mut joint = [Frame::identity(); NJ];
        let mut axis = [Vector3::zeros(); NJ];
        for i in 0..NJ {
            let o = &self.origin[i];
            t.p += t.r * o.p;
            let r = t.r * o.r;
            axis[i] = r * self.axis[i] * self.sign[i];
            t.r = self.rotate_sc(i, &r, sc[i].0, sc[i].1);
            joint[i] = t;
        }
        ChainFrames { joint, axis, flange: t.compose(&self.flange) }
    }

    /// Tool pose and the geometric Jacobian at the tool point, both in the robot base:
    /// rows 0-2 map joint rates to the TCP linear velocity [m/s per rad/s], rows 3-5 to the
    /// angular velocity (column i: `[w_i x (p_tool - p_i); w_i]`, Siciliano et al., Robotics,
    /// Eq. 3.30). Derivatives are with respect to controller values (joint signs included).
    #[inline]
    pub fn tool_jacobian(&self, q: &Joints, tool: &Frame, jac: &mut Matrix6<f64>) -> Frame {
        match &self.opw {
            Some(opw) => opw.tool_jacobian(q, tool, jac),
            None => self.tool_jacobian_generic(q, tool, jac),
        }
    }

    /// [`Chain::tool_jacobian`] by the general chain product.
    pub fn tool_jacobian_generic(&self, q: &Joints, tool: &Frame, jac: &mut Matrix6<f64>) -> Frame {
        let f = self.frames_generic(q);
        let pose = f.flange.compose(tool);
        for i in 0..NJ {
            let w = f.axis[i];
            let v = w.cross(&(pose.p - f.joint[i].p));
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        pose
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::robot::DhRow;
    use nalgebra::{Isometry3, Translation3, UnitQuaternion};

    fn deg(v: [f64; 6]) -> Joints {
        Joints::from_fn(|i, _| v[i].to_radians())
    }

    /// Independent oracle: the DH product of Eq. 3 written with nalgebra isometries.
    fn dh_product(rows: &[DhRow; 6], q: &Joints) -> Isometry3<f64> {
        let mut t = Isometry3::identity();
        for (i, r) in rows.iter().enumerate() {
            let theta = r.sign * q[i] + r.offset;
            t = t
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta)
                * Translation3::new(0.0, 0.0, r.d)
                * Translation3::new(r.a, 0.0, 0.0)
                * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), r.alpha);
        }
        t
    }

    #[test]
    fn gp225_zero_pose_matches_data_md() {
        let chain = Chain::new(&Robot::gp225());
        let f = chain.frames(&Joints::zeros());
        // wrist centre (1.550, 0, 2.100), flange (1.800, 0, 2.100)
        assert!((f.joint[4].p - Vector3::new(1.55, 0.0, 2.1)).norm() < 1e-12);
        assert!((f.flange.p - Vector3::new(1.8, 0.0, 2.1)).norm() < 1e-12);
    }

    #[test]
    fn fk_equals_dh_product_at_random_poses() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let rows = Robot::gp225_dh_table();
        let mut seed = 12345u64;
        for _ in 0..200 {
            let q = Joints::from_fn(|_, _| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 6.0
            });
            let a = chain.flange_pose(&q);
            let b = dh_product(&rows, &q);
            assert!((a.p - b.translation.vector).norm() < 1e-12);
            assert!((a.r - b.rotation.to_rotation_matrix().into_inner()).norm() < 1e-12);
        }
    }

    #[test]
    fn oracle_tool_tip() {
        // `docs/data.md`: tool tip 0.300 m beyond the flange along flange z at q = (0,30,0,0,-60,0) deg
        let chain = Chain::new(&Robot::gp225());
        let tool = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let t = chain.tool_pose(&deg([0.0, 30.0, 0.0, 0.0, -60.0, 0.0]), &tool);
        assert!((t.p - Vector3::new(2.1109, 0.0, 0.7432)).norm() < 1e-4, "{:?}", t.p);
        assert!((t.r.column(2) - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let chain = Chain::new(&Robot::gp225());
        let tool = Frame { r: axis_rotation(&Vector3::new(0.3, -0.2, 0.9).normalize(), 0.4), p: Vector3::new(0.05, -0.02, 0.3) };
        for q in [deg([10.0, 20.0, -15.0, 30.0, -50.0, 40.0]), deg([-120.0, -40.0, 60.0, -200.0, 100.0, 300.0])] {
            let mut j = Matrix6::zeros();
            let p0 = chain.tool_jacobian(&q, &tool, &mut j);
            let h = 1e-6;
            for i in 0..6 {
                let mut qp = q;
                let mut qm = q;
                qp[i] += h;
                qm[i] -= h;
                let (tp, tm) = (chain.tool_pose(&qp, &tool), chain.tool_pose(&qm, &tool));
                let dv = (tp.p - tm.p) / (2.0 * h);
                // angular velocity from dR R^T (skew part)
                let dr = (tp.r - tm.r) / (2.0 * h) * p0.r.transpose();
                let w = Vector3::new(dr[(2, 1)] - dr[(1, 2)], dr[(0, 2)] - dr[(2, 0)], dr[(1, 0)] - dr[(0, 1)]) * 0.5;
                assert!((dv - j.fixed_view::<3, 1>(0, i)).norm() < 1e-8, "linear column {i}");
                assert!((w - j.fixed_view::<3, 1>(3, i)).norm() < 1e-8, "angular column {i}");
            }
        }
    }

    #[test]
    fn general_axis_path_equals_principal_path() {
        // The same robot with its axes declared through the General branch must give the same FK.
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let mut general = chain.clone();
        for k in general.kind.iter_mut() {
            if let AxisKind::Z(s) = *k {
                *k = AxisKind::General(Vector3::new(0.0, 0.0, s));
            }
        }
        let q = deg([33.0, -12.0, 47.0, 100.0, -70.0, 15.0]);
        let (a, b) = (chain.flange_pose(&q), general.flange_pose(&q));
        assert!((a.p - b.p).norm() < 1e-14 && (a.r - b.r).norm() < 1e-14);
        // and X / Y kinds agree with Rodrigues
        for (kind, axis) in [(AxisKind::X(-1.0), -Vector3::x()), (AxisKind::Y(1.0), Vector3::y())] {
            let mut c = chain.clone();
            c.kind[0] = kind;
            let r = Matrix3::new(0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0);
            assert!((c.rotate(0, &r, 0.7) - r * axis_rotation(&axis, 0.7)).norm() < 1e-15);
        }
    }
}
