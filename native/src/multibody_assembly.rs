//! Assembly of the robot's linear dynamics at a configuration (digital-model.md sections 2 and 4,
//! Eq. 6, 10-13): links, joint transmissions as torsional spring-dampers, motor rotors behind the
//! springs, the joint controller, the rigid spindle and tool. The result is a
//! [`LinearizedModel`] `M u'' + C u' + K u = D^T f`, `d = D u` about the configuration `q`.
//!
//! Generalized coordinates (all about the static configuration, rad):
//! - `"<joint> spring"`: the transmission deflection `s_i = q_link,i - theta_motor,i` (joint side);
//! - `"<joint> motor"` (only under joint control): the motor-side angle `m_i` reflected to the
//!   joint side (the encoders read it: they sit before the compliance, section 4).
//!
//! The link-side joint angle is `s + m`. With rigid links (Spong's elastic-joint model, M. W.
//! Spong, *J. Dyn. Sys. Meas. Control* 109 (1987) 310-319: the rotor's kinetic energy is its own
//! spin, its gyroscopic coupling with the carrying link is neglected):
//! `T = 1/2 (s' + m')' M(q) (s' + m') + 1/2 m' B m'`, `V = 1/2 s' K_s s' + V_control(m)`, so
//! `M_u = [[M, M], [M, M + B]]`, `K_u = diag(K_s, K_c)`, `C_u = diag(C_s, C_c)`, `D = [J_v, J_v]`
//! with `M(q)` from the CRBA, `B = diag(J_rotor N^2)`, `K_s = diag(k)`, `C_s = diag(c)` (data.md
//! section 2) and `J_v` the translational tool Jacobian.
//!
//! Drive models ([`DriveModel`]):
//! - brakes locked (`m = 0`, only the spring coordinates): the joint-spring model; its static limit
//!   `D K^-1 D^T = J_v K_s^-1 J_v^T` is the quasi-static compliance of Eq. 10-11;
//! - computed torque with PD on the motor-side positions (Eq. 12-13), linearized about a resting
//!   configuration: `tau = -M^(q) (K_d m' + K_p m)` with the controller's rigid model
//!   `M^ = M(q) + B` and gains `K_p = w_c^2 1`, `K_d = 2 zeta_c w_c 1`, so `K_c = w_c^2 M^`,
//!   `C_c = 2 zeta_c w_c M^` (one bandwidth for all joints keeps the loop symmetric);
//! - independent per-joint PD (`tau_i = -k_p,i m_i - k_d,i m_i'`), `K_c = diag(k_p)`, `C_c = diag(k_d)`.
//!
//! Motor-side PD is collocated with the motor torque, so the closed loop is passive and stable for
//! any positive gains. Gravity's geometric stiffness `dG/dq` is not modelled (as in the
//! quasi-static model of Eq. 10-11).

use crate::kinematics::Chain;
use crate::linearized_model::LinearizedModel;
use crate::rigid_body_dynamics::{RobotInertia, mass_matrix};
use crate::robot::{Frame, Joints, NJ, Robot};
use nalgebra::{DMatrix, Matrix6};
use serde::{Deserialize, Serialize};
use std::fmt;

/// Why a model cannot be assembled.
#[derive(Debug, Clone, PartialEq)]
pub struct AssemblyError(pub String);

impl fmt::Display for AssemblyError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for AssemblyError {}

/// Gains of the computed-torque PD law (Eq. 12-13) on the motor-side positions:
/// `K_p = w_c^2`, `K_d = 2 zeta_c w_c` on every joint, `w_c = 2 pi bandwidth_hz`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ComputedTorqueGains {
    /// Closed-loop natural frequency of the (rigid) error dynamics [Hz].
    pub bandwidth_hz: f64,
    /// Damping ratio of the error dynamics [-].
    pub damping_ratio: f64,
}

impl Default for ComputedTorqueGains {
    /// 20 Hz, critically damped: see [`ComputedTorqueGains::micrometre_tracking`].
    fn default() -> Self {
        Self::micrometre_tracking()
    }
}

impl ComputedTorqueGains {
    /// The default gains, tuned for micrometre-range unloaded tracking error: `w_c = 2 pi 20 Hz`,
    /// `zeta_c = 1` (critically damped error dynamics `e'' + 2 zeta w e' + w^2 e = 0`). The figure
    /// is set by the servo stiffness it gives against the transmission springs (`w_c^2 M^_ii` is
    /// 10-1000 times `k_i` on the GP225, so the servo adds little compliance) and by the unloaded
    /// tracking error of the closed loop (the motor-side error to a finishing-path reference, see
    /// the test `computed_torque_tracks_a_finishing_reference_to_micrometres`).
    pub fn micrometre_tracking() -> Self {
        ComputedTorqueGains { bandwidth_hz: 20.0, damping_ratio: 1.0 }
    }

    /// `(K_p, K_d)` [1/s^2, 1/s].
    pub fn kp_kd(&self) -> (f64, f64) {
        let w = 2.0 * std::f64::consts::PI * self.bandwidth_hz;
        (w * w, 2.0 * self.damping_ratio * w)
    }
}

/// How the motors behave behind the transmission springs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum DriveModel {
    /// Brakes engaged (or an infinitely stiff position loop): motor sides fixed.
    BrakesLocked,
    /// Computed torque with PD on the motor-side positions (Eq. 12-13).
    ComputedTorque(ComputedTorqueGains),
    /// Independent joint PD on the motor-side positions, joint-side units.
    IndependentPd {
        /// Position gains [N m/rad].
        kp: [f64; NJ],
        /// Velocity gains [N m s/rad].
        kd: [f64; NJ],
    },
}

impl DriveModel {
    /// Whether the model carries motor-side coordinates.
    pub fn has_motor_coordinates(&self) -> bool {
        !matches!(self, DriveModel::BrakesLocked)
    }

    fn validate(&self) -> Result<(), AssemblyError> {
        let bad = |s: String| Err(AssemblyError(s));
        match self {
            DriveModel::BrakesLocked => Ok(()),
            DriveModel::ComputedTorque(g) => {
                if !(g.bandwidth_hz.is_finite() && g.bandwidth_hz > 0.0 && g.damping_ratio.is_finite() && g.damping_ratio >= 0.0)
                {
                    return bad(format!("computed-torque gains: bandwidth must be > 0 Hz and damping ratio >= 0, got {g:?}"));
                }
                Ok(())
            }
            DriveModel::IndependentPd { kp, kd } => {
                if kp.iter().any(|v| !(v.is_finite() && *v > 0.0)) || kd.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
                    return bad(format!("joint PD gains: kp must be > 0 and kd >= 0, got kp {kp:?}, kd {kd:?}"));
                }
                Ok(())
            }
        }
    }

    /// Controller stiffness and damping on the motor coordinates given the controller's rigid
    /// model `M^ = M(q) + B`.
    fn control_matrices(&self, m_hat: &Matrix6<f64>) -> (Matrix6<f64>, Matrix6<f64>) {
        match self {
            DriveModel::BrakesLocked => (Matrix6::zeros(), Matrix6::zeros()),
            DriveModel::ComputedTorque(g) => {
                let (kp, kd) = g.kp_kd();
                (m_hat * kp, m_hat * kd)
            }
            DriveModel::IndependentPd { kp, kd } => {
                (Matrix6::from_diagonal(&Joints::from_row_slice(kp)), Matrix6::from_diagonal(&Joints::from_row_slice(kd)))
            }
        }
    }
}

/// The rigid-link, spring-joint robot ready to be linearized at any configuration.
#[derive(Debug, Clone)]
pub struct RigidLinkAssembly {
    chain: Chain,
    inertia: RobotInertia,
    tcp: Frame,
    spring_stiffness: Joints,
    spring_damping: Joints,
    rotor: Joints,
    drives: DriveModel,
    dof_names: Vec<String>,
}

impl RigidLinkAssembly {
    /// Joint springs and dampers from `robot` (data.md section 2 for the GP225 preset), link and
    /// motor inertia from `inertia`, the tool centre point `tcp` in the flange frame.
    pub fn new(robot: &Robot, inertia: &RobotInertia, tcp: &Frame, drives: DriveModel) -> Result<Self, AssemblyError> {
        robot.validate().map_err(|e| AssemblyError(e.to_string()))?;
        inertia.validate().map_err(AssemblyError)?;
        drives.validate()?;
        let mut dof_names: Vec<String> = robot.joints.iter().map(|j| format!("{} spring", j.name)).collect();
        if drives.has_motor_coordinates() {
            dof_names.extend(robot.joints.iter().map(|j| format!("{} motor", j.name)));
        }
        Ok(RigidLinkAssembly {
            chain: Chain::new(robot),
            inertia: inertia.clone(),
            tcp: *tcp,
            spring_stiffness: robot.stiffness(),
            spring_damping: Joints::from_fn(|i, _| robot.joints[i].damping),
            rotor: inertia.reflected_rotor_inertia(),
            drives,
            dof_names,
        })
    }

    /// Number of generalized coordinates (6 with locked brakes, 12 under control).
    pub fn n_dof(&self) -> usize {
        self.dof_names.len()
    }

    /// The drive model.
    pub fn drives(&self) -> &DriveModel {
        &self.drives
    }

    /// The compiled kinematics.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// The tool centre point in the flange frame.
    pub fn tcp(&self) -> &Frame {
        &self.tcp
    }

    /// The inertial data.
    pub fn inertia(&self) -> &RobotInertia {
        &self.inertia
    }

    /// Joint-space mass matrix of the links `M(q)` (CRBA) [kg m^2].
    pub fn link_mass_matrix(&self, q: &Joints) -> Matrix6<f64> {
        mass_matrix(&self.chain, &self.inertia, q)
    }

    /// The linear model at controller joint values `q` [rad] (see the module documentation).
    pub fn model_at(&self, q: &Joints) -> LinearizedModel {
        let n = self.n_dof();
        let mut model = LinearizedModel {
            dof_names: self.dof_names.clone(),
            mass: DMatrix::zeros(n, n),
            damping: DMatrix::zeros(n, n),
            stiffness: DMatrix::zeros(n, n),
            tool_map: DMatrix::zeros(3, n),
        };
        self.update(q, &mut model);
        model
    }

    /// Rewrites `model` (built by [`RigidLinkAssembly::model_at`]) for the configuration `q`
    /// without allocating (for models updated along a path).
    pub fn update(&self, q: &Joints, model: &mut LinearizedModel) {
        let m = self.link_mass_matrix(q);
        let mut jac = Matrix6::zeros();
        self.chain.tool_jacobian(q, &self.tcp, &mut jac);
        let jv = jac.fixed_view::<3, 6>(0, 0);
        model.mass.fill(0.0);
        model.damping.fill(0.0);
        model.stiffness.fill(0.0);
        model.mass.view_mut((0, 0), (NJ, NJ)).copy_from(&m);
        model.tool_map.view_mut((0, 0), (3, NJ)).copy_from(&jv);
        for i in 0..NJ {
            model.stiffness[(i, i)] = self.spring_stiffness[i];
            model.damping[(i, i)] = self.spring_damping[i];
        }
        if self.drives.has_motor_coordinates() {
            let m_hat = m + Matrix6::from_diagonal(&self.rotor);
            let (kc, cc) = self.drives.control_matrices(&m_hat);
            model.mass.view_mut((0, NJ), (NJ, NJ)).copy_from(&m);
            model.mass.view_mut((NJ, 0), (NJ, NJ)).copy_from(&m);
            model.mass.view_mut((NJ, NJ), (NJ, NJ)).copy_from(&m_hat);
            model.stiffness.view_mut((NJ, NJ), (NJ, NJ)).copy_from(&kc);
            model.damping.view_mut((NJ, NJ), (NJ, NJ)).copy_from(&cc);
            model.tool_map.view_mut((0, NJ), (3, NJ)).copy_from(&jv);
        }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::joint_compliance::{static_stiffness, translational_compliance};
    use nalgebra::{Matrix3, Vector3};

    fn oracle_q() -> Joints {
        Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians())
    }

    fn tcp() -> Frame {
        Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) }
    }

    fn assembly(drives: DriveModel) -> RigidLinkAssembly {
        let robot = Robot::gp225();
        RigidLinkAssembly::new(&robot, &RobotInertia::gp225(&robot), &tcp(), drives).unwrap()
    }

    #[test]
    fn locked_static_limit_equals_quasi_static_joint_compliance() {
        // data.md oracle pose: D K^-1 D^T = J_v K^-1 J_v^T (Eq. 10-11), and K^-1 D^T F through D
        // equals the linear part of joint_compliance's deflection.
        let a = assembly(DriveModel::BrakesLocked);
        let q = oracle_q();
        let model = a.model_at(&q);
        model.validate().unwrap();
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let mut jac = Matrix6::zeros();
        chain.tool_jacobian(&q, &tcp(), &mut jac);
        let cq = translational_compliance(&jac, &robot.stiffness());
        let kinv = model.stiffness.clone().try_inverse().unwrap();
        let c = &model.tool_map * kinv * model.tool_map.transpose();
        for i in 0..3 {
            for j in 0..3 {
                assert!((c[(i, j)] - cq[(i, j)]).abs() <= 1e-9 * cq.amax(), "({i},{j})");
            }
        }
        // data.md: 1/C_yy = 156.4 N/mm
        assert!((1.0 / c[(1, 1)] / 1e3 / 156.4 - 1.0).abs() < 4e-4);
        let s = static_stiffness(&chain, &q, &tcp(), &robot.stiffness(), &crate::joint_compliance::EQ15_FORCE);
        let f = nalgebra::DVector::from_column_slice(crate::joint_compliance::EQ15_FORCE.as_slice());
        let d = &model.tool_map * (model.stiffness.clone().lu().solve(&(model.tool_map.transpose() * f)).unwrap());
        let lin = s.compliance.fixed_view::<3, 3>(0, 0) * crate::joint_compliance::EQ15_FORCE;
        assert!((Vector3::new(d[0], d[1], d[2]) - lin).norm() <= 1e-9 * lin.norm());
    }

    #[test]
    fn controlled_model_adds_the_servo_compliance_and_tends_to_locked() {
        let q = oracle_q();
        let locked = assembly(DriveModel::BrakesLocked).model_at(&q);
        let static_c = |m: &LinearizedModel| &m.tool_map * m.stiffness.clone().try_inverse().unwrap() * m.tool_map.transpose();
        let cl = static_c(&locked);
        let a = assembly(DriveModel::ComputedTorque(ComputedTorqueGains::default()));
        let ctl = a.model_at(&q);
        ctl.validate().unwrap();
        assert_eq!(ctl.n_dof(), 12);
        assert_eq!(ctl.dof_names[6], "S motor");
        // closed form: J (K_s^-1 + K_c^-1) J^T
        let m = a.link_mass_matrix(&q);
        let (kp, _) = ComputedTorqueGains::default().kp_kd();
        let kc = (m + Matrix6::from_diagonal(&a.inertia().reflected_rotor_inertia())) * kp;
        let jv = DMatrix::from_fn(3, 6, |i, j| locked.tool_map[(i, j)]);
        let expect = &cl + &jv * DMatrix::from_fn(6, 6, |i, j| kc.try_inverse().unwrap()[(i, j)]) * jv.transpose();
        assert!((static_c(&ctl) - &expect).amax() <= 1e-9 * expect.amax());
        // very stiff servo -> locked brakes
        let stiff = assembly(DriveModel::IndependentPd { kp: [1e14; 6], kd: [0.0; 6] }).model_at(&q);
        assert!((static_c(&stiff) - &cl).amax() <= 1e-6 * cl.amax());
        // update in place gives the same model
        let mut other = a.model_at(&Joints::zeros());
        a.update(&q, &mut other);
        assert_eq!(other, ctl);
    }

    #[test]
    fn single_body_inertia_about_the_s_axis() {
        // One body on link 1, the rest massless: M_11 = I_zz about the base z axis (parallel axes).
        let robot = Robot::gp225();
        let mut inertia = RobotInertia::gp225(&robot);
        let body = crate::rigid_body_dynamics::RigidBodyInertia {
            mass: 100.0,
            com: Vector3::new(1.0, 0.5, 0.2),
            inertia: Matrix3::from_diagonal(&Vector3::new(3.0, 4.0, 5.0)),
        };
        inertia.links = std::array::from_fn(|i| if i == 0 { body } else { crate::rigid_body_dynamics::RigidBodyInertia::zero() });
        inertia.payload = crate::rigid_body_dynamics::RigidBodyInertia::zero();
        let a = RigidLinkAssembly::new(&robot, &inertia, &tcp(), DriveModel::BrakesLocked).unwrap();
        let m = a.model_at(&Joints::zeros());
        // I_zz about the J1 axis (base z through the origin), body frame 1 at q = 0 is rotated:
        let f0 = a.chain().frames(&Joints::zeros());
        let b = body.transformed(&f0.joint[0]);
        let izz = b.inertia[(2, 2)] + b.mass * (b.com.x * b.com.x + b.com.y * b.com.y);
        assert!((m.mass[(0, 0)] - izz).abs() < 1e-9 * izz);
        assert!(m.mass.view((1, 1), (5, 5)).amax() == 0.0, "massless distal bodies");
    }
}
