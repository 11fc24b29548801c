//! Acceptance: Kirchhoff's current law at every node of the circuit,
//! recomputed from a returned state.
//!
//! Whatever strategy produced a DC state (Newton, a homotopy,
//! pseudo-transient continuation, a sweep predictor or a local relaxation),
//! it is accepted only if this test passes at that state. The test is
//! independent of the solver's own bookkeeping: it starts from the node
//! potentials and the edge flows that would be reported, walks the circuit's
//! incidence (not the solver's reduced system of voltage-source groups and
//! collapsed blocks), and checks at every non-ground node
//!
//! ```text
//! |Σ currents leaving the node| ≤ reltol·max|current at the node| + abstol
//! ```
//!
//! where the currents are the edge flows, the current sources and the
//! currents of the voltage sources recovered from the flows. The edge flows
//! must also agree with the edge functions at the reported tensions: for a
//! voltage-controlled edge μ = ψ(v) exactly as evaluated, for a
//! current-controlled edge (a power law with α < 1, solved in its inverse
//! form) either |μ − ψ(v)| ≤ reltol·|μ| + abstol or |v − ψ⁻¹(μ)| ≤
//! reltol·|v| + vntol, SPICE's two ways of saying a branch is converged.

use crate::newton::Tol;
use sncircuit_model::{Circuit, EdgeFn, Term};

/// The outcome of the test at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize)]
pub struct Kcl {
    /// max over nodes of |Σ i| / (reltol·max|i| + abstol): the test passes
    /// when this is at most 1 (and every number was finite).
    pub worst_normalized: f64,
    /// The node where `worst_normalized` is attained.
    #[serde(skip)]
    pub worst_node: Option<usize>,
    /// max over nodes of |Σ i| (A).
    pub residual_abs: f64,
    /// max over nodes of |Σ i| / max|i at that node| (0 where no current flows).
    pub residual_rel: f64,
    /// max over edges of the normalised branch error (≤ 1 passes).
    pub branch_normalized: f64,
    /// The edge where `branch_normalized` is attained.
    #[serde(skip)]
    pub worst_edge: Option<usize>,
    /// Whether every potential, flow and source current was finite.
    pub finite: bool,
}

impl Kcl {
    /// The outcome for a state with a number that is not finite.
    pub fn failed() -> Kcl {
        Kcl {
            worst_normalized: f64::INFINITY,
            branch_normalized: f64::INFINITY,
            residual_abs: f64::INFINITY,
            residual_rel: f64::INFINITY,
            ..Kcl::default()
        }
    }

    /// Whether the state passes.
    pub fn ok(&self) -> bool {
        self.finite && self.worst_normalized <= 1.0 && self.branch_normalized <= 1.0
    }
}

/// A DC state in circuit terms: what `op` reports.
pub struct DcState<'a> {
    /// Potential of every circuit node (V).
    pub potentials: &'a [f64],
    /// Flow of every circuit edge, from its `a` to its `b` terminal (A).
    pub flows: &'a [f64],
    /// Current delivered by each voltage source out of its + terminal (A).
    pub vsource_currents: &'a [f64],
    /// Value of each current source (A), as currently scaled.
    pub isource_values: &'a [f64],
}

/// The circuit's incidence, kept by a solver so that it can check its
/// states without holding the circuit.
#[derive(Debug, Clone)]
pub struct Topology {
    pub(crate) nodes: usize,
    pub(crate) edges: Vec<(Term, Term)>,
    pub(crate) isources: Vec<(Term, Term)>,
    pub(crate) vsources: Vec<(Term, Term)>,
    pub(crate) funcs: Vec<EdgeFn>,
}

impl Topology {
    pub fn new(c: &Circuit) -> Topology {
        Topology {
            nodes: c.nodes.len(),
            edges: c.edges.iter().map(|e| (e.a, e.b)).collect(),
            isources: c.isources.iter().map(|s| (s.pos, s.neg)).collect(),
            vsources: c.vsources.iter().map(|s| (s.pos, s.neg)).collect(),
            funcs: c.edges.iter().map(|e| e.func.clone()).collect(),
        }
    }
}

/// Checks KCL at every node and every edge's branch equation of a circuit.
pub fn check_circuit(c: &Circuit, tol: &Tol, s: &DcState, cc: &[bool]) -> Kcl {
    check(&Topology::new(c), tol, s, cc)
}

/// Checks KCL at every node and every edge's branch equation.
///
/// `cc[k]` says that edge k is solved in current-controlled form (its flow
/// is ψ(v̂) for an evaluation tension v̂ ≠ v): its branch equation is then
/// checked to the tolerance instead of exactly.
pub fn check(c: &Topology, tol: &Tol, s: &DcState, cc: &[bool]) -> Kcl {
    const E4: f64 = 4.0 * f64::EPSILON;
    let n = c.nodes;
    let mut sum = vec![0.0f64; n];
    let mut big = vec![0.0f64; n];
    // The rounding error of each node's sum (see `System::rounding_floor`).
    let mut floor = vec![0.0f64; n];
    let mut finite = s.potentials.len() == n
        && s.flows.len() == c.edges.len()
        && s.vsource_currents.len() == c.vsources.len()
        && s.isource_values.len() == c.isources.len()
        && s.potentials.iter().all(|v| v.is_finite())
        && s.flows.iter().all(|v| v.is_finite())
        && s.vsource_currents.iter().all(|v| v.is_finite());
    if !finite {
        return Kcl::failed();
    }
    // `i` leaves `from` and enters `to`.
    let mut add = |from: Term, to: Term, i: f64| {
        if let Some(a) = from.node() {
            sum[a] += i;
            big[a] = big[a].max(i.abs());
        }
        if let Some(b) = to.node() {
            sum[b] -= i;
            big[b] = big[b].max(i.abs());
        }
    };
    for (&(a, b), &f) in c.edges.iter().zip(s.flows) {
        add(a, b, f);
    }
    let pot = |t: Term| t.node().map(|i| s.potentials[i]).unwrap_or(0.0);
    let mut spread = vec![0.0f64; n];
    for (k, &(a, b)) in c.edges.iter().enumerate() {
        let mut t = 0.0;
        if !cc.get(k).copied().unwrap_or(false) {
            // A flow computed as ψ(v) from rounded potentials.
            let v = pot(a) - pot(b);
            let d = E4 * (pot(a).abs() + pot(b).abs());
            let f = &c.funcs[k];
            let sp = 0.5 * (f.eval(v + d) - f.eval(v - d)).abs();
            if sp.is_finite() {
                t = sp;
            }
        }
        for x in [a, b] {
            if let Some(i) = x.node() {
                floor[i] += E4 * s.flows[k].abs();
                spread[i] += t;
            }
        }
    }
    for (&(p, q), &i) in c.isources.iter().zip(s.isource_values) {
        add(p, q, i);
    }
    // A voltage source delivers its current out of + into the circuit: it
    // enters the + node from outside, i.e. leaves − towards +.
    for (&(p, q), &i) in c.vsources.iter().zip(s.vsource_currents) {
        add(q, p, i);
        for x in [p, q] {
            if let Some(j) = x.node() {
                floor[j] += E4 * i.abs();
            }
        }
    }
    for k in 0..n {
        floor[k] += spread[k].min(crate::system::SPREAD_CAP * big[k]);
    }
    let mut out = Kcl::default();
    for k in 0..n {
        let r = sum[k].abs();
        let z = r / (tol.reltol * big[k] + tol.abstol + floor[k]);
        if !z.is_finite() {
            finite = false;
        }
        if z > out.worst_normalized || !z.is_finite() && out.worst_node.is_none() {
            out.worst_normalized = if z.is_nan() { f64::INFINITY } else { z };
            out.worst_node = Some(k);
        }
        out.residual_abs = out.residual_abs.max(r);
        if big[k] > 0.0 {
            out.residual_rel = out.residual_rel.max(r / big[k]);
        }
    }
    // Branch equations.
    for (k, &(a, b)) in c.edges.iter().enumerate() {
        let v = pot(a) - pot(b);
        let mu = s.flows[k];
        let f = &c.funcs[k];
        let di = (mu - f.eval(v)).abs() / (tol.reltol * mu.abs() + tol.abstol);
        let z = if di <= 1.0 || !cc.get(k).copied().unwrap_or(false) {
            di
        } else {
            match f.inverse(mu) {
                Some(vi) if vi.is_finite() => {
                    di.min((v - vi).abs() / (tol.reltol * v.abs().max(vi.abs()) + tol.vntol))
                }
                _ => di,
            }
        };
        let z = if z.is_nan() { f64::INFINITY } else { z };
        if z > out.branch_normalized {
            out.branch_normalized = z;
            out.worst_edge = Some(k);
        }
    }
    out.finite = finite;
    out
}
