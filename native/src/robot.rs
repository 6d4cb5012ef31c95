//! The serial robot model: an immutable kinematic chain of six revolute joints with their
//! limits, speeds and transmission stiffness (the "Model" half of a Model/Workspace pair).
//!
//! A chain is stored in the general form a URDF uses: for joint `i`, a fixed transform `origin`
//! from the previous joint frame (or the robot base for joint 1) to the joint frame at zero
//! angle, then a rotation by `theta_i` about the unit `axis` expressed in that frame. The last
//! frame is followed by the fixed `flange` transform (to ROS `tool0` / DH frame 6).
//! A standard DH table (`docs/model.md` Eq. 3, `T = Rz(theta) Tz(d) Tx(a) Rx(alpha)`) maps onto
//! this form exactly: the joint axis is z and each row's fixed part `Tz(d) Tx(a) Rx(alpha)`
//! becomes the origin of the next joint (or the flange transform for row 6).
//!
//! Controller joint values `q` map to chain angles by `theta_i = sign_i * q_i + offset_i`
//! (`docs/model.md` section 1). All angles are radians, lengths metres, stiffness N m/rad.

use nalgebra::{Isometry3, Matrix3, Translation3, Unit, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

/// Number of joints of the robots robomach models (6R arms).
pub const NJ: usize = 6;

/// Controller joint values `q` [rad], one per joint.
pub type Joints = Vector6<f64>;

/// Error building a robot model from user data.
#[derive(Debug, Clone, PartialEq)]
pub struct RobotError(pub String);

impl std::fmt::Display for RobotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for RobotError {}

/// One revolute joint of the chain.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Joint name (controller axis letter or URDF joint name).
    pub name: String,
    /// Fixed transform previous frame -> this joint's frame at zero angle.
    pub origin: Isometry3<f64>,
    /// Rotation axis (unit) in this joint's frame.
    pub axis: Unit<Vector3<f64>>,
    /// `theta = sign * q + offset`: sign (+1 or -1).
    pub sign: f64,
    /// `theta = sign * q + offset`: offset [rad].
    pub offset: f64,
    /// Controller limits `[q_min, q_max]` [rad].
    pub limits: [f64; 2],
    /// Maximum joint speed [rad/s].
    pub max_speed: f64,
    /// Transmission (torsional) stiffness at the joint [N m/rad].
    pub stiffness: f64,
    /// Transmission damping at the joint [N m s/rad].
    pub damping: f64,
}

impl Joint {
    /// Chain angle `theta` [rad] for controller value `q` [rad].
    #[inline]
    pub fn theta(&self, q: f64) -> f64 {
        self.sign * q + self.offset
    }
    /// Controller value `q` [rad] for chain angle `theta` [rad].
    #[inline]
    pub fn q_of_theta(&self, theta: f64) -> f64 {
        (theta - self.offset) * self.sign
    }
}

/// One row of a standard DH table (Eq. 3) plus the controller mapping of its joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DhRow {
    /// Link length a [m].
    pub a: f64,
    /// Link twist alpha [rad].
    pub alpha: f64,
    /// Link offset d [m].
    pub d: f64,
    /// `theta = sign * q + offset`.
    pub sign: f64,
    /// `theta = sign * q + offset` [rad].
    pub offset: f64,
}

impl DhRow {
    /// The fixed part `Tz(d) Tx(a) Rx(alpha)` of the DH link transform (Eq. 3).
    pub fn fixed_part(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(self.a, 0.0, 0.0) * Translation3::new(0.0, 0.0, self.d),
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.alpha),
        )
    }
}

/// Per-joint data that a DH table does not hold.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointData {
    /// Joint name.
    pub name: String,
    /// `[q_min, q_max]` [rad].
    pub limits: [f64; 2],
    /// Maximum speed [rad/s].
    pub max_speed: f64,
    /// Stiffness [N m/rad].
    pub stiffness: f64,
    /// Damping [N m s/rad].
    pub damping: f64,
}

/// An immutable 6R robot model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    /// Model name, e.g. "Yaskawa Motoman GP225".
    pub name: String,
    /// The six joints, base to wrist.
    pub joints: [Joint; NJ],
    /// Fixed transform from the last joint frame to the flange (ROS `tool0`, DH frame 6).
    pub flange: Isometry3<f64>,
}

impl Robot {
    /// Build from a standard DH table (Eq. 3) and per-joint data.
    pub fn from_dh(name: &str, rows: &[DhRow; NJ], data: &[JointData; NJ]) -> Result<Self, RobotError> {
        let joints: [Joint; NJ] = std::array::from_fn(|i| Joint {
            name: data[i].name.clone(),
            origin: if i == 0 { Isometry3::identity() } else { rows[i - 1].fixed_part() },
            axis: Vector3::z_axis(),
            sign: rows[i].sign,
            offset: rows[i].offset,
            limits: data[i].limits,
            max_speed: data[i].max_speed,
            stiffness: data[i].stiffness,
            damping: data[i].damping,
        });
        let robot = Robot { name: name.to_string(), joints, flange: rows[NJ - 1].fixed_part() };
        robot.validate()?;
        Ok(robot)
    }

    /// Build from a general chain (e.g. one read from a URDF file).
    pub fn from_chain(name: &str, joints: [Joint; NJ], flange: Isometry3<f64>) -> Result<Self, RobotError> {
        let robot = Robot { name: name.to_string(), joints, flange };
        robot.validate()?;
        Ok(robot)
    }

    /// Check the physical sanity of the data (finite, ordered limits, positive stiffness).
    pub fn validate(&self) -> Result<(), RobotError> {
        for (i, j) in self.joints.iter().enumerate() {
            let n = i + 1;
            if !(j.sign == 1.0 || j.sign == -1.0) {
                return Err(RobotError(format!("joint {n} ({}): sign must be +1 or -1, got {}", j.name, j.sign)));
            }
            if !(j.limits[0].is_finite() && j.limits[1].is_finite() && j.limits[0] < j.limits[1]) {
                return Err(RobotError(format!(
                    "joint {n} ({}): limits must be finite with min < max, got [{}, {}] rad",
                    j.name, j.limits[0], j.limits[1]
                )));
            }
            if !(j.stiffness.is_finite() && j.stiffness > 0.0) {
                return Err(RobotError(format!("joint {n} ({}): stiffness must be > 0 N m/rad, got {}", j.name, j.stiffness)));
            }
            if !(j.damping.is_finite() && j.damping >= 0.0) {
                return Err(RobotError(format!("joint {n} ({}): damping must be >= 0, got {}", j.name, j.damping)));
            }
            if !(j.max_speed.is_finite() && j.max_speed > 0.0) {
                return Err(RobotError(format!("joint {n} ({}): max speed must be > 0 rad/s, got {}", j.name, j.max_speed)));
            }
            let a = j.axis.into_inner();
            if !(a.iter().all(|v| v.is_finite()) && (a.norm() - 1.0).abs() < 1e-9) {
                return Err(RobotError(format!("joint {n} ({}): axis must be a finite unit vector", j.name)));
            }
        }
        Ok(())
    }

    /// Joint stiffness vector `k` [N m/rad].
    pub fn stiffness(&self) -> Joints {
        Joints::from_fn(|i, _| self.joints[i].stiffness)
    }

    /// Replace the joint stiffnesses [N m/rad] (e.g. from a job file override).
    pub fn with_stiffness(mut self, k: &[f64; NJ]) -> Result<Self, RobotError> {
        for (j, &v) in self.joints.iter_mut().zip(k) {
            j.stiffness = v;
        }
        self.validate()?;
        Ok(self)
    }

    /// Whether `q` lies inside the joint limits shrunk by `margin` [rad].
    pub fn within_limits(&self, q: &Joints, margin: f64) -> bool {
        self.joints.iter().zip(q.iter()).all(|(j, &v)| v >= j.limits[0] + margin && v <= j.limits[1] - margin)
    }

    /// The GP225's standard DH table with controller signs and offsets (`docs/data.md` section 1).
    pub fn gp225_dh_table() -> [DhRow; NJ] {
        use std::f64::consts::FRAC_PI_2;
        let row = |a: f64, alpha: f64, d: f64, sign: f64, offset: f64| DhRow { a, alpha, d, sign, offset };
        [
            row(0.325, -FRAC_PI_2, 0.650, 1.0, 0.0),
            row(1.150, 0.0, 0.0, 1.0, -FRAC_PI_2),
            row(0.300, -FRAC_PI_2, 0.0, -1.0, 0.0),
            row(0.0, FRAC_PI_2, 1.225, -1.0, 0.0),
            row(0.0, -FRAC_PI_2, 0.0, -1.0, 0.0),
            row(0.0, 0.0, 0.250, -1.0, 0.0),
        ]
    }

    /// The Yaskawa Motoman GP225 preset (`docs/data.md` section 1 and 2): DH table with controller
    /// signs and offsets, limits, speeds, and the joint stiffness/damping of the published
    /// Digital-Model (x10^3 scale, see `docs/data.md`).
    pub fn gp225() -> Self {
        let rows = Self::gp225_dh_table();
        let names = ["S", "L", "U", "R", "B", "T"];
        let lim_deg: [[f64; 2]; NJ] =
            [[-180.0, 180.0], [-60.0, 76.0], [-86.0, 90.0], [-360.0, 360.0], [-125.0, 125.0], [-360.0, 360.0]];
        let speed_deg: [f64; NJ] = [120.0, 97.0, 115.0, 145.0, 145.0, 220.0];
        let k = [8.8525e5, 1.9915e6, 1.9944e6, 1.6663e5, 3.0243e5, 4.85e3];
        let c = [2371.92, 2918.17, 670.37, 316.03, 77.51, 5.89];
        let data: [JointData; NJ] = std::array::from_fn(|i| JointData {
            name: names[i].to_string(),
            limits: [lim_deg[i][0].to_radians(), lim_deg[i][1].to_radians()],
            max_speed: f64::to_radians(speed_deg[i]),
            stiffness: k[i],
            damping: c[i],
        });
        match Self::from_dh("Yaskawa Motoman GP225", &rows, &data) {
            Ok(r) => r,
            Err(e) => unreachable!("the GP225 preset is valid: {e}"),
        }
    }
}

/// A rigid transform stored as a rotation matrix and a translation: the cheap form used in the
/// per-point loops (composition is 27 multiplications, rotation of a vector 9).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// Rotation matrix.
    pub r: Matrix3<f64>,
    /// Translation [m].
    pub p: Vector3<f64>,
}

impl Frame {
    /// The identity transform.
    pub fn identity() -> Self {
        Frame { r: Matrix3::identity(), p: Vector3::zeros() }
    }
    /// Composition `self * other`.
    #[inline]
    pub fn compose(&self, other: &Frame) -> Frame {
        Frame { r: self.r * other.r, p: self.r * other.p + self.p }
    }
    /// Inverse transform.
    #[inline]
    pub fn inverse(&self) -> Frame {
        let rt = self.r.transpose();
        Frame { r: rt, p: -(rt * self.p) }
    }
    /// Transform a point.
    #[inline]
    pub fn transform_point(&self, v: &Vector3<f64>) -> Vector3<f64> {
        self.r * v + self.p
    }
    /// Convert to a nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        let rot = nalgebra::Rotation3::from_matrix_unchecked(self.r);
        Isometry3::from_parts(Translation3::from(self.p), UnitQuaternion::from_rotation_matrix(&rot))
    }
}

impl From<&Isometry3<f64>> for Frame {
    fn from(iso: &Isometry3<f64>) -> Self {
        Frame { r: iso.rotation.to_rotation_matrix().into_inner(), p: iso.translation.vector }
    }
}
