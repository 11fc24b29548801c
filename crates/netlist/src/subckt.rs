//! Subcircuit flattening: every `X` instance is replaced by the cards of
//! its `.subckt` definition, renamed as ngspice renames them.
//!
//! * Nodes: a port becomes the instance's node; `0`/`gnd` stay ground; any
//!   other node `n` of instance `x1` becomes `x1.n` (nested: `x1.x2.n`).
//! * Elements: `r1` in `x1` becomes `r.x1.r1` (ngspice's letter, path, name).
//! * Parameters: a subcircuit's `params:` and the `.param` cards inside it
//!   are local to each instance (`x1.w`). An instance's `w=` overrides the
//!   default; its expression is evaluated in the *caller's* scope, the
//!   defaults and the body in the instance's scope, which sees its own
//!   parameters first, then those of the enclosing instances, then the
//!   deck's `.param`s: a local name shadows an outer one.
//! * Models defined inside a subcircuit are local to it (per instance, so
//!   they may use its parameters); a body's model name resolves to the
//!   innermost definition.
//! * `.subckt` definitions may be nested; a nested one is visible only
//!   inside its parent (and its instances).
//!
//! The elements keep the spans of their definition; [`InstanceOrigin`]s let
//! elaboration say which instance an error came from.

use crate::ast::*;
use crate::diag::Diagnostic;
use crate::parse::{codes, suggest};
use crate::source::SourceMap;
use std::collections::HashMap;

/// Instances nested deeper than this are an error (a recursive definition).
pub const MAX_DEPTH: usize = 64;

struct Scope<'a> {
    parent: Option<&'a Scope<'a>>,
    defs: HashMap<String, &'a SubcktDef>,
    params: HashMap<String, String>,
    models: HashMap<String, String>,
    ports: HashMap<String, String>,
    path: String,
}

impl<'a> Scope<'a> {
    fn def(&self, name: &str) -> Option<&'a SubcktDef> {
        self.defs
            .get(name)
            .copied()
            .or_else(|| self.parent.and_then(|p| p.def(name)))
    }

    fn def_names(&self, out: &mut Vec<String>) {
        out.extend(self.defs.keys().cloned());
        if let Some(p) = self.parent {
            p.def_names(out);
        }
    }

    fn param(&self, name: &str) -> Option<&str> {
        self.params
            .get(name)
            .map(String::as_str)
            .or_else(|| self.parent.and_then(|p| p.param(name)))
    }

    fn model(&self, name: &str) -> Option<&str> {
        self.models
            .get(name)
            .map(String::as_str)
            .or_else(|| self.parent.and_then(|p| p.model(name)))
    }

    fn node(&self, n: &str) -> String {
        if self.path.is_empty() || n == "0" || n == "gnd" {
            return n.to_string();
        }
        match self.ports.get(n) {
            Some(m) => m.clone(),
            None => format!("{}.{n}", self.path),
        }
    }

    fn node_name(&self, n: &Name) -> Name {
        Name {
            text: self.node(&n.text),
            span: n.span,
        }
    }

    fn element(&self, name: &str) -> String {
        if self.path.is_empty() {
            return name.to_string();
        }
        let letter = name.chars().next().unwrap_or('x');
        format!("{letter}.{}.{name}", self.path)
    }

    fn expr(&self, e: &SExpr) -> SExpr {
        let kind = match &e.kind {
            SExprKind::Num(v) => SExprKind::Num(*v),
            SExprKind::Ident(s) => SExprKind::Ident(self.param(s).unwrap_or(s).to_string()),
            SExprKind::Voltage { pos, neg } => SExprKind::Voltage {
                pos: self.node_name(pos),
                neg: neg.as_ref().map(|n| self.node_name(n)),
            },
            SExprKind::Current(d) => SExprKind::Current(self.element(d)),
            SExprKind::Unary(u, a) => SExprKind::Unary(*u, Box::new(self.expr(a))),
            SExprKind::Binary(o, a, b) => {
                SExprKind::Binary(*o, Box::new(self.expr(a)), Box::new(self.expr(b)))
            }
            SExprKind::Ternary(a, b, c) => SExprKind::Ternary(
                Box::new(self.expr(a)),
                Box::new(self.expr(b)),
                Box::new(self.expr(c)),
            ),
            SExprKind::Call(f, args) => {
                SExprKind::Call(f.clone(), args.iter().map(|a| self.expr(a)).collect())
            }
        };
        SExpr { kind, span: e.span }
    }

    fn param_list(&self, ps: &[Param]) -> Vec<Param> {
        ps.iter()
            .map(|p| Param {
                name: p.name.clone(),
                value: self.expr(&p.value),
            })
            .collect()
    }
}

/// Replaces the deck's `.subckt` definitions and `X` instances by the
/// flattened cards; returns where each instance came from.
pub fn flatten(
    items: &mut Vec<Item>,
    sources: &SourceMap,
    diags: &mut Vec<Diagnostic>,
) -> Vec<InstanceOrigin> {
    if !items
        .iter()
        .any(|i| matches!(i, Item::Subckt(_) | Item::Instance(_)))
    {
        return Vec::new();
    }
    let old = std::mem::take(items);
    let mut defs = HashMap::new();
    for it in &old {
        if let Item::Subckt(d) = it {
            if let Some(prev) = defs.insert(d.name.text.clone(), d) {
                diags.push(
                    Diagnostic::error(
                        codes::SUBCKT,
                        format!("subcircuit `{}` is defined twice", d.name.text),
                    )
                    .at(d.name.span)
                    .label("second definition")
                    .note(format!(
                        "first defined at {}",
                        sources.location(prev.name.span)
                    ))
                    .help("rename one of them"),
                );
            }
        }
    }
    let top = Scope {
        parent: None,
        defs,
        params: HashMap::new(),
        models: HashMap::new(),
        ports: HashMap::new(),
        path: String::new(),
    };
    let mut f = Flattener {
        sources,
        diags,
        origins: Vec::new(),
    };
    for it in &old {
        match it {
            Item::Subckt(_) => {}
            Item::Instance(x) => f.expand(x, &top, items, 0),
            other => items.push(other.clone()),
        }
    }
    f.origins
}

struct Flattener<'s> {
    sources: &'s SourceMap,
    diags: &'s mut Vec<Diagnostic>,
    origins: Vec<InstanceOrigin>,
}

impl Flattener<'_> {
    fn expand(&mut self, x: &Instance, scope: &Scope, out: &mut Vec<Item>, depth: usize) {
        let Some(def) = scope.def(&x.subckt.text) else {
            let mut names = Vec::new();
            scope.def_names(&mut names);
            names.sort();
            let known: Vec<&str> = names.iter().map(String::as_str).collect();
            let d = Diagnostic::error(
                codes::SUBCKT,
                format!("unknown subcircuit `{}`", x.subckt.text),
            )
            .at(x.subckt.span)
            .label("no .subckt of this name is visible here");
            self.diags.push(match suggest(&x.subckt.text, &known) {
                Some(s) => d.help(format!("did you mean `{s}`?")),
                None if known.is_empty() => d.help("define it with .subckt NAME nodes… / .ends"),
                None => d.help(format!("subcircuits here: {}", known.join(", "))),
            });
            return;
        };
        let def_loc = self.sources.location(def.span);
        if depth >= MAX_DEPTH {
            self.diags.push(
                Diagnostic::error(
                    codes::SUBCKT,
                    format!("subcircuit instances nested deeper than {MAX_DEPTH}"),
                )
                .at(x.span)
                .label("instance of a recursive definition?")
                .note(format!("`.subckt {}` defined at {def_loc}", def.name.text))
                .help("a subcircuit must not contain an instance of itself"),
            );
            return;
        }
        if x.nodes.len() != def.ports.len() {
            self.diags.push(
                Diagnostic::error(
                    codes::SUBCKT,
                    format!(
                        "instance `{}` connects {} node{}, but subcircuit `{}` has {} port{}",
                        x.name.text,
                        x.nodes.len(),
                        if x.nodes.len() == 1 { "" } else { "s" },
                        def.name.text,
                        def.ports.len(),
                        if def.ports.len() == 1 { "" } else { "s" },
                    ),
                )
                .at(x.span)
                .label("this instance")
                .note(format!(
                    "`.subckt {} {}` is defined at {def_loc}",
                    def.name.text,
                    def.ports
                        .iter()
                        .map(|p| p.text.as_str())
                        .collect::<Vec<_>>()
                        .join(" ")
                ))
                .help("give one node per port, then the subcircuit name"),
            );
            return;
        }
        for p in &x.params {
            if !def.params.iter().any(|d| d.name.text == p.name.text) {
                let names: Vec<&str> = def.params.iter().map(|d| d.name.text.as_str()).collect();
                let d = Diagnostic::error(
                    codes::SUBCKT,
                    format!(
                        "`{}` is not a parameter of subcircuit `{}`",
                        p.name.text, def.name.text
                    ),
                )
                .at(p.name.span)
                .label("unknown parameter")
                .note(format!(
                    "`.subckt {}` is defined at {def_loc}",
                    def.name.text
                ));
                self.diags.push(match suggest(&p.name.text, &names) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None if names.is_empty() => d.help("this subcircuit takes no parameters"),
                    None => d.help(format!("its parameters: {}", names.join(", "))),
                });
                return;
            }
        }
        let path = if scope.path.is_empty() {
            x.name.text.clone()
        } else {
            format!("{}.{}", scope.path, x.name.text)
        };
        let mut inner = Scope {
            parent: Some(scope),
            defs: HashMap::new(),
            params: HashMap::new(),
            models: HashMap::new(),
            ports: def
                .ports
                .iter()
                .zip(&x.nodes)
                .map(|(p, n)| (p.text.clone(), scope.node(&n.text)))
                .collect(),
            path: path.clone(),
        };
        for p in &def.params {
            inner
                .params
                .insert(p.name.text.clone(), format!("{path}.{}", p.name.text));
        }
        for it in &def.items {
            match it {
                Item::Param(ps) => {
                    for p in ps {
                        inner
                            .params
                            .insert(p.name.text.clone(), format!("{path}.{}", p.name.text));
                    }
                }
                Item::Model(m) => {
                    inner
                        .models
                        .insert(m.name.text.clone(), format!("{path}.{}", m.name.text));
                }
                Item::Subckt(d) => {
                    inner.defs.insert(d.name.text.clone(), d);
                }
                _ => {}
            }
        }
        self.origins.push(InstanceOrigin {
            path: path.clone(),
            subckt: def.name.text.clone(),
            instance: x.span,
            definition: def.span,
            body: def.body,
        });
        // The instance's parameters: overrides in the caller's scope,
        // defaults in the instance's.
        let mut ps = Vec::new();
        for p in &def.params {
            let value = match x.params.iter().find(|o| o.name.text == p.name.text) {
                Some(o) => scope.expr(&o.value),
                None => inner.expr(&p.value),
            };
            ps.push(Param {
                name: Name {
                    text: format!("{path}.{}", p.name.text),
                    span: p.name.span,
                },
                value,
            });
        }
        if !ps.is_empty() {
            out.push(Item::Param(ps));
        }
        for it in &def.items {
            match it {
                Item::Param(ps) => out.push(Item::Param(
                    ps.iter()
                        .map(|p| Param {
                            name: Name {
                                text: format!("{path}.{}", p.name.text),
                                span: p.name.span,
                            },
                            value: inner.expr(&p.value),
                        })
                        .collect(),
                )),
                Item::Model(m) => {
                    let mut m = m.clone();
                    m.name.text = format!("{path}.{}", m.name.text);
                    m.params = inner.param_list(&m.params);
                    if let ModelTable::Points(pts) = &m.table {
                        m.table = ModelTable::Points(
                            pts.iter()
                                .map(|(a, b)| (inner.expr(a), inner.expr(b)))
                                .collect(),
                        );
                    }
                    out.push(Item::Model(m));
                }
                Item::Element(el) => {
                    let mut el = el.clone();
                    el.name.text = inner.element(&el.name.text);
                    el.nodes = el.nodes.iter().map(|n| inner.node_name(n)).collect();
                    el.value = el.value.as_ref().map(|v| inner.expr(v));
                    el.params = inner.param_list(&el.params);
                    if let Some(m) = &mut el.model {
                        if let Some(flat) = inner.model(&m.text) {
                            m.text = flat.to_string();
                        }
                    }
                    if let Some(w) = &mut el.wave {
                        w.args = w.args.iter().map(|a| inner.expr(a)).collect();
                        w.params = inner.param_list(&w.params);
                    }
                    out.push(Item::Element(el));
                }
                Item::Ic(ics) => out.push(Item::Ic(
                    ics.iter()
                        .map(|ic| IcDef {
                            node: inner.node_name(&ic.node),
                            value: inner.expr(&ic.value),
                            span: ic.span,
                        })
                        .collect(),
                )),
                Item::Instance(y) => self.expand(y, &inner, out, depth + 1),
                Item::Subckt(_) => {}
                other => out.push(other.clone()),
            }
        }
    }
}
