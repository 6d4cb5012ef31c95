//! Time-domain simulation of milling with the regenerative chip (Tlusty & Ismail 1981, *CIRP
//! Annals* 30/1; Altintas, *Manufacturing Automation*, 2nd ed., section 3.5).
//!
//! Each step `dt = T / steps_per_tooth` (T the tooth period), for every tooth `j` and axial slice
//! `l` (height `z_l`, immersion `phi = theta + 2 pi j / N - (2 tan beta / D) z_l`, the helix lag)
//! inside the window `[phi_st, phi_ex]`:
//!
//! ```text
//! reach = (x_feed(t) + r_x) sin phi + r_y cos phi         (how far the edge reaches, feed x_feed = f_z t / T)
//! h     = reach - surface(l, phi)                           (chip from the current and earlier vibration)
//! h <= 0: no force, surface kept (the tool jumped out of the cut)
//! h >  0: F_t = K_t h dz, F_n = K_n h dz, F_a = K_a h dz, and surface(l, phi) = reach
//! ```
//!
//! The surface is stored per slice at every angle the teeth visit (`N steps_per_tooth` per
//! revolution), so after a jump-out the chip is taken from the last tooth that cut there (multiple
//! regeneration). The force `F = (-F_t cos phi - F_n sin phi, F_t sin phi - F_n cos phi, F_a)`
//! drives every mode, `q_r'' + 2 zeta_r w_r q_r' + w_r^2 q_r = phi_r . F`, integrated exactly with
//! the force held over the step ([`super::full_discretization`]'s modal step). Edge forces do not
//! regenerate and are left out.
//!
//! **Chatter indicator** (once-per-tooth sampling): the tool displacement `r_xy` is sampled once
//! per tooth period. A stable cut settles on a forced periodic motion, so the samples converge to
//! one point; chatter (Hopf or flip) keeps them apart. `early_spread` and `late_spread` are the
//! largest distances of the samples from their mean over tooth periods `[0.4 P, 0.6 P)` and
//! `[0.8 P, P)`; the cut chatters if `late_spread > 0.5 early_spread` and `late_spread` exceeds
//! `1e-9` of the displacement's peak-to-peak (the level of rounding). The time-step loop allocates
//! nothing ([`SimulationWorkspace`]).

use super::full_discretization::{ModeStep, mode_step};
use super::{ChatterError, MillingCut, ToolPointModes};
use nalgebra::{Vector2, Vector3};
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Settings of one simulation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimulationSettings {
    /// Time steps per tooth period (default 128).
    pub steps_per_tooth: usize,
    /// Simulated tooth periods P (default 400).
    pub tooth_periods: usize,
    /// Axial slices (default 1; use 10 or more with a helix).
    pub slices: usize,
    /// Feed per tooth f_z [m] (default 0.1 mm).
    pub feed_per_tooth: f64,
}

impl Default for SimulationSettings {
    fn default() -> Self {
        SimulationSettings { steps_per_tooth: 128, tooth_periods: 400, slices: 1, feed_per_tooth: 0.1e-3 }
    }
}

/// Result of one simulation (module doc for the indicator).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SimulationResult {
    /// Spread of the once-per-tooth samples in tooth periods `[0.4 P, 0.6 P)` [m].
    pub early_spread: f64,
    /// Spread in `[0.8 P, P)` [m].
    pub late_spread: f64,
    /// Peak-to-peak of the x-y displacement magnitude over the run [m].
    pub peak_to_peak: f64,
    /// Fraction of tooth-slice visits inside the window with `h <= 0` in the last fifth.
    pub jump_out_fraction: f64,
    /// The indicator's verdict.
    pub chatter: bool,
}

/// Reused buffers: the stored surface and the once-per-tooth samples.
#[derive(Debug, Clone, Default)]
pub struct SimulationWorkspace {
    surface: Vec<f64>,
    samples: Vec<Vector2<f64>>,
    steps: Vec<ModeStep>,
    state: Vec<Vector2<f64>>,
}

impl SimulationWorkspace {
    /// The once-per-tooth samples of `r_xy` of the last run [m].
    pub fn samples(&self) -> &[Vector2<f64>] {
        &self.samples
    }
}

fn spread(s: &[Vector2<f64>]) -> f64 {
    if s.is_empty() {
        return 0.0;
    }
    let mean = s.iter().sum::<Vector2<f64>>() / s.len() as f64;
    s.iter().map(|v| (v - mean).norm()).fold(0.0, f64::max)
}

/// Simulate the cut at `rpm` and axial depth `depth` [m] (module doc).
pub fn simulate(
    modes: &ToolPointModes,
    cut: &MillingCut,
    rpm: f64,
    depth: f64,
    settings: &SimulationSettings,
    ws: &mut SimulationWorkspace,
) -> Result<SimulationResult, ChatterError> {
    modes.validate()?;
    cut.validate()?;
    let s = settings;
    if s.steps_per_tooth < 8 || s.tooth_periods < 10 || s.slices == 0 || !(s.feed_per_tooth.is_finite() && s.feed_per_tooth > 0.0)
    {
        return Err(ChatterError::Settings(format!(
            "simulation needs >= 8 steps per tooth, >= 10 tooth periods, >= 1 slice and f_z > 0 m, got {s:?}"
        )));
    }
    if !(rpm.is_finite() && rpm > 0.0 && depth.is_finite() && depth > 0.0) {
        return Err(ChatterError::Settings(format!("spindle speed and depth must be finite and > 0, got {rpm} rpm, {depth} m")));
    }
    let n_teeth = cut.teeth;
    let k_steps = s.steps_per_tooth;
    let bins = n_teeth * k_steps;
    let t_tooth = cut.tooth_period(rpm);
    let dt = t_tooth / k_steps as f64;
    let d_theta = TAU / bins as f64;
    let dz = depth / s.slices as f64;
    let lag = cut.lag_rate();

    ws.surface.clear();
    ws.surface.resize(s.slices * bins, f64::NAN);
    ws.samples.clear();
    ws.samples.reserve(s.tooth_periods);
    ws.steps.clear();
    ws.steps.extend(modes.modes.iter().map(|m| mode_step(m.omega(), m.damping_ratio, dt)));
    ws.state.clear();
    ws.state.resize(modes.modes.len(), Vector2::zeros());

    let total = s.tooth_periods * k_steps;
    let (mut r_min, mut r_max) = (f64::INFINITY, 0.0f64);
    let (mut visits, mut jumps) = (0usize, 0usize);
    let late_from = s.tooth_periods * 4 / 5 * k_steps;
    for k in 0..total {
        // displacement at the step start
        let mut r = Vector3::zeros();
        for (m, q) in modes.modes.iter().zip(&ws.state) {
            r += m.shape * q.x;
        }
        if k % k_steps == 0 {
            ws.samples.push(Vector2::new(r.x, r.y));
        }
        let rn = Vector2::new(r.x, r.y).norm();
        r_min = r_min.min(rn);
        r_max = r_max.max(rn);
        let theta = k as f64 * d_theta;
        let x_feed = s.feed_per_tooth * k as f64 / k_steps as f64;
        let mut force = Vector3::zeros();
        for j in 0..n_teeth {
            let bin = (k + j * k_steps) % bins;
            for l in 0..s.slices {
                let z = (l as f64 + 0.5) * dz;
                let phi = (theta + TAU * j as f64 / n_teeth as f64 - lag * z).rem_euclid(TAU);
                if phi < cut.entry_angle || phi > cut.exit_angle {
                    continue;
                }
                let (sp, cp) = phi.sin_cos();
                let reach = (x_feed + r.x) * sp + r.y * cp;
                let cell = &mut ws.surface[l * bins + bin];
                let previous = if cell.is_nan() { (x_feed - s.feed_per_tooth) * sp } else { *cell };
                let h = reach - previous;
                if k >= late_from {
                    visits += 1;
                }
                if h <= 0.0 {
                    if k >= late_from {
                        jumps += 1;
                    }
                    if cell.is_nan() {
                        *cell = previous;
                    }
                    continue;
                }
                *cell = reach;
                let ft = cut.k_t * h * dz;
                let fn_ = cut.k_n * h * dz;
                force += Vector3::new(-ft * cp - fn_ * sp, ft * sp - fn_ * cp, cut.k_a * h * dz);
            }
        }
        for ((m, q), st) in modes.modes.iter().zip(ws.state.iter_mut()).zip(&ws.steps) {
            let u = m.shape.dot(&force);
            *q = st.phi0 * *q + st.psi0 * u;
        }
    }
    let p = s.tooth_periods;
    let early_spread = spread(&ws.samples[p * 2 / 5..p * 3 / 5]);
    let late_spread = spread(&ws.samples[p * 4 / 5..]);
    let peak_to_peak = r_max - r_min.min(r_max);
    let chatter = late_spread > 0.5 * early_spread && late_spread > 1e-9 * peak_to_peak;
    Ok(SimulationResult {
        early_spread,
        late_spread,
        peak_to_peak,
        jump_out_fraction: if visits > 0 { jumps as f64 / visits as f64 } else { 0.0 },
        chatter,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chatter::full_discretization::{DiscretizationSettings, DiscretizationWorkspace};
    use crate::chatter::zero_order_lobes::tests::{benchmark_cut, benchmark_modes};
    use crate::milling_forces::MillingMode;

    /// Just below the discretization's critical depth the simulated cut settles, just above it
    /// chatters, at several speeds, full and low immersion (the linear limit is what the
    /// nonlinear simulation crosses: the jump-out only bounds the amplitude after the onset).
    #[test]
    fn stable_below_and_chatter_above_the_predicted_limit() {
        let settings = DiscretizationSettings { tolerance: 1e-6, max_depth: 20e-3, ..Default::default() };
        let sim = SimulationSettings { tooth_periods: 600, ..Default::default() };
        let mut ws = SimulationWorkspace::default();
        for (both, ae, mode, speeds) in [
            (false, 1.0, MillingMode::Up, &[9000.0, 13000.0, 17000.0, 22000.0][..]),
            (true, 1.0, MillingMode::Down, &[10000.0, 16000.0][..]),
            (false, 0.05, MillingMode::Down, &[8000.0, 14000.0, 20000.0][..]),
        ] {
            let modes = benchmark_modes(both);
            let cut = benchmark_cut(ae, mode);
            let mut fd = DiscretizationWorkspace::new(&modes, &cut, &settings).expect("ws");
            for &rpm in speeds {
                let a = fd.critical_depth(rpm, &settings);
                assert!(a.is_finite(), "{rpm}");
                let below = simulate(&modes, &cut, rpm, 0.85 * a, &sim, &mut ws).expect("sim");
                let above = simulate(&modes, &cut, rpm, 1.15 * a, &sim, &mut ws).expect("sim");
                assert!(!below.chatter, "ae {ae} {rpm} rpm, {:.3} mm: {below:?}", 0.85 * a * 1e3);
                assert!(above.chatter, "ae {ae} {rpm} rpm, {:.3} mm: {above:?}", 1.15 * a * 1e3);
            }
        }
    }

    #[test]
    fn helix_slices_and_jump_out() {
        // With a helix and 10 slices the limit is still crossed (helix changes the onset a
        // little at these depths); deep in the unstable zone the tool leaves the cut.
        let modes = benchmark_modes(false);
        let mut cut = benchmark_cut(1.0, MillingMode::Up);
        cut.helix = 30f64.to_radians();
        let mut ws = SimulationWorkspace::default();
        let sim = SimulationSettings { slices: 10, tooth_periods: 400, ..Default::default() };
        let deep = simulate(&modes, &cut, 12000.0, 3e-3, &sim, &mut ws).expect("sim");
        assert!(deep.chatter && deep.jump_out_fraction > 0.05, "{deep:?}");
        let shallow = simulate(&modes, &cut, 12000.0, 0.1e-3, &sim, &mut ws).expect("sim");
        assert!(!shallow.chatter && shallow.jump_out_fraction == 0.0, "{shallow:?}");
        assert_eq!(ws.samples().len(), 400);
        assert!(simulate(&modes, &cut, -1.0, 1e-3, &sim, &mut ws).is_err());
    }
}
