//! Chatter: regenerative stability of milling at the tool point (`docs/model.md` section 7).
//!
//! # Public API (stable: later work adds, it does not rename)
//!
//! - [`ToolPointModes`] ([`tool_point_modes`]): the dynamic model at the tool point, a set of modes
//!   (natural frequency [Hz], damping ratio, mass-normalised shape in the cut frame [1/sqrt(kg)]).
//!   Built from the user's per-direction form ([`DirectionalMode`]: frequency, damping, stiffness
//!   [N/m], axis) or from any modal model ([`ToolPointModes::from_modal`]); its receptance
//!   `G(i w) = sum phi phi^T / (w_n^2 - w^2 + 2 i zeta w_n w)` [m/N].
//! - [`MillingCut`] ([`directional_coefficients`]): the cut (teeth, helix, entry/exit angles from
//!   `a_e / D` and the milling mode, cutting coefficients K_t, K_n, K_a [N/m^2]) and its
//!   directional coefficients, averaged over the tooth period or over any time interval.
//! - [`zero_order_lobes`]: Altintas-Budak zero-order approximation. [`zero_order_lobes::lobes`]
//!   gives a [`LobeDiagram`]: the critical depth (lower envelope) on a spindle-speed grid and the
//!   lobe curves for drawing.
//! - [`full_discretization`]: discretized monodromy (interval-averaged coefficients) for low
//!   radial immersion and flip lobes; critical depth by coarse scan + bisection; a
//!   [`LobeDiagram`] as well.
//! - [`regenerative_simulation`]: time-domain milling with regenerative chip, jump-out, helix
//!   slices and a chatter indicator.
//! - [`mode_coupling`]: the mode-coupling (non-regenerative) check for low robot modes.
//! - [`stability_margin`]: per-cut margin (critical / actual depth), the nearest stable speed and
//!   the largest stable depth, looked up in a shared [`LobeDiagram`]; a rayon function over a
//!   slice of cuts.
//!
//! Units: SI inside (m, N, s, rad, N/m, N/m^2, kg); spindle speeds in rpm (as
//! `milling_forces::spindle_period`). Cut frame as in `milling_forces`: `x` feed, `z` tool axis
//! (tip to spindle), `y = z x x`; the tooth at immersion `phi` sits at `R (sin phi, cos phi)`.

pub mod directional_coefficients;
pub mod full_discretization;
pub mod mode_coupling;
pub mod regenerative_simulation;
pub mod stability_margin;
pub mod tool_point_modes;
pub mod zero_order_lobes;

pub use directional_coefficients::MillingCut;
pub use tool_point_modes::{CutAxis, DirectionalMode, ToolPointMode, ToolPointModes};

use serde::{Deserialize, Serialize};
use std::fmt;

/// Why a chatter computation could not be done (bad input; never a panic).
#[derive(Debug, Clone, PartialEq)]
pub enum ChatterError {
    /// A mode or mode set is malformed (what, and the value).
    Modes(String),
    /// The cut is malformed.
    Cut(String),
    /// Solver settings are malformed.
    Settings(String),
}

impl fmt::Display for ChatterError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ChatterError::Modes(s) => write!(f, "tool-point modes: {s}"),
            ChatterError::Cut(s) => write!(f, "cut: {s}"),
            ChatterError::Settings(s) => write!(f, "chatter settings: {s}"),
        }
    }
}

impl std::error::Error for ChatterError {}

/// One lobe of a [`LobeDiagram`], for drawing: `(spindle speed [rpm], critical depth [m])` points
/// in order of the chatter frequency.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LobeCurve {
    /// Lobe number `k` (number of whole vibration waves between teeth).
    pub lobe: usize,
    /// Points `(rpm, depth [m])`.
    pub points: Vec<(f64, f64)>,
}

/// A stability lobe diagram: the critical axial depth on a grid of spindle speeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LobeDiagram {
    /// Spindle speeds [rpm], increasing.
    pub speeds_rpm: Vec<f64>,
    /// Critical depth [m] at each speed: the largest depth below which every depth is stable
    /// (zero-order: the lower envelope of all lobes; discretization: the first crossing of the
    /// depth scan). `f64::INFINITY` if no lobe limits that speed (within the searched range).
    pub critical_depth: Vec<f64>,
    /// Chatter frequency [Hz] at the critical point of each speed (NaN if unknown or unlimited).
    pub chatter_frequency_hz: Vec<f64>,
    /// The lobe curves for drawing (zero-order only; empty for discretization).
    pub lobes: Vec<LobeCurve>,
    /// Which method made it: "zero-order" or "full-discretization".
    pub method: String,
}

impl LobeDiagram {
    /// Critical depth [m] at `rpm` by linear interpolation between grid speeds; `None` outside
    /// the grid (an extrapolated stability limit is not a result).
    pub fn critical_depth_at(&self, rpm: f64) -> Option<f64> {
        let s = &self.speeds_rpm;
        if s.is_empty() || !rpm.is_finite() || rpm < s[0] || rpm > s[s.len() - 1] {
            return None;
        }
        let j = s.partition_point(|&v| v <= rpm);
        if j == 0 {
            return Some(self.critical_depth[0]);
        }
        if j >= s.len() {
            return Some(self.critical_depth[s.len() - 1]);
        }
        let (a, b) = (self.critical_depth[j - 1], self.critical_depth[j]);
        if !a.is_finite() || !b.is_finite() {
            return Some(a.min(b));
        }
        let t = (rpm - s[j - 1]) / (s[j] - s[j - 1]);
        Some(a + t * (b - a))
    }
}

/// A uniform spindle-speed grid `n` points from `from_rpm` to `to_rpm` [rpm].
pub fn speed_grid(from_rpm: f64, to_rpm: f64, n: usize) -> Vec<f64> {
    match n {
        0 => Vec::new(),
        1 => vec![from_rpm],
        _ => (0..n).map(|i| from_rpm + (to_rpm - from_rpm) * i as f64 / (n - 1) as f64).collect(),
    }
}

pub(crate) fn check_speeds(speeds_rpm: &[f64]) -> Result<(), ChatterError> {
    if speeds_rpm.is_empty() {
        return Err(ChatterError::Settings("the spindle-speed grid is empty".into()));
    }
    for (i, &s) in speeds_rpm.iter().enumerate() {
        if !(s.is_finite() && s > 0.0) {
            return Err(ChatterError::Settings(format!("spindle speed {i} must be finite and > 0 rpm, got {s}")));
        }
        if i > 0 && s <= speeds_rpm[i - 1] {
            return Err(ChatterError::Settings(format!(
                "spindle speeds must increase: speed {i} is {s} rpm after {}",
                speeds_rpm[i - 1]
            )));
        }
    }
    Ok(())
}
