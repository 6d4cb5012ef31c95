//! Assembly of the robot's linear dynamics at a configuration (`docs/model.md` sections 2 and 4,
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
//! with `M(q)` from the CRBA, `B = diag(J_rotor N^2)`, `K_s = diag(k)`, `C_s = diag(c)` (`docs/data.md`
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

use crate::craig_bampton::{CraigBamptonOptions, Superelement, craig_bampton};
use crate::kinematics::{Chain, ChainFrames};
use crate::linearized_model::LinearizedModel;
use crate::rigid_body_dynamics::{RigidBodyInertia, RobotInertia, mass_matrix};
use crate::robot::{Frame, Joints, NJ, Robot};
use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3};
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
    /// tracking error of the closed loop. Tuning case (test
    /// `computed_torque_tracks_a_finishing_reference_to_micrometres`): a 10 mm radius finishing
    /// circle at 2500 mm/min (0.66 Hz) at the `docs/data.md` oracle pose, no load, rigid-model feedforward;
    /// the motor-side error seen at the tool is 0.24 um with 20 Hz (22 um with a 2 Hz loop; it
    /// falls as `1 / w_c^2`), and 1.4 um for a 2 Hz, 2 mm wiggle.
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
    /// Joint springs and dampers from `robot` (`docs/data.md` section 2 for the GP225 preset), link and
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

/// One link of a [`FlexibleLinkAssembly`]: rigid (its inertia from [`RobotInertia::links`]) or a
/// Craig-Bampton superelement.
#[derive(Debug, Clone, PartialEq)]
pub enum LinkBody {
    /// A rigid body.
    Rigid,
    /// A flexible link (`docs/model.md` section 3).
    Flexible(Box<FlexibleLink>),
}

/// A flexible link: its superelement and modal damping.
#[derive(Debug, Clone, PartialEq)]
pub struct FlexibleLink {
    /// The reduced link. Its mesh frame must be the robot base frame at the zero pose (`q = 0`);
    /// it must have exactly two interfaces: the first on the axis of the joint that moves the link
    /// (proximal), the second on the next joint's axis (distal; for link 6 the point where the
    /// spindle is mounted).
    pub superelement: Superelement,
    /// Modal damping ratios of its fixed-interface modes (Eq. 8): one per mode or one for all.
    pub modal_damping: Vec<f64>,
}

/// The GP225's parametric link ESTIMATES ([`crate::fe::gp225_links`]) as beam-line models with
/// `beam_elements` Timoshenko elements each, reduced by Craig-Bampton with `options`, damped with the
/// ratio `zeta` on every kept mode (an estimate: 1-5 % is typical of cast and welded structures).
pub fn flexible_links_from_estimates(
    estimates: &[crate::fe::gp225_links::LinkEstimate],
    beam_elements: usize,
    options: &CraigBamptonOptions,
    zeta: f64,
) -> Result<[LinkBody; NJ], AssemblyError> {
    if estimates.len() != NJ {
        return Err(AssemblyError(format!("expected {NJ} link estimates, got {}", estimates.len())));
    }
    let mut links: [LinkBody; NJ] = std::array::from_fn(|_| LinkBody::Rigid);
    for (i, e) in estimates.iter().enumerate() {
        let model = e.beam_link(beam_elements).map_err(|err| AssemblyError(format!("{}: {err}", e.name)))?;
        let superelement = craig_bampton(&model, options).map_err(|err| AssemblyError(format!("{}: {err}", e.name)))?;
        links[i] = LinkBody::Flexible(Box::new(FlexibleLink { superelement, modal_damping: vec![zeta] }));
    }
    Ok(links)
}

/// Damping of a superelement acting on its modal coordinates only: `C_r = diag(0, 2 zeta_k w_k)`.
/// Eq. 8 (`C = M Phi diag(2 zeta w) Phi' M`) is meant for modes M-orthogonal to the rigid-body
/// motion; the fixed-interface modes of a Craig-Bampton link are not (`Phi_r' M_r R != 0`, their
/// participation factors), so Eq. 8 in reduced coordinates
/// ([`Superelement::damping_matrix`]) would also damp the link's rigid-body motion, i.e. the
/// robot's joint modes (hundreds of % of critical on the GP225). With this form a rigid motion of
/// the link (`eta = 0`) is undamped and each fixed-interface mode keeps the ratio zeta_k.
fn modal_coordinate_damping(se: &Superelement, zeta: &[f64]) -> Result<DMatrix<f64>, AssemblyError> {
    let (nb, nm) = (se.n_boundary(), se.n_modes());
    if !(zeta.len() == nm || zeta.len() == 1) || zeta.iter().any(|z| !(z.is_finite() && *z >= 0.0)) {
        return Err(AssemblyError(format!("{}: need 1 or {nm} non-negative modal damping ratios, got {zeta:?}", se.name)));
    }
    let mut c = DMatrix::zeros(nb + nm, nb + nm);
    for k in 0..nm {
        let z = zeta[if zeta.len() == 1 { 0 } else { k }];
        c[(nb + k, nb + k)] = 2.0 * z * 2.0 * std::f64::consts::PI * se.modal_frequencies_hz[k];
    }
    Ok(c)
}

/// Mass of a rigid body about the point `p` in (translation, rotation) coordinates of that point
/// (base axes): `[[m 1, -m d~], [m d~, I_c + m d~' d~]]`, `d = c - p` (body in base coordinates).
fn point_mass_matrix(b: &RigidBodyInertia, p: &Vector3<f64>) -> Matrix6<f64> {
    let dx = (b.com - p).cross_matrix();
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(Matrix3::identity() * b.mass));
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-dx * b.mass));
    m.fixed_view_mut::<3, 3>(3, 0).copy_from(&(dx * b.mass));
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(&(b.inertia + dx.transpose() * dx * b.mass));
    m
}

/// Small-motion map of a node (6 x n: translations, rotations in base axes per generalized coordinate)
/// moved rigidly from `from` to `to`: `u_to = u_from + theta x (to - from)`.
fn transfer(t: &DMatrix<f64>, from: &Vector3<f64>, to: &Vector3<f64>) -> DMatrix<f64> {
    let r = (to - from).cross_matrix();
    let mut out = t.clone();
    let rot = t.rows(3, 3).into_owned();
    let mut tr = out.rows_mut(0, 3);
    tr -= r * rot;
    out
}

/// The robot with each link rigid or flexible (Craig-Bampton superelements), joint springs,
/// motors and control, linearized at any configuration.
///
/// Coordinates: the spring (and motor) coordinates of [`RigidLinkAssembly`], then per flexible link
/// the 6 DOFs of its distal interface (translations [m], rotations [rad], base axes at q) and its
/// modal amplitudes. At q, flexible link i is placed by the rigid motion of its joint frame from
/// the zero pose, `X_i = T_i(q) T_i(0)^-1`, so its interface blocks are rotated into the base
/// (`blockdiag(R_i, R_i)`); its proximal interface is the distal node of the previous link (or the
/// ground), rigidly moved to the joint point, plus the joint rotation `a_i (s_i + m_i)` about the
/// axis. A rigid link carries its proximal node rigidly. The spindle and tool are a rigid body on
/// link 6's last node; the tool point moves rigidly with that node. With every link rigid this is
/// the model of [`RigidLinkAssembly`] (test). The controller's model `M^` (Eq. 12) stays the
/// rigid-link `M(q) + B` of `inertia`.
#[derive(Debug, Clone)]
pub struct FlexibleLinkAssembly {
    rigid: RigidLinkAssembly,
    links: Vec<LinkBody>,
    zero: ChainFrames,
    /// Joint points at the zero pose (on the joint axes).
    joint_points: [Vector3<f64>; NJ],
    /// First global index of each flexible link's coordinates.
    offsets: Vec<usize>,
    link_damping: Vec<DMatrix<f64>>,
    /// Per flexible link: the static compliance of its distal interface with the proximal one
    /// clamped (6 x 6, mesh frame, [m/N, rad/(N m)]); `None` for rigid links.
    distal_compliance: Vec<Option<Matrix6<f64>>>,
    dof_names: Vec<String>,
}

impl FlexibleLinkAssembly {
    /// Checks that every flexible link's interfaces lie on its joint axes and meet its neighbours.
    pub fn new(
        robot: &Robot,
        inertia: &RobotInertia,
        links: [LinkBody; NJ],
        tcp: &Frame,
        drives: DriveModel,
    ) -> Result<Self, AssemblyError> {
        let rigid = RigidLinkAssembly::new(robot, inertia, tcp, drives)?;
        let zero = rigid.chain.frames(&Joints::zeros());
        let flex = |i: usize| match &links[i] {
            LinkBody::Flexible(f) => Some(f),
            LinkBody::Rigid => None,
        };
        let iface = |f: &FlexibleLink, k: usize| Vector3::from(f.superelement.interface_positions[k]);
        for (i, l) in links.iter().enumerate() {
            if let LinkBody::Flexible(f) = l {
                f.superelement.validate().map_err(|e| AssemblyError(format!("link {}: {e}", i + 1)))?;
                if f.superelement.interface_positions.len() != 2 {
                    return Err(AssemblyError(format!(
                        "link {} ({}): a flexible link needs exactly 2 interfaces (proximal, distal), got {}",
                        i + 1,
                        f.superelement.name,
                        f.superelement.interface_positions.len()
                    )));
                }
            }
        }
        let tol = 1e-6;
        let mut joint_points = [Vector3::zeros(); NJ];
        for i in 0..NJ {
            let own = flex(i).map(|f| iface(f, 0));
            let prev = if i > 0 { flex(i - 1).map(|f| iface(f, 1)) } else { None };
            let p = match (own, prev) {
                (Some(a), Some(b)) => {
                    if (a - b).norm() > tol {
                        return Err(AssemblyError(format!(
                            "joint {}: link {} distal interface {:?} and link {} proximal interface {:?} do not meet (zero pose, m)",
                            i + 1,
                            i,
                            b.as_slice(),
                            i + 1,
                            a.as_slice()
                        )));
                    }
                    a
                }
                (Some(a), None) | (None, Some(a)) => a,
                (None, None) => zero.joint[i].p,
            };
            let (o, ax) = (zero.joint[i].p, zero.axis[i]);
            let off = (p - o) - ax * ax.dot(&(p - o));
            if off.norm() > tol {
                return Err(AssemblyError(format!(
                    "joint {}: the link interface at {:?} m (zero pose) is {:.3e} m off the joint axis",
                    i + 1,
                    p.as_slice(),
                    off.norm()
                )));
            }
            joint_points[i] = p;
        }
        let mut dof_names = rigid.dof_names.clone();
        let mut offsets = Vec::new();
        let mut link_damping = Vec::new();
        for l in links.iter() {
            offsets.push(dof_names.len());
            if let LinkBody::Flexible(f) = l {
                let se = &f.superelement;
                let iname = &se.interface_names[1];
                for c in ["ux", "uy", "uz", "rx", "ry", "rz"] {
                    dof_names.push(format!("{} {iname} {c}", se.name));
                }
                for k in 0..se.n_modes() {
                    dof_names.push(format!("{} mode {}", se.name, k + 1));
                }
                link_damping.push(modal_coordinate_damping(se, &f.modal_damping)?);
            } else {
                link_damping.push(DMatrix::zeros(0, 0));
            }
        }
        let mut distal_compliance = Vec::new();
        for (i, l) in links.iter().enumerate() {
            distal_compliance.push(match l {
                LinkBody::Flexible(f) => {
                    // Craig-Bampton: the boundary stiffness is the exact static condensation (the
                    // fixed-interface modes do not couple statically), so clamping the proximal
                    // interface leaves the distal 6 x 6 block.
                    let k = f.superelement.stiffness_matrix.view((6, 6), (6, 6)).into_owned();
                    let k = Matrix6::from_fn(|r, c| 0.5 * (k[(r, c)] + k[(c, r)]));
                    Some(k.cholesky().map(|c| c.inverse()).ok_or_else(|| {
                        AssemblyError(format!("link {}: the distal interface stiffness is not positive definite", i + 1))
                    })?)
                }
                LinkBody::Rigid => None,
            });
        }
        Ok(FlexibleLinkAssembly {
            rigid,
            links: links.to_vec(),
            zero,
            joint_points,
            offsets,
            link_damping,
            distal_compliance,
            dof_names,
        })
    }

    /// Number of generalized coordinates.
    pub fn n_dof(&self) -> usize {
        self.dof_names.len()
    }

    /// The rigid-link model with the same joints, drives and inertial data (the controller's model).
    pub fn rigid(&self) -> &RigidLinkAssembly {
        &self.rigid
    }

    /// The static tool compliance `D K^-1 D^T` [m/N] of the model at `q` in closed form, without
    /// assembling it: a serial chain loaded at the tool, so the compliances of its members add
    /// (springs in series): per joint `J_i (1/k_i) J_i^T` (`J_i = a_i x (p_tool - o_i)`, Eq. 10-11),
    /// under control plus the servo's `J_v K_c^-1 J_v^T` (Eq. 12-13), and per flexible link its
    /// clamped-proximal distal compliance `C_i` rotated into the base and carried to the tool,
    /// `[1, -r~] C_i [1; r~]` with `r = p_tool - p_distal`. Costs microseconds (the assembled
    /// model's Cholesky is the test oracle).
    pub fn static_tool_compliance(&self, q: &Joints) -> Matrix3<f64> {
        let f = self.rigid.chain.frames(q);
        let tool = f.flange.compose(&self.rigid.tcp).p;
        let mut c = Matrix3::zeros();
        let mut jv = nalgebra::Matrix3x6::zeros();
        for i in 0..NJ {
            let j = f.axis[i].cross(&(tool - f.joint[i].p));
            jv.set_column(i, &j);
            c += j * j.transpose() / self.rigid.spring_stiffness[i];
            if let (Some(ci), LinkBody::Flexible(fl)) = (&self.distal_compliance[i], &self.links[i]) {
                let r = f.joint[i].r * self.zero.joint[i].r.transpose();
                let x = Vector3::from(fl.superelement.interface_positions[1]);
                let pd = r * (x - self.zero.joint[i].p) + f.joint[i].p;
                let rx = (tool - pd).cross_matrix();
                // T = [1, -r~] blockdiag(R, R): tool translation per distal (translation, rotation).
                let mut t = nalgebra::Matrix3x6::zeros();
                t.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
                t.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-rx * r));
                c += t * ci * t.transpose();
            }
        }
        if self.rigid.drives.has_motor_coordinates() {
            let m_hat = self.rigid.link_mass_matrix(q) + Matrix6::from_diagonal(&self.rigid.rotor);
            let (kc, _) = self.rigid.drives.control_matrices(&m_hat);
            if let Some(kc) = kc.cholesky() {
                c += jv * kc.inverse() * jv.transpose();
            }
        }
        (c + c.transpose()) * 0.5
    }

    /// Re-express a state vector `x` (displacements or velocities) of the model at `from` in the
    /// coordinates of the model at `to`, keeping the physical deformation: the spring, motor and
    /// modal coordinates are pose-invariant, the distal-interface coordinates (base axes) are not,
    /// so each link's deformation relative to the rigid motion of its proximal interface, in the
    /// link's own frame, is kept (`e_i = blockdiag(R_i, R_i)' (u_d - T u_p)`). Allocation-free.
    pub fn carry_state(&self, from: &Joints, to: &Joints, x: &mut nalgebra::DVector<f64>) {
        if from == to || x.len() != self.n_dof() {
            return;
        }
        self.map_link_coordinates(from, x, true);
        self.map_link_coordinates(to, x, false);
    }

    /// Distal-interface coordinates of `x` at `q`: absolute (base axes) to link-relative
    /// (`to_relative`) or back, by the recursion of [`FlexibleLinkAssembly::model_at`] on vectors.
    fn map_link_coordinates(&self, q: &Joints, x: &mut nalgebra::DVector<f64>, to_relative: bool) {
        let motors = self.rigid.drives.has_motor_coordinates();
        let f = self.rigid.chain.frames(q);
        let place = |i: usize, p: &Vector3<f64>| -> Vector3<f64> {
            f.joint[i].r * (self.zero.joint[i].r.transpose() * (p - self.zero.joint[i].p)) + f.joint[i].p
        };
        // rigid small motion (translation t, rotation w) of a node moved from a to b
        let carry = |t: Vector3<f64>, w: Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>| t + w.cross(&(b - a));
        let (mut nt, mut nw) = (Vector3::zeros(), Vector3::zeros());
        let mut node_p = place(0, &self.joint_points[0]);
        for i in 0..NJ {
            let ji = place(i, &self.joint_points[i]);
            let joint = x[i] + if motors { x[NJ + i] } else { 0.0 };
            let (pt, pw) = (carry(nt, nw, &node_p, &ji), nw + f.axis[i] * joint);
            match &self.links[i] {
                LinkBody::Rigid => {
                    (nt, nw) = (pt, pw);
                    node_p = ji;
                }
                LinkBody::Flexible(fl) => {
                    let off = self.offsets[i];
                    let pd = place(i, &Vector3::from(fl.superelement.interface_positions[1]));
                    let (rt, rw) = (carry(pt, pw, &ji, &pd), pw);
                    let r = f.joint[i].r * self.zero.joint[i].r.transpose(); // local -> base
                    let get = |k: usize| Vector3::new(x[off + k], x[off + k + 1], x[off + k + 2]);
                    let (dt, dw) = if to_relative {
                        let (dt, dw) = (get(0), get(3));
                        let (et, ew) = (r.transpose() * (dt - rt), r.transpose() * (dw - rw));
                        x.rows_mut(off, 3).copy_from(&et);
                        x.rows_mut(off + 3, 3).copy_from(&ew);
                        (dt, dw)
                    } else {
                        let (dt, dw) = (rt + r * get(0), rw + r * get(3));
                        x.rows_mut(off, 3).copy_from(&dt);
                        x.rows_mut(off + 3, 3).copy_from(&dw);
                        (dt, dw)
                    };
                    (nt, nw) = (dt, dw);
                    node_p = pd;
                }
            }
        }
    }

    /// The linear model at controller joint values `q` [rad].
    pub fn model_at(&self, q: &Joints) -> LinearizedModel {
        let n = self.n_dof();
        let motors = self.rigid.drives.has_motor_coordinates();
        let f = self.rigid.chain.frames(q);
        let bodies = crate::rigid_body_dynamics::bodies_in_base(&f, &self.rigid.inertia);
        let mut mass = DMatrix::zeros(n, n);
        let mut damping = DMatrix::zeros(n, n);
        let mut stiffness = DMatrix::zeros(n, n);
        // placement of link i: x -> R_i (x - o0_i) + o_i
        let place = |i: usize, x: &Vector3<f64>| -> Vector3<f64> {
            f.joint[i].r * (self.zero.joint[i].r.transpose() * (x - self.zero.joint[i].p)) + f.joint[i].p
        };
        let mut node = DMatrix::zeros(6, n);
        let mut node_p = place(0, &self.joint_points[0]);
        for i in 0..NJ {
            let ji = place(i, &self.joint_points[i]);
            let mut prox = transfer(&node, &node_p, &ji);
            for r in 0..3 {
                prox[(3 + r, i)] += f.axis[i][r];
                if motors {
                    prox[(3 + r, NJ + i)] += f.axis[i][r];
                }
            }
            match &self.links[i] {
                LinkBody::Rigid => {
                    // (bodies[5] holds link 6 with the payload)
                    let m6 = point_mass_matrix(&bodies[i], &ji);
                    mass += prox.transpose() * (DMatrix::from_fn(6, 6, |r, c| m6[(r, c)]) * &prox);
                    node = prox;
                    node_p = ji;
                }
                LinkBody::Flexible(fl) => {
                    let se = &fl.superelement;
                    let (nb, nm) = (se.n_boundary(), se.n_modes());
                    let off = self.offsets[i];
                    let mut dist = DMatrix::zeros(6, n);
                    for r in 0..6 {
                        dist[(r, off + r)] = 1.0;
                    }
                    // local (mesh-frame) coordinates from global: rotate node blocks by R_i'
                    let rt = self.zero.joint[i].r * f.joint[i].r.transpose();
                    let mut l = DMatrix::zeros(nb + nm, n);
                    for (k, t) in [&prox, &dist].iter().enumerate() {
                        for b in 0..2 {
                            let blk = rt * t.rows(3 * b, 3);
                            l.rows_mut(6 * k + 3 * b, 3).copy_from(&blk);
                        }
                    }
                    for k in 0..nm {
                        l[(nb + k, off + 6 + k)] = 1.0;
                    }
                    mass += l.transpose() * (&se.mass_matrix * &l);
                    stiffness += l.transpose() * (&se.stiffness_matrix * &l);
                    damping += l.transpose() * (&self.link_damping[i] * &l);
                    node = dist;
                    node_p = place(i, &Vector3::from(se.interface_positions[1]));
                    if i + 1 == NJ {
                        let payload = self.rigid.inertia.payload.transformed(&f.flange);
                        let m6 = point_mass_matrix(&payload, &node_p);
                        mass += node.transpose() * (DMatrix::from_fn(6, 6, |r, c| m6[(r, c)]) * &node);
                    }
                }
            }
        }
        let tool = f.flange.compose(&self.rigid.tcp).p;
        let tool_map = transfer(&node, &node_p, &tool).rows(0, 3).into_owned();
        // joint springs, dampers, motors, control
        for i in 0..NJ {
            stiffness[(i, i)] += self.rigid.spring_stiffness[i];
            damping[(i, i)] += self.rigid.spring_damping[i];
        }
        if motors {
            let m_hat = self.rigid.link_mass_matrix(q) + Matrix6::from_diagonal(&self.rigid.rotor);
            let (kc, cc) = self.rigid.drives.control_matrices(&m_hat);
            for r in 0..NJ {
                mass[(NJ + r, NJ + r)] += self.rigid.rotor[r];
                for c in 0..NJ {
                    stiffness[(NJ + r, NJ + c)] += kc[(r, c)];
                    damping[(NJ + r, NJ + c)] += cc[(r, c)];
                }
            }
        }
        let sym = |a: DMatrix<f64>| (&a + a.transpose()) * 0.5;
        LinearizedModel {
            dof_names: self.dof_names.clone(),
            mass: sym(mass),
            damping: sym(damping),
            stiffness: sym(stiffness),
            tool_map,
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
        // `docs/data.md` oracle pose: D K^-1 D^T = J_v K^-1 J_v^T (Eq. 10-11), and K^-1 D^T F through D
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
        // `docs/data.md`: 1/C_yy = 156.4 N/mm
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

    /// Motor-side tracking error at the tool, `|J_v e|` [m], for a harmonic reference at `f_hz` with
    /// tool-space amplitude `ref_tool` (complex 3-vector [m]) under Eq. 12 with its rigid-model
    /// feedforward `tau = M^ (r'' + K_d r' + K_p r) - M^ (K_d m' + K_p m)`: the closed loop
    /// `(K - w^2 M + i w C) u = [0; M^ (K_p + i w K_d - w^2) r]`, `e = m - r`.
    fn tracking_error(gains: ComputedTorqueGains, f_hz: f64, ref_tool: [nalgebra::Complex<f64>; 3]) -> f64 {
        use nalgebra::Complex;
        let a = assembly(DriveModel::ComputedTorque(gains));
        let q = oracle_q();
        let model = a.model_at(&q);
        let mut jac = Matrix6::zeros();
        a.chain().tool_jacobian(&q, a.tcp(), &mut jac);
        // joint reference: tool translation along ref_tool, tool orientation fixed
        let jinv = jac.try_inverse().unwrap();
        let re = jinv * nalgebra::Vector6::new(ref_tool[0].re, ref_tool[1].re, ref_tool[2].re, 0.0, 0.0, 0.0);
        let im = jinv * nalgebra::Vector6::new(ref_tool[0].im, ref_tool[1].im, ref_tool[2].im, 0.0, 0.0, 0.0);
        let r: Vec<Complex<f64>> = (0..6).map(|i| Complex::new(re[i], im[i])).collect();
        let w = 2.0 * std::f64::consts::PI * f_hz;
        let (kp, kd) = gains.kp_kd();
        let m_hat = a.link_mass_matrix(&q) + Matrix6::from_diagonal(&a.inertia().reflected_rotor_inertia());
        let gain = Complex::new(kp - w * w, w * kd);
        let n = model.n_dof();
        let dyn_k = DMatrix::from_fn(n, n, |i, j| {
            Complex::new(model.stiffness[(i, j)] - w * w * model.mass[(i, j)], w * model.damping[(i, j)])
        });
        let rhs = nalgebra::DVector::from_fn(n, |i, _| {
            if i < 6 { Complex::new(0.0, 0.0) } else { (0..6).map(|j| r[j] * m_hat[(i - 6, j)] * gain).sum() }
        });
        let u = dyn_k.lu().solve(&rhs).unwrap();
        let e: Vec<Complex<f64>> = (0..6).map(|i| u[6 + i] - r[i]).collect();
        (0..3).map(|c| (0..6).map(|j| e[j] * jac[(c, j)]).sum::<Complex<f64>>().norm_sqr()).sum::<f64>().sqrt()
    }

    #[test]
    fn computed_torque_tracks_a_finishing_reference_to_micrometres() {
        // The tuning case: a finishing circle of radius 10 mm at 2500 mm/min (published case 2 feed),
        // i.e. 0.66 Hz, in the xy plane at the oracle pose, no process load. With the rigid-model
        // feedforward the error comes only from the elastic joints the controller's model ignores
        // (low-frequency limit e ~ w^4 K_p^-1 M^-1 M K_s^-1 M r): it falls as 1/w_c^2.
        use nalgebra::Complex;
        let radius = 0.010;
        let f = 2500.0 / 60.0 / 1000.0 / (2.0 * std::f64::consts::PI * radius);
        let circle = [Complex::new(radius, 0.0), Complex::new(0.0, radius), Complex::new(0.0, 0.0)];
        let tuned = tracking_error(ComputedTorqueGains::micrometre_tracking(), f, circle);
        assert!(tuned < 1e-6, "default gains: {:.3} um", tuned * 1e6);
        let soft = tracking_error(ComputedTorqueGains { bandwidth_hz: 2.0, damping_ratio: 1.0 }, f, circle);
        assert!(soft > 10.0 * tuned && soft > 1e-6, "2 Hz loop: {:.3} um vs {:.3} um", soft * 1e6, tuned * 1e6);
        // and a faster 2 Hz, 2 mm repositioning wiggle stays in the micrometre range
        let wiggle = tracking_error(
            ComputedTorqueGains::micrometre_tracking(),
            2.0,
            [Complex::new(0.002, 0.0), Complex::new(0.0, 0.0), Complex::new(0.0, 0.0)],
        );
        assert!(wiggle < 5e-6, "2 Hz wiggle: {:.3} um", wiggle * 1e6);
        eprintln!(
            "tracking error at the tool: circle {:.4} um (20 Hz loop), {:.3} um (2 Hz loop); 2 Hz wiggle {:.3} um",
            tuned * 1e6,
            soft * 1e6,
            wiggle * 1e6
        );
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

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod flexible_tests {
    use super::*;
    use crate::fe::gp225_links::gp225_link_estimates;
    use crate::modal_analysis::modal_analysis;

    fn oracle_q() -> Joints {
        Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians())
    }

    fn tcp() -> Frame {
        Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) }
    }

    fn links(stiffening: f64) -> [LinkBody; NJ] {
        let mut est = gp225_link_estimates();
        for e in est.iter_mut() {
            e.material.youngs_modulus *= stiffening;
        }
        let opts = CraigBamptonOptions { max_modes: 4, ..Default::default() };
        flexible_links_from_estimates(&est, 6, &opts, 0.02).unwrap()
    }

    /// The rigid-link model with the superelements' own rigid-body inertia (same mass distribution).
    fn rigid_twin(robot: &Robot, links: &[LinkBody; NJ]) -> RobotInertia {
        let base = RobotInertia::gp225(robot);
        let bodies: [RigidBodyInertia; NJ] = std::array::from_fn(|i| match &links[i] {
            LinkBody::Flexible(f) => {
                RigidBodyInertia::from_translation_rotation_mass(&f.superelement.rigid_body_mass([0.0; 3])).unwrap()
            }
            LinkBody::Rigid => unreachable!(),
        });
        RobotInertia::from_zero_pose_bodies(robot, &bodies, base.payload, base.rotor_inertia, base.gear_ratio, "twin")
    }

    fn frequencies(m: &LinearizedModel, k: usize) -> Vec<f64> {
        modal_analysis(m).unwrap().frequencies_hz.into_iter().take(k).collect()
    }

    #[test]
    fn all_rigid_links_reproduce_the_rigid_link_model() {
        let robot = Robot::gp225();
        let inertia = RobotInertia::gp225(&robot);
        let q = Joints::from_fn(|i, _| [23.0f64, -41.0, 57.0, 130.0, -77.0, 211.0][i].to_radians());
        for drives in [DriveModel::BrakesLocked, DriveModel::ComputedTorque(ComputedTorqueGains::default())] {
            let rigid = RigidLinkAssembly::new(&robot, &inertia, &tcp(), drives).unwrap().model_at(&q);
            let all = std::array::from_fn(|_| LinkBody::Rigid);
            let flex = FlexibleLinkAssembly::new(&robot, &inertia, all, &tcp(), drives).unwrap().model_at(&q);
            assert_eq!(flex.dof_names, rigid.dof_names);
            for (a, b) in [
                (&flex.mass, &rigid.mass),
                (&flex.stiffness, &rigid.stiffness),
                (&flex.damping, &rigid.damping),
                (&flex.tool_map, &rigid.tool_map),
            ] {
                assert!((a - b).amax() <= 1e-10 * b.amax(), "{}", (a - b).amax());
            }
        }
    }

    #[test]
    fn stiff_links_tend_to_the_rigid_link_frequencies() {
        let robot = Robot::gp225();
        let q = oracle_q();
        let mut prev = f64::INFINITY;
        for stiffening in [1.0, 1e2, 1e4] {
            let l = links(stiffening);
            let inertia = rigid_twin(&robot, &l);
            let rigid = RigidLinkAssembly::new(&robot, &inertia, &tcp(), DriveModel::BrakesLocked).unwrap().model_at(&q);
            let fr = frequencies(&rigid, 6);
            let asm = FlexibleLinkAssembly::new(&robot, &inertia, l, &tcp(), DriveModel::BrakesLocked).unwrap();
            let model = asm.model_at(&q);
            model.validate().unwrap();
            let ff = frequencies(&model, 6);
            // flexibility only lowers the frequencies (the rigid model is the flexible one constrained)
            let mut worst = 0.0f64;
            for i in 0..6 {
                assert!(ff[i] <= fr[i] * (1.0 + 1e-9), "E x {stiffening}: mode {i}: {} above rigid {}", ff[i], fr[i]);
                worst = worst.max(1.0 - ff[i] / fr[i]);
            }
            eprintln!("E x {stiffening}: rigid {fr:?} flexible {ff:?}");
            assert!(worst < prev, "not converging: {worst} after {prev}");
            prev = worst;
            if stiffening == 1e4 {
                assert!(worst < 1e-3, "E x 1e4: {worst}");
            }
        }
    }

    #[test]
    fn flexible_static_compliance_exceeds_the_joint_compliance() {
        let robot = Robot::gp225();
        let q = oracle_q();
        let l = links(1.0);
        let inertia = rigid_twin(&robot, &l);
        let static_c =
            |m: &LinearizedModel| &m.tool_map * m.stiffness.clone().cholesky().unwrap().inverse() * m.tool_map.transpose();
        let rigid = RigidLinkAssembly::new(&robot, &inertia, &tcp(), DriveModel::BrakesLocked).unwrap().model_at(&q);
        let flex = FlexibleLinkAssembly::new(&robot, &inertia, l, &tcp(), DriveModel::BrakesLocked).unwrap().model_at(&q);
        // the FRF solver's static end on the 66-DOF model (pivoted elimination) equals D K^-1 D'
        let h0 = crate::frequency_response::tool_receptance(&flex, &[0.0]).unwrap()[0];
        let c = static_c(&flex);
        assert!((0..9).all(|k| (h0[(k / 3, k % 3)].re - c[(k / 3, k % 3)]).abs() <= 1e-9 * c.amax()));
        let extra = static_c(&flex) - static_c(&rigid);
        let e = extra.symmetric_eigen().eigenvalues;
        assert!(e.iter().all(|&v| v >= -1e-12 * static_c(&rigid).amax()), "{e:?}");
        assert!(e.amax() > 0.0);
    }

    #[test]
    fn closed_form_static_compliance_equals_the_assembled_model() {
        // Oracle: D K^-1 D^T of the assembled model (Cholesky), at two poses, with held and
        // controlled drives, and with one link rigid.
        let robot = Robot::gp225();
        let inertia = RobotInertia::gp225(&robot);
        let mut l = links(1.0);
        l[3] = LinkBody::Rigid;
        for drives in [DriveModel::BrakesLocked, DriveModel::ComputedTorque(ComputedTorqueGains::default())] {
            let asm = FlexibleLinkAssembly::new(&robot, &inertia, l.clone(), &tcp(), drives).unwrap();
            for q in [oracle_q(), Joints::from_fn(|i, _| [23.0f64, -41.0, 57.0, 130.0, -77.0, 211.0][i].to_radians())] {
                let m = asm.model_at(&q);
                let c = &m.tool_map * m.stiffness.clone().cholesky().unwrap().solve(&m.tool_map.transpose());
                let cf = asm.static_tool_compliance(&q);
                let err = (0..9).map(|k| (c[(k / 3, k % 3)] - cf[(k / 3, k % 3)]).abs()).fold(0.0, f64::max);
                assert!(err <= 1e-8 * cf.amax(), "{drives:?}: {err:e} of {:e}", cf.amax());
            }
        }
    }

    #[test]
    fn carried_state_keeps_the_link_deformation_energy_and_round_trips() {
        // The elastic energy u' K u is pose-invariant physics: a state carried from one pose to
        // another keeps it (oracle: the assembled K at both poses); carrying back is the identity.
        let robot = Robot::gp225();
        let inertia = RobotInertia::gp225(&robot);
        let asm = FlexibleLinkAssembly::new(&robot, &inertia, links(1.0), &tcp(), DriveModel::BrakesLocked).unwrap();
        let (qa, qb) = (oracle_q(), Joints::from_fn(|i, _| [23.0f64, -41.0, 57.0, 130.0, -77.0, 211.0][i].to_radians()));
        let (ma, mb) = (asm.model_at(&qa), asm.model_at(&qb));
        let n = ma.n_dof();
        let u0 = nalgebra::DVector::from_fn(n, |i, _| 1e-4 * ((i as f64 * 0.77).sin() + 0.3));
        let mut u = u0.clone();
        asm.carry_state(&qa, &qb, &mut u);
        let (ea, eb) = (u0.dot(&(&ma.stiffness * &u0)), u.dot(&(&mb.stiffness * &u)));
        assert!((ea - eb).abs() <= 1e-9 * ea, "{ea:e} vs {eb:e}");
        assert!((&u - &u0).amax() > 1e-6, "the distal coordinates change with the pose");
        asm.carry_state(&qb, &qa, &mut u);
        assert!((&u - &u0).amax() <= 1e-15, "{:e}", (&u - &u0).amax());
    }

    #[test]
    fn link_damping_leaves_rigid_link_motion_undamped() {
        // Joint motion with rigid links (all link coordinates following rigidly) must see only the
        // joint dampers: the flexible model's damping on the rigid-link subspace equals the
        // rigid-link model's.
        let robot = Robot::gp225();
        let q = oracle_q();
        let l = links(1.0);
        let inertia = rigid_twin(&robot, &l);
        let rigid = RigidLinkAssembly::new(&robot, &inertia, &tcp(), DriveModel::BrakesLocked).unwrap().model_at(&q);
        let asm = FlexibleLinkAssembly::new(&robot, &inertia, l, &tcp(), DriveModel::BrakesLocked).unwrap();
        let flex = asm.model_at(&q);
        // rigid-link subspace: static condensation of the link coordinates under joint deflections
        // (the link coordinates that make K stationary, i.e. the stress-free rigid motion)
        let n = flex.n_dof();
        let kll = flex.stiffness.view((6, 6), (n - 6, n - 6)).into_owned();
        let klj = flex.stiffness.view((6, 0), (n - 6, 6)).into_owned();
        let mut t = DMatrix::zeros(n, 6);
        t.view_mut((0, 0), (6, 6)).copy_from(&DMatrix::identity(6, 6));
        let x = -kll.cholesky().unwrap().solve(&klj);
        t.view_mut((6, 0), (n - 6, 6)).copy_from(&x);
        let c = t.transpose() * &flex.damping * &t;
        assert!((&c - &rigid.damping).amax() <= 1e-6 * rigid.damping.amax(), "{c}");
    }

    #[test]
    fn misplaced_interfaces_are_rejected() {
        let robot = Robot::gp225();
        let inertia = RobotInertia::gp225(&robot);
        let mut l = links(1.0);
        if let LinkBody::Flexible(f) = &mut l[2] {
            f.superelement.interface_positions[0][2] += 0.01;
        }
        let err = FlexibleLinkAssembly::new(&robot, &inertia, l, &tcp(), DriveModel::BrakesLocked).unwrap_err();
        assert!(err.0.contains("do not meet"), "{err}");
    }
}
