//! Static tool deflection from joint compliance (`docs/model.md` Eq. 10, 11, 15).
//!
//! The encoders sit before the compliant transmissions and the controller does not see the
//! cutting force, so a wrench `W` at the tool bends the joints by `dtheta = K^-1 J^T W`
//! (Eq. 10-11, `K = diag(k_i)` in N m/rad) and the deformed tool pose is `FK(q + dtheta)`.
//! The equivalent Cartesian compliance is `C_x = J K^-1 J^T` (6x6, wrench [N, N m] to small
//! displacement [m, rad]); its inverse is the Cartesian stiffness. The complementary
//! stiffness `K_C` (section 4) is neglected: it is small below a few kN.

use crate::kinematics::Chain;
use crate::robot::{Frame, Joints};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};

/// `K^-1 J^T` (6x6): maps a tool wrench `[F; M]` to joint deflections [rad] (Eq. 10-11).
#[inline]
pub fn compliance_map(jac: &Matrix6<f64>, stiffness: &Joints) -> Matrix6<f64> {
    let mut a = jac.transpose();
    for i in 0..6 {
        let inv = 1.0 / stiffness[i];
        a.row_mut(i).scale_mut(inv);
    }
    a
}

/// Cartesian compliance `C_x = J K^-1 J^T` (6x6) at the tool.
pub fn cartesian_compliance(jac: &Matrix6<f64>, stiffness: &Joints) -> Matrix6<f64> {
    jac * compliance_map(jac, stiffness)
}

/// Cartesian stiffness `C_x^-1 = J^-T K J^-1` [N/m, N m/rad]; `None` at a singular pose
/// (condition number of `J` above [`MAX_JACOBIAN_CONDITION`]: the inverse would only hold
/// rounding noise, entries of 1e30 and more).
pub fn cartesian_stiffness(jac: &Matrix6<f64>, stiffness: &Joints) -> Option<Matrix6<f64>> {
    if jacobian_condition(&jacobian_singular_values(jac)) > MAX_JACOBIAN_CONDITION {
        return None;
    }
    let jinv = jac.try_inverse()?;
    Some(jinv.transpose() * Matrix6::from_diagonal(stiffness) * jinv)
}

/// Above this condition number `sigma_max / sigma_min` of the 6x6 tool Jacobian (linear rows in
/// m/rad, angular rows in rad/rad; both O(1) for an arm of about 1-3 m) a pose counts as
/// singular: the Cartesian stiffness `J^-T K J^-1` is unbounded along the lost direction. A
/// regular pose of the GP225 has a condition number of 1 to 100; a pose 1e-6 rad from a wrist
/// singularity about 1e6 (`sigma_min` falls linearly with the distance, Siciliano et al.,
/// *Robotics*, 2009, sec. 3.3).
pub const MAX_JACOBIAN_CONDITION: f64 = 1e6;

/// Singular values of the 6x6 tool Jacobian, descending (units as [`MAX_JACOBIAN_CONDITION`]).
pub fn jacobian_singular_values(jac: &Matrix6<f64>) -> Vector6<f64> {
    let mut s = jac.singular_values();
    s.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
    s
}

/// `sigma_max / sigma_min` of descending singular values (infinite when `sigma_min` is 0).
pub fn jacobian_condition(singular_values: &Vector6<f64>) -> f64 {
    let min = singular_values[5];
    if min > 0.0 { singular_values[0] / min } else { f64::INFINITY }
}

/// Translational compliance block `J_v K^-1 J_v^T` (3x3) [m/N].
pub fn translational_compliance(jac: &Matrix6<f64>, stiffness: &Joints) -> Matrix3<f64> {
    cartesian_compliance(jac, stiffness).fixed_view::<3, 3>(0, 0).into_owned()
}

/// Joint deflection `dtheta = K^-1 J^T [F; 0]` for a force `F` [N] at the tool (Eq. 10-11).
#[inline]
pub fn joint_deflection(map: &Matrix6<f64>, force: &Vector3<f64>) -> Joints {
    map.fixed_view::<6, 3>(0, 0) * force
}

/// The Eq. 15 static analysis at one pose.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StaticStiffness {
    /// Applied force [N] in the robot base.
    pub force: Vector3<f64>,
    /// Exact tool-tip deflection `FK(q + dtheta) - FK(q)` [m].
    pub deflection: Vector3<f64>,
    /// `K_x = |F_x / dX|`, `K_y`, `K_z` [N/m] (Eq. 15).
    pub axis_stiffness: Vector3<f64>,
    /// 6x6 Cartesian compliance at the tool.
    pub compliance: Matrix6<f64>,
    /// 6x6 Cartesian stiffness at the tool (`None` at a singular pose).
    pub stiffness: Option<Matrix6<f64>>,
    /// `1 / C_ii` of the translational block [N/m].
    pub inverse_diagonal_compliance: Vector3<f64>,
    /// Eigen-stiffnesses of the translational block, ascending [N/m].
    pub principal_stiffness: Vector3<f64>,
    /// Singular values of the 6x6 tool Jacobian, descending ([`jacobian_singular_values`]).
    pub jacobian_singular_values: Vector6<f64>,
}

impl StaticStiffness {
    /// The pose is singular ([`MAX_JACOBIAN_CONDITION`]): no Cartesian stiffness exists and the
    /// stiffness numbers derived from it are not shown.
    pub fn singular(&self) -> bool {
        self.stiffness.is_none()
    }
    /// Condition number of the tool Jacobian.
    pub fn jacobian_condition(&self) -> f64 {
        jacobian_condition(&self.jacobian_singular_values)
    }
}

/// The standard Eq. 15 load of a stiffness map [N]: `F = (-100, -100, +100)`.
pub const EQ15_FORCE: Vector3<f64> = Vector3::new(-100.0, -100.0, 100.0);

/// Static stiffness analysis at `q` (Eq. 10, 11, 15) with the deformed pose `FK(q + dtheta)`.
pub fn static_stiffness(chain: &Chain, q: &Joints, tcp: &Frame, stiffness: &Joints, force: &Vector3<f64>) -> StaticStiffness {
    let mut jac = Matrix6::zeros();
    let pose = chain.tool_jacobian(q, tcp, &mut jac);
    let map = compliance_map(&jac, stiffness);
    let dq = joint_deflection(&map, force);
    let deflection = chain.tool_pose(&(q + dq), tcp).p - pose.p;
    let compliance = jac * map;
    let ct = compliance.fixed_view::<3, 3>(0, 0).into_owned();
    let mut eig = ct.symmetric_eigenvalues().map(|c| 1.0 / c);
    eig.as_mut_slice().sort_by(f64::total_cmp);
    StaticStiffness {
        force: *force,
        deflection,
        axis_stiffness: Vector3::from_fn(|i, _| (force[i] / deflection[i]).abs()),
        compliance,
        stiffness: cartesian_stiffness(&jac, stiffness),
        inverse_diagonal_compliance: Vector3::from_fn(|i, _| 1.0 / ct[(i, i)]),
        principal_stiffness: eig,
        jacobian_singular_values: jacobian_singular_values(&jac),
    }
}

/// A tool wrench vector from a force (no moment).
#[inline]
pub fn force_wrench(force: &Vector3<f64>) -> Vector6<f64> {
    Vector6::new(force.x, force.y, force.z, 0.0, 0.0, 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::Robot;

    fn oracle() -> StaticStiffness {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        static_stiffness(&chain, &q, &tcp, &robot.stiffness(), &EQ15_FORCE)
    }

    fn close(a: f64, b: f64, rel: f64) -> bool {
        (a - b).abs() <= rel * b.abs()
    }

    #[test]
    fn data_md_oracle_compliance() {
        // `docs/data.md` section 2: 1/C_xx = 707.6, 1/C_yy = 156.4, 1/C_zz = 428.0 N/mm;
        // eigen-stiffnesses 156.4 / 395.3 / 819.7 N/mm (4 significant digits).
        let s = oracle();
        let inv = s.inverse_diagonal_compliance / 1e3; // N/mm
        assert!(close(inv.x, 707.6, 1e-4) && close(inv.y, 156.4, 4e-4) && close(inv.z, 428.0, 2e-4), "{inv:?}");
        let e = s.principal_stiffness / 1e3;
        assert!(close(e.x, 156.4, 4e-4) && close(e.y, 395.3, 2e-4) && close(e.z, 819.7, 1e-4), "{e:?}");
    }

    #[test]
    fn data_md_oracle_eq15() {
        // deflection (-0.0949, -0.6395, +0.1872) mm, K = 1054 / 156.4 / 534 N/mm
        let s = oracle();
        let d = s.deflection * 1e3;
        assert!((d - Vector3::new(-0.0949, -0.6395, 0.1872)).norm() < 1e-4, "{d:?}");
        let k = s.axis_stiffness / 1e3;
        assert!(close(k.x, 1054.0, 1e-3) && close(k.y, 156.4, 4e-4) && close(k.z, 534.0, 1e-3), "{k:?}");
    }

    #[test]
    fn stiffness_is_inverse_of_compliance_and_symmetric() {
        let s = oracle();
        let k = s.stiffness.expect("regular pose");
        assert!((k * s.compliance - Matrix6::identity()).norm() < 1e-8);
        assert!((s.compliance - s.compliance.transpose()).norm() < 1e-18);
    }

    /// At the wrist singularity q5 = 0 the Jacobian loses rank (joints 4 and 6 coaxial): its
    /// smallest singular value vanishes and no Cartesian stiffness is given; approaching it,
    /// sigma_min falls linearly with q5 (first-order loss of rank), so the condition number grows
    /// as 1/q5.
    #[test]
    fn wrist_singularity_is_detected_from_the_singular_values() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let at = |q5_deg: f64| {
            let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, q5_deg, 0.0][i].to_radians());
            static_stiffness(&chain, &q, &tcp, &robot.stiffness(), &EQ15_FORCE)
        };
        let s = at(0.0);
        assert!(s.singular() && s.jacobian_condition() > MAX_JACOBIAN_CONDITION, "{}", s.jacobian_condition());
        assert!(s.jacobian_singular_values[5] < 1e-12, "{:?}", s.jacobian_singular_values);
        let regular = oracle();
        assert!(!regular.singular() && regular.jacobian_condition() < 1e3, "{}", regular.jacobian_condition());
        // sigma_min ~ c * q5 near the singularity: halving q5 halves it (within 1 %).
        let (a, b) = (at(0.2).jacobian_singular_values[5], at(0.1).jacobian_singular_values[5]);
        assert!((a / b - 2.0).abs() < 0.02, "{a} / {b}");
        assert!(!at(0.2).singular());
    }

    #[test]
    fn exact_deflection_matches_linear_compliance_for_small_loads() {
        // The exact deformed pose converges to C_x F as the load shrinks (second-order error).
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let q = Joints::from_fn(|i, _| [15.0f64, 10.0, -10.0, 20.0, -50.0, 10.0][i].to_radians());
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let f = Vector3::new(300.0, -200.0, 500.0);
        let s = static_stiffness(&chain, &q, &tcp, &robot.stiffness(), &f);
        let lin = s.compliance.fixed_view::<3, 3>(0, 0) * f;
        let err = (s.deflection - lin).norm();
        assert!(err < 1e-3 * lin.norm() && err > 0.0);
        let s2 = static_stiffness(&chain, &q, &tcp, &robot.stiffness(), &(f * 0.1));
        let err2 = (s2.deflection - s2.compliance.fixed_view::<3, 3>(0, 0) * (f * 0.1)).norm();
        assert!((err / err2 - 100.0).abs() < 5.0, "second-order: ratio {}", err / err2);
    }
}
