//! Element cards, one function per kind: `Elab::element` resolves the two
//! terminals and hands the card to `resistor` (`R`: a linear edge or an
//! edge of a `.model`), `behavioural` (`B`: an edge `I={expr}`) or
//! `capacitor` (`C`: a node capacitance, or a floating capacitor); `V` and
//! `I` are in `super::source`. The edges share `check_edge_terms` and
//! `add_edge`.

use super::model::ModelBase;
use super::{codes, unknown_param, Elab};
use crate::circuit::*;
use crate::expr::{self, follow_on, Compiler, ProbeScope, Recognised};
use crate::family::{self, linear::Linear, power::Power, EdgeFn, ParamSpec};
use sncircuit_netlist::ast::*;
use sncircuit_netlist::{suggest, Diagnostic, Span};
use std::collections::{HashMap, HashSet};
use std::sync::Arc;

/// The one parameter of a plain resistor and of a pwl edge: the
/// multiplier `m` (listed in "unknown parameter" messages).
pub(super) const M_ONLY: &[ParamSpec] = &[ParamSpec {
    name: "m",
    default: Some(1.0),
    doc: "",
}];

/// The one parameter of a grounded capacitor: its initial condition.
const IC_ONLY: &[ParamSpec] = &[ParamSpec {
    name: "ic",
    default: None,
    doc: "",
}];

impl Elab<'_> {
    /// Adds one element card to the circuit. `models` are the checked
    /// `.model` cards, `known` the circuit's node names (for `V(…)` in `B`
    /// expressions).
    pub(super) fn element(
        &mut self,
        el: &Element,
        models: &HashMap<String, Result<ModelBase, ()>>,
        known: &HashSet<String>,
    ) -> Result<(), Diagnostic> {
        let a = self.term(&el.nodes[0]);
        let b = self.term(&el.nodes[1]);
        match el.kind {
            ElementKind::R => self.resistor(el, a, b, models),
            ElementKind::B => self.behavioural(el, a, b, known),
            ElementKind::C => self.capacitor(el, a, b),
            ElementKind::V | ElementKind::I => self.source(el, a, b),
        }
    }

    /// `R`: a linear edge of conductance m/R, or an edge of the named
    /// model with the card's parameters.
    fn resistor(
        &mut self,
        el: &Element,
        a: Term,
        b: Term,
        models: &HashMap<String, Result<ModelBase, ()>>,
    ) -> Result<(), Diagnostic> {
        let mut mult = 1.0;
        let mut inst: Vec<&Param> = Vec::new();
        for p in &el.params {
            if p.name.text == "m" {
                mult = self.constant(&p.value, "the multiplier m")?;
            } else {
                inst.push(p);
            }
        }
        let (func, origin): (EdgeFn, EdgeOrigin) = match &el.model {
            Some(mname) => {
                let Some(base) = self.model(mname, models)? else {
                    return Ok(()); // already reported
                };
                (
                    self.instantiate(base, &inst, mult, el)?,
                    EdgeOrigin::Model(mname.text.clone()),
                )
            }
            None => {
                if let Some(p) = inst.first() {
                    return Err(unknown_param(&p.name, "resistor", M_ONLY, false));
                }
                let v = el.value.as_ref().expect("parser guarantees a value");
                let r = self.constant(v, "the resistance")?;
                if r == 0.0 {
                    return Err(zero_resistance(el, v.span).label("0 ohm"));
                }
                let w = mult / r;
                (Arc::new(Linear::new(w)) as EdgeFn, EdgeOrigin::Resistor)
            }
        };
        self.check_edge_terms(el, a, b)?;
        self.add_edge(el, a, b, func, origin)
    }

    /// The model an element names: `None` when its card failed (already
    /// reported); an unknown name is an error with a suggestion.
    fn model<'m>(
        &self,
        mname: &Name,
        models: &'m HashMap<String, Result<ModelBase, ()>>,
    ) -> Result<Option<&'m ModelBase>, Diagnostic> {
        match models.get(&mname.text) {
            Some(Ok(b)) => Ok(Some(b)),
            Some(Err(())) => Ok(None),
            None if self.failed.contains(&mname.text) => Err(follow_on(mname.span)),
            None => {
                let names: Vec<&str> = models.keys().map(String::as_str).collect();
                let d = Diagnostic::error(
                    codes::UNKNOWN_MODEL,
                    format!("unknown model `{}`", mname.text),
                )
                .at(mname.span)
                .label("no .model card defines this");
                Err(match suggest(&mname.text, &names) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None => d.help(format!(
                        "define it, e.g. .model {} power(w=1 alpha=0.5), or give a resistance value",
                        mname.text
                    )),
                })
            }
        }
    }

    /// `B`: an edge whose current is the compiled expression of its
    /// tension; a linear or power law is recognised as that family.
    fn behavioural(
        &mut self,
        el: &Element,
        a: Term,
        b: Term,
        known: &HashSet<String>,
    ) -> Result<(), Diagnostic> {
        self.check_edge_terms(el, a, b)?;
        let v = el.value.as_ref().expect("parser guarantees a value");
        let scope = ProbeScope {
            pos: (a != Term::Ground).then(|| el.nodes[0].text.clone()),
            neg: (b != Term::Ground).then(|| el.nodes[1].text.clone()),
            known_nodes: known.clone(),
            element: el.name.text.clone(),
        };
        let mut c = Compiler::new(&self.params, &self.funcs, Some(&scope))
            .with_failed(&self.failed, &self.failed_nodes);
        let compiled = c.branch_function(v)?;
        let text = self.sources.snippet(v.span).to_string();
        let (func, recognised): (EdgeFn, bool) = match expr::recognise(&compiled) {
            Some(Recognised::Linear(w)) => (Arc::new(Linear::new(w)), true),
            Some(Recognised::Power(w, al)) => match Power::new(w, al) {
                Ok(p) => (Arc::new(p), true),
                Err(_) => (Arc::new(family::expr::ExprEdge::new(compiled, text)), false),
            },
            None => (Arc::new(family::expr::ExprEdge::new(compiled, text)), false),
        };
        self.add_edge(el, a, b, func, EdgeOrigin::Behavioural { recognised })
    }

    /// `C`: to ground, the node's capacitance (cards on one node add up)
    /// and its `ic=`; between two nodes, a floating capacitor.
    fn capacitor(&mut self, el: &Element, a: Term, b: Term) -> Result<(), Diagnostic> {
        let v = el.value.as_ref().expect("parser guarantees a value");
        let c = self.constant(v, "the capacitance")?;
        let node = match (a, b) {
            (Term::Node(i), Term::Ground) | (Term::Ground, Term::Node(i)) => i,
            (Term::Ground, Term::Ground) => {
                return Err(Diagnostic::error(
                    codes::BAD_CAPACITOR,
                    format!("capacitor `{}` connects ground to ground", el.name.text),
                )
                .at(el.span)
                .help("remove it"))
            }
            (Term::Node(i), Term::Node(j)) => return self.floating_capacitor(el, v, c, i, j),
        };
        if c < 0.0 {
            return Err(
                negative_capacitance(el, v.span).label(format!("{} F", crate::family::num(c)))
            );
        }
        if c == 0.0 {
            self.push(
                Diagnostic::warning(
                    codes::ZERO_CAP,
                    format!(
                        "node `{}` has zero capacitance",
                        self.circuit.nodes[node].name
                    ),
                )
                .at(v.span)
                .note("its potential is algebraic in a transient (no dynamics of its own)"),
            );
        }
        let n = &mut self.circuit.nodes[node];
        if n.cap_explicit {
            n.capacitance += c;
        } else {
            n.capacitance = c;
            n.cap_explicit = true;
        }
        for p in &el.params {
            if p.name.text != "ic" {
                return Err(unknown_param(&p.name, "capacitor", IC_ONLY, false));
            }
            let ic = self.constant(&p.value, "the initial condition")?;
            self.circuit.nodes[node].ic = Some(ic);
        }
        Ok(())
    }

    /// A capacitor of `c` farad between nodes `i` and `j`: outside the
    /// paper's model, but the transient solves it (a capacitance matrix).
    fn floating_capacitor(
        &mut self,
        el: &Element,
        v: &SExpr,
        c: f64,
        i: usize,
        j: usize,
    ) -> Result<(), Diagnostic> {
        if c < 0.0 {
            return Err(negative_capacitance(el, v.span).label(format!("{c} F")));
        }
        if let Some(p) = el.params.first() {
            return Err(Diagnostic::error(
                codes::BAD_CAPACITOR,
                format!(
                    "`{}=` on capacitor `{}` between two nodes is not supported",
                    p.name.text, el.name.text
                ),
            )
            .at(p.name.span)
            .help("set initial conditions on the nodes with .ic V(node)=value"));
        }
        if i == j {
            return Err(
                shorted(el, "capacitor", "ends").help("connect it between two different nodes")
            );
        }
        self.circuit.floating_caps.push(FloatingCap {
            name: el.name.text.clone(),
            a: i,
            b: j,
            capacitance: c,
            span: el.span,
        });
        Ok(())
    }

    /// An edge joins two different nodes.
    fn check_edge_terms(&self, el: &Element, a: Term, b: Term) -> Result<(), Diagnostic> {
        if a == b {
            return Err(shorted(el, "edge", "ends")
                .label("same node as the first end")
                .help("an edge joins two different nodes"));
        }
        Ok(())
    }

    /// Adds the edge of `el` from `a` to `b`; its current must be finite at
    /// zero tension (and should be zero there: a warning otherwise).
    fn add_edge(
        &mut self,
        el: &Element,
        a: Term,
        b: Term,
        func: EdgeFn,
        origin: EdgeOrigin,
    ) -> Result<(), Diagnostic> {
        let (f0, _) = func.eval_slope(0.0);
        if !f0.is_finite() {
            return Err(Diagnostic::error(
                codes::NOT_FINITE,
                format!(
                    "edge `{}`: the current is not finite at zero tension",
                    el.name.text
                ),
            )
            .at(el.value.as_ref().map(|v| v.span).unwrap_or(el.span))
            .label(format!("ψ(0) = {f0}"))
            .help("an edge function must be defined at v = 0 (the paper requires ψ(0) = 0)"));
        }
        if f0 != 0.0 {
            self.push(
                Diagnostic::warning(codes::PSI0, format!("edge `{}`: ψ(0) = {f0} ≠ 0", el.name.text))
                    .at(el.value.as_ref().map(|v| v.span).unwrap_or(el.span))
                    .label(format!("ψ(0) = {f0}"))
                    .note("the paper's theory assumes ψ(0) = 0; sign and convergence results do not apply to this edge")
                    .help("subtract ψ(0) if the offset is not intended"),
            );
        }
        self.circuit.edges.push(Edge {
            name: el.name.text.clone(),
            a,
            b,
            func,
            origin,
            span: el.span,
        });
        Ok(())
    }
}

/// An element `what` with both `ends` on one node (at the second).
pub(super) fn shorted(el: &Element, what: &str, ends: &str) -> Diagnostic {
    Diagnostic::error(
        codes::SHORTED,
        format!(
            "{what} `{}` has both {ends} on node `{}`",
            el.name.text, el.nodes[0].text
        ),
    )
    .at(el.nodes[1].span)
}

/// A resistor of zero resistance (written at `span`) is an error: a 0 V
/// source joins two nodes.
pub(super) fn zero_resistance(el: &Element, span: Span) -> Diagnostic {
    Diagnostic::error(
        codes::ZERO_RESISTANCE,
        format!("resistor `{}` has zero resistance", el.name.text),
    )
    .at(span)
    .help("use a 0 V voltage source to join two nodes")
}

/// A negative capacitance (written at `span`) is an error.
fn negative_capacitance(el: &Element, span: Span) -> Diagnostic {
    Diagnostic::error(
        codes::BAD_CAPACITOR,
        format!("capacitor `{}` has a negative capacitance", el.name.text),
    )
    .at(span)
    .help("capacitances must be ≥ 0")
}
