//! Deck → [`Circuit`]: resolves parameters, functions, models and nodes,
//! compiles edge functions and checks the circuit, reporting every problem
//! as a located diagnostic.
//!
//! `Elab::run` (here) takes the deck in phases, each in its own module:
//! - `params`: `.param` values in dependency order;
//! - `model`: `.model` cards, and the edge function of an element of a
//!   model (one function per kind of model);
//! - `element`: the element cards, one function per kind (`R`, `B`, `C`),
//!   and the checks every edge shares;
//! - `source`: `V` and `I` cards with their waveforms;
//! - `analysis`: `.ic`, `.dc`, `.tran`, `.save`, `.meas`, `.options` and
//!   the checks of the whole circuit.

mod analysis;
mod element;
mod model;
mod params;
mod source;

use crate::circuit::*;
use crate::expr::{Compiler, Funcs};
use crate::family::ParamSpec;
use model::ModelBase;
use sncircuit_netlist::ast::*;
use sncircuit_netlist::{suggest, Diagnostic, Parsed, SourceMap, Span};
use std::collections::{HashMap, HashSet};

/// Error and warning codes of elaboration (see `docs/netlist.md`).
pub mod codes {
    pub use crate::expr::codes::*;
    pub const UNKNOWN_MODEL: &str = "E0205";
    pub const UNKNOWN_FAMILY: &str = "E0206";
    pub const UNKNOWN_PARAMETER: &str = "E0207";
    pub const OUT_OF_RANGE: &str = "E0208";
    pub const NOT_FINITE: &str = "E0209";
    pub const PARAM_CYCLE: &str = "E0210";
    pub const DUPLICATE: &str = "E0212";
    pub const BAD_CAPACITOR: &str = "E0213";
    pub const ZERO_RESISTANCE: &str = "E0214";
    pub const SHORTED: &str = "E0215";
    pub const IC_NODE: &str = "E0216";
    pub const DC_SOURCE: &str = "E0217";
    pub const BAD_TRAN: &str = "E0218";
    pub const BAD_OPTION: &str = "E0223";
    pub const MISSING_PARAMETER: &str = "E0224";
    pub const TABLE_FILE: &str = "E0226";
    pub const NO_NODES: &str = "E0227";
    pub const TOO_MANY_ERRORS: &str = "E0228";
    pub const TOO_MANY_WARNINGS: &str = "W0207";
    pub const BAD_WAVEFORM: &str = "E0240";
    pub const MEAS: &str = "E0241";
    pub const PSI0: &str = "W0201";
    pub const NO_EDGE: &str = "W0202";
    pub const UNKNOWN_OPTION: &str = "W0203";
    pub const REDEFINED: &str = "W0204";
    pub const ZERO_CAP: &str = "W0206";
}

/// The result of elaboration: a circuit (when there were no errors) and all
/// diagnostics, warnings included.
#[derive(Debug)]
pub struct Elaborated {
    /// The circuit; `None` when there was an error.
    pub circuit: Option<Circuit>,
    /// The parser's diagnostics followed by elaboration's.
    pub diagnostics: Vec<Diagnostic>,
}

impl Elaborated {
    /// Whether any diagnostic is an error.
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(|d| d.is_error())
    }
}

/// Elaborates a parsed deck. Parse diagnostics are carried over; if parsing
/// failed, elaboration still checks what it can.
pub fn elaborate(parsed: &Parsed) -> Elaborated {
    let mut e = Elab {
        sources: &parsed.sources,
        diags: parsed.diagnostics.clone(),
        circuit: Circuit {
            title: parsed.deck.title.clone(),
            ..Circuit::default()
        },
        params: HashMap::new(),
        funcs: Funcs::new(),
        failed: parsed.deck.broken.names.iter().cloned().collect(),
        failed_nodes: parsed.deck.broken.nodes.iter().cloned().collect(),
        node_spans: Vec::new(),
    };
    e.run(&parsed.deck);
    let ok = !e.diags.iter().any(|d| d.is_error());
    // A follow-on error only repeats an earlier one.
    e.diags.retain(|d| d.code != codes::FOLLOW_ON);
    annotate_instances(&parsed.deck.instances, &parsed.sources, &mut e.diags);
    limit_diagnostics(&mut e.diags, parsed.diagnostics.len());
    Elaborated {
        circuit: ok.then_some(e.circuit),
        diagnostics: e.diags,
    }
}

/// The most errors elaboration reports (the parser has its own limit,
/// `MAX_ERRORS`, E0199) and the most warnings reported in all; the rest are
/// counted in one closing E0228 / W0207.
pub const MAX_ELAB_ERRORS: usize = 50;
/// The most warnings reported (parser and elaboration together).
pub const MAX_WARNINGS: usize = 50;

/// Keeps the first [`MAX_ELAB_ERRORS`] elaboration errors (those after the
/// parser's `parsed` diagnostics) and the first [`MAX_WARNINGS`] warnings,
/// in order, and says how many were left out. Linear in the diagnostics.
fn limit_diagnostics(diags: &mut Vec<Diagnostic>, parsed: usize) {
    let (mut errors, mut warnings) = (0usize, 0usize);
    let (mut cut_e, mut cut_w) = (0usize, 0usize);
    let mut k = 0usize;
    diags.retain(|d| {
        let from_parser = k < parsed;
        k += 1;
        if !d.is_error() {
            warnings += 1;
            if warnings > MAX_WARNINGS {
                cut_w += 1;
                return false;
            }
        } else if !from_parser {
            errors += 1;
            if errors > MAX_ELAB_ERRORS {
                cut_e += 1;
                return false;
            }
        }
        true
    });
    if cut_e > 0 {
        diags.push(
            Diagnostic::error(
                codes::TOO_MANY_ERRORS,
                format!(
                    "too many errors: {cut_e} more elaboration error(s) after the first {MAX_ELAB_ERRORS} are not shown"
                ),
            )
            .help("fix the errors above and run again"),
        );
    }
    if cut_w > 0 {
        diags.push(Diagnostic::warning(
            codes::TOO_MANY_WARNINGS,
            format!("{cut_w} more warning(s) after the first {MAX_WARNINGS} are not shown"),
        ));
    }
}

struct Elab<'a> {
    sources: &'a SourceMap,
    diags: Vec<Diagnostic>,
    circuit: Circuit,
    params: HashMap<String, f64>,
    funcs: Funcs,
    /// Parameters, functions, models and elements whose definition failed
    /// with an error (their uses are not reported again).
    failed: HashSet<String>,
    /// Nodes of element cards that failed to parse.
    failed_nodes: HashSet<String>,
    /// Span of each node's first mention.
    node_spans: Vec<Span>,
}

fn finite(v: f64, span: Span, what: &str) -> Result<f64, Diagnostic> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(Diagnostic::error(
            codes::NOT_FINITE,
            format!("{what} is not a finite number ({})", crate::family::num(v)),
        )
        .at(span)
        .label("evaluates to a NaN or infinity")
        .help("check divisions by zero and the parameters it uses"))
    }
}

impl<'a> Elab<'a> {
    fn push(&mut self, d: Diagnostic) {
        self.diags.push(d);
    }

    fn constant(&self, e: &SExpr, what: &str) -> Result<f64, Diagnostic> {
        let v = Compiler::new(&self.params, &self.funcs, None)
            .with_failed(&self.failed, &self.failed_nodes)
            .constant(e, what)?;
        finite(v, e.span, what)
    }

    /// Elaborates the deck, in the order later phases need: functions,
    /// parameters, models, nodes, elements, then the analysis cards and
    /// the checks of the whole circuit.
    fn run(&mut self, deck: &Deck) {
        self.define_funcs(deck);
        self.eval_params(deck);
        let models = self.models(deck);
        self.collect_nodes(deck);
        let known: HashSet<String> = self.circuit.node_index.keys().cloned().collect();
        self.elements(deck, &models, &known);
        self.analyses(deck);
        self.structural_checks();
    }

    /// Records every `.func` (a later definition replaces an earlier one,
    /// with a warning).
    fn define_funcs(&mut self, deck: &Deck) {
        for item in &deck.items {
            if let Item::Func(f) = item {
                if self.funcs.contains_key(&f.name.text) {
                    self.push(
                        Diagnostic::warning(
                            codes::REDEFINED,
                            format!(
                                "function `{}` is defined again; the later definition is used",
                                f.name.text
                            ),
                        )
                        .at(f.name.span)
                        .label("defined again here"),
                    );
                }
                self.funcs.insert(
                    f.name.text.clone(),
                    (
                        f.args.iter().map(|a| a.text.clone()).collect(),
                        f.body.clone(),
                    ),
                );
            }
        }
    }

    /// Every `.model` card, checked once (even if unused); a failed one
    /// maps to `Err(())`, already reported.
    fn models(&mut self, deck: &Deck) -> HashMap<String, Result<ModelBase, ()>> {
        let mut models: HashMap<String, &ModelDef> = HashMap::new();
        // Deck order, so that the diagnostics of several bad cards come out
        // in the order of the cards.
        let mut order: Vec<&ModelDef> = Vec::new();
        for item in &deck.items {
            if let Item::Model(m) = item {
                if let Some(prev) = models.get(&m.name.text) {
                    let d = self.defined_twice("model", &m.name, prev.name.span);
                    self.push(d.help("rename one of them"));
                    continue;
                }
                models.insert(m.name.text.clone(), m);
                order.push(m);
            }
        }
        let mut built_models: HashMap<String, Result<ModelBase, ()>> = HashMap::new();
        for m in order {
            let name = &m.name.text;
            let r = self.model_base(m);
            let r = match r {
                Ok(b) => Ok(b),
                Err(d) => {
                    self.push(d);
                    Err(())
                }
            };
            built_models.insert(name.clone(), r);
        }
        built_models
    }

    /// The nodes of the element cards, in order of first appearance.
    fn collect_nodes(&mut self, deck: &Deck) {
        for item in &deck.items {
            if let Item::Element(el) = item {
                for n in &el.nodes {
                    if n.text != "0" && n.text != "gnd" {
                        let i = self.circuit.add_node(&n.text);
                        if i == self.node_spans.len() {
                            self.node_spans.push(n.span);
                        }
                    }
                }
            }
        }
    }

    /// Every element card once (a second card of the same name is an
    /// error), by its kind's function (`Elab::element`).
    fn elements(
        &mut self,
        deck: &Deck,
        models: &HashMap<String, Result<ModelBase, ()>>,
        known: &HashSet<String>,
    ) {
        let mut seen: HashMap<String, Span> = HashMap::new();
        for item in &deck.items {
            let Item::Element(el) = item else { continue };
            if let Some(prev) = seen.get(&el.name.text) {
                let d = self.defined_twice("element", &el.name, *prev);
                self.push(d.help("element names must be unique; rename one of them"));
                continue;
            }
            seen.insert(el.name.text.clone(), el.name.span);
            if let Err(d) = self.element(el, models, known) {
                self.push(d);
            }
        }
    }

    /// Initial conditions, analyses, outputs and options, in deck order.
    fn analyses(&mut self, deck: &Deck) {
        for item in &deck.items {
            let r = match item {
                Item::Ic(ics) => ics.iter().try_for_each(|ic| self.ic(ic)),
                Item::Op(_) => {
                    if !self.circuit.analyses.contains(&Analysis::Op) {
                        self.circuit.analyses.push(Analysis::Op);
                    }
                    Ok(())
                }
                Item::Dc(dc) => self.dc(dc),
                Item::Save(names) => self.save(names),
                Item::Meas(m) => self.meas(m),
                Item::Tran(t) => self.tran(t),
                Item::Options(opts) => {
                    for o in opts {
                        if let Err(d) = self.option(o) {
                            self.push(d);
                        }
                    }
                    Ok(())
                }
                _ => Ok(()),
            };
            if let Err(d) = r {
                self.push(d);
            }
        }
    }

    /// A second definition of the `what` `name`, first defined at `first`.
    fn defined_twice(&self, what: &str, name: &Name, first: Span) -> Diagnostic {
        Diagnostic::error(
            codes::DUPLICATE,
            format!("{what} `{}` is defined twice", name.text),
        )
        .at(name.span)
        .label("second definition")
        .note(format!("first defined at {}", self.sources.location(first)))
    }

    /// The terminal a node name stands for (`0` and `gnd`: ground).
    fn term(&self, n: &Name) -> Term {
        if n.text == "0" || n.text == "gnd" {
            Term::Ground
        } else {
            Term::Node(self.circuit.node_index[&n.text])
        }
    }
}

/// A diagnostic that points into a `.subckt` definition also says which
/// instance it concerns: the instances whose path its message names (the
/// flattened names `r.x1.r1`, `x1.n`, `x1.w`), else every instance of that
/// definition (at most three).
fn annotate_instances(instances: &[InstanceOrigin], sources: &SourceMap, diags: &mut [Diagnostic]) {
    if instances.is_empty() {
        return;
    }
    for d in diags.iter_mut() {
        let Some(sp) = d.span else { continue };
        let hits: Vec<&InstanceOrigin> = instances
            .iter()
            .filter(|o| o.body.file == sp.file && o.body.start <= sp.start && sp.end <= o.body.end)
            .collect();
        if hits.is_empty() {
            continue;
        }
        let named: Vec<&InstanceOrigin> = hits
            .iter()
            .copied()
            .filter(|o| {
                d.message.contains(&format!(".{}.", o.path))
                    || d.message.contains(&format!("`{}.", o.path))
            })
            .collect();
        let list = if named.is_empty() { hits } else { named };
        for o in list.iter().take(3) {
            d.notes.push(format!(
                "in instance `{}` of subcircuit `{}`, at {}",
                o.path,
                o.subckt,
                sources.location(o.instance)
            ));
        }
        if list.len() > 3 {
            d.notes.push(format!(
                "… and {} more instances of `{}`",
                list.len() - 3,
                list[0].subckt
            ));
        }
    }
}

/// A parameter `name` that `what` does not have: an error listing the
/// parameters of `specs` (and `m` if `with_m`), or suggesting the closest.
fn unknown_param(name: &Name, what: &str, specs: &[ParamSpec], with_m: bool) -> Diagnostic {
    let names: Vec<&str> = specs
        .iter()
        .map(|s| s.name)
        .chain(with_m.then_some("m"))
        .collect();
    let d = Diagnostic::error(
        codes::UNKNOWN_PARAMETER,
        format!("`{}` is not a parameter of {what}", name.text),
    )
    .at(name.span)
    .label("unknown parameter");
    match suggest(&name.text, &names) {
        Some(s) => d.help(format!("did you mean `{s}`?")),
        None => d.help(format!("{what} parameters: {}", names.join(", "))),
    }
}
