//! A necessary condition for a DC operating point: the edges must be able to
//! carry what the current sources inject.
//!
//! At DC, KCL says that the flows μ satisfy E·μ = s (s the current-source
//! injections) with every μ_k in the range of ψ_k. An edge whose ψ is
//! bounded (a Josephson junction, |ψ| ≤ ic; a tanh edge, |ψ| < is) can carry
//! only so much. Contract every element that can carry any current — an
//! edge with unbounded |ψ|, a voltage source — into super-nodes; then for
//! each super-node S the net current the sources inject into S must be
//! carried out of S by the bounded edges that leave it:
//! |Σ_{i∈S} s_i| ≤ Σ_{k ∈ δ(S)} sup|ψ_k|. When this fails there is no DC
//! operating point, whatever the solver does, and the failure names the
//! edges that cannot carry the current.
//!
//! The bound sup|ψ_k| is found by sampling ψ (closed-form families would
//! give it exactly; sampling on a fine grid is within 10⁻⁴ of it for the
//! bounded families here), so the test is used only to explain a failed
//! solve, never to refuse one.

use crate::verify::Topology;
use sncircuit_model::{Circuit, EdgeFn, Term};

/// sup |ψ(v)| over v, or `None` when |ψ| is unbounded (or grows up to the
/// largest tension sampled).
pub fn capacity(f: &EdgeFn) -> Option<f64> {
    if f.traits().unbounded {
        return None;
    }
    let mut sup: f64 = 0.0;
    // A fine uniform grid near the origin (periodic and saturating shapes
    // are resolved there) and a geometric one out to 10⁶ V.
    for j in -2000..=2000 {
        let v = j as f64 * 0.01;
        sup = sup.max(f.eval(v).abs());
    }
    let mut v = 20.0;
    let mut at_1e3 = 0.0;
    while v <= 1e6 {
        let m = f.eval(v).abs().max(f.eval(-v).abs());
        if !m.is_finite() {
            return None;
        }
        sup = sup.max(m);
        if v <= 1e3 {
            at_1e3 = sup;
        }
        v *= 1.05;
    }
    // Still growing between 10³ and 10⁶ V: treat as unbounded.
    if !sup.is_finite() || sup > 1.01 * at_1e3 + 1e-300 {
        return None;
    }
    Some(sup)
}

/// Why there is no DC operating point, when the capacity condition fails.
#[derive(Debug, Clone)]
pub struct Bottleneck {
    /// Nodes of the super-node (names).
    pub nodes: Vec<String>,
    /// Net current the sources inject into it (A).
    pub injected: f64,
    /// Total capacity of the bounded edges leaving it (A).
    pub capacity: f64,
    /// Those edges with their capacities (name, sup|ψ|).
    pub edges: Vec<(String, f64)>,
}

impl std::fmt::Display for Bottleneck {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let nodes = if self.nodes.len() > 6 {
            format!("{}, …", self.nodes[..6].join(", "))
        } else {
            self.nodes.join(", ")
        };
        let edges: Vec<String> = self
            .edges
            .iter()
            .take(6)
            .map(|(n, c)| format!("`{n}` (|ψ| ≤ {c:.4e} A)"))
            .collect();
        if edges.is_empty() {
            write!(
                f,
                "no DC operating point exists: the current sources inject {:.4e} A into {{{nodes}}}, which no edge can carry out (it has no path to ground)",
                self.injected
            )
        } else {
            write!(
                f,
                "no DC operating point exists: the current sources inject {:.4e} A into {{{nodes}}}, but the edges that can carry it out carry at most {:.4e} A in all: {}{}",
                self.injected,
                self.capacity,
                edges.join(", "),
                if self.edges.len() > 6 { ", …" } else { "" }
            )
        }
    }
}

/// The first super-node whose injection exceeds the capacity of its bounded
/// edges; `isrc` holds the current sources' values.
pub fn bottleneck(c: &Circuit, isrc: &[f64]) -> Option<Bottleneck> {
    let names: Vec<String> = c.nodes.iter().map(|n| n.name.clone()).collect();
    let enames: Vec<String> = c.edges.iter().map(|e| e.name.clone()).collect();
    bottleneck_in(&Topology::new(c), &names, &enames, isrc)
}

/// [`bottleneck`] on a solver's copy of the incidence.
pub fn bottleneck_in(
    t: &Topology,
    node_names: &[String],
    edge_names: &[String],
    isrc: &[f64],
) -> Option<Bottleneck> {
    let n = t.nodes;
    let g = n;
    let idx = |t: Term| t.node().unwrap_or(g);
    let mut uf = crate::graph::UnionFind::new(n + 1);
    let caps: Vec<Option<f64>> = t.funcs.iter().map(capacity).collect();
    for (&(a, b), cap) in t.edges.iter().zip(&caps) {
        if cap.is_none() {
            uf.union(idx(a), idx(b));
        }
    }
    for &(p, q) in &t.vsources {
        uf.union(idx(p), idx(q));
    }
    let mut inj = vec![0.0f64; n + 1];
    let mut scale = vec![0.0f64; n + 1];
    for (&(p, q), &v) in t.isources.iter().zip(isrc) {
        // The source's current leaves `pos` and enters `neg`.
        let (p, q) = (uf.find(idx(p)), uf.find(idx(q)));
        inj[p] -= v;
        inj[q] += v;
        scale[p] = scale[p].max(v.abs());
        scale[q] = scale[q].max(v.abs());
    }
    let mut out_cap = vec![0.0f64; n + 1];
    for (&(a, b), cap) in t.edges.iter().zip(&caps) {
        if let Some(cap) = cap {
            let (a, b) = (uf.find(idx(a)), uf.find(idx(b)));
            if a != b {
                out_cap[a] += cap;
                out_cap[b] += cap;
            }
        }
    }
    for r in 0..=n {
        if uf.find(r) != r || inj[r] == 0.0 {
            continue;
        }
        // Relative slack for the sampled capacities and rounding.
        if inj[r].abs() > out_cap[r] * (1.0 + 1e-3) + 1e-12 * scale[r] {
            let mut nodes: Vec<String> = Vec::new();
            for i in 0..n {
                if uf.find(i) == r {
                    nodes.push(node_names[i].clone());
                }
            }
            if uf.find(g) == r {
                nodes.push("0".to_string());
            }
            let mut edges = Vec::new();
            for (k, (&(a, b), cap)) in t.edges.iter().zip(&caps).enumerate() {
                let Some(cap) = *cap else { continue };
                let (a, b) = (uf.find(idx(a)), uf.find(idx(b)));
                if a != b && (a == r || b == r) {
                    edges.push((edge_names[k].clone(), cap));
                }
            }
            return Some(Bottleneck {
                nodes,
                injected: inj[r].abs(),
                capacity: out_cap[r],
                edges,
            });
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circuit(text: &str) -> Circuit {
        let p = sncircuit_netlist::parse_str("t.cir", text, None);
        sncircuit_model::elaborate(&p).circuit.unwrap()
    }

    #[test]
    fn josephson_capacity_is_its_critical_current() {
        let c = circuit("t\n.model j josephson(ic=1 phi=1)\nR1 a 0 j\nI1 0 a 2\n");
        // Sampling at 0.01 V resolves sin's peak to 1 − cos(0.005) ≈ 1.3e-5.
        let cap = capacity(&c.edges[0].func).unwrap();
        assert!((cap - 1.0).abs() < 2e-5, "{cap}");
        let b = bottleneck(&c, &[2.0]).expect("2 A through a 1 A junction");
        assert_eq!(b.edges.len(), 1);
        assert_eq!(b.edges[0].0, "r1");
        assert!((b.injected - 2.0).abs() < 1e-12);
        // 0.9 A fits through it: no bottleneck.
        assert!(bottleneck(&c, &[0.9]).is_none());
    }

    #[test]
    fn unbounded_edges_and_voltage_sources_carry_anything() {
        // A linear edge in parallel with the junction carries the excess.
        let c = circuit("t\n.model j josephson(ic=1 phi=1)\nR1 a 0 j\nR2 a 0 5\nI1 0 a 2\n");
        assert!(bottleneck(&c, &[2.0]).is_none());
        let c = circuit("t\n.model t tanh(is=1 vs=1)\nR1 a b t\nV1 b 0 1\nI1 0 a 0.5\n");
        assert!(bottleneck(&c, &[0.5]).is_none());
        // Two tanh edges in parallel: 1.5 A fits (2 A), 2.5 A does not.
        let c = circuit("t\n.model t tanh(is=1 vs=1)\nR1 a 0 t\nR2 a 0 t\nI1 0 a 1.5\n");
        assert!(bottleneck(&c, &[1.5]).is_none());
        let b = bottleneck(&c, &[2.5]).unwrap();
        assert_eq!(b.edges.len(), 2);
        assert!((b.capacity - 2.0).abs() < 1e-6);
    }
}
