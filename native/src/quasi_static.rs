//! Quasi-static tool deviation along a toolpath: the pipeline of named stages
//! `toolpath -> poses (IK along the path) -> forces -> deflections -> metrics`.
//!
//! 1. [`poses_along_path`] (sequential, it follows one IK branch): for every CL point the tool
//!    frame in the robot base (Eq. 1, 4), the IK solution on the chosen branch nearest the
//!    previous point (Eq. 5), its status and singularity proximity.
//! 2. [`deviations`] (parallel over points, allocation-free per point): the Jacobian, the milling
//!    force history over one tooth period rotated from the cutting frame to the base, the joint
//!    deflection `dtheta = K^-1 J^T F` (Eq. 10-11) and the exact deformed pose `FK(q + dtheta)` at
//!    every sample; mean and peak deviation per axis in base and part frames, and the surface
//!    location error.
//! 3. [`summarize`]: the max/mean table.
//!
//! The per-period peak of a quasi-static model is an upper bound of the real peak: the arm's
//! modes are far below the tooth-passing frequency, so it follows the mean force
//! (`docs/model.md` section 4). Units: m, N, rad, s.

use crate::cell::Cell;
use crate::deviation::{
    AxisSummary, Configuration, DeviationSummary, PeriodStats, PointDeviation, PointStatus, SingularityProximity, ToleranceMetric,
};
use crate::inverse_kinematics::{IkNearest, IkSolver};
use crate::joint_compliance::{compliance_map, joint_deflection};
use crate::milling_forces::ForceHistory;
use crate::robot::{Frame, Joints, Robot, RobotError};
use crate::toolpath::{ClPoint, MotionKind};
use nalgebra::{Matrix3, Matrix6, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Thresholds below which a pose counts as near a singularity.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SingularityThresholds {
    /// Wrist: angle between axes 4 and 6 [rad] (default 10 deg).
    pub wrist: f64,
    /// Elbow: distance from stretch/fold [rad] (default 5 deg).
    pub elbow: f64,
    /// Shoulder: distance of the wrist centre from the axis-1 singular cylinder [m] (default 0.1).
    pub shoulder: f64,
}

impl Default for SingularityThresholds {
    fn default() -> Self {
        SingularityThresholds { wrist: 10f64.to_radians(), elbow: 5f64.to_radians(), shoulder: 0.1 }
    }
}

impl SingularityThresholds {
    /// Whether `s` is within any threshold.
    pub fn is_near(&self, s: &SingularityProximity) -> bool {
        s.wrist < self.wrist || s.elbow < self.elbow || s.shoulder < self.shoulder
    }
}

/// How the IK branch is chosen and checked along a path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PathSettings {
    /// Safety margin inside every joint limit [rad].
    pub limit_margin: f64,
    /// Branch to stay on; `None` = the solution of the first reachable point nearest `home`.
    pub configuration: Option<Configuration>,
    /// Reference posture for the first point [rad].
    pub home: Joints,
    /// Singularity thresholds.
    pub singularity: SingularityThresholds,
}

impl Default for PathSettings {
    fn default() -> Self {
        PathSettings {
            limit_margin: 0.0,
            configuration: None,
            home: Joints::zeros(),
            singularity: SingularityThresholds::default(),
        }
    }
}

/// The cutting model of one operation: its force history and how feed maps to feed per tooth.
#[derive(Debug, Clone, PartialEq)]
pub struct OperationForces {
    /// Force history over one tooth period in the cutting frame (x feed, y = z x x, z tool axis).
    pub history: ForceHistory,
    /// Spindle speed [rev/min].
    pub spindle_rpm: f64,
    /// Number of teeth of the tool.
    pub teeth: usize,
}

impl OperationForces {
    /// Feed per tooth [m] at feed rate `feed` [m/s].
    #[inline]
    pub fn feed_per_tooth(&self, feed: f64) -> f64 {
        feed * 60.0 / (self.spindle_rpm * self.teeth as f64)
    }
}

/// The immutable part of a deviation analysis: robot, IK, cell frames.
#[derive(Debug, Clone)]
pub struct DeviationModel {
    ik: IkSolver,
    stiffness: Joints,
    cell: Cell,
    tcp: Frame,
    tcp_inverse: Frame,
    part: Frame,
    limits: [[f64; 2]; 6],
}

/// Pose of one toolpath point after IK (stage 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathPose {
    /// Status of the point.
    pub status: PointStatus,
    /// Joint values [rad] (NaN when unreachable or out of limits).
    pub q: Joints,
    /// Branch.
    pub configuration: Configuration,
    /// Singularity proximity.
    pub singularity: SingularityProximity,
    /// Nominal tool frame in the robot base.
    pub tool: Frame,
}

impl DeviationModel {
    /// Build for a robot in a cell.
    pub fn new(robot: &Robot, cell: &Cell) -> Result<Self, RobotError> {
        let ik = IkSolver::new(robot)?;
        let tcp = cell.tcp_frame();
        Ok(DeviationModel {
            ik,
            stiffness: robot.stiffness(),
            cell: *cell,
            tcp,
            tcp_inverse: tcp.inverse(),
            part: cell.part_in_base(),
            limits: std::array::from_fn(|i| robot.joints[i].limits),
        })
    }
    /// The IK solver (and through it the forward kinematics).
    pub fn ik(&self) -> &IkSolver {
        &self.ik
    }
    /// Workpiece frame in the robot base (Eq. 1).
    pub fn part_frame(&self) -> &Frame {
        &self.part
    }
    /// TCP frame on the flange.
    pub fn tcp(&self) -> &Frame {
        &self.tcp
    }
    /// The cell.
    pub fn cell(&self) -> &Cell {
        &self.cell
    }
}

/// Stage 1: IK along the path on one branch. Sequential by nature (each point starts from the
/// previous one); about 1 us per point.
pub fn poses_along_path(model: &DeviationModel, points: &[ClPoint], settings: &PathSettings) -> Vec<PathPose> {
    let nan = Joints::repeat(f64::NAN);
    let mut branch = settings.configuration;
    let mut previous = settings.home;
    points
        .iter()
        .map(|p| {
            let tool_x = p.tool_x.map(|x| x.into_inner());
            let tool = model.cell.tool_frame_at(&model.part, &p.position, &p.tool_axis.into_inner(), tool_x.as_ref());
            let flange = tool.compose(&model.tcp_inverse);
            let found = match branch {
                Some(cfg) => model.ik.solve_nearest(&flange, cfg, &previous, settings.limit_margin),
                None => {
                    let found = model.ik.nearest_solution(&flange, &settings.home, settings.limit_margin);
                    if let IkNearest::Found(s) = found {
                        branch = Some(s.configuration);
                    }
                    found
                }
            };
            match found {
                IkNearest::Found(s) => {
                    previous = s.q;
                    let singularity = model.ik.singularity(&s.q);
                    let status =
                        if settings.singularity.is_near(&singularity) { PointStatus::NearSingularity } else { PointStatus::Ok };
                    PathPose { status, q: s.q, configuration: s.configuration, singularity, tool }
                }
                IkNearest::OutOfLimits => PathPose {
                    status: PointStatus::OutOfLimits,
                    q: nan,
                    configuration: branch.unwrap_or_default(),
                    singularity: SingularityProximity::default(),
                    tool,
                },
                IkNearest::Unreachable => PathPose {
                    status: PointStatus::Unreachable,
                    q: nan,
                    configuration: branch.unwrap_or_default(),
                    singularity: SingularityProximity::default(),
                    tool,
                },
            }
        })
        .collect()
}

/// Running mean / signed peak per axis.
#[derive(Debug, Clone, Copy)]
struct Accumulator {
    sum: Vector3<f64>,
    peak: Vector3<f64>,
    n: usize,
}

impl Accumulator {
    fn new() -> Self {
        Accumulator { sum: Vector3::zeros(), peak: Vector3::zeros(), n: 0 }
    }
    #[inline]
    fn add(&mut self, v: &Vector3<f64>) {
        self.sum += v;
        for i in 0..3 {
            if v[i].abs() > self.peak[i].abs() {
                self.peak[i] = v[i];
            }
        }
        self.n += 1;
    }
    fn stats(&self) -> PeriodStats {
        let n = self.n.max(1) as f64;
        PeriodStats { mean: self.sum / n, peak: self.peak }
    }
}

/// Deviation statistics of one pose under a sequence of tool forces (the stage-2 kernel).
struct Deflected {
    force: PeriodStats,
    base: PeriodStats,
    part: PeriodStats,
    peak_norm: f64,
    /// Joint deflection per unit tool force at the pose (Eq. 10-11), for further forces.
    map: Matrix6<f64>,
}

impl DeviationModel {
    /// Deflect the tool at `q` under `n` forces `force(k)` [N, base frame] (no allocation).
    fn deflect(&self, q: &Joints, n: usize, force: impl Fn(usize) -> Vector3<f64>) -> Deflected {
        let mut jac = Matrix6::zeros();
        let nominal = self.ik.chain().tool_jacobian(q, &self.tcp, &mut jac);
        let map = compliance_map(&jac, &self.stiffness);
        let (mut f_acc, mut b_acc, mut p_acc) = (Accumulator::new(), Accumulator::new(), Accumulator::new());
        let mut peak_norm: f64 = 0.0;
        let rt = self.part.r.transpose();
        for k in 0..n {
            let f = force(k);
            let dq = joint_deflection(&map, &f);
            let deformed = self.ik.chain().tool_pose(&(q + dq), &self.tcp);
            let d = deformed.p - nominal.p;
            f_acc.add(&f);
            b_acc.add(&d);
            p_acc.add(&(rt * d));
            peak_norm = peak_norm.max(d.norm());
        }
        Deflected { force: f_acc.stats(), base: b_acc.stats(), part: p_acc.stats(), peak_norm, map }
    }
}

impl DeviationModel {
    /// Cutting frame of a point in the robot base: columns x = feed, y = z x x, z = tool axis;
    /// `None` where the point does not cut (rapid, plunge, no cutting model).
    pub fn cutting_frame(&self, p: &ClPoint, ops: &[Option<OperationForces>]) -> Option<Matrix3<f64>> {
        match ops.get(p.operation) {
            Some(Some(_)) if p.kind == MotionKind::Feed && p.feed_direction.norm_squared() > 0.5 => {
                let x = self.part.r * p.feed_direction;
                let z = self.part.r * p.tool_axis.into_inner();
                Some(Matrix3::from_columns(&[x, z.cross(&x), z]))
            }
            _ => None,
        }
    }

    /// Translational compliance `J_v K^-1 J_v^T` [m/N] at `q` (Eq. 10-11, linear).
    pub fn translational_compliance(&self, q: &Joints) -> Matrix3<f64> {
        let mut jac = Matrix6::zeros();
        self.ik.chain().tool_jacobian(q, &self.tcp, &mut jac);
        (jac * compliance_map(&jac, &self.stiffness)).fixed_view::<3, 3>(0, 0).into_owned()
    }

    /// Joint stiffnesses [N m/rad].
    pub fn joint_stiffness(&self) -> &Joints {
        &self.stiffness
    }
}

/// Stage 2: deviations at every point (parallel). `operations[p.operation]` gives each point's
/// cutting model (`None` = no cutting in that operation). `progress(done, total)` is called
/// from worker threads after each chunk.
pub fn deviations(
    model: &DeviationModel,
    points: &[ClPoint],
    poses: &[PathPose],
    operations: &[Option<OperationForces>],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<PointDeviation> {
    const CHUNK: usize = 512;
    let total = points.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut out: Vec<PointDeviation> =
        points.iter().zip(poses).enumerate().map(|(i, (p, s))| blank(i, p, s, &model.part)).collect();
    out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, chunk)| {
        for (j, d) in chunk.iter_mut().enumerate() {
            let i = c * CHUNK + j;
            point_deviation(model, &points[i], &poses[i], operations, d);
        }
        let n = done.fetch_add(chunk.len(), std::sync::atomic::Ordering::Relaxed) + chunk.len();
        progress(n, total);
    });
    out
}

fn blank(index: usize, p: &ClPoint, s: &PathPose, part: &Frame) -> PointDeviation {
    PointDeviation {
        index,
        operation: p.operation,
        motion: p.motion,
        line: p.line,
        cutting: false,
        position_part: p.position,
        position_base: part.transform_point(&p.position),
        status: s.status,
        q: s.q,
        configuration: s.configuration,
        singularity: s.singularity,
        force_base: PeriodStats::default(),
        deviation_base: PeriodStats::default(),
        deviation_part: PeriodStats::default(),
        peak_norm: 0.0,
        surface_location_error: 0.0,
        wall_normal_mean: 0.0,
    }
}

fn point_deviation(
    model: &DeviationModel,
    p: &ClPoint,
    pose: &PathPose,
    ops: &[Option<OperationForces>],
    out: &mut PointDeviation,
) {
    if !pose.status.has_deviation() {
        let nan = PeriodStats { mean: Vector3::repeat(f64::NAN), peak: Vector3::repeat(f64::NAN) };
        out.deviation_base = nan;
        out.deviation_part = nan;
        out.peak_norm = f64::NAN;
        out.surface_location_error = f64::NAN;
        out.wall_normal_mean = f64::NAN;
        out.cutting = p.kind == MotionKind::Feed && ops.get(p.operation).is_some_and(|o| o.is_some());
        // The cutting force depends on the part and cell frames, not on the arm: the point has
        // a force even where the robot cannot take the pose.
        out.force_base = match (model.cutting_frame(p, ops), ops.get(p.operation)) {
            (Some(rc), Some(Some(op))) => {
                let (fz, h) = (op.feed_per_tooth(p.feed), &op.history);
                let mut acc = Accumulator::new();
                for k in 0..h.len() {
                    acc.add(&(rc * h.force_at_feed(k, fz)));
                }
                acc.stats()
            }
            _ => PeriodStats::default(),
        };
        return;
    }
    let (Some(rc), Some(Some(op))) = (model.cutting_frame(p, ops), ops.get(p.operation)) else {
        return; // not cutting: zero force, zero deviation
    };
    let y = rc.column(1).into_owned();
    let fz = op.feed_per_tooth(p.feed);
    let h = &op.history;
    let d = model.deflect(&pose.q, h.len(), |k| rc * h.force_at_feed(k, fz));
    out.cutting = true;
    out.force_base = d.force;
    out.deviation_base = d.base;
    out.deviation_part = d.part;
    out.peak_norm = d.peak_norm;
    // Surface location error: wall-normal displacement of the edge point at height z above the
    // tip when it generates the wall (tool frame z points from the flange to the tip), under the
    // instantaneous force at the event angle (not the average over the sample containing it).
    let mut sle: f64 = 0.0;
    for g in &h.surface_generation {
        let local = Vector3::new(0.0, 0.0, -g.z);
        let dq = joint_deflection(&d.map, &(rc * g.force_at_feed(fz)));
        let deformed = model.ik.chain().tool_pose(&(pose.q + dq), &model.tcp);
        let disp = deformed.transform_point(&local) - pose.tool.transform_point(&local);
        let e = disp.dot(&(y * g.wall_normal_y));
        if e.abs() > sle.abs() {
            sle = e;
        }
    }
    out.surface_location_error = sle;
    out.wall_normal_mean = h.surface_generation.first().map_or(0.0, |g| d.base.mean.dot(&(y * g.wall_normal_y)));
}

/// Deviations for a joint-space series with given forces (the Excel interchange of the
/// published workflow: time, six joint angles, three forces in the robot base). Each row is one
/// quasi-static point under its force. Rows outside the joint limits (shrunk by `margin` [rad])
/// are reported as such and get no deviation; `line` holds the 1-based row index.
pub fn deviations_for_joint_series(
    model: &DeviationModel,
    q: &[Joints],
    force: &[Vector3<f64>],
    thresholds: &SingularityThresholds,
    margin: f64,
) -> Vec<PointDeviation> {
    q.par_iter()
        .zip(force.par_iter())
        .enumerate()
        .map(|(i, (q, f))| {
            let tool = model.ik.chain().tool_pose(q, &model.tcp);
            let position_part = model.part.inverse().transform_point(&tool.p);
            let singularity = model.ik.singularity(q);
            let limits_ok = (0..6).all(|j| q[j] >= model.limits[j][0] + margin && q[j] <= model.limits[j][1] - margin);
            let status = if !limits_ok {
                PointStatus::OutOfLimits
            } else if thresholds.is_near(&singularity) {
                PointStatus::NearSingularity
            } else {
                PointStatus::Ok
            };
            let nan = PeriodStats { mean: Vector3::repeat(f64::NAN), peak: Vector3::repeat(f64::NAN) };
            let d = if limits_ok {
                model.deflect(q, 1, |_| *f)
            } else {
                Deflected {
                    force: PeriodStats { mean: *f, peak: *f },
                    base: nan,
                    part: nan,
                    peak_norm: f64::NAN,
                    map: Matrix6::zeros(),
                }
            };
            PointDeviation {
                index: i,
                operation: 0,
                motion: i,
                line: i + 1,
                cutting: f.norm_squared() > 0.0,
                position_part,
                position_base: tool.p,
                status,
                q: *q,
                configuration: Configuration::default(),
                singularity,
                force_base: d.force,
                deviation_base: d.base,
                deviation_part: d.part,
                peak_norm: d.peak_norm,
                surface_location_error: f64::NAN,
                wall_normal_mean: f64::NAN,
            }
        })
        .collect()
}

/// Stage 3: the max/mean table over the computed cutting points. A point counts as above
/// `tolerance` [m] when its deviation magnitude by `metric` exceeds it (default: the period
/// mean, since the arm follows the mean force; see the module doc).
pub fn summarize(points: &[PointDeviation], tolerance: f64, metric: ToleranceMetric) -> DeviationSummary {
    let mut s = DeviationSummary { points: points.len(), ..Default::default() };
    let (mut base, mut part) = (AxisSummary::default(), AxisSummary::default());
    let (mut n, mut sle_n) = (0usize, 0usize);
    for p in points {
        match p.status {
            PointStatus::Ok => s.ok += 1,
            PointStatus::NearSingularity => s.near_singularity += 1,
            PointStatus::OutOfLimits => s.out_of_limits += 1,
            PointStatus::Unreachable => s.unreachable += 1,
        }
        if !p.cutting {
            continue;
        }
        s.cutting_points += 1;
        match p.status {
            PointStatus::Unreachable => s.cutting_unreachable += 1,
            PointStatus::OutOfLimits => s.cutting_out_of_limits += 1,
            PointStatus::Ok | PointStatus::NearSingularity => {}
        }
        if !p.status.has_deviation() {
            continue;
        }
        n += 1;
        for (acc, st) in [(&mut base, &p.deviation_base), (&mut part, &p.deviation_part)] {
            for i in 0..3 {
                acc.max_abs[i] = acc.max_abs[i].max(st.peak[i].abs());
                acc.max_mean_abs[i] = acc.max_mean_abs[i].max(st.mean[i].abs());
                acc.mean_abs[i] += st.mean[i].abs();
            }
            let m = st.mean.norm();
            acc.max_norm = acc.max_norm.max(m);
            acc.max_peak_norm = acc.max_peak_norm.max(p.peak_norm);
            acc.mean_norm += m;
        }
        if p.magnitude(metric) > tolerance {
            s.above_tolerance += 1;
        }
        if p.surface_location_error.is_finite() {
            s.sle_max_abs = s.sle_max_abs.max(p.surface_location_error.abs());
            s.sle_mean_abs += p.surface_location_error.abs();
            sle_n += 1;
        }
    }
    for acc in [&mut base, &mut part] {
        if n > 0 {
            acc.mean_abs /= n as f64;
            acc.mean_norm /= n as f64;
        } else {
            // Nothing to take a statistic over: not available, never a reassuring 0.
            *acc = AxisSummary {
                max_abs: Vector3::repeat(f64::NAN),
                mean_abs: Vector3::repeat(f64::NAN),
                max_norm: f64::NAN,
                mean_norm: f64::NAN,
                max_mean_abs: Vector3::repeat(f64::NAN),
                max_peak_norm: f64::NAN,
            };
        }
    }
    if sle_n > 0 {
        s.sle_mean_abs /= sle_n as f64;
    } else if n == 0 {
        s.sle_max_abs = f64::NAN;
        s.sle_mean_abs = f64::NAN;
    }
    s.evaluated = n;
    s.base = base;
    s.part = part;
    s
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::cell::{Placement, RotaryTable, tcp_along_flange_z};
    use crate::joint_compliance::{EQ15_FORCE, static_stiffness};
    use crate::milling_forces::SurfaceGeneration;
    use crate::toolpath::ClPoint;
    use nalgebra::Isometry3;

    fn oracle_q() -> Joints {
        Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians())
    }

    /// A cell whose part origin is the `docs/data.md` oracle tool tip, with the tool frame's x axis
    /// equal to the flange x axis of the oracle pose.
    fn oracle_cell() -> (Robot, Cell) {
        let robot = Robot::gp225();
        let tcp = tcp_along_flange_z(0.3);
        let chain = crate::kinematics::Chain::new(&robot);
        let t = chain.tool_pose(&oracle_q(), &Frame::from(&tcp));
        let spin = t.r.column(0).y.atan2(t.r.column(0).x); // x axis angle about -z from base x
        let cell = Cell {
            table: RotaryTable { pose: Isometry3::translation(t.p.x, t.p.y, t.p.z), tilt: 0.0, rotation: 0.0 },
            placement: Placement::default(),
            tcp,
            tool_spin: -spin,
        };
        (robot, cell)
    }

    fn point(x: f64, y: f64, dir: Vector3<f64>) -> ClPoint {
        ClPoint {
            position: Vector3::new(x, y, 0.0),
            tool_axis: Vector3::z_axis(),
            tool_x: None,
            feed_direction: dir,
            feed: 0.03,
            kind: MotionKind::Feed,
            motion: 0,
            line: 1,
            operation: 0,
            arc_length: 0.0,
        }
    }

    fn constant_history(forces: &[Vector3<f64>], generation: Vec<SurfaceGeneration>) -> OperationForces {
        OperationForces {
            history: ForceHistory {
                period_angle: std::f64::consts::TAU,
                edge: forces.to_vec(),
                per_feed: vec![Vector3::zeros(); forces.len()],
                feed_per_tooth: 0.0,
                surface_generation: generation,
                slice_heights: vec![],
                chip_thickness_ratio: 1.0,
                mean_torque: [0.0; 2],
            },
            spindle_rpm: 10000.0,
            teeth: 2,
        }
    }

    #[test]
    fn oracle_pose_is_found_and_deflects_as_eq15() {
        let (robot, cell) = oracle_cell();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let pts = [point(0.0, 0.0, Vector3::x())];
        let settings = PathSettings { home: oracle_q(), ..Default::default() };
        let poses = poses_along_path(&model, &pts, &settings);
        assert_eq!(poses[0].status, PointStatus::Ok);
        assert!((poses[0].q - oracle_q()).norm() < 1e-9, "{:?}", poses[0].q);
        // Cutting frame = base frame here (feed +x, axis +z): the local force is the base force.
        let ops = [Some(constant_history(&[EQ15_FORCE; 4], vec![]))];
        let d = deviations(&model, &pts, &poses, &ops, &|_, _| {});
        let expected = static_stiffness(model.ik().chain(), &oracle_q(), model.tcp(), &robot.stiffness(), &EQ15_FORCE);
        assert!((d[0].deviation_base.mean - expected.deflection).norm() < 1e-15);
        assert!((d[0].deviation_base.mean * 1e3 - Vector3::new(-0.0949, -0.6395, 0.1872)).norm() < 1e-4);
        assert!((d[0].force_base.mean - EQ15_FORCE).norm() < 1e-12);
        assert!(d[0].cutting);
    }

    /// A cutting point the robot cannot reach has no deviation (NaN) but the same cutting force
    /// as a reachable one: the force depends on the part and cell frames only.
    #[test]
    fn unreachable_cutting_point_keeps_its_force() {
        let (robot, cell) = oracle_cell();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let pts = [point(0.0, 0.0, Vector3::x()), point(20.0, 0.0, Vector3::x())];
        let poses = poses_along_path(&model, &pts, &PathSettings { home: oracle_q(), ..Default::default() });
        assert_eq!([poses[0].status, poses[1].status], [PointStatus::Ok, PointStatus::Unreachable]);
        let f = [EQ15_FORCE, -EQ15_FORCE * 0.5, Vector3::new(10.0, -20.0, 5.0)];
        let ops = [Some(constant_history(&f, vec![]))];
        let d = deviations(&model, &pts, &poses, &ops, &|_, _| {});
        assert!(d[1].cutting && d[1].deviation_base.mean.x.is_nan() && d[1].peak_norm.is_nan());
        assert!((d[1].force_base.mean - d[0].force_base.mean).norm() < 1e-12);
        assert!((d[1].force_base.peak - d[0].force_base.peak).norm() < 1e-12);
        let mean = f.iter().sum::<Vector3<f64>>() / 3.0;
        assert!((d[1].force_base.mean - mean).norm() < 1e-12, "{:?}", d[1].force_base.mean);
    }

    #[test]
    fn period_statistics_and_part_frame() {
        let (robot, mut cell) = oracle_cell();
        cell.placement.rotation = 0.5; // part frame turned about z: part deviation = R^T base
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let pts = [point(0.0, 0.0, Vector3::x())];
        let poses = poses_along_path(&model, &pts, &PathSettings { home: oracle_q(), ..Default::default() });
        let f = [Vector3::new(100.0, 0.0, 0.0), Vector3::new(-300.0, 50.0, 10.0), Vector3::new(0.0, 0.0, 0.0)];
        let ops = [Some(constant_history(&f, vec![]))];
        let d = deviations(&model, &pts, &poses, &ops, &|_, _| {})[0];
        // Independent: each sample by the static analysis with the force rotated to the base.
        let rc = model.part_frame().r; // cutting frame = part frame here
        let each: Vec<Vector3<f64>> = f
            .iter()
            .map(|fl| static_stiffness(model.ik().chain(), &poses[0].q, model.tcp(), &robot.stiffness(), &(rc * fl)).deflection)
            .collect();
        let mean = (each[0] + each[1] + each[2]) / 3.0;
        assert!((d.deviation_base.mean - mean).norm() < 1e-15);
        for i in 0..3 {
            let peak = each.iter().map(|v| v[i]).max_by(|a, b| a.abs().total_cmp(&b.abs())).unwrap();
            assert!((d.deviation_base.peak[i] - peak).abs() < 1e-15);
        }
        assert!((d.deviation_part.mean - rc.transpose() * mean).norm() < 1e-15);
        assert!((d.peak_norm - each.iter().map(|v| v.norm()).fold(0.0, f64::max)).abs() < 1e-15);
    }

    #[test]
    fn surface_location_error_is_the_wall_normal_edge_displacement() {
        let (robot, cell) = oracle_cell();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let pts = [point(0.0, 0.0, Vector3::x())];
        let poses = poses_along_path(&model, &pts, &PathSettings { home: oracle_q(), ..Default::default() });
        // Force pushing the tool toward +y; the wall is on -y (down milling): tool pushed away
        // from the wall = undercut (negative SLE) of the size of the y deflection at the tip.
        let f = Vector3::new(0.0, 200.0, 0.0);
        let at = |z: f64| SurfaceGeneration {
            z,
            sample: 0,
            wall_normal_y: -1.0,
            tooth: 0,
            angle: 0.0,
            edge_force: f,
            per_feed_force: Vector3::zeros(),
        };
        let gen0 = at(0.0);
        let d = deviations(&model, &pts, &poses, &[Some(constant_history(&[f], vec![gen0]))], &|_, _| {})[0];
        assert!(d.surface_location_error < 0.0);
        assert!((d.surface_location_error + d.deviation_base.mean.y).abs() < 1e-15);
        // Higher up the edge the rotation of the tool adds: differs from the tip value.
        let gen1 = at(0.01);
        let d1 = deviations(&model, &pts, &poses, &[Some(constant_history(&[f], vec![gen1]))], &|_, _| {})[0];
        let mut jac = Matrix6::zeros();
        model.ik().chain().tool_jacobian(&poses[0].q, model.tcp(), &mut jac);
        let dq = joint_deflection(&compliance_map(&jac, &robot.stiffness()), &f);
        let tw = jac * dq; // [v; w] small displacement twist at the tip
        let lever = poses[0].tool.r * Vector3::new(0.0, 0.0, -0.01);
        let lin = -(tw.fixed_rows::<3>(0) + tw.fixed_rows::<3>(3).cross(&lever)).y;
        assert!((d1.surface_location_error - lin).abs() < 1e-3 * lin.abs(), "{} vs {}", d1.surface_location_error, lin);
    }

    /// The SLE uses the instantaneous force at the wall-generation angle, so it does not depend
    /// on the number of samples per tooth period: 32 samples (the default) agree with 4096 to
    /// 1e-9 relative (under the cell-average force of the sample holding the event, they differed
    /// by 16-78 % on such passes). And it is the wall-normal displacement under Eq. 14 at that
    /// angle (linear compliance, within 1 % for these sub-millimetre deflections).
    #[test]
    fn surface_location_error_converges_with_the_event_force() {
        use crate::milling_forces::{
            CuttingConditions, Engagement, Material, MillingMode, Tool, force_history, instantaneous_force,
        };
        let (robot, cell) = oracle_cell();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let pts = [point(0.0, 0.0, Vector3::x())];
        let poses = poses_along_path(&model, &pts, &PathSettings { home: oracle_q(), ..Default::default() });
        for (mode, a_e) in [(MillingMode::Down, 0.5e-3), (MillingMode::Up, 2e-3), (MillingMode::Down, 8e-3)] {
            let c = CuttingConditions {
                tool: Tool::uniform("r390", 0.016, 2, 10f64.to_radians()),
                material: Material::preset("al7075-t6").unwrap(),
                engagement: Engagement { axial_depth: 10e-3, radial_depth: a_e, mode },
                feed_per_tooth: 0.09e-3,
            };
            let sle = |samples: usize| {
                let op = OperationForces { history: force_history(&c, samples, 8), spindle_rpm: 10000.0, teeth: 2 };
                let d = deviations(&model, &pts, &poses, &[Some(op.clone())], &|_, _| {})[0];
                (d.surface_location_error, op)
            };
            let (coarse, op) = sle(32);
            let (fine, _) = sle(4096);
            assert!(coarse.abs() > 1e-6, "{mode:?} a_e {a_e}: SLE {coarse}");
            assert!((coarse - fine).abs() <= 1e-9 * fine.abs(), "{mode:?} a_e {a_e}: {coarse} vs {fine}");
            // Oracle: Eq. 10-11 linear compliance at the tip under Eq. 14 at each event angle.
            let rc = model.cutting_frame(&pts[0], &[Some(op.clone())]).unwrap();
            let fz = op.feed_per_tooth(pts[0].feed);
            let cf = CuttingConditions { feed_per_tooth: fz, ..c.clone() };
            let mut jac = Matrix6::zeros();
            model.ik().chain().tool_jacobian(&poses[0].q, model.tcp(), &mut jac);
            let map = compliance_map(&jac, &robot.stiffness());
            let mut want: f64 = 0.0;
            for g in &op.history.surface_generation {
                let f = rc * instantaneous_force(&cf, g.angle, 8);
                let tw = jac * joint_deflection(&map, &f);
                let lever = poses[0].tool.r * Vector3::new(0.0, 0.0, -g.z);
                let e = (tw.fixed_rows::<3>(0) + tw.fixed_rows::<3>(3).cross(&lever)).dot(&(rc.column(1) * g.wall_normal_y));
                if e.abs() > want.abs() {
                    want = e;
                }
            }
            assert!((coarse - want).abs() <= 0.01 * want.abs(), "{mode:?} a_e {a_e}: {coarse} vs linear {want}");
        }
    }

    #[test]
    fn unreachable_points_are_reported_not_dropped() {
        let (robot, cell) = oracle_cell();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let pts = [point(0.0, 0.0, Vector3::x()), point(3.0, 0.0, Vector3::x()), point(0.01, 0.0, Vector3::x())];
        let poses = poses_along_path(&model, &pts, &PathSettings { home: oracle_q(), ..Default::default() });
        assert_eq!(
            poses.iter().map(|p| p.status).collect::<Vec<_>>(),
            [PointStatus::Ok, PointStatus::Unreachable, PointStatus::Ok]
        );
        let ops = [Some(constant_history(&[EQ15_FORCE], vec![]))];
        let d = deviations(&model, &pts, &poses, &ops, &|_, _| {});
        assert_eq!(d.len(), 3);
        assert!(d[1].deviation_base.mean.x.is_nan() && d[1].cutting);
        let s = summarize(&d, 0.5e-3, ToleranceMetric::PeriodMean);
        assert_eq!((s.points, s.cutting_points, s.ok, s.unreachable), (3, 3, 2, 1));
        assert_eq!(s.above_tolerance, 2, "|d| = 0.67 mm > 0.5 mm at both computed points");
        assert!((s.base.max_abs.y - d[0].deviation_base.peak.y.abs().max(d[2].deviation_base.peak.y.abs())).abs() < 1e-15);
    }

    #[test]
    fn branch_is_kept_along_a_line() {
        let (robot, cell) = oracle_cell();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let pts: Vec<ClPoint> = (0..200).map(|i| point(-0.2 + 0.002 * i as f64, 0.05, Vector3::x())).collect();
        let poses = poses_along_path(&model, &pts, &PathSettings { home: oracle_q(), ..Default::default() });
        let c0 = poses[0].configuration;
        for w in poses.windows(2) {
            assert_eq!(w[1].configuration, c0);
            assert!((w[1].q - w[0].q).amax() < 0.01, "continuous joint motion");
        }
        for (p, pose) in pts.iter().zip(&poses) {
            let t = model.ik().chain().tool_pose(&pose.q, model.tcp());
            assert!((t.p - model.part_frame().transform_point(&p.position)).norm() < 1e-9);
        }
    }

    #[test]
    fn joint_series_rows_deflect_or_report_limits() {
        let (robot, cell) = oracle_cell();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let mut beyond = oracle_q();
        beyond[1] = 80f64.to_radians(); // L limit is 76 deg
        let d = deviations_for_joint_series(
            &model,
            &[oracle_q(), beyond],
            &[EQ15_FORCE, EQ15_FORCE],
            &SingularityThresholds::default(),
            0.0,
        );
        assert_eq!(d[0].status, PointStatus::Ok);
        assert!((d[0].deviation_base.mean * 1e3 - Vector3::new(-0.0949, -0.6395, 0.1872)).norm() < 1e-4);
        assert!(d[0].position_part.norm() < 1e-12, "the oracle tip is the part origin here");
        assert_eq!(d[1].status, PointStatus::OutOfLimits);
        assert!(d[1].deviation_base.mean.x.is_nan());
    }
}
