//! Time integration of a [`LinearizedModel`] (Eq. 6, `M u'' + C u' + K u = D^T f(t)`, `d = D u`)
//! under a tool force history, by two unconditionally stable one-step schemes. SI units: s, N, m
//! (and whatever unit each generalized coordinate carries).
//!
//! **Force.** Both schemes take, for each step `[t_n, t_n + h]`, the *step average* of the tool
//! force `f_n = (1/h) int f dt` (`docs/model.md` section 2, numerical notes; issue 6: sampling the force at
//! step starts biases the mean). The milling force histories of `milling_forces` are exact cell
//! averages, so a history of `N` samples per tooth period drives `N` steps per period exactly.
//!
//! - [`Scheme::NewmarkAverageAcceleration`]: Newmark's method with `gamma = 1/2`, `beta = 1/4`
//!   (Newmark 1959; Chopra, *Dynamics of Structures*, section 5.4), written in increments with the
//!   effective stiffness `K_eff = K + (2/h) C + (4/h^2) M` factorized once (Cholesky) and reused:
//!   `K_eff du = 2 D^T f_n - 2 K u_n + (4/h) M v_n`, `u_{n+1} = u_n + du`,
//!   `v_{n+1} = 2 du / h - v_n`. With the step-average force this is the trapezoidal rule on the
//!   first-order system with the force integrated over the step; second-order accurate, no
//!   numerical damping, energy-conserving for `C = 0`.
//! - [`Scheme::ExactTransition`]: the exact discretization (zero-order hold) of the first-order
//!   system for a force constant over the step, `x_{n+1} = Phi x_n + Gamma f_n` with
//!   `[[Phi, Gamma], [0, I]] = exp([[A, B], [0, 0]] h)` (e.g. Franklin, Powell, Workman,
//!   *Digital Control of Dynamic Systems*, section 4.3.3). General (non-proportional) damping.
//!   The state is mass-normalized and time-scaled for a well-conditioned exponential:
//!   `M = L L^T`, `y = L^T u`, `s = [y; h y']`, so `A h` has entries of order `(w h)^2`.
//!   Exact for piecewise-constant force at any step; for a smooth force given by its step
//!   averages the error is second order in `h`. In a periodic steady state the mean of the step-end
//!   samples equals the static response to the mean force exactly.
//!
//! The hot loop ([`Integrator::step`]) allocates nothing: all buffers live in the integrator.

use crate::linearized_model::{LinearizedModel, ModelError};
use nalgebra::{Cholesky, DMatrix, DVector, Dyn, Vector3};
use std::fmt;

/// Which one-step scheme integrates the model.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Scheme {
    /// Newmark average acceleration (trapezoidal), factorized effective stiffness.
    NewmarkAverageAcceleration,
    /// Exact zero-order-hold state transition (matrix exponential). The default.
    #[default]
    ExactTransition,
}

impl Scheme {
    /// Name as used in files: `newmark` or `exact`.
    pub fn as_str(self) -> &'static str {
        match self {
            Scheme::NewmarkAverageAcceleration => "newmark",
            Scheme::ExactTransition => "exact",
        }
    }
    /// Parse `newmark` / `exact`.
    pub fn from_name(s: &str) -> Option<Scheme> {
        match s {
            "newmark" => Some(Scheme::NewmarkAverageAcceleration),
            "exact" => Some(Scheme::ExactTransition),
            _ => None,
        }
    }
}

/// Why an integrator could not be built.
#[derive(Debug, Clone, PartialEq)]
pub enum IntegrationError {
    /// The model is malformed.
    Model(ModelError),
    /// The time step is not a finite positive number [s].
    Step(f64),
    /// The mass matrix (or the effective stiffness) is not positive definite.
    NotPositiveDefinite(&'static str),
}

impl fmt::Display for IntegrationError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Model(e) => write!(f, "linearized model: {e}"),
            Self::Step(h) => write!(f, "time step must be a finite value > 0 s, got {h} s"),
            Self::NotPositiveDefinite(what) => write!(f, "{what} is not positive definite"),
        }
    }
}

impl std::error::Error for IntegrationError {}

impl From<ModelError> for IntegrationError {
    fn from(e: ModelError) -> Self {
        IntegrationError::Model(e)
    }
}

/// Newmark average acceleration state and factorization.
#[derive(Debug, Clone)]
struct Newmark {
    h: f64,
    k: DMatrix<f64>,
    m: DMatrix<f64>,
    d: DMatrix<f64>,
    k_eff: Cholesky<f64, Dyn>,
    u: DVector<f64>,
    v: DVector<f64>,
    rhs: DVector<f64>,
}

/// Exact transition in scaled coordinates `s = [L^T u; h L^T v]`.
#[derive(Debug, Clone)]
struct Transition {
    h: f64,
    n: usize,
    /// Lower Cholesky factor L of M.
    l: DMatrix<f64>,
    phi: DMatrix<f64>,
    /// Response to a unit step-constant generalized force in mass-normalized coordinates (2n x n).
    g: DMatrix<f64>,
    /// Mass-normalized input map `L^-1 D^T` (n x 3).
    bt: DMatrix<f64>,
    gamma: DMatrix<f64>,
    /// Output map on y: `D L^-T` (3 x n).
    out: DMatrix<f64>,
    s: DVector<f64>,
    next: DVector<f64>,
    /// Scratch for a mass-normalized generalized force (n).
    q: DVector<f64>,
}

#[derive(Debug, Clone)]
enum Kind {
    Newmark(Newmark),
    Transition(Transition),
}

/// A model discretized at a fixed step, holding its state (starts at rest, `u = v = 0`).
#[derive(Debug, Clone)]
pub struct Integrator {
    kind: Kind,
}

impl Integrator {
    /// Discretize `model` at step `h` [s] with `scheme`.
    pub fn new(model: &LinearizedModel, h: f64, scheme: Scheme) -> Result<Self, IntegrationError> {
        model.validate()?;
        if !(h.is_finite() && h > 0.0) {
            return Err(IntegrationError::Step(h));
        }
        let n = model.n_dof();
        let kind = match scheme {
            Scheme::NewmarkAverageAcceleration => {
                let k_eff = &model.stiffness + &model.damping * (2.0 / h) + &model.mass * (4.0 / (h * h));
                let k_eff = Cholesky::new(k_eff).ok_or(IntegrationError::NotPositiveDefinite("effective stiffness"))?;
                Kind::Newmark(Newmark {
                    h,
                    k: model.stiffness.clone(),
                    m: model.mass.clone(),
                    d: model.tool_map.clone(),
                    k_eff,
                    u: DVector::zeros(n),
                    v: DVector::zeros(n),
                    rhs: DVector::zeros(n),
                })
            }
            Scheme::ExactTransition => Kind::Transition(Transition::new(model, h)?),
        };
        Ok(Integrator { kind })
    }

    /// Number of generalized coordinates.
    pub fn n_dof(&self) -> usize {
        match &self.kind {
            Kind::Newmark(s) => s.u.len(),
            Kind::Transition(s) => s.n,
        }
    }

    /// Time step h [s].
    pub fn time_step(&self) -> f64 {
        match &self.kind {
            Kind::Newmark(s) => s.h,
            Kind::Transition(s) => s.h,
        }
    }

    /// Advance one step under the step-average tool force `f` [N, robot base]. Allocation-free.
    #[inline]
    pub fn step(&mut self, f: &Vector3<f64>) {
        match &mut self.kind {
            Kind::Newmark(s) => {
                // rhs = 2 D^T f - 2 K u + (4/h) M v; K_eff du = rhs.
                s.rhs.gemv_tr(2.0, &s.d, f, 0.0);
                s.rhs.gemv(-2.0, &s.k, &s.u, 1.0);
                s.rhs.gemv(4.0 / s.h, &s.m, &s.v, 1.0);
                s.k_eff.solve_mut(&mut s.rhs);
                // v <- 2 du/h - v; u <- u + du.
                s.v.axpy(2.0 / s.h, &s.rhs, -1.0);
                s.u += &s.rhs;
            }
            Kind::Transition(s) => {
                s.next.gemv(1.0, &s.phi, &s.s, 0.0);
                s.next.gemv(1.0, &s.gamma, f, 1.0);
                std::mem::swap(&mut s.s, &mut s.next);
            }
        }
    }

    /// Advance one step under the step-average tool force `f` [N] plus a step-average generalized
    /// force `g` (length n, in the units of the coordinates: N m for angles), e.g. inertial loads
    /// of a nominal motion. Allocation-free.
    pub fn step_generalized(&mut self, f: &Vector3<f64>, g: &DVector<f64>) {
        match &mut self.kind {
            Kind::Newmark(s) => {
                s.rhs.copy_from(g);
                s.rhs.gemv_tr(2.0, &s.d, f, 2.0);
                s.rhs.gemv(-2.0, &s.k, &s.u, 1.0);
                s.rhs.gemv(4.0 / s.h, &s.m, &s.v, 1.0);
                s.k_eff.solve_mut(&mut s.rhs);
                s.v.axpy(2.0 / s.h, &s.rhs, -1.0);
                s.u += &s.rhs;
            }
            Kind::Transition(s) => {
                s.q.copy_from(g);
                s.l.solve_lower_triangular_mut(&mut s.q);
                s.next.gemv(1.0, &s.phi, &s.s, 0.0);
                s.next.gemv(1.0, &s.gamma, f, 1.0);
                s.next.gemv(1.0, &s.g, &s.q, 1.0);
                std::mem::swap(&mut s.s, &mut s.next);
            }
        }
    }

    /// Tool deviation `d = D u` [m] in the current state.
    #[inline]
    pub fn tool_deviation(&self) -> Vector3<f64> {
        let mut d = Vector3::zeros();
        match &self.kind {
            Kind::Newmark(s) => d.gemv(1.0, &s.d, &s.u, 0.0),
            Kind::Transition(s) => d.gemv(1.0, &s.out, &s.s.rows(0, s.n), 0.0),
        }
        d
    }

    /// Write the physical state (`u`, `u'`) into `u`, `v` (length n).
    pub fn state(&self, u: &mut DVector<f64>, v: &mut DVector<f64>) {
        match &self.kind {
            Kind::Newmark(s) => {
                u.copy_from(&s.u);
                v.copy_from(&s.v);
            }
            Kind::Transition(s) => {
                // u = L^-T y, v = L^-T s2 / h.
                u.copy_from(&s.s.rows(0, s.n));
                v.copy_from(&s.s.rows(s.n, s.n));
                *v /= s.h;
                s.l.tr_solve_lower_triangular_mut(u);
                s.l.tr_solve_lower_triangular_mut(v);
            }
        }
    }

    /// Replace the tool map `D` (3 x n) of the discretized model, e.g. the Jacobian at a new pose
    /// while M, C, K are kept (allocation-free: `D` enters only the input and output maps).
    pub fn set_tool_map(&mut self, d: &DMatrix<f64>) {
        match &mut self.kind {
            Kind::Newmark(s) => s.d.copy_from(d),
            Kind::Transition(s) => s.set_tool_map(d),
        }
    }

    /// Set the physical state (`u`, `u'`), e.g. carried over from an integrator of the model at
    /// a neighbouring pose (same coordinates) or the static response to a mean force.
    pub fn set_state(&mut self, u: &DVector<f64>, v: &DVector<f64>) {
        match &mut self.kind {
            Kind::Newmark(s) => {
                s.u.copy_from(u);
                s.v.copy_from(v);
            }
            Kind::Transition(s) => {
                let n = s.n;
                let (l, h) = (&s.l, s.h);
                s.s.rows_mut(0, n).gemv_tr(1.0, l, u, 0.0);
                s.s.rows_mut(n, n).gemv_tr(h, l, v, 0.0);
            }
        }
    }
}

impl Transition {
    fn new(model: &LinearizedModel, h: f64) -> Result<Self, IntegrationError> {
        let n = model.n_dof();
        let chol = Cholesky::new(model.mass.clone()).ok_or(IntegrationError::NotPositiveDefinite("mass matrix"))?;
        let l = chol.l();
        // Mass-normalized K~ = L^-1 K L^-T, C~ = L^-1 C L^-T, B~ = L^-1 D^T.
        let normalize = |a: &DMatrix<f64>| -> DMatrix<f64> {
            let mut x = a.clone();
            l.solve_lower_triangular_mut(&mut x); // L^-1 A
            let mut y = x.transpose();
            l.solve_lower_triangular_mut(&mut y); // L^-1 (L^-1 A)^T = (L^-1 A L^-T)^T
            (&y + y.transpose()) * 0.5
        };
        let kt = normalize(&model.stiffness);
        let ct = normalize(&model.damping);
        // Augmented dimensionless generator over tau = t / h, state s = [y; h y'], with a unit
        // input per coordinate: exp([[A h, [0; h^2 I]], [0, 0]]) = [[Phi, G], [0, I]].
        let m = 3 * n;
        let mut z = DMatrix::<f64>::zeros(m, m);
        for i in 0..n {
            z[(i, n + i)] = 1.0;
            z[(n + i, 2 * n + i)] = h * h;
        }
        z.view_mut((n, 0), (n, n)).copy_from(&(kt * -(h * h)));
        z.view_mut((n, n), (n, n)).copy_from(&(ct * -h));
        let e = z.exp();
        let phi = e.view((0, 0), (2 * n, 2 * n)).into_owned();
        let g = e.view((0, 2 * n), (2 * n, n)).into_owned();
        let mut t = Transition {
            h,
            n,
            l,
            phi,
            g,
            bt: DMatrix::zeros(n, 3),
            gamma: DMatrix::zeros(2 * n, 3),
            out: DMatrix::zeros(3, n),
            s: DVector::zeros(2 * n),
            next: DVector::zeros(2 * n),
            q: DVector::zeros(n),
        };
        t.set_tool_map(&model.tool_map);
        Ok(t)
    }

    /// `Gamma = G L^-1 D^T`, output `D L^-T`; allocation-free.
    fn set_tool_map(&mut self, d: &DMatrix<f64>) {
        for i in 0..self.n {
            for j in 0..3 {
                self.bt[(i, j)] = d[(j, i)];
            }
        }
        self.l.solve_lower_triangular_mut(&mut self.bt);
        self.gamma.gemm(1.0, &self.g, &self.bt, 0.0);
        self.bt.transpose_to(&mut self.out);
    }
}

/// Static response `u = K^-1 D^T f` of `model` to a constant tool force `f` [N]; `None` if K is
/// not positive definite.
pub fn static_response(model: &LinearizedModel, f: &Vector3<f64>) -> Option<DVector<f64>> {
    let chol = Cholesky::new(model.stiffness.clone())?;
    Some(chol.solve(&(model.tool_map.transpose() * f)))
}

/// A model reduced to its undamped modes below a cut-off, with the static (residual-flexibility)
/// correction of the truncated ones: the mode-acceleration method (Craig & Kurdila, *Fundamentals
/// of Structural Dynamics*, 2nd ed., section 14.2). For excitation far below the truncated modes
/// they respond quasi-statically, `d = D_m eta + R f`, with `R = D K^-1 D^T - D_m Omega_m^-2 D_m^T`
/// (3 x 3), so the static response stays exact.
#[derive(Debug, Clone)]
pub struct ModalTruncation {
    /// The kept modes as a model: `M = I`, `K = Omega_m^2`, `C = Phi_m^T C Phi_m` (full: general
    /// damping is projected, not diagonalized), `D_m = D Phi_m` (mass-normalized modes Phi_m).
    pub reduced: LinearizedModel,
    /// Residual static compliance of the truncated modes [m/N].
    pub residual: nalgebra::Matrix3<f64>,
    /// Natural frequencies of all modes [Hz] (ascending).
    pub frequencies_hz: Vec<f64>,
    /// The kept mass-normalized mode shapes `Phi_m` (n x m): physical `u = Phi_m eta`.
    pub modes: DMatrix<f64>,
    /// `Phi_m^T M` (m x n): the modal amplitudes of a physical state, `eta = Phi_m^T M u`
    /// (M-orthogonal projection onto the kept modes).
    pub projection: DMatrix<f64>,
}

impl ModalTruncation {
    /// Keep the modes below `cutoff_hz` (undamped, Eq. 7, by a dense symmetric eigen-solution of
    /// `L^-1 K L^-T`, `M = L L^T`).
    pub fn new(model: &LinearizedModel, cutoff_hz: f64) -> Result<Self, IntegrationError> {
        Ok(Self::with_stiffness_factor(model, cutoff_hz)?.0)
    }

    /// [`ModalTruncation::new`] and the Cholesky factor of `K` it used.
    fn with_stiffness_factor(model: &LinearizedModel, cutoff_hz: f64) -> Result<(Self, Cholesky<f64, Dyn>), IntegrationError> {
        model.validate()?;
        let chol = Cholesky::new(model.mass.clone()).ok_or(IntegrationError::NotPositiveDefinite("mass matrix"))?;
        let l = chol.l();
        let normalize = |a: &DMatrix<f64>| -> DMatrix<f64> {
            let mut x = a.clone();
            l.solve_lower_triangular_mut(&mut x);
            let mut y = x.transpose();
            l.solve_lower_triangular_mut(&mut y);
            (&y + y.transpose()) * 0.5
        };
        let eig = normalize(&model.stiffness).symmetric_eigen();
        let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        if eig.eigenvalues.iter().any(|&w2| w2.is_nan() || w2 <= 0.0) {
            return Err(IntegrationError::NotPositiveDefinite("stiffness matrix"));
        }
        let frequencies_hz: Vec<f64> = order.iter().map(|&i| eig.eigenvalues[i].sqrt() / std::f64::consts::TAU).collect();
        let kept: Vec<usize> =
            order.iter().copied().filter(|&i| eig.eigenvalues[i].sqrt() / std::f64::consts::TAU <= cutoff_hz).collect();
        let m = kept.len();
        let n = model.n_dof();
        // Mass-normalized mode shapes Phi = L^-T V.
        let mut phi = DMatrix::zeros(n, m);
        for (c, &i) in kept.iter().enumerate() {
            phi.set_column(c, &eig.eigenvectors.column(i));
        }
        l.tr_solve_lower_triangular_mut(&mut phi);
        let dm = &model.tool_map * &phi;
        let cm = phi.transpose() * &model.damping * &phi;
        let w2 = DVector::from_iterator(m, kept.iter().map(|&i| eig.eigenvalues[i]));
        let k_chol = Cholesky::new(model.stiffness.clone()).ok_or(IntegrationError::NotPositiveDefinite("stiffness matrix"))?;
        let r = &model.tool_map * k_chol.solve(&model.tool_map.transpose());
        let mut residual = nalgebra::Matrix3::from_fn(|i, j| 0.5 * (r[(i, j)] + r[(j, i)]));
        for c in 0..m {
            let d = Vector3::new(dm[(0, c)], dm[(1, c)], dm[(2, c)]);
            residual -= d * d.transpose() / w2[c];
        }
        let projection = phi.transpose() * &model.mass;
        let reduced = LinearizedModel {
            dof_names: kept.iter().enumerate().map(|(c, _)| format!("mode {}", c + 1)).collect(),
            mass: DMatrix::identity(m, m),
            damping: (&cm + cm.transpose()) * 0.5,
            stiffness: DMatrix::from_diagonal(&w2),
            tool_map: dm,
        };
        Ok((ModalTruncation { reduced, residual, frequencies_hz, modes: phi, projection }, k_chol))
    }

    /// Tool deviation [m] at a step end: the kept modes' `D_m eta` plus the residual response to
    /// the step's force `f` [N].
    #[inline]
    pub fn tool_deviation(&self, integ: &Integrator, f: &Vector3<f64>) -> Vector3<f64> {
        integ.tool_deviation() + self.residual * f
    }
}

/// Time integration of a model in its modes below a cut-off plus the residual flexibility of the
/// rest ([`ModalTruncation`], the mode-acceleration method), in the physical coordinates of the
/// full model at its interface: the state `(u, u')` is read and written as `u = Phi_m eta`,
/// `eta = Phi_m^T M u` (the M-orthogonal projection onto the kept modes), so it can be carried
/// between the truncations of neighbouring poses (each with its own modes), and the tool map `D`
/// of the full model can be replaced (`D_m = D Phi_m`, `R = D G D^T`) without re-solving the
/// eigenproblem. The truncated modes respond quasi-statically (`R f`) and carry no state.
/// Step and output are allocation-free.
#[derive(Debug, Clone)]
pub struct ModalIntegrator {
    truncation: ModalTruncation,
    integ: Integrator,
    /// Cholesky factor of the full model's K (for the residual of a new tool map).
    k_chol: Cholesky<f64, Dyn>,
    /// Scratch: `K^-1 D^T` (n x 3).
    kd: DMatrix<f64>,
    /// Scratch: modal amplitudes and rates (m).
    eta: DVector<f64>,
    deta: DVector<f64>,
}

impl ModalIntegrator {
    /// Truncate `model` at `cutoff_hz` [Hz] and discretize the kept modes at step `h` [s].
    pub fn new(model: &LinearizedModel, cutoff_hz: f64, h: f64, scheme: Scheme) -> Result<Self, IntegrationError> {
        let (truncation, k_chol) = ModalTruncation::with_stiffness_factor(model, cutoff_hz)?;
        let integ = Integrator::new(&truncation.reduced, h, scheme)?;
        let (n, m) = (model.n_dof(), truncation.reduced.n_dof());
        Ok(ModalIntegrator {
            truncation,
            integ,
            k_chol,
            kd: DMatrix::zeros(n, 3),
            eta: DVector::zeros(m),
            deta: DVector::zeros(m),
        })
    }

    /// The truncation (kept modes, residual, all frequencies).
    pub fn truncation(&self) -> &ModalTruncation {
        &self.truncation
    }

    /// Number of kept modes.
    pub fn n_modes(&self) -> usize {
        self.truncation.reduced.n_dof()
    }

    /// Advance one step under the step-average tool force `f` [N]. Allocation-free.
    #[inline]
    pub fn step(&mut self, f: &Vector3<f64>) {
        self.integ.step(f);
    }

    /// Tool deviation [m] at the step end, `D_m eta + R f` with the step's force `f` [N].
    #[inline]
    pub fn tool_deviation(&self, f: &Vector3<f64>) -> Vector3<f64> {
        self.truncation.tool_deviation(&self.integ, f)
    }

    /// Replace the tool map `D` (3 x n, full coordinates), e.g. the one of a neighbouring pose:
    /// `D_m = D Phi_m`, `R = D K^-1 D^T - D_m Omega_m^-2 D_m^T`. Allocation-free.
    pub fn set_tool_map(&mut self, d: &DMatrix<f64>) {
        let t = &mut self.truncation;
        t.reduced.tool_map.gemm(1.0, d, &t.modes, 0.0);
        self.integ.set_tool_map(&t.reduced.tool_map);
        d.transpose_to(&mut self.kd);
        self.k_chol.solve_mut(&mut self.kd);
        let mut c = nalgebra::Matrix3::zeros();
        for i in 0..3 {
            for j in 0..3 {
                c[(i, j)] = (0..d.ncols()).map(|k| d[(i, k)] * self.kd[(k, j)]).sum();
            }
        }
        self.set_static_compliance(&c);
    }

    /// Set the residual so that the static tool compliance is `c` [m/N] (3 x 3, e.g. the exact one
    /// of the pose the tool map belongs to): `R = c - D_m Omega_m^-2 D_m^T`. Allocation-free.
    pub fn set_static_compliance(&mut self, c: &nalgebra::Matrix3<f64>) {
        let t = &mut self.truncation;
        let mut r = *c;
        for k in 0..t.reduced.n_dof() {
            let w2 = t.reduced.stiffness[(k, k)];
            let d = Vector3::new(t.reduced.tool_map[(0, k)], t.reduced.tool_map[(1, k)], t.reduced.tool_map[(2, k)]);
            r -= d * d.transpose() / w2;
        }
        t.residual = (r + r.transpose()) * 0.5;
    }

    /// Write the physical state of the kept modes, `u = Phi_m eta`, `u' = Phi_m eta'` (length n).
    pub fn state(&mut self, u: &mut DVector<f64>, v: &mut DVector<f64>) {
        self.integ.state(&mut self.eta, &mut self.deta);
        u.gemv(1.0, &self.truncation.modes, &self.eta, 0.0);
        v.gemv(1.0, &self.truncation.modes, &self.deta, 0.0);
    }

    /// Set the state from a physical one (length n) by the M-orthogonal projection onto the kept
    /// modes, `eta = Phi_m^T M u`, `eta' = Phi_m^T M u'`.
    pub fn set_state(&mut self, u: &DVector<f64>, v: &DVector<f64>) {
        self.eta.gemv(1.0, &self.truncation.projection, u, 0.0);
        self.deta.gemv(1.0, &self.truncation.projection, v, 0.0);
        self.integ.set_state(&self.eta, &self.deta);
    }
}

/// Integrate `model` from rest (or from `initial = (u, v)`) under the step-average forces
/// `forces[n]` of steps `[n h, (n + 1) h]`; `out[n]` receives the tool deviation [m] at the end of
/// step `n` (`out` is resized to `forces.len()`).
pub fn simulate(
    model: &LinearizedModel,
    h: f64,
    scheme: Scheme,
    forces: &[Vector3<f64>],
    initial: Option<(&DVector<f64>, &DVector<f64>)>,
    out: &mut Vec<Vector3<f64>>,
) -> Result<(), IntegrationError> {
    let mut integ = Integrator::new(model, h, scheme)?;
    if let Some((u, v)) = initial {
        integ.set_state(u, v);
    }
    out.clear();
    out.reserve(forces.len());
    for f in forces {
        integ.step(f);
        out.push(integ.tool_deviation());
    }
    Ok(())
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
pub(crate) mod tests {
    use super::*;
    use std::f64::consts::{PI, TAU};

    /// SDOF m, c, k with the tool along x.
    pub(crate) fn sdof(m: f64, c: f64, k: f64) -> LinearizedModel {
        LinearizedModel {
            dof_names: vec!["x".into()],
            mass: DMatrix::from_element(1, 1, m),
            damping: DMatrix::from_element(1, 1, c),
            stiffness: DMatrix::from_element(1, 1, k),
            tool_map: DMatrix::from_column_slice(3, 1, &[1.0, 0.0, 0.0]),
        }
    }

    /// A 4-DOF chain with non-proportional damping and a full tool map (deterministic numbers),
    /// modes between ~15 and ~140 Hz.
    pub(crate) fn chain4() -> LinearizedModel {
        let n = 4;
        let mass =
            DMatrix::from_row_slice(n, n, &[3.0, 0.4, 0.0, 0.1, 0.4, 2.0, 0.3, 0.0, 0.0, 0.3, 1.5, 0.2, 0.1, 0.0, 0.2, 0.8]);
        let ks = [4.0e5, 2.5e5, 1.5e5, 3.0e5];
        let mut stiffness = DMatrix::zeros(n, n);
        for i in 0..n {
            stiffness[(i, i)] += ks[i];
            if i + 1 < n {
                stiffness[(i, i)] += ks[i + 1];
                stiffness[(i, i + 1)] -= ks[i + 1];
                stiffness[(i + 1, i)] -= ks[i + 1];
            }
        }
        let mut damping = DMatrix::from_diagonal(&DVector::from_row_slice(&[120.0, 20.0, 60.0, 5.0]));
        damping[(0, 1)] = 10.0;
        damping[(1, 0)] = 10.0;
        let tool_map = DMatrix::from_row_slice(3, n, &[0.2, 0.5, 0.9, 1.0, -0.1, 0.3, 0.2, 0.6, 0.05, 0.0, -0.4, 0.3]);
        LinearizedModel { dof_names: (0..n).map(|i| format!("q{i}")).collect(), mass, damping, stiffness, tool_map }
    }

    /// Closed-form SDOF step response from rest under a constant force F (Chopra eq. 4.3.x):
    /// `x = F/k [1 - e^{-z w t} (cos wd t + z/sqrt(1-z^2) sin wd t)]`.
    fn step_response(m: f64, c: f64, k: f64, f: f64, t: f64) -> f64 {
        let w = (k / m).sqrt();
        let z = c / (2.0 * (k * m).sqrt());
        let wd = w * (1.0 - z * z).sqrt();
        f / k * (1.0 - (-z * w * t).exp() * ((wd * t).cos() + z / (1.0 - z * z).sqrt() * (wd * t).sin()))
    }

    #[test]
    fn exact_transition_reproduces_the_sdof_step_response_at_any_step() {
        let (m, c, k, f) = (2.0, 30.0, 8.0e4, 100.0);
        for h in [1e-4, 3e-3, 0.02] {
            let forces = vec![Vector3::new(f, 0.0, 0.0); 200];
            let mut out = vec![];
            simulate(&sdof(m, c, k), h, Scheme::ExactTransition, &forces, None, &mut out).unwrap();
            for (i, d) in out.iter().enumerate() {
                let x = step_response(m, c, k, f, (i + 1) as f64 * h);
                assert!((d.x - x).abs() < 1e-12 * f / k, "h {h} step {i}: {} vs {x}", d.x);
                assert_eq!((d.y, d.z), (0.0, 0.0));
            }
        }
    }

    #[test]
    fn newmark_step_response_converges_at_second_order() {
        let (m, c, k, f): (f64, f64, f64, f64) = (2.0, 30.0, 8.0e4, 100.0);
        let period = TAU * (m / k).sqrt();
        let t_end = 3.0 * period;
        let err = |steps: usize| {
            let h = t_end / steps as f64;
            let mut out = vec![];
            simulate(
                &sdof(m, c, k),
                h,
                Scheme::NewmarkAverageAcceleration,
                &vec![Vector3::new(f, 0.0, 0.0); steps],
                None,
                &mut out,
            )
            .unwrap();
            out.iter().enumerate().map(|(i, d)| (d.x - step_response(m, c, k, f, (i + 1) as f64 * h)).abs()).fold(0.0, f64::max)
        };
        let (e1, e2, e3) = (err(300), err(600), err(1200));
        let (r1, r2) = (e1 / e2, e2 / e3);
        assert!((3.6..4.4).contains(&r1) && (3.8..4.2).contains(&r2), "error ratios {r1}, {r2} (order 2 gives 4)");
        assert!(e3 < 2e-3 * f / k, "{e3}");
    }

    /// Least-squares fit of `a sin(w t) + b cos(w t)` to samples; returns (amplitude, phase) of
    /// `A sin(w t - phase)`.
    fn fit_harmonic(t: &[f64], x: &[f64], w: f64) -> (f64, f64) {
        let (mut ss, mut sc, mut cc, mut xs, mut xc) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (&t, &x) in t.iter().zip(x) {
            let (s, c) = (w * t).sin_cos();
            ss += s * s;
            sc += s * c;
            cc += c * c;
            xs += x * s;
            xc += x * c;
        }
        let det = ss * cc - sc * sc;
        let a = (xs * cc - xc * sc) / det;
        let b = (xc * ss - xs * sc) / det;
        ((a * a + b * b).sqrt(), (-b).atan2(a))
    }

    #[test]
    fn harmonic_steady_state_amplitude_and_phase_match_the_closed_form() {
        // x = F0/k / sqrt((1 - r^2)^2 + (2 z r)^2) sin(W t - phi), tan(phi) = 2 z r / (1 - r^2).
        let (m, k, z, f0): (f64, f64, f64, f64) = (1.5, 6.0e4, 0.05, 80.0);
        let w = (k / m).sqrt();
        let c = 2.0 * z * (k * m).sqrt();
        for (scheme, tol) in [(Scheme::ExactTransition, 3e-5), (Scheme::NewmarkAverageAcceleration, 1e-4)] {
            for r in [0.5, 1.0, 1.7] {
                let big_w = r * w;
                let per_period = 512;
                let h = TAU / big_w / per_period as f64;
                let periods = (12.0 / (z * w) / (TAU / big_w)).ceil() as usize; // ~12 time constants
                let steps = periods * per_period;
                // Exact step averages of F0 sin(W t).
                let forces: Vec<Vector3<f64>> = (0..steps)
                    .map(|i| {
                        let (a, b) = (i as f64 * h, (i + 1) as f64 * h);
                        Vector3::new(f0 * ((big_w * a).cos() - (big_w * b).cos()) / (big_w * h), 0.0, 0.0)
                    })
                    .collect();
                let mut out = vec![];
                simulate(&sdof(m, c, k), h, scheme, &forces, None, &mut out).unwrap();
                let last = steps - per_period..steps;
                let t: Vec<f64> = last.clone().map(|i| (i + 1) as f64 * h).collect();
                let x: Vec<f64> = last.map(|i| out[i].x).collect();
                let (amp, phase) = fit_harmonic(&t, &x, big_w);
                let amp_exact = f0 / k / ((1.0 - r * r).powi(2) + (2.0 * z * r).powi(2)).sqrt();
                let phase_exact = (2.0 * z * r).atan2(1.0 - r * r);
                assert!((amp / amp_exact - 1.0).abs() < tol, "{scheme:?} r {r}: amplitude {amp} vs {amp_exact}");
                assert!((phase - phase_exact).abs() < 10.0 * tol, "{scheme:?} r {r}: phase {phase} vs {phase_exact}");
            }
        }
    }

    fn energy(model: &LinearizedModel, u: &DVector<f64>, v: &DVector<f64>) -> f64 {
        0.5 * (v.dot(&(&model.mass * v)) + u.dot(&(&model.stiffness * u)))
    }

    #[test]
    fn undamped_newmark_conserves_energy_and_exact_transition_too() {
        let mut model = chain4();
        model.damping.fill(0.0);
        let n = model.n_dof();
        let u0 = DVector::from_row_slice(&[1e-4, -2e-4, 3e-4, 1e-4]);
        let v0 = DVector::from_row_slice(&[0.01, 0.0, -0.02, 0.005]);
        let e0 = energy(&model, &u0, &v0);
        for scheme in [Scheme::NewmarkAverageAcceleration, Scheme::ExactTransition] {
            let mut integ = Integrator::new(&model, 7e-4, scheme).unwrap(); // ~ 10 steps per shortest period
            integ.set_state(&u0, &v0);
            let (mut u, mut v) = (DVector::zeros(n), DVector::zeros(n));
            for _ in 0..20_000 {
                integ.step(&Vector3::zeros());
            }
            integ.state(&mut u, &mut v);
            let e = energy(&model, &u, &v);
            assert!((e / e0 - 1.0).abs() < 1e-11, "{scheme:?}: energy drift {}", e / e0 - 1.0);
        }
    }

    #[test]
    fn state_round_trips_through_the_scaled_coordinates() {
        let model = chain4();
        let u0 = DVector::from_row_slice(&[1e-4, -2e-4, 3e-4, 1e-4]);
        let v0 = DVector::from_row_slice(&[0.01, 0.0, -0.02, 0.005]);
        let mut integ = Integrator::new(&model, 1e-4, Scheme::ExactTransition).unwrap();
        integ.set_state(&u0, &v0);
        let (mut u, mut v) = (DVector::zeros(4), DVector::zeros(4));
        integ.state(&mut u, &mut v);
        assert!((&u - &u0).amax() < 1e-18 && (&v - &v0).amax() < 1e-16);
        assert!((integ.tool_deviation() - &model.tool_map * &u0).amax() < 1e-18);
    }

    /// A tooth-like periodic force: a half-sine pulse over a third of each period (cell averages).
    fn pulse_forces(period: f64, per_period: usize, periods: usize, amp: Vector3<f64>) -> Vec<Vector3<f64>> {
        let h = period / per_period as f64;
        let w = PI / (period / 3.0);
        (0..per_period * periods)
            .map(|i| {
                let a = (i % per_period) as f64 * h;
                let b = a + h;
                let (a, b) = (a.min(period / 3.0), b.min(period / 3.0));
                amp * (((w * a).cos() - (w * b).cos()) / (w * h))
            })
            .collect()
    }

    #[test]
    fn both_schemes_agree_on_a_multi_dof_model_and_newmark_is_second_order() {
        let model = chain4();
        let period = 1.0 / 80.0; // 80 Hz excitation, inside the modal range
        let amp = Vector3::new(300.0, -150.0, 80.0);
        let run = |scheme, per_period: usize| {
            let mut out = vec![];
            simulate(&model, period / per_period as f64, scheme, &pulse_forces(period, per_period, 20, amp), None, &mut out)
                .unwrap();
            out
        };
        // Reference: the exact transition at a fine step; compare at common times (period ends).
        let reference = run(Scheme::ExactTransition, 1024);
        let scale = reference.iter().map(|d| d.norm()).fold(0.0, f64::max);
        let err = |scheme, per_period: usize| {
            let out = run(scheme, per_period);
            (1..=20).map(|p| (out[p * per_period - 1] - reference[p * 1024 - 1]).norm()).fold(0.0, f64::max) / scale
        };
        // Exact transition: the only error is the hold of the step averages (second order).
        let e_exact = err(Scheme::ExactTransition, 64);
        assert!(e_exact < 2e-3, "{e_exact}");
        let (n1, n2, n3) = (
            err(Scheme::NewmarkAverageAcceleration, 64),
            err(Scheme::NewmarkAverageAcceleration, 128),
            err(Scheme::NewmarkAverageAcceleration, 256),
        );
        assert!(n3 < 2e-4, "Newmark at 256 steps per period: {n3}");
        assert!(n1 / n2 > 3.0 && n2 / n3 > 3.3, "Newmark error ratios {} {} (order 2 gives 4)", n1 / n2, n2 / n3);
    }

    #[test]
    fn periodic_steady_state_mean_is_the_static_response_to_the_mean_force() {
        let mut model = chain4();
        model.damping *= 10.0; // every mode decays within the run
        let (period, per_period) = (1.0 / 530.0, 40);
        let amp = Vector3::new(500.0, 200.0, -100.0);
        let forces = pulse_forces(period, per_period, 1200, amp); // > 2 s: transients decayed
        let mean_f = forces[..per_period].iter().sum::<Vector3<f64>>() / per_period as f64;
        let u_static = static_response(&model, &mean_f).unwrap();
        let d_static: Vector3<f64> = (&model.tool_map * &u_static).fixed_rows::<3>(0).into_owned();
        for scheme in [Scheme::ExactTransition, Scheme::NewmarkAverageAcceleration] {
            // Start at the static equilibrium of the mean force: only the ripple transient remains.
            let mut out = vec![];
            simulate(&model, period / per_period as f64, scheme, &forces, Some((&u_static, &DVector::zeros(4))), &mut out)
                .unwrap();
            let last = &out[out.len() - per_period..];
            let mean = last.iter().sum::<Vector3<f64>>() / per_period as f64;
            assert!((mean - d_static).norm() < 1e-9 * d_static.norm(), "{scheme:?}: {mean:?} vs {d_static:?}");
        }
    }

    #[test]
    fn replacing_the_tool_map_equals_discretizing_with_it() {
        let model = chain4();
        let mut other = chain4();
        other.tool_map = other.tool_map.map(|x| 0.7 * x + 0.1);
        let forces = pulse_forces(1.0 / 200.0, 20, 10, Vector3::new(100.0, 50.0, -30.0));
        for scheme in [Scheme::ExactTransition, Scheme::NewmarkAverageAcceleration] {
            let mut a = Integrator::new(&model, 2.5e-4, scheme).unwrap();
            a.set_tool_map(&other.tool_map);
            let mut b = Integrator::new(&other, 2.5e-4, scheme).unwrap();
            for f in &forces {
                a.step(f);
                b.step(f);
                assert!((a.tool_deviation() - b.tool_deviation()).norm() <= 1e-12 * b.tool_deviation().norm() + 1e-20);
            }
        }
    }

    #[test]
    fn a_generalized_force_equal_to_d_transpose_f_acts_as_the_tool_force() {
        let model = chain4();
        let f = Vector3::new(100.0, 50.0, -30.0);
        let g = model.tool_map.transpose() * f;
        for scheme in [Scheme::ExactTransition, Scheme::NewmarkAverageAcceleration] {
            let mut a = Integrator::new(&model, 2.5e-4, scheme).unwrap();
            let mut b = a.clone();
            for _ in 0..200 {
                a.step(&f);
                b.step_generalized(&Vector3::zeros(), &g);
            }
            assert!((a.tool_deviation() - b.tool_deviation()).norm() < 1e-12 * a.tool_deviation().norm());
        }
    }

    #[test]
    fn modal_truncation_with_residual_flexibility_is_exact_statically_and_close_dynamically() {
        let model = chain4();
        let full = ModalTruncation::new(&model, f64::INFINITY).unwrap();
        assert_eq!(full.reduced.n_dof(), 4);
        assert!(full.residual.amax() < 1e-12 * static_response(&model, &Vector3::x()).unwrap().amax());
        let f = full.frequencies_hz.clone();
        assert!(f.windows(2).all(|w| w[0] <= w[1]));
        // Drop the top mode: excitation at 1/4 of its frequency.
        let cut = 0.5 * (f[2] + f[3]);
        let t = ModalTruncation::new(&model, cut).unwrap();
        assert_eq!(t.reduced.n_dof(), 3);
        let period = 4.0 / f[3];
        let forces = pulse_forces(period, 64, 40, Vector3::new(300.0, -150.0, 80.0));
        let h = period / 64.0;
        let mut reference = vec![];
        simulate(&model, h, Scheme::ExactTransition, &forces, None, &mut reference).unwrap();
        let mut integ = Integrator::new(&t.reduced, h, Scheme::ExactTransition).unwrap();
        let scale = reference.iter().map(|d| d.norm()).fold(0.0, f64::max);
        let mut err: f64 = 0.0;
        for (fk, r) in forces.iter().zip(&reference) {
            integ.step(fk);
            err = err.max((t.tool_deviation(&integ, fk) - r).norm());
        }
        assert!(err < 0.02 * scale, "{err:e} vs {scale:e} (measured 0.9 %)");
        // Statically exact: a constant force after the transients.
        let c = Vector3::new(100.0, 20.0, -50.0);
        let mut integ = Integrator::new(&t.reduced, 1e-3, Scheme::ExactTransition).unwrap();
        for _ in 0..20_000 {
            integ.step(&c);
        }
        let exact = &model.tool_map * static_response(&model, &c).unwrap();
        let d = t.tool_deviation(&integ, &c);
        assert!((d - Vector3::new(exact[0], exact[1], exact[2])).norm() < 1e-9 * d.norm());
    }

    #[test]
    fn modal_integrator_with_all_modes_is_the_full_integrator_and_carries_physical_state() {
        // Oracle: the full model's exact transition (all modes kept: no truncation, zero residual).
        let model = chain4();
        let h = 2.5e-4;
        let u0 = DVector::from_row_slice(&[1e-4, -2e-4, 3e-4, 1e-4]);
        let v0 = DVector::from_row_slice(&[0.01, 0.0, -0.02, 0.005]);
        let mut full = Integrator::new(&model, h, Scheme::ExactTransition).unwrap();
        let mut modal = ModalIntegrator::new(&model, f64::INFINITY, h, Scheme::ExactTransition).unwrap();
        assert_eq!(modal.n_modes(), 4);
        full.set_state(&u0, &v0);
        modal.set_state(&u0, &v0);
        let (mut u, mut v) = (DVector::zeros(4), DVector::zeros(4));
        modal.state(&mut u, &mut v);
        assert!((&u - &u0).amax() < 1e-12 * u0.amax() && (&v - &v0).amax() < 1e-12 * v0.amax(), "round trip");
        let forces = pulse_forces(1.0 / 200.0, 20, 10, Vector3::new(100.0, 50.0, -30.0));
        let scale = 1e-3;
        for f in &forces {
            full.step(f);
            modal.step(f);
            assert!((full.tool_deviation() - modal.tool_deviation(f)).norm() < 1e-9 * scale);
        }
        // A replaced tool map equals a truncation built with it (truncated: residual D G D^T too).
        let mut other = chain4();
        other.tool_map = other.tool_map.map(|x| 0.7 * x + 0.1);
        let f = ModalTruncation::new(&model, f64::INFINITY).unwrap().frequencies_hz;
        let cut = 0.5 * (f[2] + f[3]);
        let mut a = ModalIntegrator::new(&model, cut, h, Scheme::ExactTransition).unwrap();
        a.set_tool_map(&other.tool_map);
        let mut b = ModalIntegrator::new(&other, cut, h, Scheme::ExactTransition).unwrap();
        assert!((a.truncation().residual - b.truncation().residual).amax() < 1e-12 * b.truncation().residual.amax());
        for f in &forces {
            a.step(f);
            b.step(f);
            let (da, db) = (a.tool_deviation(f), b.tool_deviation(f));
            assert!((da - db).norm() <= 1e-10 * db.norm() + 1e-20);
        }
        // Projection onto fewer modes keeps exactly the kept modes' part: state() after
        // set_state(Phi_m eta) returns Phi_m eta.
        let eta = DVector::from_row_slice(&[1e-3, -2e-3, 5e-4]);
        let u1 = &a.truncation().modes * &eta;
        a.set_state(&u1, &DVector::zeros(4));
        a.state(&mut u, &mut v);
        assert!((&u - &u1).amax() < 1e-12 * u1.amax() && v.amax() == 0.0);
    }

    #[test]
    fn bad_inputs_are_reported() {
        assert_eq!(Integrator::new(&sdof(1.0, 0.0, 1.0), 0.0, Scheme::ExactTransition).unwrap_err(), IntegrationError::Step(0.0));
        let e = Integrator::new(&sdof(-1.0, 0.0, 1.0), 1e-3, Scheme::ExactTransition).unwrap_err();
        assert_eq!(e.to_string(), "mass matrix is not positive definite");
        let mut m = sdof(1.0, 0.0, 1.0);
        m.tool_map = DMatrix::zeros(1, 1);
        assert!(matches!(Integrator::new(&m, 1e-3, Scheme::NewmarkAverageAcceleration), Err(IntegrationError::Model(_))));
    }
}
