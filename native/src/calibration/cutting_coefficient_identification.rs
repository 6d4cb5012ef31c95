//! Cutting and edge coefficients of Eq. 14 from slot tests at several feeds per tooth.
//!
//! Averaged over a tooth period, the slotting forces (`phi_st = 0`, `phi_ex = pi`; `docs/model.md`
//! section 5, Altintas, *Manufacturing Automation*, 2nd ed., section 2.4) are affine in the feed
//! per tooth `f_z`:
//!
//! ```text
//! Fx = -(N a K_rc / 4) f_z - N a K_re / pi        (x: feed)
//! Fy =  (N a K_tc / 4) f_z + N a K_te / pi        (y: normal, z x x)
//! Fz =  (N a K_ac / pi) f_z + N a K_ae / 2        (z: tool axis, tip toward spindle)
//! ```
//!
//! with `N` teeth and axial depth `a`. Dividing each mean force by `N a` makes tests with
//! different depths and tools comparable; a straight-line weighted least-squares fit of
//! `F / (N a)` against `f_z` per direction gives a slope and an intercept, and
//! `K_rc = -4 slope_x`, `K_re = -pi icpt_x`, `K_tc = 4 slope_y`, `K_te = pi icpt_y`,
//! `K_ac = pi slope_z`, `K_ae = 2 icpt_z`. Standard errors: `s^2 (X^T W X)^-1` with `s^2` the
//! weighted residual sum of squares over `n - 2` (so they reflect the scatter actually seen, also
//! when the given sigmas are only relative weights), mapped through the same factors.
//!
//! API: [`SlotTest`], [`identify_cutting_coefficients`] -> [`SlotFit`] ([`Coefficient`]s,
//! residuals; [`SlotFit::material`] gives a [`Material`]).

use super::CalibrationError;
use crate::milling_forces::Material;
use nalgebra::{Matrix2, Vector2, Vector3};
use std::f64::consts::PI;

/// One slot test (full immersion, `a_e = D`): the period-average force measured by a dynamometer.
#[derive(Debug, Clone, PartialEq)]
pub struct SlotTest {
    /// Feed per tooth `f_z` [m].
    pub feed_per_tooth: f64,
    /// Axial depth of cut `a` [m].
    pub axial_depth: f64,
    /// Number of teeth `N`.
    pub teeth: usize,
    /// Mean force on the tool in the cutting frame (x feed, y normal, z tool axis) [N].
    pub mean_force: Vector3<f64>,
    /// Standard deviation of each mean-force component [N] (> 0; equal values = unweighted).
    pub sigma: Vector3<f64>,
    /// Label (file row, test name).
    pub label: String,
}

/// An estimated coefficient with its standard error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Coefficient {
    /// Value [N/m^2 for cutting, N/m for edge coefficients].
    pub value: f64,
    /// Standard error (same unit).
    pub std: f64,
}

/// Result of [`identify_cutting_coefficients`].
#[derive(Debug, Clone, PartialEq)]
pub struct SlotFit {
    /// Tangential cutting coefficient K_tc [N/m^2].
    pub k_tc: Coefficient,
    /// Radial cutting coefficient K_rc [N/m^2].
    pub k_rc: Coefficient,
    /// Axial cutting coefficient K_ac [N/m^2].
    pub k_ac: Coefficient,
    /// Tangential edge coefficient K_te [N/m].
    pub k_te: Coefficient,
    /// Radial edge coefficient K_re [N/m].
    pub k_re: Coefficient,
    /// Axial edge coefficient K_ae [N/m].
    pub k_ae: Coefficient,
    /// Measured minus fitted mean force per test [N] (input order).
    pub residuals: Vec<Vector3<f64>>,
    /// Root-mean-square residual per direction [N].
    pub rms_residual: Vector3<f64>,
    /// Correlation of slope and intercept per direction (x, y, z): how much the cutting and edge
    /// coefficients trade off with the feed range used.
    pub slope_intercept_correlation: Vector3<f64>,
}

impl SlotFit {
    /// The fitted coefficients as a [`Material`].
    pub fn material(&self, id: &str, origin: &str) -> Material {
        Material {
            id: id.to_string(),
            k_tc: self.k_tc.value,
            k_rc: self.k_rc.value,
            k_ac: self.k_ac.value,
            k_te: self.k_te.value,
            k_re: self.k_re.value,
            k_ae: self.k_ae.value,
            origin: origin.to_string(),
        }
    }
}

/// Fit the six coefficients to slot tests (module doc). Errors: fewer than 3 tests, fewer than 2
/// distinct feeds, non-finite values, non-positive feed, depth, teeth or sigma.
pub fn identify_cutting_coefficients(tests: &[SlotTest]) -> Result<SlotFit, CalibrationError> {
    if tests.len() < 3 {
        return Err(CalibrationError(format!(
            "too few slot tests: {} given, at least 3 (at two or more feeds per tooth) are needed for the coefficients and their errors",
            tests.len()
        )));
    }
    for (k, t) in tests.iter().enumerate() {
        let name = || format!("slot test {} ('{}')", k + 1, t.label);
        if !(t.feed_per_tooth.is_finite() && t.feed_per_tooth > 0.0) {
            return Err(CalibrationError(format!(
                "{}: feed per tooth must be finite and > 0, got {} m",
                name(),
                t.feed_per_tooth
            )));
        }
        if !(t.axial_depth.is_finite() && t.axial_depth > 0.0) {
            return Err(CalibrationError(format!("{}: axial depth must be finite and > 0, got {} m", name(), t.axial_depth)));
        }
        if t.teeth == 0 {
            return Err(CalibrationError(format!("{}: the tool needs at least one tooth", name())));
        }
        if !t.mean_force.iter().all(|v| v.is_finite()) {
            return Err(CalibrationError(format!("{}: the mean force has a non-finite component", name())));
        }
        if !t.sigma.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(CalibrationError(format!("{}: the force standard deviations must be finite and > 0", name())));
        }
    }
    let f0 = tests[0].feed_per_tooth;
    if tests.iter().all(|t| (t.feed_per_tooth - f0).abs() <= 1e-9 * f0) {
        return Err(CalibrationError(
            "all slot tests have the same feed per tooth: at least two different feeds are needed".into(),
        ));
    }
    let n = tests.len();
    let mut slope = [0.0; 3];
    let mut icpt = [0.0; 3];
    let mut slope_se = [0.0; 3];
    let mut icpt_se = [0.0; 3];
    let mut corr = [0.0; 3];
    let mut residuals = vec![Vector3::zeros(); n];
    for d in 0..3 {
        // weighted normal equations of y = slope f + icpt, y = F / (N a), sigma_y = sigma_F / (N a)
        let mut xtx = Matrix2::zeros();
        let mut xty = Vector2::zeros();
        for t in tests {
            let na = t.teeth as f64 * t.axial_depth;
            let (y, s) = (t.mean_force[d] / na, t.sigma[d] / na);
            let w = 1.0 / (s * s);
            let x = Vector2::new(t.feed_per_tooth, 1.0);
            xtx += x * x.transpose() * w;
            xty += x * (y * w);
        }
        let Some(inv) = xtx.try_inverse() else {
            return Err(CalibrationError("the feeds per tooth do not determine a straight line (singular fit)".into()));
        };
        let beta = inv * xty;
        let mut rss = 0.0;
        for (k, t) in tests.iter().enumerate() {
            let na = t.teeth as f64 * t.axial_depth;
            let fitted = (beta[0] * t.feed_per_tooth + beta[1]) * na;
            let r = t.mean_force[d] - fitted;
            residuals[k][d] = r;
            rss += (r / t.sigma[d]).powi(2);
        }
        let s2 = rss / (n - 2) as f64;
        slope[d] = beta[0];
        icpt[d] = beta[1];
        slope_se[d] = (inv[(0, 0)] * s2).sqrt();
        icpt_se[d] = (inv[(1, 1)] * s2).sqrt();
        corr[d] = inv[(0, 1)] / (inv[(0, 0)] * inv[(1, 1)]).sqrt();
    }
    let coef = |v: f64, se: f64, factor: f64| Coefficient { value: v * factor, std: se * factor.abs() };
    let rms = Vector3::from_fn(|d, _| (residuals.iter().map(|r| r[d] * r[d]).sum::<f64>() / n as f64).sqrt());
    Ok(SlotFit {
        k_rc: coef(slope[0], slope_se[0], -4.0),
        k_re: coef(icpt[0], icpt_se[0], -PI),
        k_tc: coef(slope[1], slope_se[1], 4.0),
        k_te: coef(icpt[1], icpt_se[1], PI),
        k_ac: coef(slope[2], slope_se[2], PI),
        k_ae: coef(icpt[2], icpt_se[2], 2.0),
        residuals,
        rms_residual: rms,
        slope_intercept_correlation: Vector3::from(corr),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::calibration::TestRng;
    use crate::milling_forces::{CuttingConditions, Engagement, MillingMode, Tool, instantaneous_force};

    /// Independent numerical period average of the instantaneous Eq. 14 force (midpoint rule in
    /// the spindle angle over one revolution, helix slices), not the closed form under test.
    fn simulated_mean_force(c: &CuttingConditions) -> Vector3<f64> {
        let samples = 7200;
        let mut sum = Vector3::zeros();
        for k in 0..samples {
            let phi = (k as f64 + 0.5) * std::f64::consts::TAU / samples as f64;
            sum += instantaneous_force(c, phi, 40);
        }
        sum / samples as f64
    }

    #[test]
    fn calibration_slot_tests_recover_data_md_coefficients() {
        // data.md section 3, al7075-t6: K_tc 796, K_rc 168.8, K_ac 222 N/mm^2; K_te 27.7, K_re 26.6,
        // K_ae 0.7 N/mm. The R390 tool (2 teeth, 16 mm, 10 deg helix), slotting at a = 2 and 3 mm,
        // f_z = 0.03 .. 0.15 mm; 2 N of noise per component.
        let material = match Material::preset("al7075-t6") {
            Some(m) => m,
            None => panic!("preset"),
        };
        let tool = Tool::r390_016();
        let feeds = [0.03e-3, 0.06e-3, 0.09e-3, 0.12e-3, 0.15e-3];
        let sigma = 2.0;
        for seed in 1..=4u64 {
            let mut rng = TestRng::new(seed);
            let mut tests = Vec::new();
            let mut clean = Vec::new();
            for &a in &[2e-3, 3e-3] {
                for &fz in &feeds {
                    let c = CuttingConditions {
                        tool: tool.clone(),
                        material: material.clone(),
                        engagement: Engagement { axial_depth: a, radial_depth: tool.diameter, mode: MillingMode::Down },
                        feed_per_tooth: fz,
                    };
                    let f = simulated_mean_force(&c);
                    clean.push(SlotTest {
                        feed_per_tooth: fz,
                        axial_depth: a,
                        teeth: tool.teeth,
                        mean_force: f,
                        sigma: Vector3::from_element(sigma),
                        label: String::new(),
                    });
                    let noisy = f + Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sigma;
                    tests.push(SlotTest {
                        feed_per_tooth: fz,
                        axial_depth: a,
                        teeth: tool.teeth,
                        mean_force: noisy,
                        sigma: Vector3::from_element(sigma),
                        label: format!("a{a} fz{fz}"),
                    });
                }
            }
            // noise-free numerical averages: the fit returns the coefficients to quadrature accuracy
            let exact = identify_cutting_coefficients(&clean).unwrap_or_else(|e| panic!("{e}"));
            for (c, t) in [
                (exact.k_tc, material.k_tc),
                (exact.k_rc, material.k_rc),
                (exact.k_ac, material.k_ac),
                (exact.k_te, material.k_te),
                (exact.k_re, material.k_re),
                (exact.k_ae, material.k_ae),
            ] {
                assert!((c.value / t - 1.0).abs() < 1e-4, "noise-free: {} vs {t}", c.value);
            }
            let fit = identify_cutting_coefficients(&tests).unwrap_or_else(|e| panic!("{e}"));
            // The standard errors come from the scatter seen (n - 2 = 8 degrees of freedom), so
            // (estimate - truth) / std follows Student's t with 8 dof, not a normal: its two-sided
            // 0.1 % quantile is 5.041 (a 3-sigma normal bound would fail 1.7 % of the checks).
            const T_8_0999: f64 = 5.041;
            let check = |name: &str, c: Coefficient, truth: f64| {
                assert!(((c.value - truth) / c.std).abs() < T_8_0999, "seed {seed} {name}: {} +- {} vs {truth}", c.value, c.std);
                assert!(c.std < 0.1 * truth.abs(), "seed {seed} {name}: std {} too large", c.std);
            };
            check("K_tc", fit.k_tc, material.k_tc);
            check("K_rc", fit.k_rc, material.k_rc);
            check("K_ac", fit.k_ac, material.k_ac);
            check("K_te", fit.k_te, material.k_te);
            check("K_re", fit.k_re, material.k_re);
            // K_ae = 0.7 N/mm is small: only require the 3-sigma agreement and a sane error
            assert!(((fit.k_ae.value - material.k_ae) / fit.k_ae.std).abs() < T_8_0999, "seed {seed} K_ae");
            // the residuals are the noise: rms near sigma
            for d in 0..3 {
                assert!(fit.rms_residual[d] < 2.5 * sigma && fit.rms_residual[d] > 0.2 * sigma, "{:?}", fit.rms_residual);
            }
            let m = fit.material("fitted", "slot tests");
            assert_eq!(m.validate(), Ok(()));
        }
    }

    #[test]
    fn calibration_slot_fit_is_exact_on_noise_free_closed_form_data_and_rejects_bad_input() {
        // Noise-free forces from the slotting closed forms of the module doc: exact recovery.
        let (ktc, krc, kac, kte, kre, kae) = (6.0e8, 2.0e8, 1.5e8, 2.0e4, 1.5e4, 1.0e3);
        let mk = |fz: f64, a: f64, n: usize| {
            let na = n as f64 * a;
            SlotTest {
                feed_per_tooth: fz,
                axial_depth: a,
                teeth: n,
                mean_force: Vector3::new(
                    -(na * krc / 4.0) * fz - na * kre / PI,
                    (na * ktc / 4.0) * fz + na * kte / PI,
                    (na * kac / PI) * fz + na * kae / 2.0,
                ),
                sigma: Vector3::from_element(1.0),
                label: String::new(),
            }
        };
        let tests = vec![mk(0.05e-3, 2e-3, 2), mk(0.1e-3, 4e-3, 3), mk(0.2e-3, 1e-3, 4)];
        let fit = identify_cutting_coefficients(&tests).unwrap_or_else(|e| panic!("{e}"));
        for (c, t) in [(fit.k_tc, ktc), (fit.k_rc, krc), (fit.k_ac, kac), (fit.k_te, kte), (fit.k_re, kre), (fit.k_ae, kae)] {
            assert!((c.value / t - 1.0).abs() < 1e-9, "{} vs {t}", c.value);
        }
        assert!(identify_cutting_coefficients(&tests[..2]).is_err());
        let same = vec![mk(0.1e-3, 2e-3, 2), mk(0.1e-3, 3e-3, 2), mk(0.1e-3, 4e-3, 2)];
        let e = identify_cutting_coefficients(&same).err().map(|e| e.0).unwrap_or_default();
        assert!(e.contains("same feed per tooth"), "{e}");
        let mut bad = tests.clone();
        bad[1].mean_force.y = f64::NAN;
        let e = identify_cutting_coefficients(&bad).err().map(|e| e.0).unwrap_or_default();
        assert!(e.contains("slot test 2"), "{e}");
        let mut bad = tests;
        bad[0].sigma.x = 0.0;
        assert!(identify_cutting_coefficients(&bad).is_err());
    }
}
