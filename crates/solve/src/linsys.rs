//! The one small linear-system interface the solvers use: a symmetric
//! sparsity pattern analysed once, then numeric factorisations and solves
//! into reused buffers.
//!
//! Backends (chosen per pattern, see [`Backend`]):
//! - sparse Cholesky LLᵀ (faer, AMD ordering) for symmetric positive definite
//!   Jacobians (monotone edges);
//! - sparse LU with partial pivoting (faer, COLAMD) when LLᵀ meets a
//!   non-positive pivot (negative slopes: indefinite Jacobians);
//! - conjugate gradients preconditioned by a maximum-weight spanning tree
//!   (see `TreePrecond`) for large patterns whose
//!   Cholesky factor would fill in badly (expander-like random graphs); it
//!   falls back to LU if it meets negative curvature.

use crate::graph::UnionFind;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::sparse::linalg::cholesky::{
    factorize_symbolic_cholesky, CholeskySymbolicParams, SymbolicCholesky, SymmetricOrdering,
};
use faer::sparse::linalg::lu::{factorize_symbolic_lu, LuSymbolicParams, NumericLu, SymbolicLu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// A symmetric pattern stored as its lower triangle (with the full diagonal)
/// in compressed sparse columns with sorted row indices.
#[derive(Debug, Clone)]
///
/// The fields are private and written only by [`SymPattern::new`], so every
/// pattern satisfies the invariants faer's unchecked constructors rely on:
/// `col_ptr` has n + 1 nondecreasing entries ending at `row_idx.len()`, and
/// each column's row indices are sorted, distinct, at least the column
/// index (lower triangle, diagonal first) and below n.
pub struct SymPattern {
    n: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    diag: Vec<usize>,
}

impl SymPattern {
    /// Builds the pattern from off-diagonal pairs (any order, duplicates
    /// allowed); every diagonal entry is included.
    pub fn new(n: usize, pairs: &[(usize, usize)]) -> SymPattern {
        let mut cols: Vec<Vec<usize>> = vec![Vec::new(); n];
        for j in 0..n {
            cols[j].push(j);
        }
        for &(a, b) in pairs {
            if a == b {
                continue;
            }
            let (i, j) = if a > b { (a, b) } else { (b, a) };
            cols[j].push(i);
        }
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut diag = Vec::with_capacity(n);
        col_ptr.push(0);
        for (j, c) in cols.iter_mut().enumerate() {
            c.sort_unstable();
            c.dedup();
            diag.push(row_idx.len());
            debug_assert_eq!(c[0], j);
            row_idx.extend_from_slice(c);
            col_ptr.push(row_idx.len());
        }
        SymPattern {
            n,
            col_ptr,
            row_idx,
            diag,
        }
    }

    /// The matrix dimension.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Stored entries (lower triangle and diagonal).
    pub fn nnz(&self) -> usize {
        self.row_idx.len()
    }

    /// faer's view of this pattern (the lower triangle).
    fn symbolic(&self) -> SymbolicSparseColMatRef<'_, usize> {
        // SAFETY: `SymPattern::new` builds n + 1 nondecreasing column
        // pointers ending at row_idx.len(), with sorted, distinct row
        // indices below n in each column; the fields are private and never
        // written elsewhere (see the type's documentation).
        unsafe {
            SymbolicSparseColMatRef::new_unchecked(
                self.n,
                self.n,
                &self.col_ptr,
                None,
                &self.row_idx,
            )
        }
    }

    /// Position of entry (i, j) (either triangle) in the values array.
    pub fn slot(&self, i: usize, j: usize) -> usize {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        if r == c {
            return self.diag[c];
        }
        let lo = self.col_ptr[c];
        let hi = self.col_ptr[c + 1];
        lo + self.row_idx[lo..hi]
            .binary_search(&r)
            .expect("entry in pattern")
    }

    /// Position of diagonal entry (j, j) in the values array.
    pub fn diag_slot(&self, j: usize) -> usize {
        self.diag[j]
    }

    /// y = A x for the symmetric matrix with these lower-triangle values.
    pub fn matvec(&self, values: &[f64], x: &[f64], y: &mut [f64]) {
        y.iter_mut().for_each(|v| *v = 0.0);
        for j in 0..self.n {
            let xj = x[j];
            let mut acc = 0.0;
            for p in self.col_ptr[j]..self.col_ptr[j + 1] {
                let i = self.row_idx[p];
                let a = values[p];
                if i == j {
                    acc += a * xj;
                } else {
                    acc += a * x[i];
                    y[i] += a * xj;
                }
            }
            y[j] += acc;
        }
    }
}

/// Which algorithm solves the systems.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Backend {
    Cholesky,
    Lu,
    Cg,
}

/// How to pick the backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// Cholesky unless its factor would be much denser than the matrix, then CG.
    #[default]
    Auto,
    Direct,
    Iterative,
}

#[derive(Debug, Clone, thiserror::Error)]
pub enum LinError {
    #[error(
        "the Jacobian is singular (pivot {index} of {n}); a part of the circuit may be floating"
    )]
    Singular { index: usize, n: usize },
    #[error("the linear solver ran out of memory: {0}")]
    Memory(String),
    #[error(
        "the iterative solver did not converge ({iters} iterations, relative residual {resid:.2e})"
    )]
    NoConvergence { iters: usize, resid: f64 },
    #[error("the linear solver holds no factorisation to solve with")]
    NotFactored,
}

/// Counters for reports and benchmarks.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct LinStats {
    pub factorizations: usize,
    pub solves: usize,
    pub cg_iterations: usize,
    /// Entries of the Cholesky factor (0 if not analysed).
    pub factor_nnz: usize,
}

struct Lu {
    symbolic: SymbolicLu<usize>,
    numeric: NumericLu<usize, f64>,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// For each lower value: its positions in the full matrix.
    map: Vec<(usize, usize)>,
    values: Vec<f64>,
    factor_mem: MemBuffer,
    solve_mem: MemBuffer,
}

struct Chol {
    symbolic: SymbolicCholesky<usize>,
    l_values: Vec<f64>,
    factor_mem: MemBuffer,
    solve_mem: MemBuffer,
}

/// A reusable factorisation of matrices with one fixed pattern.
pub struct LinSolver {
    pattern: std::sync::Arc<SymPattern>,
    chol: Option<Chol>,
    lu: Option<Lu>,
    backend: Backend,
    /// The factorisation `solve` uses: `None` until `factor` succeeds, and
    /// again after a failed `factor` or [`LinSolver::mark_unfactored`]; LU
    /// where Cholesky or CG met a matrix they cannot take.
    current: Option<Backend>,
    tree: TreePrecond,
    /// Factorisations since the forest was last chosen.
    tree_age: usize,
    /// CG iterations of the first solve on a freshly chosen forest.
    tree_base: Option<usize>,
    /// A solve took much longer than on the fresh forest: choose again.
    tree_stale: bool,
    cg_values: Vec<f64>,
    work: Vec<f64>,
    pub stats: LinStats,
}

/// The spanning forest is chosen again (a sort of all entries) after this
/// many factorisations; in between only its values are refactored, unless a
/// CG solve needs more than TREE_SLOWER times (plus 4) the iterations it
/// took on the fresh forest.
const TREE_REUSE: usize = 8;
const TREE_SLOWER: f64 = 1.5;

/// `Auto` uses CG when the Cholesky factor would have more than FILL_LIMIT
/// times the matrix's entries and at least FILL_MIN entries (measured on
/// random power-law graphs: at 10⁴ nodes, fill 68, one numeric Cholesky
/// costs as much as ~10 tree-preconditioned CG solves), or more than
/// FACTOR_LIMIT entries in any case.
const FILL_LIMIT: f64 = 20.0;
const FILL_MIN: usize = 500_000;
const FACTOR_LIMIT: usize = 30_000_000;

impl LinSolver {
    pub fn new(
        pattern: std::sync::Arc<SymPattern>,
        choice: BackendChoice,
    ) -> Result<LinSolver, LinError> {
        let mut s = LinSolver {
            pattern,
            chol: None,
            lu: None,
            backend: Backend::Cholesky,
            current: None,
            tree: TreePrecond::default(),
            tree_age: 0,
            tree_base: None,
            tree_stale: false,
            cg_values: Vec::new(),
            work: Vec::new(),
            stats: LinStats::default(),
        };
        if choice == BackendChoice::Iterative {
            s.backend = Backend::Cg;
            return Ok(s);
        }
        let p = &s.pattern;
        let symbolic = factorize_symbolic_cholesky(
            p.symbolic(),
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| LinError::Memory(format!("{e:?}")))?;
        let len = symbolic.len_val();
        s.stats.factor_nnz = len;
        if choice == BackendChoice::Auto
            && (len as f64 > FILL_LIMIT * p.nnz() as f64 && len > FILL_MIN || len > FACTOR_LIMIT)
        {
            s.backend = Backend::Cg;
            return Ok(s);
        }
        let factor_mem = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|_| LinError::Memory("Cholesky workspace".into()))?;
        let solve_mem = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq))
            .map_err(|_| LinError::Memory("solve workspace".into()))?;
        s.chol = Some(Chol {
            l_values: vec![0.0; len],
            symbolic,
            factor_mem,
            solve_mem,
        });
        Ok(s)
    }

    pub fn pattern(&self) -> &SymPattern {
        &self.pattern
    }

    /// Whether solving with an old factorisation saves work over a fresh
    /// one: true for the direct backends, false for CG (its cost is the
    /// iterations, whichever matrix they run on).
    pub fn reuse_pays(&self) -> bool {
        self.backend != Backend::Cg
    }

    /// The backend of the factorisation `solve` uses, if there is one.
    pub fn current_backend(&self) -> Option<Backend> {
        self.current
    }

    /// Whether a factorisation is held for `solve`.
    pub fn is_factored(&self) -> bool {
        self.current.is_some()
    }

    /// Drops the factorisation (the caller's matrix changed): `solve`
    /// fails until the next successful `factor`. The numeric data and the
    /// symbolic analysis are kept for reuse.
    pub fn mark_unfactored(&mut self) {
        self.current = None;
    }

    fn build_lu(&mut self) -> Result<(), LinError> {
        let p = &*self.pattern;
        let n = p.n;
        // Full pattern: count entries per column.
        let mut cols: Vec<Vec<(usize, usize, bool)>> = vec![Vec::new(); n]; // (row, lower value index, is_transpose)
        for j in 0..n {
            for q in p.col_ptr[j]..p.col_ptr[j + 1] {
                let i = p.row_idx[q];
                cols[j].push((i, q, false));
                if i != j {
                    cols[i].push((j, q, true));
                }
            }
        }
        let mut col_ptr = vec![0usize];
        let mut row_idx = Vec::new();
        let mut map = vec![(usize::MAX, usize::MAX); p.nnz()];
        for c in cols.iter_mut() {
            c.sort_unstable_by_key(|e| e.0);
            for &(i, q, t) in c.iter() {
                let pos = row_idx.len();
                row_idx.push(i);
                if t {
                    map[q].1 = pos;
                } else {
                    map[q].0 = pos;
                }
            }
            col_ptr.push(row_idx.len());
        }
        // SAFETY: col_ptr starts at 0 and grows by each column's length up
        // to row_idx.len(); each column's rows are sorted above (distinct:
        // the symmetric pattern has each (i, j) once) and below n.
        let sym = unsafe { SymbolicSparseColMatRef::new_unchecked(n, n, &col_ptr, None, &row_idx) };
        let symbolic = factorize_symbolic_lu(sym, LuSymbolicParams::default())
            .map_err(|e| LinError::Memory(format!("{e:?}")))?;
        let factor_mem = MemBuffer::try_new(
            symbolic.factorize_numeric_lu_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|_| LinError::Memory("LU workspace".into()))?;
        let solve_mem = MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(1, Par::Seq))
            .map_err(|_| LinError::Memory("LU solve workspace".into()))?;
        let nnz = row_idx.len();
        self.lu = Some(Lu {
            symbolic,
            numeric: NumericLu::new(),
            col_ptr,
            row_idx,
            map,
            values: vec![0.0; nnz],
            factor_mem,
            solve_mem,
        });
        Ok(())
    }

    fn factor_lu(&mut self, values: &[f64]) -> Result<(), LinError> {
        if self.lu.is_none() {
            self.build_lu()?;
        }
        let n = self.pattern.n;
        let lu = self.lu.as_mut().unwrap();
        for (q, &(a, b)) in lu.map.iter().enumerate() {
            lu.values[a] = values[q];
            if b != usize::MAX {
                lu.values[b] = values[q];
            }
        }
        let mat = SparseColMatRef::new(
            // SAFETY: the full pattern `build_lu` made (and checked the
            // invariants of there); `Lu`'s fields are never written since.
            unsafe { SymbolicSparseColMatRef::new_unchecked(n, n, &lu.col_ptr, None, &lu.row_idx) },
            &lu.values,
        );
        lu.symbolic
            .factorize_numeric_lu(
                &mut lu.numeric,
                mat,
                Par::Seq,
                MemStack::new(&mut lu.factor_mem),
                Default::default(),
            )
            .map_err(|_| LinError::Singular { index: 0, n })?;
        self.current = Some(Backend::Lu);
        Ok(())
    }

    /// Numeric factorisation of the matrix with these lower-triangle values.
    /// On failure no factorisation is held ([`LinSolver::is_factored`]).
    pub fn factor(&mut self, values: &[f64]) -> Result<(), LinError> {
        debug_assert_eq!(values.len(), self.pattern.nnz());
        self.stats.factorizations += 1;
        self.current = None;
        if self.backend == Backend::Cg {
            self.cg_values.clear();
            self.cg_values.extend_from_slice(values);
            let reuse = self.tree_age < TREE_REUSE && !self.tree_stale;
            let ok = if reuse && self.tree.refresh(&self.pattern, values) {
                self.tree_age += 1;
                true
            } else {
                self.tree_age = 1;
                self.tree_base = None;
                self.tree_stale = false;
                self.tree.build(&self.pattern, values)
            };
            if !ok {
                // Not a symmetric M-matrix (negative slopes): solve directly.
                return self.factor_lu(values);
            }
            self.current = Some(Backend::Cg);
            return Ok(());
        }
        if let Some(ch) = self.chol.as_mut() {
            let mat = SparseColMatRef::new(self.pattern.symbolic(), values);
            let r = ch.symbolic.factorize_numeric_llt(
                &mut ch.l_values,
                mat,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut ch.factor_mem),
                Default::default(),
            );
            if r.is_ok() {
                self.current = Some(Backend::Cholesky);
                return Ok(());
            }
        }
        self.factor_lu(values)
    }

    /// Solves A x = rhs in place with the last factorisation.
    pub fn solve(&mut self, rhs: &mut [f64]) -> Result<(), LinError> {
        self.stats.solves += 1;
        let n = self.pattern.n;
        let Some(current) = self.current else {
            return Err(LinError::NotFactored);
        };
        match current {
            Backend::Cholesky => {
                let ch = self.chol.as_mut().expect("factored");
                let llt = faer::sparse::linalg::cholesky::LltRef::new(&ch.symbolic, &ch.l_values);
                llt.solve_in_place_with_conj(
                    Conj::No,
                    MatMut::from_column_major_slice_mut(rhs, n, 1),
                    Par::Seq,
                    MemStack::new(&mut ch.solve_mem),
                );
            }
            Backend::Lu => {
                let lu = self.lu.as_mut().expect("factored");
                // SAFETY (a safe function with a precondition): `current` is
                // LU only after `factorize_numeric_lu` succeeded on
                // `lu.numeric` with the matrix of `lu.symbolic`'s pattern.
                let r = faer::sparse::linalg::lu::LuRef::new_unchecked(&lu.symbolic, &lu.numeric);
                r.solve_in_place_with_conj(
                    Conj::No,
                    MatMut::from_column_major_slice_mut(rhs, n, 1),
                    Par::Seq,
                    MemStack::new(&mut lu.solve_mem),
                );
            }
            Backend::Cg => return self.cg(rhs),
        }
        if rhs.iter().any(|v| !v.is_finite()) {
            return Err(LinError::Singular { index: 0, n });
        }
        Ok(())
    }

    fn cg(&mut self, rhs: &mut [f64]) -> Result<(), LinError> {
        let p = self.pattern.clone();
        let n = p.n;
        self.work.resize(4 * n, 0.0);
        let (x, rest) = self.work.split_at_mut(n);
        let (r, rest) = rest.split_at_mut(n);
        let (z, q) = rest.split_at_mut(n);
        let bnorm = rhs.iter().map(|v| v * v).sum::<f64>().sqrt();
        if bnorm == 0.0 {
            return Ok(());
        }
        x.iter_mut().for_each(|v| *v = 0.0);
        r.copy_from_slice(rhs);
        z.copy_from_slice(r);
        self.tree.apply(z);
        let mut dir = z.to_vec();
        let mut rz: f64 = r.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
        let tol = 1e-13 * bnorm;
        let maxit = (2 * n).clamp(200, 20_000);
        let mut it = 0;
        loop {
            p.matvec(&self.cg_values, &dir, q);
            let pq: f64 = dir.iter().zip(q.iter()).map(|(a, b)| a * b).sum();
            if !(pq > 0.0) {
                // Negative curvature: the matrix is not SPD here; solve directly.
                self.stats.cg_iterations += it;
                let vals = self.cg_values.clone();
                self.factor_lu(&vals)?;
                return self.solve(rhs);
            }
            let alpha = rz / pq;
            let mut rn = 0.0;
            for i in 0..n {
                x[i] += alpha * dir[i];
                r[i] -= alpha * q[i];
                rn += r[i] * r[i];
            }
            it += 1;
            if rn.sqrt() <= tol {
                break;
            }
            if it >= maxit {
                log::debug!(
                    "  cg: no convergence after {it} iterations, rel residual {:.2e}",
                    rn.sqrt() / bnorm
                );
                self.stats.cg_iterations += it;
                // Retries must not reuse this forest.
                self.tree_stale = true;
                return Err(LinError::NoConvergence {
                    iters: it,
                    resid: rn.sqrt() / bnorm,
                });
            }
            z.copy_from_slice(r);
            self.tree.apply(z);
            let rz_new: f64 = r.iter().zip(z.iter()).map(|(a, b)| a * b).sum();
            let beta = rz_new / rz;
            rz = rz_new;
            for i in 0..n {
                dir[i] = z[i] + beta * dir[i];
            }
        }
        self.stats.cg_iterations += it;
        match self.tree_base {
            None => self.tree_base = Some(it),
            Some(b) => {
                if it as f64 > TREE_SLOWER * b as f64 + 4.0 {
                    self.tree_stale = true;
                }
            }
        }
        log::debug!("  cg: {it} iterations");
        rhs.copy_from_slice(x);
        Ok(())
    }
}

/// Spanning-tree preconditioner (support-graph preconditioning, Vaidya):
/// M = the maximum-weight spanning forest of the matrix's graph, with the
/// matrix's own diagonal. M is factored exactly in O(n) by eliminating the
/// forest from its leaves (no fill). It captures the stiffest edges, whose
/// conductances (power laws near zero tension) vary over many decades and
/// defeat diagonal scaling.
#[derive(Debug, Clone, Default)]
struct TreePrecond {
    /// Elimination order: every node after its children.
    order: Vec<usize>,
    parent: Vec<usize>,
    /// Off-diagonal value to the parent (M_{i,parent}).
    up: Vec<f64>,
    /// Pattern slot of M_{i,parent} (usize::MAX at roots).
    up_slot: Vec<usize>,
    /// Pivots.
    d: Vec<f64>,
    /// Whether `order`/`parent`/`up_slot` describe a forest of this pattern.
    has_topology: bool,
    // Buffers of the full build, kept between builds.
    col_of: Vec<u32>,
    keyed: Vec<(u64, u32)>,
    adj_start: Vec<usize>,
    fill: Vec<usize>,
    adj: Vec<(usize, usize)>,
    seen: Vec<bool>,
    /// Slots of the forest's edges, in the order Kruskal took them.
    tree_slots: Vec<usize>,
}

impl TreePrecond {
    /// Checks that the matrix is a symmetric M-matrix with a positive
    /// diagonal, and loads its diagonal into `d`.
    fn load_diagonal(&mut self, p: &SymPattern, values: &[f64]) -> bool {
        let n = p.n;
        self.d.clear();
        self.d.resize(n, 0.0);
        for j in 0..n {
            for q in p.col_ptr[j]..p.col_ptr[j + 1] {
                let i = p.row_idx[q];
                let v = values[q];
                if i == j {
                    self.d[j] = v;
                } else if v > 0.0 {
                    return false;
                }
            }
        }
        self.d.iter().all(|d| *d > 0.0)
    }

    /// Factors M on the current forest: eliminates leaves into parents.
    fn eliminate(&mut self, values: &[f64]) -> bool {
        for &i in &self.order {
            let q = self.up_slot[i];
            self.up[i] = if q == usize::MAX { 0.0 } else { values[q] };
        }
        for &i in self.order.iter().rev() {
            let pi = self.parent[i];
            if pi != usize::MAX {
                let l = self.up[i] / self.d[i];
                self.d[pi] -= l * self.up[i];
            }
            if !(self.d[i] > 0.0) {
                return false;
            }
        }
        true
    }

    /// Refactors M for new values on the forest of the last `build`
    /// (O(n + nnz), no sort); false if that is not possible.
    fn refresh(&mut self, p: &SymPattern, values: &[f64]) -> bool {
        self.has_topology && self.load_diagonal(p, values) && self.eliminate(values)
    }

    /// Builds and factors M; false if the matrix is not a symmetric M-matrix
    /// with positive pivots.
    fn build(&mut self, p: &SymPattern, values: &[f64]) -> bool {
        let n = p.n;
        self.has_topology = false;
        if !self.load_diagonal(p, values) {
            return false;
        }
        if self.col_of.len() != p.nnz() {
            self.col_of = vec![0; p.nnz()];
            for j in 0..n {
                for q in p.col_ptr[j]..p.col_ptr[j + 1] {
                    self.col_of[q] = j as u32;
                }
            }
        }
        // Off-diagonal slots by decreasing weight −value (positive floats
        // order like their bit patterns).
        self.keyed.clear();
        for j in 0..n {
            for q in p.col_ptr[j]..p.col_ptr[j + 1] {
                let v = values[q];
                if p.row_idx[q] != j && v < 0.0 {
                    self.keyed.push(((-v).to_bits(), q as u32));
                }
            }
        }
        self.keyed
            .sort_unstable_by_key(|&(w, q)| (std::cmp::Reverse(w), q));
        // Kruskal: an edge joins the forest when its ends are apart. Which
        // root the union keeps does not change which edges are taken.
        let mut uf = UnionFind::new(n);
        self.adj_start.clear();
        self.adj_start.resize(n + 1, 0);
        self.tree_slots.clear();
        for &(_, q) in &self.keyed {
            let q = q as usize;
            let (a, b) = (p.row_idx[q], self.col_of[q] as usize);
            if uf.union(a, b) {
                self.tree_slots.push(q);
                self.adj_start[a + 1] += 1;
                self.adj_start[b + 1] += 1;
            }
        }
        for i in 0..n {
            self.adj_start[i + 1] += self.adj_start[i];
        }
        self.fill.clear();
        self.fill.extend_from_slice(&self.adj_start);
        self.adj.clear();
        self.adj.resize(self.adj_start[n], (0, 0));
        for &q in &self.tree_slots {
            let (a, b) = (p.row_idx[q], self.col_of[q] as usize);
            self.adj[self.fill[a]] = (b, q);
            self.fill[a] += 1;
            self.adj[self.fill[b]] = (a, q);
            self.fill[b] += 1;
        }
        // BFS order from each root; eliminate in reverse (leaves first).
        self.parent.clear();
        self.parent.resize(n, usize::MAX);
        self.up_slot.clear();
        self.up_slot.resize(n, usize::MAX);
        self.up.clear();
        self.up.resize(n, 0.0);
        self.seen.clear();
        self.seen.resize(n, false);
        self.order.clear();
        for r in 0..n {
            if self.seen[r] {
                continue;
            }
            self.seen[r] = true;
            let start = self.order.len();
            self.order.push(r);
            let mut h = start;
            while h < self.order.len() {
                let u = self.order[h];
                h += 1;
                for &(v, q) in &self.adj[self.adj_start[u]..self.adj_start[u + 1]] {
                    if !self.seen[v] {
                        self.seen[v] = true;
                        self.parent[v] = u;
                        self.up_slot[v] = q;
                        self.order.push(v);
                    }
                }
            }
        }
        self.has_topology = self.eliminate(values);
        self.has_topology
    }

    /// z ← M⁻¹ z.
    fn apply(&self, z: &mut [f64]) {
        // Forward: eliminate children into parents.
        for &i in self.order.iter().rev() {
            let pi = self.parent[i];
            if pi != usize::MAX {
                z[pi] -= self.up[i] / self.d[i] * z[i];
            }
        }
        // Back substitution from the roots.
        for &i in &self.order {
            let pi = self.parent[i];
            z[i] = if pi != usize::MAX {
                (z[i] - self.up[i] * z[pi]) / self.d[i]
            } else {
                z[i] / self.d[i]
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    fn laplacian_path(n: usize, shift: f64) -> (Arc<SymPattern>, Vec<f64>) {
        let pairs: Vec<(usize, usize)> = (0..n - 1).map(|i| (i, i + 1)).collect();
        let p = Arc::new(SymPattern::new(n, &pairs));
        let mut v = vec![0.0; p.nnz()];
        for &(a, b) in &pairs {
            v[p.slot(a, a)] += 1.0;
            v[p.slot(b, b)] += 1.0;
            v[p.slot(a, b)] -= 1.0;
        }
        v[p.slot(0, 0)] += shift;
        (p, v)
    }

    /// max |A x − b|.
    fn residual(p: &SymPattern, v: &[f64], x: &[f64], b: &[f64]) -> f64 {
        let mut ax = vec![0.0; p.n];
        p.matvec(v, x, &mut ax);
        ax.iter()
            .zip(b)
            .map(|(a, c)| (a - c).abs())
            .fold(0.0, f64::max)
    }

    /// On a path the spanning forest is the whole graph, so the tree
    /// preconditioner is the matrix itself and CG converges in one
    /// iteration, but only if the forest's values are those of the matrix
    /// being solved. Refactoring a second matrix on the kept forest (no new
    /// sort) must pick up its values: a stale preconditioner would need
    /// several iterations.
    #[test]
    fn kept_forest_is_refactored_with_new_values() {
        let n = 40;
        let (p, v1) = laplacian_path(n, 1.0);
        // The same path with other conductances, and a larger shift.
        let mut v2 = vec![0.0; p.nnz()];
        for a in 0..n - 1 {
            let g = 1.0 + 0.5 * ((a as f64) * 0.7).sin().abs();
            v2[p.slot(a, a)] += g;
            v2[p.slot(a + 1, a + 1)] += g;
            v2[p.slot(a, a + 1)] -= g;
        }
        v2[p.slot(0, 0)] += 3.0;
        let mut s = LinSolver::new(p.clone(), BackendChoice::Iterative).unwrap();
        let b: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).cos()).collect();
        for v in [&v1, &v2, &v1] {
            s.factor(v).unwrap();
            assert_eq!(s.current_backend(), Some(Backend::Cg));
            let before = s.stats.cg_iterations;
            let mut x = b.clone();
            s.solve(&mut x).unwrap();
            assert_eq!(s.stats.cg_iterations - before, 1);
            let err = residual(&p, v, &x, &b);
            assert!(err < 1e-12, "residual {err}");
        }
        // The second and third factorisations reused the forest.
        assert_eq!(s.tree_age, 3);
    }

    /// The solver says whether it holds a factorisation: not before the
    /// first `factor` nor after `mark_unfactored`, and `solve` refuses then
    /// instead of using stale factors.
    #[test]
    fn factorisation_state_is_tracked() {
        let n = 6;
        let (p, v) = laplacian_path(n, 1.0);
        for choice in [BackendChoice::Direct, BackendChoice::Iterative] {
            let mut s = LinSolver::new(p.clone(), choice).unwrap();
            let mut x = vec![1.0; n];
            assert!(!s.is_factored());
            assert!(matches!(s.solve(&mut x), Err(LinError::NotFactored)));
            s.factor(&v).unwrap();
            assert!(s.is_factored());
            s.solve(&mut x).unwrap();
            s.mark_unfactored();
            assert!(!s.is_factored() && s.current_backend().is_none());
            assert!(matches!(s.solve(&mut x), Err(LinError::NotFactored)));
            s.factor(&v).unwrap();
            assert!(s.is_factored());
        }
    }

    #[test]
    fn backends_agree() {
        let n = 50;
        let (p, v) = laplacian_path(n, 1.0);
        let b: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let mut sols = Vec::new();
        for choice in [BackendChoice::Direct, BackendChoice::Iterative] {
            let mut s = LinSolver::new(p.clone(), choice).unwrap();
            s.factor(&v).unwrap();
            let mut x = b.clone();
            s.solve(&mut x).unwrap();
            let err = residual(&p, &v, &x, &b);
            assert!(err < 1e-9, "{choice:?}: residual {err}");
            sols.push(x);
        }
        // Indefinite: negative diagonal shift forces LU.
        let (p, mut v) = laplacian_path(n, 1.0);
        let d = p.slot(10, 10);
        v[d] = -3.0;
        let mut s = LinSolver::new(p.clone(), BackendChoice::Direct).unwrap();
        s.factor(&v).unwrap();
        assert_eq!(s.current_backend(), Some(Backend::Lu));
        let mut x = b.clone();
        s.solve(&mut x).unwrap();
        let err = residual(&p, &v, &x, &b);
        assert!(err < 1e-9, "LU residual {err}");
    }
}
