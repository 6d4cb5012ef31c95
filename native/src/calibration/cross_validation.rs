//! Honest scores of a calibration: leave-one-group-out and leave-one-test-out cross-validation
//! (Hastie, Tibshirani & Friedman, *The Elements of Statistical Learning*, 2nd ed., section 7.10).
//!
//! For each fold the held-out tests (one pose group / robot configuration, or one test) are
//! removed, the compliances (and offsets) are fitted on the rest with **the same, fixed**
//! [`IdentificationOptions`] (the parameterization: six log compliances, the offsets of the data
//! kind, the prior if any; nothing is chosen by the held-out error), and the held-out
//! measurements are predicted. Three predictions of every measured value are compared:
//!
//! - **zero**: "the robot does not deflect" (the baseline any model must beat);
//! - **nominal**: the model with the nominal compliances (and no offsets), i.e. before calibration;
//! - **calibrated**: the model with the compliances fitted without the held-out tests.
//!
//! The mean absolute errors (MAE) are taken over the measurements of the folds that could be
//! fitted (a fold fails, and is reported, when its training set is too small or holds nothing),
//! separately for lengths [m] and angles [rad]: load tests may mix both.
//!
//! API: [`cross_validate_load_tests`], [`cross_validate_passes`] -> [`CrossValidation`] with one
//! [`CvScore`] per [`CvScheme`].

use super::CalibrationError;
use super::compliance_identification::{
    COMPONENT_NAMES, IdentificationOptions, LoadTest, Observation, WarningKind, fit_observations, load_test_observations,
};
use super::machining_pass_identification::{MachiningPass, pass_advice, pass_observations};
use crate::kinematics::Chain;
use crate::robot::NJ;
use rayon::prelude::*;

/// How the tests are split into folds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CvScheme {
    /// Hold out all tests of one pose group / robot configuration at a time.
    LeaveOneGroupOut,
    /// Hold out one test at a time.
    LeaveOneTestOut,
}

impl CvScheme {
    /// Words for tables.
    pub fn label(self) -> &'static str {
        match self {
            CvScheme::LeaveOneGroupOut => "leave one group out",
            CvScheme::LeaveOneTestOut => "leave one test out",
        }
    }
}

/// One held-out measured value and its three predictions.
#[derive(Debug, Clone, PartialEq)]
pub struct HeldOutPrediction {
    /// Index of the test (load test or pass) in the input.
    pub test: usize,
    /// Its group.
    pub group: String,
    /// What was measured (`dx` .. `rz`, or the pass measurement's label).
    pub component: String,
    /// Whether the value is an angle [rad] (else a length [m]).
    pub is_angle: bool,
    /// Measured value [m or rad].
    pub measured: f64,
    /// Prediction with the nominal compliances, no offsets [m or rad].
    pub nominal: f64,
    /// Prediction of the fold's fit (None when the fold could not be fitted).
    pub calibrated: Option<f64>,
}

/// Mean absolute errors of the three predictions over the scored measurements of one unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MaeTriple {
    /// Number of measurements scored.
    pub count: usize,
    /// MAE of predicting zero (= mean |measured|).
    pub zero: f64,
    /// MAE of the nominal model.
    pub nominal: f64,
    /// MAE of the calibrated model (held out).
    pub calibrated: f64,
}

/// The result of one scheme.
#[derive(Debug, Clone, PartialEq)]
pub struct CvScore {
    /// The scheme.
    pub scheme: CvScheme,
    /// Number of folds.
    pub folds: usize,
    /// Folds that could not be fitted: (held-out label, reason).
    pub failed_folds: Vec<(String, String)>,
    /// Every held-out measurement, in input order.
    pub predictions: Vec<HeldOutPrediction>,
    /// MAE over the scored length measurements [m] (None if there are none).
    pub length_mae: Option<MaeTriple>,
    /// MAE over the scored angle measurements [rad] (None if there are none).
    pub angle_mae: Option<MaeTriple>,
}

/// Both schemes.
#[derive(Debug, Clone, PartialEq)]
pub struct CrossValidation {
    /// Leave one group out.
    pub by_group: CvScore,
    /// Leave one test out.
    pub by_test: CvScore,
}

/// The held-out predictions of one fold and, if it could not be fitted, (label, reason).
type FoldResult = (Vec<HeldOutPrediction>, Option<(String, String)>);

/// One test as a unit of cross-validation.
struct CvUnit {
    group: String,
    obs: Vec<Observation>,
    components: Vec<(String, bool)>,
}

fn mae(predictions: &[HeldOutPrediction], angle: bool) -> Option<MaeTriple> {
    let scored: Vec<(&HeldOutPrediction, f64)> =
        predictions.iter().filter(|p| p.is_angle == angle).filter_map(|p| p.calibrated.map(|c| (p, c))).collect();
    if scored.is_empty() {
        return None;
    }
    let n = scored.len() as f64;
    Some(MaeTriple {
        count: scored.len(),
        zero: scored.iter().map(|(p, _)| p.measured.abs()).sum::<f64>() / n,
        nominal: scored.iter().map(|(p, _)| (p.measured - p.nominal).abs()).sum::<f64>() / n,
        calibrated: scored.iter().map(|(p, c)| (p.measured - c).abs()).sum::<f64>() / n,
    })
}

fn score(
    units: &[CvUnit],
    scheme: CvScheme,
    n_offsets: usize,
    options: &IdentificationOptions,
    advice: &(dyn Fn(usize, WarningKind) -> String + Sync),
) -> CvScore {
    let c0: [f64; NJ] = std::array::from_fn(|i| options.nominal_compliance[i]);
    let no_offsets = vec![0.0; n_offsets];
    // folds: lists of held-out unit indices, with a label
    let folds: Vec<(String, Vec<usize>)> = match scheme {
        CvScheme::LeaveOneTestOut => (0..units.len()).map(|k| (format!("test {}", k + 1), vec![k])).collect(),
        CvScheme::LeaveOneGroupOut => {
            let mut groups: Vec<&str> = Vec::new();
            for u in units {
                if !groups.contains(&u.group.as_str()) {
                    groups.push(&u.group);
                }
            }
            groups
                .iter()
                .map(|g| (format!("group '{g}'"), (0..units.len()).filter(|&k| units[k].group == *g).collect()))
                .collect()
        }
    };
    let results: Vec<FoldResult> = folds
        .par_iter()
        .map(|(label, held)| {
            let mut used = vec![false; n_offsets];
            let mut train: Vec<Observation> = Vec::new();
            for (k, u) in units.iter().enumerate() {
                if !held.contains(&k) {
                    for o in &u.obs {
                        if let Some(j) = o.offset {
                            used[j] = true;
                        }
                        train.push(*o);
                    }
                }
            }
            // the offsets the training set measures, renumbered
            let mut renumber = vec![usize::MAX; n_offsets];
            let mut n_train_offsets = 0;
            for j in 0..n_offsets {
                if used[j] {
                    renumber[j] = n_train_offsets;
                    n_train_offsets += 1;
                }
            }
            for o in &mut train {
                o.offset = o.offset.map(|j| renumber[j]);
            }
            let fit = if train.is_empty() {
                Err(CalibrationError("no training data left".into()))
            } else {
                fit_observations(&train, n_train_offsets, options, advice)
            };
            let (calibrated, fail) = match fit {
                Ok(f) => {
                    let c: [f64; NJ] = std::array::from_fn(|i| f.compliance[i]);
                    let b: Vec<f64> = (0..n_offsets).map(|j| if used[j] { f.offsets[renumber[j]] } else { 0.0 }).collect();
                    (Some((c, b)), None)
                }
                Err(e) => (None, Some((label.clone(), e.0))),
            };
            let mut out = Vec::new();
            for &k in held {
                let u = &units[k];
                for (o, (component, is_angle)) in u.obs.iter().zip(&u.components) {
                    out.push(HeldOutPrediction {
                        test: k,
                        group: u.group.clone(),
                        component: component.clone(),
                        is_angle: *is_angle,
                        measured: o.value,
                        nominal: o.predict(&c0, &no_offsets),
                        calibrated: calibrated.as_ref().map(|(c, b)| o.predict(c, b)),
                    });
                }
            }
            (out, fail)
        })
        .collect();
    let mut predictions = Vec::new();
    let mut failed_folds = Vec::new();
    for (p, f) in results {
        predictions.extend(p);
        failed_folds.extend(f);
    }
    predictions.sort_by_key(|p| p.test);
    CvScore {
        scheme,
        folds: folds.len(),
        failed_folds,
        length_mae: mae(&predictions, false),
        angle_mae: mae(&predictions, true),
        predictions,
    }
}

fn both(
    units: &[CvUnit],
    n_offsets: usize,
    options: &IdentificationOptions,
    advice: &(dyn Fn(usize, WarningKind) -> String + Sync),
) -> CrossValidation {
    CrossValidation {
        by_group: score(units, CvScheme::LeaveOneGroupOut, n_offsets, options, advice),
        by_test: score(units, CvScheme::LeaveOneTestOut, n_offsets, options, advice),
    }
}

/// Cross-validate the load-test identification (module doc) with the fixed `options`.
pub fn cross_validate_load_tests(
    chain: &Chain,
    tests: &[LoadTest],
    options: &IdentificationOptions,
) -> Result<CrossValidation, CalibrationError> {
    if tests.is_empty() {
        return Err(CalibrationError("no load tests to cross-validate".into()));
    }
    let mut units = Vec::with_capacity(tests.len());
    for t in tests {
        let obs = load_test_observations(chain, std::slice::from_ref(t))?;
        let components = (0..6).filter(|&m| t.measured[m]).map(|m| (COMPONENT_NAMES[m].to_string(), m >= 3)).collect();
        units.push(CvUnit { group: t.group.clone(), obs, components });
    }
    let advice = |_: usize, _: WarningKind| String::new();
    Ok(both(&units, 0, options, &advice))
}

/// Cross-validate the machining-pass identification (module doc) with the fixed `options`; the
/// held-out predictions of the calibrated model include the offsets fitted on the training set.
pub fn cross_validate_passes(
    chain: &Chain,
    passes: &[MachiningPass],
    options: &IdentificationOptions,
) -> Result<CrossValidation, CalibrationError> {
    if passes.is_empty() {
        return Err(CalibrationError("no passes to cross-validate".into()));
    }
    let (_, n_offsets) = pass_observations(chain, passes)?;
    let mut units = Vec::with_capacity(passes.len());
    for p in passes {
        let (obs, _) = pass_observations(chain, std::slice::from_ref(p))?;
        let components = p.measurements.iter().map(|m| (m.label.clone(), false)).collect();
        units.push(CvUnit { group: p.group.clone(), obs, components });
    }
    Ok(both(&units, n_offsets, options, &pass_advice))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::TestRng;
    use crate::calibration::compliance_identification::tests::{gp225, synthetic_tests, true_compliance};
    use crate::calibration::compliance_identification::{identify_from_load_tests, predict_load_test};
    use crate::calibration::machining_pass_identification::tests::simulated_passes;
    use nalgebra::{Vector3, Vector6};

    #[test]
    fn calibration_cv_held_out_prediction_equals_a_refit_without_the_test() {
        // Oracle: fold k's prediction is the prediction of an independent fit on tests != k.
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let mut rng = TestRng::new(4);
        let tests = synthetic_tests(&chain, &c_true, 12, 5e-6, false, &mut rng);
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let cv = cross_validate_load_tests(&chain, &tests, &options).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cv.by_test.folds, 12);
        assert_eq!(cv.by_group.folds, 5);
        assert!(cv.by_test.failed_folds.is_empty());
        for k in [0usize, 7] {
            let rest: Vec<LoadTest> = tests.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, t)| t.clone()).collect();
            let fit = identify_from_load_tests(&chain, &rest, &options).unwrap_or_else(|e| panic!("{e}"));
            let pred = predict_load_test(&chain, &tests[k], &fit.compliance);
            let nominal = predict_load_test(&chain, &tests[k], &c0);
            let held: Vec<&HeldOutPrediction> = cv.by_test.predictions.iter().filter(|p| p.test == k).collect();
            assert_eq!(held.len(), 3);
            for (m, p) in held.iter().enumerate() {
                assert_eq!(p.component, COMPONENT_NAMES[m]);
                assert!((p.calibrated.unwrap_or(f64::NAN) - pred[m]).abs() <= 1e-9 * pred[m].abs().max(1e-9));
                assert!((p.nominal - nominal[m]).abs() <= 1e-12);
                assert_eq!(p.measured, tests[k].displacement[m]);
            }
        }
    }

    #[test]
    fn calibration_cv_scores_beat_nominal_and_zero_on_synthetic_truth() {
        // Linear synthetic data (the model is right), sigma = 5 um: the held-out MAE of the
        // calibrated model approaches E|noise| = sigma sqrt(2/pi) = 4.0 um (a little above: the
        // fit's own error), far below the nominal model's and the "predict zero" baseline.
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let mut rng = TestRng::new(17);
        let mut tests = synthetic_tests(&chain, &c_true, 60, 5e-6, false, &mut rng);
        for t in &mut tests {
            let exact = predict_load_test(&chain, t, &c_true);
            t.displacement = Vector6::from_fn(|m, _| exact[m] + t.sigma[m] * rng.normal());
        }
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let cv = cross_validate_load_tests(&chain, &tests, &options).unwrap_or_else(|e| panic!("{e}"));
        let expected = 5e-6 * (2.0 / std::f64::consts::PI).sqrt();
        for s in [&cv.by_group, &cv.by_test] {
            let m = s.length_mae.unwrap_or_else(|| panic!("no length score"));
            assert_eq!(m.count, 180);
            assert!(s.angle_mae.is_none());
            assert!(
                m.calibrated > 0.8 * expected && m.calibrated < 1.3 * expected,
                "{}: {:e} vs {expected:e}",
                s.scheme.label(),
                m.calibrated
            );
            assert!(m.nominal > 5.0 * m.calibrated && m.zero > m.nominal, "{m:?}");
        }
    }

    #[test]
    fn calibration_cv_reports_folds_it_cannot_fit() {
        // Two groups of one test each (3 components < 6 compliances, no prior): every fold fails
        // and nothing is scored, instead of a score that looks good.
        let (chain, c0) = gp225();
        let mut rng = TestRng::new(5);
        let mut tests = synthetic_tests(&chain, &c0, 2, 5e-6, false, &mut rng);
        tests[0].group = "a".into();
        tests[1].group = "b".into();
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c));
        let cv = cross_validate_load_tests(&chain, &tests, &options).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cv.by_group.failed_folds.len(), 2);
        assert!(cv.by_group.failed_folds[0].1.contains("too few measurements"));
        assert!(cv.by_group.length_mae.is_none());
        assert!(cv.by_group.predictions.iter().all(|p| p.calibrated.is_none()));
    }

    #[test]
    fn calibration_cv_of_passes_includes_the_fitted_offsets() {
        // Passes with a large M1 offset (40 um): the calibrated held-out MAE drops well below the
        // nominal model's, which has no offsets.
        let (chain, c0) = gp225();
        let c_true = true_compliance(&c0);
        let mut pos = Vec::new();
        let mut feeds = Vec::new();
        for (k, x) in [1.6, 1.9, 2.2].iter().enumerate() {
            for (j, y) in [-0.5, 0.0, 0.5].iter().enumerate() {
                pos.push(Vector3::new(*x, *y, 0.7));
                let a = 0.9 * (k * 3 + j) as f64;
                feeds.push(Vector3::new(a.cos(), a.sin(), 0.0));
            }
        }
        let mut rng = TestRng::new(9);
        let passes = simulated_passes(&pos, &feeds, &[0.0, 1.5], &c_true, [40e-6, -5e-6], 3e-6, &mut rng);
        let options = IdentificationOptions::from_stiffness(&c0.map(|c| 1.0 / c)).with_prior(0.7);
        let cv = cross_validate_passes(&chain, &passes, &options).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cv.by_group.folds, 9);
        let m = cv.by_test.length_mae.unwrap_or_else(|| panic!("no score"));
        assert_eq!(m.count, passes.len() * 2);
        assert!(m.calibrated < 0.5 * m.nominal, "{m:?}");
    }
}
