//! Corollary 3: bounds on lim y_i − y_j in a positive network, as shortest
//! paths over difference constraints.
//!
//! At the limit every tension lies in its edge's equilibria, ζ_k ∈ I_k ⊂
//! [I_k^L, I_k^R] (Theorem 1). An edge k from a to b therefore gives the two
//! difference constraints y_a − y_b ≤ I_k^R and y_b − y_a ≤ −I_k^L. Summing
//! along a path from i to j bounds y_i − y_j above; the best bound is the
//! shortest path with length I_k^R for an edge traversed along its
//! orientation and −I_k^L against it (all lengths ≥ 0, so Dijkstra). The
//! lower bound is minus the shortest path from j to i.
//!
//! **Erratum.** The paper prints z_max = min Σ (−1)^{p_k} I_k^R and
//! z_min = max Σ (−1)^{p_k} I_k^L, i.e. −I_k^R (−I_k^L) for an edge traversed
//! against its orientation. Against the orientation the constraint is
//! y_b − y_a ≤ −I_k^L (and ≥ −I_k^R): the roles of I^L and I^R swap, they do
//! not just change sign. For Example 1's pair (v2, v1), the direct path is e1
//! (v1 → v2, dead zone, I_1 = [−1, 1]) against its orientation; the printed
//! formula gives z_min ≥ −I^L = 1 and z_max ≤ −I^R = −1, the empty interval
//! [1, −1], while the correct bound is [−I^R, −I^L] = [−1, 1].
//! [`printed_bounds`] evaluates the printed formula (over simple paths, small
//! graphs only) so the tests can show it.

use sncircuit_model::{Circuit, Term};
use std::collections::BinaryHeap;

/// Node index of a terminal, ground as the last index.
fn idx(c: &Circuit, t: Term) -> usize {
    t.node().unwrap_or(c.nodes.len())
}

/// Adjacency for the constraints: (neighbour, length) for travel u → w,
/// meaning y_u − y_w ≤ length.
fn constraint_graph(c: &Circuit, hulls: &[Option<(f64, f64)>]) -> Vec<Vec<(usize, f64)>> {
    let n = c.nodes.len() + 1;
    let mut adj: Vec<Vec<(usize, f64)>> = vec![Vec::new(); n];
    for (e, h) in c.edges.iter().zip(hulls) {
        let Some((l, r)) = *h else { continue };
        if !(l.is_finite() && r.is_finite()) {
            continue;
        }
        let (a, b) = (idx(c, e.a), idx(c, e.b));
        adj[a].push((b, r.max(0.0)));
        adj[b].push((a, (-l).max(0.0)));
    }
    adj
}

fn dijkstra(adj: &[Vec<(usize, f64)>], s: usize, t: usize) -> Option<f64> {
    #[derive(PartialEq)]
    struct Item(f64, usize);
    impl Eq for Item {}
    impl PartialOrd for Item {
        fn partial_cmp(&self, o: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(o))
        }
    }
    impl Ord for Item {
        fn cmp(&self, o: &Self) -> std::cmp::Ordering {
            o.0.total_cmp(&self.0)
        }
    }
    let mut dist = vec![f64::INFINITY; adj.len()];
    dist[s] = 0.0;
    let mut heap = BinaryHeap::from([Item(0.0, s)]);
    while let Some(Item(d, u)) = heap.pop() {
        if d > dist[u] {
            continue;
        }
        if u == t {
            return Some(d);
        }
        for &(w, len) in &adj[u] {
            let nd = d + len;
            if nd < dist[w] {
                dist[w] = nd;
                heap.push(Item(nd, w));
            }
        }
    }
    None
}

/// [z_min, z_max] for lim y_i − y_j, given each edge's hull [I^L, I^R]
/// (`None`: unbounded equilibria, the edge gives no constraint). `None` when
/// no path of constraining edges joins i and j. Node indices as in
/// `c.nodes`; `c.nodes.len()` is ground.
pub fn corollary3(
    c: &Circuit,
    hulls: &[Option<(f64, f64)>],
    i: usize,
    j: usize,
) -> Option<(f64, f64)> {
    let adj = constraint_graph(c, hulls);
    let up = dijkstra(&adj, i, j)?;
    let down = dijkstra(&adj, j, i)?;
    Some((-down + 0.0, up))
}

/// The formula as printed in the paper (z_max = min over simple paths of
/// Σ (−1)^{p_k} I_k^R, z_min = max of Σ (−1)^{p_k} I_k^L), by enumerating
/// simple paths. Only for small graphs: `None` when the search would take
/// more than 10^6 steps or no path exists. For the erratum's worked example and its test.
pub fn printed_bounds(
    c: &Circuit,
    hulls: &[Option<(f64, f64)>],
    i: usize,
    j: usize,
) -> Option<(f64, f64)> {
    let n = c.nodes.len() + 1;
    // (neighbour, sign (−1)^{p_k}, I^L, I^R)
    let mut adj: Vec<Vec<(usize, f64, f64, f64)>> = vec![Vec::new(); n];
    for (e, h) in c.edges.iter().zip(hulls) {
        let Some((l, r)) = *h else { continue };
        let (a, b) = (idx(c, e.a), idx(c, e.b));
        adj[a].push((b, 1.0, l, r));
        adj[b].push((a, -1.0, l, r));
    }
    let mut best = (f64::NEG_INFINITY, f64::INFINITY);
    let mut seen = vec![false; n];
    let mut paths = 0usize;
    #[allow(clippy::too_many_arguments)]
    fn dfs(
        adj: &[Vec<(usize, f64, f64, f64)>],
        u: usize,
        t: usize,
        lo: f64,
        hi: f64,
        seen: &mut [bool],
        best: &mut (f64, f64),
        paths: &mut usize,
    ) -> bool {
        // Every call counts, dead ends too: a dense graph cannot make this hang.
        *paths += 1;
        if *paths > 1_000_000 {
            return false;
        }
        if u == t {
            best.0 = best.0.max(lo);
            best.1 = best.1.min(hi);
            return true;
        }
        seen[u] = true;
        for &(w, s, l, r) in &adj[u] {
            if !seen[w] && !dfs(adj, w, t, lo + s * l, hi + s * r, seen, best, paths) {
                seen[u] = false;
                return false;
            }
        }
        seen[u] = false;
        true
    }
    let complete = dfs(&adj, i, j, 0.0, 0.0, &mut seen, &mut best, &mut paths);
    (complete && best.1.is_finite()).then_some(best)
}
