//! Zero-order approximation of milling stability (Altintas & Budak 1995, *CIRP Annals* 44/1;
//! Altintas, *Manufacturing Automation*, 2nd ed., section 3.4).
//!
//! With the period-averaged directional matrix `B_bar` (3 x 2, [`MillingCut`]), the dynamic
//! force `F = a K_t (1 - e^{-i w T}) B_bar r_xy` and the displacement `r = G(i w) F`, a chatter
//! vibration at `w_c` exists when `1 = a K_t (1 - e^{-i w_c T}) lambda`, `lambda` an eigenvalue of
//! the 2 x 2 oriented FRF `G_0 = P G(i w_c) B_bar` (`P` picks x, y). With `X = 1 / lambda`
//! (Altintas-Budak `Lambda = -(N / 4 pi) X`), a real positive depth needs `X_R > 0`, and then
//!
//! ```text
//! a_lim = |X|^2 / (2 K_t X_R)  =  -2 pi Lambda_R (1 + kappa^2) / (N K_t),  kappa = Lambda_I / Lambda_R
//! eps   = 2 atan2(X_R, X_I)  = pi - 2 atan(kappa)   (phase between waves, in (0, 2 pi))
//! n     = 60 w_c / (N (2 pi k + eps)),   k = 0, 1, 2, ...                 [rpm]
//! ```
//!
//! (Altintas-Budak Eqs. 17, 20, 21). Sweeping `w_c` draws lobe `k` for each eigenvalue branch;
//! the critical depth at a speed is the lower envelope of all lobes. For a single mode along x
//! in slotting this gives `a_lim = -2 / (N K_n Re G_xx)` and the absolute minimum
//! `a_min = 2 k zeta (1 + zeta) / (N K_n / 4)` (0.298 mm for the benchmark of `docs/data.md`).

use super::{ChatterError, LobeCurve, LobeDiagram, MillingCut, ToolPointModes, check_speeds};
use crate::frequency_response::C64;
use nalgebra::{Matrix2, Matrix3x2};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Settings of the chatter-frequency sweep.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ZeroOrderSettings {
    /// Number of chatter frequencies (log-spaced) in the sweep.
    pub frequency_points: usize,
    /// Sweep range [Hz]; `None`: from half the lowest to twice the highest natural frequency.
    pub frequency_range_hz: Option<(f64, f64)>,
}

impl Default for ZeroOrderSettings {
    fn default() -> Self {
        ZeroOrderSettings { frequency_points: 4000, frequency_range_hz: None }
    }
}

/// A critical point of one eigenvalue branch at one chatter frequency.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CriticalPoint {
    /// Critical depth a_lim [m].
    pub depth: f64,
    /// Phase between inner and outer modulation eps [rad], in (0, 2 pi).
    pub phase: f64,
}

impl CriticalPoint {
    /// Spindle speed [rpm] of lobe `k` at chatter frequency `omega_c` [rad/s].
    pub fn speed_rpm(&self, omega_c: f64, teeth: usize, k: usize) -> f64 {
        60.0 * omega_c / (teeth as f64 * (TAU * k as f64 + self.phase))
    }
}

/// Oriented FRF `G_0 = P G(i w) B_bar` (2 x 2) [m/N] at `omega` [rad/s].
pub fn oriented_frf(modes: &ToolPointModes, b_bar: &Matrix3x2<f64>, omega: f64) -> Matrix2<C64> {
    let g = modes.receptance(omega);
    let mut g0 = Matrix2::<C64>::zeros();
    for i in 0..2 {
        for j in 0..2 {
            g0[(i, j)] = (0..3).map(|l| g[(i, l)] * b_bar[(l, j)]).sum();
        }
    }
    g0
}

fn eigenvalues2(m: &Matrix2<C64>) -> [C64; 2] {
    let half_tr = (m[(0, 0)] + m[(1, 1)]) * 0.5;
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    let d = (half_tr * half_tr - det).sqrt();
    let mut lam = [half_tr + d, half_tr - d];
    // a zero eigenvalue (a direction without a mode, e.g. 1 DOF) comes out as rounding noise,
    // whose inverse would give a meaningless depth: snap it to zero
    let scale = lam[0].norm().max(lam[1].norm());
    for l in &mut lam {
        if l.norm() < 1e-12 * scale {
            *l = C64::new(0.0, 0.0);
        }
    }
    lam
}

/// Critical point of an eigenvalue `lambda` of the oriented FRF (module doc), `None` if it
/// gives no positive depth (`X_R <= 0`).
pub fn critical_point(lambda: C64, k_t: f64) -> Option<CriticalPoint> {
    if lambda.norm() == 0.0 {
        return None;
    }
    let x = C64::new(1.0, 0.0) / lambda;
    if x.re <= 0.0 || !x.re.is_finite() {
        return None;
    }
    Some(CriticalPoint { depth: x.norm_sqr() / (2.0 * k_t * x.re), phase: 2.0 * x.re.atan2(x.im) })
}

/// Both eigenvalue branches' critical points at chatter frequency `omega` [rad/s].
pub fn critical_points(modes: &ToolPointModes, cut: &MillingCut, omega: f64) -> [Option<CriticalPoint>; 2] {
    let lam = eigenvalues2(&oriented_frf(modes, &cut.average_directional_matrix(), omega));
    [critical_point(lam[0], cut.k_t), critical_point(lam[1], cut.k_t)]
}

/// The zero-order lobe diagram on `speeds_rpm` (increasing, > 0): the lower envelope of all lobes
/// and the lobe curves (points inside the speed range, depths up to 3x the largest finite
/// envelope depth, for drawing).
pub fn lobes(
    modes: &ToolPointModes,
    cut: &MillingCut,
    speeds_rpm: &[f64],
    settings: &ZeroOrderSettings,
) -> Result<LobeDiagram, ChatterError> {
    modes.validate()?;
    cut.validate()?;
    check_speeds(speeds_rpm)?;
    let (f_lo, f_hi) = match settings.frequency_range_hz {
        Some(r) => r,
        None => {
            let (lo, hi) = modes.frequency_range_hz();
            (0.5 * lo, 2.0 * hi)
        }
    };
    if !(f_lo > 0.0 && f_hi > f_lo && f_hi.is_finite()) || settings.frequency_points < 2 {
        return Err(ChatterError::Settings(format!(
            "chatter-frequency sweep needs 0 < f_lo < f_hi and >= 2 points, got ({f_lo}, {f_hi}) Hz, {} points",
            settings.frequency_points
        )));
    }
    let nf = settings.frequency_points;
    let b_bar = cut.average_directional_matrix();
    let (n_min, n_max) = (speeds_rpm[0], speeds_rpm[speeds_rpm.len() - 1]);
    let n_teeth = cut.teeth;
    let k_max = (60.0 * f_hi / (n_teeth as f64 * n_min)).ceil() as usize + 1;

    // eigenvalue branches over the sweep, tracked by continuity
    let mut omegas = Vec::with_capacity(nf);
    let mut branches: [Vec<Option<CriticalPoint>>; 2] = [Vec::with_capacity(nf), Vec::with_capacity(nf)];
    let mut prev: Option<[C64; 2]> = None;
    for i in 0..nf {
        let f = f_lo * (f_hi / f_lo).powf(i as f64 / (nf - 1) as f64);
        let w = TAU * f;
        let mut lam = eigenvalues2(&oriented_frf(modes, &b_bar, w));
        if let Some(p) = prev
            && (lam[0] - p[1]).norm() + (lam[1] - p[0]).norm() < (lam[0] - p[0]).norm() + (lam[1] - p[1]).norm()
        {
            lam.swap(0, 1);
        }
        prev = Some(lam);
        omegas.push(w);
        for b in 0..2 {
            branches[b].push(critical_point(lam[b], cut.k_t));
        }
    }

    let ns = speeds_rpm.len();
    let mut depth = vec![f64::INFINITY; ns];
    let mut freq = vec![f64::NAN; ns];
    let mut curves: Vec<LobeCurve> = Vec::new();
    for k in 0..=k_max {
        for branch in &branches {
            let mut run: Vec<(f64, f64)> = Vec::new();
            for i in 0..nf {
                let here = branch[i].map(|c| (c.speed_rpm(omegas[i], n_teeth, k), c.depth));
                if let (Some((n1, a1)), Some(Some(c0))) = (here, if i > 0 { Some(branch[i - 1]) } else { None }) {
                    let (n0, a0) = (c0.speed_rpm(omegas[i - 1], n_teeth, k), c0.depth);
                    envelope_segment(
                        speeds_rpm,
                        (n0, a0),
                        (n1, a1),
                        0.5 * (omegas[i - 1] + omegas[i]) / TAU,
                        &mut depth,
                        &mut freq,
                    );
                }
                match here {
                    Some(p) if p.0 >= n_min && p.0 <= n_max => run.push(p),
                    _ => {
                        if run.len() > 1 {
                            curves.push(LobeCurve { lobe: k, points: std::mem::take(&mut run) });
                        }
                        run.clear();
                    }
                }
            }
            if run.len() > 1 {
                curves.push(LobeCurve { lobe: k, points: run });
            }
        }
    }
    let cap = 3.0 * depth.iter().copied().filter(|d| d.is_finite()).fold(0.0, f64::max);
    let lobes = curves
        .into_iter()
        .filter_map(|c| {
            let points: Vec<(f64, f64)> = c.points.into_iter().filter(|p| p.1 <= cap).collect();
            (points.len() > 1).then_some(LobeCurve { lobe: c.lobe, points })
        })
        .collect();
    Ok(LobeDiagram {
        speeds_rpm: speeds_rpm.to_vec(),
        critical_depth: depth,
        chatter_frequency_hz: freq,
        lobes,
        method: "zero-order".into(),
    })
}

/// Lower the envelope on the grid speeds covered by the segment `p0 - p1` (linear in speed).
fn envelope_segment(speeds: &[f64], p0: (f64, f64), p1: (f64, f64), f_hz: f64, depth: &mut [f64], freq: &mut [f64]) {
    let (lo, hi) = if p0.0 <= p1.0 { (p0, p1) } else { (p1, p0) };
    let i0 = speeds.partition_point(|&s| s < lo.0);
    let i1 = speeds.partition_point(|&s| s <= hi.0);
    for i in i0..i1 {
        let t = if hi.0 > lo.0 { (speeds[i] - lo.0) / (hi.0 - lo.0) } else { 0.0 };
        let a = lo.1 + t * (hi.1 - lo.1);
        if a < depth[i] {
            depth[i] = a;
            freq[i] = f_hz;
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::chatter::{CutAxis, DirectionalMode, speed_grid};
    use crate::milling_forces::{MillingMode, Tool};

    /// The stability benchmark of `docs/data.md` (1 DOF along x unless `both`).
    pub(crate) fn benchmark_modes(both: bool) -> ToolPointModes {
        let m = |axis| DirectionalMode { frequency_hz: 922.0, damping_ratio: 0.011, stiffness: 1.34e6, axis };
        let list = if both { vec![m(CutAxis::X), m(CutAxis::Y)] } else { vec![m(CutAxis::X)] };
        ToolPointModes::from_directional(&list).expect("valid")
    }

    pub(crate) fn benchmark_cut(ae_over_d: f64, mode: MillingMode) -> MillingCut {
        let tool = Tool::uniform("benchmark", 0.01, 2, 0.0);
        MillingCut::new(&tool, ae_over_d * 0.01, mode, 6e8, 2e8, 0.0).expect("valid cut")
    }

    #[test]
    fn one_dof_slotting_minimum_is_the_closed_form() {
        // a_min = 2 k zeta (1 + zeta) / (N K_n / 4) = 0.29803 mm for the benchmark
        let a_min: f64 = 2.0 * 1.34e6 * 0.011 * 1.011 / (2.0 * 2e8 / 4.0);
        assert!((a_min * 1e3 - 0.298).abs() < 5e-4);
        let modes = benchmark_modes(false);
        let cut = benchmark_cut(1.0, MillingMode::Up);
        // the ZOA's critical depth along the sweep against -2 / (N K_n Re G)
        let mut best = f64::INFINITY;
        for i in 0..20_000 {
            let w = TAU * (900.0 + 60.0 * i as f64 / 20_000.0);
            let re = modes.receptance(w)[(0, 0)].re;
            let pts = critical_points(&modes, &cut, w);
            let p = pts.iter().flatten().next();
            if re < 0.0 {
                let a = p.expect("positive depth where Re G < 0").depth;
                assert!((a + 2.0 / (2.0 * 2e8 * re)).abs() < 1e-12 * a, "{w}");
                best = best.min(a);
            } else {
                assert!(p.is_none());
            }
        }
        assert!((best - a_min).abs() < 1e-5 * a_min, "{best} vs {a_min}");
        // the envelope on 5-25 krpm reaches the minimum (within the grid's resolution)
        let d = lobes(&modes, &cut, &speed_grid(5000.0, 25000.0, 2001), &ZeroOrderSettings::default()).expect("lobes");
        let env_min = d.critical_depth.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(env_min >= a_min * (1.0 - 1e-9) && env_min < a_min * 1.01, "{env_min}");
    }

    #[test]
    fn lobe_minima_sit_at_the_phase_of_the_real_part_minimum() {
        // Re G is minimal at w = w_n sqrt(1 + 2 zeta); there X = -4 / (N K_r G) has phase
        // eps = 2 atan2(X_R, X_I); lobe k minimum at n = 60 w / (N (2 pi k + eps)).
        let modes = benchmark_modes(false);
        let cut = benchmark_cut(1.0, MillingMode::Up);
        let wn = TAU * 922.0;
        let w = wn * (1.0f64 + 2.0 * 0.011).sqrt();
        let g = modes.receptance(w)[(0, 0)];
        let x = C64::new(-4.0, 0.0) / (g * (2.0 / 3.0));
        let eps = 2.0 * x.re.atan2(x.im);
        let grid = speed_grid(5000.0, 25000.0, 20001);
        let d = lobes(&modes, &cut, &grid, &ZeroOrderSettings::default()).expect("lobes");
        for k in 1..=3 {
            let n_star = 60.0 * w / (2.0 * (TAU * k as f64 + eps));
            // local minimum of the envelope within +-8 % of n_star
            let (i_min, _) = grid
                .iter()
                .enumerate()
                .filter(|(_, n)| (**n - n_star).abs() < 0.08 * n_star)
                .map(|(i, _)| (i, d.critical_depth[i]))
                .fold((0, f64::INFINITY), |b, x| if x.1 < b.1 { x } else { b });
            assert!((grid[i_min] - n_star).abs() < 0.002 * n_star, "lobe {k}: {} vs {n_star}", grid[i_min]);
        }
        // the main lobe in range: k = 1 near 15.97 krpm
        let n1 = 60.0 * w / (2.0 * (TAU + eps));
        assert!((n1 - 15970.0).abs() < 60.0, "{n1}");
        assert!(!d.lobes.is_empty());
    }

    #[test]
    fn two_dof_symmetric_matches_a_sweep_of_the_determinant() {
        // independent oracle: det(I - a K_t (1 - e^{-i w T}) G_0) = 0 at the reported point
        let modes = benchmark_modes(true);
        let cut = benchmark_cut(0.5, MillingMode::Down);
        let b = cut.average_directional_matrix();
        for f in [930.0, 945.0, 980.0] {
            let w = TAU * f;
            for p in critical_points(&modes, &cut, w).iter().flatten() {
                let n = p.speed_rpm(w, 2, 2);
                let t = 60.0 / (2.0 * n);
                let c = C64::new(p.depth * cut.k_t, 0.0) * (C64::new(1.0, 0.0) - C64::new(0.0, -w * t).exp());
                let g0 = oriented_frf(&modes, &b, w);
                let m = Matrix2::<C64>::identity() - g0 * c;
                let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
                assert!(det.norm() < 1e-9, "{f} Hz: |det| = {}", det.norm());
            }
        }
    }
}
