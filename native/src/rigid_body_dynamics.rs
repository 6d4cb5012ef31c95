//! Rigid-body dynamics of the 6R chain: link inertial data, the joint-space mass matrix by the
//! composite-rigid-body algorithm (CRBA) and inverse dynamics by the recursive Newton-Euler
//! algorithm (RNEA).
//!
//! References: R. Featherstone, *Rigid Body Dynamics Algorithms*, Springer 2008: spatial inertia
//! (section 2.13, Eq. 2.63), CRBA (chapter 6, Table 6.2); RNEA in vector form: B. Siciliano et al.,
//! *Robotics: Modelling, Planning and Control*, Springer 2009, section 7.5.
//!
//! Both algorithms are written here in the robot base frame: at a configuration `q` every link's
//! inertia is moved to the base (through [`Chain::frames`]), so the CRBA needs no coordinate
//! transforms between links (composite inertias are plain sums along the chain). Derivatives are
//! with respect to the controller joint values (joint signs included). SI units: kg, m, kg m^2,
//! rad, N m.
//!
//! The link inertial data of the GP225 are ESTIMATES (the maker publishes none): the `docs/data.md`
//! masses on the box members of [`crate::fe::gp225_links`] (so the rigid and the flexible link
//! models carry the same mass distribution), a 60 kg spindle + tool, and motor rotor inertias and
//! gear ratios typical of this robot class.

use crate::kinematics::{Chain, ChainFrames};
use crate::robot::{Frame, Joints, NJ, Robot};
use nalgebra::{Matrix3, Matrix6, Vector3};
use serde::{Deserialize, Serialize};

/// Mass properties of one rigid body in a frame attached to it: mass [kg], centre of mass [m]
/// and the inertia tensor about the centre of mass [kg m^2], both in that frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RigidBodyInertia {
    /// Mass [kg].
    pub mass: f64,
    /// Centre of mass [m].
    pub com: Vector3<f64>,
    /// Inertia tensor about the centre of mass [kg m^2].
    pub inertia: Matrix3<f64>,
}

impl RigidBodyInertia {
    /// A massless body.
    pub fn zero() -> Self {
        RigidBodyInertia { mass: 0.0, com: Vector3::zeros(), inertia: Matrix3::zeros() }
    }

    /// The same body expressed in a parent frame, `frame` = pose of this body's frame in the parent.
    pub fn transformed(&self, frame: &Frame) -> Self {
        RigidBodyInertia {
            mass: self.mass,
            com: frame.transform_point(&self.com),
            inertia: frame.r * self.inertia * frame.r.transpose(),
        }
    }

    /// Two bodies rigidly joined (same frame): masses add, the centre of mass is the weighted mean,
    /// inertias add after the parallel-axis (Steiner) shift to the common centre of mass.
    pub fn combined(&self, other: &Self) -> Self {
        let m = self.mass + other.mass;
        if m <= 0.0 {
            return Self::zero();
        }
        let com = (self.com * self.mass + other.com * other.mass) / m;
        let shift = |b: &Self| {
            let d = b.com - com;
            b.inertia + (Matrix3::identity() * d.norm_squared() - d * d.transpose()) * b.mass
        };
        RigidBodyInertia { mass: m, com, inertia: shift(self) + shift(other) }
    }

    /// Spatial inertia about the frame origin in (angular, linear) Plücker coordinates
    /// (Featherstone Eq. 2.63): `[[I_c + m c~ c~', m c~], [m c~', m 1]]`, `c~` = cross matrix of c.
    pub fn spatial(&self) -> Matrix6<f64> {
        let cx = self.com.cross_matrix();
        let mut s = Matrix6::zeros();
        s.fixed_view_mut::<3, 3>(0, 0).copy_from(&(self.inertia + cx * cx.transpose() * self.mass));
        s.fixed_view_mut::<3, 3>(0, 3).copy_from(&(cx * self.mass));
        s.fixed_view_mut::<3, 3>(3, 0).copy_from(&(cx.transpose() * self.mass));
        s.fixed_view_mut::<3, 3>(3, 3).copy_from(&(Matrix3::identity() * self.mass));
        s
    }

    /// The inverse of [`RigidBodyInertia::spatial`] for a 6x6 rigid-body mass matrix about the
    /// origin in (translation, rotation) order, as [`crate::craig_bampton::Superelement::rigid_body_mass`]
    /// returns it: `[[m 1, -m c~], [m c~, I_o]]`. The matrix is symmetrized first.
    pub fn from_translation_rotation_mass(m6: &Matrix6<f64>) -> Result<Self, String> {
        let s = (m6 + m6.transpose()) * 0.5;
        let mass = (s[(0, 0)] + s[(1, 1)] + s[(2, 2)]) / 3.0;
        if !(mass.is_finite() && mass > 0.0) {
            return Err(format!("rigid-body mass must be positive, got {mass}"));
        }
        // m c~ is the (rotation, translation) block
        let mc = s.fixed_view::<3, 3>(3, 0).into_owned();
        let com = Vector3::new(mc[(2, 1)] - mc[(1, 2)], mc[(0, 2)] - mc[(2, 0)], mc[(1, 0)] - mc[(0, 1)]) / (2.0 * mass);
        let cx = com.cross_matrix();
        let inertia = s.fixed_view::<3, 3>(3, 3).into_owned() - cx * cx.transpose() * mass;
        Ok(RigidBodyInertia { mass, com, inertia })
    }

    /// Uniform hollow rectangular box member (the mass spread over the walls): length `l` along
    /// local x from the frame origin, outer width `b` (local y), height `h` (local z), wall `t`;
    /// inertia as the outer solid box minus the inner one [kg, m].
    pub fn hollow_box(mass: f64, l: f64, b: f64, h: f64, t: f64) -> Self {
        let (bi, hi) = ((b - 2.0 * t).max(0.0), (h - 2.0 * t).max(0.0));
        let rho_l = mass / (b * h - bi * hi); // mass per unit section area
        let solid = |w: f64, e: f64| {
            let m = rho_l * w * e;
            Vector3::new(m * (w * w + e * e), m * (l * l + e * e), m * (l * l + w * w)) / 12.0
        };
        let d = solid(b, h) - solid(bi, hi);
        RigidBodyInertia { mass, com: Vector3::new(0.5 * l, 0.0, 0.0), inertia: Matrix3::from_diagonal(&d) }
    }

    /// Uniform solid cylinder of radius `r` and length `l` along local z, from the frame origin.
    pub fn solid_cylinder(mass: f64, r: f64, l: f64) -> Self {
        let ixx = mass * (3.0 * r * r + l * l) / 12.0;
        RigidBodyInertia {
            mass,
            com: Vector3::new(0.0, 0.0, 0.5 * l),
            inertia: Matrix3::from_diagonal(&Vector3::new(ixx, ixx, 0.5 * mass * r * r)),
        }
    }

    /// Checks finite data, non-negative mass, a symmetric positive semi-definite inertia.
    pub fn validate(&self, what: &str) -> Result<(), String> {
        if !(self.mass.is_finite() && self.mass >= 0.0) {
            return Err(format!("{what}: mass must be finite and >= 0 kg, got {}", self.mass));
        }
        if self.com.iter().chain(self.inertia.iter()).any(|v| !v.is_finite()) {
            return Err(format!("{what}: centre of mass and inertia must be finite"));
        }
        let scale = self.inertia.amax().max(f64::MIN_POSITIVE);
        if (self.inertia - self.inertia.transpose()).amax() > 1e-9 * scale {
            return Err(format!("{what}: inertia tensor is not symmetric"));
        }
        let eig = self.inertia.symmetric_eigenvalues();
        if eig.iter().any(|&e| e < -1e-9 * scale) {
            return Err(format!("{what}: inertia tensor is not positive semi-definite (eigenvalues {eig:?})"));
        }
        Ok(())
    }
}

/// The inertial data of a 6R robot (the dynamic parameters a kinematic [`Robot`] lacks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotInertia {
    /// Link i (moved by joint i), in joint frame i (the frame of [`ChainFrames::joint`]).
    pub links: [RigidBodyInertia; NJ],
    /// Spindle + tool (the rigid payload at the flange), in the flange frame (ROS `tool0`).
    pub payload: RigidBodyInertia,
    /// Motor rotor inertia on the motor shaft [kg m^2] (rotor plus the reducer's input stage).
    pub rotor_inertia: [f64; NJ],
    /// Reducer ratio motor angle / joint angle [-].
    pub gear_ratio: [f64; NJ],
    /// Where the numbers come from (shown in outputs).
    pub note: String,
}

impl RobotInertia {
    /// Rotor inertia reflected to the joint side, `J_rotor N^2` [kg m^2] (the inertia of the
    /// motor-side coordinate behind the transmission spring, in joint-side units).
    pub fn reflected_rotor_inertia(&self) -> Joints {
        Joints::from_fn(|i, _| self.rotor_inertia[i] * self.gear_ratio[i] * self.gear_ratio[i])
    }

    /// Checks every body and the motor data.
    pub fn validate(&self) -> Result<(), String> {
        for (i, l) in self.links.iter().enumerate() {
            l.validate(&format!("link {}", i + 1))?;
        }
        self.payload.validate("payload (spindle + tool)")?;
        for i in 0..NJ {
            if !(self.rotor_inertia[i].is_finite() && self.rotor_inertia[i] >= 0.0) {
                return Err(format!("joint {}: rotor inertia must be >= 0 kg m^2, got {}", i + 1, self.rotor_inertia[i]));
            }
            if !(self.gear_ratio[i].is_finite() && self.gear_ratio[i] > 0.0) {
                return Err(format!("joint {}: gear ratio must be > 0, got {}", i + 1, self.gear_ratio[i]));
            }
        }
        Ok(())
    }

    /// Bodies given in the robot base frame at the zero pose (`q = 0`), converted to the joint frames.
    pub fn from_zero_pose_bodies(
        robot: &Robot,
        links_in_base: &[RigidBodyInertia; NJ],
        payload: RigidBodyInertia,
        rotor_inertia: [f64; NJ],
        gear_ratio: [f64; NJ],
        note: &str,
    ) -> Self {
        let f0 = Chain::new(robot).frames(&Joints::zeros());
        RobotInertia {
            links: std::array::from_fn(|i| links_in_base[i].transformed(&f0.joint[i].inverse())),
            payload,
            rotor_inertia,
            gear_ratio,
            note: note.to_string(),
        }
    }

    /// GP225 ESTIMATES (`docs/data.md` section 1 gives only masses; the maker publishes no inertias):
    /// - links 1-6: the `docs/data.md` masses (400, 230, 250, 80, 35, 5 kg) spread uniformly over the hollow
    ///   box members of [`crate::fe::gp225_links::gp225_link_estimates`] (same geometry as the
    ///   flexible-link estimates, so rigid and flexible models carry the same mass distribution);
    /// - spindle + tool: 60 kg (`docs/data.md`), a solid cylinder of radius 0.09 m and length 0.40 m on the
    ///   flange axis starting at the flange (engineering estimate for a 15-20 kW milling spindle);
    /// - motors: rotor inertias [1.0e-2, 1.0e-2, 5.0e-3, 1.5e-3, 1.5e-3, 7.0e-4] kg m^2 (typical of
    ///   AC servo motors of 1-6 kW), reducer ratios [150, 150, 150, 100, 100, 80] (typical of RV
    ///   cycloidal reducers on the main axes); reflected `J N^2` = 225 / 225 / 112.5 / 15 / 15 /
    ///   4.5 kg m^2. All estimates: keep them configurable and label outputs.
    pub fn gp225(robot: &Robot) -> Self {
        let est = crate::fe::gp225_links::gp225_link_estimates();
        let bodies: [RigidBodyInertia; NJ] = std::array::from_fn(|i| {
            let e = &est[i];
            let body = RigidBodyInertia::hollow_box(e.mass, e.length(), e.width, e.height, e.wall);
            body.transformed(&member_frame(e.start, e.end))
        });
        let payload = RigidBodyInertia::solid_cylinder(60.0, 0.09, 0.40);
        Self::from_zero_pose_bodies(
            robot,
            &bodies,
            payload,
            [1.0e-2, 1.0e-2, 5.0e-3, 1.5e-3, 1.5e-3, 7.0e-4],
            [150.0, 150.0, 150.0, 100.0, 100.0, 80.0],
            "GP225 inertial data: ESTIMATES (docs/data.md masses on box-member links, 60 kg spindle + tool cylinder, typical rotor inertias and gear ratios)",
        )
    }
}

/// Frame of a box member from `start` to `end`: x along the member, y = base y unless the member
/// is nearly parallel to it (then base z), as in [`crate::fe::gp225_links`].
fn member_frame(start: [f64; 3], end: [f64; 3]) -> Frame {
    let ex = (Vector3::from(end) - Vector3::from(start)).normalize();
    let up = if ex.y.abs() < 0.9 { Vector3::y() } else { Vector3::z() };
    let ez = ex.cross(&up).normalize();
    let ey = ez.cross(&ex);
    Frame { r: Matrix3::from_columns(&[ex, ey, ez]), p: Vector3::from(start) }
}

/// Every moving body in the robot base at one configuration: link i (with the payload merged into
/// link 6) as world-frame inertia.
pub fn bodies_in_base(frames: &ChainFrames, inertia: &RobotInertia) -> [RigidBodyInertia; NJ] {
    let mut b: [RigidBodyInertia; NJ] = std::array::from_fn(|i| inertia.links[i].transformed(&frames.joint[i]));
    b[NJ - 1] = b[NJ - 1].combined(&inertia.payload.transformed(&frames.flange));
    b
}

/// Joint-space mass matrix M(q) of the rigid links [kg m^2] by the composite-rigid-body algorithm
/// (Featherstone, ch. 6): in base coordinates the composite inertia of the subtree of joint i is
/// `I^c_i = sum_{j >= i} I_j` (spatial inertias about the base origin) and
/// `M_ij = s_i' I^c_max(i,j) s_j` with the joint motion vector `s_i = [a_i; p_i x a_i]` (unit axis
/// `a_i` through the joint origin `p_i`, Plücker coordinates at the base origin). Motor rotors are
/// not included (see [`RobotInertia::reflected_rotor_inertia`]).
pub fn mass_matrix(chain: &Chain, inertia: &RobotInertia, q: &Joints) -> Matrix6<f64> {
    let f = chain.frames(q);
    let bodies = bodies_in_base(&f, inertia);
    let mut composite = Matrix6::zeros();
    let mut ic = [Matrix6::zeros(); NJ];
    for i in (0..NJ).rev() {
        composite += bodies[i].spatial();
        ic[i] = composite;
    }
    let s: [nalgebra::Vector6<f64>; NJ] = std::array::from_fn(|i| {
        let a = f.axis[i];
        let v = f.joint[i].p.cross(&a);
        nalgebra::Vector6::new(a.x, a.y, a.z, v.x, v.y, v.z)
    });
    let mut m = Matrix6::zeros();
    for i in 0..NJ {
        for j in i..NJ {
            let v = s[i].dot(&(ic[j] * s[j]));
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
    m
}

/// Standard gravity in the robot base (base z up) [m/s^2].
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.80665);

/// Inverse dynamics `tau = M(q) qdd + C(q, qd) qd + G(q)` [N m] by the recursive Newton-Euler
/// algorithm in base coordinates (Siciliano et al., section 7.5): forward pass of angular velocity
/// and acceleration and of the joint-origin acceleration, body forces `f = m (a_c - g)`,
/// `n = I a + w x I w` at the centres of mass, backward pass of the joint-origin wrenches,
/// `tau_i = a_i . N_i`. `gravity` is the gravity acceleration in the base (e.g. [`GRAVITY`]).
pub fn inverse_dynamics(
    chain: &Chain,
    inertia: &RobotInertia,
    q: &Joints,
    qd: &Joints,
    qdd: &Joints,
    gravity: &Vector3<f64>,
) -> Joints {
    let f = chain.frames(q);
    let bodies = bodies_in_base(&f, inertia);
    let (mut w, mut wd, mut acc, mut p_prev) = (Vector3::zeros(), Vector3::zeros(), Vector3::zeros(), Vector3::zeros());
    let mut force = [Vector3::zeros(); NJ];
    let mut moment = [Vector3::zeros(); NJ];
    for i in 0..NJ {
        let a = f.axis[i];
        let p = f.joint[i].p;
        // joint-origin acceleration: a point of the parent body
        let r = p - p_prev;
        acc += wd.cross(&r) + w.cross(&w.cross(&r));
        let w_parent = w;
        w += a * qd[i];
        wd += a * qdd[i] + w_parent.cross(&(a * qd[i]));
        let b = &bodies[i];
        let rc = b.com - p;
        let ac = acc + wd.cross(&rc) + w.cross(&w.cross(&rc));
        force[i] = (ac - gravity) * b.mass;
        moment[i] = b.inertia * wd + w.cross(&(b.inertia * w)) + rc.cross(&force[i]);
        p_prev = p;
    }
    let mut tau = Joints::zeros();
    let (mut fnext, mut nnext) = (Vector3::zeros(), Vector3::zeros());
    for i in (0..NJ).rev() {
        let p = f.joint[i].p;
        let p_next = if i + 1 < NJ { f.joint[i + 1].p } else { p };
        let fi = force[i] + fnext;
        let ni = moment[i] + nnext + (p_next - p).cross(&fnext);
        tau[i] = f.axis[i].dot(&ni);
        fnext = fi;
        nnext = ni;
    }
    tau
}

/// Gravity torques G(q) [N m] (RNEA with zero rates), without the L-axis balancer.
pub fn gravity_torques(chain: &Chain, inertia: &RobotInertia, q: &Joints) -> Joints {
    inverse_dynamics(chain, inertia, q, &Joints::zeros(), &Joints::zeros(), &GRAVITY)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn deg(v: [f64; 6]) -> Joints {
        Joints::from_fn(|i, _| v[i].to_radians())
    }

    fn poses() -> Vec<Joints> {
        vec![
            deg([0.0, 30.0, 0.0, 0.0, -60.0, 0.0]),
            deg([23.0, -41.0, 57.0, 130.0, -77.0, 211.0]),
            deg([-150.0, 70.0, -80.0, -300.0, 110.0, -20.0]),
        ]
    }

    #[test]
    fn gp225_preset_masses_follow_data_md() {
        let robot = Robot::gp225();
        let inertia = RobotInertia::gp225(&robot);
        inertia.validate().unwrap();
        let masses: Vec<f64> = inertia.links.iter().map(|l| l.mass).collect();
        assert_eq!(masses, vec![400.0, 230.0, 250.0, 80.0, 35.0, 5.0]);
        assert_eq!(inertia.payload.mass, 60.0);
        assert!((inertia.reflected_rotor_inertia()[0] - 225.0).abs() < 1e-9);
        // link 2 (lower arm, J2 -> J3 vertical at q = 0): centre of mass halfway, at (0.325, 0, 1.225)
        let f0 = Chain::new(&robot).frames(&Joints::zeros());
        let c2 = f0.joint[1].transform_point(&inertia.links[1].com);
        assert!((c2 - Vector3::new(0.325, 0.0, 1.225)).norm() < 1e-12, "{c2:?}");
    }

    #[test]
    fn crba_equals_rnea_columns() {
        // Independent oracle: M e_j = RNEA(q, 0, e_j) without gravity.
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let inertia = RobotInertia::gp225(&robot);
        for q in poses() {
            let m = mass_matrix(&chain, &inertia, &q);
            for j in 0..NJ {
                let mut e = Joints::zeros();
                e[j] = 1.0;
                let col = inverse_dynamics(&chain, &inertia, &q, &Joints::zeros(), &e, &Vector3::zeros());
                for i in 0..NJ {
                    assert!((m[(i, j)] - col[i]).abs() <= 1e-10 * m.amax(), "({i},{j}): {} vs {}", m[(i, j)], col[i]);
                }
            }
            assert!(m.cholesky().is_some(), "M(q) positive definite");
        }
    }

    #[test]
    fn crba_equals_kinetic_energy_from_finite_difference_velocities() {
        // Independent oracle: 2 T(qd) = qd' M qd with the body velocities from central differences
        // of the body poses (Richardson-extrapolated, error O(h^4)).
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let inertia = RobotInertia::gp225(&robot);
        let q = deg([23.0, -41.0, 57.0, 130.0, -77.0, 211.0]);
        let m = mass_matrix(&chain, &inertia, &q);
        let energy = |qd: &Joints| -> f64 {
            let vel = |h: f64| {
                let (fp, fm) = (chain.frames(&(q + qd * h)), chain.frames(&(q - qd * h)));
                let (bp, bm) = (bodies_in_base(&fp, &inertia), bodies_in_base(&fm, &inertia));
                let b0 = bodies_in_base(&chain.frames(&q), &inertia);
                let mut t = 0.0;
                for i in 0..NJ {
                    // body frames: world pose of the body = joint frame i
                    let v = (bp[i].com - bm[i].com) / (2.0 * h);
                    let (rp, rm) = (fp.joint[i].r, fm.joint[i].r);
                    let dr = (rp - rm) / (2.0 * h) * chain.frames(&q).joint[i].r.transpose();
                    let w = Vector3::new(dr[(2, 1)] - dr[(1, 2)], dr[(0, 2)] - dr[(2, 0)], dr[(1, 0)] - dr[(0, 1)]) * 0.5;
                    t += 0.5 * b0[i].mass * v.norm_squared() + 0.5 * w.dot(&(b0[i].inertia * w));
                }
                t
            };
            (4.0 * vel(1e-4) - vel(2e-4)) / 3.0
        };
        let mut seed = 7u64;
        for _ in 0..5 {
            let qd = Joints::from_fn(|_, _| {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            });
            let two_t = 2.0 * energy(&qd);
            let quad = qd.dot(&(m * qd));
            assert!((two_t - quad).abs() <= 1e-8 * quad, "{two_t} vs {quad}");
        }
    }

    #[test]
    fn gravity_torques_equal_potential_energy_gradient() {
        let robot = Robot::gp225();
        let chain = Chain::new(&robot);
        let inertia = RobotInertia::gp225(&robot);
        let q = deg([23.0, -41.0, 57.0, 130.0, -77.0, 211.0]);
        let potential = |q: &Joints| -> f64 {
            bodies_in_base(&chain.frames(q), &inertia).iter().map(|b| -b.mass * GRAVITY.dot(&b.com)).sum()
        };
        let g = gravity_torques(&chain, &inertia, &q);
        for i in 0..NJ {
            let h = 1e-5;
            let mut e = Joints::zeros();
            e[i] = h;
            let d = (potential(&(q + e)) - potential(&(q - e))) / (2.0 * h);
            assert!((g[i] - d).abs() < 1e-6 * g.amax(), "joint {i}: {} vs {d}", g[i]);
        }
    }

    #[test]
    fn combined_and_spatial_round_trip() {
        let a = RigidBodyInertia::hollow_box(20.0, 1.0, 0.2, 0.1, 0.01);
        let b = RigidBodyInertia::solid_cylinder(5.0, 0.05, 0.3)
            .transformed(&Frame { r: Matrix3::identity(), p: Vector3::new(0.3, 0.1, 0.0) });
        let c = a.combined(&b);
        // spatial inertias add about a common point
        assert!((c.spatial() - a.spatial() - b.spatial()).amax() < 1e-12);
        // (translation, rotation) ordering round trip
        let s = c.spatial();
        let mut tr = Matrix6::zeros();
        tr.fixed_view_mut::<3, 3>(0, 0).copy_from(&s.fixed_view::<3, 3>(3, 3));
        tr.fixed_view_mut::<3, 3>(0, 3).copy_from(&s.fixed_view::<3, 3>(3, 0));
        tr.fixed_view_mut::<3, 3>(3, 0).copy_from(&s.fixed_view::<3, 3>(0, 3));
        tr.fixed_view_mut::<3, 3>(3, 3).copy_from(&s.fixed_view::<3, 3>(0, 0));
        let back = RigidBodyInertia::from_translation_rotation_mass(&tr).unwrap();
        assert!(
            (back.mass - c.mass).abs() < 1e-12 && (back.com - c.com).norm() < 1e-12 && (back.inertia - c.inertia).amax() < 1e-12
        );
        assert!(RigidBodyInertia { inertia: -Matrix3::identity(), ..a }.validate("x").is_err());
    }
}
