//! # Two-thread triangular solves with a supernodal `L D L'` factor (subtree parallelism)
//!
//! The solve `L D L' x = b` with a supernodal factor visits the supernodes in elimination order
//! (forward, `L y = b`), scales by `D^-1`, and visits them in reverse (backward, `L' x = z`).
//! Supernodes in disjoint subtrees of the elimination tree touch disjoint rows apart from their
//! common ancestors (George, Heath, Liu & Ng, *SIAM J. Sci. Stat. Comput.* 9 (1988) 327-340;
//! Gupta & Kumar, *Proc. Supercomputing '95*, "subtree-to-subcube" mapping). With a nested
//! dissection ordering the tree splits near its root into two subtrees of similar weight, so two
//! threads can run the forward and backward sweeps of the two halves at once, each reading only
//! its half of the factor; the few top supernodes (the separators above the split) run on one
//! thread. The solves are memory-bound (each reads the whole factor), so this halves the factor
//! traffic per thread. Each thread works on its own copy of the right-hand sides: in the forward
//! sweep the two subtrees subtract their contributions from the rows of the top supernodes, which
//! are merged as `x_top = x_0 + x_1 - x` afterwards; nothing is shared mutably.
//!
//! The arithmetic per supernode is that of faer's own supernodal solve (unit lower triangular
//! solve with the diagonal block, product with the off-diagonal block, scatter), so the result
//! equals faer's single-threaded solve up to the order of the floating-point additions into the
//! top rows.

use faer::sparse::linalg::cholesky::supernodal::{SupernodalLdltRef, SymbolicSupernodalCholesky};
use faer::{Accum, Mat, MatMut, Par};

/// Supernodes of a factor split into two subtree groups that can be solved in parallel and the
/// top supernodes above them.
#[derive(Debug, Clone)]
pub struct SubtreeSplit {
    /// Supernode indices of each group, ascending (children before parents).
    groups: [Vec<usize>; 2],
    /// The remaining supernodes (ancestors of both groups), ascending.
    top: Vec<usize>,
    /// Largest pattern length of a supernode (size of the scatter workspace rows).
    max_pattern: usize,
}

/// The two groups must be within this factor of the mean weight.
const BALANCE: f64 = 1.15;
/// At most this fraction of the factor may end up in the top supernodes.
const MAX_TOP_FRACTION: f64 = 0.25;
/// Factors with fewer stored entries are solved on one thread (the split's copies and the
/// rayon hand-off cost more than half a small solve).
pub const MIN_PARALLEL_FACTOR_NNZ: usize = 1 << 20;

impl SubtreeSplit {
    /// Splits the supernodal elimination tree: starting from the roots, the heaviest subtree is
    /// moved into the top part until the remaining subtrees can be dealt into two groups of
    /// nearly equal factor size (largest first, each to the lighter group). `None` when no
    /// balanced split exists with a small top part, or when the factor has fewer than `min_nnz`
    /// stored entries (use [`MIN_PARALLEL_FACTOR_NNZ`]).
    pub fn new(symbolic: &SymbolicSupernodalCholesky<usize>, min_nnz: usize) -> Option<Self> {
        let ns = symbolic.n_supernodes();
        if symbolic.len_val() < min_nnz || ns < 2 {
            return None;
        }
        let (begin, end) = (symbolic.supernode_begin(), symbolic.supernode_end());
        let mut owner = vec![0usize; symbolic.nrows()];
        for s in 0..ns {
            owner[begin[s]..end[s]].iter_mut().for_each(|o| *o = s);
        }
        // parent supernode: the one holding the first row below the diagonal block
        let mut children: Vec<Vec<usize>> = vec![Vec::new(); ns];
        let mut roots = Vec::new();
        let mut weight = vec![0usize; ns];
        let mut max_pattern = 0;
        for s in 0..ns {
            let sn = symbolic.supernode(s);
            let pattern = sn.pattern();
            let ncols = end[s] - begin[s];
            weight[s] = (ncols + pattern.len()) * ncols;
            max_pattern = max_pattern.max(pattern.len());
            match pattern.iter().min() {
                Some(&r) if owner[r] > s => children[owner[r]].push(s),
                Some(_) => return None, // not a valid elimination tree
                None => roots.push(s),
            }
        }
        // subtree weights (children have smaller indices than their parents)
        let mut subtree = weight.clone();
        for s in 0..ns {
            for &c in &children[s] {
                subtree[s] += subtree[c];
            }
        }
        let total: usize = roots.iter().map(|&r| subtree[r]).sum();
        let mut frontier = roots;
        let mut top = Vec::new();
        let mut top_weight = 0usize;
        loop {
            frontier.sort_unstable_by_key(|&s| std::cmp::Reverse(subtree[s]));
            let mut load = [0usize; 2];
            let mut member = [Vec::new(), Vec::new()];
            for &s in &frontier {
                let g = usize::from(load[1] < load[0]);
                load[g] += subtree[s];
                member[g].push(s);
            }
            let mean = 0.5 * (load[0] + load[1]) as f64;
            if load[1] > 0 && load[0].max(load[1]) as f64 <= BALANCE * mean {
                let mut groups = [Vec::new(), Vec::new()];
                for g in 0..2 {
                    let mut stack = member[g].clone();
                    while let Some(s) = stack.pop() {
                        groups[g].push(s);
                        stack.extend_from_slice(&children[s]);
                    }
                    groups[g].sort_unstable();
                }
                top.sort_unstable();
                return Some(SubtreeSplit { groups, top, max_pattern });
            }
            let heaviest = *frontier.first()?;
            frontier.remove(0);
            top_weight += weight[heaviest];
            if top_weight as f64 > MAX_TOP_FRACTION * total as f64 {
                return None;
            }
            top.push(heaviest);
            frontier.extend_from_slice(&children[heaviest]);
        }
    }

    /// Solves `L D L' X = B` in place for the permuted right-hand sides `x` (rows in the factor's
    /// elimination order), the two subtree groups on two rayon tasks.
    pub fn solve_in_place(&self, factor: SupernodalLdltRef<'_, usize, f64>, mut x: MatMut<'_, f64>) {
        let k = x.ncols();
        // forward sweep L y = b: the groups on their own copies, then the top supernodes
        let copies = self.run_groups(&factor, x.as_ref(), Sweep::Forward);
        let mut tmp = Mat::<f64>::zeros(self.max_pattern, k);
        for (g, copy) in copies.iter().enumerate() {
            self.copy_group_rows(&factor, g, copy, x.as_mut());
        }
        for &s in &self.top {
            let sn = factor.supernode(s);
            let (start, size) = (sn.start(), sn.val().ncols());
            for j in 0..k {
                for i in start..start + size {
                    x[(i, j)] = copies[0][(i, j)] + copies[1][(i, j)] - x[(i, j)];
                }
            }
        }
        drop(copies);
        for &s in &self.top {
            forward(&factor, s, x.as_mut(), tmp.as_mut());
        }
        // z = D^-1 y
        for s in 0..factor.symbolic().n_supernodes() {
            let sn = factor.supernode(s);
            let (start, l) = (sn.start(), sn.val());
            for j in 0..k {
                for c in 0..l.ncols() {
                    x[(start + c, j)] /= l[(c, c)];
                }
            }
        }
        // backward sweep L' x = z: the top supernodes, then the groups on their own copies
        for &s in self.top.iter().rev() {
            backward(&factor, s, x.as_mut(), tmp.as_mut());
        }
        let copies = self.run_groups(&factor, x.as_ref(), Sweep::Backward);
        for (g, copy) in copies.iter().enumerate() {
            self.copy_group_rows(&factor, g, copy, x.as_mut());
        }
    }

    /// Runs one sweep over each group on a copy of `x` (the two groups in parallel).
    fn run_groups(&self, factor: &SupernodalLdltRef<'_, usize, f64>, x: faer::MatRef<'_, f64>, sweep: Sweep) -> [Mat<f64>; 2] {
        let run = |g: usize| {
            let mut copy = x.to_owned();
            let mut tmp = Mat::<f64>::zeros(self.max_pattern, x.ncols());
            match sweep {
                Sweep::Forward => self.groups[g].iter().for_each(|&s| forward(factor, s, copy.as_mut(), tmp.as_mut())),
                Sweep::Backward => self.groups[g].iter().rev().for_each(|&s| backward(factor, s, copy.as_mut(), tmp.as_mut())),
            }
            copy
        };
        let (a, b) = rayon::join(|| run(0), || run(1));
        [a, b]
    }

    /// Copies the rows of group g's supernodes from `src` to `dst`.
    fn copy_group_rows(&self, factor: &SupernodalLdltRef<'_, usize, f64>, g: usize, src: &Mat<f64>, mut dst: MatMut<'_, f64>) {
        for &s in &self.groups[g] {
            let sn = factor.supernode(s);
            let (start, size) = (sn.start(), sn.val().ncols());
            dst.as_mut().subrows_mut(start, size).copy_from(src.as_ref().subrows(start, size));
        }
    }
}

#[derive(Clone, Copy)]
enum Sweep {
    Forward,
    Backward,
}

/// Forward step of supernode s: `x_s = L_ss^-1 x_s`, `x_pattern -= L_ps x_s` (`tmp`: workspace of
/// at least pattern-length rows and x's columns).
fn forward(factor: &SupernodalLdltRef<'_, usize, f64>, s: usize, mut x: MatMut<'_, f64>, tmp: MatMut<'_, f64>) {
    let sn = factor.supernode(s);
    let (start, pattern, l) = (sn.start(), sn.pattern(), sn.val());
    let size = l.ncols();
    let (l_top, l_bot) = l.split_at_row(size);
    let mut tmp = tmp.subrows_mut(0, pattern.len());
    {
        let mut x_s = x.as_mut().subrows_mut(start, size);
        faer::linalg::triangular_solve::solve_unit_lower_triangular_in_place(l_top, x_s.as_mut(), Par::Seq);
        faer::linalg::matmul::matmul(tmp.as_mut(), Accum::Replace, l_bot, x_s.as_ref(), 1.0, Par::Seq);
    }
    for j in 0..x.ncols() {
        for (t, &i) in pattern.iter().enumerate() {
            x[(i, j)] -= tmp[(t, j)];
        }
    }
}

/// Backward step of supernode s: `x_s = L_ss^-T (x_s - L_ps' x_pattern)`.
fn backward(factor: &SupernodalLdltRef<'_, usize, f64>, s: usize, mut x: MatMut<'_, f64>, tmp: MatMut<'_, f64>) {
    let sn = factor.supernode(s);
    let (start, pattern, l) = (sn.start(), sn.pattern(), sn.val());
    let size = l.ncols();
    let (l_top, l_bot) = l.split_at_row(size);
    let mut tmp = tmp.subrows_mut(0, pattern.len());
    for j in 0..x.ncols() {
        for (t, &i) in pattern.iter().enumerate() {
            tmp[(t, j)] = x[(i, j)];
        }
    }
    let mut x_s = x.as_mut().subrows_mut(start, size);
    faer::linalg::matmul::matmul(x_s.as_mut(), Accum::Add, l_bot.transpose(), tmp.as_ref(), -1.0, Par::Seq);
    faer::linalg::triangular_solve::solve_unit_upper_triangular_in_place(l_top.transpose(), x_s, Par::Seq);
}
