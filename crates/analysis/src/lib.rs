//! The paper's theory as computations on a [`Circuit`]: clusters of final
//! potentials, the distance bounds of Corollary 3, and the
//! signed structure of a network (which edges are strictly positive, and
//! whether the strictly positive edges span the graph).
//!
//! `sncircuit analyze` is built from the modules: [`edge`] classifies each
//! edge (Definitions 3–5, ε on a range, I_k), [`bounds`] computes Corollary 3
//! (and documents the erratum), [`theory`] applies Theorem 1, Corollaries
//! 1–2 and Theorem 2 with Corollaries 5–7 (ψ̄ by the Algorithm 1 sweep of
//! `sncircuit-solve`) and gives the verdict, [`simulate`] checks it against
//! a transient, and [`text`] renders the report.

pub mod bounds;
pub mod certify;
pub mod edge;
pub mod simulate;
pub mod text;
pub mod theory;

pub use theory::{analyze, Config, Report, VerdictKind};

use sncircuit_model::graph::UnionFind;
use sncircuit_model::Circuit;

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
    idx.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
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

/// Bounds [z_min, z_max] on lim y_i − y_j in a positive network
/// (Corollary 3), as shortest paths over difference constraints (see
/// [`bounds`], which also documents the erratum in the printed formula).
/// Each edge contributes the hull [I^L, I^R] of its equilibria; edges whose
/// equilibria are unbounded contribute nothing. `None` when no path of
/// constraining edges joins i and j. The caller checks that the network is
/// positive.
pub fn distance_bounds(c: &Circuit, i: usize, j: usize) -> Option<(f64, f64)> {
    let hulls: Vec<Option<(f64, f64)>> = c
        .edges
        .iter()
        .map(|e| {
            let z = edge::zeros_on_range(e.func.as_ref(), 1e6).0;
            edge::zero_hull(e.func.as_ref(), &z, 1e6)
        })
        .collect();
    bounds::corollary3(c, &hulls, i, j)
}

/// The signed structure of a network.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SignedStructure {
    /// Every edge is positive (paper, Definition 6).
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
    let mut uf = UnionFind::new(n);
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
            uf.union(a, b);
        }
    }
    let mut groups: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
    for i in 0..n {
        groups.entry(uf.find(i)).or_default().push(i);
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
