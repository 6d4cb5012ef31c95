//! Periodic steady state in the frequency domain (issue 6, "steady-state frequency-domain path"):
//! a tooth-period force history -> its Fourier harmonics -> times the 3x3 tool receptance at
//! `k w_0` -> the tool deviation over the period. SI units: s, rad/s, N, m.
//!
//! The force of one tooth period `T` is given as `N` cell averages (as `milling_forces` and
//! `time_integration` use it): `F(t) = F_j` on `[j h, (j + 1) h)`, `h = T / N`. Its Fourier
//! coefficients are exact for that piecewise-constant signal,
//!
//! `c_k = (1/T) int_0^T F e^{-i k w_0 t} dt = (1/N) sum_j F_j e^{-i k theta j} (1 - e^{-i k theta}) / (i k theta)`,
//! `theta = 2 pi / N`, `c_0` = the mean,
//!
//! so the result is the steady state of exactly the signal the time integration applies (and the
//! two agree after the transients decay; see the tests). The periodic response is
//! `d(t) = H(0) c_0 + sum_{k=1..K} 2 Re(H(k w_0) c_k e^{i k w_0 t})` with `H(w) = D (K - w^2 M + i w C)^-1 D^T`
//! (Eq. 6 in the frequency domain): the mean is the static response to the mean force, the rest
//! is the ripple. The harmonics of the cell signal come in alias groups around multiples of `N`
//! whose size decays as `1/m`, the receptance above the modes as `1/k^2`: truncating after whole
//! groups (`K` a multiple of `N`) the error falls as `K^-3` (test); [`harmonics_for`] picks `K = 4N`.

use crate::deviation::PeriodStats;
use crate::frequency_response::{FrfError, ReceptanceWorkspace, receptance_at};
use crate::linearized_model::LinearizedModel;
use nalgebra::{Complex, Matrix3, Vector3};
use std::f64::consts::TAU;

type C64 = Complex<f64>;

/// Steady-state tool deviation over one period.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PeriodicResponse {
    /// Mean (the static response to the mean force) and signed peak per axis [m].
    pub stats: PeriodStats,
    /// Peak-to-peak ripple per axis [m].
    pub ripple: Vector3<f64>,
    /// Largest deviation magnitude over the period [m].
    pub peak_norm: f64,
}

/// Reusable buffers of [`periodic_response`].
#[derive(Debug, Clone, Default)]
pub struct HarmonicWorkspace {
    /// Force harmonics c_1..c_K.
    harmonics: Vec<Vector3<C64>>,
    /// Response harmonics H(k w0) c_k.
    response: Vec<Vector3<C64>>,
    /// Deviation samples over the period.
    pub samples: Vec<Vector3<f64>>,
}

/// The default number of harmonics for `n` cells per period: four whole alias groups, `4 n`
/// (about 1e-8 of the mean deviation for a 530 Hz tooth-passing force on a robot, see the tests).
pub fn harmonics_for(n: usize) -> usize {
    4 * n.max(1)
}

/// Fourier coefficients `c_1..c_K` of the piecewise-constant periodic signal with cell values
/// `samples` (see the module doc), into `out` (resized to `harmonics`).
pub fn force_harmonics(samples: &[Vector3<f64>], harmonics: usize, out: &mut Vec<Vector3<C64>>) {
    let n = samples.len();
    out.clear();
    if n == 0 {
        out.resize(harmonics, Vector3::zeros());
        return;
    }
    let theta = TAU / n as f64;
    for k in 1..=harmonics {
        let a = k as f64 * theta;
        // (1 - e^{-i a}) / (i a) / N
        let hold = (C64::new(1.0, 0.0) - C64::from_polar(1.0, -a)) / C64::new(0.0, a * n as f64);
        let step = C64::from_polar(1.0, -a);
        let mut rot = C64::new(1.0, 0.0);
        let mut acc = Vector3::<C64>::zeros();
        for f in samples {
            for i in 0..3 {
                acc[i] += rot * f[i];
            }
            rot *= step;
        }
        out.push(acc * hold);
    }
}

/// Periodic steady-state tool deviation under the tooth-period force `forces` (N cell averages
/// over `period` [s]), with `harmonics` harmonics, `static_compliance = H(0)` [m/N] and
/// `receptance(w)` = the 3x3 tool receptance at `w` [rad/s]. The deviation is evaluated at the
/// `N` step ends `t = (j + 1) h` (the time integration's output times), into `ws.samples`.
pub fn periodic_response(
    forces: &[Vector3<f64>],
    period: f64,
    harmonics: usize,
    static_compliance: &Matrix3<f64>,
    mut receptance: impl FnMut(f64) -> Matrix3<C64>,
    ws: &mut HarmonicWorkspace,
) -> PeriodicResponse {
    let n = forces.len();
    let mean_f = if n == 0 { Vector3::zeros() } else { forces.iter().sum::<Vector3<f64>>() / n as f64 };
    let mean = static_compliance * mean_f;
    let mut harm = std::mem::take(&mut ws.harmonics);
    force_harmonics(forces, harmonics, &mut harm);
    ws.response.clear();
    let w0 = TAU / period;
    for (k, c) in harm.iter().enumerate() {
        let h = receptance((k + 1) as f64 * w0);
        ws.response.push(h * c);
    }
    ws.harmonics = harm;
    ws.samples.clear();
    let theta = TAU / n.max(1) as f64;
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    let mut peak = Vector3::<f64>::zeros();
    let mut peak_norm: f64 = 0.0;
    for j in 0..n {
        let a = (j + 1) as f64 * theta;
        let step = C64::from_polar(1.0, a);
        let mut rot = step;
        let mut d = mean;
        for r in &ws.response {
            for i in 0..3 {
                d[i] += 2.0 * (r[i] * rot).re;
            }
            rot *= step;
        }
        for i in 0..3 {
            lo[i] = lo[i].min(d[i]);
            hi[i] = hi[i].max(d[i]);
            if d[i].abs() > peak[i].abs() {
                peak[i] = d[i];
            }
        }
        peak_norm = peak_norm.max(d.norm());
        ws.samples.push(d);
    }
    let ripple = if n == 0 { Vector3::zeros() } else { hi - lo };
    PeriodicResponse { stats: PeriodStats { mean, peak }, ripple, peak_norm }
}

/// Periodic steady state of `model` under the tooth-period force `forces` (see
/// [`periodic_response`]), with the receptance of `frequency_response` ([`receptance_at`]).
pub fn model_periodic_response(
    model: &LinearizedModel,
    forces: &[Vector3<f64>],
    period: f64,
    harmonics: usize,
    receptance: &mut ReceptanceWorkspace,
    ws: &mut HarmonicWorkspace,
) -> Result<PeriodicResponse, FrfError> {
    let g = receptance_at(model, 0.0, receptance)?.map(|c| c.re);
    let mut err = None;
    let res = periodic_response(
        forces,
        period,
        harmonics,
        &g,
        |w| match receptance_at(model, w, receptance) {
            Ok(h) => h,
            Err(e) => {
                err.get_or_insert(e);
                Matrix3::zeros()
            }
        },
        ws,
    );
    match err {
        Some(e) => Err(e),
        None => Ok(res),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;
    use crate::time_integration::tests::chain4;
    use crate::time_integration::{Scheme, simulate, static_response};
    use nalgebra::DVector;
    use std::f64::consts::PI;

    /// Half-sine pulse over a third of the period, as cell averages.
    fn pulse(n: usize, amp: Vector3<f64>) -> Vec<Vector3<f64>> {
        let w = PI / (n as f64 / 3.0);
        (0..n)
            .map(|j| {
                let (a, b) = ((j as f64).min(n as f64 / 3.0), ((j + 1) as f64).min(n as f64 / 3.0));
                amp * (((w * a).cos() - (w * b).cos()) / w)
            })
            .collect()
    }

    #[test]
    fn harmonics_of_a_pure_cosine_cell_signal() {
        // Cell averages of cos(w0 t): c_1 = 1/2 times the hold factor product, exactly; c_2.. = 0
        // except the aliases at k = N +- 1.
        let n = 16;
        let theta = TAU / n as f64;
        let s: Vec<Vector3<f64>> =
            (0..n).map(|j| Vector3::new((((j + 1) as f64 * theta).sin() - (j as f64 * theta).sin()) / theta, 0.0, 0.0)).collect();
        let mut c = vec![];
        force_harmonics(&s, n + 1, &mut c);
        // Fundamental of the hold of cell averages: (1/2) sinc^2(theta/2) (real: centred cells).
        let sinc = (theta / 2.0).sin() / (theta / 2.0);
        assert!((c[0].x - C64::new(0.5 * sinc * sinc, 0.0)).norm() < 1e-14, "{:?}", c[0].x);
        for k in 2..n - 1 {
            assert!(c[k - 1].x.norm() < 1e-14, "k {k}: {:?}", c[k - 1].x);
        }
        assert!(c[n - 2].x.norm() > 1e-4, "alias at N - 1");
    }

    /// The oracle: the exact-transition time simulation run until every transient has decayed.
    fn time_steady_state(model: &LinearizedModel, forces: &[Vector3<f64>], period: f64, periods: usize) -> Vec<Vector3<f64>> {
        let n = forces.len();
        let all: Vec<Vector3<f64>> = (0..n * periods).map(|i| forces[i % n]).collect();
        let mean = forces.iter().sum::<Vector3<f64>>() / n as f64;
        let u0 = static_response(model, &mean).unwrap();
        let mut out = vec![];
        simulate(model, period / n as f64, Scheme::ExactTransition, &all, Some((&u0, &DVector::zeros(model.n_dof()))), &mut out)
            .unwrap();
        out[out.len() - n..].to_vec()
    }

    #[test]
    fn agrees_with_the_time_simulation_after_transients_decay() {
        // Tooth passing 530 Hz (above the modes, the `docs/model.md` section 4 regime) and
        // 60 Hz (inside the modal range, large ripple): 40 cells per period.
        let mut model = chain4();
        model.damping *= 10.0;
        let amp = Vector3::new(500.0, -200.0, 100.0);
        for (freq, periods) in [(530.0, 1600), (60.0, 200)] {
            let period = 1.0 / freq;
            let forces = pulse(40, amp);
            let reference = time_steady_state(&model, &forces, period, periods);
            let mut ws = HarmonicWorkspace::default();
            let mut r = ReceptanceWorkspace::new(4);
            let res = model_periodic_response(&model, &forces, period, harmonics_for(40), &mut r, &mut ws).unwrap();
            let ripple = res.ripple.norm();
            let err = ws.samples.iter().zip(&reference).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            // Mean: the static response (to 1e-9); samples with K = 4N = 160 harmonics: within 1e-6 of
            // the ripple and of the mean (measured 3.5e-7 / 4e-7 of the ripple).
            let mean_t = reference.iter().sum::<Vector3<f64>>() / 40.0;
            assert!((res.stats.mean - mean_t).norm() < 1e-9 * mean_t.norm(), "{freq} Hz mean");
            assert!(
                err < 1e-6 * ripple && err < 1e-6 * res.stats.mean.norm(),
                "{freq} Hz: max error {err:e} vs ripple {ripple:e}"
            );
        }
    }

    #[test]
    fn truncation_error_falls_as_k_to_the_minus_three_over_whole_alias_groups() {
        let mut model = chain4();
        model.damping *= 10.0;
        let period = 1.0 / 530.0;
        let forces = pulse(40, Vector3::new(500.0, -200.0, 100.0));
        let reference = time_steady_state(&model, &forces, period, 1600);
        let mut r = ReceptanceWorkspace::new(4);
        let mut err = |k: usize| {
            let mut ws = HarmonicWorkspace::default();
            model_periodic_response(&model, &forces, period, k, &mut r, &mut ws).unwrap();
            ws.samples.iter().zip(&reference).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max)
        };
        // Whole alias groups (K a multiple of N = 40): third order (measured ratios ~8).
        let (e1, e2, e3) = (err(80), err(160), err(320));
        assert!(e1 / e2 > 6.0 && e2 / e3 > 6.0, "{e1:e} -> {e2:e} -> {e3:e}");
        // Cut inside a group: at least first order.
        let (a, b) = (err(100), err(200));
        assert!(a / b > 1.8 && b < e1, "{a:e} -> {b:e}");
    }

    #[test]
    fn gp225_under_a_500_n_half_sine_at_530_hz_follows_the_mean_force() {
        // `docs/model.md` section 4: a GP225-like model under a 500 N half-sine force train at
        // 530 Hz: the mean deflection is the static response to the mean force (2/pi of the
        // static response to the peak), the ripple is under 1 um peak to peak. Here: the `docs/data.md`
        // oracle pose, 0.3 m tool, rigid links with the GP225 inertia estimates, springs of
        // `docs/data.md`, force along base y (the soft direction) and x. Measured: along x, static under
        // the peak 743.8 um, mean 473.5 um, ripple 0.82 um p-p (the document: 768 / 489 / < 1 um);
        // along y 3197 / 2036 um, ripple 0.73 um.
        use crate::multibody_assembly::{DriveModel, RigidLinkAssembly};
        use crate::rigid_body_dynamics::RobotInertia;
        use crate::robot::{Frame, Joints, Robot};
        let robot = Robot::gp225();
        let q = Joints::from_fn(|i, _| [0.0f64, 30.0, 0.0, 0.0, -60.0, 0.0][i].to_radians());
        let tcp = Frame::from(&crate::cell::tcp_along_flange_z(0.3));
        let a = RigidLinkAssembly::new(&robot, &RobotInertia::gp225(&robot), &tcp, DriveModel::BrakesLocked).unwrap();
        let model = a.model_at(&q);
        let n = 64;
        // Cell averages of 500 |sin(pi t / T)| over one period T = 1/530 s.
        let w = PI / n as f64;
        let cells: Vec<f64> = (0..n).map(|j| 500.0 * ((w * j as f64).cos() - (w * (j + 1) as f64).cos()) / w).collect();
        let mut r = ReceptanceWorkspace::new(6);
        let g = receptance_at(&model, 0.0, &mut r).unwrap().map(|c| c.re);
        for dir in [Vector3::y(), Vector3::x()] {
            let forces: Vec<Vector3<f64>> = cells.iter().map(|&f| dir * f).collect();
            let mut ws = HarmonicWorkspace::default();
            let res = model_periodic_response(&model, &forces, 1.0 / 530.0, harmonics_for(n), &mut r, &mut ws).unwrap();
            let static_peak = (g * dir * 500.0).norm();
            let mean = res.stats.mean.norm();
            assert!((mean / static_peak - 2.0 / PI).abs() < 1e-12, "{dir:?}: mean {mean:e} vs static peak {static_peak:e}");
            let ripple = res.ripple.amax();
            assert!(ripple < 1e-6 && ripple > 1e-9, "{dir:?}: ripple {ripple:e} m");
        }
    }
}
