//! Closed-form inverse kinematics of 6R arms with an ortho-parallel shoulder and a spherical
//! wrist (`docs/model.md` section 1, Eq. 5): all up to 8 solutions, labelled with their
//! configuration, and the singularity proximity of a pose.
//!
//! Method: product-of-exponentials form `T(theta) = e^{xi1 th1} ... e^{xi6 th6} M` and the
//! Paden-Kahan subproblems (Murray, Li, Sastry, A Mathematical Introduction to Robotic
//! Manipulation, 1994, section 3.3.2):
//! 1. the wrist centre `c` (intersection of axes 4-6) depends on joints 1-3 only. Joint 1 turns
//!    the target wrist centre into the arm plane of joints 2/3 (`A cos th1 + B sin th1 = b`,
//!    two roots: front/back);
//! 2. joint 3 from the shoulder-wrist distance (subproblem 3, two roots: elbow up/down);
//! 3. joint 2 by rotating the elbow-wrist vector onto the target (subproblem 1);
//! 4. joints 4, 5 from the direction of axis 6 (subproblem 2, two roots: wrist flip), joint 6 by
//!    subproblem 1.
//!
//! The structure required (axis 2 perpendicular to axis 1, axis 3 parallel to axis 2, axes 4-6
//! meeting in one point) is checked from the zero-configuration geometry, so DH- and URDF-built
//! robots share one solver. Angles in radians, lengths in metres.

use crate::deviation::{Configuration, SingularityProximity};
use crate::kinematics::Chain;
use crate::robot::{Frame, Joints, NJ, Robot, RobotError};
use nalgebra::{Matrix3, Vector3};
use std::f64::consts::{PI, TAU};

/// One IK solution in controller values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Controller joint values [rad], each wrapped to the representative inside the limits that
    /// is nearest zero (or nearest the reference in [`IkSolver::solve_nearest`]).
    pub q: Joints,
    /// Configuration labels.
    pub configuration: Configuration,
}

/// The solutions of one IK query (fixed capacity, no allocation).
#[derive(Debug, Clone, Copy)]
pub struct IkSolutions {
    solutions: [IkSolution; 8],
    len: usize,
    /// Geometric solutions that exist but have a joint outside the limits (minus margin).
    pub outside_limits: usize,
}

impl Default for IkSolutions {
    fn default() -> Self {
        IkSolutions {
            solutions: [IkSolution { q: Joints::zeros(), configuration: Configuration::default() }; 8],
            len: 0,
            outside_limits: 0,
        }
    }
}

impl IkSolutions {
    /// Solutions inside the limits.
    pub fn as_slice(&self) -> &[IkSolution] {
        &self.solutions[..self.len]
    }
    /// Number of solutions inside the limits.
    pub fn len(&self) -> usize {
        self.len
    }
    /// No solution inside the limits.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Result of following a path point on one branch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum IkNearest {
    /// The branch's solution, inside the limits, nearest the reference.
    Found(IkSolution),
    /// The pose is reachable on this branch but not inside the joint limits.
    OutOfLimits,
    /// The wrist centre is out of reach (no geometric solution on this branch).
    Unreachable,
}

/// Closed-form IK solver for one robot (immutable; build once, query from many threads).
#[derive(Debug, Clone)]
pub struct IkSolver {
    chain: Chain,
    w: [Vector3<f64>; NJ],
    /// Joint 1 axis point, joint-2 plane foot point (the joint-3 foot and the zero-angle wrist
    /// centre enter through `u3` and `ww` below).
    r1: Vector3<f64>,
    r2: Vector3<f64>,
    /// Wrist centre in the flange frame.
    c_flange: Vector3<f64>,
    /// Flange rotation at zero angles (`M`).
    m_rot: Matrix3<f64>,
    /// `b = w2 . (c - r1)`: lateral offset of the arm plane from axis 1.
    b: f64,
    /// Zero-configuration forward direction in the arm plane (perpendicular to w1 and w2).
    forward: Vector3<f64>,
    /// Sign of the elbow cross product at zero angles (defines "elbow up").
    elbow_sign0: f64,
    limits: [[f64; 2]; NJ],
    sign: [f64; NJ],
    offset: [f64; NJ],
    /// Joint limits inside `[-pi, pi]` (one representative per angle at most).
    single_turn: [bool; NJ],
    /// Precomputed per-solve constants (see [`IkSolver::solve_theta`]).
    /// `w1 x w2`.
    w01: Vector3<f64>,
    /// Forearm `c0 - r3` and upper arm `r3 - r2`, and their squared lengths.
    u3: Vector3<f64>,
    ww: Vector3<f64>,
    u3_2: f64,
    ww_2: f64,
    /// Joint 3 equation `a cos th3 + b sin th3 = d`: `a`, `b` are fixed by the geometry.
    arm3: Harmonic,
    /// Wrist: `w4 . w5`, `1 - (w4 . w5)^2`, `w4 x w5`, `|w4 x w5|^2`, `w5 . w6`, and the unit
    /// reference `w6 x w5` of joint 6.
    c45: f64,
    den45: f64,
    x45: Vector3<f64>,
    x45_2: f64,
    c56: f64,
    x6: Vector3<f64>,
    /// Axes 4 and 6 parallel and both perpendicular to axis 5 at zero angles: the second wrist
    /// solution is then `(th4 + pi, -th5, th6 + pi)` and needs no trigonometry of its own.
    orthogonal_wrist: bool,
}

/// `a cos x + b sin x` with fixed `a`, `b` (amplitude and phase precomputed).
#[derive(Debug, Clone, Copy)]
struct Harmonic {
    rho: f64,
    psi: f64,
    /// `cos psi`, `sin psi`.
    cp: f64,
    sp: f64,
}

/// One root of a [`Harmonic`] equation: the angle with its cosine and sine.
type Root = (f64, f64, f64);

impl Harmonic {
    #[inline]
    fn new(a: f64, b: f64) -> Self {
        let rho = (a * a + b * b).sqrt(); // no overflow at robot scales (m)
        Harmonic { rho, psi: libm::atan2(b, a), cp: a / rho, sp: b / rho }
    }

    /// Roots of `a cos x + b sin x = d` (two, possibly equal), each `(x, cos x, sin x)`; `None`
    /// if `|d| > hypot(a, b)`. The angles are `psi +- acos(d / rho)`; the cosines and sines come
    /// from the angle-sum formulas, not from evaluating cos/sin of the angles.
    #[inline]
    fn roots(&self, d: f64) -> Option<[Root; 2]> {
        if self.rho < 1e-15 {
            return None;
        }
        let ratio = d / self.rho;
        // Tolerate rounding at the workspace boundary.
        if ratio.abs() > 1.0 + 1e-12 {
            return None;
        }
        let r = ratio.clamp(-1.0, 1.0);
        let delta = libm::acos(r);
        let (cd, sd) = (r, ((1.0 - r) * (1.0 + r)).sqrt());
        let (cp, sp) = (self.cp, self.sp);
        Some([(self.psi + delta, cp * cd - sp * sd, sp * cd + cp * sd), (self.psi - delta, cp * cd + sp * sd, sp * cd - cp * sd)])
    }
}

/// Paden-Kahan subproblem 1 solved up to the angle: `atan2(y, x)` is the angle, `(c, s)` its
/// cosine and sine (`(1, 0)` where the angle is undefined).
#[derive(Debug, Clone, Copy)]
struct Turn {
    y: f64,
    x: f64,
    c: f64,
    s: f64,
}

impl Turn {
    /// The rotation about unit axis `w` that takes `u` onto `v` (both projected on the plane
    /// normal to `w`).
    #[inline]
    fn new(w: &Vector3<f64>, u: &Vector3<f64>, v: &Vector3<f64>) -> Self {
        let up = u - w * w.dot(u);
        let vp = v - w * w.dot(v);
        let (y, x) = (w.dot(&up.cross(&vp)), up.dot(&vp));
        let n = (x * x + y * y).sqrt();
        if n > 0.0 { Turn { y, x, c: x / n, s: y / n } } else { Turn { y, x, c: 1.0, s: 0.0 } }
    }
    /// The angle [rad], exactly [`subproblem1`]'s value.
    #[inline]
    fn angle(&self) -> f64 {
        libm::atan2(self.y, self.x)
    }
}

/// `Rot(w, theta) v` for unit `w` from `c = cos theta`, `s = sin theta` (Rodrigues; pass `-s`
/// for the inverse rotation).
#[inline]
fn rotate_vec(w: &Vector3<f64>, c: f64, s: f64, v: &Vector3<f64>) -> Vector3<f64> {
    v * c + w.cross(v) * s + w * (w.dot(v) * (1.0 - c))
}

/// Paden-Kahan subproblem 1: the angle that rotates `u` onto `v` about unit axis `w`
/// (both projected on the plane normal to `w`). Returns 0 where `u` or `v` lies on the axis.
#[inline]
fn subproblem1(w: &Vector3<f64>, u: &Vector3<f64>, v: &Vector3<f64>) -> f64 {
    let up = u - w * w.dot(u);
    let vp = v - w * w.dot(v);
    libm::atan2(w.dot(&up.cross(&vp)), up.dot(&vp))
}

/// Closest points of two lines `p + s u`, `q + t v`: returns (midpoint, distance); `None` if parallel.
fn line_intersection(p: &Vector3<f64>, u: &Vector3<f64>, q: &Vector3<f64>, v: &Vector3<f64>) -> Option<(Vector3<f64>, f64)> {
    let n = u.cross(v);
    let nn = n.norm_squared();
    if nn < 1e-18 {
        return None;
    }
    let d = q - p;
    let s = d.cross(v).dot(&n) / nn;
    let t = d.cross(u).dot(&n) / nn;
    let a = p + u * s;
    let b = q + v * t;
    Some(((a + b) * 0.5, (a - b).norm()))
}

/// Wrap an angle into (-pi, pi].
#[inline]
pub fn wrap_angle(a: f64) -> f64 {
    // `a.rem_euclid(TAU)`, without the (software) fmod where it is the identity: for
    // |a| < 2 pi, `a % TAU == a` exactly. Same bits as `rem_euclid` for every input.
    // For TAU <= |a| < 2 TAU the remainder is `a -+ TAU`, exact by Sterbenz's lemma (the
    // wrist solutions `th + pi` land here), so the fmod is needed only beyond that.
    let r = if a.abs() < TAU {
        a
    } else if a.abs() < 2.0 * TAU {
        if a > 0.0 { a - TAU } else { -(-a - TAU) } // (the sign of a zero result as fmod gives it)
    } else {
        a % TAU
    };
    let mut x = if r < 0.0 { r + TAU } else { r };
    if x > PI {
        x -= TAU;
    }
    x
}

/// `x.round()` (half away from zero) without the libm call for |x| < 2^52 (the sign of a zero
/// result may differ, which no caller sees).
#[inline]
fn round_half_away(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = x as i64 as f64; // truncation toward zero, exact here
        let f = x - t; // exact
        if f >= 0.5 {
            t + 1.0
        } else if f <= -0.5 {
            t - 1.0
        } else {
            t
        }
    } else {
        x.round() // already integral, or not finite
    }
}

/// The representative `q + 2 pi k` inside `[lo, hi]` nearest `reference`, if any.
#[inline]
pub fn nearest_in_limits(q: f64, reference: f64, lo: f64, hi: f64) -> Option<f64> {
    let k = round_half_away((reference - q) / TAU);
    // Fast path: the representative nearest the reference, when it lies inside the limits and
    // strictly within pi of the reference, is the answer (every other one is farther).
    let c0 = q + k * TAU;
    if c0 >= lo && c0 <= hi && (c0 - reference).abs() < PI {
        return Some(c0);
    }
    let mut best: Option<f64> = None;
    for dk in [-1.0, 0.0, 1.0, -2.0, 2.0] {
        let c = q + (k + dk) * TAU;
        if c >= lo && c <= hi && best.is_none_or(|b| (c - reference).abs() < (b - reference).abs()) {
            best = Some(c);
        }
    }
    best
}

/// What [`IkSolver::visit_branches`] does with the solution tree: asked before each branch
/// whether to follow it, handed every complete solution. Indices give a solution's position in
/// the full enumeration order: shoulder root `i1`, arm root `i3`, wrist root `iw` (order
/// `4 i1 + 2 i3 + iw`), whatever order the shoulder roots are walked in.
trait BranchVisitor {
    /// The order to walk the two shoulder roots in, given their chain angles.
    fn shoulder_order(&self, _th1a: f64, _th1b: f64) -> [usize; 2] {
        [0, 1]
    }
    /// The order to walk the two arm (joint 3) roots in, given their chain angles.
    fn arm_order(&self, _th3a: f64, _th3b: f64) -> [usize; 2] {
        [0, 1]
    }
    /// Follow shoulder root `i1` (chain angle `th1`, label `back`)?
    fn shoulder(&mut self, i1: usize, back: bool, th1: f64) -> bool;
    /// Follow the arm branch with elbow label `elbow_down` (before joint 2's angle is taken)?
    fn elbow_known(&mut self, elbow_down: bool) -> bool;
    /// Follow arm root `i3` with chain angles `th2`, `th3`?
    fn arm(&mut self, i3: usize, th2: f64, th3: f64) -> bool;
    /// Whether a wrist solution with this flip label is wanted.
    fn wants_flip(&self, flip: bool) -> bool;
    /// A complete solution (chain angles), wrist root `iw`.
    fn solution(&mut self, iw: usize, th: [f64; NJ], configuration: Configuration);
}

/// Collects the solutions in enumeration order, optionally of one configuration only.
struct Collect<'a> {
    only: Option<Configuration>,
    out: &'a mut [([f64; NJ], Configuration); 8],
    n: usize,
}

impl BranchVisitor for Collect<'_> {
    #[inline(always)]
    fn shoulder(&mut self, _: usize, back: bool, _: f64) -> bool {
        self.only.is_none_or(|c| c.back == back)
    }
    #[inline(always)]
    fn elbow_known(&mut self, elbow_down: bool) -> bool {
        self.only.is_none_or(|c| c.elbow_down == elbow_down)
    }
    #[inline(always)]
    fn arm(&mut self, _: usize, _: f64, _: f64) -> bool {
        true
    }
    #[inline(always)]
    fn wants_flip(&self, flip: bool) -> bool {
        self.only.is_none_or(|c| c.flip == flip)
    }
    #[inline(always)]
    fn solution(&mut self, _: usize, th: [f64; NJ], configuration: Configuration) {
        self.out[self.n] = (th, configuration);
        self.n += 1;
    }
}

/// Branch-and-bound search of the solution nearest a reference ([`IkSolver::nearest_solution`]).
struct NearestTo<'a> {
    solver: &'a IkSolver,
    reference: &'a Joints,
    margin: f64,
    /// Controller values of the joints fixed so far on the current branch.
    q: [f64; NJ],
    /// Enumeration index of the current branch so far (`4 i1 + 2 i3`).
    key: usize,
    /// Squared distance of the joints fixed so far (a lower bound of the branch's solutions).
    bound: f64,
    back: bool,
    elbow_down: bool,
    /// Best so far: squared distance, enumeration index, solution.
    best: Option<(f64, usize, IkSolution)>,
    /// A geometric solution exists (inside the limits or not).
    any_geometric: bool,
}

impl NearestTo<'_> {
    /// Whether a branch whose partial squared distance is `bound` can still hold the answer.
    /// The full distance is a sum of more non-negative squares than `bound`: in any summation
    /// order it is at least `bound` up to a few roundings (the relative slack covers them).
    #[inline(always)]
    fn may_win(&self, bound: f64) -> bool {
        self.best.is_none_or(|(d, _, _)| bound * (1.0 - 1e-12) <= d)
    }
}

impl BranchVisitor for NearestTo<'_> {
    /// The root with the smaller joint-1 distance from the reference first (wrapped).
    #[inline(always)]
    fn shoulder_order(&self, th1a: f64, th1b: f64) -> [usize; 2] {
        let s = self.solver;
        let d = |th: f64| wrap_angle((th - s.offset[0]) * s.sign[0] - self.reference[0]).abs();
        if d(th1b) < d(th1a) { [1, 0] } else { [0, 1] }
    }
    /// The root with the smaller joint-3 distance from the reference first (wrapped).
    #[inline(always)]
    fn arm_order(&self, th3a: f64, th3b: f64) -> [usize; 2] {
        let s = self.solver;
        let d = |th: f64| wrap_angle((th - s.offset[2]) * s.sign[2] - self.reference[2]).abs();
        if d(th3b) < d(th3a) { [1, 0] } else { [0, 1] }
    }
    #[inline(always)]
    fn shoulder(&mut self, i1: usize, back: bool, th1: f64) -> bool {
        self.back = back;
        self.key = 4 * i1;
        match self.solver.joint_near_zero(0, th1, self.margin) {
            Some(q1) => {
                self.q[0] = q1;
                let d = q1 - self.reference[0];
                self.bound = d * d;
                self.may_win(self.bound)
            }
            // No solution of this root is inside the limits; walk it only while its existence
            // decides between "out of limits" and "unreachable" (no solution found yet).
            None => {
                self.bound = f64::INFINITY;
                self.best.is_none() && !self.any_geometric
            }
        }
    }
    #[inline(always)]
    fn elbow_known(&mut self, elbow_down: bool) -> bool {
        self.elbow_down = elbow_down;
        true
    }
    #[inline(always)]
    fn arm(&mut self, i3: usize, th2: f64, th3: f64) -> bool {
        self.key = (self.key & !3) | (2 * i3);
        if !self.bound.is_finite() {
            return self.best.is_none() && !self.any_geometric;
        }
        let (Some(q2), Some(q3)) =
            (self.solver.joint_near_zero(1, th2, self.margin), self.solver.joint_near_zero(2, th3, self.margin))
        else {
            return self.best.is_none() && !self.any_geometric;
        };
        self.q[1] = q2;
        self.q[2] = q3;
        let (d2, d3) = (q2 - self.reference[1], q3 - self.reference[2]);
        self.may_win(self.bound + d2 * d2 + d3 * d3)
    }
    #[inline(always)]
    fn wants_flip(&self, _: bool) -> bool {
        true
    }
    #[inline(always)]
    fn solution(&mut self, iw: usize, th: [f64; NJ], configuration: Configuration) {
        self.any_geometric = true;
        debug_assert_eq!((configuration.back, configuration.elbow_down), (self.back, self.elbow_down));
        let Some(q) = self.solver.to_controller_near_zero(&th, self.margin) else { return };
        let dist = (q - self.reference).norm_squared();
        let key = self.key + iw;
        if self.best.is_none_or(|(d, k, _)| dist < d || (dist == d && key < k)) {
            self.best = Some((dist, key, IkSolution { q, configuration }));
        }
    }
}

impl IkSolver {
    /// Build the solver, checking that the robot has the required structure.
    pub fn new(robot: &Robot) -> Result<Self, RobotError> {
        let chain = Chain::new(robot);
        // Zero chain angles: q_i = -offset_i / sign_i.
        let q0 = Joints::from_fn(|i, _| robot.joints[i].q_of_theta(0.0));
        let f = chain.frames(&q0);
        // POE axes for positive chain angles (Chain::frames folds the joint sign in: undo it).
        let w: [Vector3<f64>; NJ] = std::array::from_fn(|i| f.axis[i] * robot.joints[i].sign);
        let p: [Vector3<f64>; NJ] = std::array::from_fn(|i| f.joint[i].p);
        let err = |m: &str| Err(RobotError(format!("{}: closed-form IK needs {m}", robot.name)));
        if w[0].dot(&w[1]).abs() > 1e-9 {
            return err("axis 2 perpendicular to axis 1");
        }
        if w[1].cross(&w[2]).norm() > 1e-9 {
            return err("axis 3 parallel to axis 2");
        }
        let Some((c0, d45)) = line_intersection(&p[3], &w[3], &p[4], &w[4]) else {
            return err("axes 4 and 5 to intersect (they are parallel)");
        };
        let d6 = (c0 - p[5]).cross(&w[5]).norm();
        if d45 > 1e-9 || d6 > 1e-9 {
            return err("a spherical wrist (axes 4, 5, 6 meeting in one point)");
        }
        if w[3].cross(&w[4]).norm() < 1e-9 || w[4].cross(&w[5]).norm() < 1e-9 {
            return err("wrist axes 4/5 and 5/6 not parallel");
        }
        let r1 = p[0];
        let foot = |r: Vector3<f64>, a: Vector3<f64>| r + a * a.dot(&(c0 - r));
        let r2 = foot(p[1], w[1]);
        let r3 = foot(p[2], w[2]);
        if (c0 - r3).norm() < 1e-9 || (r3 - r2).norm() < 1e-9 {
            return err("non-zero upper-arm and forearm lengths");
        }
        let b = w[1].dot(&(c0 - r1));
        let mut forward = c0 - r1;
        forward -= w[0] * w[0].dot(&forward) + w[1] * w[1].dot(&forward);
        if forward.norm() < 1e-9 {
            forward = w[1].cross(&w[0]);
        }
        let forward = forward.normalize();
        let elbow_sign0 = w[1].dot(&(c0 - r2).cross(&(r3 - r2))).signum();
        let c_flange = f.flange.inverse().transform_point(&c0);
        let (u3, ww) = (c0 - r3, r3 - r2);
        let (w4, w5, w6) = (&w[3], &w[4], &w[5]);
        let c45 = w4.dot(w5);
        let x45 = w4.cross(w5);
        let orthogonal_wrist = c45.abs() < 1e-12 && w5.dot(w6).abs() < 1e-12 && w4.cross(w6).norm() < 1e-12;
        Ok(IkSolver {
            chain,
            w,
            r1,
            r2,
            c_flange,
            m_rot: f.flange.r,
            b,
            forward,
            elbow_sign0,
            limits: std::array::from_fn(|i| robot.joints[i].limits),
            sign: std::array::from_fn(|i| robot.joints[i].sign),
            offset: std::array::from_fn(|i| robot.joints[i].offset),
            single_turn: std::array::from_fn(|i| robot.joints[i].limits[0] >= -PI && robot.joints[i].limits[1] <= PI),
            w01: w[0].cross(&w[1]),
            u3,
            ww,
            u3_2: u3.norm_squared(),
            ww_2: ww.norm_squared(),
            arm3: Harmonic::new(ww.dot(&u3), ww.dot(&w[2].cross(&u3))),
            c45,
            den45: 1.0 - c45 * c45,
            x45,
            x45_2: x45.norm_squared(),
            c56: w5.dot(w6),
            x6: w6.cross(w5).normalize(),
            orthogonal_wrist,
        })
    }

    /// The compiled forward kinematics of the same robot.
    pub fn chain(&self) -> &Chain {
        &self.chain
    }

    /// Wrist-flip label of chain angle `th5` (controller q5 > 0).
    #[inline]
    fn flip_of(&self, th5: f64) -> bool {
        self.sign[4] * (wrap_angle(th5 - self.offset[4])) > 0.0
    }

    /// The geometric solutions in chain angles with their labels (up to 8), not checked against
    /// the limits; with `only`, just those of that configuration (a branch whose label is known
    /// is dropped before the trigonometry of the joints after it). `flange` is the target pose
    /// of the flange (`T_b_6`).
    fn solve_theta(&self, flange: &Frame, only: Option<Configuration>, out: &mut [([f64; NJ], Configuration); 8]) -> usize {
        let mut collect = Collect { only, out, n: 0 };
        self.visit_branches(flange, &mut collect);
        collect.n
    }

    /// Walks the solution tree of `flange` (shoulder, arm, wrist), asking `visitor` before each
    /// branch whether to follow it and handing it every complete solution (chain angles, labels,
    /// and its position in the full enumeration order, [`BranchVisitor`]).
    ///
    /// Rotations are applied to vectors (Rodrigues) from the cosine and sine that each
    /// subproblem yields, so no angle is turned back into a rotation through sin/cos: the only
    /// transcendental calls are the atan2/acos that give the angles themselves.
    #[inline(always)]
    fn visit_branches(&self, flange: &Frame, visitor: &mut impl BranchVisitor) {
        let w = &self.w;
        let pw = flange.transform_point(&self.c_flange);
        let u = pw - self.r1;
        let a1 = w[1].dot(&u);
        let b1 = self.w01.dot(&u);
        let Some(th1s) = Harmonic::new(a1, b1).roots(self.b) else { return };
        // Rotation target of the wrist: R_w = R03^T R_t M^T, needed only applied to w6 and to
        // the joint-6 reference x6.
        let rt_m = flange.r * self.m_rot.transpose();
        let (t6, tx) = (rt_m * w[5], rt_m * self.x6);
        let (w4, w5, w6) = (&w[3], &w[4], &w[5]);
        for i1 in visitor.shoulder_order(th1s[0].0, th1s[1].0) {
            let (th1, c1, s1) = th1s[i1];
            let pp = self.r1 + rotate_vec(&w[0], c1, -s1, &u); // wrist centre with joint 1 undone
            let back = (pp - self.r1).dot(&self.forward) < 0.0;
            if !visitor.shoulder(i1, back, th1) {
                continue;
            }
            let (v1, x1) = (rotate_vec(&w[0], c1, -s1, &t6), rotate_vec(&w[0], c1, -s1, &tx));
            // Joint 3: |R3 (c0 - r3) + (r3 - r2)| = |pp - r2|  (subproblem 3 in the arm plane)
            let delta2 = (pp - self.r2).norm_squared();
            let d = 0.5 * (delta2 - self.ww_2 - self.u3_2);
            let Some(th3s) = self.arm3.roots(d) else { continue };
            for i3 in visitor.arm_order(th3s[0].0, th3s[1].0) {
                let (th3, c3, s3) = th3s[i3];
                let x3 = rotate_vec(&w[2], c3, s3, &self.u3) + self.ww;
                let target = pp - self.r2;
                let turn2 = Turn::new(&w[1], &x3, &target);
                let elbow = rotate_vec(&w[1], turn2.c, turn2.s, &self.ww); // elbow point relative to r2
                let s = w[1].dot(&target.cross(&elbow)) * self.elbow_sign0;
                let elbow_down = (s < 0.0) != back;
                if !visitor.elbow_known(elbow_down) {
                    continue;
                }
                let th2 = turn2.angle();
                if !visitor.arm(i3, th2, th3) {
                    continue;
                }
                // R03^T = R3^T R2^T R1^T applied to R_t M^T w6 and R_t M^T x6.
                let undo23 = |a: &Vector3<f64>| rotate_vec(&w[2], c3, -s3, &rotate_vec(&w[1], turn2.c, -turn2.s, a));
                let (v, xw) = (undo23(&v1), undo23(&x1));
                // Joints 4, 5: R4 R5 w6 = R_w w6 (subproblem 2), then joint 6.
                let alpha = (w4.dot(&v) - self.c45 * self.c56) / self.den45;
                let beta = (self.c56 - self.c45 * w4.dot(&v)) / self.den45;
                let g2 = (1.0 - alpha * alpha - beta * beta - 2.0 * alpha * beta * self.c45) / self.x45_2;
                // A skewed wrist (axes not perpendicular) cannot point axis 6 everywhere: no
                // wrist solution on this arm branch (before, g2 < 0 was clamped to 0 and a pose
                // that misses the target was returned). Tolerance for rounding at the boundary.
                if g2 < -1e-12 {
                    continue;
                }
                let g = g2.max(0.0).sqrt();
                // Joint 6 from R6 x6 = R5^T R4^T R_w x6.
                let wrist = |gamma: f64| {
                    let z = w4 * alpha + w5 * beta + self.x45 * gamma;
                    let turn5 = Turn::new(w5, w6, &z);
                    (z, turn5, turn5.angle())
                };
                let rest = |z: &Vector3<f64>, turn5: &Turn| {
                    let turn4 = Turn::new(w4, z, &v);
                    let r6x = rotate_vec(w5, turn5.c, -turn5.s, &rotate_vec(w4, turn4.c, -turn4.s, &xw));
                    (turn4.angle(), subproblem1(w6, &self.x6, &r6x))
                };
                if self.orthogonal_wrist {
                    let (z, turn5, th5) = wrist(g);
                    let (flip_a, flip_b) = (self.flip_of(th5), self.flip_of(-th5));
                    let want_a = visitor.wants_flip(flip_a);
                    let want_b = visitor.wants_flip(flip_b);
                    if !(want_a || want_b) {
                        continue;
                    }
                    let (th4, th6) = rest(&z, &turn5);
                    if want_a {
                        visitor.solution(0, [th1, th2, th3, th4, th5, th6], Configuration { back, elbow_down, flip: flip_a });
                    }
                    if want_b {
                        visitor.solution(
                            1,
                            [th1, th2, th3, th4 + PI, -th5, th6 + PI],
                            Configuration { back, elbow_down, flip: flip_b },
                        );
                    }
                } else {
                    for (iw, gamma) in [g, -g].into_iter().enumerate() {
                        let (z, turn5, th5) = wrist(gamma);
                        let flip = self.flip_of(th5);
                        if !visitor.wants_flip(flip) {
                            continue;
                        }
                        let (th4, th6) = rest(&z, &turn5);
                        visitor.solution(iw, [th1, th2, th3, th4, th5, th6], Configuration { back, elbow_down, flip });
                    }
                }
            }
        }
    }

    /// Controller value of chain angle `th` of joint `i` nearest zero inside the limits shrunk by
    /// `margin` ([`Self::to_controller_near_zero`] for one joint).
    #[inline]
    fn joint_near_zero(&self, i: usize, th: f64, margin: f64) -> Option<f64> {
        let qi = wrap_angle((th - self.offset[i]) * self.sign[i]);
        let [lo, hi] = self.limits[i];
        let (lo, hi) = (lo + margin, hi - margin);
        if qi >= lo && qi <= hi && qi.abs() < PI {
            Some(qi)
        } else if self.single_turn[i] {
            // No other representative fits limits inside [-pi, pi].
            if qi >= lo && qi <= hi { Some(qi) } else { None }
        } else {
            nearest_in_limits(qi, 0.0, lo, hi)
        }
    }

    /// Controller values of chain angles, each joint moved to its representative inside
    /// `limits` shrunk by `margin` nearest `reference`; `None` if a joint cannot be placed.
    fn to_controller(&self, th: &[f64; NJ], reference: &Joints, margin: f64) -> Option<Joints> {
        let mut q = Joints::zeros();
        for i in 0..NJ {
            let qi = wrap_angle((th[i] - self.offset[i]) * self.sign[i]);
            let [lo, hi] = self.limits[i];
            q[i] = nearest_in_limits(qi, reference[i], lo + margin, hi - margin)?;
        }
        Some(q)
    }

    /// [`Self::to_controller`] with a zero reference: the wrapped value in (-pi, pi] is the
    /// representative nearest zero, so the general search runs only for a joint whose wrapped
    /// value lies outside its limits.
    #[inline]
    fn to_controller_near_zero(&self, th: &[f64; NJ], margin: f64) -> Option<Joints> {
        let mut q = [0.0; NJ];
        for i in 0..NJ {
            q[i] = self.joint_near_zero(i, th[i], margin)?;
        }
        Some(Joints::from(q))
    }

    /// All solutions for a flange target pose, inside the limits shrunk by `margin` [rad],
    /// each joint at its representative nearest zero.
    pub fn solve(&self, flange: &Frame, margin: f64, out: &mut IkSolutions) {
        let mut raw = [([0.0; NJ], Configuration::default()); 8];
        let n = self.solve_theta(flange, None, &mut raw);
        out.len = 0;
        out.outside_limits = 0;
        for (th, configuration) in &raw[..n] {
            match self.to_controller_near_zero(th, margin) {
                Some(q) => {
                    out.solutions[out.len] = IkSolution { q, configuration: *configuration };
                    out.len += 1;
                }
                None => out.outside_limits += 1,
            }
        }
    }

    /// The solution on branch `configuration` nearest `reference` (path following: pass the
    /// previous point's joints). Inside the limits shrunk by `margin` [rad].
    pub fn solve_nearest(&self, flange: &Frame, configuration: Configuration, reference: &Joints, margin: f64) -> IkNearest {
        let mut raw = [([0.0; NJ], Configuration::default()); 8];
        let n = self.solve_theta(flange, Some(configuration), &mut raw);
        let mut best: Option<(f64, Joints)> = None;
        let mut on_branch = false;
        for (th, c) in &raw[..n] {
            debug_assert_eq!(*c, configuration);
            on_branch = true;
            if let Some(q) = self.to_controller(th, reference, margin) {
                let dist = (q - reference).norm_squared();
                if best.is_none_or(|(d, _)| dist < d) {
                    best = Some((dist, q));
                }
            }
        }
        match best {
            Some((_, q)) => IkNearest::Found(IkSolution { q, configuration }),
            None if on_branch => IkNearest::OutOfLimits,
            None => IkNearest::Unreachable,
        }
    }

    /// Of all solutions inside the limits shrunk by `margin` [rad] (each joint at its
    /// representative nearest zero, as [`IkSolver::solve`]), the one nearest `reference`
    /// (Euclidean in joint space; on a tie the first of [`IkSolver::solve`]'s order): the same
    /// result as `solve` followed by the minimum over its solutions, without the trigonometry of
    /// the branches that cannot win. The shoulder branch nearer the reference is walked first;
    /// a branch is dropped once the distance of its joints known so far exceeds that of the best
    /// solution found (the distance only grows with more joints). [`IkNearest::OutOfLimits`]:
    /// geometric solutions exist, none inside the limits.
    pub fn nearest_solution(&self, flange: &Frame, reference: &Joints, margin: f64) -> IkNearest {
        let mut v = NearestTo {
            solver: self,
            reference,
            margin,
            q: [0.0; NJ],
            key: 0,
            bound: 0.0,
            back: false,
            elbow_down: false,
            best: None,
            any_geometric: false,
        };
        self.visit_branches(flange, &mut v);
        match v.best {
            Some((_, _, s)) => IkNearest::Found(s),
            None if v.any_geometric => IkNearest::OutOfLimits,
            None => IkNearest::Unreachable,
        }
    }

    /// Singularity proximity at `q` (see [`SingularityProximity`]): wrist angle between axes 4
    /// and 6, elbow angle from stretch/fold, shoulder distance of the wrist centre from the
    /// singular cylinder about axis 1.
    pub fn singularity(&self, q: &Joints) -> SingularityProximity {
        let f = self.chain.frames(q);
        let w4 = f.axis[3];
        let w6 = f.axis[5];
        let wrist = w4.dot(&w6).abs().clamp(0.0, 1.0).acos();
        // Wrist centre, elbow (axis 3 foot) and shoulder (axis 2 foot) in the world.
        let c = f.flange.transform_point(&self.c_flange);
        let foot = |r: Vector3<f64>, a: Vector3<f64>| r + a * a.dot(&(c - r));
        let s = foot(f.joint[1].p, f.axis[1]);
        let e = foot(f.joint[2].p, f.axis[2]);
        let (a, b) = (s - e, c - e);
        let phi = a.cross(&b).norm().atan2(a.dot(&b)); // 0..pi
        let elbow = phi.min(PI - phi);
        let r = c - f.joint[0].p;
        let radial = (r - f.axis[0] * f.axis[0].dot(&r)).norm();
        SingularityProximity { wrist, elbow, shoulder: radial - self.b.abs() }
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn gp225() -> (Robot, IkSolver) {
        let r = Robot::gp225();
        let s = IkSolver::new(&r).unwrap();
        (r, s)
    }

    fn deg(v: [f64; 6]) -> Joints {
        Joints::from_fn(|i, _| v[i].to_radians())
    }

    #[test]
    fn structure_accepted_and_rejected() {
        let (r, _) = gp225();
        let mut bad = r.clone();
        bad.joints[2].axis = nalgebra::Unit::new_normalize(Vector3::new(0.0, 1.0, 1.0));
        assert!(IkSolver::new(&bad).is_err());
    }

    #[test]
    fn eight_solutions_reproduce_the_pose() {
        let (_, s) = gp225();
        let q = deg([20.0, 10.0, -20.0, 40.0, -50.0, 30.0]);
        let target = s.chain().flange_pose(&q);
        let mut out = IkSolutions::default();
        s.solve(&target, 0.0, &mut out);
        let mut raw = [([0.0; NJ], Configuration::default()); 8];
        assert_eq!(s.solve_theta(&target, None, &mut raw), 8);
        assert!(!out.is_empty());
        let mut found_original = false;
        let mut labels = std::collections::HashSet::new();
        for sol in out.as_slice() {
            let t = s.chain().flange_pose(&sol.q);
            assert!((t.p - target.p).norm() < 1e-9, "{:?}", sol);
            assert!((t.r - target.r).norm() < 1e-9);
            labels.insert(sol.configuration);
            if (sol.q - q).norm() < 1e-9 {
                found_original = true;
            }
        }
        assert!(found_original);
        assert_eq!(labels.len(), out.len(), "each solution has its own configuration");
    }

    #[test]
    fn nearest_follows_the_branch() {
        let (_, s) = gp225();
        let q = deg([5.0, 25.0, -5.0, 170.0, -60.0, 350.0]);
        let target = s.chain().flange_pose(&q);
        let mut out = IkSolutions::default();
        s.solve(&target, 0.0, &mut out);
        // the configuration of q itself
        let cfg = out
            .as_slice()
            .iter()
            .map(|x| {
                (x.configuration, {
                    let mut d = 0.0;
                    for i in 0..6 {
                        let e = wrap_angle(x.q[i] - q[i]);
                        d += e * e;
                    }
                    d
                })
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap()
            .0;
        match s.solve_nearest(&target, cfg, &q, 0.0) {
            IkNearest::Found(sol) => assert!((sol.q - q).norm() < 1e-9, "{:?} vs {:?}", sol.q, q),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn unreachable_and_out_of_limits() {
        let (_, s) = gp225();
        let far = Frame { r: Matrix3::identity(), p: Vector3::new(5.0, 0.0, 1.0) };
        let mut out = IkSolutions::default();
        s.solve(&far, 0.0, &mut out);
        assert!(out.is_empty() && out.outside_limits == 0);
        assert_eq!(s.solve_nearest(&far, Configuration::default(), &Joints::zeros(), 0.0), IkNearest::Unreachable);
        // The back configurations of this pose exist geometrically but need L = -94 deg or
        // U = 124 deg, beyond the limits (-60 and 90 deg).
        let q = deg([20.0, 10.0, -20.0, 40.0, -50.0, 30.0]);
        let target = s.chain().flange_pose(&q);
        for elbow_down in [false, true] {
            let cfg = Configuration { back: true, elbow_down, flip: false };
            assert_eq!(s.solve_nearest(&target, cfg, &q, 0.0), IkNearest::OutOfLimits);
        }
        s.solve(&target, 0.0, &mut out);
        // front elbow-down needs L = 112 deg > 76: only the two front elbow-up solutions remain
        assert_eq!((out.len(), out.outside_limits), (2, 6));
        // the oracle pose has no back solutions at all (wrist centre out of reach behind)
        let target = s.chain().flange_pose(&deg([0.0, 30.0, 0.0, 0.0, -60.0, 0.0]));
        let cfg = Configuration { back: true, elbow_down: false, flip: false };
        assert_eq!(s.solve_nearest(&target, cfg, &q, 0.0), IkNearest::Unreachable);
    }

    #[test]
    fn singularity_measures() {
        let (_, s) = gp225();
        let sing = s.singularity(&deg([0.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert!(sing.wrist < 1e-9, "q5 = 0 aligns axes 4 and 6");
        let sing = s.singularity(&deg([0.0, 0.0, 0.0, 0.0, -30.0, 0.0]));
        assert!((sing.wrist - 30f64.to_radians()).abs() < 1e-9);
        assert!((sing.shoulder - 1.55).abs() < 1e-9);
        // elbow: angle at the elbow between shoulder and wrist centre: atan2 of the forearm
        // offsets, 90 deg - atan(0.3/1.225) at zero pose
        let expected = std::f64::consts::FRAC_PI_2 - (0.3f64).atan2(1.225);
        assert!((sing.elbow - expected).abs() < 1e-9, "{} vs {}", sing.elbow, expected);
    }

    #[test]
    fn fast_wrap_and_round_match_std() {
        let mut seed = 99u64;
        let mut values = vec![0.0, -0.0, PI, -PI, TAU, -TAU, 0.5, -0.5, 1.5, -2.5, 3.0 * PI, -3.0 * PI, 1e300, -1e300];
        values.extend([
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            TAU - 1e-16,
            -TAU + 1e-16,
            4.5e15 + 0.5,
            -4.5e15 - 0.5,
            2.0 * TAU,
            -2.0 * TAU,
            2.0 * TAU - 1e-15,
            -2.0 * TAU + 1e-15,
            TAU + 1e-16,
        ]);
        for _ in 0..100_000 {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let u = (seed >> 11) as f64 / (1u64 << 53) as f64;
            values.push((u - 0.5) * 40.0);
            values.push(((u - 0.5) * 40.0).round() + 0.5);
        }
        for a in values {
            let mut x = a.rem_euclid(TAU);
            if x > PI {
                x -= TAU;
            }
            assert_eq!(wrap_angle(a).to_bits(), x.to_bits(), "wrap {a}");
            let (r, e) = (round_half_away(a), a.round());
            assert!(r == e || (r.is_nan() && e.is_nan()), "round {a}: {r} vs {e}");
        }
    }

    #[test]
    fn wrap_and_limits() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert_eq!(nearest_in_limits(0.1, 6.0, -7.0, 7.0), Some(0.1 + TAU));
        assert_eq!(nearest_in_limits(0.1, 6.0, -TAU, TAU), Some(0.1));
        assert_eq!(nearest_in_limits(3.0, 0.0, -1.0, 1.0), None);
    }

    /// The GP225 with a skewed spherical wrist (axes 4/5 at 60 deg, 5/6 at 70 deg): exercises
    /// the general wrist path (no flip shortcut).
    fn skewed_wrist() -> (Robot, IkSolver) {
        use crate::robot::{DhRow, JointData};
        use std::f64::consts::FRAC_PI_2;
        let base = Robot::gp225();
        let row = |a, alpha, d, sign, offset| DhRow { a, alpha, d, sign, offset };
        let rows = [
            row(0.325, -FRAC_PI_2, 0.650, 1.0, 0.0),
            row(1.150, 0.0, 0.0, 1.0, -FRAC_PI_2),
            row(0.300, -FRAC_PI_2, 0.0, -1.0, 0.0),
            row(0.0, 60f64.to_radians(), 1.225, -1.0, 0.0),
            row(0.0, -70f64.to_radians(), 0.0, -1.0, 0.0),
            row(0.0, 0.0, 0.250, -1.0, 0.0),
        ];
        let data: [JointData; NJ] = std::array::from_fn(|i| {
            let j = &base.joints[i];
            JointData {
                name: j.name.clone(),
                limits: j.limits,
                max_speed: j.max_speed,
                stiffness: j.stiffness,
                damping: j.damping,
            }
        });
        let r = Robot::from_dh("skewed wrist", &rows, &data).unwrap();
        let s = IkSolver::new(&r).unwrap();
        (r, s)
    }

    #[test]
    fn wrist_shortcut_only_for_orthogonal_wrists() {
        assert!(gp225().1.orthogonal_wrist);
        assert!(!skewed_wrist().1.orthogonal_wrist);
    }

    /// `solve_nearest` (which prunes branches early) equals filtering the full solution set by
    /// configuration and taking the in-limit solution nearest the reference; and every
    /// solution reproduces the pose.
    /// The branch-and-bound search returns exactly what the full solve and a minimum over its
    /// solutions give (same bits, first on ties), for references near and far from the
    /// solutions, with margins that push solutions out of the limits, and for targets out of
    /// reach.
    #[test]
    fn nearest_solution_equals_the_minimum_over_all_solutions() {
        for (robot, s) in [gp225(), skewed_wrist()] {
            let mut seed = 977u64;
            let mut rnd = || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            let (mut found, mut limits, mut unreachable) = (0, 0, 0);
            let mut all = IkSolutions::default();
            for k in 0..3000 {
                let q = Joints::from_fn(|i, _| {
                    let [lo, hi] = robot.joints[i].limits;
                    lo + (hi - lo) * rnd()
                });
                let mut target = s.chain().flange_pose(&q);
                if k % 10 == 0 {
                    target.p *= 3.0; // out of reach
                }
                let margin = [0.0, 0.05, 0.6][k % 3];
                let reference =
                    if k % 2 == 0 { deg([0.0, 30.0, 0.0, 0.0, -60.0, 0.0]) } else { Joints::from_fn(|_, _| (rnd() - 0.5) * 7.0) };
                s.solve(&target, margin, &mut all);
                let best = all
                    .as_slice()
                    .iter()
                    .min_by(|a, b| (a.q - reference).norm_squared().total_cmp(&(b.q - reference).norm_squared()));
                let expected = match best {
                    Some(b) => IkNearest::Found(*b),
                    None if all.outside_limits > 0 => IkNearest::OutOfLimits,
                    None => IkNearest::Unreachable,
                };
                let got = s.nearest_solution(&target, &reference, margin);
                assert_eq!(got, expected, "{}: pose {k}", robot.name);
                match got {
                    IkNearest::Found(_) => found += 1,
                    IkNearest::OutOfLimits => limits += 1,
                    IkNearest::Unreachable => unreachable += 1,
                }
            }
            assert!(found > 1000 && limits > 50 && unreachable > 100, "{}: {found} {limits} {unreachable}", robot.name);
        }
    }

    #[test]
    fn nearest_equals_filtered_full_solve() {
        for (robot, s) in [gp225(), skewed_wrist()] {
            let mut seed = 4242u64;
            let mut rnd = || {
                seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                (seed >> 11) as f64 / (1u64 << 53) as f64
            };
            let mut found = 0;
            for _ in 0..2000 {
                let q = Joints::from_fn(|i, _| {
                    let [lo, hi] = robot.joints[i].limits;
                    lo + (hi - lo) * rnd()
                });
                let target = s.chain().flange_pose(&q);
                let mut raw = [([0.0; NJ], Configuration::default()); 8];
                let n = s.solve_theta(&target, None, &mut raw);
                assert!(n >= 2 && n % 2 == 0, "{}: {n} geometric solutions", robot.name);
                for (th, _) in &raw[..n] {
                    let qs = Joints::from_fn(|i, _| (th[i] - robot.joints[i].offset) * robot.joints[i].sign);
                    let t = s.chain().flange_pose(&qs);
                    assert!((t.p - target.p).norm() < 1e-9 && (t.r - target.r).norm() < 1e-9, "{}", robot.name);
                }
                for b in 0..8 {
                    let cfg = Configuration { back: b & 1 != 0, elbow_down: b & 2 != 0, flip: b & 4 != 0 };
                    let reference = Joints::from_fn(|_, _| (rnd() - 0.5) * 6.0);
                    let mut best: Option<(f64, Joints)> = None;
                    let mut on_branch = false;
                    for (th, c) in raw[..n].iter().filter(|(_, c)| *c == cfg) {
                        assert_eq!(*c, cfg);
                        on_branch = true;
                        if let Some(qc) = s.to_controller(th, &reference, 0.0) {
                            let d = (qc - reference).norm_squared();
                            if best.is_none_or(|(bd, _)| d < bd) {
                                best = Some((d, qc));
                            }
                        }
                    }
                    let expected = match best {
                        Some((_, qc)) => IkNearest::Found(IkSolution { q: qc, configuration: cfg }),
                        None if on_branch => IkNearest::OutOfLimits,
                        None => IkNearest::Unreachable,
                    };
                    let got = s.solve_nearest(&target, cfg, &reference, 0.0);
                    match (got, expected) {
                        (IkNearest::Found(a), IkNearest::Found(e)) => {
                            assert!((a.q - e.q).amax() < 1e-12, "{}: {a:?} vs {e:?}", robot.name);
                            found += 1;
                        }
                        (a, e) => assert_eq!(a, e, "{}", robot.name),
                    }
                }
            }
            assert!(found > 2000, "{}: {found}", robot.name);
        }
    }

    proptest! {
        #[test]
        fn fk_of_ik_is_identity(a in -170.0..170.0f64, b in -55.0..70.0f64, c in -80.0..85.0f64,
                                d in -350.0..350.0f64, e in -120.0..120.0f64, f in -350.0..350.0f64) {
            let (_, s) = gp225();
            let q = deg([a, b, c, d, e, f]);
            let target = s.chain().flange_pose(&q);
            let mut out = IkSolutions::default();
            s.solve(&target, 0.0, &mut out);
            prop_assert!(!out.is_empty());
            for sol in out.as_slice() {
                let t = s.chain().flange_pose(&sol.q);
                prop_assert!((t.p - target.p).norm() < 1e-8);
                prop_assert!((t.r - target.r).norm() < 1e-8);
            }
        }
    }
}
