//! Workpiece placement (`docs/model.md` section 6.2).
//!
//! - [`orientation_rule`]: the published rule (Eq. 16): along the finishing toolpath take the
//!   contour normals (outward from the machined wall, in the robot base with the part at zero
//!   rotation), their direction angles to robot x in [0, 360) deg, and their mean; rotate the
//!   part counter-clockwise by `rotation = 180 - mean` so the largest loads point along the
//!   stiffer robot x axis. (Read this way the published case's "89.9 deg clockwise" is a mean
//!   normal angle of 269.9 deg.)
//! - [`published_placement`]: position by the stiffness maps along the part's footprint (the
//!   mean Eq. 15 weakest-axis stiffness `min(K_x, K_y, K_z)` over the toolpath points, tool down)
//!   among reachable candidates, orientation by Eq. 16.
//! - [`optimize_placement`]: ours: position (x, y), part rotation and the redundant rotation
//!   about the tool axis, with the Digital-Model's predicted deviation of the actual toolpath as
//!   the objective (max or mean of the period-mean deviation magnitude over cutting points),
//!   subject to feasibility (every point inside the joint limits with the margin, one IK branch,
//!   no point near a singularity, the footprint on the table plate); a coarse global search on a subsampled toolpath then a local
//!   compass search on the full toolpath, started from the best coarse candidates and from the
//!   published placement, so the result is never worse than the published rule.
//!
//! - The table plate: with a plate radius, a candidate is feasible only when the whole footprint
//!   of the part (every toolpath point, projected on the table plane: the contour the tool
//!   follows bounds the part) lies on the plate, [`on_plate`]. [`derived_bounds`] gives the
//!   search box when the job gives none: the box around the plate points within the robot's
//!   reach ([`reach_bound`]), not a fixed range. [`on_search_edge`] tells whether a result lies
//!   on the edge of the box, where a larger box might hold a better placement.
//!
//! Lengths m, angles rad.

use crate::cell::{Cell, Placement};
use crate::deviation::PointStatus;
use crate::milling_forces::MillingMode;
use crate::quasi_static::{DeviationModel, OperationForces, PathSettings, deviations, poses_along_path};
use crate::robot::{Robot, RobotError};
use crate::stiffness_map::{MapGrid, MapModel, MapSettings, MapStatus, stiffness_map};
use crate::toolpath::{ClPoint, MotionKind};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Outward contour normals (part frame, xy) of the cutting points: the machined wall is on the
/// -y side of the cutting frame for down (climb) milling and on +y for up milling; the wall's
/// outward normal points from the wall toward the tool.
fn contour_normals<'a>(
    points: &'a [ClPoint],
    mode: &'a dyn Fn(usize) -> Option<MillingMode>,
) -> impl Iterator<Item = Vector3<f64>> + 'a {
    points.iter().filter(|p| p.kind == MotionKind::Feed && p.feed_direction.norm_squared() > 0.5).filter_map(move |p| {
        let m = mode(p.operation)?;
        let y = p.tool_axis.into_inner().cross(&p.feed_direction);
        let n = if m == MillingMode::Down { y } else { -y };
        Some(n)
    })
}

/// The published orientation rule (Eq. 16): the placement rotation [rad] about the table z that
/// puts the mean contour normal at 180 deg from robot x. `table_yaw` is the rotation of the
/// table frame about base z (normals are measured in the base). `None` without cutting points.
pub fn orientation_rule(points: &[ClPoint], mode: &dyn Fn(usize) -> Option<MillingMode>, table_yaw: f64) -> Option<f64> {
    let (sum, n) = contour_normals(points, mode).fold((0.0, 0usize), |(s, n), v| {
        let a = (v.y.atan2(v.x) + table_yaw).rem_euclid(TAU);
        (s + a, n + 1)
    });
    if n == 0 {
        return None;
    }
    let mean = sum / n as f64;
    let r = (PI - mean).rem_euclid(TAU);
    Some(if r > PI { r - TAU } else { r })
}

/// A placement candidate: where the part sits and how the tool is turned about its axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    /// Placement on the table.
    pub placement: Placement,
    /// Rotation about the tool axis [rad].
    pub tool_spin: f64,
}

/// Which statistic over the toolpath of the predicted deviation (magnitude by the problem's
/// metric) to minimize.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Objective {
    /// Maximum over cutting points.
    Max,
    /// Mean over cutting points.
    Mean,
}

/// Result of evaluating a candidate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluation {
    /// The candidate.
    pub candidate: Candidate,
    /// Feasible (all points reachable in limits, one branch, no singularity).
    pub feasible: bool,
    /// Why not, if infeasible.
    pub reason: Option<String>,
    /// Max deviation magnitude [m] over cutting points.
    pub max: f64,
    /// Mean deviation magnitude [m].
    pub mean: f64,
}

impl Evaluation {
    /// The objective value (infinite when infeasible).
    pub fn value(&self, objective: Objective) -> f64 {
        if !self.feasible {
            return f64::INFINITY;
        }
        match objective {
            Objective::Max => self.max,
            Objective::Mean => self.mean,
        }
    }
}

/// Search box of the placement (table frame) and the rotations.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlacementBounds {
    /// x range on the table [m].
    pub x: [f64; 2],
    /// y range on the table [m].
    pub y: [f64; 2],
    /// Part rotation range [rad].
    pub rotation: [f64; 2],
    /// Tool-spin range [rad].
    pub spin: [f64; 2],
}

/// Everything a placement evaluation needs besides the candidate.
#[derive(Debug, Clone, Copy)]
pub struct PlacementProblem<'a> {
    /// Robot.
    pub robot: &'a Robot,
    /// The cell as given (table, TCP, fixture height); placement and spin are replaced.
    pub cell: &'a Cell,
    /// The toolpath (part frame).
    pub points: &'a [ClPoint],
    /// Cutting models by operation.
    pub operations: &'a [Option<OperationForces>],
    /// IK branch settings, limit margin, singularity thresholds.
    pub path: &'a PathSettings,
    /// Which deviation the objective measures.
    pub metric: crate::deviation::ToleranceMetric,
    /// Radius of the table plate [m] (`None`: unknown, not checked).
    pub plate_radius: Option<f64>,
}

/// Whether every toolpath point of the part placed at `placement` lies on the table plate of
/// radius `radius` [m] (table frame xy, centre = rotation axis). Returns the index of the first
/// point off the plate.
pub fn on_plate(points: &[ClPoint], placement: &Placement, radius: f64) -> Result<(), usize> {
    let frame = placement.frame();
    let r2 = radius * radius;
    match points.iter().position(|p| {
        let q = frame.transform_point(&p.position);
        q.x * q.x + q.y * q.y > r2
    }) {
        Some(i) => Err(i),
        None => Ok(()),
    }
}

/// The largest distance [m] of a toolpath point of the part placed at `placement` from the
/// table's rotation axis (table frame xy): the radius of plate the footprint needs.
pub fn footprint_radius(points: &[ClPoint], placement: &Placement) -> f64 {
    let frame = placement.frame();
    points.iter().map(|p| frame.transform_point(&p.position).xy().norm()).fold(0.0, f64::max)
}

/// An upper bound of the distance of the tool centre point from the origin of joint 2 [m]: the
/// sum of the link offsets from joint 2 on, the flange and the TCP (triangle inequality), plus
/// the offset of joint 2 from axis 1. No tool point lies farther from axis 1.
pub fn reach_bound(robot: &Robot, tcp: &nalgebra::Isometry3<f64>) -> f64 {
    let links: f64 = robot.joints.iter().map(|j| j.origin.translation.vector.norm()).sum();
    links + robot.flange.translation.vector.norm() + tcp.translation.vector.norm()
}

/// The placement search box (table frame x, y) derived from the plate and the reach: the box
/// around the points of the plate disc (radius `plate_radius`, or the reach when unknown) whose
/// horizontal distance from robot axis 1 is within [`reach_bound`]. `None` when no point of the
/// plate is within reach.
pub fn derived_bounds(robot: &Robot, cell: &Cell, plate_radius: Option<f64>) -> Option<([f64; 2], [f64; 2])> {
    let reach = reach_bound(robot, &cell.tcp);
    let radius = plate_radius.unwrap_or(reach);
    let table = cell.table.frame();
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    // Polar samples of the disc (rings x rays), the rim included.
    const RINGS: usize = 24;
    const RAYS: usize = 96;
    for i in 0..=RINGS {
        let r = radius * i as f64 / RINGS as f64;
        for k in 0..RAYS {
            let a = TAU * k as f64 / RAYS as f64;
            let p = Vector3::new(r * a.cos(), r * a.sin(), 0.0);
            let b = table.transform_point(&p);
            if (b.x * b.x + b.y * b.y).sqrt() <= reach {
                lo = [lo[0].min(p.x), lo[1].min(p.y)];
                hi = [hi[0].max(p.x), hi[1].max(p.y)];
            }
        }
    }
    if lo[0] > hi[0] { None } else { Some(([lo[0], hi[0]], [lo[1], hi[1]])) }
}

/// Which bounds of the search box a candidate lies on (within 1 % of the range): "x min",
/// "x max", "y min", "y max", "tool spin min/max", and the rotation ends unless the rotation
/// range is a full turn (periodic, no edge).
pub fn on_search_edge(c: &Candidate, bounds: &PlacementBounds) -> Vec<&'static str> {
    let mut out = Vec::new();
    let mut check = |v: f64, r: [f64; 2], names: [&'static str; 2]| {
        let tol = 0.01 * (r[1] - r[0]);
        if r[1] - r[0] <= 0.0 {
            return;
        }
        if v <= r[0] + tol {
            out.push(names[0]);
        } else if v >= r[1] - tol {
            out.push(names[1]);
        }
    };
    check(c.placement.x, bounds.x, ["x min", "x max"]);
    check(c.placement.y, bounds.y, ["y min", "y max"]);
    if bounds.rotation[1] - bounds.rotation[0] < TAU - 1e-9 {
        check(c.placement.rotation, bounds.rotation, ["rotation min", "rotation max"]);
    }
    check(c.tool_spin, bounds.spin, ["tool spin min", "tool spin max"]);
    out
}

/// Predict the deviation of the toolpath for one candidate.
pub fn evaluate(problem: &PlacementProblem<'_>, candidate: &Candidate) -> Result<Evaluation, RobotError> {
    if let Some(radius) = problem.plate_radius {
        if let Err(i) = on_plate(problem.points, &candidate.placement, radius) {
            return Ok(Evaluation {
                candidate: *candidate,
                feasible: false,
                reason: Some(format!("point {i}: off the table plate ({:.0} mm diameter)", 2e3 * radius)),
                max: f64::INFINITY,
                mean: f64::INFINITY,
            });
        }
    }
    let cell = Cell { placement: candidate.placement, tool_spin: candidate.tool_spin, ..*problem.cell };
    let model = DeviationModel::new(problem.robot, &cell)?;
    let poses = poses_along_path(&model, problem.points, problem.path);
    let bad = poses.iter().position(|p| p.status != PointStatus::Ok);
    if let Some(i) = bad {
        let reason = format!("point {i}: {}", poses[i].status.as_str());
        return Ok(Evaluation {
            candidate: *candidate,
            feasible: false,
            reason: Some(reason),
            max: f64::INFINITY,
            mean: f64::INFINITY,
        });
    }
    if poses.windows(2).any(|w| w[0].configuration != w[1].configuration) {
        return Ok(Evaluation {
            candidate: *candidate,
            feasible: false,
            reason: Some("IK branch change".into()),
            max: f64::INFINITY,
            mean: f64::INFINITY,
        });
    }
    let d = deviations(&model, problem.points, &poses, problem.operations, &|_, _| {});
    let (mut max, mut sum, mut n) = (0.0f64, 0.0, 0usize);
    for p in d.iter().filter(|p| p.cutting) {
        let m = p.magnitude(problem.metric);
        max = max.max(m);
        sum += m;
        n += 1;
    }
    Ok(Evaluation { candidate: *candidate, feasible: true, reason: None, max, mean: if n > 0 { sum / n as f64 } else { 0.0 } })
}

/// The published placement: Eq. 16 rotation, position ranked by the stiffness maps over the
/// footprint among feasible candidates on a `steps x steps` grid of the bounds; the tool spin
/// is the cell's. Returns `None` when no candidate is feasible.
pub fn published_placement(
    problem: &PlacementProblem<'_>,
    bounds: &PlacementBounds,
    steps: usize,
    mode: &dyn Fn(usize) -> Option<MillingMode>,
) -> Result<Option<Evaluation>, RobotError> {
    let yaw = {
        let r = problem.cell.table.frame().r;
        r[(1, 0)].atan2(r[(0, 0)])
    };
    let rotation = orientation_rule(problem.points, mode, yaw).unwrap_or(0.0);
    let map = MapModel::new(problem.robot, problem.cell)?;
    let settings = MapSettings {
        force: crate::joint_compliance::EQ15_FORCE,
        limit_margin: problem.path.limit_margin,
        home: problem.path.home,
    };
    let mut best: Option<(f64, Candidate)> = None;
    let steps = steps.max(1);
    for i in 0..steps {
        for j in 0..steps {
            let t = |k: usize, r: [f64; 2]| {
                if steps == 1 { 0.5 * (r[0] + r[1]) } else { r[0] + (r[1] - r[0]) * k as f64 / (steps - 1) as f64 }
            };
            let placement = Placement { x: t(i, bounds.x), y: t(j, bounds.y), rotation, ..problem.cell.placement };
            // Footprint stiffness: Eq. 15 at the toolpath points (tool down), every k-th point.
            let frame = placement.frame();
            let stride = (problem.points.len() / 200).max(1);
            let mut sum = 0.0;
            let mut n = 0usize;
            let mut reachable = true;
            for p in problem.points.iter().step_by(stride).filter(|p| p.kind == MotionKind::Feed) {
                let pt = frame.transform_point(&p.position);
                let grid = MapGrid { min: pt, max: pt, spacing: 1.0 };
                let m = stiffness_map(&map, &grid, &settings, &|_, _| {});
                if m[0].status != MapStatus::Ok {
                    reachable = false;
                    break;
                }
                sum += m[0].stiffness.min();
                n += 1;
            }
            if !reachable || n == 0 {
                continue;
            }
            let score = sum / n as f64;
            let candidate = Candidate { placement, tool_spin: problem.cell.tool_spin };
            if best.is_none_or(|(s, _)| score > s) && evaluate(problem, &candidate)?.feasible {
                best = Some((score, candidate));
            }
        }
    }
    match best {
        Some((_, c)) => Ok(Some(evaluate(problem, &c)?)),
        None => Ok(None),
    }
}

/// Our placement optimization (module doc). `coarse` = grid steps per parameter of the global
/// stage (x, y, rotation, spin); `start` = extra starting candidates (e.g. the published one).
/// `progress(done, total)` reports evaluations.
pub fn optimize_placement(
    problem: &PlacementProblem<'_>,
    bounds: &PlacementBounds,
    objective: Objective,
    coarse: [usize; 4],
    start: &[Candidate],
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Option<Evaluation>, RobotError> {
    use rayon::prelude::*;
    // Coarse stage on a subsampled toolpath (<= 400 points).
    let stride = (problem.points.len() / 400).max(1);
    let sub: Vec<ClPoint> = problem.points.iter().step_by(stride).copied().collect();
    let coarse_problem = PlacementProblem { points: &sub, ..*problem };
    let lin = |r: [f64; 2], n: usize, k: usize| {
        if n <= 1 { 0.5 * (r[0] + r[1]) } else { r[0] + (r[1] - r[0]) * k as f64 / (n - 1) as f64 }
    };
    let mut grid = Vec::new();
    for i in 0..coarse[0].max(1) {
        for j in 0..coarse[1].max(1) {
            for k in 0..coarse[2].max(1) {
                for l in 0..coarse[3].max(1) {
                    grid.push(Candidate {
                        placement: Placement {
                            x: lin(bounds.x, coarse[0], i),
                            y: lin(bounds.y, coarse[1], j),
                            rotation: lin(bounds.rotation, coarse[2], k),
                            ..problem.cell.placement
                        },
                        tool_spin: lin(bounds.spin, coarse[3], l),
                    });
                }
            }
        }
    }
    let total = grid.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let mut scored: Vec<(f64, Candidate)> = grid
        .par_iter()
        .map(|c| {
            let v = evaluate(&coarse_problem, c).map(|e| e.value(objective)).unwrap_or(f64::INFINITY);
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(n, total);
            (v, *c)
        })
        .collect();
    scored.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut starts: Vec<Candidate> = scored.iter().filter(|s| s.0.is_finite()).take(3).map(|s| s.1).collect();
    starts.extend_from_slice(start);
    // Local compass search on the full toolpath from each start.
    let span = [
        bounds.x[1] - bounds.x[0],
        bounds.y[1] - bounds.y[0],
        bounds.rotation[1] - bounds.rotation[0],
        bounds.spin[1] - bounds.spin[0],
    ];
    let clamp = |c: &Candidate| Candidate {
        placement: Placement {
            x: c.placement.x.clamp(bounds.x[0], bounds.x[1]),
            y: c.placement.y.clamp(bounds.y[0], bounds.y[1]),
            rotation: c.placement.rotation.clamp(bounds.rotation[0], bounds.rotation[1]),
            ..c.placement
        },
        tool_spin: c.tool_spin.clamp(bounds.spin[0], bounds.spin[1]),
    };
    let results: Vec<Evaluation> = starts
        .par_iter()
        .filter_map(|s| {
            let mut best = evaluate(problem, s).ok()?;
            let mut step: [f64; 4] = std::array::from_fn(|i| span[i] / (2.0 * coarse[i].max(2) as f64));
            for _ in 0..200 {
                if step.iter().zip(&span).all(|(s, w)| *s <= 1e-3 * w.max(1e-9)) {
                    break;
                }
                let mut improved = false;
                for dim in 0..4 {
                    if span[dim] <= 0.0 {
                        continue;
                    }
                    for sign in [1.0, -1.0] {
                        let mut c = best.candidate;
                        let d = sign * step[dim];
                        match dim {
                            0 => c.placement.x += d,
                            1 => c.placement.y += d,
                            2 => c.placement.rotation += d,
                            _ => c.tool_spin += d,
                        }
                        let c = clamp(&c);
                        if let Ok(e) = evaluate(problem, &c) {
                            if e.value(objective) < best.value(objective) {
                                best = e;
                                improved = true;
                                break;
                            }
                        }
                    }
                }
                if !improved {
                    for s in step.iter_mut() {
                        *s *= 0.5;
                    }
                }
            }
            Some(best)
        })
        .collect();
    Ok(results.into_iter().filter(|e| e.feasible).min_by(|a, b| a.value(objective).total_cmp(&b.value(objective))))
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use nalgebra::Unit;

    fn pt(feed_direction: Vector3<f64>) -> ClPoint {
        ClPoint {
            position: Vector3::zeros(),
            tool_axis: Unit::new_normalize(Vector3::z()),
            tool_x: None,
            feed_direction,
            feed: 0.01,
            kind: MotionKind::Feed,
            motion: 0,
            line: 1,
            operation: 0,
            arc_length: 0.0,
        }
    }

    #[test]
    fn eq16_straight_pass_and_closed_contours() {
        let climb = |_: usize| Some(MillingMode::Down);
        let conventional = |_: usize| Some(MillingMode::Up);
        // Climb pass along +x: wall on the right (-y), outward normal +y: 90 deg -> rotate by 90.
        let r = orientation_rule(&[pt(Vector3::x())], &climb, 0.0).unwrap();
        assert!((r - PI / 2.0).abs() < 1e-12, "{r}");
        // After the rotation the normal points along -x (180 deg): loads along robot x.
        let n = nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), r) * Vector3::y();
        assert!((n - (-Vector3::x())).norm() < 1e-12);
        // Conventional milling the same pass: normal -y (270 deg) -> -90 deg (clockwise).
        let r = orientation_rule(&[pt(Vector3::x())], &conventional, 0.0).unwrap();
        assert!((r + PI / 2.0).abs() < 1e-12, "{r}");
        // Normals at 269.9 deg on average give the published "89.9 deg clockwise".
        let a = 269.9f64.to_radians();
        let f = Vector3::new(a.sin(), -a.cos(), 0.0); // climb normal = z x f = (cos a, sin a)
        let r = orientation_rule(&[pt(f)], &climb, 0.0).unwrap();
        assert!((r.to_degrees() + 89.9).abs() < 1e-9, "{}", r.to_degrees());
        // A table turned by 30 deg shifts the measured angles.
        let r30 = orientation_rule(&[pt(Vector3::x())], &climb, 30f64.to_radians()).unwrap();
        assert!((r30.to_degrees() - 60.0).abs() < 1e-9);
        // A full circle: uniform normals, mean 180 -> no rotation.
        let pts: Vec<ClPoint> = (0..360)
            .map(|i| {
                let t = (i as f64 + 0.5).to_radians();
                pt(Vector3::new(-t.sin(), t.cos(), 0.0))
            })
            .collect();
        let r = orientation_rule(&pts, &climb, 0.0).unwrap();
        assert!(r.abs() < 1e-9, "{r}");
        assert!(orientation_rule(&[], &climb, 0.0).is_none());
    }

    #[test]
    fn optimizer_is_at_least_as_good_as_the_published_rule() {
        use crate::milling_forces::{CuttingConditions, Material, Tool, force_history};
        use crate::robot::Joints;
        use crate::toolpath::{PathVertex, resample};
        let robot = Robot::gp225();
        let cell = Cell::default_demo();
        let v = |x: f64, y: f64, kind: MotionKind| PathVertex {
            position: Vector3::new(x, y, 0.0),
            tool_axis: Vector3::z_axis(),
            tool_x: None,
            feed: 0.033,
            kind,
            motion: 0,
            line: 1,
        };
        // An L-shaped finishing contour: 120 mm along y, 80 mm along -x.
        let points = resample(
            &[v(0.0, -0.06, MotionKind::Rapid), v(0.0, 0.06, MotionKind::Feed), v(-0.08, 0.06, MotionKind::Feed)],
            0.004,
            0,
        );
        let cond = CuttingConditions {
            tool: Tool::r390_016(),
            material: Material::preset("al7075-t6").unwrap(),
            engagement: crate::milling_forces::Engagement { axial_depth: 0.01, radial_depth: 0.001, mode: MillingMode::Down },
            feed_per_tooth: 0.09e-3,
        };
        let ops = vec![Some(OperationForces { history: force_history(&cond, 16, 4), spindle_rpm: 11000.0, teeth: 2 })];
        let path = PathSettings {
            home: Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians()),
            ..Default::default()
        };
        let problem = PlacementProblem {
            robot: &robot,
            cell: &cell,
            points: &points,
            operations: &ops,
            path: &path,
            metric: crate::deviation::ToleranceMetric::PeriodMean,
            plate_radius: None,
        };
        let bounds = PlacementBounds { x: [-0.3, 0.3], y: [-0.3, 0.3], rotation: [-PI, PI], spin: [-0.5, 0.5] };
        let climb = |_: usize| Some(MillingMode::Down);
        let published = published_placement(&problem, &bounds, 3, &climb).unwrap().expect("a feasible published placement");
        assert!(published.feasible);
        let ours = optimize_placement(&problem, &bounds, Objective::Max, [3, 3, 4, 2], &[published.candidate], &|_, _| {})
            .unwrap()
            .unwrap();
        assert!(ours.feasible);
        assert!(ours.max <= published.max, "ours {} vs published {}", ours.max, published.max);
        // The objective is the model itself: re-evaluating the optimum gives the same value.
        let again = evaluate(&problem, &ours.candidate).unwrap();
        assert!((again.max - ours.max).abs() < 1e-15);
        // An unreachable placement is infeasible, with a reason.
        let far = Candidate { placement: Placement { x: 3.0, ..Placement::default() }, tool_spin: 0.0 };
        let e = evaluate(&problem, &far).unwrap();
        assert!(!e.feasible && e.reason.is_some() && e.value(Objective::Mean).is_infinite());
        // On a 400 mm plate the footprint (120 x 80 mm L from the part origin) must stay inside a
        // 200 mm radius: the optimum obeys it, and a placement hanging over the rim is infeasible.
        let plated = PlacementProblem { plate_radius: Some(0.2), ..problem };
        let ours = optimize_placement(&plated, &bounds, Objective::Max, [3, 3, 4, 2], &[], &|_, _| {}).unwrap().unwrap();
        assert!(on_plate(&points, &ours.candidate.placement, 0.2).is_ok(), "{:?}", ours.candidate);
        let over = Candidate { placement: Placement { x: 0.25, ..cell.placement }, tool_spin: 0.0 };
        let e = evaluate(&plated, &over).unwrap();
        assert!(!e.feasible && e.reason.as_deref().is_some_and(|r| r.contains("off the table plate")), "{:?}", e.reason);
    }

    /// The plate test is exact on a hand-made footprint; the derived box is the plate's box when
    /// the plate is within reach, shrinks to the part of the plate within reach, and is None for a
    /// table out of reach; the edge test flags the bounds a result sits on.
    #[test]
    fn plate_footprint_derived_bounds_and_search_edges() {
        let square: Vec<ClPoint> = [(0.1, 0.1), (-0.1, 0.1), (-0.1, -0.1), (0.1, -0.1)]
            .iter()
            .map(|&(x, y)| ClPoint { position: Vector3::new(x, y, 0.0), ..pt(Vector3::x()) })
            .collect();
        // Corners at 141.4 mm from the part origin.
        assert!(on_plate(&square, &Placement::default(), 0.1415).is_ok());
        assert_eq!(on_plate(&square, &Placement::default(), 0.1413), Err(0));
        // Shifted by 50 mm in x: the +x corners are at hypot(150, 100) = 180.3 mm.
        let shifted = Placement { x: 0.05, ..Placement::default() };
        assert!(on_plate(&square, &shifted, 0.181).is_ok() && on_plate(&square, &shifted, 0.180).is_err());
        // Rotating a square by 45 deg about its centre keeps it within the same circle.
        let turned = Placement { rotation: PI / 4.0, ..Placement::default() };
        assert!(on_plate(&square, &turned, 0.1415).is_ok());
        assert!((footprint_radius(&square, &shifted) - 0.15f64.hypot(0.1)).abs() < 1e-12);

        let robot = Robot::gp225();
        let cell = Cell::default_demo();
        let reach = reach_bound(&robot, &cell.tcp);
        assert!(reach > 2.5 && reach < 5.0, "{reach}");
        let (x, y) = derived_bounds(&robot, &cell, Some(0.5)).unwrap();
        assert!((x[0] + 0.5).abs() < 1e-9 && (x[1] - 0.5).abs() < 1e-9 && (y[0] + 0.5).abs() < 1e-9 && (y[1] - 0.5).abs() < 1e-9);
        // The table centre just at the reach: only the near half of the plate is within reach.
        let mut edge = cell;
        edge.table = crate::cell::RotaryTable::level_at(reach, 0.0, 0.65);
        let (x, _) = derived_bounds(&robot, &edge, Some(0.5)).unwrap();
        assert!((x[0] + 0.5).abs() < 1e-9 && x[1].abs() < 0.03, "{x:?}");
        let mut far = cell;
        far.table = crate::cell::RotaryTable::level_at(reach + 1.0, 0.0, 0.65);
        assert!(derived_bounds(&robot, &far, Some(0.5)).is_none());

        let b = PlacementBounds { x: [-0.3, 0.3], y: [-0.3, 0.3], rotation: [-PI, PI], spin: [-0.5, 0.5] };
        let c = |x: f64, y: f64, rotation: f64, spin: f64| Candidate {
            placement: Placement { x, y, rotation, ..Placement::default() },
            tool_spin: spin,
        };
        assert!(on_search_edge(&c(0.0, 0.0, PI, 0.0), &b).is_empty(), "a full rotation range has no edge");
        assert_eq!(on_search_edge(&c(0.3, -0.299, 0.0, 0.5), &b), vec!["x max", "y min", "tool spin max"]);
        let half = PlacementBounds { rotation: [0.0, 1.0], ..b };
        assert_eq!(on_search_edge(&c(0.1, 0.0, 0.0, 0.0), &half), vec!["rotation min"]);
    }
}
