//! Discretized stability of the milling delay equation: first-order full discretization (Ding
//! et al. 2010, *Int. J. Mach. Tools Manuf.* 50, Eqs. 5-14) with the periodic directional
//! coefficients *averaged* over each interval as in the semi-discretization (Insperger & Stepan
//! 2002, *Int. J. Numer. Meth. Eng.* 55, Eq. 7; 2004, 61, Eq. 12). The issue allows either
//! discretization; this one keeps the free-vibration step `e^{A dt}` independent of the depth,
//! which is what makes the lobe diagram fast (below).
//!
//! Model (modal coordinates `q`, one per mode, `r = Phi q` the tool-point displacement):
//!
//! ```text
//! q_r'' + 2 zeta_r w_r q_r' + w_r^2 q_r = a K_t phi_r^T B(t) (r_xy(t) - r_xy(t - T))
//! ```
//!
//! with `B(t)` the 3 x 2 directional matrix of the teeth in the cut (`MillingCut`; its third row,
//! the tool-axis force `K_a`, drives modes whose shapes have a z component: the tool-axis
//! direction enters where modes couple it with x, y; z vibration itself does not change the chip).
//! The tooth period `T` is split into `m` intervals `[t_i, t_i + dt]`. On each, `B` is replaced by
//! its exact average `B_i` ([`MillingCut::interval_average`]), the free vibration is integrated
//! exactly (`Phi0 = e^{A dt}`, the same for every interval) and the cutting term, linear in
//! `r(t)` and `r(t - T)`, is interpolated linearly between the nodes (Ding's first order):
//!
//! ```text
//! x_{i+1} = Phi0 x_i + (Psi0 - Psi1) W_i (r_i - r_{i-m}) + Psi1 W_i (r_{i+1} - r_{i+1-m}),
//! Psi0 = int_0^dt e^{A (dt - s)} E ds,   Psi1 = int_0^dt e^{A (dt - s)} E s/dt ds,   W_i = a K_t Phi^T B_i
//! ```
//!
//! **Structure used.** The implicit `r_{i+1} = S x_{i+1}` is solved with the push-through
//! identity `(I - E1 S)^{-1} = I + E1 (I_2 - S E1)^{-1} S` (a 2 x 2 inverse). The modes are
//! uncoupled in `Phi0`, `Psi0`, `Psi1` (2 x 2 blocks per mode), so a step costs O(modes) per
//! column; a run of intervals where no tooth cuts is one step with the block powers `Phi0^k`
//! (computed once per speed). The delayed state enters only through the 2-vectors `r_xy` at the
//! nodes that bound cutting intervals, so only those history slots are kept: the monodromy has
//! size `2 modes + 2 (used slots)`, small at low immersion (2-DOF, `a_e/D = 0.05`, m = 40: 20).
//! Nothing is allocated per interval (a [`DiscretizationWorkspace`]). Stability: spectral radius of
//! the monodromy `< 1` (Floquet).
//!
//! **Critical depth rule** (stability need not be monotone in depth: unstable islands): scan the
//! depth upward from `scan_step` in steps of `scan_step` up to `max_depth`; at the first unstable
//! depth, bisect between it and the last stable one to `tolerance`. The result is the first
//! crossing: every scanned depth below it is stable. Islands thinner than `scan_step` can be
//! missed. No crossing up to `max_depth`: `f64::INFINITY`.

use super::{ChatterError, LobeDiagram, MillingCut, ToolPointModes, check_speeds};
use nalgebra::{DMatrix, Matrix2, Matrix4, RowVector2, Vector2};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::TAU;

/// Method name in a [`LobeDiagram`] made here.
pub const METHOD: &str = "full-discretization";

/// How the periodic coefficients are taken on each interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CoefficientSampling {
    /// Exact average over the interval (the default; converges fast at low immersion).
    Averaged,
    /// Point value at the interval middle (classical sampling; for comparison).
    PointSampled,
}

/// Settings of the discretization and of the depth search.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DiscretizationSettings {
    /// Intervals per tooth period m (default 40).
    pub intervals: usize,
    /// Coefficients averaged (default) or point-sampled.
    pub sampling: CoefficientSampling,
    /// Coarse depth-scan step [m] (default 0.2 mm).
    pub scan_step: f64,
    /// Largest depth searched [m] (default 10 mm).
    pub max_depth: f64,
    /// Bisection tolerance on the depth [m] (default 0.01 mm).
    pub tolerance: f64,
}

impl Default for DiscretizationSettings {
    fn default() -> Self {
        DiscretizationSettings {
            intervals: 40,
            sampling: CoefficientSampling::Averaged,
            scan_step: 0.2e-3,
            max_depth: 10e-3,
            tolerance: 0.01e-3,
        }
    }
}

impl DiscretizationSettings {
    /// Check: m >= 2, 0 < scan_step <= max_depth, tolerance > 0.
    pub fn validate(&self) -> Result<(), ChatterError> {
        let ok = self.intervals >= 2
            && self.scan_step.is_finite()
            && self.scan_step > 0.0
            && self.max_depth.is_finite()
            && self.max_depth >= self.scan_step
            && self.tolerance.is_finite()
            && self.tolerance > 0.0;
        if ok {
            Ok(())
        } else {
            Err(ChatterError::Settings(format!(
                "need intervals >= 2 and 0 < scan_step <= max_depth, tolerance > 0 (m), got {self:?}"
            )))
        }
    }
}

/// Per-mode data of one speed: free vibration and forcing integrals over `dt`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ModeStep {
    pub(crate) phi0: Matrix2<f64>,
    pub(crate) psi0: Vector2<f64>,
    pub(crate) psi1: Vector2<f64>,
}

/// Exact step of one modal oscillator `q'' + 2 zeta w q' + w^2 q = u(s)` over `dt` with
/// `u(s) = u0 + u1 s / dt`: `x(dt) = phi0 x(0) + psi0 u0 + psi1 u1`, from the exponential of the
/// augmented matrix `[[A, E, 0], [0, 0, 1/dt], [0, 0, 0]] dt` (Van Loan 1978, *IEEE Trans. Autom.
/// Control* 23, section 2). `w` [rad/s], `dt` [s].
pub(crate) fn mode_step(w: f64, zeta: f64, dt: f64) -> ModeStep {
    #[rustfmt::skip]
    let aug = Matrix4::new(
        0.0, 1.0, 0.0, 0.0,
        -w * w, -2.0 * zeta * w, 1.0, 0.0,
        0.0, 0.0, 0.0, 1.0 / dt,
        0.0, 0.0, 0.0, 0.0,
    ) * dt;
    let e = aug.exp();
    ModeStep {
        phi0: Matrix2::new(e[(0, 0)], e[(0, 1)], e[(1, 0)], e[(1, 1)]),
        psi0: Vector2::new(e[(0, 2)], e[(1, 2)]),
        psi1: Vector2::new(e[(0, 3)], e[(1, 3)]),
    }
}

/// A piece of the tooth period: a run of intervals without cutting, or one cutting interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Segment {
    /// Intervals `from..to` (nodes `from` to `to`) where no tooth cuts; `run` indexes the powers.
    Free { to: usize, run: usize, len: usize },
    /// Cutting interval `i` (nodes `i` to `i + 1`).
    Cut(usize),
}

/// Everything reused between depth evaluations of one cut (allocated once).
#[derive(Debug, Clone)]
pub struct DiscretizationWorkspace {
    /// Per interval and mode: `K_t phi_r^T B_i` (1 x 2).
    coupling: Vec<RowVector2<f64>>,
    segments: Vec<Segment>,
    /// Per free run and mode: `Phi0^len` at the current speed.
    free_powers: Vec<Matrix2<f64>>,
    /// Per mode: xy part of the shape.
    shapes_xy: Vec<Vector2<f64>>,
    steps: Vec<ModeStep>,
    /// History slots used (`j` in `1..=m`, for `r_{-j}`), and the slot index of each `j` (or usize::MAX).
    slots: Vec<usize>,
    slot_of: Vec<usize>,
    /// Coefficients of x (state, column-major `2 n x dim`) and of `r_i`, `i = 0..=m` (`2 x dim` each).
    x: Vec<f64>,
    r: Vec<f64>,
    monodromy: DMatrix<f64>,
    /// Per mode: (w_r [rad/s], zeta_r).
    omegas: Vec<(f64, f64)>,
    n_modes: usize,
    teeth: usize,
    m: usize,
    rpm: f64,
}

impl DiscretizationWorkspace {
    /// Prepare for `modes` and `cut` with `settings` (the interval coefficients do not depend on
    /// the speed: they are computed here once).
    pub fn new(modes: &ToolPointModes, cut: &MillingCut, settings: &DiscretizationSettings) -> Result<Self, ChatterError> {
        modes.validate()?;
        cut.validate()?;
        settings.validate()?;
        let m = settings.intervals;
        let n = modes.modes.len();
        let d_theta = TAU / cut.teeth as f64 / m as f64;
        let mut coupling = Vec::with_capacity(m * n);
        let mut cutting = Vec::with_capacity(m);
        for i in 0..m {
            let b = match settings.sampling {
                CoefficientSampling::Averaged => cut.interval_average(i as f64 * d_theta, (i + 1) as f64 * d_theta),
                CoefficientSampling::PointSampled => cut.point_value((i as f64 + 0.5) * d_theta),
            };
            cutting.push(b.iter().any(|v| *v != 0.0));
            for mode in &modes.modes {
                coupling.push(cut.k_t * (mode.shape.transpose() * b));
            }
        }
        let mut used = vec![false; m + 1];
        for i in 0..m {
            if cutting[i] {
                used[m - i] = true;
                if m - i - 1 > 0 {
                    used[m - i - 1] = true;
                }
            }
        }
        let slots: Vec<usize> = (1..=m).filter(|&j| used[j]).collect();
        let mut slot_of = vec![usize::MAX; m + 1];
        for (s, &j) in slots.iter().enumerate() {
            slot_of[j] = s;
        }
        let mut segments = Vec::new();
        let mut runs = 0;
        let mut i = 0;
        while i < m {
            if cutting[i] {
                segments.push(Segment::Cut(i));
                i += 1;
            } else {
                let from = i;
                while i < m && !cutting[i] {
                    i += 1;
                }
                segments.push(Segment::Free { to: i, run: runs, len: i - from });
                runs += 1;
            }
        }
        let dim = 2 * n + 2 * slots.len();
        Ok(DiscretizationWorkspace {
            coupling,
            segments,
            free_powers: vec![Matrix2::identity(); runs * n],
            shapes_xy: modes.modes.iter().map(|p| Vector2::new(p.shape.x, p.shape.y)).collect(),
            steps: vec![ModeStep { phi0: Matrix2::identity(), psi0: Vector2::zeros(), psi1: Vector2::zeros() }; n],
            slots,
            slot_of,
            x: vec![0.0; 2 * n * dim],
            r: vec![0.0; 2 * (m + 1) * dim],
            monodromy: DMatrix::zeros(dim, dim),
            omegas: modes.modes.iter().map(|p| (p.omega(), p.damping_ratio)).collect(),
            n_modes: n,
            m,
            teeth: cut.teeth,
            rpm: f64::NAN,
        })
    }

    /// Size of the monodromy matrix.
    pub fn dimension(&self) -> usize {
        2 * self.n_modes + 2 * self.slots.len()
    }

    /// Free-vibration and forcing integrals of every mode for the interval `dt = T / m` at `rpm`,
    /// and the powers `Phi0^len` of the free runs.
    fn set_speed(&mut self, rpm: f64) {
        if self.rpm == rpm {
            return;
        }
        let dt = 60.0 / (self.teeth as f64 * rpm) / self.m as f64;
        for (step, &(w, z)) in self.steps.iter_mut().zip(&self.omegas) {
            *step = mode_step(w, z, dt);
        }
        let n = self.n_modes;
        for seg in &self.segments {
            if let Segment::Free { run, len, .. } = *seg {
                for k in 0..n {
                    self.free_powers[run * n + k] = self.steps[k].phi0.pow(len as u32);
                }
            }
        }
        self.rpm = rpm;
    }

    /// `r_node = S x` for every column (node `i`).
    fn store_node(&mut self, i: usize) {
        let dim = self.dimension();
        let s2 = 2 * self.n_modes;
        for c in 0..dim {
            let mut acc = Vector2::zeros();
            for (k, sh) in self.shapes_xy.iter().enumerate() {
                acc += sh * self.x[c * s2 + 2 * k];
            }
            self.r[(i * dim + c) * 2] = acc.x;
            self.r[(i * dim + c) * 2 + 1] = acc.y;
        }
    }

    /// Build the monodromy matrix at `rpm` and axial depth `depth` [m] (module doc).
    fn build_monodromy(&mut self, rpm: f64, depth: f64) -> bool {
        self.set_speed(rpm);
        let n = self.n_modes;
        let m = self.m;
        let dim = self.dimension();
        let s2 = 2 * n;
        self.x.iter_mut().for_each(|v| *v = 0.0);
        // z_0 = (x_0, r_{-j} for the used slots): x_0 is the identity on its columns
        for c in 0..s2 {
            self.x[c * s2 + c] = 1.0;
        }
        self.store_node(0);
        for si in 0..self.segments.len() {
            let i = match self.segments[si] {
                Segment::Free { to, run, .. } => {
                    for c in 0..dim {
                        for k in 0..n {
                            let o = c * s2 + 2 * k;
                            let v = self.free_powers[run * n + k] * Vector2::new(self.x[o], self.x[o + 1]);
                            self.x[o] = v.x;
                            self.x[o + 1] = v.y;
                        }
                    }
                    self.store_node(to);
                    continue;
                }
                Segment::Cut(i) => i,
            };
            let w = &self.coupling[i * n..(i + 1) * n];
            // S E1 = sum_r s_r psi1_r[0] a w_r (2 x 2) and K = (I - S E1)^{-1}
            let mut se1 = Matrix2::zeros();
            for k in 0..n {
                se1 += self.shapes_xy[k] * (self.steps[k].psi1.x * depth) * w[k];
            }
            let Some(kinv) = (Matrix2::identity() - se1).try_inverse() else {
                return false;
            };
            // delayed nodes: r_{i-m} (slot m - i) and r_{i+1-m} (slot m - i - 1, or node 0)
            let (j0, j1) = (m - i, m - i - 1);
            for c in 0..dim {
                let hist = |j: usize| -> Vector2<f64> {
                    if j == 0 {
                        return Vector2::new(self.r[c * 2], self.r[c * 2 + 1]);
                    }
                    let s = self.slot_of[j];
                    let mut v = Vector2::zeros();
                    if s != usize::MAX && c == s2 + 2 * s {
                        v.x = 1.0;
                    }
                    if s != usize::MAX && c == s2 + 2 * s + 1 {
                        v.y = 1.0;
                    }
                    v
                };
                let ri = Vector2::new(self.r[(i * dim + c) * 2], self.r[(i * dim + c) * 2 + 1]);
                let d0 = ri - hist(j0);
                let d1 = hist(j1);
                let mut ry = Vector2::zeros();
                for k in 0..n {
                    let st = &self.steps[k];
                    let o = c * s2 + 2 * k;
                    let wk = w[k] * depth;
                    let y = st.phi0 * Vector2::new(self.x[o], self.x[o + 1]) + (st.psi0 - st.psi1) * wk.dot(&d0.transpose())
                        - st.psi1 * wk.dot(&d1.transpose());
                    self.x[o] = y.x;
                    self.x[o + 1] = y.y;
                    ry += self.shapes_xy[k] * y.x;
                }
                let kry = kinv * ry;
                for k in 0..n {
                    let o = c * s2 + 2 * k;
                    let g = (w[k] * depth).dot(&kry.transpose());
                    self.x[o] += self.steps[k].psi1.x * g;
                    self.x[o + 1] += self.steps[k].psi1.y * g;
                }
            }
            self.store_node(i + 1);
        }
        // U: rows x_m, then r_{m-j} for the used slots j
        for c in 0..dim {
            for row in 0..s2 {
                self.monodromy[(row, c)] = self.x[c * s2 + row];
            }
            for (s, &j) in self.slots.iter().enumerate() {
                let node = m - j;
                self.monodromy[(s2 + 2 * s, c)] = self.r[(node * dim + c) * 2];
                self.monodromy[(s2 + 2 * s + 1, c)] = self.r[(node * dim + c) * 2 + 1];
            }
        }
        self.monodromy.iter().all(|v| v.is_finite())
    }

    /// The critical Floquet multiplier at `rpm` and depth [m]: the monodromy eigenvalue of
    /// largest modulus (`None` if the step cannot be formed).
    pub fn critical_multiplier(&mut self, rpm: f64, depth: f64) -> Option<nalgebra::Complex<f64>> {
        if !self.build_monodromy(rpm, depth) {
            return None;
        }
        self.monodromy.complex_eigenvalues().iter().copied().max_by(|a, b| a.norm().total_cmp(&b.norm()))
    }

    /// Spectral radius of the monodromy at `rpm` and depth [m]: `< 1` is stable
    /// (`f64::INFINITY` if the step cannot be formed: reported as unstable, never as stable).
    pub fn spectral_radius(&mut self, rpm: f64, depth: f64) -> f64 {
        self.critical_multiplier(rpm, depth).map_or(f64::INFINITY, |z| z.norm())
    }

    /// Critical depth [m] at `rpm` by the scan + bisection rule of the module doc
    /// (`f64::INFINITY` if stable up to `max_depth`).
    pub fn critical_depth(&mut self, rpm: f64, settings: &DiscretizationSettings) -> f64 {
        let mut stable = 0.0;
        let mut a = settings.scan_step;
        loop {
            if self.spectral_radius(rpm, a) >= 1.0 {
                break;
            }
            stable = a;
            if a >= settings.max_depth {
                return f64::INFINITY;
            }
            a = (a + settings.scan_step).min(settings.max_depth);
        }
        let mut unstable = a;
        while unstable - stable > settings.tolerance {
            let mid = 0.5 * (stable + unstable);
            if self.spectral_radius(rpm, mid) >= 1.0 {
                unstable = mid;
            } else {
                stable = mid;
            }
        }
        0.5 * (stable + unstable)
    }
}

/// Spectral radius of the monodromy for one cut at `rpm` and depth [m] (one-off; reuse a
/// [`DiscretizationWorkspace`] for many).
pub fn spectral_radius(
    modes: &ToolPointModes,
    cut: &MillingCut,
    rpm: f64,
    depth: f64,
    settings: &DiscretizationSettings,
) -> Result<f64, ChatterError> {
    let mut ws = DiscretizationWorkspace::new(modes, cut, settings)?;
    Ok(ws.spectral_radius(rpm, depth))
}

fn diagram(speeds_rpm: &[f64], critical_depth: Vec<f64>) -> LobeDiagram {
    LobeDiagram {
        speeds_rpm: speeds_rpm.to_vec(),
        chatter_frequency_hz: vec![f64::NAN; speeds_rpm.len()],
        critical_depth,
        lobes: Vec::new(),
        method: METHOD.into(),
    }
}

/// Lobe diagram by discretization on `speeds_rpm`: the critical depth (first crossing) at every
/// speed, speeds in parallel (rayon, one workspace per thread).
pub fn lobes(
    modes: &ToolPointModes,
    cut: &MillingCut,
    speeds_rpm: &[f64],
    settings: &DiscretizationSettings,
) -> Result<LobeDiagram, ChatterError> {
    check_speeds(speeds_rpm)?;
    let proto = DiscretizationWorkspace::new(modes, cut, settings)?;
    let critical_depth: Vec<f64> = speeds_rpm.par_iter().map_with(proto, |ws, &rpm| ws.critical_depth(rpm, settings)).collect();
    Ok(diagram(speeds_rpm, critical_depth))
}

/// The same, sequentially on the calling thread (for single-core measurements).
pub fn lobes_sequential(
    modes: &ToolPointModes,
    cut: &MillingCut,
    speeds_rpm: &[f64],
    settings: &DiscretizationSettings,
) -> Result<LobeDiagram, ChatterError> {
    check_speeds(speeds_rpm)?;
    let mut ws = DiscretizationWorkspace::new(modes, cut, settings)?;
    let critical_depth = speeds_rpm.iter().map(|&rpm| ws.critical_depth(rpm, settings)).collect();
    Ok(diagram(speeds_rpm, critical_depth))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::chatter::speed_grid;
    use crate::chatter::zero_order_lobes::tests::{benchmark_cut, benchmark_modes};
    use crate::chatter::zero_order_lobes::{self, ZeroOrderSettings};
    use crate::milling_forces::MillingMode;

    /// Dense reference: the same scheme without the slot reduction and free-run collapse, a
    /// plain `(2 n + 2 m) x (2 n + 2 m)` product of step matrices built with dense algebra.
    fn dense_spectral_radius(modes: &ToolPointModes, cut: &MillingCut, rpm: f64, depth: f64, m: usize) -> f64 {
        let n = modes.modes.len();
        let dim = 2 * n + 2 * m; // x, r_{-1} .. r_{-m}  (r_{-j} at rows 2n + 2(j-1))
        let dt = cut.tooth_period(rpm) / m as f64;
        let d_theta = TAU / cut.teeth as f64 / m as f64;
        let mut s = DMatrix::zeros(2, 2 * n);
        let mut phi0 = DMatrix::zeros(2 * n, 2 * n);
        let mut psi0 = DMatrix::zeros(2 * n, n);
        let mut psi1 = DMatrix::zeros(2 * n, n);
        for (k, md) in modes.modes.iter().enumerate() {
            s[(0, 2 * k)] = md.shape.x;
            s[(1, 2 * k)] = md.shape.y;
            let st = mode_step(md.omega(), md.damping_ratio, dt);
            for a in 0..2 {
                for b in 0..2 {
                    phi0[(2 * k + a, 2 * k + b)] = st.phi0[(a, b)];
                }
                psi0[(2 * k + a, k)] = st.psi0[a];
                psi1[(2 * k + a, k)] = st.psi1[a];
            }
        }
        let mut u = DMatrix::<f64>::identity(dim, dim);
        for i in 0..m {
            let b = cut.interval_average(i as f64 * d_theta, (i + 1) as f64 * d_theta);
            let mut w = DMatrix::zeros(n, 2);
            for (k, md) in modes.modes.iter().enumerate() {
                let row = depth * cut.k_t * (md.shape.transpose() * b);
                w[(k, 0)] = row[0];
                w[(k, 1)] = row[1];
            }
            // x_{i+1} = Phi0 x + (Psi0-Psi1) W (S x - r_{i-m}) + Psi1 W (S x_{i+1} - r_{i+1-m})
            let ws = &psi1 * &w * &s;
            let lhs = DMatrix::<f64>::identity(2 * n, 2 * n) - &ws;
            let inv = lhs.try_inverse().expect("invertible");
            let mut step = DMatrix::zeros(dim, dim);
            let d0 = (&psi0 - &psi1) * &w;
            let d1 = &psi1 * &w;
            // state part
            let a_x = &inv * (&phi0 + &d0 * &s);
            step.view_mut((0, 0), (2 * n, 2 * n)).copy_from(&a_x);
            // r_{i-m} = r_{-m} (oldest, row 2n + 2(m-1)); r_{i+1-m} = r_{-(m-1)} (row 2n + 2(m-2)) or S x_i if m-1 = 0
            let oldest = 2 * n + 2 * (m - 1);
            let a_old = -(&inv * &d0);
            step.view_mut((0, oldest), (2 * n, 2)).copy_from(&a_old);
            let a_next = -(&inv * &d1);
            if m >= 2 {
                let next = 2 * n + 2 * (m - 2);
                let mut blk = step.view((0, next), (2 * n, 2)).into_owned();
                blk += &a_next;
                step.view_mut((0, next), (2 * n, 2)).copy_from(&blk);
            }
            // shift history: new r_{-1} = S x_i, new r_{-j} = old r_{-(j-1)}
            step.view_mut((2 * n, 0), (2, 2 * n)).copy_from(&s);
            for j in 2..=m {
                let (to, from) = (2 * n + 2 * (j - 1), 2 * n + 2 * (j - 2));
                step[(to, from)] = 1.0;
                step[(to + 1, from + 1)] = 1.0;
            }
            u = step * u;
        }
        u.complex_eigenvalues().iter().map(|z| z.norm()).fold(0.0, f64::max)
    }

    #[test]
    fn reduced_monodromy_has_the_spectral_radius_of_the_dense_scheme() {
        let modes = benchmark_modes(true);
        for (ae, mode) in [(0.05, MillingMode::Down), (0.5, MillingMode::Up), (1.0, MillingMode::Up)] {
            let cut = benchmark_cut(ae, mode);
            let settings = DiscretizationSettings { intervals: 20, ..Default::default() };
            let mut ws = DiscretizationWorkspace::new(&modes, &cut, &settings).expect("ws");
            for (rpm, depth) in [(8000.0, 0.4e-3), (15000.0, 1.5e-3), (21000.0, 3e-3)] {
                let fast = ws.spectral_radius(rpm, depth);
                let dense = dense_spectral_radius(&modes, &cut, rpm, depth, 20);
                assert!((fast - dense).abs() < 1e-9 * dense.max(1.0), "{ae} {rpm} {depth}: {fast} vs {dense}");
            }
        }
    }

    #[test]
    fn agrees_with_zero_order_at_full_immersion() {
        // Slotting, 2-DOF symmetric: the ZOA is close to the discretization (Altintas-Budak
        // 1995; Insperger et al. 2003, part 1), 5-25 krpm. (1-DOF slotting with 2 teeth is not
        // compared: its directional coefficient has strong harmonics and the two differ.)
        for both in [true] {
            let modes = benchmark_modes(both);
            let cut = benchmark_cut(1.0, MillingMode::Up);
            let grid = speed_grid(5000.0, 25000.0, 21);
            let zoa = zero_order_lobes::lobes(
                &modes,
                &cut,
                &grid,
                &ZeroOrderSettings { frequency_points: 20_000, ..Default::default() },
            )
            .expect("zoa");
            let settings = DiscretizationSettings { scan_step: 0.1e-3, tolerance: 1e-6, ..Default::default() };
            let fd = lobes(&modes, &cut, &grid, &settings).expect("fd");
            let mut worst: f64 = 0.0;
            for i in 0..grid.len() {
                let (a, b) = (zoa.critical_depth[i], fd.critical_depth[i]);
                assert!(a.is_finite() && b.is_finite(), "{}", grid[i]);
                eprintln!("{:.0} rpm: zero-order {:.4} mm, discretization {:.4} mm", grid[i], a * 1e3, b * 1e3);
                worst = worst.max((a - b).abs() / a);
            }
            // measured (21 speeds): within 5 % at the lobe minima, up to 15 % on the lobe flanks and
            // peaks where the neglected harmonics matter most
            let lowest = zoa.critical_depth.iter().copied().fold(f64::INFINITY, f64::min);
            for i in 0..grid.len() {
                let (a, b) = (zoa.critical_depth[i], fd.critical_depth[i]);
                if a < 2.0 * lowest {
                    assert!((a - b).abs() / a < 0.06, "{} rpm: {a} vs {b}", grid[i]);
                }
            }
            assert!(worst < 0.2, "both={both}: worst relative difference {worst:.3}");
        }
    }

    #[test]
    fn converges_in_the_number_of_intervals_and_averaging_beats_point_sampling() {
        // Low immersion, down milling, 1-DOF: reference m = 160, averaged coefficients.
        let modes = benchmark_modes(false);
        let cut = benchmark_cut(0.05, MillingMode::Down);
        let grid = [7000.0, 11000.0, 16000.0, 22000.0];
        let run = |m: usize, sampling| {
            let s = DiscretizationSettings { intervals: m, sampling, scan_step: 0.1e-3, tolerance: 1e-7, max_depth: 20e-3 };
            lobes(&modes, &cut, &grid, &s).expect("fd").critical_depth
        };
        let reference = run(160, CoefficientSampling::Averaged);
        let err = |d: &[f64]| d.iter().zip(&reference).map(|(a, b)| (a - b).abs() / b).fold(0.0, f64::max);
        let e20 = err(&run(20, CoefficientSampling::Averaged));
        let e40 = err(&run(40, CoefficientSampling::Averaged));
        let e80 = err(&run(80, CoefficientSampling::Averaged));
        let p40 = err(&run(40, CoefficientSampling::PointSampled));
        eprintln!("relative error vs m = 160: m=20 {e20:.2e}, m=40 {e40:.2e}, m=80 {e80:.2e}; point-sampled m=40 {p40:.2e}");
        // measured: m = 20 4.9 %, m = 40 2.5 %, m = 80 0.9 %; point-sampled m = 40 10.5 %
        assert!(e40 < 0.03, "m = 40 within 3 % of m = 160: {e40}");
        assert!(e80 < e40 && e40 < e20, "error decreases with m: {e20} {e40} {e80}");
        assert!(p40 > e40, "averaging converges faster than point sampling: {p40} vs {e40}");
    }

    #[test]
    fn low_immersion_has_flip_lobes() {
        // At 5 % immersion, down milling, the boundary near the speed where the tooth frequency
        // is 2 f_n / (2k+1) ... is a period doubling: the critical multiplier is real and near -1
        // (Insperger et al. 2003; Davies et al. 2002). Find a speed whose critical multiplier is
        // close to -1 on the boundary.
        let modes = benchmark_modes(false);
        let cut = benchmark_cut(0.05, MillingMode::Down);
        let settings = DiscretizationSettings { max_depth: 20e-3, tolerance: 1e-7, ..Default::default() };
        let mut ws = DiscretizationWorkspace::new(&modes, &cut, &settings).expect("ws");
        let mut flips = 0;
        for rpm in speed_grid(5000.0, 25000.0, 81) {
            let a = ws.critical_depth(rpm, &settings);
            if a.is_finite() {
                let z = ws.critical_multiplier(rpm, a + 2e-7).expect("multiplier");
                if z.re < -0.99 && z.im.abs() < 1e-6 {
                    flips += 1;
                }
            }
        }
        assert!(flips >= 3, "{flips} flip-type boundary points");
    }

    #[test]
    fn settings_are_checked() {
        let modes = benchmark_modes(false);
        let cut = benchmark_cut(1.0, MillingMode::Up);
        let bad = DiscretizationSettings { intervals: 1, ..Default::default() };
        assert!(DiscretizationWorkspace::new(&modes, &cut, &bad).is_err());
        assert!(lobes(&modes, &cut, &[10000.0, 9000.0], &DiscretizationSettings::default()).is_err());
    }
}
