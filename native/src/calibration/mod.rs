//! Calibration of the Digital-Model to the user's own robot and material (issue 16).
//!
//! Public API (stable: added to, never renamed):
//! - [`compliance_identification`]: joint compliances `c_i = 1/k_i` [rad/(N m)] from static load
//!   tests ([`LoadTest`](compliance_identification::LoadTest) ->
//!   [`identify_from_load_tests`](compliance_identification::identify_from_load_tests) ->
//!   [`ComplianceFit`](compliance_identification::ComplianceFit)): weighted least squares by
//!   Gauss-Newton in `log c`, optional log-space prior, covariance, identifiable combinations and a
//!   plain-language warning per joint the tests do not excite.
//! - [`experiment_design`]: greedy D-optimal choice of load tests from candidates
//!   ([`plan_load_tests`](experiment_design::plan_load_tests)).
//! - [`machining_pass_identification`]: the same estimator fed by the dimension errors of straight
//!   machining passes, with constant offsets per measured direction as nuisance terms.
//! - [`cutting_coefficient_identification`]: `K_tc .. K_ae` from the average forces of slot tests
//!   at several feeds per tooth.
//! - [`cross_validation`]: leave-one-group-out and leave-one-test-out scores against the nominal
//!   model and the "predict zero" baseline.
//! - [`units`]: the unit conversions of the public input and output types.
//!
//! SI inside (m, rad, N, N m); [`units`] converts at the edges.

pub mod compliance_identification;
pub mod cross_validation;
pub mod cutting_coefficient_identification;
pub mod experiment_design;
pub mod machining_pass_identification;
pub mod units;

/// Error of a calibration computation: bad or insufficient input data (never a panic).
#[derive(Debug, Clone, PartialEq)]
pub struct CalibrationError(pub String);

impl std::fmt::Display for CalibrationError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for CalibrationError {}

/// Deterministic pseudo-random numbers for the synthetic ground-truth tests (SplitMix64, Steele et
/// al. 2014, with Box-Muller normals). Not for statistics beyond tests.
#[cfg(test)]
pub(crate) struct TestRng(u64);

#[cfg(test)]
impl TestRng {
    pub(crate) fn new(seed: u64) -> Self {
        TestRng(seed)
    }
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub(crate) fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Uniform in [lo, hi).
    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }
    /// Standard normal (Box-Muller).
    pub(crate) fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform();
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}
