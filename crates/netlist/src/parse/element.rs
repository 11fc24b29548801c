//! Element cards, one function per kind: `R` (`resistor`), `C`
//! (`capacitor`), `B` (`behavioural`), `X` (`instance`); `V` and `I`
//! are in `super::source`. `Parser::element` reads what every
//! two-terminal card shares (the kind from the first letter, the name, the
//! two nodes) and hands the rest of the card to the kind's function.

use super::card::{is_at, nodes_then_params, CardCtx};
use super::{codes, Parser};
use crate::ast::*;
use crate::diag::Diagnostic;
use crate::expr;
use crate::lex::{self, Tok, TokKind};

impl Parser {
    /// An `R`, `C`, `V`, `I` or `B` card (`X` cards are `instance`s).
    pub(super) fn element(&mut self, cx: &CardCtx) -> Result<Element, Diagnostic> {
        let kind = kind(cx)?;
        let (toks, mut el) = head(cx, kind)?;
        let rest = &toks[3..];
        match kind {
            ElementKind::R => resistor(cx, &mut el, rest)?,
            ElementKind::C => capacitor(cx, &mut el, rest)?,
            ElementKind::V | ElementKind::I => self.source(cx, &mut el, rest, noun(kind))?,
            ElementKind::B => behavioural(cx, &mut el, rest)?,
        }
        Ok(el)
    }
}

/// What a card of `kind` is called in messages.
fn noun(kind: ElementKind) -> &'static str {
    match kind {
        ElementKind::R => "resistor",
        ElementKind::C => "capacitor",
        ElementKind::V => "voltage source",
        ElementKind::I => "current source",
        ElementKind::B => "behavioural source",
    }
}

/// The element kind of the card's first letter; the letters of elements
/// sncircuit does not have are an error that says what they are.
fn kind(cx: &CardCtx) -> Result<ElementKind, Diagnostic> {
    let card = cx.card;
    let first = card.text.chars().next().unwrap_or(' ');
    let c = match first.to_ascii_lowercase() {
        'r' => return Ok(ElementKind::R),
        'c' => return Ok(ElementKind::C),
        'v' => return Ok(ElementKind::V),
        'i' => return Ok(ElementKind::I),
        'b' => return Ok(ElementKind::B),
        c => c,
    };
    let wl = card
        .text
        .find(char::is_whitespace)
        .unwrap_or(card.text.len());
    let what = match c {
        'l' => "inductors (L) are outside sncircuit's networks",
        'e' | 'f' | 'g' | 'h' => "controlled sources (E, F, G, H)",
        'd' => "diodes (D)",
        'q' | 'j' | 'm' | 'z' => "transistors",
        'k' => "coupled inductors (K)",
        't' | 'o' | 'u' => "transmission lines",
        's' | 'w' => "switches",
        'a' => "XSPICE code models (A)",
        _ => "",
    };
    let msg = if what.ends_with("networks") {
        format!("{what} (resistive edges, node capacitors and sources)")
    } else if what.is_empty() {
        format!(
            "`{}` is not an element, directive or comment",
            &card.text[..wl]
        )
    } else {
        format!("{what} are not supported")
    };
    let help = if c == 'd' {
        "model a diode as an edge: a B-source I={is*(exp(V(a,b)/vt)-1)} or R1 a b MODEL with `.model MODEL tunnel(...)`"
    } else if c == 'l' {
        "at DC an inductor is a short: replace it by a 0 V source (V1 a b 0); transients with inductors need another simulator"
    } else {
        "sncircuit elements: R (edge), C (node capacitance), V, I (sources), B (behavioural edge I={expr}), X (subcircuit instance)"
    };
    Err(Diagnostic::error(codes::UNSUPPORTED_ELEMENT, msg)
        .at(card.span(0, wl))
        .label("unsupported element")
        .help(help))
}

/// The card's tokens and an element with its name and two nodes (words
/// not followed by `=`); the value, model and parameters (from the fourth
/// token on) are left to the kind.
fn head(cx: &CardCtx, kind: ElementKind) -> Result<(Vec<Tok>, Element), Diagnostic> {
    let card = cx.card;
    let (toks, name) = cx.leading_name("an element name")?;
    let mut nodes = Vec::new();
    for k in 1..=2 {
        match toks.get(k) {
            Some(t) if t.word().is_some() && !is_at(&toks, k + 1, &TokKind::Eq) => {
                nodes.push(cx.name(t).unwrap())
            }
            other => {
                let span = other.map(|t| cx.tspan(t)).unwrap_or_else(|| {
                    let end = card.text.len();
                    card.span(end, end)
                });
                return Err(Diagnostic::error(
                    codes::MISSING_FIELD,
                    format!("{} `{}` needs two nodes", noun(kind), name.text),
                )
                .at(span)
                .label(if k == 1 {
                    "expected the first node here"
                } else {
                    "expected the second node here"
                })
                .help(match kind {
                    ElementKind::R => "write R1 node1 node2 value (or a model name)",
                    ElementKind::C => "write C1 node 0 value",
                    ElementKind::V | ElementKind::I => "write V1 n+ n- [DC] value",
                    ElementKind::B => "write B1 n+ n- I={expression of V(n+,n-)}",
                }));
            }
        }
    }
    let el = Element {
        kind,
        name,
        nodes,
        value: None,
        model: None,
        params: Vec::new(),
        wave: None,
        span: card.full_span(),
    };
    Ok((toks, el))
}

/// The first token of `rest` when it is positional (not `name=`).
fn positional(rest: &[Tok]) -> Option<&Tok> {
    rest.first().filter(|_| !is_at(rest, 1, &TokKind::Eq))
}

/// Whether a token is a word that does not start like a number: a model
/// name (a word that starts like a number is a malformed value).
fn is_model_name(t: &Tok) -> bool {
    matches!(&t.kind, TokKind::Word(w)
        if lex::spice_number(w).is_none() && lex::number_prefix(w).is_none())
}

/// `R1 a b value [MODEL] [k=v …]`, `R1 a b MODEL [k=v …]` or
/// `R1 a b r=value`.
fn resistor(cx: &CardCtx, el: &mut Element, rest: &[Tok]) -> Result<(), Diagnostic> {
    let mut i = 0;
    if let Some(t) = positional(rest) {
        i = 1;
        if is_model_name(t) {
            el.model = cx.name(t);
        } else {
            el.value = Some(cx.value(t, "a resistance")?);
            // `R1 a b 1k RMOD`: a value, then a resistor model.
            if let Some(m) = rest.get(1) {
                if m.word().is_some_and(|w| lex::number_prefix(w).is_none())
                    && !is_at(rest, 2, &TokKind::Eq)
                {
                    el.model = cx.name(m);
                    i = 2;
                }
            }
        }
    }
    el.params = cx.params(&rest[i..], noun(el.kind))?;
    value_from_params(
        el,
        ["r", "resistance"],
        "write R1 a b 1k, R1 a b {expr}, or R1 a b MODEL with a .model card",
    )
}

/// `C1 a 0 value [ic=v]` or `C1 a 0 c=value [ic=v]`.
fn capacitor(cx: &CardCtx, el: &mut Element, rest: &[Tok]) -> Result<(), Diagnostic> {
    let mut i = 0;
    if let Some(t) = positional(rest) {
        el.value = Some(cx.value(t, "a capacitance")?);
        i = 1;
    }
    el.params = cx.params(&rest[i..], noun(el.kind))?;
    value_from_params(el, ["c", "capacitance"], "write C1 a 0 1u")
}

/// An element without a positional value or model takes its value from
/// the parameter named by one of `keys` (`r=`, `c=`); without one it has
/// no value.
fn value_from_params(el: &mut Element, keys: [&str; 2], help: &str) -> Result<(), Diagnostic> {
    if el.value.is_some() || el.model.is_some() {
        return Ok(());
    }
    match el
        .params
        .iter()
        .position(|p| keys.contains(&p.name.text.as_str()))
    {
        Some(pos) => {
            el.value = Some(el.params.remove(pos).value);
            Ok(())
        }
        None => Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("{} `{}` has no value", noun(el.kind), el.name.text),
        )
        .at(el.span)
        .label("no value")
        .help(help)),
    }
}

/// `B n+ n- I=expr`: the expression is the rest of the card, braces or
/// quotes optional.
fn behavioural(cx: &CardCtx, el: &mut Element, rest: &[Tok]) -> Result<(), Diagnostic> {
    let card = cx.card;
    let name = &el.name.text;
    let Some(t) = rest.first() else {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("behavioural source `{name}` needs I=expression"),
        )
        .at(card.full_span())
        .help("write B1 a b I={3*pwr(V(a,b),0.4)}"));
    };
    let key = t.word().map(str::to_ascii_lowercase);
    if !is_at(rest, 1, &TokKind::Eq) || !matches!(key.as_deref(), Some("i") | Some("v")) {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("behavioural source `{name}` needs I=expression"),
        )
        .at(cx.tspan(t))
        .label("expected `I=`")
        .help("write B1 a b I={3*pwr(V(a,b),0.4)}"));
    }
    if key.as_deref() == Some("v") {
        return Err(Diagnostic::error(
            codes::UNSUPPORTED_SOURCE,
            "behavioural voltage sources (B ... V=) are not supported",
        )
        .at(cx.tspan(t))
        .label("V= source")
        .help("an edge is a voltage-controlled current: write I={expression of V(n+,n-)}"));
    }
    let start = rest[1].hi;
    let raw = &card.text[start..];
    let lead = raw.len() - raw.trim_start().len();
    let mut body = raw.trim();
    let mut base = start + lead;
    if body.len() >= 2 && body.starts_with('\'') && body.ends_with('\'') {
        body = &body[1..body.len() - 1];
        base += 1;
    }
    if body.is_empty() {
        return Err(
            Diagnostic::error(codes::MISSING_FIELD, "empty expression after `I=`")
                .at(cx.tspan(&rest[1]))
                .help("write I={3*pwr(V(a,b),0.4)}"),
        );
    }
    let e = expr::parse(body, base).map_err(|e| cx.expr_err(e))?;
    el.value = Some(cx.sexpr(&e));
    Ok(())
}

/// `Xname node… SUBCKT [params:] [p=value …]`.
pub(super) fn instance(cx: &CardCtx) -> Result<Instance, Diagnostic> {
    let (toks, name) = cx.leading_name("an instance name")?;
    let (mut words, params) = nodes_then_params(cx, &toks[1..], "subcircuit instance")?;
    let Some(subckt) = words.pop() else {
        return Err(Diagnostic::error(
            codes::MISSING_FIELD,
            format!("instance `{}` names no subcircuit", name.text),
        )
        .at(cx.card.full_span())
        .help("write X1 node1 node2 SUBCKT [params: p=1]"));
    };
    Ok(Instance {
        name,
        nodes: words,
        subckt,
        params,
        span: cx.card.full_span(),
    })
}
