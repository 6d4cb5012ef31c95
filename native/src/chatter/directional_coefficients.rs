//! The cut and its directional coefficients (Altintas & Budak 1995, *CIRP Annals* 44/1, Eqs. 2-8;
//! Altintas, *Manufacturing Automation*, 2nd ed., section 3.4).
//!
//! Tooth `j` at immersion `phi_j` (window `g = 1` for `phi_st <= phi_j <= phi_ex`, mod 2 pi)
//! removes the dynamic chip `h = (r(t) - r(t - T)) . u_j`, `u_j = (sin phi_j, cos phi_j)` (the
//! tooth's outward radial direction), and pushes the tool with `F_t = K_t a h`, `F_r = K_n a h`,
//! `F_a = K_a a h`. In the cut frame (`milling_forces` conventions) `F = a K_t B(phi) Δr_xy`, with
//! the 3 x 2 matrix `B(phi) = f(phi) u(phi)^T`,
//!
//! ```text
//! f = ( -(cos phi + K_r sin phi),  sin phi - K_r cos phi,  K_a / K_t ),   K_r = K_n / K_t
//! ```
//!
//! (the tool-axis row: z vibration does not change the chip of a straight cylindrical edge, but
//! the axial force excites modes whose shapes couple z with x, y). Its period average is the
//! closed form `B_bar = (N / 2 pi) int_{phi_st}^{phi_ex} B dphi = (N / 4 pi) [alpha]` of
//! Altintas-Budak Eq. 8 (their `alpha_xx .. alpha_yy`), extended by the row
//! `alpha_zx = 2 K_a/K_t [-cos phi]`, `alpha_zy = 2 K_a/K_t [sin phi]`.
//!
//! [`MillingCut::interval_average`] integrates the same closed forms over any time interval
//! (for the semi-discretization, Insperger & Stepan 2004, where averaging the periodic
//! coefficients over each interval converges much faster than sampling them at low immersion).

use super::ChatterError;
use crate::milling_forces::{CuttingConditions, MillingMode, Tool, engagement_window};
use nalgebra::{Matrix3x2, Vector2};
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// A milling cut as the stability solvers see it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MillingCut {
    /// Number of teeth N (uniform pitch).
    pub teeth: usize,
    /// Tool diameter D [m] (for the helix lag of the time-domain simulation).
    pub diameter: f64,
    /// Helix angle [rad] (used by the time-domain simulation only; the zero-order and
    /// discretization solvers take straight teeth).
    pub helix: f64,
    /// Entry angle phi_st [rad].
    pub entry_angle: f64,
    /// Exit angle phi_ex [rad].
    pub exit_angle: f64,
    /// Tangential cutting coefficient K_t [N/m^2].
    pub k_t: f64,
    /// Normal (radial) cutting coefficient K_n [N/m^2].
    pub k_n: f64,
    /// Axial cutting coefficient K_a [N/m^2] (0 ignores the tool-axis force).
    pub k_a: f64,
}

impl MillingCut {
    /// From the tool, the radial depth a_e [m] and the milling mode (window from
    /// [`engagement_window`]) and the cutting coefficients [N/m^2].
    pub fn new(
        tool: &Tool,
        radial_depth: f64,
        mode: MillingMode,
        k_t: f64,
        k_n: f64,
        k_a: f64,
    ) -> Result<MillingCut, ChatterError> {
        tool.validate().map_err(ChatterError::Cut)?;
        if !tool.is_uniform_pitch() {
            return Err(ChatterError::Cut(format!("tool '{}': the stability solvers need uniform pitch", tool.name)));
        }
        if !(radial_depth.is_finite() && radial_depth > 0.0 && radial_depth <= tool.diameter * (1.0 + 1e-9)) {
            return Err(ChatterError::Cut(format!(
                "radial depth a_e must be in (0, D = {} mm], got {} mm",
                tool.diameter * 1e3,
                radial_depth * 1e3
            )));
        }
        let (entry_angle, exit_angle) = engagement_window(tool.diameter, radial_depth, mode);
        let cut =
            MillingCut { teeth: tool.teeth, diameter: tool.diameter, helix: tool.helix, entry_angle, exit_angle, k_t, k_n, k_a };
        cut.validate()?;
        Ok(cut)
    }

    /// From the force model's conditions: `K_t = K_tc`, `K_n = K_rc`, `K_a = K_ac` (the edge
    /// coefficients do not regenerate).
    pub fn from_conditions(c: &CuttingConditions) -> Result<MillingCut, ChatterError> {
        let m = &c.material;
        MillingCut::new(&c.tool, c.engagement.radial_depth, c.engagement.mode, m.k_tc, m.k_rc, m.k_ac)
    }

    /// Check: N >= 1, D > 0, 0 <= phi_st < phi_ex <= pi, K_t > 0, K_n, K_a finite.
    pub fn validate(&self) -> Result<(), ChatterError> {
        if self.teeth == 0 {
            return Err(ChatterError::Cut("number of teeth must be >= 1".into()));
        }
        if !(self.diameter.is_finite() && self.diameter > 0.0) {
            return Err(ChatterError::Cut(format!("diameter must be finite and > 0 m, got {}", self.diameter)));
        }
        let (a, b) = (self.entry_angle, self.exit_angle);
        if !(a.is_finite() && b.is_finite() && a >= 0.0 && b <= PI + 1e-12 && a < b) {
            return Err(ChatterError::Cut(format!(
                "entry/exit angles must satisfy 0 <= phi_st < phi_ex <= pi rad, got {a}, {b}"
            )));
        }
        if !(self.k_t.is_finite() && self.k_t > 0.0) {
            return Err(ChatterError::Cut(format!("K_t must be finite and > 0 N/m^2, got {}", self.k_t)));
        }
        if !(self.k_n.is_finite() && self.k_a.is_finite() && self.helix.is_finite()) {
            return Err(ChatterError::Cut("K_n, K_a and the helix angle must be finite".into()));
        }
        Ok(())
    }

    /// `K_n / K_t`.
    pub fn k_r(&self) -> f64 {
        self.k_n / self.k_t
    }

    /// Helix lag rate `2 tan(beta) / D` [rad/m] (as [`Tool::lag_rate`]).
    pub fn lag_rate(&self) -> f64 {
        2.0 * self.helix.tan() / self.diameter
    }

    /// Tooth period `T = 60 / (N n)` [s] at `rpm`.
    pub fn tooth_period(&self, rpm: f64) -> f64 {
        60.0 / (self.teeth as f64 * rpm)
    }

    /// `B(phi) = f(phi) u(phi)^T` for one tooth at immersion `phi` inside the window (module
    /// doc), dimensionless; the force is `a K_t B Δr_xy`.
    pub fn tooth_matrix(&self, phi: f64) -> Matrix3x2<f64> {
        let (s, c) = phi.sin_cos();
        let kr = self.k_r();
        let f = nalgebra::Vector3::new(-(c + kr * s), s - kr * c, self.k_a / self.k_t);
        f * Vector2::new(s, c).transpose()
    }

    /// `int B(phi) dphi` from `p0` to `p1` (no window; closed form of the module doc).
    fn integral(&self, p0: f64, p1: f64) -> Matrix3x2<f64> {
        let kr = self.k_r();
        let ka = self.k_a / self.k_t;
        let prim = |p: f64| {
            let (s2, c2) = (2.0 * p).sin_cos();
            let (s, c) = p.sin_cos();
            Matrix3x2::new(
                0.25 * c2 - kr * (0.5 * p - 0.25 * s2),
                -(0.5 * p + 0.25 * s2) + 0.25 * kr * c2,
                (0.5 * p - 0.25 * s2) + 0.25 * kr * c2,
                -0.25 * c2 - kr * (0.5 * p + 0.25 * s2),
                -ka * c,
                ka * s,
            )
        };
        prim(p1) - prim(p0)
    }

    /// Zero-order directional matrix `B_bar = (N / 2 pi) int_{phi_st}^{phi_ex} B dphi` (Altintas &
    /// Budak 1995 Eq. 8 times `N / 4 pi`); the mean dynamic force is `a K_t B_bar Δr_xy`.
    pub fn average_directional_matrix(&self) -> Matrix3x2<f64> {
        self.integral(self.entry_angle, self.exit_angle) * (self.teeth as f64 / TAU)
    }

    /// Time average over spindle angles `[theta0, theta1]` [rad] of `sum_j g(phi_j) B(phi_j)`,
    /// `phi_j = theta + 2 pi j / N` (exact: the closed-form integral over the parts of the
    /// interval inside the window). `theta1 > theta0` required.
    pub fn interval_average(&self, theta0: f64, theta1: f64) -> Matrix3x2<f64> {
        let mut acc = Matrix3x2::zeros();
        let n = self.teeth;
        for j in 0..n {
            let shift = TAU * j as f64 / n as f64;
            let a = theta0 + shift;
            let b = theta1 + shift;
            // window copies [st + 2 pi k, ex + 2 pi k] overlapping [a, b]
            let k0 = ((a - self.exit_angle) / TAU).floor() as i64;
            let k1 = ((b - self.entry_angle) / TAU).ceil() as i64;
            for k in k0..=k1 {
                let off = TAU * k as f64;
                let lo = a.max(self.entry_angle + off);
                let hi = b.min(self.exit_angle + off);
                if hi > lo {
                    acc += self.integral(lo - off, hi - off);
                }
            }
        }
        acc / (theta1 - theta0)
    }

    /// Point value `sum_j g(phi_j) B(phi_j)` at spindle angle `theta` (point sampling; for the
    /// convergence comparison and the time-domain simulation).
    pub fn point_value(&self, theta: f64) -> Matrix3x2<f64> {
        let mut acc = Matrix3x2::zeros();
        for j in 0..self.teeth {
            let phi = (theta + TAU * j as f64 / self.teeth as f64).rem_euclid(TAU);
            if phi >= self.entry_angle && phi <= self.exit_angle {
                acc += self.tooth_matrix(phi);
            }
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) fn benchmark_cut(ae_over_d: f64, mode: MillingMode) -> MillingCut {
        let tool = Tool::uniform("benchmark", 0.01, 2, 0.0);
        MillingCut::new(&tool, ae_over_d * 0.01, mode, 6e8, 2e8, 0.0).expect("valid cut")
    }

    #[test]
    fn average_matches_altintas_budak_slotting_values_and_quadrature() {
        // Slotting (0, pi): alpha = pi [[-K_r, -1], [1, -K_r]] (Altintas-Budak Eq. 8).
        let cut = benchmark_cut(1.0, MillingMode::Up);
        let b = cut.average_directional_matrix() * (4.0 * PI / 2.0);
        let kr = 1.0 / 3.0;
        let want = [[-kr * PI, -PI], [PI, -kr * PI]];
        for i in 0..2 {
            for j in 0..2 {
                assert!((b[(i, j)] - want[i][j]).abs() < 1e-12, "{i}{j}: {} vs {}", b[(i, j)], want[i][j]);
            }
        }
        // any window, with K_a: midpoint quadrature of the tooth matrix
        let mut cut = benchmark_cut(0.3, MillingMode::Down);
        cut.k_a = 1.5e8;
        let n = 200_000;
        let (st, ex) = (cut.entry_angle, cut.exit_angle);
        let mut q = Matrix3x2::zeros();
        for i in 0..n {
            q += cut.tooth_matrix(st + (ex - st) * (i as f64 + 0.5) / n as f64);
        }
        q *= (ex - st) / n as f64 * 2.0 / TAU;
        assert!((q - cut.average_directional_matrix()).norm() < 1e-9);
    }

    #[test]
    fn interval_averages_tile_the_period_average() {
        let cut = benchmark_cut(0.05, MillingMode::Down);
        let m = 37;
        let d = TAU / 2.0 / m as f64;
        let mean: Matrix3x2<f64> =
            (0..m).map(|i| cut.interval_average(i as f64 * d, (i + 1) as f64 * d)).sum::<Matrix3x2<f64>>() / m as f64;
        assert!((mean - cut.average_directional_matrix()).norm() < 1e-12);
        // and one interval equals the fine point-sampled average over it
        let (a, b) = (2.9, 3.05);
        let n = 100_000;
        let pt: Matrix3x2<f64> =
            (0..n).map(|i| cut.point_value(a + (b - a) * (i as f64 + 0.5) / n as f64)).sum::<Matrix3x2<f64>>() / n as f64;
        assert!((pt - cut.interval_average(a, b)).norm() < 1e-4);
    }
}
