//! Experiment design for the load-test identification: greedy D-optimal choice of load tests.
//!
//! Each candidate load test `k` contributes the weighted design block `G_k` (rows: its measured
//! components divided by their sigmas; columns: `d dx / d log c_i = J_i (J_i^T w) c0_i`, the
//! sensitivity of [`load_test_sensitivity`] in the log coordinates of the estimator, at the
//! nominal compliances `c0`). The information of a set of tests is `M = eps I + sum_k G_k^T G_k`
//! (`eps`: a small regulariser, [`PlanOptions::regularizer`] times the mean candidate trace, that
//! makes the first choices well defined).
//!
//! **Greedy D-optimal design** (Fedorov's sequential algorithm, *Theory of Optimal Experiments*,
//! 1972, ch. 4; Atkinson, Donev & Tobias, *Optimum Experimental Designs*, 2007, ch. 11): at each
//! step add the candidate with the largest gain in `log det M`, which by the matrix determinant
//! lemma is
//!
//! ```text
//! gain_k = log det(I + G_k M^-1 G_k^T)        (m_k x m_k, m_k <= 6 measured components)
//! ```
//!
//! so a scan over the candidates costs one 6x6 product and a 6x6 Cholesky each, never the
//! determinant of an updated `M`. After a choice `M^-1` is recomputed from `M` (a 6x6 Cholesky,
//! cheaper than one scan and free of the cancellation of repeated Woodbury updates).
//! Candidates may be chosen more than once (a repeat halves the variance of what it measures).
//! The greedy stops when every joint is identified (predicted relative std of `c_i` at most
//! [`PlanOptions::max_relative_std`]), the condition number of the weighted design
//! (`sqrt(cond M)`, as [`Identifiability::condition_number`] measures it) is at most
//! [`PlanOptions::max_condition`] and at least [`PlanOptions::min_tests`] tests are chosen; or
//! when [`PlanOptions::max_tests`] is reached or no candidate adds information, and then the
//! plan says it is not sufficient ([`ExperimentPlan::sufficient`] false, with the reason).
//!
//! The predicted standard deviations assume the candidates' sigmas are right and the robot is
//! near nominal: the condition number of the design evaluated at other compliances `c` differs
//! by at most the ratio `max(c/c0) / min(c/c0)` (column scaling).
//!
//! API: [`CandidateTest`], [`PlanOptions`], [`plan_load_tests`] -> [`ExperimentPlan`] with
//! [`PlannedTest`]s ranked by information gain; [`CandidateGrid`] and [`generate_candidates`]
//! (TCP positions x orientations x wrenches, through the inverse kinematics).

use super::CalibrationError;
use super::compliance_identification::{COMPONENT_NAMES, Identifiability, LoadTest, identifiability_of, load_test_sensitivity};
use crate::inverse_kinematics::{IkSolutions, IkSolver};
use crate::kinematics::Chain;
use crate::robot::{Frame, Joints, NJ};
use nalgebra::{Matrix3, Matrix6, Vector3, Vector6};
use rayon::prelude::*;

/// A load test that could be run: pose, TCP, wrench and what would be measured how well.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateTest {
    /// Controller joint values [rad].
    pub q: Joints,
    /// Flange -> TCP [m].
    pub tcp: Frame,
    /// Wrench at the TCP in the base frame `[F (N); M (N m)]`.
    pub wrench: Vector6<f64>,
    /// Expected standard deviation of each component [m; rad].
    pub sigma: Vector6<f64>,
    /// Which components would be measured.
    pub measured: [bool; 6],
    /// Pose group / configuration label, copied to the load test.
    pub group: String,
}

impl CandidateTest {
    /// The load test this candidate becomes once its displacement is measured.
    pub fn to_load_test(&self, displacement: Vector6<f64>) -> LoadTest {
        LoadTest {
            q: self.q,
            tcp: self.tcp,
            wrench: self.wrench,
            displacement,
            sigma: self.sigma,
            measured: self.measured,
            group: self.group.clone(),
        }
    }
}

/// Settings of [`plan_load_tests`].
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOptions {
    /// Nominal compliances `c0` [rad/(N m)] at which the design is evaluated.
    pub nominal_compliance: Joints,
    /// Upper bound of the condition number of the weighted design (e.g. 30).
    pub max_condition: f64,
    /// Upper bound of each joint's predicted relative standard deviation (e.g. 0.05 = 5 %).
    pub max_relative_std: f64,
    /// Fewest tests to choose (enough degrees of freedom to check the residuals; e.g. 8).
    pub min_tests: usize,
    /// Most tests to choose.
    pub max_tests: usize,
    /// `eps` of the information `M = eps I + ...`, relative to the mean candidate trace (e.g. 1e-6).
    pub regularizer: f64,
}

impl PlanOptions {
    /// Defaults around nominal stiffnesses `k0` [N m/rad]: condition <= 30, relative std <= 5 %,
    /// 8 to 60 tests, regulariser 1e-6.
    pub fn from_stiffness(k0: &Joints) -> Self {
        PlanOptions {
            nominal_compliance: k0.map(|k| 1.0 / k),
            max_condition: 30.0,
            max_relative_std: 0.05,
            min_tests: 8,
            max_tests: 60,
            regularizer: 1e-6,
        }
    }
}

/// One chosen test, in the order of choice (= ranked by information gain at the time).
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedTest {
    /// Index into the candidates.
    pub candidate: usize,
    /// Increase of `log det M` when it was added [nats].
    pub information_gain: f64,
    /// Condition number of the design after it was added (infinite until six independent
    /// combinations are measured).
    pub condition_after: f64,
}

/// The result of [`plan_load_tests`].
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentPlan {
    /// The chosen tests in order of choice.
    pub tests: Vec<PlannedTest>,
    /// Condition number of the whole design (data only, without the regulariser).
    pub condition_number: f64,
    /// Predicted relative standard deviation of each `c_i` (infinite if not identifiable).
    pub predicted_relative_std: Joints,
    /// Predicted standard deviation of each `c_i` at nominal [rad/(N m)].
    pub predicted_std: Joints,
    /// Identifiability of the design at the nominal compliances (as the estimator would report
    /// it for noise-free data).
    pub identifiability: Identifiability,
    /// Whether every joint is identified and the condition bound is met.
    pub sufficient: bool,
    /// Plain-language summary; says why when the plan is not sufficient.
    pub message: String,
}

/// Weighted log-c design block of a candidate (rows of unmeasured components are zero).
fn design_block(chain: &Chain, c: &CandidateTest, c0: &Joints) -> Matrix6<f64> {
    let mut g = load_test_sensitivity(chain, &c.q, &c.tcp, &c.wrench);
    for m in 0..6 {
        let w = if c.measured[m] { 1.0 / c.sigma[m] } else { 0.0 };
        g.row_mut(m).scale_mut(w);
    }
    for i in 0..NJ {
        g.column_mut(i).scale_mut(c0[i]);
    }
    g
}

fn validate_candidate(k: usize, c: &CandidateTest) -> Result<(), CalibrationError> {
    let name = || format!("candidate {} (group '{}')", k + 1, c.group);
    let finite = c.q.iter().chain(c.tcp.p.iter()).chain(c.tcp.r.iter()).chain(c.wrench.iter()).all(|v| v.is_finite());
    if !finite {
        return Err(CalibrationError(format!("{}: the pose, TCP or wrench has a non-finite value", name())));
    }
    for m in 0..6 {
        if c.measured[m] && !(c.sigma[m].is_finite() && c.sigma[m] > 0.0) {
            return Err(CalibrationError(format!(
                "{}: the standard deviation of {} must be finite and > 0, got {}",
                name(),
                COMPONENT_NAMES[m],
                c.sigma[m]
            )));
        }
    }
    Ok(())
}

/// `log det(I + G M^-1 G^T)` [nats] (matrix determinant lemma); `-inf` if not positive definite.
fn determinant_lemma_gain(g: &Matrix6<f64>, minv: &Matrix6<f64>) -> f64 {
    let mut cap = g * minv * g.transpose();
    for d in 0..6 {
        cap[(d, d)] += 1.0;
    }
    match cap.cholesky() {
        Some(ch) => {
            let l = ch.l_dirty();
            (0..6).map(|d| l[(d, d)].ln()).sum::<f64>() * 2.0
        }
        None => f64::NEG_INFINITY,
    }
}

/// Condition number `sqrt(cond(info))` and predicted relative stds of a data information matrix.
fn summarize(info: &Matrix6<f64>, max_relative_std: f64) -> Identifiability {
    identifiability_of(info, 1.0, max_relative_std)
}

/// Choose load tests from `candidates` by greedy D-optimal design (module doc).
pub fn plan_load_tests(
    chain: &Chain,
    candidates: &[CandidateTest],
    options: &PlanOptions,
) -> Result<ExperimentPlan, CalibrationError> {
    if candidates.is_empty() {
        return Err(CalibrationError("no candidate load tests to choose from".into()));
    }
    let c0 = &options.nominal_compliance;
    if !c0.iter().all(|c| c.is_finite() && *c > 0.0) {
        return Err(CalibrationError("the nominal compliances must be finite and > 0 rad/(N m)".into()));
    }
    if !(options.max_condition > 1.0 && options.max_relative_std > 0.0 && options.regularizer > 0.0) {
        return Err(CalibrationError(format!(
            "plan options: max_condition must be > 1, max_relative_std and regularizer > 0 (got {}, {}, {})",
            options.max_condition, options.max_relative_std, options.regularizer
        )));
    }
    if options.max_tests == 0 || options.min_tests > options.max_tests {
        return Err(CalibrationError(format!(
            "plan options: need 1 <= min_tests <= max_tests (got {} and {})",
            options.min_tests, options.max_tests
        )));
    }
    for (k, c) in candidates.iter().enumerate() {
        validate_candidate(k, c)?;
    }
    let blocks: Vec<Matrix6<f64>> = candidates.iter().map(|c| design_block(chain, c, c0)).collect();
    let mean_trace = blocks.iter().map(|g| g.norm_squared()).sum::<f64>() / blocks.len() as f64;
    if !(mean_trace.is_finite() && mean_trace > 0.0) {
        return Err(CalibrationError("the candidates carry no information (zero wrenches or nothing measured)".into()));
    }
    let eps = options.regularizer * mean_trace;
    let mut info = Matrix6::<f64>::zeros();
    let mut minv = Matrix6::<f64>::identity() / eps;
    let mut tests = Vec::new();
    let mut last = summarize(&info, options.max_relative_std);
    let mut stalled = false;
    while tests.len() < options.max_tests {
        // the scan over the candidates: independent, in parallel; ties go to the lowest index
        let (gain, k) = blocks
            .par_iter()
            .enumerate()
            .map(|(k, g)| (determinant_lemma_gain(g, &minv), k))
            .reduce(|| (f64::NEG_INFINITY, usize::MAX), |a, b| if b.0 > a.0 || (b.0 == a.0 && b.1 < a.1) { b } else { a });
        if k == usize::MAX || gain < 1e-12 {
            stalled = true;
            break;
        }
        let g = &blocks[k];
        info += g.transpose() * g;
        let m = info + Matrix6::identity() * eps;
        minv = match m.cholesky() {
            Some(ch) => ch.inverse(),
            None => return Err(CalibrationError("the information matrix lost positive definiteness".into())),
        };
        last = summarize(&info, options.max_relative_std);
        tests.push(PlannedTest { candidate: k, information_gain: gain, condition_after: last.condition_number });
        let done = last.all_identified() && last.condition_number <= options.max_condition && tests.len() >= options.min_tests;
        if done {
            break;
        }
    }
    let sufficient = last.all_identified() && last.condition_number <= options.max_condition;
    let predicted_relative_std = last.relative_std_from_data;
    let predicted_std = predicted_relative_std.component_mul(c0);
    let message = if sufficient {
        format!(
            "{} load tests identify all six joint compliances: condition number {:.1} (bound {:.1}), predicted relative std {:.1} % at worst",
            tests.len(),
            last.condition_number,
            options.max_condition,
            100.0 * predicted_relative_std.max()
        )
    } else {
        let missing: Vec<String> = (0..NJ).filter(|&i| !last.identified[i]).map(|i| (i + 1).to_string()).collect();
        let why = if stalled {
            "no candidate adds information".to_string()
        } else {
            format!("the limit of {} tests was reached", options.max_tests)
        };
        format!(
            "NOT SUFFICIENT: {why}; condition number {:.3e} (bound {:.1}){}. Add candidates with other postures, force directions or \
             moments, or an offset TCP",
            last.condition_number,
            options.max_condition,
            if missing.is_empty() { String::new() } else { format!(", joints not identified: {}", missing.join(", ")) }
        )
    };
    Ok(ExperimentPlan {
        tests,
        condition_number: last.condition_number,
        predicted_relative_std,
        predicted_std,
        identifiability: last,
        sufficient,
        message,
    })
}

/// A grid of candidate load tests: every TCP position x tool orientation that the inverse
/// kinematics reaches inside the limits, on every IK branch, with every wrench.
#[derive(Debug, Clone, PartialEq)]
pub struct CandidateGrid {
    /// Flange -> TCP of the load tool [m].
    pub tcp: Frame,
    /// TCP positions in the base frame [m] (e.g. a box above the table).
    pub positions: Vec<Vector3<f64>>,
    /// TCP orientations in the base frame (rotation matrices).
    pub orientations: Vec<Matrix3<f64>>,
    /// Wrenches at the TCP in the base frame `[F (N); M (N m)]` (within the payload).
    pub wrenches: Vec<Vector6<f64>>,
    /// Standard deviation of each measured component [m; rad].
    pub sigma: Vector6<f64>,
    /// Which components are measured.
    pub measured: [bool; 6],
    /// Joint-limit margin of the IK [rad].
    pub limit_margin: f64,
}

/// All candidates of a grid (group label: configuration, e.g. "front/up/noflip").
pub fn generate_candidates(solver: &IkSolver, grid: &CandidateGrid) -> Vec<CandidateTest> {
    let tcp_inv = grid.tcp.inverse();
    let mut sols = IkSolutions::default();
    let mut out = Vec::new();
    for p in &grid.positions {
        for r in &grid.orientations {
            let flange = Frame { r: *r, p: *p }.compose(&tcp_inv);
            solver.solve(&flange, grid.limit_margin, &mut sols);
            for s in sols.as_slice() {
                for w in &grid.wrenches {
                    out.push(CandidateTest {
                        q: s.q,
                        tcp: grid.tcp,
                        wrench: *w,
                        sigma: grid.sigma,
                        measured: grid.measured,
                        group: s.configuration.label(),
                    });
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::TestRng;
    use crate::calibration::compliance_identification::tests::{exact_displacement, gp225, synthetic_tests, true_compliance};
    use crate::calibration::compliance_identification::{IdentificationOptions, identify_from_load_tests};
    use crate::kinematics::axis_rotation;
    use crate::robot::Robot;

    fn candidates_from_tests(tests: &[LoadTest]) -> Vec<CandidateTest> {
        tests
            .iter()
            .map(|t| CandidateTest {
                q: t.q,
                tcp: t.tcp,
                wrench: t.wrench,
                sigma: t.sigma,
                measured: t.measured,
                group: t.group.clone(),
            })
            .collect()
    }

    #[test]
    fn calibration_gain_equals_log_det_increase() {
        // Oracle: the determinant lemma gain equals log det(M + G^T G) - log det(M) computed directly.
        let (chain, c0) = gp225();
        let mut rng = TestRng::new(5);
        let cands = candidates_from_tests(&synthetic_tests(&chain, &c0, 50, 5e-6, true, &mut rng));
        let options = PlanOptions {
            min_tests: 10,
            max_tests: 10,
            max_condition: 1.0001,
            ..PlanOptions::from_stiffness(&c0.map(|c| 1.0 / c))
        };
        let plan = plan_load_tests(&chain, &cands, &options).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(plan.tests.len(), 10);
        let blocks: Vec<Matrix6<f64>> = cands.iter().map(|c| design_block(&chain, c, &c0)).collect();
        let mean_trace = blocks.iter().map(|g| g.norm_squared()).sum::<f64>() / blocks.len() as f64;
        let mut m = Matrix6::identity() * options.regularizer * mean_trace;
        for t in &plan.tests {
            let g = &blocks[t.candidate];
            let next = m + g.transpose() * g;
            let direct = next.determinant().ln() - m.determinant().ln();
            assert!((direct - t.information_gain).abs() < 1e-6 * direct.abs().max(1.0), "{direct} vs {}", t.information_gain);
            // greedy: no other candidate had a larger gain at that step
            for h in &blocks {
                let alt = (m + h.transpose() * h).determinant().ln() - m.determinant().ln();
                assert!(alt <= direct * (1.0 + 1e-9) + 1e-9);
            }
            m = next;
        }
        // gains are non-increasing (submodularity of log det)
        assert!(plan.tests.windows(2).all(|w| w[1].information_gain <= w[0].information_gain * (1.0 + 1e-9)));
    }

    #[test]
    fn calibration_planned_experiment_identifies_all_six_joints_with_the_promised_condition() {
        // Candidates from a grid above a table (through the IK): forces along +-x, +-y, +-z of
        // 500 N and moments of 50 N m about the tool axis, offset TCP; translations measured.
        let robot = Robot::gp225();
        let (chain, c0) = gp225();
        let solver = IkSolver::new(&robot).unwrap_or_else(|e| panic!("{e}"));
        let mut positions = Vec::new();
        for x in [1.6, 1.9, 2.2] {
            for y in [-0.4, 0.0, 0.4] {
                for z in [0.7, 1.0] {
                    positions.push(Vector3::new(x, y, z));
                }
            }
        }
        let down = Matrix3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, -1.0);
        let orientations: Vec<Matrix3<f64>> = [0.0f64, 0.6, -0.6]
            .iter()
            .flat_map(|&a| [down * axis_rotation(&Vector3::z(), a), down * axis_rotation(&Vector3::x(), 0.4 + a)])
            .collect();
        let mut wrenches = Vec::new();
        for d in 0..3 {
            for s in [-1.0, 1.0] {
                let mut w = Vector6::zeros();
                w[d] = 500.0 * s;
                wrenches.push(w);
            }
        }
        let grid = CandidateGrid {
            tcp: Frame { r: Matrix3::identity(), p: Vector3::new(0.08, 0.0, 0.3) },
            positions,
            orientations,
            wrenches,
            sigma: Vector6::from_element(5e-6),
            measured: [true, true, true, false, false, false],
            limit_margin: 0.05,
        };
        let cands = generate_candidates(&solver, &grid);
        assert!(cands.len() > 500, "{}", cands.len());
        let options = PlanOptions::from_stiffness(&robot.stiffness());
        let plan = plan_load_tests(&chain, &cands, &options).unwrap_or_else(|e| panic!("{e}"));
        assert!(plan.sufficient, "{}", plan.message);
        assert!(plan.condition_number <= options.max_condition && plan.predicted_relative_std.max() <= options.max_relative_std);
        // Run the planned tests on a "true" robot (exact deflection + noise) and identify.
        let c_true = true_compliance(&c0);
        let spread = (0..NJ).map(|i| c_true[i] / c0[i]).fold(0.0, f64::max)
            / (0..NJ).map(|i| c_true[i] / c0[i]).fold(f64::INFINITY, f64::min);
        let id_options = IdentificationOptions::from_stiffness(&robot.stiffness());
        for seed in 1..=3u64 {
            let mut rng = TestRng::new(seed);
            let tests: Vec<LoadTest> = plan
                .tests
                .iter()
                .map(|p| {
                    let c = &cands[p.candidate];
                    let e = exact_displacement(&chain, &c.q, &c.tcp, &c.wrench, &c_true);
                    c.to_load_test(Vector6::from_fn(|m, _| e[m] + c.sigma[m] * rng.normal()))
                })
                .collect();
            let fit = identify_from_load_tests(&chain, &tests, &id_options).unwrap_or_else(|e| panic!("{e}"));
            assert!(fit.warnings.is_empty(), "{:?}", fit.warnings);
            assert!(fit.identifiability.all_identified());
            assert!(
                fit.identifiability.condition_number <= options.max_condition * spread,
                "{}",
                fit.identifiability.condition_number
            );
            for i in 0..NJ {
                assert!(((fit.compliance[i] - c_true[i]) / fit.std[i]).abs() < 3.0, "seed {seed} joint {}", i + 1);
            }
        }
        // Noise-free data at nominal: the estimator's identifiability equals the plan's promise.
        let tests: Vec<LoadTest> = plan
            .tests
            .iter()
            .map(|p| {
                let c = &cands[p.candidate];
                c.to_load_test(load_test_sensitivity(&chain, &c.q, &c.tcp, &c.wrench) * c0)
            })
            .collect();
        let fit = identify_from_load_tests(&chain, &tests, &id_options).unwrap_or_else(|e| panic!("{e}"));
        let ratio = fit.identifiability.condition_number / plan.condition_number;
        assert!((ratio - 1.0).abs() < 1e-6, "{ratio}");
        for i in 0..NJ {
            assert!((fit.identifiability.relative_std_from_data[i] / plan.predicted_relative_std[i] - 1.0).abs() < 1e-6);
        }
    }

    #[test]
    fn calibration_plan_without_tool_axis_excitation_says_not_sufficient() {
        // TCP on the tool axis and forces only: joint 6 can never be identified.
        let (chain, c0) = gp225();
        let mut rng = TestRng::new(8);
        let mut cands = candidates_from_tests(&synthetic_tests(&chain, &c0, 200, 5e-6, false, &mut rng));
        for c in &mut cands {
            c.tcp = Frame { r: Matrix3::identity(), p: Vector3::new(0.0, 0.0, 0.3) };
            c.wrench.fixed_rows_mut::<3>(3).fill(0.0);
        }
        let plan =
            plan_load_tests(&chain, &cands, &PlanOptions::from_stiffness(&c0.map(|c| 1.0 / c))).unwrap_or_else(|e| panic!("{e}"));
        assert!(!plan.sufficient);
        assert!(
            plan.message.starts_with("NOT SUFFICIENT") && plan.message.contains("joints not identified: 6"),
            "{}",
            plan.message
        );
        assert!(plan.predicted_relative_std[5].is_infinite());
    }
}
