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
//!   gets the largest feed with `|d| <= tolerance`, clipped to the tool's feed-per-tooth range,
//!   the minimum chip thickness (`f_z >= h_min / (h_max/f_z)`), the spindle power, the robot's
//!   TCP speed and joint speeds (`qdot = J^-1 v`); a forward/backward scan then enforces the
//!   TCP acceleration limit (`v_b^2 <= v_a^2 + 2 a ds`). This is the time-optimal feed under
//!   those constraints. Where even the floor leaves a point out of tolerance, feed alone cannot
//!   fix it and the programmed feed is kept (no crawling); a bound on the cycle-time growth
//!   then raises the scheduled feeds back toward the programmed ones where it is exceeded.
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
    /// Smallest chip the edge cuts rather than rubs [m]: the largest chip thickness of the
    /// engagement, `f_z h_max/f_z` (radial chip thinning), must reach it, so the schedule's feed
    /// per tooth is at least `min_chip_thickness / chip_thickness_ratio` (0: no floor).
    pub min_chip_thickness: f64,
    /// The robot's largest TCP path speed [m/s] (INFINITY: none).
    pub max_tcp_speed: f64,
    /// The spindle's power [W] (INFINITY: none): the mean cutting power (affine in f_z,
    /// [`crate::milling_forces::mean_spindle_torque_parts`]) stays below it.
    pub max_spindle_power: f64,
    /// Largest accepted ratio of the scheduled to the programmed feed-move time [-] (INFINITY:
    /// none). Where the tolerance-optimal schedule takes longer, feeds are raised back toward
    /// the programmed ones (the same fraction everywhere) until the bound holds.
    pub max_cycle_time_ratio: f64,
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
    /// Even the smallest allowed feed (the tool's minimum, the chip-thickness floor) leaves the
    /// point above the tolerance: feed alone cannot fix it, so the programmed feed is kept
    /// (clipped to the limits) rather than crawling; another remedy is needed.
    FeedCannotMeetTolerance,
    /// The robot's TCP speed limit.
    TcpSpeed,
    /// The spindle's power limit.
    SpindlePower,
    /// Raised toward the programmed feed to keep the cycle time within its bound.
    CycleTime,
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
    let per_point: Vec<(f64, FeedLimit, f64)> = points
        .par_iter()
        .zip(poses.par_iter())
        .map(|(p, pose)| {
            let (Some(rc), Some(Some(op)), true) =
                (model.cutting_frame(p, ops), ops.get(p.operation), pose.status.has_deviation())
            else {
                return (p.feed, FeedLimit::Unchanged, p.feed);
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
            let to_fz = |v: f64| v * 60.0 / (op.spindle_rpm * op.teeth as f64);
            let [tool_min, tool_max] = limits.feed_per_tooth;
            let fz_lo = tool_min.max(limits.min_chip_thickness / h.chip_thickness_ratio.max(1e-12));
            // Spindle power: P(f_z) = P_edge + f_z P_cut <= P_max.
            let (p0, p1) =
                (h.mean_power(0.0, op.spindle_rpm), h.mean_power(1.0, op.spindle_rpm) - h.mean_power(0.0, op.spindle_rpm));
            let fz_power = if p1 > 0.0 { (limits.max_spindle_power - p0) / p1 } else { f64::INFINITY };
            let (fz_hi, hi_why) = if fz_power < tool_max {
                (fz_power.max(fz_lo), FeedLimit::SpindlePower)
            } else {
                (tool_max, FeedLimit::ToolMaximum)
            };
            let (mut fz, mut why) = match allowed {
                Some(s) if s >= fz_hi => (fz_hi, hi_why),
                Some(s) if s >= fz_lo => (s, FeedLimit::Tolerance),
                _ => (op.feed_per_tooth(p.feed).clamp(fz_lo, fz_hi), FeedLimit::FeedCannotMeetTolerance),
            };
            let dir = rc.column(0).into_owned();
            let vj = joint_speed_limit(model, &pose.q, &dir, max_joint_speed, limits.joint_speed_fraction);
            let (v_robot, robot_why) =
                if limits.max_tcp_speed < vj { (limits.max_tcp_speed, FeedLimit::TcpSpeed) } else { (vj, FeedLimit::JointSpeed) };
            if to_feed(fz) > v_robot {
                fz = to_fz(v_robot);
                why = robot_why;
            }
            (to_feed(fz), why, to_feed(fz_hi).min(v_robot))
        })
        .collect();
    let mut feed: Vec<f64> = per_point.iter().map(|p| p.0).collect();
    let mut limited_by: Vec<FeedLimit> = per_point.iter().map(|p| p.1).collect();
    acceleration_scan(points, &mut feed, &mut limited_by, limits.tcp_acceleration);
    let caps: Vec<f64> = per_point.iter().map(|p| p.2).collect();
    bound_cycle_time(points, &mut feed, &mut limited_by, &caps, limits);
    FeedSchedule { feed, limited_by }
}

/// Keeps the feed-move time within `limits.max_cycle_time_ratio` times the programmed one: the
/// scheduled points' feeds become `max(feed, min(alpha F_programmed, cap))`, with the smallest
/// `alpha` in [0, 1] (bisection; the time falls monotonically with `alpha`) that meets the bound
/// after the acceleration scan; raised points are marked [`FeedLimit::CycleTime`]. At `alpha =
/// 1` the programmed feeds (within the caps) are back, so the bound holds unless the caps or the
/// acceleration limit alone exceed it.
fn bound_cycle_time(points: &[ClPoint], feed: &mut [f64], limited: &mut [FeedLimit], caps: &[f64], limits: &FeedLimits) {
    let ratio = limits.max_cycle_time_ratio;
    if !ratio.is_finite() {
        return;
    }
    let programmed: Vec<f64> = points.iter().map(|p| p.feed).collect();
    let bound = ratio * process_time(points, &programmed);
    if process_time(points, feed) <= bound {
        return;
    }
    let scheduled: Vec<bool> = limited.iter().map(|l| *l != FeedLimit::Unchanged).collect();
    let mut trial = feed.to_vec();
    let mut trial_limits = limited.to_vec();
    let at = |alpha: f64, trial: &mut [f64], trial_limits: &mut [FeedLimit]| {
        for i in 0..points.len() {
            trial[i] = feed[i];
            trial_limits[i] = limited[i];
            let raised = (alpha * programmed[i]).min(caps[i]);
            if scheduled[i] && raised > feed[i] {
                trial[i] = raised;
                trial_limits[i] = FeedLimit::CycleTime;
            }
        }
        acceleration_scan(points, trial, trial_limits, limits.tcp_acceleration);
        process_time(points, trial)
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if at(mid, &mut trial, &mut trial_limits) <= bound { hi = mid } else { lo = mid }
    }
    at(hi, &mut trial, &mut trial_limits);
    feed.copy_from_slice(&trial);
    limited.copy_from_slice(&trial_limits);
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
                limited_by[i] = FeedLimit::FeedCannotMeetTolerance;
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
        FeedLimits {
            feed_per_tooth: [0.01e-3, 0.2e-3],
            min_chip_thickness: 0.0,
            max_tcp_speed: f64::INFINITY,
            max_spindle_power: f64::INFINITY,
            max_cycle_time_ratio: f64::INFINITY,
            tcp_acceleration: 2.0,
            joint_speed_fraction: 0.8,
        }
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
            if d.cutting && *lim != FeedLimit::FeedCannotMeetTolerance {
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
            if d.cutting && *lim != FeedLimit::FeedCannotMeetTolerance {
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

    /// The limits a planner needs: the chip-thickness floor (with radial chip thinning, a_e 1 of
    /// D16: `h_max/f_z = sqrt(1 - (1 - 2/16)^2) = 0.484`), the TCP speed, the spindle power
    /// (`P = P_edge + f_z P_cut`), the bound on the cycle time, and no crawling where the
    /// floor cannot reach the tolerance.
    #[test]
    fn linear_schedule_respects_chip_thickness_speed_power_and_cycle_time() {
        let (robot, model, points, poses, ops) = setup();
        let op = ops[0].as_ref().unwrap();
        let to_fz = |v: f64| v * 60.0 / (op.spindle_rpm * op.teeth as f64);
        let programmed: Vec<f64> = points.iter().map(|p| p.feed).collect();
        let t0 = process_time(&points, &programmed);
        let thin = (1.0f64 - (1.0 - 2.0 / 16.0f64).powi(2)).sqrt();
        assert!((op.history.chip_thickness_ratio - thin).abs() < 1e-12);
        let tol = 0.25e-3;
        // Chip floor 0.04 mm: f_z >= 0.04 / 0.484 = 0.083 mm everywhere it cuts (the programmed
        // f_z is 0.09 mm); points the floor cannot bring into tolerance keep the programmed feed.
        let h_min = 0.04e-3;
        let l = FeedLimits { min_chip_thickness: h_min, ..limits() };
        let s = linear_schedule(&model, &points, &poses, &ops, tol, ToleranceMetric::PeriodMean, &l, &max_speeds(&robot));
        let after = deviations(&model, &with_feeds(&points, &s), &poses, &ops, &|_, _| {});
        let mut kept = 0;
        for (i, (d, why)) in after.iter().zip(&s.limited_by).enumerate() {
            if *why == FeedLimit::Unchanged {
                continue;
            }
            assert!(to_fz(s.feed[i]) * thin >= h_min * (1.0 - 1e-9), "point {i}: chip {} mm", to_fz(s.feed[i]) * thin * 1e3);
            if *why == FeedLimit::FeedCannotMeetTolerance {
                kept += 1;
                assert!(d.deviation_base.mean.norm() > tol * 0.99);
                assert!((s.feed[i] - points[i].feed).abs() <= 1e-12 * points[i].feed, "programmed feed kept, no crawling");
            } else if *why != FeedLimit::Acceleration {
                assert!(d.deviation_base.mean.norm() <= tol, "{why:?}");
            }
        }
        assert!(kept > 0, "the floor binds here: some points feed alone cannot fix");
        // TCP speed 20 mm/s (below the programmed 33 mm/s): never exceeded.
        let l = FeedLimits { max_tcp_speed: 0.02, ..limits() };
        let s = linear_schedule(&model, &points, &poses, &ops, 1.0, ToleranceMetric::PeriodMean, &l, &max_speeds(&robot));
        assert!(s.feed.iter().zip(&s.limited_by).all(|(f, w)| *w == FeedLimit::Unchanged || *f <= 0.02 * (1.0 + 1e-12)));
        assert!(s.limited_by.contains(&FeedLimit::TcpSpeed));
        // Spindle power: 80 % of the programmed feed's power caps a loose tolerance's schedule.
        let p_prog = op.history.mean_power(op.feed_per_tooth(points[1].feed), op.spindle_rpm);
        let l = FeedLimits { max_spindle_power: 0.8 * p_prog, ..limits() };
        let s = linear_schedule(&model, &points, &poses, &ops, 1.0, ToleranceMetric::PeriodMean, &l, &max_speeds(&robot));
        for (f, w) in s.feed.iter().zip(&s.limited_by) {
            if *w != FeedLimit::Unchanged {
                assert!(op.history.mean_power(to_fz(*f), op.spindle_rpm) <= 0.8 * p_prog * (1.0 + 1e-9));
            }
        }
        assert!(s.limited_by.contains(&FeedLimit::SpindlePower));
        // Cycle time: a tight tolerance makes the unbounded schedule slower than 1.2 x; the
        // bound holds and the raised points are marked.
        let tight = 0.2e-3;
        let free =
            linear_schedule(&model, &points, &poses, &ops, tight, ToleranceMetric::PeriodMean, &limits(), &max_speeds(&robot));
        assert!(process_time(&points, &free.feed) > 1.2 * t0, "{} vs {t0}", process_time(&points, &free.feed));
        let l = FeedLimits { max_cycle_time_ratio: 1.2, ..limits() };
        let s = linear_schedule(&model, &points, &poses, &ops, tight, ToleranceMetric::PeriodMean, &l, &max_speeds(&robot));
        let t = process_time(&points, &s.feed);
        assert!(t <= 1.2 * t0 * (1.0 + 1e-9) && t > 1.15 * t0, "bound met, not overshot: {t} vs {t0}");
        assert!(s.limited_by.contains(&FeedLimit::CycleTime));
        assert!(s.feed.iter().zip(&free.feed).all(|(a, b)| *a >= *b * (1.0 - 1e-12)), "only raised");
    }

    #[test]
    fn process_time_of_a_constant_feed_is_length_over_feed() {
        let (_, _, points, _, _) = setup();
        let f: Vec<f64> = points.iter().map(|p| p.feed).collect();
        let t = process_time(&points, &f);
        assert!((t - 0.45 / (1.98 / 60.0)).abs() < 1e-9, "{t}");
    }
}
