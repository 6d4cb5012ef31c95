//! Deflection compensation (`docs/model.md` section 7): a mirrored toolpath whose commanded
//! points `p_c` make the deflected tool land on the nominal path,
//! `p_c + d(p_c) = p_nominal`, solved by the fixed-point iteration
//! `p_c^{k+1} = p_nominal - d(p_c^k)` (d = period-mean quasi-static deviation in the part frame,
//! Eq. 10-11 with `FK(q + dtheta)`; it varies slowly with the pose, so the map is a contraction).
//! The ripple about the mean cannot be compensated by a path and stays in the residual
//! prediction of the peaks. Units: m.

use crate::deviation::PointDeviation;
use crate::quasi_static::{DeviationModel, OperationForces, PathSettings, deviations, poses_along_path};
use crate::toolpath::ClPoint;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A compensated toolpath.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Compensation {
    /// Commanded points (part frame).
    pub points: Vec<ClPoint>,
    /// Iterations used.
    pub iterations: usize,
    /// Whether the largest update fell below the tolerance.
    pub converged: bool,
    /// Predicted deviations when the commanded path is run.
    pub predicted: Vec<PointDeviation>,
    /// Residual of the mean position `|p_c + d(p_c) - p_nominal|` per point [m] (NaN where no
    /// deviation could be computed).
    pub residual: Vec<f64>,
}

impl Compensation {
    /// Largest residual [m] over points with a prediction.
    pub fn max_residual(&self) -> f64 {
        self.residual.iter().filter(|r| r.is_finite()).fold(0.0, |a: f64, &b| a.max(b))
    }
}

/// Compensate `points` iteratively until the largest update is below `tolerance` [m] or
/// `max_iterations` is reached.
pub fn compensate(
    model: &DeviationModel,
    points: &[ClPoint],
    settings: &PathSettings,
    operations: &[Option<OperationForces>],
    tolerance: f64,
    max_iterations: usize,
) -> Compensation {
    let nominal: Vec<Vector3<f64>> = points.iter().map(|p| p.position).collect();
    let mut commanded = points.to_vec();
    let mut iterations = 0;
    let mut converged = false;
    for _ in 0..max_iterations.max(1) {
        let poses = poses_along_path(model, &commanded, settings);
        let predicted = deviations(model, &commanded, &poses, operations, &|_, _| {});
        iterations += 1;
        let mut largest: f64 = 0.0;
        for ((c, d), n) in commanded.iter_mut().zip(&predicted).zip(&nominal) {
            if !d.status.has_deviation() {
                continue;
            }
            let next = n - d.deviation_part.mean;
            largest = largest.max((next - c.position).norm());
            c.position = next;
        }
        if largest < tolerance {
            converged = true;
            break;
        }
    }
    // Prediction of the final commanded path.
    let poses = poses_along_path(model, &commanded, settings);
    let predicted = deviations(model, &commanded, &poses, operations, &|_, _| {});
    let residual = commanded
        .iter()
        .zip(&predicted)
        .zip(&nominal)
        .map(|((c, d), n)| if d.status.has_deviation() { (c.position + d.deviation_part.mean - n).norm() } else { f64::NAN })
        .collect();
    Compensation { points: commanded, iterations, converged, predicted, residual }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::cell::Cell;
    use crate::milling_forces::{CuttingConditions, Engagement, Material, MillingMode, Tool, force_history};
    use crate::robot::{Joints, Robot};
    use crate::toolpath::{MotionKind, PathVertex, resample};

    #[test]
    fn compensated_path_lands_on_the_nominal_path() {
        let robot = Robot::gp225();
        let cell = Cell::default_demo();
        let model = DeviationModel::new(&robot, &cell).unwrap();
        let v = |x: f64, y: f64, kind: MotionKind| PathVertex {
            position: Vector3::new(x, y, 0.0),
            tool_axis: Vector3::z_axis(),
            tool_x: None,
            feed: 0.033,
            kind,
            motion: 0,
            line: 1,
        };
        let points =
            resample(&[v(0.0, -0.1, MotionKind::Rapid), v(0.0, 0.1, MotionKind::Feed), v(-0.1, 0.1, MotionKind::Feed)], 0.005, 0);
        let cond = CuttingConditions {
            tool: Tool::r390_016(),
            material: Material::preset("al7075-t6").unwrap(),
            engagement: Engagement { axial_depth: 0.01, radial_depth: 0.002, mode: MillingMode::Down },
            feed_per_tooth: 0.09e-3,
        };
        let ops = vec![Some(OperationForces { history: force_history(&cond, 16, 4), spindle_rpm: 11000.0, teeth: 2 })];
        let settings = PathSettings {
            home: Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians()),
            ..Default::default()
        };
        let c = compensate(&model, &points, &settings, &ops, 1e-9, 30);
        assert!(c.converged, "{} iterations", c.iterations);
        assert!(c.iterations < 30);
        // Independent check: simulate the commanded path from scratch; mean tool positions hit
        // the nominal points.
        let poses = poses_along_path(&model, &c.points, &settings);
        let d = deviations(&model, &c.points, &poses, &ops, &|_, _| {});
        let before = {
            let poses0 = poses_along_path(&model, &points, &settings);
            deviations(&model, &points, &poses0, &ops, &|_, _| {})
        };
        let max_before = before.iter().filter(|p| p.cutting).map(|p| p.deviation_part.mean.norm()).fold(0.0, f64::max);
        assert!(max_before > 1e-4, "there is something to compensate: {max_before}");
        for ((cp, dp), n) in c.points.iter().zip(&d).zip(&points) {
            assert!((cp.position + dp.deviation_part.mean - n.position).norm() < 1e-8);
        }
        assert!(c.max_residual() < 1e-8);
        // Rapid points carry no force: unchanged.
        assert_eq!(c.points[0].position, points[0].position);
    }
}
