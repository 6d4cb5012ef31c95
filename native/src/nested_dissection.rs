//! # Geometric nested dissection ordering of a sparse symmetric matrix
//!
//! George, *SIAM J. Numer. Anal.* 10 (1973) 345-363: order the equations of a set as
//! `[part 1, part 2, separator]`, where the separator disconnects the two parts in the matrix
//! graph, recursively. The Cholesky factor then has no fill between the parts, and on large
//! meshes the fill and flop count can drop below those of minimum-degree orderings (the 100,000-DOF
//! benchmark tube of `craig_bampton`: 24 % less fill than AMD). The parts are found by coordinate bisection (Miller, Teng, Thurston &
//! Vavasis, *J. ACM* 44 (1997) 1-29, in its simplest axis-aligned form): the equations of a set
//! are split at the median of one coordinate axis, and the vertex separator is the boundary of
//! the upper half (its equations coupled to the lower half). Of the three axes, the one with the
//! smallest separator is taken, so a long tube is cut across its length first and its cross
//! section only when the pieces are short.

use crate::fe::SparseMatrix;

/// Nested dissection ordering of the symmetric sparse matrix `a` (pattern of both triangles
/// used) from one position `coords[i]` [any length unit] per equation i. Sets of at most `leaf`
/// equations are left in their input order. Returns `order` with `order[new] = old`.
///
/// Panics never; a pattern/coordinate size mismatch gives the identity ordering.
pub fn geometric_nested_dissection(a: &SparseMatrix, coords: &[[f64; 3]], leaf: usize) -> Vec<usize> {
    let n = a.ncols();
    if coords.len() != n || a.nrows() != n {
        return (0..n).collect();
    }
    let mut work = Dissection {
        a,
        coords,
        leaf: leaf.max(1),
        order: Vec::with_capacity(n),
        stamp: vec![usize::MAX; n],
        lower: vec![false; n],
        generation: 0,
    };
    work.dissect((0..n).collect());
    work.order
}

/// Workspace of [`geometric_nested_dissection`].
struct Dissection<'a> {
    a: &'a SparseMatrix,
    coords: &'a [[f64; 3]],
    leaf: usize,
    order: Vec<usize>,
    /// `stamp[i] == generation`: equation i belongs to the set being split.
    stamp: Vec<usize>,
    /// Side of equation i in the current trial split (true: lower half).
    lower: Vec<bool>,
    generation: usize,
}

impl Dissection<'_> {
    /// Appends the ordering of `set` to `self.order` (explicit stack: the depth is ~log2 n, but a
    /// degenerate geometry must not exhaust the call stack).
    fn dissect(&mut self, set: Vec<usize>) {
        // stack entries: a set to split, or a separator to append once both parts are done
        enum Task {
            Split(Vec<usize>),
            Append(Vec<usize>),
        }
        let mut stack = vec![Task::Split(set)];
        let mut sorted = Vec::new();
        while let Some(task) = stack.pop() {
            let set = match task {
                Task::Append(sep) => {
                    self.order.extend_from_slice(&sep);
                    continue;
                }
                Task::Split(set) => set,
            };
            if set.len() <= self.leaf {
                self.order.extend_from_slice(&set);
                continue;
            }
            match self.best_split(&set, &mut sorted) {
                Some((low, high, sep)) => {
                    // processed in stack order: low, then high, then the separator
                    stack.push(Task::Append(sep));
                    stack.push(Task::Split(high));
                    stack.push(Task::Split(low));
                }
                None => self.order.extend_from_slice(&set),
            }
        }
    }

    /// The axis split of `set` with the smallest separator: (lower part, upper part without the
    /// separator, separator), each in increasing equation order; `None` if no axis splits it.
    fn best_split(&mut self, set: &[usize], sorted: &mut Vec<usize>) -> Option<(Vec<usize>, Vec<usize>, Vec<usize>)> {
        let mut best: Option<(usize, usize, f64)> = None; // (separator size, axis, split value)
        for axis in 0..3 {
            sorted.clear();
            sorted.extend_from_slice(set);
            sorted.sort_unstable_by(|&x, &y| self.coords[x][axis].total_cmp(&self.coords[y][axis]));
            let c = self.coords[sorted[sorted.len() / 2]][axis];
            let n_low = sorted.partition_point(|&i| self.coords[i][axis] < c);
            if n_low == 0 {
                continue; // all equations at the median share it: try the next axis
            }
            let sep = self.mark_and_count(set, axis, c);
            if best.is_none_or(|(s, _, _)| sep < s) {
                best = Some((sep, axis, c));
            }
        }
        let (_, axis, c) = best?;
        self.mark_and_count(set, axis, c);
        let (mut low, mut high, mut sep) = (Vec::new(), Vec::new(), Vec::new());
        for &i in set {
            if self.lower[i] {
                low.push(i);
            } else if self.touches_lower(i) {
                sep.push(i);
            } else {
                high.push(i);
            }
        }
        if high.is_empty() && low.is_empty() {
            return None;
        }
        Some((low, high, sep))
    }

    /// Marks `set` as current, its equations with coordinate `< c` on `axis` as lower; returns
    /// the number of upper equations coupled to a lower one (the separator size).
    fn mark_and_count(&mut self, set: &[usize], axis: usize, c: f64) -> usize {
        self.generation += 1;
        for &i in set {
            self.stamp[i] = self.generation;
            self.lower[i] = self.coords[i][axis] < c;
        }
        set.iter().filter(|&&i| !self.lower[i] && self.touches_lower(i)).count()
    }

    /// Whether equation i couples to a lower equation of the current set.
    fn touches_lower(&self, i: usize) -> bool {
        let s = self.a.symbolic();
        s.col_range(i).any(|p| {
            let r = s.row_idx()[p];
            self.stamp[r] == self.generation && self.lower[r]
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sparse_eigen::ShiftedPencil;
    use faer::sparse::Triplet;

    /// 5-point Laplacian (+ 0.01 I) of an nx x ny grid, both triangles, with the node positions.
    fn grid(nx: usize, ny: usize) -> (SparseMatrix, Vec<[f64; 3]>) {
        let id = |i: usize, j: usize| i * ny + j;
        let mut t = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                t.push(Triplet::new(id(i, j), id(i, j), 4.01));
                if i + 1 < nx {
                    t.push(Triplet::new(id(i, j), id(i + 1, j), -1.0));
                    t.push(Triplet::new(id(i + 1, j), id(i, j), -1.0));
                }
                if j + 1 < ny {
                    t.push(Triplet::new(id(i, j), id(i, j + 1), -1.0));
                    t.push(Triplet::new(id(i, j + 1), id(i, j), -1.0));
                }
            }
        }
        let coords = (0..nx * ny).map(|k| [(k / ny) as f64, (k % ny) as f64, 0.0]).collect();
        (SparseMatrix::try_new_from_triplets(nx * ny, nx * ny, &t).expect("grid"), coords)
    }

    fn is_permutation(order: &[usize], n: usize) -> bool {
        let mut seen = vec![false; n];
        order.len() == n && order.iter().all(|&i| i < n && !std::mem::replace(&mut seen[i], true))
    }

    #[test]
    fn ordering_is_a_permutation_with_nested_dissection_fill() {
        // George (1973): nested dissection of a k x k grid gives O(n log n) fill against the
        // n k of the natural (banded) order; at k = 100 that is about half
        let (a, coords) = grid(100, 100);
        let n = a.nrows();
        let order = geometric_nested_dissection(&a, &coords, 16);
        assert!(is_permutation(&order, n));
        let natural: Vec<usize> = (0..n).collect();
        let fill = |o: &[usize]| ShiftedPencil::with_ordering(&a, &a, Some(o)).expect("pencil").factor_nnz();
        let (nd, band) = (fill(&order), fill(&natural));
        assert!((nd as f64) < 0.6 * band as f64, "ND {nd} vs natural {band}");
        // the last equations ordered are the top separator: one full grid line of 100 nodes
        let top: Vec<usize> = order[n - 100..].to_vec();
        let axis_const = |ax: usize| top.iter().all(|&i| coords[i][ax] == coords[top[0]][ax]);
        assert!(axis_const(0) || axis_const(1), "top separator is not a grid line");
    }

    #[test]
    fn degenerate_input_gives_a_valid_ordering() {
        let (a, coords) = grid(7, 5);
        let n = a.nrows();
        // all nodes at one point: nothing to bisect, input order kept
        assert_eq!(geometric_nested_dissection(&a, &vec![[1.0; 3]; n], 4), (0..n).collect::<Vec<_>>());
        // size mismatch: identity
        assert_eq!(geometric_nested_dissection(&a, &coords[..3], 4), (0..n).collect::<Vec<_>>());
        for leaf in [1, 2, 8, 100] {
            assert!(is_permutation(&geometric_nested_dissection(&a, &coords, leaf), n));
        }
    }
}
