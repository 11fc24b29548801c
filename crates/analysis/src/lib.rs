//! The paper's theory as computations on a [`Circuit`]: clusters of final
//! potentials, the distance bounds of the distance corollary, and the
//! signed structure of a network (which edges are strictly positive, and
//! whether the strictly positive edges span the graph).

pub mod certify;

use sncircuit_model::{Circuit, Term};
use std::collections::BinaryHeap;

/// A group of nodes whose potentials agree within a tolerance.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Cluster {
    pub nodes: Vec<usize>,
    /// Mean potential of the cluster.
    pub value: f64,
    /// max − min of the potentials in the cluster.
    pub spread: f64,
}

/// Clusters of `values`: sorted, split wherever two consecutive values
/// differ by more than `tol` (single linkage). Returned from the highest
/// value down; nodes inside a cluster in index order.
pub fn clusters(values: &[f64], tol: f64) -> Vec<Cluster> {
    let mut idx: Vec<usize> = (0..values.len()).collect();
    idx.sort_by(|&a, &b| {
        values[b]
            .partial_cmp(&values[a])
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let mut out: Vec<Cluster> = Vec::new();
    let mut cur: Vec<usize> = Vec::new();
    for (k, &i) in idx.iter().enumerate() {
        if k > 0 && (values[idx[k - 1]] - values[i]).abs() > tol {
            out.push(make(values, std::mem::take(&mut cur)));
        }
        cur.push(i);
    }
    if !cur.is_empty() {
        out.push(make(values, cur));
    }
    out
}

fn make(values: &[f64], mut nodes: Vec<usize>) -> Cluster {
    nodes.sort_unstable();
    let (mut lo, mut hi, mut sum) = (f64::INFINITY, f64::NEG_INFINITY, 0.0);
    for &i in &nodes {
        lo = lo.min(values[i]);
        hi = hi.max(values[i]);
        sum += values[i];
    }
    Cluster {
        value: sum / nodes.len() as f64,
        spread: hi - lo,
        nodes,
    }
}

/// Bounds [z_min, z_max] on lim y_i − y_j in a positive network (paper, the
/// distance corollary): z_max is the smallest, over paths from i to j, of the
/// sum of the largest tension each edge can keep at equilibrium in the
/// direction of travel (I_k^R along its orientation, −I_k^L against it), and
/// z_min the largest sum of the smallest ones. Edges whose equilibria are not
/// a bounded interval around 0 are not used. Returns `None` when no path of
/// usable edges joins i and j.
///
/// (The corollary is printed with (−1)^{p_k} I_k^R in both directions, which
/// equals −I_k^L for the symmetric intervals of odd edges; this is the
/// general form.)
pub fn distance_bounds(c: &Circuit, i: usize, j: usize) -> Option<(f64, f64)> {
    let n = c.nodes.len() + 1; // ground = last
    let idx = |t: Term| t.node().unwrap_or(n - 1);
    // Adjacency with (neighbour, upper weight, lower weight) for travel u→w:
    // y_u − y_w ≤ upper, ≥ lower.
    let mut adj: Vec<Vec<(usize, f64, f64)>> = vec![Vec::new(); n];
    for e in &c.edges {
        let Some((l, r)) = e.func.traits().zeros.around_origin() else {
            continue;
        };
        if !(l.is_finite() && r.is_finite()) {
            continue;
        }
        let (a, b) = (idx(e.a), idx(e.b));
        adj[a].push((b, r, l));
        adj[b].push((a, -l, -r));
    }
    let upper = shortest(&adj, i, j, |_, up, _| up)?;
    let lower = shortest(&adj, i, j, |_, _, lo| -lo)?;
    Some((-lower, upper))
}

fn shortest(
    adj: &[Vec<(usize, f64, f64)>],
    s: usize,
    t: usize,
    weight: impl Fn(usize, f64, f64) -> f64,
) -> Option<f64> {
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
            o.0.partial_cmp(&self.0)
                .unwrap_or(std::cmp::Ordering::Equal)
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
        for &(w, up, lo) in &adj[u] {
            let nd = d + weight(u, up, lo).max(0.0);
            if nd < dist[w] {
                dist[w] = nd;
                heap.push(Item(nd, w));
            }
        }
    }
    None
}

/// The signed structure of a network.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SignedStructure {
    /// Every edge is positive (paper, Definition 5).
    pub positive_network: bool,
    /// Every edge is strictly positive.
    pub strictly_positive_network: bool,
    /// Components of the subgraph of strictly positive edges (node lists).
    pub strictly_positive_components: Vec<Vec<usize>>,
    /// Edges that are not positive (the "non-positive" edges).
    pub non_positive_edges: Vec<usize>,
}

/// Classifies the network's edges and finds the components of its strictly
/// positive subgraph G_> (Corollary 2: agreement when G_> spans all nodes).
pub fn signed_structure(c: &Circuit) -> SignedStructure {
    let n = c.nodes.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn find(p: &mut [usize], mut x: usize) -> usize {
        while p[x] != x {
            p[x] = p[p[x]];
            x = p[x];
        }
        x
    }
    let mut non_positive = Vec::new();
    let mut all_pos = true;
    let mut all_strict = true;
    for (k, e) in c.edges.iter().enumerate() {
        let s = e.func.traits().sign;
        if !s.is_positive() {
            all_pos = false;
            non_positive.push(k);
        }
        if !s.is_strictly_positive() {
            all_strict = false;
            continue;
        }
        if let (Some(a), Some(b)) = (e.a.node(), e.b.node()) {
            let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
            if ra != rb {
                parent[ra.max(rb)] = ra.min(rb);
            }
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n {
        let r = find(&mut parent, i);
        groups.entry(r).or_default().push(i);
    }
    SignedStructure {
        positive_network: all_pos,
        strictly_positive_network: all_strict,
        strictly_positive_components: groups.into_values().collect(),
        non_positive_edges: non_positive,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clusters_split_on_gaps() {
        let v = [1.0, 1.0 + 1e-9, -2.0, 5.0, 5.0];
        let c = clusters(&v, 1e-6);
        assert_eq!(c.len(), 3);
        assert_eq!(c[0].nodes, vec![3, 4]);
        assert_eq!(c[1].nodes, vec![0, 1]);
        assert_eq!(c[2].nodes, vec![2]);
        assert!((c[1].spread - 1e-9).abs() < 1e-15);
    }

    #[test]
    fn distance_bounds_of_example1_variant() {
        let text = sncircuit_model::gen::paper_example1(true);
        let p = sncircuit_netlist::parse_str("ex1.cir", &text, None);
        let c = sncircuit_model::elaborate(&p).circuit.unwrap();
        let (v1, v2) = (c.node("v1").unwrap(), c.node("v2").unwrap());
        // One dead-zone edge (d = 1) separates the clusters on the best path.
        assert_eq!(distance_bounds(&c, v1, v2), Some((-1.0, 1.0)));
        let s = signed_structure(&c);
        assert!(s.positive_network && !s.strictly_positive_network);
        assert_eq!(s.strictly_positive_components.len(), 2);
    }
}
