//! Forward kinematics and the geometric Jacobian specialised to the ortho-parallel 6R arm with a
//! spherical wrist (OPW: Brandstoetter, Angerer, Hofbaur, "An analytical solution of the inverse
//! kinematics problem of industrial serial manipulators with an ortho-parallel basis and a
//! spherical wrist", 2014): axis 2 perpendicular to axis 1, axis 3 parallel to axis 2, axes 4-6
//! meeting in one point with 4 perpendicular to 5 and 5 perpendicular to 6.
//!
//! For that structure the product of exponentials (`docs/model.md` Eq. 2; Murray, Li, Sastry,
//! A Mathematical Introduction to Robotic Manipulation, 1994, Eq. 3.3) collapses to planar
//! rotations. In a base frame `B` at a point of axis 1, with `z` along axis 1 and `y` along
//! axis 2 (both as they turn for positive controller values, at `q = 0`):
//!
//! ```text
//! c(q)  = Rz(q1) [p2 + Ry(q2) (p3 - p2) + Ry(q2 + s3 q3) (c0 - p3)]     wrist centre
//! R(q)  = RB Rz(q1) Ry(q2 + s3 q3) M1 Rz(q4) Ry(q5 + beta) Rz(q6) M2      flange rotation
//! p(q)  = P1 + RB (c(q) + RB^T R(q) f)                                    flange origin
//! ```
//!
//! `p2`, `p3`: points of axes 2 and 3, `c0`: the wrist centre, all at `q = 0` in `B`; `s3 = +-1`
//! (axis 3 along or against axis 2); `M1 = RB^T W` with `W` the wrist frame (`z` along axis 4,
//! `y` along axis 5); `beta` turns axis 4 onto axis 6 about axis 5; `M2 = Ry(-beta) W^T R0`
//! with `R0` the flange rotation at `q = 0`; `f` the wrist centre to flange origin in the flange
//! frame. The Jacobian columns (Siciliano et al., Robotics, Eq. 3.30) come from the same sines
//! and cosines: `w1 = z`, `w2 = Rz(q1) y`, `w3 = s3 w2`, and the wrist axes are columns of
//! `Rz(q1) Ry(q23) M1 Rz(q4) Ry(q5 + beta)`, all through `c(q)`.
//!
//! [`OpwKinematics::from_chain`] derives the constants from any [`Chain`] (DH- or URDF-built)
//! and accepts them only if the result equals the generic chain product to 1e-12 at test poses;
//! [`Chain`] then uses this path. Lengths in metres, angles in radians (controller values).

use crate::kinematics::Chain;
use crate::robot::{Frame, Joints, NJ};
use nalgebra::{Matrix3, Matrix6, Vector3};

/// `2 / pi`.
const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
/// `pi / 2` split for Cody-Waite reduction: the first part has 33 significant bits, so `k *
/// PIO2_HI` is exact for `|k| < 2^20`; `PIO2_HI + PIO2_LO` is `pi / 2` to about 1e-21.
const PIO2_HI: f64 = 1.570_796_326_734_125_6;
const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
/// Adding and subtracting `1.5 * 2^52` rounds a double of magnitude below `2^51` to an integer
/// (round to nearest, ties to even) without a libm call.
const ROUNDING: f64 = 6_755_399_441_055_744.0;

/// `sin x` and `cos x` [rad]. Reduction by multiples of `pi / 2` (Cody and Waite, Software
/// Manual for the Elementary Functions, 1980, chapter 8) to `|r| <= pi / 4`, then the Taylor
/// series of sine to `r^17` and of cosine to `r^18`: the first omitted terms are below 1e-19, so
/// the result is within a few units in the last place of the exact value (checked against libm
/// in the tests). For `|x| >= 1e5` (never a joint angle) it defers to libm.
#[inline(always)]
pub fn sin_cos(x: f64) -> (f64, f64) {
    if !(x.abs() < 1.0e5) {
        return x.sin_cos();
    }
    let k = (x * FRAC_2_PI + ROUNDING) - ROUNDING;
    let r = (x - k * PIO2_HI) - k * PIO2_LO;
    let z = r * r;
    // 1/n! for n = 3..17 (odd, alternating) and n = 2..18 (even, alternating).
    let s = r + r
        * z
        * (-1.0 / 6.0
            + z * (1.0 / 120.0
                + z * (-1.0 / 5040.0
                    + z * (1.0 / 362_880.0
                        + z * (-1.0 / 39_916_800.0
                            + z * (1.0 / 6_227_020_800.0
                                + z * (-1.0 / 1_307_674_368_000.0 + z * (1.0 / 355_687_428_096_000.0))))))));
    let c = 1.0
        + z * (-0.5
            + z * (1.0 / 24.0
                + z * (-1.0 / 720.0
                    + z * (1.0 / 40_320.0
                        + z * (-1.0 / 3_628_800.0
                            + z * (1.0 / 479_001_600.0
                                + z * (-1.0 / 87_178_291_200.0
                                    + z * (1.0 / 20_922_789_888_000.0 + z * (-1.0 / 6_402_373_705_728_000.0)))))))));
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// The constants of one OPW arm (see the module documentation).
#[derive(Debug, Clone, PartialEq)]
pub struct OpwKinematics {
    /// Base frame `B`: a point of axis 1 and the rotation to the robot base.
    p1: Vector3<f64>,
    rb: Matrix3<f64>,
    /// `rb` is the identity (exactly): the world is `B` up to the translation.
    rb_identity: bool,
    /// Axis 2 and 3 points and the wrist centre at `q = 0`, in `B`.
    p2: Vector3<f64>,
    d23: Vector3<f64>,
    d3c: Vector3<f64>,
    /// Axis 3 along (+1) or against (-1) axis 2.
    s3: f64,
    m1: Matrix3<f64>,
    beta: f64,
    m2: Matrix3<f64>,
    /// Wrist centre to flange origin, in the flange frame.
    f: Vector3<f64>,
}

/// Sines, cosines and the points shared by the pose and the Jacobian.
struct ArmState {
    /// `(sin, cos)` of q1.
    sc1: (f64, f64),
    /// `Rz(q1) p2` and `Rz(q1) (p2 + Ry(q2) d23)`: points of axes 2 and 3.
    x2: Vector3<f64>,
    x3: Vector3<f64>,
    /// Wrist centre.
    c: Vector3<f64>,
    /// `Rz(q1) Ry(q23) M1`.
    a: Matrix3<f64>,
    /// `(sin, cos)` of q4 and of q5 + beta, and of q6.
    sc4: (f64, f64),
    sc5: (f64, f64),
    sc6: (f64, f64),
}

impl OpwKinematics {
    /// The OPW form of `chain`, if its geometry has that structure and the specialised product
    /// reproduces the generic one (positions to 1e-12 m, rotations to 1e-12) at a set of poses.
    pub fn from_chain(chain: &Chain) -> Option<Self> {
        let f0 = chain.frames_generic(&Joints::zeros());
        let a: [Vector3<f64>; NJ] = f0.axis;
        let p: [Vector3<f64>; NJ] = std::array::from_fn(|i| f0.joint[i].p);
        let tol = 1e-12;
        if a[0].dot(&a[1]).abs() > tol || a[1].cross(&a[2]).norm() > tol {
            return None;
        }
        if a[3].dot(&a[4]).abs() > tol || a[4].dot(&a[5]).abs() > tol {
            return None;
        }
        // Wrist centre: the closest points of axes 4 and 5, which must meet; axis 6 through it.
        let n = a[3].cross(&a[4]);
        let nn = n.norm_squared();
        if nn < 0.5 {
            return None;
        }
        let d = p[4] - p[3];
        let s = d.cross(&a[4]).dot(&n) / nn;
        let t = d.cross(&a[3]).dot(&n) / nn;
        let (ca, cb) = (p[3] + a[3] * s, p[4] + a[4] * t);
        let c0 = (ca + cb) * 0.5;
        if (ca - cb).norm() > 1e-9 || (c0 - p[5]).cross(&a[5]).norm() > 1e-9 {
            return None;
        }
        let (z, y) = (a[0], a[1]);
        let rb = Matrix3::from_columns(&[y.cross(&z), y, z]);
        let p1 = p[0];
        let local = |v: Vector3<f64>| rb.transpose() * (v - p1);
        let (p2, p3, c0l) = (local(p[1]), local(p[2]), local(c0));
        let w = Matrix3::from_columns(&[a[4].cross(&a[3]), a[4], a[3]]);
        let a6w = w.transpose() * a[5];
        let beta = a6w.x.atan2(a6w.z);
        let ry = |t: f64| {
            let (s, c) = t.sin_cos();
            Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
        };
        let opw = OpwKinematics {
            p1,
            rb,
            rb_identity: rb == Matrix3::identity(),
            p2,
            d23: p3 - p2,
            d3c: c0l - p3,
            s3: a[1].dot(&a[2]).signum(),
            m1: rb.transpose() * w,
            beta,
            m2: ry(-beta) * w.transpose() * f0.flange.r,
            f: f0.flange.r.transpose() * (f0.flange.p - c0),
        };
        opw.agrees_with(chain).then_some(opw)
    }

    /// Whether the specialised pose and Jacobian equal the generic ones at fixed test poses.
    fn agrees_with(&self, chain: &Chain) -> bool {
        let tool = Frame { r: Matrix3::identity(), p: Vector3::new(0.05, -0.02, 0.3) };
        (0..24).all(|k| {
            let q = Joints::from_fn(|i, _| ((k * 7 + i * 3) % 13) as f64 * 0.61 - 3.5 + 0.1 * i as f64);
            let g = chain.flange_pose_generic(&q);
            let s = self.flange_pose(&q);
            let (mut jg, mut js) = (Matrix6::zeros(), Matrix6::zeros());
            chain.tool_jacobian_generic(&q, &tool, &mut jg);
            self.tool_jacobian(&q, &tool, &mut js);
            (g.p - s.p).amax() < 1e-12 && (g.r - s.r).amax() < 1e-12 && (jg - js).amax() < 1e-12
        })
    }

    #[inline(always)]
    fn arm(&self, q: &Joints) -> ArmState {
        let sc1 = sin_cos(q[0]);
        let (s2, c2) = sin_cos(q[1]);
        let (s3, c3) = sin_cos(self.s3 * q[2]);
        let (s23, c23) = (s2 * c3 + c2 * s3, c2 * c3 - s2 * s3);
        let sc4 = sin_cos(q[3]);
        let sc5 = sin_cos(q[4] + self.beta);
        let sc6 = sin_cos(q[5]);
        // Ry(t) v = (c vx + s vz, vy, -s vx + c vz); Rz(t) v = (c vx - s vy, s vx + c vy, vz).
        let ry = |s: f64, c: f64, v: &Vector3<f64>| Vector3::new(c * v.x + s * v.z, v.y, c * v.z - s * v.x);
        let (s1, c1) = sc1;
        let rz = |v: &Vector3<f64>| Vector3::new(c1 * v.x - s1 * v.y, s1 * v.x + c1 * v.y, v.z);
        let e3 = self.p2 + ry(s2, c2, &self.d23);
        let cl = e3 + ry(s23, c23, &self.d3c);
        // Rz(q1) Ry(q23), then times M1.
        let r01 = Matrix3::new(c1 * c23, -s1, c1 * s23, s1 * c23, c1, s1 * s23, -s23, 0.0, c23);
        ArmState { sc1, x2: rz(&self.p2), x3: rz(&e3), c: rz(&cl), a: r01 * self.m1, sc4, sc5, sc6 }
    }

    /// Flange rotation in `B` from the arm state: `A Rz(q4) Ry(q5 + beta) Rz(q6) M2` (the ZYZ
    /// product written out).
    #[inline(always)]
    fn rotation(&self, st: &ArmState) -> Matrix3<f64> {
        let ((s4, c4), (s5, c5), (s6, c6)) = (st.sc4, st.sc5, st.sc6);
        let zyz = Matrix3::new(
            c4 * c5 * c6 - s4 * s6,
            -c4 * c5 * s6 - s4 * c6,
            c4 * s5,
            s4 * c5 * c6 + c4 * s6,
            -s4 * c5 * s6 + c4 * c6,
            s4 * s5,
            -s5 * c6,
            s5 * s6,
            c5,
        );
        st.a * zyz * self.m2
    }

    /// `B` to the robot base.
    #[inline(always)]
    fn to_base(&self, r: Matrix3<f64>, p: Vector3<f64>) -> Frame {
        if self.rb_identity { Frame { r, p: p + self.p1 } } else { Frame { r: self.rb * r, p: self.rb * p + self.p1 } }
    }

    /// Flange pose `T_b_6(q)` (equal to [`Chain::flange_pose`]).
    #[inline]
    pub fn flange_pose(&self, q: &Joints) -> Frame {
        let st = self.arm(q);
        let r = self.rotation(&st);
        let p = st.c + r * self.f;
        self.to_base(r, p)
    }

    /// Tool pose and the geometric Jacobian at the tool point (equal to
    /// [`Chain::tool_jacobian`]).
    #[inline]
    pub fn tool_jacobian(&self, q: &Joints, tool: &Frame, jac: &mut Matrix6<f64>) -> Frame {
        let st = self.arm(q);
        let r = self.rotation(&st);
        let pt = st.c + r * (self.f + tool.p);
        let (s1, c1) = st.sc1;
        let ((s4, c4), (s5, c5)) = (st.sc4, st.sc5);
        let w1 = Vector3::z();
        let w2 = Vector3::new(-s1, c1, 0.0);
        let w3 = w2 * self.s3;
        let w4 = st.a.column(2).into_owned();
        let w5 = st.a * Vector3::new(-s4, c4, 0.0);
        let w6 = st.a * Vector3::new(c4 * s5, s4 * s5, c5);
        let dc = pt - st.c;
        let cols = [
            (w1.cross(&pt), w1),
            (w2.cross(&(pt - st.x2)), w2),
            (w3.cross(&(pt - st.x3)), w3),
            (w4.cross(&dc), w4),
            (w5.cross(&dc), w5),
            (w6.cross(&dc), w6),
        ];
        for (i, (v, w)) in cols.iter().enumerate() {
            let (v, w) = if self.rb_identity { (*v, *w) } else { (self.rb * v, self.rb * w) };
            jac.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            jac.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        // The returned pose by the same operations as `flange_pose(q).compose(tool)` (bit for
        // bit: callers compare FK alone with FK + Jacobian).
        self.to_base(r, st.c + r * self.f).compose(tool)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::robot::{DhRow, Robot};

    /// The GP225's joint data on edited DH rows.
    fn gp225_variant(name: &str, rows: &[DhRow; NJ]) -> Robot {
        let data = Robot::gp225().joints.map(|j| crate::robot::JointData {
            name: j.name.clone(),
            limits: j.limits,
            max_speed: j.max_speed,
            stiffness: j.stiffness,
            damping: j.damping,
        });
        Robot::from_dh(name, rows, &data).unwrap()
    }

    #[test]
    fn sin_cos_matches_libm() {
        let mut worst: f64 = 0.0;
        let mut x = -40.0;
        while x < 40.0 {
            let (s, c) = sin_cos(x);
            worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            x += 0.000_731;
        }
        // Quadrant boundaries and tiny arguments.
        for k in -20..20 {
            for e in [-1e-15, 0.0, 1e-15] {
                let x = k as f64 * std::f64::consts::FRAC_PI_4 + e;
                let (s, c) = sin_cos(x);
                worst = worst.max((s - x.sin()).abs()).max((c - x.cos()).abs());
            }
        }
        assert!(worst < 4e-16, "max |error| {worst:e}");
        assert_eq!(sin_cos(1e-300), (1e-300, 1.0));
        let big = sin_cos(3.0e6);
        assert_eq!(big, 3.0e6f64.sin_cos());
    }

    #[test]
    fn gp225_uses_the_specialised_path() {
        let chain = Chain::new(&Robot::gp225());
        assert!(chain.is_opw());
        assert!(OpwKinematics::from_chain(&chain).is_some());
    }

    #[test]
    fn specialised_equals_generic_at_random_poses() {
        // Random in-limit and out-of-limit poses, an offset TCP, a robot with a rotated and
        // shifted base (so that B is not the identity) and one with axis 3 reversed.
        let mut robots = vec![Robot::gp225()];
        let mut rows = Robot::gp225_dh_table();
        rows[0].alpha = std::f64::consts::FRAC_PI_2;
        rows[2].sign = 1.0;
        rows[5].d = 0.31;
        robots.push(gp225_variant("variant", &rows));
        let mut seed = 7u64;
        let mut u = move || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let tool = Frame {
            r: crate::kinematics::axis_rotation(&Vector3::new(0.3, -0.5, 0.8).normalize(), 0.7),
            p: Vector3::new(0.04, 0.01, 0.27),
        };
        for robot in &robots {
            let chain = Chain::new(robot);
            let opw = OpwKinematics::from_chain(&chain).unwrap();
            for _ in 0..2000 {
                let q = Joints::from_fn(|_, _| (u() * 2.0 - 1.0) * 7.0);
                let (g, s) = (chain.flange_pose_generic(&q), opw.flange_pose(&q));
                assert!((g.p - s.p).amax() < 1e-12 && (g.r - s.r).amax() < 1e-12, "{q:?}");
                let (mut jg, mut js) = (Matrix6::zeros(), Matrix6::zeros());
                let tg = chain.tool_jacobian_generic(&q, &tool, &mut jg);
                let ts = opw.tool_jacobian(&q, &tool, &mut js);
                assert!((jg - js).amax() < 1e-12, "{q:?}: {:e}", (jg - js).amax());
                assert!((tg.p - ts.p).amax() < 1e-12 && (tg.r - ts.r).amax() < 1e-12);
            }
        }
    }

    #[test]
    fn a_non_opw_chain_keeps_the_generic_path() {
        // Axis 3 tilted: not ortho-parallel.
        let mut rows = Robot::gp225_dh_table();
        rows[1].alpha = 0.2;
        let robot = gp225_variant("skewed", &rows);
        let chain = Chain::new(&robot);
        assert!(!chain.is_opw());
        assert!(OpwKinematics::from_chain(&chain).is_none());
    }
}
