//! Branch currents of voltage sources, from the node potentials and their
//! rates: the one computation behind `op`'s source currents and the
//! transient's `i(vname)` columns and measurements.
//!
//! A voltage source's current is whatever the rest of the network draws
//! from the nodes it holds. Per node, the current leaving through
//! everything but voltage sources is
//!
//! r_p = Σ_edges ±ψ_k(Eᵀy) + Σ_isources ±I_s + C_p·ẏ_p + Σ_q C_pq·(ẏ_p − ẏ_q)
//!
//! (edges from a to b leave a; a current source's current leaves its +
//! node; the grounded capacitance and the floating capacitors carry their
//! charging currents). The voltage sources form a forest over the nodes
//! and ground; walking each tree from its leaves to its root, the source
//! above a subtree delivers that subtree's total r (`distribute`). At DC
//! the rates are zero and this is `op`'s computation; in a transient the
//! rates are the integrator's own discretised ẏ, so the currents are
//! consistent with the step taken.

use crate::system::{source_tree, SourceTree, SystemError};
use sncircuit_model::Circuit;

/// Walks the voltage-source `tree` from its leaves up: `imb` holds, per
/// node, the current leaving it through everything but voltage sources
/// (overwritten: subtree sums); `out[s]` becomes the current source `s`
/// delivers out of its + terminal into the network.
pub(crate) fn distribute(tree: &SourceTree, imb: &mut [f64], out: &mut [f64]) {
    // Children after parents in BFS order: process in reverse.
    for &(s, child, parent, child_is_pos) in tree.iter().rev() {
        // The subtree below `child` needs `imb[child]` delivered into it.
        let need = imb[child];
        out[s] = if child_is_pos { need } else { -need };
        if let Some(p) = parent {
            imb[p] += need;
        }
    }
}

/// The currents through a circuit's voltage sources at a state (potentials
/// and rates), with the source forest built once and scratch kept, so that
/// evaluating at every accepted step of a transient allocates nothing.
#[derive(Debug, Clone)]
pub struct BranchCurrents {
    tree: SourceTree,
    imb: Vec<f64>,
}

impl BranchCurrents {
    /// Prepares the computation for `c` (fails only on a loop of voltage
    /// sources, which no analysis accepts either).
    pub fn new(c: &Circuit) -> Result<BranchCurrents, SystemError> {
        Ok(BranchCurrents {
            tree: source_tree(c)?,
            imb: vec![0.0; c.nodes.len()],
        })
    }

    /// The current through each voltage source of `c` (`out[s]` for
    /// `c.vsources[s]`) in SPICE's sign — positive when it flows into
    /// the positive terminal, through the source, out of the negative one,
    /// so a source delivering power reads negative — at node potentials `y`, node rates
    /// `rates` (ẏ, V/s; zeros at DC) and current-source values `isources`
    /// (`c.isources` order; at DC their `value`s).
    pub fn compute(
        &mut self,
        c: &Circuit,
        y: &[f64],
        rates: &[f64],
        isources: &[f64],
        out: &mut [f64],
    ) {
        let pot = |t: sncircuit_model::Term| t.node().map_or(0.0, |k| y[k]);
        let imb = &mut self.imb;
        for ((r, nd), ydot) in imb.iter_mut().zip(&c.nodes).zip(rates) {
            *r = nd.capacitance * ydot;
        }
        for e in &c.edges {
            let i = e.func.eval(pot(e.a) - pot(e.b));
            if let Some(a) = e.a.node() {
                imb[a] += i;
            }
            if let Some(b) = e.b.node() {
                imb[b] -= i;
            }
        }
        for (s, &v) in c.isources.iter().zip(isources) {
            if let Some(p) = s.pos.node() {
                imb[p] += v;
            }
            if let Some(q) = s.neg.node() {
                imb[q] -= v;
            }
        }
        for k in &c.floating_caps {
            let i = k.capacitance * (rates[k.a] - rates[k.b]);
            imb[k.a] += i;
            imb[k.b] -= i;
        }
        distribute(&self.tree, imb, out);
        for v in out.iter_mut() {
            *v = -*v;
        }
    }
}

/// The SPICE-sign currents through the voltage sources of `c` at its DC
/// state `y` (no capacitor currents; current sources at their values).
pub fn dc_source_currents(c: &Circuit, y: &[f64]) -> Result<Vec<f64>, SystemError> {
    let mut b = BranchCurrents::new(c)?;
    let rates = vec![0.0; c.nodes.len()];
    let isrc: Vec<f64> = c.isources.iter().map(|s| s.value).collect();
    let mut out = vec![0.0; c.vsources.len()];
    b.compute(c, y, &rates, &isrc, &mut out);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circuit(text: &str) -> Circuit {
        let p = sncircuit_netlist::parse_str("t.cir", text, None);
        let e = sncircuit_model::elaborate(&p);
        assert!(!e.has_errors(), "{:?}", e.diagnostics);
        e.circuit.unwrap()
    }

    /// A chain of two sources V2 on top of V1 feeding 1 Ω and 2 Ω, with a
    /// 1 A current source: KCL by hand gives the SPICE-sign currents
    /// exactly (rounding only), and the operating point's own source
    /// currents (the solver's flows, delivered sign) are their negatives
    /// to the Newton tolerance (1e-9 A).
    #[test]
    fn dc_currents_by_hand_and_against_op() {
        let c = circuit("t\nV1 a 0 1\nV2 b a 2\nR1 a 0 1\nR2 b 0 2\nI1 b 0 1\n.end\n");
        let y = [1.0, 3.0];
        let i = dc_source_currents(&c, &y).unwrap();
        // Node b: R2 draws 1.5 A, I1 draws 1 A (from b to ground) → V2
        // delivers 2.5 A: i(v2) = −2.5. V1 delivers R1's 1 A plus V2's 2.5 A.
        assert!((i[1] + 2.5).abs() < 1e-15, "{i:?}");
        assert!((i[0] + 3.5).abs() < 1e-15, "{i:?}");
        let op = crate::op::operating_point(&c, Default::default()).unwrap();
        for (a, b) in i.iter().zip(&op.source_currents) {
            assert!((a + b).abs() < 1e-9, "{a} vs {b}");
        }
    }

    /// The rates enter through the grounded and the floating capacitances:
    /// with ẏ = (2, −1) V/s, C_a = 1 F (the default), C_b = 3 F and 0.5 F
    /// from a to b, V1 holds a and must supply C_a·ẏ_a + 0.5·(ẏ_a − ẏ_b)
    /// = 2 + 1.5 = 3.5 A into a (exact in binary: rounding-free check).
    #[test]
    fn capacitor_currents_from_rates() {
        let c = circuit("t\nV1 a 0 0\nC1 b 0 3\nC2 a b 0.5\nR1 b 0 1e9\n.end\n");
        let mut b = BranchCurrents::new(&c).unwrap();
        let mut out = [0.0];
        b.compute(&c, &[0.0, 0.0], &[2.0, -1.0], &[], &mut out);
        assert!((out[0] + 3.5).abs() < 1e-15, "{out:?}");
    }
}
