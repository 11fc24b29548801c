//! Local relaxation: nodal Gauss–Seidel on the unknowns the device-current
//! test left unsettled, with blocks of unknowns joined by stiff
//! current-controlled edges moved as one. It finishes DC Newton runs where
//! the Newton linearisation is poor, without a factorisation.

use super::converge::residual_ok;
use super::{evaluate, Edges, Extra, State, Tol, Work};
use crate::system::System;

/// Scalar solves `relax` may spend per unsettled unknown before it gives up.
const RELAX_BUDGET: usize = 16;
/// The largest block of unknowns joined by stiff edges `relax` moves as one.
const RELAX_BLOCK: usize = 32;

/// Local relaxation of the edges the device-current test left unsettled,
/// once the Newton step is small and the residual within tolerance: the
/// unknown at the less busy end of each such edge gets the potential that
/// zeroes its KCL with its neighbours held, every edge at it evaluated at its
/// node tension (a monotone scalar equation). Unknowns joined by stiff edges
/// (a current-controlled edge near zero tension whose slope dwarfs the rest
/// at one of its ends: Gauss–Seidel would crawl across it) are moved as a
/// block: a common shift zeroes the block's total KCL, the stiff edges' currents
/// follow from KCL down their spanning tree, and their tensions from ψ⁻¹.
/// A neighbour whose KCL the moves push past half its tolerance is relaxed
/// in turn. This is exact where the Newton linearisation is poor (a series
/// chain whose tension crosses zero, or a current-controlled edge that
/// Newton brings down at rate 1 − α) and costs O(degree) per unknown, no
/// factorisation. Returns whether the relaxed state meets every test: no
/// unknown moved by more than `reltol·|x| + vntol`, and the residual, with
/// exact currents at the relaxed unknowns, is within tolerance everywhere.
/// Otherwise the state is restored.
pub(super) fn relax(
    sys: &System,
    edges: &Edges,
    st: &mut State,
    extra: &Extra,
    tol: &Tol,
    w: &mut Work,
) -> bool {
    if w.unsettled.is_empty() || w.unsettled.iter().any(|&(_, end)| end.is_none()) {
        return false;
    }
    let adj = w.adj.take().unwrap_or_else(|| sys.var_edges());
    let save = (st.x.clone(), st.vhat.clone());
    let mut ok = Relax {
        sys,
        edges,
        tol,
        start: &adj.0,
        list: &adj.1,
        x0: &save.0,
    }
    .run(st, w);
    w.adj = Some(adj);
    // The step test, over every move (block shifts are bracketed by it; the
    // moves along a block's tree are not).
    ok = ok
        && st
            .x
            .iter()
            .zip(&save.0)
            .all(|(x, x0)| (x - x0).abs() <= tol.reltol * x0.abs() + tol.vntol);
    if ok {
        ok = evaluate(sys, edges, st, extra, w).is_none() && residual_ok(tol, edges, w, &st.vhat);
    }
    log::debug!("  relaxation: converged {ok}");
    if !ok {
        st.x = save.0;
        st.vhat = save.1;
        let _ = evaluate(sys, edges, st, extra, w);
    }
    ok
}

struct Relax<'a> {
    sys: &'a System,
    edges: &'a Edges,
    tol: &'a Tol,
    start: &'a [u32],
    list: &'a [u32],
    /// The unknowns before relaxation (the step test's origin).
    x0: &'a [f64],
}

impl Relax<'_> {
    fn inc(&self, v: usize) -> &[u32] {
        &self.list[self.start[v] as usize..self.start[v + 1] as usize]
    }

    /// +1 when unknown v is edge e's a-end (its current leaves v), else −1.
    fn sign(&self, e: usize, v: usize) -> f64 {
        if self.sys.edge_vars(e).0 == Some(v) {
            1.0
        } else {
            -1.0
        }
    }

    fn rtol(&self, w: &Work, v: usize) -> f64 {
        self.tol.abstol + self.tol.reltol * w.scale[v] + w.floor[v]
    }

    /// Sets edge e's current to i and its node tension and v̂ to v, keeping
    /// the residuals of both ends in step.
    fn set_edge(&self, st: &mut State, w: &mut Work, e: usize, v: f64, i: f64) {
        let di = i - w.i[e];
        let (a, b) = self.sys.edge_vars(e);
        if let Some(a) = a {
            w.r[a] += di;
        }
        if let Some(b) = b {
            w.r[b] -= di;
        }
        w.v[e] = v;
        w.i[e] = i;
        st.vhat[e] = v;
    }

    /// Unknown v and those joined to it by stiff edges, in BFS order with the
    /// tree edge to each one's parent; None when the block is too large or
    /// a stiff edge closes a loop in it.
    fn block(&self, w: &Work, v: usize) -> Option<Vec<(usize, Option<usize>)>> {
        let gsum = |u: usize| -> f64 { self.inc(u).iter().map(|&e| w.g[e as usize]).sum() };
        let mut out = vec![(v, None)];
        let mut head = 0;
        while head < out.len() {
            let (u, pe) = out[head];
            head += 1;
            let gu = gsum(u);
            for &e in self.inc(u) {
                let e = e as usize;
                if Some(e) == pe || !self.edges.cc[e] {
                    continue;
                }
                let (a, b) = self.sys.edge_vars(e);
                let Some(o) = (if a == Some(u) { b } else { a }) else {
                    continue;
                };
                let g = w.g[e];
                if g < STIFF * (gu - g).min(gsum(o) - g) {
                    continue;
                }
                if out.iter().any(|&(x, _)| x == o) || out.len() == RELAX_BLOCK {
                    return None;
                }
                out.push((o, Some(e)));
            }
        }
        Some(out)
    }

    fn run(&self, st: &mut State, w: &mut Work) -> bool {
        let mut queue: std::collections::VecDeque<usize> =
            w.unsettled.iter().filter_map(|&(_, end)| end).collect();
        let mut queued: std::collections::HashSet<usize> = queue.iter().copied().collect();
        let mut visited = std::collections::HashSet::new();
        let mut budget = RELAX_BUDGET * queue.len() + 64;
        while let Some(v) = queue.pop_front() {
            queued.remove(&v);
            if visited.contains(&v) && w.r[v].abs() <= 1e-3 * self.rtol(w, v) {
                continue;
            }
            if budget == 0 {
                log::debug!("  relax: budget spent at unknown {v}");
                return false;
            }
            budget -= 1;
            let Some(block) = self.block(w, v) else {
                log::debug!("  relax: no block at unknown {v}");
                return false;
            };
            if !self.relax_block(st, w, &block, &mut visited) {
                return false;
            }
            // Neighbours (and the block itself) whose KCL the moves upset.
            for &(u, _) in &block {
                for &e in self.inc(u) {
                    let (a, b) = self.sys.edge_vars(e as usize);
                    for o in [a, b].into_iter().flatten() {
                        let lim = if block.iter().any(|&(x, _)| x == o) {
                            1e-3
                        } else {
                            0.5
                        };
                        if w.r[o].abs() > lim * self.rtol(w, o) && queued.insert(o) {
                            queue.push_back(o);
                        }
                    }
                }
            }
        }
        true
    }

    fn relax_block(
        &self,
        st: &mut State,
        w: &mut Work,
        block: &[(usize, Option<usize>)],
        visited: &mut std::collections::HashSet<usize>,
    ) -> bool {
        let inb = |o: usize| block.iter().any(|&(x, _)| x == o);
        let tree = |e: usize| block.iter().any(|&(_, pe)| pe == Some(e));
        if block.iter().any(|&(u, _)| {
            self.inc(u)
                .iter()
                .any(|&e| !self.edges.monotone[e as usize])
        }) {
            return false;
        }
        // Every other edge at the block at its node tension.
        for &(u, _) in block {
            if visited.insert(u) {
                for &e in self.inc(u) {
                    let e = e as usize;
                    if !tree(e) && st.vhat[e] != w.v[e] {
                        self.set_edge(st, w, e, w.v[e], self.edges.value(e, w.v[e]));
                    }
                }
            }
        }
        let ftol = 1e-3
            * block
                .iter()
                .map(|&(u, _)| self.rtol(w, u))
                .fold(f64::INFINITY, f64::min);
        // The edges leaving the block, with the sign of their current out of
        // it: they carry the common shift.
        let bnd: Vec<(usize, f64)> = block
            .iter()
            .flat_map(|&(u, _)| self.inc(u).iter().map(move |&e| (e as usize, u)))
            .filter(|&(e, u)| {
                let (a, b) = self.sys.edge_vars(e);
                let o = if a == Some(u) { b } else { a };
                !o.is_some_and(inb)
            })
            .map(|(e, u)| (e, self.sign(e, u)))
            .collect();
        for _pass in 0..4 {
            // (1) A common shift zeroes the block's total KCL.
            let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
            for &(u, _) in block {
                let dmax = self.tol.reltol * self.x0[u].abs() + self.tol.vntol;
                let off = st.x[u] - self.x0[u];
                lo = lo.max(-dmax - off);
                hi = hi.min(dmax - off);
            }
            if !(lo < 0.0 && hi > 0.0) {
                return false;
            }
            let total: f64 = block.iter().map(|&(u, _)| w.r[u]).sum();
            let f = |d: f64| -> (f64, f64) {
                let (mut fv, mut fp) = (total, 0.0);
                for &(e, s) in &bnd {
                    let (i, g) = self.edges.eval(e, w.v[e] + s * d);
                    fv += s * (i - w.i[e]);
                    fp += g;
                }
                (fv, fp)
            };
            let Some(d) = scalar_root(f, ftol, lo, hi) else {
                log::debug!(
                    "  relax: no shift of block at unknown {} within the step tolerance",
                    block[0].0
                );
                return false;
            };
            for &(u, _) in block {
                st.x[u] += d;
            }
            for &(e, s) in &bnd {
                let nv = w.v[e] + s * d;
                self.set_edge(st, w, e, nv, self.edges.value(e, nv));
            }
            // (2) The stiff edges' currents from KCL, leaves first.
            for &(u, pe) in block.iter().rev() {
                let Some(e) = pe else { continue };
                let s = self.sign(e, u);
                let i = w.i[e] - s * w.r[u];
                let Some(vh) = self.edges.inverse(e, i).filter(|x| x.is_finite()) else {
                    return false;
                };
                let v = w.v[e];
                self.set_edge(st, w, e, v, i);
                st.vhat[e] = vh;
            }
            // (3) Potentials along the tree so that each stiff edge's node
            // tension is its ψ⁻¹(i); the other edges follow at node tension.
            for &(u, pe) in block {
                let Some(pe) = pe else { continue };
                let du = self.sign(pe, u) * (st.vhat[pe] - w.v[pe]);
                if du == 0.0 {
                    continue;
                }
                st.x[u] += du;
                for &e in self.inc(u) {
                    let e = e as usize;
                    let nv = w.v[e] + self.sign(e, u) * du;
                    if tree(e) {
                        w.v[e] = nv;
                    } else {
                        self.set_edge(st, w, e, nv, self.edges.value(e, nv));
                    }
                }
            }
            if block.iter().all(|&(u, _)| w.r[u].abs() <= ftol) {
                break;
            }
        }
        true
    }
}

/// A current-controlled edge is stiff when its slope is this many times the
/// rest at one of its ends.
const STIFF: f64 = 10.0;

/// The root of a nondecreasing f (value, slope) in [lo, hi] ∋ 0, to
/// |f| ≤ ftol: Newton from 0, safeguarded by bisection.
fn scalar_root(f: impl Fn(f64) -> (f64, f64), ftol: f64, mut lo: f64, mut hi: f64) -> Option<f64> {
    let span = hi.abs().max(lo.abs());
    if !(f(lo).0 <= 0.0 && f(hi).0 >= 0.0) {
        return None;
    }
    let mut d = 0.0;
    for _ in 0..100 {
        let (fv, fp) = f(d);
        if !fv.is_finite() {
            return None;
        }
        if fv.abs() <= ftol {
            return Some(d);
        }
        if fv < 0.0 {
            lo = d;
        } else {
            hi = d;
        }
        let n = d - fv / fp;
        d = if fp > 0.0 && n > lo && n < hi {
            n
        } else {
            0.5 * (lo + hi)
        };
        if hi - lo <= 4.0 * f64::EPSILON * d.abs().max(span) {
            return Some(d);
        }
    }
    None
}
