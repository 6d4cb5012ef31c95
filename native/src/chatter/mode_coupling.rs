//! Mode-coupling check for the robot's low-frequency modes (Tlusty's mode coupling; for robotic
//! milling Pan et al. 2006, *J. Mater. Process. Technol.* 173, Eqs. 1-9).
//!
//! The robot's structural modes (10-50 Hz) vibrate far below the tooth frequency, so between two
//! teeth the tool hardly moves: the chip varies with the current displacement, not with the
//! difference to the previous tooth (no regeneration). With the period-averaged directional
//! matrix `B_bar` ([`MillingCut::average_directional_matrix`]) the cutting force is a
//! displacement feedback `F = a K_t B_bar r_xy`, non-symmetric, and the modal equations become
//!
//! ```text
//! q'' + 2 Z Omega q' + (Omega^2 - a K_t Phi^T B_bar Phi_xy) q = 0
//! ```
//!
//! Two modes with different stiffness along different principal directions can then exchange
//! energy (flutter): the cut is unstable when an eigenvalue of this system has a positive real
//! part. Whether that happens depends on the feed direction relative to the principal stiffness
//! directions (for two undamped modes with equal modal mass, Pan et al. Eq. 9: the eigenvalues of
//! `K - a K_t B_bar` turn complex). The critical depth is found with the rule of the
//! discretization (coarse scan then bisection, `full_discretization` module doc).

use super::{ChatterError, MillingCut, ToolPointModes};
use nalgebra::{DMatrix, Matrix2, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Result of the mode-coupling check.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModeCouplingCheck {
    /// Smallest axial depth [m] at which the modes couple into an unstable vibration
    /// (`f64::INFINITY` if stable up to the searched depth).
    pub critical_depth: f64,
    /// Frequency [Hz] of the vibration growing at the critical depth (NaN if none).
    pub frequency_hz: f64,
    /// Principal static stiffnesses of the modes in the cut plane, `[k_min, k_max]` [N/m]
    /// (`f64::INFINITY` where the modes give no compliance).
    pub principal_stiffness: [f64; 2],
    /// Angle from the feed direction (x) to the compliant principal direction (of `k_min`) [rad],
    /// in `(-pi/2, pi/2]`.
    pub compliant_direction_angle: f64,
    /// Angle from the feed direction to the mean cutting force per unit chip, `B_bar` applied to
    /// the chip normal of the mean engagement [rad] (where the cut pushes the tool).
    pub force_direction_angle: f64,
}

/// Largest real part [1/s] of the eigenvalues of the coupled system at depth `a` [m], and the
/// imaginary part [rad/s] of that eigenvalue.
fn growth_rate(modes: &ToolPointModes, kb: &nalgebra::Matrix3x2<f64>, a: f64) -> (f64, f64) {
    let n = modes.modes.len();
    let mut s = DMatrix::<f64>::zeros(2 * n, 2 * n);
    for (r, mr) in modes.modes.iter().enumerate() {
        let w = mr.omega();
        s[(r, n + r)] = 1.0;
        s[(n + r, r)] -= w * w;
        s[(n + r, n + r)] = -2.0 * mr.damping_ratio * w;
        for (c, mc) in modes.modes.iter().enumerate() {
            let f = kb * nalgebra::Vector2::new(mc.shape.x, mc.shape.y);
            s[(n + r, c)] += a * mr.shape.dot(&f);
        }
    }
    s.complex_eigenvalues()
        .iter()
        .map(|z| (z.re, z.im.abs()))
        .fold((f64::NEG_INFINITY, 0.0), |b, x| if x.0 > b.0 { x } else { b })
}

/// The mode-coupling check of `modes` (typically the robot's low modes in the cut frame) in
/// `cut`, searching depths up to `max_depth` [m] with coarse step `scan_step` and bisection to
/// `tolerance` [m].
pub fn mode_coupling_check(
    modes: &ToolPointModes,
    cut: &MillingCut,
    scan_step: f64,
    max_depth: f64,
    tolerance: f64,
) -> Result<ModeCouplingCheck, ChatterError> {
    modes.validate()?;
    cut.validate()?;
    if !(scan_step > 0.0 && max_depth >= scan_step && tolerance > 0.0 && max_depth.is_finite()) {
        return Err(ChatterError::Settings(format!(
            "mode coupling needs 0 < scan_step <= max_depth and tolerance > 0 (m), got {scan_step}, {max_depth}, {tolerance}"
        )));
    }
    let kb = cut.average_directional_matrix() * cut.k_t;
    // scan then bisect (the rule of full_discretization)
    let mut stable = 0.0;
    let mut a = scan_step;
    let mut critical_depth = f64::INFINITY;
    let mut frequency_hz = f64::NAN;
    loop {
        let (re, _) = growth_rate(modes, &kb, a);
        if re > 0.0 {
            let mut unstable = a;
            while unstable - stable > tolerance {
                let mid = 0.5 * (stable + unstable);
                if growth_rate(modes, &kb, mid).0 > 0.0 {
                    unstable = mid;
                } else {
                    stable = mid;
                }
            }
            critical_depth = 0.5 * (stable + unstable);
            frequency_hz = growth_rate(modes, &kb, unstable).1 / std::f64::consts::TAU;
            break;
        }
        stable = a;
        if a >= max_depth {
            break;
        }
        a = (a + scan_step).min(max_depth);
    }
    // principal stiffness in the cut plane from the xy static compliance
    let c3 = modes.static_compliance();
    let c = Matrix2::new(c3[(0, 0)], c3[(0, 1)], c3[(1, 0)], c3[(1, 1)]);
    let eig = SymmetricEigen::new(c);
    let (i_max, i_min) = if eig.eigenvalues[0] >= eig.eigenvalues[1] { (0, 1) } else { (1, 0) };
    let stiff = |v: f64| if v > 0.0 { 1.0 / v } else { f64::INFINITY };
    let v = eig.eigenvectors.column(i_max);
    let mut angle = v[1].atan2(v[0]);
    if angle > std::f64::consts::FRAC_PI_2 {
        angle -= std::f64::consts::PI;
    } else if angle <= -std::f64::consts::FRAC_PI_2 {
        angle += std::f64::consts::PI;
    }
    // mean chip normal: the average over the window of u(phi) = (sin phi, cos phi)
    let mid = 0.5 * (cut.entry_angle + cut.exit_angle);
    let f = kb * nalgebra::Vector2::new(mid.sin(), mid.cos());
    Ok(ModeCouplingCheck {
        critical_depth,
        frequency_hz,
        principal_stiffness: [stiff(eig.eigenvalues[i_max]), stiff(eig.eigenvalues[i_min])],
        compliant_direction_angle: angle,
        force_direction_angle: f.y.atan2(f.x),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chatter::{ToolPointMode, zero_order_lobes::tests::benchmark_cut};
    use crate::milling_forces::MillingMode;
    use nalgebra::Vector3;
    use std::f64::consts::{PI, TAU};

    /// Two robot-like modes (equal modal mass m), stiffnesses k1 < k2 along principal axes at
    /// angle `theta` from the feed.
    fn robot_modes(k1: f64, k2: f64, theta: f64, zeta: f64) -> ToolPointModes {
        let m: f64 = 100.0;
        let e1 = Vector3::new(theta.cos(), theta.sin(), 0.0);
        let e2 = Vector3::new(-theta.sin(), theta.cos(), 0.0);
        let mode = |k: f64, e: Vector3<f64>| ToolPointMode {
            frequency_hz: (k / m).sqrt() / TAU,
            damping_ratio: zeta,
            shape: e / m.sqrt(),
        };
        ToolPointModes::from_modes(vec![mode(k1, e1), mode(k2, e2)]).expect("valid")
    }

    /// Two robot-like modes as [`robot_modes`], with mass-proportional damping `C = c M`
    /// (modal damping `c` for every mode: `zeta_r = c / (2 w_r)`).
    fn mass_damped_modes(k1: f64, k2: f64, theta: f64, c: f64) -> ToolPointModes {
        let mut set = robot_modes(k1, k2, theta, 0.5);
        for m in &mut set.modes {
            m.damping_ratio = c / (2.0 * m.omega());
        }
        set
    }

    /// The onset in closed form for two modes of equal modal mass `m` with mass-proportional
    /// damping `C = c M` (Pan et al. 2006 Eq. 9 with damping). In physical coordinates
    /// `r'' + c r' + A(a) r = 0`, `A = (K - a K_t B_bar) / m` (2 x 2, the cut plane). Along an
    /// eigenvector of `A` with eigenvalue `mu = p + i q` the motion is `s^2 + c s + mu = 0`,
    /// whose roots lie in the left half plane iff `p > 0` and `q^2 < c^2 p` (Routh-Hurwitz for
    /// complex coefficients: `Re sqrt(c^2/4 - mu) < c/2`). With `tr(a) = t0 - a t1` and
    /// `det(a) = d0 - a d1 + a^2 d2` of `m A`:
    /// - flutter (complex pair, `p = tr / 2m`, `q^2 = (det - tr^2 / 4) / m^2`):
    ///   `det - tr^2/4 - c^2 m tr / 2 = 0`, a quadratic in `a`;
    /// - divergence (a real eigenvalue through zero): `det(a) = 0`.
    ///
    /// The onset is the smallest positive root of either. For `c -> 0` it is the undamped
    /// flutter point `tr^2 = 4 det`.
    fn damped_onset(k1: f64, k2: f64, theta: f64, c: f64, cut: &MillingCut) -> f64 {
        let m = 100.0; // as robot_modes
        let r = Matrix2::new(theta.cos(), -theta.sin(), theta.sin(), theta.cos());
        let k = r * Matrix2::new(k1, 0.0, 0.0, k2) * r.transpose();
        let b3 = cut.average_directional_matrix() * cut.k_t;
        let b = Matrix2::new(b3[(0, 0)], b3[(0, 1)], b3[(1, 0)], b3[(1, 1)]);
        let (t0, t1) = (k.trace(), b.trace());
        let d0 = k.determinant();
        let d2 = b.determinant();
        let d1 = k[(0, 0)] * b[(1, 1)] + k[(1, 1)] * b[(0, 0)] - k[(0, 1)] * b[(1, 0)] - k[(1, 0)] * b[(0, 1)];
        let smallest_positive_root = |qa: f64, qb: f64, qc: f64| -> f64 {
            if qa.abs() < 1e-300 {
                let a = -qc / qb;
                return if a > 0.0 { a } else { f64::INFINITY };
            }
            let disc = qb * qb - 4.0 * qa * qc;
            if disc < 0.0 {
                return f64::INFINITY;
            }
            [(-qb - disc.sqrt()) / (2.0 * qa), (-qb + disc.sqrt()) / (2.0 * qa)]
                .iter()
                .copied()
                .filter(|a| *a > 0.0)
                .fold(f64::INFINITY, f64::min)
        };
        // det - tr^2/4 - c^2 m tr/2 as A a^2 + B a + C
        let h = 0.5 * c * c * m;
        let flutter = smallest_positive_root(d2 - 0.25 * t1 * t1, -d1 + 0.5 * t0 * t1 + h * t1, d0 - 0.25 * t0 * t0 - h * t0);
        let divergence = smallest_positive_root(d2, -d1, d0);
        flutter.min(divergence)
    }

    /// Mass-proportional damping, light (c = 0.2 /s) and moderate (c = 2 % of the first mode's
    /// circular frequency, times 2): the solver's onset (4 x 4 state eigenvalues, scan +
    /// bisection) is the closed form of [`damped_onset`] at five feed orientations.
    #[test]
    fn mass_damped_onset_matches_the_closed_form() {
        let cut = benchmark_cut(0.5, MillingMode::Down);
        let (k1, k2) = (1.0e6, 1.6e6);
        let w1 = (k1 / 100.0f64).sqrt();
        let mut onsets = Vec::new();
        for c in [0.2, 2.0 * 0.02 * w1] {
            for deg in [-60.0f64, -30.0, 0.0, 30.0, 60.0] {
                let theta = deg.to_radians();
                let oracle = damped_onset(k1, k2, theta, c, &cut);
                let check = mode_coupling_check(&mass_damped_modes(k1, k2, theta, c), &cut, 0.1e-3, 50e-3, 1e-8).expect("check");
                if oracle < 50e-3 {
                    onsets.push(oracle);
                    assert!(
                        (check.critical_depth - oracle).abs() < 1e-4 * oracle + 2e-8,
                        "c {c}, {deg} deg: {} vs {oracle}",
                        check.critical_depth
                    );
                } else {
                    assert!(check.critical_depth.is_infinite(), "c {c}, {deg} deg: {} vs {oracle}", check.critical_depth);
                }
                // principal directions as built
                assert!((check.principal_stiffness[0] - k1).abs() < 1e-6 * k1);
                assert!((check.principal_stiffness[1] - k2).abs() < 1e-6 * k2);
                let d = (check.compliant_direction_angle - theta).rem_euclid(PI);
                assert!(d.min(PI - d) < 1e-9, "{deg}");
            }
        }
        // the feed direction relative to the principal directions matters
        let (lo, hi) = onsets.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &a| (l.min(a), h.max(a)));
        assert!(onsets.len() >= 2 && hi > 1.5 * lo, "{onsets:?}");
    }

    /// Equal damping ratios (`C` not proportional to `M`): the vanishing-damping limit of the
    /// onset is not the undamped flutter point but lies below it (Ziegler-Bottema
    /// destabilization paradox of non-conservative systems; Kirillov, *Nonconservative
    /// Stability Problems of Modern Physics*, 2013, chapter 1): at -60 deg, 1.4248 mm against
    /// the undamped 1.4311 mm whatever the size of zeta. The solver never reports an onset above
    /// the undamped one, and with mass-proportional damping of the same size it meets it.
    #[test]
    fn equal_damping_ratios_couple_no_later_than_the_undamped_system() {
        let cut = benchmark_cut(0.5, MillingMode::Down);
        let (k1, k2) = (1.0e6, 1.6e6);
        for deg in [-60.0f64, -30.0, 0.0, 30.0, 60.0] {
            let theta = deg.to_radians();
            let undamped = damped_onset(k1, k2, theta, 0.0, &cut);
            let tiny = mode_coupling_check(&robot_modes(k1, k2, theta, 1e-7), &cut, 0.1e-3, 50e-3, 1e-8).expect("check");
            if undamped.is_finite() && undamped < 50e-3 {
                assert!(tiny.critical_depth <= undamped * (1.0 + 1e-6) + 2e-8, "{deg}: {} vs {undamped}", tiny.critical_depth);
                assert!(tiny.critical_depth > 0.98 * undamped, "{deg}: {} vs {undamped}", tiny.critical_depth);
                let proportional =
                    mode_coupling_check(&mass_damped_modes(k1, k2, theta, 1e-5), &cut, 0.1e-3, 50e-3, 1e-8).expect("check");
                assert!(
                    (proportional.critical_depth - undamped).abs() < 1e-4 * undamped,
                    "{deg}: {} vs {undamped}",
                    proportional.critical_depth
                );
            }
        }
    }

    #[test]
    fn damping_raises_the_coupling_depth() {
        let cut = benchmark_cut(0.5, MillingMode::Down);
        let theta = (-30.0f64).to_radians();
        let low = mode_coupling_check(&robot_modes(1.0e6, 1.6e6, theta, 1e-4), &cut, 0.1e-3, 100e-3, 1e-7).expect("check");
        let high = mode_coupling_check(&robot_modes(1.0e6, 1.6e6, theta, 0.05), &cut, 0.1e-3, 100e-3, 1e-7).expect("check");
        assert!(low.critical_depth.is_finite(), "{low:?}");
        assert!(high.critical_depth > low.critical_depth, "{high:?} vs {low:?}");
    }
}
