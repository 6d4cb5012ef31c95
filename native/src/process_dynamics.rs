//! Process dynamics along a toolpath (issue 6, "Process simulation in time"): the milling force at
//! tooth-passing resolution applied at the tool of the robot's [`LinearizedModel`], the model
//! following the pose along the path, and per-point deviation statistics in the same
//! [`PointDeviation`] records the quasi-static model returns (so the two sit side by side in the
//! outputs and [`crate::quasi_static::summarize`] applies to both). SI units: m, N, rad, s.
//!
//! Stages (as in `quasi_static`): toolpath -> poses ([`crate::quasi_static::poses_along_path`])
//! -> quasi-static records ([`crate::quasi_static::deviations`], which also carry the forces) ->
//! here, either
//! - [`simulate_process`]: one continuous time integration (`time_integration`) over the whole
//!   path. Time step `h = T_tooth / N` with `N` the samples of the operation's force history, so
//!   every step gets the exact step average of the cutting force (the history's cell averages,
//!   rotated from the cutting frame of the point to the robot base, at the point's feed per
//!   tooth). Point `i` owns the steps of the segment that ends at it (travel time
//!   `|p_i - p_{i-1}| / feed_i`, rapids at `rapid_speed`, at least one tooth period), under its
//!   force and pose; its statistics (mean, signed peak, peak norm, wall-normal values) come from
//!   the deviation at those step ends.
//! - [`harmonic_process`]: the periodic steady state per point (`harmonic_response`), in parallel:
//!   no transients, much faster.
//!
//! **Pose updates** (the documented choice): the tool map `D(q)` (the Jacobian, cheap) is updated
//! at every point without re-discretizing; `M(q)` (and the controller terms) are re-discretized
//! only when a joint has moved more than `rediscretize_joint_change` [rad] since the last
//! discretization, carrying the state `(u, u')` over (the coordinates keep their meaning). The
//! error is that of using `M` of a pose up to that far away: `dM/dq` is of the order of `M` per
//! radian, so it scales the modal frequencies by about `threshold / 2` relative (1 mrad:
//! 5e-4 relative on the arm modes) and leaves the mean deviation (the static response, from `D` and
//! `K` only) exact. The test `pose_updates_follow_the_path` bounds it against re-discretizing
//! at every point.
//!
//! **Flexible links** ([`ProcessSettings::modal_cutoff_hz`]): the model (66 and more coordinates)
//! is integrated in its modes below the cut-off plus the residual flexibility of the others
//! ([`ModalIntegrator`], mode-acceleration method), re-computed at every re-discretization. Its
//! rebuild and eigen-solution cost about a millisecond, so the builder says it is not a
//! per-point update ([`ModelAtPose::cheap_update`]); in between, the modes and the tool map stay
//! those of the discretization pose and the residual is set at every point so that the static
//! tool compliance is the exact one of the point's pose ([`ModelAtPose::static_tool_compliance`],
//! closed form). The distal-interface coordinates of the links are absolute (base axes), so the
//! state is carried to a new pose by keeping each link's deformation
//! ([`ModelAtPose::carry_state`]). Test `modal_truncation_along_the_path_agrees_with_the_full_flexible_model`:
//! modes <= 1 kHz vs the full model, both re-discretized at every point, 3e-5 (mean) and 2e-5
//! (peak) relative; at 2 mrad (the flexible default of the job file, the benchmark's setting)
//! 7e-4 and 1.2e-3, against the rigid-link model's own 4.5e-4 and 4e-4 at 2 mrad.
//!
//! Differences from the quasi-static record: the deviation is the linear `d = D u` at the tool tip
//! (the quasi-static model uses the exact deformed pose `FK(q + dtheta)`; they differ in second
//! order of the deflection), and the surface location error is the tip's wall-normal
//! displacement at the wall-generating samples (tool rotation is not in `D`).

use crate::deviation::{PeriodStats, PointDeviation};
use crate::frequency_response::ReceptanceWorkspace;
use crate::harmonic_response::{HarmonicWorkspace, harmonics_for, model_periodic_response};
use crate::linearized_model::LinearizedModel;
use crate::multibody_assembly::RigidLinkAssembly;
use crate::quasi_static::{DeviationModel, OperationForces, PathPose};
use crate::robot::Joints;
use crate::time_integration::{IntegrationError, Integrator, ModalIntegrator, Scheme};
use crate::toolpath::{ClPoint, MotionKind};
use nalgebra::{DVector, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Anything that gives the robot's linear model at a configuration (rigid-link assembly,
/// flexible-link assembly, ...).
pub trait ModelAtPose: Sync {
    /// A new model at controller joint values `q` [rad].
    fn model_at(&self, q: &Joints) -> LinearizedModel;
    /// Rewrite `model` (from [`ModelAtPose::model_at`]) for `q`, without allocating.
    fn update(&self, q: &Joints, model: &mut LinearizedModel);
    /// Whether [`ModelAtPose::update`] is cheap enough for every toolpath point (otherwise the
    /// model is rebuilt only at re-discretizations). Default: true.
    fn cheap_update(&self) -> bool {
        true
    }
    /// The exact static tool compliance `D K^-1 D^T` [m/N] at `q`, if the builder has a fast
    /// closed form (used to keep the modal time simulation's static response exact at every
    /// point). Default: none.
    fn static_tool_compliance(&self, _q: &Joints) -> Option<nalgebra::Matrix3<f64>> {
        None
    }
    /// Re-express a state vector (displacements or velocities) of the model at `from` in the
    /// coordinates of the model at `to`, keeping its physical meaning. Default: the identity
    /// (coordinates that do not depend on the pose, e.g. joint deflections).
    fn carry_state(&self, _from: &Joints, _to: &Joints, _x: &mut DVector<f64>) {}
}

impl ModelAtPose for RigidLinkAssembly {
    fn model_at(&self, q: &Joints) -> LinearizedModel {
        RigidLinkAssembly::model_at(self, q)
    }
    fn update(&self, q: &Joints, model: &mut LinearizedModel) {
        RigidLinkAssembly::update(self, q, model)
    }
}

impl ModelAtPose for crate::multibody_assembly::FlexibleLinkAssembly {
    fn model_at(&self, q: &Joints) -> LinearizedModel {
        crate::multibody_assembly::FlexibleLinkAssembly::model_at(self, q)
    }
    /// Rebuilds the model (the flexible assembly has no in-place update).
    fn update(&self, q: &Joints, model: &mut LinearizedModel) {
        *model = crate::multibody_assembly::FlexibleLinkAssembly::model_at(self, q);
    }
    /// The rebuild costs about as much as a modal re-discretization: only at re-discretizations.
    fn cheap_update(&self) -> bool {
        false
    }
    fn static_tool_compliance(&self, q: &Joints) -> Option<nalgebra::Matrix3<f64>> {
        Some(crate::multibody_assembly::FlexibleLinkAssembly::static_tool_compliance(self, q))
    }
    fn carry_state(&self, from: &Joints, to: &Joints, x: &mut DVector<f64>) {
        crate::multibody_assembly::FlexibleLinkAssembly::carry_state(self, from, to, x)
    }
}

/// Settings of the process simulation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProcessSettings {
    /// Integration scheme (time simulation).
    pub scheme: Scheme,
    /// Re-discretize M(q) when a joint moved more than this since the last discretization [rad].
    pub rediscretize_joint_change: f64,
    /// Speed of rapid moves [m/s] (their duration; no cutting force).
    pub rapid_speed: f64,
    /// Harmonics of the frequency-domain path (`None`: [`harmonics_for`] the history length).
    pub harmonics: Option<usize>,
    /// Record the tool deviation every this many steps into the history (0 = no history).
    pub record_every: usize,
    /// Time simulation in the modes below this frequency [Hz] plus the residual flexibility of
    /// the others ([`ModalIntegrator`], re-computed at every re-discretization); `None`: the full
    /// model. For flexible-link models (hundreds of link-mode states far above the tooth-passing
    /// excitation's response band) this is the fast path; see the module doc.
    #[serde(default)]
    pub modal_cutoff_hz: Option<f64>,
}

impl Default for ProcessSettings {
    fn default() -> Self {
        ProcessSettings {
            scheme: Scheme::ExactTransition,
            rediscretize_joint_change: 1e-3,
            rapid_speed: 0.5,
            harmonics: None,
            record_every: 0,
            modal_cutoff_hz: None,
        }
    }
}

/// One recorded sample of the tool deviation over time.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DeviationSample {
    /// Time from the start of the path [s].
    pub time: f64,
    /// Toolpath point whose segment is being run.
    pub point: usize,
    /// Tool deviation in the robot base [m].
    pub deviation: Vector3<f64>,
}

/// The time-simulation result.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcessResult {
    /// Per-point records: the quasi-static records with the deviation fields replaced by the
    /// dynamic ones (forces, poses, status unchanged).
    pub points: Vec<PointDeviation>,
    /// The recorded deviation history (see [`ProcessSettings::record_every`]).
    pub history: Vec<DeviationSample>,
    /// Time steps run.
    pub steps: usize,
    /// Simulated process time [s].
    pub duration: f64,
    /// Number of discretizations (including the first).
    pub discretizations: usize,
}

/// Why a process simulation failed.
#[derive(Debug, Clone, PartialEq)]
pub enum ProcessError {
    /// Discretizing the model at a pose failed.
    Integration { point: usize, error: IntegrationError },
    /// The frequency-domain response failed at a point.
    Harmonic { point: usize, error: String },
    /// Inputs of different lengths.
    Lengths(String),
}

impl std::fmt::Display for ProcessError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Integration { point, error } => write!(f, "toolpath point {point}: {error}"),
            Self::Harmonic { point, error } => write!(f, "toolpath point {point}: {error}"),
            Self::Lengths(s) => f.write_str(s),
        }
    }
}

impl std::error::Error for ProcessError {}

/// The discretized model along the path: the full model or its modal truncation.
#[derive(Debug, Clone)]
enum Stepper {
    Full(Box<Integrator>),
    Modal(Box<ModalIntegrator>),
}

impl Stepper {
    fn new(lin: &LinearizedModel, h: f64, settings: &ProcessSettings) -> Result<Self, IntegrationError> {
        Ok(match settings.modal_cutoff_hz {
            None => Stepper::Full(Box::new(Integrator::new(lin, h, settings.scheme)?)),
            Some(cut) => Stepper::Modal(Box::new(ModalIntegrator::new(lin, cut, h, settings.scheme)?)),
        })
    }
    /// Re-discretize at `lin` (step `h`, pose `to`), carrying the physical state over from the
    /// coordinates of pose `from` (`u`, `v`: scratch).
    fn rediscretize(
        &mut self,
        lin: &LinearizedModel,
        h: f64,
        settings: &ProcessSettings,
        (builder, from, to): (&impl ModelAtPose, &Joints, &Joints),
        u: &mut DVector<f64>,
        v: &mut DVector<f64>,
    ) -> Result<(), IntegrationError> {
        self.state(u, v);
        builder.carry_state(from, to, u);
        builder.carry_state(from, to, v);
        *self = Stepper::new(lin, h, settings)?;
        self.set_state(u, v);
        Ok(())
    }
    #[inline]
    fn step(&mut self, f: &Vector3<f64>) {
        match self {
            Stepper::Full(i) => i.step(f),
            Stepper::Modal(i) => i.step(f),
        }
    }
    #[inline]
    fn tool_deviation(&self, f: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Stepper::Full(i) => i.tool_deviation(),
            Stepper::Modal(i) => i.tool_deviation(f),
        }
    }
    fn set_tool_map(&mut self, d: &nalgebra::DMatrix<f64>) {
        match self {
            Stepper::Full(i) => i.set_tool_map(d),
            Stepper::Modal(i) => i.set_tool_map(d),
        }
    }
    /// Modal: make the static response exact at the current pose (no-op for the full model).
    fn set_static_compliance(&mut self, c: &nalgebra::Matrix3<f64>) {
        if let Stepper::Modal(i) = self {
            i.set_static_compliance(c);
        }
    }
    fn state(&mut self, u: &mut DVector<f64>, v: &mut DVector<f64>) {
        match self {
            Stepper::Full(i) => i.state(u, v),
            Stepper::Modal(i) => i.state(u, v),
        }
    }
    fn set_state(&mut self, u: &DVector<f64>, v: &DVector<f64>) {
        match self {
            Stepper::Full(i) => i.set_state(u, v),
            Stepper::Modal(i) => i.set_state(u, v),
        }
    }
}

/// Tooth period [s] of an operation: the history's period angle over the spindle speed.
pub fn tooth_period(op: &OperationForces) -> f64 {
    op.history.period_angle / (op.spindle_rpm * TAU / 60.0)
}

/// The force samples of point `p` in the robot base [N] into `out` (N cell averages over one
/// tooth period); false where the point does not cut.
fn base_forces(model: &DeviationModel, p: &ClPoint, ops: &[Option<OperationForces>], out: &mut Vec<Vector3<f64>>) -> bool {
    out.clear();
    let (Some(rc), Some(Some(op))) = (model.cutting_frame(p, ops), ops.get(p.operation)) else {
        return false;
    };
    let fz = op.feed_per_tooth(p.feed);
    out.extend((0..op.history.len()).map(|k| rc * op.history.force_at_feed(k, fz)));
    true
}

/// Running statistics of one point's window.
#[derive(Debug, Clone, Copy)]
struct Window {
    sum: Vector3<f64>,
    peak: Vector3<f64>,
    peak_norm: f64,
    sle: f64,
    n: usize,
}

impl Window {
    fn new() -> Self {
        Window { sum: Vector3::zeros(), peak: Vector3::zeros(), peak_norm: 0.0, sle: 0.0, n: 0 }
    }
    #[inline]
    fn add(&mut self, d: &Vector3<f64>) {
        self.sum += d;
        for i in 0..3 {
            if d[i].abs() > self.peak[i].abs() {
                self.peak[i] = d[i];
            }
        }
        self.peak_norm = self.peak_norm.max(d.norm());
        self.n += 1;
    }
}

fn write_stats(
    out: &mut PointDeviation,
    base: PeriodStats,
    part: PeriodStats,
    peak_norm: f64,
    wall: Option<Vector3<f64>>,
    sle: f64,
) {
    out.deviation_base = base;
    out.deviation_part = part;
    out.peak_norm = peak_norm;
    out.wall_normal_mean = wall.map_or(0.0, |w| base.mean.dot(&w));
    out.surface_location_error = if wall.is_some() { sle } else { 0.0 };
}

/// Wall normal (robot base, unit, pointing into the wall) of a cutting point, if the history
/// records wall generation.
fn wall_normal(model: &DeviationModel, p: &ClPoint, ops: &[Option<OperationForces>]) -> Option<Vector3<f64>> {
    let rc = model.cutting_frame(p, ops)?;
    let g = ops.get(p.operation)?.as_ref()?.history.surface_generation.first()?;
    Some(rc.column(1).into_owned() * g.wall_normal_y)
}

/// Time simulation of the whole path (see the module doc). `quasi` are the quasi-static records
/// of the same points (from [`crate::quasi_static::deviations`]); the result copies them and
/// replaces the deviation fields by the dynamic ones. Starts at rest.
pub fn simulate_process(
    model: &DeviationModel,
    builder: &impl ModelAtPose,
    points: &[ClPoint],
    poses: &[PathPose],
    operations: &[Option<OperationForces>],
    quasi: &[PointDeviation],
    settings: &ProcessSettings,
) -> Result<ProcessResult, ProcessError> {
    if points.len() != poses.len() || points.len() != quasi.len() {
        return Err(ProcessError::Lengths(format!(
            "{} points, {} poses, {} quasi-static records: one of each per point expected",
            points.len(),
            poses.len(),
            quasi.len()
        )));
    }
    let mut out = quasi.to_vec();
    let mut history = Vec::new();
    let Some(first) = poses.iter().position(|p| p.status.has_deviation()) else {
        return Ok(ProcessResult { points: out, history, steps: 0, duration: 0.0, discretizations: 0 });
    };
    let mut lin = builder.model_at(&poses[first].q);
    let n = lin.n_dof();
    // Step length: from the first operation with a cutting model (re-discretized on change).
    let op_of = |i: usize| operations.get(points[i].operation).and_then(|o| o.as_ref());
    let step_of = |i: usize| op_of(i).map(|op| (tooth_period(op) / op.history.len().max(1) as f64, op.history.len().max(1)));
    let (mut h, mut samples) = (0..points.len()).find_map(step_of).unwrap_or((1e-4, 1));
    let mut integ = Stepper::new(&lin, h, settings).map_err(|error| ProcessError::Integration { point: first, error })?;
    let mut discretized_at = poses[first].q;
    let mut discretizations = 1usize;
    let (mut u, mut v) = (DVector::zeros(n), DVector::zeros(n));
    let mut forces = Vec::new();
    let part_rt = model.part_frame().r.transpose();
    let (mut step, mut time) = (0usize, 0.0f64);
    for i in 0..points.len() {
        let p = &points[i];
        let pose = &poses[i];
        if let Some((hi, ni)) = step_of(i) {
            if (hi - h).abs() > 1e-12 * h {
                h = hi;
                samples = ni;
                integ
                    .rediscretize(&lin, h, settings, (builder, &discretized_at, &discretized_at), &mut u, &mut v)
                    .map_err(|error| ProcessError::Integration { point: i, error })?;
                discretizations += 1;
            }
        }
        let reachable = pose.status.has_deviation();
        if reachable {
            if (pose.q - discretized_at).amax() > settings.rediscretize_joint_change {
                builder.update(&pose.q, &mut lin);
                integ
                    .rediscretize(&lin, h, settings, (builder, &discretized_at, &pose.q), &mut u, &mut v)
                    .map_err(|error| ProcessError::Integration { point: i, error })?;
                discretized_at = pose.q;
                discretizations += 1;
            } else if builder.cheap_update() {
                builder.update(&pose.q, &mut lin);
                integ.set_tool_map(&lin.tool_map);
            }
            if let Some(c) = builder.static_tool_compliance(&pose.q) {
                integ.set_static_compliance(&c);
            }
        }
        let cutting = reachable && base_forces(model, p, operations, &mut forces);
        // Duration of the segment that ends at this point.
        let dist = if i == 0 { 0.0 } else { (p.position - points[i - 1].position).norm() };
        let speed = if p.kind == MotionKind::Rapid || p.feed <= 0.0 { settings.rapid_speed } else { p.feed };
        let duration = if speed > 0.0 { dist / speed } else { 0.0 };
        let n_steps = ((duration / h).round() as usize).max(samples);
        let (mut w, mut wp) = (Window::new(), Window::new());
        let wall = if cutting { wall_normal(model, p, operations) } else { None };
        let generation = op_of(i).map_or(&[][..], |op| op.history.surface_generation.as_slice());
        let zero = Vector3::zeros();
        for _ in 0..n_steps {
            let k = step % samples;
            let f = if cutting { forces.get(k).unwrap_or(&zero) } else { &zero };
            integ.step(f);
            step += 1;
            time += h;
            let d = integ.tool_deviation(f);
            w.add(&d);
            wp.add(&(part_rt * d));
            if let Some(wn) = wall {
                if generation.iter().any(|g| g.sample == k) {
                    let e = d.dot(&wn);
                    if e.abs() > w.sle.abs() {
                        w.sle = e;
                    }
                }
            }
            if settings.record_every > 0 && step % settings.record_every == 0 {
                history.push(DeviationSample { time, point: i, deviation: d });
            }
        }
        if reachable && out[i].cutting {
            let n = w.n.max(1) as f64;
            let base = PeriodStats { mean: w.sum / n, peak: w.peak };
            let part = PeriodStats { mean: wp.sum / n, peak: wp.peak };
            write_stats(&mut out[i], base, part, w.peak_norm, wall, w.sle);
        }
    }
    Ok(ProcessResult { points: out, history, steps: step, duration: time, discretizations })
}

/// Tracking error at one path point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackingError {
    /// Tool deviation from the nominal path at the end of the point's segment [m, robot base].
    pub tool: Vector3<f64>,
    /// Largest tool deviation magnitude over the segment [m].
    pub peak: f64,
    /// Motor-side (encoder) error at the end of the segment [rad], per joint.
    pub motor: Joints,
}

/// Generalized force of the nominal motion at point `i` (length `n`): minus the rigid-link
/// inverse dynamics without gravity, `-(M(q) qdd + C(q, qd) qd)`, on the spring coordinates
/// (see [`unloaded_tracking_error`]); `qd`, `qdd` by central differences over `times`.
fn inertial_generalized_force(assembly: &RigidLinkAssembly, q: &[Joints], times: &[f64], i: usize, n: usize) -> DVector<f64> {
    let last = q.len() - 1;
    let (a, b) = (i.saturating_sub(1), (i + 1).min(last));
    let mut g = DVector::zeros(n);
    if b <= a {
        return g;
    }
    let qd = (q[b] - q[a]) / (times[b] - times[a]);
    // Second difference at the nearest interior point (ends: the neighbour's).
    let qdd = if last >= 2 {
        let c = i.clamp(1, last - 1);
        let (d1, d2) = (times[c] - times[c - 1], times[c + 1] - times[c]);
        ((q[c + 1] - q[c]) / d2 - (q[c] - q[c - 1]) / d1) * (2.0 / (d1 + d2))
    } else {
        Joints::zeros()
    };
    let tau =
        crate::rigid_body_dynamics::inverse_dynamics(assembly.chain(), assembly.inertia(), &q[i], &qd, &qdd, &Vector3::zeros());
    for j in 0..6 {
        g[j] = -tau[j];
    }
    g
}

/// Unloaded tracking error of the joint control along a nominal joint path `q` at `times` [s]
/// (Eq. 12-13; no cutting force). In coordinates relative to the reference (spring deflection
/// `s`, motor-side error `e = m - q_d`), the computed-torque law with the rigid model
/// `M^ = M + B` feeds forward `M^ qdd_d + C qd_d`, which cancels the motor-side row exactly and
/// leaves the link's inertial load on the springs: generalized force `[-(M qdd_d + C qd_d); 0]`
/// (`multibody_assembly` module doc for the model). Derivatives by central differences; the
/// model follows the pose (re-discretized at every point); the state starts at the static
/// response of the first point. Needs a model with motor coordinates (12 DOF).
pub fn unloaded_tracking_error(
    assembly: &RigidLinkAssembly,
    q: &[Joints],
    times: &[f64],
    h: f64,
    scheme: Scheme,
) -> Result<Vec<TrackingError>, ProcessError> {
    if q.len() != times.len() || q.len() < 2 {
        return Err(ProcessError::Lengths(format!("{} poses and {} times: equal lengths >= 2 expected", q.len(), times.len())));
    }
    if !assembly.drives().has_motor_coordinates() {
        return Err(ProcessError::Lengths("tracking error needs a controlled drive model (motor coordinates)".into()));
    }
    let mut lin = assembly.model_at(&q[0]);
    let n = lin.n_dof();
    let g0 = inertial_generalized_force(assembly, q, times, 0, n);
    let chol = nalgebra::Cholesky::new(lin.stiffness.clone())
        .ok_or(ProcessError::Integration { point: 0, error: IntegrationError::NotPositiveDefinite("stiffness matrix") })?;
    let (mut u, mut v) = (chol.solve(&g0), DVector::zeros(n));
    let mut integ = Integrator::new(&lin, h, scheme).map_err(|error| ProcessError::Integration { point: 0, error })?;
    integ.set_state(&u, &v);
    let zero = Vector3::zeros();
    let mut out = Vec::with_capacity(q.len());
    for i in 0..q.len() {
        if i > 0 {
            integ.state(&mut u, &mut v);
            assembly.update(&q[i], &mut lin);
            integ = Integrator::new(&lin, h, scheme).map_err(|error| ProcessError::Integration { point: i, error })?;
            integ.set_state(&u, &v);
        }
        let g = inertial_generalized_force(assembly, q, times, i, n);
        let steps = if i == 0 { 0 } else { ((times[i] - times[i - 1]) / h).round() as usize };
        let mut peak = integ.tool_deviation().norm();
        for _ in 0..steps {
            integ.step_generalized(&zero, &g);
            peak = peak.max(integ.tool_deviation().norm());
        }
        integ.state(&mut u, &mut v);
        out.push(TrackingError { tool: integ.tool_deviation(), peak, motor: Joints::from_fn(|j, _| u[6 + j]) });
    }
    Ok(out)
}

/// Per-thread scratch of [`harmonic_process`].
#[derive(Debug)]
struct HarmonicScratch {
    model: Option<LinearizedModel>,
    receptance: ReceptanceWorkspace,
    harmonic: HarmonicWorkspace,
    forces: Vec<Vector3<f64>>,
}

/// Periodic steady state at every cutting point (parallel; see the module doc): the quasi-static
/// records `quasi` with the deviation fields replaced by the frequency-domain ones (mean = the
/// static response to the mean force, peak and ripple from the harmonics).
pub fn harmonic_process(
    model: &DeviationModel,
    builder: &impl ModelAtPose,
    points: &[ClPoint],
    poses: &[PathPose],
    operations: &[Option<OperationForces>],
    quasi: &[PointDeviation],
    settings: &ProcessSettings,
) -> Result<Vec<PointDeviation>, ProcessError> {
    if points.len() != poses.len() || points.len() != quasi.len() {
        return Err(ProcessError::Lengths(format!(
            "{} points, {} poses, {} quasi-static records: one of each per point expected",
            points.len(),
            poses.len(),
            quasi.len()
        )));
    }
    let part_rt = model.part_frame().r.transpose();
    let mut out = quasi.to_vec();
    out.par_iter_mut().enumerate().try_for_each_init(
        || HarmonicScratch {
            model: None,
            receptance: ReceptanceWorkspace::new(0),
            harmonic: HarmonicWorkspace::default(),
            forces: vec![],
        },
        |ws, (i, rec)| -> Result<(), ProcessError> {
            let (p, pose) = (&points[i], &poses[i]);
            if !pose.status.has_deviation() || !rec.cutting || !base_forces(model, p, operations, &mut ws.forces) {
                return Ok(());
            }
            let Some(Some(op)) = operations.get(p.operation) else { return Ok(()) };
            match &mut ws.model {
                Some(m) => builder.update(&pose.q, m),
                None => ws.model = Some(builder.model_at(&pose.q)),
            }
            let Some(lin) = ws.model.as_ref() else { return Ok(()) };
            let harmonics = settings.harmonics.unwrap_or_else(|| harmonics_for(ws.forces.len()));
            let res = model_periodic_response(lin, &ws.forces, tooth_period(op), harmonics, &mut ws.receptance, &mut ws.harmonic)
                .map_err(|e| ProcessError::Harmonic { point: i, error: e.to_string() })?;
            let wall = wall_normal(model, p, operations);
            let mut sle: f64 = 0.0;
            if let Some(wn) = wall {
                // Step-end sample j holds t = (j + 1) h: the generation sample k ends at j = k.
                for g in &op.history.surface_generation {
                    if let Some(d) = ws.harmonic.samples.get(g.sample) {
                        let e = d.dot(&wn);
                        if e.abs() > sle.abs() {
                            sle = e;
                        }
                    }
                }
            }
            let mut part = Window::new();
            for d in &ws.harmonic.samples {
                part.add(&(part_rt * d));
            }
            let part = PeriodStats { mean: part_rt * res.stats.mean, peak: part.peak };
            write_stats(rec, res.stats, part, res.peak_norm, wall, sle);
            Ok(())
        },
    )?;
    Ok(out)
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::cell::{Cell, Placement, RotaryTable, tcp_along_flange_z};
    use crate::deviation::ToleranceMetric;
    use crate::milling_forces::{CuttingConditions, Engagement, Material, MillingMode, Tool, force_history};
    use crate::multibody_assembly::{ComputedTorqueGains, DriveModel};
    use crate::quasi_static::{PathSettings, deviations, poses_along_path, summarize};
    use crate::rigid_body_dynamics::RobotInertia;
    use crate::robot::{Frame, Robot};
    use nalgebra::Isometry3;

    /// A level table at (1.9, 0, 0.65) m, tool vertical, 0.3 m TCP (the pipeline benchmark cell).
    fn cell() -> Cell {
        Cell {
            table: RotaryTable { pose: Isometry3::translation(1.9, 0.0, 0.65), tilt: 0.0, rotation: 0.0 },
            placement: Placement::default(),
            tcp: tcp_along_flange_z(0.3),
            tool_spin: 0.0,
        }
    }

    /// Case 2 (`docs/data.md` section 5): 10 mm end mill, a_p 10, a_e 1.5, climb, al7075, 15,915 rpm, 2500 mm/min.
    fn case2() -> OperationForces {
        let c = CuttingConditions {
            tool: Tool::end_mill_10mm(),
            material: Material::preset("al7075-t6").unwrap(),
            engagement: Engagement { axial_depth: 0.010, radial_depth: 0.0015, mode: MillingMode::Down },
            feed_per_tooth: crate::milling_forces::feed_per_tooth(2.5 / 60.0, 15915.494, 2),
        };
        OperationForces { history: force_history(&c, 40, 10), spindle_rpm: 15915.494, teeth: 2 }
    }

    /// A straight cut along x through the part origin, `n` points `spacing` apart.
    fn line(n: usize, spacing: f64) -> Vec<ClPoint> {
        (0..n)
            .map(|i| ClPoint {
                position: Vector3::new(-0.5 * spacing * n as f64 + spacing * i as f64, 0.0, 0.0),
                tool_axis: Vector3::z_axis(),
                tool_x: None,
                feed_direction: if i == 0 { Vector3::zeros() } else { Vector3::x() },
                feed: 2.5 / 60.0,
                kind: MotionKind::Feed,
                motion: 0,
                line: 1,
                operation: 0,
                arc_length: spacing * i as f64,
            })
            .collect()
    }

    struct Setup {
        model: DeviationModel,
        assembly: RigidLinkAssembly,
        points: Vec<ClPoint>,
        poses: Vec<PathPose>,
        ops: Vec<Option<OperationForces>>,
        quasi: Vec<PointDeviation>,
    }

    fn setup(n: usize, spacing: f64, drives: DriveModel) -> Setup {
        let robot = Robot::gp225();
        let c = cell();
        let model = DeviationModel::new(&robot, &c).unwrap();
        let assembly = RigidLinkAssembly::new(&robot, &RobotInertia::gp225(&robot), &Frame::from(&c.tcp), drives).unwrap();
        let points = line(n, spacing);
        let home = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let poses = poses_along_path(&model, &points, &PathSettings { home, ..Default::default() });
        let ops = vec![Some(case2())];
        let quasi = deviations(&model, &points, &poses, &ops, &|_, _| {});
        Setup { model, assembly, points, poses, ops, quasi }
    }

    #[test]
    fn harmonic_means_equal_the_quasi_static_means_and_peaks_are_below_the_quasi_static_bound() {
        // 0.6 s of cutting at 2500 mm/min, 1 mm points; the arm settles after the cut entry.
        let s = setup(25, 1e-3, DriveModel::BrakesLocked);
        let settings = ProcessSettings::default();
        let r = simulate_process(&s.model, &s.assembly, &s.points, &s.poses, &s.ops, &s.quasi, &settings).unwrap();
        let harm = harmonic_process(&s.model, &s.assembly, &s.points, &s.poses, &s.ops, &s.quasi, &settings).unwrap();
        let h = tooth_period(s.ops[0].as_ref().unwrap()) / 40.0;
        let per_mm = (1e-3 / (2.5 / 60.0) / h).round() as usize;
        assert_eq!(per_mm, 509, "1 mm at 41.7 mm/s = 24 ms = 12.7 tooth periods of 40 steps");
        assert_eq!(r.steps, 24 * per_mm + 40, "one tooth period at point 0");
        assert!((r.duration - r.steps as f64 * h).abs() < 1e-9);
        for i in 1..s.points.len() {
            let (q, t, f) = (&s.quasi[i], &r.points[i], &harm[i]);
            assert!(q.cutting && t.cutting);
            // Frequency domain: the mean is the static response of the linear model, which equals
            // the quasi-static (exact-FK) mean to second order in the deflection (~1e-3).
            let qm = q.deviation_base.mean;
            assert!((f.deviation_base.mean - qm).norm() < 2e-3 * qm.norm(), "{i}: {:?} vs {qm:?}", f.deviation_base.mean);
            // Ripple tiny, the dynamic peak far below the quasi-static bound.
            assert!(f.peak_norm < q.peak_norm && f.peak_norm < 1.01 * f.deviation_base.mean.norm());
            // Time domain: the sudden cut entry excites the arm modes (about 1 s to decay, see the
            // fixed-pose test); the windows stay within the step-response overshoot bound 2x.
            assert!(t.peak_norm < 2.0 * qm.norm() && t.peak_norm > 0.0, "{i}");
        }
        let sq = summarize(&s.quasi, 1e-3, ToleranceMetric::PeriodMean);
        let sh = summarize(&harm, 1e-3, ToleranceMetric::PeriodMean);
        assert_eq!(sq.cutting_points, sh.cutting_points);
        assert!(sh.base.max_abs.norm() < sq.base.max_abs.norm(), "dynamic peak below the quasi-static bound");
    }

    #[test]
    fn time_simulation_converges_to_the_harmonic_steady_state_at_a_fixed_pose() {
        // The same point repeated (zero travel, so each point is one tooth period at one pose):
        // after the transient has decayed the last period equals the frequency-domain solution.
        let mut s = setup(2, 1e-3, DriveModel::BrakesLocked);
        let mut p = s.points[1];
        p.feed = 1e-3 / 20.0; // 20 s on the 1 mm segment: the arm modes (zeta >= 4 %, >= 4 Hz) decay by e^-20
        s.points[1] = p;
        s.poses = vec![s.poses[0], s.poses[1]];
        s.quasi = deviations(&s.model, &s.points, &s.poses, &s.ops, &|_, _| {});
        let settings = ProcessSettings { record_every: 1, ..Default::default() };
        let r = simulate_process(&s.model, &s.assembly, &s.points, &s.poses, &s.ops, &s.quasi, &settings).unwrap();
        let harm = harmonic_process(&s.model, &s.assembly, &s.points, &s.poses, &s.ops, &s.quasi, &settings).unwrap();
        let last: Vec<Vector3<f64>> = r.history[r.history.len() - 40..].iter().map(|x| x.deviation).collect();
        let mean = last.iter().sum::<Vector3<f64>>() / 40.0;
        let f = &harm[1];
        assert!((mean - f.deviation_base.mean).norm() < 1e-4 * mean.norm(), "{mean:?} vs {:?}", f.deviation_base.mean);
        let peak_t = last.iter().map(|d| d.norm()).fold(0.0, f64::max);
        assert!((peak_t - f.peak_norm).abs() < 1e-4 * f.peak_norm, "{peak_t} vs {}", f.peak_norm);
    }

    #[test]
    fn pose_updates_follow_the_path() {
        // 40 mm of path: coarse re-discretization (5 mrad) vs every point (0): same statistics to
        // well below the ripple; the default 1 mrad in between.
        let mut s = setup(41, 1e-3, DriveModel::BrakesLocked);
        s.points[1].feed = 1e-3 / 8.0; // 8 s on the first segment: the cut-entry transient decays
        let run = |thr: f64| {
            let settings = ProcessSettings { rediscretize_joint_change: thr, ..Default::default() };
            simulate_process(&s.model, &s.assembly, &s.points, &s.poses, &s.ops, &s.quasi, &settings).unwrap()
        };
        let (fine, coarse) = (run(0.0), run(5e-3));
        assert_eq!(fine.discretizations, 41);
        assert!(coarse.discretizations < 10, "{}", coarse.discretizations);
        for (a, b) in fine.points.iter().zip(&coarse.points).skip(1) {
            let m = a.deviation_base.mean.norm();
            assert!((a.deviation_base.mean - b.deviation_base.mean).norm() < 5e-3 * m);
        }
    }

    #[test]
    fn modal_truncation_along_the_path_agrees_with_the_full_flexible_model() {
        // Flexible links (GP225 estimates, 6 Timoshenko beams and 4 Craig-Bampton modes per link,
        // 66 DOF) on 12 mm of path with pose updates, after an 8 s first segment (the cut-entry
        // transient decays, as in `pose_updates_follow_the_path`). Oracle: the full model
        // re-discretized at every point.
        use crate::craig_bampton::CraigBamptonOptions;
        use crate::multibody_assembly::{FlexibleLinkAssembly, flexible_links_from_estimates};
        let mut s = setup(13, 1e-3, DriveModel::BrakesLocked);
        s.points[1].feed = 1e-3 / 8.0;
        let robot = Robot::gp225();
        let options = CraigBamptonOptions { max_modes: 4, ..Default::default() };
        let links = flexible_links_from_estimates(&crate::fe::gp225_links::gp225_link_estimates(), 6, &options, 0.02).unwrap();
        let inertia = RobotInertia::gp225(&robot);
        let flex =
            FlexibleLinkAssembly::new(&robot, &inertia, links, &Frame::from(&cell().tcp), DriveModel::BrakesLocked).unwrap();
        let run = |cut: Option<f64>, thr: f64| {
            let settings = ProcessSettings { modal_cutoff_hz: cut, rediscretize_joint_change: thr, ..Default::default() };
            simulate_process(&s.model, &flex, &s.points, &s.poses, &s.ops, &s.quasi, &settings).unwrap()
        };
        let reference = run(None, 0.0);
        let worst = |r: &ProcessResult| {
            let (mut mean, mut peak) = (0.0f64, 0.0f64);
            for (a, b) in reference.points.iter().zip(&r.points).skip(1) {
                mean = mean.max((a.deviation_base.mean - b.deviation_base.mean).norm() / a.deviation_base.mean.norm());
                peak = peak.max((a.peak_norm - b.peak_norm).abs() / a.peak_norm);
            }
            (mean, peak)
        };
        // The truncation alone (same pose updates): modes <= 1 kHz + residual flexibility.
        let modal = run(Some(1000.0), 0.0);
        assert_eq!(modal.discretizations, 13, "one per point");
        let (mean, peak) = worst(&modal);
        eprintln!("modal (<= 1 kHz) vs full, every point: mean {mean:.2e}, peak {peak:.2e} relative");
        assert!(mean < 2e-4 && peak < 2e-4, "measured 2.9e-5, 1.8e-5: {mean:e}, {peak:e}");
        // The benchmark's settings: re-discretized after 2 mrad (frozen modes and tool map in
        // between, the static response kept exact at every point); the rigid-link model's own
        // error at 2 mrad on this path is 4.5e-4 (mean) and 4.0e-4 (peak).
        let coarse = run(Some(1000.0), 2e-3);
        assert!(coarse.discretizations < 9, "{}", coarse.discretizations);
        let (mean, peak) = worst(&coarse);
        eprintln!(
            "modal, 2 mrad ({} discretizations) vs full, every point: mean {mean:.2e}, peak {peak:.2e}",
            coarse.discretizations
        );
        assert!(mean < 1.5e-3 && peak < 2.5e-3, "measured 7.2e-4, 1.2e-3: {mean:e}, {peak:e}");
        // Flexible links are softer than the rigid-link model with the same joints: larger means.
        let rigid = simulate_process(&s.model, &s.assembly, &s.points, &s.poses, &s.ops, &s.quasi, &Default::default()).unwrap();
        let last = s.points.len() - 1;
        let (mf, mr) = (reference.points[last].deviation_base.mean.norm(), rigid.points[last].deviation_base.mean.norm());
        eprintln!("last point mean deviation: flexible {mf:e} m, rigid {mr:e} m");
        assert!(mf > mr && mf < 1.1 * mr, "flexible {mf:e} vs rigid {mr:e}");
    }

    #[test]
    fn unloaded_tracking_error_of_the_joint_pd_control_is_in_the_micrometre_range() {
        // 20 mm straight feed move at 2500 mm/min, no cutting force: only the inertial loads of
        // the nominal motion (the computed torque feeds the rigid model forward; the springs and
        // the motor-side PD loop see the rest).
        let s = setup(21, 1e-3, DriveModel::ComputedTorque(ComputedTorqueGains::micrometre_tracking()));
        let q: Vec<Joints> = s.poses.iter().map(|p| p.q).collect();
        let times: Vec<f64> = (0..q.len()).map(|i| i as f64 * 1e-3 / (2.5 / 60.0)).collect();
        let e = unloaded_tracking_error(&s.assembly, &q, &times, 1e-4, Scheme::ExactTransition).unwrap();
        let peak = e.iter().map(|x| x.peak).fold(0.0, f64::max);
        // Measured: 0.11 um at the tool, 5e-11 rad at the motors (constant feed, no ramp).
        assert!(peak > 1e-9 && peak < 1e-5, "peak tracking error {peak:e} m (micrometre range expected)");
        // Independent check, quasi-static: the springs carry the inertial torque, u = K^-1 g.
        let lin = s.assembly.model_at(&q[10]);
        let g = inertial_generalized_force(&s.assembly, &q, &times, 10, lin.n_dof());
        let u = nalgebra::Cholesky::new(lin.stiffness.clone()).unwrap().solve(&g);
        let d_static = &lin.tool_map * u;
        let d = e[10].tool;
        assert!((d - Vector3::new(d_static[0], d_static[1], d_static[2])).norm() < 0.05 * d.norm(), "{d:?} vs {d_static:?}");
    }
}
