//! Feed-rate scheduling (`docs/model.md` section 6.3).
//!
//! - [`published_pass`]: one pass of the published algorithm (Eq. 17): two-stage clustering of
//!   the toolpath points (1-D k-means on the predicted deviation, then contiguous runs along the
//!   path); clusters above the upper tolerance get `FR_new = FR_old * F_max_desired /
//!   F_max_applied` (force along robot y; `F_max_desired = tolerance * K_y`, the cluster's
//!   smallest Eq. 15 y stiffness), clusters below the lower limit get +50 % of the initial feed.
//!   `F_max_applied` is the largest y force of the cluster, period-mean or peak to match the
//!   deviation the tolerance is checked against ([`ToleranceMetric`]).
//! - [`published_schedule`]: Eq. 17 as a planner runs it: pass, re-predict, pass again on the
//!   clusters still outside the band, up to [`PublishedSettings::passes`]. One pass removes
//!   little when edge forces are a large part of the force (`F = F_edge + f_z F_cut`: Eq. 17
//!   assumes `F` proportional to the feed, so lowering the feed by `F_des / F_app` leaves the
//!   force above `F_des`); each further pass removes a fixed share of the remaining excess.
//! - [`linear_schedule`]: ours. The milling force is affine in the feed per tooth
//!   (`F = F_edge + f_z F_cut`, section 5), so the quasi-static mean deviation is too:
//!   `d(f_z) = C R (F_edge + f_z F_cut)` (Eq. 10-11 with the linear compliance `C`). Each point
//!   gets the largest feed with `|d| <= tolerance`, clipped to the tool's feed-per-tooth range
//!   and the robot's joint speeds (`qdot = J^-1 v`); a forward/backward scan then enforces the
//!   TCP acceleration limit (`v_b^2 <= v_a^2 + 2 a ds`). This is the time-optimal feed under
//!   those constraints.
//!
//! Units: m, m/s, N.

use crate::deviation::{PointDeviation, ToleranceMetric};
use crate::joint_compliance::{EQ15_FORCE, static_stiffness};
use crate::quasi_static::{DeviationModel, OperationForces, PathPose};
use crate::toolpath::{ClPoint, MotionKind};
use nalgebra::{Matrix6, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// The linear schedule aims this fraction inside the tolerance: the linear compliance it
/// solves with and the exact deformed pose `FK(q + dtheta)` of the prediction differ at second
/// order (about 1e-4 relative at these loads).
pub const SCHEDULE_MARGIN: f64 = 1e-3;

/// Limits every schedule respects.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FeedLimits {
    /// Feed-per-tooth range of the tool [m] (min, max).
    pub feed_per_tooth: [f64; 2],
    /// TCP path acceleration limit [m/s^2] (robot acceleration limits are not published for the
    /// GP225: an explicit setting).
    pub tcp_acceleration: f64,
    /// Fraction of each joint's maximum speed the schedule may use (0..1].
    pub joint_speed_fraction: f64,
}

/// Why a point got its scheduled feed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FeedLimit {
    /// Not a cutting point: feed unchanged.
    Unchanged,
    /// The deviation tolerance.
    Tolerance,
    /// The tool's maximum feed per tooth.
    ToolMaximum,
    /// The tool's minimum feed per tooth (the tolerance is not met even there).
    ToolMinimum,
    /// A joint speed limit.
    JointSpeed,
    /// The acceleration scan.
    Acceleration,
}

/// A schedule: one feed per toolpath point [m/s] (the feed of the segment ending at the point).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeedSchedule {
    /// Feed per point [m/s].
    pub feed: Vec<f64>,
    /// What limits each point's feed.
    pub limited_by: Vec<FeedLimit>,
}

/// Machining time of a toolpath at given feeds [s]: sum of segment length / feed over feed
/// moves (rapids are excluded: they do not depend on the schedule).
pub fn process_time(points: &[ClPoint], feed: &[f64]) -> f64 {
    points
        .windows(2)
        .zip(feed.iter().skip(1))
        .filter(|(w, f)| w[1].kind == MotionKind::Feed && **f > 0.0 && w[1].operation == w[0].operation)
        .map(|(w, f)| (w[1].position - w[0].position).norm() / f)
        .sum()
}

/// Largest `s >= 0` with `|a + s b| <= tol` (`None` if even `s = 0` violates it; `INFINITY` if
/// unbounded).
fn max_scale(a: &Vector3<f64>, b: &Vector3<f64>, tol: f64) -> Option<f64> {
    let (aa, ab, bb) = (a.norm_squared(), a.dot(b), b.norm_squared());
    if aa > tol * tol {
        return None;
    }
    if bb == 0.0 {
        return Some(f64::INFINITY);
    }
    let disc = (ab * ab - bb * (aa - tol * tol)).max(0.0);
    Some((-ab + disc.sqrt()) / bb)
}

/// Largest TCP speed [m/s] along `direction` (base frame, unit) that keeps every joint within
/// `fraction` of its maximum speed at `q` (`qdot = J_v^+ v`; infinite at a singular pose is
/// avoided by the pseudo-inverse through the full 6x6 Jacobian with zero angular velocity).
fn joint_speed_limit(
    model: &DeviationModel,
    q: &crate::robot::Joints,
    direction: &Vector3<f64>,
    max_speed: &[f64; 6],
    fraction: f64,
) -> f64 {
    let mut jac = Matrix6::zeros();
    model.ik().chain().tool_jacobian(q, model.tcp(), &mut jac);
    let twist = nalgebra::Vector6::new(direction.x, direction.y, direction.z, 0.0, 0.0, 0.0);
    match jac.lu().solve(&twist) {
        Some(qdot) => (0..6).map(|i| fraction * max_speed[i] / qdot[i].abs().max(1e-300)).fold(f64::INFINITY, f64::min),
        None => 0.0,
    }
}

/// Forward/backward acceleration scan over consecutive feed points of one operation:
/// `v_k^2 <= v_{k-1}^2 + 2 a ds` both ways (a never-raising pass).
fn acceleration_scan(points: &[ClPoint], feed: &mut [f64], limited: &mut [FeedLimit], accel: f64) {
    if !(accel.is_finite() && accel > 0.0) {
        return;
    }
    let linked = |i: usize| {
        points[i].kind == MotionKind::Feed
            && points[i - 1].kind == MotionKind::Feed
            && points[i].operation == points[i - 1].operation
    };
    for i in 1..points.len() {
        if linked(i) {
            let ds = (points[i].position - points[i - 1].position).norm();
            let cap = (feed[i - 1] * feed[i - 1] + 2.0 * accel * ds).sqrt();
            if feed[i] > cap {
                feed[i] = cap;
                limited[i] = FeedLimit::Acceleration;
            }
        }
    }
    for i in (1..points.len()).rev() {
        if linked(i) {
            let ds = (points[i].position - points[i - 1].position).norm();
            let cap = (feed[i] * feed[i] + 2.0 * accel * ds).sqrt();
            if feed[i - 1] > cap {
                feed[i - 1] = cap;
                limited[i - 1] = FeedLimit::Acceleration;
            }
        }
    }
}

/// Our schedule (module doc): the largest feed per point under the tolerance on the deviation
/// magnitude by `metric` (period mean, or every sample of the period for the peak), the tool's
/// feed-per-tooth range, joint speeds and the acceleration scan. `max_joint_speed` [rad/s] per
/// joint. Non-cutting points keep their programmed feed.
pub fn linear_schedule(
    model: &DeviationModel,
    points: &[ClPoint],
    poses: &[PathPose],
    ops: &[Option<OperationForces>],
    tolerance: f64,
    metric: ToleranceMetric,
    limits: &FeedLimits,
    max_joint_speed: &[f64; 6],
) -> FeedSchedule {
    let per_point: Vec<(f64, FeedLimit)> = points
        .par_iter()
        .zip(poses.par_iter())
        .map(|(p, pose)| {
            let (Some(rc), Some(Some(op)), true) =
                (model.cutting_frame(p, ops), ops.get(p.operation), pose.status.has_deviation())
            else {
                return (p.feed, FeedLimit::Unchanged);
            };
            let h = &op.history;
            let c = model.translational_compliance(&pose.q);
            let target = tolerance * (1.0 - SCHEDULE_MARGIN);
            let scale =
                |edge: Vector3<f64>, per_feed: Vector3<f64>| max_scale(&(c * (rc * edge)), &(c * (rc * per_feed)), target);
            let allowed = match metric {
                ToleranceMetric::PeriodMean => scale(h.mean_at_feed(0.0), h.mean_at_feed(1.0) - h.mean_at_feed(0.0)),
                ToleranceMetric::PeriodPeak => {
                    (0..h.len()).try_fold(f64::INFINITY, |m, k| scale(h.edge[k], h.per_feed[k]).map(|s| m.min(s)))
                }
            };
            let to_feed = |fz: f64| fz * op.spindle_rpm * op.teeth as f64 / 60.0;
            let [fz_min, fz_max] = limits.feed_per_tooth;
            let (mut fz, mut why) = match allowed {
                None => (fz_min, FeedLimit::ToolMinimum),
                Some(s) if s >= fz_max => (fz_max, FeedLimit::ToolMaximum),
                Some(s) if s <= fz_min => (fz_min, FeedLimit::ToolMinimum),
                Some(s) => (s, FeedLimit::Tolerance),
            };
            let dir = rc.column(0).into_owned();
            let vj = joint_speed_limit(model, &pose.q, &dir, max_joint_speed, limits.joint_speed_fraction);
            if to_feed(fz) > vj {
                fz = vj * 60.0 / (op.spindle_rpm * op.teeth as f64);
                why = FeedLimit::JointSpeed;
            }
            (to_feed(fz), why)
        })
        .collect();
    let (mut feed, mut limited_by): (Vec<f64>, Vec<FeedLimit>) = per_point.into_iter().unzip();
    acceleration_scan(points, &mut feed, &mut limited_by, limits.tcp_acceleration);
    FeedSchedule { feed, limited_by }
}

/// Settings of the published algorithm (Eq. 17).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PublishedSettings {
    /// Upper tolerance [m] (case 2: 1.5 mm).
    pub upper: f64,
    /// Lower limit [m] (case 2: 0.75 mm).
    pub lower: f64,
    /// Number of deviation classes of the first clustering stage.
    pub classes: usize,
    /// Deviation checked against the tolerances; with the peak, `F_max_applied` is the largest
    /// peak y force, with the mean the largest period-mean y force.
    pub metric: ToleranceMetric,
    /// Most Eq. 17 passes of [`published_schedule`] (1: the equation applied once).
    pub passes: usize,
}

/// What one pass of [`published_schedule`] gave (re-predicted at its feeds).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PassRecord {
    /// Cutting points whose deviation is above the upper tolerance.
    pub above_tolerance: usize,
    /// Machining time of the feed moves [s] ([`process_time`]).
    pub process_time: f64,
}

/// The published schedule and its passes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PublishedRun {
    /// The schedule after the last pass.
    pub schedule: FeedSchedule,
    /// Before any pass (index 0), then after each pass.
    pub passes: Vec<PassRecord>,
}

/// 1-D k-means with quantile initialisation (deterministic); returns the class of each value.
pub fn kmeans_1d(values: &[f64], k: usize) -> Vec<usize> {
    let k = k.max(1).min(values.len().max(1));
    let mut sorted: Vec<f64> = values.to_vec();
    sorted.sort_by(f64::total_cmp);
    let mut centres: Vec<f64> =
        (0..k).map(|i| sorted.get(((2 * i + 1) * sorted.len()) / (2 * k)).copied().unwrap_or(0.0)).collect();
    let mut class = vec![0usize; values.len()];
    for _ in 0..100 {
        let mut changed = false;
        for (c, v) in class.iter_mut().zip(values) {
            let best = (0..k).min_by(|&a, &b| (v - centres[a]).abs().total_cmp(&(v - centres[b]).abs())).unwrap_or(0);
            if best != *c {
                *c = best;
                changed = true;
            }
        }
        for (j, centre) in centres.iter_mut().enumerate() {
            let (s, n) = values.iter().zip(&class).filter(|(_, c)| **c == j).fold((0.0, 0usize), |(s, n), (v, _)| (s + v, n + 1));
            if n > 0 {
                *centre = s / n as f64;
            }
        }
        if !changed {
            break;
        }
    }
    class
}

/// One pass of the published feed-rate scheduling (Eq. 17) from a quasi-static run at the
/// points' current feeds (`points[i].feed` [m/s], `deviations` predicted at them);
/// `initial_feed` [m/s] per point is the user's programmed feed (the +50 % step of the clusters
/// below the lower limit is a share of it). Clusters are contiguous runs of cutting points of one
/// deviation class. Feeds are clipped to the tool's feed-per-tooth range.
pub fn published_pass(
    model: &DeviationModel,
    points: &[ClPoint],
    initial_feed: &[f64],
    deviations: &[PointDeviation],
    ops: &[Option<OperationForces>],
    settings: &PublishedSettings,
    limits: &FeedLimits,
) -> FeedSchedule {
    let n = points.len();
    let mut feed: Vec<f64> = points.iter().map(|p| p.feed).collect();
    let mut limited_by = vec![FeedLimit::Unchanged; n];
    let cutting: Vec<bool> = deviations.iter().map(|d| d.cutting && d.status.has_deviation()).collect();
    let magnitude: Vec<f64> =
        deviations.iter().map(|d| if d.status.has_deviation() { d.magnitude(settings.metric) } else { 0.0 }).collect();
    let idx: Vec<usize> = (0..n).filter(|&i| cutting[i]).collect();
    let classes = kmeans_1d(&idx.iter().map(|&i| magnitude[i]).collect::<Vec<_>>(), settings.classes);
    let mut class_of = vec![usize::MAX; n];
    for (c, &i) in classes.iter().zip(&idx) {
        class_of[i] = *c;
    }
    // Stage 2: contiguous runs of one class.
    let mut start = 0;
    while start < n {
        if class_of[start] == usize::MAX {
            start += 1;
            continue;
        }
        let mut end = start + 1;
        while end < n && class_of[end] == class_of[start] && points[end].operation == points[start].operation {
            end += 1;
        }
        let run = start..end;
        let d_max = run.clone().map(|i| magnitude[i]).fold(0.0, f64::max);
        if d_max > settings.upper {
            let f_y = |d: &PointDeviation| match settings.metric {
                ToleranceMetric::PeriodMean => d.force_base.mean.y.abs(),
                ToleranceMetric::PeriodPeak => d.force_base.peak.y.abs(),
            };
            let f_applied = run.clone().map(|i| f_y(&deviations[i])).fold(0.0, f64::max);
            let k_y = run
                .clone()
                .map(|i| {
                    static_stiffness(model.ik().chain(), &deviations[i].q, model.tcp(), model.joint_stiffness(), &EQ15_FORCE)
                        .axis_stiffness
                        .y
                })
                .fold(f64::INFINITY, f64::min);
            let f_desired = settings.upper * k_y;
            if f_applied > 0.0 {
                for i in run.clone() {
                    feed[i] = (points[i].feed * f_desired / f_applied).min(points[i].feed);
                    limited_by[i] = FeedLimit::Tolerance;
                }
            }
        } else if d_max < settings.lower {
            for i in run.clone() {
                feed[i] = points[i].feed + 0.5 * initial_feed.get(i).copied().unwrap_or(points[i].feed);
                limited_by[i] = FeedLimit::Tolerance;
            }
        }
        start = end;
    }
    // Tool feed-per-tooth range.
    for i in 0..n {
        if let (Some(Some(op)), true) = (ops.get(points[i].operation), cutting[i]) {
            let to_feed = |fz: f64| fz * op.spindle_rpm * op.teeth as f64 / 60.0;
            let (lo, hi) = (to_feed(limits.feed_per_tooth[0]), to_feed(limits.feed_per_tooth[1]));
            if feed[i] > hi {
                feed[i] = hi;
                limited_by[i] = FeedLimit::ToolMaximum;
            } else if feed[i] < lo {
                feed[i] = lo;
                limited_by[i] = FeedLimit::ToolMinimum;
            }
        }
    }
    FeedSchedule { feed, limited_by }
}

/// The published scheduling as a planner runs it: an Eq. 17 pass ([`published_pass`]) on the
/// quasi-static prediction, the prediction repeated at the new feeds, and another pass, until
/// the prediction has no cluster outside the band that a pass changes (every feed within 1e-9
/// of the previous pass) or after `settings.passes` passes. A cluster that stays below the lower
/// limit gains +50 % of its initial feed on each pass (the text's step, repeated), up to the
/// tool's feed-per-tooth maximum; `limited_by` says what last changed each point's feed. `points` carry the user's initial
/// feeds [m/s]; `poses` are theirs ([`crate::quasi_static::poses_along_path`], independent of
/// the feed).
pub fn published_schedule(
    model: &DeviationModel,
    points: &[ClPoint],
    poses: &[PathPose],
    ops: &[Option<OperationForces>],
    settings: &PublishedSettings,
    limits: &FeedLimits,
) -> PublishedRun {
    let initial: Vec<f64> = points.iter().map(|p| p.feed).collect();
    let record = |d: &[PointDeviation], feed: &[f64]| PassRecord {
        above_tolerance: d
            .iter()
            .filter(|d| d.cutting && d.status.has_deviation() && d.magnitude(settings.metric) > settings.upper)
            .count(),
        process_time: process_time(points, feed),
    };
    let mut current = points.to_vec();
    let mut dev = crate::quasi_static::deviations(model, &current, poses, ops, &|_, _| {});
    let mut passes = vec![record(&dev, &initial)];
    let mut schedule = FeedSchedule { feed: initial.clone(), limited_by: vec![FeedLimit::Unchanged; points.len()] };
    for _ in 0..settings.passes.max(1) {
        let next = published_pass(model, &current, &initial, &dev, ops, settings, limits);
        let changed = next.feed.iter().zip(&current).any(|(a, p)| (a - p.feed).abs() > 1e-9 * p.feed.abs());
        if !changed && passes.len() > 1 {
            break;
        }
        for (p, &f) in current.iter_mut().zip(&next.feed) {
            p.feed = f;
        }
        dev = crate::quasi_static::deviations(model, &current, poses, ops, &|_, _| {});
        passes.push(record(&dev, &next.feed));
        // What last changed each point's feed (a point a later pass leaves alone keeps its reason).
        for (old, new) in schedule.limited_by.iter_mut().zip(&next.limited_by) {
            if *new != FeedLimit::Unchanged {
                *old = *new;
            }
        }
        schedule.feed = next.feed;
        if !changed {
            break;
        }
    }
    PublishedRun { schedule, passes }
}

/// Apply a schedule to the toolpath points (a new toolpath with the scheduled feeds).
pub fn with_feeds(points: &[ClPoint], schedule: &FeedSchedule) -> Vec<ClPoint> {
    points.iter().zip(&schedule.feed).map(|(p, &f)| ClPoint { feed: f, ..*p }).collect()
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn max_scale_solves_the_quadratic() {
        let a = Vector3::new(0.1, 0.0, 0.0);
        let b = Vector3::new(1.0, 0.0, 0.0);
        assert!((max_scale(&a, &b, 0.5).unwrap() - 0.4).abs() < 1e-15);
        assert!(max_scale(&a, &b, 0.05).is_none());
        let b2 = Vector3::new(0.0, 1.0, 0.0);
        let s = max_scale(&a, &b2, 0.5).unwrap();
        assert!(((a + b2 * s).norm() - 0.5).abs() < 1e-15);
    }

    #[test]
    fn kmeans_separates_clear_groups() {
        let v = [0.1, 0.11, 0.12, 1.0, 1.02, 0.98, 5.0, 5.1];
        let c = kmeans_1d(&v, 3);
        assert_eq!(c[0], c[1]);
        assert_eq!(c[3], c[5]);
        assert_eq!(c[6], c[7]);
        assert!(c[0] != c[3] && c[3] != c[6] && c[0] != c[6]);
    }

    use crate::cell::Cell;
    use crate::milling_forces::{CuttingConditions, Engagement, Material, MillingMode, Tool, force_history};
    use crate::quasi_static::{PathSettings, deviations, poses_along_path};
    use crate::robot::{Joints, Robot};
    use crate::toolpath::{PathVertex, resample};

    /// A finishing pass in the GP225 cell: a 300 mm line along part y then back along x, R390
    /// D16 in Al 7075, a_p 10, a_e 1, climb, 11000 rpm, 1980 mm/min.
    fn setup() -> (Robot, DeviationModel, Vec<ClPoint>, Vec<PathPose>, Vec<Option<OperationForces>>) {
        let robot = Robot::gp225();
        let cell = Cell::default_demo();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let v = |x: f64, y: f64, kind: MotionKind, motion: usize| PathVertex {
            position: Vector3::new(x, y, 0.0),
            tool_axis: Vector3::z_axis(),
            tool_x: None,
            feed: if kind == MotionKind::Feed { 1.98 / 60.0 } else { 0.0 },
            kind,
            motion,
            line: motion + 1,
        };
        let verts = [v(0.0, -0.15, MotionKind::Rapid, 0), v(0.0, 0.15, MotionKind::Feed, 1), v(-0.15, 0.15, MotionKind::Feed, 2)];
        let points = resample(&verts, 0.002, 0);
        let cond = CuttingConditions {
            tool: Tool::r390_016(),
            material: Material::preset("al7075-t6").unwrap(),
            engagement: Engagement { axial_depth: 0.010, radial_depth: 0.001, mode: MillingMode::Down },
            feed_per_tooth: 0.09e-3,
        };
        let ops = vec![Some(OperationForces { history: force_history(&cond, 32, 8), spindle_rpm: 11000.0, teeth: 2 })];
        let home = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let poses = poses_along_path(&model, &points, &PathSettings { home, ..Default::default() });
        assert!(poses.iter().all(|p| p.status.has_deviation()));
        (robot, model, points, poses, ops)
    }

    fn limits() -> FeedLimits {
        FeedLimits { feed_per_tooth: [0.01e-3, 0.2e-3], tcp_acceleration: 2.0, joint_speed_fraction: 0.8 }
    }

    fn max_speeds(robot: &Robot) -> [f64; 6] {
        std::array::from_fn(|i| robot.joints[i].max_speed)
    }

    #[test]
    fn linear_schedule_meets_the_tolerance_when_resimulated() {
        let (robot, model, points, poses, ops) = setup();
        let before = deviations(&model, &points, &poses, &ops, &|_, _| {});
        let tol = 0.25e-3;
        assert!(
            before.iter().any(|d| d.cutting && d.deviation_base.mean.norm() > tol),
            "the nominal feed violates the tolerance somewhere"
        );
        let s = linear_schedule(&model, &points, &poses, &ops, tol, ToleranceMetric::PeriodMean, &limits(), &max_speeds(&robot));
        let after = deviations(&model, &with_feeds(&points, &s), &poses, &ops, &|_, _| {});
        let fz_hi = limits().feed_per_tooth[1] * 11000.0 * 2.0 / 60.0;
        for ((d, lim), f) in after.iter().zip(&s.limited_by).zip(&s.feed) {
            if d.cutting && *lim != FeedLimit::ToolMinimum {
                // the linear model vs the exact deformed pose: agreement to second order
                assert!(d.deviation_base.mean.norm() <= tol, "{} > {tol} ({lim:?})", d.deviation_base.mean.norm());
            }
            assert!(*f <= fz_hi * (1.0 + 1e-12), "never above the tool's maximum");
        }
        // acceleration: v^2 changes by at most 2 a ds between linked feed points
        for i in 1..points.len() {
            if points[i].kind == MotionKind::Feed && points[i - 1].kind == MotionKind::Feed {
                let ds = (points[i].position - points[i - 1].position).norm();
                assert!(
                    (s.feed[i].powi(2) - s.feed[i - 1].powi(2)).abs()
                        <= 2.0 * limits().tcp_acceleration * ds * (1.0 + 1e-9) + 1e-15
                );
            }
        }
        // the tolerance binds somewhere and the process is not slower than needed: where the
        // tolerance is the limit, the deviation sits on it
        let bound: Vec<f64> = after
            .iter()
            .zip(&s.limited_by)
            .filter(|(_, l)| **l == FeedLimit::Tolerance)
            .map(|(d, _)| d.deviation_base.mean.norm())
            .collect();
        assert!(!bound.is_empty());
        assert!(bound.iter().all(|d| (d - tol).abs() < 2e-3 * tol));
    }

    #[test]
    fn linear_schedule_with_the_peak_metric_bounds_every_sample() {
        let (robot, model, points, poses, ops) = setup();
        // edge forces alone (f_z -> 0) already deflect the tip by ~1.8 mm at the peak
        let tol = 2.5e-3;
        let s = linear_schedule(&model, &points, &poses, &ops, tol, ToleranceMetric::PeriodPeak, &limits(), &max_speeds(&robot));
        let after = deviations(&model, &with_feeds(&points, &s), &poses, &ops, &|_, _| {});
        let mut bound = 0;
        for (d, lim) in after.iter().zip(&s.limited_by) {
            if d.cutting && *lim != FeedLimit::ToolMinimum {
                assert!(d.peak_norm <= tol, "{} > {tol}", d.peak_norm);
            }
            bound += usize::from(*lim == FeedLimit::Tolerance);
        }
        assert!(bound > 0, "the peak tolerance binds somewhere");
        // The peak is the stricter metric: feeds are lower than with the mean metric.
        let m = linear_schedule(&model, &points, &poses, &ops, tol, ToleranceMetric::PeriodMean, &limits(), &max_speeds(&robot));
        assert!(s.feed.iter().zip(&m.feed).all(|(a, b)| a <= &(b * (1.0 + 1e-12))));
    }

    #[test]
    fn published_schedule_lowers_violating_clusters_and_raises_low_ones() {
        let (_, model, points, poses, ops) = setup();
        let before = deviations(&model, &points, &poses, &ops, &|_, _| {});
        let mags: Vec<f64> = before.iter().filter(|d| d.cutting).map(|d| d.deviation_base.mean.norm()).collect();
        let (lo, hi) = (mags.iter().cloned().fold(f64::INFINITY, f64::min), mags.iter().cloned().fold(0.0, f64::max));
        let above =
            |v: &[PointDeviation], upper: f64| v.iter().filter(|d| d.cutting && d.deviation_base.mean.norm() > upper).count();
        // Lowering: an upper tolerance inside the deviation range, no lower limit.
        let lowering = PublishedSettings {
            upper: lo + 0.7 * (hi - lo),
            lower: 0.0,
            classes: 4,
            metric: ToleranceMetric::PeriodMean,
            passes: 1,
        };
        let initial: Vec<f64> = points.iter().map(|p| p.feed).collect();
        let s = published_pass(&model, &points, &initial, &before, &ops, &lowering, &limits());
        let mut lowered = 0;
        for ((d, f), p) in before.iter().zip(&s.feed).zip(&points) {
            assert!(*f <= p.feed, "only clusters above the tolerance change here");
            if d.cutting && d.deviation_base.mean.norm() > lowering.upper {
                lowered += usize::from(*f < p.feed);
            }
        }
        assert!(lowered > 0);
        let after = deviations(&model, &with_feeds(&points, &s), &poses, &ops, &|_, _| {});
        assert!(
            above(&after, lowering.upper) < above(&before, lowering.upper),
            "{} -> {}",
            above(&before, lowering.upper),
            above(&after, lowering.upper)
        );
        // Raising: clusters whose largest deviation is below the lower limit get +50 % of the feed.
        let raising = PublishedSettings {
            upper: 2.0 * hi,
            lower: lo + 0.35 * (hi - lo),
            classes: 4,
            metric: ToleranceMetric::PeriodMean,
            passes: 1,
        };
        let s = published_pass(&model, &points, &initial, &before, &ops, &raising, &limits());
        let raised: Vec<(f64, f64)> =
            s.feed.iter().zip(&points).filter(|(f, p)| **f > p.feed).map(|(f, p)| (*f, p.feed)).collect();
        assert!(!raised.is_empty());
        assert!(raised.iter().all(|(f, p)| (f / p - 1.5).abs() < 1e-12));
    }

    /// The loop: the first record is the initial prediction, each record equals an independent
    /// re-prediction at that pass's feeds, and passes lower the violations (here the edge forces
    /// are small, so the loop removes at least as many as one pass).
    #[test]
    fn published_schedule_repeats_passes_on_re_predicted_deviations() {
        let (_, model, points, poses, ops) = setup();
        let before = deviations(&model, &points, &poses, &ops, &|_, _| {});
        let mags: Vec<f64> = before.iter().filter(|d| d.cutting).map(|d| d.deviation_base.mean.norm()).collect();
        let (lo, hi) = (mags.iter().cloned().fold(f64::INFINITY, f64::min), mags.iter().cloned().fold(0.0, f64::max));
        let settings = PublishedSettings {
            upper: lo + 0.7 * (hi - lo),
            lower: 0.0,
            classes: 4,
            metric: ToleranceMetric::PeriodMean,
            passes: 5,
        };
        let count =
            |v: &[PointDeviation]| v.iter().filter(|d| d.cutting && d.deviation_base.mean.norm() > settings.upper).count();
        let run = published_schedule(&model, &points, &poses, &ops, &settings, &limits());
        assert!(run.passes.len() >= 2 && run.passes.len() <= 6);
        assert_eq!(run.passes[0].above_tolerance, count(&before));
        let initial: Vec<f64> = points.iter().map(|p| p.feed).collect();
        assert!((run.passes[0].process_time - process_time(&points, &initial)).abs() < 1e-12);
        // Replay the passes by hand.
        let mut current = points.clone();
        let mut dev = before;
        for record in &run.passes[1..] {
            let s = published_pass(&model, &current, &initial, &dev, &ops, &settings, &limits());
            current = with_feeds(&current, &s);
            dev = deviations(&model, &current, &poses, &ops, &|_, _| {});
            assert_eq!(record.above_tolerance, count(&dev));
        }
        assert_eq!(run.schedule.feed, current.iter().map(|p| p.feed).collect::<Vec<_>>());
        let last = run.passes.last().unwrap().above_tolerance;
        assert!(last <= run.passes[1].above_tolerance && last < run.passes[0].above_tolerance);
        // No lower limit here: no feed is raised.
        for (f, p) in run.schedule.feed.iter().zip(&points) {
            assert!(*f <= p.feed * (1.0 + 1e-12));
        }
    }

    #[test]
    fn process_time_of_a_constant_feed_is_length_over_feed() {
        let (_, _, points, _, _) = setup();
        let f: Vec<f64> = points.iter().map(|p| p.feed).collect();
        let t = process_time(&points, &f);
        assert!((t - 0.45 / (1.98 / 60.0)).abs() < 1e-9, "{t}");
    }
}
