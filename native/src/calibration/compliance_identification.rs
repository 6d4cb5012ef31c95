//! Joint compliances from static load tests: weighted least squares in `log c` with an optional
//! log-space prior, the parameter covariance and the identifiable combinations.
//!
//! **Model** (`docs/model.md` Eq. 10-11, first order). A wrench `w = [F; M]` [N, N m] at the TCP,
//! in the base frame, bends joint `i` by `dtheta_i = c_i J_i^T w`, with `J_i` column `i` of the
//! tool's geometric Jacobian and `c_i = 1/k_i` the joint compliance [rad/(N m)]. The tool twist is
//! `dx = J dtheta`, so
//!
//! ```text
//! dx = sum_i J_i (J_i^T w) c_i          [m; rad]      (linear in c)
//! ```
//!
//! Column `i` of [`load_test_sensitivity`] is `J_i (J_i^T w)`: the displacement per unit of `c_i`.
//!
//! **Estimator.** Minimise `1/2 sum_k r_k^2 + 1/2 sum_i ((u_i - u0_i)/s_p)^2` over `u = log c`, with
//! `r_k = (y_k - a_k . c) / sigma_k` the weighted residual of each measured component and the
//! second sum the optional prior toward the nominal compliances `c0` (a ridge in log space, `s_p`
//! the prior's standard deviation of `log c`: 0.5 means "within a factor e^0.5 = 1.65"). Solved by
//! Gauss-Newton with Levenberg-Marquardt damping. Why `log c` and not NNLS: the compliances must be
//! strictly positive (NNLS returns `c_i = 0`, an infinitely stiff joint, for a joint the data
//! do not see or pull negative); they span three decades (GP225: 5e-7 to 2e-4 rad/(N m)), which
//! the log makes uniform; and a relative prior ("within a factor of 2") is a ridge in `log c`.
//! `u` is kept within `u0 +- 25`; a joint pushed beyond `u0 +- 15` is reported
//! ([`WarningKind::DrivenToBound`]): the data ask for a non-positive compliance.
//!
//! **Uncertainty.** The covariance is the inverse of the Gauss-Newton information at the solution
//! (data plus prior), scaled by `max(1, chi^2/dof)` ([`ComplianceFit::residual_scale`]): residuals
//! larger than the stated sigmas (model error) widen it, smaller ones never shrink it below what
//! the instrument's sigmas give. Parameters in a direction the information does not constrain
//! get an infinite standard deviation (and zero covariance with the others).
//!
//! **Identifiability** ([`Identifiability`]) is a property of the data alone (no prior): the SVD of
//! the weighted design in `log c` (column `i` = `a_k,i c_i / sigma_k`), with any offset terms
//! projected out. Its singular values `s_j` are the inverse standard deviations of `log c` along
//! the right singular vectors `v_j`; the condition number is `s_max / s_min`. A joint whose
//! relative standard deviation from the data exceeds
//! [`IdentificationOptions::max_relative_std`], or that the tests do not see at all, gets a
//! plain-language [`JointWarning`] with advice on which test to add.
//!
//! API: [`LoadTest`], [`IdentificationOptions`], [`identify_from_load_tests`] ->
//! [`ComplianceFit`] (with [`Identifiability`] and [`JointWarning`]s); [`load_test_sensitivity`],
//! [`predict_load_test`].

use super::CalibrationError;
use crate::kinematics::Chain;
use crate::robot::{Frame, Joints, NJ};
use nalgebra::{DMatrix, DVector, Matrix6, Vector3, Vector6};

/// Names of the six displacement components of a [`LoadTest`]: translation [m], rotation [rad].
pub const COMPONENT_NAMES: [&str; 6] = ["dx", "dy", "dz", "rx", "ry", "rz"];

/// One static load test: a known wrench at the tool and the measured tool displacement.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadTest {
    /// Controller joint values of the pose [rad].
    pub q: Joints,
    /// Flange -> TCP (the point where the wrench acts and the displacement is measured) [m].
    pub tcp: Frame,
    /// Wrench at the TCP in the base frame: `[F (N); M (N m)]`.
    pub wrench: Vector6<f64>,
    /// Measured displacement of the TCP in the base frame: `[translation (m); rotation (rad)]`
    /// (loaded minus unloaded). Components not measured are ignored.
    pub displacement: Vector6<f64>,
    /// Standard deviation of each measured component [m; rad] (> 0 where measured).
    pub sigma: Vector6<f64>,
    /// Which components were measured ([`COMPONENT_NAMES`] order).
    pub measured: [bool; 6],
    /// Pose group / robot configuration label (for leave-one-group-out cross-validation).
    pub group: String,
}

impl LoadTest {
    /// A test that measured the three TCP translations [m] with one standard deviation [m]
    /// (laser tracker or three dial gauges).
    pub fn translation(q: Joints, tcp: Frame, wrench: Vector6<f64>, translation: Vector3<f64>, sigma: f64, group: &str) -> Self {
        LoadTest {
            q,
            tcp,
            wrench,
            displacement: Vector6::new(translation.x, translation.y, translation.z, 0.0, 0.0, 0.0),
            sigma: Vector6::from_element(sigma),
            measured: [true, true, true, false, false, false],
            group: group.to_string(),
        }
    }
}

/// Displacement per unit joint compliance: column `i` = `J_i (J_i^T w)` [m; rad per rad/(N m)]
/// (Eq. 10-11, first order), in the base frame.
pub fn load_test_sensitivity(chain: &Chain, q: &Joints, tcp: &Frame, wrench: &Vector6<f64>) -> Matrix6<f64> {
    let mut jac = Matrix6::zeros();
    chain.tool_jacobian(q, tcp, &mut jac);
    let torque = jac.transpose() * wrench;
    let mut s = jac;
    for i in 0..NJ {
        s.column_mut(i).scale_mut(torque[i]);
    }
    s
}

/// Linear prediction `sum_i J_i (J_i^T w) c_i` of a test's displacement [m; rad] for the
/// compliances `compliance` [rad/(N m)] (all six components, measured or not).
pub fn predict_load_test(chain: &Chain, test: &LoadTest, compliance: &Joints) -> Vector6<f64> {
    load_test_sensitivity(chain, &test.q, &test.tcp, &test.wrench) * compliance
}

/// Settings of the compliance estimator.
#[derive(Debug, Clone, PartialEq)]
pub struct IdentificationOptions {
    /// Starting point and prior centre: the nominal compliances `c0 = 1/k0` [rad/(N m)].
    pub nominal_compliance: Joints,
    /// Standard deviation of `log c` around the nominal values (a ridge in log space); `None`:
    /// no prior, the data alone.
    pub prior_log_sigma: Option<f64>,
    /// A joint whose relative standard deviation from the data alone exceeds this (e.g. 0.2 =
    /// 20 %) is reported as weakly determined.
    pub max_relative_std: f64,
    /// Gauss-Newton iteration limit.
    pub max_iterations: usize,
}

impl IdentificationOptions {
    /// Options centred on nominal joint stiffnesses `k0` [N m/rad], no prior, 20 % bound, 200
    /// iterations.
    pub fn from_stiffness(k0: &Joints) -> Self {
        IdentificationOptions {
            nominal_compliance: k0.map(|k| 1.0 / k),
            prior_log_sigma: None,
            max_relative_std: 0.2,
            max_iterations: 200,
        }
    }
    /// The same options with a log-space prior of standard deviation `log_sigma`.
    pub fn with_prior(mut self, log_sigma: f64) -> Self {
        self.prior_log_sigma = Some(log_sigma);
        self
    }
}

/// Why a joint is flagged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WarningKind {
    /// The tests neither load it nor measure its effect: its column of the design is zero.
    NotSeen,
    /// It is seen, but only in a way the offset (nuisance) terms can mimic.
    AbsorbedByOffsets,
    /// It is seen, but its relative standard deviation from the data alone exceeds the bound.
    WeaklyDetermined,
    /// The data push its compliance toward zero or infinity (beyond a factor e^15 from nominal).
    DrivenToBound,
}

/// A plain-language warning about one joint.
#[derive(Debug, Clone, PartialEq)]
pub struct JointWarning {
    /// Joint number, 1-based (joint 1 = base).
    pub joint: usize,
    /// What is wrong.
    pub kind: WarningKind,
    /// A sentence for the user, with the advice on what test to add.
    pub message: String,
}

/// What the data alone can tell (no prior), from the SVD of the weighted design in `log c`.
#[derive(Debug, Clone, PartialEq)]
pub struct Identifiability {
    /// Singular values, descending [1 per unit log c]: `1/s_j` is the standard deviation of `log c`
    /// along `v_j` (before [`ComplianceFit::residual_scale`]).
    pub singular_values: [f64; NJ],
    /// Right singular vectors: column `j` is the combination of `log c_1 .. log c_6` that goes with
    /// `singular_values[j]`.
    pub right_singular_vectors: Matrix6<f64>,
    /// `s_max / s_min` (infinite when some combination is not seen at all).
    pub condition_number: f64,
    /// Relative standard deviation of each `c_i` from the data alone (std of `log c_i`, scaled by
    /// the residual scale; infinite if not identifiable).
    pub relative_std_from_data: Joints,
    /// Whether each joint is identified (`relative_std_from_data <= max_relative_std`).
    pub identified: [bool; NJ],
    /// Number of combinations determined to `max_relative_std` or better.
    pub identified_combinations: usize,
}

impl Identifiability {
    /// Whether every joint is identified by the data alone.
    pub fn all_identified(&self) -> bool {
        self.identified.iter().all(|&b| b)
    }
}

/// Result of a compliance identification.
#[derive(Debug, Clone, PartialEq)]
pub struct ComplianceFit {
    /// Estimated joint compliances `c_i` [rad/(N m)].
    pub compliance: Joints,
    /// The same as stiffnesses `k_i = 1/c_i` [N m/rad].
    pub stiffness: Joints,
    /// Standard deviation of each `c_i` [rad/(N m)] (infinite where not determined).
    pub std: Joints,
    /// Relative standard deviation of each `c_i` (std of `log c_i`), data and prior.
    pub relative_std: Joints,
    /// Covariance of the compliances [(rad/(N m))^2].
    pub covariance: Matrix6<f64>,
    /// Estimated offsets (nuisance terms, in the unit of their measurements: m), empty for load
    /// tests.
    pub offsets: Vec<f64>,
    /// Standard deviation of each offset.
    pub offset_std: Vec<f64>,
    /// Weighted residual sum of squares `sum r_k^2` at the solution (data only).
    pub chi2: f64,
    /// Number of measured components used.
    pub measurements: usize,
    /// Number of estimated parameters (6 compliances + offsets).
    pub parameters: usize,
    /// `sqrt(max(1, chi2 / (measurements - parameters)))` (1 when there are no degrees of
    /// freedom): the factor applied to every standard deviation.
    pub residual_scale: f64,
    /// Gauss-Newton iterations used.
    pub iterations: usize,
    /// Whether the iteration converged before the limit.
    pub converged: bool,
    /// The prior used (std of log c), if any.
    pub prior_log_sigma: Option<f64>,
    /// What the data alone identify.
    pub identifiability: Identifiability,
    /// One warning per joint that is not seen, weakly determined or driven to a bound.
    pub warnings: Vec<JointWarning>,
}

/// One measured scalar, linear in the compliances plus an optional offset term (the common form
/// of load tests and machining passes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Observation {
    /// `d value / d c_i` [unit of value per rad/(N m)].
    pub sensitivity: [f64; NJ],
    /// Index of the offset term added to this measurement, if any.
    pub offset: Option<usize>,
    /// Measured value.
    pub value: f64,
    /// Its standard deviation (> 0).
    pub sigma: f64,
}

impl Observation {
    /// Model value for compliances `c` and offsets `b`.
    #[inline]
    pub(crate) fn predict(&self, c: &[f64; NJ], b: &[f64]) -> f64 {
        let mut v = self.offset.map_or(0.0, |o| b[o]);
        for i in 0..NJ {
            v += self.sensitivity[i] * c[i];
        }
        v
    }
}

/// Check and convert load tests to observations (one per measured component).
pub(crate) fn load_test_observations(chain: &Chain, tests: &[LoadTest]) -> Result<Vec<Observation>, CalibrationError> {
    let mut out = Vec::with_capacity(tests.len() * 3);
    for (k, t) in tests.iter().enumerate() {
        let name = || format!("load test {} (group '{}')", k + 1, t.group);
        let finite = t.q.iter().chain(t.tcp.p.iter()).chain(t.tcp.r.iter()).chain(t.wrench.iter()).all(|v| v.is_finite());
        if !finite {
            return Err(CalibrationError(format!(
                "{}: the pose, TCP or wrench has a non-finite value (NaN or infinite)",
                name()
            )));
        }
        if !t.measured.iter().any(|&m| m) {
            return Err(CalibrationError(format!("{}: no displacement component is marked as measured", name())));
        }
        let s = load_test_sensitivity(chain, &t.q, &t.tcp, &t.wrench);
        for m in 0..6 {
            if !t.measured[m] {
                continue;
            }
            let (y, sd) = (t.displacement[m], t.sigma[m]);
            if !y.is_finite() {
                return Err(CalibrationError(format!(
                    "{}: measured {} is not a finite number ({y})",
                    name(),
                    COMPONENT_NAMES[m]
                )));
            }
            if !(sd.is_finite() && sd > 0.0) {
                return Err(CalibrationError(format!(
                    "{}: the standard deviation of {} must be a finite value > 0, got {sd}",
                    name(),
                    COMPONENT_NAMES[m]
                )));
            }
            out.push(Observation { sensitivity: std::array::from_fn(|i| s[(m, i)]), offset: None, value: y, sigma: sd });
        }
    }
    Ok(out)
}

/// Identify the joint compliances from static load tests (module doc: Gauss-Newton in `log c`,
/// Eq. 10-11 first order). Errors for no tests, non-finite values, non-positive sigmas, and fewer
/// measured components than the six compliances when there is no prior.
pub fn identify_from_load_tests(
    chain: &Chain,
    tests: &[LoadTest],
    options: &IdentificationOptions,
) -> Result<ComplianceFit, CalibrationError> {
    if tests.is_empty() {
        return Err(CalibrationError(
            "no load tests: at least one test is needed (six measured components without a prior)".into(),
        ));
    }
    let obs = load_test_observations(chain, tests)?;
    let advice = LoadTestAdvice::new(chain, tests);
    fit_observations(&obs, 0, options, &|joint, kind| advice.advice(joint, kind))
}

/// Per-joint facts of a set of load tests that decide the advice of a warning.
struct LoadTestAdvice {
    /// Whether some test puts a torque on the joint (relative to the most loaded joint).
    loaded: [bool; NJ],
    /// Whether some measured component moves when the joint yields.
    observed: [bool; NJ],
    /// Whether the joint axis is (nearly) the tool axis at the tests' poses.
    along_tool_axis: [bool; NJ],
    /// The joint's world axis at the first test's pose.
    axis: [Vector3<f64>; NJ],
}

impl LoadTestAdvice {
    fn new(chain: &Chain, tests: &[LoadTest]) -> Self {
        let mut torque_max = [0.0f64; NJ];
        let mut obs_max = [0.0f64; NJ];
        let mut along = [0.0f64; NJ];
        let mut axis = [Vector3::zeros(); NJ];
        let mut jac = Matrix6::zeros();
        let mut worst_torque = 0.0f64;
        let mut worst_obs = 0.0f64;
        for (k, t) in tests.iter().enumerate() {
            let pose = chain.tool_pose(&t.q, &t.tcp);
            chain.tool_jacobian(&t.q, &t.tcp, &mut jac);
            let tool_z = pose.r.column(2).into_owned();
            for i in 0..NJ {
                let col = jac.column(i);
                let tq = col.dot(&t.wrench).abs();
                let ob = (0..6).filter(|&m| t.measured[m]).map(|m| col[m] * col[m]).sum::<f64>().sqrt();
                torque_max[i] = torque_max[i].max(tq);
                obs_max[i] = obs_max[i].max(ob);
                worst_torque = worst_torque.max(tq);
                worst_obs = worst_obs.max(ob);
                let w = col.fixed_rows::<3>(3).into_owned();
                along[i] += w.dot(&tool_z).abs() / tests.len() as f64;
                if k == 0 {
                    axis[i] = w;
                }
            }
        }
        LoadTestAdvice {
            loaded: std::array::from_fn(|i| torque_max[i] > 1e-6 * worst_torque),
            observed: std::array::from_fn(|i| obs_max[i] > 1e-6 * worst_obs),
            along_tool_axis: std::array::from_fn(|i| along[i] > 0.9),
            axis,
        }
    }

    fn advice(&self, i: usize, kind: WarningKind) -> String {
        let n = i + 1;
        let a = self.axis[i];
        match kind {
            WarningKind::NotSeen | WarningKind::AbsorbedByOffsets if self.along_tool_axis[i] => match (
                self.loaded[i],
                self.observed[i],
            ) {
                (false, false) => {
                    "add a test with a moment about the tool axis or an offset TCP (a lateral force at a TCP off the tool axis, \
                                   measured there)"
                        .to_string()
                }
                (false, true) => "add a test with a moment about the tool axis or a lateral force at an offset TCP".to_string(),
                _ => "offset the TCP from the tool axis or measure the tool rotation about its axis".to_string(),
            },
            WarningKind::NotSeen | WarningKind::AbsorbedByOffsets => {
                let dir = format!("({:.2}, {:.2}, {:.2})", a.x, a.y, a.z);
                match (self.loaded[i], self.observed[i]) {
                    (false, _) => format!(
                        "no test puts a torque on it: add a test with a moment about joint {n}'s axis (base direction {dir} at the first \
                         test's pose) or a force whose line of action passes off that axis"
                    ),
                    _ => format!(
                        "no measured component moves when it yields: measure a point off joint {n}'s axis, or the tool rotation"
                    ),
                }
            }
            WarningKind::WeaklyDetermined => format!(
                "add tests at other postures or with other force directions that load joint {n}'s axis differently \
                 (experiment_design::plan_load_tests chooses them), or set a prior"
            ),
            WarningKind::DrivenToBound => {
                "check the signs and units of the measured displacements and wrenches of the tests that load this joint"
                    .to_string()
            }
        }
    }
}

/// Clamp of `log c` around the nominal value.
const LOG_BOUND: f64 = 25.0;
/// Beyond this distance from the nominal `log c` a joint is reported as driven to a bound.
const LOG_WARN: f64 = 15.0;

/// The estimator of the module doc on generic observations with `n_offsets` offset terms.
/// `advice(joint0, kind)` gives the second half of each warning sentence.
pub(crate) fn fit_observations(
    obs: &[Observation],
    n_offsets: usize,
    options: &IdentificationOptions,
    advice: &dyn Fn(usize, WarningKind) -> String,
) -> Result<ComplianceFit, CalibrationError> {
    let c0 = &options.nominal_compliance;
    if !c0.iter().all(|c| c.is_finite() && *c > 0.0) {
        return Err(CalibrationError(format!(
            "the nominal compliances must be finite and > 0 rad/(N m), got {:?}",
            c0.as_slice()
        )));
    }
    if let Some(s) = options.prior_log_sigma {
        if !(s.is_finite() && s > 0.0) {
            return Err(CalibrationError(format!("the prior's standard deviation of log c must be finite and > 0, got {s}")));
        }
    }
    if !(options.max_relative_std.is_finite() && options.max_relative_std > 0.0) {
        return Err(CalibrationError(format!("max_relative_std must be finite and > 0, got {}", options.max_relative_std)));
    }
    let p = NJ + n_offsets;
    let m = obs.len();
    if options.prior_log_sigma.is_none() && m < p {
        return Err(CalibrationError(format!(
            "too few measurements: {m} measured components for {NJ} joint compliances{}; add tests or set a prior",
            if n_offsets > 0 { format!(" and {n_offsets} offsets") } else { String::new() }
        )));
    }
    if m == 0 {
        return Err(CalibrationError("no measurements".into()));
    }
    let mut offset_rows = vec![0usize; n_offsets];
    for o in obs {
        if let Some(j) = o.offset {
            if j >= n_offsets {
                return Err(CalibrationError(format!("offset index {j} out of range ({n_offsets} offsets)")));
            }
            offset_rows[j] += 1;
        }
    }
    if let Some(j) = offset_rows.iter().position(|&n| n == 0) {
        return Err(CalibrationError(format!("offset {} has no measurement", j + 1)));
    }

    let u0: [f64; NJ] = std::array::from_fn(|i| c0[i].ln());
    let prior_w = options.prior_log_sigma.map_or(0.0, |s| 1.0 / (s * s));
    // A joint whose weighted log-c column at nominal is zero to rounding (e.g. joint 6 with the
    // TCP on the tool axis and forces only: its sensitivity is ~1e-17 of the others) is not seen
    // at all. Its column is set exactly to zero, so that it stays at the prior centre with the
    // prior's variance (or an infinite one) instead of being fitted to rounding noise.
    let column_norm: [f64; NJ] =
        std::array::from_fn(|i| obs.iter().map(|o| (o.sensitivity[i] * c0[i] / o.sigma).powi(2)).sum::<f64>().sqrt());
    let max_column = column_norm.iter().copied().fold(0.0, f64::max);
    let unseen: [bool; NJ] = std::array::from_fn(|i| max_column == 0.0 || column_norm[i] <= 1e-8 * max_column);
    let mut theta = DVector::<f64>::zeros(p);
    for i in 0..NJ {
        theta[i] = u0[i];
    }
    let mut h = DMatrix::<f64>::zeros(p, p);
    let mut g = DVector::<f64>::zeros(p);
    let mut jrow = DVector::<f64>::zeros(p);
    let mut trial = DVector::<f64>::zeros(p);
    let mut a = DMatrix::<f64>::zeros(p, p);

    // cost (data + prior) at theta
    let cost_at = |th: &DVector<f64>| -> f64 {
        let c: [f64; NJ] = std::array::from_fn(|i| th[i].exp());
        let b = &th.as_slice()[NJ..];
        let data: f64 = obs.iter().map(|o| ((o.value - o.predict(&c, b)) / o.sigma).powi(2)).sum();
        let prior: f64 = (0..NJ).map(|i| (th[i] - u0[i]).powi(2)).sum::<f64>() * prior_w;
        0.5 * (data + prior)
    };
    // data information H and gradient J^T r at theta (no prior)
    let accumulate = |th: &DVector<f64>, h: &mut DMatrix<f64>, g: &mut DVector<f64>, jrow: &mut DVector<f64>| {
        h.fill(0.0);
        g.fill(0.0);
        let c: [f64; NJ] = std::array::from_fn(|i| th[i].exp());
        let b = &th.as_slice()[NJ..];
        for o in obs {
            let w = 1.0 / o.sigma;
            let r = (o.value - o.predict(&c, b)) * w;
            jrow.fill(0.0);
            for i in 0..NJ {
                jrow[i] = if unseen[i] { 0.0 } else { o.sensitivity[i] * c[i] * w };
            }
            if let Some(j) = o.offset {
                jrow[NJ + j] = w;
            }
            h.ger(1.0, jrow, jrow, 1.0);
            g.axpy(r, jrow, 1.0);
        }
    };

    let mut cost = cost_at(&theta);
    let mut lambda = 1e-3;
    let mut converged = false;
    let mut iterations = 0;
    while iterations < options.max_iterations {
        iterations += 1;
        accumulate(&theta, &mut h, &mut g, &mut jrow);
        for i in 0..NJ {
            h[(i, i)] += prior_w;
            g[i] -= prior_w * (theta[i] - u0[i]);
        }
        let dmax = (0..p).map(|i| h[(i, i)]).fold(0.0, f64::max).max(1e-300);
        let mut accepted = false;
        let mut small_step = false;
        while lambda < 1e16 {
            a.copy_from(&h);
            for i in 0..p {
                a[(i, i)] += lambda * (h[(i, i)] + 1e-12 * dmax);
            }
            let Some(chol) = a.clone().cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let delta = chol.solve(&g);
            trial.copy_from(&theta);
            trial += &delta;
            for i in 0..NJ {
                trial[i] = trial[i].clamp(u0[i] - LOG_BOUND, u0[i] + LOG_BOUND);
            }
            let new_cost = cost_at(&trial);
            if new_cost.is_finite() && new_cost <= cost {
                let step_u = (0..NJ).map(|i| (trial[i] - theta[i]).abs()).fold(0.0, f64::max);
                let step_b = (NJ..p).map(|i| (trial[i] - theta[i]).abs() / (theta[i].abs() + 1e-9)).fold(0.0, f64::max);
                small_step = (step_u < 1e-10 && step_b < 1e-10) || cost - new_cost <= 1e-15 * cost;
                theta.copy_from(&trial);
                cost = new_cost;
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                break;
            }
            lambda *= 4.0;
        }
        if !accepted || small_step {
            converged = true;
            break;
        }
    }

    // information of the data alone at the solution
    accumulate(&theta, &mut h, &mut g, &mut jrow);
    let c: Joints = Joints::from_fn(|i, _| theta[i].exp());
    let b: Vec<f64> = theta.as_slice()[NJ..].to_vec();
    let chi2: f64 = {
        let ca: [f64; NJ] = std::array::from_fn(|i| c[i]);
        obs.iter().map(|o| ((o.value - o.predict(&ca, &b)) / o.sigma).powi(2)).sum()
    };
    let dof = m.saturating_sub(p);
    let residual_scale = if dof > 0 { (chi2 / dof as f64).max(1.0).sqrt() } else { 1.0 };

    // joint block with the offsets projected out (H_bb is diagonal: one offset per row)
    let mut schur = Matrix6::<f64>::from_fn(|i, j| h[(i, j)]);
    for k in 0..n_offsets {
        let hbb = h[(NJ + k, NJ + k)];
        for i in 0..NJ {
            for j in 0..NJ {
                schur[(i, j)] -= h[(i, NJ + k)] * h[(j, NJ + k)] / hbb;
            }
        }
    }
    let identifiability = identifiability_of(&schur, residual_scale, options.max_relative_std);

    // posterior covariance (data + prior) by an equilibrated pseudo-inverse
    let mut hp = h.clone();
    for i in 0..NJ {
        hp[(i, i)] += prior_w;
    }
    let (cov_theta, _) = guarded_inverse(&hp);
    let s2 = residual_scale * residual_scale;
    let mut covariance = Matrix6::<f64>::zeros();
    for i in 0..NJ {
        for j in 0..NJ {
            let v = cov_theta[(i, j)];
            covariance[(i, j)] = if v.is_infinite() { v } else { v * s2 * c[i] * c[j] };
        }
    }
    let relative_std = Joints::from_fn(|i, _| (cov_theta[(i, i)] * s2).sqrt());
    let std = Joints::from_fn(|i, _| relative_std[i] * c[i]);
    let offset_std: Vec<f64> = (0..n_offsets).map(|k| (cov_theta[(NJ + k, NJ + k)] * s2).sqrt()).collect();

    // warnings
    let raw_norm: [f64; NJ] = std::array::from_fn(|i| h[(i, i)].max(0.0).sqrt());
    let mut warnings = Vec::new();
    for i in 0..NJ {
        let n = i + 1;
        let prior_note =
            if prior_w > 0.0 { " (the prior holds it near the nominal value)" } else { " (it stays at the nominal value)" };
        if unseen[i] {
            let kind = WarningKind::NotSeen;
            warnings.push(JointWarning {
                joint: n,
                kind,
                message: format!("joint {n} is not seen by these tests{prior_note}: {}", advice(i, kind)),
            });
        } else if n_offsets > 0 && schur[(i, i)].max(0.0).sqrt() <= 1e-6 * raw_norm[i] {
            let kind = WarningKind::AbsorbedByOffsets;
            warnings.push(JointWarning {
                joint: n,
                kind,
                message: format!(
                    "joint {n} is seen only in a way the constant offsets also explain{prior_note}: {}",
                    advice(i, kind)
                ),
            });
        } else if !identifiability.identified[i] {
            let kind = WarningKind::WeaklyDetermined;
            let rel = identifiability.relative_std_from_data[i];
            let combo = weakest_combination(&identifiability, i);
            let rel_text = if rel.is_finite() { format!("+-{:.0} %", 100.0 * rel) } else { "unbounded".to_string() };
            warnings.push(JointWarning {
                joint: n,
                kind,
                message: format!(
                    "joint {n} is only weakly determined by these tests (relative std {rel_text} from the data alone, bound {:.0} %): they \
                     hardly constrain the combination {combo} of log compliances; {}",
                    100.0 * options.max_relative_std,
                    advice(i, kind)
                ),
            });
        }
        if (theta[i] - u0[i]).abs() > LOG_WARN {
            let kind = WarningKind::DrivenToBound;
            let dir = if theta[i] < u0[i] { "zero (an infinitely stiff joint)" } else { "infinity" };
            warnings.push(JointWarning {
                joint: n,
                kind,
                message: format!("joint {n}: the data push its compliance toward {dir}; {}", advice(i, kind)),
            });
        }
    }

    Ok(ComplianceFit {
        compliance: c,
        stiffness: c.map(|v| 1.0 / v),
        std,
        relative_std,
        covariance,
        offsets: b,
        offset_std,
        chi2,
        measurements: m,
        parameters: p,
        residual_scale,
        iterations,
        converged,
        prior_log_sigma: options.prior_log_sigma,
        identifiability,
        warnings,
    })
}

/// Singular values, vectors, condition number and per-joint relative standard deviations of the
/// data information `schur` (= G^T G of the weighted log-c design, offsets projected out).
pub(crate) fn identifiability_of(schur: &Matrix6<f64>, residual_scale: f64, max_relative_std: f64) -> Identifiability {
    let eig = schur.symmetric_eigen();
    let mut order: [usize; NJ] = std::array::from_fn(|i| i);
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let lmax = eig.eigenvalues[order[0]].max(0.0);
    let tiny = |s: f64| s * s <= 1e-24 * lmax || s == 0.0;
    // numerically null directions (below 1e-12 of the largest singular value) are reported as 0
    let singular_values: [f64; NJ] = std::array::from_fn(|j| {
        let s = eig.eigenvalues[order[j]].max(0.0).sqrt();
        if tiny(s) { 0.0 } else { s }
    });
    let right_singular_vectors = Matrix6::from_fn(|r, j| eig.eigenvectors[(r, order[j])]);
    let condition_number =
        if tiny(singular_values[NJ - 1]) { f64::INFINITY } else { singular_values[0] / singular_values[NJ - 1] };
    let relative_std_from_data = Joints::from_fn(|i, _| {
        let mut var = 0.0;
        for j in 0..NJ {
            let v = right_singular_vectors[(i, j)];
            if tiny(singular_values[j]) {
                if v.abs() > 1e-6 {
                    return f64::INFINITY;
                }
            } else {
                var += v * v / (singular_values[j] * singular_values[j]);
            }
        }
        var.sqrt() * residual_scale
    });
    let identified = std::array::from_fn(|i| relative_std_from_data[i] <= max_relative_std);
    let identified_combinations = singular_values.iter().filter(|&&s| !tiny(s) && residual_scale / s <= max_relative_std).count();
    Identifiability {
        singular_values,
        right_singular_vectors,
        condition_number,
        relative_std_from_data,
        identified,
        identified_combinations,
    }
}

/// The poorly constrained combination that contributes most to joint `i`'s variance, as text
/// ("+0.71 c4 - 0.70 c5").
fn weakest_combination(id: &Identifiability, i: usize) -> String {
    let contribution = |j: usize| {
        let s = id.singular_values[j];
        let v = id.right_singular_vectors[(i, j)];
        if s == 0.0 { if v.abs() > 1e-6 { f64::INFINITY } else { 0.0 } } else { v * v / (s * s) }
    };
    let j = (0..NJ).max_by(|&a, &b| contribution(a).total_cmp(&contribution(b))).unwrap_or(NJ - 1);
    let v = id.right_singular_vectors.column(j);
    let sign = if v[i] < 0.0 { -1.0 } else { 1.0 };
    let mut s = String::new();
    for k in 0..NJ {
        let x = sign * v[k];
        if x.abs() >= 0.2 {
            if s.is_empty() {
                s.push_str(&format!("{x:+.2} c{}", k + 1));
            } else {
                s.push_str(&format!(" {} {:.2} c{}", if x < 0.0 { '-' } else { '+' }, x.abs(), k + 1));
            }
        }
    }
    s
}

/// Inverse of a symmetric positive semi-definite matrix, equilibrated by its diagonal; parameters
/// with weight in a numerically null direction get an infinite variance and zero covariances.
/// Returns the inverse and whether it was regular.
pub(crate) fn guarded_inverse(h: &DMatrix<f64>) -> (DMatrix<f64>, bool) {
    let p = h.nrows();
    let d: Vec<f64> = (0..p).map(|i| if h[(i, i)] > 0.0 { 1.0 / h[(i, i)].sqrt() } else { 0.0 }).collect();
    let hs = DMatrix::from_fn(p, p, |i, j| h[(i, j)] * d[i] * d[j]);
    let eig = hs.symmetric_eigen();
    let lmax = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
    let null = |l: f64| l <= 1e-13 * lmax || lmax == 0.0;
    let mut unbounded = vec![false; p];
    for i in 0..p {
        if d[i] == 0.0 {
            unbounded[i] = true;
        }
        for j in 0..p {
            if null(eig.eigenvalues[j]) && eig.eigenvectors[(i, j)].abs() > 1e-6 {
                unbounded[i] = true;
            }
        }
    }
    let mut inv = DMatrix::<f64>::zeros(p, p);
    for j in 0..p {
        let l = eig.eigenvalues[j];
        if null(l) {
            continue;
        }
        let v = eig.eigenvectors.column(j);
        inv.ger(1.0 / l, &v, &v, 1.0);
    }
    let regular = !unbounded.iter().any(|&u| u);
    for i in 0..p {
        for j in 0..p {
            inv[(i, j)] =
                if unbounded[i] || unbounded[j] { if i == j { f64::INFINITY } else { 0.0 } } else { inv[(i, j)] * d[i] * d[j] };
        }
    }
    (inv, regular)
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::calibration::TestRng;
    use crate::kinematics::axis_rotation;
    use crate::robot::Robot;
    use nalgebra::Matrix3;

    /// The exact tool displacement `FK(q + K^-1 J^T w) - FK(q)` (translation [m] and rotation
    /// vector [rad]): an independent generator of measurements (not the linear model under test).
    pub(crate) fn exact_displacement(chain: &Chain, q: &Joints, tcp: &Frame, wrench: &Vector6<f64>, c: &Joints) -> Vector6<f64> {
        let mut jac = Matrix6::zeros();
        let p0 = chain.tool_jacobian(q, tcp, &mut jac);
        let dq = (jac.transpose() * wrench).component_mul(c);
        let p1 = chain.tool_pose(&(q + dq), tcp);
        let rot = rotation_vector(&(p1.r * p0.r.transpose()));
        let t = p1.p - p0.p;
        Vector6::new(t.x, t.y, t.z, rot.x, rot.y, rot.z)
    }

    /// Rotation vector (log map) of a rotation matrix, precise for small angles: from the skew
    /// part `vee(R - R^T)/2 = sin(theta) a` and `theta = atan2(sin, (tr R - 1)/2)`. (An angle from
    /// `acos((tr R - 1)/2)` alone keeps only ~1e-8 rad, coarser than the deflections tested.)
    pub(crate) fn rotation_vector(r: &Matrix3<f64>) -> Vector3<f64> {
        let v = Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5;
        let sin = v.norm();
        if sin == 0.0 {
            return Vector3::zeros();
        }
        let theta = sin.atan2(0.5 * (r.trace() - 1.0));
        v * (theta / sin)
    }

    /// Random poses spread over the GP225 workspace (inside the limits, away from the wrist
    /// singularity), random TCP offsets and wrenches; noisy translations (+ rotations if `rot`).
    /// The loads are sized like a careful real test (forces 200-500 N, moments of a few N m, the
    /// TCP within 40 mm of the tool axis), so that the joint deflections stay small enough for the
    /// first-order model: its error against the exact deflection is below a fifth of the noise
    /// ([`linearization_error_in_sigmas`] checks it). Soft joint 6 (4850 N m/rad) sets the limit:
    /// the second-order error is about `r dtheta^2 / 2`.
    pub(crate) fn synthetic_tests(
        chain: &Chain,
        c_true: &Joints,
        n: usize,
        noise: f64,
        rot: bool,
        rng: &mut TestRng,
    ) -> Vec<LoadTest> {
        let robot = Robot::gp225();
        (0..n)
            .map(|k| {
                let q = Joints::from_fn(|i, _| {
                    let [lo, hi] = robot.joints[i].limits;
                    let (lo, hi) = match i {
                        1 => (-0.5, 0.9),
                        2 => (-0.8, 0.9),
                        3 | 5 => (-2.5, 2.5),
                        4 => (0.4, 1.8),
                        _ => (lo * 0.8, hi * 0.8),
                    };
                    rng.range(lo, hi) * if i == 4 && rng.uniform() < 0.5 { -1.0 } else { 1.0 }
                });
                let tcp = Frame {
                    r: axis_rotation(&Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize(), rng.range(0.0, 0.5)),
                    p: Vector3::new(rng.range(-0.04, 0.04), rng.range(-0.04, 0.04), rng.range(0.2, 0.4)),
                };
                let f = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize() * rng.range(200.0, 500.0);
                let mm = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * 5.0;
                let wrench = Vector6::new(f.x, f.y, f.z, mm.x, mm.y, mm.z);
                let exact = exact_displacement(chain, &q, &tcp, &wrench, c_true);
                let mut sigma = Vector6::from_element(noise);
                for m in 3..6 {
                    sigma[m] = noise / 0.3;
                }
                let displacement = Vector6::from_fn(|m, _| exact[m] + sigma[m] * rng.normal());
                let measured = [true, true, true, rot, rot, rot];
                LoadTest { q, tcp, wrench, displacement, sigma, measured, group: format!("g{}", k % 5) }
            })
            .collect()
    }

    /// Root-mean-square of `(exact - first-order) / sigma` over the measured components of
    /// `tests` at the compliances `c`: how far the data are from the regime of the linear model
    /// (its square is what the linearization adds to the expected chi2/dof of 1).
    pub(crate) fn linearization_error_in_sigmas(chain: &Chain, tests: &[LoadTest], c: &Joints) -> f64 {
        let (mut sum, mut n) = (0.0, 0usize);
        for t in tests {
            let e = exact_displacement(chain, &t.q, &t.tcp, &t.wrench, c);
            let l = predict_load_test(chain, t, c);
            for m in (0..6).filter(|&m| t.measured[m]) {
                sum += ((e[m] - l[m]) / t.sigma[m]).powi(2);
                n += 1;
            }
        }
        (sum / n.max(1) as f64).sqrt()
    }

    pub(crate) fn gp225() -> (Chain, Joints) {
        let robot = Robot::gp225();
        (Chain::new(&robot), robot.stiffness().map(|k| 1.0 / k))
    }

    /// A "true" robot that differs from the nominal one by up to a factor 2 per joint.
    pub(crate) fn true_compliance(c0: &Joints) -> Joints {
        let f = [1.6, 0.7, 1.3, 0.55, 1.9, 1.25];
        Joints::from_fn(|i, _| c0[i] * f[i])
    }

    #[test]
    fn sensitivity_matches_finite_difference_of_the_exact_deflection() {
        // column i = d dx / d c_i: compare with a central difference of the exact FK(q + dtheta).
        let (chain, c0) = gp225();
        let q = Joints::from_fn(|i, _| [10.0f64, 20.0, -15.0, 30.0, -50.0, 40.0][i].to_radians());
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.05, -0.03, 0.3) };
        let w = Vector6::new(200.0, -100.0, 300.0, 10.0, -5.0, 20.0);
        let s = load_test_sensitivity(&chain, &q, &tcp, &w);
        for i in 0..NJ {
            let h = c0[i] * 1e-3;
            let mut cp = Joints::zeros();
            cp[i] = h;
            let d =
                (exact_displacement(&chain, &q, &tcp, &w, &cp) - exact_displacement(&chain, &q, &tcp, &w, &(-cp))) / (2.0 * h);
            let col = s.column(i).into_owned();
            assert!((d - col).norm() <= 1e-6 * col.norm() + 1e-12, "joint {}: {:?} vs {:?}", i + 1, d.as_slice(), col.as_slice());
        }
    }

    #[test]
    fn calibration_load_tests_recover_true_compliance_within_three_sigma() {
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        for seed in 1..=5u64 {
            let mut rng = TestRng::new(seed);
            let tests = synthetic_tests(&chain, &c_true, 40, 5e-6, seed % 2 == 0, &mut rng);
            // the generator's exact deflections are within the first-order regime (else chi2/dof
            // would measure the linearization, not the noise): an rms error of 0.25 sigma adds at
            // most 0.06 to the expected chi2/dof, below its sampling sd (sqrt(2/dof) > 0.09 here)
            let lin = linearization_error_in_sigmas(&chain, &tests, &c_true);
            assert!(lin < 0.25, "seed {seed}: rms linearization error {lin} sigma");
            let fit = match identify_from_load_tests(&chain, &tests, &options) {
                Ok(f) => f,
                Err(e) => panic!("seed {seed}: {e}"),
            };
            assert!(fit.converged, "seed {seed}");
            assert!(fit.warnings.is_empty(), "seed {seed}: {:?}", fit.warnings);
            assert!(fit.identifiability.all_identified() && fit.identifiability.condition_number.is_finite());
            for i in 0..NJ {
                let z = (fit.compliance[i] - c_true[i]) / fit.std[i];
                assert!(
                    z.abs() < 3.0,
                    "seed {seed} joint {}: c = {:e} true {:e} std {:e}",
                    i + 1,
                    fit.compliance[i],
                    c_true[i],
                    fit.std[i]
                );
                // the estimate is informative: far tighter than the factor-2 difference to nominal
                assert!(fit.relative_std[i] < 0.1, "seed {seed} joint {}: rel std {}", i + 1, fit.relative_std[i]);
            }
            // the noise model is right, so chi2/dof is near 1
            let dof = (fit.measurements - fit.parameters) as f64;
            assert!((fit.chi2 / dof - 1.0).abs() < 0.5, "seed {seed}: chi2/dof {}", fit.chi2 / dof);
        }
    }

    #[test]
    fn calibration_covariance_matches_the_scatter_over_seeds() {
        // Monte Carlo oracle: the reported std of each c_i equals the spread of the estimates over
        // independent noise draws on the same design (within sampling error of 60 draws).
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let mut rng = TestRng::new(99);
        let design = synthetic_tests(&chain, &c_true, 30, 5e-6, false, &mut rng);
        let exact: Vec<Vector6<f64>> =
            design.iter().map(|t| exact_displacement(&chain, &t.q, &t.tcp, &t.wrench, &c_true)).collect();
        let draws = 60;
        let mut sum = Joints::zeros();
        let mut sum2 = Joints::zeros();
        let mut reported = Joints::zeros();
        for _ in 0..draws {
            let tests: Vec<LoadTest> = design
                .iter()
                .zip(&exact)
                .map(|(t, e)| LoadTest { displacement: Vector6::from_fn(|m, _| e[m] + t.sigma[m] * rng.normal()), ..t.clone() })
                .collect();
            let fit = identify_from_load_tests(&chain, &tests, &options).unwrap_or_else(|e| panic!("{e}"));
            sum += fit.compliance;
            sum2 += fit.compliance.component_mul(&fit.compliance);
            reported += fit.std / draws as f64;
        }
        for i in 0..NJ {
            let mean = sum[i] / draws as f64;
            let sd = (sum2[i] / draws as f64 - mean * mean).max(0.0).sqrt();
            let ratio = sd / reported[i];
            assert!((0.65..1.5).contains(&ratio), "joint {}: scatter {sd:e} vs reported {:e}", i + 1, reported[i]);
        }
    }

    #[test]
    fn calibration_missing_joint_six_is_detected_and_named() {
        // TCP on the tool axis, forces only, translations only: joint 6 (the tool-axis roll) is
        // neither loaded nor observed.
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let mut rng = TestRng::new(7);
        let mut tests = synthetic_tests(&chain, &c_true, 30, 5e-6, false, &mut rng);
        for t in &mut tests {
            t.tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
            t.wrench.fixed_rows_mut::<3>(3).fill(0.0);
            let e = exact_displacement(&chain, &t.q, &t.tcp, &t.wrench, &c_true);
            t.displacement = Vector6::from_fn(|m, _| e[m] + t.sigma[m] * rng.normal());
        }
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let fit = identify_from_load_tests(&chain, &tests, &options).unwrap_or_else(|e| panic!("{e}"));
        let w6: Vec<&JointWarning> = fit.warnings.iter().filter(|w| w.joint == 6).collect();
        assert_eq!(w6.len(), 1, "{:?}", fit.warnings);
        assert_eq!(w6[0].kind, WarningKind::NotSeen);
        assert!(w6[0].message.starts_with("joint 6 is not seen by these tests"), "{}", w6[0].message);
        assert!(w6[0].message.contains("moment about the tool axis or an offset TCP"), "{}", w6[0].message);
        assert!(fit.warnings.iter().all(|w| w.joint == 6), "only joint 6 is flagged: {:?}", fit.warnings);
        assert!(fit.std[5].is_infinite() && !fit.identifiability.identified[5]);
        assert!(fit.identifiability.condition_number.is_infinite());
        assert_eq!(fit.identifiability.singular_values[5], 0.0);
        // the null combination is joint 6 alone
        assert!(fit.identifiability.right_singular_vectors[(5, 5)].abs() > 0.999);
        // the other five are still recovered within 3 sigma
        for i in 0..5 {
            assert!(((fit.compliance[i] - c_true[i]) / fit.std[i]).abs() < 3.0, "joint {}", i + 1);
        }
        // with a prior the joint stays at nominal with the prior's uncertainty
        let fit = identify_from_load_tests(&chain, &tests, &options.clone().with_prior(0.7)).unwrap_or_else(|e| panic!("{e}"));
        assert!((fit.compliance[5] / c0[5] - 1.0).abs() < 1e-9);
        assert!((fit.relative_std[5] - 0.7).abs() < 1e-6, "{}", fit.relative_std[5]);
        assert!(fit.warnings.iter().any(|w| w.joint == 6 && w.message.contains("prior")));
    }

    #[test]
    fn calibration_prior_pulls_toward_nominal_in_log_space() {
        // Oracle: the estimate is a stationary point of the stated objective
        //   sum_k ((y_k - a_k . c)/sigma_k)^2 + sum_i ((ln c_i - ln c0_i)/sp)^2,
        // checked by central differences of that objective written out here.
        let (chain, c0) = gp225();
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
        let w = Vector6::new(0.0, 500.0, 0.0, 0.0, 0.0, 0.0);
        let s = load_test_sensitivity(&chain, &q, &tcp, &w);
        let y = (s * (c0 * 1.5))[1];
        let test = LoadTest {
            q,
            tcp,
            wrench: w,
            displacement: Vector6::new(0.0, y, 0.0, 0.0, 0.0, 0.0),
            sigma: Vector6::from_element(2e-5),
            measured: [false, true, false, false, false, false],
            group: "a".into(),
        };
        let sp = 0.3;
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c)).with_prior(sp);
        let fit = identify_from_load_tests(&chain, &[test], &options).unwrap_or_else(|e| panic!("{e}"));
        let objective = |u: &[f64; NJ]| {
            let c: Vec<f64> = u.iter().map(|v| v.exp()).collect();
            let pred: f64 = (0..NJ).map(|i| s[(1, i)] * c[i]).sum();
            ((y - pred) / 2e-5).powi(2) + (0..NJ).map(|i| ((u[i] - c0[i].ln()) / sp).powi(2)).sum::<f64>()
        };
        let u: [f64; NJ] = std::array::from_fn(|i| fit.compliance[i].ln());
        for i in 0..NJ {
            let h = 1e-5;
            let (mut up, mut um) = (u, u);
            up[i] += h;
            um[i] -= h;
            let grad = (objective(&up) - objective(&um)) / (2.0 * h);
            assert!(grad.abs() < 1e-4, "joint {}: gradient {grad}", i + 1);
        }
        // between nominal and the data: the prediction moved toward y
        let pred = (s * fit.compliance)[1];
        let nominal = (s * c0)[1];
        assert!((pred - nominal) * (y - nominal) > 0.0 && (pred - nominal).abs() < (y - nominal).abs());
    }

    #[test]
    fn calibration_bad_input_is_an_error_not_a_panic() {
        let (chain, c0) = gp225();
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let mut rng = TestRng::new(3);
        let tests = synthetic_tests(&chain, &c0, 4, 5e-6, false, &mut rng);
        // too few: one test = 3 components < 6 compliances
        let e = identify_from_load_tests(&chain, &tests[..1], &options).err().map(|e| e.0).unwrap_or_default();
        assert!(e.contains("too few measurements: 3 measured components"), "{e}");
        assert!(identify_from_load_tests(&chain, &[], &options).is_err());
        // with a prior one test is enough
        assert!(identify_from_load_tests(&chain, &tests[..1], &options.clone().with_prior(0.5)).is_ok());
        let mut bad = tests.clone();
        bad[2].displacement[1] = f64::NAN;
        let e = identify_from_load_tests(&chain, &bad, &options).err().map(|e| e.0).unwrap_or_default();
        assert!(e.contains("load test 3") && e.contains("dy"), "{e}");
        let mut bad = tests.clone();
        bad[1].sigma[0] = 0.0;
        let e = identify_from_load_tests(&chain, &bad, &options).err().map(|e| e.0).unwrap_or_default();
        assert!(e.contains("load test 2") && e.contains("standard deviation of dx"), "{e}");
        let mut bad = tests.clone();
        bad[0].q[2] = f64::NAN;
        assert!(identify_from_load_tests(&chain, &bad, &options).is_err());
        let mut bad = tests;
        bad[3].measured = [false; 6];
        assert!(identify_from_load_tests(&chain, &bad, &options).is_err());
    }
}
