//! Stability margin of planned cuts, looked up in a [`LobeDiagram`].
//!
//! For a cut at spindle speed `n` [rpm] and axial depth `a` [m], with `a_lim(n)` the diagram's
//! critical depth (linear between grid speeds):
//!
//! - margin `a_lim(n) / a` (>= 1: stable with that factor of depth to spare; < 1: chatter
//!   predicted);
//! - the largest stable depth at the planned speed, `a_lim(n)`;
//! - the nearest stable speed: the grid speed closest to `n` whose critical depth exceeds `a` by
//!   the factor `safety` (default [`DEFAULT_SPEED_SAFETY`]), so that a speed on the steep flank
//!   of a lobe is not offered as a cure; `None` if no speed of the grid qualifies.
//!
//! A speed outside the diagram's grid has no margin (`None`): an extrapolated stability limit
//! is not a result.

use super::LobeDiagram;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Depth factor a proposed speed must keep over the planned depth.
pub const DEFAULT_SPEED_SAFETY: f64 = 1.2;

/// Stability of one planned cut.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CutStability {
    /// Critical depth / planned depth [-] (`f64::INFINITY` if no lobe limits the speed).
    pub margin: f64,
    /// Largest stable depth at the planned speed [m].
    pub critical_depth: f64,
    /// Nearest grid speed [rpm] where the planned depth is stable with the safety factor
    /// (the planned speed itself if it qualifies).
    pub nearest_stable_rpm: Option<f64>,
}

impl CutStability {
    /// Whether chatter is predicted (margin below 1).
    pub fn chatters(&self) -> bool {
        self.margin < 1.0
    }
}

/// The stability of a cut at `rpm` and `depth` [m] (module doc); `None` if `rpm` is outside
/// the diagram or `depth` is not positive.
pub fn cut_stability(diagram: &LobeDiagram, rpm: f64, depth: f64, safety: f64) -> Option<CutStability> {
    if !(depth.is_finite() && depth > 0.0) {
        return None;
    }
    let critical_depth = diagram.critical_depth_at(rpm)?;
    let margin = critical_depth / depth;
    let nearest_stable_rpm = if margin >= safety {
        Some(rpm)
    } else {
        diagram
            .speeds_rpm
            .iter()
            .zip(&diagram.critical_depth)
            .filter(|(_, a)| **a >= safety * depth)
            .map(|(s, _)| *s)
            .min_by(|a, b| (a - rpm).abs().total_cmp(&(b - rpm).abs()))
    };
    Some(CutStability { margin, critical_depth, nearest_stable_rpm })
}

/// [`cut_stability`] for many cuts `(rpm, depth [m])` against one diagram, in parallel (rayon).
pub fn cut_stabilities(diagram: &LobeDiagram, cuts: &[(f64, f64)], safety: f64) -> Vec<Option<CutStability>> {
    cuts.par_iter().map(|&(rpm, depth)| cut_stability(diagram, rpm, depth, safety)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn diagram() -> LobeDiagram {
        // a V-shaped lobe: 2 mm at 10 krpm, 0.5 mm at 12 krpm, 4 mm at 14 krpm
        LobeDiagram {
            speeds_rpm: vec![10000.0, 11000.0, 12000.0, 13000.0, 14000.0],
            critical_depth: vec![2e-3, 1.25e-3, 0.5e-3, 2.25e-3, 4e-3],
            chatter_frequency_hz: vec![f64::NAN; 5],
            lobes: Vec::new(),
            method: "test".into(),
        }
    }

    #[test]
    fn margin_is_critical_over_actual_and_the_nearest_stable_speed_keeps_the_safety() {
        let d = diagram();
        // at 11.5 krpm the limit is 0.875 mm: 1 mm chatters
        let s = cut_stability(&d, 11500.0, 1e-3, 1.2).expect("inside");
        assert!((s.critical_depth - 0.875e-3).abs() < 1e-15);
        assert!((s.margin - 0.875).abs() < 1e-12 && s.chatters());
        // grid speeds with a_lim >= 1.2 mm: 10, 11, 13, 14 krpm; nearest to 11.5 krpm: 11 krpm
        assert_eq!(s.nearest_stable_rpm, Some(11000.0));
        let s = cut_stability(&d, 13500.0, 1e-3, 1.2).expect("inside");
        assert!(!s.chatters() && s.nearest_stable_rpm == Some(13500.0));
        // nothing qualifies for 5 mm
        assert_eq!(cut_stability(&d, 12000.0, 5e-3, 1.2).expect("inside").nearest_stable_rpm, None);
        // outside the grid: no result
        assert!(cut_stability(&d, 9000.0, 1e-3, 1.2).is_none());
        assert!(cut_stability(&d, 12000.0, 0.0, 1.2).is_none());
        let many = cut_stabilities(&d, &[(11500.0, 1e-3), (20000.0, 1e-3)], 1.2);
        assert_eq!(many[0], cut_stability(&d, 11500.0, 1e-3, 1.2));
        assert!(many[1].is_none());
    }
}
