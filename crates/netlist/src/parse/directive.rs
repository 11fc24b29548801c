//! Directive cards: `Parser::directive` dispatches on the name to one
//! function per directive (`.op`, `.dc`, `.tran`, `.options`, `.subckt`,
//! `.ends`, the ignored and the unsupported ones). The definitions
//! (`.param`, `.func`, `.model`, `.ic`) are in `super::definition`, the
//! outputs (`.save`, `.meas`) in `super::meas`, `.include` and `.lib` in
//! `super::include`.

use super::card::{is_at, nodes_then_params, CardCtx};
use super::definition::{parse_func, parse_ic, parse_model, parse_params};
use super::{codes, suggest, Parser, DIRECTIVES};
use crate::ast::*;
use crate::diag::Diagnostic;
use crate::lex::{self, TokKind};
use crate::source::Span;

impl Parser {
    /// The directive `.dir`, whose arguments start at byte `after`: the
    /// item it adds to the deck, if any.
    pub(super) fn directive(
        &mut self,
        cx: &CardCtx,
        dir: &str,
        after: usize,
    ) -> Result<Option<Item>, Diagnostic> {
        let dspan = cx.card.span(0, after);
        match dir {
            "title" => {
                self.title_override = Some(cx.card.text[after..].trim().to_string());
                Ok(None)
            }
            "param" => parse_params(cx, after).map(|p| Some(Item::Param(p))),
            "func" => parse_func(cx, after).map(|f| Some(Item::Func(f))),
            "model" => parse_model(cx, after).map(|m| Some(Item::Model(m))),
            "ic" => parse_ic(cx, after).map(|v| Some(Item::Ic(v))),
            "op" => op(cx, after, dspan).map(Some),
            "dc" => self.dc(cx, after).map(Some),
            "tran" => tran(cx, after).map(Some),
            "options" | "option" | "opt" | "opts" => options(cx, after).map(Some),
            "save" | "print" | "probe" => self.save(cx, dir, after),
            "meas" | "measure" => self.meas(cx, after),
            "plot" | "temp" | "width" | "four" | "global" | "csparam" | "nodeset" => {
                self.ignored(dir, dspan);
                Ok(None)
            }
            "endc" => Err(Diagnostic::error(
                codes::UNKNOWN_DIRECTIVE,
                "`.endc` without `.control`",
            )
            .at(dspan)
            .help("remove it")),
            "subckt" => {
                let def = parse_subckt(cx, after)?;
                self.open.push(def);
                Ok(None)
            }
            "ends" => self.ends(cx, after, dspan).map(|()| None),
            _ => Err(unsupported(dir, dspan)),
        }
    }

    /// `.dc SOURCE start stop step` (a nested second sweep is ignored with
    /// a warning).
    fn dc(&mut self, cx: &CardCtx, after: usize) -> Result<Item, Diagnostic> {
        let toks = cx.tokens(after)?;
        if toks.len() < 4 {
            return Err(Diagnostic::error(
                codes::MISSING_FIELD,
                "`.dc` needs a source name, start, stop and step",
            )
            .at(cx.card.full_span())
            .help("write .dc V1 0 5 0.1"));
        }
        if toks.len() > 4 {
            self.error(
                Diagnostic::warning(
                    codes::IGNORED,
                    "only the first sweep of `.dc` is used; the nested sweep is ignored",
                )
                .at(cx.span(toks[4].lo, toks.last().unwrap().hi)),
            );
        }
        let source = cx.name(&toks[0]).ok_or_else(|| {
            Diagnostic::error(
                codes::BAD_VALUE,
                "expected the name of a V or I source to sweep",
            )
            .at(cx.tspan(&toks[0]))
        })?;
        Ok(Item::Dc(DcDef {
            source,
            start: cx.value(&toks[1], "the sweep start")?,
            stop: cx.value(&toks[2], "the sweep stop")?,
            step: cx.value(&toks[3], "the sweep step")?,
            span: cx.card.full_span(),
        }))
    }

    /// A directive that has no effect on sncircuit: a warning.
    fn ignored(&mut self, dir: &str, dspan: Span) {
        self.error(
            Diagnostic::warning(codes::IGNORED, format!("`.{dir}` is ignored by sncircuit"))
                .at(dspan)
                .note(if matches!(dir, "plot" | "four") {
                    "sncircuit writes every node to its CSV output; use --nodes to choose"
                } else {
                    "it has no effect on sncircuit's analyses"
                }),
        );
    }

    /// `.ends [NAME]`: closes the innermost open `.subckt` (also when the
    /// name is wrong, which is an error).
    fn ends(&mut self, cx: &CardCtx, after: usize, dspan: Span) -> Result<(), Diagnostic> {
        let toks = cx.tokens(after)?;
        let Some(mut def) = self.open.pop() else {
            return Err(
                Diagnostic::error(codes::SUBCKT, "`.ends` without `.subckt`")
                    .at(dspan)
                    .help("remove it, or open the definition with .subckt NAME nodes…"),
            );
        };
        def.body = def.body.to(cx.card.full_span());
        if let Some(n) = toks.first().and_then(|t| t.word()) {
            if !n.eq_ignore_ascii_case(&def.name.text) {
                let name = def.name.text.clone();
                self.push_item(Item::Subckt(def));
                return Err(Diagnostic::error(
                    codes::SUBCKT,
                    format!("`.ends {n}` closes `.subckt {name}`"),
                )
                .at(cx.tspan(&toks[0]))
                .label(format!("expected `{name}`"))
                .help("the name after .ends must be that of the innermost open .subckt"));
            }
        }
        self.push_item(Item::Subckt(def));
        Ok(())
    }
}

/// `.op` (no arguments).
fn op(cx: &CardCtx, after: usize, dspan: Span) -> Result<Item, Diagnostic> {
    let toks = cx.tokens(after)?;
    if let Some(t) = toks.first() {
        return Err(
            Diagnostic::error(codes::EXTRA_TOKENS, "`.op` takes no arguments")
                .at(cx.tspan(t))
                .help("remove what follows .op"),
        );
    }
    Ok(Item::Op(dspan))
}

/// `.tran tstep tstop [tstart [tmax]] [uic]`.
fn tran(cx: &CardCtx, after: usize) -> Result<Item, Diagnostic> {
    let toks = cx.tokens(after)?;
    let mut vals = Vec::new();
    let mut uic = false;
    for t in &toks {
        if t.word().is_some_and(|w| w.eq_ignore_ascii_case("uic")) {
            uic = true;
            continue;
        }
        if vals.len() == 4 {
            return Err(
                Diagnostic::error(codes::EXTRA_TOKENS, "too many values for `.tran`")
                    .at(cx.tspan(t))
                    .help("write .tran tstep tstop [tstart [tmax]] [uic]"),
            );
        }
        vals.push(cx.value(t, "a time")?);
    }
    if vals.len() < 2 {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            "`.tran` needs at least tstep and tstop",
        )
        .at(cx.card.full_span())
        .help("write .tran 0.01 10"));
    }
    let mut it = vals.into_iter();
    Ok(Item::Tran(TranDef {
        tstep: it.next().unwrap(),
        tstop: it.next().unwrap(),
        tstart: it.next(),
        tmax: it.next(),
        uic,
        span: cx.card.full_span(),
    }))
}

/// `.options name[=value] …` (parentheses and commas are separators).
fn options(cx: &CardCtx, after: usize) -> Result<Item, Diagnostic> {
    let toks = cx.tokens(after)?;
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        let t = &toks[i];
        if matches!(t.kind, TokKind::Comma | TokKind::LParen | TokKind::RParen) {
            i += 1;
            continue;
        }
        let name = cx.name(t).ok_or_else(|| {
            Diagnostic::error(codes::BAD_PARAM, "expected an option name")
                .at(cx.tspan(t))
                .help("write .options reltol=1e-6")
        })?;
        if !is_at(&toks, i + 1, &TokKind::Eq) {
            out.push(OptionDef {
                name,
                value: None,
                word: None,
            });
            i += 1;
            continue;
        }
        let Some(v) = toks.get(i + 2) else {
            return Err(Diagnostic::error(
                codes::BAD_PARAM,
                format!("option `{}` has no value", name.text),
            )
            .at(name.span));
        };
        // Word values (`method=gear`): kept as words; the elaborator reads
        // the ones it knows and warns about the others.
        let (value, word) = match &v.kind {
            TokKind::Word(w) if lex::spice_number(w).is_none() => (None, cx.name(v)),
            _ => (Some(cx.value(v, "an option value")?), None),
        };
        out.push(OptionDef { name, value, word });
        i += 3;
    }
    Ok(Item::Options(out))
}

/// `.subckt NAME port… [params:] [p=default …]`.
fn parse_subckt(cx: &CardCtx, after: usize) -> Result<SubcktDef, Diagnostic> {
    let toks = cx.tokens(after)?;
    let help = "write .subckt NAME node1 node2 … [params: p=1 …]";
    let Some(name) = toks.first().and_then(|t| cx.name(t)) else {
        return Err(
            Diagnostic::error(codes::MISSING_FIELD, "`.subckt` needs a name")
                .at(cx.card.full_span())
                .help(help),
        );
    };
    let (ports, params) = nodes_then_params(cx, &toks[1..], "subcircuit")?;
    Ok(SubcktDef {
        name,
        ports,
        params,
        items: Vec::new(),
        span: cx.card.full_span(),
        body: cx.card.full_span(),
    })
}

/// The error for a directive sncircuit does not read: an unsupported
/// ngspice construct or analysis, or an unknown name (with a suggestion).
fn unsupported(dir: &str, dspan: Span) -> Diagnostic {
    match dir {
        "if" | "else" | "elseif" | "endif" | "connect" => {
            Diagnostic::error(codes::UNSUPPORTED_DIRECTIVE, format!("`.{dir}` is not supported by sncircuit"))
                .at(dspan)
                .label("not supported")
                .help("flatten the deck: sncircuit netlists are flat lists of edges, capacitors and sources")
        }
        "ac" | "noise" | "tf" | "sens" | "pz" | "disto" | "pss" | "sp" => {
            Diagnostic::error(codes::UNSUPPORTED_DIRECTIVE, format!("analysis `.{dir}` is outside sncircuit's networks: it runs .op, .dc and .tran of resistive edges with node capacitors"))
                .at(dspan)
                .label("not supported")
                .help("sncircuit runs .op, .dc and .tran")
        }
        _ => Diagnostic::error(codes::UNKNOWN_DIRECTIVE, format!("unknown directive `.{dir}`"))
            .at(dspan)
            .label("unknown")
            .help(suggest(dir, DIRECTIVES).map_or_else(
                || "known directives: .title .param .func .include .model .ic .op .dc .tran .options .end".to_string(),
                |s| format!("did you mean `.{s}`?"),
            )),
    }
}
