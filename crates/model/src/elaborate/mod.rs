//! Deck → [`Circuit`]: resolves parameters, functions, models and nodes,
//! compiles edge functions and checks the circuit, reporting every problem
//! as a located diagnostic.

use crate::circuit::*;
use crate::expr::{self, follow_on, Compiler, Funcs, ProbeScope, Recognised};
use crate::family::{self, linear::Linear, power::Power, pwl::Pwl, EdgeFn, ParamSpec};
use crate::waveform::Waveform;
use sncircuit_netlist::ast::*;
use sncircuit_netlist::{suggest, Diagnostic, Parsed, SourceMap, Span};
use std::collections::{HashMap, HashSet};
use std::path::PathBuf;
use std::sync::Arc;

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
    pub circuit: Option<Circuit>,
    pub diagnostics: Vec<Diagnostic>,
}

impl Elaborated {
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

    fn run(&mut self, deck: &Deck) {
        // Functions first, then parameters (in dependency order).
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
        self.eval_params(deck);

        // Models.
        let mut models: HashMap<String, &ModelDef> = HashMap::new();
        for item in &deck.items {
            if let Item::Model(m) = item {
                if let Some(prev) = models.get(&m.name.text) {
                    let loc = self.sources.location(prev.name.span);
                    self.push(
                        Diagnostic::error(
                            codes::DUPLICATE,
                            format!("model `{}` is defined twice", m.name.text),
                        )
                        .at(m.name.span)
                        .label("second definition")
                        .note(format!("first defined at {loc}"))
                        .help("rename one of them"),
                    );
                    continue;
                }
                models.insert(m.name.text.clone(), m);
            }
        }
        // Check every model card once (even if unused).
        let mut built_models: HashMap<String, Result<ModelBase, ()>> = HashMap::new();
        for (name, m) in &models {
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

        // Nodes, in order of first appearance.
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
        let known: HashSet<String> = self.circuit.node_index.keys().cloned().collect();

        // Elements.
        let mut seen: HashMap<String, Span> = HashMap::new();
        for item in &deck.items {
            let Item::Element(el) = item else { continue };
            if let Some(prev) = seen.get(&el.name.text) {
                let loc = self.sources.location(*prev);
                self.push(
                    Diagnostic::error(
                        codes::DUPLICATE,
                        format!("element `{}` is defined twice", el.name.text),
                    )
                    .at(el.name.span)
                    .label("second definition")
                    .note(format!("first defined at {loc}"))
                    .help("element names must be unique; rename one of them"),
                );
                continue;
            }
            seen.insert(el.name.text.clone(), el.name.span);
            if let Err(d) = self.element(el, &built_models, &known) {
                self.push(d);
            }
        }

        // Initial conditions, analyses, options.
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
                Item::Save(names) => names.iter().try_for_each(|n| {
                    let k = self.meas_node(n)?;
                    if let Some(k) = k {
                        if !self.circuit.saves.contains(&k) {
                            self.circuit.saves.push(k);
                        }
                    }
                    Ok(())
                }),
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

        self.structural_checks();
    }

    fn eval_params(&mut self, deck: &Deck) {
        let mut defs: Vec<&Param> = Vec::new();
        let mut index: HashMap<String, usize> = HashMap::new();
        for item in &deck.items {
            if let Item::Param(ps) = item {
                for p in ps {
                    if let Some(&i) = index.get(&p.name.text) {
                        self.diags.push(
                            Diagnostic::warning(
                                codes::REDEFINED,
                                format!(
                                    "parameter `{}` is defined again; the later value is used",
                                    p.name.text
                                ),
                            )
                            .at(p.name.span)
                            .label("defined again here")
                            .note(format!(
                                "first defined at {}",
                                self.sources.location(defs[i].name.span)
                            )),
                        );
                        defs[i] = p;
                    } else {
                        index.insert(p.name.text.clone(), defs.len());
                        defs.push(p);
                    }
                }
            }
        }
        // Dependencies: identifiers that name parameters, through function bodies too.
        let deps: Vec<Vec<usize>> = defs
            .iter()
            .map(|p| {
                let mut names = HashSet::new();
                self.idents(&p.value, &mut names, &mut HashSet::new());
                let mut v: Vec<usize> =
                    names.iter().filter_map(|n| index.get(n).copied()).collect();
                v.sort();
                v
            })
            .collect();
        // 0 = unvisited, 1 = in progress, 2 = done, 3 = failed
        let mut state = vec![0u8; defs.len()];
        for start in 0..defs.len() {
            self.eval_param(start, &defs, &deps, &mut state, &mut Vec::new());
        }
        for (p, st) in defs.iter().zip(&state) {
            if *st == 3 {
                self.failed.insert(p.name.text.clone());
            }
        }
    }

    fn idents(&self, e: &SExpr, out: &mut HashSet<String>, funcs_seen: &mut HashSet<String>) {
        e.walk(&mut |n| match &n.kind {
            SExprKind::Ident(s) => {
                out.insert(s.clone());
            }
            SExprKind::Call(f, _) => {
                if let Some((args, body)) = self.funcs.get(f) {
                    if funcs_seen.insert(f.clone()) {
                        let mut inner = HashSet::new();
                        self.idents(body, &mut inner, funcs_seen);
                        for a in args {
                            inner.remove(a);
                        }
                        out.extend(inner);
                    }
                }
            }
            _ => {}
        });
    }

    fn eval_param(
        &mut self,
        i: usize,
        defs: &[&Param],
        deps: &[Vec<usize>],
        state: &mut [u8],
        path: &mut Vec<usize>,
    ) -> bool {
        match state[i] {
            2 => return true,
            3 => return false,
            1 => {
                let chain: Vec<&str> = path
                    .iter()
                    .skip_while(|&&k| k != i)
                    .map(|&k| defs[k].name.text.as_str())
                    .chain(std::iter::once(defs[i].name.text.as_str()))
                    .collect();
                self.diags.push(
                    Diagnostic::error(
                        codes::PARAM_CYCLE,
                        format!("parameter `{}` depends on itself", defs[i].name.text),
                    )
                    .at(defs[i].name.span)
                    .label("its value refers back to it")
                    .note(format!("cycle: {}", chain.join(" -> ")))
                    .help("give one parameter of the cycle a value that does not refer back"),
                );
                for &k in path.iter().skip_while(|&&k| k != i) {
                    state[k] = 3;
                }
                return false;
            }
            _ => {}
        }
        state[i] = 1;
        path.push(i);
        let mut ok = true;
        for &d in &deps[i] {
            if !self.eval_param(d, defs, deps, state, path) {
                ok = false;
            }
        }
        path.pop();
        if state[i] == 3 {
            return false;
        }
        if !ok {
            state[i] = 3;
            return false;
        }
        match self.constant(
            &defs[i].value,
            &format!("parameter `{}`", defs[i].name.text),
        ) {
            Ok(v) => {
                self.params.insert(defs[i].name.text.clone(), v);
                state[i] = 2;
                true
            }
            Err(d) => {
                self.diags.push(d);
                state[i] = 3;
                false
            }
        }
    }

    fn model_base(&self, m: &ModelDef) -> Result<ModelBase, Diagnostic> {
        if m.family.text == "pwl" {
            let pts = match &m.table {
                ModelTable::Points(pts) => {
                    let mut out = Vec::new();
                    for (a, b) in pts {
                        out.push((
                            self.constant(a, "a pwl tension")?,
                            self.constant(b, "a pwl current")?,
                        ));
                    }
                    out
                }
                ModelTable::File { path, span } => self.read_table(path, *span)?,
                ModelTable::None => {
                    return Err(Diagnostic::error(
                        codes::MISSING_PARAMETER,
                        format!("pwl model `{}` has no points", m.name.text),
                    )
                    .at(m.span)
                    .help("write .model fe pwl (-1,-2) (0,0) (1,2)"))
                }
            };
            let table = Pwl::new(pts).map_err(|msg| {
                Diagnostic::error(
                    codes::OUT_OF_RANGE,
                    format!("pwl model `{}`: {msg}", m.name.text),
                )
                .at(m.span)
                .help("list (tension, current) points with increasing tensions")
            })?;
            return Ok(ModelBase::Pwl(Arc::new(table)));
        }
        if matches!(m.family.text.as_str(), "r" | "res") {
            // ngspice's resistor model: a default resistance; the
            // temperature coefficients have no effect at TEMP = TNOM.
            let mut r = None;
            for p in &m.params {
                match p.name.text.as_str() {
                    "r" | "res" | "resistance" => {
                        r = Some((
                            self.constant(&p.value, "the model resistance")?,
                            p.value.span,
                        ))
                    }
                    "tc1" | "tc2" | "tce" | "tnom" => {
                        self.constant(&p.value, &format!("`{}`", p.name.text))?;
                    }
                    _ => {
                        return Err(unknown_param(
                            &p.name,
                            "resistor model",
                            &[
                                ParamSpec {
                                    name: "r",
                                    default: None,
                                    doc: "",
                                },
                                ParamSpec {
                                    name: "tc1",
                                    default: None,
                                    doc: "",
                                },
                                ParamSpec {
                                    name: "tc2",
                                    default: None,
                                    doc: "",
                                },
                                ParamSpec {
                                    name: "tnom",
                                    default: None,
                                    doc: "",
                                },
                            ],
                            false,
                        ))
                    }
                }
            }
            return Ok(ModelBase::Resistor { r });
        }
        let Some(def) = family::lookup(&m.family.text) else {
            let mut names: Vec<&str> = family::REGISTRY.iter().map(|f| f.name).collect();
            names.push("pwl");
            let d = Diagnostic::error(
                codes::UNKNOWN_FAMILY,
                format!("unknown model family `{}`", m.family.text),
            )
            .at(m.family.span)
            .label("not an edge family");
            return Err(match suggest(&m.family.text, &names) {
                Some(s) => d.help(format!("did you mean `{s}`?")),
                None => d.help(format!("edge families: {}", names.join(", "))),
            });
        };
        let mut values: Vec<Option<(f64, Span)>> = def
            .params
            .iter()
            .map(|p| p.default.map(|v| (v, m.family.span)))
            .collect();
        let mut mult = None;
        for p in &m.params {
            if p.name.text == "m" {
                mult = Some(self.constant(&p.value, "the multiplier m")?);
                continue;
            }
            let Some(k) = def.params.iter().position(|s| s.name == p.name.text) else {
                return Err(unknown_param(&p.name, def.name, def.params, true));
            };
            values[k] = Some((
                self.constant(&p.value, &format!("model parameter `{}`", p.name.text))?,
                p.value.span,
            ));
        }
        Ok(ModelBase::Family {
            def,
            values,
            mult,
            name: m.name.text.clone(),
        })
    }

    fn read_table(&self, path: &str, span: Span) -> Result<Vec<(f64, f64)>, Diagnostic> {
        let base = self
            .sources
            .file(span.file)
            .path
            .as_ref()
            .and_then(|p| p.parent().map(PathBuf::from));
        let p = PathBuf::from(path);
        let full = if p.is_absolute() {
            p
        } else {
            base.map(|b| b.join(&p)).unwrap_or(p)
        };
        let text = std::fs::read_to_string(&full).map_err(|e| {
            Diagnostic::error(
                codes::TABLE_FILE,
                format!("cannot read pwl table `{}`: {e}", full.display()),
            )
            .at(span)
            .label("cannot read this file")
            .help("the path is relative to the netlist that names it")
        })?;
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .flexible(true)
            .comment(Some(b'#'))
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let mut pts = Vec::new();
        for (k, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(|e| {
                Diagnostic::error(codes::TABLE_FILE, format!("`{}`: {e}", full.display())).at(span)
            })?;
            let line = rec.position().map(|p| p.line() as usize).unwrap_or(k + 1);
            let a = rec.get(0).and_then(|s| s.parse::<f64>().ok());
            let b = rec.get(1).and_then(|s| s.parse::<f64>().ok());
            match (a, b) {
                (Some(a), Some(b)) => pts.push((a, b)),
                _ if pts.is_empty() && k == 0 => continue, // header row
                _ => {
                    return Err(Diagnostic::error(
                        codes::TABLE_FILE,
                        format!(
                            "`{}` line {}: expected two numbers (tension, current)",
                            full.display(),
                            line
                        ),
                    )
                    .at(span)
                    .help("the table is a CSV file with a header row and columns zeta,mu"))
                }
            }
        }
        Ok(pts)
    }

    fn term(&self, n: &Name) -> Term {
        if n.text == "0" || n.text == "gnd" {
            Term::Ground
        } else {
            Term::Node(self.circuit.node_index[&n.text])
        }
    }

    fn element(
        &mut self,
        el: &Element,
        models: &HashMap<String, Result<ModelBase, ()>>,
        known: &HashSet<String>,
    ) -> Result<(), Diagnostic> {
        let a = self.term(&el.nodes[0]);
        let b = self.term(&el.nodes[1]);
        match el.kind {
            ElementKind::R => {
                let mut mult = 1.0;
                let mut inst: Vec<&Param> = Vec::new();
                for p in &el.params {
                    if p.name.text == "m" {
                        mult = self.constant(&p.value, "the multiplier m")?;
                    } else {
                        inst.push(p);
                    }
                }
                let (func, origin): (EdgeFn, EdgeOrigin) = if let Some(mname) = &el.model {
                    let base = match models.get(&mname.text) {
                        Some(Ok(b)) => b,
                        Some(Err(())) => return Ok(()), // already reported
                        None if self.failed.contains(&mname.text) => {
                            return Err(follow_on(mname.span))
                        }
                        None => {
                            let names: Vec<&str> = models.keys().map(String::as_str).collect();
                            let d = Diagnostic::error(
                                codes::UNKNOWN_MODEL,
                                format!("unknown model `{}`", mname.text),
                            )
                            .at(mname.span)
                            .label("no .model card defines this");
                            return Err(match suggest(&mname.text, &names) {
                                Some(s) => d.help(format!("did you mean `{s}`?")),
                                None => d.help(format!(
                                    "define it, e.g. .model {} power(w=1 alpha=0.5), or give a resistance value",
                                    mname.text
                                )),
                            });
                        }
                    };
                    (
                        self.instantiate(base, &inst, mult, el)?,
                        EdgeOrigin::Model(mname.text.clone()),
                    )
                } else {
                    if let Some(p) = inst.first() {
                        return Err(unknown_param(
                            &p.name,
                            "resistor",
                            &[ParamSpec {
                                name: "m",
                                default: Some(1.0),
                                doc: "",
                            }],
                            false,
                        ));
                    }
                    let v = el.value.as_ref().expect("parser guarantees a value");
                    let r = self.constant(v, "the resistance")?;
                    if r == 0.0 {
                        return Err(Diagnostic::error(
                            codes::ZERO_RESISTANCE,
                            format!("resistor `{}` has zero resistance", el.name.text),
                        )
                        .at(v.span)
                        .label("0 ohm")
                        .help("use a 0 V voltage source to join two nodes"));
                    }
                    let w = mult / r;
                    (Arc::new(Linear::new(w)) as EdgeFn, EdgeOrigin::Resistor)
                };
                self.check_edge_terms(el, a, b)?;
                self.add_edge(el, a, b, func, origin)
            }
            ElementKind::B => {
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
            ElementKind::C => {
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
                    (Term::Node(i), Term::Node(j)) => {
                        if c < 0.0 {
                            return Err(Diagnostic::error(
                                codes::BAD_CAPACITOR,
                                format!("capacitor `{}` has a negative capacitance", el.name.text),
                            )
                            .at(v.span)
                            .label(format!("{c} F"))
                            .help("capacitances must be ≥ 0"));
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
                            return Err(Diagnostic::error(
                                codes::SHORTED,
                                format!(
                                    "capacitor `{}` has both ends on node `{}`",
                                    el.name.text, el.nodes[0].text
                                ),
                            )
                            .at(el.nodes[1].span)
                            .help("connect it between two different nodes"));
                        }
                        // Between two nodes: outside the paper's model, but
                        // the transient solves it (a capacitance matrix).
                        self.circuit.floating_caps.push(FloatingCap {
                            name: el.name.text.clone(),
                            a: i,
                            b: j,
                            capacitance: c,
                            span: el.span,
                        });
                        return Ok(());
                    }
                };
                if c < 0.0 {
                    return Err(Diagnostic::error(
                        codes::BAD_CAPACITOR,
                        format!("capacitor `{}` has a negative capacitance", el.name.text),
                    )
                    .at(v.span)
                    .label(format!("{} F", crate::family::num(c)))
                    .help("capacitances must be ≥ 0"));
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
                    if p.name.text == "ic" {
                        let ic = self.constant(&p.value, "the initial condition")?;
                        self.circuit.nodes[node].ic = Some(ic);
                    } else {
                        return Err(unknown_param(
                            &p.name,
                            "capacitor",
                            &[ParamSpec {
                                name: "ic",
                                default: None,
                                doc: "",
                            }],
                            false,
                        ));
                    }
                }
                Ok(())
            }
            ElementKind::V | ElementKind::I => {
                let wave = match &el.wave {
                    Some(w) => Some(self.waveform(w)?),
                    None => None,
                };
                // SPICE: `op` and `.dc` use the DC value, or the waveform at t = 0.
                let value = match (&el.value, &wave) {
                    (Some(v), _) => self.constant(v, "the source value")?,
                    (None, Some(w)) => w.initial(),
                    (None, None) => unreachable!("parser guarantees a value or a waveform"),
                };
                if a == b {
                    let d = Diagnostic::error(
                        codes::SHORTED,
                        format!(
                            "source `{}` has both terminals on node `{}`",
                            el.name.text, el.nodes[0].text
                        ),
                    )
                    .at(el.nodes[1].span)
                    .label("same node as the first terminal")
                    .help("connect the source between two different nodes");
                    if el.kind == ElementKind::V {
                        return Err(d);
                    }
                }
                let s = Source {
                    name: el.name.text.clone(),
                    pos: a,
                    neg: b,
                    value,
                    span: el.span,
                };
                let (kind, list) = if el.kind == ElementKind::V {
                    (SourceKind::Voltage, &mut self.circuit.vsources)
                } else {
                    (SourceKind::Current, &mut self.circuit.isources)
                };
                list.push(s);
                let index = list.len() - 1;
                if let Some(wave) = wave {
                    self.circuit.waves.push(SourceWave { kind, index, wave });
                }
                Ok(())
            }
        }
    }

    /// A source's waveform with its arguments evaluated and checked.
    fn waveform(&self, w: &WaveSpec) -> Result<Waveform, Diagnostic> {
        let mut a = Vec::with_capacity(w.args.len());
        for e in &w.args {
            a.push(self.constant(e, "a waveform value")?);
        }
        let get = |k: usize| a.get(k).copied();
        let wave = match w.kind {
            WaveKind::Pulse => Waveform::Pulse {
                v1: a[0],
                v2: a[1],
                td: get(2).unwrap_or(0.0),
                tr: get(3),
                tf: get(4),
                pw: get(5),
                per: get(6),
                np: get(7),
            },
            WaveKind::Sin => Waveform::Sin {
                vo: a[0],
                va: a[1],
                freq: get(2),
                td: get(3).unwrap_or(0.0),
                theta: get(4).unwrap_or(0.0),
                phase: get(5).unwrap_or(0.0),
            },
            WaveKind::Exp => Waveform::Exp {
                v1: a[0],
                v2: a[1],
                td1: get(2).unwrap_or(0.0),
                tau1: get(3),
                td2: get(4),
                tau2: get(5),
            },
            WaveKind::Pwl => {
                let mut repeat = None;
                let mut td = 0.0;
                for p in &w.params {
                    let v = self.constant(&p.value, &format!("`{}=`", p.name.text))?;
                    if p.name.text == "r" {
                        repeat = Some(v);
                    } else {
                        td = v;
                    }
                }
                Waveform::Pwl {
                    points: a.chunks(2).map(|c| (c[0], c[1])).collect(),
                    repeat,
                    td,
                }
            }
        };
        wave.check().map_err(|msg| {
            Diagnostic::error(
                codes::BAD_WAVEFORM,
                format!("{}: {msg}", w.kind.keyword().to_ascii_uppercase()),
            )
            .at(w.span)
            .label("out of range")
            .help(match w.kind {
                WaveKind::Pulse => "write PULSE(v1 v2 td tr tf pw per) with times ≥ 0",
                WaveKind::Sin => "write SIN(vo va freq td theta phase) with freq, td ≥ 0",
                WaveKind::Exp => "write EXP(v1 v2 td1 tau1 td2 tau2) with times ≥ 0",
                WaveKind::Pwl => {
                    "write PWL(t1 v1 t2 v2 …) with non-decreasing times; r= names one of them"
                }
            })
        })?;
        Ok(wave)
    }

    fn check_edge_terms(&self, el: &Element, a: Term, b: Term) -> Result<(), Diagnostic> {
        if a == b {
            return Err(Diagnostic::error(
                codes::SHORTED,
                format!(
                    "edge `{}` has both ends on node `{}`",
                    el.name.text, el.nodes[0].text
                ),
            )
            .at(el.nodes[1].span)
            .label("same node as the first end")
            .help("an edge joins two different nodes"));
        }
        Ok(())
    }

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

    fn instantiate(
        &self,
        base: &ModelBase,
        inst: &[&Param],
        mult: f64,
        el: &Element,
    ) -> Result<EdgeFn, Diagnostic> {
        if let (Some(v), false) = (&el.value, matches!(base, ModelBase::Resistor { .. })) {
            return Err(Diagnostic::error(
                codes::UNKNOWN_PARAMETER,
                format!(
                    "edge `{}` gives both a value and an edge-family model",
                    el.name.text
                ),
            )
            .at(v.span)
            .label("a resistance value")
            .help(
                "an edge of a .model family takes its parameters from the model: remove the value",
            ));
        }
        match base {
            ModelBase::Resistor { r } => {
                if let Some(p) = inst.first() {
                    return Err(unknown_param(&p.name, "resistor", &[], true));
                }
                let (r, span) = match (&el.value, r) {
                    (Some(v), _) => (self.constant(v, "the resistance")?, v.span),
                    (None, Some((r, s))) => (*r, *s),
                    (None, None) => {
                        return Err(Diagnostic::error(
                            codes::MISSING_PARAMETER,
                            format!("resistor `{}` has no resistance", el.name.text),
                        )
                        .at(el.span)
                        .help("give a value (R1 a b 1k RMOD) or r= on the .model card"))
                    }
                };
                if r == 0.0 {
                    return Err(Diagnostic::error(
                        codes::ZERO_RESISTANCE,
                        format!("resistor `{}` has zero resistance", el.name.text),
                    )
                    .at(span)
                    .help("use a 0 V voltage source to join two nodes"));
                }
                Ok(Arc::new(Linear::new(mult / r)))
            }
            ModelBase::Pwl(t) => {
                if let Some(p) = inst.first() {
                    return Err(unknown_param(
                        &p.name,
                        "pwl edge",
                        &[ParamSpec {
                            name: "m",
                            default: Some(1.0),
                            doc: "",
                        }],
                        false,
                    ));
                }
                if mult == 1.0 {
                    Ok(t.clone())
                } else {
                    let pts = t.points.iter().map(|(x, y)| (*x, y * mult)).collect();
                    Ok(Arc::new(Pwl::new(pts).map_err(|m| {
                        Diagnostic::error(codes::OUT_OF_RANGE, m).at(el.span)
                    })?))
                }
            }
            ModelBase::Family {
                def,
                values,
                mult: model_mult,
                name,
            } => {
                let mut vals = values.clone();
                for p in inst {
                    let Some(k) = def.params.iter().position(|s| s.name == p.name.text) else {
                        return Err(unknown_param(&p.name, def.name, def.params, true));
                    };
                    vals[k] = Some((
                        self.constant(&p.value, &format!("parameter `{}`", p.name.text))?,
                        p.value.span,
                    ));
                }
                let mut nums = Vec::new();
                for (k, v) in vals.iter().enumerate() {
                    match v {
                        Some((x, _)) => nums.push(*x),
                        None => {
                            return Err(Diagnostic::error(
                                codes::MISSING_PARAMETER,
                                format!(
                                    "edge `{}`: model `{name}` ({}) needs parameter `{}`",
                                    el.name.text, def.name, def.params[k].name
                                ),
                            )
                            .at(el.span)
                            .label(format!(
                                "`{}` is set neither here nor on `.model {name}`",
                                def.params[k].name
                            ))
                            .note(format!("`{}`: {}", def.params[k].name, def.params[k].doc))
                            .help(format!(
                                "set it on the .model card or the edge: {}={}",
                                def.params[k].name, "value"
                            )))
                        }
                    }
                }
                // The multiplier m scales the current (m edges in parallel):
                // every parameter the current is proportional to.
                let m = mult * model_mult.unwrap_or(1.0);
                if m != 1.0 {
                    for &g in def.gains {
                        nums[g] *= m;
                    }
                }
                (def.build)(&nums).map_err(|msg| {
                    // The message names the offending parameter ("alpha must be
                    // positive"): point at where that value was written.
                    let k = msg
                        .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
                        .find_map(|w| def.params.iter().position(|p| p.name == w));
                    let span = k.and_then(|k| vals[k].map(|(_, s)| s)).unwrap_or(el.span);
                    Diagnostic::error(
                        codes::OUT_OF_RANGE,
                        format!("edge `{}` ({}): {msg}", el.name.text, def.name),
                    )
                    .at(span)
                    .label("out of range")
                    .help(format!("{}: {}", def.name, def.doc))
                })
            }
        }
    }

    fn ic(&mut self, ic: &IcDef) -> Result<(), Diagnostic> {
        let v = self.constant(&ic.value, "the initial condition")?;
        match self.circuit.node(&ic.node.text) {
            Some(i) => {
                self.circuit.nodes[i].ic = Some(v);
                Ok(())
            }
            None if self.failed_nodes.contains(&ic.node.text) => Err(follow_on(ic.node.span)),
            None => {
                let names: Vec<&str> = self.circuit.node_index.keys().map(String::as_str).collect();
                let d = if ic.node.text == "0" || ic.node.text == "gnd" {
                    return Err(Diagnostic::error(
                        codes::IC_NODE,
                        "ground has no initial condition",
                    )
                    .at(ic.node.span)
                    .help("ground is always at 0 V; remove this entry"));
                } else {
                    Diagnostic::error(
                        codes::IC_NODE,
                        format!("`.ic` names unknown node `{}`", ic.node.text),
                    )
                    .at(ic.node.span)
                    .label("no element connects to this node")
                };
                Err(match suggest(&ic.node.text, &names) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None => d,
                })
            }
        }
    }

    fn dc(&mut self, dc: &DcDef) -> Result<(), Diagnostic> {
        let start = self.constant(&dc.start, "the sweep start")?;
        let stop = self.constant(&dc.stop, "the sweep stop")?;
        let step = self.constant(&dc.step, "the sweep step")?;
        let name = &dc.source.text;
        let (kind, index) = if let Some(i) =
            self.circuit.vsources.iter().position(|s| &s.name == name)
        {
            (SourceKind::Voltage, i)
        } else if let Some(i) = self.circuit.isources.iter().position(|s| &s.name == name) {
            (SourceKind::Current, i)
        } else if self.failed.contains(name) {
            return Err(follow_on(dc.source.span));
        } else {
            let names: Vec<&str> = self
                .circuit
                .vsources
                .iter()
                .chain(&self.circuit.isources)
                .map(|s| s.name.as_str())
                .collect();
            let d = Diagnostic::error(
                codes::DC_SOURCE,
                format!("`.dc` sweeps `{name}`, which is not a V or I source"),
            )
            .at(dc.source.span)
            .label("unknown source");
            return Err(match suggest(name, &names) {
                Some(s) => d.help(format!("did you mean `{s}`?")),
                None => d.help("name an independent source; to sweep between two nodes use `sncircuit dc sweep P Q START STOP`"),
            });
        };
        if step == 0.0 || (stop - start) * step < 0.0 {
            return Err(Diagnostic::error(
                codes::DC_SOURCE,
                "the `.dc` step must be non-zero and point from start to stop",
            )
            .at(dc.step.span)
            .label(format!("step {step} from {start} to {stop}"))
            .help("write .dc V1 0 5 0.1"));
        }
        if ((stop - start) / step).abs() > 1e7 {
            return Err(Diagnostic::error(
                codes::DC_SOURCE,
                "the `.dc` sweep has more than 10 million points",
            )
            .at(dc.step.span)
            .help("use a larger step"));
        }
        self.circuit.analyses.push(Analysis::Dc {
            source: name.clone(),
            kind,
            index,
            start,
            stop,
            step,
        });
        Ok(())
    }

    /// A node of `.save`/`.meas` (None: ground).
    fn meas_node(&self, n: &Name) -> Result<Option<usize>, Diagnostic> {
        if n.text == "0" || n.text == "gnd" {
            return Ok(None);
        }
        if let Some(k) = self.circuit.node(&n.text) {
            return Ok(Some(k));
        }
        if self.failed_nodes.contains(&n.text) {
            return Err(follow_on(n.span));
        }
        let names: Vec<&str> = self.circuit.node_index.keys().map(String::as_str).collect();
        let d = Diagnostic::error(codes::MEAS, format!("no node named `{}`", n.text))
            .at(n.span)
            .label("not a node of the circuit");
        Err(match suggest(&n.text, &names) {
            Some(s) => d.help(format!("did you mean `{s}`?")),
            None => d.help("name a node that an element connects to"),
        })
    }

    fn meas(&mut self, m: &MeasDef) -> Result<(), Diagnostic> {
        use crate::measure::{Cond, Kind, Measure, Probe};
        let probe = |e: &Self, p: &sncircuit_netlist::ast::Probe| -> Result<Probe, Diagnostic> {
            Ok(Probe {
                pos: e.meas_node(&p.pos)?,
                neg: match &p.neg {
                    Some(n) => e.meas_node(n)?,
                    None => None,
                },
            })
        };
        let cond = |e: &Self, c: &MeasCond| -> Result<Cond, Diagnostic> {
            Ok(Cond {
                probe: probe(e, &c.probe)?,
                val: e.constant(&c.val, "a .meas value")?,
                crossing: c.crossing,
                td: match &c.td {
                    Some(t) => e.constant(t, "td")?,
                    None => 0.0,
                },
            })
        };
        let opt = |e: &Self, x: &Option<SExpr>, what: &str| -> Result<Option<f64>, Diagnostic> {
            x.as_ref().map(|x| e.constant(x, what)).transpose()
        };
        let kind = match &m.kind {
            MeasKind::FindAt { probe: p, at } => Kind::FindAt {
                probe: probe(self, p)?,
                at: self.constant(at, "at")?,
            },
            MeasKind::When(c) => Kind::When(cond(self, c)?),
            MeasKind::Stat {
                stat,
                probe: p,
                from,
                to,
            } => Kind::Stat {
                stat: *stat,
                probe: probe(self, p)?,
                from: opt(self, from, "from")?,
                to: opt(self, to, "to")?,
            },
            MeasKind::TrigTarg { trig, targ } => Kind::TrigTarg {
                trig: cond(self, trig)?,
                targ: cond(self, targ)?,
            },
        };
        if self.circuit.measures.iter().any(|x| x.name == m.name.text) {
            return Err(Diagnostic::error(
                codes::DUPLICATE,
                format!("measurement `{}` is defined twice", m.name.text),
            )
            .at(m.name.span)
            .help("rename one of them"));
        }
        self.circuit.measures.push(Measure {
            name: m.name.text.clone(),
            kind,
        });
        Ok(())
    }

    fn tran(&mut self, t: &TranDef) -> Result<(), Diagnostic> {
        let tstep = self.constant(&t.tstep, "tstep")?;
        let tstop = self.constant(&t.tstop, "tstop")?;
        let tstart = match &t.tstart {
            Some(e) => self.constant(e, "tstart")?,
            None => 0.0,
        };
        let tmax = match &t.tmax {
            Some(e) => Some(self.constant(e, "tmax")?),
            None => None,
        };
        if !(tstep > 0.0) {
            return Err(
                Diagnostic::error(codes::BAD_TRAN, "`.tran` tstep must be positive")
                    .at(t.tstep.span)
                    .label(format!("tstep = {}", crate::family::num(tstep)))
                    .help("write .tran 0.01 10"),
            );
        }
        if !(tstop > 0.0) || tstart >= tstop || tstart < 0.0 {
            // Point at tstart when it is the value out of place.
            let (span, label) = match &t.tstart {
                Some(e) if tstop > 0.0 => (
                    e.span,
                    format!(
                        "tstart = {}, tstop = {}",
                        crate::family::num(tstart),
                        crate::family::num(tstop)
                    ),
                ),
                _ => (
                    t.tstop.span,
                    format!("tstop = {}", crate::family::num(tstop)),
                ),
            };
            return Err(
                Diagnostic::error(codes::BAD_TRAN, "`.tran` needs 0 ≤ tstart < tstop")
                    .at(span)
                    .label(label)
                    .help("write .tran tstep tstop [tstart [tmax]]"),
            );
        }
        if tstop / tstep > 1e8 {
            return Err(Diagnostic::error(
                codes::BAD_TRAN,
                "`.tran` asks for more than 10⁸ output points",
            )
            .at(t.tstep.span)
            .help("use a larger tstep"));
        }
        if let Some(m) = tmax {
            if !(m > 0.0) {
                return Err(
                    Diagnostic::error(codes::BAD_TRAN, "`.tran` tmax must be positive").at(t
                        .tmax
                        .as_ref()
                        .unwrap()
                        .span),
                );
            }
        }
        self.circuit.analyses.push(Analysis::Tran {
            tstep,
            tstop,
            tstart,
            tmax,
            uic: t.uic,
        });
        Ok(())
    }

    fn option(&mut self, o: &OptionDef) -> Result<(), Diagnostic> {
        let known = [
            "reltol",
            "abstol",
            "vntol",
            "gmin",
            "itl1",
            "itl4",
            "trtol",
            "chgtol",
            "divergence",
            "cluster_tol",
            "delmin",
            "maxsteps",
        ];
        let name = o.name.text.as_str();
        let Some(vexpr) = &o.value else {
            if known.contains(&name) {
                return Err(Diagnostic::error(
                    codes::BAD_OPTION,
                    format!("option `{name}` needs a numeric value"),
                )
                .at(o.name.span)
                .help(format!("write .options {name}=number")));
            }
            self.push(
                Diagnostic::warning(
                    codes::UNKNOWN_OPTION,
                    format!("option `{name}` is not used by sncircuit"),
                )
                .at(o.name.span),
            );
            return Ok(());
        };
        let v = self.constant(vexpr, &format!("option `{name}`"))?;
        let d = Options::default();
        let default = match name {
            "reltol" => crate::family::num(d.reltol),
            "abstol" => crate::family::num(d.abstol),
            "vntol" => crate::family::num(d.vntol),
            "chgtol" => crate::family::num(d.chgtol),
            "cluster_tol" => crate::family::num(d.cluster_tol),
            "gmin" => crate::family::num(d.gmin),
            "itl1" => d.itl1.to_string(),
            "itl4" => d.itl4.to_string(),
            "trtol" => crate::family::num(d.trtol),
            "delmin" => "1e-11·tmax".into(),
            "maxsteps" => "max(10⁶, 10·tstop/tmax)".into(),
            _ => crate::family::num(d.divergence),
        };
        let bad = |what: &str| {
            Diagnostic::error(
                codes::BAD_OPTION,
                format!(
                    "option `{name}` must be {what} (got {})",
                    crate::family::num(v)
                ),
            )
            .at(vexpr.span)
            .label("out of range")
            .help(format!(
                "the value must be {what}; leave the option out for the default {default}"
            ))
        };
        let opts = &mut self.circuit.options;
        match name {
            "reltol" => {
                if !(v > 0.0 && v < 1.0) {
                    return Err(bad("in (0, 1)"));
                }
                opts.reltol = v
            }
            "abstol" | "vntol" | "chgtol" | "cluster_tol" => {
                if !(v > 0.0) {
                    return Err(bad("positive"));
                }
                match name {
                    "abstol" => opts.abstol = v,
                    "vntol" => opts.vntol = v,
                    "chgtol" => opts.chgtol = v,
                    _ => opts.cluster_tol = v,
                }
            }
            "gmin" => {
                if !(v >= 0.0) {
                    return Err(bad("≥ 0"));
                }
                opts.gmin = v
            }
            "itl1" | "itl4" => {
                if !(1.0..=1e6).contains(&v) {
                    return Err(bad("an iteration count between 1 and 10⁶"));
                }
                if name == "itl1" {
                    opts.itl1 = v as usize
                } else {
                    opts.itl4 = v as usize
                }
            }
            "trtol" => {
                if !(v >= 1.0) {
                    return Err(bad("≥ 1"));
                }
                opts.trtol = v
            }
            "divergence" => {
                if !(v > 0.0) {
                    return Err(bad("positive"));
                }
                opts.divergence = v
            }
            "delmin" => {
                if !(v > 0.0 && v.is_finite()) {
                    return Err(bad("a positive time in seconds"));
                }
                opts.delmin = v
            }
            "maxsteps" => {
                if !(1.0..=1e15).contains(&v) {
                    return Err(bad("a step count between 1 and 10¹⁵"));
                }
                opts.maxsteps = v as u64
            }
            _ => {
                let d = Diagnostic::warning(
                    codes::UNKNOWN_OPTION,
                    format!("option `{name}` is not used by sncircuit"),
                )
                .at(o.name.span)
                .label("unknown option");
                let d = match suggest(name, &known) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None => d.note(format!("sncircuit options: {}", known.join(" "))),
                };
                self.push(d);
            }
        }
        Ok(())
    }

    fn structural_checks(&mut self) {
        let c = &self.circuit;
        let mut has_edge = vec![false; c.nodes.len()];
        for e in &c.edges {
            for t in [e.a, e.b] {
                if let Term::Node(i) = t {
                    has_edge[i] = true;
                }
            }
        }
        let mut warns = Vec::new();
        // After an error, elements are missing and these warnings would only mislead.
        let errors = self.diags.iter().any(|d| d.is_error());
        for (i, n) in c.nodes.iter().enumerate() {
            if !has_edge[i] && !errors {
                let mut d =
                    Diagnostic::warning(codes::NO_EDGE, format!("node `{}` has no edge", n.name))
                        .note("it is connected only to sources or its capacitor; no current flows through edges there");
                if let Some(s) = self.node_spans.get(i) {
                    d = d.at(*s).label("first mentioned here");
                }
                warns.push(d);
            }
        }
        if c.nodes.is_empty() && !self.diags.iter().any(|d| d.is_error()) {
            warns.push(
                Diagnostic::error(codes::NO_NODES, "the netlist has no nodes")
                    .help("add edges, e.g. R1 a b 1k, after the title line"),
            );
        }
        // A large deck repeats a warning at hundreds of nodes: show the
        // first few of each kind, then one summary.
        const SHOW: usize = 10;
        let total = warns.iter().filter(|d| d.code == codes::NO_EDGE).count();
        if total > SHOW {
            let mut seen = 0;
            warns.retain(|d| {
                if d.code != codes::NO_EDGE {
                    return true;
                }
                seen += 1;
                seen <= SHOW
            });
            warns.push(Diagnostic::warning(
                codes::NO_EDGE,
                format!("… and {} more nodes have no edge", total - SHOW),
            ));
        }
        self.diags.extend(warns);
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

/// What a `.model` card resolves to before instance parameters apply.
#[derive(Debug, Clone)]
enum ModelBase {
    Pwl(Arc<Pwl>),
    /// `.model NAME R(r=…)`: a linear resistor, its value on the card or
    /// the model's `r`.
    Resistor {
        r: Option<(f64, Span)>,
    },
    Family {
        def: &'static family::FamilyDef,
        values: Vec<Option<(f64, Span)>>,
        mult: Option<f64>,
        name: String,
    },
}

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
