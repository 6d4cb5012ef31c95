//! # Sparse symmetric generalized eigen-solver `K phi = w^2 M phi` (`docs/model.md` Eq. 7)
//!
//! Shift-invert block Lanczos with full reorthogonalization in the M inner product (Ericsson &
//! Ruhe, *Math. Comp.* 35 (1980) 1251-1268; Grimes, Lewis & Simon, *SIAM J. Matrix Anal. Appl.* 15
//! (1994) 228-272): the operator `S = (K - sigma M)^-1 M` is M-symmetric, its eigenvalues
//! `theta = 1 / (lambda - sigma)` make the eigenvalues `lambda = w^2` [rad^2/s^2] closest to the shift
//! `sigma` dominant, and the block recurrence `S Q_j = Q_{j-1} B_{j-1}' + Q_j A_j + Q_{j+1} B_j`
//! (Grimes et al. Eq. 2.1; blocks of p columns, p = 1 is the Ericsson & Ruhe recurrence) builds an
//! M-orthonormal basis Q with `Q' M S Q = T` block tridiagonal. One multi-RHS solve per block
//! reads the factor once for p vectors, which is where the time goes on large meshes. Ritz pairs
//! `lambda = sigma + 1/theta_i`, `phi = Q s_i`; the Ritz residual `||B_m s_{m,i}||` (the last block
//! of s_i, Grimes et al. Eq. 2.4) stops the iteration, then every returned pair is checked on the
//! original pencil (see [`EigenPairs::residuals`]).
//!
//! `K - sigma M` is factorized by faer's sparse `L D L'` (supernodal or simplicial; AMD ordering,
//! or one given by the caller such as [`crate::nested_dissection`]). The symbolic analysis of the
//! union pattern of K and M is computed once in [`ShiftedPencil`] and reused by every numeric
//! factorization (other shifts, Sturm counts, multi-RHS solves). Large factors whose elimination
//! tree splits into two balanced subtrees are solved on two threads ([`crate::subtree_solve`]);
//! the M products and the reorthogonalization run on the rayon pool too.
//! Sylvester's law of inertia (the number of negative pivots of `K - mu M` equals the number of
//! eigenvalues below mu; Parlett, *The Symmetric Eigenvalue Problem*, 1998, Thm. 3.3.1) checks
//! that no eigenvalue in the requested range was missed.

use std::fmt;
use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::ldlt::factor::LdltRegularization;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LdltRef, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering, factorize_symbolic_cholesky,
    supernodal::SupernodalLdltRef,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Accum, Conj, Mat, MatMut, Par, Side};
use nalgebra::{DMatrix, SymmetricEigen};

use crate::fe::SparseMatrix;
use crate::subtree_solve::{MIN_PARALLEL_FACTOR_NNZ, SubtreeSplit};

/// Errors of the eigen-solver.
#[derive(Debug, Clone, PartialEq)]
pub enum EigenError {
    /// K and M are not square or not of the same size, or the problem is empty.
    Dimension(String),
    /// Symbolic or numeric factorization failed (out of memory, singular `K - sigma M`).
    Factorization(String),
    /// The Lanczos basis reached its size limit before the wanted pairs converged.
    NotConverged { wanted: usize, converged: usize, basis: usize },
    /// A returned pair has a residual above the tolerance.
    Residual { mode: usize, residual: f64, tolerance: f64 },
    /// The Sturm count disagrees with the number of eigenvalues found in the range.
    MissedEigenvalues { expected: usize, found: usize },
    /// M is not positive definite (dense solver).
    MassNotPositiveDefinite,
}

impl fmt::Display for EigenError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EigenError::Dimension(s) => write!(f, "dimension error: {s}"),
            EigenError::Factorization(s) => write!(f, "factorization of K - sigma M failed: {s}"),
            EigenError::NotConverged { wanted, converged, basis } => {
                write!(f, "Lanczos did not converge: {converged} of {wanted} pairs after a basis of {basis}")
            }
            EigenError::Residual { mode, residual, tolerance } => {
                write!(f, "mode {mode}: residual {residual:.3e} above tolerance {tolerance:.1e}")
            }
            EigenError::MissedEigenvalues { expected, found } => {
                write!(f, "Sturm count gives {expected} eigenvalues in the range, Lanczos found {found}")
            }
            EigenError::MassNotPositiveDefinite => write!(f, "mass matrix is not positive definite"),
        }
    }
}

impl std::error::Error for EigenError {}

/// Which eigenpairs to return.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ModeSelection {
    /// The n lowest eigenvalues above the shift.
    Lowest(usize),
    /// All eigenvalues with natural frequency in `[f_min_hz, f_max_hz]`, at most `max_modes` (the
    /// lowest ones if there are more).
    FrequencyRange { f_min_hz: f64, f_max_hz: f64, max_modes: usize },
}

/// Solver options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EigenOptions {
    /// Which pairs.
    pub selection: ModeSelection,
    /// Shift sigma [rad^2/s^2] for [`ModeSelection::Lowest`] and for ranges starting at 0 Hz; must lie
    /// below the wanted eigenvalues. A small negative value (default -1) keeps `K - sigma M` positive
    /// definite for free (unsupported) structures with rigid-body modes.
    pub shift: f64,
    /// Tolerance on the relative residual of every returned pair (default 1e-8).
    pub tolerance: f64,
    /// Maximum Lanczos basis size (default: 0 = automatic, `max(6 n_wanted + 40, 80)`).
    pub max_basis: usize,
    /// Problems with at most this many DOFs use the dense solver [`dense_generalized_eigen`]
    /// (default 0: always Lanczos).
    pub dense_below: usize,
    /// Parallelism of the sparse factorization and solves.
    pub par: Par,
    /// Seed of the deterministic starting vector.
    pub seed: u64,
}

impl Default for EigenOptions {
    fn default() -> Self {
        EigenOptions {
            selection: ModeSelection::Lowest(6),
            shift: -1.0,
            tolerance: 1e-8,
            max_basis: 0,
            dense_below: 0,
            par: Par::Seq,
            seed: 0x5eed_1234_abcd_0001,
        }
    }
}

/// Eigenpairs sorted by ascending eigenvalue.
#[derive(Debug, Clone)]
pub struct EigenPairs {
    /// Eigenvalues lambda = w^2 [rad^2/s^2].
    pub eigenvalues: Vec<f64>,
    /// Eigenvectors as columns (n x k), M-orthonormal: `Phi' M Phi = I`.
    pub vectors: Mat<f64>,
    /// Relative residuals `||K phi - lambda M phi|| / ||K phi - sigma M phi||` (2-norms; equal to
    /// `||K phi - w^2 M phi|| / ||K phi||` for sigma = 0; the shifted denominator keeps the measure
    /// defined for rigid-body modes, where `K phi = 0`).
    pub residuals: Vec<f64>,
    /// Shift used.
    pub shift: f64,
    /// Lanczos basis size used (0 for the dense solver).
    pub basis_size: usize,
}

impl EigenPairs {
    /// Natural frequencies f = sqrt(max(lambda, 0)) / (2 pi) [Hz].
    pub fn frequencies_hz(&self) -> Vec<f64> {
        self.eigenvalues.iter().map(|&l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI)).collect()
    }
}

/// y = A x for a CSC matrix with both triangles stored (y overwritten).
pub fn spmv(a: SparseColMatRef<'_, usize, f64>, x: &[f64], y: &mut [f64]) {
    y.iter_mut().for_each(|v| *v = 0.0);
    let cp = a.symbolic().col_ptr();
    let ri = a.symbolic().row_idx();
    let val = a.val();
    for j in 0..a.ncols() {
        let xj = x[j];
        if xj == 0.0 {
            continue;
        }
        for p in cp[j]..cp[j + 1] {
            y[ri[p]] += val[p] * xj;
        }
    }
}

/// Y = A X (dense result) for a CSC matrix and a dense matrix: one pass over A, the k columns of
/// X handled together per nonzero (X and Y held row-major meanwhile).
pub fn sparse_times_dense(a: SparseColMatRef<'_, usize, f64>, x: faer::MatRef<'_, f64>) -> Mat<f64> {
    let (nr, nc, k) = (a.nrows(), a.ncols(), x.ncols());
    let kp = k.div_ceil(4) * 4; // row stride, a multiple of 4 for the fixed-width inner loop
    let mut xt = vec![0.0; nc * kp];
    for c in 0..k {
        for (j, v) in x.col(c).iter().enumerate() {
            xt[j * kp + c] = *v;
        }
    }
    let mut yt = vec![0.0; nr * kp];
    let ri = a.symbolic().row_idx();
    let val = a.val();
    for j in 0..nc {
        let xj = &xt[j * kp..(j + 1) * kp];
        for p in a.symbolic().col_range(j) {
            let v = val[p];
            let i = ri[p];
            for (y, x) in yt[i * kp..(i + 1) * kp].chunks_exact_mut(4).zip(xj.chunks_exact(4)) {
                y[0] += v * x[0];
                y[1] += v * x[1];
                y[2] += v * x[2];
                y[3] += v * x[3];
            }
        }
    }
    Mat::from_fn(nr, k, |i, c| yt[i * kp + c])
}

/// Y = A X for a symmetric CSC matrix with both triangles stored (dense result), as
/// `Y[j, :] = sum_p A[i_p, j] X[i_p, :]` over column j of A (= row j): each output row is written
/// once and X is only read, 8 (or, for a remainder of up to 4, 4) columns per pass over A, X held
/// row-major meanwhile. The rows of Y are computed in parallel (rayon) in chunks of
/// [`SPMM_ROWS_PER_TASK`]; the result does not depend on the thread count.
pub fn symmetric_times_dense(a: SparseColMatRef<'_, usize, f64>, x: faer::MatRef<'_, f64>) -> Mat<f64> {
    let (n, k) = (a.ncols(), x.ncols());
    if a.nrows() != n {
        return sparse_times_dense(a, x);
    }
    let mut y = Mat::<f64>::zeros(n, k);
    let mut c0 = 0;
    while c0 < k {
        let w = if k - c0 > 4 {
            symmetric_times_dense_pass::<8>(a, x, c0, y.as_mut())
        } else {
            symmetric_times_dense_pass::<4>(a, x, c0, y.as_mut())
        };
        c0 += w;
    }
    y
}

/// Output rows per parallel task of [`symmetric_times_dense`] (a few hundred kB of A per task).
const SPMM_ROWS_PER_TASK: usize = 2048;

/// One pass of [`symmetric_times_dense`] over A for the columns `c0..c0 + W` of X (fewer at the
/// end); returns the number of columns done.
fn symmetric_times_dense_pass<const W: usize>(
    a: SparseColMatRef<'_, usize, f64>,
    x: faer::MatRef<'_, f64>,
    c0: usize,
    mut y: MatMut<'_, f64>,
) -> usize {
    use rayon::prelude::*;
    let n = a.ncols();
    let w = W.min(x.ncols() - c0);
    let mut xt = vec![0.0; n * W];
    for c in 0..w {
        for (j, v) in x.col(c0 + c).iter().enumerate() {
            xt[j * W + c] = *v;
        }
    }
    let mut yt = vec![0.0; n * W];
    let (ri, val) = (a.symbolic().row_idx(), a.val());
    yt.par_chunks_mut(W * SPMM_ROWS_PER_TASK).enumerate().for_each(|(t, rows)| {
        for (r, yj) in rows.chunks_exact_mut(W).enumerate() {
            let j = t * SPMM_ROWS_PER_TASK + r;
            let mut acc = [0.0f64; W];
            for p in a.symbolic().col_range(j) {
                let v = val[p];
                let i = ri[p];
                let xi: &[f64; W] = match xt[i * W..i * W + W].try_into() {
                    Ok(r) => r,
                    Err(_) => continue,
                };
                for t in 0..W {
                    acc[t] += v * xi[t];
                }
            }
            yj.copy_from_slice(&acc);
        }
    });
    for c in 0..w {
        for (j, v) in y.as_mut().col_mut(c0 + c).iter_mut().enumerate() {
            *v = yt[j * W + c];
        }
    }
    w
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The pencil `K - sigma M` with the symbolic Cholesky analysis of the union (lower) pattern of K
/// and M computed once; [`ShiftedPencil::factor`] reuses it for every shift.
#[derive(Debug, Clone)]
pub struct ShiftedPencil {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    k_src: Vec<usize>,
    m_src: Vec<usize>,
    k_val: Vec<f64>,
    m_val: Vec<f64>,
    symbolic: Arc<SymbolicCholesky<usize>>,
    split: Arc<Option<SubtreeSplit>>,
}

/// Numeric `L D L'` factorization of `K - sigma M` (shares the pencil's symbolic analysis).
#[derive(Debug, Clone)]
pub struct ShiftedFactor {
    symbolic: Arc<SymbolicCholesky<usize>>,
    split: Arc<Option<SubtreeSplit>>,
    values: Vec<f64>,
    /// The shift sigma [rad^2/s^2].
    pub shift: f64,
    /// Number of negative pivots of D = number of eigenvalues below sigma (Sylvester).
    pub negative_pivots: usize,
    par: Par,
}

const NONE: usize = usize::MAX;

impl ShiftedPencil {
    /// Builds the union pattern and its symbolic factorization (AMD fill-reducing ordering).
    pub fn new(k: &SparseMatrix, m: &SparseMatrix) -> Result<Self, EigenError> {
        Self::with_ordering(k, m, None)
    }

    /// As [`ShiftedPencil::new`] with a given fill-reducing ordering (`order[new] = old`), e.g.
    /// a nested dissection; `None`: AMD.
    pub fn with_ordering(k: &SparseMatrix, m: &SparseMatrix, order: Option<&[usize]>) -> Result<Self, EigenError> {
        let n = k.nrows();
        if n == 0 || k.ncols() != n || m.nrows() != n || m.ncols() != n {
            return Err(EigenError::Dimension(format!("K {}x{}, M {}x{}", k.nrows(), k.ncols(), m.nrows(), m.ncols())));
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut k_src = Vec::new();
        let mut m_src = Vec::new();
        col_ptr.push(0);
        let same_pattern = k.symbolic().col_ptr() == m.symbolic().col_ptr()
            && k.symbolic().row_idx() == m.symbolic().row_idx()
            && k.symbolic().col_nnz().is_none()
            && m.symbolic().col_nnz().is_none();
        let mut entries: Vec<(usize, usize, usize)> = Vec::new();
        for j in 0..n {
            if same_pattern {
                // K and M assembled on one pattern (the usual case): the lower triangle directly
                let s = k.symbolic();
                let mut col: Vec<(usize, usize)> = s.col_range(j).map(|p| (s.row_idx()[p], p)).filter(|&(i, _)| i >= j).collect();
                col.sort_unstable_by_key(|e| e.0);
                for (i, p) in col {
                    row_idx.push(i);
                    k_src.push(p);
                    m_src.push(p);
                }
                col_ptr.push(row_idx.len());
                continue;
            }
            entries.clear();
            for (mat, is_k) in [(k, true), (m, false)] {
                let s = mat.symbolic();
                for p in s.col_range(j) {
                    let i = s.row_idx()[p];
                    if i >= j {
                        entries.push(if is_k { (i, p, NONE) } else { (i, NONE, p) });
                    }
                }
            }
            entries.sort_unstable_by_key(|e| e.0);
            let mut last = NONE;
            for &(i, kp, mp) in entries.iter() {
                if i == last {
                    let t = k_src.len() - 1;
                    if kp != NONE {
                        k_src[t] = kp;
                    }
                    if mp != NONE {
                        m_src[t] = mp;
                    }
                } else {
                    row_idx.push(i);
                    k_src.push(kp);
                    m_src.push(mp);
                    last = i;
                }
            }
            col_ptr.push(row_idx.len());
        }
        let sym = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
        let inverse: Vec<usize>;
        let ordering = match order {
            Some(fwd) => {
                if fwd.len() != n {
                    return Err(EigenError::Dimension(format!("ordering of length {} for {n} equations", fwd.len())));
                }
                let mut inv = vec![NONE; n];
                for (new, &old) in fwd.iter().enumerate() {
                    match inv.get_mut(old) {
                        Some(slot) if *slot == NONE => *slot = new,
                        _ => return Err(EigenError::Dimension(format!("ordering is not a permutation (entry {old})"))),
                    }
                }
                inverse = inv;
                SymmetricOrdering::Custom(faer::perm::PermRef::new_checked(fwd, &inverse, n))
            }
            None => SymmetricOrdering::Amd,
        };
        let symbolic = factorize_symbolic_cholesky(sym, Side::Lower, ordering, CholeskySymbolicParams::default())
            .map_err(|e| EigenError::Factorization(format!("{e:?}")))?;
        Ok(ShiftedPencil {
            n,
            col_ptr,
            row_idx,
            k_src,
            m_src,
            k_val: k.val().to_vec(),
            m_val: m.val().to_vec(),
            split: Arc::new(match symbolic.raw() {
                SymbolicCholeskyRaw::Supernodal(s) => SubtreeSplit::new(s, MIN_PARALLEL_FACTOR_NNZ),
                SymbolicCholeskyRaw::Simplicial(_) => None,
            }),
            symbolic: Arc::new(symbolic),
        })
    }

    /// Dimension n.
    pub fn dim(&self) -> usize {
        self.n
    }

    /// Number of stored entries of the factor L (fill-in included).
    pub fn factor_nnz(&self) -> usize {
        self.symbolic.len_val()
    }

    /// Numeric `L D L'` factorization of `K - sigma M` (no pivoting; fails when a pivot is zero
    /// or not finite, i.e. sigma is (numerically) an eigenvalue).
    pub fn factor(&self, sigma: f64, par: Par) -> Result<ShiftedFactor, EigenError> {
        let vals: Vec<f64> = (0..self.row_idx.len())
            .map(|p| {
                let kv = if self.k_src[p] == NONE { 0.0 } else { self.k_val[self.k_src[p]] };
                let mv = if self.m_src[p] == NONE { 0.0 } else { self.m_val[self.m_src[p]] };
                kv - sigma * mv
            })
            .collect();
        let sym = SymbolicSparseColMatRef::new_checked(self.n, self.n, &self.col_ptr, None, &self.row_idx);
        let a = SparseColMatRef::new(sym, &vals);
        let mut values = vec![0.0; self.symbolic.len_val()];
        let mut mem = MemBuffer::try_new(self.symbolic.factorize_numeric_ldlt_scratch::<f64>(par, Default::default()))
            .map_err(|e| EigenError::Factorization(format!("{e:?}")))?;
        self.symbolic
            .factorize_numeric_ldlt(
                &mut values,
                a,
                Side::Lower,
                LdltRegularization::default(),
                par,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| EigenError::Factorization(format!("{e:?}")))?;
        let diag = ldlt_diagonal(&self.symbolic, &values);
        let dmax = diag.iter().fold(0.0f64, |m, d| m.max(d.abs()));
        if diag.iter().any(|d| !d.is_finite() || d.abs() <= 1e-14 * dmax) {
            return Err(EigenError::Factorization(format!("zero or non-finite pivot at sigma = {sigma:e}")));
        }
        let negative_pivots = diag.iter().filter(|d| **d < 0.0).count();
        Ok(ShiftedFactor {
            symbolic: self.symbolic.clone(),
            split: self.split.clone(),
            values,
            shift: sigma,
            negative_pivots,
            par,
        })
    }
}

/// The diagonal D of a faer `L D L'` factor (simplicial: first entry of each column; supernodal:
/// the diagonal of each supernode's diagonal block).
fn ldlt_diagonal(symbolic: &SymbolicCholesky<usize>, values: &[f64]) -> Vec<f64> {
    match symbolic.raw() {
        SymbolicCholeskyRaw::Simplicial(s) => {
            let cp = s.col_ptr();
            let ri = s.row_idx();
            (0..s.ncols()).map(|j| (cp[j]..cp[j + 1]).find(|&p| ri[p] == j).map_or(f64::NAN, |p| values[p])).collect()
        }
        SymbolicCholeskyRaw::Supernodal(s) => {
            let f = SupernodalLdltRef::new(s, values);
            let mut d = Vec::with_capacity(s.nrows());
            for k in 0..s.n_supernodes() {
                let v = f.supernode(k).val();
                for c in 0..v.ncols() {
                    d.push(v[(c, c)]);
                }
            }
            d
        }
    }
}

impl ShiftedFactor {
    /// Solves `(K - sigma M) X = B` in place (multi-RHS). Large supernodal factors whose
    /// elimination tree splits into two balanced subtrees are solved on two threads
    /// ([`SubtreeSplit`]), others by faer's solve with the factor's parallelism.
    pub fn solve_in_place(&self, rhs: MatMut<'_, f64>) {
        match self.split.as_ref() {
            Some(split) => self.solve_split(split, rhs),
            None => self.solve_faer(rhs),
        }
    }

    /// [`ShiftedFactor::solve_in_place`] by the two-thread subtree solve (falls back to faer's
    /// solve for a simplicial factor).
    fn solve_split(&self, split: &SubtreeSplit, mut rhs: MatMut<'_, f64>) {
        let (SymbolicCholeskyRaw::Supernodal(sym), Some(perm)) = (self.symbolic.raw(), self.symbolic.perm()) else {
            return self.solve_faer(rhs);
        };
        // the factor is of P A P' with (P x)[i] = x[fwd[i]]
        let (fwd, _) = perm.arrays();
        let mut x = Mat::<f64>::from_fn(rhs.nrows(), rhs.ncols(), |i, j| rhs[(fwd[i], j)]);
        split.solve_in_place(SupernodalLdltRef::new(sym, &self.values), x.as_mut());
        for j in 0..rhs.ncols() {
            for (i, &f) in fwd.iter().enumerate() {
                rhs[(f, j)] = x[(i, j)];
            }
        }
    }

    /// faer's (single-task unless `par` says otherwise) supernodal or simplicial solve.
    fn solve_faer(&self, rhs: MatMut<'_, f64>) {
        let mut mem = MemBuffer::new(self.symbolic.solve_in_place_scratch::<f64>(rhs.ncols(), self.par));
        LdltRef::new(&self.symbolic, &self.values).solve_in_place_with_conj(Conj::No, rhs, self.par, MemStack::new(&mut mem));
    }

    fn solve_vec(&self, x: &mut [f64]) {
        let n = x.len();
        self.solve_in_place(MatMut::from_column_major_slice_mut(x, n, 1));
    }
}

/// Deterministic pseudo-random vector (SplitMix64), entries in [-1, 1).
fn random_vector(n: usize, seed: &mut u64) -> Vec<f64> {
    (0..n)
        .map(|_| {
            *seed = seed.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = *seed;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            z ^= z >> 31;
            (z >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        })
        .collect()
}

/// Solves `K phi = lambda M phi` for the selected pairs (K symmetric, M symmetric positive
/// definite, both triangles stored). See the module documentation.
pub fn solve_generalized(k: &SparseMatrix, m: &SparseMatrix, opts: &EigenOptions) -> Result<EigenPairs, EigenError> {
    let n = k.nrows();
    if n == 0 || k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(EigenError::Dimension(format!("K {}x{}, M {}x{}", k.nrows(), k.ncols(), m.nrows(), m.ncols())));
    }
    if n <= opts.dense_below {
        return dense_selected(k, m, opts);
    }
    let pencil = ShiftedPencil::new(k, m)?;
    solve_with_pencil(&pencil, k, m, opts, None)
}

fn range_bounds(opts: &EigenOptions) -> (f64, f64, usize) {
    let w = |f: f64| (2.0 * std::f64::consts::PI * f).powi(2);
    match opts.selection {
        ModeSelection::Lowest(k) => (f64::NEG_INFINITY, f64::INFINITY, k),
        ModeSelection::FrequencyRange { f_min_hz, f_max_hz, max_modes } => {
            (if f_min_hz > 0.0 { w(f_min_hz) } else { f64::NEG_INFINITY }, w(f_max_hz.max(0.0)), max_modes)
        }
    }
}

fn dense_selected(k: &SparseMatrix, m: &SparseMatrix, opts: &EigenOptions) -> Result<EigenPairs, EigenError> {
    let n = k.nrows();
    let to_dense = |a: &SparseMatrix| {
        let mut d = DMatrix::zeros(n, n);
        for j in 0..n {
            for p in a.symbolic().col_range(j) {
                d[(a.symbolic().row_idx()[p], j)] += a.val()[p];
            }
        }
        d
    };
    let (kd, md) = (to_dense(k), to_dense(m));
    let (vals, vecs) = dense_generalized_eigen(&kd, &md)?;
    let (lo, hi, kmax) = range_bounds(opts);
    let sel: Vec<usize> = (0..n).filter(|&i| vals[i] >= lo.max(opts.shift) && vals[i] <= hi).take(kmax).collect();
    let mut vectors = Mat::zeros(n, sel.len());
    for (c, &i) in sel.iter().enumerate() {
        for r in 0..n {
            vectors[(r, c)] = vecs[(r, i)];
        }
    }
    let eigenvalues: Vec<f64> = sel.iter().map(|&i| vals[i]).collect();
    let residuals = residuals(k, m, &eigenvalues, &vectors, opts.shift);
    check_residuals(&residuals, opts.tolerance)?;
    Ok(EigenPairs { eigenvalues, vectors, residuals, shift: opts.shift, basis_size: 0 })
}

fn residuals(k: &SparseMatrix, m: &SparseMatrix, lambda: &[f64], v: &Mat<f64>, sigma: f64) -> Vec<f64> {
    let (kv, mv) =
        rayon::join(|| symmetric_times_dense(k.as_ref(), v.as_ref()), || symmetric_times_dense(m.as_ref(), v.as_ref()));
    (0..lambda.len())
        .map(|c| {
            let (kx, mx) = (kv.col(c), mv.col(c));
            let num: f64 = kx.iter().zip(mx.iter()).map(|(a, b)| (a - lambda[c] * b).powi(2)).sum::<f64>().sqrt();
            let den: f64 = kx.iter().zip(mx.iter()).map(|(a, b)| (a - sigma * b).powi(2)).sum::<f64>().sqrt();
            if den > 0.0 {
                num / den
            } else if num == 0.0 {
                0.0
            } else {
                f64::INFINITY
            }
        })
        .collect()
}

fn check_residuals(res: &[f64], tol: f64) -> Result<(), EigenError> {
    match res.iter().enumerate().find(|(_, r)| r.is_nan() || **r > tol) {
        Some((mode, &residual)) => Err(EigenError::Residual { mode, residual, tolerance: tol }),
        None => Ok(()),
    }
}

/// Shift-invert Lanczos on a prepared pencil. `factor`: an existing factorization of
/// `K - opts.shift M` to reuse (e.g. the one Craig-Bampton used for the constraint modes);
/// otherwise it is computed from the pencil's symbolic analysis.
pub fn solve_with_pencil(
    pencil: &ShiftedPencil,
    k: &SparseMatrix,
    m: &SparseMatrix,
    opts: &EigenOptions,
    factor: Option<&ShiftedFactor>,
) -> Result<EigenPairs, EigenError> {
    let n = pencil.dim();
    let (lo, hi, kmax) = range_bounds(opts);
    let range_mode = matches!(opts.selection, ModeSelection::FrequencyRange { .. });
    let sigma = if lo.is_finite() { lo.min(opts.shift.max(lo * (1.0 - 1e-6))) } else { opts.shift };
    if kmax == 0 || hi < sigma {
        return Ok(EigenPairs { eigenvalues: vec![], vectors: Mat::zeros(n, 0), residuals: vec![], shift: sigma, basis_size: 0 });
    }
    let own;
    let fac = match factor {
        Some(f) if f.shift == sigma => f,
        _ => {
            own = pencil.factor(sigma, opts.par)?;
            &own
        }
    };
    // Sturm count of the range: eigenvalues in [sigma, hi]
    let expected_in_range = if range_mode && hi.is_finite() {
        match pencil.factor(hi, opts.par) {
            Ok(f) => Some(f.negative_pivots.saturating_sub(fac.negative_pivots)),
            Err(_) => None, // hi is (numerically) an eigenvalue: skip the count
        }
    } else {
        None
    };
    let want = match expected_in_range {
        Some(e) => e.min(kmax),
        None => kmax.min(n),
    };
    if want == 0 {
        return Ok(EigenPairs { eigenvalues: vec![], vectors: Mat::zeros(n, 0), residuals: vec![], shift: sigma, basis_size: 0 });
    }
    let max_basis = if opts.max_basis == 0 { (6 * want + 40).max(80) } else { opts.max_basis }.min(n);
    let ritz_tol = (opts.tolerance * 1e-3).max(1e-14);
    let p = lanczos_block_size(want).min(max_basis);

    let mut seed = opts.seed;
    let mut q = Mat::<f64>::zeros(n, max_basis);
    let mut mq = Mat::<f64>::zeros(n, max_basis);
    // H = Q' M S Q, filled block column by block column from the orthogonalization coefficients
    let mut h = DMatrix::<f64>::zeros(max_basis, max_basis);
    let mut best_converged = 0;

    // start block in the range of S: S applied to random vectors
    let mut w = Mat::<f64>::zeros(n, p);
    for c in 0..p {
        w.col_mut(c).iter_mut().zip(random_vector(n, &mut seed)).for_each(|(d, s)| *d = s);
    }
    let mut w = symmetric_times_dense(m.as_ref(), w.as_ref());
    fac.solve_in_place(w.as_mut());
    let start = extend_basis(q.as_ref().subcols(0, 0), mq.as_ref().subcols(0, 0), 0, &mut w, m, fac, &mut seed);
    if start.valid == 0 {
        return Err(EigenError::Factorization("start vectors vanished (M singular?)".into()));
    }
    let mut len = start.valid; // basis columns stored
    q.as_mut().subcols_mut(0, len).copy_from(w.as_ref().subcols(0, len));
    mq.as_mut().subcols_mut(0, len).copy_from(start.mw.as_ref().subcols(0, len));
    let mut block = (0, len); // the newest block: its images S Q are not yet computed
    let mut previous_start = 0; // first column of the block before it
    loop {
        let (b0, b1) = block;
        let pb = b1 - b0;
        // W = S Q_block, one multi-RHS solve
        let mut w = mq.as_ref().subcols(b0, pb).to_owned();
        fac.solve_in_place(w.as_mut());
        let ext = extend_basis(q.as_ref().subcols(0, b1), mq.as_ref().subcols(0, b1), previous_start, &mut w, m, fac, &mut seed);
        // S Q_block = Q C + W_new R (block Arnoldi relation; H symmetric in exact arithmetic)
        for c in 0..pb {
            for r in 0..b1 {
                h[(r, b0 + c)] = ext.c[(r, c)];
            }
        }
        let room = max_basis - len;
        let added = ext.valid.min(room);
        for c in 0..pb {
            for r in 0..added {
                h[(len + r, b0 + c)] = ext.r[(r, c)];
            }
        }
        let m_now = b1; // basis columns whose images are in H
        let exhausted = added == 0;
        if m_now >= want || exhausted {
            // Ritz analysis of the symmetrized H
            let hm = h.view((0, 0), (m_now, m_now));
            let eig = SymmetricEigen::new((hm + hm.transpose()) * 0.5);
            let mut order: Vec<usize> = (0..m_now).filter(|&i| eig.eigenvalues[i] > 0.0).collect();
            order.sort_by(|&x, &y| eig.eigenvalues[y].total_cmp(&eig.eigenvalues[x]));
            // Ritz residual || S y - theta y ||_M = || R s_block || (all pb rows of R, stored or not)
            let resid = |i: usize| {
                (0..pb)
                    .map(|r| (0..pb).map(|c| ext.r[(r, c)] * eig.eigenvectors[(b0 + c, i)]).sum::<f64>().powi(2))
                    .sum::<f64>()
                    .sqrt()
            };
            let conv = |i: usize| resid(i) <= ritz_tol * eig.eigenvalues[i].abs();
            let lam = |i: usize| sigma + 1.0 / eig.eigenvalues[i];
            // wanted: the `want` largest positive thetas with lambda in [lo, hi]
            let wanted: Vec<usize> = order.iter().copied().filter(|&i| lam(i) >= lo && lam(i) <= hi).take(want).collect();
            let n_conv = wanted.iter().take_while(|&&i| conv(i)).count();
            best_converged = best_converged.max(n_conv);

            // in range mode without a Sturm count, also require a converged Ritz value beyond hi
            let beyond = !range_mode || expected_in_range.is_some() || order.iter().any(|&i| lam(i) > hi && conv(i));
            let last = exhausted;
            if (wanted.len() == want && n_conv == want && beyond) || (last && !wanted.is_empty() && n_conv == wanted.len()) {
                let mut ord = wanted.clone();
                ord.sort_by(|&x, &y| lam(x).total_cmp(&lam(y)));
                let eigenvalues: Vec<f64> = ord.iter().map(|&i| lam(i)).collect();
                let s = Mat::<f64>::from_fn(m_now, ord.len(), |r, c| eig.eigenvectors[(r, ord[c])]);
                let mut vectors = Mat::<f64>::zeros(n, ord.len());
                faer::linalg::matmul::matmul(
                    vectors.as_mut(),
                    Accum::Replace,
                    q.as_ref().subcols(0, m_now),
                    s.as_ref(),
                    1.0,
                    Par::rayon(0),
                );
                let res = residuals(k, m, &eigenvalues, &vectors, sigma);
                let ok = res.iter().all(|r| *r <= opts.tolerance);

                if ok || last {
                    check_residuals(&res, opts.tolerance)?;
                    if let Some(e) = expected_in_range {
                        if eigenvalues.len() < e.min(kmax) {
                            return Err(EigenError::MissedEigenvalues { expected: e, found: eigenvalues.len() });
                        }
                    }
                    return Ok(EigenPairs { eigenvalues, vectors, residuals: res, shift: sigma, basis_size: m_now });
                }
            }
            if last {
                return Err(EigenError::NotConverged { wanted: want, converged: best_converged, basis: m_now });
            }
        }
        q.as_mut().subcols_mut(len, added).copy_from(w.as_ref().subcols(0, added));
        mq.as_mut().subcols_mut(len, added).copy_from(ext.mw.as_ref().subcols(0, added));
        previous_start = b0;
        block = (len, len + added);
        len += added;
    }
}

/// Block size of the Lanczos recurrence for `want` pairs: a multi-RHS solve with a few columns
/// costs little more than a single one (the factor is read once), so blocks cut the solve time;
/// larger blocks need larger bases, though (benchmark tube, 20 modes: block 5 converged with 100
/// vectors, blocks 8, 10, 16, 20 with 128, 150, 192, 220 and took longer in all).
fn lanczos_block_size(want: usize) -> usize {
    want.div_ceil(4).clamp(1, 8)
}

/// Result of [`extend_basis`].
struct BasisExtension {
    /// Coefficients on the old basis `C = Q' M W` (both passes summed), `len(Q) x pb`.
    c: Mat<f64>,
    /// Upper triangular `R` with `W - Q C = W_new R` (zero diagonal for deflated columns).
    r: Mat<f64>,
    /// `M W_new`.
    mw: Mat<f64>,
    /// Number of leading valid (M-normalized) columns of `W_new`; fewer than pb only when the
    /// whole space is spanned.
    valid: usize,
}

/// M-orthonormalizes the block `w` (n x pb) against the M-orthonormal basis `q` (with `mq = M q`)
/// and within itself: classical Gram-Schmidt against the columns `local_from..` of `q` (the last
/// two blocks, which carry the recurrence coefficients), then against all of `q`, repeated while a
/// pass removes much (Daniel, Gragg, Kaufman & Stewart, *Math. Comp.* 30 (1976) 772-795), then
/// modified Gram-Schmidt twice within the block. A column
/// that loses all but 1e-10 of its M-norm is (numerically) in the span already: it is replaced by
/// a fresh vector in the range of S (`R` gets a zero diagonal there), as in block Lanczos with
/// deflation (Grimes, Lewis & Simon 1994, section 3). `w` is overwritten by `W_new`.
fn extend_basis(
    q: faer::MatRef<'_, f64>,
    mq: faer::MatRef<'_, f64>,
    local_from: usize,
    w: &mut Mat<f64>,
    m: &SparseMatrix,
    fac: &ShiftedFactor,
    seed: &mut u64,
) -> BasisExtension {
    let (n, pb, len) = (w.nrows(), w.ncols(), q.ncols());
    let mut c_total = Mat::<f64>::zeros(len, pb);
    let mut mw;
    if len > 0 {
        // pass 1 against the last two blocks (the block three-term recurrence), pass 2 against all
        let nl = len - local_from;
        let (ql, mql) = (q.subcols(local_from, nl), mq.subcols(local_from, nl));
        let c = tall_gram(mql, w.as_ref());
        tall_subtract_product(w.as_mut(), None, ql, mql, c.as_ref());
        c_total.as_mut().subrows_mut(local_from, nl).copy_from(&c);
        // M W once, after the big cancellation of pass 1; later passes remove little and update it
        mw = symmetric_times_dense(m.as_ref(), w.as_ref());
        for _ in 0..3 {
            let c = tall_gram(mq, w.as_ref());
            tall_subtract_product(w.as_mut(), Some(mw.as_mut()), q, mq, c.as_ref());
            c_total += &c;
            // "twice is enough" (Parlett 1998, section 6.9): repeat when the pass removed more
            // than half of a column's remaining M-norm
            let again = (0..pb).any(|k| {
                let removed: f64 = c.col(k).iter().map(|v| v * v).sum();
                removed > 0.25 * (removed + dot_col(w.as_ref(), mw.as_ref(), k, k).max(0.0))
            });
            if !again {
                break;
            }
        }
    } else {
        mw = symmetric_times_dense(m.as_ref(), w.as_ref());
    }
    let mut r = Mat::<f64>::zeros(pb, pb);
    let mut valid = pb; // columns 0..valid are accepted; once the space is spanned, the rest are not
    for k in 0..pb {
        // M-norm of S q_k before any orthogonalization (Pythagoras over the removed parts)
        let after_q = dot_col(w.as_ref(), mw.as_ref(), k, k).max(0.0);
        let b0 = (after_q + (0..len).map(|l| c_total[(l, k)].powi(2)).sum::<f64>()).sqrt();
        let accepted = valid.min(k);
        for _ in 0..2 {
            for l in 0..accepted {
                let c = dot_col(mw.as_ref(), w.as_ref(), l, k);
                r[(l, k)] += c;
                axpy_col(w, l, k, -c);
                axpy_col(&mut mw, l, k, -c);
            }
        }
        if valid < k {
            continue; // the basis already spans the whole space: nothing left of this column
        }
        let mut b = dot_col(w.as_ref(), mw.as_ref(), k, k).max(0.0).sqrt();
        if b > 1e-10 * b0 && b < 1e-2 * after_q.sqrt() {
            // heavy cancellation inside the block: refresh M w_k
            recompute_m_col(m, w, &mut mw, k);
            b = dot_col(w.as_ref(), mw.as_ref(), k, k).max(0.0).sqrt();
        }
        if b > 1e-10 * b0 && b.is_finite() {
            r[(k, k)] = b;
        } else {
            // deflation: continue with a fresh vector in the range of S, M-orthogonal to all
            let mut z = random_vector(n, seed);
            let mut mz = vec![0.0; n];
            spmv(m.as_ref(), &z, &mut mz);
            fac.solve_vec(&mut mz);
            z.copy_from_slice(&mz);
            spmv(m.as_ref(), &z, &mut mz);
            let z0 = dot(&z, &mz).max(0.0).sqrt();
            w.col_mut(k).iter_mut().zip(&z).for_each(|(d, s)| *d = *s);
            for _ in 0..2 {
                for l in 0..len {
                    let c: f64 = mq.col(l).iter().zip(w.col(k).iter()).map(|(a, b)| a * b).sum();
                    w.col_mut(k).iter_mut().zip(q.col(l).iter()).for_each(|(d, s)| *d -= c * s);
                }
                for l in 0..k {
                    let c = dot_col(mw.as_ref(), w.as_ref(), l, k);
                    axpy_col(w, l, k, -c);
                }
            }
            recompute_m_col(m, w, &mut mw, k);
            b = dot_col(w.as_ref(), mw.as_ref(), k, k).max(0.0).sqrt();
            if !(b > 1e-10 * z0 && b.is_finite()) {
                valid = k; // the basis spans the whole space
                continue;
            }
        }
        w.col_mut(k).iter_mut().for_each(|v| *v /= b);
        mw.col_mut(k).iter_mut().for_each(|v| *v /= b);
    }
    BasisExtension { c: c_total, r, mw, valid }
}

fn dot_col(a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>, ca: usize, cb: usize) -> f64 {
    faer::linalg::matmul::dot::inner_prod(a.col(ca).transpose(), Conj::No, b.col(cb), Conj::No)
}

/// Rows per parallel task of the tall-skinny products [`tall_gram`], [`tall_subtract_product`]
/// (the row blocks of the basis stay in cache while they are used).
const TALL_ROWS_PER_TASK: usize = 4096;

/// `A' B` for tall A (n x l) and B (n x p): row blocks in parallel (rayon), partial products
/// summed (blocks of equal size, so the result does not depend on the thread count).
fn tall_gram(a: faer::MatRef<'_, f64>, b: faer::MatRef<'_, f64>) -> Mat<f64> {
    use rayon::prelude::*;
    let (l, p) = (a.ncols(), b.ncols());
    let partial: Vec<Mat<f64>> = a
        .par_row_chunks(TALL_ROWS_PER_TASK)
        .zip(b.par_row_chunks(TALL_ROWS_PER_TASK))
        .map(|(ab, bb)| {
            let mut c = Mat::<f64>::zeros(l, p);
            faer::linalg::matmul::matmul(c.as_mut(), Accum::Replace, ab.transpose(), bb, 1.0, Par::Seq);
            c
        })
        .collect();
    let mut c = Mat::<f64>::zeros(l, p);
    for part in &partial {
        c += part;
    }
    c
}

/// `W -= Q C` and, if given, `MW -= MQ C` (Q, MQ: n x l, C: l x p), row blocks in parallel.
fn tall_subtract_product(
    w: MatMut<'_, f64>,
    mw: Option<MatMut<'_, f64>>,
    q: faer::MatRef<'_, f64>,
    mq: faer::MatRef<'_, f64>,
    c: faer::MatRef<'_, f64>,
) {
    use rayon::prelude::*;
    w.par_row_chunks_mut(TALL_ROWS_PER_TASK).zip(q.par_row_chunks(TALL_ROWS_PER_TASK)).for_each(|(wb, qb)| {
        faer::linalg::matmul::matmul(wb, Accum::Add, qb, c, -1.0, Par::Seq);
    });
    if let Some(mw) = mw {
        mw.par_row_chunks_mut(TALL_ROWS_PER_TASK).zip(mq.par_row_chunks(TALL_ROWS_PER_TASK)).for_each(|(wb, qb)| {
            faer::linalg::matmul::matmul(wb, Accum::Add, qb, c, -1.0, Par::Seq);
        });
    }
}

/// Column `dst` of `a` += s * column `src` of `a`.
fn axpy_col(a: &mut Mat<f64>, src: usize, dst: usize, s: f64) {
    let (lo, hi) = (src.min(dst), src.max(dst));
    let (left, right) = a.as_mut().split_at_col_mut(hi);
    let (x, y) = if src < dst { (left.as_ref().col(lo), right.col_mut(0)) } else { (right.as_ref().col(0), left.col_mut(lo)) };
    y.iter_mut().zip(x.iter()).for_each(|(d, v)| *d += s * v);
}

fn recompute_m_col(m: &SparseMatrix, w: &Mat<f64>, mw: &mut Mat<f64>, k: usize) {
    let x: Vec<f64> = w.col(k).iter().copied().collect();
    let mut y = vec![0.0; x.len()];
    spmv(m.as_ref(), &x, &mut y);
    mw.col_mut(k).iter_mut().zip(&y).for_each(|(d, s)| *d = *s);
}

/// Dense generalized symmetric eigen-solver (all pairs, ascending): `M = L L'` (Cholesky),
/// `C = L^-1 K L^-T`, `C y = lambda y`, `phi = L^-T y` (Golub & Van Loan, *Matrix Computations*,
/// 4th ed., Algorithm 8.7.1). Eigenvectors are M-orthonormal. For tests and small problems.
pub fn dense_generalized_eigen(k: &DMatrix<f64>, m: &DMatrix<f64>) -> Result<(Vec<f64>, DMatrix<f64>), EigenError> {
    let n = k.nrows();
    if k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(EigenError::Dimension("K and M must be square and of equal size".into()));
    }
    let l = m.clone().cholesky().ok_or(EigenError::MassNotPositiveDefinite)?.unpack();
    let linv = l.clone().try_inverse().ok_or(EigenError::MassNotPositiveDefinite)?;
    let c = &linv * k * linv.transpose();
    let c = (&c + c.transpose()) * 0.5;
    let eig = SymmetricEigen::new(c);
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let vals = order.iter().map(|&i| eig.eigenvalues[i]).collect();
    let y = DMatrix::from_fn(n, n, |r, c| eig.eigenvectors[(r, order[c])]);
    Ok((vals, linv.transpose() * y))
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::sparse::Triplet;
    use proptest::prelude::*;

    fn sparse_from_dense(a: &DMatrix<f64>) -> SparseMatrix {
        let mut t = Vec::new();
        for j in 0..a.ncols() {
            for i in 0..a.nrows() {
                if a[(i, j)] != 0.0 {
                    t.push(Triplet::new(i, j, a[(i, j)]));
                }
            }
        }
        SparseMatrix::try_new_from_triplets(a.nrows(), a.ncols(), &t).expect("sparse")
    }

    /// Random sparse SPD pencil: K = B'B + 0.05 I with ~half of B zero, M = diag + weak coupling.
    fn pencil(n: usize, vals: &[f64]) -> (DMatrix<f64>, DMatrix<f64>) {
        let b = DMatrix::from_fn(n, n, |i, j| {
            let v = vals[(i * n + j) % vals.len()];
            if (i + 2 * j) % 3 == 0 { 0.0 } else { v }
        });
        let k = b.transpose() * &b + DMatrix::identity(n, n) * 0.05;
        let mut m = DMatrix::identity(n, n);
        for i in 0..n {
            m[(i, i)] = 1.0 + vals[(3 * i + 1) % vals.len()].abs();
            if i + 1 < n {
                m[(i, i + 1)] = 0.1 * vals[(5 * i + 2) % vals.len()];
                m[(i + 1, i)] = m[(i, i + 1)];
            }
        }
        (k, m)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(40))]
        #[test]
        fn lanczos_equals_dense(n in 3usize..30, vals in prop::collection::vec(-1.0f64..1.0, 50)) {
            let (kd, md) = pencil(n, &vals);
            let (k, m) = (sparse_from_dense(&kd), sparse_from_dense(&md));
            let nw = n.min(4);
            let opts = EigenOptions { selection: ModeSelection::Lowest(nw), shift: -0.01, ..EigenOptions::default() };
            let sp = solve_generalized(&k, &m, &opts).expect("lanczos");
            let (dv, _) = dense_generalized_eigen(&kd, &md).expect("dense");
            prop_assert_eq!(sp.eigenvalues.len(), nw);
            for i in 0..nw {
                prop_assert!((sp.eigenvalues[i] - dv[i]).abs() <= 1e-8 * dv[n - 1].abs(), "{} vs {}", sp.eigenvalues[i], dv[i]);
                prop_assert!(sp.residuals[i] <= 1e-8);
            }
            // M-orthonormal
            let v = DMatrix::from_fn(n, nw, |r, c| sp.vectors[(r, c)]);
            let g = v.transpose() * &md * &v;
            prop_assert!((g - DMatrix::identity(nw, nw)).amax() < 1e-9);
            // Sturm count at the middle of the spectrum
            let mu = 0.5 * (dv[n / 2] + dv[n / 2 - 1]);
            if dv[n / 2] - dv[n / 2 - 1] > 1e-6 * dv[n - 1] {
                let f = ShiftedPencil::new(&k, &m).expect("pencil").factor(mu, Par::Seq).expect("factor");
                prop_assert_eq!(f.negative_pivots, n / 2);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(30))]
        /// Blocks of 2..4 columns (5..16 wanted pairs), up to the whole space (deflation and the
        /// end of the space), against the dense solver.
        #[test]
        fn block_lanczos_equals_dense(n in 6usize..40, frac in 0.3f64..1.0, vals in prop::collection::vec(-1.0f64..1.0, 50)) {
            let (kd, md) = pencil(n, &vals);
            let (k, m) = (sparse_from_dense(&kd), sparse_from_dense(&md));
            let nw = ((n as f64 * frac) as usize).clamp(5, n.min(16));
            let opts = EigenOptions { selection: ModeSelection::Lowest(nw), shift: -0.01, ..EigenOptions::default() };
            let sp = solve_generalized(&k, &m, &opts).expect("lanczos");
            let (dv, _) = dense_generalized_eigen(&kd, &md).expect("dense");
            prop_assert_eq!(sp.eigenvalues.len(), nw);
            for i in 0..nw {
                prop_assert!((sp.eigenvalues[i] - dv[i]).abs() <= 1e-8 * dv[n - 1].abs(), "{} vs {}", sp.eigenvalues[i], dv[i]);
                prop_assert!(sp.residuals[i] <= 1e-8);
            }
            let v = DMatrix::from_fn(n, nw, |r, c| sp.vectors[(r, c)]);
            let g = v.transpose() * &md * &v;
            prop_assert!((g - DMatrix::identity(nw, nw)).amax() < 1e-9);
        }

        /// Both sparse x dense products against the dense product (1..19 columns: the 8-column
        /// chunks and their remainder).
        #[test]
        fn sparse_products_equal_dense(n in 1usize..30, k in 1usize..20, vals in prop::collection::vec(-1.0f64..1.0, 50)) {
            let (kd, _) = pencil(n, &vals);
            let a = sparse_from_dense(&kd);
            let x = Mat::<f64>::from_fn(n, k, |r, c| vals[(7 * r + 3 * c) % vals.len()]);
            let xd = DMatrix::from_fn(n, k, |r, c| x[(r, c)]);
            let yd = &kd * &xd;
            for y in [sparse_times_dense(a.as_ref(), x.as_ref()), symmetric_times_dense(a.as_ref(), x.as_ref())] {
                for r in 0..n {
                    for c in 0..k {
                        prop_assert!((y[(r, c)] - yd[(r, c)]).abs() <= 1e-12 * (1.0 + yd.amax()));
                    }
                }
            }
        }
    }

    #[test]
    fn clustered_eigenvalues_are_all_found() {
        // diagonal pencil with a triple and a double eigenvalue among the lowest: a block Krylov
        // space of a random start block sees every member of a cluster
        let lam = [4.0, 4.0, 4.0, 9.0, 9.0, 16.0, 25.0, 36.0, 49.0, 64.0, 81.0, 100.0, 121.0, 144.0, 169.0, 196.0, 225.0];
        let n = lam.len();
        let kd = DMatrix::from_fn(n, n, |i, j| if i == j { lam[i] } else { 0.0 });
        let md = DMatrix::identity(n, n);
        let (k, m) = (sparse_from_dense(&kd), sparse_from_dense(&md));
        let r = solve_generalized(&k, &m, &EigenOptions { selection: ModeSelection::Lowest(8), ..EigenOptions::default() })
            .expect("solve");
        for (got, want) in r.eigenvalues.iter().zip(&lam[..8]) {
            assert!((got - want).abs() < 1e-9 * want, "{:?}", r.eigenvalues);
        }
    }

    #[test]
    fn frequency_range_returns_exactly_the_modes_inside() {
        let n = 60;
        // K = diag(lambda_i) in a rotated basis is not needed: diagonal pencil with known eigenvalues
        let lam: Vec<f64> = (0..n).map(|i| (2.0 * std::f64::consts::PI * (10.0 + 5.0 * i as f64)).powi(2)).collect();
        let kd = DMatrix::from_fn(n, n, |i, j| if i == j { 2.0 * lam[i] } else { 0.0 });
        let md = DMatrix::from_fn(n, n, |i, j| if i == j { 2.0 } else { 0.0 });
        let (k, m) = (sparse_from_dense(&kd), sparse_from_dense(&md));
        let opts = EigenOptions {
            selection: ModeSelection::FrequencyRange { f_min_hz: 0.0, f_max_hz: 52.0, max_modes: 100 },
            ..EigenOptions::default()
        };
        let r = solve_generalized(&k, &m, &opts).expect("range");
        let f = r.frequencies_hz();
        assert_eq!(f.len(), 9, "{f:?}"); // 10, 15, ..., 50 Hz
        assert!((f[8] - 50.0).abs() < 1e-9);
        let d = solve_generalized(&k, &m, &EigenOptions { dense_below: 100, ..opts }).expect("dense");
        assert_eq!(d.eigenvalues.len(), 9);
    }

    /// The two-thread subtree solve against faer's own supernodal solve and the residual, on a
    /// 3-D 27-point grid pencil ordered by nested dissection (split forced: the grid is below the
    /// size at which solves use it by default).
    #[test]
    fn subtree_solve_equals_faer_solve() {
        let (nx, ny, nz) = (18usize, 12usize, 10usize);
        let n = nx * ny * nz;
        let id = |i: usize, j: usize, l: usize| (i * ny + j) * nz + l;
        let (mut tk, mut tm) = (Vec::new(), Vec::new());
        for i in 0..nx {
            for j in 0..ny {
                for l in 0..nz {
                    let mut count = 0.0;
                    for (a, b, c) in (0..27).map(|t| (i + t / 9, j + (t / 3) % 3, l + t % 3)) {
                        // neighbours at offsets -1..=1 (shifted by one to stay unsigned)
                        if a == 0 || b == 0 || c == 0 || a > nx || b > ny || c > nz || (a, b, c) == (i + 1, j + 1, l + 1) {
                            continue;
                        }
                        let q = id(a - 1, b - 1, c - 1);
                        tk.push(Triplet::new(id(i, j, l), q, -1.0 - 0.01 * (((q + id(i, j, l)) % 7) as f64)));
                        tm.push(Triplet::new(id(i, j, l), q, 0.01));
                        count += 1.0;
                    }
                    tk.push(Triplet::new(id(i, j, l), id(i, j, l), 1.2 * count + 1.0));
                    tm.push(Triplet::new(id(i, j, l), id(i, j, l), 1.0));
                }
            }
        }
        let k = SparseMatrix::try_new_from_triplets(n, n, &tk).expect("k");
        let m = SparseMatrix::try_new_from_triplets(n, n, &tm).expect("m");
        let coords: Vec<[f64; 3]> = (0..n).map(|p| [(p / (ny * nz)) as f64, ((p / nz) % ny) as f64, (p % nz) as f64]).collect();
        let order = crate::nested_dissection::geometric_nested_dissection(&k, &coords, 16);
        let pencil = ShiftedPencil::with_ordering(&k, &m, Some(&order)).expect("pencil");
        let fac = pencil.factor(0.5, Par::Seq).expect("factor");
        let SymbolicCholeskyRaw::Supernodal(sym) = fac.symbolic.raw() else {
            panic!("expected a supernodal factor");
        };
        let split = SubtreeSplit::new(sym, 0).expect("a nested dissection tree splits");
        let b = Mat::<f64>::from_fn(n, 3, |i, j| ((i * 31 + j * 17) % 23) as f64 - 11.0);
        let (mut xs, mut xf) = (b.clone(), b.clone());
        fac.solve_split(&split, xs.as_mut());
        fac.solve_faer(xf.as_mut());
        let scale = xf.norm_max();
        assert!((&xs - &xf).norm_max() <= 1e-12 * scale, "split {} vs faer", (&xs - &xf).norm_max());
        // residual of (K - 0.5 M) x = b
        let (kx, mx) = (symmetric_times_dense(k.as_ref(), xs.as_ref()), symmetric_times_dense(m.as_ref(), xs.as_ref()));
        let r = &kx - &mx * faer::Scale(0.5) - &b;
        assert!(r.norm_max() <= 1e-12 * b.norm_max() * scale.max(1.0), "residual {}", r.norm_max());
    }

    #[test]
    fn bad_input_is_an_error() {
        let k = SparseMatrix::try_new_from_triplets(2, 2, &[Triplet::new(0, 0, 1.0), Triplet::new(1, 1, 1.0)]).expect("k");
        let m3 = SparseMatrix::try_new_from_triplets(3, 3, &[Triplet::new(0, 0, 1.0)]).expect("m");
        assert!(matches!(solve_generalized(&k, &m3, &EigenOptions::default()), Err(EigenError::Dimension(_))));
        // singular K - sigma M at the eigenvalue itself
        let p = ShiftedPencil::new(&k, &k).expect("pencil");
        assert!(p.factor(1.0, Par::Seq).is_err());
    }
}
