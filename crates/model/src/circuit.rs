//! The elaborated circuit: node index, edges with compiled edge functions,
//! sources, capacitances, initial conditions, analyses and options.

use crate::family::{EdgeFn, Family};
use sncircuit_netlist::Span;
use std::collections::HashMap;

/// One end of an element: ground or a node index.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Term {
    Ground,
    Node(usize),
}

impl Term {
    pub fn node(self) -> Option<usize> {
        match self {
            Term::Ground => None,
            Term::Node(i) => Some(i),
        }
    }
}

/// A non-ground node: a grounded capacitor.
#[derive(Debug, Clone)]
pub struct Node {
    pub name: String,
    /// Capacitance to ground in farads (1 F unless a `C` card says otherwise).
    pub capacitance: f64,
    /// Whether a `C` card set the capacitance.
    pub cap_explicit: bool,
    /// Initial condition from `.ic` or a capacitor's `ic=`.
    pub ic: Option<f64>,
}

/// Where an edge came from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum EdgeOrigin {
    /// `R name a b value`.
    Resistor,
    /// `R name a b MODEL`.
    Model(String),
    /// `B name a b I=...`; `recognised` when mapped onto a closed-form family.
    Behavioural { recognised: bool },
}

/// An edge k: the tension is `v = y(a) − y(b)` and the current ψ(v) flows
/// from `a` to `b` through the edge.
#[derive(Debug, Clone)]
pub struct Edge {
    pub name: String,
    pub a: Term,
    pub b: Term,
    pub func: EdgeFn,
    pub origin: EdgeOrigin,
    pub span: Span,
}

/// An independent DC source between `pos` and `neg`. For a voltage source,
/// y(pos) − y(neg) = value. For a current source (SPICE convention), the
/// current `value` flows from `pos` through the source to `neg`: it leaves
/// node `pos` and enters node `neg`.
#[derive(Debug, Clone)]
pub struct Source {
    pub name: String,
    pub pos: Term,
    pub neg: Term,
    pub value: f64,
    pub span: Span,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    Voltage,
    Current,
}

/// An analysis requested by a card.
#[derive(Debug, Clone, PartialEq)]
pub enum Analysis {
    Op,
    /// `.dc NAME start stop step`: sweeps an existing source.
    Dc {
        source: String,
        kind: SourceKind,
        index: usize,
        start: f64,
        stop: f64,
        step: f64,
    },
    /// `.tran tstep tstop [tstart [tmax]] [uic]`.
    Tran {
        tstep: f64,
        tstop: f64,
        tstart: f64,
        tmax: Option<f64>,
        uic: bool,
    },
}

/// Solver options with SPICE meanings and defaults (`.options`).
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Options {
    /// Relative tolerance (SPICE default 1e-3).
    pub reltol: f64,
    /// Absolute current tolerance in amperes (1e-12).
    pub abstol: f64,
    /// Absolute voltage tolerance in volts (1e-6).
    pub vntol: f64,
    /// Minimum conductance used for regularisation and pinning (1e-12).
    pub gmin: f64,
    /// DC iteration limit (100).
    pub itl1: usize,
    /// Transient iteration limit per time point (10).
    pub itl4: usize,
    /// Transient truncation-error overestimation factor (7).
    pub trtol: f64,
    /// SPICE's charge tolerance (1e-14). Accepted and exported for
    /// compatibility; sncircuit's truncation-error control is in volts
    /// (reltol·|y| + vntol per node).
    pub chgtol: f64,
    /// sncircuit: transient stops when a potential exceeds this bound (1e9).
    pub divergence: f64,
    /// sncircuit: clusters are nodes whose final potentials agree within
    /// this tolerance (absolute, in volts) (1e-6).
    pub cluster_tol: f64,
    /// Smallest transient step, in seconds; 0 means SPICE's rule,
    /// 1e-11·tmax (ngspice's delmin).
    pub delmin: f64,
    /// sncircuit: most transient steps (accepted + rejected) a run may
    /// attempt; 0 means max(10⁶, 10·tstop/tmax).
    pub maxsteps: u64,
    /// The transient integration method (`.options method=`; TR-BDF2).
    pub method: Method,
}

/// The transient integration method (`.options method=trbdf2|gear`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// TR-BDF2 with γ = 2 − √2 (Bank et al. 1985): a trapezoidal stage to
    /// t + γh, then BDF2 over (t, t + γh, t + h). One-step, L-stable, local
    /// error constant 0.040 (the default).
    #[default]
    TrBdf2,
    /// SPICE's Gear-2: variable-step BDF2 (error constant 2/9) started with
    /// backward Euler.
    Gear,
}

impl Default for Options {
    fn default() -> Options {
        Options {
            reltol: 1e-3,
            abstol: 1e-12,
            vntol: 1e-6,
            gmin: 1e-12,
            itl1: 100,
            itl4: 10,
            trtol: 7.0,
            chgtol: 1e-14,
            divergence: 1e9,
            cluster_tol: 1e-6,
            delmin: 0.0,
            maxsteps: 0,
            method: Method::TrBdf2,
        }
    }
}

/// A connected component of the graph of edges and voltage sources.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Component {
    pub nodes: Vec<usize>,
    /// Whether the component has a DC path (edge or voltage source) to ground.
    pub grounded: bool,
}

/// A capacitor between two nodes (not to ground): the paper's model has
/// only grounded capacitors; the transient handles it through a capacitance
/// matrix (see `sncircuit-solve`'s transient).
#[derive(Debug, Clone)]
pub struct FloatingCap {
    pub name: String,
    pub a: usize,
    pub b: usize,
    /// Farads.
    pub capacitance: f64,
    pub span: Span,
}

/// A time-dependent waveform on source `index` of `kind`
/// (`Circuit::vsources` or `Circuit::isources`). The source's `value` is its
/// DC value (what `op` and `.dc` use); the transient follows the waveform.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceWave {
    pub kind: SourceKind,
    pub index: usize,
    pub wave: crate::waveform::Waveform,
}

#[derive(Debug, Clone, Default)]
pub struct Circuit {
    pub title: String,
    pub nodes: Vec<Node>,
    pub node_index: HashMap<String, usize>,
    pub edges: Vec<Edge>,
    pub vsources: Vec<Source>,
    pub isources: Vec<Source>,
    pub analyses: Vec<Analysis>,
    pub options: Options,
    /// Waveforms of time-dependent sources (PULSE, SIN, EXP, PWL).
    pub waves: Vec<SourceWave>,
    /// Capacitors between two nodes.
    pub floating_caps: Vec<FloatingCap>,
    /// Node voltages and voltage-source currents named by `.save`/`.print`
    /// (in card order, without repeats): the default output columns.
    pub saves: Vec<crate::measure::Probe>,
    /// `.meas tran` cards.
    pub measures: Vec<crate::measure::Measure>,
}

impl Circuit {
    pub fn node(&self, name: &str) -> Option<usize> {
        let l = name.to_ascii_lowercase();
        if l == "0" || l == "gnd" {
            return None;
        }
        self.node_index.get(&l).copied()
    }

    /// Resolves a terminal name (`0`/`gnd` is ground).
    pub fn term(&self, name: &str) -> Option<Term> {
        let l = name.to_ascii_lowercase();
        if l == "0" || l == "gnd" {
            return Some(Term::Ground);
        }
        self.node_index.get(&l).map(|&i| Term::Node(i))
    }

    pub fn term_name(&self, t: Term) -> &str {
        match t {
            Term::Ground => "0",
            Term::Node(i) => &self.nodes[i].name,
        }
    }

    pub fn edge(&self, name: &str) -> Option<usize> {
        let l = name.to_ascii_lowercase();
        self.edges.iter().position(|e| e.name == l)
    }

    /// Adds a node (or returns the existing one).
    pub fn add_node(&mut self, name: &str) -> usize {
        let l = name.to_ascii_lowercase();
        if let Some(&i) = self.node_index.get(&l) {
            return i;
        }
        let i = self.nodes.len();
        self.nodes.push(Node {
            name: l.clone(),
            capacitance: 1.0,
            cap_explicit: false,
            ic: None,
        });
        self.node_index.insert(l, i);
        i
    }

    /// Counts of edges per family.
    pub fn family_counts(&self) -> Vec<(Family, usize)> {
        let mut m: std::collections::BTreeMap<Family, usize> = Default::default();
        for e in &self.edges {
            *m.entry(e.func.family()).or_default() += 1;
        }
        m.into_iter().collect()
    }

    /// Connected components through edges and voltage sources (current
    /// sources do not conduct at DC). Nodes with no element at all form
    /// singleton components.
    pub fn components(&self) -> Vec<Component> {
        let n = self.nodes.len();
        // Ground is vertex n.
        let mut uf = crate::graph::UnionFind::new(n + 1);
        let idx = |t: Term| t.node().unwrap_or(n);
        let pairs = self
            .edges
            .iter()
            .map(|e| (e.a, e.b))
            .chain(self.vsources.iter().map(|s| (s.pos, s.neg)));
        for (a, b) in pairs {
            uf.union(idx(a), idx(b));
        }
        let ground_root = uf.find(n);
        let mut by_root: std::collections::BTreeMap<usize, Vec<usize>> = Default::default();
        for i in 0..n {
            by_root.entry(uf.find(i)).or_default().push(i);
        }
        let mut out: Vec<Component> = by_root
            .into_iter()
            .map(|(r, nodes)| Component {
                nodes,
                grounded: r == ground_root,
            })
            .collect();
        out.sort_by_key(|c| c.nodes[0]);
        out
    }

    /// A copy without the named edges (Theorem 2 needs the subnetwork
    /// without the non-positive edge).
    pub fn without_edges(&self, names: &[String]) -> Result<Circuit, String> {
        let mut c = self.clone();
        for n in names {
            // Exact name, or the name without its element letter (`e14` for `Re14`).
            let l = n.to_ascii_lowercase();
            let k = c.edge(n).or_else(|| {
                let hits: Vec<usize> = c
                    .edges
                    .iter()
                    .enumerate()
                    .filter(|(_, e)| e.name.get(1..) == Some(l.as_str()))
                    .map(|(k, _)| k)
                    .collect();
                (hits.len() == 1).then(|| hits[0])
            });
            let Some(k) = k else {
                let known: Vec<&str> = self.edges.iter().map(|e| e.name.as_str()).collect();
                return Err(
                    match sncircuit_netlist::suggest(&n.to_ascii_lowercase(), &known) {
                        Some(s) => format!("no edge named `{n}` (did you mean `{s}`?)"),
                        None => format!("no edge named `{n}`"),
                    },
                );
            };
            c.edges.remove(k);
        }
        Ok(c)
    }

    /// A copy whose sources hold their waveforms' values at time `t` (for
    /// a transient's initial operating point, which SPICE computes with the
    /// waveforms at t = 0, not with the DC values). `tstep`/`tstop` fill the
    /// waveforms' defaults.
    pub fn sources_at(&self, t: f64, tstep: f64, tstop: f64) -> Circuit {
        let mut c = self.clone();
        for w in &self.waves {
            let v = w.wave.resolve(tstep, tstop).value(t);
            let list = match w.kind {
                SourceKind::Voltage => &mut c.vsources,
                SourceKind::Current => &mut c.isources,
            };
            if let Some(s) = list.get_mut(w.index) {
                s.value = v;
            }
        }
        c
    }

    /// Whether the deck stays inside the paper's model (every node a
    /// grounded capacitor with C > 0, edges ψ with ψ(0) = 0, constant
    /// sources), and if not, why. The theory's verdicts (sign classes,
    /// Theorems 1–2, the clusters of Corollaries 1–7) hold only inside it.
    pub fn in_paper_model(&self) -> Result<(), String> {
        if let Some(k) = self.floating_caps.first() {
            let more = self.floating_caps.len() - 1;
            return Err(format!(
                "capacitor `{}` is between nodes `{}` and `{}`{}: the paper's capacitors are grounded",
                k.name,
                self.nodes[k.a].name,
                self.nodes[k.b].name,
                if more > 0 {
                    format!(" (and {more} more)")
                } else {
                    String::new()
                }
            ));
        }
        if let Some(w) = self.waves.first() {
            let list = match w.kind {
                SourceKind::Voltage => &self.vsources,
                SourceKind::Current => &self.isources,
            };
            let name = list.get(w.index).map_or("?", |s| s.name.as_str());
            let more = self.waves.len() - 1;
            return Err(format!(
                "source `{name}` is time-dependent ({}){}: the paper's networks have constant inputs",
                w.wave.keyword().to_ascii_uppercase(),
                if more > 0 {
                    format!(" and {more} more")
                } else {
                    String::new()
                }
            ));
        }
        if let Some(n) = self.nodes.iter().find(|n| n.capacitance == 0.0) {
            return Err(format!(
                "node `{}` has zero capacitance: the paper's nodes are integrators with C > 0",
                n.name
            ));
        }
        if let Some(e) = self.edges.iter().find(|e| e.func.eval(0.0) != 0.0) {
            return Err(format!(
                "edge `{}` has ψ(0) ≠ 0: the paper's edge functions vanish at zero tension",
                e.name
            ));
        }
        Ok(())
    }

    /// Total capacitance-weighted sum Σ C_i y_i of a potential vector.
    pub fn charge(&self, y: &[f64]) -> f64 {
        self.nodes
            .iter()
            .zip(y)
            .map(|(n, v)| n.capacitance * v)
            .sum()
    }
}
