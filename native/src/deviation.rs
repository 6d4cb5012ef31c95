//! Result types of the quasi-static deviation analysis (see `deviation.rs`).
//! Units: metres, newtons, radians.

use crate::robot::Joints;
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// Arm configuration of an inverse-kinematics solution (`docs/model.md` section 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct Configuration {
    /// Wrist centre behind the first axis (relative to the arm's forward direction).
    pub back: bool,
    /// Elbow below the line from the shoulder (axis 2) to the wrist centre.
    pub elbow_down: bool,
    /// Wrist flipped: controller q5 > 0 (robomach's convention; the natural tool-down pose of
    /// the GP225, B = -60 deg, is "noflip"). Program readers map controller flags onto this.
    pub flip: bool,
}

impl Configuration {
    /// Short label, e.g. "front/up/noflip".
    pub fn label(&self) -> String {
        format!(
            "{}/{}/{}",
            if self.back { "back" } else { "front" },
            if self.elbow_down { "down" } else { "up" },
            if self.flip { "flip" } else { "noflip" }
        )
    }
}

/// How close a pose is to the three singularities of a 6R spherical-wrist arm.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct SingularityProximity {
    /// Wrist: angle between the axes of joints 4 and 6 [rad] (0 = singular).
    pub wrist: f64,
    /// Elbow: distance of the elbow angle from full stretch or fold [rad] (0 = singular).
    pub elbow: f64,
    /// Shoulder: distance of the wrist centre from the plane of axis 1 that makes it singular [m].
    pub shoulder: f64,
}

/// Status of one toolpath point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum PointStatus {
    /// Reachable, inside limits, away from singularities.
    Ok,
    /// Reachable and inside limits but within the singularity thresholds (deviation computed).
    NearSingularity,
    /// IK solutions exist but none lies inside the joint limits (margin included).
    OutOfLimits,
    /// No IK solution: outside the workspace.
    Unreachable,
}

impl PointStatus {
    /// Whether a deviation was computed for the point.
    pub fn has_deviation(self) -> bool {
        matches!(self, PointStatus::Ok | PointStatus::NearSingularity)
    }
    /// Lower-case name as used in files.
    pub fn as_str(self) -> &'static str {
        match self {
            PointStatus::Ok => "ok",
            PointStatus::NearSingularity => "near_singularity",
            PointStatus::OutOfLimits => "out_of_limits",
            PointStatus::Unreachable => "unreachable",
        }
    }
}

/// Mean and peak of a vector quantity over one tooth period, per axis.
/// `peak` holds, per axis, the signed sample of largest magnitude (quasi-static upper bound).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct PeriodStats {
    /// Period mean per axis.
    pub mean: Vector3<f64>,
    /// Signed value of largest magnitude per axis over the period.
    pub peak: Vector3<f64>,
}

/// Quasi-static prediction at one toolpath point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PointDeviation {
    /// Point index in the toolpath.
    pub index: usize,
    /// Operation index.
    pub operation: usize,
    /// Source motion index.
    pub motion: usize,
    /// Source line (1-based).
    pub line: usize,
    /// Whether the tool cuts here (feed move with engagement).
    pub cutting: bool,
    /// Nominal tool tip in the workpiece frame [m].
    pub position_part: Vector3<f64>,
    /// Nominal tool tip in the robot base frame [m].
    pub position_base: Vector3<f64>,
    /// Status.
    pub status: PointStatus,
    /// Controller joint values [rad] (NaN when unreachable).
    pub q: Joints,
    /// IK configuration (meaningful when reachable).
    pub configuration: Configuration,
    /// Singularity proximity (meaningful when reachable).
    pub singularity: SingularityProximity,
    /// Cutting force on the tool in the robot base [N].
    pub force_base: PeriodStats,
    /// Tool tip deviation in the robot base [m] (exact deformed pose FK(q + dtheta) - FK(q)).
    pub deviation_base: PeriodStats,
    /// Tool tip deviation in the workpiece frame [m].
    pub deviation_part: PeriodStats,
    /// Largest deviation magnitude over the period [m] (quasi-static upper bound).
    pub peak_norm: f64,
    /// Surface location error normal to the feed [m]: the wall-normal displacement of the
    /// cutting edge when it generates the wall, positive = overcut (into the wall).
    /// Largest-magnitude value over the axial depth of cut (quasi-static: instantaneous force).
    pub surface_location_error: f64,
    /// Period-mean tool-tip deviation along the same wall normal [m], positive = overcut: what
    /// the wall sees when the arm follows the mean force (modes far below tooth passing).
    pub wall_normal_mean: f64,
}

/// Max and mean of the per-point deviations over all computed cutting points, per axis. Each
/// row of the headline table has one definition: the period peak (`max_abs` per axis with
/// `max_peak_norm`), the period mean (`max_mean_abs` with `max_norm`) and the mean over points
/// of the period mean (`mean_abs` with `mean_norm`); in each row the magnitude is at least every
/// component.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct AxisSummary {
    /// Maximum over points of |peak| per axis [m] (quasi-static upper bound).
    pub max_abs: Vector3<f64>,
    /// Mean over points of |period mean| per axis [m].
    pub mean_abs: Vector3<f64>,
    /// Maximum over points of the period-mean deviation magnitude [m].
    pub max_norm: f64,
    /// Mean over points of the period-mean deviation magnitude [m].
    pub mean_norm: f64,
    /// Maximum over points of |period mean| per axis [m].
    #[serde(default)]
    pub max_mean_abs: Vector3<f64>,
    /// Maximum over points of the peak of |d| over the period [m] (the same in every frame).
    #[serde(default)]
    pub max_peak_norm: f64,
}

/// Summary of a deviation run (the paper-style table). The statistics are taken over the
/// `evaluated` cutting points; they are NaN ("not available") when no cutting point has a
/// deviation, never 0.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct DeviationSummary {
    /// Number of toolpath points.
    pub points: usize,
    /// Points where the tool cuts.
    pub cutting_points: usize,
    /// Points with status Ok.
    pub ok: usize,
    /// Points near a singularity.
    pub near_singularity: usize,
    /// Points with no IK solution inside the limits.
    pub out_of_limits: usize,
    /// Points with no IK solution.
    pub unreachable: usize,
    /// Cutting points with a deviation (status ok or near a singularity): the points every
    /// statistic below is taken over. The other cutting points are left out of them.
    #[serde(default)]
    pub evaluated: usize,
    /// Cutting points left out of the statistics because no IK solution exists.
    #[serde(default)]
    pub cutting_unreachable: usize,
    /// Cutting points left out of the statistics because no IK solution lies inside the limits.
    #[serde(default)]
    pub cutting_out_of_limits: usize,
    /// Cutting points whose period-mean deviation magnitude exceeds the tolerance.
    pub above_tolerance: usize,
    /// Deviation in the robot base.
    pub base: AxisSummary,
    /// Deviation in the workpiece frame.
    pub part: AxisSummary,
    /// Max |surface location error| over cutting points [m].
    pub sle_max_abs: f64,
    /// Mean |surface location error| over cutting points [m].
    pub sle_mean_abs: f64,
}

impl DeviationSummary {
    /// Points (cutting or not) the robot cannot follow as planned: unreachable, out of the
    /// joint limits or near a singularity. A plan with any is infeasible.
    pub fn infeasible(&self) -> usize {
        self.unreachable + self.out_of_limits + self.near_singularity
    }
    /// Cutting points left out of the statistics (no deviation computed).
    pub fn left_out(&self) -> usize {
        self.cutting_points.saturating_sub(self.evaluated)
    }
}

/// Which deviation a tolerance is checked against.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
pub enum ToleranceMetric {
    /// The period-mean deviation magnitude: what the arm does, since its modes lie far below
    /// the tooth-passing frequency (`docs/model.md` section 4). The default.
    #[default]
    PeriodMean,
    /// The largest deviation magnitude over the tooth period (quasi-static upper bound; what a
    /// purely quasi-static model such as the published one checks).
    PeriodPeak,
}

impl PointDeviation {
    /// The deviation magnitude [m] a tolerance is checked against (NaN without a deviation).
    pub fn magnitude(&self, metric: ToleranceMetric) -> f64 {
        match metric {
            ToleranceMetric::PeriodMean => self.deviation_base.mean.norm(),
            ToleranceMetric::PeriodPeak => self.peak_norm,
        }
    }
}
